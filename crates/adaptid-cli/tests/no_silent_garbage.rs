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
    let scenario = file(dir.path(), "mc.toml", "dt = 30.0\nt_end = 300.0\n");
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

#[test]
fn a_log_sampled_coarsely_for_the_estimated_dynamics_warns() {
    // The log's plant has |λ| = 2 at Δt = 0.02. Every 25th row is Δt = 0.5:
    // |λ|·Δt ≈ 1, where the interpolation between samples biases Â.
    let dir = tempfile::tempdir().unwrap();
    let config = oscillator_setup(dir.path(), 20.0);
    let coarse = decimated(dir.path(), 25);
    let (_, summary, err) = run_identify(&coarse, &config, &dir.path().join("coarse"));
    let warnings = summary["data_warnings"].as_array().unwrap();
    let sampling: Vec<&str> = warnings
        .iter()
        .filter_map(|w| w.as_str())
        .filter(|w| w.contains("sampled coarsely"))
        .collect();
    assert_eq!(sampling.len(), 1, "{summary} {err}");
    assert!(
        sampling[0].contains("Δt = 0.5000") && sampling[0].contains("ω·Δt = 1.0"),
        "{}",
        sampling[0]
    );
    // Every 5th row, |λ|·Δt ≈ 0.2: no such warning.
    let fine = decimated(dir.path(), 5);
    let (code, summary, err) = run_identify(&fine, &config, &dir.path().join("fine"));
    assert_eq!(code, Some(0), "{err}");
    let text = summary["data_warnings"].to_string();
    assert!(!text.contains("sampled coarsely"), "{text}");
}

#[test]
fn a_log_too_large_for_the_gram_sums_warns_instead_of_passing_with_nan() {
    // The log of an unstable plant (eigenvalues 1 ± 1.7i) grows to ~1e156
    // before `simulate` stops: z zᵀ overflows, and G with it.
    let dir = tempfile::tempdir().unwrap();
    let law = "[law]\ntype = \"least_squares\"\ngamma0 = 100.0\nlambda = 2.0\nalpha = 1.0\n";
    let scenario = file(
        dir.path(),
        "unstable.toml",
        &format!(
            "[plant]\ntype = \"linear\"\na = [[0.0, 1.0], [-4.0, 2.0]]\nb = [[0.0], [1.0]]\n\
             [parameterisation]\ntype = \"full_matrix\"\n[identifier]\na_m = -2.0\nq = 1.0\n{law}\
             [[excitation]]\ntype = \"sinusoid\"\namplitude = 1.0\nfrequency = 1.0\n\
             [noise]\nstd = 1e-3\nseed = 1\n\
             [simulation]\nintegrator = \"rk4\"\ndt = 0.01\nt_end = 400.0\nrecord_every = 1.0\n"
        ),
    );
    let data = dir.path().join("unstable.csv");
    write_log(&scenario, &dir.path().join("sim"), &data, 1);
    let config = file(
        dir.path(),
        "id.toml",
        &format!(
            "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
             [parameterisation]\ntype = \"full_matrix\"\nb = [[0.0], [1.0]]\n\
             [identifier]\na_m = -2.0\nq = 1.0\n{law}"
        ),
    );
    let (code, summary, err) = run_identify(&data, &config, &dir.path().join("id"));
    // The run itself completes (least squares follows the growth); it is
    // the report that must say the result cannot be trusted.
    assert_eq!(code, Some(0), "{err}");
    let id = &summary["identifiability"];
    assert!(id.is_object() && id["lambda_min"].is_null(), "{id}");
    let warning = id["warning"].as_str().unwrap_or_default();
    assert!(
        warning.contains("Gram matrix G = Σ ΦᵀΦ·Δt overflowed"),
        "the overflow is not named: {summary} {err}"
    );
}

#[test]
fn an_estimate_that_never_moved_on_a_smooth_log_at_ten_samples_a_period_warns() {
    // A noise-free log of ẍ = −9x − 0.6ẋ + u kept at every 20th step
    // (Δt = 0.2, about ten samples a period): the second differences alone
    // read the curvature as noise 0.045, and ε = 0.19 of a θ̂ that never left
    // θ̂(0) passed as converged. The higher differences see through it.
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(
        dir.path(),
        "plant.toml",
        "[plant]\ntype = \"linear\"\na = [[0.0, 1.0], [-9.0, -0.6]]\nb = [[0.0], [1.0]]\n\
         [identifier]\na_m = -2.0\nq = 1.0\n[law]\ntype = \"lyapunov\"\ngamma = 20.0\n\
         [[excitation]]\ntype = \"sum_of_sinusoids\"\n\
         terms = [{ amplitude = 2.0, frequency = 1.0 }, { amplitude = 2.0, frequency = 2.5 }]\n\
         [simulation]\nintegrator = \"rk4\"\ndt = 0.01\nt_end = 100.0\n",
    );
    let full = dir.path().join("full.csv");
    write_log(&scenario, &dir.path().join("sim"), &full, 0);
    let text = std::fs::read_to_string(&full).unwrap();
    let mut lines = text.lines();
    let mut coarse = format!("{}\n", lines.next().unwrap());
    for l in lines.step_by(20) {
        coarse += l;
        coarse.push('\n');
    }
    let data = file(dir.path(), "every20.csv", &coarse);
    let config = |name: &str, start_and_gain: &str| {
        file(
            dir.path(),
            name,
            &format!(
                "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
                 [parameterisation]\ntype = \"full_matrix\"\nb = [[0.0], [1.0]]\n{start_and_gain}"
            ),
        )
    };
    let still = config(
        "still.toml",
        "[identifier]\na_m = -2.0\nq = 1.0\ntheta0 = [0.5, 0.5, -6.0, -1.0]\n\
         [law]\ntype = \"lyapunov\"\ngamma = 0.001\n",
    );
    let (code, summary, err) = run_identify(&data, &still, &dir.path().join("still"));
    assert_eq!(code, Some(0), "{err}");
    let theta = theta_of(&summary);
    assert!((theta[2] + 6.0).abs() < 0.1, "θ̂ stays near θ̂(0): {theta:?}");
    let prediction = &summary["prediction"];
    assert_eq!(
        prediction["unconverged"].as_array().unwrap().len(),
        2,
        "{prediction}"
    );
    assert!(prediction["warning"]
        .as_str()
        .unwrap()
        .contains("θ̂ has not converged"));
    // The same log with a gain that converges: no such warning.
    let moving = config(
        "moving.toml",
        "[identifier]\na_m = -2.0\nq = 1.0\n[law]\ntype = \"lyapunov\"\ngamma = 20.0\n",
    );
    let (code, summary, err) = run_identify(&data, &moving, &dir.path().join("moving"));
    assert_eq!(code, Some(0), "{err}");
    let theta = theta_of(&summary);
    assert!((theta[2] + 9.0).abs() < 0.5, "{theta:?}");
    assert!(summary["prediction"]["warning"].is_null(), "{summary}");
}

