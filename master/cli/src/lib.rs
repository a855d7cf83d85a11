//! # cosim: the command line over the co-simulation core
//!
//! * [`cli`]: the commands: `run`, `sweep`, `validate`, `inspect`, over
//!   `cosim-core` (the Session) and `cosim-file` (experiment files and sweeps).
//!
//! The library is what the binary is made of; programs that run experiments use
//! `cosim-core`, and `cosim-file` to read experiment files.

// Errors carry their context (paths, names, messages) and occur once per run, off
// the hot path: their size does not matter.
#![allow(clippy::result_large_err)]

pub mod cli;
