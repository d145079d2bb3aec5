//! The trajectory solve (direct collocation on IPOPT) on a real walk retargeted onto MM240-2D:
//! what it returns obeys OpenSim's activation dynamics between frames, balances the joints as
//! well as the per-frame QP does, and bad problems get one clear error.

use musclebench::retarget::{self, fit};
use musclebench::solve::{self, InverseOptions, Pipeline, TrajectoryOptions};
use musclebench::{models, sim::Model};

fn model(name: &str) -> Model {
    Model::from_file(models::resolve(name).unwrap()).unwrap()
}

/// The first `frames` frames of the Schwartz 2008 Free walk on MM240-2D.
fn walk(frames: usize) -> retarget::Reference {
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let weights = fit::read_match(fit::DEFAULT_MATCH, "default").unwrap();
    let mut r = retarget::walk_reference(
        &model("mm240-3d"),
        &model("mm240-2d"),
        &bin,
        1,
        100,
        &weights,
    )
    .unwrap();
    for v in [&mut r.qpos, &mut r.qvel, &mut r.qacc] {
        v.truncate(frames);
    }
    r
}

/// The trajectory solve of `r` with `pipeline`, the ground solved for, not periodic.
fn trajectory(
    r: &retarget::Reference,
    pipeline: Pipeline,
) -> Result<solve::InverseResult, solve::SolveError> {
    let options = InverseOptions::default();
    let settings = TrajectoryOptions::default();
    solve::trajectory(r, pipeline, None, &options, None, None, &settings)
}

#[test]
fn a_rigid_trajectory_follows_opensims_activation_dynamics_and_balances_the_joints() {
    let r = walk(12);
    let options = InverseOptions::default();
    let elastic = musclebench::solve::ElasticMuscles::of(&r.model).unwrap();
    let t = trajectory(&r, Pipeline::Rigid).unwrap();
    let report = t.trajectory.as_ref().unwrap();
    assert!(report.solved, "IPOPT: {}", report.status);
    assert!(report.max_violation < 1e-5, "{}", report.max_violation);
    assert_eq!(t.activations.len(), 12);
    // Between frames, the trapezoidal rule on OpenSim's calcActivationDerivative at the
    // reported excitations, with each muscle's own time constants (MuJoCo's dynprm), gives the
    // next activation.
    let h = 1.0 / r.fps;
    let tau: Vec<[f64; 2]> = r
        .model
        .index()
        .muscles()
        .iter()
        .map(|&a| {
            let p = r.model.muscle_params(a).unwrap();
            [p.dynprm[0], p.dynprm[1]]
        })
        .collect();
    assert_eq!(tau.len(), elastic.0.len());
    let mut worst: f64 = 0.0;
    for f in 0..11 {
        for (m, tau) in tau.iter().enumerate() {
            let rate = |g: usize| {
                // A rigid activation may sit below the Millard minimum; its rate is the same
                // closed form without the clamp.
                let (a, u) = (t.activations[g][m], t.excitations[g][m]);
                let s = 0.5 + 1.5 * a;
                let t = if u > a { tau[0] * s } else { tau[1] / s };
                (u - a) / t
            };
            let step = t.activations[f + 1][m] - t.activations[f][m];
            worst = worst.max((step - 0.5 * h * (rate(f) + rate(f + 1))).abs());
        }
    }
    assert!(worst < 1e-4, "activation dynamics off by {worst}");
    // The per-frame QP balances every joint of this walk without reserves; the whole-motion
    // solve must too (its activation dynamics are the same, only discretised otherwise).
    let per_frame = solve::inverse(&r, Pipeline::Rigid, None, &options).unwrap();
    let reserve = |res: &solve::InverseResult| {
        res.residuals
            .iter()
            .flat_map(|row| row.iter().zip(&res.root_rows))
            .filter(|(_, root)| !**root)
            .fold(0.0_f64, |a, (v, _)| a.max(v.abs()))
    };
    assert!(reserve(&per_frame) < 0.5, "{}", reserve(&per_frame));
    assert!(reserve(&t) < 0.5, "trajectory reserve {}", reserve(&t));
    // Root residuals: the ground does what it can at each frame, alike in both.
    for (a, b) in t.residuals.iter().zip(&per_frame.residuals) {
        for ((x, y), root) in a.iter().zip(b).zip(&t.root_rows) {
            if *root {
                assert!(
                    (x - y).abs() < 1.0 + 0.05 * y.abs(),
                    "root residual {x} vs {y}"
                );
            }
        }
    }
}

#[test]
fn a_trajectory_needs_one_interval_and_refuses_static_optimization() {
    let e = trajectory(&walk(1), Pipeline::Rigid)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("at least two frames") && e.contains("has 1"),
        "{e}"
    );
    let e = trajectory(&walk(3), Pipeline::OpenSimSo)
        .unwrap_err()
        .to_string();
    assert!(e.contains("static optimization"), "{e}");
}

#[test]
fn a_solve_ipopt_does_not_finish_marks_its_row_failed_with_the_status_and_the_worst_row() {
    let r = walk(12);
    let settings = TrajectoryOptions {
        max_iterations: 2,
        ..TrajectoryOptions::default()
    };
    let options = InverseOptions::default();
    let t = solve::trajectory(&r, Pipeline::Rigid, None, &options, None, None, &settings).unwrap();
    let report = t.trajectory.as_ref().unwrap();
    assert!(!report.solved);
    assert_eq!(report.status, "Maximum_Iterations_Exceeded");
    assert_eq!(report.iterations, 2);
    // Every frame is marked failed, never scored as if solved.
    assert_eq!(t.failures, (0..12).collect::<Vec<_>>());
    // Two iterations from the start leave the balance or a defect visibly open, and the report
    // names that row.
    assert!(report.max_violation > 1e-6, "{}", report.max_violation);
    assert!(
        report.worst_row.contains("at node") || report.worst_row.contains("between nodes"),
        "{}",
        report.worst_row
    );
}
