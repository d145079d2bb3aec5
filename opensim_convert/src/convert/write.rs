//! MJCF text from an [`OsimModel`], with a record of everything that was approximated.
//!
//! - bodies keep their OpenSim frames (inertia, path points and wraps unchanged); the world is
//!   turned Y-up to Z-up at the ground;
//! - every spatial-transform axis becomes a hinge or slide ([`super::kinematics`]); an axis that
//!   is not its coordinate's own joint, a coupler, a locked coordinate and a moving path point's
//!   component become joint equalities fitted to the OpenSim function (MuJoCo's `polycoef`
//!   takes degree 4 at most; where a quartic misses, degree 8 through helper joints, see
//!   [`super::polyfit`]), with the fit's largest error reported;
//! - muscle paths become spatial tendons through sites; a conditional point between two others
//!   becomes a one-sided via point (MuJoCo paths cannot switch, see `wraps`),
//!   one at an end of the path is kept when active at the default pose; a moving point rides on
//!   a massless-in-effect body with coupled slides;
//! - wrap cylinders and spheres become wrapping geoms (MuJoCo cylinders are infinite), placed
//!   on the path segment that passes closest to them at the default pose and on the free
//!   segments of their range (OpenSim's quadrant enforced per muscle where a port of its rule
//!   says a side site helps, see `sides`); two wraps that share a segment get a moving point
//!   between them (`between`); ellipsoids become spheres, tori are dropped, each noted.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

pub use super::conversion::{Conversion, Fit, Options};
use super::emit::{BodyExtras, Emit, TINY_MASS, default_feet, num, nums, pose_attrs, y_up_to_z_up};
use super::equalities::{Equalities, composite_budget};
use super::frame::{self, Transform, Vec3};
use super::function::Function;
use super::kinematics::{self, Drive};
use super::model::{ContactShape, Coordinate, OsimModel, PointKind};
use super::polyfit::{PolyFit, composite_above};
use super::sides::Sides;
use super::{between, vias, wraps};
use crate::osim::OsimError;

/// Converts a model to MJCF.
pub fn convert(model: &OsimModel) -> Result<Conversion, OsimError> {
    convert_with(model, &Options::default())
}

