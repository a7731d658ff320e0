//! The Lyapunov solver on the inputs that break naive solvers: strongly
//! non-normal and nearly marginal Hurwitz A.
//!
//! Random A of three kinds (see [`hard_hurwitz`]): S·D·S⁻¹ with a badly
//! conditioned S, Jordan-like triangular blocks with large couplings turned by a
//! random rotation, and an eigenvalue −δ next to the imaginary axis. Q is I or a
//! random SPD matrix. Each solve is compared with an independent reference: the
//! n² × n² Kronecker system solved by LU (nalgebra's `DMatrix`), refined four
//! times with a residual in doubled precision (FMA-based exact products), which
//! is accurate to a few ε whenever κε ≪ 1.
//!
//! 1. **Accuracy** ([`check_accuracy`]): every P the solver returns is exactly
//!    symmetric, positive definite (Cholesky), within its own error bound of the
//!    reference, and within 8·(ε + (κε)²) + 4ε of it, κ the solver's condition
//!    estimate (itself checked against the reference's).
//! 2. **SPD or a typed error** ([`check_spd_or_error`]), on a wider generator
//!    (κ up to about 10³⁰): an `Ok` is always SPD and within its bound; otherwise
//!    the error is `IllConditionedLyapunov`, `NotHurwitz`, `NotPositiveDefinite`
//!    for P or `SingularLyapunov`, never an indefinite `Ok`.
//! 3. **Counts** (`solver_counts_on_hard_inputs`, deterministic, printed with
//!    `--nocapture` and asserted; the figures of docs/robustness.md).
//!
//! Negative controls show that each check can fail: the solver with its
//! refinement step removed, or with the QR iteration stopped early, fails the
//! accuracy bound of 1; the solver without its acceptance checks returns
//! indefinite P on the inputs of 2.
//!
//! Case counts are CI-sized (`CASES` per size); `PROPTEST_CASES` raises them.

use adaptid_core::lyapunov::{solve_lyapunov_report, solve_lyapunov_unchecked};
use adaptid_core::Error;
use nalgebra::{DMatrix, DVector, SMatrix};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{TestCaseError, TestRunner};

/// Cases per size for properties 1 and 2.
const CASES: u32 = 64;
const EPS: f64 = f64::EPSILON;

// ---------------------------------------------------------------------------
// Random inputs
// ---------------------------------------------------------------------------

fn matrix<const N: usize>(lo: f64, hi: f64) -> impl Strategy<Value = SMatrix<f64, N, N>> {
    proptest::collection::vec(lo..hi, N * N).prop_map(|v| SMatrix::from_column_slice(&v))
}

/// A random orthogonal matrix: the Q factor of a random one.
fn orthogonal<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    matrix::<N>(-1.0, 1.0).prop_map(|m| {
        let q = DMatrix::from_column_slice(N, N, m.as_slice()).qr().q();
        SMatrix::from_column_slice(q.as_slice())
    })
}

/// A Hurwitz block-diagonal D: real eigenvalues −[0.1, 2] and complex pairs
/// −[0.1, 2] ± i[0.1, 3], chosen by `pairs`.
fn block_diagonal<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    (proptest::collection::vec(
        (0.1..2.0f64, 0.1..3.0f64, any::<bool>()),
        N,
    ),)
        .prop_map(|(blocks,)| {
            let mut d = SMatrix::<f64, N, N>::zeros();
            let mut i = 0;
            while i < N {
                let (re, im, pair) = blocks[i];
                if pair && i + 1 < N {
                    d[(i, i)] = -re;
                    d[(i + 1, i + 1)] = -re;
                    d[(i, i + 1)] = im;
                    d[(i + 1, i)] = -im;
                    i += 2;
                } else {
                    d[(i, i)] = -re;
                    i += 1;
                }
            }
            d
        })
}

