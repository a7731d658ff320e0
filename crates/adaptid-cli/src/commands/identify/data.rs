//! The data side of `identify`: the checks of `[data]`, the CSV file and its
//! columns, row faults and the `bad_sample` and saturation policies, yielding
//! clean samples with their line numbers.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use indicatif::ProgressBar;

use crate::config::{self, IdentifyConfig, Policy};
use crate::error::CliError;
use crate::model::check_sizes;
use crate::output;

use super::summary::{IdentifySummary, Incident};

/// The columns of the data file the configuration names.
pub struct Columns {
    /// 0-based field of the time.
    pub time: usize,
    /// 0-based fields of the states.
    pub states: Vec<usize>,
    inputs: Vec<usize>,
    width: usize,
}

impl Columns {
    fn find(
        path: &Path,
        header: &csv::StringRecord,
        cfg: &IdentifyConfig,
    ) -> Result<Self, CliError> {
        let line = header.position().map_or(1, |p| p.line());
        let names: Vec<&str> = header.iter().map(str::trim).collect();
        let find = |name: &str| {
            let mut at = names.iter().enumerate().filter(|(_, h)| **h == name);
            let first = at.next().map(|(k, _)| k);
            if let (Some(k), Some((again, _))) = (first, at.next()) {
                // Which of the two is meant cannot be known.
                return Err(CliError::Data {
                    path: path.to_path_buf(),
                    line,
                    column: again + 1,
                    message: format!(
                        "column `{name}` appears twice in the header (fields {} and {})",
                        k + 1,
                        again + 1
                    ),
                });
            }
            first.ok_or_else(|| CliError::MissingColumn {
                path: path.to_path_buf(),
                line,
                name: name.to_string(),
                header: names.join(", "),
            })
        };
        Ok(Self {
            time: find(&cfg.data.time)?,
            states: cfg
                .data
                .states
                .iter()
                .map(|s| find(s))
                .collect::<Result<_, _>>()?,
            inputs: cfg
                .data
                .inputs
                .iter()
                .map(|s| find(s))
                .collect::<Result<_, _>>()?,
            width: names.len(),
        })
    }
}

/// Refuses a column named twice in `[data]`: twice in `states` or in `inputs`,
/// in both, or also as the time column. Each column is one quantity: a state
/// listed twice, or the time taken as a state, would identify a plant that is
/// not the one recorded, without any error.
fn check_distinct(path: &Path, cfg: &IdentifyConfig) -> Result<(), CliError> {
    let d = &cfg.data;
    // (name, key, entry) in the order time, states, inputs: the later one is at fault.
    let mut seen: Vec<(&str, &str, usize)> = vec![(d.time.as_str(), "data.time", 0)];
    for (key, list) in [("data.states", &d.states), ("data.inputs", &d.inputs)] {
        for (i, name) in list.iter().enumerate() {
            if let Some(&(_, first, j)) = seen.iter().find(|s| s.0 == name) {
                let message = match first {
                    "data.time" => format!("column `{name}` is also the time column (`data.time`)"),
                    _ if first == key => {
                        format!("column `{name}` is listed twice (entries {j} and {i})")
                    }
                    _ => format!("column `{name}` is also a state (`{first}[{j}]`)"),
                };
                return Err(CliError::setting(path, format!("{key}[{i}]"), message));
            }
            seen.push((name, key, i));
        }
    }
    Ok(())
}

/// The saturation check of `[data]`, validated, before the header is read.
pub struct Clipping<'a> {
    spec: &'a config::SaturationSpec,
    /// (is a state, index in x or u, name) of each checked column.
    wanted: Vec<(bool, usize, String)>,
}

impl<'a> Clipping<'a> {
    fn new(path: &Path, cfg: &'a IdentifyConfig) -> Result<Option<Self>, CliError> {
        let Some(spec) = &cfg.data.saturation else {
            return Ok(None);
        };
        if !(spec.limit.is_finite() && spec.limit > 0.0) {
            return Err(CliError::setting(
                path,
                "data.saturation.limit",
                format!("must be finite and > 0, got {}", spec.limit),
            ));
        }
        let all: Vec<(bool, usize, String)> = (cfg.data.states.iter().enumerate())
            .map(|(i, s)| (true, i, s.clone()))
            .chain(
                cfg.data
                    .inputs
                    .iter()
                    .enumerate()
                    .map(|(i, s)| (false, i, s.clone())),
            )
            .collect();
        let wanted = match &spec.columns {
            None => all,
            Some(names) => names
                .iter()
                .map(|name| {
                    all.iter().find(|c| &c.2 == name).cloned().ok_or_else(|| {
                        CliError::setting(
                            path,
                            "data.saturation.columns",
                            format!("`{name}` is not one of the state or input columns"),
                        )
                    })
                })
                .collect::<Result<_, _>>()?,
        };
        Ok(Some(Self { spec, wanted }))
    }

