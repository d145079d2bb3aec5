//! Hostile input, by kind (issue #22): each gets one line naming the file and the item, a
//! non-zero exit, and nothing written. Real files from ../shared are broken by hand; the
//! small synthetic files are named so.

mod common;
use common::shared_data;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn gait10(file: &str) -> PathBuf {
    shared_data(&format!("opensim-models/Gait10dof18musc/{file}"))
}

/// Runs `bin` with `args`; its exit code and stderr.
fn run(bin: &str, args: &[&str]) -> (i32, String) {
    let Output { status, stderr, .. } = Command::new(bin).args(args).output().unwrap();
    (
        status.code().unwrap_or(-1),
        String::from_utf8_lossy(&stderr).into_owned(),
    )
}

/// The real file `from`, with `edit` applied to its text, as `name` in `dir`.
fn broken(dir: &Path, from: &Path, name: &str, edit: &dyn Fn(String) -> String) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, edit(std::fs::read_to_string(from).unwrap())).unwrap();
    path
}

#[test]
fn counts_a_user_sets_are_bounded_and_negative_numbers_are_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref.npz");
    for flag in ["--frames", "--cycles"] {
        let (code, err) = run(
            env!("CARGO_BIN_EXE_retarget"),
            &[
                "--motion",
                "schwartz2008",
                "--target",
                "mm240-2d",
                flag,
                "0",
                "--out",
                out.to_str().unwrap(),
            ],
        );
        // clap's usage errors exit 2.
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(flag) && err.contains("from 1 to"), "{err}");
    }
    assert!(!out.exists());
    // `--mass -70` is the value -70, refused as a mass (not "unexpected argument '-7'").
    let factors = dir.path().join("synthetic_factors.toml");
    std::fs::write(&factors, "default = 1.0\n").unwrap();
    let (code, err) = run(
        env!("CARGO_BIN_EXE_mjcf"),
        &[
            "scale",
            "mm240-2d",
            "--factors",
            factors.to_str().unwrap(),
            "--mass",
            "-70",
            "--out",
            dir.path().join("s.xml").to_str().unwrap(),
        ],
    );
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("--mass -70") && err.contains("positive"),
        "{err}"
    );
}

/// An edit of a case's JSON.
type Edit = fn(&mut serde_json::Value);

