//! What the benchmark keeps of each solve: the scored gait cycles as waveforms, and the
//! solver's diagnostics.

use crate::retarget::Reference;
use crate::retarget::convention;
use crate::retarget::trial::Route;
use crate::score::map::ChannelMap;
use crate::score::table::{Waveforms, moment_series};
use crate::solve::InverseResult;

/// Per model, pipeline and bin (or recorded trial): what the solve needed.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Diagnostics {
    pub model: String,
    pub pipeline: String,
    pub bin: String,
    /// `walked` (a bin's mean angles made a walk) or `recorded` (a trial run as recorded with
    /// its measured loads).
    pub kind: &'static str,
    /// The recorded trial's name, and how it reached the model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trial: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub route: Option<Route>,
    pub frames: usize,
    /// A walk's speed; for a recorded trial, its centre of mass's speed over the lab floor
    /// (near 0 on a treadmill, whose belt speed the files do not hold).
    pub speed_m_per_s: f64,
    pub stride_time_s: f64,
    /// Mean site RMSE of the fit onto the model; none where the motion was posed directly.
    pub site_rmse_m: Option<f64>,
    /// RMS and max over frames of the largest joint reserve (N m).
    pub reserve_rms: f64,
    pub reserve_max: f64,
    /// The joint rows whose reserve is over the report threshold at some frame, dearest first:
    /// where the muscles fall short.
    pub reserve_joints: Vec<JointReserve>,
    /// RMS over frames of the root residual (largest component, N or N m).
    pub root_residual_rms: f64,
    /// The root residuals as OpenSim reports them: the largest force component (N) and the
    /// largest moment component (N m), RMS and max over frames.
    pub residual_force_rms_n: f64,
    pub residual_force_max_n: f64,
    pub residual_moment_rms_nm: f64,
    pub residual_moment_max_nm: f64,
    /// The largest root residual force component, RMS over frames, over body weight.
    pub residual_force_rms_bw: f64,
    /// Lowest vertical centre-of-mass acceleration of the motion (m/s^2; -9.81 is free fall:
    /// below it no ground reaction can produce the motion).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_com_acceleration: Option<f64>,
    /// How the ground carries a walk: its feet against the ground and its reaction against the
    /// data set's (`retarget::carry`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub walk: Option<crate::retarget::carry::CarryReport>,
    /// Mean vertical ground reaction over body weight.
    pub mean_vertical_grf_bw: f64,
    pub qp_failures: usize,
    pub frames_needing_reserves: usize,
    /// Those frames, and the frames whose QP did not converge, as inclusive ranges.
    pub reserve_frame_ranges: Vec<[usize; 2]>,
    pub qp_failure_ranges: Vec<[usize; 2]>,
    /// Elastic equilibria evaluated with a rigid tendon because they had no solution.
    pub equilibrium_fallbacks: usize,
    pub solve_ms_per_frame: f64,
    pub fit_ms_per_frame: f64,
    /// `track` only: simulated seconds completed of the reference's, whether the model fell,
    /// and the RMS tracking errors (joints in degrees, root position in m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub completed_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fell: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint_tracking_rms_deg: Option<f64>,
    /// The joint tracked worst and its RMS error (degrees, or mm for a slide).
    pub worst_tracked_joint: Option<(String, f64)>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub root_tracking_rms_m: Option<f64>,
    /// The trajectory solve's NLP and IPOPT's outcome (status, iterations, time).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<crate::solve::TrajectoryReport>,
}

/// Cycles 2.. of a solved reference as waveforms (the first cycle lets activation settle), with
/// the kinematics that were solved for: the reference's, or a tracking run's simulated ones.
/// A tracking run that fell is scored on its complete cycles; None if it completed none.
pub(super) fn waveforms(
    reference: &Reference,
    result: &InverseResult,
    map: &ChannelMap,
) -> Option<Waveforms> {
    let m = reference.cycle_frames;
    let qpos = result.track.as_ref().map_or(&reference.qpos, |t| &t.qpos);
    let frames = result.activations.len().min(qpos.len());
    let cycles = if frames == reference.qpos.len() {
        frames / m
    } else {
        // Frame c m + m of cycle c is the next cycle's first: a cycle is complete with it.
        frames.saturating_sub(1) / m
    };
    if cycles == 0 {
        return None;
    }
    let pct: Vec<f64> = (0..=m).map(|k| 100.0 * k as f64 / m as f64).collect();
    let frame = |c: usize, k: usize| {
        let f = c * m + k;
        if f < frames { f } else { c * m + k - m }
    };
    let mut w = Waveforms {
        pct_gait: pct,
        ..Default::default()
    };
    let mut add = |name: &str, value: &dyn Fn(usize) -> f64| {
        let per: Vec<Vec<f64>> = (1.min(cycles - 1)..cycles)
            .map(|c| (0..=m).map(|k| value(frame(c, k))).collect())
            .collect();
        let mean: Vec<f64> = (0..=m)
            .map(|k| per.iter().map(|p| p[k]).sum::<f64>() / per.len() as f64)
            .collect();
        w.series.insert(name.to_owned(), mean);
        w.cycles.insert(name.to_owned(), per);
    };
    channels(result, reference, qpos, map, &mut add);
    Some(w)
}

