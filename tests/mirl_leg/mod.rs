//! Feature `rl`: the synthetic planar leg (tests/data, six muscles, a fixed pelvis) following
//! the hip and knee flexion of Schwartz et al. (2008)'s free-speed walk, for PPO and SAC:
//! a trained policy's joint tracking error must fall below half of a random policy's,
//! measured in the same run, and below 0.1 rad RMS, within 400 updates (410 k steps). The
//! learning runs are `cargo bench --features rl --bench mirl_learns` (minutes);
//! tests/mirl_learns.rs checks what a short training exports.
// Shared by a test and a bench, each of which uses part of it.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::sync::Arc;

use musclebench::io::schwartz2008;
use musclebench::mirl::env::SplitMix;
use musclebench::mirl::ppo::{Ppo, PpoConfig, UpdateStats};
use musclebench::mirl::sac::{Sac, SacConfig};
use musclebench::mirl::{EnvOptions, ImitationEnv, RewardConfig, RewardKind, Shared, VecEnv};
use musclebench::retarget::Reference;
use musclebench::retarget::walk::Periodic;
use musclebench::sim::Model;

pub const CYCLE: usize = 100;

/// Torch's random generator and thread count are global: the two trainings run one at a time,
/// so each repeats bit for bit.
pub static TORCH: std::sync::Mutex<()> = std::sync::Mutex::new(());
/// The tracking bound (rad RMS over the hip and knee), about 5.7 degrees.
pub const BOUND: f64 = 0.1;

/// Two cycles of the recorded hip and knee flexion (Schwartz 2008, "Free" bin means) at 100
/// frames per 1.1 s stride, on the leg model.
pub fn leg_reference() -> Reference {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/synthetic_planar_leg.xml"
    );
    let model = Model::from_file(path).unwrap();
    let data = schwartz2008::load().unwrap();
    let bin = data.bins.iter().find(|b| b.name == "Free").unwrap();
    let hip = Periodic::fit(&bin.angles["Hip Flex/Extension"]);
    let knee = Periodic::fit(&bin.angles["Knee Flex/Extension"]);
    let stride = 1.1;
    let fps = CYCLE as f64 / stride;
    let at = |k: usize| {
        let p = (k % CYCLE) as f64 / CYCLE as f64;
        vec![hip.at(p), knee.at(p).max(0.0)]
    };
    let frames = 2 * CYCLE;
    let qpos: Vec<Vec<f64>> = (0..frames).map(at).collect();
    let diff = |k: usize, d: usize| {
        let (a, b) = (at(k + CYCLE - 1), at(k + 1));
        (b[d] - a[d]) * fps / 2.0
    };
    let qvel: Vec<Vec<f64>> = (0..frames).map(|k| vec![diff(k, 0), diff(k, 1)]).collect();
    Reference {
        model,
        fps,
        cycle_frames: CYCLE,
        qacc: vec![vec![0.0; 2]; frames],
        qpos,
        qvel,
        speed: 0.0,
        stride_time: stride,
        site_rmse: BTreeMap::new(),
        fit_site_rmse: 0.0,
        ground_error: (0.0, 0.0),
        fit_seconds_per_frame: 0.0,
        start: 0.0,
        lab: None,
        carry: None,
        ground: Vec::new(),
    }
}

/// Mean over whole-reference episodes (from frames 0, 50, 100) of the RMS joint error (rad).
pub fn tracking_error(shared: &Arc<Shared>, policy: &mut dyn FnMut(&[f64], &mut [f64])) -> f64 {
    let mut env = ImitationEnv::new(Arc::clone(shared), 11);
    let (mut obs, mut u) = (vec![0.0; shared.obs_size], vec![0.0; shared.muscles.len()]);
    let (mut sum, mut n) = (0.0, 0usize);
    for start in [0, 50, 100] {
        env.reset_at(start, &mut obs).unwrap();
        loop {
            policy(&obs, &mut u);
            let info = env.step(&u, &mut obs).unwrap();
            assert!(!info.non_finite);
            sum += info.joint_rms * info.joint_rms;
            n += 1;
            if info.terminated || info.truncated {
                break;
            }
        }
    }
    (sum / n as f64).sqrt()
}

