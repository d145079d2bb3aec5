//! Readers of OpenSim (.osim) and HyFyDy (.hfd) muscles on the real models in ../shared/data,
//! and the Millard parameters assembled for MyoFullBody from them.

// The literals are copied as OpenSim wrote them, digits and all.
#![allow(clippy::excessive_precision)]

use std::path::{Path, PathBuf};

use musclebench::io::hfd;
use musclebench::muscle::millard::Millard;
use musclebench::muscle::sources::{self, LengthSource, MuscleMap, Source};
use musclebench::{models, sim::Model};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data")
}

#[test]
fn reads_rajagopal_muscles_with_their_curve_parameters() {
    let ms =
        opensim_convert::read_muscles(data().join("opensim-models/Rajagopal/Rajagopal2016.osim"))
            .unwrap();
    // 81 Millard elements in the file, one of them the <defaults> template.
    assert_eq!(ms.len(), 80);
    let sol = ms.iter().find(|m| m.name == "soleus_r").unwrap();
    // As written in the file (lines 8686-8696).
    assert_eq!(sol.kind, "Millard2012EquilibriumMuscle");
    assert_eq!(sol.max_isometric_force, 6194.8426229508204);
    assert_eq!(sol.optimal_fiber_length, 0.043999999999999997);
    assert_eq!(sol.tendon_slack_length, 0.27675587237597599);
    assert_eq!(sol.pennation_angle_at_optimal, 0.38142888000000003);
    assert_eq!(sol.properties["fiber_damping"], 0.10000000000000001);
    assert_eq!(sol.line, 8653);
    let fdl = ms.iter().find(|m| m.name == "fdl_r").unwrap();
    assert_eq!(
        fdl.curves["ActiveForceLengthCurve"]["min_norm_active_fiber_length"],
        0.25
    );
    assert_eq!(
        fdl.curves["ForceVelocityCurve"]["eccentric_slope_near_vmax"],
        0.14999999999999999
    );
}

#[test]
fn reads_opensim3_and_scone_osim_files() {
    let g = opensim_convert::read_muscles(
        data().join("opensim-models/Gait10dof18musc/gait10dof18musc.osim"),
    )
    .unwrap();
    assert_eq!(g.len(), 18);
    assert!(g.iter().any(|m| m.name == "vasti_r"));
    // H0918v3.osim has element names like `HuntCrossleyForce::ContactParametersSet`.
    let h = opensim_convert::read_muscles(data().join("scone/H0918v3.osim")).unwrap();
    assert_eq!(h.len(), 18);
    let sol = h.iter().find(|m| m.name == "soleus_r").unwrap();
    assert_eq!(
        (
            sol.max_isometric_force,
            sol.tendon_slack_length,
            sol.pennation_angle_at_optimal
        ),
        (3549.0, 0.248, 0.4939)
    );
}

#[test]
fn reads_h2190_muscles() {
    let ms = hfd::read_muscles(data().join("scone/H2190v2k.hfd")).unwrap();
    assert_eq!(ms.len(), 90);
    let sol = ms.iter().find(|m| m.name == "soleus_r").unwrap();
    assert_eq!(
        (
            sol.max_isometric_force,
            sol.optimal_fiber_length,
            sol.tendon_slack_length,
            sol.pennation_angle
        ),
        (3549.0, 0.044, 0.248, 0.4939)
    );
    assert_eq!(sol.line, 521);
}

#[test]
fn malformed_model_files_name_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let osim = dir.path().join("synthetic_truncated.osim");
    std::fs::write(
        &osim,
        "<OpenSimDocument>\n<Model>\n<ForceSet>\n<objects>\n<Thelen2003Muscle name=\"m\">\n",
    )
    .unwrap();
    let e = opensim_convert::read_muscles(&osim)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("{}:", osim.display())) && e.contains("Thelen2003Muscle"),
        "{e}"
    );
    let osim2 = dir.path().join("synthetic_no_force.osim");
    std::fs::write(&osim2, "<Model>\n<ForceSet><objects>\n<Thelen2003Muscle name=\"vas\">\n<optimal_fiber_length>0.1</optimal_fiber_length>\n</Thelen2003Muscle></objects></ForceSet></Model>\n").unwrap();
    let e = opensim_convert::read_muscles(&osim2)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(":3: muscle `vas`: no numeric <max_isometric_force>"),
        "{e}"
    );
    let h = dir.path().join("synthetic.hfd");
    std::fs::write(
        &h,
        "model {\n point_path_muscle {\n  name = m\n  max_isometric_force = \n }\n",
    )
    .unwrap();
    let e = hfd::read_muscles(&h).unwrap_err().to_string();
    assert!(
        e.contains("synthetic.hfd:4") || e.contains("synthetic.hfd:5"),
        "{e}"
    );
}

