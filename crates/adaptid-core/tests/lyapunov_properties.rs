//! Property tests of the Lyapunov certificates of the two series-parallel laws
//! (theory §2) and of the Lyapunov solver (the paper's (3.10)).
//!
//! Every property is instantiated, through the `for_sizes!` macro at the bottom,
//! for the full-matrix parameterisation `FullMatrix<f64, N, M, N·N>` with
//! N = 2 (M = 1) and N = 3, 4, 5, 6 (M = 2). Properties 1–3 are also
//! instantiated (`for_forms!`) for the other three parameterisations at
//! N = 2, 3, 4: `FullAB`, `Masked` with P random distinct entries of A and B in
//! random order, and `Affine` with random directions Aᵢ, Bᵢ (see
//! `common::forms`). Each is built around the case's plant so that
//! A(θ) = A, B(θ) = B; the plant is driven by `matrices(θ)` while x̂̇ uses
//! `known + apply` and θ̂̇ uses `apply_transpose`, so a structured product that
//! disagrees with `matrices` breaks the certificate.
//!
//! 1. **Pointwise certificate, [`Lyapunov`].** At random A_m (Hurwitz), Q, Γ
//!    (scalar, diagonal or full), plant (A, B), x, x̂, u, θ̂ and θ = vec A, with
//!    ε̇ = ẋ − x̂̇ taken from the plant code ([`LinearPlant::derivative`]) and the
//!    identifier code ([`SeriesParallel::rates`]), three numbers must agree to a
//!    relative 1e-9 and be ≤ 0: the chain rule
//!    [`LyapunovCertificate::lyapunov_rate`], the central difference of
//!    [`AdaptiveLaw::lyapunov`] along (ε̇, θ̂̇) (exact for a quadratic V, so it
//!    checks V itself and not only the formula for V̇), and
//!    [`LyapunovCertificate::certified_rate`], which must in turn be the theory's
//!    −εᵀQε.
//! 2. **The same for [`NormalisedLyapunov`]** (α ∈ [1e-3, 10]), whose claim is
//!    −εᵀQε − 2 n_s² εᵀPε with n_s² = α(xᵀx + uᵀu).
//! 3. **Along RK4 trajectories** ([`Simulation`] with [`Rk4`], a stable random
//!    plant, bounded sums of sinusoids, h = 0.01/L with L a bound on the rates of
//!    the joint error system, every step recorded, half of the runs started on
//!    the plant, x̂(0) = x(0)), for both laws: V(t_{k+1}) ≤ V(t_k) + tol_k with
//!    tol_k derived from h (RK4's local error plus rounding, see
//!    [`check_trajectory`]); the plant state stays inside the a-priori bound h
//!    was chosen from; V(T) < V(0); and the energy balance
//!    V(0) − V(T) = ∫₀ᵀ −(certified rate) dt holds to within a derived bound.
//! 4. **The solver.** [`solve_lyapunov`] returns an exactly symmetric, positive
//!    definite P (checked with `ensure_symmetric_positive_definite` and
//!    Cholesky) whose residual satisfies ‖AᵀP + PA + Q‖_F ≤ 1e-10 ‖Q‖_F (Frobenius
//!    norm), for random Hurwitz A and SPD Q spanning six decades of scale each.
//!
//! Negative controls (plain `#[test]`s at the end) show that the checks can fail:
//! a plant that differs from vec⁻¹ θ by a relative 1e-6, or a law that forgets
//! the P in θ̂̇ = ΓΦᵀPε, breaks property 1, and explicit Euler breaks the
//! per-step bound of property 3. For the other parameterisations, a `Masked`
//! whose `apply` reads θ with its index shifted by one, and an `Affine` whose
//! `apply_transpose` is shifted by one (`common::forms::Shifted`), fail
//! properties 1 and 2 at every one of 64 sampled points and property 3 on every
//! one of 16 sampled runs (started on the plant and off it), while the same
//! samples pass with the real parameterisations.
//!
//! Random Hurwitz matrices (see [`dissipative`] and [`hurwitz`]):
//! D = −(L Lᵀ/N + c I) + (K − Kᵀ)/√N with c ≥ 0.2 has symmetric part ≤ −c I, so
//! every eigenvalue has real part ≤ −c and ‖e^{Dt}‖₂ ≤ e^{−ct}; the plants of
//! property 3 are of this form. A_m and the solver's A are T D T⁻¹ with
//! T = I + E, ‖E‖_F ≤ 1/2 (so T is invertible, κ₂(T) ≤ 3): the same eigenvalues,
//! but a symmetric part that may be indefinite (non-normal A_m are covered too).
//!
//! Case counts are set per block (`POINTWISE_CASES`, `TRAJECTORY_CASES`,
//! `FORM_TRAJECTORY_CASES`, `SOLVER_CASES`) so that the whole file runs in
//! under ten seconds with the workspace's optimised test profile. To run more (or fewer) cases set
//! `PROPTEST_CASES`, e.g.
//!
//! ```text
//! PROPTEST_CASES=5000 cargo test -p adaptid-core --test lyapunov_properties
//! ```
//!
//! This works although the blocks set `cases` explicitly: in proptest 1.12 the
//! `proptest!` macro passes the block's config through
//! `proptest::test_runner::contextualize_config`, which applies the `PROPTEST_*`
//! environment variables on top of it (so the variable sets the count of every
//! block alike, trajectories included). `PROPTEST_RNG_SEED` fixes the seed.
//! A failing case is shrunk and saved under `tests/lyapunov_properties.proptest-regressions`
//! by proptest's default failure persistence; it is replayed first on later runs.

mod common;

use adaptid_core::check::ensure_symmetric_positive_definite;
use adaptid_core::law::{CertificatePoint, Signals};
use adaptid_core::lyapunov::solve_lyapunov;
use adaptid_core::{
    AdaptationGain, AdaptiveLaw, Euler, FullMatrix, Integrator, LinearPlant, Lyapunov,
    LyapunovCertificate, NormalisedLyapunov, OdeState, Parameterisation, PerChannel, Plant, Rk4,
    SeriesParallel, Simulation, Sinusoid, SumOfSinusoids, Termination,
};
use common::forms::{self, abs_regressor, Form, RegressorBound, Shifted, Slip};
use nalgebra::{DMatrix, SMatrix, SVector};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{TestCaseError, TestRunner};

// ---------------------------------------------------------------------------
// Configuration
// ---------------------------------------------------------------------------

