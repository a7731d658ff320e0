//! Simulate → write the measured x and u to CSV → identify from the CSV: the
//! estimates agree with the online simulation's.

mod common;

use common::*;

/// A CSV file's header and rows.
type Table = (Vec<String>, Vec<Vec<f64>>);

/// Runs simulate with `--write-data` and identify on that data; returns both estimates files.
fn round_trip(dir: &std::path::Path, scenario: &str) -> (Table, Table) {
    let sc = file(dir, "scenario.toml", scenario);
    let id = file(dir, "id.toml", &oscillator_id(""));
    let data = dir.join("data.csv");
    adaptid()
        .args(["simulate", "--out"])
        .arg(dir.join("sim"))
        .arg(&sc)
        .arg("--write-data")
        .arg(&data)
        .assert()
        .success();
    adaptid()
        .arg("identify")
        .arg(&data)
        .arg("--config")
        .arg(&id)
        .arg("--out")
        .arg(dir.join("id"))
        .assert()
        .success();
    (
        read_csv(&dir.join("sim/estimates.csv")),
        read_csv(&dir.join("id/estimates.csv")),
    )
}

/// Largest |difference| of the parameter columns (1..=4) over rows at equal times.
fn max_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut worst: f64 = 0.0;
    for (r, s) in a.iter().zip(b) {
        assert_eq!(r[0], s[0], "rows at different times");
        for k in 1..=4 {
            worst = worst.max((r[k] - s[k]).abs());
        }
    }
    worst
}

#[test]
fn identify_reproduces_the_joint_simulation_to_the_interpolation_error() {
    // Without noise, simulate integrates plant and identifier together: the
    // identifier sees the exact x(t) at every RK4 stage. identify sees only the
    // samples, linearly interpolated, whose error is dt²/8·|ẍ| inside each step:
    // a second-order difference. It is measured at two steps and must shrink by
    // 2² = 4 when dt halves (±0.5 for the higher-order terms); its size at
    // dt = 0.01 (≈ 1e-4 on estimates of order 1–4) bounds the tolerance.
    let dir = tempfile::tempdir().unwrap();
    let (sim, id) = round_trip(dir.path(), &oscillator(0.01, 50.0, ""));
    assert_eq!(sim.0, id.0, "same columns");
    assert_eq!(sim.1.len(), 5001);
    let coarse = max_difference(&sim.1, &id.1);
    let dir2 = tempfile::tempdir().unwrap();
    let (sim2, id2) = round_trip(dir2.path(), &oscillator(0.005, 50.0, ""));
    let fine = max_difference(&sim2.1, &id2.1);
    assert!(coarse < 2e-4, "difference {coarse:e} at dt = 0.01");
    let ratio = coarse / fine;
    assert!(
        (3.5..=4.5).contains(&ratio),
        "difference ratio {ratio} (coarse {coarse:e}, fine {fine:e})"
    );
    // Both runs identify A to well within that difference by t = 50.
    let last = sim.1.last().unwrap();
    approx::assert_abs_diff_eq!(last[3], -4.0, epsilon = 1e-3);
}

#[test]
fn with_noise_identify_reproduces_the_simulation_exactly() {
    // With noise, simulate's identifier already runs on the noisy samples, with
    // the same interpolated update identify uses; the CSV holds each f64 as its
    // shortest round-trip decimal, so identify does the same arithmetic on the
    // same numbers. 1e-12 allows only for a last-bit difference.
    let dir = tempfile::tempdir().unwrap();
    let noise = "[noise]\nstd = 1e-3\nseed = 11\n";
    let (sim, id) = round_trip(dir.path(), &oscillator(0.01, 30.0, noise));
    let diff = max_difference(&sim.1, &id.1);
    assert!(diff <= 1e-12, "difference {diff:e}");
    let summary = read_json(&dir.path().join("sim/summary.json"));
    assert_eq!(summary["mode"], "sampled");
    assert_eq!(summary["noise"]["seed"], 11);
}

#[test]
fn the_same_seed_gives_the_same_noise_and_another_seed_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, seed: u64| {
        let sc = file(
            dir.path(),
            &format!("{name}.toml"),
            &oscillator(0.01, 2.0, &format!("[noise]\nstd = 0.01\nseed = {seed}\n")),
        );
        let data = dir.path().join(format!("{name}.csv"));
        adaptid()
            .arg("simulate")
            .arg(&sc)
            .arg("--out")
            .arg(dir.path().join(name))
            .arg("--write-data")
            .arg(&data)
            .assert()
            .success();
        read_csv(&data).1
    };
    let (a, b, c) = (run("a", 5), run("b", 5), run("c", 6));
    assert_eq!(a, b);
    assert_ne!(a, c);
    // The noise has the requested size: the sample σ of x − x_clean over 200
    // samples of N(0, 0.01²) lies within ±30 % of 0.01 with overwhelming probability.
    let clean = {
        let sc = file(dir.path(), "clean.toml", &oscillator(0.01, 2.0, ""));
        let data = dir.path().join("clean.csv");
        adaptid()
            .arg("simulate")
            .arg(&sc)
            .arg("--out")
            .arg(dir.path().join("clean"))
            .arg("--write-data")
            .arg(&data)
            .assert()
            .success();
        read_csv(&data).1
    };
    let d: Vec<f64> = a
        .iter()
        .zip(&clean)
        .flat_map(|(r, s)| [r[1] - s[1], r[2] - s[2]])
        .collect();
    let sigma = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
    assert!((0.007..0.013).contains(&sigma), "σ = {sigma}");
}
