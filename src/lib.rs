//! # adaptid: online adaptive identification with Lyapunov-certified laws
//!
//! **The problem.** A plant whose state x ∈ ℝᴺ is measured in full and whose
//! dynamics are linear in P unknown parameters θ:
//!
//! ẋ = A(θ) x + B(θ) u = f₀(x, u) + Φ(x, u) θ,
//!
//! with A(θ) = A₀ + Σᵢ θᵢAᵢ, B(θ) = B₀ + Σᵢ θᵢBᵢ (a mass–spring–damper with
//! unknown stiffness, a DC motor, the MEMS gyroscope of [`mems`]). adaptid
//! estimates θ *while the system runs*, from x and u alone, with the
//! series-parallel identifier of the source paper's (3.3):
//!
//! x̂̇ = A_m x̂ + (A(θ̂) − A_m) x + B(θ̂) u,  ε = x − x̂,  θ̂̇ = Γ Φᵀ P ε,
//!
//! where A_m is a Hurwitz matrix you choose and P = Pᵀ > 0 solves
//! A_mᵀP + PA_m = −Q (3.10). The law carries a proof: V = εᵀPε + θ̃ᵀΓ⁻¹θ̃ has
//! V̇ = −εᵀQε ≤ 0 (θ̃ = θ̂ − θ), so θ̂ stays bounded and, for bounded x and u, ε → 0; and θ̂ → θ when the
//! input is persistently exciting. `docs/guide.md` explains the laws, the
//! choice of A_m, Q and Γ, excitation and troubleshooting; `docs/tutorial.md`
//! identifies a new plant step by step; `docs/laws.md` is the law reference.
//!
//! ## The traits
//!
//! | trait | you decide | provided |
//! |---|---|---|
//! | [`Plant`] | ẋ = f(t, x, u), for simulation only | [`LinearPlant`], any closure |
//! | [`Parameterisation`] | how θ enters: f₀(x, u) and Φ(x, u) | [`FullMatrix`] (every entry of A unknown, B known), [`FullAB`], [`Masked`], [`Affine`] |
//! | [`AdaptiveLaw`] / [`LyapunovCertificate`] | θ̂̇, its state, its V and V̇ | [`Lyapunov`], [`NormalisedLyapunov`], [`NormalisedGradient`], [`LeastSquares`], [`Modified`] |
//! | [`Integrator`] / [`Solver`] | how the identifier's ODE is stepped | [`Euler`], [`Heun`], [`Rk4`] (through [`FixedStep`]), [`Dopri5`], [`Dop853`] |
//! | [`Excitation`] / [`Signal`] | the input u(t) | [`Sinusoid`], [`SumOfSinusoids`], [`PerChannel`], [`MultiSine`], [`Chirp`], [`Prbs`], [`BandLimitedNoise`], [`Step`], closures |
//!
//! Sizes are const generics (N states, M inputs, P parameters), so a step
//! allocates nothing; [`Scalar`] is the one float bound (`f64` or `f32`).
//!
//! ## The identifier
//!
//! [`SeriesParallel::builder`] takes A_m, the parameterisation and the law;
//! named setters give Q ([`q`](SeriesParallelBuilder::q), P solved from it) or
//! P directly ([`p`](SeriesParallelBuilder::p), Q = −(A_mᵀP + PA_m) checked
//! positive definite), θ̂(0) and x̂(0); [`build`](SeriesParallelBuilder::build)
//! validates all of it and returns a typed [`Error`] naming what was wrong.
//! Then either:
//!
//! - **simulate**: [`Simulation::new`]`(plant, excitation, identifier)` integrates
//!   plant and identifier together over [0, T] and returns an [`Outcome`] with
//!   the [`Trajectory`], a [`Termination`] (a divergence is reported there, with
//!   every record before it kept) and the identifier itself; or
//! - **run online**: [`SeriesParallel::update`] advances the identifier by one
//!   measured sample (x, u held over the sample), and
//!   [`SeriesParallel::update_interpolated`] between two consecutive samples
//!   (x, u linear in between, bias O(dt²) instead of O(dt)). A non-finite
//!   sample is an [`Error`] and leaves the estimate untouched.
//!
//! ## Example: a mass–spring–damper, A and B unknown
//!
//! m q̈ = −k q − c q̇ + u with m = 0.5, k = 2, c = 0.3: x = (q, q̇),
//! A = [[0, 1], [−k/m, −c/m]], B = [0, 1/m]ᵀ. [`FullAB`] makes all six entries
//! unknown; two sinusoids make (x, u) persistently exciting (three signals need
//! at least two frequencies).
//!
//! ```
//! use adaptid::nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
//! use adaptid::{AdaptationGain, FullAB, LinearPlant, Lyapunov, PerChannel, Rk4};
//! use adaptid::{SeriesParallel, Simulation, Sinusoid, SumOfSinusoids, Termination};
//!
//! let (m, k, c) = (0.5, 2.0, 0.3);
//! let a = Matrix2::new(0.0, 1.0, -k / m, -c / m);
//! let b = Matrix2x1::new(0.0, 1.0 / m);
//! type Msd = FullAB<f64, 2, 1, 6>; // θ = (vec A, vec B), row-major
//!
//! let build = || {
//!     SeriesParallel::builder(-2.0 * Matrix2::identity(), Msd::new(), Lyapunov::new(AdaptationGain::scalar(20.0)?))
//!         .build() // Q = I, so P solves A_mᵀP + PA_m = −I: P = I/4
//! };
//! let u = PerChannel([SumOfSinusoids([Sinusoid::new(1.0, 1.0), Sinusoid::new(1.0, 3.0)])]);
//!
//! // 1. Simulated: plant and identifier integrated together.
//! let out = Simulation::new(LinearPlant::new(a, b)?, u, build()?)
//!     .dt(1e-2)
//!     .t_end(100.0)
//!     .record_every(1.0)
//!     .run()?;
//! assert_eq!(out.termination, Termination::Completed);
//! let (a_hat, b_hat) = out.identifier.matrices();
//! // The error decays exponentially under persistent excitation: 5e-14 is
//! // measured at T = 100 (2e-7 at T = 50); 1e-9 leaves room for rounding.
//! assert!((a_hat - a).amax() < 1e-9 && (b_hat - b).amax() < 1e-9);
//!
//! // 2. Online: a fresh identifier fed one recorded sample at a time, as from a
//! //    data logger. Here the samples are the records of a second
//! //    simulation, of which only x and u are used.
//! let log = Simulation::new(LinearPlant::new(a, b)?, u, build()?)
//!     .dt(1e-2)
//!     .t_end(100.0)
//!     .run()?
//!     .trajectory;
//! let mut identifier = build()?;
//! for pair in log.records.windows(2) {
//!     let (s0, s1) = (&pair[0], &pair[1]);
//!     identifier.update_interpolated(&mut Rk4, (&s0.x, &s0.u), (&s1.x, &s1.u), s1.t - s0.t)?;
//! }
//! let (a_online, b_online) = identifier.matrices();
//! // Linear interpolation between the samples biases θ̂ by O(dt²): 4e-8 is
//! // measured at dt = 1e-2; 1e-6 bounds it with room to spare.
//! assert!((a_online - a).amax() < 1e-6 && (b_online - b).amax() < 1e-6);
//! // A bad sample is an error and changes nothing.
//! let before = *identifier.estimate();
//! let bad = Vector2::new(f64::NAN, 0.0);
//! assert!(identifier.update(&mut Rk4, &bad, &Vector1::zeros(), 1e-2).is_err());
//! assert_eq!(identifier.estimate(), &before);
//! # Ok::<(), adaptid::Error>(())
//! ```
//!
//! ## Which law
//!
//! | situation | law | why |
//! |---|---|---|
//! | stable plant, bounded input (the paper's case) | [`Lyapunov`] | V̇ = −εᵀQε; simplest; Γ and P set the speed |
//! | unstable plant, feedback input, growing signals | [`NormalisedLyapunov`] | n_s² = α(xᵀx + uᵀu) damps ε; V̇ = −εᵀQε − 2n_s²εᵀPε even for unbounded x |
//! | fast convergence, constant θ | [`LeastSquares`] on the filtered model | Γ adapts per direction; Γ₀ = c·diag(θ₀²) matches the prior |
//! | slowly varying θ | [`LeastSquares`] with [`Forgetting`] | keeps Γ from collapsing, so θ̂ keeps tracking |
//! | a bounded rate whatever the signals | [`NormalisedGradient`] | θ̂̇ = ΓΦ_fᵀe/m²: the adaptation's stiffness ‖ΓΦ_fᵀΦ_f‖/m² ≤ ‖Γ‖/α |
//! | noise, disturbance, unmodelled dynamics | [`Modified`] with [`FixedSigma`], [`SwitchingSigma`], [`EModification`], [`DeadZone`] | bounded θ̂ under bounded disturbance |
//! | known bounds on θ | [`Modified`] with [`BoxProjection`] or [`BallProjection`] | θ̂ kept in the set, certificate kept when θ is inside |
//!
//! ## Features
//!
//! | crate | feature | default | what it adds |
//! |---|---|---|---|
//! | `adaptid-core` | `std` | on | [`Simulation`] and the [`sim`] module (observers, [`Trajectory`], [`Outcome`]), the [`signals`] module ([`MultiSine`], [`Chirp`], [`Prbs`], noise, [`richness`]), the [`robust`] modifications, [`PersistenceObserver`]; std's float maths |
//! | `adaptid-core` | `testing` | off | reference problems with analytic solutions and a solver harness, for crates that bring their own integrators |
//! | `adaptid-mems` | `serde` | off | `Serialize` for the gyroscope study's summary |
//! | `adaptid` | (none) | | this facade: `adaptid-core` with `std`, `adaptid-mems` as [`mems`], and [`nalgebra`] |
//!
//! **`no_std`.** `adaptid-core = { version = "0.1", default-features = false }`
//! is `#![no_std]` and allocation-free (float maths from `libm`): the
//! identifier with [`update`](SeriesParallel::update) and
//! [`update_interpolated`](SeriesParallel::update_interpolated), every
//! parameterisation, the laws of [`law`] and [`filtered`], the integrators and
//! [`Dopri5`], [`Dop853`], [`Sinusoid`], [`SumOfSinusoids`], [`PerChannel`], the Lyapunov
//! solver [`lyapunov::solve_lyapunov`] and [`PersistenceMonitor`]. That is what
//! runs on a microcontroller: build the identifier once, call `update` per
//! sample. CI checks it with `cargo build -p adaptid-core --no-default-features`.
#![deny(missing_docs)]

pub use adaptid_core::*;

/// The linear-algebra crate the API is written in, re-exported so that users
/// name the same `SMatrix` types without a version mismatch.
pub use nalgebra;

/// The z-axis MEMS vibratory gyroscope: the paper's model, rate extraction and study.
///
/// ```
/// use adaptid::mems::{rates, Nondimensional};
/// assert!((rates::omega_z(&Nondimensional::paper().system_matrix()) - 0.1).abs() < 1e-15);
/// ```
pub mod mems {
    pub use adaptid_mems::*;
}

/// The README's code blocks, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// The code blocks of `docs/guide.md`, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../docs/guide.md")]
pub struct GuideDoctests;

/// The code blocks of `docs/tutorial.md`, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../docs/tutorial.md")]
pub struct TutorialDoctests;
