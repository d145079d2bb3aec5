//! The MuJoCo joints an OpenSim joint becomes, and the model's pose at its default
//! coordinates (for placing wraps on path segments).
//!
//! OpenSim's spatial transform is X_FM(q) = [R1(f1) R2(f2) R3(f3), sum t_i f_i(q) a_i]: body-fixed
//! rotations about the joint frame's origin and translations in the parent frame F
//! (Simbody's `MobilizedBody::FunctionBased`). MuJoCo applies a body's joints in order, each
//! in the body's current frame, so the translations become slides first and the rotations
//! hinges after them, with axes and anchor expressed in the child body frame B:
//! axis_B = R_BM a, anchor_B = p_BM. Each MuJoCo joint's value is the axis function's value.

use std::collections::BTreeMap;

use super::frame::{self, Transform, Vec3};
use super::function::Function;
use super::model::{AxisKind, Joint, OsimModel, PathPoint, PointKind};

/// What sets a MuJoCo joint's value.
#[derive(Debug, Clone)]
pub enum Drive {
    /// The joint is the coordinate itself.
    Primary(String),
    /// value = function(coordinate).
    Dependent(String, Function),
    /// value = constant.
    Fixed(f64),
}

#[derive(Debug, Clone)]
pub struct MjJoint {
    pub name: String,
    pub slide: bool,
    /// In the child body's frame.
    pub axis: Vec3,
    pub pos: Vec3,
    pub drive: Drive,
}

/// The MuJoCo joints of `joint`, slides first; `primary` collects which coordinates have
/// been given their own joint (the first identity axis that drives them).
pub fn mj_joints(joint: &Joint, primary: &mut BTreeMap<String, String>) -> Vec<MjJoint> {
    let x_bm = &joint.child_frame;
    let mut out = Vec::new();
    for kind in [AxisKind::Translation, AxisKind::Rotation] {
        for a in joint.axes.iter().filter(|a| a.kind == kind) {
            let drive = match (&a.coordinate, a.function.constant()) {
                (_, Some(0.0)) => continue,
                (_, Some(c)) => Drive::Fixed(c),
                (None, None) => Drive::Fixed(a.function.value(0.0)),
                (Some(c), None) => {
                    if a.function.slope_one().is_some() && !primary.contains_key(c) {
                        primary.insert(c.clone(), c.clone());
                        Drive::Primary(c.clone())
                    } else {
                        Drive::Dependent(c.clone(), a.function.clone())
                    }
                }
            };
            // f(q) = -q about a is q about -a.
            let sign = match drive {
                Drive::Primary(_) => a.function.slope_one().unwrap_or(1.0),
                _ => 1.0,
            };
            let name = match &drive {
                Drive::Primary(c) => c.clone(),
                _ => format!("{}_{}", joint.name, a.name),
            };
            let n = frame::norm(a.axis);
            out.push(MjJoint {
                name,
                slide: kind == AxisKind::Translation,
                axis: frame::mat_vec(&x_bm.rot, frame::scale(a.axis, sign / n)),
                pos: x_bm.pos,
                drive,
            });
        }
    }
    out
}

/// X_FM of a joint at coordinate values `q`, from OpenSim's definition.
fn joint_transform(joint: &Joint, q: &BTreeMap<String, f64>) -> Transform {
    let mut x = Transform::IDENTITY;
    for kind in [AxisKind::Translation, AxisKind::Rotation] {
        for a in joint.axes.iter().filter(|a| a.kind == kind) {
            let v = a.function.value(
                a.coordinate
                    .as_ref()
                    .and_then(|c| q.get(c))
                    .copied()
                    .unwrap_or(0.0),
            );
            let n = frame::norm(a.axis);
            let axis = frame::scale(a.axis, 1.0 / n);
            let step = match kind {
                AxisKind::Translation => Transform {
                    rot: frame::IDENTITY,
                    pos: frame::scale(axis, v),
                },
                AxisKind::Rotation => Transform {
                    rot: frame::axis_angle(axis, v),
                    pos: [0.0; 3],
                },
            };
            x = x.then(&step);
        }
    }
    x
}

/// Coordinate values at the model's default pose: defaults, then coupled coordinates from
/// their couplers (in dependency order).
pub fn default_coordinates(model: &OsimModel) -> BTreeMap<String, f64> {
    let mut q: BTreeMap<String, f64> = model
        .joints
        .iter()
        .flat_map(|j| j.coordinates.iter().map(|c| (c.name.clone(), c.default)))
        .collect();
    for _ in 0..model.couplers.len().max(1) {
        for c in &model.couplers {
            if let Some(&x) = q.get(&c.independent) {
                q.insert(c.dependent.clone(), c.function.value(x));
            }
        }
    }
    q
}

