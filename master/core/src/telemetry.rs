//! Per-step telemetry of a real-time run: for every communication step its index,
//! simulated start time and length, the wall time since the run's start when it
//! started, how late it started, its wall time, and each instance's `doStep` wall
//! time in it.
//!
//! The loop copies each step's record into the preallocated ring of a
//! spool (`spool.rs`); the `cosim-telemetry` thread spills the rows, as they are, to
//! `X.telemetry.csv.partial` beside the results `X.csv` as the run goes, however
//! long it is, and keeps the first [`MAX_KEPT_STEPS`](crate::realtime::MAX_KEPT_STEPS)
//! steps in memory for the summary's percentiles and [`Telemetry::steps`]. After the
//! run (also a failed one) the rows are formatted into `X.telemetry.csv` (through
//! `.tmp` and a rename; [`Telemetry::write_file`]). Nothing is allocated, formatted or written on the
//! loop thread, and nothing is formatted while the run goes: on a two-core rig
//! formatting beside the loop took CPU time from the robot side (the emulator's
//! replies' p99 doubled, 60-72 us to 128-148 us, in 20 s of the swim at 10 kHz).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::observer::CsvRows;
use crate::realtime::Percentiles;
use crate::spool::{Sink, Spool};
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

/// Values of a step in the ring before its `doStep`s and round trips: from, h (ticks),
/// wall, lateness, step wall (s).
const FIXED: usize = 5;

/// The columns of the file.
#[derive(Debug, Clone)]
struct Layout {
    start: f64,
    names: Vec<String>,
    round_trips: Vec<String>,
}

impl Layout {
    fn width(&self) -> usize {
        FIXED + self.names.len() + self.round_trips.len()
    }

    fn header<W: Write>(&self, rows: &mut CsvRows<W>) -> std::io::Result<()> {
        for h in ["step", "t_s", "h_s", "wall_s", "lateness_s", "step_wall_s"] {
            rows.text(h)?;
        }
        for n in &self.names {
            rows.text(&format!("dostep_{n}_s"))?;
        }
        for n in &self.round_trips {
            rows.text(&format!("round_trip_{n}_s"))?;
        }
        rows.end()
    }

    /// Step `step` from its ring row.
    fn record<'a>(&self, step: u64, row: &'a [f64]) -> StepRecord<'a> {
        let k = self.names.len();
        let from_ticks = row[0] as i64;
        StepRecord {
            step,
            t: self.start + from_ticks as f64 / TICKS_PER_SECOND as f64,
            from_ticks,
            h_ticks: row[1] as i64,
            wall: row[2],
            lateness: row[3],
            step_wall: row[4],
            do_step: &row[FIXED..FIXED + k],
            round_trip: &row[FIXED + k..],
        }
    }
}

/// One step as a line of the file. Reals in their shortest exact form.
fn write_step<W: Write>(rows: &mut CsvRows<W>, r: &StepRecord<'_>) -> std::io::Result<()> {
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
    rows.end()
}

/// The steps kept in memory: the ring's rows, one after the other.
#[derive(Debug, Clone, Default)]
struct Kept {
    rows: Vec<f64>,
    /// Steps beyond the capacity (in the file, not here).
    dropped: u64,
}

/// The telemetry thread's sink: every step spilled to the raw file, the first
/// `capacity` kept in memory. It never fails (a spill's error waits in the
/// [`RawFile`]): telemetry never stops a run.
struct TelemetrySink {
    width: usize,
    capacity: usize,
    kept: Kept,
    raw: Option<RawFile>,
}

impl Sink for TelemetrySink {
    /// What was kept, and what was spilled.
    type Output = (Kept, Option<RawFile>);

    fn row(&mut self, row: &[f64]) -> std::io::Result<()> {
        if self.kept.rows.len() / self.width.max(1) < self.capacity {
            self.kept.rows.extend_from_slice(row);
        } else {
            self.kept.dropped += 1;
        }
        if let Some(raw) = self.raw.as_mut() {
            raw.push(row);
        }
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if let Some(raw) = self.raw.as_mut() {
            raw.flush();
        }
        Ok(())
    }

    fn finish(self, _: std::io::Result<()>) -> Self::Output {
        (self.kept, self.raw)
    }

    fn poll(&self) -> Duration {
        RAW_POLL
    }
}

