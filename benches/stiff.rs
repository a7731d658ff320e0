//! The stiff route timed: `p_sweep`'s P = 10⁴·I row (the paper's study,
//! T = 60, Ω̂ recorded every 0.01) by RK4 at the largest step that reaches
//! the stated accuracy, and by RODAS4 at the loosest tolerance that does.
//!
//! Accuracy is measured against RK4 at dt = 5e-6 (its records move by less
//! than 2e-7 from dt = 1e-5, tests/stiff_study.rs): every recorded Ω̂
//! within [`OMEGA_ACCURACY`] and Â(60) within [`A_ACCURACY`]. Before
//! timing, the bench checks that both contenders reach it and that the next
//! looser setting of each does not, so the two are timed at the same
//! accuracy. After criterion's run it prints the ratio of the two medians.
//!
//! ```sh
//! cargo bench --bench stiff                  # criterion, then the ratio
//! cargo bench --bench stiff -- --interleave 5  # alternating rounds
//! cargo bench --bench stiff -- --steps         # RODAS4's step along the run
//! ```

use std::hint::black_box;
use std::ops::ControlFlow;

use adaptid::{AcceptedStep, Control, Rodas4, Solver};
use adaptid_mems::{Nondimensional, PaperStudy, StudyResult, StudySolver};
use criterion::{criterion_group, Criterion};
use nalgebra::{Matrix4, SVector, Vector2, Vector4};

mod interleave;

/// max over the records of |Ω̂ − Ω̂_ref|: 0.1 % of Ω = 0.1, a tenth of the
/// last digit `p_sweep` prints for the peak Ω̂ and of its whole-percent
/// overshoot.
const OMEGA_ACCURACY: f64 = 1e-4;
/// max |Â(60) − Â_ref(60)|.
const A_ACCURACY: f64 = 1e-5;
/// RK4's step: the largest of the steps dividing the record interval
/// (0.01/k: 1e-5, 2e-5, 2.5e-5, 4e-5, 5e-5, 1e-4) that reaches the accuracy.
/// Its limit is accuracy too, not stability: RK4 runs at 1e-4 (max |ΔΩ̂|
/// 1.7e-3), 140× `p_sweep`'s conservative 0.1/p.
const RK4_DT: f64 = 4e-5;
const RK4_DT_LOOSER: f64 = 5e-5;
/// RODAS4's tolerances (rtol, atol = 1e-3·rtol): the loosest of a
/// half-decade grid that reaches the accuracy.
const RODAS_RTOL: f64 = 3e-7;
const RODAS_RTOL_LOOSER: f64 = 1e-6;

fn study() -> PaperStudy {
    PaperStudy {
        p_gain: 1e4,
        ..PaperStudy::default()
    }
}

fn rk4(dt: f64) -> StudyResult {
    PaperStudy { dt, ..study() }.run().expect("RK4 run")
}

fn rodas4(rtol: f64) -> StudyResult {
    PaperStudy {
        solver: StudySolver::Rodas4 {
            rtol,
            atol: 1e-3 * rtol,
        },
        ..study()
    }
    .run()
    .expect("RODAS4 run")
}

/// (max |ΔΩ̂| over the records, max |ΔÂ(60)|) against the reference.
fn accuracy(run: &StudyResult, reference: &StudyResult) -> (f64, f64) {
    assert_eq!(run.samples.len(), reference.samples.len());
    let omega = run
        .samples
        .iter()
        .zip(&reference.samples)
        .map(|(a, b)| {
            assert!((a.t - b.t).abs() < 1e-9);
            (a.omega_hat - b.omega_hat).abs()
        })
        .fold(0.0, f64::max);
    (omega, (run.a_hat - reference.a_hat).amax())
}

fn reaches(errors: (f64, f64)) -> bool {
    errors.0 <= OMEGA_ACCURACY && errors.1 <= A_ACCURACY
}

/// Checks the settings against the reference and prints what each reaches.
fn check() {
    let reference = rk4(5e-6);
    for (label, run, wanted) in [
        (format!("RK4 dt = {RK4_DT:e}"), rk4(RK4_DT), true),
        (
            format!("RK4 dt = {RK4_DT_LOOSER:e}"),
            rk4(RK4_DT_LOOSER),
            false,
        ),
        (
            format!("RODAS4 rtol = {RODAS_RTOL:e}"),
            rodas4(RODAS_RTOL),
            true,
        ),
        (
            format!("RODAS4 rtol = {RODAS_RTOL_LOOSER:e}"),
            rodas4(RODAS_RTOL_LOOSER),
            false,
        ),
    ] {
        let errors = accuracy(&run, &reference);
        let s = run.statistics;
        println!(
            "{label}: max |ΔΩ̂| {:.2e}, max |ΔÂ(60)| {:.2e}, {} steps, {} rejected, {} evaluations",
            errors.0, errors.1, s.steps, s.rejected_steps, s.rhs_evaluations
        );
        assert_eq!(
            reaches(errors),
            wanted,
            "{label} should {}reach the accuracy",
            if wanted { "" } else { "not " }
        );
    }
}

