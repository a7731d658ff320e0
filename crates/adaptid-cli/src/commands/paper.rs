//! `adaptid paper`: the source paper's gyroscope study (Section 4).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use adaptid_mems::{PaperStudy, Scales, StudyResult, Summary};
use clap::Args;
use serde::Serialize;

use crate::error::CliError;
use crate::model::{check_count, Origin, MAX_ROWS, MAX_STEPS};
use crate::output;

/// The default `--t-end`: the paper's 60 (60 ms).
const DEFAULT_T_END: f64 = 60.0;
/// The default `--dt`.
const DEFAULT_DT: f64 = 1e-4;

#[derive(Debug, Clone, Args)]
pub struct PaperArgs {
    /// Output folder for summary.json and trajectory.csv.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// P = G·I, the weight of the adaptive law Ȧ̂ = Pεxᵀ.
    #[arg(long = "p-gain", value_name = "G", allow_negative_numbers = true, default_value_t = adaptid_mems::study::DEFAULT_P_GAIN)]
    pub p_gain: f64,
    /// Final time T (nondimensional; one unit is 1 ms).
    #[arg(
        long = "t-end",
        value_name = "T",
        allow_negative_numbers = true,
        default_value_t = DEFAULT_T_END
    )]
    pub t_end: f64,
    /// RK4 step.
    #[arg(
        long,
        value_name = "DT",
        allow_negative_numbers = true,
        default_value_t = DEFAULT_DT
    )]
    pub dt: f64,
    /// Interval between rows of trajectory.csv.
    #[arg(
        long = "record-interval",
        value_name = "DT",
        allow_negative_numbers = true,
        default_value_t = 0.01
    )]
    pub record_interval: f64,
    /// Print the summary as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
}

/// `summary.json` of `paper`: the study's figures and what they may not stand for.
#[derive(Debug, Serialize)]
struct PaperSummary<'a> {
    #[serde(flatten)]
    summary: &'a Summary,
    /// As printed after `WARNING:`.
    warnings: Vec<String>,
}

impl<'a> PaperSummary<'a> {
    fn of(result: &'a StudyResult) -> Self {
        let s = &result.summary;
        let mut warnings = Vec::new();
        if s.settle_time_2pct.is_none() {
            // Ω̂ outside its band at T: the estimate has not converged, and its
            // final value is not the rate.
            warnings.push(format!(
                "Ω̂ has not settled within 2 % of Ω by t = {}: the estimate has not converged (Ω̂ = {}, true {}, max |Â − A| {:.3e}); a longer --t-end or another --p-gain",
                s.t_end,
                output::readable(s.omega_hat_final, 6),
                s.omega_true,
                s.max_abs_a_error
            ));
        }
        Self {
            summary: s,
            warnings,
        }
    }
}

