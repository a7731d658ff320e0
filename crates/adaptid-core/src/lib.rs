//! # adaptid-core
//!
//! Online adaptive identification of plants that are linear in their unknown
//! parameters, ẋ = f₀(x, u) + Φ(x, u) θ, with full state measured.
//!
//! The pieces, one small trait per concept:
//! - [`Plant`]: the dynamics ẋ = f(t, x, u) that generate data ([`LinearPlant`]).
//! - [`Parameterisation`]: how θ enters A(θ), B(θ): [`FullMatrix`] (the paper's case),
//!   [`FullAB`], [`Masked`] and the general [`Affine`] form.
//! - [`AdaptiveLaw`]: θ̂̇ from ε, Φ, P, Γ ([`Lyapunov`], [`NormalisedLyapunov`]); a law
//!   with a proof also implements [`LyapunovCertificate`].
//!   Laws on the filtered model ([`NormalisedGradient`], [`LeastSquares`] with
//!   [`Forgetting`] or resetting) are in [`filtered`]; robust modifications
//!   ([`Modified`] with σ, switching σ, e-modification, dead zone, box or ball
//!   projection) in [`robust`]. [`Drem`] (dynamic regressor extension and
//!   mixing, in [`drem`]) decouples the filtered model into one scalar
//!   regression per parameter, so that every parameter error is monotone.
//!   `docs/laws.md` compares them on the gyroscope.
//! - [`Integrator`]: explicit one-step methods ([`Euler`], [`Heun`], [`Rk4`]).
//! - [`Integrator`] runs at a fixed step through [`FixedStep`]; [`Dopri5`] and the
//!   8th-order [`Dop853`] are the adaptive [`Solver`]s with error control and dense output;
//!   the L-stable [`Rodas4`] is the one for stiff runs (large gains).
//! - [`Excitation`]: the input u(t) ([`Sinusoid`], [`SumOfSinusoids`], [`PerChannel`],
//!   and in [`signals`] multi-sines, chirps, PRBS, noise, steps, combinators, and the
//!   sufficient-richness count [`richness`]).
//!
//! [`SeriesParallel`] is the identifier of the paper's (3.3); [`Simulation`] runs
//! plant + identifier + excitation over [0, T], and
//! [`SeriesParallel::update`] advances the identifier by one measured sample;
//! [`sampled::SampledSimulation`] runs the plant alone, samples its state
//! with a [`noise::MeasurementNoise`] added, and advances the identifier
//! between the samples (the one measured-data loop).
//! [`validation`] simulates an identified (A, B) on measured data and reports
//! MATLAB's fit and the residual whiteness test, and discretises it by
//! zero-order hold.
//! [`confidence`] gives a covariance and intervals beside θ̂, for
//! parameters and derived quantities cᵀθ, and the confidence gate that holds
//! a prior until the interval is inside a band (theory §8).
//! [`lyapunov::solve_lyapunov`] solves AᵀP + PA = −Q (3.10); [`PersistenceMonitor`]
//! watches whether the regressor is persistently exciting (theory §5).
//!
//! Equation numbers such as (3.3) refer to the source paper on the MEMS gyroscope
//! identifier; "theory §n" refers to the repository's `docs/theory.md`, whose
//! formulas the doc comments restate.
//!
//! ```
//! use adaptid_core::*;
//! use nalgebra::{Matrix2, Matrix2x1};
//! // A damped oscillator with unknown A, known B.
//! let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
//! let identifier = SeriesParallel::builder(
//!     -2.0 * Matrix2::identity(),
//!     FullMatrix::<f64, 2, 1, 4>::new(b)?,
//!     Lyapunov::new(AdaptationGain::scalar(20.0)?),
//! )
//! .build()?;
//! let u = PerChannel([SumOfSinusoids([Sinusoid::new(2.0, 1.0), Sinusoid::new(2.0, 3.0)])]);
//! let out = Simulation::new(LinearPlant::new(a, b)?, u, identifier)
//!     .dt(1e-2)
//!     .t_end(200.0)
//!     .record_every(1.0)
//!     .run()?;
//! let (a_hat, _) = out.identifier.matrices();
//! assert!((a_hat - a).amax() < 1e-3);
//! # Ok::<(), adaptid_core::Error>(())
//! ```
//!
//! ## `no_std`
//!
//! With `default-features = false` the crate is `#![no_std]` and allocation-free:
//! the identifier, the parameterisations, the laws and their robust
//! modifications (the projections included), the integrators, the excitation
//! signals of [`excitation`] and the Lyapunov solver and checks all work on static
//! sizes, with the floating-point functions from `libm`. The default feature
//! `std` adds the [`Simulation`] engine (its trajectories live in a `Vec`) and the
//! richer signals of `signals` (tables and spectra in a `Vec`).
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

