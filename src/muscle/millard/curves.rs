//! The four Millard 2012 curves (OpenSim `ActiveForceLengthCurve`, `ForceVelocityCurve`,
//! `FiberForceLengthCurve`, `TendonForceLengthCurve`) and the inverse force-velocity curve, built
//! from their parameters with `SmoothSegmentedFunctionFactory`'s constructions.

use super::bezier::{Curve, corner, scale_curviness};

/// Parameters of the active force-length curve (normalised fiber length).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActiveForceLengthParams {
    pub min_norm_active_fiber_length: f64,
    pub transition_norm_fiber_length: f64,
    pub max_norm_active_fiber_length: f64,
    pub shallow_ascending_slope: f64,
    pub minimum_value: f64,
}

impl Default for ActiveForceLengthParams {
    fn default() -> Self {
        ActiveForceLengthParams {
            min_norm_active_fiber_length: 0.47 - 0.0259,
            transition_norm_fiber_length: 0.73,
            max_norm_active_fiber_length: 1.8123,
            shallow_ascending_slope: 0.8616,
            minimum_value: 0.1,
        }
    }
}

/// Parameters of the force-velocity curve (normalised fiber velocity, +1 = vmax lengthening).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ForceVelocityParams {
    pub concentric_slope_at_vmax: f64,
    pub concentric_slope_near_vmax: f64,
    pub isometric_slope: f64,
    pub eccentric_slope_at_vmax: f64,
    pub eccentric_slope_near_vmax: f64,
    pub max_eccentric_velocity_force_multiplier: f64,
    pub concentric_curviness: f64,
    pub eccentric_curviness: f64,
}

impl Default for ForceVelocityParams {
    fn default() -> Self {
        ForceVelocityParams {
            concentric_slope_at_vmax: 0.0,
            concentric_slope_near_vmax: 0.25,
            isometric_slope: 5.0,
            eccentric_slope_at_vmax: 0.0,
            eccentric_slope_near_vmax: 0.15,
            max_eccentric_velocity_force_multiplier: 1.4,
            concentric_curviness: 0.6,
            eccentric_curviness: 0.9,
        }
    }
}

/// Parameters of the passive fiber force-length curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FiberForceLengthParams {
    pub strain_at_zero_force: f64,
    pub strain_at_one_norm_force: f64,
    pub stiffness_at_low_force: f64,
    pub stiffness_at_one_norm_force: f64,
    pub curviness: f64,
}

impl Default for FiberForceLengthParams {
    fn default() -> Self {
        FiberForceLengthParams {
            strain_at_zero_force: 0.0,
            strain_at_one_norm_force: 0.7,
            stiffness_at_low_force: 0.2,
            stiffness_at_one_norm_force: 2.0 / 0.7,
            curviness: 0.75,
        }
    }
}

/// Parameters of the tendon force-length curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TendonForceLengthParams {
    pub strain_at_one_norm_force: f64,
    pub stiffness_at_one_norm_force: f64,
    pub norm_force_at_toe_end: f64,
    pub curviness: f64,
}

impl Default for TendonForceLengthParams {
    fn default() -> Self {
        TendonForceLengthParams {
            strain_at_one_norm_force: 0.049,
            stiffness_at_one_norm_force: 1.375 / 0.049,
            norm_force_at_toe_end: 2.0 / 3.0,
            curviness: 0.5,
        }
    }
}

/// `createFiberActiveForceLengthCurve(x0, x1, 1, x3, ylow, dydx, curviness = 1)`: five corners.
pub fn active_force_length(p: &ActiveForceLengthParams) -> Curve {
    let (x0, x1, x2, x3) = (
        p.min_norm_active_fiber_length,
        p.transition_norm_fiber_length,
        1.0,
        p.max_norm_active_fiber_length,
    );
    let (ylow, dydx) = (p.minimum_value, p.shallow_ascending_slope);
    let c = scale_curviness(1.0);
    // Shoulder half-width: wider than the sarcomere's 0.0259 to follow Winter's data.
    let x_delta = 0.05 * x2;
    let xs = x2 - x_delta;
    let (y0, dydx0) = (0.0, 0.0);
    let y1 = 1.0 - dydx * (xs - x1);
    let dydx01 = 1.25 * (y1 - y0) / (x1 - x0);
    let x01 = x0 + 0.5 * (x1 - x0);
    let y01 = y0 + 0.5 * (y1 - y0);
    let x1s = x1 + 0.5 * (xs - x1);
    let y1s = y1 + 0.5 * (1.0 - y1);
    let dydx1s = dydx;
    let (y2, dydx2) = (1.0, 0.0);
    let (y3, dydx3) = (0.0, 0.0);
    let x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta));
    let y23 = y2 + 0.5 * (y3 - y2);
    let dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta));
    let sections = vec![
        corner(x0, ylow, dydx0, x01, y01, dydx01, c),
        corner(x01, y01, dydx01, x1s, y1s, dydx1s, c),
        corner(x1s, y1s, dydx1s, x2, y2, dydx2, c),
        corner(x2, y2, dydx2, x23, y23, dydx23, c),
        corner(x23, y23, dydx23, x3, ylow, dydx3, c),
    ];
    Curve::new(sections, [x0, x3, ylow, ylow, 0.0, 0.0])
}

