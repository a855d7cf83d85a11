//! Process isolation: an FMU instance in a worker process of its own
//! (`isolation = "process"`, `cosim run --isolate`).
//!
//! The master talks to the worker over a pair of pipes, one request and one reply
//! per [`Slave`] call. When the FMU crashes the worker (a segmentation fault, an
//! abort, `exit()`), the call fails with [`STATUS_CRASHED`] and a message naming
//! the signal or exit code; when it does not answer within the step timeout, the
//! worker is killed and the call fails with [`STATUS_TIMED_OUT`]. Either way the
//! master goes on: the run ends as failed with its results so far, other instances
//! are freed normally. An FMU that may be instantiated only once per process can
//! have several isolated instances.
//!
//! The worker is the `cosim` program (`cosim fmu-worker`, [`worker_main`]); the
//! library finds it through [`WORKER_ENV`], else as the running program or beside
//! it ([`worker_program`]). It runs in a process group of its own (Ctrl-C stops the
//! master, which then closes it) and dies with the master: with the *thread* that
//! started it, in fact (Linux's PR_SET_PDEATHSIG), so a library user sets a
//! session up on a thread that outlives it.
//!
//! The FMU's log messages reach the master's log sink as they are logged (frames of
//! their own on the reply pipe), also those of a call that then crashes or hangs. The wire format is a length-prefixed frame of little-endian fields, written by
//! hand: a dozen fixed messages of numbers and value references, encoded into
//! buffers kept across calls (a serialization crate would add a schema and
//! allocations per message for no gain here).

use std::io::{Read, Write};
use std::os::fd::{AsRawFd, FromRawFd};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::fmu::{self, Fmi2Instance, LogRecord, LogSink};
use crate::slave::{FmuSlave, Slave, SlaveError, SlaveResult, StateId, StepOutcome};

/// The environment variable naming the worker program (the `cosim` executable).
pub const WORKER_ENV: &str = "COSIM_FMU_WORKER";
/// The master's pid, for its worker to check that it is still its parent.
const MASTER_PID_ENV: &str = "COSIM_MASTER_PID";
/// The worker's first argument: `cosim fmu-worker ...`.
pub const WORKER_COMMAND: &str = "fmu-worker";
/// The status of a call whose worker process died (a crash in the FMU).
pub const STATUS_CRASHED: &str = "crashed";
/// The status of a call that did not return within the step timeout.
pub const STATUS_TIMED_OUT: &str = "timed out";

/// The signals a crashing FMU ends a process with, and what they mean.
pub const CRASH_SIGNALS: [(libc::c_int, &str); 5] = [
    (libc::SIGSEGV, "SIGSEGV, a segmentation fault"),
    (libc::SIGBUS, "SIGBUS, a bus error"),
    (libc::SIGILL, "SIGILL, an illegal instruction"),
    (libc::SIGFPE, "SIGFPE, a floating-point trap"),
    (libc::SIGABRT, "SIGABRT, an abort"),
];

/// The name of a signal that ends a process, for messages (`SIGSEGV`).
pub fn signal_name(signal: i32) -> Option<&'static str> {
    match signal {
        libc::SIGKILL => Some("SIGKILL"),
        libc::SIGTERM => Some("SIGTERM"),
        libc::SIGINT => Some("SIGINT"),
        _ => CRASH_SIGNALS
            .iter()
            .find(|(s, _)| *s == signal)
            .and_then(|(_, what)| what.split(',').next()),
    }
}

/// How a process ended, in words: "was killed by SIGSEGV (a segmentation fault)".
pub fn describe_exit(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    if let Some(signal) = status.signal() {
        return match CRASH_SIGNALS.iter().find(|(s, _)| *s == signal) {
            Some((_, what)) => {
                let (name, meaning) = what.split_once(", ").unwrap_or((what, ""));
                format!("was killed by {name} ({meaning})")
            }
            None => format!(
                "was killed by {}",
                signal_name(signal).map_or_else(|| format!("signal {signal}"), str::to_owned)
            ),
        };
    }
    match status.code() {
        Some(c) => format!("ended with exit code {c} (the FMU called exit()?)"),
        None => "ended".into(),
    }
}

/// The worker program: `$COSIM_FMU_WORKER`, else the running program if it is
/// `cosim`, else a `cosim` beside it or one folder up (a test binary in
/// `target/<profile>/deps/`).
pub fn worker_program() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os(WORKER_ENV) {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
    if exe.file_stem().is_some_and(|s| s == "cosim") {
        return Ok(exe);
    }
    let mut dir = exe.parent();
    for _ in 0..2 {
        let Some(d) = dir else { break };
        let candidate = d.join("cosim");
        if candidate.is_file() {
            return Ok(candidate);
        }
        dir = d.parent();
    }
    Err(format!(
        "isolation = \"process\" runs the FMU in a worker process, the cosim program, which is not beside {}; set {WORKER_ENV} to its path",
        exe.display()
    ))
}

