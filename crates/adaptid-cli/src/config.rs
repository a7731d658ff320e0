//! The TOML files: a scenario for `simulate` and an identification setup for
//! `identify`. Every table rejects unknown keys, so a misspelt key is an error
//! with its line and column rather than a silently ignored setting.
//!
//! Each choice (plant, parameterisation, law, integrator, signal) is a tagged
//! enum, so a new one is one variant here and one arm where it is built.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::CliError;

/// A matrix given as rows of numbers.
pub type Rows = Vec<Vec<f64>>;

/// A square matrix given compactly: a number c (c·I), a list (the diagonal) or rows.
#[derive(Debug, Clone, Deserialize, PartialEq, Serialize)]
#[serde(
    untagged,
    expecting = "a number c (for c·I), a list of numbers (the diagonal) or a list of rows"
)]
pub enum SquareSpec {
    /// c·I.
    Scalar(f64),
    /// diag(d).
    Diagonal(Vec<f64>),
    /// The full matrix, row by row.
    Full(Rows),
}

/// A scenario for `adaptid simulate`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The plant that generates the data.
    pub plant: PlantSpec,
    /// How the unknown parameters enter A and B; every entry of A by default.
    #[serde(default)]
    pub parameterisation: ParSpec,
    /// A_m, the Lyapunov weight and the initial estimate.
    pub identifier: IdentifierSpec,
    /// The adaptive law.
    pub law: LawSpec,
    /// One signal per input channel.
    pub excitation: Vec<SignalSpec>,
    /// Measurement noise on the state the identifier sees.
    pub noise: Option<NoiseSpec>,
    /// Integrator, step, horizon and recording.
    pub simulation: SimulationSpec,
    /// Confidence intervals of the estimate (theory §8.2), as in `identify`.
    #[serde(default)]
    pub confidence: Option<crate::confidence::ConfidenceSpec>,
    /// One parameter reported only once its bound is inside a band, as in `identify`.
    #[serde(default)]
    pub gate: Option<crate::confidence::GateSpec>,
}

/// The plant ẋ = Ax + Bu.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlantSpec {
    /// A and B given as rows.
    Linear {
        /// A (n×n).
        a: Rows,
        /// B (n×m).
        b: Rows,
    },
    /// The gyroscope of the source paper, (2.8), by its nondimensional parameters.
    Gyroscope {
        /// ω_x².
        wx2: f64,
        /// ω_y².
        wy2: f64,
        /// ω_xy.
        wxy: f64,
        /// d_xx.
        dxx: f64,
        /// d_yy.
        dyy: f64,
        /// d_xy.
        dxy: f64,
        /// Ω_z.
        omega_z: f64,
    },
    /// The gyroscope with the paper's Section 4 values.
    Paper {},
}

/// How θ enters A(θ) and B(θ) (theory §1).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ParSpec {
    /// Every entry of A unknown, B known (the paper's case).
    FullMatrix {
        /// The known B; in a scenario it defaults to the plant's.
        b: Option<Rows>,
    },
    /// Every entry of A and B unknown.
    FullAb {},
    /// Listed entries unknown, the others fixed at known values.
    Masked {
        /// Known A₀; in a scenario it defaults to the plant's A.
        a0: Option<Rows>,
        /// Known B₀; in a scenario it defaults to the plant's B.
        b0: Option<Rows>,
        /// The unknown entries, such as "A[1][0]" or "B[3][1]" (from 0).
        unknown: Vec<String>,
    },
    /// A(θ) = A₀ + Σ θᵢAᵢ, B(θ) = B₀ + Σ θᵢBᵢ.
    Affine {
        /// A₀ (zero if absent).
        a0: Option<Rows>,
        /// B₀ (zero if absent).
        b0: Option<Rows>,
        /// One direction (Aᵢ, Bᵢ) per parameter.
        directions: Vec<DirectionSpec>,
    },
}

impl Default for ParSpec {
    fn default() -> Self {
        Self::FullMatrix { b: None }
    }
}