fn force_velocity_sections(p: &ForceVelocityParams) -> (Vec<super::bezier::Section>, [f64; 6]) {
    let (dydx_c, dydx_near_c, dydx_iso) = (
        p.concentric_slope_at_vmax,
        p.concentric_slope_near_vmax,
        p.isometric_slope,
    );
    let (dydx_e, dydx_near_e, fmax_e) = (
        p.eccentric_slope_at_vmax,
        p.eccentric_slope_near_vmax,
        p.max_eccentric_velocity_force_multiplier,
    );
    let c_c = scale_curviness(p.concentric_curviness);
    let c_e = scale_curviness(p.eccentric_curviness);
    let (x_c, y_c) = (-1.0, 0.0);
    let x_near_c = -0.9;
    let y_near_c = y_c + 0.5 * dydx_near_c * (x_near_c - x_c) + 0.5 * dydx_c * (x_near_c - x_c);
    let (x_iso, y_iso) = (0.0, 1.0);
    let (x_e, y_e) = (1.0, fmax_e);
    let x_near_e = 0.9;
    let y_near_e = y_e + 0.5 * dydx_near_e * (x_near_e - x_e) + 0.5 * dydx_e * (x_near_e - x_e);
    let sections = vec![
        corner(x_c, y_c, dydx_c, x_near_c, y_near_c, dydx_near_c, c_c),
        corner(x_near_c, y_near_c, dydx_near_c, x_iso, y_iso, dydx_iso, c_c),
        corner(x_iso, y_iso, dydx_iso, x_near_e, y_near_e, dydx_near_e, c_e),
        corner(x_near_e, y_near_e, dydx_near_e, x_e, y_e, dydx_e, c_e),
    ];
    (sections, [x_c, x_e, y_c, y_e, dydx_c, dydx_e])
}

/// `createFiberForceVelocityCurve`: four corners through (-1, 0), (0, 1), (1, fmaxE).
pub fn force_velocity(p: &ForceVelocityParams) -> Curve {
    let (sections, ends) = force_velocity_sections(p);
    Curve::new(sections, ends)
}

/// `createFiberForceVelocityInverseCurve`: the same corners with x and y swapped. Its end
/// slopes are 1/slope, so the slopes at vmax must be positive.
pub fn force_velocity_inverse(p: &ForceVelocityParams) -> Curve {
    let (sections, ends) = force_velocity_sections(p);
    Curve::new(sections, ends).swapped()
}

/// `createFiberForceLengthCurve(eZero, eIso, kLow, kIso, curviness)`: two corners.
pub fn fiber_force_length(p: &FiberForceLengthParams) -> Curve {
    let c = scale_curviness(p.curviness);
    let (k_low, k_iso) = (p.stiffness_at_low_force, p.stiffness_at_one_norm_force);
    let (x_zero, y_zero) = (1.0 + p.strain_at_zero_force, 0.0);
    let (x_iso, y_iso) = (1.0 + p.strain_at_one_norm_force, 1.0);
    let delta_x = (0.1 * (1.0 / k_iso)).min(0.1 * (x_iso - x_zero));
    let x_low = x_zero + delta_x;
    let x_foot = x_zero + 0.5 * (x_low - x_zero);
    let y_low = k_low * (x_low - x_foot);
    let sections = vec![
        corner(x_zero, y_zero, 0.0, x_low, y_low, k_low, c),
        corner(x_low, y_low, k_low, x_iso, y_iso, k_iso, c),
    ];
    Curve::new(sections, [x_zero, x_iso, y_zero, y_iso, 0.0, k_iso])
}

