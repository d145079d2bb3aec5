//! The end-to-end benchmark on one speed bin, and the muscle-redundancy solve on a synthetic
//! arm, each against independent numbers (libmujoco's own inverse dynamics and muscle forces).

mod common;

use musclebench::benchmark::{self, Options};
use musclebench::retarget::Reference;
use musclebench::sim::Model;
use musclebench::solve::{self, InverseOptions, Pipeline};

#[test]
fn one_bin_runs_end_to_end_with_finite_scores_and_the_same_bytes_twice() {
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &str| {
        let o = Options {
            models: vec!["mm240-2d".into()],
            bins: Some(vec!["Free".into()]),
            cycles: 2,
            out: dir.path().join(out),
            ..Options::default()
        };
        benchmark::run(&o, &|_| {}).unwrap()
    };
    let a = run("a");
    let mut scored = 0;
    for row in &a.table.rows {
        for cell in &row.pooled {
            if let (Some(rmse), Some(r)) = (cell.rmse, cell.r) {
                assert!(rmse.is_finite() && rmse >= 0.0, "{}: {rmse}", row.channel);
                assert!((-1.0..=1.0).contains(&r), "{}: {r}", row.channel);
                scored += 1;
            }
        }
    }
    // 3 joints and 5 EMG channels, for both pipelines.
    assert!(scored >= 14, "{scored}");
    assert_eq!(a.table.models, ["MM240-2D rigid", "MM240-2D elastic"]);
    run("b");
    for f in [
        "results.json",
        "results.csv",
        "table.md",
        "diagnostics.json",
        "activations.svg",
    ] {
        let (x, y) = (
            std::fs::read(dir.path().join("a").join(f)).unwrap(),
            std::fs::read(dir.path().join("b").join(f)).unwrap(),
        );
        if f == "diagnostics.json" {
            // Timings differ between runs; everything else must not.
            let strip = |b: &[u8]| {
                String::from_utf8_lossy(b)
                    .lines()
                    .filter(|l| !l.contains("_ms_per_frame"))
                    .collect::<Vec<_>>()
                    .join("\n")
            };
            assert_eq!(strip(&x), strip(&y), "{f}");
        } else {
            assert!(x == y, "{f} differs between identical runs");
        }
    }
    // An existing output folder is refused.
    let again = Options {
        models: vec!["mm240-2d".into()],
        bins: Some(vec!["Free".into()]),
        cycles: 2,
        out: dir.path().join("a"),
        ..Options::default()
    };
    let e = benchmark::run(&again, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("already exists"), "{e}");
}

#[test]
fn falisse2019_walks_its_own_angles_and_scores_its_emg() {
    let dir = tempfile::tempdir().unwrap();
    let o = Options {
        dataset: "falisse2019".into(),
        models: vec!["mm240-2d".into()],
        pipelines: Some(vec![Pipeline::Rigid]),
        cycles: 2,
        out: dir.path().join("falisse"),
        ..Options::default()
    };
    let out = benchmark::run(&o, &|_| {}).unwrap();
    assert_eq!(out.table.bins, ["Natural"]);
    let kind = |r: &musclebench::score::table::Row| r.kind;
    // The walk is built from the data's own sagittal means, so MM240-2D replays them: within
    // the 1.5 degrees the retargeting test allows.
    for row in out
        .table
        .rows
        .iter()
        .filter(|r| kind(r) == musclebench::score::table::Kind::Joint)
    {
        let rmse = row.pooled[0].rmse.unwrap();
        assert!(rmse < 1.5, "{}: {rmse} deg", row.channel);
    }
    // Its 14 EMG channels are all mapped and scored.
    let emg = out
        .table
        .rows
        .iter()
        .filter(|r| {
            kind(r) == musclebench::score::table::Kind::Muscle && r.pooled[0].rmse.is_some()
        })
        .count();
    assert_eq!(emg, 14, "EMG channels scored");
}

