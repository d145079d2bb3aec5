//! Non-physical parameters and states give errors that name the muscle, never NaN.

use musclebench::muscle::MuscleError;
use musclebench::muscle::millard::{Millard, MillardParams};

fn soleus() -> MillardParams {
    MillardParams::new("soleus_r", 3549.0, 0.044, 0.282, 0.4363)
}

#[test]
fn non_physical_parameters_are_refused() {
    for (what, edit) in [
        (
            "max_isometric_force",
            Box::new(|p: &mut MillardParams| p.max_isometric_force = 0.0)
                as Box<dyn Fn(&mut MillardParams)>,
        ),
        (
            "optimal_fiber_length",
            Box::new(|p: &mut MillardParams| p.optimal_fiber_length = -0.01),
        ),
        (
            "tendon_slack_length",
            Box::new(|p: &mut MillardParams| p.tendon_slack_length = f64::NAN),
        ),
        (
            "pennation_angle_at_optimal",
            Box::new(|p: &mut MillardParams| p.pennation_angle_at_optimal = 1.5),
        ),
        (
            "minimum_activation",
            Box::new(|p: &mut MillardParams| p.minimum_activation = 1.0),
        ),
        (
            // A tenth of the strain with the default stiffness (28.1 < 1 / 0.0049): OpenSim's
            // TendonForceLengthCurve refuses it, since its toe would bend backwards.
            "tendon stiffness_at_one_norm_force",
            Box::new(|p: &mut MillardParams| {
                p.curves.tendon_force_length.strain_at_one_norm_force = 0.0049
            }),
        ),
    ] {
        let mut p = soleus();
        edit(&mut p);
        match Millard::new(p) {
            Err(MuscleError::Parameter {
                muscle, what: w, ..
            }) => {
                assert_eq!(muscle, "soleus_r");
                assert_eq!(w, what);
            }
            other => panic!("{what}: {other:?}"),
        }
    }
}

#[test]
fn bad_states_are_refused() {
    let m = Millard::new(soleus()).unwrap();
    assert!(matches!(
        m.equilibrium(1.2, 0.32, 0.0),
        Err(MuscleError::Activation { .. })
    ));
    assert!(matches!(
        m.equilibrium(0.5, f64::NAN, 0.0),
        Err(MuscleError::NonFinite {
            what: "mtu_length",
            ..
        })
    ));
    // Shorter than the shortest fiber projected on the tendon: no physical configuration.
    let short = 0.5 * m.min_fiber_length_along_tendon;
    let err = m.equilibrium(0.5, short, 0.0).unwrap_err();
    assert!(matches!(err, MuscleError::MtuTooShort { .. }), "{err}");
    assert!(err.to_string().contains("soleus_r"));
    assert!(matches!(
        m.outputs(0.5, 0.04, 0.32, f64::INFINITY),
        Err(MuscleError::NonFinite {
            what: "mtu_speed",
            ..
        })
    ));
}

#[test]
fn a_slack_muscle_clamps_at_its_minimum_length_with_finite_outputs() {
    // MTU just long enough for the shortest fiber: the tendon is slack, the fiber clamped.
    let m = Millard::new(soleus()).unwrap();
    let lmt = m.min_fiber_length_along_tendon + 0.5 * m.params.tendon_slack_length;
    let eq = m.equilibrium(0.8, lmt, 0.0).unwrap();
    let o = m.outputs(0.8, eq.fiber_length, lmt, -0.1).unwrap();
    assert!((o.fiber_length - m.min_fiber_length).abs() < 1e-12);
    assert_eq!(o.tendon_force, 0.0);
    assert!(o.clamped && o.fiber_velocity == 0.0);
}

#[test]
fn rigid_tendon_is_the_limit_of_a_stiff_elastic_tendon() {
    // Closed-form expectation: as the tendon's strain at Fiso goes to 0, the elastic model's
    // static tendon force tends to the rigid-tendon model's at the same MTU length.
    let mut stiff = MillardParams::new("stiff", 1000.0, 0.1, 0.2, 0.2);
    stiff.curves.tendon_force_length.strain_at_one_norm_force = 1e-5;
    stiff.curves.tendon_force_length.stiffness_at_one_norm_force = 1.375 / 1e-5;
    let mut rigid = stiff.clone();
    rigid.ignore_tendon_compliance = true;
    let (stiff, rigid) = (Millard::new(stiff).unwrap(), Millard::new(rigid).unwrap());
    for (a, lmt) in [(0.2, 0.29), (0.6, 0.30), (1.0, 0.31)] {
        let e = stiff.equilibrium(a, lmt, 0.0).unwrap();
        let fe = stiff
            .outputs(a, e.fiber_length, lmt, 0.0)
            .unwrap()
            .tendon_force;
        let r = rigid.outputs(a, 0.0, lmt, 0.0).unwrap();
        assert!(
            (fe - r.tendon_force).abs() < 2e-3 * 1000.0,
            "a={a}: elastic {fe} vs rigid {}",
            r.tendon_force
        );
        assert!(
            (e.fiber_length - r.fiber_length).abs() < 1e-5,
            "fiber length"
        );
        // The rigid model's fiber length is the path minus the slack tendon.
        let along = lmt - 0.2;
        assert!(
            (r.fiber_length - (along * along + (0.1 * 0.2f64.sin()).powi(2)).sqrt()).abs() < 1e-12
        );
    }
    // With a rigid tendon the fiber length is no state: its derivative is 0.
    let d = rigid.derivatives(0.3, 0.12, 0.8, 0.30, 0.2).unwrap();
    assert_eq!(d[1], 0.0);
    assert!(d[0] > 0.0);
}
