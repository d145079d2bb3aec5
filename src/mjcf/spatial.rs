//! Rigid-body arithmetic for editing: MJCF orientations (quat, axisangle, euler, xyaxes,
//! zaxis, as MuJoCo's `mjuu_frame2quat` family reads them), and combined mass properties by
//! the parallel-axis theorem.

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use opensim_convert::xml::Element;

use super::MjcfError;
use super::doc::attr_numbers;

/// MuJoCo quaternion (w, x, y, z) as nalgebra's.
pub fn quat(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// nalgebra's quaternion as MuJoCo's (w, x, y, z).
pub fn to_wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The orientation an element's attributes give (identity when none is given).
pub fn orientation(
    el: &Element,
    degrees: bool,
    eulerseq: &str,
) -> Result<UnitQuaternion<f64>, MjcfError> {
    let bad = |key: &str| {
        MjcfError::Invalid(format!(
            "<{} name=\"{}\"> (line {}): malformed {key}",
            el.name,
            el.attr("name").unwrap_or(""),
            el.line
        ))
    };
    let angle = |a: f64| if degrees { a.to_radians() } else { a };
    if let Some(q) = attr_numbers(el, "quat") {
        let [w, x, y, z] = q[..] else {
            return Err(bad("quat"));
        };
        return Ok(quat([w, x, y, z]));
    }
    if let Some(v) = attr_numbers(el, "axisangle") {
        let [x, y, z, a] = v[..] else {
            return Err(bad("axisangle"));
        };
        let axis = Unit::try_new(Vector3::new(x, y, z), 1e-12).ok_or_else(|| bad("axisangle"))?;
        return Ok(UnitQuaternion::from_axis_angle(&axis, angle(a)));
    }
    if let Some(v) = attr_numbers(el, "euler") {
        let [a, b, c] = v[..] else {
            return Err(bad("euler"));
        };
        let mut q = UnitQuaternion::identity();
        for (ch, a) in eulerseq.chars().zip([a, b, c]) {
            let axis = match ch.to_ascii_lowercase() {
                'x' => Vector3::x_axis(),
                'y' => Vector3::y_axis(),
                'z' => Vector3::z_axis(),
                _ => return Err(bad("eulerseq")),
            };
            let r = UnitQuaternion::from_axis_angle(&axis, angle(a));
            // Lower case: rotations about the moving axes (post-multiply); upper: fixed axes.
            q = if ch.is_ascii_lowercase() {
                q * r
            } else {
                r * q
            };
        }
        return Ok(q);
    }
    if let Some(v) = attr_numbers(el, "xyaxes") {
        let [a, b, c, d, e, f] = v[..] else {
            return Err(bad("xyaxes"));
        };
        let x = Vector3::new(a, b, c).normalize();
        let y = Vector3::new(d, e, f);
        let y = (y - x * x.dot(&y)).normalize();
        let z = x.cross(&y);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        return Ok(UnitQuaternion::from_rotation_matrix(&r));
    }
    if let Some(v) = attr_numbers(el, "zaxis") {
        let [a, b, c] = v[..] else {
            return Err(bad("zaxis"));
        };
        let z = Vector3::new(a, b, c);
        return UnitQuaternion::rotation_between(&Vector3::z(), &z)
            .or_else(|| {
                // Antiparallel: half a turn about x, as MuJoCo does.
                Some(UnitQuaternion::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::PI,
                ))
            })
            .ok_or_else(|| bad("zaxis"));
    }
    Ok(UnitQuaternion::identity())
}

/// A rigid pose: x_parent = rot * x_child + pos.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    pub pos: Vector3<f64>,
    pub rot: UnitQuaternion<f64>,
}

impl Pose {
    pub fn identity() -> Pose {
        Pose {
            pos: Vector3::zeros(),
            rot: UnitQuaternion::identity(),
        }
    }
    pub fn new(pos: [f64; 3], quat_wxyz: [f64; 4]) -> Pose {
        Pose {
            pos: Vector3::from(pos),
            rot: quat(quat_wxyz),
        }
    }
    /// `self` then `child` (child expressed in self's frame).
    pub fn compose(&self, child: &Pose) -> Pose {
        Pose {
            pos: self.pos + self.rot * child.pos,
            rot: self.rot * child.rot,
        }
    }
}

