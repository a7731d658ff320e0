//! The continuous Lyapunov equation AᵀP + PA = −Q (the paper's (3.10)) and the
//! matrix checks the identifier's construction relies on.
//!
//! Everything here works on square matrices of any nalgebra dimension `D: Dim`,
//! static ones (`Const<N>`) without allocation, so it is available in a `no_std`
//! build:
//!
//! - the Hurwitz test computes the eigenvalues (balancing, Householder Hessenberg
//!   reduction, Francis double-shift QR), so a rejected A_m reports its true
//!   spectral abscissa;
//! - positive definiteness uses the cyclic Jacobi eigenvalues and a Cholesky factor;
//! - the solver is Bartels–Stewart on the real Schur form, with one step of
//!   iterative refinement, and it checks what it returns.
//!
//! **The solve.** The orthogonal Schur form A = U·T·Uᵀ (T quasi-triangular, with
//! 1 × 1 and standardised 2 × 2 diagonal blocks) turns the equation into
//! Tᵀ·Y + Y·T = −UᵀQU, which block back-substitution solves one 1 × 1, 2 × 2 or
//! 4 × 4 system at a time (no n² × n² Kronecker system, whose size a const generic
//! cannot express on stable Rust, and whose n⁶ cost would dominate at n = 32); then P = U·Y·Uᵀ, symmetrised. The refinement
//! step evaluates the residual R = AᵀP + PA + Q in doubled precision (exact
//! products and sums, then one rounding) and solves AᵀΔ + ΔA = −R on the same Schur
//! form. A residual in working precision would be rounding noise of size
//! ε·‖A‖‖P‖ and could not correct anything; the doubled-precision one removes the
//! solver's error down to about κε·(that error) + ε, which the tests show: over
//! strongly non-normal and nearly marginal A the refined error is within 0.2·κε
//! and at ε for κ up to 10⁸, the unrefined one up to 1.5·κε.
//!
//! **The checks.** One more correction Δ′ from the refined P's residual estimates
//! its error, and the residuals of Δ′ and of H (the solution for Q = I, whose norm
//! is that of the inverse Lyapunov operator) turn the estimate into a bound on
//! ‖P − P⋆‖₂/‖P‖₂ ([`LyapunovSolution::error_bound`]). [`solve_lyapunov`] returns P
//! only if that bound is at most √ε and P is positive definite; otherwise it
//! returns [`Error::IllConditionedLyapunov`] with the condition estimate, the
//! residual and the bound. Such a P is also a certificate that A is Hurwitz, so an
//! A whose eigenvalues cannot be placed on one side of the imaginary axis by the
//! QR algorithm (strongly non-normal A, where rounding moves eigenvalues far) is
//! not refused as `NotHurwitz` with a wrong eigenvalue: it is either certified by
//! its P or refused as ill-conditioned.
//!
//! **Why not the matrix-sign iteration** this module used before: it needs only
//! inverses, but its error grows with the non-normality of A beyond what the
//! condition of the equation explains (relative errors of 10⁻⁵ at κ ≈ 10¹¹, an
//! indefinite "solution" from κ ≈ 10¹²), and a cross-check by it would add nothing
//! the residual-based bound does not already give. It was removed.
//!
//! Everything runs once, when an identifier is built, never on the hot path.

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, Dim, Matrix, OMatrix, RawStorage, SMatrix};

use crate::check;
use crate::linalg;
use crate::scalar::{constant, to_f64};
use crate::{Error, Scalar};

/// Checks that every entry is finite.
#[deprecated(since = "0.2.0", note = "moved to adaptid_core::check")]
pub fn ensure_finite<T: Scalar, R: Dim, C: Dim, S: RawStorage<T, R, C>>(
    name: &'static str,
    m: &Matrix<T, R, C, S>,
) -> Result<(), Error> {
    check::ensure_finite(name, m)
}

/// Checks that a scalar is finite and strictly positive.
#[deprecated(since = "0.2.0", note = "moved to adaptid_core::check")]
pub fn ensure_positive<T: Scalar>(name: &'static str, value: T) -> Result<(), Error> {
    check::ensure_positive(name, value)
}

/// Checks that `a` is finite and Hurwitz (every eigenvalue has a negative real part).
#[deprecated(since = "0.2.0", note = "moved to adaptid_core::check")]
pub fn ensure_hurwitz<T: Scalar, const N: usize>(
    name: &'static str,
    a: &SMatrix<T, N, N>,
) -> Result<(), Error> {
    check::ensure_hurwitz(name, a)
}

/// Checks that `m` is finite, symmetric and positive definite.
#[deprecated(since = "0.2.0", note = "moved to adaptid_core::check")]
pub fn ensure_symmetric_positive_definite<T: Scalar, const N: usize>(
    name: &'static str,
    m: &SMatrix<T, N, N>,
) -> Result<(), Error> {
    check::ensure_symmetric_positive_definite(name, m)
}

/// The spectral abscissa, homed in [`linalg`] with the eigenvalue
/// solvers; re-exported here, where the Hurwitz test of the equation uses it.
pub use crate::linalg::spectral_abscissa;