/// Cases per size and law for properties 1 and 2 (cheap: one right-hand side).
const POINTWISE_CASES: u32 = 256;
/// Cases per size and law for property 3 (`TRAJECTORY_STEPS` RK4 steps each).
const TRAJECTORY_CASES: u32 = 24;
/// Cases per form, size and law for property 3 with the other parameterisations.
const FORM_TRAJECTORY_CASES: u32 = 16;
/// Cases per size for property 4.
const SOLVER_CASES: u32 = 256;
/// RK4 steps per trajectory.
const TRAJECTORY_STEPS: usize = 10000;
/// h·L for the trajectories, L the bound of [`check_trajectory`].
const H_L: f64 = 0.01;

/// The block configuration: proptest's defaults (and so its `PROPTEST_*`
/// environment overrides, see the header) with our case count.
fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        ..ProptestConfig::default()
    }
}

/// Relative tolerance of the pointwise identities (properties 1, 2).
///
/// Each side is a sum of products evaluated in f64; its rounding error is at most
/// a few (N + P)·2⁻⁵³ ≲ 1e-14 times the sum of the absolute values of the products
/// involved (the `scale` of [`check_pointwise`]). The solver's residual enters V̇ as
/// εᵀ(A_mᵀP + PA_m + Q)ε, which is of the same relative size (observed: ≤ 2e-16).
/// 1e-9 leaves five decades of headroom, and is still about 100 times smaller than
/// the discrepancy a relative model error of 1e-6 produces (see the negative
/// controls).
const POINTWISE_RTOL: f64 = 1e-9;

// ---------------------------------------------------------------------------
// Random inputs
// ---------------------------------------------------------------------------

/// An R × C matrix with independent entries uniform in [lo, hi).
fn matrix<const R: usize, const C: usize>(
    lo: f64,
    hi: f64,
) -> impl Strategy<Value = SMatrix<f64, R, C>> {
    proptest::collection::vec(lo..hi, R * C).prop_map(|v| SMatrix::from_column_slice(&v))
}

/// A vector with independent entries uniform in [lo, hi).
fn vector<const R: usize>(lo: f64, hi: f64) -> impl Strategy<Value = SVector<f64, R>> {
    matrix::<R, 1>(lo, hi)
}

/// 10^e with e uniform in [lo, hi): log-uniform positive numbers.
fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo..hi).prop_map(|e| 10f64.powf(e))
}

/// D = −(L Lᵀ/N + c I) + (K − Kᵀ)/√N, c ∈ [0.2, 2].
///
/// D + Dᵀ = −2(L Lᵀ/N + c I) ≤ −2c I, so for an eigenpair D v = λ v,
/// Re λ = v*(D + Dᵀ)v / (2|v|²) ≤ −c: D is Hurwitz with margin c, and
/// ‖e^{Dt}‖₂ ≤ e^{−ct} (the bound property 3 uses for the plant).
fn dissipative<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    (
        matrix::<N, N>(-1.0, 1.0),
        0.2..2.0f64,
        matrix::<N, N>(-1.5, 1.5),
    )
        .prop_map(|(l, c, k)| {
            let n = N as f64;
            -(l * l.transpose() / n + SMatrix::identity() * c) + (k - k.transpose()) / n.sqrt()
        })
}

/// T D T⁻¹ with D from [`dissipative`] and T = I + E, ‖E‖_F ≤ 1/2.
///
/// ‖E‖₂ ≤ ‖E‖_F ≤ 1/2 < 1 makes T invertible (κ₂(T) ≤ 1.5/0.5 = 3); similarity
/// keeps the eigenvalues, so the result is Hurwitz with margin ≥ 0.2 (the
/// rounding of the products moves eigenvalues by ~1e-14, far below the margin),
/// while its symmetric part may be indefinite.
fn hurwitz<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    (dissipative::<N>(), matrix::<N, N>(-1.0, 1.0)).prop_map(|(d, e)| {
        let e = e * (0.5 / e.norm().max(0.5));
        let t = SMatrix::<f64, N, N>::identity() + e;
        let t_inv = t
            .try_inverse()
            .expect("‖E‖₂ < 1, so T = I + E is invertible");
        t * d * t_inv
    })
}

/// S = R Rᵀ/N + δ I, δ ∈ [0.05, 1], exactly symmetrised: symmetric positive definite.
fn spd<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    (matrix::<N, N>(-1.0, 1.0), 0.05..1.0f64).prop_map(|(r, delta)| {
        let s = r * r.transpose() / N as f64 + SMatrix::identity() * delta;
        (s + s.transpose()) * 0.5
    })
}

/// Γ in each of its three forms: γ I, diag(γ) and a full SPD γ·S, γ ∈ [0.1, 10].
fn gain<const P: usize>() -> impl Strategy<Value = AdaptationGain<f64, P>> {
    prop_oneof![
        log_uniform(-1.0, 1.0).prop_map(|g| AdaptationGain::scalar(g).unwrap()),
        matrix::<P, 1>(-1.0, 1.0)
            .prop_map(|e| AdaptationGain::diagonal(e.map(|v| 10f64.powf(v))).unwrap()),
        (spd::<P>(), log_uniform(-1.0, 1.0))
            .prop_map(|(s, g)| AdaptationGain::full(s * g).unwrap()),
    ]
}

/// The inputs of properties 1 and 2.
#[derive(Debug, Clone)]
struct PointCase<const N: usize, const M: usize, const P: usize> {
    a_m: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    gain: AdaptationGain<f64, P>,
    alpha: f64,
    /// The plant, arbitrary (the certificate is pointwise: no stability needed).
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, M>,
    x: SVector<f64, N>,
    x_hat: SVector<f64, N>,
    u: SVector<f64, M>,
    theta_hat: SVector<f64, P>,
}

fn point_case<const N: usize, const M: usize, const P: usize>(
) -> impl Strategy<Value = PointCase<N, M, P>> {
    (
        hurwitz::<N>(),
        spd::<N>(),
        gain::<P>(),
        log_uniform(-3.0, 1.0),
        matrix::<N, N>(-3.0, 3.0),
        matrix::<N, M>(-2.0, 2.0),
        vector::<N>(-3.0, 3.0),
        vector::<N>(-3.0, 3.0),
        vector::<M>(-3.0, 3.0),
        vector::<P>(-3.0, 3.0),
    )
        .prop_map(
            |(a_m, q, gain, alpha, a, b, x, x_hat, u, theta_hat)| PointCase {
                a_m,
                q,
                gain,
                alpha,
                a,
                b,
                x,
                x_hat,
                u,
                theta_hat,
            },
        )
}

