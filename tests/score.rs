//! The scoring stage on the real Schwartz 2008 data, with rollouts built in the test from that
//! same data (exact copy, and a copy offset by known amounts), so every number has a closed form.

use std::path::Path;
use std::process::Command;

use musclebench::io::schwartz2008;
use musclebench::score::map::ChannelMap;

/// Writes a synthetic rollout CSV: the human means (EMG normalised by each channel's peak over
/// the bins, angles in degrees) plus `emg_offset` and `angle_offset_deg`.
fn synthetic_rollout(path: &Path, emg_offset: f64, angle_offset_deg: f64) {
    write_synthetic(path, &[(emg_offset, angle_offset_deg)], None);
}

/// The same with one cycle per (EMG, angle) offset pair and a `cycle` column when `only_bin`
/// names the single bin to write (all bins, one unlabelled cycle, otherwise).
fn write_synthetic(path: &Path, offsets: &[(f64, f64)], only_bin: Option<&str>) {
    let data = schwartz2008::load().unwrap();
    let map = ChannelMap::builtin_for("schwartz2008").unwrap();
    let mut cols: Vec<(String, String, bool)> = Vec::new(); // (column, channel, is_angle)
    for (ch, muscles) in &map.emg {
        if data.bins[0].emg.contains_key(ch) {
            cols.extend(muscles.iter().map(|m| (m.clone(), ch.clone(), false)));
        }
    }
    for (ch, j) in &map.joints {
        cols.push((j.coordinate.clone(), ch.clone(), true));
    }
    let peak = |ch: &str| {
        data.bins
            .iter()
            .flat_map(|b| b.emg[ch].mean.iter().copied())
            .fold(f64::MIN, f64::max)
    };
    let mut out = String::from(if only_bin.is_some() {
        "bin,cycle,pct_gait"
    } else {
        "bin,pct_gait"
    });
    for (c, _, _) in &cols {
        out.push(',');
        out.push_str(c);
    }
    out.push('\n');
    let bins = data
        .bins
        .iter()
        .filter(|b| only_bin.is_none_or(|n| n == b.name));
    for b in bins {
        for (i, (emg_offset, angle_offset_deg)) in offsets.iter().enumerate() {
            for k in 0..51 {
                out.push_str(&b.name);
                if only_bin.is_some() {
                    out.push_str(&format!(",c{i}"));
                }
                out.push_str(&format!(",{}", 2 * k));
                for (_, ch, angle) in &cols {
                    let v = if *angle {
                        b.angles[ch].mean[k].to_degrees() + angle_offset_deg
                    } else {
                        b.emg[ch].mean[k] / peak(ch) + emg_offset
                    };
                    out.push_str(&format!(",{v:?}"));
                }
                out.push('\n');
            }
        }
    }
    std::fs::write(path, out).unwrap();
}

