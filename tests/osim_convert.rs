//! OpenSim models converted to MJCF (`mjcf from-osim`), checked against OpenSim 4.6's own
//! numbers: SimmSpline values and, for H0918v3, gait10dof18musc and Rajagopal2016, musculotendon
//! lengths and moment arms over each free coordinate's range (tests/data/opensim-4.6, written
//! by opensim_convert/peer/opensim_paths.py and opensim_splines.py).

use std::path::{Path, PathBuf};

mod common;
use common::{opensim_reference as reference, shared_data as shared};

use musclebench::mjcf::from_osim::{self, Job, PathError, per_muscle};
use opensim_convert::convert::function::Spline;

fn validate(osim: &str, name: &str) -> (from_osim::Converted, Vec<PathError>) {
    let c = from_osim::from_osim(&shared(osim)).expect("converts");
    let e = from_osim::validate(&c, &reference(&format!("{name}_paths.csv"))).expect("validates");
    (c, e)
}

#[test]
fn simm_spline_matches_opensim() {
    let t = musclebench::io::csv::Table::read(reference("splines.csv")).unwrap();
    let (kx, ky) = (
        t.column_index("knots_x").unwrap(),
        t.column_index("knots_y").unwrap(),
    );
    let (x, want) = (t.numbers("x").unwrap(), t.numbers("value").unwrap());
    let parse = |s: &str| {
        s.split(' ')
            .map(|v| v.parse::<f64>().unwrap())
            .collect::<Vec<_>>()
    };
    for r in 0..t.rows.len() {
        let s = Spline::simm(parse(&t.rows[r][kx]), parse(&t.rows[r][ky]));
        let got = s.value(x[r]);
        assert!(
            (got - want[r]).abs() <= 1e-12 * want[r].abs().max(1e-3),
            "row {}: {got} vs OpenSim {}",
            r + 2,
            want[r]
        );
    }
}

#[test]
fn h0918v3_paths_are_exact() {
    // Planar, OpenSim 3 format, fixed path points, no wraps: nothing is approximated, so the
    // converted paths equal OpenSim's to round-off (moment arms to finite-difference error).
    let (c, errors) = validate("scone/H0918v3.osim", "H0918v3");
    assert_eq!(c.model.nu(), 18);
    assert_eq!(
        errors
            .iter()
            .map(|e| &e.muscle)
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        18
    );
    for e in &errors {
        assert!(e.length_max < 1e-12, "{e:?}");
        assert!(e.moment_arm_max < 1e-8, "{e:?}");
    }
    // Mass properties carried over: MuJoCo's total equals the sum of the .osim's bodies.
    let osim_mass: f64 = c.osim.bodies.iter().map(|b| b.mass).sum();
    assert!(
        (c.model.total_mass() - osim_mass).abs() < 1e-12,
        "{} vs {osim_mass}",
        c.model.total_mass()
    );
}

#[test]
fn gait10dof18musc_paths_match_opensim() {
    let (c, errors) = validate(
        "opensim-models/Gait10dof18musc/gait10dof18musc.osim",
        "gait10dof18musc",
    );
    let rows = per_muscle(&errors);
    assert_eq!(rows.len(), 18);
    // Within the issue's targets, 1 mm length and 2 mm moment arm RMS, over every
    // coordinate's whole range: fixed points; the quadriceps' moving points through the
    // degree-8 composites; the conditional points as one-sided via points, iliopsoas's
    // switching off with OpenSim's (next test).
    for (m, l, r) in &rows {
        assert!(*l < 1e-3 && *r < 2e-3, "{m}: {l} m, {r} m");
    }
    for side in ["r", "l"] {
        for name in ["iliopsoas", "gastroc", "rect_fem", "vasti"] {
            let note = c.conversion.notes.iter().find(|n| {
                n.contains("conditional point") && n.contains(&format!("of `{name}_{side}`"))
            });
            assert!(
                note.is_some_and(|n| n.contains("one-sided via point")),
                "{name}_{side}: {note:?}"
            );
        }
    }
    // The moving points' fits: x and y of each, degree 8 (their quartics miss by up to
    // 0.88 mm); z is a constant spline, no joint at all.
    let moving: Vec<_> = c
        .conversion
        .fits
        .iter()
        .filter(|f| f.joint.contains("P3") || f.joint.contains("P4"))
        .collect();
    assert_eq!(moving.len(), 8, "{moving:?}");
    assert!(
        moving
            .iter()
            .all(|f| f.slide && f.degree == 8 && f.max_error < 2e-4),
        "{moving:?}"
    );
}

