//! Structural edits that keep world poses: fusing a chain of bodies into one rigid body, and
//! making a model planar.
//!
//! A fused member becomes an MJCF `<frame>` carrying the member's pose, so every geom, site
//! (tendon path points included) and child body keeps its world pose at the reference
//! configuration; the chain root gets the members' combined mass, centre of mass and inertia
//! (parallel-axis theorem on MuJoCo's compiled inertials).

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{DMatrix, Vector3};
use opensim_convert::xml::Element;

use super::doc::{Document, attr_numbers, element, format_numbers, set_attr, visit_mut};
use super::edit::{check_dependents, drop_keyframes, prune, remove_joints, section};
use super::spatial::{MassProperties, Pose};
use super::{EditLog, MjcfError};
use crate::sim::{JointKind, Model};

const POSE_ATTRS: [&str; 6] = ["pos", "quat", "euler", "axisangle", "xyaxes", "zaxis"];

/// What a fuse removed, for the steps that follow (length-range re-measurement).
#[derive(Debug, Clone, Default)]
pub struct Fused {
    /// Joints of the fused members, now gone.
    pub removed_joints: BTreeSet<String>,
    /// The fused body's name.
    pub body: String,
}

/// Name of the nearest body enclosing the body `name` (`"world"` at the top).
fn parent_body(el: &Element, name: &str, enclosing: &str) -> Option<String> {
    for c in &el.children {
        let here = if c.name == "body" {
            if c.attr("name") == Some(name) {
                return Some(enclosing.to_owned());
            }
            c.attr("name").unwrap_or("")
        } else {
            enclosing
        };
        if let Some(p) = parent_body(c, name, here) {
            return Some(p);
        }
    }
    None
}

/// Replaces the body `name` below `el` by a frame with its pose and non-joint children.
fn body_to_frame(el: &mut Element, name: &str) -> bool {
    for c in el.children.iter_mut() {
        if c.name == "body" && c.attr("name") == Some(name) {
            let mut frame = element("frame", &[]);
            for key in POSE_ATTRS.iter().chain(&["childclass"]) {
                if let Some(v) = c.attr(key) {
                    set_attr(&mut frame, key, v);
                }
            }
            frame.children = std::mem::take(&mut c.children)
                .into_iter()
                .filter(|k| !matches!(k.name.as_str(), "joint" | "freejoint" | "inertial"))
                .collect();
            *c = frame;
            return true;
        }
        if body_to_frame(c, name) {
            return true;
        }
    }
    false
}

