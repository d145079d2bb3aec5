//! Motion-imitation reinforcement learning (MIRL): imitation environments over the benchmark's
//! MuJoCo models and `retarget` references, with the two reward structures the benchmark paper
//! compares (HyFyDy-IL's DeepMimic-style reward and MuscleMimic's site-based one; the paper's
//! Section III and Table II, ../shared/notes/musclemimic.md), stepped in parallel.
//!
//! - `sites`: the mimic sites relative to the pelvis, as MuscleMimic's rewards compare them;
//! - `reward`: both reward structures, coefficients from TOML;
//! - `env`: one environment (observation, step, termination, reference state initialisation);
//! - `vec_env`: many environments stepped with rayon, bit-identical for any thread count;
//! - `policy`, `ppo`, `sac`, `run` (feature `rl`, on tch/libtorch): networks, normaliser,
//!   checkpoints, TorchScript export, PPO, SAC, and the `mirl` command's runs;
//! - `spec`, `rollout` (the latter feature `rl`): a TorchScript policy (musclebench's or
//!   Stable-Baselines3's) rolled out along a reference, for `mirl rollout` and `compare`'s
//!   `policy` pipeline.

mod elastic;
pub mod env;
#[cfg(feature = "rl")]
pub mod policy;
#[cfg(feature = "rl")]
pub mod ppo;
pub mod reference;
pub mod reward;
#[cfg(feature = "rl")]
pub mod rollout;
#[cfg(feature = "rl")]
pub mod run;
#[cfg(feature = "rl")]
pub mod sac;
pub mod sites;
pub mod spec;
pub mod vec_env;

pub use env::{EnvOptions, ImitationEnv, Shared, StepInfo};
pub use reward::{RewardConfig, RewardKind};
pub use spec::{ActionScale, PolicySpec};
pub use vec_env::{EpisodeStats, VecEnv};

/// What can go wrong in an imitation run.
#[derive(Debug, thiserror::Error)]
pub enum MirlError {
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    Muscle(#[from] crate::muscle::MuscleError),
}
