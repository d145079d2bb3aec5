//! Retargeting onto MM240 models, checked against the source model's own poses (libmujoco).

mod common;

use musclebench::retarget::{self, Analysis, fit};
use musclebench::{models, sim::Model};

fn model(name: &str) -> Model {
    Model::from_file(models::resolve(name).unwrap()).unwrap()
}

fn weights() -> std::collections::BTreeMap<String, fit::Weights> {
    fit::read_match(fit::DEFAULT_MATCH, "default").unwrap()
}

#[test]
fn a_models_own_motion_fitted_onto_itself_recovers_its_coordinates() {
    let m = model("mm240-3d");
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let walk = retarget::walk::periodic_walk(&m, &bin, 20).unwrap();
    let w = weights();
    let names: Vec<String> = w.keys().cloned().collect();
    let targets = fit::site_poses(&m, &walk.qpos, &names).unwrap();
    // From the default pose every frame: results do not hinge on a warm start.
    let worst = common::worst_refit(&m, &w, &targets, &walk.qpos);
    assert!(worst < 1e-6, "largest coordinate error {worst} rad");
}

#[test]
fn the_2d_walk_keeps_sagittal_angles_and_limits_and_stays_on_the_ground() {
    let (source, target) = (model("mm240-3d"), model("mm240-2d"));
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let r = retarget::walk_reference(&source, &target, &bin, 2, 100, &weights()).unwrap();
    let walk = retarget::walk::periodic_walk(&source, &bin, 100).unwrap();
    let a = Analysis::of(&r).unwrap();
    assert_eq!(a.joint_limit_violation_pct, 0.0);
    // MuscleMimic's thresholds: 5 mm penetration, 2.5 cm floating.
    assert!(
        a.max_penetration_m < 0.005 && a.max_float_m < 0.025,
        "{a:?}"
    );
    // Sagittal angles the 2D model can express stay within 1 degree of the source walk.
    for (joint, tol_deg) in [
        ("knee_angle_r", 1.0),
        ("hip_flexion_r", 1.0),
        ("ankle_angle_r", 1.0),
        ("knee_angle_l", 1.0),
    ] {
        let (js, jt) = (
            source.joint_id(joint).unwrap(),
            target.joint_id(joint).unwrap(),
        );
        let (as_, at) = (
            source.index().joints[js].qpos_adr,
            target.index().joints[jt].qpos_adr,
        );
        let worst = (0..100)
            .map(|k| (r.qpos[k][at] - walk.qpos[k][as_]).abs())
            .fold(0.0, f64::max);
        assert!(
            worst.to_degrees() < tol_deg,
            "{joint}: {} deg",
            worst.to_degrees()
        );
    }
    // Progression at the data's speed over the two cycles.
    let x = target.index().joints[target.joint_id("pelvis_tx").unwrap()].qpos_adr;
    let travelled = r.qpos[199][x] - r.qpos[0][x];
    assert!(
        (travelled - r.speed * 199.0 / r.fps).abs() < 0.05,
        "{travelled}"
    );
}

#[test]
fn a_target_without_mimic_sites_is_refused_with_the_fix() {
    let e = fit::Fitter::new(&model("myofullbody"), &weights(), Default::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("mjcf add-mimic-sites") && e.contains("pelvis_mimic"),
        "{e}"
    );
}

