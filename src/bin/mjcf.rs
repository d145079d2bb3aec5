//! `mjcf`: inspect (and, as they land, edit) MuJoCo models.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use musclebench::{cli, mjcf, models, sim::Model};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "mjcf", version, about = "Inspect and edit MuJoCo MJCF models")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print nq, nv, nu, muscles, tendons, bodies, equality constraints, independent DoF, mass.
    Info {
        /// A model file (MJCF .xml or .mjb) or a provisioned name (myofullbody).
        model: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Build a derived model from a recipe (mm240-3d, mm240-2d). Not built yet.
    Build {
        recipe: String,
        #[arg(long)]
        out: Option<String>,
    },
    /// Scale a model to a subject. Not built yet.
    Scale {
        model: String,
        #[arg(long)]
        factors: String,
        #[arg(long)]
        out: String,
    },
}

fn main() -> ExitCode {
    let args = Cli::parse();
    cli::run(|| run(args))
}

fn run(args: Cli) -> Result<()> {
    match args.command {
        Command::Info { model, json } => {
            let path = models::resolve(&model)?;
            let model = Model::from_file(&path)?;
            let info = mjcf::info(&model);
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&info).context("serialising info")?
                );
            } else {
                println!("{info}");
            }
            Ok(())
        }
        Command::Build { .. } => cli::not_built("mjcf build", 3),
        Command::Scale { .. } => cli::not_built("mjcf scale", 3),
    }
}
