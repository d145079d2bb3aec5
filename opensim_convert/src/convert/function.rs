//! OpenSim's one-variable functions as they drive joint axes, couplers and moving path points
//! (`Constant`, `LinearFunction`, `PolynomialFunction`, `SimmSpline`, `NaturalCubicSpline`,
//! `MultiplierFunction`), and their fit to what MuJoCo's joint equality takes ([`polyfit`]).
//!
//! `SimmSpline` is Forsythe, Malcolm & Moler's cubic spline (SIMM's and OpenSim's
//! `SimmSpline::calcCoefficients`): end conditions from the third divided differences of the
//! first and last four knots, linear extrapolation with the end slopes.

use super::polyfit::{self, PolyFit};
use crate::xml::Element;

/// A function of one coordinate.
#[derive(Debug, Clone, PartialEq)]
pub enum Function {
    Constant(f64),
    /// Coefficients lowest order first (OpenSim writes them highest first).
    Polynomial(Vec<f64>),
    Spline(Spline),
    /// `scale * f(x)`.
    Multiplier(Box<Function>, f64),
}

/// A cubic spline in OpenSim's piecewise form y = y_k + b dx + c dx^2 + d dx^3.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

/// The names of the function elements this module reads.
pub const FUNCTION_NAMES: &[&str] = &[
    "Constant",
    "LinearFunction",
    "PolynomialFunction",
    "SimmSpline",
    "NaturalCubicSpline",
    "MultiplierFunction",
];

fn numbers(el: &Element, key: &str) -> Result<Vec<f64>, String> {
    let c = el
        .child(key)
        .ok_or_else(|| format!("<{}> has no <{key}>", el.name))?;
    c.text
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| format!("<{key}> of <{}> has `{t}`, not a number", el.name))
        })
        .collect()
}

/// The function element of a transform axis: OpenSim 4 writes it as a child with
/// `name="function"`, OpenSim 3 wraps it in `<function>`.
pub fn find(el: &Element) -> Option<&Element> {
    el.children
        .iter()
        .find(|c| FUNCTION_NAMES.contains(&c.name.as_str()) || c.attr("name") == Some("function"))
        .or_else(|| el.child("function").and_then(|w| w.children.first()))
}

impl Function {
    /// Reads a function element; an unknown type is an error naming it.
    pub fn parse(el: &Element) -> Result<Function, String> {
        match el.name.as_str() {
            "Constant" => Ok(Function::Constant(
                numbers(el, "value")?.first().copied().unwrap_or(0.0),
            )),
            "LinearFunction" => {
                let c = numbers(el, "coefficients")?;
                if c.len() != 2 {
                    return Err(format!(
                        "LinearFunction has {} coefficients, not 2",
                        c.len()
                    ));
                }
                Ok(Function::Polynomial(vec![c[1], c[0]]))
            }
            "PolynomialFunction" => {
                let mut c = numbers(el, "coefficients")?;
                c.reverse();
                Ok(Function::Polynomial(c))
            }
            "SimmSpline" | "NaturalCubicSpline" => {
                let (x, y) = (numbers(el, "x")?, numbers(el, "y")?);
                if x.len() != y.len() || x.len() < 2 {
                    return Err(format!(
                        "{} needs as many x as y values, at least 2 (has {} and {})",
                        el.name,
                        x.len(),
                        y.len()
                    ));
                }
                if x.windows(2).any(|w| w[1] <= w[0]) {
                    return Err(format!("{}'s x values are not increasing", el.name));
                }
                Ok(Function::Spline(if el.name == "SimmSpline" {
                    Spline::simm(x, y)
                } else {
                    Spline::natural(x, y)
                }))
            }
            "MultiplierFunction" => {
                let scale = numbers(el, "scale")?.first().copied().unwrap_or(1.0);
                let inner = el
                    .children
                    .iter()
                    .find(|c| c.name == "function")
                    .and_then(|c| c.children.first())
                    .or_else(|| {
                        el.children
                            .iter()
                            .find(|c| FUNCTION_NAMES.contains(&c.name.as_str()))
                    })
                    .ok_or("MultiplierFunction has no inner function")?;
                Ok(Function::Multiplier(
                    Box::new(Function::parse(inner)?),
                    scale,
                ))
            }
            other => Err(format!("function type `{other}` is not supported")),
        }
    }

    pub fn value(&self, x: f64) -> f64 {
        match self {
            Function::Constant(c) => *c,
            Function::Polynomial(c) => c.iter().rev().fold(0.0, |acc, a| acc * x + a),
            Function::Spline(s) => s.value(x),
            Function::Multiplier(f, k) => k * f.value(x),
        }
    }

