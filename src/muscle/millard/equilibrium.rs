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
    /// Remaining force error (N): the residual at the last evaluation, or, for a static solve
    /// that stopped on a bound of the residual at the point it returns, that bound.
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
        // A rigid tendon's non-positive slack length is an offset that lengthens the fiber.
        if mtu_length - p.tendon_slack_length.min(0.0) <= self.min_fiber_length_along_tendon {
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
        // That stretch delta0 over-shoots (the fiber, shortened by it, pulls less). The stretch
        // delta with delta = delta_t(F_f(delta)) (tendon stretch at the fiber's force along the
        // tendon) takes one Halley step from 0 with the slopes and curvatures the same curve
        // evaluations give: for free.
        let mut tl = {
            let l_r = pen.fiber_length(mtu_length, lts).max(self.min_fiber_length);
            let l_rn = l_r / lopt;
            let (fal, dfal, ddfal) = c.active_force_length.value_slope_curvature(l_rn);
            let (fpe, dfpe, ddfpe) = c.fiber_force_length.value_slope_curvature(l_rn);
            let (sin_r, cos_r) = pen.sin_cos(l_r);
            let f = (a * fal + fpe) * cos_r;
            if f > 0.0 {
                let (tl_n, dtl_n, ddtl_n) = c.tendon_force_length_inverse.value_slope_curvature(f);
                let delta0 = lts * (tl_n - 1.0);
                // In Fiso and metres: the fiber force along the tendon, G(x) = F(l) cos(phi)
                // with x = l cos(phi) the fiber along the tendon, falls by k_f = G' per metre
                // of stretch and curves by c_f = G'': with w = sin^2(phi) and dl/dx = cos,
                // G' = F' c^2 + F w / l and G'' = F'' c^3 + 3 F' w c / l - 3 F w c / l^2.
                let (w, inv_l) = (sin_r * sin_r, 1.0 / l_r);
                let (f_n, df_n, ddf_n) = (
                    a * fal + fpe,
                    (a * dfal + dfpe) / lopt,
                    (a * ddfal + ddfpe) / (lopt * lopt),
                );
                let k_f = df_n * cos_r * cos_r + f_n * w * inv_l;
                let c_f = ddf_n * cos_r * cos_r * cos_r + 3.0 * df_n * w * cos_r * inv_l
                    - 3.0 * f_n * w * cos_r * inv_l * inv_l;
                let (s_t, q_t) = (lts * dtl_n, lts * ddtl_n);
                let dg = 1.0 + s_t * k_f;
                let ddg = -(q_t * k_f * k_f + s_t * c_f);
                let delta = if dg.is_finite() && dg > 0.5 {
                    let halley = 1.0 + 0.5 * delta0 * ddg / (dg * dg);
                    if (0.5..=2.0).contains(&halley) {
                        delta0 / (dg * halley)
                    } else {
                        delta0 / dg
                    }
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
            // With a fixed width h, dphi/dl = -tan(phi) / l: OpenSim's
            // -sin(phi) dphi/dl is cos' = s^2 / (c l), and d(l cos)/dl = c + s^2 / c = 1 / c,
            // which spares its root and two divisions.
            let (s2, inv_c, inv_l) = (sin_phi * sin_phi, 1.0 / cos_phi, 1.0 / lce);
            let dcos = s2 * inv_c * inv_l;
            let dfm_dlce = fiso * (a * dfal * fv + dfpe) * inv_lopt;
            let dfmat_dlce = dfm_dlce * cos_phi + fm * dcos;
            let dlceat_dlce = inv_c;
            let dfmat_dlceat = dfmat_dlce * cos_phi;
            let dft_dtl = dfse * fiso * inv_lts;
            let dtl_dlce = -dlceat_dlce;
            let dft_dlce = dft_dtl * dtl_dlce;
            let dferr_dlce = dfmat_dlce - dft_dlce;
            // The balance's curvature, the pennation's included (cos'' = -s^2 (3 + s^2/c^2) /
            // (c l^2), tl' = -1/c, tl'' = s^2 / (c^3 l)), with the fiber velocity held: it
            // turns the Newton step into Halley's.
            let ddcos = -s2 * inv_c * inv_l * inv_l * (3.0 + s2 * inv_c * inv_c);
            let ddtl = s2 * inv_c * inv_c * inv_c * inv_l;
            let d2fm_dlce2 = fiso * (a * ddfal * fv + ddfpe) * inv_lopt * inv_lopt;
            let d2ferr_dlce2 = d2fm_dlce2 * cos_phi + 2.0 * dfm_dlce * dcos + fm * ddcos
                - fiso * (ddfse * inv_c * inv_c * inv_lts * inv_lts + dfse * ddtl * inv_lts);

            if ferr.abs() > tol {
                let mut predicted = None;
                if dferr_dlce.abs() > f64::EPSILON {
                    // Halley: f f' / (f'^2 - f f''/2), one division on the iteration's chain;
                    // Newton where the curvature term would more than halve or double the step.
                    let d2 = dferr_dlce * dferr_dlce;
                    let den = d2 - 0.5 * ferr * d2ferr_dlce2;
                    let halley = (0.5 * d2..=2.0 * d2).contains(&den);
                    let step = if halley {
                        ferr * dferr_dlce / den
                    } else {
                        ferr / dferr_dlce
                    };
                    // A static solve stops after a Halley step whose residual is bounded below
                    // half the tolerance, skipping the evaluation that would only confirm
                    // it: with N the Newton step and r = -N f'' / (2 f'), the quadratic Taylor
                    // model leaves f'' N^2 |r| / (2 (1 + r)^2), and the remainder is at most
                    // max|f'''| |step|^3 / 6 over the step (bounded below).
                    let newton = ferr / dferr_dlce;
                    if static_solution && halley && step.abs() < 1e-3 * lce * cos_phi * cos_phi {
                        let r = -0.5 * newton * d2ferr_dlce2 / dferr_dlce;
                        let quadratic = 0.5 * d2ferr_dlce2.abs() * newton * newton * r.abs()
                            / ((1.0 + r) * (1.0 + r));
                        // f''' = F''' c + 3 F'' c' + 3 F' c'' + F c''' + T''' x'^3 - 3 T'' x' x''
                        // + T' x''' (F fiber force, T tendon force, x = l c, x' = 1/c,
                        // x'' = -w / (l c^3), x''' = 3 w / (l^2 c^5), w = sin^2,
                        // c''' = (3 w^3 / c^5 + 9 w^2 / c^3 + 12 w / c) / l^3).
                        let (w, ic) = (s2, inv_c);
                        // The curves' third derivatives bounded over the sections the step
                        // crosses (fiber and tendon lengths move by step and step / c).
                        let (l0, l1) = (lce_n, lce_n - step * inv_lopt);
                        let (t0, t1) = (tl_n, tl_n + step * ic * inv_lts);
                        let f3 = fiso
                            * (a * c.active_force_length.third_derivative_bound(l0, l1)
                                + c.fiber_force_length.third_derivative_bound(l0, l1))
                            * inv_lopt.powi(3);
                        let t3 = fiso
                            * c.tendon_force_length.third_derivative_bound(t0, t1)
                            * inv_lts.powi(3);
                        // The local factors bounded over the step: F'' moves by at most
                        // f3 |step|, F' by F'' |step| and so on; the tendon length moves by
                        // |step| / c. The pennation's factors change by under 1% over a step
                        // below 1e-3 l c^2 (d c / c = w / (c^2 l) d l), hence the 5% margin.
                        let d = step.abs();
                        let f2 = d2fm_dlce2.abs() + f3 * d;
                        let f1 = dfm_dlce.abs() + f2 * d;
                        let f0 = fm.abs() + f1 * d;
                        let t2 = (fiso * ddfse * inv_lts * inv_lts).abs() + t3 * d * ic;
                        let t1 = (fiso * dfse * inv_lts).abs() + t2 * d * ic;
                        let dddcos = inv_l.powi(3)
                            * (3.0 * w.powi(3) * ic.powi(5)
                                + 9.0 * w * w * ic.powi(3)
                                + 12.0 * w * ic);
                        let dddx = 3.0 * w * inv_l * inv_l * ic.powi(5);
                        let bound = f3 * cos_phi
                            + 3.0 * f2 * dcos.abs()
                            + 3.0 * f1 * ddcos.abs()
                            + f0 * dddcos
                            + t3 * ic.powi(3)
                            + 3.0 * t2 * ic * ddtl
                            + t1 * dddx;
                        let cubic = 1.05 * bound * d.powi(3) / 6.0;
                        let error = quadratic + cubic;
                        if error < 0.5 * tol {
                            predicted = Some(error);
                        }
                    }
                    lce -= step;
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
                let dtl_n = tl * inv_lts - tl_n;
                tl_n = tl * inv_lts;
                if let Some(error) = predicted.filter(|_| lce > self.min_fiber_length) {
                    // The tendon force at the new point from the curve's Taylor series: its
                    // remainder is the T''' term of the residual's bound, under half the tolerance.
                    return Ok(Equilibrium {
                        status: EquilibriumStatus::Converged,
                        fiber_length: lce,
                        fiber_velocity: 0.0,
                        tendon_force: (fse + dtl_n * (dfse + 0.5 * dtl_n * ddfse)) * fiso,
                        iterations: iter + 1,
                        error,
                    });
                }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::muscle::millard::MillardParams;

    /// A static solve may stop on its predicted residual without evaluating the curves at the
    /// point it returns. Evaluated there afresh (the curves' Newton path, not the solver's
    /// Taylor shortcut), the fiber force along the tendon must balance the tendon force to
    /// OpenSim's tolerance, and the reported tendon force must be the tendon curve's value.
    #[test]
    fn static_solutions_balance_where_they_stop() {
        let mut stopped_on_prediction = 0;
        for (i, pennation) in [0.0, 0.15, 0.35].into_iter().enumerate() {
            for lts_over_lopt in [0.3, 1.5, 4.0] {
                let lopt = 0.1;
                let lts = lts_over_lopt * lopt;
                let name = format!("synthetic_{i}_{lts_over_lopt}");
                let m = Millard::new(MillardParams::new(&name, 1000.0, lopt, lts, pennation))
                    .expect("valid");
                let (fiso, c, pen) = (1000.0, &m.curves, &m.pennation);
                for k in 0..=20 {
                    for a in [0.05, 0.4, 1.0] {
                        let mtu = lts + lopt * (0.6 + 0.05 * k as f64);
                        let e = m.equilibrium(a, mtu, 0.0).expect("solves");
                        if e.status != EquilibriumStatus::Converged {
                            continue;
                        }
                        let l = e.fiber_length;
                        let cos = pen.angle(l).cos();
                        let fse = c.tendon_force_length.eval((mtu - l * cos) / lts).0;
                        let fal = c.active_force_length.eval(l / lopt).0;
                        let fpe = c.fiber_force_length.eval(l / lopt).0;
                        let a_eff = m.clamp_activation(a);
                        let balance = fiso * ((a_eff * fal + fpe) * cos - fse);
                        assert!(
                            balance.abs() < 1e-8 * fiso,
                            "{name} a={a} mtu={mtu}: {balance}"
                        );
                        assert!((e.tendon_force - fse * fiso).abs() < 5e-9 * fiso);
                        stopped_on_prediction += usize::from(e.error.abs() < 1e-2 * 1e-8 * fiso);
                    }
                }
            }
        }
        // The shortcut is exercised, not only the evaluated stop.
        assert!(stopped_on_prediction > 100, "{stopped_on_prediction}");
    }
}
