//! Initialization as FMI 2.0 prescribes: setup experiment, start values,
//! initialization mode, exchange of connected values (iterated to a fixed point
//! when connections form loops), exit initialization mode.

use super::RunError;
use crate::slave::SlaveResult;
use crate::system::System;
use crate::time::TimeGrid;

/// Fixed-point iterations allowed for connected values in initialization mode.
pub const MAX_INIT_ITERATIONS: usize = 100;
/// Convergence of connected values: `|change| <= tol (1 + |value|)`.
pub const INIT_TOLERANCE: f64 = 1e-10;

/// Initializes every slave; `start_values` sets parameters and start values while
/// the slaves are in the Instantiated state. On return the output buffers hold
/// the initial outputs.
pub fn initialize(
    system: &mut System,
    grid: &TimeGrid,
    tolerance: Option<f64>,
    start_values: impl FnOnce(&mut System) -> SlaveResult<()>,
) -> Result<(), RunError> {
    let t0 = grid.start;
    for i in 0..system.len() {
        system.initialization_call(i, |s| s.setup_experiment(t0, Some(grid.stop()), tolerance))?;
    }
    start_values(system)?;
    for i in 0..system.len() {
        system.initialization_call(i, |s| s.enter_initialization_mode())?;
    }
    let (mut before, mut after) = (Vec::new(), Vec::new());
    let mut converged = false;
    for k in 0..MAX_INIT_ITERATIONS {
        system.read_all_outputs()?;
        system.real_inputs(&mut before);
        for i in 0..system.len() {
            system.compute_inputs(i, t0);
            system.write_inputs(i)?;
        }
        system.real_inputs(&mut after);
        // Settled when the outputs produced by the inputs set last time give the
        // same inputs again (so from the second pass on).
        let settled = after
            .iter()
            .zip(&before)
            .all(|(a, b)| (a - b).abs() <= INIT_TOLERANCE * (1.0 + a.abs()));
        if after.is_empty() || (k > 0 && settled) {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(RunError::Setup(format!(
            "connected values did not settle during initialization after {MAX_INIT_ITERATIONS} fixed-point iterations: the connections form an algebraic loop without a solution by iteration; break the loop or give better start values"
        )));
    }
    for i in 0..system.len() {
        system.initialization_call(i, |s| s.exit_initialization_mode())?;
    }
    system.read_all_outputs()?;
    Ok(())
}
