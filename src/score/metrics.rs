//! RMSE and Pearson's r between two equally long series (e.g. pooled gait-cycle waveforms).

/// Errors of the metrics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricError {
    #[error("{what}: human has {human} points, model {model}")]
    Length {
        what: String,
        human: usize,
        model: usize,
    },
    #[error("{what}: no points")]
    Empty { what: String },
    #[error("{what}: a value is not finite")]
    NonFinite { what: String },
}

fn check(what: &str, human: &[f64], model: &[f64]) -> Result<(), MetricError> {
    if human.len() != model.len() {
        return Err(MetricError::Length {
            what: what.into(),
            human: human.len(),
            model: model.len(),
        });
    }
    if human.is_empty() {
        return Err(MetricError::Empty { what: what.into() });
    }
    if human.iter().chain(model).any(|v| !v.is_finite()) {
        return Err(MetricError::NonFinite { what: what.into() });
    }
    Ok(())
}

/// Root mean squared difference.
pub fn rmse(what: &str, human: &[f64], model: &[f64]) -> Result<f64, MetricError> {
    check(what, human, model)?;
    let ss: f64 = human
        .iter()
        .zip(model)
        .map(|(h, m)| (h - m) * (h - m))
        .sum();
    Ok((ss / human.len() as f64).sqrt())
}

/// Pearson's correlation coefficient; `None` when either series is constant (r undefined,
/// shown as "n/a").
pub fn pearson(what: &str, human: &[f64], model: &[f64]) -> Result<Option<f64>, MetricError> {
    check(what, human, model)?;
    // A constant series (to round-off) has no shape: r is undefined.
    let flat = |v: &[f64]| {
        let (lo, hi) = v
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        hi - lo <= 1e-12 * hi.abs().max(lo.abs()).max(f64::MIN_POSITIVE)
    };
    if flat(human) || flat(model) {
        return Ok(None);
    }
    let n = human.len() as f64;
    let (mh, mm) = (human.iter().sum::<f64>() / n, model.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (h, m) in human.iter().zip(model) {
        let (dx, dy) = (h - mh, m - mm);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx == 0.0 || syy == 0.0 {
        return Ok(None);
    }
    Ok(Some((sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_calculated_values() {
        // By hand: differences (1, -1, 2, 0) -> mean square 6/4 -> rmse sqrt(1.5).
        let h = [1.0, 2.0, 3.0, 4.0];
        let m = [0.0, 3.0, 1.0, 4.0];
        assert!((rmse("t", &h, &m).unwrap() - 1.5f64.sqrt()).abs() < 1e-15);
        // r: means 2.5 and 2; dx = (-1.5, -.5, .5, 1.5), dy = (-2, 1, -1, 2);
        // sxy = 3 - .5 - .5 + 3 = 5, sxx = 5, syy = 10 -> r = 5 / sqrt(50).
        assert!((pearson("t", &h, &m).unwrap().unwrap() - 5.0 / 50f64.sqrt()).abs() < 1e-15);
        // Shape only: an affine copy correlates perfectly, an inverted one at -1.
        let up: Vec<f64> = h.iter().map(|v| 3.0 * v + 7.0).collect();
        let down: Vec<f64> = h.iter().map(|v| -0.5 * v).collect();
        assert!((pearson("t", &h, &up).unwrap().unwrap() - 1.0).abs() < 1e-15);
        assert!((pearson("t", &h, &down).unwrap().unwrap() + 1.0).abs() < 1e-15);
        assert_eq!(pearson("t", &h, &[2.0; 4]).unwrap(), None);
    }

    #[test]
    fn mismatched_or_bad_series_are_refused() {
        assert!(matches!(
            rmse("soleus", &[1.0], &[1.0, 2.0]),
            Err(MetricError::Length { .. })
        ));
        assert!(matches!(
            rmse("soleus", &[], &[]),
            Err(MetricError::Empty { .. })
        ));
        assert!(matches!(
            pearson("soleus", &[1.0, f64::NAN], &[1.0, 2.0]),
            Err(MetricError::NonFinite { .. })
        ));
    }
}

#[cfg(test)]
mod flat_tests {
    use super::*;

    #[test]
    fn a_constant_up_to_round_off_has_no_correlation() {
        // 0.1 + 0.2 != 0.3 in binary; the series is still flat.
        let flat = [0.3, 0.1 + 0.2, 0.3, 0.30000000000000004];
        assert_eq!(pearson("t", &[1.0, 2.0, 3.0, 4.0], &flat).unwrap(), None);
    }
}
