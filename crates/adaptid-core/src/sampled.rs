//! The sampled-measurement simulation: the plant integrated on its own, its
//! state sampled at every step with measurement noise added, and the
//! identifier advanced between consecutive samples, as it would run on
//! hardware.
//!
//! [`Simulation`](crate::Simulation) integrates plant and identifier jointly:
//! the identifier sees the exact x(t) at every stage of every step.
//! [`SampledSimulation`] is the loop for measured data instead, shared by the
//! paper's noisy study, the Monte Carlo runs and `adaptid simulate` with noise
//! (the convergence bench keeps a loop of its own, with its own noise stream,
//! so that its figures stay comparable with the earlier rounds):
//!
//! 1. the plant is integrated by a fixed-step [`Integrator`] at `dt` (the
//!    last step shortened to land on T, as `Simulation` lays its grid), from
//!    x(0);
//! 2. at every step k = 0, 1, …, K (k = 0 is t = 0) the state is sampled:
//!    x̃ₖ = x(tₖ) + nₖ, nₖ from a [`MeasurementNoise`] model called once per
//!    sample in order (for [`WhiteNoise`](crate::noise::WhiteNoise) the
//!    [noise stream](crate::noise#the-noise-stream) of its seed);
//! 3. the identifier goes from tₖ to tₖ₊₁ by
//!    [`SeriesParallel::update_interpolated`] on (x̃ₖ, u(tₖ)) → (x̃ₖ₊₁, u(tₖ₊₁)):
//!    x and u interpolated linearly in between (a first-order hold, as
//!    `adaptid identify` does with its default `update = "interpolated"`),
//!    with the same integrator.
//!
//! Records (a [`Record`] to an [`Observer`]) are taken at t = 0, every
//! `round(record_interval / dt)` samples and at the last sample; they carry
//! the true x (so ε and V say how far x̂ is from the plant, not from the
//! measurement). A callback can also see every [`Sample`] with its measured x̃.
//!
//! A fault ends the run with the records before it kept, following the
//! simulator's conventions ([`Termination`]): a non-finite plant state is
//! [`Termination::Diverged`]; an update the identifier refuses keeps its
//! state before that sample, and is [`Termination::StepUnstable`] (a sample
//! that would need more than the identifier's maximum of sub-steps),
//! [`Termination::BoundExceeded`] (θ̂ left the divergence bound),
//! [`Termination::LostDefiniteness`] or [`Termination::Diverged`]; the core's
//! error itself is in [`SampledOutcome::fault`].
//!
//! ```
//! use adaptid_core::noise::WhiteNoise;
//! use adaptid_core::sampled::SampledSimulation;
//! use adaptid_core::*;
//! use nalgebra::{Matrix2, Matrix2x1, Vector2};
//! let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
//! let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?,
//!                                  Lyapunov::new(AdaptationGain::scalar(20.0)?)).build()?;
//! let u = PerChannel([SumOfSinusoids([Sinusoid::new(2.0, 1.0), Sinusoid::new(2.0, 3.0)])]);
//! let sim = SampledSimulation::new(LinearPlant::new(a, b)?, u, id).dt(1e-2).t_end(200.0).record_every(1.0);
//! // Exact samples: Â → A as with the joint simulation.
//! let exact = sim.clone().run()?;
//! assert_eq!((exact.termination, exact.trajectory.len()), (Termination::Completed, 201));
//! assert!((exact.identifier.matrices().0 - a).amax() < 1e-3);
//! // Noisy samples, σ = 1e-3 on both states: close, not exact, and reproducible.
//! let noisy = |seed| sim.clone().noise(WhiteNoise::new(Vector2::new(1e-3, 1e-3), seed).unwrap()).run();
//! let (n1, n2) = (noisy(7)?, noisy(7)?);
//! assert_eq!(n1.identifier.estimate(), n2.identifier.estimate());
//! assert!((n1.identifier.matrices().0 - a).amax() < 0.05);
//! # Ok::<(), adaptid_core::Error>(())
//! ```

use nalgebra::{Const, DefaultAllocator, Dim, OVector, U1};

use crate::dims::Shapes;

use crate::check::{ensure_finite, ensure_positive};
use crate::identifier::SeriesParallel;
use crate::noise::{MeasurementNoise, NoNoise};
use crate::scalar::{constant, to_f64};
use crate::sim::{Bounded, Event, LazyRecord};
use crate::sim::{Record, Trajectory};
use crate::{
    AdaptiveLaw, Error, Excitation, Integrator, Observer, OdeState, Parameterisation, Plant, Rk4,
    Scalar, Statistics, Termination,
};

