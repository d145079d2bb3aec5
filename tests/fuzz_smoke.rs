//! A short run of every fuzz target (tests/fuzz_targets): a few thousand mutated real files
//! and random inputs each, none of which may panic. The 10^6-input runs are
//! `cargo bench --bench fuzz` (docs/performance.md).

mod fuzz_targets;

#[test]
fn no_reader_panics_on_mutated_real_files_or_random_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let c3d = musclebench::models::cache_dir().join("gaitalytics-0.2.2-c3d/treadmill_events.c3d");
    let targets = fuzz_targets::targets(dir.path(), c3d.is_file().then_some(c3d.as_path()));
    let mut failures = Vec::new();
    for t in &targets {
        match fuzz_targets::run(t, dir.path(), 1500) {
            Ok(r) => assert!(r.cases == 1500 && r.slowest <= r.elapsed, "{}", t.name),
            Err(e) => failures.push(e),
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