// The adaptive step driver that Dopri5, Dop853 and Rodas4 share.
mod adaptive;
// The batched sampled loop mirrors `sampled`, which needs std.
#[cfg(feature = "std")]
pub mod batch;
pub mod check;
pub mod confidence;
pub mod dims;
pub mod dop853;
pub mod dopri5;
pub mod drem;
pub mod error;
pub mod excitation;
pub mod filtered;
pub mod identifier;
pub mod integrator;
pub mod law;
pub mod linalg;
pub mod lyapunov;
pub mod metrics;
pub mod monitor;
pub mod noise;
pub mod outlier;
pub mod param;
pub mod plant;
pub mod robust;
// The stiff method factorises a matrix of the run-time state size on the heap.
#[cfg(feature = "std")]
pub mod rosenbrock;
// The sampled-measurement loop reports through the simulator's records and observers.
#[cfg(feature = "std")]
pub mod sampled;
pub mod scalar;
// The richer signals keep tables and spectra in a Vec.
#[cfg(feature = "std")]
pub mod signals;
#[cfg(feature = "std")]
pub mod sim;
pub mod state;
#[cfg(feature = "testing")]
pub mod testing;
// Dynamic matrices and nalgebra's matrix exponential need std.
#[cfg(feature = "std")]
pub mod validation;

pub use dop853::Dop853;
pub use dopri5::Dopri5;
pub use drem::Drem;
pub use error::Error;
pub use excitation::{Excitation, PerChannel, PhasorSinusoids, Signal, Sinusoid, SumOfSinusoids};
pub use filtered::Forgetting;
pub use identifier::{
    AffineIdentifier, FullABIdentifier, FullMatrixIdentifier, LeastSquaresIdentifier,
    MaskedIdentifier, NormalisedGradientIdentifier, NormalisedLyapunovIdentifier,
};
pub use integrator::{
    AcceptedStep, Control, End, Euler, FixedStep, Heun, Integrator, Rk4, Solution, Solver,
    Statistics, StepFailure,
};
pub use law::{AdaptiveLaw, LyapunovCertificate};
#[cfg(feature = "std")]
pub use monitor::PersistenceObserver;
pub use monitor::{ExcitationEvent, ExcitationReport, ExcitationStatus, PersistenceMonitor};
pub use param::Parameterisation;

// The static-size names. The types are written once over nalgebra dimensions
// (`param::FullMatrix<T, N: Dim, …>`); these aliases fix them at `Const<…>`,
// so that code naming a static size (`FullMatrix<f64, 4, 1, 16>`) reads as it
// always has. See `dims`.

/// [`param::FullMatrix`] at static sizes: every entry of A unknown, B known.
pub type FullMatrix<T, const N: usize, const M: usize, const P: usize> =
    param::FullMatrix<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>;
/// [`param::FullAB`] at static sizes: every entry of A and B unknown.
pub type FullAB<T, const N: usize, const M: usize, const P: usize> =
    param::FullAB<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>;
/// [`param::Masked`] at static sizes: chosen entries of A and B unknown.
pub type Masked<T, const N: usize, const M: usize, const P: usize> =
    param::Masked<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>;
/// [`param::Affine`] at static sizes: A(θ) and B(θ) affine in θ.
pub type Affine<T, const N: usize, const M: usize, const P: usize> =
    param::Affine<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>;
