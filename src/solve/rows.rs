//! What the redundancy problem's rows are on a model: the independent DoFs' names (root or
//! joint, force or moment), the joints a recorded trial holds, and the feet that may touch the
//! ground.

use crate::sim::{GeomShape, JointKind, Model};

/// Per independent DoF: its row name (a free joint's components `_tx` .. `_rz`, world-frame
/// translations then body-frame rotations, as MuJoCo orders them), whether it belongs to the
/// root, and whether it is a translation (its generalised force a force, not a moment).
pub(super) fn row_names(model: &Model, independent: &[usize]) -> Vec<(String, bool, bool)> {
    let joints = &model.index().joints;
    independent
        .iter()
        .map(|&dof| {
            let j = joints
                .iter()
                .find(|j| j.dof_adr <= dof && dof < j.dof_adr + j.kind.nv())
                .expect("dof of a joint");
            let k = dof - j.dof_adr;
            let (name, translation) = match j.kind {
                JointKind::Free => {
                    let c = ["tx", "ty", "tz", "rx", "ry", "rz"][k];
                    (format!("{}_{c}", j.name), k < 3)
                }
                JointKind::Ball => (format!("{}_{}", j.name, ["rx", "ry", "rz"][k]), false),
                JointKind::Slide => (j.name.clone(), true),
                JointKind::Hinge => (j.name.clone(), false),
            };
            let root = model.body_frame(j.body).parent == 0;
            (name, root, translation)
        })
        .collect()
}

/// The joint DoFs (not the root's) whose coordinate does not move over `qpos`: the motion does
/// not determine them (an IK of a model without the joint, or with it locked), so no balance of
/// theirs can be asked of the muscles.
pub(crate) fn held_dofs(model: &Model, qpos: &[Vec<f64>]) -> Vec<usize> {
    let Some(first) = qpos.first() else {
        return Vec::new();
    };
    model
        .index()
        .joints
        .iter()
        .filter(|j| j.kind.nq() == 1 && model.body_frame(j.body).parent != 0)
        .filter(|j| {
            qpos.iter()
                .all(|q| (q[j.qpos_adr] - first[j.qpos_adr]).abs() <= 1e-9)
        })
        .map(|j| j.dof_adr)
        .collect()
}

/// The foot geoms that may touch the ground, and their bodies.
pub(super) fn foot_geoms(model: &Model) -> (Vec<(usize, GeomShape)>, Vec<usize>) {
    crate::retarget::ground::foot_geoms(model)
        .into_iter()
        .map(|f| ((f.geom, f.shape), f.body))
        .unzip()
}
