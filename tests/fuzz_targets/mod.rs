//! Property-based fuzzing of every reader a user's file reaches (issue #22), on stable Rust
//! with proptest: each target's inputs are real files from ../shared (cut to a few kB so that
//! 10^6 inputs run in minutes) mutated byte by byte and token by token, and random bytes. The
//! property: the reader returns Ok or Err, and never panics. Shared by tests/fuzz_smoke.rs
//! (a short run of each target) and benches/fuzz.rs (10^6 inputs each).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

/// A reader under test: its name, the file name it reads (the extension matters), its seeds
/// and the call.
pub struct Target {
    pub name: &'static str,
    pub file: &'static str,
    pub seeds: Vec<Vec<u8>>,
    pub read: fn(&Path),
}

fn shared(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared")
        .join(rel)
}

/// The first `lines` lines of a real text file.
fn head(rel: &str, lines: usize) -> Vec<u8> {
    let text = std::fs::read_to_string(shared(rel)).unwrap();
    text.lines()
        .take(lines)
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        .into_bytes()
}

/// A Storage file's header without its row count, and its first `rows` rows.
fn storage_seed(rel: &str, rows: usize) -> Vec<u8> {
    let text = std::fs::read_to_string(shared(rel)).unwrap();
    let end = text.lines().position(|l| l.trim() == "endheader").unwrap();
    text.lines()
        .enumerate()
        .filter(|(i, l)| *i > end || !l.starts_with("nRows"))
        .take(end + 2 + rows)
        .map(|(_, l)| format!("{l}\n"))
        .collect::<String>()
        .into_bytes()
}

/// A real .osim cut to its first two muscles and first two markers, in a document of its own.
fn osim_seed() -> Vec<u8> {
    let model =
        std::fs::read_to_string(shared("data/opensim-models/Gait10dof18musc/subject01.osim"))
            .unwrap();
    let elements = |tag: &str, n: usize| -> String {
        let (open, close) = (format!("<{tag} "), format!("</{tag}>"));
        let mut out = String::new();
        let mut rest = model.as_str();
        for _ in 0..n {
            let Some(a) = rest.find(&open) else { break };
            let b = a + rest[a..].find(&close).unwrap() + close.len();
            out.push_str(&rest[a..b]);
            rest = &rest[b..];
        }
        out
    };
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n<OpenSimDocument Version=\"30000\">\
         <Model name=\"cut\"><ForceSet><objects>{}</objects></ForceSet>\
         <MarkerSet><objects>{}</objects></MarkerSet></Model></OpenSimDocument>\n",
        elements("Thelen2003Muscle", 2),
        elements("Marker", 2)
    )
    .into_bytes()
}

/// A small real-format `.npz` (written by our writer, read back by numpy in
/// tests/score_npz.rs): a trajectory's arrays for three frames of a two-joint model.
fn npz_seed(dir: &Path) -> Vec<u8> {
    use musclebench::io::npz::{NpyArray, NpyData, write};
    let path = dir.join("seed.npz");
    let f64s = |shape: Vec<usize>, v: Vec<f64>| NpyArray {
        shape,
        data: NpyData::F64(v),
    };
    let arrays = [
        ("qpos", f64s(vec![3, 2], vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5])),
        ("frequency", NpyArray::scalar_f64(100.0)),
        (
            "joint_names",
            NpyArray::strings(vec!["hip_flexion_r".into(), "knee_angle_r".into()]),
        ),
        (
            "split_points",
            NpyArray {
                shape: vec![2],
                data: NpyData::I64(vec![0, 3]),
            },
        ),
    ];
    let named: Vec<(&str, NpyArray)> = arrays.into_iter().collect();
    write(&path, &named, true).unwrap();
    std::fs::read(path).unwrap()
}

/// A data set whose trial reads small real files written beside it in `dir`.
fn dataset_seed(dir: &Path) -> Vec<u8> {
    std::fs::write(
        dir.join("ik.mot"),
        storage_seed(
            "data/opensim-models/Gait10dof18musc/subject01_walk_IK.mot",
            40,
        ),
    )
    .unwrap();
    let mut emg = String::from("time,SYN\n");
    for k in 0..200 {
        emg.push_str(&format!("{:.3},{}\n", k as f64 / 1000.0, (k % 13) as f64));
    }
    std::fs::write(dir.join("synthetic_emg.csv"), emg).unwrap();
    b"mass = 72.0\n[bins]\nFree = [1.0, 1.6]\n\
      [angles]\n\"Knee Flex/Extension\" = { column = \"knee_angle_r\", sign = -1.0 }\n\
      [emg]\n\"Rectus Femoris\" = \"SYN\"\n[mvc]\n\"Rectus Femoris\" = 2.0\n\
      [[trial]]\nik = \"ik.mot\"\nemg = \"synthetic_emg.csv\"\nemg_kind = \"envelope\"\n\
      strikes = [0.05, 0.15]\nbin = \"Free\"\n"
        .to_vec()
}

