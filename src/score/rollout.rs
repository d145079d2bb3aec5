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
