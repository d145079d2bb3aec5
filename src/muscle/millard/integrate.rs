//! Error-controlled integration of the muscle states (activation, fiber length) with the
//! Dormand-Prince 5(4) embedded Runge-Kutta pair, one muscle at a time (muscles with prescribed
//! paths are independent ODEs, so each keeps its own step size) or many in a batch.
//!
//! The error of a step is max(|e_a|, |e_l| / lopt): activation and normalised fiber length are
//! both O(1), so one tolerance serves both. No step allocates.

use super::params::Millard;
use crate::muscle::MuscleError;

/// Integration accuracy and step limits.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tolerance {
    /// Maximum local error per step (activation, normalised fiber length).
    pub accuracy: f64,
    /// Largest step (s).
    pub max_step: f64,
    /// Smallest step before giving up (s).
    pub min_step: f64,
}

impl Default for Tolerance {
    /// HyFyDy-like: a loose local accuracy that keeps activations within about 1e-3.
    fn default() -> Self {
        Tolerance {
            accuracy: 1e-4,
            max_step: 0.02,
            min_step: 1e-10,
        }
    }
}

impl Tolerance {
    /// A tight setting for conformance checks against OpenSim (accuracy 1e-9 there).
    pub fn tight() -> Self {
        Tolerance {
            accuracy: 1e-10,
            max_step: 0.005,
            min_step: 1e-12,
        }
    }
}

/// The states of one muscle and its integrator's memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleState {
    pub time: f64,
    pub activation: f64,
    pub fiber_length: f64,
    /// Step size proposed for the next step.
    pub step: f64,
}

impl MuscleState {
    pub fn new(time: f64, activation: f64, fiber_length: f64) -> MuscleState {
        MuscleState {
            time,
            activation,
            fiber_length,
            step: 1e-3,
        }
    }
}

/// What a muscle sees of the world: MTU length and lengthening speed, and excitation, at t.
pub trait Drive {
    fn path(&self, t: f64) -> (f64, f64);
    fn excitation(&self, t: f64) -> f64;
}

/// Counts from an integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Stats {
    pub steps: u64,
    pub rejected: u64,
    pub evaluations: u64,
}

impl std::ops::AddAssign for Stats {
    fn add_assign(&mut self, o: Stats) {
        self.steps += o.steps;
        self.rejected += o.rejected;
        self.evaluations += o.evaluations;
    }
}

// Dormand-Prince 5(4) tableau.
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// 5th-order weights minus 4th-order weights: the error estimate.
const E: [f64; 7] = [
    35.0 / 384.0 - 5179.0 / 57600.0,
    0.0,
    500.0 / 1113.0 - 7571.0 / 16695.0,
    125.0 / 192.0 - 393.0 / 640.0,
    -2187.0 / 6784.0 + 92097.0 / 339200.0,
    11.0 / 84.0 - 187.0 / 2100.0,
    -1.0 / 40.0,
];

impl Millard {
    fn rhs(&self, t: f64, y: [f64; 2], drive: &impl Drive) -> Result<[f64; 2], MuscleError> {
        let (lmt, vmt) = drive.path(t);
        self.derivatives(y[0], y[1], drive.excitation(t), lmt, vmt)
    }

    /// Advances `state` to `t_end` under `drive`, with error control.
    pub fn integrate_to(
        &self,
        state: &mut MuscleState,
        t_end: f64,
        drive: &impl Drive,
        tol: &Tolerance,
    ) -> Result<Stats, MuscleError> {
        let mut stats = Stats::default();
        let lopt = self.params.optimal_fiber_length;
        let mut y = [state.activation, state.fiber_length];
        let mut t = state.time;
        let mut h = state.step.clamp(tol.min_step, tol.max_step);
        let mut k = [[0.0_f64; 2]; 7];
        k[0] = self.rhs(t, y, drive)?;
        stats.evaluations += 1;
        while t_end - t > 1e-15 * t_end.abs().max(1.0) {
            let last = h >= t_end - t;
            let h_try = if last { t_end - t } else { h };
            for s in 1..7 {
                let mut ys = y;
                for (j, kj) in k.iter().enumerate().take(s) {
                    let aij = A[s][j];
                    if aij != 0.0 {
                        ys[0] += h_try * aij * kj[0];
                        ys[1] += h_try * aij * kj[1];
                    }
                }
                k[s] = self.rhs(t + C[s] * h_try, ys, drive)?;
                stats.evaluations += 1;
            }
            // The 7th stage was evaluated at the 5th-order solution (its A row is b).
            let mut y5 = y;
            let mut e = [0.0; 2];
            for (s, ks) in k.iter().enumerate() {
                if s < 6 {
                    y5[0] += h_try * A[6][s] * ks[0];
                    y5[1] += h_try * A[6][s] * ks[1];
                }
                e[0] += h_try * E[s] * ks[0];
                e[1] += h_try * E[s] * ks[1];
            }
            let err = e[0].abs().max(e[1].abs() / lopt) / tol.accuracy;
            if !err.is_finite() {
                return Err(MuscleError::NonFinite {
                    muscle: self.params.name.clone(),
                    what: "state",
                });
            }
            let factor = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            if err <= 1.0 {
                t = if last { t_end } else { t + h_try };
                y = y5;
                // First same as last: the 7th stage is the derivative at the new point.
                k[0] = k[6];
                stats.steps += 1;
                if !last || factor < 1.0 {
                    h = (h_try * factor).min(tol.max_step);
                }
            } else {
                stats.rejected += 1;
                h = h_try * factor.min(1.0);
                if h < tol.min_step {
                    return Err(MuscleError::StepTooSmall {
                        muscle: self.params.name.clone(),
                        time: t,
                    });
                }
            }
        }
        state.time = t;
        state.activation = y[0];
        state.fiber_length = y[1];
        state.step = h;
        Ok(stats)
    }
}

/// Advances many muscles, each with its own drive, to `t_end`. Allocation-free; the result
/// does not depend on how the caller splits the batch across threads.
pub fn integrate_many<D: Drive>(
    muscles: &[Millard],
    states: &mut [MuscleState],
    drives: &[D],
    t_end: f64,
    tol: &Tolerance,
) -> Result<Stats, MuscleError> {
    let mut stats = Stats::default();
    for ((m, s), d) in muscles.iter().zip(states.iter_mut()).zip(drives) {
        stats += m.integrate_to(s, t_end, d, tol)?;
    }
    Ok(stats)
}
