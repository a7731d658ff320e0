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
/// definition), extremes and mean, and how well the batch determined the mean:
/// its standard error and a 95 % interval.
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
    /// The sample standard deviation s (denominator n − 1); `None` for fewer
    /// than two values or when a value is infinite.
    pub std_dev: Option<f64>,
    /// The standard error of the mean, s/√n; `None` where `std_dev` is.
    pub standard_error: Option<f64>,
    /// The 95 % interval of the mean, x̄ ± t₀.₉₇₅,ₙ₋₁·s/√n (Student's t: the
    /// runs are independent draws, and for n ≥ 30 this is the normal
    /// interval to 3 %); `None` for fewer than four values (the quantile
    /// needs ν ≥ 3) or where `std_dev` is.
    pub mean_ci95: Option<(f64, f64)>,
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
        let n = sorted.len();
        let mean = sorted.iter().sum::<f64>() / n as f64;
        let std_dev = (n >= 2 && mean.is_finite()).then(|| {
            let ss: f64 = sorted.iter().map(|v| (v - mean) * (v - mean)).sum();
            (ss / (n - 1) as f64).sqrt()
        });
        let standard_error = std_dev.map(|s| s / (n as f64).sqrt());
        let mean_ci95 = standard_error.and_then(|se| {
            let t = adaptid_core::confidence::student_quantile(0.975, (n - 1) as f64).ok()?;
            Some((mean - t * se, mean + t * se))
        });
        Ok(Self {
            count: sorted.len(),
            infinite: sorted.iter().filter(|v| v.is_infinite()).count(),
            median: q(0.5)?,
            q05: q(0.05)?,
            q95: q(0.95)?,
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            mean,
            std_dev,
            standard_error,
            mean_ci95,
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

    /// s, s/√n and the t interval against values computed by hand
    /// (t₀.₉₇₅,₄ = 2.776 445; the core's expansion is low by at most
    /// 3.8·10⁻³ for ν ≥ 3, so the ends agree to 4·10⁻³·s/√n).
    #[test]
    fn the_mean_has_its_standard_error_and_interval() {
        let d = Distribution::of(&[5.0, 1.0, 4.0, 2.0, 3.0]).unwrap();
        let s = 2.5_f64.sqrt();
        approx::assert_relative_eq!(d.std_dev.unwrap(), s, max_relative = 1e-15);
        approx::assert_relative_eq!(
            d.standard_error.unwrap(),
            s / 5.0_f64.sqrt(),
            max_relative = 1e-15
        );
        let (lo, hi) = d.mean_ci95.unwrap();
        let half = 2.776_445 * s / 5.0_f64.sqrt();
        let tol = 4e-3 * s / 5.0_f64.sqrt();
        approx::assert_abs_diff_eq!(lo, 3.0 - half, epsilon = tol);
        approx::assert_abs_diff_eq!(hi, 3.0 + half, epsilon = tol);
        assert!(lo < 3.0 - 0.99 * half && hi > 3.0 + 0.99 * half);
        // Too few values for t (ν < 3), one value, or an infinite one: none.
        assert!(Distribution::of(&[1.0, 2.0, 3.0])
            .unwrap()
            .mean_ci95
            .is_none());
        assert!(Distribution::of(&[1.0]).unwrap().std_dev.is_none());
        let inf = Distribution::of(&[1.0, 2.0, 3.0, 4.0, f64::INFINITY]).unwrap();
        assert!(inf.std_dev.is_none() && inf.mean_ci95.is_none());
    }

    /// The interval is calibrated: over 2 000 batches of 10 draws from
    /// U(0, 1) it holds the true mean 1/2 in 95 % of them (binomial standard
    /// deviation 0.49 %, so ±1.5 % is three of them).
    #[test]
    fn the_mean_interval_covers_the_true_mean_in_95_percent_of_batches() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = || {
            // SplitMix64: a fixed, well-mixed stream; the top 53 bits as [0, 1).
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let batches = 2000;
        let covered = (0..batches)
            .filter(|_| {
                let values: Vec<f64> = (0..10).map(|_| uniform()).collect();
                let (lo, hi) = Distribution::of(&values).unwrap().mean_ci95.unwrap();
                lo <= 0.5 && 0.5 <= hi
            })
            .count();
        let rate = covered as f64 / batches as f64;
        assert!((rate - 0.95).abs() <= 0.015, "coverage {rate}");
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

/// The levels of [`Quantiles`]: 5, 25, 50, 75 and 95 %.
pub const LEVELS: [f64; 5] = [0.05, 0.25, 0.5, 0.75, 0.95];

/// The quantiles at [`LEVELS`] of a sample ([`quantile`]'s definition),
/// infinite values sorting last.
///
/// ```
/// use adaptid_montecarlo::Quantiles;
/// let q = Quantiles::of(&[5.0, 1.0, 4.0, 2.0, 3.0])?;
/// assert_eq!(q.values, [1.2, 2.0, 3.0, 4.0, 4.8]);
/// assert_eq!(q.count, 5);
/// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantiles {
    /// Sample size.
    pub count: usize,
    /// Q(p) for each p of [`LEVELS`].
    pub values: [f64; 5],
}

impl Quantiles {
    /// The quantiles of `values` (in any order).
    ///
    /// ```
    /// use adaptid_montecarlo::{MonteCarloError, Quantiles};
    /// assert!(matches!(Quantiles::of(&[]), Err(MonteCarloError::EmptySample { .. })));
    /// ```
    ///
    /// # Errors
    /// As [`Distribution::of`].
    pub fn of(values: &[f64]) -> Result<Self, MonteCarloError> {
        const NAME: &str = "quantiles";
        if let Some(index) = values.iter().position(|v| v.is_nan()) {
            return Err(MonteCarloError::NotANumber { name: NAME, index });
        }
        let mut sorted = values.to_vec();
        sorted.sort_unstable_by(f64::total_cmp);
        let mut out = [0.0; 5];
        for (o, p) in out.iter_mut().zip(LEVELS) {
            *o = quantile(&sorted, p).ok_or(MonteCarloError::EmptySample { name: NAME })?;
        }
        Ok(Self {
            count: sorted.len(),
            values: out,
        })
    }
}

/// The ranks 1..n of `values`, ties (equal values, two +∞ among them) given
/// their mean rank. NaN is not expected (the callers refuse it first).
fn ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    // Stable on ties, so the ranks do not depend on the sort's internals.
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i + 1;
        while j < order.len() && values[order[j]] == values[order[i]] {
            j += 1;
        }
        // Positions i..j (0-based) hold ranks i+1 ..= j: their mean.
        let rank = (i + j + 1) as f64 / 2.0;
        for &k in &order[i..j] {
            ranks[k] = rank;
        }
        i = j;
    }
    ranks
}

