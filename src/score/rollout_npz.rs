//! Rollouts from MuscleMimic / LocoMuJoCo trajectory `.npz` files (`qpos`, `joint_names`,
//! `jnt_type`, `frequency`, `split_points`, `body_names`, `xpos`; the trajectory format of
//! ../shared/notes/musclemimic.md), scored on their kinematics: the mapped coordinates from
//! `qpos`, cut into gait cycles at right heel strikes found from the kinematics (the `calcn_r`
//! body farthest ahead of the `pelvis` along the clip's direction of progression; Zeni et al.
//! 2008), each cycle normalised to 101 points and put in a speed bin: the one named, or the
//! data set's bin whose mean dimensionless speed v / sqrt(g L) is nearest the cycle's (pelvis
//! travel over stride time; L the mean height of the hip, `femur_r`, over the lowest `calcn_r`
//! origin of the clip). Trajectories carry no muscle activations, so only joints are scored.

use std::collections::BTreeMap;
use std::path::Path;

use super::map::ChannelMap;
use super::table::{Rollout, Waveforms};
use crate::emg::gait::{cycle_speeds, heel_strikes_from_kinematics, normalise_cycle};
use crate::io::gaitdata::SpeedBin;
use crate::io::npz::NpyArray;

/// Errors reading a trajectory rollout, each naming the file.
#[derive(Debug, thiserror::Error)]
pub enum NpzRolloutError {
    #[error("{path}: {message}")]
    Bad { path: String, message: String },
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error("{path}: {source}")]
    Gait {
        path: String,
        source: crate::emg::gait::GaitError,
    },
}

/// Pelvis travel below this over a clip (m) leaves no direction of progression.
const MIN_TRAVEL_M: f64 = 0.1;
const G: f64 = 9.81;