/// The synthetic arm with both muscles at `force` N, flexing both joints from (0.3, 1.2) rad at
/// a constant `acceleration` (rad/s^2) for 50 frames at 100 Hz.
fn arm_flexion(force: f64, acceleration: f64) -> Reference {
    let xml =
        common::SYNTHETIC_ARM.replace("lengthrange=", &format!("force=\"{force}\" lengthrange="));
    let model = Model::from_xml_str(&xml, "synthetic_arm").unwrap();
    let (n, fps) = (50, 100.0);
    let (mut qpos, mut qvel, mut qacc) = (vec![], vec![], vec![]);
    for k in 0..n {
        let t = k as f64 / fps;
        let q = 0.5 * acceleration * t * t;
        qpos.push(vec![0.3 + q, 1.2 + q]);
        qvel.push(vec![acceleration * t; 2]);
        qacc.push(vec![acceleration; 2]);
    }
    Reference {
        model,
        fps,
        cycle_frames: n,
        qpos,
        qvel,
        qacc,
        speed: 0.0,
        stride_time: 0.5,
        site_rmse: Default::default(),
        fit_site_rmse: 0.0,
        ground_error: (0.0, 0.0),
        fit_seconds_per_frame: 0.0,
        start: 0.0,
        lab: None,
        carry: None,
        ground: Vec::new(),
    }
}

#[test]
fn muscle_torques_reproduce_libmujocos_inverse_dynamics_when_the_muscles_can() {
    // The synthetic arm: a shoulder and an elbow muscle, both flexors. A slow flexion that
    // needs positive (flexing) torques at both joints, which the muscles can supply.
    // Explicit peak forces: at qpos0 the elbow flexor has no moment arm, so MuJoCo's default
    // force (scale / acc0) would be unbounded.
    // q = q0 + 0.2 t^2: acceleration 0.4 rad/s^2; the elbow flexed enough that its muscle is
    // short of passive tension.
    let reference = arm_flexion(200.0, 0.4);
    let (model, n) = (reference.model.clone(), reference.qpos.len());
    let options = InverseOptions {
        reserve_weight: 1e10,
        residual_weight: 1e10,
        ..Default::default()
    };
    let result = solve::inverse(&reference, Pipeline::Rigid, None, &options).unwrap();
    // libmujoco: the actuator forces at the solved activations against mj_inverse's torques.
    let mut d = model.make_data();
    let mut worst = 0.0_f64;
    for k in 0..n {
        let tau = d
            .inverse(&reference.qpos[k], &reference.qvel[k], &reference.qacc[k])
            .unwrap()
            .to_vec();
        assert!(
            tau.iter().all(|&t| t > 0.0),
            "the test motion must need flexing torques: {tau:?}"
        );
        d.set_kinematics(&reference.qpos[k], &reference.qvel[k])
            .unwrap();
        d.set_act(&result.activations[k]).unwrap();
        d.forward();
        for (a, b) in d.qfrc_actuator().iter().zip(&tau) {
            worst = worst.max((a - b).abs());
        }
        assert!(
            result.residuals[k].iter().all(|r| r.abs() < 1e-6),
            "{:?}",
            result.residuals[k]
        );
    }
    assert!(
        worst < 1e-6,
        "muscle torques differ from inverse dynamics by {worst} N m"
    );
}

