//! The paper's full simulation: the 24-state gyroscope plant + identifier, T = 60,
//! RK4 at dt = 1e-4 (600 000 steps), P = 100·I, Ω̂ recorded every 0.01, by the
//! framework (`Simulation` with an observer) and by a hand-written reference of
//! the same arithmetic; `PaperStudy`, which also computes V and four rates per
//! record, is measured beside them.
//!
//! The group `paper_peers` times the same workload by adaptive solvers, each
//! at the cheapest tolerance that reaches the reference accuracy (issue 18:
//! |Ω̂(60) − ref| ≤ 1e-9, max |Â(60) − ref| ≤ 1e-8, the reference values in
//! `paper_workload`): the library's `Dopri5` and `Dop853`, and the
//! `ode_solvers` crate's `Dopri5`. `--sweep` prints the tolerance sweep that
//! chose those tolerances, `ode_solvers`' `Dop853` included.
//!
//! `cargo bench --bench paper_bench`; docs/performance.md has the figures.

use std::hint::black_box;

use adaptid::mems::{rates, GyroFullMatrix, Nondimensional, PaperStudy};
use adaptid::nalgebra::Matrix4;
use adaptid::{
    AdaptationGain, Dop853, Dopri5, Lyapunov, PerChannel, Record, SeriesParallel, Simulation,
    Sinusoid,
};
use criterion::{criterion_group, Criterion};

mod interleave;
mod paper_workload;
mod reference;

use paper_workload::{library, library_phasor, peer, Peer, Run};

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

/// The solvers of the peer comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Contender {
    LibraryDopri5,
    LibraryDop853,
    /// With the input's phasor fast path, `PhasorSinusoids`.
    LibraryDopri5Phasor,
    LibraryDop853Phasor,
    PeerDopri5,
    PeerDop853,
}

impl Contender {
    const ALL: [Self; 6] = [
        Self::LibraryDopri5,
        Self::LibraryDopri5Phasor,
        Self::PeerDopri5,
        Self::LibraryDop853,
        Self::LibraryDop853Phasor,
        Self::PeerDop853,
    ];

    fn name(self) -> &'static str {
        match self {
            Self::LibraryDopri5 => "library_dopri5",
            Self::LibraryDop853 => "library_dop853",
            Self::LibraryDopri5Phasor => "library_dopri5_phasor",
            Self::LibraryDop853Phasor => "library_dop853_phasor",
            Self::PeerDopri5 => "ode_solvers_dopri5",
            Self::PeerDop853 => "ode_solvers_dop853",
        }
    }

    /// The workload at rtol = atol = `tol`; `None` where the solver gives up.
    fn run(self, tol: f64) -> Option<Run> {
        match self {
            Self::LibraryDopri5 => Some(library(Dopri5::new(tol, tol))),
            Self::LibraryDop853 => Some(library(Dop853::new(tol, tol))),
            Self::LibraryDopri5Phasor => Some(library_phasor(Dopri5::new(tol, tol))),
            Self::LibraryDop853Phasor => Some(library_phasor(Dop853::new(tol, tol))),
            Self::PeerDopri5 => peer(Peer::Dopri5, tol, tol),
            Self::PeerDop853 => peer(Peer::Dop853, tol, tol),
        }
    }
}

/// The k-th tolerance of the grid, rtol = atol = 10^(−k/2).
fn tolerance(k: u32) -> f64 {
    10f64.powf(-f64::from(k) / 2.0)
}

/// The tolerance grid of the sweep: k = 8 … 26, 1e-4 to 1e-13.
fn grid() -> impl Iterator<Item = f64> {
    (8..=26).map(tolerance)
}

/// Each timed contender and its k on the grid: the loosest tolerance at
/// which it reaches the reference accuracy, as `--sweep` finds (there, every
/// tighter tolerance reaches it too). `ode_solvers`' Dop853 reaches it at
/// none (docs/performance.md).
const TIMED: [(Contender, u32); 5] = [
    (Contender::PeerDopri5, 13),
    (Contender::LibraryDopri5, 13),
    (Contender::LibraryDopri5Phasor, 13),
    (Contender::LibraryDop853, 15),
    (Contender::LibraryDop853Phasor, 15),
];

/// Checks, before timing, that each contender reaches the reference accuracy
/// at its tolerance and misses it at the next looser one.
fn check_tolerances() {
    for (contender, k) in TIMED {
        let run = contender.run(tolerance(k)).expect("the run completes");
        assert!(
            run.meets_reference(),
            "{} at {:.1e}: {:?}",
            contender.name(),
            tolerance(k),
            run.reference_errors()
        );
        let looser = contender.run(tolerance(k - 1));
        assert!(
            !looser.as_ref().is_some_and(Run::meets_reference),
            "{} already reaches the reference at {:.1e}",
            contender.name(),
            tolerance(k - 1)
        );
    }
}

