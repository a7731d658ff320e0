//! Adaptive laws θ̂̇ = F(ε, Φ, P, Γ) and their Lyapunov certificates (theory §2).

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, Dim, OMatrix, OVector, SMatrix, U1};

use crate::dims::{Shapes, Square};

use crate::check::{ensure_finite, ensure_positive, ensure_symmetric_positive_definite};
use crate::state::NoState;
use crate::{Error, OdeState, Parameterisation, Scalar};

/// The measured and internal signals an adaptive law may use at one instant.
///
/// ```
/// use adaptid_core::{law::Signals, FullMatrix};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let (x, u, eps) = (Vector2::new(1.0, 0.0), Vector1::new(0.0), Vector2::new(0.1, 0.0));
/// let (p, theta_hat) = (Matrix2::identity(), Vector4::zeros());
/// let s = Signals { x: &x, u: &u, eps: &eps, p: &p, theta_hat: &theta_hat, parameterisation: &par };
/// assert_eq!(s.p_eps(), eps);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Signals<'a, T: Scalar, N: Dim, M: Dim, P: Dim, Par>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The measured plant state x.
    pub x: &'a OVector<T, N>,
    /// The plant input u.
    pub u: &'a OVector<T, M>,
    /// The estimation error ε = x − x̂ (3.2).
    pub eps: &'a OVector<T, N>,
    /// The Lyapunov weight P of (3.10).
    pub p: &'a OMatrix<T, N, N>,
    /// The current estimate θ̂.
    pub theta_hat: &'a OVector<T, P>,
    /// How θ enters the plant, for Φ(x, u).
    pub parameterisation: &'a Par,
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim, Par> Signals<'_, T, N, M, P, Par>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Pε.
    ///
    /// ```
    /// use adaptid_core::{law::Signals, FullMatrix};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let (x, u, eps) = (Vector2::zeros(), Vector1::zeros(), Vector2::new(1.0, 2.0));
    /// let (p, theta_hat) = (Matrix2::new(2.0, 0.0, 0.0, 3.0), Vector4::zeros());
    /// let s = Signals { x: &x, u: &u, eps: &eps, p: &p, theta_hat: &theta_hat, parameterisation: &par };
    /// assert_eq!(s.p_eps(), Vector2::new(2.0, 6.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    pub fn p_eps(&self) -> OVector<T, N> {
        self.p * self.eps
    }
}

