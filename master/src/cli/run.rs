//! `cosim run EXPERIMENT`: one run, results to CSV, a timing summary.

use std::path::{Path, PathBuf};

use super::{EXIT_INVALID_INPUT, EXIT_OK, EXIT_RUN_FAILED};
use crate::experiment::{self, Experiment};
use crate::observer::{CsvWriter, Observer};
use crate::recording::Recording;
use crate::runner::{self, LoadedFmus, Replay, RunOptions, RunnerError};

/// The `--replay` specs: instance and recording file, checked against the experiment.
fn replay_specs(specs: &[String], exp: &Experiment) -> Result<Vec<(String, PathBuf)>, RunnerError> {
    let mut out: Vec<(String, PathBuf)> = Vec::new();
    for spec in specs {
        let fail = |m: String| RunnerError::Setup(format!("--replay {spec}: {m}"));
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
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: &Args, cache: &Path) -> u8 {
    match execute(args, cache) {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("cosim run: {e}");
            if e.is_input_error() {
                EXIT_INVALID_INPUT
            } else {
                EXIT_RUN_FAILED
            }
        }
    }
}

fn execute(args: &Args, cache: &Path) -> Result<(), RunnerError> {
    let mut exp = experiment::load(&args.experiment)?;
    for spec in &args.set {
        exp.apply_override(spec)?;
    }
    let options = RunOptions {
        cache_dir: cache.to_owned(),
        fmi_log: args.fmi_log,
        fmu_debug_log: args.fmu_debug,
    };
    let replay_specs = replay_specs(&args.replay, &exp)?;
    // Read first: a bad recording fails before anything starts.
    let mut replays = Vec::new();
    for (instance, file) in &replay_specs {
        replays.push(Replay {
            instance: instance.clone(),
            recording: Recording::read(file)?,
        });
    }
    // Programs the experiment needs beside its FMUs (a robot emulator), first; a
    // replay runs offline and needs none.
    let mut companions = Vec::new();
    if replays.is_empty() {
        for spec in &exp.companions {
            companions.push(
                crate::companion::Companion::start(spec, exp.dir()).map_err(RunnerError::Setup)?,
            );
        }
    } else if !exp.companions.is_empty() && !args.quiet {
        eprintln!(
            "replay: the experiment's [[companions]] are not started (a replay runs offline)"
        );
    }
    let replayed: Vec<&str> = replay_specs.iter().map(|(n, _)| n.as_str()).collect();
    let fmus = LoadedFmus::load_for_replay(&exp, &options.cache_dir, &replayed)?;
    let resolved = fmus.resolve(&exp)?;
    let results = resolved
        .output
        .clone()
        .unwrap_or_else(|| args.experiment.with_extension("csv"));
    let output = match &args.output {
        Some(o) => o.clone(),
        None if !replays.is_empty() => replay_results_path(&results),
        None => results,
    };
    let metrics = resolved.metrics.clone();
    let mut prepared = runner::prepare_with(&exp, &fmus, resolved, &options, replays)?;
    let mut csv = CsvWriter::create(&output).map_err(|e| RunnerError::Setup(e.to_string()))?;
    let result = runner::execute(&mut prepared, &mut [&mut csv as &mut dyn Observer]);
    drop(csv);
    // Telemetry and hardware recordings, also of a failed run (its steps so far).
    let files = runner::write_run_files(&prepared, &output, result.is_ok());
    // Free the instances (a hardware adapter says bye), then let the companions end.
    drop(prepared);
    for c in companions {
        if let Err(e) = c.finish(std::time::Duration::from_secs(5)) {
            eprintln!("cosim run: {e}");
        }
    }
    // The metrics of a completed run, from the recording just written.
    let values = match (&result, metrics.is_empty()) {
        (Ok(_), false) => Some(
            experiment::metric_values(&output, &metrics)
                .map_err(|e| RunnerError::Setup(format!("computing [metrics]: {e}")))?,
        ),
        _ => None,
    };
    let summary = match &result {
        Ok(s) => Some(s.clone()),
        Err(RunnerError::Run(f)) => Some(f.summary.clone()),
        Err(_) => None,
    };
    if let Some(s) = &summary {
        if !args.quiet {
            eprint!("{}", s.report());
            if let Some(values) = &values {
                eprintln!("metrics:");
                let width = metrics.iter().map(|m| m.name.len()).max().unwrap_or(0);
                for (m, v) in metrics.iter().zip(values) {
                    eprintln!("  {:width$}  {v:.6}", m.name);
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
            let named: Vec<(&str, f64)> = match &values {
                Some(v) => metrics
                    .iter()
                    .map(|m| m.name.as_str())
                    .zip(v.iter().copied())
                    .collect(),
                None => Vec::new(),
            };
            let written = files.as_ref().map(Vec::as_slice).unwrap_or(&[]);
            let json = summary_json(s, result.as_ref().err(), &named, written);
            write_atomically(path, json.as_bytes())
                .map_err(|e| RunnerError::Setup(format!("{}: {e}", path.display())))?;
        }
    }
    match (result, files) {
        (Err(e), _) => Err(e),
        (Ok(_), Err(e)) => Err(e),
        (Ok(_), Ok(_)) => Ok(()),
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

fn json_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A JSON number; NaN and infinities (not JSON) as null.
fn json_number(x: f64) -> String {
    if x.is_finite() {
        format!("{x:?}")
    } else {
        "null".into()
    }
}

fn percentiles_json(q: &crate::realtime::Percentiles) -> String {
    format!(
        "{{\"p50\":{},\"p99\":{},\"p999\":{},\"max\":{}}}",
        json_number(q.p50),
        json_number(q.p99),
        json_number(q.p999),
        json_number(q.max)
    )
}

fn summary_json(
    s: &crate::execution::RunSummary,
    error: Option<&RunnerError>,
    metrics: &[(&str, f64)],
    files: &[(String, PathBuf)],
) -> String {
    let instances: Vec<String> = s
        .per_instance
        .iter()
        .map(|(n, d, c)| {
            format!(
                "{{\"name\":{},\"do_step_s\":{},\"calls\":{c}}}",
                json_string(n),
                d.as_secs_f64()
            )
        })
        .collect();
    let metrics: Vec<String> = metrics
        .iter()
        .map(|(n, v)| format!("{}:{}", json_string(n), json_number(*v)))
        .collect();
    let pct = percentiles_json;
    let do_step: Vec<String> = s
        .do_step
        .iter()
        .map(|(n, q)| format!("{}:{}", json_string(n), pct(q)))
        .collect();
    let round_trip: Vec<String> = s
        .round_trip
        .iter()
        .map(|(n, q)| format!("{}:{}", json_string(n), pct(q)))
        .collect();
    let pacing = match &s.pacing {
        None => "null".to_string(),
        Some(p) => {
            let measured = match &p.measured {
                None => String::new(),
                Some(m) => format!(
                    ",\"max_step_s\":{},\"overruns\":{},\"interval_s\":{},\"sim_per_wall\":{}",
                    json_number(m.max_step),
                    m.overruns,
                    pct(&m.interval),
                    json_number(m.sim_per_wall)
                ),
            };
            format!(
                "{{\"mode\":{},\"slowdown\":{},\"on_missed\":{},\"scheduling\":{},\"missed\":{},\"skipped\":{},\"lateness_s\":{},\"step_wall_s\":{},\"do_step_s\":{{{}}},\"round_trip_s\":{{{}}}{}}}",
                json_string(if p.measured.is_some() {
                    "measured"
                } else {
                    "paced"
                }),
                json_number(p.slowdown),
                json_string(p.policy.name()),
                json_string(&p.scheduling),
                p.missed,
                p.skipped,
                pct(&p.lateness),
                pct(&p.step_wall),
                do_step.join(","),
                round_trip.join(","),
                measured
            )
        }
    };
    let replay: Vec<String> = s
        .replay
        .iter()
        .map(|r| {
            let first = match &r.first_difference {
                None => "null".to_string(),
                Some(d) => format!(
                    "{{\"step\":{},\"t\":{},\"input\":{},\"recorded\":{},\"replayed\":{}}}",
                    d.step.map_or("null".to_string(), |k| k.to_string()),
                    json_number(d.time),
                    json_string(&d.variable),
                    json_number(d.recorded),
                    json_number(d.replayed)
                ),
            };
            format!(
                "{{\"instance\":{},\"recording\":{},\"steps\":{},\"recorded_steps\":{},\"inputs_identical\":{},\"compared\":{},\"differing_steps\":{},\"first_difference\":{},\"max_deviation\":{}}}",
                json_string(&r.instance),
                json_string(&r.recording.display().to_string()),
                r.steps,
                r.recorded_steps,
                r.identical(),
                r.compared,
                r.differing_steps,
                first,
                json_number(r.max_deviation)
            )
        })
        .collect();
    let files: Vec<String> = files
        .iter()
        .map(|(what, path)| {
            format!(
                "{{\"what\":{},\"path\":{}}}",
                json_string(what),
                json_string(&path.display().to_string())
            )
        })
        .collect();
    format!(
        "{{\"ok\":{},\"error\":{},\"algorithm\":{},\"steps\":{},\"final_time\":{},\"wall_s\":{},\"output_s\":{},\"overhead_s\":{},\"instances\":[{}],\"metrics\":{{{}}},\"pacing\":{},\"replay\":[{}],\"files\":[{}]}}\n",
        error.is_none(),
        error.map_or("null".to_string(), |e| json_string(&e.to_string())),
        json_string(s.algorithm),
        s.steps,
        s.final_time,
        s.wall.as_secs_f64(),
        s.output.as_secs_f64(),
        s.overhead.as_secs_f64(),
        instances.join(","),
        metrics.join(","),
        pacing,
        replay.join(","),
        files.join(",")
    )
}
