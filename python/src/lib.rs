//! `biocosim._native`: the co-simulation master as a Python extension module.
//!
//! The Python package (`python/biocosim/`) wraps it: DataFrames, the `Experiment`
//! builder, sweeps on Dask. Here are only the calls into cosim-core:
//!
//! * a [`Run`] owns one experiment's `Setup` and `Session` on a thread of its
//!   own, and every Python call is a closure sent to that thread. The session's
//!   FMU instances are then always called from one thread (as FMI asks of a
//!   co-simulation slave), whatever Python thread calls; the caller waits with
//!   the GIL released, and looks at Python's signals every 50 ms, so Ctrl-C in a
//!   notebook reaches the run: between two steps in `step_until` (the session
//!   stays usable) or through `Session::stop_when` in `run` (the run ends as
//!   interrupted, its rows kept, and Python gets its KeyboardInterrupt);
//! * `inspect`: an FMU's variables as records.
//!
//! Errors become Python exceptions carrying the master's message:
//! `InvalidInput` (an experiment file, an FMU, a name: nothing started),
//! `RunFailed` (the run started and failed; `FmuCrashed` and `StepTimeout` for
//! an isolated instance whose worker died or hung), all `CosimError`s.

// The master's Error, as in cosim-core: a call returns it rarely, once.
#![allow(clippy::result_large_err)]

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use cosim_core::experiment::Value;
use cosim_core::observer::{CsvWriter, SharedRecorder};
use cosim_core::recording::Recording;
use cosim_core::{Error, Replay, Session, SessionOptions, Setup};
use pyo3::exceptions::{PyKeyboardInterrupt, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

pyo3::create_exception!(_native, CosimError, pyo3::exceptions::PyException);
pyo3::create_exception!(_native, InvalidInput, CosimError);
pyo3::create_exception!(_native, RunFailed, CosimError);
pyo3::create_exception!(_native, FmuCrashed, RunFailed);
pyo3::create_exception!(_native, StepTimeout, RunFailed);

/// The commit this module is built from (the CLI's build script records it).
const COMMIT: &str = env!("COSIM_COMMIT");

/// The Python exception of a master error (its message as the master says it).
fn to_py(e: &Error) -> PyErr {
    let message = e.to_string();
    let status = e.slave_error().map(|s| s.status.as_str());
    if status == Some(cosim_core::isolation::STATUS_CRASHED) {
        FmuCrashed::new_err(message)
    } else if status == Some(cosim_core::isolation::STATUS_TIMED_OUT) {
        StepTimeout::new_err(message)
    } else if matches!(e, Error::Run(_) | Error::Initialization(_)) || !e.is_input_error() {
        RunFailed::new_err(message)
    } else {
        InvalidInput::new_err(message)
    }
}

/// What a run is made of, all given by Python.
struct Spec {
    /// The experiment file's text (TOML) and the file it is read as (relative
    /// paths start at its folder; it need not exist).
    text: String,
    file: PathBuf,
    /// `--set` texts, in order (`stop=` among them).
    sets: Vec<String>,
    /// Variables to record instead of the experiment's (names or patterns).
    record: Option<Vec<String>>,
    /// Also write the results here as `cosim run` does (CSV, provenance beside).
    output: Option<PathBuf>,
    /// Instances replayed from their recordings.
    replays: Vec<(String, PathBuf)>,
    /// Input tables (fmpy's layout: time, then one column per input).
    input: Option<PathBuf>,
    cache: PathBuf,
    isolate: bool,
}

/// The run's end of a [`Run`]: its thread owns all of it.
struct Worker {
    setup: Setup,
    session: Option<Session>,
    recorder: SharedRecorder,
    /// Set by the caller's thread on Ctrl-C; `step_until` looks at it between
    /// steps, `run` through `Session::stop_when`.
    interrupt: Arc<AtomicBool>,
    output: Option<PathBuf>,
    sets: Vec<String>,
    summary: Option<String>,
}

type Job = Box<dyn FnOnce(&mut Worker) + Send>;

/// One experiment's session on its own thread; see the module's documentation.
#[pyclass(module = "biocosim._native")]
struct Run {
    jobs: Option<mpsc::Sender<Job>>,
    /// Set on Ctrl-C during `step_until` (looked at between steps).
    interrupt: Arc<AtomicBool>,
    /// Set on Ctrl-C during `run`: the session's stop flag (the run ends as
    /// interrupted).
    stop: Arc<AtomicBool>,
    /// A call was given up (Ctrl-C twice while it did not return): its thread is
    /// left to itself.
    abandoned: AtomicBool,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Run {
    /// Runs `f` on the worker's thread and waits for it with the GIL released.
    /// On a signal (Ctrl-C) `on_signal` is set and the wait goes on until the
    /// worker answers; the signal's exception is then returned.
    fn call_flagged<R: Send + 'static>(
        &self,
        py: Python<'_>,
        on_signal: &AtomicBool,
        f: impl FnOnce(&mut Worker) -> R + Send + 'static,
    ) -> PyResult<R> {
        if self.abandoned.load(Ordering::SeqCst) {
            return Err(CosimError::new_err(
                "the session was given up in a call that did not return (Ctrl-C twice); make a new one",
            ));
        }
        let Some(jobs) = &self.jobs else {
            return Err(CosimError::new_err("the session is closed; make a new one"));
        };
        let (tx, rx) = mpsc::channel();
        let job: Job = Box::new(move |w| {
            let _ = tx.send(f(w));
        });
        on_signal.store(false, Ordering::SeqCst);
        jobs.send(job)
            .map_err(|_| CosimError::new_err("the session's thread has ended"))?;
        let mut signal: Option<PyErr> = None;
        let mut rx = rx;
        loop {
            let (back, got) = py.detach(move || {
                let got = rx.recv_timeout(Duration::from_millis(50));
                (rx, got)
            });
            rx = back;
            match got {
                Ok(r) => {
                    return match signal {
                        Some(e) => {
                            // The worker's answer to an interrupted call is dropped
                            // (its error says "interrupted"); the signal wins.
                            drop(r);
                            Err(e)
                        }
                        None => Ok(r),
                    };
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        if signal.is_some() {
                            // A second Ctrl-C: a call that does not stop (an FMU
                            // hung in it, a long load) is given up.
                            self.abandoned.store(true, Ordering::SeqCst);
                            return Err(e);
                        }
                        on_signal.store(true, Ordering::SeqCst);
                        signal = Some(e);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(CosimError::new_err(
                        "the session's thread ended in the middle of a call (a panic in the master; see stderr)",
                    ));
                }
            }
        }
    }

    /// [`Run::call_flagged`] where a signal sets the interrupt flag.
    fn call<R: Send + 'static>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Worker) -> R + Send + 'static,
    ) -> PyResult<R> {
        self.call_flagged(py, &self.interrupt, f)
    }

    /// `call`, for a closure whose result is a master `Result`.
    fn call_ok<R: Send + 'static>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Worker) -> Result<R, Error> + Send + 'static,
    ) -> PyResult<R> {
        self.call(py, f)?.map_err(|e| to_py(&e))
    }
}

