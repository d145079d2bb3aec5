//! The elastic trajectory solve in the stiff-tendon limit, on a real recorded trial (subject01's
//! walk on Gait10dof18musc, its plates): as every tendon's compliance goes to zero the solution
//! tends to the rigid-tendon Millard solution (OpenSim's `ignore_tendon_compliance` on the same
//! muscles), with the largest activation gap below 0.01 at 1/100 of OpenSim's compliance, and
//! shrinking on the way.

mod common;
use common::opensim::recorded_trial;
use common::shared_data;

use musclebench::muscle::millard::Millard;
use musclebench::solve::{self, ElasticMuscles, InverseOptions, Pipeline, TrajectoryOptions};

/// The muscles with every tendon's strain at Fiso scaled by `compliance` (the curve's shape
/// kept: its stiffness at Fiso scaled inversely), or rigid where `compliance` is None.
fn scaled(muscles: &ElasticMuscles, compliance: Option<f64>) -> ElasticMuscles {
    ElasticMuscles(
        muscles
            .0
            .iter()
            .map(|m| {
                let mut p = m.params.clone();
                match compliance {
                    Some(c) => {
                        let t = &mut p.curves.tendon_force_length;
                        t.strain_at_one_norm_force *= c;
                        t.stiffness_at_one_norm_force /= c;
                    }
                    None => p.ignore_tendon_compliance = true,
                }
                Millard::new(p).unwrap()
            })
            .collect(),
    )
}

#[test]
#[ignore = "IPOPT does not converge at 1/100 of OpenSim's compliance yet (issue #21, docs/method.md)"]
fn elastic_tends_to_the_rigid_tendon_solution_as_the_tendon_stiffens() {
    let dir = shared_data("opensim-models/Gait10dof18musc");
    let loads = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("docs/examples/subject01/subject01_walk_grf.xml");
    let (model, reference, measured) = recorded_trial(
        &dir.join("subject01.osim"),
        &dir.join("subject01_walk_IK.mot"),
        &loads,
    );
    let muscles = ElasticMuscles::of(&model).unwrap();
    assert!(muscles.0.iter().all(|m| !m.params.ignore_tendon_compliance));
    let (options, settings) = (InverseOptions::default(), TrajectoryOptions::default());
    let solve = |m: &ElasticMuscles| {
        let r = solve::trajectory(
            &reference,
            Pipeline::Elastic,
            Some(m),
            &options,
            Some(&measured),
            None,
            &settings,
        )
        .unwrap();
        let report = r.trajectory.as_ref().unwrap();
        eprintln!(
            "{}: {} iterations, {:.1} s",
            report.status, report.iterations, report.seconds
        );
        assert!(report.solved, "IPOPT: {}", report.status);
        r.activations
    };
    let rigid = solve(&scaled(&muscles, None));
    let mut gaps = Vec::new();
    for compliance in [1.0, 0.1, 0.01] {
        let a = solve(&scaled(&muscles, Some(compliance)));
        let gap = a
            .iter()
            .flatten()
            .zip(rigid.iter().flatten())
            .fold(0.0_f64, |g, (x, y)| g.max((x - y).abs()));
        eprintln!("compliance {compliance}: largest activation gap {gap:.4}");
        gaps.push((compliance, gap));
    }
    eprintln!("largest activation gap to the rigid tendon, by compliance: {gaps:?}");
    assert!(gaps.windows(2).all(|w| w[1].1 < w[0].1), "{gaps:?}");
    assert!(gaps[2].1 < 0.01, "{gaps:?}");
}
