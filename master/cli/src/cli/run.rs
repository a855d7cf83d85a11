//! `cosim run EXPERIMENT`: one run, results to CSV, a timing summary.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use cosim_core::experiment::{self, Experiment};
use cosim_core::observer::{CsvWriter, Decimated};
use cosim_core::recording::Recording;
use cosim_core::{Error, Replay, SessionOptions, Setup};

use super::{
    EXIT_FMU_CRASHED, EXIT_INVALID_INPUT, EXIT_OK, EXIT_REALTIME_NOT_KEPT, EXIT_RUN_FAILED,
    EXIT_STEP_TIMEOUT,
};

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
    /// The experiment file (TOML, see docs/experiment-format.md), or an FMU alone
    /// (`model.fmu`: its DefaultExperiment, every output recorded, the results in
    /// fmpy's layout in <model>_out.csv; --set takes its variables' own names).
    pub experiment: PathBuf,
    /// Start time (s), over the experiment's (or the FMU's DefaultExperiment).
    #[arg(long)]
    pub start_time: Option<f64>,
    /// Stop time (s), over the experiment's.
    #[arg(long)]
    pub stop_time: Option<f64>,
    /// Communication step (s), over the experiment's.
    #[arg(long)]
    pub step: Option<f64>,
    /// Record every this many seconds (a whole number of steps; default every step).
    #[arg(long)]
    pub output_interval: Option<f64>,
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
    /// Write every N-th recorded row (and the last) to the results file; the
    /// metrics still see every recorded row. `cosim sweep` writes its runs so.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub write_every: u64,
    /// From the global -q/--quiet: print nothing but errors.
    #[arg(skip)]
    pub quiet: bool,
    /// Drive inputs from a CSV file in fmpy's layout: time first, then one column per
    /// input by name (`<instance>.<input>`; a bare FMU's inputs by their own names).
    /// Continuous Reals are interpolated linearly, Integers, Booleans and discrete
    /// Reals held; two rows of one time are an event.
    #[arg(long, value_name = "FILE")]
    pub input: Option<PathBuf>,
    /// Stop the run when a step (or the initialization) has not completed within
    /// this many seconds of wall time, naming the instance that hangs (exit 5);
    /// over the experiment's `step_timeout`.
    #[arg(long, value_name = "SECONDS")]
    pub step_timeout: Option<f64>,
    /// Refuse an FMU whose model description has warnings too (incompleteness
    /// fmpy tolerates, docs/fmu-checks.md), not only errors.
    #[arg(long)]
    pub strict: bool,
    /// Record these variables instead of the experiment's [record] variables (or,
    /// for an FMU alone, instead of every output), by name or glob pattern (a bare
    /// FMU's by their own names). Repeatable.
    #[arg(long = "record", value_name = "VARIABLE")]
    pub record: Vec<String>,
    /// Run every FMU instance in a worker process of its own (isolation =
    /// "process"): a crash or hang in an FMU ends the run with a message naming
    /// the instance, the call and t (exit 6 or 5), the results so far kept.
    #[arg(long)]
    pub isolate: bool,
    /// Step the instances one after the other on this thread (a jacobi run's
    /// parallel = "never"; the other algorithms always do; the values are the
    /// same): what a sweep asks of runs that already run side by side.
    #[arg(long)]
    pub sequential: bool,
    /// Serve a live view of the run in the browser (docs/live-view.md) on
    /// ADDR:PORT (default 127.0.0.1 and a free port; the address is printed). Any
    /// address but loopback needs the random token printed in the URL. The view
    /// records the variables its picture draws from besides [record]'s.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:0")]
    pub live: Option<String>,
    /// With --live: hold the start of the run until a page has connected, at most
    /// this many seconds.
    #[arg(long, value_name = "SECONDS", requires = "live")]
    pub live_wait: Option<f64>,
}

