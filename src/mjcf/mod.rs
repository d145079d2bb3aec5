//! MJCF models: inspection (`mjcf info`), editing, recipes for derived models (MM240-3D and
//! MM240-2D from MyoFullBody) and subject scaling.
//!
//! Editing works on the XML ([`Document`]) because that is what users read and version, with
//! geometry and mass properties taken from MuJoCo's compiled model ([`crate::sim`]) so every
//! number is MuJoCo's own; each edit's result is compiled by libmujoco before it is written.
//! Fusion follows what OpenSim users expect of a weld joint (combined mass properties by the
//! parallel-axis theorem); scaling follows OpenSim's ScaleTool (`Body::scale`,
//! `Muscle::postScale`: fiber and tendon lengths keep their ratio to the path length).

mod defaults;
mod doc;
mod edit;
pub mod from_osim;
mod fuse;
mod info;
mod lengthrange;
pub mod osim_gains;
pub mod recipe;
mod scale;
pub mod spatial;

pub use doc::Document;
pub use edit::{
    MIMIC_SITES, add_mimic_sites, add_sites, glob_match, keep_actuators, lock_joints, prune,
    remove_actuators, remove_bodies, remove_joints,
};
pub use fuse::{Fused, Planar, fuse, make_planar};
pub use info::{ModelInfo, info};
pub use recipe::{Recipe, Step};
pub use scale::{ScaleFactors, read_factors, scale};

use std::path::PathBuf;

/// What the edits did, in order, for the command's summary.
#[derive(Debug, Clone, Default)]
pub struct EditLog {
    pub lines: Vec<String>,
}

impl EditLog {
    pub fn note(&mut self, line: impl Into<String>) {
        self.lines.push(line.into());
    }
}

/// Errors of model editing; each names the file, recipe or item involved.
#[derive(Debug, thiserror::Error)]
pub enum MjcfError {
    #[error("{}: {message}", path.display())]
    Read { path: PathBuf, message: String },
    #[error(transparent)]
    Xml(#[from] opensim_convert::xml::XmlError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error("{0}")]
    Invalid(String),
    #[error("model {model}: no {kind} named or matching `{name}`")]
    NoSuch {
        model: String,
        kind: &'static str,
        name: String,
    },
    #[error("scale file {file}: {message}")]
    Scale { file: String, message: String },
    #[error("recipe {file}: {message}")]
    Recipe { file: String, message: String },
}
