//! Physical parameters in SI units, the reference scales, and the
//! nondimensionalisation of (2.5) into (2.6) (theory §6) with its inverse.
//!
//! Units: mass in kg, stiffness in N/m, damping in N·s/m, angular rates in rad/s,
//! lengths in m, time in s, forces in N. The nondimensional model measures
//! lengths in q₀, time in 1/ω₀ (τ = ω₀ t) and forces in m ω₀² q₀.

use thiserror::Error;

use crate::Nondimensional;

/// A physical parameter that failed validation, and why.
///
/// ```
/// use adaptid_mems::{Physical, PhysicalError};
/// let bad = Physical { mass: 0.0, ..Physical::paper() };
/// let err = bad.validate().unwrap_err();
/// assert_eq!(err, PhysicalError::NotPositive { name: "mass", value: 0.0 });
/// assert!(err.to_string().contains("mass"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[non_exhaustive]
pub enum PhysicalError {
    /// A value is NaN or infinite.
    #[error("{name} must be finite, got {value}")]
    NonFinite {
        /// Which parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A value that must be strictly positive (the mass, q₀, ω₀) is not.
    #[error("{name} must be > 0, got {value}")]
    NotPositive {
        /// Which parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A damping coefficient is negative: the plant would gain energy.
    #[error("{name} must be >= 0 (a damping coefficient), got {value}")]
    NegativeDamping {
        /// Which parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A symmetric 2×2 matrix that must be positive definite is not: the
    /// stiffness [[k_xx, k_xy], [k_xy, k_yy]] (an unstable spring), or the
    /// damping [[d_xx, d_xy], [d_xy, d_yy]].
    #[error("{name} = [[{a}, {b}], [{b}, {c}]] is not positive definite: its smallest eigenvalue is {min_eigenvalue:.4e}")]
    NotPositiveDefinite {
        /// Which matrix.
        name: &'static str,
        /// Entry (0, 0).
        a: f64,
        /// Entry (0, 1) = (1, 0).
        b: f64,
        /// Entry (1, 1).
        c: f64,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
}

/// The smaller eigenvalue of the symmetric matrix [[a, b], [b, c]].
fn min_eigenvalue_2x2(a: f64, b: f64, c: f64) -> f64 {
    let mean = 0.5 * (a + c);
    let radius = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    mean - radius
}

fn finite(name: &'static str, value: f64) -> Result<f64, PhysicalError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PhysicalError::NonFinite { name, value })
    }
}

fn positive(name: &'static str, value: f64) -> Result<f64, PhysicalError> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(PhysicalError::NotPositive { name, value })
    }
}

fn damping(name: &'static str, value: f64) -> Result<f64, PhysicalError> {
    finite(name, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(PhysicalError::NegativeDamping { name, value })
    }
}

/// The reference scales of the nondimensionalisation: a length q₀ (m) and a
/// frequency ω₀ (rad/s). One unit of nondimensional time is 1/ω₀ s.
///
/// ```
/// use adaptid_mems::Scales;
/// let s = Scales::paper();
/// assert_eq!((s.q0(), s.omega0()), (1e-6, 1e3));
/// assert_eq!(s.time_unit(), 1e-3); // one time unit is 1 ms
/// assert!((s.force_unit(1.8e-7) - 1.8e-7).abs() < 1e-22); // m ω₀² q₀ in N
/// assert!(Scales::new(0.0, 1e3).is_err());
/// # Ok::<(), adaptid_mems::PhysicalError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    q0: f64,
    omega0: f64,
}

impl Scales {
    /// Scales from q₀ in m and ω₀ in rad/s.
    ///
    /// ```
    /// use adaptid_mems::{PhysicalError, Scales};
    /// let s = Scales::new(2e-6, 500.0)?;
    /// assert_eq!(s.time_unit(), 2e-3);
    /// assert!(matches!(Scales::new(1e-6, f64::NAN), Err(PhysicalError::NonFinite { .. })));
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    ///
    /// # Errors
    /// [`PhysicalError::NotPositive`] or [`PhysicalError::NonFinite`] naming `q0`
    /// or `omega0`.
    pub fn new(q0: f64, omega0: f64) -> Result<Self, PhysicalError> {
        Ok(Self {
            q0: positive("q0", q0)?,
            omega0: positive("omega0", omega0)?,
        })
    }