/// The experiment of a file's text, or of an SSP (`.ssp`, `.ssd` or an SSP
/// folder: its FMUs unpacked into `cache`).
fn experiment_of(
    text: &str,
    file: &std::path::Path,
    cache: &std::path::Path,
) -> Result<cosim_core::Experiment, cosim_core::experiment::ExperimentError> {
    if cosim_ssp::is_ssp(file) {
        cosim_file::load_ssp_in(file, cache)
    } else {
        Ok(cosim_file::from_toml(text, file)?.experiment)
    }
}

/// Builds the experiment of `spec` and its session (on the worker's thread).
fn open(spec: Spec, interrupt: Arc<AtomicBool>, stop: Arc<AtomicBool>) -> Result<Worker, Error> {
    let mut exp = experiment_of(&spec.text, &spec.file, &spec.cache)?;
    if let Some(record) = spec.record {
        exp.record.get_or_insert_with(Default::default).variables = Some(record);
    }
    if spec.isolate {
        for instance in exp.instances.values_mut() {
            if instance.fmu.file().is_some() {
                instance.isolation = cosim_core::experiment::Isolation::Process;
            }
        }
    }
    if let Some(table) = &spec.input {
        exp.input_table(table, None).map_err(Error::Setup)?;
    }
    for s in &spec.sets {
        cosim_file::apply_set(&mut exp, s)?;
    }
    let mut replays = Vec::new();
    for (instance, path) in &spec.replays {
        replays.push(Replay {
            instance: instance.clone(),
            recording: Recording::read(path)?,
        });
    }
    let options = SessionOptions {
        cache_dir: spec.cache,
        replays,
        companions: true,
        ..SessionOptions::default()
    };
    let setup = Setup::new(&exp, &options)?;
    let mut session = setup.session()?;
    let recorder = SharedRecorder::default();
    session.observe(Box::new(recorder.clone()));
    if let Some(path) = &spec.output {
        let provenance =
            cosim_core::provenance::Provenance::of(&setup, &spec.sets).with_commit(COMMIT);
        let text = serde_json::to_string_pretty(&provenance.to_json()).unwrap_or_default();
        let at = path.with_extension("provenance.json");
        cosim_core::write_atomically(&at, |w| w.write_all(text.as_bytes()))
            .map_err(|e| Error::Setup(format!("{}: {e}", at.display())))?;
        let csv = CsvWriter::create(path)
            .map_err(|e| Error::Setup(format!("{}: {e}", path.display())))?;
        session.observe(Box::new(csv));
        session.run_files_beside(path)?;
    }
    session.stop_when(stop);
    Ok(Worker {
        setup,
        session: Some(session),
        recorder,
        interrupt,
        output: spec.output,
        sets: spec.sets,
        summary: None,
    })
}

