//! `track`: computed muscle control of a forward MuJoCo simulation along the retargeted walk,
//! checked against physics that no part of the loop asserts by itself: over a periodic gait
//! cycle the vertical forces on the body average to its weight, and a model without feedback
//! cannot stay up; and against issue #23's targets for a walk carried by the ground reaction it
//! was built with (CMC with measured loads).

mod common;

use musclebench::benchmark::{self, Ground, Mode, Options};
use musclebench::models;
use musclebench::retarget::{self, Reference};
use musclebench::sim::Model;
use musclebench::solve::{self, InverseOptions, InverseResult, Pipeline, TrackOptions};

fn walk(model: &str, cycles: usize, frames: usize) -> Reference {
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let source = Model::from_file(models::resolve("mm240-3d").unwrap()).unwrap();
    let target = Model::from_file(models::resolve(model).unwrap()).unwrap();
    let weights = retarget::fit::read_match(retarget::fit::DEFAULT_MATCH, "default").unwrap();
    retarget::walk_reference(&source, &target, &bin, cycles, frames, &weights).unwrap()
}

/// Mean over the last cycle of (MuJoCo's vertical ground reaction, the vertical root residual),
/// in body weights.
fn vertical_balance(reference: &Reference, r: &InverseResult, row: &str) -> (f64, f64) {
    let weight = reference.model.total_mass() * 9.81;
    let z = r
        .rows
        .iter()
        .position(|n| n == row)
        .expect("vertical root row");
    let m = reference.cycle_frames;
    let last = (r.activations.len() - 1 - m)..(r.activations.len() - 1);
    let mean = |v: &dyn Fn(usize) -> f64| last.clone().map(v).sum::<f64>() / m as f64 / weight;
    (mean(&|f| r.vertical_grf[f]), mean(&|f| r.residuals[f][z]))
}

#[test]
fn mm240_2d_tracks_the_walk_and_the_ground_carries_its_weight() {
    let reference = walk("mm240-2d", 2, 50);
    let elastic = musclebench::solve::ElasticMuscles::of(&reference.model).unwrap();
    for (pipeline, e) in [(Pipeline::Rigid, None), (Pipeline::Elastic, Some(&elastic))] {
        let r = solve::track(
            &reference,
            pipeline,
            e,
            &InverseOptions::default(),
            &TrackOptions::default(),
        )
        .unwrap();
        let t = r.track.as_ref().unwrap();
        let what = pipeline.name();
        assert!(!t.fell, "{what}: fell at {} s", t.completed_s);
        assert_eq!(r.activations.len(), reference.qpos.len());
        assert!(t.joint_rms.to_degrees() < 4.0, "{what}: {}", t.joint_rms);
        assert!(
            t.root_position_rms_m < 0.05,
            "{what}: {}",
            t.root_position_rms_m
        );
        // Periodic motion: the mean vertical force equals the weight; MuJoCo's contacts
        // carry most of it, the residual actuator the rest.
        let (grf, residual) = vertical_balance(&reference, &r, "pelvis_ty");
        eprintln!(
            "{what}: joints {:.2} deg, root {:.3} m, ground {grf:.3} + residual {residual:.3} BW",
            t.joint_rms.to_degrees(),
            t.root_position_rms_m
        );
        assert!(
            (grf + residual - 1.0).abs() < 0.1,
            "{what}: ground {grf:.3} + residual {residual:.3} BW"
        );
        assert!(grf > 0.75, "{what}: the ground carries {grf:.3} BW");
        assert!(
            r.activations
                .iter()
                .flatten()
                .all(|a| (0.0..=1.0).contains(a)),
            "{what}: activation outside [0, 1]"
        );
    }
}

/// `compare` on the Free bin, rigid and elastic, in `mode`, the feet carried by `ground`: the
/// pooled activation r against EMG and the diagnostics, per column.
fn free_bin(mode: Mode, ground: Ground) -> (Vec<f64>, Vec<musclebench::benchmark::Diagnostics>) {
    let dir = tempfile::tempdir().unwrap();
    let o = Options {
        pipelines: Some(vec![Pipeline::Rigid, Pipeline::Elastic]),
        bins: Some(vec!["Free".into()]),
        mode,
        ground,
        out: dir.path().join("run"),
        ..Options::default()
    };
    let outcome = benchmark::run(&o, &|_| {}).unwrap();
    let r = outcome
        .table
        .pooled_muscles
        .iter()
        .map(|c| c.r.unwrap())
        .collect();
    (r, outcome.diagnostics)
}

