//! Faults in recorded data, injected into a clean record of the oscillator:
//! non-finite and unparsable samples, bursts of missing samples, samples
//! clipped at a rail, time going backwards and huge gaps, under every policy.
//!
//! Each fault is handled by its policy, counted in summary.json and in the
//! text report, and never panics; and what the identifier computed is exactly
//! what a clean run computes on the data the policy says it used: the rows
//! before the fault (`stop`), the rows without the bad ones (`skip`), the rows
//! with the bad values replaced by the last good ones (`hold`).
//!
//! Each test prints (with `--nocapture`) the runs it tried, how many were
//! handled as documented, how many panicked, and how many samples of good
//! results survived the faults, and asserts them.

mod common;

use std::path::Path;
use std::time::Duration;

use common::*;

/// One row of a data file: t, x0, x1, u0 as text, so that a fault can be any text.
type Rows = Vec<[String; 4]>;

/// The first 301 samples (6 s at 50 Hz) of examples/data/oscillator.csv.
fn clean() -> Rows {
    clean_rows(301)
}

/// The first `n` samples of examples/data/oscillator.csv.
fn clean_rows(n: usize) -> Rows {
    let text = std::fs::read_to_string(root().join("examples/data/oscillator.csv")).unwrap();
    text.lines()
        .skip(1)
        .take(n)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            [f[0], f[1], f[2], f[3]].map(str::to_string)
        })
        .collect()
}

fn render(rows: &Rows) -> String {
    let mut s = String::from("t,x0,x1,u0\n");
    for r in rows {
        s += &r.join(",");
        s.push('\n');
    }
    s
}

/// What one run of `identify` gave.
struct Outcome {
    code: i32,
    summary: serde_json::Value,
    report: String,
    stderr: String,
}

impl Outcome {
    fn panicked(&self) -> bool {
        self.code == 101 || self.stderr.contains("panicked")
    }
    fn count(&self, kind: &str) -> u64 {
        self.summary[kind]["count"].as_u64().unwrap()
    }
    fn theta(&self) -> Vec<f64> {
        self.summary["theta_hat_final"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    }
    fn used(&self) -> u64 {
        self.summary["samples_used"].as_u64().unwrap()
    }
}

/// Runs `identify` on `rows` with the oscillator setup and `data_extra` keys.
fn identify(dir: &Path, rows: &Rows, data_extra: &str) -> Outcome {
    identify_with(dir, rows, &oscillator_id(data_extra))
}

/// Runs `identify` on `rows` with the setup `config`.
fn identify_with(dir: &Path, rows: &Rows, config: &str) -> Outcome {
    let d = file(dir, "data.csv", &render(rows));
    let c = file(dir, "id.toml", config);
    let out = dir.join("out");
    let output = adaptid()
        .arg("identify")
        .arg(&d)
        .arg("--config")
        .arg(&c)
        .arg("--out")
        .arg(&out)
        // A hang is a failure too.
        .timeout(Duration::from_secs(60))
        .output()
        .unwrap();
    let code = output.status.code().unwrap_or(-1);
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(
        code == 0 || code == 1 || code == 101,
        "exit {code}: {stderr}"
    );
    let summary = if code == 101 {
        serde_json::Value::Null
    } else {
        read_json(&out.join("summary.json"))
    };
    Outcome {
        code,
        summary,
        report: String::from_utf8_lossy(&output.stdout).into_owned(),
        stderr,
    }
}

/// θ̂ at the end of a clean run over `rows`.
fn reference(dir: &Path, rows: &Rows) -> Vec<f64> {
    let o = identify(dir, rows, "");
    assert_eq!(o.code, 0, "{}", o.stderr);
    o.theta()
}

/// A small deterministic generator for fault positions (no dependency needed:
/// the positions only have to be spread and the same on every run).
struct Lcg(u64);

impl Lcg {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 33) as usize) % n
    }
}

/// Counts of one test.
#[derive(Default)]
struct Tally {
    tried: usize,
    handled: usize,
    panicked: usize,
    /// Samples used by the identifier in the faulty runs.
    kept: u64,
}

impl Tally {
    fn finish(&self, name: &str) {
        println!(
            "robustness data/{name}: runs tried {}, handled by the policy {}, panicked {}, good samples used {}",
            self.tried, self.handled, self.panicked, self.kept
        );
        assert_eq!(self.panicked, 0, "{name}: panics");
        assert_eq!(self.handled, self.tried, "{name}: every run handled");
    }
}

/// The data a policy says the identifier used: the rows before the first bad
/// one (`stop`), the rows without the bad ones (`skip`), the bad values
/// replaced by the previous row's (`hold`; a repaired row is the previous good
/// one for the next).
fn as_used(rows: &Rows, bad: &[(usize, usize)], policy: &str) -> Rows {
    let bad_rows: std::collections::BTreeSet<usize> = bad.iter().map(|b| b.0).collect();
    match policy {
        "stop" => rows[..*bad_rows.first().unwrap()].to_vec(),
        "skip" => (0..rows.len())
            .filter(|i| !bad_rows.contains(i))
            .map(|i| rows[i].clone())
            .collect(),
        "hold" => {
            let mut out = rows.clone();
            for &(i, col) in bad {
                out[i][col] = out[i - 1][col].clone();
            }
            out
        }
        _ => unreachable!(),
    }
}

