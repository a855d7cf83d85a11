//! The Rust half of the FMI logger callback, and the other callbacks handed to
//! `fmi2Instantiate`.
//!
//! The FMU calls `cosim_fmi2_logger` (C, `csrc/logger.c`), which formats the
//! printf-style message and calls [`cosim_fmi2_log_sink`] here with the finished
//! string. The `componentEnvironment` pointer the FMU passes back is the address of
//! the [`LogEnvironment`] owned by the [`Fmi2Instance`](super::Fmi2Instance), which
//! turns the strings into a [`LogRecord`] and hands it to the instance's [`LogSink`].

use std::ffi::{CStr, c_char, c_int, c_void};
use std::fmt;
use std::io::Write;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use fmi2::{fmi2ComponentEnvironment, fmi2Status, fmi2String};

/// One message an FMU sent through the FMI logger callback, already formatted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogRecord {
    /// The instance name the FMU gave (the wrapper's own name if the FMU passed NULL).
    pub instance: String,
    /// The status the FMU attached to the message.
    pub status: fmi2::Status,
    /// The log category (empty if the FMU passed NULL).
    pub category: String,
    /// The message with its printf arguments substituted.
    pub message: String,
}

impl fmt::Display for LogRecord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}] {}", self.status, self.instance)?;
        if !self.category.is_empty() {
            write!(f, " ({})", self.category)?;
        }
        write!(f, ": {}", self.message)
    }
}

/// Where an instance's log records go. Called from whatever thread the FMU logs
/// on, possibly while one of the instance's methods is running; it must not
/// block on that instance.
pub type LogSink = Arc<dyn Fn(&LogRecord) + Send + Sync>;

/// A sink that writes every record to standard error.
pub fn stderr_sink() -> LogSink {
    Arc::new(|record: &LogRecord| warn(format_args!("{record}")))
}

/// Writes a line to standard error, ignoring failure (unlike `eprintln!`, which
/// panics; this runs inside a C callback).
fn warn(args: fmt::Arguments<'_>) {
    let _ = writeln!(std::io::stderr().lock(), "{args}");
}

/// Marks a live [`LogEnvironment`], so that a foreign pointer that is obviously
/// not one (an FMU passing back the wrong pointer) is caught instead of used.
const ENVIRONMENT_MAGIC: u64 = 0x636f_7369_6d5f_656e; // "cosim_en"

/// What `componentEnvironment` points to. Owned by the instance wrapper, on the
/// heap at a fixed address, until after `fmi2FreeInstance` has returned.
pub(crate) struct LogEnvironment {
    magic: u64,
    instance_name: String,
    sink: LogSink,
    /// Number of records delivered so far.
    count: AtomicU64,
    /// The most recent record, for error messages.
    last: Mutex<Option<LogRecord>>,
}

impl LogEnvironment {
    pub(crate) fn new(instance_name: &str, sink: LogSink) -> Self {
        LogEnvironment {
            magic: ENVIRONMENT_MAGIC,
            instance_name: instance_name.to_owned(),
            sink,
            count: AtomicU64::new(0),
            last: Mutex::new(None),
        }
    }

    /// How many records have been delivered; compare with [`last_since`](Self::last_since).
    pub(crate) fn mark(&self) -> u64 {
        self.count.load(Ordering::Acquire)
    }

