//! The main job as a user runs it: the binary, its files and its errors.

use std::process::Command;

fn adaptid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_adaptid"))
}

#[test]
fn paper_writes_the_summary_and_the_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let status = adaptid()
        .args(["paper", "--t-end", "2", "--p-gain", "300", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let stdout = String::from_utf8(status.stdout).unwrap();
    assert!(stdout.contains("Ω̂ final"), "{stdout}");

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "omega_true",
        "omega_hat_final",
        "settle_time_2pct",
        "peak_omega_hat",
        "max_abs_a_error",
        "max_abs_eps_final",
        "p_gain",
        "t_end",
        "dt",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["p_gain"], 300.0);
    assert_eq!(summary["t_end"], 2.0);
    assert_eq!(summary["omega_true"], 0.1);

    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,eps1,eps2,eps3,eps4,omega_hat,wx2_hat,wy2_hat,wxy_hat"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 201); // t = 0, 0.01, …, 2
                                 // Row 0 is the initial estimate 0.9·A: Ω̂ = 0.09, ω̂_x² = 0.9·355.3.
    approx::assert_relative_eq!(rows[0][5], 0.09, max_relative = 1e-12);
    approx::assert_relative_eq!(rows[0][6], 0.9 * 355.3, max_relative = 1e-12);
    assert_eq!(rows[200][0], 2.0);
}

#[test]
fn the_default_command_is_paper() {
    let dir = tempfile::tempdir().unwrap();
    let status = adaptid()
        .args(["--t-end", "0.5", "--out"])
        .arg(dir.path())
        .status()
        .unwrap();
    assert!(status.success());
    assert!(dir.path().join("summary.json").exists());
}

#[test]
fn bad_settings_are_reported_not_panicked() {
    let dir = tempfile::tempdir().unwrap();
    let output = adaptid()
        .args(["paper", "--dt", "-1", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(stderr.contains("dt must be finite and > 0"), "{stderr}");
    assert!(!dir.path().join("summary.json").exists());
}

/// A step or a horizon in the wrong unit would run for hours: more than 10⁸
/// steps (or 10⁷ recorded rows) is refused at once, naming the option and the
/// count, and nothing is written.
#[test]
fn a_run_beyond_the_step_limit_is_refused_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (
            &["--dt", "1e-12"][..],
            "`--dt`: gives 6.000e13 steps (--t-end 60 / --dt 0.000000000001), more than the limit of 1e8",
        ),
        (
            &["--t-end", "1e9"][..],
            "`--t-end`: gives 1.000e13 steps (--t-end 1000000000 / --dt 0.0001), more than the limit of 1e8",
        ),
        // Both changed: the step is named.
        (
            &["--t-end", "1e3", "--dt", "1e-6"][..],
            "`--dt`: gives 1.000e9 steps",
        ),
        (
            &["--t-end", "5e3", "--record-interval", "1e-4"][..],
            "`--record-interval`: gives 5.000e7 recorded rows",
        ),
    ] {
        // Refused before running: a run would be killed by the timeout.
        let output = assert_cmd::Command::new(env!("CARGO_BIN_EXE_adaptid"))
            .arg("paper")
            .args(args)
            .arg("--out")
            .arg(dir.path().join("out"))
            .timeout(std::time::Duration::from_secs(20))
            .output()
            .unwrap();
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!dir.path().join("out").exists(), "{args:?}: nothing written");
    }
    // Just past the limit (10⁸ + 100 steps) is refused too; a run at the
    // limit would take minutes, so it is not tried here.
    let output = assert_cmd::Command::new(env!("CARGO_BIN_EXE_adaptid"))
        .args(["paper", "--t-end", "10000.01", "--out"])
        .arg(dir.path().join("out"))
        .timeout(std::time::Duration::from_secs(20))
        .output()
        .unwrap();
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("gives 1.000e8 steps"), "{stderr}");
}

/// Runs `paper` with `args` into `out` and returns its stdout and summary.json.
fn paper_run(args: &[&str], out: &std::path::Path) -> (String, serde_json::Value) {
    let output = adaptid()
        .arg("paper")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (String::from_utf8(output.stdout).unwrap(), summary)
}

/// The settle time, peak and overshoot are of Ω̂ at every step: a record
/// interval ten times the default (whose records miss the peak, as
/// adaptid-mems' paper_study test checks) gives the same figures.
#[test]
fn the_settle_time_peak_and_overshoot_do_not_depend_on_the_record_interval() {
    let dir = tempfile::tempdir().unwrap();
    // P = 300·I settles in about 13 (docs/monte-carlo.md); dt = 1e-3 is stable there.
    let base = ["--p-gain", "300", "--dt", "1e-3", "--t-end", "20"];
    let run = |interval: &str| {
        let args: Vec<&str> = base
            .iter()
            .copied()
            .chain(["--record-interval", interval])
            .collect();
        paper_run(&args, &dir.path().join(interval))
    };
    let (stdout, fine) = run("0.01");
    let (_, coarse) = run("0.1");
    assert!(
        fine["settle_time_2pct"].is_f64(),
        "settles by T = 20: {fine}"
    );
    for key in ["settle_time_2pct", "peak_omega_hat", "overshoot"] {
        assert_eq!(fine[key], coarse[key], "{key}");
    }
    assert_eq!(fine["warnings"], serde_json::json!([]), "{fine}");
    assert!(!stdout.contains("WARNING"), "{stdout}");
}

/// Exit code 0 with an estimate that has not converged says so: at the
/// default P = 100·I, Ω̂ settles after about 30, so T = 5 is too short.
#[test]
fn a_run_too_short_to_settle_warns() {
    let dir = tempfile::tempdir().unwrap();
    let (stdout, summary) = paper_run(&["--t-end", "5"], &dir.path().join("text"));
    assert!(summary["settle_time_2pct"].is_null(), "{summary}");
    let warnings = summary["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{summary}");
    let warning = warnings[0].as_str().unwrap();
    assert!(warning.contains("has not settled"), "{warning}");
    assert!(stdout.contains(&format!("WARNING: {warning}")), "{stdout}");
    // --json prints the same object, warnings included.
    let out = dir.path().join("json");
    let output = adaptid()
        .args(["paper", "--t-end", "5", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(output.status.success());
    let printed: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(printed["warnings"], summary["warnings"]);
}

/// The default run (T = 60) settles: no warning.
#[test]
fn the_default_run_settles_without_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let (stdout, summary) = paper_run(&[], dir.path());
    assert!(summary["settle_time_2pct"].is_f64(), "{summary}");
    assert_eq!(summary["warnings"], serde_json::json!([]), "{summary}");
    assert!(!stdout.contains("WARNING"), "{stdout}");
}
