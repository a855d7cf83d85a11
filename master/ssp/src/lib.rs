//! # cosim-ssp: SSP 1.0 in and out
//!
//! The System Structure and Parameterization standard (SSP 1.0) is how FMI tools
//! exchange a whole coupled system: a ZIP (`.ssp`) holding `SystemStructure.ssd`
//! (components, connectors, connections, units, parameter bindings, nested
//! systems, the default experiment), the FMUs under `resources/`, and parameter
//! values (`.ssv`) and mappings (`.ssm`).
//!
//! * [`read`]: an `.ssp`, an unpacked SSP folder or a bare `.ssd` -> an
//!   [`Experiment`] (nested systems flattened, connections traced through system
//!   connectors with their transformations and unit conversions composed,
//!   parameter bindings applied by the standard's precedence). What the master
//!   cannot represent is refused with file:line:col and the reason.
//! * [`export`]: an [`Experiment`] -> a self-contained `.ssp`: every FMU, the SSD,
//!   one `.ssv` per instance; each master-side signal source becomes an instance
//!   of the signals FMU (fmus/signals), so the system runs in any SSP tool.
//! * [`schema`]: the SSP 1.0 schemas' rules, checked by hand on every file read
//!   and written, with line:col.
//!
//! What SSP has no place for (the communication step, the master algorithm, what
//! to record, metrics, real-time pacing, an instance's own step or isolation) is
//! kept in an annotation of type [`ANNOTATION_TYPE`] whose text holds those
//! settings in the experiment file's own TOML keys; other tools ignore it, as the
//! standard says they should.

// Errors carry their context (paths, names, messages): their size does not matter.
#![allow(clippy::result_large_err)]

mod read;
pub mod schema;
mod write;
pub mod xml;

use std::path::{Path, PathBuf};

pub use read::{Imported, check, read};
pub use write::{ExportOptions, Exported, export};

/// The annotation type of this project's settings.
pub const ANNOTATION_TYPE: &str = "org.biocosim.experiment";
/// The namespace of the annotation's element.
pub const ANNOTATION_NS: &str = "urn:biocosim:ssp-annotation:1";

/// An SSP file could not be read or written: the file, and where in it.
#[derive(Debug, Clone, PartialEq)]
pub struct SspError {
    pub file: PathBuf,
    /// 1-based line and column, when the problem is at one place in the file.
    pub position: Option<(usize, usize)>,
    /// What was wrong and what to do.
    pub message: String,
}

impl SspError {
    pub fn at(file: &Path, line: usize, column: usize, message: impl Into<String>) -> SspError {
        SspError {
            file: file.to_path_buf(),
            position: Some((line, column)),
            message: message.into(),
        }
    }

    pub fn file(file: &Path, message: impl Into<String>) -> SspError {
        SspError {
            file: file.to_path_buf(),
            position: None,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for SspError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.position {
            Some((line, column)) => {
                write!(
                    f,
                    "{}:{line}:{column}: {}",
                    self.file.display(),
                    self.message
                )
            }
            None => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}

impl std::error::Error for SspError {}

/// Whether `path` names an SSP (by its extension, or a folder holding
/// `SystemStructure.ssd`) rather than an experiment file.
pub fn is_ssp(path: &Path) -> bool {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    matches!(ext.as_deref(), Some("ssp" | "ssd"))
        || (path.is_dir() && path.join("SystemStructure.ssd").is_file())
}
