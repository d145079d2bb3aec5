//! Recorded motion as source poses: an OpenSim IK `.mot`/`.sto` driving a source model that shares
//! OpenSim's coordinate names (MyoFullBody, MM240-3D, or the model converted from the IK's own
//! `.osim`). The header's `inDegrees` decides the units. Columns are read as OpenSim writes them,
//! plain (`hip_flexion_r`) or as OpenSim 4 paths (`/jointset/hip_r/hip_flexion_r/value`), and map
//! by name, with overrides from a TOML table (`opensim_coordinates.toml`: the lumbar joint onto
//! MyoTorso's). The pelvis coordinates set a free root through [`LabFrame`]: rotation
//! pelvis_tilt about the lab's right axis, pelvis_list about forward, pelvis_rotation about up,
//! in that order, as OpenSim's pelvis joint composes them.
//!
//! OpenSim's two common families disagree on the knee: gait2392 and its descendants
//! (gait10dof18musc) count flexion negative, Rajagopal2016 and MyoSuite positive. A knee column
//! without a sign in the map takes the sign under which its values lie in the model's knee
//! range, or, given the source `.osim`, the sign its own range implies; the choice is a note.
//! Columns for parts the model lacks (arms; Rajagopal2016's patella coordinate `*_beta`, which
//! MyoSuite couples to the knee) are skipped with a note; any other unknown column is an error.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{UnitQuaternion, Vector3};
use opensim_convert::storage::Storage;

use super::RetargetError;
use super::convention::flexion_sign;
use super::lab::LabFrame;
use crate::sim::{JointKind, Model};

/// The built-in map (both OpenSim families onto MyoSuite models).
pub const OPENSIM_COORDINATES: &str = include_str!("opensim_coordinates.toml");

/// One model coordinate from one file column, times a sign (None: decided from the data for a
/// knee, 1 otherwise).
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct From {
    pub from: String,
    pub sign: Option<f64>,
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
    if let Some((name, f)) = m
        .coordinates
        .iter()
        .find(|(_, f)| f.sign.is_some_and(|s| s != 1.0 && s != -1.0))
    {
        return Err(RetargetError::Data(format!(
            "{label}: coordinate `{name}`: sign {} (expected 1 or -1)",
            f.sign.unwrap_or_default()
        )));
    }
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

/// The coordinate a column names: OpenSim 4's `/jointset/JOINT/COORD/value` is `COORD`.
pub fn coordinate_label(label: &str) -> &str {
    match label.strip_prefix('/') {
        Some(path) => {
            let parts: Vec<&str> = path.split('/').collect();
            match parts.as_slice() {
                [.., coord, "value"] => coord,
                _ => label,
            }
        }
        None => label,
    }
}

/// Parts of OpenSim models that the MyoSuite leg models lack, by column prefix or suffix.
fn lacking_part(column: &str) -> Option<&'static str> {
    const ARMS: [&str; 7] = [
        "arm_flex",
        "arm_add",
        "arm_rot",
        "elbow_flex",
        "pro_sup",
        "wrist_flex",
        "wrist_dev",
    ];
    if ARMS.iter().any(|a| column.starts_with(a)) {
        Some("arms")
    } else if column.ends_with("_beta") {
        Some("patella (coupled to the knee here)")
    } else {
        None
    }
}

/// How a recorded file is read onto a model.
#[derive(Debug, Clone, Copy)]
pub struct MotOptions<'a> {
    pub map: &'a BTreeMap<String, From>,
    /// Skip unknown columns (with a note) instead of refusing the file.
    pub ignore_missing: bool,
    /// Coordinate ranges (rad or m) of the `.osim` the IK was solved on, when known.
    pub osim_ranges: Option<&'a BTreeMap<String, [f64; 2]>>,
}

/// The coordinate ranges of an `.osim` (rad or m), for [`MotOptions::osim_ranges`].
pub fn osim_ranges(path: &std::path::Path) -> Result<BTreeMap<String, [f64; 2]>, RetargetError> {
    let model = opensim_convert::convert::read_model(path)
        .map_err(|e| RetargetError::Data(e.to_string()))?;
    Ok(model
        .joints
        .iter()
        .flat_map(|j| j.coordinates.iter().map(|c| (c.name.clone(), c.range)))
        .collect())
}

/// Source poses from a recorded file.
#[derive(Debug, Clone)]
pub struct MotPoses {
    pub fps: f64,
    /// The file's time stamps (s).
    pub time: Vec<f64>,
    /// One model configuration per row.
    pub poses: Vec<Vec<f64>>,
    /// What was decided or skipped, for the user.
    pub notes: Vec<String>,
}

