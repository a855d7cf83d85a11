//! The run loop: pacer -> algorithm step -> advance time -> observers, with a
//! summary of where the wall time went.
//!
//! The [`Pacer`] says when each step starts and where it ends: on the grid
//! (free running, paced) or wherever measured intervals or a recording put it
//! (measured mode, replay); the loop runs until the grid's stop.

use std::time::{Duration, Instant};

use crate::algorithm::{Algorithm, RunError};
use crate::observer::{Column, Observer};
use crate::realtime::{FreeRunning, Pacer, PacingSummary, Percentiles};
use crate::recording::ReplayReport;
use crate::system::System;
use crate::telemetry::Telemetry;
use crate::time::TimeGrid;

/// Where a run's wall time went.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub algorithm: &'static str,
    /// Communication steps completed.
    pub steps: u64,
    /// Simulation time reached (s).
    pub final_time: f64,
    pub wall: Duration,
    /// Time inside each instance's `do_step`, and its number of calls (Jacobi
    /// without threads reads the clock once between consecutive calls, so the
    /// few instructions between two calls count as the second one's).
    pub per_instance: Vec<(String, Duration, u64)>,
    /// Time spent by observers (writing results).
    pub output: Duration,
    /// Everything else: exchanging values, the algorithm's own work, get/set calls.
    pub overhead: Duration,
    /// A paced (real-time) run's deadlines, lateness and step times.
    pub pacing: Option<PacingSummary>,
    /// With telemetry: p50, p99, p99.9 and max of each instance's per-step `doStep`
    /// time, in instance order.
    pub do_step: Vec<(String, Percentiles)>,
    /// With telemetry: the same of each hardware instance's round trip.
    pub round_trip: Vec<(String, Percentiles)>,
    /// When the first step was due: the origin of the telemetry's and the hardware
    /// recordings' wall times.
    pub started: Instant,
    /// Instances replayed from recordings: whether the inputs they were given were
    /// the recorded ones.
    pub replay: Vec<ReplayReport>,
}

impl RunSummary {
    /// A human-readable table.
    pub fn report(&self) -> String {
        let pct = |d: Duration| 100.0 * d.as_secs_f64() / self.wall.as_secs_f64().max(1e-12);
        let mut s = format!(
            "{} steps ({}) to t = {} s in {:.3} ms wall time\n",
            self.steps,
            self.algorithm,
            self.final_time,
            self.wall.as_secs_f64() * 1e3
        );
        for (name, d, n) in &self.per_instance {
            s += &format!(
                "  {name:<24} doStep {:>10.3} ms  {:5.1} %  ({n} calls, {:.2} us each)\n",
                d.as_secs_f64() * 1e3,
                pct(*d),
                d.as_secs_f64() * 1e6 / (*n).max(1) as f64
            );
        }
        s += &format!(
            "  {:<24} {:>17.3} ms  {:5.1} %\n",
            "output writing",
            self.output.as_secs_f64() * 1e3,
            pct(self.output)
        );
        s += &format!(
            "  {:<24} {:>17.3} ms  {:5.1} %\n",
            "master overhead",
            self.overhead.as_secs_f64() * 1e3,
            pct(self.overhead)
        );
        if let Some(p) = &self.pacing {
            s += &p.report();
        }
        for (name, p) in &self.do_step {
            s += &format!(
                "    doStep {name:<8} p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us\n",
                p.p50 * 1e6,
                p.p99 * 1e6,
                p.p999 * 1e6,
                p.max * 1e6
            );
        }
        for (name, p) in &self.round_trip {
            s += &format!(
                "    round trip {name:<8} p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us\n",
                p.p50 * 1e6,
                p.p99 * 1e6,
                p.p999 * 1e6,
                p.max * 1e6
            );
        }
        for r in &self.replay {
            s += &r.report();
        }
        s
    }
}

/// A failed run: the error and the summary up to the failure (results written so
/// far stay valid: observers were finished).
#[derive(Debug)]
pub struct RunFailure {
    pub error: RunError,
    pub summary: RunSummary,
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} (results up to t = {} s were kept)",
            self.error, self.summary.final_time
        )
    }
}

impl std::error::Error for RunFailure {}

/// Runs an initialized system over the grid, recording every `decimation`-th step
/// (and the initial state) to every observer.
pub fn run(
    system: &mut System,
    algorithm: &mut dyn Algorithm,
    grid: &TimeGrid,
    columns: &[Column],
    observers: &mut [&mut dyn Observer],
    decimation: u64,
) -> Result<RunSummary, RunFailure> {
    run_paced(
        system,
        algorithm,
        grid,
        columns,
        observers,
        decimation,
        &mut FreeRunning,
    )
}

/// [`run`] with every step held by `pacer` (real time).
pub fn run_paced(
    system: &mut System,
    algorithm: &mut dyn Algorithm,
    grid: &TimeGrid,
    columns: &[Column],
    observers: &mut [&mut dyn Observer],
    decimation: u64,
    pacer: &mut dyn Pacer,
) -> Result<RunSummary, RunFailure> {
    run_timed(
        system,
        algorithm,
        grid,
        columns,
        observers,
        decimation,
        Timing {
            pacer,
            telemetry: None,
        },
    )
}

