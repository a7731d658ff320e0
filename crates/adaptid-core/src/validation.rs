//! Validation of an identified linear model against measured data, as
//! MATLAB's `compare` and `resid` do: the model ẋ = A x + B u is simulated on
//! the measured inputs from the measured initial state over the recorded
//! sample times (output error, not one-step-ahead prediction), and the
//! simulated states ŷ are compared with the measured ones y.
//!
//! - [`simulate`]: the open-loop prediction ŷ. Classical RK4, each interval
//!   between samples split into equal sub-steps no longer than
//!   [`Options::step_factor`]`/‖A‖∞` (‖A‖∞ bounds the spectral radius, so the
//!   step stays well inside RK4's stability region), with the inputs **linear
//!   between consecutive samples** (first-order hold, as `identify`'s default
//!   `update = "interpolated"`).
//! - [`fit`]: MATLAB's NRMSE fit, 100·(1 − ‖y − ŷ‖/‖y − mean(y)‖) %.
//! - [`autocorrelation`] and [`Whiteness`]: the residual test of `resid`.
//! - [`compare`]: all of it for every state.
//! - [`zoh`]: the discrete-time form of (A, B) at a sample time by zero-order
//!   hold, from nalgebra's matrix exponential.
//!
//! ```
//! use adaptid_core::validation::{compare, Options};
//! use nalgebra::DMatrix;
//! // ẋ = −x + u with u = 1 from x(0) = 0: x(t) = 1 − e^{−t}.
//! let (a, b) = (DMatrix::from_element(1, 1, -1.0), DMatrix::from_element(1, 1, 1.0));
//! let t: Vec<f64> = (0..200).map(|k| 0.05 * k as f64).collect();
//! let x: Vec<Vec<f64>> = t.iter().map(|t| vec![1.0 - (-t).exp()]).collect();
//! let u = vec![vec![1.0]; t.len()];
//! let c = compare(&a, &b, &t, &x, &u, &Options::default())?;
//! assert!(c.fit[0].unwrap() > 99.99);
//! # Ok::<(), adaptid_core::validation::ValidationError>(())
//! ```

use crate::{Integrator, OdeState, Rk4};
use nalgebra::{DMatrix, DVector};

/// Why a validation could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ValidationError {
    /// A value of the model or the data is NaN or infinite.
    #[error("{what}: entry {index} is not finite")]
    NonFinite {
        /// Which quantity (`A`, `B`, `t`, `x`, `u`).
        what: &'static str,
        /// The entry (for `x` and `u`, the sample).
        index: usize,
    },
    /// Sizes that do not fit together.
    #[error("{what}: size {got}, expected {expected}")]
    SizeMismatch {
        /// Which quantity.
        what: &'static str,
        /// The size it should have.
        expected: usize,
        /// The size it has.
        got: usize,
    },
    /// Fewer samples than the test needs (the lags plus two).
    #[error("too few samples: {got}, at least {need} are needed")]
    TooFewSamples {
        /// Samples given.
        got: usize,
        /// Samples needed.
        need: usize,
    },
    /// More lags than the samples can have: [`autocorrelation`] needs
    /// L < N (lag τ has N − τ products); [`compare`] gives this when L + 2
    /// is beyond `usize`, and [`ValidationError::TooFewSamples`] otherwise.
    #[error("{lags} lags are too many for {samples} samples")]
    TooManyLags {
        /// The lags asked for.
        lags: usize,
        /// The samples given.
        samples: usize,
    },
    /// A measured value so large that the residual statistics would
    /// overflow ([`statistics_limit`]).
    #[error("{what}: sample {index}, state {state}: {value:.3e} is beyond ±{limit:.3e}, where the residual statistics overflow (rescale the data)")]
    TooLarge {
        /// Which quantity (`x`).
        what: &'static str,
        /// The sample.
        index: usize,
        /// The state (its index).
        state: usize,
        /// The value.
        value: f64,
        /// The limit for this many samples.
        limit: f64,
    },
    /// The sample times do not increase.
    #[error("t: sample {index} at {t} does not come after the one before")]
    TimeNotIncreasing {
        /// The sample.
        index: usize,
        /// Its time.
        t: f64,
    },
    /// The simulated state became non-finite (an unstable model over a long record).
    #[error("the simulated state became non-finite at t = {t}")]
    Diverged {
        /// The sample time at which it did.
        t: f64,
    },
    /// The prediction stayed finite but grew beyond [`statistics_limit`],
    /// where its residual statistics overflow: the model diverges on the
    /// record as surely as with [`ValidationError::Diverged`].
    #[error("the prediction of state {state} reached {value:.3e} at t = {t}, beyond ±{limit:.3e}, where its residual statistics overflow: the model diverges on this record")]
    PredictionTooLarge {
        /// The state (its index).
        state: usize,
        /// The first sample time at which it did.
        t: f64,
        /// The predicted value there.
        value: f64,
        /// The limit for this many samples.
        limit: f64,
    },
    /// The record needs more RK4 sub-steps than [`Options::max_substeps`].
    #[error("the simulation needs more than {limit} RK4 sub-steps")]
    TooManySteps {
        /// The limit.
        limit: usize,
    },
    /// A setting of [`Options`] outside its range.
    #[error("option `{name}` = {value} {range}")]
    InvalidOption {
        /// Which setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        range: &'static str,
    },
}

