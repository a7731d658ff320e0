//! Tests of DREM (`adaptid_core::Drem`, theory §9): the mixing, the
//! certificate through the generic check of `common::check_certificate`, its
//! negative controls, and the monotone convergence it promises.
//!
//! 1. **Mixing.** `mix` against the cofactor adjugate (P = 2, 3, 4, 6), 𝒴 = Δθ
//!    and 0 ≤ Δ ≤ 1 on random SPD W (P = 16 included), invariance of Δ under
//!    rescaling the parameters, Δ = 0 and θ̂̇ = 0 for a singular W.
//! 2. **Pointwise certificate.** At random λ, a, γ, plants, filter states,
//!    inputs, estimates and random SPD W, with x = (λI + A)ξ + Bη (so that
//!    z = Φ_fθ) and Y = Wθ (the ideal extension): V = Σθ̃ᵢ²/γᵢ, V̇ by the chain
//!    rule = V̇ by differences of V = −2Δ²|θ̃|² ≤ 0, for the full matrix at
//!    N = 2, 3 and `FullAB`, `Masked`, `Affine` at N = 2, 3 (`common::forms`).
//! 3. **Negative controls.** The same check fails at every sampled point for a
//!    law with its sign flipped (V̇ > 0 at all of them) and for a law that
//!    mixes with W instead of adj(W) (its V̇ no longer equals −2Δ²|θ̃|²; on the
//!    deterministic sample V̇ > 0 at 1 of the 64 points).
//! 4. **Behaviour.** On ẍ = −4x − 0.4ẋ + u with A unknown (and, second run,
//!    A and B unknown), RK4 from x(0) = 0: every |θ̃ᵢ| is non-increasing and
//!    keeps its sign, and θ̂ reaches θ; monotonicity also for random `Masked`
//!    and `Affine` forms of the same plant.
//!
//! Case counts are CI-sized; `PROPTEST_CASES` overrides them.

mod common;

use adaptid_core::drem::{mix, Drem, DremState, Mixing};
use adaptid_core::law::{CertificatePoint, Signals};
use adaptid_core::IdentifierState;
use adaptid_core::{
    AdaptiveLaw, FullAB, FullMatrix, LinearPlant, LyapunovCertificate, Parameterisation,
    PerChannel, SeriesParallel, Simulation, Sinusoid, SumOfSinusoids, Termination,
};
use common::forms::{self, Form};
use common::{check_certificate, fail, log_uniform, matrix, spd, vector};
use nalgebra::{DMatrix, SMatrix, SVector};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{TestCaseError, TestRunner};

const POINT_CASES: u32 = 128;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------
// Mixing
// ---------------------------------------------------------------------------

/// adj(W) by cofactors: adj(W)ᵢⱼ = (−1)^{i+j} det(W without row j, column i).
fn cofactor_adjugate<const P: usize>(w: &SMatrix<f64, P, P>) -> SMatrix<f64, P, P> {
    let d = DMatrix::from_column_slice(P, P, w.as_slice());
    SMatrix::from_fn(|i, j| {
        let minor = d.clone().remove_row(j).remove_column(i);
        let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
        sign * minor.determinant()
    })
}

