//! The series-parallel identifier of the paper's (3.3), generic over the
//! parameterisation and the adaptive law.

use nalgebra::{Const, DefaultAllocator, Dim, OMatrix, OVector, U1, U3};

use crate::dims::Shapes;

use crate::check::{
    self, ensure_finite, ensure_hurwitz, ensure_positive, ensure_symmetric_positive_definite,
};
use crate::integrator::StepWork;
use crate::law::Signals;
use crate::linalg::zip3;
use crate::lyapunov::solve_lyapunov;
use crate::param::Gram;
use crate::scalar::{constant, to_f64};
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
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifierState<T: Scalar, N: Dim, P: Dim, L>
where
    DefaultAllocator: Shapes<N, N, P>,
{
    /// The state estimate x̂.
    pub x_hat: OVector<T, N>,
    /// The parameter estimate θ̂.
    pub theta_hat: OVector<T, P>,
    /// The adaptive law's internal state.
    pub law: L,
}

/// A static-size identifier state is a plain value (with a plain law state).
impl<T: Scalar, const N: usize, const P: usize, L: Copy> Copy
    for IdentifierState<T, Const<N>, Const<P>, L>
{
}

impl<T: Scalar, N: Dim, P: Dim, L: OdeState<Scalar = T>> OdeState for IdentifierState<T, N, P, L>
where
    DefaultAllocator: Shapes<N, N, P>,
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
    fn assign_sum(&mut self, y: &Self, a: T, x: &Self) {
        self.x_hat.assign_sum(&y.x_hat, a, &x.x_hat);
        self.theta_hat.assign_sum(&y.theta_hat, a, &x.theta_hat);
        self.law.assign_sum(&y.law, a, &x.law);
    }
    // The components in the order x̂, θ̂, the law's (as the joint state
    // lays them out after x): what `StepWork` compares to reuse a buffer,
    // and what an implicit method's Jacobian reads.
    #[inline]
    fn component_count(&self) -> Option<usize> {
        Some(self.x_hat.len() + self.theta_hat.len() + self.law.component_count()?)
    }
    #[inline]
    fn size_mismatch(&self, like: &Self) -> Option<(usize, usize)> {
        self.x_hat
            .size_mismatch(&like.x_hat)
            .or_else(|| self.theta_hat.size_mismatch(&like.theta_hat))
            .or_else(|| self.law.size_mismatch(&like.law))
    }
    #[inline]
    fn write_components(&self, out: &mut [T]) {
        let (n, p) = (self.x_hat.len(), self.theta_hat.len());
        out[..n].copy_from_slice(self.x_hat.as_slice());
        out[n..n + p].copy_from_slice(self.theta_hat.as_slice());
        self.law.write_components(&mut out[n + p..]);
    }
    #[inline]
    fn read_components(&mut self, src: &[T]) {
        let (n, p) = (self.x_hat.len(), self.theta_hat.len());
        self.x_hat.as_mut_slice().copy_from_slice(&src[..n]);
        self.theta_hat
            .as_mut_slice()
            .copy_from_slice(&src[n..n + p]);
        self.law.read_components(&src[n + p..]);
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
enum Weight<T: Scalar, N: Dim>
where
    DefaultAllocator: Shapes<N, N, N>,
{
    /// Solve A_mᵀP + PA_m = −Q (3.10).
    FromQ(OMatrix<T, N, N>),
    /// Use P as given; Q = −(A_mᵀP + PA_m) must then be positive definite.
    Direct(OMatrix<T, N, N>),
}

/// The series-parallel identifier (3.3), generalised to ẋ = f₀ + Φθ (theory §2):
///
/// x̂̇ = A_m x̂ + (A(θ̂) − A_m) x + B(θ̂) u + n_s² ε,  ε = x − x̂,  θ̂̇ from the law.
///
/// Built with [`SeriesParallel::builder`]. It can be advanced sample by sample
/// with [`update`](Self::update) (measured x, u; the plant is not simulated), or
/// driven by a [`Simulation`](crate::Simulation).
///
/// Type parameters: `T` the scalar (`f64` or `f32`), `Par` the
/// [`Parameterisation`], `Law` the [`AdaptiveLaw`]; const `N`: number of states,
/// const `M`: number of inputs, const `P`: number of parameters (the Lyapunov
/// matrix is written P in the maths and `p` in code, see [`p`](Self::p)). The
/// aliases [`FullMatrixIdentifier`], [`FullABIdentifier`], [`MaskedIdentifier`],
/// [`AffineIdentifier`], [`NormalisedLyapunovIdentifier`],
/// [`NormalisedGradientIdentifier`] and [`LeastSquaresIdentifier`] name the
/// common combinations.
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
pub struct SeriesParallel<T, Par, Law, N: Dim, M: Dim, P: Dim>
where
    T: Scalar,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    a_m: OMatrix<T, N, N>,
    p: OMatrix<T, N, N>,
    q: OMatrix<T, N, N>,
    parameterisation: Par,
    law: Law,
    state: IdentifierState<T, N, P, Law::State>,
    time: T,
    /// max |λ(A_m)|, for the step guard.
    a_m_radius: T,
    /// ‖P‖₂ = λ_max(P), for the step guard.
    p_norm: T,
    /// The divergence bound on max |θ̂ᵢ|, if any.
    estimate_bound: Option<T>,
    /// The online update's buffers.
    work: Work<T, N, M, P, Law::State>,
}

/// The buffers of the online update, kept from one sample to the next so
/// that at run-time sizes the interpolated update allocates nothing (for a
/// law and parameterisation that write in place): the trial state, the
/// integrator's stages, (x, u) at a stage, the sample's (Δx, Δu), ε and an
/// N-vector of scratch.
#[derive(Debug, Clone)]
struct Work<T: Scalar, N: Dim, M: Dim, P: Dim, L>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    next: IdentifierState<T, N, P, L>,
    steps: StepWork<IdentifierState<T, N, P, L>>,
    x: OVector<T, N>,
    u: OVector<T, M>,
    dx: OVector<T, N>,
    du: OVector<T, M>,
    eps: OVector<T, N>,
    scratch: OVector<T, N>,
}

/// How (x, u) moves over a sample: held at the sample's values, or linear
/// from them by the sample's (Δx, Δu) in [`Work`].
#[derive(Clone, Copy)]
enum Hold<'a, T: Scalar, N: Dim, M: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N> + nalgebra::allocator::Allocator<M>,
{
    Zero(&'a OVector<T, N>, &'a OVector<T, M>),
    Linear(&'a OVector<T, N>, &'a OVector<T, M>),
}

