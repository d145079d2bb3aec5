//! What every solver shares: the pipelines (which musculotendon model turns activation into
//! force), the weights, the result, and first-order activation dynamics (MuJoCo's and OpenSim's
//! Millard form: tau_act (0.5 + 1.5 a) rising, tau_deact / (0.5 + 1.5 a) falling).

use crate::muscle::millard::Millard;

/// Which musculotendon model turns activation into force, and which problem is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Pipeline {
    /// MuJoCo's muscle (rigid tendon).
    #[serde(rename = "rigid")]
    Rigid,
    /// Millard 2012 with an elastic tendon.
    #[serde(rename = "elastic")]
    Elastic,
    /// OpenSim 4.6's StaticOptimization, exactly: per frame, the sum of squared activations
    /// and of squared reserve controls (torque over optimal force) under the torque balance,
    /// each muscle's force its activation times Millard's active fiber force along a rigid
    /// tendon (`calcInextensibleTendonActiveFiberForce`, no passive force: OpenSim overrides
    /// the actuation), activations within [minimum activation, 1], no activation dynamics.
    #[serde(rename = "opensim-so")]
    OpenSimSo,
}

impl Pipeline {
    pub fn name(self) -> &'static str {
        match self {
            Pipeline::Rigid => "rigid",
            Pipeline::Elastic => "elastic",
            Pipeline::OpenSimSo => "opensim-so",
        }
    }

    /// The pipeline a name gives (`rigid`, `elastic`, `opensim-so`).
    pub fn parse(name: &str) -> Option<Pipeline> {
        [Pipeline::Rigid, Pipeline::Elastic, Pipeline::OpenSimSo]
            .into_iter()
            .find(|p| p.name() == name)
    }

    /// Whether the pipeline needs each muscle's Millard parameters.
    pub fn needs_millard(self) -> bool {
        matches!(self, Pipeline::Elastic | Pipeline::OpenSimSo)
    }
}

/// The Millard muscles of a model, in its muscle order (the `elastic` and `opensim-so`
/// pipelines).
pub struct ElasticMuscles(pub Vec<Millard>);

impl ElasticMuscles {
    /// The model's Millard muscles as [`crate::muscle::sources::millard_muscles`] maps them.
    pub fn of(model: &crate::sim::Model) -> Result<ElasticMuscles, crate::muscle::MuscleError> {
        Ok(ElasticMuscles(crate::muscle::sources::millard_muscles(
            model,
        )?))
    }
}

/// Weights and thresholds.
#[derive(Debug, Clone, Copy)]
pub struct InverseOptions {
    /// Weight of squared reserve torque on joint rows ((N m)^-2).
    pub reserve_weight: f64,
    /// Weight of squared residual force/torque on the root's rows.
    pub residual_weight: f64,
    /// `opensim-so`: the optimal force of the reserve (N m) and residual (N or N m)
    /// CoordinateActuators; a reserve torque T costs (T / optimal force)^2, as in OpenSim.
    pub reserve_optimal_force: f64,
    pub residual_optimal_force: f64,
    /// A foot point at most this far (m) above the frame's lowest foot point can carry ground
    /// reaction ([`crate::retarget::ground::CONTACT_BAND`]).
    pub contact_band: f64,
    /// Regularisation of squared normal and tangential contact force (N^-2).
    pub normal_force_weight: f64,
    pub tangential_force_weight: f64,
    /// A frame whose largest reserve exceeds this (N m) is reported as needing reserves.
    pub reserve_report: f64,
    /// Weight of (a - a_previous)^2 against a^2: damps the frame-to-frame chatter that the
    /// elastic tendon's one-frame-ahead force control would otherwise show. Same for the
    /// rigid and elastic pipelines, so they stay comparable; `opensim-so` has none.
    pub activation_smoothness: f64,
}

impl Default for InverseOptions {
    fn default() -> Self {
        InverseOptions {
            reserve_weight: 1e3,
            residual_weight: 1e3,
            reserve_optimal_force: 1.0,
            residual_optimal_force: 1.0,
            contact_band: crate::retarget::ground::CONTACT_BAND,
            normal_force_weight: 1e-9,
            tangential_force_weight: 1e-7,
            reserve_report: 1.0,
            activation_smoothness: 1.0,
        }
    }
}

impl InverseOptions {
    /// Weight of a squared residual on a joint row (`root` false) or a root row.
    pub(crate) fn row_weight(&self, pipeline: Pipeline, root: bool) -> f64 {
        match (pipeline, root) {
            (Pipeline::OpenSimSo, false) => self.reserve_optimal_force.powi(-2),
            (Pipeline::OpenSimSo, true) => self.residual_optimal_force.powi(-2),
            (_, false) => self.reserve_weight,
            (_, true) => self.residual_weight,
        }
    }
}

