//! A trial's signal files, as a user data set names them: columns over time from an OpenSim
//! Storage (`.mot`, `.sto`), a CSV with a `time` column or a C3D's analog channels, and right
//! heel strikes from marker trajectories (`.trc`, `.c3d`) by the kinematics (Zeni et al. 2008).

use std::collections::BTreeMap;
use std::path::Path;

use super::gait;

/// Columns over time, from a Storage file or a CSV with a `time` column.
pub(super) struct Series {
    pub time: Vec<f64>,
    pub labels: Vec<String>,
    pub columns: Vec<Vec<f64>>,
    pub degrees: Option<bool>,
}

pub(super) fn read_series(path: &Path) -> Result<Series, String> {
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
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.labels
            .iter()
            .position(|l| l == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// The sampling rate, refusing a time column that is not uniform.
    pub fn rate(&self) -> Result<f64, String> {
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

/// Right heel strikes from marker trajectories (Zeni et al. 2008), and the mean walking speed
/// over the cycles (m/s; near zero on a treadmill).
pub(super) fn marker_strikes(
    heel: Option<&str>,
    pelvis_names: &[String],
    forward: Option<[f64; 3]>,
    path: &Path,
) -> Result<(Vec<f64>, f64), String> {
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
    if time.len() < 2 {
        return Err(format!(
            "{} marker frames; at least 2 are needed",
            time.len()
        ));
    }
    let get = |m: &str| markers.get(m).cloned();
    let heel_name = heel.ok_or("give the `heel` marker")?;
    let heel = get(heel_name).ok_or(format!("no marker `{heel_name}`"))?;
    if pelvis_names.is_empty() {
        return Err("give the `pelvis` markers".into());
    }
    let pelvis_markers = pelvis_names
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
    let forward = match forward {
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
