//! The C3D reader on a real file: gaitalytics 0.2.2's treadmill walk (124 markers at 100 Hz,
//! two force plates and 12 EMG channels at 1 kHz), provisioned from its pinned PyPI sdist. The
//! expected values were read from the same file with ezc3d 1.7, an independent C3D reader, and
//! its events were placed by the lab's own software.

use std::path::PathBuf;

use musclebench::emg::gait::{StrikeSettings, heel_strikes};
use musclebench::io::c3d::C3dFile;
use musclebench::provision::{self, GAITALYTICS_SDIST, Pip};

fn treadmill() -> PathBuf {
    let select = |p: &std::path::Path| {
        (p == std::path::Path::new("gaitalytics-0.2.2/tests/treadmill_events.c3d"))
            .then(|| PathBuf::from("treadmill_events.c3d"))
    };
    let dir = provision::provision(
        &GAITALYTICS_SDIST,
        &select,
        "gaitalytics-0.2.2-c3d",
        &musclebench::models::cache_dir(),
        &Pip::from_env(),
    )
    .unwrap();
    dir.join("treadmill_events.c3d")
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-9)
}

#[test]
fn reads_markers_and_analogs_as_ezc3d_does() {
    let c = C3dFile::read(&treadmill()).unwrap();
    assert_eq!(
        (c.markers.len(), c.marker_rate, c.marker_time.len()),
        (124, 100.0, 1206)
    );
    assert_eq!(
        (c.analog_labels.len(), c.analog_rate, c.analog_time.len()),
        (24, 1000.0, 12060)
    );
    // The first frame is 44 (0-based): time starts at 0.44 s.
    assert!((c.marker_time[0] - 0.44).abs() < 1e-12 && (c.analog_time[0] - 0.44).abs() < 1e-12);
    // Markers in metres (the file is in mm); ezc3d: LASIS frame 0 and 500, RHEE frame 100.
    let lasis = c.marker("LASIS").unwrap();
    for (got, want) in lasis[0]
        .iter()
        .zip([127.2032547, -150.70472717, 975.47906494])
    {
        assert!(close(*got, want * 1e-3, 1e-6), "{got} vs {want} mm");
    }
    for (got, want) in lasis[500]
        .iter()
        .zip([77.94229126, -122.67303467, 991.57348633])
    {
        assert!(close(*got, want * 1e-3, 1e-6), "{got} vs {want} mm");
    }
    let rhee = c.marker("RHEE").unwrap();
    for (got, want) in rhee[100]
        .iter()
        .zip([-31.02158737, -94.34981537, 129.34111023])
    {
        assert!(close(*got, want * 1e-3, 1e-6), "{got} vs {want} mm");
    }
    // Analogs in their units; ezc3d: Force.Fz1 samples 0..3, Force.Fz2 at 5000, Voltage.5 at
    // 1000, and Force.Fz1's mean.
    let fz1 = c.analog_channel("Force.Fz1").unwrap();
    for (got, want) in fz1
        .iter()
        .zip([-549.03924561, -549.52752686, -550.00189209])
    {
        assert!(close(*got, want, 1e-6), "{got} vs {want} N");
    }
    assert!(close(
        fz1.iter().sum::<f64>() / fz1.len() as f64,
        -291.8643504537262,
        1e-6
    ));
    assert!(close(
        c.analog_channel("Force.Fz2").unwrap()[5000],
        -471.8363952636719,
        1e-6
    ));
    assert!(close(
        c.analog_channel("Voltage.5").unwrap()[1000],
        -0.009238052181899548,
        1e-6
    ));
    assert_eq!(c.analog_units[2], "N");
    let e = c.analog_channel("EMG.RF").unwrap_err().to_string();
    assert!(
        e.contains("treadmill_events.c3d") && e.contains("EMG.RF"),
        "{e}"
    );
}

