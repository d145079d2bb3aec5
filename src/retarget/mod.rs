//! Retargeting: reference motion on a target MJCF model, from recorded or normative motion.
//!
//! GMR-style (General Motion Retargeting, as MuscleMimic's GMR-Fit uses it) but exact: the
//! target follows the source's mimic-site poses by damped least squares on MuJoCo's site
//! Jacobians ([`fit`]), with joint limits and knee couplings held, not penalised. Sources:
//! gait-cycle-normalised joint angles turned into a periodic walk ([`walk`]), and recorded
//! OpenSim IK `.mot` files ([`source`], fitted by [`recorded`]). The fitted stride
//! is made periodic and smooth (12 Fourier harmonics per independent coordinate), put on the
//! ground ([`ground`]: the lowest foot point at z = 0), repeated over cycles with the pelvis
//! progressing at the walking speed, and differentiated on MuJoCo's configuration manifold
//! (`mj_differentiatePos`) for qvel and qacc. Written as an OpenSim `.mot` ([`write_mot`]) or a
//! MuscleMimic trajectory `.npz` ([`npz::write_npz`]).

mod analysis;
mod bins;
pub mod carry;
pub mod clips;
pub mod convention;
pub mod fit;
pub mod ground;
pub mod lab;
pub mod npz;
pub mod recorded;
pub mod sites;
pub mod source;
pub mod trial;
pub mod walk;

use std::collections::BTreeMap;
use std::path::Path;

use crate::io::gaitdata::{Band, SpeedBin};
use crate::sim::{JointKind, Model, SimError};
pub use analysis::Analysis;
pub use bins::{dataset_bin, walk_bin};
use carry::CarryOptions;
use fit::{FitOptions, Fitter, Weights, site_poses};
use walk::Periodic;

/// Errors of retargeting, naming the model, coordinate, site or frame involved.
#[derive(Debug, thiserror::Error)]
pub enum RetargetError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("model {model}: no coordinate `{name}`")]
    MissingCoordinate { model: String, name: String },
    #[error("model {model} lacks the mimic sites {sites} (add them with `mjcf add-mimic-sites`)")]
    MissingSites { model: String, sites: String },
    #[error("the fit did not converge at t = {time:.3} s after {iterations} iterations")]
    NoConvergence { time: f64, iterations: usize },
    #[error("{0}")]
    Data(String),
    #[error(transparent)]
    Storage(#[from] opensim_convert::storage::StorageError),
}

/// A reference motion on a target model: frames at `fps`, whole gait cycles of
/// `cycle_frames` frames each, starting at right heel strike.
#[derive(Debug, Clone)]
pub struct Reference {
    pub model: Model,
    pub fps: f64,
    pub cycle_frames: usize,
    pub qpos: Vec<Vec<f64>>,
    pub qvel: Vec<Vec<f64>>,
    pub qacc: Vec<Vec<f64>>,
    /// Walking speed (m/s) and stride time (s).
    pub speed: f64,
    pub stride_time: f64,
    /// Position RMSE per site (m), target against source, before the ground shift.
    pub site_rmse: BTreeMap<String, f64>,
    /// Mean over sites of the position RMSE of the per-frame fit itself, before smoothing (m).
    pub fit_site_rmse: f64,
    /// Largest penetration and float of the lowest foot point after smoothing (m).
    pub ground_error: (f64, f64),
    /// How the ground carries a walked stride ([`carry`]); None for recorded motion.
    pub carry: Option<carry::CarryReport>,
    /// For a carried walk, the ground reaction that carries it, per frame of one cycle (frame k
    /// of the reference takes entry k mod `cycle_frames`); empty otherwise.
    pub ground: Vec<Vec<ground::FootForce>>,
    /// Seconds spent fitting per frame.
    pub fit_seconds_per_frame: f64,
    /// Time of the first frame (s): 0 for walks, the recording's own for recorded motion.
    pub start: f64,
    /// Where the recording's lab frame lies in the model's world (recorded motion: markers, IK
    /// pelvis translations, force-plate loads); None for walks.
    pub lab: Option<lab::LabFrame>,
}

