//! `cosim sweep EXPERIMENT`: every run of the experiment's `[sweep]` in its own
//! worker process (`cosim run` with `--set` overrides), so a crashing FMU loses
//! that run only; a progress bar; a summary CSV with one row per run and the
//! chosen metrics.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use std::collections::BTreeMap;

use cosim_core::experiment::Value;
use cosim_core::{Error, SessionOptions, Setup};

use super::{EXIT_INVALID_INPUT, EXIT_OK, EXIT_SWEEP_PARTIAL};
use cosim_file::sweep::{self as sweep_plan, Run};

#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The experiment file, with a [sweep] section.
    pub experiment: PathBuf,
    /// Override a value in every run: instance.variable=value. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Worker processes at once (default: the number of CPUs).
    #[arg(long, short)]
    pub jobs: Option<usize>,
    /// Folder for the runs' results and summary.csv (default: <experiment>-sweep/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Stop a run (its worker is killed) that has not ended after this many seconds
    /// of wall time: it is reported as failed, timed out, and the sweep goes on.
    #[arg(long, value_name = "SECONDS")]
    pub run_timeout: Option<f64>,
}

/// What one run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub ok: bool,
    pub message: String,
    pub metrics: Vec<f64>,
    pub wall: Duration,
}

pub fn run(args: &Args, cache: &Path, log_level: &str) -> u8 {
    match execute(args, cache, log_level) {
        Ok((summary, failed, total)) => {
            eprintln!(
                "cosim sweep: {} of {total} runs succeeded; summary: {}",
                total - failed,
                summary.display()
            );
            if failed == 0 {
                EXIT_OK
            } else {
                EXIT_SWEEP_PARTIAL
            }
        }
        Err(e) => {
            eprintln!("cosim sweep: {e}");
            EXIT_INVALID_INPUT
        }
    }
}

/// `--set` text for a sweep value; Strings are quoted so that "42" stays a String.
fn override_spec(name: &str, value: &Value) -> String {
    format!("{name}={value}")
}

