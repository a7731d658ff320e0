//! One online update of the full-matrix 4-state identifier (x̂ and Â: 20 states
//! advanced by one RK4 step with the measured x and u held), in f64 and f32, by
//! the framework (`SeriesParallel::update`) and by a hand-written reference of
//! the same arithmetic.
//!
//! `cargo bench --bench online_update`; docs/performance.md has the figures.

use std::hint::black_box;

use adaptid::nalgebra::{Matrix4, Matrix4x2, Vector2, Vector4};
use adaptid::{
    scalar::constant, AdaptationGain, FullMatrix, Lyapunov, Rk4, Scalar, SeriesParallel,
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

fn rows<T: Scalar, const C: usize>(m: &adaptid::nalgebra::SMatrix<T, 4, C>) -> [[T; C]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

macro_rules! bench_scalar {
    ($c:expr, $t:ty, $module:ident, $label:literal) => {{
        use reference::$module as r;
        let mut id = framework::<$t>();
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
        // a measured sample of the gyroscope under the paper's forcing
        let x = Vector4::<$t>::new(0.3, -1.2, 0.1, 4.0);
        let u = Vector2::<$t>::new(120.0, -80.0);
        let (xa, ua) = ([x[0], x[1], x[2], x[3]], [u[0], u[1]]);
        let dt: $t = 1e-4;
        // Same arithmetic: after 1000 updates the two estimates agree to rounding.
        let (mut id_check, mut hand_check) = (id.clone(), hand.clone());
        for _ in 0..1000 {
            id_check.update(&mut Rk4, &x, &u, dt).unwrap();
            r::update(&mut hand_check, &xa, &ua, dt).unwrap();
        }
        let a_hat = id_check.matrices().0;
        let tolerance: $t = 1e3 * <$t>::EPSILON * 500.0; // 1e3 ε relative to |Â| ≤ 500
        for i in 0..4 {
            for j in 0..4 {
                assert!((a_hat[(i, j)] - hand_check.state.a_hat[i][j]).abs() <= tolerance);
            }
        }
        if let Some(rounds) = interleave::rounds() {
            // ns per update, over PROBE_UPDATES updates of one side per round
            let ns = |start: std::time::Instant| {
                start.elapsed().as_secs_f64() * 1e9 / PROBE_UPDATES as f64
            };
            interleave::compare(
                concat!("online_update/", $label),
                rounds,
                "ns",
                ("framework", &mut || {
                    let start = std::time::Instant::now();
                    for _ in 0..PROBE_UPDATES {
                        black_box(
                            *id.update(&mut Rk4, black_box(&x), black_box(&u), black_box(dt))
                                .unwrap(),
                        );
                    }
                    ns(start)
                }),
                ("reference", &mut || {
                    let start = std::time::Instant::now();
                    for _ in 0..PROBE_UPDATES {
                        black_box(
                            *r::update(&mut hand, black_box(&xa), black_box(&ua), black_box(dt))
                                .unwrap(),
                        );
                    }
                    ns(start)
                }),
            );
            return;
        }
        match probe().as_deref() {
            // 200 000 updates of one side, for an instruction count
            Some(concat!($label, "/framework")) => {
                for _ in 0..PROBE_UPDATES {
                    black_box(
                        *id.update(&mut Rk4, black_box(&x), black_box(&u), black_box(dt))
                            .unwrap(),
                    );
                }
                return;
            }
            Some(concat!($label, "/reference")) => {
                for _ in 0..PROBE_UPDATES {
                    black_box(
                        *r::update(&mut hand, black_box(&xa), black_box(&ua), black_box(dt))
                            .unwrap(),
                    );
                }
                return;
            }
            Some(_) => return,
            None => {}
        }
        let mut group = $c.benchmark_group("online_update");
        group.bench_function(concat!($label, "/framework"), |bench| {
            bench.iter(|| {
                *id.update(&mut Rk4, black_box(&x), black_box(&u), black_box(dt))
                    .unwrap()
            })
        });
        group.bench_function(concat!($label, "/reference"), |bench| {
            bench.iter(|| {
                *r::update(&mut hand, black_box(&xa), black_box(&ua), black_box(dt)).unwrap()
            })
        });
        group.finish();
    }};
}

/// Updates run by `--probe`.
const PROBE_UPDATES: usize = 200_000;

/// `--probe f64/framework` (or f64/reference, f32/framework, f32/reference)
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
        let known = [
            "f64/framework",
            "f64/reference",
            "f32/framework",
            "f32/reference",
        ];
        assert!(
            known.contains(&side.as_str()),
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
