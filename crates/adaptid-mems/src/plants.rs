//! The three gyroscope models, each usable as the "true" plant of a simulation:
//! the nondimensional ideal model (2.6) ([`IdealPlant`]), the dimensional model
//! with fabrication defects (2.5) ([`DefectPlant`]) and the fuller model (2.4)
//! with Ω_x, Ω_y, the centrifugal and the Euler forces ([`FullPlant`]); plus a
//! time-varying angular rate Ω_z(t) ([`RateProfile`]) and [`Nondimensionalised`],
//! which presents an SI plant in the identifier's nondimensional units.
//!
//! States are (x, ẋ, y, ẏ); inputs (u_x, u_y) are forces on the two axes.

use adaptid_core::Plant;
use nalgebra::{Vector2, Vector4};

use crate::{Nondimensional, Physical, PhysicalError, Scales};

/// An angular rate Ω_z(t), in whatever units its plant uses (rad/s and s for the
/// SI models, units of ω₀ and 1/ω₀ for the nondimensional one).
///
/// ```
/// use adaptid_mems::RateProfile;
/// let step = RateProfile::Step { before: 0.1, after: 0.2, at: 5.0 };
/// assert_eq!((step.value(4.9), step.value(5.0)), (0.1, 0.2));
/// let sine = RateProfile::Sinusoid { mean: 0.1, amplitude: 0.05, frequency: 0.5 };
/// assert_eq!(sine.value(0.0), 0.1);
/// assert_eq!(sine.derivative(0.0), 0.025); // a·ω cos(0)
/// // 100 rad/s stepping to 150 rad/s at 10 ms, in the paper's units:
/// let si = RateProfile::Step { before: 100.0, after: 150.0, at: 0.01 };
/// assert_eq!(si.nondimensionalise(1e3), RateProfile::Step { before: 0.1, after: 0.15, at: 10.0 });
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum RateProfile {
    /// A constant rate.
    Constant(f64),
    /// `before` for t < `at`, `after` from `at` on.
    Step {
        /// The rate before the step.
        before: f64,
        /// The rate from the step on.
        after: f64,
        /// The time of the step.
        at: f64,
    },
    /// mean + amplitude · sin(frequency · t), frequency in rad per time unit.
    Sinusoid {
        /// The mean rate.
        mean: f64,
        /// The amplitude of the oscillation.
        amplitude: f64,
        /// Its angular frequency.
        frequency: f64,
    },
}

