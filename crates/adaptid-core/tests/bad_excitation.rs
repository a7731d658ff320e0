//! An excitation that returns an input the run cannot use (a NaN, or at
//! run-time sizes a vector of another length) fails the run at that time
//! with `Termination::InvalidInput` naming the fault: not a panic in a
//! product of mismatched sizes, nor a `Diverged` that blames the state.

use adaptid_core::sampled::SampledSimulation;
use adaptid_core::sim::InputFault;
use adaptid_core::*;
use nalgebra::{DMatrix, DVector, Dyn, Matrix2, Matrix2x1, Vector1, Vector2};

fn static_identifier() -> SeriesParallel<f64, FullMatrix<f64, 2, 1, 4>, Lyapunov<f64, 4>, 2, 1, 4> {
    let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0)).unwrap();
    let law = Lyapunov::new(AdaptationGain::scalar(10.0).unwrap());
    SeriesParallel::builder(-2.0 * Matrix2::identity(), par, law)
        .build()
        .unwrap()
}

fn plant() -> LinearPlant<f64, 2, 1> {
    LinearPlant::new(Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0)).unwrap()
}

/// u(t) = sin t, NaN from t = 2 on.
fn nan_from_two(t: f64) -> Vector1<f64> {
    Vector1::new(if t < 2.0 { t.sin() } else { f64::NAN })
}

#[test]
fn a_nan_input_is_named_by_every_solver_of_the_joint_run() {
    for adaptive in [false, true] {
        let sim = Simulation::new(plant(), nan_from_two, static_identifier())
            .dt(0.01)
            .t_end(5.0)
            .record_every(0.5);
        let out = if adaptive {
            sim.solver(Dopri5::new(1e-8, 1e-10)).run()
        } else {
            sim.run()
        }
        .unwrap();
        let Termination::InvalidInput { time, fault } = out.termination else {
            panic!("adaptive {adaptive}: {:?}", out.termination)
        };
        assert_eq!(fault, InputFault::NonFinite { index: 0 });
        // The first bad u is at t = 2 or within the step that reached it.
        assert!(
            (2.0..2.01 + 1e-9).contains(&time) || adaptive && time >= 2.0,
            "{time}"
        );
        // The records before it are kept, and finite.
        let before: Vec<_> = out
            .trajectory
            .records
            .iter()
            .filter(|r| r.t < 2.0)
            .collect();
        assert!(before.len() >= 4, "adaptive {adaptive}: {}", before.len());
        assert!(before
            .iter()
            .all(|r| r.theta_hat.iter().all(|v| v.is_finite())));
    }
}

#[test]
fn an_input_of_another_length_at_run_time_sizes_is_a_termination_not_a_panic() {
    // One input until t = 1, then two.
    let u = |t: f64| {
        if t < 1.0 {
            DVector::from_element(1, t.sin())
        } else {
            DVector::from_element(2, t.sin())
        }
    };
    let out = run_dyn(dyn_plant(), u, 3.0);
    let Termination::InvalidInput { time, fault } = out.termination else {
        panic!("{:?}", out.termination)
    };
    assert_eq!(
        fault,
        InputFault::Length {
            expected: 1,
            found: 2
        }
    );
    assert!((1.0..1.01 + 1e-9).contains(&time), "{time}");
}

#[test]
fn a_nan_input_of_a_sampled_run_is_its_termination_and_its_fault() {
    let noise = |_k: usize, _t: f64| Vector2::new(0.0, 0.0);
    let out = SampledSimulation::new(plant(), nan_from_two, static_identifier())
        .noise(noise)
        .dt(0.01)
        .t_end(5.0)
        .run()
        .unwrap();
    let Termination::InvalidInput { time, fault } = out.termination else {
        panic!("{:?}", out.termination)
    };
    assert_eq!(fault, InputFault::NonFinite { index: 0 });
    assert!((2.0..2.01 + 1e-9).contains(&time), "{time}");
    assert!(
        matches!(out.fault, Some(Error::NonFinite { index: 0, name }) if name.contains("excitation")),
        "{:?}",
        out.fault
    );
    // Everything up to the sample before t = 2 was identified.
    assert!(
        out.final_time < 2.0 && out.final_time > 1.98,
        "{}",
        out.final_time
    );
}

/// The parameterisation and the law at run-time sizes.
type DynPar = adaptid_core::param::FullMatrix<f64, Dyn, Dyn, Dyn>;
type DynLaw = adaptid_core::law::Lyapunov<f64, Dyn>;

/// The identifier at run-time sizes.
type DynIdentifier = adaptid_core::identifier::SeriesParallel<f64, DynPar, DynLaw, Dyn, Dyn, Dyn>;

/// The Dyn oscillator's identifier (n = 2, m = 1).
fn dyn_identifier() -> DynIdentifier {
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let par = DynPar::new(b).unwrap();
    let law = DynLaw::new(adaptid_core::law::AdaptationGain::<f64, Dyn>::scalar(10.0).unwrap());
    adaptid_core::identifier::SeriesParallel::builder(-2.0 * DMatrix::identity(2, 2), par, law)
        .build()
        .unwrap()
}

