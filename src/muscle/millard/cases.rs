//! Single-muscle cases in the format of the OpenSim 4.6 reference set
//! (../shared/reference/millard-opensim-4.6): a dynamic case (`dynNN.json`: parameters, a
//! sinusoidal MTU length, a piecewise-linear excitation) simulated to a CSV with the reference's
//! columns, and static equilibrium rows (`static.csv`'s input and output columns).

use std::path::Path;

use super::integrate::{Drive, MuscleState, Tolerance};
use super::params::{Millard, MillardParams};
use super::state::MillardOutputs;
use crate::io::{IoError, csv};
use crate::muscle::MuscleError;

/// The MTU length of a case: offset + amplitude sin(2 pi f t + phase).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Sine {
    pub offset: f64,
    pub amplitude: f64,
    pub frequency_hz: f64,
    pub phase: f64,
    /// The reference's labels (`"sine"`, the formula in words); not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub formula: Option<String>,
}

/// Excitation: linear between (t, u) points, constant outside.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct PiecewiseLinear {
    pub points: Vec<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
}

impl PiecewiseLinear {
    pub fn at(&self, t: f64) -> f64 {
        let p = &self.points;
        if t <= p[0][0] {
            return p[0][1];
        }
        for w in p.windows(2) {
            let ([t0, u0], [t1, u1]) = (w[0], w[1]);
            if t <= t1 {
                return if t1 > t0 {
                    u0 + (u1 - u0) * (t - t0) / (t1 - t0)
                } else {
                    u1
                };
            }
        }
        p[p.len() - 1][1]
    }
}

#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    pub activation: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A dynamic case (`dynNN.json`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicCase {
    pub muscle: String,
    pub max_isometric_force: f64,
    pub optimal_fiber_length: f64,
    pub tendon_slack_length: f64,
    pub pennation_angle_at_optimal: f64,
    pub fiber_damping: f64,
    pub activation_time_constant: f64,
    pub deactivation_time_constant: f64,
    pub minimum_activation: f64,
    pub mtu_length: Sine,
    pub excitation: PiecewiseLinear,
    pub initial: Initial,
    /// Simulated time (s); the reference runs 1 s.
    #[serde(default = "one")]
    pub duration: f64,
    /// Output interval (s); the reference reports every 1 ms.
    #[serde(default = "millisecond")]
    pub output_interval: f64,
    /// What the OpenSim reference ran with and took; kept as the reference's, not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator_accuracy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opensim_wall_s: Option<f64>,
}

/// Bounds on a case's size: an hour of simulated time, 10^7 output rows, and MTU length
/// oscillations up to 100 Hz (a muscle's path is moved by joints, far below that).
const MAX_DURATION_S: f64 = 3600.0;
const MAX_ROWS: f64 = 1e7;
const MAX_FREQUENCY_HZ: f64 = 100.0;

fn one() -> f64 {
    1.0
}
fn millisecond() -> f64 {
    1e-3
}

impl Drive for DynamicCase {
    fn path(&self, t: f64) -> (f64, f64) {
        let s = &self.mtu_length;
        let w = 2.0 * std::f64::consts::PI * s.frequency_hz;
        let arg = w * t + s.phase;
        (
            s.offset + s.amplitude * arg.sin(),
            s.amplitude * w * arg.cos(),
        )
    }
    fn excitation(&self, t: f64) -> f64 {
        self.excitation.at(t)
    }
}

/// The columns of the reference's dynamic CSVs, in order.
pub const DYNAMIC_COLUMNS: [&str; 15] = [
    "time",
    "excitation",
    STATIC_OUTPUTS[0],
    STATIC_OUTPUTS[1],
    STATIC_OUTPUTS[2],
    STATIC_OUTPUTS[3],
    STATIC_OUTPUTS[4],
    STATIC_OUTPUTS[5],
    STATIC_OUTPUTS[6],
    STATIC_OUTPUTS[7],
    STATIC_OUTPUTS[8],
    STATIC_OUTPUTS[9],
    STATIC_OUTPUTS[10],
    STATIC_OUTPUTS[11],
    "fiber_length_along_tendon",
];

/// The outputs in `STATIC_OUTPUTS` order.
fn output_values(o: &MillardOutputs) -> [f64; 12] {
    [
        o.activation,
        o.fiber_length,
        o.pennation_angle,
        o.tendon_length,
        o.tendon_force,
        o.fiber_velocity,
        o.normalized_fiber_velocity,
        o.active_fiber_force,
        o.passive_fiber_elastic_force,
        o.passive_fiber_damping_force,
        o.active_force_length_multiplier,
        o.force_velocity_multiplier,
    ]
}

/// One output row of a dynamic simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub time: f64,
    pub excitation: f64,
    pub outputs: MillardOutputs,
}

