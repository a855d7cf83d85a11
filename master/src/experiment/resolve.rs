//! Resolution: an [`Experiment`] checked against the FMUs' model descriptions, with
//! every name turned into an instance index, a value reference and a base type.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;

use crate::description::{
    BaseType, Causality, Initial, ModelDescription, ScalarVariable, Variability, VariableKind,
};

use super::error::ExperimentError;
use super::file::{AlgorithmName, ConnectionSpec, Experiment, SignalSpec};
use super::names::{did_you_mean, glob_match, is_glob, nearest};
use super::signal::{Signal, Table};
use super::sweep::{Metric, MetricKind, Run, Sweep, SweepOverride, cartesian};
use super::value::Value;

/// How far `(stop - start) / step` may be from a whole number, relative.
const STEP_COUNT_TOLERANCE: f64 = 1e-9;

/// An experiment ready to run: every name checked and resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedExperiment {
    pub name: Option<String>,
    /// The experiment file (absolute).
    pub file: PathBuf,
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
    pub sweep: Option<Sweep>,
}

/// The master algorithm with its settings.
#[derive(Debug, Clone, PartialEq)]
pub enum Algorithm {
    /// All instances step from the outputs of the previous step.
    Jacobi,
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
            Algorithm::Jacobi => "jacobi",
            Algorithm::GaussSeidel { .. } => "gauss-seidel",
            Algorithm::Iterative { .. } => "iterative",
            Algorithm::Adaptive { .. } => "adaptive",
        }
    }
}

/// `x` rounded to 12 significant digits, so suggested numbers read as typed
/// (0.2001, not 0.20009999999999997).
fn tidy(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// Defaults of `[algorithm_options]`.
pub const DEFAULT_TOLERANCE: f64 = 1e-6;
pub const DEFAULT_MAX_ITERATIONS: u32 = 20;
/// Adaptive `min_step` default: this fraction of the communication step (`max_step`
/// defaults to the communication step).
pub const DEFAULT_MIN_STEP_FRACTION: f64 = 1e-3;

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
}

/// One instance of an FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedInstance {
    pub name: String,
    /// The `.fmu` file (absolute).
    pub fmu: PathBuf,
    /// Values to set before initialization, in file order (overrides included).
    pub start_values: Vec<StartValue>,
    /// Its communication step in experiment steps (1: every step).
    pub step_multiple: u64,
    /// Its own time over the experiment's (1: the same).
    pub time_scale: f64,
    /// It talks to hardware: recorded in every run, replayable.
    pub hardware: bool,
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
    /// This experiment with a sweep run's start values in place of (or added to) the
    /// file's; the result has no sweep.
    pub fn with_run(&self, run: &Run) -> ResolvedExperiment {
        let mut single = self.clone();
        single.sweep = None;
        for o in &run.overrides {
            let values = &mut single.instances[o.target.instance].start_values;
            let new = StartValue {
                name: o.variable.clone(),
                vr: o.target.vr,
                base_type: o.target.base_type,
                value: o.value.clone(),
            };
            match values
                .iter_mut()
                .find(|v| v.vr == new.vr && v.base_type == new.base_type)
            {
                Some(v) => *v = new,
                None => values.push(new),
            }
        }
        single
    }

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

struct Resolver<'a> {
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

/// Recording (and metrics) take numbers: Real, Integer and Boolean variables.
fn recordable(v: &ScalarVariable) -> bool {
    v.kind.base_type() != BaseType::String
}

