//! Reference problems with analytic solutions and one harness that runs any
//! [`Solver`] on them: the shared test library for integrators (enabled by the
//! `testing` feature, so that dependent crates and benchmarks can use it too).
//!
//! ```
//! use adaptid_core::testing::{empirical_order, ExponentialDecay};
//! use adaptid_core::{FixedStep, Heun};
//! let order = empirical_order(FixedStep(Heun), &ExponentialDecay::default(), &[0.02, 0.01, 0.005])?;
//! assert!((order - 2.0).abs() < 0.2);
//! # Ok::<(), adaptid_core::Error>(())
//! ```

use nalgebra::{Matrix2, SMatrix, SVector, Vector1, Vector2};

use crate::law::Signals;
use crate::{
    AdaptiveLaw, Control, End, Error, Integrator, OdeState, Parameterisation, Scalar, Solver,
    Statistics,
};

/// An integrator with its [stability radius](Integrator::stability_radius)
/// hidden, so that the step guards cannot see an unstable step: the tests of
/// the detectors behind the guard (a non-finite state, the divergence bound, a
/// covariance losing definiteness) run on it.
///
/// ```
/// use adaptid_core::testing::Unguarded;
/// use adaptid_core::{Integrator, Rk4};
/// assert_eq!(Integrator::<f64>::stability_radius(&Unguarded(Rk4)), None);
/// assert_eq!(Integrator::<f64>::order(&Unguarded(Rk4)), 4);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Unguarded<I>(pub I);

impl<T: Scalar, I: Integrator<T>> Integrator<T> for Unguarded<I> {
    fn order(&self) -> u32 {
        self.0.order()
    }
    fn stages(&self) -> usize {
        self.0.stages()
    }
    const EXPLICIT_RUNGE_KUTTA: bool = I::EXPLICIT_RUNGE_KUTTA;
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: T, y: &S, h: T) -> S
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
    {
        self.0.step(f, t, y, h)
    }
}

/// A law with its [`after_step`](AdaptiveLaw::after_step) hook removed: its
/// continuous part only, with no covariance resetting, no clamp into a
/// projection set and no definiteness check. The negative control of the tests
/// that the hook is applied.
///
/// ```
/// use adaptid_core::robust::Modified;
/// use adaptid_core::BoxProjection;
/// use adaptid_core::testing::WithoutAfterStep;
/// use adaptid_core::{state::NoState, AdaptationGain, AdaptiveLaw, Lyapunov};
/// use nalgebra::Vector2;
/// let boxed = Modified::new(Lyapunov::new(AdaptationGain::scalar(1.0)?), BoxProjection::new(Vector2::zeros(), Vector2::new(1.0, 1.0))?);
/// let mut theta = Vector2::new(2.0, 0.5);
/// type Boxed = Modified<Lyapunov<f64, 2>, BoxProjection<f64, 2>>;
/// assert!(<Boxed as AdaptiveLaw<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>>::HAS_AFTER_STEP);
/// assert!(!<WithoutAfterStep<Boxed> as AdaptiveLaw<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>>::HAS_AFTER_STEP);
/// let plain = WithoutAfterStep(boxed);
/// assert!(!AdaptiveLaw::<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>::after_step(&plain, &mut theta, &mut NoState::default(), 0.0)?);
/// assert_eq!(theta, Vector2::new(2.0, 0.5));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WithoutAfterStep<L>(pub L);

impl<T, L, const N: usize, const M: usize, const P: usize>
    AdaptiveLaw<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
    for WithoutAfterStep<L>
where
    T: Scalar,
    L: AdaptiveLaw<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    type State = L::State;

    fn initial_state(
        &self,
        shape: (nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>),
    ) -> Self::State {
        self.0.initial_state(shape)
    }
    fn check_start(&self, theta_hat: &SVector<T, P>) -> Result<(), crate::Error> {
        self.0.check_start(theta_hat)
    }
    #[inline]
    fn normalisation(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> T {
        self.0.normalisation(x, u)
    }
    #[inline]
    fn rates<
        Par: Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        signals: &Signals<'_, T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>, Par>,
        state: &Self::State,
    ) -> (SVector<T, P>, Self::State) {
        self.0.rates(signals, state)
    }
    #[inline]
    fn stiffness<
        Par: Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        signals: &Signals<'_, T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>, Par>,
        p_norm: T,
        state: &Self::State,
    ) -> T {
        self.0.stiffness(signals, p_norm, state)
    }
    fn lyapunov(
        &self,
        p: &SMatrix<T, N, N>,
        eps: &SVector<T, N>,
        theta_tilde: &SVector<T, P>,
        state: &Self::State,
    ) -> Option<T> {
        self.0.lyapunov(p, eps, theta_tilde, state)
    }
}

