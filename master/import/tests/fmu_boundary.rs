//! The import C boundary against a tiny C FMU (`../fixtures/cfmu/minimal.c`),
//! compiled with the system C compiler into a temporary directory per test.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};

use cosim_fmi::fmu::{
    CallStatus, Fmi2Binary, Fmi2Instance, LoadError, LogRecord, LogSink, StatusKind, directory_uri,
};
use fmi2::Status;

const GUID: &str = "{minimal-test}";
const U: u32 = 0;
const Y: u32 = 1;
const DISCARD_AT: u32 = 2;
const W: u32 = 3;
const STEPS: u32 = 0;
const LIVE_STATES: u32 = 1;
const FLAG: u32 = 0;
const RESOURCE: u32 = 0;
const LABEL: u32 = 1;

/// A compiled variant of the C FMU, deleted with the value.
struct Compiled {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

fn compile(defines: &[&str]) -> Compiled {
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/cfmu/minimal.c");
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = dir.path().join("minimal.so");
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let output = Command::new(&compiler)
        .args(["-shared", "-fPIC", "-O1", "-Wall", "-Wextra", "-o"])
        .arg(&path)
        .arg(&source)
        .args(defines)
        .output()
        .unwrap_or_else(|error| panic!("running the C compiler `{compiler}`: {error}"));
    assert!(
        output.status.success(),
        "compiling {}: {}",
        source.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    Compiled { _dir: dir, path }
}

/// A sink collecting records, and the records.
fn collector() -> (LogSink, Arc<Mutex<Vec<LogRecord>>>) {
    let records = Arc::new(Mutex::new(Vec::new()));
    let sink_records = Arc::clone(&records);
    let sink: LogSink = Arc::new(move |record: &LogRecord| {
        sink_records.lock().unwrap().push(record.clone());
    });
    (sink, records)
}

fn messages(records: &Mutex<Vec<LogRecord>>) -> Vec<String> {
    records
        .lock()
        .unwrap()
        .iter()
        .map(|record| record.message.clone())
        .collect()
}

/// A loaded binary, an instance and its log.
struct Setup {
    instance: Fmi2Instance,
    log: Arc<Mutex<Vec<LogRecord>>>,
    _compiled: Compiled,
}

fn setup(logging_on: bool) -> Setup {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).expect("load");
    let (sink, log) = collector();
    let instance = Fmi2Instance::instantiate(binary, "inst", GUID, None, logging_on, sink)
        .expect("instantiate");
    Setup {
        instance,
        log,
        _compiled: compiled,
    }
}

/// Setup, experiment from 0, initialization with `u` set.
fn initialized(u: f64) -> Setup {
    let s = setup(false);
    let i = &s.instance;
    assert_eq!(i.setup_experiment(None, 0.0, None).unwrap(), Status::Ok);
    assert_eq!(i.enter_initialization_mode().unwrap(), Status::Ok);
    assert_eq!(i.set_real(&[U], &[u]).unwrap(), Status::Ok);
    assert_eq!(i.exit_initialization_mode().unwrap(), Status::Ok);
    s
}

fn real(instance: &Fmi2Instance, reference: u32) -> f64 {
    let mut value = [f64::NAN];
    instance.get_real(&[reference], &mut value).unwrap();
    value[0]
}

fn integer(instance: &Fmi2Instance, reference: u32) -> i32 {
    let mut value = [i32::MIN];
    instance.get_integer(&[reference], &mut value).unwrap();
    value[0]
}

// ----- loading ----------------------------------------------------------------

#[test]
fn load_checks_version_and_platform() {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).unwrap();
    assert_eq!(binary.version(), "2.0");
    assert_eq!(binary.types_platform(), "default");
    assert_eq!(binary.path(), compiled.path);
    assert!(!binary.is_fatal());
}

#[test]
fn missing_file_is_reported_with_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("absent.so");
    let error = Fmi2Binary::load(&path).unwrap_err();
    assert!(
        matches!(&error, LoadError::NotFound { path: p } if *p == path),
        "{error:?}"
    );
    assert!(
        error.to_string().contains(&*path.to_string_lossy()),
        "{error}"
    );
}

