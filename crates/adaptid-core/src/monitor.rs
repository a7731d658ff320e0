//! Persistence of excitation, watched online (theory §5).
//!
//! Parameters converge only when the regressor is persistently exciting,
//! ∫ₜ^{t+T₀} ΦᵀPΦ dτ ≥ α₀T₀ I. [`PersistenceMonitor`] keeps a recursive Gram
//! matrix of ΦᵀPΦ without storing any history; [`ExcitationReport`] says how
//! well each direction of θ is excited (λ_min, the condition number, the
//! eigenvectors with small eigenvalues and the θ components that load on them);
//! [`PersistenceObserver`] runs the monitor inside a
//! [`Simulation`](crate::Simulation) and raises an [`ExcitationEvent`] whenever
//! excitation is lost or regained.
//!
//! # What "window" means here
//!
//! The Gram matrix is exponentially forgetting with time constant T₀:
//!
//! G(t) = ∫₀ᵗ e^{−(t−τ)/T₀} Φ(τ)ᵀPΦ(τ) dτ,  Ġ = ΦᵀPΦ − G/T₀.
//!
//! Its weights integrate to W(t) = T₀(1 − e^{−t/T₀}) → T₀, the same total weight
//! as the sliding window ∫_{t−T₀}^{t}: for a periodic regressor whose period is
//! short against T₀, G tends to T₀ times the mean of ΦᵀPΦ, exactly as the
//! window integral does. The *level* L = G/W is the weighted mean of ΦᵀPΦ, so
//! the PE condition reads L ≥ α₀ I, and it is meaningful from the first samples
//! on (W normalises the warm-up away). Forgetting needs O(P²) memory and no
//! history; the price is that a direction excited k·T₀ ago still weighs e^{−k}.
//!
//! Between two samples the update is exact for the exponential and trapezoidal
//! for the integrand, G ← e^{−h/T₀}G + (h/2)(e^{−h/T₀}S₀ + S₁) with S = ΦᵀPΦ, so
//! it is second-order accurate and stable for any sample spacing h.

use nalgebra::{Cholesky, SMatrix, SVector};

use crate::check::{ensure_finite, ensure_positive};
pub use crate::linalg::symmetric_eigen;
use crate::scalar::constant;
#[cfg(feature = "std")]
use crate::sim::Observer;
#[cfg(feature = "std")]
use crate::Record;
#[cfg(feature = "std")]
use crate::{AdaptiveLaw, Parameterisation, SeriesParallel};
use crate::{Error, Scalar};

/// A recursive, exponentially forgetting Gram matrix of the regressor,
/// G(t) = ∫₀ᵗ e^{−(t−τ)/T₀} ΦᵀPΦ dτ (see the [module](self) for what the window is).
///
/// Feed it samples in increasing time with [`push`](Self::push) (any integrand
/// ΦᵀPΦ) or [`push_regressor`](Self::push_regressor); read the Gram matrix, its
/// level G/W, or a full [`ExcitationReport`].
///
/// ```
/// use adaptid_core::monitor::PersistenceMonitor;
/// use nalgebra::{Matrix1x2, Matrix1};
/// // Φ = [sin t, cos t] excites both directions of a 2-parameter model equally:
/// // the mean of ΦᵀΦ is I/2.
/// let mut monitor = PersistenceMonitor::<f64, 2>::new(20.0)?;
/// for k in 0..=100_000 {
///     let t = k as f64 * 1e-3;
///     monitor.push_regressor(t, &Matrix1x2::new(t.sin(), t.cos()), &Matrix1::identity())?;
/// }
/// let report = monitor.report().expect("samples were pushed");
/// assert!((report.lambda_min - 0.5).abs() < 0.02 && (report.lambda_max - 0.5).abs() < 0.02);
/// assert!(report.condition_number < 1.1);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PersistenceMonitor<T: Scalar, const P: usize> {
    window: T,
    gram: SMatrix<T, P, P>,
    weight: T,
    last: Option<(T, SMatrix<T, P, P>)>,
    started: T,
}

