//! Scaling a model to a subject, as OpenSim's ScaleTool scales a model: per-body factors in
//! the body's frame scale everything the body carries (child-body and joint positions, geoms,
//! meshes, sites, so tendon paths and wrapping surfaces, and its inertia); a coupled slide
//! joint scales with its parent body. Masses scale with volume, or uniformly to a target total
//! mass (OpenSim's "preserve mass distribution"). Each muscle's length range is multiplied by
//! the change of its musculotendon length at the default pose, so MuJoCo's normalised fiber
//! length there, and with it the operating range, is unchanged.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use opensim_convert::xml::{self, Element};

use super::defaults::Defaults;
use super::doc::{Document, attr_numbers, format_numbers, set_attr};
use super::lengthrange::set_lengthranges;
use super::spatial::{MassProperties, Pose, orientation};
use super::{EditLog, MjcfError};

/// Scale factors per body (x, y, z in the body frame).
#[derive(Debug, Clone, Default)]
pub struct ScaleFactors {
    pub bodies: BTreeMap<String, [f64; 3]>,
    /// Factors of the bodies not listed (none: unscaled).
    pub default: Option<[f64; 3]>,
    /// The file they came from.
    pub source: String,
}

fn scale_error(path: &Path, message: String) -> MjcfError {
    MjcfError::Scale {
        file: path.display().to_string(),
        message,
    }
}

/// Scale factors outside this band are not a subject's (a typo, or a file of other units).
const PLAUSIBLE: [f64; 2] = [0.25, 4.0];

/// `f` for `segment`, refused outside [`PLAUSIBLE`].
fn plausible(path: &Path, segment: &str, f: [f64; 3]) -> Result<[f64; 3], MjcfError> {
    match f
        .iter()
        .find(|x| !(PLAUSIBLE[0]..=PLAUSIBLE[1]).contains(*x))
    {
        Some(x) => Err(scale_error(
            path,
            format!(
                "`{segment}`: factor {x} is outside [{}, {}], not a subject's size",
                PLAUSIBLE[0], PLAUSIBLE[1]
            ),
        )),
        None => Ok(f),
    }
}

/// Reads factors from an OpenSim ScaleTool `<ScaleSet>` (.xml) or a TOML file
/// (`[bodies] femur_r = [1.1, 1.0, 1.1]` or `= 1.05`, optional top-level `default`).
pub fn read_factors(path: &Path) -> Result<ScaleFactors, MjcfError> {
    let text = std::fs::read_to_string(path).map_err(|e| scale_error(path, e.to_string()))?;
    let mut out = ScaleFactors {
        source: path.display().to_string(),
        ..Default::default()
    };
    if path.extension().is_some_and(|e| e == "toml") {
        let value: toml::Table = toml::from_str(&text)
            .map_err(|e| scale_error(path, e.to_string().replace('\n', " ")))?;
        let factor = |key: &str, v: &toml::Value| -> Result<[f64; 3], MjcfError> {
            let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
            let f = match v {
                toml::Value::Array(a) if a.len() == 3 => {
                    let v: Option<Vec<f64>> = a.iter().map(num).collect();
                    v.map(|v| [v[0], v[1], v[2]])
                }
                other => num(other).map(|s| [s; 3]),
            };
            f.filter(|f| f.iter().all(|x| x.is_finite() && *x > 0.0))
                .ok_or_else(|| {
                    scale_error(
                        path,
                        format!("`{key}`: expected a positive number or [x, y, z]"),
                    )
                })
        };
        for (k, v) in &value {
            match k.as_str() {
                "default" => out.default = Some(plausible(path, k, factor(k, v)?)?),
                "bodies" => {
                    let t = v
                        .as_table()
                        .ok_or_else(|| scale_error(path, "[bodies] must be a table".into()))?;
                    for (b, f) in t {
                        out.bodies
                            .insert(b.clone(), plausible(path, b, factor(b, f)?)?);
                    }
                }
                other => {
                    return Err(scale_error(
                        path,
                        format!("unknown key `{other}` (expected `bodies`, `default`)"),
                    ));
                }
            }
        }
        return Ok(out);
    }
    let root = xml::parse(&text, path)?;
    let mut scales = Vec::new();
    root.find_all(
        &|e: &Element| e.name == "Scale",
        &|_: &Element| false,
        &mut scales,
    );
    if scales.is_empty() {
        return Err(scale_error(
            path,
            "no <Scale> elements (expected an OpenSim <ScaleSet>)".into(),
        ));
    }
    for s in scales {
        let text_of = |tag: &str| s.child(tag).map(|c| c.text.trim().to_owned());
        if text_of("apply").is_some_and(|a| a == "false") {
            continue;
        }
        let segment = text_of("segment")
            .filter(|t| !t.is_empty())
            .ok_or_else(|| {
                scale_error(path, format!("line {}: <Scale> without <segment>", s.line))
            })?;
        let v: Vec<f64> = text_of("scales")
            .unwrap_or_default()
            .split_whitespace()
            .map(|x| x.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| {
                scale_error(
                    path,
                    format!(
                        "line {}: <scales> of `{segment}` is not three numbers",
                        s.line
                    ),
                )
            })?;
        match v[..] {
            [x, y, z] if [x, y, z].iter().all(|f| f.is_finite() && *f > 0.0) => {
                let f = plausible(path, &format!("line {}: {segment}", s.line), [x, y, z])?;
                out.bodies.insert(segment, f);
            }
            _ => {
                return Err(scale_error(
                    path,
                    format!(
                        "line {}: <scales> of `{segment}` must be three positive numbers",
                        s.line
                    ),
                ));
            }
        }
    }
    Ok(out)
}