#[test]
fn file_that_is_not_a_library_reports_the_loader_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("garbage.so");
    std::fs::write(&path, b"this is not an ELF file").unwrap();
    let error = Fmi2Binary::load(&path).unwrap_err();
    let LoadError::Open {
        path: reported,
        message,
    } = &error
    else {
        panic!("expected LoadError::Open, got {error:?}");
    };
    assert_eq!(*reported, path);
    assert!(!message.is_empty());
    assert!(error.to_string().contains(message.as_str()), "{error}");
}

#[test]
fn missing_symbol_is_named() {
    let compiled = compile(&["-DOMIT_DOSTEP"]);
    let error = Fmi2Binary::load(&compiled.path).unwrap_err();
    let LoadError::MissingSymbol {
        path,
        symbol,
        also_missing,
    } = &error
    else {
        panic!("expected LoadError::MissingSymbol, got {error:?}");
    };
    assert_eq!(*symbol, "fmi2DoStep");
    assert!(also_missing.is_empty(), "{also_missing:?}");
    assert_eq!(*path, compiled.path);
    let text = error.to_string();
    assert!(
        text.contains("`fmi2DoStep`") && text.contains("minimal.so"),
        "{text}"
    );
}

#[test]
fn wrong_version_is_rejected_with_what_it_got() {
    let compiled = compile(&[r#"-DFMI_VERSION_STRING="1.0""#]);
    let error = Fmi2Binary::load(&compiled.path).unwrap_err();
    assert!(
        matches!(&error, LoadError::UnsupportedVersion { found, .. } if found == "1.0"),
        "{error:?}"
    );
    assert!(error.to_string().contains("\"1.0\""), "{error}");
}

// ----- instantiation -------------------------------------------------------------

#[test]
fn wrong_guid_fails_with_the_formatted_log_message() {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).unwrap();
    let (sink, log) = collector();
    let error =
        Fmi2Instance::instantiate(binary, "inst", "{wrong-guid}", None, false, sink).unwrap_err();
    assert_eq!(error.function, "fmi2Instantiate");
    assert_eq!(error.status, CallStatus::Refused);
    assert_eq!(error.instance, "inst");
    let expected = "GUID mismatch: expected {minimal-test}, got {wrong-guid}";
    assert!(error.message.contains(expected), "{error}");
    assert!(
        error.to_string().contains("refused to instantiate"),
        "{error}"
    );
    let records = log.lock().unwrap();
    assert_eq!(records.len(), 1);
    assert_eq!(records[0].message, expected);
    assert_eq!(records[0].status, Status::Error);
    assert_eq!(records[0].category, "logStatusError");
    assert_eq!(records[0].instance, "inst");
}

#[test]
fn invalid_names_are_rejected_before_calling() {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).unwrap();
    let (sink, log) = collector();
    let error =
        Fmi2Instance::instantiate(Arc::clone(&binary), "  ", GUID, None, false, sink.clone())
            .unwrap_err();
    assert_eq!(error.status, CallStatus::NotCalled);
    let error = Fmi2Instance::instantiate(binary, "inst", "{a\0b}", None, false, sink).unwrap_err();
    assert_eq!(error.status, CallStatus::NotCalled);
    assert!(
        error.message.contains("GUID") && error.message.contains("NUL"),
        "{error}"
    );
    assert!(log.lock().unwrap().is_empty());
}

#[test]
fn resource_directory_is_passed_as_an_encoded_uri() {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).unwrap();
    let resources = tempfile::tempdir().unwrap();
    let dir = resources.path().join("my resources 100% ü");
    std::fs::create_dir(&dir).unwrap();
    let (sink, _log) = collector();
    let instance =
        Fmi2Instance::instantiate(binary, "inst", GUID, Some(&dir), false, sink).unwrap();
    let uri = instance.get_string(&[RESOURCE]).unwrap().remove(0);
    assert_eq!(uri, directory_uri(&dir).unwrap());
    assert!(uri.starts_with("file:///"), "{uri}");
    assert!(uri.ends_with("/my%20resources%20100%25%20%C3%BC/"), "{uri}");
}

// ----- calls ---------------------------------------------------------------------

