//! The `MarkerSet` of an OpenSim model (`.osim`, OpenSim 3 and 4 formats): each marker's
//! name, the body it is fixed to and its location in that body's frame (m), as OpenSim's
//! `Marker` component stores them (4.x: `socket_parent_frame` = `/bodyset/BODY`; 3.x: `body`).

use std::path::Path;

use crate::osim::{OsimError, parse_file};

/// One marker as written in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct OsimMarker {
    pub name: String,
    /// The parent body's name.
    pub body: String,
    /// Location in the body's frame (m).
    pub location: [f64; 3],
    /// Line of the marker's element.
    pub line: usize,
}

/// Reads the markers of an .osim file; a file without a `MarkerSet` gives an empty list.
pub fn read_markers(path: impl AsRef<Path>) -> Result<Vec<OsimMarker>, OsimError> {
    let path = path.as_ref();
    let root = parse_file(path)?;
    let mut found = Vec::new();
    root.find_all(
        &|e| e.name == "Marker" && e.attr("name").is_some(),
        &|e| e.name == "defaults",
        &mut found,
    );
    found
        .into_iter()
        .map(|el| {
            let name = el.attr("name").unwrap_or_default().to_owned();
            let bad = |message: &str| OsimError::Marker {
                path: path.to_path_buf(),
                line: el.line,
                marker: name.clone(),
                message: message.to_owned(),
            };
            let body = match (el.child("socket_parent_frame"), el.child("body")) {
                (Some(f), _) => f.text.trim().rsplit('/').next().unwrap_or("").to_owned(),
                (None, Some(b)) => b.text.trim().to_owned(),
                (None, None) => String::new(),
            };
            if body.is_empty() {
                return Err(bad("marker has no parent body"));
            }
            let location: Vec<f64> = el
                .child("location")
                .map(|l| l.text.split_whitespace().map(str::parse).collect())
                .transpose()
                .map_err(|_| bad("<location> is not three numbers"))?
                .unwrap_or_default();
            let location: [f64; 3] = location
                .try_into()
                .map_err(|_| bad("<location> is not three numbers"))?;
            Ok(OsimMarker {
                name,
                body,
                location,
                line: el.line,
            })
        })
        .collect()
}
