//! The simulator: plant + identifier + excitation, integrated together at a fixed step.

use nalgebra::SVector;

use crate::identifier::IdentifierState;
use crate::lyapunov::{ensure_finite, ensure_positive};
use crate::scalar::{constant, to_f64};
use crate::{
    AdaptiveLaw, Error, Excitation, Integrator, OdeState, Parameterisation, Plant, Rk4, Scalar,
    SeriesParallel,
};

/// What the simulator reports at a recording instant.
///
/// ```
/// use adaptid_core::Record;
/// use nalgebra::{Vector1, Vector2};
/// let r = Record { t: 0.0, x: Vector2::new(1.0, 0.0), x_hat: Vector2::zeros(), u: Vector1::zeros(),
///                  theta_hat: Vector2::zeros(), lyapunov: None };
/// assert_eq!(r.eps(), Vector2::new(1.0, 0.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// Time.
    pub t: T,
    /// Plant state x.
    pub x: SVector<T, N>,
    /// Identifier state x̂.
    pub x_hat: SVector<T, N>,
    /// Input u(t).
    pub u: SVector<T, M>,
    /// Parameter estimate θ̂.
    pub theta_hat: SVector<T, P>,
    /// V(ε, θ̃) when the true parameters are known and the law has a Lyapunov function.
    pub lyapunov: Option<T>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Record<T, N, M, P> {
    /// ε = x − x̂.
    pub fn eps(&self) -> SVector<T, N> {
        self.x - self.x_hat
    }
}

/// Receives a [`Record`] at every recording instant of a simulation.
///
/// Any `FnMut(&Record)` closure is an observer, and so is a pair of observers.
///
/// ```
/// use adaptid_core::{Observer, Record};
/// use nalgebra::{Vector1, Vector2};
/// let mut times = Vec::new();
/// let mut obs = |r: &Record<f64, 2, 1, 2>| times.push(r.t);
/// let r = Record { t: 0.5, x: Vector2::zeros(), x_hat: Vector2::zeros(), u: Vector1::zeros(),
///                  theta_hat: Vector2::zeros(), lyapunov: None };
/// obs.observe(&r);
/// assert_eq!(times, vec![0.5]);
/// ```
pub trait Observer<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// Called with the record of one recording instant.
    fn observe(&mut self, record: &Record<T, N, M, P>);
}

impl<T: Scalar, F: FnMut(&Record<T, N, M, P>), const N: usize, const M: usize, const P: usize>
    Observer<T, N, M, P> for F
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self(record)
    }
}

impl<T: Scalar, A, B, const N: usize, const M: usize, const P: usize> Observer<T, N, M, P>
    for (A, B)
where
    A: Observer<T, N, M, P>,
    B: Observer<T, N, M, P>,
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self.0.observe(record);
        self.1.observe(record);
    }
}

/// An observer that ignores every record.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Observer<T, N, M, P>
    for NoObserver
{
    fn observe(&mut self, _: &Record<T, N, M, P>) {}
}

/// The recorded trajectories of a simulation, one [`Record`] per recording instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// The records, in time order.
    pub records: Vec<Record<T, N, M, P>>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Default for Trajectory<T, N, M, P> {
    fn default() -> Self {
        Self {
            records: Vec::new(),
        }
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Trajectory<T, N, M, P> {
    /// The last record, if any.
    pub fn last(&self) -> Option<&Record<T, N, M, P>> {
        self.records.last()
    }

    /// Number of records.
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
}

/// Work done by a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Statistics {
    /// Integrator steps taken.
    pub steps: usize,
    /// Evaluations of the joint right-hand side (plant + identifier).
    pub rhs_evaluations: usize,
}

/// Why a simulation stopped.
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
}

/// The result of [`Simulation::run`]: what was recorded, the final states, the
/// identifier itself (to continue online) and the statistics.
#[derive(Debug, Clone)]
pub struct Outcome<T, Par, Law, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
    Law: AdaptiveLaw<T, N, M, P>,
{
    /// The recorded trajectories.
    pub trajectory: Trajectory<T, N, M, P>,
    /// Steps and right-hand-side evaluations.
    pub statistics: Statistics,
    /// Why the run stopped.
    pub termination: Termination,
    /// The time reached (the last finite state's time).
    pub final_time: T,
    /// The plant state at `final_time`.
    pub final_plant_state: SVector<T, N>,
    /// The identifier, holding its state at `final_time`.
    pub identifier: SeriesParallel<T, Par, Law, N, M, P>,
}

