//! `mirl`: the imitation environment on MM240-2D along a retargeted walk, checked against
//! closed forms (rewards at and near the reference), finite differences (relative site
//! velocities), libmujoco's own integration, the termination bounds, and thread-count
//! independence.

use std::sync::Arc;

use musclebench::mirl::env::SplitMix;
use musclebench::mirl::sites::{RelativeSite, SiteProbe};
use musclebench::mirl::{
    EnvOptions, EpisodeStats, ImitationEnv, RewardConfig, RewardKind, Shared, VecEnv,
};
use musclebench::models;
use musclebench::retarget::{self, Reference};
use musclebench::sim::{JointKind, Model};

fn walk() -> Reference {
    let bin = retarget::dataset_bin("schwartz2008:Free").unwrap();
    let source = Model::from_file(models::resolve("mm240-3d").unwrap()).unwrap();
    let target = Model::from_file(models::resolve("mm240-2d").unwrap()).unwrap();
    let weights = retarget::fit::read_match(retarget::fit::DEFAULT_MATCH, "default").unwrap();
    retarget::walk_reference(&source, &target, &bin, 1, 50, &weights).unwrap()
}

fn shared(reference: &Reference, kind: RewardKind, elastic: bool) -> Arc<Shared> {
    let mut options = EnvOptions::new(RewardConfig::paper(kind));
    options.elastic = elastic;
    let millard = elastic.then(|| {
        musclebench::solve::ElasticMuscles::of(&reference.model)
            .unwrap()
            .0
    });
    Shared::new(reference.clone(), millard, options).unwrap()
}

/// The first hinge that is not part of the root, and its qpos and dof addresses.
fn knee_like(model: &Model) -> (usize, usize) {
    let j = model
        .index()
        .joints
        .iter()
        .find(|j| j.kind == JointKind::Hinge && model.body_frame(j.body).parent != 0)
        .unwrap();
    (j.qpos_adr, j.dof_adr)
}

#[test]
fn rewards_match_their_closed_forms_at_and_near_the_reference() {
    let reference = walk();
    for (kind, total) in [(RewardKind::HyfydyIl, 1.0), (RewardKind::MuscleMimic, 1.21)] {
        let sh = shared(&reference, kind, false);
        let mut env = ImitationEnv::new(Arc::clone(&sh), 1);
        let mut obs = vec![0.0; sh.obs_size];
        env.reset_at(20, &mut obs).unwrap();
        // In the reference's state with no excitation every exponential is 1 and the effort
        // terms 0: the reward is the sum of the positive weights (Table II: 1.00 and 1.21).
        let at = env.evaluate();
        assert!((at.reward - total).abs() < 1e-12, "{kind:?}: {}", at.reward);
        assert_eq!(at.site_error, 0.0);

        // One joint off by 0.1 rad, nothing else changed in qpos: the position terms are
        // w exp(-b 0.01) (sum over joints) and w exp(-b 0.01 / N) (mean over N joints).
        let (qadr, _) = knee_like(&reference.model);
        let mut q = reference.qpos[20].clone();
        q[qadr] += 0.1;
        env.set_state(&q, &reference.qvel[20]).unwrap();
        env.evaluate();
        let c = env.contributions()[0];
        let n_joints = reference
            .model
            .index()
            .joints
            .iter()
            .filter(|j| reference.model.body_frame(j.body).parent != 0)
            .map(|j| j.kind.nv())
            .sum::<usize>() as f64;
        let expected = match kind {
            RewardKind::HyfydyIl => 0.6 * (-0.01f64).exp(), // beta_pos = 1
            RewardKind::MuscleMimic => 0.1 * (-10.0 * 0.01 / n_joints).exp(),
        };
        assert!((c - expected).abs() < 1e-12, "{kind:?}: {c} vs {expected}");
    }
}