/// An adaptive law: the right-hand side θ̂̇ (and that of any internal state, such
/// as a covariance) as a function of the identifier's signals.
///
/// A law that also asks the identifier for extra damping n_s² ε (the normalised
/// law of theory §2) says so through [`normalisation`](Self::normalisation).
///
/// ```
/// use adaptid_core::{law::Signals, AdaptationGain, AdaptiveLaw, FullMatrix, Lyapunov};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
/// let (x, u, eps) = (Vector2::new(1.0, 2.0), Vector1::new(0.0), Vector2::new(0.5, -1.0));
/// let (p, theta_hat) = (Matrix2::identity(), Vector4::zeros());
/// let s = Signals { x: &x, u: &u, eps: &eps, p: &p, theta_hat: &theta_hat, parameterisation: &par };
/// let (rate, _) = law.rates(&s, &AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::initial_state(&law, (nalgebra::Const, nalgebra::Const, nalgebra::Const)));
/// // with Γ = I and the full-matrix form this is the paper's (3.6): Ȧ̂ = Pεxᵀ
/// assert_eq!(FullMatrix::<f64, 2, 1, 4>::decode(&rate), p * eps * x.transpose());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub trait AdaptiveLaw<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Internal state the law integrates besides θ̂ ([`NoState`] if none).
    type State: OdeState<Scalar = T>;

    /// The internal state at t = 0.
    ///
    /// ```
    /// use adaptid_core::{AdaptiveLaw, LeastSquares};
    /// use nalgebra::Matrix2;
    /// let ls = LeastSquares::new(5.0 * Matrix2::identity(), 1.0, 0.1)?;
    /// let s = AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::initial_state(&ls, (nalgebra::Const, nalgebra::Const, nalgebra::Const));
    /// assert_eq!(s.gamma, 5.0 * Matrix2::identity()); // Γ(0) = Γ₀, filters at zero
    /// assert_eq!(s.filter.xi, nalgebra::Vector2::zeros());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn initial_state(&self, shape: (N, M, P)) -> Self::State;

    /// n_s²(x, u) ≥ 0, the extra observer damping n_s² ε the law needs in the
    /// identifier (theory §2); zero for unnormalised laws.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, AdaptiveLaw, Lyapunov};
    /// use nalgebra::{Vector1, Vector2};
    /// // Unnormalised: no extra damping, whatever the signals.
    /// let law = Lyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?);
    /// assert_eq!(AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::normalisation(&law, &Vector2::new(1e6, 0.0), &Vector1::new(0.0)), 0.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn normalisation(&self, _x: &OVector<T, N>, _u: &OVector<T, M>) -> T {
        T::zero()
    }

    /// θ̂̇ and the derivative of the internal state.
    ///
    /// ```
    /// use adaptid_core::{law::Signals, AdaptationGain, AdaptiveLaw, FullMatrix, Lyapunov};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(2.0)?);
    /// let (x, u, eps) = (Vector2::new(1.0, 0.0), Vector1::new(0.0), Vector2::new(0.0, 1.0));
    /// let (p, theta_hat) = (Matrix2::identity(), Vector4::zeros());
    /// let s = Signals { x: &x, u: &u, eps: &eps, p: &p, theta_hat: &theta_hat, parameterisation: &par };
    /// let (rate, _) = law.rates(&s, &AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::initial_state(&law, (nalgebra::Const, nalgebra::Const, nalgebra::Const)));
    /// // ΓΦᵀPε = 2·vec(εxᵀ): only Â[1][0] moves
    /// assert_eq!(rate, Vector4::new(0.0, 0.0, 2.0, 0.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn rates<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
    ) -> (OVector<T, P>, Self::State);

    /// The rates of [`rates`](Self::rates) written into `theta_dot` and
    /// `state_dot`, which hold values of the right sizes and form (an
    /// earlier rate or a copy of a state) to overwrite; `p_eps` is an N-vector the law may use as
    /// scratch, for Pε. The online update's integrator steps call this, so
    /// that at run-time sizes a step allocates nothing (a dense Γ still
    /// forms Γv as a new vector).
    ///
    /// The default calls [`rates`](Self::rates) and moves its results in;
    /// [`Lyapunov`] and [`NormalisedLyapunov`] write in place, with the same
    /// sums as `rates`.
    ///
    /// ```
    /// use adaptid_core::{law::{AdaptationGain, Lyapunov, Signals}, param::FullMatrix, AdaptiveLaw, state::NoState};
    /// use nalgebra::{DMatrix, DVector, Dyn};
    /// let par = FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::from_row_slice(2, 1, &[0.0, 1.0]))?;
    /// let law = Lyapunov::<f64, Dyn>::new(AdaptationGain::scalar(2.0)?);
    /// let (x, u, eps) = (DVector::from_vec(vec![1.0, 0.0]), DVector::zeros(1), DVector::from_vec(vec![0.0, 1.0]));
    /// let (p, theta_hat) = (DMatrix::identity(2, 2), DVector::zeros(4));
    /// let s = Signals { x: &x, u: &u, eps: &eps, p: &p, theta_hat: &theta_hat, parameterisation: &par };
    /// let (mut rate, mut scratch) = (DVector::zeros(4), DVector::zeros(2));
    /// law.rates_into(&s, &NoState::default(), &mut rate, &mut NoState::default(), &mut scratch);
    /// assert_eq!(rate, law.rates(&s, &NoState::default()).0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn rates_into<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
        theta_dot: &mut OVector<T, P>,
        state_dot: &mut Self::State,
        p_eps: &mut OVector<T, N>,
    ) {
        let _ = p_eps;
        let (rate, ds) = self.rates(signals, state);
        *theta_dot = rate;
        *state_dot = ds;
    }

    /// The constant gain Γ, if the law's θ̂ rate is exactly θ̂̇ = Γ Φ(x, u)ᵀ P ε
    /// (what [`rates`](Self::rates) returns, Γ applied as
    /// [`Lyapunov`] applies it) and its internal state does not move (a zero
    /// state rate). `None` by default.
    ///
    /// With x and u held over a step, θ̂ then enters the identifier only
    /// through Φθ̂, which moves at the rate ΦΓΦᵀPε, and θ̂'s own change over
    /// the step is ΓΦᵀ times the step's weighted sum of Pε:
    /// [`SeriesParallel::update`](crate::SeriesParallel::update) integrates
    /// x̂ and Φθ̂ (2N numbers and N for the sum) instead of x̂ and θ̂ (N + P),
    /// for the same numbers to rounding (docs/theory.md §10). For the
    /// full-matrix form the change of Â over the step is rank one.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, AdaptiveLaw, Lyapunov, NormalisedGradient};
    /// let law = Lyapunov::<f64, 4>::new(AdaptationGain::scalar(2.0)?);
    /// assert_eq!(AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::gradient_gain(&law), Some(&AdaptationGain::Scalar(2.0)));
    /// // A law on the filtered model has internal states: no such form.
    /// let filtered = NormalisedGradient::<f64, 4>::new(AdaptationGain::scalar(2.0)?, 1.0, 1.0)?;
    /// assert_eq!(AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::gradient_gain(&filtered), None);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn gradient_gain(&self) -> Option<&AdaptationGain<T, P>> {
        None
    }

    /// Whether [`after_step`](Self::after_step) may do anything. `false` by
    /// default, and then the hook is never called: the online update and the
    /// simulator test this constant, so a law without a hook pays nothing.
    /// A law that overrides `after_step` must set it to `true`.
    ///
    /// ```
    /// use adaptid_core::robust::{FixedSigma, Modified};
    /// use adaptid_core::BoxProjection;
    /// use adaptid_core::{AdaptationGain, AdaptiveLaw, LeastSquares, Lyapunov};
    /// use nalgebra::{Matrix2, Vector2};
    /// type Ls = LeastSquares<f64, 2>;
    /// type Lyap = Lyapunov<f64, 2>;
    /// assert!(!<Lyap as AdaptiveLaw<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>>::HAS_AFTER_STEP);
    /// assert!(<Ls as AdaptiveLaw<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>>::HAS_AFTER_STEP); // Γ kept SPD, resetting
    /// assert!(<Modified<Lyap, BoxProjection<f64, 2>> as AdaptiveLaw<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>>::HAS_AFTER_STEP);
    /// assert!(!<Modified<Lyap, FixedSigma<f64>> as AdaptiveLaw<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<2>>>::HAS_AFTER_STEP);
    /// ```
    const HAS_AFTER_STEP: bool = false;

    /// The law's discrete part, applied to θ̂ and the internal state after
    /// every accepted step, whoever takes it: each (sub-)step of
    /// [`SeriesParallel::update`](crate::SeriesParallel::update) and
    /// [`update_interpolated`](crate::SeriesParallel::update_interpolated),
    /// and each step of a [`Simulation`](crate::Simulation) under either
    /// solver. It repairs rounding drift (a covariance made exactly
    /// symmetric), checks the invariants the law's certificate needs (a
    /// covariance positive definite) and applies discrete events (covariance
    /// resetting, θ̂ clamped back into a projection set). Returns whether it
    /// changed anything. `time` only labels the error: the online update passes
    /// the start of the sub-step (as in its other errors), a simulation the
    /// time of the state it hands over, the step's end.
    ///
    /// Called only when [`HAS_AFTER_STEP`](Self::HAS_AFTER_STEP) is `true`;
    /// the default does nothing.
    ///
    /// ```
    /// use adaptid_core::{filtered::LeastSquares, AdaptiveLaw, Error};
    /// use nalgebra::{Matrix2, Vector2};
    /// let ls = LeastSquares::new(Matrix2::identity(), 1.0, 1.0)?.with_resetting(0.5)?;
    /// let mut theta = Vector2::zeros();
    /// let mut state = AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::initial_state(&ls, (nalgebra::Const, nalgebra::Const, nalgebra::Const));
    /// state.gamma = Matrix2::new(0.1, 1e-12, 0.0, 0.1); // λ_min(Γ) = 0.1 < ρ₀, not symmetric
    /// assert!(AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::after_step(&ls, &mut theta, &mut state, 0.0)?);
    /// assert_eq!(state.gamma, Matrix2::identity()); // Γ ← Γ₀
    /// state.gamma = Matrix2::new(1.0, 0.0, 0.0, -1e-3);
    /// let err = AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>>::after_step(&ls, &mut theta, &mut state, 0.5).unwrap_err();
    /// assert!(matches!(err, Error::LostDefiniteness { time, .. } if time == 0.5));
    /// assert_eq!(state.gamma, Matrix2::new(1.0, 0.0, 0.0, -1e-3)); // left as it was
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::LostDefiniteness`] naming the matrix and its smallest
    /// eigenvalue, the one error the hook is for: the online update refuses
    /// the step on it, and the simulation stops with
    /// [`Termination::LostDefiniteness`](crate::Termination::LostDefiniteness)
    /// (on any other error, with
    /// [`Termination::Diverged`](crate::Termination::Diverged)). On an error
    /// θ̂ and the state must be left as they were.
    #[inline]
    fn after_step(
        &self,
        _theta_hat: &mut OVector<T, P>,
        _state: &mut Self::State,
        _time: f64,
    ) -> Result<bool, Error> {
        Ok(false)
    }

    /// An upper estimate of ω², the squared modulus of the fastest eigenvalue
    /// the law adds to the identifier's linearised error dynamics at these
    /// signals, given ‖P‖₂ (theory §7). The step guards of
    /// [`SeriesParallel`](crate::SeriesParallel) keep h·(ρ(A_m) + n_s² + ω)
    /// within the integrator's [stability radius](crate::Integrator::stability_radius).
    ///
    /// Zero by default: a law that does not state it is guarded on A_m alone.
    ///
    /// ```
    /// use adaptid_core::{law::Signals, AdaptationGain, AdaptiveLaw, FullMatrix, Lyapunov};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(4.0)?);
    /// let (x, u, eps, p, th) = (Vector2::new(3.0, 4.0), Vector1::zeros(), Vector2::zeros(), Matrix2::identity(), Vector4::zeros());
    /// let s = Signals { x: &x, u: &u, eps: &eps, p: &p, theta_hat: &th, parameterisation: &par };
    /// // ω² ≤ ‖Γ‖·‖P‖·‖Φ‖² = 4 · 1 · |x|²
    /// assert_eq!(law.stiffness(&s, 1.0, &AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::initial_state(&law, (nalgebra::Const, nalgebra::Const, nalgebra::Const))), 100.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn stiffness<Par: Parameterisation<T, N, M, P>>(
        &self,
        _signals: &Signals<'_, T, N, M, P, Par>,
        _p_norm: T,
        _state: &Self::State,
    ) -> T {
        T::zero()
    }

    /// The Lyapunov function V(ε, θ̃) of the law, if it has one.
    ///
    /// ```
    /// use adaptid_core::{state::NoState, AdaptationGain, AdaptiveLaw, Lyapunov};
    /// use nalgebra::{Matrix2, Vector2, Vector4};
    /// let law = Lyapunov::<f64, 4>::new(AdaptationGain::scalar(2.0)?);
    /// // V = εᵀPε + θ̃ᵀΓ⁻¹θ̃ = 1 + 4/2
    /// let v = AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::lyapunov(&law, &Matrix2::identity(), &Vector2::new(1.0, 0.0), &Vector4::new(2.0, 0.0, 0.0, 0.0), &NoState::default());
    /// assert_eq!(v, Some(3.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn lyapunov(
        &self,
        _p: &OMatrix<T, N, N>,
        _eps: &OVector<T, N>,
        _theta_tilde: &OVector<T, P>,
        _state: &Self::State,
    ) -> Option<T> {
        None
    }

    /// Checks that the law's own buffers (a gain, a covariance, a projection's
    /// bounds) fit a parameterisation of this shape; the identifier's builder
    /// calls it. Always `Ok` at static sizes, where the types agree; at
    /// run-time sizes a gain of another size than θ is a located error here
    /// rather than a panic at the first step. `Ok` by default.
    ///
    /// ```
    /// use adaptid_core::law::{AdaptationGain, Lyapunov};
    /// use adaptid_core::AdaptiveLaw;
    /// use nalgebra::{DVector, Dyn};
    /// let law = Lyapunov::<f64, Dyn>::new(AdaptationGain::diagonal(DVector::from_element(3, 1.0))?);
    /// assert!(AdaptiveLaw::<f64, Dyn, Dyn, Dyn>::check_shape(&law, (Dyn(2), Dyn(1), Dyn(3))).is_ok());
    /// assert!(AdaptiveLaw::<f64, Dyn, Dyn, Dyn>::check_shape(&law, (Dyn(2), Dyn(1), Dyn(4))).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] naming the buffer that does not fit.
    #[inline]
    fn check_shape(&self, _shape: (N, M, P)) -> Result<(), Error> {
        Ok(())
    }

    /// Checks that θ̂(0) is a start the law's guarantee holds from: inside
    /// a projection's set; the identifier's builder calls it. `Ok` by default.
    ///
    /// ```
    /// use adaptid_core::robust::Modified;
    /// use adaptid_core::{AdaptationGain, AdaptiveLaw, BoxProjection, Error, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Const, Matrix2, Matrix2x1, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let bounds = BoxProjection::new(Vector4::repeat(-1.0), Vector4::repeat(1.0))?;
    /// let law = Modified::new(Lyapunov::new(AdaptationGain::scalar(1.0)?), bounds);
    /// let zero = Vector4::zeros();
    /// assert!(AdaptiveLaw::<f64, Const<2>, Const<1>, Const<4>>::check_start(&law, &zero).is_ok());
    /// // A start with θ₂ = 3 beyond the bound 1: refused by the builder.
    /// let outside = SeriesParallel::builder(-Matrix2::identity(), par, law)
    ///     .initial_estimate(Vector4::new(0.5, 3.0, 0.0, 0.0))
    ///     .build();
    /// let err = outside.unwrap_err();
    /// assert!(matches!(err, Error::OutsideSet { index: Some(1), distance, .. } if distance == 2.0));
    /// assert!(err.to_string().starts_with("θ̂(0)[1] is outside the box"));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::OutsideSet`] for a θ̂(0) outside a projection's set.
    #[inline]
    fn check_start(&self, _theta_hat: &OVector<T, P>) -> Result<(), Error> {
        Ok(())
    }
}

