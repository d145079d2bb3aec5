//! Parameters of one Millard 2012 muscle, their validation, and the fixed-width pennation model
//! (OpenSim `MuscleFixedWidthPennationModel`).

use super::curves::{CurveParams, CurveSet};
use crate::muscle::MuscleError;

/// OpenSim's `maximum_pennation_angle`: acos(0.1), about 84.26 degrees. Past it the fiber
/// velocity equations approach their singularity at 90 degrees.
pub fn max_pennation_angle() -> f64 {
    0.1_f64.acos()
}

/// Below this damping the undamped (singular) model is used, as in OpenSim.
pub const MIN_NONZERO_DAMPING: f64 = 0.001;

/// The properties of a `Millard2012EquilibriumMuscle` (SI units, angles in rad).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MillardParams {
    pub name: String,
    pub max_isometric_force: f64,
    pub optimal_fiber_length: f64,
    pub tendon_slack_length: f64,
    pub pennation_angle_at_optimal: f64,
    /// In optimal fiber lengths per second.
    #[serde(default = "default_vmax")]
    pub max_contraction_velocity: f64,
    #[serde(default = "default_damping")]
    pub fiber_damping: f64,
    #[serde(default = "default_tau_act")]
    pub activation_time_constant: f64,
    #[serde(default = "default_tau_deact")]
    pub deactivation_time_constant: f64,
    #[serde(default = "default_min_act")]
    pub minimum_activation: f64,
    /// OpenSim's `ignore_tendon_compliance`: a rigid tendon at its slack length; the fiber
    /// length is then no state.
    #[serde(default)]
    pub ignore_tendon_compliance: bool,
    #[serde(default)]
    pub curves: CurveParams,
}

fn default_vmax() -> f64 {
    10.0
}
fn default_damping() -> f64 {
    0.1
}
fn default_tau_act() -> f64 {
    0.010
}
fn default_tau_deact() -> f64 {
    0.040
}
fn default_min_act() -> f64 {
    0.01
}

impl MillardParams {
    /// OpenSim's defaults around the four required properties.
    pub fn new(
        name: &str,
        max_isometric_force: f64,
        optimal_fiber_length: f64,
        tendon_slack_length: f64,
        pennation_angle_at_optimal: f64,
    ) -> MillardParams {
        MillardParams {
            name: name.to_owned(),
            max_isometric_force,
            optimal_fiber_length,
            tendon_slack_length,
            pennation_angle_at_optimal,
            max_contraction_velocity: default_vmax(),
            fiber_damping: default_damping(),
            activation_time_constant: default_tau_act(),
            deactivation_time_constant: default_tau_deact(),
            minimum_activation: default_min_act(),
            ignore_tendon_compliance: false,
            curves: CurveParams::default(),
        }
    }

    /// Rejects non-physical values with an error naming the muscle and the property.
    pub fn validate(&self) -> Result<(), MuscleError> {
        let bad = |what: &'static str, value: f64, why: &'static str| {
            Err(MuscleError::Parameter {
                muscle: self.name.clone(),
                what,
                value,
                why,
            })
        };
        let positive = [
            ("max_isometric_force", self.max_isometric_force),
            ("optimal_fiber_length", self.optimal_fiber_length),
            ("max_contraction_velocity", self.max_contraction_velocity),
            ("activation_time_constant", self.activation_time_constant),
            (
                "deactivation_time_constant",
                self.deactivation_time_constant,
            ),
        ];
        for (what, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(what, v, "must be positive and finite");
            }
        }
        // A rigid tendon is only a length offset (the MJCF normalisation's LT can be <= 0);
        // an elastic one needs a length to strain.
        let lts = self.tendon_slack_length;
        if !(lts.is_finite() && (lts > 0.0 || self.ignore_tendon_compliance)) {
            return bad(
                "tendon_slack_length",
                lts,
                "must be positive and finite (or finite, with a rigid tendon)",
            );
        }
        let phi0 = self.pennation_angle_at_optimal;
        if !(phi0.is_finite() && (0.0..max_pennation_angle()).contains(&phi0)) {
            return bad(
                "pennation_angle_at_optimal",
                phi0,
                "must be in [0, acos(0.1)) rad",
            );
        }
        if !(self.fiber_damping.is_finite() && self.fiber_damping >= 0.0) {
            return bad("fiber_damping", self.fiber_damping, "must be >= 0");
        }
        let amin = self.minimum_activation;
        if !(amin.is_finite() && (0.0..1.0).contains(&amin)) {
            return bad("minimum_activation", amin, "must be in [0, 1)");
        }
        // OpenSim's TendonForceLengthCurve checks: a softer slope than the secant to (e0, 1)
        // would bend the toe's Bezier corner backwards (a non-monotonic tendon).
        let t = &self.curves.tendon_force_length;
        let e0 = t.strain_at_one_norm_force;
        if !(e0.is_finite() && e0 > 0.0) {
            return bad("tendon strain_at_one_norm_force", e0, "must be positive");
        }
        if !(t.stiffness_at_one_norm_force.is_finite() && t.stiffness_at_one_norm_force > 1.0 / e0)
        {
            return bad(
                "tendon stiffness_at_one_norm_force",
                t.stiffness_at_one_norm_force,
                "must exceed 1 / strain_at_one_norm_force",
            );
        }
        if !(t.norm_force_at_toe_end > 0.0 && t.norm_force_at_toe_end < 1.0) {
            return bad(
                "tendon norm_force_at_toe_end",
                t.norm_force_at_toe_end,
                "must be in (0, 1)",
            );
        }
        if !(0.0..=1.0).contains(&t.curviness) {
            return bad("tendon curviness", t.curviness, "must be in [0, 1]");
        }
        Ok(())
    }

    /// Whether the singularity-free (damped) curve edits apply: fiber_damping >= 0.001, or a
    /// rigid tendon (OpenSim edits the curves the same way then).
    pub fn damped(&self) -> bool {
        self.fiber_damping >= MIN_NONZERO_DAMPING || self.ignore_tendon_compliance
    }
}

