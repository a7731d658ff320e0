//! `adaptid identify DATA.csv --config ID.toml`: the online identifier run
//! sample by sample over recorded data. This module owns the command: its
//! arguments, the checks of the configuration, and the run that reads the
//! samples ([`data`]) and advances the identifier over them ([`advance`]).

mod advance;
pub(crate) mod bootstrap;
mod checks;
// `validate` reads data files with the same columns and row policies.
pub(crate) mod data;
mod screen;
pub(crate) mod summary;
mod trust;

use std::path::{Path, PathBuf};

use clap::Args;

use adaptid_core::outlier::GROSS_THRESHOLD;

use crate::confidence::{BootstrapModel, ConfidencePlan, GateModel};
use crate::config::{self, IdentifyConfig, Policy};
use crate::error::CliError;
use crate::model::{BaseLaw, IdentifierModel, ParModel, WeightModel};
use crate::model_file::{self, ModelFile};
use crate::output;
use crate::sized::{self, Innovation, Online, Row};

use advance::{Flow, Identification, Settings};
use data::{Clipping, DataFile, Next, Sample};
use summary::IdentifySummary;

/// Options of `identify`.
#[derive(Debug, Clone, Args)]
pub struct IdentifyArgs {
    /// The recorded data: a CSV file with a header row.
    pub data: PathBuf,
    /// The identification setup (TOML): columns, parameterisation, law, policies.
    #[arg(long)]
    pub config: PathBuf,
    /// Output folder for estimates.csv, summary.json, model.json and the SVG figures.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Print the summary as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Also write the model's zero-order-hold form at sample time DT in model.json.
    #[arg(long, value_name = "DT")]
    pub discrete: Option<f64>,
}

/// Everything `identify` produced, written whether or not it completed.
pub struct IdentifyOutcome {
    /// The summary.
    pub summary: IdentifySummary,
    /// The recorded rows.
    pub rows: Vec<Row>,
    /// The standard errors at each row, when the run has intervals.
    pub sd_rows: Option<Vec<Option<Vec<f64>>>>,
    /// The intervals' half-widths at each row, when the run has intervals.
    pub half_rows: Option<Vec<Option<Vec<f64>>>>,
    /// The gated parameter's name and its reported value at each row.
    pub gated_rows: Option<(String, Vec<f64>)>,
    /// The error that stopped the run, if one did.
    pub error: Option<CliError>,
}

/// Runs `identify` and writes its files; the returned exit code is 0 when every
/// row was handled by its policy and the identifier was advanced at least once.
pub fn identify(args: &IdentifyArgs) -> Result<std::process::ExitCode, CliError> {
    model_file::check_discrete(args.discrete)?;
    let cfg: IdentifyConfig = config::load(&args.config)?;
    let mut outcome = run(&args.data, &args.config, &cfg)?;
    output::create_dir(&args.out)?;
    let states: Vec<String> = cfg.data.states.clone();
    // The figures are drawn on a second thread while the estimates and the
    // summaries are written: the reading thread is done by now, and the two
    // take about as long (a few percent of a long run). The estimates are
    // written whatever the figures do, and their error comes first.
    let plot = || {
        output::plot_run(
            &args.out,
            &outcome.summary.names,
            &states,
            &outcome.rows,
            None,
            outcome.half_rows.as_deref(),
        )
    };
    let (written, figures) = std::thread::scope(|scope| {
        // A thread that cannot be started (a process limit) leaves the
        // figures to this one, after the files.
        let drawing = std::thread::Builder::new().spawn_scoped(scope, plot);
        let written = write_files(args, &cfg, &states, &outcome);
        let figures = match drawing {
            Ok(handle) => handle
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
            Err(_) => plot(),
        };
        (written, figures)
    });
    if let Some(err) = written? {
        // The run itself is whole: its files stay, the exit code says what failed.
        outcome.error.get_or_insert(err);
    }
    let figures = figures?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&outcome.summary)
                .map_err(|e| CliError::write(Path::new("stdout"), e))?
        );
    } else {
        let no_estimate = matches!(outcome.error, Some(CliError::NoEstimate { .. }));
        summary::print_report(&outcome.summary, &args.out, &figures, no_estimate);
    }
    match outcome.error {
        Some(e @ CliError::NoEstimate { .. }) => {
            eprintln!("error: {e}");
            eprintln!(
                "  nothing was identified; {} says why",
                args.out.join("summary.json").display()
            );
            Ok(std::process::ExitCode::from(1))
        }
        Some(e) => {
            eprintln!("error: {e}");
            eprintln!(
                "  the estimates up to that point are in {}",
                args.out.join("estimates.csv").display()
            );
            Ok(std::process::ExitCode::from(1))
        }
        None => Ok(std::process::ExitCode::SUCCESS),
    }
}

