//! Robust modifications that wrap any base law θ̂̇ = Γ·g (theory §4): fixed and
//! switching σ (leakage), e-modification, a continuous dead zone, and gradient
//! projection onto a box or a ball. A projection also clamps θ̂ back into its
//! set after every step, through the law's
//! [`after_step`](AdaptiveLaw::after_step) hook.
//!
//! A modification is a [`Modification`] combined with a base law by
//! [`Modified`]; the base law exposes its gain Γ and its error measure through
//! [`GradientForm`]. Modifications compose: `Modified<Modified<L, FixedSigma>,
//! BallProjection>` is leakage inside a ball.
//!
//! Leakage, e-modification and the dead zone guarantee bounded estimates under a
//! bounded disturbance, not V̇ ≤ 0; only the projections keep the base law's
//! certificate (as a bound, [`LyapunovCertificate::EXACT`] = false), and only
//! when the true θ is inside the set.

use nalgebra::{Const, DefaultAllocator, Dim, OMatrix, OVector, U1};

use crate::dims::{Shapes, Square};

use crate::check::{ensure_finite, ensure_positive};
use crate::filtered::{Filtered, LeastSquares, NormalisedGradient};
use crate::law::{CertificatePoint, Signals};
use crate::law::{Lyapunov, NormalisedLyapunov};
use crate::scalar::{constant, to_f64};
use crate::{AdaptiveLaw, Error, LyapunovCertificate, Parameterisation, Scalar, SeriesParallel};

/// A law of the form θ̂̇ = Γ·g: what a robust modification needs from its base.
///
/// ```
/// use adaptid_core::robust::GradientForm;
/// use adaptid_core::{state::NoState, AdaptationGain, Lyapunov};
/// use nalgebra::Vector2;
/// let law = Lyapunov::<f64, 2>::new(AdaptationGain::scalar(3.0)?);
/// let g = GradientForm::<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>::apply_gain(&law, &NoState::default(), &Vector2::new(1.0, 2.0));
/// assert_eq!(g, Vector2::new(3.0, 6.0));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub trait GradientForm<T: Scalar, N: Dim, M: Dim, P: Dim>: AdaptiveLaw<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Γ v with the law's current gain (for least squares, the covariance in `state`).
    ///
    /// ```
    /// use adaptid_core::robust::GradientForm;
    /// use adaptid_core::{AdaptiveLaw, LeastSquares};
    /// use nalgebra::{Matrix2, Vector2};
    /// let ls = LeastSquares::new(Matrix2::new(2.0, 0.0, 0.0, 3.0), 1.0, 0.1)?;
    /// let state = AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::initial_state(&ls, (nalgebra::Const, nalgebra::Const, nalgebra::Const));
    /// // For least squares the gain is the current covariance Γ.
    /// assert_eq!(GradientForm::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::apply_gain(&ls, &state, &Vector2::new(1.0, 1.0)), Vector2::new(2.0, 3.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn apply_gain(&self, state: &Self::State, v: &OVector<T, P>) -> OVector<T, P>;

    /// The scalar error e-modification and the dead zone act on: |ε| for the
    /// series-parallel laws, |e|/m for the laws on the filtered model.
    ///
    /// ```
    /// use adaptid_core::robust::GradientForm;
    /// use adaptid_core::{law::Signals, state::NoState, AdaptationGain, FullMatrix, Lyapunov};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?);
    /// let (x, u, eps, p, th) = (Vector2::zeros(), Vector1::zeros(), Vector2::new(3.0, 4.0), Matrix2::identity(), Vector4::zeros());
    /// let s = Signals { x: &x, u: &u, eps: &eps, p: &p, theta_hat: &th, parameterisation: &par };
    /// assert_eq!(law.error_measure(&s, &NoState::default()), 5.0); // |ε|
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn error_measure<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
    ) -> T;

    /// An upper bound on ‖Γ‖₂ for the current gain, which turns a
    /// modification's leakage into a rate for the step guards; zero by
    /// default (the leakage is then left out of the guard).
    ///
    /// ```
    /// use adaptid_core::robust::GradientForm;
    /// use adaptid_core::{AdaptationGain, AdaptiveLaw, LeastSquares, Lyapunov};
    /// use nalgebra::Matrix2;
    /// let law = Lyapunov::<f64, 4>::new(AdaptationGain::scalar(3.0)?);
    /// assert_eq!(GradientForm::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::gain_bound(&law, &Default::default()), 3.0);
    /// let ls = LeastSquares::new(Matrix2::new(2.0, 0.0, 0.0, 3.0), 1.0, 0.1)?;
    /// let state = AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::initial_state(&ls, (nalgebra::Const, nalgebra::Const, nalgebra::Const));
    /// assert_eq!(GradientForm::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::gain_bound(&ls, &state), 5.0); // tr Γ
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn gain_bound(&self, _state: &Self::State) -> T {
        T::zero()
    }
}

/// A discrete event applied to θ̂ and the law state between integration steps,
/// such as covariance resetting or clamping θ̂ back into a projection set.
///
/// Superseded by [`AdaptiveLaw::after_step`], which the online update and the
/// simulator now apply after every step themselves; every law implements this
/// trait through it.
///
/// ```
/// # #![allow(deprecated)]
/// use adaptid_core::LeastSquares;
/// use adaptid_core::robust::DiscreteCorrection;
/// use adaptid_core::AdaptiveLaw;
/// use nalgebra::{Matrix2, Vector2};
/// let ls = LeastSquares::new(Matrix2::identity(), 1.0, 1.0)?.with_resetting(0.5)?;
/// let mut state = AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::initial_state(&ls, (nalgebra::Const, nalgebra::Const, nalgebra::Const));
/// state.gamma = 0.1 * Matrix2::identity(); // λ_min(Γ) = 0.1 < ρ₀
/// assert!(DiscreteCorrection::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::correct(&ls, &mut Vector2::zeros(), &mut state));
/// assert_eq!(state.gamma, Matrix2::identity()); // Γ ← Γ₀
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[deprecated(
    since = "0.2.0",
    note = "the law's `AdaptiveLaw::after_step` hook, applied by `SeriesParallel::update` and `Simulation` after every step"
)]
pub trait DiscreteCorrection<T: Scalar, N: Dim, M: Dim, P: Dim>: AdaptiveLaw<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Applies the correction; returns whether anything changed (`false`,
    /// with nothing changed, where the hook reports an error).
    ///
    /// ```
    /// # #![allow(deprecated)]
    /// use adaptid_core::robust::{DiscreteCorrection, Modified};
    /// use adaptid_core::BoxProjection;
    /// use adaptid_core::{state::NoState, AdaptationGain, Lyapunov};
    /// use nalgebra::Vector2;
    /// let law = Modified::new(Lyapunov::new(AdaptationGain::scalar(1.0)?), BoxProjection::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 1.0))?);
    /// let mut theta = Vector2::new(1.2, 0.5); // drifted out of the box during a step
    /// assert!(DiscreteCorrection::<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>::correct(&law, &mut theta, &mut NoState::default()));
    /// assert_eq!(theta, Vector2::new(1.0, 0.5));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn correct(&self, theta_hat: &mut OVector<T, P>, state: &mut Self::State) -> bool;
}