#[test]
fn a_case_too_large_to_run_is_refused_before_it_runs() {
    let dir = tempfile::tempdir().unwrap();
    let case = shared_data("../reference/millard-opensim-4.6/dynamic/dyn03.json");
    let real: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(case).unwrap()).unwrap();
    // An overflowing duration, 10^9 output rows, and a path oscillating at 10^12 Hz.
    let cases: [(&str, Edit, &str); 3] = [
        ("long.json", |v| v["duration"] = 1e308.into(), "duration"),
        (
            "rows.json",
            |v| {
                v["duration"] = 1000.0.into();
                v["output_interval"] = 1e-6.into();
            },
            "rows",
        ),
        (
            "fast.json",
            |v| v["mtu_length"]["frequency_hz"] = 1e12.into(),
            "frequency_hz",
        ),
    ];
    for (name, edit, expect) in cases {
        let mut v = real.clone();
        edit(&mut v);
        let path = dir.path().join(name);
        std::fs::write(&path, v.to_string()).unwrap();
        let out = dir.path().join(format!("{name}.csv"));
        let (code, err) = run(
            env!("CARGO_BIN_EXE_muscle"),
            &[
                "simulate",
                path.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
        );
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains(name) && err.contains(expect) && err.lines().count() == 1,
            "{err}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn retarget_writes_all_its_outputs_or_none() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref.npz");
    let report = dir.path().join("missing/dir/a.json");
    let (code, err) = run(
        env!("CARGO_BIN_EXE_retarget"),
        &[
            "--motion",
            "schwartz2008:Free",
            "--target",
            "mm240-2d",
            "--out",
            out.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("a.json") && err.contains("does not exist"),
        "{err}"
    );
    assert!(!out.exists(), "no ref.npz left behind");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn readers_refuse_values_outside_their_physical_range() {
    use musclebench::score::{map::ChannelMap, rollout};
    let dir = tempfile::tempdir().unwrap();
    let map = ChannelMap::builtin_for("schwartz2008").unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let head = "bin,pct_gait,recfem_r,knee_angle_r\n";
    for (name, row, expect) in [
        (
            "synthetic_act.csv",
            "Free,0,5.0,10\n",
            "`recfem_r`: 5.0 is not an activation",
        ),
        (
            "synthetic_neg.csv",
            "Free,0,-3.0,10\n",
            "`recfem_r`: -3.0 is not an activation",
        ),
        (
            "synthetic_pct.csv",
            "Free,300,0.5,10\n",
            "`pct_gait`: 300.0 is outside",
        ),
        (
            "synthetic_inf.csv",
            "Free,0,0.5,1e308\n",
            "`knee_angle_r`: 1e308 is not an angle",
        ),
    ] {
        let p = write(name, &format!("{head}{row}"));
        let e = rollout::read_csv(&p, "x", &map).unwrap_err().to_string();
        assert!(
            e.contains(&format!("{name}:2")) && e.contains(expect),
            "{e}"
        );
    }
    // A duplicated column would interleave two series.
    let p = write(
        "synthetic_dup.csv",
        "bin,pct_gait,recfem_r,recfem_r\nFree,0,0.1,0.2\n",
    );
    let e = rollout::read_csv(&p, "x", &map).unwrap_err().to_string();
    assert!(
        e.contains("synthetic_dup.csv:1") && e.contains("`recfem_r` appears twice"),
        "{e}"
    );
    // A key a map does not have (`sgn` for `sign`) is refused, not ignored.
    let p = write(
        "map.toml",
        "[joints]\nKnee = { coordinate = \"knee_angle_r\", sgn = -1.0 }\n",
    );
    let e = ChannelMap::read(&p).unwrap_err().to_string();
    assert!(e.contains("map.toml") && e.contains("sgn"), "{e}");
}

#[test]
fn storage_files_name_the_line_and_column_of_a_bad_value() {
    let dir = tempfile::tempdir().unwrap();
    let ik = gait10("subject01_walk_IK.mot");
    // The knee's value on the first data row made NaN (line 12: 11 header lines).
    let nan = broken(dir.path(), &ik, "nan.mot", &|t| {
        let mut lines: Vec<String> = t.lines().map(str::to_owned).collect();
        let row = lines.iter().position(|l| l.trim() == "endheader").unwrap() + 2;
        let mut f: Vec<String> = lines[row].split('\t').map(str::to_owned).collect();
        f[5] = "nan".into();
        lines[row] = f.join("\t");
        lines.join("\n")
    });
    let line = std::fs::read_to_string(&nan)
        .unwrap()
        .lines()
        .position(|l| l.contains("nan"))
        .unwrap()
        + 1;
    let e = opensim_convert::Storage::read_finite(&nan)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("nan.mot:{line}")) && e.contains("`knee_angle_r`"),
        "{e}"
    );
    let maybe = broken(dir.path(), &ik, "maybe.mot", &|t| {
        t.replacen("inDegrees=yes", "inDegrees=maybe", 1)
    });
    let e = opensim_convert::Storage::read(&maybe)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("maybe.mot") && e.contains("inDegrees=maybe"),
        "{e}"
    );
    // A marker file with its header and no frames.
    let trc = shared_data("opensim-models/Gait10dof18musc/subject01_walk.trc");
    let empty = broken(dir.path(), &trc, "empty.trc", &|t| {
        t.lines().take(5).collect::<Vec<_>>().join("\n") + "\n"
    });
    let e = opensim_convert::Trc::read(&empty).unwrap_err().to_string();
    assert!(e.contains("empty.trc") && e.contains("no frames"), "{e}");
}

#[test]
fn an_osim_muscle_of_impossible_size_is_named_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let osim = gait10("gait10dof18musc.osim");
    for (name, tag, value, expect) in [
        (
            "slack.osim",
            "tendon_slack_length",
            "-0.326",
            "<tendon_slack_length> -0.326 must be positive",
        ),
        (
            "nan.osim",
            "optimal_fiber_length",
            "NaN",
            "is not a finite number",
        ),
    ] {
        // The first muscle's value of `tag` replaced by `value`.
        let path = broken(dir.path(), &osim, name, &|t| {
            let open = format!("<{tag}>");
            let a = t.find(&open).unwrap() + open.len();
            let b = a + t[a..].find('<').unwrap();
            format!("{}{value}{}", &t[..a], &t[b..])
        });
        let e = opensim_convert::read_muscles(&path)
            .unwrap_err()
            .to_string();
        assert!(e.contains(name) && e.contains(expect), "{e}");
    }
    // An .osim without a MarkerSet cannot place the markers of a .trc.
    let e = musclebench::retarget::sites::read_marker_map(&osim)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("gait10dof18musc.osim") && e.contains("places no marker"),
        "{e}"
    );
}

