//! Argument checks shared by every constructor and step function of the
//! workspace: finiteness, strict positivity, the Hurwitz property and symmetric
//! positive definiteness.
//!
//! Each check names the offending argument in the [`Error`] it returns, so a
//! caller only passes the name it wants reported. They work on matrices of any
//! nalgebra dimension, static ones without allocation (the Hurwitz and
//! definiteness tests use the eigenvalue solvers of [`linalg`]), so they are
//! available in a `no_std` build.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, Matrix, OMatrix, RawStorage};

use crate::linalg;
use crate::scalar::{constant, to_f64};
use crate::{Error, Scalar};

/// Checks that every entry is finite.
///
/// ```
/// use adaptid_core::check::ensure_finite;
/// use nalgebra::Vector2;
/// assert!(ensure_finite("x", &Vector2::new(1.0, 2.0)).is_ok());
/// assert!(ensure_finite("x", &Vector2::new(1.0, f64::NAN)).is_err());
/// ```
pub fn ensure_finite<T: Scalar, R: Dim, C: Dim, S: RawStorage<T, R, C>>(
    name: &'static str,
    m: &Matrix<T, R, C, S>,
) -> Result<(), Error> {
    match m.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite { name, index }),
        None => Ok(()),
    }
}

/// [`ensure_finite`] for an owned vector (a sample): one branch-free pass
/// over its slice, the index found only for an error. nalgebra's strided
/// iterator costs more than the test at a few entries.
#[inline(always)]
pub(crate) fn ensure_finite_vector<T: Scalar, D: Dim>(
    name: &'static str,
    v: &nalgebra::OVector<T, D>,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<D>,
{
    if v.as_slice().iter().fold(true, |ok, x| ok & x.is_finite()) {
        Ok(())
    } else {
        ensure_finite(name, v)
    }
}

/// Checks that a matrix is square: a static square type always is, a dynamic
/// one is checked at run time.
///
/// ```
/// use adaptid_core::check::ensure_square;
/// use adaptid_core::Error;
/// use nalgebra::DMatrix;
/// assert!(ensure_square("A_m", &DMatrix::<f64>::zeros(3, 3)).is_ok());
/// assert!(matches!(
///     ensure_square("A_m", &DMatrix::<f64>::zeros(3, 2)),
///     Err(Error::DimensionMismatch { name: "A_m", expected: 3, found: 2 })
/// ));
/// ```
///
/// # Errors
/// [`Error::DimensionMismatch`] with the row count as the expected size and
/// the column count as the one found.
pub fn ensure_square<T: Scalar, R: Dim, C: Dim, S: RawStorage<T, R, C>>(
    name: &'static str,
    m: &Matrix<T, R, C, S>,
) -> Result<(), Error> {
    if m.nrows() == m.ncols() {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            name,
            expected: m.nrows(),
            found: m.ncols(),
        })
    }
}

/// Checks that a matrix is `n × n`.
///
/// ```
/// use adaptid_core::check::ensure_size;
/// use nalgebra::{DMatrix, Matrix2};
/// assert!(ensure_size("Q", &Matrix2::<f64>::identity(), 2).is_ok());
/// assert!(ensure_size("Q", &DMatrix::<f64>::identity(3, 3), 2).is_err());
/// assert!(ensure_size("Q", &DMatrix::<f64>::zeros(2, 3), 2).is_err());
/// ```
///
/// # Errors
/// [`Error::DimensionMismatch`] naming the first of the row and column counts
/// that is not `n`.
pub fn ensure_size<T: Scalar, R: Dim, C: Dim, S: RawStorage<T, R, C>>(
    name: &'static str,
    m: &Matrix<T, R, C, S>,
    n: usize,
) -> Result<(), Error> {
    let found = if m.nrows() != n { m.nrows() } else { m.ncols() };
    if found == n {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            name,
            expected: n,
            found,
        })
    }
}

