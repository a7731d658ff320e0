//! Property tests of the laws on the filtered model (theory §3) and of the
//! projections (theory §4), through the generic certificate check of
//! `common::check_certificate` (chain rule vs difference of V vs certified).
//!
//! 1. **Pointwise.** At random λ, α, plants A(θ), B, filter states ξ, η, input u
//!    and estimates θ̂, with x = (λI + A)ξ + Bη so that z = Φ_f θ holds exactly
//!    (the ideal filtered model, reached from x(0) = 0), for the normalised
//!    gradient (V̇ = −|Φ_fθ̃|²/m²), pure least squares (same V̇ for
//!    V = θ̃ᵀΓ⁻¹θ̃ with a random SPD covariance Γ) and least squares with
//!    forgetting, active or not (−βV more while tr Γ < R₀).
//! 2. **Projections.** With θ inside a random ball or box and θ̂ on its boundary
//!    or inside it: V̇ ≤ the base certificate ≤ 0 (least squares with a full Γ,
//!    the normalised gradient and the series-parallel Lyapunov law as bases),
//!    and the projected rate does not point out of the set.
//! 3. **Trajectories.** RK4 runs of plant + identifier from x(0) = 0: V does not
//!    increase (per step, up to a stated tolerance) and decreases overall.
//! 4. **The foundation's laws** (`Lyapunov`, `NormalisedLyapunov`) pass the same
//!    generic check.
//! 5. **Negative controls.** A gradient law that drops its normalisation m² fails
//!    the pointwise check; a naive box clamp breaks the least-squares bound; a
//!    `Masked` whose regressor columns are shifted by one against its
//!    `matrices` fails the pointwise check of both laws (64 of 64 points) and
//!    the trajectory check (8 of 8 runs).
//!
//! Properties 1 and 3 run for every parameterisation: the full matrix (the
//! `for_sizes!` modules) and, through `common::forms`, `FullAB`, `Masked` with
//! random distinct entries and `Affine` with random directions, each built
//! around the case's plant (`for_forms!` at N = 2, 3; `for_run_forms!` on the
//! oscillator of the trajectory check).
//!
//! Case counts are CI-sized; `PROPTEST_CASES` overrides them.

mod common;

use adaptid_core::filtered::Forgetting;
use adaptid_core::law::{CertificatePoint, Signals};
use adaptid_core::robust::Modified;
use adaptid_core::testing::WithoutAfterStep;
use adaptid_core::{
    AdaptationGain, AdaptiveLaw, FullMatrix, Lyapunov, LyapunovCertificate, Parameterisation,
    PerChannel, Rk4, SeriesParallel, Simulation, Sinusoid, SumOfSinusoids, Termination,
};
use adaptid_core::{BallProjection, BoxProjection};
use adaptid_core::{LeastSquares, NormalisedGradient};
use common::forms::{self, Form, Shifted, Slip};
use common::{check_certificate, fail, log_uniform, matrix, spd, vector};
use nalgebra::{DMatrix, SMatrix, SVector};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{TestCaseError, TestRunner};

const POINT_CASES: u32 = 128;
const TRAJECTORY_CASES: u32 = 8;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        ..ProptestConfig::default()
    }
}

fn lambda_min<const R: usize>(m: &SMatrix<f64, R, R>) -> f64 {
    DMatrix::from_column_slice(R, R, m.as_slice())
        .symmetric_eigenvalues()
        .min()
}

/// A random point on the ideal filtered model.
#[derive(Debug, Clone)]
struct FilterCase<const N: usize, const M: usize, const P: usize> {
    lambda: f64,
    alpha: f64,
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, M>,
    xi: SVector<f64, N>,
    eta: SVector<f64, M>,
    u: SVector<f64, M>,
    x_hat: SVector<f64, N>,
    theta_hat: SVector<f64, P>,
    /// The covariance Γ (least squares) or the gain (gradient).
    gamma: SMatrix<f64, P, P>,
    /// β of forgetting, and R₀ as a multiple of tr Γ (< 1: inactive).
    beta: f64,
    bound_factor: f64,
    /// Selects the position of θ̂ in the projection sets.
    placement: SVector<f64, P>,
    /// The sets' size.
    size: f64,
}

fn filter_case<const N: usize, const M: usize, const P: usize>(
) -> impl Strategy<Value = FilterCase<N, M, P>> {
    (
        (log_uniform(-1.0, 1.0), log_uniform(-3.0, 0.0)),
        (matrix::<N, N>(-3.0, 3.0), matrix::<N, M>(-2.0, 2.0)),
        (
            vector::<N>(-2.0, 2.0),
            vector::<M>(-2.0, 2.0),
            vector::<M>(-3.0, 3.0),
            vector::<N>(-3.0, 3.0),
            vector::<P>(-3.0, 3.0),
        ),
        (spd::<P>(), log_uniform(-1.0, 1.0)),
        (log_uniform(-2.0, 0.0), prop_oneof![Just(0.5), Just(2.0)]),
        (vector::<P>(-1.5, 1.5), log_uniform(-1.0, 0.5)),
    )
        .prop_map(
            |(
                (lambda, alpha),
                (a, b),
                (xi, eta, u, x_hat, theta_hat),
                (s, g),
                (beta, bound_factor),
                (placement, size),
            )| FilterCase {
                lambda,
                alpha,
                a,
                b,
                xi,
                eta,
                u,
                x_hat,
                theta_hat,
                gamma: s * g,
                beta,
                bound_factor,
                placement,
                size,
            },
        )
}

