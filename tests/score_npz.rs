//! Scoring MuscleMimic / LocoMuJoCo trajectory rollouts (.npz): walks built from each Schwartz
//! 2008 bin (so right heel strike is at the start of every cycle by construction, at that bin's
//! speed) must be cut near those strikes and binned back to the bin they came from.

use musclebench::io::schwartz2008;
use musclebench::retarget::{self, fit};
use musclebench::score::{map::ChannelMap, rollout_npz};
use musclebench::{models, sim::Model};

fn model(name: &str) -> Model {
    Model::from_file(models::resolve(name).unwrap()).unwrap()
}

#[test]
fn walks_from_each_bin_are_cut_at_their_strikes_and_binned_by_speed() {
    let m = model("mm240-3d");
    let w = fit::read_match(fit::DEFAULT_MATCH, "default").unwrap();
    let human = schwartz2008::load().unwrap().bins;
    let map = ChannelMap::builtin_for("schwartz2008").unwrap();
    let dir = tempfile::tempdir().unwrap();
    for bin in &human {
        let r = retarget::walk_reference(&m, &m, bin, 3, 100, &w).unwrap();
        let path = dir.path().join("walk.npz");
        let _ = std::fs::remove_file(&path);
        retarget::npz::write_npz(std::slice::from_ref(&r), &path, false).unwrap();
        let roll = rollout_npz::read_npz(&path, "walk", &map, None, &human).unwrap();
        let bins: Vec<&String> = roll.bins.keys().collect();
        assert_eq!(bins, [&bin.name], "the {} walk", bin.name);
        let wf = &roll.bins[&bin.name];
        // Three cycles from 0: strikes near frames 100 and 200 give 1 to 2 whole cycles.
        let knee = &wf.cycles["knee_angle_r"];
        assert!(!knee.is_empty() && knee.len() <= 2, "{} cycles", knee.len());
        // The walk's own knee at 0..100 % (frames 100..200 of the reference): the cut may
        // start a few percent off heel strike (Zeni et al. 2008 put it within ~20 ms), so the
        // cycle agrees with it in shape and to within a few degrees.
        let adr = m.index().joints[m.index().joint("knee_angle_r").unwrap()].qpos_adr;
        let own: Vec<f64> = (0..=100).map(|k| r.qpos[100 + k % 100][adr]).collect();
        let cut = &knee[0];
        let rms = (own
            .iter()
            .zip(cut)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / 101.0)
            .sqrt()
            .to_degrees();
        assert!(
            rms < 6.0,
            "{}: knee {rms:.2} deg RMS from the walk",
            bin.name
        );
    }
}

#[test]
fn an_npz_without_progression_or_bodies_is_refused_with_the_file() {
    let m = model("mm240-2d");
    let w = fit::read_match(fit::DEFAULT_MATCH, "default").unwrap();
    let human = schwartz2008::load().unwrap().bins;
    let map = ChannelMap::builtin_for("schwartz2008").unwrap();
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let mut r = retarget::walk_reference(&model("mm240-3d"), &m, &bin, 2, 50, &w).unwrap();
    // Walking in place: the pelvis's forward coordinate held.
    let idx = m.index();
    let tx = idx.joints[idx.joint("pelvis_tx").unwrap()].qpos_adr;
    for q in r.qpos.iter_mut() {
        q[tx] = 0.0;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("in_place.npz");
    retarget::npz::write_npz(std::slice::from_ref(&r), &path, false).unwrap();
    let e = rollout_npz::read_npz(&path, "x", &map, None, &human)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("in_place.npz") && e.contains("direction of walking"),
        "{e}"
    );
    let path = dir.path().join("not_a_trajectory.npz");
    musclebench::io::npz::write(
        &path,
        &[("x", musclebench::io::npz::NpyArray::scalar_f64(1.0))],
        false,
    )
    .unwrap();
    let e = rollout_npz::read_npz(&path, "x", &map, None, &human)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("not_a_trajectory.npz") && e.contains("joint_names"),
        "{e}"
    );
}
