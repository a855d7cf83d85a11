//! Real-time pacing: the run loop asks a [`Pacer`] before every communication step
//! when that step may start and where it ends (a tick of the master's clock).
//! [`FreeRunning`] never waits (offline runs); [`Paced`] holds step `n` until the
//! absolute wall-clock deadline `t_wall0 + n h slowdown` (absolute, so errors never
//! add up step by step), sleeping until shortly before it and busy-waiting the last
//! stretch, and applies a policy to deadlines it finds already past. Both step on the
//! experiment's grid. [`Measured`] (`mode = "measured"`) lets each step start one
//! period after the previous one and makes it as long as the wall-clock interval
//! since then, divided by the slow-down: simulated time stays proportional to real
//! time however long an exchange takes. Each step's lateness and wall time are kept
//! in buffers allocated before the run, and the summary gives their percentiles.
//! ([`crate::recording::ReplaySchedule`] is the pacer of a replay: the recorded steps,
//! no waiting.)

use std::time::{Duration, Instant};

use crate::algorithm::RunError;
use crate::time::{TICKS_PER_SECOND, TimeGrid};

/// The pacer's per-step buffers and the telemetry thread's memory keep at most this
/// many steps (7 minutes at 10 kHz; 32 MB per f64 column); the summary's
/// percentiles are over those. (The telemetry and recording files have every step.)
pub const MAX_KEPT_STEPS: usize = 1 << 22;

/// How many steps to allocate per-step buffers for in a run over `grid`: its steps,
/// plus a margin for measured intervals (a step one tick shorter than nominal, by
/// rounding, makes the run a step longer now and then), capped at [`MAX_KEPT_STEPS`].
pub fn kept_steps(grid: &TimeGrid) -> usize {
    let n = usize::try_from(grid.steps).unwrap_or(usize::MAX);
    n.saturating_add(n / 64)
        .saturating_add(16)
        .min(MAX_KEPT_STEPS)
}

/// Rows of the rings the telemetry and the recordings leave the loop through: a
/// second of steps at the experiment's step, at least 256, at most the run's (and
/// 2^20; each ring is also held to 32 MiB).
pub fn ring_rows(grid: &TimeGrid) -> usize {
    let step = grid.step_ticks as f64 / crate::time::TICKS_PER_SECOND as f64;
    let per_second = (1.0 / step).ceil() as usize;
    let whole_run = usize::try_from(grid.steps)
        .unwrap_or(usize::MAX)
        .saturating_add(2);
    per_second.clamp(256, 1 << 20).min(whole_run)
}

/// What to do when a step's deadline has already passed when it is due.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissedDeadline {
    /// Count it and go on at once (the run catches up if it can).
    Warn,
    /// Count it and drop the whole periods it is late by (rounded up) from the
    /// schedule: the step goes at once, later deadlines keep the grid's phase, and
    /// real time and simulated time drift apart by the skipped periods.
    Skip,
    /// Stop the run.
    Abort,
}

impl MissedDeadline {
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "warn" => Some(MissedDeadline::Warn),
            "skip" => Some(MissedDeadline::Skip),
            "abort" => Some(MissedDeadline::Abort),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            MissedDeadline::Warn => "warn",
            MissedDeadline::Skip => "skip",
            MissedDeadline::Abort => "abort",
        }
    }
}

/// How a real-time run chooses its steps (`[realtime] mode`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PacingMode {
    /// On the grid, each step at its absolute deadline ([`Paced`]).
    Paced,
    /// Each step as long as the measured wall-clock interval over the slow-down, at
    /// most `max_step` (s) ([`Measured`]).
    Measured { max_step: f64 },
}

impl PacingMode {
    pub fn name(self) -> &'static str {
        match self {
            PacingMode::Paced => "paced",
            PacingMode::Measured { .. } => "measured",
        }
    }
}

/// Percentiles of a per-step quantity (s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

impl Percentiles {
    /// Of `values` (sorted in place).
    pub fn of(values: &mut [f64]) -> Percentiles {
        if values.is_empty() {
            return Percentiles::default();
        }
        values.sort_by(f64::total_cmp);
        let at = |p: f64| values[((values.len() - 1) as f64 * p).round() as usize];
        Percentiles {
            p50: at(0.5),
            p99: at(0.99),
            p999: at(0.999),
            max: values[values.len() - 1],
        }
    }
}

