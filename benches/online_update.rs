//! One online update of the full-matrix 4-state identifier (x̂ and Â: 20 states
//! advanced by one RK4 step with the measured x and u held), in f64 and f32:
//! the framework (`SeriesParallel::update`, which integrates x̂ and Âx for this
//! law, docs/theory.md §10), a hand-written rank-one kernel of that arithmetic
//! (`rank_one`), the hand-written reference of the full-state arithmetic
//! (`reference`), and the framework's full-state path (`framework_full_state`,
//! the update before the reduced form). Three more sides of the framework
//! tell its checks apart: without the step guard and the divergence bound
//! (`framework_unguarded`), with the guard only (`framework_guard_only`) and
//! with the bound only (`framework_bound_only`).
//!
//! `cargo bench --bench online_update`; docs/performance.md has the figures.

use std::hint::black_box;

use adaptid::nalgebra::{Matrix4, Matrix4x2, Vector2, Vector4};
use adaptid::{
    scalar::constant, AdaptationGain, FullMatrix, Integrator, Lyapunov, OdeState, Rk4, Scalar,
    SeriesParallel,
};
use criterion::{criterion_group, Criterion};

mod interleave;
mod reference;

type Identifier<T> = SeriesParallel<T, FullMatrix<T, 4, 2, 16>, Lyapunov<T, 16>, 4, 2, 16>;

/// The gyroscope's A (2.8) with the paper's values, in the working scalar.
fn system_matrix<T: Scalar>() -> Matrix4<T> {
    let gyro = adaptid::mems::Nondimensional::paper();
    gyro.system_matrix().map(constant::<T>)
}

fn framework<T: Scalar>() -> Identifier<T> {
    let b = adaptid::mems::Nondimensional::input_matrix().map(constant::<T>);
    SeriesParallel::builder(
        Matrix4::identity() * constant::<T>(-20.0),
        FullMatrix::new(b).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(T::one()).unwrap()),
    )
    .p(Matrix4::identity() * constant::<T>(100.0))
    .initial_estimate(FullMatrix::<T, 4, 2, 16>::encode(
        &(system_matrix::<T>() * constant::<T>(0.9)),
    ))
    .build()
    .unwrap()
}

/// The same identifier without the divergence bound.
fn framework_without_bound<T: Scalar>() -> Identifier<T> {
    let b = adaptid::mems::Nondimensional::input_matrix().map(constant::<T>);
    SeriesParallel::builder(
        Matrix4::identity() * constant::<T>(-20.0),
        FullMatrix::new(b).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(T::one()).unwrap()),
    )
    .p(Matrix4::identity() * constant::<T>(100.0))
    .initial_estimate(FullMatrix::<T, 4, 2, 16>::encode(
        &(system_matrix::<T>() * constant::<T>(0.9)),
    ))
    .without_estimate_bound()
    .build()
    .unwrap()
}

fn rows<T: Scalar, const C: usize>(m: &adaptid::nalgebra::SMatrix<T, 4, C>) -> [[T; C]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// An integrator that forwards to `I` without declaring itself explicit
/// Runge–Kutta, so that `update` takes the full-state path (x̂ and θ̂, 20
/// states): the framework's arithmetic before the held step's reduced form.
#[derive(Debug, Clone, Copy)]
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
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        self.0.step(f, t, y, h)
    }
}

/// RK4 with its stability radius hidden, so that `update` has no step guard:
/// with `without_estimate_bound` the framework then makes the references'
/// checks only (finite sample, dt > 0, finite result), which measures what the
/// guard and the bound cost.
#[derive(Debug, Clone, Copy)]
struct Unguarded;

impl<T: Scalar> Integrator<T> for Unguarded {
    fn order(&self) -> u32 {
        4
    }
    fn stages(&self) -> usize {
        4
    }
    const EXPLICIT_RUNGE_KUTTA: bool = true;
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        Rk4.step(f, t, y, h)
    }
}

/// The sides of each group, in the order `--interleave` prints them; ratios
/// are to the first.
const SIDES: [&str; 7] = [
    "framework",
    "rank_one",
    "reference",
    "framework_full_state",
    "framework_unguarded",
    "framework_guard_only",
    "framework_bound_only",
];

