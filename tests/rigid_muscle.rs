//! The Rust copy of MuJoCo's muscle against libmujoco's own `actuator_force` and `act_dot`,
//! for every MyoFullBody muscle at random states.

mod common;

use common::Rng;
use musclebench::models;
use musclebench::muscle::mujoco::RigidMuscle;
use musclebench::sim::{JointKind, Model};

#[test]
fn rust_rigid_muscle_equals_libmujoco_for_every_myofullbody_muscle() {
    let m = Model::from_file(models::myofullbody().unwrap()).unwrap();
    let muscles: Vec<(usize, RigidMuscle)> = m
        .index()
        .muscles()
        .into_iter()
        .map(|a| (a, RigidMuscle::new(m.muscle_params(a).unwrap())))
        .collect();
    assert_eq!(muscles.len(), 416);
    let mut d = m.make_data();
    let mut rng = Rng(2026);
    let (mut checked, mut active, mut passive) = (0, 0, 0);
    for _trial in 0..8 {
        let mut q = m.qpos0().to_vec();
        for j in &m.index().joints {
            if let (JointKind::Hinge | JointKind::Slide, Some([lo, hi])) = (j.kind, j.range) {
                q[j.qpos_adr] = rng.uniform(lo, hi);
            }
        }
        let qvel: Vec<f64> = (0..m.nv()).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let act: Vec<f64> = (0..m.act_len()).map(|_| rng.uniform(0.0, 1.0)).collect();
        let ctrl: Vec<f64> = (0..m.nu()).map(|_| rng.uniform(-0.2, 1.2)).collect();
        d.set_state(&q, &qvel).unwrap();
        d.set_act(&act).unwrap();
        d.set_ctrl(&ctrl).unwrap();
        d.forward();
        for (a, rm) in &muscles {
            let info = &m.index().actuators[*a];
            let (len, vel) = (
                d.mtu_lengths()[info.output],
                d.mtu_velocities()[info.output],
            );
            let act_a = act[info.act.unwrap()];
            let want = d.actuator_force()[info.output];
            let got = rm.force(len, vel, act_a);
            assert!(
                (got - want).abs() <= 1e-12 * want.abs().max(1e-300),
                "{}: Rust {got} vs libmujoco {want}",
                info.name
            );
            let want_dot = d.act_dot()[info.act.unwrap()];
            let got_dot = rm.activation_derivative(ctrl[*a], act_a);
            assert!(
                (got_dot - want_dot).abs() <= 1e-12 * want_dot.abs().max(1e-300),
                "{}: act_dot",
                info.name
            );
            checked += 1;
            active += usize::from(rm.gain(len, vel) != 0.0);
            passive += usize::from(rm.bias(len) != 0.0);
        }
    }
    // The states exercise both the active and the passive branches.
    assert_eq!(checked, 8 * 416);
    assert!(
        active > 1000 && passive > 100,
        "active {active}, passive {passive}"
    );
}

#[test]
fn derived_parameters_follow_the_lengthrange_normalisation() {
    let m = Model::from_file(models::myofullbody().unwrap()).unwrap();
    let a = m.actuator_id("tibant_r").unwrap();
    let rm = RigidMuscle::new(m.muscle_params(a).unwrap());
    let p = rm.params;
    // By hand from the definitions: L0 = (LR1 - LR0)/(r1 - r0), lts = LR0 - L0 r0.
    let l0 = (p.lengthrange[1] - p.lengthrange[0]) / (p.gainprm[1] - p.gainprm[0]);
    assert!((rm.optimal_fiber_length() - l0).abs() < 1e-15);
    assert!((rm.tendon_slack_length() - (p.lengthrange[0] - l0 * p.gainprm[0])).abs() < 1e-15);
    // At MTU length lts + L0 the normalised length is 1: full active force at zero velocity.
    let lopt_mtu = rm.tendon_slack_length() + l0;
    assert!((rm.normalised(lopt_mtu, 0.0).0 - 1.0).abs() < 1e-12);
    assert!((rm.tension(lopt_mtu, 0.0, 1.0) - rm.max_isometric_force()).abs() < 1e-9);
}
