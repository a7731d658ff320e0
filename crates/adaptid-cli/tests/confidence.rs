//! Confidence intervals in `identify`'s files (theory §8.2): `summary.json`'s
//! `confidence`, the `sd_<name>` columns of `estimates.csv`, the
//! `[confidence]` table's checks, and the intervals' coverage over seeded
//! noisy records of the oscillator.

mod common;

use std::path::Path;

use common::*;

/// The oscillator's θ = vec A.
const A: [f64; 4] = [0.0, 1.0, -4.0, -0.4];

/// A noisy record of the oscillator: σ = 0.01 on each state (1 % of the
/// states' amplitude, about 1), samples every 0.01 up to `t_end`.
fn record(dir: &Path, seed: u64, t_end: f64) -> std::path::PathBuf {
    let sc = file(
        dir,
        &format!("scenario-{seed}.toml"),
        &oscillator(
            0.01,
            t_end,
            &format!("[noise]\nstd = 0.01\nseed = {seed}\n"),
        ),
    );
    let data = dir.join(format!("data-{seed}.csv"));
    adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(dir.join(format!("sim-{seed}")))
        .arg("--write-data")
        .arg(&data)
        .assert()
        .success();
    data
}

/// An identification setup of the oscillator with `law` and `extra` tables.
fn setup(law: &str, extra: &str) -> String {
    format!(
        r#"
[data]
time = "t"
states = ["x0", "x1"]
inputs = ["u0"]

[parameterisation]
type = "full_matrix"
b = [[0.0], [1.0]]

[identifier]
a_m = -2.0

[law]
{law}

[run]
record_every = 50

{extra}
"#
    )
}

/// Least squares with a weak prior, Γ₀ = 10⁶·I: the jackknife counts the
/// noise, not the pull of the prior, which is ΓΓ₀⁻¹(θ̂(0) − θ); with
/// Γ₀ = 100 that pull (about 10⁻³ here) is as large as the standard errors
/// and the 95 % intervals held the truth in only 40 of 80 cases.
const LEAST_SQUARES: &str = "type = \"least_squares\"\ngamma0 = 1e6\nlambda = 2.0\nalpha = 0.1";

/// `identify data --config (law, extra)` into `out`, its summary and output.
fn identify(
    dir: &Path,
    data: &Path,
    name: &str,
    law: &str,
    extra: &str,
) -> (serde_json::Value, std::process::Output) {
    identify_text(dir, data, name, &setup(law, extra))
}

