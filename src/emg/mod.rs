//! Signals: EMG envelopes (`filter`, `envelope`), OpenSim's coordinate low-pass
//! (`opensim_filter`), gait events and cycles (`gait`), and user data sets built from them
//! (`dataset`). This stage
//! never runs a simulation: it prepares what `score` judges.

pub mod dataset;
pub mod envelope;
pub mod filter;
pub mod gait;
pub mod opensim_filter;
mod trial_checks;
mod trial_files;
