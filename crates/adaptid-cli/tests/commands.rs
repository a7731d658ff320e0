//! The commands as a user runs them: scenarios of every parameterisation and
//! size, `--json`, the example files the docs use, and no progress bar off a terminal.

mod common;

use common::*;

fn json_of(output: &std::process::Output) -> serde_json::Value {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| panic!("stdout is not JSON: {e}"))
}

#[test]
fn simulate_identifies_the_oscillator_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let sc = file(
        dir.path(),
        "s.toml",
        &oscillator(0.01, 200.0, "").replace("record_every = 0.01", "record_every = 1.0"),
    );
    let out = dir.path().join("out");
    let output = adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    let s = json_of(&output);
    assert_eq!(
        s,
        read_json(&out.join("summary.json")),
        "--json prints the summary file"
    );
    assert_eq!(
        (s["n"].as_u64(), s["m"].as_u64(), s["p"].as_u64()),
        (Some(2), Some(1), Some(4))
    );
    assert_eq!(s["theta_true"], serde_json::json!([0.0, 1.0, -4.0, -0.4]));
    // The core's own doctest identifies this plant to 1e-3 by t = 200; the CLI must too.
    assert!(s["max_abs_theta_error"].as_f64().unwrap() < 1e-3, "{s}");
    let (header, rows) = read_csv(&out.join("estimates.csv"));
    assert_eq!(
        header,
        ["t", "A[0][0]", "A[0][1]", "A[1][0]", "A[1][1]", "eps_x0", "eps_x1"]
    );
    assert_eq!(rows.len(), 201);
    for svg in ["estimates.svg", "errors.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).unwrap();
        assert!(
            text.starts_with("<svg") && text.contains("<polyline"),
            "{svg}"
        );
    }
}

#[test]
fn the_paper_scenario_matches_the_paper_command() {
    let dir = tempfile::tempdir().unwrap();
    let sc = std::fs::read_to_string(root().join("examples/scenarios/paper.toml"))
        .unwrap()
        .replace("t_end = 10.0", "t_end = 2.0");
    let sc = file(dir.path(), "paper.toml", &sc);
    let s = json_of(
        &adaptid()
            .arg("simulate")
            .arg(&sc)
            .arg("--out")
            .arg(dir.path().join("a"))
            .arg("--json")
            .output()
            .unwrap(),
    );
    let p = json_of(
        &adaptid()
            .args(["paper", "--t-end", "2", "--json", "--out"])
            .arg(dir.path().join("b"))
            .output()
            .unwrap(),
    );
    // Same plant, identifier, law, input, RK4 grid; the full-matrix θ̂ read the
    // same way. Equal to rounding (the records are the same floating-point path).
    approx::assert_relative_eq!(
        s["omega_hat_final"].as_f64().unwrap(),
        p["omega_hat_final"].as_f64().unwrap(),
        max_relative = 1e-12
    );
    approx::assert_relative_eq!(
        s["max_abs_a_error"].as_f64().unwrap(),
        p["max_abs_a_error"].as_f64().unwrap(),
        max_relative = 1e-9
    );
}

#[test]
fn affine_and_masked_parameterisations_find_their_parameters() {
    // ẍ = −k x − c ẋ + u with θ = (k, c) = (4, 0.4), written two ways.
    let affine = oscillator(0.01, 200.0, "").replace("record_every = 0.01", "record_every = 1.0").replace(
        "[identifier]",
        r#"[parameterisation]
type = "affine"
a0 = [[0.0, 1.0], [0.0, 0.0]]
b0 = [[0.0], [1.0]]
directions = [{ name = "k", a = [[0.0, 0.0], [-1.0, 0.0]] }, { name = "c", a = [[0.0, 0.0], [0.0, -1.0]] }]

[identifier]"#,
    );
    let masked = oscillator(0.01, 200.0, "").replace("record_every = 0.01", "record_every = 1.0").replace(
        "[identifier]",
        "[parameterisation]\ntype = \"masked\"\nunknown = [\"A[1][0]\", \"A[1][1]\"]\n\n[identifier]",
    );
    let dir = tempfile::tempdir().unwrap();
    for (name, text, truth) in [
        ("affine", affine, [4.0, 0.4]),
        ("masked", masked, [-4.0, -0.4]),
    ] {
        let sc = file(dir.path(), &format!("{name}.toml"), &text);
        let s = json_of(
            &adaptid()
                .arg("simulate")
                .arg(&sc)
                .arg("--out")
                .arg(dir.path().join(name))
                .arg("--json")
                .output()
                .unwrap(),
        );
        assert_eq!(s["parameterisation"], name);
        assert_eq!(s["p"], 2);
        let theta: Vec<f64> = serde_json::from_value(s["theta_hat_final"].clone()).unwrap();
        // Two parameters with Γ = 20: converged far below 1e-6 by t = 200.
        approx::assert_abs_diff_eq!(theta[0], truth[0], epsilon = 1e-6);
        approx::assert_abs_diff_eq!(theta[1], truth[1], epsilon = 1e-6);
        let header = read_csv(&dir.path().join(name).join("estimates.csv")).0;
        if name == "affine" {
            assert_eq!(header[1..3], ["k", "c"]);
        } else {
            assert_eq!(header[1..3], ["A[1][0]", "A[1][1]"]);
        }
    }
}

