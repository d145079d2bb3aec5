//! Uncertainty of a model's scores over its gait cycles: percentile bootstrap 95% intervals of
//! RMSE and r (the model's cycles resampled with replacement within each speed bin, the mean
//! waveform and the metrics recomputed), and a paired bootstrap test between two models that
//! have the same number of cycles per bin (the same resampled indices for both, so cycle i of
//! one is compared with cycle i of the other: the same stretch of the reference motion).
//!
//! Deterministic: a fixed-seed SplitMix64 per channel and model, so the same inputs give the
//! same intervals on any thread count.

use super::metrics::{pearson, rmse};

/// Resamples per interval or test.
pub const RESAMPLES: usize = 1000;

/// A 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

/// Bootstrap intervals of one model on one channel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Uncertainty {
    pub rmse: Interval,
    pub r: Option<Interval>,
    /// Cycles resampled (over all bins).
    pub cycles: usize,
}

/// A paired comparison of model `b` against model `a` on one channel: the bootstrap
/// distribution of (b - a); two-sided p-values for "no difference".
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PairedTest {
    pub rmse_difference: f64,
    pub rmse_p: f64,
    pub r_difference: Option<f64>,
    pub r_p: Option<f64>,
}

/// One bin's human mean and a model's cycles, all at the human's points.
pub struct BinCycles<'a> {
    pub human: &'a [f64],
    pub cycles: Vec<Vec<f64>>,
}

struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Pooled (human, model-mean) series for resample indices `idx[bin]`.
fn pooled(bins: &[BinCycles], idx: &[Vec<usize>]) -> (Vec<f64>, Vec<f64>) {
    let (mut h, mut m) = (Vec::new(), Vec::new());
    for (b, ix) in bins.iter().zip(idx) {
        h.extend_from_slice(b.human);
        let k = ix.len() as f64;
        m.extend((0..b.human.len()).map(|p| ix.iter().map(|&i| b.cycles[i][p]).sum::<f64>() / k));
    }
    (h, m)
}

fn percentile(mut v: Vec<f64>) -> Interval {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    Interval {
        lo: at(0.025),
        hi: at(0.975),
    }
}

fn draws(bins: &[BinCycles], rng: &mut SplitMix) -> Vec<Vec<usize>> {
    bins.iter()
        .map(|b| {
            (0..b.cycles.len())
                .map(|_| rng.below(b.cycles.len()))
                .collect()
        })
        .collect()
}

/// Percentile intervals of RMSE (in `scale` units) and r; `None` without cycles.
pub fn intervals(bins: &[BinCycles], scale: f64, seed: u64) -> Option<Uncertainty> {
    if bins.is_empty() || bins.iter().any(|b| b.cycles.is_empty()) {
        return None;
    }
    let mut rng = SplitMix(seed);
    let (mut rm, mut rr) = (Vec::with_capacity(RESAMPLES), Vec::with_capacity(RESAMPLES));
    for _ in 0..RESAMPLES {
        let (h, m) = pooled(bins, &draws(bins, &mut rng));
        rm.push(rmse("bootstrap", &h, &m).ok()? * scale);
        if let Ok(Some(r)) = pearson("bootstrap", &h, &m) {
            rr.push(r);
        }
    }
    Some(Uncertainty {
        rmse: percentile(rm),
        r: (rr.len() == RESAMPLES).then(|| percentile(rr)),
        cycles: bins.iter().map(|b| b.cycles.len()).sum(),
    })
}

/// Paired bootstrap of model `b` against `a` (same cycle counts per bin); `None` otherwise.
pub fn paired(a: &[BinCycles], b: &[BinCycles], scale: f64, seed: u64) -> Option<PairedTest> {
    if a.len() != b.len()
        || a.is_empty()
        || a.iter()
            .zip(b)
            .any(|(x, y)| x.cycles.len() != y.cycles.len() || x.cycles.is_empty())
    {
        return None;
    }
    let all: Vec<Vec<usize>> = a.iter().map(|x| (0..x.cycles.len()).collect()).collect();
    let stat = |idx: &[Vec<usize>]| -> Option<(f64, Option<f64>)> {
        let (ha, ma) = pooled(a, idx);
        let (hb, mb) = pooled(b, idx);
        let dr = rmse("paired", &hb, &mb).ok()? * scale - rmse("paired", &ha, &ma).ok()? * scale;
        let dc = match (
            pearson("paired", &hb, &mb).ok()?,
            pearson("paired", &ha, &ma).ok()?,
        ) {
            (Some(x), Some(y)) => Some(x - y),
            _ => None,
        };
        Some((dr, dc))
    };
    let (d_rmse, d_r) = stat(&all)?;
    let mut rng = SplitMix(seed);
    let (mut below_r, mut above_r, mut below_c, mut above_c, mut n_c) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    for _ in 0..RESAMPLES {
        let (dr, dc) = stat(&draws(a, &mut rng))?;
        below_r += usize::from(dr <= 0.0);
        above_r += usize::from(dr >= 0.0);
        if let Some(dc) = dc {
            n_c += 1;
            below_c += usize::from(dc <= 0.0);
            above_c += usize::from(dc >= 0.0);
        }
    }
    let p =
        |below: usize, above: usize, n: usize| (2.0 * below.min(above) as f64 / n as f64).min(1.0);
    Some(PairedTest {
        rmse_difference: d_rmse,
        rmse_p: p(below_r, above_r, RESAMPLES),
        r_difference: d_r,
        r_p: (d_r.is_some() && n_c == RESAMPLES).then(|| p(below_c, above_c, n_c)),
    })
}
