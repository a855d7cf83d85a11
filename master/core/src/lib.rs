//! # cosim-core: co-simulation of FMI 2.0 co-simulation FMUs
//!
//! An [`Experiment`] says which FMUs to instantiate, how they are wired, what drives
//! their inputs, what to record and how to pace the run; a [`Session`] runs it:
//!
//! ```
//! use cosim_core::experiment::{AlgorithmName, Experiment, InstanceSpec};
//! use cosim_core::observer::MemoryRecorder;
//! use cosim_core::{Session, SessionOptions, model};
//!
//! // A linked model (any fmu-kit model crate) runs in process, no .fmu needed;
//! // `InstanceSpec::fmu("target/fmus/substrate.fmu")` would load the FMU instead.
//! let experiment = Experiment::new(0.0, 0.01, 1e-3)
//!     .named("drop")
//!     .algorithm(AlgorithmName::Jacobi)
//!     .instance("ground", InstanceSpec::fmu(model::linked::<substrate::Substrate>()).parameter("preset", 2))
//!     .record(["ground.contact.fz"]);
//! let mut session = Session::new(&experiment, &SessionOptions::default())?;
//! session.set("ground.foot.z", -0.002)?; // 2 mm into the foam
//! let results = MemoryRecorder::shared();
//! session.observe(Box::new(results.clone()));
//! session.step_until(0.005)?;
//! let force = session.get("ground.contact.fz")?.as_real().unwrap();
//! assert!(force > 0.0, "the foam pushes back: {force} N");
//! let summary = session.run()?; // to stop
//! assert_eq!(summary.steps, 10);
//! assert_eq!(results.lock().times.len(), 11); // the start and every step
//! # Ok::<(), cosim_core::Error>(())
//! ```
//!
//! Layers, each behind a small interface so it can be tested alone:
//! * [`experiment`]: the experiment as data, and its resolution against the FMUs'
//!   model descriptions;
//! * [`Setup`] (FMUs loaded, experiment resolved; sessions are made from it) and
//!   [`Session`] (instances wired, initialized, stepped, observed, finished);
//! * [`slave`]: the participant interface the algorithms see ([`slave::FmuSlave`]
//!   for FMUs, [`model`] for linked models, [`mock::MockSlave`] for tests);
//! * [`system`]: slaves wired by connections and sources;
//! * [`algorithm`]: Jacobi, Gauss-Seidel, iterative, adaptive; initialization;
//! * [`observer`]: result writers; [`execution`]: the run loop and its summary;
//! * [`realtime`]: the pacers (free running, paced, measured intervals);
//!   [`telemetry`]: per-step timing of a real-time run;
//! * [`recording`]: record and replay of hardware instances;
//! * [`companion`]: programs a run needs beside its FMUs;
//! * `isolation`: an FMU instance in a worker process of its own (Unix only);
//! * [`provenance`]: where a result came from (version, commit, files' SHA-256);
//! * [`compare`]: a result against a reference (the cross-check's band rule).
//!
//! FMUs are imported by the `cosim-fmi` crate, re-exported as [`fmu`] and
//! [`description`].

// Errors carry their context (paths, names, messages) and occur once per run, off
// the hot path: their size does not matter.
#![allow(clippy::result_large_err)]

pub mod algorithm;
pub mod companion;
pub mod compare;
pub mod execution;
pub mod experiment;
#[cfg(unix)]
pub mod isolation;
pub mod mock;
pub mod model;
pub mod observer;
pub mod provenance;
pub mod realtime;
pub mod recording;
pub mod report;
pub mod scaled;
mod session;
mod setup;
pub mod slave;
mod spool;
pub mod system;
pub mod telemetry;
pub mod time;
pub mod traced;

pub use cosim_fmi::{description, fmu};
pub use experiment::Experiment;
pub use session::{Reals, Session, Variable};
pub use setup::{Error, Replay, SessionOptions, Setup, default_cache_dir, tracing_sink};
pub use telemetry::write_atomically;
