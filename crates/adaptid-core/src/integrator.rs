//! One-step explicit integrators over any [`OdeState`], and the [`Solver`]
//! interface that runs them (or the adaptive [`Dopri5`](crate::Dopri5)) over an interval.

use core::ops::ControlFlow;

use crate::check::ensure_positive;
use crate::scalar::{constant, to_f64};
use crate::{Error, OdeState, Scalar};

/// An explicit one-step method: advances `y` from `t` to `t + h` using the
/// right-hand side `f(t, y)`.
///
/// The method is generic over the state, so the same integrator advances a
/// plant, an identifier, or both together.
///
/// ```
/// use adaptid_core::{Integrator, Rk4};
/// use nalgebra::Vector1;
/// // ẏ = −y from y(0) = 1: one RK4 step of h = 0.1 matches e^{−0.1} to O(h⁵).
/// let y = Rk4.step(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 0.1);
/// assert!((y[0] - (-0.1_f64).exp()).abs() < 1e-6);
/// assert_eq!(Integrator::<f64>::stages(&Rk4), 4);
/// ```
pub trait Integrator<T: Scalar> {
    /// The order of the global error, O(hᵒʳᵈᵉʳ).
    ///
    /// ```
    /// use adaptid_core::{Euler, Heun, Integrator, Rk4};
    /// assert_eq!((Integrator::<f64>::order(&Euler), Integrator::<f64>::order(&Heun), Integrator::<f64>::order(&Rk4)), (1, 2, 4));
    /// ```
    fn order(&self) -> u32;
    /// Right-hand-side evaluations per step.
    ///
    /// ```
    /// use adaptid_core::{Euler, Heun, Integrator};
    /// assert_eq!((Integrator::<f64>::stages(&Euler), Integrator::<f64>::stages(&Heun)), (1, 2));
    /// ```
    fn stages(&self) -> usize;
    /// The stability radius r used by the step guards (theory §7): the method
    /// is stable on y' = λy for every hλ with |hλ| ≤ r whose argument lies in
    /// [100°, 260°], that is every eigenvalue damped by at least sin 10° of its
    /// modulus. `None` (the default) for a method that does not state one: it
    /// is then not guarded.
    ///
    /// Measured on the methods' stability polynomials: RK4 is stable on the
    /// whole left half-disc of radius 2.61 (so also for undamped modes),
    /// Heun on that sector up to 1.32 and Euler up to 0.35; Euler and Heun are
    /// unstable on the imaginary axis at any step.
    ///
    /// ```
    /// use adaptid_core::{Euler, Heun, Integrator, Rk4};
    /// assert_eq!(Integrator::<f64>::stability_radius(&Rk4), Some(2.6));
    /// assert!(Integrator::<f64>::stability_radius(&Euler) < Integrator::<f64>::stability_radius(&Heun));
    /// ```
    fn stability_radius(&self) -> Option<f64> {
        None
    }
    /// Whether [`step`](Self::step) is an explicit Runge–Kutta step: the new
    /// state and every stage state are `y` plus linear combinations of the
    /// earlier stages' rates, with coefficients that depend on `h` alone.
    ///
    /// Such a step commutes with any linear map of the state that carries the
    /// right-hand side into another one (docs/theory.md §10). The held online
    /// update [`SeriesParallel::update`](crate::SeriesParallel::update) uses
    /// this to integrate x̂ and Φθ̂ instead of x̂ and θ̂ when the law allows it:
    /// the same numbers to rounding, for less work. `false` by default, which
    /// keeps a method that does not say so on the full state; Euler, Heun and
    /// RK4 set it.
    ///
    /// ```
    /// use adaptid_core::{Euler, Integrator, Rk4};
    /// assert!(<Rk4 as Integrator<f64>>::EXPLICIT_RUNGE_KUTTA);
    /// assert!(<Euler as Integrator<f32>>::EXPLICIT_RUNGE_KUTTA);
    /// ```
    const EXPLICIT_RUNGE_KUTTA: bool = false;
    /// One step of size `h` from `(t, y)`; returns the new state.
    ///
    /// ```
    /// use adaptid_core::{Heun, Integrator};
    /// use nalgebra::Vector1;
    /// // ẏ = t: Heun (the trapezoidal rule here) is exact on a linear integrand.
    /// let y = Heun.step(&mut |t: f64, _y: &Vector1<f64>| Vector1::new(t), 0.0, &Vector1::new(0.0), 2.0);
    /// assert_eq!(y[0], 2.0);
    /// ```
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S;

