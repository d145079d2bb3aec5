//! OpenSim `ExternalLoads` files (the `.xml` that InverseDynamicsTool, AnalyzeTool and CMC take)
//! and their data, as OpenSim's `ExternalLoads` and `ExternalForce` read them.
//!
//! Each `ExternalForce` names the body it is `applied_to_body`, the frames its force and point
//! are expressed in (`force_expressed_in_body`, `point_expressed_in_body`; `ground` by default),
//! and three identifiers: the data columns whose labels start with `force_identifier`,
//! `point_identifier` and `torque_identifier` (`ground_force_v` -> `ground_force_vx`, `_vy`,
//! `_vz`). An empty point identifier applies the force at the body's origin; an empty force or
//! torque identifier applies none. The data file is the XML's `<datafile>` (relative to the XML)
//! unless the caller gives another.
//!
//! Values between samples are interpolated linearly (OpenSim fits a cubic GCV spline, which
//! passes through the samples as closely as the data allow; at the samples the two agree). A
//! sample whose force is zero, or whose point or torque is not a number (force plates leave the
//! centre of pressure at NaN or 0 when nothing stands on them), applies nothing.

use std::path::{Path, PathBuf};

use crate::storage::{Storage, StorageError};
use crate::xml::{self, Element};

/// Errors reading or binding external loads; each names the file and the force or column.
#[derive(Debug, thiserror::Error)]
pub enum LoadsError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Xml(#[from] xml::XmlError),
    #[error(transparent)]
    Storage(#[from] StorageError),
    #[error("{}:{line}: {message}", path.display())]
    Bad {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A problem of the data file as a whole (its rows, its time span).
    #[error("{}: {message}", path.display())]
    Data { path: PathBuf, message: String },
}

/// One `ExternalForce` as written in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalForce {
    pub name: String,
    pub applied_to_body: String,
    pub force_expressed_in_body: String,
    pub point_expressed_in_body: String,
    pub force_identifier: String,
    pub point_identifier: String,
    pub torque_identifier: String,
    /// Line of the element, for messages.
    pub line: usize,
}

/// An `ExternalLoads` file.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalLoads {
    pub path: PathBuf,
    pub name: String,
    /// The enabled forces, in file order.
    pub forces: Vec<ExternalForce>,
    /// `<datafile>`, resolved against the XML's folder.
    pub datafile: Option<PathBuf>,
}

fn text(el: &Element, tag: &str) -> String {
    el.child(tag)
        .map(|c| c.text.trim().to_owned())
        .unwrap_or_default()
}

/// `/bodyset/calcn_r` and `calcn_r` both name the body `calcn_r`.
fn body_name(path: &str) -> String {
    path.trim().rsplit('/').next().unwrap_or("").to_owned()
}

