//! Property tests of the two projections (theory §4) against their own
//! guarantee, at points on the boundary of the set, outside it and inside it,
//! with a non-scalar Γ.
//!
//! What `robust.rs` promises, for the base rate Γg at θ̂ and the projected rate
//! d = `modify(Γg, θ̂, ·, v ↦ Γv)`:
//!
//! - **Ball** |θ − c| ≤ r: with w = θ̂ − c, d = Γg when |w| < r or wᵀΓg ≤ 0;
//!   otherwise d = Γg − Γw·wᵀΓg/(wᵀΓw): the component of Γg along the Γ-metric
//!   normal is removed, so wᵀd = 0.
//! - **Box** lo ≤ θ ≤ hi: d = Γg when no component at or beyond a bound points
//!   outward; otherwise d minimises (d − Γg)ᵀΓ⁻¹(d − Γg) subject to dᵢ ≤ 0 at
//!   upper and dᵢ ≥ 0 at lower bounds (θ̂ᵢ ≥ hiᵢ, θ̂ᵢ ≤ loᵢ).
//! - Both: `clamp` moves a θ̂ outside back into the set and leaves one inside
//!   alone; with θ in the set the projection does not increase V = θ̃ᵀΓ⁻¹θ̃ + …
//!   (the [`LyapunovCertificate`](adaptid_core::LyapunovCertificate) bound).
//!
//! The checks, each a function of its own so that a control can target it:
//!
//! 1. **Invariance** ([`ball_invariance`], [`box_invariance`]): at or beyond
//!    the boundary d does not point out, (θ̂ − c)ᵀd ≤ 0 for the ball and
//!    sᵢdᵢ ≤ 0 at each bound for the box (sᵢ = +1 upper, −1 lower); where
//!    nothing points out, d = Γg exactly.
//! 2. **Metric** ([`ball_metric`], [`box_metric`]): the removed part Γg − d is
//!    Γ times an outward normal. Ball: Γg − d = μΓw with μ ≥ 0 and wᵀd = 0
//!    (this fixes d). Box: ν = Γ⁻¹(Γg − d) has νᵢ = 0 off the bounds,
//!    sᵢνᵢ ≥ 0 on them, and dᵢ = 0 where sᵢνᵢ > 0: the KKT conditions of the
//!    minimisation, which for a convex problem identify its solution.
//! 3. **Lyapunov** ([`ball_lyapunov`], [`box_lyapunov`]): with θ in the set,
//!    θ̃ᵀΓ⁻¹(d − Γg) ≤ 0, θ̃ = θ̂ − θ: the projection does not increase V̇.
//! 4. **Clamp** ([`ball_clamp`], [`box_clamp`]): a θ̂ outside is moved into the
//!    set along w (ball) or componentwise (box); one inside is left unchanged.
//! 5. **Online** (`*_online_updates_stay_in_the_*`): `update`, which applies
//!    the law's `after_step` hook (the clamp) after every step, keeps θ̂ in
//!    the set at every step, with θ outside
//!    the set (θ̂ is pushed against the boundary) or inside it.
//!
//! Tolerances: the checks compare quantities computed from the same O(|Γg|)
//! terms; their rounding is ≲ P·κ(Γ)·2⁻⁵³ ≤ 10⁻¹² relative (κ(Γ) ≤ 10³ here),
//! and they allow 10⁻¹⁰ of |Γg| + |d| (times ‖Γ⁻¹‖ and |θ̃| where Γ⁻¹ enters).
//! The ball's clamp rescales c + w·(r/|w|) in floating point, so the clamped
//! |θ̂ − c| may exceed r by a few ulps (seen: 3·10⁻¹⁵ r); check 4 and the ball's
//! online check allow r·10⁻¹⁴. The box's clamp is exact.
//!
//! Generators. Γ = R diag(10ᵉ) Rᵀ, R orthogonal (QR of a random matrix),
//! e ∈ [−1.5, 1.5]: full, κ(Γ) ≤ 10³, never a multiple of I. Ball: c ∈ [−2, 2)ᴾ,
//! r ∈ [0.1, 10); θ̂ on the boundary (c + r·u, which rounding puts on either
//! side), 10⁻¹² outside it, up to 2r outside, inside, or *exactly* on it (dyadic
//! c, r = 5s and w = ±5s·eᵢ or (±3s, ±4s) in two coordinates, so |w| = r
//! bitwise); θ anywhere inside, within 0.9r–r of c, 10⁻¹² inside the boundary,
//! or at the boundary point c + r·Γ⁻¹w/|Γ⁻¹w| (times 1 − 10⁻¹²) where a
//! projection in the wrong metric does most harm. Box: lo ∈ [−2, 2)ᴾ, widths in
//! [0.1, 10); each θ̂ᵢ at lo, at hi, below, above or inside, each θᵢ at lo, at hi
//! or inside. g uniform in a cube of random size. Checks 1–4 run on
//! [`Modification::modify`] directly (P = 2, 3, 6); checks 1–3 also through
//! [`Modified::rates`] with the Lyapunov law (full or diagonal Γ) and least
//! squares (the covariance as Γ) as bases (N = 2, 3, full matrix), so that the
//! Γ the projection uses is the base law's. 256 cases per property, 12 online
//! runs of 10 000 updates each.
//!
//! **Negative controls** (plain tests at the end, on 1024 fixed-seed cases
//! each): a ball projection in the wrong metric (w instead of Γw: it keeps
//! wᵀd = 0, so it passes check 1) fails check 2 at every point where it
//! projects (404 of 404) and check 3 at 96 of them; a box that zeroes the
//! outward components without correcting the others through Γ fails check 2 at
//! 766 of 803 active points and check 3 at 128; a ball that takes its boundary
//! as interior fails check 1 at every exactly-on-the-sphere point with an
//! outward rate (152 of 152), a box that takes its bounds as interior at 452 of
//! 475 such points; projections without a clamp fail check 4 at every point
//! outside; and the online runs without the hook (`WithoutAfterStep`) leave the set (4 of 8
//! runs for the ball, 7 of 8 for the box), failing check 5.

