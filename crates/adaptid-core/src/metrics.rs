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
    let mut settling = Settling::new(target, band);
    for (t, v) in samples {
        settling.push(t, v);
    }
    settling.settle_time()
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

/// [`settle_time`] computed along a run, one sample at a time, so that a
/// caller can feed it every integration step without keeping the series.
///
/// ```
/// use adaptid_core::metrics::{settle_time, Settling};
/// let samples = [(0.0, 0.0), (1.0, 1.5), (2.0, 0.99), (3.0, 1.01), (4.0, 1.0)];
/// let mut s = Settling::new(1.0, 0.02);
/// samples.iter().for_each(|&(t, v)| s.push(t, v));
/// assert_eq!(s.settle_time(), settle_time(samples, 1.0, 0.02));
/// s.push(5.0, 2.0); // leaves the band: not settled
/// assert_eq!(s.settle_time(), None);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settling {
    target: f64,
    tolerance: f64,
    since: Option<f64>,
}

impl Settling {
    /// Settling into `band·|target|` around `target`, no sample seen yet.
    ///
    /// ```
    /// use adaptid_core::metrics::Settling;
    /// assert_eq!(Settling::new(2.0, 0.1).settle_time(), None);
    /// ```
    pub fn new(target: f64, band: f64) -> Self {
        Self {
            target,
            tolerance: band * target.abs(),
            since: None,
        }
    }

    /// The sample `v` at time `t` (times increasing). A NaN is outside the band.
    ///
    /// ```
    /// use adaptid_core::metrics::Settling;
    /// let mut s = Settling::new(2.0, 0.1); // the band is [1.8, 2.2]
    /// s.push(0.0, 2.1);
    /// s.push(1.0, f64::NAN);
    /// s.push(2.0, 1.9);
    /// assert_eq!(s.settle_time(), Some(2.0));
    /// ```
    pub fn push(&mut self, t: f64, v: f64) {
        if (v - self.target).abs() <= self.tolerance {
            self.since.get_or_insert(t);
        } else {
            self.since = None;
        }
    }

    /// The settle time of the samples so far: as [`settle_time`] of them.
    ///
    /// ```
    /// use adaptid_core::metrics::Settling;
    /// let mut s = Settling::new(1.0, 0.02);
    /// s.push(0.5, 1.0);
    /// s.push(1.5, 1.01);
    /// assert_eq!(s.settle_time(), Some(0.5));
    /// ```
    pub fn settle_time(&self) -> Option<f64> {
        self.since
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settling_along_a_run_is_the_settle_time_of_its_samples_so_far() {
        // In and out of a 2 % band around −3 (|target| sets the width), a NaN
        // (outside) and a return into the band.
        let samples = [
            (0.0, 0.0),
            (0.1, -3.05),
            (0.2, -2.95),
            (0.3, -3.1),
            (0.4, f64::NAN),
            (0.5, -3.0),
            (0.6, -2.99),
        ];
        let mut s = Settling::new(-3.0, 0.02);
        assert_eq!(s.settle_time(), None);
        for (k, &(t, v)) in samples.iter().enumerate() {
            s.push(t, v);
            assert_eq!(
                s.settle_time(),
                settle_time(samples[..=k].iter().copied(), -3.0, 0.02)
            );
        }
        assert_eq!(s.settle_time(), Some(0.5));
    }
}