impl Options {
    /// Checks the settings: `z` and `step_factor` finite and > 0,
    /// `max_outside` in [0, 1].
    ///
    /// ```
    /// use adaptid_core::validation::Options;
    /// assert!(Options::default().check().is_ok());
    /// assert!(Options { z: f64::NAN, ..Options::default() }.check().is_err());
    /// ```
    ///
    /// # Errors
    /// [`ValidationError::InvalidOption`] naming the first setting out of range.
    pub fn check(&self) -> Result<(), ValidationError> {
        let positive = "must be finite and > 0";
        for (name, value) in [("z", self.z), ("step_factor", self.step_factor)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ValidationError::InvalidOption {
                    name,
                    value,
                    range: positive,
                });
            }
        }
        if !(0.0..=1.0).contains(&self.max_outside) {
            return Err(ValidationError::InvalidOption {
                name: "max_outside",
                value: self.max_outside,
                range: "must be in [0, 1]",
            });
        }
        Ok(())
    }
}

/// Settings of [`compare`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Lags 1..=`lags` of the residual autocorrelation (MATLAB's default 25).
    pub lags: usize,
    /// z of the confidence band ±z/√N: 2.576 for 99 % (the default), 1.960 for 95 %.
    pub z: f64,
    /// The residuals of a state are white when at most this fraction of the
    /// lags 1..=`lags` is outside the band (default 0.05).
    pub max_outside: f64,
    /// The RK4 sub-step is at most `step_factor / ‖A‖∞` (default 0.2).
    pub step_factor: f64,
    /// The most RK4 sub-steps over the whole record (default 10⁸).
    pub max_substeps: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            lags: 25,
            z: 2.576,
            max_outside: 0.05,
            step_factor: 0.2,
            max_substeps: 100_000_000,
        }
    }
}

/// The residual autocorrelation of one state and its whiteness test.
#[derive(Debug, Clone, PartialEq)]
pub struct Whiteness {
    /// r(τ)/r(0) for τ = 0..=lags (r(0)/r(0) = 1; all zero when the residual is constant).
    pub autocorrelation: Vec<f64>,
    /// The half-width z/√N of the confidence band.
    pub band: f64,
    /// The lags in 1..=lags with |r(τ)/r(0)| > band or r(τ)/r(0) not finite.
    pub outside: Vec<usize>,
    /// `outside.len() / lags`.
    pub fraction_outside: f64,
    /// `fraction_outside ≤ max_outside`.
    pub white: bool,
}

/// What [`compare`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// ŷ at each sample time, one row per sample.
    pub predicted: Vec<Vec<f64>>,
    /// The fit per state, % ([`fit`]); `None` for a state that is constant in the data.
    pub fit: Vec<Option<f64>>,
    /// The residual test per state.
    pub whiteness: Vec<Whiteness>,
    /// RK4 sub-steps taken.
    pub substeps: usize,
}

impl Comparison {
    /// The mean of the defined fits (`None` if none is).
    pub fn mean_fit(&self) -> Option<f64> {
        let defined: Vec<f64> = self.fit.iter().flatten().copied().collect();
        (!defined.is_empty()).then(|| defined.iter().sum::<f64>() / defined.len() as f64)
    }

    /// Whether every state's residuals are white.
    pub fn white(&self) -> bool {
        self.whiteness.iter().all(|w| w.white)
    }
}

