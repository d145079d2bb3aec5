//! Converted OpenSim models in the rest of the pipeline: IK .mot references, `compare`, the
//! gait2392 family's conventions, scaling against `mjcf scale`, and tuning wrap sides against
//! OpenSim 4.6's sweep (tests/data/opensim-4.6).

mod common;
use common::{opensim_reference as reference, shared_data as shared};

use musclebench::mjcf::from_osim::{self, per_muscle};

#[test]
fn opensim_ik_becomes_a_reference_of_the_converted_model() {
    // IK .mot + its .osim -> the converted model's trajectory: the coordinates map by name
    // (no MyoSuite sign flips), pelvis translations included, and the fitted reference keeps
    // the file's own values.
    use musclebench::retarget::{recorded, source};
    let osim = shared("opensim-models/Gait10dof18musc/gait10dof18musc.osim");
    let path = musclebench::models::resolve(osim.to_str().unwrap()).unwrap();
    let model = musclebench::sim::Model::from_file(&path).unwrap();
    let mot = shared("opensim-models/Gait10dof18musc/subject01_walk_IK.mot");
    let storage = opensim_convert::Storage::read(&mot).unwrap();
    let map = Default::default();
    let options = source::MotOptions {
        map: &map,
        ignore_missing: false,
        osim_ranges: None,
    };
    let read = source::mot_poses(&model, &storage, "IK.mot", &options).unwrap();
    let (fps, poses) = (read.fps, read.poses);
    assert!((fps - 60.0).abs() < 1e-6);
    use musclebench::retarget::fit;
    let weights = fit::read_match(fit::DEFAULT_MATCH, "default").unwrap();
    let r = recorded::recorded_reference(&model, &model, &poses, fps, &weights).unwrap();
    for (column, scale) in [
        ("pelvis_tx", 1.0),
        ("pelvis_tilt", std::f64::consts::PI / 180.0),
        ("hip_flexion_r", std::f64::consts::PI / 180.0),
        ("knee_angle_r", std::f64::consts::PI / 180.0),
        ("ankle_angle_l", std::f64::consts::PI / 180.0),
    ] {
        let adr = model.index().joints[model.index().joint(column).unwrap()].qpos_adr;
        let file = storage.column(column).unwrap();
        // (pelvis_ty is left out: the reference is set on the floor by a smoothed vertical
        // shift, by design of the retarget stage.)
        let worst = (0..r.qpos.len())
            .map(|k| (r.qpos[k][adr] - scale * file[k + 1]).abs())
            .fold(0.0, f64::max);
        // The model fitted onto itself, then low-passed at 8 Hz like every recorded reference
        // (which alone moves subject01's ankle peaks by about half a degree): within 2 mm or
        // 1 degree, as for MM240 (tests/retarget.rs).
        let bound = if scale == 1.0 {
            2e-3
        } else {
            1f64.to_radians()
        };
        assert!(worst < bound, "{column}: {worst}");
    }
}

#[test]
fn compare_runs_on_the_converted_models() {
    // `compare --models X.osim`: each converted model is walked, solved by both pipelines
    // (the elastic one with the .osim's parameters from the sidecar) and scored.
    use musclebench::benchmark::{self, Options};
    let dir = tempfile::tempdir().unwrap();
    let models: Vec<String> = [
        "scone/H0918v3.osim",
        "opensim-models/Gait10dof18musc/gait10dof18musc.osim",
        "opensim-models/Rajagopal/Rajagopal2016.osim",
    ]
    .iter()
    .map(|m| shared(m).display().to_string())
    .collect();
    let o = Options {
        models,
        bins: Some(vec!["Free".into()]),
        cycles: 2,
        out: dir.path().join("out"),
        ..Options::default()
    };
    let out = benchmark::run(&o, &|_| {}).unwrap();
    assert_eq!(out.table.models.len(), 6);
    let mut scored = vec![0; 6];
    for row in &out.table.rows {
        for (k, cell) in row.pooled.iter().enumerate() {
            if let (Some(rmse), Some(r)) = (cell.rmse, cell.r) {
                assert!(
                    rmse.is_finite() && (-1.0..=1.0).contains(&r),
                    "{}: {rmse} {r}",
                    row.channel
                );
                scored[k] += 1;
            }
        }
    }
    // Every model's joints and the 5 channels with Schwartz EMG are scored: Rajagopal's muscles
    // carry MyoSuite's names, and the gait2392 family's lumped ones (gastroc_r, vasti_r,
    // hamstrings_r) stand for the MyoSuite muscles the maps name.
    assert!(scored.iter().all(|&n| n >= 8), "{scored:?}");
}