macro_rules! bench_scalar {
    ($c:expr, $t:ty, $module:ident, $label:literal) => {{
        use reference::$module as r;
        let mut id = framework::<$t>();
        let mut id_full = id.clone();
        let mut id_bare = framework_without_bound::<$t>();
        // The guard and the bound one at a time: which of the two costs the
        // time `framework_unguarded` saves.
        let (mut id_guard, mut id_bound) = (id_bare.clone(), id.clone());
        let b: Matrix4x2<$t> = adaptid::mems::Nondimensional::input_matrix().map(constant::<$t>);
        let mut hand = r::Identifier {
            a_m: rows(&(Matrix4::identity() * -20.0)),
            p: rows(&(Matrix4::identity() * 100.0)),
            gamma: 1.0,
            b: rows(&b),
            state: r::State {
                x_hat: [0.0; 4],
                a_hat: rows(&(system_matrix::<$t>() * 0.9)),
            },
        };
        let mut rank_one = hand.clone();
        // a measured sample of the gyroscope under the paper's forcing
        let x = Vector4::<$t>::new(0.3, -1.2, 0.1, 4.0);
        let u = Vector2::<$t>::new(120.0, -80.0);
        let (xa, ua) = ([x[0], x[1], x[2], x[3]], [u[0], u[1]]);
        let dt: $t = 1e-4;
        // Same arithmetic: after 1000 updates the four estimates agree to rounding.
        let (mut id_check, mut full_check) = (id.clone(), id.clone());
        let (mut hand_check, mut rank_one_check) = (hand.clone(), hand.clone());
        for _ in 0..1000 {
            id_check.update(&mut Rk4, &x, &u, dt).unwrap();
            full_check.update(&mut FullState(Rk4), &x, &u, dt).unwrap();
            r::update(&mut hand_check, &xa, &ua, dt).unwrap();
            r::update_rank_one(&mut rank_one_check, &xa, &ua, dt).unwrap();
        }
        let (a_hat, a_full) = (id_check.matrices().0, full_check.matrices().0);
        let tolerance: $t = 1e3 * <$t>::EPSILON * 500.0; // 1e3 ε relative to |Â| ≤ 500
        for i in 0..4 {
            for j in 0..4 {
                let want = hand_check.state.a_hat[i][j];
                for got in [
                    a_hat[(i, j)],
                    a_full[(i, j)],
                    rank_one_check.state.a_hat[i][j],
                ] {
                    assert!((got - want).abs() <= tolerance, "{got} vs {want}");
                }
            }
        }
        // One timed run of `PROBE_UPDATES` updates of each side.
        let mut run_framework = || {
            for _ in 0..PROBE_UPDATES {
                black_box(
                    *id.update(&mut Rk4, black_box(&x), black_box(&u), black_box(dt))
                        .unwrap(),
                );
            }
        };
        let mut run_rank_one = || {
            for _ in 0..PROBE_UPDATES {
                black_box(
                    *r::update_rank_one(
                        &mut rank_one,
                        black_box(&xa),
                        black_box(&ua),
                        black_box(dt),
                    )
                    .unwrap(),
                );
            }
        };
        let mut run_reference = || {
            for _ in 0..PROBE_UPDATES {
                black_box(
                    *r::update(&mut hand, black_box(&xa), black_box(&ua), black_box(dt)).unwrap(),
                );
            }
        };
        let mut run_bare = || {
            for _ in 0..PROBE_UPDATES {
                black_box(
                    *id_bare
                        .update(&mut Unguarded, black_box(&x), black_box(&u), black_box(dt))
                        .unwrap(),
                );
            }
        };
        let mut run_guard_only = || {
            for _ in 0..PROBE_UPDATES {
                black_box(
                    *id_guard
                        .update(&mut Rk4, black_box(&x), black_box(&u), black_box(dt))
                        .unwrap(),
                );
            }
        };
        let mut run_bound_only = || {
            for _ in 0..PROBE_UPDATES {
                black_box(
                    *id_bound
                        .update(&mut Unguarded, black_box(&x), black_box(&u), black_box(dt))
                        .unwrap(),
                );
            }
        };
        let mut run_full = || {
            for _ in 0..PROBE_UPDATES {
                black_box(
                    *id_full
                        .update(
                            &mut FullState(Rk4),
                            black_box(&x),
                            black_box(&u),
                            black_box(dt),
                        )
                        .unwrap(),
                );
            }
        };
        if let Some(rounds) = interleave::rounds() {
            // ns per update, over PROBE_UPDATES updates of one side per round
            let timed = |run: &mut dyn FnMut()| {
                let start = std::time::Instant::now();
                run();
                start.elapsed().as_secs_f64() * 1e9 / PROBE_UPDATES as f64
            };
            interleave::compare_all(
                concat!("online_update/", $label),
                rounds,
                "ns",
                &mut [
                    (SIDES[0], &mut || timed(&mut run_framework)),
                    (SIDES[1], &mut || timed(&mut run_rank_one)),
                    (SIDES[2], &mut || timed(&mut run_reference)),
                    (SIDES[3], &mut || timed(&mut run_full)),
                    (SIDES[4], &mut || timed(&mut run_bare)),
                    (SIDES[5], &mut || timed(&mut run_guard_only)),
                    (SIDES[6], &mut || timed(&mut run_bound_only)),
                ],
            );
            return;
        }
        if let Some(side) = probe() {
            // PROBE_UPDATES updates of one side, for an instruction count
            match side.strip_prefix(concat!($label, "/")) {
                Some("framework") => run_framework(),
                Some("rank_one") => run_rank_one(),
                Some("reference") => run_reference(),
                Some("framework_full_state") => run_full(),
                Some("framework_unguarded") => run_bare(),
                Some("framework_guard_only") => run_guard_only(),
                Some("framework_bound_only") => run_bound_only(),
                _ => {}
            }
            return;
        }
        let mut group = $c.benchmark_group("online_update");
        group.bench_function(concat!($label, "/framework"), |bench| {
            bench.iter(|| {
                *id.update(&mut Rk4, black_box(&x), black_box(&u), black_box(dt))
                    .unwrap()
            })
        });
        group.bench_function(concat!($label, "/rank_one"), |bench| {
            bench.iter(|| {
                *r::update_rank_one(&mut rank_one, black_box(&xa), black_box(&ua), black_box(dt))
                    .unwrap()
            })
        });
        group.bench_function(concat!($label, "/reference"), |bench| {
            bench.iter(|| {
                *r::update(&mut hand, black_box(&xa), black_box(&ua), black_box(dt)).unwrap()
            })
        });
        group.bench_function(concat!($label, "/framework_full_state"), |bench| {
            bench.iter(|| {
                *id_full
                    .update(
                        &mut FullState(Rk4),
                        black_box(&x),
                        black_box(&u),
                        black_box(dt),
                    )
                    .unwrap()
            })
        });
        group.bench_function(concat!($label, "/framework_unguarded"), |bench| {
            bench.iter(|| {
                *id_bare
                    .update(&mut Unguarded, black_box(&x), black_box(&u), black_box(dt))
                    .unwrap()
            })
        });
        group.bench_function(concat!($label, "/framework_guard_only"), |bench| {
            bench.iter(|| {
                *id_guard
                    .update(&mut Rk4, black_box(&x), black_box(&u), black_box(dt))
                    .unwrap()
            })
        });
        group.bench_function(concat!($label, "/framework_bound_only"), |bench| {
            bench.iter(|| {
                *id_bound
                    .update(&mut Unguarded, black_box(&x), black_box(&u), black_box(dt))
                    .unwrap()
            })
        });
        group.finish();
    }};
}

