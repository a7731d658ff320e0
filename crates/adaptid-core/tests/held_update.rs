//! The held online update's reduced path (docs/theory.md §10) against the
//! full-state path it replaces: `SeriesParallel::update` with x and u held
//! integrates x̂ and Φθ̂ for the Lyapunov laws; run through an integrator that
//! does not declare itself explicit Runge–Kutta, the same update takes the
//! full state (x̂, θ̂) as before. Both are public paths of the same code, so
//! the comparison is the old arithmetic against the new.
//!
//! The tolerances: the two paths form the same RK4 combination of the same
//! stage rates, but in a different order (θ̂ + Σ bᵢh·ΓΦᵀPεᵢ against
//! θ̂ + ΓΦᵀ(Σ bᵢh·Pεᵢ), and Φ(θ̂ + a·k) against Φθ̂ + a·ΦΓΦᵀPε), so an update
//! differs by a few roundings of the quantities it adds: a few ε·|θ̂| on θ̂
//! and a few ε·(|x̂| + |x|) on x̂. The error dynamics are stable (V̇ ≤ 0,
//! theory §2), so such differences do not grow but add up at worst linearly
//! over K updates: the bound is K·c·ε·scale, with c = 4 roundings per update.

use adaptid_core::param::{Entry, Gram};
use adaptid_core::scalar::constant;
use adaptid_core::testing::Unguarded;
use adaptid_core::*;
use nalgebra::{Matrix4, Matrix4x2, SMatrix, SVector, Vector2, Vector4};

/// An integrator that forwards to `I` but does not declare itself explicit
/// Runge–Kutta: the held update then takes the full-state path.
#[derive(Debug, Clone, Copy, Default)]
struct FullState<I>(I);

impl<T: Scalar, I: Integrator<T>> Integrator<T> for FullState<I> {
    fn order(&self) -> u32 {
        self.0.order()
    }
    fn stages(&self) -> usize {
        self.0.stages()
    }
    fn stability_radius(&self) -> Option<f64> {
        self.0.stability_radius()
    }
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        self.0.step(f, t, y, h)
    }
}

/// Rk4 that records the type of the state it was asked to advance.
#[derive(Debug, Default)]
struct Recording(Vec<&'static str>);

impl<T: Scalar> Integrator<T> for Recording {
    fn order(&self) -> u32 {
        4
    }
    fn stages(&self) -> usize {
        4
    }
    fn stability_radius(&self) -> Option<f64> {
        Integrator::<T>::stability_radius(&Rk4)
    }
    const EXPLICIT_RUNGE_KUTTA: bool = true;
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        self.0.push(std::any::type_name::<S>());
        Rk4.step(f, t, y, h)
    }
}

/// A small xorshift generator: reproducible "random" plants without a dependency.
struct Rng(u64);

impl Rng {
    /// Uniform in [−1, 1).
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    fn matrix<const R: usize, const C: usize>(&mut self, scale: f64) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|_, _| scale * self.next())
    }
}

/// The gyroscope's A (4.2) with the paper's rounded values (theory §1, §6).
fn gyroscope() -> (Matrix4<f64>, Matrix4x2<f64>) {
    let (wx2, wy2, wxy, dxx, dyy, dxy, omega) = (355.3, 532.9, 70.99, 0.01, 0.01, 0.002, 0.1);
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        -wx2, -dxx, -wxy, -(dxy - 2.0 * omega),
        0.0, 0.0, 0.0, 1.0,
        -wxy, -(dxy + 2.0 * omega), -wy2, -dyy,
    );
    let b = Matrix4x2::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    (a, b)
}

/// Largest |a − b| over two estimate histories' entries, and the largest |a|.
fn worst<T: Scalar, const K: usize>(a: &SVector<T, K>, b: &SVector<T, K>) -> (f64, f64) {
    let d = (a - b).amax();
    (scalar::to_f64(d), scalar::to_f64(a.amax()))
}