/// One sample of a [`SampledSimulation`], after the identifier has been
/// advanced to it: what a per-sample callback sees.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// k: 0 for t = 0, then 1, 2, … one per step.
    pub index: usize,
    /// tₖ.
    pub t: T,
    /// The plant state x(tₖ).
    pub x: OVector<T, N>,
    /// The measured state x̃ₖ = x(tₖ) + nₖ the identifier was given.
    pub measured: OVector<T, N>,
    /// u(tₖ).
    pub u: OVector<T, M>,
    /// The identifier's x̂ at tₖ.
    pub x_hat: OVector<T, N>,
    /// The estimate θ̂ at tₖ.
    pub theta_hat: OVector<T, P>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Copy
    for Sample<T, Const<N>, Const<M>, Const<P>>
{
}

/// The result of a [`SampledSimulation`] run.
#[derive(Debug, Clone)]
pub struct SampledOutcome<T, Par, Law, N: Dim, M: Dim, P: Dim>
where
    T: Scalar,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The recorded trajectories (empty when an observer took the records).
    pub trajectory: Trajectory<T, N, M, P>,
    /// `steps`: the samples the identifier was advanced to (plant steps
    /// accepted); `rhs_evaluations`: evaluations of the plant's right-hand side.
    /// `corrections` stays 0: the law's after-step hook runs inside
    /// [`SeriesParallel::update_interpolated`], which does not count it.
    pub statistics: Statistics,
    /// Why the run stopped.
    pub termination: Termination,
    /// The core's error behind a fault (the plant's divergence is an
    /// [`Error::Diverged`] named "plant state"); `None` when it completed.
    pub fault: Option<Error>,
    /// The time of the last sample the identifier was advanced to.
    pub final_time: T,
    /// The plant state at `final_time`.
    pub final_plant_state: OVector<T, N>,
    /// The measured state at `final_time`.
    pub final_measurement: OVector<T, N>,
    /// The identifier, holding its state at `final_time`.
    pub identifier: SeriesParallel<T, Par, Law, N, M, P>,
}

/// The step grid of a sampled run: steps of exactly dt (tₖ = k·dt), the last
/// one shortened to land on T, as [`Simulation`](crate::Simulation) lays it.
///
/// ```
/// use adaptid_core::sampled::Grid;
/// let g = Grid::new(1e-4, 60.0);
/// assert_eq!(g.steps(), 600_000); // no sliver step from rounding
/// assert_eq!(g.time(g.steps()), 60.0);
/// assert_eq!(Grid::new(0.3, 1.0).steps(), 4); // 0.3, 0.6, 0.9, then 1.0
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid<T> {
    dt: T,
    t_end: T,
    steps: usize,
}

impl<T: Scalar> Grid<T> {
    /// The grid of step `dt` over [0, `t_end`] (both taken as valid: > 0,
    /// with t_end / dt finite; the runs that use it refuse more than
    /// [`MAX_GRID_STEPS`](crate::integrator::MAX_GRID_STEPS) steps first).
    pub fn new(dt: T, t_end: T) -> Self {
        let steps = crate::integrator::grid_steps(to_f64(t_end / dt));
        Self { dt, t_end, steps }
    }

    /// The number of steps K.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// tₖ: k·dt, and T for k = K.
    pub fn time(&self, k: usize) -> T {
        if k >= self.steps {
            self.t_end
        } else {
            self.dt * constant::<T>(k as f64)
        }
    }
}

/// Plant, measurement noise and identifier run on sampled data over [0, T]
/// (module docs).
///
/// Defaults: [`Rk4`] at `dt = 1e-3`, `t_end = 1`, [`NoNoise`] (static sizes; at
/// `Dyn` give a noise model), a record every
/// sample, x(0) = 0.
#[derive(Debug, Clone)]
pub struct SampledSimulation<T, Pl, Ex, Par, Law, I, Nz, N: Dim, M: Dim, P: Dim>
where
    T: Scalar,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    plant: Pl,
    excitation: Ex,
    identifier: SeriesParallel<T, Par, Law, N, M, P>,
    integrator: I,
    noise: Nz,
    dt: T,
    t_end: T,
    record_interval: Option<T>,
    x0: OVector<T, N>,
    theta: Option<OVector<T, P>>,
}

