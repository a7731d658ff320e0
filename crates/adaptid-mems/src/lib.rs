//! # adaptid-mems
//!
//! The z-axis MEMS vibratory gyroscope of the source paper as an adaptid plant.
//!
//! - [`Nondimensional`]: the parameters of the nondimensional model (2.6), with
//!   the paper's rounded Section 4 values in [`Nondimensional::paper`], the state
//!   matrices of (2.8) and the matrix (4.2).
//! - [`Physical`] and [`Scales`]: the SI parameters of (2.4)/(2.5), validated, the
//!   reference scales q₀, ω₀ and the map to (2.6) and back.
//! - [`plants`]: the three models (2.6), (2.5), (2.4) as plants, with a
//!   time-varying Ω_z(t).
//! - [`gyro_physical`]: the physical parameterisation θ = (ω_x², ω_y², ω_xy,
//!   d_xx, d_yy, d_xy, Ω_z), next to the paper's full-matrix [`GyroFullMatrix`].
//! - [`rates`]: reading the physical parameters (Ω_z first of all) back out of a
//!   full-matrix estimate Â.
//! - [`study`]: the paper's simulation study (Section 4) as a reusable run, with
//!   options for a diagonal P, the physical parameterisation, seeded measurement
//!   noise ([`noise`]), a disturbance force and a time-varying rate.
//! - `figures` (feature `plot`, on by default): the paper's Figures 3, 4 and 5
//!   of a study as SVG files, `write_paper_figures`, drawn with `adaptid-plot`.
//!
//! From a datasheet to Ω_z in rad/s:
//!
//! ```
//! use adaptid_mems::{rates, Physical, Scales};
//! let gyro = Physical::paper(); // SI values (4.1), Ω_z = 100 rad/s
//! let scales = Scales::paper(); // q₀ = 1 µm, ω₀ = 1000 rad/s
//! let nd = gyro.nondimensionalise(&scales)?;
//! // … identify Â from measured data; here the true A stands in for it …
//! let a_hat = nd.system_matrix();
//! let back = Physical::from_nondimensional(&rates::parameters(&a_hat), gyro.mass, &scales);
//! assert!((back.omega_z - 100.0).abs() < 1e-9);   // rad/s
//! assert!((back.k_xy - 12.779).abs() < 1e-9);     // N/m
//! # Ok::<(), adaptid_mems::PhysicalError>(())
//! ```
//!
//! ```
//! use adaptid_mems::{rates, Nondimensional};
//! let gyro = Nondimensional::paper();
//! let a = gyro.system_matrix();
//! assert_eq!(a[(1, 3)], 0.198); // −(d_xy − 2Ω_z) of (4.2)
//! assert!((rates::omega_z(&a) - 0.1).abs() < 1e-15);
//! ```
#![deny(missing_docs)]

#[cfg(feature = "plot")]
pub mod figures;
pub mod model;
pub mod noise;
pub mod physical;
pub mod plants;
pub mod rates;
pub mod study;

#[cfg(feature = "plot")]
pub use figures::{write_paper_figures, PaperFigures};
pub use model::{
    gyro_physical, GyroFullMatrix, GyroPhysical, Nondimensional, FULL_MATRIX_PARAMETERS, INPUTS,
    PHYSICAL_PARAMETERS, STATES,
};
pub use physical::{Physical, PhysicalError, Scales};
pub use plants::{DefectPlant, FullPlant, IdealPlant, Nondimensionalised, RateProfile};
pub use study::{
    Disturbance, MeasurementNoise, PaperStudy, StudyParameterisation, StudyResult, StudySample,
    StudySolver, Summary,
};
