//! Per-step telemetry of a real-time run: for every communication step its index,
//! simulated start time and length, the wall time since the run's start when it
//! started, how late it started, its wall time, and each instance's `doStep` wall
//! time in it. Kept in buffers allocated before the run (at most
//! [`MAX_KEPT_STEPS`](crate::realtime::MAX_KEPT_STEPS) steps; nothing is allocated
//! per step) and written after it, also after a failed one, to a CSV file beside
//! the results (`X.csv` -> `X.telemetry.csv`).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::observer::CsvRows;
use crate::realtime::Percentiles;
use crate::system::System;
use crate::time::{TICKS_PER_SECOND, TimeGrid};

/// The telemetry file of a results file: `X.csv` -> `X.telemetry.csv`.
pub fn telemetry_path(results: &Path) -> PathBuf {
    results.with_extension("telemetry.csv")
}

/// One recorded step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord<'a> {
    pub step: u64,
    /// Simulated time at the step's start (s; `from_ticks` after the start) and its
    /// length (ticks, ns).
    pub t: f64,
    pub from_ticks: i64,
    pub h_ticks: i64,
    /// Wall time since the run's start at the step's start (s).
    pub wall: f64,
    /// How late the step started (s; 0 when on time).
    pub lateness: f64,
    /// Wall time of the whole step (exchange and every `doStep`) (s).
    pub step_wall: f64,
    /// Each instance's `doStep` wall time in this step (s), in instance order.
    pub do_step: &'a [f64],
    /// Each hardware instance's last round trip after this step (s), in the order of
    /// [`Telemetry::round_trip_instances`].
    pub round_trip: &'a [f64],
}

/// Per-step telemetry buffers.
#[derive(Debug)]
pub struct Telemetry {
    names: Vec<String>,
    capacity: usize,
    start: f64,
    started: Option<Instant>,
    from: Vec<i64>,
    h: Vec<i64>,
    wall: Vec<f64>,
    lateness: Vec<f64>,
    step_wall: Vec<f64>,
    /// `names.len()` values per step.
    do_step: Vec<f64>,
    /// Each instance's cumulative `doStep` time after the previous step.
    last: Vec<Duration>,
    /// Steps not kept (beyond the capacity).
    dropped: u64,
    /// Hardware instances' round-trip outputs: (instance index, value reference, name).
    round_trips: Vec<(usize, u32, String)>,
    /// `round_trips.len()` values per step.
    round_trip: Vec<f64>,
}

impl Telemetry {
    /// Buffers for `capacity` steps of the instances of `system`.
    pub fn new(system: &System, capacity: usize) -> Telemetry {
        let names: Vec<String> = system.step_times().map(|(n, _, _)| n.to_owned()).collect();
        let k = names.len();
        Telemetry {
            capacity,
            start: 0.0,
            started: None,
            from: Vec::with_capacity(capacity),
            h: Vec::with_capacity(capacity),
            wall: Vec::with_capacity(capacity),
            lateness: Vec::with_capacity(capacity),
            step_wall: Vec::with_capacity(capacity),
            do_step: Vec::with_capacity(capacity.saturating_mul(k)),
            last: vec![Duration::ZERO; k],
            dropped: 0,
            names,
            round_trips: Vec::new(),
            round_trip: Vec::new(),
        }
    }

    /// Also records, after every step, these Real outputs (instance index, value
    /// reference, instance name): the hardware instances' round trips.
    pub fn with_round_trips(mut self, probes: &[(usize, u32, String)]) -> Telemetry {
        self.round_trip = Vec::with_capacity(self.capacity.saturating_mul(probes.len()));
        self.round_trips = probes.to_vec();
        self
    }

    /// The instances whose round trips are recorded, in the order of
    /// [`StepRecord::round_trip`].
    pub fn round_trip_instances(&self) -> impl Iterator<Item = &str> {
        self.round_trips.iter().map(|(_, _, n)| n.as_str())
    }

    /// Buffers for a run of `system` over `grid` (see [`crate::realtime::kept_steps`]).
    pub fn for_run(system: &System, grid: &TimeGrid) -> Telemetry {
        Telemetry::new(system, crate::realtime::kept_steps(grid))
    }

    /// At the run's start (`started`, the wall-time origin of every row).
    pub(crate) fn start(&mut self, system: &System, grid: &TimeGrid, started: Instant) {
        self.start = grid.start;
        self.started = Some(started);
        for (last, (_, d, _)) in self.last.iter_mut().zip(system.step_times()) {
            *last = d;
        }
    }

