//! Each robust modification against its own guarantee (theory §4): bounded
//! estimates under a bounded disturbance.
//!
//! The plant is ẍ = −4x − 0.4ẋ + u + d(t) in state form, with an additive
//! disturbance |d(t)| ≤ d̄ on both states (a closure plant) that the
//! identifier's model does not have, and a weak single-frequency input.
//! θ = vec A, the identifier is the series-parallel one with A_m = −2I, Q = I
//! (so P = I/4), Γ = γI.
//!
//! With ε̇ = A_mε − Φθ̃ + d, V = εᵀPε + θ̃ᵀθ̃/γ and ‖P‖ = 1/4, the proofs give a
//! bound V̄ that V(t) may not exceed (derivations at each test). The check is
//! max_t V(t) ≤ V̄·(1 + 10⁻⁶): RK4 at h = 10⁻³ is accurate far beyond 10⁻⁶ on
//! this slow plant (rates ≲ 10), so only a violated bound fails it.
//! The dead zone is checked on the normalised gradient of the filtered model,
//! where its guarantee is that V = θ̃ᵀΓ⁻¹θ̃/2 does not increase at all.

mod common;

use adaptid_core::robust::{DeadZone, EModification, FixedSigma, Modified, SwitchingSigma};
use adaptid_core::NormalisedGradient;
use adaptid_core::{
    AdaptationGain, AdaptiveLaw, FullMatrix, Lyapunov, PerChannel, Simulation, Sinusoid,
    Termination,
};
use common::{fail, log_uniform, vector};
use nalgebra::{SMatrix, SVector, Vector1, Vector2};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

#[derive(Debug, Clone)]
struct Case {
    gamma: f64,
    /// σ, σ₀, ν or the dead zone's scale, as the test reads it.
    strength: f64,
    d_bar: f64,
    theta_tilde0: SVector<f64, 4>,
}

fn case() -> impl Strategy<Value = Case> {
    (
        log_uniform(0.0, 1.0),
        log_uniform(-2.0, 0.0),
        log_uniform(-1.0, 0.0),
        vector::<4>(-2.0, 2.0),
    )
        .prop_map(|(gamma, strength, d_bar, theta_tilde0)| Case {
            gamma,
            strength,
            d_bar,
            theta_tilde0,
        })
}

fn a() -> SMatrix<f64, 2, 2> {
    SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.4)
}

fn b() -> SMatrix<f64, 2, 1> {
    SMatrix::<f64, 2, 1>::new(0.0, 1.0)
}

/// Runs `law` on the disturbed plant for T = 50 and returns V along the run.
fn run_disturbed<L>(c: &Case, law: L) -> Result<Vec<f64>, TestCaseError>
where
    L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>,
{
    let (a, b, d_bar) = (a(), b(), c.d_bar);
    let theta = FullMatrix::<f64, 2, 1, 4>::encode(&a);
    // |d| ≤ d̄: (sin, cos)/√2 scaled by d̄.
    let plant = move |t: f64, x: &Vector2<f64>, u: &Vector1<f64>| {
        a * x + b * u + Vector2::new((0.7 * t).sin(), (1.9 * t).cos()) * (d_bar / 2f64.sqrt())
    };
    let id = adaptid_core::SeriesParallel::builder(
        -2.0 * SMatrix::<f64, 2, 2>::identity(),
        FullMatrix::<f64, 2, 1, 4>::new(b).map_err(fail)?,
        law,
    )
    .initial_estimate(theta + c.theta_tilde0)
    .build()
    .map_err(fail)?;
    let out = Simulation::new(plant, PerChannel([Sinusoid::new(0.5, 0.3)]), id)
        .dt(1e-3)
        .t_end(50.0)
        .record_every(1e-2)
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
    prop_assert!(v.iter().all(|v| v.is_finite()));
    Ok(v)
}

fn check_bound(v: &[f64], bound: f64) -> Result<(), TestCaseError> {
    let worst = v.iter().copied().fold(0.0, f64::max);
    prop_assert!(
        worst <= bound * (1.0 + 1e-6),
        "V reached {worst:e} above its bound {bound:e}"
    );
    Ok(())
}

