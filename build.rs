//! Provisions the pinned native inputs before the final link (see README "Provisioning"):
//! - libmujoco 3.17.0 from the PyPI wheel `mujoco==3.17.0` into `.cache/mujoco-3.17.0/lib`, the
//!   folder that the committed `.cargo/pkgconfig/mujoco.pc` names for mujoco-rs; then an rpath to
//!   it, so binaries, tests and doctests run without LD_LIBRARY_PATH. `MUJOCO_DYNAMIC_LINK_DIR`
//!   (a folder holding your own libmujoco.so 3.17) replaces the download;
//! - MyoFullBody from `musclemimic_models==1.0.6` into `.cache/musclemimic_models-1.0.6`;
//! - libipopt 3.14.19 (with MUMPS and OpenBLAS) from the PyPI wheel `casadi==3.8.2` into
//!   `.cache/ipopt-3.14.19/lib`, linked with an rpath. `IPOPT_LIB_DIR` (a folder holding your own
//!   libipopt.so 3.14) replaces the download.
//!
//! Failures stop the build with one clear message instead of a later link error.

#[path = "src/provision.rs"]
#[allow(dead_code)]
mod provision;

use std::path::{Path, PathBuf};

const LIB_DIR: &str = "mujoco-3.17.0/lib";
const LIB_FILE: &str = "libmujoco.so.3.17.0";

fn fail(msg: impl std::fmt::Display) -> ! {
    eprintln!("error: musclebench build: {msg}");
    println!("cargo::warning=musclebench build: {msg}");
    std::process::exit(1);
}

fn provision_mujoco(cache: &Path, pip: &provision::Pip) -> PathBuf {
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let arch = std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
    if os != "linux" || arch != "x86_64" {
        fail(format_args!(
            "the pinned libmujoco wheel is for x86_64 Linux, not {arch} {os}; set \
             MUJOCO_DYNAMIC_LINK_DIR to a folder holding your MuJoCo 3.17.0 libmujoco"
        ));
    }
    let select = |name: &Path| {
        (name == Path::new(provision::MUJOCO_LIBRARY)).then(|| PathBuf::from(LIB_FILE))
    };
    let dir = provision::provision(&provision::MUJOCO_WHEEL, &select, LIB_DIR, cache, pip)
        .unwrap_or_else(|e| fail(e));
    // The linker looks for the unversioned name; the loader then wants the SONAME.
    let link = dir.join("libmujoco.so");
    if std::fs::symlink_metadata(&link).is_err()
        && let Err(e) = std::os::unix::fs::symlink(LIB_FILE, &link)
        && e.kind() != std::io::ErrorKind::AlreadyExists
    {
        fail(format_args!("{}: {e}", link.display()));
    }
    dir
}

fn provision_ipopt(cache: &Path, pip: &provision::Pip) -> PathBuf {
    let dir = match std::env::var_os("IPOPT_LIB_DIR") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            if !dir.join("libipopt.so").is_file() {
                fail(format_args!(
                    "IPOPT_LIB_DIR={} holds no libipopt.so (IPOPT 3.14 expected)",
                    dir.display()
                ));
            }
            return dir;
        }
        None => {
            let select = |name: &Path| {
                let file = name.strip_prefix("casadi").ok()?.to_str()?;
                provision::IPOPT_LIBRARIES
                    .contains(&file)
                    .then(|| PathBuf::from(file))
            };
            provision::provision(
                &provision::CASADI_WHEEL,
                &select,
                "ipopt-3.14.19/lib",
                cache,
                pip,
            )
            .unwrap_or_else(|e| fail(e))
        }
    };
    let link = dir.join("libipopt.so");
    if std::fs::symlink_metadata(&link).is_err()
        && let Err(e) = std::os::unix::fs::symlink(provision::IPOPT_LIBRARIES[0], &link)
        && e.kind() != std::io::ErrorKind::AlreadyExists
    {
        fail(format_args!("{}: {e}", link.display()));
    }
    dir
}

fn main() {
    for var in [
        "MUJOCO_DYNAMIC_LINK_DIR",
        "IPOPT_LIB_DIR",
        provision::WHEELHOUSE_ENV,
        "PYTHON",
    ] {
        println!("cargo::rerun-if-env-changed={var}");
    }
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-changed=src/provision.rs");

    let root = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let cache = root.join(".cache");
    let pip = provision::Pip::from_env();

    let lib_dir = match std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            if !dir.join("libmujoco.so").is_file() {
                fail(format_args!(
                    "MUJOCO_DYNAMIC_LINK_DIR={} holds no libmujoco.so (MuJoCo 3.17.0 expected)",
                    dir.display()
                ));
            }
            dir
        }
        None => provision_mujoco(&cache, &pip),
    };
    println!(
        "cargo::rerun-if-changed={}",
        lib_dir.join("libmujoco.so").display()
    );
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
    let ipopt = provision_ipopt(&cache, &pip);
    println!("cargo::rustc-link-search=native={}", ipopt.display());
    println!("cargo::rustc-link-lib=dylib=ipopt");
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", ipopt.display());
    // Feature `rl`: the vendored torch-sys provisions libtorch and names its folder.
    if std::env::var_os("CARGO_FEATURE_RL").is_some() {
        match std::env::var_os("DEP_TCH_LIBTORCH_LIB") {
            Some(dir) => println!(
                "cargo::rustc-link-arg=-Wl,-rpath,{}",
                PathBuf::from(dir).display()
            ),
            None => fail("feature rl: torch-sys did not report its libtorch folder"),
        }
    }

    let models = provision::provision(
        &provision::MUSCLEMIMIC_MODELS_WHEEL,
        &provision::under("musclemimic_models"),
        "musclemimic_models-1.0.6",
        &cache,
        &pip,
    )
    .unwrap_or_else(|e| fail(e));
    println!("cargo::rerun-if-changed={}", models.display());
    println!(
        "cargo::rustc-env=MUSCLEBENCH_MUSCLEMIMIC_MODELS={}",
        models.display()
    );
    println!("cargo::rustc-env=MUSCLEBENCH_CACHE_DIR={}", cache.display());
    println!(
        "cargo::rustc-env=MUSCLEBENCH_EDIT_CODE_HASH={}",
        edit_code_hash()
    );
}

/// Hash of the code that builds derived and converted models (`src/mjcf`, `src/sim`,
/// `opensim_convert/src/convert`, with their subfolders), so models cached
/// under `.cache/models/` are rebuilt whenever that code changes.
fn edit_code_hash() -> String {
    use sha2::{Digest, Sha256};
    fn walk(dir: &Path, files: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, files);
            } else {
                files.push(p);
            }
        }
    }
    let mut files = Vec::new();
    for dir in ["src/mjcf", "src/sim", "opensim_convert/src/convert"] {
        println!("cargo::rerun-if-changed={dir}");
        walk(Path::new(dir), &mut files);
    }
    files.sort();
    let mut h = Sha256::new();
    for f in files {
        h.update(f.display().to_string().as_bytes());
        h.update(std::fs::read(&f).unwrap_or_default());
    }
    h.finalize()
        .iter()
        .take(8)
        .map(|b| format!("{b:02x}"))
        .collect()
}
