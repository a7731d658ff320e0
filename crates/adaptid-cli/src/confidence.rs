//! Confidence intervals in the files (theory §8.2): the `[confidence]` table
//! checked against the law, and the intervals as `summary.json` carries them.
//! The arithmetic is the core's `BlockConfidence`, run beside the identifier
//! in [`crate::sized`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use adaptid_core::confidence::{Band, ConfidenceGate, Interval, MAX_LEVEL};

use crate::config::{SolverKind, Update};
use crate::error::CliError;
use crate::model::{BaseLaw, LawModel};

/// The `[confidence]` table of an identification setup.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConfidenceSpec {
    /// Off with `false`; on by default where the law supports it.
    pub enabled: Option<bool>,
    /// The intervals' coverage, in (0, 1); default 0.95.
    pub level: Option<f64>,
    /// The jackknife's block length in time units; default 10/λ.
    pub block_length: Option<f64>,
    /// How the intervals are computed: "jackknife" (the default, for the
    /// laws that have one) or "bootstrap" (theory §8.6, any law and
    /// modification; `identify`, and `simulate` with `[noise]`).
    pub method: Option<String>,
    /// The bootstrap's replicates K (≥ 4); default 30.
    pub replicates: Option<usize>,
    /// The seed of the bootstrap's noise; default 0.
    pub seed: Option<u64>,
    /// The measurement noise σ of each state, when known (one per state);
    /// by default the bootstrap estimates it from the record's second
    /// differences.
    pub noise: Option<Vec<f64>>,
}

/// The bootstrap's replicates when `confidence.replicates` is not given.
pub const DEFAULT_REPLICATES: usize = 30;

/// The noise-perturbation bootstrap of `identify` and of a noisy `simulate`
/// (theory §8.6), checked.
#[derive(Debug, Clone, PartialEq)]
pub struct BootstrapModel {
    /// K.
    pub replicates: usize,
    /// The noise seed.
    pub seed: u64,
    /// σ per state, when given.
    pub noise: Option<Vec<f64>>,
    /// The coverage.
    pub level: f64,
}

/// The coverage `spec` asks for, checked (default [`DEFAULT_LEVEL`]).
fn checked_level(path: &Path, spec: Option<&ConfidenceSpec>) -> Result<f64, CliError> {
    let level = spec.and_then(|s| s.level).unwrap_or(DEFAULT_LEVEL);
    if !(level > 0.0 && level <= MAX_LEVEL) {
        return Err(CliError::setting(
            path,
            "confidence.level",
            format!("must be in (0, 1), got {level}"),
        ));
    }
    Ok(level)
}

/// The method `spec` names, checked with the keys that go with it: `Some(true)`
/// for the bootstrap, `Some(false)` for the jackknife, `None` without a table.
///
/// # Errors
///
/// [`CliError::Setting`] at `confidence.method` for an unknown method, at
/// `confidence.replicates`, `confidence.seed` or `confidence.noise` given
/// without the bootstrap, and at `confidence.block_length` given with it.
fn checked_method(path: &Path, spec: Option<&ConfidenceSpec>) -> Result<Option<bool>, CliError> {
    let Some(spec) = spec else {
        return Ok(None);
    };
    let bootstrap = match spec.method.as_deref() {
        None | Some("jackknife") => false,
        Some("bootstrap") => true,
        Some(other) => {
            return Err(CliError::setting(
                path,
                "confidence.method",
                format!("unknown method `{other}`: expected \"jackknife\" or \"bootstrap\""),
            ))
        }
    };
    if bootstrap && spec.block_length.is_some() {
        return Err(CliError::setting(
            path,
            "confidence.block_length",
            "the bootstrap has no blocks: block_length applies to method = \"jackknife\"",
        ));
    }
    if !bootstrap {
        for (key, given) in [
            ("confidence.replicates", spec.replicates.is_some()),
            ("confidence.seed", spec.seed.is_some()),
            ("confidence.noise", spec.noise.is_some()),
        ] {
            if given {
                return Err(CliError::setting(
                    path,
                    key,
                    "applies to method = \"bootstrap\" only",
                ));
            }
        }
    }
    Ok(Some(bootstrap))
}