    /// The step of [`step`](Self::step) with `y` advanced in place and the
    /// right-hand side writing its rate into a buffer, `f(t, y, ẏ)`: the
    /// stage states live in `work`, which keeps them from one step to the
    /// next. At run-time sizes (nalgebra's `Dyn`) this is the step that
    /// allocates nothing once `work` is filled; at static sizes both are the
    /// same work.
    ///
    /// The buffer handed to `f` holds an earlier rate (or a copy of `y` on
    /// the first call) and must be overwritten whole. The default goes
    /// through [`step`](Self::step); Euler, Heun and RK4 step in place, with
    /// the same sums in the same order, so the two agree to the bit.
    ///
    /// ```
    /// use adaptid_core::{integrator::StepWork, Integrator, Rk4};
    /// use nalgebra::DVector;
    /// let mut f = |_t: f64, y: &DVector<f64>, dy: &mut DVector<f64>| dy.copy_from(&-y);
    /// let (mut y, mut work) = (DVector::from_element(2, 1.0), StepWork::new());
    /// Rk4.step_in_place(&mut f, 0.0, &mut y, 0.1, &mut work);
    /// let stepped = Rk4.step(&mut |_t, y: &DVector<f64>| -y, 0.0, &DVector::from_element(2, 1.0), 0.1);
    /// assert_eq!(y, stepped);
    /// ```
    #[inline]
    fn step_in_place<S, F>(&mut self, f: &mut F, t: T, y: &mut S, h: T, work: &mut StepWork<S>)
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S, &mut S),
    {
        let [rate, _, _] = work.buffers(y);
        let next = self.step(
            &mut |t, s: &S| {
                f(t, s, rate);
                rate.clone()
            },
            t,
            y,
            h,
        );
        y.assign(&next);
    }
}

/// The stage states of [`Integrator::step_in_place`], kept by the caller
/// from one step to the next so that a step at run-time sizes allocates
/// nothing: three states, made as copies of the first state stepped.
///
/// ```
/// use adaptid_core::{integrator::StepWork, Euler, Integrator};
/// use nalgebra::Vector1;
/// let mut work = StepWork::new();
/// let mut y = Vector1::new(1.0);
/// for _ in 0..10 {
///     Euler.step_in_place(&mut |_t, y: &Vector1<f64>, dy: &mut Vector1<f64>| *dy = -y, 0.0, &mut y, 0.1, &mut work);
/// }
/// assert!((y[0] - 0.9_f64.powi(10)).abs() < 1e-15);
/// ```
#[derive(Debug, Clone)]
pub struct StepWork<S> {
    buffers: [Option<S>; 3],
}

impl<S> Default for StepWork<S> {
    fn default() -> Self {
        Self::new()
    }
}

impl<S> StepWork<S> {
    /// No buffers yet: the first step makes them.
    ///
    /// ```
    /// use adaptid_core::integrator::StepWork;
    /// let work = StepWork::<f64>::new();
    /// # let _ = work;
    /// ```
    pub const fn new() -> Self {
        Self {
            buffers: [None, None, None],
        }
    }
}

impl<S: OdeState> StepWork<S> {
    /// The three buffers, made as copies of `like` where missing or of
    /// another size (by [`OdeState::component_count`]; a state of another
    /// run), so that the right-hand side always gets a buffer of its state's
    /// size. For a custom [`Integrator::step_in_place`].
    ///
    /// ```
    /// use adaptid_core::integrator::StepWork;
    /// use nalgebra::DVector;
    /// let mut work = StepWork::new();
    /// let [a, _, _] = work.buffers(&DVector::<f64>::zeros(3));
    /// assert_eq!(a.len(), 3);
    /// let [a, _, _] = work.buffers(&DVector::<f64>::zeros(5));
    /// assert_eq!(a.len(), 5);
    /// ```
    #[inline]
    pub fn buffers(&mut self, like: &S) -> [&mut S; 3] {
        let size = like.component_count();
        let [a, b, c] = &mut self.buffers;
        let fit = |slot: &'_ mut Option<S>| {
            if slot.as_ref().is_none_or(|s| s.component_count() != size) {
                *slot = Some(like.clone());
            }
        };
        fit(a);
        fit(b);
        fit(c);
        let (Some(a), Some(b), Some(c)) = (a, b, c) else {
            unreachable!("every slot was filled above")
        };
        [a, b, c]
    }
}

/// `y + a·x` as a new state.
#[inline]
fn add<S: OdeState>(y: &S, a: S::Scalar, x: &S) -> S {
    let mut out = y.clone();
    out.axpy(a, x);
    out
}

/// Explicit (forward) Euler: first order, one evaluation per step.
///
/// ```
/// use adaptid_core::{Euler, Integrator};
/// use nalgebra::Vector1;
/// let y = Euler.step(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 0.1);
/// assert_eq!(y[0], 0.9);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Euler;

