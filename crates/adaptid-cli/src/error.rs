//! Everything the command line reports to its user, each with the file and,
//! where there is one, the line and column at fault.

use std::path::PathBuf;

/// An error of the command line: bad files, bad settings or a failed write.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CliError {
    /// A file could not be read or written.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        action: &'static str,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A configuration file is not valid TOML, has an unknown key or a value of the wrong type.
    #[error("{}:{line}:{column}: {message}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A configuration value is well-formed but not usable (a size or a matrix that does not fit).
    #[error("{}: `{key}`: {message}", path.display())]
    Setting {
        /// The file.
        path: PathBuf,
        /// The key at fault, as a dotted path.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A data file lacks a column the configuration names.
    #[error("{}:{line}: missing column `{name}` (the header has: {header})", path.display())]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The header's line.
        line: u64,
        /// The column asked for.
        name: String,
        /// The columns present.
        header: String,
    },
    /// A row of a data file is malformed, or a value in it is unusable.
    #[error("{}:{line}:{column}: {message}", path.display())]
    Data {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based field number.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A data file left the identifier nothing to learn from: fewer than two
    /// usable samples, or none of the intervals between them integrated (each
    /// follows a gap the run restarted after). θ̂ is then θ̂(0), not an estimate.
    #[error("{}: {}", path.display(), no_estimate(*rows_read, *samples_used))]
    NoEstimate {
        /// The data file.
        path: PathBuf,
        /// Data rows read (after the header).
        rows_read: usize,
        /// Samples that were usable after the policies.
        samples_used: usize,
    },
    /// The identifier or the simulation rejected the settings.
    #[error("{context}: {source}")]
    Model {
        /// Where the settings came from.
        context: String,
        /// The library's own error.
        source: adaptid_core::Error,
    },
    /// A command-line option has an unusable value.
    #[error("`{name}`: {message}")]
    Argument {
        /// The option, such as `--runs`.
        name: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The data and the model cannot be compared (too few samples, sizes that
    /// do not fit, a non-finite value).
    #[error("{}: {source}", path.display())]
    Validation {
        /// The data file.
        path: PathBuf,
        /// The library's own error.
        source: adaptid_core::validation::ValidationError,
    },
    /// The run ended finite but numerically unstable: its prediction error
    /// far beyond anything measured (`prediction::UNSTABLE_FACTOR`).
    #[error("{}: {message}", path.display())]
    Unstable {
        /// The data file.
        path: PathBuf,
        /// What was measured.
        message: String,
    },
    /// An output file could not be written.
    #[error("{}: cannot write: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl CliError {
    /// A [`CliError::Setting`].
    pub fn setting(
        path: &std::path::Path,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self::Setting {
            path: path.to_path_buf(),
            key: key.into(),
            message: message.into(),
        }
    }

    /// A [`CliError::Write`].
    /// A core error about the model read from `path` (building the identifier
    /// or the run), with the file's key of the quantity it names when it has
    /// one. `p_given`: the file gives P, so an error about Q is about the Q
    /// that P implies, and the key is `identifier.p`.
    pub fn model(path: &std::path::Path, source: adaptid_core::Error, p_given: bool) -> Self {
        let context = match model_key(&source, p_given) {
            Some(key) => format!("{}: `{key}`", path.display()),
            None => path.display().to_string(),
        };
        Self::Model { context, source }
    }

    pub fn write(path: &std::path::Path, message: impl std::fmt::Display) -> Self {
        Self::Write {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }
}

/// The message of [`CliError::NoEstimate`].
fn no_estimate(rows_read: usize, samples_used: usize) -> String {
    let plural = |k: usize| if k == 1 { "" } else { "s" };
    if samples_used < 2 {
        format!(
            "no estimate: {samples_used} usable sample{} in {rows_read} data row{}, and the identifier needs at least two",
            plural(samples_used),
            plural(rows_read)
        )
    } else {
        format!(
            "no estimate: none of the intervals between the {samples_used} usable samples was integrated (each follows a gap the run restarted after)"
        )
    }
}

/// The file key of the quantity a core error names, for the quantities a
/// scenario or identification file sets.
fn model_key(error: &adaptid_core::Error, p_given: bool) -> Option<&'static str> {
    use adaptid_core::Error as E;
    let name = match error {
        E::NotHurwitz { name, .. }
        | E::NotSymmetric { name, .. }
        | E::NotPositiveDefinite { name, .. }
        | E::SingularLyapunov { name }
        | E::IllConditionedLyapunov { name, .. }
        | E::NotPositive { name, .. }
        | E::NonFinite { name, .. }
        | E::DimensionMismatch { name, .. }
        | E::StepUnstable { name, .. }
        | E::OutsideSet { name, .. }
        | E::OutOfRange { name, .. } => *name,
        _ => return None,
    };
    Some(match name {
        "A_m" => "identifier.a_m",
        "Q" if p_given => "identifier.p",
        "Q" => "identifier.q",
        "P" if p_given => "identifier.p",
        // Not given, P is solved from A_m and Q; what can overflow it is Q.
        "P" => "identifier.q",
        "Γ" => "law.gamma",
        "Γ₀" => "law.gamma0",
        "α" => "law.alpha",
        "θ̂(0)" => "identifier.theta0",
        "ρ₀ (below λ_min(Γ₀))" => "law.resetting",
        "x̂(0)" => "identifier.x_hat0",
        "dt" => "simulation.dt",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use adaptid_core::Error;

    #[test]
    fn a_core_error_names_the_file_key_of_its_quantity() {
        let path = std::path::Path::new("scenario.toml");
        let hurwitz = Error::NotHurwitz {
            name: "A_m",
            max_real_part: 1.0,
        };
        assert_eq!(
            CliError::model(path, hurwitz, false).to_string(),
            "scenario.toml: `identifier.a_m`: A_m is not Hurwitz: it has an eigenvalue with real part 1.0000e0 (must be < 0)"
        );
        let q = Error::NotPositiveDefinite {
            name: "Q",
            min_eigenvalue: -1.0,
        };
        assert!(CliError::model(path, q.clone(), false)
            .to_string()
            .starts_with("scenario.toml: `identifier.q`: Q is not"));
        // Given P, a bad Q is the one P implies: the key to change is p.
        assert!(CliError::model(path, q, true)
            .to_string()
            .starts_with("scenario.toml: `identifier.p`: Q is not"));
        let ill = Error::IllConditionedLyapunov {
            name: "A_m",
            condition: 1e20,
            residual: 1e-17,
            error_bound: 1e3,
        };
        assert!(CliError::model(path, ill, false)
            .to_string()
            .starts_with("scenario.toml: `identifier.a_m`: the Lyapunov equation"));
        // A quantity with no key of its own keeps the bare file name.
        let state = Error::Diverged {
            name: "identifier state",
            time: 1.0,
        };
        assert_eq!(
            CliError::model(path, state, false).to_string(),
            "scenario.toml: the identifier state became non-finite at t = 1"
        );
    }
}
