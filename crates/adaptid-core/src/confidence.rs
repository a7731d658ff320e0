//! Confidence for an estimate (theory §8): a covariance beside θ̂, standard
//! errors, intervals at a chosen level, intervals of derived quantities cᵀθ,
//! and the confidence gate that reports an estimate only once its interval is
//! inside a chosen band.
//!
//! - [`Confidence`] holds θ̂, a covariance Σ and the level; it gives
//!   [`standard_errors`](Confidence::standard_errors),
//!   [`interval`](Confidence::interval), [`contains`](Confidence::contains) and
//!   [`combination`](Confidence::combination) (cᵀθ̂ ± q·√(cᵀΣc)).
//! - [`BlockConfidence`] (with `std`) estimates Σ from the measured samples:
//!   it runs the filtered regression z = Φ_fθ of theory §3 beside the
//!   identifier, sums Φ_fᵀz/m² and Φ_fᵀΦ_f/m² over blocks of time longer than
//!   the filters' memory, and forms the delete-one-block jackknife of the
//!   estimate (theory §8): [`least_squares`](BlockConfidence::least_squares)
//!   from the law's Γ(t), [`regression`](BlockConfidence::regression) from the
//!   accumulated information for any law,
//!   [`gradient`](BlockConfidence::gradient) from the block sensitivities of a
//!   normalised-gradient estimate, and the naive
//!   white-noise σ̂²Γ for comparison ([`white_noise`](BlockConfidence::white_noise)).
//! - [`NoiseBootstrap`] (with `std` and `noise`) gives the covariance of any law's
//!   estimate, with any modification: it re-runs the identification on the
//!   measured record with fresh white noise of the record's own level
//!   ([`noise_level`]) added, K times ([`replay`] runs one), and takes the
//!   replicates' spread (theory §8.6). Measured calibrated on the Lyapunov
//!   laws and the normalised gradient, once converged.
//! - [`Confidence::least_squares_bound`] is the hard bound of noise-free least
//!   squares, |cᵀθ̃| ≤ ρ√(cᵀΓc) (theory §8.3); [`PriorBox`] is the sharper
//!   bound for a prior given per parameter, Σⱼ|(Γ₀⁻¹Γc)ⱼ|bⱼ.
//! - [`ConfidenceGate`] holds a prior value until an interval is inside a
//!   [`Band`], then reports the estimate; `GatedObserver` (with `std`) runs
//!   it inside a [`Simulation`](crate::Simulation).
//!
//! The quantiles ([`normal_quantile`], [`student_quantile`]) are rational and
//! series approximations in plain arithmetic, so that this module (all but
//! [`BlockConfidence`]) stays `no_std`.
//!
//! ```
//! use adaptid_core::confidence::{Band, Confidence, ConfidenceGate};
//! use nalgebra::{Matrix2, Vector2};
//! // θ̂ = (1, 2) with standard errors 0.1 and 0.2, uncorrelated.
//! let c = Confidence::normal(Vector2::new(1.0, 2.0), Matrix2::new(0.01, 0.0, 0.0, 0.04), 0.95)?;
//! let i = c.interval(0)?;
//! assert!((i.half_width - 1.959_964 * 0.1).abs() < 1e-6);
//! assert!(c.contains(1, 2.3)? && !c.contains(1, 2.5)?);
//! // θ₁ − θ₀ = 1 ± 1.96·√(0.01 + 0.04)
//! let d = c.combination(&Vector2::new(-1.0, 1.0))?;
//! assert!((d.half_width - 1.959_964 * 0.05f64.sqrt()).abs() < 1e-6);
//! // Reported only once the interval is within ±0.5: here it is.
//! let mut gate = ConfidenceGate::new(0.0, Band::HalfWidth(0.5))?;
//! assert_eq!(gate.push(1.0, &d)?, 1.0);
//! # Ok::<(), adaptid_core::Error>(())
//! ```

use nalgebra::{Const, DefaultAllocator, Dim, OMatrix, OVector, U1};

use crate::dims::Square;

use crate::Error;

/// The largest confidence level accepted: the quantiles use the central and
/// first tail branch of AS 241, which cover tail probabilities down to
/// e⁻²⁵ ≈ 1.4·10⁻¹¹.
///
/// ```
/// use adaptid_core::confidence::{Confidence, MAX_LEVEL};
/// use nalgebra::{Matrix1, Vector1};
/// let c = Confidence::normal(Vector1::new(0.0), Matrix1::new(1.0), MAX_LEVEL)?;
/// assert!((c.quantile() - 6.466_951).abs() < 1e-6); // −Φ⁻¹(0.5·10⁻¹⁰)
/// assert!(Confidence::normal(Vector1::new(0.0), Matrix1::new(1.0), 1.0 - 1e-12).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub const MAX_LEVEL: f64 = 1.0 - 1e-10;

