//! Calibration of the confidence intervals (theory §8) on a damped
//! oscillator (ẍ + 0.4ẋ + 4x = u, full A unknown, P = 4, least squares): in
//! 400 seeded runs with 1 % measurement noise, the 95 % interval of every
//! parameter contains the truth in 95 % ± 3 % of runs.
//!
//! λ = 2, blocks of 5 = 10/λ, T = 100 (B = 20), samples every 10⁻²; noise
//! white per sample, σ = 1 % of each state's RMS. Measured (printed):
//! jackknife coverage per entry and the naive h·σ̂²·Γ's, which is not
//! calibrated. At 400 runs: jackknife 94.25, 95.5, 95.25, 95.25 %; naive
//! 99.75, 99.5, 84.75, 85.25 %.

use adaptid_core::confidence::{noise_level, replay, BlockConfidence, Confidence, NoiseBootstrap};
use adaptid_core::noise::WhiteNoise;
use adaptid_core::sampled::{Sample, SampledSimulation};
use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Matrix4, Vector1, Vector2, Vector4};
use rayon::prelude::*;

type Par = FullMatrix<f64, 2, 1, 4>;

const LAMBDA: f64 = 2.0;
const ALPHA: f64 = 0.01;
const DT: f64 = 0.01;
const T_END: f64 = 100.0;
const BLOCK: f64 = 5.0;

fn plant() -> (Matrix2<f64>, Matrix2x1<f64>) {
    (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0))
}

fn input() -> PerChannel<SumOfSinusoids<f64, 2>, 1> {
    PerChannel([SumOfSinusoids([
        Sinusoid::new(2.0, 1.0),
        Sinusoid::new(2.0, 3.0),
    ])])
}

/// 1 % of each state's RMS over the run, from a noise-free run.
fn noise_std() -> Vector2<f64> {
    let (a, b) = plant();
    let id = SeriesParallel::builder(
        -2.0 * Matrix2::identity(),
        Par::new(b).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
    )
    .build()
    .unwrap();
    let (mut sum, mut n) = (Vector2::zeros(), 0.0);
    SampledSimulation::new(LinearPlant::new(a, b).unwrap(), input(), id)
        .dt(DT)
        .t_end(T_END)
        .record_every(T_END)
        .run_with_samples(&mut NoObserver, &mut |s: &Sample<
            f64,
            nalgebra::Const<2>,
            nalgebra::Const<1>,
            nalgebra::Const<4>,
        >| {
            sum += s.x.component_mul(&s.x);
            n += 1.0;
        })
        .unwrap();
    (sum / n).map(f64::sqrt) * 0.01
}

/// One noisy least-squares run: the jackknife and the naive confidence.
fn run(
    seed: u64,
    std: Vector2<f64>,
) -> (
    Confidence<nalgebra::Const<4>>,
    Confidence<nalgebra::Const<4>>,
) {
    let (a, b) = plant();
    let par = Par::new(b).unwrap();
    let law = LeastSquares::new(1e6 * Matrix4::identity(), LAMBDA, ALPHA).unwrap();
    let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par.clone(), law)
        .build()
        .unwrap();
    let mut blocks = BlockConfidence::new(par, LAMBDA, ALPHA, BLOCK).unwrap();
    let out = SampledSimulation::new(LinearPlant::new(a, b).unwrap(), input(), id)
        .noise(WhiteNoise::new(std, seed).unwrap())
        .dt(DT)
        .t_end(T_END)
        .record_every(T_END)
        .run_with_samples(&mut NoObserver, &mut |s: &Sample<
            f64,
            nalgebra::Const<2>,
            nalgebra::Const<1>,
            nalgebra::Const<4>,
        >| {
            blocks.push(s.t, &s.measured, &s.u).unwrap()
        })
        .unwrap();
    assert!(out.fault.is_none());
    let state = out.identifier.state();
    (
        blocks
            .least_squares(&state.theta_hat, &state.law.gamma, 0.95)
            .unwrap(),
        blocks
            .white_noise(&state.theta_hat, &state.law.gamma, 0.95)
            .unwrap(),
    )
}

#[test]
fn oscillator_intervals_are_calibrated() {
    let std = noise_std();
    println!("noise σ per state: {:?}", std.as_slice());
    let truth: Vector4<f64> = Par::encode(&plant().0);
    // Binomial standard error at p = 0.95: 1.54 % at 200 runs, 1.09 % at
    // 400; the issue's ±3 % is then 2.75 standard errors for each of the
    // four coverages.
    let runs = 400;
    let (mut jack, mut white) = ([0usize; 4], [0usize; 4]);
    for seed in 0..runs {
        let (c, w) = run(1000 + seed, std);
        for i in 0..4 {
            jack[i] += c.contains(i, truth[i]).unwrap() as usize;
            white[i] += w.contains(i, truth[i]).unwrap() as usize;
        }
    }
    let pct = |c: [usize; 4]| c.map(|k| 100.0 * k as f64 / runs as f64);
    println!("jackknife coverage % (Â row-major): {:?}", pct(jack));
    println!("naive white-noise coverage %: {:?}", pct(white));
    for (i, p) in pct(jack).iter().enumerate() {
        assert!((p - 95.0).abs() <= 3.0, "parameter {i}: coverage {p} %");
    }
}