/// The outcome of a run of `DynIdentifier`.
type DynOutcome = adaptid_core::sim::Outcome<f64, DynPar, DynLaw, Dyn, Dyn, Dyn>;

/// The oscillator as a plant at run-time sizes.
fn dyn_plant() -> adaptid_core::plant::LinearPlant<f64, Dyn, Dyn> {
    adaptid_core::plant::LinearPlant::<f64, Dyn, Dyn>::new(
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.4]),
        DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
    )
    .unwrap()
}

/// RK4 at dt = 0.01 over [0, `t_end`] from x(0) = 0, with `dyn_identifier`.
fn run_dyn<Pl, Ex>(plant: Pl, u: Ex, t_end: f64) -> DynOutcome
where
    Pl: adaptid_core::Plant<f64, Dyn, Dyn>,
    Ex: Excitation<f64, Dyn>,
{
    adaptid_core::sim::Simulation::new(plant, u, dyn_identifier())
        .dt(0.01)
        .t_end(t_end)
        .initial_plant_state(DVector::zeros(2))
        .run()
        .unwrap()
}

#[test]
fn a_plant_rate_of_another_length_is_a_termination_not_a_silent_run() {
    // ẋ of length 2 until t = 0.5, then of length 1: its entries were
    // paired with the state's as far as they went, and the run "completed".
    let plant = |t: f64, x: &DVector<f64>, u: &DVector<f64>| {
        if t < 0.5 {
            DVector::from_column_slice(&[x[1], -4.0 * x[0] - 0.4 * x[1] + u[0]])
        } else {
            DVector::from_element(1, 1.0)
        }
    };
    let out = run_dyn(plant, |t: f64| DVector::from_element(1, t.sin()), 1.0);
    let Termination::InvalidPlantRate {
        time,
        expected,
        found,
    } = out.termination
    else {
        panic!("{:?}", out.termination)
    };
    assert_eq!((expected, found), (2, 1));
    assert!((0.5..0.51 + 1e-9).contains(&time), "{time}");
}

#[test]
fn an_input_of_another_length_with_every_step_recorded_is_a_termination() {
    // The same fault as above on the path that records at every step.
    let u = |t: f64| DVector::from_element(if t < 0.5 { 1 } else { 2 }, t.sin());
    let out = run_dyn(dyn_plant(), u, 1.0);
    assert!(
        matches!(
            out.termination,
            Termination::InvalidInput {
                fault: InputFault::Length {
                    expected: 1,
                    found: 2
                },
                ..
            }
        ),
        "{:?}",
        out.termination
    );
}

#[test]
fn a_step_or_record_interval_beyond_any_grid_is_refused_not_one_step() {
    // dt = 1e-308 over 2 s: t_end / dt overflows, and the grid once had
    // one step of 2 s, "completed" with whatever that step made.
    let too_fine = Simulation::new(plant(), |t: f64| Vector1::new(t.sin()), static_identifier())
        .dt(1e-308)
        .t_end(2.0)
        .run();
    assert!(
        matches!(too_fine, Err(Error::OutOfRange { upper, .. }) if upper == 1e12),
        "{too_fine:?}"
    );
    // 10¹³ steps of a run of 10¹³ s: refused before it starts.
    let too_long = Simulation::new(plant(), |t: f64| Vector1::new(t.sin()), static_identifier())
        .dt(1.0)
        .t_end(1e13)
        .run();
    assert!(
        matches!(too_long, Err(Error::OutOfRange { .. })),
        "{too_long:?}"
    );
    // A record every 1e-320 of an adaptive run: refused, where it hung.
    let records = Simulation::new(plant(), |t: f64| Vector1::new(t.sin()), static_identifier())
        .solver(Dopri5::new(1e-6, 1e-9))
        .t_end(1.0)
        .record_every(1e-320)
        .run();
    assert!(
        matches!(records, Err(Error::OutOfRange { .. })),
        "{records:?}"
    );
    // The same sampled: refused too.
    let sampled = SampledSimulation::new(plant(), nan_from_two, static_identifier())
        .noise(|_k: usize, _t: f64| Vector2::zeros())
        .dt(1e-308)
        .t_end(2.0)
        .run();
    assert!(
        matches!(sampled, Err(Error::OutOfRange { .. })),
        "{sampled:?}"
    );
}

#[test]
fn a_bad_input_the_adaptive_solver_stepped_around_is_not_blamed_for_a_later_failure() {
    // u is NaN at one evaluation only (the 100th): Dopri5 rejects that
    // attempt and goes on; the run later ends on the estimate bound, and
    // says so, not that the input was bad.
    let calls = std::cell::Cell::new(0usize);
    let u = |t: f64| {
        calls.set(calls.get() + 1);
        Vector1::new(if calls.get() == 100 {
            f64::NAN
        } else {
            2.0 * (t.sin() + (3.0 * t).sin())
        })
    };
    let out = Simulation::new(plant(), u, static_identifier())
        .solver(Dopri5::new(1e-8, 1e-10))
        .t_end(50.0)
        .record_every(0.5)
        .bound_estimate(3.0)
        .run()
        .unwrap();
    assert!(calls.get() > 100);
    assert!(
        matches!(out.termination, Termination::BoundExceeded { .. }),
        "{:?}",
        out.termination
    );
}