/// Checks a faulty run against the clean run on the data its policy used, and
/// the counts in summary.json and the text report.
fn check_policy(
    dir: &Path,
    o: &Outcome,
    rows: &Rows,
    bad: &[(usize, usize)],
    policy: &str,
    kind: &str,
) -> Result<(), String> {
    let bad_rows: std::collections::BTreeSet<usize> = bad.iter().map(|b| b.0).collect();
    let expected = reference(dir, &as_used(rows, bad, policy));
    // The same samples through the same arithmetic: equal to the last bit.
    if o.theta() != expected {
        return Err(format!("{policy}: θ̂ {:?} != {expected:?}", o.theta()));
    }
    let first_line = *bad_rows.first().unwrap() as u64 + 2; // 1-based, after the header
    let ok = match policy {
        "stop" => {
            o.code == 1
                && o.summary["stopped"]["line"] == first_line
                && o.summary["completed"] == false
                && o.used() == first_line - 2
                && o.report.contains("STOPPED early")
        }
        _ => {
            o.code == 0
                && o.summary["completed"] == true
                && o.count(kind) == bad_rows.len() as u64
                && o.used()
                    == (rows.len() - if policy == "skip" { bad_rows.len() } else { 0 }) as u64
                && o.report.contains(&format!("{} {}", bad_rows.len(), kind))
        }
    };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{policy}: counts or exit wrong: exit {}, summary {}, report {}",
            o.code, o.summary, o.report
        ))
    }
}

/// NaN, ±∞, 1e400, empty fields and text in 1–5 random rows and columns, under
/// `stop`, `skip` and `hold`.
#[test]
fn non_finite_and_unparsable_samples_follow_the_bad_sample_policy() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean();
    let mut rng = Lcg(9);
    let mut tally = Tally::default();
    let kinds = [
        "nan", "NaN", "inf", "-inf", "1e400", "", "abc", "0x10", "1.0.0",
    ];
    for (k, kind) in kinds.iter().enumerate() {
        for pattern in 0..2 {
            let count = 1 + rng.below(5);
            let mut bad: Vec<(usize, usize)> = (0..count)
                .map(|_| (5 + rng.below(290), 1 + rng.below(3)))
                .collect();
            bad.sort();
            bad.dedup_by_key(|b| b.0); // one bad value per row keeps the `hold` model simple
            let mut faulty = rows.clone();
            for &(i, col) in &bad {
                faulty[i][col] = kind.to_string();
            }
            for policy in ["stop", "skip", "hold"] {
                tally.tried += 1;
                let o = identify(dir.path(), &faulty, &format!("bad_sample = \"{policy}\""));
                if o.panicked() {
                    tally.panicked += 1;
                    continue;
                }
                tally.kept += o.used();
                let kind_key = if policy == "hold" { "held" } else { "skipped" };
                match check_policy(dir.path(), &o, &rows, &bad, policy, kind_key) {
                    Ok(()) => tally.handled += 1,
                    Err(e) => panic!("`{kind}` (case {k}.{pattern}) at {bad:?}: {e}"),
                }
            }
        }
    }
    tally.finish("NaN/inf/1e400/empty/text samples × stop/skip/hold");
}

/// A sensor dropout: 40 consecutive rows with every value empty, or NaN.
#[test]
fn a_burst_of_missing_samples_follows_the_bad_sample_policy() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean();
    let mut tally = Tally::default();
    for (start, filler) in [(60usize, ""), (150, "nan"), (250, "")] {
        let mut faulty = rows.clone();
        let mut bad = Vec::new();
        for (i, row) in faulty.iter_mut().enumerate().skip(start).take(40) {
            for (col, v) in row.iter_mut().enumerate().skip(1) {
                *v = filler.to_string();
                bad.push((i, col));
            }
        }
        for policy in ["stop", "skip", "hold"] {
            tally.tried += 1;
            let o = identify(dir.path(), &faulty, &format!("bad_sample = \"{policy}\""));
            if o.panicked() {
                tally.panicked += 1;
                continue;
            }
            tally.kept += o.used();
            let kind = if policy == "hold" { "held" } else { "skipped" };
            match check_policy(dir.path(), &o, &rows, &bad, policy, kind) {
                Ok(()) => tally.handled += 1,
                Err(e) => panic!("dropout at {start} with `{filler}`: {e}"),
            }
        }
    }
    tally.finish("40-sample dropouts (empty or NaN) × stop/skip/hold");
}

