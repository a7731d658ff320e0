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
//! - [`study`]: the paper's simulation study (Section 4) as a reusable run.
//!
//! ```
//! use adaptid_mems::{rates, Nondimensional};
//! let gyro = Nondimensional::paper();
//! let a = gyro.system_matrix();
//! assert_eq!(a[(1, 3)], 0.198); // −(d_xy − 2Ω_z) of (4.2)
//! assert!((rates::omega_z(&a) - 0.1).abs() < 1e-15);
//! ```
#![deny(missing_docs)]

pub mod model;
pub mod noise;
pub mod physical;
pub mod plants;
pub mod rates;
pub mod study;

pub use model::{
    gyro_physical, GyroFullMatrix, GyroPhysical, Nondimensional, FULL_MATRIX_PARAMETERS, INPUTS,
    PHYSICAL_PARAMETERS, STATES,
};
pub use physical::{Physical, PhysicalError, Scales};
pub use plants::{DefectPlant, FullPlant, IdealPlant, Nondimensionalised, RateProfile};
pub use study::{
    Disturbance, MeasurementNoise, PaperStudy, StudyParameterisation, StudyResult, StudySample,
    Summary,
};
