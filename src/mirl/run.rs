//! `mirl train` and `mirl rollout` (feature `rl`): a training run's folder and a policy's
//! rollout along a reference.
//!
//! A run folder holds `run.json` (model, reference, reward, algorithm, options),
//! `checkpoint.json` (normaliser, update and step counts, sizes) with the weights
//! (`checkpoint.safetensors` for PPO; `sac.{actor,critics,targets,alpha}.safetensors` for SAC,
//! whose replay buffer is not kept),
//! `policy.pt` (TorchScript: raw observation -> excitations), `training.csv` (one row per
//! update) and `training.svg` (episode return and tracking error against environment steps).
//! Every file is written to a temporary sibling, then renamed.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::MirlError;
use super::policy::Normalizer;
use super::ppo::{Ppo, PpoConfig, UpdateStats};
use super::sac::{Sac, SacConfig};
use super::{EnvOptions, RewardConfig, RewardKind, Shared, VecEnv};
use crate::io::write_atomic;
use crate::sim::Model;

/// What `mirl train` was asked.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainSpec {
    pub model: String,
    pub reference: String,
    pub reward: String,
    pub reward_config: Option<PathBuf>,
    pub algo: String,
    pub elastic: bool,
    pub envs: usize,
    pub updates: usize,
    pub ppo: PpoConfig,
}

