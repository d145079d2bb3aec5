//! Recorded motion as source poses: an OpenSim IK `.mot` driving a source model that shares
//! OpenSim's coordinate names (MyoFullBody, MM240-3D). The header's `inDegrees` decides the
//! units; coordinates are mapped by name with sign overrides from a TOML table
//! (`opensim_coordinates.toml` for the gait2392 family); the pelvis coordinates set the free
//! root, from OpenSim's frame (x forward, y up, z right) to MyoFullBody's (forward -y, up z,
//! right -x): rotation pelvis_tilt about the lateral axis, pelvis_list about the forward axis,
//! pelvis_rotation about the vertical axis, in that order, as OpenSim's pelvis joint composes
//! them.

use std::collections::BTreeMap;

use nalgebra::{UnitQuaternion, Vector3};
use opensim_convert::storage::Storage;

use super::RetargetError;
use crate::sim::{JointKind, Model};

/// The built-in map for the gait2392 family.
pub const OPENSIM_COORDINATES: &str = include_str!("opensim_coordinates.toml");

/// One model coordinate from one file column, times a sign.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct From {
    pub from: String,
    #[serde(default = "one")]
    pub sign: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    coordinates: BTreeMap<String, From>,
}

/// Reads a coordinate map (`[coordinates] model_name = { from = "column", sign = -1 }`).
pub fn read_map(text: &str, label: &str) -> Result<BTreeMap<String, From>, RetargetError> {
    let m: MapFile = toml::from_str(text).map_err(|e| {
        RetargetError::Data(format!("{label}: {}", e.to_string().replace('\n', " ")))
    })?;
    Ok(m.coordinates)
}

const PELVIS: [&str; 6] = [
    "pelvis_tilt",
    "pelvis_list",
    "pelvis_rotation",
    "pelvis_tx",
    "pelvis_ty",
    "pelvis_tz",
];

/// Source poses, one per row of `storage` (`label` names the file in errors), and the frame
/// rate. Columns the model cannot take are an error that lists them, unless `ignore_missing`.
pub fn mot_poses(
    model: &Model,
    storage: &Storage,
    label: &str,
    map: &BTreeMap<String, From>,
    ignore_missing: bool,
) -> Result<(f64, Vec<Vec<f64>>), RetargetError> {
    let degrees = storage.in_degrees().ok_or_else(|| RetargetError::Data(format!("{label}: the header has no inDegrees=yes|no, so degrees and radians cannot be told apart")))?;
    let n = storage.len();
    if n < 3 {
        return Err(RetargetError::Data(format!(
            "{label}: {n} rows; at least 3 are needed"
        )));
    }
    let dt = (storage.time[n - 1] - storage.time[0]) / (n - 1) as f64;
    if let Some(k) = (1..n).find(|&k| {
        ((storage.time[k] - storage.time[k - 1]) - dt).abs() > 1e-6 * dt.max(1e-9) + 1e-9
    }) {
        return Err(RetargetError::Data(format!(
            "{label}: row {} breaks the uniform time step {dt} s; resample the file",
            k + 1
        )));
    }
    for (c, column) in storage.columns.iter().enumerate() {
        if let Some(k) = column.iter().position(|v| !v.is_finite()) {
            return Err(RetargetError::Data(format!(
                "{label}: row {}, column `{}` is not a finite number",
                k + 1,
                storage.labels[c]
            )));
        }
    }
    let index = model.index();
    // MyoSuite models carry the pelvis as a free joint `root`; a model converted from OpenSim
    // (`mjcf from-osim`) has the pelvis coordinates themselves, which map by name.
    let root = index
        .joint("root")
        .filter(|&j| index.joints[j].kind == JointKind::Free);
    if root.is_none() && !PELVIS.iter().any(|p| index.joint(p).is_some()) {
        return Err(RetargetError::MissingCoordinate {
            model: model.label().to_owned(),
            name: "root (free joint) or the pelvis coordinates".into(),
        });
    }
    // model coordinate -> (column, sign, scale to SI)
    let mut plan = Vec::new();
    let mut used = std::collections::BTreeSet::new();
    for j in index.joints.iter().filter(|j| j.kind.nq() == 1) {
        let (col, sign) = match map.get(&j.name) {
            Some(f) => (f.from.clone(), f.sign),
            None => (j.name.clone(), 1.0),
        };
        if let Some(c) = storage.labels.iter().position(|l| *l == col) {
            let scale = if j.kind == JointKind::Hinge && degrees {
                std::f64::consts::PI / 180.0
            } else {
                1.0
            };
            plan.push((j.qpos_adr, c, sign * scale, j.range));
            used.insert(col);
        }
    }
    let missing: Vec<&str> = storage
        .labels
        .iter()
        .filter(|l| {
            let root_column = root.is_some() && PELVIS.contains(&l.as_str());
            !used.contains(*l) && !root_column
        })
        .map(String::as_str)
        .collect();
    if !missing.is_empty() && !ignore_missing {
        return Err(RetargetError::Data(format!(
            "{label}: model {} has no coordinate for the columns {} (map them in a coordinate table, or ignore them)",
            model.label(),
            missing.join(", ")
        )));
    }
    let col = |name: &str| storage.column(name);
    let rot = if degrees {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    let q0 = model.qpos0();
    let mut poses = Vec::with_capacity(n);
    for k in 0..n {
        let mut q = q0.to_vec();
        for &(adr, c, scale, range) in &plan {
            let v = storage.columns[c][k] * scale;
            q[adr] = range.map(|[lo, hi]| v.clamp(lo, hi)).unwrap_or(v);
        }
        let Some(root) = root else {
            model.apply_couplings(&mut q);
            poses.push(q);
            continue;
        };
        let root_adr = index.joints[root].qpos_adr;
        let get = |name: &str| col(name).map(|c| c[k]).unwrap_or(0.0);
        // OpenSim x forward, y up, z right -> MuJoCo forward -y, up z, right -x.
        q[root_adr] = q0[root_adr] - get("pelvis_tz");
        q[root_adr + 1] = q0[root_adr + 1] - get("pelvis_tx");
        if col("pelvis_ty").is_some() {
            q[root_adr + 2] = get("pelvis_ty");
        }
        let about = |axis: Vector3<f64>, a: f64| {
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), a * rot)
        };
        let r = about(-Vector3::x(), get("pelvis_tilt"))
            * about(-Vector3::y(), get("pelvis_list"))
            * about(Vector3::z(), get("pelvis_rotation"));
        q[root_adr + 3..root_adr + 7].copy_from_slice(&[r.w, r.i, r.j, r.k]);
        model.apply_couplings(&mut q);
        poses.push(q);
    }
    Ok((1.0 / dt, poses))
}