/// Runs `updates` held updates of `reduced` (Rk4) and `full` (the same
/// identifier through [`FullState`]) from the sample stream `sample(k)` at
/// step `dt`, and checks after every update that θ̂ and x̂ agree within
/// `4·k·ε·scale` (module docs). Returns the largest difference seen, in units
/// of ε·max|θ̂|, over all updates, divided by the update count (the per-update
/// rounding actually accumulated).
fn agree<T, Par, Law, const N: usize, const M: usize, const P: usize>(
    mut reduced: SeriesParallel<T, Par, Law, N, M, P>,
    sample: impl Fn(usize) -> (SVector<f64, N>, SVector<f64, M>),
    dt: f64,
    updates: usize,
) -> f64
where
    T: Scalar,
    Par: Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> + Clone,
    Law: AdaptiveLaw<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> + Clone,
    Law::State: Clone,
{
    let mut full = reduced.clone();
    // approx's default epsilon of f32 and f64 is their machine epsilon
    let eps = scalar::to_f64(T::default_epsilon());
    let dt: T = constant(dt);
    let mut rate: f64 = 0.0;
    for k in 1..=updates {
        let (x, u) = sample(k);
        let (x, u) = (x.map(constant::<T>), u.map(constant::<T>));
        reduced.update(&mut Rk4, &x, &u, dt).unwrap();
        full.update(&mut FullState(Rk4), &x, &u, dt).unwrap();
        let (d_theta, theta) = worst(full.estimate(), reduced.estimate());
        let (d_x, x_hat) = worst(&full.state().x_hat, &reduced.state().x_hat);
        let x_scale = x_hat + scalar::to_f64(x.amax());
        let bound = 4.0 * k as f64 * eps;
        assert!(
            d_theta <= bound * theta.max(1.0),
            "θ̂ differs by {d_theta:e} after {k} updates (|θ̂| {theta:e})"
        );
        assert!(
            d_x <= bound * x_scale.max(1.0),
            "x̂ differs by {d_x:e} after {k} updates (scale {x_scale:e})"
        );
        rate = rate.max(d_theta / (eps * theta.max(1.0)) / k as f64);
    }
    assert_eq!(reduced.time(), full.time());
    rate
}

/// The gyroscope identifier of the online_update bench: full-matrix form,
/// P = 16, A_m = −20 I, P = 100 I, Γ = I, Â(0) = 0.9 A.
fn gyroscope_identifier<T: Scalar>(
) -> SeriesParallel<T, FullMatrix<T, 4, 2, 16>, Lyapunov<T, 16>, 4, 2, 16> {
    let (a, b) = gyroscope();
    SeriesParallel::builder(
        Matrix4::identity() * constant::<T>(-20.0),
        FullMatrix::new(b.map(constant::<T>)).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(T::one()).unwrap()),
    )
    .p(Matrix4::identity() * constant::<T>(100.0))
    .initial_estimate(FullMatrix::<T, 4, 2, 16>::encode(
        &(a * 0.9).map(constant::<T>),
    ))
    .build()
    .unwrap()
}

/// Samples of the gyroscope's size under the paper's forcing u = (400 sin 2t,
/// 400 sin 10t), with an x of the bench's magnitude that moves with it.
fn gyroscope_samples(dt: f64) -> impl Fn(usize) -> (Vector4<f64>, Vector2<f64>) {
    move |k| {
        let t = k as f64 * dt;
        let x = Vector4::new(
            0.3 * (18.0 * t).sin(),
            -1.2 * (18.0 * t).cos(),
            0.1 * (23.0 * t).sin(),
            4.0 * (23.0 * t + 0.5).cos(),
        );
        (
            x,
            Vector2::new(400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin()),
        )
    }
}

#[test]
fn gyroscope_reduced_update_matches_the_full_state_in_f64_and_f32() {
    // 5000 updates at the bench's dt = 1e-4, then 2000 at dt = 1e-2 (half a
    // time unit each: the estimate moves by whole units).
    let per_update_f64 = agree(
        gyroscope_identifier::<f64>(),
        gyroscope_samples(1e-4),
        1e-4,
        5000,
    );
    let per_update_f32 = agree(
        gyroscope_identifier::<f32>(),
        gyroscope_samples(1e-4),
        1e-4,
        5000,
    );
    let fast_f64 = agree(
        gyroscope_identifier::<f64>(),
        gyroscope_samples(1e-2),
        1e-2,
        2000,
    );
    let fast_f32 = agree(
        gyroscope_identifier::<f32>(),
        gyroscope_samples(1e-2),
        1e-2,
        2000,
    );
    println!(
        "largest difference per update, in ε·|θ̂|: f64 {per_update_f64:.3}, f32 {per_update_f32:.3}; \
         at dt = 1e-2: f64 {fast_f64:.3}, f32 {fast_f32:.3}"
    );
}

