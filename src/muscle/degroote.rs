//! OpenSim's `DeGrooteFregly2016Muscle` (De Groote et al. 2016, with OpenSim's adjusted
//! constants), the muscle MocoInverse solves with: its four curves with first and second
//! derivatives, and its activation dynamics. They are an option of the trajectory solve, so that
//! it can be compared with MocoInverse curve for curve (`solve::collocation::Curves`).
//!
//! Constants and forms are `DeGrooteFregly2016Muscle.h`'s (OpenSim 4.6):
//! - active force-length: the sum of three Gaussian-like terms b1 exp(-(x-b2)^2 / (2 (b3+b4 x)^2));
//! - passive: (exp(kPE (l-1)/e0) - exp(kPE (0.2-1)/e0)) / (exp(kPE) - exp(kPE (0.2-1)/e0)),
//!   zero at the shortest fiber (0.2 l_opt), one at l = 1 + e0;
//! - force-velocity: d1 ln(t + sqrt(t^2+1)) + d4, t = d2 v + d3, through (-1, 0) and (0, 1);
//! - tendon: c1 exp(kT (l_t - 1)) - c3, kT = ln((1 + c3) / c1) / e_T, zero at slack, one at
//!   strain e_T;
//! - activation: da/dt = (e - a) [(f + 1/2) / (tau_a z) + (1/2 - f) z / tau_d], z = 1/2 + 3a/2,
//!   f = tanh(0.1 (e - a)) / 2.
//!
//! `replaceMuscles` (what `ModOpReplaceMusclesWithDeGrooteFregly2016` calls) keeps a Millard
//! muscle's Fiso, lengths, pennation, maximum velocity, damping, time constants, and its
//! passive and tendon curves' strains at Fiso: [`DeGrooteFregly2016::of`] does the same.

use super::millard::MillardParams;

/// Active force-length terms (b1, b2, b3, b4), OpenSim's values (b11 set so that f_L(1) = 1).
const ACTIVE: [[f64; 4]; 3] = [
    [
        0.8150671134243542,
        1.055033428970575,
        0.162384573599574,
        0.063303448465465,
    ],
    [
        0.433004984392647,
        0.716775413397760,
        -0.029947116970696,
        0.200356847296188,
    ],
    [0.1, 1.0, 0.353553390593274, 0.0],
];
const K_PE: f64 = 4.0;
const C1: f64 = 0.2;
const C3: f64 = 0.2;
const D1: f64 = -0.3211346127989808;
const D2: f64 = -8.149;
const D3: f64 = -0.374;
const D4: f64 = 0.8825327733249912;
/// The activation dynamics' tanh steepness.
const TANH_STEEPNESS: f64 = 0.1;

/// The shortest normalised fiber length the curves are defined for (the passive curve's zero).
pub const MIN_NORM_FIBER_LENGTH: f64 = 0.2;
/// The bounds of the normalised tendon force state.
pub const MAX_NORM_TENDON_FORCE: f64 = 5.0;

/// Value, slope and curvature of a curve at a point.
pub type Curve3 = (f64, f64, f64);

/// One muscle's DeGrooteFregly2016 curves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeGrooteFregly2016 {
    /// Fiber strain at one normalised passive force (e0).
    pub passive_fiber_strain_at_one_norm_force: f64,
    /// Tendon strain at one normalised force (e_T).
    pub tendon_strain_at_one_norm_force: f64,
}

impl DeGrooteFregly2016 {
    /// The curves `replaceMuscles` gives a Millard muscle: its curves' strains at Fiso.
    pub fn of(p: &MillardParams) -> DeGrooteFregly2016 {
        DeGrooteFregly2016 {
            passive_fiber_strain_at_one_norm_force: p
                .curves
                .fiber_force_length
                .strain_at_one_norm_force,
            tendon_strain_at_one_norm_force: p.curves.tendon_force_length.strain_at_one_norm_force,
        }
    }

    fn k_t(&self) -> f64 {
        ((1.0 + C3) / C1).ln() / self.tendon_strain_at_one_norm_force
    }

