//! OpenSim Storage files (`.mot`, `.sto`): version 1 and version 4 headers, a time column and
//! named data columns.
//!
//! Layout, as OpenSim's `Storage` and `STOFileAdapter` write it: an optional name line, header
//! lines (`key=value`, e.g. `version=1`, `nRows`, `nColumns`, `inDegrees=yes`, `DataType`),
//! `endheader`, one tab-separated line of column labels (the first is `time`), then one row of
//! numbers per line. Values are kept as written: `in_degrees` says whether rotational columns are
//! in degrees, and the caller, who knows which columns are rotations, converts at the edge.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors reading or writing a Storage file; each names the file and, where it applies, the line
/// (1-based) and column label.
#[derive(Debug, thiserror::Error)]
pub enum StorageError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: no `endheader` line: not an OpenSim .mot/.sto file", path.display())]
    NoEndHeader { path: PathBuf },
    #[error("{}:{line}: no column labels after `endheader`", path.display())]
    NoLabels { path: PathBuf, line: usize },
    #[error("{}:{line}: first column is `{label}`, expected `time`", path.display())]
    NoTime {
        path: PathBuf,
        line: usize,
        label: String,
    },
    #[error("{}:{line}: {got} values, expected {expected} (one per column label)", path.display())]
    RowLength {
        path: PathBuf,
        line: usize,
        got: usize,
        expected: usize,
    },
    #[error("{}:{line}: column `{column}`: `{text}` is not a number", path.display())]
    NotANumber {
        path: PathBuf,
        line: usize,
        column: String,
        text: String,
    },
    #[error("{}:{line}: time {time} does not increase (previous row: {previous})", path.display())]
    TimeNotIncreasing {
        path: PathBuf,
        line: usize,
        time: f64,
        previous: f64,
    },
    #[error("{}: header says {header}={expected} but the file has {got}", path.display())]
    HeaderMismatch {
        path: PathBuf,
        header: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{}: duplicate column label `{label}`", path.display())]
    DuplicateLabel { path: PathBuf, label: String },
    #[error("{}:{line}: column `{column}`: `{text}` is not a finite number", path.display())]
    NotFinite {
        path: PathBuf,
        line: usize,
        column: String,
        text: String,
    },
    #[error("{}: `inDegrees={value}`: expected yes or no", path.display())]
    InDegrees { path: PathBuf, value: String },
}

/// A table of time-stamped named columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Storage {
    /// The name line (v1 files), e.g. `Coordinates`.
    pub name: String,
    /// Header `key=value` pairs, in file order of keys (sorted).
    pub header: BTreeMap<String, String>,
    /// Data column labels, without `time`.
    pub labels: Vec<String>,
    /// Time stamps (s), strictly increasing.
    pub time: Vec<f64>,
    /// One vector per label, each as long as `time`.
    pub columns: Vec<Vec<f64>>,
}

impl Storage {
    /// Whether the header declares rotational values in degrees (`inDegrees=yes`).
    pub fn in_degrees(&self) -> Option<bool> {
        self.header
            .get("inDegrees")
            .map(|v| v.trim().eq_ignore_ascii_case("yes"))
    }

