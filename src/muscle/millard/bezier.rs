//! Piecewise quintic Bezier curves, as OpenSim's `SegmentedQuinticBezierToolkit` and
//! `SmoothSegmentedFunction` build and evaluate them.
//!
//! A curve is a chain of "corners": each joins (x0, y0, slope0) to (x1, y1, slope1) with the
//! control points P0 = p0, P1 = P2 = p0 + c (C - p0), P3 = P4 = p1 + c (C - p1), P5 = p1, where C
//! is where the two tangent lines meet and c = 0.1 + 0.8 curviness. Outside its domain a curve
//! continues linearly with its end slopes.

/// One quintic Bezier section: six x and six y control values, plus the same polynomials in
/// power form and a table of u over x for a close first guess (both derived once, at build).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    pub x: [f64; 6],
    pub y: [f64; 6],
    cx: Poly,
    cy: Poly,
    /// Per interval [x0 + k h, x0 + (k + 1) h], h = (x5 - x0) / TABLE: the cubic Hermite
    /// interpolant of u(x) from u and du/dx at its ends, as coefficients in t = (x - x_k) / h,
    /// so that one guess reads one cache line and costs three multiply-adds. It is within
    /// about 1e-7 of the root, one Newton step from round-off.
    u_of_x: [[f64; 4]; TABLE],
    /// u at the table's nodes: the bracket that Newton is kept inside.
    nodes: [f64; TABLE + 1],
    /// TABLE / (x5 - x0), or 0 for a section of zero width.
    table_scale: f64,
}

const TABLE: usize = 256;

/// Bernstein control values to power-basis coefficients c0..c5 (B(u) = sum c_k u^k).
fn power_basis(p: &[f64; 6]) -> [f64; 6] {
    [
        p[0],
        5.0 * (p[1] - p[0]),
        10.0 * (p[2] - 2.0 * p[1] + p[0]),
        10.0 * (p[3] - 3.0 * p[2] + 3.0 * p[1] - p[0]),
        5.0 * (p[4] - 4.0 * p[3] + 6.0 * p[2] - 4.0 * p[1] + p[0]),
        p[5] - 5.0 * p[4] + 10.0 * p[3] - 10.0 * p[2] + 5.0 * p[1] - p[0],
    ]
}

/// A quintic in power form with its two derivatives' coefficients, formed once.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Poly {
    c: [f64; 6],
    d1: [f64; 5],
    d2: [f64; 4],
}

impl Poly {
    fn new(c: [f64; 6]) -> Poly {
        Poly {
            c,
            d1: [c[1], 2.0 * c[2], 3.0 * c[3], 4.0 * c[4], 5.0 * c[5]],
            d2: [2.0 * c[2], 6.0 * c[3], 12.0 * c[4], 20.0 * c[5]],
        }
    }
}

/// (B, B', B'') at u by Estrin's scheme: shorter dependency chains than three Horner loops.
#[inline]
fn estrin3(p: &Poly, u: f64) -> (f64, f64, f64) {
    let (c, e, g) = (&p.c, &p.d1, &p.d2);
    let u2 = u * u;
    let u4 = u2 * u2;
    let v = (c[0] + c[1] * u) + u2 * (c[2] + c[3] * u) + u4 * (c[4] + c[5] * u);
    let d1 = (e[0] + e[1] * u) + u2 * (e[2] + e[3] * u) + u4 * e[4];
    let d2 = (g[0] + g[1] * u) + u2 * (g[2] + g[3] * u);
    (v, d1, d2)
}

#[inline]
fn horner(p: &Poly, u: f64) -> f64 {
    let c = &p.c;
    ((((c[5] * u + c[4]) * u + c[3]) * u + c[2]) * u + c[1]) * u + c[0]
}

#[inline]
fn horner_d1(p: &Poly, u: f64) -> f64 {
    let e = &p.d1;
    (((e[4] * u + e[3]) * u + e[2]) * u + e[1]) * u + e[0]
}

#[inline]
fn horner_d2(p: &Poly, u: f64) -> f64 {
    let g = &p.d2;
    ((g[3] * u + g[2]) * u + g[1]) * u + g[0]
}

/// OpenSim's `scaleCurviness`: user curviness in [0, 1] to the control-point fraction.
pub fn scale_curviness(curviness: f64) -> f64 {
    0.1 + 0.8 * curviness
}

