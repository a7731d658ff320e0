//! # adaptid-mems
//!
//! The z-axis MEMS vibratory gyroscope of the source paper as an adaptid plant.
//!
//! - [`Nondimensional`]: the parameters of the nondimensional model (2.6), with
//!   the paper's rounded Section 4 values in [`Nondimensional::paper`], the state
//!   matrices of (2.8) and the matrix (4.2).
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
pub mod rates;
pub mod study;

pub use model::{GyroFullMatrix, Nondimensional, FULL_MATRIX_PARAMETERS, INPUTS, STATES};
pub use study::{PaperStudy, StudyResult, StudySample, Summary};