impl<const N: usize, const M: usize, const P: usize> FilterCase<N, M, P> {
    fn theta(&self) -> SVector<f64, P> {
        FullMatrix::<f64, N, M, P>::encode(&self.a)
    }
    /// x on the ideal model: z = x − λξ − Bη = Aξ, i.e. x = (λI + A)ξ + Bη.
    fn x(&self) -> SVector<f64, N> {
        (SMatrix::<f64, N, N>::identity() * self.lambda + self.a) * self.xi + self.b * self.eta
    }
    fn x_dot(&self) -> SVector<f64, N> {
        self.a * self.x() + self.b * self.u
    }
    fn par(&self) -> FullMatrix<f64, N, M, P> {
        FullMatrix::new(self.b).unwrap()
    }
    /// A ball containing θ, with θ̂ on its boundary (placement[0] > 0) or inside.
    fn ball(&self) -> (BallProjection<f64, P>, SVector<f64, P>) {
        let theta = self.theta();
        let r = self.size * (1.0 + theta.norm());
        let offset = self.placement.normalize() * (0.9 * r * self.placement[0].abs() / 1.5);
        let centre = theta + offset;
        let direction = (self.theta_hat - centre).normalize();
        let on_boundary = self.placement[P - 1] > 0.0;
        let theta_hat = if on_boundary {
            // 1e-12 out, so that rounding does not put it just inside
            centre + direction * (r * (1.0 + 1e-12))
        } else {
            centre + direction * (0.5 * r)
        };
        (BallProjection::new(centre, r).unwrap(), theta_hat)
    }
    /// A box containing θ, with components of θ̂ at the lower bound, the upper
    /// bound or inside, as placement selects.
    fn boxed(&self) -> (BoxProjection<f64, P>, SVector<f64, P>) {
        let theta = self.theta();
        let lo = theta - SVector::from_fn(|i, _| self.size * (0.2 + self.xi[i % N].abs()));
        let hi = theta + SVector::from_fn(|i, _| self.size * (0.2 + self.u[i % M].abs()));
        let theta_hat = SVector::from_fn(|i, _| match self.placement[i] {
            p if p < -0.5 => lo[i],
            p if p > 0.5 => hi[i],
            p => lo[i] + (hi[i] - lo[i]) * (p + 0.5),
        });
        (BoxProjection::new(lo, hi).unwrap(), theta_hat)
    }
}

/// Γ ± τΓ̇ stays positive definite for τ ≤ 10⁻² λ_min(Γ)/‖Γ̇‖_F.
fn tau_for_covariance<const P: usize>(
    gamma: &SMatrix<f64, P, P>,
    gamma_dot: &SMatrix<f64, P, P>,
) -> f64 {
    1e-2 * lambda_min(gamma) / gamma_dot.norm().max(f64::MIN_POSITIVE)
}

type LsIdentifier<Par, const N: usize, const M: usize, const P: usize> =
    SeriesParallel<f64, Par, LeastSquares<f64, P>, N, M, P>;
type LsState<const N: usize, const M: usize, const P: usize> = adaptid_core::IdentifierState<
    f64,
    N,
    P,
    adaptid_core::filtered::LeastSquaresState<
        f64,
        nalgebra::Const<N>,
        nalgebra::Const<M>,
        nalgebra::Const<P>,
    >,
>;

fn ls_identifier<const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
    forgetting: bool,
    theta_hat: SVector<f64, P>,
) -> Result<
    (
        LsIdentifier<FullMatrix<f64, N, M, P>, N, M, P>,
        LsState<N, M, P>,
    ),
    TestCaseError,
> {
    ls_identifier_with(c, c.par(), forgetting, theta_hat)
}

/// [`ls_identifier`] for any parameterisation.
fn ls_identifier_with<Par, const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
    par: Par,
    forgetting: bool,
    theta_hat: SVector<f64, P>,
) -> Result<(LsIdentifier<Par, N, M, P>, LsState<N, M, P>), TestCaseError>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    let mut law = LeastSquares::new(c.gamma, c.lambda, c.alpha).map_err(fail)?;
    if forgetting {
        let bound = c.bound_factor * c.gamma.trace();
        law = law.with_forgetting(Forgetting::new(c.beta, bound).map_err(fail)?);
    }
    let id = SeriesParallel::builder(-SMatrix::<f64, N, N>::identity(), par, law)
        .initial_estimate(theta_hat)
        .initial_state(c.x_hat)
        .build()
        .map_err(fail)?;
    let mut state = *id.state();
    state.law.filter.xi = c.xi;
    state.law.filter.eta = c.eta;
    state.law.gamma = c.gamma;
    Ok((id, state))
}

