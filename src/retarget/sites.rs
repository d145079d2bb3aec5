//! Site and marker trajectories given directly as retargeting targets.
//!
//! - A MuscleMimic / LocoMuJoCo trajectory `.npz`: the recorded `site_xpos` and `site_xmat` of
//!   the sites in the match table, positions and orientations, split into clips at
//!   `split_points`.
//! - A `.trc` of markers, placed on the target model by a marker map in OpenSim's MarkerSet
//!   convention (a parent body and a location in its frame, m) or onto existing sites; positions
//!   only, moved from the lab frame (OpenSim: x forward, y up, z right) to MuJoCo's (forward -y,
//!   up z, right -x), as [`super::source`] moves the pelvis. A marker that was not seen in a
//!   frame (NaN) is left out of that frame's fit.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use opensim_convert::Trc;

use super::RetargetError;
use super::fit::{SitePose, Weights};
use crate::mjcf::{Document, EditLog, add_sites};
use crate::sim::Model;

/// Prefix of the sites added for body-placed markers.
pub const MARKER_PREFIX: &str = "marker_";

/// Per-frame site targets for one clip.
#[derive(Debug, Clone)]
pub struct SiteTargets {
    /// The clip, for messages: file and clip number.
    pub label: String,
    pub fps: f64,
    /// Target-model sites and their weights; `frames` columns follow this map's order.
    pub weights: BTreeMap<String, Weights>,
    /// `frames[f][s]`; a NaN position marks a site not seen in that frame.
    pub frames: Vec<Vec<SitePose>>,
}

fn data_err(path: &Path, message: impl std::fmt::Display) -> RetargetError {
    RetargetError::Data(format!("{}: {message}", path.display()))
}

/// The clips of a trajectory `.npz`, targets for the match table's sites.
pub fn npz_clips(
    path: &Path,
    weights: &BTreeMap<String, Weights>,
) -> Result<Vec<SiteTargets>, RetargetError> {
    let a = crate::io::npz::read(path).map_err(|e| RetargetError::Data(e.to_string()))?;
    let get = |key: &str| {
        a.get(key)
            .ok_or_else(|| data_err(path, format!("no `{key}` array (not a trajectory .npz)")))
    };
    let names = get("site_names")?
        .as_strings()
        .ok_or_else(|| data_err(path, "`site_names` is not a string array"))?;
    let numbers = |key: &str| {
        get(key)?
            .to_f64()
            .ok_or_else(|| data_err(path, format!("`{key}` is not numeric")))
    };
    let (xpos, xmat) = (numbers("site_xpos")?, numbers("site_xmat")?);
    let ns = names.len();
    let t = xpos.len() / (3 * ns).max(1);
    if ns == 0 || xpos.len() != 3 * ns * t || xmat.len() != 9 * ns * t {
        return Err(data_err(
            path,
            format!(
                "site_xpos ({} values) and site_xmat ({} values) do not hold {ns} sites per frame",
                xpos.len(),
                xmat.len()
            ),
        ));
    }
    let missing: Vec<&str> = weights
        .keys()
        .filter(|w| !names.contains(w))
        .map(String::as_str)
        .collect();
    if !missing.is_empty() {
        return Err(RetargetError::MissingSites {
            model: path.display().to_string(),
            sites: missing.join(", "),
        });
    }
    let cols: Vec<usize> = weights
        .keys()
        .map(|w| names.iter().position(|n| n == w).expect("checked"))
        .collect();
    let (fps, ranges) = crate::io::npz::trajectory_clips(&a, t).map_err(|m| data_err(path, m))?;
    let mut clips = Vec::new();
    for (c, range) in ranges.into_iter().enumerate() {
        let mut frames = Vec::with_capacity(range.len());
        for f in range {
            let mut row = Vec::with_capacity(cols.len());
            for (&s, name) in cols.iter().zip(weights.keys()) {
                let p = &xpos[3 * (f * ns + s)..3 * (f * ns + s) + 3];
                let m = &xmat[9 * (f * ns + s)..9 * (f * ns + s) + 9];
                if p.iter().chain(m).any(|x| !x.is_finite()) {
                    return Err(data_err(
                        path,
                        format!("frame {f}, site `{name}`: not a finite pose"),
                    ));
                }
                row.push(SitePose {
                    pos: Vector3::from_column_slice(p),
                    rot: Matrix3::from_row_slice(m),
                });
            }
            frames.push(row);
        }
        clips.push(SiteTargets {
            label: format!("{} clip {}", path.display(), c + 1),
            fps,
            weights: weights.clone(),
            frames,
        });
    }
    Ok(clips)
}

/// Where a marker sits on the target.
#[derive(Debug, Clone, PartialEq)]
pub enum Placement {
    /// An existing site of the target model.
    Site(String),
    /// A new site at `pos` (m) in `body`'s frame.
    Body { body: String, pos: [f64; 3] },
}

/// A marker's placement and position weight (per m).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerPlacement {
    pub placement: Placement,
    pub weight: f64,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    /// An .osim whose MarkerSet places the markers (relative to the map file).
    markerset: Option<PathBuf>,
    /// Weight of markers that do not set one.
    #[serde(default = "unit")]
    weight: f64,
    #[serde(default)]
    markers: BTreeMap<String, MapEntry>,
}

