//! The continuous Lyapunov equation AᵀP + PA = −Q (the paper's (3.10)) and the
//! matrix checks the identifier's construction relies on.
//!
//! Everything here works on static `N × N` matrices without allocation, so it is
//! available in a `no_std` build:
//!
//! - the Hurwitz test computes the eigenvalues (balancing, Hessenberg reduction,
//!   Francis double-shift QR), so a rejected A_m reports its true spectral abscissa;
//! - positive definiteness uses the cyclic Jacobi eigenvalues and a Cholesky factor;
//! - the solver is the matrix-sign-function Newton iteration (Roberts 1980) with
//!   determinant scaling, followed by one step of iterative refinement.
//!
//! Why the sign function and not Bartels–Stewart: it needs only N × N inverses
//! (no Schur vectors, no n² × n² Kronecker system, whose size a const generic cannot
//! express on stable Rust), determinant scaling makes the early steps contract
//! fast and the last ones converge quadratically (the count is capped at 100), and
//! the refinement step brings the residual down to rounding level. It runs once, when an identifier is built, never on the hot path.

use nalgebra::SMatrix;

use crate::linalg;
use crate::scalar::{constant, to_f64};
use crate::{Error, Scalar};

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

/// The largest real part among the eigenvalues of a square matrix (its spectral
/// abscissa), computed from all N eigenvalues by the QR algorithm.
///
/// For a non-finite matrix the result is NaN. Should the QR iteration fail to
/// converge (it needs more than 60 iterations for one eigenvalue, which does not
/// happen for matrices met in practice), the result is the largest eigenvalue of
/// the symmetric part (A + Aᵀ)/2, an upper bound on the spectral abscissa: a
/// Hurwitz test on it can only err on the safe side.
///
/// ```
/// use adaptid_core::lyapunov::spectral_abscissa;
/// use nalgebra::Matrix2;
/// // eigenvalues −1 ± 2i
/// let a = Matrix2::<f64>::new(-1.0, 2.0, -2.0, -1.0);
/// assert!((spectral_abscissa(&a) + 1.0).abs() < 1e-12);
/// ```
pub fn spectral_abscissa<T: Scalar, const N: usize>(a: &SMatrix<T, N, N>) -> T {
    if N == 0 {
        // An empty (0 × 0) matrix has no eigenvalues and is vacuously Hurwitz.
        return -T::one();
    }
    if !a.iter().all(|v| v.is_finite()) {
        return constant(f64::NAN);
    }
    match linalg::eigenvalues(a) {
        Some((re, _)) => re.max(),
        None => linalg::symmetric_eigenvalues(a).max(),
    }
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
    let min_eigenvalue = linalg::symmetric_eigenvalues(m).min();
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
/// `P` is symmetric positive definite, and it is returned exactly symmetrised. For
/// a well-conditioned `a` the residual [`lyapunov_residual`] is at rounding level,
/// below `1e-10·‖Q‖` in `f64`.
///
/// # Errors
/// [`Error::NotHurwitz`] for `a`, [`Error::NotSymmetric`] or
/// [`Error::NotPositiveDefinite`] for `q`, [`Error::NonFinite`] for either,
/// [`Error::SingularLyapunov`] if `a` is so close to singular or to the imaginary
/// axis that the iteration cannot reach a finite, converged solution.
///
/// ```
/// use adaptid_core::lyapunov::solve_lyapunov;
/// use nalgebra::Matrix2;
/// // A = −a·I gives P = Q / (2a).
/// let p = solve_lyapunov(&(-20.0 * Matrix2::identity()), &Matrix2::identity()).unwrap();
/// assert!((p - Matrix2::identity() / 40.0).amax() < 1e-15);
/// // and in f32
/// let p = solve_lyapunov(&(-2.0_f32 * Matrix2::identity()), &Matrix2::identity()).unwrap();
/// assert!((p - Matrix2::identity() / 4.0).amax() < 1e-6);
/// ```
pub fn solve_lyapunov<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
) -> Result<SMatrix<T, N, N>, Error> {
    ensure_hurwitz("A_m", a)?;
    ensure_symmetric_positive_definite("Q", q)?;
    let singular = Error::SingularLyapunov { name: "A_m" };
    let p = sign_iteration(a, q).ok_or(singular.clone())?;
    // One step of iterative refinement: solve AᵀΔ + ΔA = −R for the residual
    // R = AᵀP + PA + Q of the first solve. The iteration is backward stable in A
    // but the Q-update accumulates rounding over its steps; the correction removes
    // it to the level at which R itself can be computed.
    let residual = lyapunov_residual(a, &p, q).symmetric_part();
    let p = match sign_iteration(a, &residual) {
        Some(delta) => (p + delta).symmetric_part(),
        None => p,
    };
    ensure_finite("P", &p).map_err(|_| singular)?;
    Ok(p)
}