/// The inputs of property 3.
#[derive(Debug, Clone)]
struct TrajectoryCase<const N: usize, const M: usize, const P: usize> {
    a_m: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    gain: AdaptationGain<f64, P>,
    alpha: f64,
    /// The plant, of the [`dissipative`] form (so x stays bounded).
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, M>,
    x0: SVector<f64, N>,
    x_hat0: SVector<f64, N>,
    /// θ̂(0) − θ.
    theta_tilde0: SVector<f64, P>,
    /// Start the identifier on the plant, x̂(0) = x(0) (ε(0) = 0), instead of at
    /// `x_hat0`: there V̇ = V̈ = 0 at t = 0, nothing masks the integrator's error,
    /// and the per-step bound is at its sharpest.
    start_on_plant: bool,
    /// Input channel i is Σⱼ amplitude[i][j]·sin(frequency[i][j]·t + phase[i][j]).
    amplitude: SMatrix<f64, M, 2>,
    frequency: SMatrix<f64, M, 2>,
    phase: SMatrix<f64, M, 2>,
}

fn trajectory_case<const N: usize, const M: usize, const P: usize>(
) -> impl Strategy<Value = TrajectoryCase<N, M, P>> {
    (
        (
            hurwitz::<N>(),
            spd::<N>(),
            gain::<P>(),
            log_uniform(-3.0, 1.0),
        ),
        (dissipative::<N>(), matrix::<N, M>(-1.0, 1.0)),
        (
            vector::<N>(-1.0, 1.0),
            vector::<N>(-1.0, 1.0),
            vector::<P>(-1.0, 1.0),
            any::<bool>(),
        ),
        (
            matrix::<M, 2>(0.2, 1.5),
            matrix::<M, 2>(0.3, 4.0),
            matrix::<M, 2>(0.0, std::f64::consts::TAU),
        ),
    )
        .prop_map(
            |(
                (a_m, q, gain, alpha),
                (a, b),
                (x0, x_hat0, theta_tilde0, start_on_plant),
                (amplitude, frequency, phase),
            )| TrajectoryCase {
                a_m,
                q,
                gain,
                alpha,
                a,
                b,
                x0,
                x_hat0,
                theta_tilde0,
                start_on_plant,
                amplitude,
                frequency,
                phase,
            },
        )
}

/// The inputs of property 4: A Hurwitz and Q SPD, each scaled by 10^[−3, 3].
fn solver_case<const N: usize>() -> impl Strategy<Value = (SMatrix<f64, N, N>, SMatrix<f64, N, N>)>
{
    (
        hurwitz::<N>(),
        log_uniform(-3.0, 3.0),
        spd::<N>(),
        log_uniform(-3.0, 3.0),
    )
        .prop_map(|(a, sa, q, sq)| (a * sa, q * sq))
}

// ---------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------

/// (λ_min, λ_max) of a symmetric matrix.
fn eigen_range<const R: usize>(m: &SMatrix<f64, R, R>) -> (f64, f64) {
    let e = DMatrix::from_column_slice(R, R, m.as_slice()).symmetric_eigenvalues();
    (e.min(), e.max())
}

fn fail(e: adaptid_core::Error) -> TestCaseError {
    TestCaseError::fail(format!("unexpected error: {e}"))
}

// ---------------------------------------------------------------------------
// Properties 1 and 2: the pointwise certificate
// ---------------------------------------------------------------------------

/// Checks the certificate of `law` at one point, for the full-matrix
/// parameterisation with θ = vec(c.a).
///
/// `plant_a` drives the plant (ẋ = plant_a·x + Bu) while θ = vec(c.a) is what V
/// measures θ̃ against; they are equal in the properties and differ only in the
/// negative control. `alpha` is the α of n_s² = α(xᵀx + uᵀu) that the theory
/// claims for the law (`None`: unnormalised, n_s² = 0).
fn check_pointwise<L, const N: usize, const M: usize, const P: usize>(
    c: &PointCase<N, M, P>,
    plant_a: &SMatrix<f64, N, N>,
    law: L,
    alpha: Option<f64>,
) -> Result<(), TestCaseError>
where
    L: LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    let par = FullMatrix::<f64, N, M, P>::new(c.b).map_err(fail)?;
    let theta = FullMatrix::<f64, N, M, P>::encode(&c.a);
    check_pointwise_with(c, par, &theta, (plant_a, &c.b), law, alpha)
}

