//! `[instances.<name>]`: start values (from the experiment, `--set` or a sweep),
//! the instance's own step and time scale, hardware instances.

use super::{ResolvedInstance, Resolver, StartValue};
use crate::experiment::error::ExperimentError;
use crate::experiment::spec::{AlgorithmName, Fmu, InstanceSpec, Isolation};

impl Resolver<'_> {
    /// An instance's `step` as a multiple of the experiment's, and its `time_scale`.
    fn instance_timing(
        &self,
        name: &str,
        spec: &InstanceSpec,
    ) -> Result<(u64, f64), ExperimentError> {
        let exp = self.exp;
        let context = format!("[instances.{name}]");
        if !(spec.time_scale.is_finite() && spec.time_scale > 0.0) {
            return Err(self.err(format!(
                "{context} time_scale = {}: it must be a positive number (the instance's time over the experiment's)",
                spec.time_scale
            )));
        }
        let Some(step) = spec.step else {
            return Ok((1, spec.time_scale));
        };
        if !(step.is_finite() && step > 0.0) {
            return Err(self.err(format!(
                "{context} step = {step}: it must be a positive number of seconds"
            )));
        }
        let ratio = step / exp.step;
        let whole = ratio.round();
        if whole < 1.0 || (ratio - whole).abs() > 1e-9 * whole {
            return Err(self.err(format!(
                "{context} step = {step}: it must be a whole multiple of the experiment's step {} (it is {ratio} steps); e.g. {}",
                exp.step,
                whole.max(1.0) * exp.step
            )));
        }
        let m = whole as u64;
        let total = ((exp.stop - exp.start) / exp.step).round() as u64;
        if !total.is_multiple_of(m) {
            return Err(self.err(format!(
                "{context} step = {step}: the run's {total} steps of {} s are not a whole number of this instance's steps ({m} each); change stop or the step",
                exp.step
            )));
        }
        if m > 1 && !matches!(exp.algorithm, AlgorithmName::Jacobi) {
            return Err(self.err(format!(
                "{context} step = {step}: an instance with its own step (multi-rate) needs algorithm = \"jacobi\""
            )));
        }
        Ok((m, spec.time_scale))
    }

    pub(super) fn instances(&self) -> Result<Vec<ResolvedInstance>, ExperimentError> {
        let mut out = Vec::new();
        for (i, (name, spec)) in self.exp.instances.iter().enumerate() {
            let mut start_values = Vec::new();
            for (var, value) in spec.parameters.iter() {
                let context = match self.exp.origin_of(name, var) {
                    Some(origin) if origin.starts_with('[') => origin.to_string(),
                    Some(origin) => format!("{origin} {name}.{var}"),
                    None => format!("[instances.{name}.parameters] \"{var}\""),
                };
                let v = self.variable(i, var, &context)?;
                let value = self.start_value(i, v, value, &context)?;
                start_values.push(StartValue {
                    name: v.name.clone(),
                    vr: v.value_reference,
                    base_type: v.kind.base_type(),
                    value,
                });
            }
            let (step_multiple, time_scale) = self.instance_timing(name, spec)?;
            if spec.isolation == Isolation::Process && matches!(spec.fmu, Fmu::Linked(_)) {
                return Err(self.err(format!(
                    "[instances.{name}] isolation = \"process\": '{name}' is a model linked into this program, not an FMU, so it cannot run in a worker process; give its .fmu file, or leave isolation out"
                )));
            }
            if spec.hardware
                && matches!(
                    self.exp.algorithm,
                    AlgorithmName::Iterative | AlgorithmName::Adaptive
                )
            {
                return Err(self.err(format!(
                    "[instances.{name}] hardware = true: algorithm \"{}\" repeats steps from saved states, but hardware cannot be rolled back (and a recording holds one reply per step); use algorithm = \"jacobi\" or \"gauss-seidel\"",
                    self.exp.algorithm.as_str()
                )));
            }
            let rolls_back = matches!(
                self.exp.algorithm,
                AlgorithmName::Iterative | AlgorithmName::Adaptive
            );
            let cannot_save = self.descriptions[i]
                .co_simulation
                .as_ref()
                .is_some_and(|c| !c.can_get_and_set_fmu_state);
            if rolls_back && cannot_save {
                // Said before anything starts (the run would fail at its first step).
                return Err(self.err(format!(
                    "[instances.{name}]: algorithm \"{}\" repeats steps from saved FMU states, but the FMU of '{name}' declares canGetAndSetFMUstate=\"false\"; use algorithm = \"jacobi\" or \"gauss-seidel\"",
                    self.exp.algorithm.as_str()
                )));
            }
            out.push(ResolvedInstance {
                name: name.to_string(),
                fmu: self.fmus[i].clone(),
                start_values,
                step_multiple,
                time_scale,
                hardware: spec.hardware,
                isolated: spec.isolation == Isolation::Process,
            });
        }
        Ok(out)
    }
}