    /// The last record, if one arrived after `mark` was taken.
    pub(crate) fn last_since(&self, mark: u64) -> Option<LogRecord> {
        if self.count.load(Ordering::Acquire) == mark {
            return None;
        }
        self.last
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Hands a record to the sink and remembers it. A panicking sink is
    /// contained: the panic must not unwind into the FMU's C frames.
    pub(crate) fn deliver(&self, record: LogRecord) {
        if catch_unwind(AssertUnwindSafe(|| (self.sink)(&record))).is_err() {
            warn(format_args!(
                "cosim: the log sink of FMU instance '{}' panicked; the record was: {record}",
                self.instance_name
            ));
        }
        *self.last.lock().unwrap_or_else(PoisonError::into_inner) = Some(record);
        self.count.fetch_add(1, Ordering::AcqRel);
    }

    /// A record the master itself reports about the instance (category "cosim").
    pub(crate) fn report(&self, status: fmi2::Status, message: String) {
        self.deliver(LogRecord {
            instance: self.instance_name.clone(),
            status,
            category: "cosim".to_owned(),
            message,
        });
    }
}

unsafe extern "C" {
    /// The C shim in `csrc/logger.c`: formats `message` with the variadic
    /// arguments and calls [`cosim_fmi2_log_sink`].
    fn cosim_fmi2_logger(
        env: fmi2ComponentEnvironment,
        instance_name: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
    /// `calloc` wrapper (never returns NULL for a zero-sized request).
    fn cosim_fmi2_calloc(nobj: usize, size: usize) -> *mut c_void;
    /// `free` wrapper.
    fn cosim_fmi2_free(obj: *mut c_void);
    /// Tells the shim where to deliver the formatted messages.
    fn cosim_fmi2_set_log_sink(
        sink: unsafe extern "C" fn(
            fmi2ComponentEnvironment,
            fmi2String,
            c_int,
            fmi2String,
            fmi2String,
        ),
    );
}

/// The `fmi2CallbackFunctions` for an instance whose environment is `env`.
pub(crate) fn callback_functions(env: *const LogEnvironment) -> fmi2::fmi2CallbackFunctions {
    static SINK: std::sync::Once = std::sync::Once::new();
    // SAFETY: stores a function pointer (atomically, on the C side); the function
    // has the signature the shim calls it with.
    SINK.call_once(|| unsafe { cosim_fmi2_set_log_sink(cosim_fmi2_log_sink) });
    fmi2::fmi2CallbackFunctions {
        logger: Some(cosim_fmi2_logger),
        allocateMemory: Some(cosim_fmi2_calloc),
        freeMemory: Some(cosim_fmi2_free),
        // NULL: doStep is synchronous (FMI 2.0 section 4.2.2).
        stepFinished: None,
        componentEnvironment: env.cast_mut().cast(),
    }
}

/// Copies a C string the FMU passed, `None` for NULL.
///
/// # Safety
///
/// `ptr` is NULL or points to a NUL-terminated string valid for the duration of
/// the call.
unsafe fn c_string(ptr: *const c_char) -> Option<String> {
    if ptr.is_null() {
        return None;
    }
    // SAFETY: non-NULL, and the caller guarantees a valid NUL-terminated string.
    Some(
        unsafe { CStr::from_ptr(ptr) }
            .to_string_lossy()
            .into_owned(),
    )
}

/// Called by the C shim with the formatted message (it is given this function by
/// [`callback_functions`], before any FMU can log).
///
/// # Safety
///
/// `env` must be NULL or the `componentEnvironment` of a live
/// [`Fmi2Instance`](super::Fmi2Instance) (a [`LogEnvironment`]); each string must
/// be NULL or NUL-terminated and valid for the duration of the call. The C shim
/// guarantees the strings; FMI guarantees that the FMU passes back the
/// environment pointer it was given, which the instance keeps alive until after
/// `fmi2FreeInstance` has returned.
unsafe extern "C" fn cosim_fmi2_log_sink(
    env: fmi2ComponentEnvironment,
    instance_name: fmi2String,
    status: c_int,
    category: fmi2String,
    message: fmi2String,
) {
    // Nothing may unwind into the FMU's C frames.
    let delivered = catch_unwind(|| {
        // SAFETY: this function's own contract, passed on unchanged.
        unsafe { log_sink(env, instance_name, status, category, message) }
    });
    if delivered.is_err() {
        warn(format_args!(
            "cosim: a log message from an FMU was lost (panic while delivering it)"
        ));
    }
}

/// The body of [`cosim_fmi2_log_sink`].
///
/// # Safety
///
/// As for [`cosim_fmi2_log_sink`].
unsafe fn log_sink(
    env: fmi2ComponentEnvironment,
    instance_name: fmi2String,
    status: c_int,
    category: fmi2String,
    message: fmi2String,
) {
    // SAFETY: the caller guarantees each string is NULL or valid for this call.
    let (instance, category, message) = unsafe {
        (
            c_string(instance_name),
            c_string(category),
            c_string(message),
        )
    };
    let (status, message) = match fmi2::Status::from_raw(status) {
        Ok(status) => (
            status,
            message.unwrap_or_else(|| "(the FMU logged a NULL message)".into()),
        ),
        Err(raw) => (
            fmi2::Status::Error,
            format!(
                "{} [cosim: the FMU logged this with status {raw}, which is not an fmi2Status]",
                message.as_deref().unwrap_or("(NULL message)")
            ),
        ),
    };
    let env = env.cast::<LogEnvironment>().cast_const();
    // SAFETY: `env` is NULL or points to a live LogEnvironment (caller contract);
    // checking `magic` additionally rejects a pointer that is plainly something else.
    let env = unsafe { env.as_ref() }.filter(|env| env.magic == ENVIRONMENT_MAGIC);
    let Some(env) = env else {
        warn(format_args!(
            "cosim: an FMU logged with a componentEnvironment that is not the one it was \
             given in fmi2Instantiate: [{status}] {} ({}): {message}",
            instance.as_deref().unwrap_or("?"),
            category.as_deref().unwrap_or("")
        ));
        return;
    };
    env.deliver(LogRecord {
        instance: instance.unwrap_or_else(|| env.instance_name.clone()),
        status,
        category: category.unwrap_or_default(),
        message,
    });
}