/// Runs a plant, an identifier and an excitation together with one integrator
/// over [0, T] at a fixed step, recording at a chosen interval.
///
/// Defaults: [`Rk4`], `dt = 1e-3`, `t_end = 1`, a record every step, x(0) = 0.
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
/// let out = Simulation::new(plant, u, id)
///     .dt(1e-2).t_end(5.0).record_every(0.5)
///     .true_parameters(FullMatrix::<f64, 2, 1, 4>::encode(&a))
///     .run()?;
/// assert_eq!(out.trajectory.len(), 11); // t = 0, 0.5, …, 5
/// assert_eq!(out.statistics.rhs_evaluations, 4 * out.statistics.steps);
/// let v: Vec<f64> = out.trajectory.records.iter().map(|r| r.lyapunov.unwrap()).collect();
/// assert!(v.last().unwrap() < &v[0]); // V decreases
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Simulation<T, Pl, Ex, Par, Law, I, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
    Law: AdaptiveLaw<T, N, M, P>,
{
    plant: Pl,
    excitation: Ex,
    identifier: SeriesParallel<T, Par, Law, N, M, P>,
    integrator: I,
    dt: T,
    t_end: T,
    record_interval: Option<T>,
    x0: SVector<T, N>,
    theta: Option<SVector<T, P>>,
}

impl<T, Pl, Ex, Par, Law, const N: usize, const M: usize, const P: usize>
    Simulation<T, Pl, Ex, Par, Law, Rk4, N, M, P>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
{
    /// A simulation of `plant` driven by `excitation`, observed by `identifier`.
    pub fn new(
        plant: Pl,
        excitation: Ex,
        identifier: SeriesParallel<T, Par, Law, N, M, P>,
    ) -> Self {
        Self {
            plant,
            excitation,
            identifier,
            integrator: Rk4,
            dt: constant(1e-3),
            t_end: T::one(),
            record_interval: None,
            x0: SVector::zeros(),
            theta: None,
        }
    }
}

impl<T, Pl, Ex, Par, Law, I, const N: usize, const M: usize, const P: usize>
    Simulation<T, Pl, Ex, Par, Law, I, N, M, P>