#[test]
fn an_estimate_far_from_a_least_squares_fit_of_the_same_data_warns() {
    // ẍ = −9x − 0.6ẋ + 2u with σ = 0.01 noise; A[1][0] and A[1][1] unknown.
    // A fast A_m (−50) keeps ε near the noise whatever θ̂ is, so a gain of
    // 10⁻³ that never leaves θ̂(0) = (−5, −0.3), or a box that keeps A[1][0]
    // above −6, passed every other check with exit 0.
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(
        dir.path(),
        "plant.toml",
        "[plant]\ntype = \"linear\"\na = [[0.0, 1.0], [-9.0, -0.6]]\nb = [[0.0], [2.0]]\n\
         [identifier]\na_m = -2.0\n[law]\ntype = \"lyapunov\"\n\
         [[excitation]]\ntype = \"sum_of_sinusoids\"\n\
         terms = [{ amplitude = 1.0, frequency = 1.1 }, { amplitude = 1.0, frequency = 4.3, phase = 0.5 }]\n\
         [noise]\nstd = 0.01\nseed = 5\n[simulation]\ndt = 0.01\nt_end = 100.0\n",
    );
    let data = dir.path().join("log.csv");
    write_log(&scenario, &dir.path().join("sim"), &data, 0);
    let config = |name: &str, rest: &str| {
        file(
            dir.path(),
            name,
            &format!(
                "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
                 [parameterisation]\ntype = \"masked\"\nunknown = [\"A[1][0]\", \"A[1][1]\"]\n\
                 a0 = [[0.0, 1.0], [-9.0, -0.6]]\nb0 = [[0.0], [2.0]]\n{rest}"
            ),
        )
    };
    let stuck = config(
        "stuck.toml",
        "[identifier]\na_m = -50.0\ntheta0 = [-5.0, -0.3]\n[law]\ntype = \"lyapunov\"\ngamma = 1e-3\n",
    );
    let (code, summary, err) = run_identify(&data, &stuck, &dir.path().join("stuck"));
    assert_eq!(code, Some(0), "{err}");
    let fit = &summary["least_squares_fit"];
    let theta: Vec<f64> = fit["theta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    // The fit finds the plant, within four of its standard errors (0.004
    // and 0.0014; it is 1.5 and 2.2 of them off: the noise, and the
    // midpoint's bias of (ωΔt)²/12). Taken as white, the residuals had
    // given 0.061 and 0.022, sixteen times as much.
    let se: Vec<f64> = fit["standard_errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (theta[0] + 9.0).abs() < 4.0 * se[0] && (theta[1] + 0.6).abs() < 4.0 * se[1],
        "{fit}"
    );
    assert!(se[0] < 0.01 && se[1] < 0.004, "{fit}");
    assert_eq!(fit["disagree"].as_array().unwrap().len(), 2, "{fit}");
    let warnings = summary["data_warnings"].to_string();
    assert!(
        warnings.contains("θ̂ disagrees with a least-squares fit"),
        "{warnings}"
    );
    // A box that excludes the plant: A[1][0] held at −6.
    let boxed = config(
        "box.toml",
        "[identifier]\na_m = -20.0\ntheta0 = [-5.0, -0.3]\n[law]\ntype = \"least_squares\"\n\
         gamma0 = 1e4\nlambda = 2.0\nalpha = 1.0\n\
         modification = { type = \"box_projection\", lo = [-6.0, -1.0], hi = [0.0, 0.0] }\n",
    );
    let (_, summary, err) = run_identify(&data, &boxed, &dir.path().join("box"));
    let disagree = summary["least_squares_fit"]["disagree"].to_string();
    assert!(disagree.contains("A[1][0]"), "{disagree} {err}");
    // A gain that converges: θ̂ agrees with the fit, and nothing is said.
    let fine = config(
        "fine.toml",
        "[identifier]\na_m = -2.0\ntheta0 = [-5.0, -0.3]\n[law]\ntype = \"lyapunov\"\ngamma = 50.0\n",
    );
    let (code, summary, err) = run_identify(&data, &fine, &dir.path().join("fine"));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        summary["least_squares_fit"]["disagree"]
            .as_array()
            .unwrap()
            .is_empty(),
        "{summary}"
    );
}

#[test]
fn a_parameter_on_a_state_that_carries_only_noise_warns() {
    // ẍ = −9x − 0.6ẋ + 2u, and a third state ẋ₂ = −x₂ that nothing drives
    // and that starts at 0: the log shows it as σ = 0.01 noise alone. With
    // A[2][2] the one unknown, the Gram matrix has condition 1 and the
    // least-squares fit an interval around 0, so θ̂ far from −1 passed with
    // exit 0 and no word.
    let dir = tempfile::tempdir().unwrap();
    let a = "[[0.0, 1.0, 0.0], [-9.0, -0.6, 0.0], [0.0, 0.0, -1.0]]";
    let scenario = |name: &str, x0: &str| {
        file(
            dir.path(),
            name,
            &format!(
                "[plant]\ntype = \"linear\"\na = {a}\nb = [[0.0], [2.0], [0.0]]\n\
                 [identifier]\na_m = -2.0\n[law]\ntype = \"lyapunov\"\n\
                 [[excitation]]\ntype = \"sum_of_sinusoids\"\n\
                 terms = [{{ amplitude = 1.0, frequency = 1.1 }}, {{ amplitude = 1.0, frequency = 4.3, phase = 0.5 }}]\n\
                 [noise]\nstd = 0.01\nseed = 5\n[simulation]\ndt = 0.01\nt_end = 100.0\n{x0}"
            ),
        )
    };
    let data = dir.path().join("log.csv");
    write_log(
        &scenario("plant.toml", ""),
        &dir.path().join("sim"),
        &data,
        0,
    );
    let config_at = |name: &str, unknown: &str, gamma: f64| {
        file(
            dir.path(),
            name,
            &format!(
                "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\", \"x2\"]\ninputs = [\"u0\"]\n\
                 [parameterisation]\ntype = \"masked\"\nunknown = [{unknown}]\n\
                 a0 = {a}\nb0 = [[0.0], [2.0], [0.0]]\n\
                 [identifier]\na_m = -2.0\n[law]\ntype = \"lyapunov\"\ngamma = {gamma:?}\n"
            ),
        )
    };
    let config = |name: &str, unknown: &str| config_at(name, unknown, 50.0);
    let unexcited = config("unexcited.toml", "\"A[2][2]\"");
    let (code, summary, err) = run_identify(&data, &unexcited, &dir.path().join("unexcited"));
    assert_eq!(code, Some(0), "{err}");
    let warnings = summary["data_warnings"].to_string();
    assert!(
        warnings.contains("no signal above their measurement noise")
            && warnings.contains("x2 (RMS")
            && warnings.contains("A[2][2]"),
        "{warnings}"
    );
    // The excited states' parameters, on the same log: nothing is said.
    let excited = config("excited.toml", "\"A[1][0]\", \"A[1][1]\"");
    let (code, summary, err) = run_identify(&data, &excited, &dir.path().join("excited"));
    assert_eq!(code, Some(0), "{err}");
    let warnings = summary["data_warnings"].to_string();
    assert!(
        !warnings.contains("measurement noise") && !warnings.contains("determines some"),
        "{warnings}"
    );
    let theta = theta_of(&summary);
    assert!((theta[0] + 9.0).abs() < 0.5, "{theta:?}");
    // At γ = 50 the noise keeps A[1][1] wandering (±0.017 over the last
    // half, 0.043 over the last tenth): said as such, not as a drift that a
    // longer run would settle.
    let id = &summary["identifiability"];
    let drifting = id["drifting"].as_array().unwrap();
    assert!(
        !drifting.is_empty() && drifting.iter().all(|d| d["wanders"] == true),
        "{id}"
    );
    let warning = id["warning"].as_str().unwrap();
    assert!(
        warning.contains("back and forth") && !warning.contains("run longer"),
        "{warning}"
    );
    // At γ = 5, A[1][1] is still on its way (−0.42 against the fit's
    // −0.598): a drift to run longer for, and a θ̂ far from the fit. The
    // quiet state's differences, pure noise, once raised the fit's share
    // to 67 % and hid the disagreement.
    let slow = config_at("slow.toml", "\"A[1][0]\", \"A[1][1]\"", 5.0);
    let (code, summary, err) = run_identify(&data, &slow, &dir.path().join("slow"));
    assert_eq!(code, Some(0), "{err}");
    let id = &summary["identifiability"];
    assert!(
        id["warning"].as_str().unwrap().contains("run longer")
            && id["drifting"][0]["wanders"] == false,
        "{id}"
    );
    let fit = &summary["least_squares_fit"];
    assert_eq!(fit["disagree"], serde_json::json!(["A[1][1]"]), "{fit}");
    // x₂ released from 0.1: a transient of 3 s in 100 s, above the noise
    // for its first few hundred samples. Averaged over the whole run it is
    // within twice the noise variance; judged block by block it is signal,
    // and nothing is said of noise.
    let released = dir.path().join("released.csv");
    let start = scenario("released.toml", "x0 = [0.0, 0.0, 0.1]\n");
    write_log(&start, &dir.path().join("sim_released"), &released, 0);
    let (code, summary, err) = run_identify(&released, &unexcited, &dir.path().join("released"));
    assert_eq!(code, Some(0), "{err}");
    let warnings = summary["data_warnings"].to_string();
    assert!(!warnings.contains("measurement noise"), "{warnings}");
    // The transient determines A[2][2] only to ±0.7 (the fit's standard
    // error, more than half its size), and θ̂ = 0.10 against −1: said so.
    assert!(
        warnings.contains("determines some parameters only") && warnings.contains("A[2][2]"),
        "{warnings}"
    );
    let fit = &summary["least_squares_fit"];
    assert_eq!(fit["poorly_determined"][0], "A[2][2]", "{fit}");
}

