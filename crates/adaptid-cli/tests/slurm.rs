//! `adaptid montecarlo --emit-slurm DIR --shards K`: the job scripts of a batch
//! run as a Slurm job array and a dependent merge.
//!
//! Two kinds of test:
//! - the scripts run by bash as Slurm would run them (each array task with its
//!   `SLURM_ARRAY_TASK_ID`, then the merge), and the arguments refused: no
//!   cluster needed, part of `cargo test`;
//! - `a_ten_thousand_run_study_runs_on_slurm_…`: the batch submitted to a real
//!   Slurm cluster with the emitted submit.sh, one shard's job cancelled while
//!   it runs and submitted again, and the merge compared byte for byte with the
//!   single-machine run. It is `#[ignore]`d because it needs the engine: a
//!   controller and a node answering `sbatch`, `squeue` and `scontrol`
//!   (`scripts/slurm-local.sh start` starts one on this machine, and `.ci/run`
//!   runs this test with `--ignored` after it). Run without a cluster, it fails:
//!   it never passes by skipping.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::*;

const FILES: [&str; 5] = [
    "runs.csv",
    "summary.json",
    "settle_time.svg",
    "omega_error.svg",
    "a_error.svg",
];

fn same_files(a: &Path, b: &Path) {
    for name in FILES {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap_or_else(|e| panic!("{}: {e}", a.display())),
            std::fs::read(b.join(name)).unwrap_or_else(|e| panic!("{}: {e}", b.display())),
        );
        assert!(
            x == y,
            "{name} of {} differs from {}",
            b.display(),
            a.display()
        );
    }
}

/// `adaptid montecarlo study.toml --runs N --seed S` with `extra`, run in `dir`.
fn montecarlo(dir: &Path, runs: usize, seed: u64, extra: &[&str]) -> assert_cmd::assert::Assert {
    adaptid()
        .current_dir(dir)
        .args(["montecarlo", "study.toml", "--runs"])
        .arg(runs.to_string())
        .arg("--seed")
        .arg(seed.to_string())
        .args(extra)
        .assert()
}

/// A script of `dir/slurm` run by bash in `dir`, with `env`.
fn bash(dir: &Path, script: &str, env: &[(&str, &str)]) -> std::process::Output {
    let output = Command::new("bash")
        .arg(dir.join("slurm").join(script))
        .current_dir(dir)
        .envs(env.iter().copied())
        .output()
        .expect("bash runs");
    assert!(
        output.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

#[test]
fn the_emitted_scripts_run_by_bash_as_slurm_would_merge_into_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    file(dir, "study.toml", "t_end = 5.0\nsettle_band = 0.5\n");
    montecarlo(dir, 37, 11, &["--out", "single"]).success();
    let emitted = montecarlo(
        dir,
        37,
        11,
        &["--emit-slurm", "slurm", "--shards", "7", "--out", "merged"],
    )
    .success();
    let stdout = String::from_utf8_lossy(&emitted.get_output().stdout).to_string();
    assert!(stdout.contains("7 shards"), "{stdout}");
    let shards = std::fs::read_to_string(dir.join("slurm/shards.sbatch")).unwrap();
    assert!(shards.contains("#SBATCH --array=0-6\n"), "{shards}");
    assert!(dir.join("slurm/logs").is_dir(), "Slurm does not create it");
    // Without the array's task id, the script refuses to run.
    let status = Command::new("bash")
        .arg(dir.join("slurm/shards.sbatch"))
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    assert!(!status.status.success());
    assert!(String::from_utf8_lossy(&status.stderr).contains("submit this script with sbatch"));
    // Each task as Slurm runs it, in another order than the array's.
    for task in [3, 0, 6, 1, 5, 2, 4] {
        bash(
            dir,
            "shards.sbatch",
            &[
                ("SLURM_ARRAY_TASK_ID", &task.to_string()),
                ("SLURM_CPUS_PER_TASK", "1"),
            ],
        );
        assert!(dir.join(format!("slurm/shard-{task}/shard.json")).exists());
    }
    bash(dir, "merge.sbatch", &[]);
    same_files(&dir.join("single"), &dir.join("merged"));
}

#[test]
fn emit_slurm_refuses_a_shard_count_it_cannot_split_into() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    file(dir, "study.toml", "t_end = 5.0\n");
    for (k, runs) in [("0", 10), ("11", 10)] {
        let assert = montecarlo(dir, runs, 1, &["--emit-slurm", "slurm", "--shards", k]).code(2);
        let stderr = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
        assert!(
            stderr.contains("--shards") && stderr.contains("1 ..= N"),
            "{stderr}"
        );
    }
    // --shards only with --emit-slurm, --emit-slurm not with --shard.
    montecarlo(dir, 10, 1, &["--shards", "2"]).code(2);
    montecarlo(
        dir,
        10,
        1,
        &["--emit-slurm", "slurm", "--shards", "2", "--shard", "0/2"],
    )
    .code(2);
    // A bad scenario is refused before any script is written.
    file(dir, "study.toml", "t_end = -5.0\n");
    montecarlo(dir, 10, 1, &["--emit-slurm", "slurm", "--shards", "2"]).code(2);
    assert!(!dir.join("slurm").exists());
}

