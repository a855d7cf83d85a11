//! `cosim run EXPERIMENT`: one run, results to CSV, a timing summary.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use cosim_core::experiment::{self, Experiment};
use cosim_core::observer::CsvWriter;
use cosim_core::recording::Recording;
use cosim_core::{Error, Replay, SessionOptions, Setup};

use super::{EXIT_INVALID_INPUT, EXIT_OK, EXIT_REALTIME_NOT_KEPT, EXIT_RUN_FAILED};

/// The signal that stopped the run (0: none).
static SIGNAL: AtomicUsize = AtomicUsize::new(0);

/// SIGINT and SIGTERM stop the run before its next step: the run then ends as a
/// failed run does (rows kept, telemetry, recordings and the summary written, the
/// instances freed so a hardware adapter says bye and the robot stops), and `cosim
/// run` exits with 128 + the signal (130, 143). A second signal while stopping
/// ends the process at once with that code.
fn stop_on_signals() -> Result<Arc<AtomicBool>, Error> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // The shutdown first: it acts only once the flag is set, i.e. on the second.
        let registered =
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, stop.clone())
                .and_then(|_| signal_hook::flag::register_usize(sig, &SIGNAL, sig as usize))
                .and_then(|_| signal_hook::flag::register(sig, stop.clone()));
        registered.map_err(|e| Error::Setup(format!("cannot handle signal {sig}: {e}")))?;
    }
    Ok(stop)
}

/// The `--replay` specs: instance and recording file, checked against the experiment.
fn replay_specs(specs: &[String], exp: &Experiment) -> Result<Vec<(String, PathBuf)>, Error> {
    let mut out: Vec<(String, PathBuf)> = Vec::new();
    for spec in specs {
        let fail = |m: String| Error::Setup(format!("--replay {spec}: {m}"));
        let Some((instance, file)) = spec.split_once('=') else {
            return Err(fail(
                "expected INSTANCE=FILE, e.g. --replay robot=results/rh_emulator.robot.recording.csv"
                    .into(),
            ));
        };
        let (instance, file) = (instance.trim(), file.trim());
        if file.is_empty() {
            return Err(fail(format!("no recording file after \"{instance}=\"")));
        }
        if exp.instances.get(instance).is_none() {
            return Err(fail(format!(
                "the experiment has no instance \"{instance}\"{} (its instances: {})",
                experiment::did_you_mean(instance, exp.instances.keys()),
                exp.instances.keys().collect::<Vec<_>>().join(", ")
            )));
        }
        if out.iter().any(|(n, _)| n == instance) {
            return Err(fail(format!(
                "instance '{instance}' is replayed twice; give one recording per instance"
            )));
        }
        out.push((instance.to_owned(), PathBuf::from(file)));
    }
    Ok(out)
}

/// Where a replay writes its results by default: `X.csv` -> `X.replay.csv`, so the
/// live run's results stay to compare with.
pub fn replay_results_path(results: &Path) -> PathBuf {
    results.with_extension("replay.csv")
}

#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The experiment file (TOML, see docs/experiment-format.md).
    pub experiment: PathBuf,
    /// Override a value: instance.variable=value, or start=, stop=, step=. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Results file (default: the experiment's [record] output, else <experiment>.csv).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Log every FMI call with its arguments and status (at info level, target "fmi").
    #[arg(long)]
    pub fmi_log: bool,
    /// Ask the FMUs for their debug messages (loggingOn = true).
    #[arg(long)]
    pub fmu_debug: bool,
    /// Also write the run summary as JSON here.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Replay a hardware instance from its recording instead of instantiating it:
    /// INSTANCE=FILE (the X.<instance>.recording.csv a live run wrote). Repeatable.
    /// The run takes its steps from the recording, is not paced and starts no
    /// [[companions]]; results go to X.replay.csv unless --output says.
    #[arg(long = "replay", value_name = "INSTANCE=FILE")]
    pub replay: Vec<String>,
    /// Compute a metric of the recording besides the experiment's [metrics]:
    /// NAME=KIND(INSTANCE.VARIABLE), e.g. height=final(jumper.jump.height). Repeatable.
    #[arg(long = "metric", value_name = "NAME=KIND(VAR)")]
    pub metric: Vec<String>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: &Args, cache: &Path) -> u8 {
    match execute(args, cache) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("cosim run: {e}");
            let signal = SIGNAL.load(Ordering::SeqCst);
            if signal != 0 {
                (128 + signal).min(255) as u8
            } else if e.is_input_error() {
                EXIT_INVALID_INPUT
            } else {
                EXIT_RUN_FAILED
            }
        }
    }
}

