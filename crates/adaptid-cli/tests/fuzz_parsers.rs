//! The CSV reader and the TOML readers fuzzed: the valid files of examples/
//! mutated at random (byte flips, truncation, duplicated, deleted and swapped
//! lines, numbers replaced by nan, inf, 1e400 or values of the wrong type) and
//! handed to the binary. No case may panic or hang; a rejection (exit 2) is an
//! error that names the file and a line or a key; a run that stops early
//! (exit 1) keeps its estimates.
//!
//! Scenario files are checked with `simulate --check` and `montecarlo --check`
//! (read, validated and built, not run), identification files and data files
//! by a full `identify` run on a short record.
//!
//! Cases per file: [`DEFAULT_CASES`], or `PROPTEST_CASES`. Each test prints
//! (with `--nocapture`) the cases tried, accepted, stopped early, rejected with
//! a located error, and panicked, and asserts them.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::*;
use proptest::sample::Index;
use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Mutated files per valid file when `PROPTEST_CASES` is not set: each case
/// is one process (a few ms), so this keeps the whole file to a few seconds.
const DEFAULT_CASES: usize = 100;

fn cases() -> usize {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_CASES)
}

/// Values that replace a number or a whole value: non-finite, out of range,
/// degenerate, and of the wrong type.
const VALUES: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e400",
    "-1e400",
    "0",
    "-0.0",
    "-1",
    "1e-320",
    "1e308",
    "18446744073709551616",
    "-3",
    "\"text\"",
    "true",
    "[]",
    "[[]]",
    "{}",
    "[1, 2, 3]",
    "[[1.0], [2.0, 3.0]]",
    "\"rk4\"",
    "",
];

/// One edit of a file.
#[derive(Debug, Clone)]
enum Mutation {
    FlipByte(Index, u8),
    Truncate(Index),
    DuplicateLine(Index),
    DeleteLine(Index),
    SwapLines(Index, Index),
    ReplaceNumber(Index, Index),
    ReplaceValue(Index, Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    use proptest::prelude::*;
    prop_oneof![
        1 => (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::FlipByte(i, b)),
        1 => any::<Index>().prop_map(Mutation::Truncate),
        1 => any::<Index>().prop_map(Mutation::DuplicateLine),
        1 => any::<Index>().prop_map(Mutation::DeleteLine),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        // Numbers are where most of the checks are: weighted up.
        3 => (any::<Index>(), any::<Index>()).prop_map(|(i, v)| Mutation::ReplaceNumber(i, v)),
        2 => (any::<Index>(), any::<Index>()).prop_map(|(i, v)| Mutation::ReplaceValue(i, v)),
    ]
}

/// Byte ranges of the number tokens of `text` (runs of digits, sign, point and
/// exponent that hold a digit).
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        let starts =
            c.is_ascii_digit() || ((c == b'-' || c == b'+' || c == b'.') && i + 1 < text.len());
        let boundary = i == 0 || !(text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_');
        if starts && boundary {
            let mut j = i;
            while j < text.len() && (text[j].is_ascii_digit() || b"+-.eE_".contains(&text[j])) {
                j += 1;
            }
            if text[i..j].iter().any(u8::is_ascii_digit) {
                out.push((i, j));
                i = j;
                continue;
            }
        }
        i += 1;
    }
    out
}

fn lines(text: &[u8]) -> Vec<Vec<u8>> {
    text.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect()
}

fn join(lines: &[Vec<u8>]) -> Vec<u8> {
    lines.join(&b'\n')
}

fn apply(text: &mut Vec<u8>, m: &Mutation) {
    match m {
        Mutation::FlipByte(i, b) if !text.is_empty() => {
            let k = i.index(text.len());
            text[k] = *b;
        }
        Mutation::Truncate(i) => {
            let k = i.index(text.len() + 1);
            text.truncate(k);
        }
        Mutation::DuplicateLine(i) => {
            let mut l = lines(text);
            let k = i.index(l.len());
            l.insert(k, l[k].clone());
            *text = join(&l);
        }
        Mutation::DeleteLine(i) => {
            let mut l = lines(text);
            l.remove(i.index(l.len()));
            *text = join(&l);
        }
        Mutation::SwapLines(a, b) => {
            let mut l = lines(text);
            let (a, b) = (a.index(l.len()), b.index(l.len()));
            l.swap(a, b);
            *text = join(&l);
        }
        Mutation::ReplaceNumber(i, v) => {
            let found = numbers(text);
            if !found.is_empty() {
                let (s, e) = found[i.index(found.len())];
                text.splice(s..e, VALUES[v.index(VALUES.len())].bytes());
            }
        }
        Mutation::ReplaceValue(i, v) => {
            let mut l = lines(text);
            let with_value: Vec<usize> = (0..l.len()).filter(|&k| l[k].contains(&b'=')).collect();
            if !with_value.is_empty() {
                let k = with_value[i.index(with_value.len())];
                let eq = l[k].iter().position(|&b| b == b'=').unwrap();
                l[k].truncate(eq + 1);
                l[k].extend_from_slice(b" ");
                l[k].extend_from_slice(VALUES[v.index(VALUES.len())].as_bytes());
                *text = join(&l);
            }
        }
        Mutation::FlipByte(..) => {}
    }
}

