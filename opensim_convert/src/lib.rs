//! Readers and writers for OpenSim files, usable on their own (no dependency on musclebench):
//! Storage tables (`.mot`, `.sto`) now; `.trc` markers, `.osim` muscles and model conversion to
//! MJCF build on it.

pub mod storage;

pub use storage::{Storage, StorageError};
