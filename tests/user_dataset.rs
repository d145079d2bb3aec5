//! A user data set TOML on the real OpenSim example walk (IK and force plates), with a
//! synthetic EMG file (named so) whose envelope has a closed form.

use std::path::{Path, PathBuf};

use musclebench::emg::dataset;
use musclebench::emg::gait::{StrikeSettings, heel_strikes};

fn gait10(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/opensim-models/Gait10dof18musc")
        .join(file)
}

/// Modulation of the synthetic EMG: a smooth positive burst pattern in time (s).
fn modulation(t: f64) -> f64 {
    1.2 + (2.0 * std::f64::consts::PI * 0.8 * t).sin()
}

/// Writes a 1 kHz "raw EMG" CSV over the IK's time span: a 97 Hz carrier whose amplitude
/// follows `modulation`, plus a DC offset the envelope must remove.
fn write_synthetic_emg(path: &Path, t0: f64, t1: f64) {
    let mut out = String::from("time,SYN\n");
    let n = ((t1 - t0) * 1000.0).round() as usize;
    for k in 0..=n {
        let t = t0 + k as f64 / 1000.0;
        let v = 0.3 + modulation(t) * (2.0 * std::f64::consts::PI * 97.0 * t).sin();
        out.push_str(&format!("{t:.4},{v:.9}\n"));
    }
    std::fs::write(path, out).unwrap();
}

/// Writes `NAME.toml` in `dir`: `head` (bins, angles, emg tables), then one trial on the
/// example walk's IK and force plates, with the synthetic EMG file and `trial` appended.
fn write_data_set(dir: &Path, name: &str, head: &str, trial: &str) -> PathBuf {
    let ik = opensim_convert::Storage::read(gait10("subject01_walk_IK.mot")).unwrap();
    write_synthetic_emg(
        &dir.join("synthetic_emg.csv"),
        ik.time[0],
        ik.time[ik.time.len() - 1],
    );
    let toml = dir.join(format!("{name}.toml"));
    let text = format!(
        "{head}[[trial]]\nik = {ik:?}\ngrf = {grf:?}\nemg = \"synthetic_emg.csv\"\n{trial}",
        ik = gait10("subject01_walk_IK.mot"),
        grf = gait10("subject01_walk_grf.mot"),
    );
    std::fs::write(&toml, text).unwrap();
    toml
}

