//! Monte Carlo batches split over machines: `adaptid montecarlo … --shard I/K`
//! writes a shard (shard.json and the rows of its runs), and
//! `adaptid merge SHARD_DIR… --out DIR` checks that the shards are of one batch
//! and cover it exactly once, then writes the files of the whole batch through
//! the single-machine path ([`write_batch`]), byte for byte as one machine
//! would have.
//!
//! `merge` is a command of its own rather than `montecarlo merge`: a nested
//! subcommand would be ambiguous with the positional SCENARIO.toml of
//! `montecarlo` (a scenario file named `merge`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use adaptid_montecarlo::checksum::{tag, Xxh64};
use adaptid_montecarlo::gyroscope::GyroscopeScenario;
use adaptid_montecarlo::outcome::{self, Outcome};
use adaptid_montecarlo::MonteCarlo;
use clap::Args;
use serde::{Deserialize, Serialize};

use super::montecarlo::{
    columns_of, header_of, outcomes, reports, reread_record, write_rows, write_summary, Batch,
    RunResult, ScenarioReport, Shard,
};
use crate::error::CliError;
use crate::identifiability::Identifiability;
use crate::model::MAX_RUNS;
use crate::output;

/// The version of shard.json this build writes and reads. 3: the scenario
/// has no `sample_interval`, and the settle time in runs.bin is read at every
/// step.
pub const FORMAT_VERSION: u32 = 3;

/// Options of `merge`.
#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// The shard folders (each with shard.json and runs.csv), in any order.
    #[arg(required = true, value_name = "SHARD_DIR")]
    pub shards: Vec<PathBuf>,
    /// Output folder for the whole batch's summary.json, runs.csv and histograms.
    #[arg(long, default_value = "out/montecarlo")]
    pub out: PathBuf,
    /// Print the summary as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
}

/// The index range `start..end` of a shard's runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// First run.
    pub start: usize,
    /// One past the last run.
    pub end: usize,
}

/// shard.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardFile {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// "montecarlo-shard".
    pub command: String,
    /// The scenario file as given to `montecarlo` (the merged summary's `scenario_file`).
    pub scenario_file: String,
    /// The scenario as run, as in summary.json.
    pub scenario: ScenarioReport,
    /// N, the runs of the whole batch.
    pub runs: usize,
    /// S, the batch seed.
    pub seed: u64,
    /// I and K of `--shard I/K`.
    pub shard: Shard,
    /// The runs of this shard: ⌊I·N/K⌋ .. ⌊(I+1)·N/K⌋.
    pub range: Range,
    /// [`fingerprint`] of the scenario, N and S.
    pub fingerprint: String,
    /// The XXH64 of the shard's two other files.
    pub checksums: Checksums,
}

/// The `xxh64:` hashes of a shard's files, each of the whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checksums {
    /// runs.csv.
    #[serde(rename = "runs.csv")]
    pub runs_csv: String,
    /// runs.bin.
    #[serde(rename = "runs.bin")]
    pub runs_bin: String,
}

/// A writer that hashes what it writes.
struct Hashing<W> {
    inner: W,
    hash: Xxh64,
}

impl<W: std::io::Write> std::io::Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// 64-bit FNV-1a of the canonical batch settings, as `fnv1a64:` and 16 hex
/// digits: every scenario setting as `name=<the 16 hex digits of its f64
/// bits>;` in [`ScenarioReport::settings`] order, then `runs=N;seed=S;`,
/// after the tag `adaptid-montecarlo-shard/1;`. FNV-1a (offset basis
/// 0xcbf29ce484222325, prime 0x100000001b3) is written out here: fully
/// specified, stable across Rust releases (std's `DefaultHasher` is not) and
/// without a dependency. It guards against merging shards of different
/// batches by mistake, not against forgery; merge compares the settings
/// themselves too.
pub fn fingerprint(scenario: &ScenarioReport, runs: usize, seed: u64) -> String {
    let mut text = String::from("adaptid-montecarlo-shard/1;");
    for (name, value) in scenario.settings() {
        text += &format!("{name}={:016x};", value.to_bits());
    }
    text += &format!("runs={runs};seed={seed};");
    format!("fnv1a64:{:016x}", fnv1a64(text.as_bytes()))
}

