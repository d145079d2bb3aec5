//! `compare`: the end-to-end benchmark (rigid against elastic tendon, scored against EMG), and
//! `compare score` for scoring rollouts made elsewhere.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use musclebench::{cli, score};

/// Run the benchmark: retarget the data set's motion onto the models, solve for muscle
/// activations with the rigid (MuJoCo) and elastic (Millard 2012) tendon, score against EMG.
#[derive(Parser)]
#[command(name = "compare", version)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Args)]
struct RunArgs {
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

#[derive(Subcommand)]
enum Command {
    /// Score rollouts against a data set, with no simulation: CSV (bin, pct_gait, muscle
    /// activations, coordinates in degrees), or OpenSim/SCONE .mot/.sto time series cut into
    /// cycles at heel strikes from --grf. Writes results, tables, figures and report.html.
    Score {
        /// Human data set (schwartz2008).
        #[arg(long, default_value = "schwartz2008")]
        human: String,
        /// Rollout files, one per model.
        #[arg(long, required = true, num_args = 1..)]
        model: Vec<PathBuf>,
        /// Output folder (written as a whole; refused if it exists, unless --force).
        #[arg(long)]
        out: PathBuf,
        /// Channel map TOML (default: the built-in map for MyoSuite names).
        #[arg(long)]
        map: Option<PathBuf>,
        /// For .mot/.sto rollouts: Storage file with the scored side's vertical GRF.
        #[arg(long)]
        grf: Option<PathBuf>,
        /// Column of --grf holding the vertical force.
        #[arg(long, default_value = "ground_force_vy")]
        grf_column: String,
        /// For .mot/.sto rollouts: the speed bin the recording belongs to.
        #[arg(long, default_value = "Free")]
        bin: String,
        /// Replace an existing output folder.
        #[arg(long)]
        force: bool,
    },
}

fn main() -> ExitCode {
    let args = Cli::parse();
    cli::run(|| run(args))
}

fn run(args: Cli) -> Result<()> {
    match args.command {
        None => {
            let _ = args.run;
            cli::not_built("compare", 7)
        }
        Some(Command::Score {
            human,
            model,
            out,
            map,
            grf,
            grf_column,
            bin,
            force,
        }) => {
            let series = grf.map(|grf| score::SeriesOptions {
                grf,
                grf_column,
                bin,
            });
            let (table, files) =
                score::score_files(&human, &model, map.as_deref(), series.as_ref(), &out, force)?;
            print!("{}", score::render::markdown(&table));
            for w in &table.warnings {
                eprintln!("warning: {w}");
            }
            eprintln!("wrote:");
            for f in files {
                eprintln!("  {}", f.display());
            }
            Ok(())
        }
    }
}
