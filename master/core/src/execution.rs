//! The run loop: pacer -> algorithm step -> advance time -> observers (and metrics),
//! with a summary of where the wall time went.
//!
//! The [`Pacer`] says when each step starts and where it ends: on the grid
//! (free running, paced) or wherever measured intervals or a recording put it
//! (measured mode, replay); the loop runs until the grid's stop. [`Progress`] is the
//! loop taken one step at a time (a [`crate::Session`] steps with it); [`run`],
//! [`run_paced`] and [`run_timed`] run it to the end.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::algorithm::{Algorithm, RunError};
use crate::experiment::{Accumulator, Metric};
use crate::observer::{Column, Observer, Observers};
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
    /// Time spent by observers (writing results) on the loop's thread; with a
    /// writer thread, copying the rows into its ring.
    pub output: Duration,
    /// Rows the loop had to wait to hand on, because a writer thread (results,
    /// telemetry, recordings) was a whole ring behind (0 without writer threads).
    pub output_waits: u64,
    /// Everything else: exchanging values, the algorithm's own work, get/set calls.
    pub overhead: Duration,
    /// The doSteps were timed in one step of this many on average (1: every step)
    /// and their times scaled up; above 1, `output` is not timed on its own and
    /// is part of `overhead` ([`TIMING_EVERY`]).
    pub timing_every: u64,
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
    /// The metrics computed from the recorded rows, by name (empty without metrics).
    pub metrics: Vec<(String, f64)>,
    /// How the algorithm stepped the instances (Jacobi: in parallel or one after
    /// the other, and what decided it), when it says.
    pub stepping: Option<String>,
    /// The instance that ended the run before its stop time (fmi2Terminated: the
    /// model is over, a normal end), and the time of the step it ended in.
    pub ended_by: Option<(String, f64)>,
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
        let line = |what: &str, d: Duration| {
            format!(
                "  {what:<24} {:>17.3} ms  {:5.1} %\n",
                d.as_secs_f64() * 1e3,
                pct(d)
            )
        };
        if self.timing_every > 1 {
            s += &line("output and overhead", self.overhead);
            s += &format!(
                "  (doStep times measured on 1 step in {} at random and scaled up; output and the master's own work not split)\n",
                self.timing_every
            );
        } else {
            s += &line("output writing", self.output);
            s += &line("master overhead", self.overhead);
        }
        if self.output_waits > 0 {
            s += &format!(
                "  the loop waited {} times for a writer thread (results, telemetry or recordings: a whole ring behind)\n",
                self.output_waits
            );
        }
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
        if let Some(how) = &self.stepping {
            s += &format!("  stepping: {how}\n");
        }
        if let Some((instance, t)) = &self.ended_by {
            s += &format!(
                "  instance '{instance}' ended the run in the step from t = {t} s (fmi2Terminated): the results end at t = {} s, its last completed step\n",
                self.final_time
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
#[derive(Debug, Clone)]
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

/// The parts of a run the loop drives.
pub struct Parts<'a> {
    pub system: &'a mut System,
    pub algorithm: &'a mut dyn Algorithm,
    pub grid: &'a TimeGrid,
    pub observers: &'a mut dyn Observers,
    pub pacer: &'a mut dyn Pacer,
    /// Given every step (through a ring allocated before; see [`Telemetry::for_run`]).
    pub telemetry: Option<&'a mut Telemetry>,
}

/// A run in progress: where it is, and what it has measured so far. Nothing in it
/// allocates per step.
pub struct Progress {
    decimation: u64,
    /// When the run was set going (the summary's wall time starts here).
    start: Instant,
    /// When its first step was due: the origin of telemetry and recordings.
    started: Instant,
    base_step_time: Duration,
    output: Duration,
    row: Vec<f64>,
    metrics: Vec<(String, Accumulator)>,
    /// Whether anybody observes (asked once: the observers do not change in a run).
    observed: bool,
    /// Time one step in this many ([`TIMING_EVERY`] offline, else 1)...
    timing_every: u64,
    /// ...drawn by [`draw_timed`] from this state; whether this step is timed.
    timing_draw: u64,
    timed_now: bool,
    steps: u64,
    /// The tick reached.
    reached: i64,
    end: i64,
    /// The next multiple of `decimation` (counting up instead of a division per step).
    next_record: u64,
    /// Set by someone else (a signal handler) to stop the run before its next step.
    stop: Option<Arc<AtomicBool>>,
    /// The share of late steps up to which a real-time run kept real time.
    max_missed: f64,
    /// The instance that ended the run (fmi2Terminated), and when.
    ended_by: Option<(String, f64)>,
}

/// An offline run (free running, no telemetry) times the doSteps of one step in
/// this many on average (a clock read is 25-50 ns on a VM, about as long as a
/// small FMU's doStep), and the summary scales the times measured up to all steps;
/// the output is not timed on its own (its time is in the overhead, the rest of
/// the wall time). The steps timed are drawn at random (a fixed-seed generator, so a run
/// times the same steps each time): every 16th would alias with what recurs at a
/// fixed period, such as the results writer's write of every 64 KiB, and bias
/// the estimate. A paced run, or one with telemetry, times every step.
pub const TIMING_EVERY: u64 = 16;

/// What timing an empty interval measures on this machine (the least of a few
/// hundred tries): a timed interval is that much longer than what it times (the
/// clock read and its barrier), which matters for intervals of 100 ns. The
/// sampled times of an offline run are corrected by it.
pub fn clock_cost() -> Duration {
    static COST: std::sync::OnceLock<Duration> = std::sync::OnceLock::new();
    *COST.get_or_init(|| {
        (0..256)
            .map(|_| {
                let t = Instant::now();
                t.elapsed()
            })
            .min()
            .unwrap_or_default()
    })
}

/// Whether the next step is timed: a linear congruential generator's top bits
/// (one multiply-add a step; 1 in [`TIMING_EVERY`]).
#[inline(always)]
fn draw_timed(state: &mut u64) -> bool {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    (*state >> 60) == 0
}

/// Reads the recorded variables and gives the row to the observers and the metrics.
#[inline(always)]
fn record(parts: &mut Parts<'_>, progress: &mut Progress, time: f64) -> Result<(), RunError> {
    parts.system.sample(&mut progress.row)?;
    if !progress.metrics.is_empty() {
        for (_, m) in &mut progress.metrics {
            m.add(time, &progress.row);
        }
    }
    // Timing costs two clock reads (tens of ns): skip it when nobody observes,
    // and in an offline run.
    if !progress.observed {
        return Ok(());
    }
    if progress.timing_every > 1 {
        // Offline: output and the master's own work are one residual (timing a
        // row's output would cost more than half of what it times).
        return parts
            .observers
            .observe(time, &progress.row)
            .map_err(Into::into);
    }
    let t = Instant::now();
    let row = &progress.row;
    parts.observers.observe(time, row)?;
    progress.output += t.elapsed();
    Ok(())
}

impl Progress {
    /// Starts a run of an initialized system: the algorithm's checks, the observers'
    /// headers, the first row (the initial state), the pacer. On failure the
    /// observers have not been finished: call [`Progress::finish`].
    pub fn begin(
        parts: &mut Parts<'_>,
        columns: &[Column],
        decimation: u64,
        metrics: &[Metric],
    ) -> (Progress, Result<(), RunError>) {
        // Measured once, here, not within a step of the loop.
        clock_cost();
        let start = Instant::now();
        let mut progress = Progress {
            decimation: decimation.max(1),
            start,
            started: start,
            base_step_time: parts.system.total_step_time(),
            output: Duration::ZERO,
            row: Vec::with_capacity(parts.system.probe_count()),
            metrics: metrics
                .iter()
                .map(|m| (m.name.clone(), Accumulator::new(m)))
                .collect(),
            observed: !parts.observers.is_empty(),
            timing_every: if parts.telemetry.is_some() || parts.pacer.paces() {
                1
            } else {
                TIMING_EVERY
            },
            timing_draw: 0x853c_49e6_748f_ea9b,
            timed_now: true,
            steps: 0,
            reached: 0,
            end: parts.grid.steps as i64 * parts.grid.step_ticks,
            next_record: decimation.max(1),
            stop: None,
            max_missed: crate::realtime::DEFAULT_MAX_MISSED,
            ended_by: None,
        };
        let result = (|| -> Result<(), RunError> {
            parts.algorithm.prepare(parts.system)?;
            let t = Instant::now();
            parts.observers.start(columns)?;
            progress.output += t.elapsed();
            record(parts, &mut progress, parts.grid.start)?;
            // Its thread is made before the pacer pins this one and makes it real
            // time (a thread made after would inherit both).
            if let Some(t) = parts.telemetry.as_deref_mut() {
                t.open(parts.grid);
            }
            parts.pacer.start(parts.grid);
            progress.started = parts.pacer.now();
            if let Some(t) = parts.telemetry.as_deref_mut() {
                t.start(parts.system, progress.started);
            }
            Ok(())
        })();
        (progress, result)
    }

    /// Stops the run before its next step once `flag` is set (one relaxed load per
    /// step): the step fails with [`RunError::Interrupted`].
    pub fn stop_when(&mut self, flag: Arc<AtomicBool>) {
        self.stop = Some(flag);
    }

    /// The share of late steps up to which the run keeps real time (its summary's
    /// [`crate::realtime::PacingSummary::verdict`]).
    pub fn max_missed(&mut self, share: f64) {
        self.max_missed = share;
    }

    /// Whether the run has reached its stop.
    pub fn is_done(&self) -> bool {
        self.reached >= self.end
    }

    /// Communication steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The tick reached.
    pub fn reached(&self) -> i64 {
        self.reached
    }

    /// When the first step was due.
    pub fn started(&self) -> Instant {
        self.started
    }

    /// The steps up to the stop (the loop of a run to the end: [`Progress::step`]
    /// inlined, so the loop's checks stay in registers).
    pub fn run(&mut self, parts: &mut Parts<'_>) -> Result<(), RunError> {
        while !self.is_done() {
            self.step_inline(parts)?;
        }
        Ok(())
    }

    /// The next step: the pacer's wait, the algorithm's step, the telemetry, and
    /// the row if this step is recorded (every `decimation`-th and the last).
    pub fn step(&mut self, parts: &mut Parts<'_>) -> Result<(), RunError> {
        self.step_inline(parts)
    }

    #[inline(always)]
    fn step_inline(&mut self, parts: &mut Parts<'_>) -> Result<(), RunError> {
        let (grid, end, n, from) = (parts.grid, self.end, self.steps, self.reached);
        if let Some(stop) = &self.stop
            && stop.load(Ordering::Relaxed)
        {
            return Err(RunError::Interrupted {
                time: grid.at_ticks(from),
            });
        }
        let due = parts.pacer.before_step(n, from, grid)?;
        parts.system.note_pacing(due.lateness, parts.pacer.missed());
        let to = due.to;
        if !(from < to && to <= end) {
            return Err(RunError::Setup(format!(
                "the pacer ended step {n} (from tick {from}) at tick {to}, outside ({from}, {end}]: a bug in the pacer"
            )));
        }
        let began = parts.telemetry.is_some().then(|| parts.pacer.now());
        if self.timing_every > 1 {
            self.timed_now = draw_timed(&mut self.timing_draw);
            parts.system.time_steps(self.timed_now);
        }
        if let Err(e) = parts.algorithm.step(parts.system, grid, from, to) {
            if let RunError::Terminated { instance, time } = e {
                // The model is over (FMI 2.0: fmi2Terminated after fmi2Discard): a
                // normal end at the last completed step (its row is recorded unless
                // decimation skipped it: the others may have stepped on since).
                self.ended_by = Some((instance, time));
                self.end = from;
                return Ok(());
            }
            // Name the time of failures that do not carry one (get/set, FMU state).
            return Err(match e {
                RunError::Slave(s) if s.time.is_none() => {
                    RunError::Slave(s.at(grid.at_ticks(from)))
                }
                other => other,
            });
        }
        parts.pacer.after_step(n);
        if let (Some(t), Some(began)) = (parts.telemetry.as_deref_mut(), began) {
            t.record(
                from,
                to,
                began - self.started,
                due.lateness,
                parts.pacer.now() - began,
                parts.system,
            );
        }
        let steps = n + 1;
        self.steps = steps;
        self.reached = to;
        parts.system.step_done();
        let recorded = steps == self.next_record;
        if recorded {
            self.next_record = steps.saturating_add(self.decimation);
        }
        if recorded || to == end {
            record(parts, self, grid.at_ticks(to))?;
        }
        Ok(())
    }

    /// Finishes the observers (also after a failure) and sums up the run; `result`
    /// is how the steps went.
    pub fn finish(
        &mut self,
        parts: &mut Parts<'_>,
        result: Result<(), RunError>,
    ) -> Result<RunSummary, RunFailure> {
        let t = Instant::now();
        let finish = parts.observers.finish();
        self.output += t.elapsed();
        // The telemetry thread writes the rest; the percentiles are of its steps.
        if let Some(t) = parts.telemetry.as_deref_mut() {
            t.finish();
        }
        let summary = self.summary(parts);
        match result.and(finish.map_err(RunError::from)) {
            Ok(()) => Ok(summary),
            Err(error) => Err(RunFailure { error, summary }),
        }
    }

    /// The summary so far (the telemetry's percentiles are of the steps its thread
    /// kept: all of them once [`Progress::finish`] ended it).
    pub fn summary(&self, parts: &mut Parts<'_>) -> RunSummary {
        let wall = self.start.elapsed();
        let per_instance: Vec<(String, Duration, u64)> = parts
            .system
            .step_times()
            .map(|(n, d, c)| (n.to_owned(), d, c))
            .collect();
        let in_steps = parts
            .system
            .total_step_time()
            .saturating_sub(self.base_step_time);
        let output = self.output;
        RunSummary {
            algorithm: parts.algorithm.name(),
            steps: self.steps,
            final_time: parts.grid.at_ticks(self.reached),
            wall,
            per_instance,
            output,
            output_waits: parts.observers.waits()
                + parts.telemetry.as_deref().map_or(0, Telemetry::waits),
            overhead: wall.saturating_sub(in_steps).saturating_sub(output),
            timing_every: self.timing_every,
            pacing: parts.pacer.summary().map(|mut p| {
                p.max_missed = self.max_missed;
                p
            }),
            do_step: parts
                .telemetry
                .as_deref()
                .map(Telemetry::do_step_percentiles)
                .unwrap_or_default(),
            round_trip: parts
                .telemetry
                .as_deref()
                .map(Telemetry::round_trip_percentiles)
                .unwrap_or_default(),
            started: self.started,
            replay: Vec::new(),
            metrics: self
                .metrics
                .iter()
                .map(|(n, m)| (n.clone(), m.value()))
                .collect(),
            stepping: parts.algorithm.stepping(),
            ended_by: self.ended_by.clone(),
        }
    }
}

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
    /// Given every step (through a ring allocated before; see [`Telemetry::for_run`]).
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
    let mut parts = Parts {
        system,
        algorithm,
        grid,
        observers: &mut &mut *observers,
        pacer: timing.pacer,
        telemetry: timing.telemetry,
    };
    let (mut progress, result) = Progress::begin(&mut parts, columns, decimation, &[]);
    let result = result.and_then(|()| progress.run(&mut parts));
    progress.finish(&mut parts, result)
}
