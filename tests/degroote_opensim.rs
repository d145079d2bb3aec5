//! `muscle::degroote` against OpenSim 4.6's DeGrooteFregly2016Muscle: its curves' values and
//! OpenSim's own derivatives (tests/data/opensim-4.6/degroote_curves.csv, written by
//! `benches/peers/opensim_degroote_curves.py`), for a muscle with Millard's default strains at
//! Fiso, as `replaceMuscles` makes it.

mod common;
use common::opensim_reference;

use musclebench::muscle::degroote::DeGrooteFregly2016;
use musclebench::muscle::millard::MillardParams;

#[test]
fn curves_match_opensim_degroote_fregly_2016() {
    let text = std::fs::read_to_string(opensim_reference("degroote_curves.csv")).unwrap();
    let c = DeGrooteFregly2016::of(&MillardParams::new("m", 1000.0, 0.1, 0.2, 0.0));
    let mut checked = std::collections::BTreeMap::new();
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (x, value, slope): (f64, f64, f64) = (
            f[1].parse().unwrap(),
            f[2].parse().unwrap(),
            f[3].parse().unwrap(),
        );
        let ours = match f[0] {
            "active" => c.active_force_length(x),
            "passive" => c.passive_force_length(x),
            "velocity" => DeGrooteFregly2016::force_velocity(x),
            "tendon" => c.tendon_force_length(x),
            other => panic!("unknown curve {other}"),
        };
        assert!(
            (ours.0 - value).abs() < 1e-12 * (1.0 + value.abs()),
            "{line}: {ours:?}"
        );
        if slope.is_finite() {
            assert!(
                (ours.1 - slope).abs() < 1e-10 * (1.0 + slope.abs()),
                "{line}: {ours:?}"
            );
        }
        *checked.entry(f[0].to_owned()).or_insert(0) += 1;
    }
    assert_eq!(checked.len(), 4, "{checked:?}");
    assert!(checked.values().all(|&n| n >= 10), "{checked:?}");
}