impl<T: Scalar, const P: usize> PersistenceMonitor<T, P> {
    /// A monitor forgetting with time constant (window) `window` = T₀ > 0.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// assert_eq!(PersistenceMonitor::<f64, 3>::new(5.0)?.window(), 5.0);
    /// assert!(PersistenceMonitor::<f64, 3>::new(0.0).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] if `window` is not finite and positive.
    pub fn new(window: T) -> Result<Self, Error> {
        ensure_positive("PE window T₀", window)?;
        Ok(Self {
            window,
            gram: SMatrix::zeros(),
            weight: T::zero(),
            last: None,
            started: T::zero(),
        })
    }

    /// The window T₀.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// assert_eq!(PersistenceMonitor::<f64, 2>::new(10.0)?.window(), 10.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn window(&self) -> T {
        self.window
    }

    /// Adds the sample S(t) = Φ(t)ᵀPΦ(t) taken at time `t` (symmetric positive
    /// semidefinite, not checked).
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix2;
    /// let mut m = PersistenceMonitor::<f64, 2>::new(1.0)?;
    /// m.push(0.0, &Matrix2::identity())?;
    /// m.push(0.1, &Matrix2::identity())?;
    /// assert!(m.push(0.1, &Matrix2::identity()).is_err()); // time must increase
    /// assert!(m.push(0.2, &Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)).is_err());
    /// assert_eq!(m.time(), Some(0.1)); // left as it was
    /// // A constant integrand has level exactly that constant.
    /// assert!((m.level().unwrap() - Matrix2::identity()).amax() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite `t` or `integrand`;
    /// [`Error::NotPositive`] if `t` is not later than the previous sample. On an
    /// error the monitor is left as it was.
    pub fn push(&mut self, t: T, integrand: &SMatrix<T, P, P>) -> Result<(), Error> {
        if !t.is_finite() {
            return Err(Error::NonFinite {
                name: "monitor sample time",
                index: 0,
            });
        }
        ensure_finite("ΦᵀPΦ", integrand)?;
        match &self.last {
            None => self.started = t,
            Some((t0, s0)) => {
                let h = t - *t0;
                ensure_positive("time since the previous monitor sample", h)?;
                let decay = (-h / self.window).exp();
                let half_h = h * constant::<T>(0.5);
                // Exact decay, trapezoidal integrand (module docs).
                self.gram = self.gram * decay + (s0 * decay + integrand) * half_h;
                self.weight = self.weight * decay + (decay + T::one()) * half_h;
            }
        }
        self.last = Some((t, *integrand));
        Ok(())
    }

    /// Adds the sample ΦᵀPΦ of the regressor `phi` = Φ(x, u) ∈ ℝᴺˣᴾ and weight
    /// `p` = P, taken at time `t`.
    ///
    /// ```
    /// use adaptid_core::{FullMatrix, Parameterisation, PersistenceMonitor};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let mut m = PersistenceMonitor::<f64, 4>::new(10.0)?;
    /// for k in 0..=1000 {
    ///     let t = k as f64 * 0.01;
    ///     let x = Vector2::new(t.sin(), t.cos());
    ///     m.push_regressor(t, &par.regressor(&x, &Vector1::new(0.0)), &Matrix2::identity())?;
    /// }
    /// assert!(m.is_exciting(0.1));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As for [`push`](Self::push); a non-finite `phi` or `p` is
    /// [`Error::NonFinite`].
    pub fn push_regressor<const N: usize>(
        &mut self,
        t: T,
        phi: &SMatrix<T, N, P>,
        p: &SMatrix<T, N, N>,
    ) -> Result<(), Error> {
        ensure_finite("Φ", phi)?;
        ensure_finite("P", p)?;
        self.push(t, &(phi.transpose() * (p * phi)))
    }

    /// G(t) ≈ ∫_{t−T₀}^{t} ΦᵀPΦ dτ (exponentially weighted).
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix1;
    /// let mut m = PersistenceMonitor::<f64, 1>::new(1.0)?;
    /// m.push(0.0, &Matrix1::new(2.0))?;
    /// m.push(1.0, &Matrix1::new(2.0))?;
    /// // G = 2·∫₀¹ e^{−(1−τ)} dτ = 2W, here by one trapezoid: W = (e^{−1} + 1)/2
    /// assert!((m.gram()[0] - 2.0 * m.weight()).abs() < 1e-15);
    /// assert!((m.weight() - ((-1.0_f64).exp() + 1.0) / 2.0).abs() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn gram(&self) -> &SMatrix<T, P, P> {
        &self.gram
    }

    /// W(t) = T₀(1 − e^{−(t − t₀)/T₀}), the total weight of the samples in G.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix1;
    /// let mut m = PersistenceMonitor::<f64, 1>::new(2.0)?;
    /// for k in 0..=10_000 {
    ///     m.push(k as f64 * 1e-3, &Matrix1::new(1.0))?;
    /// }
    /// // After t = 10 = 5T₀: W = T₀(1 − e^{−5}).
    /// assert!((m.weight() - 2.0 * (1.0 - (-5.0_f64).exp())).abs() < 1e-6);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn weight(&self) -> T {
        self.weight
    }

    /// The time of the last sample, if any.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix1;
    /// let mut m = PersistenceMonitor::<f64, 1>::new(1.0)?;
    /// assert_eq!(m.time(), None);
    /// m.push(0.3, &Matrix1::new(1.0))?;
    /// assert_eq!(m.time(), Some(0.3));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn time(&self) -> Option<T> {
        self.last.as_ref().map(|(t, _)| *t)
    }

    /// Time covered since the first sample.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix1;
    /// let mut m = PersistenceMonitor::<f64, 1>::new(1.0)?;
    /// assert_eq!((m.time(), m.elapsed()), (None, 0.0));
    /// m.push(2.0, &Matrix1::new(1.0))?;
    /// m.push(2.5, &Matrix1::new(1.0))?;
    /// assert_eq!((m.time(), m.elapsed()), (Some(2.5), 0.5));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn elapsed(&self) -> T {
        self.time().map_or(T::zero(), |t| t - self.started)
    }

    /// The level L = G/W, the weighted mean of ΦᵀPΦ over the window: PE with
    /// level α₀ means L ≥ α₀ I. `None` until two samples span some time.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix1;
    /// let mut m = PersistenceMonitor::<f64, 1>::new(10.0)?;
    /// m.push(0.0, &Matrix1::new(3.0))?;
    /// assert!(m.level().is_none()); // one sample spans no time
    /// m.push(0.1, &Matrix1::new(3.0))?;
    /// assert!((m.level().unwrap()[0] - 3.0).abs() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn level(&self) -> Option<SMatrix<T, P, P>> {
        (self.weight > T::zero()).then(|| self.gram / self.weight)
    }

    /// Whether L ≥ α₀ I, checked by a Cholesky factorisation of L − α₀I (cheap
    /// enough to run at every sample). `false` before any time has been covered.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix2;
    /// let mut m = PersistenceMonitor::<f64, 2>::new(1.0)?;
    /// assert!(!m.is_exciting(1e-3)); // nothing covered yet
    /// m.push(0.0, &Matrix2::new(1.0, 0.0, 0.0, 1e-4))?;
    /// m.push(1.0, &Matrix2::new(1.0, 0.0, 0.0, 1e-4))?;
    /// assert!(m.is_exciting(1e-5) && !m.is_exciting(1e-3));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn is_exciting(&self, alpha0: T) -> bool {
        self.level().is_some_and(|level| {
            Cholesky::new(level - SMatrix::<T, P, P>::identity() * alpha0).is_some()
        })
    }

    /// The eigen-decomposition of the level L = G/W: λ_min, the condition number,
    /// and the directions of θ. `None` until two samples span some time (and
    /// for P = 0).
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix2;
    /// let mut m = PersistenceMonitor::<f64, 2>::new(1.0)?;
    /// assert!(m.report().is_none());
    /// m.push(0.0, &Matrix2::new(4.0, 0.0, 0.0, 1.0))?;
    /// m.push(0.5, &Matrix2::new(4.0, 0.0, 0.0, 1.0))?;
    /// let r = m.report().unwrap();
    /// assert!((r.lambda_min - 1.0).abs() < 1e-14 && (r.condition_number - 4.0).abs() < 1e-13);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn report(&self) -> Option<ExcitationReport<T, P>> {
        if P == 0 {
            return None;
        }
        let level = self.level()?;
        let (eigenvalues, eigenvectors) = symmetric_eigen(&level);
        let lambda_min = eigenvalues[0];
        let lambda_max = eigenvalues[P - 1];
        let condition_number = if lambda_min > T::zero() {
            lambda_max / lambda_min
        } else {
            constant(f64::INFINITY)
        };
        Some(ExcitationReport {
            time: self.time().unwrap_or_else(T::zero),
            eigenvalues,
            eigenvectors,
            lambda_min,
            lambda_max,
            condition_number,
        })
    }
}

