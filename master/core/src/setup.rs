//! From an [`Experiment`] to sessions: load the FMUs (once per file, even if
//! instantiated twice), resolve the experiment against their descriptions, check
//! what their capability flags rule out; each [`Setup::session`] then instantiates
//! and wires fresh instances.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::algorithm::{self, Adaptive, Algorithm, GaussSeidel, Iterative, Jacobi, RunError};
use crate::companion::Companion;
use crate::description::{BaseType, Causality, ModelDescription, VariableKind};
use crate::execution::RunFailure;
use crate::experiment::did_you_mean;
use crate::experiment::{self, Experiment, ExperimentError, Fmu, ResolvedExperiment, Value};
use crate::fmu::{self, ArchiveError, CallError, Fmi2Instance, LoadedFmu, LogRecord, LogSink};
use crate::model::LinkedModel;
use crate::observer::Column;
use crate::realtime::{FreeRunning, Measured, Paced, Pacer, PacingMode};
use crate::recording::{
    Identity, Recorded, Recording, RecordingError, RecordingHandle, ReplayHandle, ReplaySchedule,
    ReplaySlave, Variables,
};
use crate::scaled::TimeScaled;
use crate::session::{Reals, Session, Variable};
use crate::slave::{FmuSlave, Slave, SlaveError};
use crate::system::{self, Port, PortType, Probe, System};
use crate::time::TimeGrid;
use crate::traced::Traced;