/// [`check_pointwise`] for any parameterisation `par`: θ is what V measures θ̃
/// against, `plant` = (A, B) drives the plant (A(θ), B(θ) in the properties).
/// For the full-matrix form it is exactly the check above (the scale below
/// reduces to the full-matrix one term by term).
fn check_pointwise_with<Par, L, const N: usize, const M: usize, const P: usize>(
    c: &PointCase<N, M, P>,
    par: Par,
    theta: &SVector<f64, P>,
    plant: (&SMatrix<f64, N, N>, &SMatrix<f64, N, M>),
    law: L,
    alpha: Option<f64>,
) -> Result<(), TestCaseError>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    L: LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    let (plant_a, plant_b) = plant;
    let plant = LinearPlant::new(*plant_a, *plant_b).map_err(fail)?;
    let identifier = SeriesParallel::builder(c.a_m, par, law)
        .q(c.q)
        .initial_state(c.x_hat)
        .initial_estimate(c.theta_hat)
        .build()
        .map_err(fail)?;
    let (p, law) = (identifier.p(), identifier.law());
    let state = identifier.state().clone();

    // The code's right-hand sides.
    let x_dot = plant.derivative(0.0, &c.x, &c.u);
    let rates = identifier.rates(&c.x, &c.u, &state);
    let eps = c.x - state.x_hat;
    let eps_dot = x_dot - rates.x_hat;
    let theta_tilde = state.theta_hat - theta;

    let at = CertificatePoint {
        p,
        q: &c.q,
        x: &c.x,
        u: &c.u,
        eps: &eps,
        theta_tilde: &theta_tilde,
        state: &state.law,
        parameterisation: identifier.parameterisation(),
    };
    // (a) V̇ by the law's chain rule.
    let v_dot = law.lyapunov_rate(&at, &eps_dot, &rates.theta_hat, &rates.law);
    // (b) V̇ as the central difference of V itself along (ε̇, θ̂̇): for a quadratic V,
    // (V(y + τẏ) − V(y − τẏ)) / 2τ = 2yᵀWẏ exactly, for every τ. τ = √(V(y)/V(ẏ))
    // makes both arguments of the size of y, so the rounding is ≲ 1e-16·V(y ± τẏ)/τ.
    let lyapunov = |e: &SVector<f64, N>, t: &SVector<f64, P>, s: &L::State| {
        law.lyapunov(p, e, t, s)
            .ok_or_else(|| TestCaseError::fail("a certified law must have a V"))
    };
    let v = lyapunov(&eps, &theta_tilde, &state.law)?;
    let v_of_rate = lyapunov(&eps_dot, &rates.theta_hat, &state.law)?;
    let tau = if v > 0.0 && v_of_rate > 0.0 {
        (v / v_of_rate).sqrt()
    } else {
        1.0
    };
    let shifted = |sign: f64| {
        let mut s = state.law.clone();
        s.axpy(sign * tau, &rates.law);
        lyapunov(
            &(eps + eps_dot * (sign * tau)),
            &(theta_tilde + rates.theta_hat * (sign * tau)),
            &s,
        )
    };
    let (v_plus, v_minus) = (shifted(1.0)?, shifted(-1.0)?);
    let v_dot_difference = (v_plus - v_minus) / (2.0 * tau);
    // (c) The rate the proof claims, from the law and from the theory.
    let claimed = law.certified_rate(&at);
    let n2 = alpha.map_or(0.0, |a| a * (c.x.norm_squared() + c.u.norm_squared()));
    let eps_q_eps = eps.dot(&(c.q * eps));
    let eps_p_eps = eps.dot(&(p * eps));
    let theory = -eps_q_eps - 2.0 * n2 * eps_p_eps;

    // The scale the rounding errors are relative to: the sum of the absolute values
    // of every product that enters V̇ (|·| entrywise), i.e. 2|Pε|ᵀ(|ẋ terms| + |x̂̇
    // terms|) for 2εᵀPε̇, 2|θ̃|ᵀ|Γ⁻¹||Γ||ΦᵀPε| for 2θ̃ᵀΓ⁻¹θ̂̇, and the claimed
    // terms. A numerically exact cancellation in V̇ (the −2εᵀPΦθ̃ + 2θ̃ᵀΦᵀPε of the
    // proof) leaves errors of this size, not of the size of V̇.
    // For any parameterisation: f₀ and Φθ̂ as sums of |products| (A₀, B₀ from
    // matrices(0), Φ's products from `abs_regressor`); for the full matrix
    // (A₀ = 0, B₀ = B, |Φ||θ̂| = |Â||x|) these are the terms |B||u| + |Â||x|.
    let gamma = c.gain.to_matrix();
    let gamma_inv = gamma.try_inverse().expect("Γ > 0 is invertible");
    let parameterisation = identifier.parameterisation();
    let (a0, b0) = parameterisation.matrices(&SVector::zeros());
    let phi_abs = abs_regressor(parameterisation, &c.x, &c.u);
    let ax = c.x.abs();
    let known_terms = a0.abs() * ax + b0.abs() * c.u.abs();
    let x_dot_terms = (plant_a.abs() * ax + plant_b.abs() * c.u.abs())
        .sup(&(known_terms + phi_abs * theta.abs()));
    let x_hat_dot_terms =
        known_terms + phi_abs * state.theta_hat.abs() + c.a_m.abs() * eps.abs() + eps.abs() * n2;
    let p_eps_abs = p.abs() * eps.abs();
    let regressor_terms = phi_abs.tr_mul(&p_eps_abs);
    let scale = eps.abs().dot(&(c.q.abs() * eps.abs()))
        + 2.0 * n2 * eps.abs().dot(&p_eps_abs)
        + 2.0 * p_eps_abs.dot(&(x_dot_terms + x_hat_dot_terms))
        + 2.0
            * theta_tilde
                .abs()
                .dot(&(gamma_inv.abs() * (gamma.abs() * regressor_terms)));
    let tol = POINTWISE_RTOL * scale;
    let tol_difference = tol + POINTWISE_RTOL * (v_plus + v_minus) / (2.0 * tau);

    // The theory's n_s² is what the law asks the identifier for.
    let law_n2 = law.normalisation(&c.x, &c.u);
    prop_assert!(
        (law_n2 - n2).abs() <= 1e-14 * n2,
        "n_s² = {law_n2:e}, the theory's α(xᵀx + uᵀu) = {n2:e}"
    );
    prop_assert!(
        (claimed - theory).abs() <= 1e-13 * (eps_q_eps.abs() + 2.0 * n2 * eps_p_eps.abs()),
        "certified_rate = {claimed:e}, the theory's −εᵀQε − 2n_s²εᵀPε = {theory:e}"
    );
    prop_assert!(
        (v_dot - claimed).abs() <= tol,
        "V̇ = {v_dot:e} (chain rule) vs certified {claimed:e}: |Δ| = {:e} > tol = {tol:e}",
        (v_dot - claimed).abs()
    );
    prop_assert!(
        (v_dot_difference - v_dot).abs() <= tol_difference,
        "V̇ = {v_dot_difference:e} (difference of V) vs {v_dot:e} (chain rule): \
         |Δ| = {:e} > tol = {tol_difference:e}",
        (v_dot_difference - v_dot).abs()
    );
    prop_assert!(v >= 0.0, "V = {v:e} < 0");
    prop_assert!(v_dot <= tol, "V̇ = {v_dot:e} > tol = {tol:e}");
    prop_assert!(
        v_dot_difference <= tol_difference,
        "V̇ = {v_dot_difference:e} > {tol_difference:e}"
    );
    prop_assert!(claimed <= tol, "certified V̇ = {claimed:e} > 0");
    Ok(())
}

// ---------------------------------------------------------------------------
// Property 3: V along RK4 trajectories
// ---------------------------------------------------------------------------

/// Safety factor on the leading RK4 error term and on the quadrature error bound
/// (covers the constants of the time-varying terms, see [`check_trajectory`]).
const RK4_SAFETY: f64 = 10.0;

