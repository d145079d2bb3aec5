//! Joints and muscle paths of an .osim file (see [`super::read`]).

use super::frame::{Transform, Vec3};
use super::function::{self, Function};
use super::model::*;
use super::read::{Ctx, leaf, name, text};
use crate::osim::{self, OsimError};
use crate::xml::Element;

/// A joint frame: OpenSim 4 names a `PhysicalOffsetFrame` of the joint (or a body path);
/// returns the body and X_body_frame.
fn socket_frame(
    ctx: &Ctx,
    joint: &Element,
    socket: &str,
) -> Result<(String, Transform), OsimError> {
    let target = text(joint, socket)
        .ok_or_else(|| ctx.err(joint, format!("joint `{}` has no <{socket}>", name(joint))))?;
    let frames = joint
        .child("frames")
        .map(|f| f.children.as_slice())
        .unwrap_or(&[]);
    let mut current = target.to_owned();
    let mut x = Transform::IDENTITY;
    // Offset frames may sit on other offset frames of the same joint.
    for _ in 0..8 {
        let Some(f) = frames.iter().find(|f| name(f) == leaf(&current)) else {
            return Ok((leaf(&current), x));
        };
        let own = Transform::from_opensim(
            ctx.vec3(f, "translation")?.unwrap_or_default(),
            ctx.vec3(f, "orientation")?.unwrap_or_default(),
        );
        x = own.then(&x);
        current = text(f, "socket_parent")
            .ok_or_else(|| ctx.err(f, "offset frame has no <socket_parent>"))?
            .to_owned();
    }
    Err(ctx.err(joint, "joint frames nest more than 8 deep"))
}

pub(super) fn read_joint(
    ctx: &Ctx,
    el: &Element,
    child_of_v3: Option<&str>,
    warnings: &mut Vec<String>,
) -> Result<Joint, OsimError> {
    let jname = name(el).to_owned();
    let (parent, parent_frame, child, child_frame) = match child_of_v3 {
        Some(child) => {
            if text(el, "reverse") == Some("true") {
                return Err(ctx.err(
                    el,
                    format!("joint `{jname}` is reversed, which is not supported"),
                ));
            }
            let parent = text(el, "parent_body")
                .ok_or_else(|| ctx.err(el, format!("joint `{jname}` has no <parent_body>")))?;
            let v = |k| ctx.vec3(el, k).map(Option::unwrap_or_default);
            (
                parent.to_owned(),
                Transform::from_opensim(v("location_in_parent")?, v("orientation_in_parent")?),
                child.to_owned(),
                Transform::from_opensim(v("location")?, v("orientation")?),
            )
        }
        None => {
            let (p, pf) = socket_frame(ctx, el, "socket_parent_frame")?;
            let (c, cf) = socket_frame(ctx, el, "socket_child_frame")?;
            (p, pf, c, cf)
        }
    };
    let mut coord_els = Vec::new();
    el.find_all(
        &|e| e.name == "Coordinate",
        &|e| e.name == "SpatialTransform",
        &mut coord_els,
    );
    let mut coordinates = Vec::new();
    for c in coord_els {
        let range = ctx.numbers(c, "range")?.unwrap_or(vec![-1e3, 1e3]);
        if range.len() != 2 || range[0] > range[1] {
            return Err(ctx.err(
                c,
                format!("coordinate `{}`: <range> is not `min max`", name(c)),
            ));
        }
        if Ctx::flag(c, "prescribed") {
            warnings.push(format!(
                "coordinate `{}` is prescribed in OpenSim; it is a free joint here",
                name(c)
            ));
        }
        coordinates.push(Coordinate {
            name: name(c).to_owned(),
            default: ctx.scalar(c, "default_value")?.unwrap_or(0.0),
            range: [range[0], range[1]],
            clamped: Ctx::flag(c, "clamped"),
            locked: Ctx::flag(c, "locked"),
            line: c.line,
        });
    }
    let ident = || Function::Polynomial(vec![0.0, 1.0]);
    let std_axis = |kind, axis: Vec3, i: usize| -> Result<Axis, OsimError> {
        let c = coordinates.get(i).ok_or_else(|| {
            ctx.err(
                el,
                format!("{} `{jname}` needs at least {} coordinates", el.name, i + 1),
            )
        })?;
        Ok(Axis {
            name: c.name.clone(),
            kind,
            axis,
            coordinate: Some(c.name.clone()),
            function: ident(),
        })
    };
    use AxisKind::{Rotation as R, Translation as T};
    let (x, y, z) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    let axes = match el.name.as_str() {
        "WeldJoint" => Vec::new(),
        "PinJoint" => vec![std_axis(R, z, 0)?],
        "SliderJoint" => vec![std_axis(T, x, 0)?],
        "UniversalJoint" => vec![std_axis(R, x, 0)?, std_axis(R, y, 1)?],
        "GimbalJoint" | "BallJoint" => {
            vec![std_axis(R, x, 0)?, std_axis(R, y, 1)?, std_axis(R, z, 2)?]
        }
        "PlanarJoint" => vec![std_axis(R, z, 0)?, std_axis(T, x, 1)?, std_axis(T, y, 2)?],
        "FreeJoint" => vec![
            std_axis(R, x, 0)?,
            std_axis(R, y, 1)?,
            std_axis(R, z, 2)?,
            std_axis(T, x, 3)?,
            std_axis(T, y, 4)?,
            std_axis(T, z, 5)?,
        ],
        "CustomJoint" => {
            let st = el.child("SpatialTransform").ok_or_else(|| {
                ctx.err(
                    el,
                    format!("CustomJoint `{jname}` has no <SpatialTransform>"),
                )
            })?;
            let mut axes = Vec::new();
            for ta in st.children.iter().filter(|c| c.name == "TransformAxis") {
                let aname = name(ta).to_owned();
                let kind = if aname.starts_with("rotation") { R } else { T };
                let coords: Vec<&str> = text(ta, "coordinates")
                    .unwrap_or("")
                    .split_whitespace()
                    .collect();
                if coords.len() > 1 {
                    return Err(ctx.err(
                        ta,
                        format!(
                            "joint `{jname}` axis {aname} depends on {} coordinates",
                            coords.len()
                        ),
                    ));
                }
                let f = function::find(ta)
                    .map(|f| ctx.function(f))
                    .transpose()?
                    .unwrap_or(Function::Constant(0.0));
                let axis = ctx.vec3(ta, "axis")?.ok_or_else(|| {
                    ctx.err(ta, format!("joint `{jname}` axis {aname} has no <axis>"))
                })?;
                axes.push(Axis {
                    name: aname,
                    kind,
                    axis,
                    coordinate: coords.first().map(|s| s.to_string()),
                    function: f,
                });
            }
            axes
        }
        other => {
            return Err(ctx.err(
                el,
                format!("joint `{jname}` of type {other} is not supported"),
            ));
        }
    };
    Ok(Joint {
        name: jname,
        kind: el.name.clone(),
        parent: leaf(&parent),
        child: leaf(&child),
        parent_frame,
        child_frame,
        coordinates,
        axes,
        line: el.line,
    })
}

