//! Experiments: which FMUs to instantiate, how they are wired, what drives their
//! inputs, what to record and compute, how to pace the run.
//!
//! - [`Experiment`] is the experiment as data, built in code or read from a file
//!   (the `cosim` crate reads TOML into it; `docs/experiment-format.md`).
//! - [`Experiment::set`] sets a start value or a time from outside (`--set`, a sweep).
//! - [`Experiment::resolve`] checks it against the FMUs' model descriptions and gives
//!   a [`ResolvedExperiment`]: value references, base types, typed start values,
//!   [`Signal`]s, recorded variables and [`Metric`]s.
//!
//! Every [`ExperimentError`] names the experiment, what was wrong and what to do.
//!
//! ```
//! use cosim_core::experiment::{Experiment, InstanceSpec};
//!
//! let mut experiment = Experiment::new(0.0, 0.2, 1e-4)
//!     .instance("jumper", InstanceSpec::fmu("jumper.fmu"));
//! experiment.set("stop", 0.5).unwrap();
//! assert_eq!(experiment.stop, 0.5);
//! ```

mod error;
mod metric;
mod names;
mod resolve;
mod signal;
mod spec;
mod value;

pub use error::ExperimentError;
pub use metric::{Accumulator, Metric, MetricKind};
pub use names::{did_you_mean, glob_match, is_glob, nearest};
pub use resolve::loops::{self, AlgebraicLoop};
pub use resolve::{
    Algorithm, Connection, Conversion, DEFAULT_MAX_ITERATIONS, DEFAULT_MIN_STEP_FRACTION,
    DEFAULT_TOLERANCE, RealTime, RecordedVariable, ResolvedExperiment, ResolvedInstance, Source,
    StartValue, VariableRef,
};
pub use signal::{Shape, Signal, Table, TableError};
pub use spec::{
    AlgorithmName, AlgorithmOptions, CompanionSpec, ConnectionSpec, ConversionSpec, Experiment,
    Fmu, InstanceSpec, Isolation, RealTimeMode, RealTimeSpec, RecordSpec, SignalSpec, SourceSpec,
};
pub use value::{OrderedMap, Value};