/// Takes a channel's name and its value at each frame.
pub(super) type AddChannel<'a> = dyn FnMut(&str, &dyn Fn(usize) -> f64) + 'a;

/// Every channel a result is scored on, each as its value at frame f, to `add`: the muscles'
/// activations, a gait2392-family model's lumped muscles also under the MyoSuite names the
/// maps use, and the mapped angles in MyoSuite's convention (which the maps' signs are written
/// against), read from `qpos`.
pub(super) fn channels(
    result: &InverseResult,
    reference: &Reference,
    qpos: &[Vec<f64>],
    map: &ChannelMap,
    add: &mut AddChannel<'_>,
) {
    for (i, name) in result.muscles.iter().enumerate() {
        add(name, &|f| result.activations[f][i]);
        for alias in convention::myosuite_names(name) {
            if !result.muscles.contains(&alias) {
                add(&alias, &|f| result.activations[f][i]);
            }
        }
    }
    for j in map.joints.values() {
        if let Some(id) = reference.model.index().joint(&j.coordinate) {
            let adr = reference.model.index().joints[id].qpos_adr;
            let sign = convention::flexion_sign(&reference.model, id);
            add(&j.coordinate, &|f| sign * qpos[f][adr]);
        }
    }
    // Net joint moments per kg, in the same convention as the angles.
    let mass = reference.model.total_mass();
    for j in map.moments.values() {
        let (Some(id), Some(row)) = (
            reference.model.index().joint(&j.coordinate),
            result.rows.iter().position(|r| *r == j.coordinate),
        ) else {
            continue;
        };
        if result.net.len() < result.activations.len() {
            continue;
        }
        let sign = convention::flexion_sign(&reference.model, id);
        add(&moment_series(&j.coordinate), &|f| {
            sign * result.net[f][row] / mass
        });
    }
}

/// One joint row's reserve over the motion (N m, or N for a slide).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JointReserve {
    pub joint: String,
    pub rms: f64,
    pub max: f64,
}

/// Per joint row (not the root's): the RMS and largest |reserve| over frames, for the rows over
/// `threshold` at some frame, by RMS, largest first (ties keep the rows' order).
pub fn joint_reserves(
    rows: &[String],
    root_rows: &[bool],
    residuals: &[Vec<f64>],
    threshold: f64,
) -> Vec<JointReserve> {
    let n = residuals.len().max(1) as f64;
    let mut out: Vec<JointReserve> = (0..rows.len())
        .filter(|&i| !root_rows.get(i).copied().unwrap_or(false))
        .map(|i| {
            let column = residuals.iter().map(|r| r[i].abs());
            JointReserve {
                joint: rows[i].clone(),
                rms: (column.clone().map(|v| v * v).sum::<f64>() / n).sqrt(),
                max: column.fold(0.0, f64::max),
            }
        })
        .filter(|j| j.max > threshold)
        .collect();
    out.sort_by(|a, b| b.rms.total_cmp(&a.rms));
    out
}

