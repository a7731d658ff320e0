//! The nondimensional gyroscope model (2.6) in the state-space form (2.7)–(2.8).

use adaptid_core::{Error, FullMatrix, LinearPlant};
use nalgebra::{Matrix4, Matrix4x2};

/// Number of states: x = (x, ẋ, y, ẏ).
pub const STATES: usize = 4;
/// Number of inputs: u = (u_x, u_y).
pub const INPUTS: usize = 2;
/// Parameters of the full-matrix parameterisation: every entry of A.
pub const FULL_MATRIX_PARAMETERS: usize = STATES * STATES;

/// The paper's parameterisation of the gyroscope: all 16 entries of A unknown, B known.
pub type GyroFullMatrix = FullMatrix<f64, STATES, INPUTS, FULL_MATRIX_PARAMETERS>;

/// Parameters of the nondimensional z-axis gyroscope (2.6).
///
/// Time is in units of 1/ω₀, lengths in units of q₀ (theory §6).
///
/// ```
/// use adaptid_mems::Nondimensional;
/// let g = Nondimensional::paper();
/// assert_eq!((g.wx2, g.wy2, g.wxy), (355.3, 532.9, 70.99));
/// assert_eq!(g.omega_z, 0.1);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nondimensional {
    /// ω_x² = k_xx / (m ω₀²).
    pub wx2: f64,
    /// ω_y² = k_yy / (m ω₀²).
    pub wy2: f64,
    /// ω_xy = k_xy / (m ω₀²), the quadrature stiffness.
    pub wxy: f64,
    /// d_xx / (m ω₀).
    pub dxx: f64,
    /// d_yy / (m ω₀).
    pub dyy: f64,
    /// d_xy / (m ω₀), the quadrature damping.
    pub dxy: f64,
    /// Ω_z / ω₀, the angular rate.
    pub omega_z: f64,
}

impl Nondimensional {
    /// The paper's rounded Section 4 values: ω_x² = 355.3, ω_y² = 532.9,
    /// ω_xy = 70.99, d_xx = d_yy = 0.01, d_xy = 0.002, Ω_z = 0.1.
    pub fn paper() -> Self {
        Self {
            wx2: 355.3,
            wy2: 532.9,
            wxy: 70.99,
            dxx: 0.01,
            dyy: 0.01,
            dxy: 0.002,
            omega_z: 0.1,
        }
    }

    /// A of (2.8):
    /// rows (0 1 0 0), (−ω_x², −d_xx, −ω_xy, −(d_xy − 2Ω_z)), (0 0 0 1),
    /// (−ω_xy, −(d_xy + 2Ω_z), −ω_y², −d_yy). For [`paper`](Self::paper) it is (4.2).
    ///
    /// ```
    /// use adaptid_mems::Nondimensional;
    /// use nalgebra::Matrix4;
    /// let a = Nondimensional::paper().system_matrix();
    /// let printed = Matrix4::new(
    ///     0.0, 1.0, 0.0, 0.0,
    ///     -355.3, -0.01, -70.99, 0.198,
    ///     0.0, 0.0, 0.0, 1.0,
    ///     -70.99, -0.202, -532.9, -0.01);
    /// assert!((a - printed).amax() < 1e-13);
    /// ```
    pub fn system_matrix(&self) -> Matrix4<f64> {
        let Self {
            wx2,
            wy2,
            wxy,
            dxx,
            dyy,
            dxy,
            omega_z,
        } = *self;
        Matrix4::new(
            0.0,
            1.0,
            0.0,
            0.0,
            -wx2,
            -dxx,
            -wxy,
            -(dxy - 2.0 * omega_z),
            0.0,
            0.0,
            0.0,
            1.0,
            -wxy,
            -(dxy + 2.0 * omega_z),
            -wy2,
            -dyy,
        )
    }

    /// B of (2.8): the forces act on the two velocity states.
    ///
    /// ```
    /// use adaptid_mems::Nondimensional;
    /// let b = Nondimensional::input_matrix();
    /// assert_eq!((b[(1, 0)], b[(3, 1)], b.sum()), (1.0, 1.0, 2.0));
    /// ```
    pub fn input_matrix() -> Matrix4x2<f64> {
        Matrix4x2::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    }

    /// The plant ẋ = Ax + Bu of (2.7).
    ///
    /// # Errors
    /// [`Error::NonFinite`] if a parameter is not finite.
    ///
    /// ```
    /// use adaptid_core::Plant;
    /// use adaptid_mems::Nondimensional;
    /// use nalgebra::{Vector2, Vector4};
    /// let plant = Nondimensional::paper().plant()?;
    /// let xdot = plant.derivative(0.0, &Vector4::zeros(), &Vector2::new(1.0, 2.0));
    /// assert_eq!(xdot, Vector4::new(0.0, 1.0, 0.0, 2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn plant(&self) -> Result<LinearPlant<f64, STATES, INPUTS>, Error> {
        LinearPlant::new(self.system_matrix(), Self::input_matrix())
    }
}
