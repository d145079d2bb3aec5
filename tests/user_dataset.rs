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

#[test]
fn a_user_data_set_gives_cycles_of_its_ik_and_emg() {
    let ik = opensim_convert::Storage::read(gait10("subject01_walk_IK.mot")).unwrap();
    let (t0, t1) = (ik.time[0], ik.time[ik.time.len() - 1]);
    let dir = tempfile::tempdir().unwrap();
    write_synthetic_emg(&dir.path().join("synthetic_emg.csv"), t0, t1);
    let toml = dir.path().join("subject01.toml");
    std::fs::write(
        &toml,
        format!(
            "mass = 72.0\n[bins]\nSlow = [0.0, 1.0]\nFree = [1.0, 1.6]\n\
             [angles]\n\"Knee Flex/Extension\" = {{ column = \"knee_angle_r\", sign = -1.0 }}\n\
             [emg]\n\"Rectus Femoris\" = \"SYN\"\n\
             [[trial]]\nik = {ik:?}\ngrf = {grf:?}\nemg = \"synthetic_emg.csv\"\nspeed = 1.2\n",
            ik = gait10("subject01_walk_IK.mot"),
            grf = gait10("subject01_walk_grf.mot"),
        ),
    )
    .unwrap();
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