/// Per-step telemetry: the loop's end (see the module documentation).
pub struct Telemetry {
    layout: Layout,
    capacity: usize,
    started: Option<Instant>,
    /// Each instance's cumulative `doStep` time after the previous step.
    last: Vec<Duration>,
    /// Hardware instances' round-trip outputs: (instance index, value reference).
    probes: Vec<(usize, u32)>,
    /// The row being made (allocated before the run).
    row: Vec<f64>,
    file: Option<PathBuf>,
    /// Rows the ring holds.
    ring_rows: usize,
    spool: Option<Spool<TelemetrySink>>,
    /// After the run: what the thread kept and spilled (until it is formatted),
    /// the file written, and the error.
    kept: Kept,
    raw: Option<RawFile>,
    written: Option<PathBuf>,
    error: Option<String>,
    waits: u64,
}

impl std::fmt::Debug for Telemetry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Telemetry")
            .field("instances", &self.layout.names)
            .field("round_trips", &self.layout.round_trips)
            .field("file", &self.file)
            .field("kept", &self.len())
            .finish_non_exhaustive()
    }
}

impl Telemetry {
    /// Telemetry of the instances of `system`, keeping the first `capacity` steps in
    /// memory.
    pub fn new(system: &System, capacity: usize) -> Telemetry {
        let names: Vec<String> = system.step_times().map(|(n, _, _)| n.to_owned()).collect();
        let k = names.len();
        Telemetry {
            capacity,
            started: None,
            last: vec![Duration::ZERO; k],
            probes: Vec::new(),
            row: vec![0.0; FIXED + k],
            layout: Layout {
                start: 0.0,
                names,
                round_trips: Vec::new(),
            },
            file: None,
            ring_rows: 1024,
            spool: None,
            kept: Kept::default(),
            raw: None,
            written: None,
            error: None,
            waits: 0,
        }
    }

    /// Also records, after every step, these Real outputs (instance index, value
    /// reference, instance name): the hardware instances' round trips.
    pub fn with_round_trips(mut self, probes: &[(usize, u32, String)]) -> Telemetry {
        self.probes = probes.iter().map(|(i, vr, _)| (*i, *vr)).collect();
        self.layout.round_trips = probes.iter().map(|(_, _, n)| n.clone()).collect();
        self.row = vec![0.0; self.layout.width()];
        self
    }

    /// Also writes every step to `path`: spilled to `path.partial` while the run
    /// goes, formatted when it ended (through `path.tmp` and a rename).
    pub fn to_file(mut self, path: &Path) -> Telemetry {
        self.file = Some(path.to_owned());
        self
    }

    /// The instances whose round trips are recorded, in the order of
    /// [`StepRecord::round_trip`].
    pub fn round_trip_instances(&self) -> impl Iterator<Item = &str> {
        self.layout.round_trips.iter().map(String::as_str)
    }

    /// Telemetry of a run of `system` over `grid`: the steps kept in memory as
    /// [`crate::realtime::kept_steps`] says, a ring as [`crate::realtime::ring_rows`]
    /// says.
    pub fn for_run(system: &System, grid: &TimeGrid) -> Telemetry {
        let mut t = Telemetry::new(system, crate::realtime::kept_steps(grid));
        t.ring_rows = crate::realtime::ring_rows(grid);
        t
    }

