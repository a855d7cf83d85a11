//! Persistent worker threads for stepping slaves in parallel (Jacobi).
//!
//! The threads are started once, before the run (so they never inherit a real-time
//! loop's CPU pin or scheduling class), and live as long as the algorithm. Each
//! step, every slave but the first is moved to its worker through a bounded channel
//! (a pointer move: nothing is allocated), stepped there while the calling thread
//! steps the first, and moved back; each slave always goes to the same worker.
//!
//! Waking a sleeping thread costs tens of microseconds on a virtual machine, so
//! both sides first poll for [`SPIN`] before they block: a worker waiting for its
//! next job (the master's exchange between two steps is shorter than that) and the
//! caller waiting for the workers' answers.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::slave::{Slave, SlaveError, SlaveResult, StateId, StepOutcome};

/// How long a side polls its channel before it blocks on it.
pub const SPIN: Duration = Duration::from_micros(50);

/// The next message: polled for up to [`SPIN`], then waited for. `None`: the
/// channel is closed.
fn receive<T>(rx: &Receiver<T>) -> Option<T> {
    let mut since: Option<Instant> = None;
    loop {
        match rx.try_recv() {
            Ok(m) => return Some(m),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) => {
                let start = *since.get_or_insert_with(Instant::now);
                if start.elapsed() >= SPIN {
                    return rx.recv().ok();
                }
                std::hint::spin_loop();
            }
        }
    }
}

/// A slave moved to a worker for one `do_step`.
struct Job {
    index: usize,
    slave: Box<dyn Slave>,
    t: f64,
    h: f64,
}

/// A worker's answer: the slave back, how its step went and how long it took.
struct Done {
    index: usize,
    slave: Box<dyn Slave>,
    result: SlaveResult<StepOutcome>,
    elapsed: Duration,
}

/// The threads and their channels.
pub struct Workers {
    jobs: Vec<SyncSender<Job>>,
    done: Receiver<Done>,
    handles: Vec<JoinHandle<()>>,
    /// Per slave: its step's result and time, collected in slave order.
    results: Vec<Option<(SlaveResult<StepOutcome>, Duration)>>,
}

impl Workers {
    /// Workers for `slaves` slaves: one thread per slave but the first (which the
    /// calling thread steps), at most `threads`.
    pub fn new(slaves: usize, threads: usize) -> std::io::Result<Workers> {
        let threads = threads.clamp(1, slaves.saturating_sub(1).max(1));
        let (done_tx, done) = sync_channel(slaves);
        let mut jobs = Vec::with_capacity(threads);
        let mut handles = Vec::with_capacity(threads);
        for k in 0..threads {
            let (tx, rx) = sync_channel::<Job>(slaves);
            let done_tx = done_tx.clone();
            let handle = std::thread::Builder::new()
                .name(format!("cosim-worker-{k}"))
                .spawn(move || work(rx, done_tx))?;
            jobs.push(tx);
            handles.push(handle);
        }
        Ok(Workers {
            jobs,
            done,
            handles,
            results: (0..slaves).map(|_| None).collect(),
        })
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.jobs.len()
    }