#[allow(deprecated)]
impl<T, L, N: Dim, M: Dim, P: Dim> DiscreteCorrection<T, N, M, P> for L
where
    T: Scalar,
    L: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// [`AdaptiveLaw::after_step`].
    #[inline]
    fn correct(&self, theta_hat: &mut OVector<T, P>, state: &mut Self::State) -> bool {
        L::HAS_AFTER_STEP && self.after_step(theta_hat, state, 0.0).unwrap_or(false)
    }
}

/// Applies the law's [`after_step`](AdaptiveLaw::after_step) hook to an
/// identifier's state once more; returns whether anything changed.
/// [`SeriesParallel::update`] already applies it after every step, so an
/// online loop no longer needs this.
///
/// ```
/// # #![allow(deprecated)]
/// use adaptid_core::LeastSquares;
/// use adaptid_core::robust::correct_identifier;
/// use adaptid_core::{FullMatrix, Rk4, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1, Matrix4, Vector1, Vector2};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let ls = LeastSquares::new(Matrix4::identity(), 1.0, 1.0)?.with_resetting(0.5)?;
/// let mut id = SeriesParallel::builder(-Matrix2::identity(), par, ls).build()?;
/// id.update(&mut Rk4, &Vector2::new(1.0, -1.0), &Vector1::new(0.0), 1e-2)?;
/// let mut state = id.state().clone();
/// state.law.gamma = 0.1 * Matrix4::identity(); // λ_min(Γ) < ρ₀
/// id.set_state(state)?;
/// assert!(correct_identifier(&mut id)?);
/// assert_eq!(id.state().law.gamma, Matrix4::identity()); // reset to Γ₀
/// assert!(!correct_identifier(&mut id)?); // the update already did it
/// # Ok::<(), adaptid_core::Error>(())
/// ```
///
/// # Errors
/// What the hook reports ([`Error::LostDefiniteness`]), and
/// [`Error::NonFinite`] if the corrected state is not finite; the state is then
/// left as it was.
#[deprecated(
    since = "0.2.0",
    note = "`SeriesParallel::update` applies the law's `AdaptiveLaw::after_step` hook after every step"
)]
pub fn correct_identifier<T, Par, Law, const N: usize, const M: usize, const P: usize>(
    identifier: &mut SeriesParallel<T, Par, Law, N, M, P>,
) -> Result<bool, Error>
where
    T: Scalar,
    Par: Parameterisation<T, Const<N>, Const<M>, Const<P>>,
    Law: AdaptiveLaw<T, Const<N>, Const<M>, Const<P>>,
{
    if !Law::HAS_AFTER_STEP {
        return Ok(false);
    }
    let mut state = identifier.state().clone();
    let changed = identifier.law().after_step(
        &mut state.theta_hat,
        &mut state.law,
        crate::scalar::to_f64(identifier.time()),
    )?;
    if changed {
        identifier.set_state(state)?;
    }
    Ok(changed)
}

// ---------------------------------------------------------------------------
// The base laws in gradient form
// ---------------------------------------------------------------------------

impl<T: Scalar, N: Dim, M: Dim, P: Dim> GradientForm<T, N, M, P> for Lyapunov<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn apply_gain(&self, _state: &Self::State, v: &OVector<T, P>) -> OVector<T, P> {
        self.gain().apply(v)
    }
    #[inline]
    fn gain_bound(&self, _state: &Self::State) -> T {
        self.gain().bound()
    }
    #[inline]
    fn error_measure<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        _state: &Self::State,
    ) -> T {
        signals.eps.norm()
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> GradientForm<T, N, M, P> for NormalisedLyapunov<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn apply_gain(&self, _state: &Self::State, v: &OVector<T, P>) -> OVector<T, P> {
        self.gain().apply(v)
    }
    #[inline]
    fn gain_bound(&self, _state: &Self::State) -> T {
        self.gain().bound()
    }
    #[inline]
    fn error_measure<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        _state: &Self::State,
    ) -> T {
        signals.eps.norm()
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> GradientForm<T, N, M, P> for NormalisedGradient<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn apply_gain(&self, _state: &Self::State, v: &OVector<T, P>) -> OVector<T, P> {
        self.gain().apply(v)
    }
    #[inline]
    fn gain_bound(&self, _state: &Self::State) -> T {
        self.gain().bound()
    }
    fn error_measure<Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
    ) -> T {
        self.filtered(s.parameterisation, state, s.x, s.theta_hat)
            .normalised_error()
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> GradientForm<T, N, M, P> for LeastSquares<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn apply_gain(&self, state: &Self::State, v: &OVector<T, P>) -> OVector<T, P> {
        &state.gamma * v
    }
    #[inline]
    fn gain_bound(&self, state: &Self::State) -> T {
        state.gamma.trace().abs()
    }
    fn error_measure<Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
    ) -> T {
        Filtered::new(
            s.parameterisation,
            self.lambda(),
            self.alpha(),
            &state.filter,
            s.x,
            s.theta_hat,
        )
        .normalised_error()
    }
}

// ---------------------------------------------------------------------------
// Modifications
// ---------------------------------------------------------------------------

