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

use tch::{Kind, Tensor};

use super::MirlError;
use super::policy::Normalizer;
use super::ppo::{Ppo, PpoConfig, UpdateStats};
use super::sac::{Sac, SacConfig};
use super::{EnvOptions, ImitationEnv, RewardConfig, RewardKind, Shared, VecEnv};
use crate::io::write_atomic;
use crate::sim::Model;

/// What `mirl train` was asked.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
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
            crate::benchmark::elastic_muscles(&model)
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

/// A TorchScript policy (raw observation -> excitations), checked against the environment.
pub struct LoadedPolicy {
    module: tch::CModule,
    path: PathBuf,
}

impl LoadedPolicy {
    pub fn load(path: &Path) -> Result<LoadedPolicy, MirlError> {
        let module = tch::CModule::load(path).map_err(|e| {
            MirlError::Invalid(format!("{}: not a TorchScript policy: {e}", path.display()))
        })?;
        Ok(LoadedPolicy {
            module,
            path: path.to_path_buf(),
        })
    }

    /// Excitations for one observation.
    pub fn act(&self, obs: &[f64], out: &mut [f64]) -> Result<(), MirlError> {
        let x = Tensor::from_slice(&obs.iter().map(|&v| v as f32).collect::<Vec<_>>())
            .reshape([1, obs.len() as i64]);
        let _g = tch::no_grad_guard();
        // Torch's own message is a multi-line TorchScript traceback: name the cause instead.
        let y = self.module.forward_ts(&[x]).map_err(|_| {
            MirlError::Invalid(format!(
                "{}: does not take observations of {} values (a policy of another model, \
                 reference or option set)",
                self.path.display(),
                obs.len()
            ))
        })?;
        let y: Vec<f64> = Vec::<f64>::try_from(y.to_kind(Kind::Double).flatten(0, -1))
            .map_err(|e| MirlError::Invalid(format!("{}: {e}", self.path.display())))?;
        if y.len() != out.len() {
            return Err(MirlError::Invalid(format!(
                "{}: gives {} actions, the model has {} muscles",
                self.path.display(),
                y.len(),
                out.len()
            )));
        }
        out.copy_from_slice(&y);
        Ok(())
    }
}

/// What a rollout did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RolloutSummary {
    pub frames: usize,
    pub completed: bool,
    pub non_finite: bool,
    pub mean_reward: f64,
    pub site_error_m: f64,
    pub joint_rms_rad: f64,
}

/// Runs `policy` from the reference's first frame to its end (or the episode's), and writes a
/// rollout CSV in the layout `compare` scores (bin, pct_gait, cycle, activations by muscle,
/// joint angles in degrees by coordinate).
pub fn rollout(
    shared: &Arc<Shared>,
    policy: &LoadedPolicy,
    bin: &str,
    out: &Path,
    overwrite: bool,
) -> Result<RolloutSummary, MirlError> {
    let mut env = ImitationEnv::new(Arc::clone(shared), 0);
    let (mut obs, mut u) = (vec![0.0; shared.obs_size], vec![0.0; shared.muscles.len()]);
    env.reset_at(0, &mut obs)?;
    let model = &shared.model;
    let idx = model.index();
    let hinges: Vec<(String, usize)> = idx
        .joints
        .iter()
        .filter(|j| j.kind == crate::sim::JointKind::Hinge)
        .map(|j| (j.name.clone(), j.qpos_adr))
        .collect();
    let mut text = String::from("bin,pct_gait,cycle");
    for &m in &shared.muscles {
        text.push(',');
        text.push_str(&idx.actuators[m].name);
    }
    for (name, _) in &hinges {
        text.push(',');
        text.push_str(name);
    }
    text.push('\n');
    let cycle = shared.reference.cycle_frames.max(1);
    let (mut reward, mut site, mut joint, mut n) = (0.0, 0.0, 0.0, 0usize);
    let mut summary = RolloutSummary {
        frames: 0,
        completed: false,
        non_finite: false,
        mean_reward: 0.0,
        site_error_m: 0.0,
        joint_rms_rad: 0.0,
    };
    loop {
        policy.act(&obs, &mut u)?;
        let info = env.step(&u, &mut obs)?;
        if info.non_finite {
            summary.non_finite = true;
            break;
        }
        let f = env.frame();
        text.push_str(&format!(
            "{bin},{},{}",
            100.0 * (f % cycle) as f64 / cycle as f64,
            f / cycle
        ));
        for &x in &u {
            text.push_str(&format!(",{x}"));
        }
        for (_, q) in &hinges {
            text.push_str(&format!(",{}", env.data().qpos()[*q].to_degrees()));
        }
        text.push('\n');
        reward += info.reward;
        site += info.site_error;
        joint += info.joint_rms * info.joint_rms;
        n += 1;
        if info.terminated || info.truncated {
            summary.completed = info.truncated;
            break;
        }
    }
    write_atomic(out, text.as_bytes(), overwrite).map_err(|e| MirlError::Invalid(e.to_string()))?;
    let k = n.max(1) as f64;
    summary.frames = n;
    summary.mean_reward = reward / k;
    summary.site_error_m = site / k;
    summary.joint_rms_rad = (joint / k).sqrt();
    Ok(summary)
}
