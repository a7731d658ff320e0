//! Every parameterisation's structured products agree with its dense regressor
//! and with the matrices it reports, at random data and random sizes, for all
//! four parameterisations (`Masked` with random distinct entries, `Affine` with
//! random directions; see `common::forms`).
//!
//! **Property** ([`check`]): at random x, u, θ, v (entries uniform in
//! [−10, 10)), with Φ = `regressor(x, u)` and (A₀, B₀) = `matrices(0)`,
//! 1. `apply(x, u, θ)` = Φθ,
//! 2. `apply_transpose(x, u, v)` = Φᵀv,
//! 3. `known(x, u)` = A₀x + B₀u,
//! 4. column k of Φ = (A(eₖ) − A₀)x + (B(eₖ) − B₀)u (Φ is what `matrices` says),
//! 5. `known(x, u) + apply(x, u, θ)` = A(θ)x + B(θ)u,
//!
//! each to a relative 1e-13 of the sum of the absolute values of the products
//! involved (a sum of at most P + N + M products rounds to ≲ 30·2⁻⁵³ of that).
//!
//! **Negative control** (`the_check_detects_each_index_shift`): a
//! parameterisation with one index shifted by one (in `apply`, `apply_transpose`,
//! the regressor's columns or `matrices`, see `common::forms::Shifted`) fails
//! the check at every one of 64 random points, for `Masked` and `Affine`.

mod common;

use adaptid_core::param::Entry;
use adaptid_core::{Affine, FullAB, FullMatrix, Masked, Parameterisation};
use common::forms::{self, abs_regressor, Form, Shifted, Slip};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{TestCaseError, TestRunner};

const N: usize = 3;
const M: usize = 2;

/// Relative tolerance of the five identities (see the header).
const RTOL: f64 = 1e-13;

fn vector<const K: usize>() -> impl Strategy<Value = SVector<f64, K>> {
    common::vector::<K>(-10.0, 10.0)
}

fn matrix<const R: usize, const C: usize>() -> impl Strategy<Value = SMatrix<f64, R, C>> {
    common::matrix::<R, C>(-10.0, 10.0)
}

/// |a − b|∞ ≤ RTOL·max(scale), with the name of the identity on failure.
fn close<const R: usize>(
    what: &str,
    a: &SVector<f64, R>,
    b: &SVector<f64, R>,
    scale: &SVector<f64, R>,
) -> Result<(), TestCaseError> {
    let (diff, tol) = ((a - b).amax(), RTOL * scale.amax());
    prop_assert!(
        diff <= tol,
        "{what}: {a:?} vs {b:?}, |Δ|∞ = {diff:e} > {tol:e}"
    );
    Ok(())
}

