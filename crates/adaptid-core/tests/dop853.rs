//! DOP853 against the reference problems of `adaptid_core::testing` (its
//! order, the order of its dense output, its accuracy against its
//! tolerance), against DOPRI5 on the paper's gyroscope workload, and its
//! failures and settings.

use adaptid_core::testing::{
    run_problem, ExponentialDecay, ForcedLinear, HarmonicOscillator, ReferenceProblem,
};
use adaptid_core::*;
use nalgebra::{Matrix4, Matrix4x2, SVector, Vector1};

/// Least-squares slope of ln e against ln h.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = points.iter().fold((0.0, 0.0), |(sx, sy), &(h, e)| {
        (sx + h.ln() / n, sy + e.ln() / n)
    });
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(sxy, sxx), &(h, e)| {
        let (x, y) = (h.ln() - mx, e.ln() - my);
        (sxy + x * y, sxx + x * x)
    });
    sxy / sxx
}

/// DOP853 forced to a fixed step h: tolerances so loose that every step is
/// accepted, the step capped and started at h (h divides the interval).
fn fixed(h: f64) -> Dop853<f64> {
    Dop853::new(1.0, 1.0).max_step(h).initial_step(h)
}

/// Off-grid output times spread over the interval (none on a step end).
fn output_times(t_end: f64) -> Vec<f64> {
    (1..40)
        .map(|k| f64::from(k) * t_end / 40.0 + 0.0123)
        .collect()
}

/// The 8th order on the forced linear ODE y' = Ay + b sin 3t, whose exact
/// solution is known in closed form. Steps 0.4, 0.2 and 0.1 over [0, 4]: the
/// errors fall from 1.2e-7 to 1.6e-12 (measured), in the asymptotic regime
/// and above rounding (at h = 0.05 the error, 3e-15, is rounding). The band
/// ±0.3 around 8 is the fixed-step methods' ±0.2 (tests/integrators.rs)
/// widened for the larger span of errors an 8th-order method covers.
#[test]
fn dop853_is_eighth_order_on_a_linear_ode() {
    let problem = ForcedLinear::default();
    let mut points = Vec::new();
    for h in [0.4, 0.2, 0.1] {
        let run = run_problem(fixed(h), &problem, 0.0, &[]).unwrap();
        assert_eq!(run.end, End::Reached);
        // Every step accepted at exactly h: the error is the method's, not the controller's.
        assert_eq!(run.statistics.steps, (4.0 / h).round() as usize);
        assert_eq!(run.statistics.rejected_steps, 0);
        points.push((h, run.final_error));
    }
    let p = slope(&points);
    assert!((p - 8.0).abs() <= 0.3, "order {p:.3}, errors {points:?}");
}

/// The continuous extension is 7th order: its local error is O(h⁸), so the
/// worst error at off-grid times falls by about 2⁸ = 256 per halving of h
/// (the global error, also O(h⁸), adds to it); at least 2⁷ = 128 is required,
/// which a 6th-order extension (64 per halving) would fail.
#[test]
fn dense_output_is_seventh_order_between_steps() {
    let problem = HarmonicOscillator::default();
    let times = output_times(problem.t_end());
    let worst = |h: f64| {
        let run = run_problem(fixed(h), &problem, 0.0, &times).unwrap();
        assert_eq!(run.outputs.len(), times.len());
        run.outputs.iter().map(|o| o.2).fold(0.0, f64::max)
    };
    let (e1, e2) = (worst(0.4), worst(0.2));
    assert!(e1 / e2 > 128.0, "{e1:e} → {e2:e}");
    assert!(
        e2 > 1e-13,
        "{e2:e} is at rounding: the ratio would mean nothing"
    );
}

/// As for DOPRI5 (tests/integrators.rs): on these well-conditioned problems
/// the global error stays within 10 × the tolerance scale, at the step ends
/// and through the dense output, and the outputs land on the requested times.
#[test]
fn dop853_meets_its_tolerance_on_every_problem() {
    fn check<Pb: ReferenceProblem<D>, const D: usize>(problem: &Pb) {
        for tol in [1e-4, 1e-6, 1e-8, 1e-10, 1e-12] {
            let times = output_times(problem.t_end());
            let run = run_problem(Dop853::new(tol, tol), problem, 0.0, &times).unwrap();
            assert_eq!(run.end, End::Reached);
            let worst = run
                .outputs
                .iter()
                .map(|(t, _, e)| e / (tol + tol * problem.exact(*t).amax()))
                .fold(0.0, f64::max);
            assert!(
                worst <= 10.0,
                "{} at tol {tol}: dense {worst:.2} × tolerance",
                problem.name()
            );
            let scale = tol + tol * problem.exact(problem.t_end()).amax();
            assert!(
                run.final_error <= 10.0 * scale,
                "{} at tol {tol}: final error {:.2e}",
                problem.name(),
                run.final_error
            );
            for ((t, _, _), want) in run.outputs.iter().zip(&times) {
                assert_eq!(t, want);
            }
        }
    }
    check(&ExponentialDecay::default());
    check(&HarmonicOscillator::default());
    check(&ForcedLinear::default());
}

