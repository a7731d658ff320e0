#![doc = include_str!("../README.md")]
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