mod op {
    pub const SETUP: u8 = 1;
    pub const ENTER_INIT: u8 = 2;
    pub const EXIT_INIT: u8 = 3;
    pub const TERMINATE: u8 = 4;
    pub const GET_REAL: u8 = 5;
    pub const SET_REAL: u8 = 6;
    pub const GET_INTEGER: u8 = 7;
    pub const SET_INTEGER: u8 = 8;
    pub const GET_BOOLEAN: u8 = 9;
    pub const SET_BOOLEAN: u8 = 10;
    pub const SET_STRING: u8 = 11;
    pub const DO_STEP: u8 = 12;
    pub const SAVE_STATE: u8 = 13;
    pub const RESTORE_STATE: u8 = 14;
    pub const GET_STRING: u8 = 15;
}

const OK: u8 = 0;
const FAILED: u8 = 1;

/// What a frame from the worker is: a call's reply, or a log record of the FMU
/// (sent as it is logged, so that the messages of a call that crashes or hangs
/// arrive too).
const REPLY_FRAME: u8 = 0;
const LOG_FRAME: u8 = 1;

/// A frame being written: a length placeholder, then the fields.
struct Out(Vec<u8>);

impl Out {
    fn start(&mut self, op: u8) {
        self.0.clear();
        self.0.extend_from_slice(&[0; 4]);
        self.0.push(op);
    }
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
    fn vrs(&mut self, vrs: &[u32]) {
        self.u32(vrs.len() as u32);
        for &v in vrs {
            self.u32(v);
        }
    }
    /// The frame, its length filled in.
    fn frame(&mut self) -> &[u8] {
        let len = (self.0.len() - 4) as u32;
        self.0[..4].copy_from_slice(&len.to_le_bytes());
        &self.0
    }
}