/// Mass, centre of mass and inertia tensor about that centre, in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl MassProperties {
    /// A body's compiled inertial (principal moments in the `iquat` frame at `ipos`), expressed
    /// in the frame where the body sits at `pose`.
    pub fn of_body(
        mass: f64,
        ipos: [f64; 3],
        iquat: [f64; 4],
        diag: [f64; 3],
        pose: &Pose,
    ) -> Self {
        let r = (pose.rot * quat(iquat)).to_rotation_matrix();
        let inertia =
            r.matrix() * Matrix3::from_diagonal(&Vector3::from(diag)) * r.matrix().transpose();
        MassProperties {
            mass,
            com: pose.pos + pose.rot * Vector3::from(ipos),
            inertia,
        }
    }

    /// Inertia about point `p` (parallel-axis theorem).
    pub fn about(&self, p: &Vector3<f64>) -> Matrix3<f64> {
        let d = self.com - p;
        self.inertia + self.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
    }

    /// The rigid union of parts.
    pub fn combine(parts: &[MassProperties]) -> MassProperties {
        let mass: f64 = parts.iter().map(|p| p.mass).sum();
        let com = if mass > 0.0 {
            parts.iter().map(|p| p.com * p.mass).sum::<Vector3<f64>>() / mass
        } else {
            Vector3::zeros()
        };
        let inertia = parts.iter().map(|p| p.about(&com)).sum();
        MassProperties { mass, com, inertia }
    }

    /// MJCF `fullinertia` order: ixx iyy izz ixy ixz iyz.
    pub fn fullinertia(&self) -> [f64; 6] {
        let i = &self.inertia;
        [
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opensim_convert::xml::parse;
    use std::path::Path;

    fn el(text: &str) -> Element {
        parse(text, Path::new("test")).unwrap()
    }

    #[test]
    fn euler_xyz_is_intrinsic_and_matches_axis_angle() {
        // A quarter turn about z alone.
        let q = orientation(&el(r#"<body euler="0 0 90"/>"#), true, "xyz").unwrap();
        let v = q * Vector3::x();
        assert!((v - Vector3::y()).norm() < 1e-12);
        // Intrinsic x then (new) y: a point on z goes to -y by x, then stays under y' = z.
        let q = orientation(
            &el(r#"<body euler="1.5707963267948966 1.5707963267948966 0"/>"#),
            false,
            "xyz",
        )
        .unwrap();
        let v = q * Vector3::z();
        // R = Rx(90) Ry(90): Ry sends z to x, Rx keeps x.
        assert!((v - Vector3::x()).norm() < 1e-12, "{v}");
    }

    #[test]
    fn xyaxes_and_zaxis() {
        let q = orientation(&el(r#"<geom xyaxes="0 1 0 -1 0 0"/>"#), true, "xyz").unwrap();
        assert!((q * Vector3::x() - Vector3::y()).norm() < 1e-12);
        let q = orientation(&el(r#"<geom zaxis="1 0 0"/>"#), true, "xyz").unwrap();
        assert!((q * Vector3::z() - Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn two_point_masses_combine_to_the_closed_form() {
        // Two 1 kg points at x = +-1: I about the centre = diag(0, 2, 2).
        let point = |x: f64| MassProperties {
            mass: 1.0,
            com: Vector3::new(x, 0.0, 0.0),
            inertia: Matrix3::zeros(),
        };
        let c = MassProperties::combine(&[point(1.0), point(-1.0)]);
        assert_eq!(c.mass, 2.0);
        assert!(c.com.norm() < 1e-15);
        assert!((c.inertia - Matrix3::from_diagonal(&Vector3::new(0.0, 2.0, 2.0))).norm() < 1e-15);
    }
}
