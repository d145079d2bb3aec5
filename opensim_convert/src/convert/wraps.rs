//! Wrap objects as MuJoCo wrapping geoms, and which path segment each acts on.
//!
//! MuJoCo wraps a spatial tendon around a geom placed between two of its sites, one geom per
//! segment; OpenSim lets a wrap act on any segment of its point range. Each wrap goes on the
//! segment (within its range) that passes closest to it at the default pose, the most engaged
//! wraps choosing first. Cylinders are infinite in MuJoCo (finite in OpenSim).

use std::collections::{BTreeMap, BTreeSet};

use super::emit::{BodyExtras, num, nums, pose_attrs, y_up_to_z_up};
use super::frame::{self, Transform, Vec3};
use super::kinematics::{Drive, MjJoint};
use super::model::{MusclePath, OsimModel, PathPoint, WrapObject, WrapShape};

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
            // OpenSim's quadrant is not carried as a MuJoCo side site unless asked: a side site
            // makes MuJoCo wrap whenever the path passes on the other side, even clear of the
            // surface, where OpenSim does not wrap (Rajagopal2016's iliacus: 144 mm RMS with
            // side sites, 0.1 mm without). Without one MuJoCo wraps, like OpenSim, only where
            // the path cuts the surface, but on the shorter side, which is sometimes the
            // other one (its gluteus maximus). `mjcf from-osim --tune-wraps` chooses per wrap
            // against OpenSim.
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
                        .push((name.clone(), frame_in_body.apply(d)));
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
    notes: &mut Vec<String>,
) -> BTreeMap<usize, String> {
    let m = &mp.muscle;
    // Wraps onto segments: each on the segment (within its range) that passes closest to
    // it at the default pose; MuJoCo takes one wrap per segment, so the most engaged wraps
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
            .map(|s| format!(" sidesite=\"{s}\""))
            .unwrap_or_default();
        on_segment.insert(s, format!("<geom geom=\"{}\"{side}/>", wraps[k].1));
        placed_wraps.insert(k);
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

/// A wrap cylinder standing for conditional point `p` (see `convert`): about the axis of
/// `coordinate`'s hinge, through the point, in the point's body. Returns the geom's name, or
/// none when the coordinate has no hinge of its own.
pub(super) fn conditional_cylinder(
    model: &OsimModel,
    mj: &[Vec<MjJoint>],
    poses: &BTreeMap<String, Transform>,
    p: &PathPoint,
    coordinate: &str,
    extras: &mut BTreeMap<String, BodyExtras>,
) -> Option<String> {
    let (anchor_w, axis_w) = hinge_axis_world(model, mj, poses, coordinate)?;
    let to_body = poses.get(&p.body)?.inverse();
    let axis = frame::mat_vec(&to_body.rot, axis_w);
    let anchor = to_body.apply(anchor_w);
    let along = frame::dot(frame::sub(p.location, anchor), axis);
    let centre = frame::add(anchor, frame::scale(axis, along));
    let radius = frame::norm(frame::sub(p.location, centre));
    if radius < 1e-4 {
        return None;
    }
    // The cylinder's z along the joint axis.
    let z = [0.0, 0.0, 1.0];
    let c = frame::cross(z, axis);
    let rot = if frame::norm(c) < 1e-12 {
        if axis[2] > 0.0 {
            frame::IDENTITY
        } else {
            frame::axis_angle([1.0, 0.0, 0.0], std::f64::consts::PI)
        }
    } else {
        frame::axis_angle(c, frame::dot(z, axis).clamp(-1.0, 1.0).acos())
    };
    let name = format!("{}-cylinder", p.name);
    let x = Transform { rot, pos: centre };
    let x = if p.body == model.bodies[0].name {
        y_up_to_z_up().then(&x)
    } else {
        x
    };
    extras.entry(p.body.clone()).or_default().geoms.push(format!(
        "<geom name=\"{name}\" type=\"cylinder\" size=\"{} 0.05\"{} contype=\"0\" conaffinity=\"0\" group=\"4\" rgba=\".9 .6 .4 .3\"/>",
        num(radius),
        pose_attrs(&x)
    ));
    Some(name)
}