impl BootstrapModel {
    /// The bootstrap `spec` asks for, for a record of `n` states: `None`
    /// without `method = "bootstrap"` (or with `enabled = false`).
    ///
    /// # Errors
    ///
    /// [`CliError::Setting`] at `confidence.method` for a method that is
    /// neither "jackknife" nor "bootstrap"; at `confidence.block_length`
    /// with the bootstrap (it has no blocks); at `confidence.replicates`,
    /// `confidence.seed` or `confidence.noise` without it; at
    /// `confidence.replicates` for fewer than 4; at `confidence.noise` for a
    /// list that does not have one finite σ ≥ 0 per state; at
    /// `confidence.level` as for the jackknife.
    pub fn from_spec(
        path: &Path,
        spec: Option<&ConfidenceSpec>,
        n: usize,
    ) -> Result<Option<Self>, CliError> {
        if checked_method(path, spec)? != Some(true) {
            return Ok(None);
        }
        let Some(spec) = spec else {
            return Ok(None);
        };
        let level = checked_level(path, Some(spec))?;
        if spec.enabled == Some(false) {
            return Ok(None);
        }
        let replicates = spec.replicates.unwrap_or(DEFAULT_REPLICATES);
        if replicates < adaptid_core::confidence::NoiseBootstrap::MIN_REPLICATES {
            return Err(CliError::setting(
                path,
                "confidence.replicates",
                format!("must be at least 4 (Student's t on K − 1 ≥ 3 degrees of freedom), got {replicates}"),
            ));
        }
        if let Some(noise) = &spec.noise {
            if noise.len() != n {
                return Err(CliError::setting(
                    path,
                    "confidence.noise",
                    format!("needs one σ per state ({n}), got {}", noise.len()),
                ));
            }
            if let Some(bad) = noise.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
                return Err(CliError::setting(
                    path,
                    "confidence.noise",
                    format!("each σ must be finite and ≥ 0, got {bad}"),
                ));
            }
        }
        Ok(Some(Self {
            replicates,
            seed: spec.seed.unwrap_or(0),
            noise: spec.noise.clone(),
            level,
        }))
    }
}

/// The default coverage of the intervals.
pub const DEFAULT_LEVEL: f64 = 0.95;

/// Blocks of this many filter time constants 1/λ: much longer than the
/// filters' memory, so that the blocks' sums are nearly independent (theory
/// §8.2 asks for 5/λ or more; the calibration tests use 10/λ).
pub const BLOCKS_OF_TIME_CONSTANTS: f64 = 10.0;

/// How the intervals are computed (theory §8.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The block jackknife of the least-squares estimate, on its Γ(t):
    /// calibrated.
    LeastSquares,
    /// The normalised gradient's sensitivities carried over the blocks:
    /// conservative once the law has converged, blind to its transient.
    Gradient,
}

impl Method {
    /// The method as the summary names it.
    pub fn description(self) -> &'static str {
        match self {
            Self::LeastSquares => METHOD,
            Self::Gradient => GRADIENT_METHOD,
        }
    }
}

/// The confidence settings of a run, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceModel {
    /// How they are computed.
    pub method: Method,
    /// The coverage.
    pub level: f64,
    /// The block length.
    pub block_length: f64,
}

/// What the configuration asks for: intervals, or why there are none.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfidencePlan {
    /// Intervals with these settings.
    On(ConfidenceModel),
    /// None, for this reason (printed in the summary).
    Off(String),
}

impl ConfidencePlan {
    /// Checks `spec` (the `[confidence]` table of `path`, if any) against the
    /// law. Intervals are calibrated for least squares without forgetting or
    /// resetting, whose Γ(t) is the inverse of Γ₀⁻¹ plus the information
    /// (theory §8.2); there they are on by default. The normalised gradient
    /// without a modification has them on request (`[confidence]`): its
    /// sensitivities carried over the blocks give intervals that are
    /// conservative once it has converged and do not cover its transient
    /// (theory §8.2, measured 96.5–99.5 %). Asking for them with another law
    /// is an error at `confidence`, since the other laws' θ̂ has no
    /// covariance the jackknife could use.
    ///
    /// # Errors
    ///
    /// [`CliError::Setting`] at `confidence` for a law without calibrated
    /// intervals, at `confidence.level` for a level outside (0, 1), at
    /// `confidence.block_length` for a length that is not finite and > 0.
    pub fn from_spec(
        path: &Path,
        spec: Option<&ConfidenceSpec>,
        law: &LawModel,
        update: Update,
    ) -> Result<Self, CliError> {
        let asked = spec.is_some_and(|s| s.enabled != Some(false));
        if spec.is_some_and(|s| s.enabled == Some(false)) {
            return Ok(Self::Off("confidence.enabled = false".into()));
        }
        if checked_method(path, spec)? == Some(true) {
            // The replicates run at the end of the run ([`BootstrapModel`]).
            return Ok(Self::Off(BOOTSTRAP_PENDING.into()));
        }
        if update != Update::Interpolated {
            // The jackknife's regression takes x and u linear between samples.
            let why = "the intervals' regression takes the samples linear between them: they need run.update = \"interpolated\"";
            if asked {
                return Err(CliError::setting(path, "confidence", why));
            }
            return Ok(Self::Off(why.into()));
        }
        let (method, lambda) = match (&law.base, &law.modification) {
            (
                BaseLaw::LeastSquares {
                    lambda,
                    forgetting: None,
                    resetting: None,
                    ..
                },
                _,
            ) => (Method::LeastSquares, *lambda),
            (BaseLaw::NormalisedGradient { lambda, .. }, None) if asked => {
                (Method::Gradient, *lambda)
            }
            (other, modification) => {
                let why = match (other, modification) {
                    (BaseLaw::LeastSquares { .. }, _) => {
                        "with forgetting or resetting, Γ(t) is no longer the inverse information the intervals are computed from"
                    }
                    (BaseLaw::NormalisedGradient { .. }, None) => {
                        "the normalised gradient's intervals are conservative once it has converged and blind to its transient (theory §8.2): they are computed on request, with a [confidence] table"
                    }
                    (BaseLaw::NormalisedGradient { .. }, Some(_)) => {
                        "a robust modification changes the law whose sensitivities the normalised gradient's intervals follow (theory §8.2)"
                    }
                    _ => "this law's θ̂ has no covariance of its own for the jackknife, which is calibrated for law.type = \"least_squares\" without forgetting or resetting, and conservative for \"normalised_gradient\" without a modification (theory §8.2); confidence.method = \"bootstrap\" gives intervals for any law (theory §8.6)",
                };
                if asked {
                    return Err(CliError::setting(path, "confidence", why));
                }
                return Ok(Self::Off(why.into()));
            }
        };
        let level = checked_level(path, spec)?;
        let spec = spec.cloned().unwrap_or_default();
        let block_length = spec
            .block_length
            .unwrap_or(BLOCKS_OF_TIME_CONSTANTS / lambda);
        if !(block_length.is_finite() && block_length > 0.0) {
            return Err(CliError::setting(
                path,
                "confidence.block_length",
                format!("must be finite and > 0, got {block_length}"),
            ));
        }
        Ok(Self::On(ConfidenceModel {
            method,
            level,
            block_length,
        }))
    }

