//! The online path allocates nothing: building an identifier (the Lyapunov solve
//! and every check) and advancing it sample by sample, in f64 and f32, with each
//! integrator, law and gain form (a box projection with a full Γ included),
//! including a rejected sample.
//!
//! A counting global allocator records every allocation made on the thread
//! that runs the measured closure (the test harness's own threads may allocate
//! at any time, and did: 4 allocations counted in one run out of many when
//! the counter was global). The file holds a single test: the counter is
//! one, and two tests measuring at once would count each other.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use adaptid_core::*;
use nalgebra::{Matrix4, Matrix4x2, SMatrix, Vector2, Vector4};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread is inside [`allocations`]: a `const` Cell, so
    /// reading it allocates nothing (the allocator itself reads it).
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Counts one allocation if the calling thread is being measured.
fn count() {
    if COUNTING.with(|c| c.get()) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made on this thread while running `f`.
fn allocations<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (ALLOCATIONS.load(Ordering::SeqCst) - before, r)
}

/// A gyroscope-like 4-state plant: two lightly damped, coupled oscillators.
fn plant_matrices<T: Scalar>() -> (Matrix4<T>, Matrix4x2<T>) {
    let c = |v: f64| -> T { scalar::constant(v) };
    let a = Matrix4::new(
        c(0.0),
        c(1.0),
        c(0.0),
        c(0.0),
        c(-1.2),
        c(-0.01),
        c(-0.05),
        c(-0.18),
        c(0.0),
        c(0.0),
        c(0.0),
        c(1.0),
        c(-0.05),
        c(0.22),
        c(-0.8),
        c(-0.02),
    );
    let b = Matrix4x2::new(
        c(0.0),
        c(0.0),
        c(1.0),
        c(0.0),
        c(0.0),
        c(0.0),
        c(0.0),
        c(1.0),
    );
    (a, b)
}

/// Builds an identifier and runs `samples` online updates with `integrator`,
/// interpolated and held, feeding it samples of the plant (simulated alongside
/// with the same integrator, also allocation-free); returns θ̂.
fn run_online<T, Law, I>(
    law: Law,
    mut integrator: I,
    samples: usize,
) -> Result<SMatrix<T, 16, 1>, Error>
where
    T: Scalar,
    Law: AdaptiveLaw<T, nalgebra::Const<4>, nalgebra::Const<2>, nalgebra::Const<16>>,
    I: Integrator<T>,
{
    let (a, b) = plant_matrices::<T>();
    let c = |v: f64| -> T { scalar::constant(v) };
    let mut id = SeriesParallel::builder(Matrix4::identity() * c(-20.0), FullMatrix::new(b)?, law)
        .q(Matrix4::identity() * c(2.0))
        .build()?;
    let dt = c(1e-3);
    let u_at = |t: T| Vector2::new((t * c(2.0)).sin() * c(4.0), (t * c(10.0)).sin() * c(4.0));
    let mut x = Vector4::new(c(0.1), c(0.0), c(-0.1), c(0.0));
    let mut t = T::zero();
    for k in 0..samples {
        let u0 = u_at(t);
        let x_next = integrator.step(&mut |s, y: &Vector4<T>| a * y + b * u_at(s), t, &x, dt);
        if k % 2 == 0 {
            id.update_interpolated(&mut integrator, (&x, &u0), (&x_next, &u_at(t + dt)), dt)?;
        } else {
            id.update(&mut integrator, &x, &u0, dt)?;
        }
        x = x_next;
        t += dt;
    }
    // A rejected sample is a typed error, and the error path allocates nothing either.
    let bad = Vector4::new(c(f64::NAN), T::zero(), T::zero(), T::zero());
    assert!(matches!(
        id.update(&mut integrator, &bad, &u_at(t), dt),
        Err(Error::NonFinite {
            name: "x",
            index: 0
        })
    ));
    Ok(*id.estimate())
}

