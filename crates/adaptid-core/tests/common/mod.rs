//! The generic certificate check shared by the law property tests: any law
//! that implements `LyapunovCertificate`, at any point, any parameterisation.

#![allow(dead_code)]

pub mod forms;

use adaptid_core::law::CertificatePoint;
use adaptid_core::IdentifierState;
use adaptid_core::{LyapunovCertificate, OdeState, Parameterisation, SeriesParallel};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Turns a library error into a test failure.
pub fn fail(e: adaptid_core::Error) -> TestCaseError {
    TestCaseError::fail(format!("unexpected error: {e}"))
}

/// An R × C matrix with independent entries uniform in [lo, hi).
pub fn matrix<const R: usize, const C: usize>(
    lo: f64,
    hi: f64,
) -> impl Strategy<Value = SMatrix<f64, R, C>> {
    proptest::collection::vec(lo..hi, R * C).prop_map(|v| SMatrix::from_column_slice(&v))
}

/// A vector with independent entries uniform in [lo, hi).
pub fn vector<const R: usize>(lo: f64, hi: f64) -> impl Strategy<Value = SVector<f64, R>> {
    matrix::<R, 1>(lo, hi)
}

/// 10^e with e uniform in [lo, hi).
pub fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo..hi).prop_map(|e| 10f64.powf(e))
}

/// S = R Rᵀ/N + δ I, δ ∈ [0.05, 1], exactly symmetric: SPD with κ ≤ (1 + 0.05·N)/0.05·… bounded.
pub fn spd<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    (matrix::<N, N>(-1.0, 1.0), 0.05..1.0f64).prop_map(|(r, delta)| {
        let s = r * r.transpose() / N as f64 + SMatrix::identity() * delta;
        (s + s.transpose()) * 0.5
    })
}

/// What [`check_certificate`] measured, for further law-specific checks.
#[derive(Debug, Clone, Copy)]
pub struct Measured {
    /// V at the point.
    pub v: f64,
    /// V̇ by the law's chain rule along the code's rates.
    pub chain: f64,
    /// V̇ by Richardson-extrapolated central differences of V.
    pub difference: f64,
    /// The certified rate (or bound).
    pub certified: f64,
    /// The comparison scale (see [`check_certificate`]).
    pub scale: f64,
}

/// Relative tolerance of chain rule vs certified rate, against the scale S.
///
/// Both sides are sums of a few dozen products of O(S) size (after the
/// cancellation of the cross terms ±2θ̃ᵀΦᵀ…), plus, for least squares, a
/// Cholesky solve with Γ of condition ≤ 1e3 in these tests: rounding
/// ≲ 1e3·P·2⁻⁵³·S ≈ 1e-11·S. 1e-9 leaves two decades; a law that omits its
/// normalisation m² ≥ 1.01 is off by ≥ 1 % of S (see the negative control).
pub const RTOL: f64 = 1e-9;

