//! The simulator itself: its settings and the run over [0, T].

use nalgebra::{DefaultAllocator, Dim, OVector, U1};

use crate::dims::Shapes;

use crate::check::{ensure_finite, ensure_len, ensure_positive};
use crate::identifier::IdentifierState;
use crate::identifier::SeriesParallel;
use crate::scalar::{constant, to_f64};
use crate::{
    AdaptiveLaw, End, Error, Excitation, FixedStep, Integrator, Parameterisation, Plant, Rk4,
    Scalar, Solver,
};

use super::*;
use control::SimControl;

/// Stop conditions beyond the final time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Stops<T> {
    /// (rate, window) of [`Simulation::stop_when_converged`].
    pub(super) convergence: Option<(T, T)>,
    pub(super) estimate_bound: Option<T>,
    pub(super) error_bound: Option<T>,
}

/// Runs a plant, an identifier and an excitation together over [0, T] with
/// one [`Solver`], recording at a chosen interval.
///
/// Defaults: [`Rk4`] at a fixed `dt = 1e-3`, `t_end = 1`, a record every step,
/// x(0) = 0, no stop condition but the final time. [`integrator`](Self::integrator)
/// picks another fixed-step method, [`solver`](Self::solver) an adaptive one
/// such as [`Dopri5`](crate::Dopri5), whose dense output puts the records on the
/// requested times without shortening its steps.
///
/// ```
/// use adaptid_core::*;
/// use nalgebra::{Matrix2, Matrix2x1, Vector2};
/// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// let plant = LinearPlant::new(a, b)?;
/// let par = FullMatrix::<f64, 2, 1, 4>::new(b)?;
/// let law = Lyapunov::new(AdaptationGain::scalar(10.0)?);
/// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par, law).build()?;
/// let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
/// let sim = Simulation::new(plant, u, id)
///     .dt(1e-2).t_end(5.0).record_every(0.5)
///     .true_parameters(FullMatrix::<f64, 2, 1, 4>::encode(&a));
/// let out = sim.clone().run()?;
/// assert_eq!(out.trajectory.len(), 11); // t = 0, 0.5, …, 5
/// assert_eq!(out.statistics.rhs_evaluations, 4 * out.statistics.steps);
/// let v: Vec<f64> = out.trajectory.records.iter().map(|r| r.lyapunov.unwrap()).collect();
/// assert!(v.last().unwrap() < &v[0]); // V decreases
/// // The same run with error control: records on the same times, fewer steps.
/// let adaptive = sim.solver(Dopri5::new(1e-9, 1e-12)).run()?;
/// assert_eq!(adaptive.trajectory.len(), 11);
/// assert!(adaptive.statistics.steps < out.statistics.steps);
/// let (r, s) = (&out.trajectory.records[7], &adaptive.trajectory.records[7]);
/// assert_eq!(r.t, s.t);
/// assert!((r.theta_hat - s.theta_hat).amax() < 1e-6);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Simulation<T, Pl, Ex, Par, Law, I, N: Dim, M: Dim, P: Dim>
where
    T: Scalar,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    plant: Pl,
    excitation: Ex,
    identifier: SeriesParallel<T, Par, Law, N, M, P>,
    integrator: I,
    dt: T,
    t_end: T,
    record_interval: Option<T>,
    x0: OVector<T, N>,
    theta: Option<OVector<T, P>>,
    stops: Stops<T>,
}

impl<T, Pl, Ex, Par, Law, N: Dim, M: Dim, P: Dim>
    Simulation<T, Pl, Ex, Par, Law, FixedStep<Rk4>, N, M, P>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// A simulation of `plant` driven by `excitation`, observed by `identifier`.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let out = Simulation::new(plant, u, id).run()?; // RK4, dt = 1e-3, T = 1
    /// assert_eq!((out.final_time, out.statistics.steps), (1.0, 1000));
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
            integrator: FixedStep(Rk4),
            dt: constant(1e-3),
            t_end: T::one(),
            record_interval: None,
            x0,
            theta: None,
            stops: Stops {
                convergence: None,
                estimate_bound: None,
                error_bound: None,
            },
        }
    }
}

