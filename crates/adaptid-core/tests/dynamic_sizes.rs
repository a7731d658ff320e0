//! The framework at sizes known only at run time (nalgebra's `Dyn`), against
//! its static twin (`Const<…>`): the maths is written once over `Dim`, so on
//! the same data the dynamic objects must give the static numbers, to the bit
//! wherever both evaluate the same operations in the same order (every
//! entry-wise loop, and nalgebra's matrix–vector products, which take the
//! same column-by-column path at both sizes).
//!
//! Beyond the static sizes, the identities of `tests/parameterisations.rs`
//! (structured products against the dense regressor) are checked at 17 states
//! and 5 inputs.

use adaptid_core::law::AdaptationGain;
use adaptid_core::param::{self, Entry, Gram};
use adaptid_core::Parameterisation;
use nalgebra::{Const, DMatrix, DVector, Dim, Dyn, SMatrix, SVector};

const N: usize = 3;
const M: usize = 2;

/// Deterministic entries in [−1, 1) from a 64-bit LCG.
fn values(seed: u64, count: usize) -> Vec<f64> {
    let mut state = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
    (0..count)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

fn dmatrix(r: usize, c: usize, seed: u64) -> DMatrix<f64> {
    DMatrix::from_column_slice(r, c, &values(seed, r * c))
}

fn dvector(r: usize, seed: u64) -> DVector<f64> {
    DVector::from_column_slice(&values(seed, r))
}

fn fixed<const R: usize, const C: usize>(m: &DMatrix<f64>) -> SMatrix<f64, R, C> {
    SMatrix::from_column_slice(m.as_slice())
}

fn fixed_vector<const R: usize>(v: &DVector<f64>) -> SVector<f64, R> {
    SVector::from_column_slice(v.as_slice())
}

/// Every product of the trait, at one point, static against dynamic: the
/// same entries in the same order.
fn same_numbers<S, D, const P: usize>(fixed_par: &S, dynamic: &D, seed: u64)
where
    S: Parameterisation<f64, Const<N>, Const<M>, Const<P>>,
    D: Parameterisation<f64, Dyn, Dyn, Dyn>,
{
    let (x, u, theta, v) = (
        dvector(N, seed),
        dvector(M, seed + 1),
        dvector(P, seed + 2),
        dvector(N, seed + 3),
    );
    let (xs, us, ts, vs) = (
        fixed_vector::<N>(&x),
        fixed_vector::<M>(&u),
        fixed_vector::<P>(&theta),
        fixed_vector::<N>(&v),
    );
    let (n, m, p) = dynamic.shape();
    assert_eq!((n.value(), m.value(), p.value()), (N, M, P));
    assert_eq!(
        fixed_par.known(&xs, &us).as_slice(),
        dynamic.known(&x, &u).as_slice()
    );
    assert_eq!(
        fixed_par.regressor(&xs, &us).as_slice(),
        dynamic.regressor(&x, &u).as_slice()
    );
    assert_eq!(
        fixed_par.apply(&xs, &us, &ts).as_slice(),
        dynamic.apply(&x, &u, &theta).as_slice()
    );
    assert_eq!(
        fixed_par.apply_transpose(&xs, &us, &vs).as_slice(),
        dynamic.apply_transpose(&x, &u, &v).as_slice()
    );
    assert_eq!(
        fixed_par.regressor_norm_squared(&xs, &us),
        dynamic.regressor_norm_squared(&x, &u)
    );
    let (a, b) = fixed_par.matrices(&ts);
    let (ad, bd) = dynamic.matrices(&theta);
    assert_eq!((a.as_slice(), b.as_slice()), (ad.as_slice(), bd.as_slice()));
    // The three forms of Γ, and the form of G each gives.
    let diagonal = dvector(P, seed + 4).map(|g| 1.5 + g);
    let root = dmatrix(P, P, seed + 5);
    let full = &root * root.transpose() + DMatrix::identity(P, P);
    let gains = [
        (
            AdaptationGain::<f64, Const<P>>::scalar(2.5).unwrap(),
            AdaptationGain::<f64, Dyn>::scalar(2.5).unwrap(),
        ),
        (
            AdaptationGain::diagonal(fixed_vector::<P>(&diagonal)).unwrap(),
            AdaptationGain::diagonal(diagonal.clone()).unwrap(),
        ),
        (
            AdaptationGain::full(fixed::<P, P>(&full)).unwrap(),
            AdaptationGain::full(full.clone()).unwrap(),
        ),
    ];
    for (gs, gd) in &gains {
        assert_eq!(gs.apply(&ts).as_slice(), gd.apply(&theta).as_slice());
        let (g, h) = (fixed_par.gram(&xs, &us, gs), dynamic.gram(&x, &u, gd));
        match (&g, &h) {
            (Gram::Scalar(a), Gram::Scalar(b)) => assert_eq!(a, b),
            (Gram::Diagonal(a), Gram::Diagonal(b)) => assert_eq!(a.as_slice(), b.as_slice()),
            (Gram::Dense(a), Gram::Dense(b)) => assert_eq!(a.as_slice(), b.as_slice()),
            _ => panic!("the forms differ: {g:?} and {h:?}"),
        }
        assert_eq!(g.to_matrix().as_slice(), h.to_matrix_of(Dyn(N)).as_slice());
    }
}

#[test]
fn every_parameterisation_gives_the_static_numbers_at_run_time_sizes() {
    for seed in [1, 20, 300] {
        let b = dmatrix(N, M, seed);
        same_numbers::<_, _, 9>(
            &adaptid_core::FullMatrix::<f64, N, M, 9>::new(fixed::<N, M>(&b)).unwrap(),
            &param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(b.clone()).unwrap(),
            seed,
        );
        same_numbers::<_, _, 15>(
            &adaptid_core::FullAB::<f64, N, M, 15>::new(),
            &param::FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(N), Dyn(M)).unwrap(),
            seed,
        );
        let (a0, b0) = (dmatrix(N, N, seed + 10), dmatrix(N, M, seed + 11));
        let entries = [
            Entry::A(2, 0),
            Entry::B(1, 1),
            Entry::A(0, 2),
            Entry::B(2, 0),
        ];
        same_numbers::<_, _, 4>(
            &adaptid_core::Masked::<f64, N, M, 4>::new(
                fixed::<N, N>(&a0),
                fixed::<N, M>(&b0),
                entries,
            )
            .unwrap(),
            &param::Masked::<f64, Dyn, Dyn, Dyn>::from_entries(a0.clone(), b0.clone(), &entries)
                .unwrap(),
            seed,
        );
        let a: Vec<DMatrix<f64>> = (0..2).map(|k| dmatrix(N, N, seed + 20 + k)).collect();
        let bs: Vec<DMatrix<f64>> = (0..2).map(|k| dmatrix(N, M, seed + 30 + k)).collect();
        same_numbers::<_, _, 2>(
            &adaptid_core::Affine::new(
                fixed::<N, N>(&a0),
                fixed::<N, M>(&b0),
                [fixed::<N, N>(&a[0]), fixed::<N, N>(&a[1])],
                [fixed::<N, M>(&bs[0]), fixed::<N, M>(&bs[1])],
            )
            .unwrap(),
            &param::Affine::<f64, Dyn, Dyn, Dyn>::from_directions(a0, b0, &a, &bs).unwrap(),
            seed,
        );
    }
}

