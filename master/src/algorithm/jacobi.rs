//! Jacobi: every slave gets its inputs from the outputs at `t`, then all step.

use std::time::Duration;

use super::{Algorithm, RunError, outcome_error};
use crate::slave::StepOutcome;
use crate::system::System;
use crate::time::TimeGrid;

/// When to step the slaves in parallel threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parallel {
    /// Sequentially for the first steps; then in threads if a communication step's
    /// `do_step` calls take longer than starting the threads costs.
    Auto,
    Always,
    Never,
}

/// Steps measured before `Parallel::Auto` decides.
const AUTO_PROBE_STEPS: u64 = 50;
/// Parallel threads pay off above this much `do_step` time per communication step.
const AUTO_THRESHOLD: Duration = Duration::from_micros(200);

pub struct Jacobi {
    pub parallel: Parallel,
    steps: u64,
    decided: Option<bool>,
}

impl Jacobi {
    pub fn new(parallel: Parallel) -> Self {
        Jacobi {
            parallel,
            steps: 0,
            decided: None,
        }
    }

    fn use_threads(&mut self, system: &System) -> bool {
        if system.len() < 2 {
            return false;
        }
        match self.parallel {
            Parallel::Always => true,
            Parallel::Never => false,
            Parallel::Auto => {
                if self.decided.is_none() && self.steps >= AUTO_PROBE_STEPS {
                    let per_step = system.total_step_time() / self.steps as u32;
                    self.decided = Some(per_step > AUTO_THRESHOLD);
                }
                self.decided.unwrap_or(false)
            }
        }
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

    /// One Jacobi exchange and step, used by the other algorithms too.
    pub(crate) fn exchange_and_step(
        system: &mut System,
        t: f64,
        h: f64,
        threads: bool,
    ) -> Result<Option<(usize, StepOutcome)>, RunError> {
        for i in 0..system.len() {
            system.compute_inputs(i, t);
            system.write_inputs(i)?;
        }
        let first_incomplete = if threads {
            system.step_all_parallel(t, h)?.into_iter().next()
        } else {
            system.step_all_sequential(t, h)?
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
        let threads = self.use_threads(system);
        self.steps += 1;
        match Self::exchange_and_step(system, t, h, threads)? {
            None => Ok(()),
            Some((i, outcome)) => Err(outcome_error(system, i, t, outcome)),
        }
    }
}
