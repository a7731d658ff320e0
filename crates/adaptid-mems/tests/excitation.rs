//! Persistence of excitation on the gyroscope (theory §5): one sinusoid on one
//! axis leaves the Gram matrix rank deficient and Ω̂ does not converge; the
//! paper's two frequencies make it full rank and Ω̂ converges.

use adaptid_core::monitor::{
    ExcitationEvent, ExcitationReport, ExcitationStatus, PersistenceObserver,
};
use adaptid_core::{
    AdaptationGain, Excitation, Lyapunov, Observer, Record, SeriesParallel, Simulation,
};
use adaptid_mems::{rates, GyroFullMatrix, Nondimensional, FULL_MATRIX_PARAMETERS, INPUTS, STATES};
use nalgebra::{Matrix4, SVector, Vector2, Vector4};

type Report = ExcitationReport<f64, FULL_MATRIX_PARAMETERS>;

const WINDOW: f64 = 10.0;
/// With P = 100·I the paper's input gives λ_min ≈ 39 and one sinusoid ≈ 1e-16:
/// any threshold in between separates them; 1e-2 sits far from both.
const ALPHA0: f64 = 1e-2;

struct Run {
    report: Report,
    status: ExcitationStatus,
    events: Vec<ExcitationEvent<f64>>,
    /// (t, Ω̂) every 0.01.
    omega: Vec<(f64, f64)>,
}

/// The paper's identifier (A_m = −20 I, P = 100 I, Â(0) = 0.9 A, law Ȧ̂ = Pεxᵀ)
/// under input `u` from plant state `x0` (and x̂(0) = x0), RK4 at dt = 1e-3 over [0, 60].
fn run(u: impl Excitation<f64, nalgebra::Const<INPUTS>>, x0: Vector4<f64>) -> Run {
    let gyro = Nondimensional::paper();
    let a = gyro.system_matrix();
    let identifier = SeriesParallel::builder(
        -20.0 * Matrix4::identity(),
        GyroFullMatrix::new(Nondimensional::input_matrix()).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
    )
    .p(100.0 * Matrix4::identity())
    .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
    .initial_state(x0)
    .build()
    .unwrap();
    let mut pe = PersistenceObserver::for_identifier(&identifier, WINDOW, ALPHA0).unwrap();
    let mut omega = Vec::new();
    let mut observe = |r: &Record<f64, STATES, INPUTS, FULL_MATRIX_PARAMETERS>| {
        pe.observe(r);
        omega.push((r.t, rates::omega_z(&GyroFullMatrix::decode(&r.theta_hat))));
    };
    Simulation::new(gyro.plant().unwrap(), u, identifier)
        .dt(1e-3)
        .t_end(60.0)
        .record_every(0.01)
        .initial_plant_state(x0)
        .run_observed(&mut observe)
        .unwrap();
    assert!(pe.fault().is_none());
    Run {
        report: pe.monitor().report().unwrap(),
        status: pe.status(),
        events: pe.events().to_vec(),
        omega,
    }
}

/// c = ∂Ω/∂θ for Ω̂ = (Â[1][3] − Â[3][1])/4.
fn omega_direction() -> SVector<f64, FULL_MATRIX_PARAMETERS> {
    let mut c = SVector::zeros();
    c[STATES + 3] = 0.25;
    c[3 * STATES + 1] = -0.25;
    c
}

fn omega_at(run: &Run, t: f64) -> f64 {
    run.omega
        .iter()
        .find(|(s, _)| (s - t).abs() < 1e-9)
        .unwrap()
        .1
}

#[test]
fn one_sinusoid_on_one_axis_is_rank_deficient_and_omega_stalls() {
    let gyro = Nondimensional::paper();
    let (a, b) = (gyro.system_matrix(), Nondimensional::input_matrix());
    // Start on the periodic orbit of u = (400 sin 2t, 0): x(0) = −2(A² + 4I)⁻¹B(400, 0).
    // From rest the lightly damped free modes would excite for hundreds of time units.
    let x0 = -2.0
        * (a * a + 4.0 * Matrix4::<f64>::identity())
            .try_inverse()
            .unwrap()
        * b
        * Vector2::new(400.0, 0.0);
    let r = run(|t: f64| Vector2::new(400.0 * (2.0 * t).sin(), 0.0), x0);

    // x(t) stays in the 2-dimensional span of Re X, Im X, so each of the four
    // row blocks of ΦᵀPΦ = P ⊗ xxᵀ has rank 2: 8 of 16. The null eigenvalues are
    // rounding (≈ 1e-16 against λ_max ≈ 290), the others ≥ 60.
    assert_eq!(r.report.rank(1e-9), 8);
    assert_eq!(r.report.poorly_excited(ALPHA0), 8);
    assert!(r.report.condition_number > 1e12);
    assert_eq!(r.status, ExcitationStatus::Deficient);
    assert!(
        matches!(r.events.as_slice(), [ExcitationEvent::Lost { time, .. }] if (time - WINDOW).abs() < 1e-9)
    );
    // Ω̂ reads Â[1][3], a y-column entry that the x-axis drive barely excites:
    // half of ∂Ω/∂θ lies in the unexcited subspace.
    let share = r.report.unexcited_share(&omega_direction(), ALPHA0);
    assert!((share - 0.5).abs() < 0.05, "share {share}");
    // The excited part has converged by t = 40; the rest never moves, so Ω̂
    // stalls about 23 % off (not slowly converging: it changes by < 1e-6 over 20).
    let (w40, w60) = (omega_at(&r, 40.0), omega_at(&r, 60.0));
    assert!(
        (w60 - gyro.omega_z).abs() > 0.15 * gyro.omega_z,
        "Ω̂ = {w60}"
    );
    assert!((w60 - w40).abs() < 1e-6, "Ω̂ moved from {w40} to {w60}");
}

#[test]
fn the_papers_two_frequencies_are_full_rank_and_omega_converges() {
    let gyro = Nondimensional::paper();
    let r = run(
        |t: f64| Vector2::new(400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin()),
        Vector4::zeros(),
    );
    // Two frequencies give x four independent components (theory §5, n/2 = 2).
    assert_eq!(r.report.rank(1e-9), 16);
    assert_eq!(r.report.poorly_excited(ALPHA0), 0);
    // λ_min ≈ 39 and condition ≈ 175 with this P; the bounds leave a factor 4.
    assert!(r.report.lambda_min > 10.0);
    assert!(r.report.condition_number < 1e3);
    assert_eq!(r.status, ExcitationStatus::Exciting);
    assert!(
        matches!(r.events.as_slice(), [ExcitationEvent::Regained { time, .. }] if (time - WINDOW).abs() < 1e-9)
    );
    assert_eq!(r.report.unexcited_share(&omega_direction(), ALPHA0), 0.0);
    // With P = 100 I Ω̂ settles near t ≈ 31 and converges exponentially after.
    let w60 = omega_at(&r, 60.0);
    assert!(
        (w60 - gyro.omega_z).abs() < 1e-3 * gyro.omega_z,
        "Ω̂ = {w60}"
    );
}
