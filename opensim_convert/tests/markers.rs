//! The .osim MarkerSet reader on the real OpenSim example models.

use std::path::Path;

use opensim_convert::read_markers;

fn data(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/opensim-models")
        .join(rel)
}

#[test]
fn reads_the_example_subjects_markers_with_bodies_and_locations() {
    let m = read_markers(data("Gait10dof18musc/subject01.osim")).unwrap();
    // The file's MarkerSet: 39 markers, Sternum first, L.Toe.Tip last.
    assert_eq!(m.len(), 39);
    assert_eq!(m[0].name, "Sternum");
    assert_eq!(m.last().unwrap().name, "L.Toe.Tip");
    // As written at subject01.osim line 3438 (socket_parent_frame /bodyset/calcn_r), the
    // location parsed to the nearest double of its 17-digit text.
    let heel = m.iter().find(|k| k.name == "R.Heel").unwrap();
    assert_eq!(heel.body, "calcn_r");
    assert_eq!(heel.line, 3438);
    assert_eq!(heel.location, [-0.0204819, 0.0172884, -0.00503735]);
}

#[test]
fn reads_rajagopals_markers() {
    let m = read_markers(data("Rajagopal/Rajagopal2016.osim")).unwrap();
    assert_eq!(m.len(), 66);
    let rasi = m.iter().find(|k| k.name == "RASI").unwrap();
    assert_eq!(rasi.body, "pelvis");
    assert_eq!(rasi.location, [0.00953047, 0.0180816, 0.128464]);
}

#[test]
fn a_marker_without_a_location_names_the_file_line_and_marker() {
    let dir = std::env::temp_dir().join(format!("osim-markers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("synthetic_bad_marker.osim");
    std::fs::write(
        &p,
        "<OpenSimDocument Version=\"40000\">\n<Model>\n<MarkerSet><objects>\n\
         <Marker name=\"M1\">\n<socket_parent_frame>/bodyset/pelvis</socket_parent_frame>\n\
         <location>0.1 0.2</location>\n</Marker>\n</objects></MarkerSet>\n</Model>\n</OpenSimDocument>\n",
    )
    .unwrap();
    let e = read_markers(&p).unwrap_err().to_string();
    assert!(
        e.contains("synthetic_bad_marker.osim:4: marker `M1`"),
        "{e}"
    );
    assert!(e.contains("three numbers"), "{e}");
}