impl RateProfile {
    /// Ω_z at time `t`.
    ///
    /// ```
    /// use adaptid_mems::RateProfile;
    /// assert_eq!(RateProfile::Constant(0.1).value(123.0), 0.1);
    /// ```
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Self::Constant(w) => w,
            Self::Step { before, after, at } => {
                if t < at {
                    before
                } else {
                    after
                }
            }
            Self::Sinusoid {
                mean,
                amplitude,
                frequency,
            } => mean + amplitude * (frequency * t).sin(),
        }
    }

    /// dΩ_z/dt at time `t`, for the Euler force of [`FullPlant`]. A step's
    /// derivative is an impulse at the step and 0 elsewhere; the impulse is left
    /// out, so a step changes the rate without kicking the proof mass.
    ///
    /// ```
    /// use adaptid_mems::RateProfile;
    /// // A step changes the rate without an impulse in dΩ/dt.
    /// assert_eq!(RateProfile::Step { before: 0.1, after: 0.2, at: 1.0 }.derivative(1.0), 0.0);
    /// ```
    pub fn derivative(&self, t: f64) -> f64 {
        match *self {
            Self::Constant(_) | Self::Step { .. } => 0.0,
            Self::Sinusoid {
                amplitude,
                frequency,
                ..
            } => amplitude * frequency * (frequency * t).cos(),
        }
    }

    /// The same profile in nondimensional units, for an SI profile (rad/s, s)
    /// and reference frequency `omega0` (rad/s): rates divided by ω₀, times
    /// multiplied by ω₀, frequencies divided by ω₀.
    ///
    /// ```
    /// use adaptid_mems::RateProfile;
    /// let si = RateProfile::Sinusoid { mean: 100.0, amplitude: 20.0, frequency: 500.0 };
    /// // rad/s → units of ω₀; rad/s of modulation → rad per time unit.
    /// assert_eq!(si.nondimensionalise(1e3), RateProfile::Sinusoid { mean: 0.1, amplitude: 0.02, frequency: 0.5 });
    /// ```
    pub fn nondimensionalise(&self, omega0: f64) -> Self {
        match *self {
            Self::Constant(w) => Self::Constant(w / omega0),
            Self::Step { before, after, at } => Self::Step {
                before: before / omega0,
                after: after / omega0,
                at: at * omega0,
            },
            Self::Sinusoid {
                mean,
                amplitude,
                frequency,
            } => Self::Sinusoid {
                mean: mean / omega0,
                amplitude: amplitude / omega0,
                frequency: frequency / omega0,
            },
        }
    }

    fn check(&self) -> Result<(), PhysicalError> {
        let values: &[(&'static str, f64)] = match self {
            Self::Constant(w) => &[("omega_z", *w)],
            Self::Step { before, after, at } => &[
                ("omega_z before the step", *before),
                ("omega_z after the step", *after),
                ("step time", *at),
            ],
            Self::Sinusoid {
                mean,
                amplitude,
                frequency,
            } => &[
                ("omega_z mean", *mean),
                ("omega_z amplitude", *amplitude),
                ("omega_z frequency", *frequency),
            ],
        };
        for &(name, value) in values {
            if !value.is_finite() {
                return Err(PhysicalError::NonFinite { name, value });
            }
        }
        Ok(())
    }
}

/// The nondimensional ideal model (2.6) with a possibly time-varying Ω_z(t):
/// ẋ = A(Ω_z(t)) x + B u, A of (2.8). Time in 1/ω₀, lengths in q₀.
///
/// With a constant rate it is [`Nondimensional::plant`].
///
/// ```
/// use adaptid_core::Plant;
/// use adaptid_mems::{IdealPlant, Nondimensional, RateProfile};
/// use nalgebra::{Vector2, Vector4};
/// let g = Nondimensional::paper();
/// let plant = IdealPlant::new(g, RateProfile::Step { before: 0.1, after: 0.3, at: 1.0 })?;
/// let (x, u) = (Vector4::new(0.0, 1.0, 0.0, 0.0), Vector2::zeros());
/// // The Coriolis term −2Ω_z ẋ in ÿ follows the step.
/// assert!((plant.derivative(0.5, &x, &u)[3] - (-0.002 - 0.2)).abs() < 1e-15);
/// assert!((plant.derivative(1.5, &x, &u)[3] - (-0.002 - 0.6)).abs() < 1e-15);
/// # Ok::<(), adaptid_mems::PhysicalError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealPlant {
    parameters: Nondimensional,
    rate: RateProfile,
}

impl IdealPlant {
    /// The model with `parameters` (its `omega_z` is replaced by `rate`).
    ///
    /// ```
    /// use adaptid_mems::{IdealPlant, Nondimensional, RateProfile};
    /// let g = Nondimensional { wx2: f64::NAN, ..Nondimensional::paper() };
    /// assert!(IdealPlant::new(g, RateProfile::Constant(0.1)).is_err());
    /// ```
    ///
    /// # Errors
    /// [`PhysicalError::NonFinite`] naming a non-finite parameter.
    pub fn new(parameters: Nondimensional, rate: RateProfile) -> Result<Self, PhysicalError> {
        let p = parameters;
        for (name, value) in [
            ("wx2", p.wx2),
            ("wy2", p.wy2),
            ("wxy", p.wxy),
            ("dxx", p.dxx),
            ("dyy", p.dyy),
            ("dxy", p.dxy),
        ] {
            if !value.is_finite() {
                return Err(PhysicalError::NonFinite { name, value });
            }
        }
        rate.check()?;
        Ok(Self {
            parameters: Nondimensional {
                omega_z: rate.value(0.0),
                ..parameters
            },
            rate,
        })
    }

