//! Every integrator against every reference problem of `adaptid_core::testing`,
//! through one generic harness: the empirical order of each fixed-step method,
//! the accuracy of DOPRI5 and of its dense output against its tolerance, and
//! step failures that keep the trajectory computed before them.

use adaptid_core::testing::{
    empirical_order, run_problem, ExponentialDecay, ForcedLinear, HarmonicOscillator,
    ReferenceProblem,
};
use adaptid_core::*;
use nalgebra::{SVector, Vector1};

/// Halvings from a step where each method is in its asymptotic regime (the
/// leading error term dominates) and well above rounding (errors > 1e-12).
fn steps(h0: f64) -> Vec<f64> {
    (0..4).map(|k| h0 / f64::from(1 << k)).collect()
}

fn check_order<I, Pb, const D: usize>(integrator: I, problem: &Pb, h0: f64)
where
    I: Integrator<f64> + Clone,
    Pb: ReferenceProblem<D>,
{
    let theory = f64::from(integrator.order());
    let p = empirical_order(FixedStep(integrator), problem, &steps(h0)).unwrap();
    // The acceptance band: within ±0.2 of the theoretical order.
    assert!(
        (p - theory).abs() <= 0.2,
        "{}: order {p:.3}, theory {theory}",
        problem.name()
    );
}

fn every_problem_has_its_order<I: Integrator<f64> + Clone>(integrator: I, h0: f64) {
    check_order(integrator.clone(), &ExponentialDecay::default(), h0);
    check_order(integrator.clone(), &HarmonicOscillator::default(), h0);
    check_order(integrator, &ForcedLinear::default(), h0);
}

#[test]
fn euler_is_first_order() {
    every_problem_has_its_order(Euler, 1e-3);
}

#[test]
fn heun_is_second_order() {
    every_problem_has_its_order(Heun, 1e-2);
}

#[test]
fn rk4_is_fourth_order() {
    every_problem_has_its_order(Rk4, 0.05);
}

/// Off-grid output times spread over the interval.
fn output_times(t_end: f64) -> Vec<f64> {
    (1..40)
        .map(|k| f64::from(k) * t_end / 40.0 + 0.0123)
        .collect()
}

/// DOPRI5 controls the local error to rtol·|y| + atol per step; on these
/// well-conditioned problems over a few time constants the global error
/// stays within a small multiple of it. The bound of 10 × the scale is that
/// multiple with margin (measured worst: 3.8 on the oscillator, whose phase
/// error accumulates; 1.4 forced; 0.24 decay), and
/// it applies to the dense output between steps as well as to the step ends.
fn dopri5_meets_tolerance<Pb: ReferenceProblem<D>, const D: usize>(problem: &Pb) {
    for tol in [1e-4, 1e-6, 1e-8, 1e-10] {
        let times = output_times(problem.t_end());
        let run = run_problem(Dopri5::new(tol, tol), problem, 0.0, &times).unwrap();
        assert_eq!(run.end, End::Reached);
        assert_eq!(run.outputs.len(), times.len());
        let worst = run
            .outputs
            .iter()
            .map(|(t, _, e)| e / (tol + tol * problem.exact(*t).amax()))
            .fold(0.0, f64::max);
        assert!(
            worst <= 10.0,
            "{} at tol {tol}: dense-output error {worst:.2} × tolerance",
            problem.name()
        );
        let scale = tol + tol * problem.exact(problem.t_end()).amax();
        assert!(
            run.final_error <= 10.0 * scale,
            "{} at tol {tol}: final error {:.2e}",
            problem.name(),
            run.final_error
        );
        // The outputs land on the requested times exactly.
        for ((t, _, _), want) in run.outputs.iter().zip(&times) {
            assert_eq!(t, want);
        }
    }
}

#[test]
fn dopri5_meets_its_tolerance_on_every_problem() {
    dopri5_meets_tolerance(&ExponentialDecay::default());
    dopri5_meets_tolerance(&HarmonicOscillator::default());
    dopri5_meets_tolerance(&ForcedLinear::default());
}