#[test]
fn full_call_sequence() {
    let s = setup(true);
    let i = &s.instance;
    assert_eq!(i.name(), "inst");
    assert_eq!(
        i.set_debug_logging(true, &["logAll", "logEvents"]).unwrap(),
        Status::Ok
    );
    assert_eq!(
        i.setup_experiment(Some(1e-6), 0.0, Some(1.0)).unwrap(),
        Status::Ok
    );
    assert_eq!(i.enter_initialization_mode().unwrap(), Status::Ok);
    assert_eq!(
        i.set_real(&[U, DISCARD_AT], &[2.0, 0.0]).unwrap(),
        Status::Ok
    );
    assert_eq!(i.exit_initialization_mode().unwrap(), Status::Ok);
    let mut t = 0.0;
    for _ in 0..10 {
        assert_eq!(i.do_step(t, 0.1, false).unwrap(), Status::Ok);
        t += 0.1;
    }
    let mut values = [0.0; 3];
    i.get_real(&[Y, W, U], &mut values).unwrap();
    assert!((values[0] - 2.0).abs() < 1e-12, "{values:?}");
    assert_eq!(values[1..], [4.0, 2.0]);
    assert_eq!(integer(i, STEPS), 10);
    assert_eq!(
        i.get_boolean_status(StatusKind::Terminated).unwrap(),
        Some(false)
    );
    assert_eq!(i.terminate().unwrap(), Status::Ok);
    assert_eq!(i.reset().unwrap(), Status::Ok);
    assert_eq!(real(i, Y), 0.0);
    assert_eq!(integer(i, STEPS), 0);

    let log = messages(&s.log);
    assert!(
        log.contains(&"debug logging on for category 'logAll'".to_owned()),
        "{log:?}"
    );
    assert!(log.contains(&"setup: tolerance defined 1e-06, start 0, stop defined 1".to_owned()));
    assert!(
        log.contains(&"step to t=1 done: y=2 (100%)".to_owned()),
        "{log:?}"
    );

    // fmi2FreeInstance still reaches the sink: the environment outlives it.
    let Setup {
        instance,
        log,
        _compiled,
    } = s;
    drop(instance);
    assert_eq!(
        messages(&log).last().map(String::as_str),
        Some("freeing instance with 0 live states")
    );
}

#[test]
fn set_and_get_every_type() {
    let s = initialized(0.5);
    let i = &s.instance;
    assert_eq!(real(i, U), 0.5);
    assert_eq!(real(i, W), 1.0);

    i.set_integer(&[STEPS], &[42]).unwrap();
    assert_eq!(integer(i, STEPS), 42);

    let mut flags = [false];
    i.get_boolean(&[FLAG], &mut flags).unwrap();
    assert_eq!(flags, [false]);
    i.set_boolean(&[FLAG], &[true]).unwrap();
    i.get_boolean(&[FLAG], &mut flags).unwrap();
    assert_eq!(flags, [true]);

    i.set_string(&[LABEL], &["héllo wörld"]).unwrap();
    assert_eq!(
        i.get_string(&[LABEL, RESOURCE]).unwrap(),
        ["héllo wörld", ""]
    );

    // Empty requests are fine.
    assert_eq!(i.get_real(&[], &mut []).unwrap(), Status::Ok);
    assert!(i.get_string(&[]).unwrap().is_empty());

    let error = i.set_string(&[LABEL], &["a\0b"]).unwrap_err();
    assert_eq!(
        (error.function, error.status),
        ("fmi2SetString", CallStatus::NotCalled)
    );
}

#[test]
fn fmu_errors_carry_the_fmu_log_message() {
    let s = initialized(1.0);
    let i = &s.instance;
    let error = i.set_real(&[Y], &[1.0]).unwrap_err();
    assert_eq!(error.function, "fmi2SetReal");
    assert_eq!(error.status, CallStatus::Returned(Status::Error));
    assert_eq!(error.instance, "inst");
    assert!(
        error
            .message
            .contains("fmi2SetReal: variable 1 is an output"),
        "{error}"
    );
    assert!(!error.is_fatal());

    let error = i.cancel_step().unwrap_err();
    assert_eq!(error.function, "fmi2CancelStep");
    assert!(
        error.message.contains("no asynchronous step is running"),
        "{error}"
    );

    let error = i.get_real(&[99], &mut [0.0]).unwrap_err();
    assert!(
        error.to_string().contains("unknown value reference 99"),
        "{error}"
    );

    // A later error does not report an earlier message.
    let error = i.do_step(5.0, 0.1, false).unwrap_err();
    assert!(error.message.contains("communication point 5"), "{error}");
    let error = i.get_string(&[7]).unwrap_err();
    assert!(
        error
            .message
            .contains("fmi2GetString: unknown value reference 7"),
        "{error}"
    );
}

