//! A loaded FMU shared library and its resolved FMI 2.0 co-simulation functions.

use std::ffi::{CStr, c_char};
use std::mem::ManuallyDrop;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use libloading::Library;

use super::error::LoadError;

/// Declares [`Fmi2Functions`] (one field per function) and its resolver from a
/// single list, so that field, type and symbol cannot drift apart.
macro_rules! fmi2_functions {
    ($($field:ident: $ty:ident = $symbol:literal,)*) => {
        /// One resolved function pointer per FMI 2.0 co-simulation function.
        ///
        /// The pointers are valid only while the [`Fmi2Binary`] they came from is
        /// alive; calling them is `unsafe` and bound by the FMI 2.0 standard's rules.
        /// [`Fmi2Instance`](super::Fmi2Instance) is the safe way to call them;
        /// direct access exists for tests that deliberately break those rules.
        #[derive(Debug, Clone, Copy)]
        pub struct Fmi2Functions {
            $(
                #[doc = concat!("`", $symbol, "`.")]
                pub $field: fmi2::$ty,
            )*
        }

        /// The symbols [`Fmi2Functions`] resolves, in declaration order.
        #[cfg(test)]
        const RESOLVED_SYMBOLS: &[&str] = &[$($symbol),*];

        impl Fmi2Functions {
            /// Resolves every function; reports all missing ones.
            fn resolve(library: &Library, path: &Path) -> Result<Self, LoadError> {
                let mut missing: Vec<&'static str> = Vec::new();
                $(
                    // SAFETY: the FMI 2.0 standard fixes the C signature of this
                    // symbol, and `fmi2::$ty` is that signature; an FMU exporting
                    // the name with another signature violates the standard, which
                    // the import boundary has to trust.
                    let $field = unsafe { resolve_one::<fmi2::$ty>(library, $symbol) };
                    if $field.is_none() {
                        missing.push($symbol);
                    }
                )*
                match ($($field,)*) {
                    ($(Some($field),)*) => Ok(Fmi2Functions { $($field,)* }),
                    _ => {
                        let mut missing = missing.into_iter();
                        Err(LoadError::MissingSymbol {
                            path: path.to_owned(),
                            symbol: missing.next().unwrap_or("?"),
                            also_missing: missing.collect(),
                        })
                    }
                }
            }
        }
    };
}

fmi2_functions! {
    get_types_platform: fmi2GetTypesPlatformTYPE = "fmi2GetTypesPlatform",
    get_version: fmi2GetVersionTYPE = "fmi2GetVersion",
    set_debug_logging: fmi2SetDebugLoggingTYPE = "fmi2SetDebugLogging",
    instantiate: fmi2InstantiateTYPE = "fmi2Instantiate",
    free_instance: fmi2FreeInstanceTYPE = "fmi2FreeInstance",
    setup_experiment: fmi2SetupExperimentTYPE = "fmi2SetupExperiment",
    enter_initialization_mode: fmi2EnterInitializationModeTYPE = "fmi2EnterInitializationMode",
    exit_initialization_mode: fmi2ExitInitializationModeTYPE = "fmi2ExitInitializationMode",
    terminate: fmi2TerminateTYPE = "fmi2Terminate",
    reset: fmi2ResetTYPE = "fmi2Reset",
    get_real: fmi2GetRealTYPE = "fmi2GetReal",
    get_integer: fmi2GetIntegerTYPE = "fmi2GetInteger",
    get_boolean: fmi2GetBooleanTYPE = "fmi2GetBoolean",
    get_string: fmi2GetStringTYPE = "fmi2GetString",
    set_real: fmi2SetRealTYPE = "fmi2SetReal",
    set_integer: fmi2SetIntegerTYPE = "fmi2SetInteger",
    set_boolean: fmi2SetBooleanTYPE = "fmi2SetBoolean",
    set_string: fmi2SetStringTYPE = "fmi2SetString",
    get_fmu_state: fmi2GetFMUstateTYPE = "fmi2GetFMUstate",
    set_fmu_state: fmi2SetFMUstateTYPE = "fmi2SetFMUstate",
    free_fmu_state: fmi2FreeFMUstateTYPE = "fmi2FreeFMUstate",
    serialized_fmu_state_size: fmi2SerializedFMUstateSizeTYPE = "fmi2SerializedFMUstateSize",
    serialize_fmu_state: fmi2SerializeFMUstateTYPE = "fmi2SerializeFMUstate",
    deserialize_fmu_state: fmi2DeSerializeFMUstateTYPE = "fmi2DeSerializeFMUstate",
    get_directional_derivative: fmi2GetDirectionalDerivativeTYPE = "fmi2GetDirectionalDerivative",
    set_real_input_derivatives: fmi2SetRealInputDerivativesTYPE = "fmi2SetRealInputDerivatives",
    get_real_output_derivatives: fmi2GetRealOutputDerivativesTYPE = "fmi2GetRealOutputDerivatives",
    do_step: fmi2DoStepTYPE = "fmi2DoStep",
    cancel_step: fmi2CancelStepTYPE = "fmi2CancelStep",
    get_status: fmi2GetStatusTYPE = "fmi2GetStatus",
    get_real_status: fmi2GetRealStatusTYPE = "fmi2GetRealStatus",
    get_integer_status: fmi2GetIntegerStatusTYPE = "fmi2GetIntegerStatus",
    get_boolean_status: fmi2GetBooleanStatusTYPE = "fmi2GetBooleanStatus",
    get_string_status: fmi2GetStringStatusTYPE = "fmi2GetStringStatus",
}