/// How well each direction of θ is excited: the eigen-decomposition of the
/// level L = G/W of a [`PersistenceMonitor`] (theory §5).
///
/// ```
/// use adaptid_core::monitor::PersistenceMonitor;
/// use nalgebra::{Matrix1, Matrix1x3};
/// // Φ = [sin t, 2 sin t, cos t]: θ₀ and θ₁ are only seen through θ₀ + 2θ₁.
/// let mut monitor = PersistenceMonitor::<f64, 3>::new(10.0)?;
/// for k in 0..=20_000 {
///     let t = k as f64 * 1e-3;
///     let phi = Matrix1x3::new(t.sin(), 2.0 * t.sin(), t.cos());
///     monitor.push_regressor(t, &phi, &Matrix1::identity())?;
/// }
/// let report = monitor.report().unwrap();
/// assert_eq!(report.rank(1e-9), 2);
/// assert_eq!(report.poorly_excited(1e-3), 1);
/// // the unexcited direction is (2, −1, 0)/√5: θ₀ and θ₁ load on it, θ₂ does not
/// let load = report.loadings(1e-3);
/// assert!((load[0] - 0.8).abs() < 1e-9 && (load[1] - 0.2).abs() < 1e-9 && load[2] < 1e-9);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExcitationReport<T: Scalar, const P: usize> {
    /// Time of the last sample.
    pub time: T,
    /// The eigenvalues of L, ascending.
    pub eigenvalues: SVector<T, P>,
    /// The orthonormal eigenvectors of L, one column per eigenvalue, same order.
    pub eigenvectors: SMatrix<T, P, P>,
    /// The smallest eigenvalue of L (α₀ of the PE condition that holds).
    pub lambda_min: T,
    /// The largest eigenvalue of L.
    pub lambda_max: T,
    /// λ_max/λ_min, infinite when λ_min ≤ 0.
    pub condition_number: T,
}

