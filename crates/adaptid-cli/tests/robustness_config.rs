//! Bad settings in the files of every run-time-sized path: matrices of the
//! wrong size or shape, A_m not Hurwitz, Q, P and Γ not symmetric positive
//! definite, steps and horizons that are not positive, lists of the wrong
//! length, sizes beyond the supported ones, unknown columns. Each is refused
//! before anything runs (exit 2) with an error that names the file and the key
//! (or the quantity the core checked), and no case panics.
//!
//! The valid example files are edited one key at a time; scenarios are checked
//! with `simulate --check`, identification files by `identify` on a short
//! record. The test prints (with `--nocapture`) its counts and asserts them.

mod common;

use std::path::Path;
use std::time::Duration;

use common::*;

/// `text` with the line of `key` in `[table]` replaced by `line` (or `line`
/// added at the table's start if the key is absent; `table` "" is the top).
fn with_line(text: &str, table: &str, key: &str, line: &str) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut current = String::new();
    let mut done = false;
    let header = format!("[{table}]");
    for l in text.lines() {
        let trimmed = l.trim();
        if trimmed.starts_with('[') {
            current = trimmed.split('#').next().unwrap().trim().to_string();
            out.push(l.to_string());
            if !done && current == header && !text_has_key(text, &header, key) {
                out.push(line.to_string());
                done = true;
            }
            continue;
        }
        let in_table = if table.is_empty() {
            current.is_empty()
        } else {
            current == header
        };
        let is_key = trimmed
            .strip_prefix(key)
            .is_some_and(|r| r.trim_start().starts_with('='));
        if !done && in_table && is_key {
            out.push(line.to_string());
            done = true;
        } else {
            out.push(l.to_string());
        }
    }
    assert!(done, "no [{table}] in the file for {key}");
    out.join("\n") + "\n"
}

fn text_has_key(text: &str, header: &str, key: &str) -> bool {
    let mut current = String::new();
    text.lines().any(|l| {
        let t = l.trim();
        if t.starts_with('[') {
            current = t.split('#').next().unwrap().trim().to_string();
            return false;
        }
        current == header
            && t.strip_prefix(key)
                .is_some_and(|r| r.trim_start().starts_with('='))
    })
}

/// Counts of one test.
#[derive(Default)]
struct Tally {
    tried: usize,
    rejected: usize,
    panicked: usize,
    wrong: Vec<String>,
}

impl Tally {
    /// Runs `command`; the case passes if it exits 2 and stderr names `file`
    /// and holds `expected`.
    fn case(&mut self, what: &str, command: &mut assert_cmd::Command, file: &str, expected: &str) {
        self.tried += 1;
        let output = command.timeout(Duration::from_secs(60)).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        if output.status.code() == Some(101) || stderr.contains("panicked") {
            self.panicked += 1;
        } else if output.status.code() == Some(2)
            && stderr.contains(file)
            && stderr.contains(expected)
        {
            self.rejected += 1;
        } else {
            self.wrong.push(format!(
                "{what}: exit {:?}, wanted 2 with `{expected}`: {stderr}",
                output.status.code()
            ));
        }
    }

    fn finish(&self, name: &str) {
        println!(
            "robustness config/{name}: tried {}, rejected naming the key or quantity {}, panicked {}",
            self.tried, self.rejected, self.panicked
        );
        assert_eq!(self.panicked, 0);
        assert!(self.wrong.is_empty(), "{:#?}", self.wrong);
        assert_eq!(self.rejected, self.tried);
    }
}

fn check_scenario(dir: &Path, text: &str) -> assert_cmd::Command {
    let path = file(dir, "scenario.toml", text);
    let mut c = adaptid();
    c.arg("simulate").arg(path).arg("--check");
    c
}

