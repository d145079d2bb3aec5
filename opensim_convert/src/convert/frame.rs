//! Rigid transforms for the converter: OpenSim writes orientations as body-fixed X-Y-Z Euler
//! angles (SimTK `Rotation(BodyRotationSequence, x, X, y, Y, z, Z)`), MuJoCo reads quaternions.

pub type Vec3 = [f64; 3];
/// Row-major rotation matrix.
pub type Mat3 = [[f64; 3]; 3];

pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Where along segment `a`-`b` (0 at a, 1 at b) the point nearest the origin lies.
pub fn nearest_to_origin(a: Vec3, b: Vec3) -> f64 {
    let d = sub(b, a);
    let len2 = dot(d, d);
    if len2 > 0.0 {
        (-dot(a, d) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub fn mat_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}
pub fn transpose(m: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = m[j][i];
        }
    }
    out
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues).
pub fn axis_angle(axis: Vec3, angle: f64) -> Mat3 {
    let n = norm(axis);
    let [x, y, z] = scale(axis, 1.0 / n);
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

/// Body-fixed X-Y-Z Euler angles: R = Rx(a) Ry(b) Rz(c).
pub fn body_xyz(angles: Vec3) -> Mat3 {
    let rx = axis_angle([1.0, 0.0, 0.0], angles[0]);
    let ry = axis_angle([0.0, 1.0, 0.0], angles[1]);
    let rz = axis_angle([0.0, 0.0, 1.0], angles[2]);
    mat_mul(&mat_mul(&rx, &ry), &rz)
}

/// Unit quaternion (w, x, y, z) of a rotation matrix, w >= 0.
pub fn quat(m: &Mat3) -> [f64; 4] {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            0.25 * s,
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][2] - m[2][0]) / s,
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[1][0] - m[0][1]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = (q.iter().map(|x| x * x).sum::<f64>()).sqrt();
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    q.map(|x| sign * x / n)
}

/// A rigid transform X_AB: a point p given in B has coordinates `rot * p + pos` in A.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub rot: Mat3,
    pub pos: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Transform::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Transform = Transform {
        rot: IDENTITY,
        pos: [0.0; 3],
    };
    /// From a translation and body-fixed XYZ Euler angles, as OpenSim writes frames.
    pub fn from_opensim(translation: Vec3, orientation: Vec3) -> Transform {
        Transform {
            rot: body_xyz(orientation),
            pos: translation,
        }
    }
    pub fn apply(&self, p: Vec3) -> Vec3 {
        add(mat_vec(&self.rot, p), self.pos)
    }
    /// X_AC = X_AB * X_BC.
    pub fn then(&self, next: &Transform) -> Transform {
        Transform {
            rot: mat_mul(&self.rot, &next.rot),
            pos: self.apply(next.pos),
        }
    }
    pub fn inverse(&self) -> Transform {
        let rt = transpose(&self.rot);
        Transform {
            rot: rt,
            pos: scale(mat_vec(&rt, self.pos), -1.0),
        }
    }
    pub fn is_identity(&self) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        (0..3).all(|i| {
            close(self.pos[i], 0.0) && (0..3).all(|j| close(self.rot[i][j], IDENTITY[i][j]))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn body_fixed_xyz_is_rx_ry_rz() {
        // Hand check: a 90-degree X rotation then (about the new Y) 90 degrees sends
        // the body's Z axis to the world's X axis.
        let r = body_xyz([
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
            0.0,
        ]);
        let z = mat_vec(&r, [0.0, 0.0, 1.0]);
        assert!((z[0] - 1.0).abs() < 1e-12 && z[1].abs() < 1e-12 && z[2].abs() < 1e-12);
    }

    #[test]
    fn quaternion_round_trips_through_axis_angle() {
        let axis = [0.3, -0.5, 0.8];
        let r = axis_angle(axis, 1.1);
        let q = quat(&r);
        let n = norm(axis);
        // q = (cos(θ/2), sin(θ/2) n̂).
        let (s, c) = (0.55f64.sin(), 0.55f64.cos());
        let want = [c, s * axis[0] / n, s * axis[1] / n, s * axis[2] / n];
        for k in 0..4 {
            assert!((q[k] - want[k]).abs() < 1e-12, "{q:?} vs {want:?}");
        }
    }

    #[test]
    fn transform_inverse_composes_to_identity() {
        let x = Transform::from_opensim([0.1, -0.2, 0.3], [0.4, -1.2, 2.0]);
        assert!(x.then(&x.inverse()).is_identity());
    }
}