/// Looks up one function; `None` if it is missing or NULL.
///
/// # Safety
///
/// If `library` exports `symbol`, its value must be a function of type `T`
/// (a function-pointer type), valid while `library` is loaded.
unsafe fn resolve_one<T: Copy>(library: &Library, symbol: &str) -> Option<T> {
    // SAFETY: `Option<T>` for a function-pointer `T` has the layout of a nullable
    // pointer, so a NULL symbol value reads as `None`; the type of a non-NULL
    // value is the caller's guarantee.
    let found = unsafe { library.get::<Option<T>>(symbol.as_bytes()) };
    found.ok().and_then(|symbol| *symbol)
}

/// A loaded FMI 2.0 co-simulation shared library.
///
/// Shared through `Arc` by every instance created from it: the library stays
/// loaded until the last instance is gone.
pub struct Fmi2Binary {
    functions: Fmi2Functions,
    path: PathBuf,
    version: String,
    types_platform: String,
    /// Set once any call returned `fmi2Fatal`: the standard then forbids calling
    /// any function of any instance of this FMU again.
    fatal: AtomicBool,
    /// Never unloaded after an `fmi2Fatal`, as instances may be left behind.
    library: ManuallyDrop<Library>,
}

impl std::fmt::Debug for Fmi2Binary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmi2Binary")
            .field("path", &self.path)
            .field("version", &self.version)
            .field("types_platform", &self.types_platform)
            .field("fatal", &self.is_fatal())
            .finish_non_exhaustive()
    }
}

impl Fmi2Binary {
    /// Loads the shared library at `path`, resolves every FMI 2.0 co-simulation
    /// function and checks `fmi2GetVersion() == "2.0"` and
    /// `fmi2GetTypesPlatform() == "default"`.
    ///
    /// Loading runs the library's initialisers: an FMU binary is trusted code,
    /// and this function relies on it following the FMI 2.0 standard.
    ///
    /// Note that the dynamic loader loads a file only once per process: loading
    /// the same path twice shares the library's global state.
    pub fn load(path: &Path) -> Result<Arc<Fmi2Binary>, LoadError> {
        // An absolute path: a bare file name would make the loader search the
        // system library directories instead.
        let path = std::path::absolute(path).unwrap_or_else(|_| path.to_owned());
        match std::fs::metadata(&path) {
            Err(error) if error.kind() == std::io::ErrorKind::NotFound => {
                return Err(LoadError::NotFound { path });
            }
            _ => {}
        }
        // SAFETY: loading runs the library's initialisers; FMU binaries are
        // trusted to be FMI 2.0 shared libraries whose initialisers are sound
        // (the documented contract of this function).
        let library = unsafe { open(&path) }.map_err(|error| LoadError::Open {
            path: path.clone(),
            message: error.to_string(),
        })?;
        let functions = Fmi2Functions::resolve(&library, &path)?;
        // SAFETY: both functions take no arguments and return a pointer to a
        // static string (or, if faulty, NULL, which `static_string` handles).
        let (version, types_platform) = unsafe {
            (
                static_string((functions.get_version)()),
                static_string((functions.get_types_platform)()),
            )
        };
        if version != fmi2::VERSION {
            return Err(LoadError::UnsupportedVersion {
                path,
                found: version,
            });
        }
        if types_platform != fmi2::TYPES_PLATFORM {
            return Err(LoadError::UnsupportedTypesPlatform {
                path,
                found: types_platform,
            });
        }
        Ok(Arc::new(Fmi2Binary {
            functions,
            path,
            version,
            types_platform,
            fatal: AtomicBool::new(false),
            library: ManuallyDrop::new(library),
        }))
    }

