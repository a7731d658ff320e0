//! `adaptid montecarlo`: the files a small batch writes, results that do not
//! depend on the number of threads, and bad settings refused with exit code 2.

mod common;

use common::*;
use predicates::prelude::*;

/// A short horizon keeps each run at 5 000 RK4 steps.
const SMALL: &str = "t_end = 5.0\ndt = 1e-3\nnoise_std = 1e-5\n\n[plant]\ntype = \"paper\"\n";

/// The first twelve columns of runs.csv; after them come X's upper triangle,
/// Â and the late change of Â ([`columns`]).
const COLUMNS: [&str; 12] = [
    "index",
    "wxy",
    "dxy",
    "omega_z",
    "settle_time",
    "omega_hat",
    "omega_error",
    "a_error",
    "gram_lambda_min",
    "gram_condition",
    "not_identified",
    "error",
];

/// Every column of runs.csv: [`COLUMNS`], then `state_gram[i][j]` for i ≤ j,
/// `a_hat[i][j]` and `late_change[i][j]` row by row.
fn columns() -> Vec<String> {
    let mut names: Vec<String> = COLUMNS.map(String::from).to_vec();
    for i in 0..4 {
        for j in i..4 {
            names.push(format!("state_gram[{i}][{j}]"));
        }
    }
    for m in ["a_hat", "late_change"] {
        for k in 0..16 {
            names.push(format!("{m}[{}][{}]", k / 4, k % 4));
        }
    }
    names
}

fn run(dir: &std::path::Path, scenario: &std::path::Path, out: &str, threads: &str) -> String {
    let out = dir.join(out);
    adaptid()
        .args(["montecarlo"])
        .arg(scenario)
        .args(["--runs", "4", "--seed", "7", "--threads", threads, "--out"])
        .arg(&out)
        .assert()
        .success();
    std::fs::read_to_string(out.join("runs.csv")).unwrap()
}

#[test]
fn a_small_batch_writes_the_summary_the_runs_and_the_histograms() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SMALL);
    let out = dir.path().join("out");
    let assert = adaptid()
        .arg("montecarlo")
        .arg(&scenario)
        .args(["--runs", "4", "--seed", "7", "--json", "--out"])
        .arg(&out)
        .assert()
        .success();
    let printed: serde_json::Value = serde_json::from_slice(&assert.get_output().stdout).unwrap();
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(printed, summary, "--json prints summary.json");
    assert_eq!(summary["runs"], 4);
    assert_eq!(summary["seed"], 7);
    assert_eq!(summary["failed"], 0);
    assert!(summary["unsettled"].as_u64().unwrap() <= 4);
    for key in ["settle_time", "omega_error", "a_error"] {
        let d = &summary[key];
        assert_eq!(d["count"], 4, "{key}");
        for q in ["median", "q05", "q95"] {
            assert!(d.get(q).is_some(), "{key}.{q} missing");
        }
    }
    // The final errors are finite, so their quantiles are numbers, ordered.
    let e = &summary["omega_error"];
    let (q05, median, q95) = (
        e["q05"].as_f64().unwrap(),
        e["median"].as_f64().unwrap(),
        e["q95"].as_f64().unwrap(),
    );
    assert!(q05 <= median && median <= q95, "{e}");
    // The mean of the batch with its standard error and 95 % interval
    // (Student's t, 3 degrees of freedom: t = 3.182 446, which the core's
    // expansion gives low by 3.8·10⁻³, 1.2·10⁻³ of it).
    let (mean, se) = (
        e["mean"].as_f64().unwrap(),
        e["standard_error"].as_f64().unwrap(),
    );
    approx::assert_relative_eq!(
        se,
        e["std_dev"].as_f64().unwrap() / 2.0,
        max_relative = 1e-12
    );
    let ci = e["mean_ci95"].as_array().unwrap();
    let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
    approx::assert_relative_eq!(hi - mean, mean - lo, max_relative = 1e-9);
    approx::assert_relative_eq!((hi - lo) / (2.0 * se), 3.182_446, max_relative = 2e-3);
    assert_eq!(summary["scenario"]["t_end"], 5.0);
    assert_eq!(summary["scenario"]["dt"], 1e-3);
    // Keys left out take the runner's defaults.
    assert_eq!(summary["scenario"]["p_gain"], 300.0);
    assert_eq!(summary["scenario"]["nominal"]["omega_z"], 0.1);

    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), columns().join(","));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), 12 + 10 + 16 + 16);
        assert_eq!(row[0], i.to_string());
        // A settle time is a number in (0, t_end] or empty (never settled).
        if !row[4].is_empty() {
            let t: f64 = row[4].parse().unwrap();
            assert!(t > 0.0 && t <= 5.0, "{t}");
        }
        let omega_hat: f64 = row[5].parse().unwrap();
        let omega_error: f64 = row[6].parse().unwrap();
        let omega: f64 = row[3].parse().unwrap();
        // omega_error is (Ω̂ − Ω)/Ω of the same row, to rounding.
        approx::assert_relative_eq!(omega_error, (omega_hat - omega) / omega, epsilon = 1e-12);
        assert!(row[11].is_empty(), "no run fails: {}", row[11]);
    }
    let unsettled = rows.iter().filter(|r| r[4].is_empty()).count();
    assert_eq!(summary["unsettled"], unsettled as u64);
    for svg in ["omega_error.svg", "a_error.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).unwrap();
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{svg}: {e}"));
    }
}