/// The point of the 8th order: at a tight tolerance it needs far fewer
/// steps, and fewer evaluations, than DOPRI5 for a smaller error. The
/// oscillator over 40 at 1e-10: DOPRI5 ~(1e-10)^(−1/5) steps, DOP853
/// ~(1e-10)^(−1/8); a factor 4 in steps is required (measured: 2 076
/// against 247 steps, 12 458 against 2 966 evaluations).
#[test]
fn dop853_needs_far_fewer_steps_than_dopri5_at_tight_tolerance() {
    let problem = HarmonicOscillator {
        omega: 2.0,
        t_end: 40.0,
    };
    let d5 = run_problem(Dopri5::new(1e-10, 1e-10), &problem, 0.0, &[]).unwrap();
    let d8 = run_problem(Dop853::new(1e-10, 1e-10), &problem, 0.0, &[]).unwrap();
    assert!(
        d8.final_error < d5.final_error,
        "{:e} vs {:e}",
        d8.final_error,
        d5.final_error
    );
    assert!(
        4 * d8.statistics.steps < d5.statistics.steps,
        "{} vs {} steps",
        d8.statistics.steps,
        d5.statistics.steps
    );
    assert!(d8.statistics.rhs_evaluations < d5.statistics.rhs_evaluations);
}

/// Dense output does not change the steps; it costs three evaluations per
/// step that has an output inside it.
#[test]
fn dense_output_costs_three_evaluations_per_step_with_an_output() {
    let problem = ForcedLinear::default();
    let bare = run_problem(Dop853::new(1e-9, 1e-9), &problem, 0.0, &[]).unwrap();
    let one = run_problem(Dop853::new(1e-9, 1e-9), &problem, 0.0, &[1.2345]).unwrap();
    assert_eq!(bare.statistics.steps, one.statistics.steps);
    assert_eq!(bare.final_state, one.final_state);
    assert_eq!(
        one.statistics.rhs_evaluations,
        bare.statistics.rhs_evaluations + 3
    );
    let s = bare.statistics;
    assert_eq!(
        s.rhs_evaluations,
        11 * (s.steps + s.rejected_steps) + s.steps + 2
    );
}

/// The paper's gyroscope workload (24 states: plant, x̂ and Â; A_m = −20·I,
/// P = 100·I, Γ = I, Â(0) = 0.9·A, u = (400 sin 2t, 400 sin 10t), T = 60, Â
/// recorded every 0.01) with an adaptive solver.
fn paper_run<S: Solver<f64>>(solver: S) -> (Vec<SVector<f64, 16>>, Statistics) {
    let u = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)]);
    paper_run_with(solver, u)
}

/// [`paper_run`] with another form of the same input u(t).
fn paper_run_with<S: Solver<f64>, E: Excitation<f64, nalgebra::Const<2>>>(
    solver: S,
    u: E,
) -> (Vec<SVector<f64, 16>>, Statistics) {
    // A of the paper's (4.2) and B.
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        -355.3, -0.01, -70.99, 0.198,
        0.0, 0.0, 0.0, 1.0,
        -70.99, -0.202, -532.9, -0.01,
    );
    let b = Matrix4x2::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let identifier = SeriesParallel::builder(
        -20.0 * Matrix4::identity(),
        FullMatrix::<f64, 4, 2, 16>::new(b).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
    )
    .p(100.0 * Matrix4::identity())
    .initial_estimate(FullMatrix::<f64, 4, 2, 16>::encode(&(0.9 * a)))
    .build()
    .unwrap();
    let out = Simulation::new(LinearPlant::new(a, b).unwrap(), u, identifier)
        .solver(solver)
        .t_end(60.0)
        .record_every(0.01)
        .run()
        .unwrap();
    assert_eq!(out.termination, Termination::Completed);
    let theta = out.trajectory.records.iter().map(|r| r.theta_hat).collect();
    (theta, out.statistics)
}

/// DOP853 and DOPRI5 at tight tolerances compute the same identification.
/// At rtol 1e-12 each step's local error is held to about 1e-12 × |Â| ≈
/// 5e-10 on Â's largest entries (|Â| ≈ 533), so every recorded Â of the two
/// runs must agree to that bound (measured: 8.9e-11, in the transient; the
/// final Â agree to 1.8e-12). A wrong coefficient would not pass: DOP853 at
/// rtol 1e-6 is off by 5.1e-5 on the same records.
#[test]
fn dop853_agrees_with_dopri5_on_the_paper_workload() {
    let (d5, s5) = paper_run(Dopri5::new(1e-12, 1e-14));
    let (d8, s8) = paper_run(Dop853::new(1e-12, 1e-14));
    assert_eq!(d5.len(), 6001);
    assert_eq!(d8.len(), d5.len());
    let worst = d5
        .iter()
        .zip(&d8)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(worst <= 5e-10, "records differ by {worst:e}");
    let last = (d5.last().unwrap() - d8.last().unwrap()).amax();
    assert!(last <= 5e-10, "final Â differ by {last:e}");
    assert!(
        s8.steps * 3 < s5.steps,
        "{} vs {} steps",
        s8.steps,
        s5.steps
    );
}

