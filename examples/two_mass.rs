//! A two-mass resonant system: two masses on their own springs and dampers,
//! coupled by a third spring and damper, each driven by its own force. Like
//! the gyroscope it is fourth order with two close, lightly damped modes
//! coupled through off-diagonal terms (here stiffness and damping, there also
//! the Coriolis term).
//!
//! m₁ẍ₁ = −k₁x₁ − c₁ẋ₁ − k₁₂(x₁ − x₂) − c₁₂(ẋ₁ − ẋ₂) + u₁
//! m₂ẍ₂ = −k₂x₂ − c₂ẋ₂ − k₁₂(x₂ − x₁) − c₁₂(ẋ₂ − ẋ₁) + u₂
//!
//! With the masses known (weighed), the six constants
//! θ = (k₁, k₂, k₁₂, c₁, c₂, c₁₂) enter A affinely ([`Affine`], in N/m and
//! N·s/m). The same data are also fed to the full-matrix parameterisation (all
//! 16 entries of A unknown, B known), which estimates the coupling k₁₂ twice,
//! once from each mass's row: the physical form has it once, shared.
//!
//! ```sh
//! cargo run --release --example two_mass
//! cargo run --release --example two_mass -- --quick
//! ```

use adaptid::nalgebra::{Matrix4, Matrix4x2, SVector};
use adaptid::{
    AdaptationGain, Affine, FullMatrix, LinearPlant, Lyapunov, PerChannel, SeriesParallel,
    Simulation, Sinusoid, SumOfSinusoids,
};

type Theta = SVector<f64, 6>;

/// The masses (kg), known.
const M1: f64 = 1.0;
const M2: f64 = 0.5;

/// What the example prints and checks.
#[derive(Debug, Clone, Copy)]
pub struct Figures {
    /// True θ = (k₁, k₂, k₁₂, c₁, c₂, c₁₂).
    pub truth: Theta,
    /// θ̂(T) of the physical parameterisation.
    pub physical: Theta,
    /// Â(T) of the full-matrix parameterisation.
    pub full: Matrix4<f64>,
    /// The true A.
    pub a: Matrix4<f64>,
    /// max |A(θ̂) − A| of the physical estimate.
    pub physical_a_error: f64,
    /// The horizon (s).
    pub t_end: f64,
}

/// Largest relative error of the physical estimate.
pub fn worst_relative_error(f: &Figures) -> f64 {
    (f.physical - f.truth).component_div(&f.truth).amax()
}

/// The physical parameterisation A(θ) = A₀ + Σ θᵢAᵢ, B = B₀.
fn physical() -> Result<Affine<f64, 4, 2, 6>, adaptid::Error> {
    let cells = |list: &[(usize, usize, f64)]| {
        let mut m = Matrix4::zeros();
        for &(r, c, v) in list {
            m[(r, c)] = v;
        }
        m
    };
    let (g1, g2) = (1.0 / M1, 1.0 / M2);
    // State (x₁, ẋ₁, x₂, ẋ₂); rows 1 and 3 are the two masses' accelerations.
    let a0 = cells(&[(0, 1, 1.0), (2, 3, 1.0)]);
    let directions = [
        cells(&[(1, 0, -g1)]),                                      // k₁
        cells(&[(3, 2, -g2)]),                                      // k₂
        cells(&[(1, 0, -g1), (1, 2, g1), (3, 0, g2), (3, 2, -g2)]), // k₁₂
        cells(&[(1, 1, -g1)]),                                      // c₁
        cells(&[(3, 3, -g2)]),                                      // c₂
        cells(&[(1, 1, -g1), (1, 3, g1), (3, 1, g2), (3, 3, -g2)]), // c₁₂
    ];
    Affine::new(a0, input_matrix(), directions, [Matrix4x2::zeros(); 6])
}

/// B: u₁ acts on mass 1, u₂ on mass 2.
fn input_matrix() -> Matrix4x2<f64> {
    let mut b = Matrix4x2::zeros();
    b[(1, 0)] = 1.0 / M1;
    b[(3, 1)] = 1.0 / M2;
    b
}

