//! An .osim model as the MJCF writer needs it: bodies with their inertia, joints as
//! OpenSim's frames and spatial transforms, coordinates, coupler constraints, muscle paths
//! (fixed, conditional and moving points, path wraps), wrap objects and contact geometry.
//! [`super::read`] fills it from a file.

use std::path::PathBuf;

use super::frame::{Transform, Vec3};
use super::function::Function;
use crate::osim::OsimMuscle;

/// A rigid body (the ground is `bodies[0]`, named as in the file).
#[derive(Debug, Clone)]
pub struct Body {
    pub name: String,
    pub mass: f64,
    pub com: Vec3,
    /// Ixx Iyy Izz Ixy Ixz Iyz about the centre of mass, body axes (kg m^2).
    pub inertia: [f64; 6],
    pub wraps: Vec<WrapObject>,
    pub line: usize,
}

#[derive(Debug, Clone)]
pub struct Coordinate {
    pub name: String,
    pub default: f64,
    pub range: [f64; 2],
    pub clamped: bool,
    pub locked: bool,
    pub line: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisKind {
    Rotation,
    Translation,
}

/// One axis of a spatial transform: the joint moves by `function(coordinate)` about or along
/// `axis` (given in the joint's parent frame F; rotations compose body-fixed).
#[derive(Debug, Clone)]
pub struct Axis {
    pub name: String,
    pub kind: AxisKind,
    pub axis: Vec3,
    pub coordinate: Option<String>,
    pub function: Function,
}

#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    /// The element type (`CustomJoint`, `PinJoint`, ...).
    pub kind: String,
    pub parent: String,
    pub child: String,
    /// X_PF: the joint frame in the parent body.
    pub parent_frame: Transform,
    /// X_BM: the joint frame in the child body.
    pub child_frame: Transform,
    pub coordinates: Vec<Coordinate>,
    /// Rotations first, in order, then translations: OpenSim's spatial transform.
    pub axes: Vec<Axis>,
    pub line: usize,
}

/// `dependent = function(independent)` (a `CoordinateCouplerConstraint`).
#[derive(Debug, Clone)]
pub struct Coupler {
    pub name: String,
    pub dependent: String,
    pub independent: String,
    pub function: Function,
    pub line: usize,
}

#[derive(Debug, Clone)]
pub enum PointKind {
    Fixed,
    /// Part of the path only while `coordinate` is within `range`.
    Conditional {
        coordinate: String,
        range: [f64; 2],
    },
    /// Each location component is a function of a coordinate, or a constant.
    Moving(Box<[(Option<String>, Function); 3]>),
}

#[derive(Debug, Clone)]
pub struct PathPoint {
    pub name: String,
    pub body: String,
    pub location: Vec3,
    pub kind: PointKind,
    pub line: usize,
}

#[derive(Debug, Clone)]
pub struct PathWrap {
    pub object: String,
    /// 1-based first and last path point the wrap may act between; -1 for no limit.
    pub range: [i64; 2],
    pub line: usize,
}

/// A muscle's parameters and its geometry path.
#[derive(Debug, Clone)]
pub struct MusclePath {
    pub muscle: OsimMuscle,
    pub points: Vec<PathPoint>,
    pub wraps: Vec<PathWrap>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum WrapShape {
    Cylinder { radius: f64, length: f64 },
    Sphere { radius: f64 },
    Ellipsoid { dimensions: Vec3 },
    Torus { inner: f64, outer: f64 },
}

impl WrapShape {
    /// The radius MuJoCo wraps with: an ellipsoid's sphere of the same volume, a torus's outer
    /// radius.
    pub fn radius(&self) -> f64 {
        match self {
            WrapShape::Cylinder { radius, .. } | WrapShape::Sphere { radius } => *radius,
            WrapShape::Ellipsoid { dimensions } => {
                (dimensions[0] * dimensions[1] * dimensions[2]).cbrt()
            }
            WrapShape::Torus { outer, .. } => *outer,
        }
    }
}

#[derive(Debug, Clone)]
pub struct WrapObject {
    pub name: String,
    pub body: String,
    pub shape: WrapShape,
    /// The wrap object's frame in its body.
    pub frame: Transform,
    /// `all`, or `+x`, `-y`, ...: the side the path must wrap on.
    pub quadrant: String,
    pub active: bool,
    pub line: usize,
}

#[derive(Debug, Clone)]
pub enum ContactShape {
    Sphere { radius: f64 },
    HalfSpace,
}

#[derive(Debug, Clone)]
pub struct ContactGeometry {
    pub name: String,
    pub body: String,
    pub shape: ContactShape,
    pub frame: Transform,
    pub line: usize,
}

/// A marker fixed to a body (kept as an MJCF site for retargeting).
#[derive(Debug, Clone)]
pub struct Marker {
    pub name: String,
    pub body: String,
    pub location: Vec3,
}

#[derive(Debug, Clone)]
pub struct OsimModel {
    pub name: String,
    pub path: PathBuf,
    /// The file's format version (30000, 40000, ...).
    pub version: u32,
    pub gravity: Vec3,
    pub bodies: Vec<Body>,
    pub joints: Vec<Joint>,
    pub couplers: Vec<Coupler>,
    pub muscles: Vec<MusclePath>,
    pub contacts: Vec<ContactGeometry>,
    pub markers: Vec<Marker>,
    /// What the file has that the model here does not carry, one line each.
    pub warnings: Vec<String>,
}
