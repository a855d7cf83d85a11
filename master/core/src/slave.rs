//! The co-simulation participant as the algorithms see it.
//!
//! An FMU instance is one implementation ([`FmuSlave`]); tests use
//! [`crate::mock::MockSlave`], made of closures. Algorithms only ever talk to this
//! trait.

use std::fmt;

use crate::fmu::{CallError, Fmi2Instance, FmuState, StatusKind};

/// How a `do_step` ended when it did not fail.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepOutcome {
    /// Reached the end of the step.
    Complete,
    /// Stopped early at `reached` (`fmi2Discard`, e.g. at a time event); with
    /// `terminate` the slave asks to end the simulation.
    Discarded { reached: f64, terminate: bool },
}

/// A failed call into a slave: which instance, which function, at what time, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct SlaveError {
    pub instance: String,
    pub function: String,
    /// Simulation time of the call, where it has one.
    pub time: Option<f64>,
    /// The status or kind of failure, e.g. `fmi2Error`.
    pub status: String,
    pub message: String,
}

impl fmt::Display for SlaveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "instance '{}': {} ", self.instance, self.function)?;
        if let Some(t) = self.time {
            write!(f, "at t = {t} s ")?;
        }
        write!(f, "failed ({}): {}", self.status, self.message)
    }
}

impl std::error::Error for SlaveError {}

impl SlaveError {
    pub fn new(instance: &str, function: &str, status: &str, message: impl Into<String>) -> Self {
        SlaveError {
            instance: instance.to_owned(),
            function: function.to_owned(),
            time: None,
            status: status.to_owned(),
            message: message.into(),
        }
    }

    pub fn at(mut self, time: f64) -> Self {
        self.time = Some(time);
        self
    }

    fn from_call(e: CallError) -> Self {
        SlaveError {
            instance: e.instance,
            function: e.function.to_owned(),
            time: None,
            status: e.status.to_string(),
            message: e.message,
        }
    }
}

pub type SlaveResult<T> = Result<T, SlaveError>;

/// A saved slave state, by index (the slave owns the state itself).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StateId(pub usize);

/// One participant of a co-simulation.
pub trait Slave: Send {
    fn name(&self) -> &str;
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult<()>;
    fn enter_initialization_mode(&mut self) -> SlaveResult<()>;
    fn exit_initialization_mode(&mut self) -> SlaveResult<()>;
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()>;
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()>;
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()>;
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()>;
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()>;
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()>;
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()>;
    /// Reads String variables into `out` (one per reference). Slaves without
    /// String variables need not implement it.
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> SlaveResult<()> {
        let _ = out;
        if vrs.is_empty() {
            return Ok(());
        }
        Err(SlaveError::new(
            self.name(),
            "fmi2GetString",
            "unsupported",
            "this participant has no String variables to read",
        ))
    }
    /// From `time` to `time + step`.
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome>;
    /// Whether [`Slave::save_state`] and [`Slave::restore_state`] work.
    fn can_save_state(&self) -> bool;
    /// Saves the state, overwriting `into` when given (no new allocation).
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId>;
    fn restore_state(&mut self, state: StateId) -> SlaveResult<()>;
    fn terminate(&mut self) -> SlaveResult<()>;
}

/// An FMU instance as a slave.
pub struct FmuSlave {
    instance: Fmi2Instance,
    states: Vec<FmuState>,
    can_save_state: bool,
}

impl FmuSlave {
    /// `can_save_state` comes from the modelDescription's `canGetAndSetFMUstate`.
    pub fn new(instance: Fmi2Instance, can_save_state: bool) -> Self {
        FmuSlave {
            instance,
            states: Vec::new(),
            can_save_state,
        }
    }

    pub fn instance(&self) -> &Fmi2Instance {
        &self.instance
    }
}

fn call<T>(r: Result<T, CallError>) -> SlaveResult<T> {
    r.map_err(SlaveError::from_call)
}