/// Iliopsoas's conditional point at the pelvic brim is on for hip flexion in [-90, 45] deg.
/// OpenSim switches it off below -90 deg although the path would still bend over it there (its
/// length jumps by 19 mm). A via point whose side site stays on the pelvis keeps bending the
/// path: the sweep's samples at 96 and 108 deg of hip extension were 21 and 24 mm off. With the
/// side site on the femur, MuJoCo's side test changes sign at -90 deg too.
#[test]
fn iliopsoas_leaves_its_conditional_point_where_opensim_switches_it_off() {
    let path = reference("gait10dof18musc_paths.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut kept = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        let beyond = cells[0].starts_with("hip_flexion")
            && cells[1]
                .parse::<f64>()
                .is_ok_and(|v| v < -std::f64::consts::FRAC_PI_2);
        if i == 0 || (cells[2].starts_with("iliopsoas") && beyond) {
            kept.push(line);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let part = dir.path().join("iliopsoas_paths.csv");
    std::fs::write(&part, kept.join("\n")).unwrap();
    let c = from_osim::from_osim(&shared(
        "opensim-models/Gait10dof18musc/gait10dof18musc.osim",
    ))
    .unwrap();
    for side in ["r", "l"] {
        let note = c.conversion.notes.iter().find(|n| n.contains("rides on"));
        assert!(
            c.conversion
                .notes
                .iter()
                .any(|n| n.contains(&format!(
                    "of `iliopsoas_{side}`: its via point's side site rides on `femur_{side}`"
                )) && n.contains(&format!("hip_flexion_{side} = -90.0 deg"))),
            "{note:?}"
        );
    }
    // The partial sweep validates the muscles it has; `validate` refuses it as cut short.
    assert!(from_osim::validate(&c, &part).is_err());
    let only = ["iliopsoas_r", "iliopsoas_l"].into_iter().collect();
    let errors = from_osim::validate_muscles(&c, &part, Some(&only)).unwrap();
    assert_eq!(errors.len(), 2);
    for e in errors {
        // The three samples below -90 deg: -96, -108 and -120 deg.
        assert_eq!(e.samples, 3);
        assert!(e.length_rms < 1e-3 && e.moment_arm_rms < 2e-3, "{e:?}");
    }
}

#[test]
fn rajagopal2016_paths_match_opensim() {
    let (c, errors) = validate(
        "opensim-models/Rajagopal/Rajagopal2016.osim",
        "Rajagopal2016",
    );
    assert_eq!(c.model.nu(), 80);
    let rows = per_muscle(&errors);
    assert_eq!(rows.len(), 80);
    let within: Vec<_> = rows
        .iter()
        .filter(|(_, l, r)| *l < 1e-3 && *r < 2e-3)
        .collect();
    // All within target. The gastrocnemii (two wraps on their single segment) were 2.9 / 9.7
    // and 1.7 / 0.35 mm off with one wrap dropped; gluteus maximus 1 1.8 / 9.5 mm with its wrap
    // on the shorter side, without the side site OpenSim's rule gives it (next test).
    let off: Vec<&str> = rows
        .iter()
        .filter(|(_, l, r)| *l >= 1e-3 || *r >= 2e-3)
        .map(|(m, _, _)| m.as_str())
        .collect();
    assert!(off.is_empty(), "{} within target: {off:?}", within.len());
    for side in ["r", "l"] {
        for m in ["gasmed", "gaslat"] {
            assert!(
                c.conversion.notes.iter().any(|n| n.contains(&format!(
                    "of `{m}_{side}` share one segment: a moving point `{m}_{side}-past-Gastroc_at_condyles_{side}` on `femur_{side}`"
                ))),
                "{m}_{side}"
            );
        }
    }
    // The coupled patella follows knee_angle through its own coordinate joint.
    assert!(
        c.conversion
            .notes
            .iter()
            .any(|n| n.contains("knee_angle_r_beta"))
    );
}

fn job(osim: PathBuf, dir: &Path) -> Job {
    Job {
        osim,
        out: dir.join("model.xml"),
        report: Some(dir.join("report")),
        reference: Some(reference("H0918v3_paths.csv")),
        python: "python3".into(),
        points: 21,
        tune_wraps: false,
        force: false,
    }
}

#[test]
fn from_osim_writes_model_sidecar_and_report_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let j = job(shared("scone/H0918v3.osim"), dir.path());
    let out = from_osim::execute(&j).unwrap();
    assert_eq!(out.written.len(), 6);
    let model = musclebench::sim::Model::from_file(&j.out).expect("the written MJCF loads");
    assert_eq!(model.nu(), 18);
    let sidecar: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("model.muscles.json")).unwrap(),
    )
    .unwrap();
    let soleus = sidecar["muscles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "soleus_r")
        .unwrap();
    // The .osim's own numbers, carried over.
    let osim = opensim_convert::read_muscles(shared("scone/H0918v3.osim")).unwrap();
    let want = osim.iter().find(|m| m.name == "soleus_r").unwrap();
    assert_eq!(
        soleus["tendon_slack_length"].as_f64().unwrap(),
        want.tendon_slack_length
    );
    assert_eq!(
        soleus["optimal_fiber_length"].as_f64().unwrap(),
        want.optimal_fiber_length
    );
    let md = std::fs::read_to_string(dir.path().join("report/conversion.md")).unwrap();
    assert!(md.contains("| soleus_r |"), "{md}");
    // Rigid-consistent: MuJoCo's L0 = (lr1 - lr0) / (range1 - range0) is optimal_fiber_length.
    let (name, lr, range) = out
        .converted
        .ranges
        .iter()
        .find(|r| r.0 == "soleus_r")
        .unwrap();
    assert_eq!(name, "soleus_r");
    assert!(((lr[1] - lr[0]) / (range[1] - range[0]) - want.optimal_fiber_length).abs() < 1e-12);

    let before = std::fs::read(&j.out).unwrap();
    let err = from_osim::execute(&j)
        .err()
        .expect("refuses to overwrite")
        .to_string();
    assert!(
        err.contains("already exists") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(&j.out).unwrap(), before);
}

