//! Gait events and cycle normalisation: heel strikes from the vertical ground reaction force with
//! a threshold and hysteresis, or from the kinematics when there is no force (Zeni, Richards and
//! Higginson 2008: the heel is farthest ahead of the pelvis at heel strike); walking speed per
//! cycle (the pelvis's forward travel over the stride time); and resampling of a signal over
//! one cycle to 101 points (0, 1, ..., 100 % of the cycle), the field's convention.

/// Heel-strike detection settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrikeSettings {
    /// Contact when the vertical force rises through this (N).
    pub threshold_n: f64,
    /// Contact ends only when the force falls below threshold - hysteresis (N).
    pub hysteresis_n: f64,
    /// Contacts shorter than this are ignored as noise (s).
    pub min_stance_s: f64,
}

impl Default for StrikeSettings {
    fn default() -> Self {
        StrikeSettings {
            threshold_n: 20.0,
            hysteresis_n: 10.0,
            min_stance_s: 0.1,
        }
    }
}

/// Errors of the gait-event stage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GaitError {
    #[error("{what}: time is not increasing at sample {index}")]
    Time { what: String, index: usize },
    #[error("{what}: {index} samples of time but {other} of signal")]
    Length {
        what: String,
        index: usize,
        other: usize,
    },
    #[error(
        "{what}: no heel strike found (vertical force never rises through {threshold} N after being below it)"
    )]
    NoStrike { what: String, threshold: f64 },
    #[error(
        "{what}: no heel strike found (the heel never peaks ahead of the pelvis; is it a walk?)"
    )]
    NoKinematicStrike { what: String },
    #[error("{what}: value {index} is not finite")]
    NonFinite { what: String, index: usize },
}

fn check(what: &str, time: &[f64], y: &[f64]) -> Result<(), GaitError> {
    if time.len() != y.len() {
        return Err(GaitError::Length {
            what: what.into(),
            index: time.len(),
            other: y.len(),
        });
    }
    if let Some(i) = time
        .windows(2)
        .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(GaitError::Time {
            what: what.into(),
            index: i + 1,
        });
    }
    if let Some(index) = y.iter().position(|v| !v.is_finite()) {
        return Err(GaitError::NonFinite {
            what: what.into(),
            index,
        });
    }
    Ok(())
}

/// Heel-strike times (s) of one foot from its vertical GRF: the force rises through the
/// threshold after having been below threshold - hysteresis, and contact lasts at least
/// `min_stance_s`. The time is interpolated linearly between samples.
pub fn heel_strikes(
    what: &str,
    time: &[f64],
    fz: &[f64],
    s: &StrikeSettings,
) -> Result<Vec<f64>, GaitError> {
    check(what, time, fz)?;
    let off = s.threshold_n - s.hysteresis_n;
    // A trial that starts in stance has no observed strike until the foot has left the ground.
    let mut in_stance = fz.first().is_some_and(|&f| f >= off);
    let mut strikes: Vec<(f64, usize)> = Vec::new();
    let mut valid = Vec::new();
    for i in 1..fz.len() {
        if !in_stance && fz[i - 1] < s.threshold_n && fz[i] >= s.threshold_n {
            let frac = (s.threshold_n - fz[i - 1]) / (fz[i] - fz[i - 1]);
            strikes.push((time[i - 1] + frac * (time[i] - time[i - 1]), i));
            in_stance = true;
        } else if in_stance && fz[i] < off {
            in_stance = false;
            if let Some(&(t0, _)) = strikes.last() {
                if time[i] - t0 >= s.min_stance_s {
                    valid.push(t0);
                }
                strikes.pop();
            }
        }
    }
    // A contact still under way at the end counts if long enough.
    if let Some(&(t0, _)) = strikes.last()
        && time[time.len() - 1] - t0 >= s.min_stance_s
    {
        valid.push(t0);
    }
    if valid.is_empty() {
        return Err(GaitError::NoStrike {
            what: what.into(),
            threshold: s.threshold_n,
        });
    }
    Ok(valid)
}