/// A frame being read.
struct In<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> In<'a> {
    fn new(bytes: &'a [u8]) -> In<'a> {
        In { bytes, at: 0 }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!(
                "a message ended after {} of {} bytes",
                self.bytes.len(),
                self.at + n
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, String> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f64(&mut self) -> Result<f64, String> {
        let b = self.take(8)?;
        let mut a = [0; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }
    fn str(&mut self) -> Result<&'a str, String> {
        let n = self.u32()? as usize;
        std::str::from_utf8(self.take(n)?).map_err(|e| format!("a string is not UTF-8: {e}"))
    }
    fn vrs(&mut self, into: &mut Vec<u32>) -> Result<(), String> {
        let n = self.u32()? as usize;
        into.clear();
        for _ in 0..n {
            into.push(self.u32()?);
        }
        Ok(())
    }
}

fn put_error(out: &mut Out, e: &SlaveError) {
    out.u8(FAILED);
    out.str(&e.function);
    out.str(&e.status);
    out.str(&e.message);
    match e.time {
        Some(t) => {
            out.u8(1);
            out.f64(t);
        }
        None => out.u8(0),
    }
}

fn get_error(instance: &str, r: &mut In<'_>) -> Result<SlaveError, String> {
    let function = r.str()?.to_owned();
    let status = r.str()?.to_owned();
    let message = r.str()?.to_owned();
    let mut e = SlaveError::new(instance, &function, &status, message);
    if r.u8()? == 1 {
        e = e.at(r.f64()?);
    }
    Ok(e)
}

/// Waits until `fd` can be read or `deadline` passes (false).
fn readable_by(fd: libc::c_int, deadline: Option<Instant>) -> bool {
    let Some(deadline) = deadline else {
        return true; // read blocks
    };
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let ms = left.as_micros().div_ceil(1000).min(i32::MAX as u128) as libc::c_int;
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: `pfd` is one valid pollfd, and poll is told there is one.
        let n = unsafe { libc::poll(&mut pfd, 1, ms) };
        if n > 0 {
            return true; // readable, or closed (read then says so)
        }
        if n < 0 && std::io::Error::last_os_error().kind() != std::io::ErrorKind::Interrupted {
            return true; // poll itself failed: the read says what is wrong
        }
        if Instant::now() >= deadline {
            return false;
        }
        // Interrupted by a signal, or woken early: wait for what is left.
    }
}

/// Why a reply did not come.
enum Silence {
    /// The worker closed the pipe: it ended.
    Ended,
    /// No reply within the timeout.
    TimedOut,
    Io(std::io::Error),
}

/// What every worker of a session shares.
#[derive(Clone)]
pub struct Workers {
    /// The worker program ([`worker_program`]).
    pub program: PathBuf,
    /// Where `.fmu` files are unpacked.
    pub cache_dir: PathBuf,
    /// Bounds every call (the instantiation included): `step_timeout`.
    pub timeout: Option<Duration>,
    /// Where the FMUs' log messages go.
    pub sink: LogSink,
}

/// An FMU instance in a worker process, as a slave.
pub struct IsolatedSlave {
    name: String,
    child: Child,
    to: Option<ChildStdin>,
    from: ChildStdout,
    out: Out,
    reply: Vec<u8>,
    timeout: Option<Duration>,
    can_save: bool,
    /// Set once the worker is gone: every later call fails with it.
    gone: Option<SlaveError>,
    /// Where the FMU's log messages go.
    sink: LogSink,
    /// Where the reply's status byte is (after its log messages).
    status_at: usize,
    /// The CPU the worker is kept on: the caller's (see [`IsolatedSlave::follow_caller`]).
    cpu: Option<usize>,
}

impl IsolatedSlave {
    /// Starts a worker on the unpacked FMU in `fmu_dir` and instantiates
    /// `instance` there.
    pub fn spawn(
        workers: &Workers,
        fmu_dir: &Path,
        instance: &str,
        logging_on: bool,
        can_save: bool,
    ) -> SlaveResult<IsolatedSlave> {
        let worker = &workers.program;
        use std::os::unix::process::CommandExt;
        let mut child = Command::new(worker)
            // A group of its own: Ctrl-C at the terminal stops the master, which
            // ends the run before its next step and then closes the worker.
            .process_group(0)
            .env(MASTER_PID_ENV, std::process::id().to_string())
            .arg(WORKER_COMMAND)
            .arg(fmu_dir)
            .arg(&workers.cache_dir)
            .arg(instance)
            .arg(if logging_on { "1" } else { "0" })
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| {
                SlaveError::new(
                    instance,
                    "fmi2Instantiate",
                    "not started",
                    format!(
                        "cannot start its worker process {}: {e}; set {WORKER_ENV} to the cosim program",
                        worker.display()
                    ),
                )
            })?;
        let (Some(to), Some(from)) = (child.stdin.take(), child.stdout.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(SlaveError::new(
                instance,
                "fmi2Instantiate",
                "not started",
                "its worker process has no pipes",
            ));
        };
        let mut slave = IsolatedSlave {
            name: instance.to_owned(),
            child,
            to: Some(to),
            from,
            out: Out(Vec::with_capacity(256)),
            reply: Vec::with_capacity(256),
            timeout: workers.timeout,
            can_save,
            gone: None,
            sink: workers.sink.clone(),
            status_at: 0,
            cpu: None,
        };
        // The worker's first message says whether the instantiation worked.
        slave.receive("fmi2Instantiate", None)?;
        Ok(slave)
    }

    /// The worker's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    fn read_exact(&mut self, n: usize, deadline: Option<Instant>) -> Result<(), Silence> {
        self.reply.resize(n, 0);
        let mut got = 0;
        while got < n {
            if !readable_by(self.from.as_raw_fd(), deadline) {
                return Err(Silence::TimedOut);
            }
            match self.from.read(&mut self.reply[got..n]) {
                Ok(0) => return Err(Silence::Ended),
                Ok(k) => got += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Silence::Io(e)),
            }
        }
        Ok(())
    }

    /// Sends the request in `self.out` and reads the reply into `self.reply`
    /// (after its status byte); a failure the worker reports, or its death, as
    /// the call's error.
    /// Keeps the worker on the CPU of the thread that calls it. The caller waits
    /// for every reply, so the two never run at once; on one CPU a request and its
    /// reply are a direct switch, across CPUs each is a wake-up by interrupt
    /// (measured on a 2-vCPU VM: a pipe round trip of 8 us on one CPU, 64-77 us
    /// across). One affinity call when the caller has moved; none otherwise.
    fn follow_caller(&mut self) {
        // SAFETY: sched_getcpu takes no arguments and only reads the CPU number.
        let cpu = unsafe { libc::sched_getcpu() };
        let Ok(cpu) = usize::try_from(cpu) else {
            return;
        };
        if self.cpu == Some(cpu) || cpu >= libc::CPU_SETSIZE as usize {
            return;
        }
        // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes bit `cpu`
        // (< CPU_SETSIZE, checked) of it; sched_setaffinity reads the set of the
        // size given for the worker's pid, which is this process's child.
        let set = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(
                self.child.id() as libc::pid_t,
                std::mem::size_of::<libc::cpu_set_t>(),
                &set,
            )
        };
        // Not allowed (a cpuset)? Then it runs where the kernel puts it.
        self.cpu = Some(cpu);
        let _ = set;
    }

    fn call(&mut self, function: &str, time: Option<f64>) -> SlaveResult<()> {
        if let Some(e) = &self.gone {
            return Err(e.clone());
        }
        self.follow_caller();
        let sent = match self.to.as_mut() {
            Some(to) => to.write_all(self.out.frame()),
            None => Err(std::io::ErrorKind::BrokenPipe.into()),
        };
        if let Err(e) = sent {
            return Err(self.lost(function, time, Silence::Io(e)));
        }
        self.receive(function, time)
    }

    fn receive(&mut self, function: &str, time: Option<f64>) -> SlaveResult<()> {
        let deadline = self.timeout.map(|t| Instant::now() + t);
        self.receive_by(function, time, deadline)
    }

    /// Reads frames until the call's reply (log records go to the sink).
    fn receive_by(
        &mut self,
        function: &str,
        time: Option<f64>,
        deadline: Option<Instant>,
    ) -> SlaveResult<()> {
        let garbled = |name: &str, m: String| {
            SlaveError::new(
                name,
                function,
                "protocol",
                format!("its worker process sent a garbled reply: {m}"),
            )
        };
        loop {
            if let Err(why) = self.read_exact(4, deadline) {
                return Err(self.lost(function, time, why));
            }
            let len =
                u32::from_le_bytes([self.reply[0], self.reply[1], self.reply[2], self.reply[3]])
                    as usize;
            if let Err(why) = self.read_exact(len, deadline) {
                return Err(self.lost(function, time, why));
            }
            match self.reply.first() {
                Some(&REPLY_FRAME) => break,
                Some(&LOG_FRAME) => {
                    // A message the FMU logged during the call: to the sink, then
                    // the next frame (within the same deadline).
                    let mut r = In::new(&self.reply[1..]);
                    let record = (|| -> Result<LogRecord, String> {
                        let status = fmi2::Status::from_raw(libc::c_int::from(r.u8()?))
                            .unwrap_or(fmi2::Status::Error);
                        Ok(LogRecord {
                            instance: r.str()?.to_owned(),
                            status,
                            category: r.str()?.to_owned(),
                            message: r.str()?.to_owned(),
                        })
                    })()
                    .map_err(|m| garbled(&self.name, m))?;
                    (self.sink)(&record);
                }
                _ => return Err(garbled(&self.name, "an unknown frame".into())),
            }
        }
        self.status_at = 1;
        match self.reply.get(self.status_at) {
            Some(&OK) => Ok(()),
            Some(&FAILED) => {
                let mut r = In::new(&self.reply[self.status_at + 1..]);
                let e = get_error(&self.name, &mut r).map_err(|m| garbled(&self.name, m))?;
                Err(match (e.time, time) {
                    (None, Some(t)) => e.at(t),
                    _ => e,
                })
            }
            _ => Err(garbled(&self.name, "no status".into())),
        }
    }

    /// The error of a call whose reply never came; the worker is ended and reaped.
    fn lost(&mut self, function: &str, time: Option<f64>, why: Silence) -> SlaveError {
        let (status, message) = match why {
            Silence::TimedOut => {
                let _ = self.child.kill();
                let _ = self.child.wait();
                (
                    STATUS_TIMED_OUT,
                    format!(
                        "no answer within {} s (step_timeout): the FMU hangs; its worker process was stopped",
                        self.timeout.map_or(0.0, |t| t.as_secs_f64())
                    ),
                )
            }
            Silence::Ended | Silence::Io(_) => {
                let detail = match &why {
                    Silence::Io(e) => format!(" (the pipe: {e})"),
                    _ => String::new(),
                };
                let how = self.reap();
                (STATUS_CRASHED, format!("its worker process {how}{detail}"))
            }
        };
        let mut e = SlaveError::new(&self.name, function, status, message);
        if let Some(t) = time {
            e = e.at(t);
        }
        self.to = None;
        self.gone = Some(e.clone());
        e
    }

    /// Waits (at most a second) for the ended worker; how it ended.
    fn reap(&mut self) -> String {
        let until = Instant::now() + Duration::from_secs(1);
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return describe_exit(status),
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(2)),
                Ok(None) => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    return "closed its pipe and did not end; it was stopped".into();
                }
                Err(e) => return format!("could not be waited for: {e}"),
            }
        }
    }

    fn simple(&mut self, op: u8, function: &str, time: Option<f64>) -> SlaveResult<()> {
        self.out.start(op);
        self.call(function, time)
    }

    /// The reply's payload, after its status.
    fn reply_reader(&self) -> In<'_> {
        In::new(&self.reply[self.status_at + 1..])
    }

    fn garbled(&self, function: &str, m: String) -> SlaveError {
        SlaveError::new(
            &self.name,
            function,
            "protocol",
            format!("its worker process sent a garbled reply: {m}"),
        )
    }
}