/// Runs `simulate` on `scenario` into `out`, its samples written to `data`
/// (`--write-data`), and checks its exit code against `code`.
fn write_log(scenario: &Path, out: &Path, data: &Path, code: i32) {
    let made = adaptid()
        .arg("simulate")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--write-data")
        .arg(data)
        .output()
        .unwrap();
    assert_eq!(made.status.code(), Some(code), "{}", stderr_of(&made));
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

/// θ̂ of two runs equal to rounding (the same samples reached the identifier).
fn assert_same_theta(got: &serde_json::Value, want: &serde_json::Value, what: &str) {
    for (a, b) in theta_of(got).iter().zip(theta_of(want)) {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{what}: {a} {b}");
    }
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
    assert_same_theta(&summary, &clean, "θ̂");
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

    // Spikes of 10⁵ and 10⁶ times the signal: the identifier, sub-stepped
    // towards such a sample, had x̂ follow it (the check, after the step,
    // then flagged the next good samples until the run stopped), or the
    // stability guard stopped the run at the spike with advice on the step.
    // The jump is caught before the step now, and costs that one sample.
    for size in [1e5, 1e6] {
        let mut spiked = lines.clone();
        let mut f: Vec<String> = spiked[row].split(',').map(str::to_string).collect();
        f[2] = (size * rms).to_string();
        spiked[row] = f.join(",");
        let name = format!("spike{size:e}");
        let spiked_file = file(
            dir.path(),
            &format!("{name}.csv"),
            &(spiked.join("\n") + "\n"),
        );
        let (code, summary, err) = run_identify(&spiked_file, &config, &dir.path().join(&name));
        assert_eq!(code, Some(0), "{size:e}: {err}");
        assert_eq!(
            summary["outliers"]["count"], 1,
            "{size:e}: {}",
            summary["outliers"]
        );
        assert_eq!(summary["outliers"]["first"][0]["line"], row as u64 + 1);
        assert_same_theta(&summary, &clean, &format!("{size:e}"));
    }
}

/// A spike among the first 64 samples, before the innovation check's window
/// is full: it went in unchecked, and though θ̂ forgot it, the least-squares
/// fit and the Gram matrix, which take every sample, did not. The run
/// warned, falsely, that θ̂ disagreed with the fit and (at 10⁴) that two
/// parameters were not identified, and it named no outlier. The screen of
/// the first samples finds it; a spike at the first row too.
#[test]
fn a_spike_among_the_first_samples_is_caught() {
    let dir = tempfile::tempdir().unwrap();
    let lines = oscillator_lines();
    let config = root().join("examples/identify/oscillator.toml");
    for (row, size) in [(10, 1e3), (10, 1e4), (1, -300.0), (40, 1e2)] {
        let mut bad = lines.clone();
        let mut f: Vec<String> = bad[row].split(',').map(str::to_string).collect();
        f[1] = (f[1].parse::<f64>().unwrap() + size).to_string();
        bad[row] = f.join(",");
        let mut without = lines.clone();
        without.remove(row);
        let name = format!("row{row}_{size:e}");
        let bad_file = file(dir.path(), &format!("{name}.csv"), &(bad.join("\n") + "\n"));
        let without_file = file(
            dir.path(),
            &format!("{name}_without.csv"),
            &(without.join("\n") + "\n"),
        );
        let (code, summary, err) = run_identify(&bad_file, &config, &dir.path().join(&name));
        assert_eq!(code, Some(0), "{name}: {err}");
        assert_eq!(
            summary["outliers"]["count"], 1,
            "{name}: {}",
            summary["outliers"]
        );
        assert_eq!(
            summary["outliers"]["first"][0]["line"],
            row as u64 + 1,
            "{name}"
        );
        assert_eq!(summary["outliers"]["first"][0]["column"], 2, "{name}");
        assert!(
            err.contains("among the first samples") && err.contains("(skipped)"),
            "{name}: {err}"
        );
        assert!(
            summary["identifiability"]["warning"].is_null(),
            "{name}: {}",
            summary["identifiability"]
        );
        let fit = &summary["least_squares_fit"];
        assert!(
            fit["warning"].is_null() && fit["disagree"] == serde_json::json!([]),
            "{name}: {fit}"
        );
        let (_, clean, _) = run_identify(
            &without_file,
            &config,
            &dir.path().join(format!("{name}_without")),
        );
        assert_same_theta(&summary, &clean, &name);
    }
    // Under `hold` the value is the row before's, before the step to it.
    let mut bad = lines.clone();
    let mut held = lines.clone();
    let before: Vec<String> = lines[9].split(',').map(str::to_string).collect();
    for (rows, value) in [(&mut bad, None), (&mut held, Some(before[1].clone()))] {
        let mut f: Vec<String> = rows[10].split(',').map(str::to_string).collect();
        f[1] = value.unwrap_or_else(|| (f[1].parse::<f64>().unwrap() + 1e3).to_string());
        rows[10] = f.join(",");
    }
    let text = std::fs::read_to_string(&config).unwrap().replace(
        "gap = \"stop\"",
        "gap = \"stop\"\noutliers = { k = 1000.0, policy = \"hold\" }",
    );
    let hold = file(dir.path(), "hold.toml", &text);
    let bad_file = file(dir.path(), "hold_bad.csv", &(bad.join("\n") + "\n"));
    let held_file = file(dir.path(), "hold_held.csv", &(held.join("\n") + "\n"));
    let (code, summary, err) = run_identify(&bad_file, &hold, &dir.path().join("hold_bad"));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(summary["outliers"]["count"], 1, "{}", summary["outliers"]);
    assert!(err.contains("(holding the last value)"), "{err}");
    let (_, want, _) = run_identify(&held_file, &hold, &dir.path().join("hold_held"));
    assert_eq!(want["outliers"]["count"], 0, "{}", want["outliers"]);
    assert_same_theta(&summary, &want, "hold");
    // Under `stop` the run stops there, and reports the rows up to it, not
    // those the screen read ahead.
    let mut bad = lines.clone();
    let mut f: Vec<String> = bad[10].split(',').map(str::to_string).collect();
    f[1] = (f[1].parse::<f64>().unwrap() + 1e3).to_string();
    bad[10] = f.join(",");
    let bad_file = file(dir.path(), "stop.csv", &(bad.join("\n") + "\n"));
    let text = std::fs::read_to_string(&config).unwrap().replace(
        "gap = \"stop\"",
        "gap = \"stop\"\noutliers = { k = 1000.0, policy = \"stop\" }",
    );
    let strict = file(dir.path(), "strict.toml", &text);
    let (code, stopped, err) = run_identify(&bad_file, &strict, &dir.path().join("strict"));
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(stopped["stopped"]["line"], 11);
    assert_eq!(stopped["rows_read"], 10);
    assert_eq!(stopped["samples_used"], 9);
}

/// The screen's faults where `hold` has nothing to hold from: right after a
/// gap the run restarts at (the value before the gap would have been held,
/// and `reset` sets x̂ to it), and a row whose bad value the reader held
/// from a first row the run then dropped as a spike (the spike would have
/// been the run's first sample). Both are skipped.
#[test]
fn the_screen_skips_what_hold_has_nothing_to_hold_from() {
    let dir = tempfile::tempdir().unwrap();
    let lines = oscillator_lines();
    let config = std::fs::read_to_string(root().join("examples/identify/oscillator.toml")).unwrap();
    let spiked = |row: &str, col: usize, by: f64| {
        let mut f: Vec<String> = row.split(',').map(str::to_string).collect();
        f[col] = (f[col].parse::<f64>().unwrap() + by).to_string();
        f.join(",")
    };
    // Rows 20 to 29 missing: a gap of 0.22 before row 30, reset after.
    let mut gapped: Vec<String> = lines.clone();
    gapped.drain(20..30);
    let mut bad = gapped.clone();
    bad[20] = spiked(&bad[20], 1, 1e3);
    let mut without = gapped.clone();
    without.remove(20);
    let text = config.replace(
        "gap = \"stop\"",
        "gap = \"reset\"\noutliers = { k = 1000.0, policy = \"hold\" }",
    );
    let reset = file(dir.path(), "reset.toml", &text);
    let bad_file = file(dir.path(), "gap_bad.csv", &(bad.join("\n") + "\n"));
    let without_file = file(dir.path(), "gap_without.csv", &(without.join("\n") + "\n"));
    let (code, summary, err) = run_identify(&bad_file, &reset, &dir.path().join("gap_bad"));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(summary["outliers"]["count"], 1, "{}", summary["outliers"]);
    assert!(err.contains("restarts after the gap"), "{err}");
    let (_, want, _) = run_identify(&without_file, &reset, &dir.path().join("gap_without"));
    assert_eq!(summary["gaps"]["count"], want["gaps"]["count"]);
    assert_same_theta(&summary, &want, "gap");

    // A spike at the first row, and a bad value in that column at the second,
    // which `bad_sample = "hold"` fills from the first.
    let mut bad = lines.clone();
    bad[1] = spiked(&bad[1], 2, -300.0);
    let mut f: Vec<String> = bad[2].split(',').map(str::to_string).collect();
    f[2] = "nan".into();
    bad[2] = f.join(",");
    let mut without = lines.clone();
    without.drain(1..3);
    let text = config.replace(
        "bad_sample = \"stop\"",
        "bad_sample = \"hold\"\noutliers = { k = 1000.0, policy = \"hold\" }",
    );
    let lenient = file(dir.path(), "lenient.toml", &text);
    let bad_file = file(dir.path(), "first_bad.csv", &(bad.join("\n") + "\n"));
    let without_file = file(
        dir.path(),
        "first_without.csv",
        &(without.join("\n") + "\n"),
    );
    let (code, summary, err) = run_identify(&bad_file, &lenient, &dir.path().join("first_bad"));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(summary["outliers"]["count"], 1, "{}", summary["outliers"]);
    assert_eq!(summary["outliers"]["first"][0]["line"], 2);
    assert_eq!(summary["skipped"]["count"], 1, "{}", summary["skipped"]);
    assert_eq!(summary["skipped"]["first"][0]["line"], 3);
    assert_eq!(summary["held"]["count"], 0, "{}", summary["held"]);
    let (_, want, _) = run_identify(&without_file, &lenient, &dir.path().join("first_without"));
    assert_same_theta(&summary, &want, "first rows");
}

/// A row whose two states are both gross outliers, under `hold`: both are
/// held. The innovation check had named only the first component that was
/// out, so the second went into the identifier, 20 times the signal. (At
/// 2000 times the jump test catches them first, and it held each already.)
#[test]
fn under_hold_every_state_that_is_out_is_held() {
    let dir = tempfile::tempdir().unwrap();
    let lines = oscillator_lines();
    let rms = |col: usize| {
        let v: Vec<f64> = lines[1..]
            .iter()
            .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
            .collect();
        (v.iter().map(|v| v * v).sum::<f64>() / v.len() as f64).sqrt()
    };
    let row = 3000; // line 3001
    let mut bad = lines.clone();
    let mut f: Vec<String> = bad[row].split(',').map(str::to_string).collect();
    f[1] = (20.0 * rms(1)).to_string();
    f[2] = (-20.0 * rms(2)).to_string();
    bad[row] = f.join(",");
    // What `hold` makes of it: the row's states are those of the row before.
    let mut held = lines.clone();
    let before: Vec<String> = lines[row - 1].split(',').map(str::to_string).collect();
    let mut f: Vec<String> = held[row].split(',').map(str::to_string).collect();
    f[1].clone_from(&before[1]);
    f[2].clone_from(&before[2]);
    held[row] = f.join(",");
    let bad_file = file(dir.path(), "bad.csv", &(bad.join("\n") + "\n"));
    let held_file = file(dir.path(), "held.csv", &(held.join("\n") + "\n"));
    let text = std::fs::read_to_string(root().join("examples/identify/oscillator.toml"))
        .unwrap()
        .replace(
            "gap = \"stop\"",
            "gap = \"stop\"\noutliers = { k = 1000.0, policy = \"hold\" }",
        );
    let config = file(dir.path(), "hold.toml", &text);
    let (code, summary, err) = run_identify(&bad_file, &config, &dir.path().join("bad"));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(summary["outliers"]["count"], 2, "{}", summary["outliers"]);
    let columns: Vec<_> = (0..2)
        .map(|i| summary["outliers"]["first"][i]["column"].clone())
        .collect();
    assert_eq!(columns, [2, 3], "{}", summary["outliers"]);
    assert!(
        err.contains("robust standard deviations") && err.contains("(holding the last value)"),
        "{err}"
    );
    let (code, want, err) = run_identify(&held_file, &config, &dir.path().join("held"));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(want["outliers"]["count"], 0, "{}", want["outliers"]);
    // The same samples reach the identifier: θ̂ to rounding.
    assert_same_theta(&summary, &want, "θ̂");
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

#[test]
fn montecarlo_reports_identifiability_and_warns_on_runs_still_drifting() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, toml: &str| {
        let scenario = file(dir.path(), &format!("{name}.toml"), toml);
        let out = adaptid()
            .arg("montecarlo")
            .arg(&scenario)
            .args(["--runs", "3", "--seed", "7", "--threads", "1", "--out"])
            .arg(dir.path().join(name))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", stderr_of(&out));
        let summary = read_json(&dir.path().join(name).join("summary.json"));
        let runs = std::fs::read_to_string(dir.path().join(name).join("runs.csv")).unwrap();
        (summary, stdout_of(&out), runs)
    };
    // T = 20: two sinusoids excite all four states and Â has settled; cond G
    // is measured at about 190 (docs/cli.md).
    let (s, report, runs) = run("settled", "t_end = 20.0\n");
    let id = &s["identifiability"];
    assert_eq!(id["poorly_excited_runs"], 0, "{id}");
    assert_eq!(id["drifting_runs"], 0, "{id}");
    assert!(id["warning"].is_null(), "{id}");
    let cond = id["condition"]["max"].as_f64().unwrap();
    assert!(cond > 1.0 && cond < 1e3, "{id}");
    assert!(
        report.contains("identifiability: Gram condition"),
        "{report}"
    );
    assert!(!report.contains("WARNING"), "{report}");
    assert!(runs.lines().next().unwrap().contains("gram_condition"));

    // T = 1: Â is still moving at the end of every run, and the warning names
    // the entries of A it did not settle.
    let (s, report, runs) = run("short", "t_end = 1.0\n");
    let id = &s["identifiability"];
    assert_eq!(id["drifting_runs"], 3, "{id}");
    let warning = id["warning"].as_str().unwrap();
    assert!(
        warning.contains("3 of 3 runs were still drifting"),
        "{warning}"
    );
    assert!(warning.contains("A["), "{warning}");
    assert!(report.contains("WARNING"), "{report}");
    // each run's row names what it did not identify
    assert!(runs.lines().skip(1).all(|l| l.contains("A[")), "{runs}");
}

/// The log of ẋ = Ax + Bu from x = 0 under `u`, integrated by RK4 at `dt`
/// and sampled at every step up to `t_end`: columns t, x0…, u0….
fn linear_log<const N: usize, const M: usize>(
    dir: &Path,
    name: &str,
    (a, b): ([[f64; N]; N], [[f64; M]; N]),
    u: impl Fn(f64) -> [f64; M],
    (dt, t_end): (f64, f64),
) -> std::path::PathBuf {
    let f = |t: f64, x: [f64; N]| {
        let u = u(t);
        std::array::from_fn::<f64, N, _>(|i| {
            (0..N).map(|j| a[i][j] * x[j]).sum::<f64>()
                + (0..M).map(|j| b[i][j] * u[j]).sum::<f64>()
        })
    };
    let add =
        |x: [f64; N], k: [f64; N], h: f64| std::array::from_fn::<f64, N, _>(|i| x[i] + h * k[i]);
    let mut x = [0.0; N];
    let columns: Vec<String> = (0..N)
        .map(|i| format!("x{i}"))
        .chain((0..M).map(|j| format!("u{j}")))
        .collect();
    let mut s = format!("t,{}\n", columns.join(","));
    for k in 0..=(t_end / dt).round() as usize {
        let t = k as f64 * dt;
        let values: Vec<String> = x.iter().chain(&u(t)).map(f64::to_string).collect();
        s += &format!("{t},{}\n", values.join(","));
        let k1 = f(t, x);
        let k2 = f(t + dt / 2.0, add(x, k1, dt / 2.0));
        let k3 = f(t + dt / 2.0, add(x, k2, dt / 2.0));
        let k4 = f(t + dt, add(x, k3, dt));
        x = std::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    file(dir, name, &s)
}

/// A 100 s log (dt = 0.01) of the plant of examples/scenarios/three_state_full_ab.toml
/// under its two inputs of two sinusoids each, integrated with RK4.
fn three_state_log(dir: &Path) -> std::path::PathBuf {
    let a = [[-1.0, 0.5, 0.0], [0.0, -2.0, 1.0], [0.3, 0.0, -1.5]];
    let b = [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]];
    let u = |t: f64| {
        [
            (0.7 * t).sin() + (2.3 * t).sin(),
            (1.3 * t).sin() + (3.1 * t + 0.5).sin(),
        ]
    };
    linear_log(dir, "three_state.csv", (a, b), u, (0.01, 100.0))
}

#[test]
fn a_large_gain_on_a_barely_excited_log_warns_though_the_error_is_small() {
    // γ = 1e5 with A and B unknown: ε ends small (3.4e-4) while θ̂ is far from
    // the truth along the directions the two inputs barely excite. Before the
    // identifiability report this was exit 0 with no warning.
    let dir = tempfile::tempdir().unwrap();
    let data = three_state_log(dir.path());
    let config = file(
        dir.path(),
        "full_ab.toml",
        "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\", \"x2\"]\ninputs = [\"u0\", \"u1\"]\n\
         [parameterisation]\ntype = \"full_ab\"\n[identifier]\na_m = -3.0\nq = 1.0\n\
         [law]\ntype = \"lyapunov\"\ngamma = 1e5\n",
    );
    let (code, summary, err) = run_identify(&data, &config, &dir.path().join("out"));
    assert_eq!(code, Some(0), "{err}");
    let id = &summary["identifiability"];
    assert_eq!(id["rank"], 15, "{id}");
    assert!(id["condition"].as_f64().unwrap() > 1e3, "{id}");
    let warning = id["warning"].as_str().unwrap();
    assert!(warning.contains("ill-conditioned"), "{warning}");
    // the weakly excited directions load on the A entries of x2's column
    assert!(
        warning.contains("A[0][2]") && warning.contains("A[2][2]"),
        "{warning}"
    );
}

/// examples/identify/oscillator.toml's data and parameterisation with the
/// `[identifier]` and `[law]` tables given.
fn oscillator_with(dir: &Path, name: &str, identifier_and_law: &str) -> std::path::PathBuf {
    file(
        dir,
        name,
        &format!(
            "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
             [parameterisation]\ntype = \"full_matrix\"\nb = [[0.0], [1.0]]\n{identifier_and_law}"
        ),
    )
}

#[test]
fn an_estimate_that_hardly_left_its_start_warns_that_it_has_not_converged() {
    // γ = 0.002 from θ̂(0) = [0.5, 0.5, −3, −1]: θ̂ barely moves (the drift test
    // passes), the Gram matrix is well conditioned, and ε stays ~100 times the
    // 1e-3 noise of the log. Before the prediction check: exit 0, no warning.
    let dir = tempfile::tempdir().unwrap();
    let data = root().join("examples/data/oscillator.csv");
    let stuck = oscillator_with(
        dir.path(),
        "stuck.toml",
        "[identifier]\na_m = -2.0\ntheta0 = [0.5, 0.5, -3.0, -1.0]\n[law]\ntype = \"lyapunov\"\ngamma = 0.002\n",
    );
    let (code, summary, err) = run_identify(&data, &stuck, &dir.path().join("stuck"));
    assert_eq!(code, Some(0), "{err}");
    let p = &summary["prediction"];
    let warning = p["warning"].as_str().unwrap_or_else(|| panic!("{p}"));
    assert!(warning.contains("has not converged"), "{warning}");
    assert!(!p["unconverged"].as_array().unwrap().is_empty(), "{p}");
    // The same log with the example's gain converges: ε comes down to the
    // noise, and there is no warning.
    let good = oscillator_with(
        dir.path(),
        "good.toml",
        "[identifier]\na_m = -2.0\nq = 1.0\n[law]\ntype = \"lyapunov\"\ngamma = 20.0\n",
    );
    let (code, summary, err) = run_identify(&data, &good, &dir.path().join("good"));
    assert_eq!(code, Some(0), "{err}");
    let p = &summary["prediction"];
    assert!(p["warning"].is_null(), "{p}");
    assert!(!p["unstable"].as_bool().unwrap(), "{p}");
    let noise = p["noise"][0].as_f64().unwrap();
    // The log's noise is σ = 1e-3 on each state; the second differences see it.
    assert!((0.5e-3..2e-3).contains(&noise), "{p}");
}

#[test]
fn a_discrete_form_that_overflows_is_an_error_not_a_null() {
    let dir = tempfile::tempdir().unwrap();
    let data = root().join("examples/data/oscillator.csv");
    let config = root().join("examples/identify/oscillator.toml");
    let out_dir = dir.path().join("out");
    let out = adaptid()
        .arg("identify")
        .arg(&data)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&out_dir)
        .args(["--discrete", "1e300"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", stderr_of(&out));
    let err = stderr_of(&out);
    assert!(
        err.contains("--discrete") && err.contains("not finite"),
        "{err}"
    );
    // model.json is written without the form, and stays readable.
    let model = read_json(&out_dir.join("model.json"));
    assert!(model["discrete"].is_null(), "{model}");
    let validate = adaptid()
        .arg("validate")
        .arg(&data)
        .arg("--model")
        .arg(out_dir.join("model.json"))
        .arg("--out")
        .arg(dir.path().join("val"))
        .output()
        .unwrap();
    assert_eq!(validate.status.code(), Some(0), "{}", stderr_of(&validate));
}

/// A lightly damped 3-state plant (ẋ₁ = x₂, ẋ₂ = −9x₁ − 0.05x₂ + 0.5x₃ + u,
/// ẋ₃ = −x₃ + u) under three sinusoids, sampled at 0.01 for `t_end`.
fn lightly_damped_log(dir: &Path, t_end: f64) -> std::path::PathBuf {
    let a = [[0.0, 1.0, 0.0], [-9.0, -0.05, 0.5], [0.0, 0.0, -1.0]];
    let b = [[0.0], [1.0], [1.0]];
    let u = |t: f64| [(0.3 * t).sin() + (2.0 * t + 0.3).sin() + (3.7 * t + 0.6).sin()];
    linear_log(dir, "lightly_damped.csv", (a, b), u, (0.01, t_end))
}

#[test]
fn euler_on_the_oscillatory_error_modes_of_a_high_gain_is_not_a_result() {
    // γ = 1000 gives the joint (ε, θ̃) dynamics oscillatory modes on which
    // Euler is unstable; the step guard bounds a radius and lets it through.
    // The run used to end finite with Â ~ 1e5 (the plant's entries are ≤ 9)
    // and exit 0. ε then far exceeds every measured state.
    let dir = tempfile::tempdir().unwrap();
    let data = lightly_damped_log(dir.path(), 29.0);
    let config = file(
        dir.path(),
        "euler.toml",
        "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\", \"x2\"]\ninputs = [\"u0\"]\n\
         [parameterisation]\ntype = \"full_matrix\"\nb = [[0.0], [1.0], [1.0]]\n\
         [identifier]\na_m = -2.0\nq = 1.0\n[law]\ntype = \"lyapunov\"\ngamma = 1000.0\n\
         [run]\nintegrator = \"euler\"\n",
    );
    let (code, summary, err) = run_identify(&data, &config, &dir.path().join("euler"));
    assert_eq!(code, Some(1), "{err}\n{summary}");
    assert!(err.contains("numerically unstable"), "{err}");
    // Its ε is far above the noise too, but the fix is not a larger gain.
    assert!(!err.contains("a larger gain"), "{err}");
    assert!(
        summary["prediction"]["unstable"].as_bool().unwrap(),
        "{summary}"
    );
    assert_eq!(summary["completed"], false, "{summary}");
    // RK4 on the same log and gain is stable: no such verdict.
    let rk4 = file(
        dir.path(),
        "rk4.toml",
        &std::fs::read_to_string(&config)
            .unwrap()
            .replace("\"euler\"", "\"rk4\""),
    );
    let (_, summary, _) = run_identify(&data, &rk4, &dir.path().join("rk4"));
    assert!(
        !summary["prediction"]["unstable"].as_bool().unwrap(),
        "{summary}"
    );
}

#[test]
fn simulate_warns_when_the_estimate_ends_further_from_the_plant_than_zero() {
    // The lightly damped plant with γ = 1000: Euler's run ended with
    // max |Â − A| ~ 4e6 (the plant's entries are ≤ 9) and no warning.
    let scenario = |integrator: &str| {
        format!(
            "[plant]\ntype = \"linear\"\n\
             a = [[0.0, 1.0, 0.0], [-9.0, -0.05, 0.5], [0.0, 0.0, -1.0]]\nb = [[0.0], [1.0], [1.0]]\n\
             [identifier]\na_m = -2.0\n[law]\ntype = \"lyapunov\"\ngamma = 1000.0\n\
             [[excitation]]\ntype = \"sum_of_sinusoids\"\n\
             terms = [{{ amplitude = 1.0, frequency = 0.3 }}, {{ amplitude = 1.0, frequency = 2.0 }}, {{ amplitude = 1.0, frequency = 3.7 }}]\n\
             [simulation]\nintegrator = \"{integrator}\"\ndt = 0.01\nt_end = 25.0\n"
        )
    };
    let dir = tempfile::tempdir().unwrap();
    let euler = file(dir.path(), "euler.toml", &scenario("euler"));
    let (summary, report) = simulate_summary(&euler, &dir.path().join("euler"));
    let warning = summary["estimate_warning"]
        .as_str()
        .unwrap_or_else(|| panic!("{summary}"));
    assert!(
        warning.contains("further from the plant than zero"),
        "{warning}"
    );
    assert!(
        report.contains("WARNING: the estimate ends further"),
        "{report}"
    );
    let rk4 = file(dir.path(), "rk4.toml", &scenario("rk4"));
    let (summary, _) = simulate_summary(&rk4, &dir.path().join("rk4"));
    assert!(summary["estimate_warning"].is_null(), "{summary}");
    // A gain of 10⁻⁶: θ̂ never leaves θ̂(0) = 0, which is nearer the plant
    // than zero is not, yet no estimate.
    let still = file(
        dir.path(),
        "still.toml",
        &scenario("rk4").replace("gamma = 1000.0", "gamma = 1e-6"),
    );
    let (summary, report) = simulate_summary(&still, &dir.path().join("still"));
    let warning = summary["estimate_warning"]
        .as_str()
        .unwrap_or_else(|| panic!("{summary}"));
    assert!(warning.contains("hardly moved"), "{warning}");
    assert!(
        report.contains("WARNING: the estimate has hardly moved"),
        "{report}"
    );
}

#[test]
fn simulate_warns_when_a_free_response_dies_out_before_the_estimate_arrives() {
    // No input, x(0) = (1, 0): the response decays within seconds, θ̂ stops
    // 60 % off θ, and the Gram matrix of the whole run is well conditioned.
    let scenario = |amplitude: f64| {
        format!(
            "[plant]\ntype = \"linear\"\na = [[0.0, 1.0], [-9.0, -0.6]]\nb = [[0.0], [1.0]]\n\
             [identifier]\na_m = -2.0\nq = 1.0\n\
             [law]\ntype = \"normalised_gradient\"\ngamma = 10.0\nlambda = 1.0\nalpha = 1.0\n\
             [[excitation]]\ntype = \"sum_of_sinusoids\"\n\
             terms = [{{ amplitude = {amplitude}, frequency = 1.0 }}, {{ amplitude = {amplitude}, frequency = 2.5 }}]\n\
             [simulation]\nintegrator = \"rk4\"\ndt = 0.01\nt_end = 100.0\nx0 = [1.0, 0.0]\n"
        )
    };
    let dir = tempfile::tempdir().unwrap();
    let free = file(dir.path(), "free.toml", &scenario(0.0));
    let (summary, report) = simulate_summary(&free, &dir.path().join("free"));
    let warning = summary["estimate_warning"]
        .as_str()
        .unwrap_or_else(|| panic!("{summary}"));
    assert!(warning.contains("has not reached the plant"), "{warning}");
    assert!(
        report.contains("WARNING: the estimate has not reached"),
        "{report}"
    );
    // Excited to the end, the same law reaches the plant: no such warning.
    let excited = file(dir.path(), "excited.toml", &scenario(2.0));
    let (summary, _) = simulate_summary(&excited, &dir.path().join("excited"));
    assert!(summary["estimate_warning"].is_null(), "{summary}");
}

/// Whether θ̂ still drifts is read along the run, not off the recorded rows:
/// a `record_every` as long as the run (two rows) once hid the drift of a
/// noisy run, in `simulate` and in `identify` alike.
#[test]
fn the_drift_warning_does_not_depend_on_how_often_rows_are_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("examples/scenarios/oscillator.toml")).unwrap();
    // σ = 0.5 noise keeps θ̂ wandering; the run is cut to 40 s.
    let noisy = text.replace("t_end = 200.0", "t_end = 40.0") + "\n[noise]\nstd = 0.5\nseed = 3\n";
    assert!(noisy.contains("t_end = 40.0") && noisy.contains("record_every = 0.5"));
    let drifting = |record_every: &str, name: &str| -> Vec<String> {
        let scenario = noisy.replace(
            "record_every = 0.5",
            &format!("record_every = {record_every}"),
        );
        let path = file(dir.path(), &format!("{name}.toml"), &scenario);
        let (s, _) = simulate_summary(&path, &dir.path().join(name));
        s["identifiability"]["drifting"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d["name"].as_str().unwrap().to_string())
            .collect()
    };
    let fine = drifting("0.5", "fine");
    assert!(!fine.is_empty(), "the noisy run drifts");
    assert_eq!(drifting("40.0", "coarse"), fine);

    // identify on the shipped log with one row for the whole run: the same
    // drift report as with a row every 25 samples.
    let config = std::fs::read_to_string(root().join("examples/identify/oscillator.toml")).unwrap();
    assert!(config.contains("record_every = 25 "));
    let report = |every: &str, name: &str| {
        let c = file(
            dir.path(),
            &format!("{name}.toml"),
            &config.replace("record_every = 25 ", &format!("record_every = {every} ")),
        );
        let (code, summary, err) = run_identify(
            &root().join("examples/data/oscillator.csv"),
            &c,
            &dir.path().join(name),
        );
        assert_eq!(code, Some(0), "{err}");
        summary["identifiability"]["drifting"].clone()
    };
    assert_eq!(report("1000000", "id_coarse"), report("25", "id_fine"));
}

