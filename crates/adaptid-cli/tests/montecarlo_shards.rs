//! `adaptid montecarlo --shard I/K` and `adaptid merge`: a batch split in
//! shards, run separately and merged (in any order), writes runs.csv,
//! summary.json and the histograms byte for byte as the single-machine run;
//! shards that are missing, given twice, or of another seed or scenario are
//! refused with exit code 2 and a message naming their folders.

mod common;

use std::path::{Path, PathBuf};

use common::*;

/// A short horizon and a wide band: some runs settle and some do not, so the
/// settle-time histogram has finite values and the summary infinite ones.
const SCENARIO: &str = "t_end = 5.0\nsettle_band = 0.5\n";
/// Not divisible by 2 or 7: the shards differ in size.
const RUNS: &str = "37";
const SEED: &str = "11";

const FILES: [&str; 5] = [
    "runs.csv",
    "summary.json",
    "settle_time.svg",
    "omega_error.svg",
    "a_error.svg",
];

/// `montecarlo` of `scenario` with `--seed seed` and `extra` options into `out`.
fn montecarlo(scenario: &Path, seed: &str, extra: &[&str], out: &Path) {
    adaptid()
        .arg("montecarlo")
        .arg(scenario)
        .args(["--runs", RUNS, "--seed", seed, "--out"])
        .arg(out)
        .args(extra)
        .assert()
        .success();
}

/// Shards 0..count of the batch into `dir/k{count}-{i}`.
fn shards(dir: &Path, scenario: &Path, seed: &str, count: usize) -> Vec<PathBuf> {
    (0..count)
        .map(|i| {
            let out = dir.join(format!("k{count}-{i}"));
            montecarlo(scenario, seed, &["--shard", &format!("{i}/{count}")], &out);
            out
        })
        .collect()
}

fn merge(shards: &[PathBuf], out: &Path) -> assert_cmd::assert::Assert {
    adaptid()
        .arg("merge")
        .args(shards)
        .arg("--out")
        .arg(out)
        .assert()
}

fn same_files(a: &Path, b: &Path) {
    for name in FILES {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap_or_else(|e| panic!("{}: {e}", a.display())),
            std::fs::read(b.join(name)).unwrap_or_else(|e| panic!("{}: {e}", b.display())),
        );
        assert!(
            x == y,
            "{name} of {} differs from {}",
            b.display(),
            a.display()
        );
    }
}

/// The message of a refused merge, checked for exit code 2 and for each of `names`.
fn refused(shards: &[PathBuf], out: &Path, names: &[&PathBuf]) {
    let assert = merge(shards, out).code(2);
    let stderr = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
    for name in names {
        assert!(
            stderr.contains(&name.display().to_string()),
            "{stderr} should name {}",
            name.display()
        );
    }
    assert!(!out.join("summary.json").exists(), "nothing is written");
}

#[test]
fn merged_shards_write_the_files_of_the_single_run_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SCENARIO);
    let single = dir.path().join("single");
    montecarlo(&scenario, SEED, &[], &single);
    let summary = read_json(&single.join("summary.json"));
    let unsettled = summary["unsettled"].as_u64().unwrap();
    assert!(
        unsettled > 0 && unsettled < 37,
        "a mix of settled and unsettled runs: {unsettled}"
    );

    for count in [1, 2, 7] {
        let parts = shards(dir.path(), &scenario, SEED, count);
        // Each shard holds the rows of its range ⌊I·N/K⌋ .. ⌊(I+1)·N/K⌋.
        for (i, part) in parts.iter().enumerate() {
            let shard = read_json(&part.join("shard.json"));
            let (start, end) = (i * 37 / count, (i + 1) * 37 / count);
            assert_eq!(shard["range"]["start"], start as u64);
            assert_eq!(shard["range"]["end"], end as u64);
            assert_eq!(shard["scenario"], summary["scenario"]);
            let rows = std::fs::read_to_string(part.join("runs.csv"))
                .unwrap()
                .lines()
                .count();
            assert_eq!(rows, 1 + end - start);
            assert!(!part.join("summary.json").exists());
        }
        let merged = dir.path().join(format!("merged-{count}"));
        merge(&parts, &merged).success();
        same_files(&single, &merged);
        let reversed: Vec<PathBuf> = parts.iter().rev().cloned().collect();
        let merged = dir.path().join(format!("merged-{count}-reversed"));
        merge(&reversed, &merged).success();
        same_files(&single, &merged);
    }
}

#[test]
fn montecarlo_merge_is_the_merge_command() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SCENARIO);
    let single = dir.path().join("single");
    montecarlo(&scenario, SEED, &[], &single);
    let parts = shards(dir.path(), &scenario, SEED, 2);
    let merged = dir.path().join("merged");
    adaptid()
        .args(["montecarlo", "merge"])
        .args(&parts)
        .arg("--out")
        .arg(&merged)
        .assert()
        .success();
    same_files(&single, &merged);
}

