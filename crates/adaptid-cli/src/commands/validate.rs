//! `adaptid validate DATA.csv --model MODEL.json`: the identified model
//! simulated on recorded data, as MATLAB's `compare` and `resid` do. The data
//! are read by `identify`'s reader (the same columns, the same `bad_sample`
//! and saturation policies); the comparison is the core's
//! [`adaptid_core::validation::compare`].

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use serde::Serialize;

use adaptid_core::validation::{self, Comparison, Options, ValidationError};
use adaptid_plot::{Figure, Legend, Panel, PlotError, Series};

use crate::config::{
    self, DataSpec, IdentifierSpec, IdentifyConfig, LawSpec, ParSpec, RunSpec, SquareSpec,
};
use crate::error::CliError;
use crate::model_file::ModelFile;
use crate::output;

use super::identify::data::{self, DataFile, Next, Sample};
use super::identify::summary::IdentifySummary;

/// A state's fit below this (in %) is reported as poor.
pub const FIT_THRESHOLD: f64 = 90.0;

/// Options of `validate`.
#[derive(Debug, Clone, Args)]
pub struct ValidateArgs {
    /// The recorded data: a CSV file with a header row.
    pub data: PathBuf,
    /// The model: a model.json written by `identify` or `simulate`.
    #[arg(long)]
    pub model: PathBuf,
    /// An identification file whose `[data]` table names the columns (and the
    /// `bad_sample` and saturation policies); without it the columns are the
    /// model's, or those of `--time`, `--states`, `--inputs`.
    #[arg(long, conflicts_with_all = ["time", "states", "inputs"])]
    pub config: Option<PathBuf>,
    /// The time column (default: the model's `time`).
    #[arg(long)]
    pub time: Option<String>,
    /// The state columns, comma-separated (default: the model's `states`).
    #[arg(long, value_delimiter = ',')]
    pub states: Option<Vec<String>>,
    /// The input columns, comma-separated (default: the model's `inputs`).
    #[arg(long, value_delimiter = ',')]
    pub inputs: Option<Vec<String>>,
    /// Lags 1..=L of the residual autocorrelation.
    #[arg(long, default_value_t = 25)]
    pub lags: usize,
    /// Output folder for summary.json, prediction.csv, prediction.svg and report.txt.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Print the summary as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
}

/// The result of one state.
#[derive(Debug, Clone, Serialize)]
pub struct StateReport {
    /// The column.
    pub name: String,
    /// NRMSE fit, %: 100·(1 − ‖y − ŷ‖/‖y − mean(y)‖); null for a constant column.
    pub fit: Option<f64>,
    /// Whether the residual's autocorrelation is within the band at enough lags.
    pub white: bool,
    /// The lags in 1..=L outside the band.
    pub lags_outside: Vec<usize>,
    /// Their fraction of L.
    pub fraction_outside: f64,
    /// The band's half-width z/√N.
    pub band: f64,
    /// r(τ)/r(0), τ = 0..=L.
    pub autocorrelation: Vec<f64>,
}

/// The keys of `summary.json` for `validate`.
#[derive(Debug, Clone, Serialize)]
pub struct ValidateSummary {
    /// "validate".
    pub command: &'static str,
    /// The data file.
    pub data: String,
    /// The model file.
    pub model: String,
    /// The identification file that named the columns, if one did.
    pub config: Option<String>,
    /// States, inputs.
    pub n: usize,
    /// Inputs.
    pub m: usize,
    /// Data rows read.
    pub rows_read: usize,
    /// Samples compared.
    pub samples: usize,
    /// Rows the `bad_sample` or saturation policy dropped.
    pub skipped: usize,
    /// Rows with held values.
    pub held: usize,
    /// Rows with a value at the saturation limit (skipped or held by its policy).
    pub saturated: usize,
    /// First and last sample time.
    pub t_first: f64,
    /// Last sample time.
    pub t_last: f64,
    /// How ŷ was computed.
    pub simulation: &'static str,
    /// RK4 sub-steps taken.
    pub substeps: usize,
    /// Per state.
    pub states: Vec<StateReport>,
    /// The mean of the states' fits.
    pub mean_fit: Option<f64>,
    /// A state's fit below this is poor (%).
    pub fit_threshold: f64,
    /// Every state's residuals white.
    pub white: bool,
    /// L.
    pub lags: usize,
    /// The band's confidence level.
    pub confidence: f64,
    /// Its z.
    pub z: f64,
    /// White when at most this fraction of the lags is outside the band.
    pub max_outside: f64,
    /// The warnings of the report.
    pub warnings: Vec<String>,
    /// The files written.
    pub files: Vec<String>,
}