/// Where a Lyapunov certificate is evaluated: the weights, the measured signals,
/// the estimation and parameter errors and the law's internal state.
///
/// ```
/// use adaptid_core::{law::CertificatePoint, state::NoState, FullMatrix};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let (p, q) = (Matrix2::identity(), 2.0 * Matrix2::identity());
/// let (x, u, eps, tt) = (Vector2::new(1.0, 0.0), Vector1::new(0.0), Vector2::new(0.1, 0.0), Vector4::zeros());
/// let at = CertificatePoint { p: &p, q: &q, x: &x, u: &u, eps: &eps, theta_tilde: &tt,
///                             state: &NoState::<f64>::default(), parameterisation: &par };
/// assert_eq!(at.eps[0], 0.1);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct CertificatePoint<'a, T: Scalar, N: Dim, M: Dim, P: Dim, S, Par>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The Lyapunov weight P of (3.10).
    pub p: &'a OMatrix<T, N, N>,
    /// Q = −(A_mᵀP + PA_m).
    pub q: &'a OMatrix<T, N, N>,
    /// The plant state x.
    pub x: &'a OVector<T, N>,
    /// The input u.
    pub u: &'a OVector<T, M>,
    /// ε = x − x̂.
    pub eps: &'a OVector<T, N>,
    /// θ̃ = θ̂ − θ.
    pub theta_tilde: &'a OVector<T, P>,
    /// The law's internal state.
    pub state: &'a S,
    /// How θ enters the plant (laws on filtered signals need Φ of their filter state).
    pub parameterisation: &'a Par,
}