/// Runs both identifications over T = 150 s (`quick`: 60 s).
pub fn run(quick: bool) -> Result<Figures, adaptid::Error> {
    use adaptid::Parameterisation;
    let truth = Theta::from([100.0, 80.0, 30.0, 0.4, 0.3, 0.1]);
    let par = physical()?;
    let (a, b) = par.matrices(&truth);
    // The modes are at 10.6 and 15.4 rad/s. Two frequencies per force, four in
    // all (5 and 9 below the modes, 13 between them, 20 above; theory §5 asks
    // for two for a fourth-order plant): every direction of θ is excited.
    let u = PerChannel([
        SumOfSinusoids([Sinusoid::new(20.0, 5.0), Sinusoid::new(20.0, 13.0)]),
        SumOfSinusoids([Sinusoid::new(10.0, 9.0), Sinusoid::new(10.0, 20.0)]),
    ]);
    let t_end = if quick { 60.0 } else { 150.0 };
    // A_m = −10 I near the modes' speed; Q = I gives P = I/20.
    let a_m = -10.0 * Matrix4::identity();
    // Start from a nominal design 30 % stiffer and with three times the damping.
    let start = Theta::from([130.0, 104.0, 39.0, 1.2, 0.9, 0.3]);
    let id = SeriesParallel::builder(
        a_m,
        par.clone(),
        Lyapunov::new(AdaptationGain::scalar(GAMMA)?),
    )
    .initial_estimate(start)
    .build()?;
    let out = Simulation::new(LinearPlant::new(a, b)?, u, id)
        .dt(1e-3)
        .t_end(t_end)
        // Only the end state is used: one record a second, not one a step.
        .record_every(1.0)
        .run()?;
    let physical = *out.identifier.estimate();

    let full = FullMatrix::<f64, 4, 2, 16>::new(input_matrix())?;
    let id = SeriesParallel::builder(a_m, full, Lyapunov::new(AdaptationGain::scalar(GAMMA)?))
        .initial_estimate(FullMatrix::<f64, 4, 2, 16>::encode(&par.matrices(&start).0))
        .build()?;
    let out = Simulation::new(LinearPlant::new(a, b)?, u, id)
        .dt(1e-3)
        .t_end(t_end)
        // Only the end state is used: one record a second, not one a step.
        .record_every(1.0)
        .run()?;
    let figures = Figures {
        truth,
        physical,
        full: out.identifier.matrices().0,
        a,
        physical_a_error: (par.matrices(&physical).0 - a).amax(),
        t_end,
    };
    print(&figures);
    Ok(figures)
}

/// The adaptation gain. The states' RMS are 0.26 and 0.28 m, 2.7 and 3.5 m/s
/// (|x|² ≈ 20), so the ε–θ̃ loop oscillates at about √(γp)·|x| ≈
/// √(2000·0.05·20) ≈ 45 s⁻¹, far inside RK4's limit of 2.8/dt at dt = 1 ms.
const GAMMA: f64 = 2000.0;

fn print(f: &Figures) {
    println!(
        "two-mass resonant system, m₁ = {M1} kg, m₂ = {M2} kg, T = {} s, dt = 1 ms",
        f.t_end
    );
    println!(
        "{:<5} {:>9} {:>14} {:>11}",
        "θ", "true", "Affine (6)", "rel. error"
    );
    let names = ["k₁", "k₂", "k₁₂", "c₁", "c₂", "c₁₂"];
    for (i, name) in names.iter().enumerate() {
        println!(
            "{name:<5} {:>9.4} {:>14.7} {:>11.2e}",
            f.truth[i],
            f.physical[i],
            (f.physical[i] - f.truth[i]) / f.truth[i]
        );
    }
    println!(
        "full matrix (16): k₁₂ from row 1 = {:.5}, from row 3 = {:.5}; max |Â − A| = {:.2e}",
        M1 * f.full[(1, 2)],
        M2 * f.full[(3, 0)],
        (f.full - f.a).amax()
    );
    println!("max |A(θ̂) − A| (Affine): {:.2e}", f.physical_a_error);
    println!(
        "worst relative error (Affine): {:.2e}",
        worst_relative_error(f)
    );
}

/// The claims the example makes, checked on its own figures.
pub fn check(f: &Figures) -> Result<(), String> {
    // Measured 3.8e-2 (60 s) and 3.3e-4 (150 s), on the coupling damping c₁₂,
    // the least excited direction; the bounds leave a margin of five and ten.
    let bound = if f.t_end < 100.0 { 0.2 } else { 3e-3 };
    let e = worst_relative_error(f);
    if e > bound {
        return Err(format!("worst relative error {e:e} > {bound:e}"));
    }
    // The structure pays: on the same data the 16-unknown estimate of A is
    // measured 90 (60 s) and 10⁴ (150 s) times further off; ten is asserted.
    let full_error = (f.full - f.a).amax();
    if full_error < 10.0 * f.physical_a_error {
        return Err(format!(
            "full-matrix error {full_error:e} is not ten times the physical {:e}",
            f.physical_a_error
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