/// `identify data --config CONFIG` (the file's `text`) into `dir/name`, its
/// summary (null if none was written) and output.
fn identify_text(
    dir: &Path,
    data: &Path,
    name: &str,
    text: &str,
) -> (serde_json::Value, std::process::Output) {
    let config = file(dir, &format!("{name}.toml"), text);
    let out = dir.join(name);
    let output = adaptid()
        .arg("identify")
        .arg(data)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let summary = if out.join("summary.json").exists() {
        read_json(&out.join("summary.json"))
    } else {
        serde_json::Value::Null
    };
    (summary, output)
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn least_squares_intervals_cover_the_truth_at_their_level_over_seeded_records() {
    let dir = tempfile::tempdir().unwrap();
    let (mut covered, mut total) = (0, 0);
    let mut estimates: Vec<Vec<f64>> = Vec::new();
    let mut reported_sd: Vec<Vec<f64>> = Vec::new();
    for seed in 1..=20 {
        let data = record(dir.path(), seed, 100.0);
        let (s, output) = identify(dir.path(), &data, &format!("id-{seed}"), LEAST_SQUARES, "");
        assert!(output.status.success(), "seed {seed}");
        let c = &s["confidence"];
        assert_eq!(c["level"], 0.95);
        // Blocks of 10/λ = 5 over T = 100.
        assert_eq!(c["blocks"], 20);
        assert_eq!(c["degrees_of_freedom"], 19.0);
        let (lo, hi) = (numbers(&c["lower"]), numbers(&c["upper"]));
        let theta = numbers(&s["theta_hat_final"]);
        for i in 0..4 {
            assert!(lo[i] < theta[i] && theta[i] < hi[i], "seed {seed}: {c}");
            total += 1;
            covered += usize::from(lo[i] <= A[i] && A[i] <= hi[i]);
        }
        estimates.push(theta);
        reported_sd.push(numbers(&c["standard_errors"]));
    }
    // 95 % of 80 intervals is 76; at least 68 fails with probability ~1e-4
    // if they are calibrated, and almost surely if the standard errors were
    // half what they should be (coverage 68 %).
    println!("coverage {covered}/{total}");
    assert!(
        covered >= 68,
        "{covered} of {total} intervals hold the truth"
    );
    // And not too wide either: the spread of θ̂ over the 20 records against
    // the mean standard error reported. With 20 records the sample standard
    // deviation is within ±16 % (one σ) of the true one, so [0.6, 1.6] is
    // about three σ either way.
    for i in 0..4 {
        let mean = estimates.iter().map(|t| t[i]).sum::<f64>() / 20.0;
        let spread = (estimates.iter().map(|t| (t[i] - mean).powi(2)).sum::<f64>() / 19.0).sqrt();
        let sd = reported_sd.iter().map(|s| s[i]).sum::<f64>() / 20.0;
        println!("θ{i}: spread {spread:.3e}, mean reported sd {sd:.3e}");
        assert!(
            (0.6..=1.6).contains(&(spread / sd)),
            "θ{i}: spread {spread:e} against a reported {sd:e}"
        );
    }
}

#[test]
fn estimates_csv_has_the_standard_errors_beside_the_estimates_once_there_are_enough_blocks() {
    let dir = tempfile::tempdir().unwrap();
    let data = record(dir.path(), 7, 60.0);
    let (s, output) = identify(dir.path(), &data, "ls", LEAST_SQUARES, "");
    assert!(output.status.success());
    let text = std::fs::read_to_string(dir.path().join("ls/estimates.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let names: Vec<String> = s["names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    let expected: Vec<String> = std::iter::once("t".to_string())
        .chain(names.iter().cloned())
        .chain(names.iter().map(|n| format!("sd_{n}")))
        .chain(["eps_x0".to_string(), "eps_x1".to_string()])
        .collect();
    assert_eq!(header, expected);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // P + 1 = 5 blocks of 5 are needed: the first rows have none.
    assert!(rows[0][5..9].iter().all(|f| f.is_empty()), "{:?}", rows[0]);
    let first = rows
        .iter()
        .position(|r| !r[5].is_empty())
        .expect("standard errors appear");
    let t_first: f64 = rows[first][0].parse().unwrap();
    assert!((20.0..=25.0).contains(&t_first), "first at t = {t_first}");
    // Standard errors from the first row with enough blocks on, and the last
    // row's are the summary's. (Whether they shrink between two rows is not
    // asserted: with 4 degrees of freedom at the first, the jackknife's own
    // spread is about 35 %.)
    for f in &rows[first][5..9] {
        let sd: f64 = f.parse().unwrap();
        assert!(sd.is_finite() && sd > 0.0, "{:?}", rows[first]);
    }
    let last: Vec<f64> = rows.last().unwrap()[5..9]
        .iter()
        .map(|f| f.parse().unwrap())
        .collect();
    assert_eq!(last, numbers(&s["confidence"]["standard_errors"]));
}

#[test]
fn a_law_without_covariance_has_no_intervals_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let data = record(dir.path(), 3, 20.0);
    let (s, output) = identify(
        dir.path(),
        &data,
        "lyap",
        "type = \"lyapunov\"\ngamma = 20.0",
        "",
    );
    assert!(output.status.success());
    assert!(s["confidence"].is_null());
    assert!(s["confidence_note"]
        .as_str()
        .unwrap()
        .contains("least_squares"));
    let header = std::fs::read_to_string(dir.path().join("lyap/estimates.csv")).unwrap();
    assert!(!header.lines().next().unwrap().contains("sd_"));
    // Turned off by hand.
    let (s, output) = identify(
        dir.path(),
        &data,
        "off",
        LEAST_SQUARES,
        "[confidence]\nenabled = false",
    );
    assert!(output.status.success());
    assert!(s["confidence"].is_null());
    assert_eq!(s["confidence_note"], "confidence.enabled = false");
}

#[test]
fn too_short_a_record_for_the_blocks_is_a_warning_not_an_interval() {
    let dir = tempfile::tempdir().unwrap();
    // T = 10: two blocks of 5, where P + 1 = 5 are needed.
    let data = record(dir.path(), 4, 10.0);
    let (s, output) = identify(dir.path(), &data, "short", LEAST_SQUARES, "");
    assert!(output.status.success());
    assert!(s["confidence"].is_null());
    let note = s["confidence_note"].as_str().unwrap();
    assert!(note.contains("block_length = 5"), "{note}");
    assert!(String::from_utf8_lossy(&output.stderr).contains("warning: no confidence intervals"));
    // Shorter blocks make enough of them.
    let (s, _) = identify(
        dir.path(),
        &data,
        "blocks",
        LEAST_SQUARES,
        "[confidence]\nblock_length = 1.0\nlevel = 0.9",
    );
    assert_eq!(s["confidence"]["blocks"], 10);
    assert_eq!(s["confidence"]["level"], 0.9);
}

#[test]
fn bad_confidence_settings_are_refused_with_their_key() {
    let dir = tempfile::tempdir().unwrap();
    let data = record(dir.path(), 5, 10.0);
    let forgetting = format!("{LEAST_SQUARES}\nforgetting = {{ beta = 0.1, bound = 1000.0 }}");
    let cases: [(&str, &str, &str); 6] = [
        (
            "type = \"lyapunov\"\ngamma = 20.0",
            "[confidence]\nlevel = 0.95",
            "`confidence`",
        ),
        (&forgetting, "[confidence]\nlevel = 0.95", "`confidence`"),
        (
            LEAST_SQUARES,
            "[confidence]\nlevel = 1.5",
            "`confidence.level`",
        ),
        (
            LEAST_SQUARES,
            "[confidence]\nlevel = 0.0",
            "`confidence.level`",
        ),
        (
            LEAST_SQUARES,
            "[confidence]\nblock_length = -1.0",
            "`confidence.block_length`",
        ),
        (LEAST_SQUARES, "[confidence]\nlevle = 0.9", "levle"),
    ];
    for (k, (law, extra, expected)) in cases.iter().enumerate() {
        let (_, output) = identify(dir.path(), &data, &format!("bad-{k}"), law, extra);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{extra}: {stderr}");
        assert!(stderr.contains(expected), "{extra}: {stderr}");
    }
}

/// The example pair of docs/cli.md's "The gate": the paper's noise-free
/// gyroscope written by `simulate --write-data`, identified by least squares
/// on the physical form with Ω̂ gated.
#[test]
fn the_gated_omega_of_the_settle_example_is_within_two_percent_by_t_0_2_with_a_ten_percent_peak() {
    let dir = tempfile::tempdir().unwrap();
    let ex = root().join("examples");
    let data = dir.path().join("settle.csv");
    adaptid()
        .arg("simulate")
        .arg(ex.join("scenarios/gyroscope_settle.toml"))
        .arg("--out")
        .arg(dir.path().join("sim"))
        .arg("--write-data")
        .arg(&data)
        .assert()
        .success();
    let out = dir.path().join("id");
    let output = adaptid()
        .arg("identify")
        .arg(&data)
        .arg("--config")
        .arg(ex.join("identify/gyroscope_settle.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let s = read_json(&out.join("summary.json"));
    let g = &s["gate"];
    let omega = 0.1;
    assert_eq!(g["parameter"], "omega_z");
    assert_eq!(g["held"], 0.09);
    // The library's run of the same configuration (adaptid-mems' settle
    // test, plant and identifier integrated together) opens at 0.1716; from
    // samples interpolated between steps of 2e-4 the same to O(dt²).
    let opened = g["trusted_since"].as_f64().expect("the gate opened");
    assert!(opened <= 0.2, "opened at {opened}");
    let (header, rows) = read_csv(&out.join("estimates.csv"));
    let t = header.iter().position(|h| h == "t").unwrap();
    let gated = header.iter().position(|h| h == "gated_omega_z").unwrap();
    let raw = header.iter().position(|h| h == "omega_z").unwrap();
    let (mut peak, mut peak_raw, mut after) = (0.0f64, 0.0f64, 0.0f64);
    for r in &rows {
        let e = (r[gated] - omega).abs() / omega;
        peak = peak.max(e);
        peak_raw = peak_raw.max((r[raw] - omega).abs() / omega);
        if r[t] >= opened {
            after = after.max(e);
        } else {
            // The prior is held, exactly, until the gate opens.
            assert_eq!(r[gated], 0.09, "t = {}", r[t]);
        }
    }
    // The peak is the prior's own 10 % error; the ungated estimate
    // overshoots it (12 % in the library's run), which the gate hides.
    assert!(peak <= 0.1 + 1e-12, "peak {peak}");
    assert!(peak_raw > 0.1, "ungated peak {peak_raw}");
    assert!(after <= 0.02, "after opening {after}");
}

#[test]
fn bad_gate_settings_are_refused_with_their_key() {
    let dir = tempfile::tempdir().unwrap();
    let data = record(dir.path(), 6, 10.0);
    let cases: [(&str, &str, &str); 6] = [
        (
            "type = \"lyapunov\"\ngamma = 20.0",
            "[gate]\nparameter = \"A[1][0]\"\nprior = 0.2\nband = 0.02",
            "`gate`",
        ),
        (
            LEAST_SQUARES,
            "[gate]\nparameter = \"omega\"\nprior = 0.2\nband = 0.02",
            "`gate.parameter`",
        ),
        (
            LEAST_SQUARES,
            "[gate]\nparameter = \"A[1][0]\"\nprior = 0.0\nband = 0.02",
            "`gate.prior`",
        ),
        (
            LEAST_SQUARES,
            "[gate]\nparameter = \"A[1][0]\"\nprior = 0.2\nband = 1.5",
            "`gate.band`",
        ),
        (
            LEAST_SQUARES,
            "[gate]\nparameter = \"A[1][0]\"\nprior = 0.2",
            "band",
        ),
        // θ̂(0) = 0 (no theta0): a box of ±0.2·0 would claim A known exactly.
        (
            LEAST_SQUARES,
            "[gate]\nparameter = \"A[1][0]\"\nprior = 0.2\nband = 0.02",
            "θ̂(0) is 0 for A[0][0], A[0][1], A[1][0], A[1][1]",
        ),
    ];
    for (k, (law, extra, expected)) in cases.iter().enumerate() {
        let (_, output) = identify(dir.path(), &data, &format!("gate-{k}"), law, extra);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{extra}: {stderr}");
        assert!(stderr.contains(expected), "{extra}: {stderr}");
    }
}

/// `gate.statistical` in `identify`: on a noisy record the gate waits for the
/// jackknife's interval as well as the noise-free bound, so it opens no
/// sooner than the bound alone and not before the jackknife has its P + 1 = 5
/// blocks (of 10/λ = 5); the prior is held exactly until then. Without the
/// intervals it is refused at its key.
#[test]
fn the_statistical_gate_waits_for_the_interval_on_a_noisy_record() {
    let dir = tempfile::tempdir().unwrap();
    let data = record(dir.path(), 6, 60.0);
    let gate = "[gate]\nparameter = \"A[1][0]\"\nprior = 0.2\nband = 0.02";
    let run = |name: &str, extra: &str| {
        let text = setup(LEAST_SQUARES, extra)
            .replace("a_m = -2.0", "a_m = -2.0\ntheta0 = [0.1, 0.9, -3.5, -0.3]");
        let (_, output) = identify_text(dir.path(), &data, name, &text);
        (dir.path().join(name), output)
    };
    let (out, output) = run("bound", gate);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let bound = read_json(&out.join("summary.json"))["gate"].clone();
    assert_eq!(bound["statistical"], false);
    let opened_bound = bound["trusted_since"].as_f64().expect("the bound opens");
    // So the wait below is the interval's, not the bound's.
    assert!(
        opened_bound < 22.5,
        "the bound alone opens at {opened_bound}"
    );

    let (out, output) = run("statistical", &format!("{gate}\nstatistical = true"));
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let s = read_json(&out.join("summary.json"));
    let g = &s["gate"];
    assert_eq!(g["statistical"], true);
    let opened = g["trusted_since"]
        .as_f64()
        .expect("the statistical gate opens");
    assert!(
        opened >= opened_bound,
        "{opened} before the bound's {opened_bound}"
    );
    assert!(
        opened >= 22.5,
        "opened at {opened}, before the jackknife had 5 blocks"
    );
    // It took the interval to the last sample, by then inside the band.
    assert!(g["void"].is_null());
    let half = g["interval_half_width_final"].as_f64().unwrap();
    let reported = g["reported_final"].as_f64().unwrap();
    assert!(
        half <= 0.02 / 1.02 * reported.abs(),
        "±{half} around {reported}"
    );
    let (header, rows) = read_csv(&out.join("estimates.csv"));
    let t = header.iter().position(|h| h == "t").unwrap();
    let gated = header.iter().position(|h| h == "gated_A[1][0]").unwrap();
    for r in rows.iter().filter(|r| r[t] < opened) {
        assert_eq!(r[gated], -3.5, "t = {}", r[t]);
    }

    let (_, output) = run(
        "off",
        &format!("{gate}\nstatistical = true\n\n[confidence]\nenabled = false"),
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("`gate.statistical`"), "{stderr}");
}

/// `simulate`'s summary, its stderr, and the folder it wrote into.
fn simulate(dir: &Path, name: &str, scenario: &str) -> (serde_json::Value, std::process::Output) {
    let sc = file(dir, &format!("{name}.toml"), scenario);
    let out = dir.join(name);
    let output = adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let summary = if out.join("summary.json").exists() {
        read_json(&out.join("summary.json"))
    } else {
        serde_json::Value::Null
    };
    (summary, output)
}

/// The `<polygon>` elements of an SVG that parses as XML: the shaded bands
/// (no other element of the estimates figure is a polygon).
fn polygons(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("polygon"))
        .count()
}

/// examples/scenarios/oscillator_intervals.toml: least squares on 1 % noise
/// with intervals, in every file `simulate` writes.
#[test]
fn the_intervals_example_writes_them_in_the_summary_the_columns_the_model_and_the_figure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("intervals");
    let data = dir.path().join("data.csv");
    let output = adaptid()
        .arg("simulate")
        .arg(root().join("examples/scenarios/oscillator_intervals.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--write-data")
        .arg(&data)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    let s = read_json(&out.join("summary.json"));
    let c = &s["confidence"];
    assert_eq!(c["level"], 0.95);
    assert_eq!(c["blocks"], 12, "60 / 5");
    assert_eq!(c["degrees_of_freedom"], 11.0);
    assert!(s["confidence_note"].is_null());
    let (theta, truth) = (numbers(&s["theta_hat_final"]), numbers(&s["theta_true"]));
    let (sd, lower, upper) = (
        numbers(&c["standard_errors"]),
        numbers(&c["lower"]),
        numbers(&c["upper"]),
    );
    let covers: Vec<bool> = c["covers_truth"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_bool().unwrap())
        .collect();
    assert_eq!(covers.len(), 4);
    for i in 0..4 {
        assert!(sd[i] > 0.0 && lower[i] < theta[i] && theta[i] < upper[i]);
        // covers_truth says what the interval and θ say.
        assert_eq!(
            covers[i],
            lower[i] <= truth[i] && truth[i] <= upper[i],
            "θ{i}"
        );
        // 1 % noise: standard errors well above 0 and well below the
        // entries (|θᵢ| ≥ 0.4 but for θ₀ = 0); measured 3.7e-4 to 1.0e-3.
        println!("sd {i}: {:e}", sd[i]);
        assert!((1e-4..0.05).contains(&sd[i]), "sd {i}: {}", sd[i]);
    }
    assert!(stdout.contains("intervals hold the true θ"), "{stdout}");

    // estimates.csv: sd_<name> beside θ̂, empty until there are P + 1 = 5
    // blocks (t = 25), the last row the summary's.
    let (header, rows) = read_csv(&out.join("estimates.csv"));
    let names: Vec<String> = s["names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    let sd_cols: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| *h == format!("sd_{n}")).unwrap())
        .collect();
    assert!(sd_cols.iter().all(|&k| rows[0][k].is_nan()));
    let first = rows.iter().position(|r| !r[sd_cols[0]].is_nan()).unwrap();
    assert!(
        (20.0..=25.0).contains(&rows[first][0]),
        "t = {}",
        rows[first][0]
    );
    let last = rows.last().unwrap();
    for (i, &k) in sd_cols.iter().enumerate() {
        assert_eq!(last[k], sd[i]);
    }

    // model.json: the covariance, p × p in θ's order, √Σᵢᵢ the standard errors.
    let model = read_json(&out.join("model.json"));
    assert_eq!(model["interval_level"], 0.95);
    assert!(model["covariance_note"].is_null());
    assert_eq!(numbers(&model["standard_errors"]), sd);
    let cov: Vec<Vec<f64>> = serde_json::from_value(model["covariance"].clone()).unwrap();
    assert_eq!((cov.len(), cov[0].len()), (4, 4));
    for i in 0..4 {
        // The core's standard error is √Σᵢᵢ; a relative 1e-12 allows the last bits.
        approx::assert_relative_eq!(cov[i][i].sqrt(), sd[i], max_relative = 1e-12);
        for (j, row) in cov.iter().enumerate() {
            approx::assert_relative_eq!(cov[i][j], row[i], max_relative = 1e-12);
        }
    }

    // estimates.svg: one shaded band per parameter, from the first row with
    // intervals on.
    assert_eq!(polygons(&out.join("estimates.svg")), 4);

    // validate reads the model with its covariance without complaint.
    let val = dir.path().join("val");
    adaptid()
        .arg("validate")
        .arg(&data)
        .arg("--model")
        .arg(out.join("model.json"))
        .arg("--out")
        .arg(&val)
        .assert()
        .success();
    assert!(
        read_json(&val.join("summary.json"))["mean_fit"]
            .as_f64()
            .unwrap()
            > 90.0
    );
}

/// With the truth known and 1 % noise, simulate's covers_truth over seeded
/// runs is the intervals' calibration on the user's own plant.
#[test]
fn simulate_covers_truth_over_seeded_runs_at_about_the_level() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("examples/scenarios/oscillator_intervals.toml"))
        .unwrap();
    let (mut covered, mut total) = (0, 0);
    for seed in 1..=20 {
        let sc = text.replace("seed = 7", &format!("seed = {seed}"));
        let (s, output) = simulate(dir.path(), &format!("seed-{seed}"), &sc);
        assert!(output.status.success());
        for b in s["confidence"]["covers_truth"].as_array().unwrap() {
            covered += usize::from(b.as_bool().unwrap());
            total += 1;
        }
    }
    // As for identify's records above: 95 % of 80 intervals is 76, and
    // fewer than 68 has probability ~1e-4 if they are calibrated (the
    // calibration itself is asserted in the core's tests over hundreds of runs).
    // Measured: 74 of 80.
    println!("simulate: covers_truth {covered}/{total}");
    assert_eq!(total, 80);
    assert!(covered >= 68, "{covered} of {total}");
}

#[test]
fn simulate_without_intervals_says_why_writes_no_columns_no_covariance_and_no_band() {
    let dir = tempfile::tempdir().unwrap();
    let (s, output) = simulate(dir.path(), "lyap", &oscillator(0.01, 20.0, ""));
    assert!(output.status.success());
    assert!(s["confidence"].is_null());
    let note = s["confidence_note"].as_str().unwrap();
    assert!(note.contains("least_squares"), "{note}");
    let out = dir.path().join("lyap");
    let header = std::fs::read_to_string(out.join("estimates.csv")).unwrap();
    assert!(!header.lines().next().unwrap().contains("sd_"));
    let model = read_json(&out.join("model.json"));
    assert!(model["covariance"].is_null() && model["standard_errors"].is_null());
    assert_eq!(model["covariance_note"].as_str(), Some(note));
    assert_eq!(polygons(&out.join("estimates.svg")), 0);
    // An adaptive solver: off by default with the reason, refused when asked.
    let ls = oscillator(0.01, 20.0, "")
        .replace("type = \"lyapunov\"\ngamma = 20.0", LEAST_SQUARES)
        .replace("[simulation]", "[simulation]\nintegrator = \"dopri5\"");
    let (s, output) = simulate(dir.path(), "dopri5", &ls);
    assert!(output.status.success());
    assert!(s["confidence"].is_null());
    assert!(s["confidence_note"].as_str().unwrap().contains("dopri5"));
    let (_, output) = simulate(
        dir.path(),
        "dopri5-asked",
        &format!("{ls}\n[confidence]\nlevel = 0.9\n"),
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("`confidence`") && stderr.contains("dopri5"),
        "{stderr}"
    );
}

#[test]
fn simulate_refuses_the_settings_identify_refuses_with_their_key() {
    let dir = tempfile::tempdir().unwrap();
    let noisy = "[noise]\nstd = 0.01\nseed = 1\n";
    let ls =
        oscillator(0.01, 10.0, noisy).replace("type = \"lyapunov\"\ngamma = 20.0", LEAST_SQUARES);
    let lyapunov = oscillator(0.01, 10.0, noisy);
    let forgetting = ls.replace(
        "alpha = 0.1",
        "alpha = 0.1\nforgetting = { beta = 0.1, bound = 1000.0 }",
    );
    let dopri5 = oscillator(0.01, 10.0, "")
        .replace("type = \"lyapunov\"\ngamma = 20.0", LEAST_SQUARES)
        .replace("[simulation]", "[simulation]\nintegrator = \"dopri5\"");
    let cases: [(&str, &str, &str); 8] = [
        (&lyapunov, "[confidence]\nlevel = 0.95", "`confidence`"),
        (&forgetting, "[confidence]\nlevel = 0.95", "`confidence`"),
        (&ls, "[confidence]\nlevel = 1.5", "`confidence.level`"),
        (
            &ls,
            "[confidence]\nblock_length = 0.0",
            "`confidence.block_length`",
        ),
        (
            &lyapunov,
            "[gate]\nparameter = \"A[1][0]\"\nprior = 0.2\nband = 0.02",
            "`gate`",
        ),
        (
            &ls,
            "[gate]\nparameter = \"omega\"\nprior = 0.2\nband = 0.02",
            "`gate.parameter`",
        ),
        // θ̂(0) = 0: a relative prior box would claim θ known.
        (
            &ls,
            "[gate]\nparameter = \"A[1][0]\"\nprior = 0.2\nband = 0.02",
            "`gate.prior`",
        ),
        (
            &dopri5,
            "[identifier]\n[gate]\nparameter = \"A[1][0]\"\nprior = 0.2\nband = 0.02",
            "`gate`",
        ),
    ];
    for (k, (scenario, extra, expected)) in cases.iter().enumerate() {
        let text = if extra.starts_with("[identifier]") {
            // θ̂(0) away from zero, so that the gate's box is not refused first.
            format!(
                "{}\n{}",
                scenario.replace("a_m = -2.0", "a_m = -2.0\ntheta0 = [0.1, 0.9, -3.5, -0.3]"),
                extra.trim_start_matches("[identifier]\n")
            )
        } else {
            format!("{scenario}\n{extra}\n")
        };
        let (_, output) = simulate(dir.path(), &format!("bad-{k}"), &text);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{extra}: {stderr}");
        assert!(stderr.contains(expected), "{extra}: {stderr}");
        assert!(
            !dir.path().join(format!("bad-{k}/summary.json")).exists(),
            "{extra}: refused before running"
        );
    }
}

/// The gate in `simulate`: the settle example's scenario with identify's
/// `[gate]` runs it in the library's joint run, plant and identifier together.
#[test]
fn simulate_gates_omega_on_the_settle_scenario_as_identify_does_on_its_record() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        std::fs::read_to_string(root().join("examples/scenarios/gyroscope_settle.toml")).unwrap();
    let sc = format!("{text}\n[gate]\nparameter = \"omega_z\"\nprior = 0.2\nband = 0.02\n");
    let (s, output) = simulate(dir.path(), "gated", &sc);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let g = &s["gate"];
    assert_eq!(g["parameter"], "omega_z");
    assert_eq!(g["held"], 0.09);
    assert!(g["void"].is_null());
    // adaptid-mems' settle test (the library's joint run, with the law's
    // Γ(t)) opens at 0.1716; so does this one (measured), whose Γ(t) along
    // the run is (Γ₀⁻¹ + R)⁻¹ from the steps of 2e-4. The range allows
    // records of 1e-3 either way.
    let opened = g["trusted_since"].as_f64().expect("the gate opened");
    assert!((0.17..=0.173).contains(&opened), "opened at {opened}");
    let (header, rows) = read_csv(&dir.path().join("gated/estimates.csv"));
    let t = header.iter().position(|h| h == "t").unwrap();
    let gated = header.iter().position(|h| h == "gated_omega_z").unwrap();
    let mut peak = 0.0f64;
    for r in &rows {
        let e = (r[gated] - 0.1).abs() / 0.1;
        peak = peak.max(e);
        if r[t] < opened {
            assert_eq!(r[gated], 0.09, "t = {}", r[t]);
        } else {
            assert!(e <= 0.02, "t = {}: {e}", r[t]);
        }
    }
    assert!(peak <= 0.1 + 1e-12, "peak {peak}");
}

/// Issue 17's two convergence targets met by one scenario file
/// (`examples/scenarios/gyroscope_noisy.toml`): with its 1 % noise the gated
/// Ω̂ has an RMS relative error ≤ 1 % over t ∈ [20, 60] (measured 0.873 % at
/// its seed, the worst of seeds 1–18, which span 0.15–0.87 %; λ = 5 spans
/// 0.24–1.56 %), and the same file without `[noise]` (and so without the
/// statistical wait) reports Ω̂ within 2 % from t ≤ 0.2 on (measured 0.157)
/// with a peak of the prior's 10 %.
#[test]
fn the_noisy_gyroscope_example_meets_both_convergence_targets() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        std::fs::read_to_string(root().join("examples/scenarios/gyroscope_noisy.toml")).unwrap();
    let omega = 0.1;
    let column = |run: &str, name: &str| {
        let (header, rows) = read_csv(&dir.path().join(run).join("estimates.csv"));
        let t = header.iter().position(|h| h == "t").unwrap();
        let k = header.iter().position(|h| h == name).unwrap();
        rows.iter().map(|r| (r[t], r[k])).collect::<Vec<_>>()
    };

    let (s, output) = simulate(dir.path(), "noisy", &text);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(s["mode"], "sampled");
    let window: Vec<f64> = column("noisy", "gated_omega_z")
        .into_iter()
        .filter(|(t, _)| (20.0..=60.0).contains(t))
        .map(|(_, w)| ((w - omega) / omega).powi(2))
        .collect();
    assert!(window.len() >= 4000, "{} rows in [20, 60]", window.len());
    let rms = (window.iter().sum::<f64>() / window.len() as f64).sqrt();
    assert!(rms <= 0.01, "noisy RMS {rms}");
    // The statistical gate waits for the jackknife's P + 1 = 8 blocks of
    // 10/λ = 0.1 (the last at least half a block) as well as the bound.
    assert_eq!(s["gate"]["statistical"], true);
    let opened = s["gate"]["trusted_since"]
        .as_f64()
        .expect("the gate opened");
    assert!(opened >= 0.75, "opened at {opened}");
    // Well damped with the noise too (measured: opens at 8.15, the prior's
    // 10 % until then, at most 1.92 % after).
    let peak = within_two_percent_after(&column("noisy", "gated_omega_z"), opened);
    assert!(peak <= 0.1 + 1e-12, "noisy peak {peak}");

    let start = text.find("\n[noise]\n").expect("the example has [noise]") + 1;
    let end = start + text[start..].find("\n\n").unwrap();
    // Noise-free, the bound alone certifies: the statistical wait goes too.
    let clean = format!("{}{}", &text[..start], &text[end..])
        .replace("t_end = 60.0", "t_end = 2.0")
        .replace("record_every = 0.01", "record_every = 0.001")
        .replace("statistical = true\n", "");
    assert!(clean.contains("t_end = 2.0") && clean.contains("record_every = 0.001"));
    assert!(!clean.contains("[noise]\n") && clean.contains("[gate]\n"));
    assert!(!clean.contains("statistical = true"));
    let (s, output) = simulate(dir.path(), "clean", &clean);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(s["mode"], "joint");
    let opened = s["gate"]["trusted_since"]
        .as_f64()
        .expect("the gate opened");
    assert!(opened <= 0.2, "opened at {opened}");
    let peak = within_two_percent_after(&column("clean", "gated_omega_z"), opened);
    assert!(peak <= 0.1 + 1e-12, "peak {peak}");
}