mod common;

use adaptid_core::filtered::{FilterState, LeastSquaresState};
use adaptid_core::law::Signals;
use adaptid_core::robust::{GradientForm, Modification};
use adaptid_core::testing::WithoutAfterStep;
use adaptid_core::{
    AdaptationGain, AdaptiveLaw, BallProjection, BoxProjection, FullMatrix, LeastSquares, Lyapunov,
    Modified, Rk4, SeriesParallel,
};
use common::{log_uniform, matrix, vector};
use nalgebra::{DMatrix, SMatrix, SVector};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{TestCaseError, TestRunner};

/// Cases per property of checks 1–4.
const CASES: u32 = 256;
/// Cases per online property (10 000 updates each).
const ONLINE_CASES: u32 = 12;
/// Relative tolerance of checks 1–3 (see the header).
const TOL: f64 = 1e-10;
/// How far the ball's clamp may leave θ̂ outside, relative to r (see the header).
const CLAMP_ULPS: f64 = 1e-14;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------
// Generators
// ---------------------------------------------------------------------------

/// Γ = R diag(10ᵉ) Rᵀ with R orthogonal and e ∈ [−1.5, 1.5]ᴾ, exactly symmetric.
fn gamma<const P: usize>() -> impl Strategy<Value = SMatrix<f64, P, P>> {
    (matrix::<P, P>(-1.0, 1.0), vector::<P>(-1.5, 1.5)).prop_map(|(m, e)| {
        let q = DMatrix::from_column_slice(P, P, m.as_slice()).qr().q();
        let r = SMatrix::<f64, P, P>::from_column_slice(q.as_slice());
        let g = r * SMatrix::from_diagonal(&e.map(|v| 10f64.powf(v))) * r.transpose();
        (g + g.transpose()) * 0.5
    })
}

/// v/|v|, or e₀ for a v too short to have a direction.
fn unit<const P: usize>(v: &SVector<f64, P>) -> SVector<f64, P> {
    if v.norm() < 1e-3 {
        SVector::from_fn(|i, _| if i == 0 { 1.0 } else { 0.0 })
    } else {
        v.normalize()
    }
}

/// Γ⁻¹v by Cholesky.
fn solve<const P: usize>(gamma: &SMatrix<f64, P, P>, v: &SVector<f64, P>) -> SVector<f64, P> {
    gamma.cholesky().expect("Γ is SPD").solve(v)
}

/// (λ_min, λ_max) of a symmetric matrix.
fn eigen_range<const P: usize>(m: &SMatrix<f64, P, P>) -> (f64, f64) {
    let e = DMatrix::from_column_slice(P, P, m.as_slice()).symmetric_eigenvalues();
    (e.min(), e.max())
}

/// Where θ̂ is put relative to the ball.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Where {
    /// c + r·u: on the boundary up to rounding.
    Boundary,
    /// c + r(1 + 10⁻¹²)·u.
    JustOutside,
    /// c + r(1 + f)·u, f ∈ [0, 1).
    Outside,
    /// c + r·f·u.
    Inside,
    /// |θ̂ − c| = r bitwise (dyadic c and r, see the header).
    Exact,
}

#[derive(Debug, Clone)]
struct BallCase<const P: usize> {
    gamma: SMatrix<f64, P, P>,
    ball: BallProjection<f64, P>,
    placed: Where,
    theta_hat: SVector<f64, P>,
    theta: SVector<f64, P>,
    g: SVector<f64, P>,
}

fn ball_case<const P: usize>() -> impl Strategy<Value = BallCase<P>> {
    (
        gamma::<P>(),
        (vector::<P>(-2.0, 2.0), log_uniform(-1.0, 1.0)),
        (0..5u8, vector::<P>(-1.0, 1.0), 0.0..1.0f64),
        (0..4u8, vector::<P>(-1.0, 1.0), 0.0..1.0f64),
        (vector::<P>(-1.0, 1.0), log_uniform(-1.0, 1.0)),
        (
            0..5i32,
            proptest::collection::vec(-16i32..=16, P),
            (0..P, 0..P),
            any::<(bool, bool, bool)>(),
        ),
    )
        .prop_map(
            |(
                gamma,
                (centre, radius),
                (hat_at, hat_direction, hat_f),
                (theta_at, theta_direction, theta_f),
                (g, g_scale),
                (exponent, dyadic, (i, j), (axis, sign_i, sign_j)),
            )| {
                let placed = [
                    Where::Boundary,
                    Where::JustOutside,
                    Where::Outside,
                    Where::Inside,
                    Where::Exact,
                ][hat_at as usize];
                let (centre, radius, theta_hat) = if placed == Where::Exact {
                    // c = k/8, s = 2ᵉ/8, r = 5s: every sum below is exact.
                    let centre = SVector::from_fn(|k, _| f64::from(dyadic[k]) / 8.0);
                    let s = f64::from(1 << exponent) / 8.0;
                    let sign = |b: bool| if b { 1.0 } else { -1.0 };
                    let mut w = SVector::<f64, P>::zeros();
                    if axis || i == j {
                        w[i] = sign(sign_i) * 5.0 * s;
                    } else {
                        w[i] = sign(sign_i) * 3.0 * s;
                        w[j] = sign(sign_j) * 4.0 * s;
                    }
                    (centre, 5.0 * s, centre + w)
                } else {
                    let u = unit(&hat_direction);
                    let rho = match placed {
                        Where::Boundary => 1.0,
                        Where::JustOutside => 1.0 + 1e-12,
                        Where::Outside => 1.0 + hat_f,
                        _ => hat_f,
                    };
                    (centre, radius, centre + u * (radius * rho))
                };
                let w = theta_hat - centre;
                let inside = radius * (1.0 - 1e-12);
                let theta = match theta_at {
                    0 => centre + unit(&theta_direction) * (radius * theta_f),
                    1 => centre + unit(&theta_direction) * (radius * (0.9 + 0.1 * theta_f)),
                    2 => centre + unit(&theta_direction) * inside,
                    _ => centre + unit(&solve(&gamma, &w)) * inside,
                };
                BallCase {
                    gamma,
                    ball: BallProjection::new(centre, radius).unwrap(),
                    placed,
                    theta_hat,
                    theta,
                    g: g * g_scale,
                }
            },
        )
}