    fn locate(self, cols: &Columns) -> ClipCheck {
        ClipCheck {
            limit: self.spec.limit,
            policy: self.spec.policy,
            checks: self
                .wanted
                .into_iter()
                .map(|(state, index, name)| Clipped {
                    state,
                    index,
                    column: if state {
                        cols.states[index]
                    } else {
                        cols.inputs[index]
                    },
                    name,
                })
                .collect(),
        }
    }
}

/// The saturation check with its columns located in the data file.
struct ClipCheck {
    limit: f64,
    policy: Policy,
    checks: Vec<Clipped>,
}

/// One checked column.
struct Clipped {
    state: bool,
    index: usize,
    /// 0-based field of the data file.
    column: usize,
    name: String,
}

impl Clipped {
    fn value(&self, x: &[f64], u: &[f64]) -> f64 {
        if self.state {
            x[self.index]
        } else {
            u[self.index]
        }
    }

    fn hold(&self, x: &mut [f64], u: &mut [f64], prev: &Sample) {
        if self.state {
            x[self.index] = prev.x[self.index];
        } else {
            u[self.index] = prev.u[self.index];
        }
    }
}

/// A sample with its line number.
#[derive(Debug, Clone)]
pub struct Sample {
    /// 1-based line of the data file.
    pub line: u64,
    /// The time.
    pub t: f64,
    /// The states.
    pub x: Vec<f64>,
    /// The inputs.
    pub u: Vec<f64>,
    /// The states repeated from the last used sample by a `hold` policy
    /// (bad value, saturation, outlier): the bootstrap's replicates repeat
    /// theirs too.
    pub held: Vec<usize>,
}

/// A row's time, states and inputs, and the states a `hold` policy repeated.
type Values = (f64, Vec<f64>, Vec<f64>, Vec<usize>);

/// A value that could not be used, located by field.
struct Fault {
    column: usize,
    message: String,
}

/// Parses field `k` (0-based) of `record`.
fn field(record: &csv::StringRecord, k: usize, name: &str) -> Result<f64, Fault> {
    let column = k + 1;
    let raw = record.get(k).unwrap_or("").trim();
    let v: f64 = raw.parse().map_err(|_| Fault {
        column,
        message: format!("column `{name}`: `{raw}` is not a number"),
    })?;
    if !v.is_finite() {
        return Err(Fault {
            column,
            message: format!("column `{name}`: value `{raw}` is not finite"),
        });
    }
    Ok(v)
}

/// The checks of `[data]` made before anything is read: the sizes, distinct
/// columns, `max_gap`, and the saturation check (returned, to be located in
/// the data file).
pub fn check_settings<'a>(
    config_path: &Path,
    cfg: &'a IdentifyConfig,
) -> Result<Option<Clipping<'a>>, CliError> {
    let (n, m) = (cfg.data.states.len(), cfg.data.inputs.len());
    check_sizes(config_path, "data", n, m)?;
    check_distinct(config_path, cfg)?;
    if let Some(g) = cfg.data.max_gap {
        if !(g.is_finite() && g > 0.0) {
            return Err(CliError::setting(
                config_path,
                "data.max_gap",
                "must be finite and > 0",
            ));
        }
    }
    Clipping::new(config_path, cfg)
}

/// A [`csv::Error`] of the data file at `path` as a located [`CliError::Data`].
fn csv_error(path: &Path, e: &csv::Error) -> CliError {
    let line = e.position().map_or(1, |p| p.line());
    let (column, message) = match e.kind() {
        csv::ErrorKind::Utf8 { err, .. } => (
            err.field() + 1,
            format!(
                "malformed row: field {} is not valid UTF-8 text",
                err.field() + 1
            ),
        ),
        _ => (1, format!("malformed data: {e}")),
    };
    CliError::Data {
        path: path.to_path_buf(),
        line,
        column,
        message,
    }
}

/// What the next row of the data file gave.
pub enum Next {
    /// A clean sample (or one whose faults were held).
    Sample(Sample),
    /// A row the policies stopped the run at (its line, if known), and why.
    Stop(Option<u64>, CliError),
    /// The end of the file.
    End,
}