#[test]
fn a_user_data_set_gives_cycles_of_its_ik_and_emg() {
    let ik = opensim_convert::Storage::read(gait10("subject01_walk_IK.mot")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let toml = write_data_set(
        dir.path(),
        "subject01",
        "mass = 72.0\n[bins]\nSlow = [0.0, 1.0]\nFree = [1.0, 1.6]\n\
         [angles]\n\"Knee Flex/Extension\" = { column = \"knee_angle_r\", sign = -1.0 }\n\
         [emg]\n\"Rectus Femoris\" = \"SYN\"\n",
        "speed = 1.2\n",
    );
    let d = dataset::load(&toml).unwrap();
    assert_eq!(d.mass, Some(72.0));
    // 1.2 m/s is in the Free range; Slow has no cycles, so it is not a bin.
    assert_eq!(d.bins.len(), 1);
    assert_eq!(d.bins[0].name, "Free");
    // The cycle between the two right heel strikes of the force plate.
    let grf = opensim_convert::Storage::read(gait10("subject01_walk_grf.mot")).unwrap();
    let s = heel_strikes(
        "grf",
        &grf.time,
        grf.column("ground_force_vy").unwrap(),
        &StrikeSettings::default(),
    )
    .unwrap();
    let (a, b) = (s[0], s[1]);
    // Knee at 0 % and 100 %: the file's knee_angle_r at the strikes (linear interpolation by
    // hand), negated to flexion positive, in radians.
    let knee = &d.bins[0].angles["Knee Flex/Extension"];
    let at = |t: f64| {
        let j = ik.time.partition_point(|&x| x <= t);
        let f = (t - ik.time[j - 1]) / (ik.time[j] - ik.time[j - 1]);
        let c = ik.column("knee_angle_r").unwrap();
        -(c[j - 1] + f * (c[j] - c[j - 1])).to_radians()
    };
    assert!((knee.mean[0] - at(a)).abs() < 1e-9 && (knee.mean[100] - at(b)).abs() < 1e-9);
    // EMG: the envelope of m(t) sin(97 Hz) is (2 / pi) m(t); divided by the peak of the mean
    // cycle, the cycle is m(t) / max m over it, to the filters' ripple.
    let emg = &d.bins[0].emg["Rectus Femoris"];
    let m: Vec<f64> = (0..=100)
        .map(|k| modulation(a + (b - a) * k as f64 / 100.0))
        .collect();
    let peak = m.iter().copied().fold(f64::MIN, f64::max);
    for (k, (got, want)) in emg.mean.iter().zip(m.iter().map(|v| v / peak)).enumerate() {
        assert!((got - want).abs() < 0.03, "{k}%: {got} vs {want}");
    }
}

#[test]
fn bad_user_data_sets_name_the_file_and_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, body: String| {
        let p = dir.path().join(name);
        std::fs::write(&p, body).unwrap();
        p
    };
    let ik = gait10("subject01_walk_IK.mot");
    // A column the file lacks.
    let p = write(
        "missing.toml",
        format!(
            "[angles]\nKnee = {{ column = \"knee_flexion\" }}\n[[trial]]\nik = {ik:?}\nstrikes = [0.7, 1.9]\nbin = \"Free\"\n"
        ),
    );
    let e = dataset::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("subject01_walk_IK.mot") && e.contains("knee_flexion"),
        "{e}"
    );
    // A speed outside every bin.
    let p = write(
        "speed.toml",
        format!(
            "[bins]\nFree = [1.0, 1.5]\n[[trial]]\nik = {ik:?}\nstrikes = [0.7, 1.9]\nspeed = 2.5\n"
        ),
    );
    let e = dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("speed.toml") && e.contains("2.5"), "{e}");
    // NaN in an EMG envelope, named by row and column.
    write(
        "synthetic_nan.csv",
        "time,A\n0.0,1\n0.5,nan\n1.0,1\n1.5,1\n2.0,1\n".into(),
    );
    let p = write(
        "nan.toml",
        "[emg]\nRF = \"A\"\n[[trial]]\nemg = \"synthetic_nan.csv\"\nemg_kind = \"envelope\"\nstrikes = [0.1, 1.9]\nbin = \"Free\"\n".into(),
    );
    let e = dataset::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("synthetic_nan.csv") && e.contains("row 2") && e.contains("`A`"),
        "{e}"
    );
    // Mixed sampling rates in one EMG file.
    write(
        "synthetic_rates.csv",
        "time,A\n0.0,1\n0.1,2\n0.2,1\n0.25,2\n0.3,1\n".into(),
    );
    let p = write(
        "rates.toml",
        "[emg]\nRF = \"A\"\n[[trial]]\nemg = \"synthetic_rates.csv\"\nstrikes = [0.0, 0.3]\nbin = \"Free\"\n".into(),
    );
    let e = dataset::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("synthetic_rates.csv") && e.contains("sampling"),
        "{e}"
    );
}

/// The example walk's hip, knee and ankle flexion, flexion positive, as data-set channels.
const SAGITTAL: &str = "[angles]\n\
    \"Hip Flex/Extension\" = { column = \"hip_flexion_r\", sign = 1.0 }\n\
    \"Knee Flex/Extension\" = { column = \"knee_angle_r\", sign = -1.0 }\n\
    \"Ankle Dorsi/Plantarflexion\" = { column = \"ankle_angle_r\", sign = 1.0 }\n";

/// The error `compare` (MM240-2D) gives for the data set `toml`, after checking that it wrote
/// nothing.
fn refused(dir: &Path, toml: &Path) -> String {
    use musclebench::benchmark::{self, Options};
    let o = Options {
        dataset: toml.display().to_string(),
        models: vec!["mm240-2d".into()],
        out: dir.join("out"),
        ..Options::default()
    };
    let e = benchmark::run(&o, &|_| {}).unwrap_err().to_string();
    assert!(!dir.join("out").exists(), "no partial output");
    e
}

/// `compare` (MM240-2D, rigid, two cycles) on a data set of the example walk's hip, knee and
/// ankle angles and the synthetic EMG as Rectus Femoris, its TOML opening with `head`.
fn compare_on_sagittal_angles(dir: &Path, head: &str) -> musclebench::benchmark::Outcome {
    use musclebench::benchmark::{self, Options};
    use musclebench::solve::Pipeline;
    let toml = write_data_set(
        dir,
        "subject01",
        &format!("{head}{SAGITTAL}[emg]\n\"Rectus Femoris\" = \"SYN\"\n"),
        "bin = \"Free\"\n",
    );
    let o = Options {
        dataset: toml.display().to_string(),
        models: vec!["mm240-2d".into()],
        pipelines: Some(vec![Pipeline::Rigid]),
        cycles: 2,
        out: dir.join("out"),
        ..Options::default()
    };
    benchmark::run(&o, &|_| {}).unwrap()
}