    /// Before the pacer takes the loop's thread (pinned, real-time: a thread made
    /// after would inherit that): creates the file and starts the telemetry thread.
    /// A thread or file that cannot be had is the telemetry's error
    /// ([`Telemetry::error`]), never the run's.
    pub(crate) fn open(&mut self, grid: &TimeGrid) {
        self.layout.start = grid.start;
        let width = self.layout.width();
        let raw = match self
            .file
            .as_deref()
            .map(|p| RawFile::create(&partial_path(p), width))
        {
            Some(Ok(f)) => Some(f),
            Some(Err(e)) => {
                self.error = Some(e.to_string());
                None
            }
            None => None,
        };
        let most = (32 << 20) / (8 * width);
        let sink = TelemetrySink {
            width,
            capacity: self.capacity,
            kept: Kept {
                rows: Vec::with_capacity(self.capacity.min(1 << 16).saturating_mul(width)),
                dropped: 0,
            },
            raw,
        };
        match Spool::start(
            sink,
            width,
            self.ring_rows.min(most),
            "cosim-telemetry",
            "telemetry",
        ) {
            Ok(s) => self.spool = Some(s),
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// At the run's start (`started`, the wall-time origin of every row).
    pub(crate) fn start(&mut self, system: &System, started: Instant) {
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
        let k = self.layout.names.len();
        self.row[0] = from as f64;
        self.row[1] = (to - from) as f64;
        self.row[2] = began.as_secs_f64();
        self.row[3] = lateness;
        self.row[4] = step_wall.as_secs_f64();
        for (j, (last, (_, d, _))) in self.last.iter_mut().zip(system.step_times()).enumerate() {
            self.row[FIXED + j] = d.saturating_sub(*last).as_secs_f64();
            *last = d;
        }
        for (j, &(i, vr)) in self.probes.iter().enumerate() {
            let mut x = [f64::NAN];
            // A failed read leaves NaN: telemetry never stops a run.
            let _ = system.slave(i).get_real(&[vr], &mut x);
            self.row[FIXED + k + j] = x[0];
        }
        if let Some(spool) = self.spool.as_mut() {
            // The sink never fails: the push only waits while the ring is full.
            let _ = spool.push(&self.row);
        }
    }

    /// After the run: the telemetry thread takes the rest and ends (the steps kept
    /// and their percentiles are then here). Nothing happens when called again.
    pub(crate) fn finish(&mut self) {
        let Some(spool) = self.spool.take() else {
            return;
        };
        self.waits = spool.waits();
        let Some((kept, raw)) = spool.finish() else {
            self.error = Some("the telemetry thread panicked".into());
            return;
        };
        self.kept = kept;
        self.raw = raw;
    }

    /// After the run ended: the rows spilled are formatted into the file
    /// (through `.tmp` and a rename; the spilled rows are removed). Returns the
    /// file, or the error that kept it from being written. Nothing more happens
    /// when called again.
    pub fn write_file(&mut self) -> Result<Option<&Path>, &str> {
        if let (Some(raw), Some(path), None) = (self.raw.take(), &self.file, &self.error) {
            let layout = &self.layout;
            let written = raw.rows().and_then(|mut rows| {
                write_atomically(path, |w| {
                    let mut csv = CsvRows::new(w);
                    layout.header(&mut csv)?;
                    let mut row = vec![0.0; layout.width()];
                    let mut step = 0;
                    while rows.next_into(&mut row)? {
                        write_step(&mut csv, &layout.record(step, &row))?;
                        step += 1;
                    }
                    csv.flush()
                })
            });
            match written {
                Ok(()) => self.written = Some(path.clone()),
                Err(e) => self.error = Some(e.to_string()),
            }
        }
        match &self.error {
            Some(e) => Err(e),
            None => Ok(self.written.as_deref()),
        }
    }

    /// Times the loop found the ring full and waited for the telemetry thread.
    pub fn waits(&self) -> u64 {
        match &self.spool {
            Some(s) => s.waits(),
            None => self.waits,
        }
    }

    /// Steps kept in memory (after the run).
    pub fn len(&self) -> usize {
        self.kept.rows.len() / self.layout.width()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Steps not kept in memory (beyond the capacity; the file has them).
    pub fn dropped(&self) -> u64 {
        self.kept.dropped
    }

    /// The file the run's steps were written to, once [`Telemetry::write_file`] wrote
    /// it.
    pub fn written(&self) -> Option<&Path> {
        self.written.as_deref()
    }

    /// Why the file could not be written (the run went on without it).
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// The instances, in the order of [`StepRecord::do_step`].
    pub fn instances(&self) -> &[String] {
        &self.layout.names
    }

    /// When the run started (the origin of [`StepRecord::wall`]), once it has.
    pub fn started(&self) -> Option<Instant> {
        self.started
    }

    /// Step `i` of those kept.
    pub fn step(&self, i: usize) -> StepRecord<'_> {
        let w = self.layout.width();
        self.layout
            .record(i as u64, &self.kept.rows[i * w..(i + 1) * w])
    }

    pub fn steps(&self) -> impl Iterator<Item = StepRecord<'_>> {
        (0..self.len()).map(|i| self.step(i))
    }

    /// p50, p99, p99.9 and max of each instance's per-step `doStep` time (over the
    /// steps kept).
    pub fn do_step_percentiles(&self) -> Vec<(String, Percentiles)> {
        self.column_percentiles(FIXED, &self.layout.names, |_| true)
    }

    /// p50, p99, p99.9 and max of each hardware instance's round trip, over its
    /// steps kept (a round trip repeats after a lost reply, as the adapter outputs
    /// it).
    pub fn round_trip_percentiles(&self) -> Vec<(String, Percentiles)> {
        self.column_percentiles(
            FIXED + self.layout.names.len(),
            &self.layout.round_trips,
            |x| x.is_finite() && x > 0.0,
        )
    }

    fn column_percentiles(
        &self,
        first: usize,
        names: &[String],
        keep: impl Fn(f64) -> bool,
    ) -> Vec<(String, Percentiles)> {
        let w = self.layout.width();
        names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let mut v: Vec<f64> = self
                    .kept
                    .rows
                    .iter()
                    .skip(first + j)
                    .step_by(w)
                    .copied()
                    .filter(|x| keep(*x))
                    .collect();
                (name.clone(), Percentiles::of(&mut v))
            })
            .collect()
    }

    /// Writes the steps kept as CSV (through a temporary file, so a file that exists
    /// is complete): `step,t_s,h_s,wall_s,lateness_s,step_wall_s,dostep_<instance>_s...,
    /// round_trip_<hardware instance>_s...`, as [`Telemetry::write_file`] writes.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        write_atomically(path, |w| {
            let mut rows = CsvRows::new(w);
            self.layout.header(&mut rows)?;
            for r in self.steps() {
                write_step(&mut rows, &r)?;
            }
            rows.flush()
        })
    }
}