impl<T, Pl, Ex, Par, Law, I, N: Dim, M: Dim, P: Dim> Simulation<T, Pl, Ex, Par, Law, I, N, M, P>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    I: Solver<T>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// A fixed-step integrator to use, at step [`dt`](Self::dt).
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let out = Simulation::new(plant, u, id).integrator(Heun).dt(1e-2).t_end(1.0).run()?;
    /// assert_eq!(out.statistics.rhs_evaluations, 2 * 100); // two stages per step
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn integrator<J: Integrator<T>>(
        self,
        integrator: J,
    ) -> Simulation<T, Pl, Ex, Par, Law, FixedStep<J>, N, M, P> {
        self.solver(FixedStep(integrator))
    }

    /// Any [`Solver`]: a [`FixedStep`] method or an adaptive one such as
    /// [`Dopri5`](crate::Dopri5) (which ignores [`dt`](Self::dt)).
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let out = Simulation::new(plant, u, id).solver(Dopri5::new(1e-8, 1e-10)).t_end(5.0).record_every(1.0).run()?;
    /// assert_eq!(out.termination, Termination::Completed);
    /// assert_eq!(out.trajectory.len(), 6); // dense output on t = 0, 1, …, 5
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn solver<J: Solver<T>>(self, solver: J) -> Simulation<T, Pl, Ex, Par, Law, J, N, M, P> {
        Simulation {
            plant: self.plant,
            excitation: self.excitation,
            identifier: self.identifier,
            integrator: solver,
            dt: self.dt,
            t_end: self.t_end,
            record_interval: self.record_interval,
            x0: self.x0,
            theta: self.theta,
            stops: self.stops,
        }
    }

    /// The fixed step (> 0) of a fixed-step method.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// assert!(matches!(Simulation::new(plant, u, id).dt(0.0).run(), Err(Error::NotPositive { name: "dt", .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn dt(mut self, dt: T) -> Self {
        self.dt = dt;
        self
    }

    /// The final time T (> 0); the run covers [0, T].
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let out = Simulation::new(plant, u, id).dt(0.1).t_end(2.0).run()?;
    /// assert_eq!((out.final_time, out.trajectory.len()), (2.0, 21));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn t_end(mut self, t_end: T) -> Self {
        self.t_end = t_end;
        self
    }

    /// Record every `interval` time units, plus the final instant. With a
    /// fixed-step method the interval is rounded to a whole number of steps (at
    /// least one); an adaptive method records at exact multiples of it through
    /// its dense output. By default every step is recorded.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// // 0.25 is rounded to a whole number of steps of 0.1: every 3rd step.
    /// let out = Simulation::new(plant, u, id).dt(0.1).t_end(1.2).record_every(0.25).run()?;
    /// assert_eq!(out.trajectory.len(), 5); // t = 0, 0.3, 0.6, 0.9, 1.2
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn record_every(mut self, interval: T) -> Self {
        self.record_interval = Some(interval);
        self
    }

    /// The plant's initial state x(0); zero by default.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let x0 = nalgebra::Vector2::new(1.0, 0.0);
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(1.0).initial_plant_state(x0).run()?;
    /// assert_eq!(out.trajectory.records[0].x, x0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn initial_plant_state(mut self, x0: OVector<T, N>) -> Self {
        self.x0 = x0;
        self
    }

    /// The true parameters θ, so that V(ε, θ̃) is recorded.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let theta = FullMatrix::<f64, 2, 1, 4>::encode(&a);
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(20.0).record_every(1.0).true_parameters(theta).run()?;
    /// let v: Vec<f64> = out.trajectory.records.iter().map(|r| r.lyapunov.unwrap()).collect();
    /// // V = εᵀPε + θ̃ᵀΓ⁻¹θ̃ never increases (up to RK4's error).
    /// assert!(v.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-9)));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn true_parameters(mut self, theta: OVector<T, P>) -> Self {
        self.theta = Some(theta);
        self
    }

    /// Stop with [`Termination::Converged`] once max |θ̂̇ᵢ| (measured as
    /// |Δθ̂ᵢ|/h over each step) has stayed at or below `rate` for `window`
    /// time units (both > 0).
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(1000.0).stop_when_converged(1e-8, 5.0).run()?;
    /// assert!(matches!(out.termination, Termination::Converged { .. }));
    /// assert!(out.final_time < 1000.0 && (out.identifier.matrices().0 - a).amax() < 1e-5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn stop_when_converged(mut self, rate: T, window: T) -> Self {
        self.stops.convergence = Some((rate, window));
        self
    }

    /// Stop with [`Termination::BoundExceeded`] when max |θ̂ᵢ| exceeds `bound` (> 0).
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(100.0).bound_estimate(1e3).run()?;
    /// assert_eq!(out.termination, Termination::Completed); // |θ̂| stayed below 1e3
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn bound_estimate(mut self, bound: T) -> Self {
        self.stops.estimate_bound = Some(bound);
        self
    }

    /// Stop with [`Termination::BoundExceeded`] when max |εᵢ| exceeds `bound` (> 0).
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let x0 = nalgebra::Vector2::new(5.0, 0.0); // x̂(0) = 0: |ε(0)| = 5
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(10.0).initial_plant_state(x0).bound_state_error(1.0).run()?;
    /// assert!(matches!(out.termination, Termination::BoundExceeded { quantity: sim::Bounded::StateError, .. }));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn bound_state_error(mut self, bound: T) -> Self {
        self.stops.error_bound = Some(bound);
        self
    }

    /// Runs the simulation, recording into the returned trajectory.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(200.0).record_every(1.0).run()?;
    /// assert!((out.identifier.matrices().0 - a).amax() < 1e-3);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a bad `dt`, `t_end`, recording interval, stop
    /// condition or solver setting; [`Error::NonFinite`] for a non-finite x(0)
    /// or θ. A run that diverges or whose steps fail is not an error: it
    /// returns the [`Termination`] with all records up to the last good state.
    pub fn run(self) -> Result<Outcome<T, Par, Law, N, M, P>, Error> {
        self.run_with(&mut NoObserver)
    }

    /// Like [`run`](Self::run), also passing records to `observer`.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let mut peak: f64 = 0.0;
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(10.0)
    ///     .run_with(&mut |r: &Record<f64, 2, 1, 4>| peak = peak.max(r.eps().amax()))?;
    /// assert!(out.trajectory.len() == 1001 && peak > 0.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As for [`run`](Self::run).
    pub fn run_with<O: Observer<T, N, M, P>>(
        self,
        observer: &mut O,
    ) -> Result<Outcome<T, Par, Law, N, M, P>, Error> {
        let mut trajectory = Trajectory::default();
        let mut outcome = self.run_observed(&mut Tee(&mut trajectory, observer))?;
        outcome.trajectory = trajectory;
        Ok(outcome)
    }

    /// Runs without keeping a trajectory, passing records to `observer` only.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// // Only the observer sees the records: nothing is stored for a long run.
    /// let mut count = 0;
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(10.0).run_observed(&mut |_: &Record<f64, 2, 1, 4>| count += 1)?;
    /// assert!(out.trajectory.is_empty() && count == 1001);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As for [`run`](Self::run).
    pub fn run_observed<O: Observer<T, N, M, P>>(
        self,
        observer: &mut O,
    ) -> Result<Outcome<T, Par, Law, N, M, P>, Error> {
        let mut this = self;
        let (statistics, termination, final_time, final_x, state) = this.integrate(observer)?;
        let mut identifier = this.identifier;
        identifier.restore_state(state);
        Ok(Outcome {
            trajectory: Trajectory::default(),
            statistics,
            termination,
            final_time,
            final_plant_state: final_x,
            identifier,
        })
    }

    fn validate(&self) -> Result<(), Error> {
        ensure_positive("dt", self.dt)?;
        ensure_positive("t_end", self.t_end)?;
        ensure_run_sizes(
            &self.plant,
            &self.excitation,
            &self.identifier,
            &self.x0,
            self.theta.as_ref(),
        )?;
        ensure_finite("x(0)", &self.x0)?;
        if let Some(theta) = &self.theta {
            ensure_finite("θ", theta)?;
        }
        // (A fixed step's count is checked by its solver; an adaptive
        // method takes dt as its first step only.)
        if let Some(interval) = self.record_interval {
            ensure_positive("record interval", interval)?;
            crate::integrator::ensure_grid(
                "records t_end / record interval",
                to_f64(self.t_end / interval),
            )?;
        }
        if let Some((rate, window)) = self.stops.convergence {
            ensure_positive("convergence rate", rate)?;
            ensure_positive("convergence window", window)?;
        }
        if let Some(bound) = self.stops.estimate_bound {
            ensure_positive("estimate bound", bound)?;
        }
        if let Some(bound) = self.stops.error_bound {
            ensure_positive("state error bound", bound)?;
        }
        Ok(())
    }

    #[allow(clippy::type_complexity)]
    fn integrate<O: Observer<T, N, M, P>>(
        &mut self,
        observer: &mut O,
    ) -> Result<
        (
            Statistics,
            Termination,
            T,
            OVector<T, N>,
            IdentifierState<T, N, P, Law::State>,
        ),
        Error,
    > {
        self.validate()?;
        // Recording instants: base·(multiple·j). A fixed step records on its own
        // grid (dt·k, so the two never disagree by a rounding); an adaptive
        // method at exact multiples of the interval.
        let spacing = self.record_interval.map(|interval| {
            if self.integrator.is_adaptive() {
                (interval, 1usize)
            } else {
                let ratio = to_f64(interval / self.dt).round();
                (self.dt, if ratio >= 1.0 { ratio as usize } else { 1 })
            }
        });
        let Self {
            plant,
            excitation,
            identifier,
            integrator,
            theta,
            dt,
            t_end,
            x0,
            stops,
            ..
        } = self;
        let (dt, t_end) = (*dt, *t_end);
        let (plant, identifier, theta) = (&*plant, &*identifier, &*theta);
        // Every u(t) checked: a NaN, or a vector of another length at
        // run-time sizes, fails the step and names the input, not a panic.
        let excitation = CheckedInput::new(
            &*excitation,
            identifier.parameterisation().shape().1.value(),
        );
        let excitation = &excitation;
        let make_record = |t: T, y: &Joint<T, N, P, Law::State>| Record {
            t,
            x: y.0.clone(),
            x_hat: y.1.x_hat.clone(),
            u: excitation.input(t),
            theta_hat: y.1.theta_hat.clone(),
            lyapunov: theta
                .as_ref()
                .and_then(|theta| identifier.lyapunov_at(&y.0, &y.1, theta)),
        };
        let y0: Joint<T, N, P, Law::State> = Joint(x0.clone(), identifier.state().clone());
        // The guards checked at t = 0 and at the records (theory §7): the
        // identifier's divergence bound (unless the run set its own) and, for
        // a fixed step, its stability limit at the record's signals. Checked
        // at the records only, as the input there is evaluated anyway; a
        // check at every step would evaluate u(t) once more per step.
        let radius = integrator.stability_radius().map(constant::<T>);
        let default_bound = if stops.estimate_bound.is_none() {
            identifier.estimate_bound()
        } else {
            None
        };
        let guard = |t: T, y: &Joint<T, N, P, Law::State>| -> Option<Termination> {
            if let Some(bound) = default_bound {
                let value = y.1.theta_hat.amax();
                if value > bound {
                    return Some(Termination::BoundExceeded {
                        time: to_f64(t),
                        quantity: Bounded::Estimate,
                        value: to_f64(value),
                    });
                }
            }
            let radius = radius?;
            let rate = identifier.fastest_rate_at(&y.0, &excitation.input(t), &y.1);
            // A tolerance of a rounding, so that a step exactly at the limit passes.
            (dt * rate > radius * constant::<T>(1.0 + 1e-12)).then(|| Termination::StepUnstable {
                time: to_f64(t),
                step: to_f64(dt),
                limit: to_f64(radius / rate),
            })
        };
        if let Some(Termination::StepUnstable { step, limit, .. }) = guard(T::zero(), &y0) {
            return Err(Error::StepUnstable {
                name: "dt",
                step,
                limit,
                time: 0.0,
            });
        }
        // The law's discrete part after every step, as the online update
        // applies it after every sub-step; no call at all for a law without one.
        let after_step = |t: T, y: &mut Joint<T, N, P, Law::State>| {
            identifier
                .law()
                .after_step(&mut y.1.theta_hat, &mut y.1.law, to_f64(t))
        };
        let mut control = SimControl {
            observer,
            dims: core::marker::PhantomData,
            make_record: &make_record,
            guard: &guard,
            after_step: Law::HAS_AFTER_STEP.then_some(&after_step),
            fault: None,
            spacing,
            t_end,
            stops: *stops,
            pending_record: None,
            pending_time: None,
            last_record: None,
            quiet_since: None,
            stop: None,
        };
        control.emit(Event::Record, T::zero(), &y0);
        control.emit(Event::Step { index: 0 }, T::zero(), &y0);
        // RK4's two middle stages (and a step's last stage and the next step's
        // first, when the times agree to the bit) share a time: u(t) is
        // evaluated once for them, as a hand-written loop would.
        let mut last_input: Option<(T, OVector<T, M>)> = None;
        let rate = CheckedRate::new(x0.len());
        let mut rhs = |t: T, s: &Joint<T, N, P, Law::State>| {
            let u = match &last_input {
                Some((at, u)) if *at == t => u,
                _ => &last_input.insert((t, excitation.input(t))).1,
            };
            Joint(
                rate.check(t, plant.derivative(t, &s.0, u)),
                identifier.rates(&s.0, u, &s.1),
            )
        };
        let solution = integrator.solve(&mut rhs, T::zero(), &y0, t_end, dt, &mut control)?;
        let mut termination = match solution.end {
            End::Failed(failure) => failure.into(),
            End::Stopped => control.stop.unwrap_or(Termination::Completed),
            _ => Termination::Completed,
        };
        if control.last_record != Some(solution.t) {
            control.emit(Event::Record, solution.t, &solution.y);
            if termination == Termination::Completed {
                if let Some(fault) = guard(solution.t, &solution.y) {
                    termination = fault;
                }
            }
        }
        let termination = rate.blame(excitation.blame(termination));
        let Joint(x, state) = solution.y;
        Ok((solution.statistics, termination, solution.t, x, state))
    }
}