/// The root coordinate that carries forward progression, and its sign along the forward axis.
pub(crate) fn progression(model: &Model) -> Result<(usize, f64, usize), RetargetError> {
    let idx = model.index();
    if let Some(j) = idx
        .joint("root")
        .filter(|&j| idx.joints[j].kind == JointKind::Free)
    {
        // MyoFullBody: forward is -y, up is z.
        let adr = idx.joints[j].qpos_adr;
        return Ok((adr + 1, -1.0, adr + 2));
    }
    match (idx.joint("pelvis_tx"), idx.joint("pelvis_ty")) {
        (Some(x), Some(y)) => Ok((idx.joints[x].qpos_adr, 1.0, idx.joints[y].qpos_adr)),
        _ => Err(RetargetError::MissingCoordinate {
            model: model.label().to_owned(),
            name: "root (free) or pelvis_tx/pelvis_ty".into(),
        }),
    }
}

/// Smooths one stride of a coordinate (periodic samples) with the Fourier series.
fn smooth(samples: &[f64]) -> Vec<f64> {
    let n = samples.len();
    let mut mean = samples.to_vec();
    mean.push(samples[0]);
    let band = Band {
        pct_gait: (0..=n).map(|k| 100.0 * k as f64 / n as f64).collect(),
        mean,
        sd: vec![0.0; n + 1],
    };
    let f = Periodic::fit_harmonics(&band, walk::HARMONICS);
    (0..n).map(|k| f.at(k as f64 / n as f64)).collect()
}

/// Retargets a periodic walk of `bin`, built on `source`, onto `target`: `cycles` gait cycles
/// of `cycle_frames` frames each.
pub fn walk_reference(
    source: &Model,
    target: &Model,
    bin: &SpeedBin,
    cycles: usize,
    cycle_frames: usize,
    weights: &BTreeMap<String, Weights>,
) -> Result<Reference, RetargetError> {
    let walk = walk::periodic_walk(source, bin, cycle_frames)?;
    let (fitter, names, targets, coords) = prepare_fit(source, target, &walk.qpos, weights)?;
    let h = walk.stride_time / cycle_frames as f64;

    // Fit the stride twice round, so the first frame is warm-started like every other.
    let (fitted, fit_seconds_per_frame) = fit_frames(&fitter, &targets, &coords, h, 2)?;

    // Smooth the independent coordinates, then re-derive the coupled ones.
    let (fwd, _, up) = progression(target)?;
    let mut stride = fitted.clone();
    for i in independent_qpos(target) {
        let s = smooth(&fitted.iter().map(|q| q[i]).collect::<Vec<_>>());
        for (q, v) in stride.iter_mut().zip(s) {
            q[i] = v;
        }
    }
    tidy(target, &mut stride);
    // Fit quality before the ground shift, which moves every site alike.
    let site_rmse = site_rmse(target, &stride, &targets, &names)?;
    let fit_site_rmse = mean(&self::site_rmse(target, &fitted, &targets, &names)?);
    // Ground: the root's height and progression chosen so that the ground can carry the walk,
    // the lowest foot point on z = 0 as nearly as that allows.
    let axes = carry::RootAxes {
        forward_qpos: fwd,
        forward_dof: dof_of(target, fwd),
        forward_sign: progression(target)?.1,
        up_qpos: up,
        up_dof: dof_of(target, up),
    };
    let carried =
        carry::carry_stride(target, &mut stride, h, &axes, bin, &CarryOptions::default())?;
    let ground_error = (carried.report.penetration_m, carried.report.float_m);

    // Velocities and accelerations on the periodic stride, then the cycles with progression.
    let m = cycle_frames;
    let (mut qvel1, mut qacc1) = (Vec::with_capacity(m), Vec::with_capacity(m));
    for k in 0..m {
        let (v, a) = central(
            target,
            &stride[(k + m - 1) % m],
            &stride[k],
            &stride[(k + 1) % m],
            h,
        );
        qvel1.push(v);
        qacc1.push(a);
    }
    let (fwd_dof, sign) = (axes.forward_dof, axes.forward_sign);
    // A free joint's linear velocity is in the world frame, so progression adds to it directly.
    let mut out = Reference {
        model: target.clone(),
        fps: 1.0 / h,
        cycle_frames: m,
        qpos: vec![],
        qvel: vec![],
        qacc: vec![],
        speed: walk.speed,
        stride_time: walk.stride_time,
        site_rmse,
        fit_site_rmse,
        ground_error,
        fit_seconds_per_frame,
        start: 0.0,
        lab: None,
        carry: Some(carried.report),
        ground: carried.forces,
    };
    for k in 0..cycles * m {
        let t = k as f64 * h;
        let mut q = stride[k % m].clone();
        q[fwd] += sign * walk.speed * t;
        let mut v = qvel1[k % m].clone();
        v[fwd_dof] += sign * walk.speed;
        out.qpos.push(q);
        out.qvel.push(v);
        out.qacc.push(qacc1[k % m].clone());
    }
    Ok(out)
}

