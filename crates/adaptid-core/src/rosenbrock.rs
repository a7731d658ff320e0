//! The L-stable Rosenbrock method RODAS4 (order 4, embedded order 3) with
//! step-size control, for the stiff systems that large adaptation gains make.

use core::fmt;

use nalgebra::DVector;

use crate::adaptive::{self, Attempt, Controller, Landed, Method, Settings, Step};
use crate::scalar::constant;
use crate::state::{ErrorSum, Tolerance};
use crate::{Control, Error, OdeState, Scalar, Solution, Solver};

// RODAS4 of Hairer and Wanner, *Solving ODEs II*, §VI.4 (the coefficient set
// of their code RODAS), in the form that needs no matrix–vector products:
//   (I/(hγ) − J) kᵢ = f(t + αᵢh, y + Σⱼ aᵢⱼkⱼ) + Σⱼ (cᵢⱼ/h) kⱼ + γᵢ h ∂f/∂t,
//   y₁ = y + Σⱼ mⱼkⱼ,  error estimate k₆ (y₁ minus the embedded 3rd-order solution).
// The last two rows of a are the weights: the method is stiffly accurate, so
// R(∞) = 0 (L-stable), and so is its embedded solution.
const STAGES: usize = 6;
const GAMMA: f64 = 0.25;
const ALPHA: [f64; STAGES] = [0.0, 0.386, 0.21, 0.63, 1.0, 1.0];
const GAMMA_SUM: [f64; STAGES] = [0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0];
const M1: f64 = 1.221224509226641;
const M2: f64 = 6.019134481288629;
const M3: f64 = 12.53708332932087;
const M4: f64 = -0.687886036105895;
const A: [[f64; STAGES]; STAGES] = [
    [0.0; STAGES],
    [1.544, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0, 0.0],
    [
        3.314825187068521,
        2.896124015972201,
        0.9986419139977817,
        0.0,
        0.0,
        0.0,
    ],
    [M1, M2, M3, M4, 0.0, 0.0],
    [M1, M2, M3, M4, 1.0, 0.0],
];
const C: [[f64; STAGES]; STAGES] = [
    [0.0; STAGES],
    [-5.6688, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-2.430093356833875, -0.2063599157091915, 0.0, 0.0, 0.0, 0.0],
    [
        -0.1073529058151375,
        -9.594562251023355,
        -20.47028614809616,
        0.0,
        0.0,
        0.0,
    ],
    [
        7.496443313967647,
        -10.24680431464352,
        -33.99990352819905,
        11.7089089320616,
        0.0,
        0.0,
    ],
    [
        8.083246795921522,
        -7.981132988064893,
        -31.52159432874371,
        16.31930543123136,
        -6.058818238834054,
        0.0,
    ],
];
const WEIGHTS: [f64; STAGES] = [M1, M2, M3, M4, 1.0, 1.0];

// Step-size control: safety factor and the bounds on h_new/h (those of
// Hairer's RODAS), the local error being O(h⁴) for the 3rd-order estimate.
const SAFETY: f64 = 0.9;
const SHRINK_LIMIT: f64 = 0.2;
const GROW_LIMIT: f64 = 6.0;

