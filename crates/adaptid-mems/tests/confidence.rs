//! Calibration of the confidence intervals (theory §8) on the gyroscope of
//! the paper (full matrix, P = 16, least squares): in 400 seeded runs with
//! 1 % measurement noise, the 95 % interval of every one of the sixteen
//! entries of Â, and of the derived Ω̂ = (Â₁₃ − Â₃₁)/4, contains the truth
//! in 95 % ± 3 % of runs.
//!
//! The settings are the paper's scenario (theory §6: A_m = −20I, Â(0) = 0.9A,
//! u = (400 sin 2t, 400 sin 10t), x(0) = 0) with the filter pole λ = 10,
//! blocks of 1 = 10/λ (theory §8.2: λL ≈ 10 keeps the boundary correlation of
//! the filtered noise negligible), T = 30 (B = 30 blocks ≥ P + 1) and
//! samples every 2·10⁻³. Noise: white per sample, σ = 1 % of each state's RMS.
//! Measured (this file prints it): jackknife coverage 92.5–97.75 % over the
//! seventeen quantities, Ω̂ 94.0 % (seeds 5000 + k; seeds 9000 + k gave
//! 93.25–97.25 %, Ω̂ 94.0 %); the naive h·σ̂²·Γ covers 100 % on the
//! kinematic rows and 23–39 % on the dynamic ones (Ω̂ 25 %).

use adaptid_core::confidence::{noise_level, replay, BlockConfidence, Confidence, NoiseBootstrap};
use adaptid_core::noise::WhiteNoise;
use adaptid_core::sampled::{Sample, SampledSimulation};
use adaptid_core::*;
use adaptid_mems::{GyroFullMatrix, Nondimensional};
use nalgebra::{Matrix4, SMatrix, SVector, Vector2, Vector4};
use rayon::prelude::*;

const LAMBDA: f64 = 10.0;
const ALPHA: f64 = 0.01;
const DT: f64 = 2e-3;
const T_END: f64 = 30.0;
const BLOCK: f64 = 1.0;
/// Binomial standard error of a coverage of p = 0.95 over n runs is
/// √(p(1 − p)/n): 1.54 % at n = 200, 1.09 % at n = 400. The tolerance of
/// ±3 % is the issue's; 400 runs make it 2.75 standard errors, so that
/// seventeen correlated coverages of a calibrated method all pass with high
/// probability (about 0.9 even if they were independent), while a method
/// 10 % too narrow (coverage ≈ 92.4 % at t₂₉) fails on most of them.
const RUNS: u64 = 400;
const TOLERANCE: f64 = 3.0;

fn input(t: f64) -> Vector2<f64> {
    Vector2::new(400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin())
}

fn identifier() -> SeriesParallel<f64, GyroFullMatrix, LeastSquares<f64, 16>, 4, 2, 16> {
    let a = Nondimensional::paper().system_matrix();
    let par = GyroFullMatrix::new(Nondimensional::input_matrix()).unwrap();
    let theta0 = GyroFullMatrix::encode(&(0.9 * a));
    // Γ₀ large, so that the prior's bias Γ(T)Γ₀⁻¹θ̃(0) is negligible (theory §8.1).
    let law = LeastSquares::new(1e6 * SMatrix::<f64, 16, 16>::identity(), LAMBDA, ALPHA).unwrap();
    SeriesParallel::builder(-20.0 * Matrix4::identity(), par, law)
        .initial_estimate(theta0)
        .build()
        .unwrap()
}

/// 1 % of each state's RMS over the run, from a noise-free run.
fn noise_std() -> Vector4<f64> {
    let (mut sum, mut n) = (Vector4::zeros(), 0.0);
    SampledSimulation::new(
        Nondimensional::paper().plant().unwrap(),
        input,
        identifier(),
    )
    .dt(DT)
    .t_end(T_END)
    .record_every(T_END)
    .run_with_samples(&mut NoObserver, &mut |s: &Sample<
        f64,
        nalgebra::Const<4>,
        nalgebra::Const<2>,
        nalgebra::Const<16>,
    >| {
        sum += s.x.component_mul(&s.x);
        n += 1.0;
    })
    .unwrap();
    (sum / n).map(f64::sqrt) * 0.01
}

