//! Per-thread simulation state over a shared [`Model`].

use std::sync::Arc;

use mujoco_rs::mujoco_c::{
    mj_applyFT, mj_comPos, mj_comVel, mj_differentiatePos, mj_integratePos, mj_jac, mj_jacSite,
    mj_kinematics, mj_passive, mj_rne, mj_tendon, mj_transmission,
};
use mujoco_rs::prelude::{MjData, MjModel};
use nalgebra::DMatrix;
use rayon::prelude::*;

use super::{Model, SimError};

/// One `mjData`: the scratch space of one thread. Cheap to make, not shared.
pub struct Data {
    model: Model,
    raw: MjData<Arc<MjModel>>,
}

/// `out` as a zero matrix of the given shape, reusing its storage when the shape fits.
fn zeroed(out: &mut DMatrix<f64>, rows: usize, cols: usize) {
    if out.shape() != (rows, cols) {
        *out = DMatrix::zeros(rows, cols);
    } else {
        out.fill(0.0);
    }
}

fn check(model: &Model, what: &'static str, v: &[f64], expected: usize) -> Result<(), SimError> {
    if v.len() != expected {
        return Err(SimError::Length {
            model: model.label().to_owned(),
            what,
            expected,
            got: v.len(),
        });
    }
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(SimError::NonFinite {
            model: model.label().to_owned(),
            what,
            index,
        });
    }
    Ok(())
}

impl Data {
    pub(crate) fn new(model: Model) -> Data {
        let raw = MjData::new(model.raw().clone());
        Data { model, raw }
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Back to the model's default state (qpos0, zero velocity and activation, time 0).
    pub fn reset(&mut self) {
        self.raw.reset();
    }

    pub fn time(&self) -> f64 {
        self.raw.ffi().time
    }
    pub fn qpos(&self) -> &[f64] {
        self.raw.qpos()
    }
    pub fn qvel(&self) -> &[f64] {
        self.raw.qvel()
    }
    pub fn qacc(&self) -> &[f64] {
        self.raw.qacc()
    }
    /// Actuator activations (muscles: MuJoCo's `act`).
    pub fn act(&self) -> &[f64] {
        self.raw.act()
    }

    /// Sets qpos and qvel (length- and NaN-checked) without computing anything.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), SimError> {
        check(&self.model, "qpos", qpos, self.model.nq())?;
        check(&self.model, "qvel", qvel, self.model.nv())?;
        self.raw.qpos_mut().copy_from_slice(qpos);
        self.raw.qvel_mut().copy_from_slice(qvel);
        Ok(())
    }

    /// Sets the controls (muscle excitations), checked like [`Data::set_state`].
    pub fn set_ctrl(&mut self, ctrl: &[f64]) -> Result<(), SimError> {
        check(&self.model, "ctrl", ctrl, self.model.nu())?;
        self.raw.ctrl_mut().copy_from_slice(ctrl);
        Ok(())
    }

    /// Time derivatives of the activations, from the last forward pass.
    pub fn act_dot(&self) -> &[f64] {
        self.raw.act_dot()
    }

    /// Sets actuator activations (for muscles, the activation state).
    pub fn set_act(&mut self, act: &[f64]) -> Result<(), SimError> {
        check(&self.model, "act", act, self.raw.act().len())?;
        self.raw.act_mut().copy_from_slice(act);
        Ok(())
    }

    /// [`Data::set_pose`] and the tendons (`mj_tendon`): positions only, not the mass matrix. For sweeps of lengths through poses
    /// where the mass matrix may be singular (an Euler-angle chain at +-90 deg), which
    /// `mj_fwdPosition` would warn about though the lengths are fine.
    pub fn set_positions(&mut self, qpos: &[f64]) -> Result<(), SimError> {
        self.set_pose(qpos)?;
        self.raw.tendon_comp();
        Ok(())
    }

    /// Positions and velocities of everything from the current qpos/qvel
    /// (`mj_fwdPosition` then `mj_fwdVelocity`): kinematics, tendon and actuator lengths,
    /// moments, velocities.
    pub fn kinematics(&mut self) {
        self.raw.fwd_position();
        self.raw.fwd_velocity();
        self.actuator_velocities_if_disabled();
    }