pub fn run(args: &Args, cache: &Path) -> u8 {
    match execute(args, cache) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("cosim run: {e}");
            let signal = SIGNAL.load(Ordering::SeqCst);
            let status = e.slave_error().map(|s| s.status.as_str());
            if signal != 0 {
                (128 + signal).min(255) as u8
            } else if status == Some(cosim_core::isolation::STATUS_CRASHED) {
                // An isolated FMU's worker died: the same as a crash in process.
                EXIT_FMU_CRASHED
            } else if status == Some(cosim_core::isolation::STATUS_TIMED_OUT) {
                EXIT_STEP_TIMEOUT
            } else if e.is_input_error() {
                EXIT_INVALID_INPUT
            } else {
                EXIT_RUN_FAILED
            }
        }
    }
}

/// An experiment file or an SSP (its FMUs unpacked into `cache`).
fn load(file: &Path, cache: &Path) -> Result<Experiment, cosim_core::experiment::ExperimentError> {
    if cosim_ssp::is_ssp(file) {
        cosim_file::load_ssp_in(file, cache)
    } else {
        cosim_file::load_experiment(file)
    }
}

/// Applies a `--set NAME=VALUE` ([`cosim_file::apply_set`]).
pub fn apply_set(exp: &mut Experiment, spec: &str) -> Result<(), Error> {
    Ok(cosim_file::apply_set(exp, spec)?)
}

/// Stops the process when the run has not completed a step for `timeout` of wall
/// time (an FMU that hangs in a call never returns to the loop): says which
/// instance is in fmi2DoStep, and since when, and exits with [`EXIT_STEP_TIMEOUT`].
/// The results file keeps the rows flushed so far (whole lines). Dropping it ends
/// the watch.
struct Watchdog {
    done: Arc<AtomicBool>,
}

impl Watchdog {
    /// `isolated[i]`: instance i runs in a worker process, which times out on its own.
    fn start(
        session: &cosim_core::Session,
        timeout: std::time::Duration,
        isolated: Vec<bool>,
    ) -> Watchdog {
        use cosim_core::system::Activity;
        let live = session.liveness();
        let names = session.instance_names();
        let done = Arc::new(AtomicBool::new(false));
        let stop = done.clone();
        let poll = (timeout / 10).clamp(
            std::time::Duration::from_millis(1),
            std::time::Duration::from_millis(100),
        );
        let spawned = std::thread::Builder::new()
            .name("cosim-watchdog".into())
            .spawn(move || {
                let (mut seen, mut since) = (live.steps(), std::time::Instant::now());
                while !stop.load(Ordering::Acquire) {
                    std::thread::sleep(poll);
                    let steps = live.steps();
                    if steps != seen {
                        (seen, since) = (steps, std::time::Instant::now());
                        continue;
                    }
                    if since.elapsed() < timeout || stop.load(Ordering::Acquire) {
                        continue;
                    }
                    let now = live.now();
                    if let Activity::Stepping { slave, .. } | Activity::Initializing { slave } = now
                        && isolated.get(slave).copied().unwrap_or(false)
                    {
                        continue; // its worker is stopped at the timeout
                    }
                    // Where it cannot tell which instance is in a call (a get/set,
                    // the parallel workers), an isolated one may be: its own
                    // timeout comes first; the watchdog waits for a second one.
                    if matches!(now, Activity::Between | Activity::SteppingAll { .. })
                        && isolated.iter().any(|&i| i)
                        && since.elapsed() < 2 * timeout
                    {
                        continue;
                    }
                    let what = match live.now() {
                        Activity::Stepping { slave, time } => format!(
                            "instance '{}' has not returned from fmi2DoStep at t = {time} s",
                            names.get(slave).map_or("?", String::as_str)
                        ),
                        Activity::SteppingAll { time } => format!(
                            "the instances stepping in parallel at t = {time} s have not all returned from fmi2DoStep"
                        ),
                        Activity::Initializing { slave } => format!(
                            "instance '{}' has not returned from its initialization",
                            names.get(slave).map_or("?", String::as_str)
                        ),
                        Activity::Between => format!(
                            "the run has not moved since step {steps} (in the initialization, an exchange or a get/set call)"
                        ),
                    };
                    eprintln!(
                        "cosim run: no step completed in {} s (step_timeout): {what}; the run is stopped (exit {EXIT_STEP_TIMEOUT}); the results written so far are kept",
                        timeout.as_secs_f64()
                    );
                    super::crash::exiting();
                    std::process::exit(i32::from(EXIT_STEP_TIMEOUT));
                }
            });
        if let Err(e) = spawned {
            eprintln!("cosim run: cannot start the step_timeout watchdog: {e}; running without it");
        }
        Watchdog { done }
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
    }
}