/// How a robust modification changes θ̂̇ = Γ·g of its base law.
///
/// ```
/// use adaptid_core::robust::{FixedSigma, Modification};
/// use nalgebra::Vector2;
/// let sigma = FixedSigma::new(0.5)?;
/// let rate = sigma.modify(Vector2::new(1.0, 0.0), &Vector2::new(2.0, 2.0), 0.0, |v: &Vector2<f64>| *v);
/// assert_eq!(rate, Vector2::new(0.0, -1.0)); // Γ(g − σθ̂) with Γ = I
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub trait Modification<T: Scalar, P: Dim>
where
    DefaultAllocator: Square<P>,
{
    /// Checks that the modification's own vectors (a projection's bounds or
    /// centre) have `p` entries; `Ok` by default and always at static sizes.
    ///
    /// ```
    /// use adaptid_core::robust::{BallProjection, Modification};
    /// use nalgebra::{DVector, Dyn};
    /// let ball = BallProjection::<f64, Dyn>::new(DVector::zeros(3), 1.0)?;
    /// assert!(ball.check_len(3).is_ok() && ball.check_len(2).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] naming the vector that does not fit.
    #[inline]
    fn check_len(&self, _p: usize) -> Result<(), Error> {
        Ok(())
    }

    /// Checks that θ̂(0) is inside the modification's set, if it has one.
    ///
    /// ```
    /// use adaptid_core::robust::Modification;
    /// use adaptid_core::BallProjection;
    /// use nalgebra::Vector2;
    /// let ball = BallProjection::new(Vector2::zeros(), 1.0)?;
    /// assert!(ball.check_start(&Vector2::new(0.6, 0.8)).is_ok());
    /// assert!(ball.check_start(&Vector2::new(3.0, 4.0)).is_err()); // 4 outside
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::OutsideSet`] for a θ̂(0) outside the set.
    #[inline]
    fn check_start(&self, _theta_hat: &OVector<T, P>) -> Result<(), Error> {
        Ok(())
    }

    /// The modified θ̂̇ from the base rate Γg, θ̂, the base law's error measure
    /// and v ↦ Γv.
    ///
    /// ```
    /// use adaptid_core::robust::{EModification, Modification};
    /// use nalgebra::Vector2;
    /// let e = EModification::new(0.5)?;
    /// // Γ(g − ν|e|θ̂) with Γ = I, |e| = 2
    /// let rate = e.modify(Vector2::new(1.0, 1.0), &Vector2::new(1.0, 0.0), 2.0, |v: &Vector2<f64>| *v);
    /// assert_eq!(rate, Vector2::new(0.0, 1.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn modify<G: Fn(&OVector<T, P>) -> OVector<T, P>>(
        &self,
        rate: OVector<T, P>,
        theta_hat: &OVector<T, P>,
        error: T,
        gain: G,
    ) -> OVector<T, P>;

    /// Whether [`clamp`](Self::clamp) may move θ̂: a [`Modified`] law calls it
    /// after every step only if so. `true` by default (a modification that
    /// overrides `clamp` is then clamped without saying so); the modifications
    /// without a set state `false`.
    const CLAMPS: bool = true;

    /// Moves θ̂ back into the modification's set, if it has one (a discrete
    /// correction of the integrator's drift, applied by [`Modified`]'s
    /// [`after_step`](AdaptiveLaw::after_step)); returns whether θ̂ changed.
    ///
    /// ```
    /// use adaptid_core::robust::{FixedSigma, Modification};
    /// use adaptid_core::BallProjection;
    /// use nalgebra::Vector2;
    /// let ball = BallProjection::new(Vector2::zeros(), 1.0)?;
    /// let mut theta = Vector2::new(2.0, 0.0);
    /// assert!(ball.clamp(&mut theta) && (theta - Vector2::new(1.0, 0.0)).norm() < 1e-15);
    /// // σ-modification has no set to clamp to.
    /// assert!(!Modification::<f64, nalgebra::Const<2>>::clamp(&FixedSigma::new(0.1)?, &mut theta));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn clamp(&self, _theta_hat: &mut OVector<T, P>) -> bool {
        false
    }

    /// A bound on the rate ℓ of the leakage the modification adds, as in
    /// θ̂̇ = Γ(g − ℓθ̂), for the step guards (theory §7); zero for a
    /// modification without leakage.
    ///
    /// ```
    /// use adaptid_core::robust::{DeadZone, EModification, Modification};
    /// use nalgebra::Vector2;
    /// let theta = Vector2::new(1.0, 0.0);
    /// assert_eq!(Modification::<f64, nalgebra::Const<2>>::leakage(&EModification::new(0.5)?, &theta, 4.0), 2.0); // ν|e|
    /// assert_eq!(Modification::<f64, nalgebra::Const<2>>::leakage(&DeadZone::new(0.1)?, &theta, 4.0), 0.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn leakage(&self, _theta_hat: &OVector<T, P>, _error: T) -> T {
        T::zero()
    }
}

/// Fixed σ (leakage): θ̂̇ = Γ(g − σθ̂) (theory §4).
///
/// ```
/// use adaptid_core::robust::FixedSigma;
/// assert_eq!(FixedSigma::new(0.1)?.sigma(), 0.1);
/// assert!(FixedSigma::new(0.0).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedSigma<T> {
    sigma: T,
}

impl<T: Scalar> FixedSigma<T> {
    /// Leakage σ > 0.
    ///
    /// ```
    /// use adaptid_core::robust::{FixedSigma, Modified};
    /// use adaptid_core::{AdaptationGain, Lyapunov};
    /// let law = Modified::new(Lyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?), FixedSigma::new(1e-3)?);
    /// assert_eq!(law.modification().sigma(), 1e-3);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] if σ is not finite and positive.
    pub fn new(sigma: T) -> Result<Self, Error> {
        ensure_positive("σ", sigma)?;
        Ok(Self { sigma })
    }

    /// σ.
    ///
    /// ```
    /// use adaptid_core::FixedSigma;
    /// assert_eq!(FixedSigma::new(0.05)?.sigma(), 0.05);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn sigma(&self) -> T {
        self.sigma
    }
}

impl<T: Scalar, P: Dim> Modification<T, P> for FixedSigma<T>
where
    DefaultAllocator: Square<P>,
{
    /// No set to clamp into.
    const CLAMPS: bool = false;

    #[inline]
    fn modify<G: Fn(&OVector<T, P>) -> OVector<T, P>>(
        &self,
        rate: OVector<T, P>,
        theta_hat: &OVector<T, P>,
        _error: T,
        gain: G,
    ) -> OVector<T, P> {
        rate - gain(&(theta_hat * self.sigma))
    }
    #[inline]
    fn leakage(&self, _theta_hat: &OVector<T, P>, _error: T) -> T {
        self.sigma
    }
}

/// Switching σ: θ̂̇ = Γ(g − σ_s θ̂) with σ_s = 0 for |θ̂| ≤ M₀,
/// σ₀(|θ̂|/M₀ − 1)^q₀ for M₀ < |θ̂| ≤ 2M₀ and σ₀ beyond (theory §4). It needs
/// M₀ > |θ| and leaves the ideal law untouched inside the ball |θ̂| ≤ M₀.
///
/// ```
/// use adaptid_core::robust::SwitchingSigma;
/// let s = SwitchingSigma::new(1.0, 2.0, 1.0)?;
/// assert_eq!(s.sigma_at(1.0), 0.0);
/// assert_eq!(s.sigma_at(3.0), 0.5);
/// assert_eq!(s.sigma_at(10.0), 1.0);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwitchingSigma<T> {
    sigma0: T,
    m0: T,
    q0: T,
}

