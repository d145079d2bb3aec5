//! The data set TOML as serde reads it, and what the loader gathers from its trials.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::emg::envelope::EnvelopeSettings;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct File {
    #[serde(default)]
    pub(super) bins: BTreeMap<String, [f64; 2]>,
    #[serde(default)]
    pub(super) angles: BTreeMap<String, Angle>,
    #[serde(default)]
    pub(super) emg: BTreeMap<String, String>,
    /// Channel -> MVC value, in the envelope's units.
    #[serde(default)]
    pub(super) mvc: BTreeMap<String, f64>,
    /// Electromechanical delay (s).
    #[serde(default)]
    pub(super) delay: f64,
    #[serde(default)]
    pub(super) envelope: Option<EnvelopeSettings>,
    /// Subject mass (kg), for the record.
    pub(super) mass: Option<f64>,
    /// A channel map TOML (model muscles and coordinates to these channels).
    pub(super) map: Option<PathBuf>,
    /// The subject's scale factors: an OpenSim ScaleTool `<ScaleSet>` .xml or a factors TOML
    /// (`mjcf scale`'s formats); `compare` adds each model scaled by them.
    pub(super) scale: Option<PathBuf>,
    /// The `.osim` the IK files were solved on: its knee range decides the knee's sign.
    pub(super) osim: Option<PathBuf>,
    /// ExternalForce body names -> model body names.
    #[serde(default)]
    pub(super) bodies: BTreeMap<String, String>,
    /// Recorded trials' coordinate low-pass (Hz), OpenSim's
    /// `lowpass_cutoff_frequency_for_coordinates`; 0: unfiltered.
    pub(super) ik_cutoff_hz: Option<f64>,
    pub(super) trial: Vec<Trial>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Angle {
    pub(super) column: String,
    #[serde(default = "one")]
    pub(super) sign: f64,
}

pub(super) fn one() -> f64 {
    1.0
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Trial {
    pub(super) ik: Option<PathBuf>,
    pub(super) emg: Option<PathBuf>,
    #[serde(default = "raw")]
    pub(super) emg_kind: String,
    /// An OpenSim ExternalLoads .xml: the trial is run as recorded with these loads.
    pub(super) external_loads: Option<PathBuf>,
    pub(super) grf: Option<PathBuf>,
    pub(super) grf_column: Option<String>,
    /// Multiplies the GRF column into an upward force (C3D plates often measure -Fz).
    #[serde(default = "one")]
    pub(super) grf_sign: f64,
    pub(super) strikes: Option<Vec<f64>>,
    /// Markers (.trc or .c3d) for heel strikes from the kinematics when there is no GRF.
    pub(super) markers: Option<PathBuf>,
    /// The scored (right) heel marker, and the pelvis markers whose mean is the pelvis.
    pub(super) heel: Option<String>,
    #[serde(default)]
    pub(super) pelvis: Vec<String>,
    /// The lab axis the subject walks along (default: the pelvis's travel; needed on a
    /// treadmill).
    pub(super) forward: Option<[f64; 3]>,
    pub(super) speed: Option<f64>,
    pub(super) bin: Option<String>,
}

pub(super) fn raw() -> String {
    "raw".into()
}

/// Cycles of one channel: (bin, recorded, 101 values) each.
pub(super) type Cycles = BTreeMap<String, Vec<(String, bool, Vec<f64>)>>;

/// What the loader keeps while reading trials.
#[derive(Default)]
pub(super) struct Gathered {
    pub(super) angles: Cycles,
    pub(super) emg: Cycles,
}
