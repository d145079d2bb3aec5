//! Removal edits and the reference cascade that keeps a model compilable: removing bodies,
//! joints or actuators also removes the tendons that lose an attachment, the actuators on
//! removed joints or tendons, and the equality constraints, contact pairs and sensors that name
//! removed items ([`prune`]).

use std::collections::BTreeSet;

use opensim_convert::xml::Element;

use super::doc::{Document, element, format_numbers, remove_where};
use super::{EditLog, MjcfError};

/// Shell-style match: `*` any run, `?` one character.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    fn go(p: &[char], n: &[char]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some('*'), _) => go(&p[1..], n) || (!n.is_empty() && go(p, &n[1..])),
            (Some('?'), Some(_)) => go(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => go(&p[1..], &n[1..]),
            _ => false,
        }
    }
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    go(&p, &n)
}

/// The names matching any pattern; every pattern must match at least one name.
pub fn select(
    doc: &Document,
    kind: &'static str,
    names: &BTreeSet<String>,
    patterns: &[String],
) -> Result<BTreeSet<String>, MjcfError> {
    let mut out = BTreeSet::new();
    for p in patterns {
        let hits: Vec<&String> = names.iter().filter(|n| glob_match(p, n)).collect();
        if hits.is_empty() {
            return Err(MjcfError::NoSuch {
                model: doc.label.clone(),
                kind,
                name: p.clone(),
            });
        }
        out.extend(hits.into_iter().cloned());
    }
    Ok(out)
}

/// A model's keyframes stop matching once joints change; they are dropped.
pub(super) fn drop_keyframes(doc: &mut Document, log: &mut EditLog) {
    let n = remove_where(&mut doc.root, &|e| e.name == "keyframe");
    if n > 0 {
        log.note("keyframes dropped: the joints changed");
    }
}

/// Removes bodies (with their subtrees) whose names match `patterns`.
pub fn remove_bodies(
    doc: &mut Document,
    patterns: &[String],
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let names = select(doc, "body", &doc.names("body"), patterns)?;
    let drop = |e: &Element| e.name == "body" && e.attr("name").is_some_and(|n| names.contains(n));
    let n: usize = doc.worldbodies_mut().map(|w| remove_where(w, &drop)).sum();
    log.note(format!(
        "removed {n} bodies with their subtrees: {}",
        join(&names)
    ));
    drop_keyframes(doc, log);
    prune(doc, log);
    Ok(())
}

/// Joints driven (through joint equalities) by any of `joints` but not themselves in it.
fn orphaned_dependents(doc: &Document, joints: &BTreeSet<String>) -> Vec<(String, String)> {
    section(doc, "equality")
        .flat_map(|s| s.children.iter())
        .filter(|e| e.name == "joint")
        .filter_map(|e| Some((e.attr("joint1")?.to_owned(), e.attr("joint2")?.to_owned())))
        .filter(|(dep, drv)| joints.contains(drv) && !joints.contains(dep))
        .collect()
}

/// Checks that removing `joints` leaves no coupled joint without its driver.
pub(super) fn check_dependents(doc: &Document, joints: &BTreeSet<String>) -> Result<(), MjcfError> {
    if let Some((dep, drv)) = orphaned_dependents(doc, joints).into_iter().next() {
        return Err(MjcfError::Invalid(format!(
            "{}: joint `{drv}` drives `{dep}` through a joint equality; remove or lock `{dep}` too",
            doc.label
        )));
    }
    Ok(())
}

/// Removes joints by name: their bodies stay rigidly at the reference pose (qpos0).
pub fn remove_joints(
    doc: &mut Document,
    patterns: &[String],
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let names = select(doc, "joint", &doc.names("joint"), patterns)?;
    check_dependents(doc, &names)?;
    let drop = |e: &Element| {
        (e.name == "joint" || e.name == "freejoint")
            && e.attr("name").is_some_and(|n| names.contains(n))
    };
    let n: usize = doc.worldbodies_mut().map(|w| remove_where(w, &drop)).sum();
    log.note(format!("removed {n} joints: {}", join(&names)));
    drop_keyframes(doc, log);
    prune(doc, log);
    Ok(())
}