/// One parameter of an affine parameterisation.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DirectionSpec {
    /// The column name of this parameter in the outputs (`theta<i>` if absent).
    pub name: Option<String>,
    /// Aᵢ (zero if absent).
    pub a: Option<Rows>,
    /// Bᵢ (zero if absent).
    pub b: Option<Rows>,
}

/// The identifier (3.3): A_m, Q or P, and the initial estimates.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifierSpec {
    /// A_m, Hurwitz.
    pub a_m: SquareSpec,
    /// Q = Qᵀ > 0; P is solved from A_mᵀP + PA_m = −Q (3.10). Q = I if neither is given.
    pub q: Option<SquareSpec>,
    /// P = Pᵀ > 0 given directly.
    pub p: Option<SquareSpec>,
    /// θ̂(0), one value per parameter.
    pub theta0: Option<Vec<f64>>,
    /// Â(0), projected onto the parameterisation.
    pub a_hat0: Option<Rows>,
    /// B̂(0), projected onto the parameterisation (with `a_hat0`).
    pub b_hat0: Option<Rows>,
    /// θ̂(0) = s·θ, a multiple of the true parameters (scenarios only).
    pub initial_scale: Option<f64>,
    /// x̂(0); zero by default.
    pub x_hat0: Option<Vec<f64>>,
}

/// The adaptive law.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum LawSpec {
    /// θ̂̇ = ΓΦᵀPε (3.6).
    Lyapunov {
        /// Γ: a number, the diagonal or the full matrix; 1 by default.
        #[serde(default = "unit_gain")]
        gamma: SquareSpec,
        /// A robust modification (theory §4); none by default.
        modification: Option<ModificationSpec>,
    },
    /// The same law with n_s² = α(xᵀx + uᵀu) and + n_s²ε in the identifier (theory §2).
    NormalisedLyapunov {
        /// Γ; 1 by default.
        #[serde(default = "unit_gain")]
        gamma: SquareSpec,
        /// α > 0.
        alpha: f64,
        /// A robust modification (theory §4); none by default.
        modification: Option<ModificationSpec>,
    },
    /// The normalised gradient on the filtered model (theory §3).
    NormalisedGradient {
        /// Γ; 1 by default.
        #[serde(default = "unit_gain")]
        gamma: SquareSpec,
        /// The filter pole λ > 0.
        lambda: f64,
        /// The normalisation weight α > 0: m² = 1 + α|Φ_f|².
        alpha: f64,
        /// A robust modification (theory §4); none by default.
        modification: Option<ModificationSpec>,
    },
    /// Least squares on the filtered model (theory §3): pure, with bounded
    /// forgetting, with covariance resetting, or both.
    LeastSquares {
        /// Γ(0) = Γ₀ = Γ₀ᵀ > 0.
        gamma0: SquareSpec,
        /// The filter pole λ > 0.
        lambda: f64,
        /// The normalisation weight α > 0.
        alpha: f64,
        /// Bounded forgetting Γ̇ += βΓ while tr Γ < R₀; none by default.
        forgetting: Option<ForgettingSpec>,
        /// Covariance resetting Γ ← Γ₀ when λ_min(Γ) < ρ₀; none by default.
        resetting: Option<f64>,
        /// A robust modification (theory §4); none by default.
        modification: Option<ModificationSpec>,
    },
}

impl LawSpec {
    /// The modification, if one is given.
    pub fn modification(&self) -> Option<&ModificationSpec> {
        match self {
            Self::Lyapunov { modification, .. }
            | Self::NormalisedLyapunov { modification, .. }
            | Self::NormalisedGradient { modification, .. }
            | Self::LeastSquares { modification, .. } => modification.as_ref(),
        }
    }
}

/// Bounded forgetting of least squares.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ForgettingSpec {
    /// The forgetting factor β > 0.
    pub beta: f64,
    /// The bound R₀ > 0 on tr Γ.
    pub bound: f64,
}