/// A parameterisation with its θ and plant (A, B) = (A(θ), B(θ)), and the
/// signals of the ideal filtered model at a [`FilterCase`]'s filter state.
#[derive(Debug, Clone)]
struct Model<Par, const N: usize, const M: usize, const P: usize> {
    par: Par,
    theta: SVector<f64, P>,
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, M>,
}

impl<Par, const N: usize, const M: usize, const P: usize> Model<Par, N, M, P>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> + Clone,
{
    fn new(par: Par, theta: SVector<f64, P>) -> Self {
        let (a, b) = par.matrices(&theta);
        Self { par, theta, a, b }
    }
    /// x on the ideal model, x = λξ + A(θ)ξ + B(θ)η, so that
    /// z = x − λξ − f₀(ξ, η) = Φ(ξ, η)θ.
    fn x(&self, c: &FilterCase<N, M, P>) -> SVector<f64, N> {
        (SMatrix::<f64, N, N>::identity() * c.lambda + self.a) * c.xi + self.b * c.eta
    }
    fn x_dot(&self, c: &FilterCase<N, M, P>) -> SVector<f64, N> {
        self.a * self.x(c) + self.b * c.u
    }
}

/// The full-matrix model of a case: θ = vec A, B known (its own methods).
fn full_matrix_model<const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
) -> Model<FullMatrix<f64, N, M, P>, N, M, P> {
    Model::new(c.par(), c.theta())
}

/// The model of `form` built around the case's plant.
fn form_model<F, const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
    form: &F,
) -> Model<F::Par, N, M, P>
where
    F: Form<N, M, P>,
{
    let (par, theta) = form.build(&c.a, &c.b);
    Model::new(par, theta)
}

fn check_ls<const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
    forgetting: bool,
) -> Result<(), TestCaseError> {
    check_ls_with(c, &full_matrix_model(c), forgetting)
}

/// Least squares (with forgetting, active or not, if `forgetting`) at the
/// case's point of `model`'s ideal filtered model.
fn check_ls_with<Par, const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
    model: &Model<Par, N, M, P>,
    forgetting: bool,
) -> Result<(), TestCaseError>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> + Clone,
{
    let (id, state) = ls_identifier_with(c, model.par.clone(), forgetting, c.theta_hat)?;
    let (x, x_dot) = (model.x(c), model.x_dot(c));
    let rates = id.rates(&x, &c.u, &state);
    let tau = tau_for_covariance(&state.law.gamma, &rates.law.gamma);
    let m = check_certificate(&id, &state, &x, &c.u, &x_dot, &model.theta, tau)?;
    // The theory's rate, computed independently of the law.
    let phi = model.par.regressor(&c.xi, &c.eta);
    let m2 = 1.0 + c.alpha * phi.norm_squared();
    let tt = c.theta_hat - model.theta;
    let mut theory = -(phi * tt).norm_squared() / m2;
    if forgetting && c.bound_factor > 1.0 {
        theory -= c.beta * tt.dot(&c.gamma.cholesky().unwrap().solve(&tt));
    }
    prop_assert!(
        (m.certified - theory).abs() <= common::RTOL * m.scale,
        "certified {:e} vs theory {theory:e}",
        m.certified
    );
    Ok(())
}

fn check_gradient<const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
) -> Result<(), TestCaseError> {
    check_gradient_with(c, &full_matrix_model(c))
}

/// The normalised gradient (full Γ) at the case's point of `model`'s ideal
/// filtered model.
fn check_gradient_with<Par, const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
    model: &Model<Par, N, M, P>,
) -> Result<(), TestCaseError>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> + Clone,
{
    let law = NormalisedGradient::new(
        AdaptationGain::full(c.gamma).map_err(fail)?,
        c.lambda,
        c.alpha,
    )
    .map_err(fail)?;
    let id = SeriesParallel::builder(-SMatrix::<f64, N, N>::identity(), model.par.clone(), law)
        .initial_estimate(c.theta_hat)
        .initial_state(c.x_hat)
        .build()
        .map_err(fail)?;
    let mut state = *id.state();
    state.law.xi = c.xi;
    state.law.eta = c.eta;
    let m = check_certificate(
        &id,
        &state,
        &model.x(c),
        &c.u,
        &model.x_dot(c),
        &model.theta,
        f64::INFINITY,
    )?;
    let phi = model.par.regressor(&c.xi, &c.eta);
    let theory =
        -(phi * (c.theta_hat - model.theta)).norm_squared() / (1.0 + c.alpha * phi.norm_squared());
    prop_assert!((m.certified - theory).abs() <= common::RTOL * m.scale);
    Ok(())
}