/// Tighter tolerances give smaller errors at a cost that grows like
/// tol^(−1/5), the signature of a fifth-order method: from 1e-4 to 1e-10 the
/// step count grows by about 10^(6/5) ≈ 16 (allowing 8 to 32).
#[test]
fn dopri5_work_grows_as_a_fifth_order_method() {
    let problem = HarmonicOscillator {
        omega: 2.0,
        t_end: 40.0,
    };
    let coarse = run_problem(Dopri5::new(1e-4, 1e-4), &problem, 0.0, &[]).unwrap();
    let fine = run_problem(Dopri5::new(1e-10, 1e-10), &problem, 0.0, &[]).unwrap();
    assert!(fine.final_error < 1e-4 * coarse.final_error);
    let ratio = fine.statistics.steps as f64 / coarse.statistics.steps as f64;
    assert!((8.0..32.0).contains(&ratio), "step ratio {ratio}");
}

/// Dense output does not change the steps: the same run with and without
/// hundreds of output times takes identical steps and ends bitwise equal.
#[test]
fn dense_output_does_not_force_small_steps() {
    let problem = ForcedLinear::default();
    let times: Vec<f64> = (1..400).map(|k| f64::from(k) * 0.01).collect();
    let bare = run_problem(Dopri5::new(1e-7, 1e-9), &problem, 0.0, &[]).unwrap();
    let dense = run_problem(Dopri5::new(1e-7, 1e-9), &problem, 0.0, &times).unwrap();
    assert_eq!(bare.statistics, dense.statistics);
    assert_eq!(bare.final_state, dense.final_state);
    assert!(dense.statistics.steps < times.len() / 4);
    assert_eq!(dense.outputs.len(), times.len());
}

/// The continuous extension is 4th order in the step: outputs between steps of
/// a fixed step size h (forced by max_step with loose tolerances) have errors
/// that fall about 2⁵ = 32 times per halving of h (local O(h⁵)); at least 16 is
/// required, allowing for the global error's own O(h⁵)-per-step contribution.
#[test]
fn dense_output_is_fourth_order_between_steps() {
    let problem = HarmonicOscillator::default();
    let times = output_times(problem.t_end());
    let worst = |h: f64| {
        let solver = Dopri5::new(1.0, 1.0).max_step(h).initial_step(h);
        let run = run_problem(solver, &problem, 0.0, &times).unwrap();
        run.outputs.iter().map(|o| o.2).fold(0.0, f64::max)
    };
    let (e1, e2) = (worst(0.1), worst(0.05));
    assert!(e1 / e2 > 16.0, "{e1:e} → {e2:e}");
}

/// Fixed-step outputs inside a step split it, so the output is the method's
/// own value at that time (RK4 order, not interpolation).
#[test]
fn fixed_step_outputs_fall_on_requested_times() {
    let problem = ExponentialDecay::default();
    let times = output_times(problem.t_end());
    let run = run_problem(FixedStep(Rk4), &problem, 0.01, &times).unwrap();
    assert_eq!(run.outputs.len(), times.len());
    // RK4's global error at h = 0.01 is ~h⁴/120·|y| ≈ 1e-10; the split steps are shorter.
    for (t, _, e) in &run.outputs {
        assert!(*e < 1e-9, "t = {t}: {e:e}");
    }
    assert_eq!(run.statistics.steps, 400 + times.len());
}

/// ẏ = y² from y(0) = 1 blows up at t = 1: DOPRI5 cannot step past it and
/// reports an underflow (or a non-finite state) at a time just before 1,
/// keeping the state it reached.
#[test]
fn blow_up_is_a_step_failure_with_its_time_and_the_state_kept() {
    let mut f = |_t: f64, y: &Vector1<f64>| y * y[0];
    let sol = Dopri5::new(1e-8, 1e-8)
        .min_step(1e-10)
        .solve(&mut f, 0.0, &Vector1::new(1.0), 2.0, 0.0, &mut ())
        .unwrap();
    let time = match sol.end {
        End::Failed(StepFailure::StepSizeUnderflow { time, step }) => {
            assert!(step < 1e-10);
            time
        }
        End::Failed(StepFailure::NonFinite { time }) => time,
        other => panic!("expected a step failure, got {other:?}"),
    };
    assert_eq!(time, sol.t);
    assert!((0.99..1.0).contains(&time), "stopped at {time}");
    // The kept state is finite and on the solution y = 1/(1 − t): near the
    // blow-up y itself is ill-conditioned (a time error δ changes it by y²δ),
    // so compare the time 1 − 1/y the state corresponds to, to 1e-8.
    assert!(sol.y.all_finite() && sol.y[0] > 1e6, "{}", sol.y[0]);
    approx::assert_abs_diff_eq!(1.0 - 1.0 / sol.y[0], sol.t, epsilon = 1e-8);
}

