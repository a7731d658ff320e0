//! The adaptive step driver that [`Dopri5`](crate::Dopri5),
//! [`Dop853`](crate::Dop853) and `Rodas4` share: their settings and checks,
//! the starting step, step-size control, accepting and rejecting steps,
//! outputs on requested times, the statistics, the [`Control`] hooks and the
//! failures. Each method supplies what is its own through [`Method`]: one
//! attempted step (its stages and error norm), its dense output if it has
//! one, and its controller's constants.

use core::fmt;
use core::ops::ControlFlow;

use crate::check::ensure_positive;
use crate::integrator::check_interval;
use crate::scalar::{constant, to_f64};
use crate::state::{ErrorSum, Tolerance};
use crate::{
    AcceptedStep, Control, End, Error, OdeState, Scalar, Solution, Statistics, StepFailure,
};

/// The settings of an adaptive solver, which its builder methods set.
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct Settings<T> {
    pub(crate) rtol: T,
    pub(crate) atol: T,
    pub(crate) min_step: T,
    pub(crate) max_step: Option<T>,
    pub(crate) initial_step: Option<T>,
    pub(crate) max_steps: usize,
}

impl<T: Scalar> Settings<T> {
    /// The tolerances; no minimum step beyond rounding, no maximum step, an
    /// automatic initial step, at most 1 000 000 attempted steps.
    pub(crate) fn new(rtol: T, atol: T) -> Self {
        Self {
            rtol,
            atol,
            min_step: T::zero(),
            max_step: None,
            initial_step: None,
            max_steps: 1_000_000,
        }
    }

    pub(crate) fn tolerance(&self) -> Tolerance<T> {
        Tolerance {
            rtol: self.rtol,
            atol: self.atol,
        }
    }

    /// The checks before a run: the settings, the interval and `y0`, and
    /// that the error control measures at least one component of `y0`
    /// (without one it would accept any step).
    pub(crate) fn check<S: OdeState<Scalar = T>>(
        &self,
        t0: T,
        y0: &S,
        t_end: T,
    ) -> Result<(), Error> {
        let tol = self.tolerance();
        ensure_positive("rtol", tol.rtol)?;
        ensure_positive("atol", tol.atol)?;
        // A relative tolerance above 100 % controls nothing: every step
        // passes, and the run "completes" with whatever it reached (1 is
        // kept, for steps fixed by `max_step` with the control off).
        if tol.rtol > T::one() {
            return Err(Error::OutOfRange {
                name: "rtol",
                value: to_f64(tol.rtol),
                lower: 0.0,
                upper: 1.0,
            });
        }
        if !(self.min_step.is_finite() && self.min_step >= T::zero()) {
            return Err(Error::NotPositive {
                name: "minimum step",
                value: to_f64(self.min_step),
            });
        }
        if let Some(h) = self.max_step {
            ensure_positive("maximum step", h)?;
            // Else the first step below the minimum reads as a step-size
            // underflow, a failure of the run rather than of its settings.
            if self.min_step > h {
                return Err(Error::OutOfRange {
                    name: "minimum step (at most the maximum step)",
                    value: to_f64(self.min_step),
                    lower: 0.0,
                    upper: to_f64(h),
                });
            }
        }
        if let Some(h) = self.initial_step {
            ensure_positive("initial step", h)?;
        }
        if self.max_steps == 0 {
            return Err(Error::NotPositive {
                name: "maximum number of steps",
                value: 0.0,
            });
        }
        check_interval(t0, y0, t_end)?;
        let mut probe = ErrorSum::default();
        y0.accumulate_error(y0, y0, &tol, &mut probe);
        if probe.components == 0 {
            return Err(Error::NotPositive {
                name: "number of error-controlled state components",
                value: 0.0,
            });
        }
        Ok(())
    }
}