/// Activations and what it took to get them.
#[derive(Debug, Clone)]
pub struct InverseResult {
    pub pipeline: Pipeline,
    pub muscles: Vec<String>,
    /// frames x muscles
    pub activations: Vec<Vec<f64>>,
    /// Excitations that activation dynamics turn into `activations` (frames x muscles).
    pub excitations: Vec<Vec<f64>>,
    /// Muscle tensions (N) per frame: what each muscle pulls with at its activation.
    pub forces: Vec<Vec<f64>>,
    /// Names of the rows: independent DoFs by joint (and component).
    pub rows: Vec<String>,
    /// Whether a row belongs to the root.
    pub root_rows: Vec<bool>,
    /// Whether a row is a translation (force, N) rather than a rotation (moment, N m).
    pub row_translational: Vec<bool>,
    /// frames x rows: T' tau - what muscles and ground supplied: the reserve (joint rows) and
    /// residual (root rows) generalised forces.
    pub residuals: Vec<Vec<f64>>,
    /// frames x rows: inverse dynamics (with any measured loads) on the independent rows, what
    /// muscles, reserves and residuals together supply (OpenSim's InverseDynamicsTool output).
    pub demand: Vec<Vec<f64>>,
    /// frames x rows: the demand less the ground reaction the solve placed, i.e. the net joint
    /// moments that muscles and reserves supply (empty where the solve does not place one).
    pub net: Vec<Vec<f64>>,
    /// Total vertical ground reaction per frame (N).
    pub vertical_grf: Vec<f64>,
    /// Per frame, the ground reaction the solve placed at the feet (empty where the ground is
    /// measured, simulated, or not solved frame by frame).
    pub ground: Vec<Vec<crate::retarget::ground::FootForce>>,
    /// Frames where the QP did not converge.
    pub failures: Vec<usize>,
    /// Elastic equilibria without a solution, evaluated with a rigid tendon instead.
    pub equilibrium_fallbacks: usize,
    /// Frames whose largest joint reserve exceeds the report threshold.
    pub needs_reserves: Vec<usize>,
    pub seconds: f64,
    /// For the trajectory solve: the NLP and what IPOPT did (None for per-frame solves).
    pub trajectory: Option<super::collocation::TrajectoryReport>,
    /// For `track`: what the forward simulation did (None for kinematic replay).
    pub track: Option<super::track::TrackReport>,
}

/// Activation bounds one frame `dt` after `a`, under first-order activation dynamics, forward
/// Euler.
pub(crate) fn reachable(a: f64, dt: f64, tau: [f64; 2]) -> (f64, f64) {
    let s = 0.5 + 1.5 * a;
    let up = a + dt * (1.0 - a) / (tau[0] * s);
    let down = a - dt * a * s / tau[1];
    (down.max(0.0), up.min(1.0))
}

/// The excitation that moves activation from `a` to `next` in `dt`.
pub(crate) fn excitation(a: f64, next: f64, dt: f64, tau: [f64; 2]) -> f64 {
    let s = 0.5 + 1.5 * a;
    let rate = (next - a) / dt;
    let u = if rate >= 0.0 {
        a + rate * tau[0] * s
    } else {
        a + rate * tau[1] / s
    };
    u.clamp(0.0, 1.0)
}

/// Seconds that first-order activation dynamics (MuJoCo's and Millard's: tau_act (0.5 + 1.5 a)
/// rising, tau_deact / (0.5 + 1.5 a) falling) take from `a0` to `a1` under the held excitation
/// `u` (beyond `a1` in the direction of travel), integrated in closed form.
fn activation_time(a0: f64, a1: f64, u: f64, tau: [f64; 2]) -> f64 {
    if a1 >= a0 {
        // (0.5 + 1.5 x) / (u - x) = (0.5 + 1.5 u) / (u - x) - 1.5
        tau[0] * ((0.5 + 1.5 * u) * ((u - a0) / (u - a1)).ln() - 1.5 * (a1 - a0))
    } else {
        // 1 / ((u - x)(0.5 + 1.5 x)) = (1 / (u - x) + 1.5 / (0.5 + 1.5 x)) / (0.5 + 1.5 u)
        let log = ((a0 - u) / (a1 - u)).ln() + ((0.5 + 1.5 * a1) / (0.5 + 1.5 * a0)).ln();
        tau[1] * log / (0.5 + 1.5 * u)
    }
}