    /// With actuation disabled (`Model::with_actuation_disabled`) `mj_fwdVelocity` leaves
    /// actuator_velocity at zero, though the lengths and moments are computed; the elastic
    /// pipelines need the MTU speeds, so they are formed here, moment times qvel, without
    /// allocating.
    fn actuator_velocities_if_disabled(&mut self) {
        let m = self.model.raw().ffi();
        if m.opt.disableflags & mujoco_rs::mujoco_c::mjtDisableBit::mjDSBL_ACTUATION as i32 == 0 {
            return;
        }
        let (nu, nv) = (m.nu as usize, m.nv as usize);
        // SAFETY: the data's own arrays, sized by its model: the moment matrix's sparsity
        // (nu rows; its values and columns at those rows' addresses), qvel (nv) and
        // actuator_velocity (nu), which is written while the others are only read.
        unsafe {
            let d = self.raw.ffi_mut() as *mut mujoco_rs::mujoco_c::mjData;
            let nnz = std::slice::from_raw_parts((*d).moment_rownnz, nu);
            let adr = std::slice::from_raw_parts((*d).moment_rowadr, nu);
            let qvel = std::slice::from_raw_parts((*d).qvel, nv);
            let out = std::slice::from_raw_parts_mut((*d).actuator_velocity, nu);
            for r in 0..nu {
                let start = adr[r] as usize;
                out[r] = (start..start + nnz[r] as usize)
                    .map(|k| {
                        *(*d).actuator_moment.add(k) * qvel[*(*d).moment_colind.add(k) as usize]
                    })
                    .sum();
            }
        }
    }

    /// Sets qpos (checked; qvel zeroed) and computes body, site and geom poses and what site
    /// Jacobians need (`mj_kinematics`, `mj_comPos`): no tendons, actuators or inertia, which
    /// are most of `mj_fwdPosition`'s cost on a 240-muscle model.
    pub fn set_pose(&mut self, qpos: &[f64]) -> Result<(), SimError> {
        check(&self.model, "qpos", qpos, self.model.nq())?;
        self.raw.qpos_mut().copy_from_slice(qpos);
        self.raw.qvel_mut().fill(0.0);
        self.raw.kinematics();
        self.raw.com_pos();
        Ok(())
    }

    /// [`Data::set_state`] then [`Data::kinematics`].
    pub fn set_kinematics(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), SimError> {
        self.set_state(qpos, qvel)?;
        self.kinematics();
        Ok(())
    }

    /// Musculotendon (actuator) lengths (m), one per actuator output.
    pub fn mtu_lengths(&self) -> &[f64] {
        self.raw.actuator_length()
    }
    /// Musculotendon lengthening velocities (m/s).
    pub fn mtu_velocities(&self) -> &[f64] {
        self.raw.actuator_velocity()
    }
    pub fn tendon_lengths(&self) -> &[f64] {
        self.raw.ten_length()
    }
    pub fn tendon_velocities(&self) -> &[f64] {
        self.raw.ten_velocity()
    }

