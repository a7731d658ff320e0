//! The sizes the framework is written over: nalgebra dimensions `D: Dim`,
//! static ([`Const<N>`](nalgebra::Const), on the stack and without allocation,
//! for embedded code and the benches) or dynamic ([`Dyn`](nalgebra::Dyn), on
//! the heap, for sizes read from a file). The maths is written once over `Dim`
//! (docs/architecture.md, "The sizes").
//!
//! Generic code names one bound, `DefaultAllocator: Shapes<N, M, P>`, for every
//! buffer an identifier of N states, M inputs and P parameters holds; it is
//! implied, never written, for static sizes.
//!
//! ```
//! use adaptid_core::dims::Shapes;
//! use nalgebra::{DefaultAllocator, Dim, Dyn, OMatrix, OVector, U1, Const};
//! // Written once: Φᵀv for a dense regressor of any size.
//! fn transpose_times<N: Dim, M: Dim, P: Dim>(phi: &OMatrix<f64, N, P>, v: &OVector<f64, N>) -> OVector<f64, P>
//! where
//!     DefaultAllocator: Shapes<N, M, P>,
//! {
//!     phi.tr_mul(v)
//! }
//! let phi = nalgebra::Matrix2x3::new(1.0, 0.0, 2.0, 0.0, 1.0, 0.0);
//! let v = nalgebra::Vector2::new(1.0, 1.0);
//! let fixed = transpose_times::<_, Const<1>, _>(&phi, &v);
//! let dynamic = transpose_times::<_, Dyn, _>(&nalgebra::DMatrix::from_column_slice(2, 3, phi.as_slice()), &nalgebra::DVector::from_column_slice(v.as_slice()));
//! assert_eq!(fixed.as_slice(), dynamic.as_slice());
//! ```

use nalgebra::allocator::Allocator;
use nalgebra::{Dim, U3};

use crate::Error;

/// Every buffer shape an identifier of `N` states, `M` inputs and `P`
/// parameters holds: vectors of each size, the matrices between them, and
/// the N × 3 block [x̂, Φθ̂, Σ Pε] of the held online update.
/// Implemented for every allocator that has them, which nalgebra's
/// `DefaultAllocator` does for any mix of static and dynamic sizes; a single
/// `where DefaultAllocator: Shapes<N, M, P>` brings them all into scope.
///
/// ```
/// use adaptid_core::dims::Shapes;
/// use nalgebra::{Const, DefaultAllocator, Dyn};
/// fn holds<N: nalgebra::Dim, M: nalgebra::Dim, P: nalgebra::Dim>() where DefaultAllocator: Shapes<N, M, P> {}
/// holds::<Const<4>, Const<1>, Const<16>>();
/// holds::<Dyn, Dyn, Dyn>();
/// ```
pub trait Shapes<N: Dim, M: Dim, P: Dim>:
    Allocator<N>
    + Allocator<M>
    + Allocator<P>
    + Allocator<N, N>
    + Allocator<N, M>
    + Allocator<M, N>
    + Allocator<M, M>
    + Allocator<N, P>
    + Allocator<P, N>
    + Allocator<P, P>
    + Allocator<N, U3>
{
}

impl<A, N: Dim, M: Dim, P: Dim> Shapes<N, M, P> for A where
    A: Allocator<N>
        + Allocator<M>
        + Allocator<P>
        + Allocator<N, N>
        + Allocator<N, M>
        + Allocator<M, N>
        + Allocator<M, M>
        + Allocator<N, P>
        + Allocator<P, N>
        + Allocator<P, P>
        + Allocator<N, U3>
{
}

/// The buffers of a quantity of one dimension `D`: its vectors and its
/// square matrices (the adaptation gain Γ, a projection's bounds).
///
/// ```
/// use adaptid_core::dims::Square;
/// use nalgebra::{Const, DefaultAllocator, Dyn};
/// fn holds<P: nalgebra::Dim>() where DefaultAllocator: Square<P> {}
/// holds::<Const<7>>();
/// holds::<Dyn>();
/// ```
pub trait Square<D: Dim>: Allocator<D> + Allocator<D, D> {}

impl<A, D: Dim> Square<D> for A where A: Allocator<D> + Allocator<D, D> {}

/// The dimension `D` of `value` entries: a dynamic `D` takes the value, a
/// static one must equal it.
///
/// ```
/// use adaptid_core::dims::dimension;
/// use nalgebra::{Const, Dim, Dyn};
/// assert_eq!(dimension::<Dyn>("θ", 6)?.value(), 6);
/// assert_eq!(dimension::<Const<6>>("θ", 6)?.value(), 6);
/// assert!(dimension::<Const<5>>("θ", 6).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// [`Error::DimensionMismatch`] naming `name` when a static `D` is not `value`.
pub fn dimension<D: Dim>(name: &'static str, value: usize) -> Result<D, Error> {
    match D::try_to_usize() {
        Some(fixed) if fixed != value => Err(Error::DimensionMismatch {
            name,
            expected: value,
            found: fixed,
        }),
        _ => Ok(D::from_usize(value)),
    }
}
