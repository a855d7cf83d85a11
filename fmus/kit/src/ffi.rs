//! The C boundary of the export side: every `extern "C"` FMI 2.0 function forwards
//! here (through [`crate::export_fmu!`]). This module is the only place in the kit,
//! and so in every FMU of ours, that touches raw pointers. Each function:
//! checks its pointers and lengths, turns them into slices, runs the safe
//! [`Instance`] method inside `catch_unwind` (a panic becomes `fmi2Fatal` and a log
//! message, never an unwind into the host), and returns the status as a C int.

use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, OnceLock};

use fmi2::{
    Status, fmi2Boolean, fmi2Byte, fmi2CallbackFunctions, fmi2CallbackLogger, fmi2Component,
    fmi2ComponentEnvironment, fmi2FMUstate, fmi2Integer, fmi2Real, fmi2Status, fmi2StatusKind,
    fmi2String, fmi2Type, fmi2ValueReference,
};

use crate::instance::{Instance, Meta, Snapshot};
use crate::log::LogSink;
use crate::model::Model;
use crate::resources::resource_path;
use crate::variables::TableError;

/// Per-model process-wide data, held in a `static` that [`crate::export_fmu!`] declares.
pub type MetaCell<M> = OnceLock<Result<Arc<Meta<M>>, TableError>>;

const COMPONENT_MAGIC: u64 = 0x464d_554b_4954_4331; // "FMUKITC1"
const STATE_MAGIC: u64 = 0x464d_554b_4954_5331; // "FMUKITS1"

/// What an `fmi2Component` points to.
struct Component<M: Model> {
    magic: u64,
    instance: Instance<M>,
}

/// What an `fmi2FMUstate` points to.
struct StateBox<M: Model> {
    magic: u64,
    snapshot: Snapshot<M>,
}

/// The importer's logger callback, with the environment and instance name it wants back.
struct CallbackSink {
    logger: unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        ...
    ),
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
}

// SAFETY: the FMI standard lets the importer call an instance from any thread (one
// call at a time), so the environment pointer and callback it handed over must be
// usable from whichever thread makes the call; the sink is only used inside such calls.
unsafe impl Send for CallbackSink {}

/// Makes text safe as a printf format: the importer's logger treats `message` as one.
pub fn printf_escape(message: &str) -> CString {
    let escaped: String = message
        .chars()
        .filter(|&c| c != '\0')
        .flat_map(|c| if c == '%' { vec!['%', '%'] } else { vec![c] })
        .collect();
    CString::new(escaped).unwrap_or_default()
}

impl LogSink for CallbackSink {
    fn log(&self, status: Status, category: &str, message: &str) {
        let message = printf_escape(message);
        let category = printf_escape(category);
        // SAFETY: `logger` is the non-null callback the importer gave fmi2Instantiate,
        // called with its own environment pointer and NUL-terminated strings that live
        // until the call returns. No variadic arguments are passed: the message has
        // every '%' doubled, so the format consumes none.
        unsafe {
            (self.logger)(
                self.environment,
                self.instance_name.as_ptr(),
                status as fmi2Status,
                category.as_ptr(),
                message.as_ptr(),
            )
        }
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        format!("internal error (panic): {s}")
    } else if let Some(s) = payload.downcast_ref::<String>() {
        format!("internal error (panic): {s}")
    } else {
        "internal error (panic)".to_string()
    }
}

/// Reads a C string argument; `None` for NULL or invalid UTF-8.
///
/// # Safety
/// `p` must be NULL or point to a NUL-terminated string valid for the call.
unsafe fn c_str<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        return None;
    }
    // SAFETY: non-null, and the caller guarantees NUL termination and validity.
    unsafe { CStr::from_ptr(p) }.to_str().ok()
}

/// Resolves a component pointer to its instance, or `None` for NULL or a pointer
/// that is not one of ours (nothing can be logged then: there is no logger).
///
/// # Safety
/// `c` must be NULL or a pointer returned by [`instantiate`] for the same model and
/// not yet freed.
unsafe fn component<'a, M: Model>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    if c.is_null() {
        return None;
    }
    // SAFETY: the caller guarantees `c` came from `instantiate::<M>` (a live
    // `Box<Component<M>>`); the magic check catches the commonest misuse (a freed or
    // foreign pointer) on a best-effort basis.
    let comp = unsafe { &mut *(c as *mut Component<M>) };
    (comp.magic == COMPONENT_MAGIC).then_some(&mut comp.instance)
}

