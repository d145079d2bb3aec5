//! Bootstrap intervals and the paired test on rollouts with known cycles (synthetic, named so)
//! around the real Schwartz 2008 Free-speed knee curve: every expected value is by hand.

use std::collections::BTreeMap;

use musclebench::io::schwartz2008;
use musclebench::score::map::{ChannelMap, JointMap};
use musclebench::score::table::{self, Rollout, Waveforms};

/// A rollout whose knee cycles are the human mean (degrees) plus `offset` + each of `noise`.
fn rollout(label: &str, human_deg: &[f64], offset: f64, noise: &[f64]) -> Rollout {
    let pct: Vec<f64> = (0..human_deg.len()).map(|k| 2.0 * k as f64).collect();
    let cycles: Vec<Vec<f64>> = noise
        .iter()
        .map(|d| {
            human_deg
                .iter()
                .map(|h| (h + offset + d).to_radians())
                .collect()
        })
        .collect();
    let n = cycles.len() as f64;
    let mean = (0..pct.len())
        .map(|k| cycles.iter().map(|c| c[k]).sum::<f64>() / n)
        .collect();
    let w = Waveforms {
        pct_gait: pct,
        series: BTreeMap::from([("knee_angle_r".to_string(), mean)]),
        cycles: BTreeMap::from([("knee_angle_r".to_string(), cycles)]),
    };
    Rollout {
        label: label.into(),
        bins: BTreeMap::from([("Free".to_string(), w)]),
    }
}

#[test]
fn intervals_and_paired_tests_behave_as_computed_by_hand() {
    let data = schwartz2008::load().unwrap();
    let free = data.bins.iter().find(|b| b.name == "Free").unwrap();
    let knee: Vec<f64> = free.angles["Knee Flex/Extension"]
        .mean
        .iter()
        .map(|v| v.to_degrees())
        .collect();
    let map = ChannelMap {
        joints: BTreeMap::from([(
            "Knee Flex/Extension".to_string(),
            JointMap {
                coordinate: "knee_angle_r".into(),
                sign: 1.0,
            },
        )]),
        ..Default::default()
    };
    let noise = [-1.5, -0.5, 0.5, 1.5, -1.5, -0.5, 0.5, 1.5];
    let models = [
        rollout("flat_offset_2", &knee, 2.0, &[0.0; 8]),
        rollout("noisy_offset_2", &knee, 2.0, &noise),
        rollout("noisy_offset_6", &knee, 6.0, &noise),
        rollout("flat_offset_2_copy", &knee, 2.0, &[0.0; 8]),
    ];
    let t = table::score(std::slice::from_ref(free), &models, &map).unwrap();
    let row = &t.rows[0];
    // Identical cycles: every resample is the same, the interval is the point, 2 deg and r = 1.
    let flat = row.intervals[0].unwrap();
    assert!(
        (flat.rmse.lo - 2.0).abs() < 1e-9 && (flat.rmse.hi - 2.0).abs() < 1e-9,
        "{flat:?}"
    );
    assert!((flat.r.unwrap().lo - 1.0).abs() < 1e-12);
    assert_eq!(flat.cycles, 8);
    // Noisy cycles with mean offset 2: the interval has width and holds the point estimate; a
    // resampled mean offset lies in [0.5, 3.5], so RMSE does too.
    let noisy = row.intervals[1].unwrap();
    let point = row.pooled[1].rmse.unwrap();
    assert!((point - 2.0).abs() < 1e-9);
    assert!(
        noisy.rmse.lo < point
            && point < noisy.rmse.hi
            && noisy.rmse.lo >= 0.5
            && noisy.rmse.hi <= 3.5,
        "{noisy:?}"
    );
    // Paired tests against the first model: a copy differs by exactly 0 (p = 1); an offset of
    // 6 against 2 differs by 4 deg on every resample (p = 0).
    let copy = row.paired[3].unwrap();
    assert_eq!((copy.rmse_difference, copy.rmse_p), (0.0, 1.0));
    let far = row.paired[2].unwrap();
    assert!(
        (far.rmse_difference - 4.0).abs() < 1e-9 && far.rmse_p == 0.0,
        "{far:?}"
    );
    assert!(row.paired[0].is_none());
    // Same inputs, same intervals.
    let again = table::score(std::slice::from_ref(free), &models, &map).unwrap();
    assert_eq!(again.rows[0].intervals, row.intervals);
}
