//! Spreads on the SI parameters of the gyroscope ([`adaptid_mems::Physical`]).
//!
//! A [`PhysicalStudy`] holds a nominal gyroscope in SI units, the reference
//! scales, and for any of its eight parameters of (2.5) a [`ParameterSpread`]:
//! uniform or normal, of a relative or an absolute width. Each run draws the
//! spread parameters in [`PhysicalParameter::ALL`] order from its generator,
//! and its nondimensional model is
//! [`Physical::nondimensionalise`](adaptid_mems::Physical::nondimensionalise)
//! of the drawn gyroscope: the crate's one map (theory §6).

use adaptid_mems::{Nondimensional, Physical, PhysicalError, Scales};
use rand::RngExt;

use crate::{MonteCarloError, RunRng};

/// A parameter of [`Physical`] that a study may spread: those of the model (2.5)
/// the runs identify (Ω_x and Ω_y have no place in it).
///
/// ```
/// use adaptid_montecarlo::physical::PhysicalParameter;
/// use adaptid_mems::Physical;
/// let k = PhysicalParameter::from_name("k_xy").unwrap();
/// let mut g = Physical::paper();
/// assert_eq!(k.get(&g), 12.779);
/// k.set(&mut g, 13.0);
/// assert_eq!((g.k_xy, k.name()), (13.0, "k_xy"));
/// assert!(PhysicalParameter::from_name("mass_x").is_none());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PhysicalParameter {
    /// m, kg.
    Mass,
    /// k_xx, N/m.
    KXx,
    /// k_yy, N/m.
    KYy,
    /// k_xy, N/m.
    KXy,
    /// d_xx, N·s/m.
    DXx,
    /// d_yy, N·s/m.
    DYy,
    /// d_xy, N·s/m.
    DXy,
    /// Ω_z, rad/s.
    OmegaZ,
}

impl PhysicalParameter {
    /// Every parameter, in the order of [`Physical`]'s fields: the order of the
    /// draws, of the columns of runs.csv and of the tables.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalParameter;
    /// assert_eq!(PhysicalParameter::ALL.len(), 8);
    /// assert_eq!(PhysicalParameter::ALL[0].name(), "mass");
    /// ```
    pub const ALL: [Self; 8] = [
        Self::Mass,
        Self::KXx,
        Self::KYy,
        Self::KXy,
        Self::DXx,
        Self::DYy,
        Self::DXy,
        Self::OmegaZ,
    ];

    /// The field name of [`Physical`].
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalParameter;
    /// assert_eq!(PhysicalParameter::OmegaZ.name(), "omega_z");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Self::Mass => "mass",
            Self::KXx => "k_xx",
            Self::KYy => "k_yy",
            Self::KXy => "k_xy",
            Self::DXx => "d_xx",
            Self::DYy => "d_yy",
            Self::DXy => "d_xy",
            Self::OmegaZ => "omega_z",
        }
    }

    /// The parameter of a field name, `None` for any other name.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalParameter;
    /// assert_eq!(PhysicalParameter::from_name("d_xy"), Some(PhysicalParameter::DXy));
    /// ```
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The names of [`ALL`](Self::ALL), comma-separated: for error messages.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalParameter;
    /// assert!(PhysicalParameter::names().starts_with("mass, k_xx, k_yy"));
    /// ```
    pub fn names() -> String {
        Self::ALL.map(Self::name).join(", ")
    }

    /// Its value in `g`.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalParameter;
    /// assert_eq!(PhysicalParameter::Mass.get(&adaptid_mems::Physical::paper()), 1.8e-7);
    /// ```
    pub fn get(self, g: &Physical) -> f64 {
        match self {
            Self::Mass => g.mass,
            Self::KXx => g.k_xx,
            Self::KYy => g.k_yy,
            Self::KXy => g.k_xy,
            Self::DXx => g.d_xx,
            Self::DYy => g.d_yy,
            Self::DXy => g.d_xy,
            Self::OmegaZ => g.omega_z,
        }
    }

    /// Sets its value in `g`.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalParameter;
    /// let mut g = adaptid_mems::Physical::paper();
    /// PhysicalParameter::OmegaZ.set(&mut g, 50.0);
    /// assert_eq!(g.omega_z, 50.0);
    /// ```
    pub fn set(self, g: &mut Physical, value: f64) {
        let field = match self {
            Self::Mass => &mut g.mass,
            Self::KXx => &mut g.k_xx,
            Self::KYy => &mut g.k_yy,
            Self::KXy => &mut g.k_xy,
            Self::DXx => &mut g.d_xx,
            Self::DYy => &mut g.d_yy,
            Self::DXy => &mut g.d_xy,
            Self::OmegaZ => &mut g.omega_z,
        };
        *field = value;
    }
}

