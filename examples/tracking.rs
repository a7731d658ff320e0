//! Tracking a slowly varying parameter: a spring whose stiffness drifts with
//! temperature, k(t) = k₀(1 + 0.2 sin 0.05t) (a 126 s cycle), in the
//! mass–spring–damper m ẍ + c ẋ + k(t) x = b u, θ = (k/m, c/m, b/m).
//!
//! An estimator that converges and then stops adapting (pure least squares,
//! whose covariance shrinks like 1/t) cannot follow k(t). Two that keep
//! adapting, each with the safeguard its form needs (theory §3, §4):
//! - least squares with bounded forgetting: Γ̇ = −ΓΦ_fᵀΦ_fΓ/m² + βΓ while
//!   tr Γ < R₀, so old data are discounted at the rate β and the gain stays
//!   bounded;
//! - the Lyapunov law with σ-modification (leakage): θ̂̇ = Γ(ΦᵀPε − σθ̂),
//!   which keeps its gain and trades a small bias, of order σ/(p·|Φ|²), for
//!   bounded estimates under any bounded disturbance.
//!
//! The leakage is not what makes the Lyapunov law track (its constant gain
//! does), and it costs a bias: the σ-modified law is run with two leakages, to
//! show the bias growing with σ; pure least squares (no forgetting) and the plain Lyapunov law are run
//! on the same data for reference. Prints the RMS of (k̂ − k)/k over the
//! second half of the run for each.
//!
//! ```sh
//! cargo run --release --example tracking
//! cargo run --release --example tracking -- --quick
//! ```

use adaptid::filtered::{Forgetting, LeastSquares};
use adaptid::nalgebra::{Matrix2, Matrix2x1, Matrix3, Vector1, Vector2, Vector3};
use adaptid::{
    AdaptationGain, AdaptiveLaw, Affine, FixedSigma, Lyapunov, Modified, PerChannel,
    SeriesParallel, Simulation, Sinusoid, SumOfSinusoids,
};

const MASS: f64 = 2.0; // kg
const K0: f64 = 50.0; // N/m, mean stiffness
const DAMPING: f64 = 0.8; // N·s/m
const GAIN: f64 = 1.5; // N/V

/// The stiffness at time t (N/m).
pub fn stiffness(t: f64) -> f64 {
    K0 * (1.0 + 0.2 * (0.05 * t).sin())
}

/// The RMS relative tracking error of each estimator.
#[derive(Debug, Clone, Copy)]
pub struct Figures {
    /// Least squares with forgetting.
    pub forgetting: f64,
    /// The Lyapunov law with σ-modification, for each σ of [`SIGMAS`].
    pub sigma: [f64; 2],
    /// Pure least squares (reference: cannot track).
    pub pure_ls: f64,
    /// The plain Lyapunov law (reference: no leakage).
    pub lyapunov: f64,
    /// The horizon (s).
    pub t_end: f64,
}

/// The leakages tried: the bias σ costs grows with it.
pub const SIGMAS: [f64; 2] = [1e-8, 1e-7];

/// The forgetting rate β (s⁻¹).
pub const BETA: f64 = 2.0;

/// θ = (k/m, c/m, b/m) with the kinematic row known.
fn parameterisation() -> Result<Affine<f64, 2, 1, 3>, adaptid::Error> {
    Affine::new(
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
    )
}

/// RMS of (k̂ − k)/k over the second half of [0, T] for one law.
fn tracking_error<L>(law: L, t_end: f64) -> Result<f64, adaptid::Error>
where
    L: AdaptiveLaw<f64, nalgebra::Const<2>, nalgebra::Const<1>, nalgebra::Const<3>>,
{
    let plant = |t: f64, x: &Vector2<f64>, u: &Vector1<f64>| {
        Vector2::new(
            x[1],
            (-stiffness(t) * x[0] - DAMPING * x[1] + GAIN * u[0]) / MASS,
        )
    };
    // The input of the mass_spring_damper example.
    let u = PerChannel([SumOfSinusoids([
        Sinusoid::new(2.0, 1.5),
        Sinusoid::new(2.0, 7.0),
    ])]);
    let truth0 = Vector3::new(K0 / MASS, DAMPING / MASS, GAIN / MASS);
    let id = SeriesParallel::builder(-5.0 * Matrix2::identity(), parameterisation()?, law)
        .initial_estimate(truth0 * 0.8)
        .build()?;
    let out = Simulation::new(plant, u, id)
        .dt(1e-3)
        .t_end(t_end)
        .record_every(0.1)
        .run()?;
    let (mut sum, mut count) = (0.0, 0usize);
    for r in out.trajectory.records.iter().filter(|r| r.t >= 0.5 * t_end) {
        let k = stiffness(r.t);
        sum += ((MASS * r.theta_hat[0] - k) / k).powi(2);
        count += 1;
    }
    Ok((sum / count as f64).sqrt())
}