/// One noisy run: the jackknife and the naive confidence of the final θ̂.
fn run(
    seed: u64,
    std: Vector4<f64>,
) -> (
    Confidence<nalgebra::Const<16>>,
    Confidence<nalgebra::Const<16>>,
) {
    let par = GyroFullMatrix::new(Nondimensional::input_matrix()).unwrap();
    let mut blocks = BlockConfidence::new(par, LAMBDA, ALPHA, BLOCK).unwrap();
    let out = SampledSimulation::new(
        Nondimensional::paper().plant().unwrap(),
        input,
        identifier(),
    )
    .noise(WhiteNoise::new(std, seed).unwrap())
    .dt(DT)
    .t_end(T_END)
    .record_every(T_END)
    .run_with_samples(&mut NoObserver, &mut |s: &Sample<
        f64,
        nalgebra::Const<4>,
        nalgebra::Const<2>,
        nalgebra::Const<16>,
    >| {
        blocks.push(s.t, &s.measured, &s.u).unwrap()
    })
    .unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    assert_eq!(blocks.block_count(), 30);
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
fn gyroscope_intervals_are_calibrated() {
    let std = noise_std();
    let truth: SVector<f64, 16> = GyroFullMatrix::encode(&Nondimensional::paper().system_matrix());
    let omega_z = Nondimensional::paper().omega_z;
    // Ω̂ = (Â₁₃ − Â₃₁)/4: θ row-major, so entries 1·4 + 3 and 3·4 + 1.
    let mut omega = SVector::<f64, 16>::zeros();
    (omega[7], omega[13]) = (0.25, -0.25);
    let results: Vec<_> = (0..RUNS)
        .into_par_iter()
        .map(|seed| run(5000 + seed, std))
        .collect();
    let (mut jack, mut white) = ([0usize; 17], [0usize; 17]);
    for (c, w) in &results {
        for i in 0..16 {
            jack[i] += c.contains(i, truth[i]).unwrap() as usize;
            white[i] += w.contains(i, truth[i]).unwrap() as usize;
        }
        jack[16] += c.combination(&omega).unwrap().contains(omega_z) as usize;
        white[16] += w.combination(&omega).unwrap().contains(omega_z) as usize;
    }
    let pct = |c: [usize; 17]| c.map(|k| 100.0 * k as f64 / RUNS as f64);
    println!(
        "jackknife coverage % (Â row-major, then Ω̂): {:?}",
        pct(jack)
    );
    println!("naive white-noise coverage %: {:?}", pct(white));
    for (i, p) in pct(jack).iter().enumerate() {
        assert!(
            (p - 95.0).abs() <= TOLERANCE,
            "quantity {i}: coverage {p} %"
        );
    }
}

/// The paper's own law (Lyapunov, P = 100·I, Γ = I, A_m = −20I, Â(0) = 0.9A)
/// for the bootstrap's calibration: samples every 10⁻³ (the step RK4 needs at
/// p = 100, docs/reproduction.md), T = 40, after the noise-free settle time
/// of 30.7.
fn lyapunov_identifier() -> SeriesParallel<f64, GyroFullMatrix, Lyapunov<f64, 16>, 4, 2, 16> {
    let a = Nondimensional::paper().system_matrix();
    let par = GyroFullMatrix::new(Nondimensional::input_matrix()).unwrap();
    SeriesParallel::builder(
        -20.0 * Matrix4::identity(),
        par,
        Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
    )
    .p(100.0 * Matrix4::identity())
    .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
    .build()
    .unwrap()
}

const LYAPUNOV_DT: f64 = 1e-3;
const LYAPUNOV_T_END: f64 = 40.0;

/// The measured record (t, x̃, u) of one run of the Lyapunov identifier and
/// its final θ̂.
#[allow(clippy::type_complexity)]
fn lyapunov_run(
    seed: u64,
    std: Vector4<f64>,
) -> (
    SVector<f64, 16>,
    Vec<f64>,
    Vec<Vector4<f64>>,
    Vec<Vector2<f64>>,
) {
    let (mut t, mut x, mut u) = (Vec::new(), Vec::new(), Vec::new());
    let out = SampledSimulation::new(
        Nondimensional::paper().plant().unwrap(),
        input,
        lyapunov_identifier(),
    )
    .noise(WhiteNoise::new(std, seed).unwrap())
    .dt(LYAPUNOV_DT)
    .t_end(LYAPUNOV_T_END)
    .record_every(LYAPUNOV_T_END)
    .run_with_samples(&mut NoObserver, &mut |s: &Sample<
        f64,
        nalgebra::Const<4>,
        nalgebra::Const<2>,
        nalgebra::Const<16>,
    >| {
        t.push(s.t);
        x.push(s.measured);
        u.push(s.u);
    })
    .unwrap();
    assert!(out.fault.is_none(), "{:?}", out.fault);
    (out.identifier.state().theta_hat, t, x, u)
}

/// The noise-perturbation bootstrap (theory §8.6) is calibrated for the
/// paper's Lyapunov law, which has no Γ(t) for the jackknife: in 400 runs with
/// 1 % noise, K = 30 replicates each, the 95 % interval of every entry of Â
/// and of Ω̂ contains the truth in 95 % ± 3 % of runs. The law's errors are
/// large at this noise (the first run's Ω̂ is off by 0.12 against Ω = 0.1),
/// and the intervals say so. Measured (printed) over the
/// seventeen quantities (93.25–96.75 %), Ω̂ 94.5 %; 135 s on two threads.
#[test]
fn bootstrap_intervals_are_calibrated_for_the_papers_lyapunov_law() {
    let (_, _, clean, _) = lyapunov_run(0, Vector4::zeros());
    let rms = clean
        .iter()
        .map(|x| x.component_mul(x))
        .sum::<Vector4<f64>>()
        .map(|v| (v / clean.len() as f64).sqrt());
    let std = rms * 0.01;
    let truth: SVector<f64, 16> = GyroFullMatrix::encode(&Nondimensional::paper().system_matrix());
    let omega_z = Nondimensional::paper().omega_z;
    let mut omega = SVector::<f64, 16>::zeros();
    (omega[7], omega[13]) = (0.25, -0.25);
    let results: Vec<Confidence<nalgebra::Const<16>>> = (0..RUNS)
        .into_par_iter()
        .map(|r| {
            let (theta, t, x, u) = lyapunov_run(11_000 + r, std);
            let sigma = noise_level(&t, &x).unwrap();
            NoiseBootstrap::new(30, 0.95, 60_000 + r)
                .unwrap()
                .confidence(&theta, &x, &sigma, |x| {
                    replay(lyapunov_identifier(), &mut Rk4, &t, x, &u)
                })
                .unwrap()
        })
        .collect();
    let mut covered = [0usize; 17];
    for c in &results {
        for (i, k) in covered.iter_mut().enumerate().take(16) {
            *k += c.contains(i, truth[i]).unwrap() as usize;
        }
        covered[16] += c.combination(&omega).unwrap().contains(omega_z) as usize;
    }
    let pct = covered.map(|k| 100.0 * k as f64 / RUNS as f64);
    println!("bootstrap coverage % (Â row-major, then Ω̂), Lyapunov law: {pct:?}");
    for (i, p) in pct.iter().enumerate() {
        assert!(
            (p - 95.0).abs() <= TOLERANCE,
            "quantity {i}: coverage {p} %"
        );
    }
}
