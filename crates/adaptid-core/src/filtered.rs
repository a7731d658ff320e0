//! Laws on the filtered linear parametric model (theory §3): the normalised
//! gradient and least squares (pure, with bounded forgetting, with covariance
//! resetting).
//!
//! Filtering ẋ = f₀ + Φθ by 1/(s + λ) gives, with the filter states
//! ξ̇ = −λξ + x and η̇ = −λη + u (zero at t = 0),
//!
//! z = x − λξ − A₀ξ − B₀η = Φ_f θ,   Φ_f = Φ(ξ, η),
//!
//! exactly when x(0) = 0 (otherwise up to a term decaying like e^{−λt}). Both
//! laws drive θ̂ with the prediction error e = z − Φ_f θ̂, normalised by
//! m² = 1 + α·tr(Φ_fᵀΦ_f). They carry ξ, η (and least squares its covariance Γ)
//! in the law state; they do not use ε, and the identifier's x̂ runs along
//! unused.

use nalgebra::{Const, DefaultAllocator, Dim, OMatrix, OVector, U1};

use crate::dims::{Shapes, Square};

use crate::check::{ensure_finite, ensure_positive, ensure_symmetric_positive_definite};
use crate::law::AdaptationGain;
use crate::law::{CertificatePoint, Signals};
use crate::{AdaptiveLaw, Error, LyapunovCertificate, OdeState, Parameterisation, Scalar};

/// The filter states ξ = x/(s + λ) and η = u/(s + λ) of theory §3.
///
/// ```
/// use adaptid_core::{filtered::FilterState, OdeState};
/// use nalgebra::{Vector1, Vector2};
/// let mut f = FilterState { xi: Vector2::new(1.0, 0.0), eta: Vector1::new(0.0) };
/// f.axpy(2.0, &FilterState { xi: Vector2::new(0.0, 1.0), eta: Vector1::new(1.0) });
/// assert_eq!((f.xi, f.eta), (Vector2::new(1.0, 2.0), Vector1::new(2.0)));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FilterState<T: Scalar, N: Dim, M: Dim>
where
    DefaultAllocator: Shapes<N, M, N>,
{
    /// ξ, the filtered state.
    pub xi: OVector<T, N>,
    /// η, the filtered input.
    pub eta: OVector<T, M>,
}

/// A static-size filter state is a plain value.
impl<T: Scalar, const N: usize, const M: usize> Copy for FilterState<T, Const<N>, Const<M>> {}

impl<T: Scalar, const N: usize, const M: usize> Default for FilterState<T, Const<N>, Const<M>> {
    fn default() -> Self {
        Self::zeros(Const, Const)
    }
}

impl<T: Scalar, N: Dim, M: Dim> FilterState<T, N, M>
where
    DefaultAllocator: Shapes<N, M, N>,
{
    /// Both filters at zero, for `n` states and `m` inputs (any size; the
    /// static sizes also have `Default`).
    ///
    /// ```
    /// use adaptid_core::filtered::FilterState;
    /// use nalgebra::Dyn;
    /// let f = FilterState::<f64, Dyn, Dyn>::zeros(Dyn(3), Dyn(2));
    /// assert_eq!((f.xi.len(), f.eta.len()), (3, 2));
    /// ```
    pub fn zeros(n: N, m: M) -> Self {
        Self {
            xi: OVector::zeros_generic(n, U1),
            eta: OVector::zeros_generic(m, U1),
        }
    }
}

impl<T: Scalar, N: Dim, M: Dim> OdeState for FilterState<T, N, M>
where
    DefaultAllocator: Shapes<N, M, N>,
{
    type Scalar = T;
    #[inline]
    fn axpy(&mut self, a: T, x: &Self) {
        OdeState::axpy(&mut self.xi, a, &x.xi);
        OdeState::axpy(&mut self.eta, a, &x.eta);
    }
    #[inline]
    fn assign(&mut self, x: &Self) {
        self.xi.assign(&x.xi);
        self.eta.assign(&x.eta);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.xi.all_finite() && self.eta.all_finite()
    }
    #[inline]
    fn component_count(&self) -> Option<usize> {
        Some(
            OdeState::component_count(&self.xi).unwrap_or(0)
                + OdeState::component_count(&self.eta).unwrap_or(0),
        )
    }
    #[inline]
    fn size_mismatch(&self, like: &Self) -> Option<(usize, usize)> {
        OdeState::size_mismatch(&self.xi, &like.xi)
            .or_else(|| OdeState::size_mismatch(&self.eta, &like.eta))
    }
    #[inline]
    fn write_components(&self, out: &mut [T]) {
        let mut at = 0;
        let n = OdeState::component_count(&self.xi).unwrap_or(0);
        self.xi.write_components(&mut out[at..at + n]);
        at += n;
        let n = OdeState::component_count(&self.eta).unwrap_or(0);
        self.eta.write_components(&mut out[at..at + n]);
    }
    #[inline]
    fn read_components(&mut self, src: &[T]) {
        let mut at = 0;
        let n = OdeState::component_count(&self.xi).unwrap_or(0);
        self.xi.read_components(&src[at..at + n]);
        at += n;
        let n = OdeState::component_count(&self.eta).unwrap_or(0);
        self.eta.read_components(&src[at..at + n]);
    }
}

