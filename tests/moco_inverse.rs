//! The elastic trajectory solve against OpenSim Moco's MocoInverse (OpenSim 4.6) on the same
//! model, trial and loads: subject01's walk on Gait10dof18musc, every tendon compliant. Moco's
//! numbers are in tests/data/opensim-4.6/subject01_walk_moco_inverse.csv, written by
//! `benches/peers/opensim_moco_inverse.py` (its docstring says how: DeGrooteFregly2016 muscles
//! with implicit tendon dynamics, the IK's own frames as the mesh, the sum of squared
//! activations minimised, reserves at 1 N m optimal force, the trajectory solve's default price).

mod common;
use common::opensim::{pearson, read_csv, run_trial};
use common::{opensim_reference, shared_data};

use musclebench::benchmark::Solver;
use musclebench::solve::Pipeline;

#[test]
#[ignore = "r >= 0.9 is reached for 9 of the 18 muscles (issue #21, docs/method.md)"]
fn elastic_trajectory_follows_moco_inverse_on_subject01() {
    let example = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/examples/subject01");
    let dir = tempfile::tempdir().unwrap();
    let osim = shared_data("opensim-models/Gait10dof18musc/subject01.osim");
    let (ours, _) = run_trial(
        dir.path(),
        &example.join("walk.toml"),
        &osim,
        Pipeline::Elastic,
        Solver::Trajectory,
    );
    let moco = read_csv(&opensim_reference("subject01_walk_moco_inverse.csv"));
    // Moco's mesh points at our frames (both on the IK's 60 Hz grid).
    let frames: Vec<(usize, usize)> = ours["time"]
        .iter()
        .enumerate()
        .filter_map(|(k, &t)| {
            moco["time"]
                .iter()
                .position(|&m| (m - t).abs() < 1e-4)
                .map(|o| (k, o))
        })
        .collect();
    assert!(frames.len() >= 140, "{} frames in common", frames.len());
    let mut report = Vec::new();
    let mut lowest = 1.0_f64;
    for (name, col) in &moco {
        let Some(muscle) = name.strip_prefix("a:") else {
            continue;
        };
        let b: Vec<f64> = frames.iter().map(|&(_, o)| col[o]).collect();
        if !b.iter().any(|&v| v > 0.05) {
            continue;
        }
        let a: Vec<f64> = frames.iter().map(|&(k, _)| ours[muscle][k]).collect();
        let r = pearson(&a, &b);
        report.push(format!("{muscle} {r:.2}"));
        lowest = lowest.min(r);
    }
    eprintln!("r against MocoInverse: {}", report.join(", "));
    // The target: r >= 0.9 for every muscle MocoInverse activates above 0.05.
    assert!(lowest >= 0.9, "{}", report.join(", "));
}
