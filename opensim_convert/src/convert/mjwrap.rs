//! MuJoCo's wrapping of a straight segment over a sphere or cylinder (`mju_wrap`,
//! `wrap_circle` and `length_circle` in engine_util_misc.c), ported so the converter can predict
//! the paths MuJoCo will take: where two wraps share a segment (`between`), and whether a side
//! site brings a wrap closer to OpenSim's rule (`sides`).

use super::frame::{self, Transform, Vec3};
use super::model::{WrapObject, WrapShape};

/// The radius MuJoCo wraps with and whether the object is a cylinder (else a sphere); none for
/// a torus.
pub(super) fn wrap_radius(w: &WrapObject) -> Option<(f64, bool)> {
    match &w.shape {
        WrapShape::Torus { .. } => None,
        shape => Some((shape.radius(), matches!(shape, WrapShape::Cylinder { .. }))),
    }
}

/// The point of segment `a`-`b` nearest the object's centre (a cylinder's axis).
pub(super) fn nearest_on(x: &Transform, w: &WrapObject, a: Vec3, b: Vec3) -> Vec3 {
    let inv = x.inverse();
    let flat = |v: Vec3| match w.shape {
        WrapShape::Cylinder { .. } => [v[0], v[1], 0.0],
        _ => v,
    };
    let t = frame::nearest_to_origin(flat(inv.apply(a)), flat(inv.apply(b)));
    frame::add(a, frame::scale(frame::sub(b, a), t))
}

/// MuJoCo's wrap of the straight segment `a`-`b` over object `w` at `x` (`mju_wrap` for a
/// sphere or cylinder, with OpenSim's quadrant as the side): the tangent points (ground
/// MuJoCo's wrap of the straight segment `a`-`b` over object `w` at `x`, with OpenSim's
/// quadrant as the side: the tangent points (ground frame), or none when MuJoCo leaves the
/// segment straight.
pub(super) fn wrap(x: &Transform, w: &WrapObject, a: Vec3, b: Vec3) -> Option<(Vec3, Vec3)> {
    let (radius, cylinder) = wrap_radius(w)?;
    let side = super::wraps::quadrant(&w.quadrant).map(|(k, sign)| {
        let mut s = [0.0; 3];
        s[k] = sign * 2.0 * radius;
        s
    });
    let surface = Surface {
        x,
        radius,
        cylinder,
    };
    wrap_with(&surface, side, a, b).map(|(t0, t1, _)| (t0, t1))
}

/// A wrap surface as MuJoCo sees it: its frame, radius, and whether it is a cylinder along
/// the frame's z (else a sphere).
pub(super) struct Surface<'a> {
    pub(super) x: &'a Transform,
    pub(super) radius: f64,
    pub(super) cylinder: bool,
}

/// The length MuJoCo gives segment `a`-`b` (ground frame) over `surface`, with a side site at
/// `side` (in the surface's frame).
pub(super) fn mujoco_length(surface: &Surface, side: Option<Vec3>, a: Vec3, b: Vec3) -> f64 {
    let dist = |p: Vec3, q: Vec3| frame::norm(frame::sub(p, q));
    match wrap_with(surface, side, a, b) {
        Some((t0, t1, arc)) => dist(a, t0) + arc + dist(t1, b),
        None => dist(a, b),
    }
}

/// `mju_wrap`: the tangent points (ground frame) and the length over the surface, or none when
/// MuJoCo leaves the segment straight. A side site inside the circle (MuJoCo's inside wrap) is
/// not modelled: none.
fn wrap_with(surface: &Surface, side: Option<Vec3>, a: Vec3, b: Vec3) -> Option<(Vec3, Vec3, f64)> {
    let Surface {
        x,
        radius,
        cylinder,
    } = *surface;
    let inv = x.inverse();
    let (p0, p1) = (inv.apply(a), inv.apply(b));
    if frame::norm(p0) < 1e-15 || frame::norm(p1) < 1e-15 {
        return None;
    }
    let (axis0, axis1) = if cylinder {
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    } else {
        let axis0 = frame::scale(p0, 1.0 / frame::norm(p0));
        let normal = frame::cross(p0, p1);
        if frame::norm(normal) < 1e-15 {
            return None;
        }
        let normal = frame::scale(normal, 1.0 / frame::norm(normal));
        let axis1 = frame::cross(normal, axis0);
        (axis0, frame::scale(axis1, 1.0 / frame::norm(axis1)))
    };
    let flat = |v: Vec3| [frame::dot(v, axis0), frame::dot(v, axis1)];
    let side = match side.map(flat) {
        Some(s) => {
            let n = (s[0] * s[0] + s[1] * s[1]).sqrt();
            if n < radius {
                return None;
            }
            Some([s[0] * radius / n, s[1] * radius / n])
        }
        None => None,
    };
    let (d0, d1) = (flat(p0), flat(p1));
    let ([t0, t1], i) = wrap_circle(d0, d1, side, radius)?;
    let mut arc = length_circle(t0, t1, i, radius);
    let lift = |t: [f64; 2]| frame::add(frame::scale(axis0, t[0]), frame::scale(axis1, t[1]));
    let (mut r0, mut r1) = (lift(t0), lift(t1));
    if cylinder {
        // MuJoCo spreads the height along the path's planar length.
        let l0 = ((d0[0] - t0[0]).powi(2) + (d0[1] - t0[1]).powi(2)).sqrt();
        let l1 = ((d1[0] - t1[0]).powi(2) + (d1[1] - t1[1]).powi(2)).sqrt();
        let total = (l0 + arc + l1).max(1e-18);
        r0[2] = p0[2] + (p1[2] - p0[2]) * l0 / total;
        r1[2] = p0[2] + (p1[2] - p0[2]) * (l0 + arc) / total;
        arc = arc.hypot(r1[2] - r0[2]);
    }
    Some((x.apply(r0), x.apply(r1), arc))
}