struct Ctx<'a> {
    defaults: Defaults,
    degrees: bool,
    eulerseq: String,
    factors: &'a ScaleFactors,
    /// (new mesh name, source mesh name, factors)
    meshes: Vec<(String, String, [f64; 3])>,
    slide: HashMap<String, f64>,
}

fn scale_vec(el: &mut Element, key: &str, m: &Matrix3<f64>) {
    if let Some(v) = attr_numbers(el, key).filter(|v| v.len() % 3 == 0 && !v.is_empty()) {
        let out: Vec<f64> = v
            .chunks(3)
            .flat_map(|p| {
                (m * Vector3::new(p[0], p[1], p[2]))
                    .iter()
                    .copied()
                    .collect::<Vec<_>>()
            })
            .collect();
        set_attr(el, key, &format_numbers(&out));
    }
}

impl Ctx<'_> {
    fn factor(&self, body: &str) -> [f64; 3] {
        self.factors
            .bodies
            .get(body)
            .copied()
            .or(self.factors.default)
            .unwrap_or([1.0; 3])
    }

    fn rot(&self, el: &Element) -> Result<Matrix3<f64>, MjcfError> {
        Ok(*orientation(el, self.degrees, &self.eulerseq)?
            .to_rotation_matrix()
            .matrix())
    }

    /// Scales the children of a body or frame whose coordinates scale by `m`; `joint_m` is the
    /// scaling of the frame the enclosing body moves in, seen from the body.
    fn children(
        &mut self,
        el: &mut Element,
        body: &str,
        m: &Matrix3<f64>,
        joint_m: &Matrix3<f64>,
        class: &str,
    ) -> Result<(), MjcfError> {
        for c in el.children.iter_mut() {
            match c.name.as_str() {
                "body" => {
                    scale_vec(c, "pos", m);
                    let r = self.rot(c)?;
                    let name = c.attr("name").unwrap_or("").to_owned();
                    let s = Matrix3::from_diagonal(&Vector3::from(self.factor(&name)));
                    let class = c.attr("childclass").unwrap_or(class).to_owned();
                    self.children(c, &name, &s, &(r.transpose() * m * r), &class)?;
                }
                "frame" => {
                    scale_vec(c, "pos", m);
                    let r = self.rot(c)?;
                    let class = c.attr("childclass").unwrap_or(class).to_owned();
                    self.children(
                        c,
                        body,
                        &(r.transpose() * m * r),
                        &(r.transpose() * joint_m * r),
                        &class,
                    )?;
                }
                "geom" => self.geom(c, body, m, class)?,
                "site" | "camera" | "light" => {
                    scale_vec(c, "pos", m);
                    scale_vec(c, "fromto", m);
                }
                "joint" => {
                    scale_vec(c, "pos", m);
                    if self.defaults.attr(c, class, "type") == Some("slide") {
                        let axis = attr_numbers(c, "axis")
                            .or_else(|| {
                                self.defaults.attr(c, class, "axis").map(|a| {
                                    a.split_whitespace()
                                        .filter_map(|x| x.parse().ok())
                                        .collect()
                                })
                            })
                            .filter(|a| a.len() == 3)
                            .map(|a| Vector3::new(a[0], a[1], a[2]).normalize())
                            .unwrap_or_else(Vector3::z);
                        let f = (joint_m * axis).norm();
                        if let Some(r) = attr_numbers(c, "range").filter(|r| r.len() == 2) {
                            set_attr(c, "range", &format_numbers(&[r[0] * f, r[1] * f]));
                        }
                        if let Some(n) = c.attr("name") {
                            self.slide.insert(n.to_owned(), f);
                        }
                    }
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn geom(
        &mut self,
        g: &mut Element,
        body: &str,
        m: &Matrix3<f64>,
        class: &str,
    ) -> Result<(), MjcfError> {
        let kind = self
            .defaults
            .attr(g, class, "type")
            .unwrap_or("sphere")
            .to_owned();
        let size: Vec<f64> = self
            .defaults
            .attr(g, class, "size")
            .map(|s| {
                s.split_whitespace()
                    .filter_map(|x| x.parse().ok())
                    .collect()
            })
            .unwrap_or_default();
        let mean = m.trace() / 3.0;
        if g.attr("fromto").is_some() {
            scale_vec(g, "fromto", m);
            if let Some(r) = size.first() {
                let mut s = size.clone();
                s[0] = r * mean;
                set_attr(g, "size", &format_numbers(&s));
            }
            return Ok(());
        }
        scale_vec(g, "pos", m);
        let r = self.rot(g)?;
        let f: Vec<f64> = (0..3).map(|i| (m * r.column(i)).norm()).collect();
        let new: Option<Vec<f64>> = match (kind.as_str(), &size[..]) {
            ("sphere", [r, ..]) => Some(vec![r * (f[0] + f[1] + f[2]) / 3.0]),
            ("capsule" | "cylinder", [r, h, ..]) => Some(vec![r * (f[0] + f[1]) / 2.0, h * f[2]]),
            ("box" | "ellipsoid", [a, b, c, ..]) => Some(vec![a * f[0], b * f[1], c * f[2]]),
            _ => None,
        };
        if let Some(s) = new {
            set_attr(g, "size", &format_numbers(&s));
        }
        if kind == "mesh"
            && let Some(mesh) = g.attr("mesh").map(str::to_owned)
            && f.iter().any(|x| (x - 1.0).abs() > 1e-15)
        {
            let name = format!("{mesh}__{body}");
            set_attr(g, "mesh", &name);
            self.meshes.push((name, mesh, [f[0], f[1], f[2]]));
        }
        Ok(())
    }
}

/// The inertia of `p` after its body is scaled by `s` (second moments scale with s_i s_j).
fn scaled_inertia(p: &MassProperties, s: &Vector3<f64>, mass: f64) -> Matrix3<f64> {
    let i = &p.inertia;
    let second = Matrix3::identity() * (i.trace() / 2.0) - i;
    let d = Matrix3::from_diagonal(s);
    let second = d * second * d * if p.mass > 0.0 { mass / p.mass } else { 0.0 };
    Matrix3::identity() * second.trace() - second
}

/// Scales `doc` by `factors` (and to `mass` kg in total when given).
pub fn scale(
    doc: &mut Document,
    factors: &ScaleFactors,
    mass: Option<f64>,
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let bodies = doc.names("body");
    // An OpenSim ScaleSet lists every segment of its model: the ground, `*_offset` frames, and
    // bodies this model lacks (the arms, on MM240). Those are skipped, with one note; a file
    // none of whose factors applies is an error.
    let skipped: Vec<&String> = factors
        .bodies
        .keys()
        .filter(|b| !bodies.contains(*b))
        .collect();
    if skipped.len() == factors.bodies.len() && !factors.bodies.is_empty() {
        return Err(MjcfError::Scale {
            file: factors.source.clone(),
            message: format!(
                "none of its {} bodies is in model {}: `{}`",
                factors.bodies.len(),
                doc.label,
                factors
                    .bodies
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join("`, `")
            ),
        });
    }
    if !skipped.is_empty() {
        let kind = |b: &str| {
            if b == "ground" {
                "the ground"
            } else if b.ends_with("_offset") {
                "an offset frame"
            } else {
                "a body the model lacks"
            }
        };
        let listed: Vec<String> = skipped
            .iter()
            .map(|b| format!("{b} ({})", kind(b)))
            .collect();
        log.note(format!(
            "{}: {} of {} scale factors skipped, for segments model {} does not have: {}",
            factors.source,
            skipped.len(),
            factors.bodies.len(),
            doc.label,
            listed.join(", ")
        ));
    }
    let before = doc.compile()?;
    let mut ctx = Ctx {
        defaults: Defaults::of(&doc.root),
        degrees: doc.angles_in_degrees(),
        eulerseq: doc
            .root
            .children
            .iter()
            .filter(|c| c.name == "compiler")
            .filter_map(|c| c.attr("eulerseq"))
            .next_back()
            .unwrap_or("xyz")
            .to_owned(),
        factors,
        meshes: Vec::new(),
        slide: HashMap::new(),
    };
    let id = Matrix3::identity();
    for w in doc.worldbodies_mut() {
        ctx.children(w, "world", &id, &id, "main")?;
    }

    // Per-body copies of scaled meshes.
    let defaults = Defaults::of(&doc.root);
    for asset in doc.root.children.iter_mut().filter(|c| c.name == "asset") {
        let mut added = Vec::new();
        for (name, src, f) in &ctx.meshes {
            if let Some(m) = asset
                .children
                .iter()
                .find(|m| m.name == "mesh" && m.attr("name") == Some(src))
            {
                let mut copy = m.clone();
                let s = defaults
                    .attr(m, "main", "scale")
                    .map(|s| {
                        s.split_whitespace()
                            .filter_map(|x| x.parse().ok())
                            .collect::<Vec<f64>>()
                    })
                    .filter(|s| s.len() == 3)
                    .unwrap_or(vec![1.0; 3]);
                set_attr(&mut copy, "name", name);
                set_attr(
                    &mut copy,
                    "scale",
                    &format_numbers(&[s[0] * f[0], s[1] * f[1], s[2] * f[2]]),
                );
                added.push(copy);
            }
        }
        asset.children.extend(added);
    }

    // Inertials from the compiled model, scaled; then to the target mass.
    let mut inertials = Vec::new();
    for (b, info) in before.index().bodies.iter().enumerate().skip(1) {
        let f = before.body_frame(b);
        let p = MassProperties::of_body(f.mass, f.ipos, f.iquat, f.inertia, &Pose::identity());
        let s = Vector3::from(ctx.factor(&info.name));
        let m = f.mass * s.x * s.y * s.z;
        inertials.push((
            info.name.clone(),
            m,
            s.component_mul(&p.com),
            scaled_inertia(&p, &s, m),
        ));
    }
    let total: f64 = inertials.iter().map(|i| i.1).sum();
    let k = mass.map(|target| target / total).unwrap_or(1.0);
    for (name, m, com, inertia) in &inertials {
        let Some(body) = doc.body_mut(name) else {
            continue;
        };
        body.children.retain(|c| c.name != "inertial");
        let p = MassProperties {
            mass: m * k,
            com: *com,
            inertia: inertia * k,
        };
        body.children.insert(
            0,
            super::doc::element(
                "inertial",
                &[
                    ("pos", format_numbers(p.com.as_slice())),
                    ("mass", format_numbers(&[p.mass])),
                    ("fullinertia", format_numbers(&p.fullinertia())),
                ],
            ),
        );
    }
    // Coupled slide joints move with their scaled parents.
    for eq in doc
        .root
        .children
        .iter_mut()
        .filter(|c| c.name == "equality")
        .flat_map(|s| s.children.iter_mut())
    {
        if eq.name == "joint"
            && let Some(f) = eq.attr("joint1").and_then(|j| ctx.slide.get(j)).copied()
            && let Some(c) = attr_numbers(eq, "polycoef")
        {
            let c: Vec<f64> = c.iter().map(|x| x * f).collect();
            set_attr(eq, "polycoef", &format_numbers(&c));
        }
    }

    // Length ranges follow the musculotendon length at the default pose.
    let after = doc.compile()?;
    let lengths = |model: &crate::sim::Model| -> Result<Vec<f64>, MjcfError> {
        let mut d = model.make_data();
        d.set_kinematics(model.qpos0(), &vec![0.0; model.nv()])?;
        Ok(d.mtu_lengths().to_vec())
    };
    let (l0, l1) = (lengths(&before)?, lengths(&after)?);
    let mut ranges = Vec::new();
    for &a in &before.index().muscles() {
        let info = &before.index().actuators[a];
        let lr = before
            .muscle_params(a)
            .map(|p| p.lengthrange)
            .unwrap_or_default();
        let ratio = l1[info.output] / l0[info.output];
        ranges.push((info.name.clone(), [lr[0] * ratio, lr[1] * ratio]));
    }
    set_lengthranges(doc, &ranges);
    log.note(format!(
        "scaled {} bodies from {} ({} listed); total mass {:.3} kg{}; length ranges of {} muscles follow their paths",
        inertials.len(),
        factors.source,
        factors.bodies.len(),
        total * k,
        mass.map(|m| format!(" (target {m} kg)")).unwrap_or_default(),
        ranges.len()
    ));
    Ok(())
}