/// Runs `body` on the instance behind `c`, turning a panic into `fmi2Fatal`.
///
/// # Safety
/// As for [`component`].
unsafe fn call<M: Model>(
    c: fmi2Component,
    function: &str,
    body: impl FnOnce(&mut Instance<M>) -> Status,
) -> fmi2Status {
    // SAFETY: forwarded from the caller.
    let Some(inst) = (unsafe { component::<M>(c) }) else {
        return Status::Error as fmi2Status;
    };
    // After fmi2Fatal nothing but fmi2FreeInstance acts, argument checks included.
    if let Err(status) = inst.allow(function, u8::MAX) {
        return status as fmi2Status;
    }
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst))) {
        Ok(status) => status as fmi2Status,
        Err(payload) => inst.fatal(function, &panic_message(payload.as_ref())) as fmi2Status,
    }
}

/// Builds a slice from a C array argument, or explains why it cannot.
///
/// # Safety
/// If non-null, `p` must point to `n` valid elements for the duration of the call.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: non-null and, per the FMI contract the caller follows, `n` elements long.
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

/// # Safety
/// If non-null, `p` must point to `n` writable elements for the duration of the call.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: non-null, writable and `n` elements long per the FMI contract.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn null_arg<M: Model>(inst: &mut Instance<M>, function: &str, arg: &str) -> Status {
    inst.error(function, format!("argument {arg} is NULL; pass a valid pointer (arrays may be NULL only when their length is 0)"))
}

pub fn types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn version() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2Instantiate`.
///
/// # Safety
/// String arguments must be NULL or NUL-terminated; `functions` NULL or a valid
/// callback struct, as the FMI standard requires of the importer.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<M: Model>(
    meta: &MetaCell<M>,
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-null, and the importer passes a valid struct; copied so the
        // importer's struct need not outlive this call.
        let callbacks: fmi2CallbackFunctions = unsafe { *functions };
        // SAFETY: NULL or NUL-terminated, per the FMI contract.
        let name = unsafe { c_str(instance_name) };
        let logger: fmi2CallbackLogger = callbacks.logger;
        let sink = |name: &str| -> Option<Box<dyn LogSink>> {
            logger.map(|logger| {
                Box::new(CallbackSink {
                    logger,
                    environment: callbacks.componentEnvironment,
                    // Only the message is a printf format; the name goes unchanged.
                    instance_name: CString::new(name.replace('\0', "")).unwrap_or_default(),
                }) as Box<dyn LogSink>
            })
        };
        let refuse = |name: &str, message: String| {
            if let Some(s) = sink(name) {
                s.log(
                    Status::Error,
                    "logStatusError",
                    &format!("fmi2Instantiate: {message}"),
                );
            }
            std::ptr::null_mut()
        };
        let Some(name) = name else {
            return refuse("?", "instanceName is NULL or not UTF-8".into());
        };
        if name.trim().is_empty() {
            // FMI 2.0: instanceName is a non-empty string.
            return refuse(
                name,
                "instanceName is empty; FMI 2.0 requires a non-empty name for each instance".into(),
            );
        }
        let meta = match meta.get_or_init(Meta::<M>::build) {
            Ok(m) => m.clone(),
            Err(e) => return refuse(name, format!("the model's variable table is invalid: {e}")),
        };
        // SAFETY: NULL or NUL-terminated, per the FMI contract.
        let Some(guid) = (unsafe { c_str(guid) }) else {
            return refuse(name, "fmuGUID is NULL or not UTF-8".into());
        };
        // SAFETY: NULL or NUL-terminated, per the FMI contract.
        let location = unsafe { c_str(resource_location) };
        let mut warning = None;
        let resources = match location {
            None | Some("") => None,
            Some(uri) => match resource_path(uri) {
                Ok(p) => Some(p),
                Err(e) => {
                    warning = Some(format!("{e}; continuing without resources"));
                    None
                }
            },
        };
        match Instance::<M>::instantiate(
            meta,
            name,
            fmu_type,
            guid,
            resources,
            sink(name),
            logging_on != 0,
        ) {
            Ok(instance) => {
                if let Some(w) = warning
                    && let Some(s) = sink(name)
                {
                    s.log(
                        Status::Warning,
                        "logStatusWarning",
                        &format!("fmi2Instantiate: {w}"),
                    );
                }
                Box::into_raw(Box::new(Component {
                    magic: COMPONENT_MAGIC,
                    instance,
                })) as fmi2Component
            }
            Err(_) => std::ptr::null_mut(),
        }
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`; NULL is a no-op.
///
/// # Safety
/// `c` must be NULL or a live component of this model; it is invalid afterwards.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    // SAFETY: forwarded from the caller.
    if unsafe { component::<M>(c) }.is_none() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `c` is a live `Box<Component<M>>` from `instantiate` (checked
        // above); clearing the magic first makes a second free a detected no-op
        // as long as the memory has not been reused.
        let mut comp = unsafe { Box::from_raw(c as *mut Component<M>) };
        comp.instance.trace(|| "fmi2FreeInstance".to_string());
        comp.magic = 0;
        drop(comp);
    }));
}

