//! Dynamic regressor extension and mixing (DREM) on the filtered model
//! (theory §9): P decoupled scalar regressions, one per parameter, so that
//! every parameter error is monotone.
//!
//! References: S. Aranovskiy, A. Bobtsov, R. Ortega, A. Pyrkin, "Performance
//! enhancement of parameter estimators via dynamic regressor extension and
//! mixing", *IEEE Transactions on Automatic Control* 62(7), 2017 (arXiv 2015);
//! B. Yi, R. Ortega, "Conditions for convergence of dynamic regressor
//! extension and mixing parameter estimators using LTI filters", *IEEE
//! Transactions on Automatic Control*, 2022.
//!
//! On the filtered regression z = Φ_f θ of [`filtered`](crate::filtered)
//! (z = x − λξ − A₀ξ − B₀η, Φ_f = Φ(ξ, η)):
//!
//! 1. **Extension** (Kreisselmeier's filter, pole a > 0, zero at t = 0):
//!    Ẏ = −aY + Φ_fᵀz, Ẇ = −aW + Φ_fᵀΦ_f. Then d(Y − Wθ)/dt = −a(Y − Wθ)
//!    + Φ_fᵀ(z − Φ_fθ), so Y = Wθ exactly along the ideal model.
//! 2. **Mixing** by the adjugate: adj(W)·Y = det(W)·θ, P scalar regressions.
//!    This module mixes with the *diagonally scaled* adjugate (see [`mix`]):
//!    Δ = det W / Πᵢ Wᵢᵢ and 𝒴 = adj(W)·Y / Πᵢ Wᵢᵢ, so 𝒴ᵢ = Δ·θᵢ still.
//! 3. **Adaptation**: θ̂̇ᵢ = γᵢ·Δ·(𝒴ᵢ − Δ·θ̂ᵢ), so θ̃̇ᵢ = −γᵢΔ²θ̃ᵢ on the
//!    ideal model: each |θ̃ᵢ| is non-increasing and never changes sign (no
//!    overshoot), and θ̃ᵢ → 0 iff ∫Δ² = ∞ (interval excitation suffices; no
//!    persistent excitation of Φ_f is needed).
//!
//! **Why the diagonal scaling, and no further normalisation.** det W scales
//! like the P-th power of the signals' size and of the parameters' units (for
//! the gyroscope's P = 16 it can be 10⁻⁴⁰ or 10⁴⁰ for the same run in other
//! units), so a normalisation such as 1 + μΔ² either swamps a tiny Δ or does
//! nothing. Dividing by Πᵢ Wᵢᵢ makes Δ the determinant of the correlation
//! matrix D^{−½}WD^{−½} (D = diag W): invariant under scaling the signals and
//! under rescaling any parameter (θᵢ → sᵢθᵢ), and, for W = Wᵀ ≥ 0, in [0, 1]
//! by Hadamard's inequality. Mixing by c·adj(W) with any scalar c > 0 is
//! still DREM; here c = 1/Πᵢ Wᵢᵢ ≥ 1/‖W‖^P, so ∫Δ² = ∞ for the unscaled Δ
//! implies it for this one when Φ_f is bounded (the condition of Yi and
//! Ortega carries over). Since Δ ≤ 1, the adaptation rate γᵢΔ² is at most
//! γᵢ whatever the signals' size: a fixed step bound, no normalisation needed.
//!
//! The law does not use ε; the identifier's x̂ runs along unused.

use nalgebra::{SMatrix, SVector};

use crate::check::{ensure_finite, ensure_positive};
use crate::filtered::{FilterState, Filtered};
use crate::law::{CertificatePoint, Signals};
use crate::{AdaptiveLaw, Error, LyapunovCertificate, OdeState, Parameterisation, Scalar};