/// Every target; `dir` holds what their seeds refer to. The C3D target needs the provisioned
/// gaitalytics file (`c3d`, when given).
pub fn targets(dir: &Path, c3d: Option<&Path>) -> Vec<Target> {
    let map = b"[emg]\n\"Rectus Femoris\" = [\"recfem_r\"]\n\
                [joints]\n\"Knee Flex/Extension\" = { coordinate = \"knee_angle_r\", sign = -1.0 }\n"
        .to_vec();
    let mut t = vec![
        Target {
            name: "storage (.mot/.sto)",
            file: "in.mot",
            seeds: vec![
                storage_seed(
                    "data/opensim-models/Gait10dof18musc/subject01_walk_IK.mot",
                    20,
                ),
                storage_seed(
                    "data/opensim-models/Gait10dof18musc/subject01_walk_grf.mot",
                    10,
                ),
            ],
            read: |p| {
                let _ = opensim_convert::Storage::read_finite(p);
                let _ = opensim_convert::Storage::read(p);
            },
        },
        Target {
            name: "markers (.trc)",
            file: "in.trc",
            seeds: vec![head(
                "data/opensim-models/Gait10dof18musc/subject01_walk.trc",
                12,
            )],
            read: |p| {
                let _ = opensim_convert::Trc::read(p);
            },
        },
        Target {
            name: "model (.osim)",
            file: "in.osim",
            seeds: vec![osim_seed()],
            read: |p| {
                let _ = opensim_convert::read_muscles(p);
                let _ = opensim_convert::read_markers(p);
            },
        },
        Target {
            name: "ExternalLoads (.xml)",
            file: "in.xml",
            seeds: vec![
                std::fs::read(
                    Path::new(env!("CARGO_MANIFEST_DIR"))
                        .join("docs/examples/subject01/subject01_walk_grf.xml"),
                )
                .unwrap(),
            ],
            read: |p| {
                let _ = opensim_convert::ExternalLoads::read(p);
            },
        },
        Target {
            name: "HyFyDy model (.hfd)",
            file: "in.hfd",
            seeds: vec![std::fs::read(shared("data/scone/H0918v3.hfd")).unwrap()],
            read: |p| {
                let _ = musclebench::io::hfd::read_muscles(p);
            },
        },
        Target {
            name: "trajectory (.npz)",
            file: "in.npz",
            seeds: vec![npz_seed(dir)],
            read: |p| {
                let _ = musclebench::io::npz::read(p);
            },
        },
        Target {
            name: "rollout CSV",
            file: "in.csv",
            seeds: vec![
                head(
                    "data/falisse2019/falisse2019_subject1_11trials_100pts.csv",
                    8,
                ),
                b"bin,pct_gait,cycle,recfem_r,knee_angle_r\nFree,0,a,0.1,5\nFree,50,a,0.4,60\n"
                    .to_vec(),
            ],
            read: |p| {
                let _ = musclebench::io::csv::Table::read(p);
                let map = musclebench::score::map::ChannelMap::builtin_for("schwartz2008").unwrap();
                let _ = musclebench::score::rollout::read_csv(p, "fuzz", &map);
            },
        },
        Target {
            name: "data set (.toml)",
            file: "in.toml",
            seeds: vec![dataset_seed(dir)],
            read: |p| {
                let _ = musclebench::emg::dataset::load(p);
            },
        },
        Target {
            name: "model recipe (.toml)",
            file: "recipe.toml",
            seeds: vec![
                std::fs::read(
                    Path::new(env!("CARGO_MANIFEST_DIR")).join("mjcf/recipes/mm240-2d.toml"),
                )
                .unwrap(),
            ],
            read: |p| {
                let _ = musclebench::mjcf::recipe::load(p.to_str().unwrap());
            },
        },
        Target {
            name: "channel map (.toml)",
            file: "map.toml",
            seeds: vec![map],
            read: |p| {
                let _ = musclebench::score::map::ChannelMap::read(p);
            },
        },
    ];
    if let Some(c3d) = c3d {
        let bytes = std::fs::read(c3d).unwrap();
        t.push(Target {
            name: "C3D",
            file: "in.c3d",
            seeds: vec![bytes[..bytes.len().min(24 * 1024)].to_vec()],
            read: |p| {
                let _ = musclebench::io::c3d::C3dFile::read(p);
            },
        });
    }
    t
}

