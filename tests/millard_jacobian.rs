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
