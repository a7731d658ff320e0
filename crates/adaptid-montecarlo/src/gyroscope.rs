//! The gyroscope identification as a Monte Carlo scenario.
//!
//! Each run draws a plant, an initial estimate and a noise sequence from its own
//! generator, then identifies A online with the paper's identifier:
//!
//! - **plant**: the paper's nondimensional gyroscope (Section 4) with the
//!   fabrication-defect terms ω_xy and d_xy each scaled by 1 + U(−s, s),
//!   s = [`coupling_spread`](GyroscopeScenario::coupling_spread), and Ω_z by
//!   1 + U(−r, r), r = [`rate_spread`](GyroscopeScenario::rate_spread);
//!   or, with a [`physical`](GyroscopeScenario::physical) study, an SI
//!   gyroscope drawn from it first ([`crate::physical`]), nondimensionalised by
//!   the crate's one map, then the two spreads above on top;
//! - **initial estimate**: Â(0)ᵢⱼ = 0.9·A_nomᵢⱼ·(1 + U(−e, e)) entry by entry,
//!   e = [`estimate_spread`](GyroscopeScenario::estimate_spread), A_nom the
//!   nominal (4.2): the paper's Â(0) = 0.9 A, made uncertain;
//! - **measurements**: x(t_k) + σ·n_k, n_k ~ N(0, I) independent per component
//!   and sample, σ = [`noise_std`](GyroscopeScenario::noise_std), from the
//!   core's [noise stream](adaptid_core::noise#the-noise-stream) of a seed the
//!   run draws from its generator (or [`noise_seed`](GyroscopeScenario::noise_seed)).
//!
//! The run is the core's one sampled-measurement loop,
//! [`SampledSimulation`]: the plant
//! is integrated with RK4 at step dt; the identifier (A_m = −20 I, P = p·I,
//! law Ȧ̂ = Pεxᵀ (3.6)) is advanced sample by sample with
//! [`SeriesParallel::update_interpolated`] on the noisy samples, as it would be
//! on hardware. With the spreads at 0 a run is the paper's study with absolute
//! noise, bit for bit (`PaperStudy` with `MeasurementNoise::absolute`), and
//! `adaptid simulate` of the same scenario. A run reports the settle time of Ω̂ (2 % band around its own
//! Ω_z, read at every sample, so to within dt) and the final errors, with what tells whether the run identified A at all:
//! the regressor Gram matrix of its samples and how much Â still moved over
//! the last tenth of the run.

use adaptid_core::batch::{lane_of, BatchIdentifier, BatchSampled, LaneOutcome, Lanes};
use adaptid_core::metrics::Settling;
use adaptid_core::noise::WhiteNoise;
use adaptid_core::sampled::{Sample, SampledSimulation};
use adaptid_core::{
    AdaptationGain, LinearPlant, Lyapunov, NoObserver, PerChannel, SeriesParallel, Sinusoid,
};
use adaptid_mems::{rates, GyroFullMatrix, Nondimensional, Physical, INPUTS, STATES};
use nalgebra::{Matrix4, SMatrix, Vector4};
use rand::{RngExt, SeedableRng};

use crate::physical::PhysicalStudy;
use crate::{Distribution, MonteCarlo, MonteCarloError, RunRng};

/// Ω̂ = (`Â[1][3]` − `Â[3][1]`)/4 of θ̂ = vec Â (row-major).
fn omega_of(theta_hat: &nalgebra::SVector<f64, 16>) -> f64 {
    rates::omega_z(&GyroFullMatrix::decode(theta_hat))
}

/// How many runs [`GyroscopeScenario::run_chunk`] advances together: four
/// lanes of `f64`, one AVX register (two SSE2 registers on a CPU without
/// AVX), and few enough that the per-lane
/// state of the loop stays in registers and L1.
///
/// ```
/// assert_eq!(adaptid_montecarlo::gyroscope::LANES, 4);
/// ```
pub const LANES: usize = 4;