/// The file is read ahead on a thread of its own, in batches of at most 512
/// rows (also handed over at each read from the file); faults on both sides
/// of the 512-row edges (rows 511/512 and 1023/1024 of the data, 0-based) and
/// further on are handled as in one sequential read: the same θ̂ to the bit
/// as a clean run on the rows the policy used, and the same counts.
#[test]
fn faults_at_the_edges_of_the_read_ahead_batches_are_handled_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean_rows(1600);
    let bad: Vec<(usize, usize)> = [510, 511, 512, 513, 1022, 1023, 1024, 1025, 1500]
        .iter()
        .enumerate()
        .map(|(k, &i)| (i, 1 + k % 3))
        .collect();
    let mut faulty = rows.clone();
    for &(i, col) in &bad {
        faulty[i][col] = "nan".into();
    }
    for policy in ["stop", "skip", "hold"] {
        let o = identify(dir.path(), &faulty, &format!("bad_sample = \"{policy}\""));
        assert!(!o.panicked(), "{}", o.stderr);
        let kind = if policy == "hold" { "held" } else { "skipped" };
        if let Err(e) = check_policy(dir.path(), &o, &rows, &bad, policy, kind) {
            panic!("faults at the batch edges: {e}");
        }
        if policy != "stop" {
            // Every incident is kept (fewer than 20), in file order.
            let lines: Vec<u64> = o.summary[kind]["first"]
                .as_array()
                .unwrap()
                .iter()
                .map(|i| i["line"].as_u64().unwrap())
                .collect();
            let expected: Vec<u64> = bad.iter().map(|b| b.0 as u64 + 2).collect();
            assert_eq!(lines, expected, "{policy}: the incidents' lines");
        }
    }
}

/// x1 clipped at a rail at 70 % of its peak: with
/// `saturation = { limit, columns = ["x1"], policy }` every clipped row is
/// counted and handled like a bad sample; without detection the clipped data
/// biases θ̂ silently (shown for comparison).
#[test]
fn samples_clipped_at_a_rail_are_detected_and_follow_the_saturation_policy() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean();
    let peak = rows
        .iter()
        .map(|r| r[2].parse::<f64>().unwrap().abs())
        .fold(0.0, f64::max);
    let mut tally = Tally::default();
    for fraction in [0.9, 0.7] {
        let rail = fraction * peak;
        let mut clipped = rows.clone();
        let mut bad = Vec::new();
        for (i, r) in clipped.iter_mut().enumerate() {
            let v: f64 = r[2].parse().unwrap();
            if v.abs() >= rail {
                r[2] = format!("{}", rail.copysign(v));
                bad.push((i, 2));
            }
        }
        assert!(
            bad.len() >= 5 && bad[0].0 > 0,
            "the rail clips some samples"
        );
        for policy in ["stop", "skip", "hold"] {
            tally.tried += 1;
            let extra = format!(
                "saturation = {{ limit = {rail}, columns = [\"x1\"], policy = \"{policy}\" }}"
            );
            let o = identify(dir.path(), &clipped, &extra);
            if o.panicked() {
                tally.panicked += 1;
                continue;
            }
            tally.kept += o.used();
            // Each clipped row is counted as saturated, whatever the policy.
            let counted = o.count("saturated");
            let expected_count = if policy == "stop" {
                1
            } else {
                bad.len() as u64
            };
            assert_eq!(counted, expected_count, "{policy}");
            match check_policy(dir.path(), &o, &clipped, &bad, policy, "saturated") {
                Ok(()) => tally.handled += 1,
                Err(e) => panic!("rail {rail}: {e}"),
            }
        }
        let silent = identify(dir.path(), &clipped, "");
        let clean_theta = reference(dir.path(), &rows);
        let dev = |t: &[f64]| {
            t.iter()
                .zip(&clean_theta)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        println!(
            "robustness data/saturation at {:.0} % of the peak: {} clipped rows; undetected, θ̂ deviates from the clean run by {:.3e}",
            fraction * 100.0,
            bad.len(),
            dev(&silent.theta())
        );
        assert!(dev(&silent.theta()) > 0.0, "clipping changes the estimate");
    }
    tally.finish("x1 clipped at 90 % and 70 % of its peak × stop/skip/hold");
}

/// Time that goes backwards or repeats, in 1–3 random rows: `stop` stops
/// there; `skip` and `hold` (a bad time cannot be held) drop the row.
#[test]
fn time_going_backwards_is_a_bad_sample() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean();
    let mut rng = Lcg(17);
    let mut tally = Tally::default();
    for case in 0..4 {
        let mut faulty = rows.clone();
        let mut bad: Vec<(usize, usize)> = (0..1 + rng.below(3))
            .map(|_| (10 + rng.below(280), 0))
            .collect();
        bad.sort();
        bad.dedup();
        let all = bad.clone();
        bad.retain(|b| !all.iter().any(|o| o.0 + 1 == b.0)); // no two adjacent
        for &(i, _) in &bad {
            // Back by up to three samples, or a repeat of the previous time.
            let back = rng.below(4);
            faulty[i][0] = rows[i - 1 - back.min(i - 1)][0].clone();
        }
        for policy in ["stop", "skip", "hold"] {
            tally.tried += 1;
            let o = identify(dir.path(), &faulty, &format!("bad_sample = \"{policy}\""));
            if o.panicked() {
                tally.panicked += 1;
                continue;
            }
            tally.kept += o.used();
            let effective = if policy == "hold" { "skip" } else { policy };
            match check_policy(dir.path(), &o, &rows, &bad, effective, "skipped") {
                Ok(()) => tally.handled += 1,
                Err(e) => panic!("case {case} at {bad:?}: {e}"),
            }
        }
    }
    tally.finish("time backwards or repeated × stop/skip/hold");
}

