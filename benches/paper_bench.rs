//! The paper's full simulation: the 24-state gyroscope plant + identifier, T = 60,
//! RK4 at dt = 1e-4 (600 000 steps), P = 100·I, Ω̂ recorded every 0.01, by the
//! framework (`Simulation` with an observer) and by a hand-written reference of
//! the same arithmetic; `PaperStudy`, which also computes V and four rates per
//! record, is measured beside them.
//!
//! `cargo bench --bench paper_bench`; docs/performance.md has the figures.

use std::hint::black_box;

use adaptid::mems::{rates, GyroFullMatrix, Nondimensional, PaperStudy};
use adaptid::nalgebra::Matrix4;
use adaptid::{AdaptationGain, Lyapunov, PerChannel, Record, SeriesParallel, Simulation, Sinusoid};
use criterion::{criterion_group, Criterion};

mod interleave;
mod reference;

const DT: f64 = 1e-4;
const T_END: f64 = 60.0;
const RECORD: f64 = 0.01;

/// The framework run: Ω̂ at every recording instant and the final Â.
fn framework() -> (Vec<f64>, Matrix4<f64>) {
    let gyro = Nondimensional::paper();
    let a = gyro.system_matrix();
    let identifier = SeriesParallel::builder(
        -20.0 * Matrix4::identity(),
        GyroFullMatrix::new(Nondimensional::input_matrix()).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
    )
    .p(100.0 * Matrix4::identity())
    .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
    .build()
    .unwrap();
    let excitation = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)]);
    let mut omega = Vec::with_capacity((T_END / RECORD) as usize + 2);
    let mut observer = |r: &Record<f64, 4, 2, 16>| {
        omega.push(rates::omega_z(&GyroFullMatrix::decode(&r.theta_hat)))
    };
    let out = Simulation::new(gyro.plant().unwrap(), excitation, identifier)
        .dt(DT)
        .t_end(T_END)
        .record_every(RECORD)
        .run_observed(&mut observer)
        .unwrap();
    (omega, out.identifier.matrices().0)
}

/// The hand-written run of the same arithmetic.
fn hand_written() -> (Vec<f64>, [[f64; 4]; 4]) {
    let gyro = Nondimensional::paper();
    let a = gyro.system_matrix();
    let b = Nondimensional::input_matrix();
    let rows = |m: &Matrix4<f64>| std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
    let id = reference::online_f64::Identifier {
        a_m: rows(&(-20.0 * Matrix4::identity())),
        p: rows(&(100.0 * Matrix4::identity())),
        gamma: 1.0,
        b: std::array::from_fn(|i| [b[(i, 0)], b[(i, 1)]]),
        state: reference::online_f64::State {
            x_hat: [0.0; 4],
            a_hat: rows(&(0.9 * a)),
        },
    };
    let steps = (T_END / DT).round() as usize;
    let every = (RECORD / DT).round() as usize;
    let (omega, state) = reference::paper::run(&rows(&a), &id, DT, steps, every).unwrap();
    (omega, state.a_hat)
}

fn paper(c: &mut Criterion) {
    // Both compute the same trajectory: the same Ω̂ record to rounding (the sums
    // are ordered differently, and 600 000 steps accumulate ~1e-12 relative).
    let (omega_f, a_f) = framework();
    let (omega_r, a_r) = hand_written();
    assert_eq!(omega_f.len(), omega_r.len());
    for (f, r) in omega_f.iter().zip(&omega_r) {
        assert!((f - r).abs() <= 1e-9 * (1.0 + r.abs()), "Ω̂ {f} vs {r}");
    }
    assert!((0..16).all(|k| (a_f[(k / 4, k % 4)] - a_r[k / 4][k % 4]).abs() < 1e-9));

    let mut group = c.benchmark_group("paper_bench");
    group.sample_size(10);
    group.bench_function("framework", |b| b.iter(|| black_box(framework())));
    group.bench_function("reference", |b| b.iter(|| black_box(hand_written())));
    group.bench_function("paper_study", |b| {
        b.iter(|| black_box(PaperStudy::default().run().unwrap().summary))
    });
    group.finish();
}

criterion_group!(benches, paper);

/// `--probe framework` or `--probe reference` runs that side once and exits,
/// for an instruction count under `valgrind --tool=callgrind`; `--interleave N`
/// alternates the two sides N times (docs/performance.md); anything else is
/// criterion's command line.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(rounds) = interleave::rounds() {
        let ms = |run: fn()| {
            let start = std::time::Instant::now();
            run();
            start.elapsed().as_secs_f64() * 1e3
        };
        interleave::compare(
            "paper_bench",
            rounds,
            "ms",
            ("framework", &mut || ms(|| drop(black_box(framework())))),
            ("reference", &mut || ms(|| drop(black_box(hand_written())))),
        );
        return;
    }
    if let Some(at) = args.iter().position(|a| a == "--probe") {
        let start = std::time::Instant::now();
        let records = match args.get(at + 1).map(String::as_str) {
            Some("framework") => framework().0.len(),
            Some("reference") => hand_written().0.len(),
            other => panic!("--probe framework|reference, not {other:?}"),
        };
        println!("{records} records in {:?}", start.elapsed());
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
