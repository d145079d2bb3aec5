//! A user data set: a small TOML that names one subject's (or a lab's) trials, turned into the
//! benchmark's human side, speed bins of gait-cycle means and SDs at 101 points.
//!
//! Per trial: right heel strikes from the vertical GRF (threshold and hysteresis, [`gait`]) or
//! given as times (GRF from a Storage file, a CSV or a C3D's analog channel), or from markers
//! (.trc, .c3d) by the kinematics ([`gait::heel_strikes_from_kinematics`]); joint angles from an OpenSim IK `.mot`/`.sto` (`inDegrees` decides the unit,
//! a sign per channel turns the file's convention into the data set's); EMG from a `.sto`,
//! `.mot`, `.csv` (with a `time` column) or `.c3d` (analog channels), raw (envelope by [`envelope`]: DC removal, 20-450 Hz
//! band-pass, rectification, 6 Hz low-pass) or already an envelope, optionally shifted by an
//! electromechanical delay, divided by MVC values when given. Each cycle goes to the trial's
//! `bin`, or by the trial's `speed` (m/s; from the markers' pelvis travel when not given) to the
//! `[bins]` range holding it. EMG without MVC
//! values is normalised per channel by the peak of its mean cycle over the whole data set.
//!
//! ```toml
//! mass = 72.0               # optional: subject mass (kg)
//! scale = "subject01_scale.toml"  # optional: scale factors (ScaleSet .xml or factors TOML)
//! [bins]                    # optional: name = [lowest, highest) speed in m/s
//! Free = [1.0, 1.5]
//! [angles]                  # channel = { column, sign }
//! "Knee Flex/Extension" = { column = "knee_angle_r", sign = -1.0 }
//! [emg]                     # channel = column
//! "Rectus Femoris" = "RF"
//! [[trial]]
//! ik = "walk_IK.mot"
//! emg = "walk_emg.csv"      # optional; emg_kind = "raw" (default) or "envelope"
//! grf = "walk_grf.mot"      # or strikes = [0.61, 1.85]; grf_column = "ground_force_vy",
//!                           # grf_sign = -1.0 for a plate that measures -Fz
//! speed = 1.3               # or bin = "Free"
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::envelope::{self, EnvelopeSettings};
use super::gait::{self, StrikeSettings};
use crate::io::gaitdata::{Band, SpeedBin};

