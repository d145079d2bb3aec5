//! Millard parameters for the muscles of an MJCF model, and which source gave each one.
//!
//! - Fiso: the MJCF muscle's peak force (`gainprm` force, or scale/acc0).
//! - Optimal fiber length and tendon slack length: by default the rigid-consistent pair from
//!   the MJCF normalisation (lopt = L0, lts = LR0 - L0 range0), so the elastic model works
//!   over the same operating range as MuJoCo's; optionally from the OpenSim or HyFyDy model.
//!   Where that lts is not positive the tendon is rigid and lts only a length offset
//!   (`Source::MjcfRigid`).
//! - Pennation (MJCF has none): from the OpenSim model by name (MyoSuite's legs derive from
//!   Rajagopal 2016 and share its names), else from HyFyDy's H2190 through the group map
//!   (`mjcf/muscle_map.json`), else 0.

use std::collections::HashMap;
use std::path::Path;

use opensim_convert::OsimMuscle;

use super::millard::{Millard, MillardParams, params::max_pennation_angle};
use super::mujoco::RigidMuscle;
use crate::io::hfd::HfdMuscle;
use crate::sim::Model;

/// Where one parameter came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    Mjcf,
    /// The MJCF normalisation implies a tendon slack length <= 0 (MuJoCo's default `range`
    /// on a muscle whose path changes length by more than 0.3 of its fibers): no elastic
    /// tendon exists, so the muscle keeps MuJoCo's normalisation exactly (optimal fiber length
    /// L0, the non-positive LT a length offset) with a rigid tendon.
    #[serde(rename = "mjcf-rigid")]
    MjcfRigid,
    Osim,
    Hfd,
    Default,
}

impl Source {
    pub fn as_str(self) -> &'static str {
        match self {
            Source::Mjcf => "mjcf",
            Source::MjcfRigid => "mjcf-rigid",
            Source::Osim => "osim",
            Source::Hfd => "hfd",
            Source::Default => "default",
        }
    }
}

/// Tendons of this share of the MTU length at optimum or shorter are modelled as rigid.
pub const SHORT_TENDON_FRACTION: f64 = 0.1;

/// Which model supplies optimal fiber and tendon slack lengths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LengthSource {
    /// Rigid-consistent lengths from the MJCF normalisation (default).
    Mjcf,
    /// From the OpenSim model, where it has the muscle.
    Osim,
    /// From the HyFyDy model, where the group map reaches one of its muscles.
    Hfd,
}

/// The parameters of one muscle with their sources.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SourcedParams {
    pub params: MillardParams,
    pub fiso: Source,
    pub lengths: Source,
    pub pennation: Source,
    /// The muscle of the OpenSim or HyFyDy model that was matched, if any.
    pub matched_osim: Option<String>,
    pub matched_hfd: Option<String>,
}

/// MyoSuite muscle names to H2190 muscle names, per side, from the group map.
#[derive(Debug, Clone, Default)]
pub struct MuscleMap {
    exact: HashMap<String, String>,
    /// (MyoSuite name prefix, H2190 muscle), for fascicle groups such as `QL_*`.
    prefixes: Vec<(String, String)>,
}

/// Errors reading the group map.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("{}: {message}", path.display())]
    Format {
        path: std::path::PathBuf,
        message: String,
    },
}

impl MuscleMap {
    /// Reads `h2190_to_myosuite_all` from a map in the layout of `mjcf/muscle_map.json`.
    pub fn read(path: &Path) -> Result<MuscleMap, MapError> {
        let bad = |message: String| MapError::Format {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let json: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| bad(format!("line {}, column {}: {e}", e.line(), e.column())))?;
        let all = json["h2190_to_myosuite_all"]
            .as_object()
            .ok_or_else(|| bad("no object `h2190_to_myosuite_all`".into()))?;
        let mut map = MuscleMap::default();
        for (h2190, targets) in all {
            if h2190.starts_with('_') {
                continue;
            }
            // "add_mag1_r|add_mag2_r|add_mag3_r": the first stands for the group.
            let h = h2190.split('|').next().unwrap_or(h2190).to_owned();
            for t in targets
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|t| t.as_str())
            {
                if t.contains("not in H2190") {
                    continue;
                }
                let t = t.trim_start_matches("(torso)").trim();
                let first = t.split_whitespace().next().unwrap_or("");
                if let Some(prefix) = first.strip_suffix('*') {
                    map.prefixes.push((prefix.to_owned(), h.clone()));
                } else if t.contains("...") {
                    let prefix = first.split_inclusive('_').next().unwrap_or(first);
                    map.prefixes.push((prefix.to_owned(), h.clone()));
                } else if !first.is_empty() {
                    map.exact.insert(first.to_owned(), h.clone());
                }
            }
        }
        Ok(map)
    }

    /// The map committed with the project.
    pub fn builtin() -> Result<MuscleMap, MapError> {
        MuscleMap::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("mjcf/muscle_map.json"))
    }

    /// The H2190 muscle for a MyoSuite muscle (either side).
    pub fn h2190(&self, myosuite: &str) -> Option<String> {
        let (stem, side) = if let Some(s) = myosuite.strip_suffix("_l") {
            (format!("{s}_r"), "_l")
        } else {
            (myosuite.to_owned(), "_r")
        };
        let hit = self.exact.get(&stem).cloned().or_else(|| {
            self.prefixes
                .iter()
                .find(|(p, _)| stem.starts_with(p.as_str()))
                .map(|(_, h)| h.clone())
        })?;
        Some(match hit.strip_suffix("_r") {
            Some(base) => format!("{base}{side}"),
            None => hit,
        })
    }
}

