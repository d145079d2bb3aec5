//! Measured external loads (OpenSim ExternalLoads: force plates) on a MuJoCo model, as
//! OpenSim's `ExternalForce::computeForce` applies them: at each instant the force and torque,
//! turned from the frame they are expressed in into the world, act on the named body, the force
//! at its point (expressed in ground or in a body; the body's origin when the file gives none).
//! Ground data are in the lab frame, which [`LabFrame`] places in the model's world; the
//! generalised force is J_p' F + J_r' T (`mj_applyFT`). Bodies match by name, or through a map
//! for models whose feet are named otherwise.
//!
//! The same loads can come from a kinematic replay instead of plates ([`MeasuredLoads::placed`]):
//! the ground reaction its QP placed at the feet, each force at a point fixed in its foot body,
//! linear in time between the frames. Tracking a walk with them is CMC's setting: the forward
//! simulation has no contact, and the loads that carried the replay carry it.

use std::collections::BTreeMap;

use opensim_convert::{BoundLoads, ExternalForce};

use super::SolveError;
use crate::retarget::Reference;
use crate::retarget::ground::FootForce;
use crate::retarget::lab::LabFrame;
use crate::sim::{Data, Model};

/// A frame a force, torque or point is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Frame {
    Ground,
    Body(usize),
}

/// One force with its model bodies.
#[derive(Debug, Clone)]
struct Placed {
    body: usize,
    force_frame: Frame,
    point_frame: Frame,
}

/// External loads bound to a model.
#[derive(Debug, Clone)]
pub struct MeasuredLoads {
    source: Source,
}

#[derive(Debug, Clone)]
enum Source {
    /// OpenSim ExternalLoads (force plates).
    Plates {
        loads: BoundLoads,
        placed: Vec<Placed>,
        lab: LabFrame,
    },
    /// A replay's ground reaction, sampled at its frames.
    Placed(PlacedGround),
}

/// Ground forces per frame, their points in their bodies' frames.
#[derive(Debug, Clone)]
struct PlacedGround {
    start: f64,
    dt: f64,
    frames: Vec<Vec<FootForce>>,
}

/// What the loads apply at one instant, in the world frame.
#[derive(Debug, Clone, Copy, Default)]
pub struct Wrench {
    pub body: usize,
    pub force: [f64; 3],
    pub point: [f64; 3],
    pub torque: [f64; 3],
}