#[test]
fn the_elastic_pipeline_reaches_the_rigid_tendon_solution_as_the_tendon_stiffens() {
    use musclebench::muscle::millard::{Millard, MillardParams};
    use musclebench::solve::ElasticMuscles;
    // Test-only parameters: the same Millard muscles with their tendon strain at Fiso scaled by
    // `compliance` (1 = OpenSim's 4.9%) and the stiffness there by its inverse, against OpenSim's rigid tendon
    // (ignore_tendon_compliance). Fiber and tendon lengths put the fibers near their optimum
    // over the motion (MTU lengths 0.17-0.21 m elbow, 0.10-0.11 m shoulder).
    let reference = arm_flexion(500.0, 10.0);
    let muscles = |compliance: f64, rigid: bool| {
        let make = |name: &str, lopt: f64, lts: f64| {
            let mut p = MillardParams::new(name, 500.0, lopt, lts, 0.0);
            let t = &mut p.curves.tendon_force_length;
            t.strain_at_one_norm_force *= compliance;
            t.stiffness_at_one_norm_force /= compliance;
            p.ignore_tendon_compliance = rigid;
            Millard::new(p).unwrap()
        };
        ElasticMuscles(vec![
            make("m_elbow", 0.12, 0.075),
            make("m_shoulder", 0.065, 0.04),
        ])
    };
    let options = InverseOptions {
        reserve_weight: 1e10,
        residual_weight: 1e10,
        ..Default::default()
    };
    let solve = |m: &ElasticMuscles| {
        let r = solve::inverse(&reference, Pipeline::Elastic, Some(m), &options).unwrap();
        assert!(r.failures.is_empty() && r.equilibrium_fallbacks == 0);
        r.activations
    };
    let rigid = solve(&muscles(1.0, true));
    // The motion needs real effort from both muscles.
    let peak = rigid.iter().flatten().fold(0.0_f64, |m, a| m.max(*a));
    assert!(peak > 0.2, "peak rigid-tendon activation {peak}");
    let gap = |compliance: f64| {
        let a = solve(&muscles(compliance, false));
        // Frames 2.. (the first two settle the fiber states from the static equilibrium).
        (2..a.len())
            .flat_map(|f| (0..2).map(move |m| (f, m)))
            .map(|(f, m)| (a[f][m] - rigid[f][m]).abs())
            .fold(0.0, f64::max)
    };
    let (normal, stiff, stiffer) = (gap(1.0), gap(3e-3), gap(3e-4));
    // The elastic tendon is visibly different (where the rigid solve drops at its deactivation
    // bound, it bursts instead); stiffening it closes the gap, down to the fiber integration's
    // default accuracy (1e-3 local error per step, several steps a frame). That floor is noisy:
    // round-off changes in the curves moved the stiffest gap between 0.0017 and 0.0069 (at the
    // frame beside the compliant tendon's burst), and advancing the states by the tangent
    // instead of a fresh integration moved the two stiff gaps from (0.0015, 0.0067) to
    // (0.0060, 0.0020); so both are held to the same floor, not ordered.
    assert!(normal > 0.1, "compliant tendon gap {normal}");
    assert!(stiff < 1e-2, "stiff tendon gap {stiff}");
    assert!(stiffer < 1e-2, "stiffer tendon gap {stiffer}");
    assert!(
        stiff.max(stiffer) < 0.02 * normal,
        "gaps {normal} {stiff} {stiffer}"
    );
}

#[test]
fn the_qp_converges_on_every_frame_of_a_3d_walk_with_contacts() {
    // MM240-3D's Free walk, one cycle, rigid pipeline: contact forces (weakly regularised)
    // beside 240 muscles make the QP's dual system ill-conditioned. Before its refinement step
    // the active set cycled to the iteration limit on 19 of these 50 frames.
    use musclebench::{models, retarget};
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let model = Model::from_file(models::resolve("mm240-3d").unwrap()).unwrap();
    let weights = retarget::fit::read_match(retarget::fit::DEFAULT_MATCH, "default").unwrap();
    let reference = retarget::walk_reference(&model, &model, &bin, 1, 50, &weights).unwrap();
    let r = solve::inverse(
        &reference,
        Pipeline::Rigid,
        None,
        &InverseOptions::default(),
    )
    .unwrap();
    assert_eq!(r.activations.len(), 50);
    assert!(
        r.failures.is_empty(),
        "QP failures on frames {:?}",
        r.failures
    );
    // Converged means the box-constrained optimum: every activation within its bounds.
    assert!(
        r.activations
            .iter()
            .flatten()
            .all(|a| (0.0..=1.0).contains(a))
    );
}

#[test]
fn one_and_two_threads_give_the_same_bytes() {
    // The elastic secants run in parallel over muscles inside each frame, the solves in
    // parallel over bins and pipelines: neither may change a result.
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: usize| {
        let out = dir.path().join(format!("t{threads}"));
        let o = Options {
            models: vec!["mm240-2d".into()],
            bins: Some(vec!["Free".into()]),
            cycles: 2,
            frames_per_cycle: 50,
            out: out.clone(),
            ..Options::default()
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| benchmark::run(&o, &|_| {}).unwrap());
        std::fs::read(out.join("results.csv")).unwrap()
    };
    assert_eq!(run(1), run(2));
}