/// The instance name of a bare FMU run (not in its results' header).
const BARE: &str = "model";

/// Whether `path` is an FMU to run alone (an `.fmu` file, or an unpacked FMU's
/// folder) rather than an experiment file.
fn is_bare_fmu(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("fmu"))
        || path.join("modelDescription.xml").is_file()
}

/// Where a bare run writes by default: `<model>_out.csv` in the current folder, as
/// `fmpy simulate` does.
fn bare_results_path(fmu: &Path) -> PathBuf {
    let stem = fmu
        .file_stem()
        .map_or_else(|| "model".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}_out.csv"))
}

/// The experiment of an FMU run alone: its DefaultExperiment (else 0 to 1 s in 500
/// steps, as fmpy), one instance, every output recorded; and whether the step is
/// that default (no stepSize).
fn bare_experiment(fmu: &Path, cache: &Path, quiet: bool) -> Result<(Experiment, bool), Error> {
    let (_, md) = cosim_core::fmu::load_description(fmu, cache).map_err(|source| Error::Fmu {
        instance: BARE.into(),
        fmu: fmu.to_owned(),
        source,
    })?;
    let de = md.default_experiment.unwrap_or_default();
    let start = de.start_time.unwrap_or(0.0);
    let stop = de.stop_time.unwrap_or(start + 1.0);
    let step = de.step_size.unwrap_or((stop - start) / 500.0);
    // In fmpy's order: the Reals, then the Integers (and Enumerations), then the
    // Booleans, each in the file's order. Strings are not recorded.
    use cosim_core::description::{BaseType, Causality};
    let mut outputs: Vec<(u8, String)> = md
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .filter_map(|v| {
            let rank = match v.kind.base_type() {
                BaseType::Real => 0,
                BaseType::Integer => 1,
                BaseType::Boolean => 2,
                BaseType::String => return None,
            };
            Some((rank, format!("{BARE}.{}", v.name)))
        })
        .collect();
    outputs.sort_by_key(|(rank, _)| *rank);
    let outputs: Vec<String> = outputs.into_iter().map(|(_, name)| name).collect();
    if outputs.is_empty() && !quiet {
        eprintln!(
            "cosim run: {} declares no outputs: the results hold the time only",
            fmu.display()
        );
    }
    let absolute =
        std::path::absolute(fmu).map_err(|e| Error::Setup(format!("{}: {e}", fmu.display())))?;
    let name = fmu.file_stem().map(|s| s.to_string_lossy().into_owned());
    let mut exp = Experiment::new(start, stop, step)
        .instance(BARE, experiment::InstanceSpec::fmu(absolute))
        .record(outputs);
    if let Some(name) = name {
        exp = exp.named(&name);
    }
    Ok((exp, de.step_size.is_none()))
}

