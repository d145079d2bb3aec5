//! Recipes: a derived model as data (`mjcf/recipes/*.toml`): a source model or a base recipe,
//! then edit steps, each with its reason, then expectations the result must meet. Built models
//! are cached under `.cache/models/` by a hash of the recipe texts and of the editing code.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};

use super::doc::{Document, set_attr};
use super::fuse::{Planar, fuse, make_planar};
use super::{EditLog, MjcfError, edit, info, lengthrange};
use crate::sim::JointKind;

/// The recipes shipped in `mjcf/recipes/`.
pub const BUILTIN: [(&str, &str); 2] = [
    ("mm240-3d", include_str!("../../mjcf/recipes/mm240-3d.toml")),
    ("mm240-2d", include_str!("../../mjcf/recipes/mm240-2d.toml")),
];

/// A recipe file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recipe {
    pub name: String,
    /// `<mujoco model=...>` of the result.
    pub model_name: Option<String>,
    pub description: String,
    /// A provisioned model (e.g. `myofullbody`) ...
    pub source: Option<String>,
    /// ... or another recipe to start from.
    pub base: Option<String>,
    #[serde(default, rename = "step")]
    pub steps: Vec<Step>,
    pub expect: Option<Expect>,
}

/// One edit. Angles in recipes are degrees (hinges), lengths metres (slides).
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum Step {
    RemoveBodies {
        bodies: Vec<String>,
        #[serde(default)]
        why: String,
    },
    RemoveJoints {
        joints: Vec<String>,
        #[serde(default)]
        why: String,
    },
    LockJoints {
        joints: BTreeMap<String, f64>,
        #[serde(default)]
        why: String,
    },
    RemoveActuators {
        actuators: Vec<String>,
        #[serde(default)]
        tendons: bool,
        #[serde(default)]
        why: String,
    },
    KeepActuators {
        actuators: Vec<String>,
        #[serde(default)]
        tendons: bool,
        #[serde(default)]
        why: String,
    },
    AddMimicSites {
        #[serde(default)]
        why: String,
    },
    Fuse {
        chain: Vec<String>,
        name: Option<String>,
        #[serde(default)]
        widen_coupled_ranges: bool,
        /// Joints over which to re-measure the length range of muscles whose paths crossed the
        /// removed joints (empty: keep the ranges).
        #[serde(default)]
        remeasure_over: Vec<String>,
        #[serde(default = "seven")]
        points: usize,
        #[serde(default)]
        why: String,
    },
    Planar {
        #[serde(flatten)]
        planar: Planar,
        #[serde(default)]
        why: String,
    },
}

fn seven() -> usize {
    7
}

/// What the built model must be; a mismatch fails the build.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    pub muscles: Option<usize>,
    pub independent_dofs: Option<usize>,
    #[serde(default)]
    pub absent_bodies: Vec<String>,
}