impl<T: Scalar, const P: usize> ExcitationReport<T, P> {
    /// The numerical rank: eigenvalues above `relative_tolerance · λ_max`.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix2;
    /// let mut m = PersistenceMonitor::<f64, 2>::new(1.0)?;
    /// m.push(0.0, &Matrix2::new(1.0, 0.0, 0.0, 0.0))?;
    /// m.push(1.0, &Matrix2::new(1.0, 0.0, 0.0, 0.0))?;
    /// assert_eq!(m.report().unwrap().rank(1e-9), 1);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn rank(&self, relative_tolerance: T) -> usize {
        let cut = self.lambda_max * relative_tolerance;
        self.eigenvalues.iter().filter(|&&l| l > cut).count()
    }

    /// How many directions have an eigenvalue below `alpha0`: they are the first
    /// columns of [`eigenvectors`](Self::eigenvectors).
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix3;
    /// let mut m = PersistenceMonitor::<f64, 3>::new(1.0)?;
    /// let s = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1e-2, 1e-6));
    /// m.push(0.0, &s)?;
    /// m.push(1.0, &s)?;
    /// assert_eq!(m.report().unwrap().poorly_excited(1e-3), 1);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn poorly_excited(&self, alpha0: T) -> usize {
        self.eigenvalues.iter().filter(|&&l| l < alpha0).count()
    }

    /// For each θ component i, the fraction of the unit vector eᵢ that lies in the
    /// poorly excited subspace (eigenvalues below `alpha0`): `Σₖ vₖ[i]²`, in [0, 1].
    /// A component with loading near 1 is not being learned at all.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::Matrix2;
    /// let mut m = PersistenceMonitor::<f64, 2>::new(1.0)?;
    /// let s = Matrix2::new(1.0, 0.0, 0.0, 1e-8); // θ₁ is barely seen
    /// m.push(0.0, &s)?;
    /// m.push(1.0, &s)?;
    /// let load = m.report().unwrap().loadings(1e-3);
    /// assert!(load[0] < 1e-12 && (load[1] - 1.0).abs() < 1e-12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn loadings(&self, alpha0: T) -> SVector<T, P> {
        let k = self.poorly_excited(alpha0);
        SVector::from_fn(|i, _| {
            (0..k).fold(T::zero(), |acc, j| {
                let v = self.eigenvectors[(i, j)];
                acc + v * v
            })
        })
    }

    /// The share of a direction c of parameter space that lies in the poorly
    /// excited subspace (eigenvalues below `alpha0`), Σₖ (vₖᵀc)² / cᵀc in [0, 1]:
    /// a combination cᵀθ with a share near 0 is learned even when other
    /// directions are not. Zero for c = 0.
    ///
    /// ```
    /// use adaptid_core::monitor::PersistenceMonitor;
    /// use nalgebra::{Matrix2, Vector2};
    /// let mut m = PersistenceMonitor::<f64, 2>::new(1.0)?;
    /// m.push(0.0, &Matrix2::new(1.0, 0.0, 0.0, 0.0))?;
    /// m.push(1.0, &Matrix2::new(1.0, 0.0, 0.0, 0.0))?; // θ₁ is never seen
    /// let r = m.report().unwrap();
    /// assert_eq!(r.unexcited_share(&Vector2::new(1.0, 0.0), 0.1), 0.0);
    /// assert!((r.unexcited_share(&Vector2::new(1.0, 1.0), 0.1) - 0.5).abs() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn unexcited_share(&self, c: &SVector<T, P>, alpha0: T) -> T {
        let cc = c.dot(c);
        if cc == T::zero() {
            return T::zero();
        }
        let k = self.poorly_excited(alpha0);
        (0..k).fold(T::zero(), |acc, j| {
            let w = self.eigenvectors.column(j).dot(c);
            acc + w * w
        }) / cc
    }

    /// The excitation along a direction c of parameter space, the Rayleigh
    /// quotient cᵀLc / cᵀc: how well the combination cᵀθ is being learned
    /// (e.g. c = ∂Ω/∂θ for the gyroscope's rate). Zero for c = 0.
    ///
    /// ```
    /// use adaptid_core::PersistenceMonitor;
    /// use nalgebra::{Matrix2, Vector2};
    /// let mut m = PersistenceMonitor::<f64, 2>::new(1.0)?;
    /// let s = Matrix2::new(4.0, 0.0, 0.0, 1.0);
    /// m.push(0.0, &s)?;
    /// m.push(1.0, &s)?;
    /// // cᵀLc for a unit c: how strongly the combination cᵀθ is excited.
    /// assert!((m.report().unwrap().along(&Vector2::new(0.0, 1.0)) - 1.0).abs() < 1e-12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn along(&self, c: &SVector<T, P>) -> T {
        let cc = c.dot(c);
        if cc == T::zero() {
            return T::zero();
        }
        // L = V diag(λ) Vᵀ, so cᵀLc = Σ λₖ (vₖᵀc)².
        let w = self.eigenvectors.tr_mul(c);
        w.iter()
            .zip(self.eigenvalues.iter())
            .fold(T::zero(), |acc, (&wk, &lk)| acc + lk * wk * wk)
            / cc
    }
}

