//! Model edits on synthetic fixtures (closed forms written here) and subject scaling of MM240-3D,
//! checked through libmujoco.

mod common;

use std::path::Path;

use musclebench::mjcf::{self, Document, EditLog, spatial};
use musclebench::models;
use musclebench::sim::Model;
use nalgebra::{Matrix3, Vector3};

/// A synthetic chain: `b` (rotated 90 degrees about z) hangs off `a`, `c` off `b`.
const SYNTHETIC_CHAIN: &str = r#"<mujoco model="synthetic_chain">
  <compiler angle="degree"/>
  <worldbody>
    <body name="a" pos="0 0 1">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="2" diaginertia="0.1 0.2 0.3"/>
      <body name="b" pos="1 0 0" euler="0 0 90">
        <joint name="hb" type="hinge" axis="0 0 1"/>
        <inertial pos="0.5 0 0" mass="1" diaginertia="0.01 0.02 0.03"/>
        <site name="tip" pos="1 0 0"/>
        <body name="c" pos="1 0 0">
          <joint name="hc" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
        </body>
      </body>
      <body name="side" pos="0 1 0">
        <joint name="hs" type="hinge" axis="1 0 0"/>
        <geom size="0.1" mass="1"/>
      </body>
    </body>
  </worldbody>
  <equality><joint name="couple" joint1="hs" joint2="hb" polycoef="0 0.5 0 0 0"/></equality>
</mujoco>"#;

fn synthetic(dir: &Path, xml: &str) -> Document {
    let path = dir.join("synthetic_chain.xml");
    std::fs::write(&path, xml).unwrap();
    Document::load(&path).unwrap()
}

fn world(m: &Model) -> musclebench::sim::Data {
    let mut d = m.make_data();
    d.set_kinematics(m.qpos0(), &vec![0.0; m.nv()]).unwrap();
    d
}

#[test]
fn fusing_a_rotated_child_gives_the_hand_computed_mass_properties() {
    let dir = tempfile::tempdir().unwrap();
    // Without the coupling, which would dangle once hb goes.
    let xml = SYNTHETIC_CHAIN.replace(
        r#"<joint name="couple" joint1="hs" joint2="hb" polycoef="0 0.5 0 0 0"/>"#,
        "",
    );
    let mut doc = synthetic(dir.path(), &xml);
    let mut log = EditLog::default();
    mjcf::fuse(
        &mut doc,
        &["a".into(), "b".into()],
        Some("ab"),
        false,
        &mut log,
    )
    .unwrap();
    let m = doc.compile().unwrap();
    let ab = m.body_id("ab").unwrap();
    let f = m.body_frame(ab);
    // b's centre (0.5, 0, 0) in its frame is (1, 0.5, 0) in a's; its inertia turns to
    // diag(0.02, 0.01, 0.03). Combined: mass 3, centre (1/3, 1/6, 0), and about that centre
    // Ixx = .12 + 1/6, Iyy = .21 + 2/3, Izz = .33 + 5/6, Ixy = -1/3.
    assert!((f.mass - 3.0).abs() < 1e-12);
    assert!((Vector3::from(f.ipos) - Vector3::new(1.0 / 3.0, 1.0 / 6.0, 0.0)).norm() < 1e-12);
    let got = spatial::MassProperties::of_body(
        f.mass,
        f.ipos,
        f.iquat,
        f.inertia,
        &spatial::Pose::identity(),
    )
    .inertia;
    let want = Matrix3::new(
        0.12 + 1.0 / 6.0,
        -1.0 / 3.0,
        0.0,
        -1.0 / 3.0,
        0.21 + 2.0 / 3.0,
        0.0,
        0.0,
        0.0,
        0.33 + 5.0 / 6.0,
    );
    assert!((got - want).norm() < 1e-10, "{got} vs {want}");
    // The site and the child body keep their world poses; b's joint is gone, c's stays.
    let d = world(&m);
    let tip = d.site_pos(m.site_id("tip").unwrap());
    assert!(
        (Vector3::from(tip) - Vector3::new(1.0, 1.0, 1.0)).norm() < 1e-12,
        "{tip:?}"
    );
    let c = m.body_id("c").unwrap();
    assert!((Vector3::from(d.body_pos(c)) - Vector3::new(1.0, 1.0, 1.0)).norm() < 1e-12);
    let turn = spatial::quat(d.body_quat(c)) * Vector3::x();
    assert!((turn - Vector3::y()).norm() < 1e-12);
    assert!(m.index().joint("hb").is_none() && m.index().joint("hc").is_some());
}

#[test]
fn fuse_refuses_non_chains_and_dangling_couplings() {
    let dir = tempfile::tempdir().unwrap();
    let mut doc = synthetic(dir.path(), SYNTHETIC_CHAIN);
    let mut log = EditLog::default();
    let e = mjcf::fuse(&mut doc, &["a".into(), "c".into()], None, false, &mut log)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`c` is a child of `b`, not of `a`"), "{e}");
    let e = mjcf::fuse(&mut doc, &["a".into(), "b".into()], None, false, &mut log)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`hb` drives `hs`"), "{e}");
    let e = mjcf::fuse(
        &mut doc,
        &["a".into(), "nobody".into()],
        None,
        false,
        &mut log,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("no body named or matching `nobody`"), "{e}");
}