/// The filter and the signals derived from it at one instant.
///
/// ```
/// use adaptid_core::filtered::{FilterState, Filtered};
/// use adaptid_core::FullMatrix;
/// use nalgebra::{Matrix2x1, Vector1, Vector2, Vector4};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let filter = FilterState { xi: Vector2::new(1.0, 0.0), eta: Vector1::new(0.0) };
/// let f = Filtered::new(&par, 2.0, 0.5, &filter, &Vector2::new(2.0, 0.0), &Vector4::zeros());
/// assert_eq!(f.z, Vector2::new(0.0, 0.0)); // x − λξ − B₀η
/// assert_eq!(f.m2, 1.0 + 0.5 * 2.0);       // tr(Φ_fᵀΦ_f) = N|ξ|² for the full matrix
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Filtered<T: Scalar, N: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, N, P>,
{
    /// z = x − λξ − A₀ξ − B₀η.
    pub z: OVector<T, N>,
    /// Φ_f = Φ(ξ, η).
    pub phi: OMatrix<T, N, P>,
    /// e = z − Φ_f θ̂.
    pub e: OVector<T, N>,
    /// m² = 1 + α·tr(Φ_fᵀΦ_f).
    pub m2: T,
}

/// Static-size filtered signals are a plain value.
impl<T: Scalar, const N: usize, const P: usize> Copy for Filtered<T, Const<N>, Const<P>> {}

impl<T: Scalar, N: Dim, P: Dim> Filtered<T, N, P>
where
    DefaultAllocator: Shapes<N, N, P>,
{
    /// The filtered signals for filter pole λ, normalisation α, filter state,
    /// measured x and estimate θ̂.
    ///
    /// ```
    /// use adaptid_core::filtered::{FilterState, Filtered};
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// // On the ideal model x = (λI + A)ξ + Bη the prediction error at θ̂ = θ is zero.
    /// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(b)?;
    /// let filter = FilterState { xi: Vector2::new(0.3, -0.1), eta: Vector1::new(0.2) };
    /// let x = (2.0 * Matrix2::identity() + a) * filter.xi + b * filter.eta;
    /// let f = Filtered::new(&par, 2.0, 0.1, &filter, &x, &FullMatrix::<f64, 2, 1, 4>::encode(&a));
    /// assert!(f.e.amax() < 1e-15);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn new<M: Dim, Par: Parameterisation<T, N, M, P>>(
        parameterisation: &Par,
        lambda: T,
        alpha: T,
        filter: &FilterState<T, N, M>,
        x: &OVector<T, N>,
        theta_hat: &OVector<T, P>,
    ) -> Self
    where
        DefaultAllocator: Shapes<N, M, P>,
    {
        let z = x - &filter.xi * lambda - parameterisation.known(&filter.xi, &filter.eta);
        let phi = parameterisation.regressor(&filter.xi, &filter.eta);
        // e = z − Φ_f θ̂, the product by the slice kernel (nalgebra's own at
        // run-time sizes is a strided loop that costs more than its sums).
        let mut e = z.clone();
        crate::linalg::mat_vec_into(e.as_mut_slice(), phi.as_slice(), theta_hat.as_slice());
        e.zip_apply(&z, |v, z| *v = z - *v);
        let m2 = T::one() + alpha * phi.norm_squared();
        Self { z, phi, e, m2 }
    }

    /// |e|/m, the normalised prediction error (used by e-modification and the dead zone).
    ///
    /// ```
    /// use adaptid_core::filtered::{FilterState, Filtered};
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::{Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let filter = FilterState { xi: Vector2::new(1.0, 0.0), eta: Vector1::new(0.0) };
    /// let f = Filtered::new(&par, 1.0, 1.5, &filter, &Vector2::new(4.0, 0.0), &Vector4::zeros());
    /// // e = z = x − λξ = (3, 0), m² = 1 + 1.5·2|ξ|² = 4: |e|/m = 3/2
    /// assert_eq!(f.normalised_error(), 1.5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn normalised_error(&self) -> T {
        self.e.norm() / self.m2.sqrt()
    }
}

/// ξ̇ = x − λξ and η̇ = u − λη as a new state ([`filter_rates_into`]).
fn filter_rates<T: Scalar, N: Dim, M: Dim>(
    lambda: T,
    f: &FilterState<T, N, M>,
    x: &OVector<T, N>,
    u: &OVector<T, M>,
) -> FilterState<T, N, M>
where
    DefaultAllocator: Shapes<N, M, N>,
{
    let mut out = f.clone();
    filter_rates_into(lambda, f, x, u, &mut out);
    out
}

/// ξ̇ = x − λξ and η̇ = u − λη into `out`.
fn filter_rates_into<T: Scalar, N: Dim, M: Dim>(
    lambda: T,
    f: &FilterState<T, N, M>,
    x: &OVector<T, N>,
    u: &OVector<T, M>,
    out: &mut FilterState<T, N, M>,
) where
    DefaultAllocator: Shapes<N, M, N>,
{
    let rate = |out: &mut [T], v: &[T], w: &[T]| {
        assert!(out.len() == v.len() && w.len() == v.len(), "filter sizes");
        for ((o, &v), &w) in out.iter_mut().zip(v).zip(w) {
            *o = v - w * lambda;
        }
    };
    rate(out.xi.as_mut_slice(), x.as_slice(), f.xi.as_slice());
    rate(out.eta.as_mut_slice(), u.as_slice(), f.eta.as_slice());
}

