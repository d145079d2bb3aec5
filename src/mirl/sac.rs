//! Soft actor-critic (Haarnoja et al. 2018, with the learned temperature of their second paper)
//! on tch (feature `rl`), over a `VecEnv`: a tanh-squashed Gaussian policy, twin Q networks with
//! Polyak-averaged targets, a replay buffer of raw observations (normalised when sampled, by the
//! running normaliser), Stable-Baselines3's defaults (learning rate 3e-4, batch 256, gamma 0.99,
//! tau 0.005, target entropy -|A|), which HyFyDy-IL trains with. Actions a in (-1, 1) map to
//! excitations u = (a + 1) / 2. A truncated transition bootstraps; a terminated one does not.

use tch::{Kind, Tensor, nn, nn::Module, nn::OptimizerConfig};

use super::MirlError;
use super::policy::{Normalizer, device, excitations, export_on_cpu, tensor, values};
use super::ppo::UpdateStats;
use super::vec_env::{EpisodeStats, VecEnv};

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacConfig {
    /// Steps per environment between gradient phases, and gradient steps per transition.
    pub steps_per_env: usize,
    pub gradient_ratio: f64,
    pub batch: usize,
    pub buffer: usize,
    /// Transitions collected with uniform random actions before learning.
    pub learning_starts: usize,
    pub gamma: f64,
    pub tau: f64,
    pub learning_rate: f64,
    pub seed: u64,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            steps_per_env: 8,
            gradient_ratio: 0.5,
            batch: 256,
            buffer: 200_000,
            learning_starts: 2_000,
            gamma: 0.99,
            tau: 0.005,
            learning_rate: 3e-4,
            seed: 0,
        }
    }
}

fn mlp(p: nn::Path, input: i64, output: i64) -> nn::Sequential {
    super::policy::mlp(p, input, output, |x| x.relu(), Default::default())
}

struct Critics {
    vs: nn::VarStore,
    q1: nn::Sequential,
    q2: nn::Sequential,
}

impl Critics {
    fn new(o: i64, a: i64) -> Critics {
        let vs = nn::VarStore::new(device());
        let (q1, q2) = (
            mlp(vs.root() / "q1", o + a, 1),
            mlp(vs.root() / "q2", o + a, 1),
        );
        Critics { vs, q1, q2 }
    }
    fn both(&self, obs: &Tensor, act: &Tensor) -> (Tensor, Tensor) {
        let x = Tensor::cat(&[obs, act], 1);
        (
            self.q1.forward(&x).squeeze_dim(-1),
            self.q2.forward(&x).squeeze_dim(-1),
        )
    }
}

pub struct Sac {
    actor_vs: nn::VarStore,
    actor: nn::Sequential,
    critics: Critics,
    targets: Critics,
    log_alpha: Tensor,
    alpha_vs: nn::VarStore,
    actor_opt: nn::Optimizer,
    critic_opt: nn::Optimizer,
    alpha_opt: nn::Optimizer,
    pub normalizer: Normalizer,
    pub config: SacConfig,
    obs_size: usize,
    action_size: usize,
    // Replay buffer (ring): raw observations, actions, rewards, next observations, done flags.
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next: Vec<f32>,
    done: Vec<f32>,
    len: usize,
    head: usize,
    rng: super::env::SplitMix,
    pub updates: usize,
    pub env_steps: usize,
}

fn optimiser(vs: &nn::VarStore, lr: f64) -> Result<nn::Optimizer, MirlError> {
    nn::Adam::default()
        .build(vs, lr)
        .map_err(|e| MirlError::Invalid(format!("optimiser: {e}")))
}

impl Sac {
    pub fn new(obs_size: usize, action_size: usize, config: SacConfig) -> Result<Sac, MirlError> {
        tch::manual_seed(config.seed as i64);
        tch::set_num_threads(1);
        let (o, a) = (obs_size as i64, action_size as i64);
        let actor_vs = nn::VarStore::new(device());
        let actor = mlp(actor_vs.root() / "actor", o, 2 * a);
        let critics = Critics::new(o, a);
        let mut targets = Critics::new(o, a);
        targets
            .vs
            .copy(&critics.vs)
            .map_err(|e| MirlError::Invalid(format!("target networks: {e}")))?;
        let alpha_vs = nn::VarStore::new(device());
        let log_alpha = alpha_vs.root().var("log_alpha", &[1], nn::Init::Const(0.0));
        let lr = config.learning_rate;
        let cap = config.buffer;
        Ok(Sac {
            actor_opt: optimiser(&actor_vs, lr)?,
            critic_opt: optimiser(&critics.vs, lr)?,
            alpha_opt: optimiser(&alpha_vs, lr)?,
            actor_vs,
            actor,
            critics,
            targets,
            log_alpha,
            alpha_vs,
            normalizer: Normalizer::new(obs_size),
            obs: vec![0.0; cap * obs_size],
            act: vec![0.0; cap * action_size],
            rew: vec![0.0; cap],
            next: vec![0.0; cap * obs_size],
            done: vec![0.0; cap],
            len: 0,
            head: 0,
            rng: super::env::SplitMix(config.seed ^ 0x5AC),
            config,
            obs_size,
            action_size,
            updates: 0,
            env_steps: 0,
        })
    }