/// The matrix-sign-function solution of AᵀX + XA = −Q for Hurwitz `a`.
///
/// With A₀ = A, Q₀ = Q and cₖ = |det Aₖ|^(−1/N) (determinant scaling, which makes
/// the early steps contract quickly when the eigenvalues of A are far from 1):
///
/// A_{k+1} = (cₖAₖ + (cₖAₖ)⁻¹)/2,  Q_{k+1} = (cₖQₖ + Aₖ⁻ᵀQₖAₖ⁻¹/cₖ)/2.
///
/// Each step keeps A_kᵀX + XA_k = −Q_k with the same X, Aₖ → sign(A) = −I, so in
/// the limit −2X = −Q_∞, X = Q_∞/2. `None` if an Aₖ is singular or the iteration
/// has not converged after 100 steps.
fn sign_iteration<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
) -> Option<SMatrix<T, N, N>> {
    let half: T = constant(0.5);
    let n: T = constant(N as f64);
    let eps = T::default_epsilon();
    // Quadratic convergence: once a step moves Aₖ by less than √ε (relative), the
    // next moves it by about ε; two unscaled steps after that are at rounding level.
    let switch = eps.sqrt() * n.sqrt();
    let (mut ak, mut qk) = (*a, *q);
    let mut finishing = None;
    for _ in 0..100 {
        let (inv, log_det) = linalg::inverse_and_log_det(&ak)?;
        // Scaling is switched off near convergence, where it would only perturb
        // the quadratic phase (cₖ → 1 there anyway).
        let c = if finishing.is_some() {
            T::one()
        } else {
            (-log_det / n).exp()
        };
        let a_next = (ak * c + inv / c) * half;
        let q_next = ((qk * c + inv.transpose() * qk * inv / c) * half).symmetric_part();
        let step = (a_next - ak).norm();
        let size = a_next.norm();
        ak = a_next;
        qk = q_next;
        if !(step.is_finite() && qk.iter().all(|v| v.is_finite())) {
            return None;
        }
        match finishing {
            Some(0) => return Some(qk * half),
            Some(k) => finishing = Some(k - 1),
            None if step <= switch * size => finishing = Some(1),
            None => {}
        }
    }
    None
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

    #[test]
    fn not_hurwitz_reports_the_true_abscissa() {
        // eigenvalues 0.25 ± 3i: a growing oscillation, off-diagonal dominant
        let a = Matrix2::new(0.25, 3.0, -3.0, 0.25);
        match ensure_hurwitz("A_m", &a) {
            Err(Error::NotHurwitz { max_real_part, .. }) => {
                assert_relative_eq!(max_real_part, 0.25, epsilon = 1e-14)
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(spectral_abscissa(&Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)).is_nan());
        assert_eq!(
            spectral_abscissa(&nalgebra::SMatrix::<f64, 0, 0>::zeros()),
            -1.0
        );
    }

    #[test]
    fn lightly_damped_oscillator_matches_closed_form() {
        // The gyroscope's modes are lightly damped: eigenvalues −c/2 ± i√k close to
        // the imaginary axis, so P ~ 1/c is large and the sign iteration needs many
        // steps. The closed form of `closed_form_two_by_two` holds for any k, c > 0;
        // P is κ ≈ 1/c ill-conditioned, so agreement to 1e-9 relative (κ·ε·10³) is
        // what a backward-stable solver guarantees.
        for c in [1e-2, 1e-4, 1e-6] {
            let k = 1.0;
            let a = Matrix2::new(0.0, 1.0, -k, -c);
            let p = solve_lyapunov(&a, &Matrix2::identity()).unwrap();
            let p12 = 1.0 / (2.0 * k);
            let p22 = (1.0 + 1.0 / k) / (2.0 * c);
            let p11 = c * p12 + k * p22;
            assert_relative_eq!(p, Matrix2::new(p11, p12, p12, p22), max_relative = 1e-9);
        }
    }

    #[test]
    fn nearly_singular_and_non_normal_inputs() {
        // An eigenvalue −1e-8 (nearly singular A): P = diag(1/(2·1e-8), 1/2).
        let a = Matrix2::new(-1e-8, 0.0, 0.0, -1.0);
        let p = solve_lyapunov(&a, &Matrix2::identity()).unwrap();
        assert_relative_eq!(p, Matrix2::new(0.5e8, 0.0, 0.0, 0.5), max_relative = 1e-12);
        // Strongly non-normal: a Jordan-like block with a 1e4 coupling. The exact
        // solution for A = [[−1, b], [0, −1]], Q = I is p11 = 1/2, p12 = b/4,
        // p22 = (1 + b²/2)/2 (three scalar equations solved by hand).
        let b = 1e4;
        let a = Matrix2::new(-1.0, b, 0.0, -1.0);
        let p = solve_lyapunov(&a, &Matrix2::identity()).unwrap();
        let expected = Matrix2::new(0.5, b / 4.0, b / 4.0, (1.0 + b * b / 2.0) / 2.0);
        // κ(P) ≈ b⁴/4 ≈ 1e16 would make any entrywise bound vacuous for p11; the
        // dominant entries are what the identifier uses, to 1e-10 relative.
        assert_relative_eq!(p[(0, 1)], expected[(0, 1)], max_relative = 1e-10);
        assert_relative_eq!(p[(1, 1)], expected[(1, 1)], max_relative = 1e-10);
        // residual relative to the computable level ε·‖A‖·‖P‖ (backward stability)
        let r = lyapunov_residual(&a, &p, &Matrix2::identity()).norm();
        assert!(r <= 1e2 * f64::EPSILON * a.norm() * p.norm(), "{r:e}");
        // Badly scaled Hurwitz A: D U D⁻¹ with U upper triangular (eigenvalues its
        // diagonal −1e3, −1, −1e-2, −1e-3) and D = diag(1, 1e3, 1e-3, 1), so the
        // entries range over twelve orders of magnitude.
        let u = Matrix4::new(
            -1e3, 1.0, 2.0, 1.0, 0.0, -1.0, 1.0, 3.0, 0.0, 0.0, -1e-2, 1.0, 0.0, 0.0, 0.0, -1e-3,
        );
        let d = nalgebra::Vector4::new(1.0, 1e3, 1e-3, 1.0);
        let a = Matrix4::from_fn(|i, j| u[(i, j)] * d[i] / d[j]);
        assert_relative_eq!(spectral_abscissa(&a), -1e-3, max_relative = 1e-10);
        let q = Matrix4::identity();
        let p = solve_lyapunov(&a, &q).unwrap();
        let r = lyapunov_residual(&a, &p, &q).norm();
        assert!(r <= 1e2 * f64::EPSILON * a.norm() * p.norm(), "{r:e}");
        assert!(ensure_symmetric_positive_definite("P", &p).is_ok());
    }

    #[test]
    fn singular_lyapunov_operator_is_an_error() {
        // A Hurwitz A never makes the operator singular, so the only route to
        // `SingularLyapunov` is an A the eigenvalue test accepts but the iteration
        // cannot invert: eigenvalue −1e-300 passes ensure_hurwitz, and P would be
        // 5e299·…, beyond f64 once the correction squares it. Either outcome is
        // typed: a finite SPD P or an error, never a panic or a NaN.
        let a = Matrix2::new(-1e-300, 0.0, 0.0, -1.0);
        match solve_lyapunov(&a, &Matrix2::identity()) {
            Ok(p) => assert!(p.iter().all(|v: &f64| v.is_finite())),
            Err(e) => assert!(matches!(e, Error::SingularLyapunov { name: "A_m" })),
        }
    }

    #[test]
    fn f32_solve() {
        use nalgebra::Matrix3;
        let a = Matrix3::<f32>::new(-3.0, 1.0, 0.0, 0.0, -2.0, 1.0, 0.5, 0.0, -1.0);
        let q = Matrix3::identity();
        let p = solve_lyapunov(&a, &q).unwrap();
        // rounding level of f32 (ε ≈ 1.2e-7) times ‖A‖‖P‖/‖Q‖ ≈ 4, with margin 10
        let r = lyapunov_residual(&a, &p, &q).norm();
        assert!(r <= 10.0 * f32::EPSILON * a.norm() * p.norm(), "{r:e}");
        // and it agrees with the f64 solution to f32 accuracy
        let p64 = solve_lyapunov(&a.cast::<f64>(), &q.cast::<f64>()).unwrap();
        assert_relative_eq!(p.cast::<f64>(), p64, max_relative = 1e-5);
        assert!(ensure_hurwitz("A", &Matrix3::<f32>::identity()).is_err());
    }

    #[cfg(feature = "std")]
    mod random {
        use super::super::*;
        use nalgebra::{DMatrix, DVector, SMatrix};
        use proptest::prelude::*;

        fn matrix<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
            proptest::collection::vec(-1.0..1.0, N * N).prop_map(|v| SMatrix::from_column_slice(&v))
        }

        /// T D T⁻¹ with D = −(LLᵀ/N + cI) + (K − Kᵀ)/√N (Hurwitz with margin c,
        /// since D + Dᵀ ≤ −2cI) and ‖T − I‖_F ≤ 1/2 (κ(T) ≤ 3), scaled by 10^[−3, 3]:
        /// well-conditioned Hurwitz matrices of every magnitude.
        fn hurwitz<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
            (
                matrix::<N>(),
                0.2..2.0f64,
                matrix::<N>(),
                matrix::<N>(),
                -3.0..3.0f64,
            )
                .prop_map(|(l, c, k, e, s)| {
                    let n = N as f64;
                    let d = -(l * l.transpose() / n + SMatrix::identity() * c)
                        + (k - k.transpose()) * (1.5 / n.sqrt());
                    let t = SMatrix::<f64, N, N>::identity() + e * (0.5 / e.norm().max(0.5));
                    t * d * t.try_inverse().unwrap() * 10f64.powf(s)
                })
        }

        fn spd<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
            (matrix::<N>(), 0.05..1.0f64, -3.0..3.0f64).prop_map(|(r, d, s)| {
                (r * r.transpose() / N as f64 + SMatrix::identity() * d).symmetric_part()
                    * 10f64.powf(s)
            })
        }

        /// The n² × n² Kronecker solve the crate used before (heap-based), as an
        /// independent reference.
        fn kronecker<const N: usize>(
            a: &SMatrix<f64, N, N>,
            q: &SMatrix<f64, N, N>,
        ) -> SMatrix<f64, N, N> {
            let mut k = DMatrix::<f64>::zeros(N * N, N * N);
            for j in 0..N {
                for i in 0..N {
                    for l in 0..N {
                        k[(j * N + i, j * N + l)] += a[(l, i)];
                        k[(j * N + i, l * N + i)] += a[(l, j)];
                    }
                }
            }
            let rhs = DVector::from_iterator(N * N, q.iter().map(|&v| -v));
            SMatrix::from_column_slice(k.lu().solve(&rhs).unwrap().as_slice())
        }

        fn check<const N: usize>(
            a: &SMatrix<f64, N, N>,
            q: &SMatrix<f64, N, N>,
        ) -> Result<(), TestCaseError> {
            let p = solve_lyapunov(a, q).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let r = lyapunov_residual(a, &p, q).norm();
            prop_assert!(r <= 1e-10 * q.norm(), "residual {r:e}, ‖Q‖ {:e}", q.norm());
            prop_assert!(p == p.transpose());
            prop_assert!(ensure_symmetric_positive_definite("P", &p).is_ok());
            // Both solvers are backward stable; for these A (κ(T) ≤ 3, margin ≥ 0.2)
            // the solution's condition number is below 1e3, so 1e-10 relative is
            // rounding level with a wide margin.
            let reference = kronecker(a, q);
            prop_assert!((p - reference).norm() <= 1e-10 * reference.norm());
            Ok(())
        }

        macro_rules! sizes {
            ($($name:ident: $n:literal),*) => {
                proptest! {
                    #![proptest_config(ProptestConfig::with_cases(48))]
                    $(
                        #[test]
                        fn $name(a in hurwitz::<$n>(), q in spd::<$n>()) {
                            check(&a, &q)?;
                        }
                    )*
                }
            };
        }
        sizes!(random_2: 2, random_3: 3, random_4: 4, random_5: 5, random_6: 6);

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(48))]
            #[test]
            fn random_f32(a in hurwitz::<4>(), q in spd::<4>()) {
                let (a32, q32) = (a.cast::<f32>(), q.cast::<f32>());
                let p = solve_lyapunov(&a32, &q32).map_err(|e| TestCaseError::fail(e.to_string()))?;
                // f32 rounding level: 1e3·ε_f32 ≈ 1.2e-4 of ‖Q‖ covers κ(P) < 1e3
                let r = lyapunov_residual(&a32, &p, &q32).norm();
                prop_assert!(r <= 1e3 * f32::EPSILON * q32.norm(), "residual {r:e}");
                prop_assert!(ensure_symmetric_positive_definite("P", &p).is_ok());
            }
        }
    }
}