/// The input of every run: 400 sin 2t and 400 sin 10t on the two forces.
fn input() -> PerChannel<Sinusoid<f64>, 2> {
    PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)])
}

/// One run's draws and what is built from them.
struct Setup {
    plant_params: Nondimensional,
    physical: Option<Physical>,
    plant: LinearPlant<f64, STATES, INPUTS>,
    identifier: BatchIdentifier<STATES, INPUTS, 16>,
    noise: WhiteNoise<f64, nalgebra::Const<STATES>>,
}

/// Settings of the gyroscope Monte Carlo scenario (module docs).
///
/// ```
/// use adaptid_montecarlo::gyroscope::GyroscopeScenario;
/// use adaptid_montecarlo::run_rng;
/// let scenario = GyroscopeScenario { t_end: 20.0, ..GyroscopeScenario::default() };
/// let run = scenario.run(0, &mut run_rng(42, 0))?;
/// // by t = 20 at P = 300·I, Ω̂ is within a few per cent of this plant's own Ω
/// assert!(run.omega_error.abs() < 0.1);
/// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroscopeScenario {
    /// The nominal plant (the paper's rounded values by default).
    pub nominal: Nondimensional,
    /// Relative half-width s of the uniform spread on ω_xy and d_xy.
    pub coupling_spread: f64,
    /// Relative half-width of the uniform spread on Ω_z.
    pub rate_spread: f64,
    /// Relative half-width e of the uniform spread on each entry of Â(0).
    pub estimate_spread: f64,
    /// Standard deviation σ of the measurement noise on each state.
    pub noise_std: f64,
    /// P = p·I.
    pub p_gain: f64,
    /// The horizon T.
    pub t_end: f64,
    /// The sample interval and RK4 step dt (the settle time is read at every sample).
    pub dt: f64,
    /// Relative band for the settle time.
    pub settle_band: f64,
    /// The seed of the measurement noise; `None` (the default): drawn from the
    /// run's generator, after the spreads, so each (seed, index) has its own
    /// noise. Set, every run has the noise of this seed: the hook to compare a
    /// run with the paper's study or `adaptid simulate` on the same noise.
    pub noise_seed: Option<u64>,
    /// Spreads on the SI parameters: each run draws its gyroscope from this
    /// study, and `nominal` must be the study's nominal model (as
    /// [`of_physical`](Self::of_physical) sets it). `None` (the default): the
    /// plant is `nominal` with the two relative spreads above.
    pub physical: Option<PhysicalStudy>,
}

impl Default for GyroscopeScenario {
    /// ±10 % on ω_xy and d_xy and on each entry of Â(0), Ω_z fixed, σ = 1e-5
    /// (10 pm against oscillations of about 1 µm), P = 300·I, T = 40, dt = 1e-3,
    /// a 2 % band.
    ///
    /// The unnormalised law feeds the noise straight into Ȧ̂ = Pεxᵀ, so Ω̂
    /// fluctuates in proportion to p·σ: at σ = 1e-5 the final error is of order
    /// 1e-3 of Ω, at σ = 1e-4 of order 1e-2, and Ω̂ no longer stays in a 2 % band.
    fn default() -> Self {
        Self {
            nominal: Nondimensional::paper(),
            coupling_spread: 0.1,
            rate_spread: 0.0,
            estimate_spread: 0.1,
            noise_std: 1e-5,
            p_gain: 300.0,
            t_end: 40.0,
            dt: 1e-3,
            settle_band: 0.02,
            noise_seed: None,
            physical: None,
        }
    }
}

