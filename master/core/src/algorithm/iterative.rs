//! Iterative coupling with rollback: the step is repeated, from saved FMU states,
//! with each connected Real input held at the mean of its value at `t` and its
//! value computed from the outputs at `t + h` (a trapezoidal hold), until no
//! connected value changes by more than the tolerance between iterations. The
//! converged step solves the coupling implicitly and is second-order accurate.
//! Inputs driven by sources are held at their value at `t`, and Integer and
//! Boolean connections take the outputs at `t`, as in the other algorithms.

use super::Checkpoint;
use super::{Algorithm, RunError, outcome_error, require_state_support, restore_all, save_all};
use crate::system::System;
use crate::time::TimeGrid;

pub struct Iterative {
    /// Convergence tolerance on connected values: `|change| <= tolerance (1 + |value|)`.
    pub tolerance: f64,
    pub max_iterations: usize,
    checkpoint: Checkpoint,
    start: Vec<f64>,
    guess: Vec<f64>,
    end: Vec<f64>,
    /// Iterations of the last step (for tests and the summary).
    pub last_iterations: usize,
}

impl Iterative {
    pub fn new(tolerance: f64, max_iterations: usize) -> Self {
        Iterative {
            tolerance,
            max_iterations,
            checkpoint: Checkpoint::default(),
            start: Vec::new(),
            guess: Vec::new(),
            end: Vec::new(),
            last_iterations: 0,
        }
    }
}

impl Algorithm for Iterative {
    fn name(&self) -> &'static str {
        "iterative"
    }

    fn prepare(&mut self, system: &mut System) -> Result<(), RunError> {
        require_state_support(system, self.name())
    }

    fn step(
        &mut self,
        system: &mut System,
        grid: &TimeGrid,
        from: i64,
        to: i64,
    ) -> Result<(), RunError> {
        let (t, h) = grid.interval(from, to);
        save_all(system, &mut self.checkpoint)?;
        for i in 0..system.len() {
            system.compute_inputs(i, t);
        }
        system.real_inputs(&mut self.start);
        self.guess.clone_from(&self.start);
        let mut change = f64::INFINITY;
        for k in 1..=self.max_iterations {
            self.last_iterations = k;
            if k > 1 {
                restore_all(system, &self.checkpoint)?;
            }
            // Integer and Boolean inputs keep their values at t; Real inputs the guess.
            for i in 0..system.len() {
                system.compute_inputs(i, t);
            }
            system.set_real_input_buffers(&self.guess);
            for i in 0..system.len() {
                system.write_inputs(i)?;
            }
            for i in 0..system.len() {
                let o = system.step_slave(i, t, h)?;
                if o != crate::slave::StepOutcome::Complete {
                    return Err(outcome_error(system, i, t, o));
                }
            }
            system.read_all_outputs()?;
            // Connected values from the outputs at t + h; sources stay at their
            // value at t, as in the other algorithms.
            for i in 0..system.len() {
                system.compute_inputs(i, t);
            }
            system.real_inputs(&mut self.end);
            change = 0.0f64;
            let mut converged = true;
            for ((g, s), e) in self.guess.iter_mut().zip(&self.start).zip(&self.end) {
                let next = 0.5 * (s + e);
                let d = (next - *g).abs();
                change = change.max(d);
                converged &= d <= self.tolerance * (1.0 + next.abs());
                *g = next;
            }
            if converged {
                return Ok(());
            }
        }
        Err(RunError::NotConverged {
            time: t,
            iterations: self.max_iterations,
            change,
            tolerance: self.tolerance,
        })
    }
}
