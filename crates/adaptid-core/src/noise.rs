//! Measurement noise: what is added to the plant state x to make the sample
//! the identifier sees.
//!
//! [`MeasurementNoise`] is the model, called once per sample; [`NoNoise`] is
//! exact measurement. With the `noise` feature (on by default), [`GaussianNoise`]
//! is a seeded N(0, 1) source and [`WhiteNoise`] the model of independent
//! Gaussian noise of standard deviation σᵢ on each state xᵢ.
//!
//! ## The noise stream
//!
//! [`WhiteNoise`] defines the stream of a seed once: for sample k = 0, 1, 2, …
//! (sample 0 is x(0)), and within a sample for the states i = 0, …, N−1 in
//! order, the next draw zₖᵢ of one [`GaussianNoise`] of that seed, scaled to
//! σᵢ·zₖᵢ. A state with σᵢ = 0 still takes its draw, so the noise of the other
//! states does not depend on which σ are zero. Everything that feeds noisy
//! samples to an identifier through [`sampled`](crate::sampled) (the paper's
//! study, the Monte Carlo runs, `adaptid simulate`) uses this stream, so the
//! same σ and seed give the same samples, bit for bit.

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, Dim, OVector};

use crate::Scalar;

/// A measurement-noise model: the noise added to the plant state at sample
/// `k` (taken at time `t`). Called once per sample, in order k = 0, 1, 2, …
///
/// Any `FnMut(usize, T) -> OVector<T, N>` closure is a model.
///
/// ```
/// use adaptid_core::noise::{MeasurementNoise, NoNoise};
/// use nalgebra::Vector2;
/// assert_eq!(MeasurementNoise::<f64, nalgebra::U2>::sample(&mut NoNoise, 3, 0.5), Vector2::zeros());
/// // A constant bias on the first state, as a closure.
/// let mut bias = |_k: usize, _t: f64| Vector2::new(0.1, 0.0);
/// assert_eq!(bias.sample(0, 0.0)[0], 0.1);
/// ```
pub trait MeasurementNoise<T: Scalar, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// The noise of sample `k`, taken at time `t`.
    fn sample(&mut self, k: usize, t: T) -> OVector<T, N>;
}

impl<T: Scalar, F: FnMut(usize, T) -> OVector<T, N>, N: Dim> MeasurementNoise<T, N> for F
where
    DefaultAllocator: Allocator<N>,
{
    fn sample(&mut self, k: usize, t: T) -> OVector<T, N> {
        self(k, t)
    }
}

/// Exact measurement: zero noise, at static sizes (at a run-time size `Dyn`,
/// a closure or a [`WhiteNoise`] of zero σ has the length to give).
///
/// ```
/// use adaptid_core::noise::{MeasurementNoise, NoNoise};
/// let n: nalgebra::Vector3<f32> = NoNoise.sample(0, 0.0);
/// assert_eq!(n, nalgebra::Vector3::zeros());
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NoNoise;

// Static sizes only: zero noise at a run-time size has no length to take. At
// `Dyn`, give a closure or a `WhiteNoise` of zero σ.
impl<T: Scalar, const N: usize> MeasurementNoise<T, Const<N>> for NoNoise {
    fn sample(&mut self, _k: usize, _t: T) -> OVector<T, Const<N>> {
        nalgebra::SVector::zeros()
    }
}

#[cfg(feature = "noise")]
pub use gaussian::{GaussianNoise, WhiteNoise};

#[cfg(feature = "noise")]
mod gaussian {
    use nalgebra::allocator::Allocator;
    use nalgebra::{DefaultAllocator, Dim, OVector};
    use num_traits::Float;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::MeasurementNoise;
    use crate::scalar::{constant, to_f64};
    use crate::{Error, Scalar};