    /// The parameters at time `t` (Ω_z = Ω_z(t)).
    ///
    /// ```
    /// use adaptid_mems::{IdealPlant, Nondimensional, RateProfile};
    /// let plant = IdealPlant::new(Nondimensional::paper(), RateProfile::Step { before: 0.1, after: 0.3, at: 1.0 })?;
    /// assert_eq!((plant.parameters_at(0.0).omega_z, plant.parameters_at(2.0).omega_z), (0.1, 0.3));
    /// assert_eq!(plant.rate().value(2.0), 0.3);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn parameters_at(&self, t: f64) -> Nondimensional {
        Nondimensional {
            omega_z: self.rate.value(t),
            ..self.parameters
        }
    }

    /// The rate profile.
    ///
    /// ```
    /// use adaptid_mems::{IdealPlant, Nondimensional, RateProfile};
    /// let plant = IdealPlant::new(Nondimensional::paper(), RateProfile::Constant(0.1))?;
    /// assert_eq!(plant.rate(), &RateProfile::Constant(0.1));
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn rate(&self) -> &RateProfile {
        &self.rate
    }
}

impl Plant<f64, nalgebra::Const<4>, nalgebra::Const<2>> for IdealPlant {
    fn derivative(&self, t: f64, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector4<f64> {
        let p = self.parameters_at(t);
        p.system_matrix() * x + Nondimensional::input_matrix() * u
    }
}

/// The dimensional model with fabrication defects (2.5), in SI units
/// (state in m and m/s, time in s, forces in N):
///
/// m ẍ + d_xx ẋ + d_xy ẏ + k_xx x + k_xy y = u_x + 2 m Ω_z ẏ,
/// m ÿ + d_xy ẋ + d_yy ẏ + k_xy x + k_yy y = u_y − 2 m Ω_z ẋ,
///
/// with Ω_z(t) from a [`RateProfile`] in rad/s. Ω_x and Ω_y are ignored.
///
/// ```
/// use adaptid_core::Plant;
/// use adaptid_mems::{DefectPlant, Physical, RateProfile};
/// use nalgebra::{Vector2, Vector4};
/// let g = Physical::paper();
/// let plant = DefectPlant::new(g, RateProfile::Constant(g.omega_z))?;
/// let xdot = plant.derivative(0.0, &Vector4::new(1e-6, 0.0, 0.0, 0.0), &Vector2::zeros());
/// assert!((xdot[1] + g.k_xx * 1e-6 / g.mass).abs() < 1e-9); // ẍ = −k_xx x / m
/// # Ok::<(), adaptid_mems::PhysicalError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefectPlant {
    physical: Physical,
    rate: RateProfile,
}

impl DefectPlant {
    /// The model with `physical` parameters (its `omega_z` is replaced by `rate`).
    ///
    /// ```
    /// use adaptid_mems::{DefectPlant, Physical, RateProfile};
    /// let bad = Physical { mass: -1.0, ..Physical::paper() };
    /// assert!(DefectPlant::new(bad, RateProfile::Constant(100.0)).is_err());
    /// let plant = DefectPlant::new(Physical::paper(), RateProfile::Constant(100.0))?;
    /// assert_eq!(plant.physical().k_xx, 63.955);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    ///
    /// # Errors
    /// As for [`Physical::validate`], and [`PhysicalError::NonFinite`] for the profile.
    pub fn new(physical: Physical, rate: RateProfile) -> Result<Self, PhysicalError> {
        physical.validate()?;
        rate.check()?;
        Ok(Self { physical, rate })
    }

    /// The physical parameters.
    ///
    /// ```
    /// use adaptid_mems::{DefectPlant, Physical, RateProfile};
    /// let plant = DefectPlant::new(Physical::paper(), RateProfile::Constant(100.0))?;
    /// assert_eq!(plant.physical(), &Physical::paper());
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn physical(&self) -> &Physical {
        &self.physical
    }
}

