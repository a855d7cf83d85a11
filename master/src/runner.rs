//! From an experiment file to a finished run: load the FMUs, resolve the
//! experiment against their descriptions, instantiate, wire, initialize, run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::algorithm::{
    self, Adaptive, Algorithm, GaussSeidel, Iterative, Jacobi, Parallel, RunError,
};
use crate::description::{BaseType, ModelDescription};
use crate::execution::{self, RunFailure, RunSummary, Timing};
use crate::experiment::{self, Experiment, ExperimentError, ResolvedExperiment, Value};
use crate::fmu::{self, ArchiveError, CallError, Fmi2Instance, LoadedFmu, LogRecord, LogSink};
use crate::observer::{Column, Observer};
use crate::realtime::{FreeRunning, Measured, Paced, Pacer, PacingMode};
use crate::recording::{
    self, Identity, Recorded, Recording, RecordingError, RecordingHandle, ReplayHandle,
    ReplaySchedule, ReplaySlave, Variables,
};
use crate::scaled::TimeScaled;
use crate::slave::{FmuSlave, Slave, SlaveError};
use crate::system::{self, Port, PortType, Probe, System};
use crate::telemetry::{self, Telemetry};
use crate::time::TimeGrid;
use crate::traced::Traced;

/// Why an experiment could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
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
    Setup(String),
    #[error("{0}")]
    Recording(#[from] RecordingError),
    #[error("initialization failed: {0}")]
    Initialization(RunError),
    #[error("{0}")]
    Run(Box<RunFailure>),
}

