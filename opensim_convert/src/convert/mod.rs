//! OpenSim .osim models to MuJoCo MJCF: [`read_model`] reads the file, [`convert`] writes the
//! MJCF and records every approximation. Validation against OpenSim's own moment arms and
//! musculotendon lengths lives in musclebench (`mjcf from-osim --report`), which has MuJoCo.

mod between;
mod conversion;
mod emit;
mod equalities;
pub mod frame;
pub mod function;
pub mod kinematics;
mod mjwrap;
pub mod model;
mod oswrap;
pub mod polyfit;
mod read;
mod read_parts;
mod sides;
mod vias;
mod wraps;
pub mod write;

pub use model::OsimModel;
pub use read::read_model;
pub use write::{Conversion, Fit, Options, convert, convert_with};
