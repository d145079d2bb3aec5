//! Model rollouts to score, from CSV: columns `bin` (speed-bin name, as the data set names
//! them), `pct_gait` (0..100), optionally `cycle` (a label per gait cycle: the bin's waveform is
//! then the mean of its cycles, and the cycles give bootstrap intervals), then one column per
//! model output, named as in the model: activations (0..1) under muscle names, joint angles in
//! degrees under coordinate names (those the channel map lists). Rows of a cycle are in order.

use std::collections::BTreeMap;
use std::path::Path;

use super::map::ChannelMap;
use super::table::{Rollout, Waveforms};
use crate::io::IoError;
use crate::io::csv::Table;

/// One cycle's rows: the percent points and each column's values.
#[derive(Default)]
struct CsvCycle {
    pct_gait: Vec<f64>,
    series: BTreeMap<String, Vec<f64>>,
    /// CSV line of the cycle's first row.
    line: usize,
}

/// Reads a rollout CSV; `label` names the model in the tables.
pub fn read_csv(path: &Path, label: &str, map: &ChannelMap) -> Result<Rollout, IoError> {
    let t = Table::read(path)?;
    let (bin_c, pct_c) = (t.column_index("bin")?, t.column_index("pct_gait")?);
    let cycle_c = t.headers.iter().position(|h| h == "cycle");
    let coordinates: Vec<&str> = map.joints.values().map(|j| j.coordinate.as_str()).collect();
    let muscles: Vec<&str> = map.emg.values().flatten().map(String::as_str).collect();
    // bin -> cycles in file order (one unlabelled cycle without a `cycle` column).
    let mut bins: BTreeMap<String, Vec<(String, CsvCycle)>> = BTreeMap::new();
    for r in 0..t.rows.len() {
        let cycles = bins.entry(t.rows[r][bin_c].clone()).or_default();
        let id = cycle_c.map(|c| t.rows[r][c].clone()).unwrap_or_default();
        let k = match cycles.iter().position(|(c, _)| *c == id) {
            Some(k) => k,
            None => {
                let fresh = CsvCycle {
                    line: r + 2,
                    ..CsvCycle::default()
                };
                cycles.push((id, fresh));
                cycles.len() - 1
            }
        };
        let w = &mut cycles[k].1;
        let bad = |message: String| IoError::Parse {
            path: path.to_path_buf(),
            line: r + 2,
            message,
        };
        let pct = t.number(r, pct_c)?;
        if !(0.0..=100.0).contains(&pct) {
            return Err(bad(format!("column `pct_gait`: {pct:?} is outside 0..100")));
        }
        w.pct_gait.push(pct);
        for (c, name) in t.headers.iter().enumerate() {
            if c == bin_c || c == pct_c || Some(c) == cycle_c {
                continue;
            }
            let v = t.number(r, c)?;
            let joint = coordinates.contains(&name.as_str());
            // A mapped muscle's activation lies in 0..1; any other column is an angle in
            // degrees or an activation.
            let (lo, hi, what) = if muscles.contains(&name.as_str()) {
                (0.0, 1.0, "an activation")
            } else {
                (-360.0, 360.0, "an angle in degrees or an activation")
            };
            if !(lo..=hi).contains(&v) {
                return Err(bad(format!(
                    "column `{name}`: {v:?} is not {what} ({lo}..{hi})"
                )));
            }
            let v = if joint { v.to_radians() } else { v };
            w.series.entry(name.clone()).or_default().push(v);
        }
    }
    let mut out = BTreeMap::new();
    for (bin, cycles) in bins {
        let first = &cycles[0].1;
        if let Some((id, c)) = cycles.iter().find(|(_, c)| c.pct_gait != first.pct_gait) {
            return Err(IoError::Parse {
                path: path.to_path_buf(),
                line: c.line,
                message: format!(
                    "bin `{bin}`, cycle `{id}`: its pct_gait points differ from the bin's first cycle's"
                ),
            });
        }
        let n = cycles.len() as f64;
        let series = first
            .series
            .keys()
            .map(|name| {
                let mean = (0..first.pct_gait.len())
                    .map(|k| cycles.iter().map(|(_, c)| c.series[name][k]).sum::<f64>() / n)
                    .collect();
                (name.clone(), mean)
            })
            .collect();
        let per_cycle = if cycle_c.is_some() {
            first
                .series
                .keys()
                .map(|name| {
                    let each = cycles.iter().map(|(_, c)| c.series[name].clone()).collect();
                    (name.clone(), each)
                })
                .collect()
        } else {
            BTreeMap::new()
        };
        out.insert(
            bin,
            Waveforms {
                pct_gait: first.pct_gait.clone(),
                series,
                cycles: per_cycle,
            },
        );
    }
    Ok(Rollout {
        label: label.to_owned(),
        bins: out,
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
    #[error("{path}: column `{column}` at t = {time} s: {value:?} is not {what}")]
    OutOfRange {
        path: String,
        column: String,
        time: f64,
        value: f64,
        what: &'static str,
    },
}

/// The column holding a model output, in the naming conventions of OpenSim (`coord`,
/// `/forceset/m/activation`) and SCONE/HyFyDy (`m.activation`).
fn find_column<'a>(s: &'a opensim_convert::Storage, name: &str, muscle: bool) -> Option<&'a [f64]> {
    if muscle {
        let own = |n: &str| {
            s.column(&format!("{n}.activation"))
                .or_else(|| s.column(&format!("/forceset/{n}/activation")))
                .or_else(|| s.column(n))
        };
        // A gait2392-family file's lumped muscle (tib_ant_r, hamstrings_r) stands for the
        // MyoSuite ones (tibant_r; semimem_r, semiten_r, bflh_r) the maps name.
        own(name).or_else(|| {
            s.labels.iter().find_map(|label| {
                let muscle = label
                    .strip_prefix("/forceset/")
                    .and_then(|l| l.strip_suffix("/activation"))
                    .or_else(|| label.strip_suffix(".activation"))
                    .unwrap_or(label);
                crate::retarget::convention::myosuite_names(muscle)
                    .iter()
                    .any(|n| n == name)
                    .then(|| own(muscle))
                    .flatten()
            })
        })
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
    let s = opensim_convert::Storage::read_finite(path)?;
    let shown = path.display().to_string();
    let inside = crate::emg::gait::strikes_within(strikes, &s.time);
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
        // Activations in 0..1, angles within a turn either way (radians).
        let (ok, what): (fn(f64) -> bool, _) = if muscle {
            (|v| (0.0..=1.0).contains(&v), "an activation (0..1)")
        } else {
            (
                |v| v.abs() <= std::f64::consts::TAU,
                "an angle within one turn",
            )
        };
        if let Some(k) = y.iter().position(|&v| !ok(v)) {
            return Err(SeriesError::OutOfRange {
                path: shown,
                column: name,
                time: s.time[k],
                value: col[k],
                what,
            });
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A storage with one column per label, each column its index.
    fn storage(labels: &[&str]) -> opensim_convert::Storage {
        opensim_convert::Storage {
            name: "test".into(),
            header: BTreeMap::new(),
            labels: labels.iter().map(|l| l.to_string()).collect(),
            time: vec![0.0],
            columns: (0..labels.len()).map(|i| vec![i as f64]).collect(),
        }
    }

    #[test]
    fn lumped_gait2392_columns_stand_for_the_myosuite_muscles() {
        let s = storage(&["/forceset/tib_ant_r/activation", "hamstrings_r", "soleus_r"]);
        assert_eq!(find_column(&s, "tibant_r", true), Some(&[0.0][..]));
        for part in ["semimem_r", "semiten_r", "bflh_r"] {
            assert_eq!(find_column(&s, part, true), Some(&[1.0][..]));
        }
        assert_eq!(find_column(&s, "soleus_r", true), Some(&[2.0][..]));
        // The other side, and muscles no column stands for, stay absent.
        assert_eq!(find_column(&s, "tibant_l", true), None);
        assert_eq!(find_column(&s, "gasmed_r", true), None);
    }
}
