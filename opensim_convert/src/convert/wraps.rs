//! Wrap objects as MuJoCo wrapping geoms, and which path segment each acts on.
//!
//! MuJoCo wraps a spatial tendon around a geom placed between two of its sites, one geom per
//! segment; OpenSim lets a wrap act on any one segment of its point range, chosen pose by pose.
//! Each wrap goes on the segment (within its range) that passes closest to it at the default
//! pose, the most engaged wraps choosing first, and then on the segments of its range that no
//! wrap took. Cylinders are infinite in MuJoCo (finite in OpenSim). Conditional path points
//! become one-sided via points (`vias`).

use std::collections::{BTreeMap, BTreeSet};

use super::emit::{BodyExtras, num, nums, pose_attrs, y_up_to_z_up};
use super::frame::{self, Transform, Vec3};
use super::model::{MusclePath, OsimModel, PointKind, WrapObject, WrapShape};
use super::sides::Sides;

/// Wrap geom name, wrap object and side site (if its quadrant is enforced), by OpenSim wrap
/// name.
pub(super) type WrapGeoms<'a> = BTreeMap<&'a str, (String, &'a WrapObject, Option<String>)>;

/// Adds each active wrap object as a geom of its body.
pub(super) fn geoms<'a>(
    model: &'a OsimModel,
    ground: &str,
    side_sites: &BTreeSet<String>,
    extras: &mut BTreeMap<String, BodyExtras>,
    notes: &mut Vec<String>,
) -> WrapGeoms<'a> {
    let (mut constrained, mut enforced) = (Vec::new(), Vec::new());
    let mut wrap_geom: WrapGeoms = BTreeMap::new();
    for b in &model.bodies {
        for w in &b.wraps {
            if !w.active {
                notes.push(format!(
                    "wrap `{}` is inactive in OpenSim; not converted",
                    w.name
                ));
                continue;
            }
            let geom = if wrap_geom.contains_key(w.name.as_str()) {
                format!("{}-{}", b.name, w.name)
            } else {
                w.name.clone()
            };
            let frame_in_body = if b.name == ground {
                y_up_to_z_up().then(&w.frame)
            } else {
                w.frame
            };
            let xml = match &w.shape {
                WrapShape::Cylinder { radius, length } => {
                    format!(
                        "type=\"cylinder\" size=\"{} {}\"",
                        num(*radius),
                        num(0.5 * length)
                    )
                }
                WrapShape::Sphere { radius } => {
                    format!("type=\"sphere\" size=\"{}\"", num(*radius))
                }
                WrapShape::Ellipsoid { dimensions } => {
                    let r = w.shape.radius();
                    notes.push(format!(
                    "wrap ellipsoid `{}` ({}) is a sphere of radius {r:.4} m here (MuJoCo wraps no ellipsoids)",
                    w.name,
                    nums(dimensions)
                ));
                    format!("type=\"sphere\" size=\"{}\"", num(r))
                }
                WrapShape::Torus { .. } => {
                    notes.push(format!(
                        "wrap torus `{}` is not converted (MuJoCo wraps no tori)",
                        w.name
                    ));
                    continue;
                }
            };
            extras.entry(b.name.clone()).or_default().geoms.push(format!(
            "<geom name=\"{geom}\" {xml}{} contype=\"0\" conaffinity=\"0\" group=\"4\" rgba=\".4 .6 .9 .3\"/>",
            pose_attrs(&frame_in_body)
        ));
            // OpenSim's quadrant is not carried as a wrap-wide MuJoCo side site unless asked:
            // MuJoCo's side-site rule (wrap when the segment's point nearest the axis is
            // opposite the site) is not OpenSim's quadrant rule (which ends lie on which side;
            // finite cylinders), and Rajagopal2016's iliacus is 150-170 mm off with a side site
            // on either side, 0.1 mm without. Without one MuJoCo wraps only where the path cuts
            // the surface, on the shorter side, which is sometimes the other one (its gluteus
            // maximus). `place` gives a muscle's segment its own side site where OpenSim's rule
            // says it helps (`super::sides`); `mjcf from-osim --tune-wraps` tries each wrap's
            // against OpenSim itself.
            let mut side = None;
            if let Some((axis, sign)) = quadrant(&w.quadrant) {
                if side_sites.contains(&w.name) {
                    let radius = w.shape.radius();
                    let mut d = [0.0; 3];
                    d[axis] = sign * 1.5 * radius;
                    let name = format!("{geom}-side");
                    extras
                        .entry(b.name.clone())
                        .or_default()
                        .sites
                        // Sites of the ground are turned Z-up when written (emit).
                        .push((name.clone(), w.frame.apply(d)));
                    side = Some(name);
                    enforced.push(w.name.clone());
                } else {
                    constrained.push(w.name.clone());
                }
            }
            wrap_geom.insert(w.name.as_str(), (geom, w, side));
        }
    }

    if !enforced.is_empty() {
        notes.push(format!(
            "{} wrap objects have their OpenSim quadrant enforced by a MuJoCo side site ({})",
            enforced.len(),
            enforced.join(", ")
        ));
    }
    if !constrained.is_empty() {
        notes.push(format!(
        "{} wrap objects have an OpenSim quadrant, which is not enforced wrap-wide: MuJoCo wraps where the path cuts the surface, on the shorter side, except on the muscles' segments noted as having a side site ({})",
        constrained.len(),
        constrained.join(", ")
    ));
    }
    wrap_geom
}

