//! MM240-3D and MM240-2D built from MyoFullBody by their recipes, checked through libmujoco
//! against the source model itself.

use std::collections::BTreeSet;

use musclebench::mjcf::{self, spatial};
use musclebench::models;
use musclebench::sim::Model;
use nalgebra::Vector3;

fn source() -> Model {
    Model::from_file(models::myofullbody().unwrap()).unwrap()
}

fn built(name: &str) -> Model {
    Model::from_file(models::resolve(name).unwrap()).unwrap()
}

/// Bodies of the subtree rooted at `root` (by the compiled parent ids).
fn subtree(m: &Model, root: usize) -> BTreeSet<usize> {
    let mut out = BTreeSet::from([root]);
    for b in 0..m.nbody() {
        let mut x = b;
        while x != 0 {
            if out.contains(&x) {
                out.insert(b);
                break;
            }
            x = m.body_frame(x).parent;
        }
    }
    out
}

fn muscle_names(m: &Model) -> BTreeSet<String> {
    m.index()
        .muscles()
        .iter()
        .map(|&a| m.index().actuators[a].name.clone())
        .collect()
}

fn site_positions(m: &Model) -> Vec<(String, [f64; 3])> {
    let mut d = m.make_data();
    d.set_kinematics(m.qpos0(), &vec![0.0; m.nv()]).unwrap();
    m.index()
        .sites
        .iter()
        .enumerate()
        .map(|(s, info)| (info.name.clone(), d.site_pos(s)))
        .collect()
}

#[test]
fn mm240_3d_is_myofullbody_without_arms_or_multifidus() {
    let (src, m) = (source(), built("mm240-3d"));
    let arms = subtree(&src, src.body_id("bimanual_attachment").unwrap());
    // Expected muscles, derived from the source: those whose path touches no arm body, minus MF.
    let expected: BTreeSet<String> = src
        .index()
        .muscles()
        .iter()
        .map(|&a| &src.index().actuators[a])
        .filter(|a| {
            !src.tendon_path_bodies(a.tendon.unwrap())
                .iter()
                .any(|b| arms.contains(b))
        })
        .map(|a| a.name.clone())
        .filter(|n| !n.starts_with("MF_"))
        .collect();
    assert_eq!(expected.len(), 240);
    assert_eq!(muscle_names(&m), expected);
    let info = mjcf::info(&m);
    assert_eq!((info.muscles, info.independent_dofs), (240, 23));
    // 6 root + 3 lumbar + 7 per leg, the rest coupled.
    for j in [
        "root",
        "flex_extension",
        "lat_bending",
        "axial_rotation",
        "hip_flexion_r",
        "hip_adduction_l",
        "hip_rotation_r",
        "knee_angle_l",
        "ankle_angle_r",
        "subtalar_angle_l",
        "mtp_angle_r",
    ] {
        assert!(m.index().joint(j).is_some(), "{j}");
    }
    for b in &arms {
        let name = &src.index().bodies[*b].name;
        assert!(m.index().body(name).is_none(), "arm body {name} left");
    }
    // Mass: the source's minus the arms' subtree.
    let arm_mass: f64 = arms.iter().map(|&b| src.body_frame(b).mass).sum();
    let want = src.total_mass() - arm_mass;
    assert!(
        (m.total_mass() - want).abs() < 1e-9 * want,
        "{} vs {want}",
        m.total_mass()
    );
    // Mimic sites where their bodies exist (none of the arm ones).
    for s in [
        "pelvis_mimic",
        "upper_body_mimic",
        "head_mimic",
        "left_hip_mimic",
        "right_knee_mimic",
        "left_ankle_mimic",
        "right_toes_mimic",
    ] {
        assert!(m.index().site(s).is_some(), "{s}");
    }
    assert!(m.index().site("left_hand_mimic").is_none());
}

#[test]
fn fusion_keeps_every_site_and_the_body_mass_distribution_in_place() {
    let (src, m) = (source(), built("mm240-3d"));
    let before: std::collections::HashMap<String, [f64; 3]> =
        site_positions(&src).into_iter().collect();
    let mut compared = 0;
    for (name, p) in site_positions(&m) {
        if let Some(q) = before.get(&name) {
            let d = (Vector3::from(p) - Vector3::from(*q)).norm();
            assert!(d < 1e-9, "site {name} moved by {d} m");
            compared += 1;
        }
    }
    assert!(compared > 900, "{compared}");

    // Whole-body centre of mass and inertia about it, without the arms: sum over bodies of
    // R I R^T + m (|d|^2 E - d d^T) (closed form), from each model's own compiled inertials.
    let arms = subtree(&src, src.body_id("bimanual_attachment").unwrap());
    let whole = |model: &Model, skip: &BTreeSet<usize>| {
        let mut d = model.make_data();
        d.set_kinematics(model.qpos0(), &vec![0.0; model.nv()])
            .unwrap();
        let parts: Vec<spatial::MassProperties> = (1..model.nbody())
            .filter(|b| !skip.contains(b))
            .map(|b| {
                let f = model.body_frame(b);
                let pose = spatial::Pose::new(d.body_pos(b), d.body_quat(b));
                spatial::MassProperties::of_body(f.mass, f.ipos, f.iquat, f.inertia, &pose)
            })
            .collect();
        spatial::MassProperties::combine(&parts)
    };
    let (a, b) = (whole(&src, &arms), whole(&m, &BTreeSet::new()));
    assert!((a.mass - b.mass).abs() < 1e-9);
    assert!((a.com - b.com).norm() < 1e-9, "{} vs {}", a.com, b.com);
    let rel = (a.inertia - b.inertia).norm() / a.inertia.norm();
    assert!(
        rel < 1e-9,
        "inertia about the centre of mass differs by {rel}"
    );
}