/// One model coordinate read from one column.
struct Planned {
    name: String,
    adr: usize,
    column: usize,
    scale: f64,
    range: Option<[f64; 2]>,
}

/// The file's rate, refusing files too short or not uniformly sampled, and non-finite values.
fn check_rows(storage: &Storage, label: &str) -> Result<f64, RetargetError> {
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
    Ok(1.0 / dt)
}

/// The sign that turns a knee column into the model's convention, and why.
fn knee_sign(
    model: &Model,
    joint: usize,
    column: &str,
    values: &[f64],
    osim_range: Option<[f64; 2]>,
) -> (f64, String) {
    let info = &model.index().joints[joint];
    let model_sign = flexion_sign(model, joint);
    if let Some([lo, hi]) = osim_range {
        let file_sign = if hi <= 0.35 && lo < -1.0 { -1.0 } else { 1.0 };
        let family = if file_sign < 0.0 {
            "negative in flexion (gait2392 family)"
        } else {
            "positive in flexion (Rajagopal2016 family)"
        };
        return (
            model_sign * file_sign,
            format!(
                "{column}: the .osim's range [{:.0}, {:.0}] deg says the file's knee is {family}",
                lo.to_degrees(),
                hi.to_degrees()
            ),
        );
    }
    let [lo, hi] = info.range.unwrap_or(info.nominal_range);
    let tol = 5f64.to_radians();
    let inside = |s: f64| {
        values
            .iter()
            .filter(|&&v| (lo - tol..=hi + tol).contains(&(s * v)))
            .count() as f64
            / values.len().max(1) as f64
    };
    let (plus, minus) = (inside(1.0), inside(-1.0));
    let sign = if minus > plus { -1.0 } else { 1.0 };
    let (min, max) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let kept = if sign < 0.0 { "negated" } else { "kept" };
    (
        sign,
        format!(
            "{column}: values {:.0}..{:.0} deg {kept}: with that sign {:.0}% of frames lie in the \
             model's knee range [{:.0}, {:.0}] deg, with the other {:.0}%",
            min.to_degrees(),
            max.to_degrees(),
            100.0 * plus.max(minus),
            lo.to_degrees(),
            hi.to_degrees(),
            100.0 * plus.min(minus)
        ),
    )
}

/// Source poses, one per row of `storage` (`label` names the file in errors).
pub fn mot_poses(
    model: &Model,
    storage: &Storage,
    label: &str,
    options: &MotOptions<'_>,
) -> Result<MotPoses, RetargetError> {
    let degrees = storage.in_degrees().ok_or_else(|| {
        RetargetError::Data(format!(
            "{label}: the header has no inDegrees=yes|no, so degrees and radians cannot be told apart"
        ))
    })?;
    let fps = check_rows(storage, label)?;
    let labels: Vec<&str> = storage.labels.iter().map(|l| coordinate_label(l)).collect();
    if let Some((i, l)) = labels
        .iter()
        .enumerate()
        .find(|(i, l)| labels[..*i].contains(l))
    {
        return Err(RetargetError::Data(format!(
            "{label}: columns `{}` and `{}` both give coordinate `{l}`",
            storage.labels[labels.iter().position(|x| x == l).expect("found")],
            storage.labels[i]
        )));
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
    let mut notes = Vec::new();
    let mut plan = Vec::new();
    let mut used = BTreeSet::new();
    let deg = std::f64::consts::PI / 180.0;
    for (j, info) in index
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.kind.nq() == 1)
    {
        let entry = options.map.get(&info.name);
        let column = entry.map_or(info.name.as_str(), |f| f.from.as_str());
        let Some(c) = labels.iter().position(|l| *l == column) else {
            continue;
        };
        let unit = if info.kind == JointKind::Hinge && degrees {
            deg
        } else {
            1.0
        };
        let sign = match entry.and_then(|f| f.sign) {
            Some(s) => s,
            None if info.kind == JointKind::Hinge && info.name.starts_with("knee_angle") => {
                let values: Vec<f64> = storage.columns[c].iter().map(|v| v * unit).collect();
                let range = options.osim_ranges.and_then(|r| r.get(column).copied());
                let (s, why) = knee_sign(model, j, column, &values, range);
                notes.push(why);
                s
            }
            None => 1.0,
        };
        plan.push(Planned {
            name: info.name.clone(),
            adr: info.qpos_adr,
            column: c,
            scale: sign * unit,
            range: info.range,
        });
        used.insert(column.to_owned());
    }
    let unused: Vec<&str> = labels
        .iter()
        .copied()
        .filter(|l| !(used.contains(*l) || root.is_some() && PELVIS.contains(l)))
        .collect();
    let mut by_part: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    let mut unknown = Vec::new();
    for l in unused {
        match lacking_part(l) {
            Some(part) => by_part.entry(part).or_default().push(l),
            None => unknown.push(l),
        }
    }
    for (part, columns) in &by_part {
        notes.push(format!(
            "{label}: model {} has no {part}: columns {} skipped",
            model.label(),
            columns.join(", ")
        ));
    }
    if !unknown.is_empty() {
        if !options.ignore_missing {
            return Err(RetargetError::Data(format!(
                "{label}: model {} has no coordinate for the columns {} (map them in a coordinate \
                 table, or ignore them)",
                model.label(),
                unknown.join(", ")
            )));
        }
        notes.push(format!(
            "{label}: columns {} ignored (model {} has no such coordinate)",
            unknown.join(", "),
            model.label()
        ));
    }
    let (poses, clamped) = poses(model, storage, &labels, &plan, root, degrees);
    for (name, frames) in clamped {
        notes.push(format!(
            "{label}: `{name}` is beyond the model's range on {frames} of {} frames ({:.0}%), held at the limit",
            storage.len(),
            100.0 * frames as f64 / storage.len() as f64
        ));
    }
    Ok(MotPoses {
        fps,
        time: storage.time.clone(),
        poses,
        notes,
    })
}