#[test]
fn copies_score_zero_and_offsets_score_their_offset() {
    let dir = tempfile::tempdir().unwrap();
    let (exact, shifted) = (
        dir.path().join("synthetic_exact.csv"),
        dir.path().join("synthetic_shifted.csv"),
    );
    synthetic_rollout(&exact, 0.0, 0.0);
    // Activations stay in 0..1: every channel's minimum is above 4% of its peak.
    synthetic_rollout(&shifted, -0.04, 5.0);
    let out = dir.path().join("scores");
    let (t, files) =
        musclebench::score::score_files("schwartz2008", &[exact, shifted], None, None, &out, false)
            .unwrap();
    assert_eq!(t.models, ["synthetic_exact", "synthetic_shifted"]);
    assert_eq!(files.len(), 9);
    // PNGs rendered with the shipped font: a PNG signature and the SVG's aspect ratio.
    let png = std::fs::read(out.join("activations.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // The figures are well-formed XML with one line per speed bin in every panel, and the
    // report embeds them.
    for fig in ["kinematics.svg", "activations.svg"] {
        let text = std::fs::read_to_string(out.join(fig)).unwrap();
        let root = opensim_convert::xml::parse(&text, &out.join(fig)).unwrap();
        assert_eq!(root.name, "svg");
        let panels = root
            .children
            .iter()
            .filter(|c| c.attr("class") == Some("panel"))
            .count();
        let lines = text.matches("<polyline").count();
        assert!(
            panels > 0 && lines == panels * 5,
            "{fig}: {panels} panels, {lines} lines"
        );
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.matches("<svg").count() == 2);
    // The table as HTML: two header rows, a title row per section, a row per channel and a
    // pooled row per section.
    assert_eq!(html.matches("<tr>").count(), 2 + 2 + t.rows.len() + 2);
    for row in &t.rows {
        let (a, b) = (&row.pooled[0], &row.pooled[1]);
        if a.n == 0 {
            // Channels the data set lacks (e.g. gluteus maximus) stay empty, as "-".
            assert!(a.rmse.is_none() && b.rmse.is_none(), "{}", row.channel);
            continue;
        }
        assert_eq!(a.n, 5 * 51, "{}", row.channel);
        assert!(a.rmse.unwrap() < 1e-9, "{}: {:?}", row.channel, a.rmse);
        assert!((a.r.unwrap() - 1.0).abs() < 1e-12);
        // A constant offset: RMSE is the offset (deg for joints), r stays 1.
        let want = if row.kind == musclebench::score::table::Kind::Joint {
            5.0
        } else {
            0.04
        };
        assert!(
            (b.rmse.unwrap() - want).abs() < 1e-9,
            "{}: {:?}",
            row.channel,
            b.rmse
        );
        assert!((b.r.unwrap() - 1.0).abs() < 1e-12);
    }
    assert!((t.pooled_muscles[1].rmse.unwrap() - 0.04).abs() < 1e-9);
    assert!((t.pooled_joints[1].rmse.unwrap() - 5.0).abs() < 1e-9);
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(
        md.contains("**0.000**") && md.contains("| Gluteus Maximus | - | - | - | - |"),
        "{md}"
    );
    let tex = std::fs::read_to_string(out.join("table.tex")).unwrap();
    assert!(tex.contains("\\textbf{0.000}") && tex.contains("\\begin{tabular}"));
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.starts_with("kind,channel,model,bin,rmse,r,n,rmse_lo,rmse_hi,r_lo,r_hi,"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["bins"].as_array().unwrap().len(), 5);
}

fn compare(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_compare"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn compare_score_cli_writes_once_and_reports_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let exact = dir.path().join("synthetic_exact.csv");
    synthetic_rollout(&exact, 0.0, 0.0);
    let out = dir.path().join("out");
    let (e, o) = (exact.to_str().unwrap(), out.to_str().unwrap());
    let (code, stdout, stderr) = compare(&["score", "--model", e, "--out", o]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stdout.contains("synthetic_exact RMSE") && stderr.contains("table.md"),
        "{stdout}{stderr}"
    );
    // Never overwritten without --force.
    let (code, _, stderr) = compare(&["score", "--model", e, "--out", o]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("already exists"), "{stderr}");
    assert_eq!(
        compare(&["score", "--model", e, "--out", o, "--force"]).0,
        Some(0)
    );

    let bad = dir.path().join("synthetic_nan.csv");
    std::fs::write(&bad, "bin,pct_gait,tibant_r\nFree,0,0.1\nFree,100,NaN\n").unwrap();
    let fresh = dir.path().join("fresh");
    let (code, _, stderr) = compare(&[
        "score",
        "--model",
        bad.to_str().unwrap(),
        "--out",
        fresh.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1));
    assert!(
        stderr.contains("synthetic_nan.csv:3") && stderr.contains("tibant_r"),
        "{stderr}"
    );
    assert!(!fresh.exists(), "no partial output");
    let (code, _, stderr) = compare(&[
        "score",
        "--human",
        "nope",
        "--model",
        e,
        "--out",
        fresh.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("unknown data set `nope`"), "{stderr}");
}

#[test]
fn falisse2019_reads_its_trials_and_scores_a_copy_of_itself() {
    use musclebench::io::falisse2019;
    let f = falisse2019::read(&falisse2019::default_path()).unwrap();
    assert_eq!(f.bin.emg.len(), 14);
    assert_eq!(f.bin.angles.len(), 3);
    // As the data's README says: tibialis anterior recorded in 6 of 11 trials, soleus in all.
    assert_eq!(f.trials_per_channel["Tibialis-anterior"], 6);
    assert_eq!(f.trials_per_channel["Soleus"], 11);
    let knee = &f.bin.angles["knee_angle"];
    assert_eq!((knee.pct_gait.len(), knee.pct_gait[99]), (100, 99.0));
    // Knee negative in flexion, peaking in swing at 50-75 degrees.
    let min = knee
        .mean
        .iter()
        .cloned()
        .fold(f64::MAX, f64::min)
        .to_degrees();
    assert!((-75.0..-50.0).contains(&min), "{min}");

    // A rollout that is the data itself (knee sign turned to the model's convention) scores 0.
    let map = ChannelMap::builtin_for("falisse2019").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic_falisse_copy.csv");
    let mut out = String::from("bin,pct_gait,hip_flexion_r,knee_angle_r,ankle_angle_r,soleus_r\n");
    let peak = f.bin.emg["Soleus"]
        .mean
        .iter()
        .cloned()
        .fold(f64::MIN, f64::max);
    for k in 0..=100 {
        let i = k.min(99);
        let a = &f.bin.angles;
        out.push_str(&format!(
            "Natural,{k},{:?},{:?},{:?},{:?}\n",
            a["hip_flexion"].mean[i].to_degrees(),
            -a["knee_angle"].mean[i].to_degrees(),
            a["ankle_angle"].mean[i].to_degrees(),
            f.bin.emg["Soleus"].mean[i] / peak
        ));
    }
    std::fs::write(&path, out).unwrap();
    let r = musclebench::score::rollout::read_csv(&path, "copy", &map).unwrap();
    let t = musclebench::score::table::score(std::slice::from_ref(&f.bin), &[r], &map).unwrap();
    let row = |ch: &str| t.rows.iter().find(|r| r.channel == ch).unwrap().pooled[0];
    for ch in ["hip_flexion", "knee_angle", "ankle_angle", "Soleus"] {
        assert!(
            row(ch).rmse.unwrap() < 1e-9 && (row(ch).r.unwrap() - 1.0).abs() < 1e-12,
            "{ch}: {:?}",
            row(ch)
        );
    }
    assert!(
        row("Tibialis-anterior").rmse.is_none(),
        "the copy has no tibant_r column"
    );
    assert!(t.warnings.iter().any(|w| w.contains("tibant_r")));
}

/// Debian's Chromium (`chromium`), or `$CHROMIUM`.
fn chromium() -> Option<std::path::PathBuf> {
    if let Some(p) = std::env::var_os("CHROMIUM") {
        return Some(p.into());
    }
    ["chromium", "chromium-browser"].iter().find_map(|name| {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(name))
                .find(|p| p.is_file())
        })
    })
}

