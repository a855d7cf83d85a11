//! The experiment file as written: the TOML schema, loading and `--set` overrides.
//!
//! Nothing here looks at the FMUs; [`Experiment::resolve`](super::Experiment::resolve)
//! checks names, types and units against their model descriptions.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::error::ExperimentError;
use super::names::did_you_mean;
use super::value::{OrderedMap, Value};

/// An experiment file, parsed but not yet checked against the FMUs.
///
/// Fields mirror the file's keys; see `docs/experiment-format.md`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// A label for reports.
    #[serde(default)]
    pub name: Option<String>,
    /// Start time (s), default 0.
    #[serde(default)]
    pub start: f64,
    /// Stop time (s).
    pub stop: f64,
    /// Communication step (s).
    pub step: f64,
    /// The master algorithm, default gauss-seidel.
    #[serde(default)]
    pub algorithm: AlgorithmName,
    #[serde(default)]
    pub algorithm_options: AlgorithmOptions,
    /// Instance name -> FMU, in file order.
    pub instances: OrderedMap<InstanceSpec>,
    #[serde(default)]
    pub connections: Vec<ConnectionSpec>,
    #[serde(default)]
    pub sources: Vec<SourceSpec>,
    /// `None`: record every output of every instance.
    #[serde(default)]
    pub record: Option<RecordSpec>,
    /// `[metrics]`: metric name -> `"kind(<instance>.<variable>)"`, computed from the
    /// recording after every run (`cosim run` prints them; a sweep tabulates them).
    #[serde(default)]
    pub metrics: OrderedMap<String>,
    /// `[realtime]`: pace the run against the wall clock.
    #[serde(default)]
    pub realtime: Option<RealTimeSpec>,
    /// `[[companions]]`: programs `cosim run` starts beside the FMUs (a robot emulator).
    #[serde(default)]
    pub companions: Vec<CompanionSpec>,
    #[serde(default)]
    pub sweep: Option<SweepSpec>,
    /// The experiment file (absolute).
    #[serde(skip)]
    pub(crate) file: PathBuf,
    /// Its directory: relative paths in the file start here.
    #[serde(skip)]
    pub(crate) dir: PathBuf,
    /// `(instance, variable)` of every parameter value set by an override, for messages.
    #[serde(skip)]
    pub(crate) overridden: Vec<(String, String)>,
}

/// The `algorithm` key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlgorithmName {
    /// All instances step from the same old values.
    Jacobi,
    /// Instances step one after the other, each seeing the new outputs of those before.
    #[default]
    GaussSeidel,
    /// Gauss-Seidel repeated within a step (with state rollback) until connected values settle.
    Iterative,
    /// Step-size control by error estimation with rollback.
    Adaptive,
}

impl AlgorithmName {
    pub fn as_str(self) -> &'static str {
        match self {
            AlgorithmName::Jacobi => "jacobi",
            AlgorithmName::GaussSeidel => "gauss-seidel",
            AlgorithmName::Iterative => "iterative",
            AlgorithmName::Adaptive => "adaptive",
        }
    }
}

/// `[algorithm_options]`; which keys apply depends on the algorithm.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlgorithmOptions {
    /// gauss-seidel, iterative: the stepping order (every instance once).
    pub order: Option<Vec<String>>,
    /// iterative: largest change of a connected value between iterations;
    /// adaptive: error tolerance.
    pub tolerance: Option<f64>,
    /// iterative: iterations per step.
    pub max_iterations: Option<u32>,
    /// adaptive: smallest step (s).
    pub min_step: Option<f64>,
    /// adaptive: largest step (s).
    pub max_step: Option<f64>,
}

/// `[instances.<name>]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceSpec {
    /// The `.fmu` file, relative to the experiment file.
    pub fmu: String,
    /// This instance's communication step (s), a whole multiple of the experiment's
    /// `step` (multi-rate, Jacobi only): it steps every `step / experiment step`
    /// communication points, with its inputs sampled there, and its outputs change
    /// when the others reach the end of its step. Default: the experiment's step.
    #[serde(default)]
    pub step: Option<f64>,
    /// How much faster this instance's own time runs than the experiment's (default
    /// 1): it is set up and stepped at `time_scale` x the experiment's times. A
    /// robot rig slowed down 20x for a model is `time_scale = 20` on the robot's
    /// side; rates crossing between the time bases need a connection `gain`.
    #[serde(default = "one")]
    pub time_scale: f64,
    /// The instance talks to hardware (a robot adapter): `cosim run` records what
    /// it returns at every step beside the results (`X.<instance>.recording.csv`),
    /// and `--replay <instance>=<file>` replays it offline. Default false.
    #[serde(default)]
    pub hardware: bool,
    /// Start values of parameters and other variables settable before initialization.
    #[serde(default)]
    pub parameters: OrderedMap<Value>,
}

