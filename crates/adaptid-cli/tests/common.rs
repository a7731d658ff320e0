//! Helpers shared by the end-to-end tests: the binary, files in a temporary
//! folder, and CSV reading.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The `adaptid` binary.
pub fn adaptid() -> assert_cmd::Command {
    assert_cmd::Command::new(env!("CARGO_BIN_EXE_adaptid"))
}

/// The repository root, where `examples/` is.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Writes `text` to `dir/name` and returns the path.
pub fn file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// A CSV file as its header and rows of numbers; an empty field (a
/// standard error before there are enough blocks, say) reads as NaN.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| {
                    if v.is_empty() {
                        f64::NAN
                    } else {
                        v.parse().unwrap()
                    }
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// A JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The damped oscillator ẍ = −4x − 0.4ẋ + u, A unknown, B known, with step `dt`,
/// horizon `t_end`, a record every step and an optional `[noise]` table.
pub fn oscillator(dt: f64, t_end: f64, extra: &str) -> String {
    format!(
        r#"
[plant]
type = "linear"
a = [[0.0, 1.0], [-4.0, -0.4]]
b = [[0.0], [1.0]]

[identifier]
a_m = -2.0

[law]
type = "lyapunov"
gamma = 20.0

[[excitation]]
type = "sum_of_sinusoids"
terms = [{{ amplitude = 2.0, frequency = 1.0 }}, {{ amplitude = 2.0, frequency = 3.0 }}]

{extra}

[simulation]
dt = {dt}
t_end = {t_end}
record_every = {dt}
"#
    )
}

/// The identification setup matching [`oscillator`], with extra `[data]` keys.
pub fn oscillator_id(data_extra: &str) -> String {
    format!(
        r#"
[data]
time = "t"
states = ["x0", "x1"]
inputs = ["u0"]
{data_extra}

[parameterisation]
type = "full_matrix"
b = [[0.0], [1.0]]

[identifier]
a_m = -2.0

[law]
type = "lyapunov"
gamma = 20.0
"#
    )
}
