//! The analytic Jacobian of the Millard state derivatives (used by the implicit integrator)
//! against central finite differences of the derivatives themselves.

use musclebench::muscle::millard::{Millard, MillardParams};

#[test]
fn analytic_jacobian_matches_finite_differences() {
    let cases = [
        ("soleus_r", 3549.0, 0.044, 0.248, 0.4939),
        ("tibant_r", 1152.9, 0.0683, 0.2405, 0.1952),
        ("short_tendon_fascicle", 20.0, 0.15, 0.016, 0.0),
    ];
    for (name, f, lo, ts, pen) in cases {
        for damping in [0.1, 0.0] {
            let mut p = MillardParams::new(name, f, lo, ts, pen);
            p.fiber_damping = damping;
            let m = Millard::new(p).unwrap();
            for (a, stretch, u, vmt) in [
                (0.3, 1.02, 0.5, 0.1),
                (0.7, 1.06, 0.2, -0.2),
                (0.1, 1.0, 0.05, 0.0),
            ] {
                let lmt = stretch * (ts + lo * pen.cos());
                let eq = m.equilibrium(a, lmt, 0.0).unwrap();
                let l = eq.fiber_length * 1.003;
                let (f0, j, _) = m
                    .derivatives_with_jacobian(a, l, (u, 0.0, lmt, vmt), None)
                    .unwrap();
                let rhs = |a: f64, l: f64| m.derivatives(a, l, u, lmt, vmt).unwrap();
                assert_eq!(f0, rhs(a, l));
                let (ha, hl) = (1e-6, 1e-7 * lo);
                let fd_a = [
                    (rhs(a + ha, l)[0] - rhs(a - ha, l)[0]) / (2.0 * ha),
                    (rhs(a + ha, l)[1] - rhs(a - ha, l)[1]) / (2.0 * ha),
                ];
                let fd_l = [
                    (rhs(a, l + hl)[0] - rhs(a, l - hl)[0]) / (2.0 * hl),
                    (rhs(a, l + hl)[1] - rhs(a, l - hl)[1]) / (2.0 * hl),
                ];
                for (got, want, what) in [
                    (j[0][0], fd_a[0], "da'/da"),
                    (j[1][0], fd_a[1], "dl'/da"),
                    (j[0][1], fd_l[0], "da'/dl"),
                    (j[1][1], fd_l[1], "dl'/dl"),
                ] {
                    let scale = want.abs().max(1.0);
                    assert!(
                        (got - want).abs() <= 1e-4 * scale,
                        "{name} beta={damping} a={a}: {what} analytic {got} vs fd {want}"
                    );
                }
            }
        }
    }
}

/// `held_activation_slope` from an isometric equilibrium: holding the activation there keeps
/// the state still, so the variational equation has constant coefficients and its closed form
/// is exact; it must equal a central difference of tight integrations over the frame with the
/// activation held at a +- h. Over a long frame it tends to the slope of the static
/// equilibrium's tendon force; with a rigid tendon it is Fiso fal fv cos(phi).
#[test]
fn held_activation_slope_matches_integrations_and_the_static_limit() {
    use musclebench::muscle::millard::{MuscleState, Tolerance, drive::Sampled};
    let tight = Tolerance {
        accuracy: 1e-11,
        ..Tolerance::tight()
    };
    for (name, f, lo, ts, pen) in [
        ("soleus_r", 3549.0, 0.044, 0.248, 0.4939),
        ("tibant_r", 1152.9, 0.0683, 0.2405, 0.1952),
        ("short_tendon_fascicle", 20.0, 0.15, 0.016, 0.0),
    ] {
        let m = Millard::new(MillardParams::new(name, f, lo, ts, pen)).unwrap();
        for (a, stretch) in [(0.3, 1.02), (0.7, 1.06), (0.1, 1.0)] {
            let lmt = stretch * (ts + lo * pen.cos());
            let l0 = m.equilibrium(a, lmt, 0.0).unwrap().fiber_length;
            let force_after = |act: f64, dt: f64| {
                let drive = Sampled {
                    t0: 0.0,
                    dt,
                    mtu_length: vec![lmt, lmt],
                    mtu_speed: vec![0.0, 0.0],
                    excitation: vec![act, act],
                };
                let mut st = MuscleState::new(0.0, act, l0);
                m.integrate_to(&mut st, dt, &drive, &tight).unwrap();
                m.outputs(act, st.at(dt)[1], lmt, 0.0).unwrap().tendon_force
            };
            for dt in [0.01, 0.002] {
                let (slope, s) = m.held_activation_slope(a, l0, lmt, 0.0, dt).unwrap();
                let h = 1e-4;
                let fd = (force_after(a + h, dt) - force_after(a - h, dt)) / (2.0 * h);
                assert!(s.is_finite());
                assert!(
                    (slope - fd).abs() <= 1e-4 * fd.abs().max(1e-3 * f),
                    "{name} a={a} dt={dt}: slope {slope} vs integrations {fd}"
                );
            }
            // A long frame: the static equilibrium's slope.
            let (slope, _) = m.held_activation_slope(a, l0, lmt, 0.0, 10.0).unwrap();
            let h = 1e-5;
            let eq = |act: f64| m.equilibrium(act, lmt, 0.0).unwrap().tendon_force;
            let fd = (eq(a + h) - eq(a - h)) / (2.0 * h);
            assert!(
                (slope - fd).abs() <= 1e-5 * fd.abs().max(1e-3 * f),
                "{name} a={a}: long-frame slope {slope} vs static {fd}"
            );
        }
        // Rigid tendon: the fiber force along the path, linear in activation.
        let mut p = MillardParams::new(name, f, lo, ts, pen);
        p.ignore_tendon_compliance = true;
        let r = Millard::new(p).unwrap();
        let (lmt, vmt) = (1.03 * (ts + lo * pen.cos()), 0.05);
        let (slope, s) = r.held_activation_slope(0.4, 0.0, lmt, vmt, 0.01).unwrap();
        let out = |act: f64| r.outputs(act, 0.0, lmt, vmt).unwrap().tendon_force;
        assert_eq!(s, 0.0);
        assert!(
            (slope - (out(0.5) - out(0.3)) / 0.2).abs() <= 1e-9 * f,
            "{name} rigid"
        );
    }
}