/// Simulates plant + identifier with `integrator` for [`TRAJECTORY_STEPS`] steps of
/// h = [`H_L`]/L, every step recorded, and checks
/// (a) V(t_{k+1}) ≤ V(t_k) + tol_k at every step,
/// (b) |x(t)| stays inside the a-priori bound x̄ that L was computed from,
/// (c) V(T) < V(0), and
/// (d) the energy balance V(0) − V(T) = ∫₀ᵀ −(certified rate) dt (composite
///     Simpson rule over the records) to within tol_balance.
///
/// **The bound L.** Let y = (ε, θ̃) and V = yᵀWy, W = diag(P, Γ⁻¹). Given the plant
/// trajectory x(t), y obeys the linear time-varying system ẏ = M(t) y,
/// M = [[A_m − n_s² I, −Φ(x)], [ΓΦ(x)ᵀP, 0]], ‖Φ(x)‖₂ = |x|. With
///   |x(t)| ≤ x̄ = |x(0)| + ‖B‖_F ū / c  (‖e^{At}‖₂ ≤ e^{−ct}, ū ≥ |u(t)|, c the
///   plant's contraction rate −λ_max((A + Aᵀ)/2) > 0),
///   L = ‖A_m‖_F + n̄_s² + x̄(1 + ‖Γ‖₂‖P‖₂) + max(‖A‖_F, ω_max),
/// L bounds ‖M(t)‖₂ plus the rate at which M(t) varies (the frequencies in x(t):
/// the plant's eigenvalues, |λ| ≤ ‖A‖_F, and the input's ω).
///
/// **(a) tol_k.** RK4 is affine-covariant, so RK4 on (x, x̂, θ̂) is RK4 on (x, ε, θ̃);
/// given the plant's stage values, the y part of a step is linear in y_k, so the
/// local error is proportional to |y_k|: |e_k| ≤ c₅|y_k|, c₅ = (hL)⁵/120·e^{hL}·safety
/// (for constant M this is the tail of the Taylor series of e^{hM} after degree 4;
/// the safety factor 10 covers the constants of the time-varying terms, and the
/// O(h⁵)|x| error of the plant's stages enters y only at O(h⁶)|y|). In the W-norm
/// |e_k|_W ≤ √κ(W)·c₅·√V_k, and the exact flow does not increase V, so
///   V(t_{k+1}) − V(t_k) ≤ 2√V_k|e_k|_W + |e_k|²_W ≤ (2√κ c₅ + κ c₅²)·V_k.
/// To this is added rounding: ε = x − x̂ and θ̃ = θ̂ − θ carry absolute errors of
/// ~2⁻⁵³(|x| + |x̂|) and ~2⁻⁵³(|θ| + |θ̂|) from each step and each evaluation of V,
/// so V carries ~2⁻⁵³·2(‖P‖|ε|(|x| + |x̂|) + ‖Γ⁻¹‖|θ̃|(|θ| + |θ̂|)); 1000 times that
/// is allowed at t_k and at t_{k+1}.
///
/// hL = 0.01 makes c₅ ≈ 8e-12: far above RK4's actual error (no step of any case
/// comes near it), far below the O(h²) error of a first-order method (explicit
/// Euler fails (a) at the first step from ε(0) = 0, where V̇ = V̈ = 0 and its
/// h²|ε̇|²_P is not masked by dissipation; see the negative control), and, except
/// in runs that barely move, far below the decrease of V.
///
/// **(d) tol_balance.** The W-norm of the global error in y is at most
/// E = √κ c₅ Σ_k √V_k (local errors add up; the exact flow is non-expansive in the
/// W-norm). The integrand f = εᵀQε + 2n_s²εᵀPε ≤ f̄|ε|², f̄ = ‖Q‖₂ + 2n̄_s²‖P‖₂, is a
/// product of at most three factors varying at rates ≤ L, so |f⁽⁴⁾| ≤ 3⁴L⁴f̄|y|² and
/// the composite Simpson rule errs by ≤ T/180·h⁴·3⁴L⁴·f̄·ȳ² (times the safety
/// factor), ȳ² = (√V(0) + E)²/λ_min(W). Evaluating f at the numerical instead of
/// the exact states costs ≤ T·f̄/λ_min(W)·(2√V(0)E + E²), V(T) itself is off by
/// ≤ 2√V(0)E + E², and the rounding terms of (a) add up over the steps.
fn check_trajectory<L, I, const N: usize, const M: usize, const P: usize>(
    c: &TrajectoryCase<N, M, P>,
    law: L,
    integrator: I,
) -> Result<(), TestCaseError>
where
    L: LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    I: Integrator<f64>,
{
    let par = FullMatrix::<f64, N, M, P>::new(c.b).map_err(fail)?;
    let theta = FullMatrix::<f64, N, M, P>::encode(&c.a);
    check_trajectory_with(c, par, theta, law, integrator)
}

