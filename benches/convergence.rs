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

use adaptid::confidence::{Band, Confidence, ConfidenceGate, PriorBox};
use adaptid::filtered::Forgetting;
use adaptid::mems::{gyro_physical, rates, GyroFullMatrix, GyroPhysical, Nondimensional};
use adaptid::nalgebra::{Matrix4, SMatrix, SVector, Vector2, Vector4};
use adaptid::robust::{FixedSigma, Modified};
use adaptid::{
    AdaptationGain, AdaptiveLaw, BoxProjection, Drem, Integrator, LeastSquares, Lyapunov,
    NormalisedGradient, Parameterisation, Rk4, SeriesParallel,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

/// Horizon of every run.
const T_END: f64 = 60.0;
/// Recording interval of Ω̂ (the resolution of the settle time).
const RECORD: f64 = 1e-3;
/// The noise seed of the table's noisy rows.
const SEED: u64 = 20_240_601;
/// The seeds of the noisy target check (the table's seed and nine more).
const SEEDS: [u64; 10] = [SEED, 1, 2, 3, 4, 5, 6, 7, 8, 9];
/// Noise level: a fraction of each state's RMS.
const NOISE: f64 = 0.01;

/// The physical parameterisation of theory §1 (`adaptid_mems::gyro_physical`):
/// θ = (ω_x², ω_y², ω_xy, d_xx, d_yy, d_xy, Ω_z), read off (2.8).
type Physical = GyroPhysical;

fn input(t: f64) -> Vector2<f64> {
    Vector2::new(400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin())
}

/// A(t) for the tracking case: Ω_z(t) = 0.1 + 0.02 sin(0.5 t).
fn omega_tracking(t: f64) -> f64 {
    0.1 + 0.02 * (0.5 * t).sin()
}

/// What one run produced.
struct Run {
    /// (t, reported Ω̂): the estimate, or for gated rows what the
    /// confidence gate reports (the prior until it opens).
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

/// The plant sampled every dt with RK4 from x(0) = 0, and the noisy samples
/// (noise stream seeded by `seed`).
struct Data {
    scenario: Scenario,
    dt: f64,
    clean: Vec<Vector4<f64>>,
    noisy: Vec<Vector4<f64>>,
    rms: Vector4<f64>,
}

fn plant_data(scenario: Scenario, dt: f64, seed: u64) -> Data {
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
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut gauss = move || {
        // Box–Muller: a standard normal from two uniforms, the first in (0, 1].
        let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let noisy = clean
        .iter()
        .map(|x| x + Vector4::from_fn(|i, _| NOISE * rms[i] * gauss()))
        .collect();
    Data {
        scenario,
        dt,
        clean,
        noisy,
        rms,
    }
}

/// Runs one identifier over [0, T_END] on `data`, noisy or not; `report`
/// gives the Ω̂ reported at t ([`estimate`] for ungated rows, the library's
/// confidence gate for gated ones).
fn run<Par, Law, const P: usize>(
    data: &Data,
    noisy: bool,
    mut identifier: SeriesParallel<f64, Par, Law, 4, 2, P>,
    mut report: impl FnMut(f64, &SeriesParallel<f64, Par, Law, 4, 2, P>) -> f64,
) -> Run
where
    Par: Parameterisation<f64, nalgebra::Const<4>, nalgebra::Const<2>, nalgebra::Const<P>>,
    Law: AdaptiveLaw<f64, nalgebra::Const<4>, nalgebra::Const<2>, nalgebra::Const<P>>,
{
    let start = Instant::now();
    let (dt, scenario) = (data.dt, data.scenario);
    let every = (RECORD / dt).round().max(1.0) as usize;
    let mut omega = vec![(0.0, report(0.0, &identifier))];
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
            let (x1, mut state) = next;
            x = x1;
            // The law's discrete part after the step, as `update` applies it.
            let hooked = !Law::HAS_AFTER_STEP
                || identifier
                    .law()
                    .after_step(&mut state.theta_hat, &mut state.law, t)
                    .is_ok();
            if !hooked || identifier.set_state(state).is_err() {
                diverged_at = Some(t);
                break;
            }
        }
        if (k + 1) % every == 0 {
            omega.push((t + dt, report(t + dt, &identifier)));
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

/// Figures of one run.
struct Figures {
    settle: Option<f64>,
    peak: f64,
    rms: f64,
    final_rel: [f64; 7],
}

/// The figures of the reported Ω̂; `window`: the RMS window.
fn figures(run: &Run, scenario: Scenario, window: (f64, f64)) -> Figures {
    let rel: Vec<(f64, f64)> = run
        .omega
        .iter()
        .map(|&(t, w)| (t, 1.0 + (w - scenario.omega(t)) / scenario.omega(t)))
        .collect();
    let settle = adaptid::metrics::settle_time(rel.iter().copied(), 1.0, 0.02);
    let peak = adaptid::metrics::peak_relative_error(rel.iter().copied(), 1.0, 0.0);
    let in_window: Vec<f64> = rel
        .iter()
        .filter(|(t, _)| (window.0..=window.1).contains(t))
        .map(|(_, r)| (r - 1.0).powi(2))
        .collect();
    let rms = (in_window.iter().sum::<f64>() / in_window.len().max(1) as f64).sqrt();
    let g = Nondimensional::paper();
    let truth = [
        g.wx2,
        g.wy2,
        g.wxy,
        g.dxx,
        g.dyy,
        g.dxy,
        scenario.omega(T_END),
    ];
    let f = run.final_physical;
    let est = [f.wx2, f.wy2, f.wxy, f.dxx, f.dyy, f.dxy, f.omega_z];
    let final_rel = core::array::from_fn(|i| (est[i] - truth[i]) / truth[i]);
    Figures {
        settle,
        peak,
        rms,
        final_rel,
    }
}

/// The report of ungated rows: Ω̂ = (Â₁₃ − Â₃₁)/4 itself.
fn estimate<Par, Law, const P: usize>(_t: f64, id: &SeriesParallel<f64, Par, Law, 4, 2, P>) -> f64
where
    Par: Parameterisation<f64, nalgebra::Const<4>, nalgebra::Const<2>, nalgebra::Const<P>>,
    Law: AdaptiveLaw<f64, nalgebra::Const<4>, nalgebra::Const<2>, nalgebra::Const<P>>,
{
    rates::omega_z(&id.matrices().0)
}

fn a_m() -> Matrix4<f64> {
    -20.0 * Matrix4::identity()
}

/// The row of the configuration that meets both targets: the box-gated
/// split prior with the filter pole at λ = 100.
const FAST: &str = "LS, Γ₀ = (1e8, 1e4)·diag θ₀², λ = 100, box-gated";

/// One benchmark row.
struct Row {
    law: String,
    parameterisation: &'static str,
    noisy: bool,
    gated: bool,
    dt: f64,
    run: Run,
}

fn main() {
    let total = Instant::now();
    let gyro = Nondimensional::paper();
    let a = gyro.system_matrix();
    let b = Nondimensional::input_matrix();
    let full = GyroFullMatrix::new(b).expect("finite B");
    let phys = gyro_physical();
    let theta_full0 = GyroFullMatrix::encode(&(0.9 * a));
    let theta_phys = gyro.physical_theta();
    let theta_phys0 = theta_phys * 0.9;
    // The physical form reproduces (2.8).
    let (a_phys, _) = phys.matrices(&theta_phys);
    assert!(
        (a_phys - a).amax() < 1e-12,
        "physical form disagrees with (2.8)"
    );

    // Steps: the paper law at the paper study's 1e-4; the filtered laws at
    // 2e-4 (the stiffness check below halves it and compares).
    let (dt_lyap, dt_filtered) = (1e-4, 2e-4);
    let (lambda, alpha) = (5.0, 0.01);

    // Γ₀ scaled to the prior: c·diag(θ₀²), so every parameter starts with the
    // same relative uncertainty (theory §3; see docs/laws.md).
    let scaled = |c: f64| SMatrix::<f64, 7, 7>::from_diagonal(&theta_phys0.map(|v| c * v * v));
    let ls_scaled = |c: f64| LeastSquares::new(scaled(c), lambda, alpha).unwrap();
    // Confidence gate, the library's (theory §8.3–8.4): noise-free least
    // squares keeps Γ⁻¹θ̃ constant, so |θ̃_Ω| ≤ ρ√Γ_ΩΩ with ρ² ≥ θ̃(0)ᵀΓ₀⁻¹θ̃(0)
    // (`Confidence::least_squares_bound`). Prior: every parameter within 20 %
    // of θ₀, so with Γ₀ = c·diag θ₀², ρ = 0.2√7/√c. Ω̂ is reported once that
    // bound is within 2 % of Ω, taken conservatively as 2 %/1.25 of θ₀,Ω
    // (`Band::HalfWidth`); Ω̂(0) is held until then.
    let r0 = 0.2 * 7f64.sqrt();
    let band = Band::HalfWidth(0.02 * theta_phys0[6].abs() / 1.25);
    let gate = move |c: f64| {
        let rho = r0 / c.sqrt();
        let mut gate = None::<ConfidenceGate>;
        move |t: f64, id: &SeriesParallel<f64, Physical, LeastSquares<f64, 7>, 4, 2, 7>| {
            let gate = gate.get_or_insert_with(|| {
                ConfidenceGate::new(rates::omega_z(&id.matrices().0), band).unwrap()
            });
            let bound =
                Confidence::least_squares_bound(*id.estimate(), id.state().law.gamma, rho).unwrap();
            gate.push(t, &bound.interval(6).unwrap()).unwrap()
        }
    };
    // The sharper gate (theory §8.3b): the same 20 % prior, but taken as the
    // box it is, |θ̃ⱼ(0)| ≤ 0.2·|θ₀ⱼ| for each j (`PriorBox`), whose exact
    // worst case Σⱼ|(Γ₀⁻¹Γe_Ω)ⱼ|bⱼ is never wider than the ellipsoid's
    // ρ√Γ_ΩΩ. Band: an interval that contains Ω and has half-width
    // h ≤ r|Ω̂| has |Ω̂ − Ω| ≤ r|Ω|/(1 − r), so r = 0.02/1.02 certifies 2 %.
    let box_gate = move |gamma0: SMatrix<f64, 7, 7>| {
        let prior = PriorBox::relative(gamma0, &theta_phys0, 0.2).unwrap();
        let mut gate = None::<ConfidenceGate>;
        move |t: f64, id: &SeriesParallel<f64, Physical, LeastSquares<f64, 7>, 4, 2, 7>| {
            let gate = gate.get_or_insert_with(|| {
                ConfidenceGate::new(
                    rates::omega_z(&id.matrices().0),
                    Band::Relative(0.02 / 1.02),
                )
                .unwrap()
            });
            let bound = prior
                .interval(id.estimate(), &id.state().law.gamma, 6)
                .unwrap();
            gate.push(t, &bound).unwrap()
        }
    };
    // Γ₀ per group: c_k·θ₀² on the stiffnesses and Ω_z, c_d·θ₀² on the damping.
    let split = |ck: f64, cd: f64| {
        SMatrix::<f64, 7, 7>::from_diagonal(&SVector::<f64, 7>::from_fn(|i, _| {
            let c = if (3..6).contains(&i) { cd } else { ck };
            c * theta_phys0[i] * theta_phys0[i]
        }))
    };
    // Physical bounds for projection: stiffnesses within ±20 % of the prior,
    // damping in (0, 5× prior], |Ω_z| ≤ 1 (1000 rad/s: the sensor's range).
    let lo = SVector::from([
        0.8 * theta_phys0[0],
        0.8 * theta_phys0[1],
        0.8 * theta_phys0[2],
        0.0,
        0.0,
        0.0,
        -1.0,
    ]);
    let hi = SVector::from([
        1.2 * theta_phys0[0],
        1.2 * theta_phys0[1],
        1.2 * theta_phys0[2],
        5.0 * theta_phys0[3],
        5.0 * theta_phys0[4],
        5.0 * theta_phys0[5],
        1.0,
    ]);
    let physical_box = BoxProjection::new(lo, hi).unwrap();

    let data = plant_data(Scenario::Paper, dt_filtered, SEED);
    let data_half = plant_data(Scenario::Paper, dt_filtered / 2.0, SEED);
    let data_lyap = plant_data(Scenario::Paper, dt_lyap, SEED);
    // The fast filter of the noisy target (docs/laws.md, "The filter pole
    // against noise"): the residual's low-frequency noise is about |A|²/λ²
    // times the sensor's (theory §8.1), so λ = 100 averages it where λ = 5
    // does not.
    let lambda_fast = 100.0;

    let mut rows: Vec<Row> = Vec::new();
    for noisy in [false, true] {
        macro_rules! go {
            ($law:expr, $par:expr, $data:expr, $gated:expr, $id:expr, $trust:expr) => {{
                let run = run($data, noisy, $id, $trust);
                rows.push(Row {
                    law: $law.to_string(),
                    parameterisation: $par,
                    noisy,
                    gated: $gated,
                    dt: $data.dt,
                    run,
                });
            }};
        }
        macro_rules! phys_id {
            ($law:expr) => {
                SeriesParallel::builder(a_m(), phys.clone(), $law)
                    .initial_estimate(theta_phys0)
                    .build()
                    .unwrap()
            };
        }
        go!(
            "Lyapunov, P = 100 I (paper)",
            "full",
            &data_lyap,
            false,
            SeriesParallel::builder(
                a_m(),
                full.clone(),
                Lyapunov::new(AdaptationGain::scalar(1.0).unwrap())
            )
            .p(100.0 * Matrix4::identity())
            .initial_estimate(theta_full0)
            .build()
            .unwrap(),
            estimate
        );
        go!(
            "LS, Γ₀ = 1e6 I",
            "full",
            &data,
            false,
            SeriesParallel::builder(
                a_m(),
                full.clone(),
                LeastSquares::new(1e6 * SMatrix::<f64, 16, 16>::identity(), lambda, alpha).unwrap()
            )
            .initial_estimate(theta_full0)
            .build()
            .unwrap(),
            estimate
        );
        go!(
            "LS, Γ₀ = 1e6 I",
            "physical",
            &data,
            false,
            phys_id!(
                LeastSquares::new(1e6 * SMatrix::<f64, 7, 7>::identity(), lambda, alpha).unwrap()
            ),
            estimate
        );
        for c in [1e6, 1e4] {
            go!(
                format!("LS, Γ₀ = {c:.0e}·diag θ₀²"),
                "physical",
                &data,
                false,
                phys_id!(ls_scaled(c)),
                estimate
            );
            go!(
                format!("LS, Γ₀ = {c:.0e}·diag θ₀², gated"),
                "physical",
                &data,
                true,
                phys_id!(ls_scaled(c)),
                gate(c)
            );
        }
        // The box-gated rows (theory §8.3b): Γ₀ = c·diag θ₀² at two c, and per
        // group, (c_k, c_d)·diag θ₀² (a smaller prior gain on the weakly
        // excited damping, which noise otherwise drags into Ω̂).
        for (name, gamma0, ungated) in [
            ("LS, Γ₀ = 1e6·diag θ₀²", scaled(1e6), false),
            ("LS, Γ₀ = 1e8·diag θ₀²", scaled(1e8), true),
            ("LS, Γ₀ = (1e6, 1e4)·diag θ₀²", split(1e6, 1e4), true),
            ("LS, Γ₀ = (1e7, 1e4)·diag θ₀²", split(1e7, 1e4), false),
            ("LS, Γ₀ = (1e8, 1e4)·diag θ₀²", split(1e8, 1e4), false),
        ] {
            if ungated {
                go!(
                    name,
                    "physical",
                    &data,
                    false,
                    phys_id!(LeastSquares::new(gamma0, lambda, alpha).unwrap()),
                    estimate
                );
            }
            go!(
                format!("{name}, box-gated"),
                "physical",
                &data,
                true,
                phys_id!(LeastSquares::new(gamma0, lambda, alpha).unwrap()),
                box_gate(gamma0)
            );
        }
        go!(
            FAST,
            "physical",
            &data,
            true,
            phys_id!(LeastSquares::new(split(1e8, 1e4), lambda_fast, alpha).unwrap()),
            box_gate(split(1e8, 1e4))
        );
        // DREM (theory §9) on the physical form: every θ̃ᵢ, Ω̃ among them,
        // monotone, so the peak is the prior's; the settle time is set by how
        // soon the extension W is well conditioned (pole a).
        for (gamma, pole) in [(1e4, 1.0), (1e4, 5.0)] {
            go!(
                format!("DREM, γ = {gamma:.0e}, a = {pole}"),
                "physical",
                &data,
                false,
                phys_id!(Drem::uniform(gamma, lambda, pole).unwrap()),
                estimate
            );
        }
        go!(
            "LS, Γ₀ = 1e6·diag θ₀², box",
            "physical",
            &data,
            false,
            phys_id!(Modified::new(ls_scaled(1e6), physical_box)),
            estimate
        );
        go!(
            "LS, Γ₀ = 1e6·diag θ₀², reset",
            "physical",
            &data,
            false,
            // ρ₀ = 1e-12·Γ₀'s smallest entry: resets only once Γ has shrunk by 12 decades.
            phys_id!(ls_scaled(1e6)
                .with_resetting(1e-12 * scaled(1e6).diagonal().min())
                .unwrap()),
            estimate
        );
        go!(
            "norm. gradient, Γ = 1e-2·diag θ²",
            "physical",
            &data,
            false,
            phys_id!(NormalisedGradient::new(
                AdaptationGain::diagonal(theta_phys0.map(|v| 1e-2 * v * v)).unwrap(),
                lambda,
                alpha
            )
            .unwrap()),
            estimate
        );
    }
    // Stiffness: the best row again at half the step.
    let half = run(
        &data_half,
        false,
        SeriesParallel::builder(a_m(), phys.clone(), ls_scaled(1e6))
            .initial_estimate(theta_phys0)
            .build()
            .unwrap(),
        estimate,
    );

    // The fastest box-gated row again at half the step: Γ₀ = 10⁸·θ₀² makes
    // the early Γ̇ the stiffest part of the run.
    let fast_half = run(
        &data_half,
        false,
        SeriesParallel::builder(
            a_m(),
            phys.clone(),
            LeastSquares::new(split(1e8, 1e4), lambda, alpha).unwrap(),
        )
        .initial_estimate(theta_phys0)
        .build()
        .unwrap(),
        box_gate(split(1e8, 1e4)),
    );

    // The noisy target across seeds: the box-gated Γ₀ = (1e8, 1e4)·diag θ₀²
    // at the table's λ = 5 and at λ = 100, each seed its own noise stream.
    let across_seeds = |lam: f64| -> Vec<f64> {
        SEEDS
            .iter()
            .map(|&seed| {
                let noisy = plant_data(Scenario::Paper, dt_filtered, seed);
                let id = SeriesParallel::builder(
                    a_m(),
                    phys.clone(),
                    LeastSquares::new(split(1e8, 1e4), lam, alpha).unwrap(),
                )
                .initial_estimate(theta_phys0)
                .build()
                .unwrap();
                let r = run(&noisy, true, id, box_gate(split(1e8, 1e4)));
                // A run that diverged has no RMS over the window: infinite.
                match r.diverged_at {
                    Some(_) => f64::INFINITY,
                    None => figures(&r, Scenario::Paper, (20.0, 60.0)).rms,
                }
            })
            .collect()
    };
    let (seeds_slow, seeds_fast) = (across_seeds(lambda), across_seeds(lambda_fast));

    // Tracking: Ω_z(t) = 0.1 + 0.02 sin(0.5 t), noise-free.
    let tracking = plant_data(Scenario::Tracking, dt_filtered, SEED);
    // R₀ = 10⁶·tr Γ₀: the bound only caps Γ if the excitation stopped.
    let forgetting = |beta: f64| {
        ls_scaled(1e6).with_forgetting(Forgetting::new(beta, 1e6 * scaled(1e6).trace()).unwrap())
    };
    let track_forget = run(
        &tracking,
        false,
        SeriesParallel::builder(a_m(), phys.clone(), forgetting(1.0))
            .initial_estimate(theta_phys0)
            .build()
            .unwrap(),
        estimate,
    );
    let track_forget5 = run(
        &tracking,
        false,
        SeriesParallel::builder(a_m(), phys.clone(), forgetting(5.0))
            .initial_estimate(theta_phys0)
            .build()
            .unwrap(),
        estimate,
    );
    let track_pure = run(
        &tracking,
        false,
        SeriesParallel::builder(a_m(), phys.clone(), ls_scaled(1e6))
            .initial_estimate(theta_phys0)
            .build()
            .unwrap(),
        estimate,
    );
    let sigma_law = Modified::new(
        NormalisedGradient::new(
            AdaptationGain::diagonal(theta_phys0.map(|v| 1e-2 * v * v)).unwrap(),
            lambda,
            alpha,
        )
        .unwrap(),
        FixedSigma::new(1e-3).unwrap(),
    );
    let track_sigma = run(
        &tracking,
        false,
        SeriesParallel::builder(a_m(), phys.clone(), sigma_law)
            .initial_estimate(theta_phys0)
            .build()
            .unwrap(),
        estimate,
    );

    // ---- report ----
    let mut table = String::new();
    writeln!(
        table,
        "{:<40} {:<9} {:<5} {:>7} {:>8} {:>10} {:>10} {:>9} {:>6}  final relative errors: ω_x² ω_y² ω_xy d_xx d_yy d_xy Ω_z",
        "law", "param", "noise", "dt", "settle", "peak", "rms[20,60]", "rhs", "secs"
    )
    .unwrap();
    let mut json_rows: Vec<Value> = Vec::new();
    for row in &rows {
        let f = figures(&row.run, Scenario::Paper, (20.0, 60.0));
        writeln!(
            table,
            "{:<40} {:<9} {:<5} {:>7.0e} {:>8} {:>10.3e} {:>10.3e} {:>9} {:>6.2}  {}{}",
            row.law,
            row.parameterisation,
            if row.noisy { "1 %" } else { "none" },
            row.dt,
            f.settle.map_or("never".into(), |s| format!("{s:.3}")),
            f.peak,
            f.rms,
            row.run.rhs_evaluations,
            row.run.seconds,
            f.final_rel
                .iter()
                .map(|v| format!("{v:+.1e}"))
                .collect::<Vec<_>>()
                .join(" "),
            row.run
                .diverged_at
                .map_or(String::new(), |t| format!("  DIVERGED at t = {t:.4}")),
        )
        .unwrap();
        json_rows.push(json!({
            "law": row.law,
            "parameterisation": row.parameterisation,
            "noise": if row.noisy { NOISE } else { 0.0 },
            "gated": row.gated,
            "dt": row.dt,
            "settle_time_2pct": f.settle,
            "peak_relative_error": f.peak,
            "rms_relative_error_20_60": f.rms,
            "final_relative_errors": {
                "wx2": f.final_rel[0], "wy2": f.final_rel[1], "wxy": f.final_rel[2],
                "dxx": f.final_rel[3], "dyy": f.final_rel[4], "dxy": f.final_rel[5],
                "omega_z": f.final_rel[6],
            },
            "rhs_evaluations": row.run.rhs_evaluations,
            "diverged_at": row.run.diverged_at,
            "seconds": row.run.seconds,
        }));
    }
    print!("{table}");

    // Stiffness check: Ω̂ at dt and dt/2 on the common record grid.
    let best = rows
        .iter()
        .find(|r| !r.noisy && r.law == "LS, Γ₀ = 1e6·diag θ₀²")
        .expect("row present");
    let step_change = best
        .run
        .omega
        .iter()
        .zip(&half.omega)
        .map(|(a, b)| (a.1 - b.1).abs() / gyro.omega_z)
        .fold(0.0, f64::max);
    println!(
        "step check: LS Γ₀ = 1e6·diag θ₀² at dt = {dt_filtered:.0e} vs {:.0e}: max |ΔΩ̂|/Ω = {step_change:.2e}",
        dt_filtered / 2.0
    );

    let fast = rows
        .iter()
        .find(|r| !r.noisy && r.law == "LS, Γ₀ = (1e8, 1e4)·diag θ₀², box-gated")
        .expect("row present");
    let fast_change = fast
        .run
        .omega
        .iter()
        .zip(&fast_half.omega)
        .map(|(a, b)| (a.1 - b.1).abs() / gyro.omega_z)
        .fold(0.0, f64::max);
    let fast_settle_half = figures(&fast_half, Scenario::Paper, (20.0, 60.0)).settle;
    println!(
        "step check: LS Γ₀ = (1e8, 1e4)·diag θ₀², box-gated, at dt = {dt_filtered:.0e} vs {:.0e}: max |ΔΩ̂|/Ω = {fast_change:.2e}, settle {} at the half step",
        dt_filtered / 2.0,
        fast_settle_half.map_or("never".into(), |s| format!("{s:.3}")),
    );

    // Issue 17's target, per configuration: noise-free settle ≤ 0.2 with
    // peak ≤ 10 %, and with 1 % noise RMS over [20, 60] ≤ 1 %.
    let mut targets = Vec::new();
    for name in [
        "LS, Γ₀ = (1e6, 1e4)·diag θ₀², box-gated",
        "LS, Γ₀ = (1e8, 1e4)·diag θ₀², box-gated",
        "LS, Γ₀ = 1e6·diag θ₀², gated",
        FAST,
    ] {
        let of = |noisy: bool| {
            let row = rows
                .iter()
                .find(|r| r.noisy == noisy && r.law == name)
                .expect("row present");
            figures(&row.run, Scenario::Paper, (20.0, 60.0))
        };
        let (clean, noisy) = (of(false), of(true));
        let diverged = rows
            .iter()
            .any(|r| r.law == name && r.run.diverged_at.is_some());
        let met = !diverged
            && clean.settle.is_some_and(|s| s <= 0.2)
            && clean.peak <= 0.1
            && noisy.rms <= 0.01;
        println!(
            "target (settle ≤ 0.2, peak ≤ 10 %, noisy RMS ≤ 1 %): {name}: settle {}, peak {:.4} %, noisy RMS {:.3} %: {}",
            clean.settle.map_or("never".into(), |s| format!("{s:.3}")),
            100.0 * clean.peak,
            100.0 * noisy.rms,
            if met { "met" } else { "not met" }
        );
        targets.push(json!({
            "law": name, "settle_time_2pct": clean.settle, "peak_relative_error": clean.peak,
            "noisy_rms_relative_error_20_60": noisy.rms, "met": met,
        }));
    }

    // The largest, NaN if any is (f64::max would drop it).
    let worst = |v: &[f64]| {
        v.iter().copied().fold(0.0, |a: f64, b| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        })
    };
    let mut sorted = seeds_fast.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "noisy RMS over [20, 60] across {} seeds, LS Γ₀ = (1e8, 1e4)·diag θ₀², box-gated: λ = {lambda}: worst {:.3} %; λ = {lambda_fast}: worst {:.3} %, median {:.3} %: {}",
        SEEDS.len(),
        100.0 * worst(&seeds_slow),
        100.0 * worst(&seeds_fast),
        100.0 * 0.5 * (sorted[SEEDS.len() / 2 - 1] + sorted[SEEDS.len() / 2]),
        if worst(&seeds_fast) <= 0.01 { "met at every seed" } else { "not met" }
    );
    let seeds_json = json!({
        "seeds": SEEDS, "law": "LS, Γ₀ = (1e8, 1e4)·diag θ₀², box-gated",
        "rms_relative_error_20_60_lambda_5": seeds_slow,
        "rms_relative_error_20_60_lambda_100": seeds_fast,
    });

    let track = |r: &Run| figures(r, Scenario::Tracking, (10.0, 60.0)).rms;
    let (rf, rf5, rp, rs) = (
        track(&track_forget),
        track(&track_forget5),
        track(&track_pure),
        track(&track_sigma),
    );
    println!("tracking Ω_z(t) = 0.1 + 0.02 sin(0.5t), RMS of (Ω̂ − Ω)/Ω over [10, 60]:");
    println!("  LS with forgetting (β = 1)         {rf:.3e}");
    println!("  LS with forgetting (β = 5)         {rf5:.3e}");
    println!("  σ-modified gradient (σ = 1e-3)     {rs:.3e}");
    println!("  pure LS (cannot track, reference)  {rp:.3e}");
    println!(
        "noise: 1 % of the state RMS {:?}, seed {SEED}",
        data.rms
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
    );

    let json_path =
        std::env::var("CONVERGENCE_JSON").unwrap_or_else(|_| "target/convergence.json".into());
    let csv_path = std::env::var("CONVERGENCE_TRACKING_CSV")
        .unwrap_or_else(|_| "target/convergence_tracking.csv".into());
    let report = json!({
        "scenario": {
            "a_m": -20.0, "initial_estimate": "0.9 A", "input": "(400 sin 2t, 400 sin 10t)",
            "t_end": T_END, "record_interval": RECORD, "lambda": lambda, "alpha": alpha,
            "noise_fraction_of_state_rms": NOISE, "noise_seed": SEED,
        },
        "rows": json_rows,
        "step_check": { "dt": dt_filtered, "max_relative_change_at_half_step": step_change },
        "step_check_fastest_box_gated": {
            "dt": dt_filtered, "max_relative_change_at_half_step": fast_change,
            "settle_time_2pct_at_half_step": fast_settle_half,
        },
        "target_issue_17": targets,
        "noisy_target_across_seeds": seeds_json,
        "tracking_rms_10_60": { "ls_forgetting_beta_1": rf, "ls_forgetting_beta_5": rf5, "sigma_gradient": rs, "ls_pure": rp },
    });
    std::fs::write(&json_path, serde_json::to_string_pretty(&report).unwrap()).expect("write JSON");
    let mut csv = String::from(
        "t,omega_true,omega_hat_ls_forgetting_beta_1,omega_hat_ls_forgetting_beta_5,omega_hat_sigma_gradient,omega_hat_ls_pure\n",
    );
    let series = track_forget
        .omega
        .iter()
        .zip(&track_forget5.omega)
        .zip(&track_sigma.omega)
        .zip(&track_pure.omega);
    for (((f, f5), s), p) in series.step_by(10) {
        writeln!(
            csv,
            "{},{},{},{},{},{}",
            f.0,
            omega_tracking(f.0),
            f.1,
            f5.1,
            s.1,
            p.1
        )
        .unwrap();
    }
    std::fs::write(&csv_path, csv).expect("write CSV");
    let svg_path = std::env::var("CONVERGENCE_TRACKING_SVG")
        .unwrap_or_else(|_| "target/convergence_tracking.svg".into());
    let thin = |r: &Run| r.omega.iter().step_by(10).copied().collect::<Vec<_>>();
    let truth = thin(&track_forget)
        .iter()
        .map(|&(t, _)| (t, omega_tracking(t)))
        .collect();
    adaptid_plot::Figure::new("Tracking a varying rate: Ω_z(t) = 0.1 + 0.02 sin(0.5 t)")
        .panel(
            adaptid_plot::Panel::new(
                "rate estimate against the true rate",
                "t (nondimensional; 1 unit = 1/ω₀ = 1 ms)",
                "Ω_z (ω₀ = 1000 rad/s)",
            )
            .y_range(0.05, 0.15)
            .series(adaptid_plot::Series::new("true Ω_z", truth))
            .series(adaptid_plot::Series::new(
                "LS, forgetting β = 1",
                thin(&track_forget),
            ))
            .series(adaptid_plot::Series::new(
                "LS, forgetting β = 5",
                thin(&track_forget5),
            ))
            .series(adaptid_plot::Series::new(
                "σ-modified gradient",
                thin(&track_sigma),
            ))
            .series(adaptid_plot::Series::new("pure LS", thin(&track_pure))),
        )
        .write_svg(std::path::Path::new(&svg_path))
        .expect("write the tracking plot");
    println!(
        "wrote {json_path}, {csv_path} and {svg_path}; total {:.1} s",
        total.elapsed().as_secs_f64()
    );
}
