//! The block (batch-means) jackknife of theory §8.2, on the filtered
//! regression of theory §3 run beside the identifier.

use std::vec::Vec;

use nalgebra::{DMatrix, DVector, DefaultAllocator, Dim, OMatrix, OVector, U1};

use crate::dims::{Shapes, Square};

use super::{Confidence, ConfidenceGate};
use crate::check::{ensure_finite, ensure_positive, ensure_size};
use crate::filtered::{FilterState, Filtered};
use crate::sim::{Event, LazyRecord, Record};
use crate::{Error, Observer, Parameterisation};

/// The sums of one block of time: ∫Φ_fᵀz/m², ∫Φ_fᵀΦ_f/m², ∫|z|²/m² and its length.
#[derive(Debug, Clone)]
struct Block<P: Dim>
where
    DefaultAllocator: Square<P>,
{
    r: OVector<f64, P>,
    info: OMatrix<f64, P, P>,
    zz: f64,
    duration: f64,
}

impl<P: Dim> Block<P>
where
    DefaultAllocator: Square<P>,
{
    fn zero(p: P) -> Self {
        Self {
            r: OVector::zeros_generic(p, U1),
            info: OMatrix::zeros_generic(p, p),
            zz: 0.0,
            duration: 0.0,
        }
    }
    fn add(&mut self, other: &Self) {
        self.r += &other.r;
        self.info += &other.info;
        self.zz += other.zz;
        self.duration += other.duration;
    }
}

/// The sensitivities of a normalised-gradient estimate to one block (theory
/// §8.2): a = ∫ᵦΨ(t, s)ΓΦ_fᵀz/m² ds and C = ∫ᵦΨ(t, s)ΓΦ_fᵀΦ_f/m² ds, Ψ the
/// transition matrix of θ̃̇ = −ΓΦ_fᵀΦ_f θ̃/m², carried forward to the last sample.
#[derive(Debug, Clone)]
struct Sensitivity<P: Dim>
where
    DefaultAllocator: Square<P>,
{
    a: OVector<f64, P>,
    c: OMatrix<f64, P, P>,
}

impl<P: Dim> Sensitivity<P>
where
    DefaultAllocator: Square<P>,
{
    fn zero(p: P) -> Self {
        Self {
            a: OVector::zeros_generic(p, U1),
            c: OMatrix::zeros_generic(p, p),
        }
    }
}

/// The gradient law's gain and the sensitivities of its estimate, per block.
#[derive(Debug, Clone)]
struct Gradient<P: Dim>
where
    DefaultAllocator: Square<P>,
{
    gain: OMatrix<f64, P, P>,
    blocks: Vec<Sensitivity<P>>,
    current: Sensitivity<P>,
}

/// The integrand of the sums at one sample.
#[derive(Debug, Clone)]
struct Point<N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    t: f64,
    x: OVector<f64, N>,
    u: OVector<f64, M>,
    sums: Block<P>,
}

