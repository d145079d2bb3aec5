//! The Storage reader on real OpenSim files from ../shared/data, and its error paths.

use std::path::{Path, PathBuf};

use opensim_convert::{Storage, StorageError};

fn gait10() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/opensim-models/Gait10dof18musc")
}

#[test]
fn reads_an_ik_mot_in_degrees() {
    let s = Storage::read(gait10().join("subject01_walk_IK.mot")).unwrap();
    // Header: nRows=151, nColumns=11, inDegrees=yes; name line "Coordinates".
    assert_eq!(s.name, "Coordinates");
    assert_eq!(s.len(), 151);
    assert_eq!(s.labels.len(), 10);
    assert_eq!(s.in_degrees(), Some(true));
    assert_eq!(s.labels[0], "pelvis_tilt");
    assert_eq!(s.labels[9], "lumbar_extension");
    // First and second rows as printed in the file.
    assert_eq!(s.time[1], 0.01666667);
    assert_eq!(s.column("pelvis_tilt").unwrap()[0], 10.32995988);
    assert_eq!(s.column("knee_angle_r").unwrap()[1], -6.95176330);
    assert!(s.column("wrist").is_none());
}

#[test]
fn reads_a_grf_mot_with_trailing_tabs() {
    let s = Storage::read(gait10().join("subject01_walk_grf.mot")).unwrap();
    assert_eq!(s.len(), 1501);
    assert_eq!(s.labels.len(), 18);
    assert_eq!(s.labels[0], "ground_force_vx");
    assert_eq!(s.column("ground_force_vy").unwrap()[0], 745.4661142);
    assert_eq!(s.time[2], 0.0033);
}

#[test]
fn reads_a_version_4_sto() {
    let text = "DataRate=100.000000\nDataType=double\nversion=3\nOpenSimVersion=4.1\nendheader\n\
                time\tsoleus_r.activation\tknee_angle_r\n0\t0.05\t-0.1\n0.01\t0.06\t-0.12\n";
    let s = Storage::parse(text, Path::new("synthetic_v4.sto")).unwrap();
    assert_eq!(s.labels, ["soleus_r.activation", "knee_angle_r"]);
    assert_eq!(s.column("soleus_r.activation").unwrap(), [0.05, 0.06]);
    assert_eq!(s.in_degrees(), None);
}

#[test]
fn write_then_read_round_trips_bit_for_bit() {
    let s = Storage::read(gait10().join("subject01_walk_IK.mot")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("copy.mot");
    s.write(&out, false).unwrap();
    let back = Storage::read(&out).unwrap();
    assert_eq!(back.time, s.time);
    assert_eq!(back.columns, s.columns);
    assert_eq!(back.in_degrees(), Some(true));
    // Never overwritten without being asked.
    assert!(matches!(s.write(&out, false), Err(StorageError::Io { .. })));
    s.write(&out, true).unwrap();
}

fn parse_err(text: &str) -> String {
    Storage::parse(text, Path::new("synthetic_bad.mot"))
        .unwrap_err()
        .to_string()
}

#[test]
fn malformed_files_name_the_file_line_and_column() {
    let e = parse_err("Coordinates\nversion=1\ntime\tx\n0\t1\n");
    assert!(
        e.contains("synthetic_bad.mot") && e.contains("endheader"),
        "{e}"
    );
    let e = parse_err("endheader\ntime\tx\ty\n0\t1\t2\n0.1\t1\n");
    assert_eq!(
        e,
        "synthetic_bad.mot:4: 2 values, expected 3 (one per column label)"
    );
    let e = parse_err("endheader\ntime\tx\ty\n0\t1\tabc\n");
    assert_eq!(e, "synthetic_bad.mot:3: column `y`: `abc` is not a number");
    let e = parse_err("endheader\ntime\tx\n0\t1\n0\t2\n");
    assert!(
        e.starts_with("synthetic_bad.mot:4: time 0 does not increase"),
        "{e}"
    );
    let e = parse_err("nRows=3\nendheader\ntime\tx\n0\t1\n");
    assert!(e.contains("nRows=3") && e.contains("has 1"), "{e}");
    let e = parse_err("endheader\nframe\tx\n0\t1\n");
    assert!(e.contains(":2: first column is `frame`"), "{e}");
    let e = Storage::read("/nonexistent/walk.mot")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("/nonexistent/walk.mot: "), "{e}");
}