/// (table, key, replacement line, what the error must say) on
/// examples/scenarios/oscillator.toml: n = 2, m = 1, p = 4.
const SCENARIO_CASES: &[(&str, &str, &str, &str)] = &[
    ("plant", "a", "a = [[0.0, 1.0]]", "`plant.a`"),
    (
        "plant",
        "a",
        "a = [[0.0, 1.0, 2.0], [1.0, 2.0, 3.0]]",
        "`plant.a`",
    ),
    ("plant", "a", "a = [[0.0, 1.0], [-4.0]]", "`plant.a`"),
    ("plant", "a", "a = [[0.0, nan], [-4.0, -0.4]]", "`plant.a`"),
    ("plant", "a", "a = []", "`plant"),
    ("plant", "b", "b = [[0.0], [1.0], [2.0]]", "`plant.b`"),
    ("plant", "b", "b = [[0.0, 1.0], [1.0]]", "`plant.b`"),
    ("plant", "b", "b = [[0.0], [inf]]", "`plant.b`"),
    (
        "identifier",
        "a_m",
        "a_m = [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]",
        "`identifier.a_m`",
    ),
    (
        "identifier",
        "a_m",
        "a_m = [-1.0, -2.0, -3.0]",
        "`identifier.a_m`",
    ),
    (
        "identifier",
        "a_m",
        "a_m = [[-1.0, 0.0], [5.0]]",
        "`identifier.a_m`",
    ),
    ("identifier", "a_m", "a_m = 1.0", "A_m is not Hurwitz"),
    ("identifier", "a_m", "a_m = 0.0", "A_m is not Hurwitz"),
    (
        "identifier",
        "a_m",
        "a_m = [[-1.0, 0.0], [0.0, 2.0]]",
        "A_m is not Hurwitz",
    ),
    ("identifier", "a_m", "a_m = nan", "`identifier.a_m`"),
    (
        "identifier",
        "q",
        "q = [1.0, -1.0]",
        "Q is not positive definite",
    ),
    ("identifier", "q", "q = 0.0", "Q is not positive definite"),
    (
        "identifier",
        "q",
        "q = [[1.0, 0.5], [0.0, 1.0]]",
        "Q is not symmetric",
    ),
    ("identifier", "q", "q = [[1.0, 0.0, 0.0]]", "`identifier.q`"),
    ("identifier", "q", "q = nan", "`identifier.q`"),
    (
        "identifier",
        "q",
        "p = [[1.0, 2.0], [2.0, 1.0]]",
        "P is not positive definite",
    ),
    (
        "identifier",
        "q",
        "p = [[1.0, 0.1], [0.0, 1.0]]",
        "P is not symmetric",
    ),
    ("identifier", "q", "p = [1.0, 2.0, 3.0]", "`identifier.p`"),
    (
        "identifier",
        "q",
        "theta0 = [1.0, 2.0]",
        "`identifier.theta0`",
    ),
    (
        "identifier",
        "q",
        "theta0 = [1.0, 2.0, nan, 0.0]",
        "`identifier.theta0`",
    ),
    ("identifier", "q", "x_hat0 = [1.0]", "`identifier.x_hat0`"),
    ("identifier", "q", "a_hat0 = [[1.0]]", "`identifier.a_hat0`"),
    ("law", "gamma", "gamma = -1.0", "Γ"),
    ("law", "gamma", "gamma = 0.0", "Γ"),
    ("law", "gamma", "gamma = inf", "Γ"),
    ("law", "gamma", "gamma = [1.0, 2.0]", "`law.gamma`"),
    ("law", "gamma", "gamma = [1.0, 2.0, -3.0, 4.0]", "Γ"),
    (
        "law",
        "gamma",
        "gamma = [[1.0, 2.0], [2.0, 1.0]]",
        "`law.gamma`",
    ),
    ("simulation", "dt", "dt = 0.0", "`simulation.dt`"),
    ("simulation", "dt", "dt = -0.01", "`simulation.dt`"),
    ("simulation", "dt", "dt = nan", "`simulation.dt`"),
    ("simulation", "dt", "dt = inf", "`simulation.dt`"),
    ("simulation", "dt", "dt = 1e-12", "`simulation.dt`"),
    ("simulation", "t_end", "t_end = 0.0", "`simulation.t_end`"),
    (
        "simulation",
        "t_end",
        "t_end = -200.0",
        "`simulation.t_end`",
    ),
    ("simulation", "t_end", "t_end = nan", "`simulation.t_end`"),
    (
        "simulation",
        "record_every",
        "record_every = 0.0",
        "`simulation.record_every`",
    ),
    (
        "simulation",
        "record_every",
        "record_every = -1.0",
        "`simulation.record_every`",
    ),
    (
        "simulation",
        "integrator",
        "integrator = \"rk5\"",
        "unknown variant `rk5`",
    ),
    ("simulation", "integrator", "x0 = [1.0]", "`simulation.x0`"),
    (
        "simulation",
        "integrator",
        "x0 = [1.0, nan]",
        "`simulation.x0`",
    ),
    (
        "parameterisation",
        "type",
        "type = \"masked\"\nunknown = [\"A[2][0]\"]",
        "`parameterisation.unknown[0]`",
    ),
    (
        "parameterisation",
        "type",
        "type = \"masked\"\nunknown = [\"A[1][0]\", \"A[1][0]\"]",
        "`parameterisation.unknown[1]`",
    ),
    (
        "parameterisation",
        "type",
        "type = \"masked\"\nunknown = [\"C[0][0]\"]",
        "`parameterisation.unknown[0]`",
    ),
    (
        "parameterisation",
        "type",
        "type = \"full_matrix\"\nb = [[1.0]]",
        "`parameterisation.b`",
    ),
    (
        "parameterisation",
        "type",
        "type = \"affine\"\ndirections = [{ a = [[1.0]] }]",
        "`parameterisation.directions",
    ),
    // A parameter's name cannot be one of estimates.csv's own columns.
    (
        "parameterisation",
        "type",
        "type = \"affine\"\ndirections = [{ name = \"t\", a = [[1.0, 0.0], [0.0, 0.0]] }]",
        "`parameterisation.directions[0].name`: `t` cannot name a parameter",
    ),
    (
        "parameterisation",
        "type",
        "type = \"affine\"\ndirections = [{ name = \"eps_x0\", a = [[1.0, 0.0], [0.0, 0.0]] }]",
        "`parameterisation.directions[0].name`: `eps_x0` cannot name a parameter",
    ),
    (
        "parameterisation",
        "type",
        "type = \"affine\"\ndirections = [{ name = \"\", a = [[1.0, 0.0], [0.0, 0.0]] }]",
        "`parameterisation.directions[0].name`",
    ),
];

