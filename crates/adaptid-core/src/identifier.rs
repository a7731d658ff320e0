//! The series-parallel identifier of the paper's (3.3), generic over the
//! parameterisation and the adaptive law.

use nalgebra::{SMatrix, SVector};

use crate::law::Signals;
use crate::lyapunov::{
    ensure_finite, ensure_hurwitz, ensure_positive, ensure_symmetric_positive_definite,
    solve_lyapunov,
};
use crate::{AdaptiveLaw, Error, Integrator, OdeState, Parameterisation, Scalar};

/// What the identifier integrates: the state estimate x̂, the parameter
/// estimate θ̂ and the law's internal state.
///
/// ```
/// use adaptid_core::{identifier::IdentifierState, state::NoState, OdeState};
/// use nalgebra::{Vector2, Vector4};
/// let mut s = IdentifierState { x_hat: Vector2::new(1.0, 0.0), theta_hat: Vector4::zeros(), law: NoState::default() };
/// s.axpy(0.5, &s.clone());
/// assert_eq!(s.x_hat, Vector2::new(1.5, 0.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifierState<T: Scalar, const N: usize, const P: usize, L> {
    /// The state estimate x̂.
    pub x_hat: SVector<T, N>,
    /// The parameter estimate θ̂.
    pub theta_hat: SVector<T, P>,
    /// The adaptive law's internal state.
    pub law: L,
}

impl<T: Scalar, const N: usize, const P: usize, L: OdeState<Scalar = T>> OdeState
    for IdentifierState<T, N, P, L>
{
    type Scalar = T;
    #[inline]
    fn axpy(&mut self, a: T, x: &Self) {
        OdeState::axpy(&mut self.x_hat, a, &x.x_hat);
        OdeState::axpy(&mut self.theta_hat, a, &x.theta_hat);
        self.law.axpy(a, &x.law);
    }
    #[inline]
    fn assign(&mut self, x: &Self) {
        self.x_hat.assign(&x.x_hat);
        self.theta_hat.assign(&x.theta_hat);
        self.law.assign(&x.law);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.x_hat.all_finite() && self.theta_hat.all_finite() && self.law.all_finite()
    }
    #[inline]
    fn accumulate_error(
        &self,
        y0: &Self,
        y1: &Self,
        tol: &crate::state::Tolerance<T>,
        sum: &mut crate::state::ErrorSum<T>,
    ) {
        self.x_hat.accumulate_error(&y0.x_hat, &y1.x_hat, tol, sum);
        self.theta_hat
            .accumulate_error(&y0.theta_hat, &y1.theta_hat, tol, sum);
        self.law.accumulate_error(&y0.law, &y1.law, tol, sum);
    }
}

/// Where the Lyapunov weight P comes from.
#[derive(Debug, Clone, PartialEq)]
enum Weight<T: Scalar, const N: usize> {
    /// Solve A_mᵀP + PA_m = −Q (3.10).
    FromQ(SMatrix<T, N, N>),
    /// Use P as given; Q = −(A_mᵀP + PA_m) must then be positive definite.
    Direct(SMatrix<T, N, N>),
}

/// The series-parallel identifier (3.3), generalised to ẋ = f₀ + Φθ (theory §2):
///
/// x̂̇ = A_m x̂ + (A(θ̂) − A_m) x + B(θ̂) u + n_s² ε,  ε = x − x̂,  θ̂̇ from the law.
///
/// Built with [`SeriesParallel::builder`]. It can be advanced sample by sample
/// with [`update`](Self::update) (measured x, u; the plant is not simulated), or
/// driven by a [`Simulation`](crate::Simulation).
///
/// ```
/// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
/// let mut id = SeriesParallel::builder(-5.0 * Matrix2::identity(), par, law).build()?;
/// // P solves A_mᵀP + PA_m = −I
/// assert!((id.p() - Matrix2::identity() / 10.0).amax() < 1e-15);
/// let theta = id.update(&mut Rk4, &Vector2::new(1.0, 0.0), &Vector1::new(0.0), 1e-3)?;
/// assert!(theta[0] > 0.0); // Ȧ̂ = Pεxᵀ pulls Â[0][0] up while x̂ lags x
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct SeriesParallel<T, Par, Law, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
    Law: AdaptiveLaw<T, N, M, P>,
{
    a_m: SMatrix<T, N, N>,
    p: SMatrix<T, N, N>,
    q: SMatrix<T, N, N>,
    parameterisation: Par,
    law: Law,
    state: IdentifierState<T, N, P, Law::State>,
    time: T,
}