// ---- The batch on a real Slurm cluster ----

/// The output of a Slurm command, which must exist and succeed.
fn slurm(program: &str, args: &[&str]) -> String {
    let output = Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "`{program}` cannot be run ({e}): this test needs a Slurm cluster \
             (scripts/slurm-local.sh start), it does not skip without one"
            )
        });
    assert!(
        output.status.success(),
        "{program} {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).unwrap()
}

/// The state of each job (each task of an array) of job `id`, by task:
/// `(array task id or "", state)`, from `scontrol show job -o`.
fn states(id: &str) -> Vec<(String, String)> {
    slurm("scontrol", &["show", "job", "-o", id])
        .lines()
        .map(|line| {
            let field = |name: &str| {
                line.split_whitespace()
                    .find_map(|f| f.strip_prefix(name))
                    .unwrap_or("")
                    .to_string()
            };
            (field("ArrayTaskId="), field("JobState="))
        })
        .collect()
}

const ENDED: [&str; 9] = [
    "COMPLETED",
    "FAILED",
    "CANCELLED",
    "TIMEOUT",
    "NODE_FAIL",
    "OUT_OF_MEMORY",
    "BOOT_FAIL",
    "DEADLINE",
    "PREEMPTED",
];

/// Waits until `check(states)` holds for job `id`, for at most `limit`.
fn wait_for(id: &str, limit: Duration, what: &str, check: impl Fn(&[(String, String)]) -> bool) {
    let start = Instant::now();
    loop {
        let now = states(id);
        if check(&now) {
            return;
        }
        assert!(
            start.elapsed() < limit,
            "job {id}: not {what} after {limit:?}: {now:?}\n{}",
            slurm("squeue", &[])
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn wait_ended(id: &str) -> Vec<(String, String)> {
    wait_for(id, Duration::from_secs(3600), "ended", |s| {
        s.iter().all(|(_, state)| ENDED.contains(&state.as_str()))
    });
    states(id)
}

/// Submits with the emitted submit.sh (with its `array` argument, if any) in
/// `dir`; returns the job ids of the array and of the merge.
fn submit(dir: &Path, array: Option<&str>, jobs: &mut Jobs) -> (String, String) {
    let script = dir.join("slurm/submit.sh");
    let mut args = vec![script.to_str().unwrap()];
    args.extend(array);
    let out = slurm("bash", &args);
    // "shards job 12 (array 0-7), merge job 13"
    let words: Vec<&str> = out.split_whitespace().collect();
    let (shards, merge) = (words[2].to_string(), words[words.len() - 1].to_string());
    assert!(
        shards.parse::<u64>().is_ok() && merge.parse::<u64>().is_ok(),
        "{out}"
    );
    jobs.0.extend([shards.clone(), merge.clone()]);
    (shards, merge)
}

/// Jobs the test submitted, cancelled if it ends early.
struct Jobs(Vec<String>);

impl Drop for Jobs {
    fn drop(&mut self) {
        if std::thread::panicking() && !self.0.is_empty() {
            let _ = Command::new("scancel").args(&self.0).status();
        }
    }
}

/// 10⁴ identifications of the shipped example scenario (T = 40, the docs'
/// study), seed 2024, as K = 8 array tasks of 1 250 runs on one CPU each;
/// task 1 is cancelled while it runs (`scancel` on that array task), which
/// makes the merge job's `afterok` dependency impossible, so Slurm cancels it;
/// `submit.sh 1` then runs that shard and a new merge job; the merged files
/// are those of the single-machine run byte for byte.
#[test]
#[ignore = "needs a running Slurm cluster (scripts/slurm-local.sh start); .ci/run runs it with --ignored"]
fn a_ten_thousand_run_study_runs_on_slurm_with_a_shard_killed_and_resubmitted() {
    const RUNS: usize = 10_000;
    const SEED: u64 = 2024;
    const K: usize = 8;
    let version = slurm("sbatch", &["--version"]);
    let nodes = slurm("sinfo", &["-h", "-o", "%D %t"]);
    eprintln!("{} nodes: {nodes}", version.trim());
    let mut jobs = Jobs(Vec::new());

    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    std::fs::copy(
        root().join("examples/montecarlo/gyroscope.toml"),
        dir.join("study.toml"),
    )
    .unwrap();
    montecarlo(
        dir,
        RUNS,
        SEED,
        &[
            "--emit-slurm",
            "slurm",
            "--shards",
            &K.to_string(),
            "--out",
            "merged",
        ],
    )
    .success();

    let started = Instant::now();
    let (shards, merge) = submit(dir, None, &mut jobs);
    // Task 1 is cancelled mid-run: once it runs, and before it writes shard.json.
    let victim = "1";
    wait_for(&shards, Duration::from_secs(600), "running task 1", |s| {
        s.iter().any(|(t, state)| t == victim && state == "RUNNING")
    });
    std::thread::sleep(Duration::from_secs(2));
    let shard_json = dir.join(format!("slurm/shard-{victim}/shard.json"));
    assert!(!shard_json.exists(), "task 1 ended before it was cancelled");
    slurm("scancel", &[&format!("{shards}_{victim}")]);

    let ended = wait_ended(&shards);
    assert_eq!(ended.len(), K, "{ended:?}");
    for (task, state) in &ended {
        let expected = if task == victim {
            "CANCELLED"
        } else {
            "COMPLETED"
        };
        assert_eq!(state, expected, "task {task}: {ended:?}");
    }
    // The merge never ran: its dependency can no longer be satisfied.
    let merge_state = wait_ended(&merge);
    assert_eq!(merge_state[0].1, "CANCELLED", "{merge_state:?}");
    assert!(!dir.join("merged/summary.json").exists());
    assert!(!shard_json.exists(), "the cancelled task wrote no shard");
    // A merge by hand names the shard that is not there.
    let folders: Vec<PathBuf> = (0..K)
        .map(|i| dir.join(format!("slurm/shard-{i}")))
        .collect();
    let refused = adaptid()
        .arg("merge")
        .args(&folders)
        .arg("--out")
        .arg(dir.join("by-hand"))
        .assert()
        .code(2);
    let stderr = String::from_utf8_lossy(&refused.get_output().stderr).to_string();
    assert!(stderr.contains(&format!("shard-{victim}")), "{stderr}");

    // Task 1 again, and a merge after it.
    let (again, merge) = submit(dir, Some(victim), &mut jobs);
    let ended = wait_ended(&again);
    assert_eq!(ended, vec![(victim.to_string(), "COMPLETED".to_string())]);
    let merge_state = wait_ended(&merge);
    assert_eq!(merge_state[0].1, "COMPLETED", "{merge_state:?}");
    let on_slurm = started.elapsed();
    let log = std::fs::read_to_string(dir.join("slurm/logs/merge.out")).unwrap();
    assert!(log.contains(&format!("{RUNS} runs (seed {SEED})")), "{log}");

    let started = Instant::now();
    montecarlo(dir, RUNS, SEED, &["--out", "single"]).success();
    let single = started.elapsed();
    eprintln!(
        "{RUNS} runs: {on_slurm:.1?} on Slurm in {K} shards with one run twice, {single:.1?} in one run"
    );
    same_files(&dir.join("single"), &dir.join("merged"));
    assert_eq!(
        read_json(&dir.join("merged/summary.json"))["runs"],
        RUNS as u64
    );
}