impl<T: fmt::Debug> Settings<T> {
    /// The solver `name` and its settings, as `#[derive(Debug)]` on a struct
    /// with these fields would write them.
    pub(crate) fn debug(&self, name: &str, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct(name)
            .field("rtol", &self.rtol)
            .field("atol", &self.atol)
            .field("min_step", &self.min_step)
            .field("max_step", &self.max_step)
            .field("initial_step", &self.initial_step)
            .field("max_steps", &self.max_steps)
            .finish()
    }
}

/// How the next step size follows from the error norm err of an attempted
/// step of size h.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Controller {
    /// Hairer's PI (Lund-stabilised) controller of DOPRI5 and DOP853,
    /// h_new = h·safety·err^(−α)·err_old^β: after an accepted step h / fac
    /// with fac = err^α / err_old^β / safety within [1/grow_limit,
    /// 1/shrink_limit]; after a rejected one h / min(err^α / safety,
    /// 1/shrink_limit).
    Pi {
        safety: f64,
        shrink_limit: f64,
        grow_limit: f64,
        alpha: f64,
        beta: f64,
    },
    /// The controller of Hairer's RODAS: h·safety·err^(−exponent) within
    /// [shrink_limit, grow_limit]·h, and after an accepted step the smaller
    /// of that and Gustafsson's predictive proposal
    /// (h/h_old)·safety·(err_old/err²)^exponent.
    // Rodas4's, which needs `std`.
    #[cfg_attr(not(feature = "std"), allow(dead_code))]
    Predictive {
        safety: f64,
        shrink_limit: f64,
        grow_limit: f64,
        exponent: f64,
    },
}

impl Controller {
    /// The largest shrink of a step, also the one after a non-finite attempt.
    const fn shrink_limit(self) -> f64 {
        match self {
            Self::Pi { shrink_limit, .. } | Self::Predictive { shrink_limit, .. } => shrink_limit,
        }
    }
}

/// A [`Controller`] and what it remembers of the last accepted step.
struct StepSize<T> {
    controller: Controller,
    /// `Pi`: the last accepted step's error norm, at least 1e-4 (1e-4 before the first).
    previous_error: T,
    /// `Predictive`: the last accepted step's size and error norm (at least 1e-2).
    last_accepted: Option<(T, T)>,
}

impl<T: Scalar> StepSize<T> {
    fn new(controller: Controller) -> Self {
        Self {
            controller,
            previous_error: constant(1e-4),
            last_accepted: None,
        }
    }

    /// `Predictive`: h·safety·err^(−exponent) within the limits, as a factor on h.
    fn predictive_factor(err: T, safety: f64, shrink: f64, grow: f64, exponent: f64) -> T {
        let c = constant::<T>;
        (c(safety) / err.powf(c(exponent)))
            .min(c(grow))
            .max(c(shrink))
    }

    /// The step to retry after a step of size h rejected with error norm err.
    fn rejected(&self, h: T, err: T) -> T {
        let c = constant::<T>;
        match self.controller {
            Controller::Pi {
                safety,
                shrink_limit,
                alpha,
                ..
            } => h / (err.powf(c(alpha)) / c(safety)).min(c(1.0 / shrink_limit)),
            Controller::Predictive {
                safety,
                shrink_limit,
                grow_limit,
                exponent,
            } => h * Self::predictive_factor(err, safety, shrink_limit, grow_limit, exponent),
        }
    }

    /// The next step after a step of size h accepted with error norm err.
    fn accepted(&mut self, h: T, err: T) -> T {
        let c = constant::<T>;
        match self.controller {
            Controller::Pi {
                safety,
                shrink_limit,
                grow_limit,
                alpha,
                beta,
            } => {
                let fac = (err.powf(c(alpha)) / self.previous_error.powf(c(beta)) / c(safety))
                    .min(c(1.0 / shrink_limit))
                    .max(c(1.0 / grow_limit));
                self.previous_error = err.max(c(1e-4));
                h / fac
            }
            Controller::Predictive {
                safety,
                shrink_limit,
                grow_limit,
                exponent,
            } => {
                let mut fac =
                    Self::predictive_factor(err, safety, shrink_limit, grow_limit, exponent);
                // Gustafsson's proposal cuts the rejections of a step size
                // that the error rises against.
                if let Some((h_last, err_last)) = self.last_accepted {
                    let predicted =
                        (h / h_last) * c(safety) * (err_last / (err * err)).powf(c(exponent));
                    fac = fac.min(predicted.min(c(grow_limit)).max(c(shrink_limit)));
                }
                self.last_accepted = Some((h, err.max(c(1e-2))));
                h * fac
            }
        }
    }
}

