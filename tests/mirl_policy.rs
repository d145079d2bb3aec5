//! Trained policies as `compare`'s `policy` pipeline (feature `rl`): Stable-Baselines3 exports
//! act as SB3 itself predicts, and a rollout is scored with the solvers' results.
#![cfg(feature = "rl")]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use musclebench::benchmark::{self, Options};
use musclebench::mirl::rollout::{LoadedPolicy, policy_result};
use musclebench::mirl::{
    ActionScale, EnvOptions, ImitationEnv, PolicySpec, RewardConfig, RewardKind, Shared,
};
use musclebench::retarget::{self, Reference};
use musclebench::sim::Model;
use musclebench::solve::Pipeline;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/sb3")
        .join(name)
}

fn expected() -> serde_json::Value {
    let text = std::fs::read_to_string(fixture("expected.json")).expect("expected.json");
    serde_json::from_str(&text).expect("json")
}

fn rows(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect()
        })
        .collect()
}

/// Free walking on MM240-2D, two cycles, as `compare` builds it.
fn free_walk(model: &Model) -> Reference {
    let source = Model::from_file(musclebench::models::resolve("mm240-3d").unwrap()).unwrap();
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let weights =
        retarget::fit::read_match(retarget::fit::DEFAULT_MATCH, "default match table").unwrap();
    retarget::walk_reference(&source, model, &bin, 2, 100, &weights).unwrap()
}

fn mm240_2d() -> Model {
    Model::from_file(musclebench::models::resolve("mm240-2d").unwrap()).unwrap()
}

/// benches/peers/sb3_policy.py wrote each policy's `predict` (SB3 2.9.2 with its own clipping
/// for PPO and unscaling for SAC) for four observations: the exports must give the same
/// excitations once the action scale is applied and the environment's clamp to [0, 1].
#[test]
fn stable_baselines3_exports_act_as_sb3_predicts() {
    let e = expected();
    let observations = rows(&e["observations"]);
    let n = e["action_size"].as_u64().unwrap() as usize;
    for (name, scale) in [("ppo", ActionScale::Unit), ("sac", ActionScale::Symmetric)] {
        let policy = LoadedPolicy::load_scaled(&fixture(&format!("{name}.pt")), scale).unwrap();
        let predicted = rows(&e[format!("{name}_predict").as_str()]);
        let mut out = vec![0.0; n];
        let mut moved = 0usize;
        for (obs, want) in observations.iter().zip(&predicted) {
            policy.act(obs, &mut out).unwrap();
            for (k, (a, w)) in out.iter().zip(want).enumerate() {
                let a = a.clamp(0.0, 1.0);
                assert!((a - w).abs() < 1e-5, "{name} action {k}: {a} vs SB3's {w}");
                moved += usize::from(*w > 0.0 && *w < 1.0);
            }
        }
        // Not all clipped: the comparison sees the network, not only the bounds.
        assert!(moved > n, "{name}: {moved} unclipped actions");
    }
}

/// The policy pipeline's rollout starts in the reference's first state and applies the policy
/// to the environment's observation; an untrained policy cannot walk, so it falls before the
/// reference ends, and that is what its result says (no reserves carry it).
#[test]
fn a_rollout_records_what_the_policy_did_until_it_fell() {
    let model = mm240_2d();
    let reference = free_walk(&model);
    let spec = PolicySpec::resolve(&fixture("ppo.pt"), ActionScale::Unit, false).unwrap();
    let r = policy_result(&reference, &spec, None).unwrap();
    let track = r.track.as_ref().unwrap();
    let frames = r.activations.len();
    assert!(track.fell, "an untrained policy walked");
    assert!(
        frames > 1 && frames < reference.qpos.len(),
        "{frames} frames"
    );
    assert_eq!(track.qpos.len(), frames);
    assert_eq!(r.excitations.len(), frames);
    assert!((track.completed_s - (frames - 1) as f64 / reference.fps).abs() < 1e-12);
    // Frame 0 is the reference's state, with the muscles at rest.
    assert_eq!(track.qpos[0], reference.qpos[0]);
    assert!(r.activations[0].iter().all(|&a| a == 0.0));
    // The first excitations are the policy's for the first observation.
    let options = EnvOptions::new(RewardConfig::paper(RewardKind::MuscleMimic));
    let shared = Shared::new(reference.clone(), None, options).unwrap();
    let mut env = ImitationEnv::new(Arc::clone(&shared), 0);
    let mut obs = vec![0.0; shared.obs_size];
    env.reset_at(0, &mut obs).unwrap();
    let mut u = vec![0.0; shared.muscles.len()];
    LoadedPolicy::load(&fixture("ppo.pt"))
        .unwrap()
        .act(&obs, &mut u)
        .unwrap();
    for (k, (a, b)) in r.excitations[0].iter().zip(&u).enumerate() {
        assert_eq!(*a, b.clamp(0.0, 1.0), "muscle {k}");
    }
    // A policy has no reserves or residuals.
    assert!(r.residuals.iter().all(Vec::is_empty));
    assert_eq!(r.pipeline, Pipeline::Rigid);
}