/// The shape of a spread.
///
/// ```
/// use adaptid_montecarlo::physical::Shape;
/// assert_eq!(Shape::Uniform.name(), "uniform");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// Uniform on (−w, w): w is the half-width.
    Uniform,
    /// Normal N(0, w²): w is the standard deviation.
    Normal,
}

impl Shape {
    /// "uniform" or "normal", as the scenario file writes it.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::Shape;
    /// assert_eq!(Shape::Normal.name(), "normal");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Self::Uniform => "uniform",
            Self::Normal => "normal",
        }
    }
}

/// The spread of one parameter: the drawn value is x₀·(1 + δ) for a
/// [`relative`](Self::relative) width and x₀ + δ for an absolute one, x₀ the
/// nominal value and δ from [`shape`](Self::shape) of width
/// [`width`](Self::width) (in the parameter's SI unit when absolute).
///
/// ```
/// use adaptid_montecarlo::physical::{ParameterSpread, Shape};
/// use adaptid_montecarlo::run_rng;
/// let s = ParameterSpread { shape: Shape::Uniform, relative: true, width: 0.05 };
/// let x = s.draw(100.0, &mut run_rng(1, 0));
/// assert!((95.0..105.0).contains(&x));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterSpread {
    /// Uniform or normal.
    pub shape: Shape,
    /// Relative to the nominal value (`true`) or absolute, in SI units.
    pub relative: bool,
    /// The half-width (uniform) or standard deviation (normal), ≥ 0.
    pub width: f64,
}

impl ParameterSpread {
    /// A draw around `nominal`. A width of 0 draws nothing and returns `nominal`.
    ///
    /// The normal deviate is Box–Muller's cosine branch on two uniforms of
    /// `rng` (u₁ ∈ (0, 1], so ln u₁ is finite).
    ///
    /// ```
    /// use adaptid_montecarlo::physical::{ParameterSpread, Shape};
    /// use adaptid_montecarlo::run_rng;
    /// let s = ParameterSpread { shape: Shape::Normal, relative: false, width: 2.0 };
    /// let mut rng = run_rng(3, 0);
    /// let xs: Vec<f64> = (0..4000).map(|_| s.draw(10.0, &mut rng)).collect();
    /// let mean = xs.iter().sum::<f64>() / 4000.0;
    /// assert!((mean - 10.0).abs() < 0.2); // 5 standard errors of 2/√4000
    /// ```
    pub fn draw(&self, nominal: f64, rng: &mut RunRng) -> f64 {
        if self.width == 0.0 {
            return nominal;
        }
        let delta = match self.shape {
            Shape::Uniform => rng.random_range(-self.width..self.width),
            Shape::Normal => {
                let u1 = 1.0 - rng.random::<f64>();
                let u2: f64 = rng.random();
                self.width * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            }
        };
        if self.relative {
            nominal * (1.0 + delta)
        } else {
            nominal + delta
        }
    }
}

/// A study over a nominal SI gyroscope: the spread of each parameter, `None`
/// for one held at its nominal value.
///
/// ```
/// use adaptid_montecarlo::physical::{ParameterSpread, PhysicalParameter, PhysicalStudy, Shape};
/// use adaptid_montecarlo::run_rng;
/// let mut study = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
/// study.set(PhysicalParameter::KXy, ParameterSpread { shape: Shape::Uniform, relative: true, width: 0.2 });
/// let g = study.draw(&mut run_rng(7, 0));
/// assert!((g.k_xy / 12.779 - 1.0).abs() < 0.2);
/// assert_eq!(g.k_xx, 63.955); // not spread
/// assert_eq!(study.spread_parameters(), vec![PhysicalParameter::KXy]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalStudy {
    /// The nominal gyroscope.
    pub nominal: Physical,
    /// q₀ and ω₀ of the nondimensionalisation.
    pub scales: Scales,
    /// The spread of each parameter, indexed as [`PhysicalParameter::ALL`].
    pub spread: [Option<ParameterSpread>; 8],
}