/// A law with a Lyapunov certificate: V (from [`AdaptiveLaw::lyapunov`], always
/// `Some`), V̇ by the chain rule from any given right-hand sides, and the bound
/// the proof gives, V̇ ≤ [`certified_rate`](Self::certified_rate) ≤ 0, with
/// equality when [`EXACT`](Self::EXACT) is true. Property tests check
/// generically that the two rates agree (or obey the bound) and are ≤ 0 when the
/// right-hand sides are the implemented ones.
///
/// ```
/// use adaptid_core::{law::CertificatePoint, state::NoState, AdaptationGain, FullMatrix, Lyapunov, LyapunovCertificate};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = Lyapunov::<f64, 4>::new(AdaptationGain::scalar(2.0)?);
/// let (p, q) = (Matrix2::identity(), 2.0 * Matrix2::identity());
/// let (x, u, eps, tt) = (Vector2::zeros(), Vector1::zeros(), Vector2::new(1.0, 0.0), Vector4::zeros());
/// let at = CertificatePoint { p: &p, q: &q, x: &x, u: &u, eps: &eps, theta_tilde: &tt,
///                             state: &NoState::default(), parameterisation: &par };
/// assert_eq!(law.certified_rate(&at), -2.0); // −εᵀQε
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub trait LyapunovCertificate<T: Scalar, N: Dim, M: Dim, P: Dim>: AdaptiveLaw<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Whether the proof gives V̇ = certified rate (true) or only V̇ ≤ it.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, Lyapunov, LyapunovCertificate};
    /// // The Lyapunov law's V̇ = −εᵀQε is an identity, not a bound.
    /// assert!(<Lyapunov<f64, 4> as LyapunovCertificate<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>>::EXACT);
    /// ```
    const EXACT: bool = true;

    /// dV/dt at `at` along the given rates ε̇, θ̂̇ (θ constant, so θ̃̇ = θ̂̇) and
    /// internal-state rate.
    ///
    /// ```
    /// use adaptid_core::{law::CertificatePoint, state::NoState, AdaptationGain, FullMatrix, Lyapunov, LyapunovCertificate, Parameterisation};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?);
    /// let (a_m, p) = (-Matrix2::identity(), Matrix2::identity() / 2.0); // Q = I
    /// let (x, u, eps, tt) = (Vector2::new(1.0, 2.0), Vector1::new(0.0), Vector2::new(0.3, -0.1), Vector4::new(0.1, 0.0, -0.2, 0.4));
    /// // The rates the identifier integrates: ε̇ = A_mε − Φθ̃, θ̂̇ = ΓΦᵀPε.
    /// let eps_dot = a_m * eps - par.apply(&x, &u, &tt);
    /// let theta_dot = par.apply_transpose(&x, &u, &(p * eps));
    /// let q = Matrix2::identity();
    /// let at = CertificatePoint { p: &p, q: &q, x: &x, u: &u, eps: &eps, theta_tilde: &tt, state: &NoState::default(), parameterisation: &par };
    /// let v_dot = law.lyapunov_rate(&at, &eps_dot, &theta_dot, &NoState::default());
    /// assert!((v_dot - law.certified_rate(&at)).abs() < 1e-15); // V̇ = −εᵀQε
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn lyapunov_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, Self::State, Par>,
        eps_dot: &OVector<T, N>,
        theta_hat_dot: &OVector<T, P>,
        state_dot: &Self::State,
    ) -> T;

    /// The rate (or bound on it) the proof gives.
    ///
    /// ```
    /// use adaptid_core::{law::CertificatePoint, state::NoState, AdaptationGain, FullMatrix, LyapunovCertificate, NormalisedLyapunov};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?, 0.5)?;
    /// let (p, q) = (Matrix2::identity(), 2.0 * Matrix2::identity());
    /// let (x, u, eps) = (Vector2::new(2.0, 0.0), Vector1::new(0.0), Vector2::new(1.0, 0.0));
    /// let at = CertificatePoint { p: &p, q: &q, x: &x, u: &u, eps: &eps, theta_tilde: &Vector4::zeros(), state: &NoState::default(), parameterisation: &par };
    /// // −εᵀQε − 2n_s²εᵀPε with n_s² = 0.5·4 = 2
    /// assert_eq!(law.certified_rate(&at), -2.0 - 4.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn certified_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, Self::State, Par>,
    ) -> T;
}

/// The adaptation gain Γ = Γᵀ > 0, stored in the cheapest form that represents it.
///
/// ```
/// use adaptid_core::AdaptationGain;
/// use nalgebra::{Vector2, Matrix2};
/// let g = AdaptationGain::<f64, 2>::diagonal(Vector2::new(2.0, 4.0))?;
/// assert_eq!(g.apply(&Vector2::new(1.0, 1.0)), Vector2::new(2.0, 4.0));
/// assert_eq!(g.apply_inverse(&Vector2::new(1.0, 1.0)), Vector2::new(0.5, 0.25));
/// assert!(AdaptationGain::<f64, 2>::full(Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum AdaptationGain<T: Scalar, P: Dim>
where
    DefaultAllocator: Allocator<P> + Allocator<P, P>,
{
    /// Γ = γ I.
    Scalar(T),
    /// Γ = diag(γ).
    Diagonal(OVector<T, P>),
    /// A full symmetric positive definite Γ with its inverse.
    Full {
        /// Γ.
        gamma: OMatrix<T, P, P>,
        /// Γ⁻¹, computed once by Cholesky.
        inverse: OMatrix<T, P, P>,
    },
}