#[test]
fn removing_a_body_removes_what_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let xml = SYNTHETIC_CHAIN.replace(
        "</mujoco>",
        r#"<tendon><spatial name="t"><site site="tip"/><site site="s2"/></spatial></tendon>
           <actuator><muscle name="m" tendon="t" lengthrange="0.5 1.5"/><motor name="keep" joint="hs"/></actuator>
           <sensor><jointpos name="hc_pos" joint="hc"/></sensor></mujoco>"#,
    ).replace(r#"<geom size="0.1" mass="1"/>"#, r#"<geom size="0.1" mass="1"/><site name="s2"/>"#);
    let mut doc = synthetic(dir.path(), &xml);
    let mut log = EditLog::default();
    mjcf::remove_bodies(&mut doc, &["b".into()], &mut log).unwrap();
    // b's subtree (c), the tendon through `tip`, its muscle, the sensor on hc and the coupling
    // of hs to hb all go; the motor on hs stays.
    let m = doc.compile().unwrap();
    assert!(m.index().body("c").is_none() && m.index().tendon("t").is_none());
    assert!(m.index().actuator("m").is_none() && m.index().actuator("keep").is_some());
    assert_eq!(m.equalities().len(), 0);
    assert_eq!(m.nbody(), 3); // world, a, side
}

fn mm240_3d() -> Model {
    Model::from_file(models::resolve("mm240-3d").unwrap()).unwrap()
}

fn scaled(factors: &Path, mass: Option<f64>) -> Model {
    let mut doc = Document::load(&models::resolve("mm240-3d").unwrap()).unwrap();
    let f = mjcf::read_factors(factors).unwrap();
    mjcf::scale(&mut doc, &f, mass, &mut EditLog::default()).unwrap();
    doc.compile().unwrap()
}

fn distance(m: &Model, a: &str, b: &str) -> f64 {
    let d = world(m);
    let (pa, pb) = (
        d.body_pos(m.body_id(a).unwrap()),
        d.body_pos(m.body_id(b).unwrap()),
    );
    (Vector3::from(pa) - Vector3::from(pb)).norm()
}

/// MuJoCo's normalised muscle length at the current pose: range0 + (L - lr0) / L0.
fn normalised_lengths(m: &Model) -> Vec<f64> {
    let d = world(m);
    m.index()
        .muscles()
        .iter()
        .map(|&a| {
            let p = m.muscle_params(a).unwrap();
            let (r0, r1) = (p.gainprm[0], p.gainprm[1]);
            let l0 = (p.lengthrange[1] - p.lengthrange[0]) / (r1 - r0);
            r0 + (d.mtu_lengths()[m.index().actuators[a].output] - p.lengthrange[0]) / l0
        })
        .collect()
}

#[test]
fn uniform_scaling_by_1_1_scales_lengths_and_keeps_normalised_fiber_length() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("synthetic_uniform.toml");
    std::fs::write(&toml, "default = 1.1\n").unwrap();
    let (m0, m1) = (mm240_3d(), scaled(&toml, None));
    for (a, b) in [
        ("femur_r", "tibia_r"),
        ("tibia_l", "talus_l"),
        ("pelvis", "femur_l"),
        ("calcn_r", "toes_r"),
    ] {
        let ratio = distance(&m1, a, b) / distance(&m0, a, b);
        assert!((ratio - 1.1).abs() < 1e-9, "{a}-{b}: {ratio}");
    }
    let (d0, d1) = (world(&m0), world(&m1));
    for (t, info) in m0.index().tendons.iter().enumerate() {
        let ratio = d1.tendon_lengths()[t] / d0.tendon_lengths()[t];
        assert!((ratio - 1.1).abs() < 1e-9, "tendon {}: {ratio}", info.name);
    }
    for (a, (n0, n1)) in normalised_lengths(&m0)
        .iter()
        .zip(normalised_lengths(&m1))
        .enumerate()
    {
        assert!((n0 - n1).abs() < 1e-9, "muscle {a}: {n0} vs {n1}");
    }
    // Masses scale with volume: 1.1^3.
    assert!((m1.total_mass() / m0.total_mass() - 1.331).abs() < 1e-9);
    let to_80 = scaled(&toml, Some(80.0));
    assert!((to_80.total_mass() - 80.0).abs() < 1e-9);
}