/// The least-squares rates on column-major slices (theory §3): with Γ
/// (p × p), Φ_f (n × p), e and m², G = ΓΦ_fᵀ into `g` (p × n), θ̂̇ = G e/m²
/// into `theta_dot` and Γ̇ = −GGᵀ/m² (+ βΓ while forgetting is active) into
/// `gamma_dot`.
///
/// Column i of G is Σₖ Γ[:, k]·Φ_f[i, k] in k's order over the k where
/// Φ_f[i, k] ≠ 0: the full-matrix forms have n nonzeros of p in a row, so
/// this is p·n products a column, not p². Each entry of Γ̇ is
/// Σᵢ G[r, i]·G[c, i] in i's order (zero terms skipped).
fn least_squares_rates<T: Scalar>(
    gamma: &[T],
    (phi, e, m2): (&[T], &[T], T),
    forgetting: Option<T>,
    g: &mut [T],
    theta_dot: &mut [T],
    gamma_dot: &mut [T],
) {
    let (n, p) = (e.len(), theta_dot.len());
    assert!(
        gamma.len() == p * p && phi.len() == n * p && g.len() == p * n && gamma_dot.len() == p * p,
        "least-squares shapes"
    );
    let width = p.max(1);
    g.fill(T::zero());
    for (gamma_k, phi_k) in gamma.chunks_exact(width).zip(phi.chunks_exact(n.max(1))) {
        // Φ_f's column k holds Φ_f[i, k] for every i.
        for (column, &phi_ik) in g.chunks_exact_mut(width).zip(phi_k) {
            if phi_ik == T::zero() {
                continue;
            }
            for (o, &v) in column.iter_mut().zip(gamma_k) {
                *o += v * phi_ik;
            }
        }
    }
    crate::linalg::mat_vec_into(theta_dot, g, e);
    theta_dot.iter_mut().for_each(|v| *v /= m2);
    // Whole columns: entry (r, c) and (c, r) are the same products summed in
    // the same order, so Γ̇ comes out exactly symmetric, and each column is
    // n contiguous axpys.
    for (c, (column, gamma_c)) in gamma_dot
        .chunks_exact_mut(width)
        .zip(gamma.chunks_exact(width))
        .enumerate()
    {
        column.fill(T::zero());
        for g_i in g.chunks_exact(width) {
            let g_ci = g_i[c];
            if g_ci == T::zero() {
                continue;
            }
            for (o, &v) in column.iter_mut().zip(g_i) {
                *o += v * g_ci;
            }
        }
        match forgetting {
            Some(beta) => column
                .iter_mut()
                .zip(gamma_c)
                .for_each(|(o, &v)| *o = -*o / m2 + v * beta),
            None => column.iter_mut().for_each(|o| *o = -*o / m2),
        }
    }
}

/// Whether the symmetric `m` is positive definite (a Cholesky factorisation
/// of a copy succeeds).
fn positive_definite<T: Scalar, P: Dim>(m: &OMatrix<T, P, P>) -> bool
where
    DefaultAllocator: Square<P>,
{
    m.clone().cholesky().is_some()
}

/// Whether `m` equals its transpose entry for entry.
fn exactly_symmetric<T: Scalar, P: Dim>(m: &OMatrix<T, P, P>) -> bool
where
    DefaultAllocator: Square<P>,
{
    let p = m.nrows();
    let entries = m.as_slice();
    entries
        .chunks_exact(p.max(1))
        .enumerate()
        .all(|(c, column)| (0..c).all(|r| column[r] == entries[r * p + c]))
}

/// Checks λ > 0 and α > 0.
fn check_filter<T: Scalar>(lambda: T, alpha: T) -> Result<(), Error> {
    ensure_positive("λ", lambda)?;
    ensure_positive("α", alpha)
}

/// The normalised gradient law on the filtered model (theory §3):
/// θ̂̇ = Γ Φ_fᵀ e / m².
///
/// With z = Φ_f θ, V = θ̃ᵀΓ⁻¹θ̃/2 and V̇ = −|Φ_f θ̃|²/m² ≤ 0.
///
/// ```
/// use adaptid_core::NormalisedGradient;
/// use adaptid_core::AdaptationGain;
/// let law = NormalisedGradient::<f64, 4>::new(AdaptationGain::scalar(10.0)?, 5.0, 0.01)?;
/// assert_eq!((law.lambda(), law.alpha()), (5.0, 0.01));
/// assert!(NormalisedGradient::<f64, 4>::new(AdaptationGain::scalar(10.0)?, 0.0, 0.01).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct NormalisedGradient<T: Scalar, P: Dim>
where
    DefaultAllocator: Square<P>,
{
    gain: AdaptationGain<T, P>,
    /// ‖Γ‖₂ bound, computed once for the step guard.
    gain_bound: T,
    lambda: T,
    alpha: T,
}