impl<T: Scalar, P: Dim> AdaptationGain<T, P>
where
    DefaultAllocator: Allocator<P> + Allocator<P, P>,
{
    /// Γ = γ I, γ > 0.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, Error};
    /// use nalgebra::Vector3;
    /// let g = AdaptationGain::<f64, 3>::scalar(10.0)?;
    /// assert_eq!(g.apply(&Vector3::new(1.0, 2.0, 3.0)), Vector3::new(10.0, 20.0, 30.0));
    /// assert!(matches!(AdaptationGain::<f64, 3>::scalar(0.0), Err(Error::NotPositive { .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] if γ is not finite and positive.
    pub fn scalar(gamma: T) -> Result<Self, Error> {
        ensure_positive("Γ", gamma)?;
        Ok(Self::Scalar(gamma))
    }

    /// Γ = diag(γ), every γᵢ > 0.
    ///
    /// ```
    /// use adaptid_core::AdaptationGain;
    /// use nalgebra::Vector2;
    /// // Per-parameter gains, e.g. scaled to prior values θ₀ so that both move at the same relative speed.
    /// let theta0 = Vector2::new(355.3, 0.1);
    /// let g = AdaptationGain::diagonal(theta0.component_mul(&theta0))?;
    /// assert_eq!(g.apply(&Vector2::new(1.0, 1.0)), Vector2::new(355.3 * 355.3, 0.1 * 0.1));
    /// assert!(AdaptationGain::diagonal(Vector2::new(1.0, -1.0)).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] or [`Error::NotPositiveDefinite`] for a bad entry.
    pub fn diagonal(gamma: OVector<T, P>) -> Result<Self, Error> {
        ensure_finite("Γ", &gamma)?;
        let min = gamma.min();
        if min <= T::zero() {
            return Err(Error::NotPositiveDefinite {
                name: "Γ",
                min_eigenvalue: crate::scalar::to_f64(min),
            });
        }
        Ok(Self::Diagonal(gamma))
    }

    /// A full Γ = Γᵀ > 0.
    ///
    /// ```
    /// use adaptid_core::AdaptationGain;
    /// use nalgebra::{Matrix2, Vector2};
    /// let g = AdaptationGain::full(Matrix2::new(2.0, 1.0, 1.0, 2.0))?;
    /// let v = Vector2::new(1.0, -1.0);
    /// assert!((g.apply_inverse(&g.apply(&v)) - v).amax() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotSymmetric`], [`Error::NotPositiveDefinite`] or [`Error::NonFinite`].
    pub fn full(gamma: OMatrix<T, P, P>) -> Result<Self, Error> {
        ensure_symmetric_positive_definite("Γ", &gamma)?;
        // Exactly symmetric, so that Γ⁻¹ from Cholesky inverts the Γ that is applied.
        let gamma = gamma.symmetric_part();
        let inverse = gamma
            .clone()
            .cholesky()
            .ok_or(Error::NotPositiveDefinite {
                name: "Γ",
                min_eigenvalue: 0.0,
            })?
            .inverse();
        Ok(Self::Full { gamma, inverse })
    }

    /// Γ v.
    ///
    /// ```
    /// use adaptid_core::AdaptationGain;
    /// use nalgebra::{Matrix2, Vector2};
    /// let g = AdaptationGain::full(Matrix2::new(2.0, 1.0, 1.0, 2.0))?;
    /// assert_eq!(g.apply(&Vector2::new(1.0, 0.0)), Vector2::new(2.0, 1.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    pub fn apply(&self, v: &OVector<T, P>) -> OVector<T, P> {
        match self {
            Self::Scalar(g) => v * *g,
            Self::Diagonal(d) => v.component_mul(d),
            Self::Full { gamma, .. } => dense_product(gamma, v),
        }
    }

    /// Γ⁻¹ v.
    ///
    /// ```
    /// use adaptid_core::AdaptationGain;
    /// use nalgebra::Vector2;
    /// let g = AdaptationGain::<f64, 2>::scalar(4.0)?;
    /// assert_eq!(g.apply_inverse(&Vector2::new(2.0, 8.0)), Vector2::new(0.5, 2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    pub fn apply_inverse(&self, v: &OVector<T, P>) -> OVector<T, P> {
        match self {
            Self::Scalar(g) => v / *g,
            Self::Diagonal(d) => v.component_div(d),
            Self::Full { inverse, .. } => inverse * v,
        }
    }

    /// Γ as a dense `p × p` matrix (`p` the parameters' dimension, which the
    /// scalar form does not carry).
    ///
    /// ```
    /// use adaptid_core::law::AdaptationGain;
    /// use nalgebra::{DMatrix, Dyn};
    /// let g = AdaptationGain::<f64, Dyn>::scalar(2.0)?;
    /// assert_eq!(g.to_matrix_of(Dyn(3)), DMatrix::identity(3, 3) * 2.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn to_matrix_of(&self, p: P) -> OMatrix<T, P, P> {
        match self {
            Self::Scalar(g) => OMatrix::identity_generic(p, p) * *g,
            Self::Diagonal(d) => OMatrix::from_diagonal(d),
            Self::Full { gamma, .. } => gamma.clone(),
        }
    }

    /// Checks that Γ is of size `p` (a scalar gain fits any size).
    ///
    /// ```
    /// use adaptid_core::law::AdaptationGain;
    /// use nalgebra::{DVector, Dyn};
    /// let g = AdaptationGain::<f64, Dyn>::diagonal(DVector::from_element(3, 2.0))?;
    /// assert!(g.check_len(3).is_ok() && g.check_len(4).is_err());
    /// assert!(AdaptationGain::<f64, Dyn>::scalar(2.0)?.check_len(4).is_ok());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for a diagonal or full Γ of another size.
    pub fn check_len(&self, p: usize) -> Result<(), Error> {
        match self {
            Self::Scalar(_) => Ok(()),
            Self::Diagonal(d) => crate::check::ensure_len("Γ", d, p),
            Self::Full { gamma, .. } => crate::check::ensure_size("Γ", gamma, p),
        }
    }

    /// An upper bound on ‖Γ‖₂ = λ_max(Γ): exact for scalar and diagonal gains,
    /// the largest absolute row sum (which bounds every eigenvalue) for a full one.
    ///
    /// ```
    /// use adaptid_core::AdaptationGain;
    /// use nalgebra::{Matrix2, Vector2};
    /// assert_eq!(AdaptationGain::diagonal(Vector2::new(1.0, 3.0))?.bound(), 3.0);
    /// assert_eq!(AdaptationGain::full(Matrix2::new(2.0, 1.0, 1.0, 2.0))?.bound(), 3.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn bound(&self) -> T {
        match self {
            Self::Scalar(g) => *g,
            Self::Diagonal(d) => d.max(),
            Self::Full { gamma, .. } => gamma
                .row_iter()
                .map(|r| r.iter().fold(T::zero(), |a, v| a + v.abs()))
                .fold(T::zero(), |a, v| if v > a { v } else { a }),
        }
    }
}