/// # Safety
/// `c` a live component; `categories` NULL or `n` valid C strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    // SAFETY: forwarded; `categories` holds `n` pointers per the FMI contract.
    unsafe {
        call::<M>(c, F, |inst| {
            let Some(ptrs) = slice(categories, n) else {
                return null_arg(inst, F, "categories[]");
            };
            let mut names = Vec::with_capacity(n);
            for &p in ptrs {
                match c_str(p) {
                    Some(s) => names.push(s),
                    None => return inst.error(F, "a category name is NULL or not UTF-8"),
                }
            }
            inst.set_debug_logging(on != 0, &names)
        })
    }
}

/// # Safety
/// `c` a live component.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, "fmi2SetupExperiment", |inst| {
            inst.setup_experiment(
                (tolerance_defined != 0).then_some(tolerance),
                start,
                (stop_defined != 0).then_some(stop),
            )
        })
    }
}

macro_rules! simple {
    ($(#[$doc:meta])* $name:ident, $fmi:literal, $method:ident) => {
        $(#[$doc])*
        /// # Safety
        /// `c` a live component.
        pub unsafe fn $name<M: Model>(c: fmi2Component) -> fmi2Status {
            // SAFETY: forwarded.
            unsafe { call::<M>(c, $fmi, |inst| inst.$method()) }
        }
    };
}

simple!(
    enter_initialization_mode,
    "fmi2EnterInitializationMode",
    enter_initialization_mode
);
simple!(
    exit_initialization_mode,
    "fmi2ExitInitializationMode",
    exit_initialization_mode
);
simple!(terminate, "fmi2Terminate", terminate);
simple!(reset, "fmi2Reset", reset);
simple!(cancel_step, "fmi2CancelStep", cancel_step);

macro_rules! getter {
    ($name:ident, $fmi:literal, $t:ty, $method:ident) => {
        /// # Safety
        /// `c` a live component; `vr` and `value` NULL or `nvr` elements long.
        pub unsafe fn $name<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $t,
        ) -> fmi2Status {
            // SAFETY: forwarded; array lengths per the FMI contract.
            unsafe {
                call::<M>(c, $fmi, |inst| {
                    let Some(vrs) = slice(vr, nvr) else {
                        return null_arg(inst, $fmi, "vr[]");
                    };
                    let Some(out) = slice_mut(value, nvr) else {
                        return null_arg(inst, $fmi, "value[]");
                    };
                    inst.$method(vrs, out)
                })
            }
        }
    };
}

getter!(get_real, "fmi2GetReal", fmi2Real, get_real);
getter!(get_integer, "fmi2GetInteger", fmi2Integer, get_integer);
getter!(get_boolean, "fmi2GetBoolean", fmi2Boolean, get_boolean);
getter!(get_string, "fmi2GetString", fmi2String, get_string);

macro_rules! setter {
    ($name:ident, $fmi:literal, $t:ty, $method:ident) => {
        /// # Safety
        /// `c` a live component; `vr` and `value` NULL or `nvr` elements long.
        pub unsafe fn $name<M: Model>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $t,
        ) -> fmi2Status {
            // SAFETY: forwarded; array lengths per the FMI contract.
            unsafe {
                call::<M>(c, $fmi, |inst| {
                    let Some(vrs) = slice(vr, nvr) else {
                        return null_arg(inst, $fmi, "vr[]");
                    };
                    let Some(values) = slice(value, nvr) else {
                        return null_arg(inst, $fmi, "value[]");
                    };
                    inst.$method(vrs, values)
                })
            }
        }
    };
}

