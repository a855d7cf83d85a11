//! A slave whose own time runs `scale` times faster than the experiment's: a robot
//! rig slowed down for a model (docs/rigs-and-protocols.md: the rig stretched real time 20x) lives
//! in physical time while the model lives in experiment time. The wrapper converts
//! every time argument, whatever the slave is (FMU or mock); values pass unchanged,
//! so a rate crossing between the two time bases needs a connection gain.

use crate::slave::{Slave, SlaveResult, StateId, StepOutcome};

pub struct TimeScaled {
    inner: Box<dyn Slave>,
    scale: f64,
}

impl TimeScaled {
    /// The slave's time is `scale` x the experiment's; `scale` must be a positive
    /// number (the experiment loader checks `time_scale` with a message first).
    pub fn new(inner: Box<dyn Slave>, scale: f64) -> Result<Self, String> {
        if scale.is_finite() && scale > 0.0 {
            Ok(TimeScaled { inner, scale })
        } else {
            Err(format!(
                "instance '{}': time scale {scale} must be a positive number",
                inner.name()
            ))
        }
    }
}

impl Slave for TimeScaled {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult<()> {
        self.inner
            .setup_experiment(start * self.scale, stop.map(|t| t * self.scale), tolerance)
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        self.inner.enter_initialization_mode()
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        self.inner.exit_initialization_mode()
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        self.inner.get_real(vrs, out)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        self.inner.set_real(vrs, values)
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
        self.inner.get_integer(vrs, out)
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
        self.inner.set_integer(vrs, values)
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
        self.inner.get_boolean(vrs, out)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
        self.inner.set_boolean(vrs, values)
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()> {
        self.inner.set_string(vrs, values)
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> SlaveResult<()> {
        self.inner.get_string(vrs, out)
    }
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome> {
        let scale = self.scale;
        // Errors name the experiment's time, as every other instance's do.
        let outcome = self
            .inner
            .do_step(time * scale, step * scale)
            .map_err(|mut e| {
                e.time = e.time.map(|t| t / scale);
                e.message = format!(
                    "{} (its own time runs {scale} x the experiment's)",
                    e.message
                );
                e
            })?;
        Ok(match outcome {
            StepOutcome::Discarded { reached, terminate } => StepOutcome::Discarded {
                reached: reached / scale,
                terminate,
            },
            complete => complete,
        })
    }
    fn can_save_state(&self) -> bool {
        self.inner.can_save_state()
    }
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
        self.inner.save_state(into)
    }
    fn restore_state(&mut self, state: StateId) -> SlaveResult<()> {
        self.inner.restore_state(state)
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        self.inner.terminate()
    }
}
