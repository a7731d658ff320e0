//! The data side of `identify`: the checks of `[data]`, the CSV file and its
//! columns, row faults and the `bad_sample` and saturation policies, yielding
//! clean samples with their line numbers.
//!
//! The file is read and its numbers parsed on a thread of its own, in batches
//! of rows, while the caller advances the identifier on the samples before:
//! the reading costs about as much as the identification, and on two cores
//! the run then takes the longer of the two rather than their sum. What
//! depends on the samples used so far (the time's increase, the `hold`
//! policies, saturation) is decided on the caller's side, in file order, so
//! the samples, warnings and incidents are those of a sequential read.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

use indicatif::ProgressBar;

use crate::config::{self, IdentifyConfig, Policy};
use crate::error::CliError;
use crate::model::check_sizes;
use crate::output;

use super::summary::{IdentifySummary, Incident};

/// The columns of the data file the configuration names.
#[derive(Debug, Clone)]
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
    /// The state (`true`) or input it is, and its index there: what `hold` repeats.
    slot: Option<(bool, usize)>,
}

/// Parses field `k` (0-based) of `record`.
///
/// The fields are bytes: only the ones used are read, so bytes that are not
/// UTF-8 text are a fault of their field, located by column and handled by
/// `bad_sample` as any other, and such bytes in a column the configuration
/// does not name do not stop the run.
/// The number is parsed by `fast-float2` (the same f64 as `str::parse`, the
/// correctly rounded one, in about three quarters of the time).
fn field(record: &csv::ByteRecord, k: usize, name: &str) -> Result<f64, Fault> {
    let column = k + 1;
    let raw = record.get(k).unwrap_or(b"").trim_ascii();
    let fault = |message| Fault {
        column,
        message,
        slot: None,
    };
    let v = match fast_float2::parse::<f64, _>(raw) {
        Ok(v) => v,
        Err(_) => slow_parse(raw, name).map_err(fault)?,
    };
    if !v.is_finite() {
        return Err(fault(format!(
            "column `{name}`: value `{}` is not finite",
            String::from_utf8_lossy(raw)
        )));
    }
    Ok(v)
}

/// A field the fast parse refused, by `str::parse` after a trim of any white
/// space (a no-break space or U+0085 around the number, which `trim_ascii`
/// leaves), so that what was read before is read still; the message of
/// column `name` otherwise.
fn slow_parse(raw: &[u8], name: &str) -> Result<f64, String> {
    match std::str::from_utf8(raw) {
        Ok(text) => text
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("column `{name}`: `{text}` is not a number")),
        Err(_) => Err(format!(
            "column `{name}`: `{}` is not valid UTF-8 text",
            raw.escape_ascii()
        )),
    }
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

