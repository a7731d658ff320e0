//! What a run reports and to whom: records, events, observers and the
//! trajectory they fill.

use nalgebra::{Const, DefaultAllocator, Dim, OVector};

use crate::dims::Shapes;

use crate::{Error, Scalar};

/// What the simulator reports at a recording instant.
///
/// ```
/// use adaptid_core::Record;
/// use nalgebra::{Vector1, Vector2};
/// let r = Record { t: 0.0, x: Vector2::new(1.0, 0.0), x_hat: Vector2::zeros(), u: Vector1::zeros(),
///                  theta_hat: Vector2::zeros(), lyapunov: None };
/// assert_eq!(r.eps(), Vector2::new(1.0, 0.0));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Record<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Time.
    pub t: T,
    /// Plant state x.
    pub x: OVector<T, N>,
    /// Identifier state x̂.
    pub x_hat: OVector<T, N>,
    /// Input u(t).
    pub u: OVector<T, M>,
    /// Parameter estimate θ̂.
    pub theta_hat: OVector<T, P>,
    /// V(ε, θ̃) when the true parameters are known and the law has a Lyapunov function.
    pub lyapunov: Option<T>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Copy
    for Record<T, Const<N>, Const<M>, Const<P>>
{
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Record<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// ε = x − x̂.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
    /// # let plant = LinearPlant::new(a, b)?;
    /// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(100.0).record_every(10.0).run()?;
    /// // ε = x − x̂ → 0 as the identifier learns: 5e-5 at T = 100.
    /// let e = out.trajectory.last().unwrap().eps().amax();
    /// assert!(e < 1e-4);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn eps(&self) -> OVector<T, N> {
        &self.x - &self.x_hat
    }
}

/// What an observer is being notified of.
///
/// ```
/// use adaptid_core::sim::Event;
/// assert_ne!(Event::Record, Event::Step { index: 0 });
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Event {
    /// A recording instant of the simulation: the start, every recording
    /// interval (every step when none is set) and the end.
    Record,
    /// The end of accepted step `index`; index 0 is the initial state.
    Step {
        /// 0 for the initial state, then 1, 2, … for each accepted step.
        index: usize,
    },
    /// A time some observer asked for through [`Observer::next_time`].
    Time,
}

/// The [`Record`] of one event, built only if an observer asks for it, so an
/// observer that fires rarely costs nothing on the other steps.
///
/// ```
/// use adaptid_core::{sim::LazyRecord, Record};
/// use nalgebra::{Vector1, Vector2};
/// let make = || Record { t: 0.5, x: Vector2::<f64>::zeros(), x_hat: Vector2::zeros(),
///                        u: Vector1::zeros(), theta_hat: Vector2::zeros(), lyapunov: None };
/// let mut lazy = LazyRecord::new(0.5, &make);
/// assert_eq!(lazy.time(), 0.5);
/// assert_eq!(lazy.get().t, 0.5);
/// ```
pub struct LazyRecord<'a, T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    t: T,
    make: &'a dyn Fn() -> Record<T, N, M, P>,
    cache: Option<Record<T, N, M, P>>,
}

