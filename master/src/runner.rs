//! From an experiment file to a finished run: load the FMUs, resolve the
//! experiment against their descriptions, instantiate, wire, initialize, run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::algorithm::{
    self, Adaptive, Algorithm, GaussSeidel, Iterative, Jacobi, Parallel, RunError,
};
use crate::description::BaseType;
use crate::execution::{self, RunFailure, RunSummary};
use crate::experiment::{self, Experiment, ExperimentError, ResolvedExperiment, Value};
use crate::fmu::{self, ArchiveError, CallError, Fmi2Instance, LoadedFmu, LogRecord, LogSink};
use crate::observer::{Column, Observer};
use crate::realtime::{FreeRunning, Paced, Pacer};
use crate::scaled::TimeScaled;
use crate::slave::{FmuSlave, Slave, SlaveError};
use crate::system::{self, Port, PortType, Probe, System};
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
    /// Instance name -> FMU path, in file order.
    instances: Vec<(String, PathBuf)>,
}

impl LoadedFmus {
    pub fn load(exp: &Experiment, cache_dir: &Path) -> Result<Self, RunnerError> {
        let mut by_path = BTreeMap::new();
        let mut instances = Vec::new();
        for (name, spec) in exp.instances.iter() {
            let path = exp.dir().join(&spec.fmu);
            if !by_path.contains_key(&path) {
                let loaded = fmu::load(&path, cache_dir).map_err(|source| RunnerError::Fmu {
                    instance: name.to_string(),
                    fmu: path.clone(),
                    source,
                })?;
                by_path.insert(path.clone(), loaded);
            }
            instances.push((name.to_string(), path));
        }
        Ok(LoadedFmus { by_path, instances })
    }

    pub fn fmu(&self, instance: &str) -> Option<&LoadedFmu> {
        let (_, path) = self.instances.iter().find(|(n, _)| n == instance)?;
        self.by_path.get(path)
    }

    pub fn resolve(&self, exp: &Experiment) -> Result<ResolvedExperiment, RunnerError> {
        let descriptions = self
            .instances
            .iter()
            .map(|(n, p)| (n.clone(), &self.by_path[p].description))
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
}

/// Instantiates and wires the resolved experiment.
pub fn prepare(
    exp: &Experiment,
    fmus: &LoadedFmus,
    resolved: ResolvedExperiment,
    options: &RunOptions,
) -> Result<Prepared, RunnerError> {
    check_capabilities(fmus, &resolved)?;
    let mut slaves: Vec<Box<dyn Slave>> = Vec::new();
    for inst in &resolved.instances {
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
        slaves.push(if inst.time_scale != 1.0 {
            Box::new(TimeScaled::new(slave, inst.time_scale).map_err(RunnerError::Setup)?)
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
    let grid =
        TimeGrid::new(resolved.start, resolved.stop, resolved.step).map_err(RunnerError::Setup)?;
    let _ = &mut system;
    Ok(Prepared {
        system,
        algorithm,
        grid,
        columns,
        resolved,
    })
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
            .fmu(&inst.name)
            .and_then(|f| f.description.co_simulation.as_ref())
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
    }
    for (path, names) in by_fmu {
        let once = names
            .first()
            .and_then(|n| fmus.fmu(n))
            .and_then(|f| f.description.co_simulation.as_ref())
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
    } = prepared;
    algorithm::initialize(system, grid, None, |s| apply_start_values(s, resolved))
        .map_err(RunnerError::Initialization)?;
    let mut pacer: Box<dyn Pacer> = match resolved.realtime {
        None => Box::new(FreeRunning),
        Some(r) => Box::new(
            Paced::new(
                grid.step_seconds(),
                r.slowdown,
                std::time::Duration::from_secs_f64(r.busy_wait),
                r.on_missed,
                std::time::Duration::from_secs_f64(r.tolerance),
            )
            .with_os_scheduling(r.pin_cpu, r.realtime_class),
        ),
    };
    let summary = execution::run_paced(
        system,
        algorithm.as_mut(),
        grid,
        columns,
        observers,
        resolved.decimation,
        pacer.as_mut(),
    )
    .map_err(|f| RunnerError::Run(Box::new(f)))?;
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
