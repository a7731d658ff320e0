//! The adaptive Dormand–Prince 5(4) method with step-size control and dense output.

use core::ops::ControlFlow;

use crate::check::ensure_positive;
use crate::integrator::check_interval;
use crate::scalar::{constant, to_f64};
use crate::state::{ErrorSum, Tolerance};
use crate::{
    AcceptedStep, Control, End, Error, OdeState, Scalar, Solution, Solver, Statistics, StepFailure,
};

// Butcher tableau of Dormand and Prince (1980), as in Hairer, Nørsett and
// Wanner, *Solving ODEs I*, Table II.5.2. The 5th-order weights are the last
// row of A (first same as last: k₇ = f(t + h, y₁) is the next step's k₁).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error weights b − b̂ (5th minus embedded 4th order).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Shampine's 4th-order continuous extension, in the form of Hairer's DOPRI5 code.
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// Step-size controller (Hairer's DOPRI5 defaults): safety factor, the bounds
// on h_new/h, and the PI (Lund-stabilised) exponent β.
const SAFETY: f64 = 0.9;
const SHRINK_LIMIT: f64 = 0.2;
const GROW_LIMIT: f64 = 10.0;
const BETA: f64 = 0.04;

/// Dormand–Prince 5(4): an explicit Runge–Kutta pair of orders 5 and 4 with
/// step-size control on the embedded error estimate, and a 4th-order dense
/// output so that outputs fall on requested times without shortening steps.
///
/// A step is accepted when the RMS of the error estimate, scaled component by
/// component by atol + rtol·max(|y₀|, |y₁|), is at most 1. The next step
/// follows Hairer's PI controller. Defaults: rtol = 1e-6, atol = 1e-9, no
/// minimum step beyond rounding, no maximum step, an initial step chosen
/// automatically (Hairer's `hinit`), at most 1 000 000 attempted steps.
///
/// ```
/// use adaptid_core::{Dopri5, End, Solver};
/// use nalgebra::Vector2;
/// // An undamped oscillator over ten periods.
/// let mut solver = Dopri5::new(1e-9, 1e-12).max_steps(10_000);
/// let f = &mut |_t, y: &Vector2<f64>| Vector2::new(y[1], -y[0]);
/// let t_end = 20.0 * std::f64::consts::PI;
/// let sol = solver.solve(f, 0.0, &Vector2::new(1.0, 0.0), t_end, 0.0, &mut ())?;
/// assert_eq!(sol.end, End::Reached);
/// assert!((sol.y[0] - 1.0).abs() < 1e-7);
/// // Six evaluations per attempted step (the seventh is the next step's first),
/// // plus f(t0, y0) and one more to choose the initial step.
/// let s = sol.statistics;
/// assert_eq!(s.rhs_evaluations, 6 * (s.steps + s.rejected_steps) + 2);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dopri5<T> {
    rtol: T,
    atol: T,
    min_step: T,
    max_step: Option<T>,
    initial_step: Option<T>,
    max_steps: usize,
}

impl<T: Scalar> Default for Dopri5<T> {
    fn default() -> Self {
        Self::new(constant(1e-6), constant(1e-9))
    }
}