/// One noisy normalised-gradient run started at the truth (the converged
/// case: `gradient` does not cover the transient Ψ(T, 0)θ̃(0)), λ = 5,
/// blocks of 2 = 10/λ, T = 200: the confidence from the block sensitivities.
fn gradient_run(
    gamma: f64,
    seed: u64,
    std: Vector2<f64>,
) -> Option<Confidence<nalgebra::Const<4>>> {
    let (a, b) = plant();
    let par = Par::new(b).unwrap();
    let law = NormalisedGradient::new(AdaptationGain::scalar(gamma).unwrap(), 5.0, ALPHA).unwrap();
    let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par.clone(), law)
        .initial_estimate(Par::encode(&a))
        .build()
        .unwrap();
    let mut blocks = BlockConfidence::new(par, 5.0, ALPHA, 2.0)
        .unwrap()
        .with_gradient_gain(gamma * Matrix4::identity())
        .unwrap();
    let out = SampledSimulation::new(LinearPlant::new(a, b).unwrap(), input(), id)
        .noise(WhiteNoise::new(std, seed).unwrap())
        .dt(DT)
        .t_end(200.0)
        .record_every(200.0)
        .run_with_samples(&mut NoObserver, &mut |s: &Sample<
            f64,
            nalgebra::Const<2>,
            nalgebra::Const<1>,
            nalgebra::Const<4>,
        >| {
            blocks.push(s.t, &s.measured, &s.u).unwrap()
        })
        .unwrap();
    blocks
        .gradient(&out.identifier.state().theta_hat, 0.95)
        .ok()
}

/// The normalised gradient's intervals (theory §8.2) are conservative, not
/// calibrated: measured over 200 runs, γ = 0.3: 99.5, 96.5, 97.5, 96.5 %;
/// γ = 1: 99.5, 99.5, 99.5, 99.0 % of the 196 runs with an interval (4 had
/// fewer than 3 effective degrees of freedom: the law forgets blocks faster;
/// at γ = 3 half the runs have none). Required: every run gives an interval
/// at γ = 0.3, at most 5 % of runs none at γ = 1, and no coverage below 92 %
/// (3 % under 95 %, the tolerance of the least-squares test).
#[test]
fn normalised_gradient_intervals_are_conservative_when_converged() {
    let std = noise_std();
    let truth: Vector4<f64> = Par::encode(&plant().0);
    let runs = 200u64;
    for (gamma, allowed_missing) in [(0.3, 0), (1.0, 10)] {
        let (mut covered, mut missing) = ([0usize; 4], 0);
        for seed in 0..runs {
            match gradient_run(gamma, 7000 + seed, std) {
                Some(c) => {
                    for i in 0..4 {
                        covered[i] += c.contains(i, truth[i]).unwrap() as usize;
                    }
                }
                None => missing += 1,
            }
        }
        let pct = covered.map(|k| 100.0 * k as f64 / (runs - missing) as f64);
        println!("γ = {gamma}: coverage % {pct:?}, runs without an interval {missing}");
        assert!(
            missing <= allowed_missing,
            "γ = {gamma}: {missing} runs without an interval"
        );
        for (i, p) in pct.iter().enumerate() {
            assert!(*p >= 92.0, "γ = {gamma}, parameter {i}: coverage {p} %");
        }
    }
}

/// The measured record of one noisy run, as `identify` would read it.
struct Record {
    t: Vec<f64>,
    x: Vec<Vector2<f64>>,
    u: Vec<Vector1<f64>>,
}

/// One noisy run of `id` on the oscillator, T = 100: its θ̂ and the record.
fn recorded_run<
    Law: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>,
>(
    id: SeriesParallel<f64, Par, Law, 2, 1, 4>,
    seed: u64,
    std: Vector2<f64>,
) -> (Vector4<f64>, Record) {
    let (a, b) = plant();
    let mut rec = Record {
        t: Vec::new(),
        x: Vec::new(),
        u: Vec::new(),
    };
    let out = SampledSimulation::new(LinearPlant::new(a, b).unwrap(), input(), id)
        .noise(WhiteNoise::new(std, seed).unwrap())
        .dt(DT)
        .t_end(T_END)
        .record_every(T_END)
        .run_with_samples(&mut NoObserver, &mut |s: &Sample<
            f64,
            nalgebra::Const<2>,
            nalgebra::Const<1>,
            nalgebra::Const<4>,
        >| {
            rec.t.push(s.t);
            rec.x.push(s.measured);
            rec.u.push(s.u);
        })
        .unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    (out.identifier.state().theta_hat, rec)
}

