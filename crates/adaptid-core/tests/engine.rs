//! The simulator with fixed-step and adaptive solvers: records on requested
//! times, statistics, observer firing modes, stop conditions and termination
//! reasons, and step failures that keep the trajectory before them.

use adaptid_core::sim::{Bounded, Fired, Firing};
use adaptid_core::*;
use approx::assert_abs_diff_eq;
use nalgebra::{Matrix2, Matrix2x1, Vector2};

type Par = FullMatrix<f64, 2, 1, 4>;
type Id = SeriesParallel<f64, Par, Lyapunov<f64, 4>, 2, 1, 4>;
type Rec = Record<f64, 2, 1, 4>;

fn a() -> Matrix2<f64> {
    Matrix2::new(0.0, 1.0, -4.0, -0.4)
}

fn b() -> Matrix2x1<f64> {
    Matrix2x1::new(0.0, 1.0)
}

fn identifier(gain: f64) -> Id {
    SeriesParallel::builder(
        -2.0 * Matrix2::identity(),
        Par::new(b()).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(gain).unwrap()),
    )
    .build()
    .unwrap()
}

type Input = PerChannel<SumOfSinusoids<f64, 2>, 1>;

fn input() -> Input {
    PerChannel([SumOfSinusoids([
        Sinusoid::new(2.0, 1.0),
        Sinusoid::new(2.0, 3.0),
    ])])
}

fn simulation(
    t_end: f64,
) -> Simulation<f64, LinearPlant<f64, 2, 1>, Input, Par, Lyapunov<f64, 4>, FixedStep<Rk4>, 2, 1, 4>
{
    Simulation::new(
        LinearPlant::new(a(), b()).unwrap(),
        input(),
        identifier(20.0),
    )
    .t_end(t_end)
    .true_parameters(Par::encode(&a()))
}

/// DOPRI5 records at exact multiples of the interval through its dense
/// output and agrees with RK4 at a step 100 times below its stability limit.
/// RK4's error at dt = 1e-3 is ~1e-12 here and DOPRI5's tolerance is 1e-10
/// relative on |θ̂| ≈ 4: the 1e-8 band allows the global accumulation of the
/// local errors over 40 time units (about 3·10³ steps); measured 1e-10.
#[test]
fn adaptive_records_fall_on_the_requested_times_and_match_rk4() {
    let rk4 = simulation(40.0).dt(1e-3).record_every(0.5).run().unwrap();
    let dp = simulation(40.0)
        .solver(Dopri5::new(1e-10, 1e-12))
        .record_every(0.5)
        .run()
        .unwrap();
    assert_eq!(dp.termination, Termination::Completed);
    assert_eq!(dp.trajectory.len(), 81);
    for (j, (r, s)) in rk4
        .trajectory
        .records
        .iter()
        .zip(&dp.trajectory.records)
        .enumerate()
    {
        assert_eq!(s.t, 0.5 * j as f64);
        assert_abs_diff_eq!(r.t, s.t, epsilon = 1e-12);
        assert_abs_diff_eq!(r.theta_hat, s.theta_hat, epsilon = 1e-8);
        assert_abs_diff_eq!(r.x, s.x, epsilon = 1e-8);
    }
    let st = dp.statistics;
    assert!(st.steps * 10 < rk4.statistics.steps, "{st:?}");
    // Six evaluations per attempted step, plus f(0) and one for the initial step.
    assert_eq!(st.rhs_evaluations, 6 * (st.steps + st.rejected_steps) + 2);
    assert_eq!(rk4.statistics.rejected_steps, 0);
}

/// How often records are taken does not change DOPRI5's steps.
#[test]
fn adaptive_recording_does_not_change_the_steps() {
    let run = |interval: f64| {
        simulation(20.0)
            .solver(Dopri5::new(1e-8, 1e-10))
            .record_every(interval)
            .run()
            .unwrap()
    };
    let (sparse, dense) = (run(10.0), run(0.01));
    assert_eq!(sparse.statistics, dense.statistics);
    assert_eq!(sparse.identifier.estimate(), dense.identifier.estimate());
    assert_eq!(dense.trajectory.len(), 2001);
    assert_eq!(sparse.trajectory.len(), 3);
}