impl<T: Scalar, P: Dim> NormalisedGradient<T, P>
where
    DefaultAllocator: Square<P>,
{
    /// The law with gain Γ, filter pole λ > 0 and normalisation weight α > 0.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, LinearPlant, NormalisedGradient, PerChannel};
    /// use adaptid_core::{SeriesParallel, Simulation, Sinusoid, SumOfSinusoids};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// let law = NormalisedGradient::new(AdaptationGain::scalar(50.0)?, 2.0, 0.01)?;
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, law).build()?;
    /// let u = PerChannel([SumOfSinusoids([Sinusoid::new(2.0, 1.0), Sinusoid::new(2.0, 3.0)])]);
    /// let out = Simulation::new(LinearPlant::new(a, b)?, u, id).dt(1e-2).t_end(200.0).record_every(10.0).run()?;
    /// assert!((out.identifier.matrices().0 - a).amax() < 1e-3);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a λ or α that is not finite and positive.
    pub fn new(gain: AdaptationGain<T, P>, lambda: T, alpha: T) -> Result<Self, Error> {
        check_filter(lambda, alpha)?;
        Ok(Self {
            gain_bound: gain.bound(),
            gain,
            lambda,
            alpha,
        })
    }

    /// The adaptation gain Γ.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, NormalisedGradient};
    /// let law = NormalisedGradient::<f64, 4>::new(AdaptationGain::scalar(3.0)?, 5.0, 0.01)?;
    /// assert_eq!(law.gain(), &AdaptationGain::Scalar(3.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn gain(&self) -> &AdaptationGain<T, P> {
        &self.gain
    }

    /// The filter pole λ.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, NormalisedGradient};
    /// assert_eq!(NormalisedGradient::<f64, 4>::new(AdaptationGain::scalar(1.0)?, 5.0, 0.01)?.lambda(), 5.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn lambda(&self) -> T {
        self.lambda
    }

    /// The normalisation weight α.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, NormalisedGradient};
    /// assert_eq!(NormalisedGradient::<f64, 4>::new(AdaptationGain::scalar(1.0)?, 5.0, 0.01)?.alpha(), 0.01);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn alpha(&self) -> T {
        self.alpha
    }

    /// The filtered signals at a filter state, measured x and estimate θ̂.
    ///
    /// ```
    /// use adaptid_core::filtered::FilterState;
    /// use adaptid_core::NormalisedGradient;
    /// use adaptid_core::{AdaptationGain, FullMatrix};
    /// use nalgebra::{Matrix2x1, Vector1, Vector2, Vector4};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = NormalisedGradient::new(AdaptationGain::scalar(1.0)?, 2.0, 0.5)?;
    /// let filter = FilterState { xi: Vector2::new(1.0, 0.0), eta: Vector1::new(0.0) };
    /// let f = law.filtered(&par, &filter, &Vector2::new(2.0, 0.0), &Vector4::zeros());
    /// assert_eq!((f.z, f.m2), (Vector2::zeros(), 2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn filtered<N: Dim, M: Dim, Par: Parameterisation<T, N, M, P>>(
        &self,
        parameterisation: &Par,
        filter: &FilterState<T, N, M>,
        x: &OVector<T, N>,
        theta_hat: &OVector<T, P>,
    ) -> Filtered<T, N, P>
    where
        DefaultAllocator: Shapes<N, M, P>,
    {
        Filtered::<T, N, P>::new::<M, Par>(
            parameterisation,
            self.lambda,
            self.alpha,
            filter,
            x,
            theta_hat,
        )
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> AdaptiveLaw<T, N, M, P> for NormalisedGradient<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    type State = FilterState<T, N, M>;

    fn check_shape(&self, (_, _, p): (N, M, P)) -> Result<(), Error> {
        self.gain.check_len(p.value())
    }

    fn initial_state(&self, (n, m, _): (N, M, P)) -> Self::State {
        FilterState::zeros(n, m)
    }

    #[inline]
    fn rates<Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
    ) -> (OVector<T, P>, Self::State) {
        let f = self.filtered(s.parameterisation, state, s.x, s.theta_hat);
        let theta_dot = self.gain.apply(&(f.phi.tr_mul(&f.e) / f.m2));
        (theta_dot, filter_rates(self.lambda, state, s.x, s.u))
    }

    /// max(λ, ‖Γ‖·‖Φ_f‖²/m²): the filter pole, or the θ̂ block −ΓΦ_fᵀΦ_f/m².
    #[inline]
    fn stiffness<Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        _p_norm: T,
        state: &Self::State,
    ) -> T {
        let rate = filtered_rate(
            crate::law::regressor_gain_bound(
                &self.gain,
                self.gain_bound,
                s.parameterisation,
                &state.xi,
                &state.eta,
            ),
            self.alpha,
            s.parameterisation,
            state,
        );
        let fastest = if rate > self.lambda {
            rate
        } else {
            self.lambda
        };
        fastest * fastest
    }

    /// V = θ̃ᵀΓ⁻¹θ̃/2 (independent of ε and of the filter).
    fn lyapunov(
        &self,
        _p: &OMatrix<T, N, N>,
        _eps: &OVector<T, N>,
        theta_tilde: &OVector<T, P>,
        _state: &Self::State,
    ) -> Option<T> {
        let half: T = crate::scalar::constant(0.5);
        Some(half * theta_tilde.dot(&self.gain.apply_inverse(theta_tilde)))
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> LyapunovCertificate<T, N, M, P> for NormalisedGradient<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// V̇ = θ̃ᵀΓ⁻¹θ̂̇.
    fn lyapunov_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, Self::State, Par>,
        _eps_dot: &OVector<T, N>,
        theta_hat_dot: &OVector<T, P>,
        _state_dot: &Self::State,
    ) -> T {
        at.theta_tilde.dot(&self.gain.apply_inverse(theta_hat_dot))
    }

    /// −|Φ_f θ̃|²/m², for the ideal z = Φ_f θ (theory §3).
    fn certified_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, Self::State, Par>,
    ) -> T {
        let phi = at.parameterisation.regressor(&at.state.xi, &at.state.eta);
        let m2 = T::one() + self.alpha * phi.norm_squared();
        -(phi * at.theta_tilde).norm_squared() / m2
    }
}

/// The state of [`LeastSquares`]: the filters and the covariance Γ.
///
/// ```
/// use adaptid_core::filtered::{FilterState, LeastSquaresState};
/// use adaptid_core::OdeState;
/// use nalgebra::{Matrix2, Vector1, Vector2};
/// let mut s = LeastSquaresState::<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<2>> { filter: FilterState::default(), gamma: Matrix2::identity() };
/// s.axpy(-0.5, &s.clone());
/// assert_eq!(s.gamma, 0.5 * Matrix2::identity());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LeastSquaresState<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// ξ and η.
    pub filter: FilterState<T, N, M>,
    /// The covariance Γ = Γᵀ > 0.
    pub gamma: OMatrix<T, P, P>,
}

