//! Resolution: an [`Experiment`] checked against the FMUs' model descriptions, with
//! every name turned into an instance index, a value reference and a base type.
//!
//! One file per part of the experiment: [`times`] (start, stop, step),
//! [`algorithm`], [`instances`] (start values, steps, time scales), [`connections`],
//! [`sources`], [`record`] (recorded variables, decimation, output, metrics) and
//! [`realtime`]; this file holds the resolved types and the lookups they share.

mod algorithm;
mod connections;
mod instances;
pub mod loops;
mod realtime;
mod record;
mod sources;
mod times;

use std::collections::BTreeMap;
use std::path::PathBuf;

use cosim_fmi::description::{
    BaseType, Causality, Initial, ModelDescription, ScalarVariable, Variability, VariableKind,
};

use super::error::ExperimentError;
use super::metric::Metric;
use super::names::{did_you_mean, nearest};
use super::signal::Signal;
use super::spec::{Experiment, Fmu};
use super::value::Value;

pub use algorithm::{DEFAULT_MAX_ITERATIONS, DEFAULT_MIN_STEP_FRACTION, DEFAULT_TOLERANCE};

/// An experiment ready to run: every name checked and resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedExperiment {
    pub name: Option<String>,
    /// The experiment file (absolute).
    pub file: PathBuf,
    /// The files it extends, nearest first.
    pub extends: Vec<PathBuf>,
    /// Start time (s).
    pub start: f64,
    /// Stop time (s).
    pub stop: f64,
    /// Communication step (s).
    pub step: f64,
    /// Number of communication steps, `(stop - start) / step` (a whole number).
    pub steps: u64,
    pub algorithm: Algorithm,
    /// In file order; [`VariableRef::instance`] indexes this.
    pub instances: Vec<ResolvedInstance>,
    pub connections: Vec<Connection>,
    pub sources: Vec<Source>,
    /// In pattern order, then instance order, then declaration order; no duplicates.
    pub recorded: Vec<RecordedVariable>,
    /// Record every n-th communication step (n >= 1), starting with the start time.
    pub decimation: u64,
    /// Where to write the recording (absolute), if the file says.
    pub output: Option<PathBuf>,
    /// `[metrics]`, in file order: computed from the recording after a run.
    pub metrics: Vec<Metric>,
    /// `[realtime]`: the run is paced against the wall clock.
    pub realtime: Option<RealTime>,
}

/// The master algorithm with its settings.
#[derive(Debug, Clone, PartialEq)]
pub enum Algorithm {
    /// All instances step from the outputs of the previous step, in parallel
    /// worker threads or one after the other.
    Jacobi {
        parallel: crate::algorithm::Parallel,
    },
    /// Instances step one after the other in `order` (indices into `instances`).
    GaussSeidel { order: Vec<usize> },
    /// The step repeated from saved FMU states, inputs held at the mean of their
    /// values at the start and end of the step, until no connected value changes by
    /// more than `tolerance`, at most `max_iterations` times.
    Iterative { tolerance: f64, max_iterations: u32 },
    /// Step-size control: internal steps between `min_step` and `max_step` (s) that keep
    /// the error estimate below `tolerance`, never crossing a communication-grid point.
    Adaptive {
        tolerance: f64,
        min_step: f64,
        max_step: f64,
    },
}

impl Algorithm {
    pub fn name(&self) -> &'static str {
        match self {
            Algorithm::Jacobi { .. } => "jacobi",
            Algorithm::GaussSeidel { .. } => "gauss-seidel",
            Algorithm::Iterative { .. } => "iterative",
            Algorithm::Adaptive { .. } => "adaptive",
        }
    }
}

/// A paced run's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealTime {
    /// Paced on the grid, or measured intervals (with their `max_step`).
    pub mode: crate::realtime::PacingMode,
    pub slowdown: f64,
    pub busy_wait: f64,
    pub on_missed: crate::realtime::MissedDeadline,
    pub tolerance: f64,
    pub pin_cpu: bool,
    pub realtime_class: bool,
    /// The share of late steps up to which the run kept real time.
    pub max_missed: f64,
}

/// One instance of an FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedInstance {
    pub name: String,
    /// The `.fmu` file (absolute), or `linked:<model identifier>` for a linked model.
    pub fmu: PathBuf,
    /// Values to set before initialization, in file order (overrides included).
    pub start_values: Vec<StartValue>,
    /// Its communication step in experiment steps (1: every step).
    pub step_multiple: u64,
    /// Its own time over the experiment's (1: the same).
    pub time_scale: f64,
    /// It talks to hardware: recorded in every run, replayable.
    pub hardware: bool,
    /// It runs in a worker process of its own.
    pub isolated: bool,
}