fn check_mix_against_cofactors<const P: usize>(w: SMatrix<f64, P, P>, y: SVector<f64, P>) {
    let m = mix(&w, &y);
    let diag: f64 = (0..P).map(|i| w[(i, i)]).product();
    let det = DMatrix::from_column_slice(P, P, w.as_slice()).determinant();
    let expected = cofactor_adjugate(&w) * y / diag;
    // Both are sums of P! products of entries of C = D⁻¹WD⁻¹ (|Cᵢⱼ| ≤ 1):
    // rounding ≲ P!·P·2⁻⁵³ relative to the scale |Y|/min dᵢ; 1e-12 leaves room.
    let scale = y.amax() / (0..P).map(|i| w[(i, i)]).fold(f64::INFINITY, f64::min);
    assert!(
        (m.delta - det / diag).abs() <= 1e-12,
        "Δ {} vs {}",
        m.delta,
        det / diag
    );
    assert!(
        (m.mixed - expected).amax() <= 1e-12 * scale,
        "𝒴 {:?} vs {expected:?}",
        m.mixed
    );
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn mixing_is_the_scaled_cofactor_adjugate(
        w2 in spd::<2>(), w3 in spd::<3>(), w4 in spd::<4>(), w6 in spd::<6>(),
        y in vector::<6>(-3.0, 3.0), s in log_uniform(-3.0, 3.0),
    ) {
        check_mix_against_cofactors(w2 * s, y.fixed_rows::<2>(0).into_owned());
        check_mix_against_cofactors(w3 * s, y.fixed_rows::<3>(0).into_owned());
        check_mix_against_cofactors(w4 * s, y.fixed_rows::<4>(0).into_owned());
        check_mix_against_cofactors(w6 * s, y);
    }

    #[test]
    fn mixing_decouples_and_is_scale_invariant(
        w in spd::<16>(),
        theta in vector::<16>(-500.0, 500.0),
        units in vector::<16>(-3.0, 3.0),
        size in log_uniform(-6.0, 6.0),
    ) {
        // Y = Wθ mixes into 𝒴 = Δθ with 0 ≤ Δ ≤ 1 (Hadamard), at any size of W.
        let w = w * size;
        let m = mix(&w, &(w * theta));
        prop_assert!((0.0..=1.0).contains(&m.delta), "Δ = {}", m.delta);
        // cond(C) ≤ (1 + 16/16)/0.05 = 40 for these W: 𝒴 to ~40·16·2⁻⁵³·|θ|.
        prop_assert!((m.mixed - theta * m.delta).amax() <= 1e-11 * theta.amax() * m.delta.max(1e-300));
        // Rescaling the parameters θᵢ → θᵢ/sᵢ (Φ_f → Φ_f S, W → SWS, Y → SY)
        // leaves Δ unchanged: the parameters' units do not matter.
        let s = SMatrix::<f64, 16, 16>::from_diagonal(&units.map(|e| 10f64.powf(e)));
        let scaled = mix(&(s * w * s), &(s * w * theta));
        prop_assert!((scaled.delta - m.delta).abs() <= 1e-12 * m.delta.max(1e-300) + 1e-300);
    }
}

#[test]
fn singular_extension_does_not_move_the_estimate() {
    // W = 0 (t = 0), a zero row (a parameter not yet excited) and a
    // rank-deficient W with a nonzero diagonal (an exactly zero pivot).
    let law = Drem::<f64, 3>::uniform(10.0, 1.0, 1.0).unwrap();
    let theta_hat = SVector::<f64, 3>::new(1.0, -2.0, 3.0);
    let mut zero_row = SMatrix::<f64, 3, 3>::identity();
    zero_row[(1, 1)] = 0.0;
    let r = SVector::<f64, 3>::new(1.0, 2.0, -1.0);
    let zero = SVector::<f64, 3>::zeros();
    for w in [SMatrix::<f64, 3, 3>::zeros(), zero_row, r * r.transpose()] {
        let m = mix(&w, &(w * SVector::<f64, 3>::new(4.0, 5.0, 6.0)));
        assert_eq!(
            m,
            Mixing {
                delta: 0.0,
                mixed: zero
            },
            "W = {w}"
        );
        assert_eq!(law.estimate_rate(&m, &theta_hat), zero);
    }
}

// ---------------------------------------------------------------------------
// Pointwise certificate
// ---------------------------------------------------------------------------

