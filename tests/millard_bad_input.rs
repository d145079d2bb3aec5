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