#[test]
fn scenario_settings_of_the_wrong_size_or_value_are_refused_with_their_key() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(root().join("examples/scenarios/oscillator.toml")).unwrap();
    let mut tally = Tally::default();
    for &(table, key, line, expected) in SCENARIO_CASES {
        let text = with_line(&base, table, key, line);
        tally.case(
            &format!("[{table}] {line}"),
            &mut check_scenario(dir.path(), &text),
            "scenario.toml",
            expected,
        );
    }
    // Two excitation channels for one input; none at all.
    let doubled = base.replace(
        "[[excitation]]",
        "[[excitation]]\ntype = \"sinusoid\"\namplitude = 1.0\nfrequency = 1.0\n\n[[excitation]]",
    );
    tally.case(
        "two channels",
        &mut check_scenario(dir.path(), &doubled),
        "scenario.toml",
        "`excitation`",
    );
    // Noise σ per state, of the wrong length or negative.
    for noise in ["std = [0.1]", "std = -0.1", "std = [0.1, nan]"] {
        let text = format!("{base}\n[noise]\n{noise}\nseed = 1\n");
        tally.case(
            noise,
            &mut check_scenario(dir.path(), &text),
            "scenario.toml",
            "`noise.std`",
        );
    }
    // Sizes beyond the supported 64 states and 32 inputs.
    let big = format!(
        "a = [{}]",
        vec![format!("[{}]", ["0.0"; 65].join(", ")); 65].join(", ")
    );
    let text = with_line(&base, "plant", "a", &big);
    tally.case(
        "65 states",
        &mut check_scenario(dir.path(), &text),
        "scenario.toml",
        "states",
    );
    tally.finish("scenario settings (simulate --check), one key at a time");
}