/// A time column in a unit far smaller than A_m's splits every interval for
/// stability: said on the first such interval, with the count of steps and
/// what to rescale, long before the run's step limit would stop it.
#[test]
fn intervals_split_for_stability_are_said_with_the_unit_to_rescale() {
    let dir = tempfile::tempdir().unwrap();
    let mut lines = oscillator_lines();
    // t in ms (dt = 20) for an A_m of −2 per unit: 20/1.39 → 29 steps each.
    for line in lines.iter_mut().skip(1) {
        let (t, rest) = line.split_once(',').unwrap();
        *line = format!("{},{rest}", t.parse::<f64>().unwrap() * 1000.0);
    }
    let data = file(dir.path(), "ms.csv", &(lines.join("\n") + "\n"));
    let config = std::fs::read_to_string(root().join("examples/identify/oscillator.toml")).unwrap();
    assert!(config.contains("max_gap = 0.1 "));
    let config = file(
        dir.path(),
        "ms.toml",
        &config.replace("max_gap = 0.1 ", "max_gap = 100.0 "),
    );
    let (_, summary, err) = run_identify(&data, &config, &dir.path().join("o"));
    assert!(
        summary["samples_used"].as_u64().unwrap() > 5000,
        "{summary}"
    );
    let said: Vec<&str> = err.lines().filter(|l| l.contains("stable step")).collect();
    assert_eq!(said.len(), 1, "{err}");
    assert!(
        said[0].contains("crossed in 29 steps") && said[0].contains("column `t`"),
        "{err}"
    );

    // Sampled well within the stable step: nothing to say.
    let (code, _, err) = run_identify(
        &root().join("examples/data/oscillator.csv"),
        &root().join("examples/identify/oscillator.toml"),
        &dir.path().join("s"),
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("stable step"), "{err}");
}