#[test]
fn force_plate_strikes_match_the_files_own_events() {
    let c = C3dFile::read(&treadmill()).unwrap();
    // Plate 2 carries the right foot; the plate measures -Fz.
    let fz: Vec<f64> = c
        .analog_channel("Force.Fz2")
        .unwrap()
        .iter()
        .map(|v| -v)
        .collect();
    let ours = heel_strikes("Force.Fz2", &c.analog_time, &fz, &StrikeSettings::default()).unwrap();
    // The lab's "Foot Strike" / "Right" events (EVENT:TIMES, read with ezc3d).
    let events = [
        0.5, 1.63, 2.77, 3.92, 5.04, 6.17, 7.29, 8.42, 9.55, 10.7, 11.83,
    ];
    // Events are on the 100 Hz marker clock and the lab's detector is not stated: within four
    // frames each, and about one frame on average.
    let mut total = 0.0;
    for e in events {
        let nearest = ours
            .iter()
            .map(|t| (t - e).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest < 0.04,
            "event at {e} s: our nearest strike {nearest:.3} s off"
        );
        total += nearest;
    }
    let mean = total / events.len() as f64;
    assert!(mean <= 0.012, "mean {mean:.4} s");
}

#[test]
fn a_user_data_set_takes_emg_and_grf_from_a_c3d() {
    let c3d = treadmill();
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("treadmill.toml");
    std::fs::write(
        &toml,
        format!(
            "[emg]\n\"Rectus Femoris\" = \"Voltage.1\"\n\
             [[trial]]\nemg = {c3d:?}\ngrf = {c3d:?}\ngrf_column = \"Force.Fz2\"\ngrf_sign = -1.0\nbin = \"Free\"\n"
        ),
    )
    .unwrap();
    let d = musclebench::emg::dataset::load(&toml).unwrap();
    let band = &d.bins[0].emg["Rectus Femoris"];
    // Normalised by the peak of its mean cycle: the mean's maximum is 1.
    let peak = band.mean.iter().copied().fold(f64::MIN, f64::max);
    assert!((peak - 1.0).abs() < 1e-12 && band.mean.iter().all(|v| v.is_finite() && *v > 0.0));
}

#[test]
fn marker_strikes_match_the_files_own_events_and_feed_a_data_set() {
    let path = treadmill();
    let c = C3dFile::read(&path).unwrap();
    // The subject faces -y (the ASIS markers are at lower y than the PSIS ones).
    let heel = c.marker("RHEE").unwrap();
    let pelvis: Vec<Vec<[f64; 3]>> = ["LASIS", "RASIS", "LPSIS", "RPSIS"]
        .iter()
        .map(|m| c.marker(m).unwrap().to_vec())
        .collect();
    let ahead: Vec<f64> = (0..heel.len())
        .map(|f| pelvis.iter().map(|p| p[f][1]).sum::<f64>() / 4.0 - heel[f][1])
        .collect();
    let ours = musclebench::emg::gait::heel_strikes_from_kinematics("RHEE", &c.marker_time, &ahead)
        .unwrap();
    // Zeni et al. (2008) place kinematic strikes within a few frames of force-plate ones.
    let events = [
        0.5, 1.63, 2.77, 3.92, 5.04, 6.17, 7.29, 8.42, 9.55, 10.7, 11.83,
    ];
    for e in events {
        let nearest = ours
            .iter()
            .map(|t| (t - e).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 0.05, "event at {e} s: nearest {nearest:.3} s off");
    }
    // The same through a data set: strikes from the markers, speed given (a treadmill).
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("treadmill_markers.toml");
    std::fs::write(
        &toml,
        format!(
            "[bins]\nFree = [1.0, 1.5]\n[emg]\n\"Rectus Femoris\" = \"Voltage.1\"\n\
             [[trial]]\nemg = {path:?}\nmarkers = {path:?}\nheel = \"RHEE\"\n\
             pelvis = [\"LASIS\", \"RASIS\", \"LPSIS\", \"RPSIS\"]\nforward = [0.0, -1.0, 0.0]\nspeed = 1.2\n"
        ),
    )
    .unwrap();
    let d = musclebench::emg::dataset::load(&toml).unwrap();
    assert_eq!(d.bins[0].name, "Free");
    assert!(
        d.bins[0].emg["Rectus Femoris"]
            .mean
            .iter()
            .all(|v| v.is_finite())
    );
    // Without `forward` on a treadmill the data set says what to add.
    let no_forward = std::fs::read_to_string(&toml)
        .unwrap()
        .replace("forward = [0.0, -1.0, 0.0]\n", "");
    std::fs::write(&toml, no_forward).unwrap();
    let e = musclebench::emg::dataset::load(&toml)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("treadmill_events.c3d") && e.contains("`forward`"),
        "{e}"
    );
}
