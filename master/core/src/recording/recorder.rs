//! The live side: a slave wrapper that records what a hardware instance returned:
//! its rows spilled to disk while the run goes, formatted into the file after it.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::time::Instant;

use super::{FIXED, Identity, MAGIC, VERSION, Variables, quoted};
use crate::observer::CsvRows;
use crate::slave::{Slave, SlaveResult, StateId, StepOutcome};
use crate::spool::{Joiner, Pusher, Sink, Spool};
use crate::system::PortType;
use crate::telemetry::{RAW_POLL, RawFile, partial_path};

/// Value references of one type and where their values go in a row.
#[derive(Debug, Default)]
struct Typed {
    vrs: Vec<u32>,
    columns: Vec<usize>,
    /// `(vr, k)` sorted by vr: `vrs[k]` (the place in the scratch of its last read).
    sorted: Vec<(u32, usize)>,
}

impl Typed {
    fn push(&mut self, vr: u32, column: usize) {
        self.sorted.push((vr, self.vrs.len()));
        self.vrs.push(vr);
        self.columns.push(column);
    }

    /// `vrs`' values from the last read (`scratch`), if every one was read.
    fn cached<T: Copy>(&self, scratch: &[T], vrs: &[u32], out: &mut [T]) -> bool {
        if vrs.len() != out.len() {
            return false;
        }
        for (&vr, o) in vrs.iter().zip(out.iter_mut()) {
            match self.sorted.binary_search_by_key(&vr, |&(v, _)| v) {
                Ok(i) => *o = scratch[self.sorted[i].1],
                Err(_) => return false,
            }
        }
        true
    }
}

/// A sorted `(vr, column)` table of one type's inputs.
type InputIndex = Vec<(u32, usize)>;

/// Values of a row in the ring before the outputs and inputs: the step (-1: the
/// initialization), t, h, and the call's wall start and end (ns since the
/// recording's base instant).
const RING_FIXED: usize = 5;

/// What the [`Recorded`] slave and its handle share.
struct Shared {
    identity: Identity,
    variables: Variables,
    /// The instant the ring's wall times count from.
    base: Instant,
    /// The run's start (the file's wall-time origin), once it started.
    epoch: OnceLock<Instant>,
    /// Set when the slave went through exitInitializationMode: a file named after
    /// that would miss the initialization and every step before.
    initialized: AtomicBool,
    /// Rows the ring holds.
    ring_rows: usize,
    /// The loop's end of the spool, until the slave takes it (at
    /// exitInitializationMode, before any step).
    pusher: Mutex<Option<Pusher>>,
    /// The file's end of it, and what it did.
    state: Mutex<State>,
    /// Times the loop found the ring full and waited (stored when it changes).
    waits: AtomicU64,
}

impl Shared {
    /// See [`RecordingHandle::finish`].
    fn finish(&self, completed: bool) -> std::io::Result<Option<PathBuf>> {
        let mut state = lock(&self.state);
        let Some(mut joiner) = state.joiner.take() else {
            return Ok(state.written.clone());
        };
        // The slave's end, if it never took it: a run that never initialized.
        lock(&self.pusher).take();
        let Some(sink) = joiner.finish() else {
            return Err(std::io::Error::other(format!(
                "the recording writer of '{}' panicked",
                self.identity.instance
            )));
        };
        // Nothing for a run that never started (the rows spilled are removed). A
        // spill's error is the formatting's (RawFile::rows).
        let (Some(epoch), Some(path)) = (self.epoch.get(), state.path.clone()) else {
            return Ok(None);
        };
        state.steps = sink.steps;
        state.written = Some(self.format(sink.raw, *epoch, &path, sink.steps, completed)?);
        Ok(state.written.clone())
    }

