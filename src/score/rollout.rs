//! Model rollouts to score, from CSV: columns `bin` (speed-bin name, as the data set names
//! them), `pct_gait` (0..100), then one column per model output, named as in the model:
//! activations (0..1) under muscle names, joint angles in degrees under coordinate names
//! (those the channel map lists). Rows of a bin are in cycle order.

use std::collections::BTreeMap;
use std::path::Path;

use super::map::ChannelMap;
use super::table::{Rollout, Waveforms};
use crate::io::IoError;
use crate::io::csv::Table;

/// Reads a rollout CSV; `label` names the model in the tables.
pub fn read_csv(path: &Path, label: &str, map: &ChannelMap) -> Result<Rollout, IoError> {
    let t = Table::read(path)?;
    let (bin_c, pct_c) = (t.column_index("bin")?, t.column_index("pct_gait")?);
    let coordinates: Vec<&str> = map.joints.values().map(|j| j.coordinate.as_str()).collect();
    let mut bins: BTreeMap<String, Waveforms> = BTreeMap::new();
    for r in 0..t.rows.len() {
        let w = bins.entry(t.rows[r][bin_c].clone()).or_default();
        w.pct_gait.push(t.number(r, pct_c)?);
        for (c, name) in t.headers.iter().enumerate() {
            if c == bin_c || c == pct_c {
                continue;
            }
            let v = t.number(r, c)?;
            if !v.is_finite() {
                return Err(IoError::Parse {
                    path: path.to_path_buf(),
                    line: r + 2,
                    message: format!("column `{name}`: {v} is not finite"),
                });
            }
            let v = if coordinates.contains(&name.as_str()) {
                v.to_radians()
            } else {
                v
            };
            w.series.entry(name.clone()).or_default().push(v);
        }
    }
    Ok(Rollout {
        label: label.to_owned(),
        bins,
    })
}

/// Errors reading a time-series rollout.
#[derive(Debug, thiserror::Error)]
pub enum SeriesError {
    #[error(transparent)]
    Storage(#[from] opensim_convert::StorageError),
    #[error(transparent)]
    Gait(#[from] crate::emg::gait::GaitError),
    #[error(
        "{path}: fewer than two heel strikes inside the recording ({found} found): no full cycle"
    )]
    NoCycle { path: String, found: usize },
    #[error("{path}: none of the mapped coordinates or muscles is a column")]
    NoColumns { path: String },
}

/// The column holding a model output, in the naming conventions of OpenSim (`coord`,
/// `/forceset/m/activation`) and SCONE/HyFyDy (`m.activation`).
fn find_column<'a>(s: &'a opensim_convert::Storage, name: &str, muscle: bool) -> Option<&'a [f64]> {
    if muscle {
        s.column(&format!("{name}.activation"))
            .or_else(|| s.column(&format!("/forceset/{name}/activation")))
            .or_else(|| s.column(name))
    } else {
        s.column(name)
            .or_else(|| s.column(&format!("{name}/value")))
    }
}

/// A time-series rollout (OpenSim `.mot`/`.sto`, SCONE/HyFyDy `.sto`: activations and
/// coordinates; `inDegrees` decides the angle unit) cut into gait cycles at `strikes` (times of
/// consecutive heel strikes of the scored side), each normalised to 101 points, and averaged
/// into one waveform for speed bin `bin`.
pub fn read_storage(
    path: &Path,
    label: &str,
    map: &ChannelMap,
    bin: &str,
    strikes: &[f64],
) -> Result<Rollout, SeriesError> {
    use crate::emg::gait::normalise_cycle;
    let s = opensim_convert::Storage::read(path)?;
    let shown = path.display().to_string();
    let (t0, t1) = (s.time[0], s.time[s.time.len() - 1]);
    let inside: Vec<f64> = strikes
        .iter()
        .copied()
        .filter(|&t| t >= t0 && t <= t1)
        .collect();
    if inside.len() < 2 {
        return Err(SeriesError::NoCycle {
            path: shown,
            found: inside.len(),
        });
    }
    let to_rad = if s.in_degrees() == Some(true) {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    let mut wanted: Vec<(String, bool)> = map
        .joints
        .values()
        .map(|j| (j.coordinate.clone(), false))
        .collect();
    wanted.extend(map.emg.values().flatten().map(|m| (m.clone(), true)));
    let mut w = Waveforms {
        pct_gait: (0..=100).map(f64::from).collect(),
        series: BTreeMap::new(),
        cycles: BTreeMap::new(),
    };
    for (name, muscle) in wanted {
        let Some(col) = find_column(&s, &name, muscle) else {
            continue;
        };
        let scale = if muscle { 1.0 } else { to_rad };
        let y: Vec<f64> = col.iter().map(|v| v * scale).collect();
        let mut mean = [0.0; 101];
        let mut each = Vec::new();
        for pair in inside.windows(2) {
            let c = normalise_cycle(&name, &s.time, &y, pair[0], pair[1])?;
            mean.iter_mut().zip(c).for_each(|(m, v)| *m += v);
            each.push(c.to_vec());
        }
        let n = (inside.len() - 1) as f64;
        w.series
            .insert(name.clone(), mean.iter().map(|m| m / n).collect());
        w.cycles.insert(name, each);
    }
    if w.series.is_empty() {
        return Err(SeriesError::NoColumns { path: shown });
    }
    Ok(Rollout {
        label: label.to_owned(),
        bins: BTreeMap::from([(bin.to_owned(), w)]),
    })
}