/// Named-setter builder for [`SeriesParallel`].
///
/// ```
/// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1, Vector4};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
/// let id = SeriesParallel::builder(-Matrix2::identity(), par, law)
///     .p(3.0 * Matrix2::identity())                 // P given directly: Q = 6 I
///     .initial_estimate(Vector4::new(0.0, 1.0, -1.0, -1.0))
///     .build()?;
/// assert_eq!(id.q(), &(6.0 * Matrix2::identity()));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct SeriesParallelBuilder<T, Par, Law, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
{
    a_m: SMatrix<T, N, N>,
    weight: Weight<T, N>,
    parameterisation: Par,
    law: Law,
    theta_hat: SVector<T, P>,
    x_hat: SVector<T, N>,
    _inputs: core::marker::PhantomData<[T; M]>,
}

impl<T, Par, Law, const N: usize, const M: usize, const P: usize>
    SeriesParallelBuilder<T, Par, Law, N, M, P>
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
{
    /// Q = Qᵀ > 0 of (3.10); P is solved from it. The default is Q = I.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?))
    ///     .q(Matrix2::new(4.0, 0.0, 0.0, 8.0))
    ///     .build()?;
    /// // A_m = −2I: P = Q/4
    /// assert!((id.p() - Matrix2::new(1.0, 0.0, 0.0, 2.0)).amax() < 1e-14);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn q(mut self, q: SMatrix<T, N, N>) -> Self {
        self.weight = Weight::FromQ(q);
        self
    }

    /// P = Pᵀ > 0 given directly, as the paper does; Q = −(A_mᵀP + PA_m) must be
    /// positive definite for the Lyapunov certificate to hold, and is checked.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, Error, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
    /// // With a non-normal A_m, a P > 0 need not make Q positive definite.
    /// let a_m = Matrix2::new(-1.0, 10.0, 0.0, -1.0);
    /// let bad = SeriesParallel::builder(a_m, par, law).p(Matrix2::identity()).build();
    /// assert!(matches!(bad, Err(Error::NotPositiveDefinite { .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn p(mut self, p: SMatrix<T, N, N>) -> Self {
        self.weight = Weight::Direct(p);
        self
    }

    /// θ̂(0); zero by default.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let prior = Matrix2::new(0.0, 1.0, -3.0, -0.5);
    /// let id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?))
    ///     .initial_estimate(FullMatrix::<f64, 2, 1, 4>::encode(&prior))
    ///     .build()?;
    /// assert_eq!(id.matrices().0, prior);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn initial_estimate(mut self, theta_hat: SVector<T, P>) -> Self {
        self.theta_hat = theta_hat;
        self
    }

    /// x̂(0); zero by default.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// // Start x̂ at the first measured state, so that ε(0) = 0.
    /// let id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?))
    ///     .initial_state(Vector2::new(0.5, -0.2))
    ///     .build()?;
    /// assert_eq!(id.state().x_hat, Vector2::new(0.5, -0.2));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn initial_state(mut self, x_hat: SVector<T, N>) -> Self {
        self.x_hat = x_hat;
        self
    }

    /// Validates everything and builds the identifier.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, Error, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
    /// let err = SeriesParallel::builder(Matrix2::identity(), par.clone(), law.clone()).build().unwrap_err();
    /// assert!(matches!(err, Error::NotHurwitz { name: "A_m", .. }));
    /// let err = SeriesParallel::builder(-Matrix2::identity(), par, law)
    ///     .initial_estimate(Vector4::new(0.0, f64::NAN, 0.0, 0.0))
    ///     .build()
    ///     .unwrap_err();
    /// assert!(matches!(err, Error::NonFinite { index: 1, .. }));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotHurwitz`] for A_m; [`Error::NotSymmetric`] or
    /// [`Error::NotPositiveDefinite`] for Q, or for P and the Q it implies;
    /// [`Error::NonFinite`] for any non-finite entry. With Q given, every error of
    /// [`solve_lyapunov`]: in particular [`Error::IllConditionedLyapunov`] when
    /// A_m and Q make (3.10) too ill-conditioned for P to be trusted.
    pub fn build(self) -> Result<SeriesParallel<T, Par, Law, N, M, P>, Error> {
        ensure_finite("A_m", &self.a_m)?;
        let (p, q) = match self.weight {
            // The solver checks that A_m is Hurwitz, and that the P it returns is
            // symmetric positive definite and accurate: a P it accepts is itself a
            // proof that A_m is Hurwitz.
            Weight::FromQ(q) => (solve_lyapunov(&self.a_m, &q)?, q),
            Weight::Direct(p) => {
                let hurwitz = ensure_hurwitz("A_m", &self.a_m);
                let certificate = ensure_symmetric_positive_definite("P", &p).and_then(|()| {
                    // V̇ = 2εᵀPε̇ assumes P exactly symmetric; the check allowed 1e-10.
                    let p = p.symmetric_part();
                    let q = -(self.a_m.transpose() * p + p * self.a_m);
                    ensure_symmetric_positive_definite("Q = -(A_mᵀP + PA_m)", &q).map(|()| (p, q))
                });
                // P > 0 with −(A_mᵀP + PA_m) > 0 proves A_m Hurwitz (Lyapunov's
                // theorem), whatever the computed eigenvalues say; without such a
                // certificate an A_m that fails the eigenvalue test is reported first.
                match certificate {
                    Ok(pq) => pq,
                    Err(e) => {
                        hurwitz?;
                        return Err(e);
                    }
                }
            }
        };
        ensure_finite("θ̂(0)", &self.theta_hat)?;
        ensure_finite("x̂(0)", &self.x_hat)?;
        let law_state = self.law.initial_state();
        Ok(SeriesParallel {
            a_m: self.a_m,
            p,
            q,
            parameterisation: self.parameterisation,
            law: self.law,
            state: IdentifierState {
                x_hat: self.x_hat,
                theta_hat: self.theta_hat,
                law: law_state,
            },
            time: T::zero(),
        })
    }
}