/// Jumps in a PRBS input make error control reject steps, and the statistics
/// count them.
#[test]
fn rejected_steps_are_counted() {
    let prbs = PerChannel([Prbs::new(2.0, 0.5, 6, 9).unwrap()]);
    let out = Simulation::new(LinearPlant::new(a(), b()).unwrap(), prbs, identifier(20.0))
        .t_end(20.0)
        .solver(Dopri5::new(1e-8, 1e-10))
        .record_every(1.0)
        .run()
        .unwrap();
    assert_eq!(out.termination, Termination::Completed);
    let st = out.statistics;
    assert!(st.rejected_steps > 0, "{st:?}");
    assert_eq!(st.rhs_evaluations, 6 * (st.steps + st.rejected_steps) + 2);
}

#[test]
fn observers_fire_every_step_every_nth_step_and_at_given_times() {
    let times = vec![0.123, 1.0, 2.5, 3.3333];
    for adaptive in [false, true] {
        let mut every = 0usize;
        let mut nth = Vec::new();
        let mut at = Vec::new();
        let mut records = 0usize;
        let mut observers = (
            (
                Fired::new(Firing::EveryStep, |_: &Rec| every += 1).unwrap(),
                Fired::new(Firing::EveryNthStep(7), |r: &Rec| nth.push(r.t)).unwrap(),
            ),
            (
                Fired::new(Firing::AtTimes(times.clone()), |r: &Rec| at.push(*r)).unwrap(),
                |_: &Rec| records += 1,
            ),
        );
        let sim = simulation(4.0).dt(0.01).record_every(0.5);
        let out = if adaptive {
            sim.solver(Dopri5::new(1e-9, 1e-11))
                .run_with(&mut observers)
                .unwrap()
        } else {
            sim.run_with(&mut observers).unwrap()
        };
        drop(observers);
        let steps = out.statistics.steps;
        assert_eq!(every, steps + 1, "adaptive {adaptive}");
        assert_eq!(nth.len(), steps / 7 + 1);
        assert_eq!(at.iter().map(|r| r.t).collect::<Vec<_>>(), times);
        // A plain closure sees the recording instants, as the trajectory does.
        assert_eq!(records, out.trajectory.len());
        assert_eq!(out.trajectory.len(), 9);
        if !adaptive {
            // Fixed step: 400 grid steps; 0.123 and 3.3333 split one each,
            // 1.0 = 0.01·100 and 2.5 = 0.01·250 are grid points.
            assert_eq!(steps, 402);
        }
        // The record at a requested time is the state there: compare with a
        // fine fixed-step run sampled at the same times.
        let reference = simulation(4.0)
            .dt(1e-4)
            .run_observed(
                &mut Fired::new(Firing::AtTimes(times.clone()), |r: &Rec| {
                    let got = at.iter().find(|a| a.t == r.t).unwrap();
                    // Either solver at its setting is within 1e-7 of RK4 at 1e-4 (error ~1e-15).
                    assert_abs_diff_eq!(got.theta_hat, r.theta_hat, epsilon = 1e-7);
                })
                .unwrap(),
            )
            .unwrap();
        assert_eq!(reference.termination, Termination::Completed);
    }
}

#[test]
fn a_zero_step_interval_or_bad_times_are_rejected() {
    assert!(Fired::new(Firing::<f64>::EveryNthStep(0), NoObserver).is_err());
    let err = Fired::new(Firing::AtTimes(vec![1.0, f64::NAN]), NoObserver)
        .map(|_| ())
        .unwrap_err();
    assert_eq!(
        err,
        Error::NonFinite {
            name: "observer times",
            index: 1
        }
    );
}

/// With a persistently exciting input θ̂ converges, so |θ̂̇| falls below any
/// rate; the run stops once it has stayed there for the window, with Â
/// already close to A.
#[test]
fn converged_estimate_stops_the_run() {
    let out = simulation(400.0)
        .dt(1e-2)
        .record_every(1.0)
        .stop_when_converged(1e-5, 5.0)
        .run()
        .unwrap();
    let time = match out.termination {
        Termination::Converged { time } => time,
        other => panic!("{other:?}"),
    };
    assert!((5.0..400.0).contains(&time), "{time}");
    assert_eq!(out.final_time, time);
    assert_eq!(out.trajectory.last().unwrap().t, time);
    assert!(!out.termination.is_failure());
    // With |θ̂̇| ≤ 1e-5 held for 5 time units the remaining error, which
    // decays exponentially under persistent excitation, is small: measured
    // 3e-7 at t = 40.7, required below 1e-5.
    let (a_hat, _) = out.identifier.matrices();
    assert!((a_hat - a()).amax() < 1e-5, "{a_hat}");
}

