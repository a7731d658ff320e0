//! RODAS4: its order on a linear problem, its L-stability on a very stiff
//! one, its error control, its outputs and failures, and a simulation run
//! with it against RK4.

use adaptid_core::testing::{run_problem, ForcedLinear};
use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};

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

/// RODAS4 at a fixed step h: tolerances so loose that every step is
/// accepted, the step capped and started at h (h divides the interval).
fn fixed(h: f64) -> Rodas4<f64> {
    Rodas4::new(1.0, 1e3).max_step(h).initial_step(h)
}

/// The 4th order on the forced linear ODE y' = Ay + b sin 3t (exact solution
/// in closed form). Steps 0.2, 0.1, 0.05 over [0, 4]: the error falls by
/// about 2⁴ per halving. The band ±0.3 is wider than the explicit methods'
/// ±0.2 (tests/integrators.rs) for the differenced Jacobian and ∂f/∂t.
#[test]
fn rodas4_is_fourth_order_on_a_linear_ode() {
    let problem = ForcedLinear::default();
    let mut points = Vec::new();
    for h in [0.2, 0.1, 0.05] {
        let run = run_problem(fixed(h), &problem, 0.0, &[]).unwrap();
        assert_eq!(run.end, End::Reached);
        assert_eq!(run.statistics.steps, (4.0 / h).round() as usize);
        assert_eq!(run.statistics.rejected_steps, 0);
        points.push((h, run.final_error));
    }
    let p = slope(&points);
    assert!((p - 4.0).abs() <= 0.3, "order {p:.3}, errors {points:?}");
}

/// Error control: on the same problem, the error at t = 4 tracks the
/// tolerance. Tightening rtol = atol by 10⁴ cuts the error by at least 10²
/// (a 4th-order method whose steps shrink as tol^(1/4) gains about tol¹),
/// and the error stays within 100× the tolerance.
#[test]
fn rodas4_error_follows_the_tolerance() {
    let problem = ForcedLinear::default();
    let mut errors = Vec::new();
    for tol in [1e-4, 1e-6, 1e-8] {
        let run = run_problem(Rodas4::new(tol, tol), &problem, 0.0, &[]).unwrap();
        assert_eq!(run.end, End::Reached);
        assert!(
            run.final_error < 100.0 * tol,
            "tol {tol}: error {:.2e}",
            run.final_error
        );
        errors.push(run.final_error);
    }
    assert!(errors[2] < errors[0] * 1e-2, "errors {errors:?}");
}

/// L-stability on y' = −10⁶ (y − cos t), whose solution from y(0) = A is
/// y_p = A cos t + B sin t, A = μ²/(1 + μ²), B = μ/(1 + μ²), μ = 10⁶. Fixed
/// steps of 0.1 (hλ = −10⁵) over [0, 10]: every step lands within 1e-6 of
/// y_p (the local error of the slow part, (0.1)⁵·|y⁽⁵⁾| ≈ 1e-5, damped by
/// stiff accuracy to the O(h⁴/μ) left after the stiff mode is gone), and no
/// two successive errors alternate in sign with growing size, as an
/// A-stable but not L-stable method (R(∞) = −1) would.
#[test]
fn rodas4_damps_a_very_stiff_mode_at_large_steps() {
    let mu = 1e6;
    let (a, b) = (mu * mu / (1.0 + mu * mu), mu / (1.0 + mu * mu));
    let exact = |t: f64| a * t.cos() + b * t.sin();
    struct Track<'a>(&'a dyn Fn(f64) -> f64, Vec<f64>);
    impl Control<f64, Vector1<f64>> for Track<'_> {
        fn accepted(
            &mut self,
            s: &AcceptedStep<'_, f64, Vector1<f64>>,
        ) -> core::ops::ControlFlow<()> {
            self.1.push(s.y1[0] - (self.0)(s.t1));
            core::ops::ControlFlow::Continue(())
        }
    }
    let mut track = Track(&exact, Vec::new());
    let f = &mut |t: f64, y: &Vector1<f64>| Vector1::new(-mu * (y[0] - t.cos()));
    let sol = fixed(0.1)
        .solve(f, 0.0, &Vector1::new(a), 10.0, 0.0, &mut track)
        .unwrap();
    assert_eq!(sol.end, End::Reached);
    assert_eq!(sol.statistics.steps, 100);
    let worst = track.1.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    assert!(worst < 1e-6, "max error {worst:.2e}");
    // A perturbed start: the stiff mode (y(0) − A = 0.5) is damped by
    // |R(−10⁵)| ≈ 1e-4 per step (measured 4.4e-5 left after one step), so
    // after two steps what is left is below the slow part's error.
    let sol = fixed(0.1)
        .solve(f, 0.0, &Vector1::new(a + 0.5), 0.2, 0.0, &mut ())
        .unwrap();
    assert!(
        (sol.y[0] - exact(0.2)).abs() < 1e-6,
        "{:.2e}",
        sol.y[0] - exact(0.2)
    );
    // With error control the same problem takes few steps at rtol 1e-6.
    let adaptive = Rodas4::new(1e-6, 1e-9)
        .solve(f, 0.0, &Vector1::new(a), 10.0, 0.0, &mut ())
        .unwrap();
    assert!(adaptive.statistics.steps < 200, "{:?}", adaptive.statistics);
    assert!((adaptive.y[0] - exact(10.0)).abs() < 1e-5);
}