#[derive(Debug, Clone)]
struct BoxCase<const P: usize> {
    gamma: SMatrix<f64, P, P>,
    set: BoxProjection<f64, P>,
    theta_hat: SVector<f64, P>,
    theta: SVector<f64, P>,
    g: SVector<f64, P>,
}

fn box_case<const P: usize>() -> impl Strategy<Value = BoxCase<P>> {
    (
        gamma::<P>(),
        (vector::<P>(-2.0, 2.0), vector::<P>(-1.0, 1.0)),
        (proptest::collection::vec(0..5u8, P), vector::<P>(0.0, 1.0)),
        (proptest::collection::vec(0..3u8, P), vector::<P>(0.0, 1.0)),
        (vector::<P>(-1.0, 1.0), log_uniform(-1.0, 1.0)),
    )
        .prop_map(
            |(gamma, (lo, log_width), (hat_at, hat_f), (theta_at, theta_f), (g, g_scale))| {
                let width = log_width.map(|e| 10f64.powf(e));
                let hi = lo + width;
                let theta_hat = SVector::from_fn(|i, _| match hat_at[i] {
                    0 => lo[i],
                    1 => hi[i],
                    2 => lo[i] - width[i] * hat_f[i],
                    3 => hi[i] + width[i] * hat_f[i],
                    _ => lo[i] + width[i] * hat_f[i],
                });
                let theta = SVector::from_fn(|i, _| match theta_at[i] {
                    0 => lo[i],
                    1 => hi[i],
                    _ => lo[i] + width[i] * theta_f[i],
                });
                BoxCase {
                    gamma,
                    set: BoxProjection::new(lo, hi).unwrap(),
                    theta_hat,
                    theta,
                    g: g * g_scale,
                }
            },
        )
}

// ---------------------------------------------------------------------------
// The checks
// ---------------------------------------------------------------------------

/// A projection evaluated at one point: Γ, θ̂, the true θ (in the set), the
/// base rate Γg and the projected rate d.
#[derive(Debug, Clone)]
struct Evaluated<const P: usize> {
    gamma: SMatrix<f64, P, P>,
    theta_hat: SVector<f64, P>,
    theta: SVector<f64, P>,
    rate: SVector<f64, P>,
    projected: SVector<f64, P>,
}

impl<const P: usize> Evaluated<P> {
    /// d = `set.modify(Γg, θ̂, 0, v ↦ Γv)`.
    fn direct<K: Modification<f64, nalgebra::Const<P>>>(
        set: &K,
        gamma: &SMatrix<f64, P, P>,
        theta_hat: &SVector<f64, P>,
        theta: &SVector<f64, P>,
        g: &SVector<f64, P>,
    ) -> Self {
        let rate = gamma * g;
        let projected = set.modify(rate, theta_hat, 0.0, |v: &SVector<f64, P>| gamma * v);
        Self {
            gamma: *gamma,
            theta_hat: *theta_hat,
            theta: *theta,
            rate,
            projected,
        }
    }

    /// |Γg| + |d|, the size the rounding is relative to.
    fn size(&self) -> f64 {
        self.rate.norm() + self.projected.norm()
    }

    /// ‖Γ⁻¹‖₂.
    fn gamma_inv_norm(&self) -> f64 {
        1.0 / eigen_range(&self.gamma).0
    }
}

/// Check 1 for the ball.
fn ball_invariance<const P: usize>(
    ball: &BallProjection<f64, P>,
    e: &Evaluated<P>,
) -> Result<(), TestCaseError> {
    let w = e.theta_hat - ball.centre();
    if w.norm() < ball.radius() || w.dot(&e.rate) <= 0.0 {
        prop_assert_eq!(e.projected, e.rate, "nothing points out, yet d ≠ Γg");
    }
    if w.norm() >= ball.radius() {
        let outward = w.dot(&e.projected);
        prop_assert!(
            outward <= TOL * w.norm() * e.size(),
            "at |θ̂ − c| = {:e} ≥ r = {:e} the projected rate points out: wᵀd = {outward:e}",
            w.norm(),
            ball.radius()
        );
    }
    Ok(())
}

/// Check 2 for the ball: Γg − d = μΓw, μ ≥ 0, and wᵀd = 0, where projecting.
fn ball_metric<const P: usize>(
    ball: &BallProjection<f64, P>,
    e: &Evaluated<P>,
) -> Result<(), TestCaseError> {
    let w = e.theta_hat - ball.centre();
    if w.norm() < ball.radius() || w.dot(&e.rate) <= 0.0 {
        return Ok(());
    }
    let normal = e.gamma * w;
    let removed = e.rate - e.projected;
    let mu = normal.dot(&removed) / normal.norm_squared();
    let off = (removed - normal * mu).norm();
    let tol = TOL * e.size();
    prop_assert!(
        off <= tol,
        "the removed part Γg − d is not along Γw: off by {off:e} > {tol:e}"
    );
    prop_assert!(
        mu * normal.norm() >= -tol,
        "the removed part points inward: μ = {mu:e}"
    );
    let along = w.dot(&e.projected);
    prop_assert!(
        along.abs() <= tol * w.norm(),
        "wᵀd = {along:e}: more or less than the Γ-normal component removed"
    );
    Ok(())
}

