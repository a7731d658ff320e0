//! `model.json`: the identified model that `identify` and `simulate` write
//! and `validate` reads: Â and B̂ as rows, θ̂ with its names, the columns it
//! was identified from, the settings that produced it, and with `--discrete
//! DT` its zero-order-hold form at sample time DT.

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::confidence::ConfidenceReport;
use crate::config::{LawSpec, SquareSpec};
use crate::error::CliError;
use crate::output;

/// The value of `format`.
pub const FORMAT: &str = "adaptid-model";

/// The version of the model file this command writes, and the newest it reads.
pub const VERSION: u32 = 1;

/// The keys of `model.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelFile {
    /// "adaptid-model".
    #[serde(default)]
    pub format: String,
    /// 1.
    #[serde(default)]
    pub version: u32,
    /// States.
    #[serde(default)]
    pub n: usize,
    /// Inputs.
    #[serde(default)]
    pub m: usize,
    /// Â, n rows of n.
    pub a: Vec<Vec<f64>>,
    /// B̂, n rows of m.
    pub b: Vec<Vec<f64>>,
    /// The parameter names, in θ's order.
    #[serde(default)]
    pub names: Vec<String>,
    /// θ̂.
    #[serde(default)]
    pub theta_hat: Vec<f64>,
    /// The covariance of θ̂ at the end of the run (theory §8.2), p rows of p
    /// in θ's order; entry (i, j) in the units of θᵢ·θⱼ. Null without
    /// intervals, with the reason in `covariance_note`.
    #[serde(default)]
    pub covariance: Option<Vec<Vec<f64>>>,
    /// The standard errors √Σᵢᵢ, in θ's order and units; null without intervals.
    #[serde(default)]
    pub standard_errors: Option<Vec<f64>>,
    /// The coverage of the intervals the run reported; null without intervals.
    #[serde(default)]
    pub interval_level: Option<f64>,
    /// Why `covariance` is null, when it is.
    #[serde(default)]
    pub covariance_note: Option<String>,
    /// The time column of the data.
    #[serde(default)]
    pub time: String,
    /// The state columns, in order.
    #[serde(default)]
    pub states: Vec<String>,
    /// The input columns, in order.
    #[serde(default)]
    pub inputs: Vec<String>,
    /// What produced the model.
    #[serde(default)]
    pub settings: Option<Settings>,
    /// The zero-order-hold form, with `--discrete DT`; null otherwise.
    #[serde(default)]
    pub discrete: Option<Discrete>,
    /// The `--discrete` sample time whose zero-order-hold form is not
    /// finite (e^{Â·dt} overflowed): not written, and an error of the command.
    #[serde(skip)]
    pub discrete_failed: Option<f64>,
}

/// The settings that produced a model.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct Settings {
    /// "identify" or "simulate".
    pub command: String,
    /// The identification file (`identify`) or the scenario (`simulate`).
    pub source: String,
    /// The data file (`identify` only).
    pub data: Option<String>,
    /// full_matrix, full_ab, masked or affine.
    pub parameterisation: String,
    /// lyapunov, normalised_lyapunov, normalised_gradient or least_squares.
    pub law: String,
    /// Γ as given (Γ₀ for least squares): a number, the diagonal or rows.
    pub gain: serde_json::Value,
    /// α of the normalised laws.
    pub alpha: Option<f64>,
    /// The whole `[law]` table as given, modification included.
    #[serde(default)]
    pub law_table: serde_json::Value,
    /// The time span the model was identified over: the first and last sample
    /// used (`identify`), 0 and the time reached (`simulate`).
    pub t_start: Option<f64>,
    /// The end of the span.
    pub t_end: Option<f64>,
    /// Whether the run completed (false: the model is the estimate when it stopped).
    pub completed: bool,
}

/// x_{k+1} = A_d x_k + B_d u_k at sample time `dt`, u held over the sample.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Discrete {
    /// "zoh".
    pub method: String,
    /// The sample time.
    pub dt: f64,
    /// A_d, rows.
    pub a_d: Vec<Vec<f64>>,
    /// B_d, rows.
    pub b_d: Vec<Vec<f64>>,
}

/// The `[law]` table as given, for the settings of model.json.
pub fn law_table(law: &LawSpec) -> serde_json::Value {
    serde_json::to_value(law).unwrap_or(serde_json::Value::Null)
}