/// Shortest stride a kinematic heel strike may end (s): a peak must be the largest within
/// half of this on either side, which no walking or running stride undercuts.
pub const MIN_STRIDE_S: f64 = 0.5;

/// Heel-strike times (s) of one foot from kinematics, after Zeni et al. (2008): the local
/// maxima of the heel's forward position relative to the pelvis (`heel_ahead`, m, along the
/// direction of progression), each the largest within `MIN_STRIDE_S / 2` either side and above
/// the signal's mean, its time refined by a parabola through the peak and its neighbours.
pub fn heel_strikes_from_kinematics(
    what: &str,
    time: &[f64],
    heel_ahead: &[f64],
) -> Result<Vec<f64>, GaitError> {
    check(what, time, heel_ahead)?;
    let n = time.len();
    if n < 3 {
        return Err(GaitError::NoKinematicStrike { what: what.into() });
    }
    let dt = (time[n - 1] - time[0]) / (n - 1) as f64;
    let half = ((0.5 * MIN_STRIDE_S / dt).round() as usize).max(1);
    let mean = heel_ahead.iter().sum::<f64>() / n as f64;
    let mut strikes = Vec::new();
    // Peaks at the first or last sample are not observed maxima.
    for k in 1..n - 1 {
        let (lo, hi) = (k.saturating_sub(half), (k + half).min(n - 1));
        let y = heel_ahead[k];
        // Ties go to the first sample of a plateau.
        let largest = (lo..=hi).all(|j| heel_ahead[j] < y || (heel_ahead[j] == y && j >= k));
        if y > mean && largest && k > lo && k < hi {
            let (a, b, c) = (heel_ahead[k - 1], y, heel_ahead[k + 1]);
            let den = a - 2.0 * b + c;
            let shift = if den < 0.0 { 0.5 * (a - c) / den } else { 0.0 };
            strikes.push(time[k] + shift.clamp(-0.5, 0.5) * (time[k + 1] - time[k]));
        }
    }
    if strikes.is_empty() {
        return Err(GaitError::NoKinematicStrike { what: what.into() });
    }
    Ok(strikes)
}

/// Walking speed (m/s) over each cycle between consecutive `strikes`: the pelvis's forward
/// travel (`pelvis_forward`, m, sampled at `time`, linearly interpolated) over the stride time.
pub fn cycle_speeds(
    what: &str,
    time: &[f64],
    pelvis_forward: &[f64],
    strikes: &[f64],
) -> Result<Vec<f64>, GaitError> {
    check(what, time, pelvis_forward)?;
    let at = |t: f64| {
        let j = time.partition_point(|&x| x <= t).clamp(1, time.len() - 1);
        let s = (t - time[j - 1]) / (time[j] - time[j - 1]);
        pelvis_forward[j - 1] + s * (pelvis_forward[j] - pelvis_forward[j - 1])
    };
    Ok(strikes
        .windows(2)
        .map(|w| (at(w[1]) - at(w[0])) / (w[1] - w[0]))
        .collect())
}

/// The strikes inside the span of `time` (a recording's first to last sample).
pub fn strikes_within(strikes: &[f64], time: &[f64]) -> Vec<f64> {
    let (t0, t1) = (time[0], time[time.len() - 1]);
    strikes
        .iter()
        .copied()
        .filter(|&t| t >= t0 && t <= t1)
        .collect()
}

