//! Proximal policy optimisation (Schulman et al. 2017, the clipped objective, with generalised
//! advantage estimation, Schulman et al. 2016) on tch (feature `rl`), over a `VecEnv`.
//! Defaults follow MuscleMimic's (gamma 0.99, lambda 0.95, clip 0.2, learning rate 4e-4;
//! musclemimic.md) at a CPU-sized batch. A truncated episode (the reference's end) bootstraps
//! from the value of the state it ended in; a terminated one does not.

use tch::{Kind, Tensor, nn, nn::OptimizerConfig};

use super::MirlError;
use super::policy::{ActorCritic, Normalizer, excitations, tensor, values};
use super::vec_env::{EpisodeStats, VecEnv};

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Steps per environment per update.
    pub steps_per_env: usize,
    pub epochs: usize,
    pub minibatches: usize,
    pub gamma: f64,
    pub lambda: f64,
    pub clip: f64,
    pub learning_rate: f64,
    pub value_coef: f64,
    pub entropy_coef: f64,
    pub max_grad_norm: f64,
    /// Initial log standard deviation of the actions (u = (a + 1) / 2, so 0.5 u per unit).
    pub init_log_std: f64,
    pub seed: u64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            steps_per_env: 128,
            epochs: 10,
            minibatches: 4,
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            learning_rate: 4e-4,
            value_coef: 0.5,
            entropy_coef: 0.0,
            max_grad_norm: 0.5,
            init_log_std: -1.0,
            seed: 0,
        }
    }
}

/// What one update saw and did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct UpdateStats {
    pub update: usize,
    pub env_steps: usize,
    /// Over the episodes that ended during the update's rollout (none: NaN).
    pub episodes: usize,
    pub mean_return: f64,
    pub mean_length: f64,
    pub mean_site_error: f64,
    pub mean_joint_rms: f64,
    pub non_finite_episodes: usize,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub seconds: f64,
}

impl UpdateStats {
    /// Means over the episodes that ended (NaN where none did); losses NaN, non-finite count 0.
    pub fn summarise(
        update: usize,
        env_steps: usize,
        ended: &[EpisodeStats],
        started: std::time::Instant,
    ) -> UpdateStats {
        let mean_of = |f: &dyn Fn(&EpisodeStats) -> f64| {
            if ended.is_empty() {
                f64::NAN
            } else {
                ended.iter().map(f).sum::<f64>() / ended.len() as f64
            }
        };
        UpdateStats {
            update,
            env_steps,
            episodes: ended.len(),
            mean_return: mean_of(&|s| s.episode_return),
            mean_length: mean_of(&|s| s.length as f64),
            mean_site_error: mean_of(&|s| s.site_error),
            mean_joint_rms: mean_of(&|s| s.joint_rms),
            non_finite_episodes: 0,
            policy_loss: f64::NAN,
            value_loss: f64::NAN,
            seconds: started.elapsed().as_secs_f64(),
        }
    }
}

pub struct Ppo {
    pub net: ActorCritic,
    pub normalizer: Normalizer,
    pub config: PpoConfig,
    opt: nn::Optimizer,
    pub updates: usize,
    pub env_steps: usize,
}

impl Ppo {
    pub fn new(obs_size: usize, action_size: usize, config: PpoConfig) -> Result<Ppo, MirlError> {
        tch::manual_seed(config.seed as i64);
        // One intra-op thread: the reductions then run in one order, so a run repeats bit for
        // bit; the environments take the cores (rayon).
        tch::set_num_threads(1);
        let net = ActorCritic::new(obs_size, action_size, config.init_log_std);
        let opt = nn::Adam::default()
            .build(&net.vs, config.learning_rate)
            .map_err(|e| MirlError::Invalid(format!("optimiser: {e}")))?;
        Ok(Ppo {
            net,
            normalizer: Normalizer::new(obs_size),
            config,
            opt,
            updates: 0,
            env_steps: 0,
        })
    }

    /// The deterministic policy (the Gaussian's mean) for raw observation rows.
    pub fn act(&self, obs: &[f64], out: &mut [f64]) {
        let o = self.net.obs_size as usize;
        let mut n = vec![0f32; obs.len()];
        self.normalizer.apply(obs, &mut n);
        let _g = tch::no_grad_guard();
        let mean = self.net.mean(&tensor(
            &n,
            &[(obs.len() / o) as i64, o as i64],
            self.net.vs.device(),
        ));
        excitations(&values(&mean), out);
    }