impl<T, Pl, Ex, Par, Law, N: Dim, M: Dim, P: Dim>
    SampledSimulation<T, Pl, Ex, Par, Law, Rk4, NoNoise, N, M, P>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// A sampled run of `plant` driven by `excitation`, identified by `identifier`.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use adaptid_core::sampled::SampledSimulation;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// let u = PerChannel([Sinusoid::new(1.0, 1.0)]);
    /// let out = SampledSimulation::new(LinearPlant::new(a, b)?, u, id).run()?; // RK4, dt = 1e-3, T = 1
    /// assert_eq!((out.final_time, out.statistics.steps, out.trajectory.len()), (1.0, 1000, 1001));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn new(
        plant: Pl,
        excitation: Ex,
        identifier: SeriesParallel<T, Par, Law, N, M, P>,
    ) -> Self {
        let x0 = OVector::zeros_generic(identifier.state().x_hat.shape_generic().0, U1);
        Self {
            plant,
            excitation,
            identifier,
            integrator: Rk4,
            noise: NoNoise,
            dt: constant(1e-3),
            t_end: T::one(),
            record_interval: None,
            x0,
            theta: None,
        }
    }
}

// The builder needs no noise model yet: the default `NoNoise` has none at
// `Dyn`, where `noise` must be called before a run.
impl<T, Pl, Ex, Par, Law, I, Nz, N: Dim, M: Dim, P: Dim>
    SampledSimulation<T, Pl, Ex, Par, Law, I, Nz, N, M, P>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    I: Integrator<T>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The fixed-step method for the plant and for the identifier's updates.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use adaptid_core::sampled::SampledSimulation;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// let sim = SampledSimulation::new(LinearPlant::new(a, b)?, PerChannel([Sinusoid::new(1.0, 1.0)]), id);
    /// let out = sim.integrator(Heun).dt(1e-2).run()?;
    /// assert_eq!(out.statistics.rhs_evaluations, 2 * 100); // the plant's two stages per step
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn integrator<J: Integrator<T>>(
        self,
        integrator: J,
    ) -> SampledSimulation<T, Pl, Ex, Par, Law, J, Nz, N, M, P> {
        SampledSimulation {
            plant: self.plant,
            excitation: self.excitation,
            identifier: self.identifier,
            integrator,
            noise: self.noise,
            dt: self.dt,
            t_end: self.t_end,
            record_interval: self.record_interval,
            x0: self.x0,
            theta: self.theta,
        }
    }

    /// The measurement-noise model (module docs; [`NoNoise`] by default, which
    /// is static-size only: at run-time sizes a run needs this call).
    pub fn noise<Nz2: MeasurementNoise<T, N>>(
        self,
        noise: Nz2,
    ) -> SampledSimulation<T, Pl, Ex, Par, Law, I, Nz2, N, M, P> {
        SampledSimulation {
            plant: self.plant,
            excitation: self.excitation,
            identifier: self.identifier,
            integrator: self.integrator,
            noise,
            dt: self.dt,
            t_end: self.t_end,
            record_interval: self.record_interval,
            x0: self.x0,
            theta: self.theta,
        }
    }

    /// The step, which is also the sample interval.
    pub fn dt(mut self, dt: T) -> Self {
        self.dt = dt;
        self
    }

    /// The horizon T.
    pub fn t_end(mut self, t_end: T) -> Self {
        self.t_end = t_end;
        self
    }

    /// A record every `round(interval / dt)` samples (at least every sample),
    /// and at the last; every sample by default.
    pub fn record_every(mut self, interval: T) -> Self {
        self.record_interval = Some(interval);
        self
    }

    /// The plant's initial state x(0) (zero by default).
    pub fn initial_plant_state(mut self, x0: OVector<T, N>) -> Self {
        self.x0 = x0;
        self
    }

    /// The true θ, so that the records carry V(ε, θ̃).
    pub fn true_parameters(mut self, theta: OVector<T, P>) -> Self {
        self.theta = Some(theta);
        self
    }
}