/// A start value, already of the variable's base type.
#[derive(Debug, Clone, PartialEq)]
pub struct StartValue {
    /// The variable's name within its instance.
    pub name: String,
    pub vr: u32,
    pub base_type: BaseType,
    pub value: Value,
}

/// A variable of an instance, as the FMI get/set functions need it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VariableRef {
    /// Index into [`ResolvedExperiment::instances`].
    pub instance: usize,
    pub vr: u32,
    pub base_type: BaseType,
}

/// An output feeding an input: `to = (from * conversion.factor + conversion.offset) * gain + offset`
/// for Reals; Integers and Booleans are copied.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    pub from: VariableRef,
    pub to: VariableRef,
    pub gain: f64,
    pub offset: f64,
    pub conversion: Conversion,
}

impl Connection {
    /// The value the input gets for output value `x` (Reals).
    pub fn transform(&self, x: f64) -> f64 {
        (x * self.conversion.factor + self.conversion.offset) * self.gain + self.offset
    }
}

/// A unit conversion `value * factor + offset` (identity when none is given).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conversion {
    pub factor: f64,
    pub offset: f64,
}

impl Default for Conversion {
    fn default() -> Self {
        Conversion {
            factor: 1.0,
            offset: 0.0,
        }
    }
}

/// A signal driving an input. For Integer inputs the value is rounded; for Boolean
/// inputs it is `value != 0` (only constant and step signals of whole numbers / 0 and 1
/// are accepted for them).
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    pub target: VariableRef,
    /// `<instance>.<variable>`.
    pub name: String,
    pub signal: Signal,
    /// For a String input: the texts; the signal gives the index of the one to set.
    pub texts: Option<std::sync::Arc<[String]>>,
}

/// A variable to record.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedVariable {
    pub variable: VariableRef,
    /// `<instance>.<variable>`.
    pub name: String,
    /// Its unit, for Reals that declare one.
    pub unit: Option<String>,
}

impl ResolvedExperiment {
    /// The index of the instance with this name.
    pub fn instance_index(&self, name: &str) -> Option<usize> {
        self.instances.iter().position(|i| i.name == name)
    }
}

impl Experiment {
    /// Checks the experiment against the FMUs' model descriptions (keyed by instance
    /// name) and resolves every name. Loads signal tables.
    pub fn resolve(
        &self,
        descriptions: &BTreeMap<String, &ModelDescription>,
    ) -> Result<ResolvedExperiment, ExperimentError> {
        let resolver = Resolver::new(self, descriptions)?;
        resolver.resolve()
    }
}

pub(super) struct Resolver<'a> {
    exp: &'a Experiment,
    names: Vec<&'a str>,
    descriptions: Vec<&'a ModelDescription>,
    fmus: Vec<PathBuf>,
}

/// Why a variable cannot get a start value, if it cannot.
fn not_settable_reason(v: &ScalarVariable) -> Option<&'static str> {
    match v.causality {
        Causality::Independent => {
            return Some("it is the independent variable (time), which the master advances");
        }
        Causality::CalculatedParameter => {
            return Some(
                "it is a calculated parameter, computed by the FMU from other parameters; set those instead",
            );
        }
        _ => {}
    }
    if v.variability == Variability::Constant {
        return Some("it is a constant; its value is fixed by the FMU");
    }
    if v.effective_initial() == Some(Initial::Calculated) {
        return Some(
            "it has initial=\"calculated\": the FMU computes it during initialization, so it has no \
             settable start value",
        );
    }
    None
}

fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "a parameter",
        Causality::CalculatedParameter => "a calculated parameter",
        Causality::Input => "an input",
        Causality::Output => "an output",
        Causality::Local => "a local variable",
        Causality::Independent => "the independent variable",
    }
}

