//! `retarget`: fit a motion onto an MJCF model (GMR-style) and write the reference.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Parser;
use musclebench::retarget::clips::{Clips, Request};
use musclebench::retarget::{self, Analysis, fit};
use musclebench::{cli, models, sim::Model};
use std::process::ExitCode;

/// Retarget motion onto a model (GMR-style site fitting) and write the reference: OpenSim IK
/// coordinates, site or marker trajectories, or a data set's normalised gait cycle turned into a
/// periodic walk. Several motions are fitted in parallel, one clip per thread.
#[derive(Parser)]
#[command(name = "retarget", version)]
struct Cli {
    /// An OpenSim IK .mot/.sto, a trajectory .npz (its sites), a marker .trc (with --markers),
    /// or a data set's gait cycle walked: `schwartz2008[:BIN]` (default Free) or `falisse2019`.
    /// Repeat for several clips.
    #[arg(long, required = true)]
    motion: Vec<String>,
    /// For .mot motion: coordinate map TOML ([coordinates] name = { from, sign }); default: the
    /// built-in map (OpenSim's lumbar joint onto MyoTorso's; a knee's sign from the data).
    #[arg(long)]
    coordinates: Option<PathBuf>,
    /// For .mot motion: the .osim the IK was solved on; its knee range decides the knee's sign
    /// (without it, the sign under which the values fit the source model's range).
    #[arg(long)]
    osim: Option<PathBuf>,
    /// For .mot motion: skip columns the source model has no coordinate for.
    #[arg(long)]
    ignore_missing: bool,
    /// For .trc motion: an .osim whose MarkerSet places the markers, or a marker map TOML.
    #[arg(long)]
    markers: Option<PathBuf>,
    /// Target model (file or provisioned name: mm240-2d, mm240-3d, myofullbody).
    #[arg(long)]
    target: String,
    /// Output: a MuscleMimic / LocoMuJoCo trajectory (.npz, every clip, split_points between
    /// them) or the coordinates as an OpenSim .mot (one clip).
    #[arg(long)]
    out: PathBuf,
    /// Also write the fitted coordinates as an OpenSim .mot (one clip).
    #[arg(long)]
    mot: Option<PathBuf>,
    /// Source model that .mot and data-set motion is posed on.
    #[arg(long, default_value = "mm240-3d")]
    source: String,
    /// Analysis JSON with the fit's quality metrics (an object; a list of them for several
    /// clips).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Match table (TOML: [sites] name = { position, rotation }); default: MuscleMimic's sites.
    #[arg(long)]
    sites: Option<PathBuf>,
    /// Gait cycles to write (1 to 10000).
    #[arg(long, default_value_t = 3, value_parser = musclebench::cli::count)]
    cycles: usize,
    /// Frames per gait cycle (1 to 10000).
    #[arg(long, default_value_t = 100, value_parser = musclebench::cli::count)]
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
    if let Some(m) = &args.mot
        && m.extension().is_none_or(|e| e != "mot")
    {
        bail!("{}: --mot must end in .mot", m.display());
    }
    let outputs: Vec<&PathBuf> = std::iter::once(&args.out)
        .chain(args.report.as_ref())
        .chain(args.mot.as_ref())
        .collect();
    let outputs: Vec<&Path> = outputs.iter().map(|p| p.as_path()).collect();
    // Checked before any work, written together after it.
    let staged = musclebench::io::Staged::new(&outputs, args.force)?;
    let source = Model::from_file(models::resolve(&args.source)?)?;
    let target_path = models::resolve(&args.target)?;
    let target = Model::from_file(&target_path)?;
    let weights = match &args.sites {
        Some(p) => fit::read_match_file(p)?,
        None => fit::read_match(fit::DEFAULT_MATCH, "default match table")?,
    };
    let request = Request {
        motions: &args.motion,
        source: &source,
        target: &target,
        target_path: &target_path,
        weights: &weights,
        coordinates: args.coordinates.as_deref(),
        ignore_missing: args.ignore_missing,
        osim: args.osim.as_deref(),
        markers: args.markers.as_deref(),
        cycles: args.cycles,
        frames: args.frames,
    };
    let clips = Clips::read(&request)?;
    let mot_out = if npz {
        args.mot.as_ref()
    } else {
        Some(&args.out)
    };
    if let Some(m) = mot_out
        && clips.len() != 1
    {
        bail!(
            "{}: a .mot holds one clip and the motion gives {}; write a .npz",
            m.display(),
            clips.len()
        );
    }
    for n in &clips.notes {
        eprintln!("note: {n}");
    }
    let bar = indicatif::ProgressBar::new(clips.len() as u64).with_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} clips fitted {msg}")
            .context("progress template")?,
    );
    bar.set_message(format!("onto {}", args.target));
    let references = clips.fit(&request, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if npz {
        retarget::npz::write_npz(&references, staged.path(&args.out), true)?;
    }
    if let Some(m) = mot_out {
        retarget::write_mot(&references[0], staged.path(m), true)?;
    }
    let analyses = references
        .iter()
        .map(Analysis::of)
        .collect::<Result<Vec<Analysis>, _>>()?;
    if let Some(p) = &args.report {
        let json = if let [one] = analyses.as_slice() {
            serde_json::to_string_pretty(one)
        } else {
            serde_json::to_string_pretty(&analyses)
        }
        .context("serialising the analysis")?;
        musclebench::io::write_atomic(staged.path(p), json.as_bytes(), true)?;
    }
    staged.commit()?;
    for warning in analyses.iter().flat_map(Analysis::limit_warnings) {
        eprintln!("warning: {warning}");
    }
    for (motion, analysis) in clips.labels().iter().zip(&analyses) {
        let timing = if analysis.speed_m_per_s == 0.0 {
            format!("{:.2} s", analysis.frames as f64 / analysis.fps)
        } else {
            format!(
                "{:.2} m/s, stride {:.3} s",
                analysis.speed_m_per_s, analysis.stride_time_s
            )
        };
        println!(
            "{motion}: {} frames at {:.1} Hz ({timing}); site RMSE {:.1} mm; {:.2} ms/frame to fit",
            analysis.frames,
            analysis.fps,
            1e3 * analysis.mean_site_position_rmse,
            analysis.fit_ms_per_frame
        );
    }
    for p in outputs {
        println!("wrote {}", p.display());
    }
    Ok(())
}
