//! OpenSim's `Millard2012EquilibriumMuscle` (Millard et al. 2013, J Biomech Eng 135(2)),
//! equation for equation: quintic Bezier curves (`bezier`, `curves`), fixed-width pennation and
//! parameters (`params`), the damped and undamped equilibrium for fiber velocity and the
//! per-instant outputs (`state`), initial fiber equilibrium (`equilibrium`), and error-controlled
//! integration of activation and fiber length (`integrate`). See docs/method.md and
//! ../shared/notes/millard.md.

pub mod bezier;
pub mod cases;
pub mod curves;
pub mod drive;
pub mod equilibrium;
pub mod inextensible;
pub mod integrate;
pub mod params;
pub mod state;

pub use curves::{CurveParams, CurveSet};
pub use equilibrium::{Equilibrium, EquilibriumStatus};
pub use integrate::{Drive, Method, MuscleState, Stats, Tolerance, integrate_many};
pub use params::{Millard, MillardParams, Pennation};
pub use state::MillardOutputs;