#[test]
fn opensim_scale_set_scales_only_the_named_segments() {
    let dir = tempfile::tempdir().unwrap();
    let xml = dir.path().join("synthetic_scaleSet_applied.xml");
    std::fs::write(
        &xml,
        r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ScaleSet name="subject01_scaleSet_applied">
    <objects>
      <Scale name="femur_r"><scales> 1.2 1.2 1.2</scales><segment>femur_r</segment><apply>true</apply></Scale>
      <Scale name="tibia_r"><scales> 2 2 2</scales><segment>tibia_r</segment><apply>false</apply></Scale>
    </objects>
  </ScaleSet>
</OpenSimDocument>"#,
    )
    .unwrap();
    let (m0, m1) = (mm240_3d(), scaled(&xml, None));
    assert!(
        (distance(&m1, "femur_r", "tibia_r") / distance(&m0, "femur_r", "tibia_r") - 1.2).abs()
            < 1e-9
    );
    assert!(
        (distance(&m1, "tibia_r", "talus_r") / distance(&m0, "tibia_r", "talus_r") - 1.0).abs()
            < 1e-12
    );
    assert!(
        (distance(&m1, "femur_l", "tibia_l") / distance(&m0, "femur_l", "tibia_l") - 1.0).abs()
            < 1e-12
    );
    // Femur mass x 1.2^3; nothing else changes.
    let mass = |m: &Model, b: &str| m.body_frame(m.body_id(b).unwrap()).mass;
    assert!((mass(&m1, "femur_r") / mass(&m0, "femur_r") - 1.728).abs() < 1e-9);
    assert!((mass(&m1, "tibia_r") - mass(&m0, "tibia_r")).abs() < 1e-12);
}

/// Runs the `mjcf` binary, which must fail; returns its stderr.
fn mjcf_fails(args: &[&std::ffi::OsStr]) -> String {
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_mjcf"))
        .args(args)
        .output()
        .unwrap();
    assert!(!run.status.success(), "mjcf {args:?} succeeded");
    String::from_utf8_lossy(&run.stderr).into_owned()
}

#[test]
fn a_scale_file_for_a_missing_body_is_refused_by_the_cli_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("synthetic_arm.toml");
    std::fs::write(&toml, "[bodies]\nhumerus_r = 1.1\n").unwrap();
    let out = dir.path().join("scaled.xml");
    let err = mjcf_fails(&[
        "scale".as_ref(),
        "mm240-3d".as_ref(),
        "--factors".as_ref(),
        toml.as_ref(),
        "--out".as_ref(),
        out.as_ref(),
    ]);
    assert!(
        err.contains("synthetic_arm.toml") && err.contains("`humerus_r`"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!out.exists());
}

#[test]
fn a_recipe_naming_a_missing_body_fails_with_its_name_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = dir.path().join("synthetic_recipe.toml");
    std::fs::write(
        &recipe,
        "name = \"bad\"\ndescription = \"test\"\nsource = \"myofullbody\"\n[[step]]\nop = \"remove_bodies\"\nbodies = [\"no_such_body\"]\n",
    )
    .unwrap();
    let out = dir.path().join("bad.xml");
    let err = mjcf_fails(&[
        "build".as_ref(),
        recipe.as_ref(),
        "--out".as_ref(),
        out.as_ref(),
    ]);
    assert!(
        err.contains("step 1") && err.contains("`no_such_body`"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn an_opensim_scaletool_scaleset_scales_mm240_with_one_note_for_what_it_skips() {
    // OpenSim 4.6's ScaleTool output for Rajagopal2016 (benches/peers/opensim_scaleset.py):
    // the ground, `*_offset` frames (some twice) and the arms, none of which MM240 has.
    let path = common::opensim_reference("rajagopal2016_scaleset.xml");
    let f = mjcf::read_factors(&path).unwrap();
    let mut doc = Document::load(&models::resolve("mm240-3d").unwrap()).unwrap();
    let mut log = EditLog::default();
    mjcf::scale(&mut doc, &f, None, &mut log).unwrap();
    let notes: Vec<&String> = log.lines.iter().filter(|l| l.contains("skipped")).collect();
    assert_eq!(
        notes.len(),
        1,
        "one note for every skipped segment: {:?}",
        log.lines
    );
    let note = notes[0];
    for skipped in [
        "ground (the ground)",
        "calcn_l_offset (an offset frame)",
        "humerus_r (a body",
    ] {
        assert!(note.contains(skipped), "{note}");
    }
    assert!(
        !note.contains("femur_r,") && !note.contains("femur_r ("),
        "{note}"
    );
    // The factors the file gives the legs: femur 1.1 along y, tibia 1.07, the file's own.
    let m1 = doc.compile().unwrap();
    let m0 = mm240_3d();
    let ratio = |a: &str, b: &str| distance(&m1, a, b) / distance(&m0, a, b);
    let (femur, tibia) = (ratio("femur_r", "tibia_r"), ratio("tibia_r", "talus_r"));
    assert!(femur > 1.04 && femur < 1.1 + 1e-9, "femur {femur}");
    assert!(tibia > 1.03 && tibia < 1.07 + 1e-9, "tibia {tibia}");
}

#[test]
fn a_scale_factor_no_subject_has_is_refused_with_its_segment() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("synthetic_absurd.toml");
    std::fs::write(&toml, "[bodies]\nfemur_r = [1.0, 40.0, 1.0]\n").unwrap();
    let e = mjcf::read_factors(&toml).unwrap_err().to_string();
    assert!(
        e.contains("synthetic_absurd.toml") && e.contains("femur_r") && e.contains("40"),
        "{e}"
    );
}
