//! Name-to-index maps of a compiled model, read once at load time.

use std::collections::HashMap;

use mujoco_rs::mujoco_c::{_mjtObjBase as mjtObj, mjtBias, mjtDyn, mjtGain, mjtJoint, mjtTrn};
use mujoco_rs::prelude::MjModel;

/// Kind of a MuJoCo joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    Free,
    Ball,
    Slide,
    Hinge,
}

impl JointKind {
    /// Number of qpos entries.
    pub fn nq(self) -> usize {
        match self {
            JointKind::Free => 7,
            JointKind::Ball => 4,
            JointKind::Slide | JointKind::Hinge => 1,
        }
    }
    /// Number of degrees of freedom (qvel entries).
    pub fn nv(self) -> usize {
        match self {
            JointKind::Free => 6,
            JointKind::Ball => 3,
            JointKind::Slide | JointKind::Hinge => 1,
        }
    }
}

/// A joint and where its coordinates live.
#[derive(Debug, Clone, serde::Serialize)]
pub struct JointInfo {
    pub name: String,
    pub kind: JointKind,
    pub qpos_adr: usize,
    pub dof_adr: usize,
    pub body: usize,
    /// Limits in rad (hinge, ball) or m (slide); `None` when unlimited.
    pub range: Option<[f64; 2]>,
    /// The MJCF `range` even when the joint is not limited (a converted OpenSim coordinate
    /// keeps its range there when `clamped` is false); [0, 0] when none is given.
    pub nominal_range: [f64; 2],
}

/// An actuator; muscles are MuJoCo actuators with muscle dynamics, gain and bias on a tendon.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ActuatorInfo {
    pub name: String,
    pub is_muscle: bool,
    /// The tendon it pulls on, for tendon transmissions.
    pub tendon: Option<usize>,
    /// Index of its row in `actuator_length`, `actuator_force` and the moment matrix.
    pub output: usize,
    /// Index of its activation state in `act`, when it has one.
    pub act: Option<usize>,
}

/// A tendon (spatial or fixed).
#[derive(Debug, Clone, serde::Serialize)]
pub struct TendonInfo {
    pub name: String,
}

/// A site.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SiteInfo {
    pub name: String,
    pub body: usize,
}

/// A body.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BodyInfo {
    pub name: String,
    pub parent: usize,
    pub mass: f64,
}

/// Name-to-index maps for the objects the stages address by name.
#[derive(Debug, Clone, Default)]
pub struct Index {
    pub joints: Vec<JointInfo>,
    pub actuators: Vec<ActuatorInfo>,
    pub tendons: Vec<TendonInfo>,
    pub sites: Vec<SiteInfo>,
    pub bodies: Vec<BodyInfo>,
    joint_ids: HashMap<String, usize>,
    actuator_ids: HashMap<String, usize>,
    tendon_ids: HashMap<String, usize>,
    site_ids: HashMap<String, usize>,
    body_ids: HashMap<String, usize>,
}

fn name_of(m: &MjModel, obj: mjtObj, id: usize) -> String {
    m.id_to_name(obj, id)
        .map(str::to_owned)
        .unwrap_or_else(|| format!("#{id}"))
}

fn ids<T>(items: &[T], name: impl Fn(&T) -> &str) -> HashMap<String, usize> {
    items
        .iter()
        .enumerate()
        .map(|(i, it)| (name(it).to_owned(), i))
        .collect()
}

impl Index {
    pub(crate) fn build(m: &MjModel) -> Index {
        let f = m.ffi();
        let joints: Vec<JointInfo> = (0..f.njnt as usize)
            .map(|j| {
                let kind = match m.jnt_type()[j] {
                    mjtJoint::mjJNT_FREE => JointKind::Free,
                    mjtJoint::mjJNT_BALL => JointKind::Ball,
                    mjtJoint::mjJNT_SLIDE => JointKind::Slide,
                    mjtJoint::mjJNT_HINGE => JointKind::Hinge,
                };
                JointInfo {
                    name: name_of(m, mjtObj::mjOBJ_JOINT, j),
                    kind,
                    qpos_adr: m.jnt_qposadr()[j] as usize,
                    dof_adr: m.jnt_dofadr()[j] as usize,
                    body: m.jnt_bodyid()[j] as usize,
                    range: m.jnt_limited()[j].then(|| m.jnt_range()[j]),
                    nominal_range: m.jnt_range()[j],
                }
            })
            .collect();
        let actuators: Vec<ActuatorInfo> = (0..f.nu as usize)
            .map(|a| {
                let is_muscle = m.actuator_dyntype()[a] == mjtDyn::mjDYN_MUSCLE
                    && m.actuator_gaintype()[a] == mjtGain::mjGAIN_MUSCLE
                    && m.actuator_biastype()[a] == mjtBias::mjBIAS_MUSCLE;
                let tendon = (m.actuator_trntype()[a] == mjtTrn::mjTRN_TENDON)
                    .then(|| m.actuator_trnid()[a][0] as usize);
                ActuatorInfo {
                    name: name_of(m, mjtObj::mjOBJ_ACTUATOR, a),
                    is_muscle,
                    tendon,
                    output: m.actuator_outadr()[a] as usize,
                    act: (m.actuator_actnum()[a] > 0).then(|| m.actuator_actadr()[a] as usize),
                }
            })
            .collect();
        let tendons: Vec<TendonInfo> = (0..f.ntendon as usize)
            .map(|t| TendonInfo {
                name: name_of(m, mjtObj::mjOBJ_TENDON, t),
            })
            .collect();
        let sites: Vec<SiteInfo> = (0..f.nsite as usize)
            .map(|s| SiteInfo {
                name: name_of(m, mjtObj::mjOBJ_SITE, s),
                body: m.site_bodyid()[s] as usize,
            })
            .collect();
        let bodies: Vec<BodyInfo> = (0..f.nbody as usize)
            .map(|b| BodyInfo {
                name: name_of(m, mjtObj::mjOBJ_BODY, b),
                parent: m.body_parentid()[b] as usize,
                mass: m.body_mass()[b],
            })
            .collect();
        Index {
            joint_ids: ids(&joints, |j| &j.name),
            actuator_ids: ids(&actuators, |a| &a.name),
            tendon_ids: ids(&tendons, |t| &t.name),
            site_ids: ids(&sites, |s| &s.name),
            body_ids: ids(&bodies, |b| &b.name),
            joints,
            actuators,
            tendons,
            sites,
            bodies,
        }
    }

    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joint_ids.get(name).copied()
    }
    pub fn actuator(&self, name: &str) -> Option<usize> {
        self.actuator_ids.get(name).copied()
    }
    pub fn tendon(&self, name: &str) -> Option<usize> {
        self.tendon_ids.get(name).copied()
    }
    pub fn site(&self, name: &str) -> Option<usize> {
        self.site_ids.get(name).copied()
    }
    pub fn body(&self, name: &str) -> Option<usize> {
        self.body_ids.get(name).copied()
    }
    /// Indices of the actuators that are muscles, in model order.
    pub fn muscles(&self) -> Vec<usize> {
        (0..self.actuators.len())
            .filter(|&a| self.actuators[a].is_muscle)
            .collect()
    }
}