impl PhysicalStudy {
    /// No spread at all around `nominal`.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalStudy;
    /// let s = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
    /// assert!(s.spread_parameters().is_empty());
    /// ```
    pub fn new(nominal: Physical, scales: Scales) -> Self {
        Self {
            nominal,
            scales,
            spread: [None; 8],
        }
    }

    /// Sets the spread of `parameter`.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::{ParameterSpread, PhysicalParameter, PhysicalStudy, Shape};
    /// let mut s = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
    /// s.set(PhysicalParameter::Mass, ParameterSpread { shape: Shape::Normal, relative: true, width: 0.01 });
    /// assert!(s.spread[0].is_some());
    /// ```
    pub fn set(&mut self, parameter: PhysicalParameter, spread: ParameterSpread) {
        self.spread[parameter as usize] = Some(spread);
    }

    /// The parameters with a spread, in [`PhysicalParameter::ALL`] order.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalStudy;
    /// let s = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
    /// assert_eq!(s.spread_parameters().len(), 0);
    /// ```
    pub fn spread_parameters(&self) -> Vec<PhysicalParameter> {
        PhysicalParameter::ALL
            .into_iter()
            .filter(|&p| self.spread[p as usize].is_some())
            .collect()
    }

    /// The nominal gyroscope's nondimensional model.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalStudy;
    /// let s = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
    /// assert!((s.nominal_model()?.omega_z - 0.1).abs() < 1e-15);
    /// # Ok::<(), adaptid_mems::PhysicalError>(())
    /// ```
    ///
    /// # Errors
    /// As [`Physical::nondimensionalise`].
    pub fn nominal_model(&self) -> Result<Nondimensional, PhysicalError> {
        self.nominal.nondimensionalise(&self.scales)
    }

    /// Checks the nominal gyroscope and every width (finite, ≥ 0).
    ///
    /// ```
    /// use adaptid_montecarlo::physical::{ParameterSpread, PhysicalParameter, PhysicalStudy, Shape};
    /// use adaptid_montecarlo::MonteCarloError;
    /// let mut s = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
    /// assert!(s.validate().is_ok());
    /// s.set(PhysicalParameter::KXx, ParameterSpread { shape: Shape::Uniform, relative: true, width: -0.1 });
    /// assert!(matches!(s.validate(), Err(MonteCarloError::OutOfRange { name: "spread.k_xx", .. })));
    /// ```
    ///
    /// # Errors
    /// [`MonteCarloError::OutOfRange`] naming `spread.<parameter>` for a bad
    /// width; [`MonteCarloError::NominalPhysical`] for a nominal gyroscope
    /// that is not physical.
    pub fn validate(&self) -> Result<(), MonteCarloError> {
        self.nominal_model()
            .map_err(MonteCarloError::NominalPhysical)?;
        for p in PhysicalParameter::ALL {
            if let Some(s) = &self.spread[p as usize] {
                if !(s.width.is_finite() && s.width >= 0.0) {
                    return Err(MonteCarloError::OutOfRange {
                        name: SPREAD_NAMES[p as usize],
                        value: s.width,
                        expected: "a width that is finite and ≥ 0",
                    });
                }
            }
        }
        Ok(())
    }

    /// A gyroscope drawn from `rng`: the spread parameters in
    /// [`PhysicalParameter::ALL`] order, the others nominal. Not validated:
    /// [`model`](Self::model) does that.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalStudy;
    /// use adaptid_montecarlo::run_rng;
    /// let s = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
    /// assert_eq!(s.draw(&mut run_rng(1, 1)), adaptid_mems::Physical::paper());
    /// ```
    pub fn draw(&self, rng: &mut RunRng) -> Physical {
        let mut g = self.nominal;
        for p in PhysicalParameter::ALL {
            if let Some(s) = &self.spread[p as usize] {
                p.set(&mut g, s.draw(p.get(&self.nominal), rng));
            }
        }
        g
    }

