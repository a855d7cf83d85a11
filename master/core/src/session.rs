//! A session: one run of an experiment, taken step by step or to the end.
//!
//! ```text
//! Session::new / Setup::session   instances made and wired (start values not yet set)
//!   set(name, value)              before initialize: a start value (after the experiment's)
//!   observe(observer)             an observer of every recorded row
//!   run_files_beside(results)     telemetry and recordings spilled beside the results
//!   initialize()                  FMI initialization; the first row (done by the first step if not called)
//!   step() / step_until(t)        communication steps; get/set by name in between
//!   run()                         the remaining steps, then finish()
//!   finish()                      observers finished, instances terminated: the summary
//!   write_run_files(results)      those files formatted (or the telemetry kept in memory written)
//!   close()                       instances freed, companions given time to end
//! ```

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use crate::algorithm::{self, Algorithm, RunError};
use crate::companion::Companion;
use crate::description::BaseType;
use crate::execution::{Parts, Progress, RunFailure, RunSummary};
use crate::experiment::Value;
use crate::observer::{Buffered, Column, Observer, Observers, WriterThread};
use crate::realtime::Pacer;
use crate::recording::{self, RecordingHandle, ReplayHandle};
use crate::setup::{Error, SessionOptions, Setup, Shared, Wired};
use crate::slave::SlaveResult;
use crate::system::System;
use crate::telemetry::{self, Telemetry};

/// A variable of a session's instances, found once by name ([`Session::variable`])
/// and then read and written without a lookup.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Variable {
    pub(crate) instance: usize,
    pub(crate) vr: u32,
    pub(crate) base_type: BaseType,
}

impl Variable {
    /// Index of its instance, in experiment order.
    pub fn instance(&self) -> usize {
        self.instance
    }
    pub fn value_reference(&self) -> u32 {
        self.vr
    }
    pub fn base_type(&self) -> BaseType {
        self.base_type
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Instantiated and wired; start values not yet set.
    Instantiated,
    Running,
    Failed,
    Finished,
}

/// One run of an experiment (see the module documentation for its life).
pub struct Session {
    shared: Arc<Shared>,
    system: System,
    algorithm: Box<dyn Algorithm>,
    columns: Vec<Column>,
    recordings: Vec<RecordingHandle>,
    replays: Vec<ReplayHandle>,
    pacer: Box<dyn Pacer + Send>,
    round_trips: Vec<(usize, u32, String)>,
    /// Until initialization the observers given; then, for a real-time run, the
    /// ring to the writer thread that calls them.
    observers: SessionObservers,
    telemetry: Option<Telemetry>,
    /// The results file whose telemetry and recordings are spilled beside it
    /// ([`Session::run_files_beside`]).
    run_files: Option<PathBuf>,
    progress: Option<Progress>,
    state: State,
    /// Values set before initialization, applied after the experiment's start values.
    pending: Vec<(Variable, Value)>,
    /// The failure that ended the run, if one did.
    failure: Option<Box<RunFailure>>,
    /// Stops the run before its next step once set ([`Session::stop_when`]).
    stop: Option<Arc<AtomicBool>>,
    /// Declared last: companions end after the instances are freed.
    companions: Vec<Companion>,
}

impl Session {
    /// Loads, resolves and instantiates `experiment` ([`Setup::new`], then
    /// [`Setup::session`]).
    pub fn new(experiment: &crate::Experiment, options: &SessionOptions) -> Result<Session, Error> {
        Setup::new(experiment, options)?.session()
    }

    pub(crate) fn new_wired(
        shared: Arc<Shared>,
        wired: Wired,
        companions: Vec<Companion>,
    ) -> Session {
        Session {
            shared,
            system: wired.system,
            algorithm: wired.algorithm,
            columns: wired.columns,
            recordings: wired.recordings,
            replays: wired.replays,
            pacer: wired.pacer,
            round_trips: wired.round_trips,
            observers: SessionObservers::Direct(Buffered::new(Vec::new())),
            telemetry: None,
            run_files: None,
            progress: None,
            state: State::Instantiated,
            pending: Vec::new(),
            failure: None,
            stop: None,
            companions,
        }
    }

    /// The recorded columns, in order.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// The experiment as resolved.
    pub fn resolved(&self) -> &crate::experiment::ResolvedExperiment {
        &self.shared.resolved
    }