/// MATLAB's normalised root-mean-square fit, 100·(1 − ‖y − ŷ‖/‖y − mean(y)‖)
/// in %: 100 is a perfect prediction, 0 is no better than the mean of y, and
/// it is negative for a prediction worse than the mean. `None` when y is
/// constant (the ratio is undefined), an entry is not finite, or the slices
/// are empty or of different lengths. Values beyond [`statistics_limit`] overflow the sums (a
/// non-finite fit); [`compare`] refuses them.
///
/// ```
/// use adaptid_core::validation::fit;
/// let y = [1.0, 2.0, 3.0];
/// // ‖y − ŷ‖ = 1, ‖y − ȳ‖ = √2: 100·(1 − 1/√2) = 29.29 %.
/// let f = fit(&y, &[1.0, 2.0, 2.0]).unwrap();
/// assert!((f - 100.0 * (1.0 - 1.0 / 2f64.sqrt())).abs() < 1e-12);
/// assert_eq!(fit(&y, &y), Some(100.0));
/// assert_eq!(fit(&[2.0, 2.0], &[2.0, 2.0]), None);
/// ```
pub fn fit(y: &[f64], y_hat: &[f64]) -> Option<f64> {
    if y.is_empty() || y.len() != y_hat.len() {
        return None;
    }
    if y.iter().chain(y_hat).any(|v| !v.is_finite()) {
        return None;
    }
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let err: f64 = y.iter().zip(y_hat).map(|(a, b)| (a - b).powi(2)).sum();
    let spread: f64 = y.iter().map(|a| (a - mean).powi(2)).sum();
    (spread > 0.0).then(|| 100.0 * (1.0 - (err / spread).sqrt()))
}

/// The largest magnitude of a measured or predicted value whose residual
/// statistics over `samples` samples cannot overflow: √(f64::MAX/N)/8. A
/// residual is then at most twice it, at most four times with its mean
/// removed, and N squares of that sum to at most f64::MAX/4 (a margin for
/// rounding). About 2·10¹⁵¹ for N = 6000.
///
/// ```
/// use adaptid_core::validation::statistics_limit;
/// let l = statistics_limit(6000);
/// assert!(l > 1e151 && l < 1e152);
/// // N squares of four times it are still finite.
/// assert!(((4.0 * l).powi(2) * 6000.0).is_finite());
/// ```
pub fn statistics_limit(samples: usize) -> f64 {
    (f64::MAX / samples.max(1) as f64).sqrt() / 8.0
}

/// The sample autocorrelation of `e` (its mean removed) at lags 0..=`lags`,
/// normalised by lag 0: ρ(τ) = Σₖ (eₖ − ē)(eₖ₊τ − ē) / Σₖ (eₖ − ē)², the sums
/// over the N − τ products there are (the biased estimator, whose band
/// under whiteness is ±z/√N). A constant `e` gives zeros (and ρ(0) = 0).
/// `lags` must be below N (lag τ has N − τ products):
/// [`ValidationError::TooManyLags`] otherwise, so that the result is never
/// larger than `e`. Values beyond [`statistics_limit`] overflow the sums
/// (non-finite ρ).
///
/// ```
/// use adaptid_core::validation::{autocorrelation, ValidationError};
/// // e = [1, −1, 1, −1]: mean 0, Σe² = 4, lag 1: −3/4, lag 2: 2/4.
/// let r = autocorrelation(&[1.0, -1.0, 1.0, -1.0], 2)?;
/// assert_eq!(r, vec![1.0, -0.75, 0.5]);
/// assert_eq!(
///     autocorrelation(&[1.0, -1.0], usize::MAX),
///     Err(ValidationError::TooManyLags { lags: usize::MAX, samples: 2 })
/// );
/// # Ok::<(), ValidationError>(())
/// ```
pub fn autocorrelation(e: &[f64], lags: usize) -> Result<Vec<f64>, ValidationError> {
    let n = e.len();
    if lags >= n {
        return Err(ValidationError::TooManyLags { lags, samples: n });
    }
    let mean = e.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = e.iter().map(|v| v - mean).collect();
    let r0: f64 = d.iter().map(|v| v * v).sum();
    Ok((0..=lags)
        .map(|tau| {
            if r0 == 0.0 {
                return 0.0;
            }
            let r: f64 = d[..n - tau].iter().zip(&d[tau..]).map(|(a, b)| a * b).sum();
            r / r0
        })
        .collect())
}

