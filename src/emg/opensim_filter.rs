//! OpenSim's own low-pass for coordinates, as its InverseDynamicsTool and AnalyzeTool apply it
//! with `lowpass_cutoff_frequency_for_coordinates`: `Storage::pad(size / 2)` then
//! `Storage::lowpassIIR(cutoff)`, which is `Signal::Pad` (the signal reflected about each end
//! and negated about the end value, keeping value and slope) and `Signal::LowpassIIR` (a
//! third-order Butterworth, bilinear transform with prewarping, run forward then backward; the
//! first four samples of each pass are copied, not filtered). Reproduced sample for sample so
//! that kinematics here are OpenSim's (opensim-core, OpenSim/Common/Signal.cpp).

/// `Signal::Pad`: `pad` samples before and after, reflected and negated about the end values.
pub fn pad(x: &[f64], pad: usize) -> Vec<f64> {
    let n = x.len();
    assert!(pad < n, "pad {pad} must be shorter than the signal ({n})");
    let mut out = Vec::with_capacity(n + 2 * pad);
    out.extend((1..=pad).rev().map(|j| 2.0 * x[0] - x[j]));
    out.extend_from_slice(x);
    out.extend((0..pad).map(|i| 2.0 * x[n - 1] - x[n - 2 - i]));
    out
}

/// `Signal::LowpassIIR`: third-order Butterworth at `cutoff` Hz (limited to 0.49 of the
/// sampling rate, as OpenSim does), sample interval `dt`, forward and backward.
pub fn lowpass_iir(x: &[f64], dt: f64, cutoff: f64) -> Vec<f64> {
    let n = x.len();
    let fc = cutoff.min(0.49 / dt);
    let wa = (std::f64::consts::PI * fc * dt).tan();
    let (wa2, wa3) = (wa * wa, wa * wa * wa);
    let denom = (wa + 1.0) * (wa2 + wa + 1.0);
    let a = [
        wa3 / denom,
        3.0 * wa3 / denom,
        3.0 * wa3 / denom,
        wa3 / denom,
    ];
    let b = [
        1.0,
        (3.0 * wa3 + 2.0 * wa2 - 2.0 * wa - 3.0) / denom,
        (3.0 * wa3 - 2.0 * wa2 - 2.0 * wa + 3.0) / denom,
        (wa - 1.0) * (wa2 - wa + 1.0) / denom,
    ];
    let pass = |s: &[f64]| {
        let mut f = vec![0.0; n];
        f[..4.min(n)].copy_from_slice(&s[..4.min(n)]);
        for i in 3..n {
            f[i] = a[0] * s[i] + a[1] * s[i - 1] + a[2] * s[i - 2] + a[3] * s[i - 3]
                - b[1] * f[i - 1]
                - b[2] * f[i - 2]
                - b[3] * f[i - 3];
        }
        f
    };
    let mut f = pass(x);
    f.reverse();
    let mut g = pass(&f);
    g.reverse();
    g
}

/// What the tools do to one coordinate: pad by half its length, filter, and return the padded,
/// filtered signal with the pad length (the signal's own samples are `[pad, pad + n)`).
pub fn lowpass_padded(x: &[f64], dt: f64, cutoff: f64) -> (Vec<f64>, usize) {
    let p = x.len() / 2;
    (lowpass_iir(&pad(x, p), dt, cutoff), p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padding_keeps_value_and_slope_at_the_ends() {
        let x = [1.0, 2.0, 4.0, 7.0, 11.0];
        let p = pad(&x, 2);
        // Before: 2 x0 - x2, 2 x0 - x1; after: 2 x4 - x3, 2 x4 - x2.
        assert_eq!(p, vec![-2.0, 0.0, 1.0, 2.0, 4.0, 7.0, 11.0, 15.0, 18.0]);
    }

    #[test]
    fn the_filter_passes_a_line_and_halves_power_at_the_cutoff() {
        // A ramp padded the OpenSim way is a longer ramp; a Butterworth passes it unchanged
        // away from the copied first samples.
        let x: Vec<f64> = (0..200).map(|i| 0.5 * i as f64).collect();
        let (y, p) = lowpass_padded(&x, 0.01, 6.0);
        for i in 0..200 {
            assert!(
                (y[p + i] - x[i]).abs() < 1e-7,
                "{i}: {} vs {}",
                y[p + i],
                x[i]
            );
        }
        // Forward and backward: |H|^2 of a third-order Butterworth, 1/2 at the cutoff (the
        // bilinear transform is prewarped to it). A long 6 Hz sine at 100 Hz: the RMS over the
        // middle 60 whole periods is the amplitude over sqrt(2).
        let dt = 0.01;
        let s: Vec<f64> = (0..4000)
            .map(|i| (2.0 * std::f64::consts::PI * 6.0 * i as f64 * dt).sin())
            .collect();
        let y = lowpass_iir(&s, dt, 6.0);
        let rms = (y[1500..2500].iter().map(|v| v * v).sum::<f64>() / 1000.0).sqrt();
        assert!((rms * 2f64.sqrt() - 0.5).abs() < 1e-6, "{rms}");
    }
}
