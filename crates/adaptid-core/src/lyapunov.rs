//! The continuous Lyapunov equation AᵀP + PA = −Q (the paper's (3.10)) and the
//! matrix checks the identifier's construction relies on.
//!
//! The solver is a Kronecker (vectorised) solve: `(I ⊗ Aᵀ + Aᵀ ⊗ I) vec P = −vec Q`,
//! an n² × n² LU solve with partial pivoting. For the plant sizes the framework
//! targets (n ≤ 10 or so) this is exact to rounding and simpler than Bartels–Stewart.
//! It runs once, when an identifier is built, never on the hot path.

use nalgebra::{DMatrix, DVector, SMatrix};

use crate::scalar::to_f64;
use crate::{Error, Scalar};

fn to_dynamic<T: Scalar, const R: usize, const C: usize>(m: &SMatrix<T, R, C>) -> DMatrix<T> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}

/// Checks that every entry is finite.
///
/// ```
/// use adaptid_core::lyapunov::ensure_finite;
/// use nalgebra::Vector2;
/// assert!(ensure_finite("x", &Vector2::new(1.0, 2.0)).is_ok());
/// assert!(ensure_finite("x", &Vector2::new(1.0, f64::NAN)).is_err());
/// ```
pub fn ensure_finite<T: Scalar, const R: usize, const C: usize>(
    name: &'static str,
    m: &SMatrix<T, R, C>,
) -> Result<(), Error> {
    match m.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite { name, index }),
        None => Ok(()),
    }
}

/// Checks that a scalar is finite and strictly positive.
///
/// ```
/// use adaptid_core::lyapunov::ensure_positive;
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

/// The largest real part among the eigenvalues of a square matrix.
///
/// ```
/// use adaptid_core::lyapunov::spectral_abscissa;
/// use nalgebra::Matrix2;
/// // eigenvalues −1 ± 2i
/// let a = Matrix2::<f64>::new(-1.0, 2.0, -2.0, -1.0);
/// assert!((spectral_abscissa(&a) + 1.0).abs() < 1e-12);
/// ```
pub fn spectral_abscissa<T: Scalar, const N: usize>(a: &SMatrix<T, N, N>) -> T {
    to_dynamic(a)
        .complex_eigenvalues()
        .iter()
        .map(|z| z.re)
        .reduce(T::max)
        // An empty (0 × 0) matrix has no eigenvalues and is vacuously Hurwitz.
        .unwrap_or(-T::one())
}

/// Checks that `a` is finite and Hurwitz (every eigenvalue has a negative real part).
///
/// ```
/// use adaptid_core::lyapunov::ensure_hurwitz;
/// use nalgebra::Matrix2;
/// assert!(ensure_hurwitz("A_m", &(-20.0 * Matrix2::<f64>::identity())).is_ok());
/// assert!(ensure_hurwitz("A_m", &Matrix2::<f64>::identity()).is_err());
/// ```
pub fn ensure_hurwitz<T: Scalar, const N: usize>(
    name: &'static str,
    a: &SMatrix<T, N, N>,
) -> Result<(), Error> {
    ensure_finite(name, a)?;
    let abscissa = spectral_abscissa(a);
    if abscissa < T::zero() {
        Ok(())
    } else {
        Err(Error::NotHurwitz {
            name,
            max_real_part: to_f64(abscissa),
        })
    }
}

