//! Scores of model rollouts against human data, in the layout of the paper's Table III: one row
//! per joint and per EMG channel, one column pair (RMSE, r) per model, pooled rows (mean over
//! rows), and per-speed-bin values.
//!
//! Human EMG is normalised per channel by the peak of its mean over all bins; model activations
//! are used as they are (0..1); a channel mapped to several muscles takes their mean. Joint
//! angles are compared in radians and reported in degrees.

use std::collections::BTreeMap;

use super::bootstrap::{self, BinCycles, PairedTest, Uncertainty};
use super::map::ChannelMap;
use super::metrics::{MetricError, pearson, rmse};
use crate::io::schwartz2008::{Band, SpeedBin};

/// Model series standing for one channel, each with its scale (sign for angles).
type Members = Vec<(String, f64)>;

/// One model's waveforms per speed bin.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    pub label: String,
    /// bin name -> waveforms.
    pub bins: BTreeMap<String, Waveforms>,
}

/// Named series over the gait cycle; angles in radians, activations 0..1.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Waveforms {
    /// Percent of the gait cycle, increasing, covering 0..100.
    pub pct_gait: Vec<f64>,
    pub series: BTreeMap<String, Vec<f64>>,
    /// The single cycles behind `series` (same points), when the rollout has them: they give
    /// the bootstrap intervals.
    pub cycles: BTreeMap<String, Vec<Vec<f64>>>,
}

/// RMSE and r of one model on one channel (None: no data, shown "-" or "n/a").
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Cell {
    pub rmse: Option<f64>,
    pub r: Option<f64>,
    /// Points pooled.
    pub n: usize,
}

/// Whether a row is a joint angle or a muscle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    Joint,
    Muscle,
    /// A net joint moment (N m/kg), under [`moment_series`].
    Moment,
}

/// The name of a coordinate's net-moment series in [`Waveforms`].
pub fn moment_series(coordinate: &str) -> String {
    format!("moment:{coordinate}")
}

/// One channel's scores.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Row {
    pub kind: Kind,
    pub channel: String,
    /// Pooled over the matched bins, per model.
    pub pooled: Vec<Cell>,
    /// Per bin (in `ScoreTable::bins` order), per model.
    pub per_bin: Vec<Vec<Cell>>,
    /// Bootstrap 95% intervals over each model's cycles (None without cycles).
    pub intervals: Vec<Option<Uncertainty>>,
    /// Paired test of each model against the first (None for the first, or without matching
    /// cycles).
    pub paired: Vec<Option<PairedTest>>,
}

/// The scores of all models.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ScoreTable {
    pub models: Vec<String>,
    pub bins: Vec<String>,
    pub rows: Vec<Row>,
    /// Mean over joint rows, then over muscle rows, then over moment rows, per model.
    pub pooled_joints: Vec<Cell>,
    pub pooled_muscles: Vec<Cell>,
    pub pooled_moments: Vec<Cell>,
    /// Bins a model lacks, or channels it cannot supply: reported, never silent.
    pub warnings: Vec<String>,
}

/// Errors of the scoring stage.
#[derive(Debug, thiserror::Error)]
pub enum ScoreError {
    #[error("model `{model}`, bin `{bin}`: pct_gait must increase and cover 0..100")]
    Grid { model: String, bin: String },
    #[error(
        "model `{model}`, bin `{bin}`, series `{series}`: {len} values for {points} cycle points"
    )]
    Length {
        model: String,
        bin: String,
        series: String,
        len: usize,
        points: usize,
    },
    #[error(transparent)]
    Metric(#[from] MetricError),
}

fn resample(w: &Waveforms, y: &[f64], at: &[f64]) -> Vec<f64> {
    let x = &w.pct_gait;
    let mut j = 0;
    at.iter()
        .map(|&p| {
            while j + 2 < x.len() && x[j + 1] < p {
                j += 1;
            }
            let s = ((p - x[j]) / (x[j + 1] - x[j])).clamp(0.0, 1.0);
            y[j] + s * (y[j + 1] - y[j])
        })
        .collect()
}

/// The model series standing for a channel in one bin, resampled to the human points.
fn model_series(w: &Waveforms, members: &[(String, f64)], at: &[f64]) -> Option<Vec<f64>> {
    let mut sum = vec![0.0; at.len()];
    for (name, scale) in members {
        let y = w.series.get(name)?;
        for (s, v) in sum.iter_mut().zip(resample(w, y, at)) {
            *s += scale * v;
        }
    }
    let k = members.len() as f64;
    Some(sum.into_iter().map(|s| s / k).collect())
}