/// A random point of the ideal filtered model with a consistent extension.
#[derive(Debug, Clone)]
struct DremCase<const N: usize, const M: usize, const P: usize> {
    lambda: f64,
    pole: f64,
    gains: SVector<f64, P>,
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, M>,
    xi: SVector<f64, N>,
    eta: SVector<f64, M>,
    u: SVector<f64, M>,
    x_hat: SVector<f64, N>,
    theta_hat: SVector<f64, P>,
    /// W = Wᵀ > 0, of random size.
    w: SMatrix<f64, P, P>,
}

fn drem_case<const N: usize, const M: usize, const P: usize>(
) -> impl Strategy<Value = DremCase<N, M, P>> {
    (
        (log_uniform(-1.0, 1.0), log_uniform(-1.0, 1.0)),
        matrix::<P, 1>(-1.0, 2.0).prop_map(|e| e.map(|e| 10f64.powf(e))),
        (matrix::<N, N>(-3.0, 3.0), matrix::<N, M>(-2.0, 2.0)),
        (
            vector::<N>(-2.0, 2.0),
            vector::<M>(-2.0, 2.0),
            vector::<M>(-3.0, 3.0),
            vector::<N>(-3.0, 3.0),
            vector::<P>(-3.0, 3.0),
        ),
        (spd::<P>(), log_uniform(-2.0, 2.0)),
    )
        .prop_map(
            |((lambda, pole), gains, (a, b), (xi, eta, u, x_hat, theta_hat), (s, size))| DremCase {
                lambda,
                pole,
                gains,
                a,
                b,
                xi,
                eta,
                u,
                x_hat,
                theta_hat,
                w: s * size,
            },
        )
}

type DremIdentifier<Par, L, const N: usize, const M: usize, const P: usize> =
    SeriesParallel<f64, Par, L, N, M, P>;

/// The identifier with `law` and its state at the case's point of the ideal
/// model of `par` (θ = `theta`): filters ξ, η, W, and Y = Wθ.
#[allow(clippy::type_complexity)]
fn at_point<Par, L, const N: usize, const M: usize, const P: usize>(
    c: &DremCase<N, M, P>,
    par: Par,
    theta: &SVector<f64, P>,
    law: L,
) -> Result<
    (
        DremIdentifier<Par, L, N, M, P>,
        IdentifierState<f64, N, P, DremState<f64, N, M, P>>,
    ),
    TestCaseError,
>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    L: AdaptiveLaw<
        f64,
        nalgebra::Const<N>,
        nalgebra::Const<M>,
        nalgebra::Const<P>,
        State = DremState<f64, N, M, P>,
    >,
{
    let id = SeriesParallel::builder(-SMatrix::<f64, N, N>::identity(), par, law)
        .initial_estimate(c.theta_hat)
        .initial_state(c.x_hat)
        .build()
        .map_err(fail)?;
    let mut state = *id.state();
    state.law.filter.xi = c.xi;
    state.law.filter.eta = c.eta;
    state.law.w = c.w;
    state.law.y = c.w * theta;
    Ok((id, state))
}

/// (x, ẋ) on the ideal model of (A(θ), B(θ)): x = (λI + A)ξ + Bη.
fn signals<Par, const N: usize, const M: usize, const P: usize>(
    c: &DremCase<N, M, P>,
    par: &Par,
    theta: &SVector<f64, P>,
) -> (SVector<f64, N>, SVector<f64, N>)
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    let (a, b) = par.matrices(theta);
    let x = (SMatrix::<f64, N, N>::identity() * c.lambda + a) * c.xi + b * c.eta;
    (x, a * x + b * c.u)
}

