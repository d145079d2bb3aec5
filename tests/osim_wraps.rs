//! Wraps of converted OpenSim models against OpenSim 4.6's sweeps (tests/data/opensim-4.6):
//! where OpenSim's own reported length departs from its path (two wraps on one segment), and
//! the side sites the converter's port of OpenSim's quadrant rule chooses.

use std::collections::BTreeMap;

mod common;
use common::{opensim_reference as reference, shared_data as shared};

use musclebench::mjcf::from_osim::{self, per_muscle};

/// Rajagopal2016's gluteus maximus 1 wraps its pelvic cylinder on the side OpenSim's quadrant
/// asks, which is the longer one. With every quadrant left to MuJoCo's shorter way it is 1.8 / 9.5
/// mm off; the converter's check against OpenSim's rule gives its segment a side site (and no
/// other muscle's: on iliacus's and psoas's brim cylinders a side site was 150-170 mm off).
#[test]
fn opensims_quadrant_rule_gives_gluteus_maximus_1_its_side_site() {
    let osim = shared("opensim-models/Rajagopal/Rajagopal2016.osim");
    let shorter = opensim_convert::convert::Options {
        shorter_side: true,
        ..Default::default()
    };
    let c = from_osim::from_osim_with(&osim, &shorter).unwrap();
    let rows = per_muscle(&from_osim::validate(&c, &reference("Rajagopal2016_paths.csv")).unwrap());
    for side in ["r", "l"] {
        let (_, l, r) = rows
            .iter()
            .find(|(m, _, _)| *m == format!("glmax1_{side}"))
            .unwrap();
        assert!(*l > 1e-3 && *r > 5e-3, "glmax1_{side}: {l} m, {r} m");
    }
    let c = from_osim::from_osim(&osim).unwrap();
    let sided: Vec<&String> = c
        .conversion
        .notes
        .iter()
        .filter(|n| n.contains("has its OpenSim quadrant enforced by a MuJoCo side site"))
        .collect();
    assert_eq!(sided.len(), 2, "{sided:?}");
    for side in ["r", "l"] {
        assert!(
            sided.iter().any(
                |n| n.starts_with(&format!("wrap `Gmax1_at_pelvis_{side}` of `glmax1_{side}`"))
            ),
            "{sided:?}"
        );
    }
}

/// OpenSim's `getLength` is the length of its own path (`path_length` in the sweep) except where
/// a path wraps over two objects: the gastrocnemii, up to 6.3 mm shorter. There OpenSim's moment
/// arms, integrated over the knee, follow the path's length and not getLength.
#[test]
fn opensim_reports_a_length_off_its_own_path_only_for_two_wrap_paths() {
    let text = std::fs::read_to_string(reference("Rajagopal2016_paths.csv")).unwrap();
    let mut gap: BTreeMap<String, f64> = BTreeMap::new();
    let mut knee: Vec<[f64; 4]> = Vec::new(); // value, length, moment arm, path length
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.trim_end().split(',').collect();
        let [v, l, r, p] = [1, 3, 4, 5].map(|i| c[i].parse::<f64>().unwrap());
        let g = gap.entry(c[2].to_owned()).or_default();
        *g = g.max((l - p).abs());
        if c[0] == "knee_angle_r" && c[2] == "gasmed_r" {
            knee.push([v, l, r, p]);
        }
    }
    let off: Vec<&str> = gap
        .iter()
        .filter(|(_, g)| **g > 1e-9)
        .map(|(m, _)| m.as_str())
        .collect();
    assert_eq!(off, ["gaslat_l", "gaslat_r", "gasmed_l", "gasmed_r"]);
    assert!(gap["gasmed_r"] > 6e-3 && gap["gaslat_r"] > 2e-3, "{gap:?}");
    // Trapezoid rule on the moment arm (-dL/dq) between successive samples, against the change
    // of each length over the first two intervals (knee 0-24 deg, where the condyles wrap).
    let step = |i: usize, col: usize| knee[i + 1][col] - knee[i][col];
    for i in 0..2 {
        let integral = -0.5 * (knee[i][2] + knee[i + 1][2]) * step(i, 0);
        assert!((step(i, 3) - integral).abs() < 2e-4, "interval {i}");
        assert!((step(i, 1) - integral).abs() > 1e-3, "interval {i}");
    }
}
