//! Every way a data file or a configuration can be wrong: a clear message with
//! the file, the line and the column, a non-zero exit, and the estimates up to
//! a bad row still written.

mod common;

use common::*;
use predicates::prelude::*;

/// Five good samples at t = 0, 0.01, …, 0.04, then `tail`.
fn data(tail: &str) -> String {
    let mut s = String::from("t,x0,x1,u0\n");
    for k in 0..5 {
        let t = 0.01 * k as f64;
        s += &format!("{t},{},{},{}\n", 0.1 * t, (2.0 * t).sin(), (3.0 * t).cos());
    }
    s + tail
}

/// Runs identify on `csv` with the oscillator setup and `data_extra` keys.
fn identify(dir: &std::path::Path, csv: &str, data_extra: &str) -> assert_cmd::assert::Assert {
    identify_bytes(dir, csv.as_bytes(), data_extra)
}

/// [`identify`] on a data file of any bytes (text or not).
fn identify_bytes(
    dir: &std::path::Path,
    csv: &[u8],
    data_extra: &str,
) -> assert_cmd::assert::Assert {
    let d = dir.join("data.csv");
    std::fs::write(&d, csv).unwrap();
    let c = file(dir, "id.toml", &oscillator_id(data_extra));
    adaptid()
        .arg("identify")
        .arg(&d)
        .arg("--config")
        .arg(&c)
        .arg("--out")
        .arg(dir.join("out"))
        .assert()
}

/// The data rows of estimates.csv.
fn estimate_rows(dir: &std::path::Path) -> Vec<Vec<f64>> {
    read_csv(&dir.join("out/estimates.csv")).1
}

#[test]
fn a_malformed_row_stops_with_its_line_and_keeps_the_estimates_before_it() {
    let dir = tempfile::tempdir().unwrap();
    // Line 1 is the header, lines 2–6 the good samples, line 7 the bad row.
    identify(dir.path(), &data("0.05,0.1,0.2\n0.06,0,0,0\n"), "")
        .code(1)
        .stderr(predicate::str::contains(
            "data.csv:7:4: malformed row: 3 fields, the header has 4",
        ));
    let rows = estimate_rows(dir.path());
    assert_eq!(rows.len(), 5, "the five good samples");
    assert_eq!(rows.last().unwrap()[0], 0.04);
    let s = read_json(&dir.path().join("out/summary.json"));
    assert_eq!(s["completed"], false);
    assert_eq!(s["stopped"]["line"], 7);
    assert_eq!(s["samples_used"], 5);
}

#[test]
fn a_value_that_is_not_a_number_is_located() {
    let dir = tempfile::tempdir().unwrap();
    identify(dir.path(), &data("0.05,0.1,abc,0\n"), "")
        .code(1)
        .stderr(predicate::str::contains(
            "data.csv:7:3: column `x1`: `abc` is not a number",
        ));
    assert_eq!(estimate_rows(dir.path()).len(), 5);
}

#[test]
fn a_non_finite_value_is_located() {
    let dir = tempfile::tempdir().unwrap();
    identify(dir.path(), &data("0.05,0.1,0.2,inf\n"), "")
        .code(1)
        .stderr(predicate::str::contains(
            "data.csv:7:4: column `u0`: value `inf` is not finite",
        ));
    assert_eq!(estimate_rows(dir.path()).len(), 5);
}

#[test]
fn time_that_does_not_increase_is_located() {
    let dir = tempfile::tempdir().unwrap();
    identify(dir.path(), &data("0.04,0.1,0.2,0.3\n"), "")
        .code(1)
        .stderr(predicate::str::contains(
            "data.csv:7:1: column `t`: time 0.04 does not increase",
        ));
    assert_eq!(estimate_rows(dir.path()).len(), 5);
}

#[test]
fn a_missing_column_is_named_with_the_header() {
    let dir = tempfile::tempdir().unwrap();
    let csv = data("").replace("t,x0,x1,u0", "t,x0,x2,u0");
    identify(dir.path(), &csv, "")
        .code(2)
        .stderr(predicate::str::contains(
            "data.csv:1: missing column `x1` (the header has: t, x0, x2, u0)",
        ));
    assert!(
        !dir.path().join("out/estimates.csv").exists(),
        "nothing was run"
    );
}

