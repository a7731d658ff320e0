//! Persistence of excitation on the gyroscope (theory §5).
//!
//! One sinusoid on one axis leaves half of the directions of θ = vec A
//! unexcited: the Gram matrix of ΦᵀPΦ has rank 8 of 16 and Ω̂ stalls away from
//! Ω. The paper's two frequencies, u = (400 sin 2t, 400 sin 10t), excite all 16
//! directions and Ω̂ converges. Setup of the paper (A_m = −20 I, P = 100 I,
//! Â(0) = 0.9 A), RK4 at dt = 1e-3 over T = 60.
//!
//! ```sh
//! cargo run --release -p adaptid-mems --example excitation_monitor
//! ```

use adaptid_core::monitor::PersistenceObserver;
use adaptid_core::{
    AdaptationGain, Error, Excitation, Lyapunov, Observer, Record, SeriesParallel, Simulation,
};
use adaptid_mems::{rates, GyroFullMatrix, Nondimensional, FULL_MATRIX_PARAMETERS, INPUTS, STATES};
use nalgebra::{Matrix4, SVector, Vector2, Vector4};

/// The PE window T₀: several periods of the slowest input (π at ω = 2).
const WINDOW: f64 = 10.0;
/// The threshold α₀ on the level of ΦᵀPΦ; with P = 100·I the paper's input
/// reaches λ_min ≈ 39, the single sinusoid ≈ 1e-16.
const ALPHA0: f64 = 1e-2;

fn main() -> Result<(), Error> {
    let gyro = Nondimensional::paper();
    let (a, b) = (gyro.system_matrix(), Nondimensional::input_matrix());
    // The single sinusoid starts on its periodic orbit x(t) = Im(X e^{2it}),
    // X = (2iI − A)⁻¹B(400, 0), so x(0) = Im X = −2(A² + 4I)⁻¹B(400, 0): from
    // rest, the lightly damped free modes (time constant ≈ 200) would excite
    // the plant for hundreds of time units.
    let x0 = -2.0
        * (a * a + 4.0 * Matrix4::<f64>::identity())
            .try_inverse()
            .expect("A² + 4I is invertible: A has no eigenvalue ±2i")
        * b
        * Vector2::new(400.0, 0.0);
    let one_sine = |t: f64| Vector2::new(400.0 * (2.0 * t).sin(), 0.0);
    run(
        "one sinusoid, u = (400 sin 2t, 0), on its periodic orbit",
        one_sine,
        x0,
    )?;
    let paper = |t: f64| Vector2::new(400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin());
    run(
        "the paper's u = (400 sin 2t, 400 sin 10t), from rest",
        paper,
        Vector4::zeros(),
    )
}

fn run(
    label: &str,
    u: impl Excitation<f64, nalgebra::Const<INPUTS>>,
    x0: Vector4<f64>,
) -> Result<(), Error> {
    let gyro = Nondimensional::paper();
    let a = gyro.system_matrix();
    let identifier = SeriesParallel::builder(
        -20.0 * Matrix4::identity(),
        GyroFullMatrix::new(Nondimensional::input_matrix())?,
        Lyapunov::new(AdaptationGain::scalar(1.0)?),
    )
    .p(100.0 * Matrix4::identity())
    .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
    .initial_state(x0)
    .build()?;
    let mut pe = PersistenceObserver::for_identifier(&identifier, WINDOW, ALPHA0)?;
    let mut omega = Vec::new();
    let mut observe = |r: &Record<f64, STATES, INPUTS, FULL_MATRIX_PARAMETERS>| {
        pe.observe(r);
        omega.push((r.t, rates::omega_z(&GyroFullMatrix::decode(&r.theta_hat))));
    };
    Simulation::new(gyro.plant()?, u, identifier)
        .dt(1e-3)
        .t_end(60.0)
        .record_every(0.01)
        .initial_plant_state(x0)
        .run_observed(&mut observe)?;

    println!("{label}");
    let report = pe.monitor().report().expect("the run covered [0, 60]");
    let values: Vec<String> = report
        .eigenvalues
        .iter()
        .map(|l| format!("{l:.2e}"))
        .collect();
    println!("  eigenvalues of L = G/W: {}", values.join(" "));
    println!(
        "  rank {} of 16, λ_min {:.3e}, condition number {:.3e}, status {:?}",
        report.rank(1e-9),
        report.lambda_min,
        report.condition_number,
        pe.status()
    );
    println!("  events: {:?}", pe.events());
    let loadings = report.loadings(ALPHA0);
    println!("  share of each Â[i][j] in the poorly excited subspace (rows i, columns j):");
    for i in 0..STATES {
        let row: Vec<String> = (0..STATES)
            .map(|j| format!("{:5.2}", loadings[i * STATES + j]))
            .collect();
        println!("    {}", row.join(" "));
    }
    println!(
        "  share of ∂Ω/∂θ in the poorly excited subspace: {:.3}",
        report.unexcited_share(&omega_direction(), ALPHA0)
    );
    for (t, w) in omega.iter().step_by(1000) {
        println!("    t = {t:4.0}  Ω̂ = {w:.6}");
    }
    println!();
    Ok(())
}

/// c = ∂Ω/∂θ for Ω̂ = (Â[1][3] − Â[3][1])/4 (theory §1).
fn omega_direction() -> SVector<f64, FULL_MATRIX_PARAMETERS> {
    let mut c = SVector::zeros();
    c[STATES + 3] = 0.25;
    c[3 * STATES + 1] = -0.25;
    c
}