/// The phasor fast path of the input computes the same identification: u
/// differs from the direct form by roundings only (tests/excitation.rs), and
/// DOP853 at rtol 1e-12 gives the same records within the bound of
/// [`dop853_agrees_with_dopri5_on_the_paper_workload`] (5e-10, from the
/// local error allowed on Â's largest entries; measured: 7.0e-12). Roundings in u can flip a
/// step-size decision, so the runs need not take the same steps.
#[test]
fn the_phasor_input_gives_the_same_identification() {
    let channels = [Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)];
    let (direct, _) = paper_run_with(Dop853::new(1e-12, 1e-14), PerChannel(channels));
    let (phasor, _) = paper_run_with(Dop853::new(1e-12, 1e-14), PhasorSinusoids::new(channels));
    let worst = direct
        .iter()
        .zip(&phasor)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(worst <= 5e-10, "records differ by {worst:e}");
}

/// A run that cannot go on keeps the state it reached, as for DOPRI5.
#[test]
fn failures_keep_their_time_and_state() {
    let mut f = |_t: f64, y: &Vector1<f64>| y * y[0];
    let sol = Dop853::new(1e-8, 1e-8)
        .min_step(1e-10)
        .solve(&mut f, 0.0, &Vector1::new(1.0), 2.0, 0.0, &mut ())
        .unwrap();
    let time = match sol.end {
        End::Failed(
            StepFailure::StepSizeUnderflow { time, .. } | StepFailure::NonFinite { time },
        ) => time,
        other => panic!("expected a step failure, got {other:?}"),
    };
    assert_eq!(time, sol.t);
    // The numerical solution blows up within the tolerance of t = 1, on
    // either side of it (measured: 1 + 6.7e-10).
    assert!((0.99..1.0 + 1e-8).contains(&time), "stopped at {time}");
    // On y = 1/(1 − t): compare the time 1 − 1/y the state corresponds to.
    approx::assert_abs_diff_eq!(1.0 - 1.0 / sol.y[0], sol.t, epsilon = 1e-8);

    // An overflow at any step size is a non-finite failure at the start of the step.
    let mut g = |_t: f64, y: &Vector1<f64>| y * 1e300;
    let sol = Dop853::new(1e-6, 1e-9)
        .initial_step(1.0)
        .solve(&mut g, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())
        .unwrap();
    assert!(
        matches!(
            sol.end,
            End::Failed(StepFailure::NonFinite { .. })
                | End::Failed(StepFailure::StepSizeUnderflow { .. })
        ),
        "{:?}",
        sol.end
    );
    assert!(sol.y.all_finite());
}

#[test]
fn bad_settings_are_typed_errors() {
    let mut f = |_t: f64, y: &Vector1<f64>| -y;
    let y0 = Vector1::new(1.0);
    let solve = |solver: Dop853<f64>, f: &mut dyn FnMut(f64, &Vector1<f64>) -> Vector1<f64>| {
        let mut f = f;
        solver.clone().solve(&mut f, 0.0, &y0, 1.0, 0.0, &mut ())
    };
    for (solver, name) in [
        (Dop853::new(-1.0, 1e-9), "rtol"),
        (Dop853::new(1e-6, f64::NAN), "atol"),
        (Dop853::new(1e-6, 1e-9).max_step(0.0), "maximum step"),
        (Dop853::new(1e-6, 1e-9).initial_step(-1.0), "initial step"),
        (
            Dop853::new(1e-6, 1e-9).min_step(f64::INFINITY),
            "minimum step",
        ),
        (
            Dop853::new(1e-6, 1e-9).max_steps(0),
            "maximum number of steps",
        ),
    ] {
        let err = solve(solver, &mut f).unwrap_err();
        assert!(
            matches!(err, Error::NotPositive { name: n, .. } if n == name),
            "{name}: {err}"
        );
    }
    let err = Dop853::default()
        .solve(&mut f, 0.0, &Vector1::new(f64::NAN), 1.0, 0.0, &mut ())
        .unwrap_err();
    assert!(matches!(err, Error::NonFinite { name: "y0", .. }), "{err}");
}

/// Generic over the scalar: the same method in f32.
#[test]
fn dop853_runs_in_f32() {
    let mut f = |_t: f32, y: &SVector<f32, 1>| -y;
    let sol = Dop853::new(1e-5_f32, 1e-6)
        .solve(&mut f, 0.0, &SVector::<f32, 1>::new(1.0), 1.0, 0.0, &mut ())
        .unwrap();
    assert_eq!(sol.end, End::Reached);
    assert!((sol.y[0] - (-1.0_f32).exp()).abs() < 1e-5);
}
