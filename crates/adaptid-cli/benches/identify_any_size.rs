//! `adaptid identify` on a large model: a 16-state log (A
//! unknown, B known: 256 parameters, the Lyapunov law, RK4 with first-order
//! hold) of 10⁵ samples, with its throughput. Beside it, in the same run and
//! alternating, the library on the same samples two ways: at the static size
//! (`SeriesParallel` over `Const<16>`, what a Rust user who knows the size
//! would write) and at run-time sizes (`Dyn`, the code the command runs).
//! Medians, samples per second and the ratios are printed; the three final
//! estimates must agree (the bench fails beyond 1e-9 of the largest entry).
//!
//! ```sh
//! cargo bench -p adaptid-cli --bench identify_any_size                  # 10⁵ samples, 5 runs each
//! cargo bench -p adaptid-cli --bench identify_any_size -- --samples 20000 --runs 3
//! ```

use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

use adaptid_core::{
    identifier, law, param, AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel,
};
use nalgebra::{DMatrix, DVector, Dyn, SMatrix, SVector};

const N: usize = 16;
const M: usize = 2;
const P: usize = N * N;
const DT: f64 = 0.01;
const GAMMA: f64 = 5.0;
const A_M: f64 = -3.0;

mod common;

use common::{command, median, Fault};
/// The measured (x, u) of each sample.
type Samples = Vec<(DVector<f64>, DVector<f64>)>;

