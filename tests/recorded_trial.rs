//! A recorded trial (`external_loads` in a user data set) on OpenSim's example walk
//! (Gait10dof18musc subject01: IK and force plates), as the README's example in
//! docs/examples/subject01 gives it: what a bad file gets, and what a good one writes.
//! The EMG files here are synthetic and named so; the IK and loads are the real ones.

mod common;
use common::shared_data;

use std::path::{Path, PathBuf};

use musclebench::benchmark::{self, Options};
use musclebench::emg::dataset;
use musclebench::solve::Pipeline;

fn gait10(file: &str) -> PathBuf {
    shared_data(&format!("opensim-models/Gait10dof18musc/{file}"))
}

/// The example's ExternalLoads, its data file named absolutely, with `edit` applied to the
/// XML text; written as `name` in `dir`.
fn loads_xml(dir: &Path, name: &str, edit: &dyn Fn(String) -> String) -> PathBuf {
    let example = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("docs/examples/subject01/subject01_walk_grf.xml");
    let text = std::fs::read_to_string(example).unwrap().replace(
        "../../../../shared/data/opensim-models/Gait10dof18musc/subject01_walk_grf.mot",
        &gait10("subject01_walk_grf.mot").display().to_string(),
    );
    let path = dir.join(name);
    std::fs::write(&path, edit(text)).unwrap();
    path
}

/// A data set of the example's IK and `loads`, with `extra` lines in its trial.
fn data_set(dir: &Path, name: &str, loads: &Path, extra: &str) -> PathBuf {
    let path = dir.join(name);
    let text = format!(
        "[emg]\n\"Rectus Femoris\" = \"SYN\"\n[[trial]]\nik = {:?}\nexternal_loads = {loads:?}\n\
         bin = \"Free\"\n{extra}",
        gait10("subject01_walk_IK.mot")
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// A 1 kHz synthetic "EMG" envelope from `t0` to `t1` s.
fn synthetic_emg(dir: &Path, t0: f64, t1: f64) -> PathBuf {
    let path = dir.join("synthetic_emg.csv");
    let n = ((t1 - t0) * 1000.0).round() as usize;
    let mut out = String::from("time,SYN\n");
    for k in 0..=n {
        let t = t0 + k as f64 / 1000.0;
        out.push_str(&format!("{t:.3},{:.6}\n", 1.0 + (4.0 * t).sin()));
    }
    std::fs::write(&path, out).unwrap();
    path
}

/// `compare` (MM240-2D, rigid) on `toml`: its error, after checking it wrote nothing.
fn refused(dir: &Path, toml: &Path) -> String {
    let out = dir.join("out");
    let o = Options {
        dataset: toml.display().to_string(),
        models: vec!["mm240-2d".into()],
        pipelines: Some(vec![Pipeline::Rigid]),
        out: out.clone(),
        ..Options::default()
    };
    let e = benchmark::run(&o, &|_| {}).unwrap_err().to_string();
    assert!(!out.exists(), "no partial output for: {e}");
    assert_eq!(e.lines().count(), 1, "one line: {e}");
    e
}

#[test]
fn an_external_force_on_a_body_the_model_lacks_names_the_file_line_and_body() {
    let dir = tempfile::tempdir().unwrap();
    let xml = loads_xml(dir.path(), "foot.xml", &|t| t.replace("calcn_l", "foot_l"));
    let emg = synthetic_emg(dir.path(), 0.0, 2.5);
    let toml = data_set(dir.path(), "walk.toml", &xml, &format!("emg = {emg:?}\n"));
    let e = refused(dir.path(), &toml);
    // The left ExternalForce opens on line 16 of the example's XML.
    assert!(
        e.contains("foot.xml:16") && e.contains("`foot_l`") && e.contains("[bodies]"),
        "{e}"
    );
    // Mapped under [bodies], the same file runs.
    let mapped = dir.path().join("mapped.toml");
    let text = std::fs::read_to_string(&toml).unwrap();
    std::fs::write(&mapped, format!("[bodies]\nfoot_l = \"calcn_l\"\n{text}")).unwrap();
    assert!(dataset::load(&mapped).is_ok());
}

#[test]
fn identifiers_missing_from_the_data_file_are_named_with_the_force() {
    let dir = tempfile::tempdir().unwrap();
    let xml = loads_xml(dir.path(), "ident.xml", &|t| {
        t.replace("1_ground_torque_", "2_ground_torque_")
    });
    let toml = data_set(dir.path(), "walk.toml", &xml, "");
    let e = dataset::load(&toml).unwrap_err().to_string();
    assert!(
        e.contains("ident.xml:16")
            && e.contains("`left`")
            && e.contains("`2_ground_torque_`")
            && e.contains("subject01_walk_grf.mot"),
        "{e}"
    );
}

#[test]
fn loads_ik_and_emg_must_cover_the_cycles_scored() {
    let dir = tempfile::tempdir().unwrap();
    // The real plates' file, its clock moved 10 s on: it shares no time with the IK.
    let mut grf = opensim_convert::Storage::read(gait10("subject01_walk_grf.mot")).unwrap();
    grf.time.iter_mut().for_each(|t| *t += 10.0);
    let shifted = dir.path().join("shifted_grf.mot");
    grf.write(&shifted, false).unwrap();
    let xml = loads_xml(dir.path(), "late.xml", &|t| {
        t.replace(
            &gait10("subject01_walk_grf.mot").display().to_string(),
            &shifted.display().to_string(),
        )
    });
    let toml = data_set(dir.path(), "late.toml", &xml, "");
    let e = dataset::load(&toml).unwrap_err().to_string();
    assert!(
        e.contains("shifted_grf.mot") && e.contains("none of the IK's"),
        "{e}"
    );

    // A strike the user gives outside the IK (0 to 2.5 s) is not dropped quietly.
    let xml = loads_xml(dir.path(), "grf.xml", &|t| t);
    let toml = data_set(
        dir.path(),
        "strikes.toml",
        &xml,
        "strikes = [0.6, 1.7, 2.9]\n",
    );
    let e = dataset::load(&toml).unwrap_err().to_string();
    assert!(
        e.contains("strikes.toml") && e.contains("2.9") && e.contains("outside"),
        "{e}"
    );

    // EMG that ends before the trial's last scored strike.
    let emg = synthetic_emg(dir.path(), 0.0, 1.0);
    let toml = data_set(dir.path(), "short.toml", &xml, &format!("emg = {emg:?}\n"));
    let e = dataset::load(&toml).unwrap_err().to_string();
    assert!(
        e.contains("synthetic_emg.csv") && e.contains("the EMG ends at 1 s"),
        "{e}"
    );
}

#[test]
fn a_recorded_trial_runs_as_recorded_and_writes_opensim_storage_per_trial() {
    let dir = tempfile::tempdir().unwrap();
    let xml = loads_xml(dir.path(), "grf.xml", &|t| t);
    let emg = synthetic_emg(dir.path(), 0.0, 2.5);
    let toml = data_set(dir.path(), "walk.toml", &xml, &format!("emg = {emg:?}\n"));
    let out = dir.path().join("out");
    let o = Options {
        dataset: toml.display().to_string(),
        models: vec!["mm240-2d".into()],
        pipelines: Some(vec![Pipeline::Rigid]),
        out: out.clone(),
        ..Options::default()
    };
    benchmark::run(&o, &|_| {}).unwrap();
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["trials"][0]["kind"], "recorded", "{run}");
    let trials = out.join("trials");
    let folder = std::fs::read_dir(&trials)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let activation =
        opensim_convert::Storage::read(folder.join("MM240-2D_rigid_activation.sto")).unwrap();
    // Every IK frame the loads cover (the example's IK and plates both span 0 to 2.5 s at
    // 60 Hz), one column per MJCF muscle as OpenSim's StaticOptimization_activation.sto.
    let ik = opensim_convert::Storage::read(gait10("subject01_walk_IK.mot")).unwrap();
    assert_eq!(activation.time.len(), ik.time.len());
    assert!((activation.time[0] - ik.time[0]).abs() < 1e-9);
    let model =
        musclebench::sim::Model::from_file(musclebench::models::resolve("mm240-2d").unwrap())
            .unwrap();
    assert_eq!(activation.labels.len(), model.nu());
    assert!(
        activation
            .columns
            .iter()
            .flatten()
            .all(|a| (0.0..=1.0).contains(a))
    );
    assert!(folder.join("MM240-2D_inverse_dynamics.sto").is_file());
    let diagnostics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("diagnostics.json")).unwrap()).unwrap();
    let entry = &diagnostics.as_array().unwrap()[0];
    assert_eq!(entry["kind"], "recorded", "{entry}");
    // The plates, not a guessed ground reaction, carry the body: the vertical load is what
    // subject01's plates measure, about one body weight on average over a walk.
    let bw = entry["mean_vertical_grf_bw"].as_f64().unwrap();
    assert!((0.8..1.2).contains(&bw), "{entry}");
}