/// The largest relative error bound of P that [`solve_lyapunov`] accepts: √ε, that
/// is 1.5e-8 in `f64` and 3.5e-4 in `f32` (at least half the digits of P are right).
///
/// ```
/// use adaptid_core::lyapunov::accuracy_limit;
/// assert_eq!(accuracy_limit::<f64>(), f64::EPSILON.sqrt());
/// assert!(accuracy_limit::<f32>() > 3e-4);
/// ```
pub fn accuracy_limit<T: Scalar>() -> T {
    T::default_epsilon().sqrt()
}

/// A solution of `AᵀP + PA = −Q` with the figures that say how far it can be
/// trusted; see [`solve_lyapunov_report`].
///
/// ```
/// use adaptid_core::lyapunov::solve_lyapunov_report;
/// use nalgebra::Matrix2;
/// let s = solve_lyapunov_report(&(-2.0 * Matrix2::identity()), &Matrix2::identity())?;
/// assert_eq!(s.p, Matrix2::identity() / 4.0);
/// // H = P for Q = I, so κ = ‖P‖(2‖A‖ + 1/‖P‖) = 0.25·4 + 1 = 2
/// assert!((s.condition - 2.0).abs() < 1e-12);
/// // the residual is exactly zero here: the bound is only the allowance for rounding
/// assert_eq!(s.residual, 0.0);
/// assert!(s.error_bound < 1e-28);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LyapunovSolution<T: Scalar, D: Dim>
where
    DefaultAllocator: Allocator<D, D>,
{
    /// The solution, exactly symmetric (and, from [`solve_lyapunov_report`],
    /// positive definite).
    pub p: OMatrix<T, D, D>,
    /// The condition estimate κ = ‖H‖₂(2‖A‖₂ + ‖Q‖₂/‖P‖₂), where H solves
    /// AᵀH + HA = −I. ‖H‖₂ is exactly the norm of the inverse Lyapunov operator on
    /// symmetric matrices in the 2-norm (the operator Q ↦ ∫e^{Aᵀt}Qe^{At}dt is
    /// monotone, so −I ≤ Q ≤ I gives −H ≤ P ≤ H), so to first order relative
    /// perturbations δ of A and Q move P by at most κδ relative.
    pub condition: f64,
    /// The relative residual ‖AᵀP + PA + Q‖₂ / (2‖A‖₂‖P‖₂ + ‖Q‖₂) of `p`, with the
    /// residual evaluated in doubled precision (the residual of the stored `p`,
    /// not rounding noise of its evaluation).
    pub residual: f64,
    /// The estimated relative error ‖P − P⋆‖₂/‖P‖₂ against the exact solution P⋆
    /// of the given A and Q: ‖Δ‖₂/‖P‖₂ for the next correction Δ, the solution of
    /// AᵀΔ + ΔA = −R for the doubled-precision residual R, since P⋆ − P solves it
    /// exactly.
    pub error_estimate: f64,
    /// A bound on the relative error ‖P − P⋆‖₂/‖P‖₂, ∞ when none can be given.
    /// The estimate plus the error of the estimate itself, both from residuals:
    /// ‖P⋆ − P − Δ‖₂ ≤ ‖H⋆‖₂·(‖AᵀΔ + ΔA + R‖₂ + rounding of R), and
    /// ‖H⋆‖₂ ≤ ‖H‖₂/(1 − ‖AᵀH + HA + I‖₂) for the exact H⋆, since the inverse
    /// operator has norm ‖H⋆‖₂. Every residual is evaluated in doubled precision
    /// and its own rounding is added, so the bound holds up to the rounding of
    /// the norms (a few ε relative).
    pub error_bound: f64,
}

/// A static-size solution is a plain value.
impl<T: Scalar, const N: usize> Copy for LyapunovSolution<T, Const<N>> {}