/// Projection of least squares (full Γ) onto a ball or a box containing θ.
fn check_ls_projection<const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
    ball: bool,
) -> Result<(), TestCaseError> {
    let base = LeastSquares::new(c.gamma, c.lambda, c.alpha).map_err(fail)?;
    macro_rules! run {
        ($set:expr, $theta_hat:expr, $outward:expr) => {{
            let id = SeriesParallel::builder(
                -SMatrix::<f64, N, N>::identity(),
                c.par(),
                Modified::new(base.clone(), $set),
            )
            .initial_estimate($theta_hat)
            .initial_state(c.x_hat)
            .build()
            .map_err(fail)?;
            let mut state = *id.state();
            state.law.filter.xi = c.xi;
            state.law.filter.eta = c.eta;
            state.law.gamma = c.gamma;
            let rates = id.rates(&c.x(), &c.u, &state);
            let tau = tau_for_covariance(&state.law.gamma, &rates.law.gamma);
            let m = check_certificate(&id, &state, &c.x(), &c.u, &c.x_dot(), &c.theta(), tau)?;
            let outward: f64 = $outward(&rates.theta_hat);
            prop_assert!(
                outward <= 1e-9 * rates.theta_hat.norm(),
                "projected rate points out of the set: {outward:e}"
            );
            m
        }};
    }
    if ball {
        let (set, theta_hat) = c.ball();
        let (centre, r) = (*set.centre(), set.radius());
        let w = theta_hat - centre;
        run!(set, theta_hat, |d: &SVector<f64, P>| if w.norm() >= r {
            w.dot(d) / w.norm()
        } else {
            f64::NEG_INFINITY
        });
    } else {
        let (set, theta_hat) = c.boxed();
        let (lo, hi) = (*set.lower(), *set.upper());
        run!(set, theta_hat, |d: &SVector<f64, P>| (0..P)
            .map(|i| if theta_hat[i] >= hi[i] {
                d[i]
            } else if theta_hat[i] <= lo[i] {
                -d[i]
            } else {
                f64::NEG_INFINITY
            })
            .fold(f64::NEG_INFINITY, f64::max));
    }
    Ok(())
}

/// The series-parallel Lyapunov law with a diagonal Γ, projected onto a box.
fn check_lyapunov_box<const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
) -> Result<(), TestCaseError> {
    let (set, theta_hat) = c.boxed();
    let gain = AdaptationGain::diagonal(c.gamma.diagonal()).map_err(fail)?;
    let id = SeriesParallel::builder(
        -2.0 * SMatrix::<f64, N, N>::identity(),
        c.par(),
        Modified::new(Lyapunov::new(gain), set),
    )
    .initial_estimate(theta_hat)
    .initial_state(c.x_hat)
    .build()
    .map_err(fail)?;
    let state = *id.state();
    check_certificate(
        &id,
        &state,
        &c.x(),
        &c.u,
        &c.x_dot(),
        &c.theta(),
        f64::INFINITY,
    )?;
    Ok(())
}

/// The foundation's two series-parallel laws through the same generic check
/// (their own file checks them further against the theory's formulas).
fn check_series_parallel_laws<const N: usize, const M: usize, const P: usize>(
    c: &FilterCase<N, M, P>,
) -> Result<(), TestCaseError> {
    let gain = AdaptationGain::full(c.gamma).map_err(fail)?;
    let plain = SeriesParallel::builder(
        -2.0 * SMatrix::<f64, N, N>::identity(),
        c.par(),
        Lyapunov::new(gain.clone()),
    )
    .initial_estimate(c.theta_hat)
    .initial_state(c.x_hat)
    .build()
    .map_err(fail)?;
    let state = *plain.state();
    check_certificate(
        &plain,
        &state,
        &c.x(),
        &c.u,
        &c.x_dot(),
        &c.theta(),
        f64::INFINITY,
    )?;
    let normalised = SeriesParallel::builder(
        -2.0 * SMatrix::<f64, N, N>::identity(),
        c.par(),
        adaptid_core::NormalisedLyapunov::new(gain, c.alpha).map_err(fail)?,
    )
    .initial_estimate(c.theta_hat)
    .initial_state(c.x_hat)
    .build()
    .map_err(fail)?;
    let state = *normalised.state();
    check_certificate(
        &normalised,
        &state,
        &c.x(),
        &c.u,
        &c.x_dot(),
        &c.theta(),
        f64::INFINITY,
    )?;
    Ok(())
}

/// θ̂̇ = ΓΦ_fᵀe (no m²) with the gradient's certificate: a plausible bug.
struct DropsNormalisation<const P: usize>(NormalisedGradient<f64, P>);

impl<const N: usize, const M: usize, const P: usize>
    AdaptiveLaw<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
    for DropsNormalisation<P>
{
    type State = adaptid_core::filtered::FilterState<f64, nalgebra::Const<N>, nalgebra::Const<M>>;
    fn initial_state(
        &self,
        _shape: (nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>),
    ) -> Self::State {
        Self::State::default()
    }
    fn rates<
        Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        s: &Signals<'_, f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>, Par>,
        state: &Self::State,
    ) -> (SVector<f64, P>, Self::State) {
        let (rate, dot) = self.0.rates(s, state);
        let f = self.0.filtered(s.parameterisation, state, s.x, s.theta_hat);
        (rate * f.m2, dot)
    }
    fn lyapunov(
        &self,
        p: &SMatrix<f64, N, N>,
        e: &SVector<f64, N>,
        t: &SVector<f64, P>,
        s: &Self::State,
    ) -> Option<f64> {
        AdaptiveLaw::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::lyapunov(
            &self.0, p, e, t, s,
        )
    }
}

