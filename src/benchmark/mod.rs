//! The end-to-end benchmark (`compare` with no subcommand): the data set's gait at each speed
//! bin is retargeted onto each model (`retarget`), the activations that produce it are solved
//! with each musculotendon model on the same kinematics, paths and moment arms (`solve`), and
//! the results are scored against the data set's EMG and kinematics (`score`), as the benchmark
//! paper's Table III and Figs. 3-4.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use crate::io::gaitdata::SpeedBin;
use crate::mirl::PolicySpec;
use crate::muscle::millard::Millard;
use crate::muscle::sources::{self, LengthSource};
use crate::retarget::{self, Reference, fit};
use crate::score::{
    self,
    map::ChannelMap,
    table::{Rollout, ScoreTable},
};
use crate::sim::Model;
use crate::solve::{self, ElasticMuscles, InverseOptions, InverseResult, Pipeline, TrackOptions};

mod results;
pub use results::frame_ranges;
use results::{diagnostics, waveforms};

/// How the activations are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Kinematic replay: inverse dynamics of the reference, muscle redundancy per frame.
    Inverse,
    /// Computed muscle control of a forward MuJoCo simulation along the reference.
    Track,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Inverse => "inverse",
            Mode::Track => "track",
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    pub dataset: String,
    pub models: Vec<String>,
    pub pipelines: Vec<Pipeline>,
    pub mode: Mode,
    /// Source model the data set's walk is posed on.
    pub source: String,
    pub cycles: usize,
    pub frames_per_cycle: usize,
    /// Speed bins to run (None: all of the data set's).
    pub bins: Option<Vec<String>>,
    pub out: PathBuf,
    pub force: bool,
    /// Trained policies rolled out as a `policy` pipeline, by model name (feature `rl`).
    pub policies: Vec<(String, PolicySpec)>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            dataset: "schwartz2008".into(),
            models: vec!["mm240-2d".into(), "mm240-3d".into()],
            pipelines: vec![Pipeline::Rigid, Pipeline::Elastic],
            mode: Mode::Inverse,
            source: "mm240-3d".into(),
            cycles: 3,
            frames_per_cycle: 100,
            bins: None,
            out: PathBuf::from("results/schwartz2008"),
            force: false,
            policies: Vec::new(),
        }
    }
}

