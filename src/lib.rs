//! musclebench: how faithfully muscle-driven simulation reproduces human muscle activity.
//!
//! Stages, in the order data flows (see docs/architecture.md):
//! [`sim`] (the only code that touches libmujoco) -> [`mjcf`] (model inspection and editing) ->
//! retarget -> muscle -> solve -> emg/score. [`provision`] and [`models`] bring in the pinned
//! third-party inputs.

pub mod benchmark;
pub mod cli;
pub mod emg;
pub mod io;
pub mod mirl;
pub mod mjcf;
pub mod models;
pub mod muscle;
pub mod provision;
pub mod retarget;
pub mod score;
pub mod sim;
pub mod solve;
