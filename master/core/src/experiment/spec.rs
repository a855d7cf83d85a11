//! The experiment as data: which FMUs to instantiate, how they are wired, what
//! drives their inputs, what to record and compute, how to pace the run. Built in
//! code with the builder methods of [`Experiment`] and [`InstanceSpec`], or read
//! from an experiment file (the `cosim` crate reads TOML into these types: the
//! serde attributes here are the file's schema, `docs/experiment-format.md`).
//!
//! Nothing here looks at the FMUs; [`Experiment::resolve`](super::Experiment::resolve)
//! checks names, types and units against their model descriptions.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use super::error::ExperimentError;
use super::names::did_you_mean;
use super::value::{OrderedMap, Value};
use crate::model::LinkedModel;

/// An experiment, not yet checked against the FMUs.
///
/// Fields mirror the experiment file's keys (`docs/experiment-format.md`); the
/// builder methods set them in code:
///
/// ```
/// use cosim_core::experiment::{AlgorithmName, Experiment, InstanceSpec, SignalSpec};
///
/// let experiment = Experiment::new(0.0, 0.2, 1e-4)
///     .named("jump")
///     .algorithm(AlgorithmName::Jacobi)
///     .instance("jumper", InstanceSpec::fmu("target/fmus/jumper.fmu").parameter("tip_height0", 0.0014))
///     .instance("ground", InstanceSpec::fmu("target/fmus/substrate.fmu").parameter("preset", 0))
///     .connect("jumper.tip.z", "ground.foot.z")
///     .source("jumper.u_hip", SignalSpec::Step { t0: 0.05, before: 0.0, after: 1.0 })
///     .record(["jumper.com.z", "ground.contact.*"])
///     .metric("height_m", "final(jumper.jump.height)");
/// assert_eq!(experiment.instances.len(), 2);
/// ```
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
    /// Wall-clock seconds within which every communication step (and the
    /// initialization) must complete, else `cosim run` stops, naming the instance
    /// that hangs (exit 5). Default: none.
    #[serde(default)]
    pub step_timeout: Option<f64>,
    /// What messages call the experiment: its file (absolute), or for one built in
    /// code `experiment "<name>"`.
    #[serde(skip)]
    pub(crate) file: PathBuf,
    /// Relative paths (FMUs, tables, output) start here.
    #[serde(skip)]
    pub(crate) dir: PathBuf,
    /// The files `file` extends (`extends = ...`), nearest first.
    #[serde(skip)]
    pub(crate) extends: Vec<PathBuf>,
    /// `(instance, variable, origin)` of every parameter value set from elsewhere
    /// than the experiment itself (`--set`, a sweep), for messages.
    #[serde(skip)]
    pub(crate) origins: Vec<(String, String, String)>,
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
    /// jacobi: step the instances in parallel worker threads ("always"), one after
    /// the other ("never"), or whichever measures faster in the run ("auto", default).
    pub parallel: Option<crate::algorithm::Parallel>,
}

/// Where an instance's model comes from.
#[derive(Clone)]
pub enum Fmu {
    /// An `.fmu` file or unpacked FMU folder (relative to the experiment's folder).
    File(PathBuf),
    /// A model linked into this program, run in process without a binary
    /// ([`crate::model`]).
    Linked(Arc<dyn LinkedModel>),
}

impl Fmu {
    /// The file, for one that is a file.
    pub fn file(&self) -> Option<&Path> {
        match self {
            Fmu::File(p) => Some(p),
            Fmu::Linked(_) => None,
        }
    }

    /// How messages name it.
    pub fn display(&self) -> String {
        match self {
            Fmu::File(p) => p.display().to_string(),
            Fmu::Linked(m) => format!("{} (linked in process)", m.model_identifier()),
        }
    }
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fmu::File(p) => f.debug_tuple("File").field(p).finish(),
            Fmu::Linked(m) => f
                .debug_tuple("Linked")
                .field(&m.model_identifier())
                .finish(),
        }
    }
}