/// Outputs land on the requested times exactly (the step is shortened to
/// reach them), with the solution there to the tolerance.
#[test]
fn rodas4_outputs_on_requested_times() {
    let problem = ForcedLinear::default();
    let times: Vec<f64> = (1..40).map(|k| f64::from(k) * 0.1 + 0.0123).collect();
    let run = run_problem(Rodas4::new(1e-9, 1e-11), &problem, 0.0, &times).unwrap();
    assert_eq!(run.end, End::Reached);
    assert_eq!(run.outputs.len(), times.len());
    for (o, &t) in run.outputs.iter().zip(&times) {
        assert_eq!(o.0, t);
        // 1e-7: 100× the tolerance, as for the final value above.
        assert!(o.2 < 1e-7, "t = {t}: error {:.2e}", o.2);
    }
}

/// A state that does not show its components is refused with a typed error,
/// not integrated wrongly.
#[test]
fn rodas4_refuses_a_state_without_components() {
    #[derive(Debug, Clone)]
    struct Opaque(Vector1<f64>);
    impl OdeState for Opaque {
        type Scalar = f64;
        fn axpy(&mut self, a: f64, x: &Self) {
            self.0 += a * x.0;
        }
        fn all_finite(&self) -> bool {
            self.0[0].is_finite()
        }
        fn accumulate_error(
            &self,
            y0: &Self,
            y1: &Self,
            tol: &state::Tolerance<f64>,
            sum: &mut state::ErrorSum<f64>,
        ) {
            self.0.accumulate_error(&y0.0, &y1.0, tol, sum);
        }
    }
    let f = &mut |_t: f64, y: &Opaque| Opaque(-y.0);
    let err = Rodas4::new(1e-6, 1e-9)
        .solve(f, 0.0, &Opaque(Vector1::new(1.0)), 1.0, 0.0, &mut ())
        .unwrap_err();
    assert!(matches!(err, Error::NotPositive { name, .. } if name.contains("Jacobian")));
}