impl<T: Scalar> Integrator<T> for Euler {
    fn order(&self) -> u32 {
        1
    }
    fn stages(&self) -> usize {
        1
    }
    fn stability_radius(&self) -> Option<f64> {
        Some(0.35)
    }
    const EXPLICIT_RUNGE_KUTTA: bool = true;
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        add(y, h, &f(t, y))
    }
    #[inline]
    fn step_in_place<S, F>(&mut self, f: &mut F, t: T, y: &mut S, h: T, work: &mut StepWork<S>)
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S, &mut S),
    {
        let [k, _, _] = work.buffers(y);
        f(t, y, k);
        y.axpy(h, k);
    }
}

/// Heun's method (explicit trapezoidal rule): second order, two evaluations per step.
///
/// ```
/// use adaptid_core::{Heun, Integrator};
/// use nalgebra::Vector1;
/// // For ẏ = −y Heun's step is y·(1 − h + h²/2).
/// let y = Heun.step(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 0.1);
/// assert!((y[0] - 0.905).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Heun;

impl<T: Scalar> Integrator<T> for Heun {
    fn order(&self) -> u32 {
        2
    }
    fn stages(&self) -> usize {
        2
    }
    fn stability_radius(&self) -> Option<f64> {
        Some(1.3)
    }
    const EXPLICIT_RUNGE_KUTTA: bool = true;
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        let half: T = constant(0.5);
        let k1 = f(t, y);
        let k2 = f(t + h, &add(y, h, &k1));
        let mut out = add(y, half * h, &k1);
        out.axpy(half * h, &k2);
        out
    }
    #[inline]
    fn step_in_place<S, F>(&mut self, f: &mut F, t: T, y: &mut S, h: T, work: &mut StepWork<S>)
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S, &mut S),
    {
        let half: T = constant(0.5);
        let [k, stage, out] = work.buffers(y);
        f(t, y, k);
        stage.assign_sum(y, h, k);
        out.assign_sum(y, half * h, k);
        f(t + h, stage, k);
        out.axpy(half * h, k);
        // The new state is `out`: a swap, which at run-time sizes moves
        // pointers instead of copying.
        core::mem::swap(y, out);
    }
}

/// The classical fourth-order Runge–Kutta method, four evaluations per step.
///
/// ```
/// use adaptid_core::{Integrator, Rk4};
/// use nalgebra::Vector1;
/// // For ẏ = −y the RK4 step is the degree-4 Taylor polynomial of e^{−h}.
/// let h = 0.1_f64;
/// let y = Rk4.step(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), h);
/// let taylor = 1.0 - h + h * h / 2.0 - h.powi(3) / 6.0 + h.powi(4) / 24.0;
/// assert!((y[0] - taylor).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rk4;

impl<T: Scalar> Integrator<T> for Rk4 {
    fn order(&self) -> u32 {
        4
    }
    fn stages(&self) -> usize {
        4
    }
    fn stability_radius(&self) -> Option<f64> {
        Some(2.6)
    }
    const EXPLICIT_RUNGE_KUTTA: bool = true;
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        let half_h = h * constant::<T>(0.5);
        let sixth_h = h / constant::<T>(6.0);
        let third_h = sixth_h + sixth_h;
        // The four stages as one loop, so that `f` has a single call site and
        // the compiler inlines it (four call sites keep it out of line, and
        // each stage's rate then goes through memory). The sums are formed in
        // the textbook order: y + h/6·k1 + h/3·k2 + h/3·k3 + h/6·k4.
        let nodes = [half_h, half_h, h];
        let weights = [sixth_h, third_h, third_h, sixth_h];
        let mut out = y.clone();
        let mut stage = y.clone();
        let mut at = t;
        for s in 0..4 {
            let k = f(at, &stage);
            out.axpy(weights[s], &k);
            if s < 3 {
                // In place (`assign` keeps the buffers): at run-time sizes a
                // new stage state is a heap allocation per vector; the same
                // sum either way.
                stage.assign(y);
                stage.axpy(nodes[s], &k);
                at = t + nodes[s];
            }
        }
        out
    }
    #[inline]
    fn step_in_place<S, F>(&mut self, f: &mut F, t: T, y: &mut S, h: T, work: &mut StepWork<S>)
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S, &mut S),
    {
        let half_h = h * constant::<T>(0.5);
        let sixth_h = h / constant::<T>(6.0);
        let third_h = sixth_h + sixth_h;
        // The stages of `step`, in its order, in the three buffers.
        let nodes = [half_h, half_h, h];
        let weights = [sixth_h, third_h, third_h, sixth_h];
        let [k, stage, out] = work.buffers(y);
        // The first stage is at y itself; each later stage state and the
        // first term of the sum are y + a·k in one pass.
        f(t, y, k);
        out.assign_sum(y, weights[0], k);
        stage.assign_sum(y, nodes[0], k);
        for s in 1..4 {
            f(t + nodes[s - 1], stage, k);
            out.axpy(weights[s], k);
            if s < 3 {
                stage.assign_sum(y, nodes[s], k);
            }
        }
        // The new state is `out`: a swap, which at run-time sizes moves
        // pointers instead of copying.
        core::mem::swap(y, out);
    }
}