impl Worker {
    fn session(&mut self) -> Result<&mut Session, Error> {
        self.session
            .as_mut()
            .ok_or_else(|| Error::Setup("the session is closed; make a new one".into()))
    }

    /// The summary as JSON, with the error of a failed run; the run files
    /// (telemetry, recordings) written beside the output when there is one.
    fn summarize(&mut self, result: &Result<cosim_core::execution::RunSummary, Error>) {
        // Also after a run that never started: its recordings' temporary files go.
        let mut files = Vec::new();
        if let (Some(out), Some(session)) = (&self.output, self.session.as_mut()) {
            match session.write_run_files(out, result.is_ok()) {
                Ok(f) => files = f,
                Err(e) => eprintln!("biocosim: {e}"),
            }
        }
        let summary = match result {
            Ok(s) => s.clone(),
            Err(Error::Run(f)) => f.summary.clone(),
            Err(_) => return,
        };
        let provenance =
            cosim_core::provenance::Provenance::of(&self.setup, &self.sets).with_commit(COMMIT);
        let error = result.as_ref().err().map(|e| e.to_string());
        self.summary = Some(cosim_core::report::summary_json(
            &summary,
            error.as_deref(),
            &files,
            Some(&provenance),
        ));
    }
}

/// The recorded rows, column by column, for numpy: (names, units, the texts of
/// String columns, times as float64 bytes, values as float64 bytes, column-major).
type Table = (
    Vec<String>,
    Vec<Option<String>>,
    Vec<Option<Vec<String>>>,
    Vec<f64>,
    Vec<f64>,
);

fn table(recorder: &SharedRecorder) -> Table {
    let r = recorder.lock();
    let names = r.columns.iter().map(|c| c.name.clone()).collect();
    let units = r.columns.iter().map(|c| c.unit.clone()).collect();
    let strings = r
        .columns
        .iter()
        .map(|c| c.strings.as_ref().map(|t| t.values()))
        .collect();
    let mut data = Vec::with_capacity(r.columns.len() * r.rows.len());
    for k in 0..r.columns.len() {
        data.extend(r.rows.iter().map(|row| row[k]));
    }
    (names, units, strings, r.times.clone(), data)
}