/// At 17 states and 5 inputs (P = 374 for A and B), each structured product
/// equals the dense regressor's, to 1e-13 of the sum of the absolute values
/// of its terms (as in `tests/parameterisations.rs`), and the scalar Gram
/// form is ΦΓΦᵀ.
#[test]
fn structured_products_hold_beyond_the_static_sizes() {
    let (n, m) = (17, 5);
    let par = param::FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(n), Dyn(m)).unwrap();
    let p = par.shape().2.value();
    assert_eq!(p, n * n + n * m);
    let (x, u, theta, v) = (dvector(n, 7), dvector(m, 8), dvector(p, 9), dvector(n, 10));
    let phi = par.regressor(&x, &u);
    let scale = phi.abs() * theta.abs();
    let diff = (par.apply(&x, &u, &theta) - &phi * &theta).amax();
    assert!(diff <= 1e-13 * scale.amax(), "apply: {diff:e}");
    let scale = phi.transpose().abs() * v.abs();
    let diff = (par.apply_transpose(&x, &u, &v) - phi.transpose() * &v).amax();
    assert!(diff <= 1e-13 * scale.amax(), "apply_transpose: {diff:e}");
    let g = par.gram(&x, &u, &AdaptationGain::<f64, Dyn>::scalar(3.0).unwrap());
    let dense = &phi * phi.transpose() * 3.0;
    let diff = (g.to_matrix_of(Dyn(n)) - &dense).amax();
    assert!(diff <= 1e-13 * dense.amax(), "gram: {diff:e}");
    let (a, b) = par.matrices(&theta);
    let direct = &a * &x + &b * &u;
    assert!((par.apply(&x, &u, &theta) - direct).amax() <= 1e-13 * scale.amax().max(1.0));
}