    /// The rows spilled, formatted into the recording file (through `path.tmp`).
    fn format(
        &self,
        raw: RawFile,
        epoch: Instant,
        path: &Path,
        steps: u64,
        completed: bool,
    ) -> std::io::Result<PathBuf> {
        let id = &self.identity;
        let vars = &self.variables;
        let first = format!(
            "{MAGIC} version={VERSION} experiment={} instance={} guid={} start={:?} steps={steps} run={}\n",
            quoted(&id.experiment),
            quoted(&id.instance),
            quoted(&id.guid),
            id.start,
            quoted(if completed { "completed" } else { "failed" }),
        );
        let kinds: Vec<PortType> = vars
            .outputs
            .iter()
            .chain(&vars.inputs)
            .map(|v| v.kind)
            .collect();
        // ns since the epoch = ns since the base + (base - epoch).
        let shift: i128 = if self.base >= epoch {
            (self.base - epoch).as_nanos() as i128
        } else {
            -((epoch - self.base).as_nanos() as i128)
        };
        let mut rows_in = raw.rows()?;
        crate::telemetry::write_atomically(path, |w| {
            w.write_all(first.as_bytes())?;
            let mut rows = CsvRows::new(w);
            for h in FIXED {
                rows.text(h)?;
            }
            for v in &vars.outputs {
                rows.text(&format!("output:{}", v.name))?;
            }
            for v in &vars.inputs {
                rows.text(&format!("input:{}", v.name))?;
            }
            rows.end()?;
            let mut row = vec![0.0; RING_FIXED + kinds.len()];
            while rows_in.next_into(&mut row)? {
                if row[0] < 0.0 {
                    rows.text("init")?;
                } else {
                    rows.integer(row[0] as i128)?;
                }
                rows.real(row[1])?;
                rows.real(row[2])?;
                rows.integer(row[3] as i128 + shift)?;
                rows.integer(row[4] as i128 + shift)?;
                for (&x, kind) in row[RING_FIXED..].iter().zip(&kinds) {
                    match kind {
                        PortType::Real => rows.real(x)?,
                        // (A recording holds no String variable: Variables::of.)
                        PortType::Integer | PortType::Boolean | PortType::String => {
                            rows.integer(x as i128)?
                        }
                    }
                }
                rows.end()?;
            }
            rows.flush()
        })?;
        Ok(path.to_owned())
    }
}

impl Drop for Shared {
    /// A recording never finished (the session dropped without
    /// [`crate::Session::write_run_files`], or a panic) is finished as a failed run:
    /// the steps taken are kept.
    fn drop(&mut self) {
        // (The lock is let go before finish takes it again.)
        let unfinished = lock(&self.state).joiner.is_some();
        if unfinished && let Err(e) = self.finish(false) {
            tracing::warn!("the recording of '{}': {e}", self.identity.instance);
        }
    }
}

#[derive(Default)]
struct State {
    joiner: Option<Joiner<RecordingSink>>,
    path: Option<PathBuf>,
    steps: u64,
    written: Option<PathBuf>,
}

/// Shared between the [`Recorded`] slave in the system and whoever names its file
/// ([`RecordingHandle::stream_to`]), sets its time origin and finishes it. The loop
/// never takes its locks.
#[derive(Clone)]
pub struct RecordingHandle(Arc<Shared>);

