//! The ground: the lowest point of a model's feet, from the collision geoms of the foot bodies
//! (calcn_*, toes_*) as MuJoCo places them. Heights are world z (MuJoCo is z-up).

use nalgebra::{Matrix3, Vector3};

use crate::sim::{Data, GeomShape, Model};

/// A foot point at most this far (m) above the frame's lowest foot point may carry ground
/// reaction: the carried walk ([`super::carry`]) and the per-frame solve use the same rule.
/// Swing-foot clearance in walking is 1 to 2 cm, so a wider band would let the swing foot push.
pub const CONTACT_BAND: f64 = 0.02;

/// Bodies whose geoms make the feet.
pub const FOOT_BODIES: [&str; 4] = ["calcn_r", "toes_r", "calcn_l", "toes_l"];

/// The colliding geoms of the feet, per side (right first).
#[derive(Debug, Clone)]
pub struct Feet {
    pub right: Vec<(usize, GeomShape)>,
    pub left: Vec<(usize, GeomShape)>,
}

impl Feet {
    /// The feet of `model`; sides without foot bodies stay empty.
    pub fn of(model: &Model) -> Feet {
        let geoms = foot_geoms(model);
        let side = |s: usize| {
            geoms
                .iter()
                .filter(|f| f.side == s)
                .map(|f| (f.geom, f.shape))
                .collect()
        };
        Feet {
            right: side(0),
            left: side(1),
        }
    }

    /// Lowest world z of each side's geoms (right, left), after kinematics.
    pub fn lowest(&self, data: &Data) -> (f64, f64) {
        let low = |geoms: &[(usize, GeomShape)]| {
            geoms
                .iter()
                .map(|(g, s)| lowest_point(data, *g, s))
                .fold(f64::INFINITY, f64::min)
        };
        (low(&self.right), low(&self.left))
    }
}

/// A contact force at a foot: the foot geom it acts under (its index in [`foot_geoms`]), the
/// body, the point in the body's frame (m) and the world force (N).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FootForce {
    pub foot: usize,
    pub body: usize,
    pub point: [f64; 3],
    pub force: [f64; 3],
}

/// One colliding foot geom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootGeom {
    /// 0 right, 1 left.
    pub side: usize,
    pub body: usize,
    pub geom: usize,
    pub shape: GeomShape,
}

/// The colliding primitive geoms of the foot bodies, right first.
pub fn foot_geoms(model: &Model) -> Vec<FootGeom> {
    FOOT_BODIES
        .iter()
        .enumerate()
        .filter_map(|(i, n)| model.index().body(n).map(|b| (i / 2, b)))
        .flat_map(|(side, body)| {
            model
                .body_geoms(body)
                .into_iter()
                .filter(|(g, s)| model.geom_collides(*g) && *s != GeomShape::Other)
                .map(move |(geom, shape)| FootGeom {
                    side,
                    body,
                    geom,
                    shape,
                })
        })
        .collect()
}

/// Lowest world z of one primitive geom, after kinematics.
pub fn lowest_point(data: &Data, g: usize, shape: &GeomShape) -> f64 {
    let (pos, mat) = data.geom_pose(g);
    let r = Matrix3::from_row_slice(&mat);
    let z = pos[2];
    // Row 2 of R: the world z of each local axis.
    let zrow = Vector3::new(r[(2, 0)], r[(2, 1)], r[(2, 2)]);
    match *shape {
        GeomShape::Sphere { radius } => z - radius,
        GeomShape::Capsule {
            radius,
            half_length,
        } => z - half_length * zrow[2].abs() - radius,
        GeomShape::Box { half } => z - (0..3).map(|i| half[i] * zrow[i].abs()).sum::<f64>(),
        GeomShape::Ellipsoid { radii } => {
            z - (0..3)
                .map(|i| (radii[i] * zrow[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        }
        GeomShape::Other => f64::INFINITY,
    }
}