fn f64_bytes<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyBytes> {
    let mut bytes = Vec::with_capacity(values.len() * 8);
    for v in values {
        bytes.extend_from_slice(&v.to_ne_bytes());
    }
    PyBytes::new(py, &bytes)
}

/// A Python value as a master value: bool, int, float or str.
fn value_of(v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if let Ok(b) = v.cast::<pyo3::types::PyBool>() {
        return Ok(Value::Boolean(b.is_true()));
    }
    if v.is_instance_of::<pyo3::types::PyInt>() {
        let i: i64 = v.extract()?;
        return i32::try_from(i).map(Value::Integer).map_err(|_| {
            PyValueError::new_err(format!(
                "{i} does not fit an FMI Integer (32 bits); give a float for a Real"
            ))
        });
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(Value::Real(x));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(Value::String(s));
    }
    Err(PyTypeError::new_err(format!(
        "cannot set a {}: give a bool, int, float or str",
        v.get_type().name()?
    )))
}

fn py_value(py: Python<'_>, v: Value) -> PyResult<Py<PyAny>> {
    Ok(match v {
        Value::Real(x) => x.into_pyobject(py)?.into_any().unbind(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any().unbind(),
        Value::Boolean(b) => pyo3::types::PyBool::new(py, b)
            .to_owned()
            .into_any()
            .unbind(),
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
    })
}

#[pymethods]
impl Run {
    /// Loads the experiment, its FMUs, and makes the session (instances, wiring).
    #[new]
    #[pyo3(signature = (text, file, sets, cache, record=None, output=None, replays=vec![], input=None, isolate=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        text: String,
        file: PathBuf,
        sets: Vec<String>,
        cache: PathBuf,
        record: Option<Vec<String>>,
        output: Option<PathBuf>,
        replays: Vec<(String, PathBuf)>,
        input: Option<PathBuf>,
        isolate: bool,
    ) -> PyResult<Run> {
        let spec = Spec {
            text,
            file,
            sets,
            record,
            output,
            replays,
            input,
            cache,
            isolate,
        };
        let interrupt = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let (jobs, queue) = mpsc::channel::<Job>();
        let (ready_tx, ready) = mpsc::channel();
        let (flag, stop_flag) = (interrupt.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("biocosim-session".into())
            .spawn(move || {
                let mut worker = match open(spec, flag, stop_flag) {
                    Ok(w) => {
                        let _ = ready_tx.send(Ok(()));
                        w
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                for job in queue {
                    job(&mut worker);
                }
                if let Some(session) = worker.session.take() {
                    for e in session.close(Duration::from_secs(5)) {
                        eprintln!("biocosim: {e}");
                    }
                }
            })
            .map_err(|e| CosimError::new_err(format!("cannot start the session's thread: {e}")))?;
        let opened = py.detach(move || ready.recv());
        match opened {
            Ok(Ok(())) => Ok(Run {
                jobs: Some(jobs),
                interrupt,
                stop,
                abandoned: AtomicBool::new(false),
                thread: Some(thread),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(to_py(&e))
            }
            Err(_) => {
                let _ = thread.join();
                Err(CosimError::new_err(
                    "the session's thread ended while loading (a panic in the master; see stderr)",
                ))
            }
        }
    }

    /// FMI initialization (start values, then the sets so far).
    fn initialize(&self, py: Python<'_>) -> PyResult<()> {
        self.call_ok(py, |w| w.session()?.initialize())
    }

    /// One communication step.
    fn step(&self, py: Python<'_>) -> PyResult<()> {
        self.call_ok(py, |w| w.session()?.step())
    }

    /// Steps until the time reaches `t` or the run its stop; Ctrl-C stops it
    /// between two steps, the session still usable.
    fn step_until(&self, py: Python<'_>, t: f64) -> PyResult<()> {
        let done = self.call_ok(py, move |w| {
            let flag = w.interrupt.clone();
            let s = w.session()?;
            s.initialize()?;
            while !s.is_done() && s.time() < t - 1e-12 * t.abs().max(1.0) {
                if flag.load(Ordering::SeqCst) {
                    return Ok(false);
                }
                s.step()?;
            }
            Ok(true)
        })?;
        match done {
            true => Ok(()),
            false => Err(PyKeyboardInterrupt::new_err("step_until interrupted")),
        }
    }

    /// The remaining steps, then the end of the run; returns the summary (JSON).
    fn run(&self, py: Python<'_>) -> PyResult<String> {
        let done = self.call_flagged(py, &self.stop, |w| {
            let result = w.session()?.run();
            w.summarize(&result);
            result.map(|_| w.summary.clone().unwrap_or_default())
        })?;
        done.map_err(|e| to_py(&e))
    }

    /// Ends a run stepped by hand; returns the summary (JSON).
    fn finish(&self, py: Python<'_>) -> PyResult<String> {
        self.call_ok(py, |w| {
            let result = w.session()?.finish();
            w.summarize(&result);
            result.map(|_| w.summary.clone().unwrap_or_default())
        })
    }

    /// The summary of a run that failed (JSON), if it got far enough to have one.
    fn summary(&self, py: Python<'_>) -> PyResult<Option<String>> {
        self.call(py, |w| w.summary.clone())
    }

    fn time(&self, py: Python<'_>) -> PyResult<f64> {
        self.call_ok(py, |w| Ok(w.session()?.time()))
    }

    fn is_done(&self, py: Python<'_>) -> PyResult<bool> {
        self.call_ok(py, |w| Ok(w.session()?.is_done()))
    }

    /// A variable's value by name (`instance.variable`).
    fn get(&self, py: Python<'_>, name: String) -> PyResult<Py<PyAny>> {
        let v = self.call_ok(py, move |w| w.session()?.get(&name))?;
        py_value(py, v)
    }

    /// Sets a variable by name: before initialization a start value, after it
    /// an input or tunable parameter for the next step.
    fn set(&self, py: Python<'_>, name: String, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let value = value_of(value)?;
        self.call_ok(py, move |w| w.session()?.set(&name, value))
    }

    /// The recorded rows so far (see [`Table`]), times and values as bytes.
    #[allow(clippy::type_complexity)]
    fn results<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Vec<String>,
        Vec<Option<String>>,
        Vec<Option<Vec<String>>>,
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
    )> {
        let (names, units, strings, times, data) = self.call(py, |w| table(&w.recorder))?;
        Ok((
            names,
            units,
            strings,
            f64_bytes(py, &times),
            f64_bytes(py, &data),
        ))
    }

    /// Frees the instances (a hardware adapter says bye) and ends the thread.
    fn close(&mut self, py: Python<'_>) -> PyResult<()> {
        self.jobs = None;
        if self.abandoned.load(Ordering::SeqCst) {
            self.thread = None; // hung in a call: not waited for
            return Ok(());
        }
        if let Some(thread) = self.thread.take() {
            py.detach(|| thread.join())
                .map_err(|_| CosimError::new_err("the session's thread panicked while closing"))?;
        }
        Ok(())
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        self.jobs = None;
        if self.abandoned.load(Ordering::SeqCst) {
            return; // hung in a call: not waited for
        }
        if let Some(thread) = self.thread.take() {
            // Freeing the instances may take a while (an adapter's bye, the
            // companions' end): other Python threads go on meanwhile.
            Python::attach(|py| py.detach(|| thread.join())).ok();
        }
    }
}

/// An FMU's variables, one dict each, in the file's order.
#[pyfunction]
#[pyo3(signature = (fmu, cache))]
fn inspect<'py>(py: Python<'py>, fmu: PathBuf, cache: PathBuf) -> PyResult<Bound<'py, PyList>> {
    use cosim_fmi::description::VariableKind;
    let (_, md) = py
        .detach(|| cosim_fmi::fmu::load_description(&fmu, &cache))
        .map_err(|e| InvalidInput::new_err(format!("{}: {e}", fmu.display())))?;
    let list = PyList::empty(py);
    for v in &md.variables {
        let d = PyDict::new(py);
        d.set_item("name", &v.name)?;
        d.set_item("value_reference", v.value_reference)?;
        d.set_item("causality", v.causality.as_str())?;
        d.set_item("variability", v.variability.as_str())?;
        let (type_name, start): (String, Py<PyAny>) = match &v.kind {
            VariableKind::Real { start, .. } => ("Real".into(), start.into_pyobject(py)?.unbind()),
            VariableKind::Integer { start, .. } => {
                ("Integer".into(), start.into_pyobject(py)?.unbind())
            }
            VariableKind::Enumeration {
                start,
                declared_type,
                ..
            } => (
                format!("Enumeration({declared_type})"),
                start.into_pyobject(py)?.unbind(),
            ),
            VariableKind::Boolean { start, .. } => (
                "Boolean".into(),
                start.into_pyobject(py)?.to_owned().into_any().unbind(),
            ),
            VariableKind::String { start, .. } => {
                ("String".into(), start.clone().into_pyobject(py)?.unbind())
            }
        };
        d.set_item("type", type_name)?;
        d.set_item("start", start)?;
        d.set_item("unit", v.kind.unit())?;
        d.set_item("description", v.description.clone())?;
        list.append(d)?;
    }
    Ok(list)
}

/// Checks an experiment with each run's sets (`runs[k]`: `--set` texts) and the
/// sweep's own metrics against its FMUs' descriptions, as a sweep does before any
/// run starts. Returns the identity of its inputs (the provenance as JSON: the
/// experiment file, the files it extends, the FMUs, the input tables, each with
/// its SHA-256; what a run finished earlier must match to be kept) and the names
/// of the String columns among the recorded ones.
#[pyfunction]
#[pyo3(signature = (text, file, runs, cache, metrics=vec![]))]
fn check(
    py: Python<'_>,
    text: String,
    file: PathBuf,
    runs: Vec<Vec<String>>,
    cache: PathBuf,
    metrics: Vec<(String, String)>,
) -> PyResult<(String, Vec<String>)> {
    let checked = py.detach(move || -> Result<(String, Vec<String>), Error> {
        let mut exp = experiment_of(&text, &file, &cache)?;
        for (name, definition) in metrics {
            exp.metrics.insert(name, definition);
        }
        let options = SessionOptions {
            cache_dir: cache,
            ..SessionOptions::default()
        };
        let setup = Setup::new(&exp, &options)?;
        let descriptions: std::collections::BTreeMap<String, _> = exp
            .instances
            .keys()
            .filter_map(|n| Some((n.to_string(), setup.description(n)?)))
            .collect();
        for (k, sets) in runs.iter().enumerate() {
            let mut e = exp.clone();
            for s in sets {
                cosim_file::apply_set(&mut e, s)
                    .map_err(|err| Error::Setup(format!("run {k}: {err}")))?;
            }
            e.resolve(&descriptions)
                .map_err(|err| Error::Setup(format!("run {k} ({}): {err}", sets.join(" "))))?;
        }
        let identity = cosim_core::provenance::Provenance::of(&setup, &[])
            .with_commit(COMMIT)
            .to_json();
        let strings = setup
            .resolved()
            .recorded
            .iter()
            .filter(|r| r.variable.base_type == cosim_core::description::BaseType::String)
            .map(|r| r.name.clone())
            .collect();
        Ok((identity.to_string(), strings))
    });
    checked.map_err(|e| InvalidInput::new_err(e.to_string()))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Run>()?;
    m.add_function(wrap_pyfunction!(inspect, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add("CosimError", py.get_type::<CosimError>())?;
    m.add("InvalidInput", py.get_type::<InvalidInput>())?;
    m.add("RunFailed", py.get_type::<RunFailed>())?;
    m.add("FmuCrashed", py.get_type::<FmuCrashed>())?;
    m.add("StepTimeout", py.get_type::<StepTimeout>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("commit", COMMIT)?;
    m.add(
        "default_cache",
        cosim_core::default_cache_dir()
            .to_string_lossy()
            .into_owned(),
    )?;
    Ok(())
}
