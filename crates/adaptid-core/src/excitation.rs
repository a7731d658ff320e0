//! Excitation signals u(t).

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, Dim, OVector, SVector};

use crate::Scalar;

/// The input u(t) ∈ ℝᴹ applied to the plant.
///
/// `M` is a nalgebra dimension: `Const<M>` for a static number of inputs,
/// `Dyn` for one read from a file. Any closure `Fn(T) -> OVector<T, M>` is an
/// excitation; [`PerChannel`] builds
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
pub trait Excitation<T: Scalar, M: Dim>
where
    DefaultAllocator: Allocator<M>,
{
    /// u at time `t`.
    ///
    /// ```
    /// use adaptid_core::Excitation;
    /// use nalgebra::Vector1;
    /// // A closure is an excitation: a feedback-free test input u(t) = sign(sin t).
    /// let u = |t: f64| Vector1::new(t.sin().signum());
    /// assert_eq!(u.input(1.0), Vector1::new(1.0));
    /// ```
    fn input(&self, t: T) -> OVector<T, M>;
}

impl<T: Scalar, F: Fn(T) -> OVector<T, M>, M: Dim> Excitation<T, M> for F
where
    DefaultAllocator: Allocator<M>,
{
    #[inline]
    fn input(&self, t: T) -> OVector<T, M> {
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

impl<T: Scalar, S: Signal<T>, const M: usize> Excitation<T, Const<M>> for PerChannel<S, M> {
    #[inline]
    fn input(&self, t: T) -> SVector<T, M> {
        SVector::from_fn(|i, _| self.0[i].value(t))
    }
}

/// The window, in radians of the fastest channel, within which
/// [`PhasorSinusoids`] rotates its anchor phasor: |ω·(t − t_a)| ≤ 1/4, where
/// the polynomials of [`small_sin_cos`] are exact to rounding.
const PHASOR_WINDOW: f64 = 0.25;

/// sin θ and cos θ for |θ| ≤ 1/4 by their Taylor polynomials through θ¹¹
/// and θ¹² (Horner in θ²). The first omitted terms, θ¹³/13! and θ¹⁴/14!,
/// are below 2.4e-18 and 4.3e-20 there, under half an ulp of sin θ and of
/// cos θ: the polynomials are correct to rounding.
#[inline]
fn small_sin_cos<T: Scalar>(theta: T) -> (T, T) {
    let c = crate::scalar::constant::<T>;
    let x2 = theta * theta;
    // 1/n! for the odd and even n.
    let sin = theta
        * (T::one()
            + x2 * (c(-1.0 / 6.0)
                + x2 * (c(1.0 / 120.0)
                    + x2 * (c(-1.0 / 5040.0)
                        + x2 * (c(1.0 / 362_880.0) + x2 * c(-1.0 / 39_916_800.0))))));
    let cos = T::one()
        + x2 * (c(-0.5)
            + x2 * (c(1.0 / 24.0)
                + x2 * (c(-1.0 / 720.0)
                    + x2 * (c(1.0 / 40_320.0)
                        + x2 * (c(-1.0 / 3_628_800.0) + x2 * c(1.0 / 479_001_600.0))))));
    (sin, cos)
}

/// Where [`PhasorSinusoids`] last re-synchronised: t_a and, per channel,
/// sin and cos of ωt_a + φ.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Anchor<T, const M: usize> {
    t: T,
    sin: [T; M],
    cos: [T; M],
}

/// One sinusoid per channel, u_i(t) = a_i sin(ω_i t + φ_i) (the same input
/// as [`PerChannel`] of [`Sinusoid`]s), evaluated by rotating a phasor
/// instead of calling `sin` at every time: a fast path for integrators that
/// evaluate u at many nearby times.
///
/// At a re-synchronisation time t_a it computes sin and cos of ω_i t_a + φ_i
/// with the library functions; at a time t near it, with d = t − t_a,
/// sin(ω_i t + φ_i) = sin(ω_i t_a + φ_i)·cos(ω_i d) + cos(ω_i t_a + φ_i)·sin(ω_i d),
/// with sin and cos of the small angle ω_i d from short polynomials. It
/// re-synchronises at t whenever |ω_i d| would exceed 1/4 for some channel,
/// so no error accumulates: every value is within a few roundings of
/// a_i sin(ω_i t + φ_i), over the whole run. The direct form rounds ω_i t
/// first (an error of up to ½ ulp(ω_i t) in the angle, 3e-14 rad at
/// ω_i t = 500); the two agree to that rounding plus a few ulps of a_i.
///
/// The anchor lives in a [`Cell`](core::cell::Cell), so the signal is not
/// `Sync`; clone it for each thread.
///
/// ```
/// use adaptid_core::{Excitation, PerChannel, PhasorSinusoids, Sinusoid};
/// let channels = [Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)];
/// let (direct, phasor) = (PerChannel(channels), PhasorSinusoids::new(channels));
/// for k in 0..2_000 {
///     let t = 0.0123 * f64::from(k);
///     let (a, b) = (direct.input(t), phasor.input(t));
///     // The rounding of ω·t in the direct form, plus a few ulps of 400.
///     let bound = 400.0 * f64::EPSILON * (10.0 * t + 8.0);
///     assert!((a - b).amax() <= bound, "t = {t}: {a} vs {b}");
/// }
/// ```
pub struct PhasorSinusoids<T: Scalar, const M: usize> {
    channels: [Sinusoid<T>; M],
    /// The largest |t − t_a| rotated from one anchor: 1/4 over the fastest ω.
    window: T,
    anchor: core::cell::Cell<Option<Anchor<T, M>>>,
}

// By hand: `Cell` is `Clone` and `Debug` only for `Copy` contents, which
// the derives would not infer from `T: Scalar`.
impl<T: Scalar, const M: usize> Clone for PhasorSinusoids<T, M> {
    fn clone(&self) -> Self {
        Self {
            channels: self.channels,
            window: self.window,
            anchor: core::cell::Cell::new(self.anchor.get()),
        }
    }
}

impl<T: Scalar, const M: usize> core::fmt::Debug for PhasorSinusoids<T, M> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PhasorSinusoids")
            .field("channels", &self.channels)
            .field("window", &self.window)
            .finish_non_exhaustive()
    }
}