/// (table, key, replacement line, what the error must say) on
/// examples/identify/oscillator.toml with examples/data/oscillator_bad_rows.csv.
const IDENTIFY_CASES: &[(&str, &str, &str, &str)] = &[
    (
        "parameterisation",
        "b",
        "b = [[0.0], [1.0], [2.0]]",
        "`parameterisation.b`",
    ),
    (
        "parameterisation",
        "b",
        "b = [[0.0, 1.0], [1.0, 0.0]]",
        "`parameterisation.b`",
    ),
    (
        "parameterisation",
        "b",
        "b = [[0.0], [nan]]",
        "`parameterisation.b`",
    ),
    (
        "data",
        "states",
        "states = [\"x0\"]",
        "`parameterisation.b`",
    ),
    (
        "data",
        "states",
        "states = [\"x0\", \"x1\", \"x2\"]",
        "`parameterisation.b`",
    ),
    ("data", "states", "states = []", "`data`"),
    ("data", "inputs", "inputs = []", "`data`"),
    (
        "data",
        "states",
        // One state beyond the 64 a log may have.
        "states = [\"s0\", \"s1\", \"s2\", \"s3\", \"s4\", \"s5\", \"s6\", \"s7\", \"s8\", \"s9\", \"s10\", \"s11\", \"s12\", \"s13\", \"s14\", \"s15\", \"s16\", \"s17\", \"s18\", \"s19\", \"s20\", \"s21\", \"s22\", \"s23\", \"s24\", \"s25\", \"s26\", \"s27\", \"s28\", \"s29\", \"s30\", \"s31\", \"s32\", \"s33\", \"s34\", \"s35\", \"s36\", \"s37\", \"s38\", \"s39\", \"s40\", \"s41\", \"s42\", \"s43\", \"s44\", \"s45\", \"s46\", \"s47\", \"s48\", \"s49\", \"s50\", \"s51\", \"s52\", \"s53\", \"s54\", \"s55\", \"s56\", \"s57\", \"s58\", \"s59\", \"s60\", \"s61\", \"s62\", \"s63\", \"s64\"]",
        "`data`",
    ),
    (
        "data",
        "states",
        "states = [\"x0\", \"x9\"]",
        "missing column `x9`",
    ),
    ("data", "time", "time = \"time\"", "missing column `time`"),
    // A column named twice: one quantity taken for two.
    (
        "data",
        "states",
        "states = [\"x0\", \"x0\", \"x2\"]",
        "`data.states[1]`: column `x0` is listed twice (entries 0 and 1)",
    ),
    (
        "data",
        "states",
        "states = [\"x1\", \"x1\"]",
        "`data.states[1]`: column `x1` is listed twice",
    ),
    (
        "data",
        "inputs",
        "inputs = [\"u0\", \"u0\"]",
        "`data.inputs[1]`: column `u0` is listed twice",
    ),
    (
        "data",
        "states",
        "states = [\"t\", \"x1\"]",
        "`data.states[0]`: column `t` is also the time column (`data.time`)",
    ),
    (
        "data",
        "inputs",
        "inputs = [\"t\"]",
        "`data.inputs[0]`: column `t` is also the time column (`data.time`)",
    ),
    (
        "data",
        "time",
        "time = \"x1\"",
        "`data.states[1]`: column `x1` is also the time column (`data.time`)",
    ),
    (
        "data",
        "inputs",
        "inputs = [\"x1\"]",
        "`data.inputs[0]`: column `x1` is also a state (`data.states[1]`)",
    ),
    ("data", "max_gap", "max_gap = -0.1", "`data.max_gap`"),
    ("data", "max_gap", "max_gap = 0.0", "`data.max_gap`"),
    ("data", "max_gap", "max_gap = nan", "`data.max_gap`"),
    (
        "data",
        "gap",
        "gap = \"ignore\"",
        "unknown variant `ignore`",
    ),
    (
        "data",
        "bad_sample",
        "bad_sample = \"reset\"",
        "unknown variant `reset`",
    ),
    (
        "data",
        "gap",
        "saturation = { limit = 0.0 }",
        "`data.saturation.limit`",
    ),
    (
        "data",
        "gap",
        "saturation = { limit = -1.0 }",
        "`data.saturation.limit`",
    ),
    (
        "data",
        "gap",
        "saturation = { limit = nan }",
        "`data.saturation.limit`",
    ),
    (
        "data",
        "gap",
        "saturation = { limit = 1.0, columns = [\"t\"] }",
        "`data.saturation.columns`",
    ),
    (
        "data",
        "gap",
        "saturation = { limt = 1.0 }",
        "unknown field `limt`",
    ),
    ("identifier", "a_m", "a_m = [[-2.0]]", "`identifier.a_m`"),
    ("identifier", "a_m", "a_m = 2.0", "A_m is not Hurwitz"),
    ("identifier", "q", "q = -1.0", "Q is not positive definite"),
    ("law", "gamma", "gamma = -20.0", "Γ"),
    (
        "run",
        "record_every",
        "record_every = 0",
        "`run.record_every`",
    ),
    ("run", "record_every", "record_every = -1", "invalid value"),
    (
        "run",
        "update",
        "update = \"cubic\"",
        "unknown variant `cubic`",
    ),
];

