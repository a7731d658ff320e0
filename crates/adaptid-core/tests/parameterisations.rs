//! Every parameterisation's structured products agree with its dense regressor
//! and with the matrices it reports: known(x, u) + Φ(x, u)θ = A(θ)x + B(θ)u.

use adaptid_core::param::Entry;
use adaptid_core::{Affine, FullAB, FullMatrix, Masked, Parameterisation};
use approx::assert_relative_eq;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

const N: usize = 3;
const M: usize = 2;

fn vector<const K: usize>() -> impl Strategy<Value = SVector<f64, K>> {
    proptest::collection::vec(-10.0..10.0f64, K).prop_map(|v| SVector::from_column_slice(&v))
}

fn matrix<const R: usize, const C: usize>() -> impl Strategy<Value = SMatrix<f64, R, C>> {
    proptest::collection::vec(-10.0..10.0f64, R * C).prop_map(|v| SMatrix::from_column_slice(&v))
}

fn check<Par: Parameterisation<f64, N, M, P>, const P: usize>(
    par: &Par,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    theta: &SVector<f64, P>,
    v: &SVector<f64, N>,
) {
    let phi = par.regressor(x, u);
    assert_relative_eq!(
        par.apply(x, u, theta),
        phi * theta,
        epsilon = 1e-12,
        max_relative = 1e-12
    );
    assert_relative_eq!(
        par.apply_transpose(x, u, v),
        phi.tr_mul(v),
        epsilon = 1e-12,
        max_relative = 1e-12
    );
    let (a, b) = par.matrices(theta);
    assert_relative_eq!(
        par.known(x, u) + par.apply(x, u, theta),
        a * x + b * u,
        epsilon = 1e-10,
        max_relative = 1e-12
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn full_matrix(b in matrix::<N, M>(), x in vector::<N>(), u in vector::<M>(), theta in vector::<9>(), v in vector::<N>()) {
        let par = FullMatrix::<f64, N, M, 9>::new(b).unwrap();
        check(&par, &x, &u, &theta, &v);
        prop_assert_eq!(FullMatrix::<f64, N, M, 9>::encode(&par.matrices(&theta).0), theta);
    }

    #[test]
    fn full_a_and_b(x in vector::<N>(), u in vector::<M>(), theta in vector::<15>(), v in vector::<N>()) {
        let par = FullAB::<f64, N, M, 15>::new();
        check(&par, &x, &u, &theta, &v);
        let (a, b) = par.matrices(&theta);
        prop_assert_eq!(FullAB::<f64, N, M, 15>::encode(&a, &b), theta);
    }

    #[test]
    fn masked(a0 in matrix::<N, N>(), b0 in matrix::<N, M>(), x in vector::<N>(), u in vector::<M>(), theta in vector::<4>(), v in vector::<N>()) {
        let par = Masked::<f64, N, M, 4>::new(a0, b0, [Entry::A(1, 0), Entry::A(2, 2), Entry::B(0, 1), Entry::A(0, 2)]).unwrap();
        check(&par, &x, &u, &theta, &v);
        let (a, b) = par.matrices(&theta);
        prop_assert_eq!(par.encode(&a, &b), theta);
        // the entries not listed keep their known values
        prop_assert_eq!(a[(0, 0)], a0[(0, 0)]);
        prop_assert_eq!(b[(1, 1)], b0[(1, 1)]);
    }

    #[test]
    fn affine(a0 in matrix::<N, N>(), b0 in matrix::<N, M>(), a1 in matrix::<N, N>(), a2 in matrix::<N, N>(), b1 in matrix::<N, M>(), x in vector::<N>(), u in vector::<M>(), theta in vector::<2>(), v in vector::<N>()) {
        let par = Affine::new(a0, b0, [a1, a2], [b1, SMatrix::zeros()]).unwrap();
        check(&par, &x, &u, &theta, &v);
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