/// Applies one step.
pub fn apply(doc: &mut Document, step: &Step, log: &mut EditLog) -> Result<(), MjcfError> {
    match step {
        Step::RemoveBodies { bodies, .. } => edit::remove_bodies(doc, bodies, log),
        Step::RemoveJoints { joints, .. } => edit::remove_joints(doc, joints, log),
        Step::LockJoints { joints, .. } => {
            let model = doc.compile()?;
            let mut values = Vec::new();
            for (j, v) in joints {
                let id = model.joint_id(j)?;
                let value = match model.index().joints[id].kind {
                    JointKind::Hinge => v.to_radians(),
                    JointKind::Slide => *v,
                    other => {
                        return Err(MjcfError::Invalid(format!(
                            "{}: joint `{j}` is {other:?}; only hinges and slides can be locked",
                            doc.label
                        )));
                    }
                };
                let info = &model.index().joints[id];
                // Locked where the joint can be: inside its range (limited or nominal), and
                // a finite value for joints without one.
                let [lo, hi] = info.range.unwrap_or(info.nominal_range);
                let inside = if lo < hi {
                    (lo - 1e-9..=hi + 1e-9).contains(&value)
                } else {
                    value.is_finite()
                };
                if !inside {
                    let unit = |x: f64| match info.kind {
                        JointKind::Hinge => format!("{:.4} deg", x.to_degrees()),
                        _ => format!("{x:.4} m"),
                    };
                    return Err(MjcfError::Invalid(format!(
                        "{}: joint `{j}` = {v} is outside its range [{}, {}]",
                        doc.label,
                        unit(lo),
                        unit(hi)
                    )));
                }
                values.push((j.clone(), value));
            }
            edit::lock_joints(doc, &values, log)
        }
        Step::RemoveActuators {
            actuators, tendons, ..
        } => edit::remove_actuators(doc, actuators, *tendons, log),
        Step::KeepActuators {
            actuators, tendons, ..
        } => edit::keep_actuators(doc, actuators, *tendons, log),
        Step::AddMimicSites { .. } => edit::add_mimic_sites(doc, log).map(|_| ()),
        Step::Fuse {
            chain,
            name,
            widen_coupled_ranges,
            remeasure_over,
            points,
            ..
        } => {
            let before = (!remeasure_over.is_empty())
                .then(|| doc.compile())
                .transpose()?;
            let fused = fuse(doc, chain, name.as_deref(), *widen_coupled_ranges, log)?;
            if let Some(before) = before {
                lengthrange::remeasure(
                    &before,
                    doc,
                    &fused.removed_joints,
                    remeasure_over,
                    *points,
                    log,
                )?;
            }
            Ok(())
        }
        Step::Planar { planar, .. } => make_planar(doc, planar, log),
    }
}

fn recipe_error(file: &str, message: impl Into<String>) -> MjcfError {
    MjcfError::Recipe {
        file: file.to_owned(),
        message: message.into(),
    }
}

/// A recipe by built-in name or path, with its text.
pub fn load(name_or_path: &str) -> Result<(Recipe, String, String), MjcfError> {
    let (label, text) = match BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
        Some((n, t)) => (format!("mjcf/recipes/{n}.toml"), (*t).to_owned()),
        None => {
            let p = Path::new(name_or_path);
            if !p.is_file() {
                let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
                return Err(recipe_error(
                    name_or_path,
                    format!("neither a recipe name ({}) nor a file", names.join(", ")),
                ));
            }
            let t = std::fs::read_to_string(p)
                .map_err(|e| recipe_error(name_or_path, e.to_string()))?;
            (name_or_path.to_owned(), t)
        }
    };
    let recipe: Recipe = toml::from_str(&text)
        .map_err(|e| recipe_error(&label, e.to_string().replace('\n', " ")))?;
    if recipe.source.is_some() == recipe.base.is_some() {
        return Err(recipe_error(
            &label,
            "give exactly one of `source` and `base`",
        ));
    }
    Ok((recipe, text, label))
}

/// Builds a recipe: the edited document and what each step did.
pub fn build(name_or_path: &str) -> Result<(Document, EditLog), MjcfError> {
    let (recipe, _, label) = load(name_or_path)?;
    let (mut doc, mut log) = match (&recipe.source, &recipe.base) {
        (Some(source), _) => {
            let path =
                crate::models::resolve(source).map_err(|e| recipe_error(&label, e.to_string()))?;
            (Document::load(&path)?, EditLog::default())
        }
        (_, Some(base)) => build(base)?,
        _ => unreachable!("checked in load"),
    };
    log.note(format!("recipe {label}"));
    for (i, step) in recipe.steps.iter().enumerate() {
        apply(&mut doc, step, &mut log)
            .map_err(|e| recipe_error(&label, format!("step {}: {e}", i + 1)))?;
    }
    set_attr(
        &mut doc.root,
        "model",
        recipe.model_name.as_deref().unwrap_or(&recipe.name),
    );
    doc.label = recipe.name.clone();
    let model = doc.compile()?;
    let stats = info(&model);
    if let Some(expect) = &recipe.expect {
        let check = |what: &str, want: Option<usize>, got: usize| match want {
            Some(w) if w != got => Err(recipe_error(
                &label,
                format!("expected {w} {what}, the built model has {got}"),
            )),
            _ => Ok(()),
        };
        check("muscles", expect.muscles, stats.muscles)?;
        check(
            "independent DoF",
            expect.independent_dofs,
            stats.independent_dofs,
        )?;
        for b in &expect.absent_bodies {
            if model.index().body(b).is_some() {
                return Err(recipe_error(&label, format!("body `{b}` should be absent")));
            }
        }
    }
    log.note(format!(
        "{}: {} muscles, {} independent DoF (nq {}, nv {}), {:.3} kg",
        recipe.name, stats.muscles, stats.independent_dofs, stats.nq, stats.nv, stats.total_mass
    ));
    Ok((doc, log))
}

