//! `muscle`: the musculotendon models on their own (Millard 2012 against OpenSim's numbers).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use musclebench::cli;
use musclebench::io::{csv::Table, write_atomic};
use musclebench::muscle::millard::{Tolerance, cases};

#[derive(Parser)]
#[command(
    name = "muscle",
    version,
    about = "Run the musculotendon models on their own"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Replace output files that already exist.
    #[arg(long, global = true)]
    force: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Integrate one Millard muscle over a case (reference dynNN.json format); write a CSV with
    /// the reference's columns and times.
    Simulate {
        case: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Local error tolerance of the integrator (activation, normalised fiber length).
        #[arg(long, default_value_t = Tolerance::tight().accuracy, allow_negative_numbers = true)]
        accuracy: f64,
    },
    /// Static equilibrium for the rows of a CSV with static.csv's input columns; write them
    /// back with the output columns filled.
    Equilibrium {
        input: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Sample the default curves (damped and undamped) in curves.json's layout.
    Curves {
        #[arg(long)]
        out: PathBuf,
    },
    /// Millard parameters for the muscles of an MJCF model, with the source of each (CSV).
    Params {
        /// Model file or provisioned name (myofullbody).
        model: String,
        /// OpenSim model for pennation (and lengths with --lengths osim).
        #[arg(long, default_value_os_t = musclebench::muscle::sources::default_osim())]
        osim: PathBuf,
        /// HyFyDy model for pennation where the OpenSim model lacks the muscle.
        #[arg(long, default_value_os_t = musclebench::muscle::sources::default_hfd())]
        hfd: PathBuf,
        /// Where optimal fiber and tendon slack lengths come from.
        #[arg(long, value_enum, default_value = "mjcf")]
        lengths: musclebench::muscle::sources::LengthSource,
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let args = Cli::parse();
    cli::run(|| run(args))
}

fn run(args: Cli) -> Result<()> {
    match args.command {
        Command::Simulate {
            case,
            out,
            accuracy,
        } => {
            let c = cases::DynamicCase::read(&case)?;
            let tol = Tolerance {
                accuracy,
                ..Tolerance::tight()
            };
            let samples = c
                .simulate(&tol)
                .with_context(|| case.display().to_string())?;
            cases::write_samples(&out, &samples, args.force)?;
            eprintln!("wrote {} rows to {}", samples.len(), out.display());
        }
        Command::Equilibrium { input, out } => {
            let table = Table::read(&input)?;
            let solved =
                cases::solve_static(&table).with_context(|| input.display().to_string())?;
            cases::write_static(&out, &table, &solved, args.force)?;
            eprintln!("wrote {} rows to {}", solved.len(), out.display());
        }
        Command::Params {
            model,
            osim,
            hfd,
            lengths,
            out,
        } => {
            use musclebench::muscle::sources::{self, Source};
            let model = musclebench::sim::Model::from_file(musclebench::models::resolve(&model)?)?;
            let osim_muscles = opensim_convert::read_muscles(&osim)?;
            let hfd_muscles = musclebench::io::hfd::read_muscles(&hfd)?;
            let map = sources::MuscleMap::builtin()?;
            let rows = sources::millard_params(&model, &osim_muscles, &hfd_muscles, &map, lengths);
            let (header, body) = sources::table_rows(&rows);
            musclebench::io::csv::write(&out, &header, body, args.force)?;
            let count = |f: &dyn Fn(&sources::SourcedParams) -> Source, s: Source| {
                rows.iter().filter(|r| f(r) == s).count()
            };
            eprintln!(
                "wrote {} muscles to {}: pennation from osim {}, hfd {}, default 0 {}; lengths from {:?}",
                rows.len(),
                out.display(),
                count(&|r| r.pennation, Source::Osim),
                count(&|r| r.pennation, Source::Hfd),
                count(&|r| r.pennation, Source::Default),
                lengths
            );
        }
        Command::Curves { out } => {
            let json = serde_json::to_string_pretty(&cases::curve_samples())?;
            write_atomic(&out, json.as_bytes(), args.force)?;
            eprintln!("wrote {}", out.display());
        }
    }
    Ok(())
}