impl<'a, T: Scalar, N: Dim, M: Dim, P: Dim> LazyRecord<'a, T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// A record at time `t` that `make` builds on first use.
    ///
    /// ```
    /// use adaptid_core::{sim::LazyRecord, Record};
    /// use nalgebra::{Vector1, Vector2};
    /// let built = std::cell::Cell::new(0);
    /// let make = || { built.set(built.get() + 1);
    ///     Record { t: 1.0, x: Vector2::<f64>::zeros(), x_hat: Vector2::zeros(), u: Vector1::zeros(), theta_hat: Vector2::zeros(), lyapunov: None } };
    /// let mut lazy = LazyRecord::new(1.0, &make);
    /// assert_eq!(built.get(), 0); // nothing built yet
    /// lazy.get();
    /// lazy.get();
    /// assert_eq!(built.get(), 1); // built once
    /// ```
    pub fn new(t: T, make: &'a dyn Fn() -> Record<T, N, M, P>) -> Self {
        Self {
            t,
            make,
            cache: None,
        }
    }

    /// The time of the record, without building it.
    ///
    /// ```
    /// use adaptid_core::{sim::LazyRecord, Record};
    /// use nalgebra::{Vector1, Vector2};
    /// let make = || -> Record<f64, 2, 1, 2> { unreachable!("time() does not build the record") };
    /// assert_eq!(LazyRecord::new(2.5, &make).time(), 2.5);
    /// ```
    pub fn time(&self) -> T {
        self.t
    }

    /// The record, built once.
    ///
    /// ```
    /// use adaptid_core::{sim::LazyRecord, Record};
    /// use nalgebra::{Vector1, Vector2};
    /// let make = || Record { t: 1.0, x: Vector2::new(1.0, 2.0), x_hat: Vector2::zeros(), u: Vector1::zeros(),
    ///                        theta_hat: Vector2::zeros(), lyapunov: None };
    /// assert_eq!(LazyRecord::new(1.0, &make).get().eps(), Vector2::new(1.0, 2.0));
    /// ```
    pub fn get(&mut self) -> &Record<T, N, M, P> {
        let make = self.make;
        self.cache.get_or_insert_with(make)
    }
}

/// Receives [`Record`]s from a simulation.
///
/// Any `FnMut(&Record)` closure is an observer, and so is a pair of observers.
/// By default an observer sees the recording instants; [`Fired`] gives it a
/// different firing mode (every step, every n-th step, at given times).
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
pub trait Observer<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Called with the record of an event this observer fires on.
    ///
    /// ```
    /// use adaptid_core::{Observer, Record};
    /// /// Keeps the largest |ε| seen.
    /// #[derive(Default)]
    /// struct PeakError(f64);
    /// impl Observer<f64, nalgebra::U2, nalgebra::U1, nalgebra::U4> for PeakError {
    ///     fn observe(&mut self, r: &Record<f64, 2, 1, 4>) { self.0 = self.0.max(r.eps().amax()); }
    /// }
    /// let mut peak = PeakError::default();
    /// let r = Record { t: 0.0, x: nalgebra::Vector2::new(0.5, -2.0), x_hat: nalgebra::Vector2::zeros(),
    ///                  u: nalgebra::Vector1::zeros(), theta_hat: nalgebra::Vector4::zeros(), lyapunov: None };
    /// peak.observe(&r);
    /// assert_eq!(peak.0, 2.0);
    /// ```
    fn observe(&mut self, record: &Record<T, N, M, P>);

    /// Called by the simulator at every event; the default passes the records
    /// of [`Event::Record`] to [`observe`](Self::observe).
    ///
    /// ```
    /// use adaptid_core::sim::{Event, LazyRecord};
    /// use adaptid_core::{Observer, Record};
    /// use nalgebra::{Vector1, Vector2};
    /// let make = || Record { t: 0.1, x: Vector2::<f64>::zeros(), x_hat: Vector2::zeros(), u: Vector1::zeros(),
    ///                        theta_hat: Vector2::zeros(), lyapunov: None };
    /// let mut seen = Vec::new();
    /// let mut obs = |r: &Record<f64, 2, 1, 2>| seen.push(r.t);
    /// // The default passes records on, and ignores step events.
    /// obs.notify(Event::Step { index: 1 }, &mut LazyRecord::new(0.1, &make));
    /// obs.notify(Event::Record, &mut LazyRecord::new(0.1, &make));
    /// assert_eq!(seen, vec![0.1]);
    /// ```
    fn notify(&mut self, event: Event, record: &mut LazyRecord<'_, T, N, M, P>) {
        if event == Event::Record {
            self.observe(record.get());
        }
    }

    /// The first time strictly after `after` at which this observer wants a
    /// record ([`Event::Time`]); none by default. The simulator lands a
    /// fixed step there, or uses the adaptive method's dense output.
    ///
    /// ```
    /// use adaptid_core::*;
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// /// Wants the state at t = π exactly.
    /// struct AtPi(Option<f64>);
    /// impl Observer<f64, nalgebra::U2, nalgebra::U1, nalgebra::U4> for AtPi {
    ///     fn observe(&mut self, _: &Record<f64, 2, 1, 4>) {}
    ///     fn notify(&mut self, event: sim::Event, r: &mut sim::LazyRecord<'_, f64, nalgebra::U2, nalgebra::U1, nalgebra::U4>) {
    ///         if event == sim::Event::Time { self.0 = Some(r.time()); }
    ///     }
    ///     fn next_time(&self, after: f64) -> Option<f64> { (after < std::f64::consts::PI).then_some(std::f64::consts::PI) }
    /// }
    /// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// let id = SeriesParallel::builder(-Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// let mut at_pi = AtPi(None);
    /// Simulation::new(LinearPlant::new(a, b)?, PerChannel([Sinusoid::new(1.0, 1.0)]), id).dt(0.1).t_end(5.0).run_observed(&mut at_pi)?;
    /// assert_eq!(at_pi.0, Some(std::f64::consts::PI));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn next_time(&self, after: T) -> Option<T> {
        let _ = after;
        None
    }

    /// Whether this observer acts on [`Event::Step`]. When neither the
    /// observer nor a stop condition needs every step, the simulator leaves
    /// its per-step work out of a fixed-step run. The default says yes; an
    /// observer that takes only records and timed events can say no.
    ///
    /// ```
    /// use adaptid_core::{Observer, Record};
    /// let obs = |_: &Record<f64, 2, 1, 4>| {};
    /// assert!(!obs.wants_steps()); // a closure sees records only
    /// ```
    fn wants_steps(&self) -> bool {
        true
    }
}