/// Fixed-width (constant parallelogram height) pennation of one muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pennation {
    /// h = lopt sin(phi0) (m).
    pub height: f64,
    pub optimal_pennation: f64,
    pub max_pennation: f64,
    max_sin: f64,
}

impl Pennation {
    pub fn new(optimal_fiber_length: f64, optimal_pennation: f64) -> Pennation {
        let max_pennation = max_pennation_angle();
        Pennation {
            height: optimal_fiber_length * optimal_pennation.sin(),
            optimal_pennation,
            max_pennation,
            max_sin: max_pennation.sin(),
        }
    }

    /// Shortest fiber the pennation model allows: h / sin(phi_max).
    pub fn min_fiber_length(&self) -> f64 {
        self.height / self.max_sin
    }

    /// phi = asin(h / l), saturated at the maximum pennation angle.
    pub fn angle(&self, fiber_length: f64) -> f64 {
        if self.optimal_pennation <= f64::EPSILON {
            return 0.0;
        }
        if fiber_length > 0.0 {
            let s = self.height / fiber_length;
            if s < self.max_sin {
                return s.asin();
            }
        }
        self.max_pennation
    }

    /// (sin(phi), cos(phi)) without the trigonometry: sin(phi) = h / l.
    #[inline]
    pub fn sin_cos(&self, fiber_length: f64) -> (f64, f64) {
        if self.optimal_pennation <= f64::EPSILON {
            return (0.0, 1.0);
        }
        if fiber_length > 0.0 {
            // cos = sqrt(l^2 - h^2) / l: the root and the reciprocal run side by side, where
            // sqrt(1 - (h/l)^2) would wait for the division.
            let inv = 1.0 / fiber_length;
            let s = self.height * inv;
            if s < self.max_sin {
                let along = (fiber_length * fiber_length - self.height * self.height).sqrt();
                return (s, along * inv);
            }
        }
        (self.max_sin, (1.0 - self.max_sin * self.max_sin).sqrt())
    }

    /// Fiber length for a given MTU and tendon length: sqrt(h^2 + (lMT - lT)^2).
    pub fn fiber_length(&self, mtu_length: f64, tendon_length: f64) -> f64 {
        let along = mtu_length - tendon_length;
        (self.height * self.height + along * along).sqrt()
    }

    /// dphi/dl = -h / (l^2 cos(phi)).
    pub fn dangle_dlength(&self, fiber_length: f64) -> f64 {
        if self.optimal_pennation <= f64::EPSILON {
            return 0.0;
        }
        // = -h / (l sqrt(l^2 - h^2)): one root and one division in series, not two divisions.
        let along = (fiber_length * fiber_length - self.height * self.height).sqrt();
        -self.height / (fiber_length * along)
    }
}

/// Derived, per-muscle constants and the finalised curves.
#[derive(Debug, Clone)]
pub struct Millard {
    pub params: MillardParams,
    /// Shared between muscles with the same curve parameters and mode.
    pub curves: std::sync::Arc<CurveSet>,
    pub pennation: Pennation,
    /// max(min active fiber length, pennation minimum) (m).
    pub min_fiber_length: f64,
    /// Its projection on the tendon (m).
    pub min_fiber_length_along_tendon: f64,
    /// Effective minimum activation after the mode-dependent edit.
    pub min_activation: f64,
    pub damped: bool,
}

impl Millard {
    /// Validates the parameters and finalises the muscle as OpenSim's `buildMuscle` does.
    pub fn new(params: MillardParams) -> Result<Millard, MuscleError> {
        params.validate()?;
        let damped = params.damped();
        let curves = CurveSet::shared(&params.curves, damped);
        let pennation = Pennation::new(
            params.optimal_fiber_length,
            params.pennation_angle_at_optimal,
        );
        let min_active = curves.min_norm_active_fiber_length * params.optimal_fiber_length;
        let min_fiber_length = min_active.max(pennation.min_fiber_length());
        let phi = pennation.angle(min_fiber_length);
        let min_activation = if damped {
            params.minimum_activation.clamp(0.0, 1.0)
        } else {
            params.minimum_activation.clamp(0.01, 1.0)
        };
        Ok(Millard {
            min_fiber_length_along_tendon: min_fiber_length * phi.cos(),
            params,
            curves,
            pennation,
            min_fiber_length,
            min_activation,
            damped,
        })
    }

    pub fn name(&self) -> &str {
        &self.params.name
    }

    /// Activation clamped to [min_activation, 1].
    pub fn clamp_activation(&self, a: f64) -> f64 {
        a.clamp(self.min_activation, 1.0)
    }
}
