//! The vector-space operations an explicit integrator needs from a state.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

use crate::Scalar;

/// A state that explicit one-step methods can advance: a finite-dimensional
/// vector space with `y ← y + a·x`.
///
/// Implemented for every owned nalgebra matrix or vector, static or dynamic
/// (a `DVector` for runs whose size is known only at run time: the same
/// operations), for [`NoState`] (a law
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
    ///
    /// ```
    /// use adaptid_core::OdeState;
    /// use nalgebra::Vector3;
    /// let mut y = Vector3::new(1.0, 1.0, 1.0);
    /// OdeState::axpy(&mut y, -0.5, &Vector3::new(2.0, 0.0, 4.0));
    /// assert_eq!(y, Vector3::new(0.0, 1.0, -1.0));
    /// ```
    fn axpy(&mut self, a: Self::Scalar, x: &Self);
    /// Whether every component is finite (neither NaN nor infinite).
    ///
    /// ```
    /// use adaptid_core::OdeState;
    /// use nalgebra::Vector2;
    /// assert!(!(Vector2::new(1.0, 0.0), Vector2::new(f64::NAN, 0.0)).all_finite());
    /// ```
    fn all_finite(&self) -> bool;

    /// `self ← x`, part by part.
    ///
    /// The default is `clone_from`. The composite states of this crate copy
    /// each part separately: one move of a whole 192-byte state compiles to a
    /// `memcpy` call, while parts of at most 128 bytes are copied inline.
    ///
    /// ```
    /// use adaptid_core::OdeState;
    /// use nalgebra::Vector2;
    /// let mut y = (Vector2::new(1.0, 2.0), Vector2::new(3.0, 4.0));
    /// y.assign(&(Vector2::new(0.0, 0.0), Vector2::new(5.0, 6.0)));
    /// assert_eq!(y, (Vector2::new(0.0, 0.0), Vector2::new(5.0, 6.0)));
    /// ```
    #[inline]
    fn assign(&mut self, x: &Self) {
        self.clone_from(x);
    }

    /// `self ← y + a·x`: [`assign`](Self::assign) then
    /// [`axpy`](Self::axpy) (the default), in one pass over the components
    /// where a state overrides it (the matrices and the identifier's state;
    /// the others keep the default, the same numbers). The in-place steps
    /// form their stage states with it.
    ///
    /// ```
    /// use adaptid_core::OdeState;
    /// use nalgebra::Vector2;
    /// let mut s = Vector2::zeros();
    /// s.assign_sum(&Vector2::new(1.0, 2.0), 0.5, &Vector2::new(2.0, -2.0));
    /// assert_eq!(s, Vector2::new(2.0, 1.0));
    /// ```
    #[inline]
    fn assign_sum(&mut self, y: &Self, a: Self::Scalar, x: &Self) {
        self.assign(y);
        self.axpy(a, x);
    }

    /// `a·self` as a new state, built from [`axpy`](Self::axpy) alone
    /// (`self + (a − 1)·self`), so implementors need not write it.
    ///
    /// ```
    /// use adaptid_core::OdeState;
    /// use nalgebra::Vector2;
    /// assert_eq!(Vector2::new(1.0, -2.0).scaled(3.0), Vector2::new(3.0, -6.0));
    /// ```
    #[inline]
    fn scaled(&self, a: Self::Scalar) -> Self {
        let mut out = self.clone();
        out.axpy(a - <Self::Scalar as num_traits::One>::one(), self);
        out
    }

    /// Adds Σᵢ (selfᵢ / scᵢ)² over this state's components to `sum`, with the
    /// error-control scale scᵢ = atol + rtol·max(|y0ᵢ|, |y1ᵢ|) (Hairer, Nørsett
    /// and Wanner, *Solving ODEs I*, §II.4). Adaptive methods measure their
    /// local error estimate `self` with it.
    ///
    /// The default measures nothing, which leaves a state that does not
    /// override it out of the error control: every state of this crate
    /// overrides it, and a custom law state should too.
    ///
    /// ```
    /// use adaptid_core::{state::{ErrorSum, Tolerance}, OdeState};
    /// use nalgebra::Vector2;
    /// let tol = Tolerance { rtol: 0.0, atol: 0.5 };
    /// let mut sum = ErrorSum::default();
    /// let y = Vector2::new(1.0, 1.0);
    /// Vector2::new(1.0, 0.0).accumulate_error(&y, &y, &tol, &mut sum);
    /// assert_eq!((sum.sum_sq, sum.components), (4.0, 2));
    /// assert_eq!(sum.rms(), 2.0_f64.sqrt());
    /// ```
    #[inline]
    fn accumulate_error(
        &self,
        y0: &Self,
        y1: &Self,
        tol: &Tolerance<Self::Scalar>,
        sum: &mut ErrorSum<Self::Scalar>,
    ) {
        let _ = (y0, y1, tol, sum);
    }

    /// How many scalar components the state shows one by one, for methods
    /// that form a Jacobian (the implicit [`Rodas4`](crate::Rodas4)); `None`
    /// (the default) for a state that does not, which such a method refuses.
    /// Every state of this crate that [`Simulation`](crate::Simulation) or a
    /// law integrates shows its components; a custom law state should
    /// override this and the two methods below together.
    ///
    /// ```
    /// use adaptid_core::{state::NoState, OdeState};
    /// use nalgebra::{Matrix2, Vector3};
    /// let y = (Vector3::new(1.0, 2.0, 3.0), (Matrix2::<f64>::zeros(), NoState::default()));
    /// assert_eq!(y.component_count(), Some(7));
    /// ```
    #[inline]
    fn component_count(&self) -> Option<usize> {
        None
    }

    /// The first size in which this state differs from `like`, as
    /// (`like`'s, this one's): a part's rows, then its columns, in component
    /// order; `None` when the two have one shape. States of run-time size
    /// can differ where static ones cannot: a state put in from outside
    /// ([`SeriesParallel::set_state`](crate::SeriesParallel::set_state)) is
    /// checked with it, because a part of another shape would panic in the
    /// next step even with the same number of components (an 8 × 2 Γ for a
    /// 4 × 4 one). The default compares the
    /// [`component_count`](Self::component_count)s.
    ///
    /// ```
    /// use adaptid_core::OdeState;
    /// use nalgebra::{DMatrix, DVector};
    /// let like = (DVector::<f64>::zeros(2), DMatrix::<f64>::zeros(4, 4));
    /// let wide = (DVector::<f64>::zeros(2), DMatrix::<f64>::zeros(8, 2));
    /// assert_eq!(wide.size_mismatch(&like), Some((4, 8)));
    /// assert_eq!(like.clone().size_mismatch(&like), None);
    /// ```
    #[inline]
    fn size_mismatch(&self, like: &Self) -> Option<(usize, usize)> {
        match (like.component_count(), self.component_count()) {
            (Some(expected), Some(found)) if expected != found => Some((expected, found)),
            _ => None,
        }
    }

    /// Writes the [`component_count`](Self::component_count) components into
    /// `out[..count]`, in a fixed order (column-major for a matrix, the first
    /// part of a pair before the second).
    ///
    /// ```
    /// use adaptid_core::OdeState;
    /// use nalgebra::{Vector1, Vector2};
    /// let mut out = [0.0; 3];
    /// (Vector2::new(1.0, 2.0), Vector1::new(3.0)).write_components(&mut out);
    /// assert_eq!(out, [1.0, 2.0, 3.0]);
    /// ```
    #[inline]
    fn write_components(&self, out: &mut [Self::Scalar]) {
        let _ = out;
    }

    /// Sets the components from `src[..count]`, in the order of
    /// [`write_components`](Self::write_components).
    ///
    /// ```
    /// use adaptid_core::OdeState;
    /// use nalgebra::{Vector1, Vector2};
    /// let mut y = (Vector2::new(0.0, 0.0), Vector1::new(0.0));
    /// y.read_components(&[1.0, 2.0, 3.0]);
    /// assert_eq!(y, (Vector2::new(1.0, 2.0), Vector1::new(3.0)));
    /// ```
    #[inline]
    fn read_components(&mut self, src: &[Self::Scalar]) {
        let _ = src;
    }
}