/// What one run of [`GyroscopeScenario`] found.
///
/// ```
/// use adaptid_montecarlo::{gyroscope::GyroscopeScenario, run_rng};
/// let scenario = GyroscopeScenario { t_end: 5.0, ..GyroscopeScenario::default() };
/// let run = scenario.run(0, &mut run_rng(1, 0))?;
/// // The drawn plant has its defect terms within ±10 % of the nominal ones.
/// assert!((run.plant.wxy / scenario.nominal.wxy - 1.0).abs() <= 0.1);
/// assert_eq!(run.plant.omega_z, scenario.nominal.omega_z); // rate_spread = 0
/// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroscopeRun {
    /// The plant this run drew.
    pub plant: Nondimensional,
    /// When Ω̂ entered the band for good; `None` if it was outside at T.
    pub settle_time: Option<f64>,
    /// Ω̂ at T.
    pub omega_hat: f64,
    /// (Ω̂ − Ω_z)/Ω_z at T.
    pub omega_error: f64,
    /// max |Â − A| / max |A| at T.
    pub a_error: f64,
    /// Â at T.
    pub a_hat: Matrix4<f64>,
    /// Â(T) − Â(t₉₀), t₉₀ the first sample at or after 0.9·T: what the
    /// estimate still moved over the last tenth of the run.
    pub late_change: Matrix4<f64>,
    /// X = Σₖ x̃ₖx̃ₖᵀ·(tₖ − tₖ₋₁) over the measured samples x̃ₖ after the first
    /// (as `adaptid simulate` sums its Gram matrix). The regressor of
    /// θ = vec Â (row-major) is Φ = I₄ ⊗ x̃ᵀ, so its Gram matrix
    /// G = Σ ΦᵀΦ·dt is I₄ ⊗ X ([`regressor_gram`](Self::regressor_gram)): each
    /// eigenvalue of X is one of G, four times over, and a small one leaves the
    /// same combination of states unidentified in every row of A.
    pub state_gram: Matrix4<f64>,
    /// The SI gyroscope this run drew, with a [`physical`](GyroscopeScenario::physical) study.
    pub physical: Option<Physical>,
}

impl GyroscopeRun {
    /// G = I₄ ⊗ X = Σ ΦᵀΦ·dt, the Gram matrix of the regressor of θ = vec Â
    /// (row-major, as [`GyroFullMatrix::encode`]).
    ///
    /// ```
    /// use adaptid_montecarlo::{gyroscope::GyroscopeScenario, run_rng};
    /// let scenario = GyroscopeScenario { t_end: 2.0, ..GyroscopeScenario::default() };
    /// let run = scenario.run(0, &mut run_rng(5, 0))?;
    /// let g = run.regressor_gram();
    /// // block (1, 1) is X and the off-diagonal blocks are zero
    /// assert_eq!(g.fixed_view::<4, 4>(4, 4), run.state_gram);
    /// assert_eq!(g.fixed_view::<4, 4>(0, 4).amax(), 0.0);
    /// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
    /// ```
    pub fn regressor_gram(&self) -> SMatrix<f64, 16, 16> {
        SMatrix::from_fn(|r, c| {
            if r / 4 == c / 4 {
                self.state_gram[(r % 4, c % 4)]
            } else {
                0.0
            }
        })
    }

    /// cond G = λ_max/λ_min of X (G = I₄ ⊗ X has the same eigenvalues), +∞
    /// when X is singular: how unevenly the run excited the directions of A.
    ///
    /// ```
    /// use adaptid_montecarlo::{gyroscope::GyroscopeScenario, run_rng};
    /// let scenario = GyroscopeScenario { t_end: 5.0, ..GyroscopeScenario::default() };
    /// let run = scenario.run(0, &mut run_rng(5, 0))?;
    /// // two sinusoids drive all four states: every direction is excited
    /// assert!(run.gram_condition().is_finite() && run.gram_condition() >= 1.0);
    /// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
    /// ```
    pub fn gram_condition(&self) -> f64 {
        let x = (self.state_gram + self.state_gram.transpose()) * 0.5;
        let eig = x.symmetric_eigenvalues();
        let (lo, hi) = (eig.min(), eig.max());
        if lo > 0.0 {
            hi / lo
        } else {
            f64::INFINITY
        }
    }
}