/// An initial-value problem y' = f(t, y), y(0) = y₀ on [0, t_end], with its
/// exact solution.
///
/// ```
/// use adaptid_core::testing::{run_problem, ReferenceProblem};
/// use adaptid_core::{FixedStep, Rk4};
/// use nalgebra::Vector1;
/// /// y' = t, y(t) = t²/2: RK4 is exact on it.
/// struct Ramp;
/// impl ReferenceProblem<1> for Ramp {
///     fn name(&self) -> &'static str { "ramp" }
///     fn rhs(&self, t: f64, _y: &Vector1<f64>) -> Vector1<f64> { Vector1::new(t) }
///     fn exact(&self, t: f64) -> Vector1<f64> { Vector1::new(t * t / 2.0) }
///     fn t_end(&self) -> f64 { 2.0 }
/// }
/// assert!(run_problem(FixedStep(Rk4), &Ramp, 0.1, &[])?.final_error < 1e-14);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub trait ReferenceProblem<const D: usize> {
    /// A short name for messages.
    ///
    /// ```
    /// use adaptid_core::testing::{ExponentialDecay, ReferenceProblem};
    /// assert_eq!(ExponentialDecay::default().name(), "exponential decay");
    /// ```
    fn name(&self) -> &'static str;
    /// The right-hand side f(t, y).
    ///
    /// ```
    /// use adaptid_core::testing::{HarmonicOscillator, ReferenceProblem};
    /// let p = HarmonicOscillator::default();
    /// // The exact solution satisfies y' = f(t, y): check by a central difference.
    /// let (t, h) = (0.7, 1e-5);
    /// let fd = (p.exact(t + h) - p.exact(t - h)) / (2.0 * h);
    /// assert!((fd - p.rhs(t, &p.exact(t))).amax() < 1e-8);
    /// ```
    fn rhs(&self, t: f64, y: &SVector<f64, D>) -> SVector<f64, D>;
    /// The exact solution y(t); y(0) is the initial state.
    ///
    /// ```
    /// use adaptid_core::testing::{ExponentialDecay, ReferenceProblem};
    /// let p = ExponentialDecay { rate: 1.0, y0: 2.0, t_end: 1.0 };
    /// assert!((p.exact(1.0)[0] - 2.0 * (-1.0_f64).exp()).abs() < 1e-15);
    /// ```
    fn exact(&self, t: f64) -> SVector<f64, D>;
    /// The final time.
    ///
    /// ```
    /// use adaptid_core::testing::{ExponentialDecay, ReferenceProblem};
    /// assert_eq!(ExponentialDecay::default().t_end(), 4.0);
    /// ```
    fn t_end(&self) -> f64;
}

/// y' = −λy, y(t) = y₀e^{−λt}.
///
/// ```
/// use adaptid_core::testing::{ExponentialDecay, ReferenceProblem};
/// let p = ExponentialDecay { rate: 2.0, y0: 3.0, t_end: 1.0 };
/// assert_eq!(p.exact(0.0)[0], 3.0);
/// assert_eq!(p.rhs(0.0, &p.exact(0.0))[0], -6.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExponentialDecay {
    /// λ.
    pub rate: f64,
    /// y(0).
    pub y0: f64,
    /// Final time.
    pub t_end: f64,
}

impl Default for ExponentialDecay {
    fn default() -> Self {
        Self {
            rate: 1.0,
            y0: 1.0,
            t_end: 4.0,
        }
    }
}

impl ReferenceProblem<1> for ExponentialDecay {
    fn name(&self) -> &'static str {
        "exponential decay"
    }
    fn rhs(&self, _t: f64, y: &Vector1<f64>) -> Vector1<f64> {
        -self.rate * y
    }
    fn exact(&self, t: f64) -> Vector1<f64> {
        Vector1::new(self.y0 * (-self.rate * t).exp())
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
}

