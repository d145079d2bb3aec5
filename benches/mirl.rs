//! Imitation environments (`cargo bench --bench mirl`, and `--features rl` for the PPO update):
//! environment steps per second on MM240-2D along the Free-bin walk, rigid and elastic, on one
//! and on two threads (16 environments, random excitations; best of alternating rounds, as
//! noise on a shared machine only slows a round down), and with `rl` the wall time of one PPO
//! update (16 environments x 64 steps, then 10 epochs of 4 minibatches), split into its
//! rollout and its gradient steps.

use std::sync::Arc;
use std::time::Instant;

use musclebench::mirl::env::SplitMix;
use musclebench::mirl::{EnvOptions, RewardConfig, RewardKind, Shared, VecEnv};
use musclebench::{models, sim::Model};

const ENVS: usize = 16;

fn steps_per_second(shared: &Arc<Shared>, threads: usize, steps: usize) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut v = VecEnv::new(Arc::clone(shared), ENVS, 3).unwrap();
        let mut g = SplitMix(9);
        let mut ended = Vec::new();
        let a: Vec<f64> = (0..ENVS * v.action_size)
            .map(|_| 0.3 * (g.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
            .collect();
        let t = Instant::now();
        for _ in 0..steps {
            v.step(&a, &mut ended).unwrap();
        }
        (steps * ENVS) as f64 / t.elapsed().as_secs_f64()
    })
}

fn main() {
    let model = Model::from_file(models::resolve("mm240-2d").unwrap()).unwrap();
    let reference = musclebench::mirl::reference::load("schwartz2008:Free", &model, 2).unwrap();
    for elastic in [false, true] {
        let mut options = EnvOptions::new(RewardConfig::paper(RewardKind::MuscleMimic));
        options.elastic = elastic;
        let millard = elastic.then(|| musclebench::solve::ElasticMuscles::of(&model).unwrap().0);
        let shared = Shared::new(reference.clone(), millard, options).unwrap();
        let steps = if elastic { 4 } else { 20 };
        let (mut one, mut two) = (0.0f64, 0.0f64);
        for _ in 0..5 {
            one = one.max(steps_per_second(&shared, 1, steps));
            two = two.max(steps_per_second(&shared, 2, steps));
        }
        let what = if elastic { "elastic" } else { "rigid" };
        println!(
            "mm240-2d {what:7} env steps/s: 1 thread {one:8.0}, 2 threads {two:8.0} ({:.2}x); \
             one step = {:.0} ms of simulation",
            two / one,
            1e3 / reference.fps
        );
    }
    #[cfg(feature = "rl")]
    {
        use musclebench::mirl::ppo::{Ppo, PpoConfig};
        let options = EnvOptions::new(RewardConfig::paper(RewardKind::MuscleMimic));
        let shared = Shared::new(reference.clone(), None, options).unwrap();
        let mut v = VecEnv::new(Arc::clone(&shared), ENVS, 1).unwrap();
        let config = PpoConfig {
            steps_per_env: 64,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(v.obs_size, v.action_size, config).unwrap();
        ppo.update(&mut v).unwrap();
        let rollout =
            ENVS as f64 * 64.0 / steps_per_second(&shared, rayon::current_num_threads(), 64);
        let t = Instant::now();
        let s = ppo.update(&mut v).unwrap();
        let total = t.elapsed().as_secs_f64();
        println!(
            "PPO update ({ENVS} envs x 64 steps, 10 epochs x 4 minibatches, obs {} -> {} muscles): \
             {total:.2} s, of which about {rollout:.2} s stepping the environments and {:.2} s \
             the networks ({} episodes ended)",
            v.obs_size,
            v.action_size,
            total - rollout,
            s.episodes
        );
    }
}