/// Solves the continuous Lyapunov equation `AᵀP + PA = −Q` (the paper's (3.10)).
///
/// `a` must be Hurwitz and `q` symmetric positive definite; then the unique solution
/// `P` is symmetric positive definite. The solver (Bartels–Stewart on the real Schur
/// form, one step of refinement with a doubled-precision residual; see the module
/// documentation) returns it exactly symmetrised, and only after checking it: its
/// a-posteriori relative error bound ([`LyapunovSolution::error_bound`]) must be at
/// most [`accuracy_limit`] (√ε), and P must be positive definite (its smallest
/// Jacobi eigenvalue positive and a Cholesky factorisation). A P that cannot be
/// trusted is an error, never an `Ok`.
/// [`solve_lyapunov_report`] returns the estimates with P.
///
/// An accurate P whose smallest eigenvalue exceeds its error bound (times ‖P‖₂)
/// also proves that `a` is Hurwitz: the exact solution is then positive definite,
/// which by Lyapunov's theorem only a Hurwitz `a` allows. So `a` is not refused
/// for an eigenvalue that the QR algorithm cannot place on the right side of the
/// imaginary axis: where the computed spectral abscissa is ≥ 0, such a P is
/// accepted, and [`Error::NotHurwitz`] is returned only if an accurate P is
/// indefinite beyond its error bound or the abscissa exceeds the uncertainty of
/// the computed eigenvalues.
///
/// # Errors
/// [`Error::NotHurwitz`] for `a`, [`Error::NotSymmetric`] or
/// [`Error::NotPositiveDefinite`] for `q`, [`Error::NonFinite`] for either;
/// [`Error::IllConditionedLyapunov`] if the error bound exceeds its limit (or `a`
/// fails the eigenvalue test by less than the eigenvalues' uncertainty and P does
/// not prove it Hurwitz); [`Error::NotPositiveDefinite`] for `"P"` if an accurate
/// P is not positive definite although the eigenvalue test found `a` Hurwitz (its
/// smallest eigenvalue is then within the error bound of zero, or the eigenvalue
/// test was wrong);
/// [`Error::SingularLyapunov`] if `a` is so close to singular or to the imaginary
/// axis that no finite solution can be computed.
///
/// ```
/// use adaptid_core::lyapunov::solve_lyapunov;
/// use adaptid_core::Error;
/// use nalgebra::Matrix2;
/// // A = −a·I gives P = Q / (2a).
/// let p = solve_lyapunov(&(-20.0 * Matrix2::identity()), &Matrix2::identity()).unwrap();
/// assert!((p - Matrix2::identity() / 40.0).amax() < 1e-15);
/// // and in f32
/// let p = solve_lyapunov(&(-2.0_f32 * Matrix2::identity()), &Matrix2::identity()).unwrap();
/// assert!((p - Matrix2::identity() / 4.0).amax() < 1e-6);
/// // A Jordan-like block with a coupling of 1e8, turned by 30°: Hurwitz on paper,
/// // but rounding the turned matrix to f64 already moves its double eigenvalue −1
/// // by about √(ε·1e16) ≈ 1, and the condition estimate is about 1e24.
/// let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
/// let r = Matrix2::new(c, -s, s, c);
/// let a = r * Matrix2::new(-1.0, 1e8, 0.0, -1.0) * r.transpose();
/// assert!(matches!(
///     solve_lyapunov(&a, &Matrix2::identity()),
///     Err(Error::IllConditionedLyapunov { .. })
/// ));
/// ```
pub fn solve_lyapunov<T: Scalar, D: Dim>(
    a: &OMatrix<T, D, D>,
    q: &OMatrix<T, D, D>,
) -> Result<OMatrix<T, D, D>, Error>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    solve_lyapunov_report(a, q).map(|s| s.p)
}

/// [`solve_lyapunov`], returning the condition estimate, the relative residual and
/// the error estimate and bound with P. Same checks, same errors.
///
/// ```
/// use adaptid_core::lyapunov::{accuracy_limit, solve_lyapunov_report};
/// use nalgebra::Matrix3;
/// let a = Matrix3::new(-3.0, 1.0, 0.0, 0.0, -2.0, 1.0, 0.5, 0.0, -1.0);
/// let s = solve_lyapunov_report(&a, &Matrix3::identity())?;
/// assert!(s.condition < 1e2 && s.residual < 1e-15);
/// assert!(s.error_estimate <= s.error_bound && s.error_bound < 1e-14);
/// assert!(s.error_bound <= accuracy_limit::<f64>());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// As [`solve_lyapunov`].
pub fn solve_lyapunov_report<T: Scalar, D: Dim>(
    a: &OMatrix<T, D, D>,
    q: &OMatrix<T, D, D>,
) -> Result<LyapunovSolution<T, D>, Error>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    check::ensure_square("A_m", a)?;
    check::ensure_finite("A_m", a)?;
    check::ensure_size("Q", q, a.nrows())?;
    check::ensure_symmetric_positive_definite("Q", q)?;
    if a.nrows() == 0 {
        // An empty system: nothing to solve, nothing that can be wrong.
        let (d, _) = a.shape_generic();
        return Ok(LyapunovSolution {
            p: OMatrix::zeros_generic(d, d),
            condition: 0.0,
            residual: 0.0,
            error_estimate: 0.0,
            error_bound: 0.0,
        });
    }
    let abscissa = spectral_abscissa(a);
    let not_hurwitz = Error::NotHurwitz {
        name: "A_m",
        max_real_part: to_f64(abscissa),
    };
    let unstable = abscissa >= T::zero();
    // The equation is linear in Q and the bound is relative, so a Q far from
    // unit scale is solved at unit scale and P scaled back: a power of two
    // changes no rounding, and the estimates' products no longer overflow (a
    // Q of 1e200 gave an infinite bound, reported as an ill-conditioned A_m).
    let scale = unit_scale(q);
    let scaled;
    let q_unit = match scale {
        Some(s) => {
            scaled = q / s;
            &scaled
        }
        None => q,
    };
    let Some(mut solution) = analyse(a, q_unit, true, T::default_epsilon()) else {
        return Err(if unstable {
            not_hurwitz
        } else {
            Error::SingularLyapunov { name: "A_m" }
        });
    };
    if let Some(s) = scale {
        solution.p *= s;
        if let Some(index) = solution.p.iter().position(|v| !v.is_finite()) {
            // Q so large against A_m that P is beyond the precision's range.
            return Err(Error::NonFinite { name: "P", index });
        }
    }
    let bound = solution.error_bound;
    let accurate = bound <= to_f64(accuracy_limit::<T>());
    let eigenvalues = linalg::symmetric_eigenvalues(&solution.p);
    let (min_eigenvalue, norm_p) = (
        to_f64(eigenvalues.min()),
        to_f64(spectral_norm(&solution.p)),
    );
    let positive_definite = min_eigenvalue > 0.0 && solution.p.clone().cholesky().is_some();
    // With ‖P − P⋆‖₂ ≤ bound·‖P‖₂, P⋆ is positive definite if λ_min(P) exceeds
    // bound·‖P‖₂, and indefinite if λ_min(P) is below its negative.
    let margin = bound * norm_p;
    // A positive definite P⋆ proves A Hurwitz; it is needed only where the
    // eigenvalue test could not show it.
    if accurate && positive_definite && (!unstable || min_eigenvalue > margin) {
        return Ok(solution);
    }
    let indefinite = accurate && min_eigenvalue < -margin;
    if unstable
        && (indefinite
            || linalg::abscissa_with_radius(a).is_some_and(|(abscissa, radius)| abscissa >= radius))
    {
        return Err(not_hurwitz);
    }
    if accurate && !positive_definite {
        return Err(Error::NotPositiveDefinite {
            name: "P",
            min_eigenvalue,
        });
    }
    Err(Error::IllConditionedLyapunov {
        name: "A_m",
        condition: solution.condition,
        residual: solution.residual,
        error_bound: bound,
    })
}

