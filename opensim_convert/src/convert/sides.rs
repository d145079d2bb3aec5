//! Whether a MuJoCo side site brings a quadrant-constrained wrap cylinder closer to OpenSim,
//! decided without OpenSim. MuJoCo's side-site rule and OpenSim's quadrant rule differ
//! (docs/opensim.md, "Why the quadrant is not enforced by default"), so a side site helps some
//! wraps and ruins others. For one muscle's segment over one wrap, the converter sweeps each
//! coordinate that moves the segment's ends relative to the wrap across its range (21 values,
//! the others at their defaults, as the validation does) and compares, pose by pose, the
//! segment's length by OpenSim's rule (`oswrap`, a port of `WrapCylinder::wrapLine`) with
//! MuJoCo's (`mjwrap`, a port of `mju_wrap`), with and without the side site.

use std::collections::BTreeMap;

use super::frame::{Transform, Vec3};
use super::kinematics;
use super::mjwrap::{Surface, mujoco_length};
use super::model::{OsimModel, PathPoint, WrapObject, WrapShape};
use super::oswrap::opensim_length;

/// Samples per coordinate.
const SAMPLES: usize = 21;

/// The side site is kept when it lowers the summed squared length misfit by more than this
/// share, from an RMS misfit of at least [`NOTICEABLE`] (m): the threshold `--tune-wraps` uses.
const GAIN: f64 = 0.1;
const NOTICEABLE: f64 = 1e-5;

/// What the check needs: the model and each coordinate's range.
pub(super) struct Sides<'a> {
    pub(super) model: &'a OsimModel,
    pub(super) range: &'a dyn Fn(&str) -> [f64; 2],
}

impl Sides<'_> {
    /// Whether the side site at `side` (in `w`'s body) makes MuJoCo's length of the segment
    /// between path points `ends` follow OpenSim's rule more closely than no side site does.
    /// Only cylinders constrained across their axis are checked (else false).
    pub(super) fn helps(&self, w: &WrapObject, ends: [&PathPoint; 2], side: Vec3) -> bool {
        let WrapShape::Cylinder { radius, length } = w.shape else {
            return false;
        };
        let Some(quadrant) = super::wraps::quadrant(&w.quadrant).filter(|(k, _)| *k < 2) else {
            return false;
        };
        let side = w.frame.inverse().apply(side);
        let moved = [ends[0].body.as_str(), ends[1].body.as_str()];
        let coordinates = self
            .model
            .joints
            .iter()
            .flat_map(|j| &j.coordinates)
            .map(|c| c.name.as_str())
            .filter(|&c| {
                self.model.couplers.iter().all(|k| k.dependent != c)
                    && kinematics::moves_relative(self.model, c, (self.range)(c), &w.body, &moved)
            });
        let (mut without, mut with, mut n) = (0.0, 0.0, 0usize);
        for c in coordinates {
            let [lo, hi] = (self.range)(c);
            for i in 0..SAMPLES {
                let v = lo + (hi - lo) * i as f64 / (SAMPLES - 1) as f64;
                let q = kinematics::coordinates_with(self.model, c, v);
                let poses = kinematics::body_poses(self.model, &q);
                let Some([a, b]) = place(&poses, &q, ends) else {
                    return false;
                };
                let Some(x) = poses.get(&w.body).map(|t| t.then(&w.frame)) else {
                    return false;
                };
                let target = opensim_length(&x, radius, length, Some(quadrant), a, b);
                let surface = Surface {
                    x: &x,
                    radius,
                    cylinder: true,
                };
                without += (mujoco_length(&surface, None, a, b) - target).powi(2);
                with += (mujoco_length(&surface, Some(side), a, b) - target).powi(2);
                n += 1;
            }
        }
        n > 0 && (without / n as f64).sqrt() > NOTICEABLE && with < (1.0 - GAIN) * without
    }
}

/// Where path points `ends` lie (ground frame) at coordinates `q` with body poses `poses`.
fn place(
    poses: &BTreeMap<String, Transform>,
    q: &BTreeMap<String, f64>,
    ends: [&PathPoint; 2],
) -> Option<[Vec3; 2]> {
    let at = |p: &PathPoint| {
        poses
            .get(&p.body)
            .map(|t| t.apply(kinematics::point_location(p, q)))
    };
    Some([at(ends[0])?, at(ends[1])?])
}
