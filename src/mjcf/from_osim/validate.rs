//! Validation of a converted model against OpenSim 4.6: the peer script's sweep of
//! musculotendon lengths and moment arms, the same poses in libmujoco, and the per-wrap choice
//! of enforcing OpenSim's quadrants.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use opensim_convert::convert;

use super::{Converted, Poser, from_model, joint_of, osim_err};
use crate::io::csv::Table;
use crate::mjcf::MjcfError;

/// The OpenSim peer script, embedded so the binary runs it from anywhere.
pub const PEER_SCRIPT: &str = include_str!("../../../opensim_convert/peer/opensim_paths.py");

/// Runs the OpenSim peer script on `osim`, writing its CSV to `out`.
pub fn run_opensim(python: &str, osim: &Path, out: &Path, points: usize) -> Result<(), MjcfError> {
    let dir = std::env::temp_dir().join(format!("musclebench-opensim-{}", std::process::id()));
    std::fs::create_dir_all(&dir)
        .map_err(|e| MjcfError::Invalid(format!("{}: {e}", dir.display())))?;
    let script = dir.join("opensim_paths.py");
    std::fs::write(&script, PEER_SCRIPT)
        .map_err(|e| MjcfError::Invalid(format!("{}: {e}", script.display())))?;
    let osim = std::path::absolute(osim).unwrap_or_else(|_| osim.to_path_buf());
    let out = std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf());
    let status = std::process::Command::new(python)
        .arg(&script)
        .arg(&osim)
        .arg(&out)
        .arg("--points")
        .arg(points.to_string())
        .current_dir(&dir)
        .status();
    let _ = std::fs::remove_dir_all(&dir);
    let status = status.map_err(|e| MjcfError::Invalid(format!("cannot run `{python}`: {e}")))?;
    if !status.success() {
        return Err(MjcfError::Invalid(format!(
            "OpenSim peer failed on {} ({status}); it needs `{python} -m pip install opensim==4.6`",
            osim.display()
        )));
    }
    Ok(())
}

/// One muscle's agreement with OpenSim about one coordinate.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PathError {
    pub muscle: String,
    pub coordinate: String,
    pub samples: usize,
    /// RMS and largest |MuJoCo - OpenSim| (m).
    pub length_rms: f64,
    pub length_max: f64,
    pub moment_arm_rms: f64,
    pub moment_arm_max: f64,
    /// Largest |OpenSim's getLength - the length of OpenSim's own path| (m): nonzero only where
    /// a path wraps over more than one object (`opensim_paths.py` says why). Lengths are
    /// compared with the path's.
    pub opensim_gap_max: f64,
}

/// One sample's MuJoCo - OpenSim length and moment arm, and OpenSim's getLength - its path's
/// length (m).
type Misfit = (f64, f64, f64);

/// Compares the converted model with OpenSim's sweep (`opensim_paths.py`'s CSV).
pub fn validate(c: &Converted, reference: &Path) -> Result<Vec<PathError>, MjcfError> {
    validate_muscles(c, reference, None)
}

