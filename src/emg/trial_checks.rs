//! What a user data set's trials must satisfy before they are cut into cycles: the errors
//! that name the data set's files, a recorded trial's loads bound to their data and the span
//! they share with its IK, its heel strikes (given, or from the right foot's vertical force),
//! and its EMG covering the cycles scored.

use std::path::{Path, PathBuf};

use opensim_convert::ExternalLoads;

use super::gait::{self, StrikeSettings};
use super::trial_files::read_series;

/// Errors of a user data set, each naming its file.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {message}")]
    Bad { path: String, message: String },
    /// A reader's error, which names its file (and line) itself.
    #[error(transparent)]
    Loads(#[from] opensim_convert::LoadsError),
    #[error(transparent)]
    Storage(#[from] opensim_convert::StorageError),
}

pub(super) fn bad(file: &Path, message: String) -> DatasetError {
    DatasetError::Bad {
        path: file.display().to_string(),
        message,
    }
}

/// Strikes from the vertical force column `column` of `path` (times `sign`).
pub(super) fn grf_strikes(path: &Path, column: &str, sign: f64) -> Result<Vec<f64>, DatasetError> {
    let s = read_series(path).map_err(|m| bad(path, m))?;
    let fz = s
        .column(column)
        .ok_or_else(|| bad(path, format!("no column `{column}`")))?;
    let fz: Vec<f64> = fz.iter().map(|v| v * sign).collect();
    gait::heel_strikes(column, &s.time, &fz, &StrikeSettings::default())
        .map_err(|e| bad(path, e.to_string()))
}

/// The vertical (y) force column of the ExternalForce applied to the right calcaneus.
pub(super) fn right_vertical(loads: &ExternalLoads) -> Option<String> {
    loads
        .forces
        .iter()
        .find(|f| f.applied_to_body == "calcn_r")
        .or_else(|| {
            loads
                .forces
                .iter()
                .find(|f| f.applied_to_body.ends_with("_r"))
        })
        .filter(|f| !f.force_identifier.is_empty())
        .map(|f| format!("{}y", f.force_identifier))
}

/// The loads of a recorded trial, bound to their data, and the time span they share with the
/// IK's `[t0, t1]` (what can be run as recorded).
pub(super) fn recorded_loads(
    xml: &Path,
    grf: Option<PathBuf>,
    (t0, t1): (f64, f64),
) -> Result<(ExternalLoads, PathBuf, (f64, f64)), DatasetError> {
    let loads = ExternalLoads::read(xml)?;
    let data = grf.or_else(|| loads.datafile.clone()).ok_or_else(|| {
        bad(
            xml,
            "names no <datafile>: give the trial's `grf` (the loads' data file)".into(),
        )
    })?;
    let storage = opensim_convert::Storage::read(&data)?;
    let bound = loads.bind(&storage, &data)?;
    let (a, b) = bound.span();
    let (from, to) = (a.max(t0), b.min(t1));
    if from >= to {
        return Err(bad(
            &data,
            format!("the loads cover {a} to {b} s, none of the IK's {t0} to {t1} s"),
        ));
    }
    Ok((loads, data, (from, to)))
}

/// Heel strikes given in the TOML: finite and increasing.
pub(super) fn given_strikes(s: &[f64]) -> Result<Vec<f64>, String> {
    if let Some(k) = s.iter().position(|t| !t.is_finite()) {
        return Err(format!("strikes[{k}] is not a finite time"));
    }
    if let Some(k) = (1..s.len()).find(|&k| s[k] <= s[k - 1]) {
        return Err(format!(
            "strikes[{k}] = {} s is not after strikes[{}] = {} s (strike times must increase)",
            s[k],
            k - 1,
            s[k - 1]
        ));
    }
    Ok(s.to_vec())
}

/// The IK file's time range.
pub(super) fn ik_span(path: &Path) -> Result<(f64, f64), DatasetError> {
    let s = read_series(path).map_err(|m| bad(path, m))?;
    match (s.time.first(), s.time.last()) {
        (Some(&a), Some(&b)) if s.time.len() >= 3 => Ok((a, b)),
        _ => Err(bad(
            path,
            format!("{} rows; at least 3 are needed", s.time.len()),
        )),
    }
}

/// A recorded trial's EMG must cover every cycle scored.
pub(super) fn covers(time: &[f64], strikes: &[f64]) -> Result<(), String> {
    let (a, b) = (time[0], time[time.len() - 1]);
    let (first, last) = (strikes[0], strikes[strikes.len() - 1]);
    if a > first + 1e-9 {
        return Err(format!(
            "the EMG starts at {a} s, after the trial's first scored heel strike at {first} s"
        ));
    }
    if b < last - 1e-9 {
        return Err(format!(
            "the EMG ends at {b} s, before the trial's last scored heel strike at {last} s"
        ));
    }
    Ok(())
}