/// What a measured-interval run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredSummary {
    /// Nominal period: the experiment's step (s of simulated time).
    pub step: f64,
    /// Longest step (s of simulated time).
    pub max_step: f64,
    /// Wall-clock interval between consecutive step starts (s).
    pub interval: Percentiles,
    /// Steps capped at `max_step` (simulated time fell behind real time there).
    pub overruns: u64,
    /// Simulated time over wall time from the first step's start to the last one's
    /// (`1 / slowdown` when the run kept up; less by what capped steps cut).
    pub sim_per_wall: f64,
}

/// What a paced run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct PacingSummary {
    /// Wall time per simulated time.
    pub slowdown: f64,
    pub policy: MissedDeadline,
    /// Steps whose deadline had passed when they were due.
    pub missed: u64,
    /// Periods dropped by the skip policy.
    pub skipped: u64,
    /// How late each step started (0 when on time).
    pub lateness: Percentiles,
    /// Wall time of each step (the algorithm's exchange and all do_steps).
    pub step_wall: Percentiles,
    /// What the OS granted: CPU pinning and scheduling class.
    pub scheduling: String,
    /// `mode = "measured"`: its intervals and overruns (then `missed` and `skipped`
    /// are 0: a late exchange makes a longer step, not a missed deadline).
    pub measured: Option<MeasuredSummary>,
    /// Steps paced.
    pub steps: u64,
    /// The largest share of them that may be late (a missed deadline; measured: a
    /// step capped at max_step) for the run to have kept real time
    /// (`[realtime] max_missed`; [`DEFAULT_MAX_MISSED`] unless the experiment says).
    pub max_missed: f64,
}

/// `[realtime] max_missed` unless the experiment says: at most 1 % of the steps late.
pub const DEFAULT_MAX_MISSED: f64 = 0.01;

/// Whether a real-time run kept real time, with the counts that decide it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    pub kept: bool,
    /// Steps late: missed deadlines (paced) or steps capped at max_step (measured).
    pub late: u64,
    pub steps: u64,
    pub max_missed: f64,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "real time {}: {} of {} steps late ({:.2} %, limit {} %)",
            if self.kept { "kept" } else { "NOT kept" },
            self.late,
            self.steps,
            100.0 * self.late as f64 / self.steps.max(1) as f64,
            100.0 * self.max_missed
        )
    }
}

impl PacingSummary {
    /// Kept when at most `max_missed` of the steps were late.
    pub fn verdict(&self) -> Verdict {
        let late = match &self.measured {
            Some(m) => m.overruns,
            None => self.missed,
        };
        Verdict {
            kept: late as f64 <= self.max_missed * self.steps as f64,
            late,
            steps: self.steps,
            max_missed: self.max_missed,
        }
    }

    pub fn report(&self) -> String {
        format!("{}    verdict: {}\n", self.report_figures(), self.verdict())
    }

    fn report_figures(&self) -> String {
        let us = |p: &Percentiles| {
            format!(
                "p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
                p.p50 * 1e6,
                p.p99 * 1e6,
                p.p999 * 1e6,
                p.max * 1e6
            )
        };
        if let Some(m) = &self.measured {
            return format!(
                "  real time: measured intervals at {} x real time (nominal step {} s, max_step {} s); {} steps capped at max_step; simulated/wall time {:.6}; {}\n    interval:       {}\n    step wall time: {}\n    lateness:       {}\n",
                1.0 / self.slowdown,
                m.step,
                m.max_step,
                m.overruns,
                m.sim_per_wall,
                self.scheduling,
                us(&m.interval),
                us(&self.step_wall),
                us(&self.lateness),
            );
        }
        format!(
            "  real time: paced at {} x real time; {} deadlines missed ({} policy{}); {}\n    step wall time: {}\n    lateness:       {}\n",
            1.0 / self.slowdown,
            self.missed,
            self.policy.name(),
            if self.skipped > 0 {
                format!(", {} periods skipped", self.skipped)
            } else {
                String::new()
            },
            self.scheduling,
            us(&self.step_wall),
            us(&self.lateness),
        )
    }
}

/// When a step starts, as the pacer let it go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepStart {
    /// The tick the step ends at (after its start, at most the grid's last tick).
    pub to: i64,
    /// How late it started (s past its deadline or earliest start; 0 when on time
    /// or not paced).
    pub lateness: f64,
}