impl std::fmt::Debug for RecordingHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("RecordingHandle")
            .field(&self.0.identity.instance)
            .finish()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic elsewhere while holding the lock leaves the data as it was.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl RecordingHandle {
    /// The instance recorded.
    pub fn instance(&self) -> String {
        self.0.identity.instance.clone()
    }

    /// Before the run (before initialization): the recording goes to `path`. Its
    /// rows are spilled to `path.partial` (created now) as the run goes and
    /// formatted into `path` by [`RecordingHandle::finish`]. Without it nothing is
    /// recorded.
    pub fn stream_to(&self, path: &Path) -> std::io::Result<()> {
        let mut state = lock(&self.0.state);
        if self.0.initialized.load(Ordering::Acquire) {
            return Err(std::io::Error::other(format!(
                "the recording of '{}' is named after its instance was initialized: name it before",
                self.0.identity.instance
            )));
        }
        if state.joiner.is_some() {
            return Err(std::io::Error::other(format!(
                "the recording of '{}' already has its file",
                self.0.identity.instance
            )));
        }
        let width = RING_FIXED + self.0.variables.width();
        let sink = RecordingSink {
            raw: RawFile::create(&partial_path(path), width)?,
            steps: 0,
        };
        let most = (32 << 20) / (8 * width);
        let (pusher, joiner) = Spool::start(
            sink,
            width,
            self.0.ring_rows.min(most),
            "cosim-recording",
            "recording writer",
        )?
        .split();
        *lock(&self.0.pusher) = Some(pusher);
        state.joiner = Some(joiner);
        state.path = Some(path.to_owned());
        Ok(())
    }

    /// The run's start: the origin of the file's wall times.
    pub fn started(&self, epoch: Instant) {
        let _ = self.0.epoch.set(epoch);
    }

    /// After the run: the writer takes the rest, and the rows are formatted into
    /// the file, whose first line says how many steps it has and whether the run
    /// `completed` (through `path.tmp` and a rename). Returns it (`None` when
    /// it was never named, or the run never started: nothing is left then).
    pub fn finish(&self, completed: bool) -> std::io::Result<Option<PathBuf>> {
        self.0.finish(completed)
    }

    /// Times the loop found the recording's ring full and waited for the writer.
    pub fn waits(&self) -> u64 {
        self.0.waits.load(Ordering::Relaxed)
    }

    /// Steps written (after [`RecordingHandle::finish`]).
    pub fn steps(&self) -> u64 {
        lock(&self.0.state).steps
    }
}

/// The recording writer's sink: every row spilled, as it is, to the raw file. It
/// never fails: a spill's error waits in the [`RawFile`] for
/// [`RecordingHandle::finish`].
struct RecordingSink {
    raw: RawFile,
    /// Step rows (not the initialization's).
    steps: u64,
}

impl Sink for RecordingSink {
    type Output = RecordingSink;

    fn row(&mut self, row: &[f64]) -> std::io::Result<()> {
        if row[0] >= 0.0 {
            self.steps += 1;
        }
        self.raw.push(row);
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.raw.flush();
        Ok(())
    }

    fn finish(self, _: std::io::Result<()>) -> RecordingSink {
        self
    }

    fn poll(&self) -> std::time::Duration {
        RAW_POLL
    }
}

/// A hardware instance, recorded: every call goes to the instance; after each
/// `doStep` its outputs and the inputs it was given are pushed, with the step's
/// `t`, `h` and the call's wall-clock start and end, into a ring allocated before
/// the run, which the recording writer thread spills to disk. Nothing is
/// allocated, locked or written per step; nothing is dropped (a full ring makes the
/// loop wait).
pub struct Recorded {
    inner: Box<dyn Slave>,
    shared: Arc<Shared>,
    pusher: Option<Pusher>,
    n_outputs: usize,
    out_real: Typed,
    out_int: Typed,
    out_bool: Typed,
    in_real: InputIndex,
    in_int: InputIndex,
    in_bool: InputIndex,
    real_scratch: Vec<f64>,
    int_scratch: Vec<i32>,
    bool_scratch: Vec<bool>,
    /// Outputs (as last read) then inputs (as last set).
    row: Vec<f64>,
    /// Whether the scratch buffers hold the outputs as they are now (read after the
    /// last step, nothing set since): the algorithm's, the sampler's and the
    /// telemetry's reads of them are then answered from there, so each output is
    /// read from the instance once per step.
    fresh: bool,
    steps: u64,
    /// The pusher's waits, as last stored in the shared count.
    waits: u64,
}