impl<T: Scalar> Dopri5<T> {
    /// The method with relative tolerance `rtol` and absolute tolerance `atol`
    /// (both > 0; checked when it runs).
    ///
    /// ```
    /// use adaptid_core::{Dopri5, End, Solver};
    /// use nalgebra::Vector1;
    /// // ẏ = −y: the solution at t = 1 within the tolerances.
    /// let sol = Dopri5::new(1e-8, 1e-10).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())?;
    /// assert_eq!(sol.end, End::Reached);
    /// assert!((sol.y[0] - (-1.0_f64).exp()).abs() < 1e-8);
    /// // A bad tolerance is an error when it runs.
    /// assert!(Dopri5::new(-1.0, 1e-10).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ()).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn new(rtol: T, atol: T) -> Self {
        Self {
            rtol,
            atol,
            min_step: T::zero(),
            max_step: None,
            initial_step: None,
            max_steps: 1_000_000,
        }
    }

    /// The smallest step allowed (≥ 0); below it the run ends in
    /// [`StepFailure::StepSizeUnderflow`]. A step that no longer changes `t`
    /// in floating point always counts as an underflow.
    ///
    /// ```
    /// use adaptid_core::{Dopri5, End, Solver, StepFailure};
    /// use nalgebra::Vector1;
    /// // ẏ = y² blows up at t = 1: error control shrinks the step until it hits the minimum.
    /// let sol = Dopri5::new(1e-8, 1e-10).min_step(1e-6)
    ///     .solve(&mut |_t, y: &Vector1<f64>| y.component_mul(y), 0.0, &Vector1::new(1.0), 2.0, 0.0, &mut ())?;
    /// assert!(matches!(sol.end, End::Failed(StepFailure::StepSizeUnderflow { .. })));
    /// assert!(sol.t < 1.0 && sol.t > 0.99);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn min_step(self, min_step: T) -> Self {
        Self { min_step, ..self }
    }

    /// The largest step allowed (> 0).
    ///
    /// ```
    /// use adaptid_core::{Dopri5, Solver};
    /// use nalgebra::Vector1;
    /// // A constant right-hand side is integrated exactly in one step, unless capped.
    /// let sol = Dopri5::new(1e-6, 1e-9).max_step(0.1)
    ///     .solve(&mut |_t, _y: &Vector1<f64>| Vector1::new(1.0), 0.0, &Vector1::new(0.0), 1.0, 0.0, &mut ())?;
    /// assert!(sol.statistics.steps >= 10);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn max_step(self, max_step: T) -> Self {
        Self {
            max_step: Some(max_step),
            ..self
        }
    }

    /// The first step to try (> 0), instead of the automatic choice.
    ///
    /// ```
    /// use adaptid_core::{Dopri5, Solver};
    /// use nalgebra::Vector1;
    /// let f = &mut |_t, y: &Vector1<f64>| -y;
    /// let auto = Dopri5::new(1e-8, 1e-10).solve(f, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())?;
    /// let given = Dopri5::new(1e-8, 1e-10).initial_step(1e-3).solve(f, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())?;
    /// // The automatic choice costs one extra evaluation.
    /// assert_eq!(given.statistics.rhs_evaluations, 6 * (given.statistics.steps + given.statistics.rejected_steps) + 1);
    /// assert!((auto.y[0] - given.y[0]).abs() < 1e-8);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn initial_step(self, initial_step: T) -> Self {
        Self {
            initial_step: Some(initial_step),
            ..self
        }
    }

    /// The most steps (accepted and rejected) to attempt; beyond it the run
    /// ends in [`StepFailure::TooManySteps`].
    ///
    /// ```
    /// use adaptid_core::{Dopri5, End, Solver, StepFailure};
    /// use nalgebra::Vector1;
    /// let sol = Dopri5::new(1e-10, 1e-12).max_steps(5)
    ///     .solve(&mut |t: f64, _y: &Vector1<f64>| Vector1::new((10.0 * t).cos()), 0.0, &Vector1::new(0.0), 10.0, 0.0, &mut ())?;
    /// assert!(matches!(sol.end, End::Failed(StepFailure::TooManySteps { steps: 5, .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn max_steps(self, max_steps: usize) -> Self {
        Self { max_steps, ..self }
    }

    /// The tolerances.
    ///
    /// ```
    /// use adaptid_core::{state::Tolerance, Dopri5};
    /// assert_eq!(Dopri5::new(1e-6, 1e-9).tolerance(), Tolerance { rtol: 1e-6, atol: 1e-9 });
    /// ```
    pub fn tolerance(&self) -> Tolerance<T> {
        Tolerance {
            rtol: self.rtol,
            atol: self.atol,
        }
    }

    fn validate(&self) -> Result<(), Error> {
        validate_settings(
            self.tolerance(),
            self.min_step,
            self.max_step,
            self.initial_step,
            self.max_steps,
        )
    }
}

/// The settings shared by the adaptive pairs ([`Dopri5`], [`Dop853`](crate::Dop853)),
/// checked before a run.
pub(crate) fn validate_settings<T: Scalar>(
    tol: Tolerance<T>,
    min_step: T,
    max_step: Option<T>,
    initial_step: Option<T>,
    max_steps: usize,
) -> Result<(), Error> {
    ensure_positive("rtol", tol.rtol)?;
    ensure_positive("atol", tol.atol)?;
    if !(min_step.is_finite() && min_step >= T::zero()) {
        return Err(Error::NotPositive {
            name: "minimum step",
            value: to_f64(min_step),
        });
    }
    if let Some(h) = max_step {
        ensure_positive("maximum step", h)?;
    }
    if let Some(h) = initial_step {
        ensure_positive("initial step", h)?;
    }
    if max_steps == 0 {
        return Err(Error::NotPositive {
            name: "maximum number of steps",
            value: 0.0,
        });
    }
    Ok(())
}

/// Checks that the error control measures at least one component of `y0`:
/// without one it would accept any step.
pub(crate) fn ensure_measured<S: OdeState>(
    y0: &S,
    tol: &Tolerance<S::Scalar>,
) -> Result<(), Error> {
    let mut probe = ErrorSum::default();
    y0.accumulate_error(y0, y0, tol, &mut probe);
    if probe.components == 0 {
        return Err(Error::NotPositive {
            name: "number of error-controlled state components",
            value: 0.0,
        });
    }
    Ok(())
}

