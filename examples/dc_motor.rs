//! A permanent-magnet DC motor with its electrical and mechanical states:
//!
//! L di/dt = −R i − K ω + v,   J dω/dt = K i − b ω,
//!
//! current i (A), speed ω (rad/s), terminal voltage v (V). With x = (i, ω),
//! A = [−R/L −K/L; K/J −b/J], B = [1/L; 0], and the five unknowns
//! θ = (R/L, K/L, K/J, b/J, 1/L) enter affinely ([`Affine`]). From θ̂ the
//! physical constants follow: L = 1/θ₅, R = θ₁L, K = θ₂L, J = K/θ₃, b = θ₄J.
//!
//! The law is least squares on the filtered model (theory §3): the current
//! and the speed differ by a factor of ten in size and the five regressors by
//! more, and least squares' covariance scales each direction by itself,
//! where a scalar Γ of the Lyapunov law would adapt the speed rows a hundred
//! times faster than the current rows.
//!
//! ```sh
//! cargo run --release --example dc_motor
//! cargo run --release --example dc_motor -- --quick
//! ```

use adaptid::filtered::LeastSquares;
use adaptid::nalgebra::{Matrix2, Matrix2x1, SMatrix, SVector};
use adaptid::{
    Affine, LinearPlant, PerChannel, SeriesParallel, Simulation, Sinusoid, SumOfSinusoids,
};

type Theta = SVector<f64, 5>;

/// The motor's constants, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motor {
    /// Armature resistance R (Ω).
    pub r: f64,
    /// Armature inductance L (H).
    pub l: f64,
    /// Torque and back-EMF constant K (N·m/A = V·s/rad).
    pub k: f64,
    /// Rotor and load inertia J (kg·m²).
    pub j: f64,
    /// Viscous friction b (N·m·s/rad).
    pub b: f64,
}

impl Motor {
    /// θ = (R/L, K/L, K/J, b/J, 1/L).
    pub fn theta(&self) -> Theta {
        Theta::from([
            self.r / self.l,
            self.k / self.l,
            self.k / self.j,
            self.b / self.j,
            1.0 / self.l,
        ])
    }

    /// The constants from θ (any estimate θ̂).
    pub fn from_theta(t: &Theta) -> Self {
        let l = 1.0 / t[4];
        let k = t[1] * l;
        let j = k / t[2];
        Self {
            r: t[0] * l,
            l,
            k,
            j,
            b: t[3] * j,
        }
    }
}

/// What the example prints and checks.
#[derive(Debug, Clone, Copy)]
pub struct Figures {
    /// The true motor.
    pub truth: Motor,
    /// The motor read from θ̂(T).
    pub estimate: Motor,
    /// θ̂(T).
    pub theta_hat: Theta,
    /// The horizon (s).
    pub t_end: f64,
}

/// Largest relative error over θ.
pub fn worst_relative_error(f: &Figures) -> f64 {
    let theta = f.truth.theta();
    (f.theta_hat - theta).component_div(&theta).amax()
}

