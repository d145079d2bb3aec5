//! The one safe wrapper over libmujoco 3.17 (through mujoco-rs 7): every stage that needs MuJoCo
//! goes through here, and this module imports no stage.
//!
//! - [`Model`]: a compiled, immutable `mjModel` shared by threads (`Arc`), with name-to-index
//!   maps ([`Index`]) for joints, actuators (muscles flagged), tendons, sites and bodies.
//! - [`Data`]: one `mjData` per thread. Given qpos/qvel it yields musculotendon lengths and
//!   velocities, the dense moment-arm matrix, site poses and Jacobians, inverse dynamics
//!   (`mj_inverse`) and forward steps.
//!
//! Conventions. MuJoCo's `actuator_moment` is the transmission Jacobian dL/dq. Biomechanics (and
//! OpenSim's `computeMomentArm`) defines the moment arm as r = -dL/dq, so that a muscle's tension
//! F >= 0 produces the joint torque r*F. [`Data::moment_arms`] returns r in that convention;
//! [`Data::length_jacobian`] returns MuJoCo's dL/dq. Units are SI throughout (m, rad, N, N m, s).
//!
//! ```
//! use musclebench::sim::Model;
//! // A slider whose tendon length is the slider coordinate plus 0.5 m.
//! let xml = r#"<mujoco><worldbody><site name="o" pos="-0.5 0 0"/>
//!   <body><joint name="x" type="slide" axis="1 0 0"/><geom size="0.1" mass="1"/>
//!   <site name="i"/></body></worldbody>
//!   <tendon><spatial name="t"><site site="o"/><site site="i"/></spatial></tendon></mujoco>"#;
//! let model = Model::from_xml_str(xml, "doc_slider").unwrap();
//! let mut data = model.make_data();
//! data.set_kinematics(&[0.25], &[0.1]).unwrap();
//! assert!((data.tendon_lengths()[0] - 0.75).abs() < 1e-12);
//! assert!((data.tendon_velocities()[0] - 0.1).abs() < 1e-12);
//! ```

mod data;
mod geometry;
mod index;
mod model;

pub use data::Data;
pub use geometry::{BodyFrame, GeomShape, JointCoupling, TrajectoryArrays};
pub use index::{ActuatorInfo, BodyInfo, Index, JointInfo, JointKind, SiteInfo, TendonInfo};
pub use model::{EqualityInfo, Model, MuscleParams};

use std::path::PathBuf;

/// MuJoCo's multi-line messages ("Error: ...\nElement name ..., line 3") on one line.
fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// Errors of the MuJoCo wrapper; each names the model file or the item involved.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// MuJoCo rejected the model; `message` is MuJoCo's own text, verbatim (shown on one line).
    #[error("{file}: MuJoCo could not load the model: {}", one_line(.message))]
    Compile { file: String, message: String },
    /// The model file does not exist.
    #[error("{}: no such model file", .0.display())]
    MissingFile(PathBuf),
    /// A name that the model does not have.
    #[error("model {model}: no {kind} named `{name}`")]
    UnknownName {
        model: String,
        kind: &'static str,
        name: String,
    },
    /// A vector whose length does not fit the model.
    #[error("model {model}: {what} has length {got}, the model needs {expected}")]
    Length {
        model: String,
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A state that contains NaN or infinity.
    #[error("model {model}: {what} holds a non-finite value at index {index}")]
    NonFinite {
        model: String,
        what: &'static str,
        index: usize,
    },
}