/// A learner under test.
pub trait Learner {
    fn update(&mut self, env: &mut VecEnv) -> UpdateStats;
    fn act(&self, obs: &[f64], out: &mut [f64]);
}

impl Learner for Ppo {
    fn update(&mut self, env: &mut VecEnv) -> UpdateStats {
        Ppo::update(self, env).unwrap()
    }
    fn act(&self, obs: &[f64], out: &mut [f64]) {
        Ppo::act(self, obs, out)
    }
}

impl Learner for Sac {
    fn update(&mut self, env: &mut VecEnv) -> UpdateStats {
        Sac::update(self, env).unwrap()
    }
    fn act(&self, obs: &[f64], out: &mut [f64]) {
        Sac::act(self, obs, out)
    }
}

/// The leg's environments, and a random policy's tracking error on them.
pub fn leg() -> (Arc<Shared>, f64) {
    let options = EnvOptions::new(RewardConfig::paper(RewardKind::MuscleMimic));
    let shared = Shared::new(leg_reference(), None, options).unwrap();
    let mut g = SplitMix(5);
    let random = tracking_error(&shared, &mut |_, u| {
        u.iter_mut()
            .for_each(|x| *x = (g.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    });
    (shared, random)
}

/// Trains for at most `updates`, checking the deterministic policy every `every` updates
/// (the run is deterministic: seeded, one torch thread), and stops once it is under the
/// bound; asserts the best policy seen is.
pub fn train_until_bound(
    name: &str,
    shared: &Arc<Shared>,
    random: f64,
    learner: &mut dyn Learner,
    env: &mut VecEnv,
    updates: usize,
    every: usize,
) {
    let started = std::time::Instant::now();
    let mut best = f64::INFINITY;
    for _ in 0..updates {
        let s = learner.update(env);
        assert_eq!(s.non_finite_episodes, 0);
        if s.update.is_multiple_of(every) {
            let now = tracking_error(shared, &mut |o, u| learner.act(o, u));
            best = best.min(now);
            eprintln!(
                "{name} update {} steps {} joint rms {now:.3} (random {random:.3}) {:.0} s",
                s.update,
                s.env_steps,
                started.elapsed().as_secs_f64()
            );
            if best < BOUND && best < 0.5 * random {
                break;
            }
        }
    }
    assert!(
        best < BOUND && best < 0.5 * random,
        "{name}: {best:.3} rad RMS against random {random:.3}"
    );
}

/// PPO on the leg until the bound (400 updates at most).
pub fn ppo_learns() {
    let _torch = TORCH.lock().unwrap_or_else(|e| e.into_inner());
    let (shared, random) = leg();
    let mut env = VecEnv::new(Arc::clone(&shared), 16, 1).unwrap();
    let config = PpoConfig {
        steps_per_env: 64,
        ..PpoConfig::default()
    };
    let mut ppo = Ppo::new(env.obs_size, env.action_size, config).unwrap();
    train_until_bound("PPO", &shared, random, &mut ppo, &mut env, 400, 20);
}

/// SAC on the leg until the bound (1,500 updates at most).
pub fn sac_learns() {
    let _torch = TORCH.lock().unwrap_or_else(|e| e.into_inner());
    let (shared, random) = leg();
    let mut env = VecEnv::new(Arc::clone(&shared), 8, 1).unwrap();
    let mut sac = Sac::new(env.obs_size, env.action_size, SacConfig::default()).unwrap();
    // 8 environments x 8 steps and 32 gradient steps per update.
    train_until_bound("SAC", &shared, random, &mut sac, &mut env, 1500, 100);
}
