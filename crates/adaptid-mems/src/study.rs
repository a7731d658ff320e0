//! The paper's simulation study (Section 4) as a reusable run.
//!
//! The scenario: the nondimensional gyroscope with the rounded values of
//! Section 4 (matrix (4.2)), A_m = −20 I, Â(0) = 0.9 A, x(0) = x̂(0) = 0,
//! u = (400 sin 2t, 400 sin 10t), the unnormalised law Ȧ̂ = Pεxᵀ (3.6) with
//! P = p·I, integrated with RK4. The paper does not give P; with A_m = −20 I any
//! P = Pᵀ > 0 gives Q = 40 P > 0.
//!
//! Options beyond the paper ([`PaperStudy`]'s later fields): a diagonal P, the
//! physical parameterisation (Ω_z estimated directly), measurement noise on x
//! ([`MeasurementNoise`]), a disturbance force ([`Disturbance`]) and a
//! time-varying Ω_z(t) ([`RateProfile`]).

use adaptid_core::check::ensure_positive;
use adaptid_core::metrics::Settling;
use adaptid_core::noise::{NoNoise, WhiteNoise};
use adaptid_core::sampled::{Grid, SampledSimulation};
use adaptid_core::sim::{Fired, Firing};
use adaptid_core::{
    AdaptationGain, Error, Excitation, Integrator, Lyapunov, Observer, OdeState, Parameterisation,
    PerChannel, Plant, Record, Rk4, Rodas4, SeriesParallel, Simulation, Sinusoid, Statistics,
    Termination,
};
use nalgebra::{Matrix4, SVector, Vector2, Vector4};

use crate::{
    gyro_physical, rates, GyroFullMatrix, IdealPlant, Nondimensional, PhysicalError, RateProfile,
    INPUTS, STATES,
};

/// The default P gain, P = 100·I: with it the estimates settle well inside the
/// default horizon (theory §6 reports about 30 time units to a 2 % band).
///
/// ```
/// use adaptid_mems::{study::DEFAULT_P_GAIN, PaperStudy};
/// assert_eq!(PaperStudy::default().p_gain, DEFAULT_P_GAIN);
/// ```
pub const DEFAULT_P_GAIN: f64 = 100.0;

/// Which parameters the identifier estimates.
///
/// ```
/// use adaptid_mems::{PaperStudy, StudyParameterisation};
/// // Ω_z estimated directly as θ₆ of the physical form.
/// let study = PaperStudy { parameterisation: StudyParameterisation::Physical, t_end: 1.0, ..PaperStudy::default() };
/// assert_eq!(study.run()?.summary.parameterisation, StudyParameterisation::Physical);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[non_exhaustive]
pub enum StudyParameterisation {
    /// The paper's: all 16 entries of A ([`GyroFullMatrix`]); Ω̂ = (`Â[1][3]` − `Â[3][1]`)/4.
    #[default]
    FullMatrix,
    /// θ = (ω_x², ω_y², ω_xy, d_xx, d_yy, d_xy, Ω_z) ([`gyro_physical`]); Ω̂ = θ̂₆.
    Physical,
}

/// The method that integrates the noise-free study.
///
/// ```
/// use adaptid_mems::{PaperStudy, StudySolver};
/// // P = 10⁴·I, stiff for RK4 (dt = 1e-5 needed): RODAS4 chooses its own steps.
/// let study = PaperStudy { p_gain: 1e4, t_end: 1.0, solver: StudySolver::Rodas4 { rtol: 1e-6, atol: 1e-9 }, ..PaperStudy::default() };
/// let r = study.run()?;
/// assert_eq!(r.samples.len(), 101);
/// assert!(r.statistics.steps < 10_000); // RK4 needs 100 000 here
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub enum StudySolver {
    /// RK4 at the study's `dt` (the paper's method).
    #[default]
    Rk4,
    /// The L-stable [`adaptid_core::Rodas4`] with error control at these
    /// tolerances (`dt` unused), for large gains, where RK4's step is limited
    /// by its stability rather than its accuracy. Noise-free runs only: with
    /// noise the study runs the sampled loop, which integrates with RK4.
    Rodas4 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
}