/// M v for a full gain, out of line: its P² products dwarf a call, and inlined
/// into every integrator stage it made the stage too large to inline for the
/// scalar and diagonal gains as well.
#[inline(never)]
fn dense_product<T: Scalar, P: Dim>(m: &OMatrix<T, P, P>, v: &OVector<T, P>) -> OVector<T, P>
where
    DefaultAllocator: Allocator<P> + Allocator<P, P>,
{
    m * v
}

impl<T: Scalar, const P: usize> AdaptationGain<T, Const<P>> {
    /// Γ as a dense matrix (a static size; [`to_matrix_of`](Self::to_matrix_of)
    /// at any size).
    ///
    /// ```
    /// use adaptid_core::AdaptationGain;
    /// use nalgebra::{Matrix2, Vector2};
    /// let g = AdaptationGain::diagonal(Vector2::new(1.0, 3.0))?;
    /// assert_eq!(g.to_matrix(), Matrix2::new(1.0, 0.0, 0.0, 3.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn to_matrix(&self) -> SMatrix<T, P, P> {
        self.to_matrix_of(Const::<P>)
    }
}

/// The unnormalised Lyapunov law θ̂̇ = Γ Φᵀ P ε (the paper's (3.6), generalised).
///
/// V = εᵀPε + θ̃ᵀΓ⁻¹θ̃ and V̇ = −εᵀQε ≤ 0 (theory §2). It needs x and u bounded:
/// a stable plant and a bounded input. With the full-matrix parameterisation and
/// Γ = I it is exactly Ȧ̂ = Pεxᵀ.
///
/// ```
/// use adaptid_core::{AdaptationGain, Lyapunov};
/// let law = Lyapunov::<f64, 16>::new(AdaptationGain::scalar(1.0)?);
/// assert_eq!(law.gain(), &AdaptationGain::Scalar(1.0));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Lyapunov<T: Scalar, P: Dim>
where
    DefaultAllocator: Square<P>,
{
    gain: AdaptationGain<T, P>,
    /// ‖Γ‖₂ bound, computed once for the step guard.
    gain_bound: T,
}

impl<T: Scalar, P: Dim> Lyapunov<T, P>
where
    DefaultAllocator: Square<P>,
{
    /// The law with adaptation gain Γ.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, Lyapunov};
    /// use nalgebra::Vector4;
    /// // Γ = I with the full-matrix parameterisation is the paper's Ȧ̂ = Pεxᵀ;
    /// // a diagonal Γ adapts the second row of a 2×2 A ten times faster.
    /// let law = Lyapunov::<f64, 4>::new(AdaptationGain::diagonal(Vector4::new(1.0, 1.0, 10.0, 10.0))?);
    /// assert_eq!(law.gain().to_matrix()[(2, 2)], 10.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn new(gain: AdaptationGain<T, P>) -> Self {
        let gain_bound = gain.bound();
        Self { gain, gain_bound }
    }

    /// ω² ≤ ‖P‖·λ_max(ΦΓΦᵀ) (theory §7), shared with the normalised law.
    /// The bound on ‖Γ‖ the step guard uses (ω² = ‖P‖·bound·|Φ|² for a
    /// scalar gain), for the batched loop's pre-test of the same guard.
    #[cfg(feature = "std")]
    pub(crate) fn gain_bound(&self) -> T {
        self.gain_bound
    }

    #[inline(always)]
    fn adaptation_stiffness<N: Dim, M: Dim, Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        p_norm: T,
    ) -> T
    where
        DefaultAllocator: Shapes<N, M, P>,
    {
        p_norm * regressor_gain_bound(&self.gain, self.gain_bound, s.parameterisation, s.x, s.u)
    }

    /// The adaptation gain Γ.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, Lyapunov};
    /// let law = Lyapunov::<f64, 4>::new(AdaptationGain::scalar(7.0)?);
    /// assert_eq!(law.gain(), &AdaptationGain::Scalar(7.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn gain(&self) -> &AdaptationGain<T, P> {
        &self.gain
    }

    /// V = εᵀPε + θ̃ᵀΓ⁻¹θ̃ (3.9).
    fn v<N: Dim>(&self, p: &OMatrix<T, N, N>, eps: &OVector<T, N>, tt: &OVector<T, P>) -> T
    where
        DefaultAllocator: Shapes<N, N, P>,
    {
        eps.dot(&(p * eps)) + tt.dot(&self.gain.apply_inverse(tt))
    }

    /// V̇ = 2εᵀPε̇ + 2θ̃ᵀΓ⁻¹θ̂̇ (P symmetric).
    fn v_dot<N: Dim>(
        &self,
        p: &OMatrix<T, N, N>,
        eps: &OVector<T, N>,
        eps_dot: &OVector<T, N>,
        tt: &OVector<T, P>,
        theta_hat_dot: &OVector<T, P>,
    ) -> T
    where
        DefaultAllocator: Shapes<N, N, P>,
    {
        let two = T::one() + T::one();
        two * (eps.dot(&(p * eps_dot)) + tt.dot(&self.gain.apply_inverse(theta_hat_dot)))
    }

    // Every stage of every step runs this; left out of line it returned θ̂̇ through
    // memory and kept Γ's match from folding into the caller.
    #[inline(always)]
    fn theta_rate<N: Dim, M: Dim, Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
    ) -> OVector<T, P>
    where
        DefaultAllocator: Shapes<N, M, P>,
    {
        let mut out = s.theta_hat.clone();
        let mut p_eps = s.eps.clone();
        self.theta_rate_into(s, &mut out, &mut p_eps);
        out
    }

    /// [`theta_rate`](Self::theta_rate) into `out`, with `p_eps` as the
    /// buffer for Pε.
    #[inline(always)]
    fn theta_rate_into<N: Dim, M: Dim, Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        out: &mut OVector<T, P>,
        p_eps: &mut OVector<T, N>,
    ) where
        DefaultAllocator: Shapes<N, M, P>,
    {
        crate::linalg::mat_vec_into(p_eps.as_mut_slice(), s.p.as_slice(), s.eps.as_slice());
        match &self.gain {
            // Φᵀ is linear, so γΦᵀPε = Φᵀ(γPε): N products instead of P.
            AdaptationGain::Scalar(g) => {
                p_eps.as_mut_slice().iter_mut().for_each(|v| *v *= *g);
                s.parameterisation
                    .apply_transpose_into(s.x, s.u, p_eps, out);
            }
            AdaptationGain::Diagonal(d) => {
                s.parameterisation
                    .apply_transpose_into(s.x, s.u, p_eps, out);
                out.component_mul_assign(d);
            }
            gain => {
                s.parameterisation
                    .apply_transpose_into(s.x, s.u, p_eps, out);
                *out = gain.apply(out);
            }
        }
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> AdaptiveLaw<T, N, M, P> for Lyapunov<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    type State = NoState<T>;

    fn initial_state(&self, _shape: (N, M, P)) -> NoState<T> {
        NoState::default()
    }

    #[inline]
    fn rates<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        _state: &NoState<T>,
    ) -> (OVector<T, P>, NoState<T>) {
        (self.theta_rate(signals), NoState::default())
    }

    #[inline]
    fn rates_into<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        _state: &NoState<T>,
        theta_dot: &mut OVector<T, P>,
        _state_dot: &mut NoState<T>,
        p_eps: &mut OVector<T, N>,
    ) {
        self.theta_rate_into(signals, theta_dot, p_eps);
    }

    #[inline]
    fn gradient_gain(&self) -> Option<&AdaptationGain<T, P>> {
        Some(&self.gain)
    }

    fn check_shape(&self, (_, _, p): (N, M, P)) -> Result<(), Error> {
        self.gain.check_len(p.value())
    }

    #[inline(always)]
    fn stiffness<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        p_norm: T,
        _state: &NoState<T>,
    ) -> T {
        self.adaptation_stiffness(signals, p_norm)
    }

    fn lyapunov(
        &self,
        p: &OMatrix<T, N, N>,
        eps: &OVector<T, N>,
        theta_tilde: &OVector<T, P>,
        _state: &NoState<T>,
    ) -> Option<T> {
        Some(self.v(p, eps, theta_tilde))
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> LyapunovCertificate<T, N, M, P> for Lyapunov<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    fn lyapunov_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, NoState<T>, Par>,
        eps_dot: &OVector<T, N>,
        theta_hat_dot: &OVector<T, P>,
        _state_dot: &NoState<T>,
    ) -> T {
        self.v_dot(at.p, at.eps, eps_dot, at.theta_tilde, theta_hat_dot)
    }

    /// −εᵀQε (3.14).
    fn certified_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, NoState<T>, Par>,
    ) -> T {
        -at.eps.dot(&(at.q * at.eps))
    }
}