    /// Squashed sample and its log-probability, or the deterministic tanh(mean).
    fn sample(&self, obs: &Tensor, deterministic: bool) -> (Tensor, Tensor) {
        let out = self.actor.forward(obs);
        let a = self.action_size as i64;
        let mean = out.narrow(1, 0, a);
        let log_std = out.narrow(1, a, a).clamp(-5.0, 2.0);
        if deterministic {
            let z = mean.tanh();
            let zeros = Tensor::zeros([obs.size()[0]], (Kind::Float, obs.device()));
            return (z, zeros);
        }
        let std = log_std.exp();
        let pre = &mean + Tensor::randn_like(&mean) * &std;
        let action = pre.tanh();
        let gauss = ((&pre - &mean) / &std).square() * -0.5
            - &log_std
            - 0.5 * (2.0 * std::f64::consts::PI).ln();
        let squash = (action.square().g_mul_scalar(-1.0).g_add_scalar(1.0 + 1e-6)).log();
        let logp = (gauss - squash).sum_dim_intlist(-1, false, Kind::Float);
        (action, logp)
    }

    fn normalised(&self, rows: &[f32]) -> Tensor {
        let raw: Vec<f64> = rows.iter().map(|&x| f64::from(x)).collect();
        let mut n = vec![0f32; raw.len()];
        self.normalizer.apply(&raw, &mut n);
        let rows = (raw.len() / self.obs_size) as i64;
        tensor(&n, &[rows, self.obs_size as i64], self.actor_vs.device())
    }

    /// The deterministic policy for raw observation rows.
    pub fn act(&self, obs: &[f64], out: &mut [f64]) {
        let rows: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
        let _g = tch::no_grad_guard();
        let (a, _) = self.sample(&self.normalised(&rows), true);
        excitations(&values(&a), out);
    }

    fn store(&mut self, obs: &[f64], act: &[f32], rew: f64, next: &[f64], done: bool) {
        let (o, a, k) = (self.obs_size, self.action_size, self.head);
        for (d, s) in self.obs[k * o..(k + 1) * o].iter_mut().zip(obs) {
            *d = *s as f32;
        }
        for (d, s) in self.next[k * o..(k + 1) * o].iter_mut().zip(next) {
            *d = *s as f32;
        }
        self.act[k * a..(k + 1) * a].copy_from_slice(act);
        self.rew[k] = rew as f32;
        self.done[k] = if done { 1.0 } else { 0.0 };
        self.head = (k + 1) % self.config.buffer;
        self.len = (self.len + 1).min(self.config.buffer);
    }

    fn gradient_step(&mut self) {
        let (o, a, b) = (self.obs_size, self.action_size, self.config.batch);
        let idx: Vec<usize> = (0..b).map(|_| self.rng.below(self.len)).collect();
        let gather = |src: &[f32], w: usize| -> Vec<f32> {
            idx.iter()
                .flat_map(|&i| src[i * w..(i + 1) * w].iter().copied())
                .collect()
        };
        let (obs, next) = (
            self.normalised(&gather(&self.obs, o)),
            self.normalised(&gather(&self.next, o)),
        );
        let dev = self.actor_vs.device();
        let act = tensor(&gather(&self.act, a), &[b as i64, a as i64], dev);
        let rew = tensor(&gather(&self.rew, 1), &[b as i64], dev);
        let done = tensor(&gather(&self.done, 1), &[b as i64], dev);
        let alpha = self.log_alpha.exp().detach();
        let target = tch::no_grad(|| {
            let (na, nlogp) = self.sample(&next, false);
            let (t1, t2) = self.targets.both(&next, &na);
            let soft = t1.min_other(&t2) - &alpha * nlogp;
            &rew + (done.g_mul_scalar(-1.0).g_add_scalar(1.0)) * soft * self.config.gamma
        });
        let (q1, q2) = self.critics.both(&obs, &act);
        let critic_loss =
            (&q1 - &target).square().mean(Kind::Float) + (&q2 - &target).square().mean(Kind::Float);
        self.critic_opt.backward_step(&critic_loss);
        let (pa, logp) = self.sample(&obs, false);
        let (p1, p2) = self.critics.both(&obs, &pa);
        let actor_loss = (&alpha * &logp - p1.min_other(&p2)).mean(Kind::Float);
        self.actor_opt.backward_step(&actor_loss);
        let entropy_target = -(a as f64);
        let alpha_loss = -(self.log_alpha.exp() * (logp.detach().g_add_scalar(entropy_target)))
            .mean(Kind::Float);
        self.alpha_opt.backward_step(&alpha_loss);
        tch::no_grad(|| {
            let tau = self.config.tau;
            let source = self.critics.vs.variables();
            for (name, mut t) in self.targets.vs.variables() {
                let s = &source[&name];
                t.copy_(&(&t * (1.0 - tau) + s * tau));
            }
        });
    }