/// Runs `validate` and writes its files: exit 0 (with WARNING lines for a
/// poor fit or non-white residuals), 1 if the model's simulation diverged
/// (overflowed, or grew past what the statistics can sum), 2 for bad input.
pub fn validate(args: &ValidateArgs) -> Result<ExitCode, CliError> {
    if args.lags == 0 {
        return Err(CliError::Argument {
            name: "--lags",
            message: "must be at least 1: the residual test needs a lag to test".into(),
        });
    }
    let (model, a, b) = ModelFile::read(&args.model)?;
    let (config_path, cfg) = columns(args, &model)?;
    let (n, m) = (a.nrows(), b.ncols());
    for (key, option, names, size, what) in [
        ("data.states", "--states", &cfg.data.states, n, "n"),
        ("data.inputs", "--inputs", &cfg.data.inputs, m, "m"),
    ] {
        if names.len() != size {
            let message = format!(
                "{} columns, but the model {} has {what} = {size}",
                names.len(),
                args.model.display()
            );
            return Err(match args.config {
                Some(_) => CliError::setting(&config_path, key, message),
                None => CliError::Argument {
                    name: option,
                    message,
                },
            });
        }
    }
    let (samples, counts, state_fields) = read_samples(&args.data, &config_path, &cfg)?;
    let t: Vec<f64> = samples.iter().map(|s| s.t).collect();
    let x: Vec<Vec<f64>> = samples.iter().map(|s| s.x.clone()).collect();
    let u: Vec<Vec<f64>> = samples.iter().map(|s| s.u.clone()).collect();
    let options = Options {
        lags: args.lags,
        ..Options::default()
    };
    let comparison = match validation::compare(&a, &b, &t, &x, &u, &options) {
        Ok(c) => c,
        Err(e) => return compare_failed(args, &cfg, &samples, &state_fields, e),
    };
    output::create_dir(&args.out)?;
    let mut summary = summarise(args, &cfg, &t, &comparison, &options, counts);
    write_prediction(&args.out, &cfg.data.states, &t, &x, &comparison)?;
    plot(&args.out, &cfg.data.states, &t, &x, &comparison)?;
    summary.files = [
        "summary.json",
        "prediction.csv",
        "prediction.svg",
        "report.txt",
    ]
    .iter()
    .map(|f| args.out.join(f).display().to_string())
    .collect();
    output::write_json(&args.out.join("summary.json"), &summary)?;
    let text = report(&summary);
    let report_path = args.out.join("report.txt");
    std::fs::write(&report_path, &text).map_err(|e| CliError::write(&report_path, e))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary)
                .map_err(|e| CliError::write(Path::new("stdout"), e))?
        );
    } else {
        print!("{text}");
    }
    Ok(ExitCode::SUCCESS)
}