/// Confidence from the measured samples (theory §8.2): the filtered
/// regression z = Φ_fθ of theory §3 (ξ̇ = −λξ + x, η̇ = −λη + u from zero at
/// the first sample, x and u linear between samples, integrated exactly),
/// with ∫Φ_fᵀz/m², ∫Φ_fᵀΦ_f/m² and ∫|z|²/m² summed (trapezoidal rule) over
/// consecutive blocks of time of length `block_length`.
///
/// At the end of a run, for an estimate θ̂ and a gain G (the least-squares
/// Γ(t), or the inverse of the accumulated information), each block b gives
/// gᵦ = rᵦ − Rᵦθ̂ and the estimate without that block, θ̂ − dᵦ with
/// (G⁻¹ − Rᵦ)dᵦ = gᵦ; the jackknife covariance is
/// Σ = (B − 1)/B · Σᵦ (dᵦ − d̄)(dᵦ − d̄)ᵀ, with Student-t intervals on B − 1
/// degrees of freedom. Blocks must be much longer than the filters' memory
/// 1/λ (and than any correlation of the measurement noise) for their sums to
/// be nearly independent: 5/λ or more. A trailing block shorter than half a
/// block is merged into the one before.
///
/// Feed it every measured sample, in time order: [`push`](Self::push) in
/// an online loop, `on_sample` of
/// [`SampledSimulation::run_with_samples`](crate::sampled::SampledSimulation::run_with_samples)
/// with the *measured* state, or as the [`Observer`] of a
/// [`Simulation`](crate::Simulation) (it takes every step).
///
/// ```
/// use adaptid_core::confidence::BlockConfidence;
/// use adaptid_core::noise::WhiteNoise;
/// use adaptid_core::sampled::{Sample, SampledSimulation};
/// use adaptid_core::*;
/// use nalgebra::{Matrix2, Matrix2x1, Vector2};
/// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// let par = FullMatrix::<f64, 2, 1, 4>::new(b)?;
/// let law = LeastSquares::new(1e4 * nalgebra::Matrix4::identity(), 2.0, 0.01)?;
/// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par.clone(), law).build()?;
/// let u = PerChannel([SumOfSinusoids([Sinusoid::new(2.0, 1.0), Sinusoid::new(2.0, 3.0)])]);
/// let mut blocks = BlockConfidence::new(par, 2.0, 0.01, 5.0)?;
/// let out = SampledSimulation::new(LinearPlant::new(a, b)?, u, id)
///     .noise(WhiteNoise::new(Vector2::new(0.01, 0.01), 7)?)
///     .dt(0.01)
///     .t_end(100.0)
///     .record_every(10.0)
///     .run_with_samples(&mut NoObserver, &mut |s: &Sample<f64, nalgebra::U2, nalgebra::U1, nalgebra::U4>| {
///         blocks.push(s.t, &s.measured, &s.u).unwrap()
///     })?;
/// let state = out.identifier.state();
/// let c = blocks.least_squares(&state.theta_hat, &state.law.gamma, 0.95)?;
/// assert_eq!(c.degrees_of_freedom(), 19.0); // 20 blocks of 5
/// let a10 = c.interval(2)?; // Â[1][0] = −4
/// assert!(a10.half_width < 0.05 && (a10.centre + 4.0).abs() < 0.05);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct BlockConfidence<Par, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    parameterisation: Par,
    lambda: f64,
    alpha: f64,
    block_length: f64,
    filter: FilterState<f64, N, M>,
    last: Option<Point<N, M, P>>,
    current: Block<P>,
    blocks: Vec<Block<P>>,
    /// Σ of every full block but the last, in order: with the last and the
    /// trailing part it gives the total in O(1) per call, summed in the same
    /// order as over [`all_blocks`](Self::all_blocks) (so to the bit).
    before_last: Block<P>,
    intervals: usize,
    gradient: Option<Gradient<P>>,
    fault: Option<Error>,
}