/// `--start-time`, `--stop-time`, `--step` and `--output-interval`.
fn times_from_args(exp: &mut Experiment, args: &Args) -> Result<(), Error> {
    if let Some(t) = args.start_time {
        exp.start = t;
    }
    if let Some(t) = args.stop_time {
        exp.stop = t;
    }
    if let Some(h) = args.step {
        exp.step = h;
    }
    if let Some(interval) = args.output_interval {
        let n = interval / exp.step;
        let whole = n.round();
        if !(whole >= 1.0 && (n - whole).abs() <= 1e-9 * whole) {
            return Err(Error::Setup(format!(
                "--output-interval {interval} s is not a whole number of steps of {} s; use a multiple of the step",
                exp.step
            )));
        }
        exp.record.get_or_insert_with(Default::default).decimation = whole as u64;
    }
    Ok(())
}

/// One run; its exit code when it ran to the end (0, or 4 when a real-time run did
/// not keep real time).
fn execute(args: &Args, cache: &Path) -> Result<u8, Error> {
    let stop = stop_on_signals()?;
    let bare = is_bare_fmu(&args.experiment);
    let (mut exp, default_step) = if bare {
        bare_experiment(&args.experiment, cache, args.quiet)?
    } else {
        (load(&args.experiment, cache)?, false)
    };
    times_from_args(&mut exp, args)?;
    if default_step && args.step.is_none() {
        // No step anywhere: 500 steps over the span as given (fmpy's default).
        exp.step = (exp.stop - exp.start) / 500.0;
    }
    if !args.record.is_empty() {
        let names = args.record.iter().map(|n| match bare {
            true => format!("{BARE}.{n}"),
            false => n.clone(),
        });
        exp.record.get_or_insert_with(Default::default).variables = Some(names.collect());
    }
    if args.step_timeout.is_some() {
        exp.step_timeout = args.step_timeout;
    }
    if args.sequential && exp.algorithm == experiment::AlgorithmName::Jacobi {
        exp.algorithm_options.parallel = Some(cosim_core::algorithm::Parallel::Never);
    }
    if args.isolate {
        for spec in exp.instances.values_mut() {
            if spec.fmu.file().is_some() {
                spec.isolation = experiment::Isolation::Process;
            }
        }
    }
    if let Some(file) = &args.input {
        exp.input_table(file, bare.then_some(BARE))
            .map_err(|m| Error::Setup(format!("--input: {m}")))?;
    }
    for spec in &args.set {
        if bare
            && !["start=", "stop=", "step="]
                .iter()
                .any(|p| spec.starts_with(p))
        {
            // A bare FMU's variables by their own names.
            apply_set(&mut exp, &format!("{BARE}.{spec}"))?;
        } else {
            apply_set(&mut exp, spec)?;
        }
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
        strict: args.strict,
    };
    let mut setup = Setup::new(&exp, &options)?;
    if let Some(addr) = &args.live {
        super::live::check_address(addr)?;
        if let Some(more) = super::live::record_for_picture(&mut exp, &setup) {
            if !args.quiet {
                eprintln!(
                    "live view: also recording {} for its picture",
                    more.join(", ")
                );
            }
            setup = Setup::new(&exp, &options)?;
        }
    }
    let resolved = setup.resolved();
    if resolved.recorded.is_empty() && !args.quiet && !bare {
        eprintln!(
            "cosim run: nothing is recorded ([record] variables names none, or, without it, no instance has outputs): the results hold the time only; name the variables to record in [record] variables"
        );
    }
    let results = match &resolved.output {
        Some(o) => o.clone(),
        None if bare => bare_results_path(&args.experiment),
        None => args.experiment.with_extension("csv"),
    };
    let output = match &args.output {
        Some(o) => o.clone(),
        None if !options.replays.is_empty() => replay_results_path(&results),
        None => results,
    };
    // Where the results come from, beside them (written first: a crash keeps it).
    let provenance =
        cosim_core::provenance::Provenance::of(&setup, &args.set).with_commit(env!("COSIM_COMMIT"));
    let provenance_file = provenance_path(&output);
    write_atomically(
        &provenance_file,
        serde_json::to_string_pretty(&provenance.to_json())
            .unwrap_or_default()
            .as_bytes(),
    )
    .map_err(|e| Error::Setup(format!("{}: {e}", provenance_file.display())))?;
    // Programs the experiment needs beside its FMUs (a robot emulator) start here.
    let mut session = setup.session()?;
    session.stop_when(stop.clone());
    super::crash::report_crashes_of(&session);
    // The live view's server first (an address it cannot bind fails before the
    // results file is made), then the results file (a path that cannot be written
    // fails before any wait), then `--live-wait`, before the watchdog: the wait is
    // not a step that hangs (a signal ends it).
    let live = match &args.live {
        Some(addr) => Some(super::live::LiveRun::start(addr, &setup, &mut session)?),
        None => None,
    };
    let mut csv = match CsvWriter::create(&output) {
        Ok(csv) => csv,
        Err(e) => {
            let e = Error::Setup(e.to_string());
            if let Some(live) = live {
                live.end(Some(&e));
            }
            return Err(e);
        }
    };
    if bare {
        csv = csv.fmpy_header(&format!("{BARE}."));
    }
    // Telemetry and hardware recordings are written beside the results as the run
    // goes (the recordings' files are created now: before any wait).
    if let Err(e) = session.run_files_beside(&output) {
        if let Some(live) = live {
            live.end(Some(&e));
        }
        return Err(e);
    }
    if args.write_every > 1 {
        session.observe(Box::new(Decimated::new(csv, args.write_every)));
    } else {
        session.observe(Box::new(csv));
    }
    if let Some(live) = &live {
        live.wait(args.live_wait, &stop, args.quiet);
    }
    // Setup checked it. Isolated instances time out on their own (their worker is
    // stopped and the run ends as failed); the watchdog is for those in process.
    let timeout = exp.step_timeout.map(std::time::Duration::from_secs_f64);
    let isolated: Vec<bool> = resolved.instances.iter().map(|i| i.isolated).collect();
    let watchdog = match timeout {
        Some(t) if !isolated.iter().all(|&i| i) => Some(Watchdog::start(&session, t, isolated)),
        _ => None,
    };
    let result = session.run();
    drop(watchdog);
    // Telemetry and hardware recordings, also of a failed run (its steps so far).
    let files = session.write_run_files(&output, result.is_ok());
    // Free the instances (a hardware adapter says bye), then let the companions end.
    for e in session.close(std::time::Duration::from_secs(5)) {
        eprintln!("cosim run: {e}");
    }
    // The pages get the end after the robot got its bye (waiting for them first
    // could let its watchdog stop it).
    if let Some(live) = live {
        live.end(result.as_ref().err());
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
                    match super::whole_number(*v) {
                        Some(n) => eprintln!("  {name:width$}  {n}"),
                        None => eprintln!("  {name:width$}  {v:.6}"),
                    }
                }
            }
            // Absolute, without the `..` of paths relative to the experiment file.
            let shown = cosim_core::provenance::shown;
            eprintln!("results: {}", shown(&output));
            if let Ok(files) = &files {
                for (what, path) in files {
                    eprintln!("{what}: {}", shown(path));
                }
            }
            eprintln!("provenance: {}", shown(&provenance_file));
        }
        if let Some(path) = &args.summary_json {
            let written = files.as_ref().map(Vec::as_slice).unwrap_or(&[]);
            let error = result.as_ref().err().map(|e| e.to_string());
            let json =
                cosim_core::report::summary_json(s, error.as_deref(), written, Some(&provenance));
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

/// Where the provenance of the results file `results` goes: `X.provenance.json`
/// beside `X.csv`.
pub fn provenance_path(results: &Path) -> PathBuf {
    results.with_extension("provenance.json")
}

/// Writes a file through a temporary name, so a reader never sees half of it.
pub fn write_atomically(path: &Path, data: &[u8]) -> std::io::Result<()> {
    cosim_core::write_atomically(path, |w| w.write_all(data))
}