#[test]
fn the_first_update_agrees_to_a_few_roundings() {
    // One update from the bench's sample: θ̂ differs by at most 2 roundings of
    // |θ̂| (the final sum is rounded once on each path) plus the rounding of
    // the increment, which is 1e-4 of |θ̂| here.
    let x = Vector4::new(0.3, -1.2, 0.1, 4.0);
    let u = Vector2::new(120.0, -80.0);
    let mut reduced = gyroscope_identifier::<f64>();
    let mut full = reduced.clone();
    reduced.update(&mut Rk4, &x, &u, 1e-4).unwrap();
    full.update(&mut FullState(Rk4), &x, &u, 1e-4).unwrap();
    for (a, b) in reduced.estimate().iter().zip(full.estimate().iter()) {
        assert!(
            (a - b).abs() <= 2.0 * f64::EPSILON * a.abs().max(b.abs()),
            "{a} vs {b}"
        );
    }
    // x̂ (from 0): 4 roundings of the largest term it sums, |x| ≤ 4.
    for (a, b) in reduced.state().x_hat.iter().zip(full.state().x_hat.iter()) {
        assert!((a - b).abs() <= 4.0 * f64::EPSILON * 4.0, "{a} vs {b}");
    }
    // and the update moved θ̂: the comparison is not of two unchanged states
    assert_ne!(reduced.estimate(), gyroscope_identifier::<f64>().estimate());
}

#[test]
fn the_update_takes_the_reduced_path_only_where_it_is_valid() {
    let x = Vector4::new(0.3, -1.2, 0.1, 4.0);
    let u = Vector2::new(120.0, -80.0);
    let mut recording = Recording::default();
    gyroscope_identifier::<f64>()
        .update(&mut recording, &x, &u, 1e-4)
        .unwrap();
    assert!(
        !recording.0[0].contains("IdentifierState"),
        "{}",
        recording.0[0]
    );
    // The interpolated update moves x over the step: Φ is not constant, the
    // full state is integrated.
    let mut recording = Recording::default();
    gyroscope_identifier::<f64>()
        .update_interpolated(&mut recording, (&x, &u), (&(x * 1.01), &u), 1e-4)
        .unwrap();
    assert!(
        recording.0[0].contains("IdentifierState"),
        "{}",
        recording.0[0]
    );
    // A law with internal states has no such form.
    let (_, b) = gyroscope();
    let mut filtered = SeriesParallel::builder(
        Matrix4::identity() * -20.0,
        FullMatrix::<f64, 4, 2, 16>::new(b).unwrap(),
        NormalisedGradient::new(AdaptationGain::scalar(1.0).unwrap(), 1.0, 1.0).unwrap(),
    )
    .build()
    .unwrap();
    let mut recording = Recording::default();
    filtered.update(&mut recording, &x, &u, 1e-4).unwrap();
    assert!(
        recording.0[0].contains("IdentifierState"),
        "{}",
        recording.0[0]
    );
}

/// A Hurwitz A_m of size N: −3 I plus a random part of norm below 3·0.4.
fn random_a_m<const N: usize>(rng: &mut Rng) -> SMatrix<f64, N, N> {
    SMatrix::<f64, N, N>::identity() * -3.0 + rng.matrix::<N, N>(0.4)
}

/// A stream of samples of size (N, M): sums of two random sinusoids per entry.
fn random_samples<const N: usize, const M: usize>(
    rng: &mut Rng,
    dt: f64,
) -> impl Fn(usize) -> (SVector<f64, N>, SVector<f64, M>) {
    let (ax, wx, px) = (
        rng.matrix::<N, 2>(2.0),
        rng.matrix::<N, 2>(5.0),
        rng.matrix::<N, 2>(3.0),
    );
    let (au, wu, pu) = (
        rng.matrix::<M, 2>(3.0),
        rng.matrix::<M, 2>(5.0),
        rng.matrix::<M, 2>(3.0),
    );
    move |k| {
        let t = k as f64 * dt;
        (
            SVector::from_fn(|i, _| {
                (0..2)
                    .map(|j| ax[(i, j)] * (wx[(i, j)] * t + px[(i, j)]).sin())
                    .sum()
            }),
            SVector::from_fn(|i, _| {
                (0..2)
                    .map(|j| au[(i, j)] * (wu[(i, j)] * t + pu[(i, j)]).sin())
                    .sum()
            }),
        )
    }
}

