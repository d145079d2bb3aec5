//! The benchmark's verdict: agreement between human and model waveforms. Metrics follow
//! Section V of the benchmark paper: RMSE (magnitude) and Pearson r (shape) per joint and
//! muscle, on the waveforms pooled across all gait-cycle points of the matched speed bins
//! (`metrics`, `table`); channel maps (`map`), rollouts from files (`rollout`), and the
//! tables, result files (`render`), figures and the HTML report (`figures`).

pub mod figures;
pub mod map;
pub mod metrics;
pub mod render;
pub mod rollout;
pub mod table;

use std::path::{Path, PathBuf};

/// Errors of a scoring run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(
        "unknown data set `{0}` (built in: schwartz2008; falisse2019 and data-set TOML files are not built yet, issue #5)"
    )]
    Dataset(String),
    #[error(transparent)]
    Schwartz(#[from] crate::io::schwartz2008::SchwartzError),
    #[error(transparent)]
    Map(#[from] map::MapError),
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error(transparent)]
    Score(#[from] table::ScoreError),
}

/// Scores rollout files against a data set and writes the output folder; returns the table and
/// the files written.
pub fn score_files(
    dataset: &str,
    rollouts: &[PathBuf],
    map_file: Option<&Path>,
    out: &Path,
    force: bool,
) -> Result<(table::ScoreTable, Vec<PathBuf>), RunError> {
    let human: Vec<crate::io::gaitdata::SpeedBin> = match dataset {
        "schwartz2008" => crate::io::schwartz2008::load()?.bins,
        "falisse2019" => {
            vec![crate::io::falisse2019::read(&crate::io::falisse2019::default_path())?.bin]
        }
        other => return Err(RunError::Dataset(other.to_owned())),
    };
    let map = match map_file {
        Some(p) => map::ChannelMap::read(p)?,
        None => map::ChannelMap::builtin_for(dataset).expect("a built-in data set has a map"),
    };
    let models = rollouts
        .iter()
        .map(|p| {
            let label = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            rollout::read_csv(p, &label, &map)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let t = table::score(&human, &models, &map)?;
    let kin = figures::svg(&human, &models, &map, table::Kind::Joint);
    let act = figures::svg(&human, &models, &map, table::Kind::Muscle);
    let html = figures::report_html(&t, &render::markdown(&t), &kin, &act);
    let extra = vec![
        ("kinematics.svg", kin),
        ("activations.svg", act),
        ("report.html", html),
    ];
    let files = render::write_outputs(out, &t, extra, force)?;
    Ok((t, files))
}