where
    T: Scalar,
    Pl: Plant<T, N, M>,
    Ex: Excitation<T, M>,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    I: Integrator<T>,
{
    /// The integrator to use.
    pub fn integrator<J: Integrator<T>>(
        self,
        integrator: J,
    ) -> Simulation<T, Pl, Ex, Par, Law, J, N, M, P> {
        Simulation {
            plant: self.plant,
            excitation: self.excitation,
            identifier: self.identifier,
            integrator,
            dt: self.dt,
            t_end: self.t_end,
            record_interval: self.record_interval,
            x0: self.x0,
            theta: self.theta,
        }
    }

    /// The fixed step (> 0).
    pub fn dt(mut self, dt: T) -> Self {
        self.dt = dt;
        self
    }

    /// The final time T (> 0); the run covers [0, T].
    pub fn t_end(mut self, t_end: T) -> Self {
        self.t_end = t_end;
        self
    }

    /// Record every `interval` time units (rounded to a whole number of steps,
    /// at least one), plus the final instant. By default every step is recorded.
    pub fn record_every(mut self, interval: T) -> Self {
        self.record_interval = Some(interval);
        self
    }

    /// The plant's initial state x(0); zero by default.
    pub fn initial_plant_state(mut self, x0: SVector<T, N>) -> Self {
        self.x0 = x0;
        self
    }

    /// The true parameters θ, so that V(ε, θ̃) is recorded.
    pub fn true_parameters(mut self, theta: SVector<T, P>) -> Self {
        self.theta = Some(theta);
        self
    }

    /// Runs the simulation, recording into the returned trajectory.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a bad `dt`, `t_end` or recording interval;
    /// [`Error::NonFinite`] for a non-finite x(0) or θ. A run that diverges is
    /// not an error: it returns [`Termination::Diverged`] with all records up to
    /// the last finite state.
    pub fn run(self) -> Result<Outcome<T, Par, Law, N, M, P>, Error> {
        self.run_with(&mut NoObserver)
    }

    /// Like [`run`](Self::run), also passing every record to `observer`.
    ///
    /// # Errors
    /// As for [`run`](Self::run).
    pub fn run_with<O: Observer<T, N, M, P>>(
        self,
        observer: &mut O,
    ) -> Result<Outcome<T, Par, Law, N, M, P>, Error> {
        let mut trajectory = Trajectory::default();
        let mut this = self;
        let (statistics, termination, final_time, final_x, state) =
            this.integrate(&mut Tee(&mut trajectory, observer))?;
        let mut identifier = this.identifier;
        identifier.set_state(state)?;
        Ok(Outcome {
            trajectory,
            statistics,
            termination,
            final_time,
            final_plant_state: final_x,
            identifier,
        })
    }

    /// Runs without keeping a trajectory, passing every record to `observer` only.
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
        identifier.set_state(state)?;
        Ok(Outcome {
            trajectory: Trajectory::default(),
            statistics,
            termination,
            final_time,
            final_plant_state: final_x,
            identifier,
        })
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
            SVector<T, N>,
            IdentifierState<T, N, P, Law::State>,
        ),
        Error,
    > {
        ensure_positive("dt", self.dt)?;
        ensure_positive("t_end", self.t_end)?;
        ensure_finite("x(0)", &self.x0)?;
        if let Some(theta) = &self.theta {
            ensure_finite("θ", theta)?;
        }
        let every = match self.record_interval {
            Some(interval) => {
                ensure_positive("record interval", interval)?;
                let ratio = to_f64(interval / self.dt).round();
                if ratio >= 1.0 {
                    ratio as usize
                } else {
                    1
                }
            }
            None => 1,
        };
        // Steps of exactly dt, the last one shortened to land on t_end; the
        // tolerance keeps t_end/dt = 599999.9999… from adding a sliver step.
        let ratio = to_f64(self.t_end / self.dt);
        let steps = (ratio - 1e-9 * ratio.max(1.0)).ceil().max(1.0) as usize;

        let mut integrator_evals = 0usize;
        let mut y = (self.x0, self.identifier.state().clone());
        let mut time = T::zero();
        let mut statistics = Statistics::default();
        let mut termination = Termination::Completed;
        let Self {
            plant,
            excitation,
            identifier,
            integrator,
            theta,
            dt,
            t_end,
            ..
        } = self;
        let (dt, t_end) = (*dt, *t_end);
        let (plant, excitation, identifier, theta) = (&*plant, &*excitation, &*identifier, &*theta);
        let emit =
            |observer: &mut O, t: T, y: &(SVector<T, N>, IdentifierState<T, N, P, Law::State>)| {
                let lyapunov = theta
                    .as_ref()
                    .and_then(|theta| identifier.lyapunov_at(&y.0, &y.1, theta));
                observer.observe(&Record {
                    t,
                    x: y.0,
                    x_hat: y.1.x_hat,
                    u: excitation.input(t),
                    theta_hat: y.1.theta_hat,
                    lyapunov,
                });
            };
        emit(observer, time, &y);
        for k in 0..steps {
            let t_next = if k + 1 == steps {
                t_end
            } else {
                dt * constant::<T>((k + 1) as f64)
            };
            let h = t_next - time;
            let next = integrator.step(
                &mut |t, s: &(SVector<T, N>, IdentifierState<T, N, P, Law::State>)| {
                    integrator_evals += 1;
                    let u = excitation.input(t);
                    (
                        plant.derivative(t, &s.0, &u),
                        identifier.rates(&s.0, &u, &s.1),
                    )
                },
                time,
                &y,
                h,
            );
            if !next.all_finite() {
                termination = Termination::Diverged { time: to_f64(time) };
                if k % every != 0 {
                    emit(observer, time, &y);
                }
                break;
            }
            y = next;
            time = t_next;
            statistics.steps += 1;
            if (k + 1) % every == 0 || k + 1 == steps {
                emit(observer, time, &y);
            }
        }
        statistics.rhs_evaluations = integrator_evals;
        Ok((statistics, termination, time, y.0, y.1))
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Observer<T, N, M, P>
    for Trajectory<T, N, M, P>
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self.records.push(*record);
    }
}

/// Sends each record to two observers borrowed for one run.
struct Tee<'a, A, B>(&'a mut A, &'a mut B);

impl<T: Scalar, A, B, const N: usize, const M: usize, const P: usize> Observer<T, N, M, P>
    for Tee<'_, A, B>
where
    A: Observer<T, N, M, P>,
    B: Observer<T, N, M, P>,
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self.0.observe(record);
        self.1.observe(record);
    }
}
