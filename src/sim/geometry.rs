//! Compiled geometry and couplings that model editing needs: body frames and mass properties,
//! the bodies a tendon path touches, and MuJoCo's joint-equality polynomials.

use mujoco_rs::mujoco_c::{
    _mjtGeomBase as mjtGeom, mj_differentiatePos, mj_integratePos, mjtEq, mjtWrap,
};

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

/// A geom's primitive shape, for geometric queries (the lowest point of a foot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeomShape {
    Sphere {
        radius: f64,
    },
    /// Half-length along the local z axis.
    Capsule {
        radius: f64,
        half_length: f64,
    },
    Box {
        half: [f64; 3],
    },
    Ellipsoid {
        radii: [f64; 3],
    },
    Other,
}

/// The model arrays a MuscleMimic / LocoMuJoCo trajectory carries (`TrajectoryModel`).
#[derive(Debug, Clone)]
pub struct TrajectoryArrays {
    pub body_rootid: Vec<i32>,
    pub body_weldid: Vec<i32>,
    pub body_mocapid: Vec<i32>,
    pub body_pos: Vec<[f64; 3]>,
    pub body_quat: Vec<[f64; 4]>,
    pub body_ipos: Vec<[f64; 3]>,
    pub body_iquat: Vec<[f64; 4]>,
    pub site_bodyid: Vec<i32>,
    pub site_pos: Vec<[f64; 3]>,
    pub site_quat: Vec<[f64; 4]>,
}

impl Model {
    /// The arrays of [`TrajectoryArrays`], as MuJoCo compiled them.
    pub fn trajectory_arrays(&self) -> TrajectoryArrays {
        let m = &**self.raw();
        TrajectoryArrays {
            body_rootid: m.body_rootid().to_vec(),
            body_weldid: m.body_weldid().to_vec(),
            body_mocapid: m.body_mocapid().to_vec(),
            body_pos: m.body_pos().to_vec(),
            body_quat: m.body_quat().to_vec(),
            body_ipos: m.body_ipos().to_vec(),
            body_iquat: m.body_iquat().to_vec(),
            site_bodyid: m.site_bodyid().to_vec(),
            site_pos: m.site_pos().to_vec(),
            site_quat: m.site_quat().to_vec(),
        }
    }

    /// Geoms attached to body `b` with their shapes.
    pub fn body_geoms(&self, b: usize) -> Vec<(usize, GeomShape)> {
        let m = &**self.raw();
        let (adr, num) = (m.body_geomadr()[b], m.body_geomnum()[b]);
        if adr < 0 {
            return Vec::new();
        }
        (adr as usize..(adr + num) as usize)
            .map(|g| {
                let s = m.geom_size()[g];
                let shape = match m.geom_type()[g] {
                    mjtGeom::mjGEOM_SPHERE => GeomShape::Sphere { radius: s[0] },
                    mjtGeom::mjGEOM_CAPSULE => GeomShape::Capsule {
                        radius: s[0],
                        half_length: s[1],
                    },
                    mjtGeom::mjGEOM_BOX => GeomShape::Box { half: s },
                    mjtGeom::mjGEOM_ELLIPSOID => GeomShape::Ellipsoid { radii: s },
                    _ => GeomShape::Other,
                };
                (g, shape)
            })
            .collect()
    }

    /// Whether geom `g` collides with anything (nonzero contype or conaffinity).
    pub fn geom_collides(&self, g: usize) -> bool {
        let m = &**self.raw();
        m.geom_contype()[g] != 0 || m.geom_conaffinity()[g] != 0
    }

    /// `qpos <- qpos (+) qvel dt` on the configuration manifold (`mj_integratePos`).
    pub fn integrate_pos(&self, qpos: &mut [f64], qvel: &[f64], dt: f64) {
        assert!(
            qpos.len() == self.nq() && qvel.len() == self.nv(),
            "qpos nq, qvel nv"
        );
        // SAFETY: sizes checked; MuJoCo reads nv and writes nq values.
        unsafe { mj_integratePos(self.raw().ffi(), qpos.as_mut_ptr(), qvel.as_ptr(), dt) }
    }

    /// The velocity that takes `q1` to `q2` in `dt` (`mj_differentiatePos`), into `qvel`.
    pub fn differentiate_pos(&self, qvel: &mut [f64], dt: f64, q1: &[f64], q2: &[f64]) {
        assert!(q1.len() == self.nq() && q2.len() == self.nq() && qvel.len() == self.nv());
        // SAFETY: sizes checked.
        unsafe {
            mj_differentiatePos(
                self.raw().ffi(),
                qvel.as_mut_ptr(),
                dt,
                q1.as_ptr(),
                q2.as_ptr(),
            )
        }
    }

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

    /// Active joint-equality couplings, each after the coupling that moves its driver (a
    /// driver may itself be coupled: a converted OpenSim model's patella follows
    /// `knee_angle_r_beta`, which follows `knee_angle_r`); otherwise in model order.
    pub fn joint_couplings(&self) -> Vec<JointCoupling> {
        let m = &**self.raw();
        let mut pending: Vec<JointCoupling> = (0..m.ffi().neq as usize)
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
            .collect();
        let mut ordered = Vec::with_capacity(pending.len());
        while !pending.is_empty() {
            let waits = |c: &JointCoupling, rest: &[JointCoupling]| {
                c.driver
                    .is_some_and(|d| d != c.dependent && rest.iter().any(|o| o.dependent == d))
            };
            let ready = (0..pending.len())
                .find(|&i| !waits(&pending[i], &pending))
                // A cycle (MuJoCo accepts one; its solver then decides): keep model order.
                .unwrap_or(0);
            ordered.push(pending.remove(ready));
        }
        ordered
    }

    /// The independent DoFs (those no active joint equality fixes) and the map T (nv x ni)
    /// from their velocities to all DoFs at `qpos`: a dependent joint moves with its driver by
    /// the polynomial's slope, through chains of couplings. Generalised forces on the
    /// independent coordinates are T' f.
    pub fn coupling_map(&self, qpos: &[f64]) -> (Vec<usize>, nalgebra::DMatrix<f64>) {
        let joints = &self.index().joints;
        let q0 = self.qpos0();
        let couplings = self.joint_couplings();
        let mut dependent = vec![false; self.nv()];
        for c in &couplings {
            dependent[joints[c.dependent].dof_adr] = true;
        }
        let independent: Vec<usize> = (0..self.nv()).filter(|&d| !dependent[d]).collect();
        let mut t = nalgebra::DMatrix::zeros(self.nv(), independent.len());
        for (c, &d) in independent.iter().enumerate() {
            t[(d, c)] = 1.0;
        }
        // In dependency order, so a coupled driver's row is complete before it is used.
        for c in &couplings {
            let Some(drv) = c.driver else { continue };
            let (dof, adr) = (joints[drv].dof_adr, joints[drv].qpos_adr);
            let x = qpos[adr] - q0[adr];
            let p = c.polycoef;
            let slope = p[1] + x * (2.0 * p[2] + x * (3.0 * p[3] + x * 4.0 * p[4]));
            let row = t.row(dof) * slope;
            t.row_mut(joints[c.dependent].dof_adr).copy_from(&row);
        }
        (independent, t)
    }

    /// Sets every coupled (dependent) hinge or slide joint in `qpos` from its driver, so that
    /// the active joint equalities hold exactly, drivers before what they drive.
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