/// The algorithm of a run.
enum Learner {
    Ppo(Box<Ppo>),
    Sac(Box<Sac>),
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct CheckpointMeta {
    normalizer: Normalizer,
    updates: usize,
    env_steps: usize,
    obs_size: usize,
    action_size: usize,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> MirlError + '_ {
    move |e| MirlError::Invalid(format!("{}: {e}", path.display()))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), MirlError> {
    write_atomic(path, bytes, true).map_err(|e| MirlError::Invalid(e.to_string()))
}

/// The environments' shared part for a spec.
pub fn shared_for(spec: &TrainSpec) -> Result<Arc<Shared>, MirlError> {
    let path =
        crate::models::resolve(&spec.model).map_err(|e| MirlError::Invalid(e.to_string()))?;
    let model = Model::from_file(path)?;
    let reference = super::reference::load(&spec.reference, &model, 2)?;
    let kind = RewardKind::parse(&spec.reward)?;
    let reward = match &spec.reward_config {
        Some(p) => RewardConfig::read(p, kind)?,
        None => RewardConfig::paper(kind),
    };
    let mut options = EnvOptions::new(reward);
    options.elastic = spec.elastic;
    let millard = if spec.elastic {
        Some(
            crate::solve::ElasticMuscles::of(&model)
                .map_err(|e| MirlError::Invalid(e.to_string()))?
                .0,
        )
    } else {
        None
    };
    Shared::new(reference, millard, options)
}

/// Trains (or, with `resume`, continues) the run in `dir`; `progress` sees each update.
pub fn train(
    spec: &TrainSpec,
    dir: &Path,
    resume: bool,
    progress: &mut dyn FnMut(&UpdateStats),
) -> Result<Vec<UpdateStats>, MirlError> {
    if spec.algo != "ppo" && spec.algo != "sac" {
        return Err(MirlError::Invalid(format!(
            "unknown algorithm `{}` (ppo or sac)",
            spec.algo
        )));
    }
    let meta_path = dir.join("checkpoint.json");
    if meta_path.exists() && !resume {
        return Err(MirlError::Invalid(format!(
            "{} already holds a run; pass --resume to continue it, or choose another --out",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let shared = shared_for(spec)?;
    let mut env = VecEnv::new(Arc::clone(&shared), spec.envs, spec.ppo.seed)?;
    let mut learner = if spec.algo == "sac" {
        let config = SacConfig {
            seed: spec.ppo.seed,
            ..SacConfig::default()
        };
        Learner::Sac(Box::new(Sac::new(env.obs_size, env.action_size, config)?))
    } else {
        Learner::Ppo(Box::new(Ppo::new(
            env.obs_size,
            env.action_size,
            spec.ppo.clone(),
        )?))
    };
    let checkpoint = dir.join("checkpoint.safetensors");
    let mut history = Vec::new();
    if resume && meta_path.exists() {
        let text = std::fs::read_to_string(&meta_path).map_err(io(&meta_path))?;
        let meta: CheckpointMeta = serde_json::from_str(&text).map_err(|e| {
            MirlError::Invalid(format!(
                "{}: corrupted checkpoint: {e}",
                meta_path.display()
            ))
        })?;
        if (meta.obs_size, meta.action_size) != (env.obs_size, env.action_size) {
            return Err(MirlError::Invalid(format!(
                "{}: the checkpoint has {} observations and {} actions, this model and \
                 reference {} and {}",
                meta_path.display(),
                meta.obs_size,
                meta.action_size,
                env.obs_size,
                env.action_size
            )));
        }
        match &mut learner {
            Learner::Ppo(p) => {
                p.net.load(&checkpoint)?;
                (p.normalizer, p.updates, p.env_steps) =
                    (meta.normalizer, meta.updates, meta.env_steps);
            }
            Learner::Sac(s) => {
                s.load(dir)?;
                (s.normalizer, s.updates, s.env_steps) =
                    (meta.normalizer, meta.updates, meta.env_steps);
            }
        }
    }
    let spec_json = serde_json::to_string_pretty(spec).expect("serialisable");
    write(&dir.join("run.json"), spec_json.as_bytes())?;
    for _ in 0..spec.updates {
        let s = match &mut learner {
            Learner::Ppo(p) => p.update(&mut env)?,
            Learner::Sac(s) => s.update(&mut env)?,
        };
        progress(&s);
        history.push(s);
    }
    let (normalizer, updates, env_steps) = match &mut learner {
        Learner::Ppo(p) => {
            p.net.save(&checkpoint)?;
            p.net.export(&p.normalizer, &dir.join("policy.pt"))?;
            (p.normalizer.clone(), p.updates, p.env_steps)
        }
        Learner::Sac(s) => {
            s.save(dir)?;
            s.export(&dir.join("policy.pt"))?;
            (s.normalizer.clone(), s.updates, s.env_steps)
        }
    };
    let meta = CheckpointMeta {
        normalizer,
        updates,
        env_steps,
        obs_size: env.obs_size,
        action_size: env.action_size,
    };
    write(
        &meta_path,
        serde_json::to_string(&meta)
            .expect("serialisable")
            .as_bytes(),
    )?;
    append_csv(&dir.join("training.csv"), &history)?;
    let all = read_history(&dir.join("training.csv"))?;
    write(&dir.join("training.svg"), curve_svg(&all).as_bytes())?;
    Ok(history)
}

const CSV_HEADER: &str = "update,env_steps,episodes,mean_return,mean_length,site_error_m,joint_rms_rad,non_finite,seconds";

fn append_csv(path: &Path, rows: &[UpdateStats]) -> Result<(), MirlError> {
    let mut text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(_) => format!("{CSV_HEADER}\n"),
    };
    for s in rows {
        text.push_str(&format!(
            "{},{},{},{},{},{},{},{},{:.3}\n",
            s.update,
            s.env_steps,
            s.episodes,
            s.mean_return,
            s.mean_length,
            s.mean_site_error,
            s.mean_joint_rms,
            s.non_finite_episodes,
            s.seconds
        ));
    }
    write(path, text.as_bytes())
}

/// (env_steps, mean_return, joint_rms) per update row of `training.csv`.
fn read_history(path: &Path) -> Result<Vec<[f64; 3]>, MirlError> {
    let t = crate::io::csv::Table::read(path).map_err(|e| MirlError::Invalid(e.to_string()))?;
    let col = |n: &str| t.numbers(n).map_err(|e| MirlError::Invalid(e.to_string()));
    let (s, r, j) = (
        col("env_steps")?,
        col("mean_return")?,
        col("joint_rms_rad")?,
    );
    Ok((0..s.len()).map(|k| [s[k], r[k], j[k]]).collect())
}

/// Two panels: mean episode return and RMS joint tracking error (deg) against steps.
fn curve_svg(rows: &[[f64; 3]]) -> String {
    let (w, h, pad) = (720.0, 260.0, 50.0);
    let max_x = rows.iter().map(|r| r[0]).fold(1.0, f64::max);
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" font-size=\"12\">\n",
        w,
        2.0 * h
    );
    for (panel, (k, label, scale)) in [
        (1, "mean episode return", 1.0),
        (2, "joint RMS error (deg)", 57.29577951308232),
    ]
    .into_iter()
    .enumerate()
    {
        let y0 = panel as f64 * h;
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r[k].is_finite())
            .map(|r| (r[0], r[k] * scale))
            .collect();
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        let (lo, hi) = if lo < hi {
            (lo, hi)
        } else {
            (lo - 1.0, lo + 1.0)
        };
        let x = |v: f64| pad + (w - 2.0 * pad) * v / max_x;
        let y = |v: f64| y0 + h - pad + (v - lo) / (hi - lo) * (2.0 * pad - h);
        out.push_str(&format!(
            "<rect x=\"{pad}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#888\"/>\n\
             <text x=\"{pad}\" y=\"{}\">{label}: {lo:.3} .. {hi:.3}; x: environment steps 0 .. {max_x:.0}</text>\n",
            y0 + pad,
            w - 2.0 * pad,
            h - 2.0 * pad,
            y0 + pad - 8.0
        ));
        let path: Vec<String> = pts
            .iter()
            .map(|p| format!("{:.1},{:.1}", x(p.0), y(p.1)))
            .collect();
        out.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"1.5\" points=\"{}\"/>\n",
            path.join(" ")
        ));
    }
    out.push_str("</svg>\n");
    out
}