/// The state of [`Drem`]: the filters ξ, η and the extension Y, W.
///
/// ```
/// use adaptid_core::drem::DremState;
/// use adaptid_core::OdeState;
/// use nalgebra::{Matrix2, Vector2};
/// let mut s = DremState::<f64, 2, 1, 2>::default();
/// assert_eq!((s.y, s.w), (Vector2::zeros(), Matrix2::zeros())); // Y(0) = 0, W(0) = 0
/// s.axpy(2.0, &DremState { w: Matrix2::identity(), ..Default::default() });
/// assert_eq!(s.w, 2.0 * Matrix2::identity());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DremState<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// ξ and η, the filters of theory §3.
    pub filter: FilterState<T, nalgebra::Const<N>, nalgebra::Const<M>>,
    /// Y, with Ẏ = −aY + Φ_fᵀz.
    pub y: SVector<T, P>,
    /// W, with Ẇ = −aW + Φ_fᵀΦ_f (exactly symmetric: Φ_fᵀΦ_f is computed
    /// symmetrically, so the integrators keep W symmetric).
    pub w: SMatrix<T, P, P>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Default for DremState<T, N, M, P> {
    fn default() -> Self {
        Self {
            filter: FilterState::default(),
            y: SVector::zeros(),
            w: SMatrix::zeros(),
        }
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> OdeState for DremState<T, N, M, P> {
    type Scalar = T;
    #[inline]
    fn axpy(&mut self, a: T, x: &Self) {
        self.filter.axpy(a, &x.filter);
        OdeState::axpy(&mut self.y, a, &x.y);
        OdeState::axpy(&mut self.w, a, &x.w);
    }
    #[inline]
    fn assign(&mut self, x: &Self) {
        self.filter.assign(&x.filter);
        self.y.assign(&x.y);
        self.w.assign(&x.w);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.filter.all_finite() && self.y.all_finite() && self.w.all_finite()
    }
    #[inline]
    fn component_count(&self) -> Option<usize> {
        Some(
            OdeState::component_count(&self.filter).unwrap_or(0)
                + OdeState::component_count(&self.y).unwrap_or(0)
                + OdeState::component_count(&self.w).unwrap_or(0),
        )
    }
    #[inline]
    fn write_components(&self, out: &mut [T]) {
        let mut at = 0;
        let n = OdeState::component_count(&self.filter).unwrap_or(0);
        self.filter.write_components(&mut out[at..at + n]);
        at += n;
        let n = OdeState::component_count(&self.y).unwrap_or(0);
        self.y.write_components(&mut out[at..at + n]);
        at += n;
        let n = OdeState::component_count(&self.w).unwrap_or(0);
        self.w.write_components(&mut out[at..at + n]);
    }
    #[inline]
    fn read_components(&mut self, src: &[T]) {
        let mut at = 0;
        let n = OdeState::component_count(&self.filter).unwrap_or(0);
        self.filter.read_components(&src[at..at + n]);
        at += n;
        let n = OdeState::component_count(&self.y).unwrap_or(0);
        self.y.read_components(&src[at..at + n]);
        at += n;
        let n = OdeState::component_count(&self.w).unwrap_or(0);
        self.w.read_components(&src[at..at + n]);
    }
}

/// The mixed regression 𝒴 = Δ·θ: the scalar regressor Δ and the P mixed
/// measurements 𝒴 (see [`mix`]).
///
/// ```
/// use adaptid_core::drem::{mix, Mixing};
/// use nalgebra::{Matrix2, Vector2};
/// let m: Mixing<f64, 2> = mix(&Matrix2::identity(), &Vector2::new(1.0, 2.0));
/// assert_eq!((m.delta, m.mixed), (1.0, Vector2::new(1.0, 2.0)));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixing<T: Scalar, const P: usize> {
    /// Δ = det W / Πᵢ Wᵢᵢ (in [0, 1] for W = Wᵀ ≥ 0; 0 when W is singular).
    pub delta: T,
    /// 𝒴 = adj(W)·Y / Πᵢ Wᵢᵢ; zero when Δ = 0.
    pub mixed: SVector<T, P>,
}

impl<T: Scalar, const P: usize> Mixing<T, P> {
    fn zero() -> Self {
        Self {
            delta: T::zero(),
            mixed: SVector::zeros(),
        }
    }
}

/// Mixes the extended regression Y = Wθ into P scalar ones, 𝒴ᵢ = Δ·θᵢ, with
/// the diagonally scaled adjugate: Δ = det W / Πᵢ Wᵢᵢ,
/// 𝒴 = adj(W)·Y / Πᵢ Wᵢᵢ.
///
/// How. With dᵢ = √Wᵢᵢ, the correlation matrix C = D⁻¹WD⁻¹ (unit diagonal,
/// entries in [−1, 1] for W ≥ 0) is factorised on a fixed-size copy by LU
/// with partial pivoting (no heap): Δ = det C = det W/Πᵢ Wᵢᵢ is the signed
/// product of the pivots and 𝒴ᵢ = Δ·(C⁻¹D⁻¹Y)ᵢ/dᵢ = Δ·(W⁻¹Y)ᵢ, which is
/// adj(W)·Y/Πᵢ Wᵢᵢ since adj(W) = det(W)·W⁻¹. Cost ≈ ⅔P³ + 3P² flops
/// (about 3·10³ at P = 16).
///
/// Singular W. If some Wᵢᵢ ≤ 0 (for W ≥ 0 its whole row is then zero) or a
/// pivot is exactly zero, det W = 0 and the result is Δ = 0, 𝒴 = 0. The true
/// adj(W)·Y need not vanish when rank W = P − 1, but the law only uses 𝒴
/// multiplied by Δ, so θ̂ does not move either way, which is correct: a
/// singular W carries no information on some direction of θ. Near a
/// singular W the rounding error of C⁻¹D⁻¹Y grows like 1/λ_min(C), but
/// Δ ≤ e·λ_min(C) (the other eigenvalues of C sum to at most tr C = P) in
/// the product 𝒴 = Δ·W⁻¹Y cancels that growth.
///
/// ```
/// use adaptid_core::drem::mix;
/// use nalgebra::{Matrix2, Vector2};
/// let (w, theta) = (Matrix2::new(4.0_f64, 1.0, 1.0, 2.0), Vector2::new(3.0, -1.0));
/// let m = mix(&w, &(w * theta));
/// // 2 × 2: adj(W) = [[W₁₁, −W₀₁], [−W₁₀, W₀₀]], det W = 7, W₀₀W₁₁ = 8.
/// assert!((m.delta - 7.0 / 8.0).abs() < 1e-15);
/// assert!((m.mixed - theta * m.delta).amax() < 1e-14); // 𝒴 = Δθ
/// // A singular W: Δ = 0 and nothing to mix.
/// let s = mix(&Matrix2::new(1.0, 1.0, 1.0, 1.0), &Vector2::new(1.0, 1.0));
/// assert_eq!((s.delta, s.mixed), (0.0, Vector2::zeros()));
/// ```
pub fn mix<T: Scalar, const P: usize>(w: &SMatrix<T, P, P>, y: &SVector<T, P>) -> Mixing<T, P> {
    let mut d = SVector::<T, P>::zeros();
    for i in 0..P {
        let wii = w[(i, i)];
        // Also false for NaN: a non-finite W gives Δ = 0 here, and the
        // simulator's finiteness check catches the state itself.
        if wii.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
            return Mixing::zero();
        }
        d[i] = wii.sqrt();
    }
    let mut lu = SMatrix::<T, P, P>::from_fn(|i, j| w[(i, j)] / (d[i] * d[j]));
    let mut b = SVector::<T, P>::from_fn(|i, _| y[i] / d[i]);
    let mut det = T::one();
    for k in 0..P {
        let mut pivot_row = k;
        let mut best = lu[(k, k)].abs();
        for i in k + 1..P {
            let candidate = lu[(i, k)].abs();
            if candidate > best {
                best = candidate;
                pivot_row = i;
            }
        }
        if best == T::zero() {
            return Mixing::zero();
        }
        if pivot_row != k {
            lu.swap_rows(pivot_row, k);
            b.swap_rows(pivot_row, k);
            det = -det;
        }
        let pivot = lu[(k, k)];
        det *= pivot;
        for i in k + 1..P {
            let l = lu[(i, k)] / pivot;
            lu[(i, k)] = l;
            for j in k + 1..P {
                let ukj = lu[(k, j)];
                lu[(i, j)] -= l * ukj;
            }
            let bk = b[k];
            b[i] -= l * bk;
        }
    }
    // Back substitution: b ← U⁻¹b = C⁻¹D⁻¹Y.
    for k in (0..P).rev() {
        let mut s = b[k];
        for j in k + 1..P {
            s -= lu[(k, j)] * b[j];
        }
        b[k] = s / lu[(k, k)];
    }
    Mixing {
        delta: det,
        mixed: SVector::from_fn(|i, _| det * b[i] / d[i]),
    }
}

