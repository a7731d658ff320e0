//! Numerical faults: adaptation too stiff for the integrator at its step,
//! estimates that run away, a least-squares covariance that loses positive
//! definiteness. Each is detected (a typed error or a termination with its
//! time) and everything computed before it is kept and is exactly what a run
//! stopped just before the fault computes.
//!
//! Each test prints (with `--nocapture`) its counts and asserts them.

use std::panic::{catch_unwind, AssertUnwindSafe};

use adaptid_core::testing::Unguarded;
use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Matrix4, Vector1, Vector2};

type Par = FullMatrix<f64, 2, 1, 4>;

fn par() -> Par {
    Par::new(Matrix2x1::new(0.0, 1.0)).unwrap()
}

/// The damped oscillator ẍ = −4x − 0.4ẋ + u.
fn plant() -> LinearPlant<f64, 2, 1> {
    LinearPlant::new(Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0)).unwrap()
}

fn excitation(amplitude: f64) -> PerChannel<SumOfSinusoids<f64, 2>, 1> {
    PerChannel([SumOfSinusoids([
        Sinusoid::new(amplitude, 1.0),
        Sinusoid::new(amplitude, 3.7),
    ])])
}

fn lyapunov_id(gamma: f64) -> SeriesParallel<f64, Par, Lyapunov<f64, 4>, 2, 1, 4> {
    let law = Lyapunov::new(AdaptationGain::scalar(gamma).unwrap());
    SeriesParallel::builder(-2.0 * Matrix2::identity(), par(), law)
        .build()
        .unwrap()
}

/// The Lyapunov identifier without a divergence bound, for the tests of what
/// an unguarded run ends in.
fn unbounded_id(gamma: f64) -> SeriesParallel<f64, Par, Lyapunov<f64, 4>, 2, 1, 4> {
    let law = Lyapunov::new(AdaptationGain::scalar(gamma).unwrap());
    SeriesParallel::builder(-2.0 * Matrix2::identity(), par(), law)
        .without_estimate_bound()
        .build()
        .unwrap()
}

fn ls_id(gamma0: f64, alpha: f64) -> SeriesParallel<f64, Par, LeastSquares<f64, 4>, 2, 1, 4> {
    let law = LeastSquares::new(gamma0 * Matrix4::identity(), 2.0, alpha).unwrap();
    SeriesParallel::builder(-2.0 * Matrix2::identity(), par(), law)
        .build()
        .unwrap()
}

/// Γ from 10 to 10¹⁰ on a log grid.
fn gains(count: usize) -> Vec<f64> {
    (0..count)
        .map(|k| 10f64.powf(1.0 + 9.0 * k as f64 / (count - 1) as f64))
        .collect()
}

fn all_finite<const P: usize>(r: &Record<f64, 2, 1, P>) -> bool {
    r.x.iter()
        .chain(r.x_hat.iter())
        .chain(r.theta_hat.iter())
        .all(|v| v.is_finite())
}

/// Counts of one test, printed and checked at the end.
#[derive(Default)]
struct Tally {
    tried: usize,
    completed: usize,
    detected: usize,
    panicked: usize,
    /// Records (or online samples) of good results kept before the faults.
    kept: usize,
}

impl Tally {
    fn print(&self, name: &str) {
        println!(
            "robustness numerics/{name}: tried {}, completed {}, fault detected with its time {}, panicked {}, good samples kept before the faults {}",
            self.tried, self.completed, self.detected, self.panicked, self.kept
        );
    }
}