/// Fuses `chain` (each body the child of the one before) into `chain[0]`, renamed to `name`
/// when given. With `widen_coupled_ranges`, each joint of the root that drove a removed member
/// joint linearly (`q_member = c q_root`) has its range multiplied by 1 + sum(c), so the fused
/// joint still covers the chain's whole range of motion.
pub fn fuse(
    doc: &mut Document,
    chain: &[String],
    name: Option<&str>,
    widen_coupled_ranges: bool,
    log: &mut EditLog,
) -> Result<Fused, MjcfError> {
    if chain.len() < 2 {
        return Err(MjcfError::Invalid(format!(
            "{}: fuse needs at least two bodies",
            doc.label
        )));
    }
    for b in chain {
        if doc.body(b).is_none() {
            return Err(MjcfError::NoSuch {
                model: doc.label.clone(),
                kind: "body",
                name: b.clone(),
            });
        }
    }
    for pair in chain.windows(2) {
        // Worldbody sections are not bodies, so a top-level body's parent reads as "world".
        let parent = parent_body(&doc.root, &pair[1], "world").unwrap_or_default();
        if parent != pair[0] {
            return Err(MjcfError::Invalid(format!(
                "{}: cannot fuse: body `{}` is a child of `{parent}`, not of `{}`; the bodies must form a chain",
                doc.label, pair[1], pair[0]
            )));
        }
    }
    if doc
        .root
        .children
        .iter()
        .any(|c| c.name == "compiler" && c.attr("inertiafromgeom") == Some("true"))
    {
        return Err(MjcfError::Invalid(format!(
            "{}: cannot fuse with inertiafromgeom=\"true\": the fused inertial would be ignored",
            doc.label
        )));
    }

    // Mass properties of the members in the root's frame, from MuJoCo's compiled values.
    let model = doc.compile()?;
    let ids: Vec<usize> = chain
        .iter()
        .map(|b| model.body_id(b))
        .collect::<Result<_, _>>()?;
    let mut poses = vec![Pose::identity()];
    for &id in &ids[1..] {
        let f = model.body_frame(id);
        let parent = poses.last().expect("root pose");
        poses.push(parent.compose(&Pose::new(f.pos, f.quat)));
    }
    let parts: Vec<MassProperties> = ids
        .iter()
        .zip(&poses)
        .map(|(&id, pose)| {
            let f = model.body_frame(id);
            MassProperties::of_body(f.mass, f.ipos, f.iquat, f.inertia, pose)
        })
        .collect();
    let combined = MassProperties::combine(&parts);

    // Joints of the members go; couplings they leave behind must not dangle.
    let mut removed = BTreeSet::new();
    for b in &chain[1..] {
        for j in doc.body(b).expect("checked").children.iter() {
            if j.name == "freejoint" || j.attr("type") == Some("free") {
                return Err(MjcfError::Invalid(format!(
                    "{}: cannot fuse `{b}`: it has a free joint",
                    doc.label
                )));
            }
            if j.name == "joint" {
                removed.insert(j.attr("name").unwrap_or_default().to_owned());
            }
        }
    }
    check_dependents(doc, &removed)?;
    let root_joints: BTreeSet<String> = doc
        .body(&chain[0])
        .expect("checked")
        .children
        .iter()
        .filter(|j| j.name == "joint")
        .filter_map(|j| j.attr("name").map(str::to_owned))
        .collect();
    let mut widen: BTreeMap<String, f64> = BTreeMap::new();
    if widen_coupled_ranges {
        for eq in section(doc, "equality")
            .flat_map(|s| s.children.iter())
            .filter(|e| e.name == "joint")
        {
            let (Some(dep), Some(drv)) = (eq.attr("joint1"), eq.attr("joint2")) else {
                continue;
            };
            let c = attr_numbers(eq, "polycoef").unwrap_or_default();
            let linear =
                c.len() >= 2 && c[0].abs() < 1e-9 && c[2..].iter().all(|x| x.abs() < 1e-12);
            if removed.contains(dep) && root_joints.contains(drv) && linear {
                *widen.entry(drv.to_owned()).or_insert(1.0) += c[1];
            }
        }
    }

    for b in chain[1..].iter().rev() {
        body_to_frame(&mut doc.root, b);
    }
    let new_name = name.unwrap_or(&chain[0]).to_owned();
    let others: BTreeSet<String> = doc.names("body");
    if new_name != chain[0] && others.contains(&new_name) && !chain.contains(&new_name) {
        return Err(MjcfError::Invalid(format!(
            "{}: cannot name the fused body `{new_name}`: a body has that name",
            doc.label
        )));
    }
    let root = doc.body_mut(&chain[0]).expect("checked");
    root.children.retain(|c| c.name != "inertial");
    root.children.insert(
        0,
        element(
            "inertial",
            &[
                ("pos", format_numbers(combined.com.as_slice())),
                ("mass", format_numbers(&[combined.mass])),
                ("fullinertia", format_numbers(&combined.fullinertia())),
            ],
        ),
    );
    set_attr(root, "name", &new_name);
    for (j, factor) in &widen {
        if let Some(joint) = root
            .children
            .iter_mut()
            .find(|c| c.name == "joint" && c.attr("name") == Some(j))
            && let Some(r) = attr_numbers(joint, "range")
            && r.len() == 2
        {
            set_attr(
                joint,
                "range",
                &format_numbers(&[r[0] * factor, r[1] * factor]),
            );
            log.note(format!(
                "range of `{j}` x {factor:.4} (the removed joints it drove)"
            ));
        }
    }
    // A kept joint of the root's direct children, coupled to a widened joint (q = c q_root),
    // rotated (1 + c) q_root relative to the root's parent; the widened driver now turns the
    // root w times as far, so c becomes (1 + c) / w - 1 and the child keeps its motion.
    let child_joints: BTreeSet<String> = root
        .children
        .iter()
        .filter(|c| c.name == "body")
        .flat_map(|b| b.children.iter().filter(|j| j.name == "joint"))
        .filter_map(|j| j.attr("name").map(str::to_owned))
        .collect();
    for s in doc
        .root
        .children
        .iter_mut()
        .filter(|s| s.name == "equality")
    {
        for eq in s.children.iter_mut().filter(|e| e.name == "joint") {
            let (Some(dep), Some(drv)) = (eq.attr("joint1"), eq.attr("joint2")) else {
                continue;
            };
            let (Some(w), true) = (widen.get(drv), child_joints.contains(dep)) else {
                continue;
            };
            let Some(mut c) = attr_numbers(eq, "polycoef").filter(|c| c.len() >= 2) else {
                continue;
            };
            if c[0].abs() < 1e-9 && c[2..].iter().all(|x| x.abs() < 1e-12) {
                let dep = dep.to_owned();
                c[1] = (1.0 + c[1]) / w - 1.0;
                set_attr(eq, "polycoef", &format_numbers(&c));
                log.note(format!(
                    "coupling of `{dep}` rescaled to {:.4} so its body keeps its motion",
                    c[1]
                ));
            }
        }
    }
    // Everything that named a member body now names the fused body.
    let members: BTreeSet<&str> = chain.iter().map(String::as_str).collect();
    for sec in ["equality", "contact", "sensor", "actuator"] {
        for s in doc.root.children.iter_mut().filter(|s| s.name == sec) {
            visit_mut(s, &mut |e| {
                for (k, v) in e.attrs.iter_mut() {
                    if matches!(k.as_str(), "body" | "body1" | "body2")
                        && members.contains(v.as_str())
                    {
                        *v = new_name.clone();
                    }
                }
            });
            s.children
                .retain(|e| !(e.name == "exclude" && e.attr("body1") == e.attr("body2")));
        }
    }
    log.note(format!(
        "fused {} bodies into `{new_name}` ({:.3} kg); removed {} joints",
        chain.len(),
        combined.mass,
        removed.len()
    ));
    drop_keyframes(doc, log);
    prune(doc, log);
    Ok(Fused {
        removed_joints: removed,
        body: new_name,
    })
}