    /// Saves the actor, critics, targets and temperature as `<stem>.{actor,critics,targets,
    /// alpha}.safetensors` in `dir` (the replay buffer is not kept: a resumed run refills it).
    pub fn save(&self, dir: &std::path::Path) -> Result<(), MirlError> {
        for (name, vs) in self.stores() {
            let path = dir.join(format!("sac.{name}.safetensors"));
            vs.save(&path)
                .map_err(|e| MirlError::Invalid(format!("{}: {e}", path.display())))?;
        }
        Ok(())
    }

    /// Loads what `save` wrote.
    pub fn load(&mut self, dir: &std::path::Path) -> Result<(), MirlError> {
        for (name, vs) in self.stores_mut() {
            let path = dir.join(format!("sac.{name}.safetensors"));
            vs.load(&path).map_err(|e| {
                MirlError::Invalid(format!(
                    "{}: not a checkpoint of this policy: {e}",
                    path.display()
                ))
            })?;
        }
        Ok(())
    }

    fn stores(&self) -> [(&'static str, &nn::VarStore); 4] {
        [
            ("actor", &self.actor_vs),
            ("critics", &self.critics.vs),
            ("targets", &self.targets.vs),
            ("alpha", &self.alpha_vs),
        ]
    }

    fn stores_mut(&mut self) -> [(&'static str, &mut nn::VarStore); 4] {
        [
            ("actor", &mut self.actor_vs),
            ("critics", &mut self.critics.vs),
            ("targets", &mut self.targets.vs),
            ("alpha", &mut self.alpha_vs),
        ]
    }

    /// The deterministic policy as TorchScript: raw observations -> excitations
    /// ((tanh(mean) + 1) / 2), as `policy::ActorCritic::export`.
    pub fn export(&mut self, path: &std::path::Path) -> Result<(), MirlError> {
        let to = |v: &[f64]| Tensor::from_slice(&v.iter().map(|&x| x as f32).collect::<Vec<_>>());
        let mean = to(&self.normalizer.mean);
        let std = to(&self
            .normalizer
            .var
            .iter()
            .map(|v| (v + 1e-8).sqrt())
            .collect::<Vec<_>>());
        let (a, actor) = (self.action_size as i64, &self.actor);
        export_on_cpu(&mut self.actor_vs, self.obs_size as i64, path, &mut |x| {
            let n = ((x - &mean) / &std).clamp(-super::policy::OBS_CLIP, super::policy::OBS_CLIP);
            let m = actor.forward(&n).narrow(1, 0, a).tanh();
            m.g_add_scalar(1.0).g_mul_scalar(0.5).clamp(0.0, 1.0)
        })
    }

    /// Collects `steps_per_env` steps from every environment (uniform random actions until
    /// `learning_starts`), then takes its gradient steps.
    pub fn update(&mut self, env: &mut VecEnv) -> Result<UpdateStats, MirlError> {
        let started = std::time::Instant::now();
        let (n, o, a) = (env.len(), env.obs_size, env.action_size);
        let mut ended: Vec<EpisodeStats> = Vec::new();
        let non_finite_before = env.non_finite_episodes;
        let mut u = vec![0.0; n * a];
        for _ in 0..self.config.steps_per_env {
            self.normalizer.update(&env.obs);
            let acts: Vec<f32> = if self.env_steps < self.config.learning_starts {
                (0..n * a)
                    .map(|_| (self.rng.next_u64() >> 11) as f32 / (1u64 << 53) as f32 * 2.0 - 1.0)
                    .collect()
            } else {
                let rows: Vec<f32> = env.obs.iter().map(|&x| x as f32).collect();
                let _g = tch::no_grad_guard();
                values(&self.sample(&self.normalised(&rows), false).0)
            };
            excitations(&acts, &mut u);
            let before = env.obs.clone();
            env.step(&u, &mut ended)?;
            for i in 0..n {
                let next = if env.dones[i] {
                    &env.final_obs
                } else {
                    &env.obs
                };
                let terminal = env.dones[i] && !env.truncations[i];
                self.store(
                    &before[i * o..(i + 1) * o],
                    &acts[i * a..(i + 1) * a],
                    env.rewards[i],
                    &next[i * o..(i + 1) * o],
                    terminal,
                );
            }
            self.env_steps += n;
        }
        if self.env_steps >= self.config.learning_starts && self.len >= self.config.batch {
            let steps = ((n * self.config.steps_per_env) as f64 * self.config.gradient_ratio).ceil()
                as usize;
            for _ in 0..steps.max(1) {
                self.gradient_step();
            }
        }
        self.updates += 1;
        let mut stats = UpdateStats::summarise(self.updates, self.env_steps, &ended, started);
        stats.non_finite_episodes = env.non_finite_episodes - non_finite_before;
        Ok(stats)
    }
}
