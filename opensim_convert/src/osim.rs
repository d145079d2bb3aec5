//! Muscles of an OpenSim model (`.osim`, OpenSim 3 and 4 formats): the properties the
//! `elastic` pipeline needs, with the curve parameters a muscle sets explicitly.
//!
//! Muscles are the elements of the model's `ForceSet` whose type ends in `Muscle`
//! (`Millard2012EquilibriumMuscle`, `Thelen2003Muscle`, `DeGrooteFregly2016Muscle`, ...); the
//! templates inside `<defaults>` are not muscles.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::xml::{self, Element, XmlError};

/// One muscle's properties as written in the file (SI units, radians).
#[derive(Debug, Clone, PartialEq)]
pub struct OsimMuscle {
    pub name: String,
    /// The element type, e.g. `Millard2012EquilibriumMuscle`.
    pub kind: String,
    pub max_isometric_force: f64,
    pub optimal_fiber_length: f64,
    pub tendon_slack_length: f64,
    pub pennation_angle_at_optimal: f64,
    /// Other scalar properties that are set (fiber_damping, max_contraction_velocity,
    /// activation_time_constant, minimum_activation, ...).
    pub properties: BTreeMap<String, f64>,
    /// Curve parameters that are set, per curve element (e.g. `ActiveForceLengthCurve` ->
    /// `min_norm_active_fiber_length` -> 0.25).
    pub curves: BTreeMap<String, BTreeMap<String, f64>>,
    /// Line of the muscle's element.
    pub line: usize,
}

/// Errors reading muscles from an .osim file.
#[derive(Debug, thiserror::Error)]
pub enum OsimError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Xml(#[from] XmlError),
    #[error("{}:{line}: muscle `{muscle}`: {message}", path.display())]
    Muscle {
        path: PathBuf,
        line: usize,
        muscle: String,
        message: String,
    },
    #[error("{}:{line}: marker `{marker}`: {message}", path.display())]
    Marker {
        path: PathBuf,
        line: usize,
        marker: String,
        message: String,
    },
    /// An element the converter cannot read, with its line.
    #[error("{}:{line}: {message}", path.display())]
    Element {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{}: no <ForceSet> with muscles", path.display())]
    NoMuscles { path: PathBuf },
}

fn number(el: &Element) -> Option<f64> {
    let t = el.text.trim();
    if t.is_empty() || t.contains(char::is_whitespace) {
        None
    } else {
        t.parse().ok()
    }
}

/// Reads and parses an .osim file.
pub(crate) fn parse_file(path: &Path) -> Result<Element, OsimError> {
    let text = std::fs::read_to_string(path).map_err(|source| OsimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(xml::parse(&text, path)?)
}

/// Reads the muscles of an .osim file.
pub fn read_muscles(path: impl AsRef<Path>) -> Result<Vec<OsimMuscle>, OsimError> {
    let path = path.as_ref();
    let root = parse_file(path)?;
    let mut found = Vec::new();
    root.find_all(
        &|e| e.name.ends_with("Muscle") && e.attr("name").is_some(),
        &|e| e.name == "defaults",
        &mut found,
    );
    if found.is_empty() {
        return Err(OsimError::NoMuscles {
            path: path.to_path_buf(),
        });
    }
    found.into_iter().map(|el| muscle(el, path)).collect()
}

pub(crate) fn muscle(el: &Element, path: &Path) -> Result<OsimMuscle, OsimError> {
    let name = el.attr("name").unwrap_or_default().to_owned();
    let bad = |message: String| OsimError::Muscle {
        path: path.to_path_buf(),
        line: el.line,
        muscle: name.clone(),
        message,
    };
    let mut properties = BTreeMap::new();
    let mut curves = BTreeMap::new();
    for c in &el.children {
        if c.name.ends_with("Curve") {
            let params: BTreeMap<String, f64> = c
                .children
                .iter()
                .filter_map(|p| number(p).map(|v| (p.name.clone(), v)))
                .collect();
            curves.insert(c.name.clone(), params);
        } else if let Some(v) = number(c) {
            properties.insert(c.name.clone(), v);
        }
    }
    if let Some((key, v)) = properties.iter().find(|(_, v)| !v.is_finite()) {
        return Err(bad(format!("<{key}> {v} is not a finite number")));
    }
    // The muscle's size is physical: positive forces and lengths, a pennation below 90 deg.
    let mut positive = |key: &str| {
        let v = properties
            .remove(key)
            .ok_or_else(|| bad(format!("no numeric <{key}>")))?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(bad(format!("<{key}> {v} must be positive")))
        }
    };
    let max_isometric_force = positive("max_isometric_force")?;
    let optimal_fiber_length = positive("optimal_fiber_length")?;
    let tendon_slack_length = positive("tendon_slack_length")?;
    let pennation_angle_at_optimal = properties
        .remove("pennation_angle_at_optimal")
        .unwrap_or(0.0);
    if !(0.0..std::f64::consts::FRAC_PI_2).contains(&pennation_angle_at_optimal) {
        return Err(bad(format!(
            "<pennation_angle_at_optimal> {pennation_angle_at_optimal} rad must lie in [0, pi/2)"
        )));
    }
    Ok(OsimMuscle {
        kind: el.name.clone(),
        max_isometric_force,
        optimal_fiber_length,
        tendon_slack_length,
        pennation_angle_at_optimal,
        properties,
        curves,
        line: el.line,
        name,
    })
}