/// `y(t)` resampled at 101 points from `t0` to `t1` (0..100 % of the cycle), linearly.
pub fn normalise_cycle(
    what: &str,
    time: &[f64],
    y: &[f64],
    t0: f64,
    t1: f64,
) -> Result<[f64; 101], GaitError> {
    check(what, time, y)?;
    let mut out = [0.0; 101];
    let mut j = 0;
    for (k, o) in out.iter_mut().enumerate() {
        let t = t0 + (t1 - t0) * k as f64 / 100.0;
        while j + 2 < time.len() && time[j + 1] < t {
            j += 1;
        }
        let (ta, tb) = (time[j], time[j + 1]);
        let s = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
        *o = y[j] + s * (y[j + 1] - y[j]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strikes_of_a_synthetic_force_are_at_the_threshold_crossings() {
        // Synthetic (named so): stance as a raised bump of 700 N, 0.6 s long, every 1.1 s.
        let dt = 0.001;
        let t: Vec<f64> = (0..4000).map(|i| i as f64 * dt).collect();
        let f: Vec<f64> = t
            .iter()
            .map(|&t| {
                let p = (t - 0.2).rem_euclid(1.1);
                if p < 0.6 {
                    700.0 * (std::f64::consts::PI * p / 0.6).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let s = heel_strikes("synthetic", &t, &f, &StrikeSettings::default()).unwrap();
        // Crossing of 20 N: 700 sin(pi p / 0.6) = 20 -> p = 0.6 asin(20/700) / pi.
        let p = 0.6 * (20.0f64 / 700.0).asin() / std::f64::consts::PI;
        assert_eq!(s.len(), 4);
        for (k, ts) in s.iter().enumerate() {
            assert!(
                (ts - (0.2 + 1.1 * k as f64 + p)).abs() < 1e-5,
                "strike {k}: {ts}"
            );
        }
    }

    #[test]
    fn kinematic_strikes_of_a_synthetic_heel_are_at_its_peaks() {
        // Synthetic (named so): heel ahead of the pelvis as 0.3 cos(2 pi (t - t0) / T), so the
        // peaks, the strikes, are at t0 + k T; sampled at 100 Hz off the peaks.
        let (t0, stride) = (0.237, 1.08);
        let t: Vec<f64> = (0..400).map(|i| i as f64 * 0.01).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 0.3 * (2.0 * std::f64::consts::PI * (t - t0) / stride).cos())
            .collect();
        let s = heel_strikes_from_kinematics("synthetic", &t, &y).unwrap();
        assert_eq!(s.len(), 4);
        for (k, ts) in s.iter().enumerate() {
            // A parabola through three samples of a cosine: within 0.1 ms of the peak.
            assert!(
                (ts - (t0 + stride * k as f64)).abs() < 1e-4,
                "strike {k}: {ts}"
            );
        }
        // A pelvis moving at 1.3 m/s: every cycle's speed is 1.3.
        let pelvis: Vec<f64> = t.iter().map(|t| 0.5 + 1.3 * t).collect();
        for v in cycle_speeds("synthetic", &t, &pelvis, &s).unwrap() {
            assert!((v - 1.3).abs() < 1e-12, "{v}");
        }
    }

    #[test]
    fn cycle_normalisation_is_exact_for_a_linear_signal() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.02).collect();
        let y: Vec<f64> = t.iter().map(|t| 3.0 * t - 1.0).collect();
        let c = normalise_cycle("synthetic", &t, &y, 0.1, 0.9).unwrap();
        for (k, v) in c.iter().enumerate() {
            let tk = 0.1 + 0.8 * k as f64 / 100.0;
            assert!((v - (3.0 * tk - 1.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_series_are_refused() {
        let e = heel_strikes(
            "grf",
            &[0.0, 0.1, 0.1],
            &[0.0, 1.0, 2.0],
            &StrikeSettings::default(),
        );
        assert_eq!(
            e,
            Err(GaitError::Time {
                what: "grf".into(),
                index: 2
            })
        );
        let e = heel_strikes(
            "grf",
            &[0.0, 0.1, 0.2],
            &[0.0, 1.0, 2.0],
            &StrikeSettings::default(),
        );
        assert!(matches!(e, Err(GaitError::NoStrike { .. })));
    }
}