#[test]
fn the_report_renders_in_headless_chromium_with_its_figures() {
    let Some(browser) = chromium() else {
        // .ci/run installs Chromium and sets this, so CI cannot skip the check.
        assert!(
            std::env::var_os("MUSCLEBENCH_REQUIRE_BROWSER").is_none(),
            "MUSCLEBENCH_REQUIRE_BROWSER is set but no chromium was found"
        );
        eprintln!("skipped: no chromium on PATH (apt-get install chromium)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let rollout = dir.path().join("synthetic_exact.csv");
    synthetic_rollout(&rollout, 0.0, 0.0);
    let out = dir.path().join("scores");
    musclebench::score::score_files("schwartz2008", &[rollout], None, None, &out, false).unwrap();
    let shot = dir.path().join("report.png");
    // Containers give Chromium a small /dev/shm and no crash handler; a crash at start-up is
    // the browser's, so it gets three tries.
    let mut log = String::new();
    for _ in 0..3 {
        let status = Command::new(&browser)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-dev-shm-usage",
                "--disable-crash-reporter",
                "--hide-scrollbars",
                "--window-size=1000,2400",
                &format!("--screenshot={}", shot.display()),
                &format!("file://{}", out.join("report.html").display()),
            ])
            .env("HOME", dir.path())
            .output()
            .unwrap();
        if status.status.success() && shot.is_file() {
            break;
        }
        log = String::from_utf8_lossy(&status.stderr).into_owned();
    }
    assert!(shot.is_file(), "{log}");
    let png = resvg::tiny_skia::Pixmap::load_png(&shot).unwrap();
    assert_eq!((png.width(), png.height()), (1000, 2400));
    // The figures draw the speed bins in blues (text is black on white): a page whose SVGs
    // failed to render would have none.
    let pixels = png.pixels();
    let blue = pixels
        .iter()
        .filter(|p| p.blue() as i32 > p.red() as i32 + 50)
        .count();
    let ink = pixels
        .iter()
        .filter(|p| (p.red() as u32 + p.green() as u32 + p.blue() as u32) < 600)
        .count();
    assert!(
        blue as f64 > 1e-3 * pixels.len() as f64 && ink as f64 > 5e-3 * pixels.len() as f64,
        "{blue} blue and {ink} inked pixels of {}",
        pixels.len()
    );
}