impl Drop for Telemetry {
    /// Not written yet (a session dropped before write_run_files, a panic): the
    /// steps spilled are written (a failed write has nobody to tell).
    fn drop(&mut self) {
        self.finish();
        let _ = self.write_file();
    }
}

/// How long a spilling sink sleeps when its ring is empty: at 10 kHz a batch of
/// 200 rows, one `write` of some KiB.
pub(crate) const RAW_POLL: Duration = Duration::from_millis(20);

/// Rows of `f64`s spilled to a file as they are (little-endian), to be formatted
/// after the run ([`RawFile::rows`]). Writing never fails the writer thread: the
/// first error stops the spill and is [`RawFile::rows`]'s. Dropped, the file is
/// removed; a process that dies leaves it (`X.partial`: the rows so far, `width`
/// values each).
pub(crate) struct RawFile {
    w: std::io::BufWriter<File>,
    path: PathBuf,
    width: usize,
    bytes: Vec<u8>,
    error: Option<std::io::Error>,
}

impl RawFile {
    /// Creates `path` (and its folder).
    pub(crate) fn create(path: &Path, width: usize) -> std::io::Result<RawFile> {
        let context = |e: std::io::Error| {
            std::io::Error::new(e.kind(), format!("writing {}: {e}", path.display()))
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(context)?;
        }
        // Read back after the run ([`RawFile::rows`]).
        let file = File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(path)
            .map_err(context)?;
        Ok(RawFile {
            w: std::io::BufWriter::with_capacity(1 << 16, file),
            path: path.to_owned(),
            width,
            bytes: Vec::with_capacity(8 * width),
            error: None,
        })
    }

    pub(crate) fn push(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.width);
        if self.error.is_some() {
            return;
        }
        self.bytes.clear();
        for x in row {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        if let Err(e) = self.w.write_all(&self.bytes) {
            self.error = Some(e);
        }
    }

    pub(crate) fn flush(&mut self) {
        if self.error.is_none()
            && let Err(e) = self.w.flush()
        {
            self.error = Some(e);
        }
    }

    /// Everything written, read back from the start.
    pub(crate) fn rows(mut self) -> std::io::Result<RawRows> {
        use std::io::{Seek, SeekFrom};
        let path = self.path.clone();
        let context = |e: std::io::Error| {
            std::io::Error::new(e.kind(), format!("reading back {}: {e}", path.display()))
        };
        if let Some(e) = self.error.take() {
            return Err(context(e));
        }
        self.w.flush().map_err(context)?;
        let mut file = self.w.get_ref().try_clone().map_err(context)?;
        file.seek(SeekFrom::Start(0)).map_err(context)?;
        Ok(RawRows {
            r: std::io::BufReader::with_capacity(1 << 16, file),
            bytes: vec![0; 8 * self.width],
            _spilled: self,
        })
    }
}

impl Drop for RawFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The rows of a [`RawFile`], in order (the file is removed when they are dropped).
pub(crate) struct RawRows {
    r: std::io::BufReader<File>,
    bytes: Vec<u8>,
    _spilled: RawFile,
}

impl RawRows {
    /// The next row into `row`; `false` at the end.
    pub(crate) fn next_into(&mut self, row: &mut [f64]) -> std::io::Result<bool> {
        use std::io::Read;
        match self.r.read_exact(&mut self.bytes) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(false),
            Err(e) => return Err(e),
        }
        for (x, b) in row.iter_mut().zip(self.bytes.chunks_exact(8)) {
            *x = f64::from_le_bytes(b.try_into().expect("8 bytes"));
        }
        Ok(true)
    }
}

/// `X.csv` -> `X.csv.partial`: where a run's rows are spilled before the file is
/// formatted.
pub(crate) fn partial_path(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".partial");
    PathBuf::from(p)
}

fn tmp_path(path: &Path) -> PathBuf {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    PathBuf::from(tmp)
}

/// Writes `path` through `path.tmp` and a rename, so that a file that exists under
/// its name is complete (after a failure neither is left); the folder is created if
/// missing.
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
    let tmp = tmp_path(path);
    let file = std::fs::File::create(&tmp).map_err(context)?;
    let result = (|| {
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        // A half-written file is not left behind.
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(context)
}
