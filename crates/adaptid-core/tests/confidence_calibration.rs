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

use adaptid_core::confidence::{BlockConfidence, Confidence};
use adaptid_core::noise::WhiteNoise;
use adaptid_core::sampled::{Sample, SampledSimulation};
use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Matrix4, Vector2, Vector4};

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
        .run_with_samples(&mut NoObserver, &mut |s: &Sample<f64, 2, 1, 4>| {
            sum += s.x.component_mul(&s.x);
            n += 1.0;
        })
        .unwrap();
    (sum / n).map(f64::sqrt) * 0.01
}

/// One noisy least-squares run: the jackknife and the naive confidence.
fn run(seed: u64, std: Vector2<f64>) -> (Confidence<4>, Confidence<4>) {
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
        .run_with_samples(&mut NoObserver, &mut |s: &Sample<f64, 2, 1, 4>| {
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
fn gradient_run(gamma: f64, seed: u64, std: Vector2<f64>) -> Option<Confidence<4>> {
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
        .run_with_samples(&mut NoObserver, &mut |s: &Sample<f64, 2, 1, 4>| {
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