/// Relative and absolute tolerances of an adaptive method's error control.
///
/// ```
/// use adaptid_core::state::Tolerance;
/// let tol = Tolerance { rtol: 1e-6, atol: 1e-9 };
/// assert_eq!(tol.scale(2.0, -3.0), 1e-9 + 3e-6);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance<T> {
    /// Relative tolerance.
    pub rtol: T,
    /// Absolute tolerance.
    pub atol: T,
}

impl<T: Scalar> Tolerance<T> {
    /// The scale atol + rtol·max(|a|, |b|) of one component.
    ///
    /// ```
    /// use adaptid_core::state::Tolerance;
    /// // atol + rtol·max(|a|, |b|)
    /// assert_eq!(Tolerance { rtol: 0.5, atol: 1.0 }.scale(-4.0, 2.0), 3.0);
    /// ```
    #[inline]
    pub fn scale(&self, a: T, b: T) -> T {
        self.atol + self.rtol * a.abs().max(b.abs())
    }
}

/// A running sum of squared scaled components, for the RMS norm of
/// [`OdeState::accumulate_error`].
///
/// ```
/// use adaptid_core::state::ErrorSum;
/// assert_eq!(ErrorSum::<f64>::default().rms(), 0.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSum<T> {
    /// Σᵢ (eᵢ/scᵢ)².
    pub sum_sq: T,
    /// How many components were added.
    pub components: usize,
}

