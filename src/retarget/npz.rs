//! The reference as a MuscleMimic / LocoMuJoCo trajectory (`Trajectory.save`: `np.savez` of
//! the `TrajectoryData`, `TrajectoryInfo` and `TrajectoryModel` fields, loaded by
//! `Trajectory.load`). Arrays are float32 and int32 as jax stores them; quaternions w, x, y, z;
//! several clips (all on one model, at one rate) go one after the other, `split_points` holding
//! each clip's first frame and the total.

use std::path::Path;

use super::{Reference, RetargetError};
use crate::io::npz::{self, NpyArray, NpyData};
use crate::sim::JointKind;

fn f32s(shape: Vec<usize>, v: impl IntoIterator<Item = f64>) -> NpyArray {
    NpyArray {
        shape,
        data: NpyData::F32(v.into_iter().map(|x| x as f32).collect()),
    }
}

fn i32s(v: Vec<i32>) -> NpyArray {
    NpyArray {
        shape: vec![v.len()],
        data: NpyData::I32(v),
    }
}

/// MuJoCo's `mjtJoint` codes.
fn jnt_type(k: JointKind) -> i32 {
    match k {
        JointKind::Free => 0,
        JointKind::Ball => 1,
        JointKind::Slide => 2,
        JointKind::Hinge => 3,
    }
}

/// Writes `clips` (one reference or more, same model and rate) as a trajectory `.npz`,
/// replaying forward kinematics for body and site data.
pub fn write_npz(clips: &[Reference], path: &Path, overwrite: bool) -> Result<(), RetargetError> {
    let Some(first) = clips.first() else {
        return Err(RetargetError::Data(format!(
            "{}: no clips to write",
            path.display()
        )));
    };
    let model = &first.model;
    if let Some((k, c)) = clips.iter().enumerate().find(|(_, c)| {
        c.model.label() != model.label() || c.model.nq() != model.nq() || c.fps != first.fps
    }) {
        return Err(RetargetError::Data(format!(
            "{}: clip {} is on {} at {} Hz, clip 1 on {} at {} Hz; one trajectory holds one model at one rate",
            path.display(),
            k + 1,
            c.model.label(),
            c.fps,
            model.label(),
            first.fps
        )));
    }
    let index = model.index();
    if index.joints.iter().any(|j| j.kind == JointKind::Ball) {
        return Err(RetargetError::Data(format!(
            "{}: LocoMuJoCo trajectories cannot hold ball joints",
            model.label()
        )));
    }
    let qpos: Vec<&Vec<f64>> = clips.iter().flat_map(|c| &c.qpos).collect();
    let qvel: Vec<&Vec<f64>> = clips.iter().flat_map(|c| &c.qvel).collect();
    let mut splits = vec![0i32];
    for c in clips {
        splits.push(splits[splits.len() - 1] + c.qpos.len() as i32);
    }
    let (t, nq, nv, nb, ns) = (
        qpos.len(),
        model.nq(),
        model.nv(),
        model.nbody(),
        model.nsite(),
    );
    let mut d = model.make_data();
    let (mut xpos, mut xquat, mut cvel, mut com, mut sxpos, mut sxmat) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for (q, v) in qpos.iter().zip(&qvel) {
        d.set_kinematics(q, v)?;
        for b in 0..nb {
            xpos.extend(d.body_pos(b));
            xquat.extend(d.body_quat(b));
            cvel.extend(d.body_cvel(b));
            com.extend(d.subtree_com(b));
        }
        for s in 0..ns {
            sxpos.extend(d.site_pos(s));
            sxmat.extend(d.site_mat(s));
        }
    }
    let a = model.trajectory_arrays();
    let flat3 = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<_>>();
    let flat4 = |v: &[[f64; 4]]| v.iter().flatten().copied().collect::<Vec<_>>();
    let arrays: Vec<(&str, NpyArray)> = vec![
        (
            "qpos",
            f32s(vec![t, nq], qpos.iter().copied().flatten().copied()),
        ),
        (
            "qvel",
            f32s(vec![t, nv], qvel.iter().copied().flatten().copied()),
        ),
        ("xpos", f32s(vec![t, nb, 3], xpos)),
        ("xquat", f32s(vec![t, nb, 4], xquat)),
        ("cvel", f32s(vec![t, nb, 6], cvel)),
        ("subtree_com", f32s(vec![t, nb, 3], com)),
        ("site_xpos", f32s(vec![t, ns, 3], sxpos)),
        ("site_xmat", f32s(vec![t, ns, 9], sxmat)),
        ("split_points", i32s(splits)),
        (
            "joint_names",
            NpyArray::strings(index.joints.iter().map(|j| j.name.clone()).collect()),
        ),
        ("frequency", NpyArray::scalar_f64(first.fps)),
        (
            "body_names",
            NpyArray::strings(index.bodies.iter().map(|b| b.name.clone()).collect()),
        ),
        (
            "site_names",
            NpyArray::strings(index.sites.iter().map(|s| s.name.clone()).collect()),
        ),
        ("njnt", NpyArray::scalar_i64(index.joints.len() as i64)),
        (
            "jnt_type",
            i32s(index.joints.iter().map(|j| jnt_type(j.kind)).collect()),
        ),
        ("nbody", NpyArray::scalar_i64(nb as i64)),
        ("body_rootid", i32s(a.body_rootid)),
        ("body_weldid", i32s(a.body_weldid)),
        ("body_mocapid", i32s(a.body_mocapid)),
        ("body_pos", f32s(vec![nb, 3], flat3(&a.body_pos))),
        ("body_quat", f32s(vec![nb, 4], flat4(&a.body_quat))),
        ("body_ipos", f32s(vec![nb, 3], flat3(&a.body_ipos))),
        ("body_iquat", f32s(vec![nb, 4], flat4(&a.body_iquat))),
        ("nsite", NpyArray::scalar_i64(ns as i64)),
        ("site_bodyid", i32s(a.site_bodyid)),
        ("site_pos", f32s(vec![ns, 3], flat3(&a.site_pos))),
        ("site_quat", f32s(vec![ns, 4], flat4(&a.site_quat))),
    ];
    npz::write(path, &arrays, overwrite).map_err(|e| RetargetError::Data(e.to_string()))
}