/// The time column jumps by 1 s or by 10⁶ s after row 150 (a recorder paused
/// for days). With `max_gap` the gap policy applies: `stop` keeps the 150
/// samples before; `skip` and `reset` restart after it; `hold` integrates
/// across it in steps no longer than `max_gap`, and refuses (stops, the samples
/// before kept) a gap that would need more than 10⁵ of them. Without `max_gap`
/// a 1 s step is integrated as one step, within RK4's stability limit for
/// A_m = −2I (1.39 s); a 10⁶ s one would need 1.4·10⁶ steps of half that limit
/// and stops the run, the samples before kept.
#[test]
fn a_huge_time_gap_follows_the_gap_policy() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean();
    let mut tally = Tally::default();
    let gap_at = 150;
    for jump in [1.0, 1e6] {
        let mut faulty = rows.clone();
        for r in faulty.iter_mut().skip(gap_at) {
            r[0] = format!("{}", r[0].parse::<f64>().unwrap() + jump);
        }
        let before = reference(dir.path(), &rows[..gap_at].to_vec());
        for policy in ["stop", "skip", "hold", "reset", "none"] {
            tally.tried += 1;
            let extra = if policy == "none" {
                String::new()
            } else {
                format!("max_gap = 0.1\ngap = \"{policy}\"")
            };
            let o = identify(dir.path(), &faulty, &extra);
            if o.panicked() {
                tally.panicked += 1;
                continue;
            }
            tally.kept += o.used();
            let theta = o.theta();
            assert!(theta.iter().all(|v| v.is_finite()), "{policy}: {theta:?}");
            let line = gap_at as u64 + 2;
            let ok = match policy {
                "stop" => {
                    o.code == 1
                        && o.summary["stopped"]["line"] == line
                        && o.count("gaps") == 1
                        && theta == before
                        && o.used() == gap_at as u64
                }
                "skip" | "reset" => {
                    o.code == 0
                        && o.count("gaps") == 1
                        && o.used() == rows.len() as u64
                        && o.report.contains("1 gaps")
                }
                "none" if jump == 1.0 => {
                    o.code == 0 && o.count("gaps") == 0 && o.used() == rows.len() as u64
                }
                "none" => {
                    o.code == 1
                        && o.summary["stopped"]["line"] == line
                        && o.stderr.contains("stability limit")
                        && theta == before
                }
                // 11 steps of ≤ 0.1 across 1.02 s; 10⁷ would be needed across 10⁶ s.
                "hold" if jump == 1.0 => {
                    o.code == 0 && o.count("gaps") == 1 && o.used() == rows.len() as u64
                }
                "hold" => {
                    o.code == 1
                        && o.summary["stopped"]["line"] == line
                        && o.stderr.contains("too long to hold across")
                        && theta == before
                }
                _ => unreachable!(),
            };
            assert!(
                ok,
                "jump {jump}, {policy}: exit {}, {} {}",
                o.code, o.summary, o.stderr
            );
            tally.handled += 1;
        }
    }
    // A max_gap far beyond the stable step: the held gap is still crossed in
    // stable steps, and θ̂ stays near A = [[0, 1], [−4, −0.4]] (one unstable
    // 50 s step per piece would give θ̂ ~ 1e133).
    let mut paused = rows.clone();
    for r in paused.iter_mut().skip(gap_at) {
        r[0] = format!("{}", r[0].parse::<f64>().unwrap() + 1000.0);
    }
    tally.tried += 1;
    let o = identify(dir.path(), &paused, "max_gap = 50.0\ngap = \"hold\"");
    let biggest = o.theta().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    println!("robustness data/hold across 1000 s with max_gap = 50: max |θ̂| = {biggest:.3}");
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(biggest < 10.0, "{:?}", o.theta());
    tally.handled += 1;
    tally.finish("time jumps of 1 and 1e6 × stop/skip/hold/reset/no max_gap, and a 1000 s hold");
}