/// RK4 at dt = 0.01 under Lyapunov gains from 10 to 10¹⁰: the stiff ones end in
/// `Diverged` (or overflow to a non-finite state) with the time of the failed
/// step; every record before it is finite and equals the record of a run whose
/// horizon ends at that time.
#[test]
fn adaptation_too_stiff_for_rk4_is_detected_and_the_trajectory_before_it_is_kept() {
    let mut tally = Tally::default();
    let dt = 0.01;
    for gamma in gains(19) {
        tally.tried += 1;
        let run = catch_unwind(AssertUnwindSafe(|| {
            Simulation::new(plant(), excitation(1.0), unbounded_id(gamma))
                .integrator(Unguarded(Rk4))
                .dt(dt)
                .t_end(5.0)
                .run()
                .unwrap()
        }));
        let Ok(out) = run else {
            tally.panicked += 1;
            continue;
        };
        let records = &out.trajectory.records;
        match out.termination {
            Termination::Completed => {
                tally.completed += 1;
                assert!(records.iter().all(all_finite), "Γ = {gamma:e}");
            }
            Termination::Diverged { time } => {
                tally.detected += 1;
                // The failed step starts on the grid, inside the horizon.
                assert!((0.0..5.0).contains(&time), "Γ = {gamma:e}: {time}");
                assert_eq!(out.final_time, time, "the final state is the last good one");
                let good: Vec<_> = records.iter().filter(|r| r.t <= time).collect();
                assert!(good.iter().all(|r| all_finite(r)), "Γ = {gamma:e}");
                tally.kept += good.len();
                if time > 0.0 {
                    // A run that stops at the fault's time computes the same records.
                    let short = Simulation::new(plant(), excitation(1.0), unbounded_id(gamma))
                        .integrator(Unguarded(Rk4))
                        .dt(dt)
                        .t_end(time)
                        .run()
                        .unwrap();
                    assert_eq!(short.termination, Termination::Completed);
                    let same = short.trajectory.records.len();
                    assert_eq!(same, good.len(), "Γ = {gamma:e}");
                    for (a, b) in short.trajectory.records.iter().zip(&good) {
                        // Same steps from the same state: equal to rounding of the
                        // grid time t = k·dt against the shortened last step.
                        approx::assert_relative_eq!(a.theta_hat, b.theta_hat, max_relative = 1e-9);
                    }
                }
            }
            other => panic!("Γ = {gamma:e}: unexpected {other:?}"),
        }
    }
    tally.print("RK4 with Γ from 1e1 to 1e10 at dt = 0.01");
    assert_eq!(tally.panicked, 0);
    assert!(tally.completed >= 3, "the mild gains complete");
    assert!(tally.detected >= 3, "the stiff gains are detected");
    assert_eq!(tally.completed + tally.detected, tally.tried);
}

/// A divergence bound on θ̂ stops the run at the step that crossed it, long
/// before the state overflows, with the bound's quantity and value.
#[test]
fn runaway_estimates_stop_at_the_bound_with_its_time_and_value() {
    let mut tally = Tally::default();
    for gamma in gains(10).into_iter().skip(4) {
        tally.tried += 1;
        let out = Simulation::new(plant(), excitation(1.0), lyapunov_id(gamma))
            .integrator(Unguarded(Rk4))
            .dt(0.01)
            .t_end(5.0)
            .bound_estimate(1e3)
            .run()
            .unwrap();
        match out.termination {
            Termination::BoundExceeded {
                time,
                quantity: adaptid_core::sim::Bounded::Estimate,
                value,
            } => {
                tally.detected += 1;
                assert!(value > 1e3 && value.is_finite(), "{value}");
                assert_eq!(out.final_time, time);
                let records = &out.trajectory.records;
                // Every record but the last (the state that crossed) is within it.
                let (last, before) = records.split_last().unwrap();
                assert!(before.iter().all(|r| r.theta_hat.amax() <= 1e3));
                assert_eq!(last.t, time);
                tally.kept += before.len();
            }
            Termination::Diverged { .. } => tally.detected += 1,
            Termination::Completed => tally.completed += 1,
            other => panic!("Γ = {gamma:e}: unexpected {other:?}"),
        }
    }
    tally.print("θ̂ bound 1e3 with Γ from 1e5 to 1e10");
    assert!(tally.detected >= 3);
    assert_eq!(tally.completed + tally.detected, tally.tried);
}