/// What a failed comparison says: a model that cannot be simulated over the
/// record (it overflows, or grows past what its statistics can sum) is exit 1
/// and names the model file; `--lags` beyond the record names the option; a
/// measured value too large is located in the data file.
fn compare_failed(
    args: &ValidateArgs,
    cfg: &IdentifyConfig,
    samples: &[Sample],
    state_fields: &[usize],
    error: ValidationError,
) -> Result<ExitCode, CliError> {
    let model = args.model.display();
    match error {
        ValidationError::PredictionTooLarge {
            state,
            t,
            value,
            limit,
        } => {
            eprintln!(
                "error: {model}: the prediction of `{}` reached {value:.3e} at t = {t}, beyond ±{limit:.3e}, where the fit and residual statistics of {} samples overflow: the model diverges on this record",
                cfg.data.states[state],
                samples.len()
            );
        }
        e @ (ValidationError::Diverged { .. } | ValidationError::TooManySteps { .. }) => {
            eprintln!("error: {model}: {e}");
        }
        // A record that a smaller L would fit: the option, not the data, is
        // what to change.
        ValidationError::TooFewSamples { got, need } if got >= 3 => {
            return Err(CliError::Argument {
                name: "--lags",
                message: format!(
                    "{} lags need L + 2 = {need} samples, and {} has {got}: give --lags {} or fewer, or a longer record",
                    args.lags,
                    args.data.display(),
                    got - 2
                ),
            });
        }
        ValidationError::TooManyLags { lags, samples: n } => {
            return Err(CliError::Argument {
                name: "--lags",
                message: format!(
                    "{lags} lags are too many for the {n} samples of {}: the residual test needs L + 2 samples, so L ≤ {}",
                    args.data.display(),
                    n.saturating_sub(2)
                ),
            });
        }
        ValidationError::TooLarge {
            index,
            state,
            value,
            limit,
            ..
        } => {
            return Err(CliError::Data {
                path: args.data.clone(),
                line: samples[index].line,
                column: state_fields[state] + 1,
                message: format!(
                    "column `{}`: {value:.3e} is beyond ±{limit:.3e}, where the fit and residual statistics of {} samples overflow: rescale the data",
                    cfg.data.states[state],
                    samples.len()
                ),
            });
        }
        source => {
            return Err(CliError::Validation {
                path: args.data.clone(),
                source,
            })
        }
    }
    eprintln!("  the model cannot be simulated over this record; nothing was written");
    Ok(ExitCode::from(1))
}

/// The columns: the `[data]` table of `--config`, or the model's with the
/// options' overrides (then any error about them names the model file).
fn columns(args: &ValidateArgs, model: &ModelFile) -> Result<(PathBuf, IdentifyConfig), CliError> {
    if let Some(path) = &args.config {
        return Ok((path.clone(), config::load(path)?));
    }
    let pick = |given: &Option<Vec<String>>, from_model: &[String], key: &'static str| match given {
        Some(v) => Ok(v.clone()),
        None if !from_model.is_empty() => Ok(from_model.to_vec()),
        None => Err(CliError::Argument {
            name: key,
            message: format!(
                "the model {} names no such columns: give `--config` or `{key}`",
                args.model.display()
            ),
        }),
    };
    let time = match (&args.time, model.time.is_empty()) {
        (Some(t), _) => t.clone(),
        (None, false) => model.time.clone(),
        (None, true) => "t".into(),
    };
    let states = pick(&args.states, &model.states, "--states")?;
    let inputs = pick(&args.inputs, &model.inputs, "--inputs")?;
    distinct_columns(args, &time, &states, &inputs)?;
    let data = DataSpec {
        time,
        states,
        inputs,
        bad_sample: config::Policy::Stop,
        max_gap: None,
        gap: config::GapPolicy::Stop,
        saturation: None,
        outliers: None,
    };
    // Only `[data]` is read; the rest is what `identify` would need.
    let cfg = IdentifyConfig {
        data,
        parameterisation: ParSpec::default(),
        identifier: IdentifierSpec {
            a_m: SquareSpec::Scalar(-1.0),
            q: None,
            p: None,
            theta0: None,
            a_hat0: None,
            b_hat0: None,
            initial_scale: None,
            x_hat0: None,
        },
        law: LawSpec::Lyapunov {
            gamma: SquareSpec::Scalar(1.0),
            modification: None,
        },
        run: RunSpec::default(),
        confidence: None,
        gate: None,
    };
    Ok((args.model.clone(), cfg))
}