#[test]
fn the_same_seed_gives_the_same_runs_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SMALL);
    let one = run(dir.path(), &scenario, "one", "1");
    let two = run(dir.path(), &scenario, "two", "2");
    assert_eq!(one, two);
    // A different seed draws different plants.
    let other = dir.path().join("other");
    adaptid()
        .arg("montecarlo")
        .arg(&scenario)
        .args(["--runs", "4", "--seed", "8", "--out"])
        .arg(&other)
        .assert()
        .success();
    assert_ne!(
        one,
        std::fs::read_to_string(other.join("runs.csv")).unwrap()
    );
}

#[test]
fn the_example_scenario_parses() {
    // Checked with a bad --runs, so that nothing is run: the file is read and
    // validated before the options.
    adaptid()
        .arg("montecarlo")
        .arg(root().join("examples/montecarlo/gyroscope.toml"))
        .args(["--runs", "0", "--seed", "1", "--out"])
        .arg(tempfile::tempdir().unwrap().path())
        .assert()
        .code(2)
        .stderr(predicate::str::contains("`--runs`: must be at least 1"));
}

#[test]
fn an_unknown_key_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", "t_end = 5.0\nnoise_sdt = 1e-5\n");
    adaptid()
        .arg("montecarlo")
        .arg(&scenario)
        .args(["--runs", "4", "--seed", "1", "--out"])
        .arg(dir.path().join("out"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("mc.toml:2:1"))
        .stderr(predicate::str::contains("unknown field `noise_sdt`"));
    assert!(!dir.path().join("out").exists(), "nothing is written");
}

#[test]
fn bad_settings_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for (text, runs, threads, expected) in [
        (SMALL, "0", "1", "`--runs`: must be at least 1"),
        (SMALL, "4", "0", "`--threads`: must be at least 1"),
        // A thread count far above any machine's is refused before any
        // thread starts: starting 100 000 threads takes minutes, and a
        // process limit can fail one of them mid-start.
        (
            SMALL,
            "4",
            "100000",
            "`--threads`: 100000 is more than 1024",
        ),
        (SMALL, "4", "1025", "`--threads`: 1025 is more than 1024"),
        ("dt = -1e-3\n", "4", "1", "`dt`"),
        (
            "coupling_spread = 1.5\n",
            "4",
            "1",
            "`coupling_spread`: 1.5 is out of range",
        ),
        (
            "[plant]\ntype = \"linear\"\na = [[0.0]]\nb = [[1.0]]\n",
            "4",
            "1",
            "`plant.type`",
        ),
        (
            "[plant]\ntype = \"gyroscope\"\nwx2 = 1.0\n",
            "4",
            "1",
            "missing field `wy2`",
        ),
    ] {
        let scenario = file(dir.path(), "bad.toml", text);
        adaptid()
            .arg("montecarlo")
            .arg(&scenario)
            .args(["--runs", runs, "--seed", "1", "--threads", threads, "--out"])
            .arg(&out)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(expected));
        assert!(!out.exists(), "{text}: nothing is written");
    }
}