    /// Before initialization: the run's telemetry (`X.telemetry.csv`, real-time
    /// runs) and the recording of each hardware instance
    /// (`X.<instance>.recording.csv`) beside the results `results` (`X.csv`). Each
    /// leaves the loop through a ring to a thread of its own, which spills the rows
    /// unformatted to `<file>.partial` while the run goes; they are formatted into
    /// the file by [`Session::write_run_files`] after the run (or, if it is not
    /// called, when the session is dropped). The recordings' `.partial`
    /// files are created here: a folder that cannot be written fails before the
    /// run. Without it, no recording is kept and the telemetry is kept in memory
    /// only (its first 2^22 steps).
    pub fn run_files_beside(&mut self, results: &Path) -> Result<(), Error> {
        if self.state != State::Instantiated || self.run_files.is_some() {
            return Err(Error::Setup(
                "run_files_beside: call it once, before the session is initialized".into(),
            ));
        }
        for r in &self.recordings {
            let path = recording::recording_path(results, &r.instance());
            r.stream_to(&path).map_err(|e| {
                Error::Setup(format!(
                    "the recording of '{}' cannot be written beside the results: {e}; give results in a folder that can be written",
                    r.instance()
                ))
            })?;
        }
        self.run_files = Some(results.to_owned());
        Ok(())
    }

    /// Adds an observer of every recorded row; before the session is initialized.
    pub fn observe(&mut self, observer: Box<dyn Observer + Send>) {
        debug_assert!(
            self.state == State::Instantiated,
            "observe before initialize"
        );
        match &mut self.observers {
            SessionObservers::Direct(o) => o.push(observer),
            SessionObservers::Thread(_) => {
                tracing::warn!("Session::observe after initialize: the observer is not used")
            }
        }
    }

    /// The current simulation time (s).
    pub fn time(&self) -> f64 {
        self.shared
            .grid
            .at_ticks(self.progress.as_ref().map_or(0, Progress::reached))
    }

    /// Whether the run has reached its stop time (or failed, or finished).
    pub fn is_done(&self) -> bool {
        self.state != State::Instantiated
            && (self.state != State::Running
                || self.progress.as_ref().is_some_and(Progress::is_done))
    }

    /// A variable by its name `"<instance>.<variable>"`.
    pub fn variable(&self, name: &str) -> Result<Variable, Error> {
        self.shared.variable(name)
    }

    /// The value of a variable by name, now.
    pub fn get(&mut self, name: &str) -> Result<Value, Error> {
        let v = self.variable(name)?;
        self.get_value(v)
    }

    /// The value of a variable, now.
    pub fn get_value(&mut self, v: Variable) -> Result<Value, Error> {
        if self.state == State::Instantiated {
            // FMI 2.0 allows fmi2Get* from initialization mode on.
            return Err(Error::Setup(
                "get: the session is not initialized yet, and an FMU gives values only from its initialization on; call initialize() first (the experiment's start values are in its file and the sets so far)".into(),
            ));
        }
        let slave = self.system.slave(v.instance);
        Ok(match v.base_type {
            BaseType::Real => {
                let mut x = [0.0];
                slave.get_real(&[v.vr], &mut x)?;
                Value::Real(x[0])
            }
            BaseType::Integer => {
                let mut x = [0];
                slave.get_integer(&[v.vr], &mut x)?;
                Value::Integer(x[0])
            }
            BaseType::Boolean => {
                let mut x = [false];
                slave.get_boolean(&[v.vr], &mut x)?;
                Value::Boolean(x[0])
            }
            BaseType::String => {
                let mut x = [String::new()];
                slave.get_string(&[v.vr], &mut x)?;
                let [text] = x;
                Value::String(text)
            }
        })
    }

    /// Sets a variable by name: before [`Session::initialize`] a start value (set
    /// after the experiment's), after it an input or tunable parameter for the next
    /// step. A connected input is overwritten by its connection at the next exchange.
    pub fn set(&mut self, name: &str, value: impl Into<Value>) -> Result<(), Error> {
        let v = self.variable(name)?;
        self.set_value(v, value.into()).map_err(|e| match e {
            Error::Setup(m) => Error::Setup(format!("set {name}: {m}")),
            other => other,
        })
    }