/// Hash of a recipe and the recipes it builds on.
fn fingerprint(name_or_path: &str) -> Result<String, MjcfError> {
    let mut h = Sha256::new();
    let mut next = Some(name_or_path.to_owned());
    while let Some(n) = next {
        let (recipe, text, _) = load(&n)?;
        h.update(text.as_bytes());
        next = recipe.base.clone();
    }
    // The editing code's own hash (build.rs), so a code change rebuilds cached models.
    h.update(env!("MUSCLEBENCH_EDIT_CODE_HASH").as_bytes());
    Ok(h.finalize()
        .iter()
        .take(6)
        .map(|b| format!("{b:02x}"))
        .collect())
}

/// The built model file of a built-in recipe, from the cache or built now.
pub fn built(name: &str) -> Result<PathBuf, MjcfError> {
    // One build at a time in a process (threads share the temporary file name).
    static BUILDING: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = BUILDING.lock().unwrap_or_else(|e| e.into_inner());
    let dir = crate::models::cache_dir().join("models");
    let path = dir.join(format!("{name}-{}.xml", fingerprint(name)?));
    if path.is_file() {
        return Ok(path);
    }
    let (doc, _) = build(name)?;
    std::fs::create_dir_all(&dir).map_err(|e| MjcfError::Read {
        path: dir.clone(),
        message: e.to_string(),
    })?;
    crate::io::write_atomic(&path, doc.to_xml().as_bytes(), true)?;
    // Builds of older recipe or code versions are stale.
    let current = path.file_name().map(|f| f.to_owned());
    for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let f = e.file_name();
        let s = f.to_string_lossy();
        if Some(&f) != current.as_ref() && s.starts_with(&format!("{name}-")) && s.ends_with(".xml")
        {
            let _ = std::fs::remove_file(e.path());
        }
    }
    Ok(path)
}

/// Loads a model (file or provisioned name), applies `steps`, checks that MuJoCo compiles the
/// result and writes it atomically to `out` (never over an existing file unless `overwrite`).
pub fn edit_file(
    model: &str,
    steps: &[Step],
    out: &Path,
    overwrite: bool,
) -> Result<EditLog, MjcfError> {
    if !overwrite && out.exists() {
        return Err(crate::io::IoError::Exists(out.to_path_buf()).into());
    }
    let path = crate::models::resolve(model).map_err(|e| MjcfError::Invalid(e.to_string()))?;
    let mut doc = Document::load(&path)?;
    let mut log = EditLog::default();
    for step in steps {
        apply(&mut doc, step, &mut log)?;
    }
    write(&doc, out, overwrite)?;
    Ok(log)
}

/// Compiles `doc` (so nothing MuJoCo rejects is written) and writes it atomically.
pub fn write(doc: &Document, out: &Path, overwrite: bool) -> Result<(), MjcfError> {
    doc.compile()?;
    crate::io::write_atomic(out, doc.to_xml().as_bytes(), overwrite)?;
    Ok(())
}
