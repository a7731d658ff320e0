//! `adaptid montecarlo SCENARIO.toml --runs N --seed S --emit-slurm DIR --shards K`:
//! the batch as a Slurm job array of K shards and a merge job, written as job
//! scripts instead of run.
//!
//! The scripts are emitted rather than shipped as a template to fill in: the
//! values that must agree between the array and the shards (K in
//! `--array=0-(K-1)` and in `--shard I/K`, N, S, the scenario, the folders)
//! are written by the program from one set of arguments, after the scenario
//! and the batch's size were checked as `montecarlo` checks them; a template
//! would leave each of them to be typed twice by hand.
//!
//! DIR then holds:
//! - `shards.sbatch`: the array `--array=0-(K-1)`; task I runs
//!   `adaptid montecarlo … --shard I/K --out DIR/shard-I`, I being
//!   `$SLURM_ARRAY_TASK_ID`, on `--cpus-per-task` = `--threads` (1 by default);
//! - `merge.sbatch`: `adaptid merge DIR/shard-0 … DIR/shard-(K-1) --out OUT`;
//! - `submit.sh [ARRAY]`: submits the array (all of it, or the indices ARRAY
//!   in sbatch's syntax, e.g. `3,5`, to run failed shards again) and a merge
//!   job with `--dependency=afterok:` on it, and prints both job ids;
//! - `logs/`: each task's output, `shard-I.out`, and the merge's, `merge.out`.
//!
//! Both jobs `cd` to the folder `--emit-slurm` was run from, and the scenario
//! is passed as it was given: summary.json records the scenario file as given,
//! so the merged files are those of `adaptid montecarlo SCENARIO.toml --runs N
//! --seed S` run in that folder, byte for byte. The program is the absolute
//! path of the running `adaptid`, and the folders are absolute: the nodes must
//! see the same file system, as on any cluster with shared home or project
//! folders.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use super::montecarlo::MonteCarloArgs;
use crate::error::CliError;
use crate::output;

/// The job scripts `--emit-slurm` writes, in the order it writes them.
pub const SCRIPTS: [&str; 3] = ["shards.sbatch", "merge.sbatch", "submit.sh"];

/// What the job scripts are made of.
#[derive(Debug, Clone)]
pub struct SlurmBatch {
    /// The `adaptid` program the jobs run (absolute).
    pub program: PathBuf,
    /// The folder the jobs run in: where `--emit-slurm` was run (absolute).
    pub workdir: PathBuf,
    /// The scenario file as given (relative to `workdir`, or absolute).
    pub scenario: PathBuf,
    /// N.
    pub runs: usize,
    /// S.
    pub seed: u64,
    /// K, the array tasks.
    pub shards: usize,
    /// CPUs of each task, its `--threads`.
    pub cpus: usize,
    /// The folder of the scripts, the shards and the logs (absolute).
    pub dir: PathBuf,
    /// The merged batch's folder (absolute).
    pub out: PathBuf,
    /// Extra `#SBATCH` options of both jobs (`--partition=…`, `--time=…`).
    pub options: Vec<String>,
}

fn argument(message: String) -> CliError {
    CliError::Argument {
        name: "--emit-slurm",
        message,
    }
}

/// `path` as text for the scripts, refused if it is not UTF-8.
fn text(path: &Path) -> Result<&str, CliError> {
    path.to_str()
        .ok_or_else(|| argument(format!("{} is not UTF-8", path.display())))
}

/// `value` for an `#SBATCH` line, which sbatch reads without a shell: refused
/// with characters it would split on or expand (`%` in an output file name).
fn directive<'a>(what: &str, value: &'a str) -> Result<&'a str, CliError> {
    match value
        .chars()
        .find(|c| c.is_whitespace() || c.is_control() || "'\"\\%#$`".contains(*c))
    {
        Some(c) => Err(argument(format!(
            "{what} `{value}` has {c:?}, which an #SBATCH line cannot hold: use a folder (or option) without it"
        ))),
        None => Ok(value),
    }
}

/// `value` quoted for bash: in single quotes, each `'` written as `'\''`.
fn quote(value: &str) -> String {
    format!("'{}'", value.replace('\'', r"'\''"))
}

/// `path` made absolute against `base` (not resolved: the folders need not exist yet).
fn absolute(base: &Path, path: &Path) -> PathBuf {
    if path.is_absolute() {
        path.to_path_buf()
    } else {
        base.join(path)
    }
}

