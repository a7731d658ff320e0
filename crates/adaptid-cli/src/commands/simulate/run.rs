//! The two runs of `simulate`: the joint run (plant and identifier
//! integrated together, the exact state) and the sampled run (the identifier
//! advanced between noisy samples), both ending in one [`Outcome`].

use std::path::Path;

use adaptid_core::sim::Bounded;
use adaptid_core::Termination;
use nalgebra::DMatrix;

use crate::config::SimulationSpec;
use crate::error::CliError;
use crate::identifiability::{Gram, Trail};
use crate::sized::{
    self, JointSettings, PlantSamples, PlantSettings, Row, SampledSettings, SolverModel, Watch,
    Watched,
};

/// The relative tolerance of `dopri5` when the scenario gives none.
pub const DEFAULT_RTOL: f64 = 1e-6;
/// The absolute tolerance of `dopri5` when the scenario gives none.
pub const DEFAULT_ATOL: f64 = 1e-9;

use super::scenario::Checked;
use super::summary::{NoiseReport, SimStop};

/// What a run computed, joint or sampled.
pub struct Outcome {
    /// The recorded rows.
    pub rows: Vec<Row>,
    /// Steps taken.
    pub steps: usize,
    /// The time at which the state became non-finite, if it did.
    pub diverged_at: Option<f64>,
    /// Why the run stopped before t_end, if it did.
    pub stopped: Option<SimStop>,
    /// Â, B̂ at the end.
    pub matrices: (DMatrix<f64>, DMatrix<f64>),
    /// ε at the end.
    pub eps_final: Vec<f64>,
    /// θ̂ at the end.
    pub theta_final: Vec<f64>,
    /// The regressor Gram matrix over the run.
    pub gram: Gram,
    /// θ̂ along the run for the drift test, whatever rows are recorded.
    pub trail: Trail,
    /// The samples for `--write-data`, when asked for.
    pub samples: Option<PlantSamples>,
    /// The intervals and the gate along the run.
    pub watched: Option<Watched>,
}

/// The stop of a joint run that ended on a fault, `None` for a run that
/// reached t_end (or converged).
pub fn describe(termination: &Termination) -> Option<SimStop> {
    if !termination.is_failure() {
        return None;
    }
    let message = match *termination {
        Termination::Diverged { time } => {
            format!("the state became non-finite at t = {time}; try a smaller dt or gain")
        }
        Termination::StepUnstable { time, step, limit } => format!(
            "at t = {time:.4e} the step `simulation.dt` = {step:.4e} is beyond the stability limit {limit:.4e} of the identifier's error dynamics; use dt ≤ {limit:.4e}, a smaller gain, or a smaller excitation"
        ),
        Termination::BoundExceeded {
            time,
            quantity: Bounded::Estimate,
            value,
        } => format!(
            "the estimate diverged at t = {time:.4e}: max |θ̂ᵢ| = {value:.4e} is beyond the divergence bound; try a smaller dt or gain"
        ),
        Termination::BoundExceeded {
            time,
            quantity: Bounded::StateError,
            value,
        } => format!(
            "the identifier's state error diverged at t = {time:.4e}: max |εᵢ| = {value:.4e} is beyond its bound; try a smaller dt or gain"
        ),
        Termination::LostDefiniteness {
            time,
            name,
            min_eigenvalue,
        } => format!(
            "at t = {time:.4e} the {name} lost positive definiteness (smallest eigenvalue {min_eigenvalue:.4e}); try a smaller initial covariance (`gamma0`), a smaller dt, or forgetting with a bound"
        ),
        Termination::StepSizeUnderflow { time, step } => format!(
            "at t = {time:.4e} the adaptive solver's step fell to {step:.4e}, below its minimum; the problem is too stiff for it at these tolerances (try rodas4), or they are tighter than f64 can resolve where the state is near zero (loosen `simulation.atol`)"
        ),
        Termination::TooManySteps { time, steps } => format!(
            "the solver reached its limit of {steps} steps at t = {time:.4e}; raise the limit or loosen the tolerances"
        ),
        Termination::InvalidInput { time, fault } => format!(
            "at t = {time:.4e} the excitation's input could not be used ({fault}); check `[[excitation]]`"
        ),
        Termination::InvalidPlantRate {
            time,
            expected,
            found,
        } => format!(
            "at t = {time:.4e} the plant's rate ẋ had {found} entries for its {expected} states"
        ),
        // Termination is non-exhaustive: a failure this command does not know
        // yet keeps its time and the core's words for it.
        ref other => format!("the run stopped early ({other:?})"),
    };
    Some(SimStop {
        time: termination.time(),
        message,
    })
}

