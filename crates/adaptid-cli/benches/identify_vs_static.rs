//! `adaptid identify` against the library's static path on the same samples.
//!
//! A user with a recorded log can either run `adaptid identify` on it or write
//! the loop in Rust: read the CSV, advance a `SeriesParallel` with fixed sizes
//! sample by sample, keep every 100th θ̂. This bench times both on one log of a
//! four-state, two-input plant (A unknown: 16 parameters, the Lyapunov law, RK4
//! with first-order hold), alternating the two so that both see the same
//! machine load, and prints the medians and their ratio. The whole process is
//! timed for the command (start, reading the config, the checks, writing
//! estimates.csv, summary.json, model.json and two SVGs); the static path is
//! timed from opening the CSV to writing its estimates. A third side is the
//! static loop with the outlier screen the command always runs (the core's
//! `InnovationCheck` at k = 1000 on each sample's ε), to show how much of the
//! ratio is that screen rather than the run-time sizes.
//!
//! ```sh
//! cargo bench -p adaptid-cli --bench identify_vs_static                  # 10⁵ samples, 7 runs each
//! cargo bench -p adaptid-cli --bench identify_vs_static -- --samples 20000 --runs 3
//! ```
//!
//! The two final estimates are compared: the command runs the core's own
//! update, so they agree to rounding (the bench fails beyond 1e-9).
//!
//! Beside the wall times it prints the CPU times (user + system, from
//! `getrusage`): the command reads and parses the file on a second thread
//! while the identifier runs, so its wall time is below its CPU time, and
//! both ratios are shown.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use adaptid_core::outlier::{InnovationCheck, GROSS_THRESHOLD};
use adaptid_core::{AdaptationGain, FullMatrix, Lyapunov, Rk4, SeriesParallel};
use nalgebra::{Const, SMatrix, SVector};

const N: usize = 4;
const M: usize = 2;
const P: usize = N * N;
/// The sample interval of the log.
const DT: f64 = 0.01;
/// One row of estimates every this many samples, in both paths.
const RECORD_EVERY: usize = 100;
const GAMMA: f64 = 20.0;
const A_M: f64 = -3.0;

/// The plant: two lightly damped, coupled modes; both inputs excite it.
const PLANT: &str = r#"
[plant]
type = "linear"
a = [[0.0, 1.0, 0.0, 0.0], [-2.0, -0.4, 1.0, 0.1], [0.0, 0.0, 0.0, 1.0], [0.5, 0.1, -3.0, -0.5]]
b = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]

[parameterisation]
type = "full_matrix"

[identifier]
a_m = -3.0
q = 1.0

[law]
type = "lyapunov"
gamma = 20.0

[[excitation]]
type = "sum_of_sinusoids"
terms = [{ amplitude = 1.0, frequency = 0.7 }, { amplitude = 1.0, frequency = 2.3 }]

[[excitation]]
type = "sum_of_sinusoids"
terms = [{ amplitude = 1.0, frequency = 1.3 }, { amplitude = 1.0, frequency = 3.1, phase = 0.5 }]
"#;

/// The identification of that log by the command: the same law, gain, A_m and
/// known B as the static path below.
const IDENTIFY: &str = r#"
[data]
time = "t"
states = ["x0", "x1", "x2", "x3"]
inputs = ["u0", "u1"]

[parameterisation]
type = "full_matrix"
b = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]

[identifier]
a_m = -3.0
q = 1.0

[law]
type = "lyapunov"
gamma = 20.0

[run]
integrator = "rk4"
update = "interpolated"
record_every = 100
"#;

mod common;

use common::{command, median, Fault};

/// One measured sample of the log.
struct Row {
    x: SVector<f64, N>,
    u: SVector<f64, M>,
}

/// The static path: the CSV read with the csv crate, a fixed-size identifier
/// advanced sample by sample, every 100th θ̂ written out. With `screen`, each
/// sample's ε = x − x̂ also goes through the innovation check the command
/// always runs (k = 1000), as a user who wants the same screen would write
/// it. Returns the final θ̂.
fn static_path(data: &Path, out: &Path, screen: bool) -> Result<SVector<f64, P>, Fault> {
    let mut reader = csv::Reader::from_path(data)?;
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record?;
        let field = |i: usize| -> Result<f64, Fault> { Ok(record[i].trim().parse::<f64>()?) };
        rows.push(Row {
            x: SVector::from([field(1)?, field(2)?, field(3)?, field(4)?]),
            u: SVector::from([field(5)?, field(6)?]),
        });
    }
    let b = SMatrix::<f64, N, M>::from_row_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let par = FullMatrix::<f64, N, M, P>::new(b)?;
    let law = Lyapunov::new(AdaptationGain::scalar(GAMMA)?);
    // x̂(0) = 0, θ̂(0) = 0: the command's defaults.
    let mut id =
        SeriesParallel::builder(A_M * SMatrix::<f64, N, N>::identity(), par, law).build()?;
    let mut writer = csv::Writer::from_path(out)?;
    let mut check = InnovationCheck::<f64, Const<N>>::new(GROSS_THRESHOLD)?;
    for (k, pair) in rows.windows(2).enumerate() {
        id.update_interpolated(
            &mut Rk4,
            (&pair[0].x, &pair[0].u),
            (&pair[1].x, &pair[1].u),
            DT,
        )?;
        if screen && check.push(&(pair[1].x - id.state().x_hat)).is_some() {
            return Err("the clean log has an outlier".into());
        }
        if (k + 1) % RECORD_EVERY == 0 {
            writer.write_record(id.estimate().iter().map(|v| v.to_string()))?;
        }
    }
    writer.flush()?;
    Ok(*id.estimate())
}