impl PartialEq for Fmu {
    fn eq(&self, other: &Fmu) -> bool {
        match (self, other) {
            (Fmu::File(a), Fmu::File(b)) => a == b,
            (Fmu::Linked(a), Fmu::Linked(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}

impl<'de> Deserialize<'de> for Fmu {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d).map(|s| Fmu::File(PathBuf::from(s)))
    }
}

impl From<&str> for Fmu {
    fn from(path: &str) -> Fmu {
        Fmu::File(PathBuf::from(path))
    }
}

impl From<PathBuf> for Fmu {
    fn from(path: PathBuf) -> Fmu {
        Fmu::File(path)
    }
}

impl From<&Path> for Fmu {
    fn from(path: &Path) -> Fmu {
        Fmu::File(path.to_path_buf())
    }
}

/// `[instances.<name>]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceSpec {
    /// The `.fmu` file, relative to the experiment file (or a linked model).
    pub fmu: Fmu,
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
    /// Where the FMU runs: in the master's process (`"none"`, the default) or in a
    /// worker process of its own (`"process"`), so that a crash in it ends the run
    /// with a message instead of killing the master.
    #[serde(default)]
    pub isolation: Isolation,
}

/// `isolation` of an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Isolation {
    /// In the master's process.
    #[default]
    None,
    /// In a worker process of its own ([`crate::isolation`]).
    Process,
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

impl Default for RecordSpec {
    fn default() -> Self {
        RecordSpec {
            variables: None,
            decimation: 1,
            output: None,
        }
    }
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
    /// The largest share of the steps that may be late (paced: a missed deadline;
    /// measured: a step capped at max_step) for the run to have kept real time.
    /// Default 0.01. A run that did not keep it is still written in full, says so,
    /// and `cosim run` exits with 4.
    #[serde(default)]
    pub max_missed: Option<f64>,
}

fn yes() -> bool {
    true
}

fn default_busy_wait() -> f64 {
    200e-6
}

impl Default for RealTimeSpec {
    fn default() -> Self {
        RealTimeSpec {
            mode: RealTimeMode::Paced,
            slowdown: 1.0,
            busy_wait: default_busy_wait(),
            on_missed: None,
            tolerance: None,
            max_step: None,
            pin_cpu: true,
            realtime_class: true,
            max_missed: None,
        }
    }
}

impl RealTimeSpec {
    /// Paced at absolute deadlines, `slowdown` s of wall time per s of simulated time.
    pub fn paced(slowdown: f64) -> Self {
        RealTimeSpec {
            slowdown,
            ..RealTimeSpec::default()
        }
    }

    /// Measured intervals (each step the wall-clock interval over the slow-down).
    pub fn measured(slowdown: f64, max_step: Option<f64>) -> Self {
        RealTimeSpec {
            mode: RealTimeMode::Measured,
            slowdown,
            max_step,
            ..RealTimeSpec::default()
        }
    }
}

impl InstanceSpec {
    /// An instance of the FMU `fmu` (relative to the experiment's folder) or of a
    /// linked model ([`crate::model::linked`]).
    pub fn fmu(fmu: impl Into<Fmu>) -> InstanceSpec {
        InstanceSpec {
            fmu: fmu.into(),
            step: None,
            time_scale: 1.0,
            hardware: false,
            parameters: OrderedMap::default(),
            isolation: Isolation::None,
        }
    }

    /// A start value (parameter or other variable settable before initialization).
    pub fn parameter(mut self, name: &str, value: impl Into<Value>) -> InstanceSpec {
        self.parameters.insert(name.to_string(), value.into());
        self
    }

    /// Its own communication step (s), a whole multiple of the experiment's.
    pub fn step(mut self, step: f64) -> InstanceSpec {
        self.step = Some(step);
        self
    }

    /// Its own time runs `scale` times faster than the experiment's.
    pub fn time_scale(mut self, scale: f64) -> InstanceSpec {
        self.time_scale = scale;
        self
    }