/// The standard normal quantile Φ⁻¹(p), for p in [ (1 − [`MAX_LEVEL`])/2,
/// (1 + [`MAX_LEVEL`])/2 ].
///
/// Wichura's algorithm AS 241 (PPND16; Applied Statistics 37(3), 1988,
/// 477–484), its two branches for |p − ½| ≤ 0.425 and for tails down to
/// e⁻²⁵: a rational approximation with relative error about 10⁻¹⁶, in plain
/// arithmetic so that it works without `std` (a crate such as `statrs`
/// would need it).
///
/// ```
/// use adaptid_core::confidence::normal_quantile;
/// assert!((normal_quantile(0.975)? - 1.959_963_984_540_054).abs() < 1e-14);
/// assert_eq!(normal_quantile(0.5)?, 0.0);
/// assert!(normal_quantile(1.0).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// [`Error::OutOfRange`] for p outside that range (or NaN).
// The coefficients of AS 241 (published to 20 digits), kept to one or two
// digits beyond what f64 holds so that they read as in the paper.
#[allow(clippy::excessive_precision)]
pub fn normal_quantile(p: f64) -> Result<f64, Error> {
    // The smallest tail of the levels accepted, less a margin for the
    // rounding of (1 + level)/2; still inside the branch r ≤ 5.
    let tail = 0.999 * (1.0 - MAX_LEVEL) / 2.0;
    if !(tail..=1.0 - tail).contains(&p) {
        return Err(Error::OutOfRange {
            name: "probability",
            value: p,
            lower: 0.0,
            upper: 1.0,
        });
    }
    let q = p - 0.5;
    if q.abs() <= 0.425 {
        let r = 0.180625 - q * q;
        let num = (((((((2.509_080_928_730_122_7e3 * r + 3.343_057_558_358_812_8e4) * r
            + 6.726_577_092_700_870_1e4)
            * r
            + 4.592_195_393_154_987_1e4)
            * r
            + 1.373_169_376_550_946_1e4)
            * r
            + 1.971_590_950_306_551_4e3)
            * r
            + 1.331_416_678_917_843_8e2)
            * r
            + 3.387_132_872_796_366_6)
            * q;
        let den = ((((((5.226_495_278_852_854_6e3 * r + 2.872_908_573_572_194_3e4) * r
            + 3.930_789_580_009_271_1e4)
            * r
            + 2.121_379_430_158_659_6e4)
            * r
            + 5.394_196_021_424_751_1e3)
            * r
            + 6.871_870_074_920_579_1e2)
            * r
            + 4.231_333_070_160_091_1e1)
            * r
            + 1.0;
        return Ok(num / den);
    }
    let tail_p = if q < 0.0 { p } else { 1.0 - p };
    let r = sqrt(-ln(tail_p)) - 1.6;
    let num = ((((((7.745_450_142_783_414e-4 * r + 2.272_384_498_926_918_5e-2) * r
        + 2.417_807_251_774_506_1e-1)
        * r
        + 1.270_458_252_452_368_4)
        * r
        + 3.647_848_324_763_204_6)
        * r
        + 5.769_497_221_460_691_4)
        * r
        + 4.630_337_846_156_545_3)
        * r
        + 1.423_437_110_749_683_6;
    let den = ((((((1.050_750_071_644_416_8e-9 * r + 5.475_938_084_995_345e-4) * r
        + 1.519_866_656_361_645_7e-2)
        * r
        + 1.481_039_764_274_800_7e-1)
        * r
        + 6.897_673_349_851e-1)
        * r
        + 1.676_384_830_183_803_8)
        * r
        + 2.053_191_626_637_758_8)
        * r
        + 1.0;
    let value = num / den;
    Ok(if q < 0.0 { -value } else { value })
}

/// The quantile of Student's t distribution with ν = `dof` degrees of
/// freedom, t_ν⁻¹(p), for the p of [`normal_quantile`] and ν ≥ 3.
///
/// The Cornish–Fisher expansion of t in powers of 1/ν around the normal
/// quantile x (Abramowitz and Stegun 26.7.5, four terms):
/// t = x + g₁/ν + g₂/ν² + g₃/ν³ + g₄/ν⁴. Against tabulated values at
/// p = 0.975 it is low by 3.8·10⁻³ at ν = 3, 2.7·10⁻⁴ at ν = 5, 8·10⁻⁶ at
/// ν = 10 and 3·10⁻⁸ at ν = 30 (the crate's tests check these); ν = ∞ gives
/// the normal quantile. A half-width low by 3.8·10⁻³ of 3.18 changes a 95 %
/// coverage by less than 0.03 %.
///
/// ```
/// use adaptid_core::confidence::student_quantile;
/// assert!((student_quantile(0.975, 10.0)? - 2.228_139).abs() < 1e-5);
/// assert!((student_quantile(0.975, f64::INFINITY)? - 1.959_964).abs() < 1e-6);
/// assert!(student_quantile(0.975, 2.0).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// [`Error::OutOfRange`] for p as in [`normal_quantile`], and for ν < 3 or NaN.
pub fn student_quantile(p: f64, dof: f64) -> Result<f64, Error> {
    let x = normal_quantile(p)?;
    if dof.is_nan() || dof < 3.0 {
        return Err(Error::OutOfRange {
            name: "degrees of freedom (≥ 3)",
            value: dof,
            lower: 3.0,
            upper: f64::INFINITY,
        });
    }
    if dof.is_infinite() {
        return Ok(x);
    }
    let x2 = x * x;
    let g1 = (x2 + 1.0) * x / 4.0;
    let g2 = ((5.0 * x2 + 16.0) * x2 + 3.0) * x / 96.0;
    let g3 = (((3.0 * x2 + 19.0) * x2 + 17.0) * x2 - 15.0) * x / 384.0;
    let g4 = ((((79.0 * x2 + 776.0) * x2 + 1482.0) * x2 - 1920.0) * x2 - 945.0) * x / 92160.0;
    let v = 1.0 / dof;
    Ok(x + v * (g1 + v * (g2 + v * (g3 + v * g4))))
}