/// The distributions over a batch of [`GyroscopeRun`]s.
///
/// ```
/// use adaptid_montecarlo::{gyroscope::GyroscopeScenario, MonteCarlo, Progress};
/// let scenario = GyroscopeScenario { t_end: 2.0, ..GyroscopeScenario::default() };
/// let (runs, summary) = scenario.run_batch(&MonteCarlo::new(4, 3).progress(Progress::Hidden))?;
/// assert_eq!((runs.len(), summary.runs, summary.failed), (4, 4, 0));
/// assert!(summary.omega_error.min <= summary.omega_error.max);
/// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroscopeSummary {
    /// Runs in the batch.
    pub runs: usize,
    /// Runs that failed (an identifier that diverged).
    pub failed: usize,
    /// Runs whose Ω̂ had not settled at T.
    pub unsettled: usize,
    /// Settle times of the successful runs, +∞ for those that never settled.
    pub settle_time: Distribution,
    /// |Ω̂ − Ω_z|/Ω_z at T of the successful runs.
    pub omega_error: Distribution,
    /// max |Â − A| / max |A| at T of the successful runs.
    pub a_error: Distribution,
    /// [`GyroscopeRun::gram_condition`] of the successful runs.
    pub gram_condition: Distribution,
}

impl GyroscopeScenario {
    /// The default settings over the SI study `study`: `nominal` its nominal
    /// model, and no relative spread of the couplings or of Ω_z (the study
    /// spreads what it spreads).
    ///
    /// ```
    /// use adaptid_montecarlo::gyroscope::GyroscopeScenario;
    /// use adaptid_montecarlo::physical::{ParameterSpread, PhysicalParameter, PhysicalStudy, Shape};
    /// use adaptid_montecarlo::run_rng;
    /// let mut study = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
    /// study.set(PhysicalParameter::KYy, ParameterSpread { shape: Shape::Normal, relative: true, width: 0.01 });
    /// let scenario = GyroscopeScenario { t_end: 2.0, ..GyroscopeScenario::of_physical(study)? };
    /// let run = scenario.run(0, &mut run_rng(1, 0))?;
    /// let drawn = run.physical.unwrap();
    /// // the run's model is the nondimensionalisation of its drawn gyroscope
    /// assert_eq!(run.plant, drawn.nondimensionalise(&study.scales)?);
    /// assert_ne!(drawn.k_yy, 95.92);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// [`MonteCarloError::NominalPhysical`] if the nominal gyroscope is not physical.
    pub fn of_physical(study: PhysicalStudy) -> Result<Self, MonteCarloError> {
        Ok(Self {
            nominal: study
                .nominal_model()
                .map_err(MonteCarloError::NominalPhysical)?,
            coupling_spread: 0.0,
            rate_spread: 0.0,
            physical: Some(study),
            ..Self::default()
        })
    }

    /// Checks the settings.
    ///
    /// ```
    /// use adaptid_montecarlo::{gyroscope::GyroscopeScenario, MonteCarloError};
    /// assert!(GyroscopeScenario::default().validate().is_ok());
    /// let bad = GyroscopeScenario { coupling_spread: 1.5, ..GyroscopeScenario::default() };
    /// assert!(matches!(bad.validate(), Err(MonteCarloError::OutOfRange { name: "coupling_spread", .. })));
    /// ```
    ///
    /// # Errors
    /// [`MonteCarloError::OutOfRange`] for a spread outside [0, 1), a negative
    /// or non-finite noise level, a band outside (0, 1); a non-positive gain,
    /// horizon or step is an
    /// [`adaptid_core::Error::NotPositive`].
    pub fn validate(&self) -> Result<(), MonteCarloError> {
        for (name, value) in [
            ("coupling_spread", self.coupling_spread),
            ("rate_spread", self.rate_spread),
            ("estimate_spread", self.estimate_spread),
        ] {
            if !(0.0..1.0).contains(&value) {
                return Err(MonteCarloError::OutOfRange {
                    name,
                    value,
                    expected: "a relative spread in [0, 1)",
                });
            }
        }
        if !(self.noise_std.is_finite() && self.noise_std >= 0.0) {
            return Err(MonteCarloError::OutOfRange {
                name: "noise_std",
                value: self.noise_std,
                expected: "finite and ≥ 0",
            });
        }
        if !(self.settle_band > 0.0 && self.settle_band < 1.0) {
            return Err(MonteCarloError::OutOfRange {
                name: "settle_band",
                value: self.settle_band,
                expected: "a relative band in (0, 1)",
            });
        }
        use adaptid_core::check::ensure_positive;
        ensure_positive("p_gain", self.p_gain)?;
        ensure_positive("t_end", self.t_end)?;
        ensure_positive("dt", self.dt)?;
        if let Some(study) = &self.physical {
            study.validate()?;
        }
        Ok(())
    }