impl Recorded {
    /// Records `inner`'s `variables` through a ring of `ring_rows` rows (at most
    /// 32 MiB), once [`RecordingHandle::stream_to`] named the file.
    pub fn new(
        inner: Box<dyn Slave>,
        identity: Identity,
        variables: Variables,
        ring_rows: usize,
    ) -> (Recorded, RecordingHandle) {
        let width = variables.width();
        let n_outputs = variables.outputs.len();
        let (mut out_real, mut out_int, mut out_bool) =
            (Typed::default(), Typed::default(), Typed::default());
        for (c, v) in variables.outputs.iter().enumerate() {
            let t = match v.kind {
                PortType::Real => &mut out_real,
                PortType::Integer => &mut out_int,
                PortType::Boolean => &mut out_bool,
                PortType::String => continue, // never: Variables::of has none
            };
            t.push(v.vr, c);
        }
        for t in [&mut out_real, &mut out_int, &mut out_bool] {
            t.sorted.sort_unstable();
        }
        let (mut in_real, mut in_int, mut in_bool) = (Vec::new(), Vec::new(), Vec::new());
        let mut row = vec![0.0; width];
        for (j, v) in variables.inputs.iter().enumerate() {
            let c = n_outputs + j;
            row[c] = v.start;
            match v.kind {
                PortType::Real => in_real.push((v.vr, c)),
                PortType::Integer => in_int.push((v.vr, c)),
                PortType::Boolean => in_bool.push((v.vr, c)),
                PortType::String => {} // never: Variables::of has none
            }
        }
        for index in [&mut in_real, &mut in_int, &mut in_bool] {
            index.sort_unstable();
        }
        let shared = Arc::new(Shared {
            identity,
            variables,
            base: Instant::now(),
            epoch: OnceLock::new(),
            initialized: AtomicBool::new(false),
            ring_rows,
            pusher: Mutex::new(None),
            state: Mutex::new(State::default()),
            waits: AtomicU64::new(0),
        });
        let recorded = Recorded {
            inner,
            shared: shared.clone(),
            pusher: None,
            n_outputs,
            real_scratch: vec![0.0; out_real.vrs.len()],
            int_scratch: vec![0; out_int.vrs.len()],
            bool_scratch: vec![false; out_bool.vrs.len()],
            out_real,
            out_int,
            out_bool,
            in_real,
            in_int,
            in_bool,
            row,
            fresh: false,
            steps: 0,
            waits: 0,
        };
        (recorded, RecordingHandle(shared))
    }

    /// Reads every recorded output into the row.
    fn read_outputs(&mut self) -> SlaveResult<()> {
        self.fresh = false;
        if !self.out_real.vrs.is_empty() {
            self.inner
                .get_real(&self.out_real.vrs, &mut self.real_scratch)?;
            for (x, &c) in self.real_scratch.iter().zip(&self.out_real.columns) {
                self.row[c] = *x;
            }
        }
        if !self.out_int.vrs.is_empty() {
            self.inner
                .get_integer(&self.out_int.vrs, &mut self.int_scratch)?;
            for (x, &c) in self.int_scratch.iter().zip(&self.out_int.columns) {
                self.row[c] = f64::from(*x);
            }
        }
        if !self.out_bool.vrs.is_empty() {
            self.inner
                .get_boolean(&self.out_bool.vrs, &mut self.bool_scratch)?;
            for (x, &c) in self.bool_scratch.iter().zip(&self.out_bool.columns) {
                self.row[c] = *x as u8 as f64;
            }
        }
        debug_assert!(self.n_outputs <= self.row.len());
        self.fresh = true;
        Ok(())
    }

    /// The row and its step into the ring (when the recording has a file).
    fn push(&mut self, step: f64, t: f64, h: f64, began: Instant, ended: Instant) {
        let Some(pusher) = self.pusher.as_mut() else {
            return;
        };
        let base = self.shared.base;
        let ns = |i: Instant| i.saturating_duration_since(base).as_nanos() as f64;
        let fixed = [step, t, h, ns(began), ns(ended)];
        let row = &self.row;
        // The sink never fails: the push only waits while the ring is full.
        let _ = pusher.push_with(|a, b| {
            let values = fixed.iter().chain(row.iter());
            for (slot, x) in a.iter_mut().chain(b.iter_mut()).zip(values) {
                *slot = *x;
            }
        });
        if pusher.waits() != self.waits {
            self.waits = pusher.waits();
            self.shared.waits.store(self.waits, Ordering::Relaxed);
        }
    }
}

