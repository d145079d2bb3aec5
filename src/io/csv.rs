//! Comma-separated tables with one header line: the reference and result files of the muscle
//! stage, and users' CSV data.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{IoError, write_atomic};

/// A CSV table: a header and rows of fields, all as text until a column is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub path: PathBuf,
    pub headers: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Reads a CSV file; every row must have as many fields as the header.
    pub fn read(path: impl AsRef<Path>) -> Result<Table, IoError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| IoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(IoError::Parse {
                path: path.into(),
                line: 1,
                message: "empty file".into(),
            });
        };
        let headers: Vec<String> = header.split(',').map(|s| s.trim().to_owned()).collect();
        if let Some((a, b)) = (0..headers.len())
            .flat_map(|b| (0..b).map(move |a| (a, b)))
            .find(|&(a, b)| headers[a] == headers[b])
        {
            return Err(IoError::Parse {
                path: path.into(),
                line: header_line(&text),
                message: format!(
                    "column `{}` appears twice (columns {} and {})",
                    headers[a],
                    a + 1,
                    b + 1
                ),
            });
        }
        let mut rows = Vec::new();
        for (i, line) in lines {
            let fields: Vec<String> = line.split(',').map(|s| s.trim().to_owned()).collect();
            if fields.len() != headers.len() {
                return Err(IoError::Parse {
                    path: path.into(),
                    line: i + 1,
                    message: format!("{} fields, the header has {}", fields.len(), headers.len()),
                });
            }
            rows.push(fields);
        }
        Ok(Table {
            path: path.to_path_buf(),
            headers,
            rows,
        })
    }

    /// Index of a column.
    pub fn column_index(&self, name: &str) -> Result<usize, IoError> {
        self.headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| IoError::MissingColumn {
                path: self.path.clone(),
                column: name.to_owned(),
            })
    }

    /// Row `r`'s value in column `c` as a number; the error names the line and column.
    pub fn number(&self, r: usize, c: usize) -> Result<f64, IoError> {
        let text = &self.rows[r][c];
        text.parse::<f64>().map_err(|_| IoError::Parse {
            path: self.path.clone(),
            line: r + 2,
            message: format!("column `{}`: `{text}` is not a number", self.headers[c]),
        })
    }

    /// A whole numeric column.
    pub fn numbers(&self, name: &str) -> Result<Vec<f64>, IoError> {
        let c = self.column_index(name)?;
        (0..self.rows.len()).map(|r| self.number(r, c)).collect()
    }
}

/// Writes a table of text fields atomically.
pub fn write(
    path: &Path,
    headers: &[&str],
    rows: impl IntoIterator<Item = Vec<String>>,
    overwrite: bool,
) -> Result<(), IoError> {
    let mut out = headers.join(",");
    out.push('\n');
    for row in rows {
        let _ = writeln!(out, "{}", row.join(","));
    }
    write_atomic(path, out.as_bytes(), overwrite)
}

/// A number as the shortest text that reads back to the same bits.
pub fn num(x: f64) -> String {
    format!("{x:?}")
}

/// The 1-based line of the first non-blank line (the header).
fn header_line(text: &str) -> usize {
    text.lines().position(|l| !l.trim().is_empty()).unwrap_or(0) + 1
}
