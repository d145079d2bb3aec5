//! The force a Millard muscle can add per unit activation with its tendon held at slack length:
//! OpenSim 4.6's `Millard2012EquilibriumMuscle::calcInextensibleTendonActiveFiberForce(s, 1)`,
//! which StaticOptimization takes as each muscle's optimal force when `use_muscle_physiology`
//! is on (`StaticOptimizationTarget::prepareToOptimize`).
//!
//! OpenSim's steps: fiber length l = sqrt(h^2 + (l_MTU - l_ts)^2), the pennation angle phi
//! from l, fiber velocity v = v_MTU cos(phi) (tendon speed 0); zero if l is at most the minimum
//! fiber length; else Fiso a fal(l/lopt) fv(v/(lopt vmax)) cos(phi'), where phi' is
//! `calcPennationAngle(lceN)`: OpenSim 4.6 passes the *normalised* fiber length to the
//! pennation model there (a unit slip in `calcActiveFiberForceAlongTendon`), so for a pennated
//! muscle cos(phi') = sqrt(1 - (h / (l/lopt))^2) is nearer 1 than cos(phi). We keep the slip,
//! so that this is OpenSim's number; it is exact for unpennated muscles either way.

use super::params::Millard;

impl Millard {
    /// OpenSim's `calcInextensibleTendonActiveFiberForce` at `activation` (N), for the path's
    /// `mtu_length` (m) and lengthening `mtu_speed` (m/s).
    pub fn inextensible_active_force_along_tendon(
        &self,
        activation: f64,
        mtu_length: f64,
        mtu_speed: f64,
    ) -> f64 {
        let p = &self.params;
        let l = self
            .pennation
            .fiber_length(mtu_length, p.tendon_slack_length);
        if l.partial_cmp(&self.min_fiber_length) != Some(std::cmp::Ordering::Greater) {
            return 0.0;
        }
        let (_, cos_phi) = self.pennation.sin_cos(l);
        let v = mtu_speed * cos_phi;
        let l_n = l / p.optimal_fiber_length;
        let v_n = v / (p.optimal_fiber_length * p.max_contraction_velocity);
        let fal = self.curves.active_force_length.value(l_n);
        let fv = self.curves.force_velocity.value(v_n);
        // OpenSim's calcPennationAngle(lceN): the normalised length taken as a length.
        let (_, cos_slip) = self.pennation.sin_cos(l_n);
        p.max_isometric_force * self.clamp_activation(activation) * fal * fv * cos_slip
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::muscle::millard::MillardParams;

    fn muscle(pennation: f64) -> Millard {
        let mut p = MillardParams::new("m", 1000.0, 0.1, 0.2, pennation);
        p.fiber_damping = 0.1;
        Millard::new(p).unwrap()
    }

    #[test]
    fn unpennated_is_fiso_fal_fv_at_the_rigid_tendon_fiber() {
        let m = muscle(0.0);
        // l_MTU = l_ts + lopt: the fiber at its optimal length, isometric: fal = fv = 1.
        let f = m.inextensible_active_force_along_tendon(1.0, 0.3, 0.0);
        assert!((f - 1000.0).abs() < 1e-9, "{f}");
        // Shortening at 0.1 of vmax (lopt vmax = 1 m/s): the force-velocity curve's own value.
        let f = m.inextensible_active_force_along_tendon(0.5, 0.3, -0.1);
        let fv = m.curves.force_velocity.value(-0.1);
        assert!((f - 500.0 * fv).abs() < 1e-9 && fv < 1.0, "{f} {fv}");
        // A fiber shorter than the active curve's minimum gives no force.
        assert_eq!(
            m.inextensible_active_force_along_tendon(1.0, 0.2 + 0.03, 0.0),
            0.0
        );
    }

    #[test]
    fn pennated_takes_the_angle_at_the_normalised_length_as_opensim_does() {
        let phi0: f64 = 0.3;
        let m = muscle(phi0);
        // MTU length that puts the fiber at lopt: along the tendon lopt cos(phi0).
        let l_mtu = 0.2 + 0.1 * phi0.cos();
        let f = m.inextensible_active_force_along_tendon(1.0, l_mtu, 0.0);
        // By hand: fal = fv = 1 at l = lopt; cos of asin(h / 1) with h = 0.1 sin(0.3).
        let h = 0.1 * phi0.sin();
        let expected = 1000.0 * (1.0 - h * h).sqrt();
        assert!((f - expected).abs() < 1e-9, "{f} vs {expected}");
    }
}