    /// It talks to hardware: recorded at every step, replayable.
    pub fn hardware(mut self, hardware: bool) -> InstanceSpec {
        self.hardware = hardware;
        self
    }

    /// Where it runs: in process, or in a worker process of its own.
    pub fn isolation(mut self, isolation: Isolation) -> InstanceSpec {
        self.isolation = isolation;
        self
    }
}

impl ConnectionSpec {
    /// `to = from`.
    pub fn new(from: &str, to: &str) -> ConnectionSpec {
        ConnectionSpec {
            from: from.to_string(),
            to: to.to_string(),
            gain: 1.0,
            offset: 0.0,
            conversion: None,
        }
    }

    pub fn gain(mut self, gain: f64) -> ConnectionSpec {
        self.gain = gain;
        self
    }

    pub fn offset(mut self, offset: f64) -> ConnectionSpec {
        self.offset = offset;
        self
    }

    /// A unit conversion `value * factor + offset`, applied before gain and offset.
    pub fn conversion(mut self, factor: f64, offset: f64) -> ConnectionSpec {
        self.conversion = Some(ConversionSpec { factor, offset });
        self
    }
}

impl Experiment {
    /// An experiment from `start` to `stop` with communication step `step` (s), no
    /// instances yet. Relative paths start in the current directory (see
    /// [`Experiment::in_dir`]); messages call it `experiment`.
    pub fn new(start: f64, stop: f64, step: f64) -> Experiment {
        Experiment {
            name: None,
            start,
            stop,
            step,
            algorithm: AlgorithmName::default(),
            algorithm_options: AlgorithmOptions::default(),
            instances: OrderedMap::default(),
            connections: Vec::new(),
            sources: Vec::new(),
            record: None,
            metrics: OrderedMap::default(),
            realtime: None,
            companions: Vec::new(),
            step_timeout: None,
            file: PathBuf::from("experiment"),
            dir: PathBuf::from("."),
            extends: Vec::new(),
            origins: Vec::new(),
        }
    }

    /// Names the files this experiment's file extends, nearest first (their
    /// SHA-256 go into the provenance of its results, beside the file's own).
    pub fn extending(mut self, files: Vec<PathBuf>) -> Experiment {
        self.extends = files;
        self
    }

    /// The files this experiment's file extends, nearest first.
    pub fn extends(&self) -> &[PathBuf] {
        &self.extends
    }

    /// What messages call the experiment and where its relative paths start: the
    /// file it was read from (made absolute), whose folder is that start.
    pub fn from_file(mut self, file: &Path) -> Experiment {
        let file = std::path::absolute(file).unwrap_or_else(|_| file.to_path_buf());
        self.dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
        self.file = file;
        self
    }

    /// Relative paths start in `dir`.
    pub fn in_dir(mut self, dir: impl Into<PathBuf>) -> Experiment {
        self.dir = dir.into();
        self
    }

    /// A label for reports (and for messages, if not read from a file).
    pub fn named(mut self, name: &str) -> Experiment {
        self.name = Some(name.to_string());
        if self.file == Path::new("experiment") || self.file.starts_with("experiment \"") {
            self.file = PathBuf::from(format!("experiment \"{name}\""));
        }
        self
    }

    pub fn algorithm(mut self, algorithm: AlgorithmName) -> Experiment {
        self.algorithm = algorithm;
        self
    }

    pub fn algorithm_options(mut self, options: AlgorithmOptions) -> Experiment {
        self.algorithm_options = options;
        self
    }

    /// Adds (or replaces) the instance `name`.
    pub fn instance(mut self, name: &str, spec: InstanceSpec) -> Experiment {
        self.instances.insert(name.to_string(), spec);
        self
    }

    /// Connects output `from` to input `to` (`"<instance>.<variable>"`).
    pub fn connect(self, from: &str, to: &str) -> Experiment {
        self.connection(ConnectionSpec::new(from, to))
    }

