//! Jacobi: every slave gets its inputs from the outputs at `t`, then all step,
//! one after the other or in parallel on persistent worker threads
//! ([`super::Workers`]). Either way the values are the same: each slave steps from
//! the same inputs.
//!
//! With [`Parallel::Auto`] an offline run measures both: after the first step
//! (which may hold one-off work, and is not counted) it takes blocks of
//! [`AUTO_PROBE_BLOCK`] steps one way and the other, twice, compares their wall
//! times (the first step of each block, where the stepping switches, left out)
//! and keeps the faster for the rest of the run. A real-time run steps one after the
//! other ([`Jacobi::in_real_time`]). The summary says what was chosen and why.

use std::time::{Duration, Instant};

use super::{Algorithm, RunError, Workers, outcome_error};
use crate::slave::StepOutcome;
use crate::system::System;
use crate::time::TimeGrid;

/// When to step the slaves in parallel threads (`[algorithm_options] parallel`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Parallel {
    /// Measure both in the run, keep the faster.
    Auto,
    Always,
    Never,
}

/// `Parallel::Auto` measures in blocks of this many consecutive steps, one way then
/// the other, [`AUTO_PROBE_BLOCKS`] blocks each way; the first step of a block (the
/// switch: a worker's wake-up) is not counted.
pub const AUTO_PROBE_BLOCK: i64 = 16;
pub const AUTO_PROBE_BLOCKS: u32 = 2;
/// Steps counted each way before `Parallel::Auto` decides.
pub const AUTO_PROBE_STEPS: u32 = AUTO_PROBE_BLOCKS * (AUTO_PROBE_BLOCK as u32 - 1);
/// Parallel is kept only if it is at least this much faster (threads cost CPU time
/// another process on the machine could use).
const AUTO_MARGIN: f64 = 0.9;

/// How the slaves are being stepped.
#[derive(Debug, Clone, PartialEq)]
enum Mode {
    /// Auto, still measuring: the wall time of the steps taken each way.
    Probing {
        serial: (Duration, u32),
        parallel: (Duration, u32),
    },
    Serial,
    Parallel,
}

pub struct Jacobi {
    pub parallel: Parallel,
    /// The run is paced against the wall clock (see [`Jacobi::in_real_time`]).
    realtime: bool,
    workers: Option<Workers>,
    mode: Mode,
    /// Why the mode is what it is, for the summary.
    reason: String,
}

impl Jacobi {
    pub fn new(parallel: Parallel) -> Self {
        Jacobi {
            parallel,
            realtime: false,
            workers: None,
            mode: Mode::Serial,
            reason: String::new(),
        }
    }

    /// For a run paced against the wall clock: `Parallel::Auto` then steps one after
    /// the other, without measuring. Trying parallel stepping in the run would put
    /// a hardware adapter's exchange on a worker thread that is neither pinned nor of
    /// the loop's scheduling class, which another busy process can hold off its CPU
    /// for milliseconds (measured: a busy-polling robot emulator on the other core of
    /// two made the exchanges miss their reply timeout). `Parallel::Always` still
    /// steps in parallel.
    pub fn in_real_time(mut self, realtime: bool) -> Self {
        self.realtime = realtime;
        self
    }

    /// One communication step of a multi-rate system: the slaves due at `from`
    /// (every `m`-th step for a slave of step multiple `m`) take their inputs from
    /// the outputs at `from` and step over their own step; a slave's outputs are
    /// read when the others reach the end of its step, not before, so every slave
    /// sees the others' values of the same time, as in single-rate Jacobi.
    fn multirate_step(
        system: &mut System,
        grid: &TimeGrid,
        from: i64,
        to: i64,
    ) -> Result<(), RunError> {
        let (t, _) = grid.interval(from, to);
        let (n, n_to) = (
            (from / grid.step_ticks) as u64,
            (to / grid.step_ticks) as u64,
        );
        let due = |system: &System, i: usize| n % system.step_multiple(i) == 0;
        for i in 0..system.len() {
            if due(system, i) {
                system.compute_inputs(i, t);
                system.write_inputs(i)?;
            }
        }
        for i in 0..system.len() {
            if !due(system, i) {
                continue;
            }
            let m = system.step_multiple(i);
            let h = grid.step_seconds() * m as f64;
            match system.step_slave(i, t, h)? {
                StepOutcome::Complete => {}
                outcome => return Err(outcome_error(system, i, t, outcome)),
            }
            system.set_pending(i, m > 1);
        }
        for i in 0..system.len() {
            let m = system.step_multiple(i);
            if m == 1 || (system.is_pending(i) && n_to % m == 0) {
                system.read_outputs(i)?;
                system.set_pending(i, false);
            }
        }
        Ok(())
    }

