//! Co-simulation algorithms: how the slaves of a [`System`] are stepped and their
//! connected values exchanged over one communication interval.
//!
//! | algorithm | exchange | order | needs FMU state |
//! |---|---|---|---|
//! | [`Jacobi`] | all outputs at `t`, then all slaves step (in parallel on persistent worker threads when that measures faster) | any | no |
//! | [`GaussSeidel`] | each slave steps with the newest outputs of those before it | from the connection graph, overridable | no |
//! | [`Iterative`] | repeats the step, inputs held at the mean of their values at `t` and `t+h`, until they change less than a tolerance | any | yes (rollback) |
//! | [`Adaptive`] | step doubling: one step of `h` vs two of `h/2`, the difference estimating the error; rejection with rollback | any | yes |
//!
//! With inputs held over a step (no FMU here interpolates inputs), Jacobi and
//! Gauss-Seidel are first-order accurate in the communication step; the
//! iterative scheme's trapezoidal hold makes it second order.

mod adaptive;
pub mod gauss_seidel;
mod init;
mod iterative;
mod jacobi;
mod workers;

pub use adaptive::Adaptive;
pub use gauss_seidel::GaussSeidel;
pub use init::initialize;
pub use iterative::Iterative;
pub use jacobi::{AUTO_PROBE_STEPS, Jacobi, Parallel};
pub use workers::Workers;

use crate::slave::{SlaveError, StepOutcome};
use crate::system::System;
use crate::time::TimeGrid;

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    Slave(#[from] SlaveError),
    #[error(
        "instance '{instance}': fmi2DoStep at t = {time} s returned fmi2Discard (it reached only {reached} s){hint}"
    )]
    Discarded {
        instance: String,
        time: f64,
        reached: f64,
        hint: String,
    },
    #[error(
        "instance '{instance}' asked to terminate the simulation at t = {time} s (fmi2Terminated)"
    )]
    Terminated { instance: String, time: f64 },
    #[error("{0}")]
    Setup(String),
    #[error(
        "iterative coupling did not converge at t = {time} s: after {iterations} iterations a connected value still changed by {change:e} (tolerance {tolerance:e}); raise max_iterations or the tolerance, or shorten the step"
    )]
    NotConverged {
        time: f64,
        iterations: usize,
        change: f64,
        tolerance: f64,
    },
    #[error(
        "adaptive step size would fall below min_step = {min_step} s at t = {time} s (error estimate {error:.3} x tolerance){worst}; lower min_step or raise the tolerance (outputs fed straight through from inputs held over a step, e.g. driven by a ramp source, have errors proportional to the step)"
    )]
    StepTooSmall {
        time: f64,
        min_step: f64,
        error: f64,
        /// Which connected output had the largest error.
        worst: String,
    },
    /// An observer could not write (the operating system's message).
    #[error("writing results: {0}")]
    Output(String),
    /// The caller asked the run to stop (a signal: Ctrl-C, SIGTERM), before the step
    /// from `time`: everything up to there is kept.
    #[error(
        "stopped at t = {time} s on request (a signal): the results, telemetry and recordings up to there are kept"
    )]
    Interrupted { time: f64 },
}

impl From<std::io::Error> for RunError {
    fn from(e: std::io::Error) -> RunError {
        RunError::Output(e.to_string())
    }
}

/// An algorithm advances the whole system over one communication interval.
pub trait Algorithm: Send {
    fn name(&self) -> &'static str;

    /// Checks that the system can run this algorithm (e.g. FMU-state support).
    fn prepare(&mut self, _system: &mut System) -> Result<(), RunError> {
        Ok(())
    }

    /// How it steps the slaves, for the run summary (e.g. Jacobi's choice of
    /// parallel or sequential stepping and what decided it).
    fn stepping(&self) -> Option<String> {
        None
    }

    /// Advances every slave from tick `from` to tick `to` exactly. On entry the
    /// output buffers hold the outputs at `from`; on exit, those at `to`.
    fn step(
        &mut self,
        system: &mut System,
        grid: &TimeGrid,
        from: i64,
        to: i64,
    ) -> Result<(), RunError>;
}

/// Turns a non-complete step outcome into the error a fixed-step algorithm stops with.
pub(crate) fn outcome_error(
    system: &System,
    slave: usize,
    time: f64,
    outcome: StepOutcome,
) -> RunError {
    let instance = system.name(slave).to_owned();
    match outcome {
        StepOutcome::Discarded { terminate: true, .. } => RunError::Terminated { instance, time },
        StepOutcome::Discarded { reached, .. } => RunError::Discarded {
            instance,
            time,
            reached,
            hint: "; a fixed-step algorithm cannot shorten the step: use algorithm = \"adaptive\", which retries up to the time the FMU reached".into(),
        },
        StepOutcome::Complete => unreachable!("a complete step is not an error"),
    }
}

/// A point to roll back to: every slave's saved state and the master's own
/// output buffers at that time (the values the next exchange reads).
#[derive(Debug, Default)]
pub(crate) struct Checkpoint {
    states: Vec<crate::slave::StateId>,
    outputs: crate::system::OutputBuffers,
}

/// Saves every slave's state and the output buffers (allocating on first use only).
pub(crate) fn save_all(system: &mut System, at: &mut Checkpoint) -> Result<(), RunError> {
    let first = at.states.is_empty();
    for i in 0..system.len() {
        let into = if first { None } else { Some(at.states[i]) };
        let id = system.slave(i).save_state(into)?;
        if first {
            at.states.push(id);
        }
    }
    system.save_output_buffers(&mut at.outputs);
    Ok(())
}

/// Restores what [`save_all`] saved.
pub(crate) fn restore_all(system: &mut System, at: &Checkpoint) -> Result<(), RunError> {
    for (i, &id) in at.states.iter().enumerate() {
        system.slave(i).restore_state(id)?;
    }
    system.restore_output_buffers(&at.outputs);
    Ok(())
}

/// Refuses algorithms that roll back on a system with a slave that cannot.
pub(crate) fn require_state_support(system: &mut System, algorithm: &str) -> Result<(), RunError> {
    for i in 0..system.len() {
        if !system.slave(i).can_save_state() {
            return Err(RunError::Setup(format!(
                "algorithm \"{algorithm}\" rolls steps back through FMU state, but instance '{}' cannot save its state (canGetAndSetFMUstate=\"false\"); use \"jacobi\" or \"gauss-seidel\"",
                system.name(i)
            )));
        }
    }
    Ok(())
}