/// x'' = −ω²x as (x, v): x = cos ωt, v = −ω sin ωt from (1, 0). Neutrally
/// stable, so phase errors accumulate instead of decaying.
///
/// ```
/// use adaptid_core::testing::{HarmonicOscillator, ReferenceProblem};
/// let p = HarmonicOscillator::default();
/// assert_eq!(p.exact(0.0), nalgebra::Vector2::new(1.0, 0.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HarmonicOscillator {
    /// ω.
    pub omega: f64,
    /// Final time.
    pub t_end: f64,
}

impl Default for HarmonicOscillator {
    fn default() -> Self {
        Self {
            omega: 2.0,
            t_end: 4.0,
        }
    }
}

impl ReferenceProblem<2> for HarmonicOscillator {
    fn name(&self) -> &'static str {
        "harmonic oscillator"
    }
    fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(y[1], -self.omega * self.omega * y[0])
    }
    fn exact(&self, t: f64) -> Vector2<f64> {
        let w = self.omega;
        Vector2::new((w * t).cos(), -w * (w * t).sin())
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
}

/// A damped rotation driven by a sinusoid, y' = Ay + b sin ωt with
/// A = −aI + w₀J, J = [[0, 1], [−1, 0]], so e^{At} = e^{−at}[[cos w₀t, sin w₀t], [−sin w₀t, cos w₀t]].
///
/// The exact solution is y = y_p + e^{At}(y₀ − y_p(0)) with the periodic part
/// y_p = α sin ωt + β cos ωt, β = −ω(A² + ω²I)⁻¹b, α = Aβ/ω.
///
/// ```
/// use adaptid_core::testing::{ForcedLinear, ReferenceProblem};
/// let p = ForcedLinear::default();
/// // The exact solution satisfies the equation: compare y' by central differences.
/// let (t, d) = (1.3, 1e-5);
/// let dy = (p.exact(t + d) - p.exact(t - d)) / (2.0 * d);
/// assert!((dy - p.rhs(t, &p.exact(t))).amax() < 1e-8);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForcedLinear {
    /// Decay rate a > 0.
    pub decay: f64,
    /// Rotation rate w₀.
    pub rotation: f64,
    /// Forcing frequency ω (≠ 0).
    pub forcing: f64,
    /// Forcing direction b.
    pub b: Vector2<f64>,
    /// y(0).
    pub y0: Vector2<f64>,
    /// Final time.
    pub t_end: f64,
}

impl Default for ForcedLinear {
    fn default() -> Self {
        Self {
            decay: 0.5,
            rotation: 2.0,
            forcing: 3.0,
            b: Vector2::new(1.0, 0.5),
            y0: Vector2::new(1.0, 0.0),
            t_end: 4.0,
        }
    }
}

impl ForcedLinear {
    fn a(&self) -> Matrix2<f64> {
        Matrix2::new(-self.decay, self.rotation, -self.rotation, -self.decay)
    }

    /// (α, β) of the periodic part.
    fn periodic(&self) -> (Vector2<f64>, Vector2<f64>) {
        let (a, w) = (self.a(), self.forcing);
        // A² + ω²I is invertible for a > 0: its eigenvalues are (−a ± iw₀)² + ω² ≠ 0.
        let m = (a * a + Matrix2::identity() * (w * w))
            .try_inverse()
            .unwrap_or_else(Matrix2::zeros);
        let beta = -w * (m * self.b);
        (a * beta / w, beta)
    }
}

impl ReferenceProblem<2> for ForcedLinear {
    fn name(&self) -> &'static str {
        "forced linear system"
    }
    fn rhs(&self, t: f64, y: &Vector2<f64>) -> Vector2<f64> {
        self.a() * y + self.b * (self.forcing * t).sin()
    }
    fn exact(&self, t: f64) -> Vector2<f64> {
        let (alpha, beta) = self.periodic();
        let (c, s) = ((self.rotation * t).cos(), (self.rotation * t).sin());
        let rotation = Matrix2::new(c, s, -s, c) * (-self.decay * t).exp();
        let wt = self.forcing * t;
        alpha * wt.sin() + beta * wt.cos() + rotation * (self.y0 - beta)
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
}