impl ExternalLoads {
    /// Reads an ExternalLoads `.xml` (OpenSim 3 and 4 formats).
    pub fn read(path: impl AsRef<Path>) -> Result<ExternalLoads, LoadsError> {
        let path = path.as_ref();
        let source = std::fs::read_to_string(path).map_err(|source| LoadsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let root = xml::parse(&source, path)?;
        let bad = |line: usize, message: String| LoadsError::Bad {
            path: path.to_path_buf(),
            line,
            message,
        };
        let loads = if root.name == "ExternalLoads" {
            &root
        } else {
            root.child("ExternalLoads").ok_or_else(|| {
                bad(
                    root.line,
                    format!("<{}> holds no <ExternalLoads>", root.name),
                )
            })?
        };
        let mut found = Vec::new();
        loads.find_all(
            &|e| e.name == "ExternalForce",
            &|e| e.name == "defaults",
            &mut found,
        );
        let mut forces = Vec::new();
        for el in found {
            let disabled = text(el, "isDisabled") == "true" || text(el, "appliesForce") == "false";
            if disabled {
                continue;
            }
            let name = el.attr("name").unwrap_or_default().to_owned();
            let frame = |tag: &str| {
                let b = body_name(&text(el, tag));
                if b.is_empty() { "ground".into() } else { b }
            };
            let force = ExternalForce {
                applied_to_body: body_name(&text(el, "applied_to_body")),
                force_expressed_in_body: frame("force_expressed_in_body"),
                point_expressed_in_body: frame("point_expressed_in_body"),
                force_identifier: text(el, "force_identifier"),
                point_identifier: text(el, "point_identifier"),
                torque_identifier: text(el, "torque_identifier"),
                line: el.line,
                name,
            };
            if force.applied_to_body.is_empty() {
                return Err(bad(
                    el.line,
                    format!("ExternalForce `{}` has no <applied_to_body>", force.name),
                ));
            }
            if force.force_identifier.is_empty() && force.torque_identifier.is_empty() {
                return Err(bad(
                    el.line,
                    format!(
                        "ExternalForce `{}` applies neither a force nor a torque (no force or \
                         torque identifier)",
                        force.name
                    ),
                ));
            }
            forces.push(force);
        }
        if forces.is_empty() {
            return Err(bad(loads.line, "no enabled <ExternalForce>".into()));
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        let datafile = Some(text(loads, "datafile"))
            .filter(|d| !d.is_empty() && d != "Unassigned")
            .map(|d| dir.join(d));
        Ok(ExternalLoads {
            path: path.to_path_buf(),
            name: loads.attr("name").unwrap_or_default().to_owned(),
            forces,
            datafile,
        })
    }

    /// Binds every force to its columns in `data` (read from `data_path`): each identifier
    /// given must match exactly three columns.
    pub fn bind(&self, data: &Storage, data_path: &Path) -> Result<BoundLoads, LoadsError> {
        let bad = |message: String| LoadsError::Data {
            path: data_path.to_path_buf(),
            message,
        };
        if data.len() < 2 {
            return Err(bad(format!(
                "{} rows of loads; at least 2 are needed",
                data.len()
            )));
        }
        let mut bound = Vec::new();
        for f in &self.forces {
            let columns = |id: &str, what: &str| -> Result<Option<[usize; 3]>, LoadsError> {
                if id.is_empty() {
                    return Ok(None);
                }
                let c = identifier_columns(&data.labels, id).ok_or_else(|| LoadsError::Bad {
                    path: self.path.clone(),
                    line: f.line,
                    message: format!(
                        "ExternalForce `{}`: its {what} identifier `{id}` matches no three \
                         columns `{id}x`, `{id}y`, `{id}z` in {}",
                        f.name,
                        data_path.display()
                    ),
                })?;
                Ok(Some(c))
            };
            bound.push(BoundForce {
                force: f.clone(),
                force_columns: columns(&f.force_identifier, "force")?,
                point_columns: columns(&f.point_identifier, "point")?,
                torque_columns: columns(&f.torque_identifier, "torque")?,
            });
        }
        Ok(BoundLoads {
            xml: self.path.clone(),
            source: data_path.to_path_buf(),
            time: data.time.clone(),
            columns: data.columns.clone(),
            forces: bound,
        })
    }
}

/// The three columns whose labels start with `id`, ordered x, y, z by their last letter (in
/// file order when the letters are not x, y, z).
fn identifier_columns(labels: &[String], id: &str) -> Option<[usize; 3]> {
    let found: Vec<usize> = labels
        .iter()
        .enumerate()
        .filter(|(_, l)| l.starts_with(id))
        .map(|(i, _)| i)
        .collect();
    if found.len() != 3 {
        return None;
    }
    let axis = |i: usize| {
        labels[i]
            .chars()
            .last()
            .map(|c| c.to_ascii_lowercase())
            .and_then(|c| "xyz".find(c))
    };
    let mut out = [found[0], found[1], found[2]];
    if let (Some(a), Some(b), Some(c)) = (axis(found[0]), axis(found[1]), axis(found[2]))
        && a != b
        && b != c
        && a != c
    {
        for &i in &found {
            out[axis(i).expect("checked")] = i;
        }
    }
    Some(out)
}

/// A force with its data columns.
#[derive(Debug, Clone)]
pub struct BoundForce {
    pub force: ExternalForce,
    force_columns: Option<[usize; 3]>,
    point_columns: Option<[usize; 3]>,
    torque_columns: Option<[usize; 3]>,
}

/// What one force applies at one instant, in the frames the file names.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// Force (N) in `force_expressed_in_body`'s frame.
    pub force: [f64; 3],
    /// Point (m) in `point_expressed_in_body`'s frame; None: the body's origin.
    pub point: Option<[f64; 3]>,
    /// Torque (N m) in `force_expressed_in_body`'s frame.
    pub torque: [f64; 3],
}

/// External loads bound to their data.
#[derive(Debug, Clone)]
pub struct BoundLoads {
    /// The ExternalLoads file and the data file, for messages.
    pub xml: PathBuf,
    pub source: PathBuf,
    pub time: Vec<f64>,
    columns: Vec<Vec<f64>>,
    pub forces: Vec<BoundForce>,
}

impl BoundLoads {
    /// First and last time of the data.
    pub fn span(&self) -> (f64, f64) {
        (self.time[0], self.time[self.time.len() - 1])
    }

    /// Column `c` at time `t`, linearly interpolated (NaN propagates from either neighbour).
    fn value(&self, c: usize, t: f64) -> f64 {
        let time = &self.time;
        let k = time.partition_point(|&s| s <= t).clamp(1, time.len() - 1);
        let (t0, t1) = (time[k - 1], time[k]);
        let (y0, y1) = (self.columns[c][k - 1], self.columns[c][k]);
        if t <= t0 {
            return y0;
        }
        if t >= t1 {
            return y1;
        }
        y0 + (y1 - y0) * (t - t0) / (t1 - t0)
    }

    fn vec3(&self, cols: Option<[usize; 3]>, t: f64) -> Option<[f64; 3]> {
        cols.map(|c| c.map(|i| self.value(i, t)))
    }

