//! Kinematics of OpenSim models converted to MJCF that the path validation does not see
//! directly: moving points through their degree-8 composites and helper joints, and chains of
//! joint couplings in the map the solvers use. Checked against the converter's own OpenSim
//! kinematics (which tests/osim_convert.rs checks against libmujoco and OpenSim 4.6) and finite
//! differences of libmujoco's lengths.

mod common;
use common::shared_data as shared;

use musclebench::mjcf::from_osim;

/// A moving point rides on slides whose values are the OpenSim functions' degree-8 composites:
/// a quartic of the knee angle plus two twins driven through helper joints. Placed by libmujoco
/// at 41 knee angles, the point is where OpenSim's splines put it (the converter's spline, which
/// matches OpenSim 4.6 to 1e-12, and its own forward kinematics) within the reported fit errors
/// of the point and of the knee.
#[test]
fn moving_points_follow_their_splines_through_helper_joints() {
    use opensim_convert::convert::{frame, kinematics};
    let c = from_osim::from_osim(&shared(
        "opensim-models/Gait10dof18musc/gait10dof18musc.osim",
    ))
    .unwrap();
    let m = &c.model;
    let helpers = ["knee_angle_r_helper_lo", "knee_angle_r_helper_hi"];
    assert!(helpers.iter().all(|h| m.index().joint(h).is_some()));
    let fit_error = |joint: &str| {
        c.conversion
            .fits
            .iter()
            .find(|f| f.joint == joint)
            .map(|f| f.max_error)
            .unwrap()
    };
    // The point's fits, and the tibia's (the knee's translations).
    let bound = fit_error("vasti_r-vas_int_r-P4_x").hypot(fit_error("vasti_r-vas_int_r-P4_y"))
        + fit_error("knee_r_translation1").hypot(fit_error("knee_r_translation2"))
        + 1e-9;
    let point = c
        .osim
        .muscles
        .iter()
        .find(|p| p.muscle.name == "vasti_r")
        .unwrap()
        .points[3]
        .clone();
    assert_eq!(point.name, "vas_int_r-P4");
    let site = m.index().site("vasti_r-vas_int_r-P4").unwrap();
    let knee = &m.index().joints[m.index().joint("knee_angle_r").unwrap()];
    let up = frame::axis_angle([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2);
    let mut d = m.make_data();
    let mut worst: f64 = 0.0;
    for i in 0..=40 {
        let v = -2.0944 + (0.174533 + 2.0944) * i as f64 / 40.0;
        let mut q = m.qpos0().to_vec();
        for (name, x) in &c.conversion.default_qpos {
            q[m.index().joints[m.index().joint(name).unwrap()].qpos_adr] = *x;
        }
        q[knee.qpos_adr] = v;
        m.apply_couplings(&mut q);
        d.set_pose(&q).unwrap();
        let coords = kinematics::coordinates_with(&c.osim, "knee_angle_r", v);
        let tibia = kinematics::body_poses(&c.osim, &coords)["tibia_r"];
        let want = frame::mat_vec(
            &up,
            tibia.apply(kinematics::point_location(&point, &coords)),
        );
        let got = d.site_pos(site);
        let e = (0..3)
            .map(|k| (got[k] - want[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(e);
    }
    assert!(worst <= bound, "{worst} m against a fit error of {bound} m");
    // The quartic alone misses by 0.88 mm; the composite is what brings it under 0.3 mm.
    assert!(worst < 3e-4, "{worst}");
}

/// Rajagopal2016's patella follows `knee_angle_r_beta`, which follows `knee_angle_r`: the
/// map from independent velocities must carry the chain, or the quadriceps' knee moment arms
/// in the solvers lose the patella's motion (they were 1-8 mm off before chains were followed).
#[test]
fn coupling_map_follows_chained_couplings() {
    let c = from_osim::from_osim(&shared("opensim-models/Rajagopal/Rajagopal2016.osim"))
        .expect("converts");
    let m = &c.model;
    let joints = &m.index().joints;
    let couplings = m.joint_couplings();
    let driver_of = |j: usize| couplings.iter().find(|k| k.dependent == j)?.driver;
    let patella = m
        .index()
        .joint("patellofemoral_r_translation1")
        .expect("joint");
    let beta = driver_of(patella).expect("coupled");
    assert_eq!(joints[beta].name, "knee_angle_r_beta");
    assert_eq!(
        joints[driver_of(beta).expect("coupled")].name,
        "knee_angle_r"
    );

    let mut q = m.qpos0().to_vec();
    for (name, v) in [
        ("knee_angle_r", 0.8),
        ("hip_flexion_r", 0.3),
        ("knee_angle_l", 1.2),
    ] {
        q[joints[m.index().joint(name).expect("joint")].qpos_adr] = v;
    }
    m.apply_couplings(&mut q);
    let (independent, t) = m.coupling_map(&q);
    let (mut d, qvel) = (m.make_data(), vec![0.0; m.nv()]);
    d.set_kinematics(&q, &qvel).expect("pose");
    let mut jt = nalgebra::DMatrix::zeros(0, 0);
    d.length_jacobian_times(&t, &mut jt);
    let h = 1e-6;
    for (col, &dof) in independent.iter().enumerate() {
        // A converted model has hinges and slides only: one qpos per DoF.
        let j = joints.iter().find(|j| j.dof_adr == dof).expect("a joint");
        let mut lengths = |dq: f64| {
            let mut p = q.clone();
            p[j.qpos_adr] += dq;
            m.apply_couplings(&mut p);
            d.set_kinematics(&p, &qvel).expect("pose");
            d.mtu_lengths().to_vec()
        };
        let (plus, minus) = (lengths(h), lengths(-h));
        for a in 0..m.nu() {
            let fd = (plus[a] - minus[a]) / (2.0 * h);
            assert!(
                (jt[(a, col)] - fd).abs() < 1e-6,
                "actuator {a}, {}: T-mapped {} vs finite differences {fd}",
                j.name,
                jt[(a, col)]
            );
        }
    }
}