/// Checks that a vector has `n` entries: a static vector always has its
/// type's, a dynamic one is checked at run time.
///
/// ```
/// use adaptid_core::check::ensure_len;
/// use nalgebra::DVector;
/// assert!(ensure_len("x", &DVector::<f64>::zeros(3), 3).is_ok());
/// assert!(ensure_len("x", &DVector::<f64>::zeros(2), 3).is_err());
/// ```
///
/// # Errors
/// [`Error::DimensionMismatch`] naming `name`, with `n` expected.
pub fn ensure_len<T: Scalar, R: Dim, C: Dim, S: RawStorage<T, R, C>>(
    name: &'static str,
    v: &Matrix<T, R, C, S>,
    n: usize,
) -> Result<(), Error> {
    if v.len() == n {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            name,
            expected: n,
            found: v.len(),
        })
    }
}

/// Checks that a scalar is finite and strictly positive.
///
/// ```
/// use adaptid_core::check::ensure_positive;
/// assert!(ensure_positive("dt", 1e-3).is_ok());
/// assert!(ensure_positive("dt", 0.0).is_err());
/// assert!(ensure_positive("dt", f64::NAN).is_err());
/// ```
pub fn ensure_positive<T: Scalar>(name: &'static str, value: T) -> Result<(), Error> {
    if value.is_finite() && value > T::zero() {
        Ok(())
    } else {
        Err(Error::NotPositive {
            name,
            value: to_f64(value),
        })
    }
}

/// Checks that `a` is square, finite and Hurwitz (every eigenvalue has a
/// negative real part).
///
/// ```
/// use adaptid_core::check::ensure_hurwitz;
/// use nalgebra::Matrix2;
/// assert!(ensure_hurwitz("A_m", &(-20.0 * Matrix2::<f64>::identity())).is_ok());
/// assert!(ensure_hurwitz("A_m", &Matrix2::<f64>::identity()).is_err());
/// ```
pub fn ensure_hurwitz<T: Scalar, D: Dim>(
    name: &'static str,
    a: &OMatrix<T, D, D>,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    ensure_square(name, a)?;
    ensure_finite(name, a)?;
    let abscissa = linalg::spectral_abscissa(a);
    if abscissa < T::zero() {
        Ok(())
    } else {
        Err(Error::NotHurwitz {
            name,
            max_real_part: to_f64(abscissa),
        })
    }
}

/// Checks that `m` is square, finite, symmetric to a relative `1e-10` (of its largest entry, in
/// `f64`; `1e3·ε` in general) and positive definite.
///
/// ```
/// use adaptid_core::check::ensure_symmetric_positive_definite;
/// use nalgebra::Matrix2;
/// assert!(ensure_symmetric_positive_definite("P", &Matrix2::new(2.0, 1.0, 1.0, 2.0)).is_ok());
/// // symmetric but indefinite: eigenvalues 3 and −1
/// assert!(ensure_symmetric_positive_definite("P", &Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_err());
/// ```
pub fn ensure_symmetric_positive_definite<T: Scalar, D: Dim>(
    name: &'static str,
    m: &OMatrix<T, D, D>,
) -> Result<(), Error>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    ensure_square(name, m)?;
    ensure_finite(name, m)?;
    let scale = m.amax();
    let tolerance = symmetry_tolerance::<T>() * scale;
    let mut worst = (T::zero(), 0, 0);
    let n = m.nrows();
    for i in 0..n {
        for j in (i + 1)..n {
            let d = (m[(i, j)] - m[(j, i)]).abs();
            if d > worst.0 {
                worst = (d, i, j);
            }
        }
    }
    if worst.0 > tolerance {
        return Err(Error::NotSymmetric {
            name,
            asymmetry: to_f64(worst.0),
            row: worst.1,
            col: worst.2,
        });
    }
    let min_eigenvalue = linalg::symmetric_eigenvalues(m).min();
    if min_eigenvalue > T::zero() && m.clone().cholesky().is_some() {
        Ok(())
    } else {
        Err(Error::NotPositiveDefinite {
            name,
            min_eigenvalue: to_f64(min_eigenvalue),
        })
    }
}

fn symmetry_tolerance<T: Scalar>() -> T {
    // 1e-10 for f64, about 1e-4 for f32: well above rounding in a computed P, far below
    // any asymmetry a user would type by mistake.
    let eps = T::default_epsilon();
    let f64_eps: T = constant(f64::EPSILON);
    if eps > f64_eps {
        eps * constant(1e3)
    } else {
        constant(1e-10)
    }
}
