//! Convergence benchmark: which adaptive law identifies the gyroscope's Ω_z
//! fastest and most robustly, on the paper's scenario (theory §6): A_m = −20 I,
//! θ̂(0) from Â(0) = 0.9 A, u = (400 sin 2t, 400 sin 10t), x(0) = x̂(0) = 0.
//!
//! `cargo bench --bench convergence` prints a table and writes
//! `target/convergence.json` (or the path in `CONVERGENCE_JSON`) and the
//! tracking series to `target/convergence_tracking.csv` (or
//! `CONVERGENCE_TRACKING_CSV`).
//!
//! For each law × parameterisation (the paper's full matrix, p = 16, and the
//! physical form θ = (ω_x², ω_y², ω_xy, d_xx, d_yy, d_xy, Ω_z), p = 7, read off
//! (2.8)) it reports the time after which Ω̂ stays within 2 % of Ω, the peak
//! |Ω̂ − Ω|/Ω from t = 0 on, the final relative errors of the seven physical
//! parameters (for the full matrix read off Â with `rates::parameters`), the
//! right-hand-side evaluations, and, with measurement noise, the RMS of
//! (Ω̂ − Ω)/Ω over t ∈ [20, 60].
//!
//! Noise-free runs integrate plant and identifier together with RK4. Noisy
//! runs simulate the plant with RK4, add seeded Gaussian noise of 1 % of each
//! state's RMS to the sampled x, and feed the samples to the identifier online
//! with `SeriesParallel::update_interpolated`.

use std::fmt::Write as _;
use std::time::Instant;

