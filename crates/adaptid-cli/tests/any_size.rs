//! `identify` at any size: logs of 9, 17 and 32 states (with 1,
//! 3 and 16 inputs) run at run-time sizes, and give the estimate the library's
//! own run-time-size identifier gives on the same samples.

mod common;

use adaptid_core::law::{AdaptationGain, Lyapunov};
use adaptid_core::{identifier::SeriesParallel, param::FullMatrix, Rk4};
use common::*;
use nalgebra::{DMatrix, DVector, Dyn};

/// Deterministic entries in [−1, 1) from a 64-bit LCG.
fn values(seed: u64, count: usize) -> Vec<f64> {
    let mut state = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
    (0..count)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

/// A plant of n states and m inputs, Hurwitz by Gershgorin (every disc in
/// Re < −0.5), and its RK4 samples at dt = 0.01 under an input of three
/// sinusoids per channel: (A, B, times, states, inputs).
#[allow(clippy::type_complexity)]
fn plant_log(
    n: usize,
    m: usize,
    count: usize,
) -> (
    DMatrix<f64>,
    DMatrix<f64>,
    Vec<f64>,
    Vec<DVector<f64>>,
    Vec<DVector<f64>>,
) {
    let r = DMatrix::from_column_slice(n, n, &values(n as u64, n * n)) * 0.3;
    let radius = (0..n)
        .map(|i| (0..n).map(|j| r[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let a = &r - DMatrix::identity(n, n) * (radius + 0.5);
    let b = DMatrix::from_column_slice(n, m, &values(100 + m as u64, n * m));
    let freqs = values(7, 3 * m);
    let input = |t: f64| {
        DVector::from_fn(m, |j, _| {
            (0..3)
                .map(|k| (t * (0.5 + 3.0 * freqs[3 * j + k].abs() + k as f64)).sin())
                .sum::<f64>()
        })
    };
    let dt = 0.01;
    let mut x = DVector::from_column_slice(&values(3, n)) * 0.5;
    let (mut ts, mut xs, mut us) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..count {
        let t = k as f64 * dt;
        let u = input(t);
        ts.push(t);
        xs.push(x.clone());
        us.push(u.clone());
        // RK4 with the input held over the step: the data, not the subject.
        let f = |x: &DVector<f64>| &a * x + &b * &u;
        let k1 = f(&x);
        let k2 = f(&(&x + &k1 * (dt / 2.0)));
        let k3 = f(&(&x + &k2 * (dt / 2.0)));
        let k4 = f(&(&x + &k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    (a, b, ts, xs, us)
}

/// The log as CSV, every number in its shortest round-trip decimal.
fn csv(ts: &[f64], xs: &[DVector<f64>], us: &[DVector<f64>]) -> String {
    let (n, m) = (xs[0].len(), us[0].len());
    let mut out = String::from("t");
    for i in 0..n {
        out += &format!(",x{i}");
    }
    for j in 0..m {
        out += &format!(",u{j}");
    }
    out.push('\n');
    for ((t, x), u) in ts.iter().zip(xs).zip(us) {
        out += &t.to_string();
        for v in x.iter().chain(u.iter()) {
            out += &format!(",{v}");
        }
        out.push('\n');
    }
    out
}

/// The identification of a log of n states and m inputs (`full_matrix` with
/// this B, the Lyapunov law at γ), a row of estimates every `record_every` samples.
fn config(n: usize, m: usize, b: &DMatrix<f64>, gamma: f64, record_every: usize) -> String {
    let names = |p: &str, k: usize| {
        (0..k)
            .map(|i| format!("\"{p}{i}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let rows = (0..n)
        .map(|i| {
            let row = (0..m)
                .map(|j| format!("{:?}", b[(i, j)]))
                .collect::<Vec<_>>();
            format!("[{}]", row.join(", "))
        })
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        r#"
[data]
time = "t"
states = [{}]
inputs = [{}]

[parameterisation]
type = "full_matrix"
b = [{rows}]

[identifier]
a_m = -2.0

[law]
type = "lyapunov"
gamma = {gamma:?}

[run]
record_every = {record_every}
"#,
        names("x", n),
        names("u", m)
    )
}

/// identify on the log, and the library's run-time-size identifier on the
/// same samples (interpolated updates with RK4, as identify does by default):
/// returns (identify's θ̂, the library's θ̂, the true A).
fn both(n: usize, m: usize, count: usize, gamma: f64) -> (Vec<f64>, DVector<f64>, DMatrix<f64>) {
    let (a, b, ts, xs, us) = plant_log(n, m, count);
    let dir = tempfile::tempdir().unwrap();
    let data = file(dir.path(), "data.csv", &csv(&ts, &xs, &us));
    let cfg = file(dir.path(), "id.toml", &config(n, m, &b, gamma, 1));
    adaptid()
        .arg("identify")
        .arg(&data)
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .code(0);
    let summary = read_json(&dir.path().join("out/summary.json"));
    assert_eq!(summary["completed"], true, "{summary}");
    let cli: Vec<f64> = summary["theta_hat_final"]
        .as_array()
        .expect("theta_hat_final")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();

    let law = Lyapunov::<f64, Dyn>::new(AdaptationGain::scalar(gamma).unwrap());
    let par = FullMatrix::<f64, Dyn, Dyn, Dyn>::new(b).unwrap();
    let mut id = SeriesParallel::builder(DMatrix::identity(n, n) * -2.0, par, law)
        .build()
        .unwrap();
    for k in 1..count {
        id.update_interpolated(
            &mut Rk4,
            (&xs[k - 1], &us[k - 1]),
            (&xs[k], &us[k]),
            ts[k] - ts[k - 1],
        )
        .unwrap();
    }
    (cli, id.estimate().clone(), a)
}

#[test]
fn identify_runs_at_any_size_and_matches_the_library() {
    for (n, m, gamma) in [(9, 1, 5.0), (17, 3, 5.0), (32, 16, 2.0)] {
        let (cli, lib, a) = both(n, m, 2000, gamma);
        assert_eq!(cli.len(), n * n, "{n} states: θ̂ is vec Â");
        // The same arithmetic on the same numbers: the command line's θ̂ is
        // the library's to the last bit, or to a rounding of the JSON.
        let scale = lib.amax().max(1e-300);
        let worst = cli
            .iter()
            .zip(lib.iter())
            .map(|(c, l)| (c - l).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-14 * scale, "{n} states: |Δθ̂| = {worst:e}");
        // And the estimate has moved towards A: ‖Â − A‖_F below ‖A‖_F.
        let a_hat = DMatrix::from_row_slice(n, n, &cli);
        assert!(
            (&a_hat - &a).norm() < a.norm(),
            "{n} states: ‖Â − A‖ = {} against ‖A‖ = {}",
            (&a_hat - &a).norm(),
            a.norm()
        );
    }
}

/// A TOML array of the rows of `m`, each number in its shortest round-trip decimal.
fn toml_rows(m: &DMatrix<f64>) -> String {
    let rows = (0..m.nrows())
        .map(|i| {
            let row = (0..m.ncols())
                .map(|j| format!("{:?}", m[(i, j)]))
                .collect::<Vec<_>>();
            format!("[{}]", row.join(", "))
        })
        .collect::<Vec<_>>();
    format!("[{}]", rows.join(", "))
}

/// A scenario of the plant of [`plant_log`] at n × m, every entry of A
/// unknown, two sinusoids per input channel, and `extra` (noise, solver).
fn scenario(n: usize, m: usize, gamma: f64, simulation: &str, extra: &str) -> String {
    let (a, b, ..) = plant_log(n, m, 1);
    let x0 = values(3, n)
        .iter()
        .map(|v| format!("{:?}", 0.5 * v))
        .collect::<Vec<_>>()
        .join(", ");
    let excitation = (0..m)
        .map(|j| {
            format!(
                "[[excitation]]\ntype = \"sum_of_sinusoids\"\nterms = [{{ amplitude = 1.0, frequency = {:?} }}, {{ amplitude = 1.0, frequency = {:?} }}]\n",
                0.7 + 0.9 * j as f64,
                2.3 + 1.3 * j as f64
            )
        })
        .collect::<String>();
    format!(
        "[plant]\ntype = \"linear\"\na = {}\nb = {}\n\n[parameterisation]\ntype = \"full_matrix\"\n\n[identifier]\na_m = -2.0\n\n[law]\ntype = \"lyapunov\"\ngamma = {gamma:?}\n\n{excitation}\n[simulation]\n{simulation}\nx0 = [{x0}]\n{extra}",
        toml_rows(&a),
        toml_rows(&b)
    )
}

/// The largest |difference| between two estimates files' parameter columns
/// (those named `A[..]`), over rows at equal times.
fn parameter_difference(a: &(Vec<String>, Vec<Vec<f64>>), b: &(Vec<String>, Vec<Vec<f64>>)) -> f64 {
    assert_eq!(a.0, b.0, "same columns");
    assert_eq!(a.1.len(), b.1.len(), "same rows");
    let columns: Vec<usize> = (0..a.0.len())
        .filter(|&k| a.0[k].starts_with("A["))
        .collect();
    let mut worst: f64 = 0.0;
    for (r, s) in a.1.iter().zip(&b.1) {
        assert_eq!(r[0], s[0], "rows at different times");
        for &k in &columns {
            worst = worst.max((r[k] - s[k]).abs());
        }
    }
    worst
}

#[test]
fn simulate_write_data_identify_round_trips_at_1_9_17_and_32_states() {
    for (n, m) in [(1, 1), (9, 1), (17, 3), (32, 16)] {
        let dir = tempfile::tempdir().unwrap();
        // With noise simulate's identifier runs on the measured samples with
        // the interpolated update identify uses, and --write-data holds each
        // sample in its shortest round-trip decimal: the same arithmetic on
        // the same numbers, at 1, 9, 17 and 32 states alike. simulate records every 0.5 = 50 samples,
        // identify every 50th sample: the same rows.
        let sc = file(
            dir.path(),
            "scenario.toml",
            &scenario(
                n,
                m,
                2.0,
                "dt = 0.01\nt_end = 5.0\nrecord_every = 0.5",
                "[noise]\nstd = 1e-3\nseed = 5\n",
            ),
        );
        let data = dir.path().join("data.csv");
        adaptid()
            .args(["simulate", "--out"])
            .arg(dir.path().join("sim"))
            .arg(&sc)
            .arg("--write-data")
            .arg(&data)
            .assert()
            .code(0);
        let summary = read_json(&dir.path().join("sim/summary.json"));
        assert_eq!(summary["mode"], "sampled", "{n} states");
        assert_eq!(summary["completed"], true, "{n} states: {summary}");
        assert_eq!(summary["n"], n);
        let (_, b, ..) = plant_log(n, m, 1);
        let cfg = file(dir.path(), "id.toml", &config(n, m, &b, 2.0, 50));
        adaptid()
            .arg("identify")
            .arg(&data)
            .arg("--config")
            .arg(&cfg)
            .arg("--out")
            .arg(dir.path().join("id"))
            .assert()
            .code(0);
        let sim = read_csv(&dir.path().join("sim/estimates.csv"));
        let id = read_csv(&dir.path().join("id/estimates.csv"));
        let diff = parameter_difference(&sim, &id);
        assert!(diff <= 1e-12, "{n} states: difference {diff:e}");
    }
}

#[test]
fn a_joint_run_at_run_time_sizes_takes_every_solver() {
    // Without noise, plant and identifier integrated together at 17 states
    // by a fixed step, the explicit adaptive pairs
    // and the Rosenbrock method:
    // each completes, and each identifies A to the same estimate within the
    // solvers' tolerances.
    let (n, m) = (17, 3);
    let (a, ..) = plant_log(n, m, 1);
    let mut finals = Vec::new();
    for solver in [
        "integrator = \"rk4\"\ndt = 0.005",
        "integrator = \"dopri5\"\ndt = 0.005\nrtol = 1e-9\natol = 1e-12",
        "integrator = \"dop853\"\ndt = 0.005\nrtol = 1e-9\natol = 1e-12",
        // The one solver that reads the joint state by components (its Jacobian).
        "integrator = \"rodas4\"\ndt = 0.005\nrtol = 1e-9\natol = 1e-12",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let sc = file(
            dir.path(),
            "scenario.toml",
            &scenario(
                n,
                m,
                5.0,
                &format!("{solver}\nt_end = 10.0\nrecord_every = 1.0"),
                "",
            ),
        );
        adaptid()
            .args(["simulate", "--out"])
            .arg(dir.path().join("sim"))
            .arg(&sc)
            .assert()
            .code(0);
        let summary = read_json(&dir.path().join("sim/summary.json"));
        assert_eq!(summary["mode"], "joint", "{solver}");
        assert_eq!(summary["completed"], true, "{solver}: {summary}");
        let theta: Vec<f64> = summary["theta_hat_final"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let a_hat = DMatrix::from_row_slice(n, n, &theta);
        assert!(
            (&a_hat - &a).norm() < a.norm(),
            "{solver}: Â has not moved towards A"
        );
        finals.push(a_hat);
    }
    // RK4 at dt = 0.005 is accurate to ~1e-9 here; the adaptive pairs to their rtol.
    for other in &finals[1..] {
        let diff = (other - &finals[0]).amax();
        assert!(diff < 1e-6, "solvers disagree by {diff:e}");
    }
}

#[test]
fn rodas4_refuses_a_joint_state_whose_jacobian_would_not_fit() {
    // Least squares at 9 states: p = 81, the joint state x, x̂, θ̂, the
    // filters (9 + 1) and the covariance 81² = 6 561, 6 670 components; a
    // dense Jacobian of that is 356 MB.
    let dir = tempfile::tempdir().unwrap();
    let text = scenario(
        9,
        1,
        2.0,
        "integrator = \"rodas4\"\ndt = 0.01\nt_end = 1.0",
        "",
    )
    .replace(
        "[law]\ntype = \"lyapunov\"\ngamma = 2.0",
        "[law]\ntype = \"least_squares\"\ngamma0 = 100.0\nlambda = 2.0\nalpha = 0.1",
    );
    assert!(text.contains("least_squares"));
    let sc = file(dir.path(), "scenario.toml", &text);
    let out = adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--check")
        .assert()
        .failure()
        .get_output()
        .clone();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("simulation.integrator") && err.contains("6670 components"),
        "{err}"
    );
    // Least squares at 6 states and 3 inputs: 12 + 36 + 9 + 36² = 1 353
    // components, a 1 353 × 1 353 factorisation at every step, which ran
    // for hours; refused before it starts.
    let text = scenario(
        6,
        3,
        2.0,
        "integrator = \"rodas4\"\ndt = 0.01\nt_end = 200.0",
        "",
    )
    .replace(
        "[law]\ntype = \"lyapunov\"\ngamma = 2.0",
        "[law]\ntype = \"least_squares\"\ngamma0 = 100.0\nlambda = 2.0\nalpha = 0.1",
    );
    let sc = file(dir.path(), "six.toml", &text);
    adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--check")
        .assert()
        .code(2)
        .stderr(predicates::str::contains("N = 1353 components"));
}
