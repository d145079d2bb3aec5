//! Retargeting from site and marker trajectories (.npz, .trc), and several clips at once.
//! Exactness is checked against the coordinates that generated the sites (libmujoco's forward
//! kinematics); real markers against OpenSim's own IK of the same trial.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use musclebench::mjcf::{Document, EditLog, add_sites};
use musclebench::retarget::clips::{Clips, Request};
use musclebench::retarget::sites::{self, Placement};
use musclebench::retarget::{self, fit};
use musclebench::{models, sim::Model};

fn model(name: &str) -> Model {
    Model::from_file(models::resolve(name).unwrap()).unwrap()
}

fn weights() -> BTreeMap<String, fit::Weights> {
    fit::read_match(fit::DEFAULT_MATCH, "default").unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mb-sites-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn gait10(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/opensim-models/Gait10dof18musc")
        .join(file)
}

/// Models and match table for building [`Request`]s.
struct Setup {
    source: Model,
    target: Model,
    target_path: PathBuf,
    weights: BTreeMap<String, fit::Weights>,
}

impl Setup {
    fn new(target: &str) -> Setup {
        Setup {
            source: model("mm240-3d"),
            target: model(target),
            target_path: models::resolve(target).unwrap(),
            weights: weights(),
        }
    }

    fn request<'a>(&'a self, motions: &'a [String], markers: Option<&'a Path>) -> Request<'a> {
        Request {
            motions,
            source: &self.source,
            target: &self.target,
            target_path: &self.target_path,
            weights: &self.weights,
            coordinates: None,
            ignore_missing: true,
            osim: None,
            markers,
            cycles: 1,
            frames: 50,
        }
    }
}

#[test]
fn npz_sites_give_back_the_coordinates_that_wrote_them() {
    let m = model("mm240-3d");
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let r = retarget::walk_reference(&m, &m, &bin, 1, 20, &weights()).unwrap();
    let dir = scratch("npz");
    let path = dir.join("two_clips.npz");
    retarget::npz::write_npz(&[r.clone(), r.clone()], &path, false).unwrap();
    let clips = sites::npz_clips(&path, &weights()).unwrap();
    assert_eq!(clips.len(), 2, "split_points [0, 20, 40] make two clips");
    assert!(clips.iter().all(|c| c.frames.len() == 20));
    assert!((clips[0].fps - r.fps).abs() < 1e-12);
    // Sites are stored as float32: 1e-7 m on a metre, far below a microradian's worth.
    let worst = common::worst_refit(&m, &weights(), &clips[1].frames, &r.qpos);
    assert!(worst < 2e-5, "largest coordinate error {worst} rad");
}

#[test]
fn npz_without_the_match_tables_sites_is_refused_with_their_names() {
    let m = model("mm240-2d");
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let r = retarget::walk_reference(&model("mm240-3d"), &m, &bin, 1, 20, &weights()).unwrap();
    let path = scratch("npz-missing").join("ref.npz");
    retarget::npz::write_npz(&[r], &path, false).unwrap();
    let mut w = weights();
    w.insert(
        "nose_mimic".into(),
        fit::Weights {
            position: 1.0,
            rotation: 0.0,
        },
    );
    let e = sites::npz_clips(&path, &w).unwrap_err().to_string();
    assert!(e.contains("ref.npz") && e.contains("nose_mimic"), "{e}");
}

