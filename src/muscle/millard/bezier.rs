//! Piecewise quintic Bezier curves, as OpenSim's `SegmentedQuinticBezierToolkit` and
//! `SmoothSegmentedFunction` build and evaluate them.
//!
//! A curve is a chain of "corners": each joins (x0, y0, slope0) to (x1, y1, slope1) with the
//! control points P0 = p0, P1 = P2 = p0 + c (C - p0), P3 = P4 = p1 + c (C - p1), P5 = p1, where C
//! is where the two tangent lines meet and c = 0.1 + 0.8 curviness. Outside its domain a curve
//! continues linearly with its end slopes.

/// One quintic Bezier section: six x and six y control values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    pub x: [f64; 6],
    pub y: [f64; 6],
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
    Section {
        x: [x0, x0_mid, x0_mid, x1_mid, x1_mid, x1],
        y: [y0, y0_mid, y0_mid, y1_mid, y1_mid, y1],
    }
}

/// B(u) of one coordinate.
#[inline]
fn value(u: f64, p: &[f64; 6]) -> f64 {
    let v = 1.0 - u;
    let (u2, v2) = (u * u, v * v);
    let (u3, v3) = (u2 * u, v2 * v);
    v3 * v2 * p[0]
        + 5.0 * v2 * v2 * u * p[1]
        + 10.0 * v3 * u2 * p[2]
        + 10.0 * v2 * u3 * p[3]
        + 5.0 * v * u2 * u2 * p[4]
        + u3 * u2 * p[5]
}

/// dB/du of one coordinate.
#[inline]
fn d1(u: f64, p: &[f64; 6]) -> f64 {
    let v = 1.0 - u;
    let (u2, v2) = (u * u, v * v);
    5.0 * (v2 * v2 * (p[1] - p[0])
        + 4.0 * v2 * v * u * (p[2] - p[1])
        + 6.0 * v2 * u2 * (p[3] - p[2])
        + 4.0 * v * u2 * u * (p[4] - p[3])
        + u2 * u2 * (p[5] - p[4]))
}

/// d2B/du2 of one coordinate.
#[inline]
fn d2(u: f64, p: &[f64; 6]) -> f64 {
    let v = 1.0 - u;
    20.0 * (v * v * v * (p[2] - 2.0 * p[1] + p[0])
        + 3.0 * v * v * u * (p[3] - 2.0 * p[2] + p[1])
        + 3.0 * v * u * u * (p[4] - 2.0 * p[3] + p[2])
        + u * u * u * (p[5] - 2.0 * p[4] + p[3]))
}

impl Section {
    /// The Bezier parameter u in [0, 1] with x(u) = x: bracketed Newton (x(u) is monotone on a
    /// corner), converged to OpenSim's tolerance of 100 machine epsilons or tighter.
    fn solve_u(&self, x: f64) -> f64 {
        let p = &self.x;
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        // Linear first guess between the end points.
        let span = p[5] - p[0];
        let mut u = if span != 0.0 {
            ((x - p[0]) / span).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let tol = 100.0 * f64::EPSILON * x.abs().max(1.0);
        for _ in 0..60 {
            let f = value(u, p) - x;
            if f.abs() <= tol * 1e-2 {
                return u;
            }
            if f > 0.0 {
                hi = u;
            } else {
                lo = u;
            }
            let df = d1(u, p);
            let mut next = if df != 0.0 { u - f / df } else { f64::NAN };
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if (next - u).abs() <= f64::EPSILON * 4.0 {
                return next;
            }
            u = next;
        }
        u
    }

    /// (y, dy/dx, d2y/dx2) at x inside this section.
    pub fn eval(&self, x: f64) -> (f64, f64, f64) {
        let u = self.solve_u(x);
        let (dx, dy) = (d1(u, &self.x), d1(u, &self.y));
        let (ddx, ddy) = (d2(u, &self.x), d2(u, &self.y));
        let dydx = dy / dx;
        let d2ydx2 = (ddy * dx - ddx * dy) / (dx * dx * dx);
        (value(u, &self.y), dydx, d2ydx2)
    }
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
}

impl Curve {
    /// Builds a curve from sections, with the end values and slopes used for extrapolation.
    pub fn new(sections: Vec<Section>, ends: [f64; 6]) -> Curve {
        let [x0, x1, y0, y1, dydx0, dydx1] = ends;
        Curve {
            sections,
            x0,
            x1,
            y0,
            y1,
            dydx0,
            dydx1,
        }
    }

    /// The same curve with x and y swapped (an inverse), with the given end slopes.
    pub fn swapped(&self) -> Curve {
        Curve {
            sections: self
                .sections
                .iter()
                .map(|s| Section { x: s.y, y: s.x })
                .collect(),
            x0: self.y0,
            x1: self.y1,
            y0: self.x0,
            y1: self.x1,
            dydx0: 1.0 / self.dydx0,
            dydx1: 1.0 / self.dydx1,
        }
    }

    fn section(&self, x: f64) -> &Section {
        // OpenSim's calcIndex: x0 <= x < x5, the last section also takes its end point.
        self.sections
            .iter()
            .find(|s| x >= s.x[0] && x < s.x[5])
            .unwrap_or(&self.sections[self.sections.len() - 1])
    }

    /// Value at x.
    pub fn value(&self, x: f64) -> f64 {
        self.eval(x).0
    }

    /// First derivative at x.
    pub fn derivative(&self, x: f64) -> f64 {
        self.eval(x).1
    }

    /// (value, first derivative, second derivative) at x.
    pub fn eval(&self, x: f64) -> (f64, f64, f64) {
        if x < self.x0 {
            (self.y0 + self.dydx0 * (x - self.x0), self.dydx0, 0.0)
        } else if x > self.x1 {
            (self.y1 + self.dydx1 * (x - self.x1), self.dydx1, 0.0)
        } else {
            self.section(x).eval(x)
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