/// Sizes a dynamic parameterisation cannot have are refused with the sizes
/// in the error, where the static types refuse them at compile time.
#[test]
fn dynamic_sizes_are_checked() {
    use adaptid_core::Error;
    let mismatch = |r: Result<(), Error>| matches!(r, Err(Error::DimensionMismatch { .. }));
    assert!(mismatch(
        param::Masked::<f64, Dyn, Dyn, Dyn>::from_entries(
            DMatrix::zeros(3, 2),
            DMatrix::zeros(3, 1),
            &[Entry::A(0, 0)]
        )
        .map(|_| ())
    ));
    assert!(mismatch(
        param::Affine::<f64, Dyn, Dyn, Dyn>::from_directions(
            DMatrix::zeros(2, 2),
            DMatrix::zeros(2, 1),
            &[DMatrix::zeros(2, 2)],
            &[]
        )
        .map(|_| ())
    ));
    assert!(mismatch(
        param::Affine::<f64, Dyn, Dyn, Dyn>::from_directions(
            DMatrix::zeros(2, 2),
            DMatrix::zeros(2, 1),
            &[DMatrix::zeros(3, 3)],
            &[DMatrix::zeros(2, 1)]
        )
        .map(|_| ())
    ));
    assert!(mismatch(
        param::Affine::<f64, Dyn, Dyn, Dyn>::from_directions(
            DMatrix::zeros(2, 2),
            DMatrix::zeros(2, 1),
            &[DMatrix::zeros(2, 2)],
            &[DMatrix::zeros(2, 2)]
        )
        .map(|_| ())
    ));
    assert!(mismatch(
        adaptid_core::FullMatrix::<f64, 2, 1, 3>::new(nalgebra::Matrix2x1::zeros()).map(|_| ())
    ));
}

/// A 3-state, 2-input plant with every entry of A and B unknown, sampled
/// along an exciting input: (x, u) at t = k·dt.
fn samples(count: usize, dt: f64) -> Vec<(DVector<f64>, DVector<f64>)> {
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, -2.0, -1.0, 0.5, 0.0, -0.5, -2.0]);
    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.5, 0.5]);
    let mut x = DVector::from_column_slice(&[0.5, -0.2, 0.1]);
    (0..count)
        .map(|k| {
            let t = k as f64 * dt;
            let u =
                DVector::from_column_slice(&[(1.3 * t).sin() + (3.1 * t).cos(), (2.2 * t).sin()]);
            let out = (x.clone(), u.clone());
            // explicit midpoint with the input held: the data, not the test's subject
            let k1 = &a * &x + &b * &u;
            let mid = &x + &k1 * (dt / 2.0);
            x += (&a * mid + &b * &u) * dt;
            out
        })
        .collect()
}

