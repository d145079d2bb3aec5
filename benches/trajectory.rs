//! The elastic trajectory solve against OpenSim Moco's MocoInverse on the same problem, in the
//! same run (`cargo bench --bench trajectory`): subject01's walk on Gait10dof18musc (18
//! muscles, every tendon compliant, its plates, the IK's 151 frames as the mesh). Ours:
//! `solve::trajectory` on one core, with IPOPT's iterations, its time against our function
//! evaluations', and the process's peak memory. Moco's: what
//! `benches/peers/opensim_moco_inverse.py` measures around MocoInverse.solve(), run by
//! `$PYTHON` (default python3, which needs `opensim==4.6`). Ours is solved twice: with Millard's
//! muscles (the default) and with MocoInverse's own class (`Curves::DeGrooteFregly2016`), the
//! same problem as Moco's. The targets: at least 20x MocoInverse's speed.

use std::path::{Path, PathBuf};
use std::process::Command;

use musclebench::solve::{
    self, Curves, ElasticMuscles, InverseOptions, Pipeline, TrajectoryOptions,
};
use musclebench::{models, sim::Model};

fn shared(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(rel)
}

/// Peak resident memory of this process (kB), from /proc.
fn peak_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// MocoInverse's seconds, from the peer's header line; None when it cannot run.
fn moco(osim: &Path, ik: &Path, loads: &Path, dir: &Path) -> Option<f64> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let out = dir.join("moco.csv");
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/peers/opensim_moco_inverse.py");
    let run = Command::new(&python)
        .arg(&script)
        .args([osim, ik, loads, &out])
        .output()
        .ok()?;
    if !run.status.success() {
        eprintln!(
            "MocoInverse did not run ({}); it needs `{python} -m pip install opensim==4.6`",
            String::from_utf8_lossy(&run.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
        return None;
    }
    // `# opensim VERSION, MocoInverse, N points in S s, status ...`
    let text = std::fs::read_to_string(&out).ok()?;
    let words: Vec<&str> = text.lines().next()?.split_whitespace().collect();
    words.get(7)?.parse().ok()
}

fn main() {
    let dir = shared("opensim-models/Gait10dof18musc");
    let (osim, ik) = (
        dir.join("subject01.osim"),
        dir.join("subject01_walk_IK.mot"),
    );
    let loads = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("docs/examples/subject01/subject01_walk_grf.xml");
    let model = Model::from_file(models::resolve(osim.to_str().unwrap()).unwrap()).unwrap();
    let (reference, measured) =
        musclebench::benchmark::recorded_trial(&model, &ik, &loads).unwrap();
    let muscles = ElasticMuscles::of(&model).unwrap();
    let mut times = Vec::new();
    for curves in [Curves::Millard2012, Curves::DeGrooteFregly2016] {
        let before = peak_kb();
        let r = solve::trajectory(
            &reference,
            Pipeline::Elastic,
            Some(&muscles),
            &InverseOptions::default(),
            Some(&measured),
            None,
            &TrajectoryOptions {
                curves,
                ..Default::default()
            },
        )
        .unwrap();
        let t = r.trajectory.as_ref().unwrap();
        let ours = t.seconds + t.warm_start_seconds;
        println!(
            "ours, {}: {} ({} iterations, {} variables), {ours:.1} s in IPOPT (rigid start \
             included), {:.2} s of the elastic solve in our evaluations; peak memory {} MB \
             (before the solve {} MB)",
            curves.name(),
            t.status,
            t.iterations,
            t.variables,
            t.seconds_in_evaluations,
            peak_kb().unwrap_or(0) / 1024,
            before.unwrap_or(0) / 1024,
        );
        times.push((curves, ours));
    }
    let work = tempfile::tempdir().unwrap();
    match moco(&osim, &ik, &loads, work.path()) {
        Some(s) => {
            println!("MocoInverse (OpenSim 4.6): {s:.1} s");
            for (curves, ours) in times {
                println!("  ours, {}: {:.1}x faster", curves.name(), s / ours);
            }
        }
        None => println!("MocoInverse not run"),
    }
}
