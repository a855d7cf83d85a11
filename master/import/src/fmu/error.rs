//! Errors of the import boundary: loading a binary, and calling into an instance.

use std::ffi::c_int;
use std::fmt;
use std::path::PathBuf;

/// Loading an FMU's shared library failed.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// There is no file at the path.
    #[error(
        "FMU binary {path} does not exist; check the path, or that the FMU was unpacked \
         and contains a binary for this platform"
    )]
    NotFound {
        /// The path that was tried.
        path: PathBuf,
    },
    /// The file exists but the dynamic loader rejected it.
    #[error(
        "the dynamic loader could not load FMU binary {path}: {message}; check that it is \
         a shared library built for this platform and that its own dependencies are installed"
    )]
    Open {
        /// The library's path.
        path: PathBuf,
        /// The loader's message (`dlerror()` on Unix).
        message: String,
    },
    /// A function every FMI 2.0 co-simulation binary must export is missing.
    #[error(
        "FMU binary {path} does not export `{symbol}`{}; it is not a complete FMI 2.0 \
         co-simulation binary (all FMI 2.0 functions must be exported, with C linkage and \
         without a name prefix)",
        also_missing_note(also_missing)
    )]
    MissingSymbol {
        /// The library's path.
        path: PathBuf,
        /// The first missing function (in the standard's order).
        symbol: &'static str,
        /// Any further missing functions.
        also_missing: Vec<&'static str>,
    },
    /// `fmi2GetVersion` did not return `"2.0"`.
    #[error(
        "FMU binary {path} implements FMI version \"{found}\" (fmi2GetVersion), but this master \
         supports only \"{expected}\"; use an FMI 2.0 export of the model",
        expected = fmi2::VERSION
    )]
    UnsupportedVersion {
        /// The library's path.
        path: PathBuf,
        /// What `fmi2GetVersion` returned (`(NULL)` for a NULL pointer).
        found: String,
    },
    /// `fmi2GetTypesPlatform` did not return `"default"`.
    #[error(
        "FMU binary {path} was compiled for FMI types platform \"{found}\" \
         (fmi2GetTypesPlatform), but this master supports only \"{expected}\"; rebuild the \
         FMU with the standard fmi2TypesPlatform.h",
        expected = fmi2::TYPES_PLATFORM
    )]
    UnsupportedTypesPlatform {
        /// The library's path.
        path: PathBuf,
        /// What `fmi2GetTypesPlatform` returned (`(NULL)` for a NULL pointer).
        found: String,
    },
}

fn also_missing_note(also: &[&str]) -> String {
    if also.is_empty() {
        String::new()
    } else {
        format!(" (nor {})", also.join(", "))
    }
}

/// Why a call into an instance failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CallStatus {
    /// The FMU returned this status (`fmi2Error` or `fmi2Fatal`, or `fmi2Pending`
    /// from a function that may not return it).
    Returned(fmi2::Status),
    /// The FMU returned an integer that is not an `fmi2Status`.
    Unknown(c_int),
    /// The master did not call the function: the arguments were invalid (slice
    /// lengths, NUL bytes in strings, a state of another instance) or the
    /// instance is no longer usable.
    NotCalled,
    /// `fmi2Instantiate` returned NULL: the FMU refused to create the instance.
    Refused,
    /// The function reported success but its result is unusable (a NULL state or
    /// string).
    InvalidResult(fmi2::Status),
}

impl fmt::Display for CallStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CallStatus::Returned(status) => write!(f, "returned {status}"),
            CallStatus::Unknown(raw) => write!(
                f,
                "returned {raw}, which is not an fmi2Status (the FMU binary is faulty)"
            ),
            CallStatus::NotCalled => f.write_str("was not called"),
            CallStatus::Refused => f.write_str("returned NULL (the FMU refused to instantiate)"),
            CallStatus::InvalidResult(status) => {
                write!(f, "returned {status} with an unusable result")
            }
        }
    }
}

/// A call into an FMU instance failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{function} on FMU instance '{instance}' {status}: {message}")]
pub struct CallError {
    /// The FMI function, e.g. `"fmi2DoStep"`.
    pub function: &'static str,
    /// The instance name.
    pub instance: String,
    /// What went wrong.
    pub status: CallStatus,
    /// What happened and what to do, including the FMU's last log message when it sent one.
    pub message: String,
}

impl CallError {
    /// Whether the FMU reported `fmi2Fatal`: every instance of its binary is unusable.
    pub fn is_fatal(&self) -> bool {
        self.status == CallStatus::Returned(fmi2::Status::Fatal)
    }
}
