//! `mirl`: train motion-imitation policies on the benchmark's models (feature `rl`), and roll
//! them out along a reference as a rollout CSV that `compare` scores.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use musclebench::cli;
use musclebench::mirl::ppo::PpoConfig;
use musclebench::mirl::rollout::{self, LoadedPolicy};
use musclebench::mirl::run::{self, TrainSpec};
use musclebench::mirl::{ActionScale, PolicySpec};

#[derive(Parser)]
#[command(
    name = "mirl",
    version,
    about = "Motion-imitation RL on the benchmark's models"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a policy; writes checkpoint, TorchScript policy, training.csv and training.svg
    /// into --out.
    Train {
        #[arg(long, default_value = "mm240-2d")]
        model: String,
        /// A trajectory .npz of the model, or SOURCE:BIN (e.g. schwartz2008:Free) for a
        /// synthesised walk.
        #[arg(long, default_value = "schwartz2008:Free")]
        reference: String,
        /// hyfydy-il or musclemimic.
        #[arg(long, default_value = "musclemimic")]
        reward: String,
        /// TOML overriding the reward's terms (src/mirl/rewards.toml has the paper's).
        #[arg(long)]
        reward_config: Option<PathBuf>,
        /// ppo or sac.
        #[arg(long, default_value = "ppo")]
        algo: String,
        /// Millard elastic tendons instead of MuJoCo's rigid ones.
        #[arg(long)]
        elastic: bool,
        /// Parallel environments (1 to 10000).
        #[arg(long, default_value_t = 16, value_parser = musclebench::cli::count)]
        envs: usize,
        /// Policy updates (1 to 10000).
        #[arg(long, default_value_t = 200, value_parser = musclebench::cli::count)]
        updates: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// Continue the run in --out from its checkpoint.
        #[arg(long)]
        resume: bool,
    },
    /// Roll a TorchScript policy out along the reference from its first frame; writes a
    /// rollout CSV (bin, pct_gait, cycle, activations, joint angles in degrees).
    Rollout {
        /// The run folder (its policy.pt; elastic as its run.json says) or a TorchScript file
        /// (musclebench's or a Stable-Baselines3 export).
        policy: PathBuf,
        #[arg(long, default_value = "mm240-2d")]
        model: String,
        #[arg(long, default_value = "schwartz2008:Free")]
        reference: String,
        /// Millard elastic tendons instead of MuJoCo's rigid ones.
        #[arg(long)]
        elastic: bool,
        /// unit: the outputs are excitations; symmetric: outputs in [-1, 1] map to (a + 1) / 2
        /// (a Stable-Baselines3 SAC actor).
        #[arg(long, default_value = "unit")]
        actions: String,
        /// The speed-bin name written in the CSV's `bin` column.
        #[arg(long, default_value = "Free")]
        bin: String,
        #[arg(long)]
        out: PathBuf,
        /// Replace --out if it exists.
        #[arg(long)]
        force: bool,
    },
}

fn main() -> ExitCode {
    cli::run(|| match Cli::parse().command {
        Command::Train {
            model,
            reference,
            reward,
            reward_config,
            algo,
            elastic,
            envs,
            updates,
            seed,
            out,
            resume,
        } => {
            let spec = TrainSpec {
                model,
                reference,
                reward,
                reward_config,
                algo,
                elastic,
                envs,
                updates,
                ppo: PpoConfig {
                    seed,
                    ..PpoConfig::default()
                },
            };
            let bar = ProgressBar::new(updates as u64).with_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} updates {msg}")
                    .expect("template"),
            );
            let history = run::train(&spec, &out, resume, &mut |s| {
                bar.set_message(format!(
                    "steps {} return {:.2} length {:.0} tracking {:.3} m / {:.2} deg",
                    s.env_steps,
                    s.mean_return,
                    s.mean_length,
                    s.mean_site_error,
                    s.mean_joint_rms.to_degrees()
                ));
                bar.inc(1);
            })
            .with_context(|| format!("training into {}", out.display()))?;
            bar.finish_and_clear();
            let last = history.last();
            eprintln!(
                "trained {} updates ({} environment steps); last mean return {:.2}, joint error \
                 {:.2} deg; wrote {}/ (checkpoint.json and weights, policy.pt, training.csv, \
                 training.svg, run.json)",
                history.len(),
                last.map(|s| s.env_steps).unwrap_or(0),
                last.map(|s| s.mean_return).unwrap_or(f64::NAN),
                last.map(|s| s.mean_joint_rms.to_degrees())
                    .unwrap_or(f64::NAN),
                out.display()
            );
            Ok(())
        }
        Command::Rollout {
            policy,
            model,
            reference,
            elastic,
            actions,
            bin,
            out,
            force,
        } => {
            let policy = PolicySpec::resolve(&policy, ActionScale::parse(&actions)?, elastic)?;
            let file = policy.file.clone();
            let spec = TrainSpec {
                model,
                reference,
                reward: "musclemimic".into(),
                reward_config: None,
                algo: "ppo".into(),
                elastic: policy.elastic,
                envs: 1,
                updates: 0,
                ppo: PpoConfig::default(),
            };
            let shared = run::shared_for(&spec)?;
            let loaded = LoadedPolicy::load_scaled(&file, policy.actions)?;
            let s = rollout::rollout(&shared, &loaded, &bin, &out, force)
                .with_context(|| format!("rolling out {}", file.display()))?;
            eprintln!(
                "{} frames{}; mean reward {:.3}, site error {:.3} m, joint error {:.2} deg; wrote {}",
                s.frames,
                if s.non_finite {
                    " (physics went non-finite)"
                } else if s.completed {
                    ""
                } else {
                    " (episode terminated early)"
                },
                s.mean_reward,
                s.site_error_m,
                s.joint_rms_rad.to_degrees(),
                out.display()
            );
            Ok(())
        }
    })
}
