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
        pipelines: vec![Pipeline::Rigid],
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

#[test]
fn muscle_torques_reproduce_libmujocos_inverse_dynamics_when_the_muscles_can() {
    // The synthetic arm: a shoulder and an elbow muscle, both flexors. A slow flexion that
    // needs positive (flexing) torques at both joints, which the muscles can supply.
    // Explicit peak forces: at qpos0 the elbow flexor has no moment arm, so MuJoCo's default
    // force (scale / acc0) would be unbounded.
    let xml = common::SYNTHETIC_ARM.replace("lengthrange=", "force=\"200\" lengthrange=");
    let model = Model::from_xml_str(&xml, "synthetic_arm").unwrap();
    let n = 50;
    let (fps, mut qpos, mut qvel, mut qacc) = (100.0, vec![], vec![], vec![]);
    for k in 0..n {
        let t = k as f64 / fps;
        // q = q0 + 0.2 t^2: acceleration 0.4 rad/s^2; the elbow flexed enough that its
        // muscle is short of passive tension.
        qpos.push(vec![0.3 + 0.2 * t * t, 1.2 + 0.2 * t * t]);
        qvel.push(vec![0.4 * t, 0.4 * t]);
        qacc.push(vec![0.4, 0.4]);
    }
    let reference = Reference {
        model: model.clone(),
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
    };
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
