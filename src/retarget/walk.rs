//! A periodic multi-cycle walk from gait-cycle-normalised joint angles (Schwartz 2008 at one
//! speed bin, Falisse 2019), on a model with OpenSim's coordinate names (MyoFullBody, MM240).
//!
//! Each angle is a Fourier series of 12 harmonics fitted to the mean waveform after removing
//! its end-to-end drift, so the walk is smooth and periodic; the left leg is the right shifted
//! by half a cycle. Timing follows Hof's dimensionless gait parameters: with L the model's leg
//! length (hip centre height over the lowest foot point), stride time 2 sqrt(L/g) / cadence and
//! speed speed_hat sqrt(g L). The pelvis tilts with the data, the lumbar joint keeps the torso
//! upright, the pelvis progresses at the walking speed, and its height keeps the lowest foot on
//! the ground.

use std::f64::consts::PI;

use crate::io::gaitdata::{Band, SpeedBin};
use crate::sim::Model;

use super::RetargetError;
use super::ground::Feet;

/// Data-set channel -> model coordinate (right side; `_l` the same, half a cycle later).
/// Plug-in-Gait and OpenSim share these senses: flexion, adduction, internal rotation and
/// dorsiflexion positive.
pub const LEG_CHANNELS: [(&str, &str); 5] = [
    ("Hip Flex/Extension", "hip_flexion"),
    ("Hip Ad/Abduction", "hip_adduction"),
    ("Hip Int/External Rotation", "hip_rotation"),
    ("Knee Flex/Extension", "knee_angle"),
    ("Ankle Dorsi/Plantarflexion", "ankle_angle"),
];
pub const PELVIC_TILT: &str = "Pelvic Ant/Posterior Tilt";
/// Harmonics kept in every coordinate.
pub const HARMONICS: usize = 12;
const G: f64 = 9.81;