#[test]
fn a_joint_locked_outside_its_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("locked.xml");
    let (code, err) = run(
        env!("CARGO_BIN_EXE_mjcf"),
        &[
            "lock-joints",
            "mm240-2d",
            "knee_angle_r=1e308",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("knee_angle_r") && err.contains("outside its range"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn emg_settings_that_cannot_hold_are_refused_naming_the_item() {
    use musclebench::emg::dataset;
    let dir = tempfile::tempdir().unwrap();
    // Raw EMG at 50 Hz cannot pass a 20-450 Hz band.
    let mut text = String::from("time,SYN\n");
    for k in 0..=100 {
        text.push_str(&format!("{:.2},{}\n", k as f64 / 50.0, (k % 7) as f64));
    }
    std::fs::write(dir.path().join("synthetic_50hz.csv"), text).unwrap();
    let toml = dir.path().join("slow.toml");
    std::fs::write(
        &toml,
        "[emg]\nRF = \"SYN\"\n[[trial]]\nemg = \"synthetic_50hz.csv\"\nstrikes = [0.1, 1.9]\nbin = \"Free\"\n",
    )
    .unwrap();
    let e = dataset::load(&toml).unwrap_err().to_string();
    assert!(e.contains("50 Hz") && e.contains("`SYN`"), "{e}");
    // An MVC of 0 is named as such, not as a flat channel.
    let toml = dir.path().join("mvc.toml");
    std::fs::write(
        &toml,
        "[emg]\nRF = \"SYN\"\n[mvc]\nRF = 0.0\n[[trial]]\nemg = \"synthetic_50hz.csv\"\nemg_kind = \"envelope\"\nstrikes = [0.1, 1.9]\nbin = \"Free\"\n",
    )
    .unwrap();
    let e = dataset::load(&toml).unwrap_err().to_string();
    assert!(
        e.contains("mvc.toml") && e.contains("mvc for `RF` = 0"),
        "{e}"
    );
}

#[test]
fn an_interrupt_mid_write_leaves_the_outputs_whole_or_absent() {
    let dir = tempfile::tempdir().unwrap();
    // A synthetic rollout (named so): one cycle of Rectus Femoris for the Free bin.
    let rollout = dir.path().join("synthetic_rollout.csv");
    let mut text = String::from("bin,pct_gait,recfem_r\n");
    for p in 0..=100 {
        let a = 0.3 + 0.2 * (p as f64 / 100.0 * std::f64::consts::TAU).sin();
        text.push_str(&format!("Free,{p},{a:.4}\n"));
    }
    std::fs::write(&rollout, text).unwrap();
    let work = dir.path().join("runs");
    std::fs::create_dir(&work).unwrap();
    let command = |out: &Path| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_compare"));
        c.args(["score", "--human", "schwartz2008", "--model"])
            .arg(&rollout)
            .arg("--out")
            .arg(out)
            .stderr(std::process::Stdio::null())
            .stdout(std::process::Stdio::null());
        c
    };
    // One whole run times it (most of it rendering and writing figures); SIGINT then lands
    // at 48 delays spread over that time.
    let started = std::time::Instant::now();
    assert!(
        command(&dir.path().join("whole"))
            .status()
            .unwrap()
            .success()
    );
    let whole = started.elapsed();
    for k in 0..48 {
        let out = work.join(format!("out{k}"));
        let mut child = command(&out).spawn().unwrap();
        std::thread::sleep(whole.mul_f64(k as f64 / 48.0));
        // SAFETY: kill(2) on our own child's pid, which `wait` below has not reaped yet.
        unsafe {
            libc::kill(child.id() as i32, libc::SIGINT);
        }
        let status = child.wait().unwrap();
        // Either it finished (every file there) or it was interrupted (nothing there).
        if out.exists() {
            assert!(out.join("report.html").is_file(), "delay {k}: {status:?}");
        } else {
            // 130 from the handler; killed by the signal itself before the handler was set.
            use std::os::unix::process::ExitStatusExt;
            assert!(
                status.code() == Some(130) || status.signal() == Some(libc::SIGINT),
                "delay {k}: {status:?}"
            );
        }
    }
    let left: Vec<String> = std::fs::read_dir(&work)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "staging left behind: {left:?}");
}

#[test]
fn a_muscle_sidecar_with_a_misspelt_key_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.muscles.json");
    // A misspelt key beside the real one (`optimal_fibre_length`) would be ignored silently.
    let muscle = |extra: &str| {
        format!(
            "{{\"source\": \"m.osim\", \"units\": \"SI (N, m, rad, s)\", \"muscles\": [{{\
             \"name\": \"soleus_r\", \"kind\": \"Millard2012EquilibriumMuscle\", \
             \"max_isometric_force\": 3549.0, \"optimal_fiber_length\": 0.05, \
             \"tendon_slack_length\": 0.25, \"pennation_angle_at_optimal\": 0.44, \
             \"properties\": {{}}, \"curves\": {{}}{extra}}}]}}"
        )
    };
    std::fs::write(&path, muscle("")).unwrap();
    let good = musclebench::mjcf::from_osim::read_sidecar(&path).unwrap();
    assert_eq!(good[0].optimal_fiber_length, 0.05);
    std::fs::write(&path, muscle(", \"optimal_fibre_length\": 0.06")).unwrap();
    let e = musclebench::mjcf::from_osim::read_sidecar(&path)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("model.muscles.json") && e.contains("`optimal_fibre_length`"),
        "{e}"
    );
}
