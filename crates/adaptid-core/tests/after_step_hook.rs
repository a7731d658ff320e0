//! The law's `after_step` hook (covariance resetting, θ̂ clamped into a
//! projection set) is applied by the online path after every accepted step,
//! and the online path and the simulator agree on it.
//!
//! 1. **Online = step + hook, bitwise.** Samples of the oscillator
//!    ẍ = −4x − 0.4ẋ + u are generated first; `update_interpolated` over them
//!    is compared with a direct loop that takes the engine's own RK4 step of
//!    `SeriesParallel::rates` on the same first-order hold and then calls the
//!    law's `after_step`. The arithmetic is the same, so every state must be
//!    equal to the bit (each sample is one step: the step guard is asserted
//!    not to split it). The direct loop counts the steps the hook changed: it
//!    must fire. Negative control: the same law without its hook
//!    (`testing::WithoutAfterStep`) breaks the invariant the hook keeps
//!    (λ_min(Γ) < ρ₀; θ̂ outside the set).
//! 2. **Simulation = online.** The simulator integrates plant and identifier
//!    together, so its identifier sees RK4's stage values of x, not the
//!    samples' linear interpolation: the two agree only where RK4 reproduces
//!    the interpolation, on a plant with ẋ constant and a ramp input. There
//!    they differ by rounding alone (x₀ + h/2·c against x₀ + (x₁ − x₀)/2), and
//!    the same law must give the same θ̂ and Γ through `Simulation` (which
//!    applies the hook after every step, unasked) and through
//!    `update_interpolated` on the simulation's own records, to 10⁻⁹
//!    (rounding of 10⁻¹⁶ amplified over 2 000 steps of a contracting
//!    identifier stays far below it; a missed or extra reset or clamp would
//!    show as a difference of order one), with the same number of resets.

use adaptid_core::robust::Modified;
use adaptid_core::testing::WithoutAfterStep;
use adaptid_core::LeastSquares;
use adaptid_core::{
    AdaptationGain, AdaptiveLaw, FullMatrix, IdentifierState, Integrator, Lyapunov, Rk4,
    SeriesParallel, Simulation, Termination,
};
use adaptid_core::{BallProjection, BoxProjection};
use nalgebra::{Matrix4, SMatrix, SVector};

type Theta = SVector<f64, 4>;
type X = SVector<f64, 2>;
type U = SVector<f64, 1>;
type Par = FullMatrix<f64, 2, 1, 4>;

/// The sample interval and RK4 step.
const DT: f64 = 1e-2;

fn a() -> SMatrix<f64, 2, 2> {
    SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.4)
}

fn b() -> SMatrix<f64, 2, 1> {
    SMatrix::<f64, 2, 1>::new(0.0, 1.0)
}

/// θ = vec A.
fn theta() -> Theta {
    Par::encode(&a())
}

fn identifier<L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>>(
    law: L,
    theta0: Theta,
) -> SeriesParallel<f64, Par, L, 2, 1, 4> {
    SeriesParallel::builder(
        -2.0 * SMatrix::<f64, 2, 2>::identity(),
        Par::new(b()).unwrap(),
        law,
    )
    .initial_estimate(theta0)
    .build()
    .unwrap()
}

/// Least squares from Γ₀ = I, reset whenever λ_min(Γ) < ρ₀ = 1/2 (on the
/// oscillator λ_min falls to about 0.22 by T = 100 without resetting).
fn least_squares() -> LeastSquares<f64, 4> {
    LeastSquares::new(Matrix4::identity(), 1.0, 1.0)
        .unwrap()
        .with_resetting(0.5)
        .unwrap()
}

/// The Lyapunov law (γ = 20) projected onto the box θ + [−0.5, −0.1]: the box
/// excludes θ, so θ̂ is driven against its upper faces.
fn boxed() -> Modified<Lyapunov<f64, 4>, BoxProjection<f64, 4>> {
    let set = BoxProjection::new(theta().add_scalar(-0.5), theta().add_scalar(-0.1)).unwrap();
    Modified::new(Lyapunov::new(AdaptationGain::scalar(20.0).unwrap()), set)
}