/// `createTendonForceLengthCurve(eIso, kIso, fToe, curviness)`: a toe of two corners, linear
/// beyond.
pub fn tendon_force_length(p: &TendonForceLengthParams) -> Curve {
    let c = scale_curviness(p.curviness);
    let (x0, y0, dydx0) = (1.0, 0.0, 0.0);
    let (x_iso, y_iso, k_iso) = (
        1.0 + p.strain_at_one_norm_force,
        1.0,
        p.stiffness_at_one_norm_force,
    );
    let y_toe = p.norm_force_at_toe_end;
    let x_toe = (y_toe - 1.0) / k_iso + x_iso;
    // The toe's line meets the x axis right of the origin, to limit its curvature.
    let x_foot = 1.0 + (x_toe - 1.0) / 10.0;
    let y_foot = 0.0;
    let y_toe_mid = y_toe * 0.5;
    let x_toe_mid = (y_toe_mid - y_iso) / k_iso + x_iso;
    let dydx_toe_mid = (y_toe_mid - y_foot) / (x_toe_mid - x_foot);
    let x_toe_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot);
    let y_toe_ctrl = y_foot + dydx_toe_mid * (x_toe_ctrl - x_foot);
    let sections = vec![
        corner(x0, y0, dydx0, x_toe_ctrl, y_toe_ctrl, dydx_toe_mid, c),
        corner(x_toe_ctrl, y_toe_ctrl, dydx_toe_mid, x_toe, y_toe, k_iso, c),
    ];
    Curve::new(sections, [x0, x_toe, y0, y_toe, dydx0, k_iso])
}

/// The curves of one muscle after OpenSim's mode-dependent edits (made when a
/// Millard2012EquilibriumMuscle is finalised):
/// - damped (fiber_damping >= 0.001): active-FL minimum 0, FV slopes at vmax 0;
/// - undamped: active-FL minimum >= 0.1, FV slopes at vmax >= half the "near vmax" slopes.
///
/// In both, the inverse FV curve is built with end slopes of half the near-vmax slopes, which
/// keeps it invertible.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveSet {
    pub active_force_length: Curve,
    pub force_velocity: Curve,
    pub force_velocity_inverse: Curve,
    pub fiber_force_length: Curve,
    pub tendon_force_length: Curve,
    /// The tendon curve with x and y swapped: normalised tendon length for a normalised force.
    pub tendon_force_length_inverse: Curve,
    /// x0 of the active force-length curve (normalised).
    pub min_norm_active_fiber_length: f64,
}

/// The user-settable curve parameters of one muscle.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CurveParams {
    pub active_force_length: ActiveForceLengthParams,
    pub force_velocity: ForceVelocityParams,
    pub fiber_force_length: FiberForceLengthParams,
    pub tendon_force_length: TendonForceLengthParams,
}

impl CurveSet {
    /// The six curves, in field order.
    pub fn all(&self) -> [&Curve; 6] {
        [
            &self.active_force_length,
            &self.force_velocity,
            &self.force_velocity_inverse,
            &self.fiber_force_length,
            &self.tendon_force_length,
            &self.tendon_force_length_inverse,
        ]
    }

    pub fn build(params: &CurveParams, damped: bool) -> CurveSet {
        let mut fal = params.active_force_length;
        let mut fv = params.force_velocity;
        if damped {
            fal.minimum_value = 0.0;
            fv.concentric_slope_at_vmax = 0.0;
            fv.eccentric_slope_at_vmax = 0.0;
        } else {
            fal.minimum_value = fal.minimum_value.max(0.1);
            fv.concentric_slope_at_vmax = fv
                .concentric_slope_at_vmax
                .max(0.5 * fv.concentric_slope_near_vmax);
            fv.eccentric_slope_at_vmax = fv
                .eccentric_slope_at_vmax
                .max(0.5 * fv.eccentric_slope_near_vmax);
        }
        let mut fv_inv = fv;
        fv_inv.concentric_slope_at_vmax = 0.5 * fv.concentric_slope_near_vmax;
        fv_inv.eccentric_slope_at_vmax = 0.5 * fv.eccentric_slope_near_vmax;
        CurveSet {
            active_force_length: active_force_length(&fal),
            force_velocity: force_velocity(&fv),
            force_velocity_inverse: force_velocity_inverse(&fv_inv),
            fiber_force_length: fiber_force_length(&params.fiber_force_length),
            tendon_force_length: tendon_force_length(&params.tendon_force_length),
            tendon_force_length_inverse: tendon_force_length(&params.tendon_force_length).swapped(),
            min_norm_active_fiber_length: fal.min_norm_active_fiber_length,
        }
    }
}

impl CurveSet {
    /// The finalised curves for these parameters and mode, built once per distinct
    /// (parameters, mode) and shared: most muscles use OpenSim's default curves, so a model's
    /// muscles share two or three sets, which keeps the evaluation tables in cache.
    pub fn shared(params: &CurveParams, damped: bool) -> std::sync::Arc<CurveSet> {
        use std::sync::{Arc, Mutex};
        type Cache = Mutex<Vec<((CurveParams, bool), Arc<CurveSet>)>>;
        static CACHE: Cache = Mutex::new(Vec::new());
        let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, set)) = cache.iter().find(|(k, _)| k.0 == *params && k.1 == damped) {
            return set.clone();
        }
        let set = Arc::new(CurveSet::build(params, damped));
        cache.push(((*params, damped), set.clone()));
        set
    }
}