    /// Adds a connection with its gain, offset or conversion.
    pub fn connection(mut self, connection: ConnectionSpec) -> Experiment {
        self.connections.push(connection);
        self
    }

    /// Drives input `to` with a signal.
    pub fn source(mut self, to: &str, signal: SignalSpec) -> Experiment {
        self.sources.push(SourceSpec {
            to: to.to_string(),
            signal,
        });
        self
    }

    /// Records these variables (glob patterns over `"<instance>.<variable>"`); an
    /// empty list records nothing. Without it every output is recorded.
    pub fn record<S: AsRef<str>>(mut self, patterns: impl IntoIterator<Item = S>) -> Experiment {
        let record = self.record.get_or_insert_with(RecordSpec::default);
        record.variables = Some(
            patterns
                .into_iter()
                .map(|p| p.as_ref().to_string())
                .collect(),
        );
        self
    }

    /// Records every `n`-th communication step (and the first).
    pub fn decimation(mut self, n: u64) -> Experiment {
        self.record
            .get_or_insert_with(RecordSpec::default)
            .decimation = n;
        self
    }

    /// The results file (relative to the experiment's folder).
    pub fn output(mut self, file: &str) -> Experiment {
        self.record.get_or_insert_with(RecordSpec::default).output = Some(file.to_string());
        self
    }

    /// A metric computed from the recording: `"kind(<instance>.<variable>)"`.
    pub fn metric(mut self, name: &str, definition: &str) -> Experiment {
        self.metrics
            .insert(name.to_string(), definition.to_string());
        self
    }

    /// Paces the run against the wall clock.
    pub fn realtime(mut self, realtime: RealTimeSpec) -> Experiment {
        self.realtime = Some(realtime);
        self
    }

    /// A program to start beside the FMUs (a robot emulator).
    pub fn companion(mut self, companion: CompanionSpec) -> Experiment {
        self.companions.push(companion);
        self
    }

    /// What messages call the experiment (its file, or `experiment "<name>"`).
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The directory relative paths start from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
    /// Drives inputs from a CSV table in fmpy's layout (time first, then one
    /// column per input by name): a table source per column, to the input the
    /// column names (`<instance>.<input>`, or, with `instance`, the column's name
    /// within it, as for an FMU run alone). Continuous Reals are interpolated
    /// linearly, other inputs held.
    pub fn input_table(&mut self, file: &Path, instance: Option<&str>) -> Result<(), String> {
        let fail = |m: String| format!("input table {}: {m}", file.display());
        let absolute = std::path::absolute(file).map_err(|e| fail(e.to_string()))?;
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_path(&absolute)
            .map_err(|e| fail(e.to_string()))?;
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| fail(e.to_string()))?
            .iter()
            .map(str::to_owned)
            .collect();
        if header.len() < 2 {
            return Err(fail(
                "the header names no input: time first, then one column per input".into(),
            ));
        }
        for column in &header[1..] {
            let to = match instance {
                Some(i) => format!("{i}.{column}"),
                None => column.clone(),
            };
            self.sources.push(SourceSpec {
                to,
                signal: SignalSpec::Table {
                    file: absolute.to_string_lossy().into_owned(),
                    column: column.clone(),
                },
            });
        }
        Ok(())
    }

    /// Sets a value before the run: `"<instance>.<variable>"` gets a start value
    /// (replacing the experiment's), `start`, `stop` and `step` set the times.
    /// Variable names and types are checked by [`resolve`](Experiment::resolve).
    pub fn set(&mut self, name: &str, value: impl Into<Value>) -> Result<(), ExperimentError> {
        self.set_from(name, value.into(), "set")
    }