impl Drop for IsolatedSlave {
    /// Closes the pipe: the worker frees the instance and ends (stopped after a
    /// second if it does not).
    fn drop(&mut self) {
        self.to = None;
        if self.gone.is_none() {
            let _ = self.reap();
        }
    }
}

impl Slave for IsolatedSlave {
    fn name(&self) -> &str {
        &self.name
    }
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult<()> {
        self.out.start(op::SETUP);
        self.out.f64(start);
        self.out
            .u8(u8::from(stop.is_some()) | (u8::from(tolerance.is_some()) << 1));
        self.out.f64(stop.unwrap_or(0.0));
        self.out.f64(tolerance.unwrap_or(0.0));
        self.call("fmi2SetupExperiment", Some(start))
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        self.simple(op::ENTER_INIT, "fmi2EnterInitializationMode", None)
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        self.simple(op::EXIT_INIT, "fmi2ExitInitializationMode", None)
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        const F: &str = "fmi2GetReal";
        self.out.start(op::GET_REAL);
        self.out.vrs(vrs);
        self.call(F, None)?;
        let mut r = self.reply_reader();
        for o in out.iter_mut().take(vrs.len()) {
            *o = r.f64().map_err(|m| self.garbled(F, m))?;
        }
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        self.out.start(op::SET_REAL);
        self.out.vrs(vrs);
        for &v in values.iter().take(vrs.len()) {
            self.out.f64(v);
        }
        self.call("fmi2SetReal", None)
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
        const F: &str = "fmi2GetInteger";
        self.out.start(op::GET_INTEGER);
        self.out.vrs(vrs);
        self.call(F, None)?;
        let mut r = self.reply_reader();
        for o in out.iter_mut().take(vrs.len()) {
            *o = r.u32().map_err(|m| self.garbled(F, m))? as i32;
        }
        Ok(())
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
        self.out.start(op::SET_INTEGER);
        self.out.vrs(vrs);
        for &v in values.iter().take(vrs.len()) {
            self.out.u32(v as u32);
        }
        self.call("fmi2SetInteger", None)
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
        const F: &str = "fmi2GetBoolean";
        self.out.start(op::GET_BOOLEAN);
        self.out.vrs(vrs);
        self.call(F, None)?;
        let mut r = self.reply_reader();
        for o in out.iter_mut().take(vrs.len()) {
            *o = r.u8().map_err(|m| self.garbled(F, m))? != 0;
        }
        Ok(())
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
        self.out.start(op::SET_BOOLEAN);
        self.out.vrs(vrs);
        for &v in values.iter().take(vrs.len()) {
            self.out.u8(u8::from(v));
        }
        self.call("fmi2SetBoolean", None)
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()> {
        self.out.start(op::SET_STRING);
        self.out.vrs(vrs);
        for v in values.iter().take(vrs.len()) {
            self.out.str(v);
        }
        self.call("fmi2SetString", None)
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> SlaveResult<()> {
        const F: &str = "fmi2GetString";
        self.out.start(op::GET_STRING);
        self.out.vrs(vrs);
        self.call(F, None)?;
        let reply = std::mem::take(&mut self.reply);
        let mut r = In::new(&reply[self.status_at + 1..]);
        let mut result = Ok(());
        for o in out.iter_mut().take(vrs.len()) {
            match r.str() {
                Ok(s) => {
                    o.clear();
                    o.push_str(s);
                }
                Err(m) => {
                    result = Err(self.garbled(F, m));
                    break;
                }
            }
        }
        self.reply = reply;
        result
    }
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome> {
        const F: &str = "fmi2DoStep";
        self.out.start(op::DO_STEP);
        self.out.f64(time);
        self.out.f64(step);
        self.call(F, Some(time))?;
        let mut r = self.reply_reader();
        let decoded = (|| -> Result<StepOutcome, String> {
            Ok(match r.u8()? {
                0 => StepOutcome::Complete,
                _ => StepOutcome::Discarded {
                    reached: r.f64()?,
                    terminate: r.u8()? != 0,
                },
            })
        })();
        decoded.map_err(|m| self.garbled(F, m).at(time))
    }
    fn can_save_state(&self) -> bool {
        self.can_save
    }
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
        const F: &str = "fmi2GetFMUstate";
        self.out.start(op::SAVE_STATE);
        match into {
            Some(id) => {
                self.out.u8(1);
                self.out.u32(id.0 as u32);
            }
            None => {
                self.out.u8(0);
                self.out.u32(0);
            }
        }
        self.call(F, None)?;
        let id = self.reply_reader().u32().map_err(|m| self.garbled(F, m))?;
        Ok(StateId(id as usize))
    }
    fn restore_state(&mut self, state: StateId) -> SlaveResult<()> {
        self.out.start(op::RESTORE_STATE);
        self.out.u32(state.0 as u32);
        self.call("fmi2SetFMUstate", None)
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        self.simple(op::TERMINATE, "fmi2Terminate", None)
    }
}

/// Asks the kernel to end this process (SIGKILL) when the thread that started it
/// ends (Linux's PR_SET_PDEATHSIG). `expected`: the parent's process id as the
/// parent gave it; false when this process's parent is another already (the
/// parent died before the request: this is an orphan, and should end).
pub fn die_with_parent(expected: Option<&str>) -> bool {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number; it only asks the
    // kernel to send it when the parent ends.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
    }
    // SAFETY: getppid takes no arguments and cannot fail.
    let parent = unsafe { libc::getppid() };
    expected.is_none_or(|pid| pid.trim().parse::<libc::pid_t>().ok() == Some(parent))
}