    /// Active force-length multiplier at normalised fiber length `l`.
    pub fn active_force_length(&self, l: f64) -> Curve3 {
        ACTIVE.iter().fold((0.0, 0.0, 0.0), |acc, b| {
            let g = gaussian_like(l, b);
            (acc.0 + g.0, acc.1 + g.1, acc.2 + g.2)
        })
    }

    /// Passive fiber force-length multiplier.
    pub fn passive_force_length(&self, l: f64) -> Curve3 {
        let k = K_PE / self.passive_fiber_strain_at_one_norm_force;
        let offset = (k * (MIN_NORM_FIBER_LENGTH - 1.0)).exp();
        let denom = K_PE.exp() - offset;
        let e = (k * (l - 1.0)).exp();
        ((e - offset) / denom, k * e / denom, k * k * e / denom)
    }

    /// Force-velocity multiplier at normalised fiber velocity `v` (-1 = v_max shortening).
    pub fn force_velocity(v: f64) -> Curve3 {
        let t = D2 * v + D3;
        let r = (t * t + 1.0).sqrt();
        (
            D1 * (t + r).ln() + D4,
            D1 * D2 / r,
            -D1 * D2 * D2 * t / (r * r * r),
        )
    }

    /// Tendon force multiplier at normalised tendon length `lt`.
    pub fn tendon_force_length(&self, lt: f64) -> Curve3 {
        let k = self.k_t();
        let e = C1 * (k * (lt - 1.0)).exp();
        (e - C3, k * e, k * k * e)
    }

    /// The normalised tendon length at normalised tendon force `f`.
    pub fn tendon_length_at(&self, f: f64) -> f64 {
        ((f + C3) / C1).ln() / self.k_t() + 1.0
    }
}

/// b1 exp(-q^2 / 2), q = (x - b2) / (b3 + b4 x), with its two derivatives in x.
fn gaussian_like(x: f64, b: &[f64; 4]) -> Curve3 {
    let w = b[2] + b[3] * x;
    let q = (x - b[1]) / w;
    let q1 = (b[2] + b[1] * b[3]) / (w * w);
    let q2 = -2.0 * b[3] * q1 / w;
    let g = b[0] * (-0.5 * q * q).exp();
    (g, -g * q * q1, g * (q * q * q1 * q1 - q1 * q1 - q * q2))
}

/// The activation rate da/dt at activation `a` and excitation `e`, for time constants
/// `tau` = (activation, deactivation), with its slope and curvature in `a` (e held).
pub fn activation_rate(a: f64, e: f64, tau: [f64; 2]) -> Curve3 {
    let p = rate_partials(a, e, tau);
    (p[0], p[1], p[3])
}

/// The activation rate r(a, e) and its partials [r, r_a, r_e, r_aa, r_ae, r_ee].
fn rate_partials(a: f64, e: f64, tau: [f64; 2]) -> [f64; 6] {
    let z = 0.5 + 1.5 * a;
    let (act, act1, act2) = (
        1.0 / (tau[0] * z),
        -1.5 / (tau[0] * z * z),
        4.5 / (tau[0] * z * z * z),
    );
    let (deact, deact1) = (z / tau[1], 1.5 / tau[1]);
    let b = TANH_STEEPNESS;
    let th = (b * (e - a)).tanh();
    let sech2 = 1.0 - th * th;
    let f = 0.5 * th;
    let (f_e, f_ee) = (0.5 * b * sech2, -b * b * sech2 * th);
    let (f_a, f_ae, f_aa) = (-f_e, -f_ee, f_ee);
    let k = act * (0.5 + f) + deact * (0.5 - f);
    let k_a = act1 * (0.5 + f) + deact1 * (0.5 - f) + (act - deact) * f_a;
    let k_e = (act - deact) * f_e;
    let k_aa = act2 * (0.5 + f) + 2.0 * (act1 - deact1) * f_a + (act - deact) * f_aa;
    let k_ae = (act1 - deact1) * f_e + (act - deact) * f_ae;
    let k_ee = (act - deact) * f_ee;
    let d = e - a;
    [
        k * d,
        k_a * d - k,
        k_e * d + k,
        k_aa * d - 2.0 * k_a,
        k_ae * d + k_a - k_e,
        k_ee * d + 2.0 * k_e,
    ]
}