impl<T: Scalar> SwitchingSigma<T> {
    /// σ₀ > 0, M₀ > 0, q₀ ≥ 1 (q₀ ≥ 1 makes σ_s continuously differentiable at
    /// M₀ when q₀ > 1, continuous for q₀ = 1).
    ///
    /// ```
    /// use adaptid_core::robust::SwitchingSigma;
    /// assert!(SwitchingSigma::new(0.1, 5.0, 1.0).is_ok());
    /// assert!(SwitchingSigma::new(0.1, 5.0, 0.5).is_err()); // q₀ < 1
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a σ₀ or M₀ that is not finite and
    /// positive, [`Error::BelowMinimum`] for a q₀ that is not finite and at
    /// least 1.
    pub fn new(sigma0: T, m0: T, q0: T) -> Result<Self, Error> {
        ensure_positive("σ₀", sigma0)?;
        ensure_positive("M₀", m0)?;
        if !(q0.is_finite() && q0 >= T::one()) {
            return Err(Error::BelowMinimum {
                name: "q₀",
                value: crate::scalar::to_f64(q0),
                minimum: 1.0,
            });
        }
        Ok(Self { sigma0, m0, q0 })
    }

    /// σ_s at |θ̂| = `norm`.
    ///
    /// ```
    /// use adaptid_core::robust::SwitchingSigma;
    /// let s = SwitchingSigma::new(0.1_f64, 5.0, 1.0)?;
    /// assert_eq!(s.sigma_at(4.0), 0.0);              // |θ̂| ≤ M₀: no leakage
    /// assert!((s.sigma_at(7.5) - 0.05).abs() < 1e-15); // σ₀(|θ̂|/M₀ − 1)
    /// assert_eq!(s.sigma_at(20.0), 0.1);             // beyond 2M₀: σ₀
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn sigma_at(&self, norm: T) -> T {
        if norm <= self.m0 {
            T::zero()
        } else if norm <= self.m0 + self.m0 {
            self.sigma0 * (norm / self.m0 - T::one()).powf(self.q0)
        } else {
            self.sigma0
        }
    }
}

impl<T: Scalar, P: Dim> Modification<T, P> for SwitchingSigma<T>
where
    DefaultAllocator: Square<P>,
{
    /// No set to clamp into.
    const CLAMPS: bool = false;

    #[inline]
    fn modify<G: Fn(&OVector<T, P>) -> OVector<T, P>>(
        &self,
        rate: OVector<T, P>,
        theta_hat: &OVector<T, P>,
        _error: T,
        gain: G,
    ) -> OVector<T, P> {
        let sigma = self.sigma_at(theta_hat.norm());
        if sigma == T::zero() {
            rate
        } else {
            rate - gain(&(theta_hat * sigma))
        }
    }
    /// The Jacobian of σ_s(|θ̂|)θ̂ is at most σ₀(1 + 2q₀) in norm (σ_s ≤ σ₀,
    /// and |θ̂|·dσ_s/d|θ̂| ≤ 2q₀σ₀ on M₀ < |θ̂| ≤ 2M₀).
    #[inline]
    fn leakage(&self, _theta_hat: &OVector<T, P>, _error: T) -> T {
        let two = T::one() + T::one();
        self.sigma0 * (T::one() + two * self.q0)
    }
}

/// e-modification: θ̂̇ = Γ(g − ν|e|θ̂), with |e| the base law's error measure
/// (theory §4): leakage that fades as the error does.
///
/// ```
/// use adaptid_core::robust::{EModification, Modification};
/// use nalgebra::Vector1;
/// let e = EModification::new(2.0)?;
/// let r = e.modify(Vector1::new(0.0), &Vector1::new(1.0), 0.5, |v: &Vector1<f64>| *v);
/// assert_eq!(r, Vector1::new(-1.0)); // −ν|e|θ̂
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EModification<T> {
    nu: T,
}

impl<T: Scalar> EModification<T> {
    /// ν > 0.
    ///
    /// ```
    /// use adaptid_core::robust::EModification;
    /// assert_eq!(EModification::new(0.2)?.nu(), 0.2);
    /// assert!(EModification::new(f64::NAN).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] if ν is not finite and positive.
    pub fn new(nu: T) -> Result<Self, Error> {
        ensure_positive("ν", nu)?;
        Ok(Self { nu })
    }

    /// ν.
    ///
    /// ```
    /// use adaptid_core::EModification;
    /// assert_eq!(EModification::new(0.3)?.nu(), 0.3);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn nu(&self) -> T {
        self.nu
    }
}

impl<T: Scalar, P: Dim> Modification<T, P> for EModification<T>
where
    DefaultAllocator: Square<P>,
{
    /// No set to clamp into.
    const CLAMPS: bool = false;

    #[inline]
    fn modify<G: Fn(&OVector<T, P>) -> OVector<T, P>>(
        &self,
        rate: OVector<T, P>,
        theta_hat: &OVector<T, P>,
        error: T,
        gain: G,
    ) -> OVector<T, P> {
        rate - gain(&(theta_hat * (self.nu * error)))
    }
    #[inline]
    fn leakage(&self, _theta_hat: &OVector<T, P>, error: T) -> T {
        self.nu * error
    }
}

/// The continuous dead zone: θ̂̇ = k·Γg with k = max(0, 1 − g₀/|e|), |e| the base
/// law's error measure (theory §4). No adaptation while |e| ≤ g₀, and k rises
/// continuously from 0 beyond it, so there is no chattering at the edge.
///
/// ```
/// use adaptid_core::robust::{DeadZone, Modification};
/// use nalgebra::Vector1;
/// let dz = DeadZone::new(0.5)?;
/// let id = |v: &Vector1<f64>| *v;
/// assert_eq!(dz.modify(Vector1::new(2.0), &Vector1::zeros(), 0.4, id), Vector1::new(0.0));
/// assert_eq!(dz.modify(Vector1::new(2.0), &Vector1::zeros(), 1.0, id), Vector1::new(1.0));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone<T> {
    g0: T,
}