/// Locks joints at values (rad for hinges, m for slides, relative to nothing: absolute qpos)
/// with joint equalities, keeping the DoF in the model.
pub fn lock_joints(
    doc: &mut Document,
    values: &[(String, f64)],
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let joints = doc.names("joint");
    let mut adds = Vec::new();
    for (name, value) in values {
        if !joints.contains(name) {
            return Err(MjcfError::NoSuch {
                model: doc.label.clone(),
                kind: "joint",
                name: name.clone(),
            });
        }
        // MuJoCo's single-joint equality fixes q - qpos0 to polycoef[0]; qpos0 is the joint's ref.
        let reference = joint_ref(doc, name);
        adds.push(element(
            "joint",
            &[
                ("name", format!("lock_{name}")),
                ("joint1", name.clone()),
                (
                    "polycoef",
                    format_numbers(&[value - reference, 0.0, 0.0, 0.0, 0.0]),
                ),
            ],
        ));
    }
    section_mut(doc, "equality").children.extend(adds);
    log.note(format!(
        "locked {} joints with equality constraints",
        values.len()
    ));
    Ok(())
}

fn joint_ref(doc: &Document, name: &str) -> f64 {
    let mut found = Vec::new();
    let is = |e: &Element| e.name == "joint" && e.attr("name") == Some(name);
    doc.root
        .find_all(&is, &|e: &Element| e.name == "default", &mut found);
    found
        .first()
        .and_then(|e| e.attr("ref"))
        .and_then(|r| r.parse().ok())
        .unwrap_or(0.0)
}

/// Removes actuators matching `patterns` (with `tendons`, also the tendons only they used).
pub fn remove_actuators(
    doc: &mut Document,
    patterns: &[String],
    tendons: bool,
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let names = select(doc, "actuator", &doc.names_in("actuator"), patterns)?;
    drop_actuators(doc, &names, tendons, log);
    Ok(())
}

/// Keeps only the actuators matching `patterns`.
pub fn keep_actuators(
    doc: &mut Document,
    patterns: &[String],
    tendons: bool,
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let all = doc.names_in("actuator");
    let keep = select(doc, "actuator", &all, patterns)?;
    let names: BTreeSet<String> = all.difference(&keep).cloned().collect();
    drop_actuators(doc, &names, tendons, log);
    Ok(())
}

fn drop_actuators(doc: &mut Document, names: &BTreeSet<String>, tendons: bool, log: &mut EditLog) {
    let mut used = BTreeSet::new();
    for s in doc
        .root
        .children
        .iter_mut()
        .filter(|s| s.name == "actuator")
    {
        s.children.retain(|a| {
            let gone = a.attr("name").is_some_and(|n| names.contains(n));
            if gone && let Some(t) = a.attr("tendon") {
                used.insert(t.to_owned());
            }
            !gone
        });
    }
    log.note(format!("removed {} actuators", names.len()));
    if tendons {
        let still: BTreeSet<String> = section(doc, "actuator")
            .flat_map(|s| s.children.iter())
            .filter_map(|a| a.attr("tendon").map(str::to_owned))
            .collect();
        let orphans: BTreeSet<String> = used.difference(&still).cloned().collect();
        for s in doc.root.children.iter_mut().filter(|s| s.name == "tendon") {
            s.children
                .retain(|t| !t.attr("name").is_some_and(|n| orphans.contains(n)));
        }
        log.note(format!(
            "removed the {} tendons only they used",
            orphans.len()
        ));
    }
    prune(doc, log);
}

