//! The law's `after_step` hook (θ̂ clamped back into a projection set,
//! covariance resetting) applied by the simulator after every step under both
//! solvers, as the online update applies it after every sub-step; the
//! negative controls run the same law without its hook (`WithoutAfterStep`).

use adaptid_core::robust::Modified;
use adaptid_core::testing::WithoutAfterStep;
use adaptid_core::BoxProjection;
use adaptid_core::LeastSquares;
use adaptid_core::{
    AdaptationGain, AdaptiveLaw, Dopri5, FullMatrix, LinearPlant, Lyapunov, PerChannel,
    SeriesParallel, Simulation, Sinusoid, SumOfSinusoids, Termination,
};
use nalgebra::{Matrix4, SMatrix, SVector};

type Theta = SVector<f64, 4>;

fn plant() -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
    (
        SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.4),
        SMatrix::<f64, 2, 1>::new(0.0, 1.0),
    )
}

/// u = a·(sin 1.3t + sin 3.1t) on the one input.
fn input(amplitude: f64) -> PerChannel<SumOfSinusoids<f64, 2>, 1> {
    PerChannel([SumOfSinusoids([
        Sinusoid::new(amplitude, 1.3),
        Sinusoid::new(amplitude, 3.1),
    ])])
}

/// Least squares from Γ₀ = g0·I with resetting at ρ₀ = rho0.
fn ls_law(g0: f64, rho0: f64) -> LeastSquares<f64, 4> {
    LeastSquares::new(g0 * Matrix4::identity(), 1.0, 1.0)
        .unwrap()
        .with_resetting(rho0)
        .unwrap()
}

/// An identifier with `ls` on the plant above.
fn least_squares<
    L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>,
>(
    ls: L,
) -> SeriesParallel<f64, FullMatrix<f64, 2, 1, 4>, L, 2, 1, 4> {
    SeriesParallel::builder(
        -2.0 * SMatrix::<f64, 2, 2>::identity(),
        FullMatrix::<f64, 2, 1, 4>::new(plant().1).unwrap(),
        ls,
    )
    .build()
    .unwrap()
}

/// What the tests compare of one run.
struct Run {
    /// (t, x, x̂, θ̂) of every record.
    records: Vec<(f64, SVector<f64, 2>, SVector<f64, 2>, Theta)>,
    corrections: usize,
    termination: Termination,
    final_estimate: Theta,
}

/// The Lyapunov law projected onto the box θ + [lo, hi] (every component),
/// started at its lower corner, on the plant above; RK4 at dt = 1e-2 or DOPRI5,
/// to T = 20, a record at every accepted step; without its hook unless
/// `corrections`.
fn boxed(set: BoxProjection<f64, 4>, adaptive: bool, corrections: bool) -> Run {
    let law = Modified::new(Lyapunov::new(AdaptationGain::scalar(20.0).unwrap()), set);
    if corrections {
        boxed_run(law, set, adaptive)
    } else {
        boxed_run(WithoutAfterStep(law), set, adaptive)
    }
}

fn boxed_run<L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<4>>>(
    law: L,
    set: BoxProjection<f64, 4>,
    adaptive: bool,
) -> Run {
    let (a, b) = plant();
    let id = SeriesParallel::builder(
        -2.0 * SMatrix::<f64, 2, 2>::identity(),
        FullMatrix::<f64, 2, 1, 4>::new(b).unwrap(),
        law,
    )
    .initial_estimate(*set.lower())
    .build()
    .unwrap();
    let sim = Simulation::new(LinearPlant::new(a, b).unwrap(), input(1.0), id)
        .dt(1e-2)
        .t_end(20.0);
    let out = if adaptive {
        sim.solver(Dopri5::new(1e-8, 1e-10)).run()
    } else {
        sim.run()
    }
    .unwrap();
    Run {
        records: out
            .trajectory
            .records
            .iter()
            .map(|r| (r.t, r.x, r.x_hat, r.theta_hat))
            .collect(),
        corrections: out.statistics.corrections,
        termination: out.termination,
        final_estimate: *out.identifier.estimate(),
    }
}

fn the_box(lo: f64, hi: f64) -> BoxProjection<f64, 4> {
    let theta = FullMatrix::<f64, 2, 1, 4>::encode(&plant().0);
    BoxProjection::new(theta.add_scalar(lo), theta.add_scalar(hi)).unwrap()
}

/// How far θ̂ is outside the box (0 inside it).
fn outside(set: &BoxProjection<f64, 4>, theta_hat: &Theta) -> f64 {
    (0..4)
        .map(|i| (theta_hat[i] - set.upper()[i]).max(set.lower()[i] - theta_hat[i]))
        .fold(0.0, f64::max)
}

