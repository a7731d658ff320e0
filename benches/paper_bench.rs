//! The paper's study end to end, and one online update of the gyroscope
//! identifier.
//!
//! `cargo bench --bench paper_bench`. The full study is T = 60 with RK4 at
//! dt = 1e-4 (600 000 steps of the 24-state plant + identifier), P = 100·I,
//! recording every 0.01.

use std::hint::black_box;

use adaptid::mems::{GyroFullMatrix, Nondimensional, PaperStudy};
use adaptid::nalgebra::{Matrix4, Vector2, Vector4};
use adaptid::{AdaptationGain, Lyapunov, Rk4, SeriesParallel};
use criterion::{criterion_group, criterion_main, Criterion};

fn paper_study(c: &mut Criterion) {
    let mut group = c.benchmark_group("paper_bench");
    group.sample_size(10);
    group.bench_function("study_T60_dt1e-4", |b| {
        b.iter(|| black_box(PaperStudy::default().run().unwrap().summary))
    });
    group.finish();
}

fn online_update(c: &mut Criterion) {
    let gyro = Nondimensional::paper();
    let a = gyro.system_matrix();
    let mut identifier = SeriesParallel::builder(
        -20.0 * Matrix4::identity(),
        GyroFullMatrix::new(Nondimensional::input_matrix()).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
    )
    .p(100.0 * Matrix4::identity())
    .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
    .build()
    .unwrap();
    let x = Vector4::new(0.3, -1.2, 0.1, 4.0);
    let u = Vector2::new(120.0, -80.0);
    c.bench_function("online_update/f64_rk4", |b| {
        b.iter(|| {
            *identifier
                .update(&mut Rk4, black_box(&x), black_box(&u), 1e-4)
                .unwrap()
        })
    });
}

criterion_group!(benches, paper_study, online_update);
criterion_main!(benches);