setter!(set_real, "fmi2SetReal", fmi2Real, set_real);
setter!(set_integer, "fmi2SetInteger", fmi2Integer, set_integer);
setter!(set_boolean, "fmi2SetBoolean", fmi2Boolean, set_boolean);

/// # Safety
/// `c` a live component; `vr` and `value` NULL or `nvr` elements long, each string
/// NULL or NUL-terminated.
pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetString";
    // SAFETY: forwarded; array lengths and strings per the FMI contract.
    unsafe {
        call::<M>(c, F, |inst| {
            let Some(vrs) = slice(vr, nvr) else {
                return null_arg(inst, F, "vr[]");
            };
            let Some(ptrs) = slice(value, nvr) else {
                return null_arg(inst, F, "value[]");
            };
            let strings: Vec<Option<&str>> = ptrs.iter().map(|&p| c_str(p)).collect();
            inst.set_string(vrs, &strings)
        })
    }
}

/// Resolves an `fmi2FMUstate` to its snapshot.
///
/// # Safety
/// `s` NULL or a live state made by this module for the same model.
unsafe fn state_box<'a, M: Model>(s: fmi2FMUstate) -> Option<&'a mut StateBox<M>> {
    if s.is_null() {
        return None;
    }
    // SAFETY: per the caller, a live `Box<StateBox<M>>`; magic checked best-effort.
    let b = unsafe { &mut *(s as *mut StateBox<M>) };
    (b.magic == STATE_MAGIC).then_some(b)
}

fn new_state<M: Model>(snapshot: Snapshot<M>) -> fmi2FMUstate {
    Box::into_raw(Box::new(StateBox {
        magic: STATE_MAGIC,
        snapshot,
    })) as fmi2FMUstate
}

/// # Safety
/// `c` a live component; `state` NULL or pointing to NULL or to a live state.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    // SAFETY: forwarded; `state` is an out-pointer per the FMI contract.
    unsafe {
        call::<M>(c, F, |inst| {
            if state.is_null() {
                return null_arg(inst, F, "FMUstate");
            }
            if (*state).is_null() {
                match inst.get_fmu_state() {
                    Ok(snap) => {
                        *state = new_state(snap);
                        Status::Ok
                    }
                    Err(s) => s,
                }
            } else {
                match state_box::<M>(*state) {
                    Some(b) => inst.update_fmu_state(&mut b.snapshot),
                    None => inst.error(
                        F,
                        "*FMUstate is not an FMU state of this FMU (pass NULL to get a new one)",
                    ),
                }
            }
        })
    }
}

/// # Safety
/// `c` a live component; `state` NULL or a live state.
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2SetFMUstate";
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, F, |inst| match state_box::<M>(state) {
            Some(b) => inst.set_fmu_state(&b.snapshot),
            None if state.is_null() => null_arg(inst, F, "FMUstate"),
            None => inst.error(F, "FMUstate is not an FMU state of this FMU"),
        })
    }
}

/// # Safety
/// `c` a live component; `state` NULL or pointing to NULL or a live state, which is
/// invalid afterwards.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, F, |inst| {
            if state.is_null() || (*state).is_null() {
                return inst.free_fmu_state();
            }
            if state_box::<M>(*state).is_none() {
                return inst.error(F, "*FMUstate is not an FMU state of this FMU");
            }
            let status = inst.free_fmu_state();
            if status == Status::Ok {
                // SAFETY: a live `Box<StateBox<M>>` made by `new_state` (checked above).
                let mut b = Box::from_raw(*state as *mut StateBox<M>);
                b.magic = 0;
                drop(b);
                *state = std::ptr::null_mut();
            }
            status
        })
    }
}

/// # Safety
/// `c` a live component; `state` a live state; `size` NULL or writable.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, F, |inst| {
            let Some(b) = state_box::<M>(state) else {
                return inst.error(F, "FMUstate is NULL or not an FMU state of this FMU");
            };
            if size.is_null() {
                return null_arg(inst, F, "size");
            }
            match inst.serialize_fmu_state(F, &b.snapshot) {
                Ok(bytes) => {
                    *size = bytes.len();
                    Status::Ok
                }
                Err(s) => s,
            }
        })
    }
}

