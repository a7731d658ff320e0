//! Convergence figures of an estimate's time series.

/// The time after which a sampled signal stays within a relative band around
/// its target: the earliest sample time `t_k` such that every sample from `k`
/// on satisfies `|v − target| ≤ band·|target|`.
///
/// Returns `None` if the last sample is outside the band (it has not settled),
/// or if there are no samples. The resolution is the sampling interval.
///
/// ```
/// use adaptid_core::metrics::settle_time;
/// let samples = [(0.0, 0.0), (1.0, 1.5), (2.0, 0.99), (3.0, 1.01), (4.0, 1.0)];
/// assert_eq!(settle_time(samples, 1.0, 0.02), Some(2.0));
/// assert_eq!(settle_time([(0.0, 1.0), (1.0, 2.0)], 1.0, 0.02), None);
/// ```
pub fn settle_time<I>(samples: I, target: f64, band: f64) -> Option<f64>
where
    I: IntoIterator<Item = (f64, f64)>,
{
    let tolerance = band * target.abs();
    let mut settled_since = None;
    for (t, v) in samples {
        if (v - target).abs() <= tolerance {
            settled_since.get_or_insert(t);
        } else {
            settled_since = None;
        }
    }
    settled_since
}

/// The largest |v − target| / |target| over the samples at or after `from`
/// (0 if there are none).
///
/// ```
/// use adaptid_core::metrics::peak_relative_error;
/// let samples = [(0.0, 0.0), (1.0, 1.5), (2.0, 0.9)];
/// assert_eq!(peak_relative_error(samples, 1.0, 0.5), 0.5);
/// ```
pub fn peak_relative_error<I>(samples: I, target: f64, from: f64) -> f64
where
    I: IntoIterator<Item = (f64, f64)>,
{
    samples
        .into_iter()
        .filter(|&(t, _)| t >= from)
        .map(|(_, v)| (v - target).abs() / target.abs())
        .fold(0.0, f64::max)
}
