//! Monte Carlo identification of the gyroscope: ±10 % on ω_xy, d_xy and on each
//! entry of Â(0), measurement noise σ = 1e-3, P = 300·I, T = 40, dt = 1e-3.
//!
//! Prints the distributions of settle time (2 % band on Ω̂) and final error,
//! writes two SVG histograms, and measures identifications per second on rayon
//! pools of 1 and 2 threads (checking that both give bit-identical results).
//!
//! ```sh
//! cargo run --release -p adaptid-montecarlo --example gyroscope_monte_carlo -- [RUNS] [SEED] [OUT_DIR] [NOISE_STD]
//! ```
//! Defaults: 200 runs, seed 2024, `out/`, the scenario's default noise.

use std::time::Instant;

use adaptid_montecarlo::gyroscope::{summarise, GyroscopeRun, GyroscopeScenario};
use adaptid_montecarlo::{histogram_svg, Distribution, MonteCarlo, MonteCarloError};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let runs: usize = args.next().map_or(Ok(200), |a| a.parse())?;
    let seed: u64 = args.next().map_or(Ok(2024), |a| a.parse())?;
    let out = std::path::PathBuf::from(args.next().unwrap_or_else(|| "out".into()));
    let mut scenario = GyroscopeScenario::default();
    if let Some(noise) = args.next() {
        scenario.noise_std = noise.parse()?;
    }
    scenario.validate()?;
    let batch = MonteCarlo::new(runs, seed);

    let mut results = Vec::new();
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let start = Instant::now();
        let runs = pool.install(|| batch.run(|i, rng| scenario.run(i, rng)));
        let seconds = start.elapsed().as_secs_f64();
        println!(
            "{threads} thread(s): {} identifications in {seconds:.2} s, {:.1} identifications/s",
            runs.len(),
            runs.len() as f64 / seconds
        );
        results.push(runs);
    }
    let same = bit_pattern(&results[0]) == bit_pattern(&results[1]);
    println!("results identical on 1 and 2 threads: {same}");
    if !same {
        return Err("results differ between thread counts".into());
    }

    let summary = summarise(&results[0])?;
    println!(
        "\n{} runs, {} failed, {} not settled by T = {}",
        summary.runs, summary.failed, summary.unsettled, scenario.t_end
    );
    print_row("settle time (2 % band on Ω̂)", &summary.settle_time);
    print_row("|Ω̂ − Ω|/Ω at T", &summary.omega_error);
    print_row("max|Â − A|/max|A| at T", &summary.a_error);

    let ok: Vec<&GyroscopeRun> = results[0].iter().filter_map(|r| r.as_ref().ok()).collect();
    std::fs::create_dir_all(&out)?;
    let settle: Vec<f64> = ok
        .iter()
        .map(|r| r.settle_time.unwrap_or(f64::INFINITY))
        .collect();
    let error: Vec<f64> = ok.iter().map(|r| r.omega_error * 100.0).collect();
    write_svg(
        &out.join("monte_carlo_settle_time.svg"),
        &settle,
        "Settle time of Ω̂, 2 % band",
        "t",
    )?;
    write_svg(
        &out.join("monte_carlo_omega_error.svg"),
        &error,
        "Final error of Ω̂",
        "(Ω̂ − Ω)/Ω at T, %",
    )?;
    println!(
        "\nwrote {}/monte_carlo_settle_time.svg and monte_carlo_omega_error.svg",
        out.display()
    );
    Ok(())
}

fn print_row(name: &str, d: &Distribution) {
    println!(
        "  {name:32} median {:.4e}   5 % {:.4e}   95 % {:.4e}   (min {:.4e}, max {:.4e})",
        d.median, d.q05, d.q95, d.min, d.max
    );
}

fn write_svg(
    path: &std::path::Path,
    values: &[f64],
    caption: &str,
    x: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::write(path, histogram_svg(values, 30, caption, x)?)?;
    Ok(())
}

/// Every float of every run as bits, so that "identical" means bit-identical.
fn bit_pattern(runs: &[Result<GyroscopeRun, MonteCarloError>]) -> Vec<Option<[u64; 4]>> {
    runs.iter()
        .map(|r| {
            r.as_ref().ok().map(|r| {
                [
                    r.settle_time.map_or(u64::MAX, f64::to_bits),
                    r.omega_hat.to_bits(),
                    r.plant.wxy.to_bits(),
                    r.a_error.to_bits(),
                ]
            })
        })
        .collect()
}