/// Work done by an integration: accepted and rejected steps and right-hand-side
/// evaluations.
///
/// ```
/// use adaptid_core::{FixedStep, Rk4, Solver};
/// use nalgebra::Vector1;
/// let sol = FixedStep(Rk4).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.25, &mut ())?;
/// assert_eq!(sol.statistics.steps, 4);
/// assert_eq!(sol.statistics.rejected_steps, 0);
/// assert_eq!(sol.statistics.rhs_evaluations, 16);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub struct Statistics {
    /// Accepted integrator steps.
    pub steps: usize,
    /// Steps rejected by error control (always 0 for a fixed-step method).
    pub rejected_steps: usize,
    /// Evaluations of the right-hand side.
    pub rhs_evaluations: usize,
    /// Accepted steps after which a discrete correction ([`Control::correct`])
    /// changed the state.
    pub corrections: usize,
}

/// Why an integration could not go on. Each variant carries the time reached;
/// the state at that time is kept in the [`Solution`].
///
/// ```
/// use adaptid_core::StepFailure;
/// let f = StepFailure::StepSizeUnderflow { time: 1.5, step: 1e-20 };
/// assert_eq!(f.time(), 1.5);
/// assert!(f.to_string().contains("t = 1.5"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StepFailure {
    /// A step from `time` produced a non-finite state (at any allowed step size,
    /// for an adaptive method).
    #[error("the state became non-finite in the step from t = {time}")]
    NonFinite {
        /// Time at the start of the failed step.
        time: f64,
    },
    /// Error control asked for a step below the minimum step.
    #[error("the step size fell to {step:.4e} at t = {time}, below the minimum")]
    StepSizeUnderflow {
        /// Time at which the step was attempted.
        time: f64,
        /// The step size error control asked for.
        step: f64,
    },
    /// The number of attempted steps reached the limit.
    #[error("{steps} steps were attempted by t = {time}, the limit")]
    TooManySteps {
        /// Time reached.
        time: f64,
        /// Steps attempted (accepted and rejected).
        steps: usize,
    },
}

impl StepFailure {
    /// The time at which integration stopped.
    ///
    /// ```
    /// use adaptid_core::StepFailure;
    /// assert_eq!(StepFailure::TooManySteps { time: 2.5, steps: 100 }.time(), 2.5);
    /// ```
    pub fn time(&self) -> f64 {
        match *self {
            Self::NonFinite { time }
            | Self::StepSizeUnderflow { time, .. }
            | Self::TooManySteps { time, .. } => time,
        }
    }
}

/// How an integration ended.
///
/// ```
/// use adaptid_core::{End, StepFailure};
/// assert!(End::Reached.is_success());
/// assert!(!End::Failed(StepFailure::NonFinite { time: 0.0 }).is_success());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum End {
    /// The final time was reached.
    Reached,
    /// The [`Control`] asked to stop after an accepted step.
    Stopped,
    /// A step failed; the solution holds the last good state.
    Failed(StepFailure),
}

impl End {
    /// Whether the integration reached its final time or was stopped on request.
    ///
    /// ```
    /// use adaptid_core::{End, StepFailure};
    /// assert!(End::Stopped.is_success());
    /// assert!(!End::Failed(StepFailure::TooManySteps { time: 1.0, steps: 10 }).is_success());
    /// ```
    pub fn is_success(&self) -> bool {
        !matches!(self, Self::Failed(_))
    }
}

/// The result of [`Solver::solve`]: the last good time and state, how the run
/// ended, and the work done.
///
/// ```
/// use adaptid_core::{End, FixedStep, Rk4, Solver};
/// use nalgebra::Vector1;
/// let sol = FixedStep(Rk4).solve(&mut |_t, _y: &Vector1<f64>| Vector1::new(2.0), 0.0, &Vector1::new(0.0), 1.0, 0.25, &mut ())?;
/// assert_eq!((sol.t, sol.y[0], sol.end), (1.0, 2.0, End::Reached));
/// assert_eq!(sol.statistics.steps, 4);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<T, S> {
    /// The time reached.
    pub t: T,
    /// The state at `t`.
    pub y: S,
    /// How the integration ended.
    pub end: End,
    /// Steps and right-hand-side evaluations.
    pub statistics: Statistics,
}

