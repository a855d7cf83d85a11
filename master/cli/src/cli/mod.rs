//! The `cosim` command line: one module per subcommand.
//!
//! Exit codes: 0 success; 1 the simulation failed after it started (results up
//! to the failure are kept); 2 invalid input (experiment file, FMU,
//! modelDescription problems, command-line usage); 3 a sweep finished with
//! failed runs, or a cross-check with failed or rejected models; 4 a real-time
//! run finished without keeping real time (more late steps than `[realtime]
//! max_missed`; everything is written); 5 a step did not complete within
//! `step_timeout`; 6 an FMU crashed the process; 130 and 143 a run stopped by
//! SIGINT or SIGTERM (128 + the signal: results, telemetry, recordings and
//! summary up to then are written, and a hardware adapter said bye).

pub(crate) mod crash;
pub mod cross_check;
pub mod inspect;
pub mod live;
pub mod run;
pub mod ssp;
pub mod sweep;
pub mod validate;
pub mod view;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub const EXIT_OK: u8 = 0;
pub const EXIT_RUN_FAILED: u8 = 1;
pub const EXIT_INVALID_INPUT: u8 = 2;
pub const EXIT_SWEEP_PARTIAL: u8 = 3;
/// A real-time run finished but did not keep real time (`[realtime] max_missed`).
pub const EXIT_REALTIME_NOT_KEPT: u8 = 4;
/// `cosim run`: a step did not complete within `step_timeout` (an FMU hangs).
pub const EXIT_STEP_TIMEOUT: u8 = 5;
/// `cosim run`: an FMU crashed the process (a fatal signal or exit() in a call).
pub const EXIT_FMU_CRASHED: u8 = 6;

#[derive(Parser)]
#[command(
    name = "cosim",
    version,
    about = "Co-simulation master for FMI 2.0 co-simulation FMUs"
)]
pub struct Cli {
    /// Log level: error, warn, info, debug or trace (or a tracing filter such as "fmu=debug").
    #[arg(long, global = true, default_value = "warn")]
    pub log_level: String,
    /// Where .fmu files are unpacked (default: ~/.cache/cosim).
    #[arg(long, global = true)]
    pub cache: Option<PathBuf>,
    /// Print nothing but errors and the command's own result (the run's results
    /// file, validate's verdict, inspect's table, the sweep's and cross-check's
    /// final line).
    #[arg(long, short, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// More log output: -v info, -vv debug, -vvv trace (--log-level in short).
    #[arg(long, short, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Run an experiment file.
    Run(run::Args),
    /// Run an experiment's sweep: many runs in parallel worker processes.
    Sweep(sweep::Args),
    /// Check an FMU: archive, modelDescription, binary, GUID.
    Validate(validate::Args),
    /// List an FMU's variables.
    Inspect(inspect::Args),
    /// Run a tree of FMUs in the FMI cross-check layout and compare each with its
    /// reference (exit 3 when any failed or was rejected).
    CrossCheck(cross_check::Args),
    /// Show a finished run's results file in the live view's page (scrub, play).
    View(view::Args),
    /// SSP 1.0: export an experiment as a self-contained .ssp, check SSP files
    /// (`cosim run SYSTEM.ssp` runs one).
    Ssp(ssp::Args),
}

const LEVELS: [&str; 6] = ["off", "error", "warn", "info", "debug", "trace"];

/// Checks a `--log-level` value: a level, or a tracing filter of `target=level`
/// directives (a bare word that is not a level would silently mean a target).
pub fn check_log_level(level: &str) -> Result<(), String> {
    for directive in level.split(',').map(str::trim) {
        let lvl = directive.rsplit('=').next().unwrap_or(directive);
        if !LEVELS.contains(&lvl.to_ascii_lowercase().as_str()) {
            return Err(format!(
                "--log-level \"{level}\": \"{directive}\" is not a level; use one of {} or target=level (e.g. fmu=debug)",
                LEVELS.join(", ")
            ));
        }
    }
    tracing_subscriber::EnvFilter::try_new(level)
        .map(drop)
        .map_err(|e| format!("--log-level \"{level}\": {e}"))
}

/// Sets up logging to stderr at `level` (already checked).
pub fn init_logging(level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_new(level)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    use std::io::IsTerminal;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .with_target(true)
        .try_init();
}

/// The log level from --log-level and -v: -v replaces the default (warn); both
/// at once would be two answers to one question.
fn log_level(cli: &Cli) -> Result<String, String> {
    let level = match (cli.verbose, cli.log_level.as_str()) {
        (0, level) => level.to_string(),
        (v, "warn") => ["info", "debug", "trace"][usize::from(v.min(3)) - 1].to_string(),
        (_, level) => {
            return Err(format!(
                "-v and --log-level {level} both set the log level: give one of them"
            ));
        }
    };
    check_log_level(&level)?;
    Ok(level)
}

/// A whole number that f64 holds exactly (a count, a flag, the Max of an
/// Integer), as an integer: how metrics print.
pub fn whole_number(v: f64) -> Option<i64> {
    (v.fract() == 0.0 && v.abs() < 9.007_199_254_740_992e15).then_some(v as i64)
}

pub fn main() -> ExitCode {
    let mut cli = Cli::parse();
    let level = match log_level(&cli) {
        Ok(level) => level,
        Err(e) => {
            eprintln!("cosim: {e}");
            return ExitCode::from(EXIT_INVALID_INPUT);
        }
    };
    let quiet = cli.quiet;
    match &mut cli.command {
        Command::Run(a) => a.quiet = quiet,
        Command::Sweep(a) => a.quiet = quiet,
        Command::Validate(a) => a.quiet = quiet,
        Command::Inspect(_) => {}
        Command::CrossCheck(a) => a.quiet = quiet,
        Command::View(a) => a.quiet = quiet,
        Command::Ssp(a) => match &mut a.command {
            ssp::Command::Export(e) => e.quiet = quiet,
            ssp::Command::Check(c) => c.quiet = quiet,
        },
    }
    // --fmi-log traces at info level under the target "fmi", whatever the level.
    let level = match &cli.command {
        Command::Run(a) if a.fmi_log => format!("{level},fmi=info"),
        _ => level,
    };
    init_logging(&level);
    let cache = cli
        .cache
        .clone()
        .unwrap_or_else(cosim_core::default_cache_dir);
    let code = match &cli.command {
        Command::Run(a) => run::run(a, &cache),
        // Its runs log at the level asked of it (-v included).
        Command::Sweep(a) => sweep::run(a, &cache, &level),
        Command::Validate(a) => validate::run(a, &cache),
        Command::Inspect(a) => inspect::run(a, &cache),
        Command::CrossCheck(a) => cross_check::run(a, &cache),
        Command::View(a) => view::run(a, &cache),
        Command::Ssp(a) => ssp::run(a, &cache),
    };
    ExitCode::from(code)
}