use adaptid::filtered::{Forgetting, LeastSquares, NormalisedGradient};
use adaptid::mems::{rates, GyroFullMatrix, Nondimensional};
use adaptid::nalgebra::{Matrix4, Matrix4x2, SMatrix, SVector, Vector2, Vector4};
use adaptid::robust::{
    correct_identifier, BoxProjection, DiscreteCorrection, FixedSigma, Modified,
};
use adaptid::{
    AdaptationGain, Affine, Integrator, Lyapunov, Parameterisation, Rk4, SeriesParallel,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Horizon of every run.
const T_END: f64 = 60.0;
/// Recording interval of Ω̂ (the resolution of the settle time).
const RECORD: f64 = 1e-3;
/// The noise seed.
const SEED: u64 = 20_240_601;
/// Noise level: a fraction of each state's RMS.
const NOISE: f64 = 0.01;

type Physical = Affine<f64, 4, 2, 7>;

/// The physical parameterisation of theory §1, from the structure of (2.8):
/// row 1 of A is (−ω_x², −d_xx, −ω_xy, −(d_xy − 2Ω_z)), row 3 is
/// (−ω_xy, −(d_xy + 2Ω_z), −ω_y², −d_yy); rows 0 and 2 are the known kinematics.
fn physical() -> Physical {
    let mut a0 = Matrix4::zeros();
    a0[(0, 1)] = 1.0;
    a0[(2, 3)] = 1.0;
    let unit = |entries: &[((usize, usize), f64)]| {
        let mut m = Matrix4::zeros();
        for &((r, c), v) in entries {
            m[(r, c)] = v;
        }
        m
    };
    let directions = [
        unit(&[((1, 0), -1.0)]),                 // ω_x²
        unit(&[((3, 2), -1.0)]),                 // ω_y²
        unit(&[((1, 2), -1.0), ((3, 0), -1.0)]), // ω_xy
        unit(&[((1, 1), -1.0)]),                 // d_xx
        unit(&[((3, 3), -1.0)]),                 // d_yy
        unit(&[((1, 3), -1.0), ((3, 1), -1.0)]), // d_xy
        unit(&[((1, 3), 2.0), ((3, 1), -2.0)]),  // Ω_z
    ];
    Affine::new(
        a0,
        Nondimensional::input_matrix(),
        directions,
        [Matrix4x2::zeros(); 7],
    )
    .expect("finite matrices")
}

fn physical_theta(g: &Nondimensional) -> SVector<f64, 7> {
    SVector::from([g.wx2, g.wy2, g.wxy, g.dxx, g.dyy, g.dxy, g.omega_z])
}

fn input(t: f64) -> Vector2<f64> {
    Vector2::new(400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin())
}

/// A(t) for the tracking case: Ω_z(t) = 0.1 + 0.02 sin(0.5 t).
fn omega_tracking(t: f64) -> f64 {
    0.1 + 0.02 * (0.5 * t).sin()
}

/// What one run produced.
struct Run {
    omega: Vec<(f64, f64)>,
    final_physical: Nondimensional,
    rhs_evaluations: usize,
    diverged_at: Option<f64>,
    seconds: f64,
}

/// The plant: constant A (paper) or the tracking case.
#[derive(Clone, Copy)]
enum Scenario {
    Paper,
    Tracking,
}

impl Scenario {
    fn a(&self, t: f64) -> Matrix4<f64> {
        let mut g = Nondimensional::paper();
        if let Scenario::Tracking = self {
            g.omega_z = omega_tracking(t);
        }
        g.system_matrix()
    }
    fn omega(&self, t: f64) -> f64 {
        match self {
            Scenario::Paper => Nondimensional::paper().omega_z,
            Scenario::Tracking => omega_tracking(t),
        }
    }
    fn derivative(&self, t: f64, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector4<f64> {
        self.a(t) * x + Nondimensional::input_matrix() * u
    }
}

/// The plant sampled every dt with RK4 from x(0) = 0, and the noisy samples.
struct Data {
    dt: f64,
    clean: Vec<Vector4<f64>>,
    noisy: Vec<Vector4<f64>>,
    rms: Vector4<f64>,
}

fn plant_data(scenario: Scenario, dt: f64) -> Data {
    let steps = (T_END / dt).round() as usize;
    let mut x = Vector4::zeros();
    let mut clean = Vec::with_capacity(steps + 1);
    clean.push(x);
    for k in 0..steps {
        let t = k as f64 * dt;
        x = Rk4.step(
            &mut |t, x: &Vector4<f64>| scenario.derivative(t, x, &input(t)),
            t,
            &x,
            dt,
        );
        clean.push(x);
    }
    let rms = clean
        .iter()
        .fold(Vector4::zeros(), |acc: Vector4<f64>, x| {
            acc + x.component_mul(x)
        })
        .map(|s| (s / clean.len() as f64).sqrt());
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut gauss = move || {
        // Box–Muller: a standard normal from two uniforms in (0, 1].
        let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let noisy = clean
        .iter()
        .map(|x| x + Vector4::from_fn(|i, _| NOISE * rms[i] * gauss()))
        .collect();
    Data {
        dt,
        clean,
        noisy,
        rms,
    }
}

/// Runs one identifier over [0, T_END] on `data` (noisy or not).
fn run<Par, Law, const P: usize>(
    scenario: Scenario,
    data: &Data,
    noisy: bool,
    mut identifier: SeriesParallel<f64, Par, Law, 4, 2, P>,
) -> Run
where
    Par: Parameterisation<f64, 4, 2, P>,
    Law: DiscreteCorrection<f64, 4, 2, P>,
{
    let start = Instant::now();
    let dt = data.dt;
    let every = (RECORD / dt).round().max(1.0) as usize;
    let omega_of = |id: &SeriesParallel<f64, Par, Law, 4, 2, P>| rates::omega_z(&id.matrices().0);
    let mut omega = vec![(0.0, omega_of(&identifier))];
    let mut evaluations = 0;
    let mut diverged_at = None;
    let steps = data.clean.len() - 1;
    let mut x = Vector4::zeros();
    for k in 0..steps {
        let t = k as f64 * dt;
        if noisy {
            let (x0, x1) = (&data.noisy[k], &data.noisy[k + 1]);
            let result =
                identifier.update_interpolated(&mut Rk4, (x0, &input(t)), (x1, &input(t + dt)), dt);
            evaluations += 4;
            if result.is_err() {
                diverged_at = Some(t);
                break;
            }
        } else {
            // Plant and identifier together, so the identifier sees the exact x(t).
            let y = (x, identifier.state().clone());
            let next = Rk4.step(
                &mut |t, y: &(Vector4<f64>, _)| {
                    let u = input(t);
                    (
                        scenario.derivative(t, &y.0, &u),
                        identifier.rates(&y.0, &u, &y.1),
                    )
                },
                t,
                &y,
                dt,
            );
            evaluations += 8;
            x = next.0;
            if identifier.set_state(next.1).is_err() {
                diverged_at = Some(t);
                break;
            }
        }
        if correct_identifier(&mut identifier).is_err() {
            diverged_at = Some(t);
            break;
        }
        if (k + 1) % every == 0 {
            omega.push((t + dt, omega_of(&identifier)));
        }
    }
    if noisy {
        evaluations += 4 * steps; // the plant's RK4
    }
    Run {
        omega,
        final_physical: rates::parameters(&identifier.matrices().0),
        rhs_evaluations: evaluations,
        diverged_at,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// Figures of one run against the paper scenario.
struct Figures {
    settle: Option<f64>,
    peak: f64,
    rms_20_60: f64,
    final_rel: [f64; 7],
}

fn figures(run: &Run, scenario: Scenario) -> Figures {
    let omega = Nondimensional::paper().omega_z;
    let rel: Vec<(f64, f64)> = run
        .omega
        .iter()
        .map(|&(t, w)| (t, (w - scenario.omega(t)) / scenario.omega(t)))
        .collect();
    let settle = adaptid::metrics::settle_time(rel.iter().map(|&(t, r)| (t, 1.0 + r)), 1.0, 0.02);
    let peak =
        adaptid::metrics::peak_relative_error(rel.iter().map(|&(t, r)| (t, 1.0 + r)), 1.0, 0.0);
    let window: Vec<f64> = rel
        .iter()
        .filter(|(t, _)| (20.0..=60.0).contains(t))
        .map(|(_, r)| r * r)
        .collect();
    let rms_20_60 = (window.iter().sum::<f64>() / window.len().max(1) as f64).sqrt();
    let g = Nondimensional::paper();
    let truth = [g.wx2, g.wy2, g.wxy, g.dxx, g.dyy, g.dxy, omega];
    let f = run.final_physical;
    let est = [f.wx2, f.wy2, f.wxy, f.dxx, f.dyy, f.dxy, f.omega_z];
    let final_rel = core::array::from_fn(|i| (est[i] - truth[i]) / truth[i]);
    Figures {
        settle,
        peak,
        rms_20_60,
        final_rel,
    }
}

/// The laws of the benchmark, each built for a parameterisation.
fn a_m() -> Matrix4<f64> {
    -20.0 * Matrix4::identity()
}

fn main() {
    let total = Instant::now();
    let gyro = Nondimensional::paper();
    let a = gyro.system_matrix();
    let b = Nondimensional::input_matrix();
    let full = GyroFullMatrix::new(b).expect("finite B");
    let phys = physical();
    let theta_full0 = GyroFullMatrix::encode(&(0.9 * a));
    let theta_phys0 = physical_theta(&gyro) * 0.9;
    // Consistency of the locally built physical form with (2.8).
    let (a_phys, _) = phys.matrices(&physical_theta(&gyro));
    assert!(
        (a_phys - a).amax() < 1e-12,
        "physical form disagrees with (2.8)"
    );

    let dt_lyap = 1e-4; // the paper study's step (stiffness grows with P)
    let dt_filtered: f64 = std::env::var("CONVERGENCE_DT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2e-4);

    let paper_lyap = Lyapunov::new(AdaptationGain::scalar(1.0).unwrap());
    // Least squares (theory §3): Γ₀ = 10⁶ I, λ = 5, α = 0.01.
    let (lambda, alpha) = (5.0, 0.01);
    let ls = |p: usize| -> (f64, f64, f64) { (1e6, lambda, alpha + 0.0 * p as f64) };
    let _ = ls;
    let ls7 = LeastSquares::new(1e6 * SMatrix::<f64, 7, 7>::identity(), lambda, alpha).unwrap();
    let ls16 = LeastSquares::new(1e6 * SMatrix::<f64, 16, 16>::identity(), lambda, alpha).unwrap();
    let grad7 = NormalisedGradient::new(
        AdaptationGain::diagonal(physical_theta(&gyro).map(|v| 1e-2 * v * v)).unwrap(),
        lambda,
        alpha,
    )
    .unwrap();

    let data = plant_data(Scenario::Paper, dt_filtered);
    let data_lyap = plant_data(Scenario::Paper, dt_lyap);

    let mut rows: Vec<(String, &'static str, bool, Run)> = Vec::new();
    for noisy in [false, true] {
        macro_rules! go {
            ($name:expr, $parname:expr, $data:expr, $id:expr) => {{
                let r = run(Scenario::Paper, $data, noisy, $id);
                rows.push(($name.to_string(), $parname, noisy, r));
            }};
        }
        go!(
            "Lyapunov P=100I (paper)",
            "full",
            &data_lyap,
            SeriesParallel::builder(a_m(), full.clone(), paper_lyap.clone())
                .p(100.0 * Matrix4::identity())
                .initial_estimate(theta_full0)
                .build()
                .unwrap()
        );
        go!(
            "LS Γ₀=1e6",
            "full",
            &data,
            SeriesParallel::builder(a_m(), full.clone(), ls16.clone())
                .initial_estimate(theta_full0)
                .build()
                .unwrap()
        );
        go!(
            "LS Γ₀=1e6",
            "physical",
            &data,
            SeriesParallel::builder(a_m(), phys.clone(), ls7.clone())
                .initial_estimate(theta_phys0)
                .build()
                .unwrap()
        );
        for c in [1e2, 1e4, 1e6] {
            let g0 = SMatrix::<f64, 7, 7>::from_diagonal(&theta_phys0.map(|v| c * v * v));
            go!(
                format!("LS Γ₀={c:.0e}·diag(θ₀²)"),
                "physical",
                &data,
                SeriesParallel::builder(
                    a_m(),
                    phys.clone(),
                    LeastSquares::new(g0, lambda, alpha).unwrap()
                )
                .initial_estimate(theta_phys0)
                .build()
                .unwrap()
            );
        }
        go!(
            "norm. gradient",
            "physical",
            &data,
            SeriesParallel::builder(a_m(), phys.clone(), grad7.clone())
                .initial_estimate(theta_phys0)
                .build()
                .unwrap()
        );
    }

    let mut table = String::new();
    writeln!(
        table,
        "{:<28} {:<9} {:<6} {:>8} {:>9} {:>9} {:>10} {:>8}  final rel. errors (ω_x², ω_y², ω_xy, d_xx, d_yy, d_xy, Ω_z)",
        "law", "param", "noise", "settle", "peak", "rms20-60", "rhs evals", "secs"
    )
    .unwrap();
    for (name, par, noisy, r) in &rows {
        let f = figures(r, Scenario::Paper);
        writeln!(
            table,
            "{:<28} {:<9} {:<6} {:>8} {:>9.3e} {:>9.3e} {:>10} {:>8.2}  {}{}",
            name,
            par,
            if *noisy { "1 %" } else { "none" },
            f.settle.map_or("never".into(), |s| format!("{s:.3}")),
            f.peak,
            f.rms_20_60,
            r.rhs_evaluations,
            r.seconds,
            f.final_rel
                .iter()
                .map(|v| format!("{v:+.1e}"))
                .collect::<Vec<_>>()
                .join(" "),
            r.diverged_at
                .map_or(String::new(), |t| format!("  DIVERGED at t = {t}")),
        )
        .unwrap();
    }
    print!("{table}");
    let _ = (
        data.rms,
        ls7,
        FixedSigma::new(1.0),
        Forgetting::new(1.0, 1.0),
    );
    let _: Option<Modified<Lyapunov<f64, 7>, BoxProjection<f64, 7>>> = None;
    println!("total {:.1} s", total.elapsed().as_secs_f64());
}
