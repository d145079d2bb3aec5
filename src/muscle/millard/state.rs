//! The muscle at one instant: from the states (activation, fiber length) and the path (MTU
//! length and lengthening speed) to fiber velocity, forces and state derivatives, as OpenSim's
//! `calcMuscleLengthInfo`, `calcFiberVelocityInfo`, `calcMuscleDynamicsInfo` and
//! `calcActivationDerivative`.

use super::params::Millard;
use crate::muscle::MuscleError;

/// Everything OpenSim reports about a Millard muscle at one instant (SI units).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct MillardOutputs {
    pub activation: f64,
    pub fiber_length: f64,
    pub pennation_angle: f64,
    pub tendon_length: f64,
    pub tendon_force: f64,
    pub fiber_velocity: f64,
    pub normalized_fiber_velocity: f64,
    pub active_fiber_force: f64,
    pub passive_fiber_elastic_force: f64,
    pub passive_fiber_damping_force: f64,
    pub active_force_length_multiplier: f64,
    pub force_velocity_multiplier: f64,
    pub fiber_length_along_tendon: f64,
    /// Whether the fiber sits at its minimum length (velocity forced to 0).
    pub clamped: bool,
}

/// OpenSim's `calcFv`: the force-velocity multiplier that balances the tendon.
#[inline]
fn calc_fv(a: f64, fal: f64, fpe: f64, fse: f64, cos_phi: f64) -> f64 {
    (fse / cos_phi - fpe) / (a * fal)
}

impl Millard {
    /// `calcActivationDerivative`: first-order dynamics with activation-dependent time
    /// constants; excitation and activation are clamped to [min_activation, 1].
    pub fn activation_derivative(&self, activation: f64, excitation: f64) -> f64 {
        let u = excitation.clamp(self.min_activation, 1.0);
        let a = self.clamp_activation(activation);
        let p = &self.params;
        let tau = if u > a {
            p.activation_time_constant * (0.5 + 1.5 * a)
        } else {
            p.deactivation_time_constant / (0.5 + 1.5 * a)
        };
        (u - a) / tau
    }

    /// `calcDampedNormFiberVelocity`: Newton on the normalised fiber velocity of
    /// Fiso (a fal fv(v) + fpe + beta v) cos(phi) = Fiso fse, started from the inverse
    /// force-velocity curve. Returns `None` when it does not converge in 20 iterations.
    pub fn damped_norm_fiber_velocity(
        &self,
        a: f64,
        fal: f64,
        fpe: f64,
        fse: f64,
        cos_phi: f64,
    ) -> Option<f64> {
        let fiso = self.params.max_isometric_force;
        let beta = self.params.fiber_damping;
        let tol = (1.0e-10 * fiso).max(f64::EPSILON * 100.0);
        let fv_curve = &self.curves.force_velocity;
        let fv0 = calc_fv(a.max(0.01), fal.max(0.01), fpe, fse, cos_phi.max(0.01));
        let mut v = self
            .curves
            .force_velocity_inverse
            .value(fv0)
            .clamp(-1.0, 1.0);
        let mut err = f64::INFINITY;
        for _ in 0..20 {
            let (fv, dfv, _) = fv_curve.eval(v);
            let fiber_force = fiso * (a * fal * fv + fpe + beta * v);
            err = fiber_force * cos_phi - fse * fiso;
            if err.abs() <= tol {
                break;
            }
            let derr = fiso * (a * fal * dfv + beta) * cos_phi;
            if derr.abs() > f64::EPSILON {
                v -= err / derr;
            } else {
                // Cannot happen for beta > 0 (the derivative is >= beta Fiso cos(phi)).
                return None;
            }
        }
        (err.abs() <= tol).then_some(v)
    }

    /// The muscle's outputs for activation state `activation`, fiber length state
    /// `fiber_length`, and the path's `mtu_length` / `mtu_speed`.
    pub fn outputs(
        &self,
        activation: f64,
        fiber_length: f64,
        mtu_length: f64,
        mtu_speed: f64,
    ) -> Result<MillardOutputs, MuscleError> {
        let p = &self.params;
        let (fiso, lopt, lts) = (
            p.max_isometric_force,
            p.optimal_fiber_length,
            p.tendon_slack_length,
        );
        for (what, v) in [
            ("activation", activation),
            ("fiber_length", fiber_length),
            ("mtu_length", mtu_length),
            ("mtu_speed", mtu_speed),
        ] {
            if !v.is_finite() {
                return Err(MuscleError::NonFinite {
                    muscle: p.name.clone(),
                    what,
                });
            }
        }
        let a = self.clamp_activation(activation);
        // Length info.
        let l = fiber_length.max(self.min_fiber_length);
        let l_n = l / lopt;
        let phi = self.pennation.angle(l);
        let (sin_phi, cos_phi) = phi.sin_cos();
        let l_t = mtu_length - l * cos_phi;
        let fpe = self.curves.fiber_force_length.value(l_n);
        let fal = self.curves.active_force_length.value(l_n);
        let fse = self.curves.tendon_force_length.value(l_t / lts);
        let vmax = p.max_contraction_velocity;
        // Velocity info.
        let (mut v_n, mut fv) = if self.damped {
            let v = self
                .damped_norm_fiber_velocity(a, fal, fpe, fse, cos_phi)
                .ok_or_else(|| MuscleError::NoConvergence {
                    muscle: p.name.clone(),
                    what: "fiber velocity (damped equilibrium)",
                })?;
            (v, self.curves.force_velocity.value(v))
        } else {
            if !(cos_phi > f64::EPSILON && a > f64::EPSILON && fal > f64::EPSILON) {
                return Err(MuscleError::Singular {
                    muscle: p.name.clone(),
                });
            }
            let fv = calc_fv(a, fal, fpe, fse, cos_phi);
            (self.curves.force_velocity_inverse.value(fv), fv)
        };
        let mut v = v_n * vmax * lopt;
        let clamped = l <= self.min_fiber_length && v <= 0.0;
        if clamped {
            v = 0.0;
            v_n = 0.0;
            fv = 1.0;
        }
        let _ = sin_phi;
        let beta = p.fiber_damping;
        Ok(MillardOutputs {
            activation: a,
            fiber_length: l,
            pennation_angle: phi,
            tendon_length: l_t,
            tendon_force: fse * fiso,
            fiber_velocity: v,
            normalized_fiber_velocity: v_n,
            active_fiber_force: fiso * a * fal * fv,
            passive_fiber_elastic_force: fiso * fpe,
            passive_fiber_damping_force: fiso * beta * v_n,
            active_force_length_multiplier: fal,
            force_velocity_multiplier: fv,
            fiber_length_along_tendon: l * cos_phi,
            clamped,
        })
    }

    /// State derivatives (da/dt, dl/dt) at activation `a`, fiber length `l`, excitation `u`.
    pub fn derivatives(
        &self,
        a: f64,
        l: f64,
        u: f64,
        mtu_length: f64,
        mtu_speed: f64,
    ) -> Result<[f64; 2], MuscleError> {
        let out = self.outputs(a, l, mtu_length, mtu_speed)?;
        Ok([self.activation_derivative(a, u), out.fiber_velocity])
    }
}