    /// One identification, drawing everything random from `rng`: first the
    /// SI gyroscope of the [`physical`](Self::physical) study (if any), then
    /// the relative spreads, Â(0) and the noise seed. `index` names the run in
    /// an error (and makes `run` fit [`MonteCarlo::run`] directly).
    ///
    /// ```
    /// use adaptid_montecarlo::{gyroscope::GyroscopeScenario, run_rng};
    /// let scenario = GyroscopeScenario { t_end: 2.0, ..GyroscopeScenario::default() };
    /// // The same (seed, index) draws the same run.
    /// let (a, b) = (scenario.run(0, &mut run_rng(9, 4))?, scenario.run(0, &mut run_rng(9, 4))?);
    /// assert_eq!(a, b);
    /// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
    /// ```
    ///
    /// # Errors
    /// As for [`validate`](Self::validate); [`MonteCarloError::DrawnPhysical`]
    /// naming the run if the drawn SI gyroscope is not physical;
    /// [`adaptid_core::Error::Diverged`] (wrapped) if the identifier's state
    /// became non-finite.
    pub fn run(&self, index: usize, rng: &mut RunRng) -> Result<GyroscopeRun, MonteCarloError> {
        self.validate()?;
        let setup = self.setup(index, rng)?;
        let mut settling = self.settling(&setup.plant_params);
        let mut state_gram = Matrix4::zeros();
        // Â at the first sample at or after 0.9·T (the grid's last step may be
        // shorter than dt, so the index is found by time, not as 0.9·K).
        let late_time = 0.9 * self.t_end;
        let mut a_late = None;
        let mut previous: Option<f64> = None;
        let mut on_sample = |s: &Sample<
            f64,
            nalgebra::Const<STATES>,
            nalgebra::Const<INPUTS>,
            nalgebra::Const<16>,
        >| {
            // As `simulate` sums G: the samples after the first, each weighted
            // by the interval that led to it.
            if let Some(t0) = previous {
                state_gram += s.measured * s.measured.transpose() * (s.t - t0);
            }
            previous = Some(s.t);
            settling.push(s.t, omega_of(&s.theta_hat));
            if a_late.is_none() && s.t >= late_time {
                a_late = Some(GyroFullMatrix::decode(&s.theta_hat));
            }
        };
        let outcome = SampledSimulation::new(setup.plant, input(), setup.identifier)
            .noise(setup.noise)
            .dt(self.dt)
            .t_end(self.t_end)
            .run_with_samples(&mut NoObserver, &mut on_sample)?;
        if let Some(fault) = outcome.fault {
            return Err(fault.into());
        }
        let a_hat = outcome.identifier.matrices().0;
        Ok(self.finish(
            setup.plant_params,
            setup.physical,
            settling.settle_time(),
            state_gram,
            a_late,
            a_hat,
        ))
    }

