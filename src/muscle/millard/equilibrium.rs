//! Initial fiber equilibrium, as OpenSim's `estimateMuscleFiberState` (called by
//! `computeInitialFiberEquilibrium` and `equilibrateMuscles`): Newton on the fiber length until
//! the fiber force along the tendon equals the tendon force, starting from a tendon stretched
//! by 1%. With a non-zero path speed the speed is shared between fiber and tendon by their
//! stiffnesses in series.

use super::params::Millard;
use crate::muscle::MuscleError;

/// How an equilibrium solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum EquilibriumStatus {
    Converged,
    /// The fiber is at its minimum length; the tendon force is the one at that length.
    AtMinimumLength,
}

/// Result of an equilibrium solve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Equilibrium {
    pub status: EquilibriumStatus,
    pub fiber_length: f64,
    pub fiber_velocity: f64,
    pub tendon_force: f64,
    pub iterations: usize,
    /// Remaining force error (N).
    pub error: f64,
}

/// A fixed sequence replaces OpenSim's `rand()` perturbation on stagnation, so results are
/// reproducible; it is only reached when the Newton derivative vanishes.
const PERTURBATIONS: [f64; 4] = [0.5, -0.5, 0.25, -0.25];

impl Millard {
    /// Fiber length (and velocity) in equilibrium with the tendon at `activation`, MTU length
    /// and speed. Tolerance 1e-8 Fiso, at most 200 iterations, as OpenSim.
    pub fn equilibrium(
        &self,
        activation: f64,
        mtu_length: f64,
        mtu_speed: f64,
    ) -> Result<Equilibrium, MuscleError> {
        let p = &self.params;
        for (what, v) in [
            ("activation", activation),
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
        if !(0.0..=1.0).contains(&activation) {
            return Err(MuscleError::Activation {
                muscle: p.name.clone(),
                value: activation,
            });
        }
        if mtu_length <= self.min_fiber_length_along_tendon {
            return Err(MuscleError::MtuTooShort {
                muscle: p.name.clone(),
                mtu_length,
                min: self.min_fiber_length_along_tendon,
            });
        }
        if p.ignore_tendon_compliance {
            // Nothing to solve: the fiber follows the path.
            let o = self.outputs(activation, self.min_fiber_length, mtu_length, mtu_speed)?;
            return Ok(Equilibrium {
                status: EquilibriumStatus::Converged,
                fiber_length: o.fiber_length,
                fiber_velocity: o.fiber_velocity,
                tendon_force: o.tendon_force,
                iterations: 0,
                error: 0.0,
            });
        }
        let static_solution = mtu_speed.abs() < f64::EPSILON;
        let (fiso, lopt, lts, vmax) = (
            p.max_isometric_force,
            p.optimal_fiber_length,
            p.tendon_slack_length,
            p.max_contraction_velocity,
        );
        let tol = (1e-8 * fiso).max(f64::EPSILON * 10.0);
        let max_iter = 200;
        let a = self.clamp_activation(activation);
        let c = &self.curves;
        let pen = &self.pennation;

        // OpenSim starts from a tendon stretched by 1%. We start where the tendon would carry
        // the force the fiber develops with a slack-length tendon (the tendon curve inverted):
        // usually a Newton step closer. Both converge to the same root within the same force
        // tolerance.
        // That stretch delta0 over-shoots (the fiber, shortened by it, pulls less), so it is cut
        // back by the two stiffnesses in series, delta0 k_t / (k_f + k_t), from the slopes the
        // same curve evaluations give: a Newton step on the linearised balance, for free.
        let mut tl = {
            let l_r = pen.fiber_length(mtu_length, lts).max(self.min_fiber_length);
            let l_rn = l_r / lopt;
            let (fal, dfal) = c.active_force_length.value_slope(l_rn);
            let (fpe, dfpe) = c.fiber_force_length.value_slope(l_rn);
            let cos_r = pen.sin_cos(l_r).1;
            let f = (a * fal + fpe) * cos_r;
            if f > 0.0 {
                let (tl_n, dtl_n) = c.tendon_force_length_inverse.value_slope(f);
                let delta0 = lts * (tl_n - 1.0);
                // Force per metre (in Fiso): fiber along the tendon, tendon.
                let k_f = (a * dfal + dfpe) * cos_r * cos_r / lopt;
                let k_t = 1.0 / (lts * dtl_n);
                let delta = if k_t.is_finite() && k_t > 0.0 && k_f + k_t > 0.5 * k_t {
                    delta0 * k_t / (k_f + k_t)
                } else {
                    delta0
                };
                lts + delta
            } else {
                lts * 1.01
            }
        };
        let mut lce = pen.fiber_length(mtu_length, tl).max(self.min_fiber_length);
        let (mut sin_phi, mut cos_phi) = pen.sin_cos(lce);
        let mut tl_n = tl / lts;
        let mut lce_n = lce / lopt;
        let mut dtl = 0.0;
        let mut dlce = if static_solution {
            0.0
        } else {
            (mtu_speed - dtl) * cos_phi
        };
        let mut dlce_n = if static_solution {
            0.0
        } else {
            dlce / (vmax * lopt)
        };
        let beta = p.fiber_damping;
        let (inv_lopt, inv_lts) = (1.0 / lopt, 1.0 / lts);

        let (mut iter, mut min_ctr) = (0usize, 0usize);
        let mut ferr = 10.0_f64;
        let mut fse = 0.0;
        while ferr.abs() > tol && iter < max_iter && min_ctr < 10 {
            let (fal, dfal, ddfal) = c.active_force_length.value_slope_curvature(lce_n);
            let (fpe, dfpe, ddfpe) = c.fiber_force_length.value_slope_curvature(lce_n);
            let (fse_now, dfse, ddfse) = c.tendon_force_length.value_slope_curvature(tl_n);
            fse = fse_now;
            let fv = if static_solution {
                1.0
            } else {
                c.force_velocity.value(dlce_n)
            };
            let fm = fiso * (a * fal * fv + fpe + beta * dlce_n);
            ferr = fm * cos_phi - fse * fiso;

            // calcFiberStiffness, calc_DFiberForceAT_DFiberLength(AT), calc_DTendonForce_DFiberLength
            let dfm_dlce = fiso * (a * dfal * fv + dfpe) * inv_lopt;
            let dphi_dlce = pen.dangle_dlength(lce);
            let dfmat_dlce = dfm_dlce * cos_phi + fm * (-sin_phi * dphi_dlce);
            let dlceat_dlce = cos_phi - lce * sin_phi * dphi_dlce;
            let dfmat_dlceat = dfmat_dlce / dlceat_dlce;
            let dft_dtl = dfse * fiso * inv_lts;
            let dtl_dlce = -dlceat_dlce;
            let dft_dlce = dft_dtl * dtl_dlce;
            let dferr_dlce = dfmat_dlce - dft_dlce;
            // The balance's curvature, without the pennation angle's own (small) curvature:
            // it turns the Newton step into Halley's, which mostly saves the last iteration.
            let d2ferr_dlce2 = fiso
                * ((a * ddfal * fv + ddfpe) * cos_phi * inv_lopt * inv_lopt
                    - ddfse * dtl_dlce * dtl_dlce * inv_lts * inv_lts);

            if ferr.abs() > tol {
                if dferr_dlce.abs() > f64::EPSILON {
                    // Halley: f f' / (f'^2 - f f''/2), one division on the iteration's chain;
                    // Newton where the curvature term would more than halve or double the step.
                    let d2 = dferr_dlce * dferr_dlce;
                    let den = d2 - 0.5 * ferr * d2ferr_dlce2;
                    lce -= if (0.5 * d2..=2.0 * d2).contains(&den) {
                        ferr * dferr_dlce / den
                    } else {
                        ferr / dferr_dlce
                    };
                } else {
                    lce += 0.5 * PERTURBATIONS[iter % PERTURBATIONS.len()] * lopt;
                }
                if (lce <= self.min_fiber_length && dlce_n <= 0.0) || lce < self.min_fiber_length {
                    min_ctr += 1;
                    lce = self.min_fiber_length;
                }
                (sin_phi, cos_phi) = pen.sin_cos(lce);
                tl = mtu_length - lce * cos_phi;
                lce_n = lce * inv_lopt;
                tl_n = tl * inv_lts;
                if !static_solution {
                    dtl = if (dfmat_dlceat + dft_dtl).abs() > f64::EPSILON && tl_n > 1.0 {
                        let ke = (dfmat_dlceat * dft_dtl) / (dfmat_dlceat + dft_dtl);
                        ke * mtu_speed / dft_dtl
                    } else {
                        mtu_speed
                    };
                    dlce = (mtu_speed - dtl) * cos_phi;
                    dlce_n = dlce / (vmax * lopt);
                }
            }
            iter += 1;
        }

        if ferr.abs() < tol {
            return Ok(Equilibrium {
                status: EquilibriumStatus::Converged,
                fiber_length: lce,
                fiber_velocity: dlce,
                tendon_force: fse * fiso,
                iterations: iter,
                error: ferr,
            });
        }
        if iter < max_iter {
            let lce = self.min_fiber_length;
            let cos_phi = pen.sin_cos(lce).1;
            let tl = mtu_length - lce * cos_phi;
            return Ok(Equilibrium {
                status: EquilibriumStatus::AtMinimumLength,
                fiber_length: lce,
                fiber_velocity: 0.0,
                tendon_force: c.tendon_force_length.value(tl / lts) * fiso,
                iterations: iter,
                error: ferr,
            });
        }
        Err(MuscleError::NoConvergence {
            muscle: p.name.clone(),
            what: "initial fiber equilibrium",
        })
    }
}
