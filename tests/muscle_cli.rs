//! The `muscle` binary on the OpenSim reference files, and its bad-input paths.

use std::path::{Path, PathBuf};
use std::process::Command;

use musclebench::io::csv::Table;

fn reference() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/millard-opensim-4.6")
}

fn muscle(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_muscle"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn simulate_writes_the_reference_columns_and_times() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dyn02.csv");
    let case = reference().join("dynamic/dyn02.json");
    let (code, err) = muscle(&[
        "simulate",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let got = Table::read(&out).unwrap();
    let want = Table::read(reference().join("dynamic/dyn02.csv")).unwrap();
    assert_eq!(got.headers, want.headers);
    assert_eq!(got.rows.len(), want.rows.len());
    let (ga, wa) = (
        got.numbers("activation").unwrap(),
        want.numbers("activation").unwrap(),
    );
    let worst = ga
        .iter()
        .zip(&wa)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "activation error {worst}");
    // A second run refuses to overwrite; --force replaces.
    let (code, err) = muscle(&[
        "simulate",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1));
    assert!(err.contains("already exists"), "{err}");
    let (code, _) = muscle(&[
        "simulate",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(code, Some(0));
}

#[test]
fn equilibrium_fills_the_output_columns() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("static_out.csv");
    let input = reference().join("static.csv");
    let (code, err) = muscle(&[
        "equilibrium",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let got = Table::read(&out).unwrap();
    let want = Table::read(&input).unwrap();
    assert_eq!(got.headers, want.headers);
    let (g, w) = (
        got.numbers("fiber_length").unwrap(),
        want.numbers("fiber_length").unwrap(),
    );
    for (r, (g, w)) in g.iter().zip(&w).enumerate() {
        assert!((g - w).abs() <= 1e-7 * w, "row {}: {g} vs {w}", r + 2);
    }
}

#[test]
fn curves_match_the_reference_layout() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("curves.json");
    let (code, err) = muscle(&["curves", "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let want: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(reference().join("curves.json")).unwrap())
            .unwrap();
    for mode in ["damped", "undamped"] {
        for curve in [
            "active_force_length",
            "force_velocity",
            "fiber_force_length",
            "tendon_force_length",
        ] {
            let (g, w) = (
                got[mode][curve].as_array().unwrap(),
                want[mode][curve].as_array().unwrap(),
            );
            assert_eq!(g.len(), w.len(), "{mode}.{curve}");
            for (gr, wr) in g.iter().zip(w) {
                for k in 0..3 {
                    let (a, b) = (gr[k].as_f64().unwrap(), wr[k].as_f64().unwrap());
                    assert!((a - b).abs() < 1e-9, "{mode}.{curve}: {gr} vs {wr}");
                }
            }
        }
    }
}

#[test]
fn bad_inputs_give_one_line_errors_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    let o = out.to_str().unwrap();

    let (code, err) = muscle(&["simulate", "/nonexistent/case.json", "--out", o]);
    assert_eq!(code, Some(1));
    assert!(err.contains("/nonexistent/case.json"), "{err}");

    let bad_json = dir.path().join("synthetic_truncated.json");
    std::fs::write(
        &bad_json,
        "{\n \"muscle\": \"m\",\n \"max_isometric_force\": \n",
    )
    .unwrap();
    let (code, err) = muscle(&["simulate", bad_json.to_str().unwrap(), "--out", o]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("synthetic_truncated.json") && err.contains("line 4"),
        "{err}"
    );

    // A real case with a non-physical force: the error names the muscle and the property.
    let text = std::fs::read_to_string(reference().join("dynamic/dyn00.json")).unwrap();
    let mut case: serde_json::Value = serde_json::from_str(&text).unwrap();
    case["max_isometric_force"] = serde_json::json!(-5.0);
    let neg = dir.path().join("synthetic_negative_force.json");
    std::fs::write(&neg, case.to_string()).unwrap();
    let (code, err) = muscle(&["simulate", neg.to_str().unwrap(), "--out", o]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("muscle m100") && err.contains("max_isometric_force"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");

    let bad_csv = dir.path().join("synthetic_static.csv");
    let header = "muscle,max_isometric_force,optimal_fiber_length,tendon_slack_length,pennation_angle_at_optimal,fiber_damping,mtu_length,mtu_speed,activation_in";
    std::fs::write(
        &bad_csv,
        format!("{header}\nm0,100,0.1,0.2,0.1,0.1,abc,0,0.5\n"),
    )
    .unwrap();
    let (code, err) = muscle(&["equilibrium", bad_csv.to_str().unwrap(), "--out", o]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("synthetic_static.csv:2") && err.contains("mtu_length"),
        "{err}"
    );
    assert!(!out.exists(), "no partial output");
}