/// RODAS4: a 6-stage Rosenbrock method of order 4 with an embedded
/// 3rd-order solution, both L-stable and stiffly accurate, with step-size
/// control on their difference. For systems whose fastest modes are far
/// faster than the solution wanted and damped: its steps are limited by
/// accuracy, where an explicit method's are limited by its stability
/// radius. Where the fast modes are lightly damped oscillations that the
/// solution carries — the adaptation at large P and Γ beyond the rule of
/// thumb (guide, "why large gains make the adaptation stiff") — every
/// method must resolve them and RK4 is the cheaper one: on the gyroscope at
/// P = 10⁴·I RODAS4 is slower than RK4 at the same accuracy
/// (docs/performance.md, "The stiff route").
///
/// **Stability.** L-stable: stable for every hλ in the closed left
/// half-plane, and R(hλ) → 0 as hλ → ∞, so a stiff mode is damped in one
/// step rather than carried as an oscillation. Its
/// [`stability_radius`](Solver::stability_radius) is `None`, like every
/// adaptive method's: the step guard (theory §7) does not limit its steps.
///
/// **Jacobian.** ∂f/∂y is formed by forward differences on the system
/// itself, one column per state component (and ∂f/∂t by a central
/// difference), once per accepted step and kept through its rejections. This
/// keeps the method generic: any plant, parameterisation and law, with no
/// derivative code for each. An analytic Jacobian would save those
/// evaluations, but each plant, parameterisation and law would need one; on
/// the gyroscope (24 states) the 26 evaluations of the differences take
/// about a seventh of a step's time, the factorisation and the six
/// substitutions two thirds (docs/performance.md). The state must show its
/// components ([`OdeState::component_count`]); every state a
/// [`Simulation`](crate::Simulation) integrates does.
///
/// **Linear algebra.** I/(hγ) − J is factorised by the module's row-major LU
/// with partial pivoting, once per attempted step, on the heap (the joint size
/// is known only at run time), so the method needs the `std` feature.
///
/// Outputs requested by the [`Control`] are landed on exactly (the step is
/// shortened to reach them, and the next one resumes at the controller's
/// step). Settings and defaults as [`Dopri5`](crate::Dopri5): rtol = 1e-6,
/// atol = 1e-9, a step accepted when the RMS of the scaled error is ≤ 1.
///
/// ```
/// use adaptid_core::{End, Rodas4, Solver};
/// use nalgebra::Vector1;
/// // y' = −10⁶ (y − cos t): stiff, with a smooth solution ≈ cos t.
/// let f = &mut |t: f64, y: &Vector1<f64>| Vector1::new(-1e6 * (y[0] - t.cos()));
/// let sol = Rodas4::new(1e-6, 1e-9).solve(f, 0.0, &Vector1::new(1.0), 10.0, 0.0, &mut ())?;
/// assert_eq!(sol.end, End::Reached);
/// assert!((sol.y[0] - 10f64.cos()).abs() < 1e-5);
/// // An explicit method would need millions of steps here.
/// assert!(sol.statistics.steps < 200);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Clone, Copy, PartialEq)]
pub struct Rodas4<T> {
    settings: Settings<T>,
}

impl<T: fmt::Debug> fmt::Debug for Rodas4<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.settings.debug("Rodas4", f)
    }
}

impl<T: Scalar> Default for Rodas4<T> {
    fn default() -> Self {
        Self::new(constant(1e-6), constant(1e-9))
    }
}

impl<T: Scalar> Rodas4<T> {
    /// The method with relative tolerance `rtol` and absolute tolerance
    /// `atol` (both > 0, `rtol` at most 1; checked when it runs).
    ///
    /// ```
    /// use adaptid_core::{Rodas4, Solver};
    /// use nalgebra::Vector1;
    /// let f = &mut |_t: f64, y: &Vector1<f64>| -y;
    /// let sol = Rodas4::new(1e-8, 1e-10).solve(f, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())?;
    /// assert!((sol.y[0] - (-1.0_f64).exp()).abs() < 1e-7);
    /// assert!(Rodas4::new(0.0, 1e-10).solve(f, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ()).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn new(rtol: T, atol: T) -> Self {
        Self {
            settings: Settings::new(rtol, atol),
        }
    }

    /// The smallest step allowed (≥ 0); below it the run ends in
    /// [`StepFailure::StepSizeUnderflow`](crate::StepFailure::StepSizeUnderflow).
    ///
    /// ```
    /// use adaptid_core::{End, Rodas4, Solver, StepFailure};
    /// use nalgebra::Vector1;
    /// // ẏ = y² blows up at t = 1.
    /// let sol = Rodas4::new(1e-8, 1e-10).min_step(1e-6)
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
    /// use adaptid_core::{Rodas4, Solver};
    /// use nalgebra::Vector1;
    /// let sol = Rodas4::new(1e-6, 1e-9).max_step(0.1)
    ///     .solve(&mut |_t, _y: &Vector1<f64>| Vector1::new(1.0), 0.0, &Vector1::new(0.0), 1.0, 0.0, &mut ())?;
    /// assert!(sol.statistics.steps >= 10);
    /// assert!((sol.y[0] - 1.0).abs() < 1e-12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn max_step(mut self, max_step: T) -> Self {
        self.settings.max_step = Some(max_step);
        self
    }

    /// The first step to try (> 0), instead of the automatic choice.
    ///
    /// ```
    /// use adaptid_core::{Rodas4, Solver};
    /// use nalgebra::Vector1;
    /// // One step of h = 1 on y' = −10⁶ y (hλ = −10⁶): L-stability takes y
    /// // from 1 to ≈ 0 at once, where an explicit method's step would explode.
    /// let sol = Rodas4::new(1e-2, 1e-2).initial_step(1.0)
    ///     .solve(&mut |_t, y: &Vector1<f64>| -1e6 * y, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())?;
    /// assert_eq!((sol.statistics.steps, sol.statistics.rejected_steps), (1, 0));
    /// assert!(sol.y[0].abs() < 1e-4);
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
    /// use adaptid_core::{End, Rodas4, Solver, StepFailure};
    /// use nalgebra::Vector1;
    /// let sol = Rodas4::new(1e-10, 1e-12).max_steps(5)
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
    /// use adaptid_core::{state::Tolerance, Rodas4};
    /// assert_eq!(Rodas4::new(1e-6, 1e-9).tolerance(), Tolerance { rtol: 1e-6, atol: 1e-9 });
    /// ```
    pub fn tolerance(&self) -> Tolerance<T> {
        self.settings.tolerance()
    }
}

