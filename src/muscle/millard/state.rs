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

/// State derivatives f, their Jacobian J[i][j] = df_i/dy_j (y = activation, fiber length) and
/// the explicit time derivative df/dt.
pub type Linearised = ([f64; 2], [[f64; 2]; 2], [f64; 2]);

/// Length- and velocity-level quantities at one instant, with the curve slopes.
struct Instant {
    a: f64,
    l: f64,
    sin_phi: f64,
    cos_phi: f64,
    l_t: f64,
    fpe: f64,
    dfpe: f64,
    fal: f64,
    dfal: f64,
    fse: f64,
    dfse: f64,
    v_n: f64,
    fv: f64,
    /// dfv/dv at the solution.
    dfv: f64,
    clamped: bool,
}

/// See [`Millard::balance_partials`].
struct BalancePartials {
    dv: f64,
    dl: f64,
    da: f64,
    dlt_dl: f64,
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
        self.damped_norm_fiber_velocity_from(None, a, fal, fpe, fse, cos_phi)
    }

    /// The same Newton solve, started from `start` when given (the integrator passes the last
    /// solution, one or two iterations away) instead of OpenSim's inverse-curve guess. Both
    /// stop at the same force tolerance.
    pub fn damped_norm_fiber_velocity_from(
        &self,
        start: Option<f64>,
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
        let mut v = match start {
            Some(v0) => v0.clamp(-1.0, 1.0),
            None => {
                let fv0 = calc_fv(a.max(0.01), fal.max(0.01), fpe, fse, cos_phi.max(0.01));
                self.curves
                    .force_velocity_inverse
                    .value(fv0)
                    .clamp(-1.0, 1.0)
            }
        };
        let mut err = f64::INFINITY;
        for _ in 0..20 {
            let (fv, dfv) = fv_curve.value_slope(v);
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

    /// Length-level quantities and the normalised fiber velocity (OpenSim's length and velocity
    /// info) at clamped activation and fiber length.
    fn kinematics(
        &self,
        activation: f64,
        fiber_length: f64,
        mtu_length: f64,
        mtu_speed: f64,
        hint: Option<f64>,
    ) -> Result<Instant, MuscleError> {
        let p = &self.params;
        let (lopt, lts) = (p.optimal_fiber_length, p.tendon_slack_length);
        let a = self.clamp_activation(activation);
        if p.ignore_tendon_compliance {
            return Ok(self.rigid_kinematics(a, mtu_length, mtu_speed));
        }
        let l = fiber_length.max(self.min_fiber_length);
        let l_n = l / lopt;
        let (sin_phi, cos_phi) = self.pennation.sin_cos(l);
        let l_t = mtu_length - l * cos_phi;
        let (fpe, dfpe) = self.curves.fiber_force_length.value_slope(l_n);
        let (fal, dfal) = self.curves.active_force_length.value_slope(l_n);
        let (fse, dfse) = self.curves.tendon_force_length.value_slope(l_t / lts);
        let (v_n, fv, dfv) = if self.damped {
            let v = self
                .damped_norm_fiber_velocity_from(hint, a, fal, fpe, fse, cos_phi)
                .or_else(|| {
                    hint.and_then(|_| self.damped_norm_fiber_velocity(a, fal, fpe, fse, cos_phi))
                })
                .ok_or_else(|| MuscleError::NoConvergence {
                    muscle: p.name.clone(),
                    what: "fiber velocity (damped equilibrium)",
                })?;
            let (fv, dfv) = self.curves.force_velocity.value_slope(v);
            (v, fv, dfv)
        } else {
            if !(cos_phi > f64::EPSILON && a > f64::EPSILON && fal > f64::EPSILON) {
                return Err(MuscleError::Singular {
                    muscle: p.name.clone(),
                });
            }
            let fv = calc_fv(a, fal, fpe, fse, cos_phi);
            let (v, dv_dfv) = self.curves.force_velocity_inverse.value_slope(fv);
            (v, fv, 1.0 / dv_dfv)
        };
        let clamped = l <= self.min_fiber_length && v_n <= 0.0;
        Ok(Instant {
            a,
            l,
            sin_phi,
            cos_phi,
            l_t,
            fpe,
            dfpe,
            fal,
            dfal,
            fse,
            dfse,
            v_n,
            fv,
            dfv,
            clamped,
        })
    }

    /// OpenSim's rigid-tendon branch (`ignore_tendon_compliance`): the fiber follows the path
    /// with the tendon at its slack length, its velocity is the path's projected on the fiber,
    /// and the tendon carries the fiber force along it, never compressive.
    fn rigid_kinematics(&self, a: f64, mtu_length: f64, mtu_speed: f64) -> Instant {
        let p = &self.params;
        let (fiso, lopt, lts) = (
            p.max_isometric_force,
            p.optimal_fiber_length,
            p.tendon_slack_length,
        );
        let l = self
            .pennation
            .fiber_length(mtu_length, lts)
            .max(self.min_fiber_length);
        let l_n = l / lopt;
        let (sin_phi, cos_phi) = self.pennation.sin_cos(l);
        let l_t = mtu_length - l * cos_phi;
        let (fpe, dfpe) = self.curves.fiber_force_length.value_slope(l_n);
        let (fal, dfal) = self.curves.active_force_length.value_slope(l_n);
        let buckled = l_t < lts - f64::EPSILON;
        let v_n = if buckled {
            0.0
        } else {
            mtu_speed * cos_phi / (lopt * p.max_contraction_velocity)
        };
        let (fv, dfv) = if buckled {
            (1.0, 0.0)
        } else {
            self.curves.force_velocity.value_slope(v_n)
        };
        let clamped = l <= self.min_fiber_length && v_n <= 0.0;
        let (v_n, fv) = if clamped { (0.0, 1.0) } else { (v_n, fv) };
        let fm = (fiso * (a * fal * fv + fpe + p.fiber_damping * v_n)).max(0.0);
        Instant {
            a,
            l,
            sin_phi,
            cos_phi,
            l_t,
            fpe,
            dfpe,
            fal,
            dfal,
            fse: fm * cos_phi / fiso,
            dfse: 0.0,
            v_n,
            fv,
            dfv,
            clamped,
        }
    }

    fn check_inputs(
        &self,
        a: f64,
        l: f64,
        mtu_length: f64,
        mtu_speed: f64,
    ) -> Result<(), MuscleError> {
        self.check_finite([
            ("activation", a),
            ("fiber_length", l),
            ("mtu_length", mtu_length),
            ("mtu_speed", mtu_speed),
        ])
    }

    fn check_finite(&self, values: [(&'static str, f64); 4]) -> Result<(), MuscleError> {
        match values.iter().find(|(_, v)| !v.is_finite()) {
            Some(&(what, _)) => Err(MuscleError::NonFinite {
                muscle: self.params.name.clone(),
                what,
            }),
            None => Ok(()),
        }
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
        self.check_inputs(activation, fiber_length, mtu_length, mtu_speed)?;
        let k = self.kinematics(activation, fiber_length, mtu_length, mtu_speed, None)?;
        let p = &self.params;
        let fiso = p.max_isometric_force;
        let (v_n, fv) = if k.clamped { (0.0, 1.0) } else { (k.v_n, k.fv) };
        Ok(MillardOutputs {
            activation: k.a,
            fiber_length: k.l,
            pennation_angle: self.pennation.angle(k.l),
            tendon_length: k.l_t,
            tendon_force: k.fse * fiso,
            fiber_velocity: v_n * (p.max_contraction_velocity * p.optimal_fiber_length),
            normalized_fiber_velocity: v_n,
            active_fiber_force: fiso * k.a * k.fal * fv,
            passive_fiber_elastic_force: fiso * k.fpe,
            passive_fiber_damping_force: fiso * p.fiber_damping * v_n,
            active_force_length_multiplier: k.fal,
            force_velocity_multiplier: fv,
            fiber_length_along_tendon: k.l * k.cos_phi,
            clamped: k.clamped,
        })
    }

    /// d(da/dt)/da of [`Millard::activation_derivative`].
    fn activation_jacobian(&self, activation: f64, excitation: f64) -> (f64, f64) {
        let p = &self.params;
        let u = excitation.clamp(self.min_activation, 1.0);
        let a = self.clamp_activation(activation);
        let inside = activation > self.min_activation && activation < 1.0;
        let (tau, dtau) = if u > a {
            (
                p.activation_time_constant * (0.5 + 1.5 * a),
                1.5 * p.activation_time_constant,
            )
        } else {
            let s = 0.5 + 1.5 * a;
            (
                p.deactivation_time_constant / s,
                -1.5 * p.deactivation_time_constant / (s * s),
            )
        };
        let dfda = if inside {
            -1.0 / tau - (u - a) * dtau / (tau * tau)
        } else {
            0.0
        };
        // d/du, for the explicit time dependence through the excitation.
        let inside_u = excitation > self.min_activation && excitation < 1.0;
        (dfda, if inside_u { 1.0 / tau } else { 0.0 })
    }

    /// State derivatives f = (da/dt, dl/dt), their Jacobian J[i][j] = df_i/dy_j (y = a, l) and
    /// the explicit time derivative df/dt, for the linearly implicit integrator.
    pub fn derivatives_with_jacobian(
        &self,
        a: f64,
        l: f64,
        drive: (f64, f64, f64, f64),
        hint: Option<f64>,
    ) -> Result<Linearised, MuscleError> {
        let (u, dudt, mtu_length, mtu_speed) = drive;
        self.check_inputs(a, l, mtu_length, mtu_speed)?;
        let k = self.kinematics(a, l, mtu_length, mtu_speed, hint)?;
        let p = &self.params;
        let (lopt, lts, vmax) = (
            p.optimal_fiber_length,
            p.tendon_slack_length,
            p.max_contraction_velocity,
        );
        let scale = vmax * lopt;
        let (dfa_da, dfa_du) = self.activation_jacobian(a, u);
        let f = [
            self.activation_derivative(a, u),
            if k.clamped || p.ignore_tendon_compliance {
                0.0
            } else {
                k.v_n * scale
            },
        ];
        // With a rigid tendon the fiber length follows the path: not a state.
        if k.clamped || p.ignore_tendon_compliance {
            return Ok((f, [[dfa_da, 0.0], [0.0, 0.0]], [dfa_du * dudt, 0.0]));
        }
        let r = self.balance_partials(&k);
        let activation_free = a > self.min_activation && a < 1.0;
        let (dr_dv, dr_dl) = (r.dv, r.dl);
        let dr_da = if activation_free { r.da } else { 0.0 };
        let dr_dlmt = -k.dfse / lts;
        let j = [
            [dfa_da, 0.0],
            [-dr_da / dr_dv * scale, -dr_dl / dr_dv * scale],
        ];
        let t = [dfa_du * dudt, -dr_dlmt / dr_dv * scale * mtu_speed];
        Ok((f, j, t))
    }

    /// Partial derivatives of the damped equilibrium's residual
    /// R(v, l, a, lMT) = (a fal fv + fpe + beta v) cos(phi) - fse at `k` (the implicit function
    /// theorem's inputs for dl/dt), in a without the activation clamp, and dl_t/dl.
    fn balance_partials(&self, k: &Instant) -> BalancePartials {
        let p = &self.params;
        let (lopt, lts, beta) = (
            p.optimal_fiber_length,
            p.tendon_slack_length,
            p.fiber_damping,
        );
        let dphi_dl = self.pennation.dangle_dlength(k.l);
        let fiber = k.a * k.fal * k.fv + k.fpe + beta * k.v_n;
        let dlt_dl = -(k.cos_phi - k.l * k.sin_phi * dphi_dl);
        BalancePartials {
            dv: (k.a * k.fal * k.dfv + if self.damped { beta } else { 0.0 }) * k.cos_phi,
            dl: (k.a * k.dfal * k.fv + k.dfpe) / lopt * k.cos_phi
                - fiber * k.sin_phi * dphi_dl
                - k.dfse / lts * dlt_dl,
            da: k.fal * k.fv * k.cos_phi,
            dlt_dl,
        }
    }

    /// How the tendon force at the end of a frame of length `dt`, over which activation `a`
    /// was held (excitation equal to activation), changes with that activation, given the
    /// fiber length `l` reached on the path (`mtu_length`, `mtu_speed`) at the frame's end.
    /// Returns (dF/da, s) with s = dl/da, the fiber's sensitivity from the variational
    /// equation s' = v_l s + v_a (v = dl/dt by the implicit function theorem on the damped
    /// equilibrium, as in [`Millard::derivatives_with_jacobian`]) with its coefficients frozen
    /// at the end state: s = v_a (e^(v_l dt) - 1) / v_l, which tends to the quasi-static
    /// -v_a / v_l for a stiff fiber (v_l dt << -1) and to v_a dt for a slow one. Then
    /// dF/da = dF/dl s. The derivatives in a are one-sided at the activation's bounds (the
    /// clamp is ignored), as a linearisation for a >= the minimum activation needs. With a
    /// rigid tendon the force is the fiber's along the path: dF/da = Fiso fal fv cos(phi),
    /// s = 0; a fiber clamped at its minimum length gives (0, 0).
    pub fn held_activation_slope(
        &self,
        a: f64,
        l: f64,
        mtu_length: f64,
        mtu_speed: f64,
        dt: f64,
    ) -> Result<(f64, f64), MuscleError> {
        self.check_inputs(a, l, mtu_length, mtu_speed)?;
        let k = self.kinematics(a, l, mtu_length, mtu_speed, None)?;
        let p = &self.params;
        let fiso = p.max_isometric_force;
        if p.ignore_tendon_compliance {
            let carries = k.fse > 0.0;
            return Ok((
                if carries {
                    fiso * k.fal * k.fv * k.cos_phi
                } else {
                    0.0
                },
                0.0,
            ));
        }
        if k.clamped {
            return Ok((0.0, 0.0));
        }
        let scale = p.max_contraction_velocity * p.optimal_fiber_length;
        let r = self.balance_partials(&k);
        let (v_a, v_l) = (-r.da / r.dv * scale, -r.dl / r.dv * scale);
        let z = v_l * dt;
        let s = if z.abs() < 1e-12 {
            v_a * dt
        } else {
            v_a * dt * z.exp_m1() / z
        };
        let slope = fiso * k.dfse / p.tendon_slack_length * r.dlt_dl * s;
        if !(slope.is_finite() && s.is_finite()) {
            return Err(MuscleError::NonFinite {
                muscle: p.name.clone(),
                what: "activation sensitivity",
            });
        }
        Ok((slope, s))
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
        let rate = if self.params.ignore_tendon_compliance {
            0.0
        } else {
            out.fiber_velocity
        };
        Ok([self.activation_derivative(a, u), rate])
    }

    /// [`Millard::derivatives`] with the fiber-velocity Newton started from `hint` (a nearby
    /// normalised velocity). Returns the derivatives and the normalised fiber velocity.
    pub fn derivatives_from(
        &self,
        hint: Option<f64>,
        a: f64,
        l: f64,
        u: f64,
        mtu_length: f64,
        mtu_speed: f64,
    ) -> Result<([f64; 2], f64), MuscleError> {
        self.check_inputs(a, l, mtu_length, mtu_speed)?;
        let k = self.kinematics(a, l, mtu_length, mtu_speed, hint)?;
        let v_n = if k.clamped { 0.0 } else { k.v_n };
        let scale = self.params.max_contraction_velocity * self.params.optimal_fiber_length;
        let rate = if self.params.ignore_tendon_compliance {
            0.0
        } else {
            v_n * scale
        };
        Ok(([self.activation_derivative(a, u), rate], v_n))
    }
}