fn stiff(c: &mut Criterion) {
    let mut group = c.benchmark_group("stiff");
    group.sample_size(10);
    group.bench_function("rk4", |b| b.iter(|| black_box(rk4(RK4_DT))));
    group.bench_function("rodas4", |b| b.iter(|| black_box(rodas4(RODAS_RTOL))));
    group.finish();
}

criterion_group!(benches, stiff);

/// criterion's median of `stiff/<name>` in ms, from its estimates file.
fn median_ms(name: &str) -> Option<f64> {
    let path = format!("target/criterion/stiff/{name}/new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let value: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(value["median"]["point_estimate"].as_f64()? / 1e6)
}

/// The accepted steps (t₀, h) of a run.
struct Steps(Vec<(f64, f64)>);

impl Control<f64, SVector<f64, 24>> for Steps {
    fn accepted(&mut self, s: &AcceptedStep<'_, f64, SVector<f64, 24>>) -> ControlFlow<()> {
        self.0.push((s.t0, s.t1 - s.t0));
        ControlFlow::Continue(())
    }
}

/// RODAS4's mean accepted step over windows of the run, at p = 100 and
/// p = 10⁴: where the solution lets it take long steps. The study's joint
/// system (x, x̂, Â; A_m = −20·I, Ȧ̂ = p·εxᵀ), written out as one 24-vector
/// so that the steps can be watched.
fn step_profile(rtol: f64) {
    let a = Nondimensional::paper().system_matrix();
    let b = Nondimensional::input_matrix();
    for p in [100.0, 1e4] {
        let mut f = |t: f64, y: &SVector<f64, 24>| {
            let x = Vector4::from_column_slice(&y.as_slice()[0..4]);
            let x_hat = Vector4::from_column_slice(&y.as_slice()[4..8]);
            let a_hat = Matrix4::from_column_slice(&y.as_slice()[8..24]);
            let u = Vector2::new(400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin());
            let bu = b * u;
            let mut out = SVector::<f64, 24>::zeros();
            out.as_mut_slice()[0..4].copy_from_slice((a * x + bu).as_slice());
            let x_hat_rate = -20.0 * (x_hat - x) + a_hat * x + bu;
            out.as_mut_slice()[4..8].copy_from_slice(x_hat_rate.as_slice());
            out.as_mut_slice()[8..24].copy_from_slice((p * (x - x_hat) * x.transpose()).as_slice());
            out
        };
        let mut y0 = SVector::<f64, 24>::zeros();
        y0.as_mut_slice()[8..24].copy_from_slice((0.9 * a).as_slice());
        let mut steps = Steps(Vec::new());
        let sol = Rodas4::new(rtol, 1e-3 * rtol)
            .solve(&mut f, 0.0, &y0, 60.0, 0.0, &mut steps)
            .expect("RODAS4 run");
        println!("p = {p}, rtol = {rtol:e}: {:?}", sol.statistics);
        for start in [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 59.0] {
            let h: Vec<f64> = steps
                .0
                .iter()
                .filter(|s| s.0 >= start && s.0 < start + 1.0)
                .map(|s| s.1)
                .collect();
            println!(
                "  t in [{start}, {}): {} steps, mean h {:.2e}",
                start + 1.0,
                h.len(),
                h.iter().sum::<f64>() / h.len() as f64
            );
        }
    }
}

fn main() {
    if std::env::args().any(|a| a == "--steps") {
        step_profile(RODAS_RTOL);
        return;
    }
    check();
    if let Some(rounds) = interleave::rounds() {
        let ms = |run: &dyn Fn() -> StudyResult| {
            let start = std::time::Instant::now();
            black_box(run());
            start.elapsed().as_secs_f64() * 1e3
        };
        interleave::compare(
            "stiff",
            rounds,
            "ms",
            ("rk4", &mut || ms(&|| rk4(RK4_DT))),
            ("rodas4", &mut || ms(&|| rodas4(RODAS_RTOL))),
        );
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
    if let (Some(a), Some(b)) = (median_ms("rk4"), median_ms("rodas4")) {
        println!(
            "stiff: median RK4 {a:.1} ms, RODAS4 {b:.1} ms, RK4 / RODAS4 = {:.3}",
            a / b
        );
    }
}