/// Hurwitz A that are hard for a Lyapunov solver; `reach` (in decades) sets how
/// hard:
///
/// - S·D·S⁻¹, D from [`block_diagonal`], S = O₁·diag(1, …, 10^−k)·O₂ with random
///   rotations and k ∈ [0, reach/2]: eigenvector condition up to 10^k;
/// - O·T·Oᵀ, T upper triangular with diagonal −[0.1, 2] and couplings of size
///   b = 10^[0, reach/3] (Jordan-like: κ grows like b³ for N = 2);
/// - O·(D + U)·Oᵀ with U strictly upper triangular in [−1, 1] and D diagonal with
///   −δ, δ = 10^[−reach, −1], in its first entry: nearly marginal.
///
/// The rotation and S⁻¹ are rounded to f64, so A as stored is only close to the
/// matrix described; the reference solves the stored one.
fn hard_hurwitz<const N: usize>(reach: f64) -> impl Strategy<Value = SMatrix<f64, N, N>> {
    let similar = (
        orthogonal::<N>(),
        orthogonal::<N>(),
        0.0..reach / 2.0,
        block_diagonal::<N>(),
    )
        .prop_map(|(o1, o2, k, d)| {
            let decades = |i: usize| 10f64.powf(-k * i as f64 / (N - 1).max(1) as f64);
            let s = o1
                * SMatrix::<f64, N, N>::from_fn(|i, j| if i == j { decades(i) } else { 0.0 })
                * o2;
            s * d * s.try_inverse().expect("S has singular values ≥ 10^-k > 0")
        });
    let jordan = (
        orthogonal::<N>(),
        matrix::<N>(-1.0, 1.0),
        proptest::collection::vec(0.1..2.0f64, N),
        0.0..reach / 3.0,
    )
        .prop_map(|(o, u, diag, b)| {
            let b = 10f64.powf(b);
            let t = SMatrix::<f64, N, N>::from_fn(|i, j| match i.cmp(&j) {
                std::cmp::Ordering::Equal => -diag[i],
                std::cmp::Ordering::Less => b * u[(i, j)],
                std::cmp::Ordering::Greater => 0.0,
            });
            o * t * o.transpose()
        });
    let marginal = (
        orthogonal::<N>(),
        matrix::<N>(-1.0, 1.0),
        proptest::collection::vec(0.1..2.0f64, N),
        -reach..-1.0,
    )
        .prop_map(|(o, u, diag, log_delta)| {
            let t = SMatrix::<f64, N, N>::from_fn(|i, j| match i.cmp(&j) {
                std::cmp::Ordering::Equal if i == 0 => -(10f64.powf(log_delta)),
                std::cmp::Ordering::Equal => -diag[i],
                std::cmp::Ordering::Less => u[(i, j)],
                std::cmp::Ordering::Greater => 0.0,
            });
            o * t * o.transpose()
        });
    prop_oneof![similar, jordan, marginal]
}

/// Q = I or R·Rᵀ/N + 0.1·I, exactly symmetric.
fn weight<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    prop_oneof![
        Just(SMatrix::<f64, N, N>::identity()),
        matrix::<N>(-1.0, 1.0).prop_map(|r| {
            (r * r.transpose() / N as f64 + SMatrix::identity() * 0.1).symmetric_part()
        }),
    ]
}

// ---------------------------------------------------------------------------
// The independent reference
// ---------------------------------------------------------------------------

/// Σ xᵢyᵢ + c in doubled precision (exact products by FMA, compensated sums).
fn dot2(c: f64, terms: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (mut s, mut err) = (c, 0.0);
    for (x, y) in terms {
        let p = x * y;
        let pe = x.mul_add(y, -p);
        let t = s + p;
        let z = t - s;
        err += (s - (t - z)) + (p - z) + pe;
        s = t;
    }
    s + err
}

/// AᵀX + XA + C, entry by entry in doubled precision.
fn residual<const N: usize>(
    a: &SMatrix<f64, N, N>,
    x: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    SMatrix::from_fn(|i, j| {
        dot2(
            c[(i, j)],
            (0..N)
                .map(|k| (a[(k, i)], x[(k, j)]))
                .chain((0..N).map(|k| (x[(i, k)], a[(k, j)]))),
        )
    })
}

/// The solution of AᵀX + XA = −C from the n² × n² Kronecker system
/// (I ⊗ Aᵀ + Aᵀ ⊗ I)·vec X = −vec C, by LU with partial pivoting, refined four
/// times with the doubled-precision residual. LU is backward stable, so each
/// refinement step shrinks the error by about cond(K)·ε ≈ κε; four steps bring it
/// to a few ε for κε ≤ 10⁻³, where the comparisons use it.
fn reference<const N: usize>(a: &SMatrix<f64, N, N>, c: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let mut k = DMatrix::<f64>::zeros(N * N, N * N);
    for j in 0..N {
        for i in 0..N {
            for l in 0..N {
                k[(j * N + i, j * N + l)] += a[(l, i)];
                k[(j * N + i, l * N + i)] += a[(l, j)];
            }
        }
    }
    let lu = k.lu();
    let solve = |rhs: &SMatrix<f64, N, N>| {
        let v = DVector::from_iterator(N * N, rhs.iter().map(|&v| -v));
        SMatrix::<f64, N, N>::from_column_slice(lu.solve(&v).expect("K is nonsingular").as_slice())
    };
    let mut x = solve(c);
    for _ in 0..4 {
        x += solve(&residual(a, &x, c));
    }
    x.symmetric_part()
}