/// The whiteness test of a residual `e`: its [`autocorrelation`] at lags
/// 0..=`options.lags`, the band ±z/√N, the lags outside it. A lag whose ρ
/// is not finite (an overflowed sum) counts as outside: it is no evidence
/// of whiteness.
///
/// ```
/// use adaptid_core::validation::{whiteness, Options};
/// // A slow sine is far from white: its lag-1 correlation is near 1.
/// let e: Vec<f64> = (0..500).map(|k| (0.01 * k as f64).sin()).collect();
/// let w = whiteness(&e, &Options::default())?;
/// assert!(!w.white && w.fraction_outside == 1.0);
/// assert!((w.band - 2.576 / 500f64.sqrt()).abs() < 1e-15);
/// # Ok::<(), adaptid_core::validation::ValidationError>(())
/// ```
pub fn whiteness(e: &[f64], options: &Options) -> Result<Whiteness, ValidationError> {
    options.check()?;
    let autocorrelation = autocorrelation(e, options.lags)?;
    let band = options.z / (e.len().max(1) as f64).sqrt();
    // NaN compares false with the band: counted explicitly.
    let outside: Vec<usize> = (1..=options.lags)
        .filter(|&tau| autocorrelation[tau].is_nan() || autocorrelation[tau].abs() > band)
        .collect();
    let fraction_outside = if options.lags == 0 {
        0.0
    } else {
        outside.len() as f64 / options.lags as f64
    };
    Ok(Whiteness {
        autocorrelation,
        band,
        outside,
        fraction_outside,
        white: fraction_outside <= options.max_outside,
    })
}

/// Checks sizes and values of a model and a record; returns (n, m).
fn check(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    t: &[f64],
    x0: &[f64],
    u: &[Vec<f64>],
) -> Result<(usize, usize), ValidationError> {
    let n = a.nrows();
    let size = |what, expected, got| {
        if expected == got {
            Ok(())
        } else {
            Err(ValidationError::SizeMismatch {
                what,
                expected,
                got,
            })
        }
    };
    size("A (columns)", n, a.ncols())?;
    size("B (rows)", n, b.nrows())?;
    let m = b.ncols();
    size("x(0)", n, x0.len())?;
    size("u (samples)", t.len(), u.len())?;
    let finite = |what, values: &[f64]| match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ValidationError::NonFinite { what, index }),
        None => Ok(()),
    };
    finite("A", a.as_slice())?;
    finite("B", b.as_slice())?;
    finite("t", t)?;
    finite("x(0)", x0)?;
    for (k, uk) in u.iter().enumerate() {
        size("u (inputs)", m, uk.len())?;
        if uk.iter().any(|v| !v.is_finite()) {
            return Err(ValidationError::NonFinite {
                what: "u",
                index: k,
            });
        }
    }
    if let Some(k) = (1..t.len()).find(|&k| t[k] <= t[k - 1]) {
        return Err(ValidationError::TimeNotIncreasing { index: k, t: t[k] });
    }
    Ok((n, m))
}

/// Simulates ẋ = A x + B u from `x0` at `t[0]` over the sample times `t`, the
/// inputs `u` (one row per sample) linear between consecutive samples; returns
/// x at each sample time (the first row is `x0`) and the RK4 sub-steps taken.
///
/// ```
/// use adaptid_core::validation::{simulate, Options};
/// use nalgebra::DMatrix;
/// // ẋ = −2x, x(0) = 1: x(1) = e^{−2}.
/// let a = DMatrix::from_element(1, 1, -2.0);
/// let b = DMatrix::zeros(1, 1);
/// let (x, _) = simulate(&a, &b, &[0.0, 1.0], &[1.0], &[vec![0.0], vec![0.0]], &Options::default())?;
/// // Sub-steps of 0.2/‖A‖∞ = 0.1: RK4 is within 4·10⁻⁶ of it.
/// assert!((x[1][0] - (-2f64).exp()).abs() < 1e-5);
/// # Ok::<(), adaptid_core::validation::ValidationError>(())
/// ```
pub fn simulate(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    t: &[f64],
    x0: &[f64],
    u: &[Vec<f64>],
    options: &Options,
) -> Result<(Vec<Vec<f64>>, usize), ValidationError> {
    check(a, b, t, x0, u)?;
    options.check()?;
    if t.is_empty() {
        return Err(ValidationError::TooFewSamples { got: 0, need: 1 });
    }
    let norm = a
        .row_iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let h_max = if norm > 0.0 {
        options.step_factor / norm
    } else {
        f64::INFINITY
    };
    // The count first: a record that needs too many sub-steps is refused
    // before any is taken, not after the limit's worth of them.
    let needed: f64 = t
        .windows(2)
        .map(|w| ((w[1] - w[0]) / h_max).ceil().max(1.0))
        .sum();
    if needed > options.max_substeps as f64 {
        return Err(ValidationError::TooManySteps {
            limit: options.max_substeps,
        });
    }
    let mut x = DVector::from_column_slice(x0);
    let mut out = Vec::with_capacity(t.len());
    out.push(x0.to_vec());
    let mut substeps = 0usize;
    let f = |x: &DVector<f64>, u: &DVector<f64>| a * x + b * u;
    for k in 1..t.len() {
        let span = t[k] - t[k - 1];
        // At most `max_substeps` (counted above).
        let steps = (span / h_max).ceil().max(1.0) as usize;
        let h = span / steps as f64;
        let (u0, u1) = (
            DVector::from_column_slice(&u[k - 1]),
            DVector::from_column_slice(&u[k]),
        );
        let (t0, du) = (t[k - 1], &u1 - &u0);
        // u linear between the samples; one RK4 step per sub-interval.
        let mut rhs = |s: f64, x: &DVector<f64>| f(x, &(&u0 + &du * ((s - t0) / span)));
        for j in 0..steps {
            x = Rk4.step(&mut rhs, t0 + j as f64 * h, &x, h);
        }
        substeps += steps;
        if !x.all_finite() {
            return Err(ValidationError::Diverged { t: t[k] });
        }
        out.push(x.iter().copied().collect());
    }
    Ok((out, substeps))
}

