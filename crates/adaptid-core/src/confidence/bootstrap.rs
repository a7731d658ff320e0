//! The noise-perturbation bootstrap of theory §8.6: the covariance of any
//! law's estimate from re-running the identification on the measured record
//! with fresh white noise of the record's own level added.

use std::vec::Vec;

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

use super::Confidence;
use crate::check::ensure_finite;
use crate::noise::{GaussianNoise, MeasurementNoise, WhiteNoise};
use crate::{AdaptiveLaw, Error, Integrator, Parameterisation, SeriesParallel};

/// The level σ of white measurement noise on each state of a record, from
/// its second differences (theory §8.6).
///
/// With samples x̃ₖ = x(tₖ) + vₖ at steps h₋ = tₖ − tₖ₋₁, h₊ = tₖ₊₁ − tₖ,
/// dₖ = h₋x̃ₖ₊₁ − (h₋ + h₊)x̃ₖ + h₊x̃ₖ₋₁ vanishes on any straight line, so for a
/// signal smooth at the sample scale it is the noise's
/// h₋vₖ₊₁ − (h₋ + h₊)vₖ + h₊vₖ₋₁, of variance σ²(h₋² + (h₋ + h₊)² + h₊²);
/// σ̂² = Σdₖ² / Σ(h₋² + (h₋ + h₊)² + h₊²) (6σ²h² per sample on a uniform
/// grid). The signal's own part, about h²ẍ/2·(h₋ + h₊), biases σ̂ upwards
/// when it is not small against σ: the estimate is for records sampled
/// well above the signal's bandwidth.
///
/// ```
/// use adaptid_core::confidence::noise_level;
/// use adaptid_core::noise::{MeasurementNoise, WhiteNoise};
/// use nalgebra::Vector2;
/// // A slow sinusoid and a ramp sampled every 10⁻³, noise σ = (0.01, 0.002).
/// let mut noise = WhiteNoise::new(Vector2::new(0.01, 0.002), 3)?;
/// let t: Vec<f64> = (0..20_000).map(|k| 1e-3 * k as f64).collect();
/// let x: Vec<Vector2<f64>> = t
///     .iter()
///     .enumerate()
///     .map(|(k, &t)| Vector2::new(t.sin(), 5.0 * t) + noise.sample(k, t))
///     .collect();
/// let sigma = noise_level(&t, &x)?;
/// // 20 000 samples: the estimate's relative standard error is about 1 %.
/// assert!((sigma[0] / 0.01 - 1.0).abs() < 0.05 && (sigma[1] / 0.002 - 1.0).abs() < 0.05);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// [`Error::DimensionMismatch`] when `times` and `states` differ in length,
/// [`Error::InsufficientData`] for fewer than 3 samples,
/// [`Error::NonFinite`] for a non-finite sample and [`Error::NotPositive`]
/// for times that do not increase.
pub fn noise_level<const N: usize>(
    times: &[f64],
    states: &[SVector<f64, N>],
) -> Result<SVector<f64, N>, Error> {
    let rows: Vec<&[f64]> = states.iter().map(|x| x.as_slice()).collect();
    Ok(SVector::from_column_slice(&noise_level_of_rows(
        times,
        &rows,
        N,
        &[],
    )?))
}