/// `reset` restarts x̂ at the measured x after the gap; `skip` keeps the stale
/// x̂, whose error drives a transient in θ̂. After a gap the record does not
/// continue smoothly (the recorder paused while the plant moved on), so the
/// reset run's first error after the gap is zero and the skip run's is not.
#[test]
fn reset_after_a_gap_restarts_the_observer_at_the_measured_state() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean();
    // Drop 40 samples (0.8 s) without moving the times: a pause in recording.
    let mut paused: Rows = rows[..150].to_vec();
    paused.extend(rows[190..].iter().cloned());
    let extra = |p: &str| format!("max_gap = 0.1\ngap = \"{p}\"");
    let skip = identify(dir.path(), &paused, &extra("skip"));
    let skip_rows = read_csv(&dir.path().join("out/estimates.csv")).1;
    let reset = identify(dir.path(), &paused, &extra("reset"));
    let reset_rows = read_csv(&dir.path().join("out/estimates.csv")).1;
    assert_eq!((skip.code, reset.code), (0, 0));
    assert_eq!((skip.count("gaps"), reset.count("gaps")), (1, 1));
    // The first recorded row after the gap is one sample after the restart.
    let t_after: f64 = rows[191][0].parse().unwrap();
    let at = |rs: &[Vec<f64>]| {
        rs.iter()
            .find(|r| (r[0] - t_after).abs() < 1e-9)
            .unwrap()
            .clone()
    };
    let (s, r) = (at(&skip_rows), at(&reset_rows));
    // Columns: t, 4 × θ̂, 2 × ε. One 0.02 s step after the reset, |ε| is the
    // one-step prediction error, far below the skip run's stale-x̂ error.
    let eps = |row: &[f64]| row[5].abs().max(row[6].abs());
    println!(
        "robustness data/gap reset vs skip: |ε| one sample after the gap {:.3e} (reset) vs {:.3e} (skip)",
        eps(&r),
        eps(&s)
    );
    assert!(eps(&r) < 0.5 * eps(&s));
}

/// A step, row or run count that would hang the command (a step in the wrong
/// unit) is refused before anything runs, naming the key or the option, in
/// `simulate`, `montecarlo` (`--check` too) and `paper`; `--check` validates
/// a scenario without running it.
#[test]
fn runs_that_would_hang_are_refused_and_check_runs_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut tally = Tally::default();
    let cases = [
        (oscillator(1e-12, 1.0, ""), "`simulation.dt`"),
        (oscillator(1e-3, 1e6, ""), "`simulation.dt`"),
        // 5·10⁷ steps are allowed, but recording each of them is not.
        (oscillator(0.1, 5e6, ""), "`simulation.record_every`"),
    ];
    for (k, (text, key)) in cases.iter().enumerate() {
        tally.tried += 1;
        let path = file(dir.path(), &format!("s{k}.toml"), text);
        let output = adaptid()
            .arg("simulate")
            .arg(&path)
            .arg("--out")
            .arg(dir.path().join("out"))
            .timeout(Duration::from_secs(60))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(key) && stderr.contains("more than the limit"),
            "{stderr}"
        );
        tally.handled += 1;
    }
    let mc = file(
        dir.path(),
        "mc.toml",
        "dt = 1e-12\n[plant]\ntype = \"paper\"\n",
    );
    tally.tried += 1;
    let output = adaptid()
        .args(["montecarlo", "--runs", "1", "--seed", "1", "--check"])
        .arg(&mc)
        .timeout(Duration::from_secs(60))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("`dt`") && stderr.contains("more than the limit"),
        "{stderr}"
    );
    tally.handled += 1;
    // `paper` takes its step and horizon from options, and is held to the same
    // limits: a step in the wrong unit, a horizon in the wrong unit, a row at
    // every step of a long run.
    for (args, name) in [
        (&["--dt", "1e-12"][..], "`--dt`"),
        (&["--t-end", "1e9"][..], "`--t-end`"),
        (
            &["--t-end", "5e3", "--record-interval", "1e-4"][..],
            "`--record-interval`",
        ),
    ] {
        tally.tried += 1;
        let output = adaptid()
            .arg("paper")
            .args(args)
            .arg("--out")
            .arg(dir.path().join("paper"))
            .timeout(Duration::from_secs(60))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(name) && stderr.contains("more than the limit"),
            "{stderr}"
        );
        assert!(!dir.path().join("paper").exists(), "{args:?}: nothing run");
        tally.handled += 1;
    }
    // `montecarlo`: too many runs, or too many steps over the batch, even
    // for `--check`.
    let default = file(dir.path(), "mc_default.toml", "[plant]\ntype = \"paper\"\n");
    for (runs, what) in [("100000000000", "runs"), ("1000000", "steps in all")] {
        tally.tried += 1;
        let output = adaptid()
            .args(["montecarlo", "--runs", runs, "--seed", "1", "--check"])
            .arg(&default)
            .timeout(Duration::from_secs(60))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains("`--runs`")
                && stderr.contains(what)
                && stderr.contains("more than the limit"),
            "{stderr}"
        );
        tally.handled += 1;
    }
    // --check on a valid scenario: ok, and no output folder.
    let ok = file(dir.path(), "ok.toml", &oscillator(0.01, 2.0, ""));
    let out = dir.path().join("not_written");
    let output = adaptid()
        .arg("simulate")
        .arg(&ok)
        .arg("--check")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&output.stdout)
        .contains("ok (2 states, 1 inputs, 4 parameters, 200 steps)"));
    assert!(!out.exists());
    tally.finish("step, row and run counts beyond the limits");
}