/// Pearson's correlation of two samples of equal length, `None` when either
/// has no spread or there are fewer than three pairs.
fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let mx = x.iter().sum::<f64>() / n as f64;
    let my = y.iter().sum::<f64>() / n as f64;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    (sxx > 0.0 && syy > 0.0).then(|| (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}

/// Spearman's rank correlation ρ of `x` and `y`: Pearson's correlation of
/// their ranks, ties given their mean rank. Infinite values rank last (a run
/// that never settled is slower than any that did). `None` for fewer than
/// three pairs, a sample without spread, unequal lengths or a NaN.
///
/// ```
/// use adaptid_montecarlo::spearman;
/// let x = [1.0, 2.0, 3.0, 4.0, 5.0];
/// // any increasing function has ρ = 1, a decreasing one ρ = −1
/// assert_eq!(spearman(&x, &[1.0, 8.0, 27.0, 64.0, f64::INFINITY]), Some(1.0));
/// assert_eq!(spearman(&x, &[5.0, 4.0, 3.0, 2.0, 1.0]), Some(-1.0));
/// assert_eq!(spearman(&x, &[1.0; 5]), None);
/// ```
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.iter().chain(y).any(|v| v.is_nan()) {
        return None;
    }
    pearson(&ranks(x), &ranks(y))
}

/// [`spearman`] of `y` against each column of `columns`, the ranks of `y`
/// made once.
pub(crate) fn spearman_each(columns: &[&[f64]], y: &[f64]) -> Vec<Option<f64>> {
    if y.iter().any(|v| v.is_nan()) {
        return vec![None; columns.len()];
    }
    let ry = ranks(y);
    columns
        .iter()
        .map(|x| {
            (x.len() == y.len() && !x.iter().any(|v| v.is_nan()))
                .then(|| pearson(&ranks(x), &ry))
                .flatten()
        })
        .collect()
}