/// [`noise_level`] on a record whose states are rows of `n` numbers each
/// (as read from a file), in segments: `breaks` are the indices of the
/// samples that start a new segment (after a gap, where the record need not
/// be continuous), in increasing order, and no second difference spans one.
///
/// ```
/// use adaptid_core::confidence::noise_level_of_rows;
/// // A ramp with ±0.1 alternating on it: d = 0.4 at every inner sample of a unit grid.
/// let rows: Vec<Vec<f64>> = (0..5).map(|k| vec![k as f64 + if k % 2 == 0 { 0.1 } else { -0.1 }]).collect();
/// let t = [0.0, 1.0, 2.0, 3.0, 4.0];
/// let s = noise_level_of_rows(&t, &rows, 1, &[])?;
/// assert!((s[0] - (0.16f64 / 6.0).sqrt()).abs() < 1e-12);
/// // A jump of 100 at sample 3 that starts a new segment is not seen as noise.
/// let mut jumped = rows.clone();
/// jumped.extend((5..8).map(|k| vec![100.0 + k as f64 + if k % 2 == 0 { 0.1 } else { -0.1 }]));
/// let t: Vec<f64> = (0..8).map(|k| k as f64).collect();
/// let s = noise_level_of_rows(&t, &jumped, 1, &[5])?;
/// assert!((s[0] - (0.16f64 / 6.0).sqrt()).abs() < 1e-12);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// As [`noise_level`]; [`Error::InsufficientData`] when no segment has 3
/// samples, [`Error::DimensionMismatch`] for a row that does not have `n`
/// entries.
pub fn noise_level_of_rows<S: AsRef<[f64]>>(
    times: &[f64],
    states: &[S],
    n: usize,
    breaks: &[usize],
) -> Result<Vec<f64>, Error> {
    if times.len() != states.len() {
        return Err(Error::DimensionMismatch {
            name: "noise_level: states against times",
            expected: times.len(),
            found: states.len(),
        });
    }
    check_rows("noise_level: state row", states, n)?;
    let (mut sum, mut weight, mut used) = (vec![0.0; n], 0.0, 0usize);
    let mut next_break = breaks.iter().peekable();
    for k in 1..states.len().saturating_sub(1) {
        // Skip the triples (k − 1, k, k + 1) with a segment starting at k or k + 1.
        while next_break.next_if(|&&b| b < k).is_some() {}
        if next_break.peek().is_some_and(|&&b| b <= k + 1) {
            continue;
        }
        let (back, ahead) = (times[k] - times[k - 1], times[k + 1] - times[k]);
        if !(back > 0.0 && ahead > 0.0) {
            return Err(Error::NotPositive {
                name: "noise_level: time step",
                value: back.min(ahead),
            });
        }
        let (x0, x1, x2) = (
            states[k - 1].as_ref(),
            states[k].as_ref(),
            states[k + 1].as_ref(),
        );
        for (i, s) in sum.iter_mut().enumerate() {
            let d = x2[i] * back - x1[i] * (back + ahead) + x0[i] * ahead;
            *s += d * d;
        }
        weight += back * back + (back + ahead) * (back + ahead) + ahead * ahead;
        used += 1;
    }
    if used == 0 {
        return Err(Error::InsufficientData {
            name: "noise_level: samples in one segment",
            needed: 3,
            found: states.len().min(2),
        });
    }
    Ok(sum.into_iter().map(|s| (s / weight).sqrt()).collect())
}

/// Every row has `width` finite entries: a [`Error::DimensionMismatch`] or
/// [`Error::NonFinite`] named `name` for the first that does not.
fn check_rows<S: AsRef<[f64]>>(name: &'static str, rows: &[S], width: usize) -> Result<(), Error> {
    for row in rows {
        let row = row.as_ref();
        if row.len() != width {
            return Err(Error::DimensionMismatch {
                name,
                expected: width,
                found: row.len(),
            });
        }
        if let Some(index) = row.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite { name, index });
        }
    }
    Ok(())
}

/// The sample covariance of K estimates of p parameters each, about their
/// mean (divisor K − 1): the Σ of the bootstrap (theory §8.6).
///
/// ```
/// use adaptid_core::confidence::replicate_covariance;
/// let reps = [[0.9, 2.0], [1.1, 2.0], [1.0, 2.3], [1.0, 1.7]];
/// let s = replicate_covariance(&reps, 2)?;
/// assert!((s[(0, 0)] - 0.02 / 3.0).abs() < 1e-15 && (s[(1, 1)] - 0.18 / 3.0).abs() < 1e-15);
/// assert_eq!(s[(0, 1)], 0.0);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// [`Error::InsufficientData`] for fewer than
/// [`NoiseBootstrap::MIN_REPLICATES`] estimates, [`Error::DimensionMismatch`]
/// for one without `p` entries, [`Error::NonFinite`] for a non-finite one.
pub fn replicate_covariance<S: AsRef<[f64]>>(
    replicates: &[S],
    p: usize,
) -> Result<DMatrix<f64>, Error> {
    let k = replicates.len();
    if k < NoiseBootstrap::MIN_REPLICATES {
        return Err(Error::InsufficientData {
            name: "bootstrap replicates",
            needed: NoiseBootstrap::MIN_REPLICATES,
            found: k,
        });
    }
    check_rows("bootstrap replicate estimate", replicates, p)?;
    let mut mean = DVector::<f64>::zeros(p);
    for r in replicates {
        mean += DVector::from_column_slice(r.as_ref());
    }
    mean /= k as f64;
    let mut covariance = DMatrix::<f64>::zeros(p, p);
    for r in replicates {
        let d = DVector::from_column_slice(r.as_ref()) - &mean;
        covariance += &d * d.transpose();
    }
    Ok(covariance / (k - 1) as f64)
}