impl RunnerError {
    /// Whether the input was at fault (bad experiment or FMU) rather than the run.
    pub fn is_input_error(&self) -> bool {
        !matches!(self, RunnerError::Run(_) | RunnerError::Initialization(_))
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Where `.fmu` files are unpacked.
    pub cache_dir: PathBuf,
    /// Log every FMI call with its arguments and status (`--fmi-log`).
    pub fmi_log: bool,
    /// Ask FMUs for their debug log messages (`loggingOn`).
    pub fmu_debug_log: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            cache_dir: default_cache_dir(),
            fmi_log: false,
            fmu_debug_log: false,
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

/// The FMUs of an experiment, loaded once per file even if instantiated twice.
pub struct LoadedFmus {
    by_path: BTreeMap<PathBuf, LoadedFmu>,
    /// FMUs read for their model description only: every instance of them is
    /// replayed from a recording, so their binary is neither loaded nor needed.
    described: BTreeMap<PathBuf, ModelDescription>,
    /// Instance name -> FMU path, in file order.
    instances: Vec<(String, PathBuf)>,
}

impl LoadedFmus {
    pub fn load(exp: &Experiment, cache_dir: &Path) -> Result<Self, RunnerError> {
        LoadedFmus::load_for_replay(exp, cache_dir, &[])
    }

    /// [`LoadedFmus::load`], but an FMU all of whose instances are in `replayed` is
    /// only unpacked and described (a replay does not instantiate it).
    pub fn load_for_replay(
        exp: &Experiment,
        cache_dir: &Path,
        replayed: &[&str],
    ) -> Result<Self, RunnerError> {
        let mut by_path = BTreeMap::new();
        let mut described = BTreeMap::new();
        let mut instances = Vec::new();
        for (name, spec) in exp.instances.iter() {
            instances.push((name.to_string(), exp.dir().join(&spec.fmu)));
        }
        for (name, path) in &instances {
            if by_path.contains_key(path) || described.contains_key(path) {
                continue;
            }
            let fail = |source| RunnerError::Fmu {
                instance: name.to_string(),
                fmu: path.clone(),
                source,
            };
            let only_replayed = instances
                .iter()
                .filter(|(_, p)| p == path)
                .all(|(n, _)| replayed.contains(&n.as_str()));
            if only_replayed {
                let (_, description) = fmu::load_description(path, cache_dir).map_err(fail)?;
                described.insert(path.clone(), description);
            } else {
                by_path.insert(path.clone(), fmu::load(path, cache_dir).map_err(fail)?);
            }
        }
        Ok(LoadedFmus {
            by_path,
            described,
            instances,
        })
    }

    /// The loaded FMU of an instance (`None` for one only described, see
    /// [`LoadedFmus::load_for_replay`]).
    pub fn fmu(&self, instance: &str) -> Option<&LoadedFmu> {
        let (_, path) = self.instances.iter().find(|(n, _)| n == instance)?;
        self.by_path.get(path)
    }

    /// The model description of an instance's FMU.
    pub fn description(&self, instance: &str) -> Option<&ModelDescription> {
        let (_, path) = self.instances.iter().find(|(n, _)| n == instance)?;
        self.by_path
            .get(path)
            .map(|f| &f.description)
            .or_else(|| self.described.get(path))
    }

    pub fn resolve(&self, exp: &Experiment) -> Result<ResolvedExperiment, RunnerError> {
        let descriptions = self
            .instances
            .iter()
            .filter_map(|(n, _)| Some((n.clone(), self.description(n)?)))
            .collect::<BTreeMap<_, _>>();
        Ok(exp.resolve(&descriptions)?)
    }
}

fn port_type(b: BaseType) -> Result<PortType, RunnerError> {
    match b {
        BaseType::Real => Ok(PortType::Real),
        BaseType::Integer => Ok(PortType::Integer),
        BaseType::Boolean => Ok(PortType::Boolean),
        BaseType::String => Err(RunnerError::Setup(
            "String variables cannot be connected or recorded".into(),
        )),
    }
}

/// A system ready to run: wired, not yet initialized.
pub struct Prepared {
    pub system: System,
    pub algorithm: Box<dyn Algorithm>,
    pub grid: TimeGrid,
    pub columns: Vec<Column>,
    pub resolved: ResolvedExperiment,
    /// What the hardware instances (`hardware = true`) return, recorded as they run.
    pub recordings: Vec<RecordingHandle>,
    /// The instances replayed from recordings, and how their inputs compared.
    pub replays: Vec<ReplayHandle>,
    /// A replay's steps (from the recordings); `None`: live.
    pub schedule: Option<ReplaySchedule>,
    /// The last run's per-step telemetry (real-time runs).
    pub telemetry: Option<Telemetry>,
    /// When the last run's first step was due (the origin of the wall times written).
    pub started: Option<std::time::Instant>,
    /// The hardware instances' round-trip outputs (instance index, value reference,
    /// name), read into the telemetry after every step.
    pub round_trips: Vec<(usize, u32, String)>,
}

/// The output a hardware instance reports its last round trip in (the adapter FMUs').
pub const ROUND_TRIP: &str = "link.round_trip";

/// An instance swapped for its recording (`cosim run --replay`).
#[derive(Debug, Clone)]
pub struct Replay {
    pub instance: String,
    pub recording: Recording,
}

/// Instantiates and wires the resolved experiment.
pub fn prepare(
    exp: &Experiment,
    fmus: &LoadedFmus,
    resolved: ResolvedExperiment,
    options: &RunOptions,
) -> Result<Prepared, RunnerError> {
    prepare_with(exp, fmus, resolved, options, Vec::new())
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

/// [`prepare`], with `replays` swapped in for their instances: those are not
/// instantiated, answer from their recordings, and the run takes its steps from
/// them. Without replays, every `hardware = true` instance is recorded.
pub fn prepare_with(
    exp: &Experiment,
    fmus: &LoadedFmus,
    resolved: ResolvedExperiment,
    options: &RunOptions,
    replays: Vec<Replay>,
) -> Result<Prepared, RunnerError> {
    let mut resolved = resolved;
    slowdown_from_realtime(fmus, &mut resolved)?;
    let grid =
        TimeGrid::new(resolved.start, resolved.stop, resolved.step).map_err(RunnerError::Setup)?;
    let names = || {
        resolved
            .instances
            .iter()
            .map(|i| format!("'{}'", i.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for r in &replays {
        if !resolved.instances.iter().any(|i| i.name == r.instance) {
            return Err(RunnerError::Setup(format!(
                "--replay {}=...: the experiment has no instance '{}' (its instances: {})",
                r.instance,
                r.instance,
                names()
            )));
        }
    }
    if !replays.is_empty()
        && let Some(live) = resolved
            .instances
            .iter()
            .find(|i| i.hardware && !replays.iter().any(|r| r.instance == i.name))
    {
        return Err(RunnerError::Setup(format!(
            "instance '{}' is hardware = true but not replayed: a replay runs offline, without the hardware; add --replay {}=<its recording>",
            live.name, live.name
        )));
    }
    check_capabilities(fmus, &resolved)?;
    let experiment_name = resolved.name.clone().unwrap_or_else(|| {
        resolved
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let mut recordings = Vec::new();
    let mut replay_handles = Vec::new();
    let mut replayed: Vec<Arc<Recording>> = Vec::new();
    let mut replays: Vec<Option<Replay>> = replays.into_iter().map(Some).collect();
    let mut slaves: Vec<Box<dyn Slave>> = Vec::new();
    let mut round_trips = Vec::new();
    for (index, inst) in resolved.instances.iter().enumerate() {
        let description = fmus
            .description(&inst.name)
            .ok_or_else(|| RunnerError::Setup(format!("instance '{}' has no FMU", inst.name)))?;
        // A hardware instance's round trip (the adapter FMUs' `link.round_trip`),
        // into the per-step telemetry.
        if inst.hardware
            && let Some(v) = description.variable(ROUND_TRIP)
            && v.causality == crate::description::Causality::Output
            && matches!(v.kind, crate::description::VariableKind::Real { .. })
        {
            round_trips.push((index, v.value_reference, inst.name.clone()));
        }
        if let Some(r) = replays
            .iter_mut()
            .find(|r| r.as_ref().is_some_and(|r| r.instance == inst.name))
            .and_then(Option::take)
        {
            r.recording.check_identity(&inst.name, &description.guid)?;
            if r.recording.identity.experiment != experiment_name {
                tracing::warn!(
                    "replay: {} was recorded in experiment \"{}\", this is \"{}\"",
                    r.recording.file.display(),
                    r.recording.identity.experiment,
                    experiment_name
                );
            }
            let recording = Arc::new(r.recording);
            let variables = recorded_variables(&resolved, index, description);
            let (slave, handle) = ReplaySlave::new(&inst.name, recording.clone(), &variables)?;
            slaves.push(Box::new(slave));
            replay_handles.push(handle);
            replayed.push(recording);
            continue;
        }
        let fmu = fmus
            .fmu(&inst.name)
            .ok_or_else(|| RunnerError::Setup(format!("instance '{}' has no FMU", inst.name)))?;
        let resources = fmu.resources_dir();
        let instance = Fmi2Instance::instantiate(
            fmu.binary.clone(),
            &inst.name,
            &fmu.description.guid,
            resources.as_deref(),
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
        let instance = instance?;
        let can_save = fmu
            .description
            .co_simulation
            .as_ref()
            .is_some_and(|c| c.can_get_and_set_fmu_state);
        let slave = FmuSlave::new(instance, can_save);
        let slave: Box<dyn Slave> = if options.fmi_log {
            Box::new(Traced::new(slave))
        } else {
            Box::new(slave)
        };
        // The FMU's own time base, if it runs faster or slower than the experiment's.
        let slave: Box<dyn Slave> = if inst.time_scale != 1.0 {
            Box::new(TimeScaled::new(slave, inst.time_scale).map_err(RunnerError::Setup)?)
        } else {
            slave
        };
        // A hardware instance is recorded outermost, in the experiment's time.
        slaves.push(if inst.hardware {
            let identity = Identity {
                experiment: experiment_name.clone(),
                instance: inst.name.clone(),
                guid: description.guid.clone(),
                start: grid.start,
            };
            let variables = recorded_variables(&resolved, index, description);
            let (recorded, handle) = Recorded::new(
                slave,
                identity,
                variables,
                crate::realtime::kept_steps(&grid),
            );
            recordings.push(handle);
            Box::new(recorded)
        } else {
            slave
        });
    }
    let mut connections = Vec::new();
    for c in &resolved.connections {
        let offset = c.transform(0.0);
        connections.push(system::Connection {
            from: Port {
                slave: c.from.instance,
                vr: c.from.vr,
            },
            to: Port {
                slave: c.to.instance,
                vr: c.to.vr,
            },
            kind: port_type(c.from.base_type)?,
            gain: c.transform(1.0) - offset,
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
            kind: port_type(s.target.base_type)?,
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
            kind: port_type(r.variable.base_type)?,
        });
        columns.push(Column {
            name: r.name.clone(),
            unit: r.unit.clone(),
        });
    }
    let mut system = System::new(slaves, &connections, sources, &probes);
    let multiples: Vec<u64> = resolved.instances.iter().map(|i| i.step_multiple).collect();
    system.set_step_multiples(&multiples);
    let algorithm: Box<dyn Algorithm> = match &resolved.algorithm {
        experiment::Algorithm::Jacobi => Box::new(Jacobi::new(Parallel::Auto)),
        experiment::Algorithm::GaussSeidel { order } => {
            // An order the file gives is kept; otherwise it follows the connections.
            let order = if exp.algorithm_options.order.is_some() {
                order.clone()
            } else {
                algorithm::gauss_seidel::derive_order(&system)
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
    };
    let schedule = if replayed.is_empty() {
        None
    } else {
        let recs: Vec<&Recording> = replayed.iter().map(|r| r.as_ref()).collect();
        let schedule = ReplaySchedule::new(&recs, &grid)?;
        if system.is_multirate() && !schedule.is_on_grid(&grid) {
            return Err(RunnerError::Setup(format!(
                "{}: its steps are not the experiment's grid (a measured-interval run), so instances with their own step (multi-rate) cannot replay it; remove their step",
                recs[0].file.display()
            )));
        }
        Some(schedule)
    };
    Ok(Prepared {
        system,
        algorithm,
        grid,
        columns,
        resolved,
        recordings,
        replays: replay_handles,
        schedule,
        telemetry: None,
        started: None,
        round_trips,
    })
}

/// The slow-down has one source, the experiment's `[realtime] slowdown`: a hardware
/// instance with a Real parameter `slowdown` (the adapter FMUs' exchange period is
/// step x slowdown) gets it when the experiment does not set it, and a different
/// value is refused.
fn slowdown_from_realtime(
    fmus: &LoadedFmus,
    resolved: &mut ResolvedExperiment,
) -> Result<(), RunnerError> {
    let Some(slowdown) = resolved.realtime.map(|r| r.slowdown) else {
        return Ok(());
    };
    for inst in resolved.instances.iter_mut().filter(|i| i.hardware) {
        let Some(v) = fmus
            .description(&inst.name)
            .and_then(|d| d.variable("slowdown"))
            .filter(|v| {
                v.causality == crate::description::Causality::Parameter
                    && matches!(v.kind, crate::description::VariableKind::Real { .. })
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
                    return Err(RunnerError::Setup(format!(
                        "instance '{}': its parameter slowdown = {other:?} differs from [realtime] slowdown = {slowdown}: the robot's exchange period is step x slowdown and the master paces step x slowdown, so they must agree; set it in [realtime] only (the instance takes it from there)",
                        inst.name
                    )));
                }
            },
            None => inst.start_values.push(crate::experiment::StartValue {
                name: "slowdown".into(),
                vr: v.value_reference,
                base_type: crate::description::BaseType::Real,
                value: Value::Real(slowdown),
            }),
        }
    }
    Ok(())
}

/// Refuses what an FMU's capability flags rule out.
fn check_capabilities(fmus: &LoadedFmus, resolved: &ResolvedExperiment) -> Result<(), RunnerError> {
    let mut by_fmu: BTreeMap<&Path, Vec<&str>> = BTreeMap::new();
    for inst in &resolved.instances {
        by_fmu
            .entry(inst.fmu.as_path())
            .or_default()
            .push(&inst.name);
        let Some(cs) = fmus
            .description(&inst.name)
            .and_then(|d| d.co_simulation.as_ref())
        else {
            continue;
        };
        if matches!(resolved.algorithm, experiment::Algorithm::Adaptive { .. })
            && !cs.can_handle_variable_communication_step_size
        {
            return Err(RunnerError::Setup(format!(
                "instance '{}': its FMU declares canHandleVariableCommunicationStepSize=\"false\", so it cannot run with algorithm \"adaptive\"; use a fixed-step algorithm",
                inst.name
            )));
        }
        let measured = resolved
            .realtime
            .is_some_and(|r| matches!(r.mode, PacingMode::Measured { .. }));
        if measured && !cs.can_handle_variable_communication_step_size {
            return Err(RunnerError::Setup(format!(
                "instance '{}': its FMU declares canHandleVariableCommunicationStepSize=\"false\", but [realtime] mode = \"measured\" makes every step as long as the measured interval; use mode = \"paced\"",
                inst.name
            )));
        }
    }
    for (path, names) in by_fmu {
        let once = names
            .first()
            .and_then(|n| fmus.description(n))
            .and_then(|d| d.co_simulation.as_ref())
            .is_some_and(|cs| cs.can_be_instantiated_only_once_per_process);
        if once && names.len() > 1 {
            return Err(RunnerError::Setup(format!(
                "{} declares canBeInstantiatedOnlyOncePerProcess=\"true\", but instances {} all use it; keep one instance of it per experiment",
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

/// Sets every instance's start values (parameters and other settable variables).
fn apply_start_values(
    system: &mut System,
    resolved: &ResolvedExperiment,
) -> Result<(), SlaveError> {
    for (i, inst) in resolved.instances.iter().enumerate() {
        let slave = system.slave(i);
        for sv in &inst.start_values {
            match &sv.value {
                Value::Real(x) => slave.set_real(&[sv.vr], &[*x])?,
                Value::Integer(x) => slave.set_integer(&[sv.vr], &[*x])?,
                Value::Boolean(x) => slave.set_boolean(&[sv.vr], &[*x])?,
                Value::String(x) => slave.set_string(&[sv.vr], &[x.as_str()])?,
            }
        }
    }
    Ok(())
}

/// Initializes and runs a prepared system, recording to `observers`; terminates
/// the instances after a successful run.
/// FMI initialization of a prepared system with the experiment's start values, for
/// a caller that steps it itself (the robot emulator).
pub fn initialize(prepared: &mut Prepared) -> Result<(), RunnerError> {
    let Prepared {
        system,
        grid,
        resolved,
        ..
    } = prepared;
    algorithm::initialize(system, grid, None, |s| apply_start_values(s, resolved))
        .map_err(RunnerError::Initialization)
}

/// A real-time run is paced or takes measured intervals; a replay takes the
/// recorded steps, as fast as it goes.
pub fn execute(
    prepared: &mut Prepared,
    observers: &mut [&mut dyn Observer],
) -> Result<RunSummary, RunnerError> {
    let Prepared {
        system,
        algorithm,
        grid,
        columns,
        resolved,
        replays,
        schedule,
        telemetry,
        started,
        round_trips,
        ..
    } = prepared;
    algorithm::initialize(system, grid, None, |s| apply_start_values(s, resolved))
        .map_err(RunnerError::Initialization)?;
    let realtime = resolved.realtime.filter(|_| schedule.is_none());
    let mut live: Box<dyn Pacer> = match realtime {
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
    };
    let pacer: &mut dyn Pacer = match schedule.as_mut() {
        Some(s) => s,
        None => live.as_mut(),
    };
    // Allocated before the run: nothing per step.
    *telemetry = realtime.map(|_| Telemetry::for_run(system, grid).with_round_trips(round_trips));
    let result = execution::run_timed(
        system,
        algorithm.as_mut(),
        grid,
        columns,
        observers,
        resolved.decimation,
        Timing {
            pacer,
            telemetry: telemetry.as_mut(),
        },
    );
    let reports = || replays.iter().map(ReplayHandle::report).collect::<Vec<_>>();
    let summary = match result {
        Ok(mut s) => {
            *started = Some(s.started);
            s.replay = reports();
            s
        }
        Err(mut f) => {
            *started = Some(f.summary.started);
            f.summary.replay = reports();
            return Err(RunnerError::Run(Box::new(f)));
        }
    };
    for i in 0..system.len() {
        system.slave(i).terminate().map_err(|e| {
            RunnerError::Run(Box::new(RunFailure {
                error: RunError::Slave(e),
                summary: summary.clone(),
            }))
        })?;
    }
    Ok(summary)
}

/// Writes what a run recorded beside its results `results` (`X.csv`): the
/// telemetry of a real-time run (`X.telemetry.csv`) and the recording of every
/// hardware instance (`X.<instance>.recording.csv`), each through a temporary file
/// and a rename. Call it after [`execute`], whether the run completed or not (a
/// failed run keeps its steps up to the failure); nothing is written for a run that
/// never started. Returns what was written.
pub fn write_run_files(
    prepared: &Prepared,
    results: &Path,
    completed: bool,
) -> Result<Vec<(String, PathBuf)>, RunnerError> {
    let Some(started) = prepared.started else {
        return Ok(Vec::new());
    };
    let fail =
        |path: &Path, e: std::io::Error| RunnerError::Setup(format!("{}: {e}", path.display()));
    let mut written = Vec::new();
    if let Some(t) = &prepared.telemetry {
        let path = telemetry::telemetry_path(results);
        t.write_csv(&path).map_err(|e| fail(&path, e))?;
        if t.dropped() > 0 {
            tracing::warn!(
                "telemetry: {} steps after the first {} were not kept",
                t.dropped(),
                t.len()
            );
        }
        written.push(("telemetry".to_string(), path));
    }
    for r in &prepared.recordings {
        let instance = r.instance();
        let path = recording::recording_path(results, &instance);
        r.write(&path, started, completed)
            .map_err(|e| fail(&path, e))?;
        written.push((format!("recording of '{instance}'"), path));
    }
    Ok(written)
}