/// A row parsed: the time, the values (faulty ones held or NaN) and the
/// faults of the row other than the time's.
struct Parsed {
    t: Result<f64, Fault>,
    x: Vec<f64>,
    u: Vec<f64>,
    faults: Vec<Fault>,
}

/// The data file being read, its columns located, row by row.
pub struct DataFile<'a> {
    path: &'a Path,
    cfg: &'a IdentifyConfig,
    reader: csv::Reader<BufReader<File>>,
    /// The columns the configuration names.
    pub cols: Columns,
    clipping: Option<ClipCheck>,
    record: csv::StringRecord,
    bar: ProgressBar,
}

impl<'a> DataFile<'a> {
    /// Opens the data file, reads its header and locates the columns of `cfg`
    /// and of the saturation check.
    pub fn open(
        path: &'a Path,
        cfg: &'a IdentifyConfig,
        clipping: Option<Clipping<'_>>,
    ) -> Result<Self, CliError> {
        let file = File::open(path).map_err(|source| CliError::Io {
            path: path.to_path_buf(),
            action: "cannot read",
            source,
        })?;
        let size = file.metadata().map(|m| m.len()).unwrap_or(0);
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .from_reader(BufReader::new(file));
        let header = reader.headers().map_err(|e| csv_error(path, &e))?.clone();
        let cols = Columns::find(path, &header, cfg)?;
        let clipping = clipping.map(|c| c.locate(&cols));
        Ok(Self {
            path,
            cfg,
            reader,
            cols,
            clipping,
            record: csv::StringRecord::new(),
            bar: output::progress_bar(size, 20_000_000, "identify"),
        })
    }

    /// Clears the progress bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }

    /// Reads rows up to the next usable sample, counting them and the rows
    /// skipped, held or saturated in `summary`; `last` is the last sample used,
    /// whose values `hold` repeats.
    pub fn next_sample(&mut self, last: Option<&Sample>, summary: &mut IdentifySummary) -> Next {
        loop {
            match self.reader.read_record(&mut self.record) {
                Ok(true) => {}
                Ok(false) => return Next::End,
                Err(e) => {
                    // Unreadable bytes (not UTF-8, a broken quote): a malformed row.
                    let err = csv_error(self.path, &e);
                    let line = e.position().map(|p| p.line());
                    summary.rows_read += 1;
                    if self.cfg.data.bad_sample == Policy::Stop || line.is_none() {
                        return Next::Stop(line, err);
                    }
                    eprintln!("warning: {err} (skipped)");
                    summary.skipped.push(Incident {
                        line: line.unwrap_or(0),
                        column: 1,
                        message: e.to_string(),
                    });
                    continue;
                }
            }
            summary.rows_read += 1;
            let line = self.record.position().map_or(0, |p| p.line());
            if summary.rows_read % 4096 == 0 {
                self.bar
                    .set_position(self.record.position().map_or(0, |p| p.byte()));
            }
            let parsed = self.parse(last);
            let (t, mut x, mut u, mut held) =
                match self.bad_sample(line, parsed, last.is_some(), summary) {
                    Verdict::Use(values) => values,
                    Verdict::Skip => continue,
                    Verdict::Stop(err) => return Next::Stop(Some(line), err),
                };
            match self.saturation(line, &mut x, &mut u, last, summary) {
                Verdict::Use(clipped) => held.extend(clipped),
                Verdict::Skip => continue,
                Verdict::Stop(err) => return Next::Stop(Some(line), err),
            }
            held.sort_unstable();
            held.dedup();
            return Next::Sample(Sample {
                line,
                t,
                x,
                u,
                held,
            });
        }
    }

    /// Parses the current row; collects every fault so that `hold` can repair them.
    fn parse(&self, last: Option<&Sample>) -> Parsed {
        let (record, cols, d) = (&self.record, &self.cols, &self.cfg.data);
        let mut faults = Vec::new();
        if record.len() != cols.width {
            faults.push(Fault {
                column: record.len().min(cols.width) + 1,
                message: format!(
                    "malformed row: {} fields, the header has {}",
                    record.len(),
                    cols.width
                ),
            });
        }
        let t = field(record, cols.time, &d.time);
        let x = values(
            record,
            &cols.states,
            &d.states,
            last.map(|s| s.x.as_slice()),
            &mut faults,
        );
        let u = values(
            record,
            &cols.inputs,
            &d.inputs,
            last.map(|s| s.u.as_slice()),
            &mut faults,
        );
        let t = match t {
            Ok(t) => match last {
                Some(prev) if t <= prev.t => Err(Fault {
                    column: cols.time + 1,
                    message: format!(
                        "column `{}`: time {t} does not increase (the previous sample is at {})",
                        d.time, prev.t
                    ),
                }),
                _ => Ok(t),
            },
            Err(f) => Err(f),
        };
        Parsed { t, x, u, faults }
    }

