//! `adaptid validate`: identify → model.json → validate on the same data; a
//! wrong model fits visibly worse; bad files are located errors (exit 2).

mod common;

use std::path::{Path, PathBuf};

use common::*;

/// Runs `identify` on `data` with `config` into `out`, with extra arguments.
fn identify(data: &Path, config: &Path, out: &Path, extra: &[&str]) {
    adaptid()
        .arg("identify")
        .arg(data)
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(extra)
        .assert()
        .success();
}

/// Runs `validate` and returns the assertion and the summary (if written).
fn validate(
    data: &Path,
    model: &Path,
    config: Option<&Path>,
    out: &Path,
) -> (assert_cmd::assert::Assert, Option<serde_json::Value>) {
    let mut cmd = adaptid();
    cmd.arg("validate").arg(data).arg("--model").arg(model);
    if let Some(c) = config {
        cmd.arg("--config").arg(c);
    }
    let assert = cmd.arg("--out").arg(out).assert();
    let summary = out.join("summary.json");
    (assert, summary.exists().then(|| read_json(&summary)))
}

/// The fit of each state.
fn fits(summary: &serde_json::Value) -> Vec<f64> {
    summary["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["fit"].as_f64().unwrap())
        .collect()
}

fn shipped() -> (PathBuf, PathBuf) {
    (
        root().join("examples/data/oscillator.csv"),
        root().join("examples/identify/oscillator.toml"),
    )
}

/// A model.json with its A replaced.
fn with_a(dir: &Path, model: &Path, name: &str, a: [[f64; 2]; 2]) -> PathBuf {
    let mut m = read_json(model);
    m["a"] = serde_json::json!(a);
    file(dir, name, &m.to_string())
}

#[test]
fn identify_writes_model_json_and_it_validates_on_the_shipped_log() {
    let dir = tempfile::tempdir().unwrap();
    let (data, config) = shipped();
    let id = dir.path().join("id");
    identify(&data, &config, &id, &["--discrete", "0.02"]);
    let model = read_json(&id.join("model.json"));
    assert_eq!(model["format"], "adaptid-model");
    // The Lyapunov law has no covariance, and model.json says why.
    assert_eq!(model["covariance"], serde_json::Value::Null);
    assert!(model["covariance_note"]
        .as_str()
        .unwrap()
        .contains("least_squares"));
    assert_eq!(model["states"], serde_json::json!(["x0", "x1"]));
    assert_eq!(model["inputs"], serde_json::json!(["u0"]));
    assert_eq!(model["names"].as_array().unwrap().len(), 4);
    let s = &model["settings"];
    assert_eq!(s["command"], "identify");
    assert_eq!(s["law"], "lyapunov");
    assert_eq!(s["gain"], 20.0);
    assert_eq!(s["parameterisation"], "full_matrix");
    assert_eq!(
        (s["t_start"].as_f64(), s["t_end"].as_f64()),
        (Some(0.0), Some(120.0))
    );
    assert!(s["source"].as_str().unwrap().ends_with("oscillator.toml"));
    // The ZOH form agrees with the series I + A·dt + (A·dt)²/2 + … to its truncation.
    let a: Vec<Vec<f64>> = serde_json::from_value(model["a"].clone()).unwrap();
    let a_d: Vec<Vec<f64>> = serde_json::from_value(model["discrete"]["a_d"].clone()).unwrap();
    let dt = 0.02;
    let am = nalgebra::Matrix2::new(a[0][0], a[0][1], a[1][0], a[1][1]) * dt;
    let series = nalgebra::Matrix2::identity()
        + am
        + am * am / 2.0
        + am * am * am / 6.0
        + am * am * am * am / 24.0
        + am * am * am * am * am / 120.0;
    for i in 0..2 {
        for j in 0..2 {
            assert!((a_d[i][j] - series[(i, j)]).abs() < 1e-8, "{a_d:?}");
        }
    }

    let (assert, summary) = validate(
        &data,
        &id.join("model.json"),
        Some(&config),
        &dir.path().join("val"),
    );
    let out = String::from_utf8(assert.success().get_output().stdout.clone()).unwrap();
    let summary = summary.unwrap();
    let f = fits(&summary);
    // Measured: 99.80 % (x0) and 99.87 % (x1); the issue asks for ≥ 99 %.
    assert!(f.iter().all(|&f| f >= 99.0), "{f:?}");
    assert!(summary["mean_fit"].as_f64().unwrap() >= 99.0);
    // The residuals of the noisy log are not white (the estimate's small error
    // and the noisy x(0) the simulation starts from are correlated), and the
    // report says so, with exit code 0.
    assert_eq!(summary["white"], false);
    assert!(
        out.contains("WARNING: state `x1`: residuals not white"),
        "{out}"
    );
    assert!(!out.contains("is below 90 %"), "{out}");
    let (header, rows) = read_csv(&dir.path().join("val/prediction.csv"));
    assert_eq!(header, ["t", "x0", "x0_predicted", "x1", "x1_predicted"]);
    assert_eq!(rows.len(), 6001);
    assert_eq!((rows[0][1], rows[0][3]), (rows[0][2], rows[0][4]));
    let svg = std::fs::read_to_string(dir.path().join("val/prediction.svg")).unwrap();
    roxmltree::Document::parse(&svg).unwrap();
    assert!(dir.path().join("val/report.txt").exists());
}

#[test]
fn a_wrong_model_fits_visibly_worse() {
    let dir = tempfile::tempdir().unwrap();
    let (data, config) = shipped();
    let id = dir.path().join("id");
    identify(&data, &config, &id, &[]);
    let good = fits(
        &validate(
            &data,
            &id.join("model.json"),
            None,
            &dir.path().join("good"),
        )
        .1
        .unwrap(),
    );
    // The stiffness doubled: measured −38.6 % and −123.2 %.
    let stiff = with_a(
        dir.path(),
        &id.join("model.json"),
        "stiff.json",
        [[0.0, 1.0], [-8.0, -0.4]],
    );
    let (assert, summary) = validate(&data, &stiff, None, &dir.path().join("stiff"));
    let out = String::from_utf8(assert.success().get_output().stdout.clone()).unwrap();
    assert!(out.contains("is below 90 %"), "{out}");
    let bad = fits(&summary.unwrap());
    for (g, b) in good.iter().zip(&bad) {
        assert!(g - b > 100.0, "good {good:?}, stiffness ×2 {bad:?}");
    }
    // The damping's sign flipped: unstable, e^{0.2·120} growth, fit ≈ −1.6·10¹¹ %.
    let flipped = with_a(
        dir.path(),
        &id.join("model.json"),
        "flip.json",
        [[0.0, 1.0], [-4.0, 0.4]],
    );
    let bad = fits(
        &validate(&data, &flipped, None, &dir.path().join("flip"))
            .1
            .unwrap(),
    );
    assert!(bad.iter().all(|&f| f < -1e6), "{bad:?}");
    // One that overflows over the record is a failed run: exit 1.
    let wild = with_a(
        dir.path(),
        &id.join("model.json"),
        "wild.json",
        [[50.0, 0.0], [0.0, 50.0]],
    );
    validate(&data, &wild, None, &dir.path().join("wild"))
        .0
        .code(1)
        .stderr(predicates::str::contains("became non-finite"));
}

#[test]
fn a_clean_log_of_the_true_oscillator_validates_to_the_input_interpolation_error() {
    // simulate without noise writes the exact samples; its model.json (the
    // identified Â, to 1e-14 of A) and the identify model both validate. The
    // floor is not rounding: validate takes u linear between the samples,
    // and u'' = −Σ aω² sin reaches 20, an error of dt²/8·20 = 1e-3 on a u of
    // amplitude 4 at dt = 0.02; measured 99.984 % and 99.974 %.
    let dir = tempfile::tempdir().unwrap();
    let sc = file(dir.path(), "scenario.toml", &oscillator(0.02, 120.0, ""));
    let data = dir.path().join("clean.csv");
    adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(dir.path().join("sim"))
        .arg("--write-data")
        .arg(&data)
        .args(["--discrete", "0.1"])
        .assert()
        .success();
    let sim_model = dir.path().join("sim/model.json");
    let m = read_json(&sim_model);
    assert_eq!(m["settings"]["command"], "simulate");
    assert_eq!(m["discrete"]["dt"], 0.1);
    // Columns from the model (t, x0, x1, u0: what --write-data writes).
    let f = fits(
        &validate(&data, &sim_model, None, &dir.path().join("v_sim"))
            .1
            .unwrap(),
    );
    assert!(f.iter().all(|&f| f > 99.95), "{f:?}");
    let id_cfg = file(dir.path(), "id.toml", &oscillator_id(""));
    identify(&data, &id_cfg, &dir.path().join("id"), &[]);
    let f = fits(
        &validate(
            &data,
            &dir.path().join("id/model.json"),
            Some(&id_cfg),
            &dir.path().join("v_id"),
        )
        .1
        .unwrap(),
    );
    // Measured: 99.984 % and 99.974 %, the same floor.
    assert!(f.iter().all(|&f| f > 99.95), "{f:?}");
}

#[test]
fn bad_model_and_data_files_are_located_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (data, config) = shipped();
    let id = dir.path().join("id");
    identify(&data, &config, &id, &[]);
    let model = id.join("model.json");
    let out = dir.path().join("out");

    let broken = file(
        dir.path(),
        "broken.json",
        "{\n  \"a\": [[0.0, 1.0],\n  oops\n}",
    );
    validate(&data, &broken, None, &out)
        .0
        .code(2)
        .stderr(predicates::str::contains("broken.json:3:"));
    let mut m = read_json(&model);
    m["a"] = serde_json::json!([[0.0, 1.0], [-4.0]]);
    let short = file(dir.path(), "short.json", &m.to_string());
    validate(&data, &short, None, &out)
        .0
        .code(2)
        .stderr(predicates::str::contains(
            "short.json: `a[1]`: 1 entries, expected 2",
        ));

    let no_x1 = file(dir.path(), "no_x1.csv", "t,x0,u0\n0,0,0\n0.02,0,0\n");
    validate(&no_x1, &model, Some(&config), &out)
        .0
        .code(2)
        .stderr(predicates::str::contains(
            "no_x1.csv:1: missing column `x1`",
        ));
    let few = file(dir.path(), "few.csv", "t,x0,x1,u0\n0,0,0,0\n0.02,0,0,0\n");
    validate(&few, &model, Some(&config), &out)
        .0
        .code(2)
        .stderr(predicates::str::contains("too few samples: 2"));
    // Ten samples fit L = 8 but not the default 25: the option is named.
    let mut ten = String::from("t,x0,x1,u0\n");
    for k in 0..10 {
        ten += &format!("{},0.{k},0,{k}\n", 0.02 * k as f64);
    }
    let ten = file(dir.path(), "ten.csv", &ten);
    validate(&ten, &model, Some(&config), &out)
        .0
        .code(2)
        .stderr(predicates::str::contains(
            "`--lags`: 25 lags need L + 2 = 27 samples",
        ))
        .stderr(predicates::str::contains("has 10: give --lags 8 or fewer"));
    let bad_row = file(
        dir.path(),
        "bad_row.csv",
        "t,x0,x1,u0\n0,0,0,0\n0.02,0,abc,0\n",
    );
    validate(&bad_row, &model, Some(&config), &out)
        .0
        .code(2)
        .stderr(predicates::str::contains("bad_row.csv:3:3: column `x1`"));
    assert!(!out.join("summary.json").exists());
    adaptid()
        .args(["identify", "--discrete", "0"])
        .arg(&data)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicates::str::contains("`--discrete`"));
}