/// The root of a decreasing `f` on [lo, hi] by bisection (to round-off).
fn bisect(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Activation bounds `dt` after `a` under the exact first-order dynamics: full excitation and
/// none held over `dt` (forward Euler over a 10 ms frame lets a muscle at rest reach full
/// activation; the dynamics reach about half).
pub(crate) fn reachable_exact(a: f64, dt: f64, tau: [f64; 2]) -> (f64, f64) {
    let a = a.clamp(0.0, 1.0);
    // Falling with u = 0: x / (0.5 + 1.5 x) decays as exp(-t / (2 tau_deact)).
    let r = a / (0.5 + 1.5 * a) * (-dt / (2.0 * tau[1])).exp();
    let down = 0.5 * r / (1.0 - 1.5 * r);
    let up = if a >= 1.0 {
        1.0
    } else {
        bisect(a, 1.0, |x| dt - activation_time(a, x, 1.0, tau))
    };
    (down.clamp(0.0, a), up.clamp(a, 1.0))
}

/// The held excitation that moves activation from `a` to `next` in `dt` under the exact
/// dynamics (the inverse of [`reachable_exact`]'s integration), clamped to [0, 1].
pub(crate) fn excitation_exact(a: f64, next: f64, dt: f64, tau: [f64; 2]) -> f64 {
    let (down, up) = reachable_exact(a, dt, tau);
    if next >= up {
        return 1.0;
    }
    if next <= down {
        return 0.0;
    }
    if next > a {
        // The time to reach `next` falls as u rises from `next` to 1.
        bisect(next, 1.0, |u| activation_time(a, next, u, tau) - dt)
    } else if next < a {
        // ... and as u falls from `next` to 0.
        bisect(0.0, next, |u| dt - activation_time(a, next, u, tau))
    } else {
        a
    }
}

/// One step's activation bounds from `a`: exact dynamics, or forward Euler (MuJoCo's integrator).
pub(crate) fn step_bounds(exact: bool, a: f64, dt: f64, tau: [f64; 2]) -> (f64, f64) {
    match exact {
        true => reachable_exact(a, dt, tau),
        false => reachable(a, dt, tau),
    }
}

/// The excitation that moves activation from `a` to `next` in one step, as [`step_bounds`].
pub(crate) fn step_excitation(exact: bool, a: f64, next: f64, dt: f64, tau: [f64; 2]) -> f64 {
    match exact {
        true => excitation_exact(a, next, dt, tau),
        false => excitation(a, next, dt, tau),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Forward Euler of the activation dynamics at `u`, in 10^5 steps over `dt`.
    fn integrate(mut a: f64, u: f64, dt: f64, tau: [f64; 2]) -> f64 {
        let n = 100_000;
        let h = dt / n as f64;
        for _ in 0..n {
            let s = 0.5 + 1.5 * a;
            let t = if u > a { tau[0] * s } else { tau[1] / s };
            a += h * (u - a) / t;
        }
        a
    }

    #[test]
    fn exact_bounds_and_excitations_agree_with_a_fine_integration() {
        let (tau, dt) = ([0.015, 0.05], 0.0105);
        for a in [0.0, 0.01, 0.3, 0.7, 0.99] {
            let (down, up) = reachable_exact(a, dt, tau);
            assert!(
                (up - integrate(a, 1.0, dt, tau)).abs() < 1e-4,
                "{a}: up {up}"
            );
            assert!(
                (down - integrate(a, 0.0, dt, tau)).abs() < 1e-4,
                "{a}: down {down}"
            );
            for next in [0.5 * (a + up), 0.5 * (a + down)] {
                let u = excitation_exact(a, next, dt, tau);
                let reached = integrate(a, u, dt, tau);
                assert!(
                    (reached - next).abs() < 1e-4,
                    "{a} -> {next}: u {u}, {reached}"
                );
            }
        }
        // From rest, forward Euler over the frame reaches 1; the dynamics about half
        // (closed form: 2 ln(1 / (1 - a)) - 1.5 a = dt / tau_act = 0.7 at a = 0.52).
        let (_, up) = reachable_exact(0.0, dt, tau);
        assert!((up - 0.52).abs() < 0.01, "{up}");
        assert_eq!(reachable(0.0, dt, tau).1, 1.0);
    }

    #[test]
    fn the_excitation_reaches_the_activation_it_was_made_for() {
        let tau = [0.01, 0.04];
        for (a, next) in [(0.2, 0.3), (0.5, 0.45), (0.05, 0.05)] {
            let u = excitation(a, next, 0.01, tau);
            // Forward Euler of da/dt = (u - a) / tau(a, u) from a over dt.
            let s = 0.5 + 1.5 * a;
            let t = if u > a { tau[0] * s } else { tau[1] / s };
            assert!(
                (a + 0.01 * (u - a) / t - next).abs() < 1e-12,
                "{a} -> {next}"
            );
        }
        assert_eq!(Pipeline::parse("opensim-so"), Some(Pipeline::OpenSimSo));
        assert_eq!(Pipeline::parse("so"), None);
    }
}