/// The five identities of the header at one point.
fn check<Par, const N: usize, const M: usize, const P: usize>(
    par: &Par,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    theta: &SVector<f64, P>,
    v: &SVector<f64, N>,
) -> Result<(), TestCaseError>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    let phi = par.regressor(x, u);
    let phi_abs = abs_regressor(par, x, u);
    let (a0, b0) = par.matrices(&SVector::zeros());
    let known_abs = a0.abs() * x.abs() + b0.abs() * u.abs();
    let applied_abs = phi_abs * theta.abs();
    close(
        "apply = Φθ",
        &par.apply(x, u, theta),
        &(phi * theta),
        &applied_abs,
    )?;
    close(
        "apply_transpose = Φᵀv",
        &par.apply_transpose(x, u, v),
        &phi.tr_mul(v),
        &phi_abs.tr_mul(&v.abs()),
    )?;
    close(
        "known = A₀x + B₀u",
        &par.known(x, u),
        &(a0 * x + b0 * u),
        &known_abs,
    )?;
    for k in 0..P {
        let (ak, bk) = par.matrices(&SVector::from_fn(|i, _| if i == k { 1.0 } else { 0.0 }));
        let column = (ak - a0) * x + (bk - b0) * u;
        let scale = (ak.abs() + a0.abs()) * x.abs() + (bk.abs() + b0.abs()) * u.abs();
        close(
            &format!("column {k} of Φ = (A(eₖ) − A₀)x + (B(eₖ) − B₀)u"),
            &phi.column(k).into_owned(),
            &column,
            &scale,
        )?;
    }
    let (a, b) = par.matrices(theta);
    close(
        "known + apply = A(θ)x + B(θ)u",
        &(par.known(x, u) + par.apply(x, u, theta)),
        &(a * x + b * u),
        &(known_abs * 2.0 + applied_abs * 2.0),
    )?;
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn full_matrix(b in matrix::<N, M>(), x in vector::<N>(), u in vector::<M>(), theta in vector::<9>(), v in vector::<N>()) {
        let par = FullMatrix::<f64, N, M, 9>::new(b).unwrap();
        check(&par, &x, &u, &theta, &v)?;
        prop_assert_eq!(FullMatrix::<f64, N, M, 9>::encode(&par.matrices(&theta).0), theta);
    }

    #[test]
    fn full_a_and_b(x in vector::<N>(), u in vector::<M>(), theta in vector::<15>(), v in vector::<N>()) {
        let par = FullAB::<f64, N, M, 15>::new();
        check(&par, &x, &u, &theta, &v)?;
        let (a, b) = par.matrices(&theta);
        prop_assert_eq!(FullAB::<f64, N, M, 15>::encode(&a, &b), theta);
    }

    #[test]
    fn masked(a0 in matrix::<N, N>(), b0 in matrix::<N, M>(), x in vector::<N>(), u in vector::<M>(), theta in vector::<4>(), v in vector::<N>()) {
        let par = Masked::<f64, N, M, 4>::new(a0, b0, [Entry::A(1, 0), Entry::A(2, 2), Entry::B(0, 1), Entry::A(0, 2)]).unwrap();
        check(&par, &x, &u, &theta, &v)?;
        let (a, b) = par.matrices(&theta);
        prop_assert_eq!(par.encode(&a, &b), theta);
        // the entries not listed keep their known values
        prop_assert_eq!(a[(0, 0)], a0[(0, 0)]);
        prop_assert_eq!(b[(1, 1)], b0[(1, 1)]);
    }

    #[test]
    fn affine(a0 in matrix::<N, N>(), b0 in matrix::<N, M>(), a1 in matrix::<N, N>(), a2 in matrix::<N, N>(), b1 in matrix::<N, M>(), x in vector::<N>(), u in vector::<M>(), theta in vector::<2>(), v in vector::<N>()) {
        let par = Affine::new(a0, b0, [a1, a2], [b1, SMatrix::zeros()]).unwrap();
        check(&par, &x, &u, &theta, &v)?;
    }
}

/// The property at random sizes: one module per (form, N, M, P), the form's
/// structure (masked entries, affine directions) and the plant it is built
/// around drawn at random.
macro_rules! for_forms {
    ($($module:ident => ($form:ident, N = $n:literal, M = $m:literal, P = $p:literal)),* $(,)?) => {$(
        mod $module {
            use super::*;
            const N: usize = $n;
            const M: usize = $m;
            const P: usize = $p;

            proptest! {
                #![proptest_config(ProptestConfig::with_cases(64))]

                #[test]
                fn structured_products_agree_with_the_regressor_and_matrices(
                    form in forms::$form::<N, M, P>(),
                    (a, b) in (matrix::<N, N>(), matrix::<N, M>()),
                    (x, u, theta, v) in (vector::<N>(), vector::<M>(), vector::<P>(), vector::<N>()),
                ) {
                    let (par, theta0) = form.build(&a, &b);
                    check(&par, &x, &u, &theta, &v)?;
                    // build's θ reproduces the plant it was built around
                    let (a1, b1) = par.matrices(&theta0);
                    prop_assert!((a1 - a).amax() <= 1e-12 * (1.0 + a.amax()) && (b1 - b).amax() <= 1e-12 * (1.0 + b.amax()));
                }
            }
        }
    )*};
}