/// Runs the identification over T = 10 s (`quick`: 2 s).
pub fn run(quick: bool) -> Result<Figures, adaptid::Error> {
    // A small 12 V motor: electrical time constant L/R ≈ 17 ms, mechanical
    // J·R/K² ≈ 0.7 s, no-load speed K·V/(K² + R·b) ≈ 86 rad/s at 12 V.
    let truth = Motor {
        r: 1.2,
        l: 0.02,
        k: 0.06,
        j: 2e-3,
        b: 4e-3,
    };
    let theta = truth.theta();
    let a = Matrix2::new(-theta[0], -theta[1], theta[2], -theta[3]);
    let b = Matrix2x1::new(theta[4], 0.0);
    let dir = |r: usize, c: usize, v: f64| {
        let mut m = Matrix2::zeros();
        m[(r, c)] = v;
        m
    };
    let parameterisation = Affine::new(
        Matrix2::zeros(),
        Matrix2x1::zeros(),
        [
            dir(0, 0, -1.0), // R/L
            dir(0, 1, -1.0), // K/L
            dir(1, 0, 1.0),  // K/J
            dir(1, 1, -1.0), // b/J
            Matrix2::zeros(),
        ],
        [
            Matrix2x1::zeros(),
            Matrix2x1::zeros(),
            Matrix2x1::zeros(),
            Matrix2x1::zeros(),
            Matrix2x1::new(1.0, 0.0), // 1/L
        ],
    )?;
    // A datasheet guess, 17–50 % off on every constant.
    let guess = Motor {
        r: 1.0,
        l: 0.025,
        k: 0.05,
        j: 3e-3,
        b: 2e-3,
    };
    // Least squares with Γ₀ = 10⁴·diag(θ₀²): a relative prior uncertainty the
    // same for each constant, whatever its size (docs/laws.md). Filter pole
    // λ = 20 s⁻¹ between the mechanical and electrical poles; α = 10⁻² divides
    // the update by m² = 1 + α|Φ_f|², so that the large speed signal does not
    // make the adaptation stiff.
    let theta0 = guess.theta();
    let gamma0 = SMatrix::<f64, 5, 5>::from_diagonal(&theta0.component_mul(&theta0)) * 1e4;
    let law = LeastSquares::new(gamma0, 20.0, 1e-2)?;
    // A_m is unused by the filtered laws (they do not use ε); it must be Hurwitz.
    let identifier = SeriesParallel::builder(-50.0 * Matrix2::identity(), parameterisation, law)
        .initial_estimate(theta0)
        .build()?;
    // 6 V at 1 rad/s (the speed follows) and 6 V at 40 rad/s (the current
    // follows, the speed barely): the two time scales are both excited.
    let v = PerChannel([SumOfSinusoids([
        Sinusoid::new(6.0, 1.0),
        Sinusoid::new(6.0, 40.0),
    ])]);
    let t_end = if quick { 2.0 } else { 10.0 };
    let out = Simulation::new(LinearPlant::new(a, b)?, v, identifier)
        .dt(1e-4)
        .t_end(t_end)
        // Only the end state is used: one record a second, not one a step.
        .record_every(1.0)
        .run()?;
    let theta_hat = *out.identifier.estimate();
    let figures = Figures {
        truth,
        estimate: Motor::from_theta(&theta_hat),
        theta_hat,
        t_end,
    };
    print(&figures);
    Ok(figures)
}

fn print(f: &Figures) {
    println!("DC motor, least squares, T = {} s, dt = 0.1 ms", f.t_end);
    let theta = f.truth.theta();
    println!(
        "{:<6} {:>12} {:>14} {:>11}",
        "θ", "true", "estimate", "rel. error"
    );
    for (i, name) in ["R/L", "K/L", "K/J", "b/J", "1/L"].iter().enumerate() {
        println!(
            "{name:<6} {:>12.5} {:>14.7} {:>11.2e}",
            theta[i],
            f.theta_hat[i],
            (f.theta_hat[i] - theta[i]) / theta[i]
        );
    }
    let (t, e) = (f.truth, f.estimate);
    println!(
        "R = {:.5} Ω (true {}), L = {:.6} H (true {}), K = {:.6} N·m/A (true {}), J = {:.4e} kg·m² (true {:e}), b = {:.4e} N·m·s (true {:e})",
        e.r, t.r, e.l, t.l, e.k, t.k, e.j, t.j, e.b, t.b
    );
    println!("worst relative error of θ̂: {:.2e}", worst_relative_error(f));
}

/// The claims the example makes, checked on its own figures.
pub fn check(f: &Figures) -> Result<(), String> {
    // Measured 1.8e-4 after 2 s and 2.1e-5 after 10 s (pure least squares
    // converges like 1/t); the bounds leave a margin of ten.
    let bound = if f.t_end < 10.0 { 2e-3 } else { 2e-4 };
    let e = worst_relative_error(f);
    if e > bound {
        return Err(format!("worst relative error {e:e} > {bound:e}"));
    }
    Ok(())
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let quick = std::env::args().any(|a| a == "--quick");
    check(&run(quick)?)?;
    Ok(())
}