impl<T: Scalar, const M: usize> PhasorSinusoids<T, M> {
    /// The input a_i sin(ω_i t + φ_i) on channel i.
    ///
    /// ```
    /// use adaptid_core::{Excitation, PhasorSinusoids, Sinusoid};
    /// let u = PhasorSinusoids::new([Sinusoid::new(2.0, 1.0).with_phase(0.5)]);
    /// assert!((u.input(0.0)[0] - 2.0 * 0.5_f64.sin()).abs() < 1e-15);
    /// ```
    pub fn new(channels: [Sinusoid<T>; M]) -> Self {
        let fastest = channels
            .iter()
            .fold(T::zero(), |m, s| m.max(s.frequency.abs()));
        let window = if fastest > T::zero() {
            crate::scalar::constant::<T>(PHASOR_WINDOW) / fastest
        } else {
            T::max_value().unwrap_or(T::one())
        };
        Self {
            channels,
            window,
            anchor: core::cell::Cell::new(None),
        }
    }

    /// The sinusoids, one per channel.
    ///
    /// ```
    /// use adaptid_core::{PhasorSinusoids, Sinusoid};
    /// let s = [Sinusoid::new(1.0, 3.0)];
    /// assert_eq!(PhasorSinusoids::new(s).channels(), &s);
    /// ```
    pub fn channels(&self) -> &[Sinusoid<T>; M] {
        &self.channels
    }
}

impl<T: Scalar, const M: usize> Excitation<T, Const<M>> for PhasorSinusoids<T, M> {
    #[inline]
    fn input(&self, t: T) -> SVector<T, M> {
        let anchor = match self.anchor.get() {
            Some(a) if (t - a.t).abs() <= self.window => a,
            _ => {
                let mut a = Anchor {
                    t,
                    sin: [T::zero(); M],
                    cos: [T::zero(); M],
                };
                for (i, s) in self.channels.iter().enumerate() {
                    let (sin, cos) = (s.frequency * t + s.phase).sin_cos();
                    a.sin[i] = sin;
                    a.cos[i] = cos;
                }
                self.anchor.set(Some(a));
                a
            }
        };
        let d = t - anchor.t;
        SVector::from_fn(|i, _| {
            let s = &self.channels[i];
            let (sin_d, cos_d) = small_sin_cos(s.frequency * d);
            s.amplitude * (anchor.sin[i] * cos_d + anchor.cos[i] * sin_d)
        })
    }
}
