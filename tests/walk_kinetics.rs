//! Walks the ground can carry (`retarget::carry`), checked with libmujoco's own inverse
//! dynamics and foot geometry rather than the QP's report, and the default benchmark's
//! diagnostics read back from a real run.

use musclebench::benchmark::{self, Options};
use musclebench::models;
use musclebench::retarget::{self, ground::Feet};
use musclebench::sim::Model;

const G: f64 = 9.81;

fn model(name: &str) -> Model {
    Model::from_file(models::resolve(name).unwrap()).unwrap()
}

#[test]
fn a_walked_stride_never_asks_the_ground_to_pull_or_sink_on_either_model() {
    let source = model("mm240-3d");
    let weights = retarget::fit::read_match(retarget::fit::DEFAULT_MATCH, "default").unwrap();
    for name in ["mm240-2d", "mm240-3d"] {
        let target = model(name);
        // The root's up translation: world z (a free joint's third dof, or pelvis_ty).
        let up = match target.index().joint("root") {
            Some(j) => target.index().joints[j].dof_adr + 2,
            None => target.index().joints[target.index().joint("pelvis_ty").unwrap()].dof_adr,
        };
        for bin in ["Very Slow", "Very Fast"] {
            let data = retarget::dataset_bin(&format!("schwartz2008:{bin}")).unwrap();
            let r = retarget::walk_reference(&source, &target, &data, 1, 100, &weights).unwrap();
            let mass = target.total_mass();
            let feet = Feet::of(&target);
            let mut d = target.make_data();
            let mut tau = vec![0.0; target.nv()];
            for k in 0..r.qpos.len() {
                // Newton on the whole body: the root's up force is m (a_z + g).
                d.inverse_unconstrained(&r.qpos[k], &r.qvel[k], &r.qacc[k], &mut tau)
                    .unwrap();
                assert!(
                    tau[up] / mass - G >= -G - 1e-6,
                    "{name} {bin} frame {k}: COM acceleration {:.2} m/s^2",
                    tau[up] / mass - G
                );
                d.set_pose(&r.qpos[k]).unwrap();
                let (right, left) = feet.lowest(&d);
                assert!(
                    right.min(left) >= -0.002 - 1e-6,
                    "{name} {bin} frame {k}: a foot {:.1} mm into the ground",
                    -1e3 * right.min(left)
                );
            }
        }
    }
}

#[test]
fn the_default_benchmarks_walks_leave_small_root_residuals() {
    // The default run's models, bins and pipelines, two cycles: the diagnostics it writes. Under
    // the carried reaction both pipelines balance the root alike.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = Options {
        cycles: 2,
        out: out.clone(),
        ..Options::default()
    };
    benchmark::run(&o, &|_| {}).unwrap();
    let text = std::fs::read_to_string(out.join("diagnostics.json")).unwrap();
    let all: serde_json::Value = serde_json::from_str(&text).unwrap();
    let all = all.as_array().unwrap();
    assert_eq!(all.len(), 20, "two models, five bins, two pipelines");
    for d in all {
        let what = format!("{} {} {}", d["model"], d["pipeline"], d["bin"]);
        let residual = d["residual_force_rms_bw"].as_f64().unwrap();
        let acc = d["min_com_acceleration"].as_f64().unwrap();
        assert!(residual <= 0.03, "{what}: root residual {residual:.3} BW");
        assert!(acc >= -G, "{what}: COM acceleration {acc:.2} m/s^2");
    }
}

#[test]
fn angles_no_ground_reaction_can_carry_are_refused_naming_the_bin() {
    // Schwartz 2008's Free angles played at four times the bin's cadence: the accelerations
    // grow sixteenfold, and the pelvis's pitch and roll need moments that no centre of pressure
    // under the feet supplies (a synthetic bad input built from real angles).
    let source = model("mm240-3d");
    let weights = retarget::fit::read_match(retarget::fit::DEFAULT_MATCH, "default").unwrap();
    let mut bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let mut gait = bin.gait.unwrap();
    gait.cadence *= 4.0;
    bin.gait = Some(gait);
    let e = retarget::walk_reference(&source, &model("mm240-3d"), &bin, 1, 100, &weights)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("speed bin `Free`:")
            && e.contains("% of body weight RMS")
            && !e.contains('\n'),
        "{e}"
    );
    // The bin as recorded is walked.
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    retarget::walk_reference(&source, &model("mm240-3d"), &bin, 1, 100, &weights).unwrap();
}
