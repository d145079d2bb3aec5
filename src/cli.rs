//! What the binaries share: one-line errors and exit codes.

use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

/// Set by the SIGINT/SIGTERM handler before it removes the staged outputs.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Runs a binary's body and turns an error into one line on stderr (`error: ...` with its chain
/// of causes, no backtrace) and exit code 1. A closed stdout (`| head`) ends the program quietly,
/// as it ends other Unix tools, instead of a panic inside `println!`.
pub fn run(body: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    // SAFETY: restoring the default action of SIGPIPE, which Rust's runtime ignores, before
    // any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // SIGINT and SIGTERM remove what was being written (staged files and folders) and exit
    // 130, as an interrupted shell command does; nothing half-written is left behind.
    let _ = ctrlc::set_handler(|| {
        INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
        crate::io::remove_staging_and_exit(130);
    });
    let result = body();
    if INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst) {
        // The body failed because the handler took its staging away: the handler exits.
        loop {
            std::thread::park();
        }
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The chain of causes, each once: typed errors often quote their source already.
            let mut line = e.to_string();
            for cause in e.chain().skip(1) {
                let c = cause.to_string();
                if !line.contains(&c) {
                    line.push_str(": ");
                    line.push_str(&c);
                }
            }
            eprintln!("error: {line}");
            ExitCode::FAILURE
        }
    }
}

/// The error for a command whose stage has not landed yet: it names the command and the issue
/// that tracks it.
pub fn not_built(command: &str, issue: u32) -> anyhow::Result<()> {
    anyhow::bail!("`{command}` is not built yet (tracked in issue #{issue})")
}

/// The largest count a user can set (cycles, frames, threads): bounded before anything is
/// allocated or looped.
pub const MAX_COUNT: usize = 10_000;

/// A count option: an integer from 1 to [`MAX_COUNT`].
pub fn count(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if (1..=MAX_COUNT).contains(&n) => Ok(n),
        _ => Err(format!(
            "expected a whole number from 1 to {MAX_COUNT}, got `{s}`"
        )),
    }
}