impl<T, Pl, Ex, Par, Law, I, N: Dim, M: Dim, P: Dim> Simulation<T, Pl, Ex, Par, Law, I, N, M, P>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    I: Solver<T>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Formerly turned on the law's discrete corrections (covariance
    /// resetting, θ̂ clamped into a projection set); a simulation now applies
    /// the law's [`after_step`](AdaptiveLaw::after_step) hook after every step
    /// always, as [`SeriesParallel::update`] does after every sub-step, so
    /// this returns the simulation unchanged.
    /// [`Statistics::corrections`](crate::Statistics::corrections) counts the
    /// steps the hook changed.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1, Matrix4};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// // Least squares from Γ₀ = I, reset to it whenever λ_min(Γ) < 0.5.
    /// let ls = filtered::LeastSquares::new(Matrix4::identity(), 1.0, 1.0)?.with_resetting(0.5)?;
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, ls).build()?;
    /// let out = Simulation::new(LinearPlant::new(a, b)?, u, id).dt(1e-2).t_end(100.0).run()?;
    /// let gamma = out.identifier.state().law.gamma;
    /// assert!(out.statistics.corrections > 0); // reset without being asked
    /// assert!(gamma.symmetric_eigenvalues().min() >= 0.5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[deprecated(
        since = "0.2.0",
        note = "the law's `AdaptiveLaw::after_step` hook is applied after every step always"
    )]
    #[must_use]
    pub fn discrete_corrections(self) -> Self {
        self
    }
}

