//! The import C boundary: loading FMI 2.0 co-simulation binaries and calling them.
//!
//! This is the only place on the import side with `unsafe` code; everything it
//! exports is safe to use, except [`Fmi2Instance::component_ptr`] and the raw
//! function pointers of [`Fmi2Functions`], which exist for tests that make
//! deliberately invalid calls.
//!
//! - [`Fmi2Binary`] loads a shared library, resolves every function of
//!   [`fmi2::CO_SIMULATION_SYMBOLS`] and checks version and types platform.
//! - [`Fmi2Instance`] is one instance (`fmi2Instantiate` .. `fmi2FreeInstance`),
//!   with one method per FMI function. [`FmuState`] is a saved state, borrowing
//!   its instance so that it cannot outlive it.
//! - Log messages (FMI's variadic logger is formatted by a C shim,
//!   `csrc/logger.c`) arrive as [`LogRecord`]s at the instance's [`LogSink`].
//!
//! ```compile_fail
//! // Not `Sync`: an instance cannot be shared between threads.
//! fn is_sync<T: Sync>() {}
//! is_sync::<cosim_fmi::fmu::Fmi2Instance>();
//! ```

pub mod archive;
mod binary;
mod error;
mod instance;
mod logging;
mod uri;

pub use archive::{
    ArchiveError, Limits, LoadedFmu, binary_path, description_warnings, load, load_description,
    platform_folder, unpack, unpack_package, unpack_with_limits,
};
pub use binary::{Fmi2Binary, Fmi2Functions};
pub use error::{CallError, CallStatus, LoadError};
pub use instance::{Fmi2Instance, FmuState, StatusKind};
pub use logging::{LogRecord, LogSink, stderr_sink};
pub use uri::directory_uri;