/// [`check_trajectory`] for any parameterisation: the plant is
/// (A(θ), B(θ)) = `par.matrices(θ)` (for the full matrix, (c.a, c.b) exactly),
/// and ‖Φ(x, u)‖₂ in L is bounded by [`RegressorBound`] (for the full matrix
/// ‖Φ‖₂ = |x|, so L is the one described above).
fn check_trajectory_with<Par, L, I, const N: usize, const M: usize, const P: usize>(
    c: &TrajectoryCase<N, M, P>,
    par: Par,
    theta: SVector<f64, P>,
    law: L,
    integrator: I,
) -> Result<(), TestCaseError>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
        + RegressorBound
        + Clone,
    L: LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    I: Integrator<f64>,
{
    let (plant_a, plant_b) = par.matrices(&theta);
    let plant = LinearPlant::new(plant_a, plant_b).map_err(fail)?;
    let identifier = SeriesParallel::builder(c.a_m, par.clone(), law)
        .q(c.q)
        .initial_state(if c.start_on_plant { c.x0 } else { c.x_hat0 })
        .initial_estimate(theta + c.theta_tilde0)
        .build()
        .map_err(fail)?;
    let p = *identifier.p();
    let input = PerChannel(core::array::from_fn::<_, M, _>(|i| {
        SumOfSinusoids(core::array::from_fn::<_, 2, _>(|j| {
            Sinusoid::new(c.amplitude[(i, j)], c.frequency[(i, j)]).with_phase(c.phase[(i, j)])
        }))
    }));

    // A-priori bounds on the signals, and L.
    let u_bar = SVector::<f64, M>::from_fn(|i, _| c.amplitude.row(i).sum()).norm();
    let (_, sym_max) = eigen_range(&plant_a.symmetric_part());
    let contraction = -sym_max; // ≥ 0.2 by construction of the plant
    prop_assert!(contraction > 0.0, "plant not dissipative: {contraction:e}");
    let x_bar = c.x0.norm() + plant_b.norm() * u_bar / contraction;
    // n_s² of both laws depends on |x| and |u| only, and grows with them.
    let mut x_probe = SVector::<f64, N>::zeros();
    x_probe[0] = x_bar;
    let mut u_probe = SVector::<f64, M>::zeros();
    u_probe[0] = u_bar;
    let n2_bar = identifier.law().normalisation(&x_probe, &u_probe);
    let (gamma_min, gamma_max) = eigen_range(&c.gain.to_matrix());
    let (p_min, p_max) = eigen_range(&p);
    let (_, q_max) = eigen_range(&c.q);
    let omega = c.frequency.max().max(plant_a.norm());
    let phi_bar = par.regressor_bound(x_bar, u_bar);
    let l = c.a_m.norm() + n2_bar + phi_bar * (1.0 + gamma_max * p_max) + omega;
    let h = H_L / l;
    let t_end = TRAJECTORY_STEPS as f64 * h;
    let w_min = p_min.min(1.0 / gamma_max);
    let sqrt_kappa = (p_max.max(1.0 / gamma_min) / w_min).sqrt();
    let c5 = H_L.powi(5) / 120.0 * H_L.exp() * RK4_SAFETY;
    let step_factor = 2.0 * sqrt_kappa * c5 + (sqrt_kappa * c5).powi(2);
    let rounding = |x: &SVector<f64, N>, x_hat: &SVector<f64, N>, theta_hat: &SVector<f64, P>| {
        1e3 * 2.0
            * f64::EPSILON
            * (p_max * (x - x_hat).norm() * (x.norm() + x_hat.norm())
                + (theta_hat - theta).norm() * (theta.norm() + theta_hat.norm()) / gamma_min)
    };

    let outcome = Simulation::new(plant, input, identifier)
        .integrator(integrator)
        .dt(h)
        .t_end(t_end)
        .initial_plant_state(c.x0)
        .true_parameters(theta)
        .run()
        .map_err(fail)?;
    prop_assert_eq!(outcome.termination, Termination::Completed);
    let records = &outcome.trajectory.records;
    prop_assert_eq!(records.len(), TRAJECTORY_STEPS + 1);
    let law = outcome.identifier.law();
    let parameterisation = outcome.identifier.parameterisation();
    // Both laws under test have no internal state.
    let law_state = AdaptiveLaw::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::initial_state(law, (nalgebra::Const, nalgebra::Const, nalgebra::Const));

    let v: Vec<f64> = records
        .iter()
        .map(|r| r.lyapunov.unwrap_or(f64::NAN))
        .collect();
    prop_assert!(
        v.iter().all(|v| v.is_finite() && *v >= 0.0),
        "V not recorded, not finite or negative"
    );
    let round: Vec<f64> = records
        .iter()
        .map(|r| rounding(&r.x, &r.x_hat, &r.theta_hat))
        .collect();
    for (k, pair) in records.windows(2).enumerate() {
        let (now, next) = (&pair[0], &pair[1]);
        // (b)
        prop_assert!(
            next.x.norm() <= x_bar * (1.0 + 1e-12),
            "|x({:e})| = {:e} above its bound {x_bar:e}",
            next.t,
            next.x.norm()
        );
        // (a)
        let tol = step_factor * v[k] + round[k] + round[k + 1];
        prop_assert!(
            v[k + 1] <= v[k] + tol,
            "V rose at step {k} (t = {:e}, h = {h:e}, L = {l:e}): {:e} → {:e}, \
             increase {:e} > tol {tol:e}",
            now.t,
            v[k],
            v[k + 1],
            v[k + 1] - v[k]
        );
    }
    // (c)
    let (v0, v_end) = (v[0], v[TRAJECTORY_STEPS]);
    prop_assert!(
        v_end < v0,
        "V did not decrease: V(0) = {v0:e}, V(T) = {v_end:e}"
    );
    // (d)
    let rate: Vec<f64> = records
        .iter()
        .map(|r| {
            let (eps, theta_tilde) = (r.eps(), r.theta_hat - theta);
            law.certified_rate(&CertificatePoint {
                p: &p,
                q: &c.q,
                x: &r.x,
                u: &r.u,
                eps: &eps,
                theta_tilde: &theta_tilde,
                state: &law_state,
                parameterisation,
            })
        })
        .collect();
    let simpson = |f: &[f64]| {
        let interior: f64 = f[1..f.len() - 1]
            .iter()
            .enumerate()
            .map(|(i, v)| if i % 2 == 0 { 4.0 * v } else { 2.0 * v })
            .sum();
        h / 3.0 * (f[0] + interior + f[f.len() - 1])
    };
    let dissipated = -simpson(&rate);
    let e_acc = sqrt_kappa * c5 * v[..TRAJECTORY_STEPS].iter().map(|v| v.sqrt()).sum::<f64>();
    let f_bar = q_max + 2.0 * n2_bar * p_max;
    let y2_bar = (v0.sqrt() + e_acc).powi(2) / w_min;
    let drift = 2.0 * v0.sqrt() * e_acc + e_acc.powi(2);
    let quadrature = RK4_SAFETY * t_end / 180.0 * (3.0 * H_L).powi(4) * f_bar * y2_bar;
    let tol_balance = quadrature
        + drift * (1.0 + t_end * f_bar / w_min)
        + round.iter().sum::<f64>()
        + 1e3 * f64::EPSILON * dissipated;
    prop_assert!(
        ((v0 - v_end) - dissipated).abs() <= tol_balance,
        "energy balance: V(0) − V(T) = {:e} but ∫ −rate = {dissipated:e}; \
         |Δ| = {:e} > tol {tol_balance:e}",
        v0 - v_end,
        ((v0 - v_end) - dissipated).abs()
    );
    Ok(())
}

// ---------------------------------------------------------------------------
// Property 4: the Lyapunov solver
// ---------------------------------------------------------------------------

fn check_solver<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> Result<(), TestCaseError> {
    let p = solve_lyapunov(a, q).map_err(fail)?;
    prop_assert_eq!(p, p.transpose(), "P is not exactly symmetric");
    prop_assert!(
        ensure_symmetric_positive_definite("P", &p).is_ok(),
        "P is not SPD: {:?}",
        ensure_symmetric_positive_definite("P", &p)
    );
    prop_assert!(p.cholesky().is_some(), "Cholesky of P failed");
    // Frobenius norms.
    let residual = (a.transpose() * p + p * a + q).norm();
    prop_assert!(
        residual <= 1e-10 * q.norm(),
        "‖AᵀP + PA + Q‖_F = {residual:e} > 1e-10·‖Q‖_F = {:e}",
        1e-10 * q.norm()
    );
    Ok(())
}

// ---------------------------------------------------------------------------
// The properties, for every size
// ---------------------------------------------------------------------------

macro_rules! for_sizes {
    ($($module:ident => (N = $n:literal, M = $m:literal)),* $(,)?) => {$(
        mod $module {
            use super::*;

            const N: usize = $n;
            const M: usize = $m;
            const P: usize = $n * $n;

            proptest! {
                #![proptest_config(config(POINTWISE_CASES))]

                #[test]
                fn lyapunov_law_certificate_holds_pointwise(c in point_case::<N, M, P>()) {
                    check_pointwise(&c, &c.a, Lyapunov::new(c.gain.clone()), None)?;
                }

                #[test]
                fn normalised_law_certificate_holds_pointwise(c in point_case::<N, M, P>()) {
                    let law = NormalisedLyapunov::new(c.gain.clone(), c.alpha).map_err(fail)?;
                    check_pointwise(&c, &c.a, law, Some(c.alpha))?;
                }
            }

            proptest! {
                #![proptest_config(config(TRAJECTORY_CASES))]

                #[test]
                fn lyapunov_law_v_does_not_increase_along_rk4(
                    c in trajectory_case::<N, M, P>()
                ) {
                    check_trajectory(&c, Lyapunov::new(c.gain.clone()), Rk4)?;
                }

                #[test]
                fn normalised_law_v_does_not_increase_along_rk4(
                    c in trajectory_case::<N, M, P>()
                ) {
                    let law = NormalisedLyapunov::new(c.gain.clone(), c.alpha).map_err(fail)?;
                    check_trajectory(&c, law, Rk4)?;
                }
            }

            proptest! {
                #![proptest_config(config(SOLVER_CASES))]

                #[test]
                fn solve_lyapunov_is_spd_with_small_residual(
                    (a, q) in solver_case::<N>()
                ) {
                    check_solver(&a, &q)?;
                }
            }
        }
    )*};
}

