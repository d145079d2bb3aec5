//! MuJoCo's default warning handler appends to MUJOCO_LOG.TXT in the working directory; the
//! wrapper's handler must print instead. Its own test binary, since it changes the working
//! directory.

use musclebench::sim::Model;

#[test]
fn an_unstable_step_warns_without_writing_mujoco_log_txt() {
    let dir = tempfile::tempdir().unwrap();
    std::env::set_current_dir(dir.path()).unwrap();
    let xml = r#"<mujoco><worldbody><body><joint name="x" type="slide" axis="1 0 0"/>
        <geom size="0.1" mass="1"/></body></worldbody></mujoco>"#;
    let model = Model::from_xml_str(xml, "synthetic_slider").unwrap();
    let mut d = model.make_data();
    d.set_kinematics(&[0.0], &[0.0]).unwrap();
    // A force whose acceleration MuJoCo calls huge: it warns and resets the state.
    d.set_qfrc_applied(&[1e300]).unwrap();
    d.step();
    assert_eq!(
        d.instability_resets(),
        1,
        "MuJoCo should have reset the unstable state"
    );
    assert!(!dir.path().join("MUJOCO_LOG.TXT").exists());
}

/// Three hinges x, y, z on one massive body and a tendon from the world to a site on it: at
/// 90 deg about y the x and z axes line up (gimbal lock) and the mass matrix is singular.
/// A length sweep needs positions only; `set_positions` must not factor the mass matrix there,
/// and must give the same tendon length as the full position stage.
#[test]
fn a_gimbal_locked_pose_gives_lengths_without_a_singular_inertia_warning() {
    let xml = r#"<mujoco><worldbody><site name="a" pos="0 0 1"/>
        <body name="b"><joint name="rx" axis="1 0 0"/><joint name="ry" axis="0 1 0"/>
        <joint name="rz" axis="0 0 1"/><geom type="box" size=".1 .2 .3" mass="1"/>
        <site name="s" pos="0.2 0.1 0"/></body></worldbody>
        <tendon><spatial name="t"><site site="a"/><site site="s"/></spatial></tendon></mujoco>"#;
    let model = Model::from_xml_str(xml, "synthetic_gimbal").unwrap();
    let q = [0.3, std::f64::consts::FRAC_PI_2, -0.2];
    let mut d = model.make_data();
    d.set_positions(&q).unwrap();
    assert_eq!(d.singular_inertia_warnings(), 0);
    let length = d.tendon_lengths()[0];
    // Closed form: the site's position after Rx(0.3) Ry(90 deg) Rz(-0.2), from (0, 0, 1).
    let (cx, sx) = (0.3f64.cos(), 0.3f64.sin());
    let (cz, sz) = ((-0.2f64).cos(), (-0.2f64).sin());
    let p = [0.2 * cz - 0.1 * sz, 0.2 * sz + 0.1 * cz, 0.0]; // Rz
    let p = [p[2], p[1], -p[0]]; // Ry(90 deg)
    let p = [p[0], cx * p[1] - sx * p[2], sx * p[1] + cx * p[2]]; // Rx
    let want = (p[0].powi(2) + p[1].powi(2) + (p[2] - 1.0).powi(2)).sqrt();
    assert!((length - want).abs() < 1e-12, "{length} vs {want}");
    let mut full = model.make_data();
    full.set_kinematics(&q, &[0.0; 3]).unwrap();
    assert!(
        full.singular_inertia_warnings() > 0,
        "the pose should be singular"
    );
    assert_eq!(full.tendon_lengths()[0], length);
}