    /// The plan of `simulate`: as [`from_spec`](Self::from_spec) with the
    /// samples interpolated (the sampled run feeds the identifier the line
    /// between samples, the joint run the exact state at every step), and no
    /// intervals with an adaptive solver, whose steps are of its own choosing
    /// and far longer than the line between two of them can follow.
    ///
    /// # Errors
    ///
    /// Those of [`from_spec`](Self::from_spec), and [`CliError::Setting`] at
    /// `confidence` for intervals asked for with `dopri5`, `dop853` or
    /// `rodas4`, at `confidence.method` for the bootstrap without `[noise]`
    /// (`noisy`: a noise-free run has no measured record to perturb).
    pub fn for_simulation(
        path: &Path,
        spec: Option<&ConfidenceSpec>,
        law: &LawModel,
        solver: SolverKind,
        noisy: bool,
    ) -> Result<Self, CliError> {
        if checked_method(path, spec)? == Some(true) {
            if !noisy {
                return Err(CliError::setting(
                    path,
                    "confidence.method",
                    "the bootstrap perturbs the measured samples with fresh noise of their own level: it needs a [noise] table (a noise-free run identifies from the exact state)",
                ));
            }
            return Self::from_spec(path, spec, law, Update::Interpolated);
        }
        let plan = Self::from_spec(path, spec, law, Update::Interpolated)?;
        if solver.fixed().is_some() || !matches!(plan, Self::On(_)) {
            return Ok(plan);
        }
        let why = format!(
            "`simulation.integrator = \"{}\"` takes steps of its own length, and the intervals' regression takes the state linear between steps: use euler, heun or rk4",
            solver.name()
        );
        if spec.is_some() {
            return Err(CliError::setting(path, "confidence", why));
        }
        Ok(Self::Off(why))
    }

    /// The block length when intervals are on.
    pub fn block_length(&self) -> Option<f64> {
        match self {
            Self::On(c) => Some(c.block_length),
            Self::Off(_) => None,
        }
    }
}

/// The blocks of the regression that `simulate` runs beside the identifier:
/// those of the intervals, or for a gate alone (which needs only the
/// information they sum) the default 10/λ.
pub fn regression_blocks(plan: &ConfidencePlan, gate: bool, law: &LawModel) -> Option<f64> {
    match (plan.block_length(), &law.base) {
        (Some(length), _) => Some(length),
        (None, BaseLaw::LeastSquares { lambda, .. }) if gate => {
            Some(BLOCKS_OF_TIME_CONSTANTS / lambda)
        }
        _ => None,
    }
}

/// The confidence of an estimate, p entries each, from the core's
/// `Confidence` (Student-t intervals of the block jackknife).
#[derive(Debug, Clone, PartialEq)]
pub struct Intervals {
    /// The t distribution's degrees of freedom (B − 1).
    pub degrees_of_freedom: f64,
    /// The standard error of each parameter.
    pub standard_errors: Vec<f64>,
    /// The lower ends.
    pub lower: Vec<f64>,
    /// The upper ends.
    pub upper: Vec<f64>,
    /// The covariance of θ̂, p rows of p (for model.json).
    pub covariance: Vec<Vec<f64>>,
}