/// 64-bit FNV-1a.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Writes the shard's runs.csv, runs.bin (the [`outcome`] record of each
/// run, which `merge` reads instead of the CSV) and, last, shard.json with
/// both files' checksums; exit code 1 if a run failed.
pub fn write_shard(
    out: &Path,
    scenario: &GyroscopeScenario,
    scenario_file: &str,
    (runs, seed): (usize, u64),
    shard: Shard,
    range: std::ops::Range<usize>,
    results: &[RunResult],
) -> Result<ExitCode, CliError> {
    let reports = reports(results, scenario.t_end);
    let csv_path = out.join("runs.csv");
    let file = std::fs::File::create(&csv_path).map_err(|e| CliError::write(&csv_path, e))?;
    let hashing = Hashing {
        inner: std::io::BufWriter::new(file),
        hash: Xxh64::new(),
    };
    let written = write_rows(hashing, range.start, results, &reports, scenario)
        .map_err(|e| CliError::write(&csv_path, e))?;
    let csv_hash = written.hash.finish();
    let physical = scenario.physical.is_some();
    let mut bin = Vec::with_capacity(results.len() * outcome::record_size(physical));
    for o in outcomes(results, &reports) {
        outcome::encode(o.as_ref(), physical, &mut bin);
    }
    let bin_path = out.join("runs.bin");
    std::fs::write(&bin_path, &bin).map_err(|e| CliError::write(&bin_path, e))?;
    let report = ScenarioReport::from(scenario);
    let file = ShardFile {
        format_version: FORMAT_VERSION,
        command: "montecarlo-shard".into(),
        scenario_file: scenario_file.to_string(),
        fingerprint: fingerprint(&report, runs, seed),
        scenario: report,
        runs,
        seed,
        shard,
        range: Range {
            start: range.start,
            end: range.end,
        },
        checksums: Checksums {
            runs_csv: tag(csv_hash),
            runs_bin: tag(Xxh64::of(&bin)),
        },
    };
    output::write_json(&out.join("shard.json"), &file)?;
    let failed = results.iter().filter(|r| r.is_err()).count();
    println!(
        "montecarlo: shard {}/{} of {runs} runs (seed {seed}): runs {}..{}, {failed} failed; wrote shard.json, runs.csv, runs.bin in {}",
        shard.index,
        shard.count,
        range.start,
        range.end,
        out.display()
    );
    if failed > 0 {
        eprintln!(
            "error: {failed} of {} runs of the shard failed (their errors are in {})",
            range.len(),
            out.join("runs.csv").display()
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn refuse(message: String) -> CliError {
    CliError::Argument {
        name: "merge",
        message,
    }
}

/// Reads and checks one shard.json.
fn read_shard(dir: &Path) -> Result<ShardFile, CliError> {
    let path = dir.join("shard.json");
    let text = std::fs::read_to_string(&path).map_err(|source| CliError::Io {
        path: path.clone(),
        action: "cannot read the shard (is it a folder `montecarlo --shard` wrote?)",
        source,
    })?;
    // The version first: a shard of another version is told so, not that
    // its fields (another version's) are unknown.
    #[derive(Deserialize)]
    struct Version {
        format_version: u32,
    }
    if let Ok(Version { format_version }) = serde_json::from_str::<Version>(&text) {
        if format_version != FORMAT_VERSION {
            return Err(CliError::setting(
                &path,
                "format_version",
                format!("{format_version} is not the version {FORMAT_VERSION} this build reads"),
            ));
        }
    }
    let file: ShardFile = serde_json::from_str(&text)
        .map_err(|e| CliError::setting(&path, "shard.json", e.to_string()))?;
    let expected = fingerprint(&file.scenario, file.runs, file.seed);
    if file.fingerprint != expected {
        return Err(CliError::setting(
            &path,
            "fingerprint",
            format!(
                "{} is not that of its scenario, runs and seed ({expected}): the file was edited",
                file.fingerprint
            ),
        ));
    }
    let (i, k) = (file.shard.index, file.shard.count);
    if k == 0 || i >= k || file.runs == 0 || file.runs as f64 > MAX_RUNS {
        return Err(CliError::setting(
            &path,
            "shard",
            format!("shard {i}/{k} of {} runs is not a shard", file.runs),
        ));
    }
    let range = MonteCarlo::new(file.runs, file.seed).shard(i, k);
    if (file.range.start, file.range.end) != (range.start, range.end) {
        return Err(CliError::setting(
            &path,
            "range",
            format!(
                "{}..{} is not the range {range:?} of shard {i}/{k} of {} runs",
                file.range.start, file.range.end, file.runs
            ),
        ));
    }
    Ok(file)
}

/// The rows of a shard read back: each run with its identifiability report.
type ReadRuns = (Vec<RunResult>, Vec<Option<Identifiability>>);

/// Reads the rows of a shard's runs.csv, which must be its range's, in order.
/// Each row is parsed, its report made and the row written again to be
/// compared with the one read, on the rayon pool (a row depends on nothing
/// else); the first bad row in file order is the one reported. The slow
/// check: `merge` runs it only to locate the fault in a runs.csv whose
/// checksum is not shard.json's.
fn read_runs(
    dir: &Path,
    file: &ShardFile,
    scenario: &GyroscopeScenario,
) -> Result<ReadRuns, CliError> {
    use rayon::prelude::*;
    let path = dir.join("runs.csv");
    let mut reader = csv::Reader::from_path(&path).map_err(|e| CliError::Data {
        path: path.clone(),
        line: 1,
        column: 1,
        message: e.to_string(),
    })?;
    let data = |line: u64, column: usize, message: String| CliError::Data {
        path: path.clone(),
        line,
        column,
        message,
    };
    let header = reader
        .headers()
        .map_err(|e| data(1, 1, e.to_string()))?
        .clone();
    if header
        .iter()
        .ne(columns_of(scenario).iter().map(String::as_str))
    {
        return Err(data(
            1,
            1,
            "the header is not that of `montecarlo`'s runs.csv".into(),
        ));
    }
    let len = file.range.end - file.range.start;
    let mut rows = Vec::with_capacity(len);
    // A row that is not CSV ends the reading; it is reported after the rows
    // before it are checked, so that the first bad row is the one named.
    let mut unreadable = None;
    for (k, row) in reader.records().enumerate() {
        // One row past the range is enough to refuse the file.
        if k > len {
            break;
        }
        match row {
            Ok(row) => rows.push(row),
            Err(e) => {
                unreadable = Some(data(k as u64 + 2, 1, e.to_string()));
                break;
            }
        }
    }
    let read: Vec<Result<(RunResult, Option<Identifiability>), CliError>> = rows
        .par_iter()
        .enumerate()
        .map(|(k, row)| {
            let line = k as u64 + 2;
            let (index, run, report) =
                reread_record(row, scenario).map_err(|(column, m)| data(line, column, m))?;
            let expected = file.range.start + k;
            if index != expected || index >= file.range.end {
                return Err(data(
                    line,
                    1,
                    format!(
                        "run {index} where the shard's range {}..{} has run {expected} (or none)",
                        file.range.start, file.range.end
                    ),
                ));
            }
            Ok((run, report))
        })
        .collect();
    drop(rows);
    let mut runs = Vec::with_capacity(len);
    let mut reports = Vec::with_capacity(len);
    for row in read {
        let (run, report) = row?;
        runs.push(run);
        reports.push(report);
    }
    if let Some(e) = unreadable {
        return Err(e);
    }
    if runs.len() != file.range.end - file.range.start {
        return Err(data(
            runs.len() as u64 + 1,
            1,
            format!(
                "{} rows, the shard's range {}..{} has {}",
                runs.len(),
                file.range.start,
                file.range.end,
                file.range.end - file.range.start
            ),
        ));
    }
    Ok((runs, reports))
}

/// Runs `merge`.
pub fn merge(args: &MergeArgs) -> Result<ExitCode, CliError> {
    // Writing the batch into a shard's folder would overwrite its runs.csv.
    if args.out.join("shard.json").exists() {
        return Err(refuse(format!(
            "--out {} is a shard folder: merge into another one",
            args.out.display()
        )));
    }
    let mut shards: Vec<(&Path, ShardFile)> = Vec::with_capacity(args.shards.len());
    for dir in &args.shards {
        shards.push((dir.as_path(), read_shard(dir)?));
    }
    // One batch: the same scenario, N and S (K may differ: only the ranges matter).
    let (first_dir, first) = (shards[0].0, shards[0].1.clone());
    for (dir, s) in &shards[1..] {
        if s.fingerprint != first.fingerprint
            || s.scenario != first.scenario
            || (s.runs, s.seed) != (first.runs, first.seed)
        {
            return Err(refuse(format!(
                "{} and {} are shards of different batches: {} runs, seed {}, fingerprint {} against {} runs, seed {}, fingerprint {}",
                first_dir.display(),
                dir.display(),
                first.runs,
                first.seed,
                first.fingerprint,
                s.runs,
                s.seed,
                s.fingerprint
            )));
        }
    }
    // The ranges cover 0..N exactly once.
    shards.sort_by_key(|(_, s)| (s.range.start, s.range.end));
    for pair in shards.windows(2) {
        let ((a_dir, a), (b_dir, b)) = (&pair[0], &pair[1]);
        // Two empty ranges (more shards than runs) are different shards.
        if a.shard == b.shard || (a.range == b.range && a.range.start < a.range.end) {
            return Err(refuse(format!(
                "{} and {} are the same shard {}/{} (runs {}..{}): a shard is given twice",
                a_dir.display(),
                b_dir.display(),
                b.shard.index,
                b.shard.count,
                b.range.start,
                b.range.end
            )));
        }
    }
    let mut covered = 0;
    let mut previous: Option<&Path> = None;
    for (dir, s) in &shards {
        if s.range.start > covered {
            return Err(refuse(format!(
                "runs {covered}..{} of the {} are in no shard given (missing between {} and {})",
                s.range.start,
                first.runs,
                previous.map_or("the start".to_string(), |p| p.display().to_string()),
                dir.display()
            )));
        }
        if s.range.start < covered {
            return Err(refuse(format!(
                "{} and {} overlap: runs {}..{} are in both",
                previous.map_or(String::new(), |p| p.display().to_string()),
                dir.display(),
                s.range.start,
                covered.min(s.range.end)
            )));
        }
        covered = s.range.end;
        previous = Some(dir);
    }
    if covered < first.runs {
        return Err(refuse(format!(
            "runs {covered}..{} of the {} are in no shard given (missing after {})",
            first.runs,
            first.runs,
            previous.map_or(String::new(), |p| p.display().to_string())
        )));
    }
    let (_, head) = &shards[0];
    let scenario = head
        .scenario
        .scenario()
        .map_err(|e| CliError::setting(&shards[0].0.join("shard.json"), "scenario", e))?;
    scenario.validate().map_err(|e| {
        CliError::setting(&shards[0].0.join("shard.json"), "scenario", e.to_string())
    })?;
    // Every shard is checked before anything is written; each on its own
    // (in parallel), the first fault in range order reported.
    let header = header_of(&scenario);
    let checked: Vec<Result<Vec<Option<Outcome>>, CliError>> = {
        use rayon::prelude::*;
        shards
            .par_iter()
            .map(|(dir, s)| check_shard(dir, s, &scenario, &header))
            .collect()
    };
    let mut outcomes: Vec<Option<Outcome>> = Vec::with_capacity(first.runs);
    for c in checked {
        outcomes.extend(c?);
    }
    output::create_dir(&args.out)?;
    // runs.csv is the header and the shards' rows, byte for byte: each row is
    // the one the single run writes (the checksum says the shard's are).
    let path = args.out.join("runs.csv");
    let write = |e: std::io::Error| CliError::write(&path, e);
    let mut to = std::fs::File::create(&path).map_err(write)?;
    std::io::Write::write_all(&mut to, &header).map_err(write)?;
    for (dir, _) in &shards {
        use std::io::{Seek, SeekFrom};
        let from_path = dir.join("runs.csv");
        let mut from = std::fs::File::open(&from_path).map_err(|source| CliError::Io {
            path: from_path.clone(),
            action: "cannot read the shard",
            source,
        })?;
        from.seek(SeekFrom::Start(header.len() as u64))
            .map_err(write)?;
        std::io::copy(&mut from, &mut to).map_err(write)?;
    }
    // A write the file system could not keep (a full disk found only at
    // write-back) is an error here, not a short runs.csv and exit code 0.
    to.sync_data().map_err(write)?;
    drop(to);
    let batch = Batch {
        scenario: &scenario,
        scenario_file: head.scenario_file.clone(),
        seed: head.seed,
        threads: None,
    };
    write_summary(&args.out, &batch, &outcomes, args.json)
}

/// Checks a shard's runs.bin and runs.csv against the checksums of its
/// shard.json (and runs.csv's header against the scenario's) and returns
/// the outcomes of its runs. A runs.csv that does not match is read row by
/// row ([`read_runs`]) to name the first row that is not as `montecarlo`
/// writes it.
fn check_shard(
    dir: &Path,
    file: &ShardFile,
    scenario: &GyroscopeScenario,
    header: &[u8],
) -> Result<Vec<Option<Outcome>>, CliError> {
    let physical = scenario.physical.is_some();
    let size = outcome::record_size(physical);
    let len = file.range.end - file.range.start;
    let bin_path = dir.join("runs.bin");
    let bin = std::fs::read(&bin_path).map_err(|source| CliError::Io {
        path: bin_path.clone(),
        action: "cannot read the shard",
        source,
    })?;
    let mismatch = |path: &Path, expected: &str, found: u64| {
        CliError::Data {
        path: path.to_path_buf(),
        line: 1,
        column: 1,
        message: format!(
            "its checksum is {}, not the {expected} of shard.json: the file was changed after the shard was written",
            tag(found)
        ),
    }
    };
    let bin_hash = Xxh64::of(&bin);
    if tag(bin_hash) != file.checksums.runs_bin {
        return Err(mismatch(&bin_path, &file.checksums.runs_bin, bin_hash));
    }
    if bin.len() != len * size {
        return Err(CliError::Data {
            path: bin_path,
            line: 1,
            column: 1,
            message: format!("{} bytes, {len} runs of {size} expected", bin.len()),
        });
    }
    let outcomes = bin
        .chunks(size)
        .enumerate()
        .map(|(k, r)| {
            outcome::decode(r, physical).map_err(|m| CliError::Data {
                path: bin_path.clone(),
                line: 1,
                column: 1,
                message: format!("record {k}: {m}"),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    drop(bin);

    let csv_path = dir.join("runs.csv");
    let io = |source| CliError::Io {
        path: csv_path.clone(),
        action: "cannot read the shard",
        source,
    };
    let mut reader = std::fs::File::open(&csv_path).map_err(io)?;
    let mut hash = Xxh64::new();
    let mut buffer = vec![0u8; 1 << 20];
    let mut start = Vec::with_capacity(header.len());
    loop {
        let n = std::io::Read::read(&mut reader, &mut buffer).map_err(io)?;
        if n == 0 {
            break;
        }
        if start.len() < header.len() {
            let take = (header.len() - start.len()).min(n);
            start.extend_from_slice(&buffer[..take]);
        }
        hash.update(&buffer[..n]);
    }
    let csv_hash = hash.finish();
    if start != header || tag(csv_hash) != file.checksums.runs_csv {
        // Name the row, if one is not as `montecarlo` writes it.
        read_runs(dir, file, scenario)?;
        return Err(mismatch(&csv_path, &file.checksums.runs_csv, csv_hash));
    }
    Ok(outcomes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_matches_the_reference_values() {
        // From the FNV reference test suite.
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn shard_json_reads_back_every_setting_bit_for_bit() {
        // Values from scattered bit patterns: serde_json's default parser can
        // be one ulp off on such values, its `float_roundtrip` one is exact.
        let mut bits = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            bits = bits
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            // Any 52-bit mantissa, exponents 2^-40 .. 2^23.
            let exponent = 1023 - 40 + (bits >> 58);
            f64::from_bits(exponent << 52 | (bits & ((1 << 52) - 1)))
        };
        for _ in 0..200 {
            let mut report = ScenarioReport::from(&GyroscopeScenario::default());
            report.t_end = next();
            report.noise_std = next();
            report.nominal.dxy = next();
            report.p_gain = next();
            let text = serde_json::to_string(&report).unwrap();
            let back: ScenarioReport = serde_json::from_str(&text).unwrap();
            for ((name, a), (_, b)) in report.settings().iter().zip(back.settings()) {
                assert_eq!(a.to_bits(), b.to_bits(), "{name}: {a:e} read back as {b:e}");
            }
        }
    }

    #[test]
    fn the_fingerprint_changes_with_each_setting_runs_and_seed() {
        let scenario = ScenarioReport::from(&GyroscopeScenario::default());
        let base = fingerprint(&scenario, 37, 7);
        assert_eq!(base, fingerprint(&scenario, 37, 7));
        assert_ne!(base, fingerprint(&scenario, 38, 7));
        assert_ne!(base, fingerprint(&scenario, 37, 8));
        let mut other = scenario.clone();
        other.nominal.dxy += 1e-12;
        assert_ne!(base, fingerprint(&other, 37, 7));
        let mut other = scenario;
        other.t_end = 39.0;
        assert_ne!(base, fingerprint(&other, 37, 7));
    }
}