/// A step spans exactly one reference frame, in MuJoCo steps no longer than the model's own.
#[test]
fn steps_keep_time_with_the_reference() {
    let reference = walk();
    let sh = shared(&reference, RewardKind::HyfydyIl, false);
    let h = sh.model.timestep();
    assert!((sh.substeps as f64 * h - 1.0 / reference.fps).abs() < 1e-12);
    assert!(h <= reference.model.timestep() + 1e-15);
    let mut env = ImitationEnv::new(Arc::clone(&sh), 3);
    let mut obs = vec![0.0; sh.obs_size];
    env.reset_at(7, &mut obs).unwrap();
    let t0 = env.data().time();
    env.step(&vec![0.1; sh.muscles.len()], &mut obs).unwrap();
    assert!((env.data().time() - t0 - 1.0 / reference.fps).abs() < 1e-12);
    assert_eq!(env.frame(), 8);
}

#[test]
fn relative_site_velocities_are_the_derivatives_of_relative_poses() {
    let reference = walk();
    let model = &reference.model;
    let mut probe = SiteProbe::new(model).unwrap();
    let n = probe.sites.len() - 1;
    let (q, v) = (&reference.qpos[10], &reference.qvel[10]);
    let mut data = model.make_data();
    data.set_kinematics(q, v).unwrap();
    let mut now = vec![RelativeSite::default(); n];
    probe.measure(&data, &mut now);
    let h = 1e-6;
    let mut at = |dt: f64| {
        let qh = data.integrate_pos(q, v, dt).unwrap();
        let mut d = model.make_data();
        d.set_kinematics(&qh, v).unwrap();
        let mut s = vec![RelativeSite::default(); n];
        probe.measure(&d, &mut s);
        s
    };
    let (ahead, behind) = (at(h), at(-h));
    for k in 0..n {
        for i in 0..3 {
            let fd = (ahead[k].pos[i] - behind[k].pos[i]) / (2.0 * h);
            assert!(
                (fd - now[k].lin_vel[i]).abs() < 1e-6,
                "site {k} axis {i}: {fd} vs {}",
                now[k].lin_vel[i]
            );
        }
        // Angular velocity in the pelvis frame: R' R^T = skew(w) with R the relative rotation.
        let (ra, rb, r) = (&ahead[k].rot, &behind[k].rot, &now[k].rot);
        let d = |i: usize, j: usize| (ra[3 * i + j] - rb[3 * i + j]) / (2.0 * h);
        let m = |i: usize, j: usize| (0..3).map(|l| d(i, l) * r[3 * j + l]).sum::<f64>();
        let w = [m(2, 1), m(0, 2), m(1, 0)];
        for (i, (fd, got)) in w.iter().zip(now[k].ang_vel).enumerate() {
            assert!((fd - got).abs() < 1e-6, "site {k} axis {i}: {fd} vs {got}");
        }
    }
}

#[test]
fn episodes_end_on_the_pelvis_bound_and_on_non_finite_physics() {
    let reference = walk();
    let sh = shared(&reference, RewardKind::MuscleMimic, false);
    let mut env = ImitationEnv::new(Arc::clone(&sh), 2);
    let mut obs = vec![0.0; sh.obs_size];
    let action = vec![0.0; sh.muscles.len()];
    let idx = reference.model.index();
    let forward = idx.joints[idx.joint("pelvis_tx").unwrap()].qpos_adr;
    for (shift, ends) in [(0.5, false), (1.1, true)] {
        env.reset_at(20, &mut obs).unwrap();
        let mut q = reference.qpos[20].clone();
        q[forward] += shift;
        env.set_state(&q, &reference.qvel[20]).unwrap();
        let info = env.step(&action, &mut obs).unwrap();
        assert_eq!(info.terminated, ends, "shift {shift}: {info:?}");
        assert!(!info.non_finite);
    }
    // A state MuJoCo cannot integrate: the episode ends and says why.
    env.reset_at(20, &mut obs).unwrap();
    let v = vec![1e12; reference.model.nv()];
    env.set_state(&reference.qpos[20], &v).unwrap();
    let info = env.step(&action, &mut obs).unwrap();
    assert!(info.terminated && info.non_finite, "{info:?}");

    // Bad actions: a clear error naming the muscle, not a silent clamp.
    env.reset_at(20, &mut obs).unwrap();
    let mut bad = action.clone();
    bad[3] = f64::NAN;
    let e = env.step(&bad, &mut obs).unwrap_err().to_string();
    let name = &reference.model.index().actuators[sh.muscles[3]].name;
    assert!(e.contains(name.as_str()), "{e}");
    assert!(env.step(&action[1..], &mut obs).is_err());
}