/// Data that leave the identifier nothing to learn from: a header only, one
/// row, every row but one (or every row) dropped by the policies, or every
/// interval a gap the run restarted after. None of these is a result: exit 1,
/// `completed` false, the reason in `stopped` and on stderr, and the estimates
/// written are θ̂(0), the only ones the run had. Two samples are enough.
#[test]
fn too_few_usable_samples_give_no_estimate_and_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean();
    // A θ̂(0) that is not zero, so that it is recognisable in the files.
    let theta0 = vec![0.5, 0.5, -3.0, -0.5];
    let setup = |extra: &str| {
        oscillator_id(extra).replace("a_m = -2.0", "a_m = -2.0\ntheta0 = [0.5, 0.5, -3.0, -0.5]")
    };
    let with = |n: usize, f: &dyn Fn(usize, &mut [String; 4])| -> Rows {
        let mut r = rows[..n].to_vec();
        for (i, row) in r.iter_mut().enumerate() {
            f(i, row);
        }
        r
    };
    let unchanged = |_: usize, _: &mut [String; 4]| {};
    let spaced = |i: usize, row: &mut [String; 4]| row[0] = format!("{}", i as f64);
    let cases: Vec<(&str, Rows, &str, u64, &str)> = vec![
        (
            "a header only",
            Vec::new(),
            "",
            0,
            "0 usable samples in 0 data rows",
        ),
        (
            "one row",
            with(1, &unchanged),
            "",
            1,
            "1 usable sample in 1 data row,",
        ),
        (
            "one good row of five under skip",
            with(5, &|i, r| {
                if i > 0 {
                    r[1] = "nan".into()
                }
            }),
            "bad_sample = \"skip\"",
            1,
            "1 usable sample in 5 data rows",
        ),
        (
            "no good time under hold",
            with(3, &|_, r| r[0] = "abc".into()),
            "bad_sample = \"hold\"",
            0,
            "0 usable samples in 3 data rows",
        ),
        (
            "every interval a gap under skip",
            with(3, &spaced),
            "max_gap = 0.1\ngap = \"skip\"",
            3,
            "none of the intervals between the 3 usable samples",
        ),
        (
            "every interval a gap under reset",
            with(3, &spaced),
            "max_gap = 0.1\ngap = \"reset\"",
            3,
            "none of the intervals between the 3 usable samples",
        ),
    ];
    let mut tally = Tally::default();
    for (what, data, extra, used, message) in &cases {
        tally.tried += 1;
        let o = identify_with(dir.path(), data, &setup(extra));
        if o.panicked() {
            tally.panicked += 1;
            continue;
        }
        tally.kept += o.used();
        let (header, written) = read_csv(&dir.path().join("out/estimates.csv"));
        let stopped = o.summary["stopped"]["message"].as_str().unwrap_or("");
        let ok = o.code == 1
            && o.summary["completed"] == false
            && o.summary["stopped"]["line"].is_null()
            && stopped.contains("no estimate")
            && stopped.contains(message)
            && o.stderr.contains(&format!("error: {}", data_path(dir.path())))
            && o.stderr.contains(message)
            && o.report.contains("NO ESTIMATE")
            && o.used() == *used
            && o.theta() == theta0
            // One row per usable sample, each with θ̂(0).
            && header.len() == 7
            && written.len() as u64 == *used
            && written.iter().all(|r| r[1..5] == theta0[..]);
        assert!(
            ok,
            "{what}: exit {}, summary {}, stderr {}, rows {written:?}",
            o.code, o.summary, o.stderr
        );
        tally.handled += 1;
    }
    // Two samples are one interval: an estimate, exit 0.
    let o = identify_with(dir.path(), &rows[..2].to_vec(), &setup(""));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(o.summary["completed"], true);
    assert_ne!(o.theta(), theta0);
    tally.finish("header only, one row, one or no row left by skip/hold, only gaps × skip/reset");
}

/// The data file's path as the error messages print it.
fn data_path(dir: &Path) -> String {
    dir.join("data.csv").display().to_string()
}