#[test]
fn a_scaled_osim_converts_to_what_mjcf_scale_makes_of_the_generic_one() {
    // subject01.osim is gait10dof18musc after OpenSim's ScaleTool, which records each body's
    // factors in its meshes' scale_factors. Route 1 converts it; route 2 converts the generic
    // model and scales it with those factors (`mjcf scale`). Segment lengths (each body's
    // origin to its parent's, at the default pose) must agree within 1 mm.
    let dir_osim = shared("opensim-models/Gait10dof18musc");
    let subject = dir_osim.join("subject01.osim");
    let text = std::fs::read_to_string(&subject).unwrap();
    let doc = opensim_convert::xml::parse(&text, &subject).unwrap();
    let mut bodies = Vec::new();
    doc.find_all(&|e| e.name == "Body", &|_| false, &mut bodies);
    let mut toml = String::from("[bodies]\n");
    for b in bodies {
        let mut meshes = Vec::new();
        b.find_all(&|e| e.name == "Mesh", &|_| false, &mut meshes);
        if let Some(f) = meshes.first().and_then(|m| m.child("scale_factors")) {
            let v: Vec<&str> = f.text.split_whitespace().collect();
            toml.push_str(&format!(
                "{} = [{}]\n",
                b.attr("name").unwrap(),
                v.join(", ")
            ));
        }
    }
    let tmp = tempfile::tempdir().unwrap();
    let factors_path = tmp.path().join("subject01_factors.toml");
    std::fs::write(&factors_path, &toml).unwrap();
    let factors = musclebench::mjcf::read_factors(&factors_path).unwrap();
    assert!(factors.bodies.len() >= 12, "{toml}");

    let generic =
        musclebench::models::resolve(dir_osim.join("gait10dof18musc.osim").to_str().unwrap())
            .unwrap();
    let mut scaled = musclebench::mjcf::Document::load(&generic).unwrap();
    musclebench::mjcf::scale(&mut scaled, &factors, None, &mut Default::default()).unwrap();
    let route2 = scaled.compile().unwrap();
    let route1 = musclebench::sim::Model::from_file(
        musclebench::models::resolve(subject.to_str().unwrap()).unwrap(),
    )
    .unwrap();

    // Body name -> its origin's distance from its parent body's origin.
    let segments = |m: &musclebench::sim::Model| {
        let mut d = m.make_data();
        let mut q = m.qpos0().to_vec();
        m.apply_couplings(&mut q);
        d.set_pose(&q).unwrap();
        let bodies = &m.index().bodies;
        (1..bodies.len())
            .filter(|&b| bodies[b].parent != 0)
            .map(|b| {
                let (p, q) = (d.body_pos(b), d.body_pos(bodies[b].parent));
                let l =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                (bodies[b].name.clone(), l)
            })
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let (a, b) = (segments(&route1), segments(&route2));
    let mut compared = 0;
    for (name, l1) in &a {
        let l2 = b[name];
        assert!(
            (l1 - l2).abs() < 1e-3,
            "{name}: {l1} m converted, {l2} m scaled"
        );
        compared += 1;
    }
    assert!(compared >= 10, "{compared}");
    // And the subject is not the generic model: the tibia (below the 1.147 femur) moved.
    let g = segments(&musclebench::sim::Model::from_file(&generic).unwrap());
    assert!(
        (g["tibia_r"] - a["tibia_r"]).abs() > 0.03,
        "{} vs {}",
        g["tibia_r"],
        a["tibia_r"]
    );
}

#[test]
fn tuning_wrap_sides_against_opensim_finds_nothing_past_opensims_own_rule() {
    // --tune-wraps tries each quadrant-constrained wrap's side site against OpenSim's sweep,
    // on top of the side sites the converter's port of OpenSim's rule chose (gluteus maximus
    // 1's). On Rajagopal2016 none helps by the 10% it asks: the rule already has all 80
    // muscles within target. Forcing the brim cylinders' side sites (iliacus, psoas) or the
    // shank's (gastrocnemii) makes those muscles worse, so tuning keeps none of them.
    let osim = shared("opensim-models/Rajagopal/Rajagopal2016.osim");
    let reference = reference("Rajagopal2016_paths.csv");
    let chosen = from_osim::tune_wraps(&osim, &reference).unwrap();
    assert!(chosen.is_empty(), "{chosen:?}");
    let forced = opensim_convert::convert::Options {
        side_sites: ["IL_at_brim_r".to_owned()].into(),
        ..Default::default()
    };
    let rows = per_muscle(
        &from_osim::validate(
            &from_osim::from_osim_with(&osim, &forced).unwrap(),
            &reference,
        )
        .unwrap(),
    );
    let (_, l, _) = rows.iter().find(|(m, _, _)| m == "iliacus_r").unwrap();
    assert!(*l > 0.1, "iliacus_r: {l} m");
}

#[test]
fn a_gait2392_knee_walks_and_scores_in_its_own_sign() {
    // gait10dof18musc counts knee flexion negative (range -120..10 deg); Rajagopal2016 and the
    // MyoSuite models positive. The data-set walk, posed on MM240-3D, must bend the gait2392
    // knee negative in swing (about 60 deg of flexion at normal speed), not pin it at its
    // extension limit.
    use musclebench::retarget::{self, convention, fit};
    let load = |m: &str| {
        musclebench::sim::Model::from_file(musclebench::models::resolve(m).unwrap()).unwrap()
    };
    let g = load(
        shared("opensim-models/Gait10dof18musc/gait10dof18musc.osim")
            .to_str()
            .unwrap(),
    );
    let r = load(
        shared("opensim-models/Rajagopal/Rajagopal2016.osim")
            .to_str()
            .unwrap(),
    );
    let source = load("mm240-3d");
    let knee = |m: &musclebench::sim::Model| m.index().joint("knee_angle_r").unwrap();
    assert_eq!(convention::flexion_sign(&g, knee(&g)), -1.0);
    assert_eq!(convention::flexion_sign(&r, knee(&r)), 1.0);
    assert_eq!(convention::flexion_sign(&source, knee(&source)), 1.0);
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let weights = fit::read_match(fit::DEFAULT_MATCH, "default").unwrap();
    let walk = retarget::walk_reference(&source, &g, &bin, 1, 100, &weights).unwrap();
    let adr = g.index().joints[knee(&g)].qpos_adr;
    let most_flexed = walk
        .qpos
        .iter()
        .map(|q| q[adr])
        .fold(f64::INFINITY, f64::min);
    assert!(
        most_flexed < -50f64.to_radians(),
        "{} deg",
        most_flexed.to_degrees()
    );
}
