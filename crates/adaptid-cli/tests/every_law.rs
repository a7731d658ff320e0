//! Every law × modification pair from the files: a noisy `simulate` with
//! `--write-data`, then `identify` on that data. Both advance the same
//! identifier over the same samples, so their estimates must agree to the
//! last bits; and each law must have learnt the oscillator's A.

mod common;

use common::*;

/// The base laws, as `[law]` tables (without a modification).
const LAWS: [(&str, &str); 6] = [
    ("lyapunov", "type = \"lyapunov\"\ngamma = 20.0\n"),
    (
        "normalised_lyapunov",
        "type = \"normalised_lyapunov\"\ngamma = 20.0\nalpha = 0.01\n",
    ),
    (
        "normalised_gradient",
        "type = \"normalised_gradient\"\ngamma = 20.0\nlambda = 2.0\nalpha = 0.1\n",
    ),
    (
        "least_squares",
        "type = \"least_squares\"\ngamma0 = 100.0\nlambda = 2.0\nalpha = 0.1\n",
    ),
    (
        "least_squares",
        "type = \"least_squares\"\ngamma0 = 100.0\nlambda = 2.0\nalpha = 0.1\nforgetting = { beta = 0.2, bound = 1000.0 }\n",
    ),
    (
        "least_squares",
        "type = \"least_squares\"\ngamma0 = 100.0\nlambda = 2.0\nalpha = 0.1\nresetting = 0.5\n",
    ),
];

/// The modifications, as inline tables for θ = vec A (4 entries); `None` for none.
const MODIFICATIONS: [(&str, Option<&str>); 7] = [
    ("none", None),
    ("fixed_sigma", Some("{ type = \"fixed_sigma\", sigma = 1e-3 }")),
    (
        "switching_sigma",
        Some("{ type = \"switching_sigma\", sigma0 = 0.1, m0 = 10.0, q0 = 1.0 }"),
    ),
    ("e_modification", Some("{ type = \"e_modification\", nu = 1e-3 }")),
    ("dead_zone", Some("{ type = \"dead_zone\", width = 1e-5 }")),
    (
        "box_projection",
        Some("{ type = \"box_projection\", lo = [-10.0, -10.0, -10.0, -10.0], hi = [10.0, 10.0, 10.0, 10.0] }"),
    ),
    ("ball_projection", Some("{ type = \"ball_projection\", radius = 20.0 }")),
];

/// The oscillator ẍ = −4x − 0.4ẋ + u, A unknown (θ = vec A = (0, 1, −4, −0.4)).
const A: [f64; 4] = [0.0, 1.0, -4.0, -0.4];

fn scenario(law: &str) -> String {
    format!(
        r#"
[plant]
type = "linear"
a = [[0.0, 1.0], [-4.0, -0.4]]
b = [[0.0], [1.0]]

[identifier]
a_m = -2.0

[law]
{law}

[[excitation]]
type = "sum_of_sinusoids"
terms = [{{ amplitude = 2.0, frequency = 1.0 }}, {{ amplitude = 2.0, frequency = 3.0 }}]

[noise]
std = 1e-4
seed = 3

[simulation]
dt = 0.01
t_end = 60.0
record_every = 0.5
"#
    )
}

fn setup(law: &str) -> String {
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
"#
    )
}

#[test]
fn every_law_and_modification_runs_from_the_files_and_identify_matches_simulate() {
    let dir = tempfile::tempdir().unwrap();
    let mut report = Vec::new();
    for (k, (law_name, base)) in LAWS.iter().enumerate() {
        for (j, (mod_name, modification)) in MODIFICATIONS.iter().enumerate() {
            let law = match modification {
                Some(m) => format!("{base}modification = {m}\n"),
                None => base.to_string(),
            };
            let case = dir.path().join(format!("{k}-{j}"));
            std::fs::create_dir_all(&case).unwrap();
            let sc = file(&case, "scenario.toml", &scenario(&law));
            let id = file(&case, "id.toml", &setup(&law));
            let data = case.join("data.csv");
            adaptid()
                .arg("simulate")
                .arg(&sc)
                .arg("--out")
                .arg(case.join("sim"))
                .arg("--write-data")
                .arg(&data)
                .assert()
                .success();
            adaptid()
                .arg("identify")
                .arg(&data)
                .arg("--config")
                .arg(&id)
                .arg("--out")
                .arg(case.join("id"))
                .assert()
                .success();
            let sim = read_json(&case.join("sim/summary.json"));
            let idf = read_json(&case.join("id/summary.json"));
            for s in [&sim, &idf] {
                assert_eq!(s["law"], *law_name, "{k}-{j}");
                match modification {
                    Some(_) => assert_eq!(s["modification"], *mod_name, "{k}-{j}"),
                    None => assert!(s["modification"].is_null(), "{k}-{j}"),
                }
            }
            // simulate's sampled run and identify do the same arithmetic on the
            // same numbers (the CSV holds each f64 as its shortest round-trip
            // decimal): 1e-12 allows only for a last-bit difference.
            let theta = |s: &serde_json::Value| -> Vec<f64> {
                s["theta_hat_final"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            };
            let (ts, ti) = (theta(&sim), theta(&idf));
            let same = ts
                .iter()
                .zip(&ti)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                same <= 1e-12,
                "{law}: simulate and identify differ by {same:e}"
            );
            let error = ts
                .iter()
                .zip(A)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            report.push(format!(
                "{k}-{j} {law_name} + {mod_name}: max|θ̂ − θ| = {error:.2e}"
            ));
            // Every pair has learnt A from θ̂(0) = 0 (an error of 4): the slowest,
            // the normalised gradient, is at about 0.1 by T = 60; the leakage
            // modifications add a bias of order σ|θ|/(excitation) ≈ 1e-3.
            assert!(error < 0.5, "{law}: max|θ̂ − θ| = {error:e}");
        }
    }
    println!("{}", report.join("\n"));
}