fn peers(c: &mut Criterion) {
    check_tolerances();
    let mut group = c.benchmark_group("paper_peers");
    group.sample_size(20);
    for (contender, k) in TIMED {
        group.bench_function(contender.name(), |b| {
            b.iter(|| black_box(contender.run(tolerance(k))))
        });
    }
    group.finish();
}

/// `--sweep`: every contender at every tolerance of the grid, with its work,
/// its errors against the reference and the time of one run (the fastest of
/// three).
fn sweep() {
    println!("solver                 rtol=atol  steps  rejected  evaluations  |Ω̂−ref|    max|Â−ref|  meets  ms");
    for contender in Contender::ALL {
        for tol in grid() {
            let mut best = f64::INFINITY;
            let mut last = None;
            for _ in 0..3 {
                let start = std::time::Instant::now();
                last = contender.run(tol);
                best = best.min(start.elapsed().as_secs_f64() * 1e3);
            }
            match last {
                Some(run) => {
                    let (e_omega, e_a) = run.reference_errors();
                    println!(
                        "{:<22} {tol:<9.1e}  {:>6}  {:>8}  {:>11}  {e_omega:<9.2e}  {e_a:<10.2e}  {:<5}  {best:.2}",
                        contender.name(),
                        run.steps,
                        run.rejected,
                        run.evaluations,
                        run.meets_reference()
                    );
                }
                None => println!("{:<22} {tol:<9.1e}  failed", contender.name()),
            }
        }
    }
}

/// `--peers N`: the timed contenders of `paper_peers` run alternately, N
/// rounds after one untimed round, so that all see the same load; prints
/// each one's median and its ratio to `ode_solvers`' Dopri5. `--peers N K`
/// runs them all at the k-th tolerance of the grid instead of their own.
fn peers_interleaved(rounds: usize, at: Option<u32>) {
    let timed = TIMED.map(|(contender, k)| (contender, at.unwrap_or(k)));
    if at.is_none() {
        check_tolerances();
    }
    let mut times = vec![Vec::with_capacity(rounds); timed.len()];
    for round in 0..=rounds {
        for (i, &(contender, k)) in timed.iter().enumerate() {
            let start = std::time::Instant::now();
            black_box(contender.run(tolerance(k)));
            if round > 0 {
                times[i].push(start.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    let medians: Vec<f64> = times
        .iter_mut()
        .map(|v| {
            v.sort_by(f64::total_cmp);
            (v[(v.len() - 1) / 2] + v[v.len() / 2]) / 2.0
        })
        .collect();
    let base = timed
        .iter()
        .position(|&(c, _)| c == Contender::PeerDopri5)
        .map(|i| medians[i])
        .unwrap_or(f64::NAN);
    println!("paper_peers: {rounds} alternating rounds");
    for (i, &(contender, k)) in timed.iter().enumerate() {
        println!(
            "{:<22} rtol=atol {:.1e}  median {:.2} ms (min {:.2})  / ode_solvers_dopri5 {:.3}",
            contender.name(),
            tolerance(k),
            medians[i],
            times[i][0],
            medians[i] / base
        );
    }
}

criterion_group!(benches, paper, peers);

/// `--probe framework` or `--probe reference` (or a timed contender of
/// `paper_peers`, such as `--probe library_dop853`) runs that side once and
/// exits, for an instruction count under `valgrind --tool=callgrind`; `--interleave N`
/// alternates the two sides N times (docs/performance.md); `--peers N` the
/// contenders of `paper_peers`; `--sweep` prints the tolerance sweep;
/// anything else is criterion's command line.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--sweep") {
        sweep();
        return;
    }
    if let Some(at) = args.iter().position(|a| a == "--peers") {
        let rounds = args
            .get(at + 1)
            .and_then(|n| n.parse().ok())
            .filter(|&n| n > 0);
        let at = args.get(at + 2).and_then(|k| k.parse().ok());
        peers_interleaved(rounds.expect("--peers N, with N ≥ 1 rounds"), at);
        return;
    }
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
        let which = args.get(at + 1).map(String::as_str);
        let timed = TIMED.iter().find(|(c, _)| Some(c.name()) == which);
        let records = match (which, timed) {
            (Some("framework"), _) => framework().0.len(),
            (Some("reference"), _) => hand_written().0.len(),
            (_, Some(&(contender, k))) => contender.run(tolerance(k)).unwrap().omega.len(),
            (other, _) => panic!("--probe framework|reference|<a timed peer>, not {other:?}"),
        };
        println!("{records} records in {:?}", start.elapsed());
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
