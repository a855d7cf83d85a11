//! The live side: a slave wrapper that records what a hardware instance returned.

use std::io::Write;
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use super::{FIXED, Identity, MAGIC, VERSION, Variables, quoted};
use crate::observer::CsvRows;
use crate::slave::{Slave, SlaveResult, StateId, StepOutcome};
use crate::system::PortType;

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

/// What a [`Recorded`] slave has recorded: buffers allocated before the run.
#[derive(Debug)]
pub struct RecordingLog {
    identity: Identity,
    variables: Variables,
    capacity: usize,
    /// Outputs then inputs after initialization, and the exitInitializationMode call.
    init: Option<(Vec<f64>, Instant, Instant)>,
    t: Vec<f64>,
    h: Vec<f64>,
    began: Vec<Instant>,
    ended: Vec<Instant>,
    values: Vec<f64>,
    dropped: u64,
}

/// Shared between the [`Recorded`] slave in the system and whoever writes the file.
#[derive(Debug, Clone)]
pub struct RecordingHandle(Arc<Mutex<RecordingLog>>);

impl RecordingHandle {
    fn lock(&self) -> MutexGuard<'_, RecordingLog> {
        // A panic elsewhere while holding the lock leaves the data as it was.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The instance recorded.
    pub fn instance(&self) -> String {
        self.lock().identity.instance.clone()
    }

    /// Steps recorded (kept).
    pub fn steps(&self) -> usize {
        self.lock().t.len()
    }

    /// Steps that did not fit in the buffer.
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }

    /// Writes the recording (through `path.tmp` and a rename: a file that exists is
    /// complete and readable). Wall times are written as ns since `epoch` (the run's
    /// start, [`crate::execution::RunSummary::started`]); `completed` says whether
    /// the run completed.
    pub fn write(&self, path: &Path, epoch: Instant, completed: bool) -> std::io::Result<()> {
        let log = self.lock();
        let ns = |t: Instant| -> i128 {
            if t >= epoch {
                (t - epoch).as_nanos() as i128
            } else {
                -((epoch - t).as_nanos() as i128)
            }
        };
        let vars = &log.variables;
        crate::telemetry::write_atomically(path, |w| {
            write!(
                w,
                "{MAGIC} version={VERSION} experiment={} instance={} guid={} start={:?} steps={} run={}",
                quoted(&log.identity.experiment),
                quoted(&log.identity.instance),
                quoted(&log.identity.guid),
                log.identity.start,
                log.t.len(),
                quoted(if completed { "completed" } else { "failed" }),
            )?;
            if log.dropped > 0 {
                write!(w, " truncated={}", log.dropped)?;
            }
            writeln!(w)?;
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
            let kinds: Vec<PortType> = vars
                .outputs
                .iter()
                .chain(&vars.inputs)
                .map(|v| v.kind)
                .collect();
            let values = |rows: &mut CsvRows<&mut dyn Write>, row: &[f64]| -> std::io::Result<()> {
                for (&x, kind) in row.iter().zip(&kinds) {
                    match kind {
                        PortType::Real => rows.real(x)?,
                        // (A recording holds no String variable: Variables::of.)
                        PortType::Integer | PortType::Boolean | PortType::String => {
                            rows.integer(x as i128)?
                        }
                    }
                }
                rows.end()
            };
            let width = kinds.len();
            let (init, a, b) = match &log.init {
                Some((row, a, b)) => (row.clone(), ns(*a), ns(*b)),
                // Not initialized: the start values as they were.
                None => (
                    vars.outputs
                        .iter()
                        .chain(&vars.inputs)
                        .map(|v| v.start)
                        .collect(),
                    0,
                    0,
                ),
            };
            rows.text("init")?;
            rows.real(log.identity.start)?;
            rows.real(0.0)?;
            rows.integer(a)?;
            rows.integer(b)?;
            values(&mut rows, &init)?;
            for k in 0..log.t.len() {
                rows.integer(k as i128)?;
                rows.real(log.t[k])?;
                rows.real(log.h[k])?;
                rows.integer(ns(log.began[k]))?;
                rows.integer(ns(log.ended[k]))?;
                values(&mut rows, &log.values[k * width..(k + 1) * width])?;
            }
            rows.flush()
        })
    }
}

/// A hardware instance, recorded: every call goes to the instance; after each
/// `doStep` its outputs and the inputs it was given are appended to the log. Nothing
/// is allocated per step: the log's buffers hold `capacity` steps (beyond that,
/// steps are counted as dropped and a warning is given once).
pub struct Recorded {
    inner: Box<dyn Slave>,
    log: RecordingHandle,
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
    warned: bool,
}

impl Recorded {
    /// Records `inner`'s `variables` for up to `capacity` steps.
    pub fn new(
        inner: Box<dyn Slave>,
        identity: Identity,
        variables: Variables,
        capacity: usize,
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
        let log = RecordingHandle(Arc::new(Mutex::new(RecordingLog {
            identity,
            capacity,
            init: None,
            t: Vec::with_capacity(capacity),
            h: Vec::with_capacity(capacity),
            began: Vec::with_capacity(capacity),
            ended: Vec::with_capacity(capacity),
            values: Vec::with_capacity(capacity.saturating_mul(width)),
            dropped: 0,
            variables,
        })));
        let recorded = Recorded {
            inner,
            log: log.clone(),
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
            warned: false,
        };
        (recorded, log)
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
        self.log.lock().init = Some((self.row.clone(), began, ended));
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
        let mut log = self.log.lock();
        if log.t.len() < log.capacity {
            log.t.push(time);
            log.h.push(step);
            log.began.push(began);
            log.ended.push(ended);
            log.values.extend_from_slice(&self.row);
        } else {
            log.dropped += 1;
            if !self.warned {
                self.warned = true;
                tracing::warn!(
                    "recording of '{}': its buffer holds {} steps; later steps are not recorded (the recording will be shorter than the run)",
                    log.identity.instance,
                    log.capacity
                );
            }
        }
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