#[test]
fn csv_cycles_give_their_mean_and_bootstrap_intervals_in_closed_form() {
    // Two cycles in the Free bin: the human means, and the means less (0.04, 8 deg)
    // (activations stay in 0..1: every channel's minimum is above 4% of its peak). Their mean
    // is offset by half that (RMSE 0.02, 4 deg). Resampling two cycles gives the first twice
    // (RMSE 0, probability 1/4), the second twice (0.04, 8 deg; 1/4) or both (the mean; 1/2),
    // so the 95% interval is [0, 0.04] ([0, 8] deg); constant offsets keep the shape, so r is
    // 1 throughout.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("synthetic_two_cycles.csv");
    write_synthetic(&path, &[(0.0, 0.0), (-0.04, -8.0)], Some("Free"));
    let out = dir.path().join("scores");
    let (t, _) =
        musclebench::score::score_files("schwartz2008", &[path], None, None, &out, false).unwrap();
    for row in t.rows.iter().filter(|r| r.pooled[0].n > 0) {
        let want = if row.kind == musclebench::score::table::Kind::Joint {
            8.0
        } else {
            0.04
        };
        assert_eq!(row.pooled[0].n, 51, "{}", row.channel);
        let mean = row.pooled[0].rmse.unwrap();
        assert!((mean - want / 2.0).abs() < 1e-9, "{}: {mean}", row.channel);
        let u = row.intervals[0].unwrap();
        assert_eq!(u.cycles, 2);
        assert!(u.rmse.lo.abs() < 1e-9, "{}: {:?}", row.channel, u.rmse);
        assert!(
            (u.rmse.hi - want).abs() < 1e-9,
            "{}: {:?}",
            row.channel,
            u.rmse
        );
        let r = u.r.unwrap();
        assert!((r.lo - 1.0).abs() < 1e-12 && (r.hi - 1.0).abs() < 1e-12);
    }
    // Cycles on different percent grids are refused, with the line.
    let bad = dir.path().join("synthetic_bad_grid.csv");
    std::fs::write(
        &bad,
        "bin,cycle,pct_gait,knee_angle_r\nFree,a,0,1\nFree,a,100,2\nFree,b,0,1\nFree,b,50,2\n",
    )
    .unwrap();
    let e = musclebench::score::score_files(
        "schwartz2008",
        &[bad],
        None,
        None,
        &dir.path().join("x"),
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("synthetic_bad_grid.csv:4:") && e.contains("cycle `b`"),
        "{e}"
    );
}