impl<T: Scalar> Default for ErrorSum<T> {
    fn default() -> Self {
        Self {
            sum_sq: T::zero(),
            components: 0,
        }
    }
}

impl<T: Scalar> ErrorSum<T> {
    /// √(Σ/n), or 0 when nothing was added.
    ///
    /// ```
    /// use adaptid_core::state::ErrorSum;
    /// assert_eq!(ErrorSum { sum_sq: 8.0, components: 2 }.rms(), 2.0);
    /// ```
    #[inline]
    pub fn rms(&self) -> T {
        if self.components == 0 {
            T::zero()
        } else {
            (self.sum_sq / crate::scalar::constant(self.components as f64)).sqrt()
        }
    }
}

/// Any owned matrix or vector, of static size (on the stack) or of a size
/// known only at run time (a `DVector` of a model read from a file): the same
/// operations on its contiguous entries.
///
/// ```
/// use adaptid_core::{Integrator, OdeState, Rk4};
/// use nalgebra::{DVector, Vector3};
/// // ẏ = −y over one step of 0.1: RK4's fourth-order Taylor polynomial of e^{−0.1}.
/// let y = Rk4.step(&mut |_t, y: &DVector<f64>| -y, 0.0, &DVector::from_element(3, 1.0), 0.1);
/// assert!((y[2] - (1.0 - 0.1 + 0.005 - 0.1f64.powi(3) / 6.0 + 0.1f64.powi(4) / 24.0)).abs() < 1e-15);
/// assert!(y.all_finite());
/// // the static vector takes the same steps to the bit
/// let z = Rk4.step(&mut |_t, y: &Vector3<f64>| -y, 0.0, &Vector3::from_element(1.0), 0.1);
/// assert_eq!(z.as_slice(), y.as_slice());
/// ```
impl<T: Scalar, R: Dim, C: Dim> OdeState for OMatrix<T, R, C>
where
    DefaultAllocator: Allocator<R, C>,
{
    type Scalar = T;
    #[inline]
    fn axpy(&mut self, a: T, x: &Self) {
        // Contiguous slices, not the strided matrix iterators: this vectorises.
        for (s, &v) in self.as_mut_slice().iter_mut().zip(x.as_slice()) {
            *s += a * v;
        }
    }
    #[inline]
    fn assign(&mut self, x: &Self) {
        // Into the buffer it has: at run-time sizes `clone_from` (nalgebra's
        // derived `Clone`) allocates anew.
        if self.shape() == x.shape() {
            self.as_mut_slice().copy_from_slice(x.as_slice());
        } else {
            self.clone_from(x);
        }
    }
    #[inline]
    fn assign_sum(&mut self, y: &Self, a: T, x: &Self) {
        if self.shape() != y.shape() {
            self.clone_from(y);
        }
        // y + a·x, the sum `assign` and `axpy` form, in one pass.
        for (s, (&yi, &xi)) in self
            .as_mut_slice()
            .iter_mut()
            .zip(y.as_slice().iter().zip(x.as_slice()))
        {
            *s = yi + a * xi;
        }
    }
    #[inline]
    fn all_finite(&self) -> bool {
        // A branch-free pass that the compiler vectorises; `all` would stop
        // early, but the check runs once per step on a state that is almost
        // always finite.
        self.as_slice()
            .iter()
            .fold(true, |ok, v| ok & v.is_finite())
    }
    #[inline]
    fn accumulate_error(&self, y0: &Self, y1: &Self, tol: &Tolerance<T>, sum: &mut ErrorSum<T>) {
        for ((&e, &a), &b) in self.iter().zip(y0.iter()).zip(y1.iter()) {
            let r = e / tol.scale(a, b);
            sum.sum_sq += r * r;
        }
        sum.components += self.len();
    }
    #[inline]
    fn component_count(&self) -> Option<usize> {
        Some(self.len())
    }
    #[inline]
    fn size_mismatch(&self, like: &Self) -> Option<(usize, usize)> {
        if self.nrows() != like.nrows() {
            Some((like.nrows(), self.nrows()))
        } else if self.ncols() != like.ncols() {
            Some((like.ncols(), self.ncols()))
        } else {
            None
        }
    }
    #[inline]
    fn write_components(&self, out: &mut [T]) {
        out[..self.len()].copy_from_slice(self.as_slice());
    }
    #[inline]
    fn read_components(&mut self, src: &[T]) {
        let n = self.len();
        self.as_mut_slice().copy_from_slice(&src[..n]);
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
    #[inline]
    fn component_count(&self) -> Option<usize> {
        Some(0)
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
    fn assign(&mut self, x: &Self) {
        self.0.assign(&x.0);
        self.1.assign(&x.1);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.0.all_finite() && self.1.all_finite()
    }
    #[inline]
    fn accumulate_error(
        &self,
        y0: &Self,
        y1: &Self,
        tol: &Tolerance<Self::Scalar>,
        sum: &mut ErrorSum<Self::Scalar>,
    ) {
        self.0.accumulate_error(&y0.0, &y1.0, tol, sum);
        self.1.accumulate_error(&y0.1, &y1.1, tol, sum);
    }
    #[inline]
    fn component_count(&self) -> Option<usize> {
        Some(self.0.component_count()? + self.1.component_count()?)
    }
    #[inline]
    fn size_mismatch(&self, like: &Self) -> Option<(usize, usize)> {
        self.0
            .size_mismatch(&like.0)
            .or_else(|| self.1.size_mismatch(&like.1))
    }
    #[inline]
    fn write_components(&self, out: &mut [Self::Scalar]) {
        let split = self.0.component_count().unwrap_or(0);
        self.0.write_components(&mut out[..split]);
        self.1.write_components(&mut out[split..]);
    }
    #[inline]
    fn read_components(&mut self, src: &[Self::Scalar]) {
        let split = self.0.component_count().unwrap_or(0);
        self.0.read_components(&src[..split]);
        self.1.read_components(&src[split..]);
    }
}
