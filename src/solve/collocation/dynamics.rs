//! The collocation's muscle functions with their first and second derivatives: smoothed
//! activation dynamics, and the Millard 2012 equilibrium in fiber-length form (the fiber length
//! a state, its velocity a control), through `muscle::millard`'s own curves (or, as an option,
//! DeGrooteFregly2016's: `curves`).
//!
//! Activation (first-order dynamics with the activation-dependent time constants of OpenSim's
//! Millard muscle and MuJoCo's): the rate da/dt lies between what the least and the full
//! excitation give,
//!   lo(a) = -(a - a_min) (0.5 + 1.5 a) / tau_deact <= da/dt <= (1 - a) / (tau_act (0.5 + 1.5 a)) = hi(a),
//! and the control is where in that range it lies, w in [0, 1]:
//!   da/dt = lo(a) + w (hi(a) - lo(a))  (`rate`).
//! w is a monotone function of the excitation (w = 0 at a_min, 1 at full excitation), so the
//! feasible rates are exactly those of excitations in [a_min, 1], held by simple bounds on w:
//! as two inequality rows per muscle and node (rate - hi <= 0, rate - lo >= 0), IPOPT added a
//! slack and a multiplier to each, and the system MUMPS factors every iteration was 2.3 times
//! the size. The excitation follows from the rate afterwards (`Curves::excitation`).
//!
//! Equilibrium (OpenSim `Millard2012EquilibriumMuscle`, fixed-width pennation), normalised by
//! Fiso: f_T((l_mt - l_m cos phi) / l_ts) - (a f_L(l~) f_V(v~) + f_PE(l~) + beta v~) cos phi = 0,
//! with l_m = l~ l_opt, l_m cos phi = sqrt(l_m^2 - h^2), h = l_opt sin(phi_opt).

use super::curves::Curves;
use crate::muscle::millard::Millard;

/// A scalar function of up to three variables, its gradient and its Hessian (symmetric).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Second<const N: usize> {
    pub value: f64,
    pub grad: [f64; N],
    pub hess: [[f64; N]; N],
}

/// The highest and the lowest activation rate (1/s) at activation `a`, as functions of `a`
/// (value, slope, curvature), for time constants `tau` and minimum activation `a_min`.
pub fn rate_bounds(a: f64, tau: [f64; 2], a_min: f64) -> [(f64, f64, f64); 2] {
    let s = 0.5 + 1.5 * a;
    let up = (
        (1.0 - a) / (tau[0] * s),
        -2.0 / (tau[0] * s * s),
        6.0 / (tau[0] * s * s * s),
    );
    let lo = (
        -(a - a_min) * s / tau[1],
        -(s + 1.5 * (a - a_min)) / tau[1],
        -3.0 / tau[1],
    );
    [up, lo]
}

/// The activation rate da/dt (1/s) as a function of (a, w): the fraction `w` of the way from
/// the lowest to the highest rate at `a`, given those two as `rate_bounds` has them.
pub fn rate(bounds: [(f64, f64, f64); 2], w: f64) -> Second<2> {
    let [hi, lo] = bounds;
    let (span, span_a) = (hi.0 - lo.0, hi.1 - lo.1);
    Second {
        value: lo.0 + w * span,
        grad: [lo.1 + w * span_a, span],
        hess: [[lo.2 + w * (hi.2 - lo.2), span_a], [span_a, 0.0]],
    }
}