/// `record_every = r` in `identify` writes sample k·r (the first used sample
/// is sample 0) and the last, each equal to the row a run recording every
/// sample has for it; samples a policy dropped are not counted. `simulate`
/// records at t = k·record_every and at t_end, joint and sampled.
#[test]
fn record_every_writes_every_kth_sample_and_the_last() {
    let dir = tempfile::tempdir().unwrap();
    let rows = clean();
    let estimates = |dir: &Path| read_csv(&dir.join("out/estimates.csv")).1;
    let run = |rows: &Rows, extra: &str, every: usize| {
        let config = format!("{}\n[run]\nrecord_every = {every}\n", oscillator_id(extra));
        let o = identify_with(dir.path(), rows, &config);
        assert_eq!(o.code, 0, "{}", o.stderr);
        estimates(dir.path())
    };
    let mut faulty = rows.clone();
    faulty[10][1] = "nan".into();
    faulty[11][2] = "".into();
    // A 0.8 s pause in recording: the sample after it restarts the run, and is
    // counted and written like the others.
    let mut paused: Rows = rows[..150].to_vec();
    paused.extend(rows[190..].iter().cloned());
    for (data, extra, used) in [
        (&rows, "", 301),
        (&faulty, "bad_sample = \"skip\"", 299),
        (&paused, "max_gap = 0.1\ngap = \"reset\"", 261),
    ] {
        let all = run(data, extra, 1);
        assert_eq!(all.len(), used, "one row per sample used, {extra}");
        for every in [2usize, 7, 200, 300, 1000] {
            let mut expected: Vec<Vec<f64>> = all.iter().step_by(every).cloned().collect();
            if expected.last() != all.last() {
                expected.push(all.last().unwrap().clone());
            }
            let got = run(data, extra, every);
            let times = |r: &[Vec<f64>]| r.iter().map(|r| r[0]).collect::<Vec<_>>();
            assert_eq!(
                times(&got),
                times(&expected),
                "record_every = {every} {extra}"
            );
            assert_eq!(got, expected, "record_every = {every} {extra}");
        }
    }
    // The case: rows at 0, 0.04, 0.08, … (every second sample at 50 Hz).
    let two = run(&rows, "", 2);
    assert_eq!(
        &two[..3].iter().map(|r| r[0]).collect::<Vec<_>>(),
        &[0.0, 0.04, 0.08]
    );

    for noise in ["", "[noise]\nstd = 1e-4\nseed = 3\n"] {
        for (every, count) in [(0.02, 251usize), (2.0, 4)] {
            let text = oscillator(0.01, 5.0, noise)
                .replace("record_every = 0.01", &format!("record_every = {every}"));
            let path = file(dir.path(), "s.toml", &text);
            adaptid()
                .arg("simulate")
                .arg(&path)
                .arg("--out")
                .arg(dir.path().join("out"))
                .assert()
                .success();
            let t: Vec<f64> = estimates(dir.path()).iter().map(|r| r[0]).collect();
            let expected: Vec<f64> = (0..count).map(|k| (k as f64 * every).min(5.0)).collect();
            assert_eq!(t.len(), count, "simulate every {every} {noise}: {t:?}");
            for (a, b) in t.iter().zip(&expected) {
                assert!(
                    (a - b).abs() < 1e-9,
                    "simulate every {every} {noise}: {t:?}"
                );
            }
        }
    }
}

/// A live source: the data come through a pipe whose writer stays open. A
/// bad row under `stop` ends the run at once: the rows already written are
/// not held back waiting for more (the reading thread hands its rows over
/// before each read that may block), and the command exits while the writer
/// is still there.
#[cfg(unix)]
#[test]
fn a_quiet_live_pipe_does_not_hold_back_the_rows_written_to_it() {
    use std::io::Write;
    use std::process::{Command, Stdio};
    use std::time::Instant;

    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("live.csv");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success(), "mkfifo");
    let config = file(
        dir.path(),
        "id.toml",
        &oscillator_id("bad_sample = \"stop\""),
    );
    let out = dir.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_adaptid"))
        .arg("identify")
        .arg(&fifo)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Opening blocks until the command opens its end.
    let mut writer = std::fs::OpenOptions::new().write(true).open(&fifo).unwrap();
    let mut rows = clean_rows(40);
    rows[30][1] = "nan".into();
    writer.write_all(render(&rows).as_bytes()).unwrap();
    writer.flush().unwrap();
    // The writer stays open: no end of file comes.
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if start.elapsed() > Duration::from_secs(30) {
            child.kill().unwrap();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    drop(writer);
    let status = status.expect("the command waited for more data instead of stopping at row 31");
    assert_eq!(status.code(), Some(1));
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["stopped"]["line"], 32, "{summary}");
    assert_eq!(summary["samples_used"], 30, "{summary}");
}

#[test]
fn a_file_with_crlf_line_ends_reports_the_line_of_its_bad_row() {
    // csv counts a line at its LF and takes a record's position before the
    // LF of the line before is read: without the correction every line of a
    // CR LF file was reported one short.
    let dir = tempfile::tempdir().unwrap();
    let mut rows = clean_rows(40);
    rows[20][1] = "NaN".into(); // data row 21: line 22 (the header is line 1)
    let text = render(&rows).replace('\n', "\r\n");
    let d = file(dir.path(), "crlf.csv", &text);
    let c = file(
        dir.path(),
        "id.toml",
        &oscillator_id("bad_sample = \"stop\""),
    );
    let out = adaptid()
        .arg("identify")
        .arg(&d)
        .arg("--config")
        .arg(&c)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("crlf.csv:22:2:"), "{stderr}");
    let summary = read_json(&dir.path().join("out/summary.json"));
    assert_eq!(summary["stopped"]["line"], 22, "{summary}");
    assert_eq!(summary["samples_used"], 20, "{summary}");
}