#[test]
fn identification_settings_of_the_wrong_size_or_value_are_refused_with_their_key() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(root().join("examples/identify/oscillator.toml")).unwrap();
    let data = root().join("examples/data/oscillator_bad_rows.csv");
    let mut tally = Tally::default();
    for &(table, key, line, expected) in IDENTIFY_CASES {
        let text = with_line(&base, table, key, line);
        let config = file(dir.path(), "id.toml", &text);
        let mut c = adaptid();
        c.arg("identify")
            .arg(&data)
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(dir.path().join("out"));
        // A missing column is located in the data file's header.
        let named = if expected.starts_with("missing column") {
            "oscillator_bad_rows.csv:1"
        } else {
            "id.toml"
        };
        tally.case(&format!("[{table}] {line}"), &mut c, named, expected);
    }
    // A header that names a column twice: which one is meant cannot be known,
    // so it is located in the header, at the second.
    let config = file(dir.path(), "id.toml", &base);
    let data = file(
        dir.path(),
        "data.csv",
        "t,x0,x1,x1,u0\n0,0,0,0,0\n0.02,0,0,0,0\n",
    );
    let mut c = adaptid();
    c.arg("identify")
        .arg(&data)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(dir.path().join("out"));
    tally.case(
        "a header naming x1 twice",
        &mut c,
        "data.csv:1:4",
        "column `x1` appears twice in the header (fields 3 and 4)",
    );
    tally.finish("identification settings (identify), one key at a time");
}