/// The intervals of `summary.json`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ConfidenceReport {
    /// How they were computed.
    pub method: &'static str,
    /// Their coverage.
    pub level: f64,
    /// The jackknife's block length.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub block_length: Option<f64>,
    /// The jackknife's blocks of the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub blocks: Option<usize>,
    /// The bootstrap's replicates.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replicates: Option<usize>,
    /// The bootstrap's noise σ per state, and whether it was estimated from
    /// the record (rather than given).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_std: Option<Vec<f64>>,
    /// Whether `noise_std` was estimated from the record.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_estimated: Option<bool>,
    /// The bootstrap's mean replicate minus θ̂, per parameter: against the
    /// standard errors (its own sampling error is about 1/√K of them), a
    /// large shift says θ̂ is not in the first-order regime the bootstrap
    /// assumes (theory §8.6).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replicate_shift: Option<Vec<f64>>,
    /// The t distribution's degrees of freedom.
    pub degrees_of_freedom: f64,
    /// The standard error of each parameter, in the order of `names`.
    pub standard_errors: Vec<f64>,
    /// The intervals' lower ends.
    pub lower: Vec<f64>,
    /// The intervals' upper ends.
    pub upper: Vec<f64>,
    /// Whether each interval holds the true θ (`simulate`, when the plant
    /// lies in the parameterisation's span).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub covers_truth: Option<Vec<bool>>,
    /// The covariance, p rows of p: written to model.json, not the summary.
    #[serde(skip)]
    pub covariance: Vec<Vec<f64>>,
}

/// The method named in the summary.
pub const METHOD: &str = "block jackknife of the least-squares estimate (theory §8.2)";

/// The method named in the summary for the bootstrap.
pub const BOOTSTRAP_METHOD: &str =
    "noise-perturbation bootstrap (theory §8.6): for any law; measured calibrated for the Lyapunov, normalised Lyapunov and normalised-gradient laws once converged; not covering the transient or coloured noise";

/// Why the running intervals are off when the bootstrap computes them at the end.
pub const BOOTSTRAP_PENDING: &str =
    "the intervals are the bootstrap's (confidence.method = \"bootstrap\"), computed once at the end of the run";

/// The method named in the summary for the normalised gradient.
pub const GRADIENT_METHOD: &str =
    "block jackknife of the normalised gradient's sensitivities (theory §8.2): conservative once converged, not covering the transient";

impl ConfidenceReport {
    /// The report of `intervals` by `method` at `level`, without the
    /// settings of either method.
    fn of(method: &'static str, level: f64, intervals: Intervals) -> Self {
        Self {
            method,
            level,
            block_length: None,
            blocks: None,
            replicates: None,
            noise_std: None,
            noise_estimated: None,
            replicate_shift: None,
            degrees_of_freedom: intervals.degrees_of_freedom,
            standard_errors: intervals.standard_errors,
            lower: intervals.lower,
            upper: intervals.upper,
            covers_truth: None,
            covariance: intervals.covariance,
        }
    }

    /// The report of `intervals` from `blocks` blocks with `settings`.
    pub fn new(settings: &ConfidenceModel, blocks: usize, intervals: Intervals) -> Self {
        Self {
            block_length: Some(settings.block_length),
            blocks: Some(blocks),
            ..Self::of(settings.method.description(), settings.level, intervals)
        }
    }

    /// Sets [`covers_truth`](Self::covers_truth) against the true θ.
    pub fn check_truth(&mut self, theta: &[f64]) {
        self.covers_truth = Some(
            theta
                .iter()
                .zip(self.lower.iter().zip(&self.upper))
                .map(|(t, (lo, hi))| lo <= t && t <= hi)
                .collect(),
        );
    }

    /// The report of the bootstrap's `intervals` from `model`, with the
    /// noise σ it used and the replicates' mean shift from θ̂.
    pub fn bootstrap(
        model: &BootstrapModel,
        noise_std: Vec<f64>,
        replicate_shift: Vec<f64>,
        intervals: Intervals,
    ) -> Self {
        Self {
            replicates: Some(model.replicates),
            noise_estimated: Some(model.noise.is_none()),
            noise_std: Some(noise_std),
            replicate_shift: Some(replicate_shift),
            ..Self::of(BOOTSTRAP_METHOD, model.level, intervals)
        }
    }