/// The environment variable that makes a `cosim` process end with its parent:
/// the parent's process id ([`die_with_parent`]); sweeps set it for their runs.
pub const DIE_WITH_PARENT_ENV: &str = "COSIM_DIE_WITH_PARENT";

/// `cosim fmu-worker <fmu folder> <cache folder> <instance> <logging 0|1>`: the
/// worker process. Instantiates the FMU, says so, then answers requests on
/// standard input until it closes; frees the instance and returns the exit code.
/// FMU output to standard output goes to standard error (the replies have a pipe
/// of their own).
pub fn worker_main(args: &[String]) -> i32 {
    let [dir, cache, name, logging] = args else {
        eprintln!(
            "cosim {WORKER_COMMAND}: expected <fmu folder> <cache folder> <instance> <logging 0|1> (cosim starts it for isolation = \"process\")"
        );
        return 2;
    };
    // An FMU hung in a call would otherwise outlive the master.
    if !die_with_parent(std::env::var(MASTER_PID_ENV).ok().as_deref()) {
        return 1;
    }
    // SAFETY: dup and dup2 on the standard descriptors, which are open: the
    // replies keep a copy of standard output, and standard output becomes standard
    // error, so an FMU's printf cannot garble a reply.
    let reply_fd = unsafe {
        let fd = libc::dup(1);
        if fd < 0 || libc::dup2(2, 1) < 0 {
            eprintln!(
                "cosim {WORKER_COMMAND}: cannot set up its pipes: {}",
                std::io::Error::last_os_error()
            );
            return 2;
        }
        fd
    };
    // SAFETY: `reply_fd` was just made by dup and is owned by nothing else.
    let file = unsafe { std::fs::File::from_raw_fd(reply_fd) };
    // Replies and the FMU's log records share the pipe: a record goes out as it is
    // logged (from inside the call), a reply when the call returns.
    let replies = std::sync::Arc::new(std::sync::Mutex::new(std::io::BufWriter::new(file)));
    let send = |out: &mut Out| -> std::io::Result<()> {
        let mut w = replies.lock().unwrap_or_else(|p| p.into_inner());
        w.write_all(out.frame()).and_then(|()| w.flush())
    };
    let to_master = replies.clone();
    let sink: LogSink = std::sync::Arc::new(move |r: &LogRecord| {
        let mut frame = Out(Vec::with_capacity(64 + r.message.len()));
        frame.start(LOG_FRAME);
        frame.u8(r.status as u8);
        frame.str(&r.instance);
        frame.str(&r.category);
        frame.str(&r.message);
        let mut w = to_master.lock().unwrap_or_else(|p| p.into_inner());
        // A master that is gone hears nothing; the next reply says so.
        let _ = w.write_all(frame.frame()).and_then(|()| w.flush());
    });
    let mut requests = std::io::BufReader::new(std::io::stdin().lock());
    let mut out = Out(Vec::with_capacity(256));

    let slave = instantiate(Path::new(dir), Path::new(cache), name, logging == "1", sink);
    out.start(REPLY_FRAME);
    let mut slave = match slave {
        Ok(s) => {
            out.u8(OK);
            if send(&mut out).is_err() {
                return 1;
            }
            s
        }
        Err(e) => {
            put_error(&mut out, &e);
            let _ = send(&mut out);
            return 1;
        }
    };
    let mut frame = Vec::new();
    let mut vrs = Vec::new();
    let mut reals = Vec::new();
    let mut ints = Vec::new();
    let mut bools = Vec::new();
    let mut strings: Vec<String> = Vec::new();
    let mut answer = Out(Vec::with_capacity(256));
    loop {
        let mut len = [0u8; 4];
        if requests.read_exact(&mut len).is_err() {
            break; // the master closed the pipe: the end
        }
        frame.resize(u32::from_le_bytes(len) as usize, 0);
        if requests.read_exact(&mut frame).is_err() {
            break;
        }
        let mut r = In::new(&frame);
        answer.0.clear();
        let served = serve(
            &mut slave,
            &mut r,
            &mut answer,
            &mut vrs,
            (&mut reals, &mut ints, &mut bools, &mut strings),
        );
        if let Err(m) = served {
            answer.0.clear();
            put_error(
                &mut answer,
                &SlaveError::new(
                    name,
                    "request",
                    "protocol",
                    format!("a garbled request: {m}"),
                ),
            );
        }
        out.start(REPLY_FRAME);
        out.0.extend_from_slice(&answer.0);
        if send(&mut out).is_err() {
            break;
        }
    }
    drop(slave); // fmi2FreeInstance
    0
}