/// The excitation e(a, u) that gives activation `a` the rate `u`, with its gradient in (a, u)
/// and Hessian, by implicit differentiation of r(a, e) = u: the excitation as a function of
/// the collocation's states and controls, for a cost on it.
pub fn excitation_of_rate(
    a: f64,
    u: f64,
    tau: [f64; 2],
    lo: f64,
) -> (f64, [f64; 2], [[f64; 2]; 2]) {
    let e = excitation_for_rate(a, u, tau, lo);
    let [_, r_a, r_e, r_aa, r_ae, r_ee] = rate_partials(a, e, tau);
    let (e_a, e_u) = (-r_a / r_e, 1.0 / r_e);
    let e_uu = -r_ee * e_u * e_u / r_e;
    let e_au = -(r_ae * e_u + r_ee * e_a * e_u) / r_e;
    let e_aa = -(r_aa + 2.0 * r_ae * e_a + r_ee * e_a * e_a) / r_e;
    (e, [e_a, e_u], [[e_aa, e_au], [e_au, e_uu]])
}

/// The excitation in [lo, 1] that gives activation `a` the rate `rate`. The rate rises with
/// the excitation, so Newton's method kept inside a shrinking bracket (bisecting where a step
/// would leave it) finds it to round-off.
pub fn excitation_for_rate(a: f64, rate: f64, tau: [f64; 2], lo: f64) -> f64 {
    let (mut below, mut above) = (lo, 1.0);
    if activation_rate(a, below, tau).0 >= rate {
        return below;
    }
    if activation_rate(a, above, tau).0 <= rate {
        return above;
    }
    // Start from the dynamics without the tanh blend (f = 0).
    let z = 0.5 + 1.5 * a;
    let k = 0.5 * (1.0 / (tau[0] * z) + z / tau[1]);
    let mut e = (a + rate / k).clamp(below, above);
    for _ in 0..100 {
        let p = rate_partials(a, e, tau);
        let miss = p[0] - rate;
        if miss < 0.0 {
            below = e;
        } else {
            above = e;
        }
        if miss.abs() <= 1e-14 * rate.abs().max(1.0) || above - below <= 1e-15 {
            break;
        }
        let next = e - miss / p[2];
        e = if next > below && next < above {
            next
        } else {
            0.5 * (below + above)
        };
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    type CurveFn = Box<dyn Fn(f64) -> Curve3>;

    fn curves() -> DeGrooteFregly2016 {
        DeGrooteFregly2016 {
            passive_fiber_strain_at_one_norm_force: 0.6,
            tendon_strain_at_one_norm_force: 0.049,
        }
    }

    /// The points OpenSim's header says each curve goes through.
    #[test]
    fn curves_pass_through_their_defining_points() {
        let c = curves();
        assert!((c.active_force_length(1.0).0 - 1.0).abs() < 1e-12);
        assert!(DeGrooteFregly2016::force_velocity(-1.0).0.abs() < 1e-12);
        assert!((DeGrooteFregly2016::force_velocity(0.0).0 - 1.0).abs() < 1e-12);
        assert!(c.passive_force_length(MIN_NORM_FIBER_LENGTH).0.abs() < 1e-15);
        assert!((c.passive_force_length(1.6).0 - 1.0).abs() < 1e-12);
        assert!(c.tendon_force_length(1.0).0.abs() < 1e-15);
        assert!((c.tendon_force_length(1.049).0 - 1.0).abs() < 1e-12);
        assert!((c.tendon_length_at(0.37) - 1.0).abs() > 1e-3);
        assert!((c.tendon_force_length(c.tendon_length_at(0.37)).0 - 0.37).abs() < 1e-12);
    }

    /// Each slope and curvature against central differences of the value and the slope.
    #[test]
    fn derivatives_match_central_differences() {
        let c = curves();
        let tau = [0.01, 0.04];
        let fns: Vec<(&str, CurveFn, Vec<f64>)> = vec![
            (
                "active",
                Box::new(move |x| c.active_force_length(x)),
                vec![0.4, 0.8, 1.0, 1.3, 1.7],
            ),
            (
                "passive",
                Box::new(move |x| c.passive_force_length(x)),
                vec![0.5, 1.0, 1.5],
            ),
            (
                "velocity",
                Box::new(DeGrooteFregly2016::force_velocity),
                vec![-0.9, -0.2, 0.0, 0.4],
            ),
            (
                "tendon",
                Box::new(move |x| c.tendon_force_length(x)),
                vec![0.99, 1.02, 1.05],
            ),
            (
                "rate up",
                Box::new(move |a| activation_rate(a, 1.0, tau)),
                vec![0.02, 0.3, 0.8],
            ),
            (
                "rate down",
                Box::new(move |a| activation_rate(a, 0.01, tau)),
                vec![0.02, 0.3, 0.8],
            ),
        ];
        for (name, f, xs) in &fns {
            for &x in xs {
                let h = 1e-6;
                let (at, p, m) = (f(x), f(x + h), f(x - h));
                let slope = (p.0 - m.0) / (2.0 * h);
                let curvature = (p.1 - m.1) / (2.0 * h);
                assert!(
                    (slope - at.1).abs() < 1e-6 * (1.0 + at.1.abs()),
                    "{name} at {x}: {slope} vs {}",
                    at.1
                );
                assert!(
                    (curvature - at.2).abs() < 1e-5 * (1.0 + at.2.abs()),
                    "{name} at {x}: {curvature} vs {}",
                    at.2
                );
            }
        }
    }

    /// The excitation's gradient and Hessian in (a, u) against central differences.
    #[test]
    fn excitation_of_rate_derivatives_match_differences() {
        let tau = [0.01, 0.04];
        for (a, e) in [(0.1, 0.6), (0.5, 0.2), (0.3, 0.3), (0.05, 0.9)] {
            let u = activation_rate(a, e, tau).0;
            let (value, grad, hess) = excitation_of_rate(a, u, tau, 0.0);
            assert!((value - e).abs() < 1e-12);
            let h = [1e-6, 1e-6 * (1.0 + u.abs())];
            for i in 0..2 {
                let at = |d: f64| {
                    let (a, u) = if i == 0 { (a + d, u) } else { (a, u + d) };
                    excitation_of_rate(a, u, tau, 0.0)
                };
                let (p, m) = (at(h[i]), at(-h[i]));
                let slope = (p.0 - m.0) / (2.0 * h[i]);
                assert!(
                    (slope - grad[i]).abs() < 1e-6 * (1.0 + grad[i].abs()),
                    "{i}: {slope} vs {grad:?}"
                );
                for j in 0..2 {
                    let second = (p.1[j] - m.1[j]) / (2.0 * h[i]);
                    let tol = 1e-5 * (1.0 + hess[i][j].abs());
                    assert!(
                        (second - hess[i][j]).abs() < tol,
                        "{i}{j}: {second} vs {hess:?}"
                    );
                }
            }
        }
    }

    /// The activation rate by hand at one point, and the excitation recovered from it.
    #[test]
    fn activation_rate_by_hand_and_its_inverse() {
        let tau = [0.015, 0.06];
        let (a, e) = (0.2, 0.9);
        let z = 0.5 + 1.5 * a;
        let f = 0.5 * (0.1_f64 * (e - a)).tanh();
        let want = ((f + 0.5) / (tau[0] * z) + (0.5 - f) * z / tau[1]) * (e - a);
        assert!((activation_rate(a, e, tau).0 - want).abs() < 1e-12 * want);
        let back = excitation_for_rate(a, want, tau, 0.0);
        assert!((back - e).abs() < 1e-12, "{back}");
        assert_eq!(excitation_for_rate(a, 1e6, tau, 0.0), 1.0);
        assert_eq!(excitation_for_rate(a, -1e6, tau, 0.01), 0.01);
    }
}
