//! Two wraps on one path segment. OpenSim wraps a segment over several objects in turn
//! (`GeometryPath::applyWrapObjects`); MuJoCo takes one wrapping geom between two sites. Where
//! two wraps can only act on the same segment (Rajagopal2016's gastrocnemii: femoral condyles,
//! then the shank), the converter puts a moving point between them, on the first wrap's body,
//! just past the point where the path leaves the first wrap towards the second. MuJoCo then
//! wraps each object on a segment of its own, through a point that lies on OpenSim's path.
//!
//! The point is where the path leaves the first object, found by wrapping each object in turn
//! until the tangent points settle, as OpenSim does, with MuJoCo's own wrap (`mju_wrap`, ported
//! below) for each. Where a wrap does not act, the path's point nearest the object stands in,
//! so that the point moves continuously. The point can follow one coordinate only: the one that
//! moves the second object relative to the first.

use std::collections::BTreeMap;

use super::frame::{self, Transform, Vec3};
use super::function::{Function, Spline};
use super::kinematics;
use super::model::{MusclePath, OsimModel, PathPoint, PathWrap, PointKind, WrapObject, WrapShape};

/// How far past the first wrap's exit point the moving point sits (m), at most.
const PAST_EXIT: f64 = 2e-3;

/// Samples of the driving coordinate the point's splines pass through.
const SAMPLES: usize = 61;

/// `mp` with a moving point between each pair of wraps that share its only segment in their
/// ranges; none when there is no such pair. `range` gives a coordinate's range. Each split is
/// noted; a pair that cannot be split (its second object moves with more than one coordinate
/// relative to the first, an end of its segment is not a fixed point, a torus) is left to
/// `wraps::place`, which keeps one of the two and notes it.
pub(super) fn split(
    model: &OsimModel,
    mp: &MusclePath,
    range: &dyn Fn(&str) -> [f64; 2],
    notes: &mut Vec<String>,
) -> Option<MusclePath> {
    let objects: BTreeMap<&str, &WrapObject> = model
        .bodies
        .iter()
        .flat_map(|b| &b.wraps)
        .filter(|w| w.active)
        .map(|w| (w.name.as_str(), w))
        .collect();
    let segments = mp.points.len().saturating_sub(1);
    // The segments (0-based: points s and s + 1) a wrap may act on.
    let on = |pw: &PathWrap| -> Vec<usize> {
        (0..segments)
            .filter(|&s| {
                let (lo, hi) = (pw.range[0], pw.range[1]);
                (lo < 1 || s as i64 + 1 >= lo) && (hi < 1 || s as i64 + 2 <= hi)
            })
            .collect()
    };
    let mut out = mp.clone();
    let mut changed = false;
    for s in (0..segments).rev() {
        let pair: Vec<&PathWrap> = mp.wraps.iter().filter(|w| on(w) == [s]).collect();
        let [a, b] = pair[..] else { continue };
        let (Some(wa), Some(wb)) = (
            objects.get(a.object.as_str()),
            objects.get(b.object.as_str()),
        ) else {
            continue;
        };
        let Some((first, second, point)) = between(model, mp, s, [wa, wb], range) else {
            notes.push(format!(
                "wraps `{}` and `{}` of `{}` share one segment and no moving point can stand between them",
                a.object, b.object, mp.muscle.name
            ));
            continue;
        };
        let coordinate = match &point.kind {
            PointKind::Moving(parts) => parts[0].0.clone().unwrap_or_default(),
            _ => unreachable!("a moving point"),
        };
        notes.push(format!(
            "wraps `{}` and `{}` of `{}` share one segment: a moving point `{}` on `{}` between them, where the path leaves `{}`, follows {coordinate}",
            a.object, b.object, mp.muscle.name, point.name, point.body, first.name
        ));
        // Points after s + 1 (1-based) move up by one.
        let at = s as i64 + 1;
        out.points.insert(s + 1, point);
        for w in &mut out.wraps {
            let object = w.object.as_str();
            if object == first.name {
                w.range = [at, at + 1];
            } else if object == second.name {
                w.range = [at + 1, at + 2];
            } else {
                for r in &mut w.range {
                    if *r > at {
                        *r += 1;
                    }
                }
            }
        }
        changed = true;
    }
    changed.then_some(out)
}

