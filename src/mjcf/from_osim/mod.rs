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

mod report;
mod validate;

pub use report::{Job, Outcome, REPORT_FILES, execute, report_markdown, report_svg};
pub use validate::{
    PEER_SCRIPT, PathError, per_muscle, run_opensim, tune_wraps, validate, validate_muscles,
};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use opensim_convert::convert::{self, Conversion, OsimModel};

use super::MjcfError;
use super::doc::{Document, format_numbers, set_attr};
use crate::sim::{Data, Model};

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

pub(super) fn osim_err(e: opensim_convert::OsimError) -> MjcfError {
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
pub(super) struct Poser<'a> {
    model: &'a Model,
    data: Data,
    default: Vec<f64>,
}

impl<'a> Poser<'a> {
    pub(super) fn new(model: &'a Model, conversion: &Conversion) -> Result<Self, MjcfError> {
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
    pub(super) fn lengths(&mut self, joint: usize, value: f64) -> Result<Vec<f64>, MjcfError> {
        let mut q = self.default.clone();
        q[self.model.index().joints[joint].qpos_adr] = value;
        self.model.apply_couplings(&mut q);
        self.data.set_positions(&q)?;
        Ok(self.data.tendon_lengths().to_vec())
    }
}

pub(super) fn joint_of(model: &Model, coordinate: &str) -> Result<usize, MjcfError> {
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
    from_osim_with(path, &convert::Options::default())
}

/// [`from_osim`] with conversion options.
pub fn from_osim_with(path: &Path, options: &convert::Options) -> Result<Converted, MjcfError> {
    from_model(convert::read_model(path).map_err(osim_err)?, options)
}

/// [`from_osim_with`] on a model already read.
pub(super) fn from_model(
    osim: OsimModel,
    options: &convert::Options,
) -> Result<Converted, MjcfError> {
    let path = osim.path.clone();
    let path = path.as_path();
    let conversion = convert::convert_with(&osim, options).map_err(osim_err)?;
    if let Ok(p) = std::env::var("DBG_RAW") {
        std::fs::write(p, &conversion.mjcf).unwrap();
    }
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

/// The muscle sidecar's path for an MJCF path.
pub fn sidecar_path(out: &Path) -> PathBuf {
    out.with_extension("muscles.json")
}

/// Reads a muscle sidecar written by [`muscles_json`].
pub fn read_sidecar(path: &Path) -> Result<Vec<opensim_convert::OsimMuscle>, MjcfError> {
    let bad = |m: String| MjcfError::Read {
        path: path.to_path_buf(),
        message: m,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    // The keys `muscles_json` writes; any other is a typo that would be ignored.
    let unknown = |obj: &serde_json::Value, known: &[&str]| {
        obj.as_object()
            .and_then(|o| o.keys().find(|k| !known.contains(&k.as_str())).cloned())
    };
    if let Some(k) = unknown(&v, &["source", "units", "muscles"]) {
        return Err(bad(format!("unknown key `{k}`")));
    }
    let muscles = v["muscles"]
        .as_array()
        .ok_or_else(|| bad("no `muscles` list".into()))?;
    const MUSCLE_KEYS: [&str; 8] = [
        "name",
        "kind",
        "max_isometric_force",
        "optimal_fiber_length",
        "tendon_slack_length",
        "pennation_angle_at_optimal",
        "properties",
        "curves",
    ];
    muscles
        .iter()
        .map(|m| {
            let name = m["name"].as_str().unwrap_or_default().to_owned();
            if let Some(k) = unknown(m, &MUSCLE_KEYS) {
                return Err(bad(format!("muscle `{name}`: unknown key `{k}`")));
            }
            let num = |k: &str| {
                m[k].as_f64()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(format!("muscle `{name}`: no finite number `{k}`")))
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
