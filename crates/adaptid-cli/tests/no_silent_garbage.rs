//! Exit code 0 means the result can be trusted: runs that the step guard, the
//! divergence bound or the outlier check stopped or repaired never pass as
//! results, and each says what to change.

mod common;

use std::path::Path;

use common::*;

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `examples/scenarios/paper.toml` (four states) with the `[simulation]` table replaced.
fn paper_scenario(simulation: &str) -> String {
    let text = std::fs::read_to_string(root().join("examples/scenarios/paper.toml")).unwrap();
    let head = text.split("[simulation]").next().unwrap();
    format!("{head}[simulation]\n{simulation}\n")
}

#[test]
fn paper_with_a_step_beyond_the_stability_limit_is_refused_naming_dt() {
    let dir = tempfile::tempdir().unwrap();
    let out = adaptid()
        .args(["paper", "--dt", "30", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("`--dt`"), "{err}");
    assert!(err.contains("stability limit"), "{err}");
}

#[test]
fn simulate_with_dt_100_on_four_states_is_refused_naming_simulation_dt() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(
        dir.path(),
        "s.toml",
        &paper_scenario("integrator = \"rk4\"\ndt = 100.0\nt_end = 1000.0\nrecord_every = 100.0"),
    );
    let out = adaptid()
        .arg("simulate")
        .arg(&scenario)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("simulation.dt"), "{err}");
    assert!(err.contains("stability limit"), "{err}");
}

#[test]
fn montecarlo_with_dt_30_counts_the_failed_runs_and_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(
        dir.path(),
        "mc.toml",
        "dt = 30.0\nt_end = 300.0\nsample_interval = 30.0\n",
    );
    let out = adaptid()
        .arg("montecarlo")
        .arg(&scenario)
        .args(["--runs", "4", "--seed", "1", "--threads", "1", "--out"])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let summary = read_json(&dir.path().join("out/summary.json"));
    assert_eq!(summary["failed"], 4, "{summary}");
    assert!(err.contains("4 of 4 runs failed"), "{err}");
    assert!(stdout_of(&out).contains("WARNING: 4 of 4 runs failed"));
}

/// Every `stride`-th row of examples/data/oscillator.csv.
fn decimated(dir: &Path, stride: usize) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root().join("examples/data/oscillator.csv")).unwrap();
    let mut lines = text.lines();
    let mut s = format!("{}\n", lines.next().unwrap());
    for l in lines.step_by(stride) {
        s += l;
        s.push('\n');
    }
    file(dir, &format!("every{stride}.csv"), &s)
}

