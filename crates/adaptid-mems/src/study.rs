//! The paper's simulation study (Section 4) as a reusable run.
//!
//! The scenario: the nondimensional gyroscope with the rounded values of
//! Section 4 (matrix (4.2)), A_m = −20 I, Â(0) = 0.9 A, x(0) = x̂(0) = 0,
//! u = (400 sin 2t, 400 sin 10t), the unnormalised law Ȧ̂ = Pεxᵀ (3.6) with
//! P = p·I, integrated with RK4. The paper does not give P; with A_m = −20 I any
//! P = Pᵀ > 0 gives Q = 40 P > 0.

use adaptid_core::metrics::settle_time;
use adaptid_core::{
    AdaptationGain, Error, Lyapunov, PerChannel, Record, SeriesParallel, Simulation, Sinusoid,
    Statistics, Termination,
};
use nalgebra::Matrix4;

use crate::{rates, GyroFullMatrix, Nondimensional, FULL_MATRIX_PARAMETERS, INPUTS, STATES};

/// The default P gain, P = 100·I: with it the estimates settle well inside the
/// default horizon (theory §6 reports about 30 time units to a 2 % band).
pub const DEFAULT_P_GAIN: f64 = 100.0;

/// Configuration of the paper's study.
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
    /// P = p_gain · I.
    pub p_gain: f64,
    /// The horizon T (nondimensional time; one unit is 1 ms of real time).
    pub t_end: f64,
    /// The RK4 step.
    pub dt: f64,
    /// Interval between recorded samples.
    pub record_interval: f64,
}

impl Default for PaperStudy {
    /// P = 100 I, T = 60, dt = 1e-4, a sample every 0.01.
    fn default() -> Self {
        Self {
            p_gain: DEFAULT_P_GAIN,
            t_end: 60.0,
            dt: 1e-4,
            record_interval: 0.01,
        }
    }
}

/// One recorded instant of the study: the columns of `trajectory.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudySample {
    /// Time.
    pub t: f64,
    /// ε = x − x̂, the four estimation errors of Figure 3.
    pub eps: [f64; STATES],
    /// Ω̂_z (Figure 4).
    pub omega_hat: f64,
    /// ω̂_x² (Figure 5).
    pub wx2_hat: f64,
    /// ω̂_y² (Figure 5).
    pub wy2_hat: f64,
    /// ω̂_xy (Figure 5).
    pub wxy_hat: f64,
    /// V = εᵀPε + tr(ÃᵀÃ) of (3.9).
    pub lyapunov: f64,
}

/// The headline figures of a run: the keys of `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Summary {
    /// The true Ω_z.
    pub omega_true: f64,
    /// Ω̂_z at the final time.
    pub omega_hat_final: f64,
    /// The time after which Ω̂_z stays within 2 % of Ω_z (`None` if it never settles).
    pub settle_time_2pct: Option<f64>,
    /// The largest Ω̂_z over the run.
    pub peak_omega_hat: f64,
    /// max |Â − A| over all entries at the final time.
    pub max_abs_a_error: f64,
    /// max |εᵢ| at the final time.
    pub max_abs_eps_final: f64,
    /// The P gain p (P = p·I).
    pub p_gain: f64,
    /// The horizon T.
    pub t_end: f64,
    /// The RK4 step.
    pub dt: f64,
}

/// Everything a run of the study produces.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyResult {
    /// The headline figures.
    pub summary: Summary,
    /// The recorded samples.
    pub samples: Vec<StudySample>,
    /// The true A (4.2).
    pub a_true: Matrix4<f64>,
    /// The final estimate Â.
    pub a_hat: Matrix4<f64>,
    /// Steps and right-hand-side evaluations.
    pub statistics: Statistics,
    /// Whether the run completed or diverged (then `samples` ends at the last finite state).
    pub termination: Termination,
}

impl PaperStudy {
    /// Runs the study.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a non-positive or non-finite `p_gain`, `t_end`,
    /// `dt` or `record_interval`. A run that diverges (too large a step for the
    /// gain) is not an error: see [`StudyResult::termination`].
    pub fn run(&self) -> Result<StudyResult, Error> {
        adaptid_core::lyapunov::ensure_positive("p_gain", self.p_gain)?;
        let gyro = Nondimensional::paper();
        let a = gyro.system_matrix();
        let b = Nondimensional::input_matrix();
        let plant = gyro.plant()?;
        let parameterisation = GyroFullMatrix::new(b)?;
        let theta = GyroFullMatrix::encode(&a);
        let identifier = SeriesParallel::builder(
            -20.0 * Matrix4::identity(),
            parameterisation,
            // Γ = I: exactly the paper's Ȧ̂ = Pεxᵀ.
            Lyapunov::new(AdaptationGain::scalar(1.0)?),
        )
        .p(self.p_gain * Matrix4::identity())
        .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
        .build()?;
        let excitation = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)]);

        let mut samples = Vec::new();
        let mut collect = |r: &Record<f64, STATES, INPUTS, FULL_MATRIX_PARAMETERS>| {
            let a_hat = GyroFullMatrix::decode(&r.theta_hat);
            let eps = r.eps();
            samples.push(StudySample {
                t: r.t,
                eps: [eps[0], eps[1], eps[2], eps[3]],
                omega_hat: rates::omega_z(&a_hat),
                wx2_hat: rates::wx2(&a_hat),
                wy2_hat: rates::wy2(&a_hat),
                wxy_hat: rates::wxy(&a_hat),
                lyapunov: r.lyapunov.unwrap_or(f64::NAN),
            });
        };
        let outcome = Simulation::new(plant, excitation, identifier)
            .dt(self.dt)
            .t_end(self.t_end)
            .record_every(self.record_interval)
            .true_parameters(theta)
            .run_observed(&mut collect)?;

        let a_hat = outcome.identifier.matrices().0;
        let eps_final = outcome.final_plant_state - outcome.identifier.state().x_hat;
        let omega = gyro.omega_z;
        let series = || samples.iter().map(|s| (s.t, s.omega_hat));
        let summary = Summary {
            omega_true: omega,
            omega_hat_final: rates::omega_z(&a_hat),
            settle_time_2pct: settle_time(series(), omega, 0.02),
            peak_omega_hat: samples
                .iter()
                .map(|s| s.omega_hat)
                .fold(f64::NEG_INFINITY, f64::max),
            max_abs_a_error: (a_hat - a).amax(),
            max_abs_eps_final: eps_final.amax(),
            p_gain: self.p_gain,
            t_end: self.t_end,
            dt: self.dt,
        };
        Ok(StudyResult {
            summary,
            samples,
            a_true: a,
            a_hat,
            statistics: outcome.statistics,
            termination: outcome.termination,
        })
    }
}