/// Whether the regressor is exciting enough, as judged by a [`PersistenceObserver`].
///
/// ```
/// use adaptid_core::ExcitationStatus;
/// assert_ne!(ExcitationStatus::WarmingUp, ExcitationStatus::Exciting);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ExcitationStatus {
    /// Less than one window T₀ has been covered: no judgement yet.
    WarmingUp,
    /// L ≥ α₀ I: every direction of θ is excited.
    Exciting,
    /// Some direction has level below α₀: estimates along it cannot be trusted.
    Deficient,
}

/// A change of [`ExcitationStatus`] after the warm-up.
///
/// ```
/// use adaptid_core::ExcitationEvent;
/// let e = ExcitationEvent::Lost { time: 10.0, lambda_min: 1e-16 };
/// assert!(matches!(e, ExcitationEvent::Lost { time, .. } if time == 10.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ExcitationEvent<T> {
    /// Excitation fell below α₀ (or was below it when the warm-up ended).
    Lost {
        /// The record time at which it was detected.
        time: T,
        /// λ_min of the level at that time.
        lambda_min: T,
    },
    /// Excitation rose back above α₀ (or was above it when the warm-up ended).
    Regained {
        /// The record time at which it was detected.
        time: T,
        /// λ_min of the level at that time.
        lambda_min: T,
    },
}