impl<const N: usize, const M: usize, const P: usize>
    LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
    for DropsNormalisation<P>
{
    fn lyapunov_rate<
        Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        at: &CertificatePoint<
            '_,
            f64,
            nalgebra::Const<N>,
            nalgebra::Const<M>,
            nalgebra::Const<P>,
            Self::State,
            Par,
        >,
        e: &SVector<f64, N>,
        t: &SVector<f64, P>,
        s: &Self::State,
    ) -> f64 {
        LyapunovCertificate::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::lyapunov_rate(&self.0, at, e, t, s)
    }
    fn certified_rate<
        Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    >(
        &self,
        at: &CertificatePoint<
            '_,
            f64,
            nalgebra::Const<N>,
            nalgebra::Const<M>,
            nalgebra::Const<P>,
            Self::State,
            Par,
        >,
    ) -> f64 {
        LyapunovCertificate::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::certified_rate(&self.0, at)
    }
}

/// Zeroing the outward components at active bounds without correcting the
/// others through Γ: right for a diagonal Γ, wrong for a full covariance.
#[derive(Debug, Clone, Copy)]
struct NaiveBox<const P: usize>(BoxProjection<f64, P>);

impl<const P: usize> adaptid_core::robust::Modification<f64, nalgebra::Const<P>> for NaiveBox<P> {
    fn modify<G: Fn(&SVector<f64, P>) -> SVector<f64, P>>(
        &self,
        mut rate: SVector<f64, P>,
        theta_hat: &SVector<f64, P>,
        _error: f64,
        _gain: G,
    ) -> SVector<f64, P> {
        for i in 0..P {
            let (lo, hi) = (self.0.lower()[i], self.0.upper()[i]);
            if (theta_hat[i] >= hi && rate[i] > 0.0) || (theta_hat[i] <= lo && rate[i] < 0.0) {
                rate[i] = 0.0;
            }
        }
        rate
    }
}

#[test]
fn naive_box_clamping_breaks_the_least_squares_certificate() {
    // The property the box test checks, V̇ ≤ the base certificate, fails for the
    // naive clamp in some cases: so the test can fail, and the Γ-correction of
    // `BoxProjection` is what makes it pass.
    let mut runner = TestRunner::deterministic();
    let mut broken = 0;
    for _ in 0..256 {
        let c = filter_case::<3, 2, 9>()
            .new_tree(&mut runner)
            .unwrap()
            .current();
        let (set, theta_hat) = c.boxed();
        let base = LeastSquares::new(c.gamma, c.lambda, c.alpha).unwrap();
        let (id, mut state) = ls_identifier(&c, false, theta_hat).unwrap();
        state.theta_hat = theta_hat;
        let naive = Modified::new(base.clone(), NaiveBox(set));
        let signals = Signals {
            x: &c.x(),
            u: &c.u,
            eps: &(c.x() - state.x_hat),
            p: id.p(),
            theta_hat: &theta_hat,
            parameterisation: id.parameterisation(),
        };
        let (rate, dot) = naive.rates(&signals, &state.law);
        let tt = theta_hat - c.theta();
        let at = CertificatePoint {
            p: id.p(),
            q: id.q(),
            x: &c.x(),
            u: &c.u,
            eps: signals.eps,
            theta_tilde: &tt,
            state: &state.law,
            parameterisation: id.parameterisation(),
        };
        let v_dot = base.lyapunov_rate(&at, &SVector::zeros(), &rate, &dot);
        let bound = base.certified_rate(&at);
        if v_dot > bound + 1e-6 * (v_dot.abs() + bound.abs()) {
            broken += 1;
        }
    }
    assert!(broken > 0, "the naive clamp never broke the certificate");
}

#[test]
fn pointwise_check_detects_a_law_without_its_normalisation() {
    let mut runner = TestRunner::deterministic();
    let mut detected = 0;
    for _ in 0..64 {
        let c = filter_case::<3, 2, 9>()
            .new_tree(&mut runner)
            .unwrap()
            .current();
        let phi = c.par().regressor(&c.xi, &c.eta);
        let law =
            NormalisedGradient::new(AdaptationGain::full(c.gamma).unwrap(), c.lambda, c.alpha)
                .unwrap();
        let id = SeriesParallel::builder(
            -SMatrix::<f64, 3, 3>::identity(),
            c.par(),
            DropsNormalisation(law),
        )
        .initial_estimate(c.theta_hat)
        .build()
        .unwrap();
        let mut state = *id.state();
        state.law.xi = c.xi;
        state.law.eta = c.eta;
        let r = check_certificate(
            &id,
            &state,
            &c.x(),
            &c.u,
            &c.x_dot(),
            &c.theta(),
            f64::INFINITY,
        );
        // m² − 1 = α|Φ_f|² ≥ 1 % makes the rate off by at least that fraction.
        if c.alpha * phi.norm_squared() >= 0.01 {
            assert!(r.is_err(), "a law without m² passed: {c:?}");
            detected += 1;
        }
    }
    assert!(detected > 32, "too few informative cases: {detected}");
}

// ---------------------------------------------------------------------------
// Trajectories
// ---------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct RunCase<const P: usize> {
    lambda: f64,
    alpha: f64,
    gamma: SMatrix<f64, P, P>,
    theta_tilde0: SVector<f64, P>,
    beta: f64,
    frequencies: [f64; 2],
}