fn instantiate(
    dir: &Path,
    cache: &Path,
    name: &str,
    logging_on: bool,
    sink: LogSink,
) -> SlaveResult<FmuSlave> {
    let fmu = fmu::load(dir, cache)
        .map_err(|e| SlaveError::new(name, "fmi2Instantiate", "not loaded", e.to_string()))?;
    let can_save = fmu
        .description
        .co_simulation
        .as_ref()
        .is_some_and(|c| c.can_get_and_set_fmu_state);
    let instance = Fmi2Instance::instantiate(
        fmu.binary.clone(),
        name,
        &fmu.description.guid,
        Some(&fmu.resources_dir()),
        logging_on,
        sink,
    )
    .map_err(|e| SlaveError::new(name, e.function, &e.status.to_string(), e.message))?;
    Ok(FmuSlave::new(instance, can_save))
}

type Buffers<'b> = (
    &'b mut Vec<f64>,
    &'b mut Vec<i32>,
    &'b mut Vec<bool>,
    &'b mut Vec<String>,
);

/// Answers one request into `out` (its status, then what it returns); a garbled
/// request is an `Err`.
fn serve(
    slave: &mut FmuSlave,
    r: &mut In<'_>,
    out: &mut Out,
    vrs: &mut Vec<u32>,
    (reals, ints, bools, strings): Buffers<'_>,
) -> Result<(), String> {
    let answer = |out: &mut Out, result: SlaveResult<()>| match result {
        Ok(()) => out.u8(OK),
        Err(e) => put_error(out, &e),
    };
    match r.u8()? {
        op::SETUP => {
            let start = r.f64()?;
            let flags = r.u8()?;
            let stop = r.f64()?;
            let tolerance = r.f64()?;
            let result = slave.setup_experiment(
                start,
                (flags & 1 != 0).then_some(stop),
                (flags & 2 != 0).then_some(tolerance),
            );
            answer(out, result);
        }
        op::ENTER_INIT => answer(out, slave.enter_initialization_mode()),
        op::EXIT_INIT => answer(out, slave.exit_initialization_mode()),
        op::TERMINATE => answer(out, slave.terminate()),
        op::GET_REAL => {
            r.vrs(vrs)?;
            reals.resize(vrs.len(), 0.0);
            match slave.get_real(vrs, reals) {
                Ok(()) => {
                    out.u8(OK);
                    reals.iter().for_each(|&v| out.f64(v));
                }
                Err(e) => put_error(out, &e),
            }
        }
        op::SET_REAL => {
            r.vrs(vrs)?;
            reals.clear();
            for _ in 0..vrs.len() {
                reals.push(r.f64()?);
            }
            answer(out, slave.set_real(vrs, reals));
        }
        op::GET_INTEGER => {
            r.vrs(vrs)?;
            ints.resize(vrs.len(), 0);
            match slave.get_integer(vrs, ints) {
                Ok(()) => {
                    out.u8(OK);
                    ints.iter().for_each(|&v| out.u32(v as u32));
                }
                Err(e) => put_error(out, &e),
            }
        }
        op::SET_INTEGER => {
            r.vrs(vrs)?;
            ints.clear();
            for _ in 0..vrs.len() {
                ints.push(r.u32()? as i32);
            }
            answer(out, slave.set_integer(vrs, ints));
        }
        op::GET_BOOLEAN => {
            r.vrs(vrs)?;
            bools.resize(vrs.len(), false);
            match slave.get_boolean(vrs, bools) {
                Ok(()) => {
                    out.u8(OK);
                    bools.iter().for_each(|&v| out.u8(u8::from(v)));
                }
                Err(e) => put_error(out, &e),
            }
        }
        op::SET_BOOLEAN => {
            r.vrs(vrs)?;
            bools.clear();
            for _ in 0..vrs.len() {
                bools.push(r.u8()? != 0);
            }
            answer(out, slave.set_boolean(vrs, bools));
        }
        op::SET_STRING => {
            r.vrs(vrs)?;
            let mut values = Vec::with_capacity(vrs.len());
            for _ in 0..vrs.len() {
                values.push(r.str()?);
            }
            answer(out, slave.set_string(vrs, &values));
        }
        op::GET_STRING => {
            r.vrs(vrs)?;
            strings.resize(vrs.len(), String::new());
            match slave.get_string(vrs, strings) {
                Ok(()) => {
                    out.u8(OK);
                    strings.iter().for_each(|s| out.str(s));
                }
                Err(e) => put_error(out, &e),
            }
        }
        op::DO_STEP => {
            let time = r.f64()?;
            let step = r.f64()?;
            match slave.do_step(time, step) {
                Ok(StepOutcome::Complete) => {
                    out.u8(OK);
                    out.u8(0);
                }
                Ok(StepOutcome::Discarded { reached, terminate }) => {
                    out.u8(OK);
                    out.u8(1);
                    out.f64(reached);
                    out.u8(u8::from(terminate));
                }
                Err(e) => put_error(out, &e),
            }
        }
        op::SAVE_STATE => {
            let has = r.u8()? != 0;
            let id = r.u32()? as usize;
            match slave.save_state(has.then_some(StateId(id))) {
                Ok(StateId(id)) => {
                    out.u8(OK);
                    out.u32(id as u32);
                }
                Err(e) => put_error(out, &e),
            }
        }
        op::RESTORE_STATE => {
            let id = r.u32()? as usize;
            answer(out, slave.restore_state(StateId(id)));
        }
        other => return Err(format!("unknown request {other}")),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_cross_the_wire_unchanged() {
        let mut out = Out(Vec::new());
        out.start(op::SET_REAL);
        out.vrs(&[3, 7]);
        out.f64(-0.0);
        out.f64(f64::MAX);
        out.str("é\0x");
        let frame = out.frame().to_vec();
        assert_eq!(
            u32::from_le_bytes([frame[0], frame[1], frame[2], frame[3]]) as usize,
            frame.len() - 4
        );
        let mut r = In::new(&frame[4..]);
        assert_eq!(r.u8().unwrap(), op::SET_REAL);
        let mut vrs = Vec::new();
        r.vrs(&mut vrs).unwrap();
        assert_eq!(vrs, [3, 7]);
        assert_eq!(r.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(r.f64().unwrap(), f64::MAX);
        assert_eq!(r.str().unwrap(), "é\0x");
        assert_eq!(
            r.u8().unwrap_err(),
            format!(
                "a message ended after {} of {} bytes",
                frame.len() - 4,
                frame.len() - 3
            )
        );
    }

    #[test]
    fn an_error_crosses_with_its_time() {
        let e = SlaveError::new("m", "fmi2DoStep", "fmi2Error", "bad").at(0.25);
        let mut out = Out(Vec::new());
        out.0.clear();
        put_error(&mut out, &e);
        let mut r = In::new(&out.0);
        assert_eq!(r.u8().unwrap(), FAILED);
        assert_eq!(get_error("m", &mut r).unwrap(), e);
    }

    #[test]
    fn exits_are_described() {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(
            describe_exit(ExitStatus::from_raw(libc::SIGSEGV)),
            "was killed by SIGSEGV (a segmentation fault)"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(libc::SIGKILL)),
            "was killed by SIGKILL"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(3 << 8)),
            "ended with exit code 3 (the FMU called exit()?)"
        );
    }

    #[test]
    fn a_linked_model_cannot_be_isolated() {
        use crate::experiment::{Experiment, InstanceSpec, Isolation};
        let exp = Experiment::new(0.0, 0.01, 1e-3).instance(
            "ground",
            InstanceSpec::fmu(crate::model::linked::<substrate::Substrate>())
                .isolation(Isolation::Process),
        );
        let e = crate::Setup::new(&exp, &crate::SessionOptions::default())
            .err()
            .expect("refused");
        assert!(
            e.to_string().contains(
                "isolation = \"process\": 'ground' is a model linked into this program, not an FMU"
            ),
            "{e}"
        );
    }
}