/// A log whose input holds still from t = 30 to its end at 100: the run as a
/// whole excites every direction (the first 30 s do), the last 10 % do not.
fn stilled_log(dir: &Path, still_from: f64) -> std::path::PathBuf {
    let a = [[0.0, 1.0], [-4.0, -0.4]];
    let b = [[0.0], [1.0]];
    let u = move |t: f64| {
        if t < still_from {
            [(1.3 * t).sin() + (2.9 * t).sin()]
        } else {
            [1.0]
        }
    };
    linear_log(
        dir,
        &format!("still_{still_from}.csv"),
        (a, b),
        u,
        (0.01, 100.0),
    )
}

#[test]
fn excitation_that_dies_out_before_the_end_warns_for_a_law_that_needs_it() {
    let dir = tempfile::tempdir().unwrap();
    let config = |name: &str, law: &str| {
        file(
            dir.path(),
            name,
            &format!(
                "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
                 [parameterisation]\ntype = \"full_matrix\"\nb = [[0.0], [1.0]]\n\
                 [identifier]\na_m = -2.0\nq = 1.0\n[law]\n{law}\n"
            ),
        )
    };
    let lyapunov = config("lyapunov.toml", "type = \"lyapunov\"\ngamma = 20.0");
    let stilled = stilled_log(dir.path(), 30.0);
    let (code, summary, err) = run_identify(&stilled, &lyapunov, &dir.path().join("a"));
    assert_eq!(code, Some(0), "{err}");
    let id = &summary["identifiability"];
    // The whole run is well excited: only the window check can tell.
    assert!(id["poorly_excited"].as_array().unwrap().is_empty(), "{id}");
    let faded = &id["faded"];
    assert!(
        (89.0..=90.0).contains(&faded["from"].as_f64().unwrap()),
        "{id}"
    );
    // x settles to a constant: the other directions of z die away.
    assert!(faded["ratio"].as_f64().unwrap() < 1e-3, "{id}");
    assert!(!faded["parameters"].as_array().unwrap().is_empty(), "{id}");
    let warning = id["warning"].as_str().unwrap();
    assert!(warning.contains("the excitation died out"), "{warning}");

    // Excited to the end: no such check fires.
    let excited = stilled_log(dir.path(), 1000.0);
    let (_, summary, _) = run_identify(&excited, &lyapunov, &dir.path().join("b"));
    assert!(summary["identifiability"]["faded"].is_null(), "{summary}");

    // Least squares without forgetting keeps what the first 30 s showed.
    let ls = config(
        "ls.toml",
        "type = \"least_squares\"\ngamma0 = 100.0\nlambda = 2.0\nalpha = 0.1",
    );
    let (_, summary, _) = run_identify(&stilled, &ls, &dir.path().join("c"));
    assert!(summary["identifiability"]["faded"].is_null(), "{summary}");
}

