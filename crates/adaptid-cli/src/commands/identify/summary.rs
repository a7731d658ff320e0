//! The summary of `identify`: the keys of `summary.json`, the incidents it
//! counts, and the text report.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::confidence::{ConfidenceReport, GateReport};
use crate::config::{self, GapPolicy, IdentifyConfig, Policy, Update};
use crate::error::CliError;
use crate::identifiability::{self, Identifiability};
use crate::model::IdentifierModel;
use crate::prediction::{self, PredictionReport};

/// A sample that was skipped or held, or a gap.
#[derive(Debug, Clone, Serialize)]
pub struct Incident {
    /// 1-based line of the data file.
    pub line: u64,
    /// 1-based field number.
    pub column: usize,
    /// What was wrong.
    pub message: String,
}

/// Incidents of one kind: how many, and the first few.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Incidents {
    /// How many.
    pub count: usize,
    /// The first [`Incidents::KEPT`].
    pub first: Vec<Incident>,
}

impl Incidents {
    const KEPT: usize = 20;

    /// Counts `incident`, and keeps it if it is among the first.
    pub fn push(&mut self, incident: Incident) {
        self.count += 1;
        if self.first.len() < Self::KEPT {
            self.first.push(incident);
        }
    }

    /// Takes back the incident at `line`, counted last: the row was
    /// something else in the end.
    pub fn pop_line(&mut self, line: u64) -> Option<Incident> {
        let at = self.first.iter().rposition(|i| i.line == line)?;
        self.count -= 1;
        Some(self.first.remove(at))
    }
}

/// Where and why the run stopped early.
#[derive(Debug, Clone, Serialize)]
pub struct Stop {
    /// 1-based line of the data file, if a row caused it.
    pub line: Option<u64>,
    /// The full message.
    pub message: String,
}

/// The policies in force.
#[derive(Debug, Clone, Serialize)]
pub struct Policies {
    /// For bad samples.
    pub bad_sample: Policy,
    /// For gaps.
    pub gap: GapPolicy,
    /// The gap threshold.
    pub max_gap: Option<f64>,
    /// Detection of clipped samples, if set.
    pub saturation: Option<config::SaturationSpec>,
    /// The innovation check of ε = x − x̂: the always-on gross check
    /// (k = 1000, skip), or the one set with `outliers`.
    pub outliers: config::OutlierSpec,
}

