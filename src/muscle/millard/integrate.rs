//! Error-controlled integration of the muscle states (activation, fiber length), one muscle at
//! a time (muscles with prescribed paths are independent ODEs, so each keeps its own step size)
//! or many in a batch. Two embedded methods:
//! - `Rosenbrock23` (default): the L-stable linearly implicit pair of Shampine & Reichelt (1997,
//!   MATLAB's ode23s) with the analytic 2x2 Jacobian. The damped equilibrium muscle is stiff
//!   (fiber damping against a stiff tendon gives time constants well below a millisecond for
//!   short tendons), which limits explicit methods to tiny steps;
//! - `DormandPrince54`: explicit, 5th order, for tight-tolerance conformance runs.
//!
//! The error of a step is max(|e_a|, |e_l| / L) with L = min(lopt, tendon stretch at Fiso): the
//! fiber length error is measured against the length over which the tendon force changes by
//! about Fiso, so one tolerance bounds activation and (normalised) tendon force alike, also for
//! near-rigid tendons. No step allocates.

use super::params::Millard;
use crate::muscle::MuscleError;

/// The embedded pair used to advance the states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Method {
    Rosenbrock23,
    DormandPrince54,
}

/// Integration accuracy and step limits.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tolerance {
    pub method: Method,
    /// Maximum local error per step (activation, normalised fiber length).
    pub accuracy: f64,
    /// Largest step (s).
    pub max_step: f64,
    /// Smallest step before giving up (s).
    pub min_step: f64,
}

impl Default for Tolerance {
    /// HyFyDy-like: a loose local accuracy (1e-3 in activation and normalised fiber length per
    /// step); `cargo bench --bench muscle` reports the resulting error against a run 10^5
    /// times tighter.
    fn default() -> Self {
        Tolerance {
            method: Method::Rosenbrock23,
            accuracy: 1e-3,
            max_step: 0.05,
            min_step: 1e-10,
        }
    }
}

impl Tolerance {
    /// A tight setting for conformance checks against OpenSim (accuracy 1e-9 there).
    pub fn tight() -> Self {
        Tolerance {
            method: Method::DormandPrince54,
            accuracy: 1e-10,
            max_step: 0.005,
            min_step: 1e-12,
        }
    }
}

/// The last accepted Rosenbrock step, kept for its continuous extension.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LastStep {
    t0: f64,
    h: f64,
    y0: [f64; 2],
    k1: [f64; 2],
    k2: [f64; 2],
}

/// The states of one muscle and its integrator's memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleState {
    pub time: f64,
    pub activation: f64,
    pub fiber_length: f64,
    /// Step size proposed for the next step.
    pub step: f64,
    /// Last normalised fiber velocity, to start the next velocity solve from.
    pub velocity_hint: Option<f64>,
    last: Option<LastStep>,
}

impl MuscleState {
    pub fn new(time: f64, activation: f64, fiber_length: f64) -> MuscleState {
        MuscleState {
            time,
            activation,
            fiber_length,
            step: 1e-3,
            velocity_hint: None,
            last: None,
        }
    }

    fn store(&mut self, t: f64, y: [f64; 2], h: f64) {
        self.time = t;
        self.activation = y[0];
        self.fiber_length = y[1];
        self.step = h;
    }