/// The plant a least-squares fit of `summary` is compared with, entry by
/// entry: (θ_fit − θ)/se for each parameter.
fn fit_offsets(summary: &serde_json::Value, truth: &[f64]) -> Vec<f64> {
    let fit = &summary["least_squares_fit"];
    let numbers = |key: &str| -> Vec<f64> {
        fit[key]
            .as_array()
            .unwrap_or_else(|| panic!("{fit}"))
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (theta, se) = (numbers("theta"), numbers("standard_errors"));
    theta
        .iter()
        .zip(&se)
        .zip(truth)
        .map(|((t, s), v)| (t - v) / s)
        .collect()
}

/// max |θᵢ − truthᵢ|.
fn worst_error(theta: &[f64], truth: &[f64]) -> f64 {
    theta
        .iter()
        .zip(truth)
        .map(|(t, v)| (t - v).abs())
        .fold(0.0, f64::max)
}

/// `identify` under `law` (its `[law]` keys) on the full-matrix form with B
/// known (`b`), of a two-state, one-input plant's simulated log: A = `a`, B =
/// `b`, the excitation `terms`, white noise of `std` from `seed`, and the
/// `[simulation]` keys `simulation`. Its exit code, summary and stderr.
fn two_state_identify(
    dir: &Path,
    (a, b): (&str, &str),
    terms: &str,
    (std, seed): (f64, u64),
    simulation: &str,
    law: &str,
) -> (Option<i32>, serde_json::Value, String) {
    let scenario = file(
        dir,
        "plant.toml",
        &format!(
            "[plant]\ntype = \"linear\"\na = {a}\nb = {b}\n\
             [identifier]\na_m = -2.0\n[law]\ntype = \"lyapunov\"\n\
             [[excitation]]\ntype = \"sum_of_sinusoids\"\nterms = {terms}\n\
             [noise]\nstd = {std:?}\nseed = {seed}\n[simulation]\n{simulation}\n"
        ),
    );
    let data = dir.join("log.csv");
    write_log(&scenario, &dir.join("sim"), &data, 0);
    let config = file(
        dir,
        "id.toml",
        &format!(
            "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
             [parameterisation]\ntype = \"full_matrix\"\nb = {b}\n\
             [identifier]\na_m = -2.0\n[law]\n{law}\n"
        ),
    );
    run_identify(&data, &config, &dir.join("out"))
}

/// An oscillator's log under a PRBS held between samples (the zero-order-hold
/// discretisation, exact), every 5th sample a new level at random, σ = 10⁻³.
fn prbs_log(dir: &Path, name: &str, (dt, steps): (f64, usize)) -> std::path::PathBuf {
    let a = nalgebra::Matrix2::new(0.0, 1.0, -4.0, -0.4);
    let b = nalgebra::Vector2::new(0.0, 1.0);
    let phi = (a * dt).exp();
    // Γ = A⁻¹(Φ − I)B, the held input's effect over one interval.
    let gamma = a.try_inverse().unwrap() * (phi - nalgebra::Matrix2::identity()) * b;
    let mut noise = adaptid_core::noise::GaussianNoise::new(4);
    let mut level = 1.0;
    let mut x = nalgebra::Vector2::zeros();
    let mut log = String::from("t,x0,x1,u0\n");
    for k in 0..=steps {
        if k % 5 == 0 && noise.sample() < 0.0 {
            level = -level;
        }
        let (n0, n1) = (1e-3 * noise.sample(), 1e-3 * noise.sample());
        log += &format!("{},{},{},{level}\n", k as f64 * dt, x[0] + n0, x[1] + n1);
        x = phi * x + gamma * level;
    }
    file(dir, name, &log)
}

/// At Δt = 0.1 the same PRBS read as lines between samples biases θ̂ by
/// O(Δt): the damping came out −0.369 for −0.4. The fit, reading the input
/// as held, disagrees and names `run.update = "held_inputs"`; with it θ̂ is
/// the plant's to a few tenths of a per cent, and nothing is said.
#[test]
fn a_held_input_read_as_held_by_the_identifier_gives_the_plant() {
    let dir = tempfile::tempdir().unwrap();
    let data = prbs_log(dir.path(), "prbs.csv", (0.1, 3000));
    let config = |name: &str, update: &str| {
        file(
            dir.path(),
            name,
            &format!(
                "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
                 [parameterisation]\ntype = \"full_ab\"\n[identifier]\na_m = -2.0\n\
                 [law]\ntype = \"least_squares\"\ngamma0 = 1e4\nlambda = 2.0\nalpha = 0.1\n\
                 [run]\nupdate = \"{update}\"\n"
            ),
        )
    };
    let truth = [0.0, 1.0, -4.0, -0.4, 0.0, 1.0];
    let worst = |theta: &[f64]| worst_error(theta, &truth);
    let lines = config("lines.toml", "interpolated");
    let (code, summary, err) = run_identify(&data, &lines, &dir.path().join("lines"));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        worst(&theta_of(&summary)) > 0.02,
        "{:?}",
        theta_of(&summary)
    );
    let warnings = summary["data_warnings"].to_string();
    assert!(
        warnings.contains("disagrees") && warnings.contains("held_inputs"),
        "{warnings}"
    );
    let held = config("held.toml", "held_inputs");
    let (code, summary, err) = run_identify(&data, &held, &dir.path().join("held"));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        worst(&theta_of(&summary)) < 0.01,
        "{:?}",
        theta_of(&summary)
    );
    assert_eq!(
        summary["data_warnings"].as_array().unwrap().len(),
        0,
        "{summary}"
    );
}

