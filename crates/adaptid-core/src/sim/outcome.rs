//! How a run ended: its termination reason, statistics and outcome.

use nalgebra::{DefaultAllocator, Dim, OVector};

use crate::dims::Shapes;

use crate::identifier::SeriesParallel;
use crate::{AdaptiveLaw, Scalar, StepFailure};

use super::*;

pub use crate::integrator::Statistics;

/// Which quantity broke a divergence bound.
///
/// ```
/// # use adaptid_core::*;
/// # use nalgebra::{Matrix2, Matrix2x1};
/// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
/// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
/// # let plant = LinearPlant::new(a, b)?;
/// // A bound on |θ̂| stops a run whose estimate runs away (here: set far too low).
/// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(50.0).bound_estimate(1.0).run()?;
/// assert!(matches!(out.termination, Termination::BoundExceeded { quantity: sim::Bounded::Estimate, .. }));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Bounded {
    /// The parameter estimate, max |θ̂ᵢ|.
    Estimate,
    /// The state error, max |εᵢ|.
    StateError,
}

/// Why a simulation stopped.
///
/// ```
/// use adaptid_core::Termination;
/// assert!(!Termination::Completed.is_failure());
/// assert!(!Termination::Converged { time: 3.0 }.is_failure());
/// assert!(Termination::Diverged { time: 3.0 }.is_failure());
/// assert_eq!(Termination::Diverged { time: 3.0 }.time(), Some(3.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Termination {
    /// It reached the final time.
    Completed,
    /// A step produced a non-finite state; everything before it is kept.
    Diverged {
        /// Time at the start of the failed step.
        time: f64,
    },
    /// The estimate stopped moving: max |θ̂̇ᵢ| stayed at or below the rate of
    /// [`Simulation::stop_when_converged`] for its whole window.
    Converged {
        /// The time the window was completed.
        time: f64,
    },
    /// A divergence bound of [`Simulation::bound_estimate`] or
    /// [`Simulation::bound_state_error`] was exceeded; the state that exceeded
    /// it is the final state.
    BoundExceeded {
        /// Time of the step end at which it was exceeded.
        time: f64,
        /// Which quantity.
        quantity: Bounded,
        /// Its value, max |·ᵢ|.
        value: f64,
    },
    /// A step broke an invariant of the law's internal state (a least-squares
    /// covariance no longer positive definite, see
    /// [`AdaptiveLaw::after_step`]); the state after that step is the final
    /// state, every record before it is valid.
    LostDefiniteness {
        /// Time at the start of the step that broke it.
        time: f64,
        /// Which matrix.
        name: &'static str,
        /// Its smallest eigenvalue after the step.
        min_eigenvalue: f64,
    },
    /// The adaptive method's step fell below its minimum.
    StepSizeUnderflow {
        /// Time reached.
        time: f64,
        /// The step that was asked for.
        step: f64,
    },
    /// The fixed step was beyond the integrator's stability limit for the
    /// identifier's error dynamics at the signals of a record (theory §7):
    /// the run stopped there rather than return what an unstable step makes.
    /// Checked at t = 0 (where it is an [`Error::StepUnstable`](crate::Error::StepUnstable) instead) and
    /// at every record; the records before it are kept.
    StepUnstable {
        /// The time of the record at which the limit was found exceeded.
        time: f64,
        /// The step of the run, `dt`.
        step: f64,
        /// The longest stable step there.
        limit: f64,
    },
    /// The adaptive method attempted its maximum number of steps.
    TooManySteps {
        /// Time reached.
        time: f64,
        /// Steps attempted.
        steps: usize,
    },
    /// The excitation returned an input the run cannot use, and the run
    /// failed on it: a non-finite entry, or (at run-time sizes) a vector of
    /// another length than the identifier's inputs. The records before it
    /// are kept; `time` is that of the bad u(t) in the failed step.
    InvalidInput {
        /// The time of the bad u(t) that failed the run.
        time: f64,
        /// What was wrong with it.
        fault: InputFault,
    },
    /// The plant returned a rate ẋ of another length than its state (a
    /// plant closure at run-time sizes), and the run failed on it. The
    /// records before it are kept.
    InvalidPlantRate {
        /// The time of the ẋ of the wrong length that failed the run.
        time: f64,
        /// The plant state's length.
        expected: usize,
        /// ẋ's.
        found: usize,
    },
}