fn run_case<const P: usize>() -> impl Strategy<Value = RunCase<P>> {
    (
        log_uniform(-0.5, 0.5),
        log_uniform(-2.0, 0.0),
        (spd::<P>(), log_uniform(0.0, 1.0)),
        vector::<P>(-1.0, 1.0),
        log_uniform(-2.0, -1.0),
        (0.5..2.0f64, 2.5..5.0f64),
    )
        .prop_map(
            |(lambda, alpha, (s, g), theta_tilde0, beta, (w1, w2))| RunCase {
                lambda,
                alpha,
                gamma: s * g,
                theta_tilde0,
                beta,
                frequencies: [w1, w2],
            },
        )
}

/// Runs a filtered law on ẍ = −4x − 0.4ẋ + u from x(0) = 0 with RK4 at h = 10⁻³
/// for T = 20 and checks V(t_{k+1}) ≤ V(t_k)(1 + 10⁻⁹) + 10⁻¹⁴ and V(T) < V(0).
///
/// Plant, filters and u vary at rates ≤ L ≈ 10 (|λ| ≤ 3.2, ω ≤ 5, the plant's
/// |eigenvalues| = 2), and the law's rates at ≤ ‖Γ‖|Φ_f|²/m² ≤ ‖Γ‖/α ≲ 10³ — the
/// step keeps hL ≤ 1, where the RK4 local error in V is ≲ (hL)⁵/120 ≲ 10⁻² of
/// V's change over the step when V̇ ≠ 0 — so the allowance 10⁻⁹V per step is
/// for rounding and for steps where V̇ ≈ 0 (the start, before Φ_f grows: there
/// the error is ≲ h⁵ times V's fifth derivative, far below 10⁻⁹V).
fn check_run<L>(c: &RunCase<4>, law: L) -> Result<(), TestCaseError>
where
    L: LyapunovCertificate<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>,
{
    let (a, b) = oscillator();
    let par = FullMatrix::<f64, 2, 1, 4>::new(b).map_err(fail)?;
    check_run_with(c, par, FullMatrix::<f64, 2, 1, 4>::encode(&a), law)
}

/// The plant of the trajectory checks, ẍ = −4x − 0.4ẋ + u.
fn oscillator() -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
    (
        SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.4),
        SMatrix::<f64, 2, 1>::new(0.0, 1.0),
    )
}

/// [`check_run`] for any parameterisation of the same plant: the plant is
/// driven by (A(θ), B(θ)) = `par.matrices(θ)`. The bounds above hold alike:
/// the law's rates are ≤ ‖Γ‖|Φ_f|²/m² ≤ ‖Γ‖/α for any Φ_f.
fn check_run_with<Par, L, const P: usize>(
    c: &RunCase<P>,
    par: Par,
    theta: SVector<f64, P>,
    law: L,
) -> Result<(), TestCaseError>
where
    Par: Parameterisation<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<P>>,
    L: LyapunovCertificate<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<P>>,
{
    let (a, b) = par.matrices(&theta);
    let id = SeriesParallel::builder(-SMatrix::<f64, 2, 2>::identity(), par, law)
        .initial_estimate(theta + c.theta_tilde0)
        .build()
        .map_err(fail)?;
    let u = PerChannel([SumOfSinusoids([
        Sinusoid::new(1.0, c.frequencies[0]),
        Sinusoid::new(1.0, c.frequencies[1]),
    ])]);
    let out = Simulation::new(adaptid_core::LinearPlant::new(a, b).map_err(fail)?, u, id)
        .dt(1e-3)
        .t_end(20.0)
        .true_parameters(theta)
        .run()
        .map_err(fail)?;
    prop_assert_eq!(out.termination, Termination::Completed);
    let v: Vec<f64> = out
        .trajectory
        .records
        .iter()
        .map(|r| r.lyapunov.unwrap_or(f64::NAN))
        .collect();
    prop_assert!(v.iter().all(|v| v.is_finite() && *v >= 0.0));
    for (k, w) in v.windows(2).enumerate() {
        prop_assert!(
            w[1] <= w[0] * (1.0 + 1e-9) + 1e-14,
            "V rose at step {k}: {:e} → {:e}",
            w[0],
            w[1]
        );
    }
    prop_assert!(v[v.len() - 1] < v[0], "V did not decrease");
    Ok(())
}

proptest! {
    #![proptest_config(config(TRAJECTORY_CASES))]

    #[test]
    fn gradient_v_does_not_increase_along_rk4(c in run_case::<4>()) {
        let law = NormalisedGradient::new(AdaptationGain::full(c.gamma).unwrap(), c.lambda, c.alpha).unwrap();
        check_run(&c, law)?;
    }

    #[test]
    fn least_squares_v_does_not_increase_along_rk4(c in run_case::<4>()) {
        check_run(&c, LeastSquares::new(c.gamma, c.lambda, c.alpha).unwrap())?;
    }

    #[test]
    fn forgetting_v_does_not_increase_along_rk4(c in run_case::<4>()) {
        // R₀ far above tr Γ(0): forgetting stays active, the right-hand side smooth.
        let law = LeastSquares::new(c.gamma, c.lambda, c.alpha)
            .unwrap()
            .with_forgetting(Forgetting::new(c.beta, 1e6).unwrap());
        check_run(&c, law)?;
    }
}