/// End tick of grid step `n`.
pub fn grid_step_end(grid: &TimeGrid, n: u64) -> i64 {
    (n as i64 + 1) * grid.step_ticks
}

/// The run loop's clock: when each step starts and where it ends.
pub trait Pacer {
    /// Before the first step of a run over `grid`.
    fn start(&mut self, grid: &TimeGrid);
    /// Holds step `n` (0-based), which starts at tick `from`, until it is due; says
    /// where it ends.
    fn before_step(&mut self, n: u64, from: i64, grid: &TimeGrid) -> Result<StepStart, RunError>;
    /// After step `n`.
    fn after_step(&mut self, n: u64);
    /// What it measured, if it paced.
    fn summary(&mut self) -> Option<PacingSummary>;
    /// Whether it holds steps to a clock (then the loop times every step).
    fn paces(&self) -> bool {
        true
    }
    /// The time the pacer paces against (the wall clock but in tests): the loop
    /// times its telemetry with it.
    fn now(&self) -> std::time::Instant {
        std::time::Instant::now()
    }
    /// Deadlines missed so far (0 for a pacer that sets none).
    fn missed(&self) -> u64 {
        0
    }
}

/// Offline: as fast as it goes, on the grid.
#[derive(Debug, Default)]
pub struct FreeRunning;

impl Pacer for FreeRunning {
    fn start(&mut self, _: &TimeGrid) {}
    fn before_step(&mut self, n: u64, _: i64, grid: &TimeGrid) -> Result<StepStart, RunError> {
        Ok(StepStart {
            to: grid_step_end(grid, n),
            lateness: 0.0,
        })
    }
    fn after_step(&mut self, _: u64) {}
    fn paces(&self) -> bool {
        false
    }
    fn summary(&mut self) -> Option<PacingSummary> {
        None
    }
}

/// The time a pacer paces against. [`WallClock`] is the real one; [`MockClock`]
/// advances only when told, so the pacers' logic (deadlines, the warm-up, missed
/// deadlines, measured intervals) is tested exactly, whatever the machine's load.
pub trait Clock: Send + std::fmt::Debug {
    fn now(&self) -> Instant;
    /// Returns at `deadline` (at once if it has passed), sleeping until `busy_wait`
    /// before it and spinning the rest.
    fn wait_until(&self, deadline: Instant, busy_wait: Duration);
}

/// The wall clock.
#[derive(Debug, Clone, Copy, Default)]
pub struct WallClock;

impl Clock for WallClock {
    #[inline]
    fn now(&self) -> Instant {
        Instant::now()
    }
    fn wait_until(&self, deadline: Instant, busy_wait: Duration) {
        wait_until(deadline, busy_wait)
    }
}

/// A clock that stands still until advanced (its clones share its time): waiting
/// until a deadline moves it there. Tests make a slave's step "take" time by
/// advancing it.
#[derive(Debug, Clone)]
pub struct MockClock {
    origin: Instant,
    elapsed_ns: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl Default for MockClock {
    fn default() -> Self {
        MockClock {
            origin: Instant::now(),
            elapsed_ns: Default::default(),
        }
    }
}

impl MockClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves the clock on by `d`.
    pub fn advance(&self, d: Duration) {
        self.elapsed_ns
            .fetch_add(d.as_nanos() as u64, std::sync::atomic::Ordering::SeqCst);
    }

    /// Time since the clock was made.
    pub fn elapsed(&self) -> Duration {
        Duration::from_nanos(self.elapsed_ns.load(std::sync::atomic::Ordering::SeqCst))
    }
}

impl Clock for MockClock {
    fn now(&self) -> Instant {
        self.origin + self.elapsed()
    }
    fn wait_until(&self, deadline: Instant, _: Duration) {
        let target = deadline.saturating_duration_since(self.origin).as_nanos() as u64;
        self.elapsed_ns
            .fetch_max(target, std::sync::atomic::Ordering::SeqCst);
    }
}

/// Sleeps until shortly before `deadline`, then busy-waits the last `busy_wait`.
fn wait_until(deadline: Instant, busy_wait: Duration) {
    let now = Instant::now();
    if now < deadline {
        let remaining = deadline - now;
        if remaining > busy_wait {
            std::thread::sleep(remaining - busy_wait);
        }
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
    }
}