impl<Par, N: Dim, M: Dim, P: Dim> BlockConfidence<Par, N, M, P>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The filtered regression of `parameterisation` with filter pole λ and
    /// normalisation α (those of the law, for least squares), summed over
    /// blocks of `block_length`.
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// assert!(BlockConfidence::new(par.clone(), 2.0, 0.01, 5.0).is_ok());
    /// assert!(BlockConfidence::new(par, 2.0, 0.01, 0.0).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for λ or the block length not finite and > 0,
    /// or α not finite and ≥ 0.
    pub fn new(
        parameterisation: Par,
        lambda: f64,
        alpha: f64,
        block_length: f64,
    ) -> Result<Self, Error> {
        ensure_positive("λ", lambda)?;
        ensure_positive("block length", block_length)?;
        if !(alpha >= 0.0 && alpha.is_finite()) {
            return Err(Error::NotPositive {
                name: "α (must be ≥ 0)",
                value: alpha,
            });
        }
        let (n, m, p) = parameterisation.shape();
        Ok(Self {
            parameterisation,
            lambda,
            alpha,
            block_length,
            filter: FilterState::zeros(n, m),
            last: None,
            current: Block::zero(p),
            blocks: Vec::new(),
            before_last: Block::zero(p),
            intervals: 0,
            gradient: None,
            fault: None,
        })
    }

    /// Also tracks the sensitivities of a [`NormalisedGradient`](crate::NormalisedGradient)
    /// estimate with gain Γ = `gain` (and this accumulator's λ and α, which
    /// must be the law's), for [`gradient`](Self::gradient). Costs B·P³ per
    /// sample (B blocks so far).
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// use nalgebra::Matrix4;
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let b = BlockConfidence::new(par.clone(), 2.0, 0.01, 5.0)?.with_gradient_gain(10.0 * Matrix4::identity())?;
    /// assert!(BlockConfidence::new(par, 2.0, 0.01, 5.0)?.with_gradient_gain(-Matrix4::identity()).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotSymmetric`], [`Error::NotPositiveDefinite`] or
    /// [`Error::NonFinite`] for a gain that is not symmetric positive definite.
    pub fn with_gradient_gain(mut self, gain: OMatrix<f64, P, P>) -> Result<Self, Error> {
        crate::check::ensure_symmetric_positive_definite("gradient gain Γ", &gain)?;
        let (_, _, p) = self.parameterisation.shape();
        ensure_size("gradient gain Γ", &gain, p.value())?;
        self.gradient = Some(Gradient {
            gain,
            blocks: Vec::new(),
            current: Sensitivity::zero(p),
        });
        Ok(self)
    }

    /// The confidence of a [`NormalisedGradient`](crate::NormalisedGradient)
    /// estimate θ̂ (theory §8.2): the estimate's error is
    /// Ψ(T, 0)θ̃(0) + Σᵦ∫ᵦΨ(T, s)ΓΦ_fᵀn/m², and block b's share, with the
    /// residual at θ̂, is hᵦ = aᵦ − Cᵦθ̂. With dᵦ = (I − Cᵦ)⁻¹hᵦ (for least
    /// squares this is the jackknife's dᵦ) Σ = (B − 1)/B·Σᵦ(dᵦ − d̄)(dᵦ − d̄)ᵀ,
    /// with Student-t intervals on the fewest effective degrees of freedom
    /// (Satterthwaite, (Σᵦdᵦᵢ²)²/Σᵦdᵦᵢ⁴, over the parameters; at most B − 1):
    /// a gradient law forgets old blocks, so fewer of them carry weight. It
    /// does not cover the transient Ψ(T, 0)θ̃(0): the law must have converged.
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// use nalgebra::{Matrix4, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let b = BlockConfidence::new(par, 2.0, 0.01, 5.0)?;
    /// // Without with_gradient_gain there are no sensitivities.
    /// assert!(b.gradient(&Vector4::zeros(), 0.95).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InsufficientData`] without [`with_gradient_gain`](Self::with_gradient_gain),
    /// with fewer than max(P + 1, 4) blocks, or fewer than 3 effective degrees
    /// of freedom; [`Error::NotPositiveDefinite`] when some I − Cᵦ is singular;
    /// [`Error::NonFinite`] for a non-finite θ̂; [`Error::OutOfRange`] for the level.
    pub fn gradient(
        &self,
        theta_hat: &OVector<f64, P>,
        level: f64,
    ) -> Result<Confidence<P>, Error> {
        self.ensure_parameters(theta_hat, None)?;
        ensure_finite("θ̂", theta_hat)?;
        let Some(g) = &self.gradient else {
            return Err(Error::InsufficientData {
                name: "gradient sensitivities (call with_gradient_gain first)",
                needed: 1,
                found: 0,
            });
        };
        let mut blocks = g.blocks.clone();
        if self.current.duration > 0.0 {
            match blocks.last_mut() {
                Some(last) if self.current.duration < 0.5 * self.block_length => {
                    last.a += &g.current.a;
                    last.c += &g.current.c;
                }
                _ => blocks.push(g.current.clone()),
            }
        }
        let (_, _, p) = self.parameterisation.shape();
        let size = p.value();
        let needed = (size + 1).max(4);
        if blocks.len() < needed {
            return Err(Error::InsufficientData {
                name: "blocks for the gradient covariance",
                needed,
                found: blocks.len(),
            });
        }
        let identity = OMatrix::<f64, P, P>::identity_generic(p, p);
        let deltas = blocks
            .iter()
            .map(|b| solve(&(&identity - &b.c), &(&b.a - &b.c * theta_hat)))
            .collect::<Result<Vec<_>, _>>()?;
        let (spread, count) = centred_spread(p, &deltas);
        let mut dof = count - 1.0;
        for i in 0..size {
            let (s2, s4) = deltas.iter().fold((0.0, 0.0), |(s2, s4), d| {
                let v = d[i] * d[i];
                (s2 + v, s4 + v * v)
            });
            if s4 > 0.0 {
                dof = dof.min(s2 * s2 / s4);
            }
        }
        if dof < 3.0 {
            return Err(Error::InsufficientData {
                name: "effective degrees of freedom for the gradient covariance",
                needed: 3,
                found: dof as usize,
            });
        }
        Confidence::student(
            theta_hat.clone(),
            spread * ((count - 1.0) / count),
            level,
            dof,
        )
    }

    /// θ̂ (and Γ) of the parameters' size: always at static sizes, checked at
    /// run-time sizes, where a product of mismatched shapes would panic.
    fn ensure_parameters(
        &self,
        theta_hat: &OVector<f64, P>,
        gamma: Option<&OMatrix<f64, P, P>>,
    ) -> Result<(), Error> {
        let p = self.current.r.len();
        crate::check::ensure_len("θ̂", theta_hat, p)?;
        match gamma {
            Some(g) => ensure_size("Γ", g, p),
            None => Ok(()),
        }
    }

    fn point(&self, t: f64, x: &OVector<f64, N>, u: &OVector<f64, M>) -> Point<N, M, P> {
        let f = Filtered::new(
            &self.parameterisation,
            self.lambda,
            self.alpha,
            &self.filter,
            x,
            &OVector::zeros_generic(self.parameterisation.shape().2, U1),
        );
        let phi_t = f.phi.transpose() / f.m2;
        Point {
            t,
            x: x.clone(),
            u: u.clone(),
            sums: Block {
                r: &phi_t * &f.z,
                info: &phi_t * &f.phi,
                zz: f.z.norm_squared() / f.m2,
                duration: 0.0,
            },
        }
    }

    /// Takes the measured sample (x, u) at time t (strictly after the
    /// previous one; the first sample starts the filters from zero).
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// use nalgebra::{Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let mut b = BlockConfidence::new(par, 2.0, 0.01, 1.0)?;
    /// b.push(0.0, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?;
    /// b.push(0.5, &Vector2::new(0.5, 0.1), &Vector1::new(1.0))?;
    /// assert!(b.push(0.5, &Vector2::zeros(), &Vector1::new(0.0)).is_err()); // not after
    /// assert_eq!(b.elapsed(), 0.5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite t, x or u; [`Error::NotPositive`]
    /// for t not after the previous sample. Nothing is changed then.
    pub fn push(&mut self, t: f64, x: &OVector<f64, N>, u: &OVector<f64, M>) -> Result<(), Error> {
        crate::check::ensure_len("x", x, self.filter.xi.len())?;
        crate::check::ensure_len("u", u, self.filter.eta.len())?;
        ensure_finite("x", x)?;
        ensure_finite("u", u)?;
        if !t.is_finite() {
            return Err(Error::NonFinite {
                name: "sample time",
                index: 0,
            });
        }
        let Some(last) = &self.last else {
            self.last = Some(self.point(t, x, u));
            return Ok(());
        };
        let h = t - last.t;
        ensure_positive("time since the previous sample", h)?;
        // ξ̇ = −λξ + x with x linear over [0, h]: ξ(h) = e·ξ(0) + a₀x₀ + a₁x₁,
        // e = e^{−λh}, a₁ = (λh − 1 + e)/(λ²h), a₀ = (1 − e)/λ − a₁.
        let lh = self.lambda * h;
        let em1 = num_traits::Float::exp_m1(-lh); // e − 1, accurate for small λh
        let e = 1.0 + em1;
        let a1 = (lh + em1) / (self.lambda * lh);
        let a0 = -em1 / self.lambda - a1;
        self.filter.xi = &self.filter.xi * e + &last.x * a0 + x * a1;
        self.filter.eta = &self.filter.eta * e + &last.u * a0 + u * a1;
        let next = self.point(t, x, u);
        let half = 0.5 * h;
        self.current.add(&Block {
            r: (&last.sums.r + &next.sums.r) * half,
            info: (&last.sums.info + &next.sums.info) * half,
            zz: (last.sums.zz + next.sums.zz) * half,
            duration: h,
        });
        self.intervals += 1;
        if let Some(g) = &mut self.gradient {
            // Ψ over the interval to second order: I − M + M²/2, M = Γ∫Φ_fᵀΦ_f/m².
            let (p, _) = g.gain.shape_generic();
            let m = &g.gain * (&last.sums.info + &next.sums.info) * half;
            let psi = OMatrix::<f64, P, P>::identity_generic(p, p) - &m + &m * &m * 0.5;
            for s in g.blocks.iter_mut().chain(core::iter::once(&mut g.current)) {
                s.a = &psi * &s.a;
                s.c = &psi * &s.c;
            }
            // This interval's own contribution, carried half of it.
            let mid = OMatrix::<f64, P, P>::identity_generic(p, p) - &m * 0.5;
            g.current.a += &mid * &g.gain * (&last.sums.r + &next.sums.r) * half;
            g.current.c += &mid * &m;
        }
        if self.current.duration >= self.block_length * (1.0 - 1e-9) {
            if let Some(last) = self.blocks.last() {
                self.before_last.add(last);
            }
            let p = self.current.r.shape_generic().0;
            self.blocks
                .push(core::mem::replace(&mut self.current, Block::zero(p)));
            if let Some(g) = &mut self.gradient {
                g.blocks
                    .push(core::mem::replace(&mut g.current, Sensitivity::zero(p)));
            }
        }
        self.last = Some(next);
        Ok(())
    }

    /// The blocks so far: the full ones, the trailing part merged into the
    /// last when shorter than half a block.
    fn all_blocks(&self) -> Vec<Block<P>> {
        let mut blocks = self.blocks.clone();
        let (merged, last) = self.tail();
        if let Some(last) = last {
            match blocks.last_mut() {
                Some(b) if merged => *b = last,
                _ => blocks.push(last),
            }
        }
        blocks
    }

    /// What the trailing part adds to the full blocks: `(true, b)` when it is
    /// merged into the last full block (`b` that block with it), `(false, b)`
    /// when it is a block of its own (`b` the trailing part), `(false, None)`
    /// when there is none.
    fn tail(&self) -> (bool, Option<Block<P>>) {
        if self.current.duration <= 0.0 {
            return (false, None);
        }
        match self.blocks.last() {
            Some(last) if self.current.duration < 0.5 * self.block_length => {
                let mut last = last.clone();
                last.add(&self.current);
                (true, Some(last))
            }
            _ => (false, Some(self.current.clone())),
        }
    }

    /// Σ over [`all_blocks`](Self::all_blocks), in their order, without
    /// copying them: called at every sample by a gate on Γ(t).
    fn total(&self) -> Block<P> {
        let mut total = self.before_last.clone();
        let (merged, tail) = self.tail();
        if !merged {
            if let Some(last) = self.blocks.last() {
                total.add(last);
            }
        }
        if let Some(tail) = tail {
            total.add(&tail);
        }
        total
    }

    /// The number of blocks B the jackknife would use now.
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// use nalgebra::{Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let mut b = BlockConfidence::new(par, 2.0, 0.01, 1.0)?;
    /// for k in 0..=25 { b.push(0.1 * k as f64, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?; }
    /// assert_eq!(b.block_count(), 3); // 1, 1 and the trailing 0.5
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn block_count(&self) -> usize {
        let (merged, tail) = self.tail();
        self.blocks.len() + usize::from(tail.is_some() && !merged)
    }

    /// The time covered since the first sample.
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// assert_eq!(BlockConfidence::new(par, 2.0, 0.01, 1.0)?.elapsed(), 0.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn elapsed(&self) -> f64 {
        self.blocks.iter().map(|b| b.duration).sum::<f64>() + self.current.duration
    }

    /// The accumulated information R = ∫Φ_fᵀΦ_f/m² dt (the least-squares
    /// Γ(t)⁻¹ less Γ₀⁻¹).
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// use nalgebra::{Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let mut b = BlockConfidence::new(par, 2.0, 0.0, 1.0)?;
    /// b.push(0.0, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?;
    /// b.push(1e-3, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?;
    /// // ξ₀(1e-3) ≈ 1e-3: R₀₀ ≈ ½·1e-3·(1e-3)² by the trapezoidal rule
    /// assert!((b.information()[(0, 0)] - 5e-10).abs() < 1e-12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn information(&self) -> OMatrix<f64, P, P> {
        self.total().info
    }

    /// The first error met as an [`Observer`] (where it cannot return one).
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// assert!(BlockConfidence::new(par, 2.0, 0.01, 1.0)?.fault().is_none());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn fault(&self) -> Option<&Error> {
        self.fault.as_ref()
    }

    /// The confidence of a least-squares estimate θ̂ with covariance matrix
    /// Γ(t) (`state.law.gamma` of a [`LeastSquares`](crate::LeastSquares)
    /// identifier, at the time of the last sample pushed): the block
    /// jackknife with G = Γ (theory §8.2), Student-t intervals on B − 1
    /// degrees of freedom at `level`. A full run: [`BlockConfidence`].
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, Error, FullMatrix};
    /// use nalgebra::{Matrix4, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let mut b = BlockConfidence::new(par, 2.0, 0.01, 1.0)?;
    /// for k in 0..=30 { b.push(0.1 * k as f64, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?; }
    /// // Three blocks: too few for P = 4 (P + 1 = 5 needed).
    /// let err = b.least_squares(&Vector4::zeros(), &Matrix4::identity(), 0.95).unwrap_err();
    /// assert!(matches!(err, Error::InsufficientData { needed: 5, found: 3, .. }));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InsufficientData`] for fewer than max(P + 1, 4) blocks;
    /// [`Error::NonFinite`] for a non-finite θ̂ or Γ;
    /// [`Error::NotPositiveDefinite`] when G⁻¹ − Rᵦ is singular for some block
    /// (a block that holds all the information about a direction);
    /// [`Error::OutOfRange`] for a level outside (0, [`MAX_LEVEL`](super::MAX_LEVEL)].
    pub fn least_squares(
        &self,
        theta_hat: &OVector<f64, P>,
        gamma: &OMatrix<f64, P, P>,
        level: f64,
    ) -> Result<Confidence<P>, Error> {
        self.ensure_parameters(theta_hat, Some(gamma))?;
        ensure_finite("Γ", gamma)?;
        self.jackknife(theta_hat, gamma, level)
    }

    /// The confidence of the estimate θ̂ of any law — the gradient and
    /// Lyapunov laws, which have no covariance of their own — from the
    /// information of the same data: the block jackknife with G = R⁻¹,
    /// R = [`information`](Self::information) (theory §8.2). It is the
    /// covariance of the least-squares estimate from these samples; it
    /// describes θ̂ once the law has converged to that estimate, and widens
    /// (through the residuals gᵦ) when θ̂ is elsewhere.
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// use nalgebra::{Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let mut b = BlockConfidence::new(par, 2.0, 0.01, 1.0)?;
    /// b.push(0.0, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?;
    /// // Two blocks only: too few for four parameters.
    /// b.push(1.0, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?;
    /// b.push(2.0, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?;
    /// assert!(b.regression(&Vector4::zeros(), 0.95).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`least_squares`](Self::least_squares), and
    /// [`Error::NotPositiveDefinite`] when R is singular (a direction of θ
    /// the data do not excite).
    pub fn regression(
        &self,
        theta_hat: &OVector<f64, P>,
        level: f64,
    ) -> Result<Confidence<P>, Error> {
        let gain = self
            .total()
            .info
            .cholesky()
            .ok_or(Error::NotPositiveDefinite {
                name: "accumulated information R",
                min_eigenvalue: 0.0,
            })?
            .inverse();
        self.jackknife(theta_hat, &gain, level)
    }

    /// The naive covariance ĥσ̂²Γ, which treats the normalised prediction
    /// error as white: σ̂² = ∫|z − Φ_fθ̂|²/m² dt/(N·T), ĥ the mean sample
    /// interval, normal intervals. For comparison only: the filtered noise is
    /// coloured and this is not calibrated (theory §8.1 gives the figures).
    ///
    /// ```
    /// use adaptid_core::{confidence::BlockConfidence, FullMatrix};
    /// use nalgebra::{Matrix4, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let mut b = BlockConfidence::new(par, 2.0, 0.01, 1.0)?;
    /// for k in 0..=10 { b.push(0.1 * k as f64, &Vector2::new(1.0, 0.0), &Vector1::new(0.0))?; }
    /// let c = b.white_noise(&Vector4::zeros(), &Matrix4::identity(), 0.95)?;
    /// assert!(c.standard_errors()[0] > 0.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InsufficientData`] before two samples; as
    /// [`least_squares`](Self::least_squares) for θ̂, Γ and the level.
    pub fn white_noise(
        &self,
        theta_hat: &OVector<f64, P>,
        gamma: &OMatrix<f64, P, P>,
        level: f64,
    ) -> Result<Confidence<P>, Error> {
        self.ensure_parameters(theta_hat, Some(gamma))?;
        ensure_finite("θ̂", theta_hat)?;
        ensure_finite("Γ", gamma)?;
        if self.intervals == 0 {
            return Err(Error::InsufficientData {
                name: "samples for the white-noise covariance",
                needed: 2,
                found: self.intervals.min(1),
            });
        }
        let total = self.total();
        let residual = (total.zz - 2.0 * theta_hat.dot(&total.r)
            + theta_hat.dot(&(&total.info * theta_hat)))
        .max(0.0);
        let states = self.filter.xi.len();
        let sigma2 = residual / (states as f64 * total.duration);
        let h = total.duration / self.intervals as f64;
        Confidence::normal(theta_hat.clone(), gamma * (h * sigma2), level)
    }

    fn jackknife(
        &self,
        theta_hat: &OVector<f64, P>,
        gain: &OMatrix<f64, P, P>,
        level: f64,
    ) -> Result<Confidence<P>, Error> {
        self.ensure_parameters(theta_hat, None)?;
        ensure_finite("θ̂", theta_hat)?;
        let blocks = self.all_blocks();
        let (p, _) = gain.shape_generic();
        let needed = (p.value() + 1).max(4);
        if blocks.len() < needed {
            return Err(Error::InsufficientData {
                name: "blocks for the jackknife covariance",
                needed,
                found: blocks.len(),
            });
        }
        let identity = OMatrix::<f64, P, P>::identity_generic(p, p);
        // (G⁻¹ − Rᵦ)d = g  ⇔  (I − G Rᵦ)d = G g: no inverse of G needed.
        let deltas = blocks
            .iter()
            .map(|b| {
                solve(
                    &(&identity - gain * &b.info),
                    &(gain * (&b.r - &b.info * theta_hat)),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let (spread, count) = centred_spread(p, &deltas);
        Confidence::student(
            theta_hat.clone(),
            spread * ((count - 1.0) / count),
            level,
            count - 1.0,
        )
    }
}

/// Solves m·d = v (a dynamic LU: nalgebra's static one needs typenum bounds on P).
fn solve<P: Dim>(m: &OMatrix<f64, P, P>, v: &OVector<f64, P>) -> Result<OVector<f64, P>, Error>
where
    DefaultAllocator: Square<P>,
{
    let (p, _) = v.shape_generic();
    let n = p.value();
    DMatrix::from_column_slice(n, n, m.as_slice())
        .lu()
        .solve(&DVector::from_column_slice(v.as_slice()))
        .filter(|d| d.iter().all(|x| x.is_finite()))
        .map(|d| OVector::<f64, P>::from_column_slice_generic(p, U1, d.as_slice()))
        .ok_or(Error::NotPositiveDefinite {
            name: "I less one block's share of the gain times information",
            min_eigenvalue: 0.0,
        })
}

/// Σᵦ(dᵦ − d̄)(dᵦ − d̄)ᵀ and B.
fn centred_spread<P: Dim>(p: P, deltas: &[OVector<f64, P>]) -> (OMatrix<f64, P, P>, f64)
where
    DefaultAllocator: Square<P>,
{
    let count = deltas.len() as f64;
    let mean = deltas
        .iter()
        .fold(OVector::<f64, P>::zeros_generic(p, U1), |acc, d| acc + d)
        / count;
    let spread = deltas
        .iter()
        .fold(OMatrix::<f64, P, P>::zeros_generic(p, p), |mut acc, d| {
            let c = d - &mean;
            // acc + c·cᵀ, entry by entry the same products
            acc.ger(1.0, &c, &c, 1.0);
            acc
        });
    (spread, count)
}

/// As the observer of a [`Simulation`](crate::Simulation) it takes the state of
/// every step ([`Event::Step`]); records alone are ignored, so that no
/// sample is taken twice. An error is kept in [`fault`](BlockConfidence::fault).
impl<Par, N: Dim, M: Dim, P: Dim> Observer<f64, N, M, P> for BlockConfidence<Par, N, M, P>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, _record: &Record<f64, N, M, P>) {}

    fn notify(&mut self, event: Event, record: &mut LazyRecord<'_, f64, N, M, P>) {
        if matches!(event, Event::Step { .. }) && self.fault.is_none() {
            let r = record.get();
            if let Err(e) = self.push(r.t, &r.x, &r.u) {
                self.fault = Some(e);
            }
        }
    }
}