#[test]
fn compare_walks_a_user_data_set_and_scores_against_it() {
    let dir = tempfile::tempdir().unwrap();
    let outcome = compare_on_sagittal_angles(dir.path(), "");
    let row = |name: &str| {
        let r = outcome.table.rows.iter().find(|r| r.channel == name);
        r.unwrap_or_else(|| panic!("no row {name}")).pooled[0]
    };
    // The walk is made from the data set's own sagittal angles, so its kinematics follow them
    // up to the walk's Fourier fit and retargeting (degrees).
    for ch in [
        "Hip Flex/Extension",
        "Knee Flex/Extension",
        "Ankle Dorsi/Plantarflexion",
    ] {
        let c = row(ch);
        let (rmse, r) = (c.rmse.unwrap(), c.r.unwrap());
        eprintln!("{ch}: RMSE {rmse:.2} deg, r {r:.3}");
        assert!(rmse < 3.0 && r > 0.95, "{ch}: RMSE {rmse} deg, r {r}");
    }
    // The EMG channel is scored: a finite RMSE and a correlation in [-1, 1].
    let c = row("Rectus Femoris");
    assert!(c.rmse.unwrap().is_finite() && (-1.0..=1.0).contains(&c.r.unwrap()));
}

#[test]
fn compare_refuses_a_user_data_set_it_cannot_walk_naming_file_bin_and_channel() {
    let dir = tempfile::tempdir().unwrap();
    let toml = write_data_set(
        dir.path(),
        "knee_only",
        "[angles]\n\"Knee Flex/Extension\" = { column = \"knee_angle_r\", sign = -1.0 }\n",
        "bin = \"Free\"\n",
    );
    let e = refused(dir.path(), &toml);
    assert!(
        e.contains("knee_only.toml") && e.contains("`Free`") && e.contains("Hip Flex/Extension"),
        "{e}"
    );
}

#[test]
fn a_data_set_with_scale_factors_adds_the_scaled_models_walked_at_their_own_size() {
    let dir = tempfile::tempdir().unwrap();
    // Synthetic factors (named so): the whole body 10% larger.
    std::fs::write(dir.path().join("synthetic_scale.toml"), "default = 1.1\n").unwrap();
    let outcome = compare_on_sagittal_angles(dir.path(), "scale = \"synthetic_scale.toml\"\n");
    assert_eq!(
        outcome.table.models,
        ["MM240-2D rigid", "MM240-2D scaled rigid"]
    );
    let d = |model: &str| {
        outcome
            .diagnostics
            .iter()
            .find(|d| d.model == model)
            .unwrap_or_else(|| panic!("no diagnostics for {model}"))
    };
    let (plain, scaled) = (d("mm240-2d"), d("mm240-2d-scaled"));
    // Hof's dimensionless walk: speed scales with sqrt(leg length), stride time too.
    let ratio = 1.1_f64.sqrt();
    assert!(
        (scaled.speed_m_per_s / plain.speed_m_per_s - ratio).abs() < 1e-6,
        "speeds {} {}",
        plain.speed_m_per_s,
        scaled.speed_m_per_s
    );
    assert!((scaled.stride_time_s / plain.stride_time_s - ratio).abs() < 1e-6);
    // Both are scored, and the scaled model follows the subject's knee as the plain one does.
    let knee = outcome
        .table
        .rows
        .iter()
        .find(|r| r.channel == "Knee Flex/Extension")
        .unwrap();
    for cell in &knee.pooled {
        let (rmse, r) = (cell.rmse.unwrap(), cell.r.unwrap());
        assert!(rmse < 3.0 && r > 0.95, "knee RMSE {rmse} deg, r {r}");
    }
    for row in &outcome.table.rows {
        for cell in &row.pooled {
            if let Some(r) = cell.r {
                assert!((-1.0..=1.0).contains(&r), "{}: {r}", row.channel);
            }
        }
    }
}

#[test]
fn a_missing_scale_file_is_named_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let head = format!("scale = \"no_such_scale.toml\"\n{SAGITTAL}");
    let toml = write_data_set(dir.path(), "subject01", &head, "bin = \"Free\"\n");
    let e = refused(dir.path(), &toml);
    assert!(e.contains("no_such_scale.toml"), "{e}");
}
