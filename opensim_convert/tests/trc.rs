//! The .trc reader on the real OpenSim example walk.

use std::path::Path;

use opensim_convert::Trc;

#[test]
fn reads_the_example_walk_in_metres() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/opensim-models/Gait10dof18musc/subject01_walk.trc");
    let t = Trc::read(&p).unwrap();
    // Header: 60 Hz, 151 frames, 41 markers, mm.
    assert_eq!(
        (t.rate, t.time.len(), t.markers.len(), t.units.as_str()),
        (60.0, 151, 41, "mm")
    );
    assert_eq!(t.markers[0], "R.ASIS");
    // First and last rows as printed in the file (mm -> m).
    let asis = t.marker("R.ASIS").unwrap();
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12);
    assert!(
        close(asis[0], [0.61724762, 1.05527502, 0.17078198]),
        "{:?}",
        asis[0]
    );
    assert_eq!(t.time[150], 2.5);
    assert!(
        close(asis[150], [0.59761365, 1.04506885, 0.16986432]),
        "{:?}",
        asis[150]
    );
    assert!(t.positions.iter().all(|m| m.len() == 151));
}

#[test]
fn bad_files_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("synthetic.trc");
    std::fs::write(&p, "PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n60\t60\t1\t1\tmm\nFrame#\tTime\tA\t\t\n\t\tX1\tY1\tZ1\n1\t0.0\t1\tx\t3\n").unwrap();
    let e = Trc::read(&p).unwrap_err().to_string();
    assert!(e.contains("synthetic.trc:6") && e.contains("`x`"), "{e}");
    std::fs::write(&p, "not a trc\n").unwrap();
    assert!(Trc::read(&p).unwrap_err().to_string().contains(":1:"));
}