/// Γ (and α) of a law, as given in the file.
pub fn gain(law: &LawSpec) -> (serde_json::Value, Option<f64>) {
    let value = |g: &SquareSpec| match g {
        SquareSpec::Scalar(c) => serde_json::json!(c),
        SquareSpec::Diagonal(d) => serde_json::json!(d),
        SquareSpec::Full(rows) => serde_json::json!(rows),
    };
    match law {
        LawSpec::Lyapunov { gamma, .. } => (value(gamma), None),
        LawSpec::NormalisedLyapunov { gamma, alpha, .. }
        | LawSpec::NormalisedGradient { gamma, alpha, .. } => (value(gamma), Some(*alpha)),
        LawSpec::LeastSquares { gamma0, alpha, .. } => (value(gamma0), Some(*alpha)),
    }
}

/// Checks `--discrete` before anything runs.
pub fn check_discrete(dt: Option<f64>) -> Result<(), CliError> {
    match dt {
        Some(dt) if !(dt.is_finite() && dt > 0.0) => Err(CliError::Argument {
            name: "--discrete",
            message: format!("the sample time must be finite and > 0, got {dt}"),
        }),
        _ => Ok(()),
    }
}

/// A matrix from rows (sizes already checked).
fn matrix(rows: &[Vec<f64>], ncols: usize) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), ncols, |i, j| rows[i][j])
}