/// Three markers per segment (m, in each body's frame; one on each toe, a hinge), none on a
/// joint axis: enough to fix every coordinate the walk moves.
const SYNTHETIC_MARKERS: &str = r#"
weight = 10.0
[markers]
PEL1 = { body = "pelvis", pos = [0.02, 0.05, 0.12] }
PEL2 = { body = "pelvis", pos = [0.02, 0.05, -0.12] }
PEL3 = { body = "pelvis", pos = [-0.15, 0.06, 0.0] }
RTH1 = { body = "femur_r", pos = [0.05, -0.15, 0.04] }
RTH2 = { body = "femur_r", pos = [-0.03, -0.25, 0.05] }
RTH3 = { body = "femur_r", pos = [0.01, -0.35, -0.05] }
LTH1 = { body = "femur_l", pos = [0.05, -0.15, -0.04] }
LTH2 = { body = "femur_l", pos = [-0.03, -0.25, -0.05] }
LTH3 = { body = "femur_l", pos = [0.01, -0.35, 0.05] }
RSH1 = { body = "tibia_r", pos = [0.04, -0.1, 0.03] }
RSH2 = { body = "tibia_r", pos = [-0.03, -0.2, 0.04] }
RSH3 = { body = "tibia_r", pos = [0.02, -0.33, -0.04] }
LSH1 = { body = "tibia_l", pos = [0.04, -0.1, -0.03] }
LSH2 = { body = "tibia_l", pos = [-0.03, -0.2, -0.04] }
LSH3 = { body = "tibia_l", pos = [0.02, -0.33, 0.04] }
RFT1 = { body = "calcn_r", pos = [-0.01, 0.02, 0.0] }
RFT2 = { body = "calcn_r", pos = [0.15, 0.03, 0.04] }
RFT3 = { body = "calcn_r", pos = [0.12, 0.04, -0.03] }
LFT1 = { body = "calcn_l", pos = [-0.01, 0.02, 0.0] }
LFT2 = { body = "calcn_l", pos = [0.15, 0.03, -0.04] }
LFT3 = { body = "calcn_l", pos = [0.12, 0.04, 0.03] }
RTO1 = { body = "toes_r", pos = [0.05, 0.01, 0.0] }
LTO1 = { body = "toes_l", pos = [0.05, 0.01, 0.0] }
TRK1 = { body = "torso", pos = [0.1, 0.3, 0.0] }
TRK2 = { body = "torso", pos = [-0.05, 0.4, 0.15] }
TRK3 = { body = "torso", pos = [-0.05, 0.4, -0.15] }
"#;

#[test]
fn trc_markers_from_a_models_own_motion_give_back_its_coordinates() {
    let target = "mm240-3d";
    let (m, path) = (model(target), models::resolve(target).unwrap());
    let dir = scratch("trc");
    let map_path = dir.join("synthetic_markers.toml");
    std::fs::write(&map_path, SYNTHETIC_MARKERS).unwrap();
    let map = sites::read_marker_map(&map_path).unwrap();
    // The markers' world positions by libmujoco at the walk's poses, on a copy of the model
    // with the marker sites added.
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let walk = retarget::walk::periodic_walk(&m, &bin, 12).unwrap();
    let mut doc = Document::load(&path).unwrap();
    let add: Vec<(String, String, [f64; 3])> = map
        .iter()
        .map(|(n, p)| match &p.placement {
            Placement::Body { body, pos } => (format!("synthetic_{n}"), body.clone(), *pos),
            Placement::Site(_) => unreachable!(),
        })
        .collect();
    add_sites(&mut doc, &add, &mut EditLog::default()).unwrap();
    let marked = doc.compile().unwrap();
    let names: Vec<String> = add.iter().map(|a| a.0.clone()).collect();
    let world = fit::site_poses(&marked, &walk.qpos, &names).unwrap();
    // A .trc in mm in OpenSim's lab frame: MuJoCo (X, Y, Z) is OpenSim (-Y, Z, -X).
    let mut trc = String::from("PathFileType\t4\t(X/Y/Z)\tsynthetic_walk.trc\n");
    trc += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
    trc += &format!(
        "100\t100\t{0}\t{1}\tmm\t100\t1\t{0}\n",
        walk.qpos.len(),
        names.len()
    );
    trc += "Frame#\tTime";
    for n in map.keys() {
        trc += &format!("\t{n}\t\t");
    }
    trc += "\n\t";
    for k in 1..=names.len() {
        trc += &format!("\tX{k}\tY{k}\tZ{k}");
    }
    trc += "\n\n";
    for (f, row) in world.iter().enumerate() {
        trc += &format!("{}\t{:.4}", f + 1, f as f64 / 100.0);
        for p in row {
            let (x, y, z) = (-p.pos[1], p.pos[2], -p.pos[0]);
            trc += &format!("\t{:.6}\t{:.6}\t{:.6}", 1e3 * x, 1e3 * y, 1e3 * z);
        }
        trc += "\n";
    }
    let trc_path = dir.join("synthetic_walk.trc");
    std::fs::write(&trc_path, trc).unwrap();
    let read = opensim_convert::Trc::read(&trc_path).unwrap();
    let (fit_model, clip, skipped) =
        sites::trc_targets(&read, &trc_path, &map, Document::load(&path).unwrap()).unwrap();
    assert!(skipped.is_empty(), "{skipped:?}");
    assert_eq!(clip.frames.len(), walk.qpos.len());
    // Positions printed to 1e-6 mm: the fit is exact to far better than a milliradian.
    let worst = common::worst_refit(&fit_model, &clip.weights, &clip.frames, &walk.qpos);
    assert!(worst < 1e-5, "largest coordinate error {worst} rad");
}