/// The keys of `summary.json` for `identify`.
#[derive(Debug, Clone, Serialize)]
pub struct IdentifySummary {
    /// "identify".
    pub command: &'static str,
    /// The data file.
    pub data: String,
    /// The configuration file.
    pub config: String,
    /// States, inputs, parameters.
    pub n: usize,
    /// Inputs.
    pub m: usize,
    /// Parameters.
    pub p: usize,
    /// full_matrix, full_ab, masked or affine.
    pub parameterisation: &'static str,
    /// The law.
    pub law: &'static str,
    /// The robust modification, if any.
    pub modification: Option<&'static str>,
    /// The integrator.
    pub integrator: &'static str,
    /// Interpolated or held samples.
    pub update: Update,
    /// The policies.
    pub policies: Policies,
    /// Data rows read (after the header).
    pub rows_read: usize,
    /// Samples that advanced or started the identifier.
    pub samples_used: usize,
    /// Samples dropped.
    pub skipped: Incidents,
    /// Samples with held values.
    pub held: Incidents,
    /// Gaps met.
    pub gaps: Incidents,
    /// Rows with a value at the saturation limit (skipped, held, or the one that stopped the run).
    pub saturated: Incidents,
    /// Samples whose ε = x − x̂ failed the innovation check (skipped, held, or
    /// the one that stopped the run).
    pub outliers: Incidents,
    /// What the row and sample policies did that the estimate may not stand:
    /// much of the log unused, one interval a large part of the run, or
    /// samples flagged in a row as outliers (docs/robustness.md).
    pub data_warnings: Vec<String>,
    /// Whether every row was processed and the identifier was advanced at
    /// least once (false with fewer than two usable samples).
    pub completed: bool,
    /// Why the run stopped early.
    pub stopped: Option<Stop>,
    /// Time of the first and the last sample used.
    pub t_first: Option<f64>,
    /// Time of the last sample used.
    pub t_last: Option<f64>,
    /// The parameter names, in θ's order.
    pub names: Vec<String>,
    /// θ̂ at the last sample.
    pub theta_hat_final: Vec<f64>,
    /// Â at the last sample, rows.
    pub a_hat_final: Vec<Vec<f64>>,
    /// B̂ at the last sample, rows.
    pub b_hat_final: Vec<Vec<f64>>,
    /// max |εᵢ| at the last sample.
    pub max_abs_eps_final: Option<f64>,
    /// The regressor Gram matrix over the samples used and the drift of θ̂ at the end.
    pub identifiability: Option<Identifiability>,
    /// ε = x − x̂ against the measured states and their noise: an unstable
    /// run, or an estimate that has not converged.
    pub prediction: Option<PredictionReport>,
    /// θ̂ against an equation-error least-squares fit of the same data
    /// (`identifiability::EquationError`): `null` where the data do not
    /// determine the fit, or the run stopped.
    pub least_squares_fit: Option<crate::identifiability::FitReport>,
    /// Standard errors and intervals of θ̂ at the last sample (theory §8.2).
    pub confidence: Option<ConfidenceReport>,
    /// Why there are no intervals, when there are none.
    pub confidence_note: Option<String>,
    /// The gated parameter (theory §8.4), with a `[gate]`.
    pub gate: Option<GateReport>,
}

/// Records in the summary that the run stopped at `line` because of `err`,
/// and hands `err` back to be returned once the estimates so far are written.
pub fn stop_at(summary: &mut IdentifySummary, line: Option<u64>, err: CliError) -> CliError {
    summary.stopped = Some(Stop {
        line,
        message: err.to_string(),
    });
    err
}

impl IdentifySummary {
    /// The summary before the first row: nothing read, θ̂ at θ̂(0).
    pub fn new(
        data: &Path,
        config_path: &Path,
        cfg: &IdentifyConfig,
        model: &IdentifierModel,
        outliers: &config::OutlierSpec,
    ) -> Self {
        Self {
            command: "identify",
            data: data.display().to_string(),
            config: config_path.display().to_string(),
            n: cfg.data.states.len(),
            m: cfg.data.inputs.len(),
            p: model.par.p(),
            parameterisation: model.par.label,
            law: model.law.name(),
            modification: model.law.modification_name(),
            integrator: cfg.run.integrator.name(),
            update: cfg.run.update,
            policies: Policies {
                bad_sample: cfg.data.bad_sample,
                gap: cfg.data.gap,
                max_gap: cfg.data.max_gap,
                saturation: cfg.data.saturation.clone(),
                outliers: outliers.clone(),
            },
            rows_read: 0,
            samples_used: 0,
            skipped: Incidents::default(),
            held: Incidents::default(),
            gaps: Incidents::default(),
            saturated: Incidents::default(),
            outliers: Incidents::default(),
            data_warnings: Vec::new(),
            completed: false,
            stopped: None,
            t_first: None,
            t_last: None,
            names: model.par.names.clone(),
            theta_hat_final: model.theta0.clone(),
            a_hat_final: Vec::new(),
            b_hat_final: Vec::new(),
            max_abs_eps_final: None,
            identifiability: None,
            least_squares_fit: None,
            prediction: None,
            confidence: None,
            confidence_note: None,
            gate: None,
        }
    }
}