/// The online update under a gain too stiff for its sample interval: the
/// failing sample is an error with its time, the state stays at the last good
/// sample, and the estimate equals that of a clean run over the samples before.
#[test]
fn a_stiff_online_update_fails_with_its_time_and_keeps_the_last_good_state() {
    let mut tally = Tally::default();
    let (dt, samples) = (0.01, 500);
    let reference = Simulation::new(plant(), excitation(1.0), lyapunov_id(1.0))
        .integrator(Rk4)
        .dt(dt)
        .t_end(dt * samples as f64)
        .run()
        .unwrap();
    let records = &reference.trajectory.records;
    for gamma in gains(10) {
        tally.tried += 1;
        let mut id = unbounded_id(gamma);
        let mut failed_at = None;
        for (k, pair) in records.windows(2).enumerate() {
            let before = *id.state();
            match id.update_interpolated(
                &mut Unguarded(Rk4),
                (&pair[0].x, &pair[0].u),
                (&pair[1].x, &pair[1].u),
                dt,
            ) {
                Ok(_) => {}
                Err(Error::Diverged { time, .. }) => {
                    approx::assert_relative_eq!(time, pair[0].t, max_relative = 1e-12);
                    assert_eq!(*id.state(), before, "a failed update changes nothing");
                    failed_at = Some(k);
                    break;
                }
                Err(e) => panic!("Γ = {gamma:e}: unexpected {e}"),
            }
        }
        match failed_at {
            None => tally.completed += 1,
            Some(k) => {
                tally.detected += 1;
                tally.kept += k;
                // A clean run over the k samples before the failure ends where this one stopped.
                let mut clean = unbounded_id(gamma);
                for pair in records.windows(2).take(k) {
                    clean
                        .update_interpolated(
                            &mut Unguarded(Rk4),
                            (&pair[0].x, &pair[0].u),
                            (&pair[1].x, &pair[1].u),
                            dt,
                        )
                        .unwrap();
                }
                assert_eq!(clean.state(), id.state());
            }
        }
    }
    tally.print("online RK4 updates with Γ from 1e1 to 1e10 at dt = 0.01");
    assert!(tally.detected >= 2 && tally.completed >= 2);
}

/// Least squares with a huge Γ₀ and a vanishing normalisation (α → 0) makes
/// Γ̇ = −ΓΦᵀΦΓ/m² so stiff that one explicit step overshoots Γ through zero.
/// The simulation ends in `LostDefiniteness` (or `Diverged`) with the time;
/// the online update refuses the step with `Error::LostDefiniteness`.
#[test]
fn a_covariance_losing_positive_definiteness_is_detected_with_its_time() {
    let mut tally = Tally::default();
    let mut lost = 0;
    let cases: Vec<(f64, f64, f64)> = [1e2, 1e4, 1e6, 1e8]
        .into_iter()
        .flat_map(|g0| [1.0, 1e-6, 1e-12].map(move |alpha| (g0, alpha)))
        .flat_map(|(g0, alpha)| [1.0, 1e3].map(move |amp| (g0, alpha, amp)))
        .collect();
    for &(g0, alpha, amplitude) in &cases {
        tally.tried += 1;
        let run = catch_unwind(AssertUnwindSafe(|| {
            Simulation::new(plant(), excitation(amplitude), ls_id(g0, alpha))
                .integrator(Unguarded(Euler))
                .dt(0.01)
                .t_end(3.0)
                .run()
                .unwrap()
        }));
        let Ok(out) = run else {
            tally.panicked += 1;
            continue;
        };
        let records = &out.trajectory.records;
        match out.termination {
            Termination::Completed => {
                tally.completed += 1;
                let gamma = out.identifier.state().law.gamma;
                assert!(gamma.cholesky().is_some(), "a completed run keeps Γ > 0");
            }
            Termination::LostDefiniteness {
                time,
                name,
                min_eigenvalue,
            } => {
                tally.detected += 1;
                lost += 1;
                assert_eq!(name, "covariance Γ");
                assert!(
                    min_eigenvalue <= 0.0 || min_eigenvalue.is_nan(),
                    "{min_eigenvalue}"
                );
                assert!((0.0..3.0).contains(&time));
                // The records before the failing step's end are all finite.
                let good: Vec<_> = records.iter().filter(|r| r.t <= time + 1e-12).collect();
                assert!(good.iter().all(|r| all_finite(r)));
                tally.kept += good.len();
            }
            Termination::Diverged { time } => {
                tally.detected += 1;
                tally.kept += records.iter().filter(|r| r.t <= time).count();
            }
            other => panic!("{g0:e}, {alpha:e}: unexpected {other:?}"),
        }
    }
    tally.print("least squares, Euler dt = 0.01, Γ₀ 1e2–1e8, α 1–1e-12, |u| 1–1e3");
    println!("robustness numerics/least squares: {lost} of the faults were a covariance losing definiteness");
    assert_eq!(tally.panicked, 0);
    assert!(lost >= 1, "some runs lose definiteness before overflowing");
    assert!(tally.completed >= 1, "the well-scaled runs complete");
    assert_eq!(tally.completed + tally.detected, tally.tried);

    // Online: the failing step is refused with its time, the state kept.
    let mut id = ls_id(1e8, 1e-12);
    let (x, u) = (Vector2::new(1.0, -1.0), Vector1::new(1.0));
    let mut refused = None;
    for k in 0..200 {
        let before = *id.state();
        match id.update(&mut Unguarded(Euler), &x, &u, 0.01) {
            Ok(_) => assert!(id.state().law.gamma.cholesky().is_some()),
            Err(Error::LostDefiniteness { time, name, .. }) => {
                assert_eq!(name, "covariance Γ");
                approx::assert_relative_eq!(
                    time,
                    0.01 * k as f64,
                    max_relative = 1e-9,
                    epsilon = 1e-15
                );
                assert_eq!(*id.state(), before);
                refused = Some(k);
                break;
            }
            Err(e) => panic!("unexpected {e}"),
        }
    }
    let k = refused.expect("the stiff covariance is refused online");
    println!("robustness numerics/online least squares: Γ lost definiteness at sample {k}, {k} good samples kept");
}