impl ModelFile {
    /// The model with its columns and settings; `discrete` the sample time of
    /// the ZOH form (none written if Â or B̂ is not finite).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        a: Vec<Vec<f64>>,
        b: Vec<Vec<f64>>,
        names: Vec<String>,
        theta_hat: Vec<f64>,
        columns: (String, Vec<String>, Vec<String>),
        settings: Settings,
        discrete: Option<f64>,
    ) -> Self {
        let (time, states, inputs) = columns;
        let (n, m) = (states.len(), inputs.len());
        let zoh = |dt: f64| {
            // `None` also for a form with a non-finite entry, which is not a
            // model: JSON would write it as null, which no reader takes.
            let (ad, bd) = adaptid_core::validation::zoh(&matrix(&a, n), &matrix(&b, m), dt)?;
            Some(Discrete {
                method: "zoh".into(),
                dt,
                a_d: output::rows_of(&ad),
                b_d: output::rows_of(&bd),
            })
        };
        let discrete_dt = discrete;
        let discrete = discrete_dt.and_then(zoh);
        let discrete_failed = discrete_dt.filter(|_| discrete.is_none());
        Self {
            format: FORMAT.into(),
            version: VERSION,
            n,
            m,
            a,
            b,
            names,
            theta_hat,
            covariance: None,
            standard_errors: None,
            interval_level: None,
            covariance_note: Some("no intervals were computed".into()),
            time,
            states,
            inputs,
            settings: Some(settings),
            discrete,
            discrete_failed,
        }
    }

    /// The covariance, standard errors and level of `report`, or without one
    /// the reason, `note`.
    pub fn with_confidence(
        mut self,
        report: Option<&ConfidenceReport>,
        note: Option<&str>,
    ) -> Self {
        match report {
            Some(r) => {
                self.covariance = Some(r.covariance.clone());
                self.standard_errors = Some(r.standard_errors.clone());
                self.interval_level = Some(r.level);
                self.covariance_note = None;
            }
            None => {
                self.covariance = None;
                self.standard_errors = None;
                self.interval_level = None;
                self.covariance_note =
                    Some(note.unwrap_or("no intervals were computed").to_string());
            }
        }
        self
    }

    /// Checks the covariance and standard errors, when given, against θ̂:
    /// p rows of p and p entries, finite (the variances ≥ 0).
    fn check_confidence(&self, path: &Path) -> Result<(), CliError> {
        let p = self.theta_hat.len();
        if let Some(rows) = &self.covariance {
            if rows.len() != p {
                return Err(CliError::setting(
                    path,
                    "covariance",
                    format!(
                        "{} rows, expected {p} (the entries of `theta_hat`)",
                        rows.len()
                    ),
                ));
            }
            for (i, row) in rows.iter().enumerate() {
                if row.len() != p {
                    return Err(CliError::setting(
                        path,
                        format!("covariance[{i}]"),
                        format!("{} entries, expected {p}", row.len()),
                    ));
                }
                if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                    return Err(CliError::setting(
                        path,
                        format!("covariance[{i}][{j}]"),
                        "is not finite",
                    ));
                }
                if row[i] < 0.0 {
                    return Err(CliError::setting(
                        path,
                        format!("covariance[{i}][{i}]"),
                        format!("is a variance, and negative: {}", row[i]),
                    ));
                }
            }
        }
        if let Some(sd) = &self.standard_errors {
            if sd.len() != p {
                return Err(CliError::setting(
                    path,
                    "standard_errors",
                    format!("{} entries, expected {p}", sd.len()),
                ));
            }
            if let Some(i) = sd.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(CliError::setting(
                    path,
                    format!("standard_errors[{i}]"),
                    "must be finite and ≥ 0",
                ));
            }
        }
        Ok(())
    }

    /// Writes `out/model.json` and returns its path.
    /// The error of a `--discrete` form that could not be formed, if any
    /// (the rest of the model is written without it).
    pub fn discrete_error(&self) -> Option<CliError> {
        self.discrete_failed.map(|dt| CliError::Argument {
            name: "--discrete",
            message: format!(
                "the zero-order-hold form of Â, B̂ over dt = {dt:e} cannot be formed in f64 (e^(Â·dt) overflows for a growing mode, ‖Â‖·dt is too large for the exponential's scaling and squaring, or Â, B̂ are not finite): model.json has no discrete form; a sample time nearer the plant's time scales has one"
            ),
        })
    }

    pub fn write(&self, out: &Path) -> Result<PathBuf, CliError> {
        let path = out.join("model.json");
        output::write_json(&path, self)?;
        Ok(path)
    }

    /// Reads and checks a model.json: malformed JSON is located by line and
    /// column, a wrong size or a non-finite entry by its key.
    pub fn read(path: &Path) -> Result<(Self, DMatrix<f64>, DMatrix<f64>), CliError> {
        let text = std::fs::read_to_string(path).map_err(|source| CliError::Io {
            path: path.to_path_buf(),
            action: "cannot read",
            source,
        })?;
        let model: Self = serde_json::from_str(&text).map_err(|e| CliError::Config {
            path: path.to_path_buf(),
            line: e.line().max(1),
            column: e.column().max(1),
            message: e.to_string(),
        })?;
        if !model.format.is_empty() && model.format != FORMAT {
            return Err(CliError::setting(
                path,
                "format",
                format!("`{}`, expected `{FORMAT}`", model.format),
            ));
        }
        // 0: a file written before the key existed.
        if model.version > VERSION {
            return Err(CliError::setting(
                path,
                "version",
                format!(
                    "{}: this adaptid reads model files up to version {VERSION}",
                    model.version
                ),
            ));
        }
        let n = model.a.len();
        if n == 0 {
            return Err(CliError::setting(path, "a", "has no rows"));
        }
        if !model.names.is_empty()
            && !model.theta_hat.is_empty()
            && model.names.len() != model.theta_hat.len()
        {
            return Err(CliError::setting(
                path,
                "theta_hat",
                format!(
                    "{} entries, but `names` has {}",
                    model.theta_hat.len(),
                    model.names.len()
                ),
            ));
        }
        let m = model.b.first().map_or(0, Vec::len);
        for (key, rows, width) in [("a", &model.a, n), ("b", &model.b, m)] {
            if rows.len() != n {
                return Err(CliError::setting(
                    path,
                    key,
                    format!("{} rows, expected {n} (the rows of `a`)", rows.len()),
                ));
            }
            for (i, row) in rows.iter().enumerate() {
                if row.len() != width || width == 0 {
                    return Err(CliError::setting(
                        path,
                        format!("{key}[{i}]"),
                        format!("{} entries, expected {width}", row.len()),
                    ));
                }
                if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                    return Err(CliError::setting(
                        path,
                        format!("{key}[{i}][{j}]"),
                        "is not finite",
                    ));
                }
            }
        }
        for (key, size, expected) in [("n", model.n, n), ("m", model.m, m)] {
            if size != 0 && size != expected {
                return Err(CliError::setting(
                    path,
                    key,
                    format!("is {size}, but `a` and `b` give {expected}"),
                ));
            }
        }
        for (key, names, expected) in [("states", &model.states, n), ("inputs", &model.inputs, m)] {
            if !names.is_empty() && names.len() != expected {
                return Err(CliError::setting(
                    path,
                    key,
                    format!("{} names, expected {expected}", names.len()),
                ));
            }
        }
        model.check_confidence(path)?;
        let (a, b) = (matrix(&model.a, n), matrix(&model.b, m));
        Ok((model, a, b))
    }
}
