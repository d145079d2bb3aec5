//! Reading an .osim file into an [`OsimModel`], in both formats: OpenSim 4 (`JointSet`,
//! `PhysicalOffsetFrame`s, `socket_*` paths) and OpenSim 3 (joints inside their child body,
//! `location_in_parent`, `orientation_in_parent`). Every element the converter does not
//! carry becomes a named warning; a malformed one is an error with its line.

use std::collections::BTreeMap;
use std::path::Path;

use super::frame::{Transform, Vec3};
use super::function::Function;
use super::model::*;
use super::read_parts::{read_joint, read_muscle};
use crate::osim::{OsimError, parse_file};
use crate::xml::Element;

pub(super) struct Ctx<'a> {
    pub(super) path: &'a Path,
}

impl Ctx<'_> {
    pub(super) fn err(&self, el: &Element, message: impl Into<String>) -> OsimError {
        OsimError::Element {
            path: self.path.to_path_buf(),
            line: el.line,
            message: message.into(),
        }
    }
    pub(super) fn numbers(&self, el: &Element, key: &str) -> Result<Option<Vec<f64>>, OsimError> {
        let Some(c) = el.child(key) else {
            return Ok(None);
        };
        c.text
            .split_whitespace()
            .map(|t| {
                t.parse::<f64>().map_err(|_| {
                    self.err(
                        c,
                        format!("<{key}> of `{}`: `{t}` is not a number", name(el)),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }
    pub(super) fn vec3(&self, el: &Element, key: &str) -> Result<Option<Vec3>, OsimError> {
        match self.numbers(el, key)? {
            None => Ok(None),
            Some(v) => v.try_into().map(Some).map_err(|v: Vec<f64>| {
                self.err(
                    el.child(key).unwrap_or(el),
                    format!("<{key}> of `{}` has {} numbers, not 3", name(el), v.len()),
                )
            }),
        }
    }
    pub(super) fn scalar(&self, el: &Element, key: &str) -> Result<Option<f64>, OsimError> {
        Ok(self.numbers(el, key)?.and_then(|v| v.first().copied()))
    }
    pub(super) fn function(&self, el: &Element) -> Result<Function, OsimError> {
        Function::parse(el).map_err(|m| self.err(el, m))
    }
    pub(super) fn flag(el: &Element, key: &str) -> bool {
        el.child(key).is_some_and(|c| c.text.trim() == "true")
    }
}

pub(super) fn name(el: &Element) -> &str {
    el.attr("name").unwrap_or(&el.name)
}

/// The last component of an OpenSim 4 socket path (`/bodyset/femur_r` -> `femur_r`).
pub(super) fn leaf(path: &str) -> String {
    path.trim().rsplit('/').next().unwrap_or("").to_owned()
}

pub(super) fn text<'a>(el: &'a Element, key: &str) -> Option<&'a str> {
    el.child(key)
        .map(|c| c.text.trim())
        .filter(|t| !t.is_empty())
}

/// Elements of `set` (its `<objects>`), skipping `<defaults>` templates.
fn objects<'a>(root: &'a Element, set: &str) -> Vec<&'a Element> {
    let mut found = Vec::new();
    root.find_all(&|e| e.name == set, &|e| e.name == "defaults", &mut found);
    found
        .into_iter()
        .flat_map(|s| {
            s.child("objects")
                .map(|o| o.children.iter())
                .into_iter()
                .flatten()
        })
        .collect()
}