fn sqrt(x: f64) -> f64 {
    num_traits::Float::sqrt(x)
}

fn ln(x: f64) -> f64 {
    num_traits::Float::ln(x)
}

/// A symmetric interval centre ± half-width: what [`Confidence::interval`]
/// and [`Confidence::combination`] return.
///
/// ```
/// use adaptid_core::confidence::Interval;
/// let i = Interval { centre: 1.0, half_width: 0.25, standard_error: 0.125 };
/// assert_eq!((i.lower(), i.upper()), (0.75, 1.25));
/// assert!(i.contains(1.2) && !i.contains(1.3));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The estimate.
    pub centre: f64,
    /// q·σ: the quantile of the level times the standard error.
    pub half_width: f64,
    /// σ, the standard error.
    pub standard_error: f64,
}

impl Interval {
    /// centre − half-width.
    ///
    /// ```
    /// # use adaptid_core::confidence::Interval;
    /// assert_eq!(Interval { centre: 1.0, half_width: 0.5, standard_error: 0.25 }.lower(), 0.5);
    /// ```
    pub fn lower(&self) -> f64 {
        self.centre - self.half_width
    }

    /// centre + half-width.
    ///
    /// ```
    /// # use adaptid_core::confidence::Interval;
    /// assert_eq!(Interval { centre: 1.0, half_width: 0.5, standard_error: 0.25 }.upper(), 1.5);
    /// ```
    pub fn upper(&self) -> f64 {
        self.centre + self.half_width
    }

    /// Whether `value` is inside (ends included).
    ///
    /// ```
    /// # use adaptid_core::confidence::Interval;
    /// let i = Interval { centre: 0.0, half_width: 1.0, standard_error: 0.5 };
    /// assert!(i.contains(-1.0) && !i.contains(1.5));
    /// ```
    pub fn contains(&self, value: f64) -> bool {
        (self.lower()..=self.upper()).contains(&value)
    }

    /// Whether the interval is inside `band` around its centre.
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, Interval};
    /// let i = Interval { centre: 10.0, half_width: 0.1, standard_error: 0.05 };
    /// assert!(i.within(Band::HalfWidth(0.1)) && i.within(Band::Relative(0.02)));
    /// assert!(!i.within(Band::Relative(0.005)));
    /// ```
    pub fn within(&self, band: Band) -> bool {
        match band {
            Band::HalfWidth(w) => self.half_width <= w,
            Band::Relative(r) => self.half_width <= r * self.centre.abs(),
        }
    }
}

/// An estimate θ̂ with its covariance Σ and the level of its intervals
/// (theory §8).
///
/// Intervals are θ̂ᵢ ± q·√Σᵢᵢ and, for a derived quantity cᵀθ,
/// cᵀθ̂ ± q·√(cᵀΣc), with q the two-sided quantile of the level: normal
/// ([`normal`](Self::normal)), Student's t ([`student`](Self::student)) or
/// q = 1 for a hard bound ([`least_squares_bound`](Self::least_squares_bound)).
/// [`estimate`](Self::estimate) and [`covariance`](Self::covariance) are
/// nalgebra matrices; `.as_slice()` on them gives the numbers (Σ column-major,
/// which for a symmetric matrix is also row-major).
///
/// ```
/// use adaptid_core::confidence::Confidence;
/// use nalgebra::{Matrix2, Vector2};
/// let c = Confidence::student(Vector2::new(0.5, -1.0), Matrix2::new(4e-4, 1e-4, 1e-4, 9e-4), 0.95, 10.0)?;
/// assert_eq!(c.standard_errors().as_slice(), &[0.02, 0.03]);
/// assert!((c.quantile() - 2.228_139).abs() < 1e-5);
/// assert_eq!(c.covariance().as_slice().len(), 4);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Confidence<P: Dim>
where
    DefaultAllocator: Square<P>,
{
    estimate: OVector<f64, P>,
    covariance: OMatrix<f64, P, P>,
    level: f64,
    quantile: f64,
    dof: f64,
}

