//! MJCF models: inspection (`mjcf info`) now; editing, recipes and subject scaling build on it.
//! Everything is validated by compiling through [`crate::sim`].

mod info;

pub use info::{ModelInfo, info};