    /// (activation, fiber length) at `t`: the state itself at its own time, or, inside the last
    /// step (the default integrator steps past requested times), the method's continuous
    /// extension y(t0 + s h) = y0 + h (s(1-s)/(1-2d) k1 + s(s-2d)/(1-2d) k2) (Shampine &
    /// Reichelt 1997), which is second-order accurate.
    pub fn at(&self, t: f64) -> [f64; 2] {
        match self.last {
            Some(l) if t >= l.t0 && t < self.time => {
                let d = 1.0 / (2.0 + std::f64::consts::SQRT_2);
                let s = (t - l.t0) / l.h;
                let (c1, c2) = (
                    s * (1.0 - s) / (1.0 - 2.0 * d),
                    s * (s - 2.0 * d) / (1.0 - 2.0 * d),
                );
                [
                    l.y0[0] + l.h * (c1 * l.k1[0] + c2 * l.k2[0]),
                    l.y0[1] + l.h * (c1 * l.k1[1] + c2 * l.k2[1]),
                ]
            }
            _ => [self.activation, self.fiber_length],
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
    /// The length that a unit fiber-length error is measured in (see the module doc).
    fn error_length_scale(&self) -> f64 {
        let p = &self.params;
        if p.ignore_tendon_compliance {
            // No tendon strain (and a rigid tendon's slack length may be a mere offset).
            return p.optimal_fiber_length;
        }
        p.optimal_fiber_length
            .min(p.tendon_slack_length * p.curves.tendon_force_length.strain_at_one_norm_force)
    }

    /// The step after a rejection, or an error once it falls below the minimum.
    fn shrunk_step(
        &self,
        h_try: f64,
        factor: f64,
        tol: &Tolerance,
        t: f64,
    ) -> Result<f64, MuscleError> {
        let h = h_try * factor.min(1.0);
        if h < tol.min_step {
            return Err(MuscleError::StepTooSmall {
                muscle: self.params.name.clone(),
                time: t,
            });
        }
        Ok(h)
    }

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
        match tol.method {
            Method::Rosenbrock23 => self.rosenbrock_to(state, t_end, drive, tol),
            Method::DormandPrince54 => self.dopri_to(state, t_end, drive, tol),
        }
    }

    fn drive_at(t: f64, drive: &impl Drive) -> (f64, f64, f64, f64) {
        const DT: f64 = 1e-7;
        let (lmt, vmt) = drive.path(t);
        let dudt = (drive.excitation(t + DT) - drive.excitation(t - DT)) / (2.0 * DT);
        (drive.excitation(t), dudt, lmt, vmt)
    }

    /// Shampine-Reichelt Rosenbrock 2(3): two evaluations per step (the second, at the new
    /// point, also gives the next step's Jacobian), error from a third-order companion.
    fn rosenbrock_to(
        &self,
        state: &mut MuscleState,
        t_end: f64,
        drive: &impl Drive,
        tol: &Tolerance,
    ) -> Result<Stats, MuscleError> {
        let d = 1.0 / (2.0 + std::f64::consts::SQRT_2);
        let e32 = 6.0 + std::f64::consts::SQRT_2;
        let mut stats = Stats::default();
        let lopt = self.params.optimal_fiber_length;
        let length_scale = self.error_length_scale();
        let mut y = [state.activation, state.fiber_length];
        let mut t = state.time;
        let mut h = state.step.clamp(tol.min_step, tol.max_step);
        if t >= t_end {
            return Ok(stats);
        }
        let (mut f0, mut jac, mut tdot) = self.derivatives_with_jacobian(
            y[0],
            y[1],
            Self::drive_at(t, drive),
            state.velocity_hint,
        )?;
        stats.evaluations += 1;
        let mut last_step = state.last;
        let mut rejected_before = false;
        let scale = self.params.max_contraction_velocity * lopt;
        let mut hint = Some(f0[1] / scale);
        while t < t_end {
            // Steps are not cut at t_end: `MuscleState::at` interpolates inside the last one,
            // so output times do not shorten the steps.
            let h_try = h;
            // W = I - h d J, solved in closed form (2x2).
            let hd = h_try * d;
            let w = [
                [1.0 - hd * jac[0][0], -hd * jac[0][1]],
                [-hd * jac[1][0], 1.0 - hd * jac[1][1]],
            ];
            let det = w[0][0] * w[1][1] - w[0][1] * w[1][0];
            let solve = |b: [f64; 2]| {
                [
                    (w[1][1] * b[0] - w[0][1] * b[1]) / det,
                    (w[0][0] * b[1] - w[1][0] * b[0]) / det,
                ]
            };
            let k1 = solve([f0[0] + hd * tdot[0], f0[1] + hd * tdot[1]]);
            let y1 = [y[0] + 0.5 * h_try * k1[0], y[1] + 0.5 * h_try * k1[1]];
            let d1 = Self::drive_at(t + 0.5 * h_try, drive);
            // Start each velocity solve from the linearised prediction dl/dt + J dy + T dt.
            let predict = |dy: [f64; 2], dt: f64| {
                hint.map(|_| (f0[1] + jac[1][0] * dy[0] + jac[1][1] * dy[1] + tdot[1] * dt) / scale)
            };
            let hint1 = predict([y1[0] - y[0], y1[1] - y[1]], 0.5 * h_try);
            let (f1, _) = self.derivatives_from(hint1, y1[0], y1[1], d1.0, d1.2, d1.3)?;
            let k2r = solve([f1[0] - k1[0], f1[1] - k1[1]]);
            let k2 = [k2r[0] + k1[0], k2r[1] + k1[1]];
            let y_new = [y[0] + h_try * k2[0], y[1] + h_try * k2[1]];
            let t_new = t + h_try;
            let (f2, jac2, tdot2) = self.derivatives_with_jacobian(
                y_new[0],
                y_new[1],
                Self::drive_at(t_new, drive),
                predict([y_new[0] - y[0], y_new[1] - y[1]], h_try),
            )?;
            stats.evaluations += 2;
            let k3 = solve([
                f2[0] - e32 * (k2[0] - f1[0]) - 2.0 * (k1[0] - f0[0]) + hd * tdot[0],
                f2[1] - e32 * (k2[1] - f1[1]) - 2.0 * (k1[1] - f0[1]) + hd * tdot[1],
            ]);
            let e = [
                h_try / 6.0 * (k1[0] - 2.0 * k2[0] + k3[0]),
                h_try / 6.0 * (k1[1] - 2.0 * k2[1] + k3[1]),
            ];
            let err = e[0].abs().max(e[1].abs() / length_scale) / tol.accuracy;
            if !err.is_finite() {
                return Err(MuscleError::NonFinite {
                    muscle: self.params.name.clone(),
                    what: "state",
                });
            }
            // Growth is capped, and none right after a rejection: the curves are only C1 at
            // their section joints, and a bold step after a rejection usually fails again.
            let growth = if rejected_before { 1.0 } else { 2.0 };
            let factor = if err == 0.0 {
                growth
            } else {
                (0.8 * err.powf(-1.0 / 3.0)).clamp(0.2, growth)
            };
            if err <= 1.0 {
                last_step = Some(LastStep {
                    t0: t,
                    h: h_try,
                    y0: y,
                    k1,
                    k2,
                });
                t = t_new;
                y = y_new;
                (f0, jac, tdot) = (f2, jac2, tdot2);
                hint = Some(f0[1] / scale);
                stats.steps += 1;
                rejected_before = false;
                h = (h_try * factor).min(tol.max_step);
            } else {
                stats.rejected += 1;
                rejected_before = true;
                h = self.shrunk_step(h_try, factor, tol, t)?;
            }
        }
        state.store(t, y, h);
        state.velocity_hint = hint;
        state.last = last_step;
        Ok(stats)
    }

    /// Dormand-Prince 5(4) with first-same-as-last.
    fn dopri_to(
        &self,
        state: &mut MuscleState,
        t_end: f64,
        drive: &impl Drive,
        tol: &Tolerance,
    ) -> Result<Stats, MuscleError> {
        let mut stats = Stats::default();

        let length_scale = self.error_length_scale();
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
            let err = e[0].abs().max(e[1].abs() / length_scale) / tol.accuracy;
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
                h = self.shrunk_step(h_try, factor, tol, t)?;
            }
        }
        state.store(t, y, h);
        state.last = None;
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
