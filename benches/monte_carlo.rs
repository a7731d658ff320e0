//! Monte Carlo identifications per second on rayon pools of 1 and 2 threads.
//!
//! `cargo bench --bench monte_carlo`. One batch is 32 identifications of the
//! gyroscope scenario of `adaptid-montecarlo` (±10 % spreads, measurement noise,
//! P = 300·I, T = 40, dt = 1e-3); identifications per second = 32 / median batch
//! time, and the 2-thread speed-up is the ratio of the two medians. Results are
//! bit-identical on both pools (tested in `adaptid-montecarlo`).
//!
//! `--interleave N` times N batches on each pool alternately instead
//! (docs/performance.md).

use std::hint::black_box;

use adaptid_montecarlo::gyroscope::GyroscopeScenario;
use adaptid_montecarlo::MonteCarlo;
use criterion::{criterion_group, Criterion};

mod interleave;

const RUNS: usize = 32;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool")
}

fn monte_carlo(c: &mut Criterion) {
    let scenario = GyroscopeScenario::default();
    let batch = MonteCarlo::new(RUNS, 2024);
    let mut group = c.benchmark_group("monte_carlo");
    group.sample_size(10);
    for threads in [1, 2] {
        let pool = pool(threads);
        group.bench_function(format!("{RUNS}_identifications_{threads}_threads"), |b| {
            b.iter(|| pool.install(|| black_box(batch.run(|i, rng| scenario.run(i, rng)))))
        });
    }
    group.finish();
}

criterion_group!(benches, monte_carlo);

fn main() {
    if let Some(rounds) = interleave::rounds() {
        let scenario = GyroscopeScenario::default();
        let batch = MonteCarlo::new(RUNS, 2024);
        let ms = |pool: &rayon::ThreadPool| {
            let start = std::time::Instant::now();
            pool.install(|| black_box(batch.run(|i, rng| scenario.run(i, rng))));
            start.elapsed().as_secs_f64() * 1e3
        };
        let (one, two) = (pool(1), pool(2));
        interleave::compare(
            "monte_carlo (32 identifications; the ratio is the 2-thread speed-up)",
            rounds,
            "ms",
            ("1 thread", &mut || ms(&one)),
            ("2 threads", &mut || ms(&two)),
        );
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