#[test]
fn missing_duplicated_and_foreign_shards_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SCENARIO);
    let parts = shards(dir.path(), &scenario, SEED, 7);

    // Shard 3 missing: the message names its neighbours.
    let missing: Vec<PathBuf> = parts
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != 3)
        .map(|(_, p)| p.clone())
        .collect();
    refused(
        &missing,
        &dir.path().join("out-missing"),
        &[&parts[2], &parts[4]],
    );
    // The last shard missing.
    refused(&parts[..6], &dir.path().join("out-last"), &[&parts[5]]);

    // Shard 3 given twice, once through a copy.
    let copy = dir.path().join("copy-of-3");
    std::fs::create_dir(&copy).unwrap();
    for name in ["shard.json", "runs.csv", "runs.bin"] {
        std::fs::copy(parts[3].join(name), copy.join(name)).unwrap();
    }
    let mut twice = parts.clone();
    twice.push(copy.clone());
    refused(&twice, &dir.path().join("out-twice"), &[&parts[3], &copy]);

    // A shard of another seed.
    let other_seed = dir.path().join("seed-12");
    montecarlo(&scenario, "12", &["--shard", "3/7"], &other_seed);
    let mut foreign = parts.clone();
    foreign[3] = other_seed.clone();
    refused(
        &foreign,
        &dir.path().join("out-seed"),
        &[&parts[0], &other_seed],
    );

    // A shard of another scenario.
    let other = file(dir.path(), "other.toml", "t_end = 5.0\nsettle_band = 0.4\n");
    let other_scenario = dir.path().join("other-scenario");
    montecarlo(&other, SEED, &["--shard", "3/7"], &other_scenario);
    foreign[3] = other_scenario.clone();
    refused(
        &foreign,
        &dir.path().join("out-scenario"),
        &[&parts[0], &other_scenario],
    );

    // A row not as `montecarlo` writes it (the same wxy with a trailing zero).
    let edited = dir.path().join("edited-3");
    std::fs::create_dir(&edited).unwrap();
    std::fs::copy(parts[3].join("shard.json"), edited.join("shard.json")).unwrap();
    std::fs::copy(parts[3].join("runs.bin"), edited.join("runs.bin")).unwrap();
    let text = std::fs::read_to_string(parts[3].join("runs.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<String> = lines[1].split(',').map(String::from).collect();
    assert!(fields[1].contains('.'), "{}", fields[1]);
    fields[1].push('0');
    lines[1] = fields.join(",");
    std::fs::write(edited.join("runs.csv"), lines.join("\n") + "\n").unwrap();
    let mut with_edited = parts.clone();
    with_edited[3] = edited.clone();
    refused(
        &with_edited,
        &dir.path().join("out-edited"),
        &[&edited.join("runs.csv")],
    );

    // A folder that is no shard.
    refused(
        &[dir.path().join("nowhere")],
        &dir.path().join("out-none"),
        &[&dir.path().join("nowhere")],
    );
}

#[test]
fn a_bad_shard_option_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SCENARIO);
    for bad in ["3/3", "1", "a/2", "0/0"] {
        adaptid()
            .arg("montecarlo")
            .arg(&scenario)
            .args(["--runs", "4", "--seed", "1", "--shard", bad, "--check"])
            .assert()
            .code(2);
    }
}

#[test]
fn failed_runs_merge_as_they_fail_on_one_machine() {
    // dt = 30 is beyond the step guard's limit: every run fails, exit code 1,
    // runs.csv keeps the errors and summary.json counts them.
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "bad.toml", "dt = 30.0\n");
    let args = |out: &Path, shard: Option<&str>| {
        let mut cmd = adaptid();
        cmd.arg("montecarlo")
            .arg(&scenario)
            .args(["--runs", "5", "--seed", "1", "--out"])
            .arg(out);
        if let Some(s) = shard {
            cmd.args(["--shard", s]);
        }
        cmd.assert().code(1);
    };
    let single = dir.path().join("single");
    args(&single, None);
    let parts: Vec<PathBuf> = ["1/2", "0/2"]
        .iter()
        .map(|s| {
            let out = dir.path().join(s.replace('/', "-"));
            args(&out, Some(s));
            out
        })
        .collect();
    let merged = dir.path().join("merged");
    merge(&parts, &merged).code(1);
    for name in ["runs.csv", "summary.json"] {
        assert_eq!(
            std::fs::read(single.join(name)).unwrap(),
            std::fs::read(merged.join(name)).unwrap(),
            "{name}"
        );
    }
    assert_eq!(read_json(&merged.join("summary.json"))["failed"], 5);
}

/// An SI study: spreads on a mass, stiffnesses, a damping and Ω_z, with a
/// short horizon and a wide band so that some runs settle and some do not.
const PHYSICAL: &str = "t_end = 5.0\nsettle_band = 0.5\n\n[physical]\nk_xy = 12.0\n\n[spread]\nmass = { relative = 0.01, distribution = \"normal\" }\nk_xx = { relative = 0.02 }\nk_xy = { relative = 0.3 }\nd_xy = { absolute = 1e-7, distribution = \"normal\" }\nomega_z = { relative = 0.05 }\n";

