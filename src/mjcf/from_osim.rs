//! `mjcf from-osim`: an OpenSim model converted to MJCF (`opensim_convert::convert`), its muscles
//! given MuJoCo length ranges, and the result validated against OpenSim's own musculotendon
//! lengths and moment arms.
//!
//! Length ranges: each free coordinate is swept over its range with the others at their
//! defaults (couplings applied), the way MyoConverter measures them. The MuJoCo muscle's
//! `range` is then set rigid-consistently with OpenSim's parameters, range = (LR - l_ts) / l_opt,
//! so that MuJoCo's L0 equals optimal_fiber_length (docs/opensim.md).
//!
//! Validation: OpenSim 4.6 (`opensim_convert/peer/opensim_paths.py`) sweeps each free coordinate
//! and reports lengths and moment arms (`Muscle::computeMomentArm`); here the converted model
//! is put in the same poses and its tendon lengths read from libmujoco, with moment arms
//! r = -dL/dq by central differences through the couplings (so that coupled coordinates count,
//! as in OpenSim's MomentArmSolver).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use opensim_convert::convert::{self, Conversion, OsimModel};

use super::MjcfError;
use super::doc::{Document, format_numbers, set_attr};
use crate::io::csv::Table;
use crate::sim::{Data, Model};

/// The OpenSim peer script, embedded so the binary runs it from anywhere.
pub const PEER_SCRIPT: &str = include_str!("../../opensim_convert/peer/opensim_paths.py");

/// Points per coordinate in the length-range sweep.
const SWEEP_POINTS: usize = 41;

/// A converted model, compiled.
pub struct Converted {
    pub osim: OsimModel,
    pub conversion: Conversion,
    pub doc: Document,
    pub model: Model,
    /// Per muscle: the measured MTU length range (m) and the MuJoCo `range` set from it.
    pub ranges: Vec<(String, [f64; 2], [f64; 2])>,
    /// Per muscle: MuJoCo's curve parameters fitted to the OpenSim muscle's curves.
    pub gains: Vec<(String, super::osim_gains::Gains)>,
}

fn osim_err(e: opensim_convert::OsimError) -> MjcfError {
    MjcfError::Invalid(e.to_string())
}

/// Free coordinates (not locked, not coupled) with their ranges, in file order.
pub fn free_coordinates(osim: &OsimModel) -> Vec<(String, [f64; 2])> {
    osim.joints
        .iter()
        .flat_map(|j| j.coordinates.iter())
        .filter(|c| !c.locked && !osim.couplers.iter().any(|k| k.dependent == c.name))
        .map(|c| (c.name.clone(), c.range))
        .collect()
}

/// A pose of the converted model: the default with one coordinate set, couplings applied.
struct Poser<'a> {
    model: &'a Model,
    data: Data,
    default: Vec<f64>,
}

impl<'a> Poser<'a> {
    fn new(model: &'a Model, conversion: &Conversion) -> Result<Self, MjcfError> {
        let mut default = model.qpos0().to_vec();
        for (name, v) in &conversion.default_qpos {
            let j = model.index().joint(name).ok_or_else(|| {
                MjcfError::Invalid(format!("converted model has no joint `{name}`"))
            })?;
            default[model.index().joints[j].qpos_adr] = *v;
        }
        Ok(Poser {
            model,
            data: model.make_data(),
            default,
        })
    }

    /// Tendon lengths with coordinate `joint` at `value`.
    fn lengths(&mut self, joint: usize, value: f64) -> Result<Vec<f64>, MjcfError> {
        let mut q = self.default.clone();
        q[self.model.index().joints[joint].qpos_adr] = value;
        self.model.apply_couplings(&mut q);
        let qvel = vec![0.0; self.model.nv()];
        self.data.set_kinematics(&q, &qvel)?;
        Ok(self.data.tendon_lengths().to_vec())
    }
}

fn joint_of(model: &Model, coordinate: &str) -> Result<usize, MjcfError> {
    model
        .index()
        .joint(coordinate)
        .ok_or_else(|| MjcfError::NoSuch {
            model: model.label().to_owned(),
            kind: "joint for coordinate",
            name: coordinate.to_owned(),
        })
}