/// `[[connections]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConnectionSpec {
    /// `<instance>.<output>`.
    pub from: String,
    /// `<instance>.<input>`.
    pub to: String,
    #[serde(default = "one")]
    pub gain: f64,
    #[serde(default)]
    pub offset: f64,
    /// Unit conversion, applied before gain and offset.
    #[serde(default)]
    pub conversion: Option<ConversionSpec>,
}

fn one() -> f64 {
    1.0
}

/// `conversion = { factor, offset }`: `value * factor + offset`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConversionSpec {
    #[serde(default = "one")]
    pub factor: f64,
    #[serde(default)]
    pub offset: f64,
}

/// `[[sources]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// `<instance>.<input>`.
    pub to: String,
    pub signal: SignalSpec,
}

/// A source's `signal = { kind = ..., ... }`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SignalSpec {
    Constant {
        value: f64,
    },
    Step {
        t0: f64,
        #[serde(default)]
        before: f64,
        after: f64,
    },
    Ramp {
        t0: f64,
        t1: f64,
        from: f64,
        to: f64,
    },
    PulseTrain {
        #[serde(default)]
        t0: f64,
        period: f64,
        width: f64,
        #[serde(default)]
        low: f64,
        high: f64,
    },
    CosinePulse {
        t0: f64,
        duration: f64,
        amplitude: f64,
    },
    Table {
        /// CSV file, relative to the experiment file.
        file: String,
        /// Header of the column to use.
        column: String,
    },
}

/// `[record]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Glob patterns over `<instance>.<variable>`; `None`: every output.
    #[serde(default)]
    pub variables: Option<Vec<String>>,
    /// Record every n-th communication step (and the first).
    #[serde(default = "one_u64")]
    pub decimation: u64,
    /// Output file, relative to the experiment file.
    #[serde(default)]
    pub output: Option<String>,
}

fn one_u64() -> u64 {
    1
}

/// `[[companions]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompanionSpec {
    /// The program (relative to the experiment file when it has a `/`) and its arguments.
    pub command: Vec<String>,
    /// Text of the line on its standard error that says it is ready; without it the
    /// run starts at once.
    #[serde(default)]
    pub ready: Option<String>,
    /// How long to wait for that line (s). Default 10.
    #[serde(default = "ten")]
    pub timeout: f64,
}

fn ten() -> f64 {
    10.0
}

/// `[realtime] mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RealTimeMode {
    /// Steps on the grid, each at its absolute deadline `t_wall0 + n step slowdown`.
    #[default]
    Paced,
    /// Each step as long as the wall-clock interval since the previous one started,
    /// over the slow-down (at least one period; at most `max_step`).
    Measured,
}

/// `[realtime]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealTimeSpec {
    /// "paced" (default) or "measured".
    #[serde(default)]
    pub mode: RealTimeMode,
    /// Wall time per simulated time (a rig slowed down 20 x: 20). Default 1.
    #[serde(default = "one")]
    pub slowdown: f64,
    /// Busy-wait this long (s) before each deadline instead of sleeping. Default 200 us
    /// (Linux wakes a sleeping thread some 50-100 us late: its timer slack).
    #[serde(default = "default_busy_wait")]
    pub busy_wait: f64,
    /// Paced mode: "warn" (default), "skip" or "abort" when a step's deadline has passed.
    #[serde(default)]
    pub on_missed: Option<String>,
    /// Paced mode: a step later than this (s) counts as missed. Default 0.
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Measured mode: the longest step (s). Default 10 x step.
    #[serde(default)]
    pub max_step: Option<f64>,
    /// Pin the loop to a CPU, and ask for a real-time scheduling class. Default true
    /// (when the system refuses, the run warns once and carries on).
    #[serde(default = "yes")]
    pub pin_cpu: bool,
    #[serde(default = "yes")]
    pub realtime_class: bool,
}

fn yes() -> bool {
    true
}

fn default_busy_wait() -> f64 {
    200e-6
}

/// `[sweep]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Runs per parameter point, default 1.
    #[serde(default = "one_u32")]
    pub replicates: u32,
    /// `"<instance>.<variable>" = [values]`: every combination.
    #[serde(default)]
    pub grid: OrderedMap<Vec<Value>>,
    /// `"<instance>.<variable>" = [values]`: lists of one length, taken together.
    #[serde(default)]
    pub list: OrderedMap<Vec<Value>>,
    /// Metric name -> `"kind(<instance>.<variable>)"`.
    #[serde(default)]
    pub metrics: OrderedMap<String>,
}