    /// One Jacobi exchange and step, used by the other algorithms too; `workers`
    /// steps the slaves in parallel.
    pub(crate) fn exchange_and_step(
        system: &mut System,
        t: f64,
        h: f64,
        workers: Option<&mut Workers>,
    ) -> Result<Option<(usize, StepOutcome)>, RunError> {
        for i in 0..system.len() {
            system.compute_inputs(i, t);
            system.write_inputs(i)?;
        }
        let first_incomplete = match workers {
            Some(w) => system.step_all_parallel(w, t, h)?,
            None => system.step_all_sequential(t, h)?,
        };
        if first_incomplete.is_none() {
            system.read_all_outputs()?;
        }
        Ok(first_incomplete)
    }
}

impl Algorithm for Jacobi {
    fn name(&self) -> &'static str {
        "jacobi"
    }

    fn prepare(&mut self, system: &mut System) -> Result<(), RunError> {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let (mode, reason) = match self.parallel {
            Parallel::Never => (
                Mode::Serial,
                "one after the other (parallel = \"never\")".into(),
            ),
            _ if system.len() < 2 => (Mode::Serial, "one after the other (one instance)".into()),
            _ if system.is_multirate() => (
                Mode::Serial,
                "one after the other (instances with their own steps)".into(),
            ),
            Parallel::Auto if cpus < 2 => (Mode::Serial, "one after the other (one CPU)".into()),
            Parallel::Always => (Mode::Parallel, "in parallel (parallel = \"always\")".into()),
            Parallel::Auto => (
                Mode::Probing {
                    serial: (Duration::ZERO, 0),
                    parallel: (Duration::ZERO, 0),
                },
                String::new(),
            ),
        };
        if mode != Mode::Serial && self.workers.is_none() {
            // Started here, before the pacer pins the loop thread and raises its
            // scheduling class, so that the workers inherit neither.
            let threads = cpus.saturating_sub(1).max(1);
            self.workers = Some(Workers::new(system.len(), threads).map_err(|e| {
                RunError::Setup(format!("starting the Jacobi worker threads: {e}"))
            })?);
        }
        let threads = self.workers.as_ref().map_or(0, Workers::threads);
        self.mode = mode;
        self.reason = reason.replace(
            "in parallel (",
            &format!("in parallel on {threads} worker thread(s) ("),
        );
        Ok(())
    }

    fn stepping(&self) -> Option<String> {
        Some(match &self.mode {
            Mode::Probing { .. } => "still measuring parallel against one after the other".into(),
            _ => self.reason.clone(),
        })
    }

    fn step(
        &mut self,
        system: &mut System,
        grid: &TimeGrid,
        from: i64,
        to: i64,
    ) -> Result<(), RunError> {
        if system.is_multirate() {
            return Self::multirate_step(system, grid, from, to);
        }
        let (t, h) = grid.interval(from, to);
        if self.mode == Mode::Serial {
            return match Self::exchange_and_step(system, t, h, None)? {
                None => Ok(()),
                Some((i, outcome)) => Err(outcome_error(system, i, t, outcome)),
            };
        }
        // The first step is not measured (one-off work: a handshake, a rig's start);
        // then blocks of steps, one way then the other.
        let k = from / grid.step_ticks - 1;
        let parallel = match &self.mode {
            Mode::Serial => false,
            Mode::Parallel => true,
            Mode::Probing { .. } => k >= 0 && (k / AUTO_PROBE_BLOCK) % 2 == 1,
        };
        let probing =
            matches!(self.mode, Mode::Probing { .. }) && k >= 0 && k % AUTO_PROBE_BLOCK != 0;
        let started = probing.then(Instant::now);
        let workers = if parallel {
            self.workers.as_mut()
        } else {
            None
        };
        let result = Self::exchange_and_step(system, t, h, workers)?;
        if let (
            Some(started),
            Mode::Probing {
                serial,
                parallel: par,
            },
        ) = (started, &mut self.mode)
        {
            let took = started.elapsed();
            let side = if parallel { &mut *par } else { &mut *serial };
            side.0 += took;
            side.1 += 1;
            if serial.1 >= AUTO_PROBE_STEPS && par.1 >= AUTO_PROBE_STEPS {
                let per = |(d, n): (Duration, u32)| d.as_secs_f64() / f64::from(n.max(1));
                let (s, p) = (per(*serial), per(*par));
                let threads = self.workers.as_ref().map_or(0, Workers::threads);
                let faster = p < AUTO_MARGIN * s;
                let how = if faster {
                    format!("in parallel on {threads} worker thread(s)")
                } else {
                    "one after the other".to_string()
                };
                self.reason = format!(
                    "{how} (measured in the run: {:.1} us per step in parallel on {threads} worker thread(s), {:.1} us one after the other, over {AUTO_PROBE_STEPS} steps each)",
                    p * 1e6,
                    s * 1e6,
                );
                // An idle worker costs nothing; it is not joined on the loop thread.
                self.mode = if faster { Mode::Parallel } else { Mode::Serial };
            }
        }
        match result {
            None => Ok(()),
            Some((i, outcome)) => Err(outcome_error(system, i, t, outcome)),
        }
    }
}