pub(super) fn diagnostics(
    model: &str,
    pipeline: &str,
    bin: &str,
    reference: &Reference,
    r: &InverseResult,
) -> Diagnostics {
    let n = r.residuals.len().max(1) as f64;
    // Per frame, the largest |residual| over the rows `keep` selects.
    let per_frame = |keep: &dyn Fn(usize) -> bool| -> Vec<f64> {
        r.residuals
            .iter()
            .map(|res| {
                res.iter()
                    .enumerate()
                    .filter(|(i, _)| keep(*i))
                    .map(|(_, v)| v.abs())
                    .fold(0.0, f64::max)
            })
            .collect()
    };
    let root = |i: usize| r.root_rows.get(i).copied().unwrap_or(false);
    let translation = |i: usize| r.row_translational.get(i).copied().unwrap_or(false);
    let joint = per_frame(&|i| !root(i));
    let force = per_frame(&|i| root(i) && translation(i));
    let moment = per_frame(&|i| root(i) && !translation(i));
    let root = per_frame(&root);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let weight = reference.model.total_mass() * 9.81;
    Diagnostics {
        model: model.to_owned(),
        pipeline: pipeline.to_owned(),
        bin: bin.to_owned(),
        kind: "walked",
        trial: None,
        route: None,
        frames: r.activations.len(),
        speed_m_per_s: reference.speed,
        stride_time_s: reference.stride_time,
        site_rmse_m: (!reference.site_rmse.is_empty())
            .then(|| crate::retarget::mean(&reference.site_rmse)),
        reserve_rms: rms(&joint),
        reserve_max: max(&joint),
        reserve_joints: joint_reserves(
            &r.rows,
            &r.root_rows,
            &r.residuals,
            crate::solve::InverseOptions::default().reserve_report,
        ),
        root_residual_rms: rms(&root),
        residual_force_rms_n: rms(&force),
        residual_force_max_n: max(&force),
        residual_moment_rms_nm: rms(&moment),
        residual_moment_max_nm: max(&moment),
        residual_force_rms_bw: rms(&force) / weight,
        min_com_acceleration: crate::retarget::carry::com_vertical_acceleration(reference)
            .ok()
            .map(|a| a.into_iter().fold(f64::INFINITY, f64::min)),
        walk: reference.carry,
        mean_vertical_grf_bw: r.vertical_grf.iter().sum::<f64>() / n / weight,
        qp_failures: r.failures.len(),
        equilibrium_fallbacks: r.equilibrium_fallbacks,
        frames_needing_reserves: r.needs_reserves.len(),
        reserve_frame_ranges: frame_ranges(&r.needs_reserves),
        qp_failure_ranges: frame_ranges(&r.failures),
        solve_ms_per_frame: 1e3 * r.seconds / n,
        fit_ms_per_frame: 1e3 * reference.fit_seconds_per_frame,
        completed_s: r.track.as_ref().map(|t| t.completed_s),
        reference_s: r
            .track
            .as_ref()
            .map(|_| reference.qpos.len() as f64 / reference.fps),
        fell: r.track.as_ref().map(|t| t.fell),
        joint_tracking_rms_deg: r.track.as_ref().map(|t| t.joint_rms.to_degrees()),
        worst_tracked_joint: r.track.as_ref().and_then(|t| t.worst_joint.clone()).map(
            |(name, e)| {
                let slide = reference.model.index().joint(&name).is_some_and(|j| {
                    reference.model.index().joints[j].kind == crate::sim::JointKind::Slide
                });
                (name, if slide { 1e3 * e } else { e.to_degrees() })
            },
        ),
        root_tracking_rms_m: r.track.as_ref().map(|t| t.root_position_rms_m),
        trajectory: r.trajectory.clone(),
    }
}

/// Ascending frame indices as inclusive runs of consecutive frames.
pub fn frame_ranges(frames: &[usize]) -> Vec<[usize; 2]> {
    let mut out: Vec<[usize; 2]> = Vec::new();
    for &f in frames {
        match out.last_mut() {
            Some(r) if f == r[1] + 1 => r[1] = f,
            _ => out.push([f, f]),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn frame_ranges_join_consecutive_frames() {
        assert_eq!(
            super::frame_ranges(&[3, 4, 5, 9, 12, 13]),
            [[3, 5], [9, 9], [12, 13]]
        );
        assert!(super::frame_ranges(&[]).is_empty());
    }

    #[test]
    fn joint_reserves_rank_the_joint_rows_by_rms_and_skip_the_root() {
        // Synthetic rows: a root row with a large residual, an ankle and a hip.
        let rows = [
            "pelvis_ty",
            "ankle_angle_r",
            "hip_flexion_r",
            "knee_angle_r",
        ]
        .map(String::from);
        let root = [true, false, false, false];
        let residuals = vec![vec![500.0, 3.0, -4.0, 0.2], vec![500.0, -4.0, 0.0, 0.1]];
        let j = super::joint_reserves(&rows, &root, &residuals, 1.0);
        // ankle: sqrt((9 + 16) / 2) = 3.536, max 4; hip: sqrt(16 / 2) = 2.828, max 4; the knee
        // never exceeds 1 N m.
        assert_eq!(j.len(), 2);
        assert_eq!(
            (j[0].joint.as_str(), j[1].joint.as_str()),
            ("ankle_angle_r", "hip_flexion_r")
        );
        assert!((j[0].rms - 12.5f64.sqrt()).abs() < 1e-12 && j[0].max == 4.0);
        assert!((j[1].rms - 8f64.sqrt()).abs() < 1e-12 && j[1].max == 4.0);
    }
}
