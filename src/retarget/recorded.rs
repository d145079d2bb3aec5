//! Recorded (non-periodic) motion onto a target, from source poses or from site targets given
//! directly: frames fitted in order from the default pose,
//! each warm-started from the one before; independent coordinates smoothed with a zero-phase
//! 4th-order Butterworth low-pass at 8 Hz (above the ~6 Hz walking kinematics occupy: IK output
//! is already filtered once, and a 6 Hz pass cut subject01's swing knee peak by 1.2 degrees),
//! the ground shift with a 2 Hz one, lowered where a frame would still penetrate; qvel and qacc
//! by central differences on the configuration manifold, the first and last frame dropped (as
//! MuscleMimic does).

use std::collections::BTreeMap;

use super::fit::{FitOptions, Fitter, SitePose, Weights};
use super::sites::SiteTargets;
use super::{
    Reference, RetargetError, central, fit_frames, independent_qpos, lower_by, lowest_feet, mean,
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

/// Penetration left after the smooth shift (m); MuscleMimic counts frames deeper than 1 mm.
const PENETRATION_TOLERANCE: f64 = 5e-4;

/// The vertical shift that puts the lowest foot point on the ground: low-passed at 2 Hz, then
/// lowered where a frame would still penetrate by adding the low-passed penetration back, until
/// none is deeper than 0.5 mm (MuscleMimic raises such frames one by one, which is not smooth).
fn ground_shift(low: &[f64], fps: f64) -> Result<Vec<f64>, RetargetError> {
    let mut shift = lowpass(low, GROUND_CUTOFF, fps)?;
    for _ in 0..50 {
        let under: Vec<f64> = low
            .iter()
            .zip(&shift)
            .map(|(l, s)| (l - s).min(0.0))
            .collect();
        if under.iter().all(|u| -u <= PENETRATION_TOLERANCE) {
            break;
        }
        // 1.5x: the filter spreads a dip over its neighbours and flattens it.
        for (s, u) in shift.iter_mut().zip(lowpass(&under, GROUND_CUTOFF, fps)?) {
            *s += 1.5 * u;
        }
    }
    Ok(shift)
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
    fit_recorded(&fitter, &names, &targets, &coords, fps)
}

/// Fits site targets given directly ([`super::sites`]) onto `target`, a model that has the
/// sites; the reference is written for `plain` (the same model without the marker sites that
/// were added for the fit: the coordinates are the same).
pub fn sites_reference(
    target: &Model,
    plain: &Model,
    clip: &SiteTargets,
) -> Result<Reference, RetargetError> {
    let fitter = Fitter::new(target, &clip.weights, FitOptions::default())?;
    let names: Vec<String> = clip.weights.keys().cloned().collect();
    let coords = vec![Vec::new(); clip.frames.len()];
    let mut r = fit_recorded(&fitter, &names, &clip.frames, &coords, clip.fps)?;
    r.model = plain.clone();
    Ok(r)
}

/// Fits the frames in order, smooths, tidies and grounds them, and differentiates.
fn fit_recorded(
    fitter: &Fitter,
    names: &[String],
    targets: &[Vec<SitePose>],
    coords: &[Vec<f64>],
    fps: f64,
) -> Result<Reference, RetargetError> {
    let target = fitter.model();
    if targets.len() < 3 {
        return Err(RetargetError::Data(format!(
            "{} frames; at least 3 are needed",
            targets.len()
        )));
    }
    let h = 1.0 / fps;
    let (fitted, fit_seconds_per_frame) = fit_frames(fitter, targets, coords, h, 1)?;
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
    let rmse = site_rmse(target, &frames, targets, names)?;
    let fit_site_rmse = mean(&site_rmse(target, &fitted, targets, names)?);
    let (_, _, up) = progression(target)?;
    let low = lowest_feet(target, &frames)?;
    let shift = ground_shift(&low, fps)?;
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
        fit_site_rmse,
        ground_error,
        fit_seconds_per_frame,
        start: 0.0,
        lab: None,
        carry: None,
        ground: Vec::new(),
    })
}
