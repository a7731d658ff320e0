//! One measured-data path: the paper's study with noise, a Monte Carlo run and
//! `adaptid simulate` of the same scenario all run the core's
//! `SampledSimulation` on the same noise stream, so they give the same
//! estimates bit for bit.
//!
//! The scenario: the paper's gyroscope (4.2), A_m = −20 I, P = 300·I, Γ = 1,
//! Â(0) = 0.9 A, u = (400 sin 2t, 400 sin 10t), RK4 at dt = 1e-3 over T = 5,
//! white noise of σ = 1e-4 on every state from one seed. The CLI prints its
//! floats as shortest round-trip decimals, so the parsed values are the f64s
//! it computed.

mod common;

use adaptid_mems::study::MeasurementNoise;
use adaptid_mems::{GyroFullMatrix, Nondimensional, PaperStudy};
use adaptid_montecarlo::gyroscope::GyroscopeScenario;
use adaptid_montecarlo::run_rng;
use common::*;
use nalgebra::Matrix4;

const P_GAIN: f64 = 300.0;
const DT: f64 = 1e-3;
const T_END: f64 = 5.0;
const SIGMA: f64 = 1e-4;

/// Â(T) of the paper's study with absolute noise σ of `seed`.
fn study(seed: u64) -> Matrix4<f64> {
    let study = PaperStudy {
        p_gain: P_GAIN,
        t_end: T_END,
        dt: DT,
        record_interval: 0.01,
        noise: Some(MeasurementNoise::absolute([SIGMA; 4], seed)),
        ..PaperStudy::default()
    };
    study.run().unwrap().a_hat
}

/// Â(T) of a Monte Carlo run with every spread at 0 and the noise seed fixed.
fn monte_carlo(seed: u64) -> Matrix4<f64> {
    let scenario = GyroscopeScenario {
        coupling_spread: 0.0,
        rate_spread: 0.0,
        estimate_spread: 0.0,
        noise_std: SIGMA,
        p_gain: P_GAIN,
        t_end: T_END,
        dt: DT,
        noise_seed: Some(seed),
        ..GyroscopeScenario::default()
    };
    // The run's own generator is not used: no spread, and the seed is given.
    let run = scenario.run(0, &mut run_rng(12345, 6)).unwrap();
    assert_eq!(run.plant, Nondimensional::paper());
    run.a_hat
}

/// Â(T) of `adaptid simulate` on the scenario, from the last row of its
/// estimates.csv (θ̂ = vec Â row-major, as `GyroFullMatrix::encode`). The
/// CSV's numbers are parsed with `str::parse`, which rounds correctly; the
/// JSON parser of the tests (serde_json without `float_roundtrip`) may be a
/// last bit off, so summary.json is not used for the comparison.
fn simulate(dir: &std::path::Path, seed: u64) -> Matrix4<f64> {
    let a = Nondimensional::paper().system_matrix();
    let theta0 = GyroFullMatrix::encode(&a) * 0.9;
    let theta0: Vec<String> = theta0.iter().map(|v| format!("{v:?}")).collect();
    let text = format!(
        r#"
[plant]
type = "paper"

[parameterisation]
type = "full_matrix"

[identifier]
a_m = -20.0
p = {P_GAIN:?}
theta0 = [{theta0}]

[law]
type = "lyapunov"
gamma = 1.0

[[excitation]]
type = "sinusoid"
amplitude = 400.0
frequency = 2.0

[[excitation]]
type = "sinusoid"
amplitude = 400.0
frequency = 10.0

[noise]
std = {SIGMA:?}
seed = {seed}

[simulation]
integrator = "rk4"
dt = {DT:?}
t_end = {T_END:?}
record_every = 0.01
"#,
        theta0 = theta0.join(", ")
    );
    let scenario = file(dir, &format!("scenario{seed}.toml"), &text);
    let out = dir.join(format!("out{seed}"));
    adaptid()
        .arg("simulate")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["mode"], "sampled");
    let (header, rows) = read_csv(&out.join("estimates.csv"));
    assert_eq!(header.len(), 1 + 16 + 4, "t, θ̂, ε: {header:?}");
    let last = rows.last().unwrap();
    assert_eq!(last[0], T_END);
    GyroFullMatrix::decode(&nalgebra::SVector::<f64, 16>::from_fn(|k, _| last[1 + k]))
}

#[test]
fn the_study_a_monte_carlo_run_and_simulate_give_bit_identical_estimates() {
    let dir = tempfile::tempdir().unwrap();
    for seed in [3, 8] {
        let (s, m, c) = (study(seed), monte_carlo(seed), simulate(dir.path(), seed));
        // Bit for bit: compared as f64 bits, so that even the sign of a zero counts.
        let bits = |a: &Matrix4<f64>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&s),
            bits(&m),
            "study vs Monte Carlo, seed {seed}\n{s}{m}"
        );
        assert_eq!(bits(&s), bits(&c), "study vs simulate, seed {seed}\n{s}{c}");
    }
    // Not vacuous: the seed picks the noise, and the noise moves the estimate.
    assert_ne!(study(3), study(8));
}

/// The settle time is read at every sample on both paths, so a Monte Carlo
/// run with the spreads at 0 and the study agree on it to the bit whatever the
/// study records (every 0.5 here). σ = 1e-5 and T = 20: Ω̂ settles.
#[test]
fn the_study_and_a_monte_carlo_run_give_the_same_settle_time() {
    let (sigma, t_end, seed) = (1e-5, 20.0, 3);
    let study = PaperStudy {
        p_gain: P_GAIN,
        t_end,
        dt: DT,
        record_interval: 0.5,
        noise: Some(MeasurementNoise::absolute([sigma; 4], seed)),
        ..PaperStudy::default()
    }
    .run()
    .unwrap();
    let run = GyroscopeScenario {
        coupling_spread: 0.0,
        rate_spread: 0.0,
        estimate_spread: 0.0,
        noise_std: sigma,
        p_gain: P_GAIN,
        t_end,
        dt: DT,
        noise_seed: Some(seed),
        ..GyroscopeScenario::default()
    }
    .run(0, &mut run_rng(12345, 6))
    .unwrap();
    let settle = study.summary.settle_time_2pct.expect("settles by T = 20");
    assert_eq!(run.settle_time.map(f64::to_bits), Some(settle.to_bits()));
    // Read at a sample, not at a record: not a multiple of 0.5.
    assert_ne!((settle / 0.5).fract(), 0.0, "{settle}");
}
