//! Typed errors for everything a user can get wrong.

use thiserror::Error;

/// Everything that can go wrong when building or running an identifier.
///
/// Each variant names the offending quantity (`name`) and carries the number
/// that failed the check, so the message says what was wrong and where.
///
/// ```
/// use adaptid_core::{lyapunov::solve_lyapunov, Error};
/// use nalgebra::Matrix2;
/// let unstable = Matrix2::new(1.0, 0.0, 0.0, -1.0);
/// let err = solve_lyapunov(&unstable, &Matrix2::identity()).unwrap_err();
/// assert!(matches!(err, Error::NotHurwitz { .. }));
/// assert!(err.to_string().contains("not Hurwitz"));
/// ```
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// A matrix that must be Hurwitz (all eigenvalues in the open left half-plane) is not.
    #[error("{name} is not Hurwitz: it has an eigenvalue with real part {max_real_part:.4e} (must be < 0)")]
    NotHurwitz {
        /// Which matrix.
        name: &'static str,
        /// The largest real part among its eigenvalues.
        max_real_part: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error(
        "{name} is not symmetric: max |M[i][j] - M[j][i]| = {asymmetry:.4e} at ({row}, {col})"
    )]
    NotSymmetric {
        /// Which matrix.
        name: &'static str,
        /// The largest absolute asymmetry.
        asymmetry: f64,
        /// Row of the largest asymmetry.
        row: usize,
        /// Column of the largest asymmetry.
        col: usize,
    },
    /// A matrix that must be positive definite is not.
    #[error("{name} is not positive definite: its smallest eigenvalue is {min_eigenvalue:.4e}")]
    NotPositiveDefinite {
        /// Which matrix.
        name: &'static str,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
    /// The Lyapunov equation has no unique solution (λᵢ + λⱼ = 0 for two eigenvalues of A_m).
    #[error("the Lyapunov equation AᵀP + PA = -Q is singular for this {name}")]
    SingularLyapunov {
        /// Which matrix.
        name: &'static str,
    },
    /// The Lyapunov equation AᵀP + PA = −Q is so ill-conditioned for this A_m and Q
    /// that the computed P cannot be trusted: its a-posteriori bound on the relative
    /// error is above [`accuracy_limit`](crate::lyapunov::accuracy_limit) (√ε, 1.5e-8
    /// in `f64`), or P is not positive definite by more than that bound. Typical
    /// causes are a strongly non-normal A_m (large couplings between its modes) or
    /// an eigenvalue very close to the imaginary axis.
    #[error(
        "the Lyapunov equation AᵀP + PA = -Q is too ill-conditioned for this {name} to solve \
         accurately: relative error bound of P {error_bound:.2e} (at most √ε accepted), \
         condition estimate {condition:.2e}, relative residual {residual:.2e}"
    )]
    IllConditionedLyapunov {
        /// Which matrix.
        name: &'static str,
        /// The condition estimate κ = ‖H‖₂(2‖A‖₂ + ‖Q‖₂/‖P‖₂), H the solution for
        /// Q = I; see [`LyapunovSolution`](crate::lyapunov::LyapunovSolution).
        condition: f64,
        /// The relative residual ‖AᵀP + PA + Q‖₂ / (2‖A‖₂‖P‖₂ + ‖Q‖₂) of the
        /// computed P, evaluated in doubled precision.
        residual: f64,
        /// The a-posteriori bound on the relative error ‖P − P⋆‖₂/‖P‖₂ of the computed
        /// P (∞ when none could be given).
        error_bound: f64,
    },
    /// A quantity that must be finite and strictly positive is not.
    #[error("{name} must be finite and > 0, got {value}")]
    NotPositive {
        /// Which quantity.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A quantity that must be finite and at least a minimum is not (the
    /// switching σ's exponent q₀ ≥ 1).
    #[error("{name} must be finite and at least {minimum}, got {value}")]
    BelowMinimum {
        /// Which quantity.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The smallest value allowed.
        minimum: f64,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{name} has a non-finite entry at index {index}")]
    NonFinite {
        /// Which quantity.
        name: &'static str,
        /// Position of the first non-finite entry (column-major for matrices).
        index: usize,
    },
    /// An entry of a masked parameterisation is out of range or repeated.
    #[error("unknown entry {index} of the mask is {reason}")]
    InvalidEntry {
        /// Position of the entry in the list.
        index: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// Two sizes that must agree do not.
    #[error("{name} has size {found}, expected {expected}")]
    DimensionMismatch {
        /// Which quantity.
        name: &'static str,
        /// The size required.
        expected: usize,
        /// The size given.
        found: usize,
    },
    /// A box bound has its lower value at or above its upper value.
    #[error("bound {index} of the box is empty: lower {lower} is not below upper {upper}")]
    InvalidBound {
        /// Which component.
        index: usize,
        /// The lower bound given.
        lower: f64,
        /// The upper bound given.
        upper: f64,
    },
    /// A law's internal matrix that must stay positive definite (a least-squares
    /// covariance Γ) lost it in a step: the step was too long for how fast Γ
    /// shrinks. The state before that step is kept.
    #[error("the {name} lost positive definiteness in the step from t = {time} (smallest eigenvalue {min_eigenvalue:.4e})")]
    LostDefiniteness {
        /// Which matrix.
        name: &'static str,
        /// The time at the start of the step that broke it.
        time: f64,
        /// Its smallest eigenvalue after the step.
        min_eigenvalue: f64,
    },
    /// The state became non-finite while integrating; what was computed before is kept.
    #[error("the {name} became non-finite at t = {time}")]
    Diverged {
        /// Which state.
        name: &'static str,
        /// The time at the start of the step that failed.
        time: f64,
    },
    /// A step is longer than the integrator's stability limit for the
    /// identifier's error dynamics, A_m and the adaptation at the measured
    /// signals (theory §7); the state before it is kept.
    #[error("the step {name} = {step:.4e} at t = {time:.4e} {}", StepLimit(*.limit))]
    StepUnstable {
        /// Which setting chose the step (`dt`, or a sample interval).
        name: &'static str,
        /// The step asked for.
        step: f64,
        /// The longest stable step at that point.
        limit: f64,
        /// Where it was found.
        time: f64,
    },
    /// The estimate left the identifier's divergence bound
    /// ([`SeriesParallelBuilder::estimate_bound`](crate::SeriesParallelBuilder::estimate_bound)):
    /// a run that blew up, not a result. The state before the step is kept.
    #[error("the {name} diverged at t = {time:.4e}: max |θ̂ᵢ| = {value:.4e} is beyond the divergence bound {bound:.4e}")]
    EstimateDiverged {
        /// Which estimate.
        name: &'static str,
        /// The time at the start of the step that left the bound.
        time: f64,
        /// max |θ̂ᵢ| after the step.
        value: f64,
        /// The bound.
        bound: f64,
    },
    /// A number that must lie in an open range does not (a confidence level
    /// outside (0, 1), for instance).
    #[error("{name} must be in ({lower}, {upper}), got {value}")]
    OutOfRange {
        /// Which quantity.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The (excluded) lower end.
        lower: f64,
        /// The (included or excluded, as the quantity's docs say) upper end.
        upper: f64,
    },
    /// A starting estimate outside the set a projection keeps θ̂ in: the
    /// projection's guarantee (theory §4) holds for a start inside the set.
    #[error("{name}{} is outside the {set} by {distance:.4e}: the projection keeps θ̂ in its set only from a start inside it (start inside it, or widen it)", Component(*.index))]
    OutsideSet {
        /// Which quantity (`θ̂(0)`).
        name: &'static str,
        /// The set (`box` or `ball` of the projection).
        set: &'static str,
        /// The component that is out, for a box: the one whose bound is
        /// violated most relative to the box's width there (`None` for a ball).
        index: Option<usize>,
        /// How far outside: the largest bound violated, or |θ̂ − c| − r.
        distance: f64,
    },
    /// Two settings that each are valid but do not go together (a stiff
    /// solver asked for on a path that integrates with its own method).
    #[error("{name}: {reason}")]
    Unsupported {
        /// The setting that cannot be honoured.
        name: &'static str,
        /// Why.
        reason: &'static str,
    },
    /// Too little data for a statistic: fewer blocks, samples or degrees of
    /// freedom than it needs.
    #[error("{name}: {found} available, at least {needed} needed")]
    InsufficientData {
        /// What is too few.
        name: &'static str,
        /// How many are needed.
        needed: usize,
        /// How many there are.
        found: usize,
    },
}

/// The rest of [`Error::StepUnstable`]'s message after the step and its time.
/// A limit of zero is a rate that overflowed (signals of 1e300 squared), not a
/// step to ask for.
struct StepLimit(f64);

/// `[i]` after a quantity's name, or nothing.
struct Component(Option<usize>);

impl core::fmt::Display for Component {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            Some(i) => write!(f, "[{i}]"),
            None => Ok(()),
        }
    }
}

impl core::fmt::Display for StepLimit {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let limit = self.0;
        if limit > 0.0 {
            write!(f, "is beyond the stability limit {limit:.4e} of the identifier's error dynamics (A_m and the adaptation at the measured signals); use a step of at most {limit:.4e} or a smaller gain (or, where the solver chooses its own steps, an adaptive solver)")
        } else {
            write!(f, "has no stable length: the rate of the identifier's error dynamics (A_m and the adaptation at the measured signals) overflows the precision, so the signals, Q or the gain are far too large; rescale the data (units near 1) or use a smaller gain")
        }
    }
}