fn one_u32() -> u32 {
    1
}

/// Reads and parses an experiment file. Relative paths in it (FMUs, tables, output)
/// are taken relative to its directory.
pub fn load(path: &Path) -> Result<Experiment, ExperimentError> {
    let text = std::fs::read_to_string(path).map_err(|source| ExperimentError::Read {
        file: path.to_path_buf(),
        source,
    })?;
    Experiment::from_toml(&text, path)
}

impl Experiment {
    /// Reads and parses an experiment file; see [`load`].
    pub fn load(path: &Path) -> Result<Experiment, ExperimentError> {
        load(path)
    }

    /// Parses experiment text; `file` names it in messages and its directory is where
    /// relative paths start (it need not exist).
    pub fn from_toml(text: &str, file: &Path) -> Result<Experiment, ExperimentError> {
        let file = std::path::absolute(file).unwrap_or_else(|_| file.to_path_buf());
        let mut experiment: Experiment = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map(|s| line_column(text, s.start))
                .unwrap_or((1, 1));
            ExperimentError::Syntax {
                file: file.clone(),
                line,
                column,
                message: explain(e.message()),
            }
        })?;
        experiment.dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
        experiment.file = file;
        experiment.check_instance_names()?;
        Ok(experiment)
    }

    /// The experiment file (absolute).
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The directory relative paths start from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Applies a command-line override `instance.variable=value` (the value is parsed
    /// as a boolean, an integer, a float or else a string) as a start value, replacing
    /// the file's; `start=`, `stop=` and `step=` set the times. Names of variables are
    /// checked by [`resolve`](Experiment::resolve).
    pub fn apply_override(&mut self, spec: &str) -> Result<(), ExperimentError> {
        let fail = |message: String| ExperimentError::Override {
            file: self.file.clone(),
            spec: spec.to_string(),
            message,
        };
        let Some((name, text)) = spec.split_once('=') else {
            return Err(fail(
                "expected NAME=VALUE, e.g. --set jumper.hip.fmax=80 or --set stop=0.5".into(),
            ));
        };
        let (name, text) = (name.trim(), text.trim());
        if text.is_empty() {
            return Err(fail(format!(
                "no value after \"{name}=\"; give one, e.g. {name}=1.0"
            )));
        }
        let Some((instance, variable)) = name.split_once('.') else {
            const TIMES: [&str; 3] = ["start", "stop", "step"];
            if !TIMES.contains(&name) {
                return Err(fail(format!(
                    "\"{name}\" is neither a time (start, stop, step) nor \"<instance>.<variable>\"{}",
                    did_you_mean(name, TIMES.iter().copied().chain(self.instances.keys()))
                )));
            }
            let x: f64 = text
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| {
                    fail(format!(
                        "{name} must be a number of seconds, not \"{text}\""
                    ))
                })?;
            match name {
                "start" => self.start = x,
                "stop" => self.stop = x,
                _ => self.step = x,
            }
            return Ok(());
        };
        if variable.is_empty() {
            return Err(fail(format!("no variable name after \"{instance}.\"")));
        }
        let Some(spec_of_instance) = self.instances.get_mut(instance) else {
            return Err(fail(format!(
                "unknown instance \"{instance}\"{} (the file's instances: {})",
                did_you_mean(instance, self.instances.keys()),
                self.instances.keys().collect::<Vec<_>>().join(", ")
            )));
        };
        spec_of_instance
            .parameters
            .insert(variable.to_string(), Value::parse_override(text));
        let key = (instance.to_string(), variable.to_string());
        if !self.overridden.contains(&key) {
            self.overridden.push(key);
        }
        Ok(())
    }

    /// Instance names are split from variable names at the first dot, so they must not
    /// contain one.
    fn check_instance_names(&self) -> Result<(), ExperimentError> {
        if self.instances.is_empty() {
            return Err(ExperimentError::Invalid {
                file: self.file.clone(),
                message: "no instances; add at least one [instances.<name>] table with fmu = \"<file>.fmu\""
                    .into(),
            });
        }
        for name in self.instances.keys() {
            let valid = !name.is_empty()
                && name
                    .chars()
                    .all(|c| c.is_alphanumeric() || c == '_' || c == '-');
            if !valid {
                return Err(ExperimentError::Invalid {
                    file: self.file.clone(),
                    message: format!(
                        "instance name \"{name}\" in [instances] may only contain letters, digits, \
                         '_' and '-' (a dot would be read as the start of a variable name); rename it"
                    ),
                });
            }
        }
        Ok(())
    }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Rewrites serde's schema messages into ones that say what to do: an unknown key or