/// [`validate`] for the muscles in `only` (all when none).
pub fn validate_muscles(
    c: &Converted,
    reference: &Path,
    only: Option<&BTreeSet<&str>>,
) -> Result<Vec<PathError>, MjcfError> {
    let t = Table::read(reference)?;
    let (coord, value, muscle) = (
        t.column_index("coordinate")?,
        t.numbers("value")?,
        t.column_index("muscle")?,
    );
    let (reported, arm) = (t.numbers("length")?, t.numbers("moment_arm")?);
    // The length of OpenSim's own path; sweeps written before the column existed have only
    // getLength.
    let length = t.numbers("path_length").or_else(|_| t.numbers("length"))?;
    let tendons: BTreeMap<&str, &str> = c
        .conversion
        .tendons
        .iter()
        .map(|(m, t)| (m.as_str(), t.as_str()))
        .collect();
    let mut poser = Poser::new(&c.model, &c.conversion)?;
    let mut acc: BTreeMap<(String, String), Vec<Misfit>> = BTreeMap::new();
    let h = 1e-6;
    // Lengths and moment arms of every tendon, per pose (the CSV lists muscles per pose).
    let mut poses: BTreeMap<(usize, u64), (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for r in 0..t.rows.len() {
        let (cname, mname) = (&t.rows[r][coord], &t.rows[r][muscle]);
        if only.is_some_and(|o| !o.contains(mname.as_str())) {
            continue;
        }
        let bad = |message: String| {
            MjcfError::Invalid(format!("{}:{}: {message}", reference.display(), r + 2))
        };
        let tendon = tendons
            .get(mname.as_str())
            .ok_or_else(|| bad(format!("muscle `{mname}` is not in the converted model")))?;
        let ti = c.model.index().tendon(tendon).expect("converted tendon");
        let j = joint_of(&c.model, cname).map_err(|e| bad(e.to_string()))?;
        let v = value[r];
        let key = (j, v.to_bits());
        if let std::collections::btree_map::Entry::Vacant(slot) = poses.entry(key) {
            let l0 = poser.lengths(j, v)?;
            let lp = poser.lengths(j, v + h)?;
            let lm = poser.lengths(j, v - h)?;
            let arms = lp
                .iter()
                .zip(&lm)
                .map(|(p, m)| -(p - m) / (2.0 * h))
                .collect();
            slot.insert((l0, arms));
        }
        let (l0, arms) = &poses[&key];
        acc.entry((mname.clone(), cname.clone()))
            .or_default()
            .push((
                l0[ti] - length[r],
                arms[ti] - arm[r],
                reported[r] - length[r],
            ));
    }
    // A sweep that leaves muscles out would validate only the rest: it is the wrong file, or
    // cut short.
    let swept: BTreeSet<&str> = acc.keys().map(|(m, _)| m.as_str()).collect();
    let missing: Vec<&str> = tendons
        .keys()
        .copied()
        .filter(|m| only.is_none_or(|o| o.contains(m)) && !swept.contains(m))
        .collect();
    if !missing.is_empty() {
        return Err(MjcfError::Invalid(format!(
            "{}: the sweep has no rows for {} of the model's {} muscles ({}): not this model's \
             sweep, or cut short",
            reference.display(),
            missing.len(),
            tendons.len(),
            missing.join(", ")
        )));
    }
    Ok(acc
        .into_iter()
        .map(|((muscle, coordinate), e)| {
            let rms = |f: fn(&Misfit) -> f64| {
                (e.iter().map(|x| f(x).powi(2)).sum::<f64>() / e.len() as f64).sqrt()
            };
            let max = |f: fn(&Misfit) -> f64| e.iter().map(|x| f(x).abs()).fold(0.0, f64::max);
            PathError {
                muscle,
                coordinate,
                samples: e.len(),
                length_rms: rms(|x| x.0),
                length_max: max(|x| x.0),
                moment_arm_rms: rms(|x| x.1),
                moment_arm_max: max(|x| x.1),
                opensim_gap_max: max(|x| x.2),
            }
        })
        .collect())
}

/// Per muscle: RMS over all its coordinates' samples of length and moment-arm error (m).
pub fn per_muscle(errors: &[PathError]) -> Vec<(String, f64, f64)> {
    let mut acc: BTreeMap<&str, (f64, f64, usize)> = BTreeMap::new();
    for e in errors {
        let a = acc.entry(e.muscle.as_str()).or_default();
        a.0 += e.length_rms.powi(2) * e.samples as f64;
        a.1 += e.moment_arm_rms.powi(2) * e.samples as f64;
        a.2 += e.samples;
    }
    acc.into_iter()
        .map(|(m, (l, r, n))| (m.to_owned(), (l / n as f64).sqrt(), (r / n as f64).sqrt()))
        .collect()
}

/// The wraps whose OpenSim quadrant, enforced by a MuJoCo side site, brings the muscles that
/// use them closer to OpenSim's sweep at `reference`: each quadrant-constrained wrap is tried
/// on its own against the conversion without side sites, and kept when it lowers those
/// muscles' summed squared errors (length in units of 1 mm, moment arm of 2 mm, the targets)
/// by more than 10%.
pub fn tune_wraps(path: &Path, reference: &Path) -> Result<BTreeSet<String>, MjcfError> {
    let osim = convert::read_model(path).map_err(osim_err)?;
    let constrained: BTreeSet<&str> = osim
        .bodies
        .iter()
        .flat_map(|b| &b.wraps)
        .filter(|w| w.quadrant.starts_with(['+', '-']))
        .map(|w| w.name.as_str())
        .collect();
    let mut users: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for m in &osim.muscles {
        for w in m
            .wraps
            .iter()
            .filter(|w| constrained.contains(w.object.as_str()))
        {
            users
                .entry(w.object.as_str())
                .or_default()
                .insert(m.muscle.name.as_str());
        }
    }
    let score = |errors: &[PathError], muscles: &BTreeSet<&str>| -> f64 {
        per_muscle(errors)
            .iter()
            .filter(|(m, _, _)| muscles.contains(m.as_str()))
            .map(|(_, l, r)| (l / 1e-3).powi(2) + (r / 2e-3).powi(2))
            .sum()
    };
    let base = validate(
        &from_model(osim.clone(), &convert::Options::default())?,
        reference,
    )?;
    let mut chosen = BTreeSet::new();
    for (wrap, muscles) in &users {
        let options = convert::Options {
            side_sites: BTreeSet::from([wrap.to_string()]),
            ..Default::default()
        };
        let e = validate_muscles(
            &from_model(osim.clone(), &options)?,
            reference,
            Some(muscles),
        )?;
        if score(&e, muscles) < 0.9 * score(&base, muscles) {
            chosen.insert(wrap.to_string());
        }
    }
    Ok(chosen)
}