#[test]
fn leg_muscles_keep_their_length_ranges_and_the_torso_carries_the_lumbar_motion() {
    let (src, m) = (source(), built("mm240-3d"));
    for side in ["r", "l"] {
        for base in [
            "glmax1", "recfem", "vaslat", "bflh", "gasmed", "soleus", "tibant", "addlong", "psoas",
        ] {
            let n = format!("{base}_{side}");
            let lr = |model: &Model| {
                model
                    .muscle_params(model.actuator_id(&n).unwrap())
                    .unwrap()
                    .lengthrange
            };
            assert_eq!(lr(&src), lr(&m), "{n}");
        }
    }
    // flex_extension drove 4 vertebral joints with ratios 0.185 + 0.204 + 0.231 + 0.255.
    let range = |model: &Model, j: &str| {
        model.index().joints[model.joint_id(j).unwrap()]
            .range
            .unwrap()
    };
    let (r0, r1) = (range(&src, "flex_extension"), range(&m, "flex_extension"));
    let w = 1.0 + 0.185 + 0.204 + 0.231 + 0.255;
    assert!((r1[0] - w * r0[0]).abs() < 1e-12 && (r1[1] - w * r0[1]).abs() < 1e-12);
}

#[test]
fn mm240_2d_is_planar_with_10_dof_and_the_same_muscles() {
    let (m3, m) = (built("mm240-3d"), built("mm240-2d"));
    let info = mjcf::info(&m);
    assert_eq!((info.muscles, info.independent_dofs), (240, 10));
    assert_eq!(muscle_names(&m), muscle_names(&m3));
    for a in m.index().muscles() {
        let name = &m.index().actuators[a].name;
        let lr3 = m3
            .muscle_params(m3.actuator_id(name).unwrap())
            .unwrap()
            .lengthrange;
        assert_eq!(m.muscle_params(a).unwrap().lengthrange, lr3, "{name}");
    }
    for j in [
        "root",
        "hip_adduction_r",
        "hip_rotation_l",
        "subtalar_angle_r",
        "mtp_angle_l",
        "lat_bending",
        "axial_rotation",
    ] {
        assert!(m.index().joint(j).is_none(), "{j} left");
    }
    assert!((m.total_mass() - m3.total_mass()).abs() < 1e-12);

    // Random excitation: no body leaves its sagittal plane (world x is lateral) or turns about
    // any axis but the lateral one.
    let bodies: Vec<usize> = (1..m.nbody()).collect();
    let names = &m.index().bodies;
    let mut d = m.make_data();
    d.set_kinematics(m.qpos0(), &vec![0.0; m.nv()]).unwrap();
    let start: Vec<_> = bodies
        .iter()
        .map(|&b| (d.body_pos(b), spatial::quat(d.body_quat(b))))
        .collect();
    let pelvis = m.body_id("pelvis").unwrap();
    let x0 = d.body_pos(pelvis);
    let mut seed: u64 = 12345;
    let mut moved = 0.0_f64;
    for _ in 0..1000 {
        let ctrl: Vec<f64> = (0..m.nu())
            .map(|_| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect();
        d.set_ctrl(&ctrl).unwrap();
        d.step();
        for (&b, (p0, q0)) in bodies.iter().zip(&start) {
            let (x, q) = (d.body_pos(b), spatial::quat(d.body_quat(b)));
            assert!(
                (x[0] - p0[0]).abs() < 1e-9,
                "body {} left its plane by {:.2e} m",
                names[b].name,
                x[0] - p0[0]
            );
            let turn = q * q0.inverse();
            assert!(
                (turn * Vector3::x() - Vector3::x()).norm() < 1e-9,
                "body {} turned out of plane",
                names[b].name
            );
        }
        let x = d.body_pos(pelvis);
        moved = moved.max((Vector3::from(x) - Vector3::from(x0)).norm());
    }
    assert!(
        moved > 1e-3,
        "the excitation should move the model ({moved} m)"
    );
}