    /// The paper's scales: q₀ = 1 µm, ω₀ = 1000 rad/s (theory §6; the paper
    /// writes "1 KHz" but its numbers use 10³ rad/s).
    ///
    /// ```
    /// use adaptid_mems::Scales;
    /// assert_eq!(Scales::paper(), Scales::new(1e-6, 1e3)?);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn paper() -> Self {
        Self {
            q0: 1e-6,
            omega0: 1e3,
        }
    }

    /// The reference length q₀ in m.
    ///
    /// ```
    /// use adaptid_mems::Scales;
    /// assert_eq!(Scales::paper().q0(), 1e-6);
    /// ```
    pub fn q0(&self) -> f64 {
        self.q0
    }

    /// The reference frequency ω₀ in rad/s.
    ///
    /// ```
    /// use adaptid_mems::Scales;
    /// assert_eq!(Scales::paper().omega0(), 1e3);
    /// ```
    pub fn omega0(&self) -> f64 {
        self.omega0
    }

    /// One unit of nondimensional time, 1/ω₀, in s.
    ///
    /// ```
    /// use adaptid_mems::Scales;
    /// // T = 60 time units of the study are 60 ms of real time.
    /// assert!((60.0 * Scales::paper().time_unit() - 0.06).abs() < 1e-15);
    /// ```
    pub fn time_unit(&self) -> f64 {
        1.0 / self.omega0
    }

    /// One unit of nondimensional force, m ω₀² q₀, in N, for proof mass `mass` in kg.
    ///
    /// ```
    /// use adaptid_mems::{Physical, Scales};
    /// // The paper's u = 400 is 400 m ω₀² q₀ = 72 µN.
    /// assert!((400.0 * Scales::paper().force_unit(Physical::paper().mass) - 72e-6).abs() < 1e-15);
    /// ```
    pub fn force_unit(&self, mass: f64) -> f64 {
        mass * self.omega0 * self.omega0 * self.q0
    }

    /// The nondimensional force ũ = u / (m ω₀² q₀) of a force `force` in N.
    ///
    /// ```
    /// use adaptid_mems::Scales;
    /// // The paper's input amplitude 400 is 400 · 1.8e-7 · 10⁶ · 10⁻⁶ N = 72 µN.
    /// assert!((Scales::paper().force_to_nondimensional(72e-6, 1.8e-7) - 400.0).abs() < 1e-9);
    /// ```
    pub fn force_to_nondimensional(&self, force: f64, mass: f64) -> f64 {
        force / self.force_unit(mass)
    }

    /// The nondimensional state (x/q₀, ẋ/(q₀ω₀), y/q₀, ẏ/(q₀ω₀)) of an SI state
    /// (x m, ẋ m/s, y m, ẏ m/s).
    ///
    /// ```
    /// use adaptid_mems::Scales;
    /// use nalgebra::Vector4;
    /// let s = Scales::paper();
    /// let x = Vector4::new(1e-6, 1e-3, 2e-6, 0.0);
    /// assert!((s.state_to_nondimensional(&x) - Vector4::new(1.0, 1.0, 2.0, 0.0)).amax() < 1e-12);
    /// assert!((s.state_to_si(&s.state_to_nondimensional(&x)) - x).amax() < 1e-18);
    /// ```
    pub fn state_to_nondimensional(&self, x: &nalgebra::Vector4<f64>) -> nalgebra::Vector4<f64> {
        let v = self.q0 * self.omega0;
        nalgebra::Vector4::new(x[0] / self.q0, x[1] / v, x[2] / self.q0, x[3] / v)
    }

    /// The SI state of a nondimensional state: the inverse of
    /// [`state_to_nondimensional`](Self::state_to_nondimensional).
    ///
    /// ```
    /// use adaptid_mems::Scales;
    /// use nalgebra::Vector4;
    /// // x̃ = 1 is 1 µm; ẋ̃ = 1 is q₀ω₀ = 1 mm/s.
    /// let si = Scales::paper().state_to_si(&Vector4::new(1.0, 1.0, 0.0, 0.0));
    /// assert!((si - Vector4::new(1e-6, 1e-3, 0.0, 0.0)).amax() < 1e-18);
    /// ```
    pub fn state_to_si(&self, x: &nalgebra::Vector4<f64>) -> nalgebra::Vector4<f64> {
        let v = self.q0 * self.omega0;
        nalgebra::Vector4::new(x[0] * self.q0, x[1] * v, x[2] * self.q0, x[3] * v)
    }
}