    /// What `fmi2GetVersion` returned (always `"2.0"` for a loaded binary).
    pub fn version(&self) -> String {
        self.version.clone()
    }

    /// What `fmi2GetTypesPlatform` returned (always `"default"` for a loaded binary).
    pub fn types_platform(&self) -> String {
        self.types_platform.clone()
    }

    /// The absolute path the library was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The resolved functions (valid while `self` is alive).
    pub fn functions(&self) -> &Fmi2Functions {
        &self.functions
    }

    /// Whether a call returned `fmi2Fatal`; then no instance of this binary may be
    /// called again, and the library is never unloaded.
    pub fn is_fatal(&self) -> bool {
        self.fatal.load(Ordering::Acquire)
    }

    pub(crate) fn set_fatal(&self) {
        self.fatal.store(true, Ordering::Release);
    }
}

impl Drop for Fmi2Binary {
    fn drop(&mut self) {
        if !self.is_fatal() {
            // SAFETY: the library is dropped exactly once, here; every instance
            // (and with it every copy of a function pointer the safe API uses)
            // holds an `Arc` to `self`, so none is left.
            unsafe { ManuallyDrop::drop(&mut self.library) };
        }
    }
}

/// Opens the library, resolving all its symbols now (so that a library with
/// unresolved dependencies fails here, with the loader's message, rather than in
/// the middle of a simulation) and keeping them local (so that several FMUs
/// exporting the same `fmi2*` names do not clash).
///
/// # Safety
///
/// Runs the library's initialisers; see [`Library::new`].
#[cfg(unix)]
unsafe fn open(path: &Path) -> Result<Library, libloading::Error> {
    use libloading::os::unix::{Library as UnixLibrary, RTLD_LOCAL, RTLD_NOW};
    // SAFETY: passed on to the caller.
    unsafe { UnixLibrary::open(Some(path), RTLD_NOW | RTLD_LOCAL) }.map(Library::from)
}

/// Opens the library.
///
/// # Safety
///
/// Runs the library's initialisers; see [`Library::new`].
#[cfg(not(unix))]
unsafe fn open(path: &Path) -> Result<Library, libloading::Error> {
    // SAFETY: passed on to the caller.
    unsafe { Library::new(path) }
}

/// Copies a string returned by `fmi2GetVersion`/`fmi2GetTypesPlatform`.
///
/// # Safety
///
/// `ptr` is NULL or points to a NUL-terminated string.
unsafe fn static_string(ptr: *const c_char) -> String {
    if ptr.is_null() {
        return "(NULL)".to_owned();
    }
    // SAFETY: non-NULL, NUL-terminated by the caller's guarantee.
    unsafe { CStr::from_ptr(ptr) }
        .to_string_lossy()
        .into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolves_exactly_the_co_simulation_symbols() {
        assert_eq!(RESOLVED_SYMBOLS, fmi2::CO_SIMULATION_SYMBOLS);
    }

    #[test]
    fn missing_file_is_not_found() {
        let error = Fmi2Binary::load(Path::new("/nonexistent/dir/model.so")).unwrap_err();
        assert!(matches!(error, LoadError::NotFound { .. }), "{error}");
        assert!(
            error.to_string().contains("/nonexistent/dir/model.so"),
            "{error}"
        );
    }
}