/// `--check` refuses a thread count beyond the limit too, as a run would.
#[test]
fn check_refuses_too_many_threads() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SMALL);
    adaptid()
        .arg("montecarlo")
        .arg(&scenario)
        .args(["--runs", "4", "--seed", "1", "--threads", "5000", "--check"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "`--threads`: 5000 is more than 1024",
        ));
}

/// `--runs` is limited to 10⁶ runs and the batch to 10¹⁰ steps in all: beyond,
/// the error names `--runs` and the count, `--check` included, and nothing is
/// written; within, `--check` says ok without running anything.
#[test]
fn a_batch_beyond_the_run_or_step_limit_is_refused_even_by_check() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let small = file(dir.path(), "small.toml", SMALL);
    let default = file(dir.path(), "default.toml", "[plant]\ntype = \"paper\"\n");
    for (scenario, runs, check, expected) in [
        (
            &small,
            "100000000000",
            true,
            "`--runs`: gives 1.000e11 runs, more than the limit of 1e6",
        ),
        (&small, "1000001", false, "`--runs`: gives 1.000e6 runs"),
        (
            &default,
            "1000000",
            true,
            "`--runs`: gives 4.000e10 steps in all (1000000 runs of 40000 steps), more than the limit of 1e10",
        ),
        (
            &default,
            "250001",
            false,
            "gives 1.000e10 steps in all (250001 runs of 40000 steps)",
        ),
    ] {
        let mut command = adaptid();
        command
            .arg("montecarlo")
            .arg(scenario)
            .args(["--runs", runs, "--seed", "1", "--out"])
            .arg(&out);
        if check {
            command.arg("--check");
        }
        command
            .timeout(std::time::Duration::from_secs(30))
            .assert()
            .code(2)
            .stderr(predicate::str::contains(expected));
        assert!(!out.exists(), "{runs}: nothing is written");
    }
    // At the limits: 10⁶ runs of 5 000 steps (5·10⁹ in all), and 250 000 of 40 000.
    for (scenario, runs, steps) in [(&small, "1000000", 5000), (&default, "250000", 40000)] {
        adaptid()
            .arg("montecarlo")
            .arg(scenario)
            .args(["--runs", runs, "--seed", "1", "--check"])
            .assert()
            .success()
            .stdout(predicate::str::contains(format!(
                "ok ({runs} runs of {steps} steps)"
            )));
    }
}

#[test]
fn the_si_example_runs_and_reports_its_sensitivity_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let assert = adaptid()
        .arg("montecarlo")
        .arg(root().join("examples/montecarlo/gyroscope_physical.toml"))
        .args(["--runs", "12", "--seed", "2024", "--out"])
        .arg(&out)
        .assert()
        .success();
    let stdout = String::from_utf8_lossy(&assert.get_output().stdout).to_string();
    assert!(stdout.contains("sensitivity"), "{stdout}");
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["failed"], 0);
    // six spreads, two outcomes
    assert_eq!(summary["sensitivity"].as_array().unwrap().len(), 12);
    assert_eq!(
        summary["scenario"]["physical"]["spread"]
            .as_array()
            .unwrap()
            .len(),
        6
    );
    assert_eq!(summary["scenario"]["physical"]["nominal"]["k_xy"], 12.779);
    // The nondimensional nominal is the SI one's: k_xx/(m ω₀²).
    approx::assert_relative_eq!(
        summary["scenario"]["nominal"]["wx2"].as_f64().unwrap(),
        63.955 / 0.18,
        max_relative = 1e-15
    );
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let k = header
        .iter()
        .position(|&c| c == "physical.omega_z")
        .unwrap();
    let w = header.iter().position(|&c| c == "omega_z").unwrap();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (si, nd): (f64, f64) = (f[k].parse().unwrap(), f[w].parse().unwrap());
        // Ω_z drawn in rad/s, the run's model has Ω_z/ω₀, ω₀ = 1000 rad/s.
        approx::assert_relative_eq!(nd, si / 1000.0, max_relative = 1e-15);
        assert!((si / 100.0 - 1.0).abs() <= 0.05, "{si}");
    }
}

