//! Monte Carlo identifications per second: the scalar runner on rayon pools
//! of 1 and 2 threads, and the batched runner against the scalar one on 1.
//!
//! `cargo bench --bench monte_carlo`. One batch is 32 identifications of the
//! gyroscope scenario of `adaptid-montecarlo` (±10 % spreads, measurement noise,
//! P = 300·I, T = 40, dt = 1e-3); identifications per second = 32 / median batch
//! time, and the 2-thread speed-up is the ratio of the two medians. The
//! batched runner (`GyroscopeScenario::run_batch`, four runs per chunk
//! advanced lane by lane) gives the same bits as the scalar one (tested in
//! `adaptid-montecarlo`); its gain is the ratio of the 1-thread medians.
//!
//! `--interleave N` times N batches of each side alternately instead
//! (docs/performance.md): scalar on 1 thread against 2 threads, then scalar
//! against batched on 1 thread, printing identifications per second.
//! `--probe scalar` or `--probe batched` runs one batch of that side on one
//! thread and exits, for a profile or an instruction count of one side alone
//! (`perf record`, `valgrind --tool=callgrind`).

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

/// The scalar runner: one run after another through `GyroscopeScenario::run`.
fn scalar(scenario: &GyroscopeScenario, batch: &MonteCarlo) {
    black_box(batch.run(|i, rng| scenario.run(i, rng)));
}

/// The batched runner.
fn batched(scenario: &GyroscopeScenario, batch: &MonteCarlo) {
    black_box(scenario.run_batch(batch).expect("a batch that runs"));
}

fn monte_carlo(c: &mut Criterion) {
    let scenario = GyroscopeScenario::default();
    let batch = MonteCarlo::new(RUNS, 2024);
    let mut group = c.benchmark_group("monte_carlo");
    group.sample_size(10);
    for threads in [1, 2] {
        let pool = pool(threads);
        group.bench_function(format!("{RUNS}_identifications_{threads}_threads"), |b| {
            b.iter(|| pool.install(|| scalar(&scenario, &batch)))
        });
    }
    let one = pool(1);
    group.bench_function(format!("{RUNS}_identifications_batched_1_thread"), |b| {
        b.iter(|| one.install(|| batched(&scenario, &batch)))
    });
    group.finish();
}

criterion_group!(benches, monte_carlo);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(at) = args.iter().position(|a| a == "--probe") {
        let side = args.get(at + 1).map(String::as_str);
        let run: fn(&GyroscopeScenario, &MonteCarlo) = match side {
            Some("scalar") => scalar,
            Some("batched") => batched,
            _ => panic!("--probe scalar|batched, not {side:?}"),
        };
        pool(1).install(|| run(&GyroscopeScenario::default(), &MonteCarlo::new(RUNS, 2024)));
        return;
    }
    if let Some(rounds) = interleave::rounds() {
        let scenario = GyroscopeScenario::default();
        let batch = MonteCarlo::new(RUNS, 2024);
        let ms = |pool: &rayon::ThreadPool, run: fn(&GyroscopeScenario, &MonteCarlo)| {
            let start = std::time::Instant::now();
            pool.install(|| run(&scenario, &batch));
            start.elapsed().as_secs_f64() * 1e3
        };
        let (one, two) = (pool(1), pool(2));
        interleave::compare(
            "monte_carlo (32 identifications; the ratio is the 2-thread speed-up)",
            rounds,
            "ms",
            ("1 thread", &mut || ms(&one, scalar)),
            ("2 threads", &mut || ms(&two, scalar)),
        );
        let (mut t_scalar, mut t_batched) = (Vec::new(), Vec::new());
        interleave::compare(
            "monte_carlo on 1 thread (32 identifications; the ratio is the batched gain)",
            rounds,
            "ms",
            ("scalar", &mut || {
                let t = ms(&one, scalar);
                t_scalar.push(t);
                t
            }),
            ("batched", &mut || {
                let t = ms(&one, batched);
                t_batched.push(t);
                t
            }),
        );
        // The first time of each side is the untimed warm-up round.
        let per_second = |times: &mut Vec<f64>| {
            times.remove(0);
            times.sort_by(f64::total_cmp);
            let n = times.len();
            let median = (times[(n - 1) / 2] + times[n / 2]) / 2.0;
            RUNS as f64 / (median * 1e-3)
        };
        let (s, b) = (per_second(&mut t_scalar), per_second(&mut t_batched));
        println!(
            "identifications per second on 1 thread: scalar {s:.1}, batched {b:.1}, ratio {:.2}",
            b / s
        );
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