/// Writes the reference's coordinates as an OpenSim `.mot` (hinges in degrees, slides in m;
/// free and ball joints as their qpos components).
pub fn write_mot(reference: &Reference, path: &Path, overwrite: bool) -> Result<(), RetargetError> {
    let model = &reference.model;
    let mut labels = Vec::new();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    for j in &model.index().joints {
        let comps: Vec<(String, usize, f64)> = match j.kind {
            JointKind::Hinge => vec![(j.name.clone(), j.qpos_adr, 180.0 / std::f64::consts::PI)],
            JointKind::Slide => vec![(j.name.clone(), j.qpos_adr, 1.0)],
            JointKind::Free => ["tx", "ty", "tz", "qw", "qx", "qy", "qz"]
                .iter()
                .enumerate()
                .map(|(i, c)| (format!("{}_{c}", j.name), j.qpos_adr + i, 1.0))
                .collect(),
            JointKind::Ball => ["qw", "qx", "qy", "qz"]
                .iter()
                .enumerate()
                .map(|(i, c)| (format!("{}_{c}", j.name), j.qpos_adr + i, 1.0))
                .collect(),
        };
        for (name, adr, scale) in comps {
            labels.push(name);
            columns.push(reference.qpos.iter().map(|q| q[adr] * scale).collect());
        }
    }
    let mut header = BTreeMap::new();
    header.insert("inDegrees".to_owned(), "yes".to_owned());
    let storage = opensim_convert::storage::Storage {
        name: "Coordinates".into(),
        header,
        labels,
        time: (0..reference.qpos.len())
            .map(|k| k as f64 / reference.fps)
            .collect(),
        columns,
    };
    storage.write(path, overwrite)?;
    Ok(())
}

/// The fitter for `target` following `poses` of `source`: site targets, and the coordinates the
/// two share (same name and kind) as coordinate targets.
#[allow(clippy::type_complexity)]
pub(crate) fn prepare_fit(
    source: &Model,
    target: &Model,
    poses: &[Vec<f64>],
    weights: &BTreeMap<String, Weights>,
) -> Result<(Fitter, Vec<String>, Vec<Vec<fit::SitePose>>, Vec<Vec<f64>>), RetargetError> {
    let names: Vec<String> = weights.keys().cloned().collect();
    let missing: Vec<&str> = names
        .iter()
        .filter(|s| source.index().site(s).is_none())
        .map(String::as_str)
        .collect();
    if !missing.is_empty() {
        return Err(RetargetError::MissingSites {
            model: source.label().to_owned(),
            sites: missing.join(", "),
        });
    }
    let mut targets = site_poses(source, poses, &names)?;
    in_plane(source, target, &names, &mut targets)?;
    let mut fitter = Fitter::new(target, weights, FitOptions::default())?;
    let shared: Vec<String> = target
        .index()
        .joints
        .iter()
        .filter(|j| {
            j.kind.nq() == 1
                && source
                    .index()
                    .joint(&j.name)
                    .is_some_and(|s| source.index().joints[s].kind == j.kind)
        })
        .map(|j| j.name.clone())
        .collect();
    let shared = fitter.with_coordinates(&shared, fit::COORDINATE_WEIGHT);
    // (qpos address in the source, sign from the source's convention to the target's)
    let adr: Vec<(usize, f64)> = shared
        .iter()
        .map(|n| {
            let s = source.index().joint(n).expect("shared");
            let t = target.index().joint(n).expect("shared");
            let sign = convention::flexion_sign(source, s) * convention::flexion_sign(target, t);
            (source.index().joints[s].qpos_adr, sign)
        })
        .collect();
    let coords = poses
        .iter()
        .map(|q| adr.iter().map(|&(a, sign)| sign * q[a]).collect())
        .collect();
    Ok((fitter, names, targets, coords))
}

