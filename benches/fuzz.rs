//! Property-based fuzzing of every reader (`cargo bench --bench fuzz [-- --cases N]`, N
//! default 10^6 per target): mutated real files and random bytes (tests/fuzz_targets), each
//! input's reader required not to panic. Prints each target's count, time and slowest input.

#[path = "../tests/fuzz_targets/mod.rs"]
mod fuzz_targets;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cases: u32 = args
        .iter()
        .position(|a| a == "--cases")
        .and_then(|i| args.get(i + 1))
        .map_or(1_000_000, |n| n.parse().expect("--cases N"));
    let dir = tempfile::tempdir().unwrap();
    let c3d = musclebench::models::cache_dir().join("gaitalytics-0.2.2-c3d/treadmill_events.c3d");
    if !c3d.is_file() {
        eprintln!(
            "note: {} not provisioned (run the tests once): C3D skipped",
            c3d.display()
        );
    }
    // Panics are what is counted, not printed input by input.
    std::panic::set_hook(Box::new(|_| {}));
    // Two workers take the targets in turn (the machine's two cores).
    let targets = fuzz_targets::targets(dir.path(), c3d.is_file().then_some(c3d.as_path()));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let lines = std::sync::Mutex::new(vec![String::new(); targets.len()]);
    let failed = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(t) = targets.get(i) else { break };
                    let line = match fuzz_targets::run(t, dir.path(), cases) {
                        Ok(r) => format!(
                            "{:<24} {:>9} inputs in {:>7.1} s ({:>6.1} us each), slowest {:.1} ms, no panic",
                            t.name,
                            r.cases,
                            r.elapsed.as_secs_f64(),
                            1e6 * r.elapsed.as_secs_f64() / f64::from(r.cases),
                            1e3 * r.slowest.as_secs_f64()
                        ),
                        Err(e) => {
                            failed.store(true, std::sync::atomic::Ordering::SeqCst);
                            e.lines().take(3).collect::<Vec<_>>().join(" ")
                        }
                    };
                    eprintln!("{line}");
                    lines.lock().unwrap()[i] = line;
                }
            });
        }
    });
    println!("fuzzing, {cases} inputs per target:");
    for l in lines.into_inner().unwrap() {
        println!("{l}");
    }
    if failed.into_inner() {
        std::process::exit(1);
    }
}