/// The online identifier at run-time sizes takes the static identifier's
/// steps: over 2 000 held RK4 updates of the plant above, θ̂ at `Dyn` equals
/// θ̂ at `Const<…>` to the bit for the Lyapunov laws (whose every operation
/// is entry-wise or a matrix–vector product) and with a box projection, and
/// to 1e-12 relative for least squares, whose ΓΦᵀ is a matrix product that
/// nalgebra may block differently on the heap.
#[test]
fn the_online_identifier_takes_the_same_steps_at_run_time_sizes() {
    use adaptid_core::identifier;
    use adaptid_core::{robust::Modified, Rk4};
    const P: usize = 15;
    let data = samples(2000, 0.01);
    let a_m = -3.0 * DMatrix::<f64>::identity(N, N);
    let a_m_fixed = fixed::<N, N>(&a_m);
    // Macros rather than closures: each law is a different type.
    macro_rules! run_fixed {
        ($id:expr $(,)?) => {{
            let mut id = $id;
            for (x, u) in &data {
                id.update(&mut Rk4, &fixed_vector::<N>(x), &fixed_vector::<M>(u), 0.01)
                    .unwrap();
            }
            DVector::from_column_slice(id.estimate().as_slice())
        }};
    }
    macro_rules! run_dynamic {
        ($id:expr $(,)?) => {{
            let mut id = $id;
            for (x, u) in &data {
                id.update(&mut Rk4, x, u, 0.01).unwrap();
            }
            id.estimate().clone()
        }};
    }
    let par_fixed = adaptid_core::FullAB::<f64, N, M, P>::new();
    let par_dynamic = param::FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(N), Dyn(M)).unwrap();

    let fixed_lyap = adaptid_core::Lyapunov::new(AdaptationGain::scalar(5.0).unwrap());
    let dynamic_lyap =
        adaptid_core::law::Lyapunov::<f64, Dyn>::new(AdaptationGain::scalar(5.0).unwrap());
    let s =
        run_fixed!(
            identifier::SeriesParallel::builder(a_m_fixed, par_fixed, fixed_lyap.clone())
                .build()
                .unwrap(),
        );
    let d = run_dynamic!(identifier::SeriesParallel::builder(
        a_m.clone(),
        par_dynamic,
        dynamic_lyap.clone()
    )
    .build()
    .unwrap(),);
    assert_eq!(s.as_slice(), d.as_slice());
    assert!(s.amax() > 0.1, "the estimate moved: {s}");

    let (lo, hi) = (
        DVector::from_element(P, -1.5),
        DVector::from_element(P, 1.5),
    );
    let s = run_fixed!(identifier::SeriesParallel::builder(
        a_m_fixed,
        par_fixed,
        Modified::new(
            fixed_lyap,
            adaptid_core::BoxProjection::new(fixed_vector::<P>(&lo), fixed_vector::<P>(&hi))
                .unwrap(),
        ),
    )
    .build()
    .unwrap(),);
    let d = run_dynamic!(identifier::SeriesParallel::builder(
        a_m.clone(),
        par_dynamic,
        Modified::new(
            dynamic_lyap,
            adaptid_core::robust::BoxProjection::<f64, Dyn>::new(lo, hi).unwrap(),
        ),
    )
    .build()
    .unwrap(),);
    assert_eq!(s.as_slice(), d.as_slice());

    let gamma0 = DMatrix::<f64>::identity(P, P) * 20.0;
    let s = run_fixed!(identifier::SeriesParallel::builder(
        a_m_fixed,
        par_fixed,
        adaptid_core::LeastSquares::new(fixed::<P, P>(&gamma0), 2.0, 0.1).unwrap(),
    )
    .build()
    .unwrap(),);
    let d = run_dynamic!(identifier::SeriesParallel::builder(
        a_m,
        par_dynamic,
        adaptid_core::filtered::LeastSquares::<f64, Dyn>::new(gamma0, 2.0, 0.1).unwrap(),
    )
    .build()
    .unwrap(),);
    let scale = s.amax();
    assert!((&s - &d).amax() <= 1e-12 * scale, "{s} vs {d}");
}

/// The outlier check at run-time sizes flags the samples its static twin
/// flags, with the same robust scale: a stream of 300 innovations with a
/// gross value every 37th sample in one component.
#[test]
fn the_outlier_check_flags_the_same_samples_at_run_time_sizes() {
    use adaptid_core::outlier::InnovationCheck;
    let mut fixed_check = InnovationCheck::<f64, Const<N>>::new(6.0).unwrap();
    let mut dynamic_check = InnovationCheck::<f64, Dyn>::with_states(6.0, Dyn(N)).unwrap();
    let mut flagged = 0;
    for k in 0..300 {
        let mut eps = dvector(N, 1000 + k);
        if k % 37 == 36 {
            eps[k as usize % N] = 50.0;
        }
        let a = fixed_check.push(&fixed_vector::<N>(&eps));
        let b = dynamic_check.push(&eps);
        assert_eq!(a, b, "sample {k}");
        flagged += usize::from(a.is_some());
    }
    // every gross value once the 64-sample window is full: 37·2 − 1 = 73 on
    assert_eq!(flagged, (73..300).filter(|k| k % 37 == 36).count());
}