/// How an attempted step ended.
pub(crate) enum Attempt<T> {
    /// The step's error norm (finite; the step is accepted when it is ≤ 1).
    Norm(T),
    /// A non-finite stage, state or error norm: retried at the largest
    /// shrink, and the run fails if that is below the step floor
    /// (max(minimum step, 10ε·|t|)) or no longer moves t.
    NonFinite,
    /// The step's linear system is singular: retried at half the step.
    // Rodas4's, which needs `std`.
    #[cfg_attr(not(feature = "std"), allow(dead_code))]
    Singular,
}

/// One step to attempt: from (t, y) over h to t_new (t + h, or exactly the
/// time it lands on).
pub(crate) struct Step<'a, T, S> {
    pub(crate) t: T,
    pub(crate) y: &'a S,
    pub(crate) h: T,
    pub(crate) t_new: T,
    /// Whether an output falls in (t, t_new], so that the dense output of
    /// the step will be asked for if it is accepted.
    pub(crate) dense: bool,
    pub(crate) tol: &'a Tolerance<T>,
}

/// The continuous extension of one accepted step.
pub(crate) trait Interpolant<T, S> {
    /// The solution at `t`, inside the step.
    fn at(&self, t: T) -> S;
}

/// The dense output of a method that has none (it cannot be made).
// Rodas4's, which needs `std`.
#[cfg_attr(not(feature = "std"), allow(dead_code))]
pub(crate) enum Landed {}

impl<T, S> Interpolant<T, S> for Landed {
    fn at(&self, _t: T) -> S {
        match *self {}
    }
}

/// What an adaptive method brings to the driver: its work space (the stages
/// it keeps from step to step) and the steps it takes.
pub(crate) trait Method<T: Scalar, S: OdeState<Scalar = T>> {
    /// The order that sets the automatic starting step (Hairer's `hinit`).
    const ORDER: u32;
    /// The step-size controller and its constants.
    const CONTROLLER: Controller;
    /// Whether an accepted step has a dense output; without one the driver
    /// shortens steps to land on each output time.
    const DENSE_OUTPUT: bool;
    /// The dense output of an accepted step ([`Landed`] without one).
    type Dense: Interpolant<T, S>;

    /// Takes f(t0, y0), the first step's first stage.
    fn start(&mut self, f0: S);

    /// The work before a step from (t, y) that its size does not change;
    /// `false` if it is not finite (the run fails). The driver calls it
    /// before every attempt, so a method that keeps the work across a
    /// rejection says so itself (Rodas4's `jacobian_fresh`).
    fn prepare<F>(&mut self, rhs: &mut F, t: T, y: &S) -> bool
    where
        F: FnMut(T, &S) -> S,
    {
        let _ = (rhs, t, y);
        true
    }

