//! The online identifier at static sizes (`Const<N>`) against the same code at
//! run-time sizes (`Dyn`), which the command line runs: every entry of A unknown (N² parameters), B known, the Lyapunov
//! law, RK4 on linearly interpolated samples (`update_interpolated`, what
//! `identify` does by default), at N = 2, 4, 8 and 16 states with one input.
//! Runs alternate between the two; the medians, the time per update and the
//! ratio are printed, and the two final estimates must agree bit for bit.
//!
//! ```sh
//! cargo bench --bench run_time_sizes                    # 10⁵ samples, 7 runs each
//! cargo bench --bench run_time_sizes -- --samples 20000 --runs 3
//! ```

use std::hint::black_box;
use std::time::Instant;

use adaptid::nalgebra::{DMatrix, DVector, Dyn, SMatrix, SVector};
use adaptid::{identifier, law, param, AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};

const DT: f64 = 0.01;
const GAMMA: f64 = 5.0;

/// The measured (x, u) of each sample.
type Samples<const N: usize> = Vec<(SVector<f64, N>, SVector<f64, 1>)>;

/// A plant of N states (diagonally dominant, so Hurwitz) and its samples
/// under a sum of two sinusoids, stepped by explicit Euler: the data, not
/// the subject.
fn samples<const N: usize>(count: usize) -> (SMatrix<f64, N, 1>, Samples<N>) {
    let a = SMatrix::<f64, N, N>::from_fn(|i, j| {
        if i == j {
            -1.0 - 0.3 * i as f64
        } else {
            0.4 / N as f64 * ((i + 2 * j) as f64).sin()
        }
    });
    let b = SMatrix::<f64, N, 1>::from_fn(|i, _| 1.0 / (1.0 + i as f64));
    let mut x = SVector::<f64, N>::repeat(0.3);
    let mut out = Vec::with_capacity(count);
    for k in 0..count {
        let t = k as f64 * DT;
        let u = SVector::<f64, 1>::new(t.sin() + (3.1 * t).sin());
        out.push((x, u));
        x += (a * x + b * u) * DT;
    }
    (b, out)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// (static median, run-time median) in seconds over `runs` alternating runs.
fn compare<const N: usize, const P: usize>(count: usize, runs: usize) -> (f64, f64) {
    let (b, xs) = samples::<N>(count);
    let dxs: Vec<(DVector<f64>, DVector<f64>)> = xs
        .iter()
        .map(|(x, u)| {
            (
                DVector::from_column_slice(x.as_slice()),
                DVector::from_column_slice(u.as_slice()),
            )
        })
        .collect();
    let (mut fixed, mut dynamic) = (Vec::new(), Vec::new());
    for _ in 0..runs {
        let mut id = SeriesParallel::builder(
            -2.0 * SMatrix::<f64, N, N>::identity(),
            FullMatrix::<f64, N, 1, P>::new(b).expect("B is finite"),
            Lyapunov::new(AdaptationGain::scalar(GAMMA).expect("γ > 0")),
        )
        .build()
        .expect("A_m = −2I is Hurwitz");
        let start = Instant::now();
        for k in 1..count {
            id.update_interpolated(
                &mut Rk4,
                (&xs[k - 1].0, &xs[k - 1].1),
                (&xs[k].0, &xs[k].1),
                DT,
            )
            .expect("the update is stable");
        }
        fixed.push(start.elapsed().as_secs_f64());
        black_box(id.estimate());

        let mut id_dyn = identifier::SeriesParallel::builder(
            DMatrix::identity(N, N) * -2.0,
            param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::from_column_slice(
                N,
                1,
                b.as_slice(),
            ))
            .expect("B is finite"),
            law::Lyapunov::<f64, Dyn>::new(law::AdaptationGain::scalar(GAMMA).expect("γ > 0")),
        )
        .build()
        .expect("A_m = −2I is Hurwitz");
        let start = Instant::now();
        for k in 1..count {
            id_dyn
                .update_interpolated(
                    &mut Rk4,
                    (&dxs[k - 1].0, &dxs[k - 1].1),
                    (&dxs[k].0, &dxs[k].1),
                    DT,
                )
                .expect("the update is stable");
        }
        dynamic.push(start.elapsed().as_secs_f64());
        assert_eq!(
            id_dyn.estimate().as_slice(),
            id.estimate().as_slice(),
            "{N} states: the run-time-size estimate differs from the static one"
        );
    }
    (median(fixed), median(dynamic))
}

fn main() {
    let mut count = 100_000;
    let mut runs = 7;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--samples" => {
                count = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--samples N")
            }
            "--runs" => runs = args.next().and_then(|v| v.parse().ok()).expect("--runs N"),
            _ => {} // cargo bench passes --bench
        }
    }
    println!("online update at static against run-time sizes, {count} samples, median of {runs} alternating runs");
    println!(
        "{:>6} {:>6} {:>14} {:>14} {:>8}",
        "states", "params", "static ns/upd", "Dyn ns/upd", "ratio"
    );
    let per = |s: f64| s / (count - 1) as f64 * 1e9;
    for (n, (s, d)) in [
        (2, compare::<2, 4>(count, runs)),
        (4, compare::<4, 16>(count, runs)),
        (8, compare::<8, 64>(count, runs)),
        (16, compare::<16, 256>(count, runs)),
    ] {
        println!(
            "{n:>6} {:>6} {:>14.1} {:>14.1} {:>8.2}",
            n * n,
            per(s),
            per(d),
            d / s
        );
    }
}