/// Gaussian measurement noise on the state x fed to the identifier.
///
/// With noise the study runs on sampled data, through the core's one
/// sampled-measurement loop ([`adaptid_core::sampled::SampledSimulation`]):
/// the plant is integrated alone by RK4 at dt, its state sampled at every
/// step as x̃ₖ = x(tₖ) + nₖ, and the identifier advanced from sample to sample
/// with [`SeriesParallel::update_interpolated`] (x̃ and u interpolated
/// linearly in between). nₖ is white Gaussian noise of standard deviation σᵢ
/// on each state xᵢ ([`adaptid_core::noise::WhiteNoise`]), drawn from the
/// [noise stream](adaptid_core::noise#the-noise-stream) of `seed`: the same σ
/// and seed give the same samples as a Monte Carlo run or `adaptid simulate`
/// of the same scenario, and the same estimates, bit for bit.
///
/// σᵢ is given by [`level`](Self::level): a fraction of RMS(xᵢ), that of the
/// noise-free plant trajectory of the same run over every step of [0, T] (the
/// plant does not depend on the identifier, so a plant-only pre-run gives
/// exactly the signal the identifier then sees), or absolute. Noise sampled
/// per step is white up to the frequency 1/(2·dt), so its effect on the
/// estimate grows as dt shrinks at a fixed σ.
///
/// The errors ε of the recorded samples, and V, use the true x: they show how
/// far x̂ is from the plant, not from the noisy measurement.
///
/// ```
/// use adaptid_mems::{study::MeasurementNoise, PaperStudy};
/// let noisy = PaperStudy { noise: Some(MeasurementNoise::fraction(0.01, 1)), t_end: 1.0, ..PaperStudy::default() };
/// let (a, b) = (noisy.run()?, noisy.run()?);
/// assert_eq!(a.summary.omega_hat_final, b.summary.omega_hat_final); // seeded: reproducible
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct MeasurementNoise {
    /// The standard deviation σᵢ of the noise on each state.
    pub level: NoiseLevel,
    /// Seed of the noise stream ([`GaussianNoise`](crate::noise::GaussianNoise)).
    pub seed: u64,
}

impl MeasurementNoise {
    /// σᵢ = `fraction`·RMS(xᵢ), the stream of `seed`.
    ///
    /// ```
    /// use adaptid_mems::study::{MeasurementNoise, NoiseLevel};
    /// assert_eq!(MeasurementNoise::fraction(0.01, 3).level, NoiseLevel::RmsFraction(0.01));
    /// ```
    pub fn fraction(fraction: f64, seed: u64) -> Self {
        Self {
            level: NoiseLevel::RmsFraction(fraction),
            seed,
        }
    }

    /// σᵢ = `std[i]`, absolute (nondimensional state units), the stream of
    /// `seed`: the form a Monte Carlo run or `adaptid simulate` states its noise in.
    ///
    /// ```
    /// use adaptid_mems::study::{MeasurementNoise, NoiseLevel};
    /// assert_eq!(MeasurementNoise::absolute([1e-5; 4], 3).level, NoiseLevel::Absolute([1e-5; 4]));
    /// ```
    pub fn absolute(std: [f64; 4], seed: u64) -> Self {
        Self {
            level: NoiseLevel::Absolute(std),
            seed,
        }
    }
}

/// How the standard deviation of [`MeasurementNoise`] is given.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub enum NoiseLevel {
    /// σᵢ = fraction·RMS(xᵢ) (fraction > 0).
    RmsFraction(f64),
    /// σᵢ given per state (each finite and ≥ 0).
    Absolute([f64; 4]),
}

/// An additive disturbance force on the plant, unknown to the identifier:
/// d(t) = bias + amplitude · sin(frequency · t) per axis, in the nondimensional
/// force units of u (m ω₀² q₀), added to u in the plant only.
///
/// ```
/// use adaptid_mems::{study::Disturbance, PaperStudy};
/// let d = Disturbance { bias: [5.0, 0.0], amplitude: [0.0, 0.0], frequency: 0.0 };
/// let study = PaperStudy { disturbance: Some(d), t_end: 1.0, ..PaperStudy::default() };
/// assert!(study.run()?.samples.iter().all(|s| s.omega_hat.is_finite()));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Disturbance {
    /// Constant part, per axis (x, y).
    pub bias: [f64; 2],
    /// Amplitude of the sinusoidal part, per axis.
    pub amplitude: [f64; 2],
    /// Angular frequency of the sinusoidal part (rad per time unit).
    pub frequency: f64,
}