/// Static-size intervals are a plain value.
impl<const P: usize> Copy for Confidence<Const<P>> {}

impl<P: Dim> Confidence<P>
where
    DefaultAllocator: Square<P>,
{
    /// Normal intervals at `level` (e.g. 0.95): q = Φ⁻¹((1 + level)/2).
    ///
    /// ```
    /// use adaptid_core::confidence::Confidence;
    /// use nalgebra::{Matrix1, Vector1};
    /// let c = Confidence::normal(Vector1::new(3.0), Matrix1::new(0.25), 0.95)?;
    /// assert!((c.interval(0)?.upper() - (3.0 + 1.959_964 * 0.5)).abs() < 1e-6);
    /// assert!(Confidence::normal(Vector1::new(3.0), Matrix1::new(-1.0), 0.95).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for a level outside (0, [`MAX_LEVEL`]];
    /// [`Error::NonFinite`] for a non-finite entry; [`Error::NotPositive`] for a
    /// negative variance on the diagonal.
    pub fn normal(
        estimate: OVector<f64, P>,
        covariance: OMatrix<f64, P, P>,
        level: f64,
    ) -> Result<Self, Error> {
        let quantile = normal_quantile(Self::upper_probability(level)?)?;
        Self::with_quantile(estimate, covariance, level, quantile, f64::INFINITY)
    }

    /// Student-t intervals at `level` with `dof` degrees of freedom (the
    /// covariance was estimated from that many independent pieces, as the
    /// jackknife of [`BlockConfidence`] is): q = t_ν⁻¹((1 + level)/2).
    ///
    /// ```
    /// use adaptid_core::confidence::Confidence;
    /// use nalgebra::{Matrix1, Vector1};
    /// let c = Confidence::student(Vector1::new(0.0), Matrix1::new(1.0), 0.95, 30.0)?;
    /// assert!((c.interval(0)?.half_width - 2.042_272).abs() < 1e-5);
    /// assert_eq!(c.degrees_of_freedom(), 30.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`normal`](Self::normal), and [`Error::OutOfRange`] for ν < 3.
    pub fn student(
        estimate: OVector<f64, P>,
        covariance: OMatrix<f64, P, P>,
        level: f64,
        dof: f64,
    ) -> Result<Self, Error> {
        let quantile = student_quantile(Self::upper_probability(level)?, dof)?;
        Self::with_quantile(estimate, covariance, level, quantile, dof)
    }

    /// The hard bound of noise-free least squares (theory §8.3): with
    /// Γ⁻¹θ̃ constant along the run and Γ(t) ≤ Γ₀,
    /// |cᵀθ̃(t)| ≤ ρ·√(cᵀΓ(t)c) whenever the prior error satisfies
    /// θ̃(0)ᵀΓ₀⁻¹θ̃(0) ≤ ρ². The intervals are θ̂ᵢ ± ρ√Γᵢᵢ: Σ = ρ²Γ with q = 1
    /// and level 1 (certain, on the noise-free model; not a statistical
    /// statement, and not valid with forgetting or resetting, which break
    /// Γ ≤ Γ₀ or the constancy of Γ⁻¹θ̃).
    ///
    /// For Γ₀ = c·diag(θ₀²) and a prior of ±r on every relative error,
    /// ρ = r√p/√c.
    ///
    /// ```
    /// use adaptid_core::confidence::Confidence;
    /// use nalgebra::{Matrix2, Vector2};
    /// let c = Confidence::least_squares_bound(Vector2::new(1.0, 2.0), Matrix2::new(1e-4, 0.0, 0.0, 4e-4), 3.0)?;
    /// assert!((c.interval(1)?.half_width - 3.0 * 0.02).abs() < 1e-15);
    /// assert_eq!(c.level(), 1.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for ρ not finite and > 0; as
    /// [`normal`](Self::normal) for Γ.
    pub fn least_squares_bound(
        estimate: OVector<f64, P>,
        gamma: OMatrix<f64, P, P>,
        rho: f64,
    ) -> Result<Self, Error> {
        crate::check::ensure_positive("ρ (prior radius)", rho)?;
        crate::check::ensure_size("Γ (gain)", &gamma, estimate.len())?;
        Self::with_quantile(estimate, gamma * (rho * rho), 1.0, 1.0, f64::INFINITY)
    }

    fn upper_probability(level: f64) -> Result<f64, Error> {
        if !(level > 0.0 && level <= MAX_LEVEL) {
            return Err(Error::OutOfRange {
                name: "confidence level",
                value: level,
                lower: 0.0,
                upper: 1.0,
            });
        }
        Ok((1.0 + level) / 2.0)
    }

    fn with_quantile(
        estimate: OVector<f64, P>,
        covariance: OMatrix<f64, P, P>,
        level: f64,
        quantile: f64,
        dof: f64,
    ) -> Result<Self, Error> {
        crate::check::ensure_size("covariance", &covariance, estimate.len())?;
        crate::check::ensure_finite("estimate", &estimate)?;
        crate::check::ensure_finite("covariance", &covariance)?;
        if let Some(&value) = covariance.diagonal().iter().find(|&&v| v < 0.0) {
            return Err(Error::NotPositive {
                name: "variance (covariance diagonal, must be ≥ 0)",
                value,
            });
        }
        // Symmetrise: rounding in the products that built Σ.
        let covariance = (&covariance + covariance.transpose()) * 0.5;
        Ok(Self {
            estimate,
            covariance,
            level,
            quantile,
            dof,
        })
    }

    /// θ̂.
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix1, Vector1};
    /// let c = Confidence::normal(Vector1::new(2.0), Matrix1::new(1.0), 0.9)?;
    /// assert_eq!(c.estimate()[0], 2.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn estimate(&self) -> &OVector<f64, P> {
        &self.estimate
    }

    /// Σ, symmetric.
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix2, Vector2};
    /// let c = Confidence::normal(Vector2::zeros(), Matrix2::new(1.0, 0.2, 0.4, 1.0), 0.9)?;
    /// assert_eq!(c.covariance()[(0, 1)], c.covariance()[(1, 0)]);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn covariance(&self) -> &OMatrix<f64, P, P> {
        &self.covariance
    }

    /// The level of the intervals (1 for a hard bound).
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix1, Vector1};
    /// assert_eq!(Confidence::normal(Vector1::new(0.0), Matrix1::new(1.0), 0.9)?.level(), 0.9);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn level(&self) -> f64 {
        self.level
    }

    /// q: the half-width of an interval in standard errors.
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix1, Vector1};
    /// let c = Confidence::normal(Vector1::new(0.0), Matrix1::new(1.0), 0.6826894921370859)?;
    /// assert!((c.quantile() - 1.0).abs() < 1e-12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn quantile(&self) -> f64 {
        self.quantile
    }

    /// The degrees of freedom of the quantile (∞ for normal intervals and bounds).
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix1, Vector1};
    /// assert!(Confidence::normal(Vector1::new(0.0), Matrix1::new(1.0), 0.9)?.degrees_of_freedom().is_infinite());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn degrees_of_freedom(&self) -> f64 {
        self.dof
    }

    /// √Σᵢᵢ for every parameter.
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix2, Vector2};
    /// let c = Confidence::normal(Vector2::zeros(), Matrix2::new(4.0, 0.0, 0.0, 9.0), 0.9)?;
    /// assert_eq!(c.standard_errors(), Vector2::new(2.0, 3.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn standard_errors(&self) -> OVector<f64, P> {
        self.covariance.diagonal().map(sqrt)
    }

    /// The interval of parameter `i`: θ̂ᵢ ± q√Σᵢᵢ.
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix1, Vector1};
    /// let c = Confidence::least_squares_bound(Vector1::new(1.0), Matrix1::new(0.01), 2.0)?;
    /// assert_eq!(c.interval(0)?.lower(), 0.8);
    /// assert!(c.interval(1).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for `i ≥ P`.
    pub fn interval(&self, i: usize) -> Result<Interval, Error> {
        if i >= self.estimate.len() {
            return Err(Error::DimensionMismatch {
                name: "parameter index (must be below the parameter count)",
                expected: self.estimate.len(),
                found: i,
            });
        }
        let standard_error = sqrt(self.covariance[(i, i)]);
        Ok(Interval {
            centre: self.estimate[i],
            half_width: self.quantile * standard_error,
            standard_error,
        })
    }

    /// Whether the interval of parameter `i` contains `truth`.
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix1, Vector1};
    /// let c = Confidence::normal(Vector1::new(1.0), Matrix1::new(0.01), 0.95)?;
    /// assert!(c.contains(0, 1.1)? && !c.contains(0, 1.3)?);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`interval`](Self::interval).
    pub fn contains(&self, i: usize, truth: f64) -> Result<bool, Error> {
        Ok(self.interval(i)?.contains(truth))
    }

    /// The interval of the derived quantity cᵀθ: cᵀθ̂ ± q√(cᵀΣc). On the
    /// gyroscope's full-matrix estimate, Ω̂ = (Â₁₃ − Â₃₁)/4 (0-based) is c with
    /// c₇ = ¼ and c₁₃ = −¼.
    ///
    /// ```
    /// # use adaptid_core::confidence::Confidence;
    /// # use nalgebra::{Matrix2, Vector2};
    /// // Var(θ₀ + θ₁) = 1 + 1 + 2·0.5
    /// let c = Confidence::normal(Vector2::new(1.0, 1.0), Matrix2::new(1.0, 0.5, 0.5, 1.0), 0.9)?;
    /// let s = c.combination(&Vector2::new(1.0, 1.0))?;
    /// assert_eq!((s.centre, s.standard_error), (2.0, 3f64.sqrt()));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite c.
    pub fn combination(&self, c: &OVector<f64, P>) -> Result<Interval, Error> {
        crate::check::ensure_len("combination c", c, self.estimate.len())?;
        crate::check::ensure_finite("combination c", c)?;
        // cᵀΣc ≥ 0 for Σ ≥ 0; a jackknife Σ is, up to rounding.
        let variance = c.dot(&(&self.covariance * c)).max(0.0);
        let standard_error = sqrt(variance);
        Ok(Interval {
            centre: c.dot(&self.estimate),
            half_width: self.quantile * standard_error,
            standard_error,
        })
    }
}