/// MuJoCo's `length_circle`: the arc from `p0` to `p1` on a circle of `radius`, the way round
/// of solution `ind`.
fn length_circle(p0: [f64; 2], p1: [f64; 2], ind: usize, radius: f64) -> f64 {
    let n = |p: [f64; 2]| {
        let l = (p[0] * p[0] + p[1] * p[1]).sqrt().max(1e-18);
        [p[0] / l, p[1] / l]
    };
    let (a, b) = (n(p0), n(p1));
    let mut angle = (a[0] * b[0] + a[1] * b[1]).clamp(-1.0, 1.0).acos();
    let cross = p0[1] * p1[0] - p0[0] * p1[1];
    if (cross > 0.0 && ind == 1) || (cross < 0.0 && ind == 0) {
        angle = 2.0 * std::f64::consts::PI - angle;
    }
    radius * angle
}

/// MuJoCo's `wrap_circle`: the tangent points of the segment `d0`-`d1` wrapped over a circle
/// at the origin, on the side of `side` when given (else the shorter way), or none when the
/// segment clears the circle on the side's side.
fn wrap_circle(
    d0: [f64; 2],
    d1: [f64; 2],
    side: Option<[f64; 2]>,
    radius: f64,
) -> Option<([[f64; 2]; 2], usize)> {
    let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
    let (sq0, sq1, sqr) = (dot(d0, d0), dot(d1, d1), radius * radius);
    if sq0 < sqr || sq1 < sqr || radius < 1e-15 {
        return None;
    }
    let dif = [d1[0] - d0[0], d1[1] - d0[1]];
    let dd = dot(dif, dif);
    if dd < 1e-15 {
        return None;
    }
    let t = (-dot(dif, d0) / dd).clamp(0.0, 1.0);
    let near = [d0[0] + t * dif[0], d0[1] + t * dif[1]];
    if dot(near, near) > sqr && side.is_none_or(|s| dot(s, near) >= 0.0) {
        return None;
    }
    let (s0, s1) = ((sq0 - sqr).sqrt(), (sq1 - sqr).sqrt());
    let mut best: Option<(f64, [[f64; 2]; 2], usize)> = None;
    for (i, sgn) in [1.0, -1.0].into_iter().enumerate() {
        let a = [
            (d0[0] * sqr + sgn * radius * d0[1] * s0) / sq0,
            (d0[1] * sqr - sgn * radius * d0[0] * s0) / sq0,
        ];
        let b = [
            (d1[0] * sqr - sgn * radius * d1[1] * s1) / sq1,
            (d1[1] * sqr + sgn * radius * d1[0] * s1) / sq1,
        ];
        let mut good = match side {
            Some(s) => {
                let m = [a[0] + b[0], a[1] + b[1]];
                dot(m, s) / dot(m, m).sqrt().max(1e-18)
            }
            None => -((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)),
        };
        if crosses(d0, a, d1, b) {
            good = -10000.0;
        }
        // Ties go to the second solution, as in MuJoCo.
        if best.is_none_or(|(g, _, _)| good >= g) {
            best = Some((good, [a, b], i));
        }
    }
    let (_, [a, b], i) = best?;
    (!crosses(d0, a, d1, b)).then_some(([a, b], i))
}

/// Whether 2D segments p1-p2 and p3-p4 intersect (MuJoCo's `is_intersect`).
fn crosses(p1: [f64; 2], p2: [f64; 2], p3: [f64; 2], p4: [f64; 2]) -> bool {
    let det = (p4[1] - p3[1]) * (p2[0] - p1[0]) - (p4[0] - p3[0]) * (p2[1] - p1[1]);
    if det.abs() < 1e-15 {
        return false;
    }
    let a = ((p4[0] - p3[0]) * (p1[1] - p3[1]) - (p4[1] - p3[1]) * (p1[0] - p3[0])) / det;
    let b = ((p2[0] - p1[0]) * (p1[1] - p3[1]) - (p2[1] - p1[1]) * (p1[0] - p3[0])) / det;
    (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// From (D, 0) the tangents to a circle of radius r at the origin touch it at
    /// (r^2 / D, +-r sqrt(D^2 - r^2) / D) (closed form).
    #[test]
    fn circle_wrap_touches_where_the_tangents_do() {
        let (r, d): (f64, f64) = (0.5, 2.0);
        let y = r * (d * d - r * r).sqrt() / d;
        let x = r * r / d;
        // Over the top, as the side asks.
        let ([a, b], _) = wrap_circle([-d, 0.0], [d, 0.0], Some([0.0, r]), r).unwrap();
        for (p, want) in [(a, [-x, y]), (b, [x, y])] {
            assert!((p[0] - want[0]).abs() < 1e-12 && (p[1] - want[1]).abs() < 1e-12);
        }
        // Underneath, when the side says so.
        let ([a, _], _) = wrap_circle([-d, 0.0], [d, 0.0], Some([0.0, -r]), r).unwrap();
        assert!((a[1] + y).abs() < 1e-12);
        // A segment that clears the circle on the side's side stays straight; one on the
        // other side wraps over to it.
        assert!(wrap_circle([-d, 1.0], [d, 1.0], Some([0.0, r]), r).is_none());
        assert!(wrap_circle([-d, 1.0], [d, 1.0], None, r).is_none());
        let ([a, b], _) = wrap_circle([-d, -1.0], [d, -1.0], Some([0.0, r]), r).unwrap();
        assert!(a[1] > 0.0 && b[1] > 0.0);
        // A point inside the circle: no wrap.
        assert!(wrap_circle([0.1, 0.0], [d, 0.0], None, r).is_none());
    }
}