/// Writes estimates.csv (first, so that the estimates up to a bad row are
/// kept whatever fails after), summary.json and model.json; returns the
/// error of a `--discrete` form that could not be formed.
fn write_files(
    args: &IdentifyArgs,
    cfg: &IdentifyConfig,
    states: &[String],
    outcome: &IdentifyOutcome,
) -> Result<Option<CliError>, CliError> {
    output::write_estimates(
        &args.out.join("estimates.csv"),
        &outcome.summary.names,
        states,
        &outcome.rows,
        &output::ExtraColumns {
            sd: outcome.sd_rows.as_deref(),
            gated: outcome
                .gated_rows
                .as_ref()
                .map(|(name, v)| (name.as_str(), v.as_slice())),
        },
    )?;
    output::write_json(&args.out.join("summary.json"), &outcome.summary)?;
    write_model(args, cfg, &outcome.summary)
}

/// Writes model.json: Â, B̂ and θ̂ at the last sample, the columns and settings;
/// returns the error of a `--discrete` form that could not be formed.
fn write_model(
    args: &IdentifyArgs,
    cfg: &IdentifyConfig,
    s: &IdentifySummary,
) -> Result<Option<CliError>, CliError> {
    let (gain, alpha) = model_file::gain(&cfg.law);
    let settings = model_file::Settings {
        command: "identify".into(),
        source: s.config.clone(),
        data: Some(s.data.clone()),
        parameterisation: s.parameterisation.into(),
        law: s.law.into(),
        gain,
        alpha,
        law_table: model_file::law_table(&cfg.law),
        t_start: s.t_first,
        t_end: s.t_last,
        completed: s.completed,
    };
    let columns = (
        cfg.data.time.clone(),
        cfg.data.states.clone(),
        cfg.data.inputs.clone(),
    );
    let model = ModelFile::new(
        s.a_hat_final.clone(),
        s.b_hat_final.clone(),
        s.names.clone(),
        s.theta_hat_final.clone(),
        columns,
        settings,
        args.discrete,
    )
    .with_confidence(s.confidence.as_ref(), s.confidence_note.as_deref());
    model.write(&args.out)?;
    Ok(model.discrete_error())
}

/// Runs the identifier over the data file. Errors that leave nothing to write
/// (unreadable files, bad settings, a missing column) are returned as `Err`;
/// a row that stops the run, and data that leave nothing to identify from
/// ([`CliError::NoEstimate`]), are in [`IdentifyOutcome::error`].
pub fn run(
    data: &Path,
    config_path: &Path,
    cfg: &IdentifyConfig,
) -> Result<IdentifyOutcome, CliError> {
    let setup = Setup::new(config_path, cfg)?;
    let mut file = DataFile::open(data, cfg, setup.clipping)?;
    let mut summary = IdentifySummary::new(data, config_path, cfg, &setup.model, &setup.outliers);
    let settings = Settings {
        data,
        config_path,
        cfg,
        time_column: file.cols.time,
        state_columns: file.cols.states.clone(),
        outliers: &setup.outliers,
        stable_step: advance::stable_step(&setup.model.a_m, cfg.run.integrator),
        p_given: setup.p_given,
        every: setup.every,
        keeps_information: matches!(
            setup.model.law.base,
            BaseLaw::LeastSquares {
                forgetting: None,
                resetting: None,
                ..
            }
        ),
    };
    let mut run = Identification::new(
        settings,
        setup.id,
        setup.check,
        setup.model.par.known(),
        setup.confidence,
        setup.gate,
        setup.bootstrap.map(|b| {
            (
                bootstrap::Replay::new(b, cfg.data.states.len(), cfg.data.inputs.len()),
                setup.model.clone(),
            )
        }),
    );
    // The first samples are screened for gross spikes before the run takes
    // them: the run's own outlier check starts only once its window is full
    // (`screen`).
    let (mut ahead, early) = ReadAhead::read(data, &mut file, &mut summary, setup.outliers.k);
    run.set_early(early);
    let error = loop {
        let (next, read) = ahead.next(&mut file, run.last(), &mut summary);
        let (line, err) = match next {
            Next::End => {
                summary.completed = true;
                break None;
            }
            Next::Stop(line, err) => (line, err),
            Next::Sample(sample) => {
                let line = sample.line;
                let flow = run.take(sample, &mut summary)?;
                if let Some(done) = run.spare() {
                    file.recycle(done);
                }
                match flow {
                    Flow::Go => continue,
                    Flow::Stop(err) => {
                        // Stopped at a sample read ahead for the screen: the
                        // rows after it were not the run's.
                        if let Some(read) = read {
                            read.restore(&mut summary);
                        }
                        (Some(line), err)
                    }
                }
            }
        };
        break Some(summary::stop_at(&mut summary, line, err));
    };
    file.finish();
    Ok(run.finish(summary, error))
}