/// Simulates the model from the first measured state on the measured inputs
/// ([`simulate`]) and compares the prediction with the measured states `x`
/// (one row per sample): the [`fit`] and the residual [`whiteness`] test per
/// state. Needs at least `options.lags + 2` samples. A measured value beyond
/// [`statistics_limit`] is [`ValidationError::TooLarge`]; a prediction
/// beyond it is [`ValidationError::PredictionTooLarge`], a divergence like
/// [`ValidationError::Diverged`]: the statistics returned are always finite.
///
/// ```
/// use adaptid_core::validation::{compare, Options};
/// use nalgebra::DMatrix;
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.4]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
/// let t: Vec<f64> = (0..=1000).map(|k| 0.02 * k as f64).collect();
/// let u: Vec<Vec<f64>> = t.iter().map(|t| vec![(1.3 * t).sin()]).collect();
/// let (x, _) = adaptid_core::validation::simulate(&a, &b, &t, &[0.5, 0.0], &u, &Options::default())?;
/// // The model itself fits; doubling the stiffness does not.
/// assert!(compare(&a, &b, &t, &x, &u, &Options::default())?.mean_fit().unwrap() > 99.9);
/// let mut wrong = a.clone();
/// wrong[(1, 0)] = -8.0;
/// assert!(compare(&wrong, &b, &t, &x, &u, &Options::default())?.mean_fit().unwrap() < 50.0);
/// # Ok::<(), adaptid_core::validation::ValidationError>(())
/// ```
pub fn compare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    t: &[f64],
    x: &[Vec<f64>],
    u: &[Vec<f64>],
    options: &Options,
) -> Result<Comparison, ValidationError> {
    match options.lags.checked_add(2) {
        Some(need) if t.len() < need => {
            return Err(ValidationError::TooFewSamples { got: t.len(), need });
        }
        Some(_) => {}
        None => {
            return Err(ValidationError::TooManyLags {
                lags: options.lags,
                samples: t.len(),
            })
        }
    }
    if x.len() != t.len() {
        return Err(ValidationError::SizeMismatch {
            what: "x (samples)",
            expected: t.len(),
            got: x.len(),
        });
    }
    let n = a.nrows();
    for (k, xk) in x.iter().enumerate() {
        if xk.len() != n {
            return Err(ValidationError::SizeMismatch {
                what: "x (states)",
                expected: n,
                got: xk.len(),
            });
        }
        if xk.iter().any(|v| !v.is_finite()) {
            return Err(ValidationError::NonFinite {
                what: "x",
                index: k,
            });
        }
    }
    let limit = statistics_limit(t.len());
    for (index, xk) in x.iter().enumerate() {
        if let Some(state) = xk.iter().position(|v| v.abs() > limit) {
            return Err(ValidationError::TooLarge {
                what: "x",
                index,
                state,
                value: xk[state],
                limit,
            });
        }
    }
    let (predicted, substeps) = simulate(a, b, t, &x[0], u, options)?;
    // A finite prediction this large (an unstable model, short of overflow)
    // would give an infinite fit and NaN correlations: it diverged.
    for (k, row) in predicted.iter().enumerate() {
        if let Some(state) = row.iter().position(|v| v.abs() > limit) {
            return Err(ValidationError::PredictionTooLarge {
                state,
                t: t[k],
                value: row[state],
                limit,
            });
        }
    }
    let column = |rows: &[Vec<f64>], i: usize| rows.iter().map(|r| r[i]).collect::<Vec<f64>>();
    let mut fits = Vec::with_capacity(n);
    let mut tests = Vec::with_capacity(n);
    for i in 0..n {
        let (y, y_hat) = (column(x, i), column(&predicted, i));
        fits.push(fit(&y, &y_hat));
        let e: Vec<f64> = y.iter().zip(&y_hat).map(|(a, b)| a - b).collect();
        tests.push(whiteness(&e, options)?);
    }
    Ok(Comparison {
        predicted,
        fit: fits,
        whiteness: tests,
        substeps,
    })
}