impl<T: Scalar, N: Dim, M: Dim> Hold<'_, T, N, M>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N> + nalgebra::allocator::Allocator<M>,
{
    /// (x, u) at the fraction `s` of the sample whose (Δx, Δu) are given:
    /// x₀ + s·Δx for the linear hold.
    #[inline(always)]
    fn write(
        &self,
        (s, dx, du): (T, &OVector<T, N>, &OVector<T, M>),
        (x, u): (&mut OVector<T, N>, &mut OVector<T, M>),
    ) {
        match *self {
            Hold::Zero(x0, u0) => {
                x.as_mut_slice().copy_from_slice(x0.as_slice());
                u.as_mut_slice().copy_from_slice(u0.as_slice());
            }
            Hold::Linear(x0, u0) => {
                let at = |v: &mut T, a: T, d: T| *v = a + d * s;
                zip3(x.as_mut_slice(), x0.as_slice(), dx.as_slice(), at);
                zip3(u.as_mut_slice(), u0.as_slice(), du.as_slice(), at);
            }
        }
    }
}

/// Whether all three dimensions are static (a constant after inlining): the
/// update then keeps its stages as values, which the compiler holds in
/// registers, rather than in the identifier's buffers.
#[inline(always)]
fn static_sizes<N: Dim, M: Dim, P: Dim>() -> bool {
    N::try_to_usize().is_some() && M::try_to_usize().is_some() && P::try_to_usize().is_some()
}

/// `out ← a − b`, entry by entry on slices.
#[inline(always)]
fn difference<T: Scalar, N: Dim>(out: &mut OVector<T, N>, a: &OVector<T, N>, b: &OVector<T, N>)
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    zip3(out.as_mut_slice(), a.as_slice(), b.as_slice(), |o, a, b| {
        *o = a - b
    });
}

/// The [`Rhs`] of an identifier, from its fields: a macro, as a method would
/// borrow the whole identifier where the update writes its buffers beside it.
macro_rules! rhs_of {
    ($id:expr) => {
        Rhs {
            a_m: &$id.a_m,
            p: &$id.p,
            parameterisation: &$id.parameterisation,
            law: &$id.law,
            estimate_bound: $id.estimate_bound,
            a_m_radius: $id.a_m_radius,
            p_norm: $id.p_norm,
            _dims: core::marker::PhantomData,
        }
    };
}

/// What the identifier's right-hand side reads, borrowed apart from the
/// state and the buffers so that a step can write into those.
struct Rhs<'a, T: Scalar, Par, Law, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    a_m: &'a OMatrix<T, N, N>,
    p: &'a OMatrix<T, N, N>,
    parameterisation: &'a Par,
    law: &'a Law,
    estimate_bound: Option<T>,
    a_m_radius: T,
    p_norm: T,
    _dims: core::marker::PhantomData<(M, P)>,
}

impl<T, Par, Law, N: Dim, M: Dim, P: Dim> Rhs<'_, T, Par, Law, N, M, P>
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The identifier's rates at (x, u) from `state`, into `out`; `eps`
    /// receives ε and `scratch` is the law's.
    #[inline(always)]
    fn rates_into(
        &self,
        (x, u): (&OVector<T, N>, &OVector<T, M>),
        state: &IdentifierState<T, N, P, Law::State>,
        out: &mut IdentifierState<T, N, P, Law::State>,
        eps: &mut OVector<T, N>,
        scratch: &mut OVector<T, N>,
    ) {
        self.x_hat_rate_into((x, u), state, &mut out.x_hat, eps, scratch);
        let signals = Signals {
            x,
            u,
            eps,
            p: self.p,
            theta_hat: &state.theta_hat,
            parameterisation: self.parameterisation,
        };
        self.law.rates_into(
            &signals,
            &state.law,
            &mut out.theta_hat,
            &mut out.law,
            scratch,
        );
    }

    /// x̂̇ at (x, u) from `state`, into `out`; `eps` receives ε, `scratch`
    /// A_m ε.
    #[inline(always)]
    fn x_hat_rate_into(
        &self,
        (x, u): (&OVector<T, N>, &OVector<T, M>),
        state: &IdentifierState<T, N, P, Law::State>,
        out: &mut OVector<T, N>,
        eps: &mut OVector<T, N>,
        scratch: &mut OVector<T, N>,
    ) {
        difference(eps, x, &state.x_hat);
        let n2 = self.law.normalisation(x, u);
        // A_m x̂ + (A(θ̂) − A_m)x + B(θ̂)u = f₀ + Φθ̂ − A_m ε; the normalised law adds n_s² ε.
        self.parameterisation
            .model_into(x, u, &state.theta_hat, out);
        crate::linalg::mat_vec_into(scratch.as_mut_slice(), self.a_m.as_slice(), eps.as_slice());
        let normalised = n2 != T::zero();
        zip3(
            out.as_mut_slice(),
            scratch.as_slice(),
            eps.as_slice(),
            |o, s, e| {
                *o -= s;
                if normalised {
                    *o += n2 * e;
                }
            },
        );
    }

    /// What follows every accepted (sub-)step of the online update, on either
    /// path: the law's discrete part, as the simulator applies it after every
    /// step (skipped at compile time for a law without one), then the
    /// divergence bound. `next` is finite on entry.
    #[inline(always)]
    fn after_substep(
        &self,
        next: &mut IdentifierState<T, N, P, Law::State>,
        tk: T,
    ) -> Result<(), Error> {
        if Law::HAS_AFTER_STEP
            && self
                .law
                .after_step(&mut next.theta_hat, &mut next.law, to_f64(tk))?
            && !next.all_finite()
        {
            return Err(Error::Diverged {
                name: "identifier state",
                time: to_f64(tk),
            });
        }
        if let Some(bound) = self.estimate_bound {
            // A branch-free pass that vectorises (`amax` does not); the
            // maximum itself is needed only for the error. θ̂ is finite here.
            let within = next
                .theta_hat
                .as_slice()
                .iter()
                .fold(true, |ok, v| ok & (v.abs() <= bound));
            if !within {
                let value = next.theta_hat.amax();
                return Err(Error::EstimateDiverged {
                    name: "estimate θ̂",
                    time: to_f64(tk),
                    value: to_f64(value),
                    bound: to_f64(bound),
                });
            }
        }
        Ok(())
    }

    /// The rates of [`rates_into`](Self::rates_into) as a new state: x̂̇ on
    /// local buffers, the law's part from its own `rates` (the same numbers
    /// as its `rates_into`; no copy of the law's state to overwrite).
    #[inline(always)]
    fn rates(
        &self,
        (x, u): (&OVector<T, N>, &OVector<T, M>),
        state: &IdentifierState<T, N, P, Law::State>,
    ) -> IdentifierState<T, N, P, Law::State> {
        // Zeros, not copies: they are overwritten, and at static sizes the
        // compiler then drops the stores.
        let (n, _) = x.shape_generic();
        let mut x_hat = OVector::zeros_generic(n, U1);
        let (mut eps, mut scratch) = (OVector::zeros_generic(n, U1), OVector::zeros_generic(n, U1));
        self.x_hat_rate_into((x, u), state, &mut x_hat, &mut eps, &mut scratch);
        let signals = Signals {
            x,
            u,
            eps: &eps,
            p: self.p,
            theta_hat: &state.theta_hat,
            parameterisation: self.parameterisation,
        };
        let (theta_hat, law) = self.law.rates(&signals, &state.law);
        IdentifierState {
            x_hat,
            theta_hat,
            law,
        }
    }

    /// (ρ(A_m) + n_s², ω²) at (x, u) from `state`, with `eps` for ε.
    #[inline(always)]
    fn rate_parts(
        &self,
        (x, u): (&OVector<T, N>, &OVector<T, M>),
        state: &IdentifierState<T, N, P, Law::State>,
        eps: &mut OVector<T, N>,
    ) -> (T, T) {
        difference(eps, x, &state.x_hat);
        let signals = Signals {
            x,
            u,
            eps,
            p: self.p,
            theta_hat: &state.theta_hat,
            parameterisation: self.parameterisation,
        };
        let omega2 = self.law.stiffness(&signals, self.p_norm, &state.law);
        (self.a_m_radius + self.law.normalisation(x, u), omega2)
    }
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
pub struct SeriesParallelBuilder<T, Par, Law, N: Dim, M: Dim, P: Dim>
where
    T: Scalar,
    DefaultAllocator: Shapes<N, M, P>,
{
    a_m: OMatrix<T, N, N>,
    weight: Weight<T, N>,
    parameterisation: Par,
    law: Law,
    theta_hat: OVector<T, P>,
    x_hat: OVector<T, N>,
    bound: Bound<T>,
    _inputs: core::marker::PhantomData<M>,
}

