//! Order statistics of a Monte Carlo sample.

use crate::MonteCarloError;

/// The `p`-quantile of an ascending `sorted` sample by linear interpolation
/// between order statistics (Hyndman & Fan's definition 7, the default of R and
/// NumPy): with h = (n − 1)p, Q(p) = x₍⌊h⌋₎ + (h − ⌊h⌋)(x₍⌊h⌋+1₎ − x₍⌊h⌋₎),
/// indices from 0. `p` is clamped to [0, 1]. Infinite values are allowed and
/// sort last: a quantile that interpolates towards +∞ is +∞.
///
/// `None` for an empty sample or a NaN `p`.
///
/// ```
/// use adaptid_montecarlo::quantile;
/// let x = [1.0, 2.0, 3.0, 4.0, 5.0];
/// assert_eq!(quantile(&x, 0.5), Some(3.0));
/// assert_eq!(quantile(&x, 0.05), Some(1.2)); // h = 0.2
/// assert_eq!(quantile(&x, 0.95), Some(4.8));
/// assert_eq!(quantile(&[1.0, f64::INFINITY], 0.5), Some(f64::INFINITY));
/// assert_eq!(quantile(&[1.0, f64::INFINITY], 0.0), Some(1.0));
/// ```
pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() || p.is_nan() {
        return None;
    }
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let frac = h - lo as f64;
    let low = sorted[lo];
    if frac == 0.0 || lo + 1 >= sorted.len() {
        return Some(low);
    }
    let high = sorted[lo + 1];
    if high == low {
        // Also covers two equal infinities, where the difference would be NaN.
        return Some(low);
    }
    Some(low + frac * (high - low))
}

/// A summary of a sample: median, 5 % and 95 % quantiles ([`quantile`]'s
/// definition), extremes and mean.
///
/// Infinite values count (e.g. a settle time of +∞ for a run that never
/// settled): they sort last and pull the upper quantiles and the mean to +∞,
/// which is the honest answer when that many runs failed.
///
/// ```
/// use adaptid_montecarlo::Distribution;
/// let d = Distribution::of(&[3.0, 1.0, 2.0, f64::INFINITY])?;
/// assert_eq!((d.count, d.infinite, d.min, d.max), (4, 1, 1.0, f64::INFINITY));
/// assert_eq!(d.median, 2.5);
/// assert_eq!(d.q95, f64::INFINITY);
/// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distribution {
    /// Sample size.
    pub count: usize,
    /// How many values are infinite.
    pub infinite: usize,
    /// The median, Q(0.5).
    pub median: f64,
    /// Q(0.05).
    pub q05: f64,
    /// Q(0.95).
    pub q95: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
    /// The arithmetic mean.
    pub mean: f64,
}

impl Distribution {
    /// Summarises `values` (in any order).
    ///
    /// ```
    /// use adaptid_montecarlo::{Distribution, MonteCarloError};
    /// let d = Distribution::of(&[3.0, 1.0, 2.0, f64::INFINITY])?;
    /// assert_eq!((d.min, d.infinite), (1.0, 1));
    /// assert!(matches!(Distribution::of(&[1.0, f64::NAN]), Err(MonteCarloError::NotANumber { index: 1, .. })));
    /// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
    /// ```
    ///
    /// # Errors
    /// [`MonteCarloError::EmptySample`] for no values,
    /// [`MonteCarloError::NotANumber`] for a NaN (with its index).
    pub fn of(values: &[f64]) -> Result<Self, MonteCarloError> {
        const NAME: &str = "distribution";
        if let Some(index) = values.iter().position(|v| v.is_nan()) {
            return Err(MonteCarloError::NotANumber { name: NAME, index });
        }
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let q = |p| quantile(&sorted, p).ok_or(MonteCarloError::EmptySample { name: NAME });
        Ok(Self {
            count: sorted.len(),
            infinite: sorted.iter().filter(|v| v.is_infinite()).count(),
            median: q(0.5)?,
            q05: q(0.05)?,
            q95: q(0.95)?,
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            mean: sorted.iter().sum::<f64>() / sorted.len() as f64,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn definition_7_matches_numpy_linear() {
        // numpy.quantile([7, 1, 3, 9, 4, 10], [0.05, 0.5, 0.95]) = [1.5, 5.5, 9.75]
        let d = Distribution::of(&[7.0, 1.0, 3.0, 9.0, 4.0, 10.0]).unwrap();
        assert_eq!((d.q05, d.median, d.q95), (1.5, 5.5, 9.75));
        assert_eq!(d.mean, 34.0 / 6.0);
    }

    #[test]
    fn one_value_is_every_quantile_and_nan_is_rejected() {
        let d = Distribution::of(&[2.5]).unwrap();
        assert_eq!(
            (d.q05, d.median, d.q95, d.min, d.max),
            (2.5, 2.5, 2.5, 2.5, 2.5)
        );
        assert_eq!(
            Distribution::of(&[1.0, f64::NAN]),
            Err(MonteCarloError::NotANumber {
                name: "distribution",
                index: 1
            })
        );
        assert_eq!(
            quantile(&[f64::INFINITY, f64::INFINITY], 0.5),
            Some(f64::INFINITY)
        );
    }
}
