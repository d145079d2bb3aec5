//! Fitting OpenSim's one-variable functions to what MuJoCo's joint equality expresses:
//! `q1 = sum_k c_k q2^k` with k <= 4.
//!
//! A quartic of the driver is the default. Where it misses by more than [`COMPOSITE_ABOVE_M`]
//! (slides) or [`COMPOSITE_ABOVE_RAD`] (hinges), the function becomes a polynomial of degree 8
//! built from quartics alone. With u = (2x - lo - hi)/(hi - lo) in [-1, 1], two helper hinges per
//! driver carry h_lo = (u + 1)^2/2 - 1 and h_hi = (u - 1)^2/2 - 1 (quadratics of the driver,
//! exact, each running once over [-1, 1]), and the joint gets two twins stacked on its axis,
//! valued a T3(h_lo) + b T4(h_lo) and c T3(h_hi) + d T4(h_hi) (Chebyshev polynomials of a helper,
//! quartics of it). Their sum with the joint's own quartic spans every polynomial of degree 8:
//! the span of T0..T4(h) is that of (u + 1)^0, ^2, .., ^8, and (u + 1)^6 and (u - 1)^6 differ by
//! a polynomial led by u^5, and so on for u^7 and u^8. The twins are adjacent on one axis, so
//! they add: slides translate, hinges about one axis and anchor compose.
//!
//! The Chebyshev form bounds each twin by the size of its coefficients (T3 and T4 of a helper
//! stay within [-1, 1]), but the odd degrees 5 and 7 come only as differences of the two sides,
//! so the twins and the joint's quartic can be far larger than the function and cancel: up to
//! 0.14 m for gait10dof18musc's knee translation of a few millimetres (metres with monomials of
//! the helpers). Their sum is exact to round-off; the twins get a small armature (`emit`).
//!
//! Fits are Sobolev least squares, value and slope (per unit of the driver) weighted alike on
//! 401 evenly spaced points, because moment arms are length derivatives.
/// Slides whose quartic misses by more than this get the degree-8 composite (m).
pub const COMPOSITE_ABOVE_M: f64 = 5e-5;
/// Hinges whose quartic misses by more than this get the degree-8 composite (rad).
pub const COMPOSITE_ABOVE_RAD: f64 = 5e-4;

/// The composite's threshold for a slide (m) or a hinge (rad).
pub fn composite_above(slide: bool) -> f64 {
    if slide {
        COMPOSITE_ABOVE_M
    } else {
        COMPOSITE_ABOVE_RAD
    }
}

/// A function fitted over its driver's range.
#[derive(Debug, Clone, PartialEq)]
pub struct PolyFit {
    /// The joint's own polynomial of the driver (MuJoCo `polycoef`, lowest order first).
    pub quartic: [f64; 5],
    /// With the composite: the twins' polynomials of the helpers h_lo and h_hi
    /// (a T3 + b T4 of each, as quartics).
    pub twins: Option<[[f64; 5]; 2]>,
    /// Largest |f - fit| on 2001 evenly spaced points of the range.
    pub max_error: f64,
}

impl PolyFit {
    /// The fitted value at driver value `x` (the twins included).
    pub fn value(&self, x: f64, lo: f64, hi: f64) -> f64 {
        let mut v = poly(&self.quartic, x);
        if let Some(twins) = &self.twins {
            for (t, h) in twins.iter().zip(helpers(lo, hi)) {
                v += poly(t, poly(&h, x));
            }
        }
        v
    }
}

pub fn poly(p: &[f64], x: f64) -> f64 {
    p.iter().rev().fold(0.0, |acc, a| acc * x + a)
}

/// The helpers' polynomials of the driver over [lo, hi]: h_lo (-1 at lo, 1 at hi) and h_hi
/// (1 at lo, -1 at hi).
pub fn helpers(lo: f64, hi: f64) -> [[f64; 5]; 2] {
    let k = 1.0 / (hi - lo).max(1e-12);
    // (u +- 1)^2 / 2 - 1 = 2 k^2 (x - d)^2 - 1 with d = lo or hi:
    // 2 k^2 d^2 - 1 - 4 k^2 d x + 2 k^2 x^2
    [lo, hi].map(|d| {
        [
            2.0 * k * k * d * d - 1.0,
            -4.0 * k * k * d,
            2.0 * k * k,
            0.0,
            0.0,
        ]
    })
}