#[test]
fn length_mismatches_are_caught_before_calling() {
    let s = initialized(1.0);
    let i = &s.instance;
    let checks = [
        i.get_real(&[U, Y], &mut [0.0]).unwrap_err(),
        i.get_integer(&[STEPS], &mut [0, 0]).unwrap_err(),
        i.get_boolean(&[FLAG], &mut []).unwrap_err(),
        i.set_real(&[U], &[]).unwrap_err(),
        i.set_integer(&[], &[1]).unwrap_err(),
        i.set_boolean(&[FLAG, FLAG], &[true]).unwrap_err(),
        i.set_string(&[LABEL], &["a", "b"]).unwrap_err(),
        i.get_directional_derivative(&[W], &[U], &[1.0, 2.0], &mut [0.0])
            .unwrap_err(),
        i.get_directional_derivative(&[W], &[U], &[1.0], &mut [])
            .unwrap_err(),
        i.set_real_input_derivatives(&[U], &[1, 2], &[0.0])
            .unwrap_err(),
        i.get_real_output_derivatives(&[Y], &[1], &mut [0.0, 0.0])
            .unwrap_err(),
    ];
    let functions: Vec<_> = checks.iter().map(|error| error.function).collect();
    assert_eq!(
        functions,
        [
            "fmi2GetReal",
            "fmi2GetInteger",
            "fmi2GetBoolean",
            "fmi2SetReal",
            "fmi2SetInteger",
            "fmi2SetBoolean",
            "fmi2SetString",
            "fmi2GetDirectionalDerivative",
            "fmi2GetDirectionalDerivative",
            "fmi2SetRealInputDerivatives",
            "fmi2GetRealOutputDerivatives",
        ]
    );
    for error in &checks {
        assert_eq!(error.status, CallStatus::NotCalled, "{error}");
        assert!(error.message.contains("equal length"), "{error}");
    }
    assert!(
        checks[0]
            .to_string()
            .contains("2 value references but 1 values"),
        "{}",
        checks[0]
    );
    // Nothing reached the FMU.
    assert_eq!(real(i, U), 1.0);
    assert!(s.log.lock().unwrap().is_empty());
}

#[test]
fn do_step_discard_reports_last_successful_time() {
    let s = initialized(2.0);
    let i = &s.instance;
    i.set_real(&[DISCARD_AT], &[0.35]).unwrap();
    let mut t = 0.0;
    for _ in 0..3 {
        assert_eq!(i.do_step(t, 0.1, true).unwrap(), Status::Ok);
        t += 0.1;
    }
    assert_eq!(i.do_step(t, 0.1, true).unwrap(), Status::Discard);
    assert_eq!(
        i.get_real_status(StatusKind::LastSuccessfulTime).unwrap(),
        Some(0.35)
    );
    assert!((real(i, Y) - 0.7).abs() < 1e-12);
    // Kinds the FMU cannot answer come back as None (fmi2Discard).
    assert_eq!(i.get_real_status(StatusKind::Terminated).unwrap(), None);
    assert_eq!(
        i.get_integer_status(StatusKind::DoStepStatus).unwrap(),
        None
    );
    assert_eq!(
        i.get_status(StatusKind::DoStepStatus).unwrap(),
        Some(Status::Ok)
    );
    assert_eq!(i.get_status(StatusKind::PendingStatus).unwrap(), None);
    assert_eq!(
        i.get_string_status(StatusKind::PendingStatus)
            .unwrap()
            .as_deref(),
        Some("no step pending")
    );
    let log = s.log.lock().unwrap();
    let discard = log
        .iter()
        .find(|record| record.status == Status::Discard)
        .expect("discard log");
    assert_eq!(
        discard.message,
        "fmi2DoStep: stopped at discard_at = 0.35 (100% of the way there)"
    );
}