/// The confidence gate inside a [`Simulation`](crate::Simulation) (theory
/// §8.4): an [`Observer`] that feeds every step to a [`BlockConfidence`] and,
/// at every record, pushes the interval of cᵀθ̂ from
/// [`regression`](BlockConfidence::regression) into a [`ConfidenceGate`]
/// (the prior is held while there are too few blocks for an interval).
/// [`series`](Self::series) is the reported value at each record.
///
/// ```
/// use adaptid_core::confidence::{Band, BlockConfidence, ConfidenceGate, GatedObserver};
/// use adaptid_core::*;
/// use nalgebra::{Matrix2, Matrix2x1, Matrix4, Vector4};
/// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// let par = FullMatrix::<f64, 2, 1, 4>::new(b)?;
/// let law = LeastSquares::new(1e4 * Matrix4::identity(), 2.0, 0.01)?;
/// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par.clone(), law).build()?;
/// let u = PerChannel([SumOfSinusoids([Sinusoid::new(2.0, 1.0), Sinusoid::new(2.0, 3.0)])]);
/// // Report Â[1][0] (c = e₂) once its 95 % interval is within ±1 %; hold −3 until then.
/// let mut gated = GatedObserver::new(
///     BlockConfidence::new(par, 2.0, 0.01, 5.0)?,
///     ConfidenceGate::new(-3.0, Band::Relative(0.01))?,
///     Vector4::new(0.0, 0.0, 1.0, 0.0),
///     0.95,
/// )?;
/// Simulation::new(LinearPlant::new(a, b)?, u, id)
///     .dt(1e-2)
///     .t_end(60.0)
///     .record_every(1.0)
///     .run_observed(&mut gated)?;
/// let series = gated.series();
/// assert_eq!(series[0].1, -3.0); // held
/// assert!(gated.gate().trusted() && (series.last().unwrap().1 + 4.0).abs() < 1e-3);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct GatedObserver<Par, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    blocks: BlockConfidence<Par, N, M, P>,
    gate: ConfidenceGate,
    combination: OVector<f64, P>,
    level: f64,
    series: Vec<(f64, f64)>,
}

