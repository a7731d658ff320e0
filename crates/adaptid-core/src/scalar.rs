//! The one scalar bound used throughout the crate.

use nalgebra::RealField;

/// The floating-point type the framework computes in: `f64` or `f32`.
///
/// One bound instead of a bound per operation (style note, lesson 5). It is
/// implemented for every `Copy` [`RealField`], so users never implement it.
///
/// ```
/// use adaptid_core::Scalar;
/// fn twice<T: Scalar>(x: T) -> T { x + x }
/// assert_eq!(twice(1.5_f64), 3.0);
/// assert_eq!(twice(1.5_f32), 3.0);
/// ```
pub trait Scalar: RealField + Copy {}

impl<T: RealField + Copy> Scalar for T {}

/// Converts an `f64` constant into the working scalar type.
///
/// ```
/// use adaptid_core::scalar::constant;
/// let half: f32 = constant(0.5);
/// assert_eq!(half, 0.5_f32);
/// ```
#[inline]
pub fn constant<T: Scalar>(value: f64) -> T {
    nalgebra::convert(value)
}

/// Converts a working scalar into `f64` for error messages and reports.
///
/// ```
/// use adaptid_core::scalar::to_f64;
/// assert_eq!(to_f64(0.25_f32), 0.25);
/// ```
#[inline]
pub fn to_f64<T: Scalar>(value: T) -> f64 {
    value.to_subset().unwrap_or(f64::NAN)
}