fn check_drem<F, const N: usize, const M: usize, const P: usize>(
    c: &DremCase<N, M, P>,
    form: &F,
) -> Result<(), TestCaseError>
where
    F: Form<N, M, P>,
{
    let (par, theta) = form.build(&c.a, &c.b);
    let law = Drem::new(c.gains, c.lambda, c.pole).map_err(fail)?;
    let (x, x_dot) = signals(c, &par, &theta);
    let (id, state) = at_point(c, par, &theta, law)?;
    let m = check_certificate(&id, &state, &x, &c.u, &x_dot, &theta, f64::INFINITY)?;
    // The theory's rate, computed independently of the law: Δ = det W/Π Wᵢᵢ.
    let w = DMatrix::from_column_slice(P, P, c.w.as_slice());
    let delta = w.determinant() / (0..P).map(|i| c.w[(i, i)]).product::<f64>();
    let theory = -2.0 * delta * delta * (c.theta_hat - theta).norm_squared();
    prop_assert!(
        (m.certified - theory).abs() <= common::RTOL * m.scale,
        "certified {:e} vs theory {theory:e}",
        m.certified
    );
    // And the extension's own rates: Ẏ − Ẇθ = −a(Y − Wθ) + Φ_fᵀ(z − Φ_fθ) = 0 here.
    let rates = id.rates(&x, &c.u, &state);
    let drift = rates.law.y - rates.law.w * theta;
    let size = (rates.law.w.abs() * theta.abs()).amax() + rates.law.y.amax();
    prop_assert!(drift.amax() <= 1e-12 * size, "d(Y − Wθ)/dt = {drift:?}");
    Ok(())
}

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
                fn drem_certificate_holds_pointwise(
                    c in drem_case::<N, M, P>(),
                    form in forms::$form::<N, M, P>(),
                ) {
                    check_drem(&c, &form)?;
                }
            }
        }
    )*};
}

for_forms!(
    full_matrix_n2 => (full_matrix, N = 2, M = 1, P = 4),
    full_matrix_n3 => (full_matrix, N = 3, M = 2, P = 9),
    full_ab_n2 => (full_ab, N = 2, M = 1, P = 6),
    full_ab_n3 => (full_ab, N = 3, M = 2, P = 15),
    masked_n2 => (masked, N = 2, M = 1, P = 3),
    masked_n3 => (masked, N = 3, M = 2, P = 5),
    affine_n2 => (affine, N = 2, M = 1, P = 2),
    affine_n3 => (affine, N = 3, M = 2, P = 4),
);

// ---------------------------------------------------------------------------
// Negative controls
// ---------------------------------------------------------------------------

/// How a [`Broken`] law departs from DREM.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bug {
    /// θ̂̇ = −γΔ(𝒴 − Δθ̂).
    SignFlip,
    /// 𝒴 from the scaled W itself in place of its adjugate:
    /// 𝒴ᵢ = (C·D⁻¹Y)ᵢ/dᵢ, C = D⁻¹WD⁻¹, instead of Δ(C⁻¹D⁻¹Y)ᵢ/dᵢ.
    MixesWithW,
}

/// DREM with one plausible bug, and DREM's certificate.
struct Broken<const P: usize> {
    inner: Drem<f64, P>,
    bug: Bug,
}

impl<const N: usize, const M: usize, const P: usize>
    AdaptiveLaw<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> for Broken<P>
{
    type State = DremState<f64, N, M, P>;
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
        let (rate, dot) = self.inner.rates(s, state);
        match self.bug {
            Bug::SignFlip => (-rate, dot),
            Bug::MixesWithW => {
                let d = SVector::<f64, P>::from_fn(|i, _| state.w[(i, i)].sqrt());
                let c = SMatrix::<f64, P, P>::from_fn(|i, j| state.w[(i, j)] / (d[i] * d[j]));
                let cy = c * state.y.component_div(&d);
                let wrong = Mixing {
                    delta: mix(&state.w, &state.y).delta,
                    mixed: cy.component_div(&d),
                };
                (self.inner.estimate_rate(&wrong, s.theta_hat), dot)
            }
        }
    }
    fn lyapunov(
        &self,
        p: &SMatrix<f64, N, N>,
        e: &SVector<f64, N>,
        t: &SVector<f64, P>,
        s: &Self::State,
    ) -> Option<f64> {
        AdaptiveLaw::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::lyapunov(
            &self.inner,
            p,
            e,
            t,
            s,
        )
    }
}

