//! Which OpenSim muscle class the elastic trajectory solve poses its muscles with: the
//! Millard2012EquilibriumMuscle that `muscle::millard` reproduces (the default, the study's
//! elastic tendon), or the DeGrooteFregly2016Muscle that MocoInverse requires (`muscle::degroote`),
//! for a comparison with Moco curve for curve. Both keep the muscle's Fiso, lengths, pennation,
//! maximum velocity, damping and time constants, as OpenSim's `replaceMuscles` does.
//!
//! What changes with the class, and only that, lives here:
//! - the four curves (value, slope, curvature);
//! - the fiber's range: Millard's minimum length (its active curve's, or the pennation's)
//!   against DeGrooteFregly2016's 0.2 l_opt, and there the tendon force state's bounds [0, 5]
//!   Fiso in fiber length;
//! - the activation dynamics: Millard's (OpenSim `calcActivationDerivative`) or the
//!   tanh-blended ones of DeGrooteFregly2016 (`muscle::degroote::activation_rate`).

use super::fixed::MAX_NORM_FIBER;
use crate::muscle::degroote::{self, DeGrooteFregly2016};
use crate::muscle::millard::Millard;

/// The muscle class of the elastic pipeline's trajectory solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Curves {
    #[default]
    Millard2012,
    DeGrooteFregly2016,
}

/// Value, slope and curvature.
pub type Curve3 = (f64, f64, f64);

/// One muscle's four curves at a state: f_T(l~_t), f_L(l~), f_V(v~), f_PE(l~), and the damping.
pub struct FiberCurves {
    pub tendon: Curve3,
    pub active: Curve3,
    pub velocity: Curve3,
    pub passive: Curve3,
    pub damping: f64,
}

impl Curves {
    pub fn name(self) -> &'static str {
        match self {
            Curves::Millard2012 => "millard2012",
            Curves::DeGrooteFregly2016 => "degroote-fregly2016",
        }
    }

    pub fn parse(name: &str) -> Option<Curves> {
        [Curves::Millard2012, Curves::DeGrooteFregly2016]
            .into_iter()
            .find(|c| c.name() == name)
    }

    /// Muscle `m`'s curves at normalised tendon length `lt`, fiber length `l`, velocity `v`.
    pub fn at(self, m: &Millard, lt: f64, l: f64, v: f64) -> FiberCurves {
        match self {
            Curves::Millard2012 => {
                let c = &m.curves;
                FiberCurves {
                    tendon: c.tendon_force_length.value_slope_curvature(lt),
                    active: c.active_force_length.value_slope_curvature(l),
                    velocity: c.force_velocity.value_slope_curvature(v),
                    passive: c.fiber_force_length.value_slope_curvature(l),
                    damping: if m.damped {
                        m.params.fiber_damping
                    } else {
                        0.0
                    },
                }
            }
            Curves::DeGrooteFregly2016 => {
                let c = DeGrooteFregly2016::of(&m.params);
                FiberCurves {
                    tendon: c.tendon_force_length(lt),
                    active: c.active_force_length(l),
                    velocity: DeGrooteFregly2016::force_velocity(v),
                    passive: c.passive_force_length(l),
                    damping: m.params.fiber_damping,
                }
            }
        }
    }

    /// The shortest fiber (m).
    pub fn min_fiber_length(self, m: &Millard) -> f64 {
        match self {
            Curves::Millard2012 => m.min_fiber_length,
            Curves::DeGrooteFregly2016 => (degroote::MIN_NORM_FIBER_LENGTH
                * m.params.optimal_fiber_length)
                .max(m.pennation.min_fiber_length()),
        }
    }

    /// The shortest fiber's projection on the tendon (m).
    pub fn min_fiber_length_along_tendon(self, m: &Millard) -> f64 {
        match self {
            Curves::Millard2012 => m.min_fiber_length_along_tendon,
            Curves::DeGrooteFregly2016 => along(m, self.min_fiber_length(m)),
        }
    }

    /// The normalised tendon length at normalised tendon force `f` (at least 1).
    pub fn tendon_length_at(self, m: &Millard, f: f64) -> f64 {
        match self {
            Curves::Millard2012 => m.curves.tendon_force_length_inverse.value(f).max(1.0),
            Curves::DeGrooteFregly2016 => DeGrooteFregly2016::of(&m.params)
                .tendon_length_at(f)
                .max(1.0),
        }
    }

    /// Bounds of the normalised fiber length at MTU length `mtu_length`. Millard's: its
    /// shortest fiber, and a loose upper bound (its tendon curve is flat at zero below slack).
    /// DeGrooteFregly2016's: the tendon force state's bounds [0, 5] Fiso (its tendon curve turns
    /// negative below slack), within its shortest fiber.
    pub fn fiber_bounds(self, m: &Millard, mtu_length: f64) -> (f64, f64) {
        let lopt = m.params.optimal_fiber_length;
        let shortest = self.min_fiber_length(m) / lopt;
        match self {
            Curves::Millard2012 => (shortest, MAX_NORM_FIBER),
            Curves::DeGrooteFregly2016 => {
                let lts = m.params.tendon_slack_length;
                let fiber = |tendon: f64| {
                    let along = (mtu_length - lts * tendon).max(0.0);
                    let h = m.pennation.height;
                    (along * along + h * h).sqrt() / lopt
                };
                let longest = fiber(1.0);
                let at_max = fiber(self.tendon_length_at(m, degroote::MAX_NORM_TENDON_FORCE));
                (shortest.max(at_max).min(longest), longest)
            }
        }
    }

    /// The highest and the lowest activation rate at activation `a` (value, slope, curvature
    /// in `a`): the rates at full and at the least excitation `a_min`.
    pub fn rate_bounds(self, a: f64, tau: [f64; 2], a_min: f64) -> [Curve3; 2] {
        match self {
            Curves::Millard2012 => super::dynamics::rate_bounds(a, tau, a_min),
            Curves::DeGrooteFregly2016 => [
                degroote::activation_rate(a, 1.0, tau),
                degroote::activation_rate(a, a_min, tau),
            ],
        }
    }

    /// The excitation that gives activation `a` the rate `rate`.
    pub fn excitation(self, a: f64, rate: f64, tau: [f64; 2], a_min: f64) -> f64 {
        match self {
            Curves::Millard2012 => super::excitation_from_rate(a, rate, tau),
            Curves::DeGrooteFregly2016 => degroote::excitation_for_rate(a, rate, tau, a_min),
        }
    }
}