    /// [`Session::set`] with a variable found before.
    pub fn set_value(&mut self, v: Variable, value: Value) -> Result<(), Error> {
        let value = match (v.base_type, value) {
            (BaseType::Real, Value::Real(x)) => Value::Real(x),
            (BaseType::Real, Value::Integer(i)) => Value::Real(f64::from(i)),
            (BaseType::Integer, Value::Integer(i)) => Value::Integer(i),
            (BaseType::Boolean, Value::Boolean(b)) => Value::Boolean(b),
            (BaseType::String, Value::String(text)) => Value::String(text),
            (want, given) => {
                return Err(Error::Setup(format!(
                    "the variable is {}, but {} was given",
                    want.name(),
                    given.describe()
                )));
            }
        };
        if self.state == State::Instantiated {
            self.pending.push((v, value));
            return Ok(());
        }
        self.check_live("set")?;
        apply(&mut self.system, v, &value)?;
        Ok(())
    }

    /// Real variables of one instance as one group, for [`Session::get_reals`] and
    /// [`Session::set_reals`] (one FMI call each, no lookup, no allocation).
    pub fn reals(&self, names: &[&str]) -> Result<Reals, Error> {
        self.shared.reals(names)
    }

    /// Reads a group of Reals into `out` (as long as the group).
    pub fn get_reals(&mut self, group: &Reals, out: &mut [f64]) -> SlaveResult<()> {
        self.system.slave(group.instance).get_real(&group.vrs, out)
    }

    /// Sets a group of Reals (inputs or tunable parameters), now.
    pub fn set_reals(&mut self, group: &Reals, values: &[f64]) -> SlaveResult<()> {
        self.system
            .slave(group.instance)
            .set_real(&group.vrs, values)
    }

    /// FMI initialization with the experiment's start values (and those set since),
    /// then the first recorded row. The first step does it if it was not called.
    pub fn initialize(&mut self) -> Result<(), Error> {
        match self.state {
            State::Instantiated => {}
            State::Running => return Ok(()),
            State::Failed | State::Finished => return Err(self.ended("initialize")),
        }
        let shared = self.shared.clone();
        let pending = std::mem::take(&mut self.pending);
        algorithm::initialize(&mut self.system, &shared.grid, None, |s| {
            apply_start_values(s, &shared.resolved)?;
            for (v, value) in &pending {
                apply(s, *v, value)?;
            }
            Ok(())
        })
        .map_err(|e| {
            self.state = State::Failed;
            Error::Initialization(e)
        })?;
        // Allocated before the run: nothing per step.
        if shared.resolved.realtime.is_some() && shared.replays_none() {
            let mut t =
                Telemetry::for_run(&self.system, &shared.grid).with_round_trips(&self.round_trips);
            if let Some(results) = &self.run_files {
                t = t.to_file(&telemetry::telemetry_path(results));
            }
            self.telemetry = Some(t);
        }
        // A real-time run's observers run on a writer thread: the loop only copies
        // each row into a ring that holds a second of rows (at most 32 MiB).
        if let Some(rows) = self.telemetry.as_ref().map(|_| self.writer_ring_rows())
            && !self.observers.is_empty()
        {
            let SessionObservers::Direct(direct) = std::mem::replace(
                &mut self.observers,
                SessionObservers::Direct(Buffered::new(Vec::new())),
            ) else {
                unreachable!("observers are moved to a thread only here")
            };
            self.observers = SessionObservers::Thread(WriterThread::new(direct.into_inner(), rows));
        }
        self.state = State::Running;
        let decimation = shared.resolved.decimation;
        let columns = self.columns.clone();
        let (mut progress, result) = {
            let mut parts = self.parts();
            Progress::begin(&mut parts, &columns, decimation, &shared.resolved.metrics)
        };
        for r in &self.recordings {
            r.started(progress.started());
        }
        if let Some(flag) = &self.stop {
            progress.stop_when(flag.clone());
        }
        if let Some(r) = &shared.resolved.realtime {
            progress.max_missed(r.max_missed);
        }
        self.progress = Some(progress);
        if let Err(e) = result {
            return Err(self.fail(e));
        }
        Ok(())
    }