/// A [`csv::Error`] of the data file at `path` as a located [`CliError::Data`],
/// its line number raised by `line_offset` (see [`Layout`]).
fn csv_error(path: &Path, e: &csv::Error, line_offset: u64) -> CliError {
    let line = e.position().map_or(1, |p| p.line() + line_offset);
    let (column, message) = match e.kind() {
        // The header only: the records are read as bytes.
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
    /// Whether the row has as many fields as the header.
    full: bool,
    /// Empty: the states a `hold` policy repeats go here.
    held: Vec<usize>,
}

/// What the reading thread found in a record besides its values: the time,
/// the faults, whether it has the header's width. The time's fault is
/// boxed: it is rare, and a record then fills one cache line, which the
/// identifier's thread reads after the reading thread wrote it.
struct Head {
    t: Result<f64, Box<Fault>>,
    faults: Vec<Fault>,
    full: bool,
}

/// A row as the reading thread left it: a record's fields parsed, faulty
/// values NaN, nothing yet decided that depends on the samples before it.
enum RawRow {
    /// A record: its 1-based line, the byte it starts at, and what it holds
    /// besides its n + m values (which are in [`Batch::values`]).
    Record { line: u64, byte: u64, head: Head },
    /// Bytes the CSV reader could not read (a broken quote; bytes that are not
    /// UTF-8 are a fault of their field, [`field`]).
    /// Boxed: a rare row, and every row is moved at the size of the largest.
    Malformed(Box<Malformed>),
    /// The end of the file.
    End,
}

/// A row the CSV reader could not read, at this line if known, with the
/// reader's own message.
struct Malformed {
    line: Option<u64>,
    err: CliError,
    message: String,
}

/// Rows from the reading thread, with the values of their records in one
/// buffer (n + m a record, states then inputs): no allocation a row.
struct Batch {
    rows: Vec<RawRow>,
    values: Vec<f64>,
}

impl Batch {
    /// Room for a full batch of records of `width` values.
    fn empty(width: usize) -> Self {
        Self {
            rows: Vec::with_capacity(BATCH),
            values: Vec::with_capacity(BATCH * width),
        }
    }
}

/// Rows sent from the reading thread at a time: enough to make the cost of
/// the channel negligible, few enough that the identifier starts at once.
const BATCH: usize = 512;
/// Batches in flight: the reading thread is at most this far ahead.
const BATCHES_AHEAD: usize = 8;
/// Bytes the CSV reader asks the source for at a time: about 500 rows of
/// the usual width, so that a batch is usually full before it is handed over.
const READ_CHUNK: usize = 1 << 16;

/// The data file's bytes for the reading thread. Before each read from the
/// source it hands the rows parsed so far to the identifier: a row never
/// waits behind a read that may block (a live pipe that is quiet), and a
/// closed channel (the run stopped) reads as the end of the file.
struct HandOver<R> {
    inner: R,
    /// The rows parsed since the last hand-over.
    batch: Batch,
    /// The channel, once the reading thread owns the reader (the header is
    /// read before, on the caller's thread).
    tx: Option<SyncSender<Batch>>,
    closed: bool,
    /// n + m, the values a record.
    width: usize,
}

impl<R> HandOver<R> {
    fn new(inner: R, width: usize) -> Self {
        Self {
            inner,
            batch: Batch::empty(width),
            tx: None,
            closed: false,
            width,
        }
    }

    /// Sends the rows parsed so far, if any; `false` once the channel is closed.
    fn hand_over(&mut self) -> bool {
        if self.closed || self.batch.rows.is_empty() {
            return !self.closed;
        }
        let batch = std::mem::replace(&mut self.batch, Batch::empty(self.width));
        if let Some(tx) = &self.tx {
            self.closed = tx.send(batch).is_err();
        }
        !self.closed
    }
}

impl<R: std::io::Read> std::io::Read for HandOver<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if !self.hand_over() {
            return Ok(0);
        }
        self.inner.read(buf)
    }
}

/// What the reading thread needs to parse a record: the columns and their names.
struct Layout {
    path: PathBuf,
    cols: Columns,
    time: String,
    states: Vec<String>,
    inputs: Vec<String>,
    /// Added to csv's line numbers: 1 for a file whose lines end in CR LF.
    /// csv counts a line at its LF, and the position of a record is taken
    /// before the LF that ended the line before it is read, so for such a
    /// file it is one line short (blank lines in it are not counted).
    line_offset: u64,
}

impl Layout {
    /// Parses `record`'s fields, its values onto `out`; collects every fault,
    /// so that `hold` can repair them.
    fn parse(&self, record: &csv::ByteRecord, out: &mut Vec<f64>) -> Head {
        let cols = &self.cols;
        let mut faults = Vec::new();
        let full = record.len() == cols.width;
        if !full {
            faults.push(Fault {
                column: record.len().min(cols.width) + 1,
                message: format!(
                    "malformed row: {} fields, the header has {}",
                    record.len(),
                    cols.width
                ),
                slot: None,
            });
        }
        let t = field(record, cols.time, &self.time);
        values(record, &cols.states, &self.states, true, &mut faults, out);
        values(record, &cols.inputs, &self.inputs, false, &mut faults, out);
        Head {
            t: t.map_err(Box::new),
            faults,
            full,
        }
    }