/// DREM on the filtered model: θ̂̇ᵢ = γᵢ·Δ·(𝒴ᵢ − Δ·θ̂ᵢ), with the extension
/// Ẏ = −aY + Φ_fᵀz, Ẇ = −aW + Φ_fᵀΦ_f and the mixing of [`mix`] (see the
/// [module](self) for the scaling).
///
/// Certificate: V = Σᵢ θ̃ᵢ²/γᵢ, V̇ = −2Δ²|θ̃|² ≤ 0 on the ideal model
/// Y = Wθ (reached from x(0) = 0 with the filters at zero; for x(0) ≠ 0,
/// Y − Wθ is driven by the e^{−λt} term of z − Φ_fθ and decays).
///
/// ```
/// use adaptid_core::{Drem, FullMatrix, LinearPlant, PerChannel, SeriesParallel, Simulation};
/// use adaptid_core::{Sinusoid, SumOfSinusoids};
/// use nalgebra::{Matrix2, Matrix2x1};
/// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
/// let law = Drem::uniform(5.0, 2.0, 1.0)?;
/// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::<f64, 2, 1, 4>::new(b)?, law).build()?;
/// let u = PerChannel([SumOfSinusoids([Sinusoid::new(2.0, 1.0), Sinusoid::new(2.0, 3.0)])]);
/// let out = Simulation::new(LinearPlant::new(a, b)?, u, id).dt(1e-2).t_end(40.0).record_every(1.0).run()?;
/// assert!((out.identifier.matrices().0 - a).amax() < 1e-6);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Drem<T: Scalar, const P: usize> {
    gains: SVector<T, P>,
    gain_max: T,
    lambda: T,
    pole: T,
}