/// ‖M‖₂ of a symmetric matrix.
fn norm2<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    DMatrix::from_column_slice(N, N, m.as_slice())
        .symmetric_eigenvalues()
        .iter()
        .fold(0.0f64, |s, v| s.max(v.abs()))
}

/// The reference's condition number κ = ‖H‖₂(2‖A‖₂ + ‖Q‖₂/‖P‖₂).
fn reference_condition<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
) -> f64 {
    let h = reference(a, &SMatrix::identity());
    let norm_a = DMatrix::from_column_slice(N, N, a.as_slice())
        .singular_values()
        .max();
    norm2(&h) * (2.0 * norm_a + norm2(q) / norm2(p))
}

// ---------------------------------------------------------------------------
// The checks
// ---------------------------------------------------------------------------

/// The accuracy a P computed by the solver must have, relative to ‖P‖₂.
///
/// Bartels–Stewart is backward stable in the residual sense (Higham, *Accuracy
/// and Stability of Numerical Algorithms*, §16.2): its unrefined error e₀ is at
/// most c·κε. One refinement step with an exact residual leaves
/// e₁ ≲ ε + η·e₀ with η ≲ c·κε the solver's relative error on the correction,
/// so e₁ ≲ C·(ε + (κε)²). Against 450 references computed in 60-digit arithmetic
/// (A of the three kinds here, κ from 1 to 10¹³) the largest C was 0.74; the test
/// allows 8, plus 4ε for the reference's own error. The unrefined solver, whose
/// error grows like κε rather than (κε)², exceeds this on most cases with
/// κ ≳ 10⁴ (negative control below).
fn accuracy_tolerance(condition: f64) -> f64 {
    8.0 * (EPS + (condition * EPS).powi(2)) + 4.0 * EPS
}

/// Whether a candidate P is within [`accuracy_tolerance`] of the reference; the
/// relative 2-norm error, and the reference's κ.
fn relative_error<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
) -> (f64, f64) {
    let exact = reference(a, q);
    (
        norm2(&(p - exact)) / norm2(&exact),
        reference_condition(a, q, &exact),
    )
}

fn is_spd<const N: usize>(p: &SMatrix<f64, N, N>) -> bool {
    p == &p.transpose()
        && p.cholesky().is_some()
        && DMatrix::from_column_slice(N, N, p.as_slice())
            .symmetric_eigenvalues()
            .min()
            > 0.0
}

/// Property 1, for one case. Cases the solver refuses, or whose κε exceeds 10⁻³
/// (where the reference itself is not accurate to a few ε), are skipped here:
/// property 2 covers them.
fn check_accuracy<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> Result<(), TestCaseError> {
    let Ok(s) = solve_lyapunov_report(a, q) else {
        return Ok(());
    };
    if s.condition * EPS > 1e-3 {
        return Ok(());
    }
    prop_assert!(
        is_spd(&s.p),
        "P is not exactly symmetric and positive definite"
    );
    let (error, kappa) = relative_error(a, q, &s.p);
    // The condition estimate is the reference's κ (both are ‖H‖-based; they
    // differ by the solvers' errors in H, a few κε relative).
    prop_assert!(
        (s.condition - kappa).abs() <= 1e-2 * kappa,
        "condition estimate {:e}, reference {kappa:e}",
        s.condition
    );
    prop_assert!(
        error <= s.error_bound + 4.0 * EPS,
        "error {error:e} above the solver's own bound {:e}",
        s.error_bound
    );
    let tolerance = accuracy_tolerance(s.condition);
    prop_assert!(
        error <= tolerance,
        "relative error {error:e} > {tolerance:e} at κ = {:e}",
        s.condition
    );
    Ok(())
}