/// An oscillator driven by a PRBS, held between samples (a ±1 level that
/// may change every 5th sample), logged exactly (the
/// zero-order-hold discretisation). The fit read the input at each
/// interval's midpoint, halving every step: it put the damping at −0.335
/// where the plant has −0.4, and blamed θ̂ (−0.391). It now reads the input
/// as held, which fits these data better, and finds the plant.
#[test]
fn a_log_under_a_held_input_is_fit_as_held_and_theta_hat_is_not_blamed() {
    let dir = tempfile::tempdir().unwrap();
    let data = prbs_log(dir.path(), "prbs.csv", (0.02, 10_000));
    let config = file(
        dir.path(),
        "id.toml",
        "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
         [parameterisation]\ntype = \"full_ab\"\n[identifier]\na_m = -2.0\n\
         [law]\ntype = \"least_squares\"\ngamma0 = 1e4\nlambda = 2.0\nalpha = 0.1\n",
    );
    let (code, summary, err) = run_identify(&data, &config, &dir.path().join("out"));
    assert_eq!(code, Some(0), "{err}");
    let fit = &summary["least_squares_fit"];
    assert_eq!(fit["inputs"], "held", "{fit}");
    assert!(fit["disagree"].as_array().unwrap().is_empty(), "{fit}");
    // (A row by row, then B): within 4 of its standard errors of the plant.
    let offsets = fit_offsets(&summary, &[0.0, 1.0, -4.0, -0.4, 0.0, 1.0]);
    assert!(offsets.iter().all(|o| o.abs() < 4.0), "{offsets:?} {fit}");
    let warnings = summary["data_warnings"].to_string();
    assert!(!warnings.contains("disagrees"), "{warnings}");
}

/// Measurement noise in the regressors pulls a least-squares fit towards
/// 0: σ = 0.2 on an oscillator whose position has an RMS of 0.34 put A[1][0]
/// at −7.0 where the plant has −9, while θ̂ had −8.85 and was blamed. The
/// fit takes the noise's variance (from the data's differences) out of its
/// Gram matrix now, and finds the plant within its standard errors.
#[test]
fn a_fit_under_large_measurement_noise_is_not_pulled_towards_zero() {
    let dir = tempfile::tempdir().unwrap();
    let (code, summary, err) = two_state_identify(
        dir.path(),
        ("[[0.0, 1.0], [-9.0, -0.06]]", "[[0.0], [2.0]]"),
        "[{ amplitude = 1.0, frequency = 1.0 }, { amplitude = 1.0, frequency = 4.0, phase = 0.7 }]",
        (0.2, 5),
        "dt = 0.01\nt_end = 1000.0\nrecord_every = 10.0",
        "type = \"least_squares\"\ngamma0 = 1e4\nlambda = 1.0\nalpha = 0.1",
    );
    assert_eq!(code, Some(0), "{err}");
    let offsets = fit_offsets(&summary, &[0.0, 1.0, -9.0, -0.06]);
    assert!(offsets.iter().all(|o| o.abs() < 4.0), "{offsets:?}");
    let warnings = summary["data_warnings"].to_string();
    assert!(!warnings.contains("disagrees"), "{warnings}");
    let theta = theta_of(&summary);
    assert!((theta[2] + 9.0).abs() < 0.3, "{theta:?}");
}