    /// Reads the records after the header, sending them in batches (full,
    /// or before a read from the source), until the end of the file, an
    /// error the run cannot go past, or a closed channel (the run stopped).
    fn read(&self, mut reader: csv::Reader<HandOver<File>>, tx: SyncSender<Batch>) {
        reader.get_mut().tx = Some(tx);
        let mut record = csv::ByteRecord::new();
        loop {
            let (row, last) = match reader.read_byte_record(&mut record) {
                Ok(true) => {
                    let position = record.position();
                    let row = RawRow::Record {
                        line: position.map_or(0, |p| p.line() + self.line_offset),
                        byte: position.map_or(0, |p| p.byte()),
                        head: self.parse(&record, &mut reader.get_mut().batch.values),
                    };
                    (row, false)
                }
                Ok(false) => (RawRow::End, true),
                Err(e) => {
                    let line = e.position().map(|p| p.line() + self.line_offset);
                    let row = RawRow::Malformed(Box::new(Malformed {
                        line,
                        err: csv_error(&self.path, &e, self.line_offset),
                        message: e.to_string(),
                    }));
                    // Without a line the error is not a row's: the run stops at it.
                    (row, line.is_none())
                }
            };
            let source = reader.get_mut();
            source.batch.rows.push(row);
            // A full batch goes now; a partial one before the next read.
            let due = last || source.batch.rows.len() == BATCH;
            if due && (!source.hand_over() || last) {
                return;
            }
        }
    }
}

