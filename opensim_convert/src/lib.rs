//! Readers and writers for OpenSim files, usable on their own (no dependency on musclebench):
//! Storage tables (`.mot`, `.sto`), the muscles and markers of `.osim` models, ExternalLoads files;
//! `.trc` markers and model conversion to MJCF build on them.

pub mod convert;
pub mod external_loads;
pub mod markers;
pub mod osim;
pub mod storage;
pub mod trc;
pub mod xml;

pub use external_loads::{Applied, BoundLoads, ExternalForce, ExternalLoads, LoadsError};
pub use markers::{OsimMarker, read_markers};
pub use osim::{OsimError, OsimMuscle, read_muscles};
pub use storage::{Storage, StorageError};
pub use trc::{Trc, TrcError};