/// Errors of a user data set, each naming its file.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {message}")]
    Bad { path: String, message: String },
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    bins: BTreeMap<String, [f64; 2]>,
    #[serde(default)]
    angles: BTreeMap<String, Angle>,
    #[serde(default)]
    emg: BTreeMap<String, String>,
    /// Channel -> MVC value, in the envelope's units.
    #[serde(default)]
    mvc: BTreeMap<String, f64>,
    /// Electromechanical delay (s).
    #[serde(default)]
    delay: f64,
    #[serde(default)]
    envelope: Option<EnvelopeSettings>,
    /// Subject mass (kg), for the record.
    mass: Option<f64>,
    /// A channel map TOML (model muscles and coordinates to these channels).
    map: Option<PathBuf>,
    /// The subject's scale factors: an OpenSim ScaleTool `<ScaleSet>` .xml or a factors TOML
    /// (`mjcf scale`'s formats); `compare` adds each model scaled by them.
    scale: Option<PathBuf>,
    trial: Vec<Trial>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Angle {
    column: String,
    #[serde(default = "one")]
    sign: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Trial {
    ik: Option<PathBuf>,
    emg: Option<PathBuf>,
    #[serde(default = "raw")]
    emg_kind: String,
    grf: Option<PathBuf>,
    #[serde(default = "vy")]
    grf_column: String,
    /// Multiplies the GRF column into an upward force (C3D plates often measure -Fz).
    #[serde(default = "one")]
    grf_sign: f64,
    strikes: Option<Vec<f64>>,
    /// Markers (.trc or .c3d) for heel strikes from the kinematics when there is no GRF.
    markers: Option<PathBuf>,
    /// The scored (right) heel marker, and the pelvis markers whose mean is the pelvis.
    heel: Option<String>,
    #[serde(default)]
    pelvis: Vec<String>,
    /// The lab axis the subject walks along (default: the pelvis's travel; needed on a
    /// treadmill).
    forward: Option<[f64; 3]>,
    speed: Option<f64>,
    bin: Option<String>,
}

/// Right heel strikes from marker trajectories (Zeni et al. 2008), and the mean walking speed
/// over the cycles (m/s; near zero on a treadmill).
fn marker_strikes(trial: &Trial, path: &Path) -> Result<(Vec<f64>, f64), String> {
    // Marker name -> positions, over `time`.
    let (time, markers): (Vec<f64>, BTreeMap<String, Vec<[f64; 3]>>) = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("c3d"))
    {
        let c = crate::io::c3d::C3dFile::read(path).map_err(|e| e.to_string())?;
        (
            c.marker_time,
            c.markers.into_iter().zip(c.marker_positions).collect(),
        )
    } else {
        let c = opensim_convert::Trc::read(path).map_err(|e| e.to_string())?;
        (c.time, c.markers.into_iter().zip(c.positions).collect())
    };
    let get = |m: &str| markers.get(m).cloned();
    let heel_name = trial.heel.as_deref().ok_or("give the `heel` marker")?;
    let heel = get(heel_name).ok_or(format!("no marker `{heel_name}`"))?;
    if trial.pelvis.is_empty() {
        return Err("give the `pelvis` markers".into());
    }
    let pelvis_markers = trial
        .pelvis
        .iter()
        .map(|m| get(m).ok_or(format!("no marker `{m}`")))
        .collect::<Result<Vec<_>, _>>()?;
    let n = pelvis_markers.len() as f64;
    let pelvis: Vec<[f64; 3]> = (0..time.len())
        .map(|f| {
            let mut p = [0.0; 3];
            for m in &pelvis_markers {
                (0..3).for_each(|k| p[k] += m[f][k] / n);
            }
            p
        })
        .collect();
    let forward = match trial.forward {
        Some(f) => f,
        None => {
            let (a, b) = (pelvis[0], pelvis[pelvis.len() - 1]);
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let travel = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if travel.is_nan() || travel < 0.1 {
                return Err(format!(
                    "the pelvis travels {travel:.3} m (a treadmill?): give `forward`, the lab axis of walking"
                ));
            }
            d.map(|x| x / travel)
        }
    };
    let norm = forward.iter().map(|x| x * x).sum::<f64>().sqrt();
    let along = |p: &[f64; 3]| (0..3).map(|k| p[k] * forward[k] / norm).sum::<f64>();
    let ahead: Vec<f64> = heel
        .iter()
        .zip(&pelvis)
        .map(|(h, p)| along(h) - along(p))
        .collect();
    if let Some(k) = ahead.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "frame {}: a heel or pelvis marker is missing",
            k + 1
        ));
    }
    let strikes =
        gait::heel_strikes_from_kinematics(heel_name, &time, &ahead).map_err(|e| e.to_string())?;
    let progress: Vec<f64> = pelvis.iter().map(along).collect();
    let speeds =
        gait::cycle_speeds(heel_name, &time, &progress, &strikes).map_err(|e| e.to_string())?;
    let speed = speeds.iter().sum::<f64>() / speeds.len().max(1) as f64;
    Ok((strikes, speed))
}

fn raw() -> String {
    "raw".into()
}
fn vy() -> String {
    "ground_force_vy".into()
}

/// A loaded user data set.
#[derive(Debug, Clone)]
pub struct UserDataset {
    pub bins: Vec<SpeedBin>,
    pub mass: Option<f64>,
    /// The channel map the TOML names, resolved against its folder.
    pub map: Option<PathBuf>,
    /// The subject's scale-factor file, resolved against the TOML's folder.
    pub scale: Option<PathBuf>,
}

/// Columns over time, from a Storage file or a CSV with a `time` column.
struct Series {
    time: Vec<f64>,
    labels: Vec<String>,
    columns: Vec<Vec<f64>>,
    degrees: Option<bool>,
}

fn read_series(path: &Path) -> Result<Series, String> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("c3d"))
    {
        let c = crate::io::c3d::C3dFile::read(path).map_err(|e| e.to_string())?;
        return Ok(Series {
            time: c.analog_time,
            labels: c.analog_labels,
            columns: c.analog,
            degrees: None,
        });
    }
    if path.extension().is_some_and(|e| e == "csv") {
        let t = crate::io::csv::Table::read(path).map_err(|e| e.to_string())?;
        let time = t.numbers("time").map_err(|e| e.to_string())?;
        let mut labels = Vec::new();
        let mut columns = Vec::new();
        for h in t.headers.iter().filter(|h| *h != "time") {
            labels.push(h.clone());
            columns.push(t.numbers(h).map_err(|e| e.to_string())?);
        }
        return Ok(Series {
            time,
            labels,
            columns,
            degrees: None,
        });
    }
    let s = opensim_convert::Storage::read(path).map_err(|e| e.to_string())?;
    Ok(Series {
        degrees: s.in_degrees(),
        time: s.time,
        labels: s.labels,
        columns: s.columns,
    })
}