/// ẍ, ÿ of (2.5) plus extra generalised forces, divided by m.
#[inline]
fn defect_accelerations(p: &Physical, wz: f64, x: &Vector4<f64>, u: &Vector2<f64>) -> (f64, f64) {
    let (px, vx, py, vy) = (x[0], x[1], x[2], x[3]);
    let ax =
        (u[0] + 2.0 * p.mass * wz * vy - p.d_xx * vx - p.d_xy * vy - p.k_xx * px - p.k_xy * py)
            / p.mass;
    let ay =
        (u[1] - 2.0 * p.mass * wz * vx - p.d_xy * vx - p.d_yy * vy - p.k_xy * px - p.k_yy * py)
            / p.mass;
    (ax, ay)
}

impl Plant<f64, nalgebra::Const<4>, nalgebra::Const<2>> for DefectPlant {
    fn derivative(&self, t: f64, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector4<f64> {
        let (ax, ay) = defect_accelerations(&self.physical, self.rate.value(t), x, u);
        Vector4::new(x[1], ax, x[3], ay)
    }
}

/// The fuller model: (2.5)'s defects with every rotational force of (2.1)–(2.2)
/// for a proof mass in the x–y plane, in SI units:
///
/// m ẍ + d_xx ẋ + d_xy ẏ + [k_xx − m(Ω_y² + Ω_z²)] x + (k_xy + m Ω_x Ω_y) y − m Ω̇_z y = u_x + 2 m Ω_z ẏ,
/// m ÿ + d_xy ẋ + d_yy ẏ + (k_xy + m Ω_x Ω_y) x + [k_yy − m(Ω_x² + Ω_z²)] y + m Ω̇_z x = u_y − 2 m Ω_z ẋ.
///
/// With k_xy = d_xy = 0, d_xx = d_x, d_yy = d_y, k_xx = k_x, k_yy = k_y and a
/// constant Ω_z this is exactly (2.4). The centrifugal terms (m Ω² and
/// m Ω_x Ω_y) and the Euler force (m Ω̇_z, present only for a time-varying rate)
/// can be switched off; with both off, or with Ω_x = Ω_y = 0 and both off, it is
/// (2.5) term for term. Ω_x and Ω_y are constant (from [`Physical`]); Ω_z
/// follows the profile. The paper's identifier assumes (2.5): this model shows
/// what that assumption costs.
///
/// ```
/// use adaptid_core::Plant;
/// use adaptid_mems::{FullPlant, Physical, RateProfile};
/// use nalgebra::{Vector2, Vector4};
/// let g = Physical { omega_x: 30.0, ..Physical::paper() };
/// let plant = FullPlant::new(g, RateProfile::Constant(g.omega_z))?;
/// let x = Vector4::new(1e-6, 0.0, 0.0, 0.0);
/// let xdot = plant.derivative(0.0, &x, &Vector2::zeros());
/// // centrifugal softening: k_xx − m(Ω_y² + Ω_z²)
/// let expected = -(g.k_xx - g.mass * g.omega_z * g.omega_z) * 1e-6 / g.mass;
/// assert!((xdot[1] - expected).abs() < 1e-9 * expected.abs());
/// # Ok::<(), adaptid_mems::PhysicalError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullPlant {
    physical: Physical,
    rate: RateProfile,
    centrifugal: bool,
    euler: bool,
}

