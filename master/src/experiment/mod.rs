//! Experiment files: which FMUs to instantiate, how they are wired, what drives their
//! inputs, what to record and what to sweep (`docs/experiment-format.md`).
//!
//! - [`load`] reads a TOML file into an [`Experiment`]: the file as written, checked
//!   against the schema (unknown keys are errors with the nearest valid key).
//! - [`Experiment::apply_override`] applies `--set instance.variable=value`.
//! - [`Experiment::resolve`] checks it against the FMUs' model descriptions and gives a
//!   [`ResolvedExperiment`]: value references, base types, typed start values,
//!   [`Signal`]s, recorded variables and the expanded [`Sweep`].
//!
//! Every [`ExperimentError`] names the file, what was wrong and what to do.
//!
//! ```
//! use std::path::Path;
//! use cosim::experiment::Experiment;
//!
//! let text = r#"
//!     stop = 0.2
//!     step = 1e-4
//!     [instances.jumper]
//!     fmu = "jumper.fmu"
//! "#;
//! let mut experiment = Experiment::from_toml(text, Path::new("jump.toml")).unwrap();
//! experiment.apply_override("stop=0.5").unwrap();
//! assert_eq!(experiment.stop, 0.5);
//! ```

mod error;
mod file;
mod names;
mod resolve;
mod signal;
mod sweep;
mod value;

pub use error::ExperimentError;
pub use file::{
    AlgorithmName, AlgorithmOptions, CompanionSpec, ConnectionSpec, ConversionSpec, Experiment,
    InstanceSpec, RealTimeMode, RealTimeSpec, RecordSpec, SignalSpec, SourceSpec, SweepSpec, load,
};
pub(crate) use names::did_you_mean;
pub use resolve::{
    Algorithm, Connection, Conversion, DEFAULT_MAX_ITERATIONS, DEFAULT_MIN_STEP_FRACTION,
    DEFAULT_TOLERANCE, RealTime, RecordedVariable, ResolvedExperiment, ResolvedInstance, Source,
    StartValue, VariableRef,
};
pub use signal::{Signal, Table, TableError};
pub use sweep::{Metric, MetricKind, Run, Sweep, SweepOverride, metric_values};
pub use value::{OrderedMap, Value};