/// (human mean, model cycles) of one matched bin.
type BinPair = (Vec<f64>, Option<Vec<Vec<f64>>>);

/// The bins of one model as bootstrap input, when every bin has cycles.
fn as_bins(c: &[BinPair]) -> Option<Vec<BinCycles<'_>>> {
    c.iter()
        .map(|(h, cy)| {
            cy.as_ref().map(|cy| BinCycles {
                human: h,
                cycles: cy.clone(),
            })
        })
        .collect()
}

/// The model's single cycles for a channel in one bin, resampled to the human points.
fn model_cycles(w: &Waveforms, members: &[(String, f64)], at: &[f64]) -> Option<Vec<Vec<f64>>> {
    let per: Vec<&Vec<Vec<f64>>> = members
        .iter()
        .map(|(n, _)| w.cycles.get(n))
        .collect::<Option<_>>()?;
    let n = per[0].len();
    if n == 0 || per.iter().any(|c| c.len() != n) {
        return None;
    }
    let k = members.len() as f64;
    Some(
        (0..n)
            .map(|i| {
                let mut sum = vec![0.0; at.len()];
                for ((_, scale), cyc) in members.iter().zip(&per) {
                    for (s, v) in sum.iter_mut().zip(resample(w, &cyc[i], at)) {
                        *s += scale * v;
                    }
                }
                sum.into_iter().map(|s| s / k).collect()
            })
            .collect(),
    )
}

fn check_rollout(r: &Rollout) -> Result<(), ScoreError> {
    for (bin, w) in &r.bins {
        let x = &w.pct_gait;
        let ok = x.len() >= 2
            && x.windows(2).all(|p| p[1] > p[0])
            && x[0] <= 1e-9
            && x[x.len() - 1] >= 100.0 - 1e-9;
        if !ok {
            return Err(ScoreError::Grid {
                model: r.label.clone(),
                bin: bin.clone(),
            });
        }
        for (name, y) in &w.series {
            if y.len() != x.len() {
                return Err(ScoreError::Length {
                    model: r.label.clone(),
                    bin: bin.clone(),
                    series: name.clone(),
                    len: y.len(),
                    points: x.len(),
                });
            }
        }
    }
    Ok(())
}

fn cell(what: &str, human: &[f64], model: &[f64], scale: f64) -> Result<Cell, ScoreError> {
    if human.is_empty() {
        return Ok(Cell::default());
    }
    Ok(Cell {
        rmse: Some(rmse(what, human, model)? * scale),
        r: pearson(what, human, model)?,
        n: human.len(),
    })
}

fn mean_cells(rows: &[&Row], m: usize) -> Cell {
    let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    Cell {
        rmse: mean(rows.iter().filter_map(|r| r.pooled[m].rmse).collect()),
        r: mean(rows.iter().filter_map(|r| r.pooled[m].r).collect()),
        n: rows.iter().map(|r| r.pooled[m].n).sum(),
    }
}