#[test]
fn track_applies_the_measured_loads_and_follows_the_recorded_ik() {
    // `--mode track` with measured loads: MuJoCo's contacts are off and the plates' forces are
    // applied at their centres of pressure, as OpenSim's CMC applies ExternalLoads.
    let dir = tempfile::tempdir().unwrap();
    let xml = loads_xml(dir.path(), "grf.xml", &|t| t);
    let emg = synthetic_emg(dir.path(), 0.0, 2.5);
    let toml = data_set(dir.path(), "walk.toml", &xml, &format!("emg = {emg:?}\n"));
    let out = dir.path().join("out");
    let o = Options {
        dataset: toml.display().to_string(),
        models: vec!["mm240-2d".into()],
        pipelines: Some(vec![Pipeline::Rigid]),
        mode: benchmark::Mode::Track,
        out: out.clone(),
        ..Options::default()
    };
    benchmark::run(&o, &|_| {}).unwrap();
    let diagnostics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("diagnostics.json")).unwrap()).unwrap();
    let e = &diagnostics.as_array().unwrap()[0];
    assert_eq!(e["kind"], "recorded", "{e}");
    assert_eq!(e["fell"], false, "{e}");
    // The whole recorded span (151 frames at 60 Hz) is simulated, within 3 degrees RMS of the IK.
    let (done, of) = (
        e["completed_s"].as_f64().unwrap(),
        e["reference_s"].as_f64().unwrap(),
    );
    assert!(
        (done - of).abs() < 1e-6 && (of - 151.0 / 60.0).abs() < 1e-6,
        "{e}"
    );
    assert!(e["joint_tracking_rms_deg"].as_f64().unwrap() < 3.0, "{e}");
    let bw = e["mean_vertical_grf_bw"].as_f64().unwrap();
    assert!((0.8..1.2).contains(&bw), "{e}");
}
