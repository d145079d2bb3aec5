//! OpenSim / Motion Analysis marker files (`.trc`, PathFileType 4): a header of rate, frame and
//! marker counts and units, marker names over X/Y/Z columns, then one row per frame (Frame#,
//! Time, x y z per marker; empty fields for gaps). Positions are returned in metres.

use std::path::{Path, PathBuf};

/// Errors reading a .trc file, with the line.
#[derive(Debug, thiserror::Error)]
pub enum TrcError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}:{line}: {message}", path.display())]
    Format {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

/// Marker trajectories.
#[derive(Debug, Clone, PartialEq)]
pub struct Trc {
    /// Frames per second.
    pub rate: f64,
    /// The file's length unit (`mm`, `m`, ...); positions below are in metres.
    pub units: String,
    pub markers: Vec<String>,
    pub time: Vec<f64>,
    /// `positions[m][f]`: marker m at frame f (m), NaN where the marker was not seen.
    pub positions: Vec<Vec<[f64; 3]>>,
}

/// Metres per unit of a length unit (`m`, `cm`, `mm`), as motion-capture files name them.
pub fn unit_scale(units: &str) -> Option<f64> {
    match units.trim() {
        "m" => Some(1.0),
        "cm" => Some(0.01),
        "mm" => Some(0.001),
        _ => None,
    }
}

impl Trc {
    /// Reads a .trc file.
    pub fn read(path: impl AsRef<Path>) -> Result<Trc, TrcError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| TrcError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let bad = |line: usize, message: String| TrcError::Format {
            path: path.to_path_buf(),
            line,
            message,
        };
        let lines: Vec<&str> = text.lines().collect();
        if lines.len() < 5 || !lines[0].starts_with("PathFileType") {
            return Err(bad(1, "not a .trc file (no PathFileType line)".into()));
        }
        let keys: Vec<&str> = lines[1].split('\t').map(str::trim).collect();
        let vals: Vec<&str> = lines[2].split('\t').map(str::trim).collect();
        let get = |k: &str| {
            keys.iter()
                .position(|x| *x == k)
                .and_then(|i| vals.get(i).copied())
        };
        let rate: f64 = get("DataRate")
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| bad(3, "no DataRate".into()))?;
        let n_markers: usize = get("NumMarkers")
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| bad(3, "no NumMarkers".into()))?;
        let units = get("Units")
            .ok_or_else(|| bad(3, "no Units".into()))?
            .to_owned();
        let scale = unit_scale(&units).ok_or_else(|| bad(3, format!("unknown Units `{units}`")))?;
        let names: Vec<String> = lines[3]
            .split('\t')
            .skip(2)
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect();
        if names.len() != n_markers {
            return Err(bad(
                4,
                format!("{} marker names, NumMarkers says {n_markers}", names.len()),
            ));
        }
        let mut time = Vec::new();
        let mut positions = vec![Vec::new(); n_markers];
        for (i, line) in lines.iter().enumerate().skip(5) {
            if line.trim().is_empty() {
                continue;
            }
            let f: Vec<&str> = line.split('\t').collect();
            if f.len() < 2 + 3 * n_markers {
                return Err(bad(
                    i + 1,
                    format!("{} fields, expected {}", f.len(), 2 + 3 * n_markers),
                ));
            }
            let num = |s: &str, what: &str| -> Result<f64, TrcError> {
                let s = s.trim();
                if s.is_empty() {
                    return Ok(f64::NAN);
                }
                s.parse()
                    .map_err(|_| bad(i + 1, format!("{what}: `{s}` is not a number")))
            };
            let t = num(f[1], "Time")?;
            // NaN times are refused too: `t > prev` is false for them.
            if time.last().is_some_and(|&prev: &f64| {
                t.partial_cmp(&prev) != Some(std::cmp::Ordering::Greater)
            }) || !t.is_finite()
            {
                return Err(bad(i + 1, format!("Time {t} does not increase")));
            }
            time.push(t);
            for (m, name) in names.iter().enumerate() {
                let c = 2 + 3 * m;
                positions[m].push([
                    num(f[c], name)? * scale,
                    num(f[c + 1], name)? * scale,
                    num(f[c + 2], name)? * scale,
                ]);
            }
        }
        if time.is_empty() {
            return Err(bad(lines.len().max(1), "no frames after the header".into()));
        }
        Ok(Trc {
            rate,
            units,
            markers: names,
            time,
            positions,
        })
    }

    /// Trajectory of the marker named `name`.
    pub fn marker(&self, name: &str) -> Option<&[[f64; 3]]> {
        self.markers
            .iter()
            .position(|m| m == name)
            .map(|i| self.positions[i].as_slice())
    }
}
