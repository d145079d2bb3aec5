//! `mjcf`: inspect, build, edit and scale MuJoCo models.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use musclebench::mjcf::{self, Planar, Step, recipe};
use musclebench::{cli, models, sim::Model};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "mjcf",
    version,
    about = "Inspect, build, edit and scale MuJoCo MJCF models"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Where an edit writes.
#[derive(Args)]
struct Output {
    /// The model to edit: an MJCF file or a provisioned name (myofullbody, mm240-3d, mm240-2d).
    model: String,
    /// Output MJCF file.
    #[arg(long)]
    out: PathBuf,
    /// Replace --out if it exists.
    #[arg(long)]
    force: bool,
}

/// Actuators to act on.
#[derive(Args)]
struct Actuators {
    /// Names or glob patterns.
    #[arg(required = true)]
    actuators: Vec<String>,
    /// Also remove the tendons that only the removed actuators used.
    #[arg(long)]
    tendons: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Print nq, nv, nu, muscles, tendons, bodies, equality constraints, independent DoF, mass.
    Info {
        /// A model file (MJCF .xml or .mjb) or a provisioned name.
        model: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Convert an OpenSim model (.osim, OpenSim 3 or 4 format) to MJCF, with its muscle
    /// parameters in NAME.muscles.json; with --report, validate it against OpenSim 4.6.
    FromOsim(mjcf::from_osim::Job),
    /// Build a derived model from a recipe (mm240-3d, mm240-2d, or a recipe .toml).
    Build {
        recipe: String,
        /// Output file; without it the model goes to the cache and its path is printed.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        force: bool,
    },
    /// Scale a model to a subject (OpenSim ScaleSet .xml or TOML factors per body).
    Scale {
        #[command(flatten)]
        io: Output,
        #[arg(long)]
        factors: PathBuf,
        /// Target total mass (kg); masses are scaled uniformly to reach it.
        #[arg(long, allow_negative_numbers = true)]
        mass: Option<f64>,
    },
    /// Remove bodies (names or glob patterns) with their subtrees and everything naming them.
    RemoveBodies {
        #[command(flatten)]
        io: Output,
        #[arg(required = true)]
        bodies: Vec<String>,
    },
    /// Remove joints; their bodies stay rigid at the default pose.
    RemoveJoints {
        #[command(flatten)]
        io: Output,
        #[arg(required = true)]
        joints: Vec<String>,
    },
    /// Lock joints at values (JOINT=VALUE, degrees for hinges, metres for slides).
    LockJoints {
        #[command(flatten)]
        io: Output,
        #[arg(required = true)]
        joints: Vec<String>,
    },
    /// Remove actuators (names or glob patterns).
    RemoveActuators {
        #[command(flatten)]
        io: Output,
        #[command(flatten)]
        select: Actuators,
    },
    /// Keep only the actuators matching the patterns.
    KeepActuators {
        #[command(flatten)]
        io: Output,
        #[command(flatten)]
        select: Actuators,
    },
    /// Fuse a chain of bodies (each the child of the previous) into the first one.
    Fuse {
        #[command(flatten)]
        io: Output,
        #[arg(required = true, num_args = 2..)]
        chain: Vec<String>,
        /// Name of the fused body.
        #[arg(long)]
        name: Option<String>,
        /// Widen the root's joint ranges by the removed joints they drove.
        #[arg(long)]
        widen_coupled_ranges: bool,
    },
    /// Make the model planar: the free joint of --root becomes two slides and a hinge.
    Planar {
        #[command(flatten)]
        io: Output,
        #[arg(long)]
        root: String,
        /// Names of the forward slide, vertical slide and hinge.
        #[arg(long, value_delimiter = ',', default_values = ["pelvis_tx", "pelvis_ty", "pelvis_tilt"])]
        joints: Vec<String>,
        /// World axes, each as x,y,z.
        #[arg(long, value_parser = parse_axis, allow_hyphen_values = true)]
        forward: [f64; 3],
        #[arg(long, value_parser = parse_axis, allow_hyphen_values = true)]
        up: [f64; 3],
        #[arg(long, value_parser = parse_axis, allow_hyphen_values = true)]
        lateral: [f64; 3],
        /// Out-of-plane joints to remove.
        #[arg(long, value_delimiter = ',')]
        remove: Vec<String>,
        /// Turn every remaining hinge about the lateral axis and move every slide in the plane.
        #[arg(long)]
        sagittal_axes: bool,
    },
    /// Add MuscleMimic's mimic sites where their bodies exist.
    AddMimicSites {
        #[command(flatten)]
        io: Output,
    },
}

fn main() -> ExitCode {
    let args = Cli::parse();
    cli::run(|| run(args))
}

/// An axis "x,y,z", non-zero.
fn parse_axis(text: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|c| c.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("`{text}`: {e}"))?;
    match v[..] {
        [x, y, z] if [x, y, z].iter().all(|c| c.is_finite()) && x * x + y * y + z * z > 0.0 => {
            Ok([x, y, z])
        }
        _ => Err(format!("`{text}`: expected a non-zero axis x,y,z")),
    }
}