/// `value` as a start value of `v` (of `md`), or why not. An Enumeration takes
/// an item's name (a String) as well as its value.
fn convert_value(
    value: &Value,
    v: &ScalarVariable,
    md: &ModelDescription,
) -> Result<Value, String> {
    if let (VariableKind::Enumeration { declared_type, .. }, Value::String(name)) = (&v.kind, value)
    {
        let items = md.enumeration_items(declared_type);
        return match items.iter().find(|(n, _)| n == name) {
            Some((_, k)) => convert_value(&Value::Integer(*k), v, md),
            None => Err(format!(
                "\"{name}\" is not an item of the Enumeration {declared_type} of \"{}\"{} (its items: {})",
                v.name,
                did_you_mean(name, items.iter().map(|(n, _)| n.as_str())),
                items
                    .iter()
                    .map(|(n, k)| format!("{n} = {k}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        };
    }
    let expects = |what: &str, hint: &str| {
        format!(
            "\"{}\" expects {what}, but {} is given{hint}",
            v.name,
            value.describe()
        )
    };
    let in_bounds = |x: f64, min: Option<f64>, max: Option<f64>| -> Result<(), String> {
        if min.is_some_and(|m| x < m) || max.is_some_and(|m| x > m) {
            let b = |o: Option<f64>, d: &str| o.map_or(d.to_string(), |m| format!("{m}"));
            return Err(format!(
                "{} is outside the range [{}, {}] of \"{}\"; choose a value within it",
                value,
                b(min, "-inf"),
                b(max, "inf"),
                v.name
            ));
        }
        Ok(())
    };
    let int_bounds =
        |min: &Option<i32>, max: &Option<i32>| (min.map(f64::from), max.map(f64::from));
    match (&v.kind, value) {
        (VariableKind::Real { min, max, .. }, Value::Real(x)) => {
            in_bounds(*x, *min, *max)?;
            Ok(Value::Real(*x))
        }
        (VariableKind::Real { min, max, .. }, Value::Integer(i)) => {
            let x = f64::from(*i);
            in_bounds(x, *min, *max)?;
            Ok(Value::Real(x))
        }
        (VariableKind::Real { .. }, _) => Err(expects("a Real (a number)", "")),
        (
            VariableKind::Integer { min, max, .. } | VariableKind::Enumeration { min, max, .. },
            Value::Integer(i),
        ) => {
            let (lo, hi) = int_bounds(min, max);
            in_bounds(f64::from(*i), lo, hi)?;
            Ok(Value::Integer(*i))
        }
        (VariableKind::Integer { .. } | VariableKind::Enumeration { .. }, Value::Real(x)) => {
            let hint = if x.fract() == 0.0 && x.abs() < 2.0e9 {
                format!("; write it without a decimal point: {}", *x as i64)
            } else {
                String::new()
            };
            Err(expects("an Integer", &hint))
        }
        (VariableKind::Integer { .. } | VariableKind::Enumeration { .. }, _) => {
            Err(expects("an Integer", ""))
        }
        (VariableKind::Boolean { .. }, Value::Boolean(b)) => Ok(Value::Boolean(*b)),
        (VariableKind::Boolean { .. }, _) => Err(expects("a Boolean", " (true or false)")),
        (VariableKind::String { .. }, Value::String(s)) => Ok(Value::String(s.clone())),
        (VariableKind::String { .. }, _) => Err(expects("a String", " (in quotes)")),
    }
}

impl<'a> Resolver<'a> {
    fn new(
        exp: &'a Experiment,
        descriptions: &BTreeMap<String, &'a ModelDescription>,
    ) -> Result<Resolver<'a>, ExperimentError> {
        let mut names = Vec::new();
        let mut descs = Vec::new();
        let mut fmus = Vec::new();
        for (name, spec) in exp.instances.iter() {
            let Some(md) = descriptions.get(name) else {
                return Err(ExperimentError::Invalid {
                    file: exp.file.clone(),
                    message: format!(
                        "no model description was given for instance \"{name}\" ({}); load its FMU first",
                        spec.fmu.display()
                    ),
                });
            };
            names.push(name);
            descs.push(*md);
            fmus.push(match &spec.fmu {
                Fmu::File(path) => exp.dir.join(path),
                Fmu::Linked(model) => PathBuf::from(format!("linked:{}", model.model_identifier())),
            });
        }
        Ok(Resolver {
            exp,
            names,
            descriptions: descs,
            fmus,
        })
    }

    fn err(&self, message: String) -> ExperimentError {
        ExperimentError::Invalid {
            file: self.exp.file.clone(),
            message,
        }
    }

    fn fmu_file_name(&self, instance: usize) -> String {
        self.fmus[instance].file_name().map_or_else(
            || self.fmus[instance].display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    }

    fn instance(&self, name: &str, context: &str) -> Result<usize, ExperimentError> {
        self.names.iter().position(|n| *n == name).ok_or_else(|| {
            self.err(format!(
                "{context}: unknown instance \"{name}\"{} (the instances are: {}); instances are \
                 declared as [instances.<name>]",
                did_you_mean(name, self.names.iter().copied()),
                self.names.join(", ")
            ))
        })
    }

    fn variable(
        &self,
        instance: usize,
        name: &str,
        context: &str,
    ) -> Result<&'a ScalarVariable, ExperimentError> {
        let md = self.descriptions[instance];
        md.variable(name).ok_or_else(|| {
            self.err(format!(
                "{context}: unknown variable \"{name}\" of instance \"{}\" ({}){}",
                self.names[instance],
                self.fmu_file_name(instance),
                did_you_mean(name, md.variables.iter().map(|v| v.name.as_str()))
            ))
        })
    }

    /// `"<instance>.<variable>"` -> instance index and variable.
    fn lookup(
        &self,
        full: &str,
        context: &str,
    ) -> Result<(usize, &'a ScalarVariable), ExperimentError> {
        let Some((inst, var)) = full.split_once('.') else {
            return Err(self.err(format!(
                "{context}: \"{full}\" is not \"<instance>.<variable>\"{}",
                did_you_mean(full, self.names.iter().copied())
            )));
        };
        let i = self.instance(inst, context)?;
        Ok((i, self.variable(i, var, context)?))
    }

    fn reference(instance: usize, v: &ScalarVariable) -> VariableRef {
        VariableRef {
            instance,
            vr: v.value_reference,
            base_type: v.kind.base_type(),
        }
    }

    /// A start value for `v`: settable, of the right type.
    fn start_value(
        &self,
        instance: usize,
        v: &ScalarVariable,
        value: &Value,
        context: &str,
    ) -> Result<Value, ExperimentError> {
        let full = format!("{}.{}", self.names[instance], v.name);
        if let Some(why) = not_settable_reason(v) {
            return Err(self.err(format!(
                "{context}: \"{full}\" cannot be given a start value: {why}"
            )));
        }
        convert_value(value, v, self.descriptions[instance])
            .map_err(|why| self.err(format!("{context}: {why}")))
    }

    /// `; the nearest output is "x"` hint among variables of one causality.
    fn nearest_with_causality(
        &self,
        instance: usize,
        name: &str,
        causality: Causality,
        what: &str,
    ) -> String {
        let md = self.descriptions[instance];
        let candidates = md
            .variables
            .iter()
            .filter(|v| v.causality == causality)
            .map(|v| v.name.as_str());
        match nearest(name, candidates) {
            Some(n) => format!(
                "; the nearest {what} of \"{}\" is \"{n}\"",
                self.names[instance]
            ),
            None => format!("; instance \"{}\" has no {what}s", self.names[instance]),
        }
    }

    fn resolve(&self) -> Result<ResolvedExperiment, ExperimentError> {
        let exp = self.exp;
        let steps = self.check_times()?;
        let algorithm = self.algorithm()?;
        let instances = self.instances()?;
        let connections = self.connections()?;
        let sources = self.sources(&connections)?;
        let recorded = self.recorded()?;
        let (decimation, output) = self.record_settings()?;
        let metrics = self.metrics(&recorded)?;
        let realtime = self.realtime(&instances)?;
        Ok(ResolvedExperiment {
            name: exp.name.clone(),
            file: exp.file.clone(),
            extends: exp.extends.clone(),
            start: exp.start,
            stop: exp.stop,
            step: exp.step,
            steps,
            algorithm,
            instances,
            connections,
            sources,
            recorded,
            decimation,
            output,
            metrics,
            realtime,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::InstanceSpec;

    const XML: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}">
  <CoSimulation modelIdentifier="m"/>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration><Item name="off" value="1"/><Item name="on" value="2"/><Item name="auto" value="5"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="mode" valueReference="0" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="1" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;

    fn resolve_with(
        params: &[(&str, Value)],
    ) -> Result<ResolvedExperiment, crate::experiment::ExperimentError> {
        let md = cosim_fmi::description::parse(XML, std::path::Path::new("m.xml")).unwrap();
        let mut spec = InstanceSpec::fmu("m.fmu");
        for (name, value) in params {
            spec.parameters.insert(name.to_string(), value.clone());
        }
        let exp = Experiment::new(0.0, 1.0, 0.1).instance("a", spec);
        let descriptions: BTreeMap<String, &ModelDescription> = [("a".to_string(), &md)].into();
        exp.resolve(&descriptions)
    }

    /// An Enumeration's start value by an item's name is the item's value; a name
    /// that is no item is refused, naming the items and the nearest.
    #[test]
    fn an_enumeration_takes_an_items_name() {
        let r = resolve_with(&[("mode", Value::String("auto".into()))]).unwrap();
        let sv = &r.instances[0].start_values;
        let mode = sv.iter().find(|v| v.name == "mode").unwrap();
        assert_eq!(mode.value, Value::Integer(5));
        let r = resolve_with(&[("mode", Value::Integer(2))]).unwrap();
        let mode = r.instances[0]
            .start_values
            .iter()
            .find(|v| v.name == "mode");
        assert_eq!(mode.unwrap().value, Value::Integer(2));
        let err = resolve_with(&[("mode", Value::String("onn".into()))])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("\"onn\" is not an item of the Enumeration Mode")
                && err.contains("did you mean \"on\"")
                && err.contains("off = 1, on = 2, auto = 5"),
            "{err}"
        );
        // A String for an Integer is still refused.
        let err = resolve_with(&[("n", Value::String("on".into()))])
            .unwrap_err()
            .to_string();
        assert!(err.contains("an Integer"), "{err}");
    }
}