/// One accepted step, from `(t0, y0)` to `(t1, y1)`, as seen by a [`Control`].
///
/// ```
/// use adaptid_core::{AcceptedStep, Control, Euler, FixedStep, Solver};
/// use core::ops::ControlFlow;
/// use nalgebra::Vector1;
/// /// Stops once y has fallen below 1/2.
/// struct Until;
/// impl Control<f64, Vector1<f64>> for Until {
///     fn accepted(&mut self, step: &AcceptedStep<'_, f64, Vector1<f64>>) -> ControlFlow<()> {
///         if step.y1[0] < 0.5 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
///     }
/// }
/// let sol = FixedStep(Euler).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 10.0, 0.1, &mut Until)?;
/// assert!(sol.y[0] < 0.5 && sol.t < 1.0);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct AcceptedStep<'a, T, S> {
    /// 1 for the first step.
    pub index: usize,
    /// Time at the start of the step.
    pub t0: T,
    /// State at the start of the step.
    pub y0: &'a S,
    /// Time at the end of the step.
    pub t1: T,
    /// State at the end of the step.
    pub y1: &'a S,
}

/// What a [`Solver`] reports to while it integrates, and how it is told where
/// to produce output and when to stop. Every method has a default, and `()`
/// is the control that wants nothing.
///
/// ```
/// use adaptid_core::{AcceptedStep, Control, FixedStep, Heun, Solver};
/// use core::ops::ControlFlow;
/// use nalgebra::Vector1;
/// /// Collects y at t = 0.3, 0.6, 0.9.
/// struct Samples(Vec<(f64, f64)>);
/// impl Control<f64, Vector1<f64>> for Samples {
///     fn next_output(&mut self, after: f64) -> Option<f64> {
///         [0.3, 0.6, 0.9].into_iter().find(|&t| t > after)
///     }
///     fn output(&mut self, t: f64, y: &Vector1<f64>) {
///         self.0.push((t, y[0]));
///     }
///     fn accepted(&mut self, _: &AcceptedStep<'_, f64, Vector1<f64>>) -> ControlFlow<()> {
///         ControlFlow::Continue(())
///     }
/// }
/// let mut samples = Samples(Vec::new());
/// // Steps of 0.25 are split so that the outputs fall on the requested times.
/// let sol = FixedStep(Heun).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.25, &mut samples)?;
/// assert_eq!(samples.0.iter().map(|s| s.0).collect::<Vec<_>>(), vec![0.3, 0.6, 0.9]);
/// assert_eq!(sol.statistics.steps, 7);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub trait Control<T: Scalar, S> {
    /// The first time strictly after `after` at which the state is wanted, if any.
    /// Asked at the start and after each output; times beyond the final time are ignored.
    ///
    /// ```
    /// use adaptid_core::{Control, FixedStep, Rk4, Solver};
    /// use nalgebra::Vector1;
    /// /// Wants the state every 0.25.
    /// struct Every(Vec<f64>);
    /// impl Control<f64, Vector1<f64>> for Every {
    ///     fn next_output(&mut self, after: f64) -> Option<f64> { Some((after / 0.25).floor() * 0.25 + 0.25) }
    ///     fn output(&mut self, t: f64, _y: &Vector1<f64>) { self.0.push(t); }
    /// }
    /// let mut every = Every(Vec::new());
    /// FixedStep(Rk4).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.1, &mut every)?;
    /// assert_eq!(every.0, vec![0.25, 0.5, 0.75, 1.0]);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn next_output(&mut self, after: T) -> Option<T> {
        let _ = after;
        None
    }
    /// The state at a time returned by [`next_output`](Self::next_output), exactly.
    ///
    /// ```
    /// use adaptid_core::{Control, Dopri5, Solver};
    /// use nalgebra::Vector1;
    /// /// Records y(1) exactly through the adaptive method's dense output.
    /// struct AtOne(Option<f64>);
    /// impl Control<f64, Vector1<f64>> for AtOne {
    ///     fn next_output(&mut self, after: f64) -> Option<f64> { (after < 1.0).then_some(1.0) }
    ///     fn output(&mut self, _t: f64, y: &Vector1<f64>) { self.0 = Some(y[0]); }
    /// }
    /// let mut at_one = AtOne(None);
    /// Dopri5::new(1e-10, 1e-12).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 3.0, 0.0, &mut at_one)?;
    /// assert!((at_one.0.unwrap() - (-1.0_f64).exp()).abs() < 1e-8);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn output(&mut self, t: T, y: &S) {
        let _ = (t, y);
    }
    /// Called after every accepted step, after the outputs it covers;
    /// `Break` stops the integration there.
    ///
    /// ```
    /// use adaptid_core::{AcceptedStep, Control, End, FixedStep, Rk4, Solver};
    /// use core::ops::ControlFlow;
    /// use nalgebra::Vector1;
    /// /// Counts steps and stops after three.
    /// struct Three(usize);
    /// impl Control<f64, Vector1<f64>> for Three {
    ///     fn accepted(&mut self, step: &AcceptedStep<'_, f64, Vector1<f64>>) -> ControlFlow<()> {
    ///         self.0 = step.index;
    ///         if step.index == 3 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    ///     }
    /// }
    /// let mut three = Three(0);
    /// let sol = FixedStep(Rk4).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.1, &mut three)?;
    /// assert_eq!((sol.end, three.0), (End::Stopped, 3));
    /// assert!((sol.t - 0.3).abs() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn accepted(&mut self, step: &AcceptedStep<'_, T, S>) -> ControlFlow<()> {
        let _ = step;
        ControlFlow::Continue(())
    }

    /// Whether [`accepted`](Self::accepted) does anything. Asked once, before
    /// the first step: a fixed-step solver then leaves the per-step call out
    /// of its loop. The default says yes.
    ///
    /// ```
    /// use adaptid_core::{AcceptedStep, Control, FixedStep, Rk4, Solver};
    /// use core::ops::ControlFlow;
    /// use nalgebra::Vector1;
    /// /// Counts the calls of `accepted`; `.1` is its answer to `wants_steps`.
    /// struct Count(usize, bool);
    /// impl Control<f64, Vector1<f64>> for Count {
    ///     fn accepted(&mut self, _: &AcceptedStep<'_, f64, Vector1<f64>>) -> ControlFlow<()> {
    ///         self.0 += 1;
    ///         ControlFlow::Continue(())
    ///     }
    ///     fn wants_steps(&self) -> bool { self.1 }
    /// }
    /// for wanted in [true, false] {
    ///     let mut count = Count(0, wanted);
    ///     FixedStep(Rk4).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.25, &mut count)?;
    ///     assert_eq!(count.0, if wanted { 4 } else { 0 });
    /// }
    /// assert!(!Control::<f64, Vector1<f64>>::wants_steps(&()));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn wants_steps(&self) -> bool {
        true
    }

    /// A discrete correction of the state just computed at the end `t` of an
    /// accepted step, such as a covariance reset or θ̂ clamped back into a
    /// set; returns whether it changed anything, and must leave `y` as it was
    /// when it returns `false`. The corrected state is the one output at `t`,
    /// passed to [`accepted`](Self::accepted) and integrated on (outputs
    /// inside an adaptive step interpolate the uncorrected solution); a
    /// correction that makes it non-finite ends the run in
    /// [`StepFailure::NonFinite`]. Called only when
    /// [`wants_corrections`](Self::wants_corrections) says so; the initial
    /// state is taken as given. The default changes nothing.
    ///
    /// ```
    /// use adaptid_core::{Control, Euler, FixedStep, Solver};
    /// use nalgebra::Vector1;
    /// /// Keeps y at or above 1/2.
    /// struct Floor;
    /// impl Control<f64, Vector1<f64>> for Floor {
    ///     fn correct(&mut self, _t: f64, y: &mut Vector1<f64>) -> bool {
    ///         let below = y[0] < 0.5;
    ///         if below {
    ///             y[0] = 0.5;
    ///         }
    ///         below
    ///     }
    ///     fn wants_corrections(&self) -> bool { true }
    /// }
    /// let sol = FixedStep(Euler).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.1, &mut Floor)?;
    /// assert_eq!(sol.y[0], 0.5);
    /// // 0.9^k falls below 1/2 at the 7th step; every step from there is corrected.
    /// assert_eq!(sol.statistics.corrections, 4);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn correct(&mut self, t: T, y: &mut S) -> bool {
        let _ = (t, y);
        false
    }

    /// Whether [`correct`](Self::correct) does anything. Asked once, before the
    /// first step; the default says no.
    ///
    /// ```
    /// use adaptid_core::Control;
    /// use nalgebra::Vector1;
    /// assert!(!Control::<f64, Vector1<f64>>::wants_corrections(&()));
    /// ```
    fn wants_corrections(&self) -> bool {
        false
    }

    /// Whether an [`output`](Self::output) asked the run to stop; asked after
    /// each output, so that a check made only at the outputs can end a
    /// fixed-step run that does not call [`accepted`](Self::accepted). `false`
    /// by default.
    ///
    /// ```
    /// use adaptid_core::{Control, Euler, FixedStep, Solver, End};
    /// use nalgebra::Vector1;
    /// // Stop at the first output where y has fallen below 1/2.
    /// struct Below(bool);
    /// impl Control<f64, Vector1<f64>> for Below {
    ///     fn next_output(&mut self, after: f64) -> Option<f64> { Some(after + 0.1) }
    ///     fn output(&mut self, _t: f64, y: &Vector1<f64>) { self.0 |= y[0] < 0.5; }
    ///     fn halted(&self) -> bool { self.0 }
    /// }
    /// let sol = FixedStep(Euler).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 10.0, 0.1, &mut Below(false))?;
    /// assert_eq!(sol.end, End::Stopped);
    /// assert!((sol.t - 0.7).abs() < 1e-12); // 0.9⁷ < 1/2 < 0.9⁶
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn halted(&self) -> bool {
        false
    }
}