const P_NORM: f64 = 0.25; // ‖P‖ for A_m = −2I, Q = I
const THETA_NORM_SQ: f64 = 1.0 + 16.0 + 0.16; // |vec A|²

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    /// V̇ ≤ −|ε|²/2 + 2‖P‖²d̄² − σ|θ̃|² + σ|θ|² ≤ −c₀V + c₁ with
    /// c₀ = min(1/(2‖P‖), σγ), c₁ = 2‖P‖²d̄² + σ|θ|², so V ≤ max(V(0), c₁/c₀).
    #[test]
    fn fixed_sigma_keeps_v_below_its_bound(c in case()) {
        let sigma = c.strength;
        let law = Modified::new(Lyapunov::new(AdaptationGain::scalar(c.gamma).unwrap()), FixedSigma::new(sigma).unwrap());
        let v = run_disturbed(&c, law)?;
        let c0 = (1.0 / (2.0 * P_NORM)).min(sigma * c.gamma);
        let c1 = 2.0 * P_NORM.powi(2) * c.d_bar.powi(2) + sigma * THETA_NORM_SQ;
        check_bound(&v, v[0].max(c1 / c0))?;
    }

    /// V̇ ≤ |ε|(−|ε| + 2‖P‖d̄ + ν|θ|² − ν|θ̃|²): V̇ > 0 only where |ε| < e₀ and
    /// |θ̃|² < e₀/ν, e₀ = 2‖P‖d̄ + ν|θ|², so V ≤ max(V(0), ‖P‖e₀² + e₀/(νγ)).
    #[test]
    fn e_modification_keeps_v_below_its_bound(c in case()) {
        let nu = c.strength;
        let law = Modified::new(Lyapunov::new(AdaptationGain::scalar(c.gamma).unwrap()), EModification::new(nu).unwrap());
        let v = run_disturbed(&c, law)?;
        let e0 = 2.0 * P_NORM * c.d_bar + nu * THETA_NORM_SQ;
        check_bound(&v, v[0].max(P_NORM * e0 * e0 + e0 / (nu * c.gamma)))?;
    }

    /// With M₀ > |θ|, σ_sθ̃ᵀθ̂ ≥ 0 everywhere and = σ₀|θ̂|(|θ̂| − |θ|) beyond 2M₀,
    /// so V̇ ≤ −|ε|² + 2‖P‖d̄|ε| − 2σ_sθ̃ᵀθ̂ > 0 only where |ε| < 2‖P‖d̄ and
    /// |θ̂| < R = max(2M₀, (|θ| + √(|θ|² + 2‖P‖²d̄²/σ₀))/2):
    /// V ≤ max(V(0), ‖P‖(2‖P‖d̄)² + (R + |θ|)²/γ).
    #[test]
    fn switching_sigma_keeps_v_below_its_bound(c in case()) {
        let (sigma0, theta_norm) = (c.strength, THETA_NORM_SQ.sqrt());
        let m0 = 1.2 * theta_norm;
        let law = Modified::new(
            Lyapunov::new(AdaptationGain::scalar(c.gamma).unwrap()),
            SwitchingSigma::new(sigma0, m0, 2.0).unwrap(),
        );
        let v = run_disturbed(&c, law)?;
        let root = (theta_norm + (THETA_NORM_SQ + 2.0 * (P_NORM * c.d_bar).powi(2) / sigma0).sqrt()) / 2.0;
        let r = (2.0 * m0).max(root);
        let bound = P_NORM * (2.0 * P_NORM * c.d_bar).powi(2) + (r + theta_norm).powi(2) / c.gamma;
        check_bound(&v, v[0].max(bound))?;
    }

    /// On the filtered model z = Φ_fθ + η with |η| ≤ d̄/λ (the disturbance
    /// filtered by 1/(s + λ) from zero), so with g₀ = d̄/λ the dead zone adapts
    /// only when |e| ≥ |e|/m > g₀ ≥ |η|, where θ̃ᵀΦ_fᵀe = (η − e)ᵀe ≤ |e|(|η| − |e|) < 0:
    /// V = θ̃ᵀΓ⁻¹θ̃/2 never increases.
    #[test]
    fn dead_zone_keeps_v_from_increasing(c in case()) {
        let lambda = 2.0;
        let base = NormalisedGradient::new(AdaptationGain::scalar(c.gamma).unwrap(), lambda, c.strength).unwrap();
        let law = Modified::new(base, DeadZone::new(c.d_bar / lambda).unwrap());
        let v = run_disturbed(&c, law)?;
        check_bound(&v, v[0])?;
    }
}

#[test]
fn without_a_dead_zone_the_disturbance_can_raise_v() {
    // The dead-zone test can fail: the plain gradient under the same
    // disturbance lets V rise above V(0) in some of these cases.
    let cases = [0.5, 1.0, 2.0].map(|g| Case {
        gamma: g,
        strength: 0.1,
        d_bar: 1.0,
        theta_tilde0: SVector::<f64, 4>::new(0.01, -0.01, 0.01, 0.01),
    });
    let rose = cases.iter().any(|c| {
        let law =
            NormalisedGradient::new(AdaptationGain::scalar(c.gamma).unwrap(), 2.0, c.strength)
                .unwrap();
        let v = run_disturbed(c, law).unwrap();
        v.iter().copied().fold(0.0, f64::max) > v[0] * (1.0 + 1e-6)
    });
    assert!(
        rose,
        "the disturbance never raised V: the dead-zone test would be vacuous"
    );
}