impl<T: Scalar, const P: usize> Drem<T, P> {
    /// DREM with per-parameter gains γᵢ > 0, filter pole λ > 0 and extension
    /// pole a > 0. The gains are per parameter because the mixed regressions
    /// are decoupled: a full gain matrix would couple them again.
    ///
    /// ```
    /// use adaptid_core::Drem;
    /// use nalgebra::Vector2;
    /// let law = Drem::new(Vector2::new(10.0, 1.0), 5.0, 2.0)?;
    /// assert_eq!((law.gains(), law.lambda(), law.extension_pole()), (&Vector2::new(10.0, 1.0), 5.0, 2.0));
    /// assert!(Drem::new(Vector2::new(10.0, 0.0), 5.0, 2.0).is_err());
    /// assert!(Drem::new(Vector2::new(10.0, 1.0), 5.0, 0.0).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite gain, [`Error::NotPositive`] for
    /// a gain, λ or a that is not positive.
    pub fn new(gains: SVector<T, P>, lambda: T, pole: T) -> Result<Self, Error> {
        ensure_finite("γ", &gains)?;
        let mut gain_max = T::zero();
        for &g in gains.iter() {
            ensure_positive("γ", g)?;
            if g > gain_max {
                gain_max = g;
            }
        }
        ensure_positive("λ", lambda)?;
        ensure_positive("a", pole)?;
        Ok(Self {
            gains,
            gain_max,
            lambda,
            pole,
        })
    }