/// What times a run: the pacer, and per-step telemetry if wanted.
pub struct Timing<'a> {
    pub pacer: &'a mut dyn Pacer,
    /// Filled with every step (buffers allocated before; see [`Telemetry::for_run`]).
    pub telemetry: Option<&'a mut Telemetry>,
}

/// [`run_paced`] with telemetry: the general run loop. Steps go from the grid's
/// start to its stop; the pacer says where each ends. Every `decimation`-th step
/// and the last are recorded, at their end times.
pub fn run_timed(
    system: &mut System,
    algorithm: &mut dyn Algorithm,
    grid: &TimeGrid,
    columns: &[Column],
    observers: &mut [&mut dyn Observer],
    decimation: u64,
    timing: Timing<'_>,
) -> Result<RunSummary, RunFailure> {
    let Timing {
        pacer,
        mut telemetry,
    } = timing;
    let decimation = decimation.max(1);
    let start = Instant::now();
    let base_step_time = system.total_step_time();
    let mut output = Duration::ZERO;
    let mut row = Vec::with_capacity(system.probe_count());
    let mut steps = 0u64;
    let mut reached = 0i64;
    let mut started = start;
    fn record(
        system: &mut System,
        observers: &mut [&mut dyn Observer],
        time: f64,
        output: &mut Duration,
        row: &mut Vec<f64>,
    ) -> Result<(), RunError> {
        system.sample(row)?;
        // Timing costs two clock reads (tens of ns): skip it when nobody observes.
        if observers.is_empty() {
            return Ok(());
        }
        let t = Instant::now();
        for o in observers.iter_mut() {
            o.observe(time, row)?;
        }
        *output += t.elapsed();
        Ok(())
    }
    let result = (|| -> Result<(), RunError> {
        algorithm.prepare(system)?;
        let t = Instant::now();
        for o in observers.iter_mut() {
            o.start(columns)?;
        }
        output += t.elapsed();
        record(system, observers, grid.start, &mut output, &mut row)?;
        // The next multiple of `decimation` (counting up instead of a division per step).
        let mut next_record = decimation;
        let end = grid.steps as i64 * grid.step_ticks;
        pacer.start(grid);
        started = Instant::now();
        if let Some(t) = telemetry.as_deref_mut() {
            t.start(system, grid, started);
        }
        let mut n = 0u64;
        while reached < end {
            let from = reached;
            let due = pacer.before_step(n, from, grid)?;
            let to = due.to;
            if !(from < to && to <= end) {
                return Err(RunError::Setup(format!(
                    "the pacer ended step {n} (from tick {from}) at tick {to}, outside ({from}, {end}]: a bug in the pacer"
                )));
            }
            let began = telemetry.is_some().then(Instant::now);
            algorithm
                .step(system, grid, from, to)
                .map_err(|e| match e {
                    // Name the time of failures that do not carry one (get/set, FMU state).
                    RunError::Slave(s) if s.time.is_none() => {
                        RunError::Slave(s.at(grid.at_ticks(from)))
                    }
                    other => other,
                })?;
            pacer.after_step(n);
            if let (Some(t), Some(began)) = (telemetry.as_deref_mut(), began) {
                t.record(
                    from,
                    to,
                    began - started,
                    due.lateness,
                    began.elapsed(),
                    system,
                );
            }
            steps = n + 1;
            reached = to;
            let due = steps == next_record;
            if due {
                next_record = next_record.saturating_add(decimation);
            }
            if due || to == end {
                record(system, observers, grid.at_ticks(to), &mut output, &mut row)?;
            }
            n += 1;
        }
        Ok(())
    })();
    let t = Instant::now();
    let finish: std::io::Result<()> = observers.iter_mut().try_for_each(|o| o.finish());
    output += t.elapsed();
    let wall = start.elapsed();
    let per_instance: Vec<(String, Duration, u64)> = system
        .step_times()
        .map(|(n, d, c)| (n.to_owned(), d, c))
        .collect();
    let in_steps = system.total_step_time().saturating_sub(base_step_time);
    let summary = RunSummary {
        algorithm: algorithm.name(),
        steps,
        final_time: grid.at_ticks(reached),
        wall,
        per_instance,
        output,
        overhead: wall.saturating_sub(in_steps).saturating_sub(output),
        pacing: pacer.summary(),
        do_step: telemetry
            .as_deref()
            .map(Telemetry::do_step_percentiles)
            .unwrap_or_default(),
        round_trip: telemetry
            .as_deref()
            .map(Telemetry::round_trip_percentiles)
            .unwrap_or_default(),
        started,
        replay: Vec::new(),
    };
    match result.and(finish.map_err(RunError::from)) {
        Ok(()) => Ok(summary),
        Err(error) => Err(RunFailure { error, summary }),
    }
}