/// A run of steps under random excitations, as rows of bits.
fn run(sh: &Arc<Shared>, threads: usize) -> (Vec<u64>, Vec<EpisodeStats>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut v = VecEnv::new(Arc::clone(sh), 4, 7).unwrap();
        let mut g = SplitMix(3);
        let mut ended = Vec::new();
        let mut bits = Vec::new();
        for _ in 0..6 {
            let a: Vec<f64> = (0..v.len() * v.action_size)
                .map(|_| (g.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
                .collect();
            v.step(&a, &mut ended).unwrap();
            bits.extend(v.obs.iter().chain(&v.rewards).map(|x| x.to_bits()));
        }
        (bits, ended)
    })
}

#[test]
fn many_environments_give_the_same_bits_on_one_and_two_threads() {
    let reference = walk();
    let sh = shared(&reference, RewardKind::HyfydyIl, false);
    let (one, ended_one) = run(&sh, 1);
    let (two, ended_two) = run(&sh, 2);
    assert_eq!(one, two);
    assert_eq!(ended_one, ended_two);
    assert!(one.iter().all(|b| f64::from_bits(*b).is_finite()));
}

/// `elastic`: the Millard muscles start in equilibrium with the reference's paths at their
/// minimum activation, and the observation reports those tendon forces; a step runs.
#[test]
fn elastic_muscles_start_in_equilibrium_and_step() {
    let reference = walk();
    let sh = shared(&reference, RewardKind::HyfydyIl, true);
    let millard = musclebench::solve::ElasticMuscles::of(&reference.model)
        .unwrap()
        .0;
    let mut env = ImitationEnv::new(Arc::clone(&sh), 5);
    let mut obs = vec![0.0; sh.obs_size];
    env.reset_at(10, &mut obs).unwrap();
    let mut data = reference.model.make_data();
    data.set_kinematics(&reference.qpos[10], &reference.qvel[10])
        .unwrap();
    let idx = reference.model.index();
    let base = sh.muscle_offset();
    for (m, &a) in sh.muscles.iter().enumerate().step_by(37) {
        let o = idx.actuators[a].output;
        let (l, v) = (data.mtu_lengths()[o], data.mtu_velocities()[o]);
        let mu = &millard[m];
        let eq = mu.equilibrium(mu.min_activation, l, v).unwrap();
        let fiso = mu.params.max_isometric_force;
        assert_eq!(obs[base + 4 * m], l);
        assert!(
            (obs[base + 4 * m + 2] - eq.tendon_force / fiso).abs() < 1e-12,
            "{}: {} vs {} (v {v} obs {})",
            mu.params.name,
            obs[base + 4 * m + 2],
            eq.tendon_force / fiso,
            obs[base + 4 * m + 1]
        );
        assert_eq!(obs[base + 4 * m + 3], mu.min_activation);
    }
    let info = env.step(&vec![0.2; sh.muscles.len()], &mut obs).unwrap();
    assert!(!info.non_finite && info.reward.is_finite(), "{info:?}");
}

