//! The nondimensional gyroscope model (2.6) in the state-space form (2.7)–(2.8).

use adaptid_core::{Affine, Error, FullMatrix, LinearPlant};
use nalgebra::{Matrix4, Matrix4x2, SVector};

/// Number of states: x = (x, ẋ, y, ẏ).
///
/// ```
/// use adaptid_mems::{Nondimensional, STATES};
/// assert_eq!(Nondimensional::paper().system_matrix().nrows(), STATES);
/// ```
pub const STATES: usize = 4;
/// Number of inputs: u = (u_x, u_y).
///
/// ```
/// use adaptid_mems::{Nondimensional, INPUTS};
/// assert_eq!(Nondimensional::input_matrix().ncols(), INPUTS);
/// ```
pub const INPUTS: usize = 2;
/// Parameters of the full-matrix parameterisation: every entry of A.
///
/// ```
/// use adaptid_mems::{GyroFullMatrix, Nondimensional, FULL_MATRIX_PARAMETERS};
/// let theta = GyroFullMatrix::encode(&Nondimensional::paper().system_matrix());
/// assert_eq!(theta.len(), FULL_MATRIX_PARAMETERS);
/// ```
pub const FULL_MATRIX_PARAMETERS: usize = STATES * STATES;

/// The paper's parameterisation of the gyroscope: all 16 entries of A unknown, B known.
///
/// ```
/// use adaptid_core::Parameterisation;
/// use adaptid_mems::{rates, GyroFullMatrix, Nondimensional};
/// let g = Nondimensional::paper();
/// let par = GyroFullMatrix::new(Nondimensional::input_matrix())?;
/// let theta = GyroFullMatrix::encode(&g.system_matrix());
/// // Ω̂ = (A[1][3] − A[3][1])/4 from the full-matrix estimate.
/// assert!((rates::omega_z(&par.matrices(&theta).0) - 0.1).abs() < 1e-15);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub type GyroFullMatrix = FullMatrix<f64, STATES, INPUTS, FULL_MATRIX_PARAMETERS>;

/// Parameters of the physical parameterisation: θ = (ω_x², ω_y², ω_xy, d_xx, d_yy, d_xy, Ω_z).
///
/// ```
/// use adaptid_mems::{Nondimensional, PHYSICAL_PARAMETERS};
/// assert_eq!(Nondimensional::paper().physical_theta().len(), PHYSICAL_PARAMETERS);
/// ```
pub const PHYSICAL_PARAMETERS: usize = 7;

/// The physical parameterisation of theory §1, θ = (ω_x², ω_y², ω_xy, d_xx, d_yy,
/// d_xy, Ω_z), as an affine A(θ) = A₀ + Σ θᵢ Aᵢ with B known; built by
/// [`gyro_physical`]. Ω_z is estimated directly as θ₆.
///
/// ```
/// use adaptid_core::Parameterisation;
/// use adaptid_mems::{gyro_physical, GyroPhysical, Nondimensional};
/// let par: GyroPhysical = gyro_physical();
/// let g = Nondimensional::paper();
/// let (a, _) = par.matrices(&g.physical_theta());
/// assert!((a - g.system_matrix()).amax() < 1e-12);
/// assert_eq!(g.physical_theta()[6], 0.1); // Ω_z is θ₆ itself
/// ```
pub type GyroPhysical = Affine<f64, STATES, INPUTS, PHYSICAL_PARAMETERS>;

/// The physical parameterisation read off (2.8): A₀ holds the kinematic rows
/// (0 1 0 0) and (0 0 0 1), B₀ = B of (2.8), and each parameter's direction
/// matrix puts its coefficient where (2.8) has it, so that
/// A(θ) = [`Nondimensional::system_matrix`] for θ = [`Nondimensional::physical_theta`].
///
/// ```
/// use adaptid_core::Parameterisation;
/// use adaptid_mems::{gyro_physical, Nondimensional};
/// let g = Nondimensional::paper();
/// let (a, b) = gyro_physical().matrices(&g.physical_theta());
/// assert!((a - g.system_matrix()).amax() < 1e-15);
/// assert_eq!(b, Nondimensional::input_matrix());
/// assert_eq!(g.physical_theta()[6], 0.1); // Ω_z
/// ```
pub fn gyro_physical() -> GyroPhysical {
    let a0 = Matrix4::from_fn(|i, j| {
        if (i, j) == (0, 1) || (i, j) == (2, 3) {
            1.0
        } else {
            0.0
        }
    });
    let entry = |cells: &[((usize, usize), f64)]| {
        let mut m = Matrix4::zeros();
        for &(ij, v) in cells {
            m[ij] = v;
        }
        m
    };
    // Row 1 = (−ω_x², −d_xx, −ω_xy, −(d_xy − 2Ω_z)), row 3 = (−ω_xy, −(d_xy + 2Ω_z), −ω_y², −d_yy).
    let directions = [
        entry(&[((1, 0), -1.0)]),                 // ω_x²
        entry(&[((3, 2), -1.0)]),                 // ω_y²
        entry(&[((1, 2), -1.0), ((3, 0), -1.0)]), // ω_xy
        entry(&[((1, 1), -1.0)]),                 // d_xx
        entry(&[((3, 3), -1.0)]),                 // d_yy
        entry(&[((1, 3), -1.0), ((3, 1), -1.0)]), // d_xy
        entry(&[((1, 3), 2.0), ((3, 1), -2.0)]),  // Ω_z
    ];
    Affine::new(
        a0,
        Nondimensional::input_matrix(),
        directions,
        [Matrix4x2::zeros(); PHYSICAL_PARAMETERS],
    )
    .expect("the direction matrices are constants and finite")
}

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
    ///
    /// ```
    /// use adaptid_mems::Nondimensional;
    /// let g = Nondimensional::paper();
    /// assert_eq!((g.wx2, g.wy2, g.omega_z), (355.3, 532.9, 0.1));
    /// // A of (4.2): A[1][3] = −(d_xy − 2Ω_z) = 0.198
    /// assert!((g.system_matrix()[(1, 3)] - 0.198).abs() < 1e-15);
    /// ```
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

    /// θ of the physical parameterisation [`gyro_physical`]:
    /// (ω_x², ω_y², ω_xy, d_xx, d_yy, d_xy, Ω_z).
    ///
    /// ```
    /// use adaptid_mems::Nondimensional;
    /// let g = Nondimensional::paper();
    /// assert_eq!(Nondimensional::from_physical_theta(&g.physical_theta()), g);
    /// ```
    pub fn physical_theta(&self) -> SVector<f64, PHYSICAL_PARAMETERS> {
        SVector::from([
            self.wx2,
            self.wy2,
            self.wxy,
            self.dxx,
            self.dyy,
            self.dxy,
            self.omega_z,
        ])
    }

    /// The parameters from θ of the physical parameterisation (any estimate θ̂).
    ///
    /// ```
    /// use adaptid_mems::Nondimensional;
    /// let g = Nondimensional::paper();
    /// assert_eq!(Nondimensional::from_physical_theta(&g.physical_theta()), g);
    /// ```
    pub fn from_physical_theta(theta: &SVector<f64, PHYSICAL_PARAMETERS>) -> Self {
        Self {
            wx2: theta[0],
            wy2: theta[1],
            wxy: theta[2],
            dxx: theta[3],
            dyy: theta[4],
            dxy: theta[5],
            omega_z: theta[6],
        }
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