impl SlurmBatch {
    /// The batch of `montecarlo`'s arguments with `--emit-slurm dir --shards shards`.
    pub fn new(args: &MonteCarloArgs, dir: &Path, shards: usize) -> Result<Self, CliError> {
        if shards == 0 || shards > args.runs {
            return Err(CliError::Argument {
                name: "--shards",
                message: format!("{shards} shards of {} runs: K must be 1 ..= N", args.runs),
            });
        }
        let workdir = std::env::current_dir().map_err(|source| CliError::Io {
            path: PathBuf::from("."),
            action: "cannot read the current folder",
            source,
        })?;
        let program = std::env::current_exe().map_err(|source| CliError::Io {
            path: PathBuf::from("adaptid"),
            action: "cannot find the running program",
            source,
        })?;
        Ok(Self {
            program,
            scenario: args.scenario.clone(),
            runs: args.runs,
            seed: args.seed,
            shards,
            cpus: args.threads.unwrap_or(1),
            dir: absolute(&workdir, dir),
            out: absolute(&workdir, &args.out),
            workdir,
            options: args.sbatch.clone(),
        })
    }

    /// The `#SBATCH` lines common to both jobs: the folder, the extra options.
    fn common(&self) -> Result<String, CliError> {
        let mut lines = format!(
            "#SBATCH --chdir={}\n",
            directive("the current folder", text(&self.workdir)?)?
        );
        for option in &self.options {
            if !option.starts_with('-') {
                return Err(CliError::Argument {
                    name: "--sbatch",
                    message: format!(
                        "`{option}` is not an sbatch option (such as --partition=short)"
                    ),
                });
            }
            lines += &format!("#SBATCH {}\n", directive("the sbatch option", option)?);
        }
        Ok(lines)
    }

    /// shards.sbatch.
    pub fn shards_script(&self) -> Result<String, CliError> {
        let dir = text(&self.dir)?;
        let (k, last) = (self.shards, self.shards - 1);
        Ok(format!(
            "#!/bin/bash
# Shards of a Monte Carlo batch: {n} runs of {scenario}, seed {seed}, in {k} shards.
# Task I runs the shard I/{k} into shard-I next to this script. Submit with
# submit.sh (which adds the merge job), or by hand: `sbatch shards.sbatch`, or
# `sbatch --array=3,5 shards.sbatch` to run shards 3 and 5 again.
#SBATCH --job-name=adaptid-shards
#SBATCH --array=0-{last}
#SBATCH --cpus-per-task={cpus}
#SBATCH --output={logs}/shard-%a.out
{common}set -euo pipefail
: \"${{SLURM_ARRAY_TASK_ID:?submit this script with sbatch: it is a job array}}\"
cd {workdir}
exec {program} montecarlo {scenario_q} --runs {n} --seed {seed} \\
  --threads \"${{SLURM_CPUS_PER_TASK:-{cpus}}}\" \\
  --shard \"${{SLURM_ARRAY_TASK_ID}}/{k}\" --out {dir_q}/shard-\"${{SLURM_ARRAY_TASK_ID}}\"
",
            n = self.runs,
            scenario = text(&self.scenario)?.replace('\n', " "),
            seed = self.seed,
            cpus = self.cpus,
            logs = directive("the --emit-slurm folder", dir)?.to_string() + "/logs",
            common = self.common()?,
            workdir = quote(text(&self.workdir)?),
            program = quote(text(&self.program)?),
            scenario_q = quote(text(&self.scenario)?),
            dir_q = quote(dir),
        ))
    }

    /// merge.sbatch.
    pub fn merge_script(&self) -> Result<String, CliError> {
        let dir = text(&self.dir)?;
        Ok(format!(
            "#!/bin/bash
# The merge of the {k} shards of shards.sbatch into {out}: submit it with
# --dependency=afterok:<the array's job id> (submit.sh does). A shard that
# failed makes the dependency impossible, and Slurm then cancels this job.
#SBATCH --job-name=adaptid-merge
#SBATCH --cpus-per-task=1
#SBATCH --kill-on-invalid-dep=yes
#SBATCH --output={logs}/merge.out
{common}set -euo pipefail
cd {workdir}
exec {program} merge {dir_q}/shard-{{0..{last}}} --out {out_q}
",
            k = self.shards,
            last = self.shards - 1,
            out = text(&self.out)?.replace('\n', " "),
            logs = directive("the --emit-slurm folder", dir)?.to_string() + "/logs",
            common = self.common()?,
            workdir = quote(text(&self.workdir)?),
            program = quote(text(&self.program)?),
            dir_q = quote(dir),
            out_q = quote(text(&self.out)?),
        ))
    }