/// Absolute deadlines `t0 + n period`, `period` = step x slowdown.
#[derive(Debug)]
pub struct Paced {
    period: Duration,
    slowdown: f64,
    /// Busy-wait this long before a deadline instead of sleeping through it.
    busy_wait: Duration,
    policy: MissedDeadline,
    /// A step later than this past its deadline counts as missed.
    tolerance: Duration,
    t0: Instant,
    /// Added to every deadline by the skip policy.
    shift: Duration,
    step_began: Instant,
    missed: u64,
    skipped: u64,
    lateness: Vec<f64>,
    step_wall: Vec<f64>,
    /// Pin the loop's thread to a core and ask for a real-time scheduling class.
    pin: bool,
    realtime_class: bool,
    scheduling: String,
    /// What the thread had before the run (put back when the run's summary is taken).
    restore: Option<OsScheduling>,
    clock: Box<dyn Clock>,
}

/// What the loop's thread had before [`os_scheduling`] changed it; dropping it puts
/// that back (on the same thread), so that nothing started after the run (a
/// companion process, the next run of a sweep, the rest of a test) inherits the
/// pinning or the real-time class. A real-time thread that busy-waits would starve
/// a child pinned with it to the same CPU.
#[derive(Debug)]
pub struct OsScheduling {
    // Read where there is something to restore (Unix).
    #[cfg_attr(not(unix), allow(dead_code))]
    thread: std::thread::ThreadId,
    #[cfg(unix)]
    affinity: Option<nix::sched::CpuSet>,
    #[cfg(unix)]
    class: Option<ThreadClass>,
    /// SCHED_FIFO was granted (also when what the thread had could not be read).
    fifo: bool,
}

impl OsScheduling {
    /// Whether the thread was given a real-time class (SCHED_FIFO).
    pub fn realtime_class(&self) -> bool {
        self.fifo
    }
}

/// The busy wait before a deadline that keeps a SCHED_FIFO loop clear of the
/// kernel's real-time throttling: a real-time thread may use 95 % of each second
/// (`sched_rt_runtime_us`), and one that spins through every period (a 200 us busy
/// wait at 10 kHz never sleeps) is stopped for the rest of the second, 30 to 50 ms
/// (seen at 0.96 s and 1.95 s of a 10 kHz swim). Under SCHED_FIFO the timer slack
/// is 0, so a sleep ends within microseconds; spinning at most half of each period
/// keeps the loop's share of the CPU near half with the same deadlines. With normal
/// scheduling (no throttling, 50 us of timer slack) the busy wait is kept.
pub fn throttle_safe_busy_wait(busy_wait: Duration, period: Duration, fifo: bool) -> Duration {
    if fifo {
        busy_wait.min(period / 2)
    } else {
        busy_wait
    }
}

/// A thread's scheduling policy and static priority, read and put back with
/// `pthread_getschedparam` / `pthread_setschedparam`, which leave its nice value
/// alone. Written by hand because `thread_priority` restores a normal policy by
/// also setting the nice value from its 0-99 scale, where 0 is nice 19: a thread
/// given back "priority 0" came back at the lowest priority there is, and every
/// process it started afterwards (the robot emulator, a companion) with it, which
/// a busy machine then starves.
#[cfg(unix)]
#[derive(Debug, Clone, Copy)]
struct ThreadClass {
    policy: std::ffi::c_int,
    priority: std::ffi::c_int,
}

#[cfg(unix)]
impl ThreadClass {
    /// The calling thread's.
    fn current() -> std::io::Result<ThreadClass> {
        let mut policy: std::ffi::c_int = 0;
        let mut param = libc::sched_param { sched_priority: 0 };
        // SAFETY: pthread_self() is the calling thread, alive for the call; both
        // out-pointers are to locals of the right types.
        let r =
            unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
        if r != 0 {
            return Err(std::io::Error::from_raw_os_error(r));
        }
        Ok(ThreadClass {
            policy,
            priority: param.sched_priority,
        })
    }

    /// Gives the calling thread this class (its nice value unchanged).
    fn set(self) -> std::io::Result<()> {
        let param = libc::sched_param {
            sched_priority: self.priority,
        };
        // SAFETY: pthread_self() is the calling thread, alive for the call; `param`
        // is a local sched_param, read only.
        let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), self.policy, &param) };
        if r != 0 {
            return Err(std::io::Error::from_raw_os_error(r));
        }
        Ok(())
    }
}

