//! # cosim-fmi: importing FMI 2.0 co-simulation FMUs
//!
//! The import side of the master, usable on its own (the packager checks its FMUs
//! with it):
//! * [`fmu`]: the archive (unpacking an `.fmu` safely, with size limits), loading
//!   the binary and calling it: the only module with `unsafe` code on the import
//!   side, every call safe to use;
//! * [`description`]: modelDescription.xml parsed into typed structures and
//!   validated, with file, line and column in every message.
//!
//! ```no_run
//! use std::path::Path;
//! use cosim_fmi::fmu;
//!
//! let loaded = fmu::load(Path::new("target/fmus/jumper.fmu"), Path::new("/tmp/cache"))?;
//! println!("{} variables", loaded.description.variables.len());
//! # Ok::<(), cosim_fmi::fmu::ArchiveError>(())
//! ```

// Errors carry their context (paths, names, messages) and occur once per load, off
// the hot path: their size does not matter.
#![allow(clippy::result_large_err)]

pub mod description;
pub mod fmu;