/// Symmetrising guard: a state set from outside with a slightly asymmetric Γ
/// is exactly symmetric after the next online step, and the step's Γ equals
/// that from the symmetrised start (the asymmetry does not propagate).
#[test]
fn the_online_step_symmetrises_the_covariance() {
    let mut asym = ls_id(10.0, 0.1);
    let mut state = *asym.state();
    state.law.gamma[(0, 1)] += 1e-9;
    asym.set_state(state).unwrap();
    let mut sym = ls_id(10.0, 0.1);
    let mut s2 = state;
    s2.law.gamma = s2.law.gamma.symmetric_part();
    sym.set_state(s2).unwrap();
    let (x, u) = (Vector2::new(0.3, -0.2), Vector1::new(0.5));
    let mut steps = 0;
    for _ in 0..50 {
        asym.update(&mut Rk4, &x, &u, 0.01).unwrap();
        sym.update(&mut Rk4, &x, &u, 0.01).unwrap();
        let g = asym.state().law.gamma;
        assert_eq!(g, g.transpose(), "exactly symmetric after every step");
        steps += 1;
    }
    // One step from Γ and from (Γ + Γᵀ)/2 differs by O(1e-9·dt); the
    // symmetrised rates keep both within 1e-9 of each other.
    approx::assert_abs_diff_eq!(
        asym.state().law.gamma,
        sym.state().law.gamma,
        epsilon = 1e-8
    );
    println!("robustness numerics/symmetrising: {steps} steps, Γ exactly symmetric after each");
}

/// Dopri5 on the stiff adaptation: error control shrinks the step; with a step
/// budget it ends in `TooManySteps` (or a step underflow) with its time and the
/// records up to it, never a hang.
#[test]
fn the_adaptive_integrator_gives_up_on_stiff_adaptation_with_its_time() {
    let mut tally = Tally::default();
    for gamma in [1e6, 1e8, 1e10] {
        tally.tried += 1;
        let out = Simulation::new(plant(), excitation(1.0), lyapunov_id(gamma))
            .solver(Dopri5::new(1e-8, 1e-10).max_steps(2_000).min_step(1e-9))
            .t_end(5.0)
            .record_every(0.1)
            .run()
            .unwrap();
        match out.termination {
            Termination::TooManySteps { time, steps } => {
                assert_eq!(steps, 2_000);
                assert!(time < 5.0 && time == out.final_time);
                tally.detected += 1;
            }
            Termination::StepSizeUnderflow { time, .. } | Termination::Diverged { time } => {
                assert!(time < 5.0);
                tally.detected += 1;
            }
            Termination::Completed => tally.completed += 1,
            other => panic!("{other:?}"),
        }
        assert!(out.trajectory.records.iter().all(all_finite));
        tally.kept += out.trajectory.records.len();
    }
    tally.print("Dopri5, 2 000-step budget, Γ 1e6–1e10");
    assert!(tally.detected >= 1);
}