/// The hard bound of noise-free least squares for a box prior (theory §8.3):
/// every initial error within its own half-width, |θ̃ⱼ(0)| ≤ bⱼ.
///
/// With θ̃(t) = Γ(t)Γ₀⁻¹θ̃(0) (noise-free least squares, no forgetting or
/// resetting), the error of a derived quantity is linear in θ̃(0), so its
/// largest value over the box is attained at a vertex:
///
/// ```text
/// |cᵀθ̃(t)| ≤ Σⱼ |(Γ₀⁻¹Γ(t)c)ⱼ|·bⱼ                        (8.3b)
/// ```
///
/// This is the exact worst case over the box, so it is never wider than
/// [`Confidence::least_squares_bound`] with the radius ρ of the ellipsoid
/// that contains the same box (ρ² = Σⱼ bⱼ²/Γ₀,ⱼⱼ for a diagonal Γ₀), and
/// usually much narrower: the ellipsoid bound also counts the error
/// directions the box excludes. Unlike that bound it need not shrink
/// monotonically; it holds at every t. The intervals it returns have q = 1
/// and `standard_error` equal to the half-width (a bound, not a
/// probability).
///
/// ```
/// use adaptid_core::confidence::{Confidence, PriorBox};
/// use nalgebra::{Matrix2, Vector2};
/// let gamma0 = Matrix2::new(1.0, 0.0, 0.0, 4.0);
/// // Each prior error within ±0.1 of θ₀ = (1, 2).
/// let prior = PriorBox::relative(gamma0, &Vector2::new(1.0, 2.0), 0.1)?;
/// // Γ(t) after some excitation, strongly correlated.
/// let gamma = Matrix2::new(0.5, 0.9, 0.9, 2.0);
/// let theta_hat = Vector2::new(1.05, 2.1);
/// let b = prior.interval(&theta_hat, &gamma, 0)?;
/// // (Γ₀⁻¹Γe₀) = (0.5, 0.225): 0.5·0.1 + 0.225·0.2
/// assert!((b.half_width - 0.095).abs() < 1e-12);
/// // The ellipsoid through the box corners, ρ² = 0.1²/1 + 0.2²/4, is wider.
/// let e = Confidence::least_squares_bound(theta_hat, gamma, (0.02f64).sqrt())?;
/// assert!(b.half_width < e.interval(0)?.half_width);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PriorBox<P: Dim>
where
    DefaultAllocator: Square<P>,
{
    gamma0_inverse: OMatrix<f64, P, P>,
    half_widths: OVector<f64, P>,
}

