//! An MJCF document as an editable XML tree: `<include>`s spliced in (paths relative to the
//! including file, as MuJoCo resolves them), asset folders made absolute so the written model
//! compiles from anywhere, and a writer. Comments are not kept.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use opensim_convert::xml::{self, Element};

use super::MjcfError;
use crate::sim::Model;

/// An MJCF model held as XML.
#[derive(Debug, Clone)]
pub struct Document {
    pub root: Element,
    /// Where it came from (file path or label), for messages.
    pub label: String,
}

/// Folder of the file an asset element came from (removed once its path is resolved).
const SRC_DIR: &str = "__musclebench_srcdir";

/// Asset files: MuJoCo looks under meshdir/texturedir (relative to the main file), and for
/// elements from included files also next to that file; the found path is made absolute.
fn resolve_asset_files(root: &mut Element, main_dir: &Path) {
    let dir_of = |key: &str| {
        root.children
            .iter()
            .filter(|c| c.name == "compiler")
            .filter_map(|c| c.attr(key).or(c.attr("assetdir")))
            .next_back()
            .map(|d| main_dir.join(d))
            .unwrap_or_else(|| main_dir.to_path_buf())
    };
    let (meshdir, texturedir) = (dir_of("meshdir"), dir_of("texturedir"));
    visit_mut(root, &mut |e| {
        let src = e
            .attrs
            .iter()
            .position(|(k, _)| k == SRC_DIR)
            .map(|i| e.attrs.remove(i).1);
        let Some(file) = e.attr("file").map(PathBuf::from) else {
            return;
        };
        if file.is_absolute() || !matches!(e.name.as_str(), "mesh" | "texture" | "hfield" | "skin")
        {
            return;
        }
        let base = if e.name == "texture" {
            &texturedir
        } else {
            &meshdir
        };
        let candidates =
            std::iter::once(base.join(&file)).chain(src.map(|s| Path::new(&s).join(&file)));
        if let Some(found) = candidates.into_iter().find(|p| p.is_file()) {
            set_attr(e, "file", &found.display().to_string());
        }
    });
}

fn read(path: &Path) -> Result<Element, MjcfError> {
    let text = std::fs::read_to_string(path).map_err(|e| MjcfError::Read {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(xml::parse(&text, path)?)
}

/// Replaces every `<include file=...>` below `el` by the children of the included root.
fn splice_includes(el: &mut Element, dir: &Path, depth: usize) -> Result<(), MjcfError> {
    let mut children = Vec::with_capacity(el.children.len());
    for mut c in std::mem::take(&mut el.children) {
        if c.name == "include" {
            let file = c.attr("file").unwrap_or_default();
            let path = dir.join(file);
            if depth > 16 {
                return Err(MjcfError::Invalid(format!(
                    "{}: includes nested deeper than 16 levels",
                    path.display()
                )));
            }
            let mut inc = read(&path)?;
            let inc_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
            splice_includes(&mut inc, &inc_dir, depth + 1)?;
            visit_mut(&mut inc, &mut |e| {
                if e.attr("file").is_some() && e.attr(SRC_DIR).is_none() {
                    set_attr(e, SRC_DIR, &inc_dir.display().to_string());
                }
            });
            children.extend(inc.children);
        } else {
            splice_includes(&mut c, dir, depth)?;
            children.push(c);
        }
    }
    el.children = children;
    Ok(())
}

impl Document {
    /// Reads an MJCF file with its includes.
    pub fn load(path: &Path) -> Result<Document, MjcfError> {
        if !path.is_file() {
            return Err(MjcfError::Read {
                path: path.to_path_buf(),
                message: "no such file".into(),
            });
        }
        let mut root = read(path)?;
        if root.name != "mujoco" {
            return Err(MjcfError::Invalid(format!(
                "{}: root element is <{}>, not <mujoco>",
                path.display(),
                root.name
            )));
        }
        let dir = std::path::absolute(path)
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from("."));
        splice_includes(&mut root, &dir, 0)?;
        resolve_asset_files(&mut root, &dir);
        // MuJoCo resolves meshdir/texturedir against the main file's folder.
        let mut has_compiler = false;
        for c in root.children.iter_mut().filter(|c| c.name == "compiler") {
            has_compiler = true;
            for key in ["meshdir", "texturedir", "assetdir"] {
                if let Some(v) = c.attr(key) {
                    let abs = dir.join(v).display().to_string();
                    set_attr(c, key, &abs);
                }
            }
        }
        if !has_compiler || !root.children.iter().any(|c| c.attr("meshdir").is_some()) {
            let mut c = Element {
                name: "compiler".into(),
                ..Element::default()
            };
            set_attr(&mut c, "meshdir", &dir.display().to_string());
            set_attr(&mut c, "texturedir", &dir.display().to_string());
            root.children.insert(0, c);
        }
        Ok(Document {
            root,
            label: path.display().to_string(),
        })
    }

    /// Compiles the document through libmujoco.
    pub fn compile(&self) -> Result<Model, MjcfError> {
        Ok(Model::from_xml_str(&self.to_xml(), &self.label)?)
    }

    /// The MJCF text.
    pub fn to_xml(&self) -> String {
        let mut out = String::from("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n");
        write_element(&self.root, 0, &mut out);
        out
    }

    /// `angle="degree"` (MuJoCo's default) or radians, from the last `<compiler angle>`.
    pub fn angles_in_degrees(&self) -> bool {
        self.root
            .children
            .iter()
            .filter(|c| c.name == "compiler")
            .filter_map(|c| c.attr("angle"))
            .next_back()
            .is_none_or(|a| a != "radian")
    }

    /// The `<worldbody>` sections (included files may add their own).
    pub fn worldbodies_mut(&mut self) -> impl Iterator<Item = &mut Element> {
        self.root
            .children
            .iter_mut()
            .filter(|c| c.name == "worldbody")
    }

    /// Names of the named elements called `tag` anywhere outside `<default>`.
    pub fn names(&self, tag: &str) -> BTreeSet<String> {
        let mut found = Vec::new();
        let is = |e: &Element| e.name == tag || (tag == "joint" && e.name == "freejoint");
        self.root
            .find_all(&is, &|e: &Element| e.name == "default", &mut found);
        found
            .into_iter()
            .filter_map(|e| e.attr("name").map(str::to_owned))
            .collect()
    }

    /// Names of the children of the top-level `section`s (tendons, actuators).
    pub fn names_in(&self, section: &str) -> BTreeSet<String> {
        self.root
            .children
            .iter()
            .filter(|s| s.name == section)
            .flat_map(|s| s.children.iter())
            .filter_map(|e| e.attr("name").map(str::to_owned))
            .collect()
    }

    /// The body named `name`.
    pub fn body(&self, name: &str) -> Option<&Element> {
        let mut found = Vec::new();
        let is = |e: &Element| e.name == "body" && e.attr("name") == Some(name);
        self.root.find_all(&is, &|_: &Element| false, &mut found);
        found.into_iter().next()
    }

    /// The body named `name`, mutably.
    pub fn body_mut(&mut self, name: &str) -> Option<&mut Element> {
        find_mut(&mut self.root, &|e| {
            e.name == "body" && e.attr("name") == Some(name)
        })
    }
}

/// The first element (depth first) for which `is` holds.
pub fn find_mut<'a>(el: &'a mut Element, is: &dyn Fn(&Element) -> bool) -> Option<&'a mut Element> {
    for c in el.children.iter_mut() {
        if is(c) {
            return Some(c);
        }
        if let Some(f) = find_mut(c, is) {
            return Some(f);
        }
    }
    None
}