#[test]
fn an_unknown_spread_parameter_is_located_and_a_negative_drawn_mass_names_its_run() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(
        dir.path(),
        "si.toml",
        "t_end = 1.0\n\n[spread]\nk_xy = { relative = 0.1 }\nmass_x = { relative = 0.1 }\n",
    );
    adaptid()
        .arg("montecarlo")
        .arg(&scenario)
        .args(["--runs", "4", "--seed", "1", "--check"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("si.toml:3"))
        .stderr(predicate::str::contains(
            "spread.mass_x: unknown parameter, expected one of mass, k_xx, k_yy, k_xy, d_xx, d_yy, d_xy, omega_z",
        ));
    let both = file(
        dir.path(),
        "both.toml",
        "[spread]\nk_xy = { relative = 0.1, absolute = 1.0 }\n",
    );
    adaptid()
        .arg("montecarlo")
        .arg(&both)
        .args(["--runs", "4", "--seed", "1", "--check"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("`spread.k_xy`"));
    // σ = 3·m: a third of the draws are negative masses; those runs fail,
    // each naming its index, and the batch exits with 1.
    let negative = file(
        dir.path(),
        "neg.toml",
        "t_end = 0.5\n\n[spread]\nmass = { relative = 3.0, distribution = \"normal\" }\n",
    );
    let out = dir.path().join("out");
    adaptid()
        .arg("montecarlo")
        .arg(&negative)
        .args(["--runs", "12", "--seed", "1", "--out"])
        .arg(&out)
        .assert()
        .code(1);
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let failed: Vec<&str> = text
        .lines()
        .skip(1)
        .filter(|l| l.contains("the drawn gyroscope is not physical"))
        .collect();
    assert!(!failed.is_empty());
    for line in failed {
        let index = line.split(',').next().unwrap();
        assert!(
            line.contains(&format!(
                "run {index}: the drawn gyroscope is not physical: mass must be > 0"
            )),
            "{line}"
        );
    }
}

/// A batch whose Ω̂ has not settled by t_end exits 0 with the statistics, and
/// says so: summary.json's `warnings` and a `WARNING:` line.
#[test]
fn a_batch_that_has_not_settled_warns() {
    let dir = tempfile::tempdir().unwrap();
    // P = 300·I settles after about 8 at the earliest (docs/monte-carlo.md).
    let scenario = file(dir.path(), "mc.toml", "t_end = 2.0\ndt = 1e-3\n");
    let out = dir.path().join("out");
    let assert = adaptid()
        .arg("montecarlo")
        .arg(&scenario)
        .args(["--runs", "4", "--seed", "7", "--out"])
        .arg(&out)
        .assert()
        .success();
    let stdout = String::from_utf8_lossy(&assert.get_output().stdout).into_owned();
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["unsettled"], 4, "{summary}");
    let warnings: Vec<&str> = summary["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    let settle = warnings
        .iter()
        .find(|w| w.contains("have not settled"))
        .unwrap_or_else(|| panic!("no settle warning in {warnings:?}"));
    assert!(settle.starts_with("4 of 4 runs"), "{settle}");
    for w in &warnings {
        assert!(stdout.contains(&format!("WARNING: {w}")), "{stdout}");
    }
}

/// The shipped scenario settles in every run: no settle warning.
#[test]
fn the_example_scenario_settles_without_a_settle_warning() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    adaptid()
        .arg("montecarlo")
        .arg(root().join("examples/montecarlo/gyroscope.toml"))
        .args(["--runs", "8", "--seed", "2024", "--out"])
        .arg(&out)
        .assert()
        .success();
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["unsettled"], 0, "{summary}");
    assert_eq!(summary["warnings"], serde_json::json!([]), "{summary}");
}

/// `sample_interval` once set how often Ω̂ was sampled for the settle time
/// (which then depended on it); it is refused, located, not silently ignored.
#[test]
fn sample_interval_is_refused_as_no_longer_used() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(
        dir.path(),
        "old.toml",
        "t_end = 5.0\nsample_interval = 0.01\n",
    );
    adaptid()
        .arg("montecarlo")
        .arg(&scenario)
        .args(["--runs", "4", "--seed", "1", "--out"])
        .arg(dir.path().join("out"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("old.toml:2:"))
        .stderr(predicate::str::contains(
            "`sample_interval` is no longer used: the settle time is read at every step of dt",
        ));
    assert!(!dir.path().join("out").exists(), "nothing is written");
}
