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

use adaptid_core::confidence::{BlockConfidence, Confidence};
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
    .run_with_samples(&mut NoObserver, &mut |s: &Sample<f64, 4, 2, 16>| {
        sum += s.x.component_mul(&s.x);
        n += 1.0;
    })
    .unwrap();
    (sum / n).map(f64::sqrt) * 0.01
}

/// One noisy run: the jackknife and the naive confidence of the final θ̂.
fn run(seed: u64, std: Vector4<f64>) -> (Confidence<16>, Confidence<16>) {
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
    .run_with_samples(&mut NoObserver, &mut |s: &Sample<f64, 4, 2, 16>| {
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
