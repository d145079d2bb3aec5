//! OpenSim's rule for wrapping a straight segment over a cylinder (`WrapCylinder::wrapLine`):
//! whether it wraps, which tangent points it takes and whether it goes the long way round,
//! including the quadrant constraint and the cylinder's finite length. The length is that of
//! the geodesic through those tangent points (the path unrolled flat), which is what OpenSim's
//! spiral approximates. Used to predict where a MuJoCo side site helps (`sides`), not to
//! replace OpenSim's numbers: validation still runs OpenSim itself.

use super::frame::{self, Transform, Vec3};

/// `DSIGN`: +1 for zero and above.
fn sign(v: f64) -> f64 {
    if v >= 0.0 { 1.0 } else { -1.0 }
}

/// The two tangent points (in the cylinder's cross-section) from `p`, outside the circle:
/// OpenSim's r_a and r_b, `a` counter-clockwise of `b` seen down the axis.
fn tangents(p: [f64; 2], radius: f64) -> [[f64; 2]; 2] {
    let d = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let v = [p[0] / d, p[1] / d];
    let near = radius * radius / d;
    let off = (radius * radius - near * near).max(0.0).sqrt();
    let u = [-v[1], v[0]];
    [
        [near * v[0] + off * u[0], near * v[1] + off * u[1]],
        [near * v[0] - off * u[0], near * v[1] - off * u[1]],
    ]
}

fn angle(a: [f64; 2], b: [f64; 2]) -> f64 {
    let n = (a[0] * a[0] + a[1] * a[1]).sqrt() * (b[0] * b[0] + b[1] * b[1]).sqrt();
    ((a[0] * b[0] + a[1] * b[1]) / n.max(1e-18))
        .clamp(-1.0, 1.0)
        .acos()
}

/// OpenSim's length of segment `a`-`b` (ground frame) over the cylinder of `radius` and
/// `length` at `x` (axis along its z), constrained to `quadrant` (axis 0 or 1, sign) when given.
pub(super) fn opensim_length(
    x: &Transform,
    radius: f64,
    length: f64,
    quadrant: Option<(usize, f64)>,
    a: Vec3,
    b: Vec3,
) -> f64 {
    let straight = frame::norm(frame::sub(b, a));
    let inv = x.inverse();
    let (p1, p2) = (inv.apply(a), inv.apply(b));
    let (f1, f2) = ([p1[0], p1[1]], [p2[0], p2[1]]);
    let r2 = radius * radius;
    let sq = |p: [f64; 2]| p[0] * p[0] + p[1] * p[1];
    if sq(f1) < r2 || sq(f2) < r2 {
        return straight;
    }
    // The muscle line's point nearest the axis (OpenSim's near12, t12).
    let d = [f2[0] - f1[0], f2[1] - f1[1]];
    let dd = sq(d);
    if dd < 1e-18 {
        return straight;
    }
    let t12 = -(f1[0] * d[0] + f1[1] * d[1]) / dd;
    let near = [f1[0] + t12 * d[0], f1[1] + t12 * d[1]];
    let cuts = sq(near) < r2 && t12 > 0.0 && t12 < 1.0;
    let [r1a, r1b] = tangents(f1, radius);
    let [r2a, r2b] = tangents(f2, radius);
    let (r1, r2, long) = match quadrant {
        None => {
            if !cuts {
                return straight;
            }
            // The pair whose radii point most alike: the short way.
            let pairs = [(r1a, r2a), (r1a, r2b), (r1b, r2a), (r1b, r2b)];
            let best = pairs
                .into_iter()
                .max_by(|p, q| angle(q.0, q.1).total_cmp(&angle(p.0, p.1)))
                .expect("four pairs");
            (best.0, best.1, false)
        }
        Some((k, w)) => {
            let (s1, s2) = (sign(f1[k]), sign(f2[k]));
            if (s1 == w || s2 == w) && !cuts && !(s1 != s2 && sign(near[k]) != w) {
                return straight;
            }
            let on = |p: [f64; 2]| sign(p[k]) == w;
            // Which of the four tangent points lie on the active side, as OpenSim decides.
            let (r1, r2) = match (on(r1a), on(r1b)) {
                (true, true) if on(r2a) => (r1b, r2a),
                (true, true) => (r1a, r2b),
                (true, false) => (r1a, r2b),
                (false, true) => (r1b, r2a),
                (false, false) if on(r2a) => (r1b, r2a),
                (false, false) if on(r2b) => (r1a, r2b),
                (false, false) if angle(r1a, r2b) > angle(r1b, r2a) => (r1a, r2b),
                (false, false) => (r1b, r2a),
            };
            let musc = [r1[0] - f1[0] + r2[0] - f2[0], r1[1] - f1[1] + r2[1] - f2[1]];
            let rad = [r1[0] + r2[0], r1[1] + r2[1]];
            (r1, r2, rad[0] * musc[0] + rad[1] * musc[1] < 0.0)
        }
    };
    let theta = angle(r1, r2);
    let arc = radius
        * if long {
            2.0 * std::f64::consts::PI - theta
        } else {
            theta
        };
    let dist = |p: [f64; 2], q: [f64; 2]| sq([p[0] - q[0], p[1] - q[1]]).sqrt();
    let (l1, l2) = (dist(f1, r1), dist(r2, f2));
    let planar = l1 + arc + l2;
    // Unrolled, the path is straight: the tangent points' heights follow its planar length.
    let rise = p2[2] - p1[2];
    let z1 = p1[2] + rise * l1 / planar.max(1e-18);
    let z2 = p1[2] + rise * (l1 + arc) / planar.max(1e-18);
    let beyond = |z: f64| z.abs() > 0.5 * length;
    if beyond(z1) && beyond(z2) {
        return straight;
    }
    planar.hypot(rise)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ends at (-D, -h) and (D, -h) below a cylinder of radius r at the origin: over the top
    /// when the quadrant is +y, a closed form: two tangents of sqrt(D^2 + h^2 - r^2) and the arc
    /// between the tangent points.
    #[test]
    fn a_constrained_cylinder_wraps_the_quadrants_way() {
        let (r, d, h): (f64, f64, f64) = (0.02, 0.1, 0.03);
        let x = Transform::IDENTITY;
        let (a, b) = ([-d, -h, 0.0], [d, -h, 0.0]);
        // Unconstrained and clear of the circle: straight.
        assert!((opensim_length(&x, r, 1.0, None, a, b) - 2.0 * d).abs() < 1e-12);
        // Constrained to -y, the side the segment is on: straight.
        let below = opensim_length(&x, r, 1.0, Some((1, -1.0)), a, b);
        assert!((below - 2.0 * d).abs() < 1e-12);
        // Constrained to +y: over the top.
        let tangent = (d * d + h * h - r * r).sqrt();
        // Angle of each tangent point from +y: the end's direction from the axis is
        // atan2(h, d) below the x axis, the tangent point acos(r / |p|) round from it.
        let from_x = -(h / d).atan() + (r / (d * d + h * h).sqrt()).acos();
        let arc = r * 2.0 * (std::f64::consts::FRAC_PI_2 - from_x);
        let over = opensim_length(&x, r, 1.0, Some((1, 1.0)), a, b);
        assert!((over - (2.0 * tangent + arc)).abs() < 1e-12, "{over}");
        // A finite cylinder the path passes beyond: straight again.
        let (a, b) = ([-d, -h, 0.6], [d, -h, 0.6]);
        let beyond = opensim_length(&x, r, 1.0, Some((1, 1.0)), a, b);
        assert!((beyond - 2.0 * d).abs() < 1e-12);
    }
}