/// Signals are not validated when built, but a non-finite input never passes
/// silently: the first step is non-finite and the run ends at t = 0 naming
/// the input (`InvalidInput`), with the initial record kept.
#[test]
fn a_non_finite_excitation_ends_the_run_at_the_first_step() {
    let mut detected = 0;
    for amplitude in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let out = Simulation::new(plant(), excitation(amplitude), lyapunov_id(1.0))
            .dt(0.01)
            .t_end(1.0)
            .run()
            .unwrap();
        assert_eq!(
            out.termination,
            Termination::InvalidInput {
                time: 0.0,
                fault: adaptid_core::sim::InputFault::NonFinite { index: 0 }
            }
        );
        assert_eq!(out.trajectory.records.len(), 1);
        assert!(all_finite(&out.trajectory.records[0]));
        detected += 1;
    }
    println!("robustness numerics/non-finite excitation amplitude: tried 3, detected at t = 0: {detected}, panicked 0");
}

/// The step guard (theory §7) on the same stiff gains, RK4 at dt = 0.01: no
/// run returns garbage. Each either completes with every record finite and
/// within the default divergence bound, or stops with `StepUnstable` at a
/// record (the limit it names is below the step) or at the bound; no run gets
/// as far as a non-finite state, and the records before the stop equal those
/// of a run that ends there.
#[test]
fn the_step_guard_stops_a_fixed_step_run_before_it_returns_garbage() {
    let mut tally = Tally::default();
    let dt = 0.01;
    for gamma in gains(19) {
        tally.tried += 1;
        let out = Simulation::new(plant(), excitation(1.0), lyapunov_id(gamma))
            .dt(dt)
            .t_end(5.0)
            .run()
            .unwrap();
        let bound = lyapunov_id(gamma).estimate_bound().unwrap();
        let records = &out.trajectory.records;
        assert!(records.iter().all(all_finite), "Γ = {gamma:e}");
        match out.termination {
            Termination::Completed => {
                tally.completed += 1;
                assert!(records.iter().all(|r| r.theta_hat.amax() <= bound));
            }
            Termination::StepUnstable { time, step, limit } => {
                tally.detected += 1;
                assert_eq!(step, dt);
                assert!(limit < dt, "Γ = {gamma:e}: {limit}");
                assert_eq!(out.final_time, time);
                tally.kept += records.len();
                let short = Simulation::new(plant(), excitation(1.0), lyapunov_id(gamma))
                    .dt(dt)
                    .t_end(time)
                    .run()
                    .unwrap();
                let same = short.trajectory.records.len();
                assert_eq!(same, records.len(), "Γ = {gamma:e}");
                for (a, b) in short.trajectory.records.iter().zip(records) {
                    approx::assert_relative_eq!(a.theta_hat, b.theta_hat, max_relative = 1e-9);
                }
            }
            Termination::BoundExceeded { value, .. } => {
                tally.detected += 1;
                assert!(value > bound);
            }
            other => panic!("Γ = {gamma:e}: unexpected {other:?}"),
        }
    }
    tally.print("step guard, RK4 with Γ from 1e1 to 1e10 at dt = 0.01");
    // The 7 gains that diverge unguarded are stopped, and 2 more: the limit
    // adds the moduli ρ(A_m) + ω, an overestimate of the joint spectral radius,
    // so the guard refuses a little before the true margin rather than after it.
    assert_eq!((tally.completed, tally.detected), (10, 9));
}