/// Intervals from a covariance, and the prior box's bounds, at run-time
/// sizes equal the static ones.
#[test]
fn intervals_and_prior_bounds_are_the_same_at_run_time_sizes() {
    use adaptid_core::confidence::{Confidence, PriorBox};
    let estimate = dvector(N, 40);
    let root = dmatrix(N, N, 41);
    let covariance = &root * root.transpose() * 1e-3;
    let d = Confidence::<Dyn>::student(estimate.clone(), covariance.clone(), 0.95, 12.0).unwrap();
    let s = Confidence::<Const<N>>::student(
        fixed_vector::<N>(&estimate),
        fixed::<N, N>(&covariance),
        0.95,
        12.0,
    )
    .unwrap();
    for i in 0..N {
        assert_eq!(d.interval(i).unwrap(), s.interval(i).unwrap());
    }
    assert!(d.interval(N).is_err());
    let gamma0 = DMatrix::<f64>::identity(N, N) * 4.0;
    let half = DVector::from_element(N, 0.5);
    let gamma = &covariance * 100.0 + DMatrix::identity(N, N);
    let dp = PriorBox::<Dyn>::new(gamma0.clone(), half.clone()).unwrap();
    let sp = PriorBox::<Const<N>>::new(fixed::<N, N>(&gamma0), fixed_vector::<N>(&half)).unwrap();
    for i in 0..N {
        assert_eq!(
            dp.interval(&estimate, &gamma, i).unwrap(),
            sp.interval(&fixed_vector::<N>(&estimate), &fixed::<N, N>(&gamma), i)
                .unwrap()
        );
    }
}

/// The jackknife beside the identifier at run-time sizes: the same blocks,
/// and the same intervals to 1e-12 relative (ΦᵀΦ is a matrix product, which
/// nalgebra may block differently on the heap), from the samples of the
/// 3-state plant with every entry of A and B unknown.
#[test]
fn the_block_jackknife_gives_the_same_intervals_at_run_time_sizes() {
    use adaptid_core::confidence::BlockConfidence;
    const P: usize = 15;
    let data = samples(2000, 0.01);
    let mut fixed_blocks =
        BlockConfidence::new(adaptid_core::FullAB::<f64, N, M, P>::new(), 2.0, 0.01, 1.0).unwrap();
    let mut dynamic_blocks = BlockConfidence::new(
        param::FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(N), Dyn(M)).unwrap(),
        2.0,
        0.01,
        1.0,
    )
    .unwrap();
    for (k, (x, u)) in data.iter().enumerate() {
        let t = 0.01 * k as f64;
        fixed_blocks
            .push(t, &fixed_vector::<N>(x), &fixed_vector::<M>(u))
            .unwrap();
        dynamic_blocks.push(t, x, u).unwrap();
    }
    assert_eq!(fixed_blocks.block_count(), dynamic_blocks.block_count());
    assert_eq!(fixed_blocks.block_count(), 20);
    let theta = dvector(P, 50);
    let s = fixed_blocks
        .regression(&fixed_vector::<P>(&theta), 0.95)
        .unwrap();
    let d = dynamic_blocks.regression(&theta, 0.95).unwrap();
    for i in 0..P {
        let (a, b) = (s.interval(i).unwrap(), d.interval(i).unwrap());
        assert!((a.centre - b.centre).abs() <= 1e-12 * a.centre.abs().max(1.0));
        assert!(
            (a.half_width - b.half_width).abs() <= 1e-12 * a.half_width,
            "{i}: {} vs {}",
            a.half_width,
            b.half_width
        );
    }
}

/// At run-time sizes a sample or a state of another size is a located error
/// (where nalgebra would panic on the product), and the identifier is left
/// as it was.
#[test]
fn samples_and_states_of_another_size_are_refused_at_run_time_sizes() {
    use adaptid_core::{identifier, Error, Rk4};
    let par = param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::zeros(3, 1)).unwrap();
    let law = adaptid_core::law::Lyapunov::<f64, Dyn>::new(AdaptationGain::scalar(1.0).unwrap());
    let mut id = identifier::SeriesParallel::builder(-DMatrix::identity(3, 3), par, law)
        .build()
        .unwrap();
    let (x, u) = (DVector::from_element(3, 0.5), DVector::from_element(1, 1.0));
    id.update(&mut Rk4, &x, &u, 0.01).unwrap();
    let before = id.state().clone();
    let short = DVector::from_element(2, 0.5);
    assert!(matches!(
        id.update(&mut Rk4, &short, &u, 0.01),
        Err(Error::DimensionMismatch {
            name: "x",
            expected: 3,
            found: 2
        })
    ));
    assert!(matches!(
        id.update(&mut Rk4, &x, &DVector::zeros(2), 0.01),
        Err(Error::DimensionMismatch {
            name: "u",
            expected: 1,
            found: 2
        })
    ));
    assert!(matches!(
        id.update_interpolated(&mut Rk4, (&x, &u), (&short, &u), 0.01),
        Err(Error::DimensionMismatch { name: "x₁", .. })
    ));
    let mut wrong = before.clone();
    wrong.theta_hat = DVector::zeros(4);
    assert!(matches!(
        id.set_state(wrong),
        Err(Error::DimensionMismatch {
            name: "θ̂",
            expected: 9,
            found: 4
        })
    ));
    assert_eq!(id.state(), &before);
}