#[test]
fn box_projection_keeps_the_estimate_in_the_box_online() {
    // Lyapunov law, θ̂(0) at a corner of a box around θ; 20 000 online updates,
    // each of which applies the law's after-step clamp (negative control: the
    // same law without its hook).
    let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.4);
    let theta = FullMatrix::<f64, 2, 1, 4>::encode(&a);
    let set = BoxProjection::new(theta.add_scalar(-0.5), theta.add_scalar(0.3)).unwrap();
    /// (how far θ̂ was ever outside the box, the largest move of one update).
    fn run<
        L: adaptid_core::AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>,
    >(
        law: L,
        set: &BoxProjection<f64, 4>,
        start: SVector<f64, 4>,
    ) -> (f64, f64) {
        let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.4);
        let b = SMatrix::<f64, 2, 1>::new(0.0, 1.0);
        let mut id = SeriesParallel::builder(
            -2.0 * SMatrix::<f64, 2, 2>::identity(),
            FullMatrix::<f64, 2, 1, 4>::new(b).unwrap(),
            law,
        )
        .initial_estimate(start)
        .build()
        .unwrap();
        let (mut x, h) = (SVector::<f64, 2>::zeros(), 1e-3);
        let (mut worst, mut max_move) = (0.0f64, 0.0f64);
        for k in 0..20_000 {
            let t = k as f64 * h;
            let u = SVector::<f64, 1>::new((1.3 * t).sin() + (3.1 * t).sin());
            let before = *id.estimate();
            id.update(&mut Rk4, &x, &u, h).unwrap();
            x += (a * x + b * u) * h; // any bounded signal will do: the plant is not under test
            max_move = max_move.max((id.estimate() - before).amax());
            let th = id.estimate();
            let out = (0..4)
                .map(|i| (th[i] - set.upper()[i]).max(set.lower()[i] - th[i]))
                .fold(0.0f64, f64::max);
            worst = worst.max(out);
        }
        (worst, max_move)
    }
    let law = Modified::new(Lyapunov::new(AdaptationGain::scalar(20.0).unwrap()), set);
    let (worst, _) = run(law.clone(), &set, theta.add_scalar(0.3));
    assert_eq!(worst, 0.0, "corrected estimate left the box");
    let (worst, max_move) = run(WithoutAfterStep(law), &set, theta.add_scalar(0.3));
    // Without the clamp, only the step in which a bound is crossed can overshoot.
    assert!(
        worst <= max_move,
        "left the box by {worst:e} (largest step {max_move:e})"
    );
}

macro_rules! for_sizes {
    ($($module:ident => (N = $n:literal, M = $m:literal)),* $(,)?) => {$(
        mod $module {
            use super::*;
            const N: usize = $n;
            const M: usize = $m;
            const P: usize = $n * $n;

            proptest! {
                #![proptest_config(config(POINT_CASES))]

                #[test]
                fn gradient_certificate_holds_pointwise(c in filter_case::<N, M, P>()) {
                    check_gradient(&c)?;
                }

                #[test]
                fn least_squares_certificate_holds_pointwise(c in filter_case::<N, M, P>()) {
                    check_ls(&c, false)?;
                }

                #[test]
                fn forgetting_certificate_holds_pointwise(c in filter_case::<N, M, P>()) {
                    check_ls(&c, true)?;
                }

                #[test]
                fn series_parallel_laws_pass_the_generic_check(c in filter_case::<N, M, P>()) {
                    check_series_parallel_laws(&c)?;
                }

                #[test]
                fn ball_projection_keeps_the_certificate(c in filter_case::<N, M, P>()) {
                    check_ls_projection(&c, true)?;
                }

                #[test]
                fn box_projection_keeps_the_certificate(c in filter_case::<N, M, P>()) {
                    check_ls_projection(&c, false)?;
                    check_lyapunov_box(&c)?;
                }
            }
        }
    )*};
}

for_sizes!(n2 => (N = 2, M = 1), n3 => (N = 3, M = 2));

/// The pointwise properties for the other parameterisations: `FullAB`,
/// `Masked` with random distinct entries, `Affine` with random directions,
/// each built around the case's plant (see `common::forms`).
macro_rules! for_forms {
    ($($module:ident => ($form:ident, N = $n:literal, M = $m:literal, P = $p:literal)),* $(,)?) => {$(
        mod $module {
            use super::*;
            const N: usize = $n;
            const M: usize = $m;
            const P: usize = $p;

            proptest! {
                #![proptest_config(config(POINT_CASES))]

                #[test]
                fn gradient_certificate_holds_pointwise(
                    c in filter_case::<N, M, P>(),
                    form in forms::$form::<N, M, P>(),
                ) {
                    check_gradient_with(&c, &form_model(&c, &form))?;
                }

                #[test]
                fn least_squares_certificate_holds_pointwise(
                    c in filter_case::<N, M, P>(),
                    form in forms::$form::<N, M, P>(),
                ) {
                    check_ls_with(&c, &form_model(&c, &form), false)?;
                }

                #[test]
                fn forgetting_certificate_holds_pointwise(
                    c in filter_case::<N, M, P>(),
                    form in forms::$form::<N, M, P>(),
                ) {
                    check_ls_with(&c, &form_model(&c, &form), true)?;
                }
            }
        }
    )*};
}

