//! The `opensim-so` pipeline against OpenSim 4.6's StaticOptimization on the same trial, in the
//! same run (`cargo bench --bench static_opt [-- --subject02]`): subject01's walk on
//! Gait10dof18musc (18 muscles, 151 frames), and with `--subject02` Arnold's subject02 walk
//! (19 muscles, 35 coordinates, 679 frames; OpenSim takes minutes). Ours: frames per second of
//! the solve over the trial's frames on one core, best of rounds (the model conversion and
//! kinematics are done once, as OpenSim's tool loads its model once). OpenSim's: what
//! `benches/peers/opensim_so.py` measures around AnalyzeTool.run() (SO with its Kinematics
//! analysis), run by `$PYTHON` (default python3, which needs `opensim==4.6 scipy`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use musclebench::solve::{self, InverseOptions, Pipeline};
use musclebench::{models, sim::Model};

fn shared(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("shared")
        .join("data")
        .join(rel)
}

/// OpenSim's example loads for subject01 (Gait10dof18musc), as the README's example gives them.
fn subject01_loads() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/examples/subject01/subject01_walk_grf.xml")
}

/// Our frames per second on one core (best of `rounds`), and the frame count.
fn ours(osim: &Path, ik: &Path, loads: &Path, rounds: usize) -> (f64, usize) {
    let model = Model::from_file(models::resolve(osim.to_str().unwrap()).unwrap()).unwrap();
    let (reference, measured) = musclebench::benchmark::recorded_trial(&model, ik, loads).unwrap();
    let keep = reference.qpos.len();
    let elastic = musclebench::solve::ElasticMuscles::of(&model).unwrap();
    let options = InverseOptions::default();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let best = (0..rounds)
        .map(|_| {
            let t = Instant::now();
            one.install(|| {
                solve::inverse_with_loads(
                    &reference,
                    Pipeline::OpenSimSo,
                    Some(&elastic),
                    &options,
                    Some(&measured),
                )
                .unwrap()
            });
            keep as f64 / t.elapsed().as_secs_f64()
        })
        .fold(0.0, f64::max);
    (best, keep)
}

/// OpenSim's SO frames per second, from the peer's header line; None when it cannot run.
fn opensim(osim: &Path, ik: &Path, loads: &Path, dir: &Path) -> Option<f64> {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let out = dir.join("opensim_so.csv");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/peers/opensim_so.py");
    let status = Command::new(&python)
        .arg(&script)
        .args([osim, ik, loads, &out])
        .arg("--compact")
        .output()
        .ok()?;
    if !status.status.success() {
        eprintln!(
            "OpenSim peer did not run ({}); it needs `{python} -m pip install opensim==4.6 scipy`",
            String::from_utf8_lossy(&status.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
        return None;
    }
    let text = std::fs::read_to_string(&out).ok()?;
    // `# opensim VERSION, N frames in S s`
    let head = text.lines().next()?;
    let words: Vec<&str> = head.split_whitespace().collect();
    let frames: f64 = words.get(3)?.parse().ok()?;
    let seconds: f64 = words.get(6)?.parse().ok()?;
    Some(frames / seconds)
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let mut cases = vec![(
        "subject01 walk (Gait10dof18musc, 18 muscles)",
        shared("opensim-models/Gait10dof18musc/subject01.osim"),
        shared("opensim-models/Gait10dof18musc/subject01_walk_IK.mot"),
        subject01_loads(),
    )];
    if std::env::args().any(|a| a == "--subject02") {
        let a = |f: &str| shared(&format!("mocopaper/ArnoldSubject02Walk3/{f}"));
        cases.push((
            "subject02 walk3 (Arnold 2010, 19 muscles)",
            a("subject02.osim"),
            a("subject02_walk3_ik_solution.mot"),
            a("external_loads.xml"),
        ));
    }
    for (name, osim, ik, loads) in cases {
        let (rate, frames) = ours(&osim, &ik, &loads, 21);
        print!("{name}: opensim-so {rate:8.0} frames/s on one core ({frames} frames)");
        match opensim(&osim, &ik, &loads, dir.path()) {
            Some(os) => println!(", OpenSim 4.6 SO {os:6.1} frames/s: {:.0}x", rate / os),
            None => println!(", OpenSim 4.6 not run"),
        }
    }
}
