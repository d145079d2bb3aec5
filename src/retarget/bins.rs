//! Data-set bins as walks: a built-in data set's speed bin by name, and any bin's angle
//! waveforms under the walk's channel names ([`super::walk::LEG_CHANNELS`]), with Schwartz
//! 2008's Free timing where the bin has none.

use std::collections::BTreeMap;

use super::RetargetError;
use super::walk;
use crate::io::gaitdata::{Band, SpeedBin};

/// A dataset motion: `schwartz2008[:BIN]` (default bin Free) or `falisse2019`.
pub fn dataset_bin(motion: &str) -> Result<SpeedBin, RetargetError> {
    let (set, bin) = motion.split_once(':').unwrap_or((motion, "Free"));
    match set {
        "schwartz2008" => {
            let data =
                crate::io::schwartz2008::load().map_err(|e| RetargetError::Data(e.to_string()))?;
            data.bins
                .into_iter()
                .find(|b| {
                    b.name.eq_ignore_ascii_case(bin)
                        || b.name.replace(' ', "").eq_ignore_ascii_case(bin)
                })
                .ok_or_else(|| {
                    RetargetError::Data(format!(
                        "schwartz2008 has no speed bin `{bin}` (bins: {})",
                        crate::io::schwartz2008::BINS.join(", ")
                    ))
                })
        }
        "falisse2019" => falisse_walk_bin(),
        other => Err(RetargetError::Data(format!(
            "`{other}`: not a motion file or data set this build can walk (schwartz2008[:BIN], falisse2019)"
        ))),
    }
}

/// Falisse 2019's natural-speed bin as a walk: its sagittal angles under the walk's channel
/// names (the knee made positive in flexion), the hip's frontal and transverse angles and the
/// pelvic tilt held at zero (the export has none), each waveform closed at 100 % by its first
/// sample. The export has no speed or cadence either, so the timing is Schwartz 2008's Free bin
/// (self-selected speed, dimensionless after Hof), scaled to the model's leg length.
fn falisse_walk_bin() -> Result<SpeedBin, RetargetError> {
    let data = crate::io::falisse2019::read(&crate::io::falisse2019::default_path())
        .map_err(|e| RetargetError::Data(e.to_string()))?;
    let mut angles = BTreeMap::new();
    for (from, to, sign) in [
        ("hip_flexion", walk::LEG_CHANNELS[0].0, 1.0),
        ("knee_angle", walk::LEG_CHANNELS[3].0, -1.0),
        ("ankle_angle", walk::LEG_CHANNELS[4].0, 1.0),
    ] {
        let b =
            data.bin.angles.get(from).ok_or_else(|| {
                RetargetError::Data(format!("falisse2019 has no `{from}` angles"))
            })?;
        let mean = b.mean.iter().map(|x| sign * x).collect();
        angles.insert(to.to_owned(), Band { mean, ..b.clone() });
    }
    walk_bin(&SpeedBin {
        name: crate::io::falisse2019::BIN.to_owned(),
        emg: data.bin.emg,
        angles,
        gait: None,
        grf: data.bin.grf,
        moments: BTreeMap::new(),
    })
}

/// A data set's speed bin as a walk: its angle waveforms under the walk's channel names (the
/// Schwartz 2008 names), each closed at 100 % by its first sample; the hip's frontal and
/// transverse angles and the pelvic tilt held at zero where the bin has none. A bin without
/// speed and cadence (a user data set, Falisse 2019's export) walks with Schwartz 2008's Free
/// timing (self-selected speed, dimensionless after Hof, so scaled to the model's leg length).
pub fn walk_bin(bin: &SpeedBin) -> Result<SpeedBin, RetargetError> {
    let closed = |b: &Band| {
        let mut b = b.clone();
        if b.pct_gait.last().is_some_and(|&p| p < 100.0) {
            b.pct_gait.push(100.0);
            b.mean.push(b.mean[0]);
            b.sd.push(b.sd[0]);
        }
        b
    };
    let sagittal = [0, 3, 4].map(|i| walk::LEG_CHANNELS[i].0);
    let mut angles = BTreeMap::new();
    for ch in sagittal {
        let b = bin.angles.get(ch).ok_or_else(|| {
            RetargetError::Data(format!(
                "speed bin `{}` has no `{ch}` angles to walk (it needs {})",
                bin.name,
                sagittal.join(", ")
            ))
        })?;
        angles.insert(ch.to_owned(), closed(b));
    }
    let flat = {
        let b = &angles[sagittal[0]];
        Band {
            pct_gait: b.pct_gait.clone(),
            mean: vec![0.0; b.mean.len()],
            sd: vec![0.0; b.mean.len()],
        }
    };
    for ch in [
        walk::LEG_CHANNELS[1].0,
        walk::LEG_CHANNELS[2].0,
        walk::PELVIC_TILT,
    ] {
        let band = bin
            .angles
            .get(ch)
            .map(closed)
            .unwrap_or_else(|| flat.clone());
        angles.insert(ch.to_owned(), band);
    }
    let gait = match bin.gait {
        Some(g) => Some(g),
        None => dataset_bin("schwartz2008:Free")?.gait,
    };
    Ok(SpeedBin {
        name: bin.name.clone(),
        emg: bin.emg.clone(),
        angles,
        gait,
        grf: bin.grf.clone(),
        moments: bin.moments.clone(),
    })
}