/// a T3(h) + b T4(h) as a quartic of h: T3 = 4h^3 - 3h, T4 = 8h^4 - 8h^2 + 1.
fn twin(a: f64, b: f64) -> [f64; 5] {
    [b, -3.0 * a, -8.0 * b, 4.0 * a, 8.0 * b]
}

/// Largest |f(x) - fit(x)| on 2001 evenly spaced points of [lo, hi].
pub fn max_deviation(f: &dyn Fn(f64) -> f64, fit: &dyn Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    (0..=2000)
        .map(|i| {
            let x = lo + (hi - lo) * i as f64 / 2000.0;
            (f(x) - fit(x)).abs()
        })
        .fold(0.0, f64::max)
}

/// The quartic of f over [lo, hi], or the degree-8 composite where the quartic misses by more
/// than `composite_above` and the composite does better.
pub fn fit(f: &dyn Fn(f64) -> f64, lo: f64, hi: f64, composite_above: f64) -> PolyFit {
    let quartic = fit_quartic(f, lo, hi);
    let q = PolyFit {
        quartic,
        twins: None,
        max_error: max_deviation(f, &|x| poly(&quartic, x), lo, hi),
    };
    if q.max_error <= composite_above {
        return q;
    }
    let (c, h) = (0.5 * (lo + hi), 0.5 * (hi - lo).max(1e-12));
    // In u = (x - c) / h: u^0..u^4, then T3, T4 of h_lo = (u + 1)^2/2 - 1 and of h_hi.
    let s = sobolev(f, c, h, 9, &|u| {
        let mut b = [0.0; 9];
        let mut db = [0.0; 9];
        for k in 0..5 {
            b[k] = u.powi(k as i32);
            db[k] = if k == 0 {
                0.0
            } else {
                k as f64 * u.powi(k as i32 - 1)
            };
        }
        for (i, side) in [1.0, -1.0].into_iter().enumerate() {
            let (g, dg) = (0.5 * (u + side).powi(2) - 1.0, u + side);
            b[5 + 2 * i] = 4.0 * g.powi(3) - 3.0 * g;
            db[5 + 2 * i] = (12.0 * g * g - 3.0) * dg;
            b[6 + 2 * i] = 8.0 * g.powi(4) - 8.0 * g * g + 1.0;
            db[6 + 2 * i] = (32.0 * g.powi(3) - 16.0 * g) * dg;
        }
        (b.to_vec(), db.to_vec())
    });
    let fit = PolyFit {
        quartic: powers_of_x(&s[..5], c, h),
        twins: Some([twin(s[5], s[6]), twin(s[7], s[8])]),
        max_error: 0.0,
    };
    let max_error = max_deviation(f, &|x| fit.value(x, lo, hi), lo, hi);
    if max_error < q.max_error {
        PolyFit { max_error, ..fit }
    } else {
        q
    }
}

/// The quartic closest to f over [lo, hi] in value and slope: a joint equality's slope is what
/// moment arms and velocities see (docs/opensim.md: gait10dof18musc's vasti moment-arm error
/// 4.7 -> 3.9 mm RMS against a value-only fit, for 0.1 mm more length error).
pub fn fit_quartic(f: &dyn Fn(f64) -> f64, lo: f64, hi: f64) -> [f64; 5] {
    let (c, h) = (0.5 * (lo + hi), 0.5 * (hi - lo).max(1e-12));
    let s = sobolev(f, c, h, 5, &|t| {
        let b = vec![1.0, t, t * t, t * t * t, t * t * t * t];
        let db = vec![0.0, 1.0, 2.0 * t, 3.0 * t * t, 4.0 * t * t * t];
        (b, db)
    });
    powers_of_x(&s, c, h)
}