    /// Prints the intervals of the first `limit` parameters.
    pub fn print(&self, names: &[String], theta: &[f64], limit: usize) {
        let from = match (self.blocks, self.block_length, self.replicates) {
            (Some(b), Some(l), _) => format!("{b} blocks of {l}"),
            (_, _, Some(k)) => format!(
                "bootstrap of {k} replicates, noise σ {} {:?}",
                if self.noise_estimated == Some(true) {
                    "estimated"
                } else {
                    "given"
                },
                self.noise_std.as_deref().unwrap_or(&[])
            ),
            _ => String::new(),
        };
        println!(
            "  {:.0} % intervals ({from}, {} degrees of freedom):",
            100.0 * self.level,
            self.degrees_of_freedom
        );
        if let Some(shift) = &self.replicate_shift {
            let far: Vec<&str> = names
                .iter()
                .zip(shift.iter().zip(&self.standard_errors))
                .filter(|(_, (d, se))| d.abs() > **se)
                .map(|(n, _)| n.as_str())
                .collect();
            if !far.is_empty() {
                println!(
                    "    warning: the replicates' mean is more than a standard error from θ̂ for {}: θ̂ may not have converged, or the noise is too large for the bootstrap's first-order model (theory §8.6)",
                    far.join(", ")
                );
            }
        }
        for (i, name) in names.iter().enumerate().take(limit) {
            let covers = match self.covers_truth.as_ref().and_then(|c| c.get(i)) {
                Some(true) => "  covers θ",
                Some(false) => "  MISSES θ",
                None => "",
            };
            println!(
                "    {name:<12} {:>12.6e} ± {:.3e}  [{:.6e}, {:.6e}]{covers}",
                theta[i],
                0.5 * (self.upper[i] - self.lower[i]),
                self.lower[i],
                self.upper[i]
            );
        }
        if let Some(c) = &self.covers_truth {
            println!(
                "    {} of {} intervals hold the true θ",
                c.iter().filter(|&&b| b).count(),
                c.len()
            );
        }
        if names.len() > limit {
            println!("    … {} more in summary.json", names.len() - limit);
        }
    }
}

/// The `[gate]` table: one parameter reported only once the hard bound of
/// noise-free least squares over a prior box (theory §8.3b) certifies it to
/// within `band`, its initial estimate held until then (theory §8.4).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GateSpec {
    /// The parameter, by its name in `names` (e.g. `omega_z`, `A[1][0]`).
    pub parameter: String,
    /// The prior box: |θᵢ − θ̂ᵢ(0)| ≤ prior·|θ̂ᵢ(0)| for every parameter.
    pub prior: f64,
    /// The error certified once reported, relative to the true value.
    pub band: f64,
    /// For noisy data: open only once the `[confidence]` interval of the
    /// parameter is inside the band too (the bound alone assumes no noise).
    #[serde(default)]
    pub statistical: bool,
}

/// The gate of a run, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct GateModel {
    /// The gated parameter's index and name.
    pub index: usize,
    /// Its name.
    pub name: String,
    /// The relative half-width of the prior box.
    pub prior: f64,
    /// The relative error certified.
    pub band: f64,
    /// Whether the `[confidence]` interval must be inside the band too.
    pub statistical: bool,
}

impl GateModel {
    /// Checks `spec` (the `[gate]` table of `path`) against the law and the
    /// parameter names. The bound holds for least squares without
    /// forgetting or resetting, where θ̃(t) = Γ(t)Γ₀⁻¹θ̃(0) on noise-free data.
    ///
    /// # Errors
    ///
    /// [`CliError::Setting`] at `gate` for another law, at `gate.parameter`
    /// for a name not in `names`, at `gate.prior` and `gate.band` for values
    /// that are not finite and > 0 (the band also < 1).
    pub fn from_spec(
        path: &Path,
        spec: &GateSpec,
        law: &LawModel,
        names: &[String],
        theta0: &[f64],
    ) -> Result<Self, CliError> {
        if !matches!(
            law.base,
            BaseLaw::LeastSquares {
                forgetting: None,
                resetting: None,
                ..
            }
        ) {
            return Err(CliError::setting(
                path,
                "gate",
                "the gate's bound is that of least squares: law.type = \"least_squares\" without forgetting or resetting (theory §8.3b)",
            ));
        }
        let Some(index) = names.iter().position(|n| *n == spec.parameter) else {
            return Err(CliError::setting(
                path,
                "gate.parameter",
                format!(
                    "`{}` is not a parameter; the parameters are {}",
                    spec.parameter,
                    names.join(", ")
                ),
            ));
        };
        if !(spec.prior.is_finite() && spec.prior > 0.0) {
            return Err(CliError::setting(
                path,
                "gate.prior",
                format!("must be finite and > 0, got {}", spec.prior),
            ));
        }
        if !(spec.band > 0.0 && spec.band < 1.0) {
            return Err(CliError::setting(
                path,
                "gate.band",
                format!("must be in (0, 1), got {}", spec.band),
            ));
        }
        // The box is relative to θ̂(0): a zero entry would claim that
        // parameter known exactly, and the bound would certify nothing.
        let zero: Vec<&str> = names
            .iter()
            .zip(theta0)
            .filter(|(_, v)| **v == 0.0)
            .map(|(n, _)| n.as_str())
            .collect();
        if !zero.is_empty() {
            return Err(CliError::setting(
                path,
                "gate.prior",
                format!(
                    "the prior box is ±prior·|θ̂(0)|, and θ̂(0) is 0 for {}: it would claim them known exactly; give identifier.theta0 (or a_hat0/b_hat0) with the prior's values",
                    zero.join(", ")
                ),
            ));
        }
        Ok(Self {
            index,
            name: spec.parameter.clone(),
            prior: spec.prior,
            band: spec.band,
            statistical: spec.statistical,
        })
    }