/// Runs `identifier` from its current state over a measured record, sample
/// to sample with [`SeriesParallel::update_interpolated`] (states and inputs
/// linear between samples, as
/// [`SampledSimulation`](crate::sampled::SampledSimulation) feeds it), and
/// returns the final estimate θ̂.
///
/// ```
/// use adaptid_core::confidence::replay;
/// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
/// use nalgebra::{Matrix1, Vector1};
/// // ẋ = −x + u with x = 1 − e^{−t} under u = 1: the estimate of A moves towards −1.
/// let id = SeriesParallel::builder(
///     -Matrix1::identity(),
///     FullMatrix::<f64, 1, 1, 1>::new(Matrix1::new(1.0))?,
///     Lyapunov::new(AdaptationGain::scalar(5.0)?),
/// )
/// .build()?;
/// let t: Vec<f64> = (0..=2000).map(|k| 1e-2 * k as f64).collect();
/// let x: Vec<Vector1<f64>> = t.iter().map(|t| Vector1::new(1.0 - (-t).exp())).collect();
/// let u = vec![Vector1::new(1.0); t.len()];
/// let theta = replay(id, &mut Rk4, &t, &x, &u)?;
/// assert!(theta[0] < -0.5);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// [`Error::DimensionMismatch`] when the three slices differ in length,
/// [`Error::InsufficientData`] for fewer than 2 samples, and the identifier's
/// errors (a non-finite sample, a step it cannot take, a diverged estimate).
pub fn replay<Par, Law, I, const N: usize, const M: usize, const P: usize>(
    mut identifier: SeriesParallel<f64, Par, Law, N, M, P>,
    integrator: &mut I,
    times: &[f64],
    states: &[SVector<f64, N>],
    inputs: &[SVector<f64, M>],
) -> Result<SVector<f64, P>, Error>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    Law: AdaptiveLaw<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    I: Integrator<f64>,
{
    for (name, len) in [
        ("replay: states", states.len()),
        ("replay: inputs", inputs.len()),
    ] {
        if len != times.len() {
            return Err(Error::DimensionMismatch {
                name,
                expected: times.len(),
                found: len,
            });
        }
    }
    if times.len() < 2 {
        return Err(Error::InsufficientData {
            name: "replay: samples",
            needed: 2,
            found: times.len(),
        });
    }
    for k in 1..times.len() {
        identifier.update_interpolated(
            integrator,
            (&states[k - 1], &inputs[k - 1]),
            (&states[k], &inputs[k]),
            times[k] - times[k - 1],
        )?;
    }
    Ok(identifier.state().theta_hat)
}

/// The noise-perturbation bootstrap (theory §8.6): the confidence of an
/// estimate θ̂ computed from a measured record, for any law and modification.
///
/// Each of K replicates adds fresh white noise of the record's own level σ
/// (known, or [`noise_level`]) to the measured states and re-runs the same
/// identification; Σ is the replicates' sample covariance and the intervals
/// are θ̂ᵢ ± t_{K−1}·√Σᵢᵢ. To first order in the noise θ̂ = θ̂⁰ + Jv, and the
/// replicate's θ̂* − θ̂ = Jv* with v* independent of v and of the same law,
/// so Σ estimates Cov(θ̂) whatever the law's gain, memory or normalisation.
/// It does not cover an estimate that has not converged (the transient from
/// the prior is the same in every replicate) nor noise that is not white.
///
/// ```
/// use adaptid_core::confidence::NoiseBootstrap;
/// use nalgebra::{Vector1, Vector2};
/// // An "estimator" that is the record's mean: its standard error is σ/√n.
/// let states: Vec<Vector1<f64>> = (0..400).map(|k| Vector1::new((k % 2) as f64)).collect();
/// let mean = |x: &[Vector1<f64>]| Ok(Vector2::new(x.iter().map(|v| v[0]).sum::<f64>() / x.len() as f64, 0.0));
/// let boot = NoiseBootstrap::new(200, 0.95, 7)?;
/// let c = boot.confidence(&mean(&states)?, &states, &Vector1::new(0.2), mean)?;
/// assert!((c.standard_errors()[0] / (0.2 / 20.0) - 1.0).abs() < 0.15);
/// assert_eq!(c.standard_errors()[1], 0.0);
/// assert_eq!(c.degrees_of_freedom(), 199.0);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseBootstrap {
    replicates: usize,
    level: f64,
    seed: u64,
}

