//! Gait events and cycle normalisation on the real OpenSim example walk (Gait10dof18musc
//! subject01: GRF at 600 Hz, IK at 60 Hz), checked against the physiology of normal walking.

use std::path::{Path, PathBuf};

use musclebench::emg::gait::{StrikeSettings, heel_strikes, normalise_cycle};
use opensim_convert::Storage;

fn gait10() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/opensim-models/Gait10dof18musc")
}

#[test]
fn heel_strikes_alternate_and_cycles_look_like_walking() {
    let grf = Storage::read(gait10().join("subject01_walk_grf.mot")).unwrap();
    let s = StrikeSettings::default();
    // OpenSim is Y-up: vertical force is the `_vy` column; `1_` is the second plate/foot.
    let right = heel_strikes(
        "right vertical GRF",
        &grf.time,
        grf.column("ground_force_vy").unwrap(),
        &s,
    )
    .unwrap();
    let left = heel_strikes(
        "left vertical GRF",
        &grf.time,
        grf.column("1_ground_force_vy").unwrap(),
        &s,
    )
    .unwrap();
    eprintln!("right strikes {right:?}, left strikes {left:?}");
    assert!(!right.is_empty() && !left.is_empty());
    // In walking the feet alternate: between two strikes of one foot lies one of the other.
    let mut all: Vec<(f64, char)> = right
        .iter()
        .map(|&t| (t, 'r'))
        .chain(left.iter().map(|&t| (t, 'l')))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(all.windows(2).all(|w| w[0].1 != w[1].1), "{all:?}");
    // Steps of normal walking last 0.4-0.8 s.
    for w in all.windows(2) {
        let step = w[1].0 - w[0].0;
        assert!((0.4..0.8).contains(&step), "step {step} s");
    }
    if right.len() >= 2 {
        // Over a right stride the knee flexes most in swing, past 60% of the cycle, by 50-75
        // degrees (IK in degrees; this model's knee_angle_r is negative in flexion, hence abs).
        let ik = Storage::read(gait10().join("subject01_walk_IK.mot")).unwrap();
        let knee = normalise_cycle(
            "knee_angle_r",
            &ik.time,
            ik.column("knee_angle_r").unwrap(),
            right[0],
            right[1],
        )
        .unwrap();
        let (k_peak, peak) = knee
            .iter()
            .enumerate()
            .map(|(k, v)| (k, v.abs()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        assert!(
            k_peak > 60 && (50.0..75.0).contains(&peak),
            "peak {peak} deg at {k_peak}%"
        );
    }
}
