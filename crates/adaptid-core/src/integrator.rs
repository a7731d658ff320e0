//! One-step explicit integrators over any [`OdeState`].

use crate::scalar::constant;
use crate::{OdeState, Scalar};

/// An explicit one-step method: advances `y` from `t` to `t + h` using the
/// right-hand side `f(t, y)`.
///
/// The method is generic over the state, so the same integrator advances a
/// plant, an identifier, or both together.
///
/// ```
/// use adaptid_core::{Integrator, Rk4};
/// use nalgebra::Vector1;
/// // ẏ = −y from y(0) = 1: one RK4 step of h = 0.1 matches e^{−0.1} to O(h⁵).
/// let y = Rk4.step(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 0.1);
/// assert!((y[0] - (-0.1_f64).exp()).abs() < 1e-6);
/// assert_eq!(Integrator::<f64>::stages(&Rk4), 4);
/// ```
pub trait Integrator<T: Scalar> {
    /// The order of the global error, O(hᵒʳᵈᵉʳ).
    fn order(&self) -> u32;
    /// Right-hand-side evaluations per step.
    fn stages(&self) -> usize;
    /// One step of size `h` from `(t, y)`; returns the new state.
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S;
}

/// `y + a·x` as a new state.
#[inline]
fn add<S: OdeState>(y: &S, a: S::Scalar, x: &S) -> S {
    let mut out = y.clone();
    out.axpy(a, x);
    out
}

/// Explicit (forward) Euler: first order, one evaluation per step.
///
/// ```
/// use adaptid_core::{Euler, Integrator};
/// use nalgebra::Vector1;
/// let y = Euler.step(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 0.1);
/// assert_eq!(y[0], 0.9);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Euler;

impl<T: Scalar> Integrator<T> for Euler {
    fn order(&self) -> u32 {
        1
    }
    fn stages(&self) -> usize {
        1
    }
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        add(y, h, &f(t, y))
    }
}

/// Heun's method (explicit trapezoidal rule): second order, two evaluations per step.
///
/// ```
/// use adaptid_core::{Heun, Integrator};
/// use nalgebra::Vector1;
/// // For ẏ = −y Heun's step is y·(1 − h + h²/2).
/// let y = Heun.step(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 0.1);
/// assert!((y[0] - 0.905).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Heun;

impl<T: Scalar> Integrator<T> for Heun {
    fn order(&self) -> u32 {
        2
    }
    fn stages(&self) -> usize {
        2
    }
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        let half: T = constant(0.5);
        let k1 = f(t, y);
        let k2 = f(t + h, &add(y, h, &k1));
        let mut out = add(y, half * h, &k1);
        out.axpy(half * h, &k2);
        out
    }
}

/// The classical fourth-order Runge–Kutta method, four evaluations per step.
///
/// ```
/// use adaptid_core::{Integrator, Rk4};
/// use nalgebra::Vector1;
/// // For ẏ = −y the RK4 step is the degree-4 Taylor polynomial of e^{−h}.
/// let h = 0.1_f64;
/// let y = Rk4.step(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), h);
/// let taylor = 1.0 - h + h * h / 2.0 - h.powi(3) / 6.0 + h.powi(4) / 24.0;
/// assert!((y[0] - taylor).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rk4;

impl<T: Scalar> Integrator<T> for Rk4 {
    fn order(&self) -> u32 {
        4
    }
    fn stages(&self) -> usize {
        4
    }
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        let half_h = h * constant::<T>(0.5);
        let sixth_h = h / constant::<T>(6.0);
        let k1 = f(t, y);
        let k2 = f(t + half_h, &add(y, half_h, &k1));
        let k3 = f(t + half_h, &add(y, half_h, &k2));
        let k4 = f(t + h, &add(y, h, &k3));
        let mut out = add(y, sixth_h, &k1);
        let third_h = sixth_h + sixth_h;
        out.axpy(third_h, &k2);
        out.axpy(third_h, &k3);
        out.axpy(sixth_h, &k4);
        out
    }
}