fn refused(osim_text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic_bad.osim");
    std::fs::write(&path, osim_text).unwrap();
    let j = job(path, dir.path());
    let err = from_osim::execute(&j).err().expect("refused").to_string();
    assert!(
        !j.out.exists() && !dir.path().join("report").exists(),
        "nothing written"
    );
    err
}

#[test]
fn bad_osim_files_are_refused_with_file_and_line() {
    let text = std::fs::read_to_string(shared(
        "opensim-models/Gait10dof18musc/gait10dof18musc.osim",
    ))
    .unwrap();
    // Truncated mid-file: the parser names the file and the unclosed element's line.
    let half: String = text.lines().take(1600).map(|l| format!("{l}\n")).collect();
    let err = refused(&half);
    assert!(
        err.contains("synthetic_bad.osim:") && err.contains("file ends inside"),
        "{err}"
    );
    // An unsupported joint type, on its line.
    let line = text
        .lines()
        .position(|l| l.contains("<PinJoint name=\"ankle_r\""))
        .map(|i| i + 1);
    let start = text
        .find("<PinJoint name=\"ankle_r\"")
        .expect("ankle_r is a PinJoint");
    let end = start + text[start..].find("</PinJoint>").unwrap();
    let bad = format!(
        "{}<EllipsoidJoint{}</EllipsoidJoint>{}",
        &text[..start],
        &text[start + "<PinJoint".len()..end],
        &text[end + "</PinJoint>".len()..]
    );
    let err = refused(&bad);
    if let Some(line) = line {
        assert!(
            err.contains(&format!("synthetic_bad.osim:{line}:")),
            "{err}"
        );
        assert!(err.contains("EllipsoidJoint is not supported"), "{err}");
    } else {
        assert!(err.contains("not supported"), "{err}");
    }
    // A path point on a body the model does not have.
    let bad = text.replacen(
        "<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>",
        "<socket_parent_frame>/bodyset/nowhere</socket_parent_frame>",
        1,
    );
    let err = refused(&bad);
    assert!(err.contains("unknown body `nowhere`"), "{err}");
    // A missing file.
    let dir = tempfile::tempdir().unwrap();
    let err = from_osim::execute(&job(dir.path().join("absent.osim"), dir.path()))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("absent.osim"), "{err}");
}