/// The solver without its acceptance checks, for tests that show what the checks
/// and the accuracy tests catch: `refine = false` drops the refinement step, and
/// `deflation` is the relative level at which the QR iteration treats a
/// subdiagonal entry as zero (ε for the real solver; a larger value stops the
/// iteration early). The estimates are computed as for [`solve_lyapunov_report`].
/// `None` where the solve itself fails (non-convergence, a singular block,
/// overflow). Not part of the supported interface.
///
/// ```
/// use adaptid_core::lyapunov::solve_lyapunov_unchecked;
/// use nalgebra::Matrix2;
/// let a = Matrix2::new(-1.0, 2.0, -3.0, -1.0);
/// let s = solve_lyapunov_unchecked(&a, &Matrix2::identity(), true, f64::EPSILON).unwrap();
/// assert!((a.transpose() * s.p + s.p * a + Matrix2::identity()).amax() < 1e-15);
/// ```
#[doc(hidden)]
pub fn solve_lyapunov_unchecked<T: Scalar, D: Dim>(
    a: &OMatrix<T, D, D>,
    q: &OMatrix<T, D, D>,
    refine: bool,
    deflation: T,
) -> Option<LyapunovSolution<T, D>>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    if a.nrows() != a.ncols() || q.shape() != a.shape() {
        return None;
    }
    analyse(a, q, refine, deflation)
}

/// The power of two nearest below max |Qᵢⱼ| where that is beyond the fourth
/// root of the precision's largest value (or below its inverse), for
/// [`solve_lyapunov_report`] to solve at unit scale; `None` (no scaling, the
/// same bits as ever) in between.
fn unit_scale<T: Scalar, D: Dim>(q: &OMatrix<T, D, D>) -> Option<T>
where
    DefaultAllocator: Allocator<D, D>,
{
    use num_traits::Float;
    let largest = to_f64(q.amax());
    let limit = Float::sqrt(Float::sqrt(T::max_value().map_or(f64::MAX, to_f64)));
    let outside = largest > limit || largest * limit < 1.0;
    let exponent = Float::floor(Float::log2(largest));
    (outside && largest > 0.0 && exponent.is_finite())
        .then(|| constant::<T>(Float::powi(2.0, exponent as i32)))
}

