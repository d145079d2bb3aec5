//! The policy and value networks on tch (feature `rl`), the running observation normaliser,
//! checkpoints and TorchScript export.
//!
//! A policy maps the normalised observation to the mean of a Gaussian over actions a; the
//! excitations are u = clamp((a + 1) / 2, 0, 1), MuscleMimic's mapping of its [-1, 1] control
//! range onto muscle excitations. The exported TorchScript module takes raw observations and
//! returns excitations (normaliser, mean action and mapping traced in), so any consumer can run
//! it without this crate.

use std::path::Path;

use tch::{Device, Kind, Tensor, nn, nn::Module};

use super::MirlError;

/// Running mean and variance of observations (Chan et al.'s parallel update), as
/// Stable-Baselines3's VecNormalize; normalised values are clipped to +-10.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalizer {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

pub const OBS_CLIP: f64 = 10.0;

impl Normalizer {
    pub fn new(size: usize) -> Normalizer {
        Normalizer {
            mean: vec![0.0; size],
            var: vec![1.0; size],
            count: 1e-4,
        }
    }

    /// Folds in a batch of rows of `size` values.
    pub fn update(&mut self, rows: &[f64]) {
        let n = self.mean.len();
        let b = (rows.len() / n) as f64;
        if b == 0.0 {
            return;
        }
        for i in 0..n {
            let col = rows.iter().skip(i).step_by(n);
            let m = col.clone().sum::<f64>() / b;
            let v = col.map(|x| (x - m) * (x - m)).sum::<f64>() / b;
            let delta = m - self.mean[i];
            let total = self.count + b;
            self.mean[i] += delta * b / total;
            let m2 = self.var[i] * self.count + v * b + delta * delta * self.count * b / total;
            self.var[i] = m2 / total;
        }
        self.count += b;
    }

    /// Normalises rows into `out`.
    pub fn apply(&self, rows: &[f64], out: &mut [f32]) {
        let n = self.mean.len();
        for (k, (x, o)) in rows.iter().zip(out.iter_mut()).enumerate() {
            let i = k % n;
            *o = ((x - self.mean[i]) / (self.var[i] + 1e-8).sqrt()).clamp(-OBS_CLIP, OBS_CLIP)
                as f32;
        }
    }
}

/// Hidden layers of both networks.
pub const HIDDEN: [i64; 2] = [256, 256];

/// Gaussian policy with a state-independent log standard deviation, and a value network.
pub struct ActorCritic {
    pub vs: nn::VarStore,
    actor: nn::Sequential,
    critic: nn::Sequential,
    pub log_std: Tensor,
    pub obs_size: i64,
    pub action_size: i64,
}

/// HIDDEN-wide layers with `activation` between them, then a linear output layer.
pub fn mlp(
    p: nn::Path,
    input: i64,
    output: i64,
    activation: fn(&Tensor) -> Tensor,
    last: nn::LinearConfig,
) -> nn::Sequential {
    let mut s = nn::seq();
    let mut width = input;
    for (k, &h) in HIDDEN.iter().enumerate() {
        s = s
            .add(nn::linear(
                &p / format!("l{k}"),
                width,
                h,
                Default::default(),
            ))
            .add_fn(activation);
        width = h;
    }
    s.add(nn::linear(&p / "out", width, output, last))
}

/// A tanh network whose output layer starts at N(0, gain^2 / width) (small for the policy's
/// mean, so it starts near the middle of the excitation range).
fn tanh_mlp(p: nn::Path, input: i64, output: i64, last_gain: f64) -> nn::Sequential {
    let width = *HIDDEN.last().expect("hidden layers");
    let last = nn::LinearConfig {
        ws_init: nn::Init::Randn {
            mean: 0.0,
            stdev: last_gain / (width as f64).sqrt(),
        },
        bs_init: Some(nn::Init::Const(0.0)),
        bias: true,
    };
    mlp(p, input, output, |x| x.tanh(), last)
}

impl ActorCritic {
    pub fn new(obs_size: usize, action_size: usize, init_log_std: f64) -> ActorCritic {
        let vs = nn::VarStore::new(device());
        let (o, a) = (obs_size as i64, action_size as i64);
        let actor = tanh_mlp(vs.root() / "actor", o, a, 0.01);
        let critic = tanh_mlp(vs.root() / "critic", o, 1, 1.0);
        let log_std = vs
            .root()
            .var("log_std", &[a], nn::Init::Const(init_log_std));
        ActorCritic {
            vs,
            actor,
            critic,
            log_std,
            obs_size: o,
            action_size: a,
        }
    }

    pub fn mean(&self, obs: &Tensor) -> Tensor {
        self.actor.forward(obs)
    }

    pub fn value(&self, obs: &Tensor) -> Tensor {
        self.critic.forward(obs).squeeze_dim(-1)
    }