#[test]
fn derivatives() {
    let s = initialized(3.0);
    let i = &s.instance;
    let mut dv = [f64::NAN, f64::NAN];
    i.get_directional_derivative(&[W, Y], &[U], &[0.5], &mut dv)
        .unwrap();
    assert_eq!(dv, [1.0, 0.0]);

    i.set_real_input_derivatives(&[U], &[1], &[2.0]).unwrap();
    let mut der = [0.0; 2];
    i.get_real_output_derivatives(&[Y, Y], &[1, 2], &mut der)
        .unwrap();
    assert_eq!(der, [3.0, 2.0]);
    // y(0.5) = 3 * 0.5 + 0.5 * 2 * 0.25
    i.do_step(0.0, 0.5, false).unwrap();
    assert!((real(i, Y) - 1.75).abs() < 1e-12);

    let error = i
        .set_real_input_derivatives(&[U], &[2], &[1.0])
        .unwrap_err();
    assert!(error.message.contains("got order 2 of vr 0"), "{error}");
}

// ----- FMU state -----------------------------------------------------------------

fn step_n(i: &Fmi2Instance, from: f64, n: usize) -> f64 {
    let mut t = from;
    for _ in 0..n {
        i.do_step(t, 0.1, false).unwrap();
        t += 0.1;
    }
    t
}

#[test]
fn fmu_state_round_trip() {
    let s = initialized(1.5);
    let i = &s.instance;
    let t1 = step_n(i, 0.0, 3);
    let state = i.get_fmu_state().unwrap();
    assert_eq!(integer(i, LIVE_STATES), 1);
    i.set_real(&[U], &[-0.5]).unwrap();
    step_n(i, t1, 3);
    let y2 = real(i, Y);

    i.set_fmu_state(&state).unwrap();
    assert_eq!(real(i, U), 1.5);
    i.set_real(&[U], &[-0.5]).unwrap();
    step_n(i, t1, 3);
    assert_eq!(real(i, Y).to_bits(), y2.to_bits());

    assert_eq!(i.free_fmu_state(state).unwrap(), Status::Ok);
    assert_eq!(integer(i, LIVE_STATES), 0);
}

#[test]
fn update_overwrites_the_existing_state() {
    let s = initialized(1.0);
    let i = &s.instance;
    let mut state = i.get_fmu_state().unwrap();
    let t = step_n(i, 0.0, 2);
    let y = real(i, Y);
    i.update_fmu_state(&mut state).unwrap();
    assert_eq!(integer(i, LIVE_STATES), 1, "no new state was allocated");
    step_n(i, t, 2);
    i.set_fmu_state(&state).unwrap();
    assert_eq!(real(i, Y), y);
    assert_eq!(i.free_fmu_state(state).unwrap(), Status::Ok);
    assert_eq!(integer(i, LIVE_STATES), 0);
}

#[test]
fn serialize_deserialize_round_trip() {
    let s = initialized(1.0);
    let i = &s.instance;
    let t1 = step_n(i, 0.0, 2);
    let y1 = real(i, Y);
    let bytes = {
        let state = i.get_fmu_state().unwrap();
        let bytes = i.serialize_fmu_state(&state).unwrap();
        i.free_fmu_state(state).unwrap();
        bytes
    };
    assert_eq!(integer(i, LIVE_STATES), 0);
    assert!(!bytes.is_empty());
    step_n(i, t1, 5);

    let restored = i.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(integer(i, LIVE_STATES), 1);
    i.set_fmu_state(&restored).unwrap();
    assert_eq!(real(i, Y), y1);
    assert_eq!(integer(i, STEPS), 2);
    // Continue from the restored time.
    step_n(i, t1, 1);

    let error = i.deserialize_fmu_state(&bytes[..3]).unwrap_err();
    assert_eq!(error.function, "fmi2DeSerializeFMUstate");
    assert_eq!(error.status, CallStatus::Returned(Status::Error));
    assert!(error.message.contains("got 3"), "{error}");
}