/// Refuses a column named twice among the time, the states and the inputs,
/// blaming the option that named it (`--time`, `--states`, `--inputs`), or
/// the model file's key when the name came from the model.
fn distinct_columns(
    args: &ValidateArgs,
    time: &str,
    states: &[String],
    inputs: &[String],
) -> Result<(), CliError> {
    let option_of = |key: &str| match key {
        "time" => args.time.is_some().then_some("--time"),
        "states" => args.states.is_some().then_some("--states"),
        _ => args.inputs.is_some().then_some("--inputs"),
    };
    let mut seen: Vec<(&str, &str, usize)> = vec![(time, "time", 0)];
    for (key, list) in [("states", states), ("inputs", inputs)] {
        for (i, name) in list.iter().enumerate() {
            if let Some(&(_, first, j)) = seen.iter().find(|s| s.0 == name) {
                let message = match first {
                    "time" => format!("column `{name}` is also the time column"),
                    _ if first == key => {
                        format!("column `{name}` is listed twice (entries {j} and {i})")
                    }
                    _ => format!("column `{name}` is also a state (entry {j})"),
                };
                return Err(match option_of(key).or(option_of(first)) {
                    Some(name) => CliError::Argument { name, message },
                    None => CliError::setting(&args.model, format!("{key}[{i}]"), message),
                });
            }
            seen.push((name, key, i));
        }
    }
    Ok(())
}

/// Row counts of the data file.
struct Counts {
    rows_read: usize,
    skipped: usize,
    saturated: usize,
    held: usize,
}

/// Every usable sample of the data file, through `identify`'s reader: a row
/// that its policy stops at is a located error. Also the 0-based fields of
/// the state columns, to locate a value the comparison refuses.
fn read_samples(
    data: &Path,
    config_path: &Path,
    cfg: &IdentifyConfig,
) -> Result<(Vec<Sample>, Counts, Vec<usize>), CliError> {
    let clipping = data::check_settings(config_path, cfg)?;
    let mut file = DataFile::open(data, cfg, clipping)?;
    let mut summary = IdentifySummary::rows_only(data, config_path, cfg);
    let mut samples: Vec<Sample> = Vec::new();
    loop {
        match file.next_sample(samples.last(), &mut summary) {
            Next::Sample(s) => samples.push(s),
            Next::End => break,
            Next::Stop(_, err) => {
                file.finish();
                return Err(err);
            }
        }
    }
    file.finish();
    Ok((
        samples,
        Counts {
            rows_read: summary.rows_read,
            skipped: summary.skipped.count,
            saturated: summary.saturated.count,
            held: summary.held.count,
        },
        file.cols.states.clone(),
    ))
}

/// The summary, with its warnings.
fn summarise(
    args: &ValidateArgs,
    cfg: &IdentifyConfig,
    t: &[f64],
    c: &Comparison,
    options: &Options,
    counts: Counts,
) -> ValidateSummary {
    let states: Vec<StateReport> = cfg
        .data
        .states
        .iter()
        .enumerate()
        .map(|(i, name)| StateReport {
            name: name.clone(),
            fit: c.fit[i],
            white: c.whiteness[i].white,
            lags_outside: c.whiteness[i].outside.clone(),
            fraction_outside: c.whiteness[i].fraction_outside,
            band: c.whiteness[i].band,
            autocorrelation: c.whiteness[i].autocorrelation.clone(),
        })
        .collect();
    let mut warnings = Vec::new();
    for s in &states {
        match s.fit {
            Some(f) if f < FIT_THRESHOLD => warnings.push(format!(
                "state `{}`: fit {f:.2} % is below {FIT_THRESHOLD} %: the model does not reproduce this record",
                s.name
            )),
            None => warnings.push(format!(
                "state `{}` is constant in the data: its fit is undefined",
                s.name
            )),
            _ => {}
        }
        if !s.white {
            warnings.push(format!(
                "state `{}`: residuals not white, {} of {} lags outside ±{:.4} (at most {:.0} % allowed): structure left unexplained",
                s.name,
                s.lags_outside.len(),
                options.lags,
                s.band,
                100.0 * options.max_outside
            ));
        }
    }
    ValidateSummary {
        command: "validate",
        data: args.data.display().to_string(),
        model: args.model.display().to_string(),
        config: args.config.as_ref().map(|p| p.display().to_string()),
        n: cfg.data.states.len(),
        m: cfg.data.inputs.len(),
        rows_read: counts.rows_read,
        samples: t.len(),
        skipped: counts.skipped,
        held: counts.held,
        saturated: counts.saturated,
        t_first: t[0],
        t_last: t[t.len() - 1],
        simulation: "rk4, sub-steps <= 0.2/||A||inf, inputs linear between samples",
        substeps: c.substeps,
        mean_fit: c.mean_fit(),
        white: c.white(),
        states,
        fit_threshold: FIT_THRESHOLD,
        lags: options.lags,
        // z = 2.576, the default of `Options`.
        confidence: 0.99,
        z: options.z,
        max_outside: options.max_outside,
        warnings,
        files: Vec::new(),
    }
}