    /// The nondimensional model of a drawn gyroscope `g` of run `run`.
    ///
    /// ```
    /// use adaptid_montecarlo::physical::PhysicalStudy;
    /// use adaptid_montecarlo::MonteCarloError;
    /// let s = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
    /// let bad = adaptid_mems::Physical { mass: -1e-9, ..adaptid_mems::Physical::paper() };
    /// let err = s.model(17, &bad).unwrap_err();
    /// assert!(matches!(err, MonteCarloError::DrawnPhysical { run: 17, .. }));
    /// assert!(err.to_string().starts_with("run 17: "));
    /// ```
    ///
    /// # Errors
    /// [`MonteCarloError::DrawnPhysical`] naming the run and the parameter
    /// when `g` is not physical (a mass ≤ 0, a stiffness matrix not positive
    /// definite, a negative damping).
    pub fn model(&self, run: usize, g: &Physical) -> Result<Nondimensional, MonteCarloError> {
        g.nondimensionalise(&self.scales)
            .map_err(|source| MonteCarloError::DrawnPhysical { run, source })
    }
}

/// `spread.<name>` of each parameter, for [`MonteCarloError::OutOfRange`].
const SPREAD_NAMES: [&str; 8] = [
    "spread.mass",
    "spread.k_xx",
    "spread.k_yy",
    "spread.k_xy",
    "spread.d_xx",
    "spread.d_yy",
    "spread.d_xy",
    "spread.omega_z",
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_rng;

    #[test]
    fn names_round_trip_and_index_the_spread_table() {
        for (k, p) in PhysicalParameter::ALL.into_iter().enumerate() {
            assert_eq!(p as usize, k);
            assert_eq!(PhysicalParameter::from_name(p.name()), Some(p));
            assert_eq!(SPREAD_NAMES[k], format!("spread.{}", p.name()));
            // get and set address the same field
            let mut g = Physical::paper();
            p.set(&mut g, 1234.5);
            assert_eq!(p.get(&g), 1234.5);
            let changed = PhysicalParameter::ALL
                .into_iter()
                .filter(|q| q.get(&g) != q.get(&Physical::paper()))
                .count();
            assert_eq!(changed, 1);
        }
    }

    #[test]
    fn a_uniform_relative_spread_stays_in_its_band_and_a_normal_one_has_its_sd() {
        let uniform = ParameterSpread {
            shape: Shape::Uniform,
            relative: true,
            width: 0.1,
        };
        let normal = ParameterSpread {
            shape: Shape::Normal,
            relative: true,
            width: 0.1,
        };
        let mut rng = run_rng(5, 0);
        let n = 20_000;
        let u: Vec<f64> = (0..n).map(|_| uniform.draw(2.0, &mut rng)).collect();
        assert!(u.iter().all(|&x| (1.8..2.2).contains(&x)));
        let z: Vec<f64> = (0..n).map(|_| normal.draw(2.0, &mut rng)).collect();
        let mean = z.iter().sum::<f64>() / n as f64;
        let sd = (z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        // sd of the draws is 0.1·2 = 0.2; its standard error is 0.2/√(2n) = 0.001.
        assert!((sd - 0.2).abs() < 0.005, "{sd}");
        assert!((mean - 2.0).abs() < 0.01, "{mean}");
    }

    #[test]
    fn a_negative_drawn_mass_names_the_run() {
        let mut s = PhysicalStudy::new(Physical::paper(), Scales::paper());
        // σ = 2·m: about 30 % of the draws are negative.
        s.set(
            PhysicalParameter::Mass,
            ParameterSpread {
                shape: Shape::Normal,
                relative: true,
                width: 2.0,
            },
        );
        let failed = (0..50)
            .filter_map(|i| s.model(i, &s.draw(&mut run_rng(1, i))).err())
            .next()
            .expect("some draw is negative");
        match failed {
            MonteCarloError::DrawnPhysical { source, .. } => {
                assert!(matches!(
                    source,
                    PhysicalError::NotPositive { name: "mass", .. }
                ))
            }
            other => panic!("{other}"),
        }
    }
}