impl<T: Scalar, F: FnMut(&Record<T, N, M, P>), N: Dim, M: Dim, P: Dim> Observer<T, N, M, P> for F
where
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self(record)
    }
    fn wants_steps(&self) -> bool {
        false
    }
}

/// The earlier of two optional times.
pub(super) fn earliest<T: Scalar>(a: Option<T>, b: Option<T>) -> Option<T> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, None) => a,
        (None, b) => b,
    }
}

impl<T: Scalar, A, B, N: Dim, M: Dim, P: Dim> Observer<T, N, M, P> for (A, B)
where
    A: Observer<T, N, M, P>,
    B: Observer<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self.0.observe(record);
        self.1.observe(record);
    }
    fn notify(&mut self, event: Event, record: &mut LazyRecord<'_, T, N, M, P>) {
        self.0.notify(event, record);
        self.1.notify(event, record);
    }
    fn next_time(&self, after: T) -> Option<T> {
        earliest(self.0.next_time(after), self.1.next_time(after))
    }
    fn wants_steps(&self) -> bool {
        self.0.wants_steps() || self.1.wants_steps()
    }
}

/// An observer that ignores every record.
///
/// ```
/// # use adaptid_core::*;
/// # use nalgebra::{Matrix2, Matrix2x1};
/// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
/// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
/// # let plant = LinearPlant::new(a, b)?;
/// // run() uses it: the records go to the trajectory only.
/// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(1.0).run_with(&mut NoObserver)?;
/// assert_eq!(out.trajectory.len(), 101);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Observer<T, N, M, P> for NoObserver
where
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, _: &Record<T, N, M, P>) {}
    fn notify(&mut self, _: Event, _: &mut LazyRecord<'_, T, N, M, P>) {}
    fn wants_steps(&self) -> bool {
        false
    }
}

/// When a [`Fired`] observer is called.
///
/// ```
/// use adaptid_core::sim::Firing;
/// let at: Firing<f64> = Firing::AtTimes(vec![0.5, 1.5]);
/// assert_ne!(at, Firing::EveryStep);
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Firing<T> {
    /// At the simulation's recording instants (what a plain observer does).
    Records,
    /// After every accepted step, and at the initial state.
    EveryStep,
    /// After every n-th accepted step (n ≥ 1), and at the initial state.
    EveryNthStep(usize),
    /// At the given times, exactly (sorted and deduplicated when built).
    AtTimes(Vec<T>),
}