/// (table, key, replacement line, what the error must say) on the law and
/// solver examples: examples/scenarios/oscillator_robust.toml (normalised
/// gradient with e-modification, noisy), oscillator_dopri5.toml (least
/// squares, dopri5) and examples/identify/oscillator_least_squares.toml; p = 4.
const LAW_CASES: &[(&str, &str, &str, &str, &str)] = &[
    ("robust", "law", "type", "type = \"least_square\"", "unknown variant `least_square`"),
    ("robust", "law", "lambda", "lambda = 0.0", "`law.lambda`"),
    ("robust", "law", "lambda", "lambda = -1.0", "`law.lambda`"),
    ("robust", "law", "alpha", "alpha = nan", "`law.alpha`"),
    ("robust", "law", "gamma", "gamma = [1.0, 2.0]", "`law.gamma`"),
    ("robust", "law", "gamma", "gamma = -1.0", "Γ"),
    ("robust", "law", "lambda", "forgetting = { beta = 0.1, bound = 10.0 }", "unknown field `forgetting`"),
    ("robust", "law", "modification", "modification = { type = \"e_modification\", nu = 0.0 }", "`law.modification.nu`"),
    ("robust", "law", "modification", "modification = { type = \"e_modificaton\", nu = 0.1 }", "unknown variant `e_modificaton`"),
    ("robust", "law", "modification", "modification = { type = \"e_modification\", sigma = 0.1 }", "unknown field `sigma`"),
    ("robust", "law", "modification", "modification = { type = \"fixed_sigma\", sigma = -0.1 }", "`law.modification.sigma`"),
    // Each constant is named under its own key.
    ("robust", "law", "modification", "modification = { type = \"switching_sigma\", sigma0 = 0.1, m0 = 10.0, q0 = 0.5 }", "`law.modification.q0`: q₀ must be finite and at least 1, got 0.5"),
    ("robust", "law", "modification", "modification = { type = \"switching_sigma\", sigma0 = 0.1, m0 = 0.0, q0 = 1.0 }", "`law.modification.m0`"),
    ("robust", "law", "modification", "modification = { type = \"switching_sigma\", sigma0 = -1.0, m0 = 10.0, q0 = 1.0 }", "`law.modification.sigma0`"),
    ("robust", "law", "modification", "modification = { type = \"dead_zone\", width = 0.0 }", "`law.modification.width`"),
    ("robust", "law", "modification", "modification = { type = \"box_projection\", lo = [0.0], hi = [1.0] }", "`law.modification.lo`"),
    ("robust", "law", "modification", "modification = { type = \"box_projection\", lo = [0.0, 0.0, 0.0, 1.0], hi = [1.0, 1.0, 1.0, 1.0] }", "`law.modification.lo`"),
    ("robust", "law", "modification", "modification = { type = \"box_projection\", lo = [0.0, 0.0, 0.0, 0.0], hi = [1.0, 1.0, 1.0, inf] }", "`law.modification.hi`"),
    ("robust", "law", "modification", "modification = { type = \"ball_projection\", radius = -1.0 }", "`law.modification.radius`"),
    // A θ̂(0) outside the projection's set, which the guarantee needs it in.
    ("robust", "law", "modification", "modification = { type = \"box_projection\", lo = [1.0, 1.0, 1.0, 1.0], hi = [2.0, 2.0, 2.0, 2.0] }", "`identifier.theta0`: θ̂(0)[0] is outside the box of the projection"),
    ("robust", "law", "modification", "modification = { type = \"ball_projection\", radius = 1e-3, centre = [5.0, 5.0, 5.0, 5.0] }", "`identifier.theta0`: θ̂(0) is outside the ball of the projection"),
    ("robust", "law", "modification", "modification = { type = \"ball_projection\", radius = 1.0, centre = [0.0] }", "`law.modification.centre`"),
    ("robust", "simulation", "integrator", "integrator = \"dopri5\"", "`simulation.integrator`"),
    ("robust", "simulation", "integrator", "integrator = \"dop853\"", "`simulation.integrator`"),
    ("robust", "simulation", "integrator", "integrator = \"rodas4\"", "`simulation.integrator`"),
    ("robust", "simulation", "integrator", "integrator = \"rk45\"", "unknown variant `rk45`"),
    ("robust", "simulation", "record_every", "rtol = 1e-6", "`simulation.rtol`"),
    ("dopri5", "simulation", "rtol", "rtol = 0.0", "`simulation.rtol`"),
    ("dopri5", "simulation", "rtol", "rtol = 1e3", "`simulation.rtol`: 1e3 is above 1"),
    ("dopri5", "simulation", "atol", "atol = -1e-9", "`simulation.atol`"),
    ("dopri5", "law", "gamma0", "gamma0 = [[1.0, 2.0], [2.0, 1.0]]", "`law.gamma0`"),
    ("dopri5", "law", "gamma0", "gamma0 = -1.0", "Γ₀"),
    ("dopri5", "law", "resetting", "resetting = 0.0", "`law.resetting`"),
    // ρ₀ at or above λ_min(Γ₀): Γ would be reset at every step.
    ("dopri5", "law", "resetting", "resetting = 1e12", "`law.resetting`: ρ₀ (below λ_min(Γ₀)) must be in (0, "),
    ("dopri5", "law", "resetting", "forgetting = { beta = 0.0, bound = 10.0 }", "`law.forgetting.beta`"),
    ("dopri5", "law", "resetting", "forgetting = { beta = 0.1, bound = -1.0 }", "`law.forgetting.bound`"),
    ("dopri5", "law", "resetting", "forgetting = { beta = 0.1 }", "missing field `bound`"),
    ("dopri5", "law", "resetting", "gamma = 1.0", "unknown field `gamma`"),
];