/// A static-size least-squares state is a plain value.
impl<T: Scalar, const N: usize, const M: usize, const P: usize> Copy
    for LeastSquaresState<T, Const<N>, Const<M>, Const<P>>
{
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> OdeState for LeastSquaresState<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    type Scalar = T;
    #[inline]
    fn axpy(&mut self, a: T, x: &Self) {
        self.filter.axpy(a, &x.filter);
        OdeState::axpy(&mut self.gamma, a, &x.gamma);
    }
    #[inline]
    fn assign(&mut self, x: &Self) {
        self.filter.assign(&x.filter);
        self.gamma.assign(&x.gamma);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.filter.all_finite() && self.gamma.all_finite()
    }
    #[inline]
    fn component_count(&self) -> Option<usize> {
        Some(
            OdeState::component_count(&self.filter).unwrap_or(0)
                + OdeState::component_count(&self.gamma).unwrap_or(0),
        )
    }
    #[inline]
    fn size_mismatch(&self, like: &Self) -> Option<(usize, usize)> {
        self.filter
            .size_mismatch(&like.filter)
            .or_else(|| OdeState::size_mismatch(&self.gamma, &like.gamma))
    }
    #[inline]
    fn write_components(&self, out: &mut [T]) {
        let mut at = 0;
        let n = OdeState::component_count(&self.filter).unwrap_or(0);
        self.filter.write_components(&mut out[at..at + n]);
        at += n;
        let n = OdeState::component_count(&self.gamma).unwrap_or(0);
        self.gamma.write_components(&mut out[at..at + n]);
    }
    #[inline]
    fn read_components(&mut self, src: &[T]) {
        let mut at = 0;
        let n = OdeState::component_count(&self.filter).unwrap_or(0);
        self.filter.read_components(&src[at..at + n]);
        at += n;
        let n = OdeState::component_count(&self.gamma).unwrap_or(0);
        self.gamma.read_components(&src[at..at + n]);
    }
}

/// Forgetting for least squares: Γ̇ += βΓ while tr Γ < R₀.
///
/// tr Γ ≥ ‖Γ‖₂ for Γ = Γᵀ > 0, so stopping the forgetting at tr Γ = R₀ keeps
/// ‖Γ‖₂ ≤ R₀ (up to one step's growth): the bound that keeps the gain finite
/// when the regressor is not exciting (theory §3).
///
/// ```
/// use adaptid_core::filtered::Forgetting;
/// let f = Forgetting::new(0.5, 1e3)?;
/// assert_eq!((f.beta(), f.bound()), (0.5, 1e3));
/// assert!(Forgetting::new(-0.5, 1e3).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forgetting<T> {
    beta: T,
    bound: T,
}

impl<T: Scalar> Forgetting<T> {
    /// Forgetting factor β > 0, upper bound R₀ > 0 on tr Γ.
    ///
    /// ```
    /// use adaptid_core::{Forgetting, LeastSquares};
    /// use nalgebra::Matrix3;
    /// // Forget with time constant 1/β = 2, never letting tr Γ exceed 10⁴.
    /// let ls = LeastSquares::new(1e2 * Matrix3::identity(), 5.0, 0.01)?.with_forgetting(Forgetting::new(0.5, 1e4)?);
    /// assert_eq!(ls.forgetting().map(|f| f.bound()), Some(1e4));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a β or R₀ that is not finite and positive.
    pub fn new(beta: T, bound: T) -> Result<Self, Error> {
        ensure_positive("β", beta)?;
        ensure_positive("R₀", bound)?;
        Ok(Self { beta, bound })
    }

    /// β.
    ///
    /// ```
    /// use adaptid_core::Forgetting;
    /// assert_eq!(Forgetting::new(0.25, 1e3)?.beta(), 0.25);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn beta(&self) -> T {
        self.beta
    }

    /// R₀.
    ///
    /// ```
    /// use adaptid_core::Forgetting;
    /// assert_eq!(Forgetting::new(0.25, 1e3)?.bound(), 1e3);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn bound(&self) -> T {
        self.bound
    }

    /// Whether forgetting is active at Γ: tr Γ < R₀.
    ///
    /// ```
    /// use adaptid_core::filtered::Forgetting;
    /// use nalgebra::Matrix2;
    /// let f = Forgetting::new(0.1, 10.0)?;
    /// assert!(f.active(&(4.0 * Matrix2::identity())));   // tr Γ = 8 < 10
    /// assert!(!f.active(&(5.0 * Matrix2::identity())));  // tr Γ = 10
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn active<P: Dim>(&self, gamma: &OMatrix<T, P, P>) -> bool
    where
        DefaultAllocator: Square<P>,
    {
        gamma.trace() < self.bound
    }
}

/// Least squares on the filtered model (theory §3):
/// θ̂̇ = Γ Φ_fᵀ e / m²,  Γ̇ = −Γ Φ_fᵀ Φ_f Γ / m²  (+ βΓ with [`Forgetting`]).
///
/// With z = Φ_f θ, V = θ̃ᵀΓ⁻¹θ̃ and V̇ = −|Φ_f θ̃|²/m² (− βV while forgetting
/// is active). Covariance resetting (Γ ← Γ₀ when λ_min(Γ) < ρ₀) is a discrete
/// event, applied by the law's [`after_step`](AdaptiveLaw::after_step) hook
/// after every step of the online update and of the simulator.
///
/// ```
/// use adaptid_core::filtered::Forgetting;
/// use adaptid_core::LeastSquares;
/// use nalgebra::Matrix2;
/// let ls = LeastSquares::new(1e3 * Matrix2::identity(), 5.0, 0.01)?
///     .with_forgetting(Forgetting::new(0.1, 1e4)?)
///     .with_resetting(1e-3)?;
/// assert_eq!(ls.resetting(), Some(1e-3));
/// assert!(LeastSquares::new(-Matrix2::<f64>::identity(), 5.0, 0.01).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LeastSquares<T: Scalar, P: Dim>
where
    DefaultAllocator: Square<P>,
{
    gamma0: OMatrix<T, P, P>,
    lambda: T,
    alpha: T,
    forgetting: Option<Forgetting<T>>,
    reset_below: Option<T>,
}