/// `calcQuinticBezierCornerControlPoints`: the section joining two points with given slopes,
/// `c` already scaled.
pub fn corner(x0: f64, y0: f64, dydx0: f64, x1: f64, y1: f64, dydx1: f64, c: f64) -> Section {
    let root_eps = f64::EPSILON.sqrt();
    let xc = if (dydx0 - dydx1).abs() > root_eps {
        (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    } else {
        (x1 + x0) / 2.0
    };
    let yc = (xc - x1) * dydx1 + y1;
    let x0_mid = x0 + c * (xc - x0);
    let y0_mid = y0 + c * (yc - y0);
    let x1_mid = x1 + c * (xc - x1);
    let y1_mid = y1 + c * (yc - y1);
    Section::new(
        [x0, x0_mid, x0_mid, x1_mid, x1_mid, x1],
        [y0, y0_mid, y0_mid, y1_mid, y1_mid, y1],
    )
}

impl Section {
    /// A section from its control values.
    pub fn new(x: [f64; 6], y: [f64; 6]) -> Section {
        let (cx, cy) = (Poly::new(power_basis(&x)), Poly::new(power_basis(&y)));
        let mut s = Section {
            x,
            y,
            cx,
            cy,
            u_of_x: [[0.0; 4]; TABLE],
            nodes: [0.0; TABLE + 1],
            table_scale: 0.0,
        };
        let (x0, x5) = (x[0], x[5]);
        let h = (x5 - x0) / TABLE as f64;
        if x5 != x0 {
            s.table_scale = TABLE as f64 / (x5 - x0);
        }
        let mut ends = [[0.0; 2]; TABLE + 1];
        for (k, end) in ends.iter_mut().enumerate() {
            let target = x0 + (x5 - x0) * k as f64 / TABLE as f64;
            let u = s.bisect(target);
            let d = horner_d1(&s.cx, u);
            *end = [u, if d != 0.0 { h / d } else { 0.0 }];
            s.nodes[k] = u;
        }
        for (k, w) in ends.windows(2).enumerate() {
            let ([lo, dlo], [hi, dhi]) = (w[0], w[1]);
            s.u_of_x[k] = [
                lo,
                dlo,
                3.0 * (hi - lo) - 2.0 * dlo - dhi,
                2.0 * (lo - hi) + dlo + dhi,
            ];
        }
        s
    }

    /// u with x(u) = x by bisection (x(u) is monotone on a corner); used to build the table.
    fn bisect(&self, x: f64) -> f64 {
        let increasing = self.x[5] >= self.x[0];
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        for _ in 0..64 {
            let mid = 0.5 * (lo + hi);
            if (horner(&self.cx, mid) < x) == increasing {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    #[inline]
    /// The Bezier parameter u in [0, 1] with x(u) = x: a cubic Hermite guess from the table,
    /// then Newton kept inside the table's bracket (OpenSim stops at 100 machine epsilons in x).
    fn solve_u(&self, x: f64) -> f64 {
        let (mut u, blo, bhi) = self.guess_u(x);
        // Quadratic convergence from the table's guess (see the test below): once a step is
        // below 1e-7 the error left is of order 1e-14.
        for _ in 0..12 {
            let f = horner(&self.cx, u) - x;
            let df = horner_d1(&self.cx, u);
            if f == 0.0 || df == 0.0 {
                break;
            }
            let next = (u - f / df).clamp(blo, bhi);
            let done = (next - u).abs() <= 1e-7;
            u = next;
            if done {
                break;
            }
        }
        u
    }

    /// The cubic Hermite guess of u(x) from the table, and the bracket it lies in.
    #[inline]
    fn guess_u(&self, x: f64) -> (f64, f64, f64) {
        if self.table_scale == 0.0 {
            return (0.5, 0.0, 1.0);
        }
        let (u, k) = self.table_guess(x);
        let (lo, hi) = (self.nodes[k], self.nodes[k + 1]);
        let (blo, bhi) = (lo.min(hi), lo.max(hi));
        (u.clamp(blo, bhi), blo, bhi)
    }

    /// The table's interpolant at x and its interval, unclamped: the one-step path checks
    /// the step it implies anyway, and the quintics are polynomials past [0, 1] too.
    #[inline(always)]
    fn table_guess(&self, x: f64) -> (f64, usize) {
        // The interval clamped as an integer (one cycle per bound, where a float clamp takes
        // four and NaN handling): x is in the section but for round-off, and t a little
        // outside [0, 1] then only extrapolates the cubic. The i32 cast saturates (NaN to 0).
        let s = (x - self.x[0]) * self.table_scale;
        let k = (s as i32).clamp(0, TABLE as i32 - 1) as usize;
        let [a0, a1, a2, a3] = self.u_of_x[k];
        let t = s - k as f64;
        (a0 + t * (a1 + t * (a2 + t * a3)), k)
    }

    /// (y, dy/dx) at x inside this section.
    ///
    /// The table's guess u0 is usually within 1e-7 of the root, where `solve_u` would take one
    /// Newton step, delta = (x - x(u0)) / x'(u0), and stop. Here that step is taken on the
    /// Taylor series of y and x' about u0 instead of re-evaluating both quintics at u0 + delta:
    /// the truncation (delta^3 y'''/6 in y, delta^2 in the slope) is below 1e-20, far under
    /// the Newton step's own error, and x, x', x'', y, y', y'' at u0 are independent, so they
    /// evaluate in parallel. A larger step falls back to the Newton loop.
    #[inline(always)]
    pub fn value_slope(&self, x: f64) -> (f64, f64) {
        let (y, dydx, _) = self.value_slope_curvature(x);
        (y, dydx)
    }

    /// As `value_slope`, plus d2y/dx2 to a relative accuracy of about 1e-7 (taken at the
    /// table's guess): enough for the curvature term of a Halley step, not for output.
    #[inline(always)]
    pub fn value_slope_curvature(&self, x: f64) -> (f64, f64, f64) {
        if self.table_scale == 0.0 {
            return self.eval(x);
        }
        let (u0, _) = self.table_guess(x);
        let (x0, x1, x2) = estrin3(&self.cx, u0);
        let (y0, y1, y2) = estrin3(&self.cy, u0);
        if x1 != 0.0 {
            // One division: 1 / (x1 + delta x2) = inv (1 - delta x2 inv) + O(delta^2).
            let inv = 1.0 / x1;
            let delta = (x - x0) * inv;
            if delta.abs() <= 1e-7 {
                return (
                    y0 + delta * (y1 + 0.5 * delta * y2),
                    (y1 + delta * y2) * inv * (1.0 - delta * x2 * inv),
                    (y2 * x1 - x2 * y1) * inv * inv * inv,
                );
            }
        }
        self.eval(x)
    }

    /// (y, dy/dx, d2y/dx2) at x inside this section.
    pub fn eval(&self, x: f64) -> (f64, f64, f64) {
        let u = self.solve_u(x);
        let (dx, dy) = (horner_d1(&self.cx, u), horner_d1(&self.cy, u));
        let (ddx, ddy) = (horner_d2(&self.cx, u), horner_d2(&self.cy, u));
        let d2ydx2 = (ddy * dx - ddx * dy) / (dx * dx * dx);
        (horner(&self.cy, u), dy / dx, d2ydx2)
    }
}

/// max |d3y/dx3| over each section, from 2048 samples with a 25% margin: the quintics'
/// u-derivatives are smooth and x'(u) stays away from zero on a corner, so the samples are
/// within a fraction of a percent of the true maximum.
fn third_derivative_bound(sections: &[Section]) -> Vec<f64> {
    sections
        .iter()
        .map(section_third_derivative_bound)
        .collect()
}

fn section_third_derivative_bound(s: &Section) -> f64 {
    let mut worst: f64 = 0.0;
    {
        for i in 0..=2048 {
            let u = i as f64 / 2048.0;
            let (x1, x2, x3) = (horner_d1(&s.cx, u), horner_d2(&s.cx, u), d3(&s.cx, u));
            let (y1, y2, y3) = (horner_d1(&s.cy, u), horner_d2(&s.cy, u), d3(&s.cy, u));
            if x1 != 0.0 {
                // d3y/dx3 = ((y''' x' - x''' y') x' - 3 x'' (y'' x' - x'' y')) / x'^5
                let v = ((y3 * x1 - x3 * y1) * x1 - 3.0 * x2 * (y2 * x1 - x2 * y1)) / x1.powi(5);
                if !v.is_finite() {
                    return f64::INFINITY;
                }
                worst = worst.max(v.abs());
            }
        }
    }
    1.25 * worst
}

fn d3(p: &Poly, u: f64) -> f64 {
    let c = &p.c;
    6.0 * c[3] + 24.0 * c[4] * u + 60.0 * c[5] * u * u
}

/// A `SmoothSegmentedFunction`: sections over [x0, x1], linear outside.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub sections: Vec<Section>,
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
    pub dydx0: f64,
    pub dydx1: f64,
    /// Where each section starts, side by side (unused slots +inf): the lookup reads one
    /// cache line instead of walking sections a table apart in memory.
    starts: [f64; MAX_SECTIONS],
    /// Upper bounds on |d3y/dx3| over each section.
    third_derivative_bounds: [f64; MAX_SECTIONS],
}

/// OpenSim's Millard curves have at most five sections.
const MAX_SECTIONS: usize = 6;

/// The section starts and third-derivative bounds of `sections`, in fixed arrays.
fn section_index(sections: &[Section]) -> ([f64; MAX_SECTIONS], [f64; MAX_SECTIONS]) {
    assert!(
        !sections.is_empty() && sections.len() <= MAX_SECTIONS,
        "a curve has 1..={MAX_SECTIONS} sections"
    );
    assert!(
        sections
            .windows(2)
            .all(|w| w[0].x[5] == w[1].x[0] && w[0].x[0] <= w[0].x[5]),
        "a curve's sections are chained left to right"
    );
    let (mut starts, mut bounds) = ([f64::INFINITY; MAX_SECTIONS], [0.0; MAX_SECTIONS]);
    for (k, (s, b)) in sections
        .iter()
        .zip(third_derivative_bound(sections))
        .enumerate()
    {
        starts[k] = s.x[0];
        bounds[k] = b;
    }
    (starts, bounds)
}

impl Curve {
    /// Builds a curve from sections, with the end values and slopes used for extrapolation.
    pub fn new(sections: Vec<Section>, ends: [f64; 6]) -> Curve {
        let [x0, x1, y0, y1, dydx0, dydx1] = ends;
        let (starts, third_derivative_bounds) = section_index(&sections);
        Curve {
            sections,
            starts,
            x0,
            x1,
            y0,
            y1,
            dydx0,
            dydx1,
            third_derivative_bounds,
        }
    }

    /// The same curve with x and y swapped (an inverse), with the given end slopes.
    pub fn swapped(&self) -> Curve {
        let sections: Vec<Section> = self
            .sections
            .iter()
            .map(|s| Section::new(s.y, s.x))
            .collect();
        let (starts, third_derivative_bounds) = section_index(&sections);
        Curve {
            starts,
            third_derivative_bounds,
            sections,
            x0: self.y0,
            x1: self.y1,
            y0: self.x0,
            y1: self.x1,
            dydx0: 1.0 / self.dydx0,
            dydx1: 1.0 / self.dydx1,
        }
    }

    /// OpenSim's calcIndex for x in [x0, x1]: the section with x0 <= x < x5, the last one
    /// also taking its end point. The sections are chained, so that is the last section that
    /// starts at or before x. A loop that branches, not a branch-free count: the branches
    /// predict, where a count would put every comparison on the evaluation's dependency chain.
    #[inline(always)]
    fn index(&self, x: f64) -> usize {
        let mut k = 0;
        while k + 1 < MAX_SECTIONS && x >= self.starts[k + 1] {
            k += 1;
        }
        k
    }

    #[inline(always)]
    fn section(&self, x: f64) -> &Section {
        &self.sections[self.index(x).min(self.sections.len() - 1)]
    }

    /// An upper bound on |d3y/dx3| for x between `a` and `b`: the largest over the sections
    /// that the interval overlaps (zero beyond the ends, where the curve is linear; infinite
    /// for NaN).
    #[inline]
    pub fn third_derivative_bound(&self, a: f64, b: f64) -> f64 {
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        if !(hi >= self.x0 && lo <= self.x1) {
            return if lo.is_nan() || hi.is_nan() {
                f64::INFINITY
            } else {
                0.0
            };
        }
        // Below x0 the index is the first section's, above x1 the last's: both overlap.
        let (first, last) = (self.index(lo), self.index(hi).min(self.sections.len() - 1));
        let mut bound = self.third_derivative_bounds[first];
        for &b in &self.third_derivative_bounds[first + 1..=last.max(first)] {
            if b > bound {
                bound = b;
            }
        }
        bound
    }

    /// Value at x.
    pub fn value(&self, x: f64) -> f64 {
        self.value_slope(x).0
    }

    /// First derivative at x.
    pub fn derivative(&self, x: f64) -> f64 {
        self.value_slope(x).1
    }

    /// (value, first derivative) at x.
    #[inline]
    pub fn value_slope(&self, x: f64) -> (f64, f64) {
        let (y, dydx, _) = self.piecewise(x, Section::value_slope_curvature);
        (y, dydx)
    }

    /// (value, first derivative, approximate second derivative) at x, see
    /// `Section::value_slope_curvature`.
    #[inline]
    pub fn value_slope_curvature(&self, x: f64) -> (f64, f64, f64) {
        self.piecewise(x, Section::value_slope_curvature)
    }

    /// (value, first derivative, second derivative) at x.
    pub fn eval(&self, x: f64) -> (f64, f64, f64) {
        self.piecewise(x, Section::eval)
    }

    /// Linear beyond the ends, `inside` on the section that holds x.
    #[inline(always)]
    fn piecewise(
        &self,
        x: f64,
        inside: impl Fn(&Section, f64) -> (f64, f64, f64),
    ) -> (f64, f64, f64) {
        if x < self.x0 {
            (self.y0 + self.dydx0 * (x - self.x0), self.dydx0, 0.0)
        } else if x > self.x1 {
            (self.y1 + self.dydx1 * (x - self.x1), self.dydx1, 0.0)
        } else {
            inside(self.section(x), x)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_interpolates_its_ends_with_their_slopes() {
        let s = corner(0.0, 0.0, 0.0, 1.0, 1.0, 3.0, scale_curviness(0.5));
        let c = Curve::new(vec![s], [0.0, 1.0, 0.0, 1.0, 0.0, 3.0]);
        let (y0, k0, _) = c.eval(0.0);
        let (y1, k1, _) = c.eval(1.0);
        assert!(y0.abs() < 1e-15 && k0.abs() < 1e-12);
        assert!((y1 - 1.0).abs() < 1e-15 && (k1 - 3.0).abs() < 1e-9);
        // Derivative against a central difference inside.
        let h = 1e-6;
        let fd = (c.value(0.6 + h) - c.value(0.6 - h)) / (2.0 * h);
        assert!((fd - c.derivative(0.6)).abs() < 1e-7);
        // Linear outside.
        assert!((c.value(1.5) - (1.0 + 3.0 * 0.5)).abs() < 1e-15);
    }
}

#[cfg(test)]
mod index_tests {
    use crate::muscle::millard::curves::{CurveParams, CurveSet};

    /// The section lookup is OpenSim's calcIndex (x0 <= x < x5, the last section also takes
    /// its end), written out here by scanning the sections, at every section end, just beside
    /// it, and past the curve's ends; the third-derivative bound is the largest over the
    /// sections that the points of an interval are evaluated on.
    #[test]
    fn lookup_and_bounds_follow_the_sections() {
        for damped in [true, false] {
            let set = CurveSet::build(&CurveParams::default(), damped);
            for c in set.all() {
                let n = c.sections.len();
                let calc_index = |x: f64| {
                    c.sections
                        .iter()
                        .position(|s| x >= s.x[0] && x < s.x[5])
                        .unwrap_or(n - 1)
                };
                let mut xs = vec![c.x0 - 1.0, c.x1 + 1.0];
                for s in &c.sections {
                    for e in [s.x[0], s.x[5], 0.5 * (s.x[0] + s.x[5])] {
                        xs.extend([e, e - 1e-12, e + 1e-12]);
                    }
                }
                for &x in xs.iter().filter(|&&x| x >= c.x0 && x <= c.x1) {
                    assert_eq!(c.index(x).min(n - 1), calc_index(x), "x = {x}");
                }
                for &a in &xs {
                    for &b in &xs {
                        let (lo, hi) = (a.min(b).max(c.x0), a.max(b).min(c.x1));
                        let scan = if lo > hi {
                            0.0
                        } else {
                            (calc_index(lo)..=calc_index(hi))
                                .map(|k| c.third_derivative_bounds[k])
                                .fold(0.0, f64::max)
                        };
                        assert_eq!(c.third_derivative_bound(a, b), scan, "[{a}, {b}]");
                    }
                }
                assert_eq!(c.third_derivative_bound(f64::NAN, c.x0), f64::INFINITY);
            }
        }
    }
}

#[cfg(test)]
mod guess_tests {
    use crate::muscle::millard::curves::{CurveParams, CurveSet};

    /// The Hermite table guess of u(x) is within 1e-6 of the root on every section of the
    /// default curves, so one or two Newton steps (quadratic) land at round-off.
    #[test]
    fn table_guess_is_close() {
        let mut worst: f64 = 0.0;
        for damped in [true, false] {
            let set = CurveSet::build(&CurveParams::default(), damped);
            // The tendon curve's inverse is left out: its first section starts where the
            // tendon's slope is zero, so u(x) starts with an infinite slope and the cubic table
            // is off by up to 6e-2 there; those evaluations take the Newton path instead.
            let inverse = &set.tendon_force_length_inverse;
            for c in set.all().into_iter().filter(|c| !std::ptr::eq(*c, inverse)) {
                for s in &c.sections {
                    for i in 0..=4000 {
                        let x = s.x[0] + (s.x[5] - s.x[0]) * i as f64 / 4000.0;
                        let exact = s.bisect(x);
                        worst = worst.max((s.guess_u(x).0 - exact).abs());
                    }
                }
            }
        }
        assert!(worst < 1e-6, "worst guess error {worst:e}");
    }
}