/// Checks that `m` is finite, symmetric to a relative `1e-10` (of its largest entry, in
/// `f64`; `1e3·ε` in general) and positive definite.
///
/// ```
/// use adaptid_core::lyapunov::ensure_symmetric_positive_definite;
/// use nalgebra::Matrix2;
/// assert!(ensure_symmetric_positive_definite("P", &Matrix2::new(2.0, 1.0, 1.0, 2.0)).is_ok());
/// // symmetric but indefinite: eigenvalues 3 and −1
/// assert!(ensure_symmetric_positive_definite("P", &Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_err());
/// ```
pub fn ensure_symmetric_positive_definite<T: Scalar, const N: usize>(
    name: &'static str,
    m: &SMatrix<T, N, N>,
) -> Result<(), Error> {
    ensure_finite(name, m)?;
    let scale = m.amax();
    let tolerance = symmetry_tolerance::<T>() * scale;
    let mut worst = (T::zero(), 0, 0);
    for i in 0..N {
        for j in (i + 1)..N {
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
    let min_eigenvalue = to_dynamic(&m.symmetric_part())
        .symmetric_eigenvalues()
        .min();
    if min_eigenvalue > T::zero() && m.cholesky().is_some() {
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
    let f64_eps: T = crate::scalar::constant(f64::EPSILON);
    if eps > f64_eps {
        eps * crate::scalar::constant(1e3)
    } else {
        crate::scalar::constant(1e-10)
    }
}

/// Solves the continuous Lyapunov equation `AᵀP + PA = −Q` (the paper's (3.10)).
///
/// `a` must be Hurwitz and `q` symmetric positive definite; then the unique solution
/// `P` is symmetric positive definite, and it is returned exactly symmetrised.
///
/// # Errors
/// [`Error::NotHurwitz`] for `a`, [`Error::NotSymmetric`] or
/// [`Error::NotPositiveDefinite`] for `q`, [`Error::NonFinite`] for either,
/// [`Error::SingularLyapunov`] if the linear system cannot be solved.
///
/// ```
/// use adaptid_core::lyapunov::solve_lyapunov;
/// use nalgebra::Matrix2;
/// // A = −a·I gives P = Q / (2a).
/// let p = solve_lyapunov(&(-20.0 * Matrix2::identity()), &Matrix2::identity()).unwrap();
/// assert!((p - Matrix2::identity() / 40.0).amax() < 1e-15);
/// ```
pub fn solve_lyapunov<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
) -> Result<SMatrix<T, N, N>, Error> {
    ensure_hurwitz("A_m", a)?;
    ensure_symmetric_positive_definite("Q", q)?;
    // Column-major vec: vec(AᵀP) = (I ⊗ Aᵀ) vec P and vec(PA) = (Aᵀ ⊗ I) vec P.
    let n2 = N * N;
    let mut k = DMatrix::<T>::zeros(n2, n2);
    for j in 0..N {
        for i in 0..N {
            let row = j * N + i; // entry P[i][j] of the equation
            for l in 0..N {
                // (AᵀP)[i][j] = Σ_l A[l][i] P[l][j]
                k[(row, j * N + l)] += a[(l, i)];
                // (PA)[i][j] = Σ_l P[i][l] A[l][j]
                k[(row, l * N + i)] += a[(l, j)];
            }
        }
    }
    let rhs = DVector::from_iterator(n2, q.iter().map(|&v| -v));
    let solution = k
        .lu()
        .solve(&rhs)
        .ok_or(Error::SingularLyapunov { name: "A_m" })?;
    let p = SMatrix::<T, N, N>::from_column_slice(solution.as_slice());
    let p = p.symmetric_part();
    ensure_finite("P", &p).map_err(|_| Error::SingularLyapunov { name: "A_m" })?;
    Ok(p)
}

/// The residual `AᵀP + PA + Q` of a candidate solution.
///
/// ```
/// use adaptid_core::lyapunov::{lyapunov_residual, solve_lyapunov};
/// use nalgebra::Matrix3;
/// let a = Matrix3::new(-3.0, 1.0, 0.0, 0.0, -2.0, 1.0, 0.5, 0.0, -1.0);
/// let q = Matrix3::identity();
/// let p = solve_lyapunov(&a, &q).unwrap();
/// assert!(lyapunov_residual(&a, &p, &q).amax() < 1e-12);
/// ```
pub fn lyapunov_residual<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
    p: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
) -> SMatrix<T, N, N> {
    a.transpose() * p + p * a + q
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2, Matrix4};

    #[test]
    fn closed_form_two_by_two() {
        // A = [[0, 1], [−k, −c]] (a damped oscillator), Q = I. Solving the three scalar
        // equations by hand gives
        // p12 = 1/(2k), p22 = (1 + 1/k)/(2c), p11 = c·p12 + k·p22.
        let (k, c) = (4.0, 0.5);
        let a = Matrix2::new(0.0, 1.0, -k, -c);
        let p = solve_lyapunov(&a, &Matrix2::identity()).unwrap();
        let p12 = 1.0 / (2.0 * k);
        let p22 = (1.0 + 1.0 / k) / (2.0 * c);
        let p11 = c * p12 + k * p22;
        assert_relative_eq!(p, Matrix2::new(p11, p12, p12, p22), max_relative = 1e-13);
    }

    #[test]
    fn diagonal_closed_form() {
        // For diagonal A and Q: P_ii = Q_ii / (−2 a_i).
        let a = Matrix4::from_diagonal(&nalgebra::Vector4::new(-1.0, -2.0, -5.0, -20.0));
        let q = Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, 3.0, 10.0, 40.0));
        let p = solve_lyapunov(&a, &q).unwrap();
        let expected = Matrix4::from_diagonal(&nalgebra::Vector4::new(0.5, 0.75, 1.0, 1.0));
        assert_relative_eq!(p, expected, epsilon = 1e-15);
    }

    #[test]
    fn rejects_bad_inputs_with_typed_errors() {
        let q = Matrix2::identity();
        // marginally stable: eigenvalues ±i
        let centre = Matrix2::new(0.0, 1.0, -1.0, 0.0);
        assert!(matches!(
            solve_lyapunov(&centre, &q),
            Err(Error::NotHurwitz { name: "A_m", .. })
        ));
        let a = -Matrix2::identity();
        assert!(matches!(
            solve_lyapunov(&a, &Matrix2::new(1.0, 0.5, 0.0, 1.0)),
            Err(Error::NotSymmetric {
                name: "Q",
                row: 0,
                col: 1,
                ..
            })
        ));
        assert!(matches!(
            solve_lyapunov(&a, &Matrix2::new(1.0, 0.0, 0.0, -1.0)),
            Err(Error::NotPositiveDefinite { name: "Q", .. })
        ));
        assert!(matches!(
            solve_lyapunov(&Matrix2::new(f64::NAN, 0.0, 0.0, -1.0), &q),
            Err(Error::NonFinite {
                name: "A_m",
                index: 0
            })
        ));
    }
}
