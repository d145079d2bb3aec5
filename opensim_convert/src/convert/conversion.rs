//! What a conversion returns ([`Conversion`], with its [`Fit`]s) and the choices it takes
//! ([`Options`]).

use std::collections::BTreeSet;

/// One fitted joint equality.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The MuJoCo joint the equality sets.
    pub joint: String,
    /// The coordinate that drives it.
    pub driver: String,
    /// Largest |OpenSim function - fit| over the driver's range (m or rad).
    pub max_error: f64,
    pub slide: bool,
    /// 4, or 8 for the composite through helper joints ([`super::polyfit`]).
    pub degree: usize,
}

/// The converted model.
#[derive(Debug, Clone)]
pub struct Conversion {
    pub mjcf: String,
    /// Approximations and elements not carried, one line each.
    pub notes: Vec<String>,
    pub fits: Vec<Fit>,
    /// MuJoCo joint names in qpos order with their default values.
    pub default_qpos: Vec<(String, f64)>,
    /// Muscle name -> its tendon's name.
    pub tendons: Vec<(String, String)>,
}

/// Choices the conversion leaves to the caller.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Wrap objects whose OpenSim quadrant is enforced with a MuJoCo side site for every
    /// muscle (by default none: see [`super::wraps`]).
    pub side_sites: BTreeSet<String>,
    /// Leave every other quadrant unenforced, MuJoCo wrapping the shorter way, instead of giving
    /// a muscle's wrap a side site where OpenSim's rule says it helps ([`super::sides`]).
    pub shorter_side: bool,
}