    /// A reproducible source of independent standard normal samples N(0, 1).
    ///
    /// The generator is ChaCha8 (`rand_chacha`), whose output for a given seed
    /// is fixed across platforms and releases; the normal samples come from it
    /// by the Box–Muller transform, both of a pair used (the second kept for
    /// the next call), so a seed names one noise sequence for good. With the
    /// `std` feature the logarithm, root and trigonometric functions are std's;
    /// without it libm's, which may differ in the last bits.
    ///
    /// ```
    /// use adaptid_core::noise::GaussianNoise;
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
        /// use adaptid_core::noise::GaussianNoise;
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
        /// use adaptid_core::noise::GaussianNoise;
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
            // Box–Muller: u₁ ∈ (0, 1] keeps ln u₁ finite; one pair of uniforms
            // gives two independent normals, the second kept for the next call.
            let u1 = 1.0 - self.rng.random::<f64>();
            let u2: f64 = self.rng.random();
            let r = Float::sqrt(-2.0 * Float::ln(u1));
            let phase = core::f64::consts::TAU * u2;
            self.spare = Some(r * Float::sin(phase));
            r * Float::cos(phase)
        }
    }

    /// Independent Gaussian noise of standard deviation σᵢ on each state xᵢ,
    /// drawn from one seeded [`GaussianNoise`] in the order of the
    /// [noise stream](super#the-noise-stream): sample by sample, state by state.
    ///
    /// ```
    /// use adaptid_core::noise::{GaussianNoise, MeasurementNoise, WhiteNoise};
    /// use nalgebra::Vector2;
    /// let mut noise = WhiteNoise::new(Vector2::new(0.5, 2.0), 42)?;
    /// let mut source = GaussianNoise::new(42);
    /// let (z0, z1) = (source.sample(), source.sample());
    /// assert_eq!(noise.sample(0, 0.0), Vector2::new(0.5 * z0, 2.0 * z1));
    /// assert!(WhiteNoise::new(Vector2::new(-1.0, 0.0), 1).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[derive(Debug, Clone)]
    pub struct WhiteNoise<T: Scalar, N: Dim>
    where
        DefaultAllocator: Allocator<N>,
    {
        std: OVector<T, N>,
        source: GaussianNoise,
    }

    impl<T: Scalar, N: Dim> WhiteNoise<T, N>
    where
        DefaultAllocator: Allocator<N>,
    {
        /// σ = `std` per state, the stream of `seed`.
        ///
        /// # Errors
        /// [`Error::NonFinite`] for a non-finite σᵢ, [`Error::NotPositive`] for
        /// a negative one (σᵢ = 0 is allowed: that state is measured exactly).
        ///
        /// ```
        /// use adaptid_core::noise::WhiteNoise;
        /// let w = WhiteNoise::new(nalgebra::Vector2::new(0.0, 1e-3), 7)?;
        /// assert_eq!(w.std()[1], 1e-3);
        /// # Ok::<(), adaptid_core::Error>(())
        /// ```
        pub fn new(std: OVector<T, N>, seed: u64) -> Result<Self, Error> {
            crate::check::ensure_finite("noise σ", &std)?;
            if let Some(&value) = std.iter().find(|&&s| s < T::zero()) {
                return Err(Error::NotPositive {
                    name: "noise σ (must be ≥ 0)",
                    value: to_f64(value),
                });
            }
            Ok(Self {
                std,
                source: GaussianNoise::new(seed),
            })
        }

        /// The σ per state.
        ///
        /// ```
        /// use adaptid_core::noise::WhiteNoise;
        /// let w = WhiteNoise::new(nalgebra::Vector1::new(0.25), 1)?;
        /// assert_eq!(w.std()[0], 0.25);
        /// # Ok::<(), adaptid_core::Error>(())
        /// ```
        pub fn std(&self) -> &OVector<T, N> {
            &self.std
        }
    }

    impl<T: Scalar, N: Dim> MeasurementNoise<T, N> for WhiteNoise<T, N>
    where
        DefaultAllocator: Allocator<N>,
    {
        fn sample(&mut self, _k: usize, _t: T) -> OVector<T, N> {
            OVector::from_fn_generic(self.std.shape_generic().0, nalgebra::U1, |i, _| {
                self.std[i] * constant::<T>(self.source.sample())
            })
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        /// Value stability: seed 42 must give these samples on every platform
        /// and release (ChaCha8 and Box–Muller are both fully specified); a
        /// change here changes every published noisy run.
        #[test]
        fn fixed_seed_values_are_stable() {
            let mut noise = GaussianNoise::new(42);
            let got: [f64; 4] = core::array::from_fn(|_| noise.sample());
            for (g, e) in got.iter().zip(EXPECTED_SEED_42) {
                // Exact up to the last few ulps of libm's ln, sqrt, sin, cos.
                assert!((g - e).abs() <= 1e-14 * e.abs().max(1.0), "{got:?}");
            }
        }

        /// ChaCha8's integers bit for bit over seven refills of four blocks:
        /// rand_chacha picks its SIMD backend at run time with `std` (AVX2
        /// here) and at compile time without it (SSE2 on the x86-64
        /// baseline), and both must give this stream. The constant was
        /// recorded without `std`, and this test runs in both builds.
        #[test]
        fn the_chacha_stream_is_the_same_on_every_backend() {
            use rand::Rng;
            let mut rng = ChaCha8Rng::seed_from_u64(42);
            // FNV-1a over the 200 words.
            let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
            for _ in 0..200 {
                hash = (hash ^ rng.next_u64()).wrapping_mul(0x0000_0100_0000_01b3);
            }
            assert_eq!(hash, CHACHA_SEED_42_HASH, "{hash:#018x}");
        }

        const CHACHA_SEED_42_HASH: u64 = 0xb563_b441_9293_d329;

        const EXPECTED_SEED_42: [f64; 4] = [
            1.4402540791191,
            -0.4652130780080701,
            -0.735682235615744,
            -0.7578350999283052,
        ];

        /// The samples have mean 0 and variance 1 (to the sampling error of
        /// 20 000 draws: 5σ bounds are 5/√n ≈ 0.035 for the mean and
        /// 5·√(2/n) ≈ 0.05 for the variance).
        #[test]
        fn samples_are_standard_normal() {
            let mut noise = GaussianNoise::new(1);
            let n = 20_000;
            let (mut sum, mut sum_sq) = (0.0, 0.0);
            let mut xs = [0.0; 20_000];
            for x in xs.iter_mut() {
                *x = noise.sample();
                sum += *x;
            }
            let mean = sum / n as f64;
            for x in xs {
                sum_sq += (x - mean) * (x - mean);
            }
            let var = sum_sq / (n - 1) as f64;
            assert!(mean.abs() < 0.035, "mean {mean}");
            assert!((var - 1.0).abs() < 0.05, "variance {var}");
        }

        /// The stream: sample k, state i is draw N·k + i of the seed's source.
        #[test]
        fn white_noise_follows_the_stream() {
            let sigma = nalgebra::SVector::<f64, 3>::new(1.0, 0.0, 3.0);
            let mut noise = WhiteNoise::new(sigma, 9).unwrap();
            let mut source = GaussianNoise::new(9);
            for k in 0..5 {
                let z: [f64; 3] = core::array::from_fn(|_| source.sample());
                let n = noise.sample(k, 0.0);
                assert_eq!(n, nalgebra::SVector::<f64, 3>::new(z[0], 0.0, 3.0 * z[2]));
            }
        }
    }
}
