//! Human gait reference data as the scoring stage uses it: per speed bin, mean and SD
//! waveforms over the gait cycle for EMG channels and joint angles (radians), under the data
//! set's own channel names.

use std::collections::BTreeMap;

/// A mean waveform with its standard deviation over the gait cycle.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Band {
    /// Percent of the gait cycle (0..100).
    pub pct_gait: Vec<f64>,
    pub mean: Vec<f64>,
    pub sd: Vec<f64>,
}

/// One speed bin: EMG channels and joint angles by the file's names.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpeedBin {
    pub name: String,
    pub emg: BTreeMap<String, Band>,
    /// Radians.
    pub angles: BTreeMap<String, Band>,
    /// Spatiotemporal means, where the data set gives them.
    pub gait: Option<GaitParams>,
    /// The ipsilateral leg's ground reaction over its own cycle, in body weights, where the
    /// data set gives it: [`GRF_FORE_AFT`] (anterior positive) and [`GRF_VERTICAL`].
    pub grf: BTreeMap<String, Band>,
    /// Internal joint moments in N m/kg, where the data set gives them, under its own names.
    pub moments: BTreeMap<String, Band>,
}

/// The ground-reaction channels, as Schwartz 2008 names them.
pub const GRF_FORE_AFT: &str = "Anterior/Posterior";
pub const GRF_VERTICAL: &str = "Vertical";

/// Bin means of the spatiotemporal parameters, dimensionless after Hof (1996): speed
/// v / sqrt(g L), cadence (steps/s) sqrt(L / g), step length / L, with L the leg length.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GaitParams {
    pub speed: f64,
    pub cadence: f64,
    pub step_length: f64,
    /// Ipsilateral foot off, fraction of the cycle.
    pub foot_off: f64,
}

impl Band {
    /// Mean and (population) SD across trials at each point, skipping trials where a value is
    /// NaN (a channel not recorded in that trial). `trials[t][k]` is trial t at point k.
    pub fn across(pct_gait: Vec<f64>, trials: &[Vec<f64>]) -> (Band, usize) {
        let kept: Vec<&Vec<f64>> = trials
            .iter()
            .filter(|t| t.iter().all(|v| v.is_finite()))
            .collect();
        let n = kept.len().max(1) as f64;
        let mean: Vec<f64> = (0..pct_gait.len())
            .map(|k| kept.iter().map(|t| t[k]).sum::<f64>() / n)
            .collect();
        let sd = (0..pct_gait.len())
            .map(|k| (kept.iter().map(|t| (t[k] - mean[k]).powi(2)).sum::<f64>() / n).sqrt())
            .collect();
        (Band { pct_gait, mean, sd }, kept.len())
    }
}
