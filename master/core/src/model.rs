//! Linked models: an fmu-kit model crate linked into this program runs in process,
//! as a slave like any FMU, with no `.fmu`, no unpacking and no shared library.
//!
//! The model is the same code as in its packaged FMU: the kit's [`fmu_kit::Instance`]
//! (its state machine, argument and value checks, FMU state) wrapped as a
//! [`Slave`], and its modelDescription is the one the kit generates for the FMU, read
//! by the same parser. Any number of model crates link into one program (their C
//! exports exist only in their packaged binaries).
//!
//! ```
//! use cosim_core::experiment::InstanceSpec;
//! let ground = InstanceSpec::fmu(cosim_core::model::linked::<substrate::Substrate>());
//! ```

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, Mutex};

use cosim_fmi::description::{self, ModelDescription};
use fmu_kit::{Instance, Meta, Model, Status};

use crate::experiment::Fmu;
use crate::slave::{Slave, SlaveError, SlaveResult, StateId, StepOutcome};

/// A model an experiment can instantiate in process.
pub trait LinkedModel: Send + Sync {
    /// Its `modelIdentifier`.
    fn model_identifier(&self) -> &str;
    /// Its modelDescription, as its FMU would carry it.
    fn description(&self) -> Result<ModelDescription, String>;
    /// A fresh instance.
    fn instantiate(&self, name: &str, debug_log: bool) -> SlaveResult<Box<dyn Slave>>;
}

/// The model `M` of an fmu-kit model crate, to give [`crate::experiment::InstanceSpec::fmu`].
pub fn linked<M: Model>() -> Fmu {
    Fmu::Linked(Arc::new(KitModel::<M>::default()))
}

/// An fmu-kit model as a [`LinkedModel`]; its table is built once.
pub struct KitModel<M: Model> {
    meta: std::sync::OnceLock<Result<Arc<Meta<M>>, String>>,
}

impl<M: Model> Default for KitModel<M> {
    fn default() -> Self {
        KitModel {
            meta: std::sync::OnceLock::new(),
        }
    }
}

impl<M: Model> KitModel<M> {
    fn meta(&self) -> Result<&Arc<Meta<M>>, String> {
        self.meta
            .get_or_init(|| Meta::<M>::build().map_err(|e| e.to_string()))
            .as_ref()
            .map_err(|e| format!("{}: {e}", M::INFO.model_identifier))
    }
}

impl<M: Model> LinkedModel for KitModel<M> {
    fn model_identifier(&self) -> &str {
        M::INFO.model_identifier
    }

    fn description(&self) -> Result<ModelDescription, String> {
        let meta = self.meta()?;
        let file = format!("{} (linked)/modelDescription.xml", M::INFO.model_identifier);
        description::parse(&meta.description.xml, std::path::Path::new(&file))
            .map_err(|e| e.to_string())
    }

    fn instantiate(&self, name: &str, debug_log: bool) -> SlaveResult<Box<dyn Slave>> {
        let meta = self
            .meta()
            .map_err(|e| SlaveError::new(name, "fmi2Instantiate", "fmi2Error", e))?
            .clone();
        let last_error = Arc::new(Mutex::new(None::<String>));
        let sink = {
            let last_error = last_error.clone();
            let instance = name.to_string();
            move |status: Status, category: &str, message: &str| match status {
                Status::Error | Status::Fatal => {
                    tracing::error!(target: "fmu", "{instance} [{category}]: {message}");
                    if let Ok(mut e) = last_error.lock() {
                        *e = Some(message.to_string());
                    }
                }
                Status::Warning | Status::Discard => {
                    tracing::warn!(target: "fmu", "{instance} [{category}]: {message}")
                }
                _ => tracing::debug!(target: "fmu", "{instance} [{category}]: {message}"),
            }
        };
        let guid = meta.description.guid.clone();
        let instance = Instance::<M>::instantiate(
            meta,
            name,
            fmi2::fmi2CoSimulation,
            &guid,
            None,
            Some(Box::new(sink)),
            debug_log,
        )
        .map_err(|e| SlaveError::new(name, "fmi2Instantiate", "fmi2Error", e))?;
        Ok(Box::new(ModelSlave {
            inner: Inner {
                instance,
                last_error,
                fatal: false,
            },
            states: Vec::new(),
            booleans: Vec::new(),
        }))
    }
}

/// A kit [`Instance`] as a slave. A panic in the model is caught and becomes
/// `fmi2Fatal`, as at the C boundary of its FMU.
pub struct ModelSlave<M: Model> {
    inner: Inner<M>,
    states: Vec<fmu_kit::instance::Snapshot<M>>,
    /// Booleans as the kit takes them (`fmi2Boolean`), reused from call to call.
    booleans: Vec<i32>,
}

struct Inner<M: Model> {
    instance: Instance<M>,
    /// The last error the model logged (the message of a failed call).
    last_error: Arc<Mutex<Option<String>>>,
    fatal: bool,
}