    /// Stops the run before its next step once `flag` is set: a signal handler
    /// sets it (the CLI's, on SIGINT and SIGTERM), or another thread. The step then
    /// fails with [`RunError::Interrupted`] and the run ends as a failed run does:
    /// the rows so far are kept, [`Session::write_run_files`] writes the telemetry
    /// and recordings of the steps taken, and freeing the instances lets a
    /// hardware adapter say bye (the robot stops at once).
    pub fn stop_when(&mut self, flag: Arc<AtomicBool>) {
        if let Some(p) = self.progress.as_mut() {
            p.stop_when(flag.clone());
        }
        self.stop = Some(flag);
    }

    /// One communication step (initializing first if needed).
    pub fn step(&mut self) -> Result<(), Error> {
        self.initialize()?;
        self.check_live("step")?;
        if self.is_done() {
            return Err(Error::Setup(format!(
                "step: the run has reached its stop time {} s",
                self.shared.resolved.stop
            )));
        }
        let result = {
            let mut progress = self.progress.take().expect("running");
            let r = progress.step(&mut self.parts());
            self.progress = Some(progress);
            r
        };
        result.map_err(|e| self.fail(e))
    }

    /// Steps until the time reaches `t` (s) or the run its stop.
    pub fn step_until(&mut self, t: f64) -> Result<(), Error> {
        self.initialize()?;
        while !self.is_done() && self.time() < t - 1e-12 * t.abs().max(1.0) {
            self.step()?;
        }
        Ok(())
    }

    /// The remaining steps, then [`Session::finish`].
    pub fn run(&mut self) -> Result<RunSummary, Error> {
        self.initialize()?;
        self.check_live("run")?;
        // One borrow of the parts for the whole loop.
        let mut progress = self.progress.take().expect("running");
        let result = progress.run(&mut self.parts());
        self.progress = Some(progress);
        if let Err(e) = result {
            return Err(self.fail(e));
        }
        self.finish()
    }

    /// Ends the run: the observers are finished and, after a run that did not fail,
    /// every instance is terminated. Returns the summary (a failed run's failure).
    pub fn finish(&mut self) -> Result<RunSummary, Error> {
        match self.state {
            State::Instantiated => {
                return Err(Error::Setup(
                    "finish: the session was never initialized, so there is no run to sum up"
                        .into(),
                ));
            }
            State::Failed => {
                return Err(match &self.failure {
                    Some(f) => Error::Run(f.clone()),
                    None => self.ended("finish"),
                });
            }
            State::Finished => return Err(self.ended("finish")),
            State::Running => {}
        }
        let mut progress = self.progress.take().expect("running");
        let result = progress.finish(&mut self.parts(), Ok(()));
        self.progress = Some(progress);
        let mut summary = match result {
            Ok(s) => s,
            Err(f) => {
                let mut f = Box::new(f);
                self.complete(&mut f.summary);
                self.failure = Some(f.clone());
                self.state = State::Failed;
                return Err(Error::Run(f));
            }
        };
        self.complete(&mut summary);
        for i in 0..self.system.len() {
            if let Err(e) = self.system.slave(i).terminate() {
                let f = Box::new(RunFailure {
                    error: RunError::Slave(e),
                    summary,
                });
                self.failure = Some(f.clone());
                self.state = State::Failed;
                return Err(Error::Run(f));
            }
        }
        self.state = State::Finished;
        Ok(summary)
    }

