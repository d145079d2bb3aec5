//! The `sim` wrapper against closed forms on small synthetic models, and against libmujoco's
//! own numbers (finite differences) on MyoFullBody.

mod common;

use common::*;
use musclebench::sim::{Model, SimError};
use nalgebra::DMatrix;

fn arm() -> Model {
    Model::from_xml_str(SYNTHETIC_ARM, "synthetic_two_link_arm").unwrap()
}

#[test]
fn index_maps_names_and_addresses() {
    let m = arm();
    let ix = m.index();
    assert_eq!((m.nq(), m.nv(), m.nu(), m.ntendon()), (2, 2, 2, 2));
    let elbow = m.joint_id("elbow").unwrap();
    assert_eq!(
        (ix.joints[elbow].qpos_adr, ix.joints[elbow].dof_adr),
        (1, 1)
    );
    assert_eq!(
        ix.joints[m.joint_id("shoulder").unwrap()].range,
        Some([-3.0, 3.0])
    );
    assert_eq!(ix.joints[elbow].range, None);
    let a = m.actuator_id("m_shoulder").unwrap();
    assert!(ix.actuators[a].is_muscle);
    assert_eq!(
        ix.actuators[a].tendon,
        Some(m.tendon_id("shoulder_muscle").unwrap())
    );
    assert_eq!(ix.muscles(), vec![0, 1]);
    assert_eq!(
        ix.sites[m.site_id("b").unwrap()].body,
        m.body_id("fore").unwrap()
    );
    match m.joint_id("wrist") {
        Err(SimError::UnknownName {
            kind: "joint",
            name,
            ..
        }) => assert_eq!(name, "wrist"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn tendon_lengths_velocities_and_moment_arms_match_closed_form() {
    let m = arm();
    let mut d = m.make_data();
    let (q1, q2, w1, w2) = (0.4_f64, 0.7_f64, 1.3_f64, -0.6_f64);
    d.set_kinematics(&[q1, q2], &[w1, w2]).unwrap();

    // elbow_flexor: |a - b| with c = L1 - A1 along the upper arm.
    let c = L1 - A1;
    let l_elbow = (c * c + B * B + 2.0 * c * B * q2.cos()).sqrt();
    let dl_elbow = -c * B * q2.sin() / l_elbow;
    // shoulder_muscle: |w - a| with w = (0, H, 0), a = A1 (cos q1, sin q1, 0).
    let l_sh = (A1 * A1 + H * H - 2.0 * A1 * H * q1.sin()).sqrt();
    let dl_sh = -A1 * H * q1.cos() / l_sh;

    let (te, ts) = (
        m.tendon_id("elbow_flexor").unwrap(),
        m.tendon_id("shoulder_muscle").unwrap(),
    );
    assert_close(
        d.tendon_lengths()[te],
        l_elbow,
        1e-12,
        "elbow tendon length",
    );
    assert_close(
        d.tendon_lengths()[ts],
        l_sh,
        1e-12,
        "shoulder tendon length",
    );
    assert_close(
        d.tendon_velocities()[te],
        dl_elbow * w2,
        1e-12,
        "elbow tendon velocity",
    );
    assert_close(
        d.tendon_velocities()[ts],
        dl_sh * w1,
        1e-12,
        "shoulder tendon velocity",
    );
    // Muscle actuators on tendons with gear 1: MTU length and velocity are the tendon's.
    let (ae, as_) = (
        m.actuator_id("m_elbow").unwrap(),
        m.actuator_id("m_shoulder").unwrap(),
    );
    assert_close(d.mtu_lengths()[ae], l_elbow, 1e-12, "elbow MTU length");
    assert_close(
        d.mtu_velocities()[as_],
        dl_sh * w1,
        1e-12,
        "shoulder MTU velocity",
    );

    let mut r = DMatrix::zeros(0, 0);
    d.moment_arms(&mut r);
    assert_eq!(r.shape(), (2, 2));
    let (js, je) = (0, 1);
    assert_close(
        r[(ae, je)],
        -dl_elbow,
        1e-12,
        "elbow flexor moment arm at the elbow",
    );
    assert_close(
        r[(ae, js)],
        0.0,
        1e-15,
        "elbow flexor does not cross the shoulder",
    );
    assert_close(r[(as_, js)], -dl_sh, 1e-12, "shoulder moment arm");
    assert_close(
        r[(as_, je)],
        0.0,
        1e-15,
        "shoulder muscle does not cross the elbow",
    );
    // Flexing the elbow shortens a flexor: positive moment arm in the biomechanics convention.
    assert!(r[(ae, je)] > 0.0);
    let mut jac = DMatrix::zeros(2, 2);
    d.length_jacobian(&mut jac);
    assert_eq!(jac, -r);
}

/// With actuation disabled (the elastic pipelines' forward model) the actuators' lengths and
/// velocities are still the musculotendon paths': the same as libmujoco reports for the model
/// with actuation, at the same state (MuJoCo itself leaves actuator_velocity at zero there).
#[test]
fn actuation_disabled_keeps_actuator_lengths_and_velocities() {
    let m = arm();
    let off = m.with_actuation_disabled();
    let (q, v) = ([0.4, 0.7], [1.3, -0.6]);
    let (mut on_d, mut off_d) = (m.make_data(), off.make_data());
    on_d.set_kinematics(&q, &v).unwrap();
    for forward in [false, true] {
        off_d.set_state(&q, &v).unwrap();
        if forward {
            off_d.forward();
        } else {
            off_d.kinematics();
        }
        assert_eq!(off_d.mtu_lengths(), on_d.mtu_lengths());
        assert!(
            on_d.mtu_velocities().iter().all(|x| x.abs() > 1e-3),
            "{:?}",
            on_d.mtu_velocities()
        );
        for (a, b) in off_d.mtu_velocities().iter().zip(on_d.mtu_velocities()) {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
    }
}

#[test]
fn site_pose_and_jacobian_match_closed_form() {
    // Both the full position pass and the pose-only one (`set_pose`) the retargeting fit uses.
    for pose_only in [false, true] {
        site_pose_and_jacobian_case(pose_only);
    }
}

fn site_pose_and_jacobian_case(pose_only: bool) {
    let m = arm();
    let mut d = m.make_data();
    let (q1, q2) = (-0.3_f64, 1.1_f64);
    if pose_only {
        d.set_pose(&[q1, q2]).unwrap();
    } else {
        d.set_kinematics(&[q1, q2], &[0.0, 0.0]).unwrap();
    }
    let hand = m.site_id("hand").unwrap();
    let (s1, c1, s12, c12) = (q1.sin(), q1.cos(), (q1 + q2).sin(), (q1 + q2).cos());
    let p = d.site_pos(hand);
    assert_close(p[0], L1 * c1 + L2 * c12, 1e-14, "hand x");
    assert_close(p[1], L1 * s1 + L2 * s12, 1e-14, "hand y");
    assert_close(p[2], 0.0, 1e-14, "hand z");
    // Orientation: rotation about z by q1 + q2, row-major.
    let r = d.site_mat(hand);
    let want = [c12, -s12, 0.0, s12, c12, 0.0, 0.0, 0.0, 1.0];
    for k in 0..9 {
        assert_close(r[k], want[k], 1e-14, "hand orientation");
    }
    let nv = m.nv();
    let (mut jp, mut jr) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
    d.site_jacobian(hand, &mut jp, &mut jr);
    // Row-major 3 x nv: jp[row * nv + dof].
    let want_p = [
        -L1 * s1 - L2 * s12,
        -L2 * s12,
        L1 * c1 + L2 * c12,
        L2 * c12,
        0.0,
        0.0,
    ];
    for k in 0..6 {
        assert_close(jp[k], want_p[k], 1e-14, "translational Jacobian");
    }
    assert_eq!(jr, vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
}

#[test]
fn inverse_dynamics_of_a_pendulum_matches_closed_form() {
    let m = Model::from_xml_str(SYNTHETIC_PENDULUM, "synthetic_pendulum").unwrap();
    let mut d = m.make_data();
    for (q, qd, qdd) in [(0.3, 0.0, 1.5), (-1.2, 2.0, -0.4), (2.5, -1.0, 0.0)] {
        let tau = d.inverse(&[q], &[qd], &[qdd]).unwrap()[0];
        // tau = (Iyy + M L^2) qdd + M g L sin(q); velocity adds nothing for one hinge.
        let want = (IYY + M * L * L) * qdd + M * G * L * f64::sin(q);
        assert_close(tau, want, 1e-10, "pendulum torque");
        // And forward dynamics with that torque applied gives qdd back.
        d.set_state(&[q], &[qd]).unwrap();
        d.set_qfrc_applied(&[tau]).unwrap();
        d.forward();
        assert_close(d.qacc()[0], qdd, 1e-10, "forward acceleration");
        d.set_qfrc_applied(&[0.0]).unwrap();
    }
}

#[test]
fn forward_steps_integrate_a_free_fall() {
    let m = Model::from_xml_str(SYNTHETIC_FREE_BODY, "synthetic_free_body").unwrap();
    let mut d = m.make_data();
    let (dt, n) = (m.timestep(), 100);
    for _ in 0..n {
        d.step();
    }
    // Semi-implicit Euler: v_k = -g k dt, z_n = z0 - g dt^2 n (n + 1) / 2.
    let want = 1.0 - G * dt * dt * (n * (n + 1)) as f64 / 2.0;
    assert_close(d.qpos()[2], want, 1e-12, "height after the fall");
    assert_close(d.time(), n as f64 * dt, 1e-12, "time");
}

#[test]
fn bad_states_are_refused_with_the_model_named() {
    let m = arm();
    let mut d = m.make_data();
    let err = d.set_state(&[0.0; 3], &[0.0; 2]).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::Length {
                what: "qpos",
                expected: 2,
                got: 3,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("synthetic_two_link_arm"), "{err}");
    let err = d.set_state(&[0.0, f64::NAN], &[0.0; 2]).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::NonFinite {
                what: "qpos",
                index: 1,
                ..
            }
        ),
        "{err}"
    );
    let err = d
        .inverse(&[0.0; 2], &[0.0; 2], &[f64::INFINITY, 0.0])
        .unwrap_err();
    assert!(
        matches!(
            err,
            SimError::NonFinite {
                what: "qacc",
                index: 0,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn a_model_that_mujoco_rejects_reports_its_file_and_mujocos_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic_broken.xml");
    std::fs::write(
        &path,
        "<mujoco>\n<worldbody>\n<body>\n<joint type=\"bogus\"/>\n</body>\n</worldbody>\n</mujoco>\n",
    )
    .unwrap();
    let err = Model::from_file(&path).unwrap_err();
    let SimError::Compile { file, message } = &err else {
        panic!("{err:?}")
    };
    assert_eq!(file, &path.display().to_string());
    assert!(
        message.contains("bogus"),
        "MuJoCo's text should be passed on: {message}"
    );
    let line = err.to_string();
    assert!(line.starts_with(&path.display().to_string()), "{line}");

    let missing = dir.path().join("nope.xml");
    assert!(matches!(Model::from_file(&missing), Err(SimError::MissingFile(p)) if p == missing));
}