    /// submit.sh.
    pub fn submit_script(&self) -> Result<String, CliError> {
        Ok(format!(
            "#!/bin/bash
# Submits the shards of the batch and the merge job that runs once they all
# succeeded; prints the two job ids. With an argument, only those array tasks
# (sbatch's --array syntax, e.g. `submit.sh 3,5`) are submitted, to run failed
# shards again: the merge then waits for them, and reads the others from the
# earlier run.
set -euo pipefail
here={dir}
array=\"${{1:-0-{last}}}\"
shards=\"$(sbatch --parsable --array=\"${{array}}\" \"${{here}}/shards.sbatch\")\"
shards=\"${{shards%%;*}}\"
merge=\"$(sbatch --parsable --dependency=afterok:\"${{shards}}\" \"${{here}}/merge.sbatch\")\"
merge=\"${{merge%%;*}}\"
echo \"shards job ${{shards}} (array ${{array}}), merge job ${{merge}}\"
",
            dir = quote(text(&self.dir)?),
            last = self.shards - 1,
        ))
    }

    /// Writes the scripts and the logs folder into `self.dir`.
    pub fn write(&self) -> Result<(), CliError> {
        let scripts = [
            self.shards_script()?,
            self.merge_script()?,
            self.submit_script()?,
        ];
        output::create_dir(&self.dir.join("logs"))?;
        for (name, script) in SCRIPTS.iter().zip(scripts) {
            let path = self.dir.join(name);
            std::fs::write(&path, script).map_err(|e| CliError::write(&path, e))?;
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755))
                    .map_err(|e| CliError::write(&path, e))?;
            }
        }
        Ok(())
    }
}

/// Runs `montecarlo --emit-slurm dir --shards shards` once the scenario and
/// the batch are checked: writes the scripts and says how to submit them.
pub fn emit(args: &MonteCarloArgs, dir: &Path, shards: usize) -> Result<ExitCode, CliError> {
    let batch = SlurmBatch::new(args, dir, shards)?;
    batch.write()?;
    println!(
        "montecarlo: {} runs (seed {}) as a Slurm array of {} shards of {}..{} runs, {} CPU each; wrote {} in {}\n  submit: {}",
        batch.runs,
        batch.seed,
        batch.shards,
        batch.runs / batch.shards,
        batch.runs.div_ceil(batch.shards),
        batch.cpus,
        SCRIPTS.join(", "),
        batch.dir.display(),
        batch.dir.join("submit.sh").display()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch() -> SlurmBatch {
        SlurmBatch {
            program: "/opt/adaptid/bin/adaptid".into(),
            workdir: "study".into(),
            scenario: "it's.toml".into(),
            runs: 10_000,
            seed: 2024,
            shards: 8,
            cpus: 2,
            dir: "study/slurm".into(),
            out: "study/merged".into(),
            options: vec!["--partition=short".into(), "--time=00:30:00".into()],
        }
    }

    #[test]
    fn the_array_and_the_shard_option_share_k() {
        let script = batch().shards_script().unwrap();
        assert!(script.contains("#SBATCH --array=0-7\n"), "{script}");
        assert!(script.contains("--shard \"${SLURM_ARRAY_TASK_ID}/8\""));
        assert!(script.contains("#SBATCH --cpus-per-task=2\n"));
        assert!(script.contains("#SBATCH --partition=short\n#SBATCH --time=00:30:00\n"));
        assert!(script.contains("--runs 10000 --seed 2024"));
        // The scenario's quote is escaped for bash.
        assert!(
            script.contains(r"montecarlo 'it'\''s.toml' --runs"),
            "{script}"
        );
        // Every #SBATCH line comes before the first command.
        let first_command = script.find("set -euo").unwrap();
        assert!(script.rfind("#SBATCH").unwrap() < first_command);
    }

    #[test]
    fn the_merge_reads_every_shard_and_is_cancelled_if_one_fails() {
        let script = batch().merge_script().unwrap();
        assert!(script.contains("merge 'study/slurm'/shard-{0..7} --out 'study/merged'"));
        assert!(script.contains("#SBATCH --kill-on-invalid-dep=yes\n"));
        let submit = batch().submit_script().unwrap();
        assert!(submit.contains("array=\"${1:-0-7}\""));
        assert!(submit.contains("--dependency=afterok:\"${shards}\""));
    }

    #[test]
    fn a_folder_an_sbatch_line_cannot_hold_is_refused() {
        let mut b = batch();
        b.dir = "my study".into();
        let e = b.shards_script().unwrap_err().to_string();
        assert!(e.contains("--emit-slurm") && e.contains("my study"), "{e}");
        let mut b = batch();
        b.options = vec!["partition=short".into()];
        let e = b.merge_script().unwrap_err().to_string();
        assert!(
            e.contains("--sbatch") && e.contains("partition=short"),
            "{e}"
        );
    }
}