    /// After the run, whether it completed or not (a failed run keeps its steps up
    /// to the failure): the files spilled beside the results `results`
    /// ([`Session::run_files_beside`]: the telemetry of a real-time run,
    /// `X.telemetry.csv`, and the recording of every hardware instance,
    /// `X.<instance>.recording.csv`) are formatted, through temporary files and
    /// renames. Without `run_files_beside`, the telemetry's steps kept in memory are
    /// written here. Nothing is written for a run that never started (and nothing
    /// is left). Refused while the run goes. Returns what was written.
    pub fn write_run_files(
        &mut self,
        results: &Path,
        completed: bool,
    ) -> Result<Vec<(String, PathBuf)>, Error> {
        if self.state == State::Running {
            return Err(Error::Setup(
                "write_run_files: the run is still going; finish it first (Session::finish)".into(),
            ));
        }
        let fail = |path: &Path, e: &dyn std::fmt::Display| {
            Error::Setup(format!("{}: {e}", path.display()))
        };
        // Every file is finished, also after another's error; the first error is
        // returned.
        let mut first_error = None;
        let mut written = Vec::new();
        let started = self.progress.is_some();
        if let Some(t) = self.telemetry.as_mut().filter(|_| started) {
            t.finish();
            let path = telemetry::telemetry_path(results);
            match t.write_file() {
                Err(e) => first_error = Some(fail(&path, &e)),
                Ok(Some(p)) => written.push(("telemetry".to_string(), p.to_owned())),
                Ok(None) => match t.write_csv(&path) {
                    Ok(()) => {
                        if t.dropped() > 0 {
                            tracing::warn!(
                                "telemetry: {} steps after the first {} were not kept in memory, so not written (Session::run_files_beside writes every step)",
                                t.dropped(),
                                t.len()
                            );
                        }
                        written.push(("telemetry".to_string(), path));
                    }
                    Err(e) => first_error = Some(fail(&path, &e)),
                },
            }
        }
        for r in &self.recordings {
            let instance = r.instance();
            let path = recording::recording_path(results, &instance);
            match r.finish(completed && started) {
                Ok(Some(p)) => written.push((format!("recording of '{instance}'"), p)),
                Ok(None) if started && self.run_files.is_none() => tracing::warn!(
                    "the recording of '{instance}' was not kept: Session::run_files_beside names its file before the run"
                ),
                Ok(None) => {}
                Err(e) => {
                    first_error.get_or_insert(fail(&path, &e));
                }
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(written),
        }
    }

    /// Where the run is, for a watchdog on another thread: steps completed and the
    /// instance inside `fmi2DoStep` ([`crate::system::Liveness`]).
    pub fn liveness(&self) -> std::sync::Arc<crate::system::Liveness> {
        self.system.liveness()
    }

    /// The instances' names, in experiment order (the slave indices of
    /// [`crate::system::Activity`]).
    pub fn instance_names(&self) -> Vec<String> {
        (0..self.system.len())
            .map(|i| self.system.name(i).to_owned())
            .collect()
    }

    /// When the first step was due (the origin of telemetry and recordings).
    pub fn started(&self) -> Option<Instant> {
        self.progress.as_ref().map(Progress::started)
    }

    /// The run's per-step telemetry (real-time runs), after it ran.
    pub fn telemetry(&self) -> Option<&Telemetry> {
        self.telemetry.as_ref()
    }

    /// The handles of the hardware instances' recordings.
    pub fn recordings(&self) -> &[RecordingHandle] {
        &self.recordings
    }

    /// Frees the instances (a hardware adapter says bye), then gives each companion
    /// `grace` to end before stopping it. Returns the companions' failures.
    pub fn close(self, grace: std::time::Duration) -> Vec<String> {
        let Session {
            system, companions, ..
        } = self;
        drop(system);
        companions
            .into_iter()
            .filter_map(|c| c.finish(grace).err())
            .collect()
    }

    fn parts(&mut self) -> Parts<'_> {
        Parts {
            system: &mut self.system,
            algorithm: self.algorithm.as_mut(),
            grid: &self.shared.grid,
            observers: &mut self.observers,
            pacer: self.pacer.as_mut(),
            telemetry: self.telemetry.as_mut(),
        }
    }

    /// Rows in the writer thread's ring: those of a second of the run's wall time,
    /// within [256, the rows of the whole run] and at most 32 MiB.
    fn writer_ring_rows(&self) -> usize {
        let r = &self.shared.resolved;
        let grid = &self.shared.grid;
        let slowdown = r.realtime.map_or(1.0, |rt| rt.slowdown);
        let step = grid.step_ticks as f64 / crate::time::TICKS_PER_SECOND as f64;
        let per_second = 1.0 / (step * slowdown * r.decimation.max(1) as f64);
        let whole_run = grid.steps / r.decimation.max(1) + 2;
        let width = self.columns.len() + 1;
        let most = (32 << 20) / (8 * width);
        (per_second.ceil() as usize)
            .max(256)
            .min(usize::try_from(whole_run).unwrap_or(usize::MAX))
            .min(most)
            .max(2)
    }