    /// The `bad_sample` policy on a parsed row: its time and values if it is
    /// clean or its faults are held.
    fn bad_sample(
        &self,
        line: u64,
        parsed: Parsed,
        has_last: bool,
        summary: &mut IdentifySummary,
    ) -> Verdict<Values> {
        let Parsed { t, x, u, faults } = parsed;
        let time_fault = t.as_ref().err();
        // The malformed-row fault goes first: it explains the others.
        let Some(first) = faults.first().or(time_fault) else {
            return Verdict::Use((t.unwrap_or(f64::NAN), x, u, Vec::new()));
        };
        let incident = Incident {
            line,
            column: first.column,
            message: first.message.clone(),
        };
        let err = CliError::Data {
            path: self.path.to_path_buf(),
            line,
            column: first.column,
            message: first.message.clone(),
        };
        let policy = self.cfg.data.bad_sample;
        // A bad time cannot be held, nor can values before the first good sample.
        let holdable = policy == Policy::Hold
            && time_fault.is_none()
            && has_last
            && self.record.len() == self.cols.width;
        match policy {
            Policy::Stop => Verdict::Stop(err),
            _ if holdable => {
                eprintln!("warning: {err} (holding the last value)");
                summary.held.push(incident);
                // The held states: the faults in state columns (fields are 1-based).
                let held = faults
                    .iter()
                    .filter_map(|f| self.cols.states.iter().position(|&c| c + 1 == f.column))
                    .collect();
                Verdict::Use((t.unwrap_or(f64::NAN), x, u, held))
            }
            _ => {
                eprintln!("warning: {err} (skipped)");
                summary.skipped.push(incident);
                Verdict::Skip
            }
        }
    }

    /// The saturation check of `[data]` on a row's values, with its policy:
    /// `hold` repeats the clipped values of `last`.
    fn saturation(
        &self,
        line: u64,
        x: &mut [f64],
        u: &mut [f64],
        last: Option<&Sample>,
        summary: &mut IdentifySummary,
    ) -> Verdict<Vec<usize>> {
        let Some(clip) = &self.clipping else {
            return Verdict::Use(Vec::new());
        };
        let hits: Vec<&Clipped> = clip
            .checks
            .iter()
            .filter(|c| c.value(x, u).abs() >= clip.limit)
            .collect();
        let Some(first) = hits.first() else {
            return Verdict::Use(Vec::new());
        };
        let message = format!(
            "column `{}`: value {} is at the saturation limit {} ({} clipped value{} in this row)",
            first.name,
            first.value(x, u),
            clip.limit,
            hits.len(),
            if hits.len() == 1 { "" } else { "s" }
        );
        let err = CliError::Data {
            path: self.path.to_path_buf(),
            line,
            column: first.column + 1,
            message: message.clone(),
        };
        summary.saturated.push(Incident {
            line,
            column: first.column + 1,
            message,
        });
        match (clip.policy, last) {
            (Policy::Stop, _) => Verdict::Stop(err),
            (Policy::Hold, Some(prev)) => {
                eprintln!("warning: {err} (holding the last value)");
                for c in &hits {
                    c.hold(x, u, prev);
                }
                Verdict::Use(hits.iter().filter(|c| c.state).map(|c| c.index).collect())
            }
            _ => {
                eprintln!("warning: {err} (skipped)");
                Verdict::Skip
            }
        }
    }
}

/// What a policy made of a row.
enum Verdict<T> {
    /// The row goes on, with these values.
    Use(T),
    /// The row is dropped.
    Skip,
    /// The run stops at the row.
    Stop(CliError),
}

/// The values of the fields `idx` (named `names`) of `record`; a faulty one is
/// added to `faults` and replaced by its `held` value, or NaN.
fn values(
    record: &csv::StringRecord,
    idx: &[usize],
    names: &[String],
    held: Option<&[f64]>,
    faults: &mut Vec<Fault>,
) -> Vec<f64> {
    idx.iter()
        .zip(names)
        .enumerate()
        .map(|(i, (&k, name))| match field(record, k, name) {
            Ok(v) => v,
            Err(f) => {
                faults.push(f);
                held.map_or(f64::NAN, |h| h[i])
            }
        })
        .collect()
}