/// Why an experiment could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Experiment(#[from] ExperimentError),
    #[error("instance '{instance}' ({fmu}): {source}")]
    Fmu {
        instance: String,
        fmu: PathBuf,
        source: ArchiveError,
    },
    #[error("{0}")]
    Instantiate(#[from] CallError),
    #[error("{0}")]
    Slave(#[from] SlaveError),
    #[error("{0}")]
    Setup(String),
    #[error("{0}")]
    Recording(#[from] RecordingError),
    #[error("initialization failed: {0}")]
    Initialization(RunError),
    #[error("{0}")]
    Run(Box<RunFailure>),
}

impl Error {
    /// The failed call into an instance behind this error, if one is.
    pub fn slave_error(&self) -> Option<&SlaveError> {
        match self {
            Error::Slave(e) => Some(e),
            Error::Initialization(RunError::Slave(e)) => Some(e),
            Error::Run(f) => match &f.error {
                RunError::Slave(e) => Some(e),
                _ => None,
            },
            _ => None,
        }
    }

    /// Whether the input was at fault (bad experiment or FMU) rather than the run.
    pub fn is_input_error(&self) -> bool {
        !matches!(
            self,
            Error::Run(_) | Error::Initialization(_) | Error::Slave(_)
        )
    }
}

/// An instance swapped for its recording (`cosim run --replay`).
#[derive(Debug, Clone)]
pub struct Replay {
    pub instance: String,
    pub recording: Recording,
}

/// How to set up and run.
#[derive(Debug, Clone)]
pub struct SessionOptions {
    /// Where `.fmu` files are unpacked.
    pub cache_dir: PathBuf,
    /// Log every FMI call with its arguments and status (`--fmi-log`).
    pub fmi_log: bool,
    /// Ask FMUs for their debug log messages (`loggingOn`).
    pub fmu_debug_log: bool,
    /// Instances answered from recordings instead of being instantiated: the run
    /// takes its steps from them, is not paced and starts no companions.
    pub replays: Vec<Replay>,
    /// Start the experiment's `[[companions]]` with each session (default true).
    pub companions: bool,
    /// Refuse FMUs whose model description has warnings too (`--strict`), not only
    /// errors.
    pub strict: bool,
}

impl Default for SessionOptions {
    fn default() -> Self {
        SessionOptions {
            cache_dir: default_cache_dir(),
            fmi_log: false,
            fmu_debug_log: false,
            replays: Vec::new(),
            companions: true,
            strict: false,
        }
    }
}

/// `$XDG_CACHE_HOME/cosim` or `~/.cache/cosim`, else the temp dir.
pub fn default_cache_dir() -> PathBuf {
    std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("cosim")
}

/// Routes an FMU's log messages to `tracing`.
pub fn tracing_sink() -> LogSink {
    Arc::new(|r: &LogRecord| match r.status {
        fmi2::Status::Error | fmi2::Status::Fatal => tracing::error!(target: "fmu", "{r}"),
        fmi2::Status::Warning | fmi2::Status::Discard => tracing::warn!(target: "fmu", "{r}"),
        _ => tracing::debug!(target: "fmu", "{r}"),
    })
}

/// What an instance is made from.
enum Source {
    /// A loaded FMU.
    Fmu(LoadedFmu),
    /// An FMU read for its model description only: every instance of it is replayed
    /// from a recording, so its binary is neither loaded nor needed.
    Described(ModelDescription),
    /// A model linked into this program.
    Linked(Arc<dyn LinkedModel>, ModelDescription),
}

impl Source {
    fn description(&self) -> &ModelDescription {
        match self {
            Source::Fmu(f) => &f.description,
            Source::Described(d) | Source::Linked(_, d) => d,
        }
    }
}

/// The models of an experiment, each loaded once even if instantiated twice.
struct Models {
    sources: Vec<Source>,
    /// Instance name -> index into `sources`, in experiment order.
    instances: Vec<(String, usize)>,
}

impl Models {
    fn load(
        exp: &Experiment,
        cache_dir: &Path,
        replayed: &[&str],
        strict: bool,
    ) -> Result<Models, Error> {
        let mut sources: Vec<Source> = Vec::new();
        let mut keys: Vec<Fmu> = Vec::new();
        let mut instances = Vec::new();
        let fmus: Vec<(&str, Fmu)> = exp
            .instances
            .iter()
            .map(|(name, spec)| {
                let fmu = match &spec.fmu {
                    Fmu::File(p) => Fmu::File(exp.dir().join(p)),
                    linked => linked.clone(),
                };
                (name, fmu)
            })
            .collect();
        for (name, fmu) in &fmus {
            if let Some(k) = keys.iter().position(|k| k == fmu) {
                instances.push((name.to_string(), k));
                continue;
            }
            let source = match fmu {
                Fmu::File(path) => {
                    let fail = |source| Error::Fmu {
                        instance: name.to_string(),
                        fmu: path.clone(),
                        source,
                    };
                    let only_replayed = fmus
                        .iter()
                        .filter(|(_, f)| f == fmu)
                        .all(|(n, _)| replayed.contains(n));
                    let source = if only_replayed {
                        let (_, description) =
                            fmu::load_description(path, cache_dir).map_err(fail)?;
                        Source::Described(description)
                    } else {
                        Source::Fmu(fmu::load(path, cache_dir).map_err(fail)?)
                    };
                    let description = match &source {
                        Source::Described(d) => d,
                        Source::Fmu(f) => &f.description,
                        Source::Linked(..) => unreachable!("a file"),
                    };
                    // Once per FMU: incompleteness fmpy tolerates runs, said here.
                    let warnings = fmu::description_warnings(description);
                    if strict && !warnings.is_empty() {
                        return Err(fail(fmu::ArchiveError::InvalidDescription {
                            file: description.file.clone(),
                            problems: warnings,
                        }));
                    }
                    for w in &warnings {
                        tracing::warn!(
                            "{w} (a warning: the FMU runs; --strict refuses it; docs/fmu-checks.md lists the checks)"
                        );
                    }
                    source
                }
                Fmu::Linked(model) => {
                    let description = model.description().map_err(|e| {
                        Error::Setup(format!("instance '{name}': linked model {e}"))
                    })?;
                    Source::Linked(model.clone(), description)
                }
            };
            keys.push(fmu.clone());
            sources.push(source);
            instances.push((name.to_string(), sources.len() - 1));
        }
        Ok(Models { sources, instances })
    }

    fn source(&self, instance: &str) -> Option<&Source> {
        let (_, k) = self.instances.iter().find(|(n, _)| n == instance)?;
        self.sources.get(*k)
    }

    fn description(&self, instance: &str) -> Option<&ModelDescription> {
        self.source(instance).map(Source::description)
    }
}

/// An experiment with its FMUs loaded and resolved against them: everything up to
/// instantiation, done once. [`Setup::session`] makes a fresh [`Session`] from it,
/// as often as wanted (a sweep's runs, a robot's sessions).
pub struct Setup {
    inner: Arc<Shared>,
}

/// What a setup's sessions share.
pub(crate) struct Shared {
    pub(crate) resolved: ResolvedExperiment,
    models: Models,
    pub(crate) options: SessionOptions,
    pub(crate) grid: TimeGrid,
    pub(crate) experiment_name: String,
    /// The Gauss-Seidel order was given in the experiment (else derived).
    order_given: bool,
    companions: Vec<experiment::CompanionSpec>,
    dir: PathBuf,
    replays: Vec<(String, Arc<Recording>)>,
    /// `step_timeout`: isolated instances are stopped when a call takes longer
    /// (isolation being Unix's, not read elsewhere).
    #[cfg_attr(not(unix), allow(dead_code))]
    step_timeout: Option<std::time::Duration>,
}

impl Shared {
    /// A variable by its name `"<instance>.<variable>"`.
    pub(crate) fn variable(&self, name: &str) -> Result<Variable, Error> {
        let resolved = &self.resolved;
        let fail = |message: String| {
            Error::Experiment(ExperimentError::Invalid {
                file: resolved.file.clone(),
                message,
            })
        };
        let names = || resolved.instances.iter().map(|i| i.name.as_str());
        let Some((inst, var)) = name.split_once('.') else {
            return Err(fail(format!(
                "\"{name}\" is not \"<instance>.<variable>\"{}",
                did_you_mean(name, names())
            )));
        };
        let Some(i) = resolved.instance_index(inst) else {
            return Err(fail(format!(
                "unknown instance \"{inst}\"{} (the instances: {})",
                did_you_mean(inst, names()),
                names().collect::<Vec<_>>().join(", ")
            )));
        };
        let md = self.description(i);
        let v = md.variable(var).ok_or_else(|| {
            fail(format!(
                "unknown variable \"{var}\" of instance \"{inst}\"{}",
                did_you_mean(var, md.variables.iter().map(|v| v.name.as_str()))
            ))
        })?;
        Ok(Variable {
            instance: i,
            vr: v.value_reference,
            base_type: v.kind.base_type(),
        })
    }

    /// Real variables of one instance as one group, for [`Session::get_reals`] and
    /// [`Session::set_reals`] (one FMI call each, no lookup, no allocation).
    pub(crate) fn reals(&self, names: &[&str]) -> Result<Reals, Error> {
        let mut instance: Option<usize> = None;
        let mut vrs = Vec::new();
        for name in names {
            let v = self.variable(name)?;
            if v.base_type != BaseType::Real {
                return Err(Error::Setup(format!("{name} is not a Real variable")));
            }
            if let Some(i) = instance.filter(|&i| i != v.instance) {
                let first: &str = &self.resolved.instances[i].name;
                return Err(Error::Setup(format!(
                    "{name}: a group of Reals belongs to one instance ({first})"
                )));
            }
            instance = Some(v.instance);
            vrs.push(v.vr);
        }
        Ok(Reals {
            instance: instance.unwrap_or_default(),
            vrs,
        })
    }

    /// Whether no instance is replayed.
    pub(crate) fn replays_none(&self) -> bool {
        self.replays.is_empty()
    }

    /// The model description of instance `i`.
    pub(crate) fn description(&self, i: usize) -> &ModelDescription {
        self.models
            .description(&self.resolved.instances[i].name)
            .expect("every resolved instance has a model")
    }
}

/// The output a hardware instance reports its last round trip in (the adapter FMUs').
pub const ROUND_TRIP: &str = "link.round_trip";

impl Setup {
    /// Loads the experiment's FMUs (unpacked into `options.cache_dir`), resolves the
    /// experiment against them and checks it can run; every mistake in the
    /// experiment is reported here, before anything is instantiated.
    pub fn new(exp: &Experiment, options: &SessionOptions) -> Result<Setup, Error> {
        exp.check_instance_names()?;
        let names = || {
            exp.instances
                .keys()
                .map(|n| format!("'{n}'"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        for r in &options.replays {
            if exp.instances.get(&r.instance).is_none() {
                return Err(Error::Setup(format!(
                    "--replay {}=...: the experiment has no instance '{}' (its instances: {})",
                    r.instance,
                    r.instance,
                    names()
                )));
            }
        }
        let replayed: Vec<&str> = options
            .replays
            .iter()
            .map(|r| r.instance.as_str())
            .collect();
        let models = Models::load(exp, &options.cache_dir, &replayed, options.strict)?;
        let descriptions = models
            .instances
            .iter()
            .filter_map(|(n, _)| Some((n.clone(), models.description(n)?)))
            .collect::<BTreeMap<_, _>>();
        let mut resolved = exp.resolve(&descriptions)?;
        slowdown_from_realtime(&models, &mut resolved)?;
        let grid =
            TimeGrid::new(resolved.start, resolved.stop, resolved.step).map_err(Error::Setup)?;
        if !options.replays.is_empty()
            && let Some(live) = resolved
                .instances
                .iter()
                .find(|i| i.hardware && !replayed.contains(&i.name.as_str()))
        {
            return Err(Error::Setup(format!(
                "instance '{}' is hardware = true but not replayed: a replay runs offline, without the hardware; add --replay {}=<its recording>",
                live.name, live.name
            )));
        }
        check_capabilities(&models, &resolved)?;
        if matches!(
            resolved.algorithm,
            experiment::Algorithm::Jacobi { .. } | experiment::Algorithm::GaussSeidel { .. }
        ) {
            let ordered: Option<Vec<&ModelDescription>> = resolved
                .instances
                .iter()
                .map(|i| models.description(&i.name))
                .collect();
            if let Some(found) = ordered
                .as_deref()
                .and_then(|d| experiment::loops::find(&resolved, d))
            {
                tracing::warn!("{}: {found}", resolved.file.display());
            }
        }
        let step_timeout = match exp.step_timeout {
            Some(t) if t.is_finite() && t > 0.0 => Some(std::time::Duration::from_secs_f64(t)),
            Some(t) => {
                return Err(Error::Setup(format!(
                    "step_timeout = {t}: it must be a positive number of seconds"
                )));
            }
            None => None,
        };
        let experiment_name = resolved.name.clone().unwrap_or_else(|| {
            resolved
                .file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        });
        let mut replays = Vec::new();
        for r in &options.replays {
            let description = models
                .description(&r.instance)
                .expect("replayed instances are described");
            r.recording.check_identity(&r.instance, &description.guid)?;
            if r.recording.identity.experiment != experiment_name {
                tracing::warn!(
                    "replay: {} was recorded in experiment \"{}\", this is \"{}\"",
                    r.recording.file.display(),
                    r.recording.identity.experiment,
                    experiment_name
                );
            }
            replays.push((r.instance.clone(), Arc::new(r.recording.clone())));
        }
        if !replays.is_empty() {
            let recs: Vec<&Recording> = replays.iter().map(|(_, r)| r.as_ref()).collect();
            let schedule = ReplaySchedule::new(&recs, &grid)?;
            let multirate = resolved.instances.iter().any(|i| i.step_multiple > 1);
            if multirate && !schedule.is_on_grid(&grid) {
                return Err(Error::Setup(format!(
                    "{}: its steps are not the experiment's grid (a measured-interval run), so instances with their own step (multi-rate) cannot replay it; remove their step",
                    recs[0].file.display()
                )));
            }
        }
        Ok(Setup {
            inner: Arc::new(Shared {
                resolved,
                models,
                options: options.clone(),
                grid,
                experiment_name,
                order_given: exp.algorithm_options.order.is_some(),
                companions: exp.companions.clone(),
                dir: exp.dir().to_path_buf(),
                replays,
                step_timeout,
            }),
        })
    }

    /// The experiment as resolved.
    pub fn resolved(&self) -> &ResolvedExperiment {
        &self.inner.resolved
    }

    /// The model description of an instance.
    pub fn description(&self, instance: &str) -> Option<&ModelDescription> {
        self.inner.models.description(instance)
    }

    /// A variable by its name `"<instance>.<variable>"`, for every session made
    /// from this setup.
    pub fn variable(&self, name: &str) -> Result<Variable, Error> {
        self.inner.variable(name)
    }

    /// A group of Real variables of one instance ([`Session::reals`]), for every
    /// session made from this setup.
    pub fn reals(&self, names: &[&str]) -> Result<Reals, Error> {
        self.inner.reals(names)
    }

    /// A fresh session: the experiment's companions started (unless this is a
    /// replay or the options say not), every instance instantiated and wired. Not
    /// yet initialized.
    pub fn session(&self) -> Result<Session, Error> {
        let shared = &self.inner;
        // Programs the experiment needs beside its FMUs (a robot emulator), first;
        // a replay runs offline and needs none.
        let mut companions = Vec::new();
        if shared.options.companions && shared.replays.is_empty() {
            for spec in &shared.companions {
                companions.push(Companion::start(spec, &shared.dir).map_err(Error::Setup)?);
            }
        }
        let parts = instantiate(shared)?;
        Ok(Session::new_wired(self.inner.clone(), parts, companions))
    }
}

/// What [`instantiate`] makes for a session.
pub(crate) struct Wired {
    pub(crate) system: System,
    pub(crate) algorithm: Box<dyn Algorithm>,
    pub(crate) columns: Vec<Column>,
    pub(crate) recordings: Vec<RecordingHandle>,
    pub(crate) replays: Vec<ReplayHandle>,
    pub(crate) pacer: Box<dyn Pacer + Send>,
    /// The hardware instances' round-trip outputs (instance index, value reference,
    /// name), read into the telemetry after every step.
    pub(crate) round_trips: Vec<(usize, u32, String)>,
}

fn port_type(b: BaseType) -> PortType {
    match b {
        BaseType::Real => PortType::Real,
        BaseType::Integer => PortType::Integer,
        BaseType::Boolean => PortType::Boolean,
        BaseType::String => PortType::String,
    }
}

/// The variables a recording of instance `i` holds: its outputs and inputs, and any
/// other variable of it the results record.
fn recorded_variables(
    resolved: &ResolvedExperiment,
    i: usize,
    description: &ModelDescription,
) -> Variables {
    let prefix = format!("{}.", resolved.instances[i].name);
    let also: Vec<&str> = resolved
        .recorded
        .iter()
        .filter(|r| r.variable.instance == i)
        .filter_map(|r| r.name.strip_prefix(&prefix))
        .collect();
    Variables::of(description, &also)
}

/// The slaves of a session, and what comes with them.
struct Slaves {
    slaves: Vec<Box<dyn Slave>>,
    recordings: Vec<RecordingHandle>,
    replays: Vec<ReplayHandle>,
    round_trips: Vec<(usize, u32, String)>,
}

/// Instantiates and wires the resolved experiment.
fn instantiate(shared: &Shared) -> Result<Wired, Error> {
    let made = slaves(shared)?;
    let (system, columns) = wire(&shared.resolved, made.slaves)?;
    let algorithm = algorithm_of(shared, &system);
    let pacer: Box<dyn Pacer + Send> = if shared.replays.is_empty() {
        live_pacer(&shared.resolved, &shared.grid)
    } else {
        let recs: Vec<&Recording> = shared.replays.iter().map(|(_, r)| r.as_ref()).collect();
        Box::new(ReplaySchedule::new(&recs, &shared.grid)?)
    };
    Ok(Wired {
        system,
        algorithm,
        columns,
        recordings: made.recordings,
        replays: made.replays,
        pacer,
        round_trips: made.round_trips,
    })
}

/// One slave per instance: replayed instances answer from their recordings, linked
/// models run in process, FMUs are instantiated (traced with `--fmi-log`, on their
/// own time base with a `time_scale`), and hardware instances are recorded.
fn slaves(shared: &Shared) -> Result<Slaves, Error> {
    let resolved = &shared.resolved;
    let grid = &shared.grid;
    let options = &shared.options;
    let mut recordings = Vec::new();
    let mut replay_handles = Vec::new();
    let mut slaves: Vec<Box<dyn Slave>> = Vec::new();
    let mut round_trips = Vec::new();
    for (index, inst) in resolved.instances.iter().enumerate() {
        let source = shared
            .models
            .source(&inst.name)
            .ok_or_else(|| Error::Setup(format!("instance '{}' has no FMU", inst.name)))?;
        let description = source.description();
        // A hardware instance's round trip (the adapter FMUs' `link.round_trip`),
        // into the per-step telemetry.
        if inst.hardware
            && let Some(v) = description.variable(ROUND_TRIP)
            && v.causality == Causality::Output
            && matches!(v.kind, VariableKind::Real { .. })
        {
            round_trips.push((index, v.value_reference, inst.name.clone()));
        }
        if let Some((_, recording)) = shared.replays.iter().find(|(n, _)| *n == inst.name) {
            let variables = recorded_variables(resolved, index, description);
            let (slave, handle) = ReplaySlave::new(&inst.name, recording.clone(), &variables)?;
            slaves.push(Box::new(slave));
            replay_handles.push(handle);
            continue;
        }
        let can_save = description
            .co_simulation
            .as_ref()
            .is_some_and(|c| c.can_get_and_set_fmu_state);
        let slave: Box<dyn Slave> = match source {
            #[cfg(not(unix))]
            Source::Fmu(_) if inst.isolated => {
                return Err(Error::Setup(format!(
                    "instance '{}': isolation = \"process\" (a worker process per FMU) runs on \
                     Linux only; leave it out to run the instance in process",
                    inst.name
                )));
            }
            #[cfg(unix)]
            Source::Fmu(fmu) if inst.isolated => {
                let program = crate::isolation::worker_program()
                    .map_err(|m| Error::Setup(format!("instance '{}': {m}", inst.name)))?;
                let workers = crate::isolation::Workers {
                    program,
                    cache_dir: options.cache_dir.clone(),
                    timeout: shared.step_timeout,
                    sink: tracing_sink(),
                };
                let slave = crate::isolation::IsolatedSlave::spawn(
                    &workers,
                    &fmu.dir,
                    &inst.name,
                    options.fmu_debug_log,
                    can_save,
                );
                if options.fmi_log {
                    tracing::info!(
                        target: "fmi",
                        "{}: fmi2Instantiate in a worker process ({}) -> {}",
                        inst.name,
                        workers.program.display(),
                        match &slave { Ok(s) => format!("ok, pid {}", s.pid()), Err(e) => format!("error: {e}") }
                    );
                }
                match slave {
                    Ok(s) => Box::new(s),
                    // A crash or hang while instantiating is the run's failure; any
                    // other refusal is the FMU's (as in process).
                    Err(e)
                        if e.status == crate::isolation::STATUS_CRASHED
                            || e.status == crate::isolation::STATUS_TIMED_OUT =>
                    {
                        return Err(Error::Slave(e));
                    }
                    Err(e) => return Err(Error::Setup(e.to_string())),
                }
            }
            Source::Fmu(fmu) => {
                let resources = fmu.resources_dir();
                let instance = Fmi2Instance::instantiate(
                    fmu.binary.clone(),
                    &inst.name,
                    &fmu.description.guid,
                    Some(&resources),
                    options.fmu_debug_log,
                    tracing_sink(),
                );
                if options.fmi_log {
                    tracing::info!(
                        target: "fmi",
                        "{}: fmi2Instantiate(fmuType=fmi2CoSimulation, fmuGUID={}, fmuResourceLocation={:?}, loggingOn={}) -> {}",
                        inst.name,
                        fmu.description.guid,
                        resources,
                        options.fmu_debug_log,
                        match &instance { Ok(_) => "ok".to_string(), Err(e) => format!("error: {e}") }
                    );
                }
                Box::new(FmuSlave::new(instance?, can_save))
            }
            Source::Linked(model, _) => model.instantiate(&inst.name, options.fmu_debug_log)?,
            Source::Described(_) => {
                return Err(Error::Setup(format!(
                    "instance '{}': its FMU was only described (all its instances replayed)",
                    inst.name
                )));
            }
        };
        let slave: Box<dyn Slave> = if options.fmi_log {
            Box::new(Traced::new(slave))
        } else {
            slave
        };
        // The FMU's own time base, if it runs faster or slower than the experiment's.
        let slave: Box<dyn Slave> = if inst.time_scale != 1.0 {
            Box::new(TimeScaled::new(slave, inst.time_scale).map_err(Error::Setup)?)
        } else {
            slave
        };
        // A hardware instance is recorded outermost, in the experiment's time.
        slaves.push(if inst.hardware {
            let identity = Identity {
                experiment: shared.experiment_name.clone(),
                instance: inst.name.clone(),
                guid: description.guid.clone(),
                start: grid.start,
            };
            let variables = recorded_variables(resolved, index, description);
            let (recorded, handle) =
                Recorded::new(slave, identity, variables, crate::realtime::ring_rows(grid));
            recordings.push(handle);
            Box::new(recorded)
        } else {
            slave
        });
    }
    Ok(Slaves {
        slaves,
        recordings,
        replays: replay_handles,
        round_trips,
    })
}

/// The system: the slaves wired by the connections and sources, the recorded
/// variables as probes (and their columns), each slave's step multiple.
fn wire(
    resolved: &ResolvedExperiment,
    slaves: Vec<Box<dyn Slave>>,
) -> Result<(System, Vec<Column>), Error> {
    let mut connections = Vec::new();
    for c in &resolved.connections {
        // One multiply-add per value: `from * (factor * gain) + (c_offset * gain +
        // offset)`. Composed from the four numbers directly (not from transform(0)
        // and transform(1)), so that a connection written with gain and offset only
        // applies exactly those two, and one given as an SSP LinearTransformation of
        // the composed pair applies the same numbers bit for bit.
        let gain = c.conversion.factor * c.gain;
        let offset = c.conversion.offset * c.gain + c.offset;
        connections.push(system::Connection {
            from: Port {
                slave: c.from.instance,
                vr: c.from.vr,
            },
            to: Port {
                slave: c.to.instance,
                vr: c.to.vr,
            },
            kind: match port_type(c.from.base_type) {
                PortType::String => {
                    return Err(Error::Setup("String variables cannot be connected".into()));
                }
                kind => kind,
            },
            gain,
            offset,
        });
    }
    let mut sources = Vec::new();
    for s in &resolved.sources {
        let signal = s.signal.clone();
        sources.push(system::Source {
            to: Port {
                slave: s.target.instance,
                vr: s.target.vr,
            },
            kind: port_type(s.target.base_type),
            texts: s.texts.clone(),
            signal: Box::new(move |t| signal.value(t)),
        });
    }
    let mut probes = Vec::new();
    let mut columns = Vec::new();
    for r in &resolved.recorded {
        probes.push(Probe {
            port: Port {
                slave: r.variable.instance,
                vr: r.variable.vr,
            },
            kind: port_type(r.variable.base_type),
        });
        columns.push(Column::new(r.name.clone(), r.unit.clone()));
    }
    let mut system = System::new(slaves, &connections, sources, &probes);
    for (column, table) in columns.iter_mut().zip(system.string_tables()) {
        column.strings = table;
    }
    let multiples: Vec<u64> = resolved.instances.iter().map(|i| i.step_multiple).collect();
    system.set_step_multiples(&multiples);
    Ok((system, columns))
}

/// The experiment's algorithm, for this system.
fn algorithm_of(shared: &Shared, system: &System) -> Box<dyn Algorithm> {
    let resolved = &shared.resolved;
    match &resolved.algorithm {
        experiment::Algorithm::Jacobi { parallel } => Box::new(
            Jacobi::new(*parallel)
                .in_real_time(resolved.realtime.is_some() && shared.replays.is_empty()),
        ),
        experiment::Algorithm::GaussSeidel { order } => {
            // An order the experiment gives is kept; otherwise it follows the connections.
            let order = if shared.order_given {
                order.clone()
            } else {
                algorithm::gauss_seidel::derive_order(system)
            };
            Box::new(GaussSeidel::new(order))
        }
        experiment::Algorithm::Iterative {
            tolerance,
            max_iterations,
            ..
        } => Box::new(Iterative::new(*tolerance, *max_iterations as usize)),
        experiment::Algorithm::Adaptive {
            tolerance,
            min_step,
            max_step,
        } => Box::new(Adaptive::new(*tolerance, *min_step, *max_step)),
    }
}

/// A real-time run is paced or takes measured intervals; an offline run runs free.
fn live_pacer(resolved: &ResolvedExperiment, grid: &TimeGrid) -> Box<dyn Pacer + Send> {
    match resolved.realtime {
        None => Box::new(FreeRunning),
        Some(r) => match r.mode {
            PacingMode::Paced => Box::new(
                Paced::new(
                    grid.step_seconds(),
                    r.slowdown,
                    std::time::Duration::from_secs_f64(r.busy_wait),
                    r.on_missed,
                    std::time::Duration::from_secs_f64(r.tolerance),
                )
                .with_os_scheduling(r.pin_cpu, r.realtime_class),
            ),
            PacingMode::Measured { max_step } => Box::new(
                Measured::new(
                    grid.step_seconds(),
                    max_step,
                    r.slowdown,
                    std::time::Duration::from_secs_f64(r.busy_wait),
                )
                .with_os_scheduling(r.pin_cpu, r.realtime_class),
            ),
        },
    }
}

/// The slow-down has one source, the experiment's `[realtime] slowdown`: a hardware
/// instance with a Real parameter `slowdown` (the adapter FMUs' exchange period is
/// step x slowdown) gets it when the experiment does not set it, and a different
/// value is refused.
fn slowdown_from_realtime(models: &Models, resolved: &mut ResolvedExperiment) -> Result<(), Error> {
    let Some(slowdown) = resolved.realtime.map(|r| r.slowdown) else {
        return Ok(());
    };
    for inst in resolved.instances.iter_mut().filter(|i| i.hardware) {
        let Some(v) = models
            .description(&inst.name)
            .and_then(|d| d.variable("slowdown"))
            .filter(|v| {
                v.causality == Causality::Parameter && matches!(v.kind, VariableKind::Real { .. })
            })
        else {
            continue;
        };
        match inst
            .start_values
            .iter()
            .find(|sv| sv.vr == v.value_reference)
        {
            Some(sv) => match sv.value {
                Value::Real(x) if (x - slowdown).abs() <= 1e-12 * slowdown.abs() => {}
                ref other => {
                    return Err(Error::Setup(format!(
                        "instance '{}': its parameter slowdown = {other:?} differs from [realtime] slowdown = {slowdown}: the robot's exchange period is step x slowdown and the master paces step x slowdown, so they must agree; set it in [realtime] only (the instance takes it from there)",
                        inst.name
                    )));
                }
            },
            None => inst.start_values.push(crate::experiment::StartValue {
                name: "slowdown".into(),
                vr: v.value_reference,
                base_type: BaseType::Real,
                value: Value::Real(slowdown),
            }),
        }
    }
    Ok(())
}

/// Refuses what an FMU's capability flags rule out.
fn check_capabilities(models: &Models, resolved: &ResolvedExperiment) -> Result<(), Error> {
    let mut by_fmu: BTreeMap<&Path, Vec<&str>> = BTreeMap::new();
    for inst in &resolved.instances {
        // Each isolated instance has a process of its own.
        if !inst.isolated {
            by_fmu
                .entry(inst.fmu.as_path())
                .or_default()
                .push(&inst.name);
        }
        let Some(cs) = models
            .description(&inst.name)
            .and_then(|d| d.co_simulation.as_ref())
        else {
            continue;
        };
        if matches!(resolved.algorithm, experiment::Algorithm::Adaptive { .. })
            && !cs.can_handle_variable_communication_step_size
        {
            return Err(Error::Setup(format!(
                "instance '{}': its FMU declares canHandleVariableCommunicationStepSize=\"false\", so it cannot run with algorithm \"adaptive\"; use a fixed-step algorithm",
                inst.name
            )));
        }
        let measured = resolved
            .realtime
            .is_some_and(|r| matches!(r.mode, PacingMode::Measured { .. }));
        if measured && !cs.can_handle_variable_communication_step_size {
            return Err(Error::Setup(format!(
                "instance '{}': its FMU declares canHandleVariableCommunicationStepSize=\"false\", but [realtime] mode = \"measured\" makes every step as long as the measured interval; use mode = \"paced\"",
                inst.name
            )));
        }
    }
    for (path, names) in by_fmu {
        let once = names
            .first()
            .and_then(|n| models.description(n))
            .and_then(|d| d.co_simulation.as_ref())
            .is_some_and(|cs| cs.can_be_instantiated_only_once_per_process);
        if once && names.len() > 1 {
            return Err(Error::Setup(format!(
                "{} declares canBeInstantiatedOnlyOncePerProcess=\"true\", but instances {} all use it in this process; give all but one isolation = \"process\" (a worker process each), or keep one instance of it",
                path.display(),
                names
                    .iter()
                    .map(|n| format!("'{n}'"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    Ok(())
}