    /// [`Experiment::set`], saying in messages where the value came from (e.g.
    /// `--set` or `[sweep.grid] "jumper.hip.fmax"`).
    pub fn set_from(
        &mut self,
        name: &str,
        value: Value,
        origin: &str,
    ) -> Result<(), ExperimentError> {
        let fail = |message: String| ExperimentError::Override {
            file: self.file.clone(),
            spec: format!("{name}={value}"),
            origin: origin.to_string(),
            message,
        };
        let name = name.trim();
        let Some((instance, variable)) = name.split_once('.') else {
            const TIMES: [&str; 3] = ["start", "stop", "step"];
            if !TIMES.contains(&name) {
                return Err(fail(format!(
                    "\"{name}\" is neither a time (start, stop, step) nor \"<instance>.<variable>\"{}",
                    did_you_mean(name, TIMES.iter().copied().chain(self.instances.keys()))
                )));
            }
            let x = match value {
                Value::Real(x) if x.is_finite() => x,
                Value::Integer(i) => f64::from(i),
                ref other => {
                    return Err(fail(format!(
                        "{name} must be a number of seconds, not {}",
                        other.describe()
                    )));
                }
            };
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
                "unknown instance \"{instance}\"{} (the experiment's instances: {})",
                did_you_mean(instance, self.instances.keys()),
                self.instances.keys().collect::<Vec<_>>().join(", ")
            )));
        };
        spec_of_instance
            .parameters
            .insert(variable.to_string(), value);
        self.origins
            .retain(|(i, v, _)| !(i == instance && v == variable));
        self.origins.push((
            instance.to_string(),
            variable.to_string(),
            origin.to_string(),
        ));
        Ok(())
    }

    /// Where the start value of `instance.variable` came from, if not the
    /// experiment itself.
    pub(crate) fn origin_of(&self, instance: &str, variable: &str) -> Option<&str> {
        self.origins
            .iter()
            .find(|(i, v, _)| i == instance && v == variable)
            .map(|(_, _, o)| o.as_str())
    }

    /// Instance names are split from variable names at the first dot, so they must
    /// not contain one; an experiment needs at least one instance.
    pub fn check_instance_names(&self) -> Result<(), ExperimentError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn minimal() -> Experiment {
        Experiment::new(0.0, 1.0, 0.1).instance("a", InstanceSpec::fmu("a.fmu"))
    }

    #[test]
    fn set_takes_times_and_start_values_and_names_mistakes() {
        let mut e = minimal();
        e.set("stop", 0.5).unwrap();
        assert_eq!(e.stop, 0.5);
        e.set("a.gain", 2).unwrap();
        assert_eq!(
            e.instances.get("a").unwrap().parameters.get("gain"),
            Some(&Value::Integer(2))
        );
        assert_eq!(e.origin_of("a", "gain"), Some("set"));
        let err = e.set("b.gain", 1.0).unwrap_err().to_string();
        assert!(err.contains("unknown instance \"b\""), "{err}");
        let err = e.set("stpo", 1.0).unwrap_err().to_string();
        assert!(err.contains("did you mean \"stop\"?"), "{err}");
        let err = e.set("stop", "soon").unwrap_err().to_string();
        assert!(err.contains("must be a number of seconds"), "{err}");
    }

    #[test]
    fn instance_names_without_dots() {
        let e = Experiment::new(0.0, 1.0, 0.1).instance("a.b", InstanceSpec::fmu("a.fmu"));
        let err = e.check_instance_names().unwrap_err();
        assert!(err.to_string().contains("instance name \"a.b\""), "{err}");
        let err = Experiment::new(0.0, 1.0, 0.1)
            .check_instance_names()
            .unwrap_err();
        assert!(err.to_string().contains("no instances"), "{err}");
    }

    #[test]
    fn a_named_experiment_is_named_in_messages() {
        let e = Experiment::new(0.0, 1.0, 0.1).named("rig");
        assert_eq!(e.file(), Path::new("experiment \"rig\""));
        let e = minimal().from_file(Path::new("/x/exp.toml")).named("rig");
        assert_eq!(e.file(), Path::new("/x/exp.toml"));
        assert_eq!(e.dir(), Path::new("/x"));
    }
}