#[cfg(unix)]
impl Drop for OsScheduling {
    fn drop(&mut self) {
        if std::thread::current().id() != self.thread {
            return;
        }
        if let Some(class) = self.class.take()
            && let Err(e) = class.set()
        {
            tracing::warn!("real time: could not restore the thread's scheduling class: {e}");
        }
        if let Some(set) = self.affinity.take()
            && let Err(e) = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set)
        {
            tracing::warn!("real time: could not restore the thread's CPU affinity: {e}");
        }
    }
}

/// Which CPU [`os_scheduling`] pins the thread to: the master's loop takes the last,
/// a process beside it on the same machine (the robot emulator) the first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cpu {
    First,
    Last,
}

/// Pins the current thread to `pin`'s CPU and asks for SCHED_FIFO (at its lowest
/// priority, so it preempts ordinary threads without starving the kernel's); says
/// what was granted, and returns what to restore (when dropped). Neither is
/// required: a system that refuses (no privilege, a container) gets one warning and
/// the run carries on.
#[cfg(unix)]
pub fn os_scheduling(pin: Option<Cpu>, realtime_class: bool) -> (String, OsScheduling) {
    use thread_priority::ThreadPriority;
    use thread_priority::unix::{
        RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    let mut restore = OsScheduling {
        thread: std::thread::current().id(),
        affinity: None,
        class: None,
        fifo: false,
    };
    let mut parts = Vec::new();
    if let Some(which) = pin {
        let before = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).ok();
        let core = core_affinity::get_core_ids().and_then(|ids| match which {
            Cpu::First => ids.first().copied(),
            Cpu::Last => ids.last().copied(),
        });
        match core {
            Some(core) if core_affinity::set_for_current(core) => {
                restore.affinity = before;
                parts.push(format!("pinned to CPU {}", core.id))
            }
            _ => {
                tracing::warn!("real time: could not pin the loop to a CPU; carrying on unpinned");
                parts.push("not pinned".to_string());
            }
        }
    }
    if realtime_class {
        let before = ThreadClass::current().ok();
        let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        match set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Min, policy) {
            Ok(()) => {
                restore.class = before;
                restore.fifo = true;
                parts.push("SCHED_FIFO".to_string())
            }
            Err(e) => {
                tracing::warn!(
                    "real time: the system refused a real-time scheduling class ({e:?}); carrying on with normal scheduling"
                );
                parts.push("normal scheduling (real-time class refused)".to_string());
            }
        }
    }
    let said = if parts.is_empty() {
        "no pinning, normal scheduling".into()
    } else {
        parts.join(", ")
    };
    (said, restore)
}

/// Elsewhere (the hardware adapters' Windows binaries): neither pinning nor a
/// real-time class, with one warning if either was asked for.
#[cfg(not(unix))]
pub fn os_scheduling(pin: Option<Cpu>, realtime_class: bool) -> (String, OsScheduling) {
    if pin.is_some() || realtime_class {
        tracing::warn!(
            "real time: pinning and a real-time class are for Linux; carrying on without"
        );
    }
    let restore = OsScheduling {
        thread: std::thread::current().id(),
        fifo: false,
    };
    ("no pinning, normal scheduling".into(), restore)
}

impl Paced {
    /// Also pin the loop's thread to a core and ask for a real-time scheduling class
    /// when the run starts (what the experiment's `[realtime]` does by default).
    pub fn with_os_scheduling(mut self, pin: bool, realtime_class: bool) -> Paced {
        self.pin = pin;
        self.realtime_class = realtime_class;
        self
    }

    /// Paces against `clock` instead of the wall clock (tests: [`MockClock`]).
    pub fn with_clock(mut self, clock: Box<dyn Clock>) -> Paced {
        self.clock = clock;
        self
    }

    /// How late each step started (s), as far as kept.
    pub fn lateness(&self) -> &[f64] {
        &self.lateness
    }

    /// Steps whose deadline had passed (beyond the tolerance) so far.
    pub fn missed(&self) -> u64 {
        self.missed
    }