/// Check 3, for either set: θ̃ᵀΓ⁻¹(d − Γg) ≤ 0 with θ in the set.
fn lyapunov_not_increased<const P: usize>(e: &Evaluated<P>) -> Result<(), TestCaseError> {
    let theta_tilde = e.theta_hat - e.theta;
    let change = theta_tilde.dot(&solve(&e.gamma, &(e.projected - e.rate)));
    let tol = TOL * theta_tilde.norm() * e.gamma_inv_norm() * e.size();
    prop_assert!(
        change <= tol,
        "the projection raised V̇: θ̃ᵀΓ⁻¹(d − Γg) = {change:e} > {tol:e}"
    );
    Ok(())
}

/// Check 3 for the ball (θ is inside by construction).
fn ball_lyapunov<const P: usize>(
    ball: &BallProjection<f64, P>,
    e: &Evaluated<P>,
) -> Result<(), TestCaseError> {
    prop_assert!((e.theta - ball.centre()).norm() <= ball.radius());
    lyapunov_not_increased(e)
}

/// Check 4 for the ball, with the clamp of `k` (the real ball, or a control).
fn ball_clamp<K: Modification<f64, nalgebra::Const<P>>, const P: usize>(
    ball: &BallProjection<f64, P>,
    k: &K,
    theta_hat: &SVector<f64, P>,
) -> Result<(), TestCaseError> {
    let (c, r) = (*ball.centre(), ball.radius());
    let w = theta_hat - c;
    let mut clamped = *theta_hat;
    let changed = k.clamp(&mut clamped);
    if w.norm() > r {
        prop_assert!(changed, "θ̂ outside, clamp reported no change");
        let moved = clamped - c;
        prop_assert!(
            moved.norm() <= r * (1.0 + CLAMP_ULPS),
            "clamped θ̂ still outside: |θ̂ − c| = {:e}, r = {r:e}",
            moved.norm()
        );
        prop_assert!(
            (moved - w * (moved.norm() / w.norm())).norm() <= 1e-14 * r,
            "clamp moved θ̂ off the ray from c"
        );
    } else {
        prop_assert!(
            !changed && clamped == *theta_hat,
            "clamp moved a θ̂ in the ball"
        );
    }
    Ok(())
}

/// +1 at or above the upper bound, −1 at or below the lower, 0 inside.
fn sides<const P: usize>(set: &BoxProjection<f64, P>, theta_hat: &SVector<f64, P>) -> [f64; P] {
    core::array::from_fn(|i| {
        if theta_hat[i] >= set.upper()[i] {
            1.0
        } else if theta_hat[i] <= set.lower()[i] {
            -1.0
        } else {
            0.0
        }
    })
}

/// Check 1 for the box.
fn box_invariance<const P: usize>(
    set: &BoxProjection<f64, P>,
    e: &Evaluated<P>,
) -> Result<(), TestCaseError> {
    let s = sides(set, &e.theta_hat);
    if (0..P).all(|i| s[i] * e.rate[i] <= 0.0) {
        prop_assert_eq!(e.projected, e.rate, "nothing points out, yet d ≠ Γg");
    }
    let tol = TOL * e.size();
    for (i, (side, d)) in s.iter().zip(e.projected.iter()).enumerate() {
        prop_assert!(
            side * d <= tol,
            "component {i} at a bound (side {side}) moves out: dᵢ = {d:e}"
        );
    }
    Ok(())
}

/// Check 2 for the box: the KKT conditions of the Γ⁻¹-metric projection.
fn box_metric<const P: usize>(
    set: &BoxProjection<f64, P>,
    e: &Evaluated<P>,
) -> Result<(), TestCaseError> {
    let s = sides(set, &e.theta_hat);
    let nu = solve(&e.gamma, &(e.rate - e.projected));
    let tol = TOL * e.size();
    let tol_nu = tol * e.gamma_inv_norm();
    for i in 0..P {
        if s[i] == 0.0 {
            prop_assert!(
                nu[i].abs() <= tol_nu,
                "multiplier {:e} on component {i}, which is at no bound",
                nu[i]
            );
        } else {
            prop_assert!(
                s[i] * nu[i] >= -tol_nu,
                "multiplier of component {i} has the inward sign: {:e}",
                s[i] * nu[i]
            );
            if s[i] * nu[i] > tol_nu {
                prop_assert!(
                    e.projected[i].abs() <= tol,
                    "component {i} is held by the bound but still moves: {:e}",
                    e.projected[i]
                );
            }
        }
    }
    Ok(())
}

/// Check 3 for the box (θ is inside by construction).
fn box_lyapunov<const P: usize>(
    set: &BoxProjection<f64, P>,
    e: &Evaluated<P>,
) -> Result<(), TestCaseError> {
    prop_assert!(set.contains(&e.theta));
    lyapunov_not_increased(e)
}

/// Check 4 for the box, with the clamp of `k`.
fn box_clamp<K: Modification<f64, nalgebra::Const<P>>, const P: usize>(
    set: &BoxProjection<f64, P>,
    k: &K,
    theta_hat: &SVector<f64, P>,
) -> Result<(), TestCaseError> {
    let mut clamped = *theta_hat;
    let changed = k.clamp(&mut clamped);
    prop_assert!(
        set.contains(&clamped),
        "clamped θ̂ not in the box: {clamped:?}"
    );
    prop_assert_eq!(changed, !set.contains(theta_hat));
    for i in 0..P {
        let expected = theta_hat[i].max(set.lower()[i]).min(set.upper()[i]);
        prop_assert_eq!(clamped[i], expected, "component {} clamped wrongly", i);
    }
    Ok(())
}