impl<Par, N: Dim, M: Dim, P: Dim> GatedObserver<Par, N, M, P>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Gates cᵀθ̂ (`combination` = c; a unit vector for one parameter) at
    /// `level` through `gate`.
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, BlockConfidence, ConfidenceGate, GatedObserver};
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::Vector4;
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let gate = ConfidenceGate::new(0.0, Band::HalfWidth(0.1))?;
    /// let blocks = BlockConfidence::new(par, 2.0, 0.01, 5.0)?;
    /// assert!(GatedObserver::new(blocks, gate, Vector4::zeros(), 1.5).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite c; [`Error::OutOfRange`] for a
    /// level outside (0, [`MAX_LEVEL`](super::MAX_LEVEL)].
    pub fn new(
        blocks: BlockConfidence<Par, N, M, P>,
        gate: ConfidenceGate,
        combination: OVector<f64, P>,
        level: f64,
    ) -> Result<Self, Error> {
        ensure_finite("combination c", &combination)?;
        Confidence::<P>::upper_probability(level)?;
        Ok(Self {
            blocks,
            gate,
            combination,
            level,
            series: Vec::new(),
        })
    }

    /// (t, reported value) at every record. A full run: [`GatedObserver`].
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, BlockConfidence, ConfidenceGate, GatedObserver};
    /// use adaptid_core::{FullMatrix, Observer, Record};
    /// use nalgebra::{Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let gate = ConfidenceGate::new(-3.0, Band::HalfWidth(0.1))?;
    /// let mut g = GatedObserver::new(BlockConfidence::new(par, 2.0, 0.01, 5.0)?, gate, Vector4::z(), 0.95)?;
    /// let r = Record { t: 0.0, x: Vector2::zeros(), x_hat: Vector2::zeros(), u: Vector1::zeros(),
    ///                  theta_hat: Vector4::zeros(), lyapunov: None };
    /// g.observe(&r); // no blocks yet: the prior is held
    /// assert_eq!(g.series(), &[(0.0, -3.0)]);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn series(&self) -> &[(f64, f64)] {
        &self.series
    }

    /// The gate, with the time it opened. A full run: [`GatedObserver`].
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, BlockConfidence, ConfidenceGate, GatedObserver};
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::Vector4;
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let gate = ConfidenceGate::new(-3.0, Band::HalfWidth(0.1))?;
    /// let g = GatedObserver::new(BlockConfidence::new(par, 2.0, 0.01, 5.0)?, gate, Vector4::z(), 0.95)?;
    /// assert!(!g.gate().trusted() && g.gate().reported() == -3.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn gate(&self) -> &ConfidenceGate {
        &self.gate
    }

    /// The block accumulator (for the final [`Confidence`]).
    ///
    /// ```
    /// use adaptid_core::confidence::{Band, BlockConfidence, ConfidenceGate, GatedObserver};
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::Vector4;
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(nalgebra::Matrix2x1::new(0.0, 1.0))?;
    /// let gate = ConfidenceGate::new(0.0, Band::HalfWidth(0.1))?;
    /// let g = GatedObserver::new(BlockConfidence::new(par, 2.0, 0.01, 5.0)?, gate, Vector4::x(), 0.95)?;
    /// assert_eq!(g.blocks().block_count(), 0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn blocks(&self) -> &BlockConfidence<Par, N, M, P> {
        &self.blocks
    }
}

