//! `muscle`: the musculotendon models on their own (Millard 2012 against OpenSim's numbers).

use clap::{Parser, Subcommand};
use musclebench::cli;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "muscle",
    version,
    about = "Run the musculotendon models on their own"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Integrate one muscle over a case (reference dynNN.json format); write a CSV.
    Simulate {
        case: String,
        #[arg(long)]
        out: String,
    },
    /// Solve static equilibrium for the rows of a CSV (reference static.csv inputs).
    Equilibrium {
        input: String,
        #[arg(long)]
        out: String,
    },
    /// Sample the curves (reference curves.json layout).
    Curves {
        #[arg(long)]
        out: String,
    },
}

fn main() -> ExitCode {
    let args = Cli::parse();
    let name = match args.command {
        Command::Simulate { .. } => "muscle simulate",
        Command::Equilibrium { .. } => "muscle equilibrium",
        Command::Curves { .. } => "muscle curves",
    };
    cli::run(|| cli::not_built(name, 4))
}
