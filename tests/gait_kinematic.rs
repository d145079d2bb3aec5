//! Heel strikes from kinematics (Zeni et al. 2008) and walking speed per cycle on the real
//! OpenSim example walk, against its force plates and OpenSim's own IK.

use std::path::{Path, PathBuf};

use musclebench::emg::gait::{
    StrikeSettings, cycle_speeds, heel_strikes, heel_strikes_from_kinematics,
};

fn gait10(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/opensim-models/Gait10dof18musc")
        .join(file)
}

#[test]
fn marker_heel_strikes_match_the_force_plates_and_the_speed_matches_ik() {
    let trc = opensim_convert::Trc::read(gait10("subject01_walk.trc")).unwrap();
    // Lab frame: x forward (OpenSim).
    let (heel, sacrum) = (
        trc.marker("R.Heel").unwrap(),
        trc.marker("V.Sacral").unwrap(),
    );
    let ahead: Vec<f64> = heel.iter().zip(sacrum).map(|(h, s)| h[0] - s[0]).collect();
    let kin = heel_strikes_from_kinematics("R.Heel", &trc.time, &ahead).unwrap();
    let grf = opensim_convert::Storage::read(gait10("subject01_walk_grf.mot")).unwrap();
    let plates = heel_strikes(
        "right GRF",
        &grf.time,
        grf.column("ground_force_vy").unwrap(),
        &StrikeSettings::default(),
    )
    .unwrap();
    let (t0, t1) = (trc.time[0], trc.time[trc.time.len() - 1]);
    let inside: Vec<f64> = plates.into_iter().filter(|&t| t > t0 && t < t1).collect();
    assert!(!inside.is_empty() && kin.len() >= 2, "{inside:?} {kin:?}");
    // Zeni et al. report kinematic heel strikes within a few frames of the force plate's.
    for t in &inside {
        let nearest = kin
            .iter()
            .map(|k| (k - t).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest < 0.05,
            "force-plate strike at {t:.3} s: nearest kinematic {nearest:.3} s off ({kin:?})"
        );
    }
    // Speed over the strides the markers hold, against the slope of OpenSim's pelvis_tx (the
    // trial is on a treadmill, so both are near zero here; the unit test in emg::gait checks
    // a moving pelvis's speed against its closed form).
    let pelvis: Vec<f64> = sacrum.iter().map(|s| s[0]).collect();
    let speeds = cycle_speeds("V.Sacral", &trc.time, &pelvis, &kin).unwrap();
    let ik = opensim_convert::Storage::read(gait10("subject01_walk_IK.mot")).unwrap();
    let tx = ik.column("pelvis_tx").unwrap();
    for (w, v) in kin.windows(2).zip(&speeds) {
        let at = |t: f64| {
            let j = ik
                .time
                .partition_point(|&x| x <= t)
                .clamp(1, ik.time.len() - 1);
            let s = (t - ik.time[j - 1]) / (ik.time[j] - ik.time[j - 1]);
            tx[j - 1] + s * (tx[j] - tx[j - 1])
        };
        let want = (at(w[1]) - at(w[0])) / (w[1] - w[0]);
        assert!(
            (v - want).abs() < 0.03,
            "cycle {w:?}: {v:.3} m/s, IK {want:.3}"
        );
    }
}
