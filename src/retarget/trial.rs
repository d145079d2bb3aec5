//! A recorded trial's kinematics as OpenSim's InverseDynamicsTool and AnalyzeTool prepare them,
//! for inverse dynamics with measured loads: the IK coordinates padded and low-passed
//! ([`crate::emg::opensim_filter`], 6 Hz by default), posed on the target directly when the
//! target has the file's coordinates (the IK's own model, converted by `mjcf from-osim`, or
//! MM240-3D), otherwise on the source and fitted onto the target ([`super::fit`]); then speeds
//! and accelerations by 9-point (8th-order) central differences on MuJoCo's configuration
//! manifold, over the padded signal so the first and last frames get them too.
//!
//! OpenSim takes the derivatives of quintic GCV splines through the padded, filtered samples.
//! At 60 Hz with a 6 Hz cut-off the 9-point differences reproduce those splines' speeds to
//! 5e-5 rad/s and accelerations to 1e-4 of their peak (subject01's walk), where 3-point
//! differences are 3e-2 rad/s off. The root is not lowered onto the floor: the force plates
//! fix the lab frame, and the ground reaction is the measured one.

use std::collections::BTreeMap;

use opensim_convert::storage::Storage;

use super::fit::Weights;
use super::lab::LabFrame;
use super::source::{self, From, MotOptions, MotPoses};
use super::{Reference, RetargetError, fit_frames, lowest_feet, mean, prepare_fit, site_rmse};
use crate::emg::opensim_filter;
use crate::sim::Model;

/// OpenSim's usual `lowpass_cutoff_frequency_for_coordinates` (Hz).
pub const DEFAULT_CUTOFF_HZ: f64 = 6.0;

/// Frames beyond each end that the stencil reads.
const MARGIN: usize = 4;

/// 8th-order central differences: first and second derivative weights on -4..=4.
const D1: [f64; 9] = [
    1.0 / 280.0,
    -4.0 / 105.0,
    1.0 / 5.0,
    -4.0 / 5.0,
    0.0,
    4.0 / 5.0,
    -1.0 / 5.0,
    4.0 / 105.0,
    -1.0 / 280.0,
];
const D2: [f64; 9] = [
    -1.0 / 560.0,
    8.0 / 315.0,
    -1.0 / 5.0,
    8.0 / 5.0,
    -205.0 / 72.0,
    8.0 / 5.0,
    -1.0 / 5.0,
    8.0 / 315.0,
    -1.0 / 560.0,
];

/// A recorded IK file and how to read it.
#[derive(Debug, Clone, Copy)]
pub struct TrialInput<'a> {
    pub storage: &'a Storage,
    /// The file, for messages.
    pub label: &'a str,
    pub map: &'a BTreeMap<String, From>,
    /// The `.osim` the IK was solved on, when known (its knee range decides the knee's sign).
    pub osim_ranges: Option<&'a BTreeMap<String, [f64; 2]>>,
    /// Low-pass cut-off (Hz); 0 or less: unfiltered.
    pub cutoff: f64,
}

/// How the trial reached the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Route {
    /// The target has the file's coordinates: posed directly.
    Direct,
    /// Posed on the source and fitted onto the target by its mimic sites.
    Fitted,
}

/// A trial on one model.
#[derive(Debug, Clone)]
pub struct Trial {
    pub reference: Reference,
    pub route: Route,
    /// Conventions decided and columns skipped, for the user.
    pub notes: Vec<String>,
}

/// The file's columns padded and filtered as OpenSim's tools do, with [`MARGIN`] frames of the
/// padded signal kept beyond each end.
fn filtered(input: &TrialInput<'_>) -> Result<Storage, RetargetError> {
    let s = input.storage;
    let n = s.len();
    if n < 2 * MARGIN + 1 {
        return Err(RetargetError::Data(format!(
            "{}: {n} rows; a recorded trial needs at least {}",
            input.label,
            2 * MARGIN + 1
        )));
    }
    let dt = (s.time[n - 1] - s.time[0]) / (n - 1) as f64;
    let columns = s
        .columns
        .iter()
        .map(|c| {
            let (padded, p) = if input.cutoff > 0.0 {
                opensim_filter::lowpass_padded(c, dt, input.cutoff)
            } else {
                (opensim_filter::pad(c, MARGIN), MARGIN)
            };
            padded[p - MARGIN..p + n + MARGIN].to_vec()
        })
        .collect();
    let time = (0..n + 2 * MARGIN)
        .map(|k| s.time[0] + (k as f64 - MARGIN as f64) * dt)
        .collect();
    Ok(Storage {
        name: s.name.clone(),
        header: s.header.clone(),
        labels: s.labels.clone(),
        time,
        columns,
    })
}