impl<const N: usize, const M: usize, const P: usize>
    LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
    for Broken<P>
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
        LyapunovCertificate::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::lyapunov_rate(&self.inner, at, e, t, s)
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
        LyapunovCertificate::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::certified_rate(&self.inner, at)
    }
}

/// (points where the generic check failed, points where V̇ > 0) over 64
/// points of the full-matrix form at N = 3 (P = 9); the real law passes all.
fn count_failures(bug: Bug) -> (usize, usize) {
    let mut runner = TestRunner::deterministic();
    let (mut failed, mut rising) = (0, 0);
    for _ in 0..64 {
        let c = drem_case::<3, 2, 9>()
            .new_tree(&mut runner)
            .unwrap()
            .current();
        let par = FullMatrix::<f64, 3, 2, 9>::new(c.b).unwrap();
        let theta = FullMatrix::<f64, 3, 2, 9>::encode(&c.a);
        let (x, x_dot) = signals(&c, &par, &theta);
        let law = Drem::new(c.gains, c.lambda, c.pole).unwrap();
        let (real, state) = at_point(&c, par.clone(), &theta, law.clone()).unwrap();
        assert!(check_certificate(&real, &state, &x, &c.u, &x_dot, &theta, f64::INFINITY).is_ok());
        let (id, state) = at_point(&c, par, &theta, Broken { inner: law, bug }).unwrap();
        if check_certificate(&id, &state, &x, &c.u, &x_dot, &theta, f64::INFINITY).is_err() {
            failed += 1;
        }
        let rates = id.rates(&x, &c.u, &state);
        let (eps, tt) = (x - state.x_hat, state.theta_hat - theta);
        let at = CertificatePoint {
            p: id.p(),
            q: id.q(),
            x: &x,
            u: &c.u,
            eps: &eps,
            theta_tilde: &tt,
            state: &state.law,
            parameterisation: id.parameterisation(),
        };
        let v_dot =
            id.law()
                .lyapunov_rate(&at, &(x_dot - rates.x_hat), &rates.theta_hat, &rates.law);
        if v_dot > 0.0 {
            rising += 1;
        }
    }
    println!("{bug:?}: the check failed at {failed}/64 points, V̇ > 0 at {rising}/64");
    (failed, rising)
}

#[test]
fn check_detects_a_sign_flip() {
    let (failed, rising) = count_failures(Bug::SignFlip);
    assert_eq!((failed, rising), (64, 64));
}

#[test]
fn check_detects_mixing_with_w_instead_of_its_adjugate() {
    let (failed, rising) = count_failures(Bug::MixesWithW);
    assert_eq!(failed, 64);
    assert!(rising > 0, "V̇ ≤ 0 at every point");
}

// ---------------------------------------------------------------------------
// Behaviour
// ---------------------------------------------------------------------------

/// The oscillator ẍ = −4x − 0.4ẋ + u.
fn oscillator() -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
    (
        SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.4),
        SMatrix::<f64, 2, 1>::new(0.0, 1.0),
    )
}

/// What a monotone run measured (absolute errors θ̃ᵢ = θ̂ᵢ − θᵢ).
#[derive(Debug)]
struct Monotone {
    /// The largest rise of V = Σθ̃ᵢ²/γ over one step, relative to V(0).
    v_rise: f64,
    /// The largest rise of any |θ̃ᵢ| over one step.
    worst_rise: f64,
    /// The most negative θ̃ᵢ(t)·sign θ̃ᵢ(0) (a sign change, i.e. an overshoot
    /// of θᵢ, would make it clearly negative).
    worst_sign: f64,
    /// The first recorded time after which every |θ̃ᵢ| ≤ 10⁻³|θ̃ᵢ(0)|.
    settle: f64,
    /// max |θ̃ᵢ(T)|/|θ̃ᵢ(0)|.
    final_ratio: f64,
}