    /// `step` is the communication step (s); wall time runs `slowdown` x slower.
    pub fn new(
        step: f64,
        slowdown: f64,
        busy_wait: Duration,
        policy: MissedDeadline,
        tolerance: Duration,
    ) -> Paced {
        let now = Instant::now();
        Paced {
            period: Duration::from_secs_f64(step * slowdown),
            slowdown,
            busy_wait,
            policy,
            tolerance,
            t0: now,
            shift: Duration::ZERO,
            step_began: now,
            missed: 0,
            skipped: 0,
            lateness: Vec::new(),
            step_wall: Vec::new(),
            pin: false,
            realtime_class: false,
            scheduling: "no pinning, normal scheduling".into(),
            restore: None,
            clock: Box::new(WallClock),
        }
    }

    fn deadline(&self, n: u64) -> Instant {
        self.t0 + self.shift + self.period.mul_f64(n as f64)
    }
}

impl Pacer for Paced {
    fn now(&self) -> Instant {
        self.clock.now()
    }

    fn missed(&self) -> u64 {
        Paced::missed(self)
    }

    fn start(&mut self, grid: &TimeGrid) {
        // Allocated once: nothing is allocated per step. At most 2^22 steps are kept
        // (7 minutes at 10 kHz, 64 MB); the percentiles are over those.
        let n = usize::try_from(grid.steps)
            .unwrap_or(usize::MAX)
            .min(MAX_KEPT_STEPS);
        self.lateness = Vec::with_capacity(n);
        self.step_wall = Vec::with_capacity(n);
        if self.pin || self.realtime_class {
            let (said, restore) = os_scheduling(self.pin.then_some(Cpu::Last), self.realtime_class);
            self.scheduling = said;
            self.busy_wait =
                throttle_safe_busy_wait(self.busy_wait, self.period, restore.realtime_class());
            self.restore = Some(restore);
        }
        self.t0 = self.clock.now();
    }

    fn before_step(&mut self, n: u64, _: i64, grid: &TimeGrid) -> Result<StepStart, RunError> {
        let deadline = self.deadline(n);
        let now = self.clock.now();
        let lateness;
        if now < deadline {
            self.clock.wait_until(deadline, self.busy_wait);
            lateness = (self.clock.now() - deadline).as_secs_f64();
            if self.lateness.len() < self.lateness.capacity() {
                self.lateness.push(lateness);
            }
        } else {
            let late = now - deadline;
            lateness = late.as_secs_f64();
            if self.lateness.len() < self.lateness.capacity() {
                self.lateness.push(lateness);
            }
            if late > self.tolerance {
                self.missed += 1;
                match self.policy {
                    MissedDeadline::Warn => {
                        if self.missed == 1 {
                            tracing::warn!(
                                "real time: step {n} started {:.1} us after its deadline (further misses are counted in the summary)",
                                late.as_secs_f64() * 1e6
                            );
                        }
                    }
                    MissedDeadline::Skip => {
                        let periods = (late.as_secs_f64() / self.period.as_secs_f64())
                            .ceil()
                            .max(1.0);
                        self.skipped += periods as u64;
                        self.shift += self.period.mul_f64(periods);
                    }
                    MissedDeadline::Abort => {
                        return Err(RunError::Setup(format!(
                            "real time: step {n} started {:.1} us after its deadline (tolerance {:.1} us) and on_missed = \"abort\"; raise the slow-down, lengthen the step, or use on_missed = \"warn\"",
                            late.as_secs_f64() * 1e6,
                            self.tolerance.as_secs_f64() * 1e6
                        )));
                    }
                }
            }
        }
        self.step_began = self.clock.now();
        Ok(StepStart {
            to: grid_step_end(grid, n),
            lateness,
        })
    }

    fn after_step(&mut self, n: u64) {
        if self.step_wall.len() < self.step_wall.capacity() {
            self.step_wall.push(
                self.clock
                    .now()
                    .saturating_duration_since(self.step_began)
                    .as_secs_f64(),
            );
        }
        if n == 0 {
            // Step 0 is the warm-up: the hardware's handshake and the instances'
            // first calls happen in it. If it overran its period, the deadlines
            // count from its end rather than every later step starting late.
            self.t0 += self.clock.now().saturating_duration_since(self.deadline(1));
        }
    }

    fn summary(&mut self) -> Option<PacingSummary> {
        // The run is over: the thread gets its scheduling and affinity back.
        self.restore = None;
        Some(PacingSummary {
            slowdown: self.slowdown,
            policy: self.policy,
            missed: self.missed,
            skipped: self.skipped,
            lateness: Percentiles::of(&mut self.lateness),
            step_wall: Percentiles::of(&mut self.step_wall),
            scheduling: self.scheduling.clone(),
            measured: None,
            steps: self.lateness.len() as u64,
            max_missed: DEFAULT_MAX_MISSED,
        })
    }
}