/// A robust modification of θ̂̇ = Γg (theory §4), composed with any law.
#[derive(Debug, Clone, Deserialize, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ModificationSpec {
    /// θ̂̇ = Γ(g − σθ̂).
    FixedSigma {
        /// σ > 0.
        sigma: f64,
    },
    /// σ switched on as |θ̂| passes M₀ (Ioannou and Sun).
    SwitchingSigma {
        /// σ₀ > 0.
        sigma0: f64,
        /// M₀ > 0, the norm at which leakage starts.
        m0: f64,
        /// q₀ ≥ 1, the exponent of the ramp.
        q0: f64,
    },
    /// θ̂̇ = Γ(g − ν|e|θ̂).
    EModification {
        /// ν > 0.
        nu: f64,
    },
    /// No adaptation while the error measure is below g₀.
    DeadZone {
        /// The width g₀ > 0.
        width: f64,
    },
    /// θ̂ kept in the box lo ≤ θ̂ ≤ hi (one bound per parameter).
    BoxProjection {
        /// Lower bounds.
        lo: Vec<f64>,
        /// Upper bounds.
        hi: Vec<f64>,
    },
    /// θ̂ kept in the ball |θ̂ − c| ≤ r.
    BallProjection {
        /// The centre c; zero by default.
        centre: Option<Vec<f64>>,
        /// The radius r > 0.
        radius: f64,
    },
}

fn unit_gain() -> SquareSpec {
    SquareSpec::Scalar(1.0)
}

/// One input channel's signal.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum SignalSpec {
    /// a·sin(ωt + φ).
    Sinusoid {
        /// a.
        amplitude: f64,
        /// ω, angular.
        frequency: f64,
        /// φ; 0 by default.
        #[serde(default)]
        phase: f64,
    },
    /// Σ aₖ sin(ωₖt + φₖ).
    SumOfSinusoids {
        /// The terms.
        terms: Vec<SinusoidSpec>,
    },
}

/// One term of a sum of sinusoids.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinusoidSpec {
    /// a.
    pub amplitude: f64,
    /// ω, angular.
    pub frequency: f64,
    /// φ; 0 by default.
    #[serde(default)]
    pub phase: f64,
}

/// White Gaussian noise on each measured state, drawn from a seeded generator.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// Standard deviation: one number for every state, or one per state.
    pub std: NoiseLevel,
    /// The generator's seed; the same seed gives the same noise.
    pub seed: u64,
}

/// A noise level for every state or per state.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged, expecting = "a number or a list of numbers, one per state")]
pub enum NoiseLevel {
    /// The same σ for every state.
    All(f64),
    /// One σ per state.
    PerState(Vec<f64>),
}

/// The explicit integrators.
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Forward Euler.
    Euler,
    /// Heun.
    Heun,
    /// Classical RK4.
    #[default]
    Rk4,
}

impl IntegratorKind {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Euler => "euler",
            Self::Heun => "heun",
            Self::Rk4 => "rk4",
        }
    }
}

/// The solvers of `simulate`: the fixed-step integrators, and the adaptive
/// Dormand–Prince 5(4) pair for a noise-free (joint) run.
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// Forward Euler.
    Euler,
    /// Heun.
    Heun,
    /// Classical RK4.
    #[default]
    Rk4,
    /// Dormand–Prince 5(4) with error control (`rtol`, `atol`).
    Dopri5,
    /// Hairer's 8(5,3) pair with error control (`rtol`, `atol`).
    Dop853,
    /// The L-stable Rosenbrock 4(3) pair RODAS4 with error control (`rtol`,
    /// `atol`): for stiff runs, where large gains make the explicit methods'
    /// step limited by stability rather than accuracy.
    Rodas4,
}

impl SolverKind {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self.fixed() {
            Some(kind) => kind.name(),
            None => match self {
                Self::Dop853 => "dop853",
                Self::Rodas4 => "rodas4",
                _ => "dopri5",
            },
        }
    }

    /// The fixed-step integrator, `None` for an adaptive solver.
    pub fn fixed(self) -> Option<IntegratorKind> {
        match self {
            Self::Euler => Some(IntegratorKind::Euler),
            Self::Heun => Some(IntegratorKind::Heun),
            Self::Rk4 => Some(IntegratorKind::Rk4),
            Self::Dopri5 | Self::Dop853 | Self::Rodas4 => None,
        }
    }
}