#[cfg(feature = "std")]
/// An [`Observer`] that runs a [`PersistenceMonitor`] inside a
/// [`Simulation`](crate::Simulation): at each record it adds Φ(x, u)ᵀPΦ(x, u),
/// tests L ≥ α₀ I and logs an [`ExcitationEvent`] when the status changes.
///
/// ```
/// use adaptid_core::monitor::{ExcitationEvent, ExcitationStatus, PersistenceObserver};
/// use adaptid_core::*;
/// use nalgebra::{Matrix2, Matrix2x1};
/// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// let id = SeriesParallel::builder(
///     -2.0 * Matrix2::identity(),
///     FullMatrix::<f64, 2, 1, 4>::new(b)?,
///     Lyapunov::new(AdaptationGain::scalar(20.0)?),
/// )
/// .build()?;
/// let mut pe = PersistenceObserver::for_identifier(&id, 10.0, 1e-3)?;
/// // one frequency is enough for a second-order plant (theory §5)
/// let u = PerChannel([Sinusoid::new(2.0, 1.0)]);
/// Simulation::new(LinearPlant::new(a, b)?, u, id)
///     .dt(1e-2).t_end(60.0).record_every(0.1)
///     .run_observed(&mut pe)?;
/// assert_eq!(pe.status(), ExcitationStatus::Exciting);
/// assert!(matches!(pe.events()[0], ExcitationEvent::Regained { .. }));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct PersistenceObserver<T: Scalar, Par, const N: usize, const P: usize> {
    monitor: PersistenceMonitor<T, P>,
    parameterisation: Par,
    p: SMatrix<T, N, N>,
    alpha0: T,
    status: ExcitationStatus,
    events: Vec<ExcitationEvent<T>>,
    fault: Option<Error>,
}

#[cfg(feature = "std")]
impl<T: Scalar, Par, const N: usize, const P: usize> PersistenceObserver<T, Par, N, P> {
    /// A monitor of window `window` = T₀ on Φ from `parameterisation`, weighted
    /// by `p` = P, flagging levels below `alpha0` = α₀.
    ///
    /// ```
    /// use adaptid_core::{monitor::PersistenceObserver, FullMatrix};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let pe = PersistenceObserver::<f64, _, 2, 4>::new(par.clone(), Matrix2::identity(), 10.0, 1e-3)?;
    /// assert_eq!(pe.threshold(), 1e-3);
    /// assert!(PersistenceObserver::<f64, _, 2, 4>::new(par.clone(), Matrix2::identity(), 10.0, 0.0).is_err());
    /// // A weight that is not positive definite measures no excitation.
    /// assert!(PersistenceObserver::<f64, _, 2, 4>::new(par, -Matrix2::identity(), 10.0, 1e-3).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a bad `window` or `alpha0`;
    /// [`Error::NonFinite`], [`Error::NotSymmetric`] or
    /// [`Error::NotPositiveDefinite`] for a `p` that is not a finite
    /// symmetric positive definite weight (with P = −I every level is
    /// negative, and the observer would report a loss of excitation on any
    /// signal).
    pub fn new(
        parameterisation: Par,
        p: SMatrix<T, N, N>,
        window: T,
        alpha0: T,
    ) -> Result<Self, Error> {
        ensure_positive("PE threshold α₀", alpha0)?;
        crate::check::ensure_symmetric_positive_definite("P", &p)?;
        Ok(Self {
            monitor: PersistenceMonitor::new(window)?,
            parameterisation,
            p,
            alpha0,
            status: ExcitationStatus::WarmingUp,
            events: Vec::new(),
            fault: None,
        })
    }

    /// A monitor on the regressor and the weight P of `identifier`.
    ///
    /// ```
    /// use adaptid_core::{monitor::PersistenceObserver, AdaptationGain, ExcitationStatus, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let id = SeriesParallel::builder(-Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?,
    ///                                  Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// let pe = PersistenceObserver::for_identifier(&id, 10.0, 1e-3)?; // Φ and P of the identifier
    /// assert_eq!((pe.status(), pe.events().len(), pe.fault()), (ExcitationStatus::WarmingUp, 0, None));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As for [`new`](Self::new).
    pub fn for_identifier<Law, const M: usize>(
        identifier: &SeriesParallel<T, Par, Law, N, M, P>,
        window: T,
        alpha0: T,
    ) -> Result<Self, Error>
    where
        Par:
            Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> + Clone,
        Law: AdaptiveLaw<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    {
        Self::new(
            identifier.parameterisation().clone(),
            *identifier.p(),
            window,
            alpha0,
        )
    }

