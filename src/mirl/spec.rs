//! A policy named for `compare`'s `policy` pipeline: which TorchScript file, how its outputs map
//! to excitations, and which tendon it was trained with. Resolved without libtorch, so a build
//! without feature `rl` can say what it cannot run.

use std::path::{Path, PathBuf};

use super::MirlError;

/// How a policy's outputs become excitations (then clamped to [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionScale {
    /// The outputs are excitations (musclebench's own exports; a Stable-Baselines3 PPO policy on
    /// a Box(0, 1) action space, whose `predict` clips).
    Unit,
    /// The outputs lie in [-1, 1] and map to (a + 1) / 2 (a Stable-Baselines3 SAC actor, whose
    /// tanh-squashed actions `predict` unscales to the Box(0, 1) bounds this way).
    Symmetric,
}

impl ActionScale {
    pub fn parse(name: &str) -> Result<ActionScale, MirlError> {
        match name {
            "unit" => Ok(ActionScale::Unit),
            "symmetric" => Ok(ActionScale::Symmetric),
            other => Err(MirlError::Invalid(format!(
                "unknown action scale `{other}` (unit: outputs are excitations; symmetric: \
                 outputs in [-1, 1] map to (a + 1) / 2)"
            ))),
        }
    }

    /// The excitation an output stands for, before the environment's clamp.
    pub fn excitation(self, a: f64) -> f64 {
        match self {
            ActionScale::Unit => a,
            ActionScale::Symmetric => 0.5 * (a + 1.0),
        }
    }
}

/// A policy to roll out: its TorchScript file, its output scale, and whether it drives Millard
/// (elastic) muscles.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PolicySpec {
    pub file: PathBuf,
    pub actions: ActionScale,
    pub elastic: bool,
}

impl PolicySpec {
    /// `path` is a `mirl train` run folder (its `policy.pt`, elastic as its `run.json` says) or
    /// a TorchScript file (elastic as `elastic` says).
    pub fn resolve(
        path: &Path,
        actions: ActionScale,
        elastic: bool,
    ) -> Result<PolicySpec, MirlError> {
        let bad = |p: &Path, m: &dyn std::fmt::Display| {
            MirlError::Invalid(format!("{}: {m}", p.display()))
        };
        if path.is_dir() {
            let file = path.join("policy.pt");
            if !file.is_file() {
                return Err(bad(path, &"a folder without policy.pt (not a mirl run)"));
            }
            let run = path.join("run.json");
            let trained_elastic = match std::fs::read_to_string(&run) {
                Ok(text) => run_elastic(&text).map_err(|e| bad(&run, &e))?,
                Err(_) => elastic,
            };
            return Ok(PolicySpec {
                file,
                actions,
                elastic: trained_elastic || elastic,
            });
        }
        if !path.is_file() {
            return Err(bad(path, &"no such policy file or run folder"));
        }
        Ok(PolicySpec {
            file: path.to_path_buf(),
            actions,
            elastic,
        })
    }

    /// The pipeline's name in the tables.
    pub fn pipeline_name(&self) -> &'static str {
        if self.elastic {
            "policy elastic"
        } else {
            "policy"
        }
    }
}

/// The keys of `mirl train`'s run.json (`run::TrainSpec`'s fields).
pub const RUN_KEYS: [&str; 9] = [
    "model",
    "reference",
    "reward",
    "reward_config",
    "algo",
    "elastic",
    "envs",
    "updates",
    "ppo",
];

/// A run.json's `elastic`, the whole file checked for keys `mirl train` never writes.
fn run_elastic(text: &str) -> Result<bool, String> {
    let json: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let object = json.as_object().ok_or("not a JSON object")?;
    if let Some(key) = object.keys().find(|k| !RUN_KEYS.contains(&k.as_str())) {
        return Err(format!(
            "unknown key `{key}` (a run.json has {})",
            RUN_KEYS.join(", ")
        ));
    }
    object
        .get("elastic")
        .and_then(serde_json::Value::as_bool)
        .ok_or_else(|| "no boolean `elastic`".into())
}