impl<T: Scalar> DeadZone<T> {
    /// Width g₀ > 0.
    ///
    /// ```
    /// use adaptid_core::robust::DeadZone;
    /// assert_eq!(DeadZone::new(1e-3)?.width(), 1e-3);
    /// assert!(DeadZone::new(0.0).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] if g₀ is not finite and positive.
    pub fn new(g0: T) -> Result<Self, Error> {
        ensure_positive("g₀", g0)?;
        Ok(Self { g0 })
    }

    /// g₀.
    ///
    /// ```
    /// use adaptid_core::DeadZone;
    /// assert_eq!(DeadZone::new(0.01)?.width(), 0.01);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn width(&self) -> T {
        self.g0
    }

    /// k(|e|) = max(0, 1 − g₀/|e|).
    ///
    /// ```
    /// use adaptid_core::robust::DeadZone;
    /// let dz = DeadZone::new(1.0)?;
    /// assert_eq!((dz.factor(0.5), dz.factor(2.0), dz.factor(4.0)), (0.0, 0.5, 0.75));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn factor(&self, error: T) -> T {
        if error <= self.g0 {
            T::zero()
        } else {
            T::one() - self.g0 / error
        }
    }
}

impl<T: Scalar, P: Dim> Modification<T, P> for DeadZone<T>
where
    DefaultAllocator: Square<P>,
{
    /// No set to clamp into.
    const CLAMPS: bool = false;

    #[inline]
    fn modify<G: Fn(&OVector<T, P>) -> OVector<T, P>>(
        &self,
        rate: OVector<T, P>,
        _theta_hat: &OVector<T, P>,
        error: T,
        _gain: G,
    ) -> OVector<T, P> {
        rate * self.factor(error)
    }
}

/// Gradient projection onto the ball |θ̂ − c| ≤ r (theory §4): on the
/// boundary, moving outward, the Γ-weighted normal component is removed,
/// θ̂̇ = Γg − Γw wᵀΓg / (wᵀΓw), w = θ̂ − c. With θ inside the ball this keeps
/// V̇ at most the base law's V̇, for V = θ̃ᵀΓ⁻¹θ̃ (θ̃ᵀw ≥ 0 on the boundary).
///
/// ```
/// use adaptid_core::robust::Modification;
/// use adaptid_core::BallProjection;
/// use nalgebra::Vector2;
/// let ball = BallProjection::new(Vector2::zeros(), 1.0)?;
/// let id = |v: &Vector2<f64>| *v;
/// // on the boundary at (1, 0), moving out along (1, 1): only the tangent part stays
/// assert_eq!(ball.modify(Vector2::new(1.0, 1.0), &Vector2::new(1.0, 0.0), 0.0, id), Vector2::new(0.0, 1.0));
/// let mut outside = Vector2::new(2.0, 0.0);
/// assert!(Modification::<f64, nalgebra::Const<2>>::clamp(&ball, &mut outside));
/// assert_eq!(outside, Vector2::new(1.0, 0.0));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct BallProjection<T: Scalar, P: Dim>
where
    DefaultAllocator: Square<P>,
{
    centre: OVector<T, P>,
    radius: T,
}

/// A static-size ball is a plain value.
impl<T: Scalar, const P: usize> Copy for BallProjection<T, Const<P>> {}

impl<T: Scalar, P: Dim> BallProjection<T, P>
where
    DefaultAllocator: Square<P>,
{
    /// The ball with centre c and radius r > 0.
    ///
    /// ```
    /// use adaptid_core::BallProjection;
    /// use nalgebra::Vector2;
    /// let ball = BallProjection::new(Vector2::new(1.0, 0.0), 2.0)?;
    /// assert!(ball.contains(&Vector2::new(2.0, 1.0)) && !ball.contains(&Vector2::new(3.0, 1.0)));
    /// assert!(BallProjection::new(Vector2::zeros(), -1.0).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for c, [`Error::NotPositive`] for r.
    pub fn new(centre: OVector<T, P>, radius: T) -> Result<Self, Error> {
        ensure_finite("ball centre", &centre)?;
        ensure_positive("ball radius", radius)?;
        Ok(Self { centre, radius })
    }

    /// Whether θ lies in the ball.
    ///
    /// ```
    /// use adaptid_core::BallProjection;
    /// use nalgebra::Vector2;
    /// let ball = BallProjection::new(Vector2::zeros(), 1.0)?;
    /// assert!(ball.contains(&Vector2::new(0.6, 0.8))); // on the boundary
    /// assert!(!ball.contains(&Vector2::new(0.8, 0.8)));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn contains(&self, theta: &OVector<T, P>) -> bool {
        (theta - &self.centre).norm() <= self.radius
    }

    /// The centre c.
    ///
    /// ```
    /// use adaptid_core::BallProjection;
    /// use nalgebra::Vector2;
    /// assert_eq!(BallProjection::new(Vector2::new(1.0, 2.0), 0.5)?.centre(), &Vector2::new(1.0, 2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn centre(&self) -> &OVector<T, P> {
        &self.centre
    }

    /// The radius r.
    ///
    /// ```
    /// use adaptid_core::BallProjection;
    /// use nalgebra::Vector2;
    /// assert_eq!(BallProjection::new(Vector2::new(1.0, 2.0), 0.5)?.radius(), 0.5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn radius(&self) -> T {
        self.radius
    }
}

impl<T: Scalar, P: Dim> Modification<T, P> for BallProjection<T, P>
where
    DefaultAllocator: Square<P>,
{
    fn check_len(&self, p: usize) -> Result<(), Error> {
        crate::check::ensure_len("ball centre", &self.centre, p)
    }

    fn check_start(&self, theta_hat: &OVector<T, P>) -> Result<(), Error> {
        let distance = to_f64((theta_hat - &self.centre).norm() - self.radius);
        // A start on the boundary up to rounding is in ([`clamp`] pulls it
        // in); θ̂(0) is finite here (the builder checked it first).
        if distance <= START_SLACK * to_f64(self.radius) {
            return Ok(());
        }
        Err(Error::OutsideSet {
            name: "θ̂(0)",
            set: "ball of the projection",
            index: None,
            distance,
        })
    }

    fn modify<G: Fn(&OVector<T, P>) -> OVector<T, P>>(
        &self,
        rate: OVector<T, P>,
        theta_hat: &OVector<T, P>,
        _error: T,
        gain: G,
    ) -> OVector<T, P> {
        let w = theta_hat - &self.centre;
        let outward = w.dot(&rate);
        if w.norm() < self.radius || outward <= T::zero() {
            return rate;
        }
        let gw = gain(&w);
        let scale = outward / w.dot(&gw);
        rate - gw * scale
    }

    fn clamp(&self, theta_hat: &mut OVector<T, P>) -> bool {
        let w = &*theta_hat - &self.centre;
        let norm = w.norm();
        if norm > self.radius {
            // c + w·(r/|w|) can land a few ulps outside (the rounding of c
            // itself when |c| ≫ r): pull it in by a doubling fraction of r
            // until it is inside by the same test as `contains`.
            let factor = self.radius / norm;
            let mut pull = constant::<T>(f64::EPSILON);
            let mut clamped = &self.centre + &w * factor;
            while (&clamped - &self.centre).norm() > self.radius {
                if pull >= T::one() {
                    clamped = self.centre.clone();
                    break;
                }
                clamped = &self.centre + &w * (factor * (T::one() - pull));
                pull += pull;
            }
            *theta_hat = clamped;
            true
        } else {
            false
        }
    }
}