/// Reads a trajectory `.npz` as a rollout; `bin` puts every cycle in that bin, otherwise each
/// goes to the nearest of `human`'s bins by speed (or the only one).
pub fn read_npz(
    path: &Path,
    label: &str,
    map: &ChannelMap,
    bin: Option<&str>,
    human: &[SpeedBin],
) -> Result<Rollout, NpzRolloutError> {
    let shown = path.display().to_string();
    let bad = |message: String| NpzRolloutError::Bad {
        path: shown.clone(),
        message,
    };
    let a = crate::io::npz::read(path)?;
    let get = |key: &str| {
        a.get(key)
            .ok_or_else(|| bad(format!("no `{key}` array (not a trajectory .npz)")))
    };
    let numbers = |key: &str| -> Result<Vec<f64>, NpzRolloutError> {
        get(key)?
            .to_f64()
            .ok_or_else(|| bad(format!("`{key}` is not numeric")))
    };
    let strings = |arr: &NpyArray, key: &str| -> Result<Vec<String>, NpzRolloutError> {
        arr.as_strings()
            .map(<[String]>::to_vec)
            .ok_or_else(|| bad(format!("`{key}` is not a string array")))
    };
    let joints = strings(get("joint_names")?, "joint_names")?;
    let types = numbers("jnt_type")?;
    let bodies = strings(get("body_names")?, "body_names")?;
    let (qpos, xpos) = (numbers("qpos")?, numbers("xpos")?);
    if types.len() != joints.len() {
        return Err(bad(format!(
            "{} joint types for {} joint names",
            types.len(),
            joints.len()
        )));
    }
    // qpos address of each joint: free 7, ball 4, slide and hinge 1 (mjtJoint codes 0..3).
    let mut adr = Vec::with_capacity(joints.len());
    let mut nq = 0;
    for &t in &types {
        adr.push(nq);
        nq += match t as i32 {
            0 => 7,
            1 => 4,
            2 | 3 => 1,
            other => return Err(bad(format!("joint type {other} is not MuJoCo's"))),
        };
    }
    let (nb, t) = (bodies.len(), qpos.len() / nq.max(1));
    if qpos.len() != nq * t || xpos.len() != 3 * nb * t || t == 0 {
        return Err(bad(format!(
            "qpos ({} values) and xpos ({} values) do not hold {t} frames of {nq} coordinates and {nb} bodies",
            qpos.len(),
            xpos.len()
        )));
    }
    if qpos.iter().chain(&xpos).any(|v| !v.is_finite()) {
        return Err(bad("qpos or xpos holds a value that is not finite".into()));
    }
    let body = |name: &str| {
        bodies
            .iter()
            .position(|b| b == name)
            .ok_or_else(|| bad(format!("no body `{name}` to find heel strikes with")))
    };
    let (pelvis, heel, hip) = (body("pelvis")?, body("calcn_r")?, body("femur_r")?);
    let pos = |f: usize, b: usize| -> [f64; 3] {
        let i = 3 * (f * nb + b);
        [xpos[i], xpos[i + 1], xpos[i + 2]]
    };
    let coords: Vec<(String, usize)> = map
        .joints
        .values()
        .filter_map(|j| {
            let k = joints.iter().position(|n| *n == j.coordinate)?;
            (types[k] as i32 == 3).then(|| (j.coordinate.clone(), adr[k]))
        })
        .collect();
    if coords.is_empty() {
        return Err(bad(
            "none of the mapped coordinates is a hinge of the trajectory".into(),
        ));
    }
    let (fps, ranges) = crate::io::npz::trajectory_clips(&a, t).map_err(bad)?;
    let bin_speeds: Vec<(String, f64)> = human
        .iter()
        .filter_map(|b| b.gait.map(|g| (b.name.clone(), g.speed)))
        .collect();
    // bin -> (coordinate -> cycles)
    let mut cycles: BTreeMap<String, BTreeMap<String, Vec<Vec<f64>>>> = BTreeMap::new();
    for (c, range) in ranges.into_iter().enumerate() {
        let frames: Vec<usize> = range.collect();
        let what = format!("{shown} clip {}", c + 1);
        let time: Vec<f64> = frames.iter().map(|&f| f as f64 / fps).collect();
        let (p0, p1) = (
            pos(frames[0], pelvis),
            pos(frames[frames.len() - 1], pelvis),
        );
        let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
        let travel = dx.hypot(dy);
        if travel < MIN_TRAVEL_M {
            return Err(bad(format!(
                "clip {}: the pelvis travels {travel:.3} m, too little to tell the direction of walking",
                c + 1
            )));
        }
        let fwd = [dx / travel, dy / travel];
        let along = |p: [f64; 3]| p[0] * fwd[0] + p[1] * fwd[1];
        let ahead: Vec<f64> = frames
            .iter()
            .map(|&f| along(pos(f, heel)) - along(pos(f, pelvis)))
            .collect();
        let gait = |source| NpzRolloutError::Gait {
            path: shown.clone(),
            source,
        };
        let strikes = heel_strikes_from_kinematics(&what, &time, &ahead).map_err(gait)?;
        let progress: Vec<f64> = frames.iter().map(|&f| along(pos(f, pelvis))).collect();
        let speeds = cycle_speeds(&what, &time, &progress, &strikes).map_err(gait)?;
        let lowest = frames
            .iter()
            .map(|&f| pos(f, heel)[2])
            .fold(f64::INFINITY, f64::min);
        let leg =
            frames.iter().map(|&f| pos(f, hip)[2] - lowest).sum::<f64>() / frames.len() as f64;
        for (pair, v) in strikes.windows(2).zip(speeds) {
            let name = match (bin, bin_speeds.as_slice(), human) {
                (Some(b), _, _) => b.to_owned(),
                (None, _, [only]) => only.name.clone(),
                (None, [], _) => {
                    return Err(bad(
                        "the data set's bins have no speeds; name the bin (--bin)".into(),
                    ));
                }
                (None, bins, _) => {
                    let v_hat = v / (G * leg).sqrt();
                    bins.iter()
                        .min_by(|a, b| (a.1 - v_hat).abs().total_cmp(&(b.1 - v_hat).abs()))
                        .expect("non-empty")
                        .0
                        .clone()
                }
            };
            for (coord, a) in &coords {
                let y: Vec<f64> = frames.iter().map(|&f| qpos[f * nq + a]).collect();
                let cycle = normalise_cycle(coord, &time, &y, pair[0], pair[1]).map_err(gait)?;
                cycles
                    .entry(name.clone())
                    .or_default()
                    .entry(coord.clone())
                    .or_default()
                    .push(cycle.to_vec());
            }
        }
    }
    if cycles.is_empty() {
        return Err(bad(
            "fewer than two right heel strikes in every clip: no full gait cycle".into(),
        ));
    }
    let bins = cycles
        .into_iter()
        .map(|(name, per)| {
            let series = per
                .iter()
                .map(|(c, cs)| {
                    let n = cs.len() as f64;
                    let mean = (0..101)
                        .map(|k| cs.iter().map(|x| x[k]).sum::<f64>() / n)
                        .collect();
                    (c.clone(), mean)
                })
                .collect();
            let w = Waveforms {
                pct_gait: (0..=100).map(f64::from).collect(),
                series,
                cycles: per,
            };
            (name, w)
        })
        .collect();
    Ok(Rollout {
        label: label.to_owned(),
        bins,
    })
}
