//! Rolling a TorchScript policy out along a reference (feature `rl`): `mirl rollout`'s CSV and
//! `compare`'s `policy` pipeline, which scores the rollout with the solvers' results.
//!
//! A policy is any TorchScript module from raw observations (1 x n, float32; the layout of
//! docs/mirl.md) to actions: musclebench's own exports, or a Stable-Baselines3 policy traced
//! as SB3's export guide does (a tuple output gives its first element, the actions).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use tch::{IValue, Kind, Tensor};

use super::spec::{ActionScale, PolicySpec};
use super::{EnvOptions, ImitationEnv, MirlError, RewardConfig, RewardKind, Shared};
use crate::io::write_atomic;
use crate::muscle::millard::Millard;
use crate::retarget::Reference;
use crate::solve::{InverseResult, Pipeline, TrackReport};

/// A TorchScript policy (raw observation -> actions), checked against the environment.
pub struct LoadedPolicy {
    module: tch::CModule,
    path: PathBuf,
    actions: ActionScale,
}

impl LoadedPolicy {
    /// A policy whose outputs are excitations.
    pub fn load(path: &Path) -> Result<LoadedPolicy, MirlError> {
        LoadedPolicy::load_scaled(path, ActionScale::Unit)
    }

    pub fn load_scaled(path: &Path, actions: ActionScale) -> Result<LoadedPolicy, MirlError> {
        let mut module = tch::CModule::load(path).map_err(|e| {
            MirlError::Invalid(format!("{}: not a TorchScript policy: {e}", path.display()))
        })?;
        module.set_eval();
        // One intra-op thread: rollouts run in parallel on rayon's workers already, and a fixed
        // thread count keeps the arithmetic, and so the rollouts, the same on any machine.
        tch::set_num_threads(1);
        Ok(LoadedPolicy {
            module,
            path: path.to_path_buf(),
            actions,
        })
    }