/// A static-size prior box is a plain value.
impl<const P: usize> Copy for PriorBox<Const<P>> {}

impl<P: Dim> PriorBox<P>
where
    DefaultAllocator: Square<P>,
{
    /// The bound for the least-squares law started with gain `gamma0` (Γ₀)
    /// and a prior error |θ̃ⱼ(0)| ≤ `half_widths`ⱼ.
    ///
    /// ```
    /// use adaptid_core::confidence::PriorBox;
    /// use nalgebra::{Matrix2, Vector2};
    /// assert!(PriorBox::new(Matrix2::identity(), Vector2::new(0.1, 0.0)).is_ok());
    /// assert!(PriorBox::new(Matrix2::identity(), Vector2::new(0.1, -0.1)).is_err());
    /// assert!(PriorBox::new(Matrix2::new(1.0, 2.0, 2.0, 1.0), Vector2::new(0.1, 0.1)).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`ensure_symmetric_positive_definite`](crate::check::ensure_symmetric_positive_definite)
    /// for Γ₀; [`Error::NonFinite`] for a non-finite half-width and
    /// [`Error::NotPositive`] for a negative one (zero: a known parameter).
    pub fn new(gamma0: OMatrix<f64, P, P>, half_widths: OVector<f64, P>) -> Result<Self, Error> {
        crate::check::ensure_size("Γ₀ (initial gain)", &gamma0, half_widths.len())?;
        crate::check::ensure_symmetric_positive_definite("Γ₀ (initial gain)", &gamma0)?;
        crate::check::ensure_finite("prior half-widths", &half_widths)?;
        if let Some(&value) = half_widths.iter().find(|&&v| v < 0.0) {
            return Err(Error::NotPositive {
                name: "prior half-width (must be ≥ 0)",
                value,
            });
        }
        let gamma0_inverse = gamma0
            .cholesky()
            .ok_or(Error::NotPositiveDefinite {
                name: "Γ₀ (initial gain)",
                min_eigenvalue: 0.0,
            })?
            .inverse();
        Ok(Self {
            gamma0_inverse,
            half_widths,
        })
    }

    /// The box of relative half-width `r` around the prior θ₀ = `prior`:
    /// bⱼ = r·|θ₀ⱼ|, every parameter within ±100·r % of its prior value.
    ///
    /// ```
    /// use adaptid_core::confidence::PriorBox;
    /// use nalgebra::{Matrix2, Vector2};
    /// let b = PriorBox::relative(Matrix2::identity(), &Vector2::new(2.0, -0.5), 0.2)?;
    /// assert!((b.half_widths() - Vector2::new(0.4, 0.1)).amax() < 1e-15);
    /// assert!(PriorBox::relative(Matrix2::identity(), &Vector2::new(2.0, -0.5), f64::NAN).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for `r` not finite and > 0; as [`new`](Self::new).
    pub fn relative(
        gamma0: OMatrix<f64, P, P>,
        prior: &OVector<f64, P>,
        r: f64,
    ) -> Result<Self, Error> {
        crate::check::ensure_positive("relative prior half-width", r)?;
        crate::check::ensure_finite("prior θ₀", prior)?;
        Self::new(gamma0, prior.map(|v| r * v.abs()))
    }

    /// The half-widths bⱼ of the box.
    ///
    /// ```
    /// use adaptid_core::confidence::PriorBox;
    /// use nalgebra::{Matrix1, Vector1};
    /// assert_eq!(PriorBox::new(Matrix1::new(2.0), Vector1::new(0.3))?.half_widths()[0], 0.3);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn half_widths(&self) -> &OVector<f64, P> {
        &self.half_widths
    }

    /// The bound on cᵀθ at the estimate `estimate` (θ̂(t)) and gain `gamma`
    /// (Γ(t)): cᵀθ̂ ± Σⱼ |(Γ₀⁻¹Γc)ⱼ|·bⱼ, (8.3b).
    ///
    /// ```
    /// use adaptid_core::confidence::PriorBox;
    /// use nalgebra::{Matrix2, Vector2};
    /// let prior = PriorBox::new(Matrix2::identity(), Vector2::new(0.1, 0.1))?;
    /// // No data yet (Γ = Γ₀): θ₀ − θ₁ is known to ±0.2, the sum of the boxes.
    /// let d = prior.combination(&Vector2::new(1.0, 1.0), &Matrix2::identity(), &Vector2::new(1.0, -1.0))?;
    /// assert_eq!((d.centre, d.half_width), (0.0, 0.2));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite estimate, Γ or c.
    pub fn combination(
        &self,
        estimate: &OVector<f64, P>,
        gamma: &OMatrix<f64, P, P>,
        c: &OVector<f64, P>,
    ) -> Result<Interval, Error> {
        let p = self.half_widths.len();
        crate::check::ensure_len("estimate", estimate, p)?;
        crate::check::ensure_size("Γ (gain)", gamma, p)?;
        crate::check::ensure_len("combination c", c, p)?;
        crate::check::ensure_finite("estimate", estimate)?;
        crate::check::ensure_finite("Γ (gain)", gamma)?;
        crate::check::ensure_finite("combination c", c)?;
        let sensitivity = &self.gamma0_inverse * (gamma * c);
        let half_width = sensitivity
            .iter()
            .zip(self.half_widths.iter())
            .map(|(s, b)| s.abs() * b)
            .sum();
        Ok(Interval {
            centre: c.dot(estimate),
            half_width,
            standard_error: half_width,
        })
    }

    /// The bound on parameter `i`: [`combination`](Self::combination) with c = eᵢ.
    ///
    /// ```
    /// use adaptid_core::confidence::PriorBox;
    /// use nalgebra::{Matrix1, Vector1};
    /// let prior = PriorBox::new(Matrix1::new(4.0), Vector1::new(0.5))?;
    /// // Γ has shrunk to a quarter of Γ₀: so has the error.
    /// let i = prior.interval(&Vector1::new(1.0), &Matrix1::new(1.0), 0)?;
    /// assert_eq!((i.lower(), i.upper()), (0.875, 1.125));
    /// assert!(prior.interval(&Vector1::new(1.0), &Matrix1::new(1.0), 1).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for `i ≥ P`; as [`combination`](Self::combination).
    pub fn interval(
        &self,
        estimate: &OVector<f64, P>,
        gamma: &OMatrix<f64, P, P>,
        i: usize,
    ) -> Result<Interval, Error> {
        if i >= estimate.len() {
            return Err(Error::DimensionMismatch {
                name: "parameter index (must be below the parameter count)",
                expected: estimate.len(),
                found: i,
            });
        }
        let mut c = OVector::<f64, P>::zeros_generic(estimate.shape_generic().0, U1);
        c[i] = 1.0;
        self.combination(estimate, gamma, &c)
    }
}