/// The normalised Lyapunov law (the paper's Remark 3.6 made concrete, theory §2).
///
/// θ̂̇ = Γ Φᵀ P ε as in [`Lyapunov`], with n_s² = α (xᵀx + uᵀu) and the damping
/// term + n_s² ε added to the identifier. Then V̇ = −εᵀQε − 2 n_s² εᵀPε ≤ 0, so
/// ε, n_s ε ∈ L∞ ∩ L₂ even for unbounded x and u (an unstable plant, feedback inputs).
///
/// ```
/// use adaptid_core::{AdaptationGain, AdaptiveLaw, NormalisedLyapunov};
/// use nalgebra::{Vector1, Vector2};
/// let law = NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?, 0.5)?;
/// let n2 = AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::normalisation(&law, &Vector2::new(1.0, 1.0), &Vector1::new(2.0));
/// assert_eq!(n2, 0.5 * (1.0 + 1.0 + 4.0));
/// assert!(NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?, 0.0).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct NormalisedLyapunov<T: Scalar, P: Dim>
where
    DefaultAllocator: Square<P>,
{
    base: Lyapunov<T, P>,
    alpha: T,
}

impl<T: Scalar, P: Dim> NormalisedLyapunov<T, P>
where
    DefaultAllocator: Square<P>,
{
    /// The law with adaptation gain Γ and normalisation weight α > 0.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, AdaptiveLaw, NormalisedLyapunov};
    /// use nalgebra::{Vector1, Vector2};
    /// let law = NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?, 0.01)?;
    /// // n_s² grows with the signals: the damping it adds to ε grows with them.
    /// let n2 = |x: f64| AdaptiveLaw::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>::normalisation(&law, &Vector2::new(x, 0.0), &Vector1::new(0.0));
    /// assert_eq!((n2(1.0), n2(100.0)), (0.01, 100.0));
    /// assert!(NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0)?, -1.0).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] if α is not finite and positive.
    pub fn new(gain: AdaptationGain<T, P>, alpha: T) -> Result<Self, Error> {
        ensure_positive("α", alpha)?;
        Ok(Self {
            base: Lyapunov::new(gain),
            alpha,
        })
    }

    /// The adaptation gain Γ.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, NormalisedLyapunov};
    /// let law = NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(7.0)?, 0.1)?;
    /// assert_eq!(law.gain(), &AdaptationGain::Scalar(7.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn gain(&self) -> &AdaptationGain<T, P> {
        self.base.gain()
    }

    /// The normalisation weight α.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, NormalisedLyapunov};
    /// let law = NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(2.0)?, 0.5)?;
    /// assert_eq!((law.alpha(), law.gain()), (0.5, &AdaptationGain::Scalar(2.0)));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn alpha(&self) -> T {
        self.alpha
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> AdaptiveLaw<T, N, M, P> for NormalisedLyapunov<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    type State = NoState<T>;

    fn initial_state(&self, _shape: (N, M, P)) -> NoState<T> {
        NoState::default()
    }

    /// n_s² = α (xᵀx + uᵀu).
    #[inline]
    fn normalisation(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> T {
        self.alpha * (x.norm_squared() + u.norm_squared())
    }

    #[inline]
    fn rates<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        _state: &NoState<T>,
    ) -> (OVector<T, P>, NoState<T>) {
        (self.base.theta_rate(signals), NoState::default())
    }

    #[inline]
    fn rates_into<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        _state: &NoState<T>,
        theta_dot: &mut OVector<T, P>,
        _state_dot: &mut NoState<T>,
        p_eps: &mut OVector<T, N>,
    ) {
        self.base.theta_rate_into(signals, theta_dot, p_eps);
    }

    /// The same θ̂̇ = ΓΦᵀPε; the normalisation n_s² ε is the identifier's.
    #[inline]
    fn gradient_gain(&self) -> Option<&AdaptationGain<T, P>> {
        Some(self.base.gain())
    }

    fn check_shape(&self, (_, _, p): (N, M, P)) -> Result<(), Error> {
        self.base.gain().check_len(p.value())
    }

    #[inline(always)]
    fn stiffness<Par: Parameterisation<T, N, M, P>>(
        &self,
        signals: &Signals<'_, T, N, M, P, Par>,
        p_norm: T,
        _state: &NoState<T>,
    ) -> T {
        self.base.adaptation_stiffness(signals, p_norm)
    }

    fn lyapunov(
        &self,
        p: &OMatrix<T, N, N>,
        eps: &OVector<T, N>,
        theta_tilde: &OVector<T, P>,
        _state: &NoState<T>,
    ) -> Option<T> {
        Some(self.base.v(p, eps, theta_tilde))
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> LyapunovCertificate<T, N, M, P> for NormalisedLyapunov<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    fn lyapunov_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, NoState<T>, Par>,
        eps_dot: &OVector<T, N>,
        theta_hat_dot: &OVector<T, P>,
        _state_dot: &NoState<T>,
    ) -> T {
        self.base
            .v_dot(at.p, at.eps, eps_dot, at.theta_tilde, theta_hat_dot)
    }

    /// −εᵀQε − 2 n_s² εᵀPε (theory §2).
    fn certified_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, NoState<T>, Par>,
    ) -> T {
        let two = T::one() + T::one();
        let n2 = AdaptiveLaw::<T, N, M, P>::normalisation(self, at.x, at.u);
        -at.eps.dot(&(at.q * at.eps)) - two * n2 * at.eps.dot(&(at.p * at.eps))
    }
}

