//! The run summary as JSON (`cosim run --summary-json`): written with serde_json,
//! NaN and infinities as `null`. Field names are the file's schema (the report
//! scripts and a sweep read them).

use std::path::PathBuf;

use serde::Serialize;

use crate::execution::RunSummary;
use crate::realtime::Percentiles;

#[derive(Serialize)]
pub struct SummaryJson<'a> {
    pub ok: bool,
    pub error: Option<String>,
    pub algorithm: &'a str,
    pub steps: u64,
    pub final_time: f64,
    pub wall_s: f64,
    /// The time writing results (null in an offline run, where it is part of
    /// `overhead_s`: `timing_every` > 1).
    pub output_s: Option<f64>,
    /// Rows the loop waited to hand to the results writer thread.
    pub output_waits: u64,
    pub overhead_s: f64,
    /// The doSteps were timed on 1 step in this many and scaled up (1: every step).
    pub timing_every: u64,
    pub instances: Vec<InstanceJson<'a>>,
    /// In the experiment's order (a JSON object keeps it).
    pub metrics: serde_json::Map<String, serde_json::Value>,
    pub pacing: Option<PacingJson<'a>>,
    pub stepping: Option<&'a str>,
    /// The instance that ended the run early (fmi2Terminated), and the time of its step.
    pub ended_by: Option<EndedJson<'a>>,
    pub replay: Vec<ReplayJson<'a>>,
    pub files: Vec<FileJson<'a>>,
    /// Where the result came from ([`crate::provenance::Provenance`]).
    pub provenance: Option<serde_json::Value>,
}

#[derive(Serialize)]
pub struct EndedJson<'a> {
    pub instance: &'a str,
    pub time: f64,
}

#[derive(Serialize)]
pub struct InstanceJson<'a> {
    pub name: &'a str,
    pub do_step_s: f64,
    pub calls: u64,
}

#[derive(Serialize)]
pub struct PercentilesJson {
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

impl From<&Percentiles> for PercentilesJson {
    fn from(q: &Percentiles) -> Self {
        PercentilesJson {
            p50: q.p50,
            p99: q.p99,
            p999: q.p999,
            max: q.max,
        }
    }
}

#[derive(Serialize)]
pub struct PacingJson<'a> {
    pub mode: &'a str,
    pub slowdown: f64,
    pub on_missed: &'a str,
    pub scheduling: &'a str,
    pub missed: u64,
    pub skipped: u64,
    pub lateness_s: PercentilesJson,
    pub step_wall_s: PercentilesJson,
    pub do_step_s: serde_json::Map<String, serde_json::Value>,
    pub round_trip_s: serde_json::Map<String, serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_step_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overruns: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interval_s: Option<PercentilesJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sim_per_wall: Option<f64>,
    pub verdict: VerdictJson,
}

/// Whether a real-time run kept real time, and the counts that decide it.
#[derive(Serialize)]
pub struct VerdictJson {
    pub kept: bool,
    pub late: u64,
    pub steps: u64,
    pub max_missed: f64,
}

#[derive(Serialize)]
pub struct DifferenceJson<'a> {
    pub step: Option<u64>,
    pub t: f64,
    pub input: &'a str,
    pub recorded: f64,
    pub replayed: f64,
}

#[derive(Serialize)]
pub struct ReplayJson<'a> {
    pub instance: &'a str,
    pub recording: String,
    pub steps: u64,
    pub recorded_steps: u64,
    pub inputs_identical: bool,
    pub compared: u64,
    pub differing_steps: u64,
    pub first_difference: Option<DifferenceJson<'a>>,
    pub max_deviation: f64,
}

#[derive(Serialize)]
pub struct FileJson<'a> {
    pub what: &'a str,
    pub path: String,
}

fn percentile_map(items: &[(String, Percentiles)]) -> serde_json::Map<String, serde_json::Value> {
    items
        .iter()
        .map(|(n, q)| {
            let v = serde_json::to_value(PercentilesJson::from(q)).unwrap_or_default();
            (n.clone(), v)
        })
        .collect()
}

