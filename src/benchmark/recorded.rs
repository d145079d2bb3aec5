//! Recorded trials run as recorded (a user data set's `[[trial]]` with `external_loads`), as an
//! OpenSim user runs a trial: its IK on each model over the trial's own time
//! ([`retarget::trial`]: OpenSim's coordinate filter, the IK's own model or MM240 posed directly,
//! other models fitted), the force plates' loads applied to the named bodies at their centres
//! of pressure ([`MeasuredLoads`]), inverse dynamics with those loads and the redundancy solved
//! over the trial's frames; the activations cut at the trial's own heel strikes into the same
//! cycles as its EMG. Per frame, every pipeline's activations are written in OpenSim's
//! `StaticOptimization_activation.sto` layout, and muscle forces with the reserve and residual
//! generalised forces in its `_force.sto` layout.

use std::collections::BTreeMap;

use opensim_convert::storage::Storage;

use super::{BenchmarkError, Mode};
use crate::emg::dataset::{RecordedTrial, UserDataset};
use crate::emg::gait;
use crate::retarget::fit::Weights;
use crate::retarget::source::{self, From};
use crate::retarget::trial::{Route, TrialInput, trial_reference};
use crate::retarget::{Reference, RetargetError};
use crate::score::{map::ChannelMap, table::Waveforms};
use crate::sim::Model;
use crate::solve::{
    self, ElasticMuscles, InverseOptions, InverseResult, MeasuredLoads, Pipeline, TrackOptions,
};

/// One recorded trial on one model: its kinematics and loads.
pub(super) struct TrialRun {
    pub model: usize,
    pub trial: usize,
    pub reference: Reference,
    pub route: Route,
    pub loads: MeasuredLoads,
    pub notes: Vec<String>,
}

/// What every recorded trial shares.
pub(super) struct Recorded<'a> {
    pub data: &'a UserDataset,
    pub map: BTreeMap<String, From>,
    pub osim_ranges: Option<BTreeMap<String, [f64; 2]>>,
}