#[test]
fn reward_files_override_terms_and_name_their_mistakes() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.toml");
    std::fs::write(
        &good,
        "[musclemimic]\nsite_pos = { beta = 50.0, weight = 0.3 }\n",
    )
    .unwrap();
    let c = RewardConfig::read(&good, RewardKind::MuscleMimic).unwrap();
    assert_eq!((c.terms[4].beta, c.terms[4].weight), (50.0, 0.3));
    assert_eq!((c.terms[0].beta, c.terms[0].weight), (10.0, 0.1));
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[hyfydy-il]\nposition = { beta = 1.0, weight = 0.6 }\n",
    )
    .unwrap();
    let e = RewardConfig::read(&bad, RewardKind::HyfydyIl)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.toml") && e.contains("position"), "{e}");
    // A misspelt section would leave the defaults in force without a word.
    let typo = dir.path().join("typo.toml");
    std::fs::write(
        &typo,
        "[hyfydy_il]
velocity = { beta = 1.0, weight = 0.6 }
",
    )
    .unwrap();
    let e = RewardConfig::read(&typo, RewardKind::HyfydyIl)
        .unwrap_err()
        .to_string();
    assert!(e.contains("typo.toml") && e.contains("[hyfydy_il]"), "{e}");
}

/// A trajectory `.npz` of one model read onto another: refused, naming the file and the first
/// joint that differs; read onto its own model it gives back the reference's frames.
#[test]
fn a_reference_of_another_model_is_refused() {
    let reference = walk();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("walk_2d.npz");
    retarget::npz::write_npz(std::slice::from_ref(&reference), &path, false).unwrap();
    let own = musclebench::mirl::reference::read_npz(&path, &reference.model, 0).unwrap();
    assert_eq!(own.qpos.len(), reference.qpos.len());
    assert!((own.qpos[10][2] - reference.qpos[10][2]).abs() < 1e-6); // stored as f32
    let other = Model::from_file(models::resolve("mm240-3d").unwrap()).unwrap();
    let e = musclebench::mirl::reference::read_npz(&path, &other, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("walk_2d.npz") && e.contains("joint 0"), "{e}");
    assert!(musclebench::mirl::reference::read_npz(&path, &reference.model, 1).is_err());
}

/// After a step the observation describes the new state: the feet's contact forces are the
/// ones libmujoco's forward pass gives at that state (mj_step leaves its contact forces at the
/// state it integrated from; kinematics alone makes new contacts without forces, read back as
/// garbage or NaN).
#[test]
fn observed_contact_forces_are_those_of_the_new_state() {
    let reference = walk();
    let sh = shared(&reference, RewardKind::MuscleMimic, false);
    let mut env = ImitationEnv::new(Arc::clone(&sh), 0);
    let mut obs = vec![0.0; sh.obs_size];
    env.reset_at(0, &mut obs).unwrap();
    let nm = sh.muscles.len();
    let u = vec![0.05; nm];
    let weight = sh.model.total_mass() * 9.81;
    let mut ctrl = vec![0.0; sh.model.nu()];
    for &a in &sh.muscles {
        ctrl[a] = 0.05;
    }
    let mut loaded = 0;
    for frame in 1..=12 {
        let info = env.step(&u, &mut obs).unwrap();
        assert!(!info.terminated, "frame {frame}");
        let d = env.data();
        let mut fresh = sh.model.make_data();
        fresh.set_state(d.qpos(), d.qvel()).unwrap();
        fresh.set_act(d.act()).unwrap();
        fresh.set_ctrl(&ctrl).unwrap();
        fresh.forward();
        let mut want = vec![0.0; sh.feet.len()];
        fresh.contact_force_on(&sh.feet, &mut want);
        let at = sh.muscle_offset() + 4 * nm;
        for (k, w) in want.iter().enumerate() {
            let got = obs[at + k] * weight;
            // The constraint solver's warm start differs: agreement to its tolerance.
            assert!(
                (got - w).abs() < 1e-6 * weight,
                "frame {frame} foot {k}: observed {got} N, libmujoco {w} N"
            );
            loaded += usize::from(*w > 0.05 * weight);
        }
    }
    assert!(
        loaded > 0,
        "no foot carried load: the comparison saw only zeros"
    );
}