    /// After a step from tick `from` to `to` that began at `began` (since the run's
    /// start) and took `step_wall`.
    pub(crate) fn record(
        &mut self,
        from: i64,
        to: i64,
        began: Duration,
        lateness: f64,
        step_wall: Duration,
        system: &mut System,
    ) {
        let keep = self.from.len() < self.capacity;
        if !keep {
            self.dropped += 1;
        }
        for (last, (_, d, _)) in self.last.iter_mut().zip(system.step_times()) {
            if keep {
                self.do_step.push(d.saturating_sub(*last).as_secs_f64());
            }
            *last = d;
        }
        if keep {
            for (i, vr, _) in &self.round_trips {
                let mut x = [f64::NAN];
                // A failed read leaves NaN: telemetry never stops a run.
                let _ = system.slave(*i).get_real(&[*vr], &mut x);
                self.round_trip.push(x[0]);
            }
            self.from.push(from);
            self.h.push(to - from);
            self.wall.push(began.as_secs_f64());
            self.lateness.push(lateness);
            self.step_wall.push(step_wall.as_secs_f64());
        }
    }

    /// Steps kept.
    pub fn len(&self) -> usize {
        self.from.len()
    }

    pub fn is_empty(&self) -> bool {
        self.from.is_empty()
    }

    /// Steps that did not fit in the buffers.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The instances, in the order of [`StepRecord::do_step`].
    pub fn instances(&self) -> &[String] {
        &self.names
    }

    /// When the run started (the origin of [`StepRecord::wall`]), once it has.
    pub fn started(&self) -> Option<Instant> {
        self.started
    }

    /// Step `i`.
    pub fn step(&self, i: usize) -> StepRecord<'_> {
        let k = self.names.len();
        StepRecord {
            step: i as u64,
            t: self.start + self.from[i] as f64 / TICKS_PER_SECOND as f64,
            from_ticks: self.from[i],
            h_ticks: self.h[i],
            wall: self.wall[i],
            lateness: self.lateness[i],
            step_wall: self.step_wall[i],
            do_step: &self.do_step[i * k..(i + 1) * k],
            round_trip: &self.round_trip
                [i * self.round_trips.len()..(i + 1) * self.round_trips.len()],
        }
    }

    pub fn steps(&self) -> impl Iterator<Item = StepRecord<'_>> {
        (0..self.len()).map(|i| self.step(i))
    }

    /// p50, p99, p99.9 and max of each instance's per-step `doStep` time.
    pub fn do_step_percentiles(&self) -> Vec<(String, Percentiles)> {
        column_percentiles(self.names.iter(), &self.do_step, |_| true)
    }

    /// p50, p99, p99.9 and max of each hardware instance's round trip, over its
    /// steps (a round trip repeats after a lost reply, as the adapter outputs it).
    pub fn round_trip_percentiles(&self) -> Vec<(String, Percentiles)> {
        column_percentiles(
            self.round_trips.iter().map(|(_, _, n)| n),
            &self.round_trip,
            |x| x.is_finite() && x > 0.0,
        )
    }

    /// Writes the kept steps as CSV (through a temporary file, so a file that exists
    /// is complete): `step,t_s,h_s,wall_s,lateness_s,step_wall_s,dostep_<instance>_s...,
    /// round_trip_<hardware instance>_s...`.
    /// Reals are written in their shortest exact form.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        write_atomically(path, |w| {
            let mut rows = CsvRows::new(w);
            for h in ["step", "t_s", "h_s", "wall_s", "lateness_s", "step_wall_s"] {
                rows.text(h)?;
            }
            for n in &self.names {
                rows.text(&format!("dostep_{n}_s"))?;
            }
            for (_, _, n) in &self.round_trips {
                rows.text(&format!("round_trip_{n}_s"))?;
            }
            rows.end()?;
            for r in self.steps() {
                rows.integer(i128::from(r.step))?;
                for x in [
                    r.t,
                    r.h_ticks as f64 / TICKS_PER_SECOND as f64,
                    r.wall,
                    r.lateness,
                    r.step_wall,
                ] {
                    rows.real(x)?;
                }
                for &d in r.do_step.iter().chain(r.round_trip) {
                    rows.real(d)?;
                }
                rows.end()?;
            }
            rows.flush()
        })
    }
}

/// Percentiles of each column of `values` (one row per step, a column per name),
/// over the values `keep` accepts.
fn column_percentiles<'a>(
    names: impl ExactSizeIterator<Item = &'a String>,
    values: &[f64],
    keep: impl Fn(f64) -> bool,
) -> Vec<(String, Percentiles)> {
    let k = names.len();
    names
        .enumerate()
        .map(|(j, name)| {
            let mut v: Vec<f64> = values
                .iter()
                .skip(j)
                .step_by(k)
                .copied()
                .filter(|x| keep(*x))
                .collect();
            (name.clone(), Percentiles::of(&mut v))
        })
        .collect()
}

/// Writes `path` through `path.tmp` and a rename, so that a file that exists under
/// its name is complete; the folder is created if missing.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let context = |e: std::io::Error| {
        std::io::Error::new(e.kind(), format!("writing {}: {e}", path.display()))
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(context)?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let file = std::fs::File::create(&tmp).map_err(context)?;
    let mut w = std::io::BufWriter::new(file);
    write(&mut w).map_err(context)?;
    let file = w.into_inner().map_err(|e| context(e.into_error()))?;
    file.sync_all().map_err(context)?;
    std::fs::rename(&tmp, path).map_err(context)
}
