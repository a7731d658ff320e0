//! The summary of `simulate`: the keys of `summary.json`, built from the
//! checked scenario and the run's outcome, and the text report.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::confidence::{ConfidenceReport, GateReport};
use crate::config::SimulationSpec;
use crate::identifiability::{self, Identifiability};
use crate::output;

use super::run::Outcome;
use super::scenario::Checked;

/// Noise settings as run.
#[derive(Debug, Clone, Serialize)]
pub struct NoiseReport {
    /// σ per state.
    pub std: Vec<f64>,
    /// The seed.
    pub seed: u64,
}

/// Where and why a simulation stopped before its final time.
#[derive(Debug, Clone, Serialize)]
pub struct SimStop {
    /// The time.
    pub time: Option<f64>,
    /// What happened, with the setting to change.
    pub message: String,
}

/// The keys of `summary.json` for `simulate`.
#[derive(Debug, Clone, Serialize)]
pub struct SimulateSummary {
    /// "simulate".
    pub command: &'static str,
    /// The scenario file.
    pub scenario: String,
    /// States.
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
    /// "joint": plant and identifier integrated together (no noise);
    /// "sampled": the identifier advanced between noisy samples taken every step.
    pub mode: &'static str,
    /// The step.
    pub dt: f64,
    /// The horizon.
    pub t_end: f64,
    /// Interval between rows of estimates.csv.
    pub record_every: f64,
    /// The measurement noise, if any.
    pub noise: Option<NoiseReport>,
    /// Steps taken.
    pub steps: usize,
    /// Whether the run reached t_end.
    pub completed: bool,
    /// The time at which the state became non-finite, if it did.
    pub diverged_at: Option<f64>,
    /// Why the run stopped before t_end, if it did: a non-finite state, the
    /// step guard (a step beyond the stability limit at a record), the
    /// divergence bound on θ̂, or an online update the core refused. The run
    /// then exits 1, and what was computed before is written.
    pub stopped: Option<SimStop>,
    /// Parameter names, in θ's order.
    pub names: Vec<String>,
    /// The true θ, when the plant lies in the parameterisation's span.
    pub theta_true: Option<Vec<f64>>,
    /// θ̂ at the end.
    pub theta_hat_final: Vec<f64>,
    /// max |θ̂ − θ| at the end.
    pub max_abs_theta_error: Option<f64>,
    /// Â at the end, rows.
    pub a_hat_final: Vec<Vec<f64>>,
    /// B̂ at the end, rows.
    pub b_hat_final: Vec<Vec<f64>>,
    /// max |Â − A| at the end.
    pub max_abs_a_error: f64,
    /// max |B̂ − B| at the end.
    pub max_abs_b_error: f64,
    /// max |εᵢ| at the end.
    pub max_abs_eps_final: f64,
    /// The gyroscope's Ω_z (gyroscope plants only).
    pub omega_true: Option<f64>,
    /// Ω̂_z = (`Â[1][3]` − `Â[3][1]`)/4 at the end (gyroscope plants only).
    pub omega_hat_final: Option<f64>,
    /// The data file written with `--write-data`.
    pub data: Option<String>,
    /// Set when the estimate ends further from the plant than zero is
    /// (max |θ̂ − θ| > max |θ|, or the same for Â and A when θ is not known):
    /// whatever else the run reports, that is not an identification; or, with
    /// θ known, when max |θ̂ − θ| ends at 90 % or more of its start.
    pub estimate_warning: Option<String>,
    /// The regressor Gram matrix over the run and the drift of θ̂ at its end.
    pub identifiability: Identifiability,
    /// Standard errors and intervals of θ̂ at the end (theory §8.2), with
    /// `covers_truth` when the true θ is known.
    pub confidence: Option<ConfidenceReport>,
    /// Why there are no intervals, when there are none.
    pub confidence_note: Option<String>,
    /// The gated parameter (theory §8.4), with a `[gate]`.
    pub gate: Option<GateReport>,
}

/// An estimate whose error max |θ̂ − θ| ends at this fraction of its start or
/// more has hardly moved: a run that identifies removes most of it.
const HARDLY_MOVED: f64 = 0.9;

/// An estimate whose error max |θ̂ − θ| ends above this fraction of max |θ|
/// has not reached the plant, whatever else the run says: a free response
/// that decays before θ̂ converges ended 60 % off with no other warning.
const NOT_REACHED: f64 = 0.1;

/// Ω_z of a gyroscope's A (or Â).
fn omega(a: &nalgebra::DMatrix<f64>) -> f64 {
    adaptid_mems::rates::omega_z(&nalgebra::Matrix4::from_fn(|i, j| a[(i, j)]))
}