impl<T, Par, Law, const N: usize, const M: usize, const P: usize>
    SeriesParallel<T, Par, Law, N, M, P>
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
{
    /// Starts building an identifier with reference model A_m (Hurwitz), the
    /// parameterisation and the adaptive law.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullAB, NormalisedLyapunov, SeriesParallel};
    /// use nalgebra::Matrix3;
    /// // Any parameterisation and any law: here 3 states, 1 input, A and B unknown.
    /// let law = NormalisedLyapunov::new(AdaptationGain::scalar(5.0)?, 0.1)?;
    /// let id = SeriesParallel::builder(-4.0 * Matrix3::identity(), FullAB::<f64, 3, 1, 12>::new(), law).build()?;
    /// assert_eq!(id.estimate().len(), 12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn builder(
        a_m: SMatrix<T, N, N>,
        parameterisation: Par,
        law: Law,
    ) -> SeriesParallelBuilder<T, Par, Law, N, M, P> {
        SeriesParallelBuilder {
            a_m,
            weight: Weight::FromQ(SMatrix::identity()),
            parameterisation,
            law,
            theta_hat: SVector::zeros(),
            x_hat: SVector::zeros(),
            _inputs: core::marker::PhantomData,
        }
    }

    /// The right-hand side of the identifier at measured `x`, `u`, for any state.
    ///
    /// This is the code the simulator, the online update and the property
    /// tests all use: V̇ is checked against exactly these rates.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// let (x, u) = (Vector2::new(1.0, 0.0), Vector1::new(1.0));
    /// let rates = id.rates(&x, &u, id.state());
    /// // θ̂ = 0, x̂ = 0: x̂̇ = A_m x̂ + (Â − A_m)x + Bu = 2x + Bu
    /// assert_eq!(rates.x_hat, Vector2::new(2.0, 1.0));
    /// // θ̂̇ = vec(Pεxᵀ) with P = I/4, ε = x
    /// assert_eq!(rates.theta_hat[0], 0.25);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    // Always inlined: it is the body of every integrator stage, and a call
    // returns the whole state rate through memory.
    #[inline(always)]
    pub fn rates(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        state: &IdentifierState<T, N, P, Law::State>,
    ) -> IdentifierState<T, N, P, Law::State> {
        let eps = x - state.x_hat;
        let n2 = self.law.normalisation(x, u);
        // A_m x̂ + (A(θ̂) − A_m)x + B(θ̂)u = f₀ + Φθ̂ − A_m ε; the normalised law adds n_s² ε.
        let mut x_hat_dot = self.parameterisation.known(x, u)
            + self.parameterisation.apply(x, u, &state.theta_hat)
            - self.a_m * eps;
        if n2 != T::zero() {
            x_hat_dot.axpy(n2, &eps, T::one());
        }
        let signals = Signals {
            x,
            u,
            eps: &eps,
            p: &self.p,
            theta_hat: &state.theta_hat,
            parameterisation: &self.parameterisation,
        };
        let (theta_hat_dot, law_dot) = self.law.rates(&signals, &state.law);
        IdentifierState {
            x_hat: x_hat_dot,
            theta_hat: theta_hat_dot,
            law: law_dot,
        }
    }

    /// Advances the identifier by one sample of length `dt` from the measured
    /// `x` and `u`, held constant over the sample (zero-order hold), and returns
    /// the new estimate θ̂. The plant is not simulated.
    ///
    /// Holding x over the sample biases the estimate by O(dt·|ẋ|/|x|); when the
    /// next sample is at hand, [`update_interpolated`](Self::update_interpolated)
    /// removes that bias to O(dt²).
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, Error, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let mut id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// id.update(&mut Rk4, &Vector2::new(1.0, 0.0), &Vector1::new(0.0), 0.01)?;
    /// let kept = *id.state();
    /// // A bad sample or step is an error and leaves the state as it was.
    /// assert!(matches!(id.update(&mut Rk4, &Vector2::new(f64::INFINITY, 0.0), &Vector1::new(0.0), 0.01), Err(Error::NonFinite { .. })));
    /// assert!(matches!(id.update(&mut Rk4, &Vector2::new(1.0, 0.0), &Vector1::new(0.0), -0.01), Err(Error::NotPositive { .. })));
    /// assert_eq!(id.state(), &kept);
    /// assert!((id.time() - 0.01).abs() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite `x` or `u`, [`Error::NotPositive`]
    /// for a bad `dt`, [`Error::Diverged`] if the step produced a non-finite
    /// state, and [`Error::LostDefiniteness`] if it broke an invariant of the
    /// law's state (a least-squares covariance no longer positive definite). On
    /// any error the identifier's state is left as it was.
    pub fn update<I: Integrator<T>>(
        &mut self,
        integrator: &mut I,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        dt: T,
    ) -> Result<&SVector<T, P>, Error> {
        ensure_finite("x", x)?;
        ensure_finite("u", u)?;
        self.advance(integrator, dt, |_| (*x, *u))
    }

    /// Advances the identifier over one sample interval from `(x₀, u₀)` at its
    /// current time to `(x₁, u₁)` a time `dt` later, with x and u interpolated
    /// linearly in between (first-order hold), and returns the new estimate θ̂.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
    /// let mut id = SeriesParallel::builder(-Matrix2::identity(), par, law).build()?;
    /// let (x0, x1, u) = (Vector2::new(0.0, 0.0), Vector2::new(0.1, 0.0), Vector1::new(0.0));
    /// id.update_interpolated(&mut Rk4, (&x0, &u), (&x1, &u), 0.1)?;
    /// assert!((id.time() - 0.1).abs() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As for [`update`](Self::update).
    pub fn update_interpolated<I: Integrator<T>>(
        &mut self,
        integrator: &mut I,
        start: (&SVector<T, N>, &SVector<T, M>),
        end: (&SVector<T, N>, &SVector<T, M>),
        dt: T,
    ) -> Result<&SVector<T, P>, Error> {
        ensure_finite("x₀", start.0)?;
        ensure_finite("u₀", start.1)?;
        ensure_finite("x₁", end.0)?;
        ensure_finite("u₁", end.1)?;
        let (x0, u0) = (*start.0, *start.1);
        let (dx, du) = (end.0 - x0, end.1 - u0);
        self.advance(integrator, dt, |s| (x0 + dx * s, u0 + du * s))
    }

    /// One integrator step of length `dt` with `hold(s)` giving (x, u) at the
    /// fraction `s ∈ [0, 1]` of the step. The state is replaced only on success.
    fn advance<I: Integrator<T>>(
        &mut self,
        integrator: &mut I,
        dt: T,
        hold: impl Fn(T) -> (SVector<T, N>, SVector<T, M>),
    ) -> Result<&SVector<T, P>, Error> {
        ensure_positive("dt", dt)?;
        let t0 = self.time;
        let next = integrator.step(
            &mut |t, s: &_| {
                let (x, u) = hold((t - t0) / dt);
                self.rates(&x, &u, s)
            },
            t0,
            &self.state,
            dt,
        );
        if !next.all_finite() {
            return Err(Error::Diverged {
                name: "identifier state",
                time: crate::scalar::to_f64(t0),
            });
        }
        let mut next = next;
        self.law.condition_state(&mut next.law);
        self.law.check_state(&next.law, crate::scalar::to_f64(t0))?;
        self.state = next;
        self.time += dt;
        Ok(&self.state.theta_hat)
    }

    /// The current state (x̂, θ̂, law state).
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// assert_eq!((id.state().x_hat, id.state().theta_hat), (Vector2::zeros(), Vector4::zeros()));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn state(&self) -> &IdentifierState<T, N, P, Law::State> {
        &self.state
    }

    /// Replaces the state, e.g. to restart from a stored estimate.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let mut id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// id.update(&mut Rk4, &Vector2::new(1.0, 0.5), &Vector1::new(0.0), 0.1)?;
    /// let saved = *id.state(); // e.g. stored before a power cycle
    /// let mut restarted = id.clone();
    /// restarted.set_state(saved)?;
    /// assert_eq!(restarted.estimate(), id.estimate());
    /// let mut broken = saved;
    /// broken.theta_hat[2] = f64::NAN;
    /// assert!(restarted.set_state(broken).is_err());
    /// assert_eq!(restarted.state(), &saved);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] if the new state has a non-finite entry; the state is
    /// then left unchanged.
    pub fn set_state(&mut self, state: IdentifierState<T, N, P, Law::State>) -> Result<(), Error> {
        if !state.all_finite() {
            ensure_finite("x̂", &state.x_hat)?;
            ensure_finite("θ̂", &state.theta_hat)?;
            return Err(Error::NonFinite {
                name: "law state",
                index: 0,
            });
        }
        self.state = state;
        Ok(())
    }

    /// The current parameter estimate θ̂.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?))
    ///     .initial_estimate(Vector4::new(0.0, 1.0, -2.0, -0.1))
    ///     .build()?;
    /// assert_eq!(id.estimate(), &Vector4::new(0.0, 1.0, -2.0, -0.1));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn estimate(&self) -> &SVector<T, P> {
        &self.state.theta_hat
    }

    /// The current estimates Â = A(θ̂) and B̂ = B(θ̂).
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullAB, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.1), Matrix2x1::new(0.0, 2.0));
    /// let id = SeriesParallel::builder(-Matrix2::identity(), FullAB::<f64, 2, 1, 6>::new(), Lyapunov::new(AdaptationGain::scalar(1.0)?))
    ///     .initial_estimate(FullAB::<f64, 2, 1, 6>::encode(&a, &b))
    ///     .build()?;
    /// assert_eq!(id.matrices(), (a, b));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn matrices(&self) -> (SMatrix<T, N, N>, SMatrix<T, N, M>) {
        self.parameterisation.matrices(&self.state.theta_hat)
    }

    /// The time advanced by [`update`](Self::update) so far.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let mut id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// for _ in 0..4 {
    ///     id.update(&mut Rk4, &Vector2::new(1.0, 0.0), &Vector1::new(0.0), 0.25)?;
    /// }
    /// assert_eq!(id.time(), 1.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn time(&self) -> T {
        self.time
    }

    /// The reference model A_m.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-3.0 * Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// assert_eq!(id.a_m(), &(-3.0 * Matrix2::identity()));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn a_m(&self) -> &SMatrix<T, N, N> {
        &self.a_m
    }

    /// The Lyapunov weight P.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// // Q = I and A_m = −I: P = I/2 solves A_mᵀP + PA_m = −Q
    /// assert!((id.p() - Matrix2::identity() * 0.5).amax() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn p(&self) -> &SMatrix<T, N, N> {
        &self.p
    }

    /// Q = −(A_mᵀP + PA_m).
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-5.0 * Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?))
    ///     .p(2.0 * Matrix2::identity())
    ///     .build()?;
    /// assert_eq!(id.q(), &(20.0 * Matrix2::identity())); // −(A_mᵀP + PA_m)
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn q(&self) -> &SMatrix<T, N, N> {
        &self.q
    }

    /// The parameterisation.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let b = Matrix2x1::new(0.0, 1.0);
    /// let id = SeriesParallel::builder(-Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// assert_eq!(id.parameterisation().b(), &b);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn parameterisation(&self) -> &Par {
        &self.parameterisation
    }

    /// The adaptive law.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(3.0)?)).build()?;
    /// assert_eq!(id.law().gain(), &AdaptationGain::Scalar(3.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn law(&self) -> &Law {
        &self.law
    }

    /// V at the given state, for true parameters θ and measured x, if the law has
    /// a Lyapunov function.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(2.0)?)).build()?;
    /// let theta = Vector4::new(0.0, 1.0, -4.0, 0.0);
    /// // ε = x − x̂ = (1, 0), θ̃ = −θ: V = εᵀPε + θ̃ᵀΓ⁻¹θ̃ = 0.5 + 17/2
    /// let v = id.lyapunov_at(&Vector2::new(1.0, 0.0), id.state(), &theta).expect("the law has a V");
    /// assert!((v - 9.0).abs() < 1e-14);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn lyapunov_at(
        &self,
        x: &SVector<T, N>,
        state: &IdentifierState<T, N, P, Law::State>,
        theta: &SVector<T, P>,
    ) -> Option<T> {
        let eps = x - state.x_hat;
        self.law
            .lyapunov(&self.p, &eps, &(state.theta_hat - theta), &state.law)
    }
}