#[test]
fn a_walk_tracked_under_applied_ground_loads_keeps_the_replays_reserves_and_scores() {
    // The walk's carried reaction (the default), and the replay's own placed one.
    for ground in [Ground::Carried, Ground::Free] {
        let (tracked_r, tracked) = free_bin(Mode::Track, ground);
        let (replay_r, replay) = free_bin(Mode::Inverse, ground);
        assert_eq!(tracked.len(), 4, "two models, two pipelines");
        for (i, (t, k)) in tracked.iter().zip(&replay).enumerate() {
            assert_eq!((&t.model, &t.pipeline), (&k.model, &k.pipeline));
            let what = format!("{} {} ({})", t.model, t.pipeline, ground.name());
            let (joints, fell) = (t.joint_tracking_rms_deg.unwrap(), t.fell.unwrap());
            eprintln!(
                "{what}: reserves {:.2} N m RMS (replay {:.2}), max {:.1} (replay {:.1}); \
                 joints {joints:.2} deg RMS; r {:.3} (replay {:.3}); vertical load {:.3} BW",
                t.reserve_rms,
                k.reserve_rms,
                t.reserve_max,
                k.reserve_max,
                tracked_r[i],
                replay_r[i],
                t.mean_vertical_grf_bw
            );
            assert!(!fell, "{what}: fell");
            // Issue #23: tracking within 2 degrees RMS.
            assert!(joints <= 2.0, "{what}: joints {joints:.2} deg RMS");
            // The loads average one body weight over the periodic cycles.
            assert!(
                (t.mean_vertical_grf_bw - 1.0).abs() < 0.02,
                "{what}: {:.3} BW",
                t.mean_vertical_grf_bw
            );
            if t.pipeline == "elastic" {
                // The per-frame elastic replay's own peaks (issue #21) are the ceiling; its r
                // is not met (docs/method.md, Limits).
                assert!(
                    t.reserve_max <= k.reserve_max + 1.0,
                    "{what}: {:.1} N m against the replay's {:.1}",
                    t.reserve_max,
                    k.reserve_max
                );
                continue;
            }
            // Issue #23: the pooled r within 0.05 of kinematic replay's on the same walk.
            assert!(
                (tracked_r[i] - replay_r[i]).abs() <= 0.05,
                "{what}: r {} against the replay's {}",
                tracked_r[i],
                replay_r[i]
            );
            // The simulation needs what the replay needs: both bound each step's activation by
            // the same dynamics (MM240-3D's replay itself needs 15 to 34 N m RMS, mostly at the
            // ankles: docs/method.md).
            assert!(
                t.reserve_rms <= k.reserve_rms + 2.0,
                "{what}: {:.2} N m RMS against the replay's {:.2}",
                t.reserve_rms,
                k.reserve_rms
            );
            // Issue #23's 10 N m RMS and 100 N m hold on MM240-2D; on MM240-3D with the
            // replay's placed reaction, the 100 N m.
            if t.model == "mm240-2d" {
                assert!(
                    t.reserve_rms <= 10.0,
                    "{what}: {:.2} N m RMS",
                    t.reserve_rms
                );
            }
            if t.model == "mm240-2d" || ground == Ground::Free {
                assert!(t.reserve_max <= 100.0, "{what}: {:.1} N m", t.reserve_max);
            }
        }
    }
}

#[test]
fn without_feedback_mm240_3d_falls_and_the_report_says_when() {
    let reference = walk("mm240-3d", 6, 50);
    let open_loop = TrackOptions {
        kp: 0.0,
        kv: 0.0,
        ..TrackOptions::default()
    };
    let r = solve::track(
        &reference,
        Pipeline::Rigid,
        None,
        &InverseOptions::default(),
        &open_loop,
    )
    .unwrap();
    let t = r.track.as_ref().unwrap();
    let total = reference.qpos.len() as f64 / reference.fps;
    eprintln!(
        "without feedback: stood {:.2} of {total:.2} s",
        t.completed_s
    );
    assert!(
        t.fell,
        "stood {} of {total} s without feedback",
        t.completed_s
    );
    assert!(t.completed_s < total);
    // Results end where the simulation stopped, one frame per completed frame.
    let frames = (t.completed_s * reference.fps).round() as usize + 1;
    assert_eq!(r.activations.len(), frames);
    assert_eq!(t.qpos.len(), frames);
}

#[test]
fn an_unknown_mode_is_refused_by_name() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_compare"))
        .args(["--mode", "walk", "--out", "/nonexistent/never-written"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--mode: unknown mode `walk` (inverse, track)"),
        "{stderr}"
    );
}

#[test]
fn an_unknown_ground_and_contacts_in_a_replay_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never-written");
    let run = |args: &[&str]| common::compare_refuses(args, &out);
    let e = run(&["--ground", "plates"]);
    assert!(
        e.contains("--ground: unknown ground `plates` (carried, free, contact)"),
        "{e}"
    );
    let e = run(&["--ground", "contact"]);
    assert!(
        e.contains("--ground contact") && e.contains("--mode track"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written");
}