    /// Attempts `step`: y₁ into `y_new`, and its error norm.
    fn attempt<F>(&mut self, rhs: &mut F, step: &Step<'_, T, S>, y_new: &mut S) -> Attempt<T>
    where
        F: FnMut(T, &S) -> S;

    /// The dense output of the `step` just accepted, whose y₁ is `y_new`:
    /// `Some` exactly when [`DENSE_OUTPUT`](Self::DENSE_OUTPUT) is true.
    fn dense_output(&self, step: &Step<'_, T, S>, y_new: &S) -> Option<Self::Dense>;

    /// After an accepted step, now at (t, y): the next step's first stage.
    /// `first_same_as_last` is false when a correction changed the state, so
    /// that f at the step's end is not f(t, y).
    fn advance<F>(&mut self, rhs: &mut F, t: T, y: &S, first_same_as_last: bool)
    where
        F: FnMut(T, &S) -> S;
}

/// Hairer's starting step (*Solving ODEs I*, §II.4, the `hinit` of his codes)
/// for a method of order `order`: h₀ from |y₀| and |f₀|, then one explicit
/// Euler step to estimate the second derivative, h₁ = (0.01/max(d₁, d₂))^(1/order).
#[allow(clippy::too_many_arguments)]
fn starting_step<T, S, F>(
    f: &mut F,
    t0: T,
    y0: &S,
    f0: &S,
    span: T,
    tol: &Tolerance<T>,
    max_step: Option<T>,
    order: u32,
) -> T
where
    T: Scalar,
    S: OdeState<Scalar = T>,
    F: FnMut(T, &S) -> S,
{
    let norm = |v: &S| {
        let mut sum = ErrorSum::default();
        v.accumulate_error(y0, y0, tol, &mut sum);
        sum.rms()
    };
    let (d0, d1) = (norm(y0), norm(f0));
    let small: T = constant(1e-5);
    let mut h0 = if d0 < small || d1 < small {
        constant(1e-6)
    } else {
        constant::<T>(0.01) * d0 / d1
    };
    h0 = h0.min(span);
    if let Some(h_max) = max_step {
        h0 = h0.min(h_max);
    }
    let mut y1 = y0.clone();
    y1.axpy(h0, f0);
    let mut df = f(t0 + h0, &y1);
    df.axpy(-T::one(), f0);
    let d2 = norm(&df) / h0;
    let d = d1.max(d2);
    let h1 = if d <= constant(1e-15) {
        (h0 * constant::<T>(1e-3)).max(constant(1e-6))
    } else {
        (constant::<T>(0.01) / d).powf(constant(1.0 / f64::from(order)))
    };
    let mut h = (constant::<T>(100.0) * h0).min(h1).min(span);
    if let Some(h_max) = max_step {
        h = h.min(h_max);
    }
    h
}

/// Runs `method` from (t0, y0) to t_end under `settings` (checked by
/// [`Settings::check`] before).
///
/// A step is accepted when its error norm is at most 1. The last step is
/// stretched by up to 1 % to land on t_end, and a method without dense
/// output lands on each output time the same way (Hairer). Outputs inside
/// an accepted step come from its dense output, one on its end is its end
/// state exactly. A discrete correction ([`Control::correct`]) applies at
/// the step's end: the dense output inside the step is the uncorrected
/// solution, the state at its end and after it the corrected one.
pub(crate) fn solve<T, S, F, C, M>(
    settings: &Settings<T>,
    method: &mut M,
    f: &mut F,
    t0: T,
    y0: &S,
    t_end: T,
    control: &mut C,
) -> Solution<T, S>
where
    T: Scalar,
    S: OdeState<Scalar = T>,
    F: FnMut(T, &S) -> S,
    C: Control<T, S>,
    M: Method<T, S>,
{
    let tol = settings.tolerance();
    let c = constant::<T>;
    let mut evaluations = 0usize;
    let mut rhs = |t: T, y: &S| {
        evaluations += 1;
        f(t, y)
    };
    let mut statistics = Statistics::default();
    let (mut t, mut y) = (t0, y0.clone());
    let f0 = rhs(t, &y);
    let span = t_end - t0;
    let mut h = match settings.initial_step {
        Some(h) => h.min(span),
        None => starting_step(
            &mut rhs,
            t0,
            &y,
            &f0,
            span,
            &tol,
            settings.max_step,
            M::ORDER,
        ),
    };
    if let Some(h_max) = settings.max_step {
        h = h.min(h_max);
    }
    method.start(f0);
    let mut y_new = y.clone();
    let mut pending = control.next_output(t0).filter(|&o| o > t0 && o <= t_end);
    let corrections_wanted = control.wants_corrections();
    let mut step_size = StepSize::new(M::CONTROLLER);
    let mut rejected_last = false;
    let end = loop {
        if statistics.steps + statistics.rejected_steps >= settings.max_steps {
            break End::Failed(StepFailure::TooManySteps {
                time: to_f64(t),
                steps: statistics.steps + statistics.rejected_steps,
            });
        }
        if !method.prepare(&mut rhs, t, &y) {
            break End::Failed(StepFailure::NonFinite { time: to_f64(t) });
        }
        let target = match pending {
            Some(o) if !M::DENSE_OUTPUT => o,
            _ => t_end,
        };
        let lands = t + h * c(1.01) >= target;
        let h_step = if lands { target - t } else { h };
        let floor = settings
            .min_step
            .max(c(10.0) * T::default_epsilon() * t.abs());
        if h_step < floor || t + h_step <= t {
            break End::Failed(StepFailure::StepSizeUnderflow {
                time: to_f64(t),
                step: to_f64(h_step),
            });
        }
        let t_new = if lands { target } else { t + h_step };
        let step = Step {
            t,
            y: &y,
            h: h_step,
            t_new,
            dense: M::DENSE_OUTPUT && pending.is_some_and(|o| o <= t_new),
            tol: &tol,
        };
        let err = match method.attempt(&mut rhs, &step, &mut y_new) {
            Attempt::Norm(err) if err <= T::one() => err,
            Attempt::Norm(err) => {
                statistics.rejected_steps += 1;
                rejected_last = true;
                h = step_size.rejected(h_step, err);
                continue;
            }
            Attempt::NonFinite => {
                // If even the smallest step overflows, the state itself is diverging.
                statistics.rejected_steps += 1;
                rejected_last = true;
                let h_next = h_step * c(M::CONTROLLER.shrink_limit());
                if h_next < floor || t + h_next <= t {
                    break End::Failed(StepFailure::NonFinite { time: to_f64(t) });
                }
                h = h_next;
                continue;
            }
            Attempt::Singular => {
                statistics.rejected_steps += 1;
                rejected_last = true;
                h = h_step * c(0.5);
                continue;
            }
        };
        statistics.steps += 1;
        let corrected = if corrections_wanted {
            let mut state = y_new.clone();
            control.correct(t_new, &mut state).then_some(state)
        } else {
            None
        };
        if corrected.as_ref().is_some_and(|state| !state.all_finite()) {
            statistics.corrections += 1;
            break End::Failed(StepFailure::NonFinite { time: to_f64(t) });
        }
        let y_accepted = corrected.as_ref().unwrap_or(&y_new);
        if pending.is_some_and(|o| o <= t_new) {
            let dense = method.dense_output(&step, &y_new);
            while let Some(o) = pending.filter(|&o| o <= t_new) {
                match &dense {
                    Some(dense) if o != t_new => control.output(o, &dense.at(o)),
                    // The end point exactly; a method without dense output
                    // has landed on every output it reaches.
                    _ => control.output(o, y_accepted),
                }
                pending = control.next_output(o).filter(|&n| n > o && n <= t_end);
            }
        }
        let flow = control.accepted(&AcceptedStep {
            index: statistics.steps,
            t0: t,
            y0: &y,
            t1: t_new,
            y1: y_accepted,
        });
        t = t_new;
        if corrected.is_some() {
            statistics.corrections += 1;
        }
        y.assign(y_accepted);
        if flow == ControlFlow::Break(()) || control.halted() {
            break End::Stopped;
        }
        if t >= t_end {
            break End::Reached;
        }
        method.advance(&mut rhs, t, &y, corrected.is_none());
        let mut h_new = step_size.accepted(h_step, err);
        // A step shortened to land on an output says little about the step
        // the solution allows: resume at the controller's own.
        if lands && h_step < h {
            h_new = h_new.max(h);
        }
        if rejected_last {
            h_new = h_new.min(h_step);
        }
        rejected_last = false;
        if let Some(h_max) = settings.max_step {
            h_new = h_new.min(h_max);
        }
        h = h_new;
    };
    statistics.rhs_evaluations = evaluations;
    Solution {
        t,
        y,
        end,
        statistics,
    }
}