impl NoiseBootstrap {
    /// The fewest replicates: Student's t needs K − 1 ≥ 3 degrees of freedom.
    pub const MIN_REPLICATES: usize = 4;

    /// K = `replicates` perturbed records, intervals at `level`, noise
    /// streams derived from `seed` (replicate k's is fixed by seed and k,
    /// so a replicate can be recomputed alone, or the replicates in parallel).
    ///
    /// ```
    /// use adaptid_core::confidence::NoiseBootstrap;
    /// assert_eq!(NoiseBootstrap::new(30, 0.95, 1)?.replicates(), 30);
    /// assert!(NoiseBootstrap::new(3, 0.95, 1).is_err());
    /// assert!(NoiseBootstrap::new(30, 1.5, 1).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InsufficientData`] for fewer than
    /// [`MIN_REPLICATES`](Self::MIN_REPLICATES), [`Error::OutOfRange`] for a
    /// level outside (0, [`MAX_LEVEL`](super::MAX_LEVEL)].
    pub fn new(replicates: usize, level: f64, seed: u64) -> Result<Self, Error> {
        if replicates < Self::MIN_REPLICATES {
            return Err(Error::InsufficientData {
                name: "bootstrap replicates",
                needed: Self::MIN_REPLICATES,
                found: replicates,
            });
        }
        Confidence::<nalgebra::Const<1>>::upper_probability(level)?;
        Ok(Self {
            replicates,
            level,
            seed,
        })
    }