/// Converts a model to MJCF with `options`.
pub fn convert_with(model: &OsimModel, options: &Options) -> Result<Conversion, OsimError> {
    let err = |line: usize, message: String| OsimError::Element {
        path: model.path.clone(),
        line,
        message,
    };
    let mut notes = model.warnings.clone();
    let mut fits = Vec::new();
    let mj = kinematics::all_mj_joints(model);

    // Coordinates and their own joints.
    let coords: BTreeMap<&str, &Coordinate> = model
        .joints
        .iter()
        .flat_map(|j| j.coordinates.iter().map(|c| (c.name.as_str(), c)))
        .collect();
    let mut primaries: BTreeSet<&str> = mj
        .iter()
        .flatten()
        .filter_map(|m| match &m.drive {
            Drive::Primary(c) => Some(c.as_str()),
            _ => None,
        })
        .collect();
    // Coordinates that drive only non-identity axes get a joint of their own on a
    // massless-in-effect body, so the axes can follow them through equalities.
    let mut virtual_coords: Vec<(String, &Coordinate)> = Vec::new();
    for j in &model.joints {
        for c in &j.coordinates {
            let used = j
                .axes
                .iter()
                .any(|a| a.coordinate.as_deref() == Some(&c.name));
            if !used {
                notes.push(format!(
                    "coordinate `{}` drives no axis of `{}`; dropped",
                    c.name, j.name
                ));
            } else if !primaries.contains(c.name.as_str()) {
                virtual_coords.push((j.parent.clone(), c));
            }
        }
    }
    for (_, c) in &virtual_coords {
        primaries.insert(c.name.as_str());
        notes.push(format!(
            "coordinate `{}` drives no axis directly (only through functions); it is a hinge of its own on a {TINY_MASS} kg body",
            c.name
        ));
    }
    // A coupled coordinate moves over its coupler's image of the independent range (its own
    // range in the file is often a placeholder).
    let own_range = |c: &str| coords.get(c).map(|c| c.range).unwrap_or([-1.0, 1.0]);
    let range_of = |c: &str| match model.couplers.iter().find(|k| k.dependent == c) {
        Some(k) => {
            let [lo, hi] = own_range(&k.independent);
            let values = (0..=200).map(|i| k.function.value(lo + (hi - lo) * i as f64 / 200.0));
            let (a, b) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            [a, b]
        }
        None => own_range(c),
    };
    let q0 = kinematics::default_coordinates(model);
    let mut equalities = Equalities::default();
    // A coupler's dependent is a coordinate, whose joint must hold the coupler's value itself:
    // quartic only. Axes and moving points may take the composite.
    let fitted = |joint: &str,
                  driver: &str,
                  f: &Function,
                  slide: bool,
                  composite: bool,
                  fits: &mut Vec<Fit>|
     -> (PolyFit, [f64; 2]) {
        let range = range_of(driver);
        let above = if composite {
            composite_above(slide)
        } else {
            f64::INFINITY
        };
        let fit = f.fit(range[0], range[1], above);
        if fit.max_error > 0.0 {
            fits.push(Fit {
                joint: joint.to_owned(),
                driver: driver.to_owned(),
                max_error: fit.max_error,
                slide,
                degree: if fit.twins.is_some() { 8 } else { 4 },
            });
        }
        (fit, range)
    };
    let x0 = |c: &str| q0.get(c).copied().unwrap_or(0.0);
    let quartic_miss = |drive: &Drive, slide: bool| match drive {
        Drive::Dependent(c, f) => super::equalities::quartic_miss(f, range_of(c), slide),
        _ => 0.0,
    };

    // Couplers, in dependency order (a driver before what it drives).
    let order = super::equalities::coupler_order(model)
        .map_err(|line| err(line, "coupler constraints form a cycle".into()))?;
    for &i in &order {
        let c = &model.couplers[i];
        for name in [&c.dependent, &c.independent] {
            if !primaries.contains(name.as_str()) {
                return Err(err(
                    c.line,
                    format!("coupler `{}` names unknown coordinate `{name}`", c.name),
                ));
            }
        }
        let (fit, range) = fitted(
            &c.dependent,
            &c.independent,
            &c.function,
            false,
            false,
            &mut fits,
        );
        let x = x0(&c.independent);
        equalities.fitted(&c.dependent, &c.independent, &fit, range, x);
    }
    for c in coords
        .values()
        .filter(|c| c.locked && primaries.contains(c.name.as_str()))
    {
        equalities.fixed(&c.name, c.default);
    }
    for body in &mj {
        let misses: Vec<f64> = body
            .iter()
            .map(|m| quartic_miss(&m.drive, m.slide))
            .collect();
        let composite = composite_budget(&misses, body.len());
        for (m, composite) in body.iter().zip(composite) {
            match &m.drive {
                Drive::Primary(_) => {}
                Drive::Fixed(v) => equalities.fixed(&m.name, *v),
                Drive::Dependent(c, f) => {
                    // Twins, if any, are emitted next to the joint (Emit::body).
                    let (fit, range) = fitted(&m.name, c, f, m.slide, composite, &mut fits);
                    equalities.fitted(&m.name, c, &fit, range, x0(c));
                }
            }
        }
    }

    // The body tree.
    let mut joint_of: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, j) in model.joints.iter().enumerate() {
        if joint_of.insert(j.child.as_str(), i).is_some() {
            return Err(err(
                j.line,
                format!(
                    "body `{}` is the child of two joints (a closed loop)",
                    j.child
                ),
            ));
        }
        if !model.bodies.iter().any(|b| b.name == j.parent) {
            return Err(err(
                j.line,
                format!(
                    "joint `{}` names unknown parent body `{}`",
                    j.name, j.parent
                ),
            ));
        }
    }
    let ground = model.bodies[0].name.clone();
    for b in model.bodies.iter().skip(1) {
        if !joint_of.contains_key(b.name.as_str()) {
            return Err(err(
                b.line,
                format!("body `{}` has no joint to a parent", b.name),
            ));
        }
    }
    let body_exists = |b: &str| model.bodies.iter().any(|x| x.name == b);

    // Default pose, for choosing where wraps act.
    let poses = kinematics::body_poses(model, &q0);
    let world = |body: &str, p: Vec3| poses.get(body).map(|x| x.apply(p)).unwrap_or(p);

    let mut extras: BTreeMap<String, BodyExtras> = BTreeMap::new();
    for (parent, c) in &virtual_coords {
        extras.entry(parent.clone()).or_default().coordinates.push((
            c.name.clone(),
            c.clamped.then_some(c.range),
            q0.get(&c.name).copied().unwrap_or(0.0),
        ));
    }
    let mut site_names: BTreeSet<String> = BTreeSet::new();
    let mut unique = |base: String| {
        let mut name = base.clone();
        let mut k = 2;
        while !site_names.insert(name.clone()) {
            name = format!("{base}-{k}");
            k += 1;
        }
        name
    };

    // Wrap geoms.
    let wrap_geom = wraps::geoms(model, &ground, &options.side_sites, &mut extras, &mut notes);
    // Muscle paths.
    let mut tendons_xml = String::new();
    let mut actuators_xml = String::new();
    let mut tendons = Vec::new();
    for original in &model.muscles {
        let split = between::split(model, original, &range_of, &mut notes);
        let mp = split.as_ref().unwrap_or(original);
        let m = &mp.muscle;
        // (site name, world position at default pose, 1-based index in the OpenSim path)
        let mut sites: Vec<(String, Vec3, usize)> = Vec::new();
        // Conditional points that become one-sided via points: (where in `sites` they would
        // be, point, coordinate).
        let mut via_points = Vec::new();
        for (k, p) in mp.points.iter().enumerate() {
            if !body_exists(&p.body) {
                return Err(err(
                    p.line,
                    format!(
                        "path point `{}` of `{}` names unknown body `{}`",
                        p.name, m.name, p.body
                    ),
                ));
            }
            let base = if p.name.starts_with(&m.name) {
                p.name.clone()
            } else {
                format!("{}-{}", m.name, p.name)
            };
            match &p.kind {
                PointKind::Fixed => {}
                PointKind::Conditional { coordinate, range } => {
                    // A one-sided via point, which needs a neighbour on each side; at an end of
                    // the path the point is kept when active at the default pose, where gait
                    // spends most time.
                    let x = q0.get(coordinate).copied().unwrap_or(0.0);
                    let active = range[0] <= x && x <= range[1];
                    let via = k > 0
                        && k + 1 < mp.points.len()
                        && vias::hinge_axis_world(model, &mj, &poses, coordinate).is_some();
                    let what = match (via, active) {
                        (true, _) => {
                            "a one-sided via point (a 0.5 mm cylinder at it along the coordinate's hinge axis with a side site, which bends the path over the point where the point would bend it) unless that follows OpenSim's path worse than leaving the point out"
                        }
                        (false, true) => {
                            "always on (at an end of the path, or its coordinate has no hinge of its own)"
                        }
                        (false, false) => {
                            "dropped (at an end of the path, or its coordinate has no hinge of its own)"
                        }
                    };
                    notes.push(format!(
                        "conditional point `{}` of `{}` (active for {coordinate} in [{:.3}, {:.3}], {} at the default {x}) is {what}",
                        p.name,
                        m.name,
                        range[0],
                        range[1],
                        if active { "active" } else { "inactive" },
                    ));
                    if via {
                        via_points.push((sites.len(), p, coordinate.as_str()));
                        continue;
                    }
                    if !active {
                        continue;
                    }
                }
                PointKind::Moving(parts) => {
                    let name = unique(base);
                    let mut constant = [0.0; 3];
                    let mut slides = Vec::new();
                    let mut at_default = [0.0; 3];
                    let drives = parts.clone().map(|(c, f)| match (c, f.constant()) {
                        (Some(c), None) => Drive::Dependent(c, f),
                        _ => Drive::Fixed(0.0),
                    });
                    let misses = drives.clone().map(|d| quartic_miss(&d, true));
                    let moving = drives
                        .iter()
                        .filter(|d| matches!(d, Drive::Dependent(..)))
                        .count();
                    let composite = composite_budget(&misses, moving);
                    for (axis, (coord, f)) in parts.iter().enumerate() {
                        let x = coord
                            .as_ref()
                            .and_then(|c| q0.get(c))
                            .copied()
                            .unwrap_or(0.0);
                        at_default[axis] = f.value(x);
                        match (coord, f.constant()) {
                            (Some(c), None) => {
                                if !primaries.contains(c.as_str()) {
                                    return Err(err(
                                        p.line,
                                        format!(
                                            "moving point `{}` names unknown coordinate `{c}`",
                                            p.name
                                        ),
                                    ));
                                }
                                let joint = format!("{name}_{}", ["x", "y", "z"][axis]);
                                let (fit, range) =
                                    fitted(&joint, c, f, true, composite[axis], &mut fits);
                                let twins = equalities.fitted(&joint, c, &fit, range, x0(c));
                                slides.push((axis, joint, at_default[axis]));
                                // The twins add along the same axis.
                                slides.extend(twins.into_iter().map(|(t, v)| (axis, t, v)));
                            }
                            _ => constant[axis] = f.value(x),
                        }
                    }
                    extras.entry(p.body.clone()).or_default().movers.push((
                        name.clone(),
                        constant,
                        slides,
                    ));
                    sites.push((name, world(&p.body, at_default), k + 1));
                    continue;
                }
            }
            let name = unique(base);
            extras
                .entry(p.body.clone())
                .or_default()
                .sites
                .push((name.clone(), p.location));
            sites.push((name, world(&p.body, p.location), k + 1));
        }
        let rule = Sides {
            model,
            range: &range_of,
        };
        let sides = (!options.shorter_side).then_some(&rule);
        let mut on_segment = wraps::place(
            mp,
            &sites,
            &wrap_geom,
            &poses,
            sides,
            &mut extras,
            &mut notes,
        );
        let vias = vias::Vias {
            model,
            mj: &mj,
            path: mp,
            sites: &sites,
            range: &own_range,
        };
        vias.place(&via_points, &mut on_segment, &mut extras, &mut notes);
        let tendon = format!("{}_tendon", m.name);
        let _ = writeln!(tendons_xml, "    <spatial name=\"{tendon}\">");
        for (s, (site, _, _)) in sites.iter().enumerate() {
            let _ = writeln!(tendons_xml, "      <site site=\"{site}\"/>");
            if let Some(g) = on_segment.get(&s) {
                let _ = writeln!(tendons_xml, "      {g}");
            }
        }
        tendons_xml.push_str("    </spatial>\n");
        let _ = writeln!(
            actuators_xml,
            "    <muscle name=\"{}\" tendon=\"{tendon}\" force=\"{}\"/>",
            m.name,
            num(m.max_isometric_force)
        );
        tendons.push((m.name.clone(), tendon));
    }

    // Contact geometry.
    let mut contact_geoms: BTreeMap<String, Vec<String>> = BTreeMap::new();
    if model.contacts.is_empty() {
        let added = default_feet(model, &mut contact_geoms);
        notes.push(if added.is_empty() {
            "the model has no contact geometry and no calcn_*/toes_* bodies; none added".into()
        } else {
            format!(
                "the model has no contact geometry: added a floor and foot spheres (radius 0.032 m, \
                 Falisse et al. 2019's placement, not fitted to this model) on {}",
                added.join(", ")
            )
        });
        if !added.is_empty() {
            contact_geoms
                .entry(ground.clone())
                .or_default()
                .push("<geom name=\"floor\" type=\"plane\" size=\"0 0 1\"/>".into());
        }
    }
    for c in &model.contacts {
        let mut x = c.frame;
        if c.body == ground {
            x = y_up_to_z_up().then(&x);
        }
        let xml = match c.shape {
            ContactShape::Sphere { radius } => {
                format!(
                    "<geom name=\"{}\" type=\"sphere\" size=\"{}\"{}/>",
                    c.name,
                    num(radius),
                    pose_attrs(&x)
                )
            }
            // OpenSim's half-space is x > 0 of its frame (outward normal -x); a MuJoCo plane's
            // normal is its +z.
            ContactShape::HalfSpace => {
                let x = x.then(&Transform {
                    rot: frame::axis_angle([0.0, 1.0, 0.0], -std::f64::consts::FRAC_PI_2),
                    pos: [0.0; 3],
                });
                format!(
                    "<geom name=\"{}\" type=\"plane\" size=\"0 0 1\"{}/>",
                    c.name,
                    pose_attrs(&x)
                )
            }
        };
        contact_geoms.entry(c.body.clone()).or_default().push(xml);
    }
    for mk in &model.markers {
        if body_exists(&mk.body) {
            let name = unique(mk.name.clone());
            extras
                .entry(mk.body.clone())
                .or_default()
                .sites
                .push((name, mk.location));
        } else {
            notes.push(format!(
                "marker `{}` names unknown body `{}`; not converted",
                mk.name, mk.body
            ));
        }
    }

    // Emit.
    let mut out = String::new();
    let _ = writeln!(out, "<mujoco model=\"{}\">", model.name);
    let _ = writeln!(
        out,
        "  <!-- converted by musclebench opensim_convert from {} (OpenSim format {}) -->",
        model
            .path
            .file_name()
            .and_then(|f| f.to_str())
            .unwrap_or("?"),
        model.version
    );
    // Muscle length ranges are measured over the coordinate ranges after conversion
    // (musclebench `mjcf from-osim`); MuJoCo's own search struggles with coupled joints.
    out.push_str(
        "  <compiler angle=\"radian\" inertiafromgeom=\"false\" autolimits=\"true\">\n    <lengthrange mode=\"none\"/>\n  </compiler>\n",
    );
    let g = frame::mat_vec(&y_up_to_z_up().rot, model.gravity);
    let _ = writeln!(out, "  <option gravity=\"{}\"/>", nums(&g));
    out.push_str("  <default>\n    <site size=\"0.005\" rgba=\".9 .2 .2 1\"/>\n    <tendon width=\"0.003\" rgba=\".8 .2 .2 1\"/>\n  </default>\n");
    out.push_str("  <worldbody>\n");
    // Composite helpers ride, as hinges of their own, on the body their driver moves.
    for (driver, helpers) in &equalities.helpers {
        let home = model
            .joints
            .iter()
            .zip(&mj)
            .find(|(_, js)| {
                js.iter()
                    .any(|m| matches!(&m.drive, Drive::Primary(c) if c == driver))
            })
            .map(|(j, _)| j.child.clone())
            .or_else(|| {
                virtual_coords
                    .iter()
                    .find(|(_, c)| &c.name == driver)
                    .map(|(p, _)| p.clone())
            })
            .unwrap_or_else(|| ground.clone());
        for (name, value) in helpers {
            let e = extras.entry(home.clone()).or_default();
            e.coordinates.push((name.clone(), None, *value));
        }
    }
    let mut qpos = Vec::new();
    let ctx = Emit {
        model,
        mj: &mj,
        twins: &equalities.twins,
        extras: &extras,
        contact_geoms: &contact_geoms,
        coords: &coords,
        q0: &q0,
        notes: std::cell::RefCell::new(Vec::new()),
    };
    ctx.body_contents(&ground, 2, &mut out, &mut qpos);
    for (i, j) in model.joints.iter().enumerate() {
        if j.parent == ground {
            ctx.body(i, 2, &mut out, &mut qpos, true);
        }
    }
    notes.extend(ctx.notes.into_inner());
    out.push_str("  </worldbody>\n");
    if !equalities.list.is_empty() {
        out.push_str("  <equality>\n");
        for e in &equalities.list {
            let j2 = e
                .joint2
                .as_ref()
                .map(|j| format!(" joint2=\"{j}\""))
                .unwrap_or_default();
            let _ = writeln!(
                out,
                "    <joint joint1=\"{}\"{j2} polycoef=\"{}\"/>",
                e.joint1,
                nums(&e.polycoef)
            );
        }
        out.push_str("  </equality>\n");
    }
    let _ = write!(out, "  <tendon>\n{tendons_xml}  </tendon>\n");
    let _ = write!(out, "  <actuator>\n{actuators_xml}  </actuator>\n");
    let values: Vec<f64> = qpos.iter().map(|(_, v)| *v).collect();
    let _ = writeln!(
        out,
        "  <keyframe>\n    <key name=\"default\" qpos=\"{}\"/>\n  </keyframe>",
        nums(&values)
    );
    out.push_str("</mujoco>\n");
    Ok(Conversion {
        mjcf: out,
        notes,
        fits,
        default_qpos: qpos,
        tendons,
    })
}