    /// Collects `steps_per_env` steps from every environment and takes the PPO epochs on them.
    pub fn update(&mut self, env: &mut VecEnv) -> Result<UpdateStats, MirlError> {
        let started = std::time::Instant::now();
        let c = self.config.clone();
        let (n, t) = (env.len(), c.steps_per_env);
        let (o, a) = (env.obs_size, env.action_size);
        let (ni, oi, ai) = (n as i64, o as i64, a as i64);
        let dev = self.net.vs.device();
        let tensor = |v: &[f32], shape: &[i64]| tensor(v, shape, dev);
        let mut obs = vec![0f32; t * n * o];
        let mut acts = vec![0f32; t * n * a];
        let mut logp = vec![0f32; t * n];
        let mut vals = vec![0f32; (t + 1) * n];
        let mut rews = vec![0f32; t * n];
        let mut dones = vec![0f32; t * n];
        let mut u = vec![0.0; n * a];
        let mut ended: Vec<EpisodeStats> = Vec::new();
        let non_finite_before = env.non_finite_episodes;
        for s in 0..t {
            self.normalizer.update(&env.obs);
            let rows = &mut obs[s * n * o..(s + 1) * n * o];
            self.normalizer.apply(&env.obs, rows);
            let _g = tch::no_grad_guard();
            let x = tensor(rows, &[ni, oi]);
            let mean = self.net.mean(&x);
            let action =
                &mean + Tensor::randn([ni, ai], (Kind::Float, dev)) * self.net.log_std.exp();
            logp[s * n..(s + 1) * n].copy_from_slice(&values(&self.net.log_prob(&mean, &action)));
            vals[s * n..(s + 1) * n].copy_from_slice(&values(&self.net.value(&x)));
            let av = values(&action);
            acts[s * n * a..(s + 1) * n * a].copy_from_slice(&av);
            excitations(&av, &mut u);
            env.step(&u, &mut ended)?;
            for i in 0..n {
                let mut r = env.rewards[i] as f32;
                if env.truncations[i] {
                    let mut last = vec![0f32; o];
                    self.normalizer
                        .apply(&env.final_obs[i * o..(i + 1) * o], &mut last);
                    let v = values(&self.net.value(&tensor(&last, &[1, oi])))[0];
                    r += c.gamma as f32 * v;
                }
                rews[s * n + i] = r;
                dones[s * n + i] = if env.dones[i] { 1.0 } else { 0.0 };
            }
        }
        {
            let mut rows = vec![0f32; n * o];
            self.normalizer.apply(&env.obs, &mut rows);
            let _g = tch::no_grad_guard();
            vals[t * n..].copy_from_slice(&values(&self.net.value(&tensor(&rows, &[ni, oi]))));
        }
        // Generalised advantage estimation.
        let mut adv = vec![0f32; t * n];
        let (g, l) = (c.gamma as f32, c.lambda as f32);
        for i in 0..n {
            let mut run = 0f32;
            for s in (0..t).rev() {
                let k = s * n + i;
                let keep = 1.0 - dones[k];
                let delta = rews[k] + g * vals[k + n] * keep - vals[k];
                run = delta + g * l * keep * run;
                adv[k] = run;
            }
        }
        let ret: Vec<f32> = adv.iter().zip(&vals).map(|(a, v)| a + v).collect();
        let batch = (t * n) as i64;
        let (obs_t, act_t) = (tensor(&obs, &[batch, oi]), tensor(&acts, &[batch, ai]));
        let (logp_t, ret_t) = (tensor(&logp, &[batch]), tensor(&ret, &[batch]));
        let adv_t = tensor(&adv, &[batch]);
        let adv_t = (&adv_t - adv_t.mean(Kind::Float)) / (adv_t.std(true) + 1e-8);
        let size = (batch / c.minibatches.max(1) as i64).max(1);
        let (mut pl, mut vl, mut count) = (0.0, 0.0, 0.0);
        for _ in 0..c.epochs {
            let perm = Tensor::randperm(batch, (Kind::Int64, dev));
            for m in 0..c.minibatches.max(1) as i64 {
                let idx = perm.narrow(0, m * size, size.min(batch - m * size));
                let (x, act) = (obs_t.index_select(0, &idx), act_t.index_select(0, &idx));
                let (old, r, ad) = (
                    logp_t.index_select(0, &idx),
                    ret_t.index_select(0, &idx),
                    adv_t.index_select(0, &idx),
                );
                let mean = self.net.mean(&x);
                let ratio = (self.net.log_prob(&mean, &act) - old).exp();
                let clipped = ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
                let policy = -(&ratio * &ad).min_other(&(clipped * &ad)).mean(Kind::Float);
                let value = (self.net.value(&x) - r).square().mean(Kind::Float);
                let loss = &policy + c.value_coef * &value - c.entropy_coef * self.net.entropy();
                self.opt.backward_step_clip_norm(&loss, c.max_grad_norm);
                pl += f64::try_from(&policy).unwrap_or(f64::NAN);
                vl += f64::try_from(&value).unwrap_or(f64::NAN);
                count += 1.0;
            }
        }
        self.updates += 1;
        self.env_steps += t * n;
        let mut stats = UpdateStats::summarise(self.updates, self.env_steps, &ended, started);
        stats.non_finite_episodes = env.non_finite_episodes - non_finite_before;
        (stats.policy_loss, stats.value_loss) = (pl / count, vl / count);
        Ok(stats)
    }
}
