//! Scoring a real OpenSim walk (Gait10dof18musc subject01: IK kinematics, cycles cut at heel
//! strikes from its GRF) against the Schwartz 2008 norms: healthy walking kinematics agree
//! closely in shape with normative data, which is what this checks.

use std::path::{Path, PathBuf};

use musclebench::emg::gait::{StrikeSettings, heel_strikes};
use musclebench::io::schwartz2008;
use musclebench::score::{map::ChannelMap, rollout, table};

fn gait10() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/opensim-models/Gait10dof18musc")
}

#[test]
fn an_opensim_walk_correlates_with_the_norms() {
    let grf = opensim_convert::Storage::read(gait10().join("subject01_walk_grf.mot")).unwrap();
    let strikes = heel_strikes(
        "right GRF",
        &grf.time,
        grf.column("ground_force_vy").unwrap(),
        &StrikeSettings::default(),
    )
    .unwrap();
    // gait10dof18musc's knee is negative in flexion: a map file says so.
    let dir = tempfile::tempdir().unwrap();
    let map_file = dir.path().join("gait10dof.toml");
    std::fs::write(
        &map_file,
        "[joints]\n\"Hip Flex/Extension\" = { coordinate = \"hip_flexion_r\" }\n\
         \"Knee Flex/Extension\" = { coordinate = \"knee_angle_r\", sign = -1.0 }\n\
         \"Ankle Dorsi/Plantarflexion\" = { coordinate = \"ankle_angle_r\" }\n",
    )
    .unwrap();
    let map = ChannelMap::read(&map_file).unwrap();
    let walk = rollout::read_storage(
        &gait10().join("subject01_walk_IK.mot"),
        "subject01",
        &map,
        "Free",
        &strikes,
    )
    .unwrap();
    let human = schwartz2008::load().unwrap();
    let t = table::score(&human.bins, &[walk], &map).unwrap();
    for row in &t.rows {
        let c = row.pooled[0];
        eprintln!("{}: RMSE {:?} deg, r {:?}", row.channel, c.rmse, c.r);
        assert_eq!(c.n, 51, "only the Free bin is matched");
    }
    let r = |ch: &str| t.rows.iter().find(|x| x.channel == ch).unwrap().pooled[0];
    assert!(r("Hip Flex/Extension").r.unwrap() > 0.9);
    assert!(r("Knee Flex/Extension").r.unwrap() > 0.9);
    assert!(r("Knee Flex/Extension").rmse.unwrap() < 15.0);
    // The other four bins are reported as missing, not silently dropped.
    assert_eq!(
        t.warnings
            .iter()
            .filter(|w| w.contains("has no speed bin"))
            .count(),
        4
    );
}

#[test]
fn a_recording_without_two_strikes_is_refused() {
    let map = ChannelMap::builtin_for("schwartz2008").unwrap();
    let e = rollout::read_storage(
        &gait10().join("subject01_walk_IK.mot"),
        "x",
        &map,
        "Free",
        &[0.7],
    )
    .unwrap_err();
    assert!(e.to_string().contains("fewer than two heel strikes"), "{e}");
}

#[test]
fn compare_score_cuts_a_mot_at_grf_strikes_and_asks_for_them_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("gait10dof.toml");
    std::fs::write(
        &map,
        "[joints]\n\"Knee Flex/Extension\" = { coordinate = \"knee_angle_r\", sign = -1.0 }\n",
    )
    .unwrap();
    let ik = gait10().join("subject01_walk_IK.mot");
    let grf = gait10().join("subject01_walk_grf.mot");
    let out = dir.path().join("walk");
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_compare"))
            .args(args)
            .output()
            .unwrap()
    };
    let o = run(&[
        "score",
        "--model",
        ik.to_str().unwrap(),
        "--grf",
        grf.to_str().unwrap(),
        "--map",
        map.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let knee = &json["rows"][0];
    assert_eq!(knee["channel"], "Knee Flex/Extension");
    assert!(knee["pooled"][0]["r"].as_f64().unwrap() > 0.9, "{knee}");
    let o = run(&[
        "score",
        "--model",
        ik.to_str().unwrap(),
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("needs --grf"));
}
