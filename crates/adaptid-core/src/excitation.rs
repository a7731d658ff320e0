//! Excitation signals u(t).

use nalgebra::SVector;

use crate::Scalar;

/// The input u(t) ∈ ℝᴹ applied to the plant.
///
/// Any closure `Fn(T) -> SVector<T, M>` is an excitation; [`PerChannel`] builds
/// one from a scalar [`Signal`] per input channel.
///
/// u must be a function of `t` alone: the simulator evaluates it once for
/// integrator stages that share a time (RK4's two middle stages, a step's end
/// and the next step's start) and reuses the value.
///
/// ```
/// use adaptid_core::{Excitation, PerChannel, Sinusoid};
/// // the paper's input: u = (400 sin 2t, 400 sin 10t)
/// let u = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)]);
/// let t = 0.3_f64;
/// let value = u.input(t);
/// assert_eq!(value[0], 400.0 * (2.0 * t).sin());
/// assert_eq!(value[1], 400.0 * (10.0 * t).sin());
/// ```
pub trait Excitation<T: Scalar, const M: usize> {
    /// u at time `t`.
    ///
    /// ```
    /// use adaptid_core::Excitation;
    /// use nalgebra::Vector1;
    /// // A closure is an excitation: a feedback-free test input u(t) = sign(sin t).
    /// let u = |t: f64| Vector1::new(t.sin().signum());
    /// assert_eq!(u.input(1.0), Vector1::new(1.0));
    /// ```
    fn input(&self, t: T) -> SVector<T, M>;
}

impl<T: Scalar, F: Fn(T) -> SVector<T, M>, const M: usize> Excitation<T, M> for F {
    #[inline]
    fn input(&self, t: T) -> SVector<T, M> {
        self(t)
    }
}

/// A scalar signal s(t), one channel of an excitation.
///
/// ```
/// use adaptid_core::{Signal, Sinusoid};
/// assert_eq!(Sinusoid::new(2.0, 1.0).value(0.0_f64), 0.0);
/// ```
pub trait Signal<T: Scalar> {
    /// s at time `t`.
    ///
    /// ```
    /// use adaptid_core::Signal;
    /// /// A ramp that saturates at 1.
    /// struct Ramp;
    /// impl Signal<f64> for Ramp {
    ///     fn value(&self, t: f64) -> f64 { t.clamp(0.0, 1.0) }
    /// }
    /// assert_eq!((Ramp.value(0.5), Ramp.value(3.0)), (0.5, 1.0));
    /// ```
    fn value(&self, t: T) -> T;
}

/// a·sin(ω t + φ).
///
/// `frequency` is angular (rad per time unit), as in the paper's (3.16).
///
/// ```
/// use adaptid_core::{Signal, Sinusoid};
/// let s = Sinusoid::new(3.0, 2.0).with_phase(std::f64::consts::FRAC_PI_2);
/// assert!((s.value(0.0) - 3.0).abs() < 1e-15); // a cosine
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid<T> {
    /// Amplitude a.
    pub amplitude: T,
    /// Angular frequency ω.
    pub frequency: T,
    /// Phase φ.
    pub phase: T,
}

impl<T: Scalar> Sinusoid<T> {
    /// a·sin(ω t) with zero phase.
    ///
    /// ```
    /// use adaptid_core::{Signal, Sinusoid};
    /// let s = Sinusoid::new(400.0, 2.0); // the paper's u_x = 400 sin 2t
    /// let t = std::f64::consts::FRAC_PI_4; // 2t = π/2
    /// assert!((s.value(t) - 400.0).abs() < 1e-12);
    /// ```
    pub fn new(amplitude: T, frequency: T) -> Self {
        Self {
            amplitude,
            frequency,
            phase: T::zero(),
        }
    }

    /// The same sinusoid with phase φ.
    ///
    /// ```
    /// use adaptid_core::{Signal, Sinusoid};
    /// let s = Sinusoid::new(1.0, 1.0).with_phase(std::f64::consts::PI);
    /// assert!((s.value(0.5) + 0.5_f64.sin()).abs() < 1e-15); // sin(t + π) = −sin t
    /// ```
    pub fn with_phase(self, phase: T) -> Self {
        Self { phase, ..self }
    }
}

impl<T: Scalar> Signal<T> for Sinusoid<T> {
    #[inline]
    fn value(&self, t: T) -> T {
        self.amplitude * (self.frequency * t + self.phase).sin()
    }
}

/// A sum of `K` sinusoids, Σₖ aₖ sin(ωₖ t + φₖ), stored inline (no allocation).
///
/// ```
/// use adaptid_core::{Signal, Sinusoid, SumOfSinusoids};
/// let s = SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(0.5, 3.0)]);
/// let t = 0.7_f64;
/// assert!((s.value(t) - (t.sin() + 0.5 * (3.0 * t).sin())).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SumOfSinusoids<T, const K: usize>(pub [Sinusoid<T>; K]);

impl<T: Scalar, const K: usize> Signal<T> for SumOfSinusoids<T, K> {
    #[inline]
    fn value(&self, t: T) -> T {
        self.0.iter().fold(T::zero(), |acc, s| acc + s.value(t))
    }
}

/// One scalar signal per input channel: u(t) = (s₀(t), …, s_{M−1}(t)).
///
/// ```
/// use adaptid_core::{Excitation, PerChannel, Sinusoid, SumOfSinusoids};
/// let u = PerChannel([
///     SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 2.0)]),
///     SumOfSinusoids([Sinusoid::new(0.0, 1.0), Sinusoid::new(2.0, 5.0)]),
/// ]);
/// assert_eq!(u.input(0.0_f64), nalgebra::Vector2::zeros());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerChannel<S, const M: usize>(pub [S; M]);

impl<T: Scalar, S: Signal<T>, const M: usize> Excitation<T, M> for PerChannel<S, M> {
    #[inline]
    fn input(&self, t: T) -> SVector<T, M> {
        SVector::from_fn(|i, _| self.0[i].value(t))
    }
}