impl FullPlant {
    /// The model with every rotational term on.
    ///
    /// ```
    /// use adaptid_core::Plant;
    /// use adaptid_mems::{DefectPlant, FullPlant, Physical, RateProfile};
    /// use nalgebra::{Vector2, Vector4};
    /// // With Ω_x = Ω_y = 0 and both extra forces off, the fuller model is (2.5).
    /// let g = Physical::paper();
    /// let full = FullPlant::new(g, RateProfile::Constant(g.omega_z))?.centrifugal(false).euler(false);
    /// let defect = DefectPlant::new(g, RateProfile::Constant(g.omega_z))?;
    /// let (x, u) = (Vector4::new(1e-6, 1e-3, -1e-6, 2e-3), Vector2::new(1e-5, 0.0));
    /// let (a, b) = (full.derivative(0.0, &x, &u), defect.derivative(0.0, &x, &u));
    /// assert!((a - b).amax() <= 1e-12 * b.amax());
    /// assert_eq!(full.physical().mass, g.mass);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    ///
    /// # Errors
    /// As for [`Physical::validate`], and [`PhysicalError::NonFinite`] for the profile.
    pub fn new(physical: Physical, rate: RateProfile) -> Result<Self, PhysicalError> {
        physical.validate()?;
        rate.check()?;
        Ok(Self {
            physical,
            rate,
            centrifugal: true,
            euler: true,
        })
    }

    /// Whether the centrifugal terms m(Ω_y² + Ω_z²), m(Ω_x² + Ω_z²), m Ω_x Ω_y are included.
    ///
    /// ```
    /// use adaptid_core::Plant;
    /// use adaptid_mems::{FullPlant, Physical, RateProfile};
    /// use nalgebra::{Vector2, Vector4};
    /// let g = Physical::paper();
    /// let x = Vector4::new(1e-6, 0.0, 0.0, 0.0);
    /// let with = FullPlant::new(g, RateProfile::Constant(g.omega_z))?;
    /// let without = with.clone().centrifugal(false);
    /// // The centrifugal term m Ω_z² x softens the x spring.
    /// let d = with.derivative(0.0, &x, &Vector2::zeros())[1] - without.derivative(0.0, &x, &Vector2::zeros())[1];
    /// assert!((d - g.omega_z * g.omega_z * 1e-6).abs() < 1e-12);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn centrifugal(mut self, on: bool) -> Self {
        self.centrifugal = on;
        self
    }

    /// Whether the Euler force m Ω̇_z × r is included.
    ///
    /// ```
    /// use adaptid_core::Plant;
    /// use adaptid_mems::{FullPlant, Physical, RateProfile};
    /// use nalgebra::{Vector2, Vector4};
    /// let g = Physical::paper();
    /// let rate = RateProfile::Sinusoid { mean: 100.0, amplitude: 10.0, frequency: 50.0 };
    /// let x = Vector4::new(0.0, 0.0, 1e-6, 0.0);
    /// let with = FullPlant::new(g, rate)?.centrifugal(false);
    /// let without = with.clone().euler(false);
    /// // The Euler force −m Ω̇_z y on the x axis, Ω̇_z(0) = 500 rad/s².
    /// let d = with.derivative(0.0, &x, &Vector2::zeros())[1] - without.derivative(0.0, &x, &Vector2::zeros())[1];
    /// assert!((d - 500.0 * 1e-6).abs() < 1e-12);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn euler(mut self, on: bool) -> Self {
        self.euler = on;
        self
    }

    /// The physical parameters.
    ///
    /// ```
    /// use adaptid_mems::{FullPlant, Physical, RateProfile};
    /// let plant = FullPlant::new(Physical::paper(), RateProfile::Constant(100.0))?;
    /// assert_eq!(plant.physical().k_yy, 95.92);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn physical(&self) -> &Physical {
        &self.physical
    }
}

