//! Wrap objects as MuJoCo wrapping geoms, and which path segment each acts on.
//!
//! MuJoCo wraps a spatial tendon around a geom placed between two of its sites, one geom per
//! segment; OpenSim lets a wrap act on any one segment of its point range, chosen pose by pose.
//! Each wrap goes on the segment (within its range) that passes closest to it at the default
//! pose, the most engaged wraps choosing first, and then on the segments of its range that no
//! wrap took. Cylinders are infinite in MuJoCo (finite in OpenSim). Conditional path points
//! become one-sided via points (`via_cylinder`).

use std::collections::{BTreeMap, BTreeSet};

use super::emit::{BodyExtras, num, nums, pose_attrs, y_up_to_z_up};
use super::frame::{self, Transform, Vec3};
use super::kinematics::{self, Drive, MjJoint};
use super::model::{MusclePath, OsimModel, PathPoint, PointKind, WrapObject, WrapShape};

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
                    let r = (dimensions[0] * dimensions[1] * dimensions[2]).cbrt();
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
            // OpenSim's quadrant is not carried as a MuJoCo side site unless asked: MuJoCo's
            // side-site rule (wrap when the segment's point nearest the axis is opposite the
            // site) is not OpenSim's quadrant rule (which ends lie on which side; finite
            // cylinders), and Rajagopal2016's iliacus is 150-170 mm off with a side site on
            // either side, 0.1 mm without. Without one MuJoCo wraps only where the path cuts
            // the surface, on the shorter side, which is sometimes the other one (its gluteus
            // maximus). `mjcf from-osim --tune-wraps` chooses per wrap against OpenSim.
            let mut side = None;
            if let Some((axis, sign)) = quadrant(&w.quadrant) {
                if side_sites.contains(&w.name) {
                    let radius = match &w.shape {
                        WrapShape::Cylinder { radius, .. } | WrapShape::Sphere { radius } => {
                            *radius
                        }
                        WrapShape::Ellipsoid { dimensions } => {
                            (dimensions[0] * dimensions[1] * dimensions[2]).cbrt()
                        }
                        WrapShape::Torus { outer, .. } => *outer,
                    };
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
        "{} wrap objects have an OpenSim quadrant, which is not enforced: MuJoCo wraps where the path cuts the surface, on the shorter side ({})",
        constrained.len(),
        constrained.join(", ")
    ));
    }
    wrap_geom
}