/// Step, horizon and recording of a scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// The solver; RK4 by default.
    #[serde(default)]
    pub integrator: SolverKind,
    /// The relative tolerance of the adaptive solvers; 1e-6 by default, at
    /// least 10·f64::EPSILON.
    pub rtol: Option<f64>,
    /// The absolute tolerance of the adaptive solvers; 1e-9 by default.
    pub atol: Option<f64>,
    /// The fixed step.
    pub dt: f64,
    /// The horizon T.
    pub t_end: f64,
    /// Interval between rows of estimates.csv; every step by default.
    pub record_every: Option<f64>,
    /// The plant's x(0); zero by default.
    pub x0: Option<Vec<f64>>,
}

/// The setup of `adaptid identify`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifyConfig {
    /// Which columns hold what, and what to do with bad rows.
    pub data: DataSpec,
    /// How the unknown parameters enter A and B.
    pub parameterisation: ParSpec,
    /// A_m, the Lyapunov weight and the initial estimate.
    pub identifier: IdentifierSpec,
    /// The adaptive law.
    pub law: LawSpec,
    /// Integrator and sample handling.
    #[serde(default)]
    pub run: RunSpec,
    /// Confidence intervals of the estimate (theory §8.2).
    #[serde(default)]
    pub confidence: Option<crate::confidence::ConfidenceSpec>,
    /// One parameter reported only once its bound is inside a band.
    #[serde(default)]
    pub gate: Option<crate::confidence::GateSpec>,
}

/// The columns of a data file and the policies for bad rows and gaps.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSpec {
    /// The time column.
    pub time: String,
    /// The state columns, x₀ … x_{n−1} in order.
    pub states: Vec<String>,
    /// The input columns, u₀ … u_{m−1} in order.
    pub inputs: Vec<String>,
    /// What to do with a malformed row, a non-finite value or a time that does not increase.
    #[serde(default)]
    pub bad_sample: Policy,
    /// A time step longer than this is a gap; no gap detection if absent.
    pub max_gap: Option<f64>,
    /// What to do at a gap.
    #[serde(default)]
    pub gap: GapPolicy,
    /// Samples clipped at a rail (a saturated sensor or actuator); no detection if absent.
    pub saturation: Option<SaturationSpec>,
    /// An innovation check of ε = x − x̂ at threshold k (robust standard
    /// deviations); the gross check at k = 1000 is always on.
    pub outliers: Option<OutlierSpec>,
}

/// The innovation check of each sample: `outliers = { k = 6.0, policy = "skip" }`.
#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutlierSpec {
    /// A sample is an outlier when some |εᵢ − median| > k·1.4826·MAD over the
    /// last 64 samples (finite, > 0).
    pub k: f64,
    /// What to do with an outlier: skip (default), stop, or hold (the
    /// component out replaced by its last good value).
    #[serde(default = "skip")]
    pub policy: Policy,
}

fn skip() -> Policy {
    Policy::Skip
}

/// Detection of samples clipped at a rail: `saturation = { limit = 2.5, policy = "skip" }`.
///
/// A clipped value is finite but wrong, so without detection it would bias the
/// estimate silently; with it, the row is handled like a bad sample.
#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SaturationSpec {
    /// A value with |v| ≥ `limit` is taken as clipped (finite, > 0).
    pub limit: f64,
    /// The columns checked, among the state and input columns; all of them if absent.
    pub columns: Option<Vec<String>>,
    /// What to do with a row holding a clipped value: stop (default), skip, or
    /// hold (the clipped values replaced by the last good ones).
    #[serde(default)]
    pub policy: Policy,
}

/// What to do with a bad sample or a gap.
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Policy {
    /// Stop there: the estimates so far are written and the exit code is non-zero.
    #[default]
    Stop,
    /// Drop the sample (for a gap: restart at the next sample without integrating across it).
    Skip,
    /// Use the last good value in its place (for a gap: integrate across it holding the last sample).
    Hold,
}