/// For a planar target (no sideways root translation) fitted to a 3D source: each frame's site
/// targets moved sideways, together, so that the pelvis site lies in the target's plane. The
/// plane cannot follow a subject who walks off the lab's axis (an overground trial's pelvis_tz),
/// and the distance would stand as a site error on every site, frame after frame.
fn in_plane(
    source: &Model,
    target: &Model,
    names: &[String],
    targets: &mut [Vec<fit::SitePose>],
) -> Result<(), RetargetError> {
    if lab::LabFrame::lateral(target) || !lab::LabFrame::lateral(source) {
        return Ok(());
    }
    let Some(p) = names.iter().position(|n| n == "pelvis_mimic") else {
        return Ok(());
    };
    let side = lab::LabFrame::of(source).rotation * nalgebra::Vector3::z();
    let mut d = target.make_data();
    d.set_pose(target.qpos0())?;
    let site = target.site_id("pelvis_mimic")?;
    let plane = side.dot(&nalgebra::Vector3::from(d.site_pos(site)));
    for frame in targets.iter_mut() {
        let shift = side * (plane - side.dot(&frame[p].pos));
        frame.iter_mut().for_each(|s| s.pos += shift);
    }
    Ok(())
}

/// Fits every frame in order, each warm-started from the one before (the first from the
/// default pose), `passes` times round (2 for a periodic stride: the second pass starts from
/// the last frame). Returns the last pass and the seconds per fitted frame.
pub(crate) fn fit_frames(
    fitter: &Fitter,
    targets: &[Vec<fit::SitePose>],
    coords: &[Vec<f64>],
    h: f64,
    passes: usize,
) -> Result<(Vec<Vec<f64>>, f64), RetargetError> {
    let started = std::time::Instant::now();
    let model = fitter.model();
    let mut d = model.make_data();
    let mut q = model.qpos0().to_vec();
    let mut fitted = vec![Vec::new(); targets.len()];
    for pass in 0..passes {
        for k in 0..targets.len() {
            let prev = (pass > 0 || k > 0).then(|| q.clone());
            q = fitter
                .fit_frame(
                    &mut d,
                    &targets[k],
                    &coords[k],
                    &q,
                    prev.as_deref(),
                    k as f64 * h,
                )?
                .qpos;
            fitted[k] = q.clone();
        }
    }
    let per_frame = started.elapsed().as_secs_f64() / (passes * targets.len()).max(1) as f64;
    Ok((fitted, per_frame))
}

/// qpos addresses of the coordinates no joint equality fixes.
pub(crate) fn independent_qpos(model: &Model) -> Vec<usize> {
    let coupled: std::collections::BTreeSet<usize> = model
        .joint_couplings()
        .iter()
        .map(|c| model.index().joints[c.dependent].qpos_adr)
        .collect();
    (0..model.nq()).filter(|i| !coupled.contains(i)).collect()
}