pub(super) fn read_muscle(ctx: &Ctx, el: &Element) -> Result<MusclePath, OsimError> {
    let muscle = osim::muscle(el, ctx.path)?;
    let path = el.child("GeometryPath").ok_or_else(|| {
        ctx.err(
            el,
            format!("muscle `{}` has no <GeometryPath>", muscle.name),
        )
    })?;
    let mut points = Vec::new();
    for p in path
        .child("PathPointSet")
        .and_then(|s| s.child("objects"))
        .map(|o| o.children.as_slice())
        .unwrap_or(&[])
    {
        let body = text(p, "socket_parent_frame")
            .or(text(p, "body"))
            .map(leaf)
            .ok_or_else(|| ctx.err(p, format!("path point `{}` has no body", name(p))))?;
        let coordinate = |key4: &str, key3: &str| text(p, key4).or(text(p, key3)).map(leaf);
        let kind = match p.name.as_str() {
            "PathPoint" => PointKind::Fixed,
            "ConditionalPathPoint" => {
                let range = ctx.numbers(p, "range")?.unwrap_or_default();
                if range.len() != 2 {
                    return Err(ctx.err(p, "conditional path point's <range> is not `min max`"));
                }
                PointKind::Conditional {
                    coordinate: coordinate("socket_coordinate", "coordinate")
                        .ok_or_else(|| ctx.err(p, "conditional path point has no coordinate"))?,
                    range: [range[0], range[1]],
                }
            }
            "MovingPathPoint" => {
                let mut parts = Vec::new();
                for axis in ["x", "y", "z"] {
                    let f = p
                        .child(&format!("{axis}_location"))
                        .and_then(|w| w.children.first())
                        .ok_or_else(|| {
                            ctx.err(p, format!("moving path point has no <{axis}_location>"))
                        })?;
                    parts.push((
                        coordinate(
                            &format!("socket_{axis}_coordinate"),
                            &format!("{axis}_coordinate"),
                        ),
                        ctx.function(f)?,
                    ));
                }
                let [a, b, c]: [(Option<String>, Function); 3] =
                    parts.try_into().expect("three components");
                PointKind::Moving(Box::new([a, b, c]))
            }
            other => {
                return Err(ctx.err(p, format!("path point type {other} is not supported")));
            }
        };
        points.push(PathPoint {
            name: name(p).to_owned(),
            body,
            location: ctx.vec3(p, "location")?.unwrap_or_default(),
            kind,
            line: p.line,
        });
    }
    if points.len() < 2 {
        return Err(ctx.err(
            el,
            format!("muscle `{}` has fewer than two path points", muscle.name),
        ));
    }
    let mut wraps = Vec::new();
    for w in path
        .child("PathWrapSet")
        .and_then(|s| s.child("objects"))
        .map(|o| o.children.as_slice())
        .unwrap_or(&[])
    {
        let range = ctx.numbers(w, "range")?.unwrap_or(vec![-1.0, -1.0]);
        wraps.push(PathWrap {
            object: text(w, "wrap_object")
                .ok_or_else(|| ctx.err(w, "path wrap has no <wrap_object>"))?
                .to_owned(),
            range: [
                range.first().copied().unwrap_or(-1.0) as i64,
                range.get(1).copied().unwrap_or(-1.0) as i64,
            ],
            line: w.line,
        });
    }
    Ok(MusclePath {
        muscle,
        points,
        wraps,
    })
}