#[test]
fn random_plants_of_another_size_agree_for_every_parameterisation_and_gain() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let dt = 1e-2;
    for _ in 0..3 {
        // FullAB (3 states, 2 inputs, P = 15), the normalised law, a diagonal Γ.
        let gains = SVector::<f64, 15>::from_fn(|_, _| 2.0 + rng.next());
        let id = SeriesParallel::builder(
            random_a_m::<3>(&mut rng),
            FullAB::<f64, 3, 2, 15>::new(),
            NormalisedLyapunov::new(AdaptationGain::diagonal(gains).unwrap(), 0.05).unwrap(),
        )
        .initial_estimate(rng.matrix::<15, 1>(2.0))
        .build()
        .unwrap();
        agree(id, random_samples::<3, 2>(&mut rng, dt), dt, 500);

        // Masked (5 unknown entries), the Lyapunov law, Γ = γI.
        let entries = [
            Entry::A(0, 1),
            Entry::A(1, 1),
            Entry::A(2, 0),
            Entry::B(1, 0),
            Entry::B(2, 1),
        ];
        let par = Masked::<f64, 3, 2, 5>::new(rng.matrix(1.0), rng.matrix(1.0), entries).unwrap();
        let id = SeriesParallel::builder(
            random_a_m::<3>(&mut rng),
            par,
            Lyapunov::new(AdaptationGain::scalar(3.0).unwrap()),
        )
        .initial_estimate(rng.matrix::<5, 1>(1.0))
        .build()
        .unwrap();
        agree(id, random_samples::<3, 2>(&mut rng, dt), dt, 500);

        // Affine (P = 4, dense Φ), a full Γ.
        let (a0, b0) = (rng.matrix::<3, 3>(1.0), rng.matrix::<3, 2>(1.0));
        let dirs_a = [(); 4].map(|_| rng.matrix::<3, 3>(1.0));
        let dirs_b = [(); 4].map(|_| rng.matrix::<3, 2>(1.0));
        let r = rng.matrix::<4, 4>(0.5);
        let gamma = r * r.transpose() + SMatrix::<f64, 4, 4>::identity();
        let id = SeriesParallel::builder(
            random_a_m::<3>(&mut rng),
            Affine::new(a0, b0, dirs_a, dirs_b).unwrap(),
            Lyapunov::new(AdaptationGain::full(gamma).unwrap()),
        )
        .build()
        .unwrap();
        agree(id, random_samples::<3, 2>(&mut rng, dt), dt, 500);

        // FullMatrix with a full Γ: the dense Gram fallback; in f32 as well.
        let r = rng.matrix::<9, 9>(0.3);
        let gamma = r * r.transpose() + SMatrix::<f64, 9, 9>::identity();
        let a_m = random_a_m::<3>(&mut rng);
        let b = rng.matrix::<3, 2>(1.0);
        let samples = random_samples::<3, 2>(&mut rng, dt);
        let id = SeriesParallel::builder(
            a_m,
            FullMatrix::<f64, 3, 2, 9>::new(b).unwrap(),
            Lyapunov::new(AdaptationGain::full(gamma).unwrap()),
        )
        .build()
        .unwrap();
        agree(id, &samples, dt, 500);
        let id = SeriesParallel::builder(
            a_m.map(|v| v as f32),
            FullMatrix::<f32, 3, 2, 9>::new(b.map(|v| v as f32)).unwrap(),
            Lyapunov::new(AdaptationGain::full(gamma.map(|v| v as f32)).unwrap()),
        )
        .build()
        .unwrap();
        agree(id, &samples, dt, 500);
    }
}