impl MeasuredLoads {
    /// Places `loads` on `model`: each body name through `bodies` (file name -> model body) or
    /// as written; `lab` is where the data's ground lies in the model's world. A body the model
    /// lacks is an error naming the force and the file.
    pub fn new(
        model: &Model,
        loads: BoundLoads,
        bodies: &BTreeMap<String, String>,
        lab: LabFrame,
    ) -> Result<MeasuredLoads, SolveError> {
        let index = model.index();
        let frame = |force: &ExternalForce, name: &str| -> Result<Frame, SolveError> {
            if name == "ground" {
                return Ok(Frame::Ground);
            }
            let mapped = bodies.get(name).map_or(name, String::as_str);
            index.body(mapped).map(Frame::Body).ok_or_else(|| {
                SolveError::Invalid(format!(
                    "{}:{}: ExternalForce `{}` names body `{mapped}`, which model {} lacks \
                     (map it under [bodies] in the data set)",
                    loads.xml.display(),
                    force.line,
                    force.name,
                    model.label()
                ))
            })
        };
        let placed = loads
            .forces
            .iter()
            .map(|b| {
                let f = &b.force;
                let body = match frame(f, &f.applied_to_body)? {
                    Frame::Body(b) => b,
                    Frame::Ground => {
                        return Err(SolveError::Invalid(format!(
                            "{}: ExternalForce `{}` is applied to the ground",
                            loads.source.display(),
                            f.name
                        )));
                    }
                };
                Ok(Placed {
                    body,
                    force_frame: frame(f, &f.force_expressed_in_body)?,
                    point_frame: frame(f, &f.point_expressed_in_body)?,
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(MeasuredLoads {
            source: Source::Plates { loads, placed, lab },
        })
    }

    /// Ground forces at the feet, one list per frame from `start`, `dt` apart, each at a point
    /// fixed in its body; linear in time between frames.
    pub fn placed(start: f64, dt: f64, frames: Vec<Vec<FootForce>>) -> MeasuredLoads {
        MeasuredLoads {
            source: Source::Placed(PlacedGround { start, dt, frames }),
        }
    }

    /// The ground reaction that carries a walked `reference` (`retarget::carry`), over all its
    /// frames; an error for a reference without one.
    pub fn carried(reference: &Reference) -> Result<MeasuredLoads, SolveError> {
        let m = reference.ground.len();
        if m == 0 || reference.cycle_frames != m || reference.qpos.len() < 2 {
            return Err(SolveError::Invalid(format!(
                "{}: the reference has no carried ground reaction (a walked data-set bin has one)",
                reference.model.label()
            )));
        }
        let frames = (0..reference.qpos.len())
            .map(|f| reference.ground[f % m].clone())
            .collect();
        Ok(MeasuredLoads::placed(
            reference.start,
            1.0 / reference.fps,
            frames,
        ))
    }

    /// First and last time the data cover (s).
    pub fn span(&self) -> (f64, f64) {
        match &self.source {
            Source::Plates { loads, .. } => loads.span(),
            Source::Placed(p) => (p.start, p.start + (p.frames.len() - 1) as f64 * p.dt),
        }
    }

    /// The world wrenches at time `t` for the pose in `d` (its kinematics must be current).
    pub fn wrenches(&self, d: &Data, t: f64) -> Result<Vec<Wrench>, SolveError> {
        match &self.source {
            Source::Plates { loads, placed, lab } => plate_wrenches(loads, placed, lab, d, t),
            Source::Placed(p) => Ok(p.wrenches(d, t)),
        }
    }

    /// Adds the loads' generalised force at time `t` to `qfrc` (nv), for the pose in `d`.
    /// Returns the total world force (N).
    pub fn add_generalised(
        &self,
        d: &mut Data,
        t: f64,
        qfrc: &mut [f64],
    ) -> Result<[f64; 3], SolveError> {
        let mut total = [0.0; 3];
        for w in self.wrenches(d, t)? {
            d.apply_wrench(w.body, w.point, w.force, w.torque, qfrc);
            (0..3).for_each(|i| total[i] += w.force[i]);
        }
        Ok(total)
    }
}

/// The plates' world wrenches at time `t` for the pose in `d`.
fn plate_wrenches(
    loads: &BoundLoads,
    placed: &[Placed],
    lab: &LabFrame,
    d: &Data,
    t: f64,
) -> Result<Vec<Wrench>, SolveError> {
    let applied = loads
        .at(t)
        .map_err(|e| SolveError::Invalid(e.to_string()))?;
    Ok(applied
        .iter()
        .zip(placed)
        .map(|(a, p)| {
            let vector = |v: [f64; 3]| match p.force_frame {
                Frame::Ground => lab.vector(v),
                Frame::Body(b) => rotate(d.body_quat(b), v),
            };
            let origin = d.body_pos(p.body);
            let point = match (a.point, p.point_frame) {
                (None, _) => origin,
                (Some(x), Frame::Ground) => lab.point(x),
                (Some(x), Frame::Body(b)) => {
                    let r = rotate(d.body_quat(b), x);
                    let o = d.body_pos(b);
                    [o[0] + r[0], o[1] + r[1], o[2] + r[2]]
                }
            };
            Wrench {
                body: p.body,
                force: vector(a.force),
                point,
                torque: vector(a.torque),
            }
        })
        .collect())
}

impl PlacedGround {
    /// The forces at `t`, linear between the frames around it; a foot loaded at only one of
    /// them keeps that frame's point. Points follow their bodies at the pose in `d`.
    fn wrenches(&self, d: &Data, t: f64) -> Vec<Wrench> {
        let last = self.frames.len() - 1;
        let x = ((t - self.start) / self.dt).clamp(0.0, last as f64);
        let f = (x.floor() as usize).min(last.saturating_sub(1));
        let s = x - f as f64;
        let (a, b) = (&self.frames[f], &self.frames[f + 1]);
        let mut feet: Vec<usize> = a.iter().chain(b).map(|g| g.foot).collect();
        feet.sort_unstable();
        feet.dedup();
        feet.into_iter()
            .map(|foot| {
                let (ga, gb) = (
                    a.iter().find(|g| g.foot == foot),
                    b.iter().find(|g| g.foot == foot),
                );
                let lerp =
                    |u: [f64; 3], v: [f64; 3], s: f64| [0, 1, 2].map(|i| u[i] + s * (v[i] - u[i]));
                let zero = [0.0; 3];
                let (body, local, force) = match (ga, gb) {
                    (Some(p), Some(q)) => {
                        (p.body, lerp(p.point, q.point, s), lerp(p.force, q.force, s))
                    }
                    (Some(p), None) => (p.body, p.point, lerp(p.force, zero, s)),
                    (None, Some(q)) => (q.body, q.point, lerp(zero, q.force, s)),
                    (None, None) => unreachable!("a foot of either frame"),
                };
                Wrench {
                    body,
                    force,
                    point: d.world_point(body, local),
                    torque: zero,
                }
            })
            .collect()
    }
}

/// `v` rotated by the unit quaternion `q` (w, x, y, z).
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let q =
        nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    (q * nalgebra::Vector3::from(v)).into()
}
