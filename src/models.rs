//! Provisioned models, reachable by stable names.
//!
//! `build.rs` unpacks the pinned `musclemimic_models==1.0.6` wheel into the repo's `.cache/`;
//! [`myofullbody`] and [`resolve`] find files there. A model argument on the command line is
//! either one of [`NAMES`], a path to an MJCF file, or an OpenSim .osim, converted
//! (`mjcf from-osim`) on first use and cached by content. The MM240 models are built from their
//! recipes (`mjcf/recipes/`) on first use and cached.

use std::path::{Path, PathBuf};

/// Names that [`resolve`] accepts in place of a path.
pub const NAMES: &[&str] = &["myofullbody", "mm240-3d", "mm240-2d"];

/// Errors locating a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{}: model file missing from the provisioned cache; rebuild (cargo build) to restore it", .0.display())]
    NotProvisioned(PathBuf),
    #[error("building model {0}: {1}")]
    Build(String, String),
    #[error("`{0}` is neither a model name ({names}) nor an existing MJCF or .osim file", names = NAMES.join(", "))]
    Unknown(String),
}

/// Folder of the unpacked `musclemimic_models` package.
pub fn musclemimic_models_dir() -> PathBuf {
    PathBuf::from(env!("MUSCLEBENCH_MUSCLEMIMIC_MODELS"))
}

/// The repo's cache of provisioned files (see [`crate::provision`]).
pub fn cache_dir() -> PathBuf {
    PathBuf::from(env!("MUSCLEBENCH_CACHE_DIR"))
}

fn provisioned(rel: &str) -> Result<PathBuf, ModelError> {
    let path = musclemimic_models_dir().join(rel);
    if path.is_file() {
        Ok(path)
    } else {
        Err(ModelError::NotProvisioned(path))
    }
}

/// MuscleMimic's MyoFullBody: 416 muscles, nq 129, nv 128.
pub fn myofullbody() -> Result<PathBuf, ModelError> {
    provisioned("model/body/myofullbody.xml")
}

/// A model name from [`NAMES`] or a path to an existing file.
pub fn resolve(name_or_path: &str) -> Result<PathBuf, ModelError> {
    match name_or_path {
        "myofullbody" => myofullbody(),
        // Derived models are built from their recipes on first use and cached.
        name @ ("mm240-3d" | "mm240-2d") => crate::mjcf::recipe::built(name)
            .map_err(|e| ModelError::Build(name.to_owned(), e.to_string())),
        other if Path::new(other).is_file() && other.to_ascii_lowercase().ends_with(".osim") => {
            converted(Path::new(other))
        }
        other if Path::new(other).is_file() => Ok(PathBuf::from(other)),
        other => Err(ModelError::Unknown(other.to_owned())),
    }
}

/// An OpenSim model converted to MJCF, cached under its content's and the converter's hashes (with its
/// `.muscles.json` sidecar next to it).
pub fn converted(osim: &Path) -> Result<PathBuf, ModelError> {
    // One conversion at a time in a process (threads share the temporary file names).
    static CONVERTING: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = CONVERTING.lock().unwrap_or_else(|e| e.into_inner());
    let build = |e: String| ModelError::Build(osim.display().to_string(), e);
    let hash = crate::provision::sha256_file(osim).map_err(|e| build(e.to_string()))?;
    let stem = osim.file_stem().and_then(|s| s.to_str()).unwrap_or("model");
    let dir = cache_dir().join("models");
    // The converter's code hash (build.rs) keys it too, so a code change converts anew.
    let out = dir.join(format!(
        "{stem}-osim-{}-{}.xml",
        &hash[..16],
        env!("MUSCLEBENCH_EDIT_CODE_HASH")
    ));
    if out.is_file() {
        return Ok(out);
    }
    std::fs::create_dir_all(&dir).map_err(|e| build(e.to_string()))?;
    let c = crate::mjcf::from_osim::from_osim(osim).map_err(|e| build(e.to_string()))?;
    let sidecar = crate::mjcf::from_osim::sidecar_path(&out);
    let json = crate::mjcf::from_osim::muscles_json(&c.osim);
    crate::io::write_atomic(&sidecar, json.as_bytes(), true).map_err(|e| build(e.to_string()))?;
    crate::io::write_atomic(&out, c.doc.to_xml().as_bytes(), true)
        .map_err(|e| build(e.to_string()))?;
    // Conversions of this file by older converter code are stale.
    let prefix = format!("{stem}-osim-{}-", &hash[..16]);
    let current = out.file_stem().map(|f| f.to_string_lossy().into_owned());
    for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let stale = name.starts_with(&prefix)
            && current
                .as_deref()
                .is_some_and(|c| !name.starts_with(&format!("{c}.")));
        if stale {
            let _ = std::fs::remove_file(e.path());
        }
    }
    Ok(out)
}