/// A least-squares state with as many components but another shape (an
/// 8 × 2 Γ where the law has a 4 × 4 one, filters of swapped lengths) is
/// refused by `set_state`, which compares each part's rows and columns: with
/// counts alone it was taken, and the next update panicked in a product.
#[test]
fn a_law_state_of_another_shape_is_refused_by_set_state() {
    use adaptid_core::{filtered, identifier, Error, Rk4};
    let par = param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::zeros(2, 1)).unwrap();
    let ls = filtered::LeastSquares::<f64, Dyn>::new(DMatrix::identity(4, 4), 1.0, 1.0).unwrap();
    let mut id = identifier::SeriesParallel::builder(-DMatrix::identity(2, 2), par, ls)
        .build()
        .unwrap();
    let (x, u) = (DVector::from_element(2, 0.5), DVector::from_element(1, 1.0));
    id.update(&mut Rk4, &x, &u, 0.01).unwrap();
    let before = id.state().clone();
    let mut wide = before.clone();
    wide.law.gamma = DMatrix::identity(8, 2);
    assert!(matches!(
        id.set_state(wide),
        Err(Error::DimensionMismatch {
            expected: 4,
            found: 8,
            ..
        })
    ));
    let mut swapped = before.clone();
    swapped.law.filter.xi = DVector::zeros(1);
    swapped.law.filter.eta = DVector::zeros(2);
    assert!(matches!(
        id.set_state(swapped),
        Err(Error::DimensionMismatch {
            expected: 2,
            found: 1,
            ..
        })
    ));
    assert_eq!(id.state(), &before);
    // The state it had is taken back, and the run goes on from it.
    id.set_state(before).unwrap();
    id.update(&mut Rk4, &x, &u, 0.01).unwrap();
}

/// A law whose own buffers do not fit θ (a diagonal gain, a least-squares
/// Γ₀, a projection's bounds of another size) is refused when the
/// identifier is built, not at its first step.
#[test]
fn laws_that_do_not_fit_theta_are_refused_at_build() {
    use adaptid_core::{filtered, identifier, law, robust, Error};
    let par = || param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::zeros(2, 1)).unwrap();
    let a_m = || -DMatrix::<f64>::identity(2, 2);
    let mismatch = |r: Result<(), Error>| matches!(r, Err(Error::DimensionMismatch { .. }));
    let diagonal = law::Lyapunov::<f64, Dyn>::new(
        AdaptationGain::diagonal(DVector::from_element(3, 1.0)).unwrap(),
    );
    assert!(mismatch(
        identifier::SeriesParallel::builder(a_m(), par(), diagonal)
            .build()
            .map(|_| ())
    ));
    let ls = filtered::LeastSquares::<f64, Dyn>::new(DMatrix::identity(5, 5), 1.0, 1.0).unwrap();
    assert!(mismatch(
        identifier::SeriesParallel::builder(a_m(), par(), ls)
            .build()
            .map(|_| ())
    ));
    let boxed = robust::Modified::new(
        law::Lyapunov::<f64, Dyn>::new(AdaptationGain::scalar(1.0).unwrap()),
        robust::BoxProjection::<f64, Dyn>::new(
            DVector::from_element(3, -1.0),
            DVector::from_element(3, 1.0),
        )
        .unwrap(),
    );
    assert!(mismatch(
        identifier::SeriesParallel::builder(a_m(), par(), boxed)
            .build()
            .map(|_| ())
    ));
    // The same laws at θ's size build.
    let fits = robust::Modified::new(
        law::Lyapunov::<f64, Dyn>::new(
            AdaptationGain::diagonal(DVector::from_element(4, 1.0)).unwrap(),
        ),
        robust::BoxProjection::<f64, Dyn>::new(
            DVector::from_element(4, -1.0),
            DVector::from_element(4, 1.0),
        )
        .unwrap(),
    );
    assert!(identifier::SeriesParallel::builder(a_m(), par(), fits)
        .build()
        .is_ok());
}