impl SimulateSummary {
    /// The summary of the run `outcome` of the checked scenario `sc` read from
    /// `path`; `data` is the file of `--write-data`, if any.
    pub fn new(
        path: &Path,
        sim: &SimulationSpec,
        sc: Checked,
        outcome: &Outcome,
        data: Option<&PathBuf>,
    ) -> Self {
        let (n, m) = (sc.plant.n(), sc.plant.m());
        let names = sc.model.par.names.clone();
        let (a_hat, b_hat) = &outcome.matrices;
        // The drift test reads θ̂ off the trail, not the rows: a coarse
        // `record_every` must not hide a θ̂ still moving.
        let t_end = outcome.rows.last().map_or(0.0, |r| r.t);
        let history = outcome.trail.history(t_end, &outcome.theta_final);
        let identifiability = outcome.gram.report(&names, &history);
        let theta_final = outcome.theta_final.clone();
        let max_abs = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0f64, |a, x| a.max(x.abs()));
        let (error, scale, what) = match &sc.theta_true {
            Some(t) => (
                max_abs(&mut t.iter().zip(&theta_final).map(|(t, h)| t - h)),
                max_abs(&mut t.iter().copied()),
                ("θ̂ − θ", "θ"),
            ),
            None => (
                (a_hat - &sc.plant.a).amax(),
                sc.plant.a.amax(),
                ("Â − A", "A"),
            ),
        };
        // With θ known, the error at the start: an estimate that ends with
        // most of it has hardly moved, however small the error ε.
        let start_error = sc
            .theta_true
            .as_ref()
            .map(|t| max_abs(&mut t.iter().zip(&sc.model.theta0).map(|(t, h)| t - h)));
        let estimate_warning = if error > scale && scale > 0.0 || !error.is_finite() {
            Some(format!(
                "the estimate ends further from the plant than zero is: max |{}| = {error:.3e} against max |{}| = {scale:.3e}; this run is not an identification (numerically unstable, as Euler and Heun are on the oscillatory error modes of a high gain, or a gain or a run that does not fit the plant)",
                what.0, what.1
            ))
        } else {
            start_error
                .filter(|&e0| e0 > 0.0 && error >= HARDLY_MOVED * e0)
                .map(|e0| format!(
                    "the estimate has hardly moved towards the plant: max |θ̂ − θ| = {error:.3e} at the end against {e0:.3e} at the start; θ̂ has not converged (a larger gain, a longer run or a richer input)"
                ))
                .or_else(|| {
                    (sc.theta_true.is_some() && scale > 0.0 && error > NOT_REACHED * scale).then(|| format!(
                        "the estimate has not reached the plant: max |θ̂ − θ| = {error:.3e} at the end is {:.0} % of max |θ| = {scale:.3e}; θ̂ has not converged (a longer run, a larger gain, or an input that excites the plant to the end; see identifiability)",
                        100.0 * error / scale
                    ))
                })
        };
        Self {
            command: "simulate",
            scenario: path.display().to_string(),
            n,
            m,
            p: sc.model.par.p(),
            parameterisation: sc.model.par.label,
            law: sc.model.law.name(),
            modification: sc.model.law.modification_name(),
            integrator: sim.integrator.name(),
            mode: if sc.noise.is_some() {
                "sampled"
            } else {
                "joint"
            },
            dt: sim.dt,
            t_end: sim.t_end,
            record_every: sc.record_every,
            noise: sc.noise,
            steps: outcome.steps,
            completed: outcome.diverged_at.is_none() && outcome.stopped.is_none(),
            diverged_at: outcome.diverged_at,
            stopped: outcome.stopped.clone(),
            max_abs_theta_error: sc.theta_true.as_ref().map(|t| {
                t.iter()
                    .zip(&theta_final)
                    .fold(0.0, |a: f64, (t, h)| a.max((t - h).abs()))
            }),
            theta_true: sc.theta_true,
            theta_hat_final: theta_final,
            max_abs_a_error: (a_hat - &sc.plant.a).amax(),
            max_abs_b_error: (b_hat - &sc.plant.b).amax(),
            a_hat_final: output::rows_of(a_hat),
            b_hat_final: output::rows_of(b_hat),
            max_abs_eps_final: outcome
                .eps_final
                .iter()
                .fold(0.0, |a: f64, e| a.max(e.abs())),
            omega_true: sc.plant.gyroscope.then(|| omega(&sc.plant.a)),
            omega_hat_final: sc.plant.gyroscope.then(|| omega(a_hat)),
            names,
            data: data.map(|p| p.display().to_string()),
            estimate_warning,
            identifiability,
            confidence: None,
            confidence_note: None,
            gate: None,
        }
    }
}

/// The text report on stdout: the run, its errors at the end, and the files written.
pub fn print_report(s: &SimulateSummary, out: &Path, figures: &[PathBuf]) {
    println!(
        "adaptid simulate: {} ({} states, {} inputs, {} parameters, {} parameterisation)",
        s.scenario, s.n, s.m, s.p, s.parameterisation
    );
    println!(
        "  law {}{}, {} dt = {}, T = {}, {} steps, {} mode",
        s.law,
        s.modification.map_or(String::new(), |k| format!(" + {k}")),
        s.integrator,
        s.dt,
        s.t_end,
        s.steps,
        s.mode
    );
    if let Some(stop) = &s.stopped {
        println!("  STOPPED early, this is not a result: {}", stop.message);
    }
    if let Some(e) = s.max_abs_theta_error {
        println!("  max |θ̂ − θ| {e:.3e} at the end");
    } else {
        println!("  the plant is not in the parameterisation's span: no true θ to compare with");
    }
    println!(
        "  max |Â − A| {:.3e}, max |B̂ − B| {:.3e}, max |ε| {:.3e} at the end",
        s.max_abs_a_error, s.max_abs_b_error, s.max_abs_eps_final
    );
    if let (Some(w), Some(wh)) = (s.omega_true, s.omega_hat_final) {
        println!("  Ω̂ final {} (true {w})", output::readable(wh, 9));
    }
    if let Some(w) = &s.estimate_warning {
        println!("  WARNING: {w}");
    }
    match (&s.confidence, &s.confidence_note) {
        (Some(c), _) => c.print(&s.names, &s.theta_hat_final, 12),
        (None, Some(note)) => println!("  no confidence intervals: {note}"),
        (None, None) => {}
    }
    if let Some(g) = &s.gate {
        g.print();
    }
    identifiability::print(&s.identifiability);
    let mut files: Vec<String> = ["estimates.csv", "summary.json", "model.json"]
        .iter()
        .map(|f| out.join(f).display().to_string())
        .collect();
    files.extend(figures.iter().map(|f| f.display().to_string()));
    files.extend(s.data.iter().cloned());
    println!("  wrote {}", files.join(", "));
}