/// An upper bound on λ_max(ΦΓΦᵀ) at (x, u): ‖Γ‖·‖Φ‖₂², exact for a scalar
/// gain with the full-matrix forms, and for diagonal and full gains also
/// tr(ΦΓΦᵀ) = Σᵢ rᵢᵀΓrᵢ with rᵢ = Φᵀeᵢ, which is far tighter when Γ weights
/// the regressor's columns unevenly; the smaller of the two.
#[inline(always)]
pub(crate) fn regressor_gain_bound<T, Par, N: Dim, M: Dim, P: Dim>(
    gain: &AdaptationGain<T, P>,
    gain_bound: T,
    parameterisation: &Par,
    x: &OVector<T, N>,
    u: &OVector<T, M>,
) -> T
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let norm = gain_bound * parameterisation.regressor_norm_squared(x, u);
    if matches!(gain, AdaptationGain::Scalar(_)) {
        return norm;
    }
    traced_gain_bound(norm, gain, parameterisation, x, u)
}

/// The diagonal and full gains' part of [`regressor_gain_bound`]: the
/// smaller of `norm` and tr(ΦΓΦᵀ). Out of line, so that the scalar gain's
/// bound (a norm and a product) inlines into the step guard.
#[inline(never)]
fn traced_gain_bound<T, Par, N: Dim, M: Dim, P: Dim>(
    norm: T,
    gain: &AdaptationGain<T, P>,
    parameterisation: &Par,
    x: &OVector<T, N>,
    u: &OVector<T, M>,
) -> T
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let trace = match gain {
        AdaptationGain::Full { gamma, .. } => matrix_quadratic_trace(gamma, parameterisation, x, u),
        _ => quadratic_trace(|r| r.dot(&gain.apply(r)), parameterisation, x, u),
    };
    if trace < norm {
        trace
    } else {
        norm
    }
}

/// [`quadratic_trace`] for a dense symmetric Γ: tr(ΦΓΦᵀ) = Σᵢ rᵢᵀΓrᵢ over
/// the rows rᵢ of Φ = Φ(x, u), with Γrᵢ summed over the nonzero entries of rᵢ
/// only: the structured forms have n of p in
/// a row, so this is n(nnz + 1)·p products, not n·p².
pub(crate) fn matrix_quadratic_trace<T, Par, N: Dim, M: Dim, P: Dim>(
    gamma: &OMatrix<T, P, P>,
    parameterisation: &Par,
    x: &OVector<T, N>,
    u: &OVector<T, M>,
) -> T
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let phi = parameterisation.regressor(x, u);
    let (n, p) = phi.shape_generic();
    let (n, width) = (n.value(), p.value().max(1));
    assert_eq!(gamma.len(), p.value() * p.value(), "Γ is p × p");
    let mut w = OVector::<T, P>::zeros_generic(p, U1);
    let (phi, gamma) = (phi.as_slice(), gamma.as_slice());
    let mut sum = T::zero();
    for i in 0..n {
        // Φ[i, k] is phi[k·n + i] (column-major).
        let row = |k: usize| phi[k * n + i];
        let w = w.as_mut_slice();
        w.fill(T::zero());
        for (b, column) in gamma.chunks_exact(width).enumerate() {
            let r_b = row(b);
            if r_b == T::zero() {
                continue;
            }
            for (o, &v) in w.iter_mut().zip(column) {
                *o += v * r_b;
            }
        }
        for (a, &w_a) in w.iter().enumerate() {
            sum += row(a) * w_a;
        }
    }
    sum
}

/// Σᵢ q(Φᵀeᵢ) over the N unit vectors eᵢ: tr(ΦΓΦᵀ) for q(r) = rᵀΓr.
#[inline]
pub(crate) fn quadratic_trace<T, Par, N: Dim, M: Dim, P: Dim>(
    q: impl Fn(&OVector<T, P>) -> T,
    parameterisation: &Par,
    x: &OVector<T, N>,
    u: &OVector<T, M>,
) -> T
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let mut sum = T::zero();
    let (n, _) = x.shape_generic();
    let mut e = OVector::<T, N>::zeros_generic(n, U1);
    for i in 0..n.value() {
        e.fill(T::zero());
        e[i] = T::one();
        sum += q(&parameterisation.apply_transpose(x, u, &e));
    }
    sum
}
