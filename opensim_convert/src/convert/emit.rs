//! Writing the body tree: bodies with their inertia and joints, sites, wrap and contact
//! geoms, and the small bodies that carry moving path points and function-only coordinates.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::frame::{self, Transform, Vec3};
use super::kinematics::{self, Drive, MjJoint};
use super::model::{Coordinate, OsimModel};

/// Mass and inertia given to bodies that move but have none (MuJoCo requires some).
pub(super) const TINY_MASS: f64 = 1e-3;
pub(super) const TINY_INERTIA: f64 = 1e-7;

/// Armature of a twin joint (kg or kg m^2): a twin moves along, or about, the same axis as the
/// joint it completes, so their degrees of freedom are collinear and the mass matrix would be
/// singular. A twin can carry a large motion that its joint's quartic cancels (up to 0.14 m on
/// gait10dof18musc's knee, see `polyfit`): on it this inertia adds under 1e-5 kg m^2 to the
/// knee's.
pub(super) const TWIN_ARMATURE: f64 = 1e-6;

/// A moving path point's body: name, constant part of its position, slides (axis index,
/// joint name, value at the default pose).
pub(super) type Mover = (String, Vec3, Vec<(usize, String, f64)>);

#[derive(Default)]
pub(super) struct BodyExtras {
    pub(super) sites: Vec<(String, Vec3)>,
    pub(super) geoms: Vec<String>,
    pub(super) movers: Vec<Mover>,
    /// Coordinates without an axis of their own: (name, range if clamped, default).
    pub(super) coordinates: Vec<(String, Option<[f64; 2]>, f64)>,
}

pub(super) fn num(x: f64) -> String {
    if x == 0.0 { "0".into() } else { format!("{x}") }
}
pub(super) fn nums(v: &[f64]) -> String {
    v.iter().map(|&x| num(x)).collect::<Vec<_>>().join(" ")
}
pub(super) fn pose_attrs(x: &Transform) -> String {
    let mut s = format!(" pos=\"{}\"", nums(&x.pos));
    let q = frame::quat(&x.rot);
    if (q[0] - 1.0).abs() > 1e-15 {
        let _ = write!(s, " quat=\"{}\"", nums(&q));
    }
    s
}

/// Y-up (OpenSim) to Z-up (MuJoCo): +90 degrees about X.
pub(super) fn y_up_to_z_up() -> Transform {
    Transform {
        rot: frame::axis_angle([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2),
        pos: [0.0; 3],
    }
}

/// Foot spheres for models without contact geometry: Falisse et al. (2019)'s six per foot,
/// in the calcn and toes frames of the gait2392 family (z mirrored on the left).
pub(super) fn default_feet(
    model: &OsimModel,
    geoms: &mut BTreeMap<String, Vec<String>>,
) -> Vec<String> {
    const CALCN: [Vec3; 4] = [
        [0.0019, -0.01, -0.0038],
        [0.148, -0.01, -0.028],
        [0.133, -0.01, 0.051],
        [0.066, -0.01, 0.026],
    ];
    const TOES: [Vec3; 2] = [[0.06, -0.01, -0.0184], [0.045, -0.01, 0.0397]];
    let mut added = Vec::new();
    for b in &model.bodies {
        let spots: &[Vec3] = if b.name.starts_with("calcn") {
            &CALCN
        } else if b.name.starts_with("toes") {
            &TOES
        } else {
            continue;
        };
        let mirror = if b.name.ends_with("_l") { -1.0 } else { 1.0 };
        for (k, p) in spots.iter().enumerate() {
            geoms.entry(b.name.clone()).or_default().push(format!(
                "<geom name=\"{}_contact{}\" type=\"sphere\" size=\"0.032\" pos=\"{}\" rgba=\".2 .8 .2 .5\"/>",
                b.name,
                k + 1,
                nums(&[p[0], p[1], mirror * p[2]])
            ));
        }
        added.push(b.name.clone());
    }
    added
}

pub(super) struct Emit<'a> {
    pub(super) model: &'a OsimModel,
    pub(super) mj: &'a [Vec<MjJoint>],
    /// Per fitted joint with a degree-8 composite: its twins (name, default value).
    pub(super) twins: &'a BTreeMap<String, Vec<(String, f64)>>,
    pub(super) extras: &'a BTreeMap<String, BodyExtras>,
    pub(super) contact_geoms: &'a BTreeMap<String, Vec<String>>,
    pub(super) coords: &'a BTreeMap<&'a str, &'a Coordinate>,
    pub(super) q0: &'a BTreeMap<String, f64>,
    pub(super) notes: std::cell::RefCell<Vec<String>>,
}

