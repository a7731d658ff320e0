//! A mass–spring–damper m ẍ + c ẋ + k x = b u with unknown stiffness k, damping
//! c and actuator gain b: A and B are both identified.
//!
//! With state (x, ẋ) the plant is ẋ = A x + B u with
//! A = [0 1; −k/m −c/m] and B = [0; b/m]. From position and velocity alone only
//! the ratios k/m, c/m, b/m can be known (scaling m, c, k, b together changes
//! nothing measurable); with the mass weighed, k, c and b follow.
//!
//! Two parameterisations, both with the unnormalised Lyapunov law
//! θ̂̇ = Γ Φᵀ P ε (theory §2) and the same A_m, Q and input:
//! - the physical [`Affine`] form θ = (k/m, c/m, b/m), the kinematic row known;
//! - [`FullAB`], all six entries of A and B unknown (the kinematic row too).
//!
//! ```sh
//! cargo run --release --example mass_spring_damper
//! cargo run --release --example mass_spring_damper -- --quick
//! ```

use adaptid::nalgebra::{Matrix2, Matrix2x1, Vector3, Vector6};
use adaptid::{
    AdaptationGain, Affine, FullAB, LinearPlant, Lyapunov, PerChannel, SeriesParallel, Simulation,
    Sinusoid, SumOfSinusoids,
};

/// The true system, SI units.
const MASS: f64 = 2.0; // kg, known (weighed)
const STIFFNESS: f64 = 50.0; // N/m
const DAMPING: f64 = 0.8; // N·s/m
const GAIN: f64 = 1.5; // N/V, actuator force per volt
const GAMMA: f64 = 1e4;

/// What the example prints and checks.
#[derive(Debug, Clone, Copy)]
pub struct Figures {
    /// (k/m, c/m, b/m) estimated with the physical parameterisation.
    pub physical: Vector3<f64>,
    /// (vec A, vec B) estimated with every entry unknown.
    pub full: Vector6<f64>,
    /// The true (k/m, c/m, b/m).
    pub truth: Vector3<f64>,
    /// The horizon.
    pub t_end: f64,
}

/// Largest relative error of (k/m, c/m, b/m) in `estimate`.
pub fn worst_relative_error(estimate: &Vector3<f64>, truth: &Vector3<f64>) -> f64 {
    (estimate - truth).component_div(truth).amax()
}

/// (k/m, c/m, b/m) read out of a FullAB estimate.
pub fn ratios_from_full(full: &Vector6<f64>) -> Vector3<f64> {
    // θ = (A₀₀, A₀₁, A₁₀, A₁₁, B₀, B₁): A₁₀ = −k/m, A₁₁ = −c/m, B₁ = b/m.
    Vector3::new(-full[2], -full[3], full[5])
}