/// A model identified with intervals carries its covariance, which validate
/// reads without complaint; a covariance of the wrong size is located.
#[test]
fn a_model_with_its_covariance_validates_and_a_malformed_covariance_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let (data, _) = shipped();
    let config = file(
        dir.path(),
        "ls.toml",
        &oscillator_id("").replace(
            "type = \"lyapunov\"\ngamma = 20.0",
            "type = \"least_squares\"\ngamma0 = 1e6\nlambda = 2.0\nalpha = 0.1",
        ),
    );
    let id = dir.path().join("id");
    identify(&data, &config, &id, &[]);
    let summary = read_json(&id.join("summary.json"));
    let model_path = id.join("model.json");
    let model = read_json(&model_path);
    let cov: Vec<Vec<f64>> = serde_json::from_value(model["covariance"].clone()).unwrap();
    assert_eq!((cov.len(), cov[1].len()), (4, 4));
    assert_eq!(
        model["standard_errors"],
        summary["confidence"]["standard_errors"]
    );
    assert_eq!(model["interval_level"], 0.95);
    assert!(model["covariance_note"].is_null());
    let (assert, s) = validate(&data, &model_path, Some(&config), &dir.path().join("val"));
    assert.success();
    assert!(fits(&s.unwrap()).iter().all(|&f| f >= 99.0));

    let mut m = model.clone();
    m["covariance"][1] = serde_json::json!([0.0, 1.0]);
    let bad = file(dir.path(), "bad_cov.json", &m.to_string());
    validate(&data, &bad, None, &dir.path().join("out"))
        .0
        .code(2)
        .stderr(predicates::str::contains(
            "bad_cov.json: `covariance[1]`: 2 entries, expected 4",
        ));
}

