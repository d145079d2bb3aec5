//! Conformance of the Rust Millard 2012 muscle with OpenSim 4.6's own numbers, read from
//! ../shared/reference/millard-opensim-4.6 (curves.json, static.csv, dynamic/dynNN.{json,csv}).

use std::path::{Path, PathBuf};

use musclebench::io::csv::Table;
use musclebench::muscle::millard::cases::{self, DynamicCase};
use musclebench::muscle::millard::{CurveParams, CurveSet, Tolerance};

fn reference() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/millard-opensim-4.6")
}

#[test]
fn curves_match_opensim_values_and_derivatives() {
    let text = std::fs::read_to_string(reference().join("curves.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut checked = 0;
    for (mode, damped) in [("damped", true), ("undamped", false)] {
        let set = CurveSet::build(&CurveParams::default(), damped);
        let curves = [
            ("active_force_length", &set.active_force_length),
            ("force_velocity", &set.force_velocity),
            ("fiber_force_length", &set.fiber_force_length),
            ("tendon_force_length", &set.tendon_force_length),
        ];
        for (name, curve) in curves {
            let rows = json[mode][name]
                .as_array()
                .unwrap_or_else(|| panic!("{mode}.{name}"));
            assert!(rows.len() > 40, "{mode}.{name}");
            for row in rows {
                let r: Vec<f64> = row
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let (x, want_v, want_d) = (r[0], r[1], r[2]);
                let (v, d, _) = curve.eval(x);
                assert!(
                    (v - want_v).abs() <= 1e-9,
                    "{mode}.{name}({x}) = {v}, OpenSim {want_v}"
                );
                assert!(
                    (d - want_d).abs() <= 1e-9,
                    "{mode}.{name}'({x}) = {d}, OpenSim {want_d}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 300);
}

#[test]
fn static_equilibrium_matches_opensim() {
    let table = Table::read(reference().join("static.csv")).unwrap();
    let solved = cases::solve_static(&table).unwrap();
    let (lf, tf, fiso) = (
        table.numbers("fiber_length").unwrap(),
        table.numbers("tendon_force").unwrap(),
        table.numbers("max_isometric_force").unwrap(),
    );
    let act = table.numbers("activation").unwrap();
    assert_eq!(solved.len(), 288);
    for (r, (name, o)) in solved.iter().enumerate() {
        let rel = (o.fiber_length - lf[r]).abs() / lf[r];
        assert!(
            rel <= 1e-7,
            "row {} ({name}): fiber length {} vs OpenSim {} (rel {rel:e})",
            r + 2,
            o.fiber_length,
            lf[r]
        );
        let ferr = (o.tendon_force - tf[r]).abs();
        assert!(
            ferr <= 1e-6 * fiso[r],
            "row {} ({name}): tendon force {} vs OpenSim {}",
            r + 2,
            o.tendon_force,
            tf[r]
        );
        assert!(
            (o.activation - act[r]).abs() < 1e-15,
            "row {}: activation",
            r + 2
        );
    }
}

#[test]
fn dynamic_simulations_match_opensim_over_one_second() {
    let dir = reference().join("dynamic");
    for k in 0..6 {
        let case = DynamicCase::read(&dir.join(format!("dyn{k:02}.json"))).unwrap();
        let want = Table::read(dir.join(format!("dyn{k:02}.csv"))).unwrap();
        let got = case.simulate(&Tolerance::tight()).unwrap();
        let (t, a, f) = (
            want.numbers("time").unwrap(),
            want.numbers("activation").unwrap(),
            want.numbers("tendon_force").unwrap(),
        );
        assert_eq!(got.len(), t.len(), "dyn{k:02}: rows");
        let fiso = case.max_isometric_force;
        let (mut worst_a, mut worst_f) = (0.0_f64, 0.0_f64);
        for (i, s) in got.iter().enumerate() {
            assert!((s.time - t[i]).abs() < 1e-12, "dyn{k:02} row {i}: time");
            worst_a = worst_a.max((s.outputs.activation - a[i]).abs());
            worst_f = worst_f.max((s.outputs.tendon_force - f[i]).abs() / fiso);
        }
        eprintln!("dyn{k:02}: max |da| = {worst_a:e}, max |dF|/Fiso = {worst_f:e}");
        assert!(worst_a <= 1e-5, "dyn{k:02}: activation error {worst_a:e}");
        assert!(
            worst_f <= 1e-3,
            "dyn{k:02}: tendon force error {worst_f:e} Fiso"
        );
    }
}