/// The band an interval must be inside for [`ConfidenceGate`] to trust it.
///
/// ```
/// use adaptid_core::confidence::{Band, Interval};
/// let i = Interval { centre: 0.1, half_width: 0.0015, standard_error: 0.001 };
/// assert!(i.within(Band::HalfWidth(0.002)));
/// assert!(i.within(Band::Relative(0.02))); // 0.0015 ≤ 2 % of 0.1
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Band {
    /// half-width ≤ w, in the quantity's units.
    HalfWidth(f64),
    /// half-width ≤ r·|estimate|: within ±100·r % of the estimate.
    Relative(f64),
}

/// The confidence gate (theory §8.4): reports the prior value until the
/// first interval inside the [`Band`], then the estimate itself (it stays
/// open from then on).
///
/// Online, push each new interval (from [`Confidence::interval`] or
/// [`Confidence::combination`]) after [`SeriesParallel::update`](crate::SeriesParallel::update);
/// in a [`Simulation`](crate::Simulation), `GatedObserver` (with `std`) does
/// it at every record.
///
/// ```
/// use adaptid_core::confidence::{Band, ConfidenceGate, Interval};
/// let mut gate = ConfidenceGate::new(0.09, Band::Relative(0.02))?;
/// let wide = Interval { centre: 0.12, half_width: 0.01, standard_error: 0.005 };
/// let narrow = Interval { centre: 0.1001, half_width: 0.001, standard_error: 0.0005 };
/// assert_eq!(gate.push(0.1, &wide)?, 0.09); // the prior, held
/// assert_eq!(gate.push(0.2, &narrow)?, 0.1001);
/// assert_eq!(gate.push(0.3, &wide)?, 0.12); // open from then on
/// assert_eq!(gate.trusted_since(), Some(0.2));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceGate {
    prior: f64,
    band: Band,
    reported: f64,
    since: Option<f64>,
}

