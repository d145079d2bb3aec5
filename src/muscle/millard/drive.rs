//! A drive sampled at uniform frames, as the pipeline produces them (MTU length and
//! lengthening speed from MuJoCo, excitation from the solver): cubic Hermite interpolation of
//! the length with its speed, so length and speed stay consistent between frames, and
//! Catmull-Rom interpolation of the excitation. Constant beyond the last frame.

use super::integrate::Drive;

/// Uniformly sampled MTU length, speed and excitation of one muscle.
#[derive(Debug, Clone, PartialEq)]
pub struct Sampled {
    pub t0: f64,
    pub dt: f64,
    pub mtu_length: Vec<f64>,
    pub mtu_speed: Vec<f64>,
    pub excitation: Vec<f64>,
}

impl Sampled {
    /// Frame index and fraction for time t, clamped to the sampled span.
    #[inline]
    fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.mtu_length.len();
        let x = ((t - self.t0) / self.dt).clamp(0.0, (n - 1) as f64);
        let i = (x as usize).min(n.saturating_sub(2));
        (i, x - i as f64)
    }
}

impl Drive for Sampled {
    fn path(&self, t: f64) -> (f64, f64) {
        if self.mtu_length.len() < 2 {
            return (self.mtu_length[0], 0.0);
        }
        let (i, s) = self.locate(t);
        let (p0, p1) = (self.mtu_length[i], self.mtu_length[i + 1]);
        let (m0, m1) = (self.mtu_speed[i] * self.dt, self.mtu_speed[i + 1] * self.dt);
        let (s2, s3) = (s * s, s * s * s);
        let l = (2.0 * s3 - 3.0 * s2 + 1.0) * p0
            + (s3 - 2.0 * s2 + s) * m0
            + (-2.0 * s3 + 3.0 * s2) * p1
            + (s3 - s2) * m1;
        let dl = ((6.0 * s2 - 6.0 * s) * p0
            + (3.0 * s2 - 4.0 * s + 1.0) * m0
            + (-6.0 * s2 + 6.0 * s) * p1
            + (3.0 * s2 - 2.0 * s) * m1)
            / self.dt;
        (l, dl)
    }

    fn excitation(&self, t: f64) -> f64 {
        if self.excitation.len() < 2 {
            return self.excitation[0];
        }
        // Catmull-Rom (C1) between frames: a piecewise-linear excitation would put a kink in
        // the activation dynamics at every frame, which the error control then resolves with
        // short steps. Clamped to the excitation's range [0, 1].
        let (i, s) = self.locate(t);
        let e = &self.excitation;
        let n = e.len();
        let (p0, p1, p2, p3) = (
            e[i.saturating_sub(1)],
            e[i],
            e[i + 1],
            e[(i + 2).min(n - 1)],
        );
        let (m1, m2) = (0.5 * (p2 - p0), 0.5 * (p3 - p1));
        let (s2, s3) = (s * s, s * s * s);
        let u = (2.0 * s3 - 3.0 * s2 + 1.0) * p1
            + (s3 - 2.0 * s2 + s) * m1
            + (-2.0 * s3 + 3.0 * s2) * p2
            + (s3 - s2) * m2;
        u.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_reproduces_a_cubic_and_its_derivative() {
        // l(t) = 1 + t - t^2 + 0.5 t^3 is reproduced exactly from samples of l and l'.
        let l = |t: f64| 1.0 + t - t * t + 0.5 * t * t * t;
        let dl = |t: f64| 1.0 - 2.0 * t + 1.5 * t * t;
        let dt = 0.1;
        let ts: Vec<f64> = (0..11).map(|k| k as f64 * dt).collect();
        let d = Sampled {
            t0: 0.0,
            dt,
            mtu_length: ts.iter().map(|&t| l(t)).collect(),
            mtu_speed: ts.iter().map(|&t| dl(t)).collect(),
            excitation: ts.iter().map(|&t| 0.5 * t).collect(),
        };
        for t in [0.0, 0.033, 0.5, 0.777, 1.0] {
            let (got, dgot) = d.path(t);
            assert!(
                (got - l(t)).abs() < 1e-14 && (dgot - dl(t)).abs() < 1e-12,
                "t = {t}"
            );
            // Catmull-Rom reproduces a linear excitation exactly (away from the ends).
            if (0.1..=0.9).contains(&t) {
                assert!((d.excitation(t) - 0.5 * t).abs() < 1e-15, "t = {t}");
            }
        }
        // Constant beyond the data.
        assert_eq!(d.path(2.0).0, l(1.0));
    }
}
