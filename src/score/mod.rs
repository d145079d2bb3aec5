//! The benchmark's verdict: agreement between human and model waveforms. Metrics follow
//! Section V of the benchmark paper: RMSE (magnitude) and Pearson r (shape) per joint and
//! muscle, on the waveforms pooled across all gait-cycle points of the matched speed bins.

pub mod metrics;