/// Converts an .osim file and sets its muscles' length ranges.
pub fn from_osim(path: &Path) -> Result<Converted, MjcfError> {
    let osim = convert::read_model(path).map_err(osim_err)?;
    let conversion = convert::convert(&osim).map_err(osim_err)?;
    let label = path.display().to_string();
    let root = opensim_convert::xml::parse(&conversion.mjcf, path)?;
    let mut doc = Document { root, label };
    let model = doc.compile()?;

    let tendon_of: Vec<usize> = conversion
        .tendons
        .iter()
        .map(|(_, t)| {
            model.index().tendon(t).ok_or_else(|| MjcfError::NoSuch {
                model: doc.label.clone(),
                kind: "tendon",
                name: t.clone(),
            })
        })
        .collect::<Result<_, _>>()?;
    let mut lo = vec![f64::INFINITY; tendon_of.len()];
    let mut hi = vec![f64::NEG_INFINITY; tendon_of.len()];
    let mut poser = Poser::new(&model, &conversion)?;
    for (coord, [a, b]) in free_coordinates(&osim) {
        let j = joint_of(&model, &coord)?;
        for i in 0..SWEEP_POINTS {
            let v = a + (b - a) * i as f64 / (SWEEP_POINTS - 1) as f64;
            let l = poser.lengths(j, v)?;
            for (k, &t) in tendon_of.iter().enumerate() {
                lo[k] = lo[k].min(l[t]);
                hi[k] = hi[k].max(l[t]);
            }
        }
    }
    let params: BTreeMap<&str, &opensim_convert::OsimMuscle> = osim
        .muscles
        .iter()
        .map(|m| (m.muscle.name.as_str(), &m.muscle))
        .collect();
    let mut ranges = Vec::new();
    for (k, (muscle, _)) in conversion.tendons.iter().enumerate() {
        let p = params[muscle.as_str()];
        let lr = [lo[k], hi[k].max(lo[k] + 1e-6)];
        let (lts, lopt) = (p.tendon_slack_length, p.optimal_fiber_length);
        let range = [(lr[0] - lts) / lopt, (lr[1] - lts) / lopt];
        if !(range[1] > 0.0 && range[1] > range[0]) {
            return Err(MjcfError::Invalid(format!(
                "{}: muscle `{muscle}`: its MTU never gets longer than tendon_slack_length {lts} m (range [{:.4}, {:.4}] m)",
                path.display(),
                lr[0],
                lr[1]
            )));
        }
        ranges.push((muscle.clone(), lr, range));
    }
    let gains: Vec<_> = ranges
        .iter()
        .map(|(m, _, _)| (m.clone(), super::osim_gains::fit(params[m.as_str()])))
        .collect();
    set_muscles(&mut doc, &ranges, &gains, &params);
    add_mimic_sites(&mut doc, &osim)?;
    let model = doc.compile()?;
    Ok(Converted {
        osim,
        conversion,
        doc,
        model,
        ranges,
        gains,
    })
}

