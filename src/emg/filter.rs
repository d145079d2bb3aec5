//! Digital Butterworth filters as second-order sections, and zero-phase (forward-backward)
//! filtering, after scipy.signal's `butter(..., output='sos')` and `sosfiltfilt`.
//!
//! Design: the analog prototype's poles, prewarped (K = tan(pi fc / fs)) and mapped by the
//! bilinear transform, so the single-pass magnitude is exactly
//! |H|^2 = 1 / (1 + (tan(w/2) / K)^(2n)) (low-pass) or 1 / (1 + (K / tan(w/2))^(2n))
//! (high-pass), -3 dB at the cutoff. A band-pass is a high-pass and a low-pass in cascade.

use std::f64::consts::PI;

/// One biquad: b0 + b1 z^-1 + b2 z^-2 over 1 + a1 z^-1 + a2 z^-2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b: [f64; 3],
    pub a: [f64; 3],
}

/// A cascade of biquads.
#[derive(Debug, Clone, PartialEq)]
pub struct Sos {
    pub sections: Vec<Biquad>,
}

/// Errors in filter design.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    #[error("cutoff {cutoff} Hz must lie in (0, {nyquist}) Hz (the Nyquist frequency at {fs} Hz)")]
    Cutoff { cutoff: f64, nyquist: f64, fs: f64 },
    #[error("filter order must be at least 1")]
    Order,
    #[error(
        "signal of {len} samples is too short for zero-phase filtering (needs more than {pad})"
    )]
    TooShort { len: usize, pad: usize },
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Low,
    High,
}

fn design(order: usize, cutoff: f64, fs: f64, kind: Kind) -> Result<Sos, FilterError> {
    if order == 0 {
        return Err(FilterError::Order);
    }
    let nyquist = fs / 2.0;
    if !(cutoff > 0.0 && cutoff < nyquist) {
        return Err(FilterError::Cutoff {
            cutoff,
            nyquist,
            fs,
        });
    }
    let k = (PI * cutoff / fs).tan();
    let k2 = k * k;
    let mut sections = Vec::new();
    for i in 0..order / 2 {
        // Pole pair of the normalised prototype: damping zeta = sin((2i+1) pi / (2n)).
        let zeta = ((2 * i + 1) as f64 * PI / (2 * order) as f64).sin();
        let a0 = 1.0 + 2.0 * zeta * k + k2;
        let a = [1.0, 2.0 * (k2 - 1.0) / a0, (1.0 - 2.0 * zeta * k + k2) / a0];
        let b = match kind {
            Kind::Low => [k2 / a0, 2.0 * k2 / a0, k2 / a0],
            Kind::High => [1.0 / a0, -2.0 / a0, 1.0 / a0],
        };
        sections.push(Biquad { b, a });
    }
    if order % 2 == 1 {
        let a = [1.0, (k - 1.0) / (k + 1.0), 0.0];
        let b = match kind {
            Kind::Low => [k / (1.0 + k), k / (1.0 + k), 0.0],
            Kind::High => [1.0 / (1.0 + k), -1.0 / (1.0 + k), 0.0],
        };
        sections.push(Biquad { b, a });
    }
    Ok(Sos { sections })
}

impl Sos {
    /// Butterworth low-pass of `order` at `cutoff` Hz for sampling rate `fs`.
    pub fn lowpass(order: usize, cutoff: f64, fs: f64) -> Result<Sos, FilterError> {
        design(order, cutoff, fs, Kind::Low)
    }

    /// Butterworth high-pass.
    pub fn highpass(order: usize, cutoff: f64, fs: f64) -> Result<Sos, FilterError> {
        design(order, cutoff, fs, Kind::High)
    }

    /// Band-pass: a high-pass at `low` then a low-pass at `high`, each of `order`.
    pub fn bandpass(order: usize, low: f64, high: f64, fs: f64) -> Result<Sos, FilterError> {
        let mut s = Sos::highpass(order, low, fs)?;
        s.sections.extend(Sos::lowpass(order, high, fs)?.sections);
        Ok(s)
    }

    /// |H(e^{i w})| at frequency `f` Hz.
    pub fn magnitude(&self, f: f64, fs: f64) -> f64 {
        let w = 2.0 * PI * f / fs;
        let (c1, s1, c2, s2) = (w.cos(), w.sin(), (2.0 * w).cos(), (2.0 * w).sin());
        self.sections
            .iter()
            .map(|q| {
                let (nr, ni) = (
                    q.b[0] + q.b[1] * c1 + q.b[2] * c2,
                    -q.b[1] * s1 - q.b[2] * s2,
                );
                let (dr, di) = (
                    q.a[0] + q.a[1] * c1 + q.a[2] * c2,
                    -q.a[1] * s1 - q.a[2] * s2,
                );
                ((nr * nr + ni * ni) / (dr * dr + di * di)).sqrt()
            })
            .product()
    }

    /// Steady-state initial conditions for a unit step (scipy's `sosfilt_zi`), per section in
    /// transposed direct form II.
    fn zi(&self) -> Vec<[f64; 2]> {
        let mut scale = 1.0;
        self.sections
            .iter()
            .map(|q| {
                let g = (q.b[0] + q.b[1] + q.b[2]) / (1.0 + q.a[1] + q.a[2]);
                let z2 = q.b[2] - q.a[2] * g;
                let z1 = q.b[1] - q.a[1] * g + z2;
                let z = [z1 * scale, z2 * scale];
                scale *= g;
                z
            })
            .collect()
    }