impl IdentifySummary {
    /// A summary that only counts rows: for `validate`, which reads a data
    /// file with the same columns and row policies but runs no identifier.
    pub fn rows_only(data: &Path, config_path: &Path, cfg: &IdentifyConfig) -> Self {
        Self {
            command: "validate",
            data: data.display().to_string(),
            config: config_path.display().to_string(),
            n: cfg.data.states.len(),
            m: cfg.data.inputs.len(),
            p: 0,
            parameterisation: "",
            law: "",
            modification: None,
            integrator: "",
            update: cfg.run.update,
            policies: Policies {
                bad_sample: cfg.data.bad_sample,
                gap: cfg.data.gap,
                max_gap: cfg.data.max_gap,
                saturation: cfg.data.saturation.clone(),
                outliers: config::OutlierSpec {
                    k: f64::INFINITY,
                    policy: Policy::Skip,
                },
            },
            rows_read: 0,
            samples_used: 0,
            skipped: Incidents::default(),
            held: Incidents::default(),
            gaps: Incidents::default(),
            saturated: Incidents::default(),
            outliers: Incidents::default(),
            data_warnings: Vec::new(),
            completed: false,
            stopped: None,
            t_first: None,
            t_last: None,
            names: Vec::new(),
            theta_hat_final: Vec::new(),
            a_hat_final: Vec::new(),
            b_hat_final: Vec::new(),
            max_abs_eps_final: None,
            identifiability: None,
            least_squares_fit: None,
            prediction: None,
            confidence: None,
            confidence_note: None,
            gate: None,
        }
    }
}

/// The text report on stdout: what was read and used, θ̂, and the files written.
pub fn print_report(s: &IdentifySummary, out: &Path, figures: &[PathBuf], no_estimate: bool) {
    println!(
        "adaptid identify: {} ({} states, {} inputs, {} parameters, {} parameterisation)",
        s.data, s.n, s.m, s.p, s.parameterisation
    );
    println!(
        "  law {}{}, {} with {:?} samples",
        s.law,
        s.modification.map_or(String::new(), |k| format!(" + {k}")),
        s.integrator,
        s.update
    );
    println!(
        "  {} rows read, {} samples used, {} skipped, {} held, {} gaps, {} saturated, {} outliers",
        s.rows_read,
        s.samples_used,
        s.skipped.count,
        s.held.count,
        s.gaps.count,
        s.saturated.count,
        s.outliers.count
    );
    if let (Some(a), Some(b)) = (s.t_first, s.t_last) {
        println!("  t from {a} to {b}");
    }
    for w in &s.data_warnings {
        println!("  WARNING: {w}");
    }
    match &s.stopped {
        Some(stop) if no_estimate => println!("  NO ESTIMATE, θ̂ is θ̂(0): {}", stop.message),
        Some(stop) => println!("  STOPPED early: {}", stop.message),
        None => {}
    }
    let shown = s.names.len().min(12);
    for (name, v) in s.names.iter().zip(&s.theta_hat_final).take(shown) {
        println!("  {name:>12} = {v:.6e}");
    }
    if s.names.len() > shown {
        println!("  … {} more in summary.json", s.names.len() - shown);
    }
    if let Some(e) = s.max_abs_eps_final {
        println!("  max |ε| {e:.3e} at the last sample");
    }
    match (&s.confidence, &s.confidence_note) {
        (Some(c), _) => c.print(&s.names, &s.theta_hat_final, 12),
        (None, Some(note)) => println!("  no confidence intervals: {note}"),
        (None, None) => {}
    }
    if let Some(g) = &s.gate {
        g.print();
    }
    if let Some(r) = &s.identifiability {
        identifiability::print(r);
    }
    if let Some(r) = &s.prediction {
        prediction::print(r);
    }
    let files: Vec<String> = ["estimates.csv", "summary.json", "model.json"]
        .iter()
        .map(|f| out.join(f).display().to_string())
        .chain(figures.iter().map(|f| f.display().to_string()))
        .collect();
    println!("  wrote {}", files.join(", "));
}