impl Disturbance {
    /// d(t).
    ///
    /// ```
    /// use adaptid_mems::study::Disturbance;
    /// let d = Disturbance { bias: [1.0, 0.0], amplitude: [0.0, 2.0], frequency: 1.0 };
    /// assert_eq!(d.force(0.0), [1.0, 0.0]);
    /// ```
    pub fn force(&self, t: f64) -> [f64; 2] {
        let s = (self.frequency * t).sin();
        [
            self.bias[0] + self.amplitude[0] * s,
            self.bias[1] + self.amplitude[1] * s,
        ]
    }

    fn check(&self) -> Result<(), Error> {
        let all = [
            self.bias[0],
            self.bias[1],
            self.amplitude[0],
            self.amplitude[1],
            self.frequency,
        ];
        match all.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(Error::NonFinite {
                name: "disturbance (bias x, bias y, amplitude x, amplitude y, frequency)",
                index,
            }),
            None => Ok(()),
        }
    }
}

/// Configuration of the paper's study.
///
/// (Array lengths are written as literals, not as [`STATES`]: rustc 1.95 has an
/// internal error on closures that capture a struct with a const-named array
/// length from another crate.)
///
/// The first four fields are the paper's scenario; the others default to it
/// (full-matrix estimate, P = p·I, no noise, no disturbance, constant Ω_z,
/// RK4 at `dt`).
///
/// ```
/// use adaptid_mems::PaperStudy;
/// let study = PaperStudy { t_end: 2.0, dt: 1e-4, ..PaperStudy::default() };
/// let result = study.run()?;
/// assert_eq!(result.statistics.steps, 20_000);
/// assert_eq!(result.samples.len(), 201); // one sample every 0.01
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperStudy {
    /// P = p_gain · I (unless [`p_diagonal`](Self::p_diagonal) is set).
    pub p_gain: f64,
    /// The horizon T (nondimensional time; one unit is 1 ms of real time).
    pub t_end: f64,
    /// The RK4 step.
    pub dt: f64,
    /// Interval between recorded samples.
    pub record_interval: f64,
    /// P = diag(p₁, p₂, p₃, p₄), replacing P = p_gain·I when set.
    pub p_diagonal: Option<[f64; 4]>,
    /// What the identifier estimates.
    pub parameterisation: StudyParameterisation,
    /// Measurement noise on x, fed to the identifier.
    pub noise: Option<MeasurementNoise>,
    /// A disturbance force on the plant.
    pub disturbance: Option<Disturbance>,
    /// A time-varying true rate Ω_z(t) (nondimensional units) replacing the
    /// paper's constant 0.1. Settle time and overshoot are then measured
    /// against the final value Ω_z(T).
    pub rate: Option<RateProfile>,
    /// The method of a noise-free run: RK4 at `dt` unless set.
    pub solver: StudySolver,
}

impl Default for PaperStudy {
    /// P = 100 I, T = 60, dt = 1e-4, a sample every 0.01, the paper's scenario.
    fn default() -> Self {
        Self {
            p_gain: DEFAULT_P_GAIN,
            t_end: 60.0,
            dt: 1e-4,
            record_interval: 0.01,
            p_diagonal: None,
            parameterisation: StudyParameterisation::FullMatrix,
            noise: None,
            disturbance: None,
            rate: None,
            solver: StudySolver::Rk4,
        }
    }
}

/// One recorded instant of the study: the columns of `trajectory.csv`.
///
/// ```
/// use adaptid_mems::PaperStudy;
/// let r = PaperStudy { t_end: 0.5, ..PaperStudy::default() }.run()?;
/// let first = &r.samples[0];
/// assert_eq!((first.t, first.eps, first.omega_true), (0.0, [0.0; 4], 0.1));
/// assert!((first.omega_hat - 0.09).abs() < 1e-15); // Â(0) = 0.9 A
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudySample {
    /// Time.
    pub t: f64,
    /// ε = x − x̂, the four estimation errors of Figure 3.
    pub eps: [f64; 4],
    /// Ω̂_z (Figure 4).
    pub omega_hat: f64,
    /// ω̂_x² (Figure 5).
    pub wx2_hat: f64,
    /// ω̂_y² (Figure 5).
    pub wy2_hat: f64,
    /// ω̂_xy (Figure 5).
    pub wxy_hat: f64,
    /// V = εᵀPε + θ̃ᵀθ̃ ((3.9) for the full matrix); NaN when the true θ varies in time.
    pub lyapunov: f64,
    /// The true Ω_z at this time.
    pub omega_true: f64,
}

