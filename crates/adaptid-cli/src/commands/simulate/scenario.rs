//! The checks of a `simulate` scenario: the plant, the identifier, the
//! excitation, the times and the limits on steps and rows, x(0) and the noise,
//! made before anything runs.

use std::path::Path;

use crate::confidence::{BootstrapModel, ConfidencePlan, GateModel};
use crate::config::{NoiseLevel, Scenario, SimulationSpec};
use crate::error::CliError;
use crate::model::{
    check_count, check_sizes, BaseLaw, ExcitationModel, IdentifierModel, LinearModel, Origin,
    ParModel, WeightModel, MAX_ROWS, MAX_STEPS,
};

use super::summary::NoiseReport;

/// A scenario checked and built, ready to run.
pub struct Checked {
    /// The plant.
    pub plant: LinearModel,
    /// The true θ, when the plant lies in the parameterisation's span.
    pub theta_true: Option<Vec<f64>>,
    /// The identifier.
    pub model: IdentifierModel,
    /// Whether P was given (for the wording of model errors).
    pub p_given: bool,
    /// u(t).
    pub excitation: ExcitationModel,
    /// The recording interval.
    pub record_every: f64,
    /// x(0).
    pub x0: Vec<f64>,
    /// The measurement noise, if any.
    pub noise: Option<NoiseReport>,
    /// The confidence intervals asked for, checked against the law and the solver.
    pub confidence: ConfidencePlan,
    /// The gate, checked.
    pub gate: Option<GateModel>,
    /// The bootstrap of the measured samples, when `confidence.method = "bootstrap"`.
    pub bootstrap: Option<BootstrapModel>,
}

impl Checked {
    /// Checks the scenario `sc` read from `path`, in the order its errors are
    /// reported: plant, parameterisation, identifier, excitation, times and
    /// limits, x(0), noise.
    pub fn new(path: &Path, sc: &Scenario) -> Result<Self, CliError> {
        let plant = LinearModel::from_spec(path, &sc.plant)?;
        let (n, m) = (plant.n(), plant.m());
        check_sizes(path, "plant", n, m)?;
        let par = ParModel::from_spec(path, &sc.parameterisation, n, m, Some(&plant))?;
        let theta_true = par.project(&plant.a, &plant.b);
        let model = IdentifierModel::from_spec(
            path,
            &sc.identifier,
            &sc.law,
            par,
            // The sampled run and `--write-data` step at dt; dopri5 is joint only.
            sc.simulation.integrator.fixed().unwrap_or_default(),
            theta_true.as_deref(),
        )?;
        let excitation = ExcitationModel::from_spec(path, &sc.excitation, m)?;
        let record_every = check_times(path, &sc.simulation)?;
        check_solver(path, sc)?;
        check_jacobian_size(path, sc, &model, n, m)?;
        let x0 = initial_state(path, &sc.simulation, n)?;
        let noise = noise(path, sc, n)?;
        let confidence = ConfidencePlan::for_simulation(
            path,
            sc.confidence.as_ref(),
            &model.law,
            sc.simulation.integrator,
            noise.is_some(),
        )?;
        let bootstrap = BootstrapModel::from_spec(path, sc.confidence.as_ref(), n)?;
        let gate = match &sc.gate {
            Some(spec) => {
                let gate = gate(path, sc, spec, &model)?;
                gate.check_intervals(path, &confidence)?;
                Some(gate)
            }
            None => None,
        };
        let p_given = matches!(model.weight, WeightModel::P(_));
        Ok(Self {
            plant,
            theta_true,
            model,
            p_given,
            excitation,
            record_every,
            x0,
            noise,
            confidence,
            gate,
            bootstrap,
        })
    }

    /// A model error of the core, with the key of the scenario to change.
    pub fn model_error(&self, path: &Path, source: adaptid_core::Error) -> CliError {
        CliError::model(path, source, self.p_given)
    }
}

/// The gate of `spec`, as `identify` checks it; and a fixed-step solver,
/// since along the run the bound's Γ(t) is summed over the steps with the
/// state linear between them (theory §8.1), which an adaptive solver's
/// long steps do not follow.
fn gate(
    path: &Path,
    sc: &Scenario,
    spec: &crate::confidence::GateSpec,
    model: &IdentifierModel,
) -> Result<GateModel, CliError> {
    let gate = GateModel::from_spec(path, spec, &model.law, &model.par.names, &model.theta0)?;
    if sc.simulation.integrator.fixed().is_none() {
        return Err(CliError::setting(
            path,
            "gate",
            format!(
                "`simulation.integrator = \"{}\"` takes steps of its own length, and the gate's bound sums the information over steps with the state linear between them: use euler, heun or rk4",
                sc.simulation.integrator.name()
            ),
        ));
    }
    Ok(gate)
}

/// Refuses a step, horizon or recording interval that is not finite and
/// positive, and a run beyond [`MAX_STEPS`] steps or [`MAX_ROWS`] rows;
/// returns the recording interval.
fn check_times(path: &Path, sim: &SimulationSpec) -> Result<f64, CliError> {
    for (key, v) in [
        ("simulation.dt", sim.dt),
        ("simulation.t_end", sim.t_end),
        (
            "simulation.record_every",
            sim.record_every.unwrap_or(sim.dt),
        ),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(CliError::setting(
                path,
                key,
                format!("must be finite and > 0, got {v}"),
            ));
        }
    }
    let record_every = sim.record_every.unwrap_or(sim.dt);
    check_count(
        Origin::Key(path, "simulation.dt"),
        "steps (t_end / dt)",
        sim.t_end / sim.dt,
        MAX_STEPS,
    )?;
    check_count(
        Origin::Key(path, "simulation.record_every"),
        "recorded rows (t_end / record_every)",
        sim.t_end / record_every.max(sim.dt),
        MAX_ROWS,
    )?;
    Ok(record_every)
}