/// value gets the nearest valid one.
fn explain(message: &str) -> String {
    // serde: "unknown field `x`, expected one of `a`, `b`" / "unknown variant `x`, expected `a` or `b`".
    let quoted: Vec<&str> = message.split('`').skip(1).step_by(2).collect();
    let rewrite = |what: &str, plural: &str| {
        let (unknown, valid) = quoted.split_first().map_or(("", &[][..]), |(u, v)| (*u, v));
        if valid.is_empty() {
            format!("unknown {what} \"{unknown}\": none are allowed here; remove it")
        } else {
            format!(
                "unknown {what} \"{unknown}\"{} (valid {plural}: {})",
                did_you_mean(unknown, valid.iter().copied()),
                valid.join(", ")
            )
        }
    };
    if message.starts_with("unknown field") {
        rewrite("key", "keys here")
    } else if message.starts_with("unknown variant") {
        rewrite("value", "values")
    } else if let Some(rest) = message.strip_prefix("missing field ") {
        format!("missing key {}; add it", rest.replace('`', "\""))
    } else {
        message.trim_end().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "stop = 1.0\nstep = 0.1\n[instances.a]\nfmu = \"a.fmu\"\n";

    fn parse(text: &str) -> Result<Experiment, ExperimentError> {
        Experiment::from_toml(text, Path::new("/x/exp.toml"))
    }

    #[test]
    fn minimal_file_has_defaults() {
        let e = parse(MINIMAL).unwrap();
        assert_eq!(e.start, 0.0);
        assert_eq!(e.algorithm, AlgorithmName::GaussSeidel);
        assert!(e.connections.is_empty() && e.sources.is_empty());
        assert!(e.record.is_none() && e.sweep.is_none());
        assert_eq!(e.dir(), Path::new("/x"));
    }

    #[test]
    fn line_and_column_of_errors() {
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        assert_eq!(line_column("ab", 0), (1, 1));
        let err = parse(
            "stop = 1.0\nstep = 0.1\nalgoritm = \"jacobi\"\n[instances.a]\nfmu = \"a.fmu\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.starts_with(
                "/x/exp.toml:3:1: unknown key \"algoritm\"; did you mean \"algorithm\"?"
            ),
            "{err}"
        );
    }

    #[test]
    fn signals_parse_with_defaults_and_reject_unknown_keys() {
        let text = format!(
            "{MINIMAL}[[sources]]\nto = \"a.u\"\nsignal = {{ kind = \"step\", t0 = 1, after = 2 }}\n"
        );
        let e = parse(&text).unwrap();
        assert_eq!(
            e.sources[0].signal,
            SignalSpec::Step {
                t0: 1.0,
                before: 0.0,
                after: 2.0
            }
        );
        let text = format!(
            "{MINIMAL}[[sources]]\nto = \"a.u\"\nsignal = {{ kind = \"step\", t0 = 1, after = 2, afterr = 3 }}\n"
        );
        let err = parse(&text).unwrap_err().to_string();
        assert!(
            err.contains("unknown key \"afterr\"; did you mean \"after\"?"),
            "{err}"
        );
        let text =
            format!("{MINIMAL}[[sources]]\nto = \"a.u\"\nsignal = {{ kind = \"stp\", t0 = 1 }}\n");
        let err = parse(&text).unwrap_err().to_string();
        assert!(
            err.contains("unknown value \"stp\"; did you mean \"step\"?"),
            "{err}"
        );
    }

    #[test]
    fn instance_names_without_dots() {
        let err =
            parse("stop = 1.0\nstep = 0.1\n[instances.\"a.b\"]\nfmu = \"a.fmu\"\n").unwrap_err();
        assert!(err.to_string().contains("instance name \"a.b\""), "{err}");
        let err = parse("stop = 1.0\nstep = 0.1\ninstances = {}\n").unwrap_err();
        assert!(err.to_string().contains("no instances"), "{err}");
    }

    #[test]
    fn missing_key_says_add_it() {
        let err = parse("stop = 1.0\n[instances.a]\nfmu = \"a.fmu\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing key \"step\"; add it"), "{err}");
    }

    #[test]
    fn instances_keep_file_order() {
        let e = parse("stop = 1.0\nstep = 0.1\n[instances.zeta]\nfmu = \"z.fmu\"\n[instances.alpha]\nfmu = \"a.fmu\"\n")
            .unwrap();
        assert_eq!(e.instances.keys().collect::<Vec<_>>(), ["zeta", "alpha"]);
    }
}