/// Scores every rollout against the human bins on every mapped channel.
pub fn score(
    human: &[SpeedBin],
    rollouts: &[Rollout],
    map: &ChannelMap,
) -> Result<ScoreTable, ScoreError> {
    for r in rollouts {
        check_rollout(r)?;
    }
    let mut warnings = Vec::new();
    for r in rollouts {
        for b in human {
            if !r.bins.contains_key(&b.name) {
                warnings.push(format!(
                    "model `{}` has no speed bin `{}`: n/a there",
                    r.label, b.name
                ));
            }
        }
    }
    // Channel list: joints first, then muscles, in map order.
    let mut channels: Vec<(Kind, String, Members)> = Vec::new();
    for (ch, j) in &map.joints {
        channels.push((
            Kind::Joint,
            ch.clone(),
            vec![(j.coordinate.clone(), j.sign)],
        ));
    }
    // Moments only where a rollout supplies them (a solve does; rollout files do not).
    let supplied = |series: &str| {
        rollouts
            .iter()
            .any(|r| r.bins.values().any(|w| w.series.contains_key(series)))
    };
    for (ch, j) in map
        .moments
        .iter()
        .filter(|(_, j)| supplied(&moment_series(&j.coordinate)))
    {
        channels.push((
            Kind::Moment,
            ch.clone(),
            vec![(moment_series(&j.coordinate), j.sign)],
        ));
    }
    for (ch, muscles) in &map.emg {
        channels.push((
            Kind::Muscle,
            ch.clone(),
            muscles.iter().map(|m| (m.clone(), 1.0)).collect(),
        ));
    }
    let band_of = |kind: Kind, channel: &str, b: &'_ SpeedBin| -> Option<Band> {
        match kind {
            Kind::Joint => b.angles.get(channel).cloned(),
            Kind::Muscle => b.emg.get(channel).cloned(),
            Kind::Moment => b.moments.get(channel).cloned(),
        }
    };
    let mut rows = Vec::new();
    for (kind, channel, members) in &channels {
        // Human EMG: normalised by the peak of its mean over all bins.
        let peak = human
            .iter()
            .filter_map(|b| band_of(*kind, channel, b))
            .flat_map(|band| band.mean)
            .fold(f64::MIN, f64::max);
        let scale_h = if *kind == Kind::Muscle && peak > 0.0 {
            1.0 / peak
        } else {
            1.0
        };
        let report = if *kind == Kind::Joint {
            180.0 / std::f64::consts::PI
        } else {
            1.0
        };
        let mut pooled = Vec::new();
        let mut per_bin = vec![Vec::new(); human.len()];
        // Per model: (human mean, model cycles) per matched bin, for the bootstrap.
        let mut cycles: Vec<Vec<BinPair>> = Vec::new();
        for r in rollouts {
            let (mut hh, mut mm) = (Vec::new(), Vec::new());
            let mut missing = false;
            let mut mine = Vec::new();
            for (bi, b) in human.iter().enumerate() {
                let (Some(band), Some(w)) = (band_of(*kind, channel, b), r.bins.get(&b.name))
                else {
                    per_bin[bi].push(Cell::default());
                    continue;
                };
                let Some(model) = model_series(w, members, &band.pct_gait) else {
                    missing = true;
                    per_bin[bi].push(Cell::default());
                    continue;
                };
                let h: Vec<f64> = band.mean.iter().map(|v| v * scale_h).collect();
                per_bin[bi].push(cell(channel, &h, &model, report)?);
                mine.push((h.clone(), model_cycles(w, members, &band.pct_gait)));
                hh.extend(h);
                mm.extend(model);
            }
            if missing {
                let names: Vec<&str> = members.iter().map(|(n, _)| n.as_str()).collect();
                warnings.push(format!(
                    "model `{}` lacks {} for `{channel}`: \"-\"",
                    r.label,
                    names.join(", ")
                ));
            }
            pooled.push(cell(channel, &hh, &mm, report)?);
            cycles.push(mine);
        }
        let seed = |m: usize| 0x5eed_u64 ^ ((rows.len() as u64) << 32) ^ m as u64;
        let intervals = cycles
            .iter()
            .enumerate()
            .map(|(m, c)| as_bins(c).and_then(|b| bootstrap::intervals(&b, report, seed(m))))
            .collect();
        let paired = cycles
            .iter()
            .enumerate()
            .map(|(m, c)| {
                let (a, b) = (as_bins(&cycles[0])?, as_bins(c)?);
                (m > 0)
                    .then(|| bootstrap::paired(&a, &b, report, seed(1000 + m)))
                    .flatten()
            })
            .collect();
        rows.push(Row {
            kind: *kind,
            channel: channel.clone(),
            pooled,
            per_bin,
            intervals,
            paired,
        });
    }
    let of = |kind: Kind| -> Vec<&Row> { rows.iter().filter(|r| r.kind == kind).collect() };
    let m = rollouts.len();
    let pooled = |kind: Kind| (0..m).map(|i| mean_cells(&of(kind), i)).collect();
    let (pooled_joints, pooled_muscles, pooled_moments) = (
        pooled(Kind::Joint),
        pooled(Kind::Muscle),
        pooled(Kind::Moment),
    );
    Ok(ScoreTable {
        models: rollouts.iter().map(|r| r.label.clone()).collect(),
        bins: human.iter().map(|b| b.name.clone()).collect(),
        rows,
        pooled_joints,
        pooled_muscles,
        pooled_moments,
        warnings,
    })
}