impl<'a> Recorded<'a> {
    pub fn new(data: &'a UserDataset) -> Result<Recorded<'a>, BenchmarkError> {
        let map = source::read_map(source::OPENSIM_COORDINATES, "built-in OpenSim map")?;
        let osim_ranges = data.osim.as_deref().map(source::osim_ranges).transpose()?;
        Ok(Recorded {
            data,
            map,
            osim_ranges,
        })
    }

    /// Trial `t` on model `model` (posed directly or fitted from `source`), with its loads.
    pub fn run(
        &self,
        t: usize,
        (m, model): (usize, &Model),
        source: &Model,
        weights: &BTreeMap<String, Weights>,
    ) -> Result<TrialRun, BenchmarkError> {
        let trial = &self.data.recorded[t];
        let storage =
            opensim_convert::Storage::read_finite(&trial.ik).map_err(RetargetError::from)?;
        let label = trial.ik.display().to_string();
        let input = TrialInput {
            storage: &storage,
            label: &label,
            map: &self.map,
            osim_ranges: self.osim_ranges.as_ref(),
            cutoff: self.data.ik_cutoff_hz,
        };
        let mut run = trial_reference(source, model, &input, weights)?;
        keep_span(&mut run.reference, trial.span);
        let data = Storage::read(&trial.data).map_err(RetargetError::from)?;
        let bound = trial
            .loads
            .bind(&data, &trial.data)
            .map_err(|e| BenchmarkError::Invalid(e.to_string()))?;
        let lab = run
            .reference
            .lab
            .expect("recorded references have a lab frame");
        let loads = MeasuredLoads::new(model, bound, &self.data.bodies, lab)?;
        Ok(TrialRun {
            model: m,
            trial: t,
            reference: run.reference,
            route: run.route,
            loads,
            notes: run.notes,
        })
    }
}

/// A recorded trial on `model` as an OpenSim user runs one outside a data set: the IK file
/// posed on the model (OpenSim's coordinate filter) and the ExternalLoads file, kept to the
/// frames the loads cover (the benchmarks and the solver checks use it).
pub fn recorded_trial(
    model: &Model,
    ik: &std::path::Path,
    loads: &std::path::Path,
) -> Result<(Reference, MeasuredLoads), BenchmarkError> {
    let storage = opensim_convert::Storage::read_finite(ik).map_err(RetargetError::from)?;
    let map = source::read_map(source::OPENSIM_COORDINATES, "built-in OpenSim map")?;
    let label = ik.display().to_string();
    let input = TrialInput {
        storage: &storage,
        label: &label,
        map: &map,
        osim_ranges: None,
        cutoff: crate::retarget::trial::DEFAULT_CUTOFF_HZ,
    };
    let weights = crate::retarget::fit::read_match(crate::retarget::fit::DEFAULT_MATCH, "default")?;
    let run = trial_reference(model, model, &input, &weights)?;
    let invalid =
        |e: &dyn std::fmt::Display| BenchmarkError::Invalid(format!("{}: {e}", loads.display()));
    let external = opensim_convert::ExternalLoads::read(loads).map_err(|e| invalid(&e))?;
    let data_path = external
        .datafile
        .clone()
        .ok_or_else(|| invalid(&"no <datafile>"))?;
    let data = Storage::read(&data_path).map_err(RetargetError::from)?;
    let bound = external.bind(&data, &data_path).map_err(|e| invalid(&e))?;
    let lab = run
        .reference
        .lab
        .expect("recorded references have a lab frame");
    let measured = MeasuredLoads::new(model, bound, &Default::default(), lab)?;
    let mut reference = run.reference;
    let from = reference.start;
    keep_span(&mut reference, (from, measured.span().1));
    Ok((reference, measured))
}

/// Keeps the frames within `span` (s): a trial runs where its IK and loads overlap.
fn keep_span(r: &mut Reference, (from, to): (f64, f64)) {
    let t = |k: usize| r.start + k as f64 / r.fps;
    let first = (0..r.qpos.len())
        .find(|&k| t(k) >= from - 1e-9)
        .unwrap_or(0);
    let end = (0..r.qpos.len())
        .rev()
        .find(|&k| t(k) <= to + 1e-9)
        .map_or(0, |k| k + 1);
    if first == 0 && end == r.qpos.len() {
        return;
    }
    r.start = t(first);
    for v in [&mut r.qpos, &mut r.qvel, &mut r.qacc] {
        v.truncate(end);
        v.drain(..first.min(end));
    }
    r.cycle_frames = r.qpos.len();
    r.stride_time = r.qpos.len() as f64 / r.fps;
}

/// Solves one trial on its model with `pipeline`, in the run's mode and solver, with the
/// trial's loads.
pub(super) fn solve(
    run: &TrialRun,
    pipeline: Pipeline,
    elastic: Option<&ElasticMuscles>,
    run_options: &super::Options,
) -> Result<InverseResult, BenchmarkError> {
    let (mode, solver) = (run_options.mode, run_options.solver);
    let options = InverseOptions::default();
    if solver.whole_motion(mode, pipeline) {
        let settings = run_options.trajectory_settings();
        let loads = Some(&run.loads);
        return Ok(solve::trajectory(
            &run.reference,
            pipeline,
            elastic,
            &options,
            loads,
            None,
            &settings,
        )?);
    }
    let r = match mode {
        Mode::Inverse => solve::inverse_with_loads(
            &run.reference,
            pipeline,
            elastic,
            &options,
            Some(&run.loads),
        ),
        Mode::Track => solve::track_with_loads(
            &run.reference,
            pipeline,
            elastic,
            &options,
            &TrackOptions::default(),
            Some(&run.loads),
        ),
    };
    Ok(r?)
}

/// The trial's scored cycles (between its heel strikes) of every muscle and mapped coordinate,
/// at the gait cycle's 101 points; None when the solve ended before the first cycle did.
pub(super) fn waveforms(
    trial: &RecordedTrial,
    reference: &Reference,
    result: &InverseResult,
    map: &ChannelMap,
) -> Option<Waveforms> {
    let qpos = result.track.as_ref().map_or(&reference.qpos, |t| &t.qpos);
    let frames = result.activations.len().min(qpos.len());
    let time: Vec<f64> = (0..frames)
        .map(|k| reference.start + k as f64 / reference.fps)
        .collect();
    let cycles: Vec<[f64; 2]> = trial
        .strikes
        .windows(2)
        .filter(|w| frames >= 2 && w[1] <= time[frames - 1] + 1e-9)
        .map(|w| [w[0], w[1]])
        .collect();
    if cycles.is_empty() {
        return None;
    }
    let mut w = Waveforms {
        pct_gait: (0..=100).map(f64::from).collect(),
        ..Default::default()
    };
    let mut add = |name: &str, value: &dyn Fn(usize) -> f64| {
        let y: Vec<f64> = (0..frames).map(value).collect();
        let per: Vec<Vec<f64>> = cycles
            .iter()
            .filter_map(|[a, b]| gait::normalise_cycle(name, &time, &y, *a, *b).ok())
            .map(|c| c.to_vec())
            .collect();
        w.cycles.insert(name.to_owned(), per);
    };
    super::results::channels(result, reference, qpos, map, &mut add);
    Some(with_means(w))
}

/// `w` with each series the mean of its cycles.
pub(super) fn with_means(mut w: Waveforms) -> Waveforms {
    w.series = w
        .cycles
        .iter()
        .filter(|(_, c)| !c.is_empty())
        .map(|(name, c)| {
            let n = c.len() as f64;
            let mean = (0..w.pct_gait.len())
                .map(|k| c.iter().map(|x| x[k]).sum::<f64>() / n)
                .collect();
            (name.clone(), mean)
        })
        .collect();
    w
}

/// Several trials' cycles in one bin: their cycles together, and the means of those.
pub(super) fn merge(a: Waveforms, b: Waveforms) -> Waveforms {
    let mut w = a;
    for (name, c) in b.cycles {
        w.cycles.entry(name).or_default().extend(c);
    }
    with_means(w)
}

/// A file name from a label (letters, digits, `-`, `_`, `.`; the rest `_`).
pub(super) fn file_name(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The reserve (joint rows) and residual (root rows) actuators' names, as OpenSim names its
/// CoordinateActuators.
fn actuator_names(result: &InverseResult) -> Vec<String> {
    result
        .rows
        .iter()
        .zip(&result.root_rows)
        .map(|(row, root)| {
            let row = row.replace(['[', ']'], "");
            if *root {
                format!("residual_{row}")
            } else {
                format!("reserve_{row}")
            }
        })
        .collect()
}

/// The generalised forces inverse dynamics asks of muscles and reserves with the trial's loads,
/// as OpenSim's InverseDynamicsTool writes them (`COORD_moment` in N m, `COORD_force` in N).
pub(super) fn inverse_dynamics_file(
    stem: &str,
    reference: &Reference,
    result: &InverseResult,
) -> (String, Vec<u8>) {
    let frames = result.demand.len();
    let labels = result
        .rows
        .iter()
        .zip(&result.row_translational)
        .map(|(row, t)| {
            let row = row.replace(['[', ']'], "");
            format!("{row}_{}", if *t { "force" } else { "moment" })
        })
        .collect();
    let mut header = BTreeMap::new();
    header.insert("inDegrees".to_owned(), "no".to_owned());
    let storage = Storage {
        name: "Inverse Dynamics Generalized Forces".into(),
        header,
        labels,
        time: (0..frames)
            .map(|k| reference.start + k as f64 / reference.fps)
            .collect(),
        columns: (0..result.rows.len())
            .map(|i| result.demand.iter().map(|r| r[i]).collect())
            .collect(),
    };
    (
        format!("{stem}_inverse_dynamics.sto"),
        storage.to_text().into_bytes(),
    )
}

/// OpenSim's `StaticOptimization_activation.sto` and `_force.sto` for one solve: time, one
/// column per muscle (MJCF names); the force file adds the reserve and residual generalised
/// forces (N m or N).
pub(super) fn storage_files(
    stem: &str,
    reference: &Reference,
    result: &InverseResult,
) -> Vec<(String, Vec<u8>)> {
    let frames = result.activations.len();
    let time: Vec<f64> = (0..frames)
        .map(|k| reference.start + k as f64 / reference.fps)
        .collect();
    let column = |rows: &[Vec<f64>], i: usize| rows.iter().map(|r| r[i]).collect::<Vec<f64>>();
    let header = |kind: &str| {
        let mut h = BTreeMap::new();
        h.insert("inDegrees".to_owned(), "no".to_owned());
        h.insert("DataType".to_owned(), kind.to_owned());
        h
    };
    let activation = Storage {
        name: "Static Optimization".into(),
        header: header("activation"),
        labels: result.muscles.clone(),
        time: time.clone(),
        columns: (0..result.muscles.len())
            .map(|i| column(&result.activations, i))
            .collect(),
    };
    let mut labels = result.muscles.clone();
    labels.extend(actuator_names(result));
    let mut columns: Vec<Vec<f64>> = (0..result.muscles.len())
        .map(|i| {
            if result.forces.len() == frames {
                column(&result.forces, i)
            } else {
                vec![f64::NAN; frames]
            }
        })
        .collect();
    columns.extend((0..result.rows.len()).map(|i| column(&result.residuals, i)));
    let force = Storage {
        name: "Static Optimization".into(),
        header: header("force"),
        labels,
        time,
        columns,
    };
    vec![
        (
            format!("{stem}_activation.sto"),
            activation.to_text().into_bytes(),
        ),
        (format!("{stem}_force.sto"), force.to_text().into_bytes()),
    ]
}
