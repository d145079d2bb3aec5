//! Muscle redundancy: the activations that produce a reference motion.
//!
//! `inverse` (kinematic replay): per frame, inverse dynamics without constraint forces
//! (`mj_rne` with armature and passive forces), projected on the independent coordinates
//! (T' tau, which removes the workless knee-coupling forces); then a convex QP ([`qp`]) over
//! the muscles' activations and the ground reaction at the feet's contact points:
//!
//!   min sum a_m^2 + w ||T' (sum_m L_q,m' f_m(a_m) + sum_c J_c' F_c) - T' tau||^2,
//!   0 <= a <= 1 within what activation dynamics reach from the previous frame, F_z >= 0,
//!
//! where the residual on joint rows is the reserve torque and on root rows the residual force.
//! Each muscle's force is affine in activation: exactly for MuJoCo's rigid muscle
//! (f = gain a + bias); for the elastic Millard muscle, the tendon force at a frame is the
//! tangent in the activation held over the frame before, from integrating the fiber state over
//! that frame (error-controlled) and the fiber's sensitivity to that activation, re-linearised
//! once at the solution; the chosen activation then advances the state along the tangent (or
//! by a fresh integration when it lands far from the tangent's point). See docs/method.md.
//!
//! A recorded trial's measured external loads (force plates, [`loads`]) replace the contact
//! variables: inverse dynamics is then tau - J' F_ext, as OpenSim's InverseDynamicsTool has
//! it. The `opensim-so` pipeline is OpenSim 4.6's StaticOptimization on the same QP: the sum
//! of squared activations and reserve controls, each muscle's force its activation times its
//! active fiber force along a rigid tendon, no activation dynamics (see [`Pipeline`]).
//!
//! `track` (`track::track`): the same QP at every step of a forward MuJoCo simulation, at the
//! simulated state, for the reference's accelerations plus PD feedback, with the ground reaction
//! from MuJoCo's own contacts (`mj_inverse`) or the measured loads; reserves and residuals are
//! applied, as CMC's. `problem` holds what every solver shares, `frame` the per-frame problem,
//! `fiber` the elastic muscle between frames.

pub mod collocation;
mod fiber;
mod frame;
pub mod inverse;
pub mod ipopt;
pub mod loads;
pub mod problem;
pub mod qp;
mod rows;
pub mod track;

pub use collocation::{Curves, Hessian, TrajectoryOptions, TrajectoryReport, trajectory};
pub use inverse::{inverse, inverse_carried, inverse_qps, inverse_with_loads};
pub use loads::MeasuredLoads;
pub use problem::{ElasticMuscles, InverseOptions, InverseResult, Pipeline};
pub use track::{TrackOptions, TrackReport, track, track_with_loads};

/// Errors of the solvers.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    Muscle(#[from] crate::muscle::MuscleError),
    #[error("{0}")]
    Invalid(String),
}