impl Slave for FmuSlave {
    fn name(&self) -> &str {
        self.instance.name()
    }
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult<()> {
        call(self.instance.setup_experiment(tolerance, start, stop)).map(drop)
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        call(self.instance.enter_initialization_mode()).map(drop)
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        call(self.instance.exit_initialization_mode()).map(drop)
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        call(self.instance.get_real(vrs, out)).map(drop)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        call(self.instance.set_real(vrs, values)).map(drop)
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
        call(self.instance.get_integer(vrs, out)).map(drop)
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
        call(self.instance.set_integer(vrs, values)).map(drop)
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
        call(self.instance.get_boolean(vrs, out)).map(drop)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
        call(self.instance.set_boolean(vrs, values)).map(drop)
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()> {
        call(self.instance.set_string(vrs, values)).map(drop)
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> SlaveResult<()> {
        let values = call(self.instance.get_string(vrs))?;
        for (o, v) in out.iter_mut().zip(values) {
            *o = v;
        }
        Ok(())
    }
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome> {
        let status = call(self.instance.do_step(time, step, false)).map_err(|e| e.at(time))?;
        match status {
            fmi2::Status::Discard => {
                let reached = call(self.instance.get_real_status(StatusKind::LastSuccessfulTime))
                    .map_err(|e| e.at(time))?
                    .unwrap_or(time);
                let terminate = call(self.instance.get_boolean_status(StatusKind::Terminated))
                    .map_err(|e| e.at(time))?
                    .unwrap_or(false);
                Ok(StepOutcome::Discarded { reached, terminate })
            }
            fmi2::Status::Pending => Err(SlaveError::new(
                self.name(),
                "fmi2DoStep",
                "fmi2Pending",
                "the FMU stepped asynchronously, which this master does not support (canRunAsynchronuously)",
            )
            .at(time)),
            _ => Ok(StepOutcome::Complete),
        }
    }
    fn can_save_state(&self) -> bool {
        self.can_save_state
    }
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
        if !self.can_save_state {
            return Err(SlaveError::new(
                self.name(),
                "fmi2GetFMUstate",
                "unsupported",
                "this FMU declares canGetAndSetFMUstate=\"false\"",
            ));
        }
        match into {
            Some(id) => {
                call(self.instance.update_fmu_state(&mut self.states[id.0]))?;
                Ok(id)
            }
            None => {
                let s = call(self.instance.get_fmu_state())?;
                self.states.push(s);
                Ok(StateId(self.states.len() - 1))
            }
        }
    }
    fn restore_state(&mut self, state: StateId) -> SlaveResult<()> {
        call(self.instance.set_fmu_state(&self.states[state.0])).map(drop)
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        call(self.instance.terminate()).map(drop)
    }
}

/// A boxed slave is a slave (wrappers such as [`crate::traced::Traced`] take either).
impl<S: Slave + ?Sized> Slave for Box<S> {
    #[inline]
    fn name(&self) -> &str {
        (**self).name()
    }
    #[inline]
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult<()> {
        (**self).setup_experiment(start, stop, tolerance)
    }
    #[inline]
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        (**self).enter_initialization_mode()
    }
    #[inline]
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        (**self).exit_initialization_mode()
    }
    #[inline]
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        (**self).get_real(vrs, out)
    }
    #[inline]
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        (**self).set_real(vrs, values)
    }
    #[inline]
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
        (**self).get_integer(vrs, out)
    }
    #[inline]
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
        (**self).set_integer(vrs, values)
    }
    #[inline]
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
        (**self).get_boolean(vrs, out)
    }
    #[inline]
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
        (**self).set_boolean(vrs, values)
    }
    #[inline]
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()> {
        (**self).set_string(vrs, values)
    }
    #[inline]
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> SlaveResult<()> {
        (**self).get_string(vrs, out)
    }
    #[inline]
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome> {
        (**self).do_step(time, step)
    }
    #[inline]
    fn can_save_state(&self) -> bool {
        (**self).can_save_state()
    }
    #[inline]
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
        (**self).save_state(into)
    }
    #[inline]
    fn restore_state(&mut self, state: StateId) -> SlaveResult<()> {
        (**self).restore_state(state)
    }
    #[inline]
    fn terminate(&mut self) -> SlaveResult<()> {
        (**self).terminate()
    }
}
