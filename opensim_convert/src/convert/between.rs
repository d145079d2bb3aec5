//! Two wraps on one path segment. OpenSim wraps a segment over several objects in turn
//! (`GeometryPath::applyWrapObjects`); MuJoCo takes one wrapping geom between two sites. Where
//! two wraps can only act on the same segment (Rajagopal2016's gastrocnemii: femoral condyles,
//! then the shank), the converter puts a moving point between them, on the first wrap's body,
//! just past the point where the path leaves the first wrap towards the second. MuJoCo then
//! wraps each object on a segment of its own, through a point that lies on OpenSim's path.
//!
//! The point is where the path leaves the first object, found by wrapping each object in turn
//! until the tangent points settle, as OpenSim does, with MuJoCo's own wrap (`mju_wrap`, ported
//! in `mjwrap`) for each. Where a wrap does not act, the path's point nearest the object stands in,
//! so that the point moves continuously. The point can follow one coordinate only: the one that
//! moves the second object relative to the first.

use std::collections::BTreeMap;

use super::frame::{self, Transform, Vec3};
use super::function::{Function, Spline};
use super::kinematics;
use super::mjwrap::{nearest_on, wrap};
use super::model::{MusclePath, OsimModel, PathPoint, PathWrap, PointKind, WrapObject};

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