/// The Millard muscles of `model`, in its muscle order: the rigid muscle's own force, optimal
/// fiber and tendon slack lengths (from the MJCF), so an elastic pipeline differs from the
/// rigid one in the tendon only. A model converted from OpenSim (`mjcf from-osim`) has its
/// .osim's muscles in a sidecar (`NAME.muscles.json`): their force, lengths, pennation, other
/// properties and curve parameters are taken as the .osim gives them.
pub fn millard_muscles(model: &Model) -> Result<Vec<Millard>, super::MuscleError> {
    let source = |e: &dyn std::fmt::Display| super::MuscleError::Source(e.to_string());
    let map = MuscleMap::builtin().map_err(|e| source(&e))?;
    let sidecar = crate::mjcf::from_osim::sidecar_path(Path::new(model.label()));
    let (osim, lengths) = if sidecar.is_file() {
        let m = crate::mjcf::from_osim::read_sidecar(&sidecar).map_err(|e| source(&e))?;
        (m, LengthSource::Osim)
    } else {
        (Vec::new(), LengthSource::Mjcf)
    };
    millard_params(model, &osim, &[], &map, lengths)
        .into_iter()
        .map(|r| Millard::new(r.params))
        .collect()
}

/// Millard parameters for every muscle of `model`, from the given sources.
pub fn millard_params(
    model: &Model,
    osim: &[OsimMuscle],
    hfd: &[HfdMuscle],
    map: &MuscleMap,
    lengths: LengthSource,
) -> Vec<SourcedParams> {
    let osim: HashMap<&str, &OsimMuscle> = osim.iter().map(|m| (m.name.as_str(), m)).collect();
    let hfd: HashMap<&str, &HfdMuscle> = hfd.iter().map(|m| (m.name.as_str(), m)).collect();
    let max_pen = max_pennation_angle();
    model
        .index()
        .muscles()
        .into_iter()
        .map(|a| {
            let name = model.index().actuators[a].name.clone();
            let rigid = RigidMuscle::new(model.muscle_params(a).expect("a muscle"));
            let o = osim.get(name.as_str()).copied();
            let h_name = map.h2190(&name);
            let h = h_name.as_deref().and_then(|n| hfd.get(n).copied());
            let (mut lopt, mut lts, mut lsrc) = (
                rigid.optimal_fiber_length(),
                rigid.tendon_slack_length(),
                Source::Mjcf,
            );
            match (lengths, o, h) {
                (LengthSource::Osim, Some(o), _) => {
                    (lopt, lts, lsrc) =
                        (o.optimal_fiber_length, o.tendon_slack_length, Source::Osim)
                }
                (LengthSource::Hfd, _, Some(h)) => {
                    (lopt, lts, lsrc) = (h.optimal_fiber_length, h.tendon_slack_length, Source::Hfd)
                }
                _ => {}
            }
            // MuJoCo's normalised length (l_MTU - LT) / L0 with LT <= 0 has no physical split:
            // keep it, with the tendon rigid. A 10/90 re-split at MuJoCo's optimum (tried
            // first) multiplied the normalised excursion by L0 / lopt and put the psoas slips
            // at 2.3 to 3.3 optimal lengths, with kilonewtons of passive force.
            let offset_only = lsrc == Source::Mjcf && lts <= 0.0;
            if offset_only {
                lsrc = Source::MjcfRigid;
            }
            let (pen, psrc) = match (o, h) {
                (Some(o), _) if o.pennation_angle_at_optimal < max_pen => {
                    (o.pennation_angle_at_optimal, Source::Osim)
                }
                (_, Some(h)) if h.pennation_angle < max_pen => (h.pennation_angle, Source::Hfd),
                _ => (0.0, Source::Default),
            };
            let mut params = MillardParams::new(&name, rigid.max_isometric_force(), lopt, lts, pen);
            // A tendon this short stretches by under 0.5% of the MTU at Fiso: treat it as rigid
            // (OpenSim's ignore_tendon_compliance) rather than integrate a stiff ODE for nothing.
            params.ignore_tendon_compliance =
                offset_only || lts <= SHORT_TENDON_FRACTION * (lts + lopt) * (1.0 + 1e-12);
            let mut fiso = Source::Mjcf;
            if let (LengthSource::Osim, Some(o)) = (lengths, o) {
                // The muscle's own model (a converted .osim): its force and the rest of it.
                params.max_isometric_force = o.max_isometric_force;
                apply_osim_properties(&mut params, o);
                fiso = Source::Osim;
            }
            SourcedParams {
                params,
                fiso,
                lengths: lsrc,
                pennation: psrc,
                matched_osim: o.map(|m| m.name.clone()),
                matched_hfd: h.map(|m| m.name.clone()),
            }
        })
        .collect()
}