/// MuscleMimic's 17 mimic sites (name, body), pelvis first: boxes in group 4, size
/// .075 .05 .025, at each body's origin (musclemimic 0.1.0).
pub const MIMIC_SITES: [(&str, &str); 17] = [
    ("pelvis_mimic", "pelvis"),
    ("upper_body_mimic", "lumbar1"),
    ("head_mimic", "head"),
    ("left_shoulder_mimic", "humerus_l"),
    ("right_shoulder_mimic", "humerus_r"),
    ("left_elbow_mimic", "ulna_l"),
    ("right_elbow_mimic", "ulna_r"),
    ("left_hand_mimic", "lunate_l"),
    ("right_hand_mimic", "lunate_r"),
    ("left_hip_mimic", "femur_l"),
    ("right_hip_mimic", "femur_r"),
    ("left_knee_mimic", "tibia_l"),
    ("right_knee_mimic", "tibia_r"),
    ("left_ankle_mimic", "talus_l"),
    ("right_ankle_mimic", "talus_r"),
    ("left_toes_mimic", "toes_l"),
    ("right_toes_mimic", "toes_r"),
];

/// Adds the mimic sites whose bodies exist; returns their names.
pub fn add_mimic_sites(doc: &mut Document, log: &mut EditLog) -> Result<Vec<String>, MjcfError> {
    let existing = doc.names("site");
    let mut added = Vec::new();
    for (site, body) in MIMIC_SITES {
        if existing.contains(site) {
            return Err(MjcfError::Invalid(format!(
                "{}: site `{site}` already exists",
                doc.label
            )));
        }
        let Some(b) = doc.body_mut(body) else {
            continue;
        };
        let el = element(
            "site",
            &[
                ("name", site.to_owned()),
                ("type", "box".into()),
                ("size", ".075 .05 .025".into()),
                ("group", "4".into()),
                ("pos", "0 0 0".into()),
                ("quat", "1 0 0 0".into()),
                ("rgba", "0.8 0.2 0.2 0.3".into()),
            ],
        );
        b.children.push(el);
        added.push(site.to_owned());
    }
    log.note(format!("added {} mimic sites", added.len()));
    Ok(added)
}

/// Adds marker sites: small spheres in group 4 at `pos` (m) in the named bodies' frames, as
/// OpenSim places a marker in its parent body's frame. Returns an error naming the first
/// site that exists already or whose body is missing.
pub fn add_sites(
    doc: &mut Document,
    sites: &[(String, String, [f64; 3])],
    log: &mut EditLog,
) -> Result<(), MjcfError> {
    let existing = doc.names("site");
    for (name, body, pos) in sites {
        if existing.contains(name) {
            return Err(MjcfError::Invalid(format!(
                "{}: site `{name}` already exists",
                doc.label
            )));
        }
        let label = doc.label.clone();
        let b = doc.body_mut(body).ok_or_else(|| {
            MjcfError::Invalid(format!("{label}: no body `{body}` for site `{name}`"))
        })?;
        b.children.push(element(
            "site",
            &[
                ("name", name.clone()),
                ("type", "sphere".into()),
                ("size", ".01".into()),
                ("group", "4".into()),
                ("pos", format_numbers(pos)),
                ("rgba", "0.2 0.2 0.8 0.5".into()),
            ],
        ));
    }
    log.note(format!("added {} marker sites", sites.len()));
    Ok(())
}

/// Top-level sections named `name`.
pub(super) fn section<'a>(doc: &'a Document, name: &'a str) -> impl Iterator<Item = &'a Element> {
    doc.root.children.iter().filter(move |c| c.name == name)
}

/// The first top-level section `name`, created when missing.
pub(super) fn section_mut<'a>(doc: &'a mut Document, name: &str) -> &'a mut Element {
    if !doc.root.children.iter().any(|c| c.name == name) {
        doc.root.children.push(element(name, &[]));
    }
    doc.root
        .children
        .iter_mut()
        .find(|c| c.name == name)
        .expect("just added")
}