    /// Every force at time `t` (which must lie within [`BoundLoads::span`]). A force of zero,
    /// or a point or torque that is not a number, applies nothing; a force that is not a number
    /// is an error naming the force and time.
    pub fn at(&self, t: f64) -> Result<Vec<Applied>, LoadsError> {
        let (t0, t1) = self.span();
        let bad = |message: String| LoadsError::Data {
            path: self.source.clone(),
            message,
        };
        if !(t0 - 1e-9..=t1 + 1e-9).contains(&t) {
            return Err(bad(format!(
                "no loads at t = {t} s: the data cover {t0} to {t1} s"
            )));
        }
        self.forces
            .iter()
            .map(|f| {
                let force = self.vec3(f.force_columns, t).unwrap_or([0.0; 3]);
                if force.iter().any(|x| !x.is_finite()) {
                    return Err(bad(format!(
                        "ExternalForce `{}`: its force is not a number at t = {t} s",
                        f.force.name
                    )));
                }
                let point = self.vec3(f.point_columns, t);
                let torque = self.vec3(f.torque_columns, t).unwrap_or([0.0; 3]);
                let nothing = force == [0.0; 3] && f.force_columns.is_some()
                    || point.is_some_and(|p| p.iter().any(|x| !x.is_finite()))
                    || torque.iter().any(|x| !x.is_finite());
                Ok(if nothing {
                    Applied {
                        force: [0.0; 3],
                        point,
                        torque: [0.0; 3],
                    }
                    .without_nan()
                } else {
                    Applied {
                        force,
                        point,
                        torque,
                    }
                })
            })
            .collect()
    }
}

impl Applied {
    fn without_nan(mut self) -> Applied {
        if self.point.is_some_and(|p| p.iter().any(|x| !x.is_finite())) {
            self.point = Some([0.0; 3]);
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
  <ExternalLoads name="grf">
    <objects>
      <ExternalForce name="right">
        <applied_to_body>calcn_r</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>ground_force_v</force_identifier>
        <point_identifier>ground_force_p</point_identifier>
        <torque_identifier>ground_torque_</torque_identifier>
      </ExternalForce>
      <ExternalForce name="off">
        <isDisabled>true</isDisabled>
        <applied_to_body>calcn_l</applied_to_body>
        <force_identifier>x</force_identifier>
      </ExternalForce>
    </objects>
    <datafile>walk_grf.mot</datafile>
  </ExternalLoads>
</OpenSimDocument>
"#;

    const DATA: &str = "grf\nversion=1\nnRows=3\nnColumns=10\nendheader\n\
time\tground_force_vz\tground_force_vx\tground_force_vy\tground_force_px\tground_force_py\tground_force_pz\tground_torque_x\tground_torque_y\tground_torque_z\n\
0\t0\t0\t0\tNaN\tNaN\tNaN\t0\t0\t0\n\
0.1\t1\t2\t700\t0.5\t0\t0.1\t0\t3\t0\n\
0.2\t3\t4\t800\t0.7\t0\t0.1\t0\t5\t0\n";

    fn loads() -> (tempfile::TempDir, ExternalLoads) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("grf.xml");
        std::fs::write(&p, XML).unwrap();
        let l = ExternalLoads::read(&p).unwrap();
        (dir, l)
    }

    #[test]
    fn reads_the_enabled_forces_and_resolves_the_data_file() {
        let (dir, l) = loads();
        assert_eq!(l.forces.len(), 1, "the disabled force is left out");
        let f = &l.forces[0];
        assert_eq!(f.applied_to_body, "calcn_r");
        assert_eq!(f.point_identifier, "ground_force_p");
        assert_eq!(l.datafile, Some(dir.path().join("walk_grf.mot")));
    }

    #[test]
    fn columns_follow_the_axis_letters_and_nan_points_apply_nothing() {
        let (_dir, l) = loads();
        let data = Storage::parse(DATA, Path::new("walk_grf.mot")).unwrap();
        let b = l.bind(&data, Path::new("walk_grf.mot")).unwrap();
        // Halfway between the two loaded rows: the linear interpolation by hand.
        let a = b.at(0.15).unwrap()[0];
        let close = |x: [f64; 3], y: [f64; 3]| x.iter().zip(y).all(|(a, b)| (a - b).abs() < 1e-12);
        assert!(close(a.force, [3.0, 750.0, 2.0]), "{a:?}");
        assert!(close(a.point.unwrap(), [0.6, 0.0, 0.1]), "{a:?}");
        assert!(close(a.torque, [0.0, 4.0, 0.0]), "{a:?}");
        // At t = 0 nothing stands on the plate and the centre of pressure is NaN.
        let a = b.at(0.0).unwrap()[0];
        assert_eq!(a.force, [0.0; 3]);
        assert_eq!(a.torque, [0.0; 3]);
        assert!(b.at(0.3).is_err(), "outside the data");
    }

    #[test]
    fn a_missing_identifier_names_the_force_and_the_columns() {
        let (_dir, mut l) = loads();
        l.forces[0].torque_identifier = "moment_".into();
        let data = Storage::parse(DATA, Path::new("walk_grf.mot")).unwrap();
        let e = l
            .bind(&data, Path::new("walk_grf.mot"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("walk_grf.mot") && e.contains("`right`") && e.contains("moment_x"),
            "{e}"
        );
    }
}
