//! Co-simulation master: loads FMI 2.0 co-simulation FMUs, wires them per an
//! experiment file and runs them.
//!
//! Layers, each behind a small interface so it can be tested alone:
//! * [`fmu`]: the import C boundary (the only module with `unsafe` code), and
//!   the archive (unpacking an `.fmu` safely);
//! * [`description`]: modelDescription.xml parsing and validation;
//! * [`experiment`]: the experiment file, signals, overrides, name resolution;
//! * [`slave`]: the participant interface the algorithms see ([`slave::FmuSlave`]
//!   for FMUs, [`mock::MockSlave`] for tests);
//! * [`system`]: slaves wired by connections and sources;
//! * [`algorithm`]: Jacobi, Gauss-Seidel, iterative, adaptive; initialization;
//! * [`observer`]: result writers; [`execution`]: the run loop and its summary;
//! * [`realtime`]: the pacers (free running, paced, measured intervals);
//!   [`telemetry`]: per-step timing of a real-time run;
//! * [`recording`]: record and replay of hardware instances.

// Errors carry their context (paths, names, messages) and occur once per run, off
// the hot path: their size does not matter.
#![allow(clippy::result_large_err)]

pub mod algorithm;
pub mod cli;
pub mod companion;
pub mod description;
pub mod execution;
pub mod experiment;
pub mod fmu;
pub mod mock;
pub mod observer;
pub mod realtime;
pub mod recording;
pub mod runner;
pub mod scaled;
pub mod slave;
pub mod system;
pub mod telemetry;
pub mod time;
pub mod traced;