/// Every element that names something the model no longer has goes, repeatedly, until nothing
/// changes: tendons (path sites, wrap geoms, joints), actuators, equalities, contact pairs and
/// excludes, sensors; then mesh assets no geom uses.
pub fn prune(doc: &mut Document, log: &mut EditLog) {
    let mut total = [0usize; 5];
    loop {
        let have = Names::of(doc);
        let mut changed = 0;
        for (i, sec) in ["tendon", "actuator", "equality", "contact", "sensor"]
            .iter()
            .enumerate()
        {
            for s in doc.root.children.iter_mut().filter(|s| s.name == *sec) {
                let before = s.children.len();
                s.children.retain(|e| have.all_present(e));
                total[i] += before - s.children.len();
                changed += before - s.children.len();
            }
        }
        if changed == 0 {
            break;
        }
    }
    let labels = [
        "tendons",
        "actuators",
        "equality constraints",
        "contact pairs/excludes",
        "sensors",
    ];
    for (n, what) in total.iter().zip(labels) {
        if *n > 0 {
            log.note(format!("removed {n} {what} that named removed items"));
        }
    }
    let meshes = prune_meshes(doc);
    if meshes > 0 {
        log.note(format!("removed {meshes} mesh assets no geom uses"));
    }
}

fn prune_meshes(doc: &mut Document) -> usize {
    let mut used = Vec::new();
    doc.root.find_all(
        &|e: &Element| e.name == "geom",
        &|_: &Element| false,
        &mut used,
    );
    let used: BTreeSet<String> = used
        .iter()
        .filter_map(|g| g.attr("mesh").map(str::to_owned))
        .collect();
    let mut n = 0;
    for a in doc.root.children.iter_mut().filter(|c| c.name == "asset") {
        let before = a.children.len();
        a.children
            .retain(|m| m.name != "mesh" || m.attr("name").is_none_or(|name| used.contains(name)));
        n += before - a.children.len();
    }
    n
}

/// Named items of a document, by kind.
struct Names {
    bodies: BTreeSet<String>,
    joints: BTreeSet<String>,
    geoms: BTreeSet<String>,
    sites: BTreeSet<String>,
    tendons: BTreeSet<String>,
    actuators: BTreeSet<String>,
}

impl Names {
    fn of(doc: &Document) -> Names {
        Names {
            bodies: doc.names("body"),
            joints: doc.names("joint"),
            geoms: doc.names("geom"),
            sites: doc.names("site"),
            tendons: doc.names_in("tendon"),
            actuators: doc.names_in("actuator"),
        }
    }

    fn set(&self, key: &str, el: &Element) -> Option<&BTreeSet<String>> {
        Some(match key {
            "body" | "body1" | "body2" => &self.bodies,
            "joint" | "joint1" | "joint2" | "jointinparent" => &self.joints,
            "geom" | "geom1" | "geom2" => &self.geoms,
            "site" | "site1" | "site2" | "sidesite" | "refsite" => &self.sites,
            "tendon" | "tendon1" | "tendon2" => &self.tendons,
            "actuator" => &self.actuators,
            "objname" => match el.attr("objtype")? {
                "body" | "xbody" => &self.bodies,
                "joint" => &self.joints,
                "geom" => &self.geoms,
                "site" => &self.sites,
                "tendon" => &self.tendons,
                "actuator" => &self.actuators,
                _ => return None,
            },
            _ => return None,
        })
    }

    /// Whether every reference of `el` (and of its children, e.g. a tendon's path) exists.
    fn all_present(&self, el: &Element) -> bool {
        // A tendon's or an equality's own `name` is not a reference.
        el.attrs
            .iter()
            .filter(|(k, _)| k != "name")
            .all(|(k, v)| self.set(k, el).is_none_or(|s| s.contains(v)))
            && el.children.iter().all(|c| self.all_present(c))
    }
}

pub(super) fn join(names: &BTreeSet<String>) -> String {
    let v: Vec<&str> = names.iter().map(String::as_str).collect();
    if v.len() > 8 {
        format!("{} ... ({} in all)", v[..8].join(", "), v.len())
    } else {
        v.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::glob_match;

    #[test]
    fn globs() {
        assert!(glob_match("MF_*", "MF_m1s_r"));
        assert!(!glob_match("MF_*", "IL_r"));
        assert!(glob_match("*_r", "glmax1_r"));
        assert!(glob_match("glmax?_r", "glmax1_r"));
        assert!(!glob_match("glmax?_r", "glmax10_r"));
        assert!(glob_match("a*b*c", "aXXbYYc"));
    }
}