impl Plant<f64, nalgebra::Const<4>, nalgebra::Const<2>> for FullPlant {
    fn derivative(&self, t: f64, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector4<f64> {
        let p = &self.physical;
        let wz = self.rate.value(t);
        let (mut ax, mut ay) = defect_accelerations(p, wz, x, u);
        let (px, py) = (x[0], x[2]);
        if self.centrifugal {
            // −m Ω × (Ω × r) for r = (x, y, 0), divided by m (2.2).
            let (wx, wy) = (p.omega_x, p.omega_y);
            ax += (wy * wy + wz * wz) * px - wx * wy * py;
            ay += (wx * wx + wz * wz) * py - wx * wy * px;
        }
        if self.euler {
            // −m Ω̇ × r with only Ω_z varying, divided by m (2.2).
            let dwz = self.rate.derivative(t);
            ax += dwz * py;
            ay -= dwz * px;
        }
        Vector4::new(x[1], ax, x[3], ay)
    }
}

/// An SI plant seen in nondimensional units (theory §6): τ = ω₀ t, states
/// scaled by [`Scales::state_to_nondimensional`], forces by m ω₀² q₀. Its
/// derivative is d x̃/dτ = S f(τ/ω₀, S⁻¹ x̃, m ω₀² q₀ ũ) / ω₀, so any SI plant can
/// be the "true" plant of the paper's nondimensional identifier.
///
/// ```
/// use adaptid_core::Plant;
/// use adaptid_mems::{DefectPlant, Nondimensionalised, Physical, RateProfile, Scales};
/// use nalgebra::{Vector2, Vector4};
/// let g = Physical::paper();
/// let si = DefectPlant::new(g, RateProfile::Constant(g.omega_z))?;
/// let plant = Nondimensionalised::new(si, g.mass, Scales::paper())?;
/// let nd = g.nondimensionalise(&Scales::paper())?.plant().unwrap();
/// let (x, u) = (Vector4::new(1.0, -2.0, 0.5, 3.0), Vector2::new(400.0, -100.0));
/// let (a, b) = (plant.derivative(0.0, &x, &u), nd.derivative(0.0, &x, &u));
/// assert!((a - b).amax() < 1e-9 * b.amax());
/// # Ok::<(), adaptid_mems::PhysicalError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nondimensionalised<Pl> {
    plant: Pl,
    mass: f64,
    scales: Scales,
}

impl<Pl: Plant<f64, nalgebra::Const<4>, nalgebra::Const<2>>> Nondimensionalised<Pl> {
    /// The SI `plant` of proof mass `mass` (kg), seen through `scales`.
    ///
    /// ```
    /// use adaptid_mems::{DefectPlant, Nondimensionalised, Physical, RateProfile, Scales};
    /// let g = Physical::paper();
    /// let si = DefectPlant::new(g, RateProfile::Constant(g.omega_z))?;
    /// assert!(Nondimensionalised::new(si.clone(), 0.0, Scales::paper()).is_err());
    /// let plant = Nondimensionalised::new(si, g.mass, Scales::paper())?;
    /// assert_eq!(plant.inner().physical().mass, g.mass);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    ///
    /// # Errors
    /// [`PhysicalError::NotPositive`] or [`PhysicalError::NonFinite`] for `mass`.
    pub fn new(plant: Pl, mass: f64, scales: Scales) -> Result<Self, PhysicalError> {
        if !mass.is_finite() {
            return Err(PhysicalError::NonFinite {
                name: "mass",
                value: mass,
            });
        }
        if mass <= 0.0 {
            return Err(PhysicalError::NotPositive {
                name: "mass",
                value: mass,
            });
        }
        Ok(Self {
            plant,
            mass,
            scales,
        })
    }

    /// The SI plant inside.
    ///
    /// ```
    /// use adaptid_mems::{DefectPlant, Nondimensionalised, Physical, RateProfile, Scales};
    /// let g = Physical::paper();
    /// let plant = Nondimensionalised::new(DefectPlant::new(g, RateProfile::Constant(g.omega_z))?, g.mass, Scales::paper())?;
    /// assert_eq!(plant.inner().physical().omega_z, 100.0);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    pub fn inner(&self) -> &Pl {
        &self.plant
    }
}

impl<Pl: Plant<f64, nalgebra::Const<4>, nalgebra::Const<2>>>
    Plant<f64, nalgebra::Const<4>, nalgebra::Const<2>> for Nondimensionalised<Pl>
{
    fn derivative(&self, tau: f64, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector4<f64> {
        let w0 = self.scales.omega0();
        let force = self.scales.force_unit(self.mass);
        let xdot = self
            .plant
            .derivative(tau / w0, &self.scales.state_to_si(x), &(u * force));
        self.scales.state_to_nondimensional(&xdot) / w0
    }
}