/// Values that break readers: non-numbers, extremes, signs, empties.
const TOKENS: [&str; 12] = [
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "0",
    "-0",
    "",
    "-1",
    "1e-320",
    "\u{0}",
    "999999999999",
];

/// One edit of a seed.
#[derive(Debug, Clone)]
enum Edit {
    Byte(usize, u8),
    Delete(usize, usize),
    Insert(usize, u8),
    Truncate(usize),
    /// The number (or word) at a position replaced by one of [`TOKENS`].
    Token(usize, usize),
    /// A line repeated (duplicated columns, rows, keys).
    Repeat(usize),
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        let n = b.len().max(1);
        match *e {
            Edit::Byte(i, v) => {
                if !b.is_empty() {
                    b[i % n] = v;
                }
            }
            Edit::Delete(i, len) => {
                let i = i % n;
                let end = (i + len).min(b.len());
                if i < end {
                    b.drain(i..end);
                }
            }
            Edit::Insert(i, v) => b.insert(i % (b.len() + 1), v),
            Edit::Truncate(i) => b.truncate(i % n),
            Edit::Token(i, t) => {
                let i = i % n;
                let word = |c: &u8| c.is_ascii_alphanumeric() || matches!(c, b'.' | b'-' | b'+');
                let Some(a) = (i..b.len()).find(|&k| word(&b[k])) else {
                    continue;
                };
                let end = (a..b.len()).find(|&k| !word(&b[k])).unwrap_or(b.len());
                b.splice(a..end, TOKENS[t % TOKENS.len()].bytes());
            }
            Edit::Repeat(i) => {
                let i = i % n;
                let a = b[..i.min(b.len())]
                    .iter()
                    .rposition(|&c| c == b'\n')
                    .map_or(0, |k| k + 1);
                let end = (i..b.len())
                    .find(|&k| b[k] == b'\n')
                    .map_or(b.len(), |k| k + 1);
                let line = b[a..end].to_vec();
                b.splice(end..end, line);
            }
        }
    }
    b
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, v)| Edit::Byte(i, v)),
        (any::<usize>(), 1..64usize).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, v)| Edit::Insert(i, v)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), any::<usize>()).prop_map(|(i, t)| Edit::Token(i, t)),
        any::<usize>().prop_map(Edit::Repeat),
    ]
}

/// What a run of one target found: inputs tried, the time, the slowest input.
pub struct Report {
    pub cases: u32,
    pub elapsed: Duration,
    pub slowest: Duration,
}

/// Runs `target` on `cases` inputs (seven in eight a mutated seed, one random bytes) with a
/// fixed seed, so a run is repeatable; Err with the smallest failing input when one panics.
pub fn run(target: &Target, dir: &Path, cases: u32) -> Result<Report, String> {
    let path = dir.join(target.file);
    let seeds = target.seeds.clone();
    let k = seeds.len();
    let input = prop_oneof![
        7 => (0..k, proptest::collection::vec(edit(), 1..6))
            .prop_map(move |(s, e)| apply(&seeds[s], &e)),
        1 => proptest::collection::vec(any::<u8>(), 0..512),
    ];
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 2000,
        ..Config::default()
    };
    let mut runner = TestRunner::new_with_rng(
        config,
        proptest::test_runner::TestRng::deterministic_rng(
            proptest::test_runner::RngAlgorithm::ChaCha,
        ),
    );
    let slowest = std::cell::Cell::new(Duration::ZERO);
    let started = Instant::now();
    let read = target.read;
    let result = runner.run(&input, |bytes| {
        std::fs::write(&path, &bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let t = Instant::now();
        read(&path);
        slowest.set(slowest.get().max(t.elapsed()));
        Ok(())
    });
    let slowest = slowest.get();
    match result {
        Ok(()) => Ok(Report {
            cases,
            elapsed: started.elapsed(),
            slowest,
        }),
        Err(e) => Err(format!("{}: {e}", target.name)),
    }
}
