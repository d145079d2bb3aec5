//! A reference's quality metrics, MuscleMimic's (musclemimic 0.1.0,
//! `utils/retarget/msk_metrics.py` and the thresholds of `massive_compare.py`) with ours beside
//! them: per-site position RMSE, joint-limit violations per coordinate and frame (tolerance
//! 1e-5), ground penetration (% of frames deeper than 1 mm, and the deepest), floating (the
//! lowest foot point over the clip; MuscleMimic fails a clip above 2.5 cm), the tendon jump
//! detector (relative step change of a tendon's length against ten times its running mean,
//! at least 1e-3 of its length at qpos0; MuscleMimic fails a clip above 0.05), and fitting speed.

use std::collections::BTreeMap;

use super::{Reference, RetargetError, ground, mean};

/// MuscleMimic's tolerances and thresholds.
pub const JOINT_TOLERANCE: f64 = 1e-5;
pub const PENETRATION_TOLERANCE_M: f64 = 1e-3;
pub const FLOAT_THRESHOLD_M: f64 = 0.025;
pub const TENDON_JUMP_THRESHOLD: f64 = 0.05;
const JUMP_FACTOR: f64 = 10.0;
const MIN_RELATIVE_JUMP: f64 = 1e-3;
const JUMP_EMA: f64 = 0.01;

/// Quality metrics of a reference.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Analysis {
    pub model: String,
    pub frames: usize,
    pub fps: f64,
    pub speed_m_per_s: f64,
    pub stride_time_s: f64,
    /// Per site, after smoothing (what is written), m.
    pub site_position_rmse: BTreeMap<String, f64>,
    pub mean_site_position_rmse: f64,
    /// The per-frame fit's, before smoothing, m.
    pub mean_fit_site_position_rmse: f64,
    /// Percent of (independent coordinate, frame) checks outside the range by more than 1e-5.
    pub joint_limit_violation_pct: f64,
    /// Percent of frames whose lowest foot point is more than 1 mm below the ground.
    pub ground_penetration_pct: f64,
    pub max_penetration_m: f64,
    /// Percent of frames whose lowest foot point is more than 2.5 cm above the ground.
    pub floating_pct: f64,
    /// The lowest foot point over the whole clip (MuscleMimic's floating height), m.
    pub float_height_m: f64,
    pub max_float_m: f64,
    /// Largest relative tendon-length step the jump detector flagged (0 when none).
    pub tendon_max_jump: f64,
    /// Whether that exceeds MuscleMimic's 0.05.
    pub tendon_jump: bool,
    pub fit_ms_per_frame: f64,
    pub fit_frames_per_second: f64,
    /// Independent coordinates held at a limit (within 1e-4 of a bound) on more than 5% of the
    /// frames, with that percentage: a fit that sits at a limit follows its own range, not the
    /// motion (a wrong sign convention, a source outside the target's range).
    pub held_at_limit_pct: BTreeMap<String, f64>,
}

/// A coordinate within this of a bound is at the limit.
pub const AT_LIMIT_TOLERANCE: f64 = 1e-4;
/// Share of frames at a limit that the analysis flags (percent).
pub const AT_LIMIT_FLAG_PCT: f64 = 5.0;

impl Analysis {
    /// One line per coordinate held at a limit, for stderr and the report.
    pub fn limit_warnings(&self) -> Vec<String> {
        self.held_at_limit_pct
            .iter()
            .map(|(name, pct)| {
                format!(
                    "{}: `{name}` is held at a joint limit on {pct:.0}% of frames (a sign \
                     convention or a motion outside the model's range?)",
                    self.model
                )
            })
            .collect()
    }
}

/// Per independent limited coordinate, the percentage of frames within
/// [`AT_LIMIT_TOLERANCE`] of a bound, where it exceeds [`AT_LIMIT_FLAG_PCT`].
fn held_at_limit(r: &Reference) -> BTreeMap<String, f64> {
    let model = &r.model;
    let (independent, _) = model.coupling_map(model.qpos0());
    let n = r.qpos.len().max(1) as f64;
    model
        .index()
        .joints
        .iter()
        .filter(|j| j.kind.nq() == 1 && independent.contains(&j.dof_adr))
        .filter_map(|j| {
            let [lo, hi] = j.range?;
            let at = r
                .qpos
                .iter()
                .filter(|q| {
                    let v = q[j.qpos_adr];
                    v <= lo + AT_LIMIT_TOLERANCE || v >= hi - AT_LIMIT_TOLERANCE
                })
                .count();
            let pct = 100.0 * at as f64 / n;
            (pct > AT_LIMIT_FLAG_PCT).then(|| (j.name.clone(), pct))
        })
        .collect()
}