/// The headline figures of a run: the keys of `summary.json`.
///
/// ```
/// use adaptid_mems::PaperStudy;
/// let s = PaperStudy { t_end: 1.0, ..PaperStudy::default() }.run()?.summary;
/// assert_eq!((s.p_gain, s.t_end, s.dt), (100.0, 1.0, 1e-4));
/// assert!(s.settle_time_2pct.is_none()); // far too short to settle
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Summary {
    /// The true Ω_z (at the final time, for a time-varying rate).
    pub omega_true: f64,
    /// Ω̂_z at the final time.
    pub omega_hat_final: f64,
    /// The time after which Ω̂_z stays within 2 % of Ω_z (`None` if it has not
    /// settled by the final time). Like the peak and the overshoot, read at
    /// every step, so it does not depend on `record_interval`.
    pub settle_time_2pct: Option<f64>,
    /// The largest Ω̂_z over the run.
    pub peak_omega_hat: f64,
    /// Overshoot (max Ω̂_z − Ω_z)/Ω_z over the steps at t > 0.
    pub overshoot: f64,
    /// max |Â − A| over all entries at the final time.
    pub max_abs_a_error: f64,
    /// max |εᵢ| at the final time.
    pub max_abs_eps_final: f64,
    /// The P gain p (P = p·I); see `p_diagonal` for the P actually used.
    pub p_gain: f64,
    /// The diagonal of the P used.
    pub p_diagonal: [f64; 4],
    /// What was estimated.
    pub parameterisation: StudyParameterisation,
    /// The horizon T.
    pub t_end: f64,
    /// The RK4 step.
    pub dt: f64,
}

/// Everything a run of the study produces.
///
/// ```
/// use adaptid_core::Termination;
/// use adaptid_mems::PaperStudy;
/// let r = PaperStudy { t_end: 1.0, ..PaperStudy::default() }.run()?;
/// assert_eq!(r.termination, Termination::Completed);
/// assert!((r.a_true[(1, 0)] + 355.3).abs() < 1e-12);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct StudyResult {
    /// The headline figures.
    pub summary: Summary,
    /// The recorded samples.
    pub samples: Vec<StudySample>,
    /// The true A (4.2) (at the final time, for a time-varying rate).
    pub a_true: Matrix4<f64>,
    /// The final estimate Â.
    pub a_hat: Matrix4<f64>,
    /// The final estimate of every physical parameter, read from Â or θ̂.
    pub parameters_hat: Nondimensional,
    /// Steps and right-hand-side evaluations.
    pub statistics: Statistics,
    /// Whether the run completed or diverged (then `samples` ends at the last finite state).
    pub termination: Termination,
}

/// Overshoot of a sampled estimate over its target: (max v − target)/target over
/// the samples with t > 0 (negative when the estimate stays below the target).
///
/// ```
/// use adaptid_mems::study::overshoot;
/// // t = 0 is left out: Â(0) is where the estimate starts, not where it swings to.
/// assert_eq!(overshoot([(0.0, 9.0), (1.0, 3.0), (2.0, 2.0)], 2.0), 0.5);
/// ```
pub fn overshoot<I: IntoIterator<Item = (f64, f64)>>(samples: I, target: f64) -> f64 {
    let peak = samples
        .into_iter()
        .filter(|&(t, _)| t > 0.0)
        .map(|(_, v)| v)
        .fold(f64::NEG_INFINITY, f64::max);
    (peak - target) / target
}

/// Ω̂ over every step of a run: what [`Summary`]'s settle time, peak and
/// overshoot are made of.
struct OmegaTracker {
    settling: Settling,
    /// The largest Ω̂, t = 0 included.
    peak: f64,
    /// The largest Ω̂ at t > 0, as [`overshoot`] takes it.
    peak_after_start: f64,
}

