//! `--fmi-log`: a slave wrapper that logs every call with its arguments and
//! result, whatever the slave is (FMU or mock).

use crate::slave::{Slave, SlaveResult, StateId, StepOutcome};

pub struct Traced<S> {
    inner: S,
}

impl<S: Slave> Traced<S> {
    pub fn new(inner: S) -> Self {
        Traced { inner }
    }
}

fn status<T: std::fmt::Debug>(r: &SlaveResult<T>) -> String {
    match r {
        Ok(v) => match format!("{v:?}").as_str() {
            "()" => "ok".to_owned(),
            shown => format!("ok {shown}"),
        },
        Err(e) => format!("error: {e}"),
    }
}

macro_rules! trace {
    ($self:ident, $f:literal, $call:expr, $($arg:tt)*) => {{
        let r = $call;
        tracing::info!(target: "fmi", "{}: {}({}) -> {}", $self.inner.name(), $f, format!($($arg)*), status(&r));
        r
    }};
}

impl<S: Slave> Slave for Traced<S> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult<()> {
        trace!(
            self,
            "fmi2SetupExperiment",
            self.inner.setup_experiment(start, stop, tolerance),
            "startTime={start}, stopTime={stop:?}, tolerance={tolerance:?}"
        )
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        trace!(
            self,
            "fmi2EnterInitializationMode",
            self.inner.enter_initialization_mode(),
            ""
        )
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        trace!(
            self,
            "fmi2ExitInitializationMode",
            self.inner.exit_initialization_mode(),
            ""
        )
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        let r = self.inner.get_real(vrs, out);
        tracing::info!(target: "fmi", "{}: fmi2GetReal(vr={vrs:?}) -> {} {out:?}", self.inner.name(), status(&r));
        r
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        trace!(
            self,
            "fmi2SetReal",
            self.inner.set_real(vrs, values),
            "vr={vrs:?}, value={values:?}"
        )
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
        let r = self.inner.get_integer(vrs, out);
        tracing::info!(target: "fmi", "{}: fmi2GetInteger(vr={vrs:?}) -> {} {out:?}", self.inner.name(), status(&r));
        r
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
        trace!(
            self,
            "fmi2SetInteger",
            self.inner.set_integer(vrs, values),
            "vr={vrs:?}, value={values:?}"
        )
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
        let r = self.inner.get_boolean(vrs, out);
        tracing::info!(target: "fmi", "{}: fmi2GetBoolean(vr={vrs:?}) -> {} {out:?}", self.inner.name(), status(&r));
        r
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
        trace!(
            self,
            "fmi2SetBoolean",
            self.inner.set_boolean(vrs, values),
            "vr={vrs:?}, value={values:?}"
        )
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()> {
        trace!(
            self,
            "fmi2SetString",
            self.inner.set_string(vrs, values),
            "vr={vrs:?}, value={values:?}"
        )
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> SlaveResult<()> {
        let r = self.inner.get_string(vrs, out);
        trace!(self, "fmi2GetString", r, "vr={vrs:?} -> {out:?}")
    }
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome> {
        trace!(
            self,
            "fmi2DoStep",
            self.inner.do_step(time, step),
            "currentCommunicationPoint={time:?}, communicationStepSize={step:?}"
        )
    }
    fn can_save_state(&self) -> bool {
        self.inner.can_save_state()
    }
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
        trace!(
            self,
            "fmi2GetFMUstate",
            self.inner.save_state(into),
            "into={into:?}"
        )
    }
    fn restore_state(&mut self, state: StateId) -> SlaveResult<()> {
        trace!(
            self,
            "fmi2SetFMUstate",
            self.inner.restore_state(state),
            "{state:?}"
        )
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        trace!(self, "fmi2Terminate", self.inner.terminate(), "")
    }
}
