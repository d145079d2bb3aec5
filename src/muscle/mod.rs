//! Musculotendon models behind one small interface (MTU length and velocity in, forces out,
//! states advanced):
//! - [`mujoco`]: MuJoCo's rigid-tendon muscle, mirroring libmujoco (tested against it);
//! - [`millard`]: OpenSim's Millard2012EquilibriumMuscle with an elastic tendon, pure numerics
//!   that never touch `sim`, tested against OpenSim 4.6's own numbers;
//! - [`degroote`]: OpenSim's DeGrooteFregly2016Muscle curves and activation dynamics (what
//!   MocoInverse solves with), an option of the trajectory solve.

pub mod degroote;
pub mod millard;
pub mod mujoco;
pub mod sources;

/// Errors of the muscle models; each names the muscle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MuscleError {
    #[error("muscle {muscle}: {what} = {value} {why}")]
    Parameter {
        muscle: String,
        what: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("muscle {muscle}: {what} is not finite")]
    NonFinite { muscle: String, what: &'static str },
    #[error("muscle {muscle}: activation {value} is outside [0, 1]")]
    Activation { muscle: String, value: f64 },
    #[error(
        "muscle {muscle}: MTU length {mtu_length} m is shorter than the minimum fiber length along the tendon ({min} m)"
    )]
    MtuTooShort {
        muscle: String,
        mtu_length: f64,
        min: f64,
    },
    #[error("muscle {muscle}: {what} did not converge")]
    NoConvergence { muscle: String, what: &'static str },
    #[error(
        "muscle {muscle}: undamped model is singular here (activation, active force-length or cos(pennation) is 0)"
    )]
    Singular { muscle: String },
    #[error("muscle {muscle}: integration step fell below its minimum at t = {time} s")]
    StepTooSmall { muscle: String, time: f64 },
    /// A parameter source (muscle map, converted model's sidecar) could not be read.
    #[error("{0}")]
    Source(String),
}