    /// Whether f(x) = x exactly.
    pub fn is_identity(&self) -> bool {
        self.slope_one() == Some(1.0)
    }

    /// 1 for f(x) = x, -1 for f(x) = -x, otherwise none.
    pub fn slope_one(&self) -> Option<f64> {
        match self {
            Function::Polynomial(c) if c.len() == 2 && c[0] == 0.0 && c[1].abs() == 1.0 => {
                Some(c[1])
            }
            _ => None,
        }
    }

    /// The constant value, when the function is one.
    pub fn constant(&self) -> Option<f64> {
        match self {
            Function::Constant(c) => Some(*c),
            Function::Polynomial(c) if c.iter().skip(1).all(|&a| a == 0.0) => {
                Some(c.first().copied().unwrap_or(0.0))
            }
            Function::Multiplier(f, k) => f.constant().map(|c| c * k),
            // Both spline kinds through equal values are that value everywhere (all their
            // slopes and curvatures vanish): gait2392's moving points write z so.
            Function::Spline(s) if s.y.iter().all(|&y| y == s.y[0]) => Some(s.y[0]),
            _ => None,
        }
    }

    /// MuJoCo's polynomial (a0..a4, lowest first) for this function over [lo, hi], with the
    /// largest deviation from it there; exact (error 0) for polynomials up to degree 4.
    pub fn quartic(&self, lo: f64, hi: f64) -> ([f64; 5], f64) {
        let f = self.fit(lo, hi, f64::INFINITY);
        (f.quartic, f.max_error)
    }

    /// The fit MuJoCo's joint equalities can carry ([`polyfit::fit`]): exact for polynomials up
    /// to degree 4, otherwise a quartic, or the degree-8 composite where the quartic misses by
    /// more than `composite_above`.
    pub fn fit(&self, lo: f64, hi: f64, composite_above: f64) -> PolyFit {
        let exact = |quartic| PolyFit {
            quartic,
            twins: None,
            max_error: 0.0,
        };
        match self {
            Function::Constant(c) => exact([*c, 0.0, 0.0, 0.0, 0.0]),
            Function::Polynomial(c) if c.len() <= 5 => {
                let mut p = [0.0; 5];
                p[..c.len()].copy_from_slice(c);
                exact(p)
            }
            _ => polyfit::fit(&|x| self.value(x), lo, hi, composite_above),
        }
    }
}

impl Spline {
    /// Two knots: the straight line through them (both spline kinds).
    fn line(x: Vec<f64>, y: Vec<f64>) -> Spline {
        let slope = (y[1] - y[0]) / (x[1] - x[0]);
        Spline {
            b: vec![slope; 2],
            c: vec![0.0; 2],
            d: vec![0.0; 2],
            x,
            y,
        }
    }

