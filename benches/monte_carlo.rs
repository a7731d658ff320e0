//! Monte Carlo identifications per second on rayon pools of 1 and 2 threads.
//!
//! `cargo bench --bench monte_carlo`. One batch is 32 identifications of the
//! gyroscope scenario of `adaptid-montecarlo` (±10 % spreads, measurement noise,
//! P = 300·I, T = 40, dt = 1e-3); identifications per second = 32 / median batch
//! time, and the 2-thread speed-up is the ratio of the two medians. Results are
//! bit-identical on both pools (tested in `adaptid-montecarlo`).

use std::hint::black_box;

use adaptid_montecarlo::gyroscope::GyroscopeScenario;
use adaptid_montecarlo::MonteCarlo;
use criterion::{criterion_group, criterion_main, Criterion};

const RUNS: usize = 32;

fn monte_carlo(c: &mut Criterion) {
    let scenario = GyroscopeScenario::default();
    let batch = MonteCarlo::new(RUNS, 2024);
    let mut group = c.benchmark_group("monte_carlo");
    group.sample_size(10);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a rayon pool");
        group.bench_function(format!("{RUNS}_identifications_{threads}_threads"), |b| {
            b.iter(|| pool.install(|| black_box(batch.run(|i, rng| scenario.run(i, rng)))))
        });
    }
    group.finish();
}

criterion_group!(benches, monte_carlo);
criterion_main!(benches);