/// The fraction w in [0, 1] that gives the rate `rate` (clamped into the feasible range).
pub fn rate_fraction(bounds: [(f64, f64, f64); 2], rate: f64) -> f64 {
    let [hi, lo] = bounds;
    let span = hi.0 - lo.0;
    if span > 0.0 {
        ((rate - lo.0) / span).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// The elastic muscle's two functions at one node, in (a, l~, v~).
#[derive(Debug, Clone, Copy)]
pub struct Elastic {
    /// Normalised tendon force minus normalised fiber force along the tendon.
    pub equilibrium: Second<3>,
    /// Normalised tendon force f_T (depends on l~ only: grad[1], hess[1][1]).
    pub tendon: Second<3>,
}

/// Both functions at MTU length `mtu_length` (m), normalised fiber length `l` and normalised
/// fiber velocity `v` (per l_opt v_max), activation `a`, with the muscle class `curves`.
pub fn elastic(m: &Millard, curves: Curves, mtu_length: f64, a: f64, l: f64, v: f64) -> Elastic {
    let p = &m.params;
    let lopt = p.optimal_fiber_length;
    let h = m.pennation.height;
    let fl = lopt * l;
    // s = l_m cos(phi) = sqrt(l_m^2 - h^2), c = cos(phi) = s / l_m; derivatives in l~.
    let s = (fl * fl - h * h).max(1e-12 * lopt * lopt).sqrt();
    let s_l = lopt * fl / s;
    let s_ll = -lopt * lopt * h * h / (s * s * s);
    let c = s / fl;
    let c_l = lopt * h * h / (s * fl * fl);
    let c_ll = -lopt * lopt * h * h * (fl * fl + 2.0 * s * s) / (s * s * s * fl * fl * fl);
    // Tendon: l~_t = (l_mt - s) / l_ts.
    let lts = p.tendon_slack_length;
    let lt = (mtu_length - s) / lts;
    let at = curves.at(m, lt, l, v);
    let (ft, ft1, ft2) = at.tendon;
    let (lt_l, lt_ll) = (-s_l / lts, -s_ll / lts);
    let t_l = ft1 * lt_l;
    let t_ll = ft2 * lt_l * lt_l + ft1 * lt_ll;
    // Fiber: P = a f_L f_V + f_PE + beta v.
    let ((fal, fal1, fal2), (fv, fv1, fv2)) = (at.active, at.velocity);
    let ((fpe, fpe1, fpe2), beta) = (at.passive, at.damping);
    let pv = a * fal * fv + fpe + beta * v;
    let (p_a, p_l, p_v) = (fal * fv, a * fal1 * fv + fpe1, a * fal * fv1 + beta);
    let (p_al, p_av) = (fal1 * fv, fal * fv1);
    let (p_ll, p_lv, p_vv) = (a * fal2 * fv + fpe2, a * fal1 * fv1, a * fal * fv2);
    // g = P c.
    let g = pv * c;
    let g_grad = [p_a * c, p_l * c + pv * c_l, p_v * c];
    let g_al = p_al * c + p_a * c_l;
    let g_av = p_av * c;
    let g_ll = p_ll * c + 2.0 * p_l * c_l + pv * c_ll;
    let g_lv = p_lv * c + p_v * c_l;
    let g_vv = p_vv * c;
    let tendon = Second {
        value: ft,
        grad: [0.0, t_l, 0.0],
        hess: [[0.0; 3], [0.0, t_ll, 0.0], [0.0; 3]],
    };
    let equilibrium = Second {
        value: ft - g,
        grad: [-g_grad[0], t_l - g_grad[1], -g_grad[2]],
        hess: [
            [0.0, -g_al, -g_av],
            [-g_al, t_ll - g_ll, -g_lv],
            [-g_av, -g_lv, -g_vv],
        ],
    };
    Elastic {
        equilibrium,
        tendon,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::muscle::millard::MillardParams;

    /// Central differences of a function's value and gradient: an independent check of the
    /// closed-form derivatives.
    fn check<const N: usize>(f: impl Fn([f64; N]) -> Second<N>, x: [f64; N], tol: f64) {
        let at = f(x);
        for i in 0..N {
            let h = 1e-6;
            let (mut xp, mut xm) = (x, x);
            xp[i] += h;
            xm[i] -= h;
            let (fp, fm) = (f(xp), f(xm));
            let num = (fp.value - fm.value) / (2.0 * h);
            let scale = 1.0 + at.grad[i].abs();
            assert!(
                (num - at.grad[i]).abs() < tol * scale,
                "d/dx{i}: {num} vs {}",
                at.grad[i]
            );
            for j in 0..N {
                let num = (fp.grad[j] - fm.grad[j]) / (2.0 * h);
                let scale = 1.0 + at.hess[i][j].abs();
                assert!(
                    (num - at.hess[i][j]).abs() < tol * scale,
                    "d2/dx{i}dx{j}: {num} vs {}",
                    at.hess[i][j]
                );
                assert_eq!(at.hess[i][j], at.hess[j][i]);
            }
        }
    }

    #[test]
    fn rate_bounds_are_millards_rates_at_full_and_minimum_excitation() {
        let m = Millard::new(MillardParams::new("m", 1000.0, 0.1, 0.2, 0.1)).unwrap();
        let tau = [0.01, 0.04];
        for a in [0.02, 0.2, 0.7] {
            let [up, lo] = rate_bounds(a, tau, m.min_activation);
            // OpenSim's calcActivationDerivative at excitation 1 and at the minimum.
            assert!((up.0 - m.activation_derivative(a, 1.0)).abs() < 1e-9 * up.0.abs());
            let want = m.activation_derivative(a, 0.0);
            assert!(
                (lo.0 - want).abs() < 1e-9 * want.abs().max(1.0),
                "{} {want}",
                lo.0
            );
            for (i, b) in [up, lo].into_iter().enumerate() {
                let h = 1e-6;
                let f = |x: f64| rate_bounds(x, tau, m.min_activation)[i];
                let (p, q) = (f(a + h), f(a - h));
                assert!(((p.0 - q.0) / (2.0 * h) - b.1).abs() < 1e-5 * (1.0 + b.1.abs()));
                assert!(((p.1 - q.1) / (2.0 * h) - b.2).abs() < 1e-5 * (1.0 + b.2.abs()));
            }
        }
    }

    #[test]
    fn rate_spans_the_bounds_and_its_derivatives_match_differences() {
        let (tau, a_min) = ([0.01, 0.04], 0.01);
        for c in [Curves::Millard2012, Curves::DeGrooteFregly2016] {
            let f = |x: [f64; 2]| rate(c.rate_bounds(x[0], tau, a_min), x[1]);
            for (a, w) in [(0.05, 0.0), (0.3, 0.4), (0.8, 1.0)] {
                check(f, [a, w], 1e-5);
                let [hi, lo] = c.rate_bounds(a, tau, a_min);
                assert_eq!(f([a, 0.0]).value, lo.0);
                assert!((f([a, 1.0]).value - hi.0).abs() < 1e-12 * hi.0.abs().max(1.0));
                let back = rate_fraction(c.rate_bounds(a, tau, a_min), f([a, w]).value);
                assert!((back - w).abs() < 1e-12, "{back} vs {w}");
            }
        }
    }

    #[test]
    fn equilibrium_derivatives_match_differences() {
        let m = Millard::new(MillardParams::new("m", 1000.0, 0.1, 0.25, 0.3)).unwrap();
        for (lmt, a, l, v) in [
            (0.36, 0.3, 1.0, 0.1),
            (0.34, 0.7, 0.8, -0.3),
            (0.37, 0.05, 1.2, 0.5),
        ] {
            for c in [Curves::Millard2012, Curves::DeGrooteFregly2016] {
                check(
                    |x| elastic(&m, c, lmt, x[0], x[1], x[2]).equilibrium,
                    [a, l, v],
                    1e-4,
                );
                check(
                    |x| elastic(&m, c, lmt, x[0], x[1], x[2]).tendon,
                    [a, l, v],
                    1e-4,
                );
            }
        }
    }
}