/// The plant of [`samples`] as (A, B).
fn plant_matrices() -> (DMatrix<f64>, DMatrix<f64>) {
    (
        DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, -2.0, -1.0, 0.5, 0.0, -0.5, -2.0]),
        DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.5, 0.5]),
    )
}

/// u(t) of two sinusoids per channel, at either size.
fn input(t: f64) -> [f64; 2] {
    [(1.3 * t).sin() + (3.1 * t).cos(), (2.2 * t).sin()]
}

/// Both simulators at run-time sizes take the static simulators' steps: the
/// joint run (plant and identifier integrated together, by RK4 and by the
/// adaptive DOPRI5 and RODAS4, which reads the joint state by components)
/// and the sampled run with white noise end at the same θ̂, the same plant
/// state and the same number of steps. To the bit for the fixed step and
/// DOPRI5, whose every operation is entry-wise or a matrix–vector product;
/// to 1e-12 relative for RODAS4, whose LU factorisation is of a heap matrix
/// at both sizes but whose Jacobian columns go through the state's
/// components.
#[test]
fn both_simulators_take_the_same_steps_at_run_time_sizes() {
    use adaptid_core::noise::WhiteNoise;
    use adaptid_core::sampled::SampledSimulation;
    use adaptid_core::sim::Simulation;
    use adaptid_core::{identifier, law, plant, Dopri5, FixedStep, Rk4, Rodas4};
    const P: usize = 15;
    let (a, b) = plant_matrices();
    let x0 = DVector::from_column_slice(&[0.5, -0.2, 0.1]);
    let fixed_id = || {
        identifier::SeriesParallel::builder(
            -3.0 * SMatrix::<f64, N, N>::identity(),
            adaptid_core::FullAB::<f64, N, M, P>::new(),
            law::Lyapunov::new(AdaptationGain::scalar(4.0).unwrap()),
        )
        .build()
        .unwrap()
    };
    let dynamic_id = || {
        identifier::SeriesParallel::builder(
            -3.0 * DMatrix::<f64>::identity(N, N),
            param::FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(N), Dyn(M)).unwrap(),
            law::Lyapunov::<f64, Dyn>::new(AdaptationGain::scalar(4.0).unwrap()),
        )
        .build()
        .unwrap()
    };
    let fixed_plant = || plant::LinearPlant::new(fixed::<N, N>(&a), fixed::<N, M>(&b)).unwrap();
    let dynamic_plant = || plant::LinearPlant::new(a.clone(), b.clone()).unwrap();
    let fixed_u = |t: f64| SVector::<f64, M>::from(input(t));
    let dynamic_u = |t: f64| DVector::from_column_slice(&input(t));
    let close = |s: &[f64], d: &[f64], tol: f64, what: &str| {
        let scale = s.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-300);
        let worst = s
            .iter()
            .zip(d)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst <= tol * scale, "{what}: |Δ| = {worst:e} of {scale:e}");
    };
    macro_rules! joint {
        ($solver:expr, $tol:expr, $what:expr) => {{
            let s = Simulation::new(fixed_plant(), fixed_u, fixed_id())
                .solver($solver)
                .dt(0.01)
                .t_end(20.0)
                .initial_plant_state(fixed_vector::<N>(&x0))
                .run()
                .unwrap();
            let d = Simulation::new(dynamic_plant(), dynamic_u, dynamic_id())
                .solver($solver)
                .dt(0.01)
                .t_end(20.0)
                .initial_plant_state(x0.clone())
                .run()
                .unwrap();
            assert_eq!(s.statistics.steps, d.statistics.steps, $what);
            assert_eq!(s.trajectory.len(), d.trajectory.len(), $what);
            close(
                s.identifier.estimate().as_slice(),
                d.identifier.estimate().as_slice(),
                $tol,
                $what,
            );
            close(
                s.final_plant_state.as_slice(),
                d.final_plant_state.as_slice(),
                $tol,
                $what,
            );
            // And the run identified something: θ̂ has moved from zero.
            assert!(d.identifier.estimate().amax() > 0.1, $what);
        }};
    }
    joint!(FixedStep(Rk4), 0.0, "joint RK4");
    joint!(Dopri5::new(1e-8, 1e-10), 0.0, "joint DOPRI5");
    joint!(Rodas4::new(1e-6, 1e-9), 1e-12, "joint RODAS4");

    let sigma = DVector::from_column_slice(&[1e-3, 2e-3, 0.0]);
    let s = SampledSimulation::new(fixed_plant(), fixed_u, fixed_id())
        .noise(WhiteNoise::new(fixed_vector::<N>(&sigma), 7).unwrap())
        .dt(0.01)
        .t_end(20.0)
        .initial_plant_state(fixed_vector::<N>(&x0))
        .run()
        .unwrap();
    let d = SampledSimulation::new(dynamic_plant(), dynamic_u, dynamic_id())
        .noise(WhiteNoise::new(sigma.clone(), 7).unwrap())
        .dt(0.01)
        .t_end(20.0)
        .initial_plant_state(x0.clone())
        .run()
        .unwrap();
    assert_eq!(s.statistics.steps, d.statistics.steps);
    assert_eq!(
        s.final_measurement.as_slice(),
        d.final_measurement.as_slice()
    );
    assert_eq!(
        s.identifier.estimate().as_slice(),
        d.identifier.estimate().as_slice()
    );
}