    /// [`LANES`] runs at a time: the runs of indices `first, first + 1, …`
    /// with the generators `rngs` (one per run, at most [`LANES`]), each
    /// exactly what [`run`](Self::run) gives it, advanced together by the
    /// core's batched loop ([`adaptid_core::batch`]): the input is computed
    /// once for all of them and the arithmetic of the four runs goes lane by
    /// lane. A run the batched loop cannot finish as its scalar run would
    /// (its identifier's update would be split into sub-steps, or it faults)
    /// is run again on the scalar path, so its result or error is the
    /// scalar one; a chunk of fewer runs fills its spare lanes with copies.
    ///
    /// ```
    /// use adaptid_montecarlo::{gyroscope::GyroscopeScenario, run_rng};
    /// let scenario = GyroscopeScenario { t_end: 2.0, ..GyroscopeScenario::default() };
    /// let mut rngs: Vec<_> = (7..10).map(|i| run_rng(5, i)).collect();
    /// let batched = scenario.run_chunk(7, &mut rngs);
    /// for (i, run) in (7..10).zip(batched) {
    ///     assert_eq!(run, scenario.run(i, &mut run_rng(5, i)));
    /// }
    /// ```
    ///
    /// # Panics
    /// If `rngs` holds more than [`LANES`] generators.
    pub fn run_chunk(
        &self,
        first: usize,
        rngs: &mut [RunRng],
    ) -> Vec<Result<GyroscopeRun, MonteCarloError>> {
        self.chunk(first, rngs).0
    }

    /// [`run_chunk`](Self::run_chunk), and how many runs went back to the
    /// scalar path after their setup.
    fn chunk(
        &self,
        first: usize,
        rngs: &mut [RunRng],
    ) -> (Vec<Result<GyroscopeRun, MonteCarloError>>, usize) {
        assert!(rngs.len() <= LANES, "at most {LANES} runs per chunk");
        if let Err(e) = self.validate() {
            return (rngs.iter().map(|_| Err(e.clone())).collect(), 0);
        }
        // Each run's generator as it was before its draws, for the scalar path.
        let positions: Vec<([u8; 32], u64, u128)> = rngs
            .iter()
            .map(|r| (r.get_seed(), r.get_stream(), r.get_word_pos()))
            .collect();
        let fresh = |l: usize| {
            let (seed, stream, word) = positions[l];
            let mut rng = RunRng::from_seed(seed);
            rng.set_stream(stream);
            rng.set_word_pos(word);
            rng
        };
        let setups: Vec<Result<Setup, MonteCarloError>> = rngs
            .iter_mut()
            .enumerate()
            .map(|(l, rng)| self.setup(first + l, rng))
            .collect();
        let scalar = |l: usize| self.run(first + l, &mut fresh(l));
        let ready: Vec<usize> = (0..setups.len()).filter(|&l| setups[l].is_ok()).collect();
        let Some(&filler) = ready.first() else {
            // No run could be set up: their errors are the scalar ones.
            let errors = setups.into_iter().map(|s| s.map(|_| unreachable!()));
            return (errors.collect(), 0);
        };
        // Lane l runs chunk member lanes[l]; spare lanes repeat a ready one.
        let lanes: [usize; LANES] =
            std::array::from_fn(|l| if l < ready.len() { ready[l] } else { filler });
        let setup_of = |l: usize| match &setups[lanes[l]] {
            Ok(setup) => setup,
            Err(_) => unreachable!("lanes hold ready runs"),
        };
        let batch = BatchSampled::new(
            std::array::from_fn(|l| setup_of(l).plant.clone()),
            input(),
            std::array::from_fn(|l| setup_of(l).identifier.clone()),
            std::array::from_fn(|l| setup_of(l).noise.clone()),
        );
        let Ok(batch) = batch else {
            return ((0..rngs.len()).map(scalar).collect(), ready.len());
        };
        let late_time = 0.9 * self.t_end;
        let mut settling: [Settling; LANES] =
            std::array::from_fn(|l| self.settling(&setup_of(l).plant_params));
        let mut state_gram = SMatrix::<Lanes<LANES>, STATES, STATES>::zeros();
        let mut a_late: [Option<Matrix4<f64>>; LANES] = [None; LANES];
        let mut previous: Option<f64> = None;
        let outcome = batch.dt(self.dt).t_end(self.t_end).run(&mut |s| {
            // The settle time of `run`, from every sample.
            for (l, settling) in settling.iter_mut().enumerate() {
                settling.push(s.t, omega_of(&lane_of(s.theta_hat, l)));
            }
            // The Gram sum of `run`, in every lane at once.
            if let Some(t0) = previous {
                state_gram += s.measured * s.measured.transpose() * Lanes::splat(s.t - t0);
            }
            previous = Some(s.t);
            if s.t >= late_time {
                for (l, late) in a_late.iter_mut().enumerate() {
                    if late.is_none() {
                        *late = Some(GyroFullMatrix::decode(&lane_of(s.theta_hat, l)));
                    }
                }
            }
        });
        let mut results: Vec<Option<Result<GyroscopeRun, MonteCarloError>>> = setups
            .iter()
            .map(|s| s.as_ref().err().map(|e| Err(e.clone())))
            .collect();
        let mut reruns = 0;
        for (l, &member) in lanes.iter().enumerate().take(ready.len()) {
            let finished = match outcome.as_ref().map(|o| o.lanes[l]) {
                Ok(LaneOutcome::Completed { theta_hat, .. }) => {
                    let setup = setup_of(l);
                    Ok(self.finish(
                        setup.plant_params,
                        setup.physical,
                        settling[l].settle_time(),
                        lane_of(&state_gram, l),
                        a_late[l],
                        GyroFullMatrix::decode(&theta_hat),
                    ))
                }
                _ => {
                    reruns += 1;
                    scalar(member)
                }
            };
            results[member] = Some(finished);
        }
        let results = results
            .into_iter()
            .enumerate()
            .map(|(l, r)| r.unwrap_or_else(|| scalar(l)))
            .collect();
        (results, reruns)
    }