/// The rounding allowance on |θ̃ᵢ| per step, for |θᵢ|, |θ̂ᵢ| ≤ 4.
///
/// In exact arithmetic the RK4 step of the decoupled θ̃̇ᵢ = −γΔ(t)²θ̃ᵢ
/// multiplies θ̃ᵢ by a factor in (0, 1] (0 ≤ hγΔ² ≤ hγ ≤ 5·10⁻², where the
/// stage polynomials are 1 − hḡ + O((hγ)²) > 0), so |θ̃ᵢ| cannot rise and θ̃ᵢ
/// cannot change sign; and Y − Wθ stays zero to rounding (z − Φ_fθ is a
/// linear invariant of the joint linear ODE, which RK4 keeps). What is left is
/// rounding: θ̃ᵢ is read as θ̂ᵢ − θᵢ (one ulp of 4 is 8.9·10⁻¹⁶), and
/// 𝒴ᵢ − Δθᵢ carries ≲ κ(C)·P·2⁻⁵³·|θ| from the mixing. 10⁻¹³ is about a
/// hundred ulps of θ; the measured worst cases are printed (rises ≤ 2.3·10⁻¹⁶,
/// ≥ −1.3·10⁻¹⁴ below zero once θ̂ has converged to the rounding floor).
const ROUNDING: f64 = 1e-13;

/// Runs DREM (γ, λ = 2, a = 1) from x(0) = 0, θ̂(0) = θ + θ̃(0), RK4 at
/// h = 10⁻³ for T, u = sin t + sin 3t, every step recorded.
fn run_monotone<Par, const P: usize>(
    par: Par,
    theta: SVector<f64, P>,
    theta_tilde0: SVector<f64, P>,
    gamma: f64,
    t_end: f64,
) -> Monotone
where
    Par: Parameterisation<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<P>>,
{
    let (a, b) = par.matrices(&theta);
    let law = Drem::uniform(gamma, 2.0, 1.0).unwrap();
    let id = SeriesParallel::builder(-2.0 * SMatrix::<f64, 2, 2>::identity(), par, law)
        .initial_estimate(theta + theta_tilde0)
        .build()
        .unwrap();
    let u = PerChannel([SumOfSinusoids([
        Sinusoid::new(1.0, 1.0),
        Sinusoid::new(1.0, 3.0),
    ])]);
    let out = Simulation::new(LinearPlant::new(a, b).unwrap(), u, id)
        .dt(1e-3)
        .t_end(t_end)
        .true_parameters(theta)
        .run()
        .unwrap();
    assert_eq!(out.termination, Termination::Completed);
    let records = &out.trajectory.records;
    let error = |k: usize, i: usize| records[k].theta_hat[i] - theta[i];
    let (mut worst_rise, mut worst_sign, mut settle) = (f64::NEG_INFINITY, f64::INFINITY, 0.0);
    for (k, record) in records.iter().enumerate() {
        for i in 0..P {
            worst_sign = worst_sign.min(error(k, i) * theta_tilde0[i].signum());
            if k > 0 {
                worst_rise = worst_rise.max(error(k, i).abs() - error(k - 1, i).abs());
            }
        }
        if (0..P).any(|i| error(k, i).abs() > 1e-3 * theta_tilde0[i].abs()) {
            settle = record.t;
        }
    }
    let v: Vec<f64> = records.iter().map(|r| r.lyapunov.unwrap()).collect();
    let v_rise = v
        .windows(2)
        .map(|w| (w[1] - w[0]) / v[0])
        .fold(f64::NEG_INFINITY, f64::max);
    let last = records.len() - 1;
    let final_ratio = (0..P)
        .map(|i| error(last, i).abs() / theta_tilde0[i].abs())
        .fold(0.0, f64::max);
    Monotone {
        v_rise,
        worst_rise,
        worst_sign,
        settle,
        final_ratio,
    }
}

