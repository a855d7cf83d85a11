//! Real-time pacing: the run loop asks a [`Pacer`] before every communication step.
//! [`FreeRunning`] never waits (offline runs); [`Paced`] holds step `n` until the
//! absolute wall-clock deadline `t_wall0 + n h slowdown` (absolute, so errors never
//! add up step by step), sleeping until shortly before it and busy-waiting the last
//! stretch, and applies a policy to deadlines it finds already past. Each step's
//! lateness and wall time are kept in buffers allocated before the run, and the
//! summary gives their percentiles.

use std::time::{Duration, Instant};

use crate::algorithm::RunError;

/// What to do when a step's deadline has already passed when it is due.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissedDeadline {
    /// Count it and go on at once (the run catches up if it can).
    Warn,
    /// Count it and move the schedule so that the next deadline is one period from
    /// now (real time and simulated time drift apart by the skipped periods).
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
}

impl PacingSummary {
    pub fn report(&self) -> String {
        let us = |p: &Percentiles| {
            format!(
                "p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
                p.p50 * 1e6,
                p.p99 * 1e6,
                p.p999 * 1e6,
                p.max * 1e6
            )
        };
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

/// The run loop's clock.
pub trait Pacer {
    /// Before the first step.
    fn start(&mut self, steps: u64);
    /// Before step `n` (0-based).
    fn before_step(&mut self, n: u64) -> Result<(), RunError>;
    /// After step `n`.
    fn after_step(&mut self, n: u64);
    /// What it measured, if it paced.
    fn summary(&mut self) -> Option<PacingSummary>;
}

/// Offline: as fast as it goes.
#[derive(Debug, Default)]
pub struct FreeRunning;

impl Pacer for FreeRunning {
    fn start(&mut self, _: u64) {}
    fn before_step(&mut self, _: u64) -> Result<(), RunError> {
        Ok(())
    }
    fn after_step(&mut self, _: u64) {}
    fn summary(&mut self) -> Option<PacingSummary> {
        None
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
}

/// Pins the current thread to the last core and asks for SCHED_FIFO (at its lowest
/// priority, so it preempts ordinary threads without starving the kernel's); says
/// what was granted. Neither is required: a system that refuses (no privilege, a
/// container) gets one warning and the run carries on.
fn os_scheduling(pin: bool, realtime_class: bool) -> String {
    let mut parts = Vec::new();
    if pin {
        match core_affinity::get_core_ids().and_then(|ids| ids.last().copied()) {
            Some(core) if core_affinity::set_for_current(core) => {
                parts.push(format!("pinned to CPU {}", core.id))
            }
            _ => {
                tracing::warn!("real time: could not pin the loop to a CPU; carrying on unpinned");
                parts.push("not pinned".to_string());
            }
        }
    }
    if realtime_class {
        use thread_priority::ThreadPriority;
        use thread_priority::unix::{
            RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
            thread_native_id,
        };
        let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        match set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Min, policy) {
            Ok(()) => parts.push("SCHED_FIFO".to_string()),
            Err(e) => {
                tracing::warn!(
                    "real time: the system refused a real-time scheduling class ({e:?}); carrying on with normal scheduling"
                );
                parts.push("normal scheduling (real-time class refused)".to_string());
            }
        }
    }
    if parts.is_empty() {
        "no pinning, normal scheduling".into()
    } else {
        parts.join(", ")
    }
}

impl Paced {
    /// Also pin the loop's thread to a core and ask for a real-time scheduling class
    /// when the run starts (what the experiment's `[realtime]` does by default).
    pub fn with_os_scheduling(mut self, pin: bool, realtime_class: bool) -> Paced {
        self.pin = pin;
        self.realtime_class = realtime_class;
        self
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
        }
    }

    fn deadline(&self, n: u64) -> Instant {
        self.t0 + self.shift + self.period.mul_f64(n as f64)
    }
}

impl Pacer for Paced {
    fn start(&mut self, steps: u64) {
        // Allocated once: nothing is allocated per step. At most 2^22 steps are kept
        // (7 minutes at 10 kHz, 64 MB); the percentiles are over those.
        let n = usize::try_from(steps).unwrap_or(usize::MAX).min(1 << 22);
        self.lateness = Vec::with_capacity(n);
        self.step_wall = Vec::with_capacity(n);
        if self.pin || self.realtime_class {
            self.scheduling = os_scheduling(self.pin, self.realtime_class);
        }
        self.t0 = Instant::now();
    }

    fn before_step(&mut self, n: u64) -> Result<(), RunError> {
        let deadline = self.deadline(n);
        let now = Instant::now();
        if now < deadline {
            let remaining = deadline - now;
            if remaining > self.busy_wait {
                std::thread::sleep(remaining - self.busy_wait);
            }
            while Instant::now() < deadline {
                std::hint::spin_loop();
            }
            if self.lateness.len() < self.lateness.capacity() {
                self.lateness
                    .push((Instant::now() - deadline).as_secs_f64());
            }
        } else {
            let late = now - deadline;
            if self.lateness.len() < self.lateness.capacity() {
                self.lateness.push(late.as_secs_f64());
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
        self.step_began = Instant::now();
        Ok(())
    }

    fn after_step(&mut self, _: u64) {
        if self.step_wall.len() < self.step_wall.capacity() {
            self.step_wall.push(self.step_began.elapsed().as_secs_f64());
        }
    }

    fn summary(&mut self) -> Option<PacingSummary> {
        Some(PacingSummary {
            slowdown: self.slowdown,
            policy: self.policy,
            missed: self.missed,
            skipped: self.skipped,
            lateness: Percentiles::of(&mut self.lateness),
            step_wall: Percentiles::of(&mut self.step_wall),
            scheduling: self.scheduling.clone(),
        })
    }
}