/// Measured-interval steps (`[realtime] mode = "measured"`), as the real rig did:
/// step `n` starts once `period = step x slowdown` of wall time has passed since
/// step `n-1` started (sleeping, then busy-waiting the last stretch, as [`Paced`]),
/// and is as long as the wall-clock interval since step `n-1` started, divided by
/// the slow-down; the first step has the nominal length. A slow exchange thus makes
/// the next step longer instead of missing a deadline, and simulated time stays
/// continuous and proportional to real time.
///
/// The step ends are rounded to ticks against the start of the run, not step by
/// step, so rounding never adds up: step `n` ends at `step + round(S_n / slowdown)`
/// where `S_n` is the wall time (ns) from step 0's start to step n's start, and
/// each step is within one tick of its measured interval over the slow-down. A step
/// longer than `max_step` is cut to it (an overrun: counted, warned about once);
/// simulated time then stays behind real time by what was cut. The last step is
/// shortened to land on the grid's end exactly.
#[derive(Debug)]
pub struct Measured {
    period: Duration,
    slowdown: f64,
    busy_wait: Duration,
    step_ticks: i64,
    max_ticks: i64,
    /// Start of step 0, and of the previous step.
    t0: Instant,
    previous: Instant,
    /// Ticks cut from capped steps: simulated time lags real time by this much.
    dropped: i64,
    overruns: u64,
    /// The last step's start: its tick and its wall time since step 0's start (ns).
    last_from: i64,
    last_start: u64,
    step_began: Instant,
    /// Per step from step 1: wall interval since the previous step's start (ns).
    intervals: Vec<u64>,
    lateness: Vec<f64>,
    step_wall: Vec<f64>,
    pin: bool,
    realtime_class: bool,
    scheduling: String,
    /// What the thread had before the run (put back when the run's summary is taken).
    restore: Option<OsScheduling>,
    clock: Box<dyn Clock>,
}

impl Measured {
    /// `step` is the nominal period in simulated time (s), `max_step` the longest
    /// step (s, at least `step`); wall time runs `slowdown` x slower.
    pub fn new(step: f64, max_step: f64, slowdown: f64, busy_wait: Duration) -> Measured {
        let now = Instant::now();
        let ticks = |s: f64| (s * TICKS_PER_SECOND as f64).round() as i64;
        Measured {
            period: Duration::from_secs_f64(step * slowdown),
            slowdown,
            busy_wait,
            step_ticks: ticks(step).max(1),
            max_ticks: ticks(max_step).max(ticks(step)).max(1),
            t0: now,
            previous: now,
            dropped: 0,
            overruns: 0,
            last_from: 0,
            last_start: 0,
            step_began: now,
            intervals: Vec::new(),
            lateness: Vec::new(),
            step_wall: Vec::new(),
            pin: false,
            realtime_class: false,
            scheduling: "no pinning, normal scheduling".into(),
            restore: None,
            clock: Box::new(WallClock),
        }
    }

    /// Paces against `clock` instead of the wall clock (tests: [`MockClock`]).
    pub fn with_clock(mut self, clock: Box<dyn Clock>) -> Measured {
        self.clock = clock;
        self
    }

    /// Also pin the loop's thread and ask for a real-time scheduling class, as
    /// [`Paced::with_os_scheduling`].
    pub fn with_os_scheduling(mut self, pin: bool, realtime_class: bool) -> Measured {
        self.pin = pin;
        self.realtime_class = realtime_class;
        self
    }

    /// The measured wall-clock interval (ns) before each step from step 1 on
    /// (`intervals()[k]` is step `k + 1`'s), as far as kept.
    pub fn intervals(&self) -> &[u64] {
        &self.intervals
    }

    /// Steps capped at `max_step` so far.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }
}

impl Pacer for Measured {
    fn now(&self) -> Instant {
        self.clock.now()
    }