    /// The settle time of a run on `plant`, to be fed every sample of Ω̂.
    fn settling(&self, plant: &Nondimensional) -> Settling {
        Settling::new(plant.omega_z, self.settle_band)
    }

    /// What run `index` draws from `rng` (module docs), and its plant,
    /// identifier and noise.
    fn setup(&self, index: usize, rng: &mut RunRng) -> Result<Setup, MonteCarloError> {
        let (mut plant_params, physical) = match &self.physical {
            Some(study) => {
                let drawn = study.draw(rng);
                (study.model(index, &drawn)?, Some(drawn))
            }
            None => (self.nominal, None),
        };
        let mut spread = |s: f64| {
            if s > 0.0 {
                1.0 + rng.random_range(-s..s)
            } else {
                1.0
            }
        };
        plant_params.wxy *= spread(self.coupling_spread);
        plant_params.dxy *= spread(self.coupling_spread);
        plant_params.omega_z *= spread(self.rate_spread);
        let a_nominal = self.nominal.system_matrix();
        let a0 = Matrix4::from_fn(|i, j| 0.9 * a_nominal[(i, j)] * spread(self.estimate_spread));

        let noise_seed = match self.noise_seed {
            Some(seed) => seed,
            None => rng.random::<u64>(),
        };

        let plant = plant_params.plant()?;
        let identifier = SeriesParallel::builder(
            -20.0 * Matrix4::identity(),
            GyroFullMatrix::new(Nondimensional::input_matrix())?,
            Lyapunov::new(AdaptationGain::scalar(1.0)?),
        )
        .p(self.p_gain * Matrix4::identity())
        .initial_estimate(GyroFullMatrix::encode(&a0))
        .build()?;
        let noise = WhiteNoise::new(Vector4::repeat(self.noise_std), noise_seed)?;
        Ok(Setup {
            plant_params,
            physical,
            plant,
            identifier,
            noise,
        })
    }

    /// The run's report from what its loop recorded.
    fn finish(
        &self,
        plant_params: Nondimensional,
        physical: Option<Physical>,
        settle_time: Option<f64>,
        state_gram: Matrix4<f64>,
        a_late: Option<Matrix4<f64>>,
        a_hat: Matrix4<f64>,
    ) -> GyroscopeRun {
        let a = plant_params.system_matrix();
        let omega = plant_params.omega_z;
        let omega_hat = rates::omega_z(&a_hat);
        GyroscopeRun {
            plant: plant_params,
            settle_time,
            omega_hat,
            omega_error: (omega_hat - omega) / omega,
            a_error: (a_hat - a).amax() / a.amax(),
            a_hat,
            late_change: a_hat - a_late.unwrap_or(a_hat),
            state_gram,
            physical,
        }
    }