impl<T: Scalar, P: Dim> LeastSquares<T, P>
where
    DefaultAllocator: Square<P>,
{
    /// Pure least squares with Γ(0) = Γ₀ = Γ₀ᵀ > 0, filter pole λ > 0 and
    /// normalisation weight α > 0.
    ///
    /// ```
    /// use adaptid_core::{FullMatrix, LeastSquares, LinearPlant, PerChannel};
    /// use adaptid_core::{SeriesParallel, Simulation, Sinusoid, SumOfSinusoids};
    /// use nalgebra::{Matrix2, Matrix2x1, Matrix4};
    /// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    /// let law = LeastSquares::new(1e4 * Matrix4::identity(), 2.0, 0.01)?;
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, law).build()?;
    /// let u = PerChannel([SumOfSinusoids([Sinusoid::new(2.0, 1.0), Sinusoid::new(2.0, 3.0)])]);
    /// let out = Simulation::new(LinearPlant::new(a, b)?, u, id).dt(1e-3).t_end(30.0).record_every(1.0).run()?;
    /// assert!((out.identifier.matrices().0 - a).amax() < 1e-3);
    /// // The covariance has shrunk from Γ₀: least squares slows down as it learns.
    /// assert!(out.identifier.state().law.gamma.trace() < 1e-2 * 4e4);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotSymmetric`], [`Error::NotPositiveDefinite`] or
    /// [`Error::NonFinite`] for Γ₀; [`Error::NotPositive`] for λ or α.
    pub fn new(gamma0: OMatrix<T, P, P>, lambda: T, alpha: T) -> Result<Self, Error> {
        ensure_finite("Γ₀", &gamma0)?;
        ensure_symmetric_positive_definite("Γ₀", &gamma0)?;
        check_filter(lambda, alpha)?;
        // Exactly symmetric, so that Γ̇ = −GGᵀ/m² keeps Γ exactly symmetric;
        // (Γ₀ + Γ₀ᵀ)/2 overflows for entries beyond half the largest double.
        let gamma0 = gamma0.symmetric_part();
        ensure_finite("Γ₀", &gamma0)?;
        Ok(Self {
            gamma0,
            lambda,
            alpha,
            forgetting: None,
            reset_below: None,
        })
    }

    /// Adds bounded forgetting.
    ///
    /// ```
    /// use adaptid_core::{Forgetting, LeastSquares};
    /// use nalgebra::Matrix2;
    /// let ls = LeastSquares::new(Matrix2::identity(), 1.0, 0.1)?.with_forgetting(Forgetting::new(0.5, 100.0)?);
    /// assert_eq!(ls.forgetting().map(|f| f.beta()), Some(0.5));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn with_forgetting(mut self, forgetting: Forgetting<T>) -> Self {
        self.forgetting = Some(forgetting);
        self
    }

    /// Adds covariance resetting: Γ ← Γ₀ when λ_min(Γ) < ρ₀.
    ///
    /// ```
    /// use adaptid_core::LeastSquares;
    /// use nalgebra::Matrix2;
    /// let ls = LeastSquares::new(Matrix2::identity(), 1.0, 0.1)?.with_resetting(1e-3)?;
    /// assert!(ls.reset_due(&(1e-4 * Matrix2::identity())));
    /// assert!(LeastSquares::new(Matrix2::identity(), 1.0, 0.1)?.with_resetting(0.0).is_err());
    /// // ρ₀ at λ_min(Γ₀) = 1 would reset Γ to Γ₀ at every step.
    /// assert!(LeastSquares::new(Matrix2::identity(), 1.0, 0.1)?.with_resetting(1.0).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] if ρ₀ is not finite and positive;
    /// [`Error::OutOfRange`] if it is not below λ_min(Γ₀), where Γ₀ itself
    /// would be due for a reset and Γ would be reset at every step.
    pub fn with_resetting(mut self, rho0: T) -> Result<Self, Error> {
        ensure_positive("ρ₀", rho0)?;
        self.reset_below = Some(rho0);
        if self.reset_due(&self.gamma0) {
            let lambda_min = crate::linalg::symmetric_eigenvalues(&self.gamma0).min();
            return Err(Error::OutOfRange {
                name: "ρ₀ (below λ_min(Γ₀))",
                value: crate::scalar::to_f64(rho0),
                lower: 0.0,
                upper: crate::scalar::to_f64(lambda_min),
            });
        }
        Ok(self)
    }

    /// Γ₀.
    ///
    /// ```
    /// use adaptid_core::LeastSquares;
    /// use nalgebra::Matrix2;
    /// let ls = LeastSquares::new(3.0 * Matrix2::identity(), 1.0, 0.1)?;
    /// assert_eq!(ls.initial_gain(), &(3.0 * Matrix2::identity()));
    /// assert_eq!((ls.lambda(), ls.alpha(), ls.resetting()), (1.0, 0.1, None));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn initial_gain(&self) -> &OMatrix<T, P, P> {
        &self.gamma0
    }

    /// The filter pole λ.
    ///
    /// ```
    /// use adaptid_core::LeastSquares;
    /// use nalgebra::Matrix2;
    /// assert_eq!(LeastSquares::new(Matrix2::identity(), 5.0, 0.01)?.lambda(), 5.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn lambda(&self) -> T {
        self.lambda
    }

    /// The normalisation weight α.
    ///
    /// ```
    /// use adaptid_core::LeastSquares;
    /// use nalgebra::Matrix2;
    /// assert_eq!(LeastSquares::new(Matrix2::identity(), 5.0, 0.01)?.alpha(), 0.01);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn alpha(&self) -> T {
        self.alpha
    }

    /// The forgetting, if any.
    ///
    /// ```
    /// use adaptid_core::LeastSquares;
    /// use nalgebra::Matrix2;
    /// assert!(LeastSquares::new(Matrix2::identity(), 5.0, 0.01)?.forgetting().is_none()); // pure least squares
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn forgetting(&self) -> Option<&Forgetting<T>> {
        self.forgetting.as_ref()
    }

    /// ρ₀ of covariance resetting, if any.
    ///
    /// ```
    /// use adaptid_core::LeastSquares;
    /// use nalgebra::Matrix2;
    /// let ls = LeastSquares::new(Matrix2::identity(), 5.0, 0.01)?;
    /// assert_eq!(ls.resetting(), None);
    /// assert_eq!(ls.with_resetting(1e-4)?.resetting(), Some(1e-4));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn resetting(&self) -> Option<T> {
        self.reset_below
    }

    /// Whether covariance resetting is due at Γ: λ_min(Γ) < ρ₀, tested as the
    /// failure of a Cholesky factorisation of Γ − ρ₀I.
    ///
    /// ```
    /// use adaptid_core::LeastSquares;
    /// use nalgebra::Matrix2;
    /// let ls = LeastSquares::new(Matrix2::identity(), 1.0, 0.1)?.with_resetting(0.01)?;
    /// assert!(!ls.reset_due(&Matrix2::new(1.0, 0.0, 0.0, 0.02)));
    /// assert!(ls.reset_due(&Matrix2::new(1.0, 0.0, 0.0, 0.005))); // λ_min(Γ) < ρ₀
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn reset_due(&self, gamma: &OMatrix<T, P, P>) -> bool {
        match self.reset_below {
            Some(rho0) => {
                // Γ − ρ₀I
                let mut shifted = gamma.clone();
                for i in 0..gamma.nrows() {
                    shifted[(i, i)] -= rho0;
                }
                !positive_definite(&shifted)
            }
            None => false,
        }
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> AdaptiveLaw<T, N, M, P> for LeastSquares<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    type State = LeastSquaresState<T, N, M, P>;

    fn check_shape(&self, (_, _, p): (N, M, P)) -> Result<(), Error> {
        crate::check::ensure_size("Γ₀", &self.gamma0, p.value())
    }

    fn initial_state(&self, (n, m, _): (N, M, P)) -> Self::State {
        LeastSquaresState {
            filter: FilterState::zeros(n, m),
            gamma: self.gamma0.clone(),
        }
    }

    #[inline]
    fn rates<Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
    ) -> (OVector<T, P>, Self::State) {
        let (n, _) = s.x.shape_generic();
        let (p, _) = s.theta_hat.shape_generic();
        let mut theta_dot = OVector::<T, P>::zeros_generic(p, U1);
        let mut state_dot = state.clone();
        let mut scratch = OVector::<T, N>::zeros_generic(n, U1);
        self.rates_into(s, state, &mut theta_dot, &mut state_dot, &mut scratch);
        (theta_dot, state_dot)
    }

    /// θ̂̇ = G e/m² and Γ̇ = −GGᵀ/m² (+ βΓ) with G = ΓΦ_fᵀ, on slices: G
    /// over the nonzero entries of Φ_f (the structured forms have n of p in
    /// each row), Γ̇ exactly symmetric. No allocation but G's and the
    /// filtered signals'.
    #[inline]
    fn rates_into<Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        state: &Self::State,
        theta_dot: &mut OVector<T, P>,
        state_dot: &mut Self::State,
        _scratch: &mut OVector<T, N>,
    ) {
        let f = Filtered::new(
            s.parameterisation,
            self.lambda,
            self.alpha,
            &state.filter,
            s.x,
            s.theta_hat,
        );
        let (n, p) = f.phi.shape_generic();
        let mut g = OMatrix::<T, P, N>::zeros_generic(p, n);
        let forgetting = self
            .forgetting
            .as_ref()
            .filter(|forget| forget.active(&state.gamma))
            .map(|forget| forget.beta);
        least_squares_rates(
            state.gamma.as_slice(),
            (f.phi.as_slice(), f.e.as_slice(), f.m2),
            forgetting,
            g.as_mut_slice(),
            theta_dot.as_mut_slice(),
            state_dot.gamma.as_mut_slice(),
        );
        filter_rates_into(self.lambda, &state.filter, s.x, s.u, &mut state_dot.filter);
    }

    /// max(λ, 2‖Γ(t)‖·‖Φ_f‖²/m² + β): the filter pole, or the linearised
    /// Riccati equation, whose rate bounds the θ̂ block's too.
    #[inline]
    fn stiffness<Par: Parameterisation<T, N, M, P>>(
        &self,
        s: &Signals<'_, T, N, M, P, Par>,
        _p_norm: T,
        state: &Self::State,
    ) -> T {
        // λ_max(Φ_fΓΦ_fᵀ) ≤ min(tr Γ·‖Φ_f‖², tr(Φ_fΓΦ_fᵀ)), Γ(t) SPD.
        let (xi, eta) = (&state.filter.xi, &state.filter.eta);
        let norm = state.gamma.trace().abs() * s.parameterisation.regressor_norm_squared(xi, eta);
        let trace = crate::law::matrix_quadratic_trace(&state.gamma, s.parameterisation, xi, eta);
        let gain = if trace < norm { trace } else { norm };
        let two = T::one() + T::one();
        let mut rate = two * filtered_rate(gain, self.alpha, s.parameterisation, &state.filter);
        if let Some(forget) = &self.forgetting {
            rate += forget.beta;
        }
        let fastest = if rate > self.lambda {
            rate
        } else {
            self.lambda
        };
        fastest * fastest
    }

    /// Always: Γ is conditioned and checked after every step.
    const HAS_AFTER_STEP: bool = true;

    /// In order: Γ ← (Γ + Γᵀ)/2 (the integrators keep Γ exactly symmetric,
    /// but a state set from outside or another integrator may not); Γ must
    /// be positive definite (tested by Cholesky: an explicit step of
    /// Γ̇ = −GGᵀ/m² longer than about m²/λ_max(ΦΓΦᵀ) overshoots through
    /// zero), checked before any reset so that a reset does not hide it; and
    /// covariance resetting, Γ ← Γ₀ when λ_min(Γ) < ρ₀ (theory §3), if
    /// [enabled](Self::with_resetting). θ̂ is not touched.
    fn after_step(
        &self,
        _theta_hat: &mut OVector<T, P>,
        state: &mut Self::State,
        time: f64,
    ) -> Result<bool, Error> {
        // The symmetric part only for a Γ that is not symmetric already: the
        // integrators keep it so (Γ̇ is exactly symmetric), and (Γ + Γᵀ)/2 of
        // a symmetric Γ is Γ to the bit.
        let symmetric = (!exactly_symmetric(&state.gamma)).then(|| state.gamma.symmetric_part());
        let candidate = symmetric.as_ref().unwrap_or(&state.gamma);
        if !positive_definite(candidate) {
            return Err(Error::LostDefiniteness {
                name: "covariance Γ",
                time,
                min_eigenvalue: crate::scalar::to_f64(
                    crate::linalg::symmetric_eigenvalues(candidate).min(),
                ),
            });
        }
        let mut changed = false;
        if let Some(symmetric) = symmetric {
            state.gamma = symmetric;
            changed = true;
        }
        if self.reset_due(&state.gamma) {
            state.gamma = self.gamma0.clone();
            changed = true;
        }
        Ok(changed)
    }

    /// V = θ̃ᵀΓ⁻¹θ̃ with the current Γ; `None` if Γ is not positive definite.
    fn lyapunov(
        &self,
        _p: &OMatrix<T, N, N>,
        _eps: &OVector<T, N>,
        theta_tilde: &OVector<T, P>,
        state: &Self::State,
    ) -> Option<T> {
        let chol = state.gamma.clone().cholesky()?;
        Some(theta_tilde.dot(&chol.solve(theta_tilde)))
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> LyapunovCertificate<T, N, M, P> for LeastSquares<T, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// V̇ = 2θ̃ᵀΓ⁻¹θ̂̇ − θ̃ᵀΓ⁻¹Γ̇Γ⁻¹θ̃ (d Γ⁻¹/dt = −Γ⁻¹Γ̇Γ⁻¹); NaN if Γ is not
    /// positive definite.
    fn lyapunov_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, Self::State, Par>,
        _eps_dot: &OVector<T, N>,
        theta_hat_dot: &OVector<T, P>,
        state_dot: &Self::State,
    ) -> T {
        let Some(chol) = at.state.gamma.clone().cholesky() else {
            return crate::scalar::constant(f64::NAN);
        };
        let w = chol.solve(at.theta_tilde); // Γ⁻¹θ̃
        let two = T::one() + T::one();
        two * w.dot(theta_hat_dot) - w.dot(&(&state_dot.gamma * &w))
    }

    /// −|Φ_f θ̃|²/m² (− βV while forgetting is active), for the ideal z = Φ_f θ.
    fn certified_rate<Par: Parameterisation<T, N, M, P>>(
        &self,
        at: &CertificatePoint<'_, T, N, M, P, Self::State, Par>,
    ) -> T {
        let filter = &at.state.filter;
        let phi = at.parameterisation.regressor(&filter.xi, &filter.eta);
        let m2 = T::one() + self.alpha * phi.norm_squared();
        let mut rate = -(phi * at.theta_tilde).norm_squared() / m2;
        if let Some(forget) = &self.forgetting {
            if forget.active(&at.state.gamma) {
                let v = AdaptiveLaw::<T, N, M, P>::lyapunov(
                    self,
                    at.p,
                    at.eps,
                    at.theta_tilde,
                    at.state,
                )
                .unwrap_or_else(|| crate::scalar::constant(f64::NAN));
                rate -= forget.beta * v;
            }
        }
        rate
    }
}

/// A bound on λ_max(ΓΦ_fᵀΦ_f)/m² from g ≥ λ_max(Φ_fΓΦ_fᵀ): the
/// parameterisation's s = ‖Φ_f‖₂² bound is at most ‖Φ_f‖_F² (the default is
/// ‖Φ_f‖_F² itself), so 1 + αs ≤ m² and g/(1 + αs) ≥ g/m².
#[inline]
fn filtered_rate<T: Scalar, N: Dim, M: Dim, P: Dim, Par>(
    gain: T,
    alpha: T,
    parameterisation: &Par,
    filter: &FilterState<T, N, M>,
) -> T
where
    Par: Parameterisation<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let s = parameterisation.regressor_norm_squared(&filter.xi, &filter.eta);
    gain / (T::one() + alpha * s)
}
