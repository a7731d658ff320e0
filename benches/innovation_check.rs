//! The innovation check's cost per sample, the one `adaptid identify` pays on
//! every sample of every run (`adaptid_core::outlier`, always on at k = 1000).
//!
//! Four components of ε, as in the identify bench's four-state plant: a slow
//! sinusoid plus white noise, so that each new value lands at a random place
//! in the sorted window, the case the window's replacement is built for.
//! Each iteration pushes 10⁴ samples into a check whose window is already
//! full, at run-time size (`Dyn`, what the command line runs) and at static size.
//!
//! ```sh
//! cargo bench --bench innovation_check
//! ```

use adaptid_core::outlier::{InnovationCheck, GROSS_THRESHOLD};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use nalgebra::{DVector, Dyn, SVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const STATES: usize = 4;
const SAMPLES: usize = 10_000;

/// ε along a run: a slow drift and noise of one scale, per component.
fn innovations() -> Vec<[f64; STATES]> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    (0..SAMPLES + 64)
        .map(|k| {
            std::array::from_fn(|i| {
                let drift = 1e-3 * (0.01 * k as f64 + i as f64).sin();
                drift + 1e-4 * (rng.random::<f64>() - 0.5)
            })
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let eps = innovations();
    let (warm, run) = eps.split_at(64);
    let mut group = c.benchmark_group("innovation_check");
    group.throughput(Throughput::Elements(SAMPLES as u64));
    let dynamic: Vec<DVector<f64>> = run.iter().map(|e| DVector::from_row_slice(e)).collect();
    group.bench_function("dyn", |b| {
        b.iter_batched_ref(
            || {
                let mut check =
                    InnovationCheck::<f64, Dyn>::with_states(GROSS_THRESHOLD, Dyn(STATES))
                        .expect("k = 1000 is a threshold");
                for e in warm {
                    check.push(&DVector::from_row_slice(e));
                }
                check
            },
            |check| {
                let flagged = dynamic.iter().filter(|e| check.push(e).is_some()).count();
                assert_eq!(flagged, 0, "noise is not an outlier at k = 1000");
            },
            BatchSize::LargeInput,
        )
    });
    let fixed: Vec<SVector<f64, STATES>> = run.iter().map(|e| SVector::from(*e)).collect();
    group.bench_function("static", |b| {
        b.iter_batched_ref(
            || {
                let mut check =
                    InnovationCheck::<f64, nalgebra::Const<STATES>>::new(GROSS_THRESHOLD)
                        .expect("k = 1000 is a threshold");
                for e in warm {
                    check.push(&SVector::from(*e));
                }
                check
            },
            |check| {
                let flagged = fixed.iter().filter(|e| check.push(e).is_some()).count();
                assert_eq!(flagged, 0, "noise is not an outlier at k = 1000");
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