for_forms!(
    full_matrix_n1 => (full_matrix, N = 1, M = 1, P = 1),
    full_matrix_n2 => (full_matrix, N = 2, M = 1, P = 4),
    full_matrix_n4 => (full_matrix, N = 4, M = 3, P = 16),
    full_ab_n1 => (full_ab, N = 1, M = 1, P = 2),
    full_ab_n2 => (full_ab, N = 2, M = 1, P = 6),
    full_ab_n4 => (full_ab, N = 4, M = 3, P = 28),
    masked_n2 => (masked, N = 2, M = 1, P = 3),
    masked_n3 => (masked, N = 3, M = 2, P = 5),
    masked_n3_all => (masked, N = 3, M = 2, P = 15),
    masked_n4 => (masked, N = 4, M = 3, P = 10),
    affine_n1 => (affine, N = 1, M = 1, P = 2),
    affine_n2 => (affine, N = 2, M = 1, P = 3),
    affine_n3 => (affine, N = 3, M = 2, P = 4),
    affine_n4 => (affine, N = 4, M = 3, P = 6),
);

/// `count` values of `strategy` from a fixed seed.
fn samples<S: Strategy>(strategy: S, count: usize) -> Vec<S::Value> {
    let mut runner = TestRunner::deterministic();
    (0..count)
        .map(|_| strategy.new_tree(&mut runner).unwrap().current())
        .collect()
}

#[test]
fn the_check_detects_each_index_shift() {
    type Point = (
        SMatrix<f64, N, N>,
        SMatrix<f64, N, M>,
        SVector<f64, N>,
        SVector<f64, M>,
        SVector<f64, 5>,
        SVector<f64, N>,
    );
    let points: Vec<Point> = samples(
        (matrix(), matrix(), vector(), vector(), vector(), vector()),
        64,
    );
    let masked = samples(forms::masked::<N, M, 5>(), 64);
    let affine = samples(forms::affine::<N, M, 5>(), 64);
    for slip in [
        Slip::Apply,
        Slip::Transpose,
        Slip::Regressor,
        Slip::Matrices,
    ] {
        for (k, (a, b, x, u, theta, v)) in points.iter().enumerate() {
            let (m, _) = masked[k].build(a, b);
            let (f, _) = affine[k].build(a, b);
            // the real ones pass at these points, the shifted ones do not
            assert!(check(&m, x, u, theta, v).is_ok());
            assert!(check(&f, x, u, theta, v).is_ok());
            let m = Shifted { inner: m, slip };
            let f = Shifted { inner: f, slip };
            assert!(
                check(&m, x, u, theta, v).is_err(),
                "Masked with {slip:?} shifted passed at {:?}",
                masked[k]
            );
            assert!(
                check(&f, x, u, theta, v).is_err(),
                "Affine with {slip:?} shifted passed at {:?}",
                affine[k]
            );
        }
    }
}

#[test]
fn masked_rejects_bad_entries() {
    let (a0, b0) = (SMatrix::<f64, N, N>::zeros(), SMatrix::<f64, N, M>::zeros());
    let out_of_range = Masked::<f64, N, M, 1>::new(a0, b0, [Entry::B(0, 2)]).unwrap_err();
    assert_eq!(
        out_of_range,
        adaptid_core::Error::InvalidEntry {
            index: 0,
            reason: "outside the matrix"
        }
    );
    let twice = Masked::<f64, N, M, 2>::new(a0, b0, [Entry::A(0, 0), Entry::A(0, 0)]).unwrap_err();
    assert_eq!(
        twice,
        adaptid_core::Error::InvalidEntry {
            index: 1,
            reason: "listed twice"
        }
    );
}