/// The same law projected onto the ball of radius 0.2 about θ − 0.3·(1, 1, 1, 1),
/// which excludes θ.
fn balled() -> Modified<Lyapunov<f64, 4>, BallProjection<f64, 4>> {
    let set = BallProjection::new(theta().add_scalar(-0.3), 0.2).unwrap();
    Modified::new(Lyapunov::new(AdaptationGain::scalar(20.0).unwrap()), set)
}

/// (x, u) at t = k·DT, k = 0..=steps, of the oscillator under
/// u = sin 1.3t + sin 3.1t: the plant alone, by RK4.
fn oscillator_samples(steps: usize) -> Vec<(X, U)> {
    let u = |t: f64| U::new((1.3 * t).sin() + (3.1 * t).sin());
    let f = |t: f64, x: &X| a() * x + b() * u(t);
    let mut x = X::zeros();
    let mut samples = vec![(x, u(0.0))];
    for k in 0..steps {
        let t = k as f64 * DT;
        x = Rk4.step(&mut |t, x: &X| f(t, x), t, &x, DT);
        samples.push((x, u((k + 1) as f64 * DT)));
    }
    samples
}

type State<L> = IdentifierState<
    f64,
    2,
    4,
    <L as AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>>::State,
>;

/// The states after each sample of `update_interpolated` over `samples`,
/// asserting that no sample is split into sub-steps.
fn online<L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>>(
    law: L,
    theta0: Theta,
    samples: &[(X, U)],
) -> Vec<State<L>> {
    let mut id = identifier(law, theta0);
    let mut states = vec![id.state().clone()];
    for w in samples.windows(2) {
        let ((x0, u0), (x1, u1)) = (&w[0], &w[1]);
        for (x, u) in [(x0, u0), (x1, u1)] {
            let limit = id.stable_step(&Rk4, x, u).unwrap();
            assert!(limit > DT, "a sample would be split: limit {limit}");
        }
        id.update_interpolated(&mut Rk4, (x0, u0), (x1, u1), DT)
            .unwrap();
        states.push(id.state().clone());
    }
    states
}

/// The same by hand: one RK4 step of the identifier's rates on the
/// first-order hold, then the law's hook; and how many steps it changed.
fn step_and_hook<
    L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>,
>(
    law: L,
    theta0: Theta,
    samples: &[(X, U)],
) -> (Vec<State<L>>, usize) {
    let id = identifier(law, theta0);
    let mut state = id.state().clone();
    let mut states = vec![state.clone()];
    let (mut t, mut changed) = (0.0, 0);
    for w in samples.windows(2) {
        let ((x0, u0), (x1, u1)) = (w[0], w[1]);
        let (dx, du) = (x1 - x0, u1 - u0);
        let t0 = t;
        let mut next = Rk4.step(
            &mut |tt, s: &State<L>| {
                let s_frac = (tt - t0) / DT;
                id.rates(&(x0 + dx * s_frac), &(u0 + du * s_frac), s)
            },
            t0,
            &state,
            DT,
        );
        if L::HAS_AFTER_STEP
            && id
                .law()
                .after_step(&mut next.theta_hat, &mut next.law, t0)
                .unwrap()
        {
            changed += 1;
        }
        state = next;
        t += DT;
        states.push(state.clone());
    }
    (states, changed)
}

fn lambda_min(gamma: &SMatrix<f64, 4, 4>) -> f64 {
    gamma.symmetric_eigenvalues().min()
}

/// How far θ̂ is outside the box (0 inside or on it).
fn box_excess(set: &BoxProjection<f64, 4>, theta_hat: &Theta) -> f64 {
    (0..4)
        .map(|i| (theta_hat[i] - set.upper()[i]).max(set.lower()[i] - theta_hat[i]))
        .fold(0.0, f64::max)
}