/// Speed and acceleration at frame `k` of `frames` by the 9-point stencil on the manifold.
fn derivatives(model: &Model, frames: &[Vec<f64>], k: usize, h: f64) -> (Vec<f64>, Vec<f64>) {
    let nv = model.nv();
    let (mut v, mut a) = (vec![0.0; nv], vec![0.0; nv]);
    let mut step = vec![0.0; nv];
    for (i, (w1, w2)) in D1.iter().zip(&D2).enumerate() {
        if i == MARGIN {
            continue;
        }
        // Exponential coordinates of frame k + i - 4 about frame k.
        model.differentiate_pos(&mut step, 1.0, &frames[k], &frames[k + i - MARGIN]);
        for d in 0..nv {
            v[d] += w1 * step[d] / h;
            a[d] += w2 * step[d] / (h * h);
        }
    }
    (v, a)
}

/// The trial on `target`: directly when the target takes the file's coordinates, else posed
/// on `source` and fitted by `weights`.
pub fn trial_reference(
    source: &Model,
    target: &Model,
    input: &TrialInput<'_>,
    weights: &BTreeMap<String, Weights>,
) -> Result<Trial, RetargetError> {
    let ext = filtered(input)?;
    let options = MotOptions {
        map: input.map,
        ignore_missing: false,
        osim_ranges: input.osim_ranges,
    };
    let (route, posed_on, read) = match source::mot_poses(target, &ext, input.label, &options) {
        Ok(read) => (Route::Direct, target, read),
        Err(_) => (
            Route::Fitted,
            source,
            source::mot_poses(source, &ext, input.label, &options)?,
        ),
    };
    let MotPoses {
        fps, poses, notes, ..
    } = read;
    let h = 1.0 / fps;
    let started = std::time::Instant::now();
    let (frames, rmse, fit_rmse) = match route {
        Route::Direct => (poses, BTreeMap::new(), 0.0),
        Route::Fitted => {
            let (fitter, names, targets, coords) = prepare_fit(source, target, &poses, weights)?;
            let (fitted, _) = fit_frames(&fitter, &targets, &coords, h, 1)?;
            let rmse = site_rmse(target, &fitted, &targets, &names)?;
            let m = mean(&rmse);
            (fitted, rmse, m)
        }
    };
    let fit_seconds = started.elapsed().as_secs_f64();
    let n = frames.len() - 2 * MARGIN;
    let (mut qpos, mut qvel, mut qacc) = (vec![], vec![], vec![]);
    for k in MARGIN..MARGIN + n {
        let (v, a) = derivatives(target, &frames, k, h);
        qpos.push(frames[k].clone());
        qvel.push(v);
        qacc.push(a);
    }
    let low = lowest_feet(target, &qpos)?;
    let ground_error = low
        .iter()
        .fold((0.0_f64, 0.0_f64), |(p, f), &z| (p.max(-z), f.max(z)));
    let speed = walking_speed(target, &qpos, h)?;
    let reference = Reference {
        model: target.clone(),
        fps,
        cycle_frames: n,
        qpos,
        qvel,
        qacc,
        speed,
        stride_time: n as f64 * h,
        site_rmse: rmse,
        fit_site_rmse: fit_rmse,
        ground_error,
        fit_seconds_per_frame: fit_seconds / frames.len() as f64,
        start: input.storage.time[0],
        lab: Some(LabFrame::of(posed_on)),
        carry: None,
        ground: Vec::new(),
    };
    Ok(Trial {
        reference,
        route,
        notes,
    })
}

/// The mean walking speed (m/s): the whole body's centre of mass, its horizontal path from the
/// first frame to the last over the time between them (MuJoCo's z is up).
fn walking_speed(model: &Model, qpos: &[Vec<f64>], h: f64) -> Result<f64, RetargetError> {
    if qpos.len() < 2 {
        return Ok(0.0);
    }
    let mut d = model.make_data();
    let mut com = |q: &[f64]| -> Result<[f64; 3], RetargetError> {
        d.set_pose(q)?;
        Ok(d.subtree_com(0))
    };
    let (a, b) = (com(&qpos[0])?, com(&qpos[qpos.len() - 1])?);
    Ok((b[0] - a[0]).hypot(b[1] - a[1]) / ((qpos.len() - 1) as f64 * h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stencils_differentiate_polynomials_of_degree_eight_exactly() {
        // sum w1_i i^p = p! [p == 1] and sum w2_i i^p = p! [p == 2] for p <= 8 (9 for the
        // antisymmetric first derivative): the order conditions of the two stencils.
        for p in 0..=8u32 {
            let s1: f64 = (0..9)
                .map(|i| D1[i] * (i as f64 - 4.0).powi(p as i32))
                .sum();
            let s2: f64 = (0..9)
                .map(|i| D2[i] * (i as f64 - 4.0).powi(p as i32))
                .sum();
            let f1 = if p == 1 { 1.0 } else { 0.0 };
            let f2 = if p == 2 { 2.0 } else { 0.0 };
            assert!(
                (s1 - f1).abs() < 1e-12 && (s2 - f2).abs() < 1e-12,
                "p = {p}"
            );
        }
    }
}