/// Least squares with Γ₀ = 10⁸ on a 10 Hz log: the stability guard reads
/// Γ's rate at the first interval's start, where the filtered regressor is
/// still 0, and Γ lost positive definiteness in that interval: exit 1 and
/// nothing identified. The interval is retried in more steps now.
#[test]
fn least_squares_with_a_large_initial_covariance_splits_the_intervals_it_needs_to() {
    let dir = tempfile::tempdir().unwrap();
    let (code, summary, err) = two_state_identify(
        dir.path(),
        ("[[0.0, 1.0], [-4.0, -0.4]]", "[[0.0], [1.0]]"),
        "[{ amplitude = 2.0, frequency = 1.0 }, { amplitude = 2.0, frequency = 3.0, phase = 0.7 }]",
        (0.001, 11),
        "dt = 0.1\nt_end = 200.0\nrecord_every = 2.0",
        "type = \"least_squares\"\ngamma0 = 1e8\nlambda = 2.0\nalpha = 0.1",
    );
    assert_eq!(code, Some(0), "{err}");
    let theta = theta_of(&summary);
    assert!(
        worst_error(&theta, &[0.0, 1.0, -4.0, -0.4]) < 0.04,
        "{theta:?}"
    );
}

/// A quiet record, then a step with sinusoids from t = 100, under σ = 10⁻³
/// and a six-sigma outlier check: the step's onset is flagged and skipped
/// (a run of about 27 samples), and the intervals across the skipped rows
/// were taken as derivatives by the least-squares fit, which put the
/// damping 13 % off and blamed θ̂. Those intervals are left out of the fit.
#[test]
fn intervals_across_skipped_rows_are_left_out_of_the_fit() {
    let dir = tempfile::tempdir().unwrap();
    let u = |t: f64| {
        if t >= 100.0 {
            [3.0 + 2.0 * t.sin() + 2.0 * (3.0 * t + 0.7).sin()]
        } else {
            [0.0]
        }
    };
    let clean = linear_log::<2, 1>(
        dir.path(),
        "clean.csv",
        ([[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]]),
        u,
        (0.02, 200.0),
    );
    let mut noise = adaptid_core::noise::GaussianNoise::new(4);
    let text = std::fs::read_to_string(&clean).unwrap();
    let mut lines = text.lines();
    let mut log = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let mut f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        f[1] += 1e-3 * noise.sample();
        f[2] += 1e-3 * noise.sample();
        log += &format!("{},{},{},{}\n", f[0], f[1], f[2], f[3]);
    }
    let data = file(dir.path(), "step.csv", &log);
    let config = file(
        dir.path(),
        "id.toml",
        "[data]\ntime = \"t\"\nstates = [\"x0\", \"x1\"]\ninputs = [\"u0\"]\n\
         outliers = { k = 6.0, policy = \"skip\" }\n\
         [parameterisation]\ntype = \"full_ab\"\n[identifier]\na_m = -2.0\n\
         [law]\ntype = \"lyapunov\"\ngamma = 20.0\n",
    );
    let (code, summary, err) = run_identify(&data, &config, &dir.path().join("out"));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        summary["outliers"]["count"].as_u64().unwrap() >= 10,
        "{}",
        summary["outliers"]
    );
    let fit = &summary["least_squares_fit"];
    assert!(fit["disagree"].as_array().unwrap().is_empty(), "{fit}");
    // Within 0.01 of the plant (measured: 1.1·10⁻³ at most, the midpoint's
    // own (ωΔt)²/12 at ω = 3); across the skipped rows the damping was 0.05 off.
    let theta: Vec<f64> = fit["theta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        worst_error(&theta, &[0.0, 1.0, -4.0, -0.4, 0.0, 1.0]) < 0.01,
        "{theta:?}"
    );
}

/// A noise-free log: the oscillator at rest after a decay, then a square
/// input. The MAD of ε is rounding by then, and the check at k = 1000 took
/// the first samples after the step for outliers (5·10⁴ robust deviations):
/// they were skipped, the skipped rows made a gap beyond `max_gap`, and the
/// run stopped with θ̂ 6 % off. Against its floor of the state's range the
/// step passes, and a fault of half the signal is still caught.
#[test]
fn a_step_on_data_without_noise_is_not_taken_for_an_outlier() {
    let dir = tempfile::tempdir().unwrap();
    let (dt, steps) = (0.01, 20_000);
    let a = nalgebra::Matrix2::new(0.0, 1.0, -4.0, -0.4);
    let b = nalgebra::Vector2::new(0.0, 1.0);
    let phi = (a * dt).exp();
    // The input held over each interval, exactly: Γ = A⁻¹(Φ − I)B.
    let gamma = a.try_inverse().unwrap() * (phi - nalgebra::Matrix2::identity()) * b;
    let mut x = nalgebra::Vector2::new(1.0, 0.0);
    let (mut clean, mut faulty) = (String::from("t,x0,x1,u0\n"), String::from("t,x0,x1,u0\n"));
    for k in 0..=steps {
        let t = k as f64 * dt;
        let u = match t {
            t if t < 60.0 => 0.0,
            t if (t / 10.0) as u64 % 2 == 0 => 1.0,
            _ => -1.0,
        };
        clean += &format!("{t},{},{},{u}\n", x[0], x[1]);
        // A spike among the first samples, before the innovation check's
        // window is full (the screen of the first samples has it), must not
        // raise the floor for the rest of the run: the later glitch of half
        // the signal is still caught.
        let glitch = match k {
            10 => 20.0,
            12_000 => 0.5,
            _ => 0.0,
        };
        faulty += &format!("{t},{},{},{u}\n", x[0] + glitch, x[1]);
        x = phi * x + gamma * u;
    }
    let config = std::fs::read_to_string(root().join("examples/identify/oscillator.toml"))
        .unwrap()
        .replace("update = \"interpolated\"", "update = \"held_inputs\"");
    let config = file(dir.path(), "id.toml", &config);
    let data = file(dir.path(), "clean.csv", &clean);
    let (code, summary, err) = run_identify(&data, &config, &dir.path().join("clean"));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(summary["outliers"]["count"], 0, "{err}");
    let plant = [0.0, 1.0, -4.0, -0.4];
    for (got, want) in theta_of(&summary).iter().zip(plant) {
        assert!((got - want).abs() < 1e-3, "θ̂ {got} for {want}");
    }
    // Read with a held update (x held too), the same log keeps an error of
    // order Δt in ε; the warning names the update that fits these data.
    let held = std::fs::read_to_string(&config)
        .unwrap()
        .replace("update = \"held_inputs\"", "update = \"held\"");
    let held = file(dir.path(), "held.toml", &held);
    let (code, summary, err) = run_identify(&data, &held, &dir.path().join("held"));
    assert_eq!(code, Some(0), "{err}");
    let warning = summary["prediction"]["warning"]
        .as_str()
        .unwrap_or_default();
    assert!(
        warning.contains("\"held_inputs\" for inputs held"),
        "{summary}"
    );
    let data = file(dir.path(), "faulty.csv", &faulty);
    let faulty_config = std::fs::read_to_string(&config)
        .unwrap()
        .replace(
            "bad_sample = \"stop\"",
            "bad_sample = \"stop\"\noutliers = { k = 1000.0, policy = \"skip\" }",
        )
        .replace("max_gap = 0.1 ", "max_gap = 0.5 ");
    let faulty_config = file(dir.path(), "faulty.toml", &faulty_config);
    let (code, summary, err) = run_identify(&data, &faulty_config, &dir.path().join("faulty"));
    assert_eq!(code, Some(0), "{err}");
    // The early spike, found by the screen of the first samples, and the
    // later glitch.
    assert_eq!(summary["outliers"]["count"], 2, "{err}");
    assert!(
        err.contains("12:2") && err.contains("among the first samples"),
        "{err}"
    );
    assert!(
        err.contains("12002:2") && err.contains("least scale"),
        "{err}"
    );
}