/// Notes values set to inputs in the row.
fn note_inputs(
    row: &mut [f64],
    index: &InputIndex,
    vrs: &[u32],
    values: impl Iterator<Item = f64>,
) {
    for (&vr, x) in vrs.iter().zip(values) {
        if let Ok(i) = index.binary_search_by_key(&vr, |&(v, _)| v) {
            row[index[i].1] = x;
        }
    }
}

impl Slave for Recorded {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult<()> {
        self.fresh = false;
        self.inner.setup_experiment(start, stop, tolerance)
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        self.fresh = false;
        self.inner.enter_initialization_mode()
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        let began = Instant::now();
        self.inner.exit_initialization_mode()?;
        let ended = Instant::now();
        self.read_outputs()?;
        // The ring's end, taken once, before the first step.
        self.shared.initialized.store(true, Ordering::Release);
        if self.pusher.is_none() {
            self.pusher = lock(&self.shared.pusher).take();
        }
        let start = self.shared.identity.start;
        self.push(-1.0, start, 0.0, began, ended);
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        if self.fresh && self.out_real.cached(&self.real_scratch, vrs, out) {
            return Ok(());
        }
        self.inner.get_real(vrs, out)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        self.fresh = false;
        self.inner.set_real(vrs, values)?;
        note_inputs(&mut self.row, &self.in_real, vrs, values.iter().copied());
        Ok(())
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
        if self.fresh && self.out_int.cached(&self.int_scratch, vrs, out) {
            return Ok(());
        }
        self.inner.get_integer(vrs, out)
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
        self.fresh = false;
        self.inner.set_integer(vrs, values)?;
        note_inputs(
            &mut self.row,
            &self.in_int,
            vrs,
            values.iter().map(|&x| f64::from(x)),
        );
        Ok(())
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
        if self.fresh && self.out_bool.cached(&self.bool_scratch, vrs, out) {
            return Ok(());
        }
        self.inner.get_boolean(vrs, out)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
        self.fresh = false;
        self.inner.set_boolean(vrs, values)?;
        note_inputs(
            &mut self.row,
            &self.in_bool,
            vrs,
            values.iter().map(|&x| x as u8 as f64),
        );
        Ok(())
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()> {
        self.fresh = false;
        self.inner.set_string(vrs, values)
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> SlaveResult<()> {
        self.inner.get_string(vrs, out)
    }
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome> {
        self.fresh = false;
        let began = Instant::now();
        let outcome = self.inner.do_step(time, step)?;
        let ended = Instant::now();
        self.read_outputs().map_err(|e| e.at(time))?;
        let k = self.steps as f64;
        self.steps += 1;
        self.push(k, time, step, began, ended);
        Ok(outcome)
    }
    /// Hardware cannot go back in time: a recorded instance cannot save its state.
    fn can_save_state(&self) -> bool {
        false
    }
    fn save_state(&mut self, _: Option<StateId>) -> SlaveResult<StateId> {
        Err(crate::slave::SlaveError::new(
            self.inner.name(),
            "fmi2GetFMUstate",
            "unsupported",
            "a hardware instance (hardware = true) cannot save its state: the hardware cannot be rolled back; use algorithm \"jacobi\" or \"gauss-seidel\"",
        ))
    }
    fn restore_state(&mut self, _: StateId) -> SlaveResult<()> {
        Err(crate::slave::SlaveError::new(
            self.inner.name(),
            "fmi2SetFMUstate",
            "unsupported",
            "a hardware instance (hardware = true) cannot restore a state",
        ))
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        self.fresh = false;
        self.inner.terminate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mock::MockSlave;
    use crate::recording::Variable;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A slave that counts the reads that reach it.
    struct Counting(MockSlave, Arc<AtomicUsize>);

    impl Slave for Counting {
        fn name(&self) -> &str {
            self.0.name()
        }
        fn setup_experiment(&mut self, a: f64, b: Option<f64>, c: Option<f64>) -> SlaveResult<()> {
            self.0.setup_experiment(a, b, c)
        }
        fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
            self.0.enter_initialization_mode()
        }
        fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
            self.0.exit_initialization_mode()
        }
        fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
            self.1.fetch_add(1, Ordering::Relaxed);
            self.0.get_real(vrs, out)
        }
        fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
            self.0.set_real(vrs, values)
        }
        fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
            self.0.get_integer(vrs, out)
        }
        fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
            self.0.set_integer(vrs, values)
        }
        fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
            self.0.get_boolean(vrs, out)
        }
        fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
            self.0.set_boolean(vrs, values)
        }
        fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()> {
            self.0.set_string(vrs, values)
        }
        fn do_step(&mut self, t: f64, h: f64) -> SlaveResult<StepOutcome> {
            self.0.do_step(t, h)
        }
        fn can_save_state(&self) -> bool {
            false
        }
        fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
            self.0.save_state(into)
        }
        fn restore_state(&mut self, s: StateId) -> SlaveResult<()> {
            self.0.restore_state(s)
        }
        fn terminate(&mut self) -> SlaveResult<()> {
            self.0.terminate()
        }
    }

    #[test]
    fn outputs_are_read_once_per_step_and_again_after_a_set() {
        // y0 = x + u (feedthrough: it changes when u is set), y1 = 2 x; x += 1 a step.
        let mock = MockSlave::new(
            "rig",
            1,
            2,
            vec![0.0],
            |x, _u, _t, _h| {
                x[0] += 1.0;
                StepOutcome::Complete
            },
            |x, u, y| {
                y[0] = x[0] + u[0];
                y[1] = 2.0 * x[0];
            },
        );
        let reads = Arc::new(AtomicUsize::new(0));
        let var = |name: &str, vr| Variable {
            name: name.into(),
            vr,
            kind: PortType::Real,
            start: 0.0,
        };
        let (y0, y1, u) = (MockSlave::output(1, 0), MockSlave::output(1, 1), 0);
        let variables = Variables {
            outputs: vec![var("y0", y0), var("y1", y1)],
            inputs: vec![var("u", u)],
        };
        let identity = Identity {
            experiment: "e".into(),
            instance: "rig".into(),
            guid: "g".into(),
            start: 0.0,
        };
        let (mut r, _log) = Recorded::new(
            Box::new(Counting(mock, reads.clone())),
            identity,
            variables,
            10,
        );
        r.exit_initialization_mode().unwrap();
        r.do_step(0.0, 0.1).unwrap();
        let after_step = reads.load(Ordering::Relaxed);
        let mut out = [0.0; 2];
        // In either order, one of them, or again: from the step's read.
        r.get_real(&[y1, y0], &mut out).unwrap();
        assert_eq!(out, [2.0, 1.0]);
        r.get_real(&[y0], &mut out[..1]).unwrap();
        assert_eq!(out[0], 1.0);
        assert_eq!(reads.load(Ordering::Relaxed), after_step, "read again");
        // An input is not a recorded output: it goes to the instance.
        r.get_real(&[u], &mut out[..1]).unwrap();
        assert_eq!(reads.load(Ordering::Relaxed), after_step + 1);
        // After a set, the feedthrough output is read anew.
        r.set_real(&[u], &[5.0]).unwrap();
        r.get_real(&[y0], &mut out[..1]).unwrap();
        assert_eq!(out[0], 6.0);
        assert_eq!(reads.load(Ordering::Relaxed), after_step + 2);
        // The next step reads once, and the recorded row holds its values.
        r.do_step(0.1, 0.1).unwrap();
        r.get_real(&[y0, y1], &mut out).unwrap();
        assert_eq!(out, [7.0, 4.0]);
        assert_eq!(reads.load(Ordering::Relaxed), after_step + 3);
    }
}