/// An observer with its own [`Firing`] mode.
///
/// ```
/// use adaptid_core::*;
/// use adaptid_core::sim::{Fired, Firing};
/// use nalgebra::{Matrix2, Matrix2x1};
/// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?,
///                                  Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
/// let mut tenth = Vec::new();
/// let mut at = Vec::new();
/// let mut observers = (
///     Fired::new(Firing::EveryNthStep(10), |r: &Record<f64, 2, 1, 4>| tenth.push(r.t))?,
///     Fired::new(Firing::AtTimes(vec![0.25, 0.333]), |r: &Record<f64, 2, 1, 4>| at.push(r.t))?,
/// );
/// Simulation::new(LinearPlant::new(a, b)?, PerChannel([Sinusoid::new(1.0, 1.0)]), id)
///     .dt(0.01).t_end(1.0)
///     .run_observed(&mut observers)?;
/// drop(observers);
/// // The grid step across 0.333 is split in two, so there are 101 steps:
/// // t = 0, then steps 10, 20, …, 100.
/// assert_eq!(tenth.len(), 11);
/// assert_eq!(at, vec![0.25, 0.333]);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Fired<O, T> {
    observer: O,
    firing: Firing<T>,
}

impl<O, T: Scalar> Fired<O, T> {
    /// `observer`, called as `firing` says (its own firing, if any, is replaced).
    ///
    /// ```
    /// use adaptid_core::sim::{Fired, Firing};
    /// use adaptid_core::Record;
    /// let log = |_: &Record<f64, 2, 1, 4>| {};
    /// let fired = Fired::new(Firing::AtTimes(vec![2.0_f64, 1.0, 2.0]), log)?;
    /// assert_eq!(fired.firing(), &Firing::AtTimes(vec![1.0, 2.0])); // sorted, deduplicated
    /// assert!(Fired::<_, f64>::new(Firing::EveryNthStep(0), log).is_err());
    /// assert!(Fired::new(Firing::AtTimes(vec![0.0, f64::NAN]), log).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for `EveryNthStep(0)`; [`Error::NonFinite`] for a
    /// non-finite time in `AtTimes`, naming its position.
    pub fn new(firing: Firing<T>, observer: O) -> Result<Self, Error> {
        let firing = match firing {
            Firing::EveryNthStep(0) => {
                return Err(Error::NotPositive {
                    name: "observer step interval n",
                    value: 0.0,
                })
            }
            Firing::AtTimes(mut times) => {
                if let Some(index) = times.iter().position(|t| !t.is_finite()) {
                    return Err(Error::NonFinite {
                        name: "observer times",
                        index,
                    });
                }
                times.sort_by(|a, b| a.partial_cmp(b).unwrap_or(core::cmp::Ordering::Equal));
                times.dedup();
                Firing::AtTimes(times)
            }
            other => other,
        };
        Ok(Self { observer, firing })
    }

    /// The firing mode.
    ///
    /// ```
    /// use adaptid_core::sim::{Fired, Firing};
    /// use adaptid_core::Record;
    /// let f = Fired::<_, f64>::new(Firing::EveryNthStep(5), |_: &Record<f64, 2, 1, 4>| {})?;
    /// assert_eq!(f.firing(), &Firing::EveryNthStep(5));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn firing(&self) -> &Firing<T> {
        &self.firing
    }

    /// The wrapped observer.
    ///
    /// ```
    /// use adaptid_core::sim::{Fired, Firing};
    /// let f = Fired::<_, f64>::new(Firing::Records, String::from("log"))?;
    /// assert_eq!(f.observer(), "log");
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn observer(&self) -> &O {
        &self.observer
    }

    /// Unwraps the observer.
    ///
    /// ```
    /// use adaptid_core::sim::{Fired, Firing};
    /// let fired = Fired::<_, f64>::new(Firing::EveryStep, vec![1.0_f64])?;
    /// assert_eq!(fired.observer(), &vec![1.0]);
    /// assert_eq!(fired.into_inner(), vec![1.0]);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn into_inner(self) -> O {
        self.observer
    }
}

