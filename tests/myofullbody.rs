//! The `sim` wrapper on the provisioned MyoFullBody, checked against libmujoco's own numbers.

use musclebench::models;
use musclebench::sim::{JointKind, Model};
use nalgebra::DMatrix;

fn myofullbody() -> Model {
    Model::from_file(models::myofullbody().unwrap()).unwrap()
}

/// A deterministic, non-default pose: every limited hinge moved inside its range.
fn pose(m: &Model, phase: f64) -> Vec<f64> {
    let mut q = m.qpos0().to_vec();
    for (j, joint) in m.index().joints.iter().enumerate() {
        if joint.kind != JointKind::Hinge {
            continue;
        }
        if let Some([lo, hi]) = joint.range {
            let mid = 0.5 * (lo + hi);
            q[joint.qpos_adr] = mid + 0.3 * (hi - lo) * (j as f64 + phase).sin();
        }
    }
    q
}

#[test]
fn moment_arms_equal_finite_differences_of_mtu_length() {
    let m = myofullbody();
    let mut d = m.make_data();
    let q = pose(&m, 0.0);
    let qvel = vec![0.0; m.nv()];
    d.set_kinematics(&q, &qvel).unwrap();
    let mut jac = DMatrix::zeros(0, 0);
    d.length_jacobian(&mut jac);
    let mut r = DMatrix::zeros(0, 0);
    d.moment_arms(&mut r);
    assert_eq!(r, -&jac);

    let h = 1e-6;
    let (mut worst, mut checked) = (0.0_f64, 0usize);
    for joint in &m.index().joints {
        if !matches!(joint.kind, JointKind::Hinge | JointKind::Slide) {
            continue;
        }
        let mut qp = q.clone();
        qp[joint.qpos_adr] += h;
        d.set_kinematics(&qp, &qvel).unwrap();
        let lp = d.mtu_lengths().to_vec();
        qp[joint.qpos_adr] -= 2.0 * h;
        d.set_kinematics(&qp, &qvel).unwrap();
        let lm = d.mtu_lengths();
        for a in 0..m.nu() {
            let fd = (lp[a] - lm[a]) / (2.0 * h);
            let err = (jac[(a, joint.dof_adr)] - fd).abs();
            assert!(
                err < 1e-6,
                "{} about {}: moment {} vs finite difference {fd}",
                m.index().actuators[a].name,
                joint.name,
                jac[(a, joint.dof_adr)]
            );
            worst = worst.max(err);
            checked += 1;
        }
    }
    assert!(checked > 416 * 100, "checked {checked} entries");
    eprintln!("worst |dL/dq - finite difference| = {worst:e} over {checked} entries");
}

#[test]
fn mtu_velocity_is_moment_times_qvel() {
    let m = myofullbody();
    let mut d = m.make_data();
    let q = pose(&m, 1.0);
    let qvel: Vec<f64> = (0..m.nv()).map(|i| 0.5 * (i as f64 * 0.7).cos()).collect();
    d.set_kinematics(&q, &qvel).unwrap();
    let mut jac = DMatrix::zeros(0, 0);
    d.length_jacobian(&mut jac);
    let want = &jac * nalgebra::DVector::from_column_slice(&qvel);
    for a in 0..m.nu() {
        let v = d.mtu_velocities()[a];
        assert!(
            (v - want[a]).abs() < 1e-12 * (1.0 + want[a].abs()),
            "actuator {a}: {v} vs {}",
            want[a]
        );
    }
}

#[test]
fn one_data_per_thread_gives_the_serial_result_bit_for_bit() {
    let m = myofullbody();
    let poses: Vec<Vec<f64>> = (0..24).map(|k| pose(&m, 0.37 * k as f64)).collect();
    let qvel = vec![0.0; m.nv()];
    let lengths = |d: &mut musclebench::sim::Data, q: &Vec<f64>| {
        d.set_kinematics(q, &qvel).unwrap();
        d.mtu_lengths().to_vec()
    };
    let mut d = m.make_data();
    let serial: Vec<Vec<f64>> = poses.iter().map(|q| lengths(&mut d, q)).collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let parallel = pool.install(|| m.par_map(&poses, lengths));
    assert_eq!(serial, parallel);
}

#[test]
fn mjcf_info_reports_myofullbody_as_mujoco_does() {
    // Expected counts from MuJoCo 3.17's own compile of this model (../shared/notes/models.md).
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mjcf"))
        .args(["info", "myofullbody", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["nq"], 129);
    assert_eq!(v["nv"], 128);
    assert_eq!(v["nu"], 416);
    assert_eq!(v["muscles"], 416);
    assert_eq!(v["tendons"], 424);
    assert_eq!(v["equality_constraints"], 51);
    // Total mass equals the sum of the model's body masses.
    let m = myofullbody();
    let sum: f64 = m.index().bodies.iter().map(|b| b.mass).sum();
    assert!((v["total_mass"].as_f64().unwrap() - sum).abs() < 1e-9);
}

#[test]
fn mjcf_info_errors_are_one_line_and_non_zero() {
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_mjcf"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = run(&["info", "no-such-model"]);
    assert_eq!(code, Some(1));
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("no-such-model"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("synthetic_rejected.xml");
    std::fs::write(
        &bad,
        "<mujoco><worldbody><geom type=\"sphere\"/></worldbody></mujoco>",
    )
    .unwrap();
    let (code, err) = run(&["info", bad.to_str().unwrap()]);
    assert_eq!(code, Some(1));
    assert_eq!(err.lines().count(), 1, "{err}");
    // MuJoCo's own words, with the line it points at.
    assert!(
        err.contains("synthetic_rejected.xml") && err.contains("size 0 must be positive"),
        "{err}"
    );
    assert!(err.contains("line 1"), "{err}");
}
