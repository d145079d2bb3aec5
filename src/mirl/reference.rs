//! References for imitation: a MuscleMimic trajectory `.npz` of the model (what `retarget`
//! writes; musclemimic.md) or a synthesised walk of a speed bin.

use std::collections::BTreeMap;
use std::path::Path;

use super::MirlError;
use crate::retarget::Reference;
use crate::sim::Model;

fn bad(path: &Path, message: impl std::fmt::Display) -> MirlError {
    MirlError::Invalid(format!("{}: {message}", path.display()))
}

/// Clip `clip` of a trajectory `.npz` on `model`: its `joint_names` must be the model's joints,
/// in order; `qpos` (T x nq) and `qvel` (T x nv) are taken as they are. The phase observation
/// runs over the whole clip (`cycle_frames` = its length).
pub fn read_npz(path: &Path, model: &Model, clip: usize) -> Result<Reference, MirlError> {
    let a = crate::io::npz::read(path).map_err(|e| MirlError::Invalid(e.to_string()))?;
    let names = a
        .get("joint_names")
        .and_then(|n| n.as_strings())
        .ok_or_else(|| {
            bad(
                path,
                "no `joint_names` string array (not a trajectory .npz)",
            )
        })?;
    let joints: Vec<&str> = model
        .index()
        .joints
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    if let Some(k) = (0..names.len().max(joints.len()))
        .find(|&k| names.get(k).map(String::as_str) != joints.get(k).copied())
    {
        return Err(bad(
            path,
            format!(
                "joint {k} is `{}` in the reference but `{}` in {}: the reference is not of \
                 this model",
                names.get(k).map(String::as_str).unwrap_or("(none)"),
                joints.get(k).copied().unwrap_or("(none)"),
                model.label()
            ),
        ));
    }
    let rows = |key: &str, width: usize| -> Result<Vec<Vec<f64>>, MirlError> {
        let arr = a
            .get(key)
            .ok_or_else(|| bad(path, format!("no `{key}` array")))?;
        if arr.shape.len() != 2 || arr.shape[1] != width {
            return Err(bad(
                path,
                format!(
                    "`{key}` has shape {:?}, expected [frames, {width}]",
                    arr.shape
                ),
            ));
        }
        let v = arr
            .to_f64()
            .ok_or_else(|| bad(path, format!("`{key}` is not numeric")))?;
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad(
                path,
                format!(
                    "`{key}` frame {} column {} is not finite",
                    i / width,
                    i % width
                ),
            ));
        }
        Ok(v.chunks(width).map(<[f64]>::to_vec).collect())
    };
    let (qpos, qvel) = (rows("qpos", model.nq())?, rows("qvel", model.nv())?);
    if qpos.len() != qvel.len() {
        return Err(bad(
            path,
            format!("{} qpos frames but {} qvel", qpos.len(), qvel.len()),
        ));
    }
    let (fps, clips) =
        crate::io::npz::trajectory_clips(&a, qpos.len()).map_err(|e| bad(path, e))?;
    let range = clips.get(clip).cloned().ok_or_else(|| {
        bad(
            path,
            format!("clip {clip} asked for, the file has {}", clips.len()),
        )
    })?;
    let n = range.len();
    Ok(Reference {
        model: model.clone(),
        fps,
        cycle_frames: n,
        qacc: vec![vec![0.0; model.nv()]; n],
        qpos: qpos[range.clone()].to_vec(),
        qvel: qvel[range].to_vec(),
        speed: f64::NAN,
        stride_time: n as f64 / fps,
        site_rmse: BTreeMap::new(),
        fit_site_rmse: f64::NAN,
        ground_error: (f64::NAN, f64::NAN),
        fit_seconds_per_frame: f64::NAN,
        start: 0.0,
        lab: None,
        carry: None,
        ground: Vec::new(),
    })
}

/// `SOURCE:BIN` (e.g. `schwartz2008:Free`) synthesised as a walk of `cycles` cycles on
/// `model`, as `compare` builds it; otherwise a trajectory `.npz` path (first clip).
pub fn load(spec: &str, model: &Model, cycles: usize) -> Result<Reference, MirlError> {
    let path = Path::new(spec);
    if path.extension().is_some_and(|e| e == "npz") || path.exists() {
        return read_npz(path, model, 0);
    }
    let err = |e: &dyn std::fmt::Display| MirlError::Invalid(format!("reference `{spec}`: {e}"));
    let bin = crate::retarget::dataset_bin(spec).map_err(|e| err(&e))?;
    let source = Model::from_file(crate::models::resolve("mm240-3d").map_err(|e| err(&e))?)?;
    let weights = crate::retarget::fit::read_match(crate::retarget::fit::DEFAULT_MATCH, "default")
        .map_err(|e| err(&e))?;
    crate::retarget::walk_reference(&source, model, &bin, cycles, 100, &weights)
        .map_err(|e| err(&e))
}