    /// The column named `label`.
    pub fn column(&self, label: &str) -> Option<&[f64]> {
        self.labels
            .iter()
            .position(|l| l == label)
            .map(|i| self.columns[i].as_slice())
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Reads a `.mot` or `.sto` file.
    pub fn read(path: impl AsRef<Path>) -> Result<Storage, StorageError> {
        Storage::read_checked(path.as_ref(), false)
    }

    /// Reads a `.mot` or `.sto` file whose every value must be finite (kinematics, activations;
    /// force plates leave NaN where nothing stands on them, so they are read with
    /// [`Storage::read`]).
    pub fn read_finite(path: impl AsRef<Path>) -> Result<Storage, StorageError> {
        Storage::read_checked(path.as_ref(), true)
    }

    fn read_checked(path: &Path, finite: bool) -> Result<Storage, StorageError> {
        let text = fs::read_to_string(path).map_err(|source| StorageError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Storage::parse_checked(&text, path, finite)
    }

    /// Parses Storage text; `path` only names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Storage, StorageError> {
        Storage::parse_checked(text, path, false)
    }

    fn parse_checked(text: &str, path: &Path, finite: bool) -> Result<Storage, StorageError> {
        let p = || path.to_path_buf();
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let mut name = String::new();
        let mut header = BTreeMap::new();
        let mut found_end = false;
        for (n, raw) in lines.by_ref() {
            let line = raw.trim();
            if line == "endheader" {
                found_end = true;
                break;
            }
            if let Some((k, v)) = line.split_once('=') {
                header.insert(k.trim().to_owned(), v.trim().to_owned());
            } else if n == 1 {
                name = line.to_owned();
            }
        }
        if !found_end {
            return Err(StorageError::NoEndHeader { path: p() });
        }
        if let Some(v) = header.get("inDegrees")
            && !["yes", "no"].iter().any(|w| v.eq_ignore_ascii_case(w))
        {
            return Err(StorageError::InDegrees {
                path: p(),
                value: v.clone(),
            });
        }
        let (label_line, labels_raw) = lines
            .by_ref()
            .find(|(_, l)| !l.trim().is_empty())
            .ok_or(StorageError::NoLabels { path: p(), line: 0 })?;
        let split: Vec<&str> = if labels_raw.contains('\t') {
            labels_raw
                .split('\t')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .collect()
        } else {
            labels_raw.split_whitespace().collect()
        };
        let Some((&first, rest)) = split.split_first() else {
            return Err(StorageError::NoLabels {
                path: p(),
                line: label_line,
            });
        };
        if !first.eq_ignore_ascii_case("time") {
            return Err(StorageError::NoTime {
                path: p(),
                line: label_line,
                label: first.into(),
            });
        }
        let labels: Vec<String> = rest.iter().map(|s| s.to_string()).collect();
        for (i, l) in labels.iter().enumerate() {
            if labels[..i].contains(l) {
                return Err(StorageError::DuplicateLabel {
                    path: p(),
                    label: l.clone(),
                });
            }
        }
        let ncol = labels.len() + 1;
        let mut time = Vec::new();
        let mut columns = vec![Vec::new(); labels.len()];
        for (n, raw) in lines {
            if raw.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = raw.split_whitespace().collect();
            if fields.len() != ncol {
                return Err(StorageError::RowLength {
                    path: p(),
                    line: n,
                    got: fields.len(),
                    expected: ncol,
                });
            }
            for (c, f) in fields.iter().enumerate() {
                let v: f64 = f.parse().map_err(|_| StorageError::NotANumber {
                    path: p(),
                    line: n,
                    column: if c == 0 {
                        "time".into()
                    } else {
                        labels[c - 1].clone()
                    },
                    text: f.to_string(),
                })?;
                if c == 0 {
                    // NaN times are refused too: `v > prev` is false for them.
                    if let Some(&prev) = time.last()
                        && v.partial_cmp(&prev) != Some(std::cmp::Ordering::Greater)
                    {
                        return Err(StorageError::TimeNotIncreasing {
                            path: p(),
                            line: n,
                            time: v,
                            previous: prev,
                        });
                    }
                    time.push(v);
                } else {
                    if finite && !v.is_finite() {
                        return Err(StorageError::NotFinite {
                            path: p(),
                            line: n,
                            column: labels[c - 1].clone(),
                            text: f.to_string(),
                        });
                    }
                    columns[c - 1].push(v);
                }
            }
        }
        let check = |key: &'static str, got: usize| -> Result<(), StorageError> {
            match header
                .get(key)
                .and_then(|v: &String| v.parse::<usize>().ok())
            {
                Some(expected) if expected != got => Err(StorageError::HeaderMismatch {
                    path: p(),
                    header: key,
                    expected,
                    got,
                }),
                _ => Ok(()),
            }
        };
        check("nRows", time.len())?;
        check("nColumns", ncol)?;
        Ok(Storage {
            name,
            header,
            labels,
            time,
            columns,
        })
    }

    /// The file's text, as [`Storage::write`] writes it (version-1 header, tab-separated,
    /// shortest round-trip numbers).
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        out.push_str(if self.name.is_empty() {
            "musclebench"
        } else {
            &self.name
        });
        out.push('\n');
        let mut header = self.header.clone();
        header.insert("version".into(), "1".into());
        header.insert("nRows".into(), self.time.len().to_string());
        header.insert("nColumns".into(), (self.labels.len() + 1).to_string());
        for (k, v) in &header {
            out.push_str(&format!("{k}={v}\n"));
        }
        out.push_str("endheader\ntime");
        for l in &self.labels {
            out.push('\t');
            out.push_str(l);
        }
        out.push('\n');
        for (r, t) in self.time.iter().enumerate() {
            // Shortest round-trip representation: reading back gives the same bits.
            out.push_str(&format!("{t:?}"));
            for c in &self.columns {
                out.push_str(&format!("\t{:?}", c[r]));
            }
            out.push('\n');
        }
        out
    }

    /// Writes a version-1 Storage file atomically (temporary file, then rename), refusing to
    /// replace an existing file unless `overwrite` is set.
    pub fn write(&self, path: impl AsRef<Path>, overwrite: bool) -> Result<(), StorageError> {
        let path = path.as_ref();
        let io = |source| StorageError::Io {
            path: path.to_path_buf(),
            source,
        };
        if !overwrite && path.exists() {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "exists; not overwritten",
            )));
        }
        let out = self.to_text();
        let tmp = path.with_extension(format!("tmp-{}", std::process::id()));
        let result = fs::File::create(&tmp)
            .and_then(|mut f| f.write_all(out.as_bytes()).and_then(|()| f.sync_all()))
            .and_then(|()| fs::rename(&tmp, path));
        if result.is_err() {
            let _ = fs::remove_file(&tmp);
        }
        result.map_err(io)
    }
}
