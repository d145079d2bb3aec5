//! Falisse et al. (2019), one subject, 11 overground trials at natural speed (MIT licence), as
//! exported to `falisse2019_subject1_11trials_100pts.csv` in ../shared/data/falisse2019: per
//! trial, 100 points (0..99 % of the right gait cycle) of 14 EMG envelopes (absolute units) and
//! hip_flexion, knee_angle (negative in flexion), ankle_angle in degrees, and the right foot's
//! ground reaction (grf_Fore-aft, grf_Vertical, grf_Lateral, percent of body weight). Channels missing in a
//! trial are empty there; the mean is over the trials that have the channel. One speed bin,
//! `Natural`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::IoError;
use super::csv::Table;
use super::gaitdata::{Band, GRF_FORE_AFT, GRF_VERTICAL, SpeedBin};

/// The data set's single speed bin.
pub const BIN: &str = "Natural";

/// Where the data set is looked for: ../shared/data/falisse2019 beside the checkout.
pub fn default_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/falisse2019/falisse2019_subject1_11trials_100pts.csv")
}

/// The data set with, per channel, how many trials recorded it.
#[derive(Debug, Clone, PartialEq)]
pub struct Falisse2019 {
    pub bin: SpeedBin,
    pub trials_per_channel: BTreeMap<String, usize>,
}

/// What a column holds.
enum Kind {
    Emg,
    Angle,
    Grf,
}

/// The ground-reaction column `header` under Schwartz 2008's channel names (`Lateral` has no
/// Schwartz counterpart and keeps its own).
fn grf_channel(header: &str) -> Option<&'static str> {
    match header {
        "grf_Fore-aft" => Some(GRF_FORE_AFT),
        "grf_Vertical" => Some(GRF_VERTICAL),
        "grf_Lateral" => Some("Lateral"),
        _ => None,
    }
}

/// Reads the CSV export.
pub fn read(path: &Path) -> Result<Falisse2019, IoError> {
    if !path.is_file() {
        return Err(IoError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "Falisse 2019 data not found; put falisse2019_subject1_11trials_100pts.csv there",
            ),
        });
    }
    let t = Table::read(path)?;
    let trial = t.column_index("trial")?;
    let pct = t.numbers("pct_gait")?;
    // Trials in file order, each 100 rows.
    let mut order: Vec<String> = Vec::new();
    for row in &t.rows {
        if !order.contains(&row[trial]) {
            order.push(row[trial].clone());
        }
    }
    let rows_of = |tr: &str| -> Vec<usize> {
        (0..t.rows.len())
            .filter(|&r| t.rows[r][trial] == tr)
            .collect()
    };
    let grid: Vec<f64> = rows_of(&order[0]).into_iter().map(|r| pct[r]).collect();
    let mut emg = BTreeMap::new();
    let mut angles = BTreeMap::new();
    let mut grf = BTreeMap::new();
    let mut counts = BTreeMap::new();
    for (c, h) in t.headers.iter().enumerate() {
        // Angles to radians, ground reactions from percent to body weights.
        let (name, kind, scale) = if let Some(m) = h.strip_prefix("emg_") {
            (m.to_owned(), Kind::Emg, 1.0)
        } else if ["hip_flexion", "knee_angle", "ankle_angle"].contains(&h.as_str()) {
            (h.clone(), Kind::Angle, 1f64.to_radians())
        } else if let Some(ch) = grf_channel(h) {
            (ch.to_owned(), Kind::Grf, 0.01)
        } else {
            continue;
        };
        let mut trials = Vec::new();
        for tr in &order {
            // An empty field is a channel not recorded in that trial.
            let v: Vec<f64> = rows_of(tr)
                .into_iter()
                .map(|r| {
                    if t.rows[r][c].is_empty() {
                        Ok(f64::NAN)
                    } else {
                        t.number(r, c).map(|x| x * scale)
                    }
                })
                .collect::<Result<_, _>>()?;
            if v.len() != grid.len() {
                return Err(IoError::Parse {
                    path: path.to_path_buf(),
                    line: 0,
                    message: format!(
                        "trial {tr} has {} rows, trial {} has {}",
                        v.len(),
                        order[0],
                        grid.len()
                    ),
                });
            }
            trials.push(v);
        }
        let (band, n) = Band::across(grid.clone(), &trials);
        counts.insert(name.clone(), n);
        match kind {
            Kind::Emg => emg.insert(name, band),
            Kind::Angle => angles.insert(name, band),
            Kind::Grf => grf.insert(name, band),
        };
    }
    Ok(Falisse2019 {
        bin: SpeedBin {
            gait: None,
            name: BIN.into(),
            emg,
            angles,
            grf,
            moments: BTreeMap::new(),
        },
        trials_per_channel: counts,
    })
}