    /// OpenSim's `SimmSpline` coefficients (Forsythe, Malcolm & Moler end conditions).
    pub fn simm(x: Vec<f64>, y: Vec<f64>) -> Spline {
        if x.len() < 3 {
            return Self::line(x, y);
        }
        let n = x.len();
        let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let nm1 = n - 1;
        d[0] = x[1] - x[0];
        c[1] = (y[1] - y[0]) / d[0];
        for i in 1..nm1 {
            d[i] = x[i + 1] - x[i];
            b[i] = 2.0 * (d[i - 1] + d[i]);
            c[i + 1] = (y[i + 1] - y[i]) / d[i];
            c[i] = c[i + 1] - c[i];
        }
        b[0] = -d[0];
        b[nm1] = -d[n - 2];
        c[0] = 0.0;
        c[nm1] = 0.0;
        if n > 3 {
            let d1 = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0]);
            let d2 = c[nm1 - 1] / (x[nm1] - x[n - 3]) - c[n - 3] / (x[nm1 - 1] - x[n - 4]);
            c[0] = d1 * d[0] * d[0] / (x[3] - x[0]);
            c[nm1] = -d2 * d[n - 2] * d[n - 2] / (x[nm1] - x[n - 4]);
        }
        Self::solve_and_finish(x, y, b, c, d)
    }

    /// OpenSim's `NaturalCubicSpline` (zero second derivative at both ends).
    pub fn natural(x: Vec<f64>, y: Vec<f64>) -> Spline {
        if x.len() < 3 {
            return Self::line(x, y);
        }
        let n = x.len();
        let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        // Second derivatives m_i of the natural spline by the tridiagonal system.
        let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
        let mut diag = vec![1.0; n];
        let mut rhs = vec![0.0; n];
        let mut upper = vec![0.0; n];
        for i in 1..n - 1 {
            diag[i] = 2.0 * (h[i - 1] + h[i]);
            upper[i] = h[i];
            rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
        }
        let mut m = vec![0.0; n];
        // Forward sweep (lower diagonal h[i-1], first and last rows are m = 0).
        for i in 2..n - 1 {
            let f = h[i - 1] / diag[i - 1];
            diag[i] -= f * upper[i - 1];
            rhs[i] -= f * rhs[i - 1];
        }
        for i in (1..n - 1).rev() {
            m[i] = (rhs[i] - upper[i] * m[i + 1]) / diag[i];
        }
        for i in 0..n - 1 {
            b[i] = (y[i + 1] - y[i]) / h[i] - h[i] * (2.0 * m[i] + m[i + 1]) / 6.0;
            c[i] = m[i] / 2.0;
            d[i] = (m[i + 1] - m[i]) / (6.0 * h[i]);
        }
        b[n - 1] = b[n - 2] + h[n - 2] * (2.0 * c[n - 2] + 3.0 * d[n - 2] * h[n - 2]);
        Spline { x, y, b, c, d }
    }

    fn solve_and_finish(
        x: Vec<f64>,
        y: Vec<f64>,
        mut b: Vec<f64>,
        mut c: Vec<f64>,
        mut d: Vec<f64>,
    ) -> Spline {
        let n = x.len();
        let nm1 = n - 1;
        for i in 1..n {
            let t = d[i - 1] / b[i - 1];
            b[i] -= t * d[i - 1];
            c[i] -= t * c[i - 1];
        }
        c[nm1] /= b[nm1];
        for j in 0..nm1 {
            let i = nm1 - 1 - j;
            c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
        }
        b[nm1] = (y[nm1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[nm1]);
        for i in 0..nm1 {
            b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
            d[i] = (c[i + 1] - c[i]) / d[i];
            c[i] *= 3.0;
        }
        c[nm1] *= 3.0;
        d[nm1] = d[n - 2];
        Spline { x, y, b, c, d }
    }

    pub fn value(&self, x: f64) -> f64 {
        let n = self.x.len();
        if x < self.x[0] {
            return self.y[0] + (x - self.x[0]) * self.b[0];
        }
        if x > self.x[n - 1] {
            return self.y[n - 1] + (x - self.x[n - 1]) * self.b[n - 1];
        }
        let k = (self.x.partition_point(|&xk| xk <= x)).clamp(1, n - 1) - 1;
        let dx = x - self.x[k];
        self.y[k] + dx * (self.b[k] + dx * (self.c[k] + dx * self.d[k]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splines_interpolate_their_knots_and_reproduce_a_cubic() {
        // FMM's end conditions make the spline exact for any cubic (closed form).
        let cubic = |x: f64| 0.3 - 0.2 * x + 0.5 * x * x - 0.7 * x * x * x;
        let x: Vec<f64> = vec![-1.0, -0.6, -0.1, 0.3, 0.8, 1.2];
        let y: Vec<f64> = x.iter().map(|&v| cubic(v)).collect();
        let s = Spline::simm(x.clone(), y.clone());
        for v in [-0.95, -0.3, 0.0, 0.55, 1.1] {
            assert!((s.value(v) - cubic(v)).abs() < 1e-12, "at {v}");
        }
        let nat = Spline::natural(x.clone(), y.clone());
        for (xi, yi) in x.iter().zip(&y) {
            assert!((nat.value(*xi) - yi).abs() < 1e-12);
        }
        // A natural spline through a line is that line.
        let line = Spline::natural(vec![0.0, 1.0, 3.0, 4.0], vec![1.0, 3.0, 7.0, 9.0]);
        assert!((line.value(2.0) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn quartic_fit_is_exact_for_a_quartic_and_reports_its_error() {
        let q = |x: f64| 0.1 + 0.2 * x - 0.3 * x * x + 0.05 * x.powi(3) - 0.02 * x.powi(4);
        let p = super::polyfit::fit_quartic(&q, -2.0, 0.5);
        let want = [0.1, 0.2, -0.3, 0.05, -0.02];
        for k in 0..5 {
            assert!((p[k] - want[k]).abs() < 1e-9, "{p:?}");
        }
        let (_, err) = Function::Spline(Spline::simm(
            vec![0.0, 0.5, 1.0, 1.5, 2.0],
            vec![0.0, 1.0, 0.0, 1.0, 0.0],
        ))
        .quartic(0.0, 2.0);
        assert!(err > 0.01, "a wiggly spline is not a quartic: {err}");
    }
}