    /// log N(a; mean, std) summed over the action's components.
    pub fn log_prob(&self, mean: &Tensor, action: &Tensor) -> Tensor {
        let std = self.log_std.exp();
        let z = (action - mean) / &std;
        (z.square() * -0.5 - &self.log_std - 0.5 * (2.0 * std::f64::consts::PI).ln())
            .sum_dim_intlist(-1, false, Kind::Float)
    }

    pub fn entropy(&self) -> Tensor {
        (&self.log_std + 0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E).ln())
            .sum(Kind::Float)
    }

    /// Saves the networks' weights (safetensors).
    pub fn save(&self, path: &Path) -> Result<(), MirlError> {
        self.vs
            .save(path)
            .map_err(|e| MirlError::Invalid(format!("{}: {e}", path.display())))
    }

    /// Loads weights saved by `save` into networks of the same shape.
    pub fn load(&mut self, path: &Path) -> Result<(), MirlError> {
        self.vs.load(path).map_err(|e| {
            MirlError::Invalid(format!(
                "{}: not a checkpoint of this policy: {e}",
                path.display()
            ))
        })
    }

    /// The TorchScript module raw observation (batch x obs) -> excitations (batch x muscles).
    pub fn export(&mut self, normalizer: &Normalizer, path: &Path) -> Result<(), MirlError> {
        let to = |v: &[f64]| Tensor::from_slice(&v.iter().map(|&x| x as f32).collect::<Vec<_>>());
        let (mean, std) = (
            to(&normalizer.mean),
            to(&normalizer
                .var
                .iter()
                .map(|v| (v + 1e-8).sqrt())
                .collect::<Vec<_>>()),
        );
        let (actor, obs_size) = (&self.actor, self.obs_size);
        export_on_cpu(&mut self.vs, obs_size, path, &mut |x| {
            let n = ((x - &mean) / &std).clamp(-OBS_CLIP, OBS_CLIP);
            actor
                .forward(&n)
                .g_add_scalar(1.0)
                .g_mul_scalar(0.5)
                .clamp(0.0, 1.0)
        })
    }
}

/// Where the networks train: the GPU when libtorch was built with CUDA and one is present,
/// unless `MUSCLEBENCH_DEVICE=cpu`. The provisioned libtorch is CPU-only (docs/mirl.md).
pub fn device() -> Device {
    if std::env::var("MUSCLEBENCH_DEVICE").as_deref() == Ok("cpu") {
        Device::Cpu
    } else {
        Device::cuda_if_available()
    }
}

/// Host floats as a tensor of `shape` on `device`.
pub fn tensor(v: &[f32], shape: &[i64], device: Device) -> Tensor {
    Tensor::from_slice(v).reshape(shape).to_device(device)
}

/// A float tensor's values, on the host.
pub fn values(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.to_device(Device::Cpu).flatten(0, -1)).expect("float tensor")
}

/// Traces `f` with the variables of `vs` on the CPU (frozen, so the tracer takes them as
/// constants), so the saved policy runs without a GPU; then puts them back where they were.
pub fn export_on_cpu(
    vs: &mut nn::VarStore,
    obs_size: i64,
    path: &Path,
    f: &mut dyn FnMut(&Tensor) -> Tensor,
) -> Result<(), MirlError> {
    let device = vs.device();
    vs.set_device(Device::Cpu);
    let example = Tensor::zeros([1, obs_size], (Kind::Float, Device::Cpu));
    // The module shares the weights' storage: it is saved before they are unfrozen.
    vs.freeze();
    let saved =
        tch::CModule::create_by_tracing("MusclebenchPolicy", "forward", &[example], &mut |x| {
            vec![f(&x[0])]
        })
        .map_err(|e| MirlError::Invalid(format!("tracing the policy: {e}")))
        .and_then(|module| save_module(&module, path));
    vs.unfreeze();
    vs.set_device(device);
    saved
}

/// Saves a TorchScript module to a temporary sibling, then renames it into place.
pub fn save_module(module: &tch::CModule, path: &Path) -> Result<(), MirlError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(
        ".{}.tmp-{}",
        name.unwrap_or_default(),
        std::process::id()
    ));
    let err = |e: &dyn std::fmt::Display| {
        let _ = std::fs::remove_file(&tmp);
        MirlError::Invalid(format!("{}: {e}", path.display()))
    };
    module.save(&tmp).map_err(|e| err(&e))?;
    std::fs::rename(&tmp, path).map_err(|e| err(&e))
}

/// Excitations from actions: u = clamp((a + 1) / 2, 0, 1).
pub fn excitations(actions: &[f32], out: &mut [f64]) {
    for (u, a) in out.iter_mut().zip(actions) {
        *u = ((f64::from(*a) + 1.0) * 0.5).clamp(0.0, 1.0);
    }
}