#[test]
fn group_map_reaches_h2190_names_for_both_sides() {
    let map = MuscleMap::builtin().unwrap();
    assert_eq!(map.h2190("glmed2_l").as_deref(), Some("glut_med2_l"));
    assert_eq!(map.h2190("IO3_r").as_deref(), Some("int_obl_r"));
    assert_eq!(
        map.h2190("QL_post_I.2-L3_l").as_deref(),
        Some("quad_lumb_l")
    );
    assert_eq!(map.h2190("addmagIsch_r").as_deref(), Some("add_mag1_r"));
    // Multifidus is not in H2190 (the map says so), and hands are not in it at all.
    assert_eq!(map.h2190("MF_m1s_r"), None);
    assert_eq!(map.h2190("FDS5"), None);
}

#[test]
fn myofullbody_parameters_with_their_sources() {
    let model = Model::from_file(models::myofullbody().unwrap()).unwrap();
    let osim = opensim_convert::read_muscles(sources::default_osim()).unwrap();
    let hfd = hfd::read_muscles(sources::default_hfd()).unwrap();
    let map = MuscleMap::builtin().unwrap();
    let rows = sources::millard_params(&model, &osim, &hfd, &map, LengthSource::Mjcf);
    assert_eq!(rows.len(), 416);
    let get = |n: &str| rows.iter().find(|r| r.params.name == n).unwrap();
    // MyoSuite's lengthrange normalisation reproduces Rajagopal's soleus (OpenSim file values).
    let sol = get("soleus_r");
    assert_eq!((sol.lengths, sol.pennation), (Source::Mjcf, Source::Osim));
    assert!((sol.params.optimal_fiber_length - 0.044).abs() < 1e-5);
    assert!((sol.params.tendon_slack_length - 0.27675587237597599).abs() < 1e-5);
    assert_eq!(sol.params.pennation_angle_at_optimal, 0.38142888000000003);
    // A trunk fascicle takes its group's pennation from H2190.
    let io = get("IO1_r");
    assert_eq!(
        (io.pennation, io.matched_hfd.as_deref()),
        (Source::Hfd, Some("int_obl_r"))
    );
    // Every muscle yields a valid Millard muscle: a non-positive tendon slack length only
    // with a rigid tendon.
    for r in &rows {
        Millard::new(r.params.clone()).unwrap_or_else(|e| panic!("{e}"));
        assert!(r.params.tendon_slack_length > 0.0 || r.params.ignore_tendon_compliance);
    }
    // Where MuJoCo's normalisation has LT <= 0, its normalised length is kept exactly:
    // (l_MTU - LT) / L0 from MuJoCo's own lengthrange and range (RigidMuscle), for a rigid
    // tendon.
    let g = get("glmax3_r");
    assert_eq!(g.lengths, Source::MjcfRigid);
    assert!(g.params.ignore_tendon_compliance);
    let a = model.actuator_id("glmax3_r").unwrap();
    let rigid = musclebench::muscle::mujoco::RigidMuscle::new(model.muscle_params(a).unwrap());
    assert!(rigid.tendon_slack_length() <= 0.0);
    assert_eq!(g.params.optimal_fiber_length, rigid.optimal_fiber_length());
    assert_eq!(g.params.tendon_slack_length, rigid.tendon_slack_length());
    let m = Millard::new(g.params.clone()).unwrap();
    let mtu = rigid.tendon_slack_length() + 1.1 * rigid.optimal_fiber_length();
    let o = m.outputs(0.5, 0.0, mtu, 0.0).unwrap();
    // MuJoCo has no pennation: its fiber is the length along the tendon.
    let norm = o.fiber_length_along_tendon / g.params.optimal_fiber_length;
    assert!((norm - 1.1).abs() < 1e-9, "{o:?}");
}