/// A policy of another observation layout (here MM240-3D's environment) is refused, naming the
/// file and the sizes.
#[test]
fn a_policy_of_another_model_is_refused() {
    let model = Model::from_file(musclebench::models::resolve("mm240-3d").unwrap()).unwrap();
    let reference = free_walk(&model);
    let spec = PolicySpec::resolve(&fixture("ppo.pt"), ActionScale::Unit, false).unwrap();
    let message = match policy_result(&reference, &spec, None) {
        Ok(_) => panic!("MM240-2D's policy ran on MM240-3D"),
        Err(e) => e.to_string(),
    };
    assert!(
        message.contains("ppo.pt") && message.contains("observations of"),
        "{message}"
    );
    let missing = PolicySpec::resolve(Path::new("no/such/policy.pt"), ActionScale::Unit, false);
    assert!(missing.is_err_and(|e| e.to_string().contains("no/such/policy.pt")));
}

/// `compare` runs the policy next to the solvers: the same model, bin and reference, one more
/// pipeline in the diagnostics, scored as a tracking run is (its complete gait cycles, and a
/// warning where it completed none); a policy for a model the run does not have is refused.
#[test]
fn compare_runs_a_policy_as_a_pipeline() {
    let dir = tempfile::tempdir().unwrap();
    let mut scored_branches = Vec::new();
    for (file, actions) in [
        ("sac.pt", ActionScale::Symmetric),
        ("ppo.pt", ActionScale::Unit),
    ] {
        let spec = PolicySpec::resolve(&fixture(file), actions, false).unwrap();
        let options = Options {
            models: vec!["mm240-2d".into()],
            pipelines: Some(vec![Pipeline::Rigid]),
            bins: Some(vec!["Free".into()]),
            cycles: 2,
            out: dir.path().join(file),
            policies: vec![("mm240-2d".into(), spec.clone())],
            ..Options::default()
        };
        let outcome = benchmark::run(&options, &|_| {}).unwrap();
        let names: Vec<(&str, &str)> = outcome
            .diagnostics
            .iter()
            .map(|d| (d.pipeline.as_str(), d.bin.as_str()))
            .collect();
        assert_eq!(names, [("rigid", "Free"), ("policy", "Free")]);
        let policy = &outcome.diagnostics[1];
        // Untrained: it falls before the two cycles end, and nothing holds it up.
        assert_eq!(policy.fell, Some(true), "{file}");
        let done = policy.completed_s.unwrap();
        assert!(done < policy.reference_s.unwrap(), "{file}");
        assert_eq!(policy.reserve_rms, 0.0);
        assert!(policy.mean_vertical_grf_bw.is_finite());
        // Scored on its complete cycles: a cycle is complete with the next one's first frame.
        let complete = done + 1e-9 >= policy.stride_time_s;
        let at = outcome
            .table
            .models
            .iter()
            .position(|m| m == "MM240-2D policy")
            .expect("the policy's column");
        let pooled = &outcome.table.pooled_muscles[at];
        let warned = outcome
            .table
            .warnings
            .iter()
            .any(|w| w.contains("MM240-2D policy") && w.contains("Free"));
        assert_eq!(pooled.rmse.is_some_and(f64::is_finite), complete, "{file}");
        assert_eq!(warned, !complete, "{file}: {:?}", outcome.table.warnings);
        assert!(outcome.table.pooled_muscles[0].rmse.is_some());
        scored_branches.push(complete);

        let wrong = Options {
            policies: vec![("mm240-3d".into(), spec)],
            out: dir.path().join("wrong"),
            ..options
        };
        let message = benchmark::run(&wrong, &|_| {}).unwrap_err().to_string();
        assert!(
            message.contains(file) && message.contains("mm240-3d"),
            "{message}"
        );
        assert!(!dir.path().join("wrong").exists());
    }
    eprintln!("complete cycles scored (SAC, PPO): {scored_branches:?}");
}