impl<Par, N: Dim, M: Dim, P: Dim> Observer<f64, N, M, P> for GatedObserver<Par, N, M, P>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, record: &Record<f64, N, M, P>) {
        let interval = self
            .blocks
            .regression(&record.theta_hat, self.level)
            .and_then(|c| c.combination(&self.combination));
        let reported = match interval {
            Ok(i) => self.gate.push(record.t, &i).unwrap_or(self.gate.reported()),
            Err(_) => self.gate.reported(),
        };
        self.series.push((record.t, reported));
    }

    fn notify(&mut self, event: Event, record: &mut LazyRecord<'_, f64, N, M, P>) {
        match event {
            Event::Step { .. } => self.blocks.notify(event, record),
            Event::Record => self.observe(record.get()),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FullMatrix;
    use nalgebra::{Matrix2x1, Vector1, Vector2};

    /// The running total (one add per sample) is the sum over the blocks the
    /// jackknife sees, in their order, to the bit, and the count theirs: at
    /// every sample, through full blocks, a trailing part shorter than half a
    /// block (merged into the last) and a longer one (a block of its own).
    #[test]
    fn the_running_total_is_the_sum_over_the_blocks_to_the_bit() {
        let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0)).unwrap();
        let mut b = BlockConfidence::new(par, 2.0, 0.01, 0.37).unwrap();
        for k in 0..2000 {
            let t = 0.01 * k as f64;
            let x = Vector2::new((1.3 * t).sin(), (0.7 * t).cos() + 0.1 * (17.0 * t).sin());
            b.push(t, &x, &Vector1::new((2.1 * t).sin())).unwrap();
            // The rule written out: the trailing part is merged into the last
            // full block when shorter than half a block, else a block of its own.
            let mut all = b.blocks.clone();
            let current = b.current.clone();
            if current.duration > 0.0 {
                match all.last_mut() {
                    Some(last) if current.duration < 0.5 * 0.37 => last.add(&current),
                    _ => all.push(current),
                }
            }
            let mut sum = Block::zero(nalgebra::Const::<4>);
            for block in &all {
                sum.add(block);
            }
            let total = b.total();
            let bits = |m: &[f64]| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(total.info.as_slice()),
                bits(sum.info.as_slice()),
                "t = {t}"
            );
            assert_eq!(bits(total.r.as_slice()), bits(sum.r.as_slice()), "t = {t}");
            assert_eq!(total.zz.to_bits(), sum.zz.to_bits(), "t = {t}");
            assert_eq!(total.duration.to_bits(), sum.duration.to_bits(), "t = {t}");
            assert_eq!(b.block_count(), all.len(), "t = {t}");
            let listed = b.all_blocks();
            assert_eq!(listed.len(), all.len(), "t = {t}");
            for (x, y) in listed.iter().zip(&all) {
                assert_eq!(bits(x.info.as_slice()), bits(y.info.as_slice()), "t = {t}");
            }
        }
        assert!(b.block_count() > 50);
    }
}