/// Hairer's starting step (*Solving ODEs I*, §II.4, the `hinit` of his codes)
/// for a method of order `order`: h₀ from |y₀| and |f₀|, then one explicit
/// Euler step to estimate the second derivative, h₁ = (0.01/max(d₁, d₂))^(1/order).
#[allow(clippy::too_many_arguments)]
pub(crate) fn starting_step<T, S, F>(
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

/// The continuous extension of one accepted step: y(t0 + θh) for θ ∈ [0, 1],
/// 4th-order accurate, built from the stages already computed.
#[derive(Debug, Clone)]
struct Dense<T, S> {
    t0: T,
    h: T,
    y0: S,
    r2: S,
    r3: S,
    r4: S,
    r5: S,
}

impl<T: Scalar, S: OdeState<Scalar = T>> Dense<T, S> {
    /// y(t0 + θh) = y0 + θ(r2 + (1−θ)(r3 + θ(r4 + (1−θ) r5))), with axpy only.
    fn at(&self, t: T) -> S {
        let theta = (t - self.t0) / self.h;
        let one_minus = T::one() - theta;
        let mut a = self.r4.clone();
        a.axpy(one_minus, &self.r5);
        let mut b = self.r3.clone();
        b.axpy(theta, &a);
        let mut c = self.r2.clone();
        c.axpy(one_minus, &b);
        let mut y = self.y0.clone();
        y.axpy(theta, &c);
        y
    }
}

/// `y + Σ cᵢ·kᵢ` as a new state.
#[inline]
pub(crate) fn combine<S: OdeState>(y: &S, terms: &[(S::Scalar, &S)]) -> S {
    let mut out = y.clone();
    for &(c, k) in terms {
        out.axpy(c, k);
    }
    out
}

impl<T: Scalar> Solver<T> for Dopri5<T> {
    fn is_adaptive(&self) -> bool {
        true
    }

    fn solve<S, F, C>(
        &mut self,
        f: &mut F,
        t0: T,
        y0: &S,
        t_end: T,
        _step: T,
        control: &mut C,
    ) -> Result<Solution<T, S>, Error>
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
        C: Control<T, S>,
    {
        self.validate()?;
        check_interval(t0, y0, t_end)?;
        let tol = self.tolerance();
        ensure_measured(y0, &tol)?;
        let c = constant::<T>;
        let mut evaluations = 0usize;
        let mut rhs = |t: T, y: &S| {
            evaluations += 1;
            f(t, y)
        };
        let mut statistics = Statistics::default();
        let (mut t, mut y) = (t0, y0.clone());
        let mut k1 = rhs(t, &y);
        let span = t_end - t0;
        let mut h = match self.initial_step {
            Some(h) => h.min(span),
            None => starting_step(&mut rhs, t0, &y, &k1, span, &tol, self.max_step, 5),
        };
        if let Some(h_max) = self.max_step {
            h = h.min(h_max);
        }
        let mut pending = control.next_output(t0).filter(|&o| o > t0 && o <= t_end);
        let corrections_wanted = control.wants_corrections();
        let mut previous_error: T = c(1e-4);
        let mut rejected_last = false;
        let expo: T = c(0.2 - BETA * 0.75);
        let end = loop {
            if statistics.steps + statistics.rejected_steps >= self.max_steps {
                break End::Failed(StepFailure::TooManySteps {
                    time: to_f64(t),
                    steps: statistics.steps + statistics.rejected_steps,
                });
            }
            // The last step is stretched by up to 1 % to land on t_end (Hairer).
            let last = t + h * c(1.01) >= t_end;
            if last {
                h = t_end - t;
            }
            let floor = self.min_step.max(c(10.0) * T::default_epsilon() * t.abs());
            if h < floor || t + h <= t {
                break End::Failed(StepFailure::StepSizeUnderflow {
                    time: to_f64(t),
                    step: to_f64(h),
                });
            }
            let k2 = rhs(t + c(C2) * h, &combine(&y, &[(h * c(A21), &k1)]));
            let k3 = rhs(
                t + c(C3) * h,
                &combine(&y, &[(h * c(A31), &k1), (h * c(A32), &k2)]),
            );
            let k4 = rhs(
                t + c(C4) * h,
                &combine(
                    &y,
                    &[(h * c(A41), &k1), (h * c(A42), &k2), (h * c(A43), &k3)],
                ),
            );
            let k5 = rhs(
                t + c(C5) * h,
                &combine(
                    &y,
                    &[
                        (h * c(A51), &k1),
                        (h * c(A52), &k2),
                        (h * c(A53), &k3),
                        (h * c(A54), &k4),
                    ],
                ),
            );
            let t_new = if last { t_end } else { t + h };
            let k6 = rhs(
                t_new,
                &combine(
                    &y,
                    &[
                        (h * c(A61), &k1),
                        (h * c(A62), &k2),
                        (h * c(A63), &k3),
                        (h * c(A64), &k4),
                        (h * c(A65), &k5),
                    ],
                ),
            );
            let y_new = combine(
                &y,
                &[
                    (h * c(A71), &k1),
                    (h * c(A73), &k3),
                    (h * c(A74), &k4),
                    (h * c(A75), &k5),
                    (h * c(A76), &k6),
                ],
            );
            let k7 = rhs(t_new, &y_new);
            let mut err_state = k1.scaled(h * c(E1));
            err_state.axpy(h * c(E3), &k3);
            err_state.axpy(h * c(E4), &k4);
            err_state.axpy(h * c(E5), &k5);
            err_state.axpy(h * c(E6), &k6);
            err_state.axpy(h * c(E7), &k7);
            let mut sum = ErrorSum::default();
            err_state.accumulate_error(&y, &y_new, &tol, &mut sum);
            let err = sum.rms();

            if !(y_new.all_finite() && k7.all_finite() && err.is_finite()) {
                // Treated as a rejection at the largest shrink; if even the
                // smallest step overflows, the state itself is diverging.
                statistics.rejected_steps += 1;
                rejected_last = true;
                let h_next = h * c(SHRINK_LIMIT);
                if h_next < floor.max(c(10.0) * T::default_epsilon() * t.abs()) || t + h_next <= t {
                    break End::Failed(StepFailure::NonFinite { time: to_f64(t) });
                }
                h = h_next;
                continue;
            }

            let fac11 = err.powf(expo);
            if err <= T::one() {
                statistics.steps += 1;
                // A discrete correction applies at t_new: the dense output
                // inside the step is the uncorrected solution, the state at
                // t_new and after it the corrected one.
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
                // Outputs inside (t, t_new] from the dense output; the end point exactly.
                if pending.is_some_and(|o| o <= t_new) {
                    let mut ydiff = y_new.clone();
                    ydiff.axpy(-T::one(), &y);
                    let mut r3 = k1.scaled(h);
                    r3.axpy(-T::one(), &ydiff);
                    let mut r4 = ydiff.clone();
                    r4.axpy(-h, &k7);
                    r4.axpy(-T::one(), &r3);
                    let mut r5 = k1.scaled(h * c(D1));
                    r5.axpy(h * c(D3), &k3);
                    r5.axpy(h * c(D4), &k4);
                    r5.axpy(h * c(D5), &k5);
                    r5.axpy(h * c(D6), &k6);
                    r5.axpy(h * c(D7), &k7);
                    let dense = Dense {
                        t0: t,
                        h,
                        y0: y.clone(),
                        r2: ydiff,
                        r3,
                        r4,
                        r5,
                    };
                    while let Some(o) = pending.filter(|&o| o <= t_new) {
                        if o == t_new {
                            control.output(o, y_accepted);
                        } else {
                            control.output(o, &dense.at(o));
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
                if let Some(state) = &corrected {
                    statistics.corrections += 1;
                    y.assign(state);
                } else {
                    y.assign(&y_new);
                    k1.assign(&k7);
                }
                if flow == ControlFlow::Break(()) || control.halted() {
                    break End::Stopped;
                }
                if last {
                    break End::Reached;
                }
                if corrected.is_some() {
                    // k7 is f at the uncorrected state: first-same-as-last no
                    // longer holds for the next step.
                    k1 = rhs(t, &y);
                }
                // PI control: h_new = h·safety·err^(−0.17)·err_old^(0.04).
                let fac = (fac11 / previous_error.powf(c(BETA)) / c(SAFETY))
                    .min(c(1.0 / SHRINK_LIMIT))
                    .max(c(1.0 / GROW_LIMIT));
                let mut h_new = h / fac;
                previous_error = err.max(c(1e-4));
                if rejected_last {
                    h_new = h_new.min(h);
                }
                rejected_last = false;
                if let Some(h_max) = self.max_step {
                    h_new = h_new.min(h_max);
                }
                h = h_new;
            } else {
                statistics.rejected_steps += 1;
                rejected_last = true;
                h /= (fac11 / c(SAFETY)).min(c(1.0 / SHRINK_LIMIT));
            }
        };
        statistics.rhs_evaluations = evaluations;
        Ok(Solution {
            t,
            y,
            end,
            statistics,
        })
    }
}