impl OmegaTracker {
    fn new(target: f64) -> Self {
        Self {
            settling: Settling::new(target, 0.02),
            peak: f64::NEG_INFINITY,
            peak_after_start: f64::NEG_INFINITY,
        }
    }

    fn push(&mut self, t: f64, omega_hat: f64) {
        self.settling.push(t, omega_hat);
        self.peak = self.peak.max(omega_hat);
        if t > 0.0 {
            self.peak_after_start = self.peak_after_start.max(omega_hat);
        }
    }
}

/// A physical-parameter error in the study's own terms.
fn core_error(e: PhysicalError) -> Error {
    match e {
        PhysicalError::NonFinite { name, .. } => Error::NonFinite { name, index: 0 },
        PhysicalError::NotPositive { name, value } => Error::NotPositive { name, value },
        // The study builds only the nondimensional plant, whose checks are the two above.
        _ => Error::NonFinite {
            name: "gyroscope parameters",
            index: 0,
        },
    }
}

/// What either integration loop hands back.
struct Run<Par, const P: usize> {
    statistics: Statistics,
    termination: Termination,
    final_x: Vector4<f64>,
    identifier: SeriesParallel<f64, Par, Lyapunov<f64, P>, STATES, INPUTS, P>,
}

impl PaperStudy {
    /// Runs the study.
    ///
    /// ```
    /// use adaptid_core::{Error, Termination};
    /// use adaptid_mems::PaperStudy;
    /// assert!(matches!(PaperStudy { dt: 0.0, ..PaperStudy::default() }.run(), Err(Error::NotPositive { .. })));
    /// // Too large a gain for the step ends the run on a fault (the step guard's
    /// // StepUnstable at a record, or a divergence between two records):
    /// // reported, not an error.
    /// let r = PaperStudy { p_gain: 1e8, t_end: 1.0, ..PaperStudy::default() }.run()?;
    /// assert!(matches!(r.termination, Termination::StepUnstable { .. } | Termination::Diverged { .. } | Termination::BoundExceeded { .. }));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a non-positive or non-finite `p_gain`, entry of
    /// `p_diagonal`, `t_end`, `dt`, `record_interval` or noise fraction;
    /// [`Error::NonFinite`] for a non-finite disturbance or rate profile;
    /// [`Error::StepUnstable`] for a `dt` beyond the stability limit at t = 0
    /// (noise-free; with noise the identifier splits a sample it cannot take
    /// in one step, and one beyond that is a termination). A run that exceeds
    /// the limit later, or diverges, is not an error: see
    /// [`StudyResult::termination`].
    pub fn run(&self) -> Result<StudyResult, Error> {
        self.run_loop(false, &mut |_| {})
    }

    /// [`run`](Self::run), calling `progress` with the time of each recorded
    /// sample as the run goes (once per record, not per step: often enough for
    /// a progress bar, at no cost to the integration).
    ///
    /// ```
    /// use adaptid_mems::PaperStudy;
    /// let mut last = 0.0;
    /// let r = PaperStudy { t_end: 0.5, ..PaperStudy::default() }.run_with_progress(&mut |t| last = t)?;
    /// assert_eq!((last, r.samples.len()), (0.5, 51));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`run`](Self::run).
    pub fn run_with_progress(&self, progress: &mut dyn FnMut(f64)) -> Result<StudyResult, Error> {
        self.run_loop(false, progress)
    }

    /// Runs with the simulator, or with the core's sampled-measurement loop
    /// when there is noise or `measured_loop` is set (noise-free then: the two
    /// agree to the first-order hold's interpolation error).
    fn run_loop(
        &self,
        measured_loop: bool,
        progress: &mut dyn FnMut(f64),
    ) -> Result<StudyResult, Error> {
        match self.parameterisation {
            StudyParameterisation::FullMatrix => self.run_with(
                measured_loop,
                progress,
                GyroFullMatrix::new(Nondimensional::input_matrix())?,
                |g: &Nondimensional| GyroFullMatrix::encode(&g.system_matrix()),
                |theta| rates::parameters(&GyroFullMatrix::decode(theta)),
            ),
            StudyParameterisation::Physical => self.run_with(
                measured_loop,
                progress,
                gyro_physical(),
                Nondimensional::physical_theta,
                Nondimensional::from_physical_theta,
            ),
        }
    }

