//! The `opensim-so` pipeline against OpenSim 4.6's own StaticOptimization, on the same model,
//! trial and loads: a recorded trial of a user data set run as recorded (`compare --dataset`),
//! the model converted from the trial's `.osim` by `mjcf from-osim`. OpenSim's numbers are in
//! tests/data/opensim-4.6/*_so.csv, written by `benches/peers/opensim_so.py --compact` (its
//! docstring says how; the trial's IK at 6 Hz, CoordinateActuators of optimal force 1 on every
//! free coordinate).

mod common;
use common::opensim::{pearson, read_csv, run_trial};
use common::{opensim_reference, shared_data};

use musclebench::benchmark::Solver;
use musclebench::solve::{Curves, Pipeline};

/// Runs the data set on `osim` with the opensim-so pipeline (per frame): its activation and
/// force tables.
fn run_so(
    dir: &std::path::Path,
    dataset: &std::path::Path,
    osim: &std::path::Path,
) -> (
    std::collections::BTreeMap<String, Vec<f64>>,
    std::collections::BTreeMap<String, Vec<f64>>,
) {
    run_trial(
        dir,
        dataset,
        osim,
        Pipeline::OpenSimSo,
        Solver::Frame,
        Curves::Millard2012,
    )
}

/// Every muscle within `rmse` of OpenSim, r >= `r_min` for every muscle OpenSim activates above
/// 0.05, and every joint reserve within `reserve` N m, on the frames where OpenSim's optimizer
/// converged. Returns the worst RMSE, the lowest r and the largest reserve gap.
fn conforms(
    ours: &std::collections::BTreeMap<String, Vec<f64>>,
    forces: &std::collections::BTreeMap<String, Vec<f64>>,
    opensim: &std::collections::BTreeMap<String, Vec<f64>>,
) -> (f64, f64, f64) {
    let t = &ours["time"];
    // OpenSim's frames at ours (its times carry a -5e-7 s offset from its spline grid).
    let pick: Vec<usize> = t
        .iter()
        .map(|&x| {
            (0..opensim["time"].len())
                .min_by(|&a, &b| {
                    (opensim["time"][a] - x)
                        .abs()
                        .total_cmp(&(opensim["time"][b] - x).abs())
                })
                .unwrap()
        })
        .collect();
    let frames: Vec<(usize, usize)> = pick
        .iter()
        .enumerate()
        .filter(|&(k, &o)| {
            (opensim["time"][o] - t[k]).abs() < 1e-5 && opensim["converged"][o] == 1.0
        })
        .map(|(k, &o)| (k, o))
        .collect();
    assert!(
        frames.len() > t.len() / 3,
        "{} of {} frames compared",
        frames.len(),
        t.len()
    );
    let (mut worst_rmse, mut lowest_r, mut worst_reserve) = (0.0_f64, 1.0_f64, 0.0_f64);
    for (name, col) in opensim {
        if let Some(muscle) = name.strip_prefix("a:") {
            let a: Vec<f64> = frames.iter().map(|&(k, _)| ours[muscle][k]).collect();
            let b: Vec<f64> = frames.iter().map(|&(_, o)| col[o]).collect();
            let rmse = (a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f64>()
                / a.len() as f64)
                .sqrt();
            worst_rmse = worst_rmse.max(rmse);
            if b.iter().any(|&v| v > 0.05) {
                lowest_r = lowest_r.min(pearson(&a, &b));
            }
        }
        if let Some(actuator) = name
            .strip_prefix("f:")
            .filter(|n| n.starts_with("reserve_"))
        {
            for &(k, o) in &frames {
                worst_reserve = worst_reserve.max((forces[actuator][k] - col[o]).abs());
            }
        }
    }
    (worst_rmse, lowest_r, worst_reserve)
}

#[test]
fn opensim_so_reproduces_opensims_static_optimization_on_subject01() {
    // The README's worked example as committed: its TOML and OpenSim's example ExternalLoads
    // (`ground_force_*` on calcn_r, `1_ground_force_*` on calcn_l, all in ground), with paths
    // relative to them into ../shared.
    let example = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/examples/subject01");
    let dir = tempfile::tempdir().unwrap();
    let osim = shared_data("opensim-models/Gait10dof18musc/subject01.osim");
    let (ours, forces) = run_so(dir.path(), &example.join("walk.toml"), &osim);
    let opensim = read_csv(&opensim_reference("subject01_walk_so.csv"));
    assert_eq!(ours["time"].len(), 151, "every IK frame is solved");
    let (rmse, r, reserve) = conforms(&ours, &forces, &opensim);
    // The targets: RMSE <= 0.02, r >= 0.98, reserves within 1 N m.
    assert!(rmse <= 0.02, "worst activation RMSE {rmse}");
    assert!(r >= 0.98, "lowest r {r}");
    assert!(reserve <= 1.0, "largest reserve gap {reserve} N m");
}

#[test]
fn opensim_so_follows_opensim_on_arnolds_subject02_where_opensim_solved() {
    // The second case: Arnold 2010's family (19 muscles, pennated, wrapping; 35 coordinates,
    // the subtalar and mtp joints locked in the .osim and so constant in the IK, which the
    // recorded trial then holds), its own ExternalLoads file, IK with OpenSim 4 path labels.
    // OpenSim's IPOPT fails or stops short on 375 of 679 frames (its log, and its own problem
    // solved exactly from its moment arms, muscle forces and inverse dynamics: see the peer);
    // the committed copy keeps the 304 frames it solved (299 of them inside the loads' span).
    let a = |f: &str| shared_data(&format!("mocopaper/ArnoldSubject02Walk3/{f}"));
    let dir = tempfile::tempdir().unwrap();
    let toml = format!(
        "[angles]\n\"Knee Flex/Extension\" = {{ column = \"knee_angle_r\" }}\n\
         [[trial]]\nik = \"{}\"\nexternal_loads = \"{}\"\nbin = \"Free\"\n",
        a("subject02_walk3_ik_solution.mot").display(),
        a("external_loads.xml").display()
    );
    let dataset = dir.path().join("walk.toml");
    std::fs::write(&dataset, toml).unwrap();
    let (ours, forces) = run_so(dir.path(), &dataset, &a("subject02.osim"));
    let opensim = read_csv(&opensim_reference("subject02_walk3_so.csv"));
    let (rmse, r, reserve) = conforms(&ours, &forces, &opensim);
    // Shapes agree as on subject01; magnitudes less closely: the converted medial
    // gastrocnemius, whose path crosses two wraps on one segment, is up to 4 mm long of
    // OpenSim's where the knee and ankle flex together, which moves its force by up to 15% on
    // the steep limb of its force-length curve, and with it the tibialis anterior's
    // co-contraction that balances the ankle (docs/opensim.md).
    assert!(r >= 0.98, "lowest r {r}");
    assert!(rmse <= 0.06, "worst activation RMSE {rmse}");
    assert!(reserve <= 5.0, "largest reserve gap {reserve} N m");
}