#[test]
fn the_options_and_the_model_file_are_checked_and_blamed_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let (data, config) = shipped();
    let id = dir.path().join("id");
    identify(&data, &config, &id, &[]);
    let model = id.join("model.json");
    let out = dir.path().join("out");
    let run = |extra: &[&str], model: &Path| {
        adaptid()
            .arg("validate")
            .arg(&data)
            .arg("--model")
            .arg(model)
            .args(extra)
            .arg("--out")
            .arg(&out)
            .assert()
    };
    // A column named twice by an option is the option's fault, not the model's.
    run(&["--time", "x0"], &model)
        .code(2)
        .stderr(predicates::str::contains(
            "`--time`: column `x0` is also the time column",
        ));
    run(&["--states", "x0,x0"], &model)
        .code(2)
        .stderr(predicates::str::contains(
            "`--states`: column `x0` is listed twice",
        ));
    // No lag, no residual test: refused rather than reported white.
    run(&["--lags", "0"], &model)
        .code(2)
        .stderr(predicates::str::contains("`--lags`: must be at least 1"));
    // A newer format than this adaptid reads, and θ̂ shorter than its names.
    let mut m = read_json(&model);
    m["version"] = serde_json::json!(2);
    let newer = file(dir.path(), "newer.json", &m.to_string());
    run(&[], &newer)
        .code(2)
        .stderr(predicates::str::contains("newer.json: `version`: 2"));
    let mut m = read_json(&model);
    m["theta_hat"] = serde_json::json!([0.0, 1.0]);
    let short = file(dir.path(), "short_theta.json", &m.to_string());
    run(&[], &short).code(2).stderr(predicates::str::contains(
        "short_theta.json: `theta_hat`: 2 entries, but `names` has 4",
    ));
    assert!(!out.join("summary.json").exists());
}

