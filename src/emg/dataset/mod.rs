//! A user data set: a small TOML that names one subject's (or a lab's) trials, turned into the
//! benchmark's human side, speed bins of gait-cycle means and SDs at 101 points, and, for trials
//! recorded with their ground reactions, what `compare` needs to run them as recorded.
//!
//! Per trial: right heel strikes from the vertical GRF (threshold and hysteresis, [`gait`]) or
//! given as times (GRF from a Storage file, a CSV or a C3D's analog channel), or from markers
//! (.trc, .c3d) by the kinematics ([`gait::heel_strikes_from_kinematics`]); joint angles from an
//! OpenSim IK `.mot`/`.sto` (`inDegrees` decides the unit, a sign per channel turns the file's
//! convention into the data set's); EMG from a `.sto`, `.mot`, `.csv` (with a `time` column) or
//! `.c3d` (analog channels), raw (envelope by [`envelope`]: DC removal, 20-450 Hz band-pass,
//! rectification, 6 Hz low-pass) or already an envelope, optionally shifted by an
//! electromechanical delay, divided by MVC values when given. Each cycle goes to the trial's
//! `bin`, or by the trial's `speed` (m/s; from the markers' pelvis travel when not given) to the
//! `[bins]` range holding it. EMG without MVC values is normalised per channel by the peak of
//! its mean cycle over the whole data set.
//!
//! A trial that gives `external_loads` (an OpenSim ExternalLoads `.xml`) is *recorded*: its IK is
//! run as recorded with those loads. Its heel strikes come, unless given, from the vertical
//! force of the ExternalForce applied to the right calcaneus; its scored cycles are those
//! between strikes inside the IK's time range, which the loads and the EMG must cover. A bin
//! with recorded trials is scored on them alone (a walked trial in it is left out, with a note).
//!
//! ```toml
//! mass = 72.0               # optional: subject mass (kg)
//! scale = "subject01_scale.toml"  # optional: scale factors (ScaleSet .xml or factors TOML)
//! osim = "subject01.osim"   # optional: the model the IK was solved on (knee convention)
//! ik_cutoff_hz = 6.0        # optional: recorded trials' coordinate low-pass (0: none)
//! [bodies]                  # optional: ExternalForce body -> model body
//! calcn_r = "calcn_r"
//! [bins]                    # optional: name = [lowest, highest) speed in m/s
//! Free = [1.0, 1.5]
//! [angles]                  # channel = { column, sign }
//! "Knee Flex/Extension" = { column = "knee_angle_r", sign = -1.0 }
//! [emg]                     # channel = column
//! "Rectus Femoris" = "RF"
//! [[trial]]
//! ik = "walk_IK.mot"
//! external_loads = "walk_grf.xml"  # optional: run as recorded with these loads
//! emg = "walk_emg.csv"      # optional; emg_kind = "raw" (default) or "envelope"
//! grf = "walk_grf.mot"      # or strikes = [0.61, 1.85]; grf_column = "ground_force_vy",
//!                           # grf_sign = -1.0 for a plate that measures -Fz
//! speed = 1.3               # or bin = "Free"
//! ```

mod cycles;
mod file;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use opensim_convert::ExternalLoads;

pub use super::trial_checks::DatasetError;
use super::trial_checks::{
    bad, covers, given_strikes, grf_strikes, ik_span, recorded_loads, right_vertical,
};
use super::trial_files::{marker_strikes, read_series};
use crate::io::gaitdata::SpeedBin;
use cycles::{bins, cut_angles, cut_emg, normalise_emg};
use file::{File, Gathered, Trial};

