//! MuJoCo's rigid-tendon muscle in Rust, line for line after libmujoco 3.17's
//! `engine_util_misc.c` (`mju_muscleGainLength`, `mju_muscleGain`, `mju_muscleBias`,
//! `mju_muscleDynamics`), so the inverse solvers can evaluate forces and their derivatives
//! without a round trip through `mjData`. Tested against libmujoco's `actuator_force`.
//!
//! Sign: MuJoCo's actuator force is negative for a pulling muscle; [`RigidMuscle::tension`]
//! gives the positive tension used by the solvers.

use crate::sim::MuscleParams;

/// MuJoCo's `mjMINVAL`.
const MJMINVAL: f64 = 1e-15;

/// Normalised active force-length curve: four half-quadratics through lmin, (lmin+1)/2, 1,
/// (1+lmax)/2, lmax; zero outside.
pub fn gain_length(length: f64, lmin: f64, lmax: f64) -> f64 {
    if !(lmin <= length && length <= lmax) {
        return 0.0;
    }
    let a = 0.5 * (lmin + 1.0);
    let b = 0.5 * (1.0 + lmax);
    if length <= a {
        let x = (length - lmin) / MJMINVAL.max(a - lmin);
        0.5 * x * x
    } else if length <= 1.0 {
        let x = (1.0 - length) / MJMINVAL.max(1.0 - a);
        1.0 - 0.5 * x * x
    } else if length <= b {
        let x = (length - 1.0) / MJMINVAL.max(b - 1.0);
        1.0 - 0.5 * x * x
    } else {
        let x = (lmax - length) / MJMINVAL.max(lmax - b);
        0.5 * x * x
    }
}

/// Force-velocity curve of normalised velocity V (negative: shortening).
pub fn gain_velocity(v: f64, fvmax: f64) -> f64 {
    let y = fvmax - 1.0;
    if v <= -1.0 {
        0.0
    } else if v <= 0.0 {
        (v + 1.0) * (v + 1.0)
    } else if v <= y {
        fvmax - (y - v) * (y - v) / MJMINVAL.max(y)
    } else {
        fvmax
    }
}

/// One MuJoCo muscle with its compiled parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidMuscle {
    pub params: MuscleParams,
}

fn peak(prm: &[f64; 9], acc0: f64) -> f64 {
    if prm[2] < 0.0 {
        prm[3] / MJMINVAL.max(acc0)
    } else {
        prm[2]
    }
}

fn optimum(prm: &[f64; 9], lengthrange: [f64; 2]) -> f64 {
    (lengthrange[1] - lengthrange[0]) / MJMINVAL.max(prm[1] - prm[0])
}

impl RigidMuscle {
    pub fn new(params: MuscleParams) -> RigidMuscle {
        RigidMuscle { params }
    }

    /// Peak active force Fiso (N): `force`, or `scale / acc0` when `force` < 0.
    pub fn max_isometric_force(&self) -> f64 {
        peak(&self.params.gainprm, self.params.acc0)
    }

    /// L0 = (LR1 - LR0) / (range1 - range0): the MTU length change per unit normalised length,
    /// which for a rigid tendon is the optimal fiber length.
    pub fn optimal_fiber_length(&self) -> f64 {
        optimum(&self.params.gainprm, self.params.lengthrange)
    }

    /// The tendon slack length that makes a rigid tendon consistent with the normalisation:
    /// MTU length LR0 maps to normalised length range0, so lts = LR0 - L0 range0.
    pub fn tendon_slack_length(&self) -> f64 {
        self.params.lengthrange[0] - self.optimal_fiber_length() * self.params.gainprm[0]
    }

    /// Normalised fiber length L and velocity V for an MTU length and velocity.
    pub fn normalised(&self, mtu_length: f64, mtu_velocity: f64) -> (f64, f64) {
        let p = &self.params.gainprm;
        let l0 = optimum(p, self.params.lengthrange);
        let l = p[0] + (mtu_length - self.params.lengthrange[0]) / MJMINVAL.max(l0);
        let v = mtu_velocity / MJMINVAL.max(l0 * p[6]);
        (l, v)
    }

    /// `mju_muscleGain`: -Fiso FL(L) FV(V) (N, <= 0).
    pub fn gain(&self, mtu_length: f64, mtu_velocity: f64) -> f64 {
        let p = &self.params.gainprm;
        let (l, v) = self.normalised(mtu_length, mtu_velocity);
        -peak(p, self.params.acc0) * gain_length(l, p[4], p[5]) * gain_velocity(v, p[8])
    }

    /// `mju_muscleBias`: the passive force (N, <= 0), half-quadratic up to (1+lmax)/2, then
    /// linear.
    pub fn bias(&self, mtu_length: f64) -> f64 {
        let p = &self.params.biasprm;
        let force = peak(p, self.params.acc0);
        let l0 = optimum(p, self.params.lengthrange);
        let l = p[0] + (mtu_length - self.params.lengthrange[0]) / MJMINVAL.max(l0);
        let (lmax, fpmax) = (p[5], p[7]);
        let b = 0.5 * (1.0 + lmax);
        if l <= 1.0 {
            0.0
        } else if l <= b {
            let x = (l - 1.0) / MJMINVAL.max(b - 1.0);
            -force * fpmax * 0.5 * x * x
        } else {
            let x = (l - b) / MJMINVAL.max(b - 1.0);
            -force * fpmax * (0.5 + x)
        }
    }

    /// MuJoCo's actuator force, gain * act + bias (N, <= 0 when pulling).
    pub fn force(&self, mtu_length: f64, mtu_velocity: f64, activation: f64) -> f64 {
        self.gain(mtu_length, mtu_velocity) * activation + self.bias(mtu_length)
    }

    /// Muscle tension (N, >= 0): the negated actuator force.
    pub fn tension(&self, mtu_length: f64, mtu_velocity: f64, activation: f64) -> f64 {
        -self.force(mtu_length, mtu_velocity, activation)
    }

    /// `mju_muscleDynamics`: da/dt for control `ctrl` at activation `act`.
    pub fn activation_derivative(&self, ctrl: f64, act: f64) -> f64 {
        let prm = &self.params.dynprm;
        let ctrl = ctrl.clamp(0.0, 1.0);
        let a = act.clamp(0.0, 1.0);
        let tau_act = prm[0] * (0.5 + 1.5 * a);
        let tau_deact = prm[1] / (0.5 + 1.5 * a);
        let width = prm[2];
        let dctrl = ctrl - act;
        let tau = if width < MJMINVAL {
            if dctrl > 0.0 { tau_act } else { tau_deact }
        } else {
            let x = dctrl / width + 0.5;
            tau_deact + (tau_act - tau_deact) * sigmoid(x)
        };
        dctrl / MJMINVAL.max(tau)
    }
}

/// MuJoCo's `mju_sigmoid`: quintic smoothstep on [0, 1].
fn sigmoid(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        x * x * x * (3.0 * x * (2.0 * x - 5.0) + 10.0)
    }
}