#[test]
fn a_divergence_bound_stops_the_run_and_keeps_the_state() {
    // θ̂ starts at 0 and moves towards vec A, whose largest entry is 4.
    let out = simulation(50.0)
        .dt(1e-2)
        .record_every(1.0)
        .bound_estimate(1.0)
        .run()
        .unwrap();
    match out.termination {
        Termination::BoundExceeded {
            time,
            quantity: Bounded::Estimate,
            value,
        } => {
            assert!(value > 1.0);
            assert_eq!(time, out.final_time);
            assert_eq!(value, out.identifier.estimate().amax());
        }
        other => panic!("{other:?}"),
    }
    assert!(out.termination.is_failure());
    assert_eq!(out.trajectory.last().unwrap().t, out.final_time);
    // The state error starts at |x(0) − x̂(0)| = 3 > 2.
    let out = simulation(50.0)
        .initial_plant_state(Vector2::new(3.0, 0.0))
        .bound_state_error(2.0)
        .run()
        .unwrap();
    assert!(matches!(
        out.termination,
        Termination::BoundExceeded {
            quantity: Bounded::StateError,
            ..
        }
    ));
    assert_eq!(out.statistics.steps, 1);
}

#[test]
fn step_failures_end_the_run_with_the_trajectory_kept() {
    let out = simulation(40.0)
        .solver(Dopri5::new(1e-10, 1e-12).max_steps(30))
        .record_every(0.1)
        .run()
        .unwrap();
    let time = match out.termination {
        Termination::TooManySteps { time, steps } => {
            assert_eq!(steps, 30);
            time
        }
        other => panic!("{other:?}"),
    };
    assert_eq!(out.final_time, time);
    let last = out.trajectory.last().unwrap();
    assert_eq!(last.t, time);
    assert_eq!(last.theta_hat, *out.identifier.estimate());
    // Every record before the failure is on the 0.1 grid.
    let n = out.trajectory.len();
    assert!(n > 2);
    for (j, r) in out.trajectory.records[..n - 1].iter().enumerate() {
        assert_eq!(r.t, 0.1 * j as f64);
    }
    let out = simulation(40.0)
        .solver(Dopri5::new(1e-12, 1e-14).min_step(0.05))
        .run()
        .unwrap();
    assert!(
        matches!(out.termination, Termination::StepSizeUnderflow { step, .. } if step < 0.05),
        "{:?}",
        out.termination
    );
}

/// A fixed step far beyond RK4's stability limit is refused before the first
/// step, with the limit; an integrator that states no stability radius is not
/// guarded, and its overflow ends the run as Diverged with the records up to
/// the last finite state.
#[test]
fn a_step_beyond_the_stability_limit_is_refused_and_an_unguarded_one_keeps_its_records() {
    let err = simulation(100.0)
        .initial_plant_state(Vector2::new(1e3, 0.0))
        .dt(5.0)
        .run()
        .unwrap_err();
    match err {
        // ρ(A_m) = 2 and x(0) = (1e3, 0): the adaptation alone needs
        // h ≤ 2.6 / (2 + √(20·‖P‖)·1e3), about 1e-3.
        Error::StepUnstable {
            name: "dt",
            step,
            limit,
            time,
        } => {
            assert_eq!((step, time), (5.0, 0.0));
            assert!(limit > 1e-4 && limit < 2e-3, "{limit}");
        }
        other => panic!("{other:?}"),
    }
    let out = simulation(100.0)
        .integrator(adaptid_core::testing::Unguarded(Rk4))
        .initial_plant_state(Vector2::new(1e3, 0.0))
        .dt(5.0)
        .run()
        .unwrap();
    let time = match out.termination {
        Termination::Diverged { time } => time,
        // The default divergence bound may see the blow-up first.
        Termination::BoundExceeded {
            time,
            quantity: Bounded::Estimate,
            ..
        } => time,
        other => panic!("{other:?}"),
    };
    assert!(out.final_plant_state.iter().all(|v| v.is_finite()));
    assert!(out.trajectory.last().unwrap().t <= time);
}

#[test]
fn stop_settings_are_validated() {
    let err = simulation(1.0)
        .stop_when_converged(0.0, 1.0)
        .run()
        .unwrap_err();
    assert!(matches!(
        err,
        Error::NotPositive {
            name: "convergence rate",
            ..
        }
    ));
    let err = simulation(1.0).bound_estimate(-1.0).run().unwrap_err();
    assert!(matches!(
        err,
        Error::NotPositive {
            name: "estimate bound",
            ..
        }
    ));
    let err = simulation(1.0)
        .solver(Dopri5::new(0.0, 1e-9))
        .run()
        .unwrap_err();
    assert!(matches!(err, Error::NotPositive { name: "rtol", .. }));
}
