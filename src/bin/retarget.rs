//! `retarget`: fit a motion onto an MJCF model (GMR-style) and write the reference.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Parser;
use musclebench::retarget::{self, Analysis, fit};
use musclebench::{cli, models, sim::Model};
use std::process::ExitCode;

/// Retarget a motion onto a model: today a data set's normalised gait cycle (schwartz2008[:BIN])
/// turned into a periodic walk on the source model.
#[derive(Parser)]
#[command(name = "retarget", version)]
struct Cli {
    /// An OpenSim IK .mot/.sto, or a data set and speed bin, e.g. `schwartz2008:Free`.
    #[arg(long)]
    motion: String,
    /// For .mot motion: coordinate map TOML ([coordinates] name = { from, sign }); default: the
    /// gait2392 family's (knee sign, lumbar_extension).
    #[arg(long)]
    coordinates: Option<PathBuf>,
    /// For .mot motion: skip columns the source model has no coordinate for.
    #[arg(long)]
    ignore_missing: bool,
    /// Target model (file or provisioned name: mm240-2d, mm240-3d, myofullbody).
    #[arg(long)]
    target: String,
    /// Output: a MuscleMimic / LocoMuJoCo trajectory (.npz) or the coordinates as an OpenSim .mot.
    #[arg(long)]
    out: PathBuf,
    /// Source model the motion is posed on.
    #[arg(long, default_value = "mm240-3d")]
    source: String,
    /// Analysis JSON with the fit's quality metrics.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Match table (TOML: [sites] name = { position, rotation }); default: MuscleMimic's sites.
    #[arg(long)]
    sites: Option<PathBuf>,
    /// Gait cycles to write.
    #[arg(long, default_value_t = 3)]
    cycles: usize,
    /// Frames per gait cycle.
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Replace existing outputs.
    #[arg(long)]
    force: bool,
}

fn main() -> ExitCode {
    let args = Cli::parse();
    cli::run(|| run(args))
}

fn run(args: Cli) -> Result<()> {
    let npz = args.out.extension().is_some_and(|e| e == "npz");
    if !npz && args.out.extension().is_none_or(|e| e != "mot") {
        bail!(
            "{}: --out must end in .npz (MuscleMimic trajectory) or .mot (OpenSim coordinates)",
            args.out.display()
        );
    }
    for p in std::iter::once(&args.out).chain(args.report.as_ref()) {
        if p.exists() && !args.force {
            bail!(
                "{}: already exists; not overwritten (use --force to replace it)",
                p.display()
            );
        }
    }
    let source = Model::from_file(models::resolve(&args.source)?)?;
    let target = Model::from_file(models::resolve(&args.target)?)?;
    let weights = match &args.sites {
        Some(p) => fit::read_match_file(p)?,
        None => fit::read_match(fit::DEFAULT_MATCH, "default match table")?,
    };
    let bar = indicatif::ProgressBar::new_spinner()
        .with_message(format!("fitting {} onto {}", args.motion, args.target));
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let recorded = [".mot", ".sto"].iter().any(|e| args.motion.ends_with(e));
    let reference = if recorded {
        let storage = opensim_convert::Storage::read(&args.motion)?;
        let map = match &args.coordinates {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?;
                retarget::source::read_map(&text, &p.display().to_string())?
            }
            None => retarget::source::read_map(
                retarget::source::OPENSIM_COORDINATES,
                "built-in OpenSim map",
            )?,
        };
        let (fps, poses) = retarget::source::mot_poses(
            &source,
            &storage,
            &args.motion,
            &map,
            args.ignore_missing,
        )?;
        retarget::recorded::recorded_reference(&source, &target, &poses, fps, &weights)?
    } else {
        let bin = retarget::dataset_bin(&args.motion)?;
        retarget::walk_reference(&source, &target, &bin, args.cycles, args.frames, &weights)?
    };
    bar.finish_and_clear();
    if npz {
        retarget::npz::write_npz(&reference, &args.out, args.force)?;
    } else {
        retarget::write_mot(&reference, &args.out, args.force)?;
    }
    let analysis = Analysis::of(&reference);
    if let Some(p) = &args.report {
        let json = serde_json::to_string_pretty(&analysis).context("serialising the analysis")?;
        musclebench::io::write_atomic(p, json.as_bytes(), args.force)?;
    }
    let timing = if recorded {
        format!("{:.2} s", analysis.frames as f64 / analysis.fps)
    } else {
        format!(
            "{:.2} m/s, stride {:.3} s",
            analysis.speed_m_per_s, analysis.stride_time_s
        )
    };
    println!(
        "{} frames at {:.1} Hz ({timing}); site RMSE {:.1} mm; {:.2} ms/frame to fit",
        analysis.frames,
        analysis.fps,
        1e3 * analysis.mean_site_position_rmse,
        analysis.fit_ms_per_frame
    );
    println!("wrote {}", args.out.display());
    if let Some(p) = &args.report {
        println!("wrote {}", p.display());
    }
    Ok(())
}