/// The wrap geom (as a tendon path element) to insert after each site index of a muscle's
/// path; `sites` are (name, world position at the default pose, 1-based OpenSim point index).
/// Where a wrap was not asked for a side site, `sides` (when given) decides whether one helps
/// (`super::sides`).
pub(super) fn place(
    mp: &MusclePath,
    sites: &[(String, Vec3, usize)],
    wrap_geom: &WrapGeoms,
    poses: &BTreeMap<String, Transform>,
    sides: Option<&Sides>,
    extras: &mut BTreeMap<String, BodyExtras>,
    notes: &mut Vec<String>,
) -> BTreeMap<usize, String> {
    let m = &mp.muscle;
    // Wraps onto segments: each first on the segment (within its range) that passes closest
    // to it at the default pose; MuJoCo takes one wrap per segment, so the most engaged wraps
    // choose first.
    let mut choices: Vec<(f64, usize, usize)> = Vec::new(); // (clearance, segment, wrap)
    let mut wraps = Vec::new();
    for pw in &mp.wraps {
        let Some((geom, w, side)) = wrap_geom.get(pw.object.as_str()) else {
            notes.push(format!(
                "path wrap `{}` of `{}` names no converted wrap object",
                pw.object, m.name
            ));
            continue;
        };
        let x = poses
            .get(&w.body)
            .copied()
            .unwrap_or_default()
            .then(&w.frame);
        let (lo, hi) = (pw.range[0], pw.range[1]);
        for s in 0..sites.len().saturating_sub(1) {
            if (lo < 1 || sites[s].2 as i64 >= lo) && (hi < 1 || sites[s + 1].2 as i64 <= hi) {
                choices.push((
                    clearance(&x, &w.shape, sites[s].1, sites[s + 1].1),
                    s,
                    wraps.len(),
                ));
            }
        }
        wraps.push((pw, geom, side));
    }
    choices.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut on_segment: BTreeMap<usize, String> = BTreeMap::new();
    let mut placed_wraps = BTreeSet::new();
    for &(_, s, k) in &choices {
        if on_segment.contains_key(&s) || placed_wraps.contains(&k) {
            continue;
        }
        let (_, w, _) = wrap_geom[wraps[k].0.object.as_str()];
        let ends = [&sites[s], &sites[s + 1]];
        let site = match (&wraps[k].2, sides) {
            (Some(site), _) => Some(
                square_at(w, mp, ends)
                    .map(|at| side_site(w, mp, at, extras))
                    .unwrap_or_else(|| site.clone()),
            ),
            (None, Some(sides)) => {
                let at = square_at(w, mp, ends).or_else(|| axis_at(w));
                let points = ends.map(|e| &mp.points[e.2 - 1]);
                at.filter(|&at| sides.helps(w, points, at)).map(|at| {
                    notes.push(format!(
                        "wrap `{}` of `{}` has its OpenSim quadrant enforced by a MuJoCo side site: by OpenSim's rule (WrapCylinder::wrapLine) it brings the segment's length closer across its coordinates' ranges",
                        w.name, m.name
                    ));
                    side_site(w, mp, at, extras)
                })
            }
            (None, None) => None,
        };
        let side = site
            .map(|s| format!(" sidesite=\"{s}\""))
            .unwrap_or_default();
        on_segment.insert(s, format!("<geom geom=\"{}\"{side}/>", wraps[k].1));
        placed_wraps.insert(k);
    }
    // OpenSim wraps, pose by pose, the first segment of the range that cuts the wrap (or the
    // one it lengthens least); a MuJoCo path cannot switch, so each wrap also goes on every
    // other segment of its range left free, without a side site: MuJoCo wraps a segment there
    // only where it cuts the surface, as OpenSim would. Where two segments cut it at once,
    // MuJoCo wraps both and OpenSim the first. On Rajagopal2016 this brings the vasti and
    // gluteus maximus 3 within target (docs/opensim.md).
    for &(_, s, k) in &choices {
        if let std::collections::btree_map::Entry::Vacant(free) = on_segment.entry(s) {
            free.insert(format!("<geom geom=\"{}\"/>", wraps[k].1));
            placed_wraps.insert(k);
        }
    }
    for (k, (pw, _, _)) in wraps.iter().enumerate() {
        if !placed_wraps.contains(&k) {
            notes.push(format!(
            "wrap `{}` of `{}` has no path segment of its own in its range (MuJoCo takes one wrap per segment); dropped",
            pw.object, m.name
        ));
        }
    }
    on_segment
}

