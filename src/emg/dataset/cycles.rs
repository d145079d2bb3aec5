//! A trial's series cut into gait cycles at its heel strikes (angles, EMG envelopes), the
//! EMG normalised, and the cycles pooled into speed bins of means and SDs at 101 points.

use std::collections::BTreeMap;
use std::path::Path;

use super::file::{Cycles, File, Gathered, Trial};
use crate::emg::envelope;
use crate::emg::gait;
use crate::emg::trial_checks::{DatasetError, bad};
use crate::emg::trial_files::Series;
use crate::io::gaitdata::{Band, SpeedBin};

/// The data set's angle channels of one IK file, cut at `strikes`.
pub(super) fn cut_angles(
    f: &File,
    s: &Series,
    ik: &Path,
    strikes: &[f64],
    bin: &str,
    recorded: bool,
    out: &mut Cycles,
) -> Result<(), DatasetError> {
    let to_rad = match s.degrees {
        Some(true) => std::f64::consts::PI / 180.0,
        Some(false) => 1.0,
        None => return Err(bad(ik, "no inDegrees in the header".into())),
    };
    for (channel, a) in &f.angles {
        let column = s
            .column(&a.column)
            .or_else(|| {
                // OpenSim 4 path labels (`/jointset/knee_r/knee_angle_r/value`).
                s.labels
                    .iter()
                    .position(|l| crate::retarget::source::coordinate_label(l) == a.column)
                    .map(|i| s.columns[i].as_slice())
            })
            .ok_or_else(|| bad(ik, format!("no column `{}`", a.column)))?;
        let y: Vec<f64> = column.iter().map(|v| v * a.sign * to_rad).collect();
        cut(&s.time, &y, strikes, channel, (bin, recorded), out).map_err(|m| bad(ik, m))?;
    }
    Ok(())
}

/// The data set's EMG channels of one file as envelopes, cut at `strikes`.
pub(super) fn cut_emg(
    (f, trial, toml, which): (&File, &Trial, &Path, &str),
    s: &Series,
    emg: &Path,
    strikes: &[f64],
    bin: &str,
    recorded: bool,
    out: &mut Cycles,
) -> Result<(), DatasetError> {
    let settings = f.envelope.unwrap_or_default();
    let fs = s.rate().map_err(|m| bad(emg, m))?;
    for (channel, column) in &f.emg {
        let x = s
            .column(column)
            .ok_or_else(|| bad(emg, format!("no column `{column}`")))?;
        let mut env = match trial.emg_kind.as_str() {
            "raw" => {
                envelope::envelope(column, x, fs, &settings).map_err(|e| bad(emg, e.to_string()))?
            }
            "envelope" => {
                if let Some(k) = x.iter().position(|v| !v.is_finite()) {
                    return Err(bad(
                        emg,
                        format!("row {}, column `{column}`: not a finite number", k + 1),
                    ));
                }
                x.to_vec()
            }
            other => {
                return Err(bad(
                    toml,
                    format!("{which}: emg_kind `{other}`: raw or envelope"),
                ));
            }
        };
        if f.delay != 0.0 {
            env = envelope::delay(&env, fs, f.delay);
        }
        if let Some(&mvc) = f.mvc.get(channel) {
            envelope::normalise(column, &mut env, mvc).map_err(|e| bad(toml, e.to_string()))?;
        }
        cut(&s.time, &env, strikes, channel, (bin, recorded), out).map_err(|m| bad(emg, m))?;
    }
    Ok(())
}

/// Without MVC values, EMG is normalised by the peak of each channel's mean cycle.
pub(super) fn normalise_emg(f: &File, emg: &mut Cycles, toml: &Path) -> Result<(), DatasetError> {
    for (channel, cycles) in emg.iter_mut() {
        if f.mvc.contains_key(channel) {
            continue;
        }
        let n = cycles.len() as f64;
        let peak = (0..101)
            .map(|k| cycles.iter().map(|(_, _, c)| c[k]).sum::<f64>() / n)
            .fold(f64::MIN, f64::max);
        for (_, _, c) in cycles.iter_mut() {
            envelope::normalise(channel, c, peak).map_err(|e| bad(toml, e.to_string()))?;
        }
    }
    Ok(())
}

/// Mean and SD per bin of every channel's cycles; bins in the order of their speed ranges,
/// then the others by name.
pub(super) fn bins(f: &File, g: &Gathered) -> Vec<SpeedBin> {
    let mut names: Vec<String> = g
        .angles
        .values()
        .chain(g.emg.values())
        .flat_map(|c| c.iter().map(|(b, _, _)| b.clone()))
        .collect();
    names.sort();
    names.dedup();
    names.sort_by_key(|n| {
        f.bins
            .get(n)
            .map(|r| r[0])
            .unwrap_or(f64::INFINITY)
            .to_bits()
    });
    let band = |cycles: &[(String, bool, Vec<f64>)], bin: &str| -> Option<Band> {
        let own: Vec<&Vec<f64>> = cycles
            .iter()
            .filter(|(b, _, _)| b == bin)
            .map(|(_, _, c)| c)
            .collect();
        if own.is_empty() {
            return None;
        }
        let n = own.len() as f64;
        let mean: Vec<f64> = (0..101)
            .map(|k| own.iter().map(|c| c[k]).sum::<f64>() / n)
            .collect();
        let sd = (0..101)
            .map(|k| {
                let v = own.iter().map(|c| (c[k] - mean[k]).powi(2)).sum::<f64>();
                (v / (n - 1.0).max(1.0)).sqrt()
            })
            .collect();
        Some(Band {
            pct_gait: (0..=100).map(f64::from).collect(),
            mean,
            sd,
        })
    };
    let of = |c: &Cycles, name: &str| -> BTreeMap<String, Band> {
        c.iter()
            .filter_map(|(ch, c)| band(c, name).map(|b| (ch.clone(), b)))
            .collect()
    };
    names
        .iter()
        .map(|name| SpeedBin {
            name: name.clone(),
            emg: of(&g.emg, name),
            angles: of(&g.angles, name),
            gait: None,
            grf: BTreeMap::new(),
            moments: BTreeMap::new(),
        })
        .collect()
}

/// Cuts `y(time)` into the cycles between consecutive `strikes` that it covers.
pub(super) fn cut(
    time: &[f64],
    y: &[f64],
    strikes: &[f64],
    channel: &str,
    (bin, recorded): (&str, bool),
    out: &mut Cycles,
) -> Result<(), String> {
    let inside = gait::strikes_within(strikes, time);
    if inside.len() < 2 {
        return Err(format!(
            "channel `{channel}`: fewer than two heel strikes inside {}..{} s",
            time[0],
            time[time.len() - 1]
        ));
    }
    for w in inside.windows(2) {
        let c = gait::normalise_cycle(channel, time, y, w[0], w[1]).map_err(|e| e.to_string())?;
        out.entry(channel.to_owned())
            .or_default()
            .push((bin.to_owned(), recorded, c.to_vec()));
    }
    Ok(())
}