    /// The Lyapunov weight P of this configuration.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a non-positive or non-finite gain.
    ///
    /// ```
    /// use adaptid_mems::PaperStudy;
    /// let s = PaperStudy { p_diagonal: Some([1.0, 2.0, 3.0, 4.0]), ..PaperStudy::default() };
    /// assert_eq!(s.weight()?[(3, 3)], 4.0);
    /// assert_eq!(PaperStudy::default().weight()?[(0, 0)], 100.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn weight(&self) -> Result<Matrix4<f64>, Error> {
        match self.p_diagonal {
            Some(d) => {
                for v in d {
                    ensure_positive("p_diagonal entry", v)?;
                }
                Ok(Matrix4::from_diagonal(&Vector4::from(d)))
            }
            None => {
                ensure_positive("p_gain", self.p_gain)?;
                Ok(self.p_gain * Matrix4::identity())
            }
        }
    }

    fn run_with<Par, const P: usize>(
        &self,
        measured_loop: bool,
        progress: &mut dyn FnMut(f64),
        parameterisation: Par,
        encode: impl Fn(&Nondimensional) -> SVector<f64, P>,
        decode: impl Fn(&SVector<f64, P>) -> Nondimensional,
    ) -> Result<StudyResult, Error>
    where
        Par: Parameterisation<
                f64,
                nalgebra::Const<STATES>,
                nalgebra::Const<INPUTS>,
                nalgebra::Const<P>,
            > + Clone,
    {
        let weight = self.weight()?;
        ensure_positive("t_end", self.t_end)?;
        ensure_positive("dt", self.dt)?;
        ensure_positive("record interval", self.record_interval)?;
        if let Some(MeasurementNoise {
            level: NoiseLevel::RmsFraction(fraction),
            ..
        }) = &self.noise
        {
            ensure_positive("noise fraction", *fraction)?;
        }
        if let Some(d) = &self.disturbance {
            d.check()?;
        }
        if self.solver != StudySolver::Rk4 && (measured_loop || self.noise.is_some()) {
            return Err(Error::Unsupported {
                name: "solver",
                reason: "the sampled loop (a run with noise) integrates with RK4 at dt",
            });
        }
        let gyro = Nondimensional::paper();
        let rate = self.rate.unwrap_or(RateProfile::Constant(gyro.omega_z));
        let ideal = IdealPlant::new(gyro, rate).map_err(core_error)?;
        let disturbance = self.disturbance;
        let plant = move |t: f64, x: &Vector4<f64>, u: &Vector2<f64>| match disturbance {
            Some(d) => {
                let f = d.force(t);
                ideal.derivative(t, x, &(u + Vector2::new(f[0], f[1])))
            }
            None => ideal.derivative(t, x, u),
        };
        let theta_start = encode(&ideal.parameters_at(0.0));
        // V needs a constant θ; with a varying rate it is not defined.
        let theta_true = match rate {
            RateProfile::Constant(_) => Some(theta_start),
            _ => None,
        };
        let identifier = SeriesParallel::builder(
            -20.0 * Matrix4::identity(),
            parameterisation.clone(),
            // Γ = I: exactly the paper's Ȧ̂ = Pεxᵀ for the full matrix.
            Lyapunov::new(AdaptationGain::scalar(1.0)?),
        )
        .p(weight)
        // Â(0) = 0.9 A for the full matrix; 0.9 of each physical parameter otherwise.
        .initial_estimate(theta_start * 0.9)
        .build()?;
        let excitation = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)]);

        // Settle time, peak and overshoot are kept from every step, not read
        // from the records, so that they do not depend on `record_interval`.
        let omega = rate.value(self.t_end);
        let mut tracker = OmegaTracker::new(omega);
        let track =
            |r: &Record<f64, STATES, INPUTS, P>| tracker.push(r.t, decode(&r.theta_hat).omega_z);
        let mut samples = Vec::new();
        let collect = |r: &Record<f64, STATES, INPUTS, P>| {
            let est = decode(&r.theta_hat);
            let eps = r.eps();
            samples.push(StudySample {
                t: r.t,
                eps: [eps[0], eps[1], eps[2], eps[3]],
                omega_hat: est.omega_z,
                wx2_hat: est.wx2,
                wy2_hat: est.wy2,
                wxy_hat: est.wxy,
                lyapunov: r.lyapunov.unwrap_or(f64::NAN),
                omega_true: rate.value(r.t),
            });
            progress(r.t);
        };
        let mut observers = (collect, Fired::new(Firing::EveryStep, track)?);
        let run = match self.noise {
            None if !measured_loop => {
                let mut sim = Simulation::new(plant, excitation, identifier)
                    .dt(self.dt)
                    .t_end(self.t_end)
                    .record_every(self.record_interval);
                if let Some(theta) = theta_true {
                    sim = sim.true_parameters(theta);
                }
                let outcome = match self.solver {
                    StudySolver::Rk4 => sim.run_observed(&mut observers)?,
                    StudySolver::Rodas4 { rtol, atol } => sim
                        .solver(Rodas4::new(rtol, atol))
                        .run_observed(&mut observers)?,
                };
                Run {
                    statistics: outcome.statistics,
                    termination: outcome.termination,
                    final_x: outcome.final_plant_state,
                    identifier: outcome.identifier,
                }
            }
            None => run_sampled(
                self,
                plant,
                excitation,
                identifier,
                NoNoise,
                theta_true,
                &mut observers,
            )?,
            Some(noise) => {
                let std = match noise.level {
                    NoiseLevel::RmsFraction(fraction) => {
                        plant_rms(&plant, &excitation, self.dt, self.t_end) * fraction
                    }
                    NoiseLevel::Absolute(std) => Vector4::from(std),
                };
                let noise = WhiteNoise::new(std, noise.seed)?;
                run_sampled(
                    self,
                    plant,
                    excitation,
                    identifier,
                    noise,
                    theta_true,
                    &mut observers,
                )?
            }
        };

        drop(observers);
        let (a_hat, _) = run.identifier.matrices();
        let parameters_hat = decode(run.identifier.estimate());
        let eps_final = run.final_x - run.identifier.state().x_hat;
        let a_true = ideal.parameters_at(self.t_end).system_matrix();
        let summary = Summary {
            omega_true: omega,
            omega_hat_final: parameters_hat.omega_z,
            settle_time_2pct: tracker.settling.settle_time(),
            peak_omega_hat: tracker.peak,
            overshoot: (tracker.peak_after_start - omega) / omega,
            max_abs_a_error: (a_hat - a_true).amax(),
            max_abs_eps_final: eps_final.amax(),
            p_gain: self.p_gain,
            p_diagonal: [
                weight[(0, 0)],
                weight[(1, 1)],
                weight[(2, 2)],
                weight[(3, 3)],
            ],
            parameterisation: self.parameterisation,
            t_end: self.t_end,
            dt: self.dt,
        };
        Ok(StudyResult {
            summary,
            samples,
            a_true,
            a_hat,
            parameters_hat,
            statistics: run.statistics,
            termination: run.termination,
        })
    }
}