fn assert_monotone(m: &Monotone) {
    assert!(m.worst_rise <= ROUNDING, "a |θ̃ᵢ| rose: {m:?}");
    assert!(m.worst_sign >= -ROUNDING, "a θ̃ᵢ changed sign: {m:?}");
    // V = Σθ̃ᵢ²/γ: a rise of ROUNDING in one |θ̃ᵢ| ≤ 2 moves V by ≤ 4·ROUNDING/γ.
    assert!(m.v_rise <= 1e-12, "V rose: {m:?}");
}

#[test]
fn oscillator_errors_are_monotone_and_converge() {
    // A unknown (P = 4). Δ = (1 − ρ²)², ρ the correlation of ξ₁ and ξ₂ = ξ̇₁
    // under the extension's weighting: near 1 once both sinusoids are in.
    // Measured: every θ̃ᵢ within 10⁻³ of its start from t ≈ 3.8, and
    // 6·10⁻¹⁴ of it (the rounding floor) at T = 30.
    let (a, b) = oscillator();
    let par = FullMatrix::<f64, 2, 1, 4>::new(b).unwrap();
    let theta = FullMatrix::<f64, 2, 1, 4>::encode(&a);
    let m = run_monotone(par, theta, SVector::from([0.5, -0.5, 2.0, -0.4]), 5.0, 30.0);
    println!("full matrix, γ = 5: {m:?}");
    assert_monotone(&m);
    assert!(m.settle <= 6.0, "{m:?}");
    assert!(m.final_ratio <= 1e-10, "{m:?}");
}

#[test]
fn oscillator_errors_are_monotone_with_b_unknown() {
    // A and B unknown (P = 6): η is strongly correlated with ξ, Δ is smaller
    // and convergence slower at the same γ; γ = 50 (hγ = 0.05). Measured:
    // within 10⁻³ from t ≈ 3.9, 3·10⁻¹⁴ at T = 30.
    let (a, b) = oscillator();
    let theta = FullAB::<f64, 2, 1, 6>::encode(&a, &b);
    let tt0 = SVector::from([0.5, -0.5, 2.0, -0.4, 0.3, -0.5]);
    let m = run_monotone(FullAB::<f64, 2, 1, 6>::new(), theta, tt0, 50.0, 30.0);
    println!("full A and B, γ = 50: {m:?}");
    assert_monotone(&m);
    assert!(m.settle <= 6.0, "{m:?}");
    assert!(m.final_ratio <= 1e-10, "{m:?}");
}

proptest! {
    #![proptest_config(config(8))]

    #[test]
    fn errors_are_monotone_for_random_masked_forms(
        form in forms::masked::<2, 1, 3>(),
        tt0 in vector::<3>(-1.0, 1.0),
        gamma in log_uniform(0.0, 1.5),
    ) {
        // Three random unknown entries of (A, B); the rest known.
        let (a, b) = oscillator();
        let (par, theta) = form.build(&a, &b);
        let m = run_monotone(par, theta, tt0, gamma, 10.0);
        prop_assert!(m.worst_rise <= ROUNDING && m.worst_sign >= -ROUNDING, "{form:?}: {m:?}");
        prop_assert!(m.v_rise <= 1e-12, "{m:?}");
    }

    #[test]
    fn errors_are_monotone_for_random_affine_forms(
        form in forms::affine::<2, 1, 2>(),
        tt0 in vector::<2>(-1.0, 1.0),
        gamma in log_uniform(0.0, 1.5),
    ) {
        // θ along two random directions of (A, B) (A₀, B₀ what is left of
        // the oscillator, so A(θ), B(θ) is the oscillator up to rounding).
        let (a, b) = oscillator();
        let (par, theta) = form.build(&a, &b);
        let m = run_monotone(par, theta, tt0, gamma, 10.0);
        prop_assert!(m.worst_rise <= ROUNDING && m.worst_sign >= -ROUNDING, "{form:?}: {m:?}");
        prop_assert!(m.v_rise <= 1e-12, "{m:?}");
    }
}