/// Online, the guard splits a sample that is too long for the gain into
/// sub-steps: every gain from 10 to 10¹⁰ completes 500 samples with a finite
/// estimate within the divergence bound, where the unguarded update fails
/// from 10⁶ on. A sub-stepped sample equals the same sample fed as k pieces
/// with their interpolated end points (to rounding of the interpolation).
/// A sample that would need more than `MAX_SUBSTEPS` is refused by name with
/// its limit, and the state is kept.
#[test]
fn the_online_guard_sub_steps_stiff_samples_and_refuses_impossible_ones() {
    let (dt, samples) = (0.01, 500);
    let reference = Simulation::new(plant(), excitation(1.0), lyapunov_id(1.0))
        .dt(dt)
        .t_end(dt * samples as f64)
        .run()
        .unwrap();
    let records = &reference.trajectory.records;
    let mut completed = 0;
    for gamma in gains(10) {
        let mut id = lyapunov_id(gamma);
        for pair in records.windows(2) {
            id.update_interpolated(
                &mut Rk4,
                (&pair[0].x, &pair[0].u),
                (&pair[1].x, &pair[1].u),
                dt,
            )
            .unwrap_or_else(|e| panic!("Γ = {gamma:e}: {e}"));
        }
        assert!(id.estimate().iter().all(|v| v.is_finite()));
        assert!(id.estimate().amax() <= id.estimate_bound().unwrap());
        completed += 1;
    }
    println!("robustness numerics/online guard: {completed} of 10 gains from 1e1 to 1e10 completed 500 samples");
    assert_eq!(completed, 10);

    // One stiff sample, split by the guard, against the same pieces by hand.
    let gamma = 1e8;
    let (x0, x1) = (Vector2::new(1.0, -0.5), Vector2::new(0.9, -0.4));
    let u = Vector1::new(0.3);
    let mut guarded = lyapunov_id(gamma);
    let h = guarded.stable_step(&Rk4, &x0, &u).unwrap();
    let pieces = (dt / h).ceil() as usize;
    assert!(pieces > 1, "the sample is beyond the limit");
    guarded
        .update_interpolated(&mut Rk4, (&x0, &u), (&x1, &u), dt)
        .unwrap();
    let mut by_hand = lyapunov_id(gamma);
    let at = |k: usize| x0 + (x1 - x0) * (k as f64 / pieces as f64);
    for k in 0..pieces {
        by_hand
            .update_interpolated(&mut Rk4, (&at(k), &u), (&at(k + 1), &u), dt / pieces as f64)
            .unwrap();
    }
    approx::assert_relative_eq!(guarded.estimate(), by_hand.estimate(), max_relative = 1e-9);
    approx::assert_relative_eq!(guarded.time(), dt, max_relative = 1e-15);

    // A sample far too long for any number of sub-steps within the limit.
    let mut id = lyapunov_id(1e10);
    let before = *id.state();
    match id.update(&mut Rk4, &Vector2::new(1e3, 0.0), &u, 100.0) {
        Err(Error::StepUnstable {
            name: "dt",
            step,
            limit,
            ..
        }) => {
            assert_eq!(step, 100.0);
            assert!(limit * adaptid_core::identifier::MAX_SUBSTEPS as f64 <= step);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(*id.state(), before);
}

/// The guard on a strongly non-normal A_m (a Jordan-like block with a large
/// coupling, ‖A_m‖ ≫ ρ(A_m)) and on the normalised law with a large input:
/// the limit it computes from ρ(A_m), n_s² and ω is one at which RK4 stays
/// bounded over 2 000 steps from the same data, and a step 4× beyond it is
/// flagged.
#[test]
fn the_guard_holds_on_non_normal_and_normalised_cases() {
    let a_m = Matrix2::new(-2.0, 50.0, 0.0, -2.0);
    let law = NormalisedLyapunov::new(AdaptationGain::scalar(1e4).unwrap(), 0.5).unwrap();
    let id = SeriesParallel::builder(a_m, par(), law).build().unwrap();
    let (x, u) = (Vector2::new(3.0, -2.0), Vector1::new(10.0));
    let h = id.stable_step(&Rk4, &x, &u).unwrap();
    let run = |step: f64| {
        let mut id = id.clone();
        let mut unguarded = Unguarded(Rk4);
        for _ in 0..2000 {
            if id.update(&mut unguarded, &x, &u, step).is_err() {
                return f64::INFINITY;
            }
        }
        id.estimate().amax()
    };
    let at_limit = run(h);
    assert!(at_limit.is_finite() && at_limit < 1e3, "{at_limit}");
    let beyond = run(4.0 * h);
    assert!(
        beyond.is_nan() || beyond >= 1e3,
        "4× the limit should not be stable: {beyond}"
    );
    let mut guarded = id.clone();
    assert!(
        guarded.update(&mut Rk4, &x, &u, 4.0 * h).is_ok(),
        "the guard sub-steps it"
    );
}
