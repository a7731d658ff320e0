//! The L-stable Rosenbrock method RODAS4 (order 4, embedded order 3) with
//! step-size control, for the stiff systems that large adaptation gains make.

use core::ops::ControlFlow;

use nalgebra::DVector;

use crate::dopri5::{ensure_measured, starting_step, validate_settings};
use crate::integrator::check_interval;
use crate::scalar::{constant, to_f64};
use crate::state::{ErrorSum, Tolerance};
use crate::{
    AcceptedStep, Control, End, Error, OdeState, Scalar, Solution, Solver, Statistics, StepFailure,
};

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
/// **Linear algebra.** I/(hγ) − J is factorised by nalgebra's LU with
/// partial pivoting, once per attempted step, on the heap (the joint size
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rodas4<T> {
    rtol: T,
    atol: T,
    min_step: T,
    max_step: Option<T>,
    initial_step: Option<T>,
    max_steps: usize,
}

impl<T: Scalar> Default for Rodas4<T> {
    fn default() -> Self {
        Self::new(constant(1e-6), constant(1e-9))
    }
}

impl<T: Scalar> Rodas4<T> {
    /// The method with relative tolerance `rtol` and absolute tolerance
    /// `atol` (both > 0; checked when it runs).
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
            rtol,
            atol,
            min_step: T::zero(),
            max_step: None,
            initial_step: None,
            max_steps: 1_000_000,
        }
    }

    /// The smallest step allowed (≥ 0); below it the run ends in
    /// [`StepFailure::StepSizeUnderflow`].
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
    pub fn min_step(self, min_step: T) -> Self {
        Self { min_step, ..self }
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
    pub fn max_step(self, max_step: T) -> Self {
        Self {
            max_step: Some(max_step),
            ..self
        }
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
    /// use adaptid_core::{End, Rodas4, Solver, StepFailure};
    /// use nalgebra::Vector1;
    /// let sol = Rodas4::new(1e-10, 1e-12).max_steps(5)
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
    /// use adaptid_core::{state::Tolerance, Rodas4};
    /// assert_eq!(Rodas4::new(1e-6, 1e-9).tolerance(), Tolerance { rtol: 1e-6, atol: 1e-9 });
    /// ```
    pub fn tolerance(&self) -> Tolerance<T> {
        Tolerance {
            rtol: self.rtol,
            atol: self.atol,
        }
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
        validate_settings(
            self.tolerance(),
            self.min_step,
            self.max_step,
            self.initial_step,
            self.max_steps,
        )?;
        check_interval(t0, y0, t_end)?;
        let tol = self.tolerance();
        ensure_measured(y0, &tol)?;
        let dim = y0
            .component_count()
            .filter(|&d| d > 0)
            .ok_or(Error::NotPositive {
                name: "number of state components a Jacobian can be formed over",
                value: 0.0,
            })?;
        let c = constant::<T>;
        let mut evaluations = 0usize;
        let mut rhs = |t: T, y: &S| {
            evaluations += 1;
            f(t, y)
        };
        let mut statistics = Statistics::default();
        let (mut t, mut y) = (t0, y0.clone());
        let mut f0 = rhs(t, &y);
        let span = t_end - t0;
        let mut h = match self.initial_step {
            Some(h) => h.min(span),
            None => starting_step(&mut rhs, t0, &y, &f0, span, &tol, self.max_step, 4),
        };
        if let Some(h_max) = self.max_step {
            h = h.min(h_max);
        }
        let mut pending = control.next_output(t0).filter(|&o| o > t0 && o <= t_end);
        let corrections_wanted = control.wants_corrections();

        let zeros = || DVector::<T>::zeros(dim);
        let (mut y_flat, mut f0_flat, mut tmp, mut stage_flat) =
            (zeros(), zeros(), zeros(), zeros());
        let mut dfdt = zeros();
        let mut k: [DVector<T>; STAGES] = core::array::from_fn(|_| zeros());
        // Row-major: ∂fᵢ/∂yⱼ at i·dim + j.
        let mut jacobian = vec![T::zero(); dim * dim];
        let mut lu = DenseLu::new(dim);
        let mut stage = y.clone();
        let eps = T::default_epsilon();
        let mut jacobian_fresh = false;
        let mut rejected_last = false;
        let mut last_accepted: Option<(T, T)> = None;

        let end = loop {
            if statistics.steps + statistics.rejected_steps >= self.max_steps {
                break End::Failed(StepFailure::TooManySteps {
                    time: to_f64(t),
                    steps: statistics.steps + statistics.rejected_steps,
                });
            }
            if !jacobian_fresh {
                y.write_components(y_flat.as_mut_slice());
                f0.write_components(f0_flat.as_mut_slice());
                // ∂f/∂t by a central difference: its O(δ²) error stays below
                // the tolerances a user asks for (a forward one's O(√ε) does not).
                let delta = eps.cbrt() * t.abs().max(T::one());
                rhs(t + delta, &y).write_components(dfdt.as_mut_slice());
                rhs(t - delta, &y).write_components(tmp.as_mut_slice());
                dfdt -= &tmp;
                dfdt /= delta + delta;
                // ∂f/∂yⱼ by forward differences, δⱼ = √(ε·max(10⁻⁵, |yⱼ|)) (Hairer's choice).
                for j in 0..dim {
                    stage_flat.copy_from(&y_flat);
                    stage_flat[j] += (eps * y_flat[j].abs().max(c(1e-5))).sqrt();
                    let delta = stage_flat[j] - y_flat[j];
                    stage.read_components(stage_flat.as_slice());
                    rhs(t, &stage).write_components(tmp.as_mut_slice());
                    tmp -= &f0_flat;
                    tmp /= delta;
                    for (i, &v) in tmp.iter().enumerate() {
                        jacobian[i * dim + j] = v;
                    }
                }
                if !(jacobian.iter().all(|v| v.is_finite()) && dfdt.iter().all(|v| v.is_finite())) {
                    break End::Failed(StepFailure::NonFinite { time: to_f64(t) });
                }
                jacobian_fresh = true;
            }
            // Land on the next output or on t_end; the last step is stretched
            // by up to 1 % to do so (Hairer).
            let target = pending.unwrap_or(t_end);
            let lands = t + h * c(1.01) >= target;
            let h_step = if lands { target - t } else { h };
            let floor = self.min_step.max(c(10.0) * eps * t.abs());
            if h_step < floor || t + h_step <= t {
                break End::Failed(StepFailure::StepSizeUnderflow {
                    time: to_f64(t),
                    step: to_f64(h_step),
                });
            }
            if !lu.factor(&jacobian, T::one() / (h_step * c(GAMMA))) {
                statistics.rejected_steps += 1;
                rejected_last = true;
                h = h_step * c(0.5);
                continue;
            }
            for i in 0..STAGES {
                let (done, rest) = k.split_at_mut(i);
                let ki = &mut rest[0];
                if i == 0 {
                    ki.copy_from(&f0_flat);
                } else {
                    stage_flat.copy_from(&y_flat);
                    for (j, kj) in done.iter().enumerate() {
                        if A[i][j] != 0.0 {
                            stage_flat.axpy(c(A[i][j]), kj, T::one());
                        }
                    }
                    stage.read_components(stage_flat.as_slice());
                    rhs(t + c(ALPHA[i]) * h_step, &stage).write_components(ki.as_mut_slice());
                }
                for (j, kj) in done.iter().enumerate() {
                    ki.axpy(c(C[i][j]) / h_step, kj, T::one());
                }
                if GAMMA_SUM[i] != 0.0 {
                    ki.axpy(c(GAMMA_SUM[i]) * h_step, &dfdt, T::one());
                }
                lu.solve(ki.as_mut_slice());
            }
            let terms: [(T, &DVector<T>); STAGES] =
                core::array::from_fn(|j| (c(WEIGHTS[j]), &k[j]));
            combine_into(&mut stage_flat, &y_flat, &terms);
            let mut y_new = y.clone();
            y_new.read_components(stage_flat.as_slice());
            let mut err_state = y.clone();
            err_state.read_components(k[STAGES - 1].as_slice());
            let mut sum = ErrorSum::default();
            err_state.accumulate_error(&y, &y_new, &tol, &mut sum);
            let err = sum.rms();

            if !(y_new.all_finite() && err.is_finite()) {
                statistics.rejected_steps += 1;
                rejected_last = true;
                let h_next = h_step * c(SHRINK_LIMIT);
                if h_next < floor || t + h_next <= t {
                    break End::Failed(StepFailure::NonFinite { time: to_f64(t) });
                }
                h = h_next;
                continue;
            }

            // h_new = h·safety·err^(−1/4), within [SHRINK_LIMIT, GROW_LIMIT]·h.
            let mut fac = (c(SAFETY) / err.powf(c(0.25)))
                .min(c(GROW_LIMIT))
                .max(c(SHRINK_LIMIT));
            if err <= T::one() {
                statistics.steps += 1;
                let t_new = if lands { target } else { t + h_step };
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
                while let Some(o) = pending.filter(|&o| o <= t_new) {
                    control.output(o, y_accepted);
                    pending = control.next_output(o).filter(|&n| n > o && n <= t_end);
                }
                let flow = control.accepted(&AcceptedStep {
                    index: statistics.steps,
                    t0: t,
                    y0: &y,
                    t1: t_new,
                    y1: y_accepted,
                });
                if corrected.is_some() {
                    statistics.corrections += 1;
                }
                t = t_new;
                y.assign(y_accepted);
                if flow == ControlFlow::Break(()) || control.halted() {
                    break End::Stopped;
                }
                if t >= t_end {
                    break End::Reached;
                }
                f0 = rhs(t, &y);
                jacobian_fresh = false;
                // Gustafsson's predictive controller (as in Hairer's RODAS):
                // the smaller of the two proposals, which cuts the rejections
                // of a step size that the error rises against.
                if let Some((h_last, err_last)) = last_accepted {
                    let predicted =
                        (h_step / h_last) * c(SAFETY) * (err_last / (err * err)).powf(c(0.25));
                    fac = fac.min(predicted.min(c(GROW_LIMIT)).max(c(SHRINK_LIMIT)));
                }
                last_accepted = Some((h_step, err.max(c(1e-2))));
                let mut h_new = h_step * fac;
                // A step shortened to land on an output says little about the
                // step the solution allows: resume at the controller's own.
                if lands && h_step < h {
                    h_new = h_new.max(h);
                }
                if rejected_last {
                    h_new = h_new.min(h_step);
                }
                rejected_last = false;
                if let Some(h_max) = self.max_step {
                    h_new = h_new.min(h_max);
                }
                h = h_new;
            } else {
                statistics.rejected_steps += 1;
                rejected_last = true;
                h = h_step * fac;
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