impl<M: Model> Inner<M> {
    /// Calls `f` on the instance, turning its status into a result.
    fn call<T>(
        &mut self,
        function: &str,
        f: impl FnOnce(&mut Instance<M>) -> Result<T, Status>,
    ) -> SlaveResult<T> {
        if self.fatal {
            return Err(SlaveError::new(
                self.instance.name(),
                function,
                "fmi2Fatal",
                "an earlier call failed fatally; the instance can only be freed",
            ));
        }
        if let Ok(mut e) = self.last_error.lock() {
            *e = None;
        }
        match catch_unwind(AssertUnwindSafe(|| f(&mut self.instance))) {
            Ok(Ok(x)) => Ok(x),
            Ok(Err(status)) => {
                let logged = self.last_error.lock().ok().and_then(|mut e| e.take());
                Err(SlaveError::new(
                    self.instance.name(),
                    function,
                    status.name(),
                    logged.unwrap_or_else(|| "the model sent no message".into()),
                ))
            }
            Err(panic) => {
                self.fatal = true;
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic".into());
                Err(SlaveError::new(
                    self.instance.name(),
                    function,
                    "fmi2Fatal",
                    format!("the model panicked: {what} (a bug in the model)"),
                ))
            }
        }
    }
}

/// `Ok` for statuses up to `fmi2Warning`.
fn ok(status: Status) -> Result<(), Status> {
    if status <= Status::Warning {
        Ok(())
    } else {
        Err(status)
    }
}

impl<M: Model> Slave for ModelSlave<M> {
    fn name(&self) -> &str {
        self.inner.instance.name()
    }
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult<()> {
        self.inner.call("fmi2SetupExperiment", |i| {
            ok(i.setup_experiment(tolerance, start, stop))
        })
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        self.inner.call("fmi2EnterInitializationMode", |i| {
            ok(i.enter_initialization_mode())
        })
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        self.inner.call("fmi2ExitInitializationMode", |i| {
            ok(i.exit_initialization_mode())
        })
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        self.inner.call("fmi2GetReal", |i| ok(i.get_real(vrs, out)))
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        self.inner
            .call("fmi2SetReal", |i| ok(i.set_real(vrs, values)))
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
        self.inner
            .call("fmi2GetInteger", |i| ok(i.get_integer(vrs, out)))
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
        self.inner
            .call("fmi2SetInteger", |i| ok(i.set_integer(vrs, values)))
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
        // The kit speaks fmi2Boolean (an int), through a buffer kept between calls.
        self.booleans.resize(vrs.len(), 0);
        let raw = &mut self.booleans;
        self.inner
            .call("fmi2GetBoolean", |i| ok(i.get_boolean(vrs, raw)))?;
        for (o, r) in out.iter_mut().zip(raw.iter()) {
            *o = *r != 0;
        }
        Ok(())
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
        self.booleans.clear();
        self.booleans.extend(values.iter().map(|&b| i32::from(b)));
        let raw = &self.booleans;
        self.inner
            .call("fmi2SetBoolean", |i| ok(i.set_boolean(vrs, raw)))
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult<()> {
        let values: Vec<Option<&str>> = values.iter().map(|&s| Some(s)).collect();
        self.inner
            .call("fmi2SetString", |i| ok(i.set_string(vrs, &values)))
    }
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> SlaveResult<()> {
        let values = self
            .inner
            .call("fmi2GetString", |i| i.get_string_owned(vrs))?;
        for (o, v) in out.iter_mut().zip(values) {
            *o = v;
        }
        Ok(())
    }
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome> {
        let status = self
            .inner
            .call("fmi2DoStep", |i| {
                let s = i.do_step(time, step, false);
                if s == Status::Discard {
                    Ok(s)
                } else {
                    ok(s).map(|_| s)
                }
            })
            .map_err(|e| e.at(time))?;
        if status != Status::Discard {
            return Ok(StepOutcome::Complete);
        }
        let reached = self
            .inner
            .call("fmi2GetRealStatus", |i| {
                i.get_real_status(fmi2::fmi2LastSuccessfulTime)
            })
            .map_err(|e| e.at(time))?;
        let terminate = self
            .inner
            .call("fmi2GetBooleanStatus", |i| {
                i.get_boolean_status(fmi2::fmi2Terminated)
            })
            .map_err(|e| e.at(time))?;
        Ok(StepOutcome::Discarded { reached, terminate })
    }
    fn can_save_state(&self) -> bool {
        true
    }
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
        match into {
            Some(id) => {
                let state = &mut self.states[id.0];
                self.inner
                    .call("fmi2GetFMUstate", |i| ok(i.update_fmu_state(state)))?;
                Ok(id)
            }
            None => {
                let s = self.inner.call("fmi2GetFMUstate", |i| i.get_fmu_state())?;
                self.states.push(s);
                Ok(StateId(self.states.len() - 1))
            }
        }
    }
    fn restore_state(&mut self, state: StateId) -> SlaveResult<()> {
        let snapshot = &self.states[state.0];
        self.inner
            .call("fmi2SetFMUstate", |i| ok(i.set_fmu_state(snapshot)))
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        self.inner.call("fmi2Terminate", |i| ok(i.terminate()))
    }
}