/// The gyroscope's physical parameters in SI units, the coefficients of (2.4)
/// and (2.5).
///
/// The fields are public so that a datasheet can be typed in directly; every
/// function that uses them calls [`validate`](Self::validate) first.
///
/// ```
/// use adaptid_mems::{Physical, Scales};
/// let g = Physical::paper();
/// let nd = g.nondimensionalise(&Scales::paper())?;
/// assert!((nd.wx2 - 355.3).abs() < 0.05);      // rounded in the paper to 355.3
/// assert!((nd.omega_z - 0.1).abs() < 1e-15);   // 100 rad/s / 1000 rad/s
/// # Ok::<(), adaptid_mems::PhysicalError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physical {
    /// Proof mass m in kg (> 0).
    pub mass: f64,
    /// Stiffness k_xx in N/m.
    pub k_xx: f64,
    /// Stiffness k_yy in N/m.
    pub k_yy: f64,
    /// Quadrature (cross) stiffness k_xy in N/m.
    pub k_xy: f64,
    /// Damping d_xx in N·s/m (≥ 0).
    pub d_xx: f64,
    /// Damping d_yy in N·s/m (≥ 0).
    pub d_yy: f64,
    /// Quadrature (cross) damping d_xy in N·s/m.
    pub d_xy: f64,
    /// Angular rate Ω_z about the sensing axis, in rad/s.
    pub omega_z: f64,
    /// Angular rate Ω_x in rad/s (only the fuller model (2.4) uses it).
    pub omega_x: f64,
    /// Angular rate Ω_y in rad/s (only the fuller model (2.4) uses it).
    pub omega_y: f64,
}

impl Physical {
    /// The paper's values (4.1) with Ω_z = 100 rad/s and Ω_x = Ω_y = 0:
    /// m = 1.8e−7 kg, k_xx = 63.955, k_yy = 95.92, k_xy = 12.779 N/m,
    /// d_xx = d_yy = 1.8e−6, d_xy = 3.6e−7 N·s/m.
    ///
    /// ```
    /// use adaptid_mems::Physical;
    /// let g = Physical::paper();
    /// assert_eq!((g.mass, g.k_xx, g.omega_z), (1.8e-7, 63.955, 100.0));
    /// g.validate()?;
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn paper() -> Self {
        Self {
            mass: 1.8e-7,
            k_xx: 63.955,
            k_yy: 95.92,
            k_xy: 12.779,
            d_xx: 1.8e-6,
            d_yy: 1.8e-6,
            d_xy: 3.6e-7,
            omega_z: 100.0,
            omega_x: 0.0,
            omega_y: 0.0,
        }
    }

    /// Checks the parameters: every value finite, m > 0, d_xx, d_yy ≥ 0, the
    /// stiffness matrix [[k_xx, k_xy], [k_xy, k_yy]] positive definite (so the
    /// non-rotating plant is a stable spring) and the damping matrix
    /// [[d_xx, d_xy], [d_xy, d_yy]] positive semidefinite (it dissipates energy).
    ///
    /// # Errors
    /// The first failed check, naming the parameter.
    ///
    /// ```
    /// use adaptid_mems::{Physical, PhysicalError};
    /// let p = Physical::paper();
    /// assert!(p.validate().is_ok());
    /// let err = Physical { d_yy: -1e-6, ..p }.validate().unwrap_err();
    /// assert!(matches!(err, PhysicalError::NegativeDamping { name: "d_yy", .. }));
    /// let err = Physical { k_xy: 100.0, ..p }.validate().unwrap_err();
    /// assert!(matches!(err, PhysicalError::NotPositiveDefinite { name: "stiffness", .. }));
    /// let err = Physical { omega_x: f64::NAN, ..p }.validate().unwrap_err();
    /// assert!(matches!(err, PhysicalError::NonFinite { name: "omega_x", .. }));
    /// ```
    pub fn validate(&self) -> Result<(), PhysicalError> {
        positive("mass", self.mass)?;
        finite("k_xx", self.k_xx)?;
        finite("k_yy", self.k_yy)?;
        finite("k_xy", self.k_xy)?;
        damping("d_xx", self.d_xx)?;
        damping("d_yy", self.d_yy)?;
        finite("d_xy", self.d_xy)?;
        finite("omega_z", self.omega_z)?;
        finite("omega_x", self.omega_x)?;
        finite("omega_y", self.omega_y)?;
        let k_min = min_eigenvalue_2x2(self.k_xx, self.k_xy, self.k_yy);
        if k_min <= 0.0 {
            return Err(PhysicalError::NotPositiveDefinite {
                name: "stiffness",
                a: self.k_xx,
                b: self.k_xy,
                c: self.k_yy,
                min_eigenvalue: k_min,
            });
        }
        let d_min = min_eigenvalue_2x2(self.d_xx, self.d_xy, self.d_yy);
        // Semidefinite: an undamped gyroscope is allowed. The tolerance is a few
        // ulps of the entries, so a damping matrix with d_xy² = d_xx·d_yy passes.
        if d_min < -4.0 * f64::EPSILON * self.d_xx.max(self.d_yy) {
            return Err(PhysicalError::NotPositiveDefinite {
                name: "damping",
                a: self.d_xx,
                b: self.d_xy,
                c: self.d_yy,
                min_eigenvalue: d_min,
            });
        }
        Ok(())
    }