/// The .osim's scalar properties and curve parameters that a Millard muscle has, as given
/// (OpenSim's property names; the rest stay at OpenSim's defaults).
pub fn apply_osim_properties(params: &mut MillardParams, o: &OsimMuscle) {
    let props = &o.properties;
    for (key, field) in [
        (
            "max_contraction_velocity",
            &mut params.max_contraction_velocity,
        ),
        ("fiber_damping", &mut params.fiber_damping),
        (
            "activation_time_constant",
            &mut params.activation_time_constant,
        ),
        (
            "deactivation_time_constant",
            &mut params.deactivation_time_constant,
        ),
        ("minimum_activation", &mut params.minimum_activation),
    ] {
        if let Some(&v) = props.get(key) {
            *field = v;
        }
    }
    if let Some(&v) = props.get("ignore_tendon_compliance") {
        params.ignore_tendon_compliance = v != 0.0;
    }
    // OpenSim's curve elements onto ours, property by property (same names).
    let mut curves = serde_json::to_value(params.curves).expect("plain numbers");
    for (element, field) in [
        ("ActiveForceLengthCurve", "active_force_length"),
        ("ForceVelocityCurve", "force_velocity"),
        ("FiberForceLengthCurve", "fiber_force_length"),
        ("TendonForceLengthCurve", "tendon_force_length"),
    ] {
        for (key, v) in o.curves.get(element).into_iter().flatten() {
            if let Some(slot) = curves[field].get_mut(key) {
                *slot = serde_json::json!(v);
            }
        }
    }
    if let Ok(c) = serde_json::from_value(curves) {
        params.curves = c;
    }
}

/// The table as CSV rows (header first).
pub fn table_rows(rows: &[SourcedParams]) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let header = vec![
        "muscle",
        "max_isometric_force",
        "fiso_source",
        "optimal_fiber_length",
        "tendon_slack_length",
        "lengths_source",
        "pennation_angle_at_optimal",
        "pennation_source",
        "tendon",
        "osim_muscle",
        "hfd_muscle",
    ];
    let body = rows
        .iter()
        .map(|r| {
            let p = &r.params;
            vec![
                p.name.clone(),
                crate::io::csv::num(p.max_isometric_force),
                r.fiso.as_str().into(),
                crate::io::csv::num(p.optimal_fiber_length),
                crate::io::csv::num(p.tendon_slack_length),
                r.lengths.as_str().into(),
                crate::io::csv::num(p.pennation_angle_at_optimal),
                r.pennation.as_str().into(),
                if p.ignore_tendon_compliance {
                    "rigid"
                } else {
                    "elastic"
                }
                .into(),
                r.matched_osim.clone().unwrap_or_default(),
                r.matched_hfd.clone().unwrap_or_default(),
            ]
        })
        .collect();
    (header, body)
}

/// `../shared/data/opensim-models/Rajagopal/Rajagopal2016.osim` beside the checkout.
pub fn default_osim() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/opensim-models/Rajagopal/Rajagopal2016.osim")
}

/// `../shared/data/scone/H2190v2k.hfd` beside the checkout.
pub fn default_hfd() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/scone/H2190v2k.hfd")
}