    /// Runs `batch` over this scenario (on the current rayon pool) and
    /// summarises it.
    ///
    /// ```
    /// use adaptid_montecarlo::{gyroscope::GyroscopeScenario, MonteCarlo, Progress};
    /// let scenario = GyroscopeScenario { t_end: 2.0, ..GyroscopeScenario::default() };
    /// let batch = MonteCarlo::new(3, 11).progress(Progress::Hidden);
    /// let (first, _) = scenario.run_batch(&batch)?;
    /// let (second, _) = scenario.run_batch(&batch)?;
    /// assert_eq!(first, second); // reproducible whatever the pool
    /// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
    /// ```
    ///
    /// # Errors
    /// As for [`validate`](Self::validate) (checked once, before any run);
    /// [`MonteCarloError::EmptySample`] if every run failed.
    pub fn run_batch(
        &self,
        batch: &MonteCarlo,
    ) -> Result<(Vec<Result<GyroscopeRun, MonteCarloError>>, GyroscopeSummary), MonteCarloError>
    {
        self.validate()?;
        let runs = batch.run_range_chunked(0..batch.runs(), LANES, |first, rngs| {
            self.run_chunk(first, rngs)
        });
        let summary = summarise(&runs)?;
        Ok((runs, summary))
    }
}

/// The distributions of settle time and final errors over a batch.
///
/// ```
/// use adaptid_montecarlo::gyroscope::summarise;
/// use adaptid_montecarlo::MonteCarloError;
/// // Every run failed: nothing to summarise.
/// let runs = vec![Err(MonteCarloError::Plot("x".into()))];
/// assert!(matches!(summarise(&runs), Err(MonteCarloError::EmptySample { .. })));
/// ```
///
/// # Errors
/// [`MonteCarloError::EmptySample`] if no run succeeded.
pub fn summarise(
    runs: &[Result<GyroscopeRun, MonteCarloError>],
) -> Result<GyroscopeSummary, MonteCarloError> {
    let ok: Vec<&GyroscopeRun> = runs.iter().filter_map(|r| r.as_ref().ok()).collect();
    let settle: Vec<f64> = ok
        .iter()
        .map(|r| r.settle_time.unwrap_or(f64::INFINITY))
        .collect();
    let omega: Vec<f64> = ok.iter().map(|r| r.omega_error.abs()).collect();
    let a: Vec<f64> = ok.iter().map(|r| r.a_error).collect();
    let condition: Vec<f64> = ok.iter().map(|r| r.gram_condition()).collect();
    Ok(GyroscopeSummary {
        runs: runs.len(),
        failed: runs.len() - ok.len(),
        unsettled: ok.iter().filter(|r| r.settle_time.is_none()).count(),
        settle_time: Distribution::of(&settle)?,
        omega_error: Distribution::of(&omega)?,
        a_error: Distribution::of(&a)?,
        gram_condition: Distribution::of(&condition)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_rng;

    /// The chunks of the default scenario run on the batched path, lanes
    /// that split go back to the scalar one; both give the scalar results.
    #[test]
    fn the_batched_path_is_taken_and_left_as_it_should() {
        for (p_gain, expected_reruns) in [(300.0, 0), (1e8, 3)] {
            let scenario = GyroscopeScenario {
                p_gain,
                t_end: 2.0,
                ..GyroscopeScenario::default()
            };
            let mut rngs: Vec<RunRng> = (0..3).map(|i| run_rng(21, i)).collect();
            let (runs, reruns) = scenario.chunk(0, &mut rngs);
            assert_eq!(reruns, expected_reruns, "p = {p_gain}");
            for (i, run) in runs.iter().enumerate() {
                assert_eq!(run, &scenario.run(i, &mut run_rng(21, i)));
            }
        }
    }
}