#[test]
fn an_si_study_merges_byte_for_byte_with_its_quantiles_and_sensitivity() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "si.toml", PHYSICAL);
    let single = dir.path().join("single");
    montecarlo(&scenario, SEED, &[], &single);
    let summary = read_json(&single.join("summary.json"));
    // The drawn values are columns of runs.csv, and quantiles of the summary.
    let text = std::fs::read_to_string(single.join("runs.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let drawn = [
        "physical.mass",
        "physical.k_xx",
        "physical.k_xy",
        "physical.d_xy",
        "physical.omega_z",
    ];
    assert_eq!(header[header.len() - 5..], drawn);
    let q = &summary["quantiles"];
    for name in ["mass", "k_xx", "k_xy", "d_xy", "omega_z"] {
        let v: Vec<f64> = q["drawn"][name]
            .as_array()
            .unwrap_or_else(|| panic!("{name}: {q}"))
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(v.len(), 5);
        assert!(v.windows(2).all(|w| w[0] <= w[1]), "{name}: {v:?}");
    }
    // k_xy = 12 N/m ± 30 %: its drawn quantiles lie in the band.
    let k = q["drawn"]["k_xy"].as_array().unwrap();
    assert!(k[0].as_f64().unwrap() >= 8.4 && k[4].as_f64().unwrap() <= 15.6);
    assert_eq!(q["a_hat"].as_object().unwrap().len(), 16);
    assert_eq!(q["levels"][2], 0.5);
    // The sensitivity table: both outcomes on each of the five spreads, by |ρ|.
    let table = summary["sensitivity"].as_array().unwrap();
    assert_eq!(table.len(), 10);
    for outcome in ["settle_time", "omega_error"] {
        let rho: Vec<f64> = table
            .iter()
            .filter(|r| r["outcome"] == outcome)
            .map(|r| r["spearman"].as_f64().map_or(-1.0, f64::abs))
            .collect();
        assert_eq!(rho.len(), 5);
        assert!(rho.windows(2).all(|w| w[0] >= w[1]), "{outcome}: {rho:?}");
    }

    for count in [1, 2, 7] {
        let parts = shards(dir.path(), &scenario, SEED, count);
        let merged = dir.path().join(format!("si-merged-{count}"));
        merge(&parts, &merged).success();
        same_files(&single, &merged);
        let reversed: Vec<PathBuf> = parts.iter().rev().cloned().collect();
        let merged = dir.path().join(format!("si-merged-{count}-reversed"));
        merge(&reversed, &merged).success();
        same_files(&single, &merged);
    }
}

#[test]
fn a_changed_runs_bin_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SCENARIO);
    let parts = shards(dir.path(), &scenario, SEED, 2);
    let path = parts[1].join("runs.bin");
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[20] ^= 1;
    std::fs::write(&path, bytes).unwrap();
    refused(&parts, &dir.path().join("out"), &[&path]);
}

/// A shard of format 2 (its scenario had `sample_interval`, its settle times
/// were read from samples of Ω̂) is refused for its version, not for the
/// field this build no longer knows.
#[test]
fn a_shard_of_format_2_is_refused_for_its_version() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", SCENARIO);
    let parts = shards(dir.path(), &scenario, SEED, 2);
    let path = parts[0].join("shard.json");
    let mut json = read_json(&path);
    json["format_version"] = 2.into();
    json["scenario"]["sample_interval"] = 0.01.into();
    std::fs::write(&path, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    let assert = merge(&parts, &dir.path().join("out")).code(2);
    let stderr = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
    assert!(stderr.contains(&path.display().to_string()), "{stderr}");
    assert!(
        stderr.contains("`format_version`: 2 is not the version 3 this build reads"),
        "{stderr}"
    );
}

#[test]
fn more_shards_than_runs_merge_with_their_empty_shards() {
    // Two runs in five shards: shards 0, 2 and 4 hold no run. All five merge
    // to the single-machine files, where two empty ones were refused as
    // "the same shard".
    let dir = tempfile::tempdir().unwrap();
    let scenario = file(dir.path(), "mc.toml", "t_end = 2.0\nsettle_band = 0.5\n");
    let run = |extra: &[&str], out: &Path| {
        adaptid()
            .arg("montecarlo")
            .arg(&scenario)
            .args(["--runs", "2", "--seed", "7", "--out"])
            .arg(out)
            .args(extra)
            .assert()
            .success();
    };
    let single = dir.path().join("single");
    run(&[], &single);
    let parts: Vec<PathBuf> = (0..5)
        .map(|i| {
            let out = dir.path().join(format!("s{i}"));
            run(&["--shard", &format!("{i}/5")], &out);
            out
        })
        .collect();
    let merged = dir.path().join("merged");
    merge(&parts, &merged).success();
    let (a, b) = (
        std::fs::read(single.join("runs.csv")).unwrap(),
        std::fs::read(merged.join("runs.csv")).unwrap(),
    );
    assert!(a == b, "runs.csv differs from the single run's");
    // A shard given twice is still refused, empty or not.
    let twice = [
        parts[0].clone(),
        parts[0].clone(),
        parts[1].clone(),
        parts[2].clone(),
        parts[3].clone(),
        parts[4].clone(),
    ];
    merge(&twice, &dir.path().join("twice")).code(2);
}