for_sizes!(
    n2 => (N = 2, M = 1),
    n3 => (N = 3, M = 2),
    n4 => (N = 4, M = 2),
    n5 => (N = 5, M = 2),
    n6 => (N = 6, M = 2),
);

/// Properties 1–3 for the other parameterisations: `FullAB`, `Masked` with
/// random distinct entries of A and B, `Affine` with random directions (see
/// `common::forms`). The form is built around the case's plant (A, B) — the
/// pointwise cases' arbitrary one, the trajectories' dissipative one — so that
/// A(θ) = A, B(θ) = B, and the plant is driven by `matrices(θ)`, not by the
/// structured products under test.
macro_rules! for_forms {
    ($($module:ident => ($form:ident, N = $n:literal, M = $m:literal, P = $p:literal)),* $(,)?) => {$(
        mod $module {
            use super::*;

            const N: usize = $n;
            const M: usize = $m;
            const P: usize = $p;

            fn pointwise<L: LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>>(
                c: &PointCase<N, M, P>,
                form: &impl Form<N, M, P>,
                law: L,
                alpha: Option<f64>,
            ) -> Result<(), TestCaseError> {
                let (par, theta) = form.build(&c.a, &c.b);
                let (a, b) = par.matrices(&theta);
                check_pointwise_with(c, par, &theta, (&a, &b), law, alpha)
            }

            fn trajectory<L: LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>>(
                c: &TrajectoryCase<N, M, P>,
                form: &impl Form<N, M, P>,
                law: L,
            ) -> Result<(), TestCaseError> {
                let (par, theta) = form.build(&c.a, &c.b);
                check_trajectory_with(c, par, theta, law, Rk4)
            }

            proptest! {
                #![proptest_config(config(POINTWISE_CASES))]

                #[test]
                fn lyapunov_law_certificate_holds_pointwise(
                    c in point_case::<N, M, P>(),
                    form in forms::$form::<N, M, P>(),
                ) {
                    pointwise(&c, &form, Lyapunov::new(c.gain.clone()), None)?;
                }

                #[test]
                fn normalised_law_certificate_holds_pointwise(
                    c in point_case::<N, M, P>(),
                    form in forms::$form::<N, M, P>(),
                ) {
                    let law = NormalisedLyapunov::new(c.gain.clone(), c.alpha).map_err(fail)?;
                    pointwise(&c, &form, law, Some(c.alpha))?;
                }
            }

            proptest! {
                #![proptest_config(config(FORM_TRAJECTORY_CASES))]

                #[test]
                fn lyapunov_law_v_does_not_increase_along_rk4(
                    c in trajectory_case::<N, M, P>(),
                    form in forms::$form::<N, M, P>(),
                ) {
                    trajectory(&c, &form, Lyapunov::new(c.gain.clone()))?;
                }

                #[test]
                fn normalised_law_v_does_not_increase_along_rk4(
                    c in trajectory_case::<N, M, P>(),
                    form in forms::$form::<N, M, P>(),
                ) {
                    let law = NormalisedLyapunov::new(c.gain.clone(), c.alpha).map_err(fail)?;
                    trajectory(&c, &form, law)?;
                }
            }
        }
    )*};
}

for_forms!(
    full_ab_n2 => (full_ab, N = 2, M = 1, P = 6),
    full_ab_n3 => (full_ab, N = 3, M = 2, P = 15),
    full_ab_n4 => (full_ab, N = 4, M = 2, P = 24),
    masked_n2 => (masked, N = 2, M = 1, P = 3),
    masked_n3 => (masked, N = 3, M = 2, P = 5),
    masked_n4 => (masked, N = 4, M = 2, P = 9),
    affine_n2 => (affine, N = 2, M = 1, P = 2),
    affine_n3 => (affine, N = 3, M = 2, P = 4),
    affine_n4 => (affine, N = 4, M = 2, P = 6),
);

// ---------------------------------------------------------------------------
// Negative controls: the checks above can fail
// ---------------------------------------------------------------------------

/// `count` cases of `strategy` from a fixed seed.
fn samples<S: Strategy>(strategy: S, count: usize) -> Vec<S::Value> {
    let mut runner = TestRunner::deterministic();
    (0..count)
        .map(|_| strategy.new_tree(&mut runner).unwrap().current())
        .collect()
}

/// A law with the P of θ̂̇ = ΓΦᵀPε forgotten (θ̂̇ = ΓΦᵀε) but the certificate of
/// [`Lyapunov`]: a plausible implementation bug.
struct ForgetsP<const P: usize>(Lyapunov<f64, P>);

impl<const N: usize, const M: usize, const P: usize>
    AdaptiveLaw<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> for ForgetsP<P>
{
    type State = adaptid_core::state::NoState<f64>;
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
        _state: &Self::State,
    ) -> (SVector<f64, P>, Self::State) {
        let g = s.parameterisation.apply_transpose(s.x, s.u, s.eps);
        (self.0.gain().apply(&g), Self::State::default())
    }
    fn lyapunov(
        &self,
        p: &SMatrix<f64, N, N>,
        eps: &SVector<f64, N>,
        theta_tilde: &SVector<f64, P>,
        state: &Self::State,
    ) -> Option<f64> {
        AdaptiveLaw::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::lyapunov(
            &self.0,
            p,
            eps,
            theta_tilde,
            state,
        )
    }
}