/// Where a side site for a quadrant-constrained cylinder on one muscle's segment goes (in the
/// wrap's body), when an end of the segment is fixed on the cylinder's own body: on the
/// quadrant's side but square to that end (seen along the axis), tilted 3 deg towards it, so
/// that MuJoCo leaves the path straight when the segment's point nearest the axis is that end.
/// MuJoCo wraps when the nearest point is opposite the side site; OpenSim decides by the
/// infinite line's closest point, and the two differ exactly when the nearest point is an end
/// (Rajagopal2016's gluteus maximus 1 with a side site along the quadrant axis: 21 mm length
/// RMS; square to its pelvic origin: 0.01 mm). None when no end is on the body, or the wrap is
/// not a cylinder constrained across its axis.
fn square_at(w: &WrapObject, mp: &MusclePath, ends: [&(String, Vec3, usize); 2]) -> Option<Vec3> {
    let WrapShape::Cylinder { radius, .. } = w.shape else {
        return None;
    };
    let (axis, sign) = quadrant(&w.quadrant).filter(|(a, _)| *a < 2)?;
    let to_wrap = w.frame.inverse();
    let end = ends
        .iter()
        .map(|e| &mp.points[e.2 - 1])
        .filter(|p| p.body == w.body && matches!(p.kind, PointKind::Fixed))
        .map(|p| to_wrap.apply(p.location))
        .min_by(|a, b| a[0].hypot(a[1]).total_cmp(&b[0].hypot(b[1])))?;
    let r = end[0].hypot(end[1]);
    if r <= radius {
        return None;
    }
    let e = [end[0] / r, end[1] / r, 0.0];
    let mut q = [0.0; 3];
    q[axis] = sign;
    let square = frame::sub(q, frame::scale(e, frame::dot(q, e)));
    let n = frame::norm(square);
    if n < 1e-6 {
        return None;
    }
    let tilt = 3f64.to_radians();
    let dir = frame::add(
        frame::scale(square, tilt.cos() / n),
        frame::scale(e, tilt.sin()),
    );
    Some(w.frame.apply(frame::scale(dir, 1.5 * radius)))
}

/// Where the side site along a cylinder's quadrant axis goes (in the wrap's body), 1.5 radii
/// out; none for other wraps.
fn axis_at(w: &WrapObject) -> Option<Vec3> {
    let WrapShape::Cylinder { radius, .. } = w.shape else {
        return None;
    };
    let (axis, sign) = quadrant(&w.quadrant).filter(|(a, _)| *a < 2)?;
    let mut d = [0.0; 3];
    d[axis] = sign * 1.5 * radius;
    Some(w.frame.apply(d))
}

/// Adds one muscle's side site for wrap `w` at `at` (in the wrap's body); returns its name.
fn side_site(
    w: &WrapObject,
    mp: &MusclePath,
    at: Vec3,
    extras: &mut BTreeMap<String, BodyExtras>,
) -> String {
    let name = format!("{}-side-{}", w.name, mp.muscle.name);
    extras
        .entry(w.body.clone())
        .or_default()
        .sites
        .push((name.clone(), at));
    name
}

/// OpenSim's quadrant (`+x`, `-y`, ...) as (axis, sign); `all` and unsigned axes give none.
pub(super) fn quadrant(q: &str) -> Option<(usize, f64)> {
    let q = q.trim();
    let sign = match q.chars().next()? {
        '+' => 1.0,
        '-' => -1.0,
        _ => return None,
    };
    let axis = match q.chars().nth(1)? {
        'x' | 'X' => 0,
        'y' | 'Y' => 1,
        'z' | 'Z' => 2,
        _ => return None,
    };
    Some((axis, sign))
}

/// How far a straight segment a-b passes outside a wrap surface (in radii; negative when it
/// cuts through): the distance to a sphere's centre or a cylinder's axis.
fn clearance(x: &Transform, shape: &WrapShape, a: Vec3, b: Vec3) -> f64 {
    let inv = x.inverse();
    let (a, b) = (inv.apply(a), inv.apply(b));
    let project = |p: Vec3| match shape {
        WrapShape::Cylinder { .. } => [p[0], p[1], 0.0],
        _ => p,
    };
    let (pa, pb) = (project(a), project(b));
    let t = frame::nearest_to_origin(pa, pb);
    let closest = frame::add(pa, frame::scale(frame::sub(pb, pa), t));
    frame::norm(closest) / shape.radius().max(1e-9) - 1.0
}
