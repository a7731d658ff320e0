//! The vector-space operations an explicit integrator needs from a state.

use nalgebra::SMatrix;

use crate::Scalar;

/// A state that explicit one-step methods can advance: a finite-dimensional
/// vector space with `y ← y + a·x`.
///
/// Implemented for every static nalgebra matrix or vector, for [`NoState`] (a law
/// with no internal state) and for pairs, so a composite state such as
/// (plant state, identifier state) needs no code of its own.
///
/// ```
/// use adaptid_core::OdeState;
/// use nalgebra::Vector2;
/// let mut y = (Vector2::new(1.0, 2.0), Vector2::new(0.0, 0.0));
/// y.axpy(2.0, &(Vector2::new(1.0, 1.0), Vector2::new(0.5, 0.0)));
/// assert_eq!(y.0, Vector2::new(3.0, 4.0));
/// assert_eq!(y.1, Vector2::new(1.0, 0.0));
/// assert!(y.all_finite());
/// ```
pub trait OdeState: Clone + core::fmt::Debug {
    /// The scalar the state is made of.
    type Scalar: Scalar;
    /// `self ← self + a·x`.
    fn axpy(&mut self, a: Self::Scalar, x: &Self);
    /// Whether every component is finite (neither NaN nor infinite).
    fn all_finite(&self) -> bool;
}

impl<T: Scalar, const R: usize, const C: usize> OdeState for SMatrix<T, R, C> {
    type Scalar = T;
    #[inline]
    fn axpy(&mut self, a: T, x: &Self) {
        // Contiguous slices, not the strided matrix iterators: this vectorises.
        for (s, &v) in self.as_mut_slice().iter_mut().zip(x.as_slice()) {
            *s += a * v;
        }
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

/// The empty state of a law that has no internal state, for any scalar.
///
/// ```
/// use adaptid_core::{state::NoState, OdeState};
/// let mut s = NoState::<f32>::default();
/// s.axpy(1.0, &NoState::default());
/// assert!(s.all_finite());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoState<T>(core::marker::PhantomData<T>);

impl<T> Default for NoState<T> {
    fn default() -> Self {
        Self(core::marker::PhantomData)
    }
}

impl<T: Scalar> OdeState for NoState<T> {
    type Scalar = T;
    #[inline]
    fn axpy(&mut self, _: T, _: &Self) {}
    #[inline]
    fn all_finite(&self) -> bool {
        true
    }
}

impl<A: OdeState, B: OdeState<Scalar = A::Scalar>> OdeState for (A, B) {
    type Scalar = A::Scalar;
    #[inline]
    fn axpy(&mut self, a: Self::Scalar, x: &Self) {
        self.0.axpy(a, &x.0);
        self.1.axpy(a, &x.1);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.0.all_finite() && self.1.all_finite()
    }
}
