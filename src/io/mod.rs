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
    with_staging_lock(|held| write_atomic_held(held, path, bytes, overwrite))
}

/// [`write_atomic`] inside [`with_staging_lock`]: an interrupt waits until the file is in
/// place, or finds it staged.
pub(crate) fn write_atomic_held(
    held: &mut Vec<PathBuf>,
    path: &Path,
    bytes: &[u8],
    overwrite: bool,
) -> Result<(), IoError> {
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
    held.push(tmp.clone());
    let result = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    held.retain(|p| *p != tmp);
    result.map_err(io)
}

/// What a command has begun to write and not yet renamed into place (files or folders):
/// an interrupt removes them ([`remove_staging`]).
static STAGING: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn staging() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    STAGING.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `f`, which changes what is staged (creates staging files and folders, writes into
/// them, renames them into place), with the interrupt held off: an interrupt then finds every
/// output either staged, and removes it, or in place. `f` gets the registry of staging paths.
pub fn with_staging_lock<R>(f: impl FnOnce(&mut Vec<PathBuf>) -> R) -> R {
    let mut held = staging();
    f(&mut held)
}

/// Removes every registered staging path with its contents and exits with `code`, the lock
/// held to the end so that nothing is staged after the removal. For the SIGINT/SIGTERM
/// handler (`cli::run`).
pub fn remove_staging_and_exit(code: i32) -> ! {
    let held = staging();
    for p in held.iter() {
        let _ = std::fs::remove_dir_all(p).or_else(|_| std::fs::remove_file(p));
    }
    eprintln!("interrupted: removed {} unfinished output(s)", held.len());
    std::process::exit(code)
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
            with_staging_lock(|held| held.push(staging.clone()));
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
        with_staging_lock(|_| {
            for (staging, dest) in &self.files {
                std::fs::rename(staging, dest).map_err(|source| IoError::Io {
                    path: dest.clone(),
                    source,
                })?;
            }
            Ok::<(), IoError>(())
        })?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        with_staging_lock(|held| {
            for (staging, _) in &self.files {
                if !self.committed {
                    let _ = std::fs::remove_file(staging);
                }
                held.retain(|p| p != staging);
            }
        });
    }
}