#[test]
fn online_identification_allocates_nothing() {
    let gain64 = AdaptationGain::<f64, 16>::scalar(1.0).unwrap();
    let full64 = AdaptationGain::<f64, 16>::full(SMatrix::<f64, 16, 16>::identity() * 2.0).unwrap();
    let gain32 = AdaptationGain::<f32, 16>::diagonal(SMatrix::<f32, 16, 1>::repeat(1.5)).unwrap();
    let small_box =
        BoxProjection::new(SMatrix::<f64, 16, 1>::repeat(-0.05), SMatrix::repeat(0.05)).unwrap();
    let (count, results) = allocations(|| {
        [
            run_online(Lyapunov::new(gain64.clone()), Rk4, 2000).map(|t| t.norm()),
            run_online(Lyapunov::new(full64.clone()), Heun, 500).map(|t| t.norm()),
            run_online(
                NormalisedLyapunov::new(gain64.clone(), 0.1).unwrap(),
                Euler,
                500,
            )
            .map(|t| t.norm()),
            run_online(Lyapunov::new(gain32.clone()), Rk4, 2000).map(|t| f64::from(t.norm())),
            // A box small enough to be hit, with a full Γ: the active-set solve runs.
            run_online(
                Modified::new(Lyapunov::new(full64.clone()), small_box),
                Rk4,
                2000,
            )
            .map(|t| t.norm()),
        ]
    });
    for r in &results {
        // the runs did real work: θ̂ moved away from its zero start
        assert!(matches!(r, Ok(n) if *n > 1e-4), "{results:?}");
    }
    assert_eq!(count, 0, "the online path allocated {count} times");
    // The counter works: a heap allocation is seen.
    let (count, v) = allocations(|| std::hint::black_box(vec![1u8; 16]));
    assert!(count >= 1 && v.len() == 16);
    the_interpolated_update_at_run_time_sizes_allocates_nothing();
}

/// At run-time sizes (`Dyn`), once its buffers are made (the identifier's
/// build and its first sample), the interpolated update allocates nothing:
/// the Lyapunov laws with a scalar Γ, on the full-matrix and the full-(A, B)
/// forms, with each integrator, at a size within the kernels' unrolled
/// lengths (4 states) and beyond them (11). (A diagonal or full Γ's step
/// guard, tr ΦΓΦᵀ, still forms its vectors.)
fn the_interpolated_update_at_run_time_sizes_allocates_nothing() {
    use nalgebra::{DMatrix, DVector, Dyn};
    fn run<Par, Law, I>(par: Par, law: Law, mut integrator: I, n: usize, m: usize) -> (usize, f64)
    where
        Par: Parameterisation<f64, Dyn, Dyn, Dyn>,
        Law: AdaptiveLaw<f64, Dyn, Dyn, Dyn>,
        I: Integrator<f64>,
    {
        let mut id = identifier::SeriesParallel::builder(DMatrix::identity(n, n) * -5.0, par, law)
            .build()
            .unwrap();
        let samples: Vec<(DVector<f64>, DVector<f64>)> = (0..400)
            .map(|k| {
                let t = k as f64 * 1e-3;
                (
                    DVector::from_fn(n, |i, _| (t * (1.0 + i as f64)).sin()),
                    DVector::from_fn(m, |i, _| (t * (3.0 + i as f64)).cos()),
                )
            })
            .collect();
        let step = |id: &mut identifier::SeriesParallel<f64, Par, Law, Dyn, Dyn, Dyn>,
                    integrator: &mut I,
                    k: usize| {
            let (a, b) = (&samples[k], &samples[k + 1]);
            id.update_interpolated(integrator, (&a.0, &a.1), (&b.0, &b.1), 1e-3)
                .unwrap();
        };
        step(&mut id, &mut integrator, 0);
        let (count, ()) = allocations(|| {
            for k in 1..samples.len() - 1 {
                step(&mut id, &mut integrator, k);
            }
        });
        (count, id.estimate().norm())
    }
    for n in [4, 11] {
        let m = 2;
        let b = DMatrix::from_fn(n, m, |i, j| f64::from(u8::from(i % m == j)));
        let scalar = law::AdaptationGain::<f64, Dyn>::scalar(10.0).unwrap();
        let full_matrix = || param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(b.clone()).unwrap();
        let full_ab = param::FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(n), Dyn(m)).unwrap();
        let ab_gain = law::AdaptationGain::<f64, Dyn>::scalar(3.0).unwrap();
        let runs = [
            run(full_matrix(), law::Lyapunov::new(scalar.clone()), Rk4, n, m),
            run(
                full_matrix(),
                law::Lyapunov::new(scalar.clone()),
                Heun,
                n,
                m,
            ),
            run(
                full_matrix(),
                law::NormalisedLyapunov::new(scalar, 0.1).unwrap(),
                Euler,
                n,
                m,
            ),
            run(full_ab, law::Lyapunov::new(ab_gain), Rk4, n, m),
        ];
        for (count, norm) in runs {
            assert!(norm > 1e-6, "θ̂ moved at n = {n}");
            assert_eq!(count, 0, "the update at n = {n} allocated {count} times");
        }
    }
}