/// Planar-model settings: the root's free joint becomes two slides and a hinge.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Planar {
    /// Body that carries the free joint.
    pub root: String,
    /// Names of the forward slide, the vertical slide and the hinge.
    pub joints: [String; 3],
    /// World axes (at the reference pose): forward, up, and the hinge's lateral axis.
    pub forward: [f64; 3],
    pub up: [f64; 3],
    pub lateral: [f64; 3],
    /// Out-of-plane joints to remove (names or patterns).
    #[serde(default)]
    pub remove_joints: Vec<String>,
    /// Turn every remaining hinge about the lateral axis and move every remaining slide in the
    /// plane (its axis projected onto it), so that every body stays in its plane.
    #[serde(default)]
    pub sagittal_axes: bool,
}

/// Makes the model planar: the free joint of `p.root` is replaced by slides along the
/// forward and up axes and a hinge about the lateral axis, then the out-of-plane joints go.
pub fn make_planar(doc: &mut Document, p: &Planar, log: &mut EditLog) -> Result<(), MjcfError> {
    let model = doc.compile()?;
    let b = model.body_id(&p.root)?;
    let mut data = model.make_data();
    data.set_kinematics(model.qpos0(), &vec![0.0; model.nv()])?;
    let to_local = super::spatial::quat(data.body_quat(b)).inverse();
    let local = |v: [f64; 3]| {
        let v = to_local * Vector3::from(v).normalize();
        format_numbers(&[v.x, v.y, v.z])
    };
    let label = doc.label.clone();
    let root = doc.body_mut(&p.root).expect("compiled");
    let Some(i) = root.children.iter().position(|c| {
        c.name == "freejoint" || (c.name == "joint" && c.attr("type") == Some("free"))
    }) else {
        return Err(MjcfError::Invalid(format!(
            "{label}: body `{}` has no free joint to make planar",
            p.root
        )));
    };
    let joint = |name: &str, kind: &str, axis: String| {
        element(
            "joint",
            &[
                ("name", name.to_owned()),
                ("type", kind.to_owned()),
                ("axis", axis),
                ("pos", "0 0 0".into()),
                ("limited", "false".into()),
                ("ref", "0".into()),
                ("damping", "0".into()),
                ("stiffness", "0".into()),
                ("armature", "0".into()),
            ],
        )
    };
    root.children.splice(
        i..=i,
        [
            joint(&p.joints[0], "slide", local(p.forward)),
            joint(&p.joints[1], "slide", local(p.up)),
            joint(&p.joints[2], "hinge", local(p.lateral)),
        ],
    );
    log.note(format!(
        "free joint of `{}` -> slides `{}`, `{}` and hinge `{}`",
        p.root, p.joints[0], p.joints[1], p.joints[2]
    ));
    drop_keyframes(doc, log);
    if !p.remove_joints.is_empty() {
        remove_joints(doc, &p.remove_joints, log)?;
    }
    if p.sagittal_axes {
        sagittal_axes(doc, p.lateral, log)?;
    }
    Ok(())
}