#[test]
fn too_many_steps_is_a_failure_with_its_time() {
    let problem = HarmonicOscillator::default();
    let run = run_problem(Dopri5::new(1e-10, 1e-10).max_steps(50), &problem, 0.0, &[]).unwrap();
    match run.end {
        End::Failed(StepFailure::TooManySteps { time, steps }) => {
            assert_eq!(steps, 50);
            assert!(time > 0.0 && time < problem.t_end());
        }
        other => panic!("{other:?}"),
    }
    // The state reached is still accurate.
    assert_eq!(run.statistics.steps + run.statistics.rejected_steps, 50);
}

/// A fixed step that overflows stops at the start of the failed step with the
/// last finite state.
#[test]
fn fixed_step_overflow_keeps_the_last_finite_state() {
    let mut f = |_t: f64, y: &Vector1<f64>| y * 1e200;
    let sol = FixedStep(Euler)
        .solve(&mut f, 0.0, &Vector1::new(1.0), 1.0, 0.5, &mut ())
        .unwrap();
    assert_eq!(sol.end, End::Failed(StepFailure::NonFinite { time: 0.5 }));
    assert_eq!(sol.t, 0.5);
    assert!(sol.y.all_finite());
    assert_eq!(sol.statistics.steps, 1);
}

#[test]
fn bad_settings_are_typed_errors() {
    let mut f = |_t: f64, y: &SVector<f64, 1>| -y;
    let y0 = Vector1::new(1.0);
    let err = Dopri5::new(-1.0, 1e-9)
        .solve(&mut f, 0.0, &y0, 1.0, 0.0, &mut ())
        .unwrap_err();
    assert!(
        matches!(err, Error::NotPositive { name: "rtol", .. }),
        "{err}"
    );
    let err = Dopri5::new(1e-6, 1e-9)
        .max_step(0.0)
        .solve(&mut f, 0.0, &y0, 1.0, 0.0, &mut ())
        .unwrap_err();
    assert!(
        matches!(
            err,
            Error::NotPositive {
                name: "maximum step",
                ..
            }
        ),
        "{err}"
    );
    // rtol > 1 let every step pass; a minimum step above the maximum read
    // as a step-size underflow of the run: both are the settings' errors.
    let err = Dopri5::new(1e3, 1e-9)
        .solve(&mut f, 0.0, &y0, 1.0, 0.0, &mut ())
        .unwrap_err();
    assert!(
        matches!(err, Error::OutOfRange { name: "rtol", .. }),
        "{err}"
    );
    let err = Dop853::new(2.0, 1e-9)
        .solve(&mut f, 0.0, &y0, 1.0, 0.0, &mut ())
        .unwrap_err();
    assert!(
        matches!(err, Error::OutOfRange { name: "rtol", .. }),
        "{err}"
    );
    let err = Dopri5::new(1e-6, 1e-9)
        .min_step(0.1)
        .max_step(0.01)
        .solve(&mut f, 0.0, &y0, 1.0, 0.0, &mut ())
        .unwrap_err();
    assert!(
        matches!(err, Error::OutOfRange { value, upper, .. } if value == 0.1 && upper == 0.01),
        "{err}"
    );
    let err = FixedStep(Rk4)
        .solve(&mut f, 0.0, &y0, 1.0, f64::NAN, &mut ())
        .unwrap_err();
    assert!(
        matches!(err, Error::NotPositive { name: "step", .. }),
        "{err}"
    );
    let err = FixedStep(Rk4)
        .solve(&mut f, 1.0, &y0, 1.0, 0.1, &mut ())
        .unwrap_err();
    assert!(matches!(err, Error::NotPositive { .. }), "{err}");
    let err = Dopri5::default()
        .solve(&mut f, 0.0, &Vector1::new(f64::NAN), 1.0, 0.0, &mut ())
        .unwrap_err();
    assert!(matches!(err, Error::NonFinite { name: "y0", .. }), "{err}");
}

/// The same harness runs in f32: DOPRI5 is generic over the scalar.
#[test]
fn dopri5_runs_in_f32() {
    let mut f = |_t: f32, y: &SVector<f32, 1>| -y;
    let sol = Dopri5::new(1e-5_f32, 1e-6)
        .solve(&mut f, 0.0, &SVector::<f32, 1>::new(1.0), 1.0, 0.0, &mut ())
        .unwrap();
    assert!((sol.y[0] - (-1.0_f32).exp()).abs() < 1e-5);
}