/// The solve and its estimates; see [`LyapunovSolution`].
fn analyse<T: Scalar, D: Dim>(
    a: &OMatrix<T, D, D>,
    q: &OMatrix<T, D, D>,
    refine: bool,
    deflation: T,
) -> Option<LyapunovSolution<T, D>>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let eps = to_f64(T::default_epsilon());
    let (d, _) = a.shape_generic();
    let n = a.nrows();
    let schur = Schur::new(a, deflation)?;
    let p = schur.solve_refined(a, q, refine)?;
    let identity = OMatrix::<T, D, D>::identity_generic(d, d);
    // H, the solution for Q = I: its norm is that of the inverse operator. One more
    // back-substitution on the same Schur form.
    let h = schur.solve(&identity)?;
    let residual = compensated_residual(a, &p, q).symmetric_part();
    // The next correction: P⋆ − P solves AᵀΔ + ΔA = −R.
    let delta = schur.solve(&residual)?;
    let residual_h = compensated_residual(a, &h, &identity).symmetric_part();
    let residual_delta = compensated_residual(a, &delta, &residual).symmetric_part();

    let norm = |m: &OMatrix<T, D, D>| to_f64(spectral_norm(m));
    let norm_a = to_f64(spectral_norm(&(a.transpose() * a)).sqrt());
    let (norm_p, norm_q, norm_h) = (norm(&p), norm(q), norm(&h));
    let (norm_r, norm_delta) = (norm(&residual), norm(&delta));
    // The rounding of a doubled-precision residual AᵀX + XA + C of 2N + 1 terms per
    // entry: ε relative to the result (its final rounding) plus (2N + 1)²ε² of the
    // terms' magnitudes, ≤ 2‖A‖_F‖X‖_F + ‖C‖_F (the error bound of Ogita, Rump & Oishi's `Dot2`, 2005).
    let a_f = to_f64(a.norm());
    let gamma = (2 * n + 1) as f64 * eps;
    let gamma2 = gamma * gamma;
    let rounding = |x: &OMatrix<T, D, D>, c: &OMatrix<T, D, D>, r: f64| {
        (1.0 + eps) * r + gamma2 * (2.0 * a_f * to_f64(x.norm()) + to_f64(c.norm()))
    };
    let r_h = rounding(&h, &identity, norm(&residual_h));
    let r_delta = rounding(&delta, &residual, norm(&residual_delta));
    let r_exact = rounding(&p, q, norm_r) - norm_r;
    // ‖H⋆‖ ≤ ‖H‖ + ‖H⋆ − H‖ ≤ ‖H‖ + ‖H⋆‖·r_h.
    let norm_h_exact = if r_h < 0.5 {
        norm_h / (1.0 - r_h)
    } else {
        f64::INFINITY
    };
    let error_bound = (norm_delta + norm_h_exact * (r_delta + eps * norm_r + r_exact)) / norm_p;
    Some(LyapunovSolution {
        p,
        condition: norm_h * (2.0 * norm_a + norm_q / norm_p),
        residual: norm_r / (2.0 * norm_a * norm_p + norm_q),
        error_estimate: norm_delta / norm_p,
        error_bound: if error_bound.is_nan() {
            f64::INFINITY
        } else {
            error_bound
        },
    })
}

/// The 2-norm of a symmetric matrix, max |λ|.
fn spectral_norm<T: Scalar, D: Dim>(m: &OMatrix<T, D, D>) -> T
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let e = linalg::symmetric_eigenvalues(m);
    e.max().abs().max(e.min().abs())
}

/// A = U·T·Uᵀ, the real Schur form the solver works on.
struct Schur<T: Scalar, D: Dim>
where
    DefaultAllocator: Allocator<D, D>,
{
    t: OMatrix<T, D, D>,
    u: OMatrix<T, D, D>,
}

impl<T: Scalar, D: Dim> Schur<T, D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    fn new(a: &OMatrix<T, D, D>, deflation: T) -> Option<Self> {
        linalg::real_schur(a, deflation).map(|(t, u)| Self { t, u })
    }

    /// Bartels–Stewart: AᵀX + XA = −C becomes Tᵀ·Y + Y·T = −UᵀCU with X = U·Y·Uᵀ.
    fn solve(&self, c: &OMatrix<T, D, D>) -> Option<OMatrix<T, D, D>> {
        let rhs = -(self.u.transpose() * c * &self.u).symmetric_part();
        let y = solve_quasi_triangular(&self.t, &rhs)?;
        let x = (&self.u * y * self.u.transpose()).symmetric_part();
        x.iter().all(|v| v.is_finite()).then_some(x)
    }

    /// The solution of AᵀP + PA = −Q, with one step of iterative refinement: the
    /// residual R = AᵀP + PA + Q of the first solve, evaluated in doubled precision,
    /// is solved for the correction AᵀΔ + ΔA = −R, and P + Δ is returned.
    fn solve_refined(
        &self,
        a: &OMatrix<T, D, D>,
        q: &OMatrix<T, D, D>,
        refine: bool,
    ) -> Option<OMatrix<T, D, D>> {
        let p = self.solve(q)?;
        if !refine {
            return Some(p);
        }
        let residual = compensated_residual(a, &p, q).symmetric_part();
        let delta = self.solve(&residual)?;
        let p = (p + delta).symmetric_part();
        p.iter().all(|v| v.is_finite()).then_some(p)
    }
}