impl Sample {
    fn fields(&self) -> Vec<String> {
        let o = &self.outputs;
        std::iter::once(self.time)
            .chain(std::iter::once(self.excitation))
            .chain(output_values(o))
            .chain(std::iter::once(o.fiber_length_along_tendon))
            .map(csv::num)
            .collect()
    }
}

/// Errors of the case runner.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    Muscle(#[from] MuscleError),
    #[error("{path}: {message}")]
    Format { path: String, message: String },
}

impl DynamicCase {
    /// Reads a case file (JSON).
    pub fn read(path: &Path) -> Result<DynamicCase, CaseError> {
        let text = std::fs::read_to_string(path).map_err(|source| IoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let case: DynamicCase = serde_json::from_str(&text).map_err(|e| CaseError::Format {
            path: path.display().to_string(),
            message: format!("line {}, column {}: {e}", e.line(), e.column()),
        })?;
        let bad = |message: &str| CaseError::Format {
            path: path.display().to_string(),
            message: message.to_owned(),
        };
        case.validate().map_err(|m| bad(&m))?;
        Ok(case)
    }

    /// Finite numbers in physical ranges, and a run whose size is bounded before anything is
    /// allocated or integrated.
    fn validate(&self) -> Result<(), String> {
        let p = &self.excitation.points;
        if p.is_empty() {
            return Err("excitation has no points".into());
        }
        if let Some(k) = p
            .iter()
            .position(|[t, u]| !t.is_finite() || !(0.0..=1.0).contains(u))
        {
            return Err(format!(
                "excitation.points[{k}] = {:?}: needs a finite time and an excitation in [0, 1]",
                p[k]
            ));
        }
        if let Some(k) = (1..p.len()).find(|&k| p[k][0] < p[k - 1][0]) {
            return Err(format!("excitation.points[{k}]: times must not decrease"));
        }
        if self.mtu_length.kind.as_deref().is_some_and(|k| k != "sine") {
            return Err("mtu_length.kind: only \"sine\" is simulated".into());
        }
        if self
            .excitation
            .kind
            .as_deref()
            .is_some_and(|k| k != "piecewise_linear")
        {
            return Err("excitation.kind: only \"piecewise_linear\" is simulated".into());
        }
        let s = &self.mtu_length;
        for (name, v) in [
            ("mtu_length.offset", s.offset),
            ("mtu_length.amplitude", s.amplitude),
            ("mtu_length.frequency_hz", s.frequency_hz),
            ("mtu_length.phase", s.phase),
            ("initial.activation", self.initial.activation),
        ] {
            if !v.is_finite() {
                return Err(format!("{name} = {v} is not a finite number"));
            }
        }
        if !(0.0..=MAX_FREQUENCY_HZ).contains(&s.frequency_hz) {
            return Err(format!(
                "mtu_length.frequency_hz = {} is outside [0, {MAX_FREQUENCY_HZ}] Hz",
                s.frequency_hz
            ));
        }
        if !(self.duration > 0.0 && self.duration <= MAX_DURATION_S) {
            return Err(format!(
                "duration = {} s must be positive and at most {MAX_DURATION_S} s",
                self.duration
            ));
        }
        let rows = self.duration / self.output_interval;
        if !(self.output_interval > 0.0 && rows <= MAX_ROWS) {
            return Err(format!(
                "output_interval = {} s gives {rows:.3e} rows over {} s; at most {MAX_ROWS:.0e}",
                self.output_interval, self.duration
            ));
        }
        Ok(())
    }

    /// The muscle of this case.
    pub fn muscle(&self) -> Result<Millard, MuscleError> {
        let mut p = MillardParams::new(
            &self.muscle,
            self.max_isometric_force,
            self.optimal_fiber_length,
            self.tendon_slack_length,
            self.pennation_angle_at_optimal,
        );
        p.fiber_damping = self.fiber_damping;
        p.activation_time_constant = self.activation_time_constant;
        p.deactivation_time_constant = self.deactivation_time_constant;
        p.minimum_activation = self.minimum_activation;
        Millard::new(p)
    }

    /// Starts from static equilibrium at the initial activation, integrates with `tol`, and
    /// reports every `output_interval`.
    pub fn simulate(&self, tol: &Tolerance) -> Result<Vec<Sample>, MuscleError> {
        let m = self.muscle()?;
        let (lmt0, _) = self.path(0.0);
        let a0 = self.initial.activation;
        let eq = m.equilibrium(a0, lmt0, 0.0)?;
        let mut state = MuscleState::new(0.0, a0, eq.fiber_length);
        let n = (self.duration / self.output_interval).round() as usize;
        let mut out = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let t = i as f64 * self.output_interval;
            if i > 0 {
                m.integrate_to(&mut state, t, self, tol)?;
            }
            let (lmt, vmt) = self.path(t);
            let [a, l] = state.at(t);
            let outputs = m.outputs(a, l, lmt, vmt)?;
            out.push(Sample {
                time: t,
                excitation: self.excitation(t),
                outputs,
            });
        }
        Ok(out)
    }
}

