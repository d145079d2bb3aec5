//! Many imitation environments stepped together with rayon. Each environment owns its MuJoCo
//! data, buffers and random generator (seeded from the run's seed and its index), and writes
//! only its own rows, so the results are the same, bit for bit, for any number of threads.
//! An environment whose episode ends starts the next one at once (reference state
//! initialisation); the step reports the ended episode, and episodes that ended on non-finite
//! physics are counted apart.

use std::sync::Arc;

use rayon::prelude::*;

use super::MirlError;
use super::env::{ImitationEnv, Shared, StepInfo};

/// An ended episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct EpisodeStats {
    pub env: usize,
    pub episode_return: f64,
    pub length: usize,
    /// Means over its steps of the mean relative site position error (m) and of the RMS
    /// joint coordinate error (rad).
    pub site_error: f64,
    pub joint_rms: f64,
    pub truncated: bool,
    pub non_finite: bool,
}

/// Per-environment running totals.
#[derive(Debug, Clone, Copy, Default)]
struct Running {
    ret: f64,
    len: usize,
    site_error: f64,
    joint_rms: f64,
}

pub struct VecEnv {
    envs: Vec<ImitationEnv>,
    running: Vec<Running>,
    pub obs_size: usize,
    pub action_size: usize,
    /// Observations, rewards and done flags of the last step (rows per environment).
    pub obs: Vec<f64>,
    /// For an environment whose episode ended in the last step: the observation it ended on
    /// (its row of `obs` is already the next episode's first).
    pub final_obs: Vec<f64>,
    pub rewards: Vec<f64>,
    pub dones: Vec<bool>,
    /// A done that was a truncation (the value of the state after it is not zero).
    pub truncations: Vec<bool>,
    infos: Vec<StepInfo>,
    /// Episodes ended by non-finite physics, since the start.
    pub non_finite_episodes: usize,
}

/// The seed of environment `i` of a run seeded `seed`.
fn env_seed(seed: u64, i: usize) -> u64 {
    let mut g = super::env::SplitMix(seed ^ (i as u64).wrapping_mul(0xA24B_AED4_963E_E407));
    g.next_u64()
}

impl VecEnv {
    /// `n` environments over `shared`, each reset.
    pub fn new(shared: Arc<Shared>, n: usize, seed: u64) -> Result<VecEnv, MirlError> {
        let obs_size = shared.obs_size;
        let action_size = shared.muscles.len();
        let mut envs: Vec<ImitationEnv> = (0..n)
            .map(|i| ImitationEnv::new(Arc::clone(&shared), env_seed(seed, i)))
            .collect();
        let mut obs = vec![0.0; n * obs_size];
        envs.par_iter_mut()
            .zip(obs.par_chunks_mut(obs_size))
            .try_for_each(|(e, o)| e.reset(o))?;
        Ok(VecEnv {
            envs,
            running: vec![Running::default(); n],
            obs_size,
            action_size,
            final_obs: obs.clone(),
            obs,
            rewards: vec![0.0; n],
            dones: vec![false; n],
            truncations: vec![false; n],
            infos: vec![StepInfo::default(); n],
            non_finite_episodes: 0,
        })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn envs(&self) -> &[ImitationEnv] {
        &self.envs
    }

    /// Steps every environment under its row of `actions` (n x action_size), resets those whose
    /// episode ended, and appends the ended episodes to `ended`.
    pub fn step(
        &mut self,
        actions: &[f64],
        ended: &mut Vec<EpisodeStats>,
    ) -> Result<(), MirlError> {
        let (na, no) = (self.action_size, self.obs_size);
        if actions.len() != self.envs.len() * na {
            return Err(MirlError::Invalid(format!(
                "{} action values for {} environments of {na} muscles",
                actions.len(),
                self.envs.len()
            )));
        }
        self.envs
            .par_iter_mut()
            .zip(self.obs.par_chunks_mut(no))
            .zip(self.final_obs.par_chunks_mut(no))
            .zip(actions.par_chunks(na))
            .zip(self.infos.par_iter_mut())
            .try_for_each(|((((e, o), last), a), info)| -> Result<(), MirlError> {
                *info = e.step(a, o)?;
                if info.terminated || info.truncated {
                    last.copy_from_slice(o);
                    e.reset(o)?;
                }
                Ok(())
            })?;
        for (i, info) in self.infos.iter().enumerate() {
            let r = &mut self.running[i];
            r.ret += info.reward;
            r.len += 1;
            r.site_error += info.site_error;
            r.joint_rms += info.joint_rms;
            self.rewards[i] = info.reward;
            self.dones[i] = info.terminated || info.truncated;
            self.truncations[i] = info.truncated;
            if self.dones[i] {
                self.non_finite_episodes += usize::from(info.non_finite);
                ended.push(EpisodeStats {
                    env: i,
                    episode_return: r.ret,
                    length: r.len,
                    site_error: r.site_error / r.len as f64,
                    joint_rms: r.joint_rms / r.len as f64,
                    truncated: info.truncated,
                    non_finite: info.non_finite,
                });
                *r = Running::default();
            }
        }
        Ok(())
    }
}
