//! The run loop: algorithm step -> advance time -> observers, with a summary of
//! where the wall time went.

use std::time::{Duration, Instant};

use crate::algorithm::{Algorithm, RunError};
use crate::observer::{Column, Observer};
use crate::realtime::{FreeRunning, Pacer, PacingSummary};
use crate::system::System;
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
    let decimation = decimation.max(1);
    let start = Instant::now();
    let base_step_time = system.total_step_time();
    let mut output = Duration::ZERO;
    let mut row = Vec::with_capacity(system.probe_count());
    let mut steps = 0u64;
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
        pacer.start(grid.steps);
        for n in 0..grid.steps {
            let (from, to) = (n as i64 * grid.step_ticks, (n as i64 + 1) * grid.step_ticks);
            pacer.before_step(n)?;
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
            steps = n + 1;
            let due = steps == next_record;
            if due {
                next_record = next_record.saturating_add(decimation);
            }
            if due || steps == grid.steps {
                record(system, observers, grid.at(steps), &mut output, &mut row)?;
            }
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
        final_time: grid.at(steps),
        wall,
        per_instance,
        output,
        overhead: wall.saturating_sub(in_steps).saturating_sub(output),
        pacing: pacer.summary(),
    };
    match result.and(finish.map_err(RunError::from)) {
        Ok(()) => Ok(summary),
        Err(error) => Err(RunFailure { error, summary }),
    }
}