/// How far outside a projection's set, relative to its size, θ̂(0) may be
/// and still count as on its boundary: √ε, far above the rounding of a
/// start computed onto the boundary, far below a start that is really out.
const START_SLACK: f64 = 1.5e-8;

/// Gradient projection onto the box lo ≤ θ̂ ≤ hi (theory §4): at active bounds
/// with the rate pointing outward the outward components are removed, in the
/// Γ⁻¹-metric (for a diagonal Γ this clamps exactly those components; for a
/// full Γ, such as a least-squares covariance, the other components are
/// corrected through Γ so the certificate survives). With θ in the box, V̇ is at
/// most the base law's V̇.
///
/// The projected rate d solves min (d − Γg)ᵀΓ⁻¹(d − Γg) subject to dᵢ ≤ 0 at
/// upper and dᵢ ≥ 0 at lower active bounds, by an active-set iteration (at most
/// 4P passes; if that were exhausted, the outward components of the last
/// iterate are zeroed so θ̂ still cannot leave the box).
///
/// ```
/// use adaptid_core::robust::Modification;
/// use adaptid_core::BoxProjection;
/// use nalgebra::Vector2;
/// let bx = BoxProjection::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 1.0))?;
/// let id = |v: &Vector2<f64>| *v;
/// // at the upper bound of θ₀, pushing out: that component is removed
/// assert_eq!(bx.modify(Vector2::new(1.0, 1.0), &Vector2::new(1.0, 0.5), 0.0, id), Vector2::new(0.0, 1.0));
/// assert!(BoxProjection::new(Vector2::new(0.0, 2.0), Vector2::new(1.0, 1.0)).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct BoxProjection<T: Scalar, P: Dim>
where
    DefaultAllocator: Square<P>,
{
    lo: OVector<T, P>,
    hi: OVector<T, P>,
}

/// A static-size box is a plain value.
impl<T: Scalar, const P: usize> Copy for BoxProjection<T, Const<P>> {}

impl<T: Scalar, P: Dim> BoxProjection<T, P>
where
    DefaultAllocator: Square<P>,
{
    /// The box lo ≤ θ ≤ hi, loᵢ < hiᵢ.
    ///
    /// ```
    /// use adaptid_core::{robust::BoxProjection, Error};
    /// use nalgebra::Vector2;
    /// // Physical bounds: a stiffness within ±20 % of 100, a damping in [0, 1].
    /// let bounds = BoxProjection::new(Vector2::new(80.0, 0.0), Vector2::new(120.0, 1.0))?;
    /// assert!(bounds.contains(&Vector2::new(100.0, 0.5)) && !bounds.contains(&Vector2::new(100.0, -0.1)));
    /// let empty = BoxProjection::new(Vector2::new(0.0, 2.0), Vector2::new(1.0, 1.0));
    /// assert!(matches!(empty, Err(Error::InvalidBound { index: 1, .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite bound; [`Error::InvalidBound`]
    /// naming the first component with loᵢ ≥ hiᵢ; [`Error::DimensionMismatch`]
    /// for bounds of different lengths (possible only at run-time sizes).
    pub fn new(lo: OVector<T, P>, hi: OVector<T, P>) -> Result<Self, Error> {
        ensure_finite("box lower bound", &lo)?;
        ensure_finite("box upper bound", &hi)?;
        if hi.len() != lo.len() {
            return Err(Error::DimensionMismatch {
                name: "box upper bound",
                expected: lo.len(),
                found: hi.len(),
            });
        }
        if let Some(index) = (0..lo.len()).find(|&i| lo[i] >= hi[i]) {
            return Err(Error::InvalidBound {
                index,
                lower: crate::scalar::to_f64(lo[index]),
                upper: crate::scalar::to_f64(hi[index]),
            });
        }
        Ok(Self { lo, hi })
    }

    /// Whether θ lies in the box.
    ///
    /// ```
    /// use adaptid_core::BoxProjection;
    /// use nalgebra::Vector2;
    /// let b = BoxProjection::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 2.0))?;
    /// assert!(b.contains(&Vector2::new(1.0, 2.0)) && !b.contains(&Vector2::new(1.0, 2.1)));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn contains(&self, theta: &OVector<T, P>) -> bool {
        (0..self.lo.len()).all(|i| self.lo[i] <= theta[i] && theta[i] <= self.hi[i])
    }

    /// The lower bounds.
    ///
    /// ```
    /// use adaptid_core::BoxProjection;
    /// use nalgebra::Vector2;
    /// let b = BoxProjection::new(Vector2::new(-1.0, 0.0), Vector2::new(1.0, 2.0))?;
    /// assert_eq!(b.lower(), &Vector2::new(-1.0, 0.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn lower(&self) -> &OVector<T, P> {
        &self.lo
    }

    /// The upper bounds.
    ///
    /// ```
    /// use adaptid_core::BoxProjection;
    /// use nalgebra::Vector2;
    /// let b = BoxProjection::new(Vector2::new(-1.0, 0.0), Vector2::new(1.0, 2.0))?;
    /// assert_eq!(b.upper(), &Vector2::new(1.0, 2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn upper(&self) -> &OVector<T, P> {
        &self.hi
    }

    /// +1 at an upper, −1 at a lower active bound, 0 inside.
    fn side(&self, theta: &OVector<T, P>, i: usize) -> i8 {
        if theta[i] >= self.hi[i] {
            1
        } else if theta[i] <= self.lo[i] {
            -1
        } else {
            0
        }
    }
}