    /// Steps every slave from `t` by `h`: slave 0 on this thread, the others on the
    /// workers. Calls `timing(i, elapsed)` for each, in slave order, and returns
    /// each one's outcome in slave order (the slaves are all back when it returns).
    pub fn step_all(
        &mut self,
        slaves: &mut [Box<dyn Slave>],
        t: f64,
        h: f64,
        mut timing: impl FnMut(usize, Duration),
        mut outcome: impl FnMut(usize, SlaveResult<StepOutcome>) -> SlaveResult<()>,
    ) -> SlaveResult<()> {
        let mut sent = 0;
        for (index, slot) in slaves.iter_mut().enumerate().skip(1) {
            let slave = std::mem::replace(slot, Box::new(Vacant));
            let job = Job { index, slave, t, h };
            let worker = &self.jobs[(index - 1) % self.jobs.len()];
            match worker.send(job) {
                Ok(()) => sent += 1,
                Err(back) => {
                    // The worker is gone (it cannot be, short of a bug): step it here.
                    let Job { slave, .. } = back.0;
                    *slot = slave;
                    let start = Instant::now();
                    let r = slot.do_step(t, h);
                    self.results[index] = Some((r, start.elapsed()));
                }
            }
        }
        if let Some(first) = slaves.first_mut() {
            let start = Instant::now();
            let r = catch_unwind(AssertUnwindSafe(|| first.do_step(t, h)))
                .unwrap_or_else(|_| Err(panicked(first.name(), t)));
            self.results[0] = Some((r, start.elapsed()));
        }
        for _ in 0..sent {
            match receive(&self.done) {
                Some(d) => {
                    slaves[d.index] = d.slave;
                    self.results[d.index] = Some((d.result, d.elapsed));
                }
                None => break,
            }
        }
        let mut first_error = Ok(());
        for (i, (result, slave)) in self.results.iter_mut().zip(slaves.iter()).enumerate() {
            let (r, elapsed) = result.take().unwrap_or_else(|| {
                (
                    Err(SlaveError::new(
                        slave.name(),
                        "fmi2DoStep",
                        "lost",
                        "its worker thread ended during the step (a bug in the master)",
                    )
                    .at(t)),
                    Duration::ZERO,
                )
            });
            timing(i, elapsed);
            if let Err(e) = outcome(i, r)
                && first_error.is_ok()
            {
                first_error = Err(e);
            }
        }
        first_error
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        // Closing the job channels ends the threads.
        self.jobs.clear();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

fn panicked(name: &str, t: f64) -> SlaveError {
    SlaveError::new(
        name,
        "fmi2DoStep",
        "panic",
        "the slave panicked in its thread (a bug in the master's slave implementation)",
    )
    .at(t)
}

/// A worker: steps the slaves it is given until its channel closes.
fn work(jobs: Receiver<Job>, done: SyncSender<Done>) {
    while let Some(Job {
        index,
        mut slave,
        t,
        h,
    }) = receive(&jobs)
    {
        let start = Instant::now();
        let result = catch_unwind(AssertUnwindSafe(|| slave.do_step(t, h)))
            .unwrap_or_else(|_| Err(panicked(slave.name(), t)));
        let elapsed = start.elapsed();
        if done
            .send(Done {
                index,
                slave,
                result,
                elapsed,
            })
            .is_err()
        {
            return;
        }
    }
}

/// What stands in a slave's place while a worker steps it (zero-sized: putting it
/// there allocates nothing). It is never called.
struct Vacant;

fn vacant<T>() -> SlaveResult<T> {
    Err(SlaveError::new(
        "(vacant)",
        "call",
        "busy",
        "the slave is being stepped in a worker thread",
    ))
}

impl Slave for Vacant {
    fn name(&self) -> &str {
        "(being stepped)"
    }
    fn setup_experiment(&mut self, _: f64, _: Option<f64>, _: Option<f64>) -> SlaveResult<()> {
        vacant()
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        vacant()
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        vacant()
    }
    fn get_real(&mut self, _: &[u32], _: &mut [f64]) -> SlaveResult<()> {
        vacant()
    }
    fn set_real(&mut self, _: &[u32], _: &[f64]) -> SlaveResult<()> {
        vacant()
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> SlaveResult<()> {
        vacant()
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> SlaveResult<()> {
        vacant()
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> SlaveResult<()> {
        vacant()
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> SlaveResult<()> {
        vacant()
    }
    fn set_string(&mut self, _: &[u32], _: &[&str]) -> SlaveResult<()> {
        vacant()
    }
    fn do_step(&mut self, _: f64, _: f64) -> SlaveResult<StepOutcome> {
        vacant()
    }
    fn can_save_state(&self) -> bool {
        false
    }
    fn save_state(&mut self, _: Option<StateId>) -> SlaveResult<StateId> {
        vacant()
    }
    fn restore_state(&mut self, _: StateId) -> SlaveResult<()> {
        vacant()
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        vacant()
    }
}