/// The first samples of the data, read ahead of the run for the screen,
/// each with what the reader had counted at it.
struct ReadAhead {
    /// The data file, for the warnings.
    path: PathBuf,
    samples: std::iter::Zip<std::vec::IntoIter<Sample>, std::vec::IntoIter<ReadSoFar>>,
    /// Where the reading ended, if it did within them.
    ended: Option<Next>,
}

impl ReadAhead {
    /// Reads up to [`screen::SAMPLES`] samples, and screens them at the
    /// run's threshold `k`.
    fn read(
        path: &Path,
        file: &mut DataFile,
        summary: &mut IdentifySummary,
        k: f64,
    ) -> (Self, screen::Early) {
        let (mut samples, mut reads) = (Vec::with_capacity(screen::SAMPLES), Vec::new());
        let mut ended = None;
        while samples.len() < screen::SAMPLES {
            match file.next_sample(samples.last(), summary) {
                Next::Sample(s) => {
                    samples.push(s);
                    reads.push(ReadSoFar::of(summary));
                }
                other => {
                    ended = Some(other);
                    break;
                }
            }
        }
        let early = screen::screen(&samples, k, ended.is_some());
        let samples = samples.into_iter().zip(reads);
        let path = path.to_path_buf();
        (
            Self {
                path,
                samples,
                ended,
            },
            early,
        )
    }

    /// The next sample: read ahead, then from `file`; a sample read ahead
    /// comes with what the reader had counted at it.
    fn next(
        &mut self,
        file: &mut DataFile,
        last: Option<&Sample>,
        summary: &mut IdentifySummary,
    ) -> (Next, Option<ReadSoFar>) {
        for (mut sample, read) in self.samples.by_ref() {
            // A value a `hold` policy repeated while reading ahead came from
            // the last sample read, which the run may have dropped since: the
            // run repeats the last sample it used, and with none (its first
            // rows dropped) the row is skipped, as a bad first row is.
            match last {
                Some(last) => {
                    for &j in &sample.held {
                        sample.x[j] = last.x[j];
                    }
                }
                None if !sample.held.is_empty() => {
                    // Held by the reader, skipped in the end.
                    let column = summary.held.pop_line(sample.line).map_or(1, |i| i.column);
                    let message =
                        "values held from a row the run dropped, with no earlier row used"
                            .to_string();
                    let err = CliError::Data {
                        path: self.path.clone(),
                        line: sample.line,
                        column,
                        message: message.clone(),
                    };
                    eprintln!("warning: {err} (skipped)");
                    summary.skipped.push(summary::Incident {
                        line: sample.line,
                        column,
                        message,
                    });
                    continue;
                }
                None => {}
            }
            return (Next::Sample(sample), Some(read));
        }
        match self.ended.take() {
            Some(next) => (next, None),
            None => (file.next_sample(last, summary), None),
        }
    }
}