/// A trial to run as recorded, with its measured loads.
#[derive(Debug, Clone)]
pub struct RecordedTrial {
    /// `trial N (FILE)`, for messages and reports.
    pub label: String,
    /// A short name, unique in the data set (the IK file's stem), for output files.
    pub name: String,
    pub ik: PathBuf,
    pub loads: ExternalLoads,
    /// The loads' data file (the trial's `grf`, else the XML's `<datafile>`).
    pub data: PathBuf,
    pub bin: String,
    /// Right heel strikes bounding the scored cycles (s), where the IK and the loads overlap.
    pub strikes: Vec<f64>,
    /// The time span the IK and the loads share (s): the frames run as recorded.
    pub span: (f64, f64),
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
    /// The trials run as recorded, in file order.
    pub recorded: Vec<RecordedTrial>,
    /// Bins scored on recorded trials (the others are walked from their mean angles).
    pub recorded_bins: BTreeSet<String>,
    /// ExternalForce body names -> model body names.
    pub bodies: BTreeMap<String, String>,
    /// The `.osim` the IK files were solved on, resolved against the TOML's folder.
    pub osim: Option<PathBuf>,
    pub ik_cutoff_hz: f64,
    /// Per trial: its label and whether it was `recorded` or `walked`.
    pub trial_kinds: Vec<(String, &'static str)>,
    /// What the loader decided or left out, for the user.
    pub notes: Vec<String>,
}

/// Loads a user data set TOML (paths relative to it).
pub fn load(path: &Path) -> Result<UserDataset, DatasetError> {
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, e.to_string()))?;
    let f: File = toml::from_str(&text).map_err(|e| bad(path, e.to_string().replace('\n', " ")))?;
    if f.trial.is_empty() {
        return Err(bad(path, "no [[trial]]".into()));
    }
    let cutoff = f
        .ik_cutoff_hz
        .unwrap_or(crate::retarget::trial::DEFAULT_CUTOFF_HZ);
    if !(cutoff.is_finite() && cutoff >= 0.0) {
        return Err(bad(path, format!("ik_cutoff_hz = {cutoff}: expected >= 0")));
    }
    if let Some(m) = f
        .mass
        .filter(|m| !(m.is_finite() && *m > 0.0 && *m < 1000.0))
    {
        return Err(bad(
            path,
            format!("mass = {m} kg: a subject's mass is a positive number under 1000 kg"),
        ));
    }
    if let Some((channel, v)) = f.mvc.iter().find(|(_, v)| !(v.is_finite() && **v > 0.0)) {
        return Err(bad(
            path,
            format!("mvc for `{channel}` = {v}: an MVC must be a positive number"),
        ));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut gathered = Gathered::default();
    let mut recorded = Vec::new();
    let mut kinds = Vec::new();
    for (i, trial) in f.trial.iter().enumerate() {
        let which = format!("trial {}", i + 1);
        let r = read_trial(&f, trial, &which, dir, path, &mut gathered)?;
        let label = match &trial.ik {
            Some(ik) => format!("{which} ({})", ik.display()),
            None => which.clone(),
        };
        kinds.push((label, if r.is_some() { "recorded" } else { "walked" }));
        recorded.extend(r);
    }
    name_trials(&mut recorded);
    normalise_emg(&f, &mut gathered.emg, path)?;
    let recorded_bins: BTreeSet<String> = recorded.iter().map(|t| t.bin.clone()).collect();
    let mut notes = Vec::new();
    for cycles in gathered
        .angles
        .values_mut()
        .chain(gathered.emg.values_mut())
    {
        let before = cycles.len();
        cycles.retain(|(bin, rec, _)| *rec || !recorded_bins.contains(bin));
        if cycles.len() < before && notes.is_empty() {
            notes.push(format!(
                "{}: walked trials in bins that have recorded trials ({}) are left out: a bin \
                 is scored on the cycles its models ran",
                path.display(),
                recorded_bins.iter().cloned().collect::<Vec<_>>().join(", ")
            ));
        }
    }
    let bins = bins(&f, &gathered);
    if bins.is_empty() {
        return Err(bad(
            path,
            "no trial gave a full gait cycle of any channel".into(),
        ));
    }
    Ok(UserDataset {
        bins,
        mass: f.mass,
        map: f.map.as_ref().map(|m| dir.join(m)),
        scale: f.scale.as_ref().map(|m| dir.join(m)),
        recorded,
        recorded_bins,
        bodies: f.bodies.clone(),
        osim: f.osim.as_ref().map(|m| dir.join(m)),
        ik_cutoff_hz: cutoff,
        trial_kinds: kinds,
        notes,
    })
}

/// Unique short names: the IK file's stem, numbered where two trials share one.
fn name_trials(recorded: &mut [RecordedTrial]) {
    let stems: Vec<String> = recorded
        .iter()
        .map(|t| {
            t.ik.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "trial".into())
        })
        .collect();
    for (k, t) in recorded.iter_mut().enumerate() {
        let shared = stems.iter().filter(|s| **s == stems[k]).count() > 1;
        t.name = if shared {
            format!("{}-{}", stems[k], k + 1)
        } else {
            stems[k].clone()
        };
    }
}