/// Solves Tᵀ·Y + Y·T = C for symmetric C and upper quasi-triangular T (1 × 1 and
/// 2 × 2 diagonal blocks, as [`linalg::real_schur`] leaves it) by block
/// back-substitution. Block (k, l) of the equation, for diagonal blocks T_kk, T_ll:
///
/// T_kkᵀ·Y_kl + Y_kl·T_ll = C_kl − Σ_{i<k} T_ikᵀ·Y_il − Σ_{j<l} Y_kj·T_jl,
///
/// a Sylvester equation of size 1, 2 or 4, solved by Gaussian elimination with
/// complete pivoting. The blocks are taken column by column, k ≤ l, with
/// Y_lk = Y_klᵀ, so every block on the right is known when it is needed. `None`
/// if a small system is exactly singular (λᵢ + λⱼ = 0) or the result overflows.
fn solve_quasi_triangular<T: Scalar, D: Dim>(
    t: &OMatrix<T, D, D>,
    c: &OMatrix<T, D, D>,
) -> Option<OMatrix<T, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    let (d, _) = t.shape_generic();
    let n = t.nrows();
    // The diagonal blocks: block b starts at row `start(b)` and is 2 × 2 where
    // T has a subdiagonal entry there. Read from T when needed, so that no list
    // of the blocks is held (which a static size would need as an array).
    let two = |i: usize| i + 1 < n && t[(i + 1, i)] != T::zero();
    let mut y = OMatrix::<T, D, D>::zeros_generic(d, d);
    let mut cl = 0;
    while cl < n {
        let nl = if two(cl) { 2 } else { 1 };
        let mut rk = 0;
        while rk <= cl {
            let nk = if two(rk) { 2 } else { 1 };
            // The right-hand side, and the small system M·vec(Y_kl) = vec(rhs),
            // vec column-major: index (r, c) ↦ r + nk·c.
            let mut rhs = [T::zero(); 4];
            let mut m = [[T::zero(); 4]; 4];
            for cc in 0..nl {
                for rr in 0..nk {
                    let (r, c_) = (rk + rr, cl + cc);
                    let mut v = c[(r, c_)];
                    for i in 0..rk {
                        v -= t[(i, r)] * y[(i, c_)];
                    }
                    for j in 0..cl {
                        v -= y[(r, j)] * t[(j, c_)];
                    }
                    let row = rr + nk * cc;
                    rhs[row] = v;
                    // (T_kkᵀ·Y)[rr][cc] = Σ_s T[rk+s][r]·Y[s][cc]
                    for s_ in 0..nk {
                        m[row][s_ + nk * cc] += t[(rk + s_, r)];
                    }
                    // (Y·T_ll)[rr][cc] = Σ_s Y[rr][s]·T[cl+s][c]
                    for s_ in 0..nl {
                        m[row][rr + nk * s_] += t[(cl + s_, c_)];
                    }
                }
            }
            let sol = solve_small(&mut m, &mut rhs, nk * nl)?;
            for cc in 0..nl {
                for rr in 0..nk {
                    let v = sol[rr + nk * cc];
                    y[(rk + rr, cl + cc)] = v;
                    y[(cl + cc, rk + rr)] = v;
                }
            }
            if rk == cl && nk == 2 {
                // a diagonal 2 × 2 block is symmetric in exact arithmetic
                let v = (y[(rk, rk + 1)] + y[(rk + 1, rk)]) * constant::<T>(0.5);
                y[(rk, rk + 1)] = v;
                y[(rk + 1, rk)] = v;
            }
            rk += nk;
        }
        cl += nl;
    }
    y.iter().all(|v| v.is_finite()).then_some(y)
}