impl<const N: usize, const M: usize, const P: usize>
    LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
    for ForgetsP<P>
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
        eps_dot: &SVector<f64, N>,
        theta_hat_dot: &SVector<f64, P>,
        state_dot: &Self::State,
    ) -> f64 {
        LyapunovCertificate::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::lyapunov_rate(
            &self.0,
            at,
            eps_dot,
            theta_hat_dot,
            state_dot,
        )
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

#[test]
fn pointwise_check_detects_a_relative_model_error_of_1e_6() {
    for c in samples(point_case::<3, 2, 9>(), 64) {
        // Perturb the plant in the direction that biases V̇ most,
        // δA = η‖A‖_F (Pε)xᵀ/(|Pε||x|): V̇ changes by 2η‖A‖_F|Pε||x|.
        let p = solve_lyapunov(&c.a_m, &c.q).unwrap();
        let p_eps = p * (c.x - c.x_hat);
        let direction = p_eps * c.x.transpose() / (p_eps.norm() * c.x.norm());
        let perturbed = c.a + direction * (1e-6 * c.a.norm());
        let plain = check_pointwise(&c, &perturbed, Lyapunov::new(c.gain.clone()), None);
        assert!(plain.is_err(), "a 1e-6 model error went unnoticed: {c:?}");
        let law = NormalisedLyapunov::new(c.gain.clone(), c.alpha).unwrap();
        let normalised = check_pointwise(&c, &perturbed, law, Some(c.alpha));
        assert!(
            normalised.is_err(),
            "a 1e-6 model error went unnoticed: {c:?}"
        );
        // The unperturbed case passes, so it is the perturbation that is detected.
        assert!(check_pointwise(&c, &c.a, Lyapunov::new(c.gain.clone()), None).is_ok());
    }
}

#[test]
fn pointwise_check_detects_a_law_that_forgets_p() {
    for c in samples(point_case::<3, 2, 9>(), 64) {
        let result = check_pointwise(&c, &c.a, ForgetsP(Lyapunov::new(c.gain.clone())), None);
        assert!(result.is_err(), "θ̂̇ = ΓΦᵀε passed as certified: {c:?}");
    }
}

#[test]
fn trajectory_check_rejects_explicit_euler() {
    // Same cases (started on the plant, ε(0) = 0), same h and tolerance as the RK4
    // property: Euler's first step raises V by h²ε̇ᵀPε̇ > 0 (V̇ = V̈ = 0 there, so no
    // dissipation masks it), which exceeds the fifth-order allowance.
    for mut c in samples(trajectory_case::<3, 2, 9>(), 16) {
        c.start_on_plant = true;
        let rk4 = check_trajectory(&c, Lyapunov::new(c.gain.clone()), Rk4);
        assert!(rk4.is_ok(), "RK4 fails: {rk4:?}");
        let euler = check_trajectory(&c, Lyapunov::new(c.gain.clone()), Euler);
        assert!(euler.is_err(), "explicit Euler passed the RK4 bound: {c:?}");
    }
}

/// The pointwise check of property 1 or 2 for a parameterisation built from
/// `form` around the case's plant, wrapped in [`Shifted`] when `slip` is given.
fn pointwise_with_slip<F, const N: usize, const M: usize, const P: usize>(
    c: &PointCase<N, M, P>,
    form: &F,
    slip: Option<Slip>,
    normalised: bool,
) -> Result<(), TestCaseError>
where
    F: Form<N, M, P>,
{
    let (inner, theta) = form.build(&c.a, &c.b);
    let (a, b) = inner.matrices(&theta);
    let par = Shifted {
        inner,
        slip: slip.unwrap_or(Slip::Nowhere),
    };
    if normalised {
        let law = NormalisedLyapunov::new(c.gain.clone(), c.alpha).map_err(fail)?;
        check_pointwise_with(c, par, &theta, (&a, &b), law, Some(c.alpha))
    } else {
        check_pointwise_with(
            c,
            par,
            &theta,
            (&a, &b),
            Lyapunov::new(c.gain.clone()),
            None,
        )
    }
}

#[test]
fn pointwise_check_detects_an_index_shift_in_masked_apply_and_affine_apply_transpose() {
    // The shifted `apply` enters x̂̇ (so ε̇ ≠ A_mε − Φθ̃), the shifted transpose
    // enters θ̂̇ (so the cross terms of V̇ no longer cancel): either way the
    // chain rule leaves the certified rate, at every sampled point.
    let cases = samples(point_case::<3, 2, 5>(), 64);
    let masked = samples(forms::masked::<3, 2, 5>(), 64);
    let cases4 = samples(point_case::<3, 2, 4>(), 64);
    let affine = samples(forms::affine::<3, 2, 4>(), 64);
    for normalised in [false, true] {
        for k in 0..64 {
            let (c, m) = (&cases[k], &masked[k]);
            assert!(pointwise_with_slip(c, m, None, normalised).is_ok());
            assert!(
                pointwise_with_slip(c, m, Some(Slip::Apply), normalised).is_err(),
                "Masked with a shifted apply passed: {m:?}, {c:?}"
            );
            let (c, f) = (&cases4[k], &affine[k]);
            assert!(pointwise_with_slip(c, f, None, normalised).is_ok());
            assert!(
                pointwise_with_slip(c, f, Some(Slip::Transpose), normalised).is_err(),
                "Affine with a shifted apply_transpose passed: {f:?}, {c:?}"
            );
        }
    }
}

/// Property 3's check (the Lyapunov law) for a parameterisation built from
/// `form` around the case's plant, wrapped in [`Shifted`] when `slip` is given.
fn trajectory_with_slip<F, const N: usize, const M: usize, const P: usize>(
    c: &TrajectoryCase<N, M, P>,
    form: &F,
    slip: Option<Slip>,
) -> Result<(), TestCaseError>
where
    F: Form<N, M, P>,
{
    let (inner, theta) = form.build(&c.a, &c.b);
    let par = Shifted {
        inner,
        slip: slip.unwrap_or(Slip::Nowhere),
    };
    check_trajectory_with(c, par, theta, Lyapunov::new(c.gain.clone()), Rk4)
}

#[test]
fn trajectory_check_detects_an_index_shift_in_masked_apply_and_affine_apply_transpose() {
    // The same cases pass with the real parameterisation and fail with the
    // shifted one, started on the plant (ε(0) = 0) or off it.
    let cases = samples(trajectory_case::<3, 2, 5>(), 16);
    let masked = samples(forms::masked::<3, 2, 5>(), 16);
    let cases4 = samples(trajectory_case::<3, 2, 4>(), 16);
    let affine = samples(forms::affine::<3, 2, 4>(), 16);
    for k in 0..16 {
        for on_plant in [false, true] {
            let mut c = cases[k].clone();
            c.start_on_plant = on_plant;
            assert!(trajectory_with_slip(&c, &masked[k], None).is_ok());
            assert!(
                trajectory_with_slip(&c, &masked[k], Some(Slip::Apply)).is_err(),
                "Masked with a shifted apply passed: {:?}, {c:?}",
                masked[k]
            );
            let mut c = cases4[k].clone();
            c.start_on_plant = on_plant;
            assert!(trajectory_with_slip(&c, &affine[k], None).is_ok());
            assert!(
                trajectory_with_slip(&c, &affine[k], Some(Slip::Transpose)).is_err(),
                "Affine with a shifted apply_transpose passed: {:?}, {c:?}",
                affine[k]
            );
        }
    }
}