fn check_ball<const P: usize>(c: &BallCase<P>) -> Result<(), TestCaseError> {
    let e = Evaluated::direct(&c.ball, &c.gamma, &c.theta_hat, &c.theta, &c.g);
    ball_invariance(&c.ball, &e)?;
    ball_metric(&c.ball, &e)?;
    ball_lyapunov(&c.ball, &e)?;
    ball_clamp(&c.ball, &c.ball, &c.theta_hat)
}

fn check_box<const P: usize>(c: &BoxCase<P>) -> Result<(), TestCaseError> {
    let e = Evaluated::direct(&c.set, &c.gamma, &c.theta_hat, &c.theta, &c.g);
    box_invariance(&c.set, &e)?;
    box_metric(&c.set, &e)?;
    box_lyapunov(&c.set, &e)?;
    box_clamp(&c.set, &c.set, &c.theta_hat)
}

// ---------------------------------------------------------------------------
// Through the laws: the Γ a projection uses is the base law's
// ---------------------------------------------------------------------------

/// The signals of a random series-parallel or filtered point.
#[derive(Debug, Clone)]
struct LawPoint<const N: usize, const M: usize> {
    b: SMatrix<f64, N, M>,
    x: SVector<f64, N>,
    u: SVector<f64, M>,
    eps: SVector<f64, N>,
    xi: SVector<f64, N>,
    eta: SVector<f64, M>,
}

fn law_point<const N: usize, const M: usize>() -> impl Strategy<Value = LawPoint<N, M>> {
    (
        matrix::<N, M>(-2.0, 2.0),
        vector::<N>(-3.0, 3.0),
        vector::<M>(-3.0, 3.0),
        vector::<N>(-3.0, 3.0),
        vector::<N>(-2.0, 2.0),
        vector::<M>(-2.0, 2.0),
    )
        .prop_map(|(b, x, u, eps, xi, eta)| LawPoint {
            b,
            x,
            u,
            eps,
            xi,
            eta,
        })
}

/// Γg of `base` and d of `Modified::new(base, set)` at the point.
fn through<L, K, const N: usize, const M: usize, const P: usize>(
    point: &LawPoint<N, M>,
    base: L,
    set: K,
    state: &L::State,
    theta_hat: &SVector<f64, P>,
) -> (SVector<f64, P>, SVector<f64, P>)
where
    L: GradientForm<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>> + Clone,
    K: Modification<f64, nalgebra::Const<P>>,
{
    let par = FullMatrix::<f64, N, M, P>::new(point.b).unwrap();
    let p = SMatrix::<f64, N, N>::identity() * 0.25;
    let signals = Signals {
        x: &point.x,
        u: &point.u,
        eps: &point.eps,
        p: &p,
        theta_hat,
        parameterisation: &par,
    };
    let (rate, _) = base.rates(&signals, state);
    let (projected, _) = Modified::new(base, set).rates(&signals, state);
    (rate, projected)
}

/// Every base law the projection may wrap, with its Γ: the Lyapunov law with
/// the case's full Γ and with its diagonal, and least squares with the case's
/// Γ as covariance.
fn for_each_base<K, const N: usize, const M: usize, const P: usize>(
    point: &LawPoint<N, M>,
    gamma: &SMatrix<f64, P, P>,
    set: &K,
    theta_hat: &SVector<f64, P>,
    theta: &SVector<f64, P>,
    mut check: impl FnMut(&Evaluated<P>) -> Result<(), TestCaseError>,
) -> Result<(), TestCaseError>
where
    K: Modification<f64, nalgebra::Const<P>> + Clone,
{
    let evaluated = |(rate, projected), gamma: SMatrix<f64, P, P>| Evaluated {
        gamma,
        theta_hat: *theta_hat,
        theta: *theta,
        rate,
        projected,
    };
    let full = Lyapunov::new(AdaptationGain::full(*gamma).map_err(common::fail)?);
    let state = AdaptiveLaw::<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>::initial_state(&full, (nalgebra::Const, nalgebra::Const, nalgebra::Const));
    let g = full.gain().to_matrix();
    check(&evaluated(
        through(point, full, set.clone(), &state, theta_hat),
        g,
    ))?;
    let diagonal = Lyapunov::new(AdaptationGain::diagonal(gamma.diagonal()).map_err(common::fail)?);
    let g = diagonal.gain().to_matrix();
    check(&evaluated(
        through(point, diagonal, set.clone(), &state, theta_hat),
        g,
    ))?;
    let ls = LeastSquares::new(*gamma, 1.0, 0.1).map_err(common::fail)?;
    let state = LeastSquaresState {
        filter: FilterState {
            xi: point.xi,
            eta: point.eta,
        },
        gamma: *gamma,
    };
    check(&evaluated(
        through(point, ls, set.clone(), &state, theta_hat),
        *gamma,
    ))
}

// ---------------------------------------------------------------------------
// Online: update + correction keeps θ̂ in the set
// ---------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct OnlineCase {
    gamma: SMatrix<f64, 4, 4>,
    /// The set's size, and the offset of its centre from θ in units of it.
    size: f64,
    direction: SVector<f64, 4>,
    offset: f64,
    frequencies: (f64, f64),
}

fn online_case() -> impl Strategy<Value = OnlineCase> {
    (
        (gamma::<4>(), log_uniform(0.5, 1.5)),
        log_uniform(-1.0, -0.3),
        vector::<4>(-1.0, 1.0),
        prop_oneof![0.0..0.8f64, 1.2..3.0f64],
        (0.5..2.0f64, 2.5..5.0f64),
    )
        .prop_map(
            |((g, scale), size, direction, offset, frequencies)| OnlineCase {
                gamma: g * scale,
                size,
                direction: unit(&direction),
                offset,
                frequencies,
            },
        )
}