/// MuscleMimic's mimic sites (at body origins, as `mjcf add-mimic-sites` places them on
/// MyoFullBody) on the gait2392 family's bodies: the torso stands in for lumbar1, and for the
/// head 0.5 m above the lumbar joint when the model has no head; a missing talus gives the
/// calcaneus, missing toes gait2392's MTP location on it.
fn add_mimic_sites(doc: &mut Document, osim: &OsimModel) -> Result<(), MjcfError> {
    let has = |b: &str| osim.bodies.iter().any(|x| x.name == b);
    let mut sites = Vec::new();
    let mut put = |site: &str, bodies: &[&str], pos: [f64; 3]| {
        if let Some(b) = bodies.iter().find(|b| has(b)) {
            sites.push((site.to_owned(), (*b).to_owned(), pos));
        }
    };
    put("pelvis_mimic", &["pelvis"], [0.0; 3]);
    put("upper_body_mimic", &["torso", "lumbar1"], [0.0; 3]);
    if has("head") {
        put("head_mimic", &["head"], [0.0; 3]);
    } else {
        put("head_mimic", &["torso"], [0.0, 0.5, 0.0]);
    }
    for (side, s) in [("left", "l"), ("right", "r")] {
        put(
            &format!("{side}_hip_mimic"),
            &[&format!("femur_{s}")],
            [0.0; 3],
        );
        put(
            &format!("{side}_knee_mimic"),
            &[&format!("tibia_{s}")],
            [0.0; 3],
        );
        put(
            &format!("{side}_ankle_mimic"),
            &[&format!("talus_{s}"), &format!("calcn_{s}")],
            [0.0; 3],
        );
        if has(&format!("toes_{s}")) {
            put(
                &format!("{side}_toes_mimic"),
                &[&format!("toes_{s}")],
                [0.0; 3],
            );
        } else {
            // A one-piece foot: gait2392's MTP joint location in the calcaneus.
            put(
                &format!("{side}_toes_mimic"),
                &[&format!("calcn_{s}")],
                [0.1788, -0.002, 0.00108],
            );
        }
        put(
            &format!("{side}_shoulder_mimic"),
            &[&format!("humerus_{s}")],
            [0.0; 3],
        );
        put(
            &format!("{side}_elbow_mimic"),
            &[&format!("ulna_{s}")],
            [0.0; 3],
        );
        put(
            &format!("{side}_hand_mimic"),
            &[&format!("hand_{s}"), &format!("lunate_{s}")],
            [0.0; 3],
        );
    }
    super::add_sites(doc, &sites, &mut super::EditLog::default())
}

fn set_muscles(
    doc: &mut Document,
    ranges: &[(String, [f64; 2], [f64; 2])],
    gains: &[(String, super::osim_gains::Gains)],
    params: &BTreeMap<&str, &opensim_convert::OsimMuscle>,
) {
    let gains: BTreeMap<&str, &super::osim_gains::Gains> =
        gains.iter().map(|(n, g)| (n.as_str(), g)).collect();
    let by_name: BTreeMap<&str, ([f64; 2], [f64; 2])> = ranges
        .iter()
        .map(|(n, lr, r)| (n.as_str(), (*lr, *r)))
        .collect();
    for s in doc
        .root
        .children
        .iter_mut()
        .filter(|s| s.name == "actuator")
    {
        for a in s.children.iter_mut().filter(|a| a.name == "muscle") {
            let Some(name) = a.attr("name").map(str::to_owned) else {
                continue;
            };
            if let Some((lr, r)) = by_name.get(name.as_str()) {
                set_attr(a, "lengthrange", &format_numbers(lr));
                set_attr(a, "range", &format_numbers(r));
                let g = gains[name.as_str()];
                set_attr(a, "lmin", &format_numbers(&[g.lmin]));
                set_attr(a, "lmax", &format_numbers(&[g.lmax]));
                set_attr(a, "fpmax", &format_numbers(&[g.fpmax]));
                set_attr(a, "fvmax", &format_numbers(&[g.fvmax]));
            }
            if let Some(v) = params[name.as_str()]
                .properties
                .get("max_contraction_velocity")
            {
                set_attr(a, "vmax", &format_numbers(&[*v]));
            }
        }
    }
}

/// The muscle parameters sidecar (`MODEL.muscles.json`) the `elastic` pipeline reads.
pub fn muscles_json(osim: &OsimModel) -> String {
    let muscles: Vec<serde_json::Value> = osim
        .muscles
        .iter()
        .map(|m| {
            let p = &m.muscle;
            serde_json::json!({
                "name": p.name,
                "kind": p.kind,
                "max_isometric_force": p.max_isometric_force,
                "optimal_fiber_length": p.optimal_fiber_length,
                "tendon_slack_length": p.tendon_slack_length,
                "pennation_angle_at_optimal": p.pennation_angle_at_optimal,
                "properties": p.properties,
                "curves": p.curves,
            })
        })
        .collect();
    let doc = serde_json::json!({
        "source": osim.path.file_name().and_then(|f| f.to_str()),
        "units": "SI (N, m, rad, s)",
        "muscles": muscles,
    });
    serde_json::to_string_pretty(&doc).expect("json") + "\n"
}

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
}