/// What one run of a solver on a reference problem gives.
///
/// ```
/// use adaptid_core::testing::{run_problem, ExponentialDecay};
/// use adaptid_core::{End, FixedStep, Rk4};
/// let run = run_problem(FixedStep(Rk4), &ExponentialDecay::default(), 0.01, &[1.0, 2.0])?;
/// assert_eq!((run.end, run.statistics.steps), (End::Reached, 400));
/// assert_eq!(run.outputs.iter().map(|o| o.0).collect::<Vec<_>>(), vec![1.0, 2.0]);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ProblemRun<const D: usize> {
    /// How the run ended.
    pub end: End,
    /// Work done.
    pub statistics: Statistics,
    /// The state reached at the end.
    pub final_state: SVector<f64, D>,
    /// max |y − y_exact| at the final time.
    pub final_error: f64,
    /// (t, y at t, max |y − y_exact|) at each requested output time inside (0, t_end].
    pub outputs: Vec<(f64, SVector<f64, D>, f64)>,
}

/// Collects the outputs at the requested times and their errors.
struct Outputs<'a, Pb, const D: usize> {
    problem: &'a Pb,
    times: &'a [f64],
    collected: Vec<(f64, SVector<f64, D>, f64)>,
}

impl<Pb: ReferenceProblem<D>, const D: usize> Control<f64, SVector<f64, D>> for Outputs<'_, Pb, D> {
    fn next_output(&mut self, after: f64) -> Option<f64> {
        self.times.iter().copied().find(|&t| t > after)
    }
    fn output(&mut self, t: f64, y: &SVector<f64, D>) {
        let error = (y - self.problem.exact(t)).amax();
        self.collected.push((t, *y, error));
    }
}

/// Runs `solver` on `problem` from y(0) to its final time with `step` (the
/// fixed step; an adaptive solver ignores it), asking for output at `times`
/// (sorted).
///
/// ```
/// use adaptid_core::testing::{run_problem, HarmonicOscillator};
/// use adaptid_core::{Dopri5, End};
/// let run = run_problem(Dopri5::new(1e-8, 1e-10), &HarmonicOscillator::default(), 0.0, &[0.5, 1.0])?;
/// assert_eq!(run.end, End::Reached);
/// assert_eq!(run.outputs.len(), 2);
/// assert!(run.final_error < 1e-6);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// As for [`Solver::solve`].
pub fn run_problem<S: Solver<f64>, Pb: ReferenceProblem<D>, const D: usize>(
    mut solver: S,
    problem: &Pb,
    step: f64,
    times: &[f64],
) -> Result<ProblemRun<D>, Error> {
    let mut outputs = Outputs {
        problem,
        times,
        collected: Vec::with_capacity(times.len()),
    };
    let t_end = problem.t_end();
    let solution = solver.solve(
        &mut |t, y: &SVector<f64, D>| problem.rhs(t, y),
        0.0,
        &problem.exact(0.0),
        t_end,
        step,
        &mut outputs,
    )?;
    Ok(ProblemRun {
        end: solution.end,
        statistics: solution.statistics,
        final_error: (solution.y - problem.exact(solution.t)).amax(),
        final_state: solution.y,
        outputs: outputs.collected,
    })
}

/// The empirical order of convergence of a fixed-step solver on `problem`:
/// the least-squares slope of ln(final error) against ln(step) over `steps`.
///
/// ```
/// use adaptid_core::testing::{empirical_order, HarmonicOscillator};
/// use adaptid_core::{Error, FixedStep, Rk4};
/// let order = empirical_order(FixedStep(Rk4), &HarmonicOscillator::default(), &[0.1, 0.05, 0.025])?;
/// assert!((order - 4.0).abs() < 0.2);
/// assert!(matches!(empirical_order(FixedStep(Rk4), &HarmonicOscillator::default(), &[0.1]), Err(Error::DimensionMismatch { .. })));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// As for [`Solver::solve`], and [`Error::DimensionMismatch`] for fewer than
/// two steps.
pub fn empirical_order<S: Solver<f64> + Clone, Pb: ReferenceProblem<D>, const D: usize>(
    solver: S,
    problem: &Pb,
    steps: &[f64],
) -> Result<f64, Error> {
    if steps.len() < 2 {
        return Err(Error::DimensionMismatch {
            name: "steps for an order estimate",
            expected: 2,
            found: steps.len(),
        });
    }
    let mut points = Vec::with_capacity(steps.len());
    for &h in steps {
        let run = run_problem(solver.clone(), problem, h, &[])?;
        points.push((h.ln(), run.final_error.ln()));
    }
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(sx, sy), &(x, y)| (sx + x / n, sy + y / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(sxy, sxx), &(x, y)| {
        (sxy + (x - mx) * (y - my), sxx + (x - mx) * (x - mx))
    });
    Ok(sxy / sxx)
}
