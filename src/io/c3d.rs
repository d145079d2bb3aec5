//! C3D motion-capture files (c3d.org's format) through the maintained `c3dio` crate: marker
//! trajectories (in metres, from the POINT:UNITS the file states; NaN where the residual marks a
//! sample invalid) and analog channels (EMG, force-plate forces and moments, at the analog
//! rate, scaled by the crate as the format defines). Times start at the file's first frame.
//!
//! c3dio 0.8.0 drops the EVENT:TIMES values (its parser keeps `len % 2` rows instead of
//! `len / 2`), so events are not read here: heel strikes come from the force plates or the
//! kinematics.

use std::path::{Path, PathBuf};

use super::IoError;
use opensim_convert::trc::unit_scale;

/// A C3D file's markers and analog channels.
#[derive(Debug, Clone)]
pub struct C3dFile {
    pub path: PathBuf,
    pub markers: Vec<String>,
    /// Frames per second of the markers.
    pub marker_rate: f64,
    pub marker_time: Vec<f64>,
    /// `marker_positions[m][f]` (m); NaN where not seen.
    pub marker_positions: Vec<Vec<[f64; 3]>>,
    pub analog_labels: Vec<String>,
    pub analog_units: Vec<String>,
    pub analog_rate: f64,
    pub analog_time: Vec<f64>,
    /// `analog[c][k]`, in the channel's units.
    pub analog: Vec<Vec<f64>>,
}

/// `c3dio`'s reader, whose panics on some malformed files (a capacity overflow from a
/// corrupt parameter section, found by `cargo bench --bench fuzz`) become errors. The panic
/// hook is silenced meanwhile so the user sees one line, not a panic message.
fn load_guarded(path: &Path) -> Result<c3dio::C3d, String> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let loaded = std::panic::catch_unwind(|| {
        c3dio::C3d::load_path(path.to_path_buf()).map_err(|e| format!("{e:?}"))
    });
    std::panic::set_hook(hook);
    loaded
        .unwrap_or_else(|_| Err("its header or parameters are corrupt (the reader gave up)".into()))
}

impl C3dFile {
    /// Reads a C3D file.
    pub fn read(path: &Path) -> Result<C3dFile, IoError> {
        let parse = |message: String| IoError::Parse {
            path: path.to_path_buf(),
            line: 0,
            message,
        };
        if !path.is_file() {
            return Err(IoError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            });
        }
        let c = load_guarded(path).map_err(|e| parse(format!("not a readable C3D file: {e}")))?;
        let p = &c.points;
        let units: String = p
            .units
            .iter()
            .collect::<String>()
            .trim_matches('\0')
            .to_owned();
        let scale = if p.labels.is_empty() {
            1.0
        } else {
            unit_scale(&units)
                .ok_or_else(|| parse(format!("POINT:UNITS `{units}` is not m, cm or mm")))?
        };
        let marker_rate = p.frame_rate as f64;
        let frames = p.points.rows();
        let start = (p.first_frame.max(1) - 1) as f64;
        let marker_time = (0..frames)
            .map(|f| (start + f as f64) / marker_rate.max(1e-300))
            .collect();
        let marker_positions = (0..p.points.cols())
            .map(|m| {
                (0..frames)
                    .map(|f| {
                        let s = &p.points[(f, m)];
                        if s.residual < 0.0 {
                            [f64::NAN; 3]
                        } else {
                            s.point.map(|x| x as f64 * scale)
                        }
                    })
                    .collect()
            })
            .collect();
        let a = &c.analog;
        let analog_rate = a.rate as f64;
        let samples = a.analog.rows();
        let analog_time = (0..samples)
            .map(|k| start / marker_rate.max(1e-300) + k as f64 / analog_rate.max(1e-300))
            .collect();
        let analog = (0..a.analog.cols())
            .map(|ch| (0..samples).map(|k| a.analog[(k, ch)]).collect())
            .collect();
        Ok(C3dFile {
            path: path.to_path_buf(),
            markers: p.labels.iter().map(|l| l.trim().to_owned()).collect(),
            marker_rate,
            marker_time,
            marker_positions,
            analog_labels: a.labels.iter().map(|l| l.trim().to_owned()).collect(),
            analog_units: a.units.iter().map(|u| u.trim().to_owned()).collect(),
            analog_rate,
            analog_time,
            analog,
        })
    }

    /// The analog channel labelled `label`.
    pub fn analog_channel(&self, label: &str) -> Result<&[f64], IoError> {
        self.analog_labels
            .iter()
            .position(|l| l == label)
            .map(|i| self.analog[i].as_slice())
            .ok_or_else(|| IoError::MissingColumn {
                path: self.path.clone(),
                column: label.to_owned(),
            })
    }

    /// The marker labelled `label`.
    pub fn marker(&self, label: &str) -> Option<&[[f64; 3]]> {
        self.markers
            .iter()
            .position(|l| l == label)
            .map(|i| self.marker_positions[i].as_slice())
    }
}
