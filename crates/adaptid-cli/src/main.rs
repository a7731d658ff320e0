//! `adaptid`: the command line of the adaptid workspace.
//!
//! - `adaptid` (or `adaptid paper`) runs the source paper's gyroscope study and
//!   writes `summary.json` and `trajectory.csv` to `--out` (default `out/`).
//! - `adaptid simulate SCENARIO.toml` runs a plant, an identifier and an
//!   excitation described in a TOML file.
//! - `adaptid identify DATA.csv --config ID.toml` runs the online identifier
//!   over recorded samples.
//! - `adaptid validate DATA.csv --model MODEL.json` simulates an identified
//!   model on recorded data and reports its fit and the residual test.
//! - `adaptid montecarlo SCENARIO.toml --runs N --seed S` runs many noisy
//!   gyroscope identifications in parallel and writes their statistics; with
//!   `--shard I/K` one shard of them, and with `--emit-slurm DIR --shards K`
//!   the Slurm job scripts that run the K shards and merge them.
//! - `adaptid merge SHARD_DIR... --out DIR` merges the shards of a batch.
//!
//! Exit codes: 0 success; 1 the run stopped early (diverged, or a bad row
//! under the `stop` policy), or `identify` had fewer than two usable samples,
//! and what was computed is written, or `validate`'s model could not be
//! simulated over the log; 2 bad settings or files, or a run beyond the step,
//! row or run limits, nothing run. `validate` exits 0 with WARNING lines for
//! a poor fit or residuals that are not white.

mod commands;
mod confidence;
mod config;
mod error;
mod identifiability;
mod model;
mod model_file;
mod output;
mod prediction;
mod sized;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use commands::{identify, montecarlo, paper, simulate, validate};

/// Online adaptive identification: the MEMS gyroscope study of the source paper,
/// scenarios from TOML files and identification from recorded CSV data.
#[derive(Debug, Parser)]
#[command(
    name = "adaptid",
    version,
    about,
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Options of `paper`, the default command.
    #[command(flatten)]
    paper: paper::PaperArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Reproduce the paper's simulation study (the default command).
    Paper(paper::PaperArgs),
    /// Simulate a scenario: plant, parameterisation, law, excitation, noise, integrator.
    Simulate(simulate::SimulateArgs),
    /// Identify a plant from recorded samples (CSV) with the online identifier.
    Identify(identify::IdentifyArgs),
    /// Validate an identified model (model.json) on recorded data: fit and residual test.
    Validate(validate::ValidateArgs),
    /// Many identifications of the gyroscope with spread parameters and noise, in parallel.
    Montecarlo(montecarlo::MonteCarloArgs),
    /// Merge the shards of a Monte Carlo batch (`montecarlo --shard I/K`) into its files.
    Merge(commands::shard::MergeArgs),
}

/// The command line, with `adaptid montecarlo merge …` read as
/// `adaptid merge …`: both spellings name the one merge command (a
/// scenario file called `merge` is then given as `./merge`).
fn arguments() -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if args.get(1).is_some_and(|a| a == "montecarlo") && args.get(2).is_some_and(|a| a == "merge") {
        args.remove(1);
    }
    args
}

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so a closed pipe (`adaptid paper | head`) made
    // println! panic; the default ends the process as it does any Unix
    // filter. Every file is written before the report is printed.
    #[cfg(unix)]
    // SAFETY: called first, before any thread is started; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse_from(arguments());
    let result = match cli.command {
        Some(Command::Paper(args)) => paper::paper(&args),
        None => paper::paper(&cli.paper),
        Some(Command::Simulate(args)) => simulate::simulate(&args).map_err(|e| e.to_string()),
        Some(Command::Identify(args)) => identify::identify(&args).map_err(|e| e.to_string()),
        Some(Command::Validate(args)) => validate::validate(&args).map_err(|e| e.to_string()),
        Some(Command::Montecarlo(args)) => montecarlo::montecarlo(&args).map_err(|e| e.to_string()),
        Some(Command::Merge(args)) => commands::shard::merge(&args).map_err(|e| e.to_string()),
    };
    match result {
        Ok(code) => code,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}