    /// The nondimensional parameters of (2.6): ω_x² = k_xx/(mω₀²),
    /// ω_y² = k_yy/(mω₀²), ω_xy = k_xy/(mω₀²), d_ij/(mω₀), Ω_z/ω₀.
    /// Ω_x and Ω_y have no place in (2.6) and are dropped.
    ///
    /// ```
    /// use adaptid_mems::{Physical, Scales};
    /// let g = Physical::paper().nondimensionalise(&Scales::paper())?;
    /// // k_xx/(mω₀²) = 63.955/0.18 = 355.3…, Ω_z/ω₀ = 0.1: the paper rounds to 355.3.
    /// assert!((g.wx2 - 355.3).abs() < 0.01 && (g.omega_z - 0.1).abs() < 1e-15);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    ///
    /// # Errors
    /// As for [`validate`](Self::validate).
    pub fn nondimensionalise(&self, scales: &Scales) -> Result<Nondimensional, PhysicalError> {
        self.validate()?;
        let (m, w0) = (self.mass, scales.omega0);
        let k = m * w0 * w0;
        let d = m * w0;
        Ok(Nondimensional {
            wx2: self.k_xx / k,
            wy2: self.k_yy / k,
            wxy: self.k_xy / k,
            dxx: self.d_xx / d,
            dyy: self.d_yy / d,
            dxy: self.d_xy / d,
            omega_z: self.omega_z / w0,
        })
    }

    /// The inverse map: the SI parameters of a nondimensional parameter set, for
    /// a proof mass `mass` (kg) and the scales it was made with. Works on any
    /// estimate; the result is not validated, because an estimate can be
    /// physically inconsistent (check it with [`validate`](Self::validate)).
    /// Ω_x = Ω_y = 0.
    ///
    /// ```
    /// use adaptid_mems::{Nondimensional, Physical, Scales};
    /// let si = Physical::from_nondimensional(&Nondimensional::paper(), 1.8e-7, &Scales::paper());
    /// assert!((si.omega_z - 100.0).abs() < 1e-12);   // rad/s
    /// assert!((si.k_xy - 12.7782).abs() < 1e-10);    // N/m: 70.99 · 1.8e-7 · 10⁶
    /// assert!((si.d_xy - 3.6e-7).abs() < 1e-20);     // N·s/m
    /// ```
    pub fn from_nondimensional(nd: &Nondimensional, mass: f64, scales: &Scales) -> Self {
        let w0 = scales.omega0;
        let k = mass * w0 * w0;
        let d = mass * w0;
        Self {
            mass,
            k_xx: nd.wx2 * k,
            k_yy: nd.wy2 * k,
            k_xy: nd.wxy * k,
            d_xx: nd.dxx * d,
            d_yy: nd.dyy * d,
            d_xy: nd.dxy * d,
            omega_z: nd.omega_z * w0,
            omega_x: 0.0,
            omega_y: 0.0,
        }
    }
}