/// The divergence bound on max |θ̂ᵢ| a builder was given.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Bound<T> {
    /// 10⁶·(1 + max|θ̂(0)ᵢ| + ρ(A_m)²), see [`SeriesParallelBuilder::estimate_bound`].
    Default,
    Given(T),
    Off,
}

/// The most sub-steps [`SeriesParallel::update`] splits one sample into to
/// stay within the stability limit (theory §7); a sample that needs more is
/// refused with [`Error::StepUnstable`].
pub const MAX_SUBSTEPS: usize = 10_000;

/// The factor of the default divergence bound, 10⁶·(1 + max|θ̂(0)ᵢ| + ρ(A_m)²).
pub const DIVERGENCE_FACTOR: f64 = 1e6;

impl<T, Par, Law, N: Dim, M: Dim, P: Dim> SeriesParallelBuilder<T, Par, Law, N, M, P>
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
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
    pub fn q(mut self, q: OMatrix<T, N, N>) -> Self {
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
    pub fn p(mut self, p: OMatrix<T, N, N>) -> Self {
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
    pub fn initial_estimate(mut self, theta_hat: OVector<T, P>) -> Self {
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
    pub fn initial_state(mut self, x_hat: OVector<T, N>) -> Self {
        self.x_hat = x_hat;
        self
    }

    /// The divergence bound on max |θ̂ᵢ|: an update that leaves it is refused
    /// with [`Error::EstimateDiverged`], and a [`Simulation`](crate::Simulation)
    /// ends with [`Termination::BoundExceeded`](crate::Termination::BoundExceeded).
    ///
    /// The default is 10⁶·(1 + max|θ̂(0)ᵢ| + ρ(A_m)²), ρ the largest eigenvalue
    /// modulus: six orders of magnitude beyond the prior and beyond the
    /// squared bandwidth the user chose for the observer, which is the scale of
    /// the stiffness entries (ω²) of a plant that A_m is fast enough for. An
    /// estimate out there is a blow-up, not a result.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, Error, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
    /// let mut id = SeriesParallel::builder(-Matrix2::identity(), par, law).estimate_bound(1e-3).build()?;
    /// assert_eq!(id.estimate_bound(), Some(1e-3));
    /// let err = id.update(&mut Rk4, &Vector2::new(1.0, 0.0), &Vector1::new(0.0), 0.1).unwrap_err();
    /// assert!(matches!(err, Error::EstimateDiverged { .. }));
    /// assert_eq!(id.time(), 0.0); // refused: the state is as it was
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn estimate_bound(mut self, bound: T) -> Self {
        self.bound = Bound::Given(bound);
        self
    }

    /// No divergence bound on θ̂ (non-finite states are still refused).
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
    /// let id = SeriesParallel::builder(-Matrix2::identity(), par, law).without_estimate_bound().build()?;
    /// assert_eq!(id.estimate_bound(), None);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn without_estimate_bound(mut self) -> Self {
        self.bound = Bound::Off;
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
    /// [`Error::DimensionMismatch`] (possible only at run-time sizes) for an
    /// A_m, Q, P, θ̂(0) or x̂(0) of another size than the parameterisation's,
    /// or a law whose gain, covariance or projection does not fit θ
    /// ([`AdaptiveLaw::check_shape`]); [`Error::OutsideSet`] for a θ̂(0)
    /// outside the law's projection set ([`AdaptiveLaw::check_start`]).
    pub fn build(self) -> Result<SeriesParallel<T, Par, Law, N, M, P>, Error> {
        // Every size first (only run-time sizes can differ): nalgebra would
        // panic on a product of mismatched shapes below.
        let (n, m, n_theta) = self.parameterisation.shape();
        check::ensure_size("A_m", &self.a_m, n.value())?;
        match &self.weight {
            Weight::FromQ(q) => check::ensure_size("Q", q, n.value())?,
            Weight::Direct(p) => check::ensure_size("P", p, n.value())?,
        }
        check::ensure_len("θ̂(0)", &self.theta_hat, n_theta.value())?;
        check::ensure_len("x̂(0)", &self.x_hat, n.value())?;
        self.law.check_shape((n, m, n_theta))?;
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
                    let q = -(self.a_m.transpose() * &p + &p * &self.a_m);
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
        self.law.check_start(&self.theta_hat)?;
        ensure_finite("x̂(0)", &self.x_hat)?;
        let a_m_radius = spectral_radius(&self.a_m);
        let estimate_bound = match self.bound {
            Bound::Default => Some(
                constant::<T>(DIVERGENCE_FACTOR)
                    * (T::one() + self.theta_hat.amax() + a_m_radius * a_m_radius),
            ),
            Bound::Given(b) => {
                ensure_positive("estimate bound", b)?;
                Some(b)
            }
            Bound::Off => None,
        };
        let p_norm = crate::linalg::symmetric_eigenvalues(&p).max();
        let law_state = self.law.initial_state((n, m, n_theta));
        let state = IdentifierState {
            x_hat: self.x_hat,
            theta_hat: self.theta_hat,
            law: law_state,
        };
        let work = Work {
            next: state.clone(),
            steps: StepWork::new(),
            x: OVector::zeros_generic(n, U1),
            u: OVector::zeros_generic(m, U1),
            dx: OVector::zeros_generic(n, U1),
            du: OVector::zeros_generic(m, U1),
            eps: OVector::zeros_generic(n, U1),
            scratch: OVector::zeros_generic(n, U1),
        };
        Ok(SeriesParallel {
            a_m_radius,
            p_norm,
            estimate_bound,
            a_m: self.a_m,
            p,
            q,
            parameterisation: self.parameterisation,
            law: self.law,
            state,
            time: T::zero(),
            work,
        })
    }
}

impl<T, Par, Law, N: Dim, M: Dim, P: Dim> SeriesParallel<T, Par, Law, N, M, P>
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P>,
    Law: AdaptiveLaw<T, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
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
        a_m: OMatrix<T, N, N>,
        parameterisation: Par,
        law: Law,
    ) -> SeriesParallelBuilder<T, Par, Law, N, M, P> {
        let (n, _, p) = parameterisation.shape();
        SeriesParallelBuilder {
            a_m,
            weight: Weight::FromQ(OMatrix::identity_generic(n, n)),
            parameterisation,
            law,
            theta_hat: OVector::zeros_generic(p, U1),
            x_hat: OVector::zeros_generic(n, U1),
            bound: Bound::Default,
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
    ///
    /// # Panics
    /// At run-time sizes, for an `x` or `u` of another length than the
    /// identifier's n and m: a hot path, it does not check. The online
    /// updates check and return [`Error::DimensionMismatch`] instead.
    // Always inlined: it is the body of every integrator stage, and a call
    // returns the whole state rate through memory.
    #[inline(always)]
    pub fn rates(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        state: &IdentifierState<T, N, P, Law::State>,
    ) -> IdentifierState<T, N, P, Law::State> {
        self.rhs().rates((x, u), state)
    }

    /// The parts of the identifier its right-hand side reads.
    #[inline(always)]
    fn rhs(&self) -> Rhs<'_, T, Par, Law, N, M, P> {
        rhs_of!(self)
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
    /// A sample longer than the integrator's stability limit for the
    /// identifier's error dynamics at these signals (theory §7, see
    /// [`stable_step`](Self::stable_step)) is split into as many equal
    /// sub-steps as the limit needs, at most [`MAX_SUBSTEPS`]; a sample within
    /// the limit is one step, exactly as before.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for an `x` or `u` of another size (run-time
    /// sizes only), [`Error::NonFinite`] for a non-finite `x` or `u`, [`Error::NotPositive`]
    /// for a bad `dt`, [`Error::StepUnstable`] for a sample that would need
    /// more than [`MAX_SUBSTEPS`] sub-steps, [`Error::Diverged`] if the step
    /// produced a non-finite state, [`Error::EstimateDiverged`] if θ̂ left the
    /// [divergence bound](SeriesParallelBuilder::estimate_bound), and
    /// [`Error::LostDefiniteness`] if it broke an invariant of the law's state
    /// (a least-squares covariance no longer positive definite). On any error
    /// the identifier's state is left as it was.
    ///
    /// After every (sub-)step the law's [`after_step`](AdaptiveLaw::after_step)
    /// hook is applied, before the divergence bound is checked: covariance
    /// resetting, θ̂ clamped into a projection set, as the
    /// [`Simulation`](crate::Simulation) does after each of its steps.
    ///
    /// For a law with θ̂̇ = ΓΦᵀPε ([`AdaptiveLaw::gradient_gain`]: the
    /// Lyapunov laws) and an explicit Runge–Kutta method
    /// ([`Integrator::EXPLICIT_RUNGE_KUTTA`]), the step integrates x̂ and Φθ̂
    /// instead of x̂ and θ̂ and forms θ̂'s change once at its end (rank one
    /// for the full-matrix form, docs/theory.md §10): the same numbers to
    /// rounding, for about two thirds of the work.
    pub fn update<I: Integrator<T>>(
        &mut self,
        integrator: &mut I,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        dt: T,
    ) -> Result<&OVector<T, P>, Error> {
        self.ensure_sample(("x", x), ("u", u))?;
        check::ensure_finite_vector("x", x)?;
        check::ensure_finite_vector("u", u)?;
        ensure_positive("dt", dt)?;
        let pieces = self.pieces_here(&*integrator, dt, (x, u))?;
        // Both tests are constants after inlining: a law or an integrator
        // without the structure compiles to the full-state path alone.
        if I::EXPLICIT_RUNGE_KUTTA {
            if let Some(gain) = self.law.gradient_gain() {
                // One copy of the step per form of G, so that the stages do
                // not test the form four times per step.
                let next = match self.parameterisation.gram(x, u, gain) {
                    Gram::Scalar(g) => {
                        self.held_steps(integrator, gain, (x, u), dt, pieces, |v| v * g)
                    }
                    Gram::Diagonal(d) => {
                        self.held_steps(integrator, gain, (x, u), dt, pieces, |v| {
                            v.component_mul(&d)
                        })
                    }
                    Gram::Dense(m) => {
                        self.held_steps(integrator, gain, (x, u), dt, pieces, |v| &m * v)
                    }
                }?;
                self.state = next;
                self.time += dt;
                return Ok(&self.state.theta_hat);
            }
        }
        self.advance(integrator, dt, pieces, Hold::Zero(x, u))
    }

    /// Advances the identifier over one sample interval from `(x₀, u₀)` at its
    /// current time to `(x₁, u₁)` a time `dt` later, with x and u interpolated
    /// linearly in between (first-order hold), and returns the new estimate θ̂.
    /// The stability limit is checked at both ends, the interval split as in
    /// [`update`](Self::update), and the law's
    /// [`after_step`](AdaptiveLaw::after_step) hook applied after each sub-step.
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
        start: (&OVector<T, N>, &OVector<T, M>),
        end: (&OVector<T, N>, &OVector<T, M>),
        dt: T,
    ) -> Result<&OVector<T, P>, Error> {
        self.ensure_sample(("x₀", start.0), ("u₀", start.1))?;
        self.ensure_sample(("x₁", end.0), ("u₁", end.1))?;
        check::ensure_finite_vector("x₀", start.0)?;
        check::ensure_finite_vector("u₀", start.1)?;
        check::ensure_finite_vector("x₁", end.0)?;
        check::ensure_finite_vector("u₁", end.1)?;
        ensure_positive("dt", dt)?;
        let pieces = self
            .pieces_here(&*integrator, dt, start)?
            .max(self.pieces_here(&*integrator, dt, end)?);
        let (x0, u0) = (start.0, start.1);
        difference(&mut self.work.dx, end.0, x0);
        difference(&mut self.work.du, end.1, u0);
        self.advance(integrator, dt, pieces, Hold::Linear(x0, u0))
    }

    /// The fastest rate of the identifier's linearised error dynamics at the
    /// measured (x, u) from the current state: ρ(A_m) + n_s² + ω, ω² the law's
    /// [`stiffness`](AdaptiveLaw::stiffness) (theory §7). An estimate, exact
    /// for a normal A_m and scalar gains in the limit of large gain.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(100.0)?);
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par, law).build()?;
    /// // ρ(A_m) = 2; ω = √(γ‖P‖)·|x| = √(100 · 1/4) · 3 = 15
    /// let rate = id.fastest_rate(&Vector2::new(3.0, 0.0), &Vector1::new(0.0));
    /// assert!((rate - 17.0).abs() < 1e-12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Panics
    /// At run-time sizes, for an `x` or `u` of another length than the
    /// identifier's n and m: a hot path, it does not check. The online
    /// updates check and return [`Error::DimensionMismatch`] instead.
    pub fn fastest_rate(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> T {
        let (linear, omega2) = self.rate_parts(x, u);
        linear + omega2.sqrt()
    }

    /// The longest step `integrator` takes stably from the current state at the
    /// measured (x, u): its [stability radius](Integrator::stability_radius)
    /// over [`fastest_rate`](Self::fastest_rate); `None` for an integrator that
    /// states no radius, or for rates of zero.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let law = Lyapunov::new(AdaptationGain::scalar(100.0)?);
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par, law).build()?;
    /// let h = id.stable_step(&Rk4, &Vector2::new(3.0, 0.0), &Vector1::new(0.0)).unwrap();
    /// assert!((h - 2.6 / 17.0).abs() < 1e-12);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Panics
    /// At run-time sizes, for an `x` or `u` of another length than the
    /// identifier's n and m: a hot path, it does not check. The online
    /// updates check and return [`Error::DimensionMismatch`] instead.
    pub fn stable_step<I: Integrator<T>>(
        &self,
        integrator: &I,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
    ) -> Option<T> {
        let radius = constant::<T>(integrator.stability_radius()?);
        let rate = self.fastest_rate(x, u);
        (rate > T::zero()).then(|| radius / rate)
    }

    /// The divergence bound on max |θ̂ᵢ| (see
    /// [`SeriesParallelBuilder::estimate_bound`]), if there is one.
    ///
    /// ```
    /// use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, SeriesParallel};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par, Lyapunov::new(AdaptationGain::scalar(1.0)?)).build()?;
    /// // 10⁶·(1 + max|θ̂(0)| + ρ(A_m)²) with θ̂(0) = 0, ρ(A_m) = 2
    /// assert_eq!(id.estimate_bound(), Some(5e6));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn estimate_bound(&self) -> Option<T> {
        self.estimate_bound
    }

    /// (ρ(A_m), ‖P‖₂): the guard's constants, for the batched loop's
    /// lane-wise pre-test of the same guard.
    #[cfg(feature = "std")]
    pub(crate) fn guard_constants(&self) -> (T, T) {
        (self.a_m_radius, self.p_norm)
    }

    /// x and u of the identifier's sizes: always at static sizes (the check
    /// folds away), checked at run-time sizes, where nalgebra would panic on
    /// a product of mismatched shapes.
    #[inline(always)]
    fn ensure_sample(
        &self,
        (x_name, x): (&'static str, &OVector<T, N>),
        (u_name, u): (&'static str, &OVector<T, M>),
    ) -> Result<(), Error> {
        check::ensure_len(x_name, x, self.state.x_hat.len())?;
        check::ensure_len(u_name, u, self.parameterisation.shape().1.value())
    }

    /// (ρ(A_m) + n_s², ω²) at (x, u) from the current state.
    #[inline]
    fn rate_parts(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> (T, T) {
        self.rate_parts_at(x, u, &self.state)
    }

    /// (ρ(A_m) + n_s², ω²) at (x, u) from `state`.
    #[inline]
    fn rate_parts_at(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        state: &IdentifierState<T, N, P, Law::State>,
    ) -> (T, T) {
        self.rhs().rate_parts((x, u), state, &mut x.clone())
    }

    /// [`fastest_rate`](Self::fastest_rate) from any state (the simulator's).
    #[cfg(feature = "std")]
    pub(crate) fn fastest_rate_at(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        state: &IdentifierState<T, N, P, Law::State>,
    ) -> T {
        let (linear, omega2) = self.rate_parts_at(x, u, state);
        linear + omega2.sqrt()
    }

    /// How many equal sub-steps a sample of `dt` at (x, u) needs to stay
    /// within the stability limit: 1 on the fast path, tested without a
    /// square root as (r − h·a)² ≥ h²·ω². For the batched loop, which
    /// holds the identifier shared.
    #[cfg(feature = "std")]
    #[inline]
    pub(crate) fn pieces<I: Integrator<T>>(
        &self,
        integrator: &I,
        dt: T,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
    ) -> Result<usize, Error> {
        let parts = || self.rate_parts(x, u);
        pieces_for(integrator, dt, self.time, parts)
    }

    /// [`pieces`](Self::pieces) with ε formed in the update's buffer.
    #[inline]
    fn pieces_here<I: Integrator<T>>(
        &mut self,
        integrator: &I,
        dt: T,
        (x, u): (&OVector<T, N>, &OVector<T, M>),
    ) -> Result<usize, Error> {
        let rhs = rhs_of!(self);
        let state = &self.state;
        if static_sizes::<N, M, P>() {
            // A local ε at static sizes, which a law whose stiffness does not
            // read it (the Lyapunov laws) leaves unwritten.
            let mut eps = x.clone();
            return pieces_for(integrator, dt, self.time, || {
                rhs.rate_parts((x, u), state, &mut eps)
            });
        }
        let eps = &mut self.work.eps;
        pieces_for(integrator, dt, self.time, || {
            rhs.rate_parts((x, u), state, eps)
        })
    }
    /// `pieces` integrator steps of `dt / pieces` with (x, u) moving as
    /// `hold` says, in place in the update's buffers. The state is replaced
    /// only on success of the whole sample.
    fn advance<I: Integrator<T>>(
        &mut self,
        integrator: &mut I,
        dt: T,
        pieces: usize,
        hold: Hold<'_, T, N, M>,
    ) -> Result<&OVector<T, P>, Error> {
        let t0 = self.time;
        let h = if pieces == 1 {
            dt
        } else {
            dt / constant::<T>(pieces as f64)
        };
        let rhs = rhs_of!(self);
        // At static sizes the stages are values the compiler keeps in
        // registers (through the buffers they would go through memory, about
        // a third slower at four states); at run-time sizes a value is a
        // heap allocation, so there the stages go into the buffers. The two
        // steps are the same sums (`Integrator::step_in_place`), so the
        // results agree to the bit. The test is a constant.
        if static_sizes::<N, M, P>() {
            let (dx, du) = (&self.work.dx, &self.work.du);
            let mut next = self.state.clone();
            for k in 0..pieces {
                let tk = if k == 0 {
                    t0
                } else {
                    t0 + h * constant::<T>(k as f64)
                };
                let stepped = integrator.step(
                    &mut |t, s: &_| {
                        let (mut x, mut u) = (
                            OVector::zeros_generic(dx.shape_generic().0, U1),
                            OVector::zeros_generic(du.shape_generic().0, U1),
                        );
                        hold.write(((t - t0) / dt, dx, du), (&mut x, &mut u));
                        rhs.rates((&x, &u), s)
                    },
                    tk,
                    &next,
                    h,
                );
                if !stepped.all_finite() {
                    return Err(Error::Diverged {
                        name: "identifier state",
                        time: to_f64(tk),
                    });
                }
                next = stepped;
                rhs.after_substep(&mut next, tk)?;
            }
            self.state = next;
            self.time += dt;
            return Ok(&self.state.theta_hat);
        }
        let Work {
            next,
            steps,
            x,
            u,
            dx,
            du,
            eps,
            scratch,
        } = &mut self.work;
        next.assign(&self.state);
        for k in 0..pieces {
            let tk = if k == 0 {
                t0
            } else {
                t0 + h * constant::<T>(k as f64)
            };
            integrator.step_in_place(
                &mut |t, s: &_, out: &mut _| {
                    hold.write(((t - t0) / dt, dx, du), (x, u));
                    rhs.rates_into((x, u), s, out, eps, scratch);
                },
                tk,
                next,
                h,
                steps,
            );
            if !next.all_finite() {
                return Err(Error::Diverged {
                    name: "identifier state",
                    time: to_f64(tk),
                });
            }
            rhs.after_substep(next, tk)?;
        }
        core::mem::swap(&mut self.state, &mut self.work.next);
        self.time += dt;
        Ok(&self.state.theta_hat)
    }

    /// The held update's `pieces` sub-steps of `dt / pieces` on the reduced
    /// state of docs/theory.md §10, for a law with θ̂̇ = ΓΦᵀPε
    /// ([`AdaptiveLaw::gradient_gain`]) and an explicit Runge–Kutta method;
    /// `gram` applies G = ΦΓΦᵀ.
    ///
    /// With x and u held, Φ is constant over the step, so θ̂ enters x̂̇ only
    /// through z = Φθ̂, which moves at ż = GPε with G = ΦΓΦᵀ
    /// ([`Parameterisation::gram`]); a third part s with ṡ = Pε collects the
    /// method's weighted sum of the stages' Pε, and θ̂'s change over the
    /// step is ΓΦᵀs: the same combination of the same stage rates as on the
    /// full state, so the same numbers to rounding. For the full-matrix form
    /// with Γ = γI that change is the rank-one γ·s·xᵀ. The reduced state is
    /// the N × 3 matrix [x̂ z s].
    #[inline(always)]
    fn held_steps<I: Integrator<T>>(
        &self,
        integrator: &mut I,
        gain: &crate::law::AdaptationGain<T, P>,
        (x, u): (&OVector<T, N>, &OVector<T, M>),
        dt: T,
        pieces: usize,
        gram: impl Fn(&OVector<T, N>) -> OVector<T, N>,
    ) -> Result<IdentifierState<T, N, P, Law::State>, Error> {
        let t0 = self.time;
        let h = if pieces == 1 {
            dt
        } else {
            dt / constant::<T>(pieces as f64)
        };
        let (n, _) = x.shape_generic();
        // Everything that depends on (x, u) alone, once per sample.
        let known = self.parameterisation.known(x, u);
        let n2 = self.law.normalisation(x, u);
        let mut next = self.state.clone();
        for k in 0..pieces {
            let tk = if k == 0 {
                t0
            } else {
                t0 + h * constant::<T>(k as f64)
            };
            // Columns x̂, z, s: one contiguous block, so that the stage sums
            // are one loop over 3N numbers.
            let mut start = OMatrix::<T, N, U3>::zeros_generic(n, U3);
            start.set_column(0, &next.x_hat);
            start.set_column(1, &self.parameterisation.apply(x, u, &next.theta_hat));
            let stepped = integrator.step(
                &mut |_t, s: &OMatrix<T, N, U3>| {
                    // The terms of `rates`, in its order, with Φθ̂ read from z.
                    let eps = x - s.fixed_columns::<1>(0);
                    let mut x_hat_dot = &known + s.fixed_columns::<1>(1) - &self.a_m * &eps;
                    if n2 != T::zero() {
                        x_hat_dot.axpy(n2, &eps, T::one());
                    }
                    let p_eps = &self.p * &eps;
                    let mut rate = OMatrix::<T, N, U3>::zeros_generic(n, U3);
                    rate.set_column(0, &x_hat_dot);
                    rate.set_column(1, &gram(&p_eps));
                    rate.set_column(2, &p_eps);
                    rate
                },
                tk,
                &start,
                h,
            );
            next.x_hat = stepped.fixed_columns::<1>(0).into_owned();
            let sum: OVector<T, N> = stepped.fixed_columns::<1>(2).into_owned();
            // θ̂ += ΓΦᵀs, with Γ applied where the law applies it.
            let change = match gain {
                crate::law::AdaptationGain::Scalar(g) => {
                    self.parameterisation.apply_transpose(x, u, &(sum * *g))
                }
                gain => gain.apply(&self.parameterisation.apply_transpose(x, u, &sum)),
            };
            next.theta_hat += change;
            // Without a discrete part, one pass over θ̂ decides both checks:
            // |θ̂ᵢ| ≤ bound fails for NaN and ±∞. The errors are told apart,
            // in the order of the full-state path, only when it fails.
            if let (false, Some(bound)) = (Law::HAS_AFTER_STEP, self.estimate_bound) {
                let within = next
                    .theta_hat
                    .iter()
                    .fold(true, |ok, v| ok & (v.abs() <= bound));
                if within && next.x_hat.all_finite() && next.law.all_finite() {
                    continue;
                }
            }
            if !next.all_finite() {
                return Err(Error::Diverged {
                    name: "identifier state",
                    time: to_f64(tk),
                });
            }
            self.rhs().after_substep(&mut next, tk)?;
        }
        Ok(next)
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
    /// [`Error::NonFinite`] if the new state has a non-finite entry,
    /// [`Error::DimensionMismatch`] if x̂, θ̂ or the law's state (least
    /// squares' Γ and filters, part by part, rows and columns) has another
    /// size (possible only at run-time sizes), [`Error::OutsideSet`] for a θ̂ outside the law's
    /// projection set ([`AdaptiveLaw::check_start`]: the run goes on from
    /// it as from a θ̂(0)); the state is then left unchanged.
    pub fn set_state(&mut self, state: IdentifierState<T, N, P, Law::State>) -> Result<(), Error> {
        check::ensure_len("x̂", &state.x_hat, self.state.x_hat.len())?;
        check::ensure_len("θ̂", &state.theta_hat, self.state.theta_hat.len())?;
        // The law's state (least squares' filters and Γ) by the shape of
        // each part: a Γ or a filter of another shape would panic in the
        // next update, even with as many components.
        if let Some((expected, found)) = state.law.size_mismatch(&self.state.law) {
            return Err(Error::DimensionMismatch {
                name: "the law's state (the rows or columns of a part)",
                expected,
                found,
            });
        }
        if !state.all_finite() {
            ensure_finite("x̂", &state.x_hat)?;
            ensure_finite("θ̂", &state.theta_hat)?;
            return Err(Error::NonFinite {
                name: "law state",
                index: 0,
            });
        }
        self.law.check_start(&state.theta_hat)?;
        self.state = state;
        Ok(())
    }

    /// Puts back a state this identifier's own run produced (a simulation's
    /// end, a discrete correction): of its sizes by construction, and where
    /// the run left it, which a law without a clamp may leave outside its
    /// set. What the run computed is the outcome, not an error.
    #[cfg(feature = "std")]
    pub(crate) fn restore_state(&mut self, state: IdentifierState<T, N, P, Law::State>) {
        self.state = state;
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
    pub fn estimate(&self) -> &OVector<T, P> {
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
    pub fn matrices(&self) -> (OMatrix<T, N, N>, OMatrix<T, N, M>) {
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
    pub fn a_m(&self) -> &OMatrix<T, N, N> {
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
    pub fn p(&self) -> &OMatrix<T, N, N> {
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
    pub fn q(&self) -> &OMatrix<T, N, N> {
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
    /// a Lyapunov function; `None` too for an x, x̂, θ̂ or θ of another size
    /// than the identifier's (possible only at run-time sizes).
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
        x: &OVector<T, N>,
        state: &IdentifierState<T, N, P, Law::State>,
        theta: &OVector<T, P>,
    ) -> Option<T> {
        let (n, p) = (self.state.x_hat.len(), self.state.theta_hat.len());
        if x.len() != n || state.x_hat.len() != n || state.theta_hat.len() != p || theta.len() != p
        {
            return None;
        }
        let eps = x - &state.x_hat;
        self.law
            .lyapunov(&self.p, &eps, &(&state.theta_hat - theta), &state.law)
    }
}

/// max |λᵢ(a)|, from the eigenvalues (the largest absolute row sum, an upper
/// bound, should the QR iteration not converge).
fn spectral_radius<T: Scalar, N: Dim>(a: &OMatrix<T, N, N>) -> T
where
    DefaultAllocator: Shapes<N, N, N>,
{
    match crate::linalg::eigenvalues(a) {
        Some((re, im)) => re
            .iter()
            .zip(im.iter())
            .map(|(r, i)| (*r * *r + *i * *i).sqrt())
            .fold(T::zero(), |m, v| if v > m { v } else { m }),
        None => a
            .row_iter()
            .map(|r| r.iter().fold(T::zero(), |s, v| s + v.abs()))
            .fold(T::zero(), |m, v| if v > m { v } else { m }),
    }
}

/// The sub-steps of a sample of `dt` at time `time` for the rate parts
/// (ρ(A_m) + n_s², ω²) that `parts` gives, as [`SeriesParallel::pieces`].
#[inline]
fn pieces_for<T: Scalar, I: Integrator<T>>(
    integrator: &I,
    dt: T,
    time: T,
    parts: impl FnOnce() -> (T, T),
) -> Result<usize, Error> {
    let Some(radius) = integrator.stability_radius() else {
        return Ok(1);
    };
    let radius = constant::<T>(radius);
    let (linear, omega2) = parts();
    let slack = radius - dt * linear;
    if slack >= T::zero() && slack * slack >= dt * dt * omega2 {
        return Ok(1);
    }
    let rate = linear + omega2.sqrt();
    let needed = num_traits::Float::ceil(to_f64(dt * rate / radius));
    if needed.is_finite() && needed <= MAX_SUBSTEPS as f64 {
        Ok((needed as usize).max(1))
    } else {
        Err(Error::StepUnstable {
            name: "dt",
            step: to_f64(dt),
            limit: to_f64(radius / rate),
            time: to_f64(time),
        })
    }
}

// ---------------------------------------------------------------------------
// Aliases: common identifiers without six type parameters
// ---------------------------------------------------------------------------

/// A [`SeriesParallel`] identifier of the whole A (B known, [`FullMatrix`](crate::FullMatrix))
/// with the [`Lyapunov`](crate::Lyapunov) law, the paper's (3.3)–(3.5); `P = N·N`.
///
/// ```
/// use adaptid_core::{AdaptationGain, FullMatrix, FullMatrixIdentifier, Lyapunov, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1};
/// let par = FullMatrix::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
/// let id: FullMatrixIdentifier<f64, 2, 1, 4> =
///     SeriesParallel::builder(-5.0 * Matrix2::identity(), par, law).build()?;
/// assert_eq!(id.estimate().len(), 4);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub type FullMatrixIdentifier<T, const N: usize, const M: usize, const P: usize> =
    crate::SeriesParallel<T, crate::FullMatrix<T, N, M, P>, crate::Lyapunov<T, P>, N, M, P>;

/// A [`SeriesParallel`] identifier of every entry of A and B
/// ([`FullAB`](crate::FullAB)) with the [`Lyapunov`](crate::Lyapunov) law;
/// `P = N·N + N·M`.
///
/// ```
/// use adaptid_core::{AdaptationGain, FullAB, FullABIdentifier, Lyapunov, SeriesParallel};
/// use nalgebra::Matrix2;
/// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
/// let id: FullABIdentifier<f64, 2, 1, 6> =
///     SeriesParallel::builder(-5.0 * Matrix2::identity(), FullAB::new(), law).build()?;
/// assert_eq!(id.estimate().len(), 6);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub type FullABIdentifier<T, const N: usize, const M: usize, const P: usize> =
    crate::SeriesParallel<T, crate::FullAB<T, N, M, P>, crate::Lyapunov<T, P>, N, M, P>;

/// A [`SeriesParallel`] identifier of selected entries of A and B
/// ([`Masked`](crate::Masked)) with the [`Lyapunov`](crate::Lyapunov) law.
///
/// ```
/// use adaptid_core::{param::Entry, AdaptationGain, Lyapunov, Masked, MaskedIdentifier, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1};
/// // ẋ₁ = x₂ known; the dynamics row and the input gain unknown.
/// let (a0, b0) = (Matrix2::new(0.0, 1.0, 0.0, 0.0), Matrix2x1::zeros());
/// let par = Masked::new(a0, b0, [Entry::A(1, 0), Entry::A(1, 1), Entry::B(1, 0)])?;
/// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
/// let id: MaskedIdentifier<f64, 2, 1, 3> =
///     SeriesParallel::builder(-5.0 * Matrix2::identity(), par, law).build()?;
/// assert_eq!(id.estimate().len(), 3);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub type MaskedIdentifier<T, const N: usize, const M: usize, const P: usize> =
    crate::SeriesParallel<T, crate::Masked<T, N, M, P>, crate::Lyapunov<T, P>, N, M, P>;

/// A [`SeriesParallel`] identifier of a model affine in θ
/// ([`Affine`](crate::Affine)) with the [`Lyapunov`](crate::Lyapunov) law.
///
/// ```
/// use adaptid_core::{AdaptationGain, Affine, AffineIdentifier, Lyapunov, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1};
/// // q̈ = −k q + g u with θ = (k, g)
/// let par = Affine::new(
///     Matrix2::new(0.0, 1.0, 0.0, 0.0), Matrix2x1::zeros(),
///     [Matrix2::new(0.0, 0.0, -1.0, 0.0), Matrix2::zeros()],
///     [Matrix2x1::zeros(), Matrix2x1::new(0.0, 1.0)],
/// )?;
/// let law = Lyapunov::new(AdaptationGain::scalar(1.0)?);
/// let id: AffineIdentifier<f64, 2, 1, 2> =
///     SeriesParallel::builder(-5.0 * Matrix2::identity(), par, law).build()?;
/// assert_eq!(id.estimate().len(), 2);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub type AffineIdentifier<T, const N: usize, const M: usize, const P: usize> =
    crate::SeriesParallel<T, crate::Affine<T, N, M, P>, crate::Lyapunov<T, P>, N, M, P>;

/// A [`SeriesParallel`] identifier with the
/// [`NormalisedLyapunov`](crate::NormalisedLyapunov) law, for any parameterisation `Par`.
///
/// ```
/// use adaptid_core::{AdaptationGain, FullMatrix, NormalisedLyapunov, NormalisedLyapunovIdentifier, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1};
/// let par = FullMatrix::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = NormalisedLyapunov::new(AdaptationGain::scalar(1.0)?, 0.1)?;
/// let id: NormalisedLyapunovIdentifier<f64, FullMatrix<f64, 2, 1, 4>, 2, 1, 4> =
///     SeriesParallel::builder(-5.0 * Matrix2::identity(), par, law).build()?;
/// assert_eq!(id.estimate().len(), 4);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub type NormalisedLyapunovIdentifier<T, Par, const N: usize, const M: usize, const P: usize> =
    crate::SeriesParallel<T, Par, crate::NormalisedLyapunov<T, P>, N, M, P>;

/// A [`SeriesParallel`] identifier with the
/// [`NormalisedGradient`](crate::NormalisedGradient) law on the filtered model,
/// for any parameterisation `Par`.
///
/// ```
/// use adaptid_core::{AdaptationGain, FullMatrix, NormalisedGradient, NormalisedGradientIdentifier, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1};
/// let par = FullMatrix::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = NormalisedGradient::new(AdaptationGain::scalar(1.0)?, 2.0, 1.0)?;
/// let id: NormalisedGradientIdentifier<f64, FullMatrix<f64, 2, 1, 4>, 2, 1, 4> =
///     SeriesParallel::builder(-5.0 * Matrix2::identity(), par, law).build()?;
/// assert_eq!(id.estimate().len(), 4);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub type NormalisedGradientIdentifier<T, Par, const N: usize, const M: usize, const P: usize> =
    crate::SeriesParallel<T, Par, crate::NormalisedGradient<T, P>, N, M, P>;

/// A [`SeriesParallel`] identifier with the [`LeastSquares`](crate::LeastSquares)
/// law on the filtered model, for any parameterisation `Par`.
///
/// ```
/// use adaptid_core::{FullMatrix, LeastSquares, LeastSquaresIdentifier, SeriesParallel};
/// use nalgebra::{Matrix2, Matrix2x1, Matrix4};
/// let par = FullMatrix::new(Matrix2x1::new(0.0, 1.0))?;
/// let law = LeastSquares::new(10.0 * Matrix4::identity(), 2.0, 1.0)?;
/// let id: LeastSquaresIdentifier<f64, FullMatrix<f64, 2, 1, 4>, 2, 1, 4> =
///     SeriesParallel::builder(-5.0 * Matrix2::identity(), par, law).build()?;
/// assert_eq!(id.estimate().len(), 4);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub type LeastSquaresIdentifier<T, Par, const N: usize, const M: usize, const P: usize> =
    crate::SeriesParallel<T, Par, crate::LeastSquares<T, P>, N, M, P>;