/// Checks that the reported Ω̂ of `rows` (t, Ω̂) is within 2 % of Ω_z = 0.1
/// from `opened` on; its peak relative error over the whole run.
fn within_two_percent_after(rows: &[(f64, f64)], opened: f64) -> f64 {
    let omega = 0.1;
    let mut peak = 0.0f64;
    for &(t, w) in rows {
        let e = (w - omega).abs() / omega;
        peak = peak.max(e);
        if t >= opened {
            assert!(e <= 0.02, "t = {t}: {e}");
        }
    }
    peak
}

/// The normalised gradient started at the truth (converged): with
/// `[confidence]` it gets the sensitivity intervals of theory §8.2, which the
/// library measured conservative (96.5–99.5 % over 200 runs). A law that
/// forgets its blocks fast can leave fewer than 3 effective degrees of
/// freedom: then there are none, and the note says so. Without the table
/// there are none either, and the note says how to ask.
#[test]
fn the_normalised_gradient_has_conservative_intervals_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let law = "type = \"normalised_gradient\"\ngamma = 0.1\nlambda = 2.0\nalpha = 0.01";
    let at_truth =
        |text: String| text.replace("a_m = -2.0", "a_m = -2.0\ntheta0 = [0.0, 1.0, -4.0, -0.4]");
    let (mut missed, mut total, mut without) = (0, 0, 0);
    for seed in 1..=10 {
        let data = record(dir.path(), 100 + seed, 100.0);
        let (s, output) = identify_text(
            dir.path(),
            &data,
            &format!("ng-{seed}"),
            &at_truth(setup(law, "[confidence]\nlevel = 0.95")),
        );
        assert!(
            output.status.success(),
            "seed {seed}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        let c = &s["confidence"];
        if c.is_null() {
            let note = s["confidence_note"].as_str().unwrap();
            assert!(note.contains("degrees of freedom"), "seed {seed}: {note}");
            without += 1;
            continue;
        }
        assert!(
            c["method"]
                .as_str()
                .unwrap()
                .contains("normalised gradient"),
            "{c}"
        );
        let (lo, hi) = (numbers(&c["lower"]), numbers(&c["upper"]));
        for i in 0..4 {
            assert!(lo[i] < hi[i], "seed {seed}: {c}");
            total += 1;
            missed += usize::from(!(lo[i] <= A[i] && A[i] <= hi[i]));
        }
    }
    // Measured on these records: 9 of 10 with intervals, 2 of their 36
    // missing θ. At the library's ≥ 96.5 %, 5 or more misses of 36 have
    // probability 0.008; intervals half as wide (about 68 %) would miss 4 or
    // fewer with probability 0.004.
    println!("{missed} of {total} intervals miss θ; {without} runs without");
    assert!(without <= 3, "{without} of 10 runs without intervals");
    assert!(missed <= 4, "{missed} of {total} intervals miss the truth");
    // Not asked for: none, and the note says they come on request.
    let data = record(dir.path(), 3, 20.0);
    let (s, output) = identify(dir.path(), &data, "ng-off", law, "");
    assert!(output.status.success());
    assert!(s["confidence"].is_null());
    assert!(s["confidence_note"]
        .as_str()
        .unwrap()
        .contains("on request"));
    // With a modification the sensitivities are not the law's: an error at its key.
    let modified = format!("{law}\nmodification = {{ type = \"fixed_sigma\", sigma = 0.01 }}");
    let (_, output) = identify(
        dir.path(),
        &data,
        "ng-mod",
        &modified,
        "[confidence]\nlevel = 0.95",
    );
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("`confidence`"));
}