/// After smoothing: unit root quaternion, limits (smoothing may overshoot one the fit sat on),
/// then the couplings.
pub(crate) fn tidy(model: &Model, frames: &mut [Vec<f64>]) {
    let index = model.index();
    let coupled: std::collections::BTreeSet<usize> = model
        .joint_couplings()
        .iter()
        .map(|c| index.joints[c.dependent].qpos_adr)
        .collect();
    let limited: Vec<(usize, [f64; 2])> = index
        .joints
        .iter()
        .filter(|j| j.kind.nq() == 1 && !coupled.contains(&j.qpos_adr))
        .filter_map(|j| j.range.map(|r| (j.qpos_adr, r)))
        .collect();
    let quats: Vec<usize> = index
        .joints
        .iter()
        .filter(|j| j.kind == JointKind::Free)
        .map(|j| j.qpos_adr + 3)
        .collect();
    for q in frames.iter_mut() {
        for &a in &quats {
            let n = (q[a..a + 4].iter().map(|x| x * x).sum::<f64>()).sqrt();
            q[a..a + 4].iter_mut().for_each(|x| *x /= n);
        }
        for &(adr, [lo, hi]) in &limited {
            q[adr] = q[adr].clamp(lo, hi);
        }
        model.apply_couplings(q);
    }
}

/// Lowers each frame's vertical root coordinate `up` by `shift`; returns the largest
/// penetration and float of the lowest foot point (`low`) that remain.
pub(crate) fn lower_by(
    frames: &mut [Vec<f64>],
    shift: &[f64],
    low: &[f64],
    up: usize,
) -> (f64, f64) {
    let mut error = (0.0_f64, 0.0_f64);
    for ((q, s), l) in frames.iter_mut().zip(shift).zip(low) {
        q[up] -= s;
        error.0 = error.0.max(s - l);
        error.1 = error.1.max(l - s);
    }
    error
}

/// The dof of the translational or hinge qpos coordinate `adr`.
pub(crate) fn dof_of(model: &Model, adr: usize) -> usize {
    model
        .index()
        .joints
        .iter()
        .find(|j| j.qpos_adr <= adr && adr < j.qpos_adr + j.kind.nq())
        .map(|j| j.dof_adr + (adr - j.qpos_adr))
        .expect("a coordinate of the model")
}

/// Central-difference velocity and acceleration at `here` on the configuration manifold.
pub(crate) fn central(
    model: &Model,
    before: &[f64],
    here: &[f64],
    after: &[f64],
    h: f64,
) -> (Vec<f64>, Vec<f64>) {
    let nv = model.nv();
    let step = |a: &[f64], b: &[f64]| {
        let mut v = vec![0.0; nv];
        model.differentiate_pos(&mut v, h, a, b);
        v
    };
    let (back, ahead) = (step(before, here), step(here, after));
    let vel = back
        .iter()
        .zip(&ahead)
        .map(|(a, b)| 0.5 * (a + b))
        .collect();
    let acc = back.iter().zip(&ahead).map(|(a, b)| (b - a) / h).collect();
    (vel, acc)
}

/// Lowest foot point (z) per frame.
pub(crate) fn lowest_feet(model: &Model, frames: &[Vec<f64>]) -> Result<Vec<f64>, RetargetError> {
    let feet = ground::Feet::of(model);
    let mut d = model.make_data();
    frames
        .iter()
        .map(|q| {
            d.set_pose(q)?;
            let (r, l) = feet.lowest(&d);
            Ok(r.min(l))
        })
        .collect()
}

/// The mean of per-site values.
pub fn mean(per_site: &BTreeMap<String, f64>) -> f64 {
    per_site.values().sum::<f64>() / per_site.len().max(1) as f64
}

/// Position RMSE per site, fitted frames against the source's site poses.
pub(crate) fn site_rmse(
    model: &Model,
    frames: &[Vec<f64>],
    targets: &[Vec<fit::SitePose>],
    names: &[String],
) -> Result<BTreeMap<String, f64>, RetargetError> {
    let poses = site_poses(model, frames, names)?;
    Ok(names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            // Frames where the site was not seen (NaN target) do not count.
            let (sum, seen) = poses
                .iter()
                .zip(targets)
                .map(|(p, t)| (p[i].pos - t[i].pos).norm_squared())
                .filter(|e| e.is_finite())
                .fold((0.0, 0usize), |(s, k), e| (s + e, k + 1));
            (name.clone(), (sum / seen.max(1) as f64).sqrt())
        })
        .collect())
}