/// The default coordinates with `name` at `value`, couplers followed.
pub fn coordinates_with(model: &OsimModel, name: &str, value: f64) -> BTreeMap<String, f64> {
    coordinates_at(model, &[(name, value)])
}

/// The default coordinates with each of `values` set, couplers followed.
pub fn coordinates_at(model: &OsimModel, values: &[(&str, f64)]) -> BTreeMap<String, f64> {
    let mut q = default_coordinates(model);
    for &(name, value) in values {
        q.insert(name.to_owned(), value);
    }
    for _ in 0..model.couplers.len() {
        for c in &model.couplers {
            if let Some(&x) = q.get(&c.independent) {
                q.insert(c.dependent.clone(), c.function.value(x));
            }
        }
    }
    q
}

/// A path point's location in its body at coordinate values `q` (a moving point's functions
/// evaluated there).
pub fn point_location(p: &PathPoint, q: &BTreeMap<String, f64>) -> Vec3 {
    match &p.kind {
        PointKind::Moving(parts) => parts
            .clone()
            .map(|(c, f)| f.value(c.and_then(|c| q.get(&c).copied()).unwrap_or(0.0))),
        _ => p.location,
    }
}

/// The value of a MuJoCo joint at coordinate values `q`.
pub fn drive_value(drive: &Drive, q: &BTreeMap<String, f64>) -> f64 {
    match drive {
        Drive::Primary(c) => q.get(c).copied().unwrap_or(0.0),
        Drive::Dependent(c, f) => f.value(q.get(c).copied().unwrap_or(0.0)),
        Drive::Fixed(v) => *v,
    }
}

/// The MuJoCo joints of every joint of the model, in file order (which fixes which axis is
/// a coordinate's own joint).
pub fn all_mj_joints(model: &OsimModel) -> Vec<Vec<MjJoint>> {
    let mut primary = BTreeMap::new();
    model
        .joints
        .iter()
        .map(|j| mj_joints(j, &mut primary))
        .collect()
}

/// Whether moving `coordinate` off its default (to 30% of `range`, not mid-range: a symmetric
/// range's middle is often the default) moves any of `bodies` relative to `fixed`.
pub fn moves_relative(
    model: &OsimModel,
    coordinate: &str,
    range: [f64; 2],
    fixed: &str,
    bodies: &[&str],
) -> bool {
    let relative = |q: &BTreeMap<String, f64>| {
        let poses = body_poses(model, q);
        let to = poses.get(fixed).map(Transform::inverse);
        bodies
            .iter()
            .map(|b| to.zip(poses.get(*b)).map(|(to, x)| to.then(x)))
            .collect::<Vec<_>>()
    };
    let rest = relative(&default_coordinates(model));
    let [lo, hi] = range;
    let moved = relative(&coordinates_with(model, coordinate, lo + 0.3 * (hi - lo)));
    moved.iter().zip(&rest).any(|(a, b)| match (a, b) {
        (Some(a), Some(b)) => {
            frame::norm(frame::sub(a.pos, b.pos)) > 1e-9
                || (0..3).any(|i| frame::norm(frame::sub(a.rot[i], b.rot[i])) > 1e-9)
        }
        _ => false,
    })
}

/// World (ground) transform of every body at coordinate values `q`.
pub fn body_poses(model: &OsimModel, q: &BTreeMap<String, f64>) -> BTreeMap<String, Transform> {
    let mut poses = BTreeMap::new();
    poses.insert(model.bodies[0].name.clone(), Transform::IDENTITY);
    // Joints may be listed child before parent: sweep until every reachable body is placed.
    let mut done = vec![false; model.joints.len()];
    loop {
        let mut progressed = false;
        for (i, j) in model.joints.iter().enumerate() {
            if done[i] {
                continue;
            }
            let Some(parent) = poses.get(&j.parent).copied() else {
                continue;
            };
            let x = parent
                .then(&j.parent_frame)
                .then(&joint_transform(j, q))
                .then(&j.child_frame.inverse());
            poses.insert(j.child.clone(), x);
            done[i] = true;
            progressed = true;
        }
        if !progressed {
            break;
        }
    }
    poses
}