/// The study on sampled data: the core's one sampled-measurement loop
/// ([`SampledSimulation`]) with `noise` on the samples, on the study's grid and
/// records.
fn run_sampled<Par, Nz, O, const P: usize>(
    study: &PaperStudy,
    plant: impl Plant<f64, nalgebra::Const<STATES>, nalgebra::Const<INPUTS>>,
    excitation: impl Excitation<f64, nalgebra::Const<INPUTS>>,
    identifier: SeriesParallel<f64, Par, Lyapunov<f64, P>, STATES, INPUTS, P>,
    noise: Nz,
    theta: Option<SVector<f64, P>>,
    observer: &mut O,
) -> Result<Run<Par, P>, Error>
where
    Par:
        Parameterisation<f64, nalgebra::Const<STATES>, nalgebra::Const<INPUTS>, nalgebra::Const<P>>,
    Nz: adaptid_core::noise::MeasurementNoise<f64, nalgebra::Const<STATES>>,
    O: Observer<f64, nalgebra::Const<STATES>, nalgebra::Const<INPUTS>, nalgebra::Const<P>>,
{
    let mut sim = SampledSimulation::new(plant, excitation, identifier)
        .noise(noise)
        .dt(study.dt)
        .t_end(study.t_end)
        .record_every(study.record_interval);
    if let Some(theta) = theta {
        sim = sim.true_parameters(theta);
    }
    let outcome = sim.run_observed(observer)?;
    Ok(Run {
        statistics: outcome.statistics,
        termination: outcome.termination,
        final_x: outcome.final_plant_state,
        identifier: outcome.identifier,
    })
}

