//! `cosim run EXPERIMENT`: one run, results to CSV, a timing summary.

use std::path::{Path, PathBuf};

use super::{EXIT_INVALID_INPUT, EXIT_OK, EXIT_RUN_FAILED};
use crate::experiment;
use crate::observer::{CsvWriter, Observer};
use crate::runner::{self, LoadedFmus, RunOptions, RunnerError};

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
    // Programs the experiment needs beside its FMUs (a robot emulator), first.
    let mut companions = Vec::new();
    for spec in &exp.companions {
        companions
            .push(crate::companion::Companion::start(spec, exp.dir()).map_err(RunnerError::Setup)?);
    }
    let fmus = LoadedFmus::load(&exp, &options.cache_dir)?;
    let resolved = fmus.resolve(&exp)?;
    let output = args
        .output
        .clone()
        .or_else(|| resolved.output.clone())
        .unwrap_or_else(|| args.experiment.with_extension("csv"));
    let metrics = resolved.metrics.clone();
    let mut prepared = runner::prepare(&exp, &fmus, resolved, &options)?;
    let mut csv = CsvWriter::create(&output).map_err(|e| RunnerError::Setup(e.to_string()))?;
    let result = runner::execute(&mut prepared, &mut [&mut csv as &mut dyn Observer]);
    drop(csv);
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
            let json = summary_json(s, result.as_ref().err(), &named);
            write_atomically(path, json.as_bytes())
                .map_err(|e| RunnerError::Setup(format!("{}: {e}", path.display())))?;
        }
    }
    result.map(drop)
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

fn summary_json(
    s: &crate::execution::RunSummary,
    error: Option<&RunnerError>,
    metrics: &[(&str, f64)],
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
    let pacing = match &s.pacing {
        None => "null".to_string(),
        Some(p) => {
            let pct = |q: &crate::realtime::Percentiles| {
                format!(
                    "{{\"p50\":{},\"p99\":{},\"p999\":{},\"max\":{}}}",
                    json_number(q.p50),
                    json_number(q.p99),
                    json_number(q.p999),
                    json_number(q.max)
                )
            };
            format!(
                "{{\"slowdown\":{},\"on_missed\":{},\"scheduling\":{},\"missed\":{},\"skipped\":{},\"lateness_s\":{},\"step_wall_s\":{}}}",
                json_number(p.slowdown),
                json_string(p.policy.name()),
                json_string(&p.scheduling),
                p.missed,
                p.skipped,
                pct(&p.lateness),
                pct(&p.step_wall)
            )
        }
    };
    format!(
        "{{\"ok\":{},\"error\":{},\"algorithm\":{},\"steps\":{},\"final_time\":{},\"wall_s\":{},\"output_s\":{},\"overhead_s\":{},\"instances\":[{}],\"metrics\":{{{}}},\"pacing\":{}}}\n",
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
        pacing
    )
}