    /// Excitations (before the environment's clamp) for one observation.
    pub fn act(&self, obs: &[f64], out: &mut [f64]) -> Result<(), MirlError> {
        let x = Tensor::from_slice(&obs.iter().map(|&v| v as f32).collect::<Vec<_>>())
            .reshape([1, obs.len() as i64]);
        let _g = tch::no_grad_guard();
        // Torch's own message is a multi-line TorchScript traceback: name the cause instead.
        let y = self.module.forward_is(&[IValue::Tensor(x)]).map_err(|_| {
            MirlError::Invalid(format!(
                "{}: does not take observations of {} values (a policy of another model, \
                     reference or option set)",
                self.path.display(),
                obs.len()
            ))
        })?;
        let y = match y {
            IValue::Tensor(t) => t,
            IValue::Tuple(items) | IValue::GenericList(items) => match items.into_iter().next() {
                Some(IValue::Tensor(t)) => t,
                _ => {
                    return Err(MirlError::Invalid(format!(
                        "{}: its output's first element is not a tensor of actions",
                        self.path.display()
                    )));
                }
            },
            _ => {
                return Err(MirlError::Invalid(format!(
                    "{}: its output is neither a tensor nor a tuple of tensors",
                    self.path.display()
                )));
            }
        };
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
        for (o, a) in out.iter_mut().zip(y) {
            *o = self.actions.excitation(a);
        }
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

/// A rollout frame by frame, from the reference's first frame (the reset state) to the last
/// one reached.
pub struct Trajectory {
    /// frames x muscles: the excitations applied from each frame to the next (the last frame's
    /// repeats the one before), and the activations at each frame.
    pub excitations: Vec<Vec<f64>>,
    pub activations: Vec<Vec<f64>>,
    pub qpos: Vec<Vec<f64>>,
    /// Total contact normal force per frame (N).
    pub vertical_grf: Vec<f64>,
    pub summary: RolloutSummary,
}

/// Runs `policy` from the reference's first frame until the reference ends, a termination
/// bound is crossed or the physics goes non-finite.
pub fn roll_out(shared: &Arc<Shared>, policy: &LoadedPolicy) -> Result<Trajectory, MirlError> {
    let mut env = ImitationEnv::new(Arc::clone(shared), 0);
    let nm = shared.muscles.len();
    let (mut obs, mut u, mut a) = (vec![0.0; shared.obs_size], vec![0.0; nm], vec![0.0; nm]);
    env.reset_at(0, &mut obs)?;
    let mut t = Trajectory {
        excitations: Vec::new(),
        activations: Vec::new(),
        qpos: Vec::new(),
        vertical_grf: Vec::new(),
        summary: RolloutSummary {
            frames: 0,
            completed: false,
            non_finite: false,
            mean_reward: 0.0,
            site_error_m: 0.0,
            joint_rms_rad: 0.0,
        },
    };
    let record = |t: &mut Trajectory, env: &ImitationEnv, a: &mut [f64]| {
        env.activations(a);
        t.activations.push(a.to_vec());
        t.qpos.push(env.data().qpos().to_vec());
        t.vertical_grf.push(env.data().contact_normal_force().1);
    };
    record(&mut t, &env, &mut a);
    let (mut reward, mut site, mut joint, mut n) = (0.0, 0.0, 0.0, 0usize);
    loop {
        policy.act(&obs, &mut u)?;
        t.excitations
            .push(u.iter().map(|x| x.clamp(0.0, 1.0)).collect());
        let info = env.step(&u, &mut obs)?;
        if info.non_finite {
            t.summary.non_finite = true;
            break;
        }
        record(&mut t, &env, &mut a);
        reward += info.reward;
        site += info.site_error;
        joint += info.joint_rms * info.joint_rms;
        n += 1;
        if info.terminated || info.truncated {
            t.summary.completed = info.truncated;
            break;
        }
    }
    // One excitation per recorded frame.
    t.excitations.truncate(t.activations.len());
    if let Some(last) = t.excitations.last().cloned() {
        t.excitations.resize(t.activations.len(), last);
    }
    let k = n.max(1) as f64;
    t.summary.frames = t.activations.len();
    t.summary.mean_reward = reward / k;
    t.summary.site_error_m = site / k;
    t.summary.joint_rms_rad = (joint / k).sqrt();
    Ok(t)
}

/// Rolls `policy` out and writes a rollout CSV in the layout `compare score` reads (bin,
/// pct_gait, cycle, activations by muscle, hinge angles in degrees by coordinate): each gait
/// cycle the rollout completed, 0..100 % (its last row is the next cycle's first frame, as the
/// benchmark scores cycles; a reference clip that is one cycle, such as an .npz, spans its
/// frames). A rollout that completes no cycle writes nothing and is an error.
pub fn rollout(
    shared: &Arc<Shared>,
    policy: &LoadedPolicy,
    bin: &str,
    out: &Path,
    overwrite: bool,
) -> Result<RolloutSummary, MirlError> {
    if out.exists() && !overwrite {
        return Err(MirlError::Invalid(format!(
            "{} exists; pass --force to replace it",
            out.display()
        )));
    }
    let t = roll_out(shared, policy)?;
    let idx = shared.model.index();
    let hinges: Vec<(&str, usize)> = idx
        .joints
        .iter()
        .filter(|j| j.kind == crate::sim::JointKind::Hinge)
        .map(|j| (j.name.as_str(), j.qpos_adr))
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
    let m = shared.reference.cycle_frames.max(2);
    let n = t.activations.len();
    let (span, cycles) = if shared.reference.qpos.len() == m {
        (m - 1, usize::from(n == m))
    } else {
        (m, n.saturating_sub(1) / m)
    };
    if cycles == 0 {
        return Err(MirlError::Invalid(format!(
            "{}: the rollout ended after {} of {} frames ({}), before completing a gait cycle; \
             nothing written",
            out.display(),
            n,
            shared.reference.qpos.len(),
            if t.summary.non_finite {
                "non-finite physics"
            } else {
                "a termination bound"
            }
        )));
    }
    for c in 0..cycles {
        for k in 0..=span {
            let f = c * m + k;
            text.push_str(&format!("{bin},{},{c}", 100.0 * k as f64 / span as f64));
            for x in &t.activations[f] {
                text.push_str(&format!(",{x}"));
            }
            for (_, adr) in &hinges {
                text.push_str(&format!(",{}", t.qpos[f][*adr].to_degrees()));
            }
            text.push('\n');
        }
    }
    write_atomic(out, text.as_bytes(), overwrite).map_err(|e| MirlError::Invalid(e.to_string()))?;
    Ok(t.summary)
}

/// `compare`'s `policy` pipeline: `spec`'s policy rolled out along `reference` from its first
/// frame, as a result the scoring stage reads like a tracking run's (activations and simulated
/// kinematics per frame; a policy has no reserves or residuals). `millard` gives the elastic
/// muscles when the policy drives them.
pub fn policy_result(
    reference: &Reference,
    spec: &PolicySpec,
    millard: Option<Vec<Millard>>,
) -> Result<InverseResult, MirlError> {
    let started = Instant::now();
    let policy = LoadedPolicy::load_scaled(&spec.file, spec.actions)?;
    let options = EnvOptions {
        elastic: spec.elastic,
        ..EnvOptions::new(RewardConfig::paper(RewardKind::MuscleMimic))
    };
    let shared = Shared::new(reference.clone(), millard, options)?;
    let t = roll_out(&shared, &policy)?;
    let idx = shared.model.index();
    let frames = t.activations.len();
    let (mut joint_sq, mut joint_n, mut root_sq) = (0.0, 0usize, 0.0);
    let scratch = shared.model.make_data();
    for (q, r) in t.qpos.iter().zip(&reference.qpos) {
        let err = scratch.differentiate_pos(q, r)?;
        let (j, n, s) = crate::solve::track::frame_tracking_error(&shared.model, &err);
        (joint_sq, joint_n, root_sq) = (joint_sq + j, joint_n + n, root_sq + s);
    }
    let dt = 1.0 / reference.fps;
    let fell = !t.summary.completed;
    Ok(InverseResult {
        pipeline: if spec.elastic {
            Pipeline::Elastic
        } else {
            Pipeline::Rigid
        },
        muscles: shared
            .muscles
            .iter()
            .map(|&m| idx.actuators[m].name.clone())
            .collect(),
        excitations: t.excitations,
        forces: Vec::new(),
        rows: Vec::new(),
        root_rows: Vec::new(),
        row_translational: Vec::new(),
        residuals: vec![Vec::new(); frames],
        demand: Vec::new(),
        net: Vec::new(),
        vertical_grf: t.vertical_grf,
        ground: Vec::new(),
        failures: Vec::new(),
        equilibrium_fallbacks: 0,
        needs_reserves: Vec::new(),
        seconds: started.elapsed().as_secs_f64(),
        trajectory: None,
        track: Some(TrackReport {
            // As `track` reports it: the whole reference, or the last frame reached.
            completed_s: if fell {
                frames.saturating_sub(1) as f64 * dt
            } else {
                reference.qpos.len() as f64 * dt
            },
            fell,
            qpos: t.qpos,
            joint_rms: (joint_sq / joint_n.max(1) as f64).sqrt(),
            root_position_rms_m: (root_sq / frames.max(1) as f64).sqrt(),
            worst_joint: None,
        }),
        activations: t.activations,
    })
}
