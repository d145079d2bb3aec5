//! `retarget`: fit recorded motion onto an MJCF model (GMR-style), write a MuscleMimic reference.

use clap::Parser;
use musclebench::cli;
use std::process::ExitCode;

/// Retarget a motion (OpenSim IK .mot, markers, or a data set's gait cycle) onto a model.
#[derive(Parser)]
#[command(name = "retarget", version)]
struct Cli {
    /// Motion file or data set name.
    #[arg(long)]
    motion: String,
    /// Target model (file or provisioned name).
    #[arg(long)]
    target: String,
    /// Output trajectory (.npz, MuscleMimic layout).
    #[arg(long)]
    out: String,
    /// Source model of the motion.
    #[arg(long)]
    source: Option<String>,
    /// Analysis JSON with the fit's quality metrics.
    #[arg(long)]
    report: Option<String>,
    /// Fitted coordinates as an OpenSim .mot.
    #[arg(long)]
    mot: Option<String>,
}

fn main() -> ExitCode {
    let _args = Cli::parse();
    cli::run(|| cli::not_built("retarget", 6))
}