/// The oscillator ẍ = −4x − 0.4ẋ + u and θ = vec A.
fn oscillator() -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>, SVector<f64, 4>) {
    let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.4);
    (
        a,
        SMatrix::<f64, 2, 1>::new(0.0, 1.0),
        FullMatrix::<f64, 2, 1, 4>::encode(&a),
    )
}

/// 10 000 online RK4 updates (h = 10⁻³) of the Lyapunov law (the case's full
/// Γ) projected by `set`, from θ̂(0) at the set's centre, each followed by
/// the law's `after_step` clamp when `corrected` (else the law runs
/// [`WithoutAfterStep`]); returns the largest `excess` of θ̂
/// after an update (how far it is outside the set, ≤ 0 inside).
fn online_excess<K>(
    c: &OnlineCase,
    set: K,
    centre: SVector<f64, 4>,
    corrected: bool,
    excess: impl Fn(&SVector<f64, 4>) -> f64,
) -> f64
where
    K: Modification<f64, nalgebra::Const<4>> + Clone,
{
    let law = Modified::new(Lyapunov::new(AdaptationGain::full(c.gamma).unwrap()), set);
    if corrected {
        online_run(c, law, centre, excess)
    } else {
        online_run(c, WithoutAfterStep(law), centre, excess)
    }
}

fn online_run<L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>>(
    c: &OnlineCase,
    law: L,
    centre: SVector<f64, 4>,
    excess: impl Fn(&SVector<f64, 4>) -> f64,
) -> f64 {
    let (a, b, _) = oscillator();
    let mut id = SeriesParallel::builder(
        -2.0 * SMatrix::<f64, 2, 2>::identity(),
        FullMatrix::<f64, 2, 1, 4>::new(b).unwrap(),
        law,
    )
    .initial_estimate(centre)
    .build()
    .unwrap();
    let (mut x, h) = (SVector::<f64, 2>::zeros(), 1e-3);
    let mut worst = f64::NEG_INFINITY;
    for k in 0..10_000 {
        let t = k as f64 * h;
        let u = SVector::<f64, 1>::new((c.frequencies.0 * t).sin() + (c.frequencies.1 * t).sin());
        id.update(&mut Rk4, &x, &u, h).unwrap();
        // Any bounded signal will do: the plant is not under test.
        x += (a * x + b * u) * h;
        worst = worst.max(excess(id.estimate()));
    }
    worst
}

/// The ball of the online case: radius `size`, centre θ + offset·size·direction.
fn online_ball(c: &OnlineCase) -> BallProjection<f64, 4> {
    let (_, _, theta) = oscillator();
    BallProjection::new(theta + c.direction * (c.offset * c.size), c.size).unwrap()
}

/// The box of the online case: half-widths size·(1, 2, 3, 4)/4 around the
/// same centre as [`online_ball`].
fn online_box(c: &OnlineCase) -> BoxProjection<f64, 4> {
    let (_, _, theta) = oscillator();
    let centre = theta + c.direction * (c.offset * c.size);
    let half = SVector::<f64, 4>::new(1.0, 2.0, 3.0, 4.0) * (c.size / 4.0);
    BoxProjection::new(centre - half, centre + half).unwrap()
}

fn ball_excess(ball: &BallProjection<f64, 4>) -> impl Fn(&SVector<f64, 4>) -> f64 + '_ {
    move |th| ((th - ball.centre()).norm() - ball.radius()) / ball.radius()
}