/// The generic pointwise certificate check (the chain of the foundation's
/// Lyapunov-law test, for any law):
///
/// 1. the code's right-hand sides: ẋ = `x_dot`, (x̂̇, θ̂̇, law-state rate) from
///    [`SeriesParallel::rates`], ε̇ = ẋ − x̂̇;
/// 2. V̇ by the law's chain rule [`LyapunovCertificate::lyapunov_rate`];
/// 3. V̇ as the derivative of V itself along the rates, by central
///    differences D(τ) = (V(y + τẏ) − V(y − τẏ))/2τ with one Richardson step
///    (4D(τ/2) − D(τ))/3, exact for V of degree ≤ 4 in the step and O(τ⁴)
///    otherwise (least squares' θ̃ᵀΓ⁻¹θ̃ is rational in Γ);
/// 4. the certified rate: equal to (2) when `EXACT`, an upper bound otherwise,
///    and ≤ 0.
///
/// τ = min(10⁻² τ₀, `tau_max`), τ₀ = √(V(y)/V(ẏ)) the time scale on which y
/// moves by its own size; `tau_max` lets a law keep y ± τẏ in its domain (for
/// least squares, Γ ± τΓ̇ > 0). The truncation error is then ≲ 10⁻⁸ S and
/// the rounding ≲ 2⁻⁵³ V/τ; the difference is compared with tolerance
/// 10⁻⁶ S + 10⁻¹³ (V(y+τẏ) + V(y−τẏ))/τ.
///
/// S = √(V(y)·V(ẏ)) + |V̇_chain| + |certified| is the scale of V̇: for a
/// quadratic V = yᵀWy, |2yᵀWẏ| ≤ 2√(V(y)V(ẏ)).
#[allow(clippy::too_many_arguments)]
pub fn check_certificate<Par, L, const N: usize, const M: usize, const P: usize>(
    identifier: &SeriesParallel<f64, Par, L, N, M, P>,
    state: &IdentifierState<f64, N, P, L::State>,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    x_dot: &SVector<f64, N>,
    theta: &SVector<f64, P>,
    tau_max: f64,
) -> Result<Measured, TestCaseError>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
    L: LyapunovCertificate<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    let (p, q, law) = (identifier.p(), identifier.q(), identifier.law());
    let rates = identifier.rates(x, u, state);
    let eps = x - state.x_hat;
    let eps_dot = x_dot - rates.x_hat;
    let theta_tilde = state.theta_hat - theta;
    let at = CertificatePoint {
        p,
        q,
        x,
        u,
        eps: &eps,
        theta_tilde: &theta_tilde,
        state: &state.law,
        parameterisation: identifier.parameterisation(),
    };
    let chain = law.lyapunov_rate(&at, &eps_dot, &rates.theta_hat, &rates.law);
    let certified = law.certified_rate(&at);

    let lyap = |e: &SVector<f64, N>, t: &SVector<f64, P>, s: &L::State| {
        law.lyapunov(p, e, t, s)
            .ok_or_else(|| TestCaseError::fail("a certified law must have a V here"))
    };
    let v = lyap(&eps, &theta_tilde, &state.law)?;
    let v_rate = lyap(&eps_dot, &rates.theta_hat, &state.law)?;
    let tau0 = if v > 0.0 && v_rate > 0.0 {
        (v / v_rate).sqrt()
    } else {
        1.0
    };
    let tau = (1e-2 * tau0).min(tau_max);
    let at_step = |s: f64| {
        let mut ls = state.law.clone();
        ls.axpy(s, &rates.law);
        lyap(
            &(eps + eps_dot * s),
            &(theta_tilde + rates.theta_hat * s),
            &ls,
        )
    };
    let (vp, vm) = (at_step(tau)?, at_step(-tau)?);
    let (vp2, vm2) = (at_step(tau / 2.0)?, at_step(-tau / 2.0)?);
    let d1 = (vp - vm) / (2.0 * tau);
    let d2 = (vp2 - vm2) / tau;
    let difference = (4.0 * d2 - d1) / 3.0;

    let scale = (v * v_rate).sqrt() + chain.abs() + certified.abs();
    let tol = RTOL * scale;
    let tol_difference = 1e-6 * scale + 1e-13 * (vp + vm) / tau;

    prop_assert!(chain.is_finite() && certified.is_finite() && difference.is_finite());
    prop_assert!(v >= 0.0, "V = {v:e} < 0");
    prop_assert!(
        (difference - chain).abs() <= tol_difference,
        "V̇ = {difference:e} (difference of V) vs {chain:e} (chain rule): |Δ| = {:e} > {tol_difference:e}",
        (difference - chain).abs()
    );
    if L::EXACT {
        prop_assert!(
            (chain - certified).abs() <= tol,
            "V̇ = {chain:e} (chain rule) vs certified {certified:e}: |Δ| = {:e} > {tol:e}",
            (chain - certified).abs()
        );
    } else {
        prop_assert!(
            chain <= certified + tol,
            "V̇ = {chain:e} above the certified bound {certified:e} (tol {tol:e})"
        );
    }
    prop_assert!(certified <= tol, "certified V̇ = {certified:e} > 0");
    prop_assert!(chain <= tol, "V̇ = {chain:e} > 0");
    Ok(Measured {
        v,
        chain,
        difference,
        certified,
        scale,
    })
}