/// prediction.csv: t, then per state the measured and the predicted value.
fn write_prediction(
    out: &Path,
    states: &[String],
    t: &[f64],
    x: &[Vec<f64>],
    c: &Comparison,
) -> Result<(), CliError> {
    let path = out.join("prediction.csv");
    let err = |e: csv::Error| CliError::write(&path, e);
    let mut w = csv::Writer::from_path(&path).map_err(err)?;
    let header = std::iter::once("t".to_string()).chain(
        states
            .iter()
            .flat_map(|s| [s.clone(), format!("{s}_predicted")]),
    );
    w.write_record(header).map_err(err)?;
    for k in 0..t.len() {
        let fields = std::iter::once(t[k])
            .chain(x[k].iter().zip(&c.predicted[k]).flat_map(|(&a, &b)| [a, b]));
        w.write_record(fields.map(|v| v.to_string())).map_err(err)?;
    }
    w.flush().map_err(|e| CliError::write(&path, e))
}

/// prediction.svg: one panel per state, measured and predicted against t.
fn plot(
    out: &Path,
    states: &[String],
    t: &[f64],
    x: &[Vec<f64>],
    c: &Comparison,
) -> Result<(), CliError> {
    const MAX_POINTS: usize = 2000;
    let path = out.join("prediction.svg");
    let mut figure = Figure::new("measured and predicted states").size(900, 300);
    for (i, name) in states.iter().enumerate() {
        let fit = c.fit[i].map_or("undefined".to_string(), |f| format!("{f:.2} %"));
        let measured = output::thin(t.iter().zip(x).map(|(&t, r)| (t, r[i])), MAX_POINTS);
        let predicted = output::thin(
            t.iter().zip(&c.predicted).map(|(&t, r)| (t, r[i])),
            MAX_POINTS,
        );
        figure = figure.panel(
            Panel::new(format!("{name} (fit {fit})"), "t", name.as_str())
                .legend(Legend::UpperRight)
                .series(Series::new("measured", measured))
                .series(Series::new("predicted", predicted)),
        );
    }
    figure.write_svg(&path).map_err(|e| match e {
        PlotError::Draw { message, .. } => CliError::write(&path, message),
        e => CliError::write(&path, e),
    })
}

/// The text report (stdout and report.txt).
fn report(s: &ValidateSummary) -> String {
    let mut r = String::new();
    let _ = writeln!(
        r,
        "adaptid validate: {} against {} ({} states, {} inputs)",
        s.model, s.data, s.n, s.m
    );
    let _ = writeln!(
        r,
        "  {} rows read, {} samples compared ({} skipped, {} held, {} saturated), t from {} to {}",
        s.rows_read, s.samples, s.skipped, s.held, s.saturated, s.t_first, s.t_last
    );
    let _ = writeln!(
        r,
        "  simulated from the first measured state: {}",
        s.simulation
    );
    for st in &s.states {
        let fit = st
            .fit
            .map_or("undefined".to_string(), |f| format!("{f:.2} %"));
        let _ = writeln!(
            r,
            "  {:>12}: fit {fit}, residuals {} ({} of {} lags outside ±{:.4})",
            st.name,
            if st.white { "white" } else { "NOT white" },
            st.lags_outside.len(),
            s.lags,
            st.band
        );
    }
    if let Some(f) = s.mean_fit {
        let _ = writeln!(r, "  mean fit {f:.2} % (poor below {} %)", s.fit_threshold);
    }
    for w in &s.warnings {
        let _ = writeln!(r, "WARNING: {w}");
    }
    let _ = writeln!(r, "  wrote {}", s.files.join(", "));
    r
}