/// Applies a `--set NAME=VALUE` ([`cosim_file::apply_set`]).
pub fn apply_set(exp: &mut Experiment, spec: &str) -> Result<(), Error> {
    Ok(cosim_file::apply_set(exp, spec)?)
}

/// One run; its exit code when it ran to the end (0, or 4 when a real-time run did
/// not keep real time).
fn execute(args: &Args, cache: &Path) -> Result<u8, Error> {
    let stop = stop_on_signals()?;
    let mut exp = cosim_file::load_experiment(&args.experiment)?;
    for spec in &args.set {
        apply_set(&mut exp, spec)?;
    }
    for spec in &args.metric {
        let Some((name, definition)) = spec.split_once('=') else {
            return Err(Error::Setup(format!(
                "--metric {spec}: expected NAME=KIND(INSTANCE.VARIABLE), e.g. --metric height=final(jumper.jump.height)"
            )));
        };
        exp.metrics
            .insert(name.trim().to_string(), definition.trim().to_string());
    }
    let replay_specs = replay_specs(&args.replay, &exp)?;
    // Read first: a bad recording fails before anything starts.
    let mut replays = Vec::new();
    for (instance, file) in &replay_specs {
        replays.push(Replay {
            instance: instance.clone(),
            recording: Recording::read(file)?,
        });
    }
    if !replays.is_empty() && !exp.companions.is_empty() && !args.quiet {
        eprintln!(
            "replay: the experiment's [[companions]] are not started (a replay runs offline)"
        );
    }
    let options = SessionOptions {
        cache_dir: cache.to_owned(),
        fmi_log: args.fmi_log,
        fmu_debug_log: args.fmu_debug,
        replays,
        companions: true,
    };
    let setup = Setup::new(&exp, &options)?;
    let resolved = setup.resolved();
    let results = resolved
        .output
        .clone()
        .unwrap_or_else(|| args.experiment.with_extension("csv"));
    let output = match &args.output {
        Some(o) => o.clone(),
        None if !options.replays.is_empty() => replay_results_path(&results),
        None => results,
    };
    // Programs the experiment needs beside its FMUs (a robot emulator) start here.
    let mut session = setup.session()?;
    session.stop_when(stop);
    let csv = CsvWriter::create(&output).map_err(|e| Error::Setup(e.to_string()))?;
    session.observe(Box::new(csv));
    let result = session.run();
    // Telemetry and hardware recordings, also of a failed run (its steps so far).
    let files = session.write_run_files(&output, result.is_ok());
    // Free the instances (a hardware adapter says bye), then let the companions end.
    for e in session.close(std::time::Duration::from_secs(5)) {
        eprintln!("cosim run: {e}");
    }
    let summary = match &result {
        Ok(s) => Some(s.clone()),
        Err(Error::Run(f)) => Some(f.summary.clone()),
        Err(_) => None,
    };
    if let Some(s) = &summary {
        if !args.quiet {
            eprint!("{}", s.report());
            if result.is_ok() && !s.metrics.is_empty() {
                eprintln!("metrics:");
                let width = s.metrics.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
                for (name, v) in &s.metrics {
                    eprintln!("  {name:width$}  {v:.6}");
                }
            }
            eprintln!(
                "results: {}",
                std::fs::canonicalize(&output)
                    .unwrap_or(output.clone())
                    .display()
            );
            if let Ok(files) = &files {
                for (what, path) in files {
                    eprintln!("{what}: {}", path.display());
                }
            }
        }
        if let Some(path) = &args.summary_json {
            let written = files.as_ref().map(Vec::as_slice).unwrap_or(&[]);
            let error = result.as_ref().err().map(|e| e.to_string());
            let json = cosim_core::report::summary_json(s, error.as_deref(), written);
            write_atomically(path, json.as_bytes())
                .map_err(|e| Error::Setup(format!("{}: {e}", path.display())))?;
        }
    }
    match (result, files) {
        (Err(e), _) => Err(e),
        (Ok(_), Err(e)) => Err(e),
        (Ok(s), Ok(_)) => match s.pacing.as_ref().map(|p| p.verdict()) {
            Some(v) if !v.kept => {
                eprintln!(
                    "cosim run: {v}: the results are written, but they are not those of a real-time run; see the lateness above (a busy machine? [realtime] pin_cpu, realtime_class; or raise max_missed)"
                );
                Ok(EXIT_REALTIME_NOT_KEPT)
            }
            _ => Ok(EXIT_OK),
        },
    }
}

/// Writes a file through a temporary name, so a reader never sees half of it.
pub fn write_atomically(path: &Path, data: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, data)?;
    std::fs::rename(&tmp, path)
}