/// The summary of a run as JSON text (one line and a newline). `error` is the
/// failure of a run that did not complete; `metrics` are reported for a completed
/// run only.
pub fn summary_json(
    s: &RunSummary,
    error: Option<&str>,
    files: &[(String, PathBuf)],
    provenance: Option<&crate::provenance::Provenance>,
) -> String {
    let metrics = if error.is_none() {
        s.metrics
            .iter()
            .map(|(n, v)| (n.clone(), serde_json::json!(v)))
            .collect()
    } else {
        serde_json::Map::new()
    };
    let pacing = s.pacing.as_ref().map(|p| {
        let m = p.measured.as_ref();
        PacingJson {
            mode: if m.is_some() { "measured" } else { "paced" },
            slowdown: p.slowdown,
            on_missed: p.policy.name(),
            scheduling: &p.scheduling,
            missed: p.missed,
            skipped: p.skipped,
            lateness_s: (&p.lateness).into(),
            step_wall_s: (&p.step_wall).into(),
            do_step_s: percentile_map(&s.do_step),
            round_trip_s: percentile_map(&s.round_trip),
            max_step_s: m.map(|m| m.max_step),
            overruns: m.map(|m| m.overruns),
            interval_s: m.map(|m| (&m.interval).into()),
            sim_per_wall: m.map(|m| m.sim_per_wall),
            verdict: {
                let v = p.verdict();
                VerdictJson {
                    kept: v.kept,
                    late: v.late,
                    steps: v.steps,
                    max_missed: v.max_missed,
                }
            },
        }
    });
    let json = SummaryJson {
        ok: error.is_none(),
        error: error.map(str::to_string),
        algorithm: s.algorithm,
        steps: s.steps,
        final_time: s.final_time,
        wall_s: s.wall.as_secs_f64(),
        output_s: (s.timing_every == 1).then_some(s.output.as_secs_f64()),
        output_waits: s.output_waits,
        overhead_s: s.overhead.as_secs_f64(),
        timing_every: s.timing_every,
        instances: s
            .per_instance
            .iter()
            .map(|(name, d, calls)| InstanceJson {
                name,
                do_step_s: d.as_secs_f64(),
                calls: *calls,
            })
            .collect(),
        metrics,
        pacing,
        stepping: s.stepping.as_deref(),
        ended_by: s.ended_by.as_ref().map(|(instance, time)| EndedJson {
            instance,
            time: *time,
        }),
        replay: s
            .replay
            .iter()
            .map(|r| ReplayJson {
                instance: &r.instance,
                recording: r.recording.display().to_string(),
                steps: r.steps,
                recorded_steps: r.recorded_steps,
                inputs_identical: r.identical(),
                compared: r.compared,
                differing_steps: r.differing_steps,
                first_difference: r.first_difference.as_ref().map(|d| DifferenceJson {
                    step: d.step,
                    t: d.time,
                    input: &d.variable,
                    recorded: d.recorded,
                    replayed: d.replayed,
                }),
                max_deviation: r.max_deviation,
            })
            .collect(),
        provenance: provenance.map(crate::provenance::Provenance::to_json),
        files: files
            .iter()
            .map(|(what, path)| FileJson {
                what,
                path: path.display().to_string(),
            })
            .collect(),
    };
    // Serializing plain structs of numbers and strings cannot fail.
    let mut text = serde_json::to_string(&json).unwrap_or_default();
    text.push('\n');
    text
}

/// Reads the metrics (by name, in order) of a summary written by [`summary_json`];
/// `null` (a NaN) reads as NaN.
pub fn read_metrics(text: &str) -> Result<Vec<(String, f64)>, String> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let Some(map) = v.get("metrics").and_then(|m| m.as_object()) else {
        return Err("no \"metrics\" object".into());
    };
    Ok(map
        .iter()
        .map(|(k, v)| (k.clone(), v.as_f64().unwrap_or(f64::NAN)))
        .collect())
}