    /// Checks that a statistical gate has the intervals it waits for.
    ///
    /// # Errors
    ///
    /// [`CliError::Setting`] at `gate.statistical` when `plan` is off (with
    /// its reason) or its intervals are not least squares' own.
    pub fn check_intervals(&self, path: &Path, plan: &ConfidencePlan) -> Result<(), CliError> {
        if !self.statistical {
            return Ok(());
        }
        match plan {
            ConfidencePlan::On(c) if c.method == Method::LeastSquares => Ok(()),
            ConfidencePlan::On(_) => Err(CliError::setting(
                path,
                "gate.statistical",
                "waits for the jackknife intervals of least squares, and this run's are another method's",
            )),
            ConfidencePlan::Off(why) => Err(CliError::setting(
                path,
                "gate.statistical",
                format!("waits for the intervals of [confidence], and this run has none: {why}"),
            )),
        }
    }

    /// The band of the core's gate: a half-width h ≤ r·|θ̂| with
    /// r = band/(1 + band) gives |θ̂ − θ| ≤ h ≤ r(|θ| + |θ̂ − θ|), so
    /// |θ̂ − θ| ≤ band·|θ|.
    pub fn core_band(&self) -> Band {
        Band::Relative(self.band / (1.0 + self.band))
    }
}

/// The gate in `summary.json`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct GateReport {
    /// The gated parameter.
    pub parameter: String,
    /// The prior box's relative half-width.
    pub prior: f64,
    /// The relative error certified once reported.
    pub band: f64,
    /// The value held until the gate opened: θ̂ᵢ(0).
    pub held: f64,
    /// When the gate opened; null if it never did.
    pub trusted_since: Option<f64>,
    /// The value reported at the last sample.
    pub reported_final: f64,
    /// The bound's half-width at the last sample the gate took.
    pub half_width_final: f64,
    /// Whether the gate also waited for the `[confidence]` interval.
    pub statistical: bool,
    /// The interval half-width the gate took at the last sample it took
    /// (null if none).
    pub interval_half_width_final: Option<f64>,
    /// Why the gate was frozen (at a gap), if it was.
    pub void: Option<String>,
}

impl GateReport {
    /// Prints the gate's outcome.
    pub fn print(&self) {
        if let Some(why) = &self.void {
            println!("  gate VOID: {why}");
        }
        match self.trusted_since {
            Some(t) if self.statistical => println!(
                "  gate: {} reported from t = {t} on (the noise-free bound and the [confidence] interval both within {} %), final {:.9e}",
                self.parameter,
                100.0 * self.band,
                self.reported_final
            ),
            Some(t) => println!(
                "  gate: {} reported from t = {t} on (within {} % of the truth if the data are noise-free and the prior box holds), final {:.9e}",
                self.parameter,
                100.0 * self.band,
                self.reported_final
            ),
            None => println!(
                "  gate: {} NOT certified within {} % (bound ±{:.3e}{} at the end); the prior {} is held",
                self.parameter,
                100.0 * self.band,
                self.half_width_final,
                match (self.statistical, self.interval_half_width_final) {
                    (true, Some(h)) => format!(", interval ±{h:.3e}"),
                    (true, None) => ", no interval yet".to_string(),
                    (false, _) => String::new(),
                },
                self.held
            ),
        }
    }
}

/// The intervals along a run: the plan, which can be turned off part way
/// (with its reason), and the standard errors and half-widths at each
/// recorded row. `identify` and `simulate` keep theirs in one of these.
#[derive(Debug, Clone)]
pub struct IntervalTrack {
    plan: ConfidencePlan,
    /// Per recorded row: the standard errors and the half-widths.
    rows: Vec<Option<RowIntervals>>,
    /// The last ones computed, and the block count they are of: computed
    /// again when a block is added, not at every row.
    now: (usize, Option<RowIntervals>),
}

/// The standard errors and the half-widths at one row.
type RowIntervals = (Vec<f64>, Vec<f64>);

/// What an [`IntervalTrack`] ends in.
#[derive(Debug, Clone, Default)]
pub struct IntervalsFinished {
    /// The intervals at the end, for `summary.confidence`.
    pub report: Option<ConfidenceReport>,
    /// Why there are none, when there are none.
    pub note: Option<String>,
    /// The standard errors at each row (the last one the report's), with
    /// intervals on.
    pub sd_rows: Option<Vec<Option<Vec<f64>>>>,
    /// The half-widths at each row, with intervals on.
    pub half_rows: Option<Vec<Option<Vec<f64>>>>,
}