/// The RMS of each state of the plant alone over every step of [0, T] (RK4 at
/// dt from x(0) = 0), the reference for [`MeasurementNoise::fraction`]. A state
/// that becomes non-finite stops the sum at the last finite step.
fn plant_rms(
    plant: &impl Plant<f64, nalgebra::Const<STATES>, nalgebra::Const<INPUTS>>,
    excitation: &impl Excitation<f64, nalgebra::Const<INPUTS>>,
    dt: f64,
    t_end: f64,
) -> Vector4<f64> {
    let grid = Grid::new(dt, t_end);
    let mut x = Vector4::zeros();
    let mut sum_sq = Vector4::zeros();
    let mut count = 1.0; // x(0) = 0 contributes a zero term
    for k in 0..grid.steps() {
        let (t, t_next) = (grid.time(k), grid.time(k + 1));
        let next = Rk4.step(
            &mut |t, x: &Vector4<f64>| plant.derivative(t, x, &excitation.input(t)),
            t,
            &x,
            t_next - t,
        );
        if !next.all_finite() {
            break;
        }
        x = next;
        sum_sq += x.component_mul(&x);
        count += 1.0;
    }
    (sum_sq / count).map(f64::sqrt)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest relative difference between the samples of two runs, over
    /// Ω̂, ω̂_x², ε and V.
    fn max_difference(a: &StudyResult, b: &StudyResult) -> f64 {
        assert_eq!(a.samples.len(), b.samples.len());
        let mut worst: f64 = 0.0;
        for (x, y) in a.samples.iter().zip(&b.samples) {
            assert_eq!(x.t, y.t);
            let mut gap = |p: f64, q: f64| worst = worst.max((p - q).abs() / p.abs().max(1.0));
            gap(x.omega_hat, y.omega_hat);
            gap(x.wx2_hat, y.wx2_hat);
            gap(x.lyapunov, y.lyapunov);
            x.eps.iter().zip(&y.eps).for_each(|(p, q)| gap(*p, *q));
        }
        worst
    }

    /// The sampled loop with zero noise is the simulator's run but for what the
    /// identifier sees between two samples: the samples interpolated linearly
    /// (first-order hold) instead of the plant's RK4 stages. That is an error of
    /// dt²/8·|ẍ| inside each step, a second-order difference: measured at
    /// dt = 1e-4 and 2e-4 it must grow by 2² = 4 (±0.5 for higher-order terms)
    /// when dt doubles, and at the study's dt = 1e-4 its size (measured:
    /// 7.0e-6 of each value's size for the full matrix, 2.7e-5 for the physical form) bounds the tolerance, 1e-4. Same grid,
    /// same steps and plant evaluations; for both parameterisations.
    #[test]
    fn measured_loop_without_noise_matches_the_simulator() {
        for parameterisation in [
            StudyParameterisation::FullMatrix,
            StudyParameterisation::Physical,
        ] {
            let study = |dt: f64| PaperStudy {
                t_end: 3.0,
                dt,
                parameterisation,
                disturbance: Some(Disturbance {
                    bias: [1.0, -2.0],
                    amplitude: [3.0, 0.5],
                    frequency: 7.0,
                }),
                ..PaperStudy::default()
            };
            let gap = |dt: f64| {
                let a = study(dt).run_loop(false, &mut |_| {}).unwrap();
                let b = study(dt).run_loop(true, &mut |_| {}).unwrap();
                assert_eq!(a.statistics, b.statistics);
                assert_eq!(
                    (a.termination, b.termination),
                    (Termination::Completed, Termination::Completed)
                );
                max_difference(&a, &b)
            };
            let (fine, coarse) = (gap(1e-4), gap(2e-4));
            assert!(
                fine > 0.0 && fine < 1e-4,
                "difference {fine:e} at dt = 1e-4"
            );
            let ratio = coarse / fine;
            assert!(
                (3.5..=4.5).contains(&ratio),
                "ratio {ratio} (fine {fine:e}, coarse {coarse:e})"
            );
        }
    }
}