/// The standardised coefficients of the least-squares fit of `y` on the
/// columns `x` jointly, y ≈ b₀ + Σⱼ bⱼxⱼ: βⱼ = bⱼ·sd(xⱼ)/sd(y), the change of
/// y in its standard deviations per standard deviation of xⱼ, the others
/// held; and R², the share of the variance of y the fit explains. A column
/// without spread gets `None` and is left out of the fit. `None` overall for
/// a non-finite value, unequal lengths, no spread in y, or fewer runs than
/// columns + 2.
///
/// ```
/// use adaptid_montecarlo::standardised_regression;
/// let x1 = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
/// let x2 = [0.0, 1.0, 0.0, 1.0, 0.0, 2.0];
/// let y: Vec<f64> = x1.iter().zip(&x2).map(|(a, b)| 3.0 * a - b).collect();
/// let (beta, r2) = standardised_regression(&[&x1, &x2, &[7.0; 6]], &y).unwrap();
/// assert!((r2 - 1.0).abs() < 1e-12);
/// assert!(beta[0].unwrap() > 0.9 && beta[1].unwrap() < 0.0);
/// assert_eq!(beta[2], None); // a constant column
/// ```
pub fn standardised_regression(x: &[&[f64]], y: &[f64]) -> Option<(Vec<Option<f64>>, f64)> {
    let n = y.len();
    if x.iter().any(|c| c.len() != n)
        || x.iter()
            .flat_map(|c| c.iter())
            .chain(y)
            .any(|v| !v.is_finite())
    {
        return None;
    }
    let mean = |c: &[f64]| c.iter().sum::<f64>() / n as f64;
    let sd =
        |c: &[f64], m: f64| (c.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n as f64).sqrt();
    let (my, sy) = (mean(y), sd(y, mean(y)));
    if n == 0 || sy <= 0.0 {
        return None;
    }
    let stats: Vec<(f64, f64)> = x.iter().map(|c| (mean(c), sd(c, mean(c)))).collect();
    let used: Vec<usize> = (0..x.len()).filter(|&j| stats[j].1 > 0.0).collect();
    let p = used.len();
    if n < p + 2 {
        return None;
    }
    // Normal equations of the standardised variables: Z'Z β = Z'y_s, summed in
    // run order so the result is the same on any machine.
    let mut zz = nalgebra::DMatrix::<f64>::zeros(p, p);
    let mut zy = nalgebra::DVector::<f64>::zeros(p);
    let mut z = vec![0.0; p];
    for i in 0..n {
        for (a, &j) in used.iter().enumerate() {
            z[a] = (x[j][i] - stats[j].0) / stats[j].1;
        }
        let ys = (y[i] - my) / sy;
        for a in 0..p {
            zy[a] += z[a] * ys;
            for b in 0..=a {
                zz[(a, b)] += z[a] * z[b];
            }
        }
    }
    for a in 0..p {
        for b in 0..a {
            zz[(b, a)] = zz[(a, b)];
        }
    }
    let beta = zz.clone().cholesky()?.solve(&zy);
    // R² = β'Z'y_s / n: the explained share of Σ y_s² = n.
    let r2 = (beta.dot(&zy) / n as f64).clamp(0.0, 1.0);
    let mut out = vec![None; x.len()];
    for (a, &j) in used.iter().enumerate() {
        out[j] = Some(beta[a]);
    }
    Some((out, r2))
}

#[cfg(test)]
mod sensitivity_tests {
    use super::*;

    #[test]
    fn ranks_average_ties_and_put_infinity_last() {
        assert_eq!(
            ranks(&[3.0, 1.0, f64::INFINITY, 3.0, f64::INFINITY]),
            [2.5, 1.0, 4.5, 2.5, 4.5]
        );
    }

    #[test]
    fn spearman_matches_scipy() {
        // scipy.stats.spearmanr([1, 2, 3, 4, 5, 6], [2, 1, 4, 3, 6, 5]).statistic
        // = 0.8285714285714285 (1 − 6·6/(6·35)).
        let r = spearman(
            &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            &[2.0, 1.0, 4.0, 3.0, 6.0, 5.0],
        )
        .unwrap();
        approx::assert_relative_eq!(r, 29.0 / 35.0, epsilon = 1e-15);
        assert_eq!(spearman(&[1.0, 2.0], &[1.0, 2.0]), None);
    }

    #[test]
    fn the_standardised_coefficients_of_an_exact_linear_law() {
        // y = 2·x1 − 0.5·x2 with x1, x2 uncorrelated (±1 patterns):
        // sd(x1) = sd(x2) = 1, sd(y) = √(4 + 0.25), so β = (2, −0.5)/√4.25.
        let x1 = [1.0, -1.0, 1.0, -1.0];
        let x2 = [1.0, 1.0, -1.0, -1.0];
        let y: Vec<f64> = x1.iter().zip(&x2).map(|(a, b)| 2.0 * a - 0.5 * b).collect();
        let (beta, r2) = standardised_regression(&[&x1, &x2], &y).unwrap();
        let s = 4.25f64.sqrt();
        approx::assert_relative_eq!(beta[0].unwrap(), 2.0 / s, epsilon = 1e-14);
        approx::assert_relative_eq!(beta[1].unwrap(), -0.5 / s, epsilon = 1e-14);
        approx::assert_relative_eq!(r2, 1.0, epsilon = 1e-14);
        assert!(standardised_regression(&[&x1, &x2], &[f64::INFINITY, 1.0, 2.0, 3.0]).is_none());
    }
}
