//! Reading the gyroscope's parameters out of a full-matrix estimate Â (theory §1).
//!
//! Indices are from 0. Row 1 of A is (−ω_x², −d_xx, −ω_xy, −(d_xy − 2Ω_z)) and
//! row 3 is (−ω_xy, −(d_xy + 2Ω_z), −ω_y², −d_yy), so the Coriolis terms appear
//! antisymmetrically in `A[1][3]` and `A[3][1]` and the quadrature damping symmetrically.

use nalgebra::Matrix4;

use crate::Nondimensional;

/// Ω̂_z = (`Â[1][3]` − `Â[3][1]`) / 4.
///
/// ```
/// use adaptid_mems::{rates, Nondimensional};
/// let a = Nondimensional::paper().system_matrix();
/// assert!((rates::omega_z(&a) - 0.1).abs() < 1e-15);
/// ```
pub fn omega_z(a: &Matrix4<f64>) -> f64 {
    (a[(1, 3)] - a[(3, 1)]) / 4.0
}

/// d̂_xy = −(`Â[1][3]` + `Â[3][1]`) / 2.
///
/// ```
/// use adaptid_mems::{rates, Nondimensional};
/// let a = Nondimensional::paper().system_matrix();
/// assert!((rates::d_xy(&a) - 0.002).abs() < 1e-15);
/// ```
pub fn d_xy(a: &Matrix4<f64>) -> f64 {
    -(a[(1, 3)] + a[(3, 1)]) / 2.0
}

/// ω̂_x² = −`Â[1][0]`.
///
/// ```
/// use adaptid_mems::{rates, Nondimensional};
/// assert_eq!(rates::wx2(&Nondimensional::paper().system_matrix()), 355.3);
/// ```
pub fn wx2(a: &Matrix4<f64>) -> f64 {
    -a[(1, 0)]
}

/// ω̂_y² = −`Â[3][2]`.
///
/// ```
/// use adaptid_mems::{rates, Nondimensional};
/// assert_eq!(rates::wy2(&Nondimensional::paper().system_matrix()), 532.9);
/// ```
pub fn wy2(a: &Matrix4<f64>) -> f64 {
    -a[(3, 2)]
}

/// ω̂_xy = −(`Â[1][2]` + `Â[3][0]`) / 2: the quadrature stiffness appears twice in A
/// and the full-matrix estimate does not force the two entries to agree, so
/// their mean is used.
///
/// ```
/// use adaptid_mems::{rates, Nondimensional};
/// assert_eq!(rates::wxy(&Nondimensional::paper().system_matrix()), 70.99);
/// ```
pub fn wxy(a: &Matrix4<f64>) -> f64 {
    -(a[(1, 2)] + a[(3, 0)]) / 2.0
}

/// Every physical parameter read from Â: Ω_z, d_xy and ω_xy by the formulas
/// above, d_xx = −`Â[1][1]`, d_yy = −`Â[3][3]`.
///
/// ```
/// use adaptid_mems::{rates, Nondimensional};
/// let g = Nondimensional::paper();
/// let back = rates::parameters(&g.system_matrix());
/// assert!((back.omega_z - g.omega_z).abs() < 1e-15 && (back.dxy - g.dxy).abs() < 1e-15);
/// assert_eq!((back.wx2, back.dxx), (g.wx2, g.dxx));
/// ```
pub fn parameters(a: &Matrix4<f64>) -> Nondimensional {
    Nondimensional {
        wx2: wx2(a),
        wy2: wy2(a),
        wxy: wxy(a),
        dxx: -a[(1, 1)],
        dyy: -a[(3, 3)],
        dxy: d_xy(a),
        omega_z: omega_z(a),
    }
}