    /// K.
    ///
    /// ```
    /// use adaptid_core::confidence::NoiseBootstrap;
    /// assert_eq!(NoiseBootstrap::new(12, 0.9, 0)?.replicates(), 12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn replicates(&self) -> usize {
        self.replicates
    }

    /// The seed of replicate `k`'s noise stream: `seed` mixed with k by a
    /// SplitMix64 step, so that neighbouring replicates' streams are unrelated.
    ///
    /// ```
    /// use adaptid_core::confidence::NoiseBootstrap;
    /// let boot = NoiseBootstrap::new(4, 0.95, 9)?;
    /// assert_ne!(boot.replicate_seed(0), boot.replicate_seed(1));
    /// assert_eq!(boot.replicate_seed(3), NoiseBootstrap::new(40, 0.9, 9)?.replicate_seed(3));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn replicate_seed(&self, k: usize) -> u64 {
        let mut z = self
            .seed
            .wrapping_add((k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Replicate `k`'s record: `states[j]` + σ ⊙ zⱼ, z standard normal from
    /// replicate k's stream.
    ///
    /// ```
    /// use adaptid_core::confidence::NoiseBootstrap;
    /// use nalgebra::Vector2;
    /// let boot = NoiseBootstrap::new(10, 0.95, 4)?;
    /// let x = vec![Vector2::new(1.0, 2.0); 3];
    /// let a = boot.perturbed(0, &x, &Vector2::new(0.1, 0.0))?;
    /// assert_eq!(a, boot.perturbed(0, &x, &Vector2::new(0.1, 0.0))?); // reproducible
    /// assert_ne!(a, boot.perturbed(1, &x, &Vector2::new(0.1, 0.0))?);
    /// assert!(a.iter().all(|v| v[1] == 2.0 && v[0] != 1.0)); // σ = 0 leaves a state exact
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] or [`Error::NotPositive`] for a σ that is not
    /// finite and ≥ 0.
    pub fn perturbed<const N: usize>(
        &self,
        k: usize,
        states: &[SVector<f64, N>],
        sigma: &SVector<f64, N>,
    ) -> Result<Vec<SVector<f64, N>>, Error> {
        let mut noise = WhiteNoise::new(*sigma, self.replicate_seed(k))?;
        Ok(states
            .iter()
            .enumerate()
            .map(|(j, x)| x + noise.sample(j, 0.0))
            .collect())
    }

    /// [`perturbed`](Self::perturbed) on a record whose states are rows of
    /// σ.len() numbers (as read from a file): the same draws, in the same
    /// order, so that both give replicate k the same record.
    ///
    /// ```
    /// use adaptid_core::confidence::NoiseBootstrap;
    /// use nalgebra::Vector2;
    /// let boot = NoiseBootstrap::new(10, 0.95, 4)?;
    /// let rows = vec![vec![1.0, 2.0]; 3];
    /// let x = vec![Vector2::new(1.0, 2.0); 3];
    /// let a = boot.perturbed_rows(2, &rows, &[0.1, 0.3])?;
    /// let b = boot.perturbed(2, &x, &Vector2::new(0.1, 0.3))?;
    /// assert!(a.iter().zip(&b).all(|(r, v)| r.as_slice() == v.as_slice()));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`perturbed`](Self::perturbed), and [`Error::DimensionMismatch`]
    /// for a row without σ.len() entries.
    pub fn perturbed_rows<S: AsRef<[f64]>>(
        &self,
        k: usize,
        states: &[S],
        sigma: &[f64],
    ) -> Result<Vec<Vec<f64>>, Error> {
        if let Some(index) = sigma.iter().position(|s| !s.is_finite()) {
            return Err(Error::NonFinite {
                name: "noise σ",
                index,
            });
        }
        if let Some(&value) = sigma.iter().find(|s| **s < 0.0) {
            return Err(Error::NotPositive {
                name: "noise σ (must be ≥ 0)",
                value,
            });
        }
        let mut source = GaussianNoise::new(self.replicate_seed(k));
        states
            .iter()
            .map(|row| {
                let row = row.as_ref();
                if row.len() != sigma.len() {
                    return Err(Error::DimensionMismatch {
                        name: "bootstrap state row",
                        expected: sigma.len(),
                        found: row.len(),
                    });
                }
                Ok(row
                    .iter()
                    .zip(sigma)
                    .map(|(x, s)| x + s * source.sample())
                    .collect())
            })
            .collect()
    }

    /// The confidence of `estimate` from the replicates' estimates: Σ their
    /// sample covariance (about their own mean), Student's t on K − 1 degrees
    /// of freedom at the bootstrap's level.
    ///
    /// ```
    /// use adaptid_core::confidence::NoiseBootstrap;
    /// use nalgebra::Vector1;
    /// let boot = NoiseBootstrap::new(4, 0.95, 0)?;
    /// let reps = [0.9, 1.1, 1.0, 1.0].map(Vector1::new);
    /// let c = boot.summarise(&Vector1::new(1.0), &reps)?;
    /// // Sample variance (0.01 + 0.01)/3.
    /// assert!((c.covariance()[(0, 0)] - 0.02 / 3.0).abs() < 1e-15);
    /// assert_eq!(c.degrees_of_freedom(), 3.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InsufficientData`] for fewer than
    /// [`MIN_REPLICATES`](Self::MIN_REPLICATES) estimates,
    /// [`Error::NonFinite`] for a non-finite one or a non-finite `estimate`.
    pub fn summarise<const P: usize>(
        &self,
        estimate: &SVector<f64, P>,
        replicates: &[SVector<f64, P>],
    ) -> Result<Confidence<nalgebra::Const<P>>, Error> {
        ensure_finite("bootstrap estimate", estimate)?;
        let rows: Vec<&[f64]> = replicates.iter().map(|r| r.as_slice()).collect();
        let covariance =
            SMatrix::<f64, P, P>::from_column_slice(replicate_covariance(&rows, P)?.as_slice());
        let k = replicates.len();
        Confidence::student(*estimate, covariance, self.level, (k - 1) as f64)
    }

    /// Runs `estimate_on` on each of the K perturbed records in turn
    /// ([`perturbed`](Self::perturbed)) and summarises
    /// ([`summarise`](Self::summarise)). `estimate_on` must run the same
    /// identification that produced `estimate` (same law, prior, gains and
    /// record handling), e.g. with [`replay`].
    ///
    /// ```
    /// use adaptid_core::confidence::{noise_level, replay, NoiseBootstrap};
    /// use adaptid_core::noise::{MeasurementNoise, WhiteNoise};
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    /// use nalgebra::{Matrix1, Vector1};
    /// // ẋ = −x + sin t, measured with σ = 0.01; a Lyapunov law from Â(0) = −1.
    /// let id = SeriesParallel::builder(
    ///     -2.0 * Matrix1::identity(),
    ///     FullMatrix::<f64, 1, 1, 1>::new(Matrix1::new(1.0))?,
    ///     Lyapunov::new(AdaptationGain::scalar(2.0)?),
    /// )
    /// .initial_estimate(Vector1::new(-1.0))
    /// .build()?;
    /// let t: Vec<f64> = (0..=4000).map(|k| 1e-2 * k as f64).collect();
    /// let mut noise = WhiteNoise::new(Vector1::new(0.01), 1)?;
    /// let u: Vec<Vector1<f64>> = t.iter().map(|t| Vector1::new(t.sin())).collect();
    /// let x: Vec<Vector1<f64>> = t
    ///     .iter()
    ///     .enumerate()
    ///     .map(|(k, t)| Vector1::new((t.sin() - t.cos() + (-t).exp()) / 2.0) + noise.sample(k, *t))
    ///     .collect();
    /// let theta = replay(id.clone(), &mut Rk4, &t, &x, &u)?;
    /// let sigma = noise_level(&t, &x)?;
    /// let c = NoiseBootstrap::new(20, 0.95, 2)?
    ///     .confidence(&theta, &x, &sigma, |x| replay(id.clone(), &mut Rk4, &t, x, &u))?;
    /// let i = c.interval(0)?;
    /// assert!(i.half_width > 0.0 && i.half_width < 0.2);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// Those of [`perturbed`](Self::perturbed) and
    /// [`summarise`](Self::summarise), and the first error `estimate_on`
    /// returns (no interval is formed from a partial set of replicates).
    pub fn confidence<const N: usize, const P: usize, F>(
        &self,
        estimate: &SVector<f64, P>,
        states: &[SVector<f64, N>],
        sigma: &SVector<f64, N>,
        mut estimate_on: F,
    ) -> Result<Confidence<nalgebra::Const<P>>, Error>
    where
        F: FnMut(&[SVector<f64, N>]) -> Result<SVector<f64, P>, Error>,
    {
        let mut replicates = Vec::with_capacity(self.replicates);
        for k in 0..self.replicates {
            replicates.push(estimate_on(&self.perturbed(k, states, sigma)?)?);
        }
        self.summarise(estimate, &replicates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    /// The replicates' streams differ from each other and from the seed's
    /// own stream (replicate 0 is not the record's noise replayed).
    #[test]
    fn replicate_streams_are_distinct() {
        let boot = NoiseBootstrap::new(8, 0.95, 42).unwrap();
        let streams: Vec<u64> = (0..8).map(|k| boot.replicate_seed(k)).collect();
        for (i, a) in streams.iter().enumerate() {
            assert_ne!(*a, 42);
            assert!(streams[i + 1..].iter().all(|b| b != a));
        }
    }

    /// The weighted second difference vanishes on a ramp sampled unevenly
    /// (to rounding), and times that do not increase are refused.
    #[test]
    fn noise_level_ignores_a_ramp_on_a_nonuniform_grid() {
        let t = [0.0, 0.1, 0.3, 0.35, 0.6, 1.0];
        let x: Vec<Vector1<f64>> = t.iter().map(|t| Vector1::new(3.0 - 2.0 * t)).collect();
        // |dₖ| is a few roundings of numbers of size 3·0.4.
        assert!(noise_level(&t, &x).unwrap()[0] < 1e-15);
        let bad = [0.0, 0.1, 0.1];
        assert!(matches!(
            noise_level(&bad, &x[..3]),
            Err(Error::NotPositive { .. })
        ));
    }
}