#[test]
fn the_trajectory_npz_round_trips_through_the_projects_reader() {
    use musclebench::io::npz::{self, NpyData};
    let (source, target) = (model("mm240-3d"), model("mm240-2d"));
    let bin = retarget::dataset_bin("schwartz2008:Slow").unwrap();
    let r = retarget::walk_reference(&source, &target, &bin, 1, 40, &weights()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ref.npz");
    retarget::npz::write_npz(std::slice::from_ref(&r), &path, false).unwrap();
    let a = npz::read(&path).unwrap();
    for key in [
        "qpos",
        "qvel",
        "xpos",
        "xquat",
        "cvel",
        "subtree_com",
        "site_xpos",
        "site_xmat",
        "split_points",
        "joint_names",
        "frequency",
        "jnt_type",
        "njnt",
    ] {
        assert!(a.contains_key(key), "{key}");
    }
    assert_eq!(a["qpos"].shape, [40, target.nq()]);
    assert_eq!(a["site_xmat"].shape, [40, target.nsite(), 9]);
    let NpyData::F32(q) = &a["qpos"].data else {
        panic!("qpos is float32")
    };
    for (k, frame) in r.qpos.iter().enumerate() {
        for (i, v) in frame.iter().enumerate() {
            assert_eq!(q[k * target.nq() + i], *v as f32);
        }
    }
    let NpyData::Str(names) = &a["joint_names"].data else {
        panic!("names")
    };
    assert_eq!(names[..3], ["pelvis_tx", "pelvis_ty", "pelvis_tilt"]);
    // World positions replayed by libmujoco: the pelvis site at frame 0.
    let NpyData::F32(s) = &a["site_xpos"].data else {
        panic!("site_xpos")
    };
    let mut d = target.make_data();
    d.set_kinematics(&r.qpos[0], &r.qvel[0]).unwrap();
    let site = target.site_id("pelvis_mimic").unwrap();
    for c in 0..3 {
        assert_eq!(s[3 * site + c], d.site_pos(site)[c] as f32);
    }
    assert!(
        retarget::npz::write_npz(std::slice::from_ref(&r), &path, false).is_err(),
        "an existing file is kept"
    );
}

#[test]
fn real_ik_data_3d_to_2d_keeps_the_sagittal_angles_within_a_degree() {
    use musclebench::retarget::{recorded, source};
    let path = "../shared/data/opensim-models/Gait10dof18musc/subject01_walk_IK.mot";
    let storage = opensim_convert::Storage::read(path).unwrap();
    let (src, target) = (model("mm240-3d"), model("mm240-2d"));
    let map = source::read_map(source::OPENSIM_COORDINATES, "built-in").unwrap();
    let options = source::MotOptions {
        map: &map,
        ignore_missing: false,
        osim_ranges: None,
    };
    let read = source::mot_poses(&src, &storage, path, &options).unwrap();
    let (fps, poses) = (read.fps, read.poses);
    assert!((fps - 60.0).abs() < 1e-6, "{fps}");
    // gait10dof18musc counts knee flexion negative: the file's own values put the knee out of
    // MM240's range, so the sign is turned, and a note says why.
    assert!(
        read.notes
            .iter()
            .any(|n| n.starts_with("knee_angle_r:") && n.contains("negated")),
        "{:?}",
        read.notes
    );
    let r = recorded::recorded_reference(&src, &target, &poses, fps, &weights()).unwrap();
    assert_eq!(
        r.qpos.len(),
        storage.len() - 2,
        "first and last frame dropped"
    );
    assert_eq!(Analysis::of(&r).unwrap().joint_limit_violation_pct, 0.0);
    // The file's own columns (degrees; gait10dof18musc's knee is negative in flexion), where
    // the models' ranges can express them (MM240's knee stops at full extension).
    for (coord, column, sign) in [
        ("hip_flexion_r", "hip_flexion_r", 1.0),
        ("knee_angle_r", "knee_angle_r", -1.0),
        ("ankle_angle_r", "ankle_angle_r", 1.0),
        ("hip_flexion_l", "hip_flexion_l", 1.0),
        ("knee_angle_l", "knee_angle_l", -1.0),
        ("ankle_angle_l", "ankle_angle_l", 1.0),
    ] {
        let j = &target.index().joints[target.joint_id(coord).unwrap()];
        let [lo, hi] = j.range.unwrap();
        let file = storage.column(column).unwrap();
        let mut worst = (0.0_f64, 0.0);
        for k in 0..r.qpos.len() {
            let want = sign * file[k + 1];
            if (lo.to_degrees() + 1.0..=hi.to_degrees() - 1.0).contains(&want) {
                let e = (r.qpos[k][j.qpos_adr].to_degrees() - want).abs();
                if e > worst.0 {
                    worst = (e, storage.time[k + 1]);
                }
            }
        }
        assert!(
            worst.0 < 1.0,
            "{coord}: {} deg from the file at t = {} s",
            worst.0,
            worst.1
        );
    }
    // A column the source has no coordinate for is named.
    let mut bad = storage.clone();
    bad.labels[1] = "hip_flexon_r".into();
    let e = source::mot_poses(&src, &bad, "bad.mot", &options)
        .unwrap_err()
        .to_string();
    assert!(e.contains("hip_flexon_r") && e.contains("bad.mot"), "{e}");
}

#[test]
fn the_falisse_walk_follows_its_sagittal_angles_on_mm240_2d() {
    let (source, target) = (model("mm240-3d"), model("mm240-2d"));
    let bin = retarget::dataset_bin("falisse2019").unwrap();
    let r = retarget::walk_reference(&source, &target, &bin, 1, 100, &weights()).unwrap();
    let data =
        musclebench::io::falisse2019::read(&musclebench::io::falisse2019::default_path()).unwrap();
    let idx = target.index();
    // The export's means (radians; its knee is negative in flexion, MyoFullBody's positive),
    // sampled at 0..99 % as frame k of the cycle is.
    for (channel, coord, sign) in [
        ("hip_flexion", "hip_flexion_r", 1.0),
        ("knee_angle", "knee_angle_r", -1.0),
        ("ankle_angle", "ankle_angle_r", 1.0),
    ] {
        let want = &data.bin.angles[channel].mean;
        let adr = idx.joints[idx.joint(coord).unwrap()].qpos_adr;
        let worst = (0..100)
            .map(|k| (r.qpos[k][adr] - sign * want[k]).abs().to_degrees())
            .fold(0.0_f64, f64::max);
        // 12 Fourier harmonics of a 100-sample mean, then the fit: within a degree and a half.
        assert!(worst < 1.5, "{coord}: {worst:.2} deg from the data");
    }
}

/// Degrees of the IK file's column for `coord` (OpenSim 4 path labels allowed) at row `k`.
fn column_deg(storage: &opensim_convert::Storage, coord: &str) -> Vec<f64> {
    let i = storage
        .labels
        .iter()
        .position(|l| musclebench::retarget::source::coordinate_label(l) == coord)
        .unwrap_or_else(|| panic!("no column {coord}"));
    storage.columns[i].clone()
}

#[test]
fn a_rajagopal_family_ik_file_retargets_as_it_comes_with_the_knee_bent() {
    // Arnold's subject02 (Rajagopal2016's family): knee positive in flexion, OpenSim 4 path
    // labels, arms, the patella's knee_angle_r_beta and lumbar bending and rotation. No map,
    // no flag: the knee keeps its sign, arms and patella are skipped with notes, the lumbar
    // joint drives MyoTorso's, and no coordinate sits at a joint limit.
    use musclebench::retarget::{recorded, source};
    let path = "../shared/data/mocopaper/ArnoldSubject02Walk3/subject02_walk3_ik_solution.mot";
    let storage = opensim_convert::Storage::read(path).unwrap();
    let map = source::read_map(source::OPENSIM_COORDINATES, "built-in").unwrap();
    let options = source::MotOptions {
        map: &map,
        ignore_missing: false,
        osim_ranges: None,
    };
    let src = model("mm240-3d");
    let read = source::mot_poses(&src, &storage, path, &options).unwrap();
    let has = |what: &[&str]| {
        read.notes
            .iter()
            .any(|n| what.iter().all(|w| n.contains(w)))
    };
    assert!(has(&["knee_angle_r:", "kept"]), "{:?}", read.notes);
    assert!(
        has(&["no arms", "arm_flex_r", "pro_sup_l"]),
        "{:?}",
        read.notes
    );
    assert!(has(&["patella", "knee_angle_r_beta"]), "{:?}", read.notes);
    // The planar model cannot follow the hip's adduction and rotation, nor the pelvis's list,
    // which the sagittal angles then absorb by a degree or two.
    for (target, bound) in [("mm240-3d", 1.5), ("mm240-2d", 2.5)] {
        let target = model(target);
        let r =
            recorded::recorded_reference(&src, &target, &read.poses, read.fps, &weights()).unwrap();
        let a = Analysis::of(&r).unwrap();
        assert!(a.held_at_limit_pct.is_empty(), "{:?}", a.held_at_limit_pct);
        let idx = target.index();
        for coord in ["knee_angle_r", "hip_flexion_r"] {
            let adr = idx.joints[idx.joint(coord).unwrap()].qpos_adr;
            let file = column_deg(&storage, coord);
            let worst = (0..r.qpos.len())
                .map(|k| (r.qpos[k][adr].to_degrees() - file[k + 1]).abs())
                .fold(0.0, f64::max);
            // The recorded path low-passes at 8 Hz.
            assert!(worst < bound, "{}: {coord} {worst:.2} deg", target.label());
        }
        if idx.joint("lat_bending").is_some() {
            let adr = idx.joints[idx.joint("lat_bending").unwrap()].qpos_adr;
            let file = column_deg(&storage, "lumbar_bending");
            let worst = (0..r.qpos.len())
                .map(|k| (r.qpos[k][adr].to_degrees() - file[k + 1]).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 1.5,
                "lat_bending {worst:.2} deg from lumbar_bending"
            );
        }
    }
}

#[test]
fn the_osim_range_decides_the_knee_convention_when_given() {
    use musclebench::retarget::source;
    let path = "../shared/data/opensim-models/Gait10dof18musc/subject01_walk_IK.mot";
    let storage = opensim_convert::Storage::read(path).unwrap();
    let map = source::read_map(source::OPENSIM_COORDINATES, "built-in").unwrap();
    let ranges = source::osim_ranges(std::path::Path::new(
        "../shared/data/opensim-models/Gait10dof18musc/subject01.osim",
    ))
    .unwrap();
    let options = source::MotOptions {
        map: &map,
        ignore_missing: false,
        osim_ranges: Some(&ranges),
    };
    let read = source::mot_poses(&model("mm240-3d"), &storage, path, &options).unwrap();
    // subject01.osim's knee range is [-120, 10] deg: the gait2392 family.
    assert!(
        read.notes
            .iter()
            .any(|n| n.starts_with("knee_angle_r:") && n.contains("gait2392")),
        "{:?}",
        read.notes
    );
    let idx = model("mm240-3d").index().clone();
    let adr = idx.joints[idx.joint("knee_angle_r").unwrap()].qpos_adr;
    let file = column_deg(&storage, "knee_angle_r");
    for (k, q) in read.poses.iter().enumerate() {
        // Negated, and held at MM240's full extension where the file hyperextends.
        let want = (-file[k]).max(0.0).to_radians();
        assert!((q[adr] - want).abs() < 1e-9, "row {k}");
    }
}