/// Writes simulated samples with the reference's columns.
pub fn write_samples(path: &Path, samples: &[Sample], overwrite: bool) -> Result<(), IoError> {
    csv::write(
        path,
        &DYNAMIC_COLUMNS,
        samples.iter().map(Sample::fields),
        overwrite,
    )
}

/// Input columns of `static.csv`.
pub const STATIC_INPUTS: [&str; 9] = [
    "muscle",
    "max_isometric_force",
    "optimal_fiber_length",
    "tendon_slack_length",
    "pennation_angle_at_optimal",
    "fiber_damping",
    "mtu_length",
    "mtu_speed",
    "activation_in",
];

/// Output columns of `static.csv`.
pub const STATIC_OUTPUTS: [&str; 12] = [
    "activation",
    "fiber_length",
    "pennation_angle",
    "tendon_length",
    "tendon_force",
    "fiber_velocity",
    "normalized_fiber_velocity",
    "active_fiber_force",
    "passive_fiber_elastic_force",
    "passive_fiber_damping_force",
    "active_force_length_multiplier",
    "force_velocity_multiplier",
];

/// Static equilibrium (OpenSim's `equilibrateMuscles`) for every row of a table with the input
/// columns; returns the outputs of each row in `STATIC_OUTPUTS` order.
pub fn solve_static(table: &csv::Table) -> Result<Vec<(String, MillardOutputs)>, CaseError> {
    let idx: Vec<usize> = STATIC_INPUTS
        .iter()
        .map(|c| table.column_index(c))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::with_capacity(table.rows.len());
    for r in 0..table.rows.len() {
        let name = table.rows[r][idx[0]].clone();
        let v: Vec<f64> = idx[1..]
            .iter()
            .map(|&c| table.number(r, c))
            .collect::<Result<_, _>>()?;
        let mut p = MillardParams::new(&name, v[0], v[1], v[2], v[3]);
        p.fiber_damping = v[4];
        let m = Millard::new(p)?;
        let (lmt, vmt, a) = (v[5], v[6], v[7]);
        let eq = m.equilibrium(a, lmt, vmt)?;
        out.push((name, m.outputs(a, eq.fiber_length, lmt, vmt)?));
    }
    Ok(out)
}

/// Writes the input table back with the output columns filled.
pub fn write_static(
    path: &Path,
    table: &csv::Table,
    solved: &[(String, MillardOutputs)],
    overwrite: bool,
) -> Result<(), IoError> {
    let idx: Vec<usize> = STATIC_INPUTS
        .iter()
        .map(|c| table.column_index(c))
        .collect::<Result<_, _>>()?;
    let headers: Vec<&str> = STATIC_INPUTS
        .iter()
        .chain(STATIC_OUTPUTS.iter())
        .copied()
        .collect();
    let rows = solved.iter().enumerate().map(|(r, (_, o))| {
        let mut row: Vec<String> = idx.iter().map(|&c| table.rows[r][c].clone()).collect();
        row.extend(output_values(o).map(csv::num));
        row
    });
    csv::write(path, &headers, rows, overwrite)
}

/// Samples of the default curves of a damped and an undamped muscle, in the layout of the
/// reference's `curves.json`: `{mode: {fiber_damping, curve: [[x, value, derivative], ...]}}`.
pub fn curve_samples() -> serde_json::Value {
    use super::curves::{CurveParams, CurveSet};
    let grid = |lo: f64, step: f64, n: usize| (0..n).map(move |i| lo + i as f64 * step);
    let mut root = serde_json::Map::new();
    for (mode, damping) in [("damped", 0.1), ("undamped", 0.0)] {
        let set = CurveSet::build(
            &CurveParams::default(),
            damping >= super::params::MIN_NONZERO_DAMPING,
        );
        let sample = |c: &super::bezier::Curve, xs: &mut dyn Iterator<Item = f64>| {
            xs.map(|x| {
                let (v, d, _) = c.eval(x);
                serde_json::json!([x, v, d])
            })
            .collect::<Vec<_>>()
        };
        root.insert(
            mode.to_owned(),
            serde_json::json!({
                "fiber_damping": damping,
                "active_force_length": sample(&set.active_force_length, &mut grid(0.3, 0.025, 69)),
                "force_velocity": sample(&set.force_velocity, &mut grid(-1.2, 0.05, 49)),
                "fiber_force_length": sample(&set.fiber_force_length, &mut grid(0.9, 0.025, 45)),
                "tendon_force_length": sample(&set.tendon_force_length, &mut grid(0.99, 0.002, 46)),
            }),
        );
    }
    serde_json::Value::Object(root)
}
