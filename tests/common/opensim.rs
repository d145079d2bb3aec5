//! Running a recorded trial as `compare --dataset` does, and reading OpenSim's tables.

use musclebench::benchmark::{self, Options, Solver};
use musclebench::solve::{Curves, Pipeline};

/// Columns of a CSV with a header line (after `#` comments), by name.
pub fn read_csv(path: &std::path::Path) -> std::collections::BTreeMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let mut cols = vec![Vec::new(); header.len()];
    for l in lines {
        for (c, v) in cols.iter_mut().zip(l.split(',')) {
            c.push(v.parse::<f64>().unwrap());
        }
    }
    header.into_iter().zip(cols).collect()
}

/// The columns of an OpenSim Storage file, with `time`.
pub fn read_sto(path: &std::path::Path) -> std::collections::BTreeMap<String, Vec<f64>> {
    let s = opensim_convert::Storage::read(path).unwrap();
    let mut out: std::collections::BTreeMap<String, Vec<f64>> = s
        .labels
        .iter()
        .cloned()
        .zip(s.columns.iter().cloned())
        .collect();
    out.insert("time".into(), s.time.clone());
    out
}

/// Pearson's r.
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// Runs the data set `dataset` on `osim` with one pipeline, solver and muscle class; the
/// activation and force tables (OpenSim's StaticOptimization layouts) of its one trial.
pub fn run_trial(
    dir: &std::path::Path,
    dataset: &std::path::Path,
    osim: &std::path::Path,
    pipeline: Pipeline,
    solver: Solver,
    curves: Curves,
) -> (
    std::collections::BTreeMap<String, Vec<f64>>,
    std::collections::BTreeMap<String, Vec<f64>>,
) {
    let out = dir.join("out");
    let options = Options {
        dataset: dataset.display().to_string(),
        models: vec![osim.display().to_string()],
        pipelines: Some(vec![pipeline]),
        solver,
        curves,
        out: out.clone(),
        ..Options::default()
    };
    benchmark::run(&options, &|_| {}).unwrap();
    let trial = std::fs::read_dir(out.join("trials"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let find = |suffix: &str| {
        std::fs::read_dir(&trial)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.to_string_lossy().ends_with(suffix))
            .unwrap()
    };
    (
        read_sto(&find(&format!("{}_activation.sto", pipeline.name()))),
        read_sto(&find(&format!("{}_force.sto", pipeline.name()))),
    )
}

/// A recorded trial on `osim`'s converted model, through the library
/// (`benchmark::recorded_trial`): the model, the reference and the measured loads.
pub fn recorded_trial(
    osim: &std::path::Path,
    ik: &std::path::Path,
    loads: &std::path::Path,
) -> (
    musclebench::sim::Model,
    musclebench::retarget::Reference,
    musclebench::solve::MeasuredLoads,
) {
    let model = musclebench::sim::Model::from_file(
        musclebench::models::resolve(osim.to_str().unwrap()).unwrap(),
    )
    .unwrap();
    let (reference, loads) = benchmark::recorded_trial(&model, ik, loads).unwrap();
    (model, reference, loads)
}