/// The bootstrap's coverage of the truth over `runs` noisy runs of the
/// identifier `make()` builds, K = 30 replicates each (theory §8.6), and the
/// mean ratio σ̂/σ of the record's noise-level estimate.
fn bootstrap_coverage<Law, F>(make: F, runs: u64, seed: u64) -> ([f64; 4], Vector2<f64>)
where
    Law: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>> + Send,
    F: Fn() -> SeriesParallel<f64, Par, Law, 2, 1, 4> + Sync,
{
    let std = noise_std();
    let truth: Vector4<f64> = Par::encode(&plant().0);
    let results: Vec<(Confidence<nalgebra::Const<4>>, Vector2<f64>)> = (0..runs)
        .into_par_iter()
        .map(|r| {
            let (theta, rec) = recorded_run(make(), seed + r, std);
            let sigma = noise_level(&rec.t, &rec.x).unwrap();
            let c = NoiseBootstrap::new(30, 0.95, 90_000 + seed + r)
                .unwrap()
                .confidence(&theta, &rec.x, &sigma, |x| {
                    replay(make(), &mut Rk4, &rec.t, x, &rec.u)
                })
                .unwrap();
            (c, sigma.component_div(&std))
        })
        .collect();
    let mut covered = [0usize; 4];
    for (c, _) in &results {
        for (i, k) in covered.iter_mut().enumerate() {
            *k += c.contains(i, truth[i]).unwrap() as usize;
        }
    }
    let ratio = results.iter().map(|r| r.1).sum::<Vector2<f64>>() / runs as f64;
    (covered.map(|k| 100.0 * k as f64 / runs as f64), ratio)
}

/// The noise-perturbation bootstrap (theory §8.6) is calibrated for the laws
/// without a Γ(t): the Lyapunov law (γ = 20), the normalised Lyapunov law
/// (γ = 20, α = 1) and the normalised gradient (γ = 10, λ = 5), each from
/// Â(0) = 0, 400 runs of T = 100 with 1 % noise, K = 30 replicates. All three
/// have converged by T = 100 (noise-free |θ̃| ≤ 10⁻⁴; at γ = 1 the gradient
/// has not, and its intervals cover 0–75 %: the bootstrap does not cover a
/// transient). Measured (printed): Lyapunov 93.5, 96.0, 95.75, 94.5 %;
/// normalised Lyapunov 92.75, 95.5, 93.5, 94.75 %; normalised gradient 94.75,
/// 95.75, 94.5, 96.75 %; σ̂/σ 0.9996–1.0009. ±3 % is 2.75 binomial standard
/// errors at 400 runs.
#[test]
fn bootstrap_intervals_are_calibrated_for_the_lyapunov_and_gradient_laws() {
    let b = plant().1;
    let a_m = -2.0 * Matrix2::identity();
    let gain = |g: f64| AdaptationGain::scalar(g).unwrap();
    let lyapunov = || {
        SeriesParallel::builder(a_m, Par::new(b).unwrap(), Lyapunov::new(gain(20.0)))
            .build()
            .unwrap()
    };
    let normalised = || {
        let law = NormalisedLyapunov::new(gain(20.0), 1.0).unwrap();
        SeriesParallel::builder(a_m, Par::new(b).unwrap(), law)
            .build()
            .unwrap()
    };
    let gradient = || {
        let law = NormalisedGradient::new(gain(10.0), 5.0, ALPHA).unwrap();
        SeriesParallel::builder(a_m, Par::new(b).unwrap(), law)
            .build()
            .unwrap()
    };
    let runs = 400;
    let results = [
        ("lyapunov", bootstrap_coverage(lyapunov, runs, 20_000)),
        (
            "normalised_lyapunov",
            bootstrap_coverage(normalised, runs, 30_000),
        ),
        (
            "normalised_gradient",
            bootstrap_coverage(gradient, runs, 40_000),
        ),
    ];
    for (law, (coverage, ratio)) in &results {
        println!(
            "{law}: bootstrap coverage % {coverage:?}, σ̂/σ {:?}",
            ratio.as_slice()
        );
    }
    for (law, (coverage, ratio)) in &results {
        // σ̂ from 10⁴ second differences: relative standard error ≈ 1 %
        // per run, averaged over 400 runs.
        for s in ratio.iter() {
            assert!((s - 1.0).abs() < 0.02, "{law}: σ̂/σ = {s}");
        }
        for (i, p) in coverage.iter().enumerate() {
            assert!(
                (p - 95.0).abs() <= 3.0,
                "{law}, parameter {i}: coverage {p} %"
            );
        }
    }
}