#[test]
fn law_modification_and_solver_settings_are_refused_with_their_key() {
    let dir = tempfile::tempdir().unwrap();
    let read = |name: &str| {
        std::fs::read_to_string(root().join(format!("examples/scenarios/oscillator_{name}.toml")))
            .unwrap()
    };
    let mut tally = Tally::default();
    for &(example, table, key, line, expected) in LAW_CASES {
        let text = with_line(&read(example), table, key, line);
        tally.case(
            &format!("{example}: [{table}] {line}"),
            &mut check_scenario(dir.path(), &text),
            "scenario.toml",
            expected,
        );
    }
    // Forgetting on a masked form with fewer than n² + n·m parameters is
    // accepted: such a form runs with its own p (no zero directions whose
    // covariance would count in tr Γ), and the run completes.
    let masked = with_line(
        &read("dopri5"),
        "parameterisation",
        "type",
        "type = \"masked\"\nunknown = [\"A[1][0]\", \"A[1][1]\"]",
    );
    let masked = with_line(
        &masked,
        "law",
        "resetting",
        "forgetting = { beta = 0.1, bound = 10.0 }",
    );
    let path = file(dir.path(), "masked.toml", &masked);
    adaptid()
        .arg("simulate")
        .arg(&path)
        .arg("--out")
        .arg(dir.path().join("masked"))
        .assert()
        .success();
    let summary = read_json(&dir.path().join("masked/summary.json"));
    assert_eq!(summary["completed"], true, "{summary}");
    assert_eq!(summary["p"], 2, "{summary}");
    // The same keys in an identification file.
    let base =
        std::fs::read_to_string(root().join("examples/identify/oscillator_least_squares.toml"))
            .unwrap();
    let data = root().join("examples/data/oscillator_bad_rows.csv");
    for (key, line, expected) in [
        ("alpha", "alpha = 0.0", "`law.alpha`"),
        ("gamma0", "gamma0 = [1.0]", "`law.gamma0`"),
        (
            "modification",
            "modification = { type = \"dead_zone\", width = -1.0 }",
            "`law.modification.width`",
        ),
        (
            "forgetting",
            "forgetting = { beta = 0.1, bound = 0.0 }",
            "`law.forgetting.bound`",
        ),
    ] {
        let config = file(dir.path(), "id.toml", &with_line(&base, "law", key, line));
        let mut c = adaptid();
        c.arg("identify")
            .arg(&data)
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(dir.path().join("out"));
        tally.case(
            &format!("identify: [law] {line}"),
            &mut c,
            "id.toml",
            expected,
        );
    }
    let config = file(
        dir.path(),
        "id.toml",
        &with_line(&base, "run", "integrator", "integrator = \"dopri5\""),
    );
    let mut c = adaptid();
    c.arg("identify")
        .arg(&data)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(dir.path().join("out"));
    tally.case(
        "identify: dopri5",
        &mut c,
        "id.toml",
        "unknown variant `dopri5`",
    );
    tally.finish("law, modification and solver settings, one key at a time");
}

/// An `rtol` below what f64 arithmetic can deliver let the step shrink on
/// rounding alone, and the run stopped on the step limit or on a step that
/// underflowed, reported as stiffness. It is refused with its key, for each
/// adaptive solver; the floor itself is accepted.
#[test]
fn an_rtol_below_f64_rounding_is_refused_with_its_key() {
    use predicates::prelude::*;
    let dir = tempfile::tempdir().unwrap();
    let text =
        std::fs::read_to_string(root().join("examples/scenarios/oscillator_dopri5.toml")).unwrap();
    for solver in ["dopri5", "dop853", "rodas4"] {
        let text = with_line(
            &text,
            "simulation",
            "integrator",
            &format!("integrator = \"{solver}\""),
        );
        for rtol in ["1e-15", "1e-300"] {
            let bad = with_line(&text, "simulation", "rtol", &format!("rtol = {rtol}"));
            check_scenario(dir.path(), &bad)
                .assert()
                .code(2)
                .stderr(predicates::str::contains(format!(
                    "scenario.toml: `simulation.rtol`: {rtol} is below 2.22e-15"
                )))
                .stderr(predicates::str::contains("tighter than f64"))
                .stderr(predicates::str::contains("stiff").not());
        }
        let floor = with_line(&text, "simulation", "rtol", "rtol = 2.3e-15");
        check_scenario(dir.path(), &floor).assert().success();
    }
}