/// A conditional point can be a one-sided via point only about a hinge of its coordinate's own;
/// driven by a translation (here gastroc's femoral point, rewired to the pelvis's tx, a slide),
/// it stays a site, kept because it is active at the default pose, and the note says why.
#[test]
fn a_conditional_point_without_a_hinge_stays_a_site() {
    let text = std::fs::read_to_string(shared(
        "opensim-models/Gait10dof18musc/gait10dof18musc.osim",
    ))
    .unwrap();
    let at = text
        .find("<ConditionalPathPoint name=\"med_gas_r-P2\">")
        .unwrap();
    let rest = &text[at..];
    let socket = "<socket_coordinate>/jointset/knee_r/knee_angle_r</socket_coordinate>";
    let k = rest.find(socket).unwrap();
    let bad = format!(
        "{}{}<socket_coordinate>/jointset/ground_pelvis/pelvis_tx</socket_coordinate>{}",
        &text[..at],
        &rest[..k],
        &rest[k + socket.len()..]
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rewired.osim");
    std::fs::write(&path, bad).unwrap();
    let c = from_osim::from_osim(&path).unwrap();
    let note = c
        .conversion
        .notes
        .iter()
        .find(|n| n.contains("`med_gas_r-P2`"))
        .unwrap();
    assert!(
        note.contains("always on") && note.contains("no hinge of its own"),
        "{note}"
    );
    let tendon = c.doc.to_xml();
    let start = tendon.find("<spatial name=\"gastroc_r_tendon\">").unwrap();
    let end = start + tendon[start..].find("</spatial>").unwrap();
    assert!(tendon[start..end].contains("<site site=\"gastroc_r-med_gas_r-P2\"/>"));
    assert!(!tendon[start..end].contains("-via"));
    // Its left twin, untouched, is a via point.
    let start = tendon.find("<spatial name=\"gastroc_l_tendon\">").unwrap();
    let end = start + tendon[start..].find("</spatial>").unwrap();
    assert!(tendon[start..end].contains("sidesite=\"gastroc_l-med_gas_l-P2-via-side\""));
}

/// A synthetic OpenSim 4 model with one of each standard joint type, chained, with offset
/// frames on both sides of every joint.
fn synthetic_joints_osim() -> String {
    let body = |name: &str| {
        format!(
            "<Body name=\"{name}\"><mass>1.5</mass><mass_center>0.01 -0.02 0.03</mass_center><inertia>0.1 0.2 0.15 0.01 0 0.02</inertia></Body>"
        )
    };
    let coord = |name: &str| {
        format!(
            "<Coordinate name=\"{name}\"><default_value>0</default_value><range>-3 3</range><clamped>false</clamped><locked>false</locked></Coordinate>"
        )
    };
    let joint = |kind: &str, name: &str, parent: &str, child: &str, coords: &[&str], k: f64| {
        format!(
            "<{kind} name=\"{name}\"><socket_parent_frame>{name}_p</socket_parent_frame><socket_child_frame>{name}_c</socket_child_frame>\
             <coordinates>{}</coordinates><frames>\
             <PhysicalOffsetFrame name=\"{name}_p\"><socket_parent>{parent}</socket_parent><translation>{} 0.2 -0.05</translation><orientation>0.3 {} -0.2</orientation></PhysicalOffsetFrame>\
             <PhysicalOffsetFrame name=\"{name}_c\"><socket_parent>/bodyset/{child}</socket_parent><translation>-0.02 {} 0.01</translation><orientation>{} 0.1 0.4</orientation></PhysicalOffsetFrame>\
             </frames></{kind}>",
            coords.iter().map(|c| coord(c)).collect::<String>(),
            0.1 * k,
            -0.2 * k,
            0.05 * k,
            0.15 * k
        )
    };
    let bodies = ["b1", "b2", "b3", "b4", "b5", "b6"].map(body).join("");
    let joints = [
        joint(
            "FreeJoint",
            "free",
            "/ground",
            "b1",
            &["f_rx", "f_ry", "f_rz", "f_tx", "f_ty", "f_tz"],
            1.0,
        ),
        joint("SliderJoint", "slider", "/bodyset/b1", "b2", &["s"], 2.0),
        joint(
            "BallJoint",
            "ball",
            "/bodyset/b2",
            "b3",
            &["b_x", "b_y", "b_z"],
            -1.0,
        ),
        joint(
            "UniversalJoint",
            "universal",
            "/bodyset/b3",
            "b4",
            &["u_1", "u_2"],
            0.5,
        ),
        joint(
            "GimbalJoint",
            "gimbal",
            "/bodyset/b4",
            "b5",
            &["g_1", "g_2", "g_3"],
            -0.7,
        ),
        joint(
            "PlanarJoint",
            "planar",
            "/bodyset/b5",
            "b6",
            &["p_rz", "p_tx", "p_ty"],
            1.3,
        ),
    ]
    .join("");
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n<OpenSimDocument Version=\"40000\"><Model name=\"synthetic_joints\">\
         <gravity>0 -9.80665 0</gravity><Ground name=\"ground\"/><BodySet><objects>{bodies}</objects></BodySet>\
         <JointSet><objects>{joints}</objects></JointSet>\
         <MarkerSet><objects><Marker name=\"on_ground\"><socket_parent_frame>/ground</socket_parent_frame><location>0.1 0.2 0.3</location></Marker>\
         <Marker name=\"on_b3\"><socket_parent_frame>/bodyset/b3</socket_parent_frame><location>0.05 -0.1 0.02</location></Marker></objects></MarkerSet>\
         </Model></OpenSimDocument>\n"
    )
}