/// Sobolev least squares of f(c + h u) on `n` basis functions of u in [-1, 1] (values and
/// u-derivatives from `basis`), solved through the normal equations, which scaling to u keeps
/// well conditioned.
fn sobolev(
    f: &dyn Fn(f64) -> f64,
    c: f64,
    h: f64,
    n: usize,
    basis: &dyn Fn(f64) -> (Vec<f64>, Vec<f64>),
) -> Vec<f64> {
    let mut a = vec![vec![0.0; n]; n];
    let mut r = vec![0.0; n];
    let points = 401;
    for i in 0..points {
        let t = -1.0 + 2.0 * i as f64 / (points - 1) as f64;
        let y = f(c + h * t);
        let (pw, dpw) = basis(t);
        // The slope per unit of the driver, by central differences.
        let d = 1e-4;
        let slope = (f(c + h * (t + d)) - f(c + h * (t - d))) / (2.0 * d * h);
        let dpw: Vec<f64> = dpw.iter().map(|x| x / h).collect();
        for j in 0..n {
            r[j] += pw[j] * y + dpw[j] * slope;
            for k in 0..n {
                a[j][k] += pw[j] * pw[k] + dpw[j] * dpw[k];
            }
        }
    }
    solve(a, r)
}

/// sum_k s_k ((x - c)/h)^k as powers of x.
fn powers_of_x(s: &[f64], c: f64, h: f64) -> [f64; 5] {
    let binom = [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 2.0, 1.0, 0.0, 0.0],
        [1.0, 3.0, 3.0, 1.0, 0.0],
        [1.0, 4.0, 6.0, 4.0, 1.0],
    ];
    let mut p = [0.0; 5];
    for (k, sk) in s.iter().enumerate() {
        let scale = sk / h.powi(k as i32);
        for j in 0..=k {
            // (x - c)^k = sum_j C(k, j) x^j (-c)^(k-j)
            p[j] += scale * binom[k][j] * (-c).powi((k - j) as i32);
        }
    }
    p
}

/// Gaussian elimination with partial pivoting.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .expect("non-empty");
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..n {
            let f = a[row][col] / a[col][col];
            let pivot_row = a[col].clone();
            for (x, p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The composite reproduces any polynomial of degree 8, which no quartic can (a closed form).
    #[test]
    fn composite_is_exact_for_degree_eight() {
        let f = |x: f64| 0.01 * (x.powi(8) - 3.0 * x.powi(7) + 0.5 * x.powi(5) - x * x + 0.2);
        let (lo, hi) = (-2.0, 0.3);
        let q = fit(&f, lo, hi, f64::INFINITY);
        assert!(q.twins.is_none() && q.max_error > 1e-3, "{}", q.max_error);
        let c = fit(&f, lo, hi, 0.0);
        assert!(c.twins.is_some());
        // To round-off: the normal equations of nine overlapping terms lose about 8 digits,
        // here on values up to 6.2 (the quartic misses by over 1e-3).
        assert!(c.max_error < 1e-6, "{}", c.max_error);
        // The helpers are what their doc says: h_lo(lo) = -1, h_lo(hi) = 1, mirrored, and at
        // the middle (u = 0) both (1/2 - 1).
        let [h_lo, h_hi] = helpers(lo, hi);
        for (x, a, b) in [(lo, -1.0, 1.0), (hi, 1.0, -1.0), (-0.85, -0.5, -0.5)] {
            assert!((poly(&h_lo, x) - a).abs() < 1e-12 && (poly(&h_hi, x) - b).abs() < 1e-12);
        }
        // Twins stay small: a T3 + b T4 of a helper is within |a| + |b| over the range.
        let [t_lo, t_hi] = c.twins.unwrap();
        for (t, g) in [(t_lo, h_lo), (t_hi, h_hi)] {
            let bound = t[3].abs() / 4.0 + t[4].abs() / 8.0 + 1e-12;
            for i in 0..=100 {
                let x = lo + (hi - lo) * i as f64 / 100.0;
                assert!(poly(&t, poly(&g, x)).abs() <= bound);
            }
        }
    }

    #[test]
    fn quartic_is_kept_where_it_is_close_enough() {
        let f = |x: f64| (2.0 * x).sin();
        let q = fit(&f, -1.0, 1.0, 1.0);
        assert!(q.twins.is_none());
        assert_eq!(q.quartic, fit_quartic(&f, -1.0, 1.0));
    }
}