/// What to do at a gap in the time column (a step longer than `max_gap`).
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GapPolicy {
    /// Stop there: the estimates so far are written and the exit code is non-zero.
    #[default]
    Stop,
    /// Restart at the sample after the gap without integrating across it; θ̂ and
    /// x̂ are kept as they were before the gap.
    Skip,
    /// Integrate across the gap in one step holding the last sample (for short
    /// gaps: a step much longer than the identifier's time constants can diverge,
    /// which stops the run with the estimates before it kept).
    Hold,
    /// Restart at the sample after the gap with θ̂ kept and x̂ reset to the
    /// measured x, so that the stale x̂ does not drive a transient in θ̂.
    Reset,
}

/// How the identifier is advanced between samples.
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Update {
    /// x and u linear between consecutive samples (`update_interpolated`, O(dt²) bias).
    #[default]
    Interpolated,
    /// x and u held at the earlier sample (`update`, O(dt) bias).
    Held,
    /// x linear between consecutive samples, u held at the earlier one: a
    /// zero-order-hold input (a PRBS, a value set per sample, a step), read
    /// as the actuator applied it (`update_interpolated` with u₁ = u₀).
    HeldInputs,
}

/// Integrator and sample handling of `identify`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// The integrator; RK4 by default.
    #[serde(default)]
    pub integrator: IntegratorKind,
    /// Interpolated (default) or held samples.
    #[serde(default)]
    pub update: Update,
    /// Write every k-th sample's estimates; every sample by default.
    pub record_every: Option<usize>,
}

/// Reads and parses a TOML file into `T`, reporting the line and column of any fault.
pub fn load<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, CliError> {
    let bytes = std::fs::read(path).map_err(|source| CliError::Io {
        path: path.to_path_buf(),
        action: "cannot read",
        source,
    })?;
    // Bytes that are not text are located like any other fault of the file.
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let valid = std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default();
        let (line, column) = line_column(valid, valid.len());
        CliError::Config {
            path: path.to_path_buf(),
            line,
            column,
            message: format!(
                "byte 0x{:02x} is not valid UTF-8 text",
                bytes[e.valid_up_to()]
            ),
        }
    })?;
    parse(path, text)
}

/// Parses TOML text that came from `path`.
pub fn parse<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T, CliError> {
    toml::from_str(text).map_err(|e| {
        let (line, column) = e
            .span()
            .map(|s| line_column(text, s.start))
            .unwrap_or((1, 1));
        CliError::Config {
            path: path.to_path_buf(),
            line,
            column,
            message: e.message().trim().to_string(),
        }
    })
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
    }

    #[test]
    fn an_unknown_key_is_located() {
        let text = "[data]\ntime = \"t\"\nstates = [\"x\"]\ninputs = []\ncolums = 3\n";
        let err = parse::<IdentifyConfig>(Path::new("id.toml"), text).unwrap_err();
        let CliError::Config {
            line,
            column,
            message,
            ..
        } = err
        else {
            panic!("{err}")
        };
        assert_eq!((line, column), (5, 1), "{message}");
        assert!(message.contains("unknown field `colums`"), "{message}");
    }

    #[test]
    fn an_unknown_key_inside_a_tagged_table_is_rejected() {
        let text = "type = \"lyapunov\"\ngama = 2.0\n";
        let err = toml::from_str::<LawSpec>(text).unwrap_err();
        assert!(
            err.message().contains("unknown field `gama`"),
            "{}",
            err.message()
        );
    }

    #[test]
    fn square_matrices_take_three_forms() {
        #[derive(Deserialize)]
        struct W {
            a: SquareSpec,
            b: SquareSpec,
            c: SquareSpec,
        }
        let w: W = toml::from_str("a = -20\nb = [1, 2]\nc = [[1, 0], [0, 1]]").unwrap();
        assert_eq!(w.a, SquareSpec::Scalar(-20.0));
        assert_eq!(w.b, SquareSpec::Diagonal(vec![1.0, 2.0]));
        assert_eq!(w.c, SquareSpec::Full(vec![vec![1.0, 0.0], vec![0.0, 1.0]]));
    }
}