/// Three runs whose policies each handled every row as documented, and whose
/// estimates the counts alone would not flag, end with a warning in the
/// report and in summary.json's `data_warnings`: a time that jumped forward
/// (every later row then skipped as out of order), a recorder pause at the
/// end held across, and a glitch the identifier followed (the good samples
/// after it then flagged as outliers). The clean log has none.
#[test]
fn runs_the_policies_left_untrustworthy_are_warned_of() {
    let dir = tempfile::tempdir().unwrap();
    let warnings = |o: &Outcome| -> Vec<String> {
        o.summary["data_warnings"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w.as_str().unwrap().to_string())
            .collect()
    };
    let sub = |name: &str| {
        let d = dir.path().join(name);
        std::fs::create_dir_all(&d).unwrap();
        d
    };
    let clean = clean_rows(6001);
    let o = identify(&sub("clean"), &clean, "bad_sample = \"skip\"");
    assert_eq!((o.code, warnings(&o)), (0, vec![]), "{}", o.report);

    // The time of row 1000 (line 1001) is 199.98 instead of 19.98.
    let mut jumped = clean.clone();
    jumped[999][0] = "199.98".into();
    let o = identify(&sub("jumped"), &jumped, "bad_sample = \"skip\"");
    let w = warnings(&o);
    assert_eq!(o.code, 0);
    assert!(
        w.iter()
            .any(|w| w.starts_with("5001 of 6001 rows (83 %) were not used")),
        "{w:?}"
    );
    assert!(
        w.iter().any(|w| w.contains("before line 1001 is 90 %")),
        "{w:?}"
    );
    assert!(
        o.report.contains("WARNING: 5001 of 6001 rows"),
        "{}",
        o.report
    );

    // 100 s of log, then a pause until t = 120 held across.
    let mut paused = clean_rows(5001);
    paused.push(clean[6000].clone());
    let o = identify(&sub("paused"), &paused, "max_gap = 0.1\ngap = \"hold\"");
    let w = warnings(&o);
    assert_eq!(o.code, 0);
    assert!(
        w.iter().any(|w| w.contains("before line 5003 is 17 %")),
        "{w:?}"
    );

    // x0 at line 5991 is 10⁴. Sub-stepped towards it, x̂ once followed it
    // within its sample, so that the good rows after it failed the check
    // (and a warning named line 5991 as the likely outlier). The jump is
    // caught before the step now: that one sample is skipped, and nothing
    // else is said of it.
    let mut glitch = clean.clone();
    glitch[5989][1] = "1e4".into();
    let o = identify(&sub("glitch"), &glitch, "");
    let w = warnings(&o);
    assert_eq!(o.code, 0, "{}", o.report);
    assert_eq!(o.count("outliers"), 1, "{}", o.report);
    assert_eq!(
        o.summary["outliers"]["first"][0]["line"], 5991,
        "{}",
        o.report
    );
    assert!(w.iter().all(|w| !w.contains("in a row")), "{w:?}");
    let fine = identify(&sub("clean_again"), &clean, "");
    for (a, b) in o.theta().iter().zip(fine.theta()) {
        assert!((a - b).abs() < 1e-3 * b.abs().max(1.0), "{a} {b}");
    }

    // A burst: x0 off by 5 on ten rows from line 5991, each flagged by the
    // check (not a jump the identifier could not cross), is said as a run.
    let mut burst = clean.clone();
    for row in &mut burst[5989..5999] {
        row[1] = (row[1].parse::<f64>().unwrap() + 5.0).to_string();
    }
    let o = identify(&sub("burst"), &burst, "");
    let w = warnings(&o);
    assert_eq!(o.count("outliers"), 10, "{}", o.report);
    assert!(
        w.iter()
            .any(|w| w.contains("10 samples in a row after line 5990") && w.contains("a burst")),
        "{w:?}"
    );
}

/// Signals so large that the adaptation's rate overflows, and a Q so large
/// that P does, are each refused with what to change: not a "stability limit
/// 0" to step at, and not an ill-conditioned A_m.
#[test]
fn scales_beyond_the_precision_are_refused_with_what_to_change() {
    let dir = tempfile::tempdir().unwrap();
    let huge: Rows = clean()
        .into_iter()
        .map(|[t, x0, x1, u0]| {
            let big = |v: String| format!("{:e}", v.parse::<f64>().unwrap() * 1e300);
            [t, big(x0), big(x1), big(u0)]
        })
        .collect();
    let out = identify(dir.path(), &huge, "");
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(!out.panicked());
    assert!(
        out.stderr.contains("has no stable length") && out.stderr.contains("rescale the data"),
        "{}",
        out.stderr
    );
    assert!(!out.stderr.contains("at most 0.0000e0"), "{}", out.stderr);

    // P = Q/(2·10⁻²⁰⁰) for Q = 10²⁰⁰·I is beyond f64: the key to change is q.
    let config = oscillator_id("").replace("a_m = -2.0", "a_m = -1e-200\nq = 1e200");
    let d = file(dir.path(), "data.csv", &render(&clean()));
    let c = file(dir.path(), "q.toml", &config);
    let output = adaptid()
        .arg("identify")
        .arg(&d)
        .arg("--config")
        .arg(&c)
        .arg("--out")
        .arg(dir.path().join("q_out"))
        .timeout(Duration::from_secs(60))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("`identifier.q`") && stderr.contains("P has a non-finite entry"),
        "{stderr}"
    );
}