/// A simulation with a large gain (P = 10⁴·I on a damped oscillator) runs
/// through the joint state's components: RODAS4 at rtol 1e-9 against RK4 at
/// dt = 1e-4. θ̂ at every record agrees to 3e-6: RK4's own error there is
/// about 8e-7 (its records move by 1.2e-5 from dt = 2e-4, /15 for a 4th-order
/// method), and RODAS4 at rtol 1e-9 was measured 3.2e-7 from it (4.5e-5 at
/// 1e-7, 3.7e-6 at 1e-8: it converges to the same solution).
#[test]
fn rodas4_simulation_agrees_with_rk4_on_a_stiff_adaptation() {
    let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    let build = || {
        let id = SeriesParallel::builder(
            -2.0 * Matrix2::identity(),
            FullMatrix::<f64, 2, 1, 4>::new(b).unwrap(),
            Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
        )
        .p(1e4 * Matrix2::identity())
        .build()
        .unwrap();
        let u = PerChannel([SumOfSinusoids([
            Sinusoid::new(1.0, 1.0),
            Sinusoid::new(1.0, 3.0),
        ])]);
        Simulation::new(LinearPlant::new(a, b).unwrap(), u, id)
            .t_end(20.0)
            .record_every(0.1)
            .initial_plant_state(Vector2::new(1.0, 0.0))
    };
    let rk4 = build().dt(1e-4).run().unwrap();
    let stiff = build().solver(Rodas4::new(1e-9, 1e-11)).run().unwrap();
    assert_eq!(stiff.termination, Termination::Completed);
    assert_eq!(rk4.trajectory.len(), stiff.trajectory.len());
    let gap = rk4
        .trajectory
        .records
        .iter()
        .zip(&stiff.trajectory.records)
        .map(|(r, s)| {
            assert!((r.t - s.t).abs() < 1e-9);
            (r.theta_hat - s.theta_hat).amax()
        })
        .fold(0.0, f64::max);
    assert!(gap < 3e-6, "max |Δθ̂| {gap:.2e}");
    assert!(
        stiff.statistics.steps * 2 < rk4.statistics.steps,
        "{:?}",
        stiff.statistics
    );
}

/// A law with an internal state (least squares: the filters and Γ) shows
/// its components too, so RODAS4 integrates it: θ̂ and Γ at t = 20 against
/// DOPRI5 at rtol 1e-10 agree to 1e-6 (both tolerances far below it: a
/// component left out of the Jacobian would show as a first-order error).
#[test]
fn rodas4_integrates_a_law_with_internal_state() {
    use nalgebra::Matrix4;
    let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    let build = || {
        let ls = filtered::LeastSquares::new(Matrix4::identity() * 10.0, 1.0, 1.0).unwrap();
        let id = SeriesParallel::builder(
            -2.0 * Matrix2::identity(),
            FullMatrix::<f64, 2, 1, 4>::new(b).unwrap(),
            ls,
        )
        .build()
        .unwrap();
        let u = PerChannel([SumOfSinusoids([
            Sinusoid::new(1.0, 1.0),
            Sinusoid::new(1.0, 3.0),
        ])]);
        Simulation::new(LinearPlant::new(a, b).unwrap(), u, id).t_end(20.0)
    };
    let explicit = build().solver(Dopri5::new(1e-10, 1e-12)).run().unwrap();
    let stiff = build().solver(Rodas4::new(1e-9, 1e-11)).run().unwrap();
    assert_eq!(stiff.termination, Termination::Completed);
    let (e, s) = (explicit.identifier.state(), stiff.identifier.state());
    assert!(
        (e.theta_hat - s.theta_hat).amax() < 1e-6,
        "{:.2e}",
        (e.theta_hat - s.theta_hat).amax()
    );
    assert!(
        (e.law.gamma - s.law.gamma).amax() < 1e-6,
        "{:.2e}",
        (e.law.gamma - s.law.gamma).amax()
    );
}

/// The step guard (theory §7) leaves RODAS4 alone: it states no stability
/// radius, so a gain at which RK4's step is refused at t = 0 runs to the end.
#[test]
fn rodas4_is_not_refused_by_the_step_guard() {
    assert_eq!(
        Solver::<f64>::stability_radius(&Rodas4::<f64>::default()),
        None
    );
    let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    let build = || {
        let id = SeriesParallel::builder(
            -2.0 * Matrix2::identity(),
            FullMatrix::<f64, 2, 1, 4>::new(b).unwrap(),
            Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
        )
        .p(1e6 * Matrix2::identity())
        .build()
        .unwrap();
        let u = PerChannel([SumOfSinusoids([
            Sinusoid::new(1.0, 1.0),
            Sinusoid::new(1.0, 3.0),
        ])]);
        Simulation::new(LinearPlant::new(a, b).unwrap(), u, id)
            .t_end(2.0)
            .initial_plant_state(Vector2::new(1.0, 0.0))
    };
    assert!(matches!(
        build().dt(1e-2).run(),
        Err(Error::StepUnstable { .. })
    ));
    let stiff = build().solver(Rodas4::new(1e-6, 1e-9)).run().unwrap();
    assert_eq!(stiff.termination, Termination::Completed);
}