/// The wraps of segment `s` of `mp` in the path's order, and the moving point between them.
fn between<'a>(
    model: &OsimModel,
    mp: &MusclePath,
    s: usize,
    wraps: [&'a WrapObject; 2],
    range: &dyn Fn(&str) -> [f64; 2],
) -> Option<(&'a WrapObject, &'a WrapObject, PathPoint)> {
    let [p, q] = [&mp.points[s], &mp.points[s + 1]];
    if !matches!(p.kind, PointKind::Fixed) || !matches!(q.kind, PointKind::Fixed) {
        return None;
    }
    let q0 = kinematics::default_coordinates(model);
    let poses = kinematics::body_poses(model, &q0);
    let world = |b: &str, x: Vec3| poses.get(b).map(|t| t.apply(x));
    let (pw, qw) = (world(&p.body, p.location)?, world(&q.body, q.location)?);
    // In the path's order: the object whose centre projects nearer the first point.
    let along = |w: &WrapObject| {
        let c = world(&w.body, w.frame.pos).unwrap_or(pw);
        frame::dot(frame::sub(c, pw), frame::sub(qw, pw))
    };
    let [first, second] = if along(wraps[0]) <= along(wraps[1]) {
        wraps
    } else {
        [wraps[1], wraps[0]]
    };
    // The one coordinate that moves the second object and the first point about the first
    // object's body.
    let bodies = [second.body.as_str(), p.body.as_str()];
    let coordinates: Vec<&str> = model
        .joints
        .iter()
        .flat_map(|j| &j.coordinates)
        .map(|c| c.name.as_str())
        .filter(|&c| {
            model.couplers.iter().all(|k| k.dependent != c)
                && kinematics::moves_relative(model, c, range(c), &first.body, &bodies)
        })
        .collect();
    let [coordinate] = coordinates[..] else {
        return None;
    };
    let [lo, hi] = range(coordinate);
    let xs: Vec<f64> = (0..SAMPLES)
        .map(|i| lo + (hi - lo) * i as f64 / (SAMPLES - 1) as f64)
        .collect();
    let mut ys = [vec![], vec![], vec![]];
    for &x in &xs {
        let poses =
            kinematics::body_poses(model, &kinematics::coordinates_with(model, coordinate, x));
        let place = |b: &str, x: Vec3| poses.get(b).map(|t| t.apply(x));
        let (a, b) = (place(&p.body, p.location)?, place(&q.body, q.location)?);
        let frames = [first, second].map(|w| poses.get(&w.body).map(|t| t.then(&w.frame)));
        let [Some(fa), Some(fb)] = frames else {
            return None;
        };
        let at = exit_point(a, b, (&fa, first), (&fb, second))?;
        let local = poses.get(&first.body)?.inverse().apply(at);
        for (y, v) in ys.iter_mut().zip(local) {
            y.push(v);
        }
    }
    let parts = ys.map(|y| {
        (
            Some(coordinate.to_owned()),
            Function::Spline(Spline::natural(xs.clone(), y)),
        )
    });
    let x0 = q0.get(coordinate).copied().unwrap_or(0.0);
    let location = parts.clone().map(|(_, f)| f.value(x0));
    let name = format!("{}-past-{}", mp.muscle.name, first.name);
    Some((
        first,
        second,
        PathPoint {
            name,
            body: first.body.clone(),
            location,
            kind: PointKind::Moving(Box::new(parts)),
            line: p.line,
        },
    ))
}

/// Where the path from `a` to `b` over the first then the second object leaves the first
/// (ground frame), moved [`PAST_EXIT`] towards the second: each object wrapped in turn between
/// the other's tangent point and the path's end until the points settle.
fn exit_point(
    a: Vec3,
    b: Vec3,
    first: (&Transform, &WrapObject),
    second: (&Transform, &WrapObject),
) -> Option<Vec3> {
    let (mut leave, mut reach) = (a, b);
    for _ in 0..50 {
        let before = (leave, reach);
        leave = match wrap(first.0, first.1, a, reach) {
            Some((_, out)) => out,
            None => nearest_on(first.0, first.1, a, reach),
        };
        reach = wrap(second.0, second.1, leave, b).map_or(b, |(inn, _)| inn);
        let moved =
            frame::norm(frame::sub(leave, before.0)) + frame::norm(frame::sub(reach, before.1));
        if moved < 1e-10 {
            break;
        }
    }
    let d = frame::sub(reach, leave);
    let n = frame::norm(d);
    if n < 1e-9 {
        return None;
    }
    Some(frame::add(
        leave,
        frame::scale(d, PAST_EXIT.min(0.25 * n) / n),
    ))
}

/// The radius MuJoCo wraps with and whether the object is a cylinder (else a sphere); none for
/// a torus.
fn wrap_radius(w: &WrapObject) -> Option<(f64, bool)> {
    match &w.shape {
        WrapShape::Cylinder { radius, .. } => Some((*radius, true)),
        WrapShape::Sphere { radius } => Some((*radius, false)),
        WrapShape::Ellipsoid { dimensions } => Some((
            (dimensions[0] * dimensions[1] * dimensions[2]).cbrt(),
            false,
        )),
        WrapShape::Torus { .. } => None,
    }
}

/// The point of segment `a`-`b` nearest the object's centre (a cylinder's axis).
fn nearest_on(x: &Transform, w: &WrapObject, a: Vec3, b: Vec3) -> Vec3 {
    let inv = x.inverse();
    let (la, lb) = (inv.apply(a), inv.apply(b));
    let flat = |v: Vec3| match w.shape {
        WrapShape::Cylinder { .. } => [v[0], v[1], 0.0],
        _ => v,
    };
    let d = frame::sub(flat(lb), flat(la));
    let t = (-frame::dot(flat(la), d) / frame::dot(d, d).max(1e-18)).clamp(0.0, 1.0);
    frame::add(a, frame::scale(frame::sub(b, a), t))
}

