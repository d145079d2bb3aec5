//! What a benchmark run reads: the data set (its human side, the bins to walk, a user data set's
//! recorded trials), the channel map, and the models, plain and scaled to the subject when the
//! data set gives scale factors.

use std::path::Path;

use super::{BenchmarkError, Options};
use crate::emg::dataset::UserDataset;
use crate::io::gaitdata::SpeedBin;
use crate::retarget;
use crate::score::map::ChannelMap;
use crate::sim::Model;

/// What a scaled model's label carries, and its name's suffix.
pub(super) const SCALED: &str = "(scaled by";
pub(super) const SCALED_SUFFIX: &str = "-scaled";

/// The run's inputs.
pub(super) struct Inputs {
    /// The bins scored against.
    pub human: Vec<SpeedBin>,
    /// The bins walked from their mean angles (a bin of recorded trials is run as recorded).
    pub walked: Vec<SpeedBin>,
    pub user: Option<UserDataset>,
    pub map: ChannelMap,
    pub source: Model,
    /// The source scaled like the scaled models (their walks are posed on it).
    pub scaled_source: Option<Model>,
    /// (name, model), the scaled ones named `NAME-scaled`.
    pub models: Vec<(String, Model)>,
    /// What scaling skipped, for the user.
    pub notes: Vec<String>,
}

fn invalid(e: &dyn std::fmt::Display) -> BenchmarkError {
    BenchmarkError::Invalid(e.to_string())
}

/// The human side and the walks of the data set `options.dataset`, with a user data set itself
/// (Falisse's walk borrows Schwartz's timing: its export has no speed or cadence; see
/// `retarget::dataset_bin`).
/// The scored bins, the walked bins and the user data set behind them.
type Dataset = (Vec<SpeedBin>, Vec<SpeedBin>, Option<UserDataset>);

fn dataset(options: &Options) -> Result<Dataset, BenchmarkError> {
    Ok(match options.dataset.as_str() {
        "schwartz2008" => {
            let bins = crate::io::schwartz2008::load()
                .map_err(|e| invalid(&e))?
                .bins;
            (bins.clone(), bins, None)
        }
        "falisse2019" => {
            let path = crate::io::falisse2019::default_path();
            let data = crate::io::falisse2019::read(&path).map_err(|e| invalid(&e))?;
            let walk = retarget::dataset_bin("falisse2019").map_err(|e| invalid(&e))?;
            (vec![data.bin], vec![walk], None)
        }
        "perry-burnfield" => {
            return Err(BenchmarkError::Invalid(
                "perry-burnfield is EMG only, with no kinematics to walk: run a data set of \
                 recorded trials and score their activations against it with `compare score \
                 --human perry-burnfield`"
                    .into(),
            ));
        }
        path if path.ends_with(".toml") => {
            let data = crate::emg::dataset::load(Path::new(path)).map_err(|e| invalid(&e))?;
            let walked = data
                .bins
                .iter()
                .filter(|b| !data.recorded_bins.contains(&b.name))
                .map(|b| retarget::walk_bin(b).map_err(|e| invalid(&format!("{path}: {e}"))))
                .collect::<Result<Vec<_>, _>>()?;
            (data.bins.clone(), walked, Some(data))
        }
        other => {
            return Err(BenchmarkError::Invalid(format!(
                "unknown data set `{other}` (schwartz2008, falisse2019, or a data set .toml)"
            )));
        }
    })
}

/// Keeps the bins `options.bins` names (all without it), refusing a name the data set lacks.
fn chosen_bins(options: &Options, human: Vec<SpeedBin>) -> Result<Vec<SpeedBin>, BenchmarkError> {
    let Some(names) = &options.bins else {
        return Ok(human);
    };
    for n in names {
        if !human.iter().any(|b| &b.name == n) {
            let all: Vec<&str> = human.iter().map(|b| b.name.as_str()).collect();
            return Err(BenchmarkError::Invalid(format!(
                "{}: no speed bin `{n}` (bins: {})",
                options.dataset,
                all.join(", ")
            )));
        }
    }
    Ok(human
        .into_iter()
        .filter(|b| names.contains(&b.name))
        .collect())
}

/// `name` scaled by `factors` (to `mass` kg when given), compiled from memory; its label says
/// so, which [`super::label`] reads.
fn scaled_model(
    name: &str,
    factors: &crate::mjcf::ScaleFactors,
    mass: Option<f64>,
    notes: &mut Vec<String>,
) -> Result<Model, crate::mjcf::MjcfError> {
    let path =
        crate::models::resolve(name).map_err(|e| crate::mjcf::MjcfError::Invalid(e.to_string()))?;
    let mut doc = crate::mjcf::Document::load(&path)?;
    let source = Path::new(&factors.source)
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut log = crate::mjcf::EditLog::default();
    crate::mjcf::scale(&mut doc, factors, mass, &mut log)?;
    notes.extend(log.lines);
    doc.label = format!("{} {SCALED} {source})", doc.label);
    doc.compile()
}

/// Reads everything the run needs.
pub(super) fn read(options: &Options) -> Result<Inputs, BenchmarkError> {
    let (human, walked, mut user) = dataset(options)?;
    let human = chosen_bins(options, human)?;
    let walked: Vec<SpeedBin> = walked
        .into_iter()
        .filter(|w| human.iter().any(|h| h.name == w.name))
        .collect();
    if let Some(u) = &mut user {
        u.recorded.retain(|t| human.iter().any(|h| h.name == t.bin));
    }
    // A user data set names its channels as Schwartz 2008 does unless it brings a map.
    let map = match user.as_ref().and_then(|u| u.map.as_ref()) {
        Some(p) => ChannelMap::read(p).map_err(|e| invalid(&e))?,
        None => ChannelMap::builtin_for(&options.dataset)
            .or_else(|| ChannelMap::builtin_for("schwartz2008"))
            .expect("built-in map"),
    };
    let source = Model::from_file(crate::models::resolve(&options.source)?)?;
    let mut models = Vec::new();
    for name in &options.models {
        models.push((
            name.clone(),
            Model::from_file(crate::models::resolve(name)?)?,
        ));
    }
    // A data set that gives the subject's scale factors adds each model scaled by them, and
    // walks them on the source scaled the same way (so the walk's speed and stride follow the
    // scaled leg length).
    let mut scaled_source = None;
    let mut notes = Vec::new();
    if let Some((factors, mass)) = user
        .as_ref()
        .and_then(|u| u.scale.clone().map(|f| (f, u.mass)))
    {
        let f = crate::mjcf::read_factors(&factors).map_err(|e| invalid(&e))?;
        let mut scaled = |name: &str| {
            let mut lines = Vec::new();
            let m = scaled_model(name, &f, mass, &mut lines).map_err(|e| invalid(&e));
            // The same segments are skipped for every model of a family: say it once.
            for l in lines {
                if !notes.contains(&l) {
                    notes.push(l);
                }
            }
            m
        };
        scaled_source = Some(scaled(&options.source)?);
        for name in &options.models {
            models.push((format!("{name}{SCALED_SUFFIX}"), scaled(name)?));
        }
    }
    Ok(Inputs {
        human,
        walked,
        user,
        map,
        source,
        scaled_source,
        models,
        notes,
    })
}

impl Inputs {
    /// The model that model `m`'s motion is posed on: the scaled source for a scaled model.
    pub fn source_for(&self, m: usize) -> &Model {
        match &self.scaled_source {
            Some(s) if self.models[m].0.ends_with(SCALED_SUFFIX) => s,
            _ => &self.source,
        }
    }
}
