//! `adaptid simulate SCENARIO.toml`: a plant, an identifier and an excitation
//! described in a TOML file, run together. This module owns the command: its
//! arguments, `--check`, the choice of run ([`run`]) and the files written.

mod run;
mod scenario;
mod summary;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;

use crate::commands::identify::bootstrap::Replay;
use crate::confidence::{BootstrapModel, GateReport, IntervalsFinished};
use crate::config::{self, Scenario};
use crate::error::CliError;
use crate::model_file::{self, ModelFile};
use crate::output;
use crate::sized;

pub use run::describe;
use run::Outcome;
use scenario::Checked;
use summary::SimulateSummary;

#[derive(Debug, Clone, Args)]
pub struct SimulateArgs {
    /// The scenario (TOML): plant, parameterisation, law, excitation, noise, integrator, horizon.
    pub scenario: PathBuf,
    /// Output folder for estimates.csv, summary.json, model.json and the SVG figures.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Also write the measured samples (t, x0…, u0…) at every step to this CSV
    /// file, in the form `identify` reads.
    #[arg(long = "write-data", value_name = "FILE")]
    pub write_data: Option<PathBuf>,
    /// Print the summary as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Read and check the scenario (and build its identifier), then stop without running it.
    #[arg(long)]
    pub check: bool,
    /// Also write the model's zero-order-hold form at sample time DT in model.json.
    #[arg(long, value_name = "DT")]
    pub discrete: Option<f64>,
}

