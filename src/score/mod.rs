//! The benchmark's verdict: agreement between human and model waveforms. Metrics follow
//! Section V of the benchmark paper: RMSE (magnitude) and Pearson r (shape) per joint and
//! muscle, on the waveforms pooled across all gait-cycle points of the matched speed bins
//! (`metrics`, `table`); channel maps (`map`), rollouts from files (`rollout`), and the
//! tables, result files (`render`), figures and the HTML report (`figures`).

pub mod bootstrap;
pub mod figures;
pub mod map;
pub mod metrics;
pub mod render;
pub mod rollout;
pub mod rollout_npz;
pub mod table;

use std::path::{Path, PathBuf};

/// Errors of a scoring run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(
        "unknown data set `{0}` (built in: schwartz2008, falisse2019, perry-burnfield; or a data-set .toml)"
    )]
    Dataset(String),
    #[error(transparent)]
    User(#[from] crate::emg::dataset::DatasetError),
    #[error(transparent)]
    Schwartz(#[from] crate::io::schwartz2008::SchwartzError),
    #[error(transparent)]
    Map(#[from] map::MapError),
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error(transparent)]
    Score(#[from] table::ScoreError),
    #[error(transparent)]
    Series(#[from] rollout::SeriesError),
    #[error("{path}: no column `{column}`")]
    Column { path: String, column: String },
    #[error(transparent)]
    Raster(#[from] figures::RasterError),
    #[error("{0}: a time-series rollout needs --grf (heel strikes cut it into cycles) and --bin")]
    NeedsCycles(String),
    #[error(transparent)]
    Npz(#[from] rollout_npz::NpzRolloutError),
}

/// How to cut time-series rollouts into gait cycles and bin them.
#[derive(Debug, Clone, Default)]
pub struct SeriesOptions {
    /// A Storage file with the vertical GRF of the scored side (needed for `.mot`/`.sto`).
    pub grf: Option<PathBuf>,
    pub grf_column: String,
    /// The speed bin the recording belongs to (`.mot`/`.sto`: default Free; `.npz`: default by
    /// each cycle's speed).
    pub bin: Option<String>,
}

/// Scores rollout files against a data set and writes the output folder; returns the table and
/// the files written. CSV rollouts carry their bins; `.mot`/`.sto` ones need `series` with a
/// GRF; trajectory `.npz` ones find their heel strikes and speeds from the kinematics.
pub fn score_files(
    dataset: &str,
    rollouts: &[PathBuf],
    map_file: Option<&Path>,
    series: Option<&SeriesOptions>,
    out: &Path,
    force: bool,
) -> Result<(table::ScoreTable, Vec<PathBuf>), RunError> {
    let mut user_map = None;
    let human: Vec<crate::io::gaitdata::SpeedBin> = match dataset {
        "schwartz2008" => crate::io::schwartz2008::load()?.bins,
        "falisse2019" => {
            vec![crate::io::falisse2019::read(&crate::io::falisse2019::default_path())?.bin]
        }
        "perry-burnfield" => vec![crate::io::perry_burnfield::read(
            &crate::io::perry_burnfield::default_path(),
        )?],
        toml if toml.ends_with(".toml") => {
            let d = crate::emg::dataset::load(Path::new(toml))?;
            user_map = d.map;
            d.bins
        }
        other => return Err(RunError::Dataset(other.to_owned())),
    };
    let map = match (map_file, user_map.as_deref()) {
        (Some(p), _) | (None, Some(p)) => map::ChannelMap::read(p)?,
        // A user data set names its channels as Schwartz 2008 does unless it brings a map.
        (None, None) => map::ChannelMap::builtin_for(dataset)
            .or_else(|| map::ChannelMap::builtin_for("schwartz2008"))
            .expect("a built-in data set has a map"),
    };
    let grf = series.and_then(|o| o.grf.as_ref().map(|g| (g, &o.grf_column)));
    let strikes = match grf {
        Some((grf, column)) => {
            let g = opensim_convert::Storage::read(grf).map_err(rollout::SeriesError::from)?;
            let col = g.column(column).ok_or_else(|| RunError::Column {
                path: grf.display().to_string(),
                column: column.clone(),
            })?;
            let what = format!("{} column {column}", grf.display());
            crate::emg::gait::heel_strikes(&what, &g.time, col, &Default::default())
                .map_err(rollout::SeriesError::from)?
        }
        None => Vec::new(),
    };
    let bin = series.and_then(|o| o.bin.as_deref());
    // A time series belongs to the data set's one bin when it has one (perry-burnfield's
    // `Adult`), else to the free-speed bin.
    let series_bin = bin.unwrap_or(match &human[..] {
        [only] => only.name.as_str(),
        _ => "Free",
    });
    let mut models = Vec::new();
    for p in rollouts {
        let label = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        models.push(match (ext, grf) {
            ("npz", _) => rollout_npz::read_npz(p, &label, &map, bin, &human)?,
            ("mot" | "sto", Some(_)) => {
                rollout::read_storage(p, &label, &map, series_bin, &strikes)?
            }
            ("mot" | "sto", None) => return Err(RunError::NeedsCycles(p.display().to_string())),
            _ => rollout::read_csv(p, &label, &map)?,
        });
    }
    write_report(&human, &models, &map, out, force, Vec::new())
}

/// Scores `models` against `human` and writes the report folder (results, tables, figures,
/// report.html, plus `extra` files) as one unit.
pub fn write_report(
    human: &[crate::io::gaitdata::SpeedBin],
    models: &[table::Rollout],
    map: &map::ChannelMap,
    out: &Path,
    force: bool,
    mut extra: Vec<(String, Vec<u8>)>,
) -> Result<(table::ScoreTable, Vec<PathBuf>), RunError> {
    let t = table::score(human, models, map)?;
    let kin = figures::svg(human, models, map, table::Kind::Joint);
    let act = figures::svg(human, models, map, table::Kind::Muscle);
    let html = figures::report_html(&t, &render::html(&t), &kin, &act);
    let (kin_png, act_png) = (figures::png(&kin, 2.0)?, figures::png(&act, 2.0)?);
    extra.extend(
        [
            ("kinematics.svg", kin.into_bytes()),
            ("activations.svg", act.into_bytes()),
            ("kinematics.png", kin_png),
            ("activations.png", act_png),
            ("report.html", html.into_bytes()),
        ]
        .map(|(name, bytes)| (name.to_owned(), bytes)),
    );
    let files = render::write_outputs(out, &t, extra, force)?;
    Ok((t, files))
}