/// An LU factorisation with partial pivoting of a dense n×n matrix, kept
/// row-major so that the elimination and the substitutions run over
/// contiguous rows (their inner loops vectorise), with buffers reused from
/// step to step.
#[derive(Debug, Clone)]
struct DenseLu<T> {
    n: usize,
    /// L below the diagonal (unit diagonal implied), U on and above it.
    a: Vec<T>,
    /// 1/Uᵢᵢ.
    inverse_diagonal: Vec<T>,
    /// Row exchanged with row k at step k.
    pivots: Vec<usize>,
}

impl<T: Scalar> DenseLu<T> {
    fn new(n: usize) -> Self {
        Self {
            n,
            a: vec![T::zero(); n * n],
            inverse_diagonal: vec![T::zero(); n],
            pivots: vec![0; n],
        }
    }

    /// Factorises I·diagonal − J (J row-major) in place; `false` if the
    /// matrix is singular or not finite.
    fn factor(&mut self, jacobian: &[T], diagonal: T) -> bool {
        let n = self.n;
        for (a, &j) in self.a.iter_mut().zip(jacobian) {
            *a = -j;
        }
        for i in 0..n {
            self.a[i * n + i] += diagonal;
        }
        for k in 0..n {
            let mut pivot = k;
            let mut largest = self.a[k * n + k].abs();
            for i in k + 1..n {
                let v = self.a[i * n + k].abs();
                if v > largest {
                    largest = v;
                    pivot = i;
                }
            }
            if !(largest.is_finite() && largest > T::zero()) {
                return false;
            }
            self.pivots[k] = pivot;
            if pivot != k {
                for j in 0..n {
                    self.a.swap(k * n + j, pivot * n + j);
                }
            }
            let inverse = T::one() / self.a[k * n + k];
            self.inverse_diagonal[k] = inverse;
            let (upper, lower) = self.a.split_at_mut((k + 1) * n);
            let row_k = &upper[k * n + k + 1..(k + 1) * n];
            for row in lower.chunks_exact_mut(n) {
                let l = row[k] * inverse;
                row[k] = l;
                if l != T::zero() {
                    for (x, &u) in row[k + 1..].iter_mut().zip(row_k) {
                        *x -= l * u;
                    }
                }
            }
        }
        true
    }

    /// b ← (I·diagonal − J)⁻¹ b.
    fn solve(&self, b: &mut [T]) {
        let n = self.n;
        for k in 0..n {
            b.swap(k, self.pivots[k]);
        }
        for i in 1..n {
            let s = dot(&self.a[i * n..i * n + i], &b[..i]);
            b[i] -= s;
        }
        for i in (0..n).rev() {
            let s = dot(&self.a[i * n + i + 1..(i + 1) * n], &b[i + 1..]);
            b[i] = (b[i] - s) * self.inverse_diagonal[i];
        }
    }
}