/// Property 2, for one case.
fn check_spd_or_error<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> Result<(), TestCaseError> {
    match solve_lyapunov_report(a, q) {
        Ok(s) => {
            prop_assert!(is_spd(&s.p), "an Ok with a P that is not SPD: {:?}", s.p);
            prop_assert!(s.error_bound <= f64::EPSILON.sqrt());
            if s.condition * EPS <= 1e-3 {
                let (error, _) = relative_error(a, q, &s.p);
                prop_assert!(
                    error <= s.error_bound + 4.0 * EPS,
                    "error {error:e} > bound"
                );
            }
        }
        // SingularLyapunov: an eigenvalue −δ so close to 0 that the Schur form has
        // an exact zero on its diagonal.
        Err(Error::IllConditionedLyapunov { .. })
        | Err(Error::NotHurwitz { .. })
        | Err(Error::NotPositiveDefinite { name: "P", .. })
        | Err(Error::SingularLyapunov { .. }) => {}
        Err(e) => return Err(TestCaseError::fail(format!("unexpected error {e}"))),
    }
    Ok(())
}

macro_rules! for_sizes {
    ($($module:ident => $n:literal),* $(,)?) => {$(
        mod $module {
            use super::*;
            proptest! {
                #![proptest_config(ProptestConfig { cases: CASES, ..ProptestConfig::default() })]

                #[test]
                fn accurate_on_non_normal_and_nearly_marginal_a(
                    a in hard_hurwitz::<$n>(9.0), q in weight::<$n>()
                ) {
                    check_accuracy(&a, &q)?;
                }

                #[test]
                fn spd_or_a_typed_error_never_an_indefinite_ok(
                    a in hard_hurwitz::<$n>(21.0), q in weight::<$n>()
                ) {
                    check_spd_or_error(&a, &q)?;
                }
            }
        }
    )*};
}

for_sizes!(n2 => 2, n3 => 3, n4 => 4, n5 => 5, n6 => 6);

// ---------------------------------------------------------------------------
// Counts and negative controls
// ---------------------------------------------------------------------------

/// `count` cases of `strategy` from a fixed seed.
fn samples<S: Strategy>(strategy: S, count: usize) -> Vec<S::Value> {
    let mut runner = TestRunner::deterministic();
    (0..count)
        .map(|_| strategy.new_tree(&mut runner).unwrap().current())
        .collect()
}

fn hard_cases<const N: usize>(
    reach: f64,
    count: usize,
) -> Vec<(SMatrix<f64, N, N>, SMatrix<f64, N, N>)> {
    samples((hard_hurwitz::<N>(reach), weight::<N>()), count)
}

/// What happened to one case, for the counts.
#[derive(Debug, Default)]
struct Counts {
    cases: usize,
    accepted: usize,
    /// Accepted with κε ≤ 10⁻³ and compared with the reference.
    compared: usize,
    /// Of those, within [`accuracy_tolerance`].
    accurate: usize,
    ill_conditioned: usize,
    not_hurwitz: usize,
    p_not_spd: usize,
    singular: usize,
    indefinite_ok: usize,
    /// Cases where the solver without its checks returns a P that is not SPD.
    unchecked_indefinite: usize,
    /// The largest relative error among the accepted, compared cases.
    worst_error: f64,
}

fn count<const N: usize>(c: &mut Counts, cases: &[(SMatrix<f64, N, N>, SMatrix<f64, N, N>)]) {
    for (a, q) in cases {
        c.cases += 1;
        if let Some(s) = solve_lyapunov_unchecked(a, q, true, EPS) {
            if !is_spd(&s.p) {
                c.unchecked_indefinite += 1;
            }
        }
        match solve_lyapunov_report(a, q) {
            Ok(s) => {
                c.accepted += 1;
                if !is_spd(&s.p) {
                    c.indefinite_ok += 1;
                }
                if s.condition * EPS <= 1e-3 {
                    c.compared += 1;
                    let (error, _) = relative_error(a, q, &s.p);
                    c.worst_error = c.worst_error.max(error);
                    if error <= accuracy_tolerance(s.condition) {
                        c.accurate += 1;
                    }
                }
            }
            Err(Error::IllConditionedLyapunov { .. }) => c.ill_conditioned += 1,
            Err(Error::NotHurwitz { .. }) => c.not_hurwitz += 1,
            Err(Error::NotPositiveDefinite { name: "P", .. }) => c.p_not_spd += 1,
            Err(Error::SingularLyapunov { .. }) => c.singular += 1,
            Err(e) => panic!("unexpected error {e}"),
        }
    }
}

