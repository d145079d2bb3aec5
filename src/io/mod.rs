//! File formats at the edges of the pipeline, and the rule every writer follows: write a
//! temporary file beside the target, then rename, and never replace an existing file unless
//! asked to.

pub mod c3d;
pub mod csv;
pub mod falisse2019;
pub mod gaitdata;
pub mod hfd;
pub mod npz;
pub mod perry_burnfield;
pub mod schwartz2008;

use std::path::{Path, PathBuf};

/// Errors reading or writing files; each names the file, and the line or column where one
/// applies.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: already exists; not overwritten (use --force to replace it)", .0.display())]
    Exists(PathBuf),
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{}: no column `{column}`", path.display())]
    MissingColumn { path: PathBuf, column: String },
}

/// Writes `bytes` to `path` atomically (temporary sibling, then rename). Refuses to replace an
/// existing file unless `overwrite`.
pub fn write_atomic(path: &Path, bytes: &[u8], overwrite: bool) -> Result<(), IoError> {
    use std::io::Write;
    if !overwrite && path.exists() {
        return Err(IoError::Exists(path.to_path_buf()));
    }
    let io = |source| IoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let result = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Files one command writes together: each is written to a staging name beside its
/// destination ([`Staged::path`]), and [`Staged::commit`] renames them all into place once all
/// were written. Dropped uncommitted, it removes what it staged, so a failure part-way leaves
/// none of the outputs.
pub struct Staged {
    /// (staging path, destination).
    files: Vec<(PathBuf, PathBuf)>,
    committed: bool,
}

impl Staged {
    /// Stages `destinations`: each must be new (unless `overwrite`) in a folder that exists,
    /// checked before anything is written.
    pub fn new(destinations: &[&Path], overwrite: bool) -> Result<Staged, IoError> {
        let mut files = Vec::new();
        for &dest in destinations {
            if !overwrite && dest.exists() {
                return Err(IoError::Exists(dest.to_path_buf()));
            }
            let parent = match dest.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            if !parent.is_dir() {
                return Err(IoError::Io {
                    path: dest.to_path_buf(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        format!("its folder {} does not exist", parent.display()),
                    ),
                });
            }
            let name = dest
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let staging = dest.with_file_name(format!(".{name}.staged-{}", std::process::id()));
            files.push((staging, dest.to_path_buf()));
        }
        Ok(Staged {
            files,
            committed: false,
        })
    }

    /// Where to write `destination` until the commit.
    pub fn path(&self, destination: &Path) -> &Path {
        self.files
            .iter()
            .find(|(_, d)| d == destination)
            .map(|(s, _)| s.as_path())
            .expect("a staged destination")
    }

    /// Renames every staged file into place.
    pub fn commit(mut self) -> Result<(), IoError> {
        for (staging, dest) in &self.files {
            std::fs::rename(staging, dest).map_err(|source| IoError::Io {
                path: dest.clone(),
                source,
            })?;
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            for (staging, _) in &self.files {
                let _ = std::fs::remove_file(staging);
            }
        }
    }
}