impl ConfidenceGate {
    /// A gate that holds `prior` until an interval is inside `band`.
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, ConfidenceGate};
    /// assert!(ConfidenceGate::new(1.0, Band::HalfWidth(0.1)).is_ok());
    /// assert!(ConfidenceGate::new(1.0, Band::Relative(-0.1)).is_err());
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite prior, [`Error::NotPositive`] for
    /// a band that is not finite and > 0.
    pub fn new(prior: f64, band: Band) -> Result<Self, Error> {
        if !prior.is_finite() {
            return Err(Error::NonFinite {
                name: "gate prior",
                index: 0,
            });
        }
        let (Band::HalfWidth(w) | Band::Relative(w)) = band;
        crate::check::ensure_positive("gate band", w)?;
        Ok(Self {
            prior,
            band,
            reported: prior,
            since: None,
        })
    }

    /// Takes the interval of time `t` and returns the value reported at t.
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, ConfidenceGate, Interval};
    /// let mut gate = ConfidenceGate::new(0.0, Band::HalfWidth(1.0))?;
    /// let nan = Interval { centre: f64::NAN, half_width: 0.0, standard_error: 0.0 };
    /// assert!(gate.push(0.0, &nan).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite t or interval (the gate is unchanged).
    pub fn push(&mut self, t: f64, interval: &Interval) -> Result<f64, Error> {
        let finite = [t, interval.centre, interval.half_width];
        if let Some(index) = finite.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                name: "gate input (t, centre, half-width)",
                index,
            });
        }
        if self.since.is_none() && interval.within(self.band) {
            self.since = Some(t);
        }
        if self.since.is_some() {
            self.reported = interval.centre;
        }
        Ok(self.reported)
    }

    /// The value reported after the last push (the prior before any).
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, ConfidenceGate};
    /// assert_eq!(ConfidenceGate::new(0.5, Band::HalfWidth(1.0))?.reported(), 0.5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn reported(&self) -> f64 {
        self.reported
    }

    /// Whether the gate has opened.
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, ConfidenceGate};
    /// assert!(!ConfidenceGate::new(0.5, Band::HalfWidth(1.0))?.trusted());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn trusted(&self) -> bool {
        self.since.is_some()
    }

    /// The time of the first interval inside the band.
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, ConfidenceGate, Interval};
    /// let mut gate = ConfidenceGate::new(0.5, Band::HalfWidth(1.0))?;
    /// gate.push(2.0, &Interval { centre: 0.7, half_width: 0.5, standard_error: 0.25 })?;
    /// assert_eq!(gate.trusted_since(), Some(2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn trusted_since(&self) -> Option<f64> {
        self.since
    }
}

#[cfg(feature = "std")]
mod blocks;
#[cfg(feature = "std")]
pub use blocks::{BlockConfidence, GatedObserver};
#[cfg(all(feature = "std", feature = "noise"))]
mod bootstrap;
#[cfg(all(feature = "std", feature = "noise"))]
pub use bootstrap::{
    noise_level, noise_level_of_rows, replay, replicate_covariance, NoiseBootstrap,
};