/// Removes, everywhere below `el`, the elements for which `drop` holds; returns how many.
pub fn remove_where(el: &mut Element, drop: &dyn Fn(&Element) -> bool) -> usize {
    let before = el.children.len();
    el.children.retain(|c| !drop(c));
    let mut n = before - el.children.len();
    for c in el.children.iter_mut() {
        n += remove_where(c, drop);
    }
    n
}

/// Visits every element below `el` mutably, depth first.
pub fn visit_mut(el: &mut Element, f: &mut dyn FnMut(&mut Element)) {
    for c in el.children.iter_mut() {
        f(c);
        visit_mut(c, f);
    }
}

/// Sets (or adds) attribute `key`.
pub fn set_attr(el: &mut Element, key: &str, value: &str) {
    match el.attrs.iter_mut().find(|(k, _)| k == key) {
        Some((_, v)) => *v = value.to_owned(),
        None => el.attrs.push((key.to_owned(), value.to_owned())),
    }
}

/// Numbers of a whitespace-separated attribute.
pub fn attr_numbers(el: &Element, key: &str) -> Option<Vec<f64>> {
    el.attr(key).map(|v| {
        v.split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect()
    })
}

/// Shortest text that reads back as the same f64s.
pub fn format_numbers(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v:?}"))
        .map(|s| s.strip_suffix(".0").map(str::to_owned).unwrap_or(s))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A new element with attributes.
pub fn element(name: &str, attrs: &[(&str, String)]) -> Element {
    Element {
        name: name.to_owned(),
        attrs: attrs
            .iter()
            .map(|(k, v)| ((*k).to_owned(), v.clone()))
            .collect(),
        ..Element::default()
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn write_element(el: &Element, depth: usize, out: &mut String) {
    let pad = "  ".repeat(depth);
    out.push_str(&pad);
    out.push('<');
    out.push_str(&el.name);
    for (k, v) in &el.attrs {
        out.push_str(&format!(" {k}=\"{}\"", escape(v)));
    }
    let text = el.text.trim();
    if el.children.is_empty() && text.is_empty() {
        out.push_str("/>\n");
        return;
    }
    out.push('>');
    if el.children.is_empty() {
        out.push_str(&escape(text));
    } else {
        out.push('\n');
        if !text.is_empty() {
            out.push_str(&format!("{pad}  {}\n", escape(text)));
        }
        for c in &el.children {
            write_element(c, depth + 1, out);
        }
        out.push_str(&pad);
    }
    out.push_str(&format!("</{}>\n", el.name));
}