/// Reads an .osim file (OpenSim 3 or 4 format).
pub fn read_model(path: impl AsRef<Path>) -> Result<OsimModel, OsimError> {
    let path = path.as_ref();
    let doc = parse_file(path)?;
    let ctx = Ctx { path };
    let version = doc
        .attr("Version")
        .and_then(|v| v.parse().ok())
        .unwrap_or(40000);
    let model = doc
        .child("Model")
        .ok_or_else(|| ctx.err(&doc, "no <Model> element"))?;
    let mut warnings = Vec::new();
    let gravity = ctx.vec3(model, "gravity")?.unwrap_or([0.0, -9.80665, 0.0]);

    let mut bodies = Vec::new();
    let mut joints = Vec::new();
    let ground_name = model
        .child("Ground")
        .map(|g| name(g).to_owned())
        .unwrap_or_else(|| "ground".to_owned());
    if let Some(g) = model.child("Ground") {
        let mut b = read_body(&ctx, g, &ground_name, &mut warnings)?;
        b.mass = 0.0;
        bodies.push(b);
    }
    for el in objects(model, "BodySet") {
        let b = read_body(&ctx, el, &ground_name, &mut warnings)?;
        if b.name == ground_name {
            bodies.insert(0, b);
            continue;
        }
        // OpenSim 3: the joint to the parent sits inside the child body.
        if let Some(j) = el.child("Joint").and_then(|j| j.children.first()) {
            joints.push(read_joint(&ctx, j, Some(&b.name), &mut warnings)?);
        }
        bodies.push(b);
    }
    if bodies.first().is_none_or(|b| b.name != ground_name) {
        bodies.insert(
            0,
            Body {
                name: ground_name.clone(),
                mass: 0.0,
                com: [0.0; 3],
                inertia: [0.0; 6],
                wraps: Vec::new(),
                line: model.line,
            },
        );
    }
    for el in objects(model, "JointSet") {
        joints.push(read_joint(&ctx, el, None, &mut warnings)?);
    }

    let mut couplers = Vec::new();
    for el in objects(model, "ConstraintSet") {
        if el.name != "CoordinateCouplerConstraint" {
            warnings.push(format!(
                "constraint `{}` ({}, line {}) is not converted",
                name(el),
                el.name,
                el.line
            ));
            continue;
        }
        if text(el, "isEnforced") == Some("false") || text(el, "isDisabled") == Some("true") {
            continue;
        }
        let f = el
            .child("coupled_coordinates_function")
            .and_then(|w| w.children.first())
            .ok_or_else(|| ctx.err(el, "coupler has no <coupled_coordinates_function>"))?;
        let independent: Vec<&str> = text(el, "independent_coordinate_names")
            .unwrap_or("")
            .split_whitespace()
            .collect();
        if independent.len() != 1 {
            return Err(ctx.err(
                el,
                format!(
                    "coupler `{}` has {} independent coordinates; only one converts to a MuJoCo joint equality",
                    name(el),
                    independent.len()
                ),
            ));
        }
        let mut function = ctx.function(f)?;
        if let Some(s) = ctx.scalar(el, "scale_factor")?.filter(|&s| s != 1.0) {
            function = Function::Multiplier(Box::new(function), s);
        }
        couplers.push(Coupler {
            name: name(el).to_owned(),
            dependent: text(el, "dependent_coordinate_name")
                .ok_or_else(|| ctx.err(el, "coupler has no <dependent_coordinate_name>"))?
                .to_owned(),
            independent: independent[0].to_owned(),
            function,
            line: el.line,
        });
    }

    let mut muscles = Vec::new();
    let mut skipped: BTreeMap<String, usize> = BTreeMap::new();
    for el in objects(model, "ForceSet") {
        if el.name.ends_with("Muscle") {
            muscles.push(read_muscle(&ctx, el)?);
        } else {
            *skipped.entry(el.name.clone()).or_default() += 1;
        }
    }
    for (kind, n) in skipped {
        let what = match kind.as_str() {
            "HuntCrossleyForce" | "SmoothSphereHalfSpaceForce" => {
                "MuJoCo's contact model replaces it (the contact geometry is converted)"
            }
            _ => "not converted",
        };
        warnings.push(format!("{n} force(s) of type {kind}: {what}"));
    }

    let mut contacts = Vec::new();
    for el in objects(model, "ContactGeometrySet") {
        let shape = match el.name.as_str() {
            "ContactSphere" => ContactShape::Sphere {
                radius: ctx
                    .scalar(el, "radius")?
                    .ok_or_else(|| ctx.err(el, "ContactSphere has no <radius>"))?,
            },
            "ContactHalfSpace" => ContactShape::HalfSpace,
            other => {
                warnings.push(format!(
                    "contact geometry `{}` ({other}, line {}) is not converted",
                    name(el),
                    el.line
                ));
                continue;
            }
        };
        let body = text(el, "socket_frame")
            .or(text(el, "body_name"))
            .map(leaf)
            .ok_or_else(|| ctx.err(el, "contact geometry has no body"))?;
        contacts.push(ContactGeometry {
            name: name(el).to_owned(),
            body,
            shape,
            frame: Transform::from_opensim(
                ctx.vec3(el, "location")?.unwrap_or_default(),
                ctx.vec3(el, "orientation")?.unwrap_or_default(),
            ),
            line: el.line,
        });
    }

    // Elements with no MuJoCo counterpart here, counted so none goes unmentioned.
    for set in ["ControllerSet", "ProbeSet", "ComponentSet"] {
        let n = objects(model, set).len();
        if n > 0 {
            warnings.push(format!("{n} element(s) of the {set} are not converted"));
        }
    }
    let mut meshes = Vec::new();
    model.find_all(
        &|e| e.name == "Mesh" || e.name == "DisplayGeometry",
        &|e| e.name == "defaults",
        &mut meshes,
    );
    if !meshes.is_empty() {
        warnings.push(format!(
            "{} mesh geometries (visual only) are not converted",
            meshes.len()
        ));
    }
    let markers = crate::markers::read_markers(path)?
        .into_iter()
        .map(|m| Marker {
            name: m.name,
            body: m.body,
            location: m.location,
        })
        .collect();

    Ok(OsimModel {
        name: name(model).to_owned(),
        path: path.to_path_buf(),
        version,
        gravity,
        bodies,
        joints,
        couplers,
        muscles,
        contacts,
        markers,
        warnings,
    })
}