/// Every hinge turned about +-`lateral` (the sign that keeps its sense) and every slide's axis
/// projected onto the plane normal to `lateral`, each at the reference pose; logs the turn per
/// joint, and per muscle the hinge moment arms that change by more than 0.5 mm.
fn sagittal_axes(
    doc: &mut Document,
    lateral: [f64; 3],
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let before = doc.compile()?;
    let mut data = before.make_data();
    data.set_kinematics(before.qpos0(), &vec![0.0; before.nv()])?;
    let n = Vector3::from(lateral).normalize();
    let mut turned = Vec::new();
    for (j, info) in before.index().joints.iter().enumerate() {
        let w = Vector3::from(data.joint_axis(j));
        let new = match info.kind {
            JointKind::Hinge => n * w.dot(&n).signum(),
            JointKind::Slide => (w - n * w.dot(&n)).normalize(),
            _ => continue,
        };
        let angle = w.angle(&new).to_degrees();
        if angle < 1e-9 {
            continue;
        }
        let to_local = super::spatial::quat(data.body_quat(info.body)).inverse();
        let local = to_local * new;
        let name = info.name.clone();
        let el = doc
            .worldbodies_mut()
            .find_map(|w| {
                super::doc::find_mut(w, &|e| e.name == "joint" && e.attr("name") == Some(&name))
            })
            .expect("a compiled joint is in the document");
        set_attr(el, "axis", &format_numbers(&[local.x, local.y, local.z]));
        turned.push(format!("{name} {angle:.2}"));
    }
    log.note(format!(
        "axes made sagittal (joint, degrees turned): {}",
        turned.join(", ")
    ));
    let after = doc.compile()?;
    for line in moment_arm_changes(&before, &after)? {
        log.note(line);
    }
    Ok(())
}

/// Per muscle, the hinge moment arms at the reference pose that differ by more than 0.5 mm
/// between two models with the same joints and muscles.
fn moment_arm_changes(before: &Model, after: &Model) -> Result<Vec<String>, MjcfError> {
    let arms = |m: &Model| -> Result<DMatrix<f64>, MjcfError> {
        let mut d = m.make_data();
        d.set_kinematics(m.qpos0(), &vec![0.0; m.nv()])?;
        let mut out = DMatrix::zeros(0, 0);
        d.moment_arms(&mut out);
        Ok(out)
    };
    let (a, b) = (arms(before)?, arms(after)?);
    let index = before.index();
    let mut lines = Vec::new();
    for &act in &index.muscles() {
        let changes: Vec<String> = index
            .joints
            .iter()
            .filter(|j| j.kind == JointKind::Hinge)
            .filter_map(|j| {
                let (x, y) = (a[(act, j.dof_adr)], b[(act, j.dof_adr)]);
                ((x - y).abs() > 5e-4)
                    .then(|| format!("{} {:.1} -> {:.1} mm", j.name, 1e3 * x, 1e3 * y))
            })
            .collect();
        if !changes.is_empty() {
            lines.push(format!(
                "moment arm {}: {}",
                index.actuators[act].name,
                changes.join(", ")
            ));
        }
    }
    Ok(lines)
}