/// The configurations, and per coordinate the frames whose value had to be clamped into range.
fn poses(
    model: &Model,
    storage: &Storage,
    labels: &[&str],
    plan: &[Planned],
    root: Option<usize>,
    degrees: bool,
) -> (Vec<Vec<f64>>, Vec<(String, usize)>) {
    let col = |name: &str| labels.iter().position(|l| *l == name);
    let rot = if degrees {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    let q0 = model.qpos0();
    let lab = LabFrame::of(model);
    let mut clamped = vec![0usize; plan.len()];
    let mut out = Vec::with_capacity(storage.len());
    for k in 0..storage.len() {
        let mut q = q0.to_vec();
        for (p, count) in plan.iter().zip(clamped.iter_mut()) {
            let v = storage.columns[p.column][k] * p.scale;
            let held = p.range.map_or(v, |[lo, hi]| v.clamp(lo, hi));
            if held != v {
                *count += 1;
            }
            q[p.adr] = held;
        }
        if let Some(root) = root {
            let adr = model.index().joints[root].qpos_adr;
            let get = |name: &str| col(name).map_or(0.0, |c| storage.columns[c][k]);
            let p = lab.point([get("pelvis_tx"), get("pelvis_ty"), get("pelvis_tz")]);
            q[adr] = p[0];
            q[adr + 1] = p[1];
            if col("pelvis_ty").is_some() {
                q[adr + 2] = p[2];
            }
            let about = |axis: [f64; 3], a: f64| {
                let axis = Vector3::from(lab.vector(axis));
                UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), a * rot)
            };
            let r = about([0.0, 0.0, 1.0], get("pelvis_tilt"))
                * about([1.0, 0.0, 0.0], get("pelvis_list"))
                * about([0.0, 1.0, 0.0], get("pelvis_rotation"));
            q[adr + 3..adr + 7].copy_from_slice(&[r.w, r.i, r.j, r.k]);
        }
        model.apply_couplings(&mut q);
        out.push(q);
    }
    let held = plan
        .iter()
        .zip(clamped)
        .filter(|(_, n)| *n > 0)
        .map(|(p, n)| (p.name.clone(), n))
        .collect();
    (out, held)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opensim_4_path_labels_name_their_coordinate() {
        assert_eq!(
            coordinate_label("/jointset/hip_r/hip_flexion_r/value"),
            "hip_flexion_r"
        );
        assert_eq!(coordinate_label("knee_angle_r"), "knee_angle_r");
        assert_eq!(
            coordinate_label("/jointset/hip_r/hip_flexion_r/speed"),
            "/jointset/hip_r/hip_flexion_r/speed"
        );
    }

    #[test]
    fn arms_and_the_patella_are_parts_the_legs_lack() {
        assert_eq!(lacking_part("arm_flex_r"), Some("arms"));
        assert_eq!(lacking_part("pro_sup_l"), Some("arms"));
        assert!(lacking_part("knee_angle_r_beta").is_some());
        assert_eq!(lacking_part("hip_flexon_r"), None);
    }
}