/// At run-time sizes, the sizes a simulation's parts give against the
/// identifier's (n, m, p): x(0) and the true θ, u(0) from the excitation and
/// ẋ(0) from the plant, so that a part of another size is a
/// [`Error::DimensionMismatch`] before the run rather than a panic inside it.
/// At static sizes every check holds by type.
pub(crate) fn ensure_run_sizes<T, Pl, Ex, Par, Law, N: Dim, M: Dim, P: Dim>(
    plant: &Pl,
    excitation: &Ex,
    identifier: &SeriesParallel<T, Par, Law, N, M, P>,
    x0: &OVector<T, N>,
    theta: Option<&OVector<T, P>>,
) -> Result<(), Error>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    if N::try_to_usize().is_some() && M::try_to_usize().is_some() && P::try_to_usize().is_some() {
        // No evaluation of the plant or the excitation beyond the run's own.
        return Ok(());
    }
    let (n, m, p) = identifier.parameterisation().shape();
    ensure_len("x(0)", x0, n.value())?;
    if let Some(theta) = theta {
        ensure_len("θ", theta, p.value())?;
    }
    let u0 = excitation.input(T::zero());
    ensure_len("u(0), the excitation's inputs", &u0, m.value())?;
    // Before the plant is evaluated: a linear plant of another size would
    // panic in its product.
    if let Some((pn, pm)) = plant.sizes() {
        for (name, found, expected) in [
            ("the plant's states", pn, n.value()),
            ("the plant's inputs", pm, m.value()),
        ] {
            if found != expected {
                return Err(Error::DimensionMismatch {
                    name,
                    expected,
                    found,
                });
            }
        }
    }
    ensure_len(
        "ẋ(0), the plant's states",
        &plant.derivative(T::zero(), x0, &u0),
        n.value(),
    )
}