/// What the reader had counted when it read a sample: the run reads the
/// first samples ahead, and a run that stops among them reports the rows up
/// to where it stopped, as without the read-ahead.
struct ReadSoFar {
    rows_read: usize,
    /// (count, kept) of the skipped, held and saturated incidents: they
    /// only grow, so a stop truncates them back.
    incidents: [(usize, usize); 3],
}

impl ReadSoFar {
    fn of(s: &IdentifySummary) -> Self {
        let at = |i: &summary::Incidents| (i.count, i.first.len());
        Self {
            rows_read: s.rows_read,
            incidents: [at(&s.skipped), at(&s.held), at(&s.saturated)],
        }
    }

    fn restore(self, s: &mut IdentifySummary) {
        s.rows_read = self.rows_read;
        for (i, (count, kept)) in [&mut s.skipped, &mut s.held, &mut s.saturated]
            .into_iter()
            .zip(self.incidents)
        {
            i.count = count;
            i.first.truncate(kept);
        }
    }
}

/// What the configuration gives before the data file is opened, checked.
struct Setup<'a> {
    /// The saturation check, to be located in the data file.
    clipping: Option<Clipping<'a>>,
    /// The innovation check in force, and the check itself.
    outliers: config::OutlierSpec,
    check: Innovation,
    /// Every how many samples used a row is recorded.
    every: usize,
    /// The identifier, as specified and as built.
    model: IdentifierModel,
    p_given: bool,
    id: Box<dyn Online>,
    /// The confidence intervals asked for, checked against the law.
    confidence: ConfidencePlan,
    /// The gate, checked.
    gate: Option<GateModel>,
    /// The bootstrap, when `confidence.method = "bootstrap"`.
    bootstrap: Option<BootstrapModel>,
}

impl<'a> Setup<'a> {
    /// Checks the configuration, in the order its errors are reported: `[data]`,
    /// the outlier threshold, `run.record_every`, then the identifier.
    fn new(config_path: &Path, cfg: &'a IdentifyConfig) -> Result<Self, CliError> {
        let (n, m) = (cfg.data.states.len(), cfg.data.inputs.len());
        let clipping = data::check_settings(config_path, cfg)?;
        // The gross check is always on; `outliers` makes it finer (k ≤ 1000) or,
        // with k > 1000, coarser.
        let outliers = cfg.data.outliers.clone().unwrap_or(config::OutlierSpec {
            k: GROSS_THRESHOLD,
            policy: Policy::Skip,
        });
        let check = sized::innovation(n, outliers.k)
            .map_err(|e| CliError::setting(config_path, "data.outliers.k", e.to_string()))?;
        let every = cfg.run.record_every.unwrap_or(1);
        if every == 0 {
            return Err(CliError::setting(
                config_path,
                "run.record_every",
                "must be at least 1",
            ));
        }
        let par = ParModel::from_spec(config_path, &cfg.parameterisation, n, m, None)?;
        let model = IdentifierModel::from_spec(
            config_path,
            &cfg.identifier,
            &cfg.law,
            par,
            cfg.run.integrator,
            None,
        )?;
        let p_given = matches!(model.weight, WeightModel::P(_));
        let bootstrap = BootstrapModel::from_spec(config_path, cfg.confidence.as_ref(), n)?;
        let confidence = ConfidencePlan::from_spec(
            config_path,
            cfg.confidence.as_ref(),
            &model.law,
            cfg.run.update,
        )?;
        let gate = match &cfg.gate {
            Some(spec) => {
                let gate = GateModel::from_spec(
                    config_path,
                    spec,
                    &model.law,
                    &model.par.names,
                    &model.theta0,
                )?;
                gate.check_intervals(config_path, &confidence)?;
                Some(gate)
            }
            None => None,
        };
        let beside = sized::Beside {
            blocks: confidence.block_length(),
            prior: gate.as_ref().map(|g| g.prior),
        };
        let id = sized::online(n, m, &model, beside)
            .map_err(|source| CliError::model(config_path, source, p_given))?;
        Ok(Self {
            clipping,
            outliers,
            check,
            every,
            model,
            p_given,
            id,
            confidence,
            gate,
            bootstrap,
        })
    }
}