impl Analysis {
    pub fn of(r: &Reference) -> Result<Analysis, RetargetError> {
        let model = &r.model;
        // Independent coordinates only: coupled ones follow their polynomials, as MuJoCo does.
        let (independent, _) = model.coupling_map(model.qpos0());
        let limited: Vec<(usize, [f64; 2])> = model
            .index()
            .joints
            .iter()
            .filter(|j| j.kind.nq() == 1 && independent.contains(&j.dof_adr))
            .filter_map(|j| j.range.map(|range| (j.qpos_adr, range)))
            .collect();
        let violations = r
            .qpos
            .iter()
            .flat_map(|q| {
                limited.iter().filter(move |(adr, [lo, hi])| {
                    q[*adr] < lo - JOINT_TOLERANCE || q[*adr] > hi + JOINT_TOLERANCE
                })
            })
            .count();
        let checks = (limited.len() * r.qpos.len()).max(1);

        let feet = ground::Feet::of(model);
        let mut d = model.make_data();
        let zeros = vec![0.0; model.nv()];
        let length0 = model.tendon_length0();
        let mut lows = Vec::with_capacity(r.qpos.len());
        let (mut previous, mut ema): (Option<Vec<f64>>, Vec<f64>) = (None, vec![]);
        let mut max_jump = 0.0_f64;
        for (k, q) in r.qpos.iter().enumerate() {
            d.set_kinematics(q, &zeros)?;
            let (right, left) = feet.lowest(&d);
            lows.push(right.min(left));
            let lengths = d.tendon_lengths().to_vec();
            if let Some(prev) = &previous {
                let rel: Vec<f64> = lengths
                    .iter()
                    .zip(prev)
                    .zip(length0)
                    .map(|((l, p), l0)| (l - p).abs() / l0.max(1e-6))
                    .collect();
                if k == 1 {
                    ema = rel.clone();
                } else {
                    for (e, x) in ema.iter_mut().zip(&rel) {
                        *e = (1.0 - JUMP_EMA) * *e + JUMP_EMA * x;
                    }
                }
                for (x, e) in rel.iter().zip(&ema) {
                    if *x > (JUMP_FACTOR * e).max(MIN_RELATIVE_JUMP) {
                        max_jump = max_jump.max(*x);
                    }
                }
            }
            previous = Some(lengths);
        }
        let n = lows.len().max(1) as f64;
        let pct =
            |f: &dyn Fn(f64) -> bool| 100.0 * lows.iter().filter(|&&z| f(z)).count() as f64 / n;
        Ok(Analysis {
            model: model.label().to_owned(),
            frames: r.qpos.len(),
            fps: r.fps,
            speed_m_per_s: r.speed,
            stride_time_s: r.stride_time,
            mean_site_position_rmse: mean(&r.site_rmse),
            mean_fit_site_position_rmse: r.fit_site_rmse,
            site_position_rmse: r.site_rmse.clone(),
            joint_limit_violation_pct: 100.0 * violations as f64 / checks as f64,
            ground_penetration_pct: pct(&|z| z < -PENETRATION_TOLERANCE_M),
            max_penetration_m: r.ground_error.0,
            floating_pct: pct(&|z| z > FLOAT_THRESHOLD_M),
            float_height_m: lows.iter().copied().fold(f64::INFINITY, f64::min),
            max_float_m: r.ground_error.1,
            tendon_max_jump: max_jump,
            tendon_jump: max_jump > TENDON_JUMP_THRESHOLD,
            fit_ms_per_frame: 1e3 * r.fit_seconds_per_frame,
            fit_frames_per_second: 1.0 / r.fit_seconds_per_frame.max(1e-300),
            held_at_limit_pct: held_at_limit(r),
        })
    }
}