    /// DREM with the same gain γ for every parameter.
    ///
    /// ```
    /// use adaptid_core::Drem;
    /// let law = Drem::<f64, 3>::uniform(4.0, 5.0, 1.0)?;
    /// assert_eq!(law.gains().as_slice(), &[4.0; 3]);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn uniform(gamma: T, lambda: T, pole: T) -> Result<Self, Error> {
        Self::new(SVector::repeat(gamma), lambda, pole)
    }

    /// The gains γᵢ.
    ///
    /// ```
    /// use adaptid_core::Drem;
    /// assert_eq!(Drem::<f64, 2>::uniform(3.0, 1.0, 1.0)?.gains()[1], 3.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn gains(&self) -> &SVector<T, P> {
        &self.gains
    }

    /// The filter pole λ.
    ///
    /// ```
    /// use adaptid_core::Drem;
    /// assert_eq!(Drem::<f64, 2>::uniform(3.0, 5.0, 1.0)?.lambda(), 5.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn lambda(&self) -> T {
        self.lambda
    }

    /// The extension pole a.
    ///
    /// ```
    /// use adaptid_core::Drem;
    /// assert_eq!(Drem::<f64, 2>::uniform(3.0, 5.0, 0.5)?.extension_pole(), 0.5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn extension_pole(&self) -> T {
        self.pole
    }

    /// Δ and 𝒴 at a state: [`mix`] of its W and Y.
    ///
    /// ```
    /// use adaptid_core::drem::{Drem, DremState};
    /// use nalgebra::{Matrix2, Vector2};
    /// let law = Drem::<f64, 2>::uniform(1.0, 1.0, 1.0)?;
    /// let s = DremState::<f64, 2, 1, 2> { w: Matrix2::new(4.0, 0.0, 0.0, 16.0), y: Vector2::new(4.0, 16.0), ..Default::default() };
    /// let m = law.mixing(&s);
    /// assert_eq!((m.delta, m.mixed), (1.0, Vector2::new(1.0, 1.0))); // θ = (1, 1)
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn mixing<const N: usize, const M: usize>(
        &self,
        state: &DremState<T, N, M, P>,
    ) -> Mixing<T, P> {
        mix(&state.w, &state.y)
    }

    /// θ̂̇ᵢ = γᵢΔ(𝒴ᵢ − Δθ̂ᵢ) for a mixing and an estimate.
    ///
    /// ```
    /// use adaptid_core::drem::{Drem, Mixing};
    /// use nalgebra::Vector2;
    /// let law = Drem::new(Vector2::new(2.0, 4.0), 1.0, 1.0)?;
    /// let m = Mixing { delta: 0.5, mixed: Vector2::new(0.5, 1.0) }; // θ = (1, 2)
    /// // γᵢΔ²(θᵢ − θ̂ᵢ) at θ̂ = 0
    /// assert_eq!(law.estimate_rate(&m, &Vector2::zeros()), Vector2::new(0.5, 2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn estimate_rate(&self, mixing: &Mixing<T, P>, theta_hat: &SVector<T, P>) -> SVector<T, P> {
        let delta = mixing.delta;
        SVector::from_fn(|i, _| self.gains[i] * delta * (mixing.mixed[i] - theta_hat[i] * delta))
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize>
    AdaptiveLaw<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> for Drem<T, P>
{
    type State = DremState<T, N, M, P>;

    fn initial_state(
        &self,
        _shape: (nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>),
    ) -> Self::State {
        DremState::default()
    }

    #[inline]
    fn rates<
        Par: Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        s: &Signals<'_, T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>, Par>,
        state: &Self::State,
    ) -> (SVector<T, P>, Self::State) {
        // α = 0: m² is not used; z and Φ_f are those of the other filtered laws.
        let f = Filtered::new(
            s.parameterisation,
            self.lambda,
            T::zero(),
            &state.filter,
            s.x,
            s.theta_hat,
        );
        let theta_dot = self.estimate_rate(&self.mixing(state), s.theta_hat);
        let rates = DremState {
            filter: FilterState {
                xi: s.x - state.filter.xi * self.lambda,
                eta: s.u - state.filter.eta * self.lambda,
            },
            y: f.phi.tr_mul(&f.z) - state.y * self.pole,
            w: f.phi.tr_mul(&f.phi) - state.w * self.pole,
        };
        (theta_dot, rates)
    }

    /// max(λ, a, maxᵢ γᵢΔ²)²: the filter and extension poles, or the θ̂
    /// block −diag(γᵢ)Δ² (Δ from this state's W; Δ ≤ 1 for W ≥ 0, so never
    /// above maxᵢ γᵢ).
    #[inline]
    fn stiffness<
        Par: Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        _s: &Signals<'_, T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>, Par>,
        _p_norm: T,
        state: &Self::State,
    ) -> T {
        let delta = self.mixing(state).delta;
        let mut fastest = self.gain_max * delta * delta;
        for pole in [self.lambda, self.pole] {
            if pole > fastest {
                fastest = pole;
            }
        }
        fastest * fastest
    }

    /// V = Σᵢ θ̃ᵢ²/γᵢ (independent of ε and of the law state).
    fn lyapunov(
        &self,
        _p: &SMatrix<T, N, N>,
        _eps: &SVector<T, N>,
        theta_tilde: &SVector<T, P>,
        _state: &Self::State,
    ) -> Option<T> {
        Some(theta_tilde.component_div(&self.gains).dot(theta_tilde))
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize>
    LyapunovCertificate<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
    for Drem<T, P>
{
    /// V̇ = 2Σᵢ θ̃ᵢθ̂̇ᵢ/γᵢ.
    fn lyapunov_rate<
        Par: Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        at: &CertificatePoint<
            '_,
            T,
            nalgebra::Const<N>,
            nalgebra::Const<M>,
            nalgebra::Const<P>,
            Self::State,
            Par,
        >,
        _eps_dot: &SVector<T, N>,
        theta_hat_dot: &SVector<T, P>,
        _state_dot: &Self::State,
    ) -> T {
        let two = T::one() + T::one();
        two * at.theta_tilde.component_div(&self.gains).dot(theta_hat_dot)
    }

    /// −2Δ²|θ̃|², for the ideal Y = Wθ (Δ from the point's W).
    fn certified_rate<
        Par: Parameterisation<T, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        at: &CertificatePoint<
            '_,
            T,
            nalgebra::Const<N>,
            nalgebra::Const<M>,
            nalgebra::Const<P>,
            Self::State,
            Par,
        >,
    ) -> T {
        let delta = self.mixing(at.state).delta;
        let two = T::one() + T::one();
        -two * delta * delta * at.theta_tilde.norm_squared()
    }
}