#[test]
fn a_gap_stops_the_run_by_default_when_max_gap_is_set() {
    let dir = tempfile::tempdir().unwrap();
    identify(dir.path(), &data("0.5,0.1,0.2,0.3\n"), "max_gap = 0.05")
        .code(1)
        .stderr(predicate::str::contains("data.csv:7:1: gap of"));
    assert_eq!(estimate_rows(dir.path()).len(), 5);
}

#[test]
fn an_unknown_key_in_the_identification_file_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let d = file(dir.path(), "data.csv", &data(""));
    let text = oscillator_id("").replace(
        "[law]\ntype = \"lyapunov\"\ngamma = 20.0",
        "[law]\ntype = \"lyapunov\"\ngama = 20.0",
    );
    let c = file(dir.path(), "id.toml", &text);
    // Inside a tagged table (one with `type = …`) the position is the table's header.
    let line = text.lines().position(|l| l == "[law]").unwrap() + 1;
    adaptid()
        .arg("identify")
        .arg(&d)
        .arg("--config")
        .arg(&c)
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains(format!(
            "id.toml:{line}:1: unknown field `gama`"
        )));
}

#[test]
fn an_unknown_key_in_a_scenario_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let text = oscillator(0.01, 1.0, "").replace("dt = 0.01\n", "dt = 0.01\nhorizon = 3\n");
    let sc = file(dir.path(), "scenario.toml", &text);
    let line = text.lines().position(|l| l.starts_with("horizon")).unwrap() + 1;
    adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains(format!(
            "scenario.toml:{line}:1: unknown field `horizon`, expected one of"
        )));
}

#[test]
fn a_value_of_the_wrong_type_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let text = oscillator(0.01, 1.0, "").replace("dt = 0.01\n", "dt = \"small\"\n");
    let sc = file(dir.path(), "scenario.toml", &text);
    let line = text.lines().position(|l| l.starts_with("dt =")).unwrap() + 1;
    adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains(format!(
            "scenario.toml:{line}:6: invalid type: string \"small\", expected f64"
        )));
}

#[test]
fn skip_and_hold_are_applied_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    // line 7 not a number (held), line 8 time repeats (cannot be held: skipped),
    // line 9 malformed (skipped), line 10 good.
    let tail = "0.05,0.1,abc,0\n0.05,0,0,0\n0.06,1\n0.07,0.1,0.2,0.3\n";
    identify(dir.path(), &data(tail), "bad_sample = \"hold\"")
        .success()
        .stderr(predicate::str::contains(
            "data.csv:7:3: column `x1`: `abc` is not a number (holding the last value)",
        ));
    let s = read_json(&dir.path().join("out/summary.json"));
    assert_eq!(s["policies"]["bad_sample"], "hold");
    assert_eq!(s["held"]["count"], 1);
    assert_eq!(s["held"]["first"][0]["line"], 7);
    assert_eq!(s["skipped"]["count"], 2);
    assert_eq!(s["skipped"]["first"][1]["line"], 9);
    assert_eq!(s["completed"], true);
    assert_eq!(s["samples_used"], 7);
    let rows = estimate_rows(dir.path());
    assert_eq!(
        rows.iter().map(|r| r[0]).collect::<Vec<_>>(),
        [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.07]
    );
    let dir2 = tempfile::tempdir().unwrap();
    identify(dir2.path(), &data(tail), "bad_sample = \"skip\"").success();
    let s = read_json(&dir2.path().join("out/summary.json"));
    // Skipping line 7 makes line 8's t = 0.05 the next increasing time: only lines 7 and 9 go.
    assert_eq!(
        (s["skipped"]["count"].as_u64(), s["held"]["count"].as_u64()),
        (Some(2), Some(0))
    );
    assert_eq!(s["samples_used"], 7);
}