/// At run-time sizes a simulation's parts of another size are refused before
/// the run (a static size cannot have them): a non-square A, a B of other
/// rows, an x(0), an excitation or a noise model of another length.
#[test]
fn simulation_parts_of_another_size_are_refused_at_run_time_sizes() {
    use adaptid_core::noise::WhiteNoise;
    use adaptid_core::sampled::SampledSimulation;
    use adaptid_core::sim::Simulation;
    use adaptid_core::{identifier, law, plant, Error};
    let mismatch = |r: Result<(), Error>| matches!(r, Err(Error::DimensionMismatch { .. }));
    let (a, b) = plant_matrices();
    assert!(mismatch(
        plant::LinearPlant::new(DMatrix::<f64>::zeros(3, 2), DMatrix::zeros(3, 2)).map(|_| ())
    ));
    assert!(mismatch(
        plant::LinearPlant::new(a.clone(), DMatrix::zeros(2, 2)).map(|_| ())
    ));
    let id = || {
        identifier::SeriesParallel::builder(
            -3.0 * DMatrix::<f64>::identity(N, N),
            param::FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(N), Dyn(M)).unwrap(),
            law::Lyapunov::<f64, Dyn>::new(AdaptationGain::scalar(4.0).unwrap()),
        )
        .build()
        .unwrap()
    };
    let plant = || plant::LinearPlant::new(a.clone(), b.clone()).unwrap();
    let u = |t: f64| DVector::from_column_slice(&input(t));
    let short_u = |t: f64| DVector::from_column_slice(&input(t)[..1]);
    assert!(mismatch(
        Simulation::new(plant(), u, id())
            .initial_plant_state(DVector::zeros(2))
            .run()
            .map(|_| ())
    ));
    assert!(mismatch(
        Simulation::new(plant(), short_u, id()).run().map(|_| ())
    ));
    assert!(mismatch(
        SampledSimulation::new(plant(), u, id())
            .noise(WhiteNoise::new(DVector::zeros(2), 1).unwrap())
            .initial_plant_state(DVector::zeros(3))
            .run()
            .map(|_| ())
    ));
    // A linear plant of other sizes than the identifier's is an error
    // naming the plant, not a panic in its product.
    let plant_of = |n: usize, m: usize| {
        plant::LinearPlant::new(DMatrix::zeros(n, n), DMatrix::zeros(n, m)).unwrap()
    };
    for (p, name) in [
        (plant_of(N + 1, M), "the plant's states"),
        (plant_of(N, M + 1), "the plant's inputs"),
    ] {
        assert!(matches!(
            Simulation::new(p.clone(), u, id()).run().map(|_| ()),
            Err(Error::DimensionMismatch { name: found, .. }) if found == name
        ));
        assert!(matches!(
            SampledSimulation::new(p, u, id())
                .noise(WhiteNoise::new(DVector::zeros(N), 1).unwrap())
                .run()
                .map(|_| ()),
            Err(Error::DimensionMismatch { name: found, .. }) if found == name
        ));
    }
}