/// One trial's cycles into `gathered`; returns the trial when it is recorded.
fn read_trial(
    f: &File,
    trial: &Trial,
    which: &str,
    dir: &Path,
    toml: &Path,
    gathered: &mut Gathered,
) -> Result<Option<RecordedTrial>, DatasetError> {
    let tbad = |m: String| bad(toml, format!("{which}: {m}"));
    let from_markers = match (&trial.strikes, &trial.grf, &trial.markers) {
        (None, None, Some(m)) => {
            let m = dir.join(m);
            let r = marker_strikes(trial.heel.as_deref(), &trial.pelvis, trial.forward, &m);
            Some(r.map_err(|e| bad(&m, e))?)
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
    // A recorded trial: its loads, bound to their data and covering the IK.
    let recorded = match &trial.external_loads {
        Some(xml) => {
            let ik = trial.ik.as_ref().ok_or_else(|| {
                tbad("`external_loads` runs the trial as recorded: give its `ik`".into())
            })?;
            let ik = dir.join(ik);
            let span = ik_span(&ik)?;
            let (loads, data, span) = recorded_loads(
                &dir.join(xml),
                trial.grf.as_ref().map(|g| dir.join(g)),
                span,
            )?;
            Some((ik, span, loads, data))
        }
        None => None,
    };
    let strikes = match (&trial.strikes, &recorded, &trial.grf) {
        _ if from_markers.is_some() => from_markers.map(|m| m.0).unwrap_or_default(),
        (Some(s), _, _) => given_strikes(s).map_err(tbad)?,
        (None, Some((_, _, loads, data)), _) => {
            let column = trial.grf_column.clone().or_else(|| right_vertical(loads));
            let column = column.ok_or_else(|| {
                tbad("no ExternalForce on calcn_r: give `grf_column` or `strikes`".into())
            })?;
            grf_strikes(data, &column, trial.grf_sign)?
        }
        (None, None, Some(g)) => {
            let column = trial.grf_column.as_deref().unwrap_or("ground_force_vy");
            grf_strikes(&dir.join(g), column, trial.grf_sign)?
        }
        (None, None, None) => return Err(tbad("give `grf`, `strikes` or `markers`".into())),
    };
    // A recorded trial scores the cycles its IK and loads both cover; the others those each file
    // covers.
    let strikes = match &recorded {
        Some((ik, (t0, t1), _, _)) => {
            // Strikes the user wrote are all scored, so each must lie where the trial runs;
            // those found in the loads are taken where the IK runs too.
            if let Some(s) = trial
                .strikes
                .iter()
                .flatten()
                .find(|&&s| s < *t0 - 1e-9 || s > *t1 + 1e-9)
            {
                return Err(tbad(format!(
                    "strike at {s} s lies outside {t0} to {t1} s, where the IK and the loads \
                     overlap"
                )));
            }
            let inside: Vec<f64> = strikes
                .iter()
                .copied()
                .filter(|&s| s >= *t0 && s <= *t1)
                .collect();
            if inside.len() < 2 {
                return Err(bad(
                    ik,
                    format!(
                        "{} heel strike(s) from {t0} to {t1} s, where the IK and the loads \
                         overlap: no full gait cycle to score",
                        inside.len()
                    ),
                ));
            }
            inside
        }
        None => strikes,
    };
    if strikes.len() < 2 {
        return Err(tbad(format!(
            "{} heel strike(s): no full gait cycle",
            strikes.len()
        )));
    }
    let is_recorded = recorded.is_some();
    if let Some(ik) = &trial.ik {
        let ik = dir.join(ik);
        let s = read_series(&ik).map_err(|m| bad(&ik, m))?;
        cut_angles(
            f,
            &s,
            &ik,
            &strikes,
            &bin,
            is_recorded,
            &mut gathered.angles,
        )?;
    }
    if let Some(emg) = &trial.emg {
        let emg = dir.join(emg);
        let s = read_series(&emg).map_err(|m| bad(&emg, m))?;
        if is_recorded {
            covers(&s.time, &strikes).map_err(|m| bad(&emg, m))?;
        }
        let ctx = (f, trial, toml, which);
        cut_emg(
            ctx,
            &s,
            &emg,
            &strikes,
            &bin,
            is_recorded,
            &mut gathered.emg,
        )?;
    }
    Ok(recorded.map(|(ik, span, loads, data)| RecordedTrial {
        label: format!("{which} ({})", ik.display()),
        name: String::new(),
        ik,
        loads,
        data,
        bin,
        strikes,
        span,
    }))
}