/// A model unstable on the record whose prediction stays finite (its
/// eigenvalue 4.1 grows it to ≈ 10²¹⁴ by t = 120 on the shipped log)
/// overflowed the fit and the residual sums: the
/// summary read `"white": true` with exit 0. It is a divergence: exit 1,
/// nothing written.
#[test]
fn a_finite_but_diverging_prediction_is_a_failed_run_not_a_white_residual() {
    let dir = tempfile::tempdir().unwrap();
    let (data, config) = shipped();
    let id = dir.path().join("id");
    identify(&data, &config, &id, &[]);
    let mut m = read_json(&id.join("model.json"));
    m["a"][0][0] = serde_json::json!(5.0);
    let unstable = file(dir.path(), "unstable.json", &m.to_string());
    let out = dir.path().join("out");
    let assert = adaptid()
        .arg("validate")
        .arg(&data)
        .arg("--model")
        .arg(&unstable)
        .arg("--out")
        .arg(&out)
        .arg("--json")
        .assert()
        .code(1)
        .stderr(predicates::str::contains(
            "unstable.json: the prediction of `x0` reached",
        ))
        .stderr(predicates::str::contains(
            "the model diverges on this record",
        ));
    let stdout = String::from_utf8(assert.get_output().stdout.clone()).unwrap();
    assert!(!stdout.contains("\"white\": true"), "{stdout}");
    assert!(!out.join("summary.json").exists());
}

/// `--lags` beyond `usize` − 2 wrapped the sample count the test needs and
/// then asked for L + 1 correlations: a capacity-overflow panic. Now a typed
/// error naming the option, as a merely too large L is.
#[test]
fn lags_beyond_the_record_are_refused_by_name_without_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let (data, config) = shipped();
    let id = dir.path().join("id");
    identify(&data, &config, &id, &[]);
    let out = dir.path().join("out");
    for lags in ["18446744073709551615", "18446744073709551614"] {
        let assert = adaptid()
            .arg("validate")
            .arg(&data)
            .arg("--model")
            .arg(id.join("model.json"))
            .args(["--lags", lags])
            .arg("--out")
            .arg(&out)
            .assert()
            .code(2)
            .stderr(predicates::str::contains(format!(
                "`--lags`: {lags} lags are too many for the 6001 samples of"
            )))
            .stderr(predicates::str::contains("L ≤ 5999"));
        let stderr = String::from_utf8(assert.get_output().stderr.clone()).unwrap();
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    assert!(!out.join("summary.json").exists());
}

/// A measured value so large that its squares overflow is the data's
/// problem, located by line and column.
#[test]
fn a_measured_value_too_large_for_the_statistics_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let (data, config) = shipped();
    let id = dir.path().join("id");
    identify(&data, &config, &id, &[]);
    let mut csv = String::from("t,x0,x1,u0\n");
    for k in 0..40 {
        let x1 = if k == 3 {
            "1e200".to_string()
        } else {
            "0.5".into()
        };
        csv += &format!("{},0.1,{x1},0\n", 0.02 * k as f64);
    }
    let huge = file(dir.path(), "huge.csv", &csv);
    adaptid()
        .arg("validate")
        .arg(&huge)
        .arg("--model")
        .arg(id.join("model.json"))
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .code(2)
        .stderr(predicates::str::contains(
            "huge.csv:5:3: column `x1`: 1.000e200 is beyond",
        ))
        .stderr(predicates::str::contains("rescale the data"));
}