/// MuJoCo's wrap of the straight segment `a`-`b` over object `w` at `x` (`mju_wrap` for a
/// sphere or cylinder, with OpenSim's quadrant as the side): the tangent points (ground
/// frame), or none when MuJoCo leaves the segment straight.
fn wrap(x: &Transform, w: &WrapObject, a: Vec3, b: Vec3) -> Option<(Vec3, Vec3)> {
    let (radius, cylinder) = wrap_radius(w)?;
    let inv = x.inverse();
    let (p0, p1) = (inv.apply(a), inv.apply(b));
    if frame::norm(p0) < 1e-12 || frame::norm(p1) < 1e-12 {
        return None;
    }
    let (axis0, axis1) = if cylinder {
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    } else {
        let axis0 = frame::scale(p0, 1.0 / frame::norm(p0));
        let normal = frame::cross(p0, p1);
        if frame::norm(normal) < 1e-12 {
            return None;
        }
        let normal = frame::scale(normal, 1.0 / frame::norm(normal));
        let axis1 = frame::cross(normal, axis0);
        (axis0, frame::scale(axis1, 1.0 / frame::norm(axis1)))
    };
    let flat = |v: Vec3| [frame::dot(v, axis0), frame::dot(v, axis1)];
    let side = super::wraps::quadrant(&w.quadrant).map(|(k, sign)| {
        let mut s = [0.0; 3];
        s[k] = sign * 2.0 * radius;
        let s = flat(s);
        let n = (s[0] * s[0] + s[1] * s[1]).sqrt().max(1e-18);
        [s[0] * radius / n, s[1] * radius / n]
    });
    let (d0, d1) = (flat(p0), flat(p1));
    let [t0, t1] = wrap_circle(d0, d1, side, radius)?;
    let lift = |t: [f64; 2]| frame::add(frame::scale(axis0, t[0]), frame::scale(axis1, t[1]));
    let (mut r0, mut r1) = (lift(t0), lift(t1));
    if cylinder {
        // MuJoCo spreads the height along the path's planar length.
        let l0 = ((d0[0] - t0[0]).powi(2) + (d0[1] - t0[1]).powi(2)).sqrt();
        let l1 = ((d1[0] - t1[0]).powi(2) + (d1[1] - t1[1]).powi(2)).sqrt();
        let arc = arc_length(t0, t1, radius);
        let total = (l0 + arc + l1).max(1e-18);
        r0[2] = p0[2] + (p1[2] - p0[2]) * l0 / total;
        r1[2] = p0[2] + (p1[2] - p0[2]) * (l0 + arc) / total;
    }
    Some((x.apply(r0), x.apply(r1)))
}

/// The shorter arc between two points on a circle of `radius` (MuJoCo's wrap takes the
/// solution's own arc; only its share of the height matters here).
fn arc_length(t0: [f64; 2], t1: [f64; 2], radius: f64) -> f64 {
    let dot = (t0[0] * t1[0] + t0[1] * t1[1]) / (radius * radius);
    radius * dot.clamp(-1.0, 1.0).acos()
}

/// MuJoCo's `wrap_circle`: the tangent points of the segment `d0`-`d1` wrapped over a circle
/// at the origin, on the side of `side` when given (else the shorter way), or none when the
/// segment clears the circle on the side's side.
fn wrap_circle(
    d0: [f64; 2],
    d1: [f64; 2],
    side: Option<[f64; 2]>,
    radius: f64,
) -> Option<[[f64; 2]; 2]> {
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
    let mut best: Option<(f64, [[f64; 2]; 2])> = None;
    for sgn in [1.0, -1.0] {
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
        if best.is_none_or(|(g, _)| good >= g) {
            best = Some((good, [a, b]));
        }
    }
    let [a, b] = best?.1;
    (!crosses(d0, a, d1, b)).then_some([a, b])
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
        let [a, b] = wrap_circle([-d, 0.0], [d, 0.0], Some([0.0, r]), r).unwrap();
        for (p, want) in [(a, [-x, y]), (b, [x, y])] {
            assert!((p[0] - want[0]).abs() < 1e-12 && (p[1] - want[1]).abs() < 1e-12);
        }
        // Underneath, when the side says so.
        let [a, _] = wrap_circle([-d, 0.0], [d, 0.0], Some([0.0, -r]), r).unwrap();
        assert!((a[1] + y).abs() < 1e-12);
        // A segment that clears the circle on the side's side stays straight; one on the
        // other side wraps over to it.
        assert!(wrap_circle([-d, 1.0], [d, 1.0], Some([0.0, r]), r).is_none());
        assert!(wrap_circle([-d, 1.0], [d, 1.0], None, r).is_none());
        let [a, b] = wrap_circle([-d, -1.0], [d, -1.0], Some([0.0, r]), r).unwrap();
        assert!(a[1] > 0.0 && b[1] > 0.0);
        // A point inside the circle: no wrap.
        assert!(wrap_circle([0.1, 0.0], [d, 0.0], None, r).is_none());
    }
}