#[test]
fn the_largest_size_runs_with_every_entry_of_a_and_b_unknown() {
    // n = 8, m = 4, p = 64 + 32 = 96: a chain of stable first-order lags.
    let n = 8;
    let a: Vec<String> = (0..n)
        .map(|i| {
            let row: Vec<String> = (0..n)
                .map(|j| {
                    if i == j {
                        "-1.0".into()
                    } else if j + 1 == i {
                        "0.5".into()
                    } else {
                        "0.0".into()
                    }
                })
                .collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    let b: Vec<String> = (0..n)
        .map(|i| {
            let row: Vec<String> = (0..4)
                .map(|j| {
                    if i / 2 == j {
                        "1.0".into()
                    } else {
                        "0.0".into()
                    }
                })
                .collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    let exc: String = (0..4)
        .map(|j| {
            format!(
                "[[excitation]]\ntype = \"sinusoid\"\namplitude = 1.0\nfrequency = {}\n\n",
                1.0 + j as f64
            )
        })
        .collect();
    let text = format!(
        "[plant]\ntype = \"linear\"\na = [{}]\nb = [{}]\n\n[parameterisation]\ntype = \"full_ab\"\n\n[identifier]\na_m = -2.0\n\n[law]\ntype = \"normalised_lyapunov\"\ngamma = [{}]\nalpha = 0.01\n\n{exc}[simulation]\nintegrator = \"heun\"\ndt = 0.01\nt_end = 5.0\nrecord_every = 1.0\n",
        a.join(", "),
        b.join(", "),
        vec!["2.0"; 96].join(", ")
    );
    let dir = tempfile::tempdir().unwrap();
    let sc = file(dir.path(), "big.toml", &text);
    let s = json_of(
        &adaptid()
            .arg("simulate")
            .arg(&sc)
            .arg("--out")
            .arg(dir.path().join("o"))
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(
        (s["n"].as_u64(), s["m"].as_u64(), s["p"].as_u64()),
        (Some(8), Some(4), Some(96))
    );
    assert_eq!(s["completed"], true);
    assert_eq!(s["integrator"], "heun");
    assert_eq!(s["names"][95], "B[7][3]");
    // The normalised law keeps ε bounded (theory §2); from θ̂(0) = 0 it is of the order of x.
    assert!(s["max_abs_eps_final"].as_f64().unwrap() < 1.0, "{s}");
}

#[test]
fn every_example_scenario_runs() {
    let dir = tempfile::tempdir().unwrap();
    let scenarios = std::fs::read_dir(root().join("examples/scenarios")).unwrap();
    let mut count = 0;
    for entry in scenarios {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let name = path.file_stem().unwrap().to_string_lossy().to_string();
            let s = json_of(
                &adaptid()
                    .arg("simulate")
                    .arg(&path)
                    .arg("--out")
                    .arg(dir.path().join(&name))
                    .arg("--json")
                    .output()
                    .unwrap(),
            );
            assert_eq!(s["completed"], true, "{name}");
            count += 1;
        }
    }
    assert!(count >= 4);
}

#[test]
fn the_example_data_is_identified_and_the_bad_rows_example_behaves_as_documented() {
    let dir = tempfile::tempdir().unwrap();
    let ex = root().join("examples");
    let s = json_of(
        &adaptid()
            .arg("identify")
            .arg(ex.join("data/oscillator.csv"))
            .arg("--config")
            .arg(ex.join("identify/oscillator.toml"))
            .arg("--out")
            .arg(dir.path().join("a"))
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(s["rows_read"], 6001);
    let theta: Vec<f64> = serde_json::from_value(s["theta_hat_final"].clone()).unwrap();
    // Noisy samples (σ = 1e-3) at dt = 0.02: A to about 1e-3.
    for (h, t) in theta.iter().zip([0.0, 1.0, -4.0, -0.4]) {
        approx::assert_abs_diff_eq!(*h, t, epsilon = 5e-3);
    }
    // The strict setup stops at the first bad row (line 5), exit code 1.
    let strict = adaptid()
        .arg("identify")
        .arg(ex.join("data/oscillator_bad_rows.csv"))
        .arg("--config")
        .arg(ex.join("identify/oscillator.toml"))
        .arg("--out")
        .arg(dir.path().join("b"))
        .output()
        .unwrap();
    assert_eq!(strict.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&strict.stderr).contains("oscillator_bad_rows.csv:5:4"));
    let lenient = json_of(
        &adaptid()
            .arg("identify")
            .arg(ex.join("data/oscillator_bad_rows.csv"))
            .arg("--config")
            .arg(ex.join("identify/oscillator_lenient.toml"))
            .arg("--out")
            .arg(dir.path().join("c"))
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(
        (
            lenient["held"]["count"].as_u64(),
            lenient["skipped"]["count"].as_u64(),
            lenient["gaps"]["count"].as_u64()
        ),
        (Some(2), Some(2), Some(1))
    );
}

#[test]
fn no_progress_bar_when_stderr_is_not_a_terminal() {
    // 300 000 steps: long enough for a bar on a terminal, but stderr is a pipe here.
    let dir = tempfile::tempdir().unwrap();
    let sc = file(
        dir.path(),
        "s.toml",
        &oscillator(0.001, 300.0, "").replace("record_every = 0.001", "record_every = 10.0"),
    );
    let output = adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(dir.path().join("o"))
        .output()
        .unwrap();
    assert!(output.status.success());
    assert!(
        output.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn paper_json_prints_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let s = json_of(
        &adaptid()
            .args(["--t-end", "0.5", "--json", "--out"])
            .arg(dir.path())
            .output()
            .unwrap(),
    );
    assert_eq!(s, read_json(&dir.path().join("summary.json")));
    assert_eq!(s["t_end"], 0.5);
}

#[test]
fn every_command_has_help() {
    for cmd in ["paper", "simulate", "identify"] {
        let output = adaptid().args([cmd, "--help"]).output().unwrap();
        assert!(output.status.success());
        assert!(
            String::from_utf8_lossy(&output.stdout).contains("--json"),
            "{cmd}"
        );
    }
}

#[test]
fn the_least_squares_example_identifies_the_oscillator_with_forgetting_and_a_box() {
    let dir = tempfile::tempdir().unwrap();
    let ex = root().join("examples");
    let s = json_of(
        &adaptid()
            .arg("identify")
            .arg(ex.join("data/oscillator.csv"))
            .arg("--config")
            .arg(ex.join("identify/oscillator_least_squares.toml"))
            .arg("--out")
            .arg(dir.path().join("ls"))
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(s["law"], "least_squares");
    assert_eq!(s["modification"], "box_projection");
    let theta: Vec<f64> = serde_json::from_value(s["theta_hat_final"].clone()).unwrap();
    // The same noisy samples as the Lyapunov example above, and the same 5e-3:
    // least squares weighs the whole record, so it is at least as close.
    for (h, t) in theta.iter().zip([0.0, 1.0, -4.0, -0.4]) {
        approx::assert_abs_diff_eq!(*h, t, epsilon = 5e-3);
    }
}

/// `integrator = "rodas4"` on the stiff example (P = 10⁴·I): the L-stable
/// pair reaches the estimate of RK4 at a step ten times below RK4's own
/// limit, in a small fraction of the steps.
#[test]
fn the_stiff_example_under_rodas4_agrees_with_rk4_at_a_small_step() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("examples/scenarios/paper_stiff.toml"))
        .unwrap()
        .replace("t_end = 5.0", "t_end = 2.0");
    let rk4 = text
        .replace("integrator = \"rodas4\"", "integrator = \"rk4\"")
        .replace("rtol = 3e-7", "")
        .replace("atol = 1e-9", "")
        .replace("dt = 1e-4", "dt = 1e-5");
    let run = |name: &str, text: &str| {
        let sc = file(dir.path(), &format!("{name}.toml"), text);
        json_of(
            &adaptid()
                .arg("simulate")
                .arg(&sc)
                .arg("--out")
                .arg(dir.path().join(name))
                .arg("--json")
                .output()
                .unwrap(),
        )
    };
    let (stiff, reference) = (run("rodas4", &text), run("rk4", &rk4));
    assert_eq!(stiff["integrator"], "rodas4");
    assert_eq!(stiff["completed"], true);
    let theta = |s: &serde_json::Value| -> Vec<f64> {
        s["theta_hat_final"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (a, b) = (theta(&stiff), theta(&reference));
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let gap = a
        .iter()
        .zip(&b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
    // rtol = 3e-7 per step; the global error of θ̂ over the run stays within
    // a few hundred local tolerances of its largest entry.
    assert!(
        gap <= 1e-4 * scale,
        "max |θ̂_rodas4 − θ̂_rk4| = {gap:e} (scale {scale})"
    );
    approx::assert_relative_eq!(
        stiff["omega_hat_final"].as_f64().unwrap(),
        reference["omega_hat_final"].as_f64().unwrap(),
        max_relative = 1e-4
    );
    let steps = |s: &serde_json::Value| s["steps"].as_u64().unwrap();
    assert!(
        10 * steps(&stiff) < steps(&reference),
        "rodas4 {} steps, rk4 {}",
        steps(&stiff),
        steps(&reference)
    );
}

/// A report piped into a reader that has gone (`adaptid paper | head -0`)
/// ends the process as SIGPIPE ends any Unix filter: no panic, and the
/// files were written before the report.
#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_the_command_quietly_with_its_files_written() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_adaptid"))
        .args(["paper", "--t-end", "1", "--out"])
        .arg(dir.path().join("o"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The read end closed before the report is printed.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.signal(), Some(13), "{:?} {stderr}", out.status);
    assert!(dir.path().join("o/summary.json").exists());
}
