//! Seeded Gaussian measurement noise.
//!
//! The generator is ChaCha8 (`rand_chacha`), whose output for a given seed is
//! fixed across platforms and releases; standard normal samples come from it by
//! the Box–Muller transform, so a seed names one noise sequence for good.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A reproducible source of independent standard normal samples N(0, 1).
///
/// ```
/// use adaptid_mems::noise::GaussianNoise;
/// let mut a = GaussianNoise::new(7);
/// let mut b = GaussianNoise::new(7);
/// let (x, y) = (a.sample(), b.sample());
/// assert_eq!(x, y); // the same seed gives the same sequence
/// assert!(x.is_finite());
/// ```
#[derive(Debug, Clone)]
pub struct GaussianNoise {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl GaussianNoise {
    /// The sequence for `seed`.
    ///
    /// ```
    /// use adaptid_mems::noise::GaussianNoise;
    /// let (mut a, mut b) = (GaussianNoise::new(1), GaussianNoise::new(2));
    /// assert_ne!(a.sample(), b.sample()); // different seeds, different sequences
    /// ```
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            spare: None,
        }
    }

    /// The next sample of N(0, 1).
    ///
    /// ```
    /// use adaptid_mems::noise::GaussianNoise;
    /// let mut g = GaussianNoise::new(3);
    /// let n = 100_000;
    /// let xs: Vec<f64> = (0..n).map(|_| g.sample()).collect();
    /// let mean = xs.iter().sum::<f64>() / n as f64;
    /// let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
    /// // Mean 0 and variance 1 within a few standard errors (1/√n ≈ 0.003).
    /// assert!(mean.abs() < 0.015 && (var - 1.0).abs() < 0.03);
    /// ```
    pub fn sample(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // Box–Muller: u₁ ∈ (0, 1] keeps ln u₁ finite; one pair of uniforms gives
        // two independent normals, the second kept for the next call.
        let u1 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random();
        let r = (-2.0 * u1.ln()).sqrt();
        let phase = std::f64::consts::TAU * u2;
        self.spare = Some(r * phase.sin());
        r * phase.cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Value stability: seed 42 must give these samples on every platform and
    /// release (ChaCha8 and Box–Muller are both fully specified); a change here
    /// changes every published noisy run.
    #[test]
    fn fixed_seed_values_are_stable() {
        let mut noise = GaussianNoise::new(42);
        let got: Vec<f64> = (0..4).map(|_| noise.sample()).collect();
        let expected = EXPECTED_SEED_42;
        for (g, e) in got.iter().zip(expected) {
            // Exact up to the last few ulps of libm's ln, sqrt, sin, cos.
            assert!((g - e).abs() <= 1e-14 * e.abs().max(1.0), "{got:?}");
        }
    }

    const EXPECTED_SEED_42: [f64; 4] = [
        1.4402540791191,
        -0.4652130780080701,
        -0.735682235615744,
        -0.7578350999283052,
    ];

    /// The samples have mean 0 and variance 1 (to the sampling error of 20 000
    /// draws: 5σ bounds are 5/√n ≈ 0.035 for the mean and 5·√(2/n) ≈ 0.05 for the
    /// variance).
    #[test]
    fn samples_are_standard_normal() {
        let mut noise = GaussianNoise::new(1);
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| noise.sample()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        assert!(mean.abs() < 0.035, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "variance {var}");
    }
}
