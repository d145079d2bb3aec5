//! Which model outputs stand for which data channels: a TOML map (`[emg]` channel -> muscles,
//! averaged; `[joints]` channel -> coordinate and sign; `[moments]` the same for net joint
//! moments). The built-in map has one such section
//! per built-in data set, for MyoSuite names.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A joint-angle channel's model coordinate.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointMap {
    pub coordinate: String,
    /// Multiplies the model's angle into the data's convention (+1 or -1).
    #[serde(default = "one")]
    pub sign: f64,
}

fn one() -> f64 {
    1.0
}

/// The whole map.
#[derive(Debug, Clone, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    #[serde(default)]
    pub emg: BTreeMap<String, Vec<String>>,
    #[serde(default)]
    pub joints: BTreeMap<String, JointMap>,
    /// A joint-moment channel -> the coordinate whose net moment (N m/kg, the model's sign
    /// convention) stands for it, and the sign that turns it into the data's.
    #[serde(default)]
    pub moments: BTreeMap<String, JointMap>,
}

/// A map that cannot be read, with the file and line.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct MapError {
    pub path: PathBuf,
    pub message: String,
}

impl ChannelMap {
    /// The built-in map for a built-in data set (`src/score/default_map.toml`).
    pub fn builtin_for(dataset: &str) -> Option<ChannelMap> {
        let all: BTreeMap<String, ChannelMap> =
            toml::from_str(include_str!("default_map.toml")).expect("the built-in map parses");
        all.get(dataset).cloned()
    }

    /// Reads a map file.
    pub fn read(path: &Path) -> Result<ChannelMap, MapError> {
        let err = |message: String| MapError {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let map: ChannelMap =
            toml::from_str(&text).map_err(|e| err(e.to_string().replace('\n', " ")))?;
        for (channel, muscles) in &map.emg {
            if muscles.is_empty() {
                return Err(err(format!("EMG channel `{channel}` maps to no muscle")));
            }
        }
        Ok(map)
    }
}