/// # Safety
/// `c` a live component; `state` a live state; `out` NULL or `size` writable bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    out: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, F, |inst| {
            let Some(b) = state_box::<M>(state) else {
                return inst.error(F, "FMUstate is NULL or not an FMU state of this FMU");
            };
            let bytes = match inst.serialize_fmu_state(F, &b.snapshot) {
                Ok(bytes) => bytes,
                Err(s) => return s,
            };
            if size != bytes.len() {
                return inst.error(
                    F,
                    format!("size is {size} but this state serializes to {} bytes (ask fmi2SerializedFMUstateSize)", bytes.len()),
                );
            }
            let Some(dst) = slice_mut(out as *mut u8, size) else {
                return null_arg(inst, F, "serializedState[]");
            };
            dst.copy_from_slice(&bytes);
            Status::Ok
        })
    }
}

/// # Safety
/// `c` a live component; `data` NULL or `size` readable bytes; `state` NULL or
/// pointing to NULL or a live state.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    data: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, F, |inst| {
            let Some(bytes) = slice(data as *const u8, size) else {
                return null_arg(inst, F, "serializedState[]");
            };
            if state.is_null() {
                return null_arg(inst, F, "FMUstate");
            }
            let snap = match inst.deserialize_fmu_state(bytes) {
                Ok(s) => s,
                Err(s) => return s,
            };
            if (*state).is_null() {
                *state = new_state(snap);
            } else {
                match state_box::<M>(*state) {
                    Some(b) => b.snapshot = snap,
                    None => return inst.error(
                        F,
                        "*FMUstate is not an FMU state of this FMU (pass NULL to get a new one)",
                    ),
                }
            }
            Status::Ok
        })
    }
}

/// # Safety
/// `c` a live component (the other arguments are not read: unsupported).
pub unsafe fn get_directional_derivative<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, "fmi2GetDirectionalDerivative", |inst| {
            inst.get_directional_derivative()
        })
    }
}

/// # Safety
/// `c` a live component (the other arguments are not read: unsupported).
pub unsafe fn set_real_input_derivatives<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, "fmi2SetRealInputDerivatives", |inst| {
            inst.set_real_input_derivatives()
        })
    }
}

/// # Safety
/// `c` a live component (the other arguments are not read: unsupported).
pub unsafe fn get_real_output_derivatives<M: Model>(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, "fmi2GetRealOutputDerivatives", |inst| {
            inst.get_real_output_derivatives()
        })
    }
}

/// # Safety
/// `c` a live component.
pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    current: fmi2Real,
    step: fmi2Real,
    no_set_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, "fmi2DoStep", |inst| {
            inst.do_step(current, step, no_set_prior != 0)
        })
    }
}

/// Writes a status query's value through `out`.
///
/// # Safety
/// `c` a live component; `out` NULL or writable.
unsafe fn status_query<M: Model, T>(
    c: fmi2Component,
    function: &str,
    out: *mut T,
    query: impl FnOnce(&mut Instance<M>) -> Result<T, Status>,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, function, |inst| {
            if out.is_null() {
                return null_arg(inst, function, "value");
            }
            match query(inst) {
                Ok(v) => {
                    *out = v;
                    Status::Ok
                }
                Err(s) => s,
            }
        })
    }
}

/// # Safety
/// `c` a live component; `value` NULL or writable.
pub unsafe fn get_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        status_query::<M, fmi2Status>(c, "fmi2GetStatus", value, |i| {
            i.get_status(kind).map(|s| s as fmi2Status)
        })
    }
}

/// # Safety
/// `c` a live component; `value` NULL or writable.
pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        status_query::<M, fmi2Real>(c, "fmi2GetRealStatus", value, |i| i.get_real_status(kind))
    }
}

/// # Safety
/// `c` a live component; `value` NULL or writable.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        status_query::<M, fmi2Boolean>(c, "fmi2GetBooleanStatus", value, |i| {
            i.get_boolean_status(kind).map(|b| b as fmi2Boolean)
        })
    }
}

/// # Safety
/// `c` a live component.
pub unsafe fn get_integer_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, "fmi2GetIntegerStatus", |inst| {
            inst.get_integer_status(kind)
        })
    }
}

/// # Safety
/// `c` a live component.
pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        call::<M>(c, "fmi2GetStringStatus", |inst| {
            inst.get_string_status(kind)
        })
    }
}