/// Compares the converted model with OpenSim's sweep (`opensim_paths.py`'s CSV).
pub fn validate(c: &Converted, reference: &Path) -> Result<Vec<PathError>, MjcfError> {
    let t = Table::read(reference)?;
    let (coord, value, muscle) = (
        t.column_index("coordinate")?,
        t.numbers("value")?,
        t.column_index("muscle")?,
    );
    let (length, arm) = (t.numbers("length")?, t.numbers("moment_arm")?);
    let tendons: BTreeMap<&str, &str> = c
        .conversion
        .tendons
        .iter()
        .map(|(m, t)| (m.as_str(), t.as_str()))
        .collect();
    let mut poser = Poser::new(&c.model, &c.conversion)?;
    let mut acc: BTreeMap<(String, String), Vec<(f64, f64)>> = BTreeMap::new();
    let h = 1e-6;
    // Lengths and moment arms of every tendon, per pose (the CSV lists muscles per pose).
    let mut poses: BTreeMap<(usize, u64), (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for r in 0..t.rows.len() {
        let (cname, mname) = (&t.rows[r][coord], &t.rows[r][muscle]);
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
            .push((l0[ti] - length[r], arms[ti] - arm[r]));
    }
    Ok(acc
        .into_iter()
        .map(|((muscle, coordinate), e)| {
            let rms = |f: fn(&(f64, f64)) -> f64| {
                (e.iter().map(|x| f(x).powi(2)).sum::<f64>() / e.len() as f64).sqrt()
            };
            let max = |f: fn(&(f64, f64)) -> f64| e.iter().map(|x| f(x).abs()).fold(0.0, f64::max);
            PathError {
                muscle,
                coordinate,
                samples: e.len(),
                length_rms: rms(|x| x.0),
                length_max: max(|x| x.0),
                moment_arm_rms: rms(|x| x.1),
                moment_arm_max: max(|x| x.1),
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

/// The report's Markdown: conversion notes, fits, and the validation table.
pub fn report_markdown(c: &Converted, errors: Option<&[PathError]>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# {} converted to MJCF\n", c.osim.path.display());
    let _ = writeln!(
        s,
        "{} bodies, {} joints, {} muscles; MuJoCo: nq {}, nu {}, {} joint equalities.\n",
        c.osim.bodies.len(),
        c.osim.joints.len(),
        c.osim.muscles.len(),
        c.model.nq(),
        c.model.nu(),
        c.model.joint_couplings().len()
    );
    s.push_str("## Approximations and elements not carried\n\n");
    for n in &c.conversion.notes {
        let _ = writeln!(s, "- {n}");
    }
    s.push_str("\n## Polynomial fits (MuJoCo joint equalities, quartic)\n\n| joint | driven by | max error |\n|---|---|---|\n");
    for f in &c.conversion.fits {
        let (v, unit) = if f.slide {
            (f.max_error * 1e3, "mm")
        } else {
            (f.max_error.to_degrees(), "deg")
        };
        let _ = writeln!(s, "| {} | {} | {v:.3} {unit} |", f.joint, f.driver);
    }
    s.push_str(
        "\n## MuJoCo muscles\n\nlengthrange from sweeping the free coordinates; range = (lengthrange - tendon_slack_length) / optimal_fiber_length; lmin, lmax, fpmax fitted to the Millard curves (osim_gains), with the RMS misfit in normalised force:\n\n| muscle | lengthrange (m) | range | lmin | lmax | fpmax | fvmax | active RMS | passive RMS |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for ((m, lr, r), (_, g)) in c.ranges.iter().zip(&c.gains) {
        let _ = writeln!(
            s,
            "| {m} | {:.4}-{:.4} | {:.3}-{:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} |",
            lr[0], lr[1], r[0], r[1], g.lmin, g.lmax, g.fpmax, g.fvmax, g.active_rms, g.passive_rms
        );
    }
    if let Some(errors) = errors {
        s.push_str("\n## Against OpenSim 4.6\n\nRMS over each free coordinate's range (others at default), per muscle:\n\n| muscle | MTU length RMS (mm) | moment arm RMS (mm) |\n|---|---|---|\n");
        for (m, l, r) in per_muscle(errors) {
            let _ = writeln!(s, "| {m} | {:.3} | {:.3} |", l * 1e3, r * 1e3);
        }
    }
    s
}

/// A bar figure of the per-muscle RMS errors (mm), with the 1 mm and 2 mm targets.
pub fn report_svg(errors: &[PathError]) -> String {
    let rows = per_muscle(errors);
    let (w, bar, left) = (800.0, 14.0, 150.0);
    let h = 60.0 + bar * rows.len() as f64;
    let xmax = rows
        .iter()
        .map(|r| (r.1 * 1e3).max(r.2 * 1e3))
        .fold(3.0, f64::max);
    let panel = (w - left - 90.0) / 2.0;
    let x = |p: usize, v: f64| left + p as f64 * (panel + 45.0) + panel * (v / xmax).min(1.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"10\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    for (p, (title, target)) in [
        ("MTU length RMS error (mm)", 1.0),
        ("moment arm RMS error (mm)", 2.0),
    ]
    .iter()
    .enumerate()
    {
        let _ = writeln!(s, "<text x=\"{}\" y=\"20\">{title}</text>", x(p, 0.0));
        let _ = writeln!(
            s,
            "<line x1=\"{0}\" y1=\"28\" x2=\"{0}\" y2=\"{1}\" stroke=\"red\" stroke-dasharray=\"3,2\"/>",
            x(p, *target),
            h - 20.0
        );
    }
    for p in 0..2 {
        for t in [0.0, 0.5 * xmax, xmax] {
            let _ = writeln!(
                s,
                "<text x=\"{:.2}\" y=\"{}\" text-anchor=\"middle\">{t:.1}</text>",
                x(p, t),
                h - 6.0
            );
        }
    }
    for (i, (m, l, r)) in rows.iter().enumerate() {
        let y = 30.0 + bar * i as f64;
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{m}</text>",
            left - 6.0,
            y + bar - 4.0
        );
        for (p, v) in [l * 1e3, r * 1e3].iter().enumerate() {
            let _ = writeln!(
                s,
                "<rect x=\"{}\" y=\"{y}\" width=\"{:.2}\" height=\"{}\" fill=\"#4a7ab7\"/>",
                x(p, 0.0),
                x(p, *v) - x(p, 0.0),
                bar - 3.0
            );
            let _ = writeln!(
                s,
                "<text x=\"{:.2}\" y=\"{}\" font-size=\"8\">{v:.2}</text>",
                x(p, *v) + 3.0,
                y + bar - 5.0
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// What `mjcf from-osim` is asked to do.
pub struct Job {
    pub osim: PathBuf,
    /// The MJCF to write; the muscle sidecar goes next to it (`NAME.muscles.json`).
    pub out: PathBuf,
    /// Folder for the report (conversion.md, validation.csv, validation.svg, validation.png).
    pub report: Option<PathBuf>,
    /// OpenSim's sweep to validate against; without it OpenSim is run through `python`.
    pub reference: Option<PathBuf>,
    pub python: String,
    pub points: usize,
    pub force: bool,
}

/// What the job wrote and the validation's per-muscle errors (when a report was asked for).
pub struct Outcome {
    pub written: Vec<PathBuf>,
    pub converted: Converted,
    pub errors: Option<Vec<PathError>>,
}

/// The muscle sidecar's path for an MJCF path.
pub fn sidecar_path(out: &Path) -> PathBuf {
    out.with_extension("muscles.json")
}

/// Converts, validates when asked, and writes everything (each file atomically; nothing is
/// written when any step fails, and nothing is replaced without `force`).
pub fn execute(job: &Job) -> Result<Outcome, MjcfError> {
    let sidecar = sidecar_path(&job.out);
    let mut targets = vec![job.out.clone(), sidecar.clone()];
    if let Some(dir) = &job.report {
        for f in REPORT_FILES {
            targets.push(dir.join(f));
        }
    }
    if !job.force
        && let Some(t) = targets.iter().find(|t| t.exists())
    {
        return Err(crate::io::IoError::Exists(t.clone()).into());
    }
    let converted = from_osim(&job.osim)?;
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![
        (job.out.clone(), converted.doc.to_xml().into_bytes()),
        (sidecar, muscles_json(&converted.osim).into_bytes()),
    ];
    let mut errors = None;
    if let Some(dir) = &job.report {
        let reference = match &job.reference {
            Some(r) => r.clone(),
            None => {
                let r = std::env::temp_dir()
                    .join(format!("musclebench-opensim-{}.csv", std::process::id()));
                run_opensim(&job.python, &job.osim, &r, job.points)?;
                r
            }
        };
        let e = validate(&converted, &reference);
        if job.reference.is_none() {
            let _ = std::fs::remove_file(&reference);
        }
        let e = e?;
        let svg = report_svg(&e);
        let png =
            crate::score::figures::png(&svg, 2.0).map_err(|x| MjcfError::Invalid(x.to_string()))?;
        let mut csv = String::from(
            "muscle,coordinate,samples,length_rms_m,length_max_m,moment_arm_rms_m,moment_arm_max_m\n",
        );
        for r in &e {
            let _ = writeln!(
                csv,
                "{},{},{},{:?},{:?},{:?},{:?}",
                r.muscle,
                r.coordinate,
                r.samples,
                r.length_rms,
                r.length_max,
                r.moment_arm_rms,
                r.moment_arm_max
            );
        }
        std::fs::create_dir_all(dir)
            .map_err(|x| MjcfError::Invalid(format!("{}: {x}", dir.display())))?;
        files.push((
            dir.join(REPORT_FILES[0]),
            report_markdown(&converted, Some(&e)).into_bytes(),
        ));
        files.push((dir.join(REPORT_FILES[1]), csv.into_bytes()));
        files.push((dir.join(REPORT_FILES[2]), svg.into_bytes()));
        files.push((dir.join(REPORT_FILES[3]), png));
        errors = Some(e);
    }
    let mut written = Vec::new();
    for (path, bytes) in &files {
        crate::io::write_atomic(path, bytes, job.force)?;
        written.push(path.clone());
    }
    Ok(Outcome {
        written,
        converted,
        errors,
    })
}

/// The report's files, in the order [`execute`] writes them.
pub const REPORT_FILES: [&str; 4] = [
    "conversion.md",
    "validation.csv",
    "validation.svg",
    "validation.png",
];

/// Reads a muscle sidecar written by [`muscles_json`].
pub fn read_sidecar(path: &Path) -> Result<Vec<opensim_convert::OsimMuscle>, MjcfError> {
    let bad = |m: String| MjcfError::Read {
        path: path.to_path_buf(),
        message: m,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let muscles = v["muscles"]
        .as_array()
        .ok_or_else(|| bad("no `muscles` list".into()))?;
    muscles
        .iter()
        .map(|m| {
            let name = m["name"].as_str().unwrap_or_default().to_owned();
            let num = |k: &str| {
                m[k].as_f64()
                    .ok_or_else(|| bad(format!("muscle `{name}`: no number `{k}`")))
            };
            Ok(opensim_convert::OsimMuscle {
                kind: m["kind"].as_str().unwrap_or_default().to_owned(),
                max_isometric_force: num("max_isometric_force")?,
                optimal_fiber_length: num("optimal_fiber_length")?,
                tendon_slack_length: num("tendon_slack_length")?,
                pennation_angle_at_optimal: num("pennation_angle_at_optimal")?,
                properties: serde_json::from_value(m["properties"].clone()).unwrap_or_default(),
                curves: serde_json::from_value(m["curves"].clone()).unwrap_or_default(),
                line: 0,
                name,
            })
        })
        .collect()
}