/// `count` mutated versions of `original` (1 to 3 edits each), from a fixed seed.
fn mutants(original: &[u8], count: usize, seed: u64) -> Vec<(Vec<Mutation>, Vec<u8>)> {
    let mut seed_bytes = [0u8; 32];
    seed_bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes),
    );
    let strategy = proptest::collection::vec(mutation(), 1..=3);
    (0..count)
        .map(|_| {
            let edits = strategy.new_tree(&mut runner).unwrap().current();
            let mut text = original.to_vec();
            for m in &edits {
                apply(&mut text, m);
            }
            (edits, text)
        })
        .collect()
}

/// Counts of one fuzzed file.
#[derive(Default)]
struct Tally {
    tried: usize,
    accepted: usize,
    stopped: usize,
    rejected_located: usize,
    rejected_keyed: usize,
    panicked: usize,
    unclear: Vec<String>,
}

impl Tally {
    fn finish(&self, name: &str) {
        println!(
            "robustness fuzz/{name}: tried {}, accepted {}, stopped early with estimates kept {}, rejected naming a line {} or a key {}, unclear {}, panicked {}",
            self.tried,
            self.accepted,
            self.stopped,
            self.rejected_located,
            self.rejected_keyed,
            self.unclear.len(),
            self.panicked
        );
        assert_eq!(self.panicked, 0, "{name}: panics");
        assert!(self.unclear.is_empty(), "{name}: {:#?}", self.unclear);
        assert_eq!(
            self.tried,
            self.accepted + self.stopped + self.rejected_located + self.rejected_keyed
        );
    }
}

/// Whether `s` has `:<digits>` right after `name` (a line, and maybe a column).
fn located(s: &str, name: &str) -> bool {
    s.match_indices(name).any(|(i, _)| {
        let rest = &s[i + name.len()..];
        rest.starts_with(':') && rest[1..].starts_with(|c: char| c.is_ascii_digit())
    })
}

/// Runs the binary with `args`; classifies its outcome into `tally`. `files`
/// are the names of the files the run reads, one of which a rejection must name
/// (a mutated configuration can name a column the data file lacks: the error
/// is then located in the data file's header); `out` is where a run that
/// stopped early must have written its summary.
fn run(
    tally: &mut Tally,
    args: &[&std::ffi::OsStr],
    files: &[&str],
    out: Option<&Path>,
    what: &str,
) {
    tally.tried += 1;
    let output = adaptid()
        .args(args)
        .timeout(Duration::from_secs(60))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    let code = output.status.code();
    if code == Some(101) || stderr.contains("panicked") {
        tally.panicked += 1;
        eprintln!("PANIC on {what}: {stderr}");
        return;
    }
    match code {
        Some(0) => tally.accepted += 1,
        Some(1) => {
            // Stopped early: the summary and the estimates before the fault are written.
            let kept = out.is_none_or(|o| {
                o.join("summary.json").exists() && o.join("estimates.csv").exists()
            });
            if kept && stderr.contains("error: ") {
                tally.stopped += 1;
            } else {
                tally
                    .unclear
                    .push(format!("{what}: exit 1 without its outputs: {stderr}"));
            }
        }
        Some(2) => {
            let message = stderr
                .lines()
                .find(|l| l.starts_with("error: "))
                .unwrap_or("");
            if !files.iter().any(|f| message.contains(f)) {
                tally
                    .unclear
                    .push(format!("{what}: names none of {files:?}: {stderr}"));
            } else if files.iter().any(|f| located(message, f)) {
                tally.rejected_located += 1;
            } else if message.contains('`') || message.contains(": A_m") || core_named(message) {
                tally.rejected_keyed += 1;
            } else {
                tally
                    .unclear
                    .push(format!("{what}: names no line or key: {message}"));
            }
        }
        other => tally.unclear.push(format!(
            "{what}: exit {other:?} (killed or timed out): {stderr}"
        )),
    }
}

/// A rejection by the core names the quantity it checked (`A_m is not
/// Hurwitz`, `Q is not positive definite`, `Γ must be finite and > 0`): the
/// file's key for it is the one with that name.
fn core_named(message: &str) -> bool {
    [
        "is not Hurwitz",
        "is not positive definite",
        "is not symmetric",
        "must be finite and > 0",
        "non-finite entry",
        "of the mask is",
        "has size",
    ]
    .iter()
    .any(|p| message.contains(p))
}

