//! MuJoCo muscle gain and bias parameters fitted to an OpenSim muscle's Millard curves, for
//! models converted by `mjcf from-osim`.
//!
//! MuJoCo's active force-length curve (`mju_muscleGain`) is four half-quadratics: the ascending
//! limb depends on `lmin` only and the descending one on `lmax` only, so each is fitted by
//! least squares to OpenSim's `ActiveForceLengthCurve` on its own side of the optimum, taken
//! above its floor (`minimum_value`, which OpenSim adds to keep the curve off zero; MuJoCo's
//! goes to zero at lmin and lmax): (f - min) / (1 - min). The
//! passive curve (`mju_muscleBias`, shaped by `lmax`) is then scaled by `fpmax` to the
//! `FiberForceLengthCurve` (linear least squares), and `fvmax` is the force-velocity curve's
//! eccentric plateau (`max_eccentric_velocity_force_multiplier`).

use crate::muscle::millard::curves::{
    ActiveForceLengthParams, FiberForceLengthParams, active_force_length, fiber_force_length,
};
use crate::muscle::mujoco::gain_length;

/// Fitted MuJoCo parameters with their RMS misfit (normalised force).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub lmin: f64,
    pub lmax: f64,
    pub fpmax: f64,
    pub fvmax: f64,
    pub active_rms: f64,
    pub passive_rms: f64,
}

/// MuJoCo's passive curve with fpmax = 1 (`mju_muscleBias` without the force).
fn passive(l: f64, lmax: f64) -> f64 {
    let b = 0.5 * (1.0 + lmax);
    if l <= 1.0 {
        0.0
    } else if l <= b {
        let x = (l - 1.0) / (b - 1.0);
        0.5 * x * x
    } else {
        0.5 + (l - b) / (b - 1.0)
    }
}

fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64)
}

/// Fits the MuJoCo muscle to the curves of an OpenSim muscle (its curve parameters where the
/// file sets them, OpenSim's defaults otherwise).
pub fn fit(muscle: &opensim_convert::OsimMuscle) -> Gains {
    let set = |name: &str, key: &str, default: f64| {
        muscle
            .curves
            .get(name)
            .and_then(|c| c.get(key))
            .copied()
            .unwrap_or(default)
    };
    let d = ActiveForceLengthParams::default();
    let afl = active_force_length(&ActiveForceLengthParams {
        min_norm_active_fiber_length: set(
            "ActiveForceLengthCurve",
            "min_norm_active_fiber_length",
            d.min_norm_active_fiber_length,
        ),
        transition_norm_fiber_length: set(
            "ActiveForceLengthCurve",
            "transition_norm_fiber_length",
            d.transition_norm_fiber_length,
        ),
        max_norm_active_fiber_length: set(
            "ActiveForceLengthCurve",
            "max_norm_active_fiber_length",
            d.max_norm_active_fiber_length,
        ),
        shallow_ascending_slope: set(
            "ActiveForceLengthCurve",
            "shallow_ascending_slope",
            d.shallow_ascending_slope,
        ),
        minimum_value: set("ActiveForceLengthCurve", "minimum_value", d.minimum_value),
    });
    let floor = set("ActiveForceLengthCurve", "minimum_value", d.minimum_value);
    let active = |l: f64| ((afl.value(l) - floor) / (1.0 - floor)).max(0.0);
    let p = FiberForceLengthParams::default();
    let (e0, e1) = (
        set(
            "FiberForceLengthCurve",
            "strain_at_zero_force",
            p.strain_at_zero_force,
        ),
        set(
            "FiberForceLengthCurve",
            "strain_at_one_norm_force",
            p.strain_at_one_norm_force,
        ),
    );
    let fpl = fiber_force_length(&FiberForceLengthParams {
        strain_at_zero_force: e0,
        strain_at_one_norm_force: e1,
        // OpenSim's default stiffness follows the strains (FiberForceLengthCurve).
        stiffness_at_one_norm_force: 2.0 / (e1 - e0),
        ..p
    });
    let sse = |xs: &[f64], f: &dyn Fn(f64) -> f64| xs.iter().map(|&x| f(x).powi(2)).sum::<f64>();
    let ascending: Vec<f64> = grid(0.3, 1.0, 140).collect();
    let descending: Vec<f64> = grid(1.0, 2.0, 200).collect();
    let best = |cands: &mut dyn Iterator<Item = f64>, err: &dyn Fn(f64) -> f64| {
        cands
            .map(|c| (err(c), c))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .expect("candidates")
    };
    let (ea, lmin) = best(&mut grid(0.0, 0.9, 900), &|lmin| {
        sse(&ascending, &|l| gain_length(l, lmin, 2.0) - active(l))
    });
    let (ed, lmax) = best(&mut grid(1.1, 2.5, 1400), &|lmax| {
        sse(&descending, &|l| gain_length(l, 0.5, lmax) - active(l))
    });
    let stretch: Vec<f64> = grid(1.0, 1.0 + e1, 140).collect();
    let (gf, gg) = stretch.iter().fold((0.0, 0.0), |(a, b), &l| {
        let g = passive(l, lmax);
        (a + g * fpl.value(l), b + g * g)
    });
    let fpmax = if gg > 0.0 { gf / gg } else { 0.0 };
    let passive_rms =
        (sse(&stretch, &|l| fpmax * passive(l, lmax) - fpl.value(l)) / stretch.len() as f64).sqrt();
    Gains {
        lmin,
        lmax,
        fpmax,
        fvmax: muscle
            .curves
            .get("ForceVelocityCurve")
            .and_then(|c| c.get("max_eccentric_velocity_force_multiplier"))
            .copied()
            .unwrap_or(1.4),
        active_rms: ((ea + ed) / (ascending.len() + descending.len()) as f64).sqrt(),
        passive_rms,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_passive_shape_is_mujocos_bias() {
        // Closed form of mju_muscleBias at the quadratic's end b = (1 + lmax)/2: 0.5, then
        // slope 1/(b - 1).
        let lmax = 1.6;
        assert!((passive(1.3, lmax) - 0.5).abs() < 1e-12);
        assert!((passive(1.4, lmax) - (0.5 + 0.1 / 0.3)).abs() < 1e-12);
        assert_eq!(passive(0.9, lmax), 0.0);
    }

    #[test]
    fn the_fit_beats_mujocos_defaults_on_opensims_default_curves() {
        let m = opensim_convert::OsimMuscle {
            name: "synthetic_default_curves".into(),
            kind: "Millard2012EquilibriumMuscle".into(),
            max_isometric_force: 1000.0,
            optimal_fiber_length: 0.1,
            tendon_slack_length: 0.2,
            pennation_angle_at_optimal: 0.0,
            properties: Default::default(),
            curves: Default::default(),
            line: 0,
        };
        let g = fit(&m);
        let afl = active_force_length(&ActiveForceLengthParams::default());
        let active = |l: f64| ((afl.value(l) - 0.1) / 0.9).max(0.0);
        let rms = |lmin: f64, lmax: f64| {
            let xs: Vec<f64> = grid(0.3, 2.0, 340).collect();
            (xs.iter()
                .map(|&l| (gain_length(l, lmin, lmax) - active(l)).powi(2))
                .sum::<f64>()
                / xs.len() as f64)
                .sqrt()
        };
        // MuJoCo's defaults are lmin 0.5, lmax 1.6.
        assert!(rms(g.lmin, g.lmax) < rms(0.5, 1.6), "{g:?}");
        assert!(g.active_rms < 0.1 && g.passive_rms < 0.1, "{g:?}");
        assert_eq!(g.fvmax, 1.4);
    }
}