#[test]
fn every_gram_form_is_phi_gamma_phi_transpose() {
    let mut rng = Rng(7);
    let (x, u) = (rng.matrix::<3, 1>(2.0), rng.matrix::<2, 1>(2.0));
    let check = |g: Gram<f64, nalgebra::Const<3>>,
                 phi: SMatrix<f64, 3, 15>,
                 gamma: SMatrix<f64, 15, 15>| {
        let want = phi * gamma * phi.transpose();
        assert!(
            (g.to_matrix() - want).amax() <= 1e-13 * want.amax(),
            "{g:?}"
        );
    };
    let par = FullAB::<f64, 3, 2, 15>::new();
    let d = SVector::<f64, 15>::from_fn(|_, _| 2.0 + rng.next());
    let r = rng.matrix::<15, 15>(0.3);
    let full = r * r.transpose() + SMatrix::<f64, 15, 15>::identity();
    for gain in [
        AdaptationGain::scalar(2.5).unwrap(),
        AdaptationGain::diagonal(d).unwrap(),
        AdaptationGain::full(full).unwrap(),
    ] {
        let g = par.gram(&x, &u, &gain);
        match (&gain, &g) {
            (AdaptationGain::Scalar(_), Gram::Scalar(_))
            | (AdaptationGain::Diagonal(_), Gram::Diagonal(_))
            | (AdaptationGain::Full { .. }, Gram::Dense(_)) => {}
            other => panic!("unexpected form {other:?}"),
        }
        check(g, par.regressor(&x, &u), gain.to_matrix());
    }
}

#[test]
fn sub_stepped_and_refused_samples_behave_alike_on_both_paths() {
    // Γ = 10⁴ makes dt = 1e-2 beyond RK4's limit: the sample is split, on both
    // paths alike.
    let (a, b) = gyroscope();
    let build = |gamma: f64, bound: Option<f64>| {
        let builder = SeriesParallel::builder(
            Matrix4::identity() * -20.0,
            FullMatrix::<f64, 4, 2, 16>::new(b).unwrap(),
            Lyapunov::new(AdaptationGain::scalar(gamma).unwrap()),
        )
        .p(Matrix4::identity() * 100.0)
        .initial_estimate(FullMatrix::<f64, 4, 2, 16>::encode(&(a * 0.9)));
        match bound {
            Some(bound) => builder.estimate_bound(bound),
            None => builder.without_estimate_bound(),
        }
        .build()
        .unwrap()
    };
    let x = Vector4::new(0.3, -1.2, 0.1, 4.0);
    let u = Vector2::new(120.0, -80.0);
    let id = build(1e4, None);
    assert!(id.stable_step(&Rk4, &x, &u).unwrap() < 1e-2 / 10.0);
    agree(id, gyroscope_samples(1e-2), 1e-2, 200);

    // A divergence bound just above |θ̂(0)|: both refuse the same sample with
    // the same error, and leave the state as it was.
    let mut reduced = build(1e4, Some(500.0));
    let mut full = reduced.clone();
    let kept = *reduced.state();
    let e1 = reduced.update(&mut Rk4, &(x * 10.0), &u, 1e-2).unwrap_err();
    let e2 = full
        .update(&mut FullState(Rk4), &(x * 10.0), &u, 1e-2)
        .unwrap_err();
    assert!(matches!(e1, Error::EstimateDiverged { .. }), "{e1:?}");
    assert!(matches!(e2, Error::EstimateDiverged { .. }), "{e2:?}");
    assert_eq!((reduced.state(), reduced.time()), (&kept, 0.0));
    assert_eq!(full.state(), &kept);

    // A sample that overflows the state, past the guard: `Diverged` on both
    // paths, without a bound and with one (which a non-finite θ̂ fails).
    let huge = x * 1e200;
    for bound in [None, Some(1e300)] {
        let mut reduced = build(1.0, bound);
        let mut full = reduced.clone();
        let kept = *reduced.state();
        let e1 = reduced
            .update(&mut Unguarded(Rk4), &huge, &u, 1e-2)
            .unwrap_err();
        let e2 = full
            .update(&mut FullState(Unguarded(Rk4)), &huge, &u, 1e-2)
            .unwrap_err();
        assert!(matches!(e1, Error::Diverged { .. }), "{e1:?}");
        assert!(matches!(e2, Error::Diverged { .. }), "{e2:?}");
        assert_eq!(reduced.state(), &kept);
    }
}