/// Runs the estimators over T = 600 s (`quick`: 300 s).
pub fn run(quick: bool) -> Result<Figures, adaptid::Error> {
    let t_end = if quick { 300.0 } else { 600.0 };
    let theta0 = Vector3::new(K0 / MASS, DAMPING / MASS, GAIN / MASS) * 0.8;
    // Γ₀ = 10⁴·diag(θ₀²): the same relative prior uncertainty on each ratio.
    let gamma0 = Matrix3::from_diagonal(&theta0.component_mul(&theta0)) * 1e4;
    let ls = || LeastSquares::new(gamma0, 5.0, 1e-2);
    // β = 2 s⁻¹ forgets data older than about a second, short against the
    // 126 s cycle; R₀ = tr Γ₀ keeps the gain at the prior's size.
    let forgetting = ls()?.with_forgetting(Forgetting::new(BETA, gamma0.trace())?);
    // Γ scaled against each regressor's power (x² ≈ 4e-3 m², ẋ² ≈ 0.1 m²/s²,
    // u² ≈ 4 V²), so that k/m, the weakest-excited ratio and the one that
    // moves, gets a loop gain γ·p·x² ≈ 400 instead of 4 with a scalar 10⁴
    // (a faster, oscillatory loop; its decay is capped at a/2 by A_m).
    let gain = || AdaptationGain::diagonal(Vector3::new(1e6, 1e4, 1e3));
    let leaky = |sigma| -> Result<f64, adaptid::Error> {
        let law = Modified::new(Lyapunov::new(gain()?), FixedSigma::new(sigma)?);
        tracking_error(law, t_end)
    };
    let figures = Figures {
        forgetting: tracking_error(forgetting, t_end)?,
        sigma: [leaky(SIGMAS[0])?, leaky(SIGMAS[1])?],
        pure_ls: tracking_error(ls()?, t_end)?,
        lyapunov: tracking_error(Lyapunov::new(gain()?), t_end)?,
        t_end,
    };
    println!(
        "tracking k(t) = {K0}(1 + 0.2 sin 0.05t) N/m, T = {t_end} s, RMS of (k̂ − k)/k over [{}, {t_end}]:",
        t_end / 2.0
    );
    println!(
        "  least squares, forgetting β = {BETA}     {:.3e}",
        figures.forgetting
    );
    for (sigma, e) in SIGMAS.iter().zip(&figures.sigma) {
        println!("  Lyapunov, σ-modification σ = {sigma:e}  {e:.3e}");
    }
    println!(
        "  pure least squares (reference)       {:.3e}",
        figures.pure_ls
    );
    println!(
        "  plain Lyapunov law (reference)       {:.3e}",
        figures.lyapunov
    );
    Ok(figures)
}

/// The claims the example makes, checked on its own figures.
pub fn check(f: &Figures) -> Result<(), String> {
    // Both tracking estimators stay within 1 % RMS of a 20 % swing (measured
    // 0.51–0.55 % and 0.62–0.72 %; the data are noise-free and deterministic,
    // so the margin need only cover rounding) ...
    for (name, e) in [("forgetting", f.forgetting), ("σ-modification", f.sigma[0])] {
        if e > 1e-2 {
            return Err(format!("{name}: RMS tracking error {e:e} > 1e-2"));
        }
    }
    // ... and forgetting is what makes least squares track.
    if f.pure_ls < 5.0 * f.forgetting {
        return Err(format!(
            "pure least squares {:e} is not five times worse than with forgetting {:e}",
            f.pure_ls, f.forgetting
        ));
    }
    // The leakage's price: ten times the σ, a larger error (a bias towards 0).
    if f.sigma[1] < 2.0 * f.sigma[0] {
        return Err(format!(
            "σ = {:e} gives {:e}, not twice the {:e} of σ = {:e}",
            SIGMAS[1], f.sigma[1], f.sigma[0], SIGMAS[0]
        ));
    }
    Ok(())
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let quick = std::env::args().any(|a| a == "--quick");
    check(&run(quick)?)?;
    Ok(())
}