/// [`law::Lyapunov`] at a static number of parameters: θ̂̇ = ΓΦᵀPε.
pub type Lyapunov<T, const P: usize> = law::Lyapunov<T, nalgebra::Const<P>>;
/// [`law::NormalisedLyapunov`] at a static number of parameters.
pub type NormalisedLyapunov<T, const P: usize> = law::NormalisedLyapunov<T, nalgebra::Const<P>>;
/// [`filtered::LeastSquares`] at a static number of parameters.
pub type LeastSquares<T, const P: usize> = filtered::LeastSquares<T, nalgebra::Const<P>>;
/// [`filtered::NormalisedGradient`] at a static number of parameters.
pub type NormalisedGradient<T, const P: usize> =
    filtered::NormalisedGradient<T, nalgebra::Const<P>>;
/// [`robust::BoxProjection`] at a static number of parameters.
pub type BoxProjection<T, const P: usize> = robust::BoxProjection<T, nalgebra::Const<P>>;
/// [`robust::BallProjection`] at a static number of parameters.
pub type BallProjection<T, const P: usize> = robust::BallProjection<T, nalgebra::Const<P>>;
/// [`identifier::SeriesParallel`] at static sizes: the online identifier of
/// N states, M inputs and P parameters.
pub type SeriesParallel<T, Par, Law, const N: usize, const M: usize, const P: usize> =
    identifier::SeriesParallel<
        T,
        Par,
        Law,
        nalgebra::Const<N>,
        nalgebra::Const<M>,
        nalgebra::Const<P>,
    >;
/// [`identifier::SeriesParallelBuilder`] at static sizes.
pub type SeriesParallelBuilder<T, Par, Law, const N: usize, const M: usize, const P: usize> =
    identifier::SeriesParallelBuilder<
        T,
        Par,
        Law,
        nalgebra::Const<N>,
        nalgebra::Const<M>,
        nalgebra::Const<P>,
    >;
/// [`identifier::IdentifierState`] at static sizes: (x̂, θ̂, the law's state).
pub type IdentifierState<T, const N: usize, const P: usize, L> =
    identifier::IdentifierState<T, nalgebra::Const<N>, nalgebra::Const<P>, L>;
/// [`law::AdaptationGain`] at a static number of parameters.
pub type AdaptationGain<T, const P: usize> = law::AdaptationGain<T, nalgebra::Const<P>>;
/// [`plant::LinearPlant`] at static sizes: ẋ = A x + B u.
pub type LinearPlant<T, const N: usize, const M: usize> =
    plant::LinearPlant<T, nalgebra::Const<N>, nalgebra::Const<M>>;
pub use plant::Plant;
pub use robust::{DeadZone, EModification, FixedSigma, Modified, SwitchingSigma};
#[cfg(feature = "std")]
pub use rosenbrock::Rodas4;
pub use scalar::Scalar;
#[cfg(feature = "std")]
pub use signals::{
    richness, BandLimitedNoise, Chirp, MultiSine, Prbs, Richness, Scaled, SignalExt, Spectrum,
    Step, Sum, Sweep,
};
#[cfg(feature = "std")]
pub use sim::{NoObserver, Observer, Termination};
/// [`sim::Record`] at static sizes: what a simulation reports at an instant.
#[cfg(feature = "std")]
pub type Record<T, const N: usize, const M: usize, const P: usize> =
    sim::Record<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>;
/// [`sim::Trajectory`] at static sizes: the records of a run.
#[cfg(feature = "std")]
pub type Trajectory<T, const N: usize, const M: usize, const P: usize> =
    sim::Trajectory<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>;
/// [`sim::Outcome`] at static sizes: what a simulation returns.
#[cfg(feature = "std")]
pub type Outcome<T, Par, Law, const N: usize, const M: usize, const P: usize> =
    sim::Outcome<T, Par, Law, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>;
/// [`sim::Simulation`] at static sizes: plant, excitation and identifier
/// integrated together.
#[cfg(feature = "std")]
pub type Simulation<T, Pl, Ex, Par, Law, I, const N: usize, const M: usize, const P: usize> =
    sim::Simulation<
        T,
        Pl,
        Ex,
        Par,
        Law,
        I,
        nalgebra::Const<N>,
        nalgebra::Const<M>,
        nalgebra::Const<P>,
    >;
pub use state::{NoState, OdeState};
