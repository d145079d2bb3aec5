//! Feature `rl`: a PPO policy trained briefly on the synthetic planar leg (tests/mirl_leg)
//! exports to TorchScript that computes what the trained networks compute, from raw
//! observations, and its checkpoint restores them exactly. Whether PPO and SAC learn to
//! track is `cargo bench --features rl --bench mirl_learns` (minutes of training).
#![cfg(feature = "rl")]

mod mirl_leg;

use std::sync::Arc;

use mirl_leg::{Learner, TORCH, leg};
use musclebench::mirl::VecEnv;
use musclebench::mirl::ppo::{Ppo, PpoConfig};
use musclebench::mirl::rollout::LoadedPolicy;

#[test]
fn a_trained_ppo_policy_exports_and_restores_what_it_computes() {
    let _torch = TORCH.lock().unwrap_or_else(|e| e.into_inner());
    let (shared, _) = leg();
    let mut env = VecEnv::new(Arc::clone(&shared), 4, 1).unwrap();
    let config = PpoConfig {
        steps_per_env: 32,
        ..PpoConfig::default()
    };
    let mut ppo = Ppo::new(env.obs_size, env.action_size, config).unwrap();
    for _ in 0..3 {
        Learner::update(&mut ppo, &mut env);
    }

    // The TorchScript export computes what the trained networks compute, from raw
    // observations; a saved checkpoint restores them exactly.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("policy.pt");
    ppo.net.export(&ppo.normalizer, &file).unwrap();
    let loaded = LoadedPolicy::load(&file).unwrap();
    let weights = dir.path().join("checkpoint.safetensors");
    ppo.net.save(&weights).unwrap();
    let mut restored = Ppo::new(env.obs_size, env.action_size, PpoConfig::default()).unwrap();
    restored.net.load(&weights).unwrap();
    restored.normalizer = ppo.normalizer.clone();
    let n = shared.muscles.len();
    for row in env.obs.chunks(env.obs_size).take(4) {
        let (mut a, mut b, mut c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        ppo.act(row, &mut a);
        loaded.act(row, &mut b).unwrap();
        restored.act(row, &mut c);
        for k in 0..n {
            assert!(
                (a[k] - b[k]).abs() < 1e-6,
                "muscle {k}: {} vs {}",
                a[k],
                b[k]
            );
            assert_eq!(a[k], c[k]);
        }
    }
    assert!(
        loaded
            .act(&env.obs[..env.obs_size - 1], &mut vec![0.0; n])
            .is_err()
    );
    std::fs::write(&weights, b"not a checkpoint").unwrap();
    assert!(restored.net.load(&weights).is_err());
}
