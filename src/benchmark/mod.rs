//! The end-to-end benchmark (`compare` with no subcommand): the data set's gait at each speed
//! bin is retargeted onto each model (`retarget`), the activations that produce it are solved
//! with each musculotendon model on the same kinematics, paths and moment arms (`solve`), and
//! the results are scored against the data set's EMG and kinematics (`score`), as the benchmark
//! paper's Table III and Figs. 3-4. A user data set's trials recorded with their ground
//! reactions are run as recorded instead of walked ([`recorded`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use crate::retarget::{self, Analysis, Reference, fit};
use crate::score::{
    self,
    table::{Rollout, ScoreTable, Waveforms},
};
use crate::sim::Model;
use crate::solve::{
    self, ElasticMuscles, InverseOptions, InverseResult, MeasuredLoads, Pipeline, TrackOptions,
};

mod inputs;
mod options;
mod policy;
mod recorded;
mod results;
use inputs::{Inputs, SCALED};
pub use options::{Ground, Mode, Options, Solver};
use policy::{check_policies, roll_out_policy};
pub use recorded::recorded_trial;
use recorded::{Recorded, TrialRun};
pub use results::{Diagnostics, frame_ranges};
use results::{diagnostics, waveforms};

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

/// The run's results.
#[derive(Debug)]
pub struct Outcome {
    pub table: ScoreTable,
    pub files: Vec<PathBuf>,
    pub diagnostics: Vec<Diagnostics>,
    /// Wall time per stage (s).
    pub stages: Vec<(String, f64)>,
    /// What was decided along the way (conventions, skipped columns, trial kinds).
    pub notes: Vec<String>,
    /// What looks wrong and was not refused (coordinates held at a joint limit).
    pub warnings: Vec<String>,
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

/// What [`run`] tells its caller as it goes.
#[derive(Debug, Clone, Copy)]
pub enum Progress<'a> {
    /// A stage begins, with this many units of work.
    Stage { name: &'a str, units: usize },
    /// A unit of the current stage finished.
    Done(&'a str),
}

/// What the solve stage runs for a model and bin: a solver with a muscle model, or a policy's
/// rollout (by index into `Options::policies`).
#[derive(Debug, Clone, Copy)]
enum Job {
    Solve(Pipeline),
    Policy(usize),
}

/// What a solve runs on: a walked bin's reference, or a recorded trial.
#[derive(Debug, Clone, Copy)]
enum Motion {
    /// Index into the walks (model, bin).
    Walk(usize),
    /// Index into the trial runs.
    Trial(usize),
}

/// The pipelines of the run: as asked, or the data set's default.
fn pipelines(options: &Options, inputs: &Inputs) -> Vec<Pipeline> {
    if let Some(p) = &options.pipelines {
        return p.clone();
    }
    let mut p = vec![Pipeline::Rigid, Pipeline::Elastic];
    if inputs.user.as_ref().is_some_and(|u| !u.recorded.is_empty()) {
        p.push(Pipeline::OpenSimSo);
    }
    p
}

/// A (model, bin) pair by index.
type ModelBin = (usize, usize);

/// Every (model, walked bin) reference, in parallel, in job order.
fn walks(
    inputs: &Inputs,
    options: &Options,
    weights: &BTreeMap<String, fit::Weights>,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<Vec<(ModelBin, Reference)>, BenchmarkError> {
    let jobs: Vec<(usize, usize)> = (0..inputs.models.len())
        .flat_map(|m| (0..inputs.walked.len()).map(move |b| (m, b)))
        .collect();
    jobs.par_iter()
        .map(|&(m, b)| {
            let r = retarget::walk_reference(
                inputs.source_for(m),
                &inputs.models[m].1,
                &inputs.walked[b],
                options.cycles,
                options.frames_per_cycle,
                weights,
            );
            progress(Progress::Done(&format!(
                "{} {}",
                inputs.models[m].0, inputs.walked[b].name
            )));
            Ok(((m, b), r?))
        })
        .collect()
}

/// Every (model, recorded trial), in parallel, in job order.
fn trial_runs(
    inputs: &Inputs,
    weights: &BTreeMap<String, fit::Weights>,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<Vec<TrialRun>, BenchmarkError> {
    let Some(user) = inputs.user.as_ref().filter(|u| !u.recorded.is_empty()) else {
        return Ok(Vec::new());
    };
    let recorded = Recorded::new(user)?;
    let jobs: Vec<(usize, usize)> = (0..inputs.models.len())
        .flat_map(|m| (0..user.recorded.len()).map(move |t| (m, t)))
        .collect();
    jobs.par_iter()
        .map(|&(m, t)| {
            let model = (m, &inputs.models[m].1);
            let r = recorded.run(t, model, inputs.source_for(m), weights);
            progress(Progress::Done(&format!(
                "{} {}",
                inputs.models[m].0, user.recorded[t].name
            )));
            r
        })
        .collect()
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
    let inputs = inputs::read(options)?;
    let pipelines = pipelines(options, &inputs);
    if options.mode == Mode::Track && pipelines.contains(&Pipeline::OpenSimSo) {
        return Err(BenchmarkError::Invalid(
            "--mode track: the opensim-so pipeline is static optimization, frame by frame, with \
             nothing to simulate (choose --pipelines rigid,elastic)"
                .into(),
        ));
    }
    if options.mode == Mode::Inverse && options.ground == Ground::Contact {
        return Err(BenchmarkError::Invalid(CONTACT_IN_REPLAY.into()));
    }
    let weights = fit::read_match(fit::DEFAULT_MATCH, "default match table")?;
    stages.push((
        "load data and models".to_owned(),
        t0.elapsed().as_secs_f64(),
    ));

    let t1 = Instant::now();
    let n_trials = inputs.user.as_ref().map_or(0, |u| u.recorded.len());
    progress(Progress::Stage {
        name: "retarget",
        units: inputs.models.len() * (inputs.walked.len() + n_trials),
    });
    let walks = walks(&inputs, options, &weights, progress)?;
    let trials = trial_runs(&inputs, &weights, progress)?;
    stages.push(("retarget".to_owned(), t1.elapsed().as_secs_f64()));

    let t2 = Instant::now();
    let models = &inputs.models;
    let policy_of = |m: usize| {
        options
            .policies
            .iter()
            .position(|(name, _)| name == &models[m].0)
    };
    let elastic: Vec<Option<ElasticMuscles>> = (0..models.len())
        .map(|m| {
            let needed = pipelines.iter().any(|p| p.needs_millard())
                || policy_of(m).is_some_and(|i| options.policies[i].1.elastic);
            needed.then(|| ElasticMuscles::of(&models[m].1)).transpose()
        })
        .collect::<Result<_, _>>()?;
    let mut solves: Vec<(Motion, Job)> = Vec::new();
    for (w, ((m, _), _)) in walks.iter().enumerate() {
        solves.extend(pipelines.iter().map(|&p| (Motion::Walk(w), Job::Solve(p))));
        solves.extend(policy_of(*m).map(|i| (Motion::Walk(w), Job::Policy(i))));
    }
    for t in 0..trials.len() {
        solves.extend(pipelines.iter().map(|&p| (Motion::Trial(t), Job::Solve(p))));
    }
    let job_name = |job: Job| match job {
        Job::Solve(p) => p.name(),
        Job::Policy(i) => options.policies[i].1.pipeline_name(),
    };
    let what = |motion: Motion| match motion {
        Motion::Walk(w) => {
            let ((m, b), _) = walks[w];
            (m, inputs.walked[b].name.clone())
        }
        Motion::Trial(t) => {
            let run = &trials[t];
            let user = inputs
                .user
                .as_ref()
                .expect("trials come from a user data set");
            (run.model, user.recorded[run.trial].name.clone())
        }
    };
    let stage = format!("solve ({})", options.mode.name());
    progress(Progress::Stage {
        name: &stage,
        units: solves.len(),
    });
    let results: Vec<InverseResult> = solves
        .par_iter()
        .map(|&(motion, job)| {
            let (m, name) = what(motion);
            let e = elastic[m].as_ref();
            let r = match (motion, job) {
                (Motion::Walk(w), Job::Solve(p)) => solve_walk(&walks[w].1, p, e, options),
                (Motion::Walk(w), Job::Policy(i)) => {
                    roll_out_policy(&walks[w].1, &options.policies[i].1, e)
                }
                (Motion::Trial(t), Job::Solve(p)) => recorded::solve(&trials[t], p, e, options),
                (Motion::Trial(_), Job::Policy(_)) => unreachable!("no policies on trials"),
            };
            progress(Progress::Done(&format!(
                "{} {} {name}",
                models[m].0,
                job_name(job)
            )));
            r
        })
        .collect::<Result<_, _>>()?;
    stages.push((stage, t2.elapsed().as_secs_f64()));

    let t3 = Instant::now();
    let mut assembled = assemble(&inputs, &walks, &trials, &solves, &results, &job_name);
    if !trials.is_empty() && options.ground != Ground::Carried {
        // Said, not silently ignored: a recorded trial's feet are its plates'.
        assembled.notes.push(format!(
            "--ground {}: applies to walked bins; recorded trials apply their own ExternalLoads",
            options.ground.name()
        ));
    }
    let diag_json = serde_json::to_string_pretty(&assembled.diagnostics)
        .expect("serialisable")
        .into_bytes();
    let run_json = serde_json::to_string_pretty(&serde_json::json!({
        "dataset": options.dataset,
        "mode": options.mode.name(),
        "solver": options.solver.name(),
        "curves": options.curves.name(),
        "ground": options.ground.name(),
        "pipelines": pipelines.iter().map(|p| p.name()).collect::<Vec<_>>(),
        "trials": inputs.user.as_ref().map(|u| {
            u.trial_kinds
                .iter()
                .map(|(trial, kind)| serde_json::json!({"trial": trial, "kind": kind}))
                .collect::<Vec<_>>()
        }),
        "notes": assembled.notes,
        "warnings": assembled.warnings,
    }))
    .expect("serialisable")
    .into_bytes();
    let mut extra = vec![
        ("diagnostics.json".to_owned(), diag_json),
        ("run.json".to_owned(), run_json),
    ];
    extra.extend(assembled.files);
    let (table, files) = score::write_report(
        &inputs.human,
        &assembled.rollouts,
        &inputs.map,
        &options.out,
        options.force,
        extra,
    )?;
    stages.push(("score and write".to_owned(), t3.elapsed().as_secs_f64()));
    Ok(Outcome {
        table,
        files,
        diagnostics: assembled.diagnostics,
        stages,
        notes: assembled.notes,
        warnings: assembled.warnings,
    })
}

const CONTACT_IN_REPLAY: &str = "--ground contact: MuJoCo's contacts act in a forward \
    simulation (--mode track); kinematic replay takes carried or free";

/// One walked reference solved with `pipeline`, its feet carried as `run.ground` says.
fn solve_walk(
    reference: &Reference,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    run: &Options,
) -> Result<InverseResult, BenchmarkError> {
    let options = InverseOptions::default();
    let carried = match run.ground {
        Ground::Carried => Some(MeasuredLoads::carried(reference)?),
        _ => None,
    };
    if run.solver.whole_motion(run.mode, pipeline) {
        // A walk repeats its cycle: one cycle is solved, periodic.
        let period = Some(reference.cycle_frames);
        let settings = run.trajectory_settings();
        return Ok(solve::trajectory(
            reference,
            pipeline,
            elastic,
            &options,
            carried.as_ref(),
            period,
            &settings,
        )?);
    }
    let track = TrackOptions::default();
    Ok(match (run.mode, run.ground) {
        (Mode::Inverse, Ground::Carried) => {
            solve::inverse_carried(reference, pipeline, elastic, &options)?
        }
        (Mode::Inverse, Ground::Free) => solve::inverse(reference, pipeline, elastic, &options)?,
        (Mode::Inverse, Ground::Contact) => {
            return Err(BenchmarkError::Invalid(CONTACT_IN_REPLAY.into()));
        }
        (Mode::Track, Ground::Contact) => {
            solve::track(reference, pipeline, elastic, &options, &track)?
        }
        (Mode::Track, Ground::Carried) => solve::track_with_loads(
            reference,
            pipeline,
            elastic,
            &options,
            &track,
            carried.as_ref(),
        )?,
        (Mode::Track, Ground::Free) => {
            // The replay's placed reaction carries the simulation.
            let replay = solve::inverse(reference, pipeline, elastic, &options)?;
            let dt = 1.0 / reference.fps;
            let loads = MeasuredLoads::placed(reference.start, dt, replay.ground);
            solve::track_with_loads(reference, pipeline, elastic, &options, &track, Some(&loads))?
        }
    })
}

/// The scored waveforms per label and bin, the diagnostics, the per-trial files and the notes.
struct Assembled {
    rollouts: Vec<Rollout>,
    diagnostics: Vec<Diagnostics>,
    files: Vec<(String, Vec<u8>)>,
    notes: Vec<String>,
    warnings: Vec<String>,
}

fn assemble<'o>(
    inputs: &Inputs,
    walks: &[((usize, usize), Reference)],
    trials: &[TrialRun],
    solves: &[(Motion, Job)],
    results: &[InverseResult],
    job_name: &dyn Fn(Job) -> &'o str,
) -> Assembled {
    let (models, map) = (&inputs.models, &inputs.map);
    let mut rollouts: BTreeMap<String, Rollout> = BTreeMap::new();
    let mut order = Vec::new();
    let mut out = Assembled {
        rollouts: Vec::new(),
        diagnostics: Vec::new(),
        files: Vec::new(),
        notes: inputs
            .user
            .as_ref()
            .map(|u| u.notes.clone())
            .unwrap_or_default(),
        warnings: Vec::new(),
    };
    out.notes.extend(inputs.notes.iter().cloned());
    if let Some(u) = &inputs.user {
        for (trial, kind) in &u.trial_kinds {
            out.notes.push(format!("{trial}: {kind}"));
        }
    }
    for run in trials {
        // Said per model: the cached MJCF's path would not tell the user which one.
        let name = &models[run.model].0;
        if let Ok(mut a) = Analysis::of(&run.reference) {
            a.model = name.clone();
            out.warnings.extend(a.limit_warnings());
        }
        out.notes
            .extend(run.notes.iter().map(|n| format!("{name}: {n}")));
    }
    // Every job gets its column, even one with no complete cycle (a policy that fell): the
    // table then reads "-" there and warns.
    let mut add = |l: String, bin: &str, w: Option<Waveforms>| {
        if !rollouts.contains_key(&l) {
            order.push(l.clone());
        }
        let entry = rollouts.entry(l.clone()).or_insert_with(|| Rollout {
            label: l,
            bins: BTreeMap::new(),
        });
        let Some(w) = w else { return };
        let merged = match entry.bins.remove(bin) {
            Some(old) => recorded::merge(old, w),
            None => w,
        };
        entry.bins.insert(bin.to_owned(), merged);
    };
    for (&(motion, job), result) in solves.iter().zip(results) {
        match motion {
            Motion::Walk(w) => {
                let ((m, b), reference) = &walks[w];
                let bin = &inputs.walked[*b].name;
                let l = label(&models[*m].1, job_name(job));
                add(l, bin, waveforms(reference, result, map));
                let mut d = diagnostics(&models[*m].0, job_name(job), bin, reference, result);
                d.kind = "walked";
                out.diagnostics.push(d);
            }
            Motion::Trial(t) => {
                let run = &trials[t];
                let user = inputs
                    .user
                    .as_ref()
                    .expect("trials come from a user data set");
                let trial = &user.recorded[run.trial];
                let model = &models[run.model];
                let l = label(&model.1, job_name(job));
                add(
                    l.clone(),
                    &trial.bin,
                    recorded::waveforms(trial, &run.reference, result, map),
                );
                let mut d =
                    diagnostics(&model.0, job_name(job), &trial.bin, &run.reference, result);
                d.kind = "recorded";
                d.trial = Some(trial.name.clone());
                d.route = Some(run.route);
                out.diagnostics.push(d);
                let folder = format!("trials/{}", recorded::file_name(&trial.name));
                let stem = format!("{folder}/{}", recorded::file_name(&l.replace(' ', "_")));
                out.files
                    .extend(recorded::storage_files(&stem, &run.reference, result));
                // Inverse dynamics is the same for every pipeline on a model: once.
                let model_stem = format!("{folder}/{}", recorded::file_name(&label(&model.1, "")));
                let id = recorded::inverse_dynamics_file(
                    model_stem.trim_end_matches('_'),
                    &run.reference,
                    result,
                );
                if !out.files.iter().any(|(name, _)| *name == id.0) {
                    out.files.push(id);
                }
            }
        }
    }
    out.rollouts = order
        .iter()
        .map(|l| rollouts.remove(l).expect("inserted"))
        .collect();
    out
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
