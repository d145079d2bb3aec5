//! What a benchmark run is asked to do: the data set, models and pipelines, how activations are
//! found (`Mode`, `Solver`), and what carries a walk's feet (`Ground`).

use std::path::PathBuf;

use crate::mirl::PolicySpec;
use crate::solve::{Curves, Pipeline};

/// How the activations are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Kinematic replay: inverse dynamics of the reference, muscle redundancy per frame.
    Inverse,
    /// Computed muscle control of a forward MuJoCo simulation along the reference.
    Track,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Inverse => "inverse",
            Mode::Track => "track",
        }
    }
}

/// What carries a walk's feet (recorded trials always apply their own plates).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Ground {
    /// The ground reaction the carried walk was built with (`retarget::carry`: it balances the
    /// whole body and follows the data set's reaction where it has one), applied as external
    /// loads at the feet, as a recorded trial applies its plates; in `track`, with MuJoCo's
    /// contacts off, as CMC applies measured loads.
    Carried,
    /// Placed by each frame's QP at the foot points, together with the activations; in `track`,
    /// the per-frame replay's placed reaction applied as loads.
    Free,
    /// `track` only: MuJoCo's own soft contacts between the feet and the floor.
    Contact,
}

impl Ground {
    pub fn name(self) -> &'static str {
        match self {
            Ground::Carried => "carried",
            Ground::Free => "free",
            Ground::Contact => "contact",
        }
    }

    pub fn parse(name: &str) -> Option<Ground> {
        [Ground::Carried, Ground::Free, Ground::Contact]
            .into_iter()
            .find(|s| s.name() == name)
    }
}

/// How `inverse` mode solves the rigid and elastic pipelines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// Over the whole motion at once: direct collocation on IPOPT (`solve::trajectory`).
    Trajectory,
    /// Frame after frame: the per-frame QP (`solve::inverse`).
    Frame,
}

impl Solver {
    pub fn name(self) -> &'static str {
        match self {
            Solver::Trajectory => "trajectory",
            Solver::Frame => "frame",
        }
    }

    pub fn parse(name: &str) -> Option<Solver> {
        [Solver::Trajectory, Solver::Frame]
            .into_iter()
            .find(|s| s.name() == name)
    }

    /// Whether `pipeline` in `mode` is solved over the whole motion (opensim-so, OpenSim's
    /// static optimization, and `track` are always per frame).
    pub fn whole_motion(self, mode: Mode, pipeline: Pipeline) -> bool {
        self == Solver::Trajectory && mode == Mode::Inverse && pipeline != Pipeline::OpenSimSo
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    pub dataset: String,
    pub models: Vec<String>,
    /// None: the data set's default (rigid and elastic; with recorded trials also
    /// opensim-so). Some(empty) runs only `policies`.
    pub pipelines: Option<Vec<Pipeline>>,
    pub mode: Mode,
    /// How `inverse` mode solves the rigid and elastic pipelines.
    pub solver: Solver,
    /// The elastic muscles' class in the trajectory solve (`solve::Curves`).
    pub curves: Curves,
    /// What carries a walk's feet.
    pub ground: Ground,
    /// Source model the data set's walk is posed on.
    pub source: String,
    pub cycles: usize,
    pub frames_per_cycle: usize,
    /// Speed bins to run (None: all of the data set's).
    pub bins: Option<Vec<String>>,
    pub out: PathBuf,
    pub force: bool,
    /// Trained policies rolled out as a `policy` pipeline, by model name (feature `rl`).
    pub policies: Vec<(String, PolicySpec)>,
}

impl Options {
    /// The trajectory solve's settings for this run: the defaults, with its muscle class.
    pub fn trajectory_settings(&self) -> crate::solve::TrajectoryOptions {
        crate::solve::TrajectoryOptions {
            curves: self.curves,
            ..Default::default()
        }
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            dataset: "schwartz2008".into(),
            models: vec!["mm240-2d".into(), "mm240-3d".into()],
            pipelines: None,
            mode: Mode::Inverse,
            solver: Solver::Frame,
            curves: Curves::Millard2012,
            ground: Ground::Carried,
            source: "mm240-3d".into(),
            cycles: 3,
            frames_per_cycle: 100,
            bins: None,
            out: PathBuf::from("results/schwartz2008"),
            force: false,
            policies: Vec::new(),
        }
    }
}
