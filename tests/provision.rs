//! Provisioning's error paths, on a synthetic wheel built by the test (`synthetic_fakepkg`) and
//! served offline through a wheelhouse, so no network is used.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};

use musclebench::provision::{self, Pinned, Pip, ProvisionError};

const NAME: &str = "synthetic_fakepkg-1.0-py3-none-any.whl";

/// Writes a minimal valid wheel (package, METADATA, WHEEL) and returns its path.
fn synthetic_wheel(dir: &Path) -> PathBuf {
    let path = dir.join(NAME);
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    let files = [
        ("synthetic_fakepkg/__init__.py", "X = 1\n"),
        ("synthetic_fakepkg/data/model.xml", "<mujoco/>\n"),
        (
            "synthetic_fakepkg-1.0.dist-info/METADATA",
            "Metadata-Version: 2.1\nName: synthetic_fakepkg\nVersion: 1.0\n",
        ),
        (
            "synthetic_fakepkg-1.0.dist-info/WHEEL",
            "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
        ),
        ("synthetic_fakepkg-1.0.dist-info/RECORD", ""),
    ];
    for (name, body) in files {
        zip.start_file(name, opts).unwrap();
        zip.write_all(body.as_bytes()).unwrap();
    }
    zip.finish().unwrap();
    path
}

fn pinned(sha: &'static str) -> Pinned {
    Pinned {
        requirement: "synthetic_fakepkg==1.0",
        filename: NAME,
        sha256: sha,
        pip_args: &["--only-binary=:all:"],
    }
}

fn leak(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}

fn offline(house: &Path) -> Pip {
    Pip {
        python: OsString::from("python3"),
        wheelhouse: Some(house.to_path_buf()),
    }
}

#[test]
fn fetches_verifies_and_unpacks() {
    let house = tempfile::tempdir().unwrap();
    let cache = tempfile::tempdir().unwrap();
    let sha = leak(provision::sha256_file(&synthetic_wheel(house.path())).unwrap());
    let dest = provision::provision(
        &pinned(sha),
        &provision::under("synthetic_fakepkg"),
        "fakepkg",
        cache.path(),
        &offline(house.path()),
    )
    .unwrap();
    assert_eq!(
        std::fs::read_to_string(dest.join("data/model.xml")).unwrap(),
        "<mujoco/>\n"
    );
    assert!(cache.path().join("files").join(NAME).is_file());
}

#[test]
fn wrong_checksum_is_refused_and_not_cached() {
    let house = tempfile::tempdir().unwrap();
    let cache = tempfile::tempdir().unwrap();
    synthetic_wheel(house.path());
    let bogus = "0000000000000000000000000000000000000000000000000000000000000000";
    let err = provision::fetch(&pinned(bogus), cache.path(), &offline(house.path())).unwrap_err();
    assert!(matches!(err, ProvisionError::Checksum { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("checksum mismatch") && msg.contains(NAME) && msg.contains(bogus),
        "{msg}"
    );
    assert!(!cache.path().join("files").join(NAME).exists());
    // Nothing half-written is left beside the cache either.
    let left: Vec<_> = std::fs::read_dir(cache.path().join("files"))
        .unwrap()
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn corrupt_cache_entry_is_replaced() {
    let house = tempfile::tempdir().unwrap();
    let cache = tempfile::tempdir().unwrap();
    let sha = leak(provision::sha256_file(&synthetic_wheel(house.path())).unwrap());
    std::fs::create_dir_all(cache.path().join("files")).unwrap();
    std::fs::write(cache.path().join("files").join(NAME), b"truncated").unwrap();
    let file = provision::fetch(&pinned(sha), cache.path(), &offline(house.path())).unwrap();
    assert_eq!(provision::sha256_file(&file).unwrap(), sha);
}

#[test]
fn missing_python_is_a_clear_error() {
    let cache = tempfile::tempdir().unwrap();
    let pip = Pip {
        python: OsString::from("/nonexistent/python3"),
        wheelhouse: None,
    };
    let err = provision::fetch(&pinned("00"), cache.path(), &pip).unwrap_err();
    assert!(matches!(err, ProvisionError::Python { .. }), "{err}");
    assert!(err.to_string().contains("/nonexistent/python3"), "{err}");
}

#[test]
fn failed_download_names_the_requirement() {
    let house = tempfile::tempdir().unwrap(); // empty: nothing to find
    let cache = tempfile::tempdir().unwrap();
    let err = provision::fetch(&pinned("00"), cache.path(), &offline(house.path())).unwrap_err();
    assert!(matches!(err, ProvisionError::Download { .. }), "{err}");
    assert!(err.to_string().contains("synthetic_fakepkg==1.0"), "{err}");
}

#[test]
fn unpack_rejects_a_non_zip() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("not-a-wheel.whl");
    std::fs::write(&fake, b"plain text").unwrap();
    let err =
        provision::unpack_zip(&fake, &provision::under("x"), &dir.path().join("out")).unwrap_err();
    assert!(matches!(err, ProvisionError::Archive { .. }), "{err}");
    assert!(!dir.path().join("out").exists());
}

#[test]
fn pinned_files_match_their_checksums_in_the_cache() {
    // build.rs provisioned these; their cached copies must still hash to the pins.
    let files = musclebench::models::cache_dir().join("files");
    let mut pins = vec![provision::MUSCLEMIMIC_MODELS_WHEEL];
    // With the documented override the build links the user's own libmujoco instead.
    if std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR").is_none() {
        pins.push(provision::MUJOCO_WHEEL);
    }
    for p in pins {
        let path = files.join(p.filename);
        assert_eq!(
            provision::sha256_file(&path).unwrap(),
            p.sha256,
            "{}",
            path.display()
        );
    }
}

#[test]
fn unpack_rejects_a_non_tar_gz() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("not-an-sdist.tar.gz");
    std::fs::write(&fake, b"plain text").unwrap();
    let err = provision::unpack_tar_gz(&fake, &provision::under("x"), &dir.path().join("out"))
        .unwrap_err();
    assert!(matches!(err, ProvisionError::Archive { .. }), "{err}");
    assert!(err.to_string().contains("not-an-sdist.tar.gz"), "{err}");
    assert!(!dir.path().join("out").exists());
}