/// Runs both identifications over T = 100 s (`quick`: 30 s).
pub fn run(quick: bool) -> Result<Figures, adaptid::Error> {
    let truth = Vector3::new(STIFFNESS / MASS, DAMPING / MASS, GAIN / MASS);
    let a = Matrix2::new(0.0, 1.0, -truth[0], -truth[1]);
    let b = Matrix2x1::new(0.0, truth[2]);
    // Two frequencies, below and above the resonance √(k/m) = 5 rad/s: the two
    // that a regressor of (x, ẋ, u) needs (theory §5, with b unknown), placed
    // so that the response at each is large and the three directions
    // separate quickly.
    let u = PerChannel([SumOfSinusoids([
        Sinusoid::new(2.0, 1.5),
        Sinusoid::new(2.0, 7.0),
    ])]);
    let t_end = if quick { 30.0 } else { 100.0 };
    // A_m = −5 I (the speed of the resonance), Q = I, so P = I/10. The states
    // are small (RMS x ≈ 0.06 m, ẋ ≈ 0.3 m/s), so Γ is large: the adaptation
    // of k/m goes as γ·p·x². The ε–θ̃ loop then oscillates at about
    // √(γp)·|Φ| ≈ √(10⁴·0.1·4) ≈ 60 s⁻¹ (u dominates |Φ|), far inside RK4's
    // limit of 2.8/dt at dt = 1 ms.
    let a_m = -5.0 * Matrix2::identity();

    // θ = (k/m, c/m, b/m): A = A₀ + θ₀A_k + θ₁A_c, B = θ₂B_b.
    let physical = Affine::new(
        Matrix2::new(0.0, 1.0, 0.0, 0.0),
        Matrix2x1::zeros(),
        [
            Matrix2::new(0.0, 0.0, -1.0, 0.0),
            Matrix2::new(0.0, 0.0, 0.0, -1.0),
            Matrix2::zeros(),
        ],
        [
            Matrix2x1::zeros(),
            Matrix2x1::zeros(),
            Matrix2x1::new(0.0, 1.0),
        ],
    )?;
    // Starting guesses: half the stiffness, twice the damping, the datasheet gain.
    let start = Vector3::new(0.5 * truth[0], 2.0 * truth[1], 1.0 / MASS);
    let id = SeriesParallel::builder(a_m, physical, Lyapunov::new(AdaptationGain::scalar(GAMMA)?))
        .initial_estimate(start)
        .build()?;
    let out = Simulation::new(LinearPlant::new(a, b)?, u, id)
        .dt(1e-3)
        .t_end(t_end)
        // Only the end state is used: one record a second, not one a step.
        .record_every(1.0)
        .run()?;
    let physical = *out.identifier.estimate();

    let id = SeriesParallel::builder(
        a_m,
        FullAB::<f64, 2, 1, 6>::new(),
        Lyapunov::new(AdaptationGain::scalar(GAMMA)?),
    )
    // Nothing known: Â(0) = 0, B̂(0) = 0.
    .build()?;
    let out = Simulation::new(LinearPlant::new(a, b)?, u, id)
        .dt(1e-3)
        .t_end(t_end)
        // Only the end state is used: one record a second, not one a step.
        .record_every(1.0)
        .run()?;
    let full = *out.identifier.estimate();
    let figures = Figures {
        physical,
        full,
        truth,
        t_end,
    };
    print(&figures);
    Ok(figures)
}

fn print(f: &Figures) {
    let from_full = ratios_from_full(&f.full);
    println!(
        "mass-spring-damper, m = {MASS} kg, T = {} s, dt = 1 ms",
        f.t_end
    );
    println!(
        "{:<10} {:>10} {:>14} {:>14}",
        "", "true", "Affine (3)", "FullAB (6)"
    );
    for (i, name) in ["k/m", "c/m", "b/m"].iter().enumerate() {
        println!(
            "{name:<10} {:>10.5} {:>14.7} {:>14.7}",
            f.truth[i], f.physical[i], from_full[i]
        );
    }
    println!(
        "FullAB kinematic row (true 0, 1; B₀ true 0): {:.2e}, {:.6}; {:.2e}",
        f.full[0], f.full[1], f.full[4]
    );
    println!(
        "with m = {MASS} kg: k = {:.4} N/m (true {STIFFNESS}), c = {:.4} N·s/m (true {DAMPING}), b = {:.4} N/V (true {GAIN})",
        MASS * f.physical[0],
        MASS * f.physical[1],
        MASS * f.physical[2]
    );
    println!(
        "worst relative error: Affine {:.2e}, FullAB {:.2e}",
        worst_relative_error(&f.physical, &f.truth),
        worst_relative_error(&from_full, &f.truth)
    );
}

/// The claims the example makes, checked on its own figures.
pub fn check(f: &Figures) -> Result<(), String> {
    // Noise-free, the estimates converge exponentially (the input is
    // sufficiently rich): measured 3.6e-2 after 30 s and 4.2e-7 after 100 s
    // (docs/examples.md); the bounds leave a margin of about 3 and 24.
    let bound = if f.t_end < 100.0 { 1e-1 } else { 1e-5 };
    for (name, est) in [
        ("Affine", f.physical),
        ("FullAB", ratios_from_full(&f.full)),
    ] {
        let e = worst_relative_error(&est, &f.truth);
        if e > bound {
            return Err(format!("{name}: worst relative error {e:e} > {bound:e}"));
        }
    }
    Ok(())
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let quick = std::env::args().any(|a| a == "--quick");
    check(&run(quick)?)?;
    Ok(())
}
