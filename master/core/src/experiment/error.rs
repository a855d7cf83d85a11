//! The one error type of experiment files: every variant names the experiment file.

use std::path::{Path, PathBuf};

/// Reading, parsing, overriding or resolving an experiment file failed.
///
/// Every message names the experiment file, says what was wrong and what to do.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The file could not be read.
    #[error("cannot read experiment file {file}: {source}; check the path and its permissions")]
    Read {
        /// The experiment file.
        file: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file is not valid TOML, or does not follow the schema (unknown key, missing
    /// key, wrong type): with the line and column the TOML parser reported.
    #[error("{file}:{line}:{column}: {message}")]
    Syntax {
        /// The experiment file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// What was wrong and what to do.
        message: String,
    },
    /// The file is well-formed but its contents are inconsistent, or do not match the
    /// FMUs' model descriptions (unknown names, types, units, times, ...).
    #[error("{file}: {message}")]
    Invalid {
        /// The experiment file.
        file: PathBuf,
        /// Where in the file (a key, a connection, an override), what was wrong and what to do.
        message: String,
    },
    /// A value set from outside the experiment (`--set`, a sweep, [`super::Experiment::set`])
    /// could not be applied.
    #[error("{file}: {origin} {spec:?}: {message}")]
    Override {
        /// The experiment the value applies to.
        file: PathBuf,
        /// The value as given (`instance.variable=value`).
        spec: String,
        /// Where it came from: `--set`, `[sweep.grid] "x"`, `set`.
        origin: String,
        /// What was wrong and what to do.
        message: String,
    },
    /// A signal table (CSV) could not be read or parsed.
    #[error("{file}: {context}: signal table {table}{}: {message}", line_suffix(*line))]
    Table {
        /// The experiment file.
        file: PathBuf,
        /// Which source uses the table.
        context: String,
        /// The CSV file.
        table: PathBuf,
        /// 1-based line of the CSV file, when the problem is on one line.
        line: Option<usize>,
        /// What was wrong and what to do.
        message: String,
    },
}

fn line_suffix(line: Option<usize>) -> String {
    line.map(|l| format!(":{l}")).unwrap_or_default()
}

impl ExperimentError {
    /// The experiment file the error is about.
    pub fn file(&self) -> &Path {
        match self {
            ExperimentError::Read { file, .. }
            | ExperimentError::Syntax { file, .. }
            | ExperimentError::Invalid { file, .. }
            | ExperimentError::Override { file, .. }
            | ExperimentError::Table { file, .. } => file,
        }
    }
}