/// examples/identify/oscillator.toml without `max_gap` and `gap`, with Γ = `gamma`.
fn oscillator_setup(dir: &Path, gamma: f64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root().join("examples/identify/oscillator.toml")).unwrap();
    let s: String = text
        .lines()
        .filter(|l| !l.starts_with("max_gap") && !l.starts_with("gap "))
        .map(|l| {
            if l.starts_with("gamma") {
                format!("gamma = {gamma}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert!(!s.contains("max_gap") && s.contains(&format!("gamma = {gamma}")));
    file(dir, &format!("osc{gamma}.toml"), &s)
}

#[test]
fn identify_on_coarsely_sampled_data_with_a_high_gain_is_sane_or_stops() {
    // The true A of the log is [[0, 1], [-4, -0.4]]: |θ| ≤ 4. A result that
    // exits 0 must be within ten times that.
    let dir = tempfile::tempdir().unwrap();
    for (stride, gamma) in [(25, 200.0), (50, 200.0), (50, 20.0)] {
        let data = decimated(dir.path(), stride);
        let config = oscillator_setup(dir.path(), gamma);
        let out_dir = dir.path().join(format!("out{stride}_{gamma}"));
        let out = adaptid()
            .arg("identify")
            .arg(&data)
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(&out_dir)
            .output()
            .unwrap();
        let code = out.status.code();
        let summary = read_json(&out_dir.join("summary.json"));
        let theta: Vec<f64> = summary["theta_hat_final"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let max = theta.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let (_, rows) = read_csv(&out_dir.join("estimates.csv"));
        println!(
            "every {stride}th row, gamma {gamma}: exit {code:?}, max |θ̂| {max:.3e}, {} rows, stopped {}",
            rows.len(),
            summary["stopped"]
        );
        assert!(theta.iter().all(|v| v.is_finite()));
        // Every estimate written is within the same bound, up to the stop.
        for r in &rows {
            assert!(r.iter().all(|v| v.is_finite()));
        }
        match code {
            Some(0) => {
                assert!(max <= 40.0, "exit 0 with max |θ̂| = {max:e}");
                for r in &rows {
                    assert!(r[1..5].iter().all(|v| v.abs() <= 40.0), "{r:?}");
                }
            }
            Some(1) => {
                assert!(summary["stopped"].is_object(), "{summary}");
                assert!(!rows.is_empty());
            }
            other => panic!("exit {other:?}: {}", stderr_of(&out)),
        }
    }
}

/// Runs `identify` on `data` with `config`; (exit code, summary, stderr).
fn run_identify(
    data: &Path,
    config: &Path,
    out: &Path,
) -> (Option<i32>, serde_json::Value, String) {
    let o = adaptid()
        .arg("identify")
        .arg(data)
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    (
        o.status.code(),
        read_json(&out.join("summary.json")),
        stderr_of(&o),
    )
}

fn theta_of(summary: &serde_json::Value) -> Vec<f64> {
    summary["theta_hat_final"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// examples/data/oscillator.csv as lines (header first).
fn oscillator_lines() -> Vec<String> {
    std::fs::read_to_string(root().join("examples/data/oscillator.csv"))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn a_gross_outlier_is_caught_by_the_check_that_is_always_on() {
    let dir = tempfile::tempdir().unwrap();
    let lines = oscillator_lines();
    let x1: Vec<f64> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    let rms = (x1.iter().map(|v| v * v).sum::<f64>() / x1.len() as f64).sqrt();
    let row = 3000; // a data row, 1-based after the header: line 3001
    let mut bad = lines.clone();
    let mut f: Vec<String> = bad[row].split(',').map(str::to_string).collect();
    f[2] = (2000.0 * rms).to_string();
    bad[row] = f.join(",");
    let mut without = lines.clone();
    without.remove(row);
    let bad_file = file(dir.path(), "bad.csv", &(bad.join("\n") + "\n"));
    let without_file = file(dir.path(), "without.csv", &(without.join("\n") + "\n"));
    let config = root().join("examples/identify/oscillator.toml");

    let (code, summary, err) = run_identify(&bad_file, &config, &dir.path().join("bad"));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(summary["outliers"]["count"], 1, "{}", summary["outliers"]);
    assert_eq!(summary["outliers"]["first"][0]["line"], row as u64 + 1);
    assert_eq!(summary["outliers"]["first"][0]["column"], 3);
    assert!(
        err.contains("outlier") && err.contains("(skipped)"),
        "{err}"
    );
    assert_eq!(summary["policies"]["outliers"]["k"], 1000.0);
    let (code2, clean, _) = run_identify(&without_file, &config, &dir.path().join("without"));
    assert_eq!(code2, Some(0));
    assert_eq!(clean["outliers"]["count"], 0);
    // Skipping undoes the step to the outlier: the estimate of the data
    // without it (to rounding: measured 2e-15).
    for (a, b) in theta_of(&summary).iter().zip(theta_of(&clean)) {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} {b}");
    }
    assert_eq!(summary["samples_used"], clean["samples_used"]);

    // Under `stop` it stops there, with exit 1.
    let text = std::fs::read_to_string(&config).unwrap().replace(
        "gap = \"stop\"",
        "gap = \"stop\"\noutliers = { k = 1000.0, policy = \"stop\" }",
    );
    let strict = file(dir.path(), "strict.toml", &text);
    let (code3, stopped, _) = run_identify(&bad_file, &strict, &dir.path().join("strict"));
    assert_eq!(code3, Some(1));
    assert_eq!(stopped["stopped"]["line"], row as u64 + 1);
}

#[test]
fn a_six_sigma_check_on_clean_data_flags_few_samples() {
    let dir = tempfile::tempdir().unwrap();
    let config = root().join("examples/identify/oscillator.toml");
    // Without max_gap: a skipped sample must not turn into a gap that stops the run.
    let text = std::fs::read_to_string(oscillator_setup(dir.path(), 20.0))
        .unwrap()
        .replace(
            "bad_sample",
            "outliers = { k = 6.0, policy = \"skip\" }\nbad_sample",
        );
    let six = file(dir.path(), "six.toml", &text);
    let data = root().join("examples/data/oscillator.csv");
    let (code, summary, err) = run_identify(&data, &six, &dir.path().join("six"));
    assert_eq!(code, Some(0), "{err}");
    let flagged = summary["outliers"]["count"].as_u64().unwrap();
    let used = summary["samples_used"].as_u64().unwrap();
    println!(
        "k = 6 on the clean log: {flagged} of {} samples flagged",
        used + flagged
    );
    assert!(flagged <= 120, "{flagged} of 6001 flagged");
    let (_, gross, _) = run_identify(&data, &config, &dir.path().join("gross"));
    assert_eq!(gross["outliers"]["count"], 0);
}

fn simulate_summary(scenario: &Path, out: &Path) -> (serde_json::Value, String) {
    let o = adaptid()
        .arg("simulate")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr_of(&o));
    (read_json(&out.join("summary.json")), stdout_of(&o))
}

#[test]
fn a_poorly_excited_run_warns_naming_the_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let (s, report) = simulate_summary(
        &root().join("examples/scenarios/three_state_full_ab.toml"),
        dir.path(),
    );
    let id = &s["identifiability"];
    println!("{id}");
    assert_eq!(id["rank"], 15);
    assert!(id["condition"].as_f64().unwrap() > 1e3);
    assert!(!id["poorly_excited"].as_array().unwrap().is_empty());
    let warning = id["warning"].as_str().unwrap();
    assert!(warning.contains("not identified"), "{warning}");
    assert!(
        warning.contains("A[") || warning.contains("B["),
        "{warning}"
    );
    assert!(report.contains("WARNING"), "{report}");
}

#[test]
fn well_excited_runs_do_not_warn() {
    let dir = tempfile::tempdir().unwrap();
    let (s, report) = simulate_summary(
        &root().join("examples/scenarios/oscillator.toml"),
        &dir.path().join("sim"),
    );
    let id = &s["identifiability"];
    println!("simulate oscillator: {id}");
    assert_eq!(id["rank"], 4);
    assert!(id["condition"].as_f64().unwrap() < 10.0);
    assert!(id["warning"].is_null(), "{id}");
    assert!(!report.contains("WARNING"), "{report}");

    let (code, summary, err) = run_identify(
        &root().join("examples/data/oscillator.csv"),
        &root().join("examples/identify/oscillator.toml"),
        &dir.path().join("id"),
    );
    assert_eq!(code, Some(0), "{err}");
    let id = &summary["identifiability"];
    println!("identify oscillator.csv: {id}");
    assert_eq!(id["rank"], 4);
    assert!(id["warning"].is_null(), "{id}");
}