    fn replay_reports(&self) -> Vec<crate::recording::ReplayReport> {
        self.replays.iter().map(ReplayHandle::report).collect()
    }

    /// A step failed: the observers are finished (the results so far stay valid),
    /// the failure is kept for [`Session::finish`].
    fn fail(&mut self, error: RunError) -> Error {
        let mut progress = self.progress.take().expect("running");
        let failure = match progress.finish(&mut self.parts(), Err(error)) {
            Err(f) => f,
            Ok(_) => unreachable!("finish of a failed run fails"),
        };
        self.progress = Some(progress);
        let mut failure = Box::new(failure);
        self.complete(&mut failure.summary);
        self.failure = Some(failure.clone());
        self.state = State::Failed;
        Error::Run(failure)
    }

    /// What the summary gets from beyond the loop's parts: the replays' reports
    /// and the recordings' waits for room in their rings.
    fn complete(&self, summary: &mut RunSummary) {
        summary.replay = self.replay_reports();
        summary.output_waits += self
            .recordings
            .iter()
            .map(RecordingHandle::waits)
            .sum::<u64>();
    }

    fn check_live(&self, what: &str) -> Result<(), Error> {
        match self.state {
            State::Failed | State::Finished => Err(self.ended(what)),
            _ => Ok(()),
        }
    }

    fn ended(&self, what: &str) -> Error {
        Error::Setup(format!(
            "{what}: the run has {} (at t = {} s); start a new session",
            if self.state == State::Failed {
                "failed"
            } else {
                "finished"
            },
            self.time()
        ))
    }
}

/// A group of Real variables of one instance ([`Session::reals`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reals {
    pub(crate) instance: usize,
    pub(crate) vrs: Vec<u32>,
}

impl Reals {
    pub fn len(&self) -> usize {
        self.vrs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.vrs.is_empty()
    }
}

fn apply(system: &mut System, v: Variable, value: &Value) -> SlaveResult<()> {
    let slave = system.slave(v.instance);
    match value {
        Value::Real(x) => slave.set_real(&[v.vr], &[*x]),
        Value::Integer(x) => slave.set_integer(&[v.vr], &[*x]),
        Value::Boolean(x) => slave.set_boolean(&[v.vr], &[*x]),
        Value::String(x) => slave.set_string(&[v.vr], &[x.as_str()]),
    }
}

/// Sets every instance's start values (parameters and other settable variables).
fn apply_start_values(
    system: &mut System,
    resolved: &crate::experiment::ResolvedExperiment,
) -> SlaveResult<()> {
    for (i, inst) in resolved.instances.iter().enumerate() {
        let slave = system.slave(i);
        for sv in &inst.start_values {
            match &sv.value {
                Value::Real(x) => slave.set_real(&[sv.vr], &[*x])?,
                Value::Integer(x) => slave.set_integer(&[sv.vr], &[*x])?,
                Value::Boolean(x) => slave.set_boolean(&[sv.vr], &[*x])?,
                Value::String(x) => slave.set_string(&[sv.vr], &[x.as_str()])?,
            }
        }
    }
    Ok(())
}

/// A session's observers: on the loop's thread, or on a writer thread.
enum SessionObservers {
    /// Offline: on the loop's thread, flushed every 100 ms.
    Direct(Buffered),
    Thread(WriterThread),
}

impl Observers for SessionObservers {
    fn is_empty(&self) -> bool {
        match self {
            SessionObservers::Direct(o) => o.is_empty(),
            SessionObservers::Thread(w) => w.is_empty(),
        }
    }
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        match self {
            SessionObservers::Direct(o) => o.start(columns),
            SessionObservers::Thread(w) => w.start(columns),
        }
    }
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        match self {
            SessionObservers::Direct(o) => o.observe(time, values),
            SessionObservers::Thread(w) => w.observe(time, values),
        }
    }
    fn finish(&mut self) -> std::io::Result<()> {
        match self {
            SessionObservers::Direct(o) => o.finish(),
            SessionObservers::Thread(w) => w.finish(),
        }
    }
    fn waits(&self) -> u64 {
        match self {
            SessionObservers::Direct(o) => o.waits(),
            SessionObservers::Thread(w) => w.waits(),
        }
    }
}
