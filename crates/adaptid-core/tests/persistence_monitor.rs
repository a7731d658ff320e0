//! The persistence-of-excitation monitor inside a simulation: excitation that
//! stops is flagged, and the flag carries the λ_min that failed.

use adaptid_core::monitor::{ExcitationEvent, ExcitationStatus, PersistenceObserver};
use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Vector1};

/// ẍ + 0.4ẋ + 4x = u with A unknown (θ = vec A, P = 4): one frequency is
/// sufficiently rich for n = 2 (theory §5).
fn setup() -> (
    LinearPlant<f64, 2, 1>,
    SeriesParallel<f64, FullMatrix<f64, 2, 1, 4>, Lyapunov<f64, 4>, 2, 1, 4>,
) {
    let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    let id = SeriesParallel::builder(
        -2.0 * Matrix2::identity(),
        FullMatrix::new(b).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(20.0).unwrap()),
    )
    .build()
    .unwrap();
    (LinearPlant::new(a, b).unwrap(), id)
}

#[test]
fn excitation_that_stops_is_flagged_after_the_window() {
    let (plant, id) = setup();
    let (window, alpha0) = (5.0, 1e-3);
    let mut pe = PersistenceObserver::for_identifier(&id, window, alpha0).unwrap();
    // 2 sin t until t = 40, then nothing: x decays like e^{−0.2t}, |x|² like e^{−0.4t}.
    let u = |t: f64| Vector1::new(if t < 40.0 { 2.0 * t.sin() } else { 0.0 });
    Simulation::new(plant, u, id)
        .dt(1e-2)
        .t_end(80.0)
        .record_every(0.1)
        .run_observed(&mut pe)
        .unwrap();
    assert_eq!(pe.status(), ExcitationStatus::Deficient);
    let events = pe.events();
    assert_eq!(events.len(), 2, "{events:?}");
    // Exciting as soon as the warm-up ends: the level of the steady oscillation
    // is ~0.05·P-weight ≫ α₀ (P = I/4 from Q = I).
    assert!(
        matches!(events[0], ExcitationEvent::Regained { time, lambda_min }
        if (time - window).abs() < 1e-9 && lambda_min > 10.0 * alpha0)
    );
    // Lost some time after the input stops: |x|² decays at rate 0.4, faster than
    // the window forgets (1/T₀ = 0.2), so the level falls like e^{−0.2(t−40)}
    // from ≈ 0.054 (x ≈ 0.66 sin, P = I/4) to α₀ in ln(54)/0.2 ≈ 20 units.
    match events[1] {
        ExcitationEvent::Lost { time, lambda_min } => {
            assert!(time > 55.0 && time < 70.0, "lost at {time}");
            assert!(lambda_min < alpha0);
        }
        other => panic!("expected a loss, got {other:?}"),
    }
    let report = pe.monitor().report().unwrap();
    assert!(report.lambda_min < alpha0 && report.poorly_excited(alpha0) >= 1);
    assert!(pe.fault().is_none());
}

#[test]
fn the_observer_keeps_samples_before_a_bad_record() {
    let (_, id) = setup();
    let mut pe = PersistenceObserver::for_identifier(&id, 1.0, 1e-3).unwrap();
    let record = |t: f64, x0: f64| Record {
        t,
        x: nalgebra::Vector2::new(x0, 1.0),
        x_hat: nalgebra::Vector2::zeros(),
        u: Vector1::zeros(),
        theta_hat: nalgebra::Vector4::zeros(),
        lyapunov: None,
    };
    pe.observe(&record(0.0, 1.0));
    pe.observe(&record(0.5, 1.0));
    let before = pe.monitor().clone();
    pe.observe(&record(0.25, 1.0)); // back in time
    pe.observe(&record(0.75, f64::NAN));
    assert_eq!(pe.monitor(), &before);
    assert!(matches!(pe.fault(), Some(Error::NotPositive { .. })));
    assert!(PersistenceObserver::for_identifier(&id, 1.0, 0.0).is_err());
}