/// The zero-order-hold discretisation of ẋ = A x + B u at sample time `dt`:
/// x_{k+1} = A_d x_k + B_d u_k with u held over each sample, from
/// `[A_d B_d; 0 I] = exp([A B; 0 0]·dt)` (nalgebra's scaling-and-squaring
/// Padé matrix exponential). `None` if the sizes do not fit or `dt` or an
/// entry is not finite, or `dt ≤ 0`, and when the exponential itself is not
/// finite (it overflows, or a norm as large as 10³⁰⁰ loses it).
///
/// ```
/// use adaptid_core::validation::zoh;
/// use nalgebra::DMatrix;
/// // ẋ = −a x + b u: A_d = e^{−a·dt}, B_d = b(1 − e^{−a·dt})/a.
/// let (a, b, dt) = (3.0, 2.0, 0.1);
/// let (ad, bd) = zoh(&DMatrix::from_element(1, 1, -a), &DMatrix::from_element(1, 1, b), dt).unwrap();
/// assert!((ad[(0, 0)] - (-a * dt).exp()).abs() < 1e-14);
/// assert!((bd[(0, 0)] - b * (1.0 - (-a * dt).exp()) / a).abs() < 1e-14);
/// ```
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let (n, m) = (a.nrows(), b.ncols());
    if a.ncols() != n || b.nrows() != n || !(dt.is_finite() && dt > 0.0) {
        return None;
    }
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return None;
    }
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    big.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = big.exp();
    if e.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_and_results_that_mean_nothing_are_refused_not_returned() {
        let a = DMatrix::from_element(1, 1, -1.0);
        let b = DMatrix::from_element(1, 1, 1.0);
        let t = [0.0, 0.5, 1.0];
        let u = vec![vec![1.0]; 3];
        // A NaN or negative sub-step factor took one RK4 step an interval.
        for step_factor in [f64::NAN, -0.2, f64::INFINITY] {
            let options = Options {
                step_factor,
                ..Options::default()
            };
            assert!(matches!(
                simulate(&a, &b, &t, &[0.0], &u, &options),
                Err(ValidationError::InvalidOption {
                    name: "step_factor",
                    ..
                })
            ));
        }
        // A NaN z made every residual white.
        let options = Options {
            z: f64::NAN,
            ..Options::default()
        };
        assert!(matches!(
            whiteness(&[1.0, -1.0, 1.0, -1.0], &Options { lags: 2, ..options }),
            Err(ValidationError::InvalidOption { name: "z", .. })
        ));
        assert!(Options {
            max_outside: 1.5,
            ..Options::default()
        }
        .check()
        .is_err());
        // No samples: no rows, not x(0) as if it were a prediction.
        assert_eq!(
            simulate(&a, &b, &[], &[0.0], &[], &Options::default()),
            Err(ValidationError::TooFewSamples { got: 0, need: 1 })
        );
        // A fit with a NaN is undefined.
        assert_eq!(fit(&[1.0, 2.0], &[1.0, f64::NAN]), None);
        // e^{A·dt} that overflows is no discrete form.
        let one = DMatrix::from_element(1, 1, 1.0);
        assert!(zoh(&one, &one, 1e6).is_none());
        assert!(zoh(&DMatrix::from_element(1, 1, 1e300), &one, 1.0).is_none());
        assert!(zoh(&-&one, &one, 1.0).is_some());
    }

    #[test]
    fn a_record_beyond_the_sub_step_budget_is_refused_before_it_is_simulated() {
        // ẋ = 10⁶·x overflows in the first interval; 100 intervals of 0.01
        // at sub-steps of 0.2·10⁻⁶ need 5·10⁶ of them, over a budget of 10⁶.
        // Refused on the count, not after a million sub-steps (nor on the
        // divergence they would reach first).
        let a = DMatrix::from_element(1, 1, 1e6);
        let b = DMatrix::zeros(1, 1);
        let t: Vec<f64> = (0..=100).map(|k| 0.01 * k as f64).collect();
        let u = vec![vec![0.0]; t.len()];
        let options = Options {
            max_substeps: 1_000_000,
            ..Options::default()
        };
        assert_eq!(
            simulate(&a, &b, &t, &[1.0], &u, &options).unwrap_err(),
            ValidationError::TooManySteps { limit: 1_000_000 }
        );
        // Within the budget the same model is simulated, and diverges.
        let short = &t[..2];
        let options = Options {
            max_substeps: 100_000,
            ..Options::default()
        };
        assert!(matches!(
            simulate(&a, &b, short, &[1.0], &u[..2], &options),
            Err(ValidationError::Diverged { .. })
        ));
    }

    #[test]
    fn fit_and_autocorrelation_against_hand_computed_values() {
        // y = [0, 1, 2, 3], ŷ = [0, 1, 2, 2]: ‖e‖ = 1, ‖y − 1.5‖ = √5.
        let f = fit(&[0.0, 1.0, 2.0, 3.0], &[0.0, 1.0, 2.0, 2.0]).unwrap();
        assert!((f - 100.0 * (1.0 - 1.0 / 5f64.sqrt())).abs() < 1e-12, "{f}");
        // A prediction at the mean fits 0 %, one twice as far off −100 %.
        assert!(fit(&[1.0, 3.0], &[2.0, 2.0]).unwrap().abs() < 1e-12);
        assert!((fit(&[1.0, 3.0], &[3.0, 1.0]).unwrap() + 100.0).abs() < 1e-12);
        // e = [1, 2, 3]: mean 2, d = [−1, 0, 1], Σd² = 2; lag 1: 0, lag 2: −1/2.
        assert_eq!(
            autocorrelation(&[1.0, 2.0, 3.0], 2),
            Ok(vec![1.0, 0.0, -0.5])
        );
        assert_eq!(autocorrelation(&[4.0, 4.0], 1), Ok(vec![0.0, 0.0]));
    }

    #[test]
    fn white_noise_passes_and_the_band_is_z_over_root_n() {
        // A fixed pseudo-random sequence (LCG) is white to the test.
        let mut s: u64 = 12345;
        let e: Vec<f64> = (0..4000)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let w = whiteness(&e, &Options::default()).unwrap();
        assert!(w.white, "{:?}", w.outside);
        assert_eq!(w.band, 2.576 / 4000f64.sqrt());
    }

    #[test]
    fn zoh_matches_closed_forms() {
        let (a, b, dt) = (0.7, -1.5, 0.25);
        let (ad, bd) = zoh(
            &DMatrix::from_element(1, 1, -a),
            &DMatrix::from_element(1, 1, b),
            dt,
        )
        .unwrap();
        assert!((ad[(0, 0)] - (-a * dt).exp()).abs() < 1e-15);
        assert!((bd[(0, 0)] - b * (1.0 - (-a * dt).exp()) / a).abs() < 1e-15);
        // The rotation generator [0 ω; −ω 0] with B = [0; 1]:
        // A_d = [cos sin; −sin cos](ω dt), B_d = [(1 − cos)/ω, sin/ω].
        let (w, dt) = (2.0, 0.3);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, w, -w, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (ad, bd) = zoh(&a, &b, dt).unwrap();
        let (c, s) = ((w * dt).cos(), (w * dt).sin());
        let expect_a = DMatrix::from_row_slice(2, 2, &[c, s, -s, c]);
        let expect_b = DMatrix::from_row_slice(2, 1, &[(1.0 - c) / w, s / w]);
        assert!((ad - expect_a).amax() < 1e-14);
        assert!((&bd - expect_b).amax() < 1e-14, "{bd}");
        assert!(zoh(&a, &b, 0.0).is_none());
        assert!(zoh(&a, &DMatrix::zeros(3, 1), 0.1).is_none());
    }

    #[test]
    fn errors_are_typed() {
        let a = DMatrix::from_element(1, 1, -1.0);
        let b = DMatrix::from_element(1, 1, 1.0);
        let t: Vec<f64> = (0..30).map(f64::from).collect();
        let x = vec![vec![0.0]; 30];
        let u = vec![vec![0.0]; 30];
        let o = Options::default();
        assert_eq!(
            compare(&a, &b, &t[..5], &x[..5], &u[..5], &o).unwrap_err(),
            ValidationError::TooFewSamples { got: 5, need: 27 }
        );
        let mut bad = u.clone();
        bad[3][0] = f64::NAN;
        assert_eq!(
            compare(&a, &b, &t, &x, &bad, &o).unwrap_err(),
            ValidationError::NonFinite {
                what: "u",
                index: 3
            }
        );
        assert!(matches!(
            compare(&a, &DMatrix::zeros(2, 1), &t, &x, &u, &o).unwrap_err(),
            ValidationError::SizeMismatch { .. }
        ));
        let mut back = t.clone();
        back[4] = 2.0;
        assert!(matches!(
            compare(&a, &b, &back, &x, &u, &o).unwrap_err(),
            ValidationError::TimeNotIncreasing { index: 4, .. }
        ));
        // An unstable model over a long record overflows.
        let up = DMatrix::from_element(1, 1, 50.0);
        let long: Vec<f64> = (0..100).map(|k| 10.0 * k as f64).collect();
        let ones = vec![vec![1.0]; 100];
        assert!(matches!(
            compare(&up, &b, &long, &ones, &ones, &o).unwrap_err(),
            ValidationError::Diverged { .. }
        ));
    }

    #[test]
    fn lags_beyond_usize_or_the_record_are_typed_errors_not_panics() {
        let a = DMatrix::from_element(1, 1, -1.0);
        let b = DMatrix::from_element(1, 1, 1.0);
        let t: Vec<f64> = (0..30).map(f64::from).collect();
        let x = vec![vec![0.0]; 30];
        let u = vec![vec![0.0]; 30];
        // L + 2 wraps for these two: the check must not.
        for lags in [usize::MAX, usize::MAX - 1] {
            let o = Options {
                lags,
                ..Options::default()
            };
            assert_eq!(
                compare(&a, &b, &t, &x, &u, &o).unwrap_err(),
                ValidationError::TooManyLags { lags, samples: 30 }
            );
            assert_eq!(
                autocorrelation(&[1.0, 2.0], lags),
                Err(ValidationError::TooManyLags { lags, samples: 2 })
            );
            assert!(whiteness(&[1.0, 2.0], &o).is_err());
        }
        // Lag N has no product: refused, not padded with zeros.
        assert!(autocorrelation(&[1.0, 2.0, 3.0], 3).is_err());
        assert!(autocorrelation(&[], 0).is_err());
    }

    #[test]
    fn a_finite_prediction_too_large_for_the_statistics_is_a_divergence() {
        // ẋ = 5x from x(0) = 1 over t ∈ [0, 100]: e^{500} ≈ 1e217 is finite,
        // but its square is not; the fit was −∞ and the residual "white".
        let a = DMatrix::from_element(1, 1, 5.0);
        let b = DMatrix::zeros(1, 1);
        let t: Vec<f64> = (0..=1000).map(|k| 0.1 * k as f64).collect();
        let x: Vec<Vec<f64>> = t.iter().map(|t| vec![t.cos()]).collect();
        let u = vec![vec![0.0]; t.len()];
        let o = Options::default();
        let (y, _) = simulate(&a, &b, &t, &x[0], &u, &o).unwrap();
        assert!(y.iter().all(|r| r[0].is_finite()) && y[1000][0] > 1e200);
        let limit = statistics_limit(t.len());
        match compare(&a, &b, &t, &x, &u, &o).unwrap_err() {
            ValidationError::PredictionTooLarge {
                state: 0,
                t: at,
                value,
                limit: l,
            } => {
                assert_eq!(l, limit);
                assert!(value > limit && at > 60.0 && at < 80.0, "{value} at {at}");
            }
            e => panic!("{e:?}"),
        }
        // Measured values that large are the data's problem, located.
        let mut huge = x.clone();
        huge[7][0] = 1e200;
        assert_eq!(
            compare(&DMatrix::from_element(1, 1, -1.0), &b, &t, &huge, &u, &o).unwrap_err(),
            ValidationError::TooLarge {
                what: "x",
                index: 7,
                state: 0,
                value: 1e200,
                limit
            }
        );
        // And an overflowed correlation is never counted as white.
        let w = whiteness(
            &[1e300, -1e300, 1e300, -1e300, 1e300],
            &Options { lags: 2, ..o },
        )
        .unwrap();
        assert!(w.autocorrelation.iter().any(|r| !r.is_finite()));
        assert!(!w.white && w.outside == vec![1, 2], "{w:?}");
    }
}