impl<T, Pl, Ex, Par, Law, I, Nz, N: Dim, M: Dim, P: Dim>
    SampledSimulation<T, Pl, Ex, Par, Law, I, Nz, N, M, P>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    I: Integrator<T>,
    Nz: MeasurementNoise<T, N>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Runs, keeping the records in [`SampledOutcome::trajectory`].
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a non-positive or non-finite `dt`, `t_end`
    /// or record interval; [`Error::NonFinite`] for a non-finite x(0). A fault
    /// during the run is not an error: see [`SampledOutcome::termination`].
    pub fn run(self) -> Result<SampledOutcome<T, Par, Law, N, M, P>, Error> {
        let mut trajectory = Trajectory::default();
        let mut outcome = self.run_with_samples(&mut trajectory, &mut |_| {})?;
        outcome.trajectory = trajectory;
        Ok(outcome)
    }

    /// Runs, passing the records to `observer` (its [`Event::Record`]s; an
    /// observer that [wants steps](Observer::wants_steps) also gets an
    /// [`Event::Step`] per sample; [`Observer::next_time`] is not used: there
    /// are samples only at the steps).
    ///
    /// # Errors
    /// As [`run`](Self::run).
    pub fn run_observed<O: Observer<T, N, M, P>>(
        self,
        observer: &mut O,
    ) -> Result<SampledOutcome<T, Par, Law, N, M, P>, Error> {
        self.run_with_samples(observer, &mut |_| {})
    }

    /// Runs, passing the records to `observer` and every [`Sample`] (k = 0
    /// included, after the identifier reached it) to `on_sample`.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use adaptid_core::sampled::{Sample, SampledSimulation};
    /// # use nalgebra::{Matrix2, Matrix2x1, Vector2};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// let bias = |_k: usize, _t: f64| Vector2::new(0.5, 0.0);
    /// let sim = SampledSimulation::new(LinearPlant::new(a, b)?, PerChannel([Sinusoid::new(1.0, 1.0)]), id)
    ///     .noise(bias).dt(0.1).t_end(1.0).record_every(0.5);
    /// let (mut records, mut samples) = (Trajectory::default(), Vec::new());
    /// sim.run_with_samples(&mut records, &mut |s: &Sample<f64, nalgebra::U2, nalgebra::U1, nalgebra::U4>| samples.push(*s))?;
    /// assert_eq!((records.len(), samples.len()), (3, 11));
    /// assert_eq!(samples[4].measured - samples[4].x, Vector2::new(0.5, 0.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`run`](Self::run).
    // The callback's type names the sample's four parameters; an alias would
    // hide them from the docs.
    #[allow(clippy::type_complexity)]
    pub fn run_with_samples<O: Observer<T, N, M, P>>(
        self,
        observer: &mut O,
        on_sample: &mut dyn FnMut(&Sample<T, N, M, P>),
    ) -> Result<SampledOutcome<T, Par, Law, N, M, P>, Error> {
        let Self {
            plant,
            excitation,
            mut identifier,
            mut integrator,
            mut noise,
            dt,
            t_end,
            record_interval,
            x0,
            theta,
        } = self;
        ensure_positive("dt", dt)?;
        ensure_positive("t_end", t_end)?;
        if let Some(interval) = record_interval {
            ensure_positive("record interval", interval)?;
        }
        crate::sim::run::ensure_run_sizes(&plant, &excitation, &identifier, &x0, theta.as_ref())?;
        ensure_finite("x(0)", &x0)?;
        crate::integrator::ensure_grid("steps t_end / dt", to_f64(t_end / dt))?;
        // Every u(t) checked, as the joint run does (`CheckedInput`).
        let excitation = crate::sim::CheckedInput::new(
            &excitation,
            identifier.parameterisation().shape().1.value(),
        );
        let rate = crate::sim::CheckedRate::new(x0.len());
        let grid = Grid::new(dt, t_end);
        let every = record_interval.map_or(1, |r| (to_f64(r / dt).round() as usize).max(1));
        let wants_steps = observer.wants_steps();
        let mut statistics = Statistics::default();
        let emit = |observer: &mut O,
                    event: Event,
                    identifier: &SeriesParallel<T, Par, Law, N, M, P>,
                    t: T,
                    x: &OVector<T, N>,
                    u: &OVector<T, M>| {
            let state = identifier.state();
            let make = || Record {
                t,
                x: x.clone(),
                x_hat: state.x_hat.clone(),
                u: u.clone(),
                theta_hat: state.theta_hat.clone(),
                lyapunov: theta
                    .as_ref()
                    .and_then(|theta| identifier.lyapunov_at(x, state, theta)),
            };
            observer.notify(event, &mut LazyRecord::new(t, &make));
        };
        let sample = |index: usize,
                      identifier: &SeriesParallel<T, Par, Law, N, M, P>,
                      t: T,
                      x: &OVector<T, N>,
                      measured: &OVector<T, N>,
                      u: &OVector<T, M>| Sample {
            index,
            t,
            x: x.clone(),
            measured: measured.clone(),
            u: u.clone(),
            x_hat: identifier.state().x_hat.clone(),
            theta_hat: identifier.state().theta_hat.clone(),
        };

        let (mut t, mut x) = (T::zero(), x0);
        let mut u = excitation.input(t);
        // A noise model of another length than x is refused at its first
        // sample (at static sizes it cannot be).
        let first = noise.sample(0, t);
        crate::check::ensure_len("noise", &first, x.len())?;
        let mut measured = &x + first;
        let mut termination = Termination::Completed;
        let mut fault = None;
        let mut reached = 0;
        emit(observer, Event::Record, &identifier, t, &x, &u);
        if wants_steps {
            emit(observer, Event::Step { index: 0 }, &identifier, t, &x, &u);
        }
        on_sample(&sample(0, &identifier, t, &x, &measured, &u));
        let mut last_record = 0;
        for k in 0..grid.steps() {
            let t_next = grid.time(k + 1);
            let x_next = integrator.step(
                &mut |s, y: &OVector<T, N>| {
                    statistics.rhs_evaluations += 1;
                    rate.check(s, plant.derivative(s, y, &excitation.input(s)))
                },
                t,
                &x,
                t_next - t,
            );
            if !x_next.all_finite() {
                termination = Termination::Diverged { time: to_f64(t) };
                fault = Some(Error::Diverged {
                    name: "plant state",
                    time: to_f64(t),
                });
                break;
            }
            let u_next = excitation.input(t_next);
            let noise_next = noise.sample(k + 1, t_next);
            if let Err(e) = crate::check::ensure_len("noise", &noise_next, x_next.len()) {
                termination = termination_of(&e, t);
                fault = Some(e);
                break;
            }
            let measured_next = &x_next + noise_next;
            if let Err(e) = identifier.update_interpolated(
                &mut integrator,
                (&measured, &u),
                (&measured_next, &u_next),
                t_next - t,
            ) {
                termination = termination_of(&e, t);
                fault = Some(e);
                break;
            }
            (t, x, u, measured) = (t_next, x_next, u_next, measured_next);
            reached = k + 1;
            statistics.steps += 1;
            if wants_steps {
                emit(
                    observer,
                    Event::Step { index: reached },
                    &identifier,
                    t,
                    &x,
                    &u,
                );
            }
            on_sample(&sample(reached, &identifier, t, &x, &measured, &u));
            if reached % every == 0 || reached == grid.steps() {
                emit(observer, Event::Record, &identifier, t, &x, &u);
                last_record = reached;
            }
        }
        // A run that stopped early records the last state it reached.
        if last_record != reached {
            emit(observer, Event::Record, &identifier, t, &x, &u);
        }
        let blamed = rate.blame(excitation.blame(termination));
        if blamed != termination {
            termination = blamed;
            fault = blamed.signal_error();
        }
        Ok(SampledOutcome {
            trajectory: Trajectory::default(),
            statistics,
            termination,
            fault,
            final_time: t,
            final_plant_state: x,
            final_measurement: measured,
            identifier,
        })
    }
}