fn read_mot(path: &Path) -> opensim_convert::Storage {
    opensim_convert::Storage::read(path).unwrap()
}

#[test]
fn real_markers_onto_mm240_3d_follow_opensims_ik_of_the_same_trial() {
    let setup = Setup::new("mm240-3d");
    let motions = [gait10("subject01_walk.trc").display().to_string()];
    let markers = gait10("subject01.osim");
    let req = setup.request(&motions, Some(&markers));
    let clips = Clips::read(&req).unwrap();
    // The MarkerSet's 8 knee and ankle epicondyle markers are static-trial markers, absent
    // from the walk.
    assert!(
        clips.notes[0].contains("8 markers not used"),
        "{:?}",
        clips.notes
    );
    let r = clips.fit(&req, &|| ()).unwrap().remove(0);
    // MuscleMimic's quality thresholds: 0.5% joint violations, 5 mm penetration, 2.5 cm
    // floating, 0.05 tendon jump.
    let a = retarget::Analysis::of(&r).unwrap();
    assert!(a.joint_limit_violation_pct <= 0.5, "{a:?}");
    assert!(
        a.max_penetration_m < 0.005 && a.float_height_m < 0.025,
        "{a:?}"
    );
    assert!(a.tendon_max_jump < 0.05, "{a:?}");
    let ik = read_mot(&gait10("subject01_walk_IK.mot"));
    let idx = setup.target.index();
    // OpenSim's IK used subject01's scaled model; ours is the unscaled generic body with
    // Rajagopal's segment lengths, so the angles agree in shape (r) and to within the
    // several degrees that segment proportions shift them by, not exactly. MyoFullBody's
    // knee angle is negative in flexion.
    for (name, sign) in [
        ("hip_flexion_r", 1.0),
        ("hip_flexion_l", 1.0),
        ("knee_angle_r", -1.0),
        ("knee_angle_l", -1.0),
    ] {
        let adr = idx.joints[idx.joint(name).unwrap()].qpos_adr;
        let theirs = ik.column(name).unwrap();
        // The reference drops the first and last frame.
        let (ours, want): (Vec<f64>, Vec<f64>) = r
            .qpos
            .iter()
            .enumerate()
            .map(|(k, q)| (sign * q[adr].to_degrees(), theirs[k + 1]))
            .unzip();
        let rms = (ours
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / ours.len() as f64)
            .sqrt();
        let corr = musclebench::score::metrics::pearson(name, &want, &ours)
            .unwrap()
            .unwrap();
        assert!(
            corr > 0.95 && rms < 8.0,
            "{name}: r {corr:.3}, RMS {rms:.2} deg"
        );
    }
}

#[test]
fn several_clips_fitted_in_parallel_equal_each_fitted_alone() {
    let setup = Setup::new("mm240-2d");
    let motions = vec![
        gait10("subject01_walk_IK.mot").display().to_string(),
        "schwartz2008:Slow".to_owned(),
    ];
    let request = |motions: &[String]| {
        let req = setup.request(motions, None);
        let clips = Clips::read(&req).unwrap();
        clips.fit(&req, &|| ()).unwrap()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let together = pool.install(|| request(&motions));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for (k, m) in motions.iter().enumerate() {
        let alone = one.install(|| request(std::slice::from_ref(m)));
        assert_eq!(alone[0].qpos, together[k].qpos, "clip {m}");
        assert_eq!(alone[0].qacc, together[k].qacc, "clip {m}");
    }
    // Both clips in one trajectory file only if they share a rate: the IK is 60 Hz, the walk
    // is not, so the writer refuses with both named.
    let path = scratch("clips").join("both.npz");
    let e = retarget::npz::write_npz(&together, &path, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("clip 2") && e.contains("one rate"), "{e}");
    assert!(!path.exists(), "no partial output");
}

#[test]
fn a_trc_without_a_marker_map_is_refused() {
    let setup = Setup::new("mm240-3d");
    let motions = [gait10("subject01_walk.trc").display().to_string()];
    let req = setup.request(&motions, None);
    let e = Clips::read(&req).err().unwrap().to_string();
    assert!(
        e.contains("subject01_walk.trc") && e.contains("--markers"),
        "{e}"
    );
}