#[test]
fn least_squares_resets_inside_update_interpolated_as_step_plus_hook() {
    let samples = oscillator_samples(10_000); // T = 100
    let ls = least_squares();
    let updated = online(ls.clone(), Theta::zeros(), &samples);
    let (by_hand, resets) = step_and_hook(ls.clone(), Theta::zeros(), &samples);
    println!("{resets} resets in {} samples", samples.len() - 1);
    assert_eq!(updated, by_hand, "update_interpolated is not step + hook");
    // The hook fired, and kept λ_min(Γ) ≥ ρ₀ after every sample.
    assert!(resets >= 1);
    for s in &updated {
        assert!(
            !ls.reset_due(&s.law.gamma),
            "λ_min(Γ) = {}",
            lambda_min(&s.law.gamma)
        );
    }
    // Negative control: without the hook Γ shrinks below ρ₀, and the estimate
    // takes another path.
    let plain = online(WithoutAfterStep(ls.clone()), Theta::zeros(), &samples);
    let below = plain.iter().filter(|s| ls.reset_due(&s.law.gamma)).count();
    println!(
        "without the hook: λ_min(Γ) < ρ₀ at {below} samples, final λ_min {:.3}",
        lambda_min(&plain.last().unwrap().law.gamma)
    );
    assert!(below > 0);
    assert_ne!(
        plain.last().unwrap().theta_hat,
        updated.last().unwrap().theta_hat
    );
}

#[test]
fn a_box_projection_clamps_inside_update_interpolated_as_step_plus_hook() {
    let samples = oscillator_samples(2_000); // T = 20
    let law = boxed();
    let set = *law.modification();
    let start = *set.lower();
    let updated = online(law.clone(), start, &samples);
    let (by_hand, clamps) = step_and_hook(law.clone(), start, &samples);
    println!("{clamps} clamps in {} samples", samples.len() - 1);
    assert_eq!(updated, by_hand, "update_interpolated is not step + hook");
    assert!(clamps >= 1);
    // Inside the box at every sample (the box's clamp is exact), and on an
    // upper face at some.
    for s in &updated {
        assert_eq!(box_excess(&set, &s.theta_hat), 0.0);
    }
    let on_face = updated
        .iter()
        .filter(|s| (0..4).any(|i| s.theta_hat[i] == set.upper()[i]))
        .count();
    assert!(on_face > 0);
    // Negative control: without the hook some step overshoots a face.
    let plain = online(WithoutAfterStep(law), start, &samples);
    let worst = plain
        .iter()
        .map(|s| box_excess(&set, &s.theta_hat))
        .fold(0.0, f64::max);
    println!("without the hook: {on_face} samples on a face with it, outside by {worst:e} without");
    assert!(worst > 0.0);
}

#[test]
fn a_ball_projection_clamps_inside_update_interpolated_as_step_plus_hook() {
    let samples = oscillator_samples(2_000);
    let law = balled();
    let set = *law.modification();
    let start = *set.centre();
    let updated = online(law.clone(), start, &samples);
    let (by_hand, clamps) = step_and_hook(law.clone(), start, &samples);
    assert_eq!(updated, by_hand, "update_interpolated is not step + hook");
    assert!(clamps >= 1);
    // |θ̂ − c| ≤ r at every sample up to the clamp's rescaling rounding (a few
    // ulps of r), and θ̂ on the sphere at some.
    let distance = |th: &Theta| (th - set.centre()).norm();
    let r = set.radius();
    let furthest = updated
        .iter()
        .map(|s| distance(&s.theta_hat))
        .fold(0.0, f64::max);
    assert!(furthest <= r * (1.0 + 1e-14), "|θ̂ − c| = {furthest}");
    assert!(furthest >= r * (1.0 - 1e-14));
    let plain = online(WithoutAfterStep(law), start, &samples);
    let worst = plain
        .iter()
        .map(|s| distance(&s.theta_hat))
        .fold(0.0, f64::max);
    println!(
        "{clamps} clamps; without the hook |θ̂ − c| − r up to {:e}",
        worst - r
    );
    assert!(worst > r * (1.0 + 1e-12));
}

/// A simulation (RK4 at DT, a record at every step) of a plant with
/// ẋ = (0.5, −0.3) from x(0) = (1, 0.2) under u = 0.3 + 0.2t, on which RK4
/// reproduces the linear interpolation of its samples: θ̂ at every record, the
/// final identifier state, the steps the hook changed, and the records' (x, u)
/// as samples.
struct Simulated<L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>> {
    theta_hat: Vec<Theta>,
    last: State<L>,
    corrections: usize,
    samples: Vec<(X, U)>,
}