fn box_excess(set: &BoxProjection<f64, 4>) -> impl Fn(&SVector<f64, 4>) -> f64 + '_ {
    move |th| {
        (0..4)
            .map(|i| (th[i] - set.upper()[i]).max(set.lower()[i] - th[i]))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

// ---------------------------------------------------------------------------
// The properties
// ---------------------------------------------------------------------------

macro_rules! direct_for_sizes {
    ($($module:ident => $p:literal),* $(,)?) => {$(
        mod $module {
            use super::*;
            const P: usize = $p;

            proptest! {
                #![proptest_config(config(CASES))]

                #[test]
                fn ball_projection_keeps_its_promises(c in ball_case::<P>()) {
                    check_ball(&c)?;
                }

                #[test]
                fn box_projection_keeps_its_promises(c in box_case::<P>()) {
                    check_box(&c)?;
                }
            }
        }
    )*};
}

direct_for_sizes!(direct_p2 => 2, direct_p3 => 3, direct_p6 => 6);

macro_rules! through_laws_for_sizes {
    ($($module:ident => (N = $n:literal, M = $m:literal)),* $(,)?) => {$(
        mod $module {
            use super::*;
            const N: usize = $n;
            const M: usize = $m;
            const P: usize = $n * $n;

            proptest! {
                #![proptest_config(config(CASES))]

                #[test]
                fn ball_projection_keeps_its_promises_on_every_base_law(
                    c in ball_case::<P>(),
                    point in law_point::<N, M>(),
                ) {
                    for_each_base(&point, &c.gamma, &c.ball, &c.theta_hat, &c.theta, |e| {
                        ball_invariance(&c.ball, e)?;
                        ball_metric(&c.ball, e)?;
                        ball_lyapunov(&c.ball, e)
                    })?;
                }

                #[test]
                fn box_projection_keeps_its_promises_on_every_base_law(
                    c in box_case::<P>(),
                    point in law_point::<N, M>(),
                ) {
                    for_each_base(&point, &c.gamma, &c.set, &c.theta_hat, &c.theta, |e| {
                        box_invariance(&c.set, e)?;
                        box_metric(&c.set, e)?;
                        box_lyapunov(&c.set, e)
                    })?;
                }
            }
        }
    )*};
}

through_laws_for_sizes!(laws_n2 => (N = 2, M = 1), laws_n3 => (N = 3, M = 2));

proptest! {
    #![proptest_config(config(ONLINE_CASES))]

    #[test]
    fn ball_online_updates_stay_in_the_ball(c in online_case()) {
        let ball = online_ball(&c);
        let worst = online_excess(&c, ball, *ball.centre(), true, ball_excess(&ball));
        prop_assert!(worst <= CLAMP_ULPS, "θ̂ left the ball by {worst:e} r");
    }

    #[test]
    fn box_online_updates_stay_in_the_box(c in online_case()) {
        let set = online_box(&c);
        let centre = (set.lower() + set.upper()) / 2.0;
        let worst = online_excess(&c, set, centre, true, box_excess(&set));
        prop_assert!(worst <= 0.0, "θ̂ left the box by {worst:e}");
    }
}

// ---------------------------------------------------------------------------
// Negative controls: each check fails on a deliberately wrong projection
// ---------------------------------------------------------------------------

/// `count` values of `strategy` from a fixed seed.
fn samples<S: Strategy>(strategy: S, count: usize) -> Vec<S::Value> {
    let mut runner = TestRunner::deterministic();
    (0..count)
        .map(|_| strategy.new_tree(&mut runner).unwrap().current())
        .collect()
}

/// The ball projection in the wrong metric: d = Γg − w·wᵀΓg/(wᵀw). It still
/// keeps wᵀd = 0, but removes a Euclidean instead of a Γ-metric normal
/// component. No clamp (the trait's default).
#[derive(Debug, Clone, Copy)]
struct EuclideanBall<const P: usize>(BallProjection<f64, P>);

impl<const P: usize> Modification<f64, nalgebra::Const<P>> for EuclideanBall<P> {
    fn modify<G: Fn(&SVector<f64, P>) -> SVector<f64, P>>(
        &self,
        rate: SVector<f64, P>,
        theta_hat: &SVector<f64, P>,
        _error: f64,
        _gain: G,
    ) -> SVector<f64, P> {
        let w = theta_hat - self.0.centre();
        let outward = w.dot(&rate);
        if w.norm() < self.0.radius() || outward <= 0.0 {
            return rate;
        }
        rate - w * (outward / w.dot(&w))
    }
}

/// The ball projection with the boundary taken as interior (`≤ r` where the
/// code has `< r`): right everywhere but exactly on the sphere.
#[derive(Debug, Clone, Copy)]
struct OpenBall<const P: usize>(BallProjection<f64, P>);

impl<const P: usize> Modification<f64, nalgebra::Const<P>> for OpenBall<P> {
    fn modify<G: Fn(&SVector<f64, P>) -> SVector<f64, P>>(
        &self,
        rate: SVector<f64, P>,
        theta_hat: &SVector<f64, P>,
        error: f64,
        gain: G,
    ) -> SVector<f64, P> {
        if (theta_hat - self.0.centre()).norm() <= self.0.radius() {
            return rate;
        }
        self.0.modify(rate, theta_hat, error, gain)
    }
}

/// Zeroing the outward components at the bounds without correcting the others
/// through Γ (a Euclidean projection onto the face): right for a diagonal Γ
/// only. No clamp.
#[derive(Debug, Clone, Copy)]
struct NaiveBox<const P: usize>(BoxProjection<f64, P>);

impl<const P: usize> Modification<f64, nalgebra::Const<P>> for NaiveBox<P> {
    fn modify<G: Fn(&SVector<f64, P>) -> SVector<f64, P>>(
        &self,
        mut rate: SVector<f64, P>,
        theta_hat: &SVector<f64, P>,
        _error: f64,
        _gain: G,
    ) -> SVector<f64, P> {
        let s = sides(&self.0, theta_hat);
        for i in 0..P {
            if s[i] * rate[i] > 0.0 {
                rate[i] = 0.0;
            }
        }
        rate
    }
}

/// The box projection with the bounds themselves taken as interior (`>` where
/// the code has `≥`): the real projection, shown a θ̂ whose components at a
/// bound are moved to the middle.
#[derive(Debug, Clone, Copy)]
struct OpenBox<const P: usize>(BoxProjection<f64, P>);

impl<const P: usize> Modification<f64, nalgebra::Const<P>> for OpenBox<P> {
    fn modify<G: Fn(&SVector<f64, P>) -> SVector<f64, P>>(
        &self,
        rate: SVector<f64, P>,
        theta_hat: &SVector<f64, P>,
        error: f64,
        gain: G,
    ) -> SVector<f64, P> {
        let (lo, hi) = (self.0.lower(), self.0.upper());
        let seen = SVector::from_fn(|i, _| {
            if theta_hat[i] == lo[i] || theta_hat[i] == hi[i] {
                (lo[i] + hi[i]) / 2.0
            } else {
                theta_hat[i]
            }
        });
        self.0.modify(rate, &seen, error, gain)
    }
}

#[test]
fn checks_1_to_4_reject_a_ball_projection_in_the_wrong_metric() {
    let (mut active, mut metric, mut lyapunov, mut outside) = (0, 0, 0, 0);
    for c in samples(ball_case::<3>(), 1024) {
        let wrong = EuclideanBall(c.ball);
        let e = Evaluated::direct(&wrong, &c.gamma, &c.theta_hat, &c.theta, &c.g);
        // It keeps the estimate from moving out (check 1 passes)…
        assert!(ball_invariance(&c.ball, &e).is_ok());
        let w = c.theta_hat - c.ball.centre();
        if w.norm() >= c.ball.radius() && w.dot(&e.rate) > 0.0 {
            active += 1;
            // …but in the wrong metric: check 2 fails wherever it projects,
            assert!(
                ball_metric(&c.ball, &e).is_err(),
                "wrong metric passed: {c:?}"
            );
            metric += 1;
            // and check 3 where θ is placed where that does harm.
            if ball_lyapunov(&c.ball, &e).is_err() {
                lyapunov += 1;
            }
        }
        if w.norm() > c.ball.radius() {
            outside += 1;
            assert!(ball_clamp(&c.ball, &wrong, &c.theta_hat).is_err());
        }
    }
    assert!(active > 200 && metric == active, "{metric} of {active}");
    assert!(
        lyapunov > 20,
        "check 3 caught the wrong metric {lyapunov} times"
    );
    assert!(outside > 200, "{outside} points outside");
}

#[test]
fn check_1_rejects_a_ball_that_takes_its_boundary_as_interior() {
    let (mut exact, mut caught) = (0, 0);
    for c in samples(ball_case::<3>(), 1024) {
        let w = c.theta_hat - c.ball.centre();
        if c.placed == Where::Exact {
            assert_eq!(
                w.norm(),
                c.ball.radius(),
                "not exactly on the sphere: {c:?}"
            );
        }
        let e = Evaluated::direct(&OpenBall(c.ball), &c.gamma, &c.theta_hat, &c.theta, &c.g);
        if w.norm() == c.ball.radius() && w.dot(&e.rate) > 0.0 {
            exact += 1;
            if ball_invariance(&c.ball, &e).is_err() {
                caught += 1;
            }
        } else {
            assert!(ball_invariance(&c.ball, &e).is_ok());
        }
    }
    assert!(exact > 50 && caught == exact, "{caught} of {exact}");
}

#[test]
fn checks_2_and_3_reject_a_box_projection_that_ignores_gamma() {
    let (mut active, mut metric, mut lyapunov) = (0, 0, 0);
    for c in samples(box_case::<3>(), 1024) {
        let e = Evaluated::direct(&NaiveBox(c.set), &c.gamma, &c.theta_hat, &c.theta, &c.g);
        assert!(box_invariance(&c.set, &e).is_ok());
        let s = sides(&c.set, &c.theta_hat);
        if (0..3).any(|i| s[i] * e.rate[i] > 0.0) {
            active += 1;
            if box_metric(&c.set, &e).is_err() {
                metric += 1;
            }
            if box_lyapunov(&c.set, &e).is_err() {
                lyapunov += 1;
            }
        }
        if !c.set.contains(&c.theta_hat) {
            assert!(box_clamp(&c.set, &NaiveBox(c.set), &c.theta_hat).is_err());
        }
    }
    assert!(active > 500, "{active} active points");
    assert!(
        metric * 10 > active * 9,
        "check 2 caught {metric} of {active}"
    );
    assert!(
        lyapunov > 20,
        "check 3 caught the naive box {lyapunov} times"
    );
}

#[test]
fn check_1_rejects_a_box_that_takes_its_bounds_as_interior() {
    let (mut at_bound, mut caught) = (0, 0);
    for c in samples(box_case::<3>(), 1024) {
        let e = Evaluated::direct(&OpenBox(c.set), &c.gamma, &c.theta_hat, &c.theta, &c.g);
        let (lo, hi) = (c.set.lower(), c.set.upper());
        let exact_outward = (0..3).any(|i| {
            (c.theta_hat[i] == hi[i] && e.rate[i] > 0.0)
                || (c.theta_hat[i] == lo[i] && e.rate[i] < 0.0)
        });
        if exact_outward {
            at_bound += 1;
            if box_invariance(&c.set, &e).is_err() {
                caught += 1;
            }
        }
    }
    assert!(
        at_bound > 200 && caught * 10 > at_bound * 9,
        "{caught} of {at_bound}"
    );
}

#[test]
fn check_5_rejects_online_runs_without_the_correction() {
    let (mut ball_out, mut box_out) = (0, 0);
    let cases = samples(online_case(), 8);
    for c in &cases {
        let ball = online_ball(c);
        if online_excess(c, ball, *ball.centre(), false, ball_excess(&ball)) > CLAMP_ULPS {
            ball_out += 1;
        }
        let set = online_box(c);
        let centre = (set.lower() + set.upper()) / 2.0;
        if online_excess(c, set, centre, false, box_excess(&set)) > 0.0 {
            box_out += 1;
        }
    }
    assert!(
        ball_out > 0 && box_out > 0,
        "left the ball in {ball_out}, the box in {box_out} of {}",
        cases.len()
    );
}

/// The ball's clamp lands inside by its own `contains`, not a few ulps out:
/// c + w·(r/|w|) rounds outside for about a quarter of random points, and
/// then a second correction would report a change again. A found case, and
/// 10 000 seeded random points outside the ball.
#[test]
fn the_ball_clamp_lands_inside_by_its_own_test() {
    let ball = BallProjection::new(nalgebra::Vector2::new(6.2, 0.3), 1.0).unwrap();
    let mut theta = nalgebra::Vector2::new(8.3, 3.0999999999999996);
    assert!(Modification::<f64, nalgebra::Const<2>>::clamp(
        &ball, &mut theta
    ));
    assert!(ball.contains(&theta), "{theta:?}");
    assert!(
        !Modification::<f64, nalgebra::Const<2>>::clamp(&ball, &mut theta),
        "a second clamp changes nothing"
    );
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..10_000 {
        let centre = nalgebra::Vector2::new(20.0 * next() - 10.0, 20.0 * next() - 10.0);
        let radius = 0.01 + 5.0 * next();
        let ball = BallProjection::new(centre, radius).unwrap();
        let mut theta = centre
            + nalgebra::Vector2::new(next() - 0.5, next() - 0.5).normalize()
                * radius
                * (1.0 + 3.0 * next() + 1e-9);
        Modification::<f64, nalgebra::Const<2>>::clamp(&ball, &mut theta);
        assert!(ball.contains(&theta));
        // and it is still on the boundary, to the rounding of c + w·(r/|w|)
        // (a few ulps of the larger of |c| and r)
        let slack = 16.0 * f64::EPSILON * (centre.amax() + radius);
        assert!(((theta - centre).norm() - radius).abs() <= slack);
    }
}
