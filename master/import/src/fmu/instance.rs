//! A safe wrapper of one FMI 2.0 co-simulation instance.

use std::cell::{Cell, RefCell};
use std::ffi::{CStr, CString, c_char, c_void};
use std::path::Path;
use std::ptr::{self, NonNull};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use fmi2::{fmi2Boolean, fmi2Component, fmi2FMUstate, fmi2Status, fmi2String};

use super::binary::{Fmi2Binary, Fmi2Functions};
use super::error::{CallError, CallStatus};
use super::logging::{LogEnvironment, LogSink, callback_functions};
use super::uri::directory_uri;

/// `fmi2StatusKind`: what `fmi2Get*Status` is asked about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StatusKind {
    /// `fmi2DoStepStatus`.
    DoStepStatus,
    /// `fmi2PendingStatus`.
    PendingStatus,
    /// `fmi2LastSuccessfulTime`.
    LastSuccessfulTime,
    /// `fmi2Terminated`.
    Terminated,
}

impl StatusKind {
    fn raw(self) -> fmi2::fmi2StatusKind {
        match self {
            StatusKind::DoStepStatus => fmi2::fmi2DoStepStatus,
            StatusKind::PendingStatus => fmi2::fmi2PendingStatus,
            StatusKind::LastSuccessfulTime => fmi2::fmi2LastSuccessfulTime,
            StatusKind::Terminated => fmi2::fmi2Terminated,
        }
    }
}

/// A heap allocation at a fixed address, handed to the FMU as a raw pointer.
///
/// Kept as a raw pointer (not a `Box` field) so that moving the wrapper never
/// asserts unique access to memory the FMU holds a pointer to. Only shared
/// references are ever created from it.
struct Pinned<T> {
    ptr: NonNull<T>,
    leaked: bool,
}

impl<T> Pinned<T> {
    fn new(value: T) -> Self {
        Pinned {
            ptr: NonNull::from(Box::leak(Box::new(value))),
            leaked: false,
        }
    }

    fn as_ptr(&self) -> *const T {
        self.ptr.as_ptr()
    }

    fn get(&self) -> &T {
        // SAFETY: `ptr` came from `Box::leak` and is freed only in `drop`; no
        // mutable reference to it is ever created, so shared access is sound.
        unsafe { self.ptr.as_ref() }
    }

    /// Never free the allocation (the FMU may still hold its address).
    fn leak(&mut self) {
        self.leaked = true;
    }
}

impl<T> Drop for Pinned<T> {
    fn drop(&mut self) {
        if !self.leaked {
            // SAFETY: `ptr` came from `Box::leak`, is freed only here, once;
            // the owner drops this only after the FMU stopped using it.
            drop(unsafe { Box::from_raw(self.ptr.as_ptr()) });
        }
    }
}

/// Which statuses count as success for a call.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Accept {
    /// `fmi2OK`, `fmi2Warning`, `fmi2Discard`.
    Default,
    /// Also `fmi2Pending` (only `fmi2DoStep` may return it).
    Pending,
    /// Only `fmi2OK` and `fmi2Warning`: the call must produce a result.
    Result,
}

/// Marks an instance busy for the duration of one FMI call.
struct CallGuard<'a> {
    busy: &'a Cell<bool>,
    log_mark: u64,
}

impl Drop for CallGuard<'_> {
    fn drop(&mut self) {
        self.busy.set(false);
    }
}

fn fmi_bool(value: bool) -> fmi2Boolean {
    if value {
        fmi2::fmi2True
    } else {
        fmi2::fmi2False
    }
}

/// One instance of an FMI 2.0 co-simulation FMU.
///
/// Safe to use from any one thread at a time: it is `Send` but not `Sync`, and
/// every call borrows it, so calls into the FMU are serialized as FMI requires.
/// Nested calls (from within the log sink) are refused with an error.
///
/// Statuses: a method returns `Ok(status)` for `fmi2OK`, `fmi2Warning` and
/// `fmi2Discard` (and `fmi2Pending` from [`do_step`](Self::do_step) only), and a
/// [`CallError`] for `fmi2Error`, `fmi2Fatal` or a value that is no status. Methods
/// that must produce a value (strings, FMU states, serialized bytes) treat
/// `fmi2Discard` as an error too; the `get_*_status` methods return `None` for it.
/// Argument errors (slice lengths, NUL bytes) are caught before calling, with
/// [`CallStatus::NotCalled`]. An error's message includes the FMU's last log
/// message sent during the call.
///
/// After any call returned `fmi2Fatal`, every further call on every instance of
/// the same binary is refused, and dropping does not call `fmi2FreeInstance`
/// (FMI forbids it), leaking the instance instead.
pub struct Fmi2Instance {
    binary: Arc<Fmi2Binary>,
    component: NonNull<c_void>,
    /// The `componentEnvironment`; valid until after `fmi2FreeInstance` returned.
    env: Pinned<LogEnvironment>,
    /// The `fmi2CallbackFunctions` passed to `fmi2Instantiate` (the FMU may keep
    /// the pointer): valid until after `fmi2FreeInstance` returned.
    callbacks: Pinned<fmi2::fmi2CallbackFunctions>,
    name: String,
    busy: Cell<bool>,
    /// Process-unique id, so an [`FmuState`] of another instance is recognised.
    id: u64,
    /// Live FMU states by slot (NULL = free slot); freed before `fmi2FreeInstance`.
    states: RefCell<Vec<fmi2FMUstate>>,
}