fn execute(args: &Args, cache: &Path, log_level: &str) -> Result<(PathBuf, usize, usize), Error> {
    let file = cosim_file::load(&args.experiment)?;
    let mut exp = file.experiment;
    for spec in &args.set {
        super::run::apply_set(&mut exp, spec)?;
    }
    let Some(spec) = file.sweep else {
        return Err(Error::Setup(format!(
            "{} has no [sweep] section; use `cosim run` for a single run",
            args.experiment.display()
        )));
    };
    // Load and plan once here, so that every mistake is reported before any run starts.
    let options = SessionOptions {
        cache_dir: cache.to_owned(),
        ..SessionOptions::default()
    };
    let setup = Setup::new(&exp, &options)?;
    let descriptions: BTreeMap<String, _> = exp
        .instances
        .keys()
        .filter_map(|n| Some((n.to_string(), setup.description(n)?)))
        .collect();
    let sweep = sweep_plan::plan(&exp, &spec, &descriptions)?;
    // Each run's own provenance is in its run-NNNN.provenance.json and .json.
    let provenance =
        cosim_core::provenance::Provenance::of(&setup, &args.set).with_commit(env!("COSIM_COMMIT"));
    drop(setup);
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .experiment
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        args.experiment.with_file_name(format!("{stem}-sweep"))
    });
    std::fs::create_dir_all(&out).map_err(|e| Error::Setup(format!("{}: {e}", out.display())))?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let run_timeout = match args.run_timeout {
        Some(t) if t.is_finite() && t > 0.0 => Some(Duration::from_secs_f64(t)),
        Some(t) => {
            return Err(Error::Setup(format!(
                "--run-timeout {t}: it must be a positive number of seconds"
            )));
        }
        None => None,
    };
    let exe = std::env::current_exe()
        .map_err(|e| Error::Setup(format!("cannot find the cosim executable: {e}")))?;

    let bar = indicatif::ProgressBar::new(sweep.runs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {elapsed} (eta {eta})  {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut results: Vec<Option<RunResult>> = vec![None; sweep.runs.len()];
    let mut running: Vec<(usize, Child, Instant)> = Vec::new();
    let mut next = 0;
    let mut failed = 0;
    while next < sweep.runs.len() || !running.is_empty() {
        while running.len() < jobs && next < sweep.runs.len() {
            let run = &sweep.runs[next];
            let base = out.join(format!("run-{:04}", run.index));
            let log = std::fs::File::create(base.with_extension("log"))
                .map_err(|e| Error::Setup(format!("{}: {e}", base.display())))?;
            let mut cmd = Command::new(&exe);
            cmd.arg("--cache")
                .arg(cache)
                .arg("--log-level")
                .arg(log_level)
                .arg("run")
                .arg(&args.experiment);
            for s in &args.set {
                cmd.arg("--set").arg(s);
            }
            for (name, value) in &run.overrides {
                cmd.arg("--set").arg(override_spec(name, value));
            }
            for (name, definition) in &sweep.extra_metrics {
                cmd.arg("--metric").arg(format!("{name}={definition}"));
            }
            cmd.arg("--output").arg(base.with_extension("csv"));
            cmd.arg("--summary-json").arg(base.with_extension("json"));
            cmd.arg("--quiet")
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::from(log));
            let child = cmd
                .spawn()
                .map_err(|e| Error::Setup(format!("starting a worker ({}): {e}", exe.display())))?;
            running.push((next, child, Instant::now()));
            next += 1;
        }
        let mut k = 0;
        while k < running.len() {
            if let Some(limit) = run_timeout
                && running[k].2.elapsed() > limit
                && matches!(running[k].1.try_wait(), Ok(None))
            {
                // A run that hangs (an FMU that never returns): its worker is ours.
                let (i, mut child, started) = running.swap_remove(k);
                let _ = child.kill();
                let _ = child.wait();
                failed += 1;
                bar.set_message(format!("{failed} failed"));
                let base = out.join(format!("run-{:04}", sweep.runs[i].index));
                let log = std::fs::read_to_string(base.with_extension("log")).unwrap_or_default();
                let last = log
                    .lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("");
                results[i] = Some(RunResult {
                    ok: false,
                    message: format!(
                        "timed out: still running after {} s (--run-timeout), the worker was stopped; {last}",
                        limit.as_secs_f64()
                    ),
                    metrics: vec![],
                    wall: started.elapsed(),
                });
                bar.inc(1);
                continue;
            }
            match running[k].1.try_wait() {
                Ok(Some(status)) => {
                    let (i, _, started) = running.swap_remove(k);
                    let base = out.join(format!("run-{:04}", sweep.runs[i].index));
                    let r = collect(&base, status, started.elapsed(), &sweep.metrics);
                    if !r.ok {
                        failed += 1;
                        bar.set_message(format!("{failed} failed"));
                    }
                    results[i] = Some(r);
                    bar.inc(1);
                }
                Ok(None) => k += 1,
                Err(e) => {
                    let (i, _, started) = running.swap_remove(k);
                    failed += 1;
                    results[i] = Some(RunResult {
                        ok: false,
                        message: format!("waiting for the worker: {e}"),
                        metrics: vec![],
                        wall: started.elapsed(),
                    });
                    bar.inc(1);
                }
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    bar.finish();
    let sidecar = out.join("summary.provenance.json");
    let mut json = provenance.to_json();
    json["runs"] = serde_json::json!(sweep.runs.len());
    super::run::write_atomically(
        &sidecar,
        serde_json::to_string_pretty(&json)
            .unwrap_or_default()
            .as_bytes(),
    )
    .map_err(|e| Error::Setup(format!("{}: {e}", sidecar.display())))?;
    let summary = out.join("summary.csv");
    let text = summary_csv(&sweep.runs, &sweep.metrics, &results);
    super::run::write_atomically(&summary, &text)
        .map_err(|e| Error::Setup(format!("{}: {e}", summary.display())))?;
    Ok((summary, failed, sweep.runs.len()))
}

/// Reads one finished run's files: status from the exit code and log, metrics from
/// its summary.
fn collect(
    base: &Path,
    status: std::process::ExitStatus,
    wall: Duration,
    metrics: &[String],
) -> RunResult {
    let code = status.code();
    let log = std::fs::read_to_string(base.with_extension("log")).unwrap_or_default();
    let last_line = log
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("")
        .to_owned();
    let failed = |message: String| RunResult {
        ok: false,
        message,
        metrics: vec![],
        wall,
    };
    let mut note = String::new();
    match code {
        Some(0) => {}
        // A real-time run that did not keep real time is complete: its metrics count,
        // and the sweep says so.
        Some(c) if c == i32::from(super::EXIT_REALTIME_NOT_KEPT) => {
            note = format!("real time not kept: {last_line}");
        }
        Some(c) => return failed(format!("exit code {c}: {last_line}")),
        None => {
            use std::os::unix::process::ExitStatusExt;
            let signal =
                status.signal().map_or(
                    "a signal".to_string(),
                    |s| match super::crash::signal_name(s) {
                        Some(name) => format!("signal {s} ({name})"),
                        None => format!("signal {s}"),
                    },
                );
            return failed(format!(
                "the worker was killed by {signal} (a crash in an FMU?): {last_line}"
            ));
        }
    }
    let json = base.with_extension("json");
    let values = std::fs::read_to_string(&json)
        .map_err(|e| e.to_string())
        .and_then(|text| cosim_core::report::read_metrics(&text));
    match values {
        Ok(values) => RunResult {
            ok: true,
            message: note,
            metrics: metrics
                .iter()
                .map(|m| {
                    values
                        .iter()
                        .find(|(n, _)| n == m)
                        .map_or(f64::NAN, |(_, v)| *v)
                })
                .collect(),
            wall,
        },
        Err(e) => failed(format!("reading {}: {e}", json.display())),
    }
}

/// The summary table: one row per run, its values, metrics, status and wall time.
fn summary_csv(runs: &[Run], metrics: &[String], results: &[Option<RunResult>]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["run".to_string(), "replicate".to_string()];
    if let Some(first) = runs.first() {
        header.extend(first.overrides.iter().map(|(name, _)| name.clone()));
    }
    header.extend(metrics.iter().cloned());
    header.extend([
        "status".to_string(),
        "wall_s".to_string(),
        "message".to_string(),
    ]);
    // Writing to memory cannot fail.
    let _ = w.write_record(&header);
    for (run, r) in runs.iter().zip(results) {
        let mut row = vec![run.index.to_string(), run.replicate.to_string()];
        row.extend(run.overrides.iter().map(|(_, value)| match value {
            Value::String(x) => x.clone(),
            v => v.to_string(),
        }));
        match r {
            Some(r) => {
                for k in 0..metrics.len() {
                    row.push(r.metrics.get(k).map_or(String::new(), |v| format!("{v:?}")));
                }
                row.push(if r.ok { "ok" } else { "failed" }.into());
                row.push(format!("{:.3}", r.wall.as_secs_f64()));
                row.push(r.message.clone());
            }
            None => {
                row.extend(std::iter::repeat_n(String::new(), metrics.len()));
                row.extend(["not run".into(), String::new(), String::new()]);
            }
        }
        let _ = w.write_record(&row);
    }
    w.into_inner().unwrap_or_default()
}