/// The time of a non-finite state, if the run ended on one.
fn diverged(termination: &Termination) -> Option<f64> {
    match *termination {
        Termination::Diverged { time } => Some(time),
        _ => None,
    }
}

/// With noise: the identifier sees only samples (the core's one
/// sampled-measurement loop), which are kept when `keep_samples`.
pub fn sampled(
    path: &Path,
    sc: &Checked,
    sim: &SimulationSpec,
    noise: &NoiseReport,
    keep_samples: bool,
    progress: &dyn Fn(f64),
) -> Result<Outcome, CliError> {
    let (n, m) = (sc.plant.n(), sc.plant.m());
    let settings = SampledSettings {
        model: &sc.model,
        plant: (&sc.plant.a, &sc.plant.b),
        x0: &sc.x0,
        excitation: &sc.excitation,
        dt: sim.dt,
        t_end: sim.t_end,
        record_every: sc.record_every,
        std: &noise.std,
        seed: noise.seed,
        keep_samples,
        watch: watch(sc),
        progress,
    };
    let run = sized::sampled(n, m, &settings).map_err(|source| sc.model_error(path, source))?;
    let stopped = run.fault.as_ref().map(|e| SimStop {
        time: run.termination.time(),
        message: match e {
            adaptid_core::Error::Diverged {
                name: "plant state",
                time,
            } => format!("the plant's state became non-finite at t = {time}"),
            adaptid_core::Error::StepUnstable { .. } => format!("`simulation.dt`: {e}"),
            _ => e.to_string(),
        },
    });
    Ok(Outcome {
        steps: run.steps,
        diverged_at: diverged(&run.termination),
        stopped,
        matrices: run.matrices,
        eps_final: run.eps_final,
        theta_final: run.theta_final,
        gram: run.gram,
        trail: run.trail,
        samples: keep_samples.then_some(run.samples),
        rows: run.rows,
        watched: Some(run.watched),
    })
}

/// Without noise: plant and identifier integrated together on the exact
/// state; with `keep_samples`, the plant is also run alone for its samples.
pub fn joint(
    path: &Path,
    sc: &Checked,
    sim: &SimulationSpec,
    keep_samples: bool,
    progress: &dyn Fn(f64),
) -> Result<Outcome, CliError> {
    let (n, m) = (sc.plant.n(), sc.plant.m());
    let settings = JointSettings {
        model: &sc.model,
        plant: (&sc.plant.a, &sc.plant.b),
        x0: &sc.x0,
        excitation: &sc.excitation,
        dt: sim.dt,
        t_end: sim.t_end,
        record_every: sc.record_every,
        solver: match sim.integrator.fixed() {
            Some(kind) => SolverModel::Fixed(kind),
            None => {
                let (rtol, atol) = (
                    sim.rtol.unwrap_or(DEFAULT_RTOL),
                    sim.atol.unwrap_or(DEFAULT_ATOL),
                );
                match sim.integrator {
                    crate::config::SolverKind::Dop853 => SolverModel::Dop853 { rtol, atol },
                    crate::config::SolverKind::Rodas4 => SolverModel::Rodas4 { rtol, atol },
                    _ => SolverModel::Dopri5 { rtol, atol },
                }
            }
        },
        watch: watch(sc),
        progress,
    };
    let run = sized::joint(n, m, &settings).map_err(|source| sc.model_error(path, source))?;
    let samples = if keep_samples {
        // The exact samples of the plant alone, on the same grid.
        let plant_settings = PlantSettings {
            plant: (&sc.plant.a, &sc.plant.b),
            x0: &sc.x0,
            excitation: &sc.excitation,
            integrator: sim.integrator.fixed().unwrap_or_default(),
            dt: sim.dt,
            t_end: sim.t_end,
        };
        Some(sized::plant(n, m, &plant_settings).map_err(|source| sc.model_error(path, source))?)
    } else {
        None
    };
    Ok(Outcome {
        steps: run.statistics.steps,
        diverged_at: diverged(&run.termination),
        stopped: describe(&run.termination),
        matrices: run.matrices,
        eps_final: run.eps_final,
        theta_final: run.theta_final,
        gram: run.gram,
        trail: run.trail,
        samples,
        rows: run.rows,
        watched: Some(run.watched),
    })
}

/// The intervals and the gate of the checked scenario.
fn watch(sc: &Checked) -> Watch<'_> {
    Watch {
        plan: &sc.confidence,
        gate: sc.gate.as_ref(),
    }
}