static NEXT_INSTANCE_ID: AtomicU64 = AtomicU64::new(1);

// SAFETY: FMI allows an instance to be called from any thread as long as calls
// into it are not concurrent; `Fmi2Instance` is not `Sync` and all calls go
// through `&self`, so after a move they all come from the new thread. What the
// FMU reaches through the callbacks (`LogEnvironment`: `Send + Sync` sink,
// mutex, atomic) is `Sync`, so the FMU logging from any thread is sound too.
unsafe impl Send for Fmi2Instance {}

impl std::fmt::Debug for Fmi2Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmi2Instance")
            .field("name", &self.name)
            .field("binary", &self.binary.path())
            .finish_non_exhaustive()
    }
}

impl Fmi2Instance {
    /// Calls `fmi2Instantiate` for a co-simulation instance (not visible).
    ///
    /// `resource_dir` is passed as a `file:///...` URI (percent-encoded, ending
    /// in `/`); `None` passes NULL. Every message the FMU logs goes to `sink`.
    pub fn instantiate(
        binary: Arc<Fmi2Binary>,
        instance_name: &str,
        guid: &str,
        resource_dir: Option<&Path>,
        logging_on: bool,
        sink: LogSink,
    ) -> Result<Self, CallError> {
        const F: &str = "fmi2Instantiate";
        let not_called = |message: String| CallError {
            function: F,
            instance: instance_name.to_owned(),
            status: CallStatus::NotCalled,
            message,
        };
        if binary.is_fatal() {
            return Err(not_called(fatal_message()));
        }
        if instance_name.trim().is_empty() {
            return Err(not_called(
                "FMI 2.0 requires a non-empty instance name; give the instance a name".into(),
            ));
        }
        let c_name = c_string(instance_name, "the instance name").map_err(not_called)?;
        let c_guid = c_string(guid, "the GUID").map_err(not_called)?;
        let uri = match resource_dir {
            None => None,
            Some(dir) => Some(directory_uri(dir).map_err(|error| {
                not_called(format!(
                    "could not make resource directory {} absolute: {error}",
                    dir.display()
                ))
            })?),
        };
        let c_uri = match &uri {
            None => None,
            Some(uri) => Some(c_string(uri, "the resource URI").map_err(not_called)?),
        };

        let env = Pinned::new(LogEnvironment::new(instance_name, sink));
        let callbacks = Pinned::new(callback_functions(env.as_ptr()));
        let log_mark = env.get().mark();
        // SAFETY: the strings are NUL-terminated and live across the call (the
        // URI may be NULL, which FMI's "no resources" case allows); `callbacks`
        // and the environment it points to are heap allocations that the
        // returned instance owns until after `fmi2FreeInstance` (and that are
        // freed right here if the FMU returns NULL); the function pointer is
        // valid while `binary` is alive.
        let component = unsafe {
            (binary.functions().instantiate)(
                c_name.as_ptr(),
                fmi2::fmi2CoSimulation,
                c_guid.as_ptr(),
                c_uri.as_ref().map_or(ptr::null(), |uri| uri.as_ptr()),
                callbacks.as_ptr(),
                fmi_bool(false),
                fmi_bool(logging_on),
            )
        };
        let Some(component) = NonNull::new(component) else {
            let log = match env.get().last_since(log_mark) {
                Some(record) => format!("the FMU's last log message: {record}"),
                None => "the FMU sent no log message".to_owned(),
            };
            return Err(CallError {
                function: F,
                instance: instance_name.to_owned(),
                status: CallStatus::Refused,
                message: format!(
                    "{log}; check that GUID \"{guid}\" is the guid of the modelDescription.xml \
                     this binary came with, and that the resource location {} is right",
                    uri.as_deref().unwrap_or("(none given)")
                ),
            });
        };
        Ok(Fmi2Instance {
            binary,
            component,
            env,
            callbacks,
            name: instance_name.to_owned(),
            busy: Cell::new(false),
            id: NEXT_INSTANCE_ID.fetch_add(1, Ordering::Relaxed),
            states: RefCell::new(Vec::new()),
        })
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The binary this instance belongs to.
    pub fn binary(&self) -> &Arc<Fmi2Binary> {
        &self.binary
    }

    /// The binary's resolved functions, for tests that deliberately make calls
    /// the safe API rules out (e.g. with NULL pointers).
    pub fn functions(&self) -> &Fmi2Functions {
        self.binary.functions()
    }

    /// The FMU's `fmi2Component`, for use with [`functions`](Self::functions).
    ///
    /// # Safety
    ///
    /// Using the pointer is the caller's responsibility: only while `self` is
    /// alive, never concurrently with another call into this instance, never
    /// with `fmi2FreeInstance` (the wrapper frees it), and only with functions of
    /// this instance's binary.
    pub unsafe fn component_ptr(&self) -> fmi2Component {
        self.component.as_ptr()
    }

    // ----- call machinery ---------------------------------------------------

    fn error(&self, function: &'static str, status: CallStatus, message: String) -> CallError {
        CallError {
            function,
            instance: self.name.clone(),
            status,
            message,
        }
    }

    fn not_called(&self, function: &'static str, message: String) -> CallError {
        self.error(function, CallStatus::NotCalled, message)
    }

    /// Checks that a call may be made and marks the instance busy.
    fn begin(&self, function: &'static str) -> Result<CallGuard<'_>, CallError> {
        if self.binary.is_fatal() {
            return Err(self.not_called(function, fatal_message()));
        }
        if self.busy.replace(true) {
            return Err(self.not_called(
                function,
                "called while another call into this instance is running (from its log \
                 sink?); FMI calls into one instance must not be nested"
                    .into(),
            ));
        }
        Ok(CallGuard {
            busy: &self.busy,
            log_mark: self.env.get().mark(),
        })
    }

    /// Turns the raw status of a finished call into the result.
    fn finish(
        &self,
        function: &'static str,
        guard: CallGuard<'_>,
        raw: fmi2Status,
        accept: Accept,
    ) -> Result<fmi2::Status, CallError> {
        let log_mark = guard.log_mark;
        drop(guard);
        let status = match fmi2::Status::from_raw(raw) {
            Ok(status) => status,
            Err(raw) => {
                return Err(self.failure(
                    function,
                    CallStatus::Unknown(raw),
                    log_mark,
                    "treat the FMU as faulty: reset or drop the instance",
                ));
            }
        };
        let hint = match status {
            fmi2::Status::Ok | fmi2::Status::Warning => return Ok(status),
            fmi2::Status::Discard if accept != Accept::Result => return Ok(status),
            fmi2::Status::Pending if accept == Accept::Pending => return Ok(status),
            fmi2::Status::Discard => "the FMU could not produce the result",
            fmi2::Status::Pending => {
                "only fmi2DoStep may return fmi2Pending (and only when asynchronous steps were \
                 offered, which this master does not); the FMU is faulty"
            }
            fmi2::Status::Error => {
                "the FMU reported an error (its log message, if any, says why); this instance \
                 cannot continue without being reset"
            }
            fmi2::Status::Fatal => {
                self.binary.set_fatal();
                "every instance of this FMU is now unusable and no further calls will be \
                 made; drop them and run the simulation again in a new process"
            }
        };
        Err(self.failure(function, CallStatus::Returned(status), log_mark, hint))
    }

    fn failure(
        &self,
        function: &'static str,
        status: CallStatus,
        log_mark: u64,
        hint: &str,
    ) -> CallError {
        let message = match self.env.get().last_since(log_mark) {
            Some(record) => format!("{hint}; the FMU's last log message: {record}"),
            None => {
                format!("{hint}; the FMU logged nothing about it (turn logging on for details)")
            }
        };
        self.error(function, status, message)
    }

    fn check_len(
        &self,
        function: &'static str,
        what: &str,
        references: usize,
        values: usize,
    ) -> Result<(), CallError> {
        if references == values {
            Ok(())
        } else {
            Err(self.not_called(
                function,
                format!(
                    "got {references} value references but {values} {what}; pass slices of \
                     equal length"
                ),
            ))
        }
    }

    /// Calls one of the functions taking only the component.
    fn call_component_only(
        &self,
        function: &'static str,
        f: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    ) -> Result<fmi2::Status, CallError> {
        let guard = self.begin(function)?;
        // SAFETY: `f` is a function of this instance's binary (alive through
        // `self.binary`) taking only the component, which is live (freed only in
        // drop); `guard` serializes the call.
        let raw = unsafe { f(self.component.as_ptr()) };
        self.finish(function, guard, raw, Accept::Default)
    }

    // ----- the FMI functions ------------------------------------------------

    /// `fmi2SetDebugLogging`: turns debug logging on or off for `categories`
    /// (all categories if empty).
    pub fn set_debug_logging(
        &self,
        on: bool,
        categories: &[&str],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2SetDebugLogging";
        let owned = categories
            .iter()
            .map(|category| c_string(category, "a log category"))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|message| self.not_called(F, message))?;
        let pointers: Vec<fmi2String> = owned.iter().map(|category| category.as_ptr()).collect();
        let guard = self.begin(F)?;
        // SAFETY: live component (see `call_component_only`); `pointers` holds
        // `pointers.len()` NUL-terminated strings that outlive the call.
        let raw = unsafe {
            (self.functions().set_debug_logging)(
                self.component.as_ptr(),
                fmi_bool(on),
                pointers.len(),
                pointers.as_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2SetupExperiment`. `None` means "not defined" for tolerance and stop time.
    pub fn setup_experiment(
        &self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2SetupExperiment";
        let guard = self.begin(F)?;
        // SAFETY: live component; plain values only.
        let raw = unsafe {
            (self.functions().setup_experiment)(
                self.component.as_ptr(),
                fmi_bool(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                start,
                fmi_bool(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&self) -> Result<fmi2::Status, CallError> {
        self.call_component_only(
            "fmi2EnterInitializationMode",
            self.functions().enter_initialization_mode,
        )
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&self) -> Result<fmi2::Status, CallError> {
        self.call_component_only(
            "fmi2ExitInitializationMode",
            self.functions().exit_initialization_mode,
        )
    }

    /// `fmi2Terminate`.
    pub fn terminate(&self) -> Result<fmi2::Status, CallError> {
        self.call_component_only("fmi2Terminate", self.functions().terminate)
    }

    /// `fmi2Reset`.
    pub fn reset(&self) -> Result<fmi2::Status, CallError> {
        self.call_component_only("fmi2Reset", self.functions().reset)
    }

    /// `fmi2GetReal`: `values[i]` receives the value of `references[i]`.
    pub fn get_real(
        &self,
        references: &[u32],
        values: &mut [f64],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2GetReal";
        self.check_len(F, "values", references.len(), values.len())?;
        let guard = self.begin(F)?;
        // SAFETY: live component; `references` and `values` both hold
        // `references.len()` elements (checked above) and outlive the call.
        let raw = unsafe {
            (self.functions().get_real)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                values.as_mut_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(
        &self,
        references: &[u32],
        values: &mut [i32],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2GetInteger";
        self.check_len(F, "values", references.len(), values.len())?;
        let guard = self.begin(F)?;
        // SAFETY: as in `get_real` (`i32` is `fmi2Integer`).
        let raw = unsafe {
            (self.functions().get_integer)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                values.as_mut_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(
        &self,
        references: &[u32],
        values: &mut [bool],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2GetBoolean";
        self.check_len(F, "values", references.len(), values.len())?;
        let mut raw_values: Vec<fmi2Boolean> = vec![fmi2::fmi2False; values.len()];
        let guard = self.begin(F)?;
        // SAFETY: live component; `references` and `raw_values` both hold
        // `references.len()` elements and outlive the call.
        let raw = unsafe {
            (self.functions().get_boolean)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                raw_values.as_mut_ptr(),
            )
        };
        let status = self.finish(F, guard, raw, Accept::Default)?;
        for (value, raw_value) in values.iter_mut().zip(&raw_values) {
            *value = *raw_value != fmi2::fmi2False;
        }
        Ok(status)
    }

    /// `fmi2GetString`: the strings are copied at once (the FMU owns them only
    /// until its next call). Invalid UTF-8 is replaced with U+FFFD.
    pub fn get_string(&self, references: &[u32]) -> Result<Vec<String>, CallError> {
        const F: &str = "fmi2GetString";
        let mut pointers: Vec<fmi2String> = vec![ptr::null(); references.len()];
        let guard = self.begin(F)?;
        // SAFETY: live component; `references` and `pointers` both hold
        // `references.len()` elements and outlive the call.
        let raw = unsafe {
            (self.functions().get_string)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                pointers.as_mut_ptr(),
            )
        };
        let status = self.finish(F, guard, raw, Accept::Result)?;
        let mut strings = Vec::with_capacity(pointers.len());
        for (reference, &pointer) in references.iter().zip(&pointers) {
            if pointer.is_null() {
                return Err(self.error(
                    F,
                    CallStatus::InvalidResult(status),
                    format!(
                        "the FMU returned a NULL string for value reference {reference}; \
                         the FMU is faulty"
                    ),
                ));
            }
            // SAFETY: non-NULL; FMI requires a NUL-terminated string that stays
            // valid until the next call into the instance, and it is copied now.
            strings.push(
                unsafe { CStr::from_ptr(pointer) }
                    .to_string_lossy()
                    .into_owned(),
            );
        }
        Ok(strings)
    }

    /// `fmi2SetReal`.
    pub fn set_real(&self, references: &[u32], values: &[f64]) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2SetReal";
        self.check_len(F, "values", references.len(), values.len())?;
        let guard = self.begin(F)?;
        // SAFETY: live component; both slices hold `references.len()` elements
        // and outlive the call.
        let raw = unsafe {
            (self.functions().set_real)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                values.as_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(
        &self,
        references: &[u32],
        values: &[i32],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2SetInteger";
        self.check_len(F, "values", references.len(), values.len())?;
        let guard = self.begin(F)?;
        // SAFETY: as in `set_real` (`i32` is `fmi2Integer`).
        let raw = unsafe {
            (self.functions().set_integer)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                values.as_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(
        &self,
        references: &[u32],
        values: &[bool],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2SetBoolean";
        self.check_len(F, "values", references.len(), values.len())?;
        let raw_values: Vec<fmi2Boolean> = values.iter().map(|&value| fmi_bool(value)).collect();
        let guard = self.begin(F)?;
        // SAFETY: live component; `references` and `raw_values` both hold
        // `references.len()` elements and outlive the call.
        let raw = unsafe {
            (self.functions().set_boolean)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                raw_values.as_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2SetString`. Strings must not contain NUL bytes.
    pub fn set_string(
        &self,
        references: &[u32],
        values: &[&str],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2SetString";
        self.check_len(F, "values", references.len(), values.len())?;
        let owned = values
            .iter()
            .map(|value| c_string(value, "a string value"))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|message| self.not_called(F, message))?;
        let pointers: Vec<fmi2String> = owned.iter().map(|value| value.as_ptr()).collect();
        let guard = self.begin(F)?;
        // SAFETY: live component; `references` and `pointers` both hold
        // `references.len()` elements, the strings are NUL-terminated, and all
        // outlive the call (the FMU copies them, as FMI requires).
        let raw = unsafe {
            (self.functions().set_string)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                pointers.as_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2DoStep` from `current` over `step`. `fmi2Discard` (a partial step:
    /// see [`get_real_status`](Self::get_real_status) with
    /// [`StatusKind::LastSuccessfulTime`]) and `fmi2Pending` are returned as `Ok`.
    pub fn do_step(
        &self,
        current: f64,
        step: f64,
        no_set_prior: bool,
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2DoStep";
        let guard = self.begin(F)?;
        // SAFETY: live component; plain values only.
        let raw = unsafe {
            (self.functions().do_step)(
                self.component.as_ptr(),
                current,
                step,
                fmi_bool(no_set_prior),
            )
        };
        self.finish(F, guard, raw, Accept::Pending)
    }

    /// `fmi2CancelStep`.
    pub fn cancel_step(&self) -> Result<fmi2::Status, CallError> {
        self.call_component_only("fmi2CancelStep", self.functions().cancel_step)
    }

    /// `fmi2GetStatus`; `None` if the FMU cannot say (it returned `fmi2Discard`).
    pub fn get_status(&self, kind: StatusKind) -> Result<Option<fmi2::Status>, CallError> {
        const F: &str = "fmi2GetStatus";
        let mut value: fmi2Status = fmi2::Status::Ok as fmi2Status;
        let guard = self.begin(F)?;
        // SAFETY: live component; `value` is a valid out-pointer for the call.
        let raw = unsafe {
            (self.functions().get_status)(self.component.as_ptr(), kind.raw(), &mut value)
        };
        if self.finish(F, guard, raw, Accept::Default)? == fmi2::Status::Discard {
            return Ok(None);
        }
        fmi2::Status::from_raw(value).map(Some).map_err(|raw| {
            self.error(
                F,
                CallStatus::InvalidResult(fmi2::Status::Ok),
                format!("the FMU reported status value {raw}, which is not an fmi2Status"),
            )
        })
    }

    /// `fmi2GetRealStatus`; `None` if the FMU cannot say (it returned `fmi2Discard`).
    pub fn get_real_status(&self, kind: StatusKind) -> Result<Option<f64>, CallError> {
        const F: &str = "fmi2GetRealStatus";
        let mut value = 0.0;
        let guard = self.begin(F)?;
        // SAFETY: live component; `value` is a valid out-pointer for the call.
        let raw = unsafe {
            (self.functions().get_real_status)(self.component.as_ptr(), kind.raw(), &mut value)
        };
        let status = self.finish(F, guard, raw, Accept::Default)?;
        Ok((status != fmi2::Status::Discard).then_some(value))
    }

    /// `fmi2GetIntegerStatus`; `None` if the FMU cannot say (it returned `fmi2Discard`).
    pub fn get_integer_status(&self, kind: StatusKind) -> Result<Option<i32>, CallError> {
        const F: &str = "fmi2GetIntegerStatus";
        let mut value = 0;
        let guard = self.begin(F)?;
        // SAFETY: live component; `value` is a valid out-pointer for the call.
        let raw = unsafe {
            (self.functions().get_integer_status)(self.component.as_ptr(), kind.raw(), &mut value)
        };
        let status = self.finish(F, guard, raw, Accept::Default)?;
        Ok((status != fmi2::Status::Discard).then_some(value))
    }

    /// `fmi2GetBooleanStatus`; `None` if the FMU cannot say (it returned `fmi2Discard`).
    pub fn get_boolean_status(&self, kind: StatusKind) -> Result<Option<bool>, CallError> {
        const F: &str = "fmi2GetBooleanStatus";
        let mut value = fmi2::fmi2False;
        let guard = self.begin(F)?;
        // SAFETY: live component; `value` is a valid out-pointer for the call.
        let raw = unsafe {
            (self.functions().get_boolean_status)(self.component.as_ptr(), kind.raw(), &mut value)
        };
        let status = self.finish(F, guard, raw, Accept::Default)?;
        Ok((status != fmi2::Status::Discard).then_some(value != fmi2::fmi2False))
    }

    /// `fmi2GetStringStatus` (copied at once); `None` if the FMU cannot say (it
    /// returned `fmi2Discard`).
    pub fn get_string_status(&self, kind: StatusKind) -> Result<Option<String>, CallError> {
        const F: &str = "fmi2GetStringStatus";
        let mut value: fmi2String = ptr::null();
        let guard = self.begin(F)?;
        // SAFETY: live component; `value` is a valid out-pointer for the call.
        let raw = unsafe {
            (self.functions().get_string_status)(self.component.as_ptr(), kind.raw(), &mut value)
        };
        let status = self.finish(F, guard, raw, Accept::Default)?;
        if status == fmi2::Status::Discard {
            return Ok(None);
        }
        if value.is_null() {
            return Err(self.error(
                F,
                CallStatus::InvalidResult(status),
                "the FMU returned a NULL string; the FMU is faulty".into(),
            ));
        }
        // SAFETY: non-NULL; FMI requires a NUL-terminated string valid until the
        // next call into the instance, and it is copied now.
        Ok(Some(
            unsafe { CStr::from_ptr(value) }
                .to_string_lossy()
                .into_owned(),
        ))
    }

    /// `fmi2GetDirectionalDerivative`: `dv_unknown = J · dv_known` for the
    /// Jacobian of `unknowns` with respect to `knowns`.
    pub fn get_directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2GetDirectionalDerivative";
        self.check_len(
            F,
            "seed values (dv_known) for the knowns",
            knowns.len(),
            dv_known.len(),
        )?;
        self.check_len(
            F,
            "result slots (dv_unknown) for the unknowns",
            unknowns.len(),
            dv_unknown.len(),
        )?;
        let guard = self.begin(F)?;
        // SAFETY: live component; each pointer covers the length passed with it
        // (checked above) and outlives the call.
        let raw = unsafe {
            (self.functions().get_directional_derivative)(
                self.component.as_ptr(),
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                dv_known.as_ptr(),
                dv_unknown.as_mut_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2SetRealInputDerivatives`: derivative of order `orders[i]` of input
    /// `references[i]` is `values[i]`.
    pub fn set_real_input_derivatives(
        &self,
        references: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2SetRealInputDerivatives";
        self.check_len(F, "orders", references.len(), orders.len())?;
        self.check_len(F, "values", references.len(), values.len())?;
        let guard = self.begin(F)?;
        // SAFETY: live component; the three slices hold `references.len()`
        // elements (checked above) and outlive the call.
        let raw = unsafe {
            (self.functions().set_real_input_derivatives)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                orders.as_ptr(),
                values.as_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2GetRealOutputDerivatives`.
    pub fn get_real_output_derivatives(
        &self,
        references: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2GetRealOutputDerivatives";
        self.check_len(F, "orders", references.len(), orders.len())?;
        self.check_len(F, "values", references.len(), values.len())?;
        let guard = self.begin(F)?;
        // SAFETY: live component; the three slices hold `references.len()`
        // elements (checked above) and outlive the call.
        let raw = unsafe {
            (self.functions().get_real_output_derivatives)(
                self.component.as_ptr(),
                references.as_ptr(),
                references.len(),
                orders.as_ptr(),
                values.as_mut_ptr(),
            )
        };
        self.finish(F, guard, raw, Accept::Default)
    }

    // ----- FMU state --------------------------------------------------------

    /// `fmi2GetFMUstate` into a new state, held by the instance until
    /// [`free_fmu_state`](Self::free_fmu_state) or until the instance is dropped.
    pub fn get_fmu_state(&self) -> Result<FmuState, CallError> {
        const F: &str = "fmi2GetFMUstate";
        let mut state: fmi2FMUstate = ptr::null_mut();
        let guard = self.begin(F)?;
        // SAFETY: live component; `state` is NULL on input, so the FMU allocates
        // a new state and writes its pointer there.
        let raw = unsafe { (self.functions().get_fmu_state)(self.component.as_ptr(), &mut state) };
        self.new_state(F, guard, raw, state)
    }

    /// `fmi2GetFMUstate` into an existing state, which the FMU overwrites.
    pub fn update_fmu_state(&self, state: &mut FmuState) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2GetFMUstate";
        let mut pointer = self.state_ptr(F, state)?;
        let guard = self.begin(F)?;
        // SAFETY: live component; `pointer` is a state this instance returned
        // and has not freed (`state_ptr`), so the FMU overwrites it in place.
        let raw =
            unsafe { (self.functions().get_fmu_state)(self.component.as_ptr(), &mut pointer) };
        // Whatever the status, keep what the FMU left there: that is what it
        // will expect to be freed.
        self.states.borrow_mut()[state.slot] = pointer;
        let status = self.finish(F, guard, raw, Accept::Result)?;
        if pointer.is_null() {
            return Err(self.error(
                F,
                CallStatus::InvalidResult(status),
                "the FMU replaced the state with NULL; the FMU is faulty".into(),
            ));
        }
        Ok(status)
    }

    /// `fmi2SetFMUstate`: restores `state`.
    pub fn set_fmu_state(&self, state: &FmuState) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2SetFMUstate";
        let pointer = self.state_ptr(F, state)?;
        let guard = self.begin(F)?;
        // SAFETY: live component; `pointer` is a live state of this instance
        // (`state_ptr`).
        let raw = unsafe { (self.functions().set_fmu_state)(self.component.as_ptr(), pointer) };
        self.finish(F, guard, raw, Accept::Default)
    }

    /// `fmi2SerializedFMUstateSize` then `fmi2SerializeFMUstate`.
    pub fn serialize_fmu_state(&self, state: &FmuState) -> Result<Vec<u8>, CallError> {
        const SIZE: &str = "fmi2SerializedFMUstateSize";
        const F: &str = "fmi2SerializeFMUstate";
        let pointer = self.state_ptr(SIZE, state)?;
        let mut size = 0usize;
        let guard = self.begin(SIZE)?;
        // SAFETY: live component; `pointer` is a live state of this instance;
        // `size` is a valid out-pointer.
        let raw = unsafe {
            (self.functions().serialized_fmu_state_size)(
                self.component.as_ptr(),
                pointer,
                &mut size,
            )
        };
        self.finish(SIZE, guard, raw, Accept::Result)?;
        let mut bytes = vec![0u8; size];
        let guard = self.begin(F)?;
        // SAFETY: live component and state as above; `bytes` holds `size`
        // writable bytes (`u8` and `fmi2Byte` have the same layout).
        let raw = unsafe {
            (self.functions().serialize_fmu_state)(
                self.component.as_ptr(),
                pointer,
                bytes.as_mut_ptr().cast::<c_char>(),
                size,
            )
        };
        self.finish(F, guard, raw, Accept::Result)?;
        Ok(bytes)
    }

    /// `fmi2DeSerializeFMUstate` into a new state.
    pub fn deserialize_fmu_state(&self, bytes: &[u8]) -> Result<FmuState, CallError> {
        const F: &str = "fmi2DeSerializeFMUstate";
        let mut state: fmi2FMUstate = ptr::null_mut();
        let guard = self.begin(F)?;
        // SAFETY: live component; `bytes` holds `bytes.len()` readable bytes;
        // `state` is NULL, so the FMU allocates a new state.
        let raw = unsafe {
            (self.functions().deserialize_fmu_state)(
                self.component.as_ptr(),
                bytes.as_ptr().cast::<c_char>(),
                bytes.len(),
                &mut state,
            )
        };
        self.new_state(F, guard, raw, state)
    }

    /// `fmi2FreeFMUstate` of a state now, reporting the FMU's answer.
    pub fn free_fmu_state(&self, state: FmuState) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2FreeFMUstate";
        let pointer = self.state_ptr(F, &state)?;
        self.states.borrow_mut()[state.slot] = ptr::null_mut();
        self.free_state(pointer)
    }

    /// How many FMU states this instance holds.
    pub fn live_fmu_states(&self) -> usize {
        self.states.borrow().iter().filter(|p| !p.is_null()).count()
    }

    /// Keeps a state the FMU just created in a free slot.
    fn new_state(
        &self,
        function: &'static str,
        guard: CallGuard<'_>,
        raw: fmi2Status,
        state: fmi2FMUstate,
    ) -> Result<FmuState, CallError> {
        // Own whatever the FMU returned, even on failure, so that it is freed.
        let handle = (!state.is_null()).then(|| {
            let mut states = self.states.borrow_mut();
            let slot = match states.iter().position(|p| p.is_null()) {
                Some(free) => free,
                None => {
                    states.push(ptr::null_mut());
                    states.len() - 1
                }
            };
            states[slot] = state;
            FmuState {
                owner: self.id,
                owner_name: self.name.clone(),
                slot,
            }
        });
        let status = self.finish(function, guard, raw, Accept::Result)?;
        handle.ok_or_else(|| {
            self.error(
                function,
                CallStatus::InvalidResult(status),
                "the FMU reported success but returned a NULL state; the FMU is faulty".into(),
            )
        })
    }

    /// The pointer behind `state`, checking that it belongs to this instance and is live.
    fn state_ptr(
        &self,
        function: &'static str,
        state: &FmuState,
    ) -> Result<fmi2FMUstate, CallError> {
        if state.owner != self.id {
            return Err(self.not_called(
                function,
                format!(
                    "the FMU state belongs to instance '{}'; pass a state taken from this instance",
                    state.owner_name
                ),
            ));
        }
        let pointer = self
            .states
            .borrow()
            .get(state.slot)
            .copied()
            .unwrap_or(ptr::null_mut());
        if pointer.is_null() {
            return Err(self.not_called(
                function,
                "the FMU state is empty (the FMU set it to NULL in an earlier call); take a new \
                 one with get_fmu_state"
                    .into(),
            ));
        }
        Ok(pointer)
    }

    /// `fmi2FreeFMUstate`.
    fn free_state(&self, state: fmi2FMUstate) -> Result<fmi2::Status, CallError> {
        const F: &str = "fmi2FreeFMUstate";
        if state.is_null() {
            return Ok(fmi2::Status::Ok);
        }
        let mut state = state;
        let guard = self.begin(F)?;
        // SAFETY: live component; `state` is a live state of this instance, taken
        // out of its slot by the caller so it is freed once.
        let raw = unsafe { (self.functions().free_fmu_state)(self.component.as_ptr(), &mut state) };
        self.finish(F, guard, raw, Accept::Default)
    }
}

impl Drop for Fmi2Instance {
    fn drop(&mut self) {
        if self.binary.is_fatal() {
            // FMI forbids every call after fmi2Fatal. The FMU may still use the
            // environment and callbacks: leak them with the instance.
            let live = self.live_fmu_states();
            if live > 0 {
                self.env.get().report(
                    fmi2::Status::Warning,
                    format!("after fmi2Fatal, {live} FMU state(s) cannot be freed: the state is leaked with the instance"),
                );
            }
            self.env.leak();
            self.callbacks.leak();
            return;
        }
        let states = std::mem::take(&mut *self.states.borrow_mut());
        for state in states {
            if let Err(error) = self.free_state(state) {
                self.env.get().report(
                    fmi2::Status::Warning,
                    format!("freeing an FMU state before fmi2FreeInstance: {error} (the state is leaked)"),
                );
            }
        }
        // SAFETY: the component is live and freed only here, once; its states were
        // freed just above; the environment and callbacks stay allocated until the
        // fields drop, after this call has returned.
        unsafe { (self.functions().free_instance)(self.component.as_ptr()) };
    }
}

/// A saved FMU state (`fmi2FMUstate`) of one instance: a handle, owned by the
/// caller, to a state the instance holds until [`Fmi2Instance::free_fmu_state`]
/// or until the instance is dropped (which frees every state it still holds
/// before `fmi2FreeInstance`). A handle of another instance is refused.
#[derive(Debug, PartialEq, Eq)]
pub struct FmuState {
    owner: u64,
    owner_name: String,
    slot: usize,
}

/// The message for calls refused after an `fmi2Fatal`.
fn fatal_message() -> String {
    "an earlier call on an instance of this FMU returned fmi2Fatal, after which FMI forbids \
     any further call; drop its instances and run the simulation again in a new process"
        .to_owned()
}

/// A C copy of `value`; the error names `what` if it contains a NUL byte.
fn c_string(value: &str, what: &str) -> Result<CString, String> {
    CString::new(value).map_err(|error| {
        format!(
            "{what} contains a NUL byte at position {}, which C strings cannot hold; remove it",
            error.nul_position()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c_string_rejects_nul() {
        let error = c_string("a\0b", "the GUID").unwrap_err();
        assert!(error.contains("the GUID"), "{error}");
        assert!(error.contains("position 1"), "{error}");
    }

    #[test]
    fn instance_is_send() {
        fn is_send<T: Send>() {}
        is_send::<Fmi2Instance>();
    }

    #[test]
    fn status_kind_values() {
        assert_eq!(StatusKind::DoStepStatus.raw(), fmi2::fmi2DoStepStatus);
        assert_eq!(StatusKind::PendingStatus.raw(), fmi2::fmi2PendingStatus);
        assert_eq!(
            StatusKind::LastSuccessfulTime.raw(),
            fmi2::fmi2LastSuccessfulTime
        );
        assert_eq!(StatusKind::Terminated.raw(), fmi2::fmi2Terminated);
    }
}