#[test]
fn every_standard_joint_type_places_bodies_as_opensims_transform_does() {
    // MuJoCo's body poses of the converted model against OpenSim's definition of each joint
    // (X_PF X_FM(q) X_BM^-1, evaluated by the converter's own kinematics), at random poses.
    use opensim_convert::convert::{self, frame, kinematics};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic_joints.osim");
    std::fs::write(&path, synthetic_joints_osim()).unwrap();
    let osim = convert::read_model(&path).unwrap();
    let c = convert::convert(&osim).unwrap();
    let model = musclebench::sim::Model::from_xml_str(&c.mjcf, "synthetic_joints").unwrap();
    assert_eq!(model.nq(), 6 + 1 + 3 + 2 + 3 + 3);
    let mj = kinematics::all_mj_joints(&osim);
    let up = frame::axis_angle([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2);
    let mut seed = 12345u64;
    let mut rand = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut d = model.make_data();
    for _ in 0..20 {
        let q: std::collections::BTreeMap<String, f64> = osim
            .joints
            .iter()
            .flat_map(|j| j.coordinates.iter())
            .map(|c| (c.name.clone(), rand()))
            .collect();
        let mut qpos = vec![0.0; model.nq()];
        for m in mj.iter().flatten() {
            let j = model.index().joint(&m.name).unwrap();
            qpos[model.index().joints[j].qpos_adr] = kinematics::drive_value(&m.drive, &q);
        }
        d.set_pose(&qpos).unwrap();
        let want = kinematics::body_poses(&osim, &q);
        for (b, info) in model.index().bodies.iter().enumerate().skip(1) {
            let x = want[&info.name];
            let p = frame::mat_vec(&up, x.pos);
            let got = d.body_pos(b);
            for k in 0..3 {
                assert!(
                    (got[k] - p[k]).abs() < 1e-12,
                    "{}: {got:?} vs {p:?}",
                    info.name
                );
            }
            let r = frame::mat_mul(&up, &x.rot);
            let qw = frame::quat(&r);
            let gq = d.body_quat(b);
            let dot: f64 = (0..4).map(|k| qw[k] * gq[k]).sum();
            assert!(dot.abs() > 1.0 - 1e-12, "{}: {gq:?} vs {qw:?}", info.name);
        }
    }
    // Markers: one fixed to the ground, in OpenSim's Y-up frame (so at (x, -z, y) in MuJoCo's
    // Z-up world), one riding on b3.
    let site = |name: &str| model.index().site(name).unwrap();
    let g = d.site_pos(site("on_ground"));
    for (k, want) in [0.1, -0.3, 0.2].iter().enumerate() {
        assert!((g[k] - want).abs() < 1e-12, "{g:?}");
    }
    let b3 = kinematics::body_poses(&osim, &Default::default())["b3"];
    let mut qpos = vec![0.0; model.nq()];
    for m in mj.iter().flatten() {
        let j = model.index().joint(&m.name).unwrap();
        qpos[model.index().joints[j].qpos_adr] =
            kinematics::drive_value(&m.drive, &Default::default());
    }
    d.set_pose(&qpos).unwrap();
    let want = frame::mat_vec(&up, b3.apply([0.05, -0.1, 0.02]));
    let got = d.site_pos(site("on_b3"));
    for k in 0..3 {
        assert!((got[k] - want[k]).abs() < 1e-12, "{got:?} vs {want:?}");
    }
    // Hand check: the slider moves b2 along its parent frame's x axis by s.
    let at = |s: f64| {
        let mut q: std::collections::BTreeMap<String, f64> = Default::default();
        q.insert("s".into(), s);
        kinematics::body_poses(&osim, &q)["b2"].pos
    };
    let (a, b) = (at(0.0), at(0.25));
    let axis = kinematics::body_poses(&osim, &Default::default())["b1"]
        .then(&osim.joints[1].parent_frame)
        .rot;
    for k in 0..3 {
        assert!((b[k] - a[k] - 0.25 * axis[k][0]).abs() < 1e-12);
    }
}