/// The wrap geom (as a tendon path element) to insert after each site index of a muscle's
/// path; `sites` are (name, world position at the default pose, 1-based OpenSim point index).
pub(super) fn place(
    mp: &MusclePath,
    sites: &[(String, Vec3, usize)],
    wrap_geom: &WrapGeoms,
    poses: &BTreeMap<String, Transform>,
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
        let side = wraps[k]
            .2
            .as_ref()
            .map(|site| {
                let (_, w, _) = wrap_geom[wraps[k].0.object.as_str()];
                let square = square_side(w, mp, [&sites[s], &sites[s + 1]], extras);
                format!(" sidesite=\"{}\"", square.as_deref().unwrap_or(site))
            })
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

/// A side site for a quadrant-constrained cylinder on one muscle's segment, when an end of the
/// segment is fixed on the cylinder's own body: on the quadrant's side but square to that end
/// (seen along the axis), tilted 3 deg towards it, so that MuJoCo leaves the path straight
/// when the segment's point nearest the axis is that end. MuJoCo wraps when the nearest point
/// is opposite the side site; OpenSim decides by the infinite line's closest point, and the two
/// differ exactly when the nearest point is an end (Rajagopal2016's gluteus maximus 1 with a
/// side site along the quadrant axis: 21 mm length RMS; square to its pelvic origin: 0.01 mm).
/// None when no end is on the body, or the wrap is not a cylinder constrained across its axis.
fn square_side(
    w: &WrapObject,
    mp: &MusclePath,
    ends: [&(String, Vec3, usize); 2],
    extras: &mut BTreeMap<String, BodyExtras>,
) -> Option<String> {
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
    let name = format!("{}-side-{}", w.name, mp.muscle.name);
    let at = w.frame.apply(frame::scale(dir, 1.5 * radius));
    extras
        .entry(w.body.clone())
        .or_default()
        .sites
        .push((name.clone(), at));
    Some(name)
}

/// OpenSim's quadrant (`+x`, `-y`, ...) as (axis, sign); `all` and unsigned axes give none.
fn quadrant(q: &str) -> Option<(usize, f64)> {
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
    let (radius, project): (f64, fn(Vec3) -> Vec3) = match shape {
        WrapShape::Cylinder { radius, .. } => (*radius, |p| [p[0], p[1], 0.0]),
        WrapShape::Sphere { radius } => (*radius, |p| p),
        WrapShape::Ellipsoid { dimensions } => (
            (dimensions[0] * dimensions[1] * dimensions[2]).cbrt(),
            |p| p,
        ),
        WrapShape::Torus { outer, .. } => (*outer, |p| p),
    };
    let (pa, pb) = (project(a), project(b));
    let d = frame::sub(pb, pa);
    let len2 = frame::dot(d, d);
    let t = if len2 > 0.0 {
        (-frame::dot(pa, d) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let closest = frame::add(pa, frame::scale(d, t));
    frame::norm(closest) / radius.max(1e-9) - 1.0
}

/// The axis (a point on it, unit direction) of `coordinate`'s own hinge in the ground frame at
/// the default pose.
pub(super) fn hinge_axis_world(
    model: &OsimModel,
    mj: &[Vec<MjJoint>],
    poses: &BTreeMap<String, Transform>,
    coordinate: &str,
) -> Option<(Vec3, Vec3)> {
    let (joint, hinge) = model.joints.iter().zip(mj).find_map(|(j, ms)| {
        ms.iter()
            .find(|m| !m.slide && matches!(&m.drive, Drive::Primary(c) if c == coordinate))
            .map(|m| (j, m))
    })?;
    let child = poses.get(&joint.child)?;
    Some((
        child.apply(hinge.pos),
        frame::mat_vec(&child.rot, hinge.axis),
    ))
}

/// What placing a muscle's one-sided via points needs: its path, its sites so far (name, world
/// position at the default pose, 1-based OpenSim point index) and the coordinates' ranges.
pub(super) struct Vias<'a> {
    pub(super) model: &'a OsimModel,
    pub(super) mj: &'a [Vec<MjJoint>],
    pub(super) path: &'a MusclePath,
    pub(super) sites: &'a [(String, Vec3, usize)],
    pub(super) range: &'a dyn Fn(&str) -> [f64; 2],
}

impl Vias<'_> {
    /// Puts each conditional point of `points` (where in `sites` it would be, the point, its
    /// coordinate) on its segment as a one-sided via point (`via_cylinder`), the bend's side
    /// taken mid-way through the point's active range; a point whose segment already has a wrap,
    /// or that cannot be one, is dropped with a note.
    pub(super) fn place(
        &self,
        points: &[(usize, &PathPoint, &str)],
        on_segment: &mut BTreeMap<usize, String>,
        extras: &mut BTreeMap<String, BodyExtras>,
        notes: &mut Vec<String>,
    ) {
        let sites = self.sites;
        for &(at, p, coordinate) in points {
            let Some(seg) = at.checked_sub(1).filter(|&s| s + 1 < sites.len()) else {
                continue;
            };
            let lost = |why: &str| {
                format!(
                    "conditional point `{}` of `{}`: {why}; dropped",
                    p.name, self.path.muscle.name
                )
            };
            if on_segment.contains_key(&seg) {
                notes.push(lost("its segment already has a wrap"));
                continue;
            }
            let PointKind::Conditional { range, .. } = &p.kind else {
                unreachable!("conditional points only")
            };
            let [lo, hi] = (self.range)(coordinate);
            let mid = 0.5 * (range[0].max(lo) + range[1].min(hi));
            let q = kinematics::coordinates_with(self.model, coordinate, mid);
            let poses = kinematics::body_poses(self.model, &q);
            let at = |s: usize| {
                let n = &self.path.points[sites[s].2 - 1];
                let x = kinematics::point_location(n, &q);
                poses.get(&n.body).map_or(x, |b| b.apply(x))
            };
            let ends = [at(seg), at(seg + 1)];
            // Named like the point's site would be, unique across muscles.
            let m = &self.path.muscle.name;
            let base = if p.name.starts_with(m.as_str()) {
                p.name.clone()
            } else {
                format!("{m}-{}", p.name)
            };
            match via_cylinder(self, &poses, p, &base, coordinate, ends, extras) {
                Some((g, side)) => {
                    on_segment.insert(seg, format!("<geom geom=\"{g}\" sidesite=\"{side}\"/>"));
                }
                None => notes.push(lost(
                    "it lies on its neighbours' chord mid-way through its range, where it bends nothing",
                )),
            }
        }
    }
}

/// Radius of the cylinder of a one-sided via point (m): small enough that the path passes
/// within it of the point, large enough for MuJoCo's wrapping to stay well conditioned.
pub(super) const VIA_RADIUS: f64 = 5e-4;

/// A one-sided via point standing for conditional point `p`, whose neighbours on the path lie
/// at `prev` and `next` (ground frame, default pose): a cylinder of [`VIA_RADIUS`] at the point
/// along `coordinate`'s hinge axis, with a side site 2 mm from it on the bend's outer side.
/// MuJoCo then bends the path over the point when the straight path would pass on the inner
/// side, and leaves it straight otherwise: the point acts while it bends the path, which is
/// where OpenSim's range puts it when that range follows the geometry.
///
/// The side site's direction: MuJoCo wraps when the point of the straight segment nearest the
/// axis lies opposite the side site (`wrap_circle`). Once the joint turns the segment past
/// square to the nearer neighbour Q, that nearest point is Q itself, on the chord's side of the
/// point whichever way the segment turned; a side site straight out from the chord would wrap
/// the path back over the point there. Outward but square to the point-Q line, tilted 3 deg
/// towards Q, it wraps only while the nearest point is inside the segment and on the inner side.
/// Returns the geom's and the side site's names, or none when the coordinate has no hinge of
/// its own or the point lies on the chord.
fn via_cylinder(
    vias: &Vias,
    poses: &BTreeMap<String, Transform>,
    p: &PathPoint,
    base: &str,
    coordinate: &str,
    [prev, next]: [Vec3; 2],
    extras: &mut BTreeMap<String, BodyExtras>,
) -> Option<(String, String)> {
    let model = vias.model;
    let (_, axis_w) = hinge_axis_world(model, vias.mj, poses, coordinate)?;
    let body = poses.get(&p.body)?;
    let at = body.apply(p.location);
    // The bend's outward direction, across the hinge axis.
    let chord = frame::sub(next, prev);
    let t = frame::dot(frame::sub(at, prev), chord) / frame::dot(chord, chord).max(1e-18);
    let off = frame::sub(at, frame::add(prev, frame::scale(chord, t)));
    let off = frame::sub(off, frame::scale(axis_w, frame::dot(off, axis_w)));
    if frame::norm(off) < 1e-4 {
        return None;
    }
    let across = |v: Vec3| frame::sub(v, frame::scale(axis_w, frame::dot(v, axis_w)));
    let unit = |v: Vec3| frame::scale(v, 1.0 / frame::norm(v).max(1e-18));
    let near = if frame::norm(frame::sub(prev, at)) <= frame::norm(frame::sub(next, at)) {
        prev
    } else {
        next
    };
    let e = unit(across(frame::sub(near, at)));
    let square = frame::sub(off, frame::scale(e, frame::dot(off, e)));
    if frame::norm(square) < 1e-6 {
        return None;
    }
    let tilt = 3f64.to_radians();
    let out_w = frame::add(
        frame::scale(unit(square), tilt.cos()),
        frame::scale(e, tilt.sin()),
    );
    let to_body = body.inverse();
    let axis = frame::mat_vec(&to_body.rot, axis_w);
    let out = frame::mat_vec(&to_body.rot, out_w);
    let name = format!("{base}-via");
    let side = format!("{base}-via-side");
    let x = Transform {
        rot: z_along(axis),
        pos: p.location,
    };
    let ground = p.body == model.bodies[0].name;
    let x = if ground { y_up_to_z_up().then(&x) } else { x };
    let side_at = frame::add(p.location, frame::scale(out, 2e-3));
    let side_at = if ground {
        y_up_to_z_up().apply(side_at)
    } else {
        side_at
    };
    let e = extras.entry(p.body.clone()).or_default();
    e.geoms.push(format!(
        "<geom name=\"{name}\" type=\"cylinder\" size=\"{} 0.01\"{} contype=\"0\" conaffinity=\"0\" group=\"4\" rgba=\".9 .6 .4 .3\"/>",
        num(VIA_RADIUS),
        pose_attrs(&x)
    ));
    e.geoms.push(format!(
        "<site name=\"{side}\" pos=\"{}\" group=\"4\"/>",
        nums(&side_at)
    ));
    Some((name, side))
}

/// The rotation that takes z to the unit vector `axis`.
fn z_along(axis: Vec3) -> frame::Mat3 {
    let z = [0.0, 0.0, 1.0];
    let c = frame::cross(z, axis);
    if frame::norm(c) < 1e-12 {
        if axis[2] > 0.0 {
            frame::IDENTITY
        } else {
            frame::axis_angle([1.0, 0.0, 0.0], std::f64::consts::PI)
        }
    } else {
        frame::axis_angle(c, frame::dot(z, axis).clamp(-1.0, 1.0).acos())
    }
}