/// Errors of a benchmark run.
#[derive(Debug, thiserror::Error)]
pub enum BenchmarkError {
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Model(#[from] crate::models::ModelError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    Retarget(#[from] retarget::RetargetError),
    #[error(transparent)]
    Solve(#[from] solve::SolveError),
    #[error(transparent)]
    Score(#[from] score::RunError),
    #[error(transparent)]
    Muscle(#[from] crate::muscle::MuscleError),
}

/// Per model, pipeline and bin: what the solve needed.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Diagnostics {
    pub model: String,
    pub pipeline: String,
    pub bin: String,
    pub frames: usize,
    pub speed_m_per_s: f64,
    pub stride_time_s: f64,
    pub site_rmse_m: f64,
    /// RMS and max over frames of the largest joint reserve (N m).
    pub reserve_rms: f64,
    pub reserve_max: f64,
    /// RMS over frames of the root residual (largest component, N or N m).
    pub root_residual_rms: f64,
    /// Mean vertical ground reaction over body weight.
    pub mean_vertical_grf_bw: f64,
    pub qp_failures: usize,
    pub frames_needing_reserves: usize,
    /// Those frames, and the frames whose QP did not converge, as inclusive ranges.
    pub reserve_frame_ranges: Vec<[usize; 2]>,
    pub qp_failure_ranges: Vec<[usize; 2]>,
    /// Elastic equilibria evaluated with a rigid tendon because they had no solution.
    pub equilibrium_fallbacks: usize,
    pub solve_ms_per_frame: f64,
    pub fit_ms_per_frame: f64,
    /// `track` only: simulated seconds completed of the reference's, whether the model fell,
    /// and the RMS tracking errors (joints in degrees, root position in m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub completed_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fell: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint_tracking_rms_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub root_tracking_rms_m: Option<f64>,
}

/// The run's results.
#[derive(Debug)]
pub struct Outcome {
    pub table: ScoreTable,
    pub files: Vec<PathBuf>,
    pub diagnostics: Vec<Diagnostics>,
    /// Wall time per stage (s).
    pub stages: Vec<(String, f64)>,
}

/// The label a model/pipeline pair has in the tables.
pub fn label(model: &Model, pipeline: &str) -> String {
    let (path, scaled) = match model.label().split_once(SCALED) {
        Some((path, _)) => (path.trim_end(), " scaled"),
        None => (model.label(), ""),
    };
    let name = path.rsplit('/').next().unwrap_or_default();
    let base = name
        .split('-')
        .take(2)
        .collect::<Vec<_>>()
        .join("-")
        .to_uppercase();
    format!("{base}{scaled} {pipeline}")
}

/// `name` scaled by `factors` (to `mass` kg when given), compiled from memory; its label says
/// so, which [`label`] reads.
fn scaled_model(
    name: &str,
    factors: &crate::mjcf::ScaleFactors,
    mass: Option<f64>,
) -> Result<Model, crate::mjcf::MjcfError> {
    let path =
        crate::models::resolve(name).map_err(|e| crate::mjcf::MjcfError::Invalid(e.to_string()))?;
    let mut doc = crate::mjcf::Document::load(&path)?;
    let source = Path::new(&factors.source)
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    crate::mjcf::scale(
        &mut doc,
        factors,
        mass,
        &mut crate::mjcf::EditLog::default(),
    )?;
    doc.label = format!("{} {SCALED} {source})", doc.label);
    doc.compile()
}

/// What a scaled model's label carries, and its name's suffix.
const SCALED: &str = "(scaled by";
const SCALED_SUFFIX: &str = "-scaled";

/// Millard muscles for the elastic pipeline: the rigid muscle's own force, optimal fiber and
/// tendon slack lengths (from the MJCF), so the two pipelines differ in the tendon only. A
/// model converted from OpenSim (`mjcf from-osim`) has its .osim's parameters in a sidecar
/// (`NAME.muscles.json`), which also gives pennation.
pub fn elastic_muscles(model: &Model) -> Result<ElasticMuscles, BenchmarkError> {
    let map = sources::MuscleMap::builtin().map_err(|e| BenchmarkError::Invalid(e.to_string()))?;
    let sidecar = crate::mjcf::from_osim::sidecar_path(std::path::Path::new(model.label()));
    let (osim, lengths) = if sidecar.is_file() {
        let m = crate::mjcf::from_osim::read_sidecar(&sidecar)
            .map_err(|e| BenchmarkError::Invalid(e.to_string()))?;
        (m, LengthSource::Osim)
    } else {
        (Vec::new(), LengthSource::Mjcf)
    };
    let rows = sources::millard_params(model, &osim, &[], &map, lengths);
    Ok(ElasticMuscles(
        rows.into_iter()
            .map(|r| Millard::new(r.params))
            .collect::<Result<_, _>>()?,
    ))
}

/// What [`run`] tells its caller as it goes.
#[derive(Debug, Clone, Copy)]
pub enum Progress<'a> {
    /// A stage begins, with this many units of work.
    Stage { name: &'a str, units: usize },
    /// A unit of the current stage finished.
    Done(&'a str),
}

/// Runs the benchmark; `progress` is told each stage and each finished unit of work.
pub fn run(
    options: &Options,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<Outcome, BenchmarkError> {
    if options.out.exists() && !options.force {
        return Err(BenchmarkError::Score(score::RunError::Io(
            crate::io::IoError::Exists(options.out.clone()),
        )));
    }
    check_policies(options)?;
    let mut stages = Vec::new();
    let t0 = Instant::now();
    let invalid = |e: &dyn std::fmt::Display| BenchmarkError::Invalid(e.to_string());
    // The bins scored against, and the bins walked (Falisse's walk borrows Schwartz's timing:
    // its export has no speed or cadence; see `retarget::dataset_bin`).
    let mut user_map: Option<PathBuf> = None;
    let mut user_scale: Option<(PathBuf, Option<f64>)> = None;
    let (human, walked): (Vec<SpeedBin>, Vec<SpeedBin>) = match options.dataset.as_str() {
        "schwartz2008" => {
            let bins = crate::io::schwartz2008::load()
                .map_err(|e| invalid(&e))?
                .bins;
            (bins.clone(), bins)
        }
        "falisse2019" => {
            let path = crate::io::falisse2019::default_path();
            let data = crate::io::falisse2019::read(&path).map_err(|e| invalid(&e))?;
            let walk = retarget::dataset_bin("falisse2019").map_err(|e| invalid(&e))?;
            (vec![data.bin], vec![walk])
        }
        path if path.ends_with(".toml") => {
            let data = crate::emg::dataset::load(Path::new(path)).map_err(|e| invalid(&e))?;
            user_map = data.map.clone();
            user_scale = data.scale.clone().map(|f| (f, data.mass));
            let walked = data
                .bins
                .iter()
                .map(|b| retarget::walk_bin(b).map_err(|e| invalid(&format!("{path}: {e}"))))
                .collect::<Result<Vec<_>, _>>()?;
            (data.bins, walked)
        }
        other => {
            return Err(BenchmarkError::Invalid(format!(
                "unknown data set `{other}` (schwartz2008, falisse2019, or a data set .toml)"
            )));
        }
    };
    let human: Vec<SpeedBin> = match &options.bins {
        None => human,
        Some(names) => {
            for n in names {
                if !human.iter().any(|b| &b.name == n) {
                    let all: Vec<&str> = human.iter().map(|b| b.name.as_str()).collect();
                    return Err(BenchmarkError::Invalid(format!(
                        "{}: no speed bin `{n}` (bins: {})",
                        options.dataset,
                        all.join(", ")
                    )));
                }
            }
            human
                .into_iter()
                .filter(|b| names.contains(&b.name))
                .collect()
        }
    };
    let walked: Vec<SpeedBin> = walked
        .into_iter()
        .filter(|w| human.iter().any(|h| h.name == w.name))
        .collect();
    // A user data set names its channels as Schwartz 2008 does unless it brings a map.
    let map = match &user_map {
        Some(p) => ChannelMap::read(p).map_err(|e| invalid(&e))?,
        None => ChannelMap::builtin_for(&options.dataset)
            .or_else(|| ChannelMap::builtin_for("schwartz2008"))
            .expect("built-in map"),
    };
    let source = Model::from_file(crate::models::resolve(&options.source)?)?;
    let mut models = Vec::new();
    for name in &options.models {
        models.push((
            name.clone(),
            Model::from_file(crate::models::resolve(name)?)?,
        ));
    }
    // A data set that gives the subject's scale factors adds each model scaled by them, and
    // walks them on the source scaled the same way (so the walk's speed and stride follow the
    // scaled leg length).
    let mut scaled_source = None;
    if let Some((factors, mass)) = &user_scale {
        let f = crate::mjcf::read_factors(factors).map_err(|e| invalid(&e))?;
        let scaled = |name: &str| scaled_model(name, &f, *mass).map_err(|e| invalid(&e));
        scaled_source = Some(scaled(&options.source)?);
        for name in &options.models {
            models.push((format!("{name}{SCALED_SUFFIX}"), scaled(name)?));
        }
    }
    let weights = fit::read_match(fit::DEFAULT_MATCH, "default match table")?;
    stages.push((
        "load data and models".to_owned(),
        t0.elapsed().as_secs_f64(),
    ));

    let t1 = Instant::now();
    let jobs: Vec<(usize, usize)> = (0..models.len())
        .flat_map(|m| (0..human.len()).map(move |b| (m, b)))
        .collect();
    progress(Progress::Stage {
        name: "retarget",
        units: jobs.len(),
    });
    let references: Vec<Reference> = jobs
        .par_iter()
        .map(|&(m, b)| {
            let from = match &scaled_source {
                Some(s) if models[m].0.ends_with(SCALED_SUFFIX) => s,
                _ => &source,
            };
            let r = retarget::walk_reference(
                from,
                &models[m].1,
                &walked[b],
                options.cycles,
                options.frames_per_cycle,
                &weights,
            );
            progress(Progress::Done(&format!(
                "{} {}",
                models[m].0, human[b].name
            )));
            r
        })
        .collect::<Result<_, _>>()?;
    stages.push(("retarget".to_owned(), t1.elapsed().as_secs_f64()));

    let t2 = Instant::now();
    let policy_of = |m: usize| {
        options
            .policies
            .iter()
            .position(|(name, _)| name == &models[m].0)
    };
    let elastic: Vec<Option<ElasticMuscles>> = (0..models.len())
        .map(|m| {
            let needed = options.pipelines.contains(&Pipeline::Elastic)
                || policy_of(m).is_some_and(|i| options.policies[i].1.elastic);
            needed.then(|| elastic_muscles(&models[m].1)).transpose()
        })
        .collect::<Result<_, _>>()?;
    let solves: Vec<(usize, Job)> = (0..jobs.len())
        .flat_map(|j| {
            let policy = policy_of(jobs[j].0).map(Job::Policy);
            options
                .pipelines
                .iter()
                .map(move |&p| (j, Job::Solve(p)))
                .chain(policy.map(|p| (j, p)))
        })
        .collect();
    let job_name = |job: Job| match job {
        Job::Solve(p) => p.name(),
        Job::Policy(i) => options.policies[i].1.pipeline_name(),
    };
    let inverse_options = InverseOptions::default();
    let track_options = TrackOptions::default();
    let stage = format!("solve ({})", options.mode.name());
    progress(Progress::Stage {
        name: &stage,
        units: solves.len(),
    });
    let results: Vec<InverseResult> = solves
        .par_iter()
        .map(|&(j, job)| {
            let m = jobs[j].0;
            let (reference, e) = (&references[j], elastic[m].as_ref());
            let r = match (job, options.mode) {
                (Job::Solve(p), Mode::Inverse) => {
                    solve::inverse(reference, p, e, &inverse_options).map_err(Into::into)
                }
                (Job::Solve(p), Mode::Track) => {
                    solve::track(reference, p, e, &inverse_options, &track_options)
                        .map_err(Into::into)
                }
                (Job::Policy(i), _) => roll_out_policy(reference, &options.policies[i].1, e),
            };
            progress(Progress::Done(&format!(
                "{} {} {}",
                models[m].0,
                job_name(job),
                human[jobs[j].1].name
            )));
            r
        })
        .collect::<Result<_, _>>()?;
    stages.push((stage, t2.elapsed().as_secs_f64()));

    let t3 = Instant::now();
    let mut rollouts: BTreeMap<String, Rollout> = BTreeMap::new();
    let mut order = Vec::new();
    let mut diags = Vec::new();
    for (&(j, job), result) in solves.iter().zip(&results) {
        let (m, b) = jobs[j];
        let l = label(&models[m].1, job_name(job));
        if !rollouts.contains_key(&l) {
            order.push(l.clone());
        }
        let entry = rollouts.entry(l.clone()).or_insert_with(|| Rollout {
            label: l.clone(),
            bins: BTreeMap::new(),
        });
        if let Some(w) = waveforms(&references[j], result, &map) {
            entry.bins.insert(human[b].name.clone(), w);
        }
        diags.push(diagnostics(
            &models[m].0,
            job_name(job),
            &human[b].name,
            &references[j],
            result,
        ));
    }
    let rollouts: Vec<Rollout> = order
        .iter()
        .map(|l| rollouts.remove(l).expect("inserted"))
        .collect();
    let diag_json = serde_json::to_string_pretty(&diags)
        .expect("serialisable")
        .into_bytes();
    let (table, files) = score::write_report(
        &human,
        &rollouts,
        &map,
        &options.out,
        options.force,
        vec![("diagnostics.json", diag_json)],
    )?;
    stages.push(("score and write".to_owned(), t3.elapsed().as_secs_f64()));
    Ok(Outcome {
        table,
        files,
        diagnostics: diags,
        stages,
    })
}

/// What the solve stage runs for a model and bin: a solver with a muscle model, or a policy's
/// rollout (by index into `Options::policies`).
#[derive(Debug, Clone, Copy)]
enum Job {
    Solve(Pipeline),
    Policy(usize),
}

/// Each policy names a model of the run, once; this build must be able to run policies.
fn check_policies(options: &Options) -> Result<(), BenchmarkError> {
    for (k, (model, spec)) in options.policies.iter().enumerate() {
        if !options.models.contains(model) {
            return Err(BenchmarkError::Invalid(format!(
                "policy {}: model `{model}` is not among the run's models ({})",
                spec.file.display(),
                options.models.join(", ")
            )));
        }
        if options.policies[..k].iter().any(|(m, _)| m == model) {
            return Err(BenchmarkError::Invalid(format!(
                "policy {}: model `{model}` already has a policy (one per model)",
                spec.file.display()
            )));
        }
        if !cfg!(feature = "rl") {
            return Err(BenchmarkError::Invalid(format!(
                "policy {}: this build has no policy support; build with `--features rl` \
                 (cargo run --release --features rl --bin compare)",
                spec.file.display()
            )));
        }
    }
    Ok(())
}

#[cfg(feature = "rl")]
fn roll_out_policy(
    reference: &Reference,
    spec: &PolicySpec,
    elastic: Option<&ElasticMuscles>,
) -> Result<InverseResult, BenchmarkError> {
    let millard = if spec.elastic {
        elastic.map(|e| e.0.clone())
    } else {
        None
    };
    crate::mirl::rollout::policy_result(reference, spec, millard)
        .map_err(|e| BenchmarkError::Invalid(format!("policy {}: {e}", spec.file.display())))
}

#[cfg(not(feature = "rl"))]
fn roll_out_policy(
    _: &Reference,
    spec: &PolicySpec,
    _: Option<&ElasticMuscles>,
) -> Result<InverseResult, BenchmarkError> {
    Err(BenchmarkError::Invalid(format!(
        "policy {}: this build has no policy support (feature `rl`)",
        spec.file.display()
    )))
}

/// `base`, or `base-2`, `base-3`, ... : the first that does not exist yet.
pub fn fresh_folder(base: &Path) -> PathBuf {
    if !base.exists() {
        return base.to_path_buf();
    }
    (2..)
        .map(|i| PathBuf::from(format!("{}-{i}", base.display())))
        .find(|p| !p.exists())
        .expect("some free name")
}