    /// The monitor, for its Gram matrix and [`report`](PersistenceMonitor::report).
    ///
    /// ```
    /// use adaptid_core::{monitor::PersistenceObserver, FullMatrix};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let pe = PersistenceObserver::<f64, _, 2, 4>::new(par, Matrix2::identity(), 10.0, 1e-3)?;
    /// assert_eq!(pe.monitor().window(), 10.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn monitor(&self) -> &PersistenceMonitor<T, P> {
        &self.monitor
    }

    /// The current status.
    ///
    /// ```
    /// use adaptid_core::*;
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?,
    ///                                  Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// let mut pe = PersistenceObserver::for_identifier(&id, 5.0, 1e-3)?;
    /// // No input, only a free oscillation that dies out: excitation is lost.
    /// let u = |_t: f64| nalgebra::Vector1::new(0.0);
    /// Simulation::new(LinearPlant::new(a, b)?, u, id).dt(1e-2).t_end(40.0).record_every(0.1)
    ///     .initial_plant_state(nalgebra::Vector2::new(1.0, 0.0))
    ///     .run_observed(&mut pe)?;
    /// assert_eq!(pe.status(), ExcitationStatus::Deficient);
    /// assert!(matches!(pe.events().last(), Some(ExcitationEvent::Lost { .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn status(&self) -> ExcitationStatus {
        self.status
    }

    /// Every status change after the warm-up, in time order.
    ///
    /// ```
    /// use adaptid_core::*;
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?,
    ///                                  Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// let mut pe = PersistenceObserver::for_identifier(&id, 5.0, 1e-3)?;
    /// // The input stops at t = 20: excitation is found at the end of the warm-up, then lost.
    /// let u = |t: f64| nalgebra::Vector1::new(if t < 20.0 { 2.0 * t.sin() } else { 0.0 });
    /// Simulation::new(LinearPlant::new(a, b)?, u, id).dt(1e-2).t_end(60.0).record_every(0.1).run_observed(&mut pe)?;
    /// let times: Vec<f64> = pe.events().iter().map(|e| match *e {
    ///     ExcitationEvent::Regained { time, .. } | ExcitationEvent::Lost { time, .. } => time,
    ///     _ => unreachable!(),
    /// }).collect();
    /// assert!(matches!(pe.events()[0], ExcitationEvent::Regained { .. }));
    /// assert!(matches!(pe.events().last(), Some(ExcitationEvent::Lost { .. })));
    /// assert!(*times.last().unwrap() > 20.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn events(&self) -> &[ExcitationEvent<T>] {
        &self.events
    }

    /// The threshold α₀.
    ///
    /// ```
    /// use adaptid_core::{monitor::PersistenceObserver, FullMatrix};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// assert_eq!(PersistenceObserver::<f64, _, 2, 4>::new(par, Matrix2::identity(), 10.0, 0.5)?.threshold(), 0.5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn threshold(&self) -> T {
        self.alpha0
    }

    /// The first record the monitor had to skip (non-finite or out of time
    /// order), if any; every record before it was used.
    ///
    /// ```
    /// use adaptid_core::{monitor::PersistenceObserver, FullMatrix, Observer, Record};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let mut pe = PersistenceObserver::new(par, Matrix2::identity(), 10.0, 1e-3)?;
    /// let r = |t: f64, x0: f64| Record { t, x: Vector2::new(x0, 0.0), x_hat: Vector2::zeros(),
    ///                                    u: Vector1::zeros(), theta_hat: Vector4::zeros(), lyapunov: None };
    /// pe.observe(&r(0.0, 1.0));
    /// pe.observe(&r(0.1, f64::NAN)); // skipped, and kept as the fault
    /// pe.observe(&r(0.2, 1.0));
    /// assert!(pe.fault().is_some() && pe.monitor().time() == Some(0.2));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn fault(&self) -> Option<&Error> {
        self.fault.as_ref()
    }
}

#[cfg(feature = "std")]
impl<T, Par, const N: usize, const M: usize, const P: usize>
    Observer<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
    for PersistenceObserver<T, Par, N, P>
