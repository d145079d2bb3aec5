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