#[test]
fn a_box_that_excludes_the_true_parameters_is_held_exactly_with_corrections() {
    // The box ends 0.1 below θ in every component: θ̂ runs into its upper
    // faces, and the step that crosses one overshoots it unless clamped.
    let set = the_box(-0.5, -0.1);
    for adaptive in [false, true] {
        let (plain, corrected) = (boxed(set, adaptive, false), boxed(set, adaptive, true));
        let worst = |run: &Run| {
            run.records
                .iter()
                .map(|r| outside(&set, &r.3))
                .fold(0.0, f64::max)
        };
        let (w_plain, w_corrected) = (worst(&plain), worst(&corrected));
        println!(
            "adaptive {adaptive}: outside by {w_plain:e} uncorrected, {w_corrected:e} with {} corrections",
            corrected.corrections
        );
        assert_eq!(plain.termination, Termination::Completed);
        assert_eq!(plain.corrections, 0);
        assert!(w_plain > 0.0, "the uncorrected run should overshoot a face");
        assert_eq!(w_corrected, 0.0, "a corrected record left the box");
        assert_eq!(outside(&set, &corrected.final_estimate), 0.0);
        // A clamp where a step crosses a face, not at every step.
        assert!((1..=40).contains(&corrected.corrections));
    }
}

#[test]
fn corrections_that_change_nothing_leave_the_run_bit_identical() {
    // A box far larger than the excursion: the clamp never acts.
    let set = the_box(-0.5, 50.0);
    for adaptive in [false, true] {
        let (plain, corrected) = (boxed(set, adaptive, false), boxed(set, adaptive, true));
        assert_eq!(corrected.corrections, 0);
        assert_eq!(plain.records, corrected.records);
    }
}

#[test]
fn covariance_resetting_under_both_solvers() {
    // Least squares from Γ₀ = I; without resetting λ_min(Γ) falls to about
    // 0.22 by T = 100 on this input, so ρ₀ = 0.5 forces resets.
    let (a, b) = plant();
    let sim = |ls| {
        Simulation::new(
            LinearPlant::new(a, b).unwrap(),
            input(1.0),
            least_squares(ls),
        )
        .dt(1e-2)
        .t_end(100.0)
        .record_every(1.0)
    };
    let lambda_min = |gamma: &SMatrix<f64, 4, 4>| gamma.symmetric_eigenvalues().min();
    let fixed = sim(ls_law(1.0, 0.5)).run().unwrap();
    let adaptive = sim(ls_law(1.0, 0.5))
        .solver(Dopri5::new(1e-8, 1e-10))
        .run()
        .unwrap();
    let plain = Simulation::new(
        LinearPlant::new(a, b).unwrap(),
        input(1.0),
        least_squares(WithoutAfterStep(ls_law(1.0, 0.5))),
    )
    .dt(1e-2)
    .t_end(100.0)
    .record_every(1.0)
    .solver(Dopri5::new(1e-8, 1e-10))
    .run()
    .unwrap();
    for (name, out) in [("RK4", &fixed), ("DOPRI5", &adaptive)] {
        let gamma = out.identifier.state().law.gamma;
        println!(
            "{name}: {} resets, final λ_min(Γ) = {:.4}",
            out.statistics.corrections,
            lambda_min(&gamma)
        );
        assert_eq!(out.termination, Termination::Completed);
        assert!(out.statistics.corrections >= 1);
        // After every step Γ is either untouched above ρ₀ or reset to Γ₀.
        assert!(lambda_min(&gamma) >= 0.5);
    }
    assert!(lambda_min(&plain.identifier.state().law.gamma) < 0.5);
    // Each reset breaks DOPRI5's first-same-as-last: one more evaluation of f
    // before the next step (none after the last).
    let stages = |statistics: &adaptid_core::Statistics| {
        statistics.rhs_evaluations - 6 * (statistics.steps + statistics.rejected_steps)
    };
    let extra = stages(&adaptive.statistics) - stages(&plain.statistics);
    let resets = adaptive.statistics.corrections;
    assert!(
        extra == resets || extra + 1 == resets,
        "{extra} evaluations for {resets} resets"
    );
}

#[test]
fn a_covariance_that_loses_definiteness_is_reported_not_reset() {
    // Γ₀ = 1e6·I under Euler at dt = 0.01 with a large input: one step takes Γ
    // through zero. Resetting (ρ₀ = 1e-3, or effectively none at ρ₀ = 1e-300)
    // must not hide that: the run ends in LostDefiniteness, at the same time
    // and with the same final state whether a reset was due or not.
    let (a, b) = plant();
    let run = |rho0: f64| {
        let out = Simulation::new(
            LinearPlant::new(a, b).unwrap(),
            input(1e3),
            least_squares(ls_law(1e6, rho0)),
        )
        // Unguarded: the step guard would stop the run a step before Γ breaks.
        .integrator(adaptid_core::testing::Unguarded(adaptid_core::Euler))
        .dt(1e-2)
        .t_end(3.0)
        .run()
        .unwrap();
        (out.termination, out.identifier.state().law.gamma)
    };
    let (plain, resetting) = (run(1e-300), run(1e-3));
    println!("without resets {:?}, with {:?}", plain.0, resetting.0);
    assert!(matches!(plain.0, Termination::LostDefiniteness { .. }));
    assert_eq!(plain, resetting);
    // The final state is the one the failing step made: Γ not positive definite.
    assert!(plain.1.cholesky().is_none());
}