impl<T: Scalar, S> Control<T, S> for () {
    fn wants_steps(&self) -> bool {
        false
    }
}

/// Integrates y' = f(t, y) from `t0` to `t_end`, reporting to a [`Control`].
///
/// Implemented by [`FixedStep`] (any [`Integrator`] at a fixed step) and by the
/// adaptive [`Dopri5`](crate::Dopri5), so one harness drives both.
///
/// ```
/// use adaptid_core::{Dopri5, End, FixedStep, Rk4, Solver};
/// use nalgebra::Vector1;
/// fn final_value<S: Solver<f64>>(mut solver: S) -> f64 {
///     let sol = solver
///         .solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.01, &mut ())
///         .unwrap();
///     assert_eq!(sol.end, End::Reached);
///     sol.y[0]
/// }
/// let exact = (-1.0_f64).exp();
/// assert!((final_value(FixedStep(Rk4)) - exact).abs() < 1e-10);
/// assert!((final_value(Dopri5::new(1e-10, 1e-12)) - exact).abs() < 1e-9);
/// ```
pub trait Solver<T: Scalar> {
    /// Whether the method chooses its own steps by error control.
    ///
    /// ```
    /// use adaptid_core::{Dopri5, FixedStep, Rk4, Solver};
    /// assert!(!Solver::<f64>::is_adaptive(&FixedStep(Rk4)));
    /// assert!(Solver::<f64>::is_adaptive(&Dopri5::<f64>::default()));
    /// ```
    fn is_adaptive(&self) -> bool;