/// Σ aᵢbᵢ over four running sums: a single sum is a chain of dependent
/// additions, four overlap (the substitutions spent most of a step in it).
#[inline]
fn dot<T: Scalar>(a: &[T], b: &[T]) -> T {
    let mut sums = [T::zero(); 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (a4.remainder(), b4.remainder());
    for (x, y) in a4.zip(b4) {
        for k in 0..4 {
            sums[k] += x[k] * y[k];
        }
    }
    let mut s = (sums[0] + sums[1]) + (sums[2] + sums[3]);
    for (&x, &y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `base + Σ cⱼ·vⱼ` into `out`.
#[inline]
fn combine_into<T: Scalar>(out: &mut DVector<T>, base: &DVector<T>, terms: &[(T, &DVector<T>)]) {
    out.copy_from(base);
    for &(c, v) in terms {
        out.axpy(c, v, T::one());
    }
}

/// The work space of a run: f and the Jacobian at the step's start (kept
/// through its rejections), the stages and the LU factorisation, in flat
/// vectors of the state's components.
struct Stages<T: Scalar, S> {
    dim: usize,
    /// f(t, y) at the step's start.
    f0: S,
    y_flat: DVector<T>,
    f0_flat: DVector<T>,
    tmp: DVector<T>,
    stage_flat: DVector<T>,
    dfdt: DVector<T>,
    k: [DVector<T>; STAGES],
    /// Row-major: ∂fᵢ/∂yⱼ at i·dim + j.
    jacobian: Vec<T>,
    lu: DenseLu<T>,
    stage: S,
    jacobian_fresh: bool,
}

impl<T: Scalar, S: Clone> Stages<T, S> {
    /// For a state `y0` of `dim` components; `f0` is a copy of y0 until the run starts.
    fn new(y0: &S, dim: usize) -> Self {
        let zeros = || DVector::<T>::zeros(dim);
        Self {
            dim,
            f0: y0.clone(),
            y_flat: zeros(),
            f0_flat: zeros(),
            tmp: zeros(),
            stage_flat: zeros(),
            dfdt: zeros(),
            k: core::array::from_fn(|_| zeros()),
            jacobian: vec![T::zero(); dim * dim],
            lu: DenseLu::new(dim),
            stage: y0.clone(),
            jacobian_fresh: false,
        }
    }
}

impl<T: Scalar, S: OdeState<Scalar = T>> Method<T, S> for Stages<T, S> {
    const ORDER: u32 = 4;
    // The local error is O(h⁴) for the 3rd-order estimate.
    const CONTROLLER: Controller = Controller::Predictive {
        safety: SAFETY,
        shrink_limit: SHRINK_LIMIT,
        grow_limit: GROW_LIMIT,
        exponent: 0.25,
    };
    // Outputs requested are landed on exactly (the step is shortened to reach them).
    const DENSE_OUTPUT: bool = false;
    type Dense = Landed;

    fn start(&mut self, f0: S) {
        self.f0 = f0;
    }

    /// The Jacobian at the step's start, once per accepted step.
    fn prepare<F>(&mut self, rhs: &mut F, t: T, y: &S) -> bool
    where
        F: FnMut(T, &S) -> S,
    {
        if self.jacobian_fresh {
            return true;
        }
        let c = constant::<T>;
        let (dim, eps) = (self.dim, T::default_epsilon());
        y.write_components(self.y_flat.as_mut_slice());
        self.f0.write_components(self.f0_flat.as_mut_slice());
        // ∂f/∂t by a central difference: its O(δ²) error stays below
        // the tolerances a user asks for (a forward one's O(√ε) does not).
        let delta = eps.cbrt() * t.abs().max(T::one());
        rhs(t + delta, y).write_components(self.dfdt.as_mut_slice());
        rhs(t - delta, y).write_components(self.tmp.as_mut_slice());
        self.dfdt -= &self.tmp;
        self.dfdt /= delta + delta;
        // ∂f/∂yⱼ by forward differences, δⱼ = √(ε·max(10⁻⁵, |yⱼ|)) (Hairer's choice).
        for j in 0..dim {
            self.stage_flat.copy_from(&self.y_flat);
            self.stage_flat[j] += (eps * self.y_flat[j].abs().max(c(1e-5))).sqrt();
            let delta = self.stage_flat[j] - self.y_flat[j];
            self.stage.read_components(self.stage_flat.as_slice());
            rhs(t, &self.stage).write_components(self.tmp.as_mut_slice());
            self.tmp -= &self.f0_flat;
            self.tmp /= delta;
            for (i, &v) in self.tmp.iter().enumerate() {
                self.jacobian[i * dim + j] = v;
            }
        }
        if !(self.jacobian.iter().all(|v| v.is_finite()) && self.dfdt.iter().all(|v| v.is_finite()))
        {
            return false;
        }
        self.jacobian_fresh = true;
        true
    }

    fn attempt<F>(&mut self, rhs: &mut F, step: &Step<'_, T, S>, y_new: &mut S) -> Attempt<T>
    where
        F: FnMut(T, &S) -> S,
    {
        let c = constant::<T>;
        let (t, y, h_step) = (step.t, step.y, step.h);
        if !self
            .lu
            .factor(&self.jacobian, T::one() / (h_step * c(GAMMA)))
        {
            return Attempt::Singular;
        }
        for i in 0..STAGES {
            let (done, rest) = self.k.split_at_mut(i);
            let ki = &mut rest[0];
            if i == 0 {
                ki.copy_from(&self.f0_flat);
            } else {
                self.stage_flat.copy_from(&self.y_flat);
                for (j, kj) in done.iter().enumerate() {
                    if A[i][j] != 0.0 {
                        self.stage_flat.axpy(c(A[i][j]), kj, T::one());
                    }
                }
                self.stage.read_components(self.stage_flat.as_slice());
                rhs(t + c(ALPHA[i]) * h_step, &self.stage).write_components(ki.as_mut_slice());
            }
            for (j, kj) in done.iter().enumerate() {
                ki.axpy(c(C[i][j]) / h_step, kj, T::one());
            }
            if GAMMA_SUM[i] != 0.0 {
                ki.axpy(c(GAMMA_SUM[i]) * h_step, &self.dfdt, T::one());
            }
            self.lu.solve(ki.as_mut_slice());
        }
        let terms: [(T, &DVector<T>); STAGES] =
            core::array::from_fn(|j| (c(WEIGHTS[j]), &self.k[j]));
        combine_into(&mut self.stage_flat, &self.y_flat, &terms);
        y_new.assign(y);
        y_new.read_components(self.stage_flat.as_slice());
        let mut err_state = y.clone();
        err_state.read_components(self.k[STAGES - 1].as_slice());
        let mut sum = ErrorSum::default();
        err_state.accumulate_error(y, y_new, step.tol, &mut sum);
        let err = sum.rms();
        if y_new.all_finite() && err.is_finite() {
            Attempt::Norm(err)
        } else {
            Attempt::NonFinite
        }
    }

    fn dense_output(&self, _step: &Step<'_, T, S>, _y_new: &S) -> Option<Landed> {
        None
    }

    fn advance<F>(&mut self, rhs: &mut F, t: T, y: &S, _first_same_as_last: bool)
    where
        F: FnMut(T, &S) -> S,
    {
        self.f0 = rhs(t, y);
        self.jacobian_fresh = false;
    }
}

impl<T: Scalar> Solver<T> for Rodas4<T> {
    fn is_adaptive(&self) -> bool {
        true
    }

    /// `None`: the method is L-stable, so no step is refused for stability.
    fn stability_radius(&self) -> Option<f64> {
        None
    }

    fn solve<S, F, Ctl>(
        &mut self,
        f: &mut F,
        t0: T,
        y0: &S,
        t_end: T,
        _step: T,
        control: &mut Ctl,
    ) -> Result<Solution<T, S>, Error>
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
        Ctl: Control<T, S>,
    {
        self.settings.check(t0, y0, t_end)?;
        let dim = y0
            .component_count()
            .filter(|&d| d > 0)
            .ok_or(Error::NotPositive {
                name: "number of state components a Jacobian can be formed over",
                value: 0.0,
            })?;
        let mut stages = Stages::new(y0, dim);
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
