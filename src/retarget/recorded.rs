//! Recorded (non-periodic) motion onto a target: frames fitted in order from the default pose,
//! each warm-started from the one before; independent coordinates smoothed with a zero-phase
//! 4th-order Butterworth low-pass at 8 Hz (above the ~6 Hz walking kinematics occupy: IK output
//! is already filtered once, and a 6 Hz pass cut subject01's swing knee peak by 1.2 degrees),
//! the ground shift with a 2 Hz one; qvel and qacc by central differences on the configuration manifold, the
//! first and last frame dropped (as MuscleMimic does).

use std::collections::BTreeMap;

use super::fit::Weights;
use super::{
    Reference, RetargetError, central, fit_frames, independent_qpos, lower_by, lowest_feet,
    prepare_fit, progression, site_rmse, tidy,
};
use crate::emg::filter::Sos;
use crate::sim::Model;

/// Low-pass cut-offs (Hz) for the coordinates and for the vertical ground shift.
const COORDINATE_CUTOFF: f64 = 8.0;
const GROUND_CUTOFF: f64 = 2.0;

fn lowpass(x: &[f64], cutoff: f64, fps: f64) -> Result<Vec<f64>, RetargetError> {
    let f = Sos::lowpass(4, cutoff.min(0.45 * fps), fps)
        .map_err(|e| RetargetError::Data(e.to_string()))?;
    f.filtfilt(x)
        .map_err(|e| RetargetError::Data(format!("{e} (the recording is too short to filter)")))
}

/// Fits `poses` of `source` (at `fps`) onto `target`.
pub fn recorded_reference(
    source: &Model,
    target: &Model,
    poses: &[Vec<f64>],
    fps: f64,
    weights: &BTreeMap<String, Weights>,
) -> Result<Reference, RetargetError> {
    let (fitter, names, targets, coords) = prepare_fit(source, target, poses, weights)?;
    let h = 1.0 / fps;
    let (fitted, fit_seconds_per_frame) = fit_frames(&fitter, &targets, &coords, h, 1)?;
    let mut frames = fitted.clone();
    for i in independent_qpos(target) {
        let s = lowpass(
            &fitted.iter().map(|q| q[i]).collect::<Vec<_>>(),
            COORDINATE_CUTOFF,
            fps,
        )?;
        for (q, v) in frames.iter_mut().zip(s) {
            q[i] = v;
        }
    }
    tidy(target, &mut frames);
    // Fit quality before the ground shift, which moves every site alike.
    let rmse = site_rmse(target, &frames, &targets, &names)?;
    let (_, _, up) = progression(target)?;
    let low = lowest_feet(target, &frames)?;
    let shift = lowpass(&low, GROUND_CUTOFF, fps)?;
    let ground_error = lower_by(&mut frames, &shift, &low, up);
    let (mut qpos, mut qvel, mut qacc) = (vec![], vec![], vec![]);
    for k in 1..frames.len() - 1 {
        let (v, a) = central(target, &frames[k - 1], &frames[k], &frames[k + 1], h);
        qpos.push(frames[k].clone());
        qvel.push(v);
        qacc.push(a);
    }
    let n = qpos.len();
    Ok(Reference {
        model: target.clone(),
        fps,
        cycle_frames: n,
        qpos,
        qvel,
        qacc,
        speed: 0.0,
        stride_time: n as f64 * h,
        site_rmse: rmse,
        ground_error,
        fit_seconds_per_frame,
    })
}