impl IntervalsFinished {
    /// The intervals of `report` at the end of a run of `rows` recorded rows
    /// (the bootstrap's, which are of θ̂(T) only): the standard errors and
    /// half-widths on the last row, the others empty.
    pub fn at_end(rows: usize, report: ConfidenceReport) -> Self {
        let last = |v: Vec<f64>| {
            let mut col = vec![None; rows.saturating_sub(1)];
            col.push(Some(v));
            Some(col)
        };
        Self {
            sd_rows: last(report.standard_errors.clone()),
            half_rows: last(half_widths(&report.lower, &report.upper)),
            report: Some(report),
            note: None,
        }
    }
}

impl IntervalTrack {
    /// A run with `plan`.
    pub fn new(plan: ConfidencePlan) -> Self {
        Self {
            plan,
            rows: Vec::new(),
            now: (0, None),
        }
    }

    /// The plan now.
    pub fn plan(&self) -> &ConfidencePlan {
        &self.plan
    }

    /// Whether the intervals are on.
    pub fn is_on(&self) -> bool {
        matches!(self.plan, ConfidencePlan::On(_))
    }

    /// Turns the intervals off for `reason` (warned on stderr), dropping
    /// the rows so far.
    pub fn off(&mut self, reason: String) {
        if self.is_on() {
            eprintln!("warning: no confidence intervals: {reason}");
            self.plan = ConfidencePlan::Off(reason);
            self.rows.clear();
        }
    }

    /// The half-width of parameter `index`'s interval as last computed
    /// ([`refresh`](Self::refresh)), if there was one and intervals are on.
    pub fn half_width(&self, index: usize) -> Option<f64> {
        if !self.is_on() {
            return None;
        }
        self.now
            .1
            .as_ref()
            .and_then(|(_, half)| half.get(index).copied())
    }

    /// Records a row, with intervals on: those of `intervals` (called with
    /// the level) when the regression has `blocks` blocks, a number it did not
    /// have at the last row; none with too few blocks.
    pub fn record(
        &mut self,
        blocks: usize,
        intervals: impl FnOnce(f64) -> Option<Result<Intervals, adaptid_core::Error>>,
    ) {
        if self.refresh(blocks, intervals) {
            self.rows.push(self.now.1.clone());
        }
    }

    /// Computes the intervals again (with `intervals`, called with the level)
    /// if the regression now has `blocks` blocks, a number it did not have
    /// when they were last computed; false with intervals off. A statistical
    /// gate calls it at every sample, a row at every record.
    pub fn refresh(
        &mut self,
        blocks: usize,
        intervals: impl FnOnce(f64) -> Option<Result<Intervals, adaptid_core::Error>>,
    ) -> bool {
        let ConfidencePlan::On(c) = self.plan else {
            return false;
        };
        if blocks != self.now.0 {
            let now = match intervals(c.level) {
                Some(Ok(i)) => Some((i.standard_errors, half_widths(&i.lower, &i.upper))),
                _ => None,
            };
            self.now = (blocks, now);
        }
        true
    }

    /// The intervals at the end of a run of `rows` recorded rows, from
    /// `blocks` blocks: `last` (called with the level, with intervals on)
    /// gives them; a run that cannot says why. The rows the track did not
    /// record (the last one, written whatever the recording interval) are
    /// empty but for the last, which has the report's standard errors.
    pub fn finish(
        mut self,
        rows: usize,
        blocks: usize,
        last: impl FnOnce(f64) -> Option<Result<Intervals, adaptid_core::Error>>,
    ) -> IntervalsFinished {
        let c = match &self.plan {
            ConfidencePlan::On(c) => *c,
            ConfidencePlan::Off(why) => {
                return IntervalsFinished {
                    note: Some(why.clone()),
                    ..IntervalsFinished::default()
                }
            }
        };
        let (report, note) = match last(c.level) {
            Some(Ok(intervals)) => (Some(ConfidenceReport::new(&c, blocks, intervals)), None),
            Some(Err(e)) => {
                let why = format!("{e} (block_length = {})", c.block_length);
                eprintln!("warning: no confidence intervals: {why}");
                (None, Some(why))
            }
            None => (None, Some("the law has no covariance".into())),
        };
        self.rows.resize(rows, None);
        if let Some(last) = self.rows.last_mut() {
            *last = report
                .as_ref()
                .map(|r| (r.standard_errors.clone(), half_widths(&r.lower, &r.upper)));
        }
        let (sd, half) = self
            .rows
            .into_iter()
            .map(|r| match r {
                Some((sd, half)) => (Some(sd), Some(half)),
                None => (None, None),
            })
            .unzip();
        IntervalsFinished {
            report,
            note,
            sd_rows: Some(sd),
            half_rows: Some(half),
        }
    }
}