impl<T: Scalar, P: Dim> Modification<T, P> for BoxProjection<T, P>
where
    DefaultAllocator: Square<P>,
{
    fn check_len(&self, p: usize) -> Result<(), Error> {
        crate::check::ensure_len("box bounds", &self.lo, p)
    }

    fn check_start(&self, theta_hat: &OVector<T, P>) -> Result<(), Error> {
        // The worst bound violated, relative to the box's width there: a
        // start on a bound up to rounding is in ([`clamp`] pulls it in).
        let (mut distance, mut relative, mut index) = (0.0, 0.0, 0);
        for i in 0..self.lo.len() {
            let d = to_f64((self.lo[i] - theta_hat[i]).max(theta_hat[i] - self.hi[i]));
            let r = d / to_f64(self.hi[i] - self.lo[i]);
            if r > relative || (r.is_nan() && !relative.is_nan()) {
                (distance, relative, index) = (d, r, i);
            }
        }
        if relative <= START_SLACK {
            return Ok(());
        }
        Err(Error::OutsideSet {
            name: "θ̂(0)",
            set: "box of the projection",
            index: Some(index),
            distance,
        })
    }

    fn modify<G: Fn(&OVector<T, P>) -> OVector<T, P>>(
        &self,
        rate: OVector<T, P>,
        theta_hat: &OVector<T, P>,
        _error: T,
        gain: G,
    ) -> OVector<T, P> {
        let (p, _) = rate.shape_generic();
        let size = p.value();
        let sides = OVector::<i8, P>::from_fn_generic(p, U1, |i, _| self.side(theta_hat, i));
        let signed = |i: usize, v: T| if sides[i] > 0 { v } else { -v };
        // The active set S as a mask: of θ's size, so no allocation at a
        // static size (and no_std).
        let mut active = OVector::<bool, P>::from_fn_generic(p, U1, |i, _| {
            sides[i] != 0 && signed(i, rate[i]) > T::zero()
        });
        if !active.iter().any(|&a| a) {
            return rate;
        }
        // Columns of Γ, only when a bound is active.
        let mut gamma = OMatrix::<T, P, P>::zeros_generic(p, p);
        let mut e = OVector::<T, P>::zeros_generic(p, U1);
        for c in 0..size {
            e.fill(T::zero());
            e[c] = T::one();
            gamma.set_column(c, &gain(&e));
        }
        let mut d = rate.clone();
        for _ in 0..4 * size {
            // d = v − Γ_{:,S} Γ_SS⁻¹ v_S sets d_S = 0 with the least Γ⁻¹-change.
            // Γ_SS is solved inside a P × P matrix whose rows and columns outside S
            // are those of the identity, with a zero right-hand side there: the
            // system decouples, so μ is Γ_SS⁻¹v_S on S and 0 elsewhere, and the
            // Cholesky factor exists exactly when Γ_SS's does.
            let sub = OMatrix::<T, P, P>::from_fn_generic(p, p, |r, c| {
                if active[r] && active[c] {
                    gamma[(r, c)]
                } else if r == c {
                    T::one()
                } else {
                    T::zero()
                }
            });
            let rhs = OVector::<T, P>::from_fn_generic(p, U1, |r, _| {
                if active[r] {
                    rate[r]
                } else {
                    T::zero()
                }
            });
            let Some(mu) = sub.cholesky().map(|ch| ch.solve(&rhs)) else {
                break;
            };
            d.copy_from(&rate);
            for i in (0..size).filter(|&i| active[i]) {
                d -= gamma.column(i) * mu[i];
            }
            // KKT: multipliers of the outward sign, and no other active bound violated.
            let wrong = (0..size)
                .filter(|&i| active[i] && signed(i, mu[i]) < T::zero())
                .min_by(|&a, &b| {
                    signed(a, mu[a])
                        .partial_cmp(&signed(b, mu[b]))
                        .unwrap_or(core::cmp::Ordering::Equal)
                });
            if let Some(i) = wrong {
                active[i] = false;
                if !active.iter().any(|&a| a) {
                    return rate;
                }
                continue;
            }
            let violated = (0..size)
                .filter(|&i| sides[i] != 0 && !active[i] && signed(i, d[i]) > T::zero())
                .max_by(|&a, &b| {
                    signed(a, d[a])
                        .partial_cmp(&signed(b, d[b]))
                        .unwrap_or(core::cmp::Ordering::Equal)
                });
            match violated {
                Some(i) => active[i] = true,
                None => return d,
            }
        }
        // Not reached for a well-posed Γ; keep θ̂ from leaving the box regardless.
        for i in 0..size {
            if sides[i] != 0 && signed(i, d[i]) > T::zero() {
                d[i] = T::zero();
            }
        }
        d
    }

    fn clamp(&self, theta_hat: &mut OVector<T, P>) -> bool {
        let clamped = theta_hat.zip_zip_map(&self.lo, &self.hi, |v, lo, hi| v.max(lo).min(hi));
        let changed = clamped != *theta_hat;
        *theta_hat = clamped;
        changed
    }
}

// ---------------------------------------------------------------------------
// The wrapper
// ---------------------------------------------------------------------------

/// A base law with a robust modification: θ̂̇ = K(Γg), every other part of the
/// law (internal state, normalisation, V) from the base.
///
/// ```
/// use adaptid_core::robust::{FixedSigma, Modified};
/// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = Modified::new(Lyapunov::new(AdaptationGain::scalar(1.0)?), FixedSigma::new(0.5)?);
/// let mut id = SeriesParallel::builder(-Matrix2::identity(), par, law)
///     .initial_estimate(Vector4::new(1.0, 0.0, 0.0, 0.0))
///     .build()?;
/// // with ε = 0 and x = 0 only the leakage acts: θ̂ decays
/// let theta = id.update(&mut Rk4, &Vector2::zeros(), &Vector1::zeros(), 0.1)?;
/// assert!(theta[0] < 1.0 && theta[0] > 0.9);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Modified<L, K> {
    base: L,
    modification: K,
}

