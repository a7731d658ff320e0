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
    pub fn write(path: &std::path::Path, message: impl std::fmt::Display) -> Self {
        Self::Write {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }
}
