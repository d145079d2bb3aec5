//! A small XML tree over quick-xml, with the line of every element, for OpenSim files.
//!
//! OpenSim writes element names such as `HuntCrossleyForce::ContactParametersSet`, which
//! namespace-aware parsers reject; this reader treats names as plain text.

use std::path::{Path, PathBuf};

use quick_xml::events::Event;

/// An element with its attributes, text and children.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub text: String,
    pub children: Vec<Element>,
    /// 1-based line of the start tag.
    pub line: usize,
}

/// A malformed or truncated XML file.
#[derive(Debug, thiserror::Error)]
#[error("{}:{line}: {message}", path.display())]
pub struct XmlError {
    pub path: PathBuf,
    pub line: usize,
    pub message: String,
}

impl Element {
    /// The attribute `key`.
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
    /// The first child named `name`.
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }
    /// All descendants (depth first, document order) for which `keep` holds, not descending
    /// into elements for which `skip` holds.
    pub fn find_all<'a>(
        &'a self,
        keep: &dyn Fn(&Element) -> bool,
        skip: &dyn Fn(&Element) -> bool,
        out: &mut Vec<&'a Element>,
    ) {
        for c in &self.children {
            if skip(c) {
                continue;
            }
            if keep(c) {
                out.push(c);
            }
            c.find_all(keep, skip, out);
        }
    }
}

/// Parses XML text; `path` names the file in errors.
pub fn parse(text: &str, path: &Path) -> Result<Element, XmlError> {
    // Line starts, so a byte offset maps to its line by binary search.
    let starts: Vec<usize> = std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect();
    let line_of = |pos: usize| starts.partition_point(|&s| s <= pos.min(text.len()));
    let err = |pos: usize, message: String| XmlError {
        path: path.to_path_buf(),
        line: line_of(pos),
        message,
    };
    let mut reader = quick_xml::Reader::from_str(text);
    let mut stack: Vec<Element> = vec![Element::default()];
    loop {
        let pos = reader.buffer_position() as usize;
        let event = reader
            .read_event()
            .map_err(|e| err(reader.error_position() as usize, e.to_string()))?;
        let (start, empty) = match &event {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            _ => (None, false),
        };
        if let Some(e) = start {
            {
                let mut el = Element {
                    name: e.name().as_ref().to_owned(),
                    line: line_of(pos),
                    ..Element::default()
                };
                for a in e.attributes() {
                    let a = a.map_err(|x| err(pos, x.to_string()))?;
                    el.attrs
                        .push((a.key.as_ref().to_owned(), a.value.to_string()));
                }
                if empty {
                    stack.last_mut().expect("root").children.push(el);
                } else {
                    stack.push(el);
                }
            }
            continue;
        }
        match event {
            Event::End(e) => {
                let name = e.name().as_ref().to_owned();
                if stack.len() < 2 {
                    return Err(err(pos, format!("unexpected </{name}>")));
                }
                let el = stack.pop().expect("checked");
                if el.name != name {
                    return Err(err(
                        pos,
                        format!(
                            "</{name}> closes <{}> (opened on line {})",
                            el.name, el.line
                        ),
                    ));
                }
                stack.last_mut().expect("checked").children.push(el);
            }
            Event::Text(t) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(&t.xml10_content());
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if stack.len() != 1 {
        let open = stack.last().expect("non-empty");
        return Err(err(
            text.len(),
            format!(
                "file ends inside <{}> (opened on line {})",
                open.name, open.line
            ),
        ));
    }
    let root = stack.pop().expect("root");
    root.children
        .into_iter()
        .next()
        .ok_or_else(|| err(0, "no root element".into()))
}