fn simulate<L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>>(
    law: L,
    theta0: Theta,
    steps: usize,
) -> Simulated<L> {
    let c = X::new(0.5, -0.3);
    let plant = move |_t: f64, _x: &X, _u: &U| c;
    let ramp = |t: f64| U::new(0.3 + 0.2 * t);
    let out = Simulation::new(plant, ramp, identifier(law, theta0))
        .dt(DT)
        .t_end(steps as f64 * DT)
        .initial_plant_state(X::new(1.0, 0.2))
        .run()
        .unwrap();
    assert_eq!(out.termination, Termination::Completed);
    let records = &out.trajectory.records;
    assert_eq!(records.len(), steps + 1);
    Simulated {
        theta_hat: records.iter().map(|r| r.theta_hat).collect(),
        last: out.identifier.state().clone(),
        corrections: out.statistics.corrections,
        samples: records.iter().map(|r| (r.x, r.u)).collect(),
    }
}

/// max over the samples of max |θ̂ᵢ(simulation) − θ̂ᵢ(online)|.
fn largest_difference<S>(sim: &[Theta], online: &[IdentifierState<f64, 2, 4, S>]) -> f64 {
    assert_eq!(sim.len(), online.len());
    sim.iter()
        .zip(online)
        .map(|(a, s)| (a - s.theta_hat).amax())
        .fold(0.0, f64::max)
}

#[test]
fn simulation_and_update_agree_with_resetting() {
    let ls = least_squares();
    let sim = simulate(ls.clone(), Theta::zeros(), 2_000);
    let updated = online(ls.clone(), Theta::zeros(), &sim.samples);
    let (_, resets) = step_and_hook(ls.clone(), Theta::zeros(), &sim.samples);
    let worst = largest_difference(&sim.theta_hat, &updated);
    let gamma = (sim.last.law.gamma - updated.last().unwrap().law.gamma).amax();
    println!(
        "θ̂ differs by {worst:e}, final Γ by {gamma:e}; resets: simulation {}, online {resets}",
        sim.corrections
    );
    assert!(resets >= 1);
    // Each reset is a step the hook changed (RK4 keeps Γ exactly symmetric,
    // so the symmetrisation never counts): the same steps reset.
    assert_eq!(sim.corrections, resets);
    assert!(worst <= 1e-9 && gamma <= 1e-9);
    // Negative control: the simulation of the law without its hook parts
    // from the online run with it by far more than the tolerance.
    let plain = simulate(WithoutAfterStep(ls), Theta::zeros(), 2_000);
    let apart = largest_difference(&plain.theta_hat, &updated);
    println!("the simulation without the hook is {apart:e} from the online run");
    assert_eq!(plain.corrections, 0);
    assert!(apart > 1e-3);
}

#[test]
fn simulation_and_update_agree_with_a_box() {
    let law = boxed();
    let set = *law.modification();
    let start = *set.lower();
    let sim = simulate(law.clone(), start, 2_000);
    let updated = online(law.clone(), start, &sim.samples);
    let (_, clamps) = step_and_hook(law.clone(), start, &sim.samples);
    let worst = largest_difference(&sim.theta_hat, &updated);
    println!(
        "θ̂ differs by {worst:e}; clamps: simulation {}, online {clamps}",
        sim.corrections
    );
    // A θ̂ resting on a face is moved off it by a rounding or not, so the two
    // counts of clamps that changed a bit differ; θ̂ does not.
    assert!(clamps >= 1 && sim.corrections >= 1);
    assert!(worst <= 1e-9);
    for th in &sim.theta_hat {
        assert_eq!(box_excess(&set, th), 0.0);
    }
    let plain = simulate(WithoutAfterStep(law), start, 2_000);
    let outside = plain
        .theta_hat
        .iter()
        .map(|th| box_excess(&set, th))
        .fold(0.0, f64::max);
    println!("the simulation without the hook leaves the box by {outside:e}");
    assert!(outside > 0.0);
}