where
    T: Scalar,
    Par: Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        let phi = self.parameterisation.regressor(&record.x, &record.u);
        if let Err(e) = self.monitor.push_regressor(record.t, &phi, &self.p) {
            self.fault.get_or_insert(e);
            return;
        }
        if self.monitor.elapsed() < self.monitor.window() {
            return;
        }
        let status = if self.monitor.is_exciting(self.alpha0) {
            ExcitationStatus::Exciting
        } else {
            ExcitationStatus::Deficient
        };
        if status != self.status {
            // λ_min only at a change: the Cholesky test above is the cheap per-record check.
            let lambda_min = self
                .monitor
                .report()
                .map_or(constant(f64::NAN), |r| r.lambda_min);
            self.events.push(match status {
                ExcitationStatus::Exciting => ExcitationEvent::Regained {
                    time: record.t,
                    lambda_min,
                },
                _ => ExcitationEvent::Lost {
                    time: record.t,
                    lambda_min,
                },
            });
            self.status = status;
        }
    }
    fn wants_steps(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn constant_integrand_level_is_exact() {
        // With S constant, L = S exactly whatever the spacing (trapezoid is exact).
        let s = Matrix3::new(2.0, 0.5, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.25);
        let mut m = PersistenceMonitor::new(3.0).unwrap();
        let mut t = 0.0;
        for k in 0..200 {
            m.push(t, &s).unwrap();
            t += 0.01 + 0.05 * (k % 3) as f64;
        }
        assert!((m.level().unwrap() - s).amax() < 1e-14);
        // W → T₀(1 − e^{−elapsed/T₀}); the trapezoid's local error is h³/(12T₀²)
        // per step, so with h ≤ 0.11 and T₀ = 3 the total stays below 1e-3.
        let expected = 3.0 * (1.0 - (-m.elapsed() / 3.0).exp());
        assert!((m.weight() - expected).abs() < 1e-3);
        assert!((m.weight() - expected).abs() > 0.0); // it is a quadrature, not a formula
    }

    #[test]
    fn forgetting_drops_a_direction_no_longer_excited() {
        // Excite θ₀ only up to t = 10, then θ₁ only: after 5 windows θ₀ weighs e^{−5}.
        let mut m = PersistenceMonitor::<f64, 2>::new(2.0).unwrap();
        for k in 0..=20_000 {
            let t = k as f64 * 1e-3;
            let s = if t <= 10.0 {
                SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, 0.0)
            } else {
                SMatrix::<f64, 2, 2>::new(0.0, 0.0, 0.0, 1.0)
            };
            m.push(t, &s).unwrap();
        }
        let r = m.report().unwrap();
        // level of θ₀ = e^{−10/2}(1 − e^{−5}) / (1 − e^{−10}) ≈ 6.7e−3, up to the trapezoid at the jump.
        let expected = (-5.0_f64).exp() * (1.0 - (-5.0_f64).exp()) / (1.0 - (-10.0_f64).exp());
        assert!((r.lambda_min - expected).abs() < 1e-5, "{}", r.lambda_min);
        assert!(!m.is_exciting(0.01) && m.is_exciting(0.005));
        assert_eq!(r.loadings(0.01), nalgebra::Vector2::new(1.0, 0.0));
    }

    #[test]
    fn bad_samples_are_rejected_and_leave_the_monitor_unchanged() {
        let mut m = PersistenceMonitor::<f64, 1>::new(1.0).unwrap();
        m.push(1.0, &SMatrix::identity()).unwrap();
        m.push(2.0, &SMatrix::identity()).unwrap();
        let before = m.clone();
        assert!(matches!(
            m.push(2.0, &SMatrix::identity()),
            Err(Error::NotPositive { .. })
        ));
        assert!(matches!(
            m.push(3.0, &SMatrix::from_element(f64::NAN)),
            Err(Error::NonFinite { .. })
        ));
        assert!(matches!(
            m.push(f64::INFINITY, &SMatrix::identity()),
            Err(Error::NonFinite { .. })
        ));
        assert_eq!(m, before);
        assert!(PersistenceMonitor::<f64, 1>::new(0.0).is_err());
        assert!(PersistenceMonitor::<f64, 1>::new(f64::NAN).is_err());
    }
}