/// Runs the study, writes its files and reports.
pub fn paper(args: &PaperArgs) -> Result<ExitCode, String> {
    let study = PaperStudy {
        p_gain: args.p_gain,
        t_end: args.t_end,
        dt: args.dt,
        record_interval: args.record_interval,
        ..PaperStudy::default()
    };
    check_limits(args).map_err(|e| e.to_string())?;
    // Steps, for the bar; a bad --dt or --t-end is refused by the study itself.
    let steps = if args.t_end > 0.0 && args.dt > 0.0 {
        (args.t_end / args.dt).ceil() as u64
    } else {
        0
    };
    // A step costs about 0.3 µs: the bar is for runs of seconds or more.
    let bar = output::progress_bar(steps, 10_000_000, "paper");
    let result = if bar.is_hidden() {
        study.run()
    } else {
        // Called once a record; the bar is moved every 0.5 % of the steps.
        let every = (steps / 200).max(1);
        let mut next = 0;
        study.run_with_progress(&mut |t| {
            let done = (t / args.dt) as u64;
            if done >= next {
                bar.set_position(done);
                next = done + every;
            }
        })
    };
    bar.finish_and_clear();
    let result = result.map_err(|e| match e {
        // Refused at t = 0: name the option that chose the step.
        adaptid_core::Error::StepUnstable { .. } => format!("`--dt`: {e}"),
        _ => e.to_string(),
    })?;
    let summary = PaperSummary::of(&result);
    // Written before anything else can fail, so a diverged run keeps its data.
    write_outputs(&args.out, &result, &summary)?;
    // The paper's Figures 3–5 next to the data, in the paper's units (ω₀ = 1000 rad/s).
    let figures = adaptid_mems::write_paper_figures(&result, &Scales::paper(), &args.out)
        .map_err(|e| e.to_string())?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?
        );
    } else {
        print_summary(&result, &summary.warnings, &args.out);
        println!(
            "  wrote {}, {} and {}",
            figures.figure3.display(),
            figures.figure4.display(),
            figures.figure5.display()
        );
    }
    Ok(if result.termination.is_failure() {
        let why = crate::commands::simulate::describe(&result.termination)
            .map_or_else(String::new, |stop| stop.message);
        eprintln!(
            "error: the run stopped early: {why}; the data up to there is in {}",
            args.out.display()
        );
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// Refuses more than [`MAX_STEPS`] steps or [`MAX_ROWS`] recorded rows before
/// anything runs (a step in the wrong unit would run for hours), naming the
/// option: `--t-end` if only it was changed from its default, else `--dt`.
/// Values that are not finite and positive are left to the study, which names them.
fn check_limits(args: &PaperArgs) -> Result<(), CliError> {
    let (t_end, dt, every) = (args.t_end, args.dt, args.record_interval);
    let usable = |v: f64| v.is_finite() && v > 0.0;
    if !(usable(t_end) && usable(dt) && usable(every)) {
        return Ok(());
    }
    let name = if dt == DEFAULT_DT && t_end != DEFAULT_T_END {
        "--t-end"
    } else {
        "--dt"
    };
    check_count(
        Origin::Option(name),
        &format!("steps (--t-end {t_end} / --dt {dt})"),
        t_end / dt,
        MAX_STEPS,
    )?;
    check_count(
        Origin::Option("--record-interval"),
        &format!("recorded rows (--t-end {t_end} / --record-interval {every})"),
        t_end / every.max(dt),
        MAX_ROWS,
    )
}

fn write_outputs(out: &Path, result: &StudyResult, summary: &PaperSummary) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let summary_path = out.join("summary.json");
    let json = serde_json::to_string_pretty(summary).map_err(|e| e.to_string())?;
    std::fs::write(&summary_path, json + "\n")
        .map_err(|e| format!("cannot write {}: {e}", summary_path.display()))?;

    let csv_path = out.join("trajectory.csv");
    let csv_error = |e: csv::Error| format!("cannot write {}: {e}", csv_path.display());
    let mut w = csv::Writer::from_path(&csv_path).map_err(csv_error)?;
    w.write_record([
        "t",
        "eps1",
        "eps2",
        "eps3",
        "eps4",
        "omega_hat",
        "wx2_hat",
        "wy2_hat",
        "wxy_hat",
    ])
    .map_err(csv_error)?;
    for s in &result.samples {
        let row = [
            s.t,
            s.eps[0],
            s.eps[1],
            s.eps[2],
            s.eps[3],
            s.omega_hat,
            s.wx2_hat,
            s.wy2_hat,
            s.wxy_hat,
        ];
        w.write_record(row.iter().map(|v| v.to_string()))
            .map_err(csv_error)?;
    }
    w.flush()
        .map_err(|e| format!("cannot write {}: {e}", csv_path.display()))
}

fn print_summary(result: &StudyResult, warnings: &[String], out: &Path) {
    let s = &result.summary;
    println!("adaptid paper: MEMS gyroscope, series-parallel identifier, law Ȧ̂ = Pεxᵀ");
    println!(
        "  P = {}·I, A_m = -20·I, RK4 dt = {}, T = {} ({} steps, {} right-hand-side evaluations)",
        s.p_gain, s.dt, s.t_end, result.statistics.steps, result.statistics.rhs_evaluations
    );
    if let Some(stop) = crate::commands::simulate::describe(&result.termination) {
        let message = stop.message.replace("`simulation.dt`", "`--dt`");
        println!("  STOPPED early, this is not a result: {message}");
    }
    let err = s.omega_hat_final - s.omega_true;
    println!(
        "  Ω̂ final     {}  (true {}, error {:+.3e}, {:.2e} relative)",
        output::readable(s.omega_hat_final, 9),
        s.omega_true,
        err,
        err.abs() / s.omega_true.abs()
    );
    if let Some(t) = s.settle_time_2pct {
        println!("  Ω̂ within 2 % of Ω from t = {t:.2} on");
    }
    println!("  peak Ω̂      {}", output::readable(s.peak_omega_hat, 4));
    println!("  max |Â − A| {:.3e}", s.max_abs_a_error);
    println!(
        "  max |ε|     {:.3e} at the final time",
        s.max_abs_eps_final
    );
    for w in warnings {
        println!("  WARNING: {w}");
    }
    println!(
        "  wrote {} and {}",
        out.join("summary.json").display(),
        out.join("trajectory.csv").display()
    );
}