impl Series {
    fn column(&self, name: &str) -> Option<&[f64]> {
        self.labels
            .iter()
            .position(|l| l == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// The sampling rate, refusing a time column that is not uniform.
    fn rate(&self) -> Result<f64, String> {
        let n = self.time.len();
        if n < 3 {
            return Err(format!("{n} samples; at least 3 are needed"));
        }
        let dt = (self.time[n - 1] - self.time[0]) / (n - 1) as f64;
        match (1..n).find(|&k| ((self.time[k] - self.time[k - 1]) - dt).abs() > 1e-3 * dt) {
            Some(k) => Err(format!(
                "row {}: the time step differs from the file's mean {dt} s (mixed sampling rates?)",
                k + 1
            )),
            None => Ok(1.0 / dt),
        }
    }
}

/// Cycles of one channel: (bin, 101 values) each.
type Cycles = BTreeMap<String, Vec<(String, Vec<f64>)>>;

/// Loads a user data set TOML (paths relative to it).
pub fn load(path: &Path) -> Result<UserDataset, DatasetError> {
    let shown = path.display().to_string();
    let bad = |file: &Path, message: String| DatasetError::Bad {
        path: file.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, e.to_string()))?;
    let f: File = toml::from_str(&text).map_err(|e| bad(path, e.to_string().replace('\n', " ")))?;
    if f.trial.is_empty() {
        return Err(bad(path, "no [[trial]]".into()));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let settings = f.envelope.unwrap_or_default();
    let (mut angle_cycles, mut emg_cycles): (Cycles, Cycles) = Default::default();
    for (i, trial) in f.trial.iter().enumerate() {
        let which = format!("trial {}", i + 1);
        let tbad = |m: String| bad(path, format!("{which}: {m}"));
        let from_markers = match (&trial.strikes, &trial.grf, &trial.markers) {
            (None, None, Some(m)) => {
                let m = dir.join(m);
                Some(marker_strikes(trial, &m).map_err(|e| bad(&m, e))?)
            }
            _ => None,
        };
        let speed = trial.speed.or(from_markers.as_ref().map(|m| m.1));
        let bin = match (&trial.bin, speed) {
            (Some(b), _) => b.clone(),
            (None, Some(v)) => f
                .bins
                .iter()
                .find(|(_, [lo, hi])| v >= *lo && v < *hi)
                .map(|(n, _)| n.clone())
                .ok_or_else(|| tbad(format!("speed {v} m/s is in none of the [bins]")))?,
            (None, None) => return Err(tbad("give `bin` or `speed`".into())),
        };
        let strikes = match (&trial.strikes, &trial.grf) {
            _ if from_markers.is_some() => from_markers.map(|m| m.0).unwrap_or_default(),
            (Some(s), _) => s.clone(),
            (None, Some(g)) => {
                let g = dir.join(g);
                let s = read_series(&g).map_err(|m| bad(&g, m))?;
                let fz = s
                    .column(&trial.grf_column)
                    .ok_or_else(|| bad(&g, format!("no column `{}`", trial.grf_column)))?;
                let fz: Vec<f64> = fz.iter().map(|v| v * trial.grf_sign).collect();
                gait::heel_strikes(&trial.grf_column, &s.time, &fz, &StrikeSettings::default())
                    .map_err(|e| bad(&g, e.to_string()))?
            }
            (None, None) => return Err(tbad("give `grf`, `strikes` or `markers`".into())),
        };
        if strikes.len() < 2 {
            return Err(tbad(format!(
                "{} heel strike(s): no full gait cycle",
                strikes.len()
            )));
        }
        if let Some(ik) = &trial.ik {
            let ik = dir.join(ik);
            let s = read_series(&ik).map_err(|m| bad(&ik, m))?;
            let to_rad = match s.degrees {
                Some(true) => std::f64::consts::PI / 180.0,
                Some(false) => 1.0,
                None => return Err(bad(&ik, "no inDegrees in the header".into())),
            };
            for (channel, a) in &f.angles {
                let y: Vec<f64> = s
                    .column(&a.column)
                    .ok_or_else(|| bad(&ik, format!("no column `{}`", a.column)))?
                    .iter()
                    .map(|v| v * a.sign * to_rad)
                    .collect();
                cut(&s.time, &y, &strikes, channel, &bin, &mut angle_cycles)
                    .map_err(|m| bad(&ik, m))?;
            }
        }
        if let Some(emg) = &trial.emg {
            let emg = dir.join(emg);
            let s = read_series(&emg).map_err(|m| bad(&emg, m))?;
            let fs = s.rate().map_err(|m| bad(&emg, m))?;
            for (channel, column) in &f.emg {
                let x = s
                    .column(column)
                    .ok_or_else(|| bad(&emg, format!("no column `{column}`")))?;
                let mut env = match trial.emg_kind.as_str() {
                    "raw" => envelope::envelope(column, x, fs, &settings)
                        .map_err(|e| bad(&emg, e.to_string()))?,
                    "envelope" => {
                        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
                            return Err(bad(
                                &emg,
                                format!("row {}, column `{column}`: not a finite number", k + 1),
                            ));
                        }
                        x.to_vec()
                    }
                    other => return Err(tbad(format!("emg_kind `{other}`: raw or envelope"))),
                };
                if f.delay != 0.0 {
                    env = envelope::delay(&env, fs, f.delay);
                }
                if let Some(&mvc) = f.mvc.get(channel) {
                    envelope::normalise(column, &mut env, mvc)
                        .map_err(|e| bad(path, e.to_string()))?;
                }
                cut(&s.time, &env, &strikes, channel, &bin, &mut emg_cycles)
                    .map_err(|m| bad(&emg, m))?;
            }
        }
    }
    // Without MVC values, EMG is normalised by the peak of each channel's mean cycle.
    for (channel, cycles) in emg_cycles.iter_mut() {
        if f.mvc.contains_key(channel) {
            continue;
        }
        let n = cycles.len() as f64;
        let peak = (0..101)
            .map(|k| cycles.iter().map(|(_, c)| c[k]).sum::<f64>() / n)
            .fold(f64::MIN, f64::max);
        for (_, c) in cycles.iter_mut() {
            envelope::normalise(channel, c, peak).map_err(|e| bad(path, e.to_string()))?;
        }
    }
    let mut names: Vec<String> = angle_cycles
        .values()
        .chain(emg_cycles.values())
        .flat_map(|c| c.iter().map(|(b, _)| b.clone()))
        .collect();
    names.sort();
    names.dedup();
    // Bins in the order of their speed ranges, then the others by name.
    names.sort_by_key(|n| {
        f.bins
            .get(n)
            .map(|r| r[0])
            .unwrap_or(f64::INFINITY)
            .to_bits()
    });
    let band = |cycles: &[(String, Vec<f64>)], bin: &str| -> Option<Band> {
        let own: Vec<&Vec<f64>> = cycles
            .iter()
            .filter(|(b, _)| b == bin)
            .map(|(_, c)| c)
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
    let bins = names
        .iter()
        .map(|name| SpeedBin {
            name: name.clone(),
            emg: emg_cycles
                .iter()
                .filter_map(|(ch, c)| band(c, name).map(|b| (ch.clone(), b)))
                .collect(),
            angles: angle_cycles
                .iter()
                .filter_map(|(ch, c)| band(c, name).map(|b| (ch.clone(), b)))
                .collect(),
            gait: None,
        })
        .collect::<Vec<_>>();
    if bins.is_empty() {
        return Err(DatasetError::Bad {
            path: shown,
            message: "no trial gave a full gait cycle of any channel".into(),
        });
    }
    Ok(UserDataset {
        bins,
        mass: f.mass,
        map: f.map.map(|m| dir.join(m)),
        scale: f.scale.map(|m| dir.join(m)),
    })
}

/// Cuts `y(time)` into the cycles between consecutive `strikes` that it covers.
fn cut(
    time: &[f64],
    y: &[f64],
    strikes: &[f64],
    channel: &str,
    bin: &str,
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
            .push((bin.to_owned(), c.to_vec()));
    }
    Ok(())
}