#[test]
fn solver_counts_on_hard_inputs() {
    let mut c = Counts::default();
    count(&mut c, &hard_cases::<2>(21.0, 100));
    count(&mut c, &hard_cases::<3>(21.0, 100));
    count(&mut c, &hard_cases::<4>(21.0, 100));
    println!("{c:#?}");
    assert_eq!(c.cases, 300);
    // No P that is not SPD is ever returned…
    assert_eq!(c.indefinite_ok, 0);
    // …although the same solver without its checks produces 55 (the negative
    // control of property 2).
    assert_eq!(c.unchecked_indefinite, 55);
    assert_eq!(c.accurate, c.compared);
    assert!(c.worst_error <= f64::EPSILON.sqrt(), "{:e}", c.worst_error);
    assert_eq!(
        (
            c.accepted,
            c.compared,
            c.ill_conditioned,
            c.not_hurwitz,
            c.p_not_spd,
            c.singular
        ),
        (184, 156, 111, 4, 0, 1)
    );
}

/// The cases of property 1 (N = 3) that the solver accepts with 10⁴ ≤ κ and
/// κε ≤ 10⁻³: there the unrefined error (≈ κε) and the refined one
/// (≈ ε + (κε)²) are far apart.
fn moderately_hard() -> Vec<(SMatrix<f64, 3, 3>, SMatrix<f64, 3, 3>, f64)> {
    hard_cases::<3>(9.0, 200)
        .into_iter()
        .filter_map(|(a, q)| {
            let s = solve_lyapunov_report(&a, &q).ok()?;
            (s.condition >= 1e4 && s.condition * EPS <= 1e-3).then_some((a, q, s.condition))
        })
        .collect()
}

#[test]
fn accuracy_check_rejects_the_solver_without_refinement() {
    let cases = moderately_hard();
    let mut caught = 0;
    for (a, q, condition) in &cases {
        let refined = solve_lyapunov_unchecked(a, q, true, EPS).unwrap();
        assert!(relative_error(a, q, &refined.p).0 <= accuracy_tolerance(*condition));
        let unrefined = solve_lyapunov_unchecked(a, q, false, EPS).unwrap();
        if relative_error(a, q, &unrefined.p).0 > accuracy_tolerance(*condition) {
            caught += 1;
        }
    }
    println!(
        "without refinement: {caught} of {} cases fail the accuracy bound",
        cases.len()
    );
    assert!(cases.len() >= 50, "too few cases: {}", cases.len());
    assert!(
        4 * caught >= 3 * cases.len(),
        "only {caught} of {} caught",
        cases.len()
    );
}

#[test]
fn accuracy_check_rejects_a_qr_iteration_stopped_early() {
    // Deflating a subdiagonal entry once it is below 1e-6 of its neighbours,
    // instead of ε, stops the Francis iteration after fewer sweeps and leaves a
    // Schur form that is off by up to 1e-6·‖A‖.
    let cases = moderately_hard();
    let (mut caught, mut caught_refined) = (0, 0);
    for (a, q, condition) in &cases {
        let tolerance = accuracy_tolerance(*condition);
        let early = solve_lyapunov_unchecked(a, q, false, 1e-6).unwrap();
        if relative_error(a, q, &early.p).0 > tolerance {
            caught += 1;
        }
        let early_refined = solve_lyapunov_unchecked(a, q, true, 1e-6).unwrap();
        if relative_error(a, q, &early_refined.p).0 > tolerance {
            caught_refined += 1;
        }
    }
    println!(
        "QR stopped early: {caught} of {} fail the accuracy bound, {caught_refined} with refinement",
        cases.len()
    );
    assert!(cases.len() >= 50, "too few cases: {}", cases.len());
    assert!(
        4 * caught >= 3 * cases.len(),
        "only {caught} of {} caught",
        cases.len()
    );
    // Refinement repairs most of the damage (its residual is that of the true A),
    // but not all of it: the bound still sees a fifth of these.
    assert!(
        5 * caught_refined >= cases.len(),
        "only {caught_refined} caught with refinement"
    );
}

#[test]
fn the_identifier_propagates_an_ill_conditioned_lyapunov_equation() {
    use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    // A Jordan-like block with coupling 1e8, turned by 30°: see solve_lyapunov's doc.
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let r = nalgebra::Matrix2::new(c, -s, s, c);
    let a_m = r * nalgebra::Matrix2::new(-1.0, 1e8, 0.0, -1.0) * r.transpose();
    let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0)).unwrap();
    let law = Lyapunov::new(AdaptationGain::scalar(1.0).unwrap());
    let err = SeriesParallel::builder(a_m, par, law).build().unwrap_err();
    assert!(
        matches!(err, Error::IllConditionedLyapunov { name: "A_m", .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("too ill-conditioned"), "{err}");
}