/// Solves the `d × d` system (d ≤ 4) `m·x = b` by Gaussian elimination with
/// complete pivoting; `None` if a pivot is zero or not finite.
fn solve_small<T: Scalar>(m: &mut [[T; 4]; 4], b: &mut [T; 4], d: usize) -> Option<[T; 4]> {
    let mut perm = [0usize, 1, 2, 3];
    for k in 0..d {
        let (mut pr, mut pc, mut best) = (k, k, T::zero());
        for (r, row) in m.iter().enumerate().take(d).skip(k) {
            for (c, v) in row.iter().enumerate().take(d).skip(k) {
                if v.abs() > best {
                    best = v.abs();
                    pr = r;
                    pc = c;
                }
            }
        }
        if best == T::zero() || !best.is_finite() {
            return None;
        }
        m.swap(k, pr);
        b.swap(k, pr);
        if pc != k {
            for row in m.iter_mut().take(d) {
                row.swap(k, pc);
            }
            perm.swap(k, pc);
        }
        let pivot_row = m[k];
        for r in (k + 1)..d {
            let f = m[r][k] / pivot_row[k];
            if f != T::zero() {
                for (v, p) in m[r].iter_mut().zip(pivot_row.iter()).take(d).skip(k) {
                    *v -= f * *p;
                }
                let v = b[k];
                b[r] -= f * v;
            }
        }
    }
    let mut z = [T::zero(); 4];
    for k in (0..d).rev() {
        let mut v = b[k];
        for c in (k + 1)..d {
            v -= m[k][c] * z[c];
        }
        z[k] = v / m[k][k];
    }
    let mut x = [T::zero(); 4];
    for k in 0..d {
        x[perm[k]] = z[k];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// `AᵀP + PA + Q` with every entry's 2N products and sum evaluated in doubled
/// precision (Dekker's exact product and Knuth's exact sum, the Ogita–Rump–Oishi
/// `Dot2` scheme), then rounded once: accurate to a few ε of the result itself,
/// however much the terms cancel. The refinement step needs this; a residual in
/// working precision would be rounding noise of size ε·‖A‖‖P‖.
fn compensated_residual<T: Scalar, D: Dim>(
    a: &OMatrix<T, D, D>,
    p: &OMatrix<T, D, D>,
    q: &OMatrix<T, D, D>,
) -> OMatrix<T, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    let splitter = dekker_splitter::<T>();
    let (d, _) = a.shape_generic();
    let n = a.nrows();
    OMatrix::from_fn_generic(d, d, |i, j| {
        let mut acc = (q[(i, j)], T::zero());
        for k in 0..n {
            acc = dot2_step(acc, a[(k, i)], p[(k, j)], splitter);
            acc = dot2_step(acc, p[(i, k)], a[(k, j)], splitter);
        }
        acc.0 + acc.1
    })
}

/// 2^⌈t/2⌉ + 1 for a t-digit binary type (134 217 729 for f64, 4 097 for f32).
fn dekker_splitter<T: Scalar>() -> T {
    // ε = 2^(1−t): count the doublings from ε to 1.
    let (mut e, mut digits) = (T::default_epsilon(), 1u32);
    while e < T::one() && digits < 1024 {
        e *= constant::<T>(2.0);
        digits += 1;
    }
    let mut s = T::one();
    for _ in 0..digits.div_ceil(2) {
        s *= constant::<T>(2.0);
    }
    s + T::one()
}

/// One step of `Dot2`: (s, c) ← s + x·y exactly as s' + error, error added to c.
#[inline]
fn dot2_step<T: Scalar>((s, c): (T, T), x: T, y: T, splitter: T) -> (T, T) {
    let (prod, prod_err) = two_product(x, y, splitter);
    let (sum, sum_err) = two_sum(s, prod);
    (sum, c + (prod_err + sum_err))
}

/// x + y = s + e exactly (Knuth).
#[inline]
fn two_sum<T: Scalar>(x: T, y: T) -> (T, T) {
    let s = x + y;
    let z = s - x;
    (s, (x - (s - z)) + (y - z))
}

/// x·y = p + e exactly (Dekker), barring over- and underflow.
#[inline]
fn two_product<T: Scalar>(x: T, y: T, splitter: T) -> (T, T) {
    let p = x * y;
    let (xh, xl) = split(x, splitter);
    let (yh, yl) = split(y, splitter);
    (p, ((xh * yh - p) + xh * yl + xl * yh) + xl * yl)
}

#[inline]
fn split<T: Scalar>(x: T, splitter: T) -> (T, T) {
    let c = splitter * x;
    let hi = c - (c - x);
    (hi, x - hi)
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
pub fn lyapunov_residual<T: Scalar, D: Dim>(
    a: &OMatrix<T, D, D>,
    p: &OMatrix<T, D, D>,
    q: &OMatrix<T, D, D>,
) -> OMatrix<T, D, D>
where
    DefaultAllocator: Allocator<D, D>,
{
    a.transpose() * p + p * a + q
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::{ensure_hurwitz, ensure_symmetric_positive_definite};
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2, Matrix4};

    /// P is linear in Q, so a Q far from unit scale gives the unit-scale P
    /// times its scale (the same bits for a power of two), not an error
    /// that blames A_m; a P beyond f64's range is a non-finite P.
    #[test]
    fn a_q_far_from_unit_scale_is_solved_at_unit_scale() {
        let a = Matrix2::new(-3.0, 1.0, -0.5, -2.0);
        let q = Matrix2::new(2.0, 0.5, 0.5, 1.0);
        let unit = solve_lyapunov(&a, &q).unwrap();
        for exponent in [-900, -400, 400, 900] {
            let s = 2f64.powi(exponent);
            let p = solve_lyapunov(&a, &(q * s)).unwrap();
            assert_eq!(p, unit * s, "Q·2^{exponent}");
        }
        // Not a power of two: the same P to rounding.
        let p = solve_lyapunov(&a, &(q * 1e200)).unwrap();
        assert_relative_eq!(p, unit * 1e200, max_relative = 1e-14);
        let tiny = Matrix2::new(-1e-200, 0.0, 0.0, -1e-200);
        assert!(matches!(
            solve_lyapunov(&tiny, &(Matrix2::identity() * 1e200)),
            Err(Error::NonFinite { name: "P", .. })
        ));
    }

    /// A Hurwitz n × n matrix R − (‖R‖_F + 1)·I from a deterministic R with
    /// entries in [−1, 1): every eigenvalue has real part ≤ −1.
    #[cfg(feature = "std")]
    fn dynamic_hurwitz(n: usize, seed: u64) -> nalgebra::DMatrix<f64> {
        let r = crate::linalg::tests::lcg_matrix(n, seed);
        let shift = r.norm() * 0.5 + 1.0;
        r - nalgebra::DMatrix::identity(n, n) * shift
    }

    /// The solver written once over `D: Dim`: at a dynamic size it returns the
    /// static size's P to 1e-13 relative (the products UᵀCU may round in
    /// another order on the heap), and at 9, 17 and 32 states, beyond any
    /// static size the workspace instantiates, P is accepted by its own error
    /// bound, its relative residual is at rounding level (≤ 1e-14, n·ε), and
    /// at 12 states it matches the n² × n² Kronecker solve by LU to 1e-10
    /// (the Kronecker system's condition times ε, for these well-damped A).
    #[cfg(feature = "std")]
    #[test]
    fn dynamic_sizes_solve_the_same_equation() {
        use nalgebra::{DMatrix, DVector, Matrix6};
        let a = dynamic_hurwitz(6, 11);
        let q = DMatrix::<f64>::identity(6, 6);
        let dynamic = solve_lyapunov(&a, &q).unwrap();
        let fixed = solve_lyapunov(
            &Matrix6::from_column_slice(a.as_slice()),
            &Matrix6::identity(),
        )
        .unwrap();
        let fixed = DMatrix::from_column_slice(6, 6, fixed.as_slice());
        assert_relative_eq!(dynamic, fixed, max_relative = 1e-13);
        for (n, seed) in [(9, 12), (17, 13), (32, 14)] {
            let a = dynamic_hurwitz(n, seed);
            let s = solve_lyapunov_report(&a, &DMatrix::identity(n, n)).unwrap();
            assert!(
                s.error_bound <= accuracy_limit::<f64>(),
                "n = {n}: {}",
                s.error_bound
            );
            assert!(s.residual <= 1e-14, "n = {n}: {}", s.residual);
            assert_eq!(s.p.shape(), (n, n));
        }
        let n = 12;
        let a = dynamic_hurwitz(n, 15);
        let p = solve_lyapunov(&a, &DMatrix::identity(n, n)).unwrap();
        let mut k = DMatrix::<f64>::zeros(n * n, n * n);
        for j in 0..n {
            for i in 0..n {
                for l in 0..n {
                    k[(j * n + i, j * n + l)] += a[(l, i)];
                    k[(j * n + i, l * n + i)] += a[(l, j)];
                }
            }
        }
        let rhs = -DVector::from_column_slice(DMatrix::<f64>::identity(n, n).as_slice());
        let kron = DMatrix::from_column_slice(n, n, k.lu().solve(&rhs).unwrap().as_slice());
        assert_relative_eq!(p, kron, max_relative = 1e-10);
    }

    /// A dynamic A or Q of the wrong shape is a located size error, not a
    /// panic in the middle of the solve.
    #[cfg(feature = "std")]
    #[test]
    fn dynamic_shapes_are_checked() {
        use nalgebra::DMatrix;
        let a = dynamic_hurwitz(3, 1);
        assert!(matches!(
            solve_lyapunov(&DMatrix::<f64>::zeros(3, 2), &DMatrix::identity(3, 3)),
            Err(Error::DimensionMismatch {
                name: "A_m",
                expected: 3,
                found: 2
            })
        ));
        assert!(matches!(
            solve_lyapunov(&a, &DMatrix::identity(2, 2)),
            Err(Error::DimensionMismatch {
                name: "Q",
                expected: 3,
                found: 2
            })
        ));
        assert!(matches!(
            solve_lyapunov(&a, &DMatrix::zeros(3, 4)),
            Err(Error::DimensionMismatch {
                name: "Q",
                expected: 3,
                found: 4
            })
        ));
        assert!(
            solve_lyapunov_unchecked(&a, &DMatrix::identity(2, 2), true, f64::EPSILON).is_none()
        );
        assert!(matches!(
            ensure_hurwitz("A_m", &DMatrix::<f64>::zeros(2, 3)),
            Err(Error::DimensionMismatch { .. })
        ));
        assert!(matches!(
            ensure_symmetric_positive_definite("Q", &DMatrix::<f64>::zeros(2, 3)),
            Err(Error::DimensionMismatch { .. })
        ));
    }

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
        // the imaginary axis, so P ~ 1/c is large. The closed form of
        // `closed_form_two_by_two` holds for any k, c > 0; the equation is κ ≈ 4/c
        // ill-conditioned, and the refined solution is accurate to about
        // ε + (κε)² ≤ 1e-18 relative: 1e-12 leaves wide room for the closed
        // form's own rounding.
        for c in [1e-2, 1e-4, 1e-6] {
            let k = 1.0;
            let a = Matrix2::new(0.0, 1.0, -k, -c);
            let p = solve_lyapunov(&a, &Matrix2::identity()).unwrap();
            let p12 = 1.0 / (2.0 * k);
            let p22 = (1.0 + 1.0 / k) / (2.0 * c);
            let p11 = c * p12 + k * p22;
            assert_relative_eq!(p, Matrix2::new(p11, p12, p12, p22), max_relative = 1e-12);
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
        // A Hurwitz A never makes the operator singular, so the only routes to
        // `SingularLyapunov` are an exact zero on the Schur form's diagonal or an
        // overflow: eigenvalue −1e-300 passes the eigenvalue test, and P would be
        // 5e299·…, at the edge of f64. Every outcome is typed: a finite SPD P or
        // an error, never a panic or a NaN.
        let a = Matrix2::new(-1e-300, 0.0, 0.0, -1.0);
        match solve_lyapunov(&a, &Matrix2::identity()) {
            Ok(p) => assert!(p.iter().all(|v: &f64| v.is_finite())),
            Err(e) => assert!(matches!(
                e,
                Error::SingularLyapunov { name: "A_m" }
                    | Error::IllConditionedLyapunov { name: "A_m", .. }
            )),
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
        use crate::check::ensure_symmetric_positive_definite;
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