/// What was wrong with an excitation's u(t) ([`Termination::InvalidInput`]).
///
/// ```
/// use adaptid_core::sim::InputFault;
/// assert_ne!(InputFault::NonFinite { index: 0 }, InputFault::Length { expected: 2, found: 3 });
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum InputFault {
    /// Entry `index` is NaN or infinite.
    NonFinite {
        /// The input channel.
        index: usize,
    },
    /// The vector has `found` entries where the identifier has `expected` inputs.
    Length {
        /// The identifier's inputs.
        expected: usize,
        /// The excitation's.
        found: usize,
    },
}

impl core::fmt::Display for InputFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::NonFinite { index } => write!(f, "u[{index}] is not finite"),
            Self::Length { expected, found } => {
                write!(f, "u has {found} entries, the identifier {expected} inputs")
            }
        }
    }
}

impl Termination {
    /// The error of a run that ended on a signal a user supplied: the bad
    /// input or plant rate of [`InvalidInput`](Self::InvalidInput) and
    /// [`InvalidPlantRate`](Self::InvalidPlantRate), `None` for any other
    /// (a sampled run's `fault`).
    pub(crate) fn signal_error(&self) -> Option<crate::Error> {
        let input = "u(t), the excitation's input";
        match *self {
            Self::InvalidInput {
                fault: InputFault::NonFinite { index },
                ..
            } => Some(crate::Error::NonFinite { name: input, index }),
            Self::InvalidInput {
                fault: InputFault::Length { expected, found },
                ..
            } => Some(crate::Error::DimensionMismatch {
                name: input,
                expected,
                found,
            }),
            Self::InvalidPlantRate {
                expected, found, ..
            } => Some(crate::Error::DimensionMismatch {
                name: "ẋ, the plant's rate",
                expected,
                found,
            }),
            _ => None,
        }
    }

    /// Whether the run stopped on a fault (divergence, a bound, a step failure)
    /// rather than at the final time or on convergence.
    ///
    /// ```
    /// use adaptid_core::{sim::Bounded, Termination};
    /// assert!(Termination::BoundExceeded { time: 1.0, quantity: Bounded::StateError, value: 9.0 }.is_failure());
    /// assert!(!Termination::Completed.is_failure());
    /// ```
    pub fn is_failure(&self) -> bool {
        !matches!(self, Self::Completed | Self::Converged { .. })
    }

    /// The time at which the run stopped early, if it did.
    ///
    /// ```
    /// use adaptid_core::Termination;
    /// assert_eq!(Termination::Completed.time(), None);
    /// assert_eq!(Termination::Converged { time: 12.5 }.time(), Some(12.5));
    /// ```
    pub fn time(&self) -> Option<f64> {
        match *self {
            Self::Completed => None,
            Self::Diverged { time }
            | Self::Converged { time }
            | Self::BoundExceeded { time, .. }
            | Self::LostDefiniteness { time, .. }
            | Self::StepSizeUnderflow { time, .. }
            | Self::StepUnstable { time, .. }
            | Self::TooManySteps { time, .. }
            | Self::InvalidInput { time, .. }
            | Self::InvalidPlantRate { time, .. } => Some(time),
        }
    }
}

impl From<StepFailure> for Termination {
    fn from(failure: StepFailure) -> Self {
        match failure {
            StepFailure::NonFinite { time } => Self::Diverged { time },
            StepFailure::StepSizeUnderflow { time, step } => Self::StepSizeUnderflow { time, step },
            StepFailure::TooManySteps { time, steps } => Self::TooManySteps { time, steps },
        }
    }
}

/// The result of [`Simulation::run`]: what was recorded, the final states, the
/// identifier itself (to continue online) and the statistics.
///
/// ```
/// # use adaptid_core::*;
/// # use nalgebra::{Matrix2, Matrix2x1};
/// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
/// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
/// # let plant = LinearPlant::new(a, b)?;
/// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(10.0).run()?;
/// assert_eq!((out.termination, out.final_time), (Termination::Completed, 10.0));
/// assert_eq!(out.statistics.steps, 1000);
/// // The identifier comes back at t = 10 and can go on online from there.
/// assert_eq!(out.identifier.state().x_hat, out.trajectory.last().unwrap().x_hat);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Outcome<T, Par, Law, N: Dim, M: Dim, P: Dim>
where
    T: Scalar,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The recorded trajectories.
    pub trajectory: Trajectory<T, N, M, P>,
    /// Steps, rejected steps and right-hand-side evaluations.
    pub statistics: Statistics,
    /// Why the run stopped.
    pub termination: Termination,
    /// The time reached (the last finite state's time).
    pub final_time: T,
    /// The plant state at `final_time`.
    pub final_plant_state: OVector<T, N>,
    /// The identifier, holding its state at `final_time`.
    pub identifier: SeriesParallel<T, Par, Law, N, M, P>,
}
