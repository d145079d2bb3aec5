//! `compare`: the end-to-end benchmark (rigid against elastic tendon, scored against EMG), and
//! `compare score` for scoring rollouts made elsewhere.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use musclebench::benchmark::{self, Ground, Mode, Options, Progress, Solver};
use musclebench::mirl::{ActionScale, PolicySpec};
use musclebench::solve::{Curves, Pipeline};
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
    /// Data set walked and scored: schwartz2008 (default), falisse2019, or a user data set
    /// TOML: a trial with `external_loads` is run as recorded (its IK, its measured loads), the
    /// other bins' hip, knee and ankle waveforms are walked with Schwartz 2008's Free timing
    /// (docs/method.md).
    #[arg(long, default_value = "schwartz2008")]
    dataset: String,
    /// Models, comma-separated.
    #[arg(long, default_value = "mm240-2d,mm240-3d", value_delimiter = ',')]
    models: Vec<String>,
    /// Pipelines, comma-separated: rigid, elastic, opensim-so (OpenSim's static optimization).
    /// Default: rigid,elastic; with recorded trials also opensim-so.
    #[arg(long, value_delimiter = ',')]
    pipelines: Vec<String>,
    /// inverse (kinematic replay) or track (forward simulation).
    #[arg(long, default_value = "inverse")]
    mode: String,
    /// What carries a walk's feet: carried (the ground reaction the walk was built with, as
    /// external loads; track: contacts off, as CMC), free (placed by each frame's QP) or, in
    /// track mode, contact (MuJoCo's soft contacts).
    #[arg(long, default_value = "carried")]
    ground: String,
    /// How inverse mode solves rigid and elastic: frame (the per-frame QP) or trajectory (the
    /// whole motion at once, direct collocation on IPOPT; docs/method.md says where it stands).
    #[arg(long, default_value = "frame")]
    solver: String,
    /// The elastic muscles' class in the trajectory solve: millard2012 (OpenSim's
    /// Millard2012EquilibriumMuscle, the study's elastic tendon) or degroote-fregly2016
    /// (OpenSim's DeGrooteFregly2016Muscle, MocoInverse's: its curves and activation dynamics,
    /// for a comparison with Moco curve for curve).
    #[arg(long, default_value = "millard2012")]
    curves: String,
    /// Output folder; refused if it exists unless --force. Default: results/DATASET, or the
    /// first free results/DATASET-N.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an existing --out folder.
    #[arg(long)]
    force: bool,
    /// Worker threads (default: all cores; 1 to 10000).
    #[arg(long, value_parser = musclebench::cli::count)]
    threads: Option<usize>,
    /// Speed bins to run, comma-separated (default: all), e.g. "Free,Fast".
    #[arg(long, value_delimiter = ',')]
    bins: Option<Vec<String>>,
    /// Gait cycles per speed bin (the first one only lets activation settle; 1 to 10000).
    #[arg(long, default_value_t = 3, value_parser = musclebench::cli::count)]
    cycles: usize,
    /// MODEL=PATH: roll the policy at PATH (a `mirl train` run folder, or a TorchScript file
    /// such as a Stable-Baselines3 export) out along each bin's reference on MODEL, scored as
    /// the pipeline `policy`. Repeat for more models; needs `--features rl`.
    #[arg(long, value_name = "MODEL=PATH")]
    policy: Vec<String>,
    /// How --policy outputs become excitations: unit (they are excitations) or symmetric (in
    /// [-1, 1], mapped to (a + 1) / 2, as a Stable-Baselines3 SAC actor's).
    #[arg(long, default_value = "unit")]
    policy_actions: String,
    /// A --policy TorchScript file drives Millard elastic muscles (a run folder says so in its
    /// run.json).
    #[arg(long)]
    policy_elastic: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Score rollouts against a data set, with no simulation: CSV (bin, pct_gait, muscle
    /// activations, coordinates in degrees), OpenSim/SCONE .mot/.sto time series cut into
    /// cycles at heel strikes from --grf, or MuscleMimic/LocoMuJoCo trajectory .npz files (cut
    /// at heel strikes from the kinematics). Writes results, tables, figures and report.html.
    Score {
        /// Human data set: schwartz2008, falisse2019, or a user data set .toml.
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
        /// The speed bin the rollouts belong to (.mot/.sto: default the data set's only bin, else Free; .npz: default by each
        /// gait cycle's speed).
        #[arg(long)]
        bin: Option<String>,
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
        None => benchmark(args.run),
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
            let series = score::SeriesOptions {
                grf,
                grf_column,
                bin,
            };
            let (table, files) =
                score::score_files(&human, &model, map.as_deref(), Some(&series), &out, force)?;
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

fn benchmark(a: RunArgs) -> Result<()> {
    let mode = match a.mode.as_str() {
        "inverse" => Mode::Inverse,
        "track" => Mode::Track,
        other => bail!("--mode: unknown mode `{other}` (inverse, track)"),
    };
    let ground = Ground::parse(&a.ground).with_context(|| {
        format!(
            "--ground: unknown ground `{}` (carried, free, contact)",
            a.ground
        )
    })?;
    let solver = Solver::parse(&a.solver).with_context(|| {
        format!(
            "--solver: unknown solver `{}` (trajectory, frame)",
            a.solver
        )
    })?;
    let curves = Curves::parse(&a.curves).with_context(|| {
        format!(
            "--curves: unknown muscle class `{}` (millard2012, degroote-fregly2016)",
            a.curves
        )
    })?;
    if curves != Curves::Millard2012 && solver != Solver::Trajectory {
        bail!(
            "--curves {}: only the trajectory solve has this muscle class; add --solver trajectory",
            a.curves
        );
    }
    let pipelines = a
        .pipelines
        .iter()
        .map(|p| {
            Pipeline::parse(p).with_context(|| {
                format!("--pipelines: unknown pipeline `{p}` (rigid, elastic, opensim-so)")
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let pipelines = (!pipelines.is_empty()).then_some(pipelines);
    if a.cycles < 2 {
        bail!(
            "--cycles {}: need at least 2 (the first one lets activation settle)",
            a.cycles
        );
    }
    let actions = ActionScale::parse(&a.policy_actions).context("--policy-actions")?;
    let policies = a
        .policy
        .iter()
        .map(|p| {
            let (model, path) = p
                .split_once('=')
                .with_context(|| format!("--policy `{p}`: expected MODEL=PATH"))?;
            let spec = PolicySpec::resolve(path.as_ref(), actions, a.policy_elastic)
                .with_context(|| format!("--policy {p}"))?;
            Ok((model.to_owned(), spec))
        })
        .collect::<Result<Vec<_>>>()?;
    let out = match a.out {
        Some(o) => o,
        None => benchmark::fresh_folder(&PathBuf::from("results").join(&a.dataset)),
    };
    let options = Options {
        dataset: a.dataset.clone(),
        models: a.models.clone(),
        pipelines,
        mode,
        solver,
        curves,
        ground,
        cycles: a.cycles,
        bins: a.bins.clone(),
        out,
        force: a.force,
        policies,
        ..Options::default()
    };
    if let Some(n) = a.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the worker threads")?;
    }
    // One bar per stage, each left on screen as it completes.
    let bars = indicatif::MultiProgress::new();
    let current: std::sync::Mutex<Option<indicatif::ProgressBar>> = std::sync::Mutex::new(None);
    let outcome = benchmark::run(&options, &|event| {
        let mut current = current.lock().unwrap_or_else(|e| e.into_inner());
        match event {
            Progress::Stage { name, units } => {
                if let Some(done) = current.take() {
                    done.finish();
                }
                let bar = bars
                    .add(indicatif::ProgressBar::new(units as u64))
                    .with_style(
                        indicatif::ProgressStyle::with_template(&format!(
                            "{name:16} {{bar:40}} {{pos}}/{{len}} {{msg}}"
                        ))
                        .expect("template"),
                    );
                *current = Some(bar);
            }
            Progress::Done(what) => {
                if let Some(bar) = current.as_ref() {
                    bar.inc(1);
                    bar.set_message(what.to_owned());
                }
            }
        }
    })?;
    if let Some(done) = current.lock().unwrap_or_else(|e| e.into_inner()).take() {
        done.finish();
    }
    for n in &outcome.notes {
        eprintln!("note: {n}");
    }
    print!("{}", score::render::markdown(&outcome.table));
    for w in outcome.table.warnings.iter().chain(&outcome.warnings) {
        eprintln!("warning: {w}");
    }
    eprintln!("\nsolver diagnostics (RMS over frames; reserves on joints, residuals on the root):");
    for d in &outcome.diagnostics {
        let what = d.trial.as_deref().unwrap_or(&d.bin);
        eprintln!(
            "  {:9} {:10} {:9} reserve {:7.3} N m (max {:7.2}), root {:6.1} N ({:4.1}% BW) {:6.1} N m, GRF {:.2} BW, QP failures {}, {:.2} ms/frame",
            d.model,
            d.pipeline,
            what,
            d.reserve_rms,
            d.reserve_max,
            d.residual_force_rms_n,
            100.0 * d.residual_force_rms_bw,
            d.residual_moment_rms_nm,
            d.mean_vertical_grf_bw,
            d.qp_failures,
            d.solve_ms_per_frame
        );
        if let (Some(a), Some(w)) = (d.min_com_acceleration, &d.walk) {
            let grf = w.grf_rmse_bw.map_or(String::new(), |(v, f)| {
                format!(", reaction vs data RMSE {v:.2} / {f:.2} BW (vertical / fore-aft)")
            });
            let off = match w.loaded_foot_off_ground {
                Some((frames, height)) if frames > 0 => format!(
                    "; on {frames} leg-frames the data loads a foot the angles hold off the \
                     ground (up to {:.0} mm)",
                    1e3 * height
                ),
                _ => String::new(),
            };
            eprintln!(
                "  {:27} walk: COM acceleration >= {a:.2} m/s^2, lowest foot {:.1} mm deep to {:.1} mm high{grf}{off}",
                "",
                1e3 * w.penetration_m,
                1e3 * w.float_m,
            );
        }
        let show = |ranges: &[[usize; 2]]| {
            let parts: Vec<String> = ranges
                .iter()
                .map(|[a, b]| {
                    if a == b {
                        format!("{a}")
                    } else {
                        format!("{a}-{b}")
                    }
                })
                .collect();
            parts.join(", ")
        };
        if !d.reserve_frame_ranges.is_empty() {
            eprintln!(
                "  {:27} reserves over 1 N m on frames {} (of {})",
                "",
                show(&d.reserve_frame_ranges),
                d.frames
            );
        }
        if !d.reserve_joints.is_empty() {
            let worst: Vec<String> = d
                .reserve_joints
                .iter()
                .take(4)
                .map(|j| format!("{} {:.1} ({:.0})", j.joint, j.rms, j.max))
                .collect();
            eprintln!(
                "  {:27} reserves by joint, RMS (max): {}",
                "",
                worst.join(", ")
            );
        }
        if let Some(t) = &d.trajectory {
            let failed = if t.solved {
                String::new()
            } else {
                format!(
                    "; NOT SOLVED, every frame marked failed; worst row: {} ({:.2e})",
                    t.worst_row, t.max_violation
                )
            };
            eprintln!(
                "  {:27} trajectory: IPOPT {}, {} iterations, {:.1} s{failed}",
                "", t.status, t.iterations, t.seconds
            );
        }
        if !d.qp_failure_ranges.is_empty() {
            eprintln!(
                "  {:27} QP not converged on frames {}",
                "",
                show(&d.qp_failure_ranges)
            );
        }
        if let (Some(done), Some(total), Some(fell)) = (d.completed_s, d.reference_s, d.fell) {
            eprintln!(
                "  {:9} {:7} {:9} tracked {:.2} of {:.2} s{}, joints {:.2} deg RMS{}, root {:.3} m RMS",
                "",
                "",
                "",
                done,
                total,
                if fell { " (fell)" } else { "" },
                d.joint_tracking_rms_deg.unwrap_or(f64::NAN),
                d.worst_tracked_joint
                    .as_ref()
                    .map(|(j, e)| format!(" (worst {j} {e:.2})"))
                    .unwrap_or_default(),
                d.root_tracking_rms_m.unwrap_or(f64::NAN)
            );
        }
    }
    eprintln!("wall time:");
    for (stage, s) in &outcome.stages {
        eprintln!("  {stage:22} {s:6.1} s");
    }
    eprintln!("wrote:");
    let trials = options.out.join("trials");
    let (per_trial, main): (Vec<&PathBuf>, Vec<&PathBuf>) =
        outcome.files.iter().partition(|f| f.starts_with(&trials));
    for f in main {
        eprintln!("  {}", f.display());
    }
    if !per_trial.is_empty() {
        eprintln!(
            "  {}/: {} per-frame activation and force .sto files (OpenSim's StaticOptimization layout)",
            trials.display(),
            per_trial.len()
        );
    }
    Ok(())
}