/// The data file being read, its columns located, row by row.
pub struct DataFile<'a> {
    path: &'a Path,
    cfg: &'a IdentifyConfig,
    /// The columns the configuration names.
    pub cols: Columns,
    clipping: Option<ClipCheck>,
    /// The rows of the batch being used, its values and the next value's
    /// index, and the channel the next batch comes by.
    rows: std::vec::IntoIter<RawRow>,
    values: Vec<f64>,
    at: usize,
    ///
    /// Dropping the file closes the channel, which ends the reading thread
    /// at its next hand-over. It is not waited for: on a pipe that stays open
    /// (a live stream) that may be long in coming, and nothing it does after
    /// the run stopped matters.
    incoming: Receiver<Batch>,
    /// Samples the caller is done with, whose buffers the next take.
    spare: Vec<Sample>,
    /// Whether the end of the file was reached.
    ended: bool,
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
        let width = cfg.data.states.len() + cfg.data.inputs.len();
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .buffer_capacity(READ_CHUNK)
            .from_reader(HandOver::new(file, width));
        let header = reader
            .headers()
            .map_err(|e| csv_error(path, &e, 0))?
            .clone();
        // After a header ended by LF, csv's position is on the next line;
        // after one ended by CR (LF still to come) it is on the header's.
        let header_line = header.position().map_or(1, |p| p.line());
        let line_offset = u64::from(reader.position().line() == header_line);
        let cols = Columns::find(path, &header, cfg)?;
        let clipping = clipping.map(|c| c.locate(&cols));
        let layout = Layout {
            path: path.to_path_buf(),
            cols: cols.clone(),
            time: cfg.data.time.clone(),
            states: cfg.data.states.clone(),
            inputs: cfg.data.inputs.clone(),
            line_offset,
        };
        let (tx, rx) = sync_channel(BATCHES_AHEAD);
        std::thread::Builder::new()
            .name("adaptid-read".into())
            .spawn(move || layout.read(reader, tx))
            .map_err(|source| CliError::Io {
                path: path.to_path_buf(),
                action: "cannot start reading",
                source,
            })?;
        Ok(Self {
            path,
            cfg,
            cols,
            clipping,
            rows: Vec::new().into_iter(),
            values: Vec::new(),
            at: 0,
            incoming: rx,
            spare: Vec::new(),
            ended: false,
            bar: output::progress_bar(size, 20_000_000, "identify"),
        })
    }

    /// The next row from the reading thread.
    ///
    /// # Errors
    ///
    /// When the thread stopped before the end of the file (it panicked).
    fn next_raw(&mut self) -> Result<RawRow, CliError> {
        loop {
            if let Some(row) = self.rows.next() {
                return Ok(row);
            }
            match self.incoming.recv().ok() {
                Some(batch) => {
                    self.rows = batch.rows.into_iter();
                    self.values = batch.values;
                    self.at = 0;
                }
                None => {
                    return Err(CliError::Io {
                        path: self.path.to_path_buf(),
                        action: "cannot read",
                        source: std::io::Error::other("the reading thread stopped"),
                    })
                }
            }
        }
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
            if self.ended {
                return Next::End;
            }
            let (line, byte, head) = match self.next_raw() {
                Ok(RawRow::Record { line, byte, head }) => (line, byte, head),
                Ok(RawRow::End) => {
                    self.ended = true;
                    return Next::End;
                }
                Ok(RawRow::Malformed(row)) => {
                    let Malformed { line, err, message } = *row;
                    summary.rows_read += 1;
                    if self.cfg.data.bad_sample == Policy::Stop || line.is_none() {
                        return Next::Stop(line, err);
                    }
                    eprintln!("warning: {err} (skipped)");
                    summary.skipped.push(Incident {
                        line: line.unwrap_or(0),
                        column: 1,
                        message,
                    });
                    continue;
                }
                Err(err) => return Next::Stop(None, err),
            };
            summary.rows_read += 1;
            if summary.rows_read % 4096 == 0 {
                self.bar.set_position(byte);
            }
            let parsed = self.take_values(head);
            let parsed = self.against(parsed, last);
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

    /// Gives back a sample the caller is done with: the next samples reuse its buffers.
    pub fn recycle(&mut self, sample: Sample) {
        if self.spare.len() < 4 {
            self.spare.push(sample);
        }
    }

    /// The record `head` with its values, the next n + m of the batch, in
    /// the buffers of a recycled sample if there is one.
    fn take_values(&mut self, head: Head) -> Parsed {
        let (n, m) = (self.cols.states.len(), self.cols.inputs.len());
        let (mut x, mut u, mut held) = match self.spare.pop() {
            Some(s) => (s.x, s.u, s.held),
            None => (Vec::with_capacity(n), Vec::with_capacity(m), Vec::new()),
        };
        let values = &self.values[self.at..self.at + n + m];
        self.at += n + m;
        x.clear();
        x.extend_from_slice(&values[..n]);
        u.clear();
        u.extend_from_slice(&values[n..]);
        held.clear();
        Parsed {
            t: head.t.map_err(|fault| *fault),
            x,
            u,
            faults: head.faults,
            full: head.full,
            held,
        }
    }

    /// A parsed row against the last sample used: its time must come after
    /// that sample's, and a faulty value takes that sample's, for `hold`.
    fn against(&self, mut parsed: Parsed, last: Option<&Sample>) -> Parsed {
        let Some(prev) = last else {
            return parsed;
        };
        for f in &parsed.faults {
            match f.slot {
                Some((true, i)) => parsed.x[i] = prev.x[i],
                Some((false, i)) => parsed.u[i] = prev.u[i],
                None => {}
            }
        }
        if let Ok(t) = parsed.t {
            if t <= prev.t {
                parsed.t = Err(Fault {
                    column: self.cols.time + 1,
                    message: format!(
                        "column `{}`: time {t} does not increase (the previous sample is at {})",
                        self.cfg.data.time, prev.t
                    ),
                    slot: None,
                });
            }
        }
        parsed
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
        let Parsed {
            t,
            x,
            u,
            faults,
            full,
            mut held,
        } = parsed;
        let time_fault = t.as_ref().err();
        // The malformed-row fault goes first: it explains the others.
        let Some(first) = faults.first().or(time_fault) else {
            return Verdict::Use((t.unwrap_or(f64::NAN), x, u, held));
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
        let holdable = policy == Policy::Hold && time_fault.is_none() && has_last && full;
        match policy {
            Policy::Stop => Verdict::Stop(err),
            _ if holdable => {
                eprintln!("warning: {err} (holding the last value)");
                summary.held.push(incident);
                // The held states: the faults in state columns.
                held.extend(faults.iter().filter_map(|f| match f.slot {
                    Some((true, i)) => Some(i),
                    _ => None,
                }));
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

/// The values of the fields `idx` (named `names`, states if `state`) of
/// `record`, onto `out`; a faulty one is added to `faults` and left NaN, for
/// [`DataFile`] to replace by its held value.
fn values(
    record: &csv::ByteRecord,
    idx: &[usize],
    names: &[String],
    state: bool,
    faults: &mut Vec<Fault>,
    out: &mut Vec<f64>,
) {
    out.extend(idx.iter().zip(names).enumerate().map(|(i, (&k, name))| {
        match field(record, k, name) {
            Ok(v) => v,
            Err(f) => {
                faults.push(Fault {
                    slot: Some((state, i)),
                    ..f
                });
                f64::NAN
            }
        }
    }));
}