/// Updates run by `--probe`.
const PROBE_UPDATES: usize = 200_000;

/// `--probe f64/framework` (or `f64/` or `f32/` followed by any of [`SIDES`])
/// runs `PROBE_UPDATES` updates of that side and exits, for an instruction
/// count under `valgrind --tool=callgrind` (docs/performance.md); `--interleave N`
/// times N rounds of `PROBE_UPDATES` updates of each side alternately.
fn probe() -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    let at = args.iter().position(|a| a == "--probe")?;
    Some(args.get(at + 1).cloned().unwrap_or_default())
}

fn f64_update(c: &mut Criterion) {
    bench_scalar!(c, f64, online_f64, "f64");
}

fn f32_update(c: &mut Criterion) {
    bench_scalar!(c, f32, online_f32, "f32");
}

criterion_group!(benches, f64_update, f32_update);

fn main() {
    if interleave::rounds().is_some() {
        // Not `benches()`: it would parse the command line as criterion's.
        let mut criterion = Criterion::default();
        f64_update(&mut criterion);
        f32_update(&mut criterion);
        return;
    }
    if let Some(side) = probe() {
        let known: Vec<String> = ["f64", "f32"]
            .iter()
            .flat_map(|t| SIDES.iter().map(move |s| format!("{t}/{s}")))
            .collect();
        assert!(
            known.contains(&side),
            "--probe {}, not {side:?}",
            known.join("|")
        );
        // Not `benches()`: it would parse the command line as criterion's.
        let mut criterion = Criterion::default();
        f64_update(&mut criterion);
        f32_update(&mut criterion);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
