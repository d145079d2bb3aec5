//! Compiled geometry and couplings that model editing needs: body frames and mass properties,
//! the bodies a tendon path touches, and MuJoCo's joint-equality polynomials.

use mujoco_rs::mujoco_c::{mjtEq, mjtWrap};

use super::Model;

/// A body's frame relative to its parent and its mass properties, as MuJoCo compiled them
/// (`body_pos`, `body_quat`, `body_mass`, `body_ipos`, `body_iquat`, `body_inertia`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyFrame {
    pub parent: usize,
    /// m, in the parent's frame.
    pub pos: [f64; 3],
    /// w, x, y, z, relative to the parent.
    pub quat: [f64; 4],
    /// kg
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub ipos: [f64; 3],
    /// Principal axes of inertia relative to the body frame.
    pub iquat: [f64; 4],
    /// Principal moments of inertia about the centre of mass (kg m^2).
    pub inertia: [f64; 3],
}

/// An active joint equality: `q1 - q1_0 = sum_k polycoef[k] (q2 - q2_0)^k`, or
/// `q1 - q1_0 = polycoef[0]` when there is no driver (MuJoCo's `mjEQ_JOINT`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCoupling {
    pub dependent: usize,
    pub driver: Option<usize>,
    pub polycoef: [f64; 5],
}

impl Model {
    /// Frame and mass properties of body `b`.
    pub fn body_frame(&self, b: usize) -> BodyFrame {
        let m = &**self.raw();
        BodyFrame {
            parent: m.body_parentid()[b] as usize,
            pos: m.body_pos()[b],
            quat: m.body_quat()[b],
            mass: m.body_mass()[b],
            ipos: m.body_ipos()[b],
            iquat: m.body_iquat()[b],
            inertia: m.body_inertia()[b],
        }
    }

    /// Bodies that carry the sites and wrapping geoms of tendon `t`'s path, in path order
    /// (pulleys and fixed-tendon joints are skipped; a joint's body is reported for fixed tendons).
    pub fn tendon_path_bodies(&self, t: usize) -> Vec<usize> {
        let m = &**self.raw();
        let (adr, num) = (m.tendon_adr()[t] as usize, m.tendon_num()[t] as usize);
        (adr..adr + num)
            .filter_map(|w| {
                let id = m.wrap_objid()[w];
                match m.wrap_type()[w] {
                    mjtWrap::mjWRAP_SITE => Some(m.site_bodyid()[id as usize] as usize),
                    mjtWrap::mjWRAP_SPHERE | mjtWrap::mjWRAP_CYLINDER => {
                        Some(m.geom_bodyid()[id as usize] as usize)
                    }
                    mjtWrap::mjWRAP_JOINT => Some(m.jnt_bodyid()[id as usize] as usize),
                    _ => None,
                }
            })
            .collect()
    }

    /// Joints of body `b`, in order.
    pub fn body_joints(&self, b: usize) -> std::ops::Range<usize> {
        let m = &**self.raw();
        let (adr, num) = (m.body_jntadr()[b], m.body_jntnum()[b]);
        if adr < 0 {
            0..0
        } else {
            adr as usize..(adr + num) as usize
        }
    }

    /// Joints crossed between bodies `a` and `b` in the kinematic tree (the joints of every
    /// body on the path up to, but excluding, their common ancestor).
    pub fn joints_between(&self, a: usize, b: usize) -> Vec<usize> {
        let ancestors = |mut x: usize| {
            let mut v = vec![x];
            while x != 0 {
                x = self.body_frame(x).parent;
                v.push(x);
            }
            v
        };
        let (pa, pb) = (ancestors(a), ancestors(b));
        let common = *pa.iter().find(|x| pb.contains(x)).expect("world is common");
        let below = |path: &[usize]| {
            path.iter()
                .take_while(|&&x| x != common)
                .copied()
                .collect::<Vec<_>>()
        };
        below(&pa)
            .into_iter()
            .chain(below(&pb))
            .flat_map(|x| self.body_joints(x))
            .collect()
    }

    /// Active joint-equality couplings, in model order.
    pub fn joint_couplings(&self) -> Vec<JointCoupling> {
        let m = &**self.raw();
        (0..m.ffi().neq as usize)
            .filter(|&e| m.eq_type()[e] == mjtEq::mjEQ_JOINT && m.eq_active0()[e])
            .map(|e| {
                let mut polycoef = [0.0; 5];
                polycoef.copy_from_slice(&m.eq_data()[e][..5]);
                let driver = m.eq_obj2id()[e];
                JointCoupling {
                    dependent: m.eq_obj1id()[e] as usize,
                    driver: (driver >= 0).then_some(driver as usize),
                    polycoef,
                }
            })
            .collect()
    }

    /// Sets every coupled (dependent) hinge or slide joint in `qpos` from its driver, so that
    /// the active joint equalities hold exactly. Couplings are applied in model order.
    pub fn apply_couplings(&self, qpos: &mut [f64]) {
        let q0 = self.qpos0();
        let joints = &self.index().joints;
        for c in self.joint_couplings() {
            let dep = joints[c.dependent].qpos_adr;
            let x = c
                .driver
                .map(|d| qpos[joints[d].qpos_adr] - q0[joints[d].qpos_adr])
                .unwrap_or(0.0);
            let value = c.polycoef.iter().rev().fold(0.0, |acc, a| acc * x + a);
            qpos[dep] = q0[dep] + value;
        }
    }
}