fn edit(io: &Output, step: Step) -> Result<()> {
    let log = recipe::edit_file(&io.model, &[step], &io.out, io.force)?;
    for line in &log.lines {
        println!("  {line}");
    }
    println!("wrote {}", io.out.display());
    Ok(())
}

fn run(args: Cli) -> Result<()> {
    let why = String::new;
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
        Command::Build {
            recipe: name,
            out,
            force,
        } => {
            let path = match out {
                Some(out) => {
                    if !force && out.exists() {
                        bail!(
                            "{}: already exists; not overwritten (use --force to replace it)",
                            out.display()
                        );
                    }
                    let (doc, log) = recipe::build(&name)?;
                    for line in &log.lines {
                        println!("  {line}");
                    }
                    recipe::write(&doc, &out, force)?;
                    out
                }
                None => recipe::built(&name)?,
            };
            println!("wrote {}", path.display());
            Ok(())
        }
        Command::FromOsim(job) => {
            let outcome = mjcf::from_osim::execute(&job)?;
            let c = &outcome.converted;
            println!(
                "{}: {} bodies, {} joints, {} muscles -> MuJoCo nq {}, nu {}",
                job.osim.display(),
                c.osim.bodies.len(),
                c.osim.joints.len(),
                c.osim.muscles.len(),
                c.model.nq(),
                c.model.nu()
            );
            for n in &c.conversion.notes {
                println!("  note: {n}");
            }
            if let Some(errors) = &outcome.errors {
                let rows = mjcf::from_osim::per_muscle(errors);
                let worst = |f: fn(&(String, f64, f64)) -> f64| {
                    rows.iter().map(f).fold(0.0, f64::max) * 1e3
                };
                println!(
                    "  against OpenSim: worst muscle RMS {:.3} mm (length), {:.3} mm (moment arm)",
                    worst(|r| r.1),
                    worst(|r| r.2)
                );
            }
            for w in &outcome.written {
                println!("wrote {}", w.display());
            }
            Ok(())
        }
        Command::Scale { io, factors, mass } => {
            if let Some(m) = mass
                && !(m.is_finite() && m > 0.0)
            {
                bail!("--mass {m}: must be a positive number of kilograms");
            }
            if !io.force && io.out.exists() {
                bail!(
                    "{}: already exists; not overwritten (use --force to replace it)",
                    io.out.display()
                );
            }
            let factors = mjcf::read_factors(&factors)?;
            let path = models::resolve(&io.model)?;
            let mut doc = mjcf::Document::load(&path)?;
            let mut log = mjcf::EditLog::default();
            mjcf::scale(&mut doc, &factors, mass, &mut log)?;
            recipe::write(&doc, &io.out, io.force)?;
            for line in &log.lines {
                println!("  {line}");
            }
            println!("wrote {}", io.out.display());
            Ok(())
        }
        Command::RemoveBodies { io, bodies } => {
            edit(&io, Step::RemoveBodies { bodies, why: why() })
        }
        Command::RemoveJoints { io, joints } => {
            edit(&io, Step::RemoveJoints { joints, why: why() })
        }
        Command::LockJoints { io, joints } => {
            let mut values = BTreeMap::new();
            for j in &joints {
                let (name, value) = j
                    .split_once('=')
                    .and_then(|(n, v)| Some((n.to_owned(), v.parse::<f64>().ok()?)))
                    .with_context(|| format!("`{j}`: expected JOINT=VALUE"))?;
                values.insert(name, value);
            }
            edit(
                &io,
                Step::LockJoints {
                    joints: values,
                    why: why(),
                },
            )
        }
        Command::RemoveActuators { io, select } => edit(
            &io,
            Step::RemoveActuators {
                actuators: select.actuators,
                tendons: select.tendons,
                why: why(),
            },
        ),
        Command::KeepActuators { io, select } => edit(
            &io,
            Step::KeepActuators {
                actuators: select.actuators,
                tendons: select.tendons,
                why: why(),
            },
        ),
        Command::Fuse {
            io,
            chain,
            name,
            widen_coupled_ranges,
        } => edit(
            &io,
            Step::Fuse {
                chain,
                name,
                widen_coupled_ranges,
                remeasure_over: vec![],
                points: 7,
                why: why(),
            },
        ),
        Command::Planar {
            io,
            root,
            joints,
            forward,
            up,
            lateral,
            remove,
            sagittal_axes,
        } => {
            if joints.len() != 3 {
                bail!("--joints: expected three names (forward slide, vertical slide, hinge)");
            }
            let planar = Planar {
                root,
                joints: [joints[0].clone(), joints[1].clone(), joints[2].clone()],
                forward,
                up,
                lateral,
                remove_joints: remove,
                sagittal_axes,
            };
            edit(&io, Step::Planar { planar, why: why() })
        }
        Command::AddMimicSites { io } => edit(&io, Step::AddMimicSites { why: why() }),
    }
}
