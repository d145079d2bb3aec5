//! Signals: EMG envelopes (`filter`, `envelope`) and gait events and cycles (`gait`). This stage
//! never runs a simulation: it prepares what `score` judges.

pub mod envelope;
pub mod filter;
pub mod gait;
