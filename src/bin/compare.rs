//! `compare`: the end-to-end benchmark (rigid against elastic tendon, scored against EMG).

use clap::Parser;
use musclebench::cli;
use std::process::ExitCode;

/// Run the benchmark: retarget the data set's motion onto the models, solve for muscle
/// activations with the rigid (MuJoCo) and elastic (Millard 2012) tendon, score against EMG.
#[derive(Parser)]
#[command(name = "compare", version)]
struct Cli {
    /// Data set: schwartz2008 (default), falisse2019, or a data set TOML.
    #[arg(long, default_value = "schwartz2008")]
    dataset: String,
    /// Models, comma-separated.
    #[arg(long, default_value = "mm240-2d,mm240-3d", value_delimiter = ',')]
    models: Vec<String>,
    /// Pipelines, comma-separated.
    #[arg(long, default_value = "rigid,elastic", value_delimiter = ',')]
    pipelines: Vec<String>,
    /// inverse (kinematic replay) or track (forward simulation).
    #[arg(long, default_value = "inverse")]
    mode: String,
    /// Output folder.
    #[arg(long, default_value = "results")]
    out: String,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

fn main() -> ExitCode {
    let _args = Cli::parse();
    cli::run(|| cli::not_built("compare", 7))
}