/// The largest joint state `rodas4` takes: each step forms a dense Jacobian
/// of the joint state (the plant, x̂, θ̂ and the law's state) by one
/// right-hand side per component and factorises an N × N matrix, ⅔N³ flops.
/// At N ≈ 3 000 (least squares on `full_ab` at 6 states and 3 inputs) that
/// was 87 s for two seconds of simulated time, hours for a run of minutes;
/// at 600, (600/3 000)³ of it: under a second per two simulated seconds.
pub const MAX_RODAS4_COMPONENTS: usize = 600;

/// `rodas4` on a joint state of at most [`MAX_RODAS4_COMPONENTS`]
/// components: 2n + p, plus the filters (n + m) of the filtered laws and
/// least squares' p² covariance.
fn check_jacobian_size(
    path: &Path,
    sc: &Scenario,
    model: &IdentifierModel,
    n: usize,
    m: usize,
) -> Result<(), CliError> {
    if sc.simulation.integrator != crate::config::SolverKind::Rodas4 {
        return Ok(());
    }
    let p = model.par.p();
    let law = match &model.law.base {
        BaseLaw::LeastSquares { .. } => n + m + p * p,
        BaseLaw::NormalisedGradient { .. } => n + m,
        _ => 0,
    };
    let components = 2 * n + p + law;
    if components > MAX_RODAS4_COMPONENTS {
        return Err(CliError::setting(
            path,
            "simulation.integrator",
            format!(
                "`rodas4` forms and factorises a dense Jacobian of the joint state at every step (⅔N³ flops), here N = {components} components (more than {MAX_RODAS4_COMPONENTS}), which would run for hours: use `dop853`, `dopri5` or a fixed step (or a Lyapunov law, whose joint state has no p × p covariance)"
            ),
        ));
    }
    Ok(())
}

/// The smallest `rtol` accepted: 10 ulps of 1, the floor of Hairer's DOPRI5
/// and DOP853 codes. Below it the error estimate is rounding, and the run
/// ends on the step limit or a step that underflows, which would read as
/// stiffness.
pub const MIN_RTOL: f64 = 10.0 * f64::EPSILON;

/// `rtol` and `atol` belong to the adaptive solvers, finite and > 0, `rtol`
/// at least [`MIN_RTOL`] and at most 1; they integrate the joint (noise-free) run only,
/// since a sampled run steps from sample to sample at dt.
fn check_solver(path: &Path, sc: &Scenario) -> Result<(), CliError> {
    let sim = &sc.simulation;
    for (key, v) in [("simulation.rtol", sim.rtol), ("simulation.atol", sim.atol)] {
        match v {
            Some(_) if sim.integrator.fixed().is_some() => {
                return Err(CliError::setting(
                    path,
                    key,
                    format!(
                        "applies to the adaptive `integrator = \"dopri5\"`, `\"dop853\"` or `\"rodas4\"` only, not to `{}`",
                        sim.integrator.name()
                    ),
                ))
            }
            Some(v) if !(v.is_finite() && v > 0.0) => {
                return Err(CliError::setting(
                    path,
                    key,
                    format!("must be finite and > 0, got {v}"),
                ))
            }
            Some(v) if key == "simulation.rtol" && v < MIN_RTOL => {
                return Err(CliError::setting(
                    path,
                    key,
                    format!(
                        "{v:e} is below {MIN_RTOL:.2e} (10 × f64's machine epsilon), tighter than f64 arithmetic can deliver: the step would shrink to nothing on rounding alone; use rtol ≥ {MIN_RTOL:.2e} (1e-14 or looser is plenty)"
                    ),
                ))
            }
            Some(v) if key == "simulation.rtol" && v > 1.0 => {
                return Err(CliError::setting(
                    path,
                    key,
                    format!(
                        "{v:e} is above 1: a relative error of more than 100 % a step controls nothing, and the run would pass whatever it reached; use rtol ≤ 1 (1e-6 is the default)"
                    ),
                ))
            }
            _ => {}
        }
    }
    if sim.integrator.fixed().is_none() && sc.noise.is_some() {
        return Err(CliError::setting(
            path,
            "simulation.integrator",
            format!(
                "`{}` integrates the noise-free (joint) run; a run with `[noise]` advances the identifier between samples at the fixed step dt: use euler, heun or rk4",
                sim.integrator.name()
            ),
        ));
    }
    Ok(())
}

/// x(0): `n` finite values, zero by default.
fn initial_state(path: &Path, sim: &SimulationSpec, n: usize) -> Result<Vec<f64>, CliError> {
    match &sim.x0 {
        Some(x) if x.len() == n && x.iter().all(|v| v.is_finite()) => Ok(x.clone()),
        Some(x) => Err(CliError::setting(
            path,
            "simulation.x0",
            format!("expected {n} finite values, got {}", x.len()),
        )),
        None => Ok(vec![0.0; n]),
    }
}

/// The noise of `[noise]`: one σ ≥ 0 for every state, or one per state.
fn noise(path: &Path, sc: &Scenario, n: usize) -> Result<Option<NoiseReport>, CliError> {
    let Some(spec) = &sc.noise else {
        return Ok(None);
    };
    let std = match &spec.std {
        NoiseLevel::All(s) => vec![*s; n],
        NoiseLevel::PerState(s) => s.clone(),
    };
    if std.len() != n || std.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
        return Err(CliError::setting(
            path,
            "noise.std",
            format!("expected one finite σ ≥ 0, or {n} of them"),
        ));
    }
    Ok(Some(NoiseReport {
        std,
        seed: spec.seed,
    }))
}