    /// The stability radius of a fixed-step method (see
    /// [`Integrator::stability_radius`]), for the step guards; `None` for an
    /// adaptive method, whose error control keeps its steps stable.
    ///
    /// ```
    /// use adaptid_core::{Dopri5, FixedStep, Rk4, Solver};
    /// assert_eq!(Solver::<f64>::stability_radius(&FixedStep(Rk4)), Some(2.6));
    /// assert_eq!(Solver::<f64>::stability_radius(&Dopri5::<f64>::default()), None);
    /// ```
    fn stability_radius(&self) -> Option<f64> {
        None
    }

    /// Integrates from `(t0, y0)` to `t_end`. `step` is the step of a
    /// fixed-step method; an adaptive method chooses its own and ignores it.
    ///
    /// A step that fails is not an `Err`: the [`Solution`] then ends in
    /// [`End::Failed`] and holds the last good state.
    ///
    /// ```
    /// use adaptid_core::{Error, FixedStep, Rk4, Solver};
    /// use nalgebra::Vector1;
    /// let f = &mut |_t, y: &Vector1<f64>| -y;
    /// assert!(matches!(FixedStep(Rk4).solve(f, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ()), Err(Error::NotPositive { .. })));
    /// assert!(matches!(FixedStep(Rk4).solve(f, 0.0, &Vector1::new(f64::NAN), 1.0, 0.1, &mut ()), Err(Error::NonFinite { .. })));
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a non-positive `step` (fixed-step) or
    /// `t_end − t0`, or a bad setting of the method; [`Error::NonFinite`] for a
    /// non-finite `t0` or `y0`.
    fn solve<S, F, C>(
        &mut self,
        f: &mut F,
        t0: T,
        y0: &S,
        t_end: T,
        step: T,
        control: &mut C,
    ) -> Result<Solution<T, S>, Error>
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
        C: Control<T, S>;
}

/// Checks the interval and the initial state shared by every solver.
pub(crate) fn check_interval<T: Scalar, S: OdeState<Scalar = T>>(
    t0: T,
    y0: &S,
    t_end: T,
) -> Result<(), Error> {
    if !t0.is_finite() {
        return Err(Error::NonFinite {
            name: "t0",
            index: 0,
        });
    }
    if !y0.all_finite() {
        return Err(Error::NonFinite {
            name: "y0",
            index: 0,
        });
    }
    ensure_positive("t_end − t0", t_end - t0)
}

/// An [`Integrator`] run at a fixed step: steps of exactly `step` on the grid
/// t0 + k·step, the last one shortened to land on `t_end`, and a grid step
/// split where the [`Control`] asks for output inside it.
///
/// ```
/// use adaptid_core::{Euler, FixedStep, Solver};
/// use nalgebra::Vector1;
/// let sol = FixedStep(Euler).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 0.2, 0.1, &mut ())?;
/// assert!((sol.y[0] - 0.81).abs() < 1e-15);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FixedStep<I>(pub I);