fn fuzz_scenario(example: &str, command: &str, seed: u64) {
    let dir = tempfile::tempdir().unwrap();
    let original = std::fs::read(root().join(example)).unwrap();
    let mut tally = Tally::default();
    for (k, (edits, text)) in mutants(&original, cases(), seed).into_iter().enumerate() {
        let path = dir.path().join("scenario.toml");
        std::fs::write(&path, &text).unwrap();
        let mut args: Vec<std::ffi::OsString> = vec![
            command.into(),
            path.clone().into_os_string(),
            "--check".into(),
        ];
        if command == "montecarlo" {
            args.extend(["--runs".into(), "1".into(), "--seed".into(), "1".into()]);
        }
        args.extend(["--out".into(), dir.path().join("out").into_os_string()]);
        let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        run(
            &mut tally,
            &args,
            &["scenario.toml"],
            None,
            &format!("{example} case {k} {edits:?}"),
        );
    }
    tally.finish(&format!("{example} ({command} --check)"));
}

#[test]
fn fuzzed_scenarios_never_panic_and_are_rejected_with_a_location() {
    for (k, example) in [
        "examples/scenarios/oscillator.toml",
        "examples/scenarios/oscillator_logged.toml",
        "examples/scenarios/gyroscope_masked.toml",
        "examples/scenarios/three_state_full_ab.toml",
        "examples/scenarios/paper.toml",
    ]
    .into_iter()
    .enumerate()
    {
        fuzz_scenario(example, "simulate", 100 + k as u64);
    }
}

#[test]
fn fuzzed_monte_carlo_scenarios_never_panic_and_are_rejected_with_a_location() {
    fuzz_scenario("examples/montecarlo/gyroscope.toml", "montecarlo", 200);
}

/// Runs `identify` on `data` with `config`, both paths.
fn identify_args(data: &Path, config: &Path, out: &Path) -> Vec<std::ffi::OsString> {
    vec![
        "identify".into(),
        data.as_os_str().into(),
        "--config".into(),
        config.as_os_str().into(),
        "--out".into(),
        out.as_os_str().into(),
    ]
}

#[test]
fn fuzzed_identification_files_never_panic_and_are_rejected_with_a_location() {
    let dir = tempfile::tempdir().unwrap();
    let data = root().join("examples/data/oscillator_bad_rows.csv");
    for (k, example) in [
        "examples/identify/oscillator.toml",
        "examples/identify/oscillator_lenient.toml",
    ]
    .into_iter()
    .enumerate()
    {
        let original = std::fs::read(root().join(example)).unwrap();
        let mut tally = Tally::default();
        for (c, (edits, text)) in mutants(&original, cases(), 300 + k as u64)
            .into_iter()
            .enumerate()
        {
            let config = dir.path().join("id.toml");
            std::fs::write(&config, &text).unwrap();
            let out = dir.path().join(format!("out{c}"));
            let args = identify_args(&data, &config, &out);
            let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
            run(
                &mut tally,
                &args,
                &["id.toml", "oscillator_bad_rows.csv"],
                Some(&out),
                &format!("{example} case {c} {edits:?}"),
            );
        }
        tally.finish(&format!("{example} (identify)"));
    }
}

#[test]
fn fuzzed_data_files_never_panic_and_keep_the_estimates_before_a_bad_row() {
    let dir = tempfile::tempdir().unwrap();
    // A 200-sample slice of the oscillator record, and the file with one of each fault.
    let full = std::fs::read_to_string(root().join("examples/data/oscillator.csv")).unwrap();
    let slice: String = full.lines().take(201).map(|l| format!("{l}\n")).collect();
    let files: [(&str, Vec<u8>); 2] = [
        (
            "examples/data/oscillator.csv (200 rows)",
            slice.into_bytes(),
        ),
        (
            "examples/data/oscillator_bad_rows.csv",
            std::fs::read(root().join("examples/data/oscillator_bad_rows.csv")).unwrap(),
        ),
    ];
    let configs: Vec<PathBuf> = [
        "examples/identify/oscillator.toml",
        "examples/identify/oscillator_lenient.toml",
    ]
    .iter()
    .map(|c| root().join(c))
    .collect();
    for (k, (name, original)) in files.iter().enumerate() {
        for (j, config) in configs.iter().enumerate() {
            let mut tally = Tally::default();
            for (c, (edits, text)) in mutants(original, cases(), 400 + 10 * k as u64 + j as u64)
                .into_iter()
                .enumerate()
            {
                let data = dir.path().join("data.csv");
                std::fs::write(&data, &text).unwrap();
                let out = dir.path().join(format!("out{k}{j}{c}"));
                let args = identify_args(&data, config, &out);
                let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
                run(
                    &mut tally,
                    &args,
                    &["data.csv"],
                    Some(&out),
                    &format!("{name} case {c} {edits:?}"),
                );
            }
            let policy = if j == 0 { "strict" } else { "lenient" };
            tally.finish(&format!("{name} with the {policy} setup"));
        }
    }
}