fn read_body(
    ctx: &Ctx,
    el: &Element,
    ground: &str,
    warnings: &mut Vec<String>,
) -> Result<Body, OsimError> {
    let body_name = name(el).to_owned();
    let inertia = match ctx.numbers(el, "inertia")? {
        Some(v) if v.len() == 6 => [v[0], v[1], v[2], v[3], v[4], v[5]],
        Some(v) if v.len() == 3 => [v[0], v[1], v[2], 0.0, 0.0, 0.0],
        Some(v) => {
            return Err(ctx.err(
                el,
                format!("body `{body_name}`: <inertia> has {} numbers", v.len()),
            ));
        }
        None => {
            let mut i = [0.0; 6];
            for (k, key) in [
                "inertia_xx",
                "inertia_yy",
                "inertia_zz",
                "inertia_xy",
                "inertia_xz",
                "inertia_yz",
            ]
            .iter()
            .enumerate()
            {
                i[k] = ctx.scalar(el, key)?.unwrap_or(0.0);
            }
            i
        }
    };
    let mut wraps = Vec::new();
    if let Some(set) = el.child("WrapObjectSet").and_then(|s| s.child("objects")) {
        for w in &set.children {
            let r = |key| ctx.scalar(w, key);
            let shape = match w.name.as_str() {
                "WrapCylinder" => WrapShape::Cylinder {
                    radius: r("radius")?.unwrap_or(0.0),
                    length: r("length")?.unwrap_or(1.0),
                },
                "WrapSphere" => WrapShape::Sphere {
                    radius: r("radius")?.unwrap_or(0.0),
                },
                "WrapEllipsoid" => WrapShape::Ellipsoid {
                    dimensions: ctx.vec3(w, "dimensions")?.unwrap_or([0.0; 3]),
                },
                "WrapTorus" => WrapShape::Torus {
                    inner: r("inner_radius")?.unwrap_or(0.0),
                    outer: r("outer_radius")?.unwrap_or(0.0),
                },
                other => {
                    warnings.push(format!(
                        "wrap object `{}` ({other}, line {}) is not converted",
                        name(w),
                        w.line
                    ));
                    continue;
                }
            };
            wraps.push(WrapObject {
                name: name(w).to_owned(),
                body: if body_name == ground {
                    ground.to_owned()
                } else {
                    body_name.clone()
                },
                shape,
                frame: Transform::from_opensim(
                    ctx.vec3(w, "translation")?.unwrap_or_default(),
                    ctx.vec3(w, "xyz_body_rotation")?.unwrap_or_default(),
                ),
                quadrant: text(w, "quadrant").unwrap_or("all").to_owned(),
                active: text(w, "active") != Some("false"),
                line: w.line,
            });
        }
    }
    Ok(Body {
        mass: ctx.scalar(el, "mass")?.unwrap_or(0.0),
        com: ctx.vec3(el, "mass_center")?.unwrap_or_default(),
        inertia,
        wraps,
        line: el.line,
        name: body_name,
    })
}