/// The record's columns t, x0, x1, u0 as the core's types.
#[allow(clippy::type_complexity)]
fn read_record(
    data: &Path,
) -> (
    Vec<f64>,
    Vec<nalgebra::Vector2<f64>>,
    Vec<nalgebra::Vector1<f64>>,
) {
    let mut reader = csv::Reader::from_path(data).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (ct, c0, c1, cu) = (col("t"), col("x0"), col("x1"), col("u0"));
    let (mut t, mut x, mut u) = (Vec::new(), Vec::new(), Vec::new());
    for row in reader.records() {
        let row = row.unwrap();
        let v = |c: usize| row[c].parse::<f64>().unwrap();
        t.push(v(ct));
        x.push(nalgebra::Vector2::new(v(c0), v(c1)));
        u.push(nalgebra::Vector1::new(v(cu)));
    }
    (t, x, u)
}

/// `confidence.method = "bootstrap"` gives a law without a covariance of
/// its own (the Lyapunov law) intervals in `identify` (theory §8.6), and they
/// are the library's: the core's `replay` and `NoiseBootstrap` on the same
/// record, seed and K give the same θ̂ and the same standard errors. The noise
/// level is estimated from the record (σ = 0.01 on each state) unless given.
#[test]
fn the_bootstrap_gives_the_lyapunov_law_the_librarys_intervals_in_the_files() {
    use adaptid_core::confidence::{noise_level, replay, NoiseBootstrap};
    use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    let dir = tempfile::tempdir().unwrap();
    let data = record(dir.path(), 7, 40.0);
    let law = "type = \"lyapunov\"\ngamma = 20.0";
    let (s, output) = identify(
        dir.path(),
        &data,
        "boot",
        law,
        "[confidence]\nmethod = \"bootstrap\"\nreplicates = 12\nseed = 5",
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let c = &s["confidence"];
    assert!(c["method"].as_str().unwrap().contains("bootstrap"), "{c}");
    assert_eq!(c["replicates"], 12);
    assert_eq!(c["degrees_of_freedom"], 11.0);
    assert_eq!(c["noise_estimated"], true);
    assert!(c.get("block_length").is_none() && c.get("blocks").is_none());
    // 4 000 second differences: σ̂ within 5 % (about 4 standard errors).
    for sigma in numbers(&c["noise_std"]) {
        assert!((sigma / 0.01 - 1.0).abs() < 0.05, "σ̂ = {sigma}");
    }
    let theta = numbers(&s["theta_hat_final"]);
    let sd = numbers(&c["standard_errors"]);

    // The library on the same record.
    let (t, x, u) = read_record(&data);
    let id = SeriesParallel::builder(
        -2.0 * nalgebra::Matrix2::identity(),
        FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0)).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(20.0).unwrap()),
    )
    .build()
    .unwrap();
    let lib_theta = replay(id.clone(), &mut Rk4, &t, &x, &u).unwrap();
    let sigma = noise_level(&t, &x).unwrap();
    for (a, b) in numbers(&c["noise_std"]).iter().zip(sigma.iter()) {
        approx::assert_relative_eq!(*a, *b, max_relative = 1e-12);
    }
    let lib = NoiseBootstrap::new(12, 0.95, 5)
        .unwrap()
        .confidence(&lib_theta, &x, &sigma, |x| {
            replay(id.clone(), &mut Rk4, &t, x, &u)
        })
        .unwrap();
    for i in 0..4 {
        // The same arithmetic on the same f64s; 1e-9 leaves room for a
        // different summation order of the covariance.
        approx::assert_relative_eq!(theta[i], lib_theta[i], max_relative = 1e-12);
        approx::assert_relative_eq!(sd[i], lib.standard_errors()[i], max_relative = 1e-9);
        assert!(sd[i] > 0.0);
    }
    // estimates.csv: the standard errors at the last row only (the
    // replicates give θ̂(T)); model.json carries the covariance.
    let csv = std::fs::read_to_string(dir.path().join("boot/estimates.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let sd_col = header.iter().position(|h| h.starts_with("sd_")).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows[..rows.len() - 1].iter().all(|r| r[sd_col].is_empty()));
    let last: f64 = rows.last().unwrap()[sd_col].parse().unwrap();
    assert_eq!(last, sd[0]);
    let model = read_json(&dir.path().join("boot/model.json"));
    assert!(!model["covariance"].is_null(), "{model}");

    // A known σ is used as given.
    let (s, output) = identify(
        dir.path(),
        &data,
        "given",
        law,
        "[confidence]\nmethod = \"bootstrap\"\nreplicates = 4\nnoise = [0.01, 0.02]",
    );
    assert!(output.status.success());
    assert_eq!(s["confidence"]["noise_estimated"], false);
    assert_eq!(numbers(&s["confidence"]["noise_std"]), [0.01, 0.02]);
}

/// Every bootstrap key is checked, one bad key at a time, with its name; the
/// bootstrap also takes a law with a robust modification.
#[test]
fn bad_bootstrap_settings_are_refused_with_their_key() {
    let dir = tempfile::tempdir().unwrap();
    let data = record(dir.path(), 8, 10.0);
    let law = "type = \"lyapunov\"\ngamma = 20.0";
    let cases: [(&str, &str); 7] = [
        (
            "method = \"bootstrap\"\nreplicates = 3",
            "`confidence.replicates`",
        ),
        (
            "method = \"bootstrap\"\nnoise = [0.01]",
            "`confidence.noise`",
        ),
        (
            "method = \"bootstrap\"\nnoise = [0.01, -1.0]",
            "`confidence.noise`",
        ),
        (
            "method = \"bootstrap\"\nblock_length = 1.0",
            "`confidence.block_length`",
        ),
        ("method = \"bootstrap\"\nlevel = 2.0", "`confidence.level`"),
        ("method = \"bootsrap\"", "`confidence.method`"),
        ("replicates = 10", "`confidence.replicates`"),
    ];
    for (k, (extra, expected)) in cases.iter().enumerate() {
        let (_, output) = identify(
            dir.path(),
            &data,
            &format!("bad-{k}"),
            law,
            &format!("[confidence]\n{extra}"),
        );
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{extra}: {stderr}");
        assert!(stderr.contains(expected), "{extra}: {stderr}");
    }
    let robust = "type = \"lyapunov\"\ngamma = 20.0\nmodification = { type = \"fixed_sigma\", sigma = 1e-4 }";
    let (s, output) = identify(
        dir.path(),
        &data,
        "robust",
        robust,
        "[confidence]\nmethod = \"bootstrap\"\nreplicates = 4",
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(s["confidence"]["replicates"], 4);
}

/// The replicates replay the run as it went, through a gap it restarted
/// after (`reset`), one it held across (`hold`) and an outlier it held: with
/// σ = 0 given, every replicate is the run itself, so their mean shift from
/// θ̂ is rounding (a replicate that crossed the record otherwise would not
/// land on θ̂), and the standard errors are 0.
#[test]
fn the_bootstrap_replicates_replay_the_runs_gaps_and_holds() {
    let dir = tempfile::tempdir().unwrap();
    let data = record(dir.path(), 9, 40.0);
    let text = std::fs::read_to_string(&data).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let x0 = lines[0].split(',').position(|h| h == "x0").unwrap();
    // Line k + 1 holds the sample at t = 0.01·k: an outlier at t = 25, a gap of
    // 1 from t = 10 and one of 0.3 from t = 30 (removed last to first).
    let mut outlier: Vec<String> = lines[2501].split(',').map(String::from).collect();
    outlier[x0] = "1000.0".into();
    lines[2501] = outlier.join(",");
    lines.drain(3002..3031);
    lines.drain(1002..1101);
    let gapped = dir.path().join("gapped.csv");
    std::fs::write(&gapped, lines.join("\n") + "\n").unwrap();
    for (gap, expect) in [
        ("reset", "restarting after it"),
        ("hold", "holding the last sample"),
    ] {
        let law = "type = \"lyapunov\"\ngamma = 20.0";
        let text = setup(law, "[confidence]\nmethod = \"bootstrap\"\nreplicates = 4\nnoise = [0.0, 0.0]")
            .replace(
                "inputs = [\"u0\"]",
                &format!("inputs = [\"u0\"]\nmax_gap = 0.2\ngap = \"{gap}\"\noutliers = {{ k = 8.0, policy = \"hold\" }}"),
            );
        let (s, output) = identify_text(dir.path(), &gapped, &format!("replay-{gap}"), &text);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "{stderr}");
        assert!(
            stderr.contains(expect) && stderr.contains("outlier"),
            "{stderr}"
        );
        let theta = numbers(&s["theta_hat_final"]);
        let shift = numbers(&s["confidence"]["replicate_shift"]);
        for (d, t) in shift.iter().zip(&theta) {
            // The mean of four equal numbers: a few ulps of θ̂.
            assert!(
                d.abs() <= 1e-14 * t.abs().max(1.0),
                "gap = {gap}: shift {d} of θ̂ {t}"
            );
        }
        for sd in numbers(&s["confidence"]["standard_errors"]) {
            assert!(sd <= 1e-14, "gap = {gap}: standard error {sd}");
        }
    }
}

/// `simulate` bootstraps a noisy run's measured samples as `identify` does
/// the same samples written by `--write-data` (the same replicates, so the
/// same standard errors), with `covers_truth` against the plant; without
/// `[noise]` it refuses the bootstrap, and it checks the keys as `identify` does.
#[test]
fn simulate_bootstraps_its_samples_as_identify_does_and_checks_the_keys() {
    let dir = tempfile::tempdir().unwrap();
    let boot = "[confidence]\nmethod = \"bootstrap\"\nreplicates = 8\nseed = 3";
    let scenario = oscillator(
        0.01,
        40.0,
        &format!("[noise]\nstd = 0.01\nseed = 21\n\n{boot}"),
    );
    let sc = file(dir.path(), "boot.toml", &scenario);
    let data = dir.path().join("boot.csv");
    let output = adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(dir.path().join("sim"))
        .arg("--write-data")
        .arg(&data)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let s = read_json(&dir.path().join("sim/summary.json"));
    let c = &s["confidence"];
    assert!(c["method"].as_str().unwrap().contains("bootstrap"), "{c}");
    assert_eq!(c["covers_truth"].as_array().unwrap().len(), 4);
    for sigma in numbers(&c["noise_std"]) {
        assert!((sigma / 0.01 - 1.0).abs() < 0.05, "σ̂ = {sigma}");
    }
    let sim_sd = numbers(&c["standard_errors"]);
    let (id, output) = identify(
        dir.path(),
        &data,
        "id",
        "type = \"lyapunov\"\ngamma = 20.0",
        boot,
    );
    assert!(output.status.success());
    let id_sd = numbers(&id["confidence"]["standard_errors"]);
    for (a, b) in sim_sd.iter().zip(&id_sd) {
        approx::assert_relative_eq!(*a, *b, max_relative = 1e-9);
    }
    let cases = [
        ("method = \"bootstrap\"", "`confidence.method`", "[noise]"),
        ("method = \"bootsrap\"", "`confidence.method`", "bootsrap"),
        ("replicates = 5", "`confidence.replicates`", "bootstrap"),
    ];
    for (k, (extra, key, says)) in cases.iter().enumerate() {
        let scenario = oscillator(0.01, 2.0, &format!("[confidence]\n{extra}"));
        let (_, output) = simulate(dir.path(), &format!("sim-{k}"), &scenario);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{extra}: {stderr}");
        assert!(
            stderr.contains(key) && stderr.contains(says),
            "{extra}: {stderr}"
        );
    }
}

/// The shipped example (docs/cli.md, "The bootstrap"): the Lyapunov law on
/// the recorded oscillator log gets bootstrap intervals, and each of the four
/// holds the oscillator's A (the log is seeded, so this is one fixed draw, not
/// a coverage figure); σ̂ is the log's noise, about 10⁻³ per state.
#[test]
fn the_bootstrap_example_holds_the_oscillators_a() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("boot");
    let output = adaptid()
        .arg("identify")
        .arg(root().join("examples/data/oscillator.csv"))
        .arg("--config")
        .arg(root().join("examples/identify/oscillator_bootstrap.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let s = read_json(&out.join("summary.json"));
    let c = &s["confidence"];
    assert_eq!(c["replicates"], 30);
    for sigma in numbers(&c["noise_std"]) {
        assert!(sigma > 5e-4 && sigma < 3e-3, "σ̂ = {sigma}");
    }
    let (lower, upper) = (numbers(&c["lower"]), numbers(&c["upper"]));
    for (i, a) in A.iter().enumerate() {
        assert!(
            lower[i] <= *a && *a <= upper[i],
            "A entry {i}: {a} outside [{}, {}]",
            lower[i],
            upper[i]
        );
    }
    assert!(String::from_utf8_lossy(&output.stdout).contains("bootstrap of 30 replicates"));
}
