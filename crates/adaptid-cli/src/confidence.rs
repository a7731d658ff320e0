//! Confidence intervals in the files (theory §8.2): the `[confidence]` table
//! checked against the law, and the intervals as `summary.json` carries them.
//! The arithmetic is the core's `BlockConfidence`, run beside the identifier
//! in [`crate::sized`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use adaptid_core::confidence::{Band, MAX_LEVEL};

use crate::config::Update;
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
}

/// The default coverage of the intervals.
pub const DEFAULT_LEVEL: f64 = 0.95;

/// Blocks of this many filter time constants 1/λ: much longer than the
/// filters' memory, so that the blocks' sums are nearly independent (theory
/// §8.2 asks for 5/λ or more; the calibration tests use 10/λ).
pub const BLOCKS_OF_TIME_CONSTANTS: f64 = 10.0;

/// The confidence settings of a run, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceModel {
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
    /// (theory §8.2); there they are on by default. Asking for them with
    /// another law is an error at `confidence`, since the other laws' θ̂ has no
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
        if update == Update::Held {
            // The jackknife's regression takes x and u linear between samples.
            let why = "the intervals' regression takes the samples linear between them: they need run.update = \"interpolated\"";
            if asked {
                return Err(CliError::setting(path, "confidence", why));
            }
            return Ok(Self::Off(why.into()));
        }
        let lambda = match &law.base {
            BaseLaw::LeastSquares {
                lambda,
                forgetting: None,
                resetting: None,
                ..
            } => *lambda,
            other => {
                let why = match other {
                    BaseLaw::LeastSquares { .. } => {
                        "with forgetting or resetting, Γ(t) is no longer the inverse information the intervals are computed from"
                    }
                    _ => "this law's θ̂ has no covariance of its own; intervals are calibrated for law.type = \"least_squares\" without forgetting or resetting (theory §8.2)",
                };
                if asked {
                    return Err(CliError::setting(path, "confidence", why));
                }
                return Ok(Self::Off(why.into()));
            }
        };
        let spec = spec.cloned().unwrap_or_default();
        let level = spec.level.unwrap_or(DEFAULT_LEVEL);
        if !(level > 0.0 && level <= MAX_LEVEL) {
            return Err(CliError::setting(
                path,
                "confidence.level",
                format!("must be in (0, 1), got {level}"),
            ));
        }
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
            level,
            block_length,
        }))
    }

    /// The block length when intervals are on.
    pub fn block_length(&self) -> Option<f64> {
        match self {
            Self::On(c) => Some(c.block_length),
            Self::Off(_) => None,
        }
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
}

/// The intervals of `summary.json`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ConfidenceReport {
    /// How they were computed.
    pub method: &'static str,
    /// Their coverage.
    pub level: f64,
    /// The jackknife's block length.
    pub block_length: f64,
    /// The blocks of the run.
    pub blocks: usize,
    /// The t distribution's degrees of freedom.
    pub degrees_of_freedom: f64,
    /// The standard error of each parameter, in the order of `names`.
    pub standard_errors: Vec<f64>,
    /// The intervals' lower ends.
    pub lower: Vec<f64>,
    /// The intervals' upper ends.
    pub upper: Vec<f64>,
}

/// The method named in the summary.
pub const METHOD: &str = "block jackknife of the least-squares estimate (theory §8.2)";

impl ConfidenceReport {
    /// The report of `intervals` from `blocks` blocks with `settings`.
    pub fn new(settings: &ConfidenceModel, blocks: usize, intervals: Intervals) -> Self {
        Self {
            method: METHOD,
            level: settings.level,
            block_length: settings.block_length,
            blocks,
            degrees_of_freedom: intervals.degrees_of_freedom,
            standard_errors: intervals.standard_errors,
            lower: intervals.lower,
            upper: intervals.upper,
        }
    }

    /// Prints the intervals of the first `limit` parameters.
    pub fn print(&self, names: &[String], theta: &[f64], limit: usize) {
        println!(
            "  {:.0} % intervals ({} blocks of {}, {} degrees of freedom):",
            100.0 * self.level,
            self.blocks,
            self.block_length,
            self.degrees_of_freedom
        );
        for (i, name) in names.iter().enumerate().take(limit) {
            println!(
                "    {name:<12} {:>12.6e} ± {:.3e}  [{:.6e}, {:.6e}]",
                theta[i],
                0.5 * (self.upper[i] - self.lower[i]),
                self.lower[i],
                self.upper[i]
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
        })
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
    /// Why the gate was frozen (at a gap), if it was.
    pub void: Option<String>,
}