fn unit() -> f64 {
    1.0
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MapEntry {
    site: Option<String>,
    body: Option<String>,
    pos: Option<[f64; 3]>,
    weight: Option<f64>,
}

/// Reads a marker map: an OpenSim model (`.osim`: its whole MarkerSet, weight 1 each) or a TOML
/// (`markerset = "model.osim"`, `weight = 1`, and `[markers] NAME = { site = ".." }` or
/// `{ body = "..", pos = [x, y, z] }`, each with an optional `weight`; with a markerset, only the
/// markers listed are used, and an entry may give just a weight).
pub fn read_marker_map(path: &Path) -> Result<BTreeMap<String, MarkerPlacement>, RetargetError> {
    let from_osim = |osim: &Path, weight: f64| -> Result<BTreeMap<_, _>, RetargetError> {
        let markers =
            opensim_convert::read_markers(osim).map_err(|e| RetargetError::Data(e.to_string()))?;
        if markers.is_empty() {
            return Err(data_err(
                osim,
                "its MarkerSet places no marker (a model without markers cannot fit a .trc)",
            ));
        }
        Ok(markers
            .into_iter()
            .map(|m| {
                let p = Placement::Body {
                    body: m.body,
                    pos: m.location,
                };
                (
                    m.name,
                    MarkerPlacement {
                        placement: p,
                        weight,
                    },
                )
            })
            .collect())
    };
    if path.extension().is_some_and(|e| e == "osim") {
        return from_osim(path, 1.0);
    }
    let text = std::fs::read_to_string(path).map_err(|e| data_err(path, e))?;
    let file: MapFile =
        toml::from_str(&text).map_err(|e| data_err(path, e.to_string().replace('\n', " ")))?;
    let set = match &file.markerset {
        Some(m) => from_osim(
            &path.parent().unwrap_or(Path::new(".")).join(m),
            file.weight,
        )?,
        None => BTreeMap::new(),
    };
    let mut out = BTreeMap::new();
    for (name, e) in file.markers {
        let weight = e.weight.unwrap_or(file.weight);
        let placement = match (e.site, e.body, e.pos) {
            (Some(s), None, None) => Placement::Site(s),
            (None, Some(body), Some(pos)) => Placement::Body { body, pos },
            (None, None, None) => match set.get(&name) {
                Some(m) => m.placement.clone(),
                None => {
                    return Err(data_err(
                        path,
                        format!(
                            "marker `{name}`: not in the markerset; give `site` or `body` and `pos`"
                        ),
                    ));
                }
            },
            _ => {
                return Err(data_err(
                    path,
                    format!("marker `{name}`: give either `site`, or `body` and `pos`"),
                ));
            }
        };
        if !(weight.is_finite() && weight > 0.0) {
            return Err(data_err(
                path,
                format!("marker `{name}`: weight {weight} is not positive"),
            ));
        }
        out.insert(name, MarkerPlacement { placement, weight });
    }
    if out.is_empty() {
        return Err(data_err(path, "the map places no markers"));
    }
    Ok(out)
}

/// Marker targets from a `.trc` for `target` (its MJCF `document`): the target with a site
/// added per body-placed marker (named [`MARKER_PREFIX`] + the marker), the targets, and the markers skipped because their body is
/// not on the target (e.g. a torso the model fused away).
pub fn trc_targets(
    trc: &Trc,
    trc_path: &Path,
    map: &BTreeMap<String, MarkerPlacement>,
    mut document: Document,
) -> Result<(Model, SiteTargets, Vec<String>), RetargetError> {
    let absent: Vec<&str> = map
        .keys()
        .filter(|m| trc.marker(m).is_none())
        .map(String::as_str)
        .collect();
    if !absent.is_empty() && absent.len() == map.len() {
        return Err(data_err(
            trc_path,
            format!(
                "none of the mapped markers is in the file ({})",
                absent.join(", ")
            ),
        ));
    }
    let bodies = document.names("body");
    let (mut add, mut weights, mut columns, mut skipped) =
        (vec![], BTreeMap::new(), vec![], vec![]);
    for (name, m) in map {
        let Some(data) = trc.marker(name) else {
            skipped.push(format!("{name} (not in the .trc)"));
            continue;
        };
        let site = match &m.placement {
            Placement::Site(s) => s.clone(),
            Placement::Body { body, pos } => {
                if !bodies.contains(body) {
                    skipped.push(format!("{name} (no body `{body}` on the target)"));
                    continue;
                }
                // Prefixed: marker names (LTH1, ...) can be the model's own path-point sites.
                let site = format!("{MARKER_PREFIX}{name}");
                add.push((site.clone(), body.clone(), *pos));
                site
            }
        };
        if weights.contains_key(&site) {
            return Err(data_err(
                trc_path,
                format!("marker `{name}`: site `{site}` already takes another marker"),
            ));
        }
        weights.insert(
            site.clone(),
            Weights {
                position: m.weight,
                rotation: 0.0,
            },
        );
        columns.push((site, data));
    }
    add_sites(&mut document, &add, &mut EditLog::default())
        .map_err(|e| RetargetError::Data(e.to_string()))?;
    let model = document
        .compile()
        .map_err(|e| RetargetError::Data(e.to_string()))?;
    // Columns in the weights' (sorted) order, as the fitter takes them.
    columns.sort_by(|a, b| a.0.cmp(&b.0));
    let frames = (0..trc.time.len())
        .map(|f| {
            columns
                .iter()
                .map(|(_, d)| {
                    let [x, y, z] = d[f];
                    SitePose {
                        pos: Vector3::new(-z, -x, y),
                        rot: Matrix3::identity(),
                    }
                })
                .collect()
        })
        .collect();
    Ok((
        model,
        SiteTargets {
            label: trc_path.display().to_string(),
            fps: trc.rate,
            weights,
            frames,
        },
        skipped,
    ))
}