#[test]
fn state_of_another_instance_is_refused() {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).unwrap();
    let (sink, _log) = collector();
    let a = Fmi2Instance::instantiate(Arc::clone(&binary), "a", GUID, None, false, sink.clone())
        .unwrap();
    let b = Fmi2Instance::instantiate(binary, "b", GUID, None, false, sink).unwrap();
    let state = a.get_fmu_state().unwrap();
    let error = b.set_fmu_state(&state).unwrap_err();
    assert_eq!(
        (error.status, error.instance.as_str()),
        (CallStatus::NotCalled, "b")
    );
    assert!(error.message.contains("belongs to instance 'a'"), "{error}");
    assert!(b.serialize_fmu_state(&state).is_err());
}

// ----- logging -------------------------------------------------------------------

#[test]
fn log_sink_receives_formatted_messages() {
    let s = initialized(1.0);
    let i = &s.instance;
    // `%` in an argument is not formatted again.
    i.set_string(&[LABEL], &["50% of %s %d %n"]).unwrap();
    // Longer than the C shim's stack buffer: allocated, not truncated.
    let long = "x".repeat(5000) + "END";
    i.set_string(&[LABEL], &[long.as_str()]).unwrap();
    // NULL instance name, category and message.
    i.set_string(&[LABEL], &["null-log"]).unwrap();

    let log = s.log.lock().unwrap();
    assert_eq!(log.len(), 3, "{log:?}");
    assert_eq!(log[0].message, "label set to '50% of %s %d %n'");
    assert_eq!(log[0].category, "logEvents");
    assert_eq!(log[0].status, Status::Ok);
    assert_eq!(log[1].message, format!("label set to '{long}'"));
    assert_eq!(
        log[2].instance, "inst",
        "NULL instance name falls back to the wrapper's"
    );
    assert_eq!(log[2].category, "");
    assert_eq!(log[2].status, Status::Warning);
    assert!(log[2].message.contains("NULL"), "{}", log[2].message);
    assert_eq!(
        log[0].to_string(),
        "[fmi2OK] inst (logEvents): label set to '50% of %s %d %n'"
    );
}

#[test]
fn panicking_sink_is_contained() {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).unwrap();
    let sink: LogSink = Arc::new(|_: &LogRecord| panic!("sink panics on purpose"));
    let instance = Fmi2Instance::instantiate(binary, "inst", GUID, None, true, sink).unwrap();
    instance.set_string(&[LABEL], &["boom"]).unwrap();
    // The panic did not unwind through the FMU, which keeps working.
    assert_eq!(instance.get_string(&[LABEL]).unwrap(), ["boom"]);
}

// ----- raw access and threads ----------------------------------------------------

#[test]
fn raw_functions_allow_deliberately_bad_calls() {
    let s = initialized(1.0);
    let i = &s.instance;
    // SAFETY: the minimal FMU checks its array arguments for NULL; the
    // component is live and not used concurrently.
    let raw = unsafe {
        (i.functions().get_real)(i.component_ptr(), std::ptr::null(), 1, std::ptr::null_mut())
    };
    assert_eq!(Status::from_raw(raw), Ok(Status::Error));
    assert_eq!(
        messages(&s.log),
        ["fmi2GetReal: NULL array argument with 1 elements"]
    );
}

#[test]
fn instance_can_move_to_another_thread() {
    let s = initialized(2.0);
    let Setup {
        instance,
        log,
        _compiled,
    } = s;
    let y = std::thread::spawn(move || {
        instance.do_step(0.0, 0.25, false).unwrap();
        real(&instance, Y)
    })
    .join()
    .unwrap();
    assert_eq!(y, 0.5);
    assert_eq!(
        messages(&log).last().map(String::as_str),
        Some("freeing instance with 0 live states")
    );
}