impl Emit<'_> {
    pub(super) fn body(
        &self,
        joint: usize,
        depth: usize,
        out: &mut String,
        qpos: &mut Vec<(String, f64)>,
        top: bool,
    ) {
        let j = &self.model.joints[joint];
        let pad = "  ".repeat(depth);
        let mut x = j.parent_frame.then(&j.child_frame.inverse());
        if top {
            x = y_up_to_z_up().then(&x);
        }
        let _ = writeln!(out, "{pad}<body name=\"{}\"{}>", j.child, pose_attrs(&x));
        let b = self
            .model
            .bodies
            .iter()
            .find(|b| b.name == j.child)
            .expect("checked");
        let moving = !self.mj[joint].is_empty();
        let (mut mass, mut inertia) = (b.mass, b.inertia);
        if moving && (mass <= 0.0 || inertia[..3].iter().any(|&i| i <= 0.0)) {
            self.notes.borrow_mut().push(format!(
                "body `{}` has mass {} and inertia ({}); given {TINY_MASS} kg and {TINY_INERTIA} kg m^2 where zero (MuJoCo needs both on moving bodies)",
                b.name,
                b.mass,
                nums(&b.inertia[..3])
            ));
            if mass <= 0.0 {
                mass = TINY_MASS;
            }
            for i in &mut inertia[..3] {
                if *i <= 0.0 {
                    *i = TINY_INERTIA;
                }
            }
        }
        let [a, b2, c] = [inertia[0], inertia[1], inertia[2]];
        let diagonal = inertia[3..].iter().all(|&i| i == 0.0);
        if diagonal && (a + b2 < c || a + c < b2 || b2 + c < a) {
            // No rigid body has these principal moments (MuJoCo refuses them); OpenSim takes
            // them. MuJoCo's own remedy (`balanceinertia`), made visible: all three set to
            // their mean.
            let mean = (a + b2 + c) / 3.0;
            self.notes.borrow_mut().push(format!(
                "body `{}`: inertia ({}) breaks the triangle inequality (A + B >= C), which no \
                 rigid body can; set to their mean {} kg m^2, as MuJoCo's balanceinertia does",
                b.name,
                nums(&inertia[..3]),
                num(mean)
            ));
            inertia[..3].iter_mut().for_each(|i| *i = mean);
        }
        if mass > 0.0 {
            let _ = writeln!(
                out,
                "{pad}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>",
                nums(&b.com),
                num(mass),
                nums(&inertia)
            );
        }
        for m in &self.mj[joint] {
            let kind = if m.slide { "slide" } else { "hinge" };
            let mut attrs = format!(
                "name=\"{}\" type=\"{kind}\" pos=\"{}\" axis=\"{}\"",
                m.name,
                nums(&m.pos),
                nums(&m.axis)
            );
            if let Drive::Primary(c) = &m.drive {
                let c = self.coords[c.as_str()];
                // An unclamped coordinate keeps its range as information only.
                let _ = write!(attrs, " range=\"{}\"", nums(&c.range));
                if !c.clamped {
                    attrs.push_str(" limited=\"false\"");
                }
            }
            let _ = writeln!(out, "{pad}  <joint {attrs}/>");
            qpos.push((m.name.clone(), kinematics::drive_value(&m.drive, self.q0)));
            // Twins on the same axis and anchor, next to it, so that their values add.
            for (name, value) in self.twins.get(&m.name).into_iter().flatten() {
                let _ = writeln!(
                    out,
                    "{pad}  <joint name=\"{name}\" type=\"{kind}\" pos=\"{}\" axis=\"{}\" armature=\"{TWIN_ARMATURE}\"/>",
                    nums(&m.pos),
                    nums(&m.axis)
                );
                qpos.push((name.clone(), *value));
            }
        }
        self.body_contents(&j.child, depth + 1, out, qpos);
        for (i, c) in self.model.joints.iter().enumerate() {
            if c.parent == j.child {
                self.body(i, depth + 1, out, qpos, false);
            }
        }
        let _ = writeln!(out, "{pad}</body>");
    }

    /// Sites, wrap and contact geoms and moving-point bodies of a body.
    pub(super) fn body_contents(
        &self,
        body: &str,
        depth: usize,
        out: &mut String,
        qpos: &mut Vec<(String, f64)>,
    ) {
        let pad = "  ".repeat(depth);
        for g in self.contact_geoms.get(body).into_iter().flatten() {
            let _ = writeln!(out, "{pad}{g}");
        }
        let Some(e) = self.extras.get(body) else {
            return;
        };
        // The ground's own contents are in OpenSim's Y-up frame (its wrap and contact geoms
        // were turned when they were made).
        let up = (body == self.model.bodies[0].name).then(y_up_to_z_up);
        let place = |p: Vec3| up.map_or(p, |u| u.apply(p));
        for g in &e.geoms {
            let _ = writeln!(out, "{pad}{g}");
        }
        for (name, pos) in &e.sites {
            let _ = writeln!(
                out,
                "{pad}<site name=\"{name}\" pos=\"{}\"/>",
                nums(&place(*pos))
            );
        }
        for (name, range, default) in &e.coordinates {
            let _ = writeln!(out, "{pad}<body name=\"{name}_coordinate\">");
            let _ = writeln!(
                out,
                "{pad}  <inertial pos=\"0 0 0\" mass=\"{TINY_MASS}\" diaginertia=\"{TINY_INERTIA} {TINY_INERTIA} {TINY_INERTIA}\"/>"
            );
            let range = range
                .map(|r| format!(" range=\"{}\"", nums(&r)))
                .unwrap_or_default();
            let _ = writeln!(
                out,
                "{pad}  <joint name=\"{name}\" type=\"hinge\" axis=\"0 0 1\"{range}/>"
            );
            let _ = writeln!(out, "{pad}</body>");
            qpos.push((name.clone(), *default));
        }
        for (name, constant, slides) in &e.movers {
            let _ = writeln!(
                out,
                "{pad}<body name=\"{name}\" pos=\"{}\">",
                nums(&place(*constant))
            );
            let _ = writeln!(
                out,
                "{pad}  <inertial pos=\"0 0 0\" mass=\"{TINY_MASS}\" diaginertia=\"{TINY_INERTIA} {TINY_INERTIA} {TINY_INERTIA}\"/>"
            );
            for (axis, joint, value) in slides {
                let mut a = [0.0; 3];
                a[*axis] = 1.0;
                let a = up.map_or(a, |u| frame::mat_vec(&u.rot, a));
                let twin = self.twins.values().flatten().any(|(t, _)| t == joint);
                let armature = if twin {
                    format!(" armature=\"{TWIN_ARMATURE}\"")
                } else {
                    String::new()
                };
                let _ = writeln!(
                    out,
                    "{pad}  <joint name=\"{joint}\" type=\"slide\" axis=\"{}\"{armature}/>",
                    nums(&a)
                );
                qpos.push((joint.clone(), *value));
            }
            let _ = writeln!(out, "{pad}  <site name=\"{name}\"/>");
            let _ = writeln!(out, "{pad}</body>");
        }
    }
}
