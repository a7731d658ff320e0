//! The adaptive Dormand–Prince 5(4) method with step-size control and dense output.

use core::fmt;

use crate::adaptive::{self, Attempt, Controller, Interpolant, Method, Settings, Step};
use crate::scalar::constant;
use crate::state::{ErrorSum, Tolerance};
use crate::{Control, Error, OdeState, Scalar, Solution, Solver};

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
#[derive(Clone, Copy, PartialEq)]
pub struct Dopri5<T> {
    settings: Settings<T>,
}

impl<T: fmt::Debug> fmt::Debug for Dopri5<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.settings.debug("Dopri5", f)
    }
}

impl<T: Scalar> Default for Dopri5<T> {
    fn default() -> Self {
        Self::new(constant(1e-6), constant(1e-9))
    }
}

impl<T: Scalar> Dopri5<T> {
    /// The method with relative tolerance `rtol` and absolute tolerance `atol`
    /// (both > 0, `rtol` at most 1; checked when it runs).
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
            settings: Settings::new(rtol, atol),
        }
    }

    /// The smallest step allowed (≥ 0); below it the run ends in
    /// [`StepFailure::StepSizeUnderflow`](crate::StepFailure::StepSizeUnderflow). A step that no longer changes `t`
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
    pub fn min_step(mut self, min_step: T) -> Self {
        self.settings.min_step = min_step;
        self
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
    pub fn max_step(mut self, max_step: T) -> Self {
        self.settings.max_step = Some(max_step);
        self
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
    pub fn initial_step(mut self, initial_step: T) -> Self {
        self.settings.initial_step = Some(initial_step);
        self
    }

    /// The most steps (accepted and rejected) to attempt; beyond it the run
    /// ends in [`StepFailure::TooManySteps`](crate::StepFailure::TooManySteps).
    ///
    /// ```
    /// use adaptid_core::{Dopri5, End, Solver, StepFailure};
    /// use nalgebra::Vector1;
    /// let sol = Dopri5::new(1e-10, 1e-12).max_steps(5)
    ///     .solve(&mut |t: f64, _y: &Vector1<f64>| Vector1::new((10.0 * t).cos()), 0.0, &Vector1::new(0.0), 10.0, 0.0, &mut ())?;
    /// assert!(matches!(sol.end, End::Failed(StepFailure::TooManySteps { steps: 5, .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn max_steps(mut self, max_steps: usize) -> Self {
        self.settings.max_steps = max_steps;
        self
    }

    /// The tolerances.
    ///
    /// ```
    /// use adaptid_core::{state::Tolerance, Dopri5};
    /// assert_eq!(Dopri5::new(1e-6, 1e-9).tolerance(), Tolerance { rtol: 1e-6, atol: 1e-9 });
    /// ```
    pub fn tolerance(&self) -> Tolerance<T> {
        self.settings.tolerance()
    }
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

impl<T: Scalar, S: OdeState<Scalar = T>> Interpolant<T, S> for Dense<T, S> {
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
fn combine<S: OdeState>(y: &S, terms: &[(S::Scalar, &S)]) -> S {
    let mut out = y.clone();
    for &(c, k) in terms {
        out.axpy(c, k);
    }
    out
}

/// The stages a step keeps: k₁ = f at its start, and k₃ … k₇ for the error
/// estimate and the dense output (k₇ = f(t + h, y₁), first same as last, is
/// the next step's k₁). Copies of y₀ until the first step fills them.
struct Stages<S> {
    k1: S,
    k3: S,
    k4: S,
    k5: S,
    k6: S,
    k7: S,
}

impl<S: Clone> Stages<S> {
    fn new(y0: &S) -> Self {
        Self {
            k1: y0.clone(),
            k3: y0.clone(),
            k4: y0.clone(),
            k5: y0.clone(),
            k6: y0.clone(),
            k7: y0.clone(),
        }
    }
}

impl<T: Scalar, S: OdeState<Scalar = T>> Method<T, S> for Stages<S> {
    const ORDER: u32 = 5;
    // PI control: h_new = h·safety·err^(−0.17)·err_old^(0.04).
    const CONTROLLER: Controller = Controller::Pi {
        safety: SAFETY,
        shrink_limit: SHRINK_LIMIT,
        grow_limit: GROW_LIMIT,
        alpha: 0.2 - BETA * 0.75,
        beta: BETA,
    };
    const DENSE_OUTPUT: bool = true;
    type Dense = Dense<T, S>;

    fn start(&mut self, f0: S) {
        self.k1 = f0;
    }

    // One call site in the driver's loop: inlined there, as when the loop
    // was this method's own (1 % fewer instructions on the paper workload).
    #[inline(always)]
    fn attempt<F>(&mut self, rhs: &mut F, step: &Step<'_, T, S>, y_new: &mut S) -> Attempt<T>
    where
        F: FnMut(T, &S) -> S,
    {
        let c = constant::<T>;
        let (t, y, h, t_new) = (step.t, step.y, step.h, step.t_new);
        let k1 = &self.k1;
        let k2 = rhs(t + c(C2) * h, &combine(y, &[(h * c(A21), k1)]));
        let k3 = rhs(
            t + c(C3) * h,
            &combine(y, &[(h * c(A31), k1), (h * c(A32), &k2)]),
        );
        let k4 = rhs(
            t + c(C4) * h,
            &combine(y, &[(h * c(A41), k1), (h * c(A42), &k2), (h * c(A43), &k3)]),
        );
        let k5 = rhs(
            t + c(C5) * h,
            &combine(
                y,
                &[
                    (h * c(A51), k1),
                    (h * c(A52), &k2),
                    (h * c(A53), &k3),
                    (h * c(A54), &k4),
                ],
            ),
        );
        let k6 = rhs(
            t_new,
            &combine(
                y,
                &[
                    (h * c(A61), k1),
                    (h * c(A62), &k2),
                    (h * c(A63), &k3),
                    (h * c(A64), &k4),
                    (h * c(A65), &k5),
                ],
            ),
        );
        *y_new = combine(
            y,
            &[
                (h * c(A71), k1),
                (h * c(A73), &k3),
                (h * c(A74), &k4),
                (h * c(A75), &k5),
                (h * c(A76), &k6),
            ],
        );
        let k7 = rhs(t_new, y_new);
        let mut err_state = k1.scaled(h * c(E1));
        err_state.axpy(h * c(E3), &k3);
        err_state.axpy(h * c(E4), &k4);
        err_state.axpy(h * c(E5), &k5);
        err_state.axpy(h * c(E6), &k6);
        err_state.axpy(h * c(E7), &k7);
        let mut sum = ErrorSum::default();
        err_state.accumulate_error(y, y_new, step.tol, &mut sum);
        let err = sum.rms();
        let finite = y_new.all_finite() && k7.all_finite() && err.is_finite();
        (self.k3, self.k4, self.k5, self.k6, self.k7) = (k3, k4, k5, k6, k7);
        if finite {
            Attempt::Norm(err)
        } else {
            Attempt::NonFinite
        }
    }

    // As `attempt`.
    #[inline(always)]
    fn dense_output(&self, step: &Step<'_, T, S>, y_new: &S) -> Option<Dense<T, S>> {
        let c = constant::<T>;
        let (y, h) = (step.y, step.h);
        let mut ydiff = y_new.clone();
        ydiff.axpy(-T::one(), y);
        let mut r3 = self.k1.scaled(h);
        r3.axpy(-T::one(), &ydiff);
        let mut r4 = ydiff.clone();
        r4.axpy(-h, &self.k7);
        r4.axpy(-T::one(), &r3);
        let mut r5 = self.k1.scaled(h * c(D1));
        r5.axpy(h * c(D3), &self.k3);
        r5.axpy(h * c(D4), &self.k4);
        r5.axpy(h * c(D5), &self.k5);
        r5.axpy(h * c(D6), &self.k6);
        r5.axpy(h * c(D7), &self.k7);
        Some(Dense {
            t0: step.t,
            h,
            y0: y.clone(),
            r2: ydiff,
            r3,
            r4,
            r5,
        })
    }

    fn advance<F>(&mut self, rhs: &mut F, t: T, y: &S, first_same_as_last: bool)
    where
        F: FnMut(T, &S) -> S,
    {
        if first_same_as_last {
            self.k1.assign(&self.k7);
        } else {
            // k₇ is f at the uncorrected state.
            self.k1 = rhs(t, y);
        }
    }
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
        self.settings.check(t0, y0, t_end)?;
        let mut stages = Stages::new(y0);
        Ok(adaptive::solve(
            &self.settings,
            &mut stages,
            f,
            t0,
            y0,
            t_end,
            control,
        ))
    }
}