#[test]
fn several_instances_of_one_binary_are_independent() {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).unwrap();
    let (sink, _log) = collector();
    let instances: Vec<_> = (0..3)
        .map(|n| {
            Fmi2Instance::instantiate(
                Arc::clone(&binary),
                &format!("inst{n}"),
                GUID,
                None,
                false,
                sink.clone(),
            )
            .unwrap()
        })
        .collect();
    for (n, instance) in instances.iter().enumerate() {
        instance.set_real(&[U], &[n as f64]).unwrap();
    }
    for (n, instance) in instances.iter().enumerate() {
        instance.do_step(0.0, 1.0, false).unwrap();
        assert_eq!(real(instance, Y), n as f64);
    }
    drop(instances);
    // The binary outlives its instances and can instantiate again.
    let (sink, _log) = collector();
    Fmi2Instance::instantiate(binary, "again", GUID, None, false, sink).unwrap();
}

#[test]
fn wrong_types_platform_is_rejected_with_what_it_got() {
    let compiled = compile(&[r#"-DTYPES_PLATFORM_STRING="x86_64""#]);
    let error = Fmi2Binary::load(&compiled.path).unwrap_err();
    assert!(
        matches!(&error, LoadError::UnsupportedTypesPlatform { found, .. } if found == "x86_64"),
        "{error:?}"
    );
}

#[test]
fn unexpected_statuses_are_errors() {
    let s = initialized(1.0);
    let i = &s.instance;
    i.set_string(&[LABEL], &["pending"]).unwrap();
    let error = i.terminate().unwrap_err();
    assert_eq!(error.status, CallStatus::Returned(Status::Pending));
    assert!(
        error
            .message
            .contains("only fmi2DoStep may return fmi2Pending"),
        "{error}"
    );
    i.set_string(&[LABEL], &["status-42"]).unwrap();
    let error = i.terminate().unwrap_err();
    assert_eq!(
        (error.function, error.status),
        ("fmi2Terminate", CallStatus::Unknown(42))
    );
    assert!(error.to_string().contains("not an fmi2Status"), "{error}");
    // Neither poisons the instance.
    i.set_string(&[LABEL], &[""]).unwrap();
    assert_eq!(i.terminate().unwrap(), Status::Ok);
}

#[test]
fn fatal_stops_every_instance_of_the_binary() {
    let compiled = compile(&[]);
    let binary = Fmi2Binary::load(&compiled.path).unwrap();
    let (sink, log) = collector();
    let a = Fmi2Instance::instantiate(Arc::clone(&binary), "a", GUID, None, false, sink.clone())
        .unwrap();
    let b = Fmi2Instance::instantiate(Arc::clone(&binary), "b", GUID, None, false, sink.clone())
        .unwrap();
    let state = b.get_fmu_state().unwrap();
    a.set_string(&[LABEL], &["fatal"]).unwrap();
    let error = a.terminate().unwrap_err();
    assert!(error.is_fatal(), "{error}");
    assert!(error.message.contains("fatal on request"), "{error}");
    assert!(binary.is_fatal());

    let error = b.do_step(0.0, 0.1, false).unwrap_err();
    assert_eq!(
        (error.status, error.function),
        (CallStatus::NotCalled, "fmi2DoStep")
    );
    assert!(error.message.contains("fmi2Fatal"), "{error}");
    let error =
        Fmi2Instance::instantiate(Arc::clone(&binary), "c", GUID, None, false, sink).unwrap_err();
    assert_eq!(error.status, CallStatus::NotCalled);

    // Dropping calls neither fmi2FreeFMUstate nor fmi2FreeInstance.
    let before = log.lock().unwrap().len();
    drop(state);
    drop((a, b));
    let log = log.lock().unwrap();
    assert!(
        log[before..].iter().all(|r| r.category == "cosim"),
        "{:?}",
        &log[before..]
    );
    assert!(
        log[before..]
            .iter()
            .any(|r| r.message.contains("state is leaked"))
    );
}

// glibc's C locale (a Rust program never calls setlocale) cannot convert a
// non-ASCII wide character, so vsnprintf fails on it.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[test]
fn unformattable_message_is_delivered_raw_and_marked() {
    let s = initialized(1.0);
    s.instance.set_string(&[LABEL], &["bad-format"]).unwrap();
    let log = messages(&s.log);
    assert_eq!(log.len(), 1, "{log:?}");
    assert!(
        log[0].starts_with("[cosim: the FMU sent a log message printf could not format"),
        "{log:?}"
    );
    assert!(log[0].ends_with("wide: %ls"), "{log:?}");
}