/// Deterministic entries in [−1, 1) from a 64-bit LCG.
fn values(seed: u64, count: usize) -> Vec<f64> {
    let mut state = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
    (0..count)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

/// The plant (Hurwitz by Gershgorin) and its RK4 log under three sinusoids
/// per input, written as CSV; returns B and the samples.
fn write_log(path: &Path, samples: usize) -> Result<(DMatrix<f64>, Samples), Fault> {
    let r = DMatrix::from_column_slice(N, N, &values(N as u64, N * N)) * 0.3;
    let radius = (0..N)
        .map(|i| (0..N).map(|j| r[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let a = &r - DMatrix::identity(N, N) * (radius + 0.5);
    let b = DMatrix::from_column_slice(N, M, &values(100, N * M));
    let mut x = DVector::from_column_slice(&values(3, N)) * 0.5;
    let mut text = String::from("t");
    for i in 0..N {
        write!(text, ",x{i}")?;
    }
    for j in 0..M {
        write!(text, ",u{j}")?;
    }
    text.push('\n');
    let mut rows = Vec::with_capacity(samples);
    for k in 0..samples {
        let t = k as f64 * DT;
        let u = DVector::from_fn(M, |j, _| {
            (0..3)
                .map(|f| (t * (0.7 + 1.1 * f as f64 + 0.4 * j as f64)).sin())
                .sum::<f64>()
        });
        write!(text, "{t}")?;
        for v in x.iter().chain(u.iter()) {
            write!(text, ",{v}")?;
        }
        text.push('\n');
        rows.push((x.clone(), u.clone()));
        let f = |x: &DVector<f64>| &a * x + &b * &u;
        let k1 = f(&x);
        let k2 = f(&(&x + &k1 * (DT / 2.0)));
        let k3 = f(&(&x + &k2 * (DT / 2.0)));
        let k4 = f(&(&x + &k3 * DT));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (DT / 6.0);
    }
    std::fs::write(path, text)?;
    Ok((b, rows))
}

fn config(b: &DMatrix<f64>) -> String {
    let names = |p: &str, k: usize| {
        (0..k)
            .map(|i| format!("\"{p}{i}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let rows = (0..N)
        .map(|i| {
            format!(
                "[{}]",
                (0..M)
                    .map(|j| format!("{:?}", b[(i, j)]))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "[data]\ntime = \"t\"\nstates = [{}]\ninputs = [{}]\n\n[parameterisation]\ntype = \"full_matrix\"\nb = [{rows}]\n\n[identifier]\na_m = {A_M:?}\n\n[law]\ntype = \"lyapunov\"\ngamma = {GAMMA:?}\n\n[run]\nintegrator = \"rk4\"\nupdate = \"interpolated\"\nrecord_every = 100\n",
        names("x", N),
        names("u", M)
    )
}

/// The library at the static size over the samples held in memory.
fn static_path(b: &DMatrix<f64>, rows: &[(DVector<f64>, DVector<f64>)]) -> Result<Vec<f64>, Fault> {
    let xs: Vec<(SVector<f64, N>, SVector<f64, M>)> = rows
        .iter()
        .map(|(x, u)| {
            (
                SVector::from_column_slice(x.as_slice()),
                SVector::from_column_slice(u.as_slice()),
            )
        })
        .collect();
    let par = FullMatrix::<f64, N, M, P>::new(SMatrix::from_column_slice(b.as_slice()))?;
    let law = Lyapunov::new(AdaptationGain::scalar(GAMMA)?);
    let mut id =
        SeriesParallel::builder(SMatrix::<f64, N, N>::identity() * A_M, par, law).build()?;
    for pair in xs.windows(2) {
        id.update_interpolated(
            &mut Rk4,
            (&pair[0].0, &pair[0].1),
            (&pair[1].0, &pair[1].1),
            DT,
        )?;
    }
    Ok(id.estimate().iter().copied().collect())
}

/// The library at run-time sizes: the code the command runs.
fn dynamic_path(
    b: &DMatrix<f64>,
    rows: &[(DVector<f64>, DVector<f64>)],
) -> Result<Vec<f64>, Fault> {
    let par = param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(b.clone())?;
    let law = law::Lyapunov::<f64, Dyn>::new(law::AdaptationGain::scalar(GAMMA)?);
    let mut id =
        identifier::SeriesParallel::builder(DMatrix::identity(N, N) * A_M, par, law).build()?;
    for pair in rows.windows(2) {
        id.update_interpolated(
            &mut Rk4,
            (&pair[0].0, &pair[0].1),
            (&pair[1].0, &pair[1].1),
            DT,
        )?;
    }
    Ok(id.estimate().iter().copied().collect())
}

fn options() -> Result<(usize, usize), Fault> {
    let (mut samples, mut runs) = (100_000, 5);
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--samples" => samples = args.next().ok_or("--samples needs a value")?.parse()?,
            "--runs" => runs = args.next().ok_or("--runs needs a value")?.parse()?,
            _ => {}
        }
    }
    if samples < 200 || runs == 0 {
        return Err("--samples must be at least 200 and --runs at least 1".into());
    }
    Ok((samples, runs))
}

fn main() -> Result<(), Fault> {
    let (samples, runs) = options()?;
    let bin = Path::new(env!("CARGO_BIN_EXE_adaptid"));
    let dir = tempfile::tempdir()?;
    let data = dir.path().join("data.csv");
    let (b, rows) = write_log(&data, samples)?;
    let cfg = dir.path().join("identify.toml");
    std::fs::write(&cfg, config(&b))?;
    let (mut t_cli, mut t_static, mut t_dyn) = (Vec::new(), Vec::new(), Vec::new());
    let (mut cli, mut fixed, mut dynamic) = (Vec::new(), Vec::new(), Vec::new());
    for run in 0..runs {
        let start = Instant::now();
        fixed = static_path(&b, &rows)?;
        t_static.push(start.elapsed());
        let start = Instant::now();
        dynamic = dynamic_path(&b, &rows)?;
        t_dyn.push(start.elapsed());
        let start = Instant::now();
        cli = command(bin, &data, &cfg, &dir.path().join(format!("cli{run}")))?;
        t_cli.push(start.elapsed());
    }
    let scale = fixed
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.abs()))
        .max(1e-300);
    let gap = |a: &[f64]| {
        a.iter()
            .zip(&fixed)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let (c, s, d) = (median(t_cli), median(t_static), median(t_dyn));
    let rate = |t: Duration| samples as f64 / t.as_secs_f64();
    println!("identify at 16 states: n = {N}, m = {M}, {P} parameters, {samples} samples, medians of {runs} alternating runs");
    println!(
        "  library, static size (Const<16>, samples in memory): {:>9.1} ms  {:>10.0} samples/s",
        s.as_secs_f64() * 1e3,
        rate(s)
    );
    println!(
        "  library, run-time size (Dyn, samples in memory):     {:>9.1} ms  {:>10.0} samples/s",
        d.as_secs_f64() * 1e3,
        rate(d)
    );
    println!(
        "  adaptid identify (whole process, Dyn):               {:>9.1} ms  {:>10.0} samples/s",
        c.as_secs_f64() * 1e3,
        rate(c)
    );
    println!(
        "  ratios: Dyn / static {:.2}, identify / static {:.2}",
        d.as_secs_f64() / s.as_secs_f64(),
        c.as_secs_f64() / s.as_secs_f64()
    );
    println!(
        "  max |θ̂ − θ̂_static| at the end: Dyn {:.1e}, identify {:.1e} (largest |θ̂| {scale:.2})",
        gap(&dynamic),
        gap(&cli)
    );
    if gap(&dynamic) > 1e-9 * scale || gap(&cli) > 1e-9 * scale {
        return Err("the paths disagree".into());
    }
    Ok(())
}