    /// Filters `x` in place once, forward, from states `z`.
    fn run(&self, x: &mut [f64], mut z: Vec<[f64; 2]>) {
        for v in x.iter_mut() {
            let mut s = *v;
            for (q, zq) in self.sections.iter().zip(z.iter_mut()) {
                let y = q.b[0] * s + zq[0];
                zq[0] = q.b[1] * s - q.a[1] * y + zq[1];
                zq[1] = q.b[2] * s - q.a[2] * y;
                s = y;
            }
            *v = s;
        }
    }

    /// Single-pass (causal) filtering from rest.
    pub fn filter(&self, x: &[f64]) -> Vec<f64> {
        let mut y = x.to_vec();
        self.run(&mut y, vec![[0.0; 2]; self.sections.len()]);
        y
    }

    /// Zero-phase filtering (scipy's `sosfiltfilt` defaults): odd extension by
    /// 3 (2 n_sections + 1) samples at each end, steady-state initial conditions, forward then
    /// backward. The magnitude response is |H|^2 and the phase is zero.
    pub fn filtfilt(&self, x: &[f64]) -> Result<Vec<f64>, FilterError> {
        let pad = 3 * (2 * self.sections.len() + 1);
        let n = x.len();
        if n <= pad {
            return Err(FilterError::TooShort { len: n, pad });
        }
        let mut ext = Vec::with_capacity(n + 2 * pad);
        ext.extend((1..=pad).rev().map(|i| 2.0 * x[0] - x[i]));
        ext.extend_from_slice(x);
        ext.extend((n - pad - 1..n - 1).rev().map(|i| 2.0 * x[n - 1] - x[i]));
        let zi = self.zi();
        let scaled = |z: &Vec<[f64; 2]>, v: f64| z.iter().map(|s| [s[0] * v, s[1] * v]).collect();
        let z = scaled(&zi, ext[0]);
        self.run(&mut ext, z);
        ext.reverse();
        let z = scaled(&zi, ext[0]);
        self.run(&mut ext, z);
        ext.reverse();
        Ok(ext[pad..pad + n].to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact magnitude of a bilinear-transformed Butterworth filter.
    fn closed_form(f: f64, fc: f64, fs: f64, n: i32, high: bool) -> f64 {
        let r = (PI * f / fs).tan() / (PI * fc / fs).tan();
        let r = if high { 1.0 / r } else { r };
        1.0 / (1.0 + r.powi(2 * n)).sqrt()
    }

    #[test]
    fn magnitude_is_the_butterworth_closed_form() {
        let fs = 1000.0;
        for n in [1, 2, 3, 4, 5] {
            let lp = Sos::lowpass(n as usize, 6.0, fs).unwrap();
            let hp = Sos::highpass(n as usize, 20.0, fs).unwrap();
            for f in [0.5, 3.0, 6.0, 12.0, 60.0, 200.0, 450.0] {
                assert!(
                    (lp.magnitude(f, fs) - closed_form(f, 6.0, fs, n, false)).abs() < 1e-9,
                    "lp n={n} f={f}"
                );
                assert!(
                    (hp.magnitude(f, fs) - closed_form(f, 20.0, fs, n, true)).abs() < 1e-9,
                    "hp n={n} f={f}"
                );
            }
            // -3 dB exactly at the cutoff.
            assert!((lp.magnitude(6.0, fs) - 0.5f64.sqrt()).abs() < 1e-12);
            // Roll-off: a decade above the cutoff, close to -20 n dB (digital warping aside).
            let db = 20.0 * lp.magnitude(60.0, fs).log10();
            assert!(
                (db + 20.0 * n as f64).abs() < 0.5 + 0.2 * n as f64,
                "n={n}: {db} dB"
            );
        }
    }

    #[test]
    fn filtfilt_has_zero_phase_and_squared_magnitude() {
        let fs = 1000.0;
        let lp = Sos::lowpass(4, 6.0, fs).unwrap();
        let f = 4.0;
        let x: Vec<f64> = (0..4000)
            .map(|i| (2.0 * PI * f * i as f64 / fs).sin())
            .collect();
        let y = lp.filtfilt(&x).unwrap();
        let gain = lp.magnitude(f, fs).powi(2);
        // Away from the ends the output is the input scaled by |H|^2, not shifted.
        for i in 1000..3000 {
            assert!(
                (y[i] - gain * x[i]).abs() < 1e-6,
                "sample {i}: {} vs {}",
                y[i],
                gain * x[i]
            );
        }
        // A constant passes unchanged (steady-state initial conditions, unit DC gain).
        let c = lp.filtfilt(&vec![3.5; 500]).unwrap();
        assert!(c.iter().all(|v| (v - 3.5).abs() < 1e-9));
    }

    #[test]
    fn bad_designs_are_refused() {
        assert!(matches!(
            Sos::lowpass(4, 600.0, 1000.0),
            Err(FilterError::Cutoff { .. })
        ));
        assert!(matches!(
            Sos::lowpass(0, 6.0, 1000.0),
            Err(FilterError::Order)
        ));
        let s = Sos::lowpass(4, 6.0, 1000.0).unwrap();
        assert!(matches!(
            s.filtfilt(&[1.0; 10]),
            Err(FilterError::TooShort { .. })
        ));
    }
}