impl<L, K> Modified<L, K> {
    /// `base` with `modification`.
    ///
    /// ```
    /// use adaptid_core::robust::{FixedSigma, Modified};
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
    /// let law = Modified::new(Lyapunov::new(AdaptationGain::scalar(2.0)?), FixedSigma::new(0.5)?);
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let mut id = SeriesParallel::builder(-Matrix2::identity(), par, law)
    ///     .initial_estimate(Vector4::new(1.0, 0.0, 0.0, 0.0))
    ///     .build()?;
    /// // With x = u = 0 there is no error to learn from: σ-leakage alone,
    /// // θ̂̇ = −Γσθ̂, pulls θ̂ towards 0 at the rate γσ = 1.
    /// id.update(&mut Rk4, &Vector2::zeros(), &Vector1::zeros(), 0.1)?;
    /// assert!((id.estimate()[0] - (-0.1_f64).exp()).abs() < 1e-6);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn new(base: L, modification: K) -> Self {
        Self { base, modification }
    }

    /// The base law.
    ///
    /// ```
    /// use adaptid_core::robust::{DeadZone, Modified};
    /// use adaptid_core::{AdaptationGain, Lyapunov};
    /// let law = Modified::new(Lyapunov::<f64, 4>::new(AdaptationGain::scalar(2.0)?), DeadZone::new(1e-3)?);
    /// assert_eq!(law.base().gain(), &AdaptationGain::Scalar(2.0));
    /// assert_eq!(law.modification().width(), 1e-3);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn base(&self) -> &L {
        &self.base
    }

    /// The modification.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, EModification, Lyapunov, Modified};
    /// let law = Modified::new(Lyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?), EModification::new(0.1)?);
    /// assert_eq!(law.modification().nu(), 0.1);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn modification(&self) -> &K {
        &self.modification
    }
}

impl<T, L, K, N: Dim, M: Dim, P: Dim> AdaptiveLaw<T, N, M, P> for Modified<L, K>
where
    T: Scalar,
    L: GradientForm<T, N, M, P>,
    K: Modification<T, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    type State = L::State;

    fn initial_state(&self, shape: (N, M, P)) -> Self::State {
        self.base.initial_state(shape)
    }

    fn check_shape(&self, shape: (N, M, P)) -> Result<(), Error> {
        self.base.check_shape(shape)?;
        self.modification.check_len(shape.2.value())
    }

    fn check_start(&self, theta_hat: &OVector<T, P>) -> Result<(), Error> {
        self.base.check_start(theta_hat)?;
        self.modification.check_start(theta_hat)
    }

    #[inline]
    fn normalisation(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> T {
        self.base.normalisation(x, u)
    }

    #[inline]
    fn rates<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
    ) -> (OVector<T, P>, Self::State) {
        let (rate, state_dot) = self.base.rates(signals, state);
        let error = self.base.error_measure(signals, state);
        let rate = self
            .modification
            .modify(rate, signals.theta_hat, error, |v| {
                self.base.apply_gain(state, v)
            });
        (rate, state_dot)
    }

    /// The base law's `rates_into` (its state's rate in place), then the
    /// modification of θ̂̇: the sums of `rates`, with one copy of θ̂̇ where
    /// `rates` makes the base law's allocations too.
    #[inline]
    fn rates_into<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
        theta_dot: &mut OVector<T, P>,
        state_dot: &mut Self::State,
        scratch: &mut OVector<T, N>,
    ) {
        self.base
            .rates_into(signals, state, theta_dot, state_dot, scratch);
        let error = self.base.error_measure(signals, state);
        let rate = self
            .modification
            .modify(theta_dot.clone(), signals.theta_hat, error, |v| {
                self.base.apply_gain(state, v)
            });
        theta_dot.copy_from(&rate);
    }

    /// The base law's, plus ‖Γ‖ times the modification's leakage.
    #[inline]
    fn stiffness<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        p_norm: T,
        state: &Self::State,
    ) -> T {
        let base = self.base.stiffness(signals, p_norm, state);
        let error = self.base.error_measure(signals, state);
        let leakage = self.modification.leakage(signals.theta_hat, error);
        if leakage > T::zero() {
            let omega = base.sqrt() + self.base.gain_bound(state) * leakage;
            omega * omega
        } else {
            base
        }
    }

    /// The base law's hook, or the modification's clamp, or both.
    const HAS_AFTER_STEP: bool = L::HAS_AFTER_STEP || K::CLAMPS;

    /// The base law's hook (which may reset or check its state), then θ̂
    /// clamped back into the modification's set, if it has one.
    #[inline]
    fn after_step(
        &self,
        theta_hat: &mut OVector<T, P>,
        state: &mut Self::State,
        time: f64,
    ) -> Result<bool, Error> {
        let base = L::HAS_AFTER_STEP && self.base.after_step(theta_hat, state, time)?;
        let clamped = K::CLAMPS && self.modification.clamp(theta_hat);
        Ok(base || clamped)
    }

    fn lyapunov(
        &self,
        p: &OMatrix<T, N, N>,
        eps: &OVector<T, N>,
        theta_tilde: &OVector<T, P>,
        state: &Self::State,
    ) -> Option<T> {
        self.base.lyapunov(p, eps, theta_tilde, state)
    }
}

impl<T, L, K, N: Dim, M: Dim, P: Dim> GradientForm<T, N, M, P> for Modified<L, K>
where
    T: Scalar,
    L: GradientForm<T, N, M, P>,
    K: Modification<T, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn apply_gain(&self, state: &Self::State, v: &OVector<T, P>) -> OVector<T, P> {
        self.base.apply_gain(state, v)
    }
    #[inline]
    fn gain_bound(&self, state: &Self::State) -> T {
        self.base.gain_bound(state)
    }
    #[inline]
    fn error_measure<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
    ) -> T {
        self.base.error_measure(signals, state)
    }
}

/// Projection keeps the base certificate as a bound, when θ is in the set.
macro_rules! projection_certificate {
    ($set:ident) => {
        impl<T, L, N: Dim, M: Dim, P: Dim> LyapunovCertificate<T, N, M, P>
            for Modified<L, $set<T, P>>
        where
            T: Scalar,
            L: GradientForm<T, N, M, P> + LyapunovCertificate<T, N, M, P>,
            DefaultAllocator: Shapes<N, M, P>,
        {
            /// V̇ ≤ the base law's certified rate, only when θ is in the set.
            const EXACT: bool = false;

            fn lyapunov_rate<Par: Parameterisation<T, N, M, P>>(
                &self,
                at: &CertificatePoint<'_, T, N, M, P, Self::State, Par>,
                eps_dot: &OVector<T, N>,
                theta_hat_dot: &OVector<T, P>,
                state_dot: &Self::State,
            ) -> T {
                self.base
                    .lyapunov_rate(at, eps_dot, theta_hat_dot, state_dot)
            }

            fn certified_rate<Par: Parameterisation<T, N, M, P>>(
                &self,
                at: &CertificatePoint<'_, T, N, M, P, Self::State, Par>,
            ) -> T {
                self.base.certified_rate(at)
            }
        }
    };
}

projection_certificate!(BallProjection);
projection_certificate!(BoxProjection);