/// A fiber length's projection on the tendon (m), at least a small positive length.
fn along(m: &Millard, fiber_length: f64) -> f64 {
    let h = m.pennation.height;
    (fiber_length * fiber_length - h * h)
        .max(1e-12 * fiber_length * fiber_length)
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::muscle::millard::MillardParams;

    /// DeGrooteFregly2016's fiber bounds by hand on an unpennated muscle: the tendon at slack
    /// (zero force) and at 5 Fiso, the shortest fiber 0.2 l_opt.
    #[test]
    fn degroote_fiber_bounds_are_the_tendon_force_bounds_by_hand() {
        let m = Millard::new(MillardParams::new("m", 1000.0, 0.1, 0.2, 0.0)).unwrap();
        let c = Curves::DeGrooteFregly2016;
        // f_T(l) = 0.2 exp(kT (l - 1)) - 0.2, kT = ln 6 / 0.049: f_T = 5 at l = 1 + ln 26 / kT.
        let at_five = 1.0 + 26f64.ln() / (6f64.ln() / 0.049);
        let (lo, hi) = c.fiber_bounds(&m, 0.31);
        assert!((hi - (0.31 - 0.2) / 0.1).abs() < 1e-12, "{hi}");
        assert!((lo - (0.31 - 0.2 * at_five) / 0.1).abs() < 1e-9, "{lo}");
        // A short path: the shortest fiber binds below.
        let (lo, hi) = c.fiber_bounds(&m, 0.225);
        assert!(
            (lo - 0.2).abs() < 1e-12 && (hi - 0.25).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert!((c.min_fiber_length_along_tendon(&m) - 0.02).abs() < 1e-15);
    }

    /// The Millard branch is `muscle::millard`'s own curves and rates.
    #[test]
    fn millard_branch_is_millards_own() {
        let m = Millard::new(MillardParams::new("m", 1000.0, 0.1, 0.2, 0.0)).unwrap();
        let f = Curves::Millard2012.at(&m, 1.02, 0.9, -0.2);
        assert_eq!(f.active.0, m.curves.active_force_length.value(0.9));
        assert_eq!(f.tendon.0, m.curves.tendon_force_length.value(1.02));
        let r = Curves::Millard2012.rate_bounds(0.3, [0.01, 0.04], m.min_activation);
        assert!((r[0].0 - m.activation_derivative(0.3, 1.0)).abs() < 1e-9 * r[0].0);
    }
}