    /// Each actuator's row of 3.17's sparse `actuator_moment` (rownnz/rowadr/colind): the
    /// actuator, the DoFs and the values.
    fn moment_rows(&self) -> impl Iterator<Item = (usize, &[i32], &[f64])> + '_ {
        let (nnz, adr, col) = (
            self.raw.moment_rownnz(),
            self.raw.moment_rowadr(),
            self.raw.moment_colind(),
        );
        let val = self.raw.actuator_moment();
        self.model
            .index()
            .actuators
            .iter()
            .enumerate()
            .map(move |(a, info)| {
                let start = adr[info.output] as usize;
                let end = start + nnz[info.output] as usize;
                (a, &col[start..end], &val[start..end])
            })
    }

    /// MuJoCo's transmission Jacobian dL/dq (nu x nv, dense), expanded from the sparse
    /// `actuator_moment`. `out` is resized when needed.
    pub fn length_jacobian(&self, out: &mut DMatrix<f64>) {
        zeroed(out, self.model.nu(), self.model.nv());
        for (a, cols, vals) in self.moment_rows() {
            for (&c, &v) in cols.iter().zip(vals) {
                out[(a, c as usize)] = v;
            }
        }
    }

    /// The length Jacobian times `t` (nv x k), dL/dq T (nu x k), from the sparse moments:
    /// the muscles' rows on a coupling map's independent coordinates.
    pub fn length_jacobian_times(&self, t: &DMatrix<f64>, out: &mut DMatrix<f64>) {
        let k = t.ncols();
        zeroed(out, self.model.nu(), k);
        // T's rows are mostly unit vectors: its non-zeros by row, once.
        let rows: Vec<Vec<(usize, f64)>> = (0..t.nrows())
            .map(|d| {
                (0..k)
                    .filter(|&c| t[(d, c)] != 0.0)
                    .map(|c| (c, t[(d, c)]))
                    .collect()
            })
            .collect();
        for (a, cols, vals) in self.moment_rows() {
            for (&dof, &v) in cols.iter().zip(vals) {
                for &(c, tv) in &rows[dof as usize] {
                    out[(a, c)] += v * tv;
                }
            }
        }
    }

    /// Moment arms r = -dL/dq (nu x nv), the biomechanics / OpenSim convention: a muscle
    /// tension F >= 0 gives the generalised force r*F.
    pub fn moment_arms(&self, out: &mut DMatrix<f64>) {
        self.length_jacobian(out);
        out.neg_mut();
    }

    /// World position of site `s` (m).
    pub fn site_pos(&self, s: usize) -> [f64; 3] {
        self.raw.site_xpos()[s]
    }
    /// World orientation of site `s`, row-major 3x3.
    pub fn site_mat(&self, s: usize) -> [f64; 9] {
        self.raw.site_xmat()[s]
    }
    /// World position of body `b`'s frame.
    pub fn body_pos(&self, b: usize) -> [f64; 3] {
        self.raw.xpos()[b]
    }
    /// World orientation of body `b`'s frame (w, x, y, z).
    pub fn body_quat(&self, b: usize) -> [f64; 4] {
        self.raw.xquat()[b]
    }
    /// The world point `x` in body `b`'s frame: R' (x - p), R = `xmat`.
    pub fn body_point(&self, b: usize, x: [f64; 3]) -> [f64; 3] {
        let (p, r) = (self.raw.xpos()[b], self.raw.xmat()[b]);
        let d = [x[0] - p[0], x[1] - p[1], x[2] - p[2]];
        [0, 1, 2].map(|c| (0..3).map(|i| r[3 * i + c] * d[i]).sum())
    }
    /// The point `local` of body `b`'s frame in the world: p + R local.
    pub fn world_point(&self, b: usize, local: [f64; 3]) -> [f64; 3] {
        let (p, r) = (self.raw.xpos()[b], self.raw.xmat()[b]);
        [0, 1, 2].map(|i| p[i] + (0..3).map(|c| r[3 * i + c] * local[c]).sum::<f64>())
    }
    /// World direction of joint `j`'s axis (`xaxis`; hinges and slides).
    pub fn joint_axis(&self, j: usize) -> [f64; 3] {
        self.raw.xaxis()[j]
    }
    /// Spatial velocity of body `b` at its subtree's centre of mass (`cvel`: rotation first).
    pub fn body_cvel(&self, b: usize) -> [f64; 6] {
        self.raw.cvel()[b]
    }
    /// Centre of mass of the subtree rooted at body `b` (body 0: the whole model).
    pub fn subtree_com(&self, b: usize) -> [f64; 3] {
        self.raw.subtree_com()[b]
    }

    /// Translational and rotational Jacobians of site `s` (each 3 x nv, row-major) into the
    /// given buffers; no allocation. Needs [`Data::kinematics`] first.
    pub fn site_jacobian(&self, s: usize, jacp: &mut [f64], jacr: &mut [f64]) {
        let nv = self.model.nv();
        assert!(s < self.model.nsite(), "site {s} out of range");
        assert!(
            jacp.len() == 3 * nv && jacr.len() == 3 * nv,
            "Jacobian buffers must be 3*nv"
        );
        // SAFETY: the model and data belong together, the site id is in range and both buffers
        // hold 3*nv values, which is what mj_jacSite writes.
        unsafe {
            mj_jacSite(
                self.model.raw().ffi(),
                self.raw.ffi(),
                jacp.as_mut_ptr(),
                jacr.as_mut_ptr(),
                s as i32,
            );
        }
    }

    /// Translational Jacobian (3 x nv, row-major) of the world point `point` moving with body
    /// `b` (`mj_jac`), into `jacp`. Needs [`Data::kinematics`] first.
    pub fn point_jacobian(&self, b: usize, point: [f64; 3], jacp: &mut [f64]) {
        assert!(b < self.model.nbody() && jacp.len() == 3 * self.model.nv());
        // SAFETY: ids and buffer sizes checked; jacr may be null for mj_jac.
        unsafe {
            mj_jac(
                self.model.raw().ffi(),
                self.raw.ffi(),
                jacp.as_mut_ptr(),
                std::ptr::null_mut(),
                &point,
                b as i32,
            );
        }
    }

    /// Adds to `qfrc` (nv) the generalised force of a world-frame `force` (N) acting at the
    /// world `point` moving with body `b`, and a world-frame `torque` (N m) on it: J_p' F +
    /// J_r' T (`mj_applyFT`). Needs [`Data::kinematics`] (or any stage after it) first.
    pub fn apply_wrench(
        &mut self,
        b: usize,
        point: [f64; 3],
        force: [f64; 3],
        torque: [f64; 3],
        qfrc: &mut [f64],
    ) {
        assert!(b < self.model.nbody() && qfrc.len() == self.model.nv());
        // SAFETY: body id and buffer size checked; mj_applyFT adds into nv values.
        unsafe {
            mj_applyFT(
                self.model.raw().ffi(),
                self.raw.ffi_mut(),
                &force,
                &torque,
                &point,
                b as i32,
                qfrc.as_mut_ptr(),
            );
        }
    }

    /// Inverse dynamics (`mj_inverse`): the generalised forces that produce `qacc` at
    /// (`qpos`, `qvel`), contact and constraint forces included. Returns `qfrc_inverse` (nv).
    pub fn inverse(
        &mut self,
        qpos: &[f64],
        qvel: &[f64],
        qacc: &[f64],
    ) -> Result<&[f64], SimError> {
        self.set_state(qpos, qvel)?;
        check(&self.model, "qacc", qacc, self.model.nv())?;
        self.raw.qacc_mut().copy_from_slice(qacc);
        self.raw.inverse();
        Ok(self.raw.qfrc_inverse())
    }

    /// Inverse dynamics without constraint forces: M(q) qacc + c(q, qvel) - qfrc_passive, with
    /// joint armature, via `mj_rne`. Contact and equality forces are left out, for solvers
    /// that model the ground reaction themselves; written into `out` (nv). Runs only the
    /// stages that this and the muscles need (kinematics, com, tendons, transmission; tendon
    /// and actuator velocities, com velocities, passive forces), not collision, constraints
    /// or the mass matrix: geom and body poses, Jacobians, actuator lengths, moments and
    /// velocities are valid afterwards, contacts and `qM` are not.
    pub fn inverse_unconstrained(
        &mut self,
        qpos: &[f64],
        qvel: &[f64],
        qacc: &[f64],
        out: &mut [f64],
    ) -> Result<(), SimError> {
        self.set_state(qpos, qvel)?;
        check(&self.model, "qacc", qacc, self.model.nv())?;
        assert_eq!(out.len(), self.model.nv(), "output must hold nv values");
        self.raw.qacc_mut().copy_from_slice(qacc);
        // SAFETY: model and data belong together; `out` holds nv values, what mj_rne writes.
        unsafe {
            let (m, d) = (self.model.raw().ffi(), self.raw.ffi_mut());
            mj_kinematics(m, d);
            mj_comPos(m, d);
            mj_tendon(m, d);
            mj_transmission(m, d);
        }
        self.tendon_and_actuator_velocities();
        // SAFETY: as above.
        unsafe {
            let (m, d) = (self.model.raw().ffi(), self.raw.ffi_mut());
            mj_comVel(m, d);
            mj_passive(m, d);
            mj_rne(m, d, 1, out.as_mut_ptr());
        }
        let armature = self.model.raw().dof_armature();
        let passive = self.raw.qfrc_passive();
        for i in 0..out.len() {
            out[i] += armature[i] * qacc[i] - passive[i];
        }
        Ok(())
    }

    /// ten_velocity = J_ten qvel and actuator_velocity = moment qvel, from the sparse
    /// Jacobians that `mj_tendon` and `mj_transmission` wrote (what `mj_fwdVelocity` does
    /// first).
    fn tendon_and_actuator_velocities(&mut self) {
        let m = self.model.raw().ffi();
        let ntendon = m.ntendon as usize;
        // SAFETY: MuJoCo's model arrays of the tendon Jacobian's sparsity, ntendon long.
        let (nnz, adr, col) = unsafe {
            (
                std::slice::from_raw_parts(m.ten_J_rownnz, ntendon),
                std::slice::from_raw_parts(m.ten_J_rowadr, ntendon),
                std::slice::from_raw_parts(m.ten_J_colind, m.nJten as usize),
            )
        };
        let sparse =
            |nnz: &[i32], adr: &[i32], col: &[i32], val: &[f64], qvel: &[f64], out: &mut [f64]| {
                for r in 0..out.len() {
                    let start = adr[r] as usize;
                    out[r] = (start..start + nnz[r] as usize)
                        .map(|k| val[k] * qvel[col[k] as usize])
                        .sum();
                }
            };
        let qvel = self.raw.qvel().to_vec();
        // SAFETY: ten_J holds the values of the sparsity above (nJten).
        let ten_j = unsafe { std::slice::from_raw_parts(self.raw.ffi().ten_J, m.nJten as usize) };
        let mut ten_v = vec![0.0; ntendon];
        sparse(nnz, adr, col, ten_j, &qvel, &mut ten_v);
        self.raw.ten_velocity_mut().copy_from_slice(&ten_v);
        let mut act_v = vec![0.0; self.model.nu()];
        sparse(
            self.raw.moment_rownnz(),
            self.raw.moment_rowadr(),
            self.raw.moment_colind(),
            self.raw.actuator_moment(),
            &qvel,
            &mut act_v,
        );
        self.raw.actuator_velocity_mut().copy_from_slice(&act_v);
    }

    /// World position and orientation (row-major 3x3) of geom `g`, after kinematics.
    pub fn geom_pose(&self, g: usize) -> ([f64; 3], [f64; 9]) {
        (self.raw.geom_xpos()[g], self.raw.geom_xmat()[g])
    }

    /// Forward dynamics at the current state (`mj_forward`), without integrating.
    pub fn forward(&mut self) {
        self.raw.forward();
        self.actuator_velocities_if_disabled();
    }

    /// One integration step (`mj_step`) with the current controls.
    pub fn step(&mut self) {
        self.raw.step();
    }

    /// How many times MuJoCo has found the mass matrix (near) singular (`mjWARN_INERTIA`).
    pub fn singular_inertia_warnings(&self) -> i32 {
        use mujoco_rs::mujoco_c::mjtWarning::mjWARN_INERTIA;
        self.raw.ffi().warning[mjWARN_INERTIA as usize].number
    }

    /// How many times MuJoCo has found the positions, velocities or accelerations non-finite
    /// or huge and reset the state to the model's initial one (`mjWARN_BADQPOS`,
    /// `mjWARN_BADQVEL`, `mjWARN_BADQACC`); the step then goes on from there.
    pub fn instability_resets(&self) -> i32 {
        use mujoco_rs::mujoco_c::mjtWarning::{mjWARN_BADQACC, mjWARN_BADQPOS, mjWARN_BADQVEL};
        let w = &self.raw.ffi().warning;
        [mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC]
            .iter()
            .map(|&k| w[k as usize].number)
            .sum()
    }

    /// Actuator forces in actuation space (N; muscles pull, so they are <= 0), from the last
    /// forward pass.
    pub fn actuator_force(&self) -> &[f64] {
        self.raw.actuator_force()
    }
    /// Actuator forces mapped to generalised coordinates.
    pub fn qfrc_actuator(&self) -> &[f64] {
        self.raw.qfrc_actuator()
    }

    /// The velocity that moves `from` to `to` in unit time (`mj_differentiatePos`): the
    /// configuration difference in tangent space (quaternions by their logarithm).
    pub fn differentiate_pos(&self, from: &[f64], to: &[f64]) -> Result<Vec<f64>, SimError> {
        check(&self.model, "qpos", from, self.model.nq())?;
        check(&self.model, "qpos", to, self.model.nq())?;
        let mut out = vec![0.0; self.model.nv()];
        // SAFETY: both configurations hold nq values and `out` nv, what MuJoCo reads and writes.
        unsafe {
            mj_differentiatePos(
                self.model.raw().ffi(),
                out.as_mut_ptr(),
                1.0,
                from.as_ptr(),
                to.as_ptr(),
            );
        }
        Ok(out)
    }

    /// `qpos` moved by velocity `qvel` for `dt` (`mj_integratePos`: quaternions on the sphere).
    pub fn integrate_pos(&self, qpos: &[f64], qvel: &[f64], dt: f64) -> Result<Vec<f64>, SimError> {
        check(&self.model, "qpos", qpos, self.model.nq())?;
        check(&self.model, "qvel", qvel, self.model.nv())?;
        let mut out = qpos.to_vec();
        // SAFETY: `out` holds nq values and `qvel` nv, what MuJoCo reads and writes.
        unsafe {
            mj_integratePos(self.model.raw().ffi(), out.as_mut_ptr(), qvel.as_ptr(), dt);
        }
        Ok(out)
    }

    /// Contacts MuJoCo detected in the last forward pass, and the sum of their normal forces
    /// (N; `mj_contactForce`): the vertical ground reaction on a flat floor.
    pub fn contact_normal_force(&self) -> (usize, f64) {
        let n = self.raw.ncon().max(0) as usize;
        (n, (0..n).map(|c| self.raw.contact_force(c)[0]).sum())
    }

    /// The normal force (N) of the last forward pass's contacts on each body in `bodies`, into
    /// `out` (zeroed first); a contact between two listed bodies counts for both. No
    /// allocation.
    pub fn contact_force_on(&self, bodies: &[usize], out: &mut [f64]) {
        assert_eq!(bodies.len(), out.len(), "one output per body");
        out.fill(0.0);
        let m = &**self.model.raw();
        let geom_body = m.geom_bodyid();
        for (c, contact) in self.raw.contact().iter().enumerate() {
            let normal = self.raw.contact_force(c)[0];
            for g in contact.geom.into_iter().filter(|&g| g >= 0) {
                let body = geom_body[g as usize] as usize;
                if let Some(k) = bodies.iter().position(|&b| b == body) {
                    out[k] += normal;
                }
            }
        }
    }

    /// Sets the applied generalised forces (e.g. forces of a muscle model outside MuJoCo).
    pub fn set_qfrc_applied(&mut self, qfrc: &[f64]) -> Result<(), SimError> {
        check(&self.model, "qfrc_applied", qfrc, self.model.nv())?;
        self.raw.qfrc_applied_mut().copy_from_slice(qfrc);
        Ok(())
    }
}

impl Model {
    /// Maps `f` over `items` in parallel with one [`Data`] per rayon worker; results keep the
    /// order of `items`, so the output does not depend on the thread count.
    pub fn par_map<T, R, F>(&self, items: &[T], f: F) -> Vec<R>
    where
        T: Sync,
        R: Send,
        F: Fn(&mut Data, &T) -> R + Sync,
    {
        items
            .par_iter()
            .map_init(|| self.make_data(), |data, item| f(data, item))
            .collect()
    }
}

#[cfg(test)]
#[path = "data_tests.rs"]
mod tests;