#[test]
fn gaps_can_be_skipped_or_held() {
    let tail = "0.5,0.1,0.2,0.3\n0.51,0.1,0.2,0.3\n";
    let skip = tempfile::tempdir().unwrap();
    identify(skip.path(), &data(tail), "max_gap = 0.05\ngap = \"skip\"").success();
    let hold = tempfile::tempdir().unwrap();
    identify(hold.path(), &data(tail), "max_gap = 0.05\ngap = \"hold\"").success();
    let (s, h) = (
        read_json(&skip.path().join("out/summary.json")),
        read_json(&hold.path().join("out/summary.json")),
    );
    assert_eq!(
        (s["gaps"]["count"].as_u64(), h["gaps"]["count"].as_u64()),
        (Some(1), Some(1))
    );
    assert_eq!(s["policies"]["gap"], "skip");
    // Holding integrates across the gap, skipping does not: the estimates differ.
    assert_ne!(s["theta_hat_final"], h["theta_hat_final"]);
}

#[test]
fn unsupported_sizes_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let states: Vec<String> = (0..65).map(|i| format!("\"x{i}\"")).collect();
    let text = oscillator_id("").replace(
        "states = [\"x0\", \"x1\"]",
        &format!("states = [{}]", states.join(", ")),
    );
    let c = file(dir.path(), "id.toml", &text);
    let d = file(dir.path(), "data.csv", &data(""));
    adaptid()
        .arg("identify")
        .arg(&d)
        .arg("--config")
        .arg(&c)
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "65 states and 1 inputs: supported sizes are 1 to 64 states and 1 to 32 inputs",
        ));
}

#[test]
fn settings_the_identifier_rejects_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let text = oscillator(0.01, 1.0, "").replace("a_m = -2.0", "a_m = 2.0");
    let sc = file(dir.path(), "scenario.toml", &text);
    adaptid()
        .arg("simulate")
        .arg(&sc)
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("A_m is not Hurwitz"));
    let text = oscillator(0.01, 1.0, "").replace("a_m = -2.0", "a_m = [[-2.0, 0.0]]");
    let sc = file(dir.path(), "scenario.toml", &text);
    adaptid()
        .arg("simulate")
        .arg(&sc)
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "`identifier.a_m`: expected 2×2 (n = 2), got 1 rows",
        ));
}

#[test]
fn a_missing_file_is_named() {
    adaptid()
        .args([
            "identify",
            "no-such-data.csv",
            "--config",
            "no-such-config.toml",
        ])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no-such-config.toml: cannot read"));
}

#[test]
fn bytes_that_are_not_text_in_a_column_not_used_are_not_read() {
    // A log with a free-text column the configuration does not name: a
    // byte in it that is not UTF-8 costs nothing.
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = b"t,x0,x1,u0,note\n".to_vec();
    for k in 0..6 {
        let t = 0.01 * k as f64;
        bytes.extend_from_slice(
            format!("{t},{},{},{},", 0.1 * t, (2.0 * t).sin(), (3.0 * t).cos()).as_bytes(),
        );
        bytes.extend_from_slice(if k == 3 { b"caf\xe9\n" } else { b"ok\n" });
    }
    identify_bytes(dir.path(), &bytes, "").code(0);
    assert_eq!(estimate_rows(dir.path()).len(), 6, "every row used");
}

#[test]
fn a_number_in_unicode_white_space_is_read() {
    // A no-break space around a value, as a spreadsheet may write it: the
    // fast parse refuses it, the trimmed one reads it, as before.
    let dir = tempfile::tempdir().unwrap();
    let csv = data("").replacen("\n0.01,", "\n\u{a0}0.01\u{a0},", 1);
    assert!(csv.contains('\u{a0}'));
    identify_bytes(dir.path(), csv.as_bytes(), "").code(0);
    assert_eq!(estimate_rows(dir.path()).len(), 5);
}

#[test]
fn bytes_that_are_not_text_are_a_bad_value_of_their_column() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = data("").into_bytes();
    bytes.extend_from_slice(b"0.05,0.1,\xff\xfe,0\n");
    identify_bytes(dir.path(), &bytes, "")
        .code(1)
        .stderr(predicate::str::contains(
            "data.csv:7:3: column `x1`: `\\xff\\xfe` is not valid UTF-8 text",
        ));
    assert_eq!(estimate_rows(dir.path()).len(), 5);
}
