//! Measured external loads (OpenSim ExternalLoads: force plates) on a MuJoCo model, as
//! OpenSim's `ExternalForce::computeForce` applies them: at each instant the force and torque,
//! turned from the frame they are expressed in into the world, act on the named body, the force
//! at its point (expressed in ground or in a body; the body's origin when the file gives none).
//! Ground data are in the lab frame, which [`LabFrame`] places in the model's world; the
//! generalised force is J_p' F + J_r' T (`mj_applyFT`). Bodies match by name, or through a map
//! for models whose feet are named otherwise.

use std::collections::BTreeMap;

use opensim_convert::{BoundLoads, ExternalForce};

use super::SolveError;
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
    loads: BoundLoads,
    placed: Vec<Placed>,
    lab: LabFrame,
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
        Ok(MeasuredLoads { loads, placed, lab })
    }

    /// First and last time the data cover (s).
    pub fn span(&self) -> (f64, f64) {
        self.loads.span()
    }

    /// The world wrenches at time `t` for the pose in `d` (its kinematics must be current).
    pub fn wrenches(&self, d: &Data, t: f64) -> Result<Vec<Wrench>, SolveError> {
        let applied = self
            .loads
            .at(t)
            .map_err(|e| SolveError::Invalid(e.to_string()))?;
        Ok(applied
            .iter()
            .zip(&self.placed)
            .map(|(a, p)| {
                let vector = |v: [f64; 3]| match p.force_frame {
                    Frame::Ground => self.lab.vector(v),
                    Frame::Body(b) => rotate(d.body_quat(b), v),
                };
                let origin = d.body_pos(p.body);
                let point = match (a.point, p.point_frame) {
                    (None, _) => origin,
                    (Some(x), Frame::Ground) => self.lab.point(x),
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

/// `v` rotated by the unit quaternion `q` (w, x, y, z).
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let q =
        nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    (q * nalgebra::Vector3::from(v)).into()
}