impl<T: Scalar, I: Integrator<T>> Solver<T> for FixedStep<I> {
    fn is_adaptive(&self) -> bool {
        false
    }

    fn stability_radius(&self) -> Option<f64> {
        self.0.stability_radius()
    }

    fn solve<S, F, C>(
        &mut self,
        f: &mut F,
        t0: T,
        y0: &S,
        t_end: T,
        step: T,
        control: &mut C,
    ) -> Result<Solution<T, S>, Error>
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
        C: Control<T, S>,
    {
        ensure_positive("step", step)?;
        check_interval(t0, y0, t_end)?;
        // An output a rounding away from a grid point does not split it (tol).
        let grid_steps = ensure_grid("steps (t_end − t0) / step", to_f64((t_end - t0) / step))?;
        let tol = step * constant::<T>(1e-9);
        let mut evaluations = 0usize;
        let mut rhs = |t: T, y: &S| {
            evaluations += 1;
            f(t, y)
        };
        let mut statistics = Statistics::default();
        let (mut t, mut y) = (t0, y0.clone());
        let mut k = 0usize;
        let mut pending = control.next_output(t0).filter(|&o| o > t0 && o <= t_end);
        // Most runs record at an interval and stop only at t_end: the per-step
        // call is then skipped (2.5 % of the paper run's instructions).
        let steps_wanted = control.wants_steps();
        let corrections_wanted = control.wants_corrections();
        let end = 'steps: loop {
            let grid = if k + 1 >= grid_steps {
                t_end
            } else {
                t0 + step * constant::<T>((k + 1) as f64)
            };
            let (target, is_output) = match pending {
                Some(o) if o <= grid + tol => {
                    if o >= grid - tol {
                        k += 1;
                    }
                    (o, true)
                }
                _ => {
                    k += 1;
                    (grid, false)
                }
            };
            let mut next = self.0.step(&mut rhs, t, &y, target - t);
            if !next.all_finite() {
                break End::Failed(StepFailure::NonFinite { time: to_f64(t) });
            }
            statistics.steps += 1;
            if corrections_wanted && control.correct(target, &mut next) {
                statistics.corrections += 1;
                if !next.all_finite() {
                    break End::Failed(StepFailure::NonFinite { time: to_f64(t) });
                }
            }
            let mut halted = false;
            if is_output {
                control.output(target, &next);
                halted = control.halted();
                pending = control
                    .next_output(target)
                    .filter(|&o| o > target && o <= t_end);
            }
            let flow = if steps_wanted {
                control.accepted(&AcceptedStep {
                    index: statistics.steps,
                    t0: t,
                    y0: &y,
                    t1: target,
                    y1: &next,
                })
            } else {
                ControlFlow::Continue(())
            };
            t = target;
            y.assign(&next);
            if flow.is_break() || halted {
                break End::Stopped;
            }
            if k >= grid_steps {
                break End::Reached;
            }
            // An output a rounding past a step end is given that state, not a sliver step.
            while let Some(o) = pending.filter(|&o| o <= t + tol && o < t_end) {
                control.output(o, &y);
                if control.halted() {
                    break 'steps End::Stopped;
                }
                pending = control.next_output(o).filter(|&n| n > o && n <= t_end);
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

/// The most steps a fixed-step grid (or the records of a run) may have:
/// 10¹², days of work for any right-hand side. Beyond it, and for a ratio
/// that overflows, the step is refused ([`Error::OutOfRange`]): a `dt` of
/// 1e-308 over 2 s once made one step of 2 s, and a `t_end` of 1e300 a run
/// that never ends.
pub const MAX_GRID_STEPS: f64 = 1e12;

/// `ratio` (an interval over a step) as a step count within
/// [`MAX_GRID_STEPS`], `name` saying which.
pub(crate) fn ensure_grid(name: &'static str, ratio: f64) -> Result<usize, Error> {
    if ratio.is_finite() && ratio <= MAX_GRID_STEPS {
        return Ok(grid_steps(ratio));
    }
    Err(Error::OutOfRange {
        name,
        value: ratio,
        lower: 0.0,
        upper: MAX_GRID_STEPS,
    })
}

/// The number of fixed steps over an interval of `ratio` steps, the last one
/// shortened to land on its end: the one rule of [`FixedStep`]'s grid and the
/// sampled loop's. The tolerance keeps a ratio of 599999.9999… (600 000 steps
/// of 1e-4 over 60, after rounding) from adding a sliver step.
#[inline]
pub(crate) fn grid_steps(ratio: f64) -> usize {
    num_traits::Float::ceil(ratio - 1e-9 * ratio.max(1.0)).max(1.0) as usize
}