/// (upper − lower)/2 of each interval.
fn half_widths(lower: &[f64], upper: &[f64]) -> Vec<f64> {
    lower
        .iter()
        .zip(upper)
        .map(|(lo, hi)| 0.5 * (hi - lo))
        .collect()
}

/// A gated parameter along a run: the core's gate (holding θ̂ᵢ(0) until it
/// opens), the bound's last half-width, the reported value at each recorded
/// row, and why the gate was frozen, if it was.
#[derive(Debug, Clone)]
pub struct GateTrack {
    model: GateModel,
    gate: ConfidenceGate,
    held: f64,
    half_width: f64,
    /// The latest `[confidence]` half-width of the parameter, for a
    /// statistical gate (none before the jackknife has its blocks).
    interval: Option<f64>,
    /// The interval half-width the statistical gate took at its last sample.
    taken: Option<f64>,
    rows: Vec<f64>,
    void: Option<String>,
}

impl GateTrack {
    /// The gate of `model`, holding `held` (θ̂ᵢ(0)).
    pub fn new(model: GateModel, held: f64) -> Self {
        Self {
            gate: ConfidenceGate::new(held, model.core_band())
                .expect("the band was checked in (0, 1) and θ̂(0) is finite"),
            model,
            held,
            half_width: f64::INFINITY,
            interval: None,
            taken: None,
            rows: Vec::new(),
            void: None,
        }
    }

    /// The gated parameter's index, while the gate takes bounds (not void).
    pub fn taking(&self) -> Option<usize> {
        self.void.is_none().then_some(self.model.index)
    }

    /// Takes the bound on the parameter at time `t`.
    ///
    /// # Errors
    ///
    /// The core gate's, for a bound it cannot take.
    pub fn push(&mut self, t: f64, bound: &Interval) -> Result<(), adaptid_core::Error> {
        if self.void.is_some() {
            return Ok(());
        }
        self.half_width = bound.half_width;
        if !self.model.statistical {
            return self.gate.push(t, bound).map(|_| ());
        }
        // Inside the band only if both are: the wider of the two. Before the
        // jackknife has its blocks there is no interval and the prior is held;
        // once open the gate reports θ̂ whatever the widths.
        let half_width = match self.interval {
            Some(interval) => {
                self.taken = Some(interval);
                bound.half_width.max(interval)
            }
            None if self.gate.trusted() => bound.half_width,
            None => return Ok(()),
        };
        let taken = Interval {
            half_width,
            ..*bound
        };
        self.gate.push(t, &taken).map(|_| ())
    }

    /// Takes the parameter's latest `[confidence]` interval half-width
    /// (`None` while there is none), which a statistical gate waits for.
    pub fn interval(&mut self, half_width: Option<f64>) {
        if self.model.statistical {
            self.interval = half_width.filter(|h| h.is_finite());
        }
    }

    /// The gated parameter's index (for its interval).
    pub fn index(&self) -> usize {
        self.model.index
    }

    /// Whether the gate waits for the `[confidence]` interval.
    pub fn statistical(&self) -> bool {
        self.model.statistical
    }

    /// The intervals a statistical gate waits for were turned off (`why`):
    /// the gate is frozen where it stands. Warned on stderr; kept in the report.
    pub fn intervals_off(&mut self, why: &str) {
        if self.model.statistical {
            self.freeze(format!(
                "the intervals the statistical gate waits for were turned off ({why}); the gate is frozen from there"
            ));
        }
    }

    /// Freezes the gate: `at` broke the noise-free record the bound needs
    /// (a gap, say). Warned on stderr; kept in the report.
    pub fn void(&mut self, at: String) {
        self.freeze(format!(
            "{at} broke the noise-free record the bound needs; the gate is frozen from there"
        ));
    }

    /// Freezes the gate for `why` (the first reason only), warned on stderr.
    fn freeze(&mut self, why: String) {
        if self.void.is_none() {
            eprintln!("warning: {why}");
            self.void = Some(why);
        }
    }

    /// Records the reported value at a row.
    pub fn record(&mut self) {
        self.rows.push(self.gate.reported());
    }

    /// The report of a run of `rows` recorded rows, and the column
    /// `gated_<name>` (the rows not recorded get the value reported at the end).
    pub fn finish(mut self, rows: usize) -> (GateReport, (String, Vec<f64>)) {
        self.rows.resize(rows, self.gate.reported());
        let report = GateReport {
            parameter: self.model.name.clone(),
            prior: self.model.prior,
            band: self.model.band,
            held: self.held,
            trusted_since: self.gate.trusted_since(),
            reported_final: self.gate.reported(),
            half_width_final: self.half_width,
            statistical: self.model.statistical,
            interval_half_width_final: self.taken,
            void: self.void,
        };
        (report, (self.model.name, self.rows))
    }
}