    fn start(&mut self, grid: &TimeGrid) {
        let n = kept_steps(grid);
        self.intervals = Vec::with_capacity(n);
        self.lateness = Vec::with_capacity(n);
        self.step_wall = Vec::with_capacity(n);
        if self.pin || self.realtime_class {
            let (said, restore) = os_scheduling(self.pin.then_some(Cpu::Last), self.realtime_class);
            self.scheduling = said;
            self.busy_wait =
                throttle_safe_busy_wait(self.busy_wait, self.period, restore.realtime_class());
            self.restore = Some(restore);
        }
        // The grid's step is the nominal one (the same as `new`'s, in ticks).
        self.step_ticks = grid.step_ticks;
        self.max_ticks = self.max_ticks.max(grid.step_ticks);
        self.dropped = 0;
        self.overruns = 0;
        self.last_from = 0;
        self.last_start = 0;
    }

    fn before_step(&mut self, n: u64, from: i64, grid: &TimeGrid) -> Result<StepStart, RunError> {
        let end = grid.steps as i64 * grid.step_ticks;
        let (h, lateness) = if n == 0 {
            let now = self.clock.now();
            self.t0 = now;
            self.previous = now;
            (self.step_ticks, 0.0)
        } else {
            let earliest = self.previous + self.period;
            self.clock.wait_until(earliest, self.busy_wait);
            let now = self.clock.now();
            let interval = now - self.previous;
            if self.intervals.len() < self.intervals.capacity() {
                self.intervals.push(interval.as_nanos() as u64);
            }
            let since_start = (now - self.t0).as_nanos();
            self.last_from = from;
            self.last_start = since_start as u64;
            let ideal_end = self.step_ticks + (since_start as f64 / self.slowdown).round() as i64
                - self.dropped;
            let mut h = (ideal_end - from).max(1);
            if h > self.max_ticks {
                self.overruns += 1;
                self.dropped += h - self.max_ticks;
                if self.overruns == 1 {
                    tracing::warn!(
                        "real time: step {n} came {:.3} ms of wall time after the previous one, {:.3} ms of simulated time, more than max_step = {:.3} ms: the step was cut to max_step, so simulated time is now {:.3} ms behind real time (further overruns are counted in the summary)",
                        interval.as_secs_f64() * 1e3,
                        h as f64 / 1e6,
                        self.max_ticks as f64 / 1e6,
                        self.dropped as f64 / 1e6,
                    );
                }
                h = self.max_ticks;
            }
            self.previous = now;
            (h, (now - earliest).as_secs_f64())
        };
        if self.lateness.len() < self.lateness.capacity() {
            self.lateness.push(lateness);
        }
        self.step_began = self.clock.now();
        Ok(StepStart {
            to: from + h.min(end - from),
            lateness,
        })
    }

    fn after_step(&mut self, n: u64) {
        if self.step_wall.len() < self.step_wall.capacity() {
            self.step_wall.push(
                self.clock
                    .now()
                    .saturating_duration_since(self.step_began)
                    .as_secs_f64(),
            );
        }
        if n == 0 {
            // Step 0 is the warm-up (the hardware's handshake happens in it): if it
            // overran its period, the next interval is measured from its end, so the
            // handshake does not become one long step of simulated time.
            let overrun = self
                .clock
                .now()
                .saturating_duration_since(self.previous + self.period);
            self.t0 += overrun;
            self.previous += overrun;
        }
    }

    fn summary(&mut self) -> Option<PacingSummary> {
        // The run is over: the thread gets its scheduling and affinity back.
        self.restore = None;
        let mut intervals: Vec<f64> = self.intervals.iter().map(|&ns| ns as f64 * 1e-9).collect();
        Some(PacingSummary {
            slowdown: self.slowdown,
            policy: MissedDeadline::Warn,
            missed: 0,
            skipped: 0,
            lateness: Percentiles::of(&mut self.lateness),
            step_wall: Percentiles::of(&mut self.step_wall),
            scheduling: self.scheduling.clone(),
            measured: Some(MeasuredSummary {
                step: self.step_ticks as f64 / TICKS_PER_SECOND as f64,
                max_step: self.max_ticks as f64 / TICKS_PER_SECOND as f64,
                interval: Percentiles::of(&mut intervals),
                overruns: self.overruns,
                // Ticks are ns: simulated ns per wall ns.
                sim_per_wall: if self.last_start > 0 {
                    self.last_from as f64 / self.last_start as f64
                } else {
                    1.0 / self.slowdown
                },
            }),
            steps: self.lateness.len() as u64,
            max_missed: DEFAULT_MAX_MISSED,
        })
    }
}
