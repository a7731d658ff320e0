//! The command-line part of docs/tutorial.md, on the files it describes:
//! `examples/scenarios/dc_motor.toml` simulated with `--write-data`, then the log
//! identified with `examples/identify/dc_motor.toml`.

mod common;

use common::*;

#[test]
fn the_tutorial_dc_motor_is_identified_from_its_own_log() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("dc_motor.csv");
    adaptid()
        .arg("simulate")
        .arg(root().join("examples/scenarios/dc_motor.toml"))
        .arg("--out")
        .arg(dir.path().join("sim"))
        .arg("--write-data")
        .arg(&data)
        .assert()
        .success();
    let output = adaptid()
        .arg("identify")
        .arg(&data)
        .arg("--config")
        .arg(root().join("examples/identify/dc_motor.toml"))
        .arg("--out")
        .arg(dir.path().join("id"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(s["completed"], true);
    assert_eq!(s["rows_read"], 60001);
    // The motor of the scenario file; the tutorial reports a final error of
    // 2.25e-8 after 60 s. 1e-6 leaves room for rounding in the CSV round trip
    // while still failing if the fit stalls (the initial error is 10).
    let truth = [[-2.0, -0.2], [10.0, -10.0]];
    for (i, row) in truth.iter().enumerate() {
        for (j, want) in row.iter().enumerate() {
            let got = s["a_hat_final"][i][j].as_f64().unwrap();
            assert!(
                (got - want).abs() < 1e-6,
                "A[{i}][{j}] = {got}, want {want}"
            );
        }
    }
    let b = s["b_hat_final"][0][0].as_f64().unwrap();
    assert!((b - 2.0).abs() < 1e-6, "B[0][0] = {b}");
}