/// `--samples N --runs K` after `--`; criterion's own flags (`--bench`) are ignored.
fn options() -> Result<(usize, usize), Fault> {
    let (mut samples, mut runs) = (100_000, 7);
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--samples" => samples = args.next().ok_or("--samples needs a value")?.parse()?,
            "--runs" => runs = args.next().ok_or("--runs needs a value")?.parse()?,
            _ => {}
        }
    }
    if samples < 2 * RECORD_EVERY || runs == 0 {
        return Err("--samples must be at least 200 and --runs at least 1".into());
    }
    Ok((samples, runs))
}

fn main() -> Result<(), Fault> {
    let (samples, runs) = options()?;
    let bin = Path::new(env!("CARGO_BIN_EXE_adaptid"));
    let dir = tempfile::tempdir()?;
    let scenario = dir.path().join("plant.toml");
    let t_end = DT * (samples - 1) as f64;
    std::fs::write(
        &scenario,
        format!("{PLANT}\n[simulation]\ndt = {DT}\nt_end = {t_end}\nrecord_every = 1.0\n"),
    )?;
    let config = dir.path().join("identify.toml");
    std::fs::write(&config, IDENTIFY)?;
    let data = dir.path().join("data.csv");
    let made = Command::new(bin)
        .arg("simulate")
        .arg(&scenario)
        .arg("--out")
        .arg(dir.path().join("sim"))
        .arg("--write-data")
        .arg(&data)
        .stdout(std::process::Stdio::null())
        .status()?;
    if !made.success() {
        return Err("adaptid simulate could not write the log".into());
    }

    let (mut cli, mut lib, mut screened) = (Vec::new(), Vec::new(), Vec::new());
    let (mut cli_cpu, mut lib_cpu) = (Vec::new(), Vec::new());
    let (mut theta_cli, mut theta_lib) = (Vec::new(), SVector::<f64, P>::zeros());
    for run in 0..runs {
        let (start, cpu) = (Instant::now(), cpu::own());
        theta_lib = static_path(&data, &dir.path().join(format!("static{run}.csv")), false)?;
        lib.push(start.elapsed());
        lib_cpu.push(cpu::own().zip(cpu).map(|(b, a)| b - a));
        let start = Instant::now();
        static_path(&data, &dir.path().join(format!("screened{run}.csv")), true)?;
        screened.push(start.elapsed());
        let (start, cpu) = (Instant::now(), cpu::children());
        theta_cli = command(bin, &data, &config, &dir.path().join(format!("cli{run}")))?;
        cli.push(start.elapsed());
        cli_cpu.push(cpu::children().zip(cpu).map(|(b, a)| b - a));
    }
    let gap = theta_cli
        .iter()
        .zip(theta_lib.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let (cli, lib, screened) = (median(cli), median(lib), median(screened));
    println!("identify against the static path: n = {N}, m = {M}, {P} parameters, {samples} samples, medians of {runs} alternating runs");
    println!(
        "  static path (csv + SeriesParallel::update_interpolated): {:>9.1} ms  {:>6.2} µs/sample",
        ms(lib),
        us(lib, samples)
    );
    println!(
        "  the same with the innovation check (k = 1000):          {:>9.1} ms  {:>6.2} µs/sample",
        ms(screened),
        us(screened, samples)
    );
    println!(
        "  adaptid identify (whole process):                      {:>9.1} ms  {:>6.2} µs/sample",
        ms(cli),
        us(cli, samples)
    );
    println!(
        "  ratio identify / static: {:.2}  (identify / static with the check: {:.2})",
        cli.as_secs_f64() / lib.as_secs_f64(),
        cli.as_secs_f64() / screened.as_secs_f64()
    );
    if let (Some(c), Some(l)) = (median_of(cli_cpu), median_of(lib_cpu)) {
        println!(
            "  CPU time (user + system): static {:.1} ms, identify {:.1} ms, ratio {:.2}",
            l * 1e3,
            c * 1e3,
            c / l
        );
    }
    println!("  max |θ̂_identify − θ̂_static| at the end: {gap:.1e}");
    if gap > 1e-9 {
        return Err(format!("the two paths disagree: {gap:e}").into());
    }
    Ok(())
}

/// The median of CPU times, `None` where they cannot be measured.
fn median_of(times: Vec<Option<f64>>) -> Option<f64> {
    let mut t: Vec<f64> = times.into_iter().collect::<Option<_>>()?;
    t.sort_by(f64::total_cmp);
    t.get(t.len() / 2).copied()
}

/// CPU time (user + system) in seconds, from `getrusage`.
mod cpu {
    /// This process's.
    pub fn own() -> Option<f64> {
        usage(Who::Own)
    }

    /// That of this process's children that have been waited for.
    pub fn children() -> Option<f64> {
        usage(Who::Children)
    }

    enum Who {
        Own,
        Children,
    }

    #[cfg(unix)]
    fn usage(who: Who) -> Option<f64> {
        let who = match who {
            Who::Own => libc::RUSAGE_SELF,
            Who::Children => libc::RUSAGE_CHILDREN,
        };
        let mut r = std::mem::MaybeUninit::<libc::rusage>::zeroed();
        // SAFETY: getrusage writes one `rusage` through the valid pointer
        // and reads nothing else; a zeroed `rusage` is a valid value.
        let r = unsafe {
            if libc::getrusage(who, r.as_mut_ptr()) != 0 {
                return None;
            }
            r.assume_init()
        };
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        Some(secs(r.ru_utime) + secs(r.ru_stime))
    }

    #[cfg(not(unix))]
    fn usage(_: Who) -> Option<f64> {
        None
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn us(d: Duration, samples: usize) -> f64 {
    d.as_secs_f64() * 1e6 / samples as f64
}