impl<T: Scalar, O, N: Dim, M: Dim, P: Dim> Observer<T, N, M, P> for Fired<O, T>
where
    O: Observer<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self.observer.observe(record);
    }
    fn notify(&mut self, event: Event, record: &mut LazyRecord<'_, T, N, M, P>) {
        let fires = match (&self.firing, event) {
            (Firing::Records, Event::Record) | (Firing::EveryStep, Event::Step { .. }) => true,
            (Firing::EveryNthStep(n), Event::Step { index }) => index % n == 0,
            (Firing::AtTimes(times), Event::Time) => {
                let t = record.time();
                times
                    .binary_search_by(|p| p.partial_cmp(&t).unwrap_or(core::cmp::Ordering::Less))
                    .is_ok()
            }
            _ => false,
        };
        if fires {
            self.observer.observe(record.get());
        }
    }
    fn wants_steps(&self) -> bool {
        matches!(self.firing, Firing::EveryStep | Firing::EveryNthStep(_))
    }
    fn next_time(&self, after: T) -> Option<T> {
        match &self.firing {
            Firing::AtTimes(times) => times.get(times.partition_point(|&t| t <= after)).copied(),
            _ => None,
        }
    }
}

/// The recorded trajectories of a simulation, one [`Record`] per recording instant.
///
/// ```
/// # use adaptid_core::*;
/// # use nalgebra::{Matrix2, Matrix2x1};
/// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
/// # let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
/// # let plant = LinearPlant::new(a, b)?;
/// let out = Simulation::new(plant, u, id).dt(1e-2).t_end(2.0).record_every(0.5).run()?;
/// let times: Vec<f64> = out.trajectory.records.iter().map(|r| r.t).collect();
/// assert_eq!(times, vec![0.0, 0.5, 1.0, 1.5, 2.0]);
/// assert!(!out.trajectory.is_empty() && out.trajectory.last().unwrap().t == 2.0);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The records, in time order.
    pub records: Vec<Record<T, N, M, P>>,
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Default for Trajectory<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    fn default() -> Self {
        Self {
            records: Vec::new(),
        }
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Trajectory<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The last record, if any.
    ///
    /// ```
    /// use adaptid_core::Trajectory;
    /// let empty = Trajectory::<f64, 2, 1, 4>::default();
    /// assert!(empty.last().is_none() && empty.is_empty() && empty.len() == 0);
    /// ```
    pub fn last(&self) -> Option<&Record<T, N, M, P>> {
        self.records.last()
    }

    /// Number of records.
    ///
    /// ```
    /// # use adaptid_core::*;
    /// # use nalgebra::{Matrix2, Matrix2x1};
    /// # let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// # let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(10.0)?)).build()?;
    /// let out = Simulation::new(LinearPlant::new(a, b)?, PerChannel([Sinusoid::new(1.0, 1.0)]), id).dt(0.1).t_end(1.0).run()?;
    /// assert_eq!(out.trajectory.len(), 11); // t = 0 and every step
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// Whether nothing was recorded.
    ///
    /// ```
    /// use adaptid_core::Trajectory;
    /// assert!(Trajectory::<f64, 2, 1, 4>::default().is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Observer<T, N, M, P> for Trajectory<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self.records.push(record.clone());
    }
    fn wants_steps(&self) -> bool {
        false
    }
}

/// Sends each event to two observers borrowed for one run.
pub(super) struct Tee<'a, A, B>(pub(super) &'a mut A, pub(super) &'a mut B);

impl<T: Scalar, A, B, N: Dim, M: Dim, P: Dim> Observer<T, N, M, P> for Tee<'_, A, B>
where
    A: Observer<T, N, M, P>,
    B: Observer<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, record: &Record<T, N, M, P>) {
        self.0.observe(record);
        self.1.observe(record);
    }
    fn notify(&mut self, event: Event, record: &mut LazyRecord<'_, T, N, M, P>) {
        self.0.notify(event, record);
        self.1.notify(event, record);
    }
    fn next_time(&self, after: T) -> Option<T> {
        earliest(self.0.next_time(after), self.1.next_time(after))
    }
    fn wants_steps(&self) -> bool {
        self.0.wants_steps() || self.1.wants_steps()
    }
}