/// Runs `simulate` and writes its files.
pub fn simulate(args: &SimulateArgs) -> Result<ExitCode, CliError> {
    let path = args.scenario.as_path();
    model_file::check_discrete(args.discrete)?;
    let sc: Scenario = config::load(path)?;
    let checked = Checked::new(path, &sc)?;
    let sim = &sc.simulation;
    if args.check {
        return check_only(path, sim, &checked);
    }
    let steps_total = (sim.t_end / sim.dt).ceil() as u64;
    let bar = output::progress_bar(steps_total, 200_000, "simulate");
    let progress = |t: f64| bar.set_position((t / sim.dt) as u64);
    // With noise the identifier sees only samples (the core's one
    // sampled-measurement loop); without it, the exact state.
    // The bootstrap's replicates re-run the identifier on the samples too.
    let keep_samples = args.write_data.is_some() || checked.bootstrap.is_some();
    let mut outcome = match &checked.noise {
        Some(noise) => run::sampled(path, &checked, sim, noise, keep_samples, &progress)?,
        None => run::joint(path, &checked, sim, keep_samples, &progress)?,
    };
    bar.finish_and_clear();
    let n = checked.plant.n();
    let inputs: Vec<String> = (0..checked.plant.m()).map(|i| format!("u{i}")).collect();
    let samples = outcome.samples.take();
    let mut watched = finish_watch(outcome.watched.take(), outcome.rows.len());
    if let (Some(model), Some(s)) = (&checked.bootstrap, &samples) {
        watched.intervals = bootstrap(model, &checked, s, &outcome, outcome.rows.len());
    }
    let mut summary = SimulateSummary::new(path, sim, checked, &outcome, args.write_data.as_ref());
    summary.confidence = watched.intervals.report;
    summary.confidence_note = watched.intervals.note;
    if let (Some(c), Some(theta)) = (&mut summary.confidence, &summary.theta_true) {
        c.check_truth(theta);
    }
    let gated = watched.gate.map(|(report, column)| {
        summary.gate = Some(report);
        column
    });
    let states: Vec<String> = (0..n).map(|i| format!("x{i}")).collect();
    output::create_dir(&args.out)?;
    output::write_estimates(
        &args.out.join("estimates.csv"),
        &summary.names,
        &states,
        &outcome.rows,
        &output::ExtraColumns {
            sd: watched.intervals.sd_rows.as_deref(),
            gated: gated
                .as_ref()
                .map(|(name, v)| (name.as_str(), v.as_slice())),
        },
    )?;
    output::write_json(&args.out.join("summary.json"), &summary)?;
    let discrete_error = write_model(args, &sc, &summary, &states, &inputs)?;
    if let (Some(file), Some(s)) = (&args.write_data, &samples) {
        output::write_samples(file, &states, &inputs, &s.t, &s.x, &s.u)?;
    }
    report(
        args,
        &summary,
        &outcome,
        watched.intervals.half_rows.as_deref(),
    )?;
    if let Some(err) = &discrete_error {
        eprintln!("error: {err}");
    }
    Ok(if summary.completed && discrete_error.is_none() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The bootstrap's intervals of the run's θ̂(T) from its measured `samples`
/// (theory §8.6), on the last of `rows` rows; a run that did not complete,
/// or a replicate that fails, gives the reason instead.
fn bootstrap(
    model: &BootstrapModel,
    checked: &Checked,
    samples: &sized::PlantSamples,
    outcome: &run::Outcome,
    rows: usize,
) -> IntervalsFinished {
    let completed = samples.diverged.is_none()
        && outcome.diverged_at.is_none()
        && outcome.stopped.is_none()
        && samples.t.len() >= 2;
    let result = if completed {
        Replay::from_samples(model.clone(), &samples.t, &samples.x, &samples.u)
            .run(&checked.model, &outcome.theta_final)
    } else {
        Err("the run did not complete: no estimate to bootstrap".into())
    };
    match result {
        Ok(report) => IntervalsFinished::at_end(rows, report),
        Err(why) => {
            eprintln!("warning: no confidence intervals: {why}");
            IntervalsFinished {
                note: Some(why),
                ..IntervalsFinished::default()
            }
        }
    }
}

/// The intervals and the gate at the end of a run of `rows` recorded rows.
struct Finished {
    intervals: IntervalsFinished,
    gate: Option<(GateReport, (String, Vec<f64>))>,
}

/// Ends what was watched along the run (nothing for a run that has no watch).
fn finish_watch(watched: Option<sized::Watched>, rows: usize) -> Finished {
    let Some(w) = watched else {
        return Finished {
            intervals: IntervalsFinished::default(),
            gate: None,
        };
    };
    let last = w.last;
    Finished {
        intervals: w.intervals.finish(rows, w.blocks, |_| last),
        gate: w.gate.map(|g| g.finish(rows)),
    }
}

/// Writes model.json: Â, B̂ and θ̂ at the end, the columns `--write-data`
/// names, and the settings.
/// Returns the error of a `--discrete` form that could not be formed.
fn write_model(
    args: &SimulateArgs,
    sc: &Scenario,
    s: &SimulateSummary,
    states: &[String],
    inputs: &[String],
) -> Result<Option<CliError>, CliError> {
    let (gain, alpha) = model_file::gain(&sc.law);
    let reached = s
        .stopped
        .as_ref()
        .and_then(|stop| stop.time)
        .or(s.diverged_at)
        .unwrap_or(s.t_end);
    let settings = model_file::Settings {
        command: "simulate".into(),
        source: s.scenario.clone(),
        data: None,
        parameterisation: s.parameterisation.into(),
        law: s.law.into(),
        gain,
        alpha,
        law_table: model_file::law_table(&sc.law),
        t_start: Some(0.0),
        t_end: Some(reached),
        completed: s.completed,
    };
    let model = ModelFile::new(
        s.a_hat_final.clone(),
        s.b_hat_final.clone(),
        s.names.clone(),
        s.theta_hat_final.clone(),
        ("t".into(), states.to_vec(), inputs.to_vec()),
        settings,
        args.discrete,
    )
    .with_confidence(s.confidence.as_ref(), s.confidence_note.as_deref());
    model.write(&args.out)?;
    Ok(model.discrete_error())
}

/// `--check`: builds the identifier, which runs the core's checks (A_m, Q,
/// P, Γ, θ̂(0)), and says so.
fn check_only(
    path: &Path,
    sim: &config::SimulationSpec,
    checked: &Checked,
) -> Result<ExitCode, CliError> {
    let (n, m) = (checked.plant.n(), checked.plant.m());
    let beside = sized::Beside {
        blocks: checked.confidence.block_length(),
        prior: checked.gate.as_ref().map(|g| g.prior),
    };
    sized::online(n, m, &checked.model, beside)
        .map_err(|source| checked.model_error(path, source))?;
    println!(
        "{}: ok ({n} states, {m} inputs, {} parameters, {} steps)",
        path.display(),
        checked.model.par.p(),
        (sim.t_end / sim.dt).ceil()
    );
    Ok(ExitCode::SUCCESS)
}

/// The figures, then the summary on stdout: as JSON with `--json`, else the text report.
fn report(
    args: &SimulateArgs,
    summary: &SimulateSummary,
    outcome: &Outcome,
    half_widths: Option<&[Option<Vec<f64>>]>,
) -> Result<(), CliError> {
    let states: Vec<String> = (0..summary.n).map(|i| format!("x{i}")).collect();
    let figures = output::plot_run(
        &args.out,
        &summary.names,
        &states,
        &outcome.rows,
        summary.theta_true.as_deref(),
        half_widths,
    )?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(summary)
                .map_err(|e| CliError::write(Path::new("stdout"), e))?
        );
    } else {
        summary::print_report(summary, &args.out, &figures);
    }
    Ok(())
}