/// `value` as a start value of `v`, or why not.
fn convert_value(value: &Value, v: &ScalarVariable) -> Result<Value, String> {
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

/// The factor and offset that convert a value in `from` to `to`, when both units
/// are declared with the same SI base-unit exponents.
fn suggested_conversion(
    from_md: &ModelDescription,
    from: &str,
    to_md: &ModelDescription,
    to: &str,
) -> Option<(f64, f64)> {
    let a = from_md.unit(from)?.base_unit?;
    let b = to_md.unit(to)?.base_unit?;
    let dims = |u: &crate::description::BaseUnit| [u.kg, u.m, u.s, u.a, u.k, u.mol, u.cd, u.rad];
    if dims(&a) != dims(&b) {
        return None;
    }
    // An absent factor means 1 (a zero factor would be meaningless).
    let f = |x: f64| if x == 0.0 { 1.0 } else { x };
    // SI = f_a x + o_a = f_b y + o_b.
    let factor = f(a.factor) / f(b.factor);
    let offset = (a.offset - b.offset) / f(b.factor);
    Some((factor, offset))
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
                        spec.fmu
                    ),
                });
            };
            names.push(name);
            descs.push(*md);
            fmus.push(exp.dir.join(&spec.fmu));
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
        convert_value(value, v).map_err(|why| self.err(format!("{context}: {why}")))
    }

    fn resolve(&self) -> Result<ResolvedExperiment, ExperimentError> {
        let exp = self.exp;
        let steps = self.check_times()?;
        let algorithm = self.algorithm()?;
        let instances = self.instances()?;
        let connections = self.connections()?;
        let sources = self.sources(&connections)?;
        let recorded = self.recorded()?;
        let (decimation, output) = match &exp.record {
            Some(r) => {
                if r.decimation == 0 {
                    return Err(self.err(
                        "[record] decimation = 0: it must be at least 1 (1 records every step)"
                            .into(),
                    ));
                }
                (r.decimation, r.output.as_ref().map(|o| exp.dir.join(o)))
            }
            None => (1, None),
        };
        let mut metrics = Vec::new();
        for (name, text) in exp.metrics.iter() {
            metrics.push(self.metric("[metrics]", name, text, &recorded)?);
        }
        let sweep = self.sweep(&recorded, &metrics)?;
        let realtime = match &exp.realtime {
            None => None,
            Some(r) => {
                let measured = r.mode == super::file::RealTimeMode::Measured;
                if measured {
                    for (key, given) in [
                        ("on_missed", r.on_missed.is_some()),
                        ("tolerance", r.tolerance.is_some()),
                    ] {
                        if given {
                            return Err(self.err(format!(
                                "[realtime] {key} applies to mode = \"paced\" (deadlines on the grid); with mode = \"measured\" a late exchange makes the next step longer instead of missing a deadline (up to max_step); remove {key}"
                            )));
                        }
                    }
                } else if let Some(m) = r.max_step {
                    return Err(self.err(format!(
                        "[realtime] max_step = {m} applies to mode = \"measured\" only (paced steps are always the experiment's step); remove it or set mode = \"measured\""
                    )));
                }
                let on_missed_name = r.on_missed.as_deref().unwrap_or("warn");
                let on_missed = crate::realtime::MissedDeadline::from_name(on_missed_name)
                    .ok_or_else(|| {
                        self.err(format!(
                        "[realtime] on_missed = \"{on_missed_name}\": it must be \"warn\", \"skip\" or \"abort\""
                    ))
                    })?;
                let tolerance = r.tolerance.unwrap_or(0.0);
                for (name, x) in [
                    ("slowdown", r.slowdown),
                    ("busy_wait", r.busy_wait),
                    ("tolerance", tolerance),
                ] {
                    if !x.is_finite() || x < 0.0 || (name == "slowdown" && x <= 0.0) {
                        return Err(self.err(format!(
                            "[realtime] {name} = {x}: it must be a {} number",
                            if name == "slowdown" {
                                "positive"
                            } else {
                                "non-negative"
                            }
                        )));
                    }
                }
                let mode = if measured {
                    let max_step = r.max_step.unwrap_or(10.0 * exp.step);
                    if !(max_step.is_finite() && max_step >= exp.step) {
                        return Err(self.err(format!(
                            "[realtime] max_step = {max_step}: it must be a number of seconds at least the experiment's step {} (the shortest measured step); e.g. max_step = {}",
                            exp.step,
                            tidy(10.0 * exp.step)
                        )));
                    }
                    if let Some(inst) = instances.iter().find(|i| i.step_multiple > 1) {
                        return Err(self.err(format!(
                            "[instances.{}] step: an instance with its own step (multi-rate) needs the fixed grid of a paced or offline run, but [realtime] mode = \"measured\" makes every step as long as the measured interval; remove the instance's step, or use mode = \"paced\"",
                            inst.name
                        )));
                    }
                    crate::realtime::PacingMode::Measured { max_step }
                } else {
                    crate::realtime::PacingMode::Paced
                };
                Some(RealTime {
                    mode,
                    slowdown: r.slowdown,
                    busy_wait: r.busy_wait,
                    on_missed,
                    tolerance,
                    pin_cpu: r.pin_cpu,
                    realtime_class: r.realtime_class,
                })
            }
        };
        Ok(ResolvedExperiment {
            name: exp.name.clone(),
            file: exp.file.clone(),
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
            sweep,
        })
    }

    fn check_times(&self) -> Result<u64, ExperimentError> {
        let Experiment {
            start, stop, step, ..
        } = *self.exp;
        for (name, x) in [("start", start), ("stop", stop), ("step", step)] {
            if !x.is_finite() {
                return Err(self.err(format!(
                    "{name} = {x}: it must be a finite number of seconds"
                )));
            }
        }
        if step <= 0.0 {
            return Err(self.err(format!(
                "step = {step}: the communication step must be > 0 s"
            )));
        }
        if stop <= start {
            return Err(self.err(format!(
                "stop = {stop} is not after start = {start}; make stop > start"
            )));
        }
        let ns = step * 1e9;
        if (ns - ns.round()).abs() > 1e-6 * ns.round().max(1.0) || ns.round() < 1.0 {
            return Err(self.err(format!(
                "step = {step} s is not a whole number of nanoseconds (the master keeps time in ns); \
                 round it, e.g. to {:e}",
                ns.round().max(1.0) * 1e-9
            )));
        }
        let span = stop - start;
        let n = span / step;
        let whole = n.round();
        if whole < 1.0 {
            return Err(self.err(format!(
                "step = {step} is longer than stop - start = {span}; use step = {span} or less"
            )));
        }
        if (n - whole).abs() > STEP_COUNT_TOLERANCE * whole {
            return Err(self.err(format!(
                "(stop - start) / step = {span} / {step} = {n} is not a whole number of steps; \
                 the nearest valid step is {} ({whole} steps), or change stop to {}",
                tidy(span / whole),
                tidy(start + whole * step)
            )));
        }
        Ok(whole as u64)
    }

    fn algorithm(&self) -> Result<Algorithm, ExperimentError> {
        let exp = self.exp;
        let o = &exp.algorithm_options;
        let name = exp.algorithm;
        let applies: &[&str] = match name {
            AlgorithmName::Jacobi => &[],
            AlgorithmName::GaussSeidel => &["order"],
            AlgorithmName::Iterative => &["tolerance", "max_iterations"],
            AlgorithmName::Adaptive => &["tolerance", "min_step", "max_step"],
        };
        let given = [
            ("order", o.order.is_some()),
            ("tolerance", o.tolerance.is_some()),
            ("max_iterations", o.max_iterations.is_some()),
            ("min_step", o.min_step.is_some()),
            ("max_step", o.max_step.is_some()),
        ];
        for (key, is_given) in given {
            if is_given && !applies.contains(&key) {
                return Err(self.err(format!(
                    "[algorithm_options] {key} does not apply to algorithm \"{}\" ({}); remove it or \
                     choose an algorithm it applies to",
                    name.as_str(),
                    if applies.is_empty() {
                        "it takes no options".to_string()
                    } else {
                        format!("its options: {}", applies.join(", "))
                    }
                )));
            }
        }
        let positive = |key: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(x)
            } else {
                Err(self.err(format!(
                    "[algorithm_options] {key} = {x}: it must be a number > 0"
                )))
            }
        };
        let tolerance = positive("tolerance", o.tolerance.unwrap_or(DEFAULT_TOLERANCE))?;
        let max_iterations = o.max_iterations.unwrap_or(DEFAULT_MAX_ITERATIONS);
        if max_iterations == 0 {
            return Err(
                self.err("[algorithm_options] max_iterations = 0: it must be at least 1".into())
            );
        }
        Ok(match name {
            AlgorithmName::Jacobi => Algorithm::Jacobi,
            AlgorithmName::GaussSeidel => Algorithm::GaussSeidel {
                order: self.order()?,
            },
            AlgorithmName::Iterative => Algorithm::Iterative {
                tolerance,
                max_iterations,
            },
            AlgorithmName::Adaptive => {
                let step = exp.step;
                let min_step = positive(
                    "min_step",
                    o.min_step.unwrap_or(step * DEFAULT_MIN_STEP_FRACTION),
                )?;
                let max_step = positive("max_step", o.max_step.unwrap_or(step))?;
                if !(min_step <= max_step && min_step <= step) {
                    return Err(self.err(format!(
                        "[algorithm_options] the adaptive steps need min_step <= max_step and min_step <= step, \
                         but min_step = {min_step}, max_step = {max_step}, step = {step}; adjust them"
                    )));
                }
                Algorithm::Adaptive {
                    tolerance,
                    min_step,
                    max_step,
                }
            }
        })
    }

    fn order(&self) -> Result<Vec<usize>, ExperimentError> {
        let Some(order) = &self.exp.algorithm_options.order else {
            return Ok((0..self.names.len()).collect());
        };
        let context = "[algorithm_options] order";
        let mut indices = Vec::new();
        for name in order {
            let i = self.instance(name, context)?;
            if indices.contains(&i) {
                return Err(self.err(format!(
                    "{context}: instance \"{name}\" appears twice; list each instance once"
                )));
            }
            indices.push(i);
        }
        let missing: Vec<&str> = (0..self.names.len())
            .filter(|i| !indices.contains(i))
            .map(|i| self.names[i])
            .collect();
        if !missing.is_empty() {
            return Err(self.err(format!(
                "{context}: missing {}; the order must list every instance once",
                missing
                    .iter()
                    .map(|m| format!("\"{m}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        Ok(indices)
    }

    /// An instance's `step` as a multiple of the experiment's, and its `time_scale`.
    fn instance_timing(
        &self,
        name: &str,
        spec: &super::file::InstanceSpec,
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
        if m > 1 && !matches!(exp.algorithm, super::file::AlgorithmName::Jacobi) {
            return Err(self.err(format!(
                "{context} step = {step}: an instance with its own step (multi-rate) needs algorithm = \"jacobi\""
            )));
        }
        Ok((m, spec.time_scale))
    }

    fn instances(&self) -> Result<Vec<ResolvedInstance>, ExperimentError> {
        let mut out = Vec::new();
        for (i, (name, spec)) in self.exp.instances.iter().enumerate() {
            let mut start_values = Vec::new();
            for (var, value) in spec.parameters.iter() {
                let context = if self
                    .exp
                    .overridden
                    .iter()
                    .any(|(a, b)| a == name && b == var)
                {
                    format!("--set {name}.{var}")
                } else {
                    format!("[instances.{name}.parameters] \"{var}\"")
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
            out.push(ResolvedInstance {
                name: name.to_string(),
                fmu: self.fmus[i].clone(),
                start_values,
                step_multiple,
                time_scale,
                hardware: spec.hardware,
            });
        }
        Ok(out)
    }

    fn connections(&self) -> Result<Vec<Connection>, ExperimentError> {
        let mut out = Vec::new();
        // Which connection (1-based) drives each input.
        let mut driven: HashMap<VariableRef, usize> = HashMap::new();
        for (k, c) in self.exp.connections.iter().enumerate() {
            let context = format!(
                "connection #{} (from \"{}\" to \"{}\")",
                k + 1,
                c.from,
                c.to
            );
            let connection = self.connection(c, &context)?;
            if let Some(first) = driven.insert(connection.to, k + 1) {
                return Err(self.err(format!(
                    "input \"{}\" is connected twice: by connection #{first} (from \"{}\") and connection \
                     #{} (from \"{}\"); an input takes one value: remove one of them",
                    c.to,
                    self.exp.connections[first - 1].from,
                    k + 1,
                    c.from
                )));
            }
            out.push(connection);
        }
        Ok(out)
    }

    fn connection(&self, c: &ConnectionSpec, context: &str) -> Result<Connection, ExperimentError> {
        let (fi, fv) = self.lookup(&c.from, context)?;
        let (ti, tv) = self.lookup(&c.to, context)?;
        if fv.causality != Causality::Output {
            return Err(self.err(format!(
                "{context}: \"from\" must be an output, but \"{}\" is {}{}",
                c.from,
                causality_name(fv.causality),
                self.nearest_with_causality(fi, &fv.name, Causality::Output, "output")
            )));
        }
        if tv.causality != Causality::Input {
            return Err(self.err(format!(
                "{context}: \"to\" must be an input, but \"{}\" is {}{}",
                c.to,
                causality_name(tv.causality),
                self.nearest_with_causality(ti, &tv.name, Causality::Input, "input")
            )));
        }
        let (ft, tt) = (fv.kind.base_type(), tv.kind.base_type());
        if ft == BaseType::String || tt == BaseType::String {
            return Err(self.err(format!(
                "{context}: String variables cannot be connected (FMI 2.0 co-simulation exchanges \
                 Real, Integer and Boolean values); set the string as a parameter instead"
            )));
        }
        if ft != tt {
            return Err(self.err(format!(
                "{context}: type mismatch: \"{}\" is {} but \"{}\" is {}; connect variables of the same type",
                c.from,
                ft.name(),
                c.to,
                tt.name()
            )));
        }
        for (key, x) in [("gain", c.gain), ("offset", c.offset)].into_iter().chain(
            c.conversion.iter().flat_map(|v| {
                [
                    ("conversion.factor", v.factor),
                    ("conversion.offset", v.offset),
                ]
            }),
        ) {
            if !x.is_finite() {
                return Err(self.err(format!(
                    "{context}: {key} = {x}: it must be a finite number"
                )));
            }
        }
        if ft != BaseType::Real && (c.gain != 1.0 || c.offset != 0.0 || c.conversion.is_some()) {
            return Err(self.err(format!(
                "{context}: gain, offset and conversion apply to Real connections only, and these are {}; \
                 remove them",
                ft.name()
            )));
        }
        match (fv.kind.unit(), tv.kind.unit(), c.conversion) {
            (Some(fu), Some(tu), None) if fu != tu => {
                let (fmd, tmd) = (self.descriptions[fi], self.descriptions[ti]);
                let hint = match suggested_conversion(fmd, fu, tmd, tu) {
                    Some((factor, offset)) => format!(
                        "add conversion = {{ factor = {factor:?}, offset = {offset:?} }} (from the units' \
                         definitions) to the connection"
                    ),
                    None => "add conversion = { factor = ..., offset = ... } (to-value = from-value * factor \
                             + offset) to the connection if the connection is meant"
                        .to_string(),
                };
                return Err(self.err(format!(
                    "{context}: unit mismatch: \"{}\" is in \"{fu}\" but \"{}\" is in \"{tu}\"; {hint}",
                    c.from, c.to
                )));
            }
            _ => {}
        }
        Ok(Connection {
            from: Self::reference(fi, fv),
            to: Self::reference(ti, tv),
            gain: c.gain,
            offset: c.offset,
            conversion: c
                .conversion
                .map(|v| Conversion {
                    factor: v.factor,
                    offset: v.offset,
                })
                .unwrap_or_default(),
        })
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

    fn sources(&self, connections: &[Connection]) -> Result<Vec<Source>, ExperimentError> {
        let mut out: Vec<Source> = Vec::new();
        for (k, s) in self.exp.sources.iter().enumerate() {
            let context = format!("source #{} (to \"{}\")", k + 1, s.to);
            let (i, v) = self.lookup(&s.to, &context)?;
            if v.causality != Causality::Input {
                return Err(self.err(format!(
                    "{context}: a source drives an input, but \"{}\" is {}{}",
                    s.to,
                    causality_name(v.causality),
                    if v.causality == Causality::Parameter {
                        "; give it a value under [instances.<name>.parameters] instead".to_string()
                    } else {
                        self.nearest_with_causality(i, &v.name, Causality::Input, "input")
                    }
                )));
            }
            let target = Self::reference(i, v);
            if let Some(c) = connections.iter().position(|c| c.to == target) {
                return Err(self.err(format!(
                    "{context}: input \"{}\" is both connected (connection #{}, from \"{}\") and driven by \
                     this source; an input takes one value: remove one of them",
                    s.to,
                    c + 1,
                    self.exp.connections[c].from
                )));
            }
            if let Some(other) = out.iter().position(|o| o.target == target) {
                return Err(self.err(format!(
                    "{context}: input \"{}\" is already driven by source #{}; remove one of them",
                    s.to,
                    other + 1
                )));
            }
            let signal = self.signal(&s.signal, &context)?;
            signal
                .check()
                .map_err(|why| self.err(format!("{context}: signal {}: {why}", signal.kind())))?;
            self.check_source_type(&signal, v, &context)?;
            out.push(Source {
                target,
                name: s.to.clone(),
                signal,
            });
        }
        Ok(out)
    }

    fn check_source_type(
        &self,
        signal: &Signal,
        v: &ScalarVariable,
        context: &str,
    ) -> Result<(), ExperimentError> {
        let base = v.kind.base_type();
        let levels: Vec<f64> = match signal {
            Signal::Constant { value } => vec![*value],
            Signal::Step { before, after, .. } => vec![*before, *after],
            _ => Vec::new(),
        };
        match base {
            BaseType::Real => Ok(()),
            BaseType::String => Err(self.err(format!(
                "{context}: \"{}\" is a String input; signals drive Real, Integer and Boolean inputs only",
                v.name
            ))),
            BaseType::Integer | BaseType::Boolean if levels.is_empty() => Err(self.err(format!(
                "{context}: a {} signal can only drive a Real input, but \"{}\" is {}; use a constant or \
                 step signal",
                signal.kind(),
                v.name,
                base.name()
            ))),
            BaseType::Integer => match levels.iter().find(|x| x.fract() != 0.0 || x.abs() > f64::from(i32::MAX)) {
                Some(x) => Err(self.err(format!(
                    "{context}: \"{}\" is an Integer input, but the signal has the value {x}; use whole numbers",
                    v.name
                ))),
                None => Ok(()),
            },
            BaseType::Boolean => match levels.iter().find(|x| **x != 0.0 && **x != 1.0) {
                Some(x) => Err(self.err(format!(
                    "{context}: \"{}\" is a Boolean input, but the signal has the value {x}; use 0 (false) or \
                     1 (true)",
                    v.name
                ))),
                None => Ok(()),
            },
        }
    }

    fn signal(&self, spec: &SignalSpec, context: &str) -> Result<Signal, ExperimentError> {
        Ok(match spec.clone() {
            SignalSpec::Constant { value } => Signal::Constant { value },
            SignalSpec::Step { t0, before, after } => Signal::Step { t0, before, after },
            SignalSpec::Ramp { t0, t1, from, to } => Signal::Ramp { t0, t1, from, to },
            SignalSpec::PulseTrain {
                t0,
                period,
                width,
                low,
                high,
            } => Signal::PulseTrain {
                t0,
                period,
                width,
                low,
                high,
            },
            SignalSpec::CosinePulse {
                t0,
                duration,
                amplitude,
            } => Signal::CosinePulse {
                t0,
                duration,
                amplitude,
            },
            SignalSpec::Table { file, column } => {
                let path = self.exp.dir.join(&file);
                let table = Table::load(&path, &column).map_err(|e| ExperimentError::Table {
                    file: self.exp.file.clone(),
                    context: context.to_string(),
                    table: path.clone(),
                    line: e.line,
                    message: e.message,
                })?;
                Signal::Table(table)
            }
        })
    }

    fn recorded(&self) -> Result<Vec<RecordedVariable>, ExperimentError> {
        let mut out: Vec<RecordedVariable> = Vec::new();
        let mut seen: HashSet<String> = HashSet::new();
        let mut add = |i: usize, v: &ScalarVariable, out: &mut Vec<RecordedVariable>| {
            let name = format!("{}.{}", self.names[i], v.name);
            if seen.insert(name.clone()) {
                out.push(RecordedVariable {
                    variable: Self::reference(i, v),
                    name,
                    unit: v.kind.unit().map(str::to_string),
                });
            }
        };
        let Some(patterns) = self.exp.record.as_ref().and_then(|r| r.variables.as_ref()) else {
            for (i, md) in self.descriptions.iter().enumerate() {
                for v in md
                    .variables
                    .iter()
                    .filter(|v| v.causality == Causality::Output && recordable(v))
                {
                    add(i, v, &mut out);
                }
            }
            return Ok(out);
        };
        for (k, pattern) in patterns.iter().enumerate() {
            let context = format!("[record] variables[{k}] \"{pattern}\"");
            if !is_glob(pattern) {
                let (i, v) = self.lookup(pattern, &context)?;
                if !recordable(v) {
                    return Err(self.err(format!(
                        "{context}: \"{pattern}\" is a String variable; only Real, Integer and Boolean \
                         variables are recorded: remove it"
                    )));
                }
                add(i, v, &mut out);
                continue;
            }
            let mut matched = false;
            for (i, md) in self.descriptions.iter().enumerate() {
                for v in md.variables.iter().filter(|v| recordable(v)) {
                    if glob_match(pattern, &format!("{}.{}", self.names[i], v.name)) {
                        matched = true;
                        add(i, v, &mut out);
                    }
                }
            }
            if !matched {
                let all: Vec<String> = self
                    .descriptions
                    .iter()
                    .enumerate()
                    .flat_map(|(i, md)| {
                        md.variables
                            .iter()
                            .filter(|v| recordable(v))
                            .map(move |v| format!("{}.{}", self.names[i], v.name))
                    })
                    .collect();
                return Err(self.err(format!(
                    "{context}: the pattern matches no variable (\"*\" matches any characters, \"?\" one; \
                     names are \"<instance>.<variable>\"; String variables are not recorded){}",
                    did_you_mean(pattern, all.iter().map(String::as_str))
                )));
            }
        }
        Ok(out)
    }

    /// The sweep; its metrics are `[metrics]` followed by `[sweep.metrics]`.
    fn sweep(
        &self,
        recorded: &[RecordedVariable],
        common: &[Metric],
    ) -> Result<Option<Sweep>, ExperimentError> {
        let Some(spec) = &self.exp.sweep else {
            return Ok(None);
        };
        if spec.replicates == 0 {
            return Err(self.err("[sweep] replicates = 0: it must be at least 1".into()));
        }
        // Each swept variable with its converted values.
        struct Axis<'b> {
            instance: usize,
            variable: &'b ScalarVariable,
            values: Vec<Value>,
        }
        let axes = |table: &str,
                    map: &super::value::OrderedMap<Vec<Value>>|
         -> Result<Vec<Axis<'a>>, ExperimentError> {
            let mut out = Vec::new();
            for (key, values) in map.iter() {
                let context = format!("[sweep.{table}] \"{key}\"");
                let (i, v) = self.lookup(key, &context)?;
                if values.is_empty() {
                    return Err(self.err(format!(
                        "{context}: the list of values is empty; give at least one"
                    )));
                }
                let values = values
                    .iter()
                    .map(|x| self.start_value(i, v, x, &context))
                    .collect::<Result<Vec<_>, _>>()?;
                out.push(Axis {
                    instance: i,
                    variable: v,
                    values,
                });
            }
            Ok(out)
        };
        let grid = axes("grid", &spec.grid)?;
        let list = axes("list", &spec.list)?;
        if let Some(key) = spec.grid.keys().find(|k| spec.list.get(k).is_some()) {
            return Err(self.err(format!(
                "[sweep] \"{key}\" is in both [sweep.grid] and [sweep.list]; keep it in one"
            )));
        }
        let list_len = match list.first() {
            Some(first) => {
                let n = first.values.len();
                if let Some((key, other)) = spec
                    .list
                    .iter()
                    .zip(&list)
                    .map(|((k, _), a)| (k, a))
                    .find(|(_, a)| a.values.len() != n)
                {
                    return Err(self.err(format!(
                        "[sweep.list]: the lists are taken together and must have one length, but \"{}\" has \
                         {n} values and \"{key}\" has {}; make them equal (or use [sweep.grid] for all \
                         combinations)",
                        spec.list.keys().next().unwrap_or_default(),
                        other.values.len()
                    )));
                }
                n
            }
            None => 1,
        };
        let lengths: Vec<usize> = grid.iter().map(|a| a.values.len()).collect();
        let make = |axis: &Axis, k: usize| SweepOverride {
            instance: self.names[axis.instance].to_string(),
            variable: axis.variable.name.clone(),
            value: axis.values[k].clone(),
            target: Self::reference(axis.instance, axis.variable),
        };
        let mut runs = Vec::new();
        for combo in cartesian(&lengths) {
            for l in 0..list_len {
                let overrides: Vec<SweepOverride> = grid
                    .iter()
                    .zip(&combo)
                    .map(|(a, &k)| make(a, k))
                    .chain(list.iter().map(|a| make(a, l)))
                    .collect();
                for replicate in 0..spec.replicates {
                    runs.push(Run {
                        index: runs.len(),
                        replicate,
                        overrides: overrides.clone(),
                    });
                }
            }
        }
        let mut metrics = common.to_vec();
        for (name, text) in spec.metrics.iter() {
            if common.iter().any(|m| m.name == *name) {
                return Err(self.err(format!(
                    "[sweep.metrics] {name}: a metric of that name is already in [metrics] (a sweep tabulates those too); rename or remove one"
                )));
            }
            metrics.push(self.metric("[sweep.metrics]", name, text, recorded)?);
        }
        Ok(Some(Sweep {
            replicates: spec.replicates,
            runs,
            metrics,
        }))
    }

    fn metric(
        &self,
        table: &str,
        name: &str,
        text: &str,
        recorded: &[RecordedVariable],
    ) -> Result<Metric, ExperimentError> {
        let context = format!("{table} {name} = \"{text}\"");
        let kinds: Vec<&str> = MetricKind::ALL.iter().map(|k| k.name()).collect();
        let parsed = text
            .trim()
            .strip_suffix(')')
            .and_then(|t| t.split_once('('));
        let Some((kind, variable)) = parsed else {
            return Err(self.err(format!(
                "{context}: expected \"kind(<instance>.<variable>)\", e.g. \"max(ground.contact.fz)\"; kinds: {}",
                kinds.join(", ")
            )));
        };
        let (kind, variable) = (kind.trim(), variable.trim());
        let Some(kind) = MetricKind::from_name(kind) else {
            return Err(self.err(format!(
                "{context}: unknown metric kind \"{kind}\"{} (valid kinds: {})",
                did_you_mean(kind, kinds.iter().copied()),
                kinds.join(", ")
            )));
        };
        let Some(index) = recorded.iter().position(|r| r.name == variable) else {
            return Err(self.err(format!(
                "{context}: \"{variable}\" is not recorded (metrics are computed from recorded \
                 variables): add it to [record] variables{}",
                did_you_mean(variable, recorded.iter().map(|r| r.name.as_str()))
            )));
        };
        Ok(Metric {
            name: name.to_string(),
            kind,
            recorded: index,
        })
    }
}