/// A smooth periodic signal of the cycle fraction.
#[derive(Debug, Clone)]
pub struct Periodic {
    a0: f64,
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl Periodic {
    /// Least-squares Fourier fit (by quadrature on the uniform samples) of a 0..100 % waveform
    /// whose last sample repeats the first cycle point; the end-to-end drift is removed first.
    pub fn fit(band: &Band) -> Periodic {
        Periodic::fit_harmonics(band, HARMONICS)
    }

    /// [`Periodic::fit`] with `harmonics` harmonics.
    pub fn fit_harmonics(band: &Band, harmonics: usize) -> Periodic {
        let n = band.mean.len() - 1;
        let drift = band.mean[n] - band.mean[0];
        let x: Vec<f64> = (0..n)
            .map(|k| band.mean[k] - drift * k as f64 / n as f64 + drift / 2.0)
            .collect();
        let h = harmonics.min((n - 1) / 2);
        let coef = |f: &dyn Fn(f64) -> f64| {
            2.0 / n as f64 * (0..n).map(|k| x[k] * f(k as f64 / n as f64)).sum::<f64>()
        };
        Periodic {
            a0: x.iter().sum::<f64>() / n as f64,
            cos: (1..=h)
                .map(|j| coef(&|p| (2.0 * PI * j as f64 * p).cos()))
                .collect(),
            sin: (1..=h)
                .map(|j| coef(&|p| (2.0 * PI * j as f64 * p).sin()))
                .collect(),
        }
    }

    /// Value at cycle fraction `phase`.
    pub fn at(&self, phase: f64) -> f64 {
        self.a0
            + self
                .cos
                .iter()
                .zip(&self.sin)
                .enumerate()
                .map(|(j, (c, s))| {
                    let w = 2.0 * PI * (j + 1) as f64 * phase;
                    c * w.cos() + s * w.sin()
                })
                .sum::<f64>()
    }

    /// Mean over the cycle.
    pub fn mean(&self) -> f64 {
        self.a0
    }
}

/// One stride of a walk on a model: `frames` poses evenly spaced over the stride time.
#[derive(Debug, Clone)]
pub struct Walk {
    pub model: Model,
    /// Seconds per stride.
    pub stride_time: f64,
    /// m/s
    pub speed: f64,
    /// m, hip centre over the lowest foot point.
    pub leg_length: f64,
    /// qpos per frame (frame k at k / frames of the stride); progression removed from the
    /// forward root coordinate (add `speed * t`).
    pub qpos: Vec<Vec<f64>>,
    /// MuJoCo world axis of progression (MyoFullBody: -y).
    pub forward: [f64; 3],
}

fn coordinate(model: &Model, name: &str) -> Result<usize, RetargetError> {
    let j = model
        .joint_id(name)
        .map_err(|_| RetargetError::MissingCoordinate {
            model: model.label().to_owned(),
            name: name.to_owned(),
        })?;
    Ok(model.index().joints[j].qpos_adr)
}

/// Builds one stride of `bin` on `model` (which must have a free root joint named `root` and
/// OpenSim leg coordinate names) with `frames` poses.
pub fn periodic_walk(model: &Model, bin: &SpeedBin, frames: usize) -> Result<Walk, RetargetError> {
    let gait = bin.gait.ok_or_else(|| {
        RetargetError::Data(format!("speed bin `{}` has no speed and cadence", bin.name))
    })?;
    let band = |ch: &str| {
        bin.angles.get(ch).ok_or_else(|| {
            RetargetError::Data(format!("speed bin `{}` has no channel `{ch}`", bin.name))
        })
    };
    let root = model
        .joint_id("root")
        .map_err(|_| RetargetError::MissingCoordinate {
            model: model.label().to_owned(),
            name: "root (free joint)".into(),
        })?;
    let root_adr = model.index().joints[root].qpos_adr;
    let mut legs = Vec::new();
    for (ch, coord) in LEG_CHANNELS {
        let f = Periodic::fit(band(ch)?);
        legs.push((
            coordinate(model, &format!("{coord}_r"))?,
            coordinate(model, &format!("{coord}_l"))?,
            f,
        ));
    }
    let tilt = Periodic::fit(band(PELVIC_TILT)?);
    let lumbar = coordinate(model, "flex_extension")?;
    let ranges: Vec<Option<[f64; 2]>> = model.index().joints.iter().map(|j| j.range).collect();
    let adr_range = |adr: usize| {
        model
            .index()
            .joints
            .iter()
            .zip(&ranges)
            .find(|(j, _)| j.qpos_adr == adr && j.kind.nq() == 1)
            .and_then(|(_, r)| *r)
    };
    let clamp = |adr: usize, v: f64| adr_range(adr).map(|[lo, hi]| v.clamp(lo, hi)).unwrap_or(v);

    let feet = Feet::of(model);
    let mut data = model.make_data();
    let mut pose = |phase: f64| -> Result<(Vec<f64>, f64), RetargetError> {
        let mut q = model.qpos0().to_vec();
        for (r, l, f) in &legs {
            q[*r] = clamp(*r, f.at(phase));
            q[*l] = clamp(*l, f.at(phase + 0.5));
        }
        // Anterior pelvic tilt turns the pelvis top forward: about +x in MyoFullBody's world
        // (right side -x, forward -y); the lumbar joint extends by as much.
        let t = tilt.at(phase);
        let (s, c) = (0.5 * t).sin_cos();
        q[root_adr + 3..root_adr + 7].copy_from_slice(&[c, s, 0.0, 0.0]);
        q[lumbar] = clamp(lumbar, t);
        model.apply_couplings(&mut q);
        data.set_pose(&q)?;
        let (lr, ll) = feet.lowest(&data);
        Ok((q, lr.min(ll)))
    };
    // Leg length: hip centre over the lowest foot point at the default pose.
    let mut d0 = model.make_data();
    d0.set_pose(model.qpos0())?;
    let (lr, ll) = feet.lowest(&d0);
    let hip = d0.body_pos(model.body_id("femur_r")?);
    let leg_length = hip[2] - lr.min(ll);
    if leg_length.is_nan() || leg_length <= 0.3 {
        return Err(RetargetError::Data(format!(
            "{}: leg length {leg_length:.3} m from the feet is implausible",
            model.label()
        )));
    }
    let stride_time = 2.0 * (leg_length / G).sqrt() / gait.cadence;
    let speed = gait.speed * (G * leg_length).sqrt();
    let mut qpos = Vec::with_capacity(frames);
    for k in 0..frames {
        let (mut q, low) = pose(k as f64 / frames as f64)?;
        q[root_adr + 2] -= low;
        qpos.push(q);
    }
    Ok(Walk {
        model: model.clone(),
        stride_time,
        speed,
        leg_length,
        qpos,
        forward: [0.0, -1.0, 0.0],
    })
}