/// The [`Termination`] of an update the identifier refused at the sample of
/// time `t`.
fn termination_of<T: Scalar>(error: &Error, t: T) -> Termination {
    match *error {
        Error::StepUnstable {
            step, limit, time, ..
        } => Termination::StepUnstable { time, step, limit },
        Error::EstimateDiverged { time, value, .. } => Termination::BoundExceeded {
            time,
            quantity: Bounded::Estimate,
            value,
        },
        Error::LostDefiniteness {
            name,
            time,
            min_eigenvalue,
        } => Termination::LostDefiniteness {
            time,
            name,
            min_eigenvalue,
        },
        Error::Diverged { time, .. } => Termination::Diverged { time },
        // A non-finite measurement (from the noise model): the data ended.
        _ => Termination::Diverged { time: to_f64(t) },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AdaptationGain, FullMatrix, LinearPlant, Lyapunov, PerChannel, Sinusoid};
    use nalgebra::{Matrix2, Matrix2x1, Vector2};

    type Oscillator =
        crate::SeriesParallel<f64, FullMatrix<f64, 2, 1, 4>, Lyapunov<f64, 4>, 2, 1, 4>;

    fn setup(
        gain: f64,
    ) -> (
        LinearPlant<f64, 2, 1>,
        PerChannel<Sinusoid<f64>, 1>,
        Oscillator,
    ) {
        let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
        let id = SeriesParallel::builder(
            -2.0 * Matrix2::identity(),
            FullMatrix::new(b).unwrap(),
            Lyapunov::new(AdaptationGain::scalar(gain).unwrap()),
        )
        .build()
        .unwrap();
        (
            LinearPlant::new(a, b).unwrap(),
            PerChannel([Sinusoid::new(2.0, 1.0)]),
            id,
        )
    }

    /// The loop is the identifier's `update_interpolated` on the plant's own
    /// RK4 samples: written out by hand, it gives the same bits.
    #[test]
    fn matches_the_hand_written_loop() {
        let (plant, u, id) = setup(10.0);
        let out = SampledSimulation::new(plant.clone(), u, id.clone())
            .dt(0.01)
            .t_end(2.0)
            .run()
            .unwrap();
        let mut id = id;
        let mut x = Vector2::zeros();
        let grid = Grid::new(0.01, 2.0);
        for k in 0..grid.steps() {
            let (t0, t1) = (grid.time(k), grid.time(k + 1));
            let x1 = Rk4.step(
                &mut |s, y: &Vector2<f64>| plant.derivative(s, y, &u.input(s)),
                t0,
                &x,
                t1 - t0,
            );
            id.update_interpolated(&mut Rk4, (&x, &u.input(t0)), (&x1, &u.input(t1)), t1 - t0)
                .unwrap();
            x = x1;
        }
        assert_eq!(out.identifier.estimate(), id.estimate());
        assert_eq!(out.final_plant_state, x);
        assert_eq!(out.trajectory.len(), 201);
        assert_eq!(out.statistics.steps, 200);
    }

    /// A plant that blows up ends the run as Diverged, with the records
    /// before it and the last finite state recorded.
    #[test]
    fn a_diverging_plant_is_a_termination() {
        let (_, u, id) = setup(1.0);
        // A plant whose rate is NaN from t = 1.55 on: the step from 1.5 fails.
        let plant = |t: f64, x: &Vector2<f64>, _u: &nalgebra::Vector1<f64>| {
            let fail = if t > 1.52 { f64::NAN } else { 0.0 };
            Vector2::new(x[1] + fail, -x[0])
        };
        let out = SampledSimulation::new(plant, u, id)
            .dt(0.1)
            .t_end(10.0)
            .record_every(1.0)
            .run()
            .unwrap();
        let Termination::Diverged { time } = out.termination else {
            panic!("{:?}", out.termination)
        };
        assert!((time - 1.5).abs() < 1e-12, "{time}");
        assert_eq!(out.final_time, time);
        assert_eq!(out.trajectory.last().unwrap().t, time);
        assert!(matches!(
            out.fault,
            Some(Error::Diverged {
                name: "plant state",
                ..
            })
        ));
    }

    /// An update the identifier refuses (θ̂ beyond its divergence bound)
    /// keeps the state before it and reports the bound.
    #[test]
    fn a_refused_update_is_a_termination() {
        let (plant, u, _) = setup(1.0);
        let b = Matrix2x1::new(0.0, 1.0);
        let id = SeriesParallel::builder(
            -2.0 * Matrix2::identity(),
            FullMatrix::<f64, 2, 1, 4>::new(b).unwrap(),
            Lyapunov::new(AdaptationGain::scalar(100.0).unwrap()),
        )
        .estimate_bound(0.5)
        .build()
        .unwrap();
        let out = SampledSimulation::new(plant, u, id)
            .dt(0.01)
            .t_end(20.0)
            .record_every(1.0)
            .run()
            .unwrap();
        assert!(
            matches!(
                out.termination,
                Termination::BoundExceeded {
                    quantity: Bounded::Estimate,
                    ..
                }
            ),
            "{:?}",
            out.termination
        );
        assert!(matches!(out.fault, Some(Error::EstimateDiverged { .. })));
        assert!(out.identifier.estimate().amax() <= 0.5);
        assert_eq!(out.trajectory.last().unwrap().t, out.final_time);
    }

    #[test]
    fn bad_settings_are_errors() {
        let (plant, u, id) = setup(1.0);
        let sim = SampledSimulation::new(plant, u, id);
        assert!(matches!(
            sim.clone().dt(0.0).run(),
            Err(Error::NotPositive { name: "dt", .. })
        ));
        assert!(matches!(
            sim.clone().record_every(f64::NAN).run(),
            Err(Error::NotPositive { .. })
        ));
        assert!(matches!(
            sim.initial_plant_state(Vector2::new(f64::NAN, 0.0)).run(),
            Err(Error::NonFinite { .. })
        ));
    }
}