/// `mirl rollout`'s CSV holds each completed gait cycle, 0..100 %, and `compare score` reads it;
/// its first row is the reference's first state. A rollout that completes no cycle is an error
/// and writes nothing.
#[test]
fn rollout_csvs_hold_complete_cycles_that_compare_scores() {
    let model = mm240_2d();
    let reference = free_walk(&model);
    let options = EnvOptions::new(RewardConfig::paper(RewardKind::MuscleMimic));
    let shared = Shared::new(reference.clone(), None, options).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut written = 0;
    for (file, actions) in [
        ("sac.pt", ActionScale::Symmetric),
        ("ppo.pt", ActionScale::Unit),
    ] {
        let policy = LoadedPolicy::load_scaled(&fixture(file), actions).unwrap();
        let spec = PolicySpec::resolve(&fixture(file), actions, false).unwrap();
        let frames = policy_result(&reference, &spec, None)
            .unwrap()
            .activations
            .len();
        let m = reference.cycle_frames;
        let complete = (frames - 1) / m;
        let csv = dir.path().join(format!("{file}.csv"));
        let result = musclebench::mirl::rollout::rollout(&shared, &policy, "Free", &csv, false);
        if complete == 0 {
            let message = result.expect_err("no cycle, no CSV").to_string();
            assert!(
                message.contains("before completing a gait cycle"),
                "{message}"
            );
            assert!(!csv.exists());
            continue;
        }
        result.unwrap();
        written += 1;
        let table = musclebench::io::csv::Table::read(&csv).unwrap();
        let pct = table.numbers("pct_gait").unwrap();
        assert_eq!(pct.len(), complete * (m + 1));
        assert_eq!((pct[0], pct[m]), (0.0, 100.0));
        let idx = model.index();
        let knee = idx.joint("knee_angle_r").map(|j| &idx.joints[j]).unwrap();
        let angle = table.numbers("knee_angle_r").unwrap()[0];
        assert!((angle - reference.qpos[0][knee.qpos_adr].to_degrees()).abs() < 1e-9);
        let scored = dir.path().join(format!("{file}-scored"));
        let (t, _) =
            musclebench::score::score_files("schwartz2008", &[csv], None, None, &scored, false)
                .unwrap();
        assert!(t.pooled_muscles[0].rmse.is_some_and(f64::is_finite));
    }
    assert!(written > 0, "no fixture completed a cycle");
}

/// With `--policy-elastic` the policy drives the Millard muscles along the same tendons: the
/// rollout starts with every muscle at its minimum activation (fibers in equilibrium), and
/// `compare` names the pipeline `policy elastic`.
#[test]
fn an_elastic_policy_drives_the_millard_muscles() {
    let model = mm240_2d();
    let reference = free_walk(&model);
    let spec = PolicySpec::resolve(&fixture("sac.pt"), ActionScale::Symmetric, true).unwrap();
    let millard = musclebench::solve::ElasticMuscles::of(&model).unwrap().0;
    let r = policy_result(&reference, &spec, Some(millard.clone())).unwrap();
    assert_eq!(r.pipeline, Pipeline::Elastic);
    for (k, (a, m)) in r.activations[0].iter().zip(&millard).enumerate() {
        assert_eq!(*a, m.min_activation, "muscle {k}");
    }
    assert!(r.activations.len() > 1);
    assert!(
        r.activations
            .iter()
            .flatten()
            .all(|a| a.is_finite() && (0.0..=1.0).contains(a))
    );

    let dir = tempfile::tempdir().unwrap();
    let options = Options {
        models: vec!["mm240-2d".into()],
        pipelines: Some(vec![]),
        bins: Some(vec!["Free".into()]),
        cycles: 2,
        out: dir.path().join("out"),
        policies: vec![("mm240-2d".into(), spec)],
        ..Options::default()
    };
    let outcome = benchmark::run(&options, &|_| {}).unwrap();
    assert_eq!(outcome.diagnostics.len(), 1);
    assert_eq!(outcome.diagnostics[0].pipeline, "policy elastic");
    assert!(
        outcome
            .table
            .models
            .iter()
            .any(|m| m == "MM240-2D policy elastic")
    );
}

/// A run folder's `run.json` is the spec `mirl train` wrote, whole: a key it never writes (here
/// a misspelt `elastc`) is refused with the file and the key, not ignored.
#[test]
fn a_run_json_with_an_unknown_key_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("ppo.pt"), dir.path().join("policy.pt")).unwrap();
    let spec = musclebench::mirl::run::TrainSpec {
        model: "mm240-2d".into(),
        reference: "schwartz2008:Free".into(),
        reward: "hyfydy-il".into(),
        reward_config: None,
        algo: "ppo".into(),
        elastic: true,
        envs: 1,
        updates: 1,
        ppo: musclebench::mirl::ppo::PpoConfig::default(),
    };
    let run = dir.path().join("run.json");
    let written = serde_json::to_value(&spec).unwrap();
    let mut keys: Vec<&str> = written
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    keys.sort();
    let mut listed = musclebench::mirl::spec::RUN_KEYS.to_vec();
    listed.sort();
    assert_eq!(
        keys, listed,
        "the reader's keys are what `mirl train` writes"
    );
    std::fs::write(&run, written.to_string()).unwrap();
    let resolved = PolicySpec::resolve(dir.path(), ActionScale::Unit, false).unwrap();
    assert!(resolved.elastic, "the run's own `elastic` is read");
    let mut json: serde_json::Value = serde_json::to_value(&spec).unwrap();
    json["elastc"] = serde_json::json!(false);
    std::fs::write(&run, json.to_string()).unwrap();
    let message = PolicySpec::resolve(dir.path(), ActionScale::Unit, false)
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("run.json") && message.contains("elastc"),
        "{message}"
    );
}
