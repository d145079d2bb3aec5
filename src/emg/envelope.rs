//! Raw EMG to a linear envelope, the field's standard chain (e.g. SENIAM; Winter, Biomechanics
//! and Motor Control of Human Movement): remove the DC offset, zero-phase Butterworth band-pass
//! (default 20-450 Hz; raw EMG sampled below twice the upper edge is refused), full-wave rectification, zero-phase
//! low-pass (default 6 Hz). Then normalisation per channel, and an optional electromechanical
//! delay shift.

use super::filter::{FilterError, Sos};

/// Envelope settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeSettings {
    pub band_low_hz: f64,
    pub band_high_hz: f64,
    pub lowpass_hz: f64,
    /// Order of each Butterworth stage (each pass; zero-phase doubles it).
    pub order: usize,
}

impl Default for EnvelopeSettings {
    fn default() -> Self {
        EnvelopeSettings {
            band_low_hz: 20.0,
            band_high_hz: 450.0,
            lowpass_hz: 6.0,
            order: 4,
        }
    }
}

/// Errors of the envelope stage, naming the channel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvelopeError {
    #[error("EMG channel `{channel}`: sample {index} is not finite")]
    NonFinite { channel: String, index: usize },
    #[error("EMG channel `{channel}` is flat (all samples equal): no signal")]
    Flat { channel: String },
    #[error(
        "EMG channel `{channel}`: sampled at {fs} Hz, below twice the band-pass's upper edge \
         ({high} Hz); give envelope.band_high_hz under {} Hz, or emg_kind = \"envelope\" for an \
         envelope", fs / 2.0
    )]
    Rate { channel: String, fs: f64, high: f64 },
    #[error("EMG channel `{channel}`: {source}")]
    Filter {
        channel: String,
        source: FilterError,
    },
}

/// The linear envelope of one raw channel sampled at `fs` Hz.
pub fn envelope(
    channel: &str,
    raw: &[f64],
    fs: f64,
    s: &EnvelopeSettings,
) -> Result<Vec<f64>, EnvelopeError> {
    if let Some(index) = raw.iter().position(|v| !v.is_finite()) {
        return Err(EnvelopeError::NonFinite {
            channel: channel.into(),
            index,
        });
    }
    if raw.windows(2).all(|w| w[0] == w[1]) {
        return Err(EnvelopeError::Flat {
            channel: channel.into(),
        });
    }
    let filter_err = |source| EnvelopeError::Filter {
        channel: channel.into(),
        source,
    };
    let mean = raw.iter().sum::<f64>() / raw.len() as f64;
    let centred: Vec<f64> = raw.iter().map(|v| v - mean).collect();
    // A band reaching past Nyquist cannot be filtered: the recording is not raw EMG at the
    // rate the band-pass needs (or it is already an envelope).
    let high = s.band_high_hz;
    if fs.partial_cmp(&(2.0 * high)) != Some(std::cmp::Ordering::Greater) {
        return Err(EnvelopeError::Rate {
            channel: channel.into(),
            fs,
            high,
        });
    }
    let band = Sos::bandpass(s.order, s.band_low_hz, high, fs).map_err(filter_err)?;
    let rectified: Vec<f64> = band
        .filtfilt(&centred)
        .map_err(filter_err)?
        .iter()
        .map(|v| v.abs())
        .collect();
    let low = Sos::lowpass(s.order, s.lowpass_hz, fs).map_err(filter_err)?;
    low.filtfilt(&rectified).map_err(filter_err)
}

/// Divides every value by `peak` (e.g. the peak of the trial-mean envelope, or an MVC value).
pub fn normalise(channel: &str, env: &mut [f64], peak: f64) -> Result<(), EnvelopeError> {
    if !(peak.is_finite() && peak > 0.0) {
        return Err(EnvelopeError::Flat {
            channel: channel.into(),
        });
    }
    env.iter_mut().for_each(|v| *v /= peak);
    Ok(())
}

/// Shifts an envelope later by an electromechanical delay (s), so EMG lines up with the force it
/// precedes; the first value fills the start. A delay of 0 returns the envelope unchanged.
pub fn delay(env: &[f64], fs: f64, seconds: f64) -> Vec<f64> {
    let d = (seconds * fs).round().max(0.0) as usize;
    let first = env.first().copied().unwrap_or(0.0);
    (0..env.len())
        .map(|i| if i < d { first } else { env[i - d] })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn envelope_of_an_amplitude_modulated_carrier_follows_the_modulation() {
        // Synthetic (named so): a 100 Hz carrier with a 1 Hz raised-cosine amplitude. The
        // envelope of |sin| is the amplitude times 2/pi (mean of a rectified sine).
        let fs = 2000.0;
        let n = 8000;
        let amp = |t: f64| 1.0 + 0.5 * (2.0 * PI * 1.0 * t).cos();
        let raw: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                0.3 + amp(t) * (2.0 * PI * 100.0 * t).sin()
            })
            .collect();
        let env = envelope("synthetic", &raw, fs, &EnvelopeSettings::default()).unwrap();
        for i in (2000..6000).step_by(250) {
            let t = i as f64 / fs;
            // The 6 Hz zero-phase low-pass passes 1 Hz with gain |H(1)|^2 ~ 1.
            let want = 2.0 / PI * amp(t);
            assert!(
                (env[i] - want).abs() < 0.02 * want,
                "t={t}: {} vs {want}",
                env[i]
            );
        }
    }

    #[test]
    fn delay_shifts_by_whole_samples() {
        let e = [1.0, 2.0, 3.0, 4.0, 5.0];
        // 20 ms at 100 Hz is 2 samples.
        assert_eq!(delay(&e, 100.0, 0.02), vec![1.0, 1.0, 1.0, 2.0, 3.0]);
        assert_eq!(delay(&e, 100.0, 0.0), e.to_vec());
    }

    #[test]
    fn bad_channels_are_named() {
        let e = envelope(
            "tibant",
            &[0.0, f64::NAN, 1.0],
            1000.0,
            &EnvelopeSettings::default(),
        );
        assert_eq!(
            e,
            Err(EnvelopeError::NonFinite {
                channel: "tibant".into(),
                index: 1
            })
        );
        let e = envelope("soleus", &[2.0; 100], 1000.0, &EnvelopeSettings::default());
        assert_eq!(
            e,
            Err(EnvelopeError::Flat {
                channel: "soleus".into()
            })
        );
        assert!(normalise("x", &mut [1.0], 0.0).is_err());
    }
}