for_forms!(
    full_ab_n2 => (full_ab, N = 2, M = 1, P = 6),
    full_ab_n3 => (full_ab, N = 3, M = 2, P = 15),
    masked_n2 => (masked, N = 2, M = 1, P = 3),
    masked_n3 => (masked, N = 3, M = 2, P = 5),
    affine_n2 => (affine, N = 2, M = 1, P = 2),
    affine_n3 => (affine, N = 3, M = 2, P = 4),
);

/// The trajectory properties for the other parameterisations of the
/// oscillator of [`check_run`].
macro_rules! for_run_forms {
    ($($module:ident => ($form:ident, P = $p:literal)),* $(,)?) => {$(
        mod $module {
            use super::*;
            const P: usize = $p;

            fn run<L: LyapunovCertificate<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<P>>>(
                c: &RunCase<P>,
                form: &impl Form<2, 1, P>,
                law: L,
            ) -> Result<(), TestCaseError> {
                let (a, b) = oscillator();
                let (par, theta) = form.build(&a, &b);
                check_run_with(c, par, theta, law)
            }

            proptest! {
                #![proptest_config(config(TRAJECTORY_CASES))]

                #[test]
                fn gradient_v_does_not_increase_along_rk4(
                    c in run_case::<P>(),
                    form in forms::$form::<2, 1, P>(),
                ) {
                    let law = NormalisedGradient::new(AdaptationGain::full(c.gamma).unwrap(), c.lambda, c.alpha).unwrap();
                    run(&c, &form, law)?;
                }

                #[test]
                fn least_squares_v_does_not_increase_along_rk4(
                    c in run_case::<P>(),
                    form in forms::$form::<2, 1, P>(),
                ) {
                    run(&c, &form, LeastSquares::new(c.gamma, c.lambda, c.alpha).unwrap())?;
                }

                #[test]
                fn forgetting_v_does_not_increase_along_rk4(
                    c in run_case::<P>(),
                    form in forms::$form::<2, 1, P>(),
                ) {
                    let law = LeastSquares::new(c.gamma, c.lambda, c.alpha)
                        .unwrap()
                        .with_forgetting(Forgetting::new(c.beta, 1e6).unwrap());
                    run(&c, &form, law)?;
                }
            }
        }
    )*};
}

for_run_forms!(
    run_full_ab => (full_ab, P = 6),
    run_masked => (masked, P = 3),
    run_affine => (affine, P = 2),
);

#[test]
fn filtered_checks_detect_a_regressor_shifted_against_the_matrices() {
    // The filtered laws use Φ_f = `regressor(ξ, η)` and f₀ = `known`, not the
    // structured products: what their certificate needs is z = Φ_f θ, i.e. a
    // regressor consistent with `matrices`. A `Masked` whose regressor columns
    // are shifted by one fails the pointwise check of both laws at every
    // sampled point, and the trajectory check on every sampled run, while the
    // real `Masked` passes the same samples.
    let mut runner = TestRunner::deterministic();
    for _ in 0..64 {
        let c = filter_case::<3, 2, 5>()
            .new_tree(&mut runner)
            .unwrap()
            .current();
        let form = forms::masked::<3, 2, 5>()
            .new_tree(&mut runner)
            .unwrap()
            .current();
        let real = form_model(&c, &form);
        let shifted = Model::new(
            Shifted {
                inner: real.par.clone(),
                slip: Slip::Regressor,
            },
            real.theta,
        );
        assert!(check_gradient_with(&c, &real).is_ok());
        assert!(check_ls_with(&c, &real, false).is_ok());
        assert!(
            check_gradient_with(&c, &shifted).is_err(),
            "gradient with a shifted regressor passed: {form:?}, {c:?}"
        );
        assert!(
            check_ls_with(&c, &shifted, false).is_err(),
            "least squares with a shifted regressor passed: {form:?}, {c:?}"
        );
    }
    let (a, b) = oscillator();
    for _ in 0..8 {
        let c = run_case::<3>().new_tree(&mut runner).unwrap().current();
        let form = forms::masked::<2, 1, 3>()
            .new_tree(&mut runner)
            .unwrap()
            .current();
        let (par, theta) = form.build(&a, &b);
        let law = || {
            NormalisedGradient::new(AdaptationGain::full(c.gamma).unwrap(), c.lambda, c.alpha)
                .unwrap()
        };
        assert!(check_run_with(&c, par.clone(), theta, law()).is_ok());
        let shifted = Shifted {
            inner: par,
            slip: Slip::Regressor,
        };
        assert!(
            check_run_with(&c, shifted, theta, law()).is_err(),
            "a run with a shifted regressor passed: {form:?}, {c:?}"
        );
    }
}
