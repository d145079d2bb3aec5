//! Perry and Burnfield's adult normative EMG (Gait Analysis: Normal and Pathological Function;
//! digitised by the OpenSim Moco authors, ../shared/data/mocopaper/
//! PerryBurnfieldElectromyography.csv): 25 muscles in percent of maximal voluntary contraction
//! at each percent of the gait cycle (0..100, from heel strike), adults at self-selected speed.
//! One speed bin, `Adult`, EMG only (no kinematics): an adult reference to score recorded trials'
//! activations against (`compare score --human perry-burnfield`), beside Schwartz 2008's children.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::IoError;
use super::csv::Table;
use super::gaitdata::{Band, SpeedBin};

/// The data set's single speed bin.
pub const BIN: &str = "Adult";

/// Where the data set is looked for: ../shared/data/mocopaper beside the checkout.
pub fn default_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/mocopaper/PerryBurnfieldElectromyography.csv")
}

/// Reads the CSV: `percent_gait_cycle` then one column per muscle (%MVC, kept as 0..1).
pub fn read(path: &Path) -> Result<SpeedBin, IoError> {
    if !path.is_file() {
        return Err(IoError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "Perry and Burnfield's EMG not found; put PerryBurnfieldElectromyography.csv there",
            ),
        });
    }
    let t = Table::read(path)?;
    let pct = t.numbers("percent_gait_cycle")?;
    let bad = |line: usize, message: String| IoError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    if let Some(k) = (1..pct.len()).find(|&k| pct[k] <= pct[k - 1]) {
        return Err(bad(k + 2, "percent_gait_cycle does not increase".into()));
    }
    if pct.first() != Some(&0.0) || pct.last() != Some(&100.0) {
        return Err(bad(2, "percent_gait_cycle must run from 0 to 100".into()));
    }
    let mut emg = BTreeMap::new();
    for h in t.headers.iter().filter(|h| *h != "percent_gait_cycle") {
        let v = t.numbers(h)?;
        if let Some(k) = v.iter().position(|x| !(0.0..=100.0).contains(x)) {
            return Err(bad(
                k + 2,
                format!("column `{h}`: {} is not a percentage of MVC", v[k]),
            ));
        }
        emg.insert(
            h.clone(),
            Band {
                pct_gait: pct.clone(),
                mean: v.iter().map(|x| x / 100.0).collect(),
                sd: vec![0.0; v.len()],
            },
        );
    }
    Ok(SpeedBin {
        name: BIN.to_owned(),
        emg,
        angles: BTreeMap::new(),
        gait: None,
        grf: BTreeMap::new(),
        moments: BTreeMap::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_percentages_as_fractions_of_mvc() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("pb.csv");
        let mut text = "percent_gait_cycle,TibialisAnterior\n".to_owned();
        for k in 0..=100 {
            text.push_str(&format!("{k}.0,{}\n", k as f64 / 2.0));
        }
        std::fs::write(&p, text).unwrap();
        let bin = read(&p).unwrap();
        let ta = &bin.emg["TibialisAnterior"];
        assert_eq!(ta.mean.len(), 101);
        assert_eq!(ta.mean[100], 0.5);
        std::fs::write(&p, "percent_gait_cycle,TA\n0,10\n100,150\n").unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("pb.csv:3") && e.contains("150"), "{e}");
    }
}
