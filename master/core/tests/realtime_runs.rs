//! Real-time runs against mock slaves: per-step telemetry, and measured-interval
//! steps (`[realtime] mode = "measured"`).
//!
//! The pacers' logic (deadlines, the warm-up, measured intervals, capped steps) is
//! tested on a mock clock, whose time moves only when a slave's step "takes" time
//! or the pacer waits: exact figures, whatever the machine's load. What needs the
//! wall clock (telemetry of real sleeps, the thread's scheduling) asserts only
//! what holds on a busy machine too (a step never starts before its deadline, a
//! sleep is at least as long as asked).

// A failed run carries its summary (once per run, off the hot path), as in the library.
#![allow(clippy::result_large_err)]

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use cosim_core::algorithm::{self, Jacobi, Parallel};
use cosim_core::execution::{self, RunSummary, Timing};
use cosim_core::mock::MockSlave;
use cosim_core::realtime::{self, FreeRunning, Measured, MissedDeadline, MockClock, Paced, Pacer};
use cosim_core::scaled::TimeScaled;
use cosim_core::slave::{Slave, StepOutcome};
use cosim_core::system::{Connection, Port, PortType, System};
use cosim_core::telemetry::Telemetry;
use cosim_core::time::TimeGrid;

const NS: f64 = 1e-9;

/// A slave whose `do_step` sleeps `sleep(n)` at its n-th call.
fn sleeper(name: &str, sleep: impl Fn(u64) -> Duration + Send + 'static) -> MockSlave {
    let mut n = 0u64;
    MockSlave::new(
        name,
        1,
        1,
        vec![0.0],
        move |x, u, _t, h| {
            std::thread::sleep(sleep(n));
            n += 1;
            x[0] += u[0] * h;
            StepOutcome::Complete
        },
        |x, _u, y| y[0] = x[0],
    )
}

/// A slave whose `do_step` takes `work(n)` of `clock`'s time at its n-th call.
fn worker(
    name: &str,
    clock: &MockClock,
    work: impl Fn(u64) -> Duration + Send + 'static,
) -> MockSlave {
    let mut n = 0u64;
    let clock = clock.clone();
    MockSlave::new(
        name,
        1,
        1,
        vec![0.0],
        move |x, u, _t, h| {
            clock.advance(work(n));
            n += 1;
            x[0] += u[0] * h;
            StepOutcome::Complete
        },
        |x, _u, y| y[0] = x[0],
    )
}

/// `a.y -> b.u`, `b.y -> a.u`.
fn pair(a: Box<dyn Slave>, b: Box<dyn Slave>) -> System {
    let link = |from: usize, to: usize| Connection {
        from: Port {
            slave: from,
            vr: MockSlave::output(1, 0),
        },
        to: Port {
            slave: to,
            vr: MockSlave::input(0),
        },
        kind: PortType::Real,
        gain: 1.0,
        offset: 0.0,
    };
    System::new(vec![a, b], &[link(0, 1), link(1, 0)], Vec::new(), &[])
}

fn run(
    system: &mut System,
    grid: &TimeGrid,
    pacer: &mut dyn Pacer,
    telemetry: &mut Telemetry,
) -> Result<RunSummary, execution::RunFailure> {
    algorithm::initialize(system, grid, None, |_| Ok(())).unwrap();
    execution::run_timed(
        system,
        &mut Jacobi::new(Parallel::Never),
        grid,
        &[],
        &mut [],
        1,
        Timing {
            pacer,
            telemetry: Some(telemetry),
        },
    )
}

/// Paced at 1 kHz over 100 steps, with one slave sleeping 300 us per step: the
/// telemetry has one row per step with its grid time, a wall time no earlier than
/// its deadline, and each instance's doStep time in that step (the slow one's at
/// least 300 us, the two within the step's wall time, their sums equal to the
/// totals the system measured); the summary gives each instance's percentiles; the
/// CSV reads back bit-exactly.
#[test]
fn telemetry_records_every_step_with_each_instances_do_step_time() {
    let slow = sleeper("slow", |_| Duration::from_micros(300));
    let fast = sleeper("fast", |_| Duration::ZERO);
    let mut system = pair(Box::new(slow), Box::new(fast));
    let grid = TimeGrid::new(0.0, 0.1, 1e-3).unwrap();
    let mut telemetry = Telemetry::for_run(&system, &grid);
    let mut pacer = Paced::new(
        1e-3,
        1.0,
        Duration::from_micros(200),
        MissedDeadline::Warn,
        Duration::from_micros(500),
    );
    let s = run(&mut system, &grid, &mut pacer, &mut telemetry).unwrap();
    println!("{}", s.report());
    assert_eq!(telemetry.len(), 100);
    assert_eq!(telemetry.instances(), ["slow", "fast"]);
    let mut previous_wall = -1.0;
    let (mut sum_slow, mut sum_fast) = (0.0, 0.0);
    for (n, r) in telemetry.steps().enumerate() {
        assert_eq!(r.step, n as u64);
        assert_eq!(r.t, grid.at(n as u64), "step {n} starts on the grid");
        assert_eq!(r.h_ticks, grid.step_ticks);
        // Never before its deadline n ms (the loop's clock starts a few us after
        // the pacer's).
        assert!(r.wall >= n as f64 * 1e-3 - 50e-6, "step {n} at {}", r.wall);
        assert!(r.wall > previous_wall);
        previous_wall = r.wall;
        assert!(r.lateness >= 0.0);
        assert!(r.do_step[0] >= 300e-6, "step {n}: slow {}", r.do_step[0]);
        // Both doSteps happen inside the step (1 us for the clock reads).
        assert!(
            r.do_step[0] + r.do_step[1] <= r.step_wall + 1e-6,
            "step {n}: {r:?}"
        );
        sum_slow += r.do_step[0];
        sum_fast += r.do_step[1];
    }
    let totals: Vec<f64> = system
        .step_times()
        .map(|(_, d, _)| d.as_secs_f64())
        .collect();
    assert!(
        (sum_slow - totals[0]).abs() < 1e-9,
        "{sum_slow} {}",
        totals[0]
    );
    assert!(
        (sum_fast - totals[1]).abs() < 1e-9,
        "{sum_fast} {}",
        totals[1]
    );
    assert_eq!(s.do_step.len(), 2);
    let (name, p) = &s.do_step[0];
    assert_eq!(name, "slow");
    assert!(p.p50 >= 300e-6 && p.p50 <= p.p99 && p.p99 <= p.p999 && p.p999 <= p.max);
    // The sleeper's median is at least its 300 us; the other's, which does nothing,
    // is below it (an order, not a figure: it holds on a busy machine).
    assert!(s.do_step[1].1.p50 < p.p50, "{:?}", s.do_step);
    assert!(s.report().contains("doStep slow"), "{}", s.report());

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.telemetry.csv");
    telemetry.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,t_s,h_s,wall_s,lateness_s,step_wall_s,dostep_slow_s,dostep_fast_s"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 100);
    for (r, t) in rows.iter().zip(telemetry.steps()) {
        assert_eq!(
            r[..],
            [
                t.step as f64,
                t.t,
                t.h_ticks as f64 * NS,
                t.wall,
                t.lateness,
                t.step_wall,
                t.do_step[0],
                t.do_step[1]
            ],
            "the CSV reads back bit-exactly"
        );
    }
    assert!(!dir.path().join("run.telemetry.csv.tmp").exists());
}

/// A run that fails midway keeps the telemetry of the steps before the failure.
#[test]
fn telemetry_of_a_failed_run_keeps_the_steps_before_the_failure() {
    let mut failing = sleeper("failing", |_| Duration::ZERO);
    failing.fail_at = Some(0.0205);
    let mut system = pair(
        Box::new(failing),
        Box::new(sleeper("b", |_| Duration::ZERO)),
    );
    let grid = TimeGrid::new(0.0, 0.05, 1e-3).unwrap();
    let mut telemetry = Telemetry::for_run(&system, &grid);
    let mut pacer = Paced::new(
        1e-3,
        1.0,
        Duration::from_micros(200),
        MissedDeadline::Warn,
        Duration::from_millis(1),
    );
    let f = run(&mut system, &grid, &mut pacer, &mut telemetry).unwrap_err();
    assert_eq!(f.summary.steps, 20);
    assert_eq!(telemetry.len(), 20, "steps 0..19 completed; step 20 failed");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.telemetry.csv");
    telemetry.write_csv(&path).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 21);
}

/// Spilled to disk as the run goes and formatted when it ended: the file has every
/// step, also beyond the steps kept in memory for the percentiles (here 10 of 50),
/// those kept are the file's first lines bit for bit, and nothing is left beside
/// it.
#[test]
fn telemetry_streams_every_step_to_its_file_beyond_the_steps_kept() {
    let mut system = pair(
        Box::new(sleeper("a", |_| Duration::ZERO)),
        Box::new(sleeper("b", |_| Duration::ZERO)),
    );
    let grid = TimeGrid::new(0.0, 0.05, 1e-3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out").join("run.telemetry.csv");
    let mut telemetry = Telemetry::new(&system, 10).to_file(&path);
    let s = run(&mut system, &grid, &mut FreeRunning, &mut telemetry).unwrap();
    assert_eq!(s.steps, 50);
    assert_eq!((telemetry.len(), telemetry.dropped()), (10, 40));
    assert_eq!(telemetry.write_file(), Ok(Some(path.as_path())));
    assert_eq!(telemetry.written(), Some(path.as_path()));
    assert_eq!(telemetry.error(), None);
    for left in ["out/run.telemetry.csv.tmp", "out/run.telemetry.csv.partial"] {
        assert!(!dir.path().join(left).exists(), "{left}");
    }
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,t_s,h_s,wall_s,lateness_s,step_wall_s,dostep_a_s,dostep_b_s"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 50);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], k as f64);
        // t = k ms on the nanosecond grid, h = 1 ms.
        assert_eq!(r[1].to_bits(), (k as f64 * 1e6 / 1e9).to_bits(), "step {k}");
        assert_eq!(r[2], 1e-3);
        assert!(r[3] >= 0.0 && r[5] >= 0.0);
    }
    for (r, t) in rows.iter().zip(telemetry.steps()) {
        let kept = [
            t.step as f64,
            t.t,
            t.h_ticks as f64 * NS,
            t.wall,
            t.lateness,
            t.step_wall,
            t.do_step[0],
            t.do_step[1],
        ];
        assert_eq!(
            r.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            kept.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }
}

/// A telemetry file that cannot be made is the telemetry's error, not the run's.
#[test]
fn a_telemetry_file_that_cannot_be_made_does_not_stop_the_run() {
    let mut system = pair(
        Box::new(sleeper("a", |_| Duration::ZERO)),
        Box::new(sleeper("b", |_| Duration::ZERO)),
    );
    let grid = TimeGrid::new(0.0, 0.01, 1e-3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // A file where the folder should be.
    std::fs::write(dir.path().join("out"), "").unwrap();
    let path = dir.path().join("out").join("run.telemetry.csv");
    let mut telemetry = Telemetry::new(&system, 100).to_file(&path);
    let s = run(&mut system, &grid, &mut FreeRunning, &mut telemetry).unwrap();
    assert_eq!((s.steps, telemetry.len()), (10, 10));
    assert!(telemetry.write_file().is_err());
    assert_eq!(telemetry.written(), None);
    let e = telemetry.error().unwrap();
    assert!(e.contains("run.telemetry.csv"), "{e}");
}

/// The steps of a measured-interval run and the pacer that took them.
struct MeasuredRun {
    summary: RunSummary,
    telemetry: Telemetry,
    pacer: Measured,
    grid: TimeGrid,
}

/// Slow-down 2 and a 1 ms step (a 2 ms period) on a mock clock; the first slave's
/// n-th step takes `work(n)`.
fn measured_run(max_step: f64, work: impl Fn(u64) -> Duration + Send + 'static) -> MeasuredRun {
    let clock = MockClock::new();
    let mut system = pair(
        Box::new(worker("rig", &clock, work)),
        Box::new(worker("model", &clock, |_| Duration::ZERO)),
    );
    let grid = TimeGrid::new(0.0, 0.1, 1e-3).unwrap();
    let mut telemetry = Telemetry::for_run(&system, &grid);
    let mut pacer =
        Measured::new(1e-3, max_step, 2.0, Duration::from_micros(200)).with_clock(Box::new(clock));
    let summary = run(&mut system, &grid, &mut pacer, &mut telemetry).unwrap();
    println!("{}", summary.report());
    MeasuredRun {
        summary,
        telemetry,
        pacer,
        grid,
    }
}

/// Exchanges that take 0, 3 or 7 ms against a 2 ms period (slow-down 2, step 1 ms),
/// on a mock clock: the interval before each step is the period or the exchange
/// before it, whichever is longer; each step is that interval over the slow-down
/// (within one tick: rounding against the run's start, so it never adds up); the
/// steps sum exactly to stop - start in ticks, the last one shortened to land on it;
/// simulated time at each step's start is wall time / slow-down plus
/// step - interval/slow-down (the step that follows an exchange catches up).
#[test]
fn measured_steps_are_the_wall_intervals_over_the_slowdown_and_land_on_stop() {
    let work_ms = |n: u64| match n % 10 {
        3 => 3,
        7 => 7,
        _ => 0,
    };
    let r = measured_run(0.05, move |n| Duration::from_millis(work_ms(n)));
    let (t, grid) = (&r.telemetry, &r.grid);
    let n = t.len();
    assert_eq!(r.summary.steps, n as u64);
    let total: i64 = t.steps().map(|s| s.h_ticks).sum();
    assert_eq!(
        total,
        grid.steps as i64 * grid.step_ticks,
        "exactly stop - start"
    );
    let last = t.step(n - 1);
    assert_eq!(
        last.from_ticks + last.h_ticks,
        100_000_000,
        "the last step ends on stop"
    );
    for s in t.steps() {
        assert_eq!(s.t, grid.at_ticks(s.from_ticks));
    }
    assert_eq!(
        t.step(0).h_ticks,
        grid.step_ticks,
        "the first step is nominal"
    );
    let intervals = r.pacer.intervals();
    assert_eq!(intervals.len(), n - 1);
    for k in 1..n - 1 {
        let expected = 2_000_000.max(work_ms(k as u64 - 1) * 1_000_000);
        assert_eq!(intervals[k - 1], expected, "the interval before step {k}");
        let h = t.step(k).h_ticks;
        assert!(
            (h - expected as i64 / 2).abs() <= 1,
            "step {k}: h = {h} ns, interval / 2 = {} ns",
            expected / 2
        );
    }
    // Step 0 is 1 ms; step k (k >= 1) is max(2 ms, work(k - 1)) / 2: 1, 1, 1, 1.5,
    // 1, 1, 1, 3.5, 1, 1 ms per 10 steps. Counted here from that rule alone, until
    // 100 ms is reached (the last step shortened): 79 steps, not the nominal 100.
    let mut expected_steps = 1;
    let mut sim_us = 1000;
    while sim_us < 100_000 {
        sim_us += 2000.max(work_ms(expected_steps - 1) * 1000) / 2;
        expected_steps += 1;
    }
    assert_eq!(expected_steps, 79);
    assert_eq!(
        n as u64, expected_steps,
        "the long exchanges made longer steps"
    );
    for s in t.steps() {
        let (sim, wall) = (s.t, s.wall / 2.0);
        let lead = match s.step {
            0 => 0.0,
            k => grid.step_seconds() - intervals[k as usize - 1] as f64 * NS / 2.0,
        };
        assert!(
            (sim - wall - lead).abs() < 2e-9,
            "step {}: t = {sim}, wall / 2 = {wall}, step - h = {lead}",
            s.step
        );
    }
    let p = r.summary.pacing.as_ref().unwrap();
    let m = p.measured.as_ref().unwrap();
    assert_eq!(m.overruns, 0);
    assert!(
        (m.sim_per_wall * 2.0 - 1.0).abs() < 0.04,
        "sim/wall {}",
        m.sim_per_wall
    );
    assert_eq!((m.interval.max, m.interval.p50), (7e-3, 2e-3), "{m:?}");
    assert!(p.report().contains("measured intervals"), "{}", p.report());
}

/// An exchange of 26 ms is 13 ms of simulated time at slow-down 2, more than
/// max_step = 10 ms: that step is cut to 10 ms and counted as an overrun, simulated
/// time stays 3 ms behind wall time / slow-down from then on, and the steps still
/// sum exactly to the run.
#[test]
fn a_step_longer_than_max_step_is_capped_and_counted() {
    let r = measured_run(10e-3, |n| {
        if n == 20 {
            Duration::from_millis(26)
        } else {
            Duration::ZERO
        }
    });
    let t = &r.telemetry;
    let max_ticks = 10_000_000;
    let capped: Vec<usize> = (0..t.len())
        .filter(|&k| t.step(k).h_ticks == max_ticks)
        .collect();
    let m = r.summary.pacing.as_ref().unwrap().measured.clone().unwrap();
    assert_eq!(capped, [21], "the step after the 26 ms exchange, only");
    assert_eq!(m.overruns, 1);
    // One capped step of the run's: within the default 1 % only if it has 100 steps.
    let v = r.summary.pacing.as_ref().unwrap().verdict();
    assert_eq!(v.late, 1);
    assert_eq!(v.kept, v.steps >= 100, "{v}");
    let total: i64 = t.steps().map(|s| s.h_ticks).sum();
    assert_eq!(total, r.grid.steps as i64 * r.grid.step_ticks);
    // After it, the lag is what was cut: interval / 2 - max_step = 13 - 10 ms.
    assert_eq!(r.pacer.intervals()[20], 26_000_000);
    let cut = 3e-3;
    for k in 22..t.len() - 1 {
        let s = t.step(k);
        let lead = r.grid.step_seconds() - r.pacer.intervals()[k - 1] as f64 * NS / 2.0;
        let lag = s.wall / 2.0 - s.t + lead;
        assert!((lag - cut).abs() < 2e-9, "step {k}: lag {lag}, cut {cut}");
    }
    assert!(
        m.sim_per_wall * 2.0 < 0.99,
        "fell behind real time: {}",
        m.sim_per_wall
    );
}

/// `time_scale` with measured intervals: the wrapper scales every variable step, so
/// the rig's own steps sum to scale x (stop - start).
#[test]
fn a_time_scaled_instance_takes_the_measured_steps_scaled() {
    let clock = MockClock::new();
    let rig_clock = clock.clone();
    let received = Arc::new(AtomicU64::new(0));
    let sum = received.clone();
    let rig = MockSlave::new(
        "rig",
        1,
        1,
        vec![0.0],
        move |_, _, _t, h| {
            // h in rig time, as whole ns of rig time.
            sum.fetch_add((h * 1e9).round() as u64, Ordering::Relaxed);
            rig_clock.advance(Duration::from_micros(if h > 0.021 { 0 } else { 2500 }));
            StepOutcome::Complete
        },
        |x, _u, y| y[0] = x[0],
    );
    let rig = TimeScaled::new(Box::new(rig), 20.0).unwrap();
    let mut system = pair(
        Box::new(rig),
        Box::new(worker("model", &clock, |_| Duration::ZERO)),
    );
    let grid = TimeGrid::new(0.0, 0.05, 1e-3).unwrap();
    let mut telemetry = Telemetry::for_run(&system, &grid);
    let mut pacer =
        Measured::new(1e-3, 10e-3, 1.0, Duration::from_micros(200)).with_clock(Box::new(clock));
    run(&mut system, &grid, &mut pacer, &mut telemetry).unwrap();
    assert!(
        telemetry.steps().any(|s| s.h_ticks > 2_000_000),
        "variable steps"
    );
    let rig_time = received.load(Ordering::Relaxed) as f64 * NS;
    // 20 x 0.05 s; each scaled step rounds to whole ns of rig time.
    assert!(
        (rig_time - 1.0).abs() < telemetry.len() as f64 * NS,
        "{rig_time}"
    );
}

/// The calling thread's nice value (field 19 of /proc/thread-self/stat).
fn nice() -> i32 {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
    // The fields after the command name (in parentheses, which may hold spaces):
    // the state is field 3, the nice value field 19.
    let after = &stat[stat.rfind(')').unwrap() + 1..];
    after.split_whitespace().nth(16).unwrap().parse().unwrap()
}

/// A paced run (on the grid or on measured intervals) pins its thread and asks for
/// SCHED_FIFO, and gives both back when it ends, its nice value too: a thread left
/// real-time and pinned would hand both to every process it starts afterwards (a
/// companion, the next run of a sweep), and a busy-waiting real-time thread
/// starves a child pinned to its CPU; one given back at nice 19 (what the
/// `thread_priority` crate makes of a normal policy's priority 0) hands that to its
/// children, which a busy machine then starves.
#[test]
fn a_paced_run_gives_its_thread_back_its_scheduling_and_affinity() {
    use thread_priority::unix::{thread_native_id, thread_schedule_policy_param};
    let before_policy = thread_schedule_policy_param(thread_native_id()).unwrap();
    let before_cpus = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).unwrap();
    let before_nice = nice();
    let grid = TimeGrid::new(0.0, 0.01, 1e-3).unwrap();
    let cpus = |s: &nix::sched::CpuSet| {
        (0..nix::sched::CpuSet::count())
            .filter(|&i| s.is_set(i).unwrap_or(false))
            .collect::<Vec<_>>()
    };
    let paced = Paced::new(
        1e-3,
        1.0,
        Duration::from_micros(200),
        MissedDeadline::Warn,
        Duration::ZERO,
    )
    .with_os_scheduling(true, true);
    let measured =
        Measured::new(1e-3, 10e-3, 1.0, Duration::from_micros(200)).with_os_scheduling(true, true);
    let pacers: [(&str, Box<dyn Pacer>); 2] =
        [("paced", Box::new(paced)), ("measured", Box::new(measured))];
    for (name, mut pacer) in pacers {
        let mut system = pair(
            Box::new(sleeper("a", |_| Duration::ZERO)),
            Box::new(sleeper("b", |_| Duration::ZERO)),
        );
        let mut telemetry = Telemetry::for_run(&system, &grid);
        let summary = run(&mut system, &grid, pacer.as_mut(), &mut telemetry).unwrap();
        let granted = summary.pacing.unwrap().scheduling;
        eprintln!("{name}: granted during the run: {granted}");
        let after_policy = thread_schedule_policy_param(thread_native_id()).unwrap();
        let after_cpus = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).unwrap();
        assert_eq!(
            after_policy.0, before_policy.0,
            "{name}: the scheduling class is back"
        );
        assert_eq!(
            after_policy.1.sched_priority, before_policy.1.sched_priority,
            "{name}: the priority is back"
        );
        assert_eq!(
            cpus(&after_cpus),
            cpus(&before_cpus),
            "{name}: the CPU affinity is back"
        );
        assert_eq!(nice(), before_nice, "{name}: the nice value is back");
    }
}

/// Step 0 is the warm-up (a hardware adapter's handshake, an emulator building its
/// rig): when it takes 20 ms of a 1 ms period, the deadlines count from its end, so
/// the later steps are on time instead of all late and run back to back; in
/// measured-interval mode the next step is one period long, not the 20 ms the
/// handshake took.
#[test]
fn a_slow_first_step_is_a_warm_up_not_a_run_of_missed_deadlines() {
    let slow_start = |n: u64| {
        if n == 0 {
            Duration::from_millis(20)
        } else {
            Duration::ZERO
        }
    };
    let grid = TimeGrid::new(0.0, 0.05, 1e-3).unwrap();
    let clock = MockClock::new();
    let mut system = pair(
        Box::new(worker("adapter", &clock, slow_start)),
        Box::new(worker("model", &clock, |_| Duration::ZERO)),
    );
    let mut telemetry = Telemetry::for_run(&system, &grid);
    let mut pacer = Paced::new(
        1e-3,
        1.0,
        Duration::from_micros(200),
        MissedDeadline::Warn,
        Duration::from_micros(500),
    )
    .with_clock(Box::new(clock));
    let s = run(&mut system, &grid, &mut pacer, &mut telemetry).unwrap();
    let p = s.pacing.unwrap();
    let walls: Vec<f64> = telemetry.steps().map(|r| r.wall).collect();
    assert_eq!(p.missed, 0, "no deadline missed after the warm-up");
    // Step n (n >= 1) starts (n - 1) periods after step 0 ended (20 ms).
    for (n, wall) in walls.iter().enumerate().skip(1) {
        let due = 0.020 + (n - 1) as f64 * 1e-3;
        assert!(
            (wall - due).abs() < 1e-12,
            "step {n} at {wall} s, due {due} s"
        );
    }
    assert!(telemetry.steps().all(|r| r.lateness == 0.0));

    let clock = MockClock::new();
    let mut system = pair(
        Box::new(worker("adapter", &clock, slow_start)),
        Box::new(worker("model", &clock, |_| Duration::ZERO)),
    );
    let mut telemetry = Telemetry::for_run(&system, &grid);
    let mut pacer =
        Measured::new(1e-3, 10e-3, 1.0, Duration::from_micros(200)).with_clock(Box::new(clock));
    let s = run(&mut system, &grid, &mut pacer, &mut telemetry).unwrap();
    let m = s.pacing.unwrap().measured.unwrap();
    assert_eq!(
        telemetry.step(1).h_ticks,
        grid.step_ticks,
        "step 1 is one period: the handshake did not become simulated time"
    );
    assert_eq!(m.overruns, 0);
}

/// Deadlines missed on the mock clock: steps of 1.5 ms against a 1 ms period are
/// each late by half a period more than the last under "warn" (all counted), drop
/// whole periods from the schedule under "skip" (the run then keeps the phase of
/// the original grid), and stop the run under "abort", naming the step.
#[test]
fn missed_deadlines_follow_the_policy() {
    let grid = TimeGrid::new(0.0, 0.01, 1e-3).unwrap();
    let go = |policy| {
        let clock = MockClock::new();
        let mut system = pair(
            Box::new(worker("slow", &clock, |_| Duration::from_micros(1500))),
            Box::new(worker("model", &clock, |_| Duration::ZERO)),
        );
        let mut telemetry = Telemetry::for_run(&system, &grid);
        let mut pacer = Paced::new(
            1e-3,
            1.0,
            Duration::ZERO,
            policy,
            Duration::from_micros(100),
        )
        .with_clock(Box::new(clock));
        let r = run(&mut system, &grid, &mut pacer, &mut telemetry);
        (r, telemetry)
    };
    let (r, t) = go(MissedDeadline::Warn);
    let p = r.unwrap().pacing.unwrap();
    // Step 0's overrun is the warm-up; from step 2 on each is 0.5 ms later.
    assert_eq!(p.missed, 8, "steps 2..9 late");
    // The verdict: 8 of 10 steps late is beyond the default 1 %, and within 80 %.
    let v = p.verdict();
    assert_eq!((v.kept, v.late, v.steps), (false, 8, 10));
    assert!(
        v.to_string()
            .starts_with("real time NOT kept: 8 of 10 steps late (80.00 %, limit 1 %)"),
        "{v}"
    );
    let lenient = realtime::PacingSummary {
        max_missed: 0.8,
        ..p.clone()
    };
    assert!(lenient.verdict().kept, "8 of 10 within 80 %");
    assert!(
        p.report().contains("verdict: real time NOT kept"),
        "{}",
        p.report()
    );
    for (n, s) in t.steps().enumerate().skip(1) {
        let late = (n - 1) as f64 * 0.5e-3;
        assert!(
            (s.lateness - late).abs() < 1e-12,
            "step {n}: {} s late",
            s.lateness
        );
    }
    // Skip: step 2 is 0.5 ms late and drops one period, so step 3's deadline is
    // 4.5 ms, when step 2 ends (1.5 ms after it started at 3 ms): on time. Every
    // other step misses and skips one period: steps 2, 4, 6 and 8.
    let (r, t) = go(MissedDeadline::Skip);
    let p = r.unwrap().pacing.unwrap();
    assert_eq!((p.missed, p.skipped), (4, 4), "one period skipped per miss");
    for (n, s) in t.steps().enumerate().skip(1) {
        let late = if n >= 2 && n % 2 == 0 { 0.5e-3 } else { 0.0 };
        assert!(
            (s.lateness - late).abs() < 1e-12,
            "step {n}: {} s late",
            s.lateness
        );
        let start = 1.5e-3 * n as f64;
        assert!((s.wall - start).abs() < 1e-12, "step {n} at {} s", s.wall);
    }
    let (r, _) = go(MissedDeadline::Abort);
    let e = r.unwrap_err().error.to_string();
    assert!(
        e.contains("step 2 started 500.0 us after its deadline"),
        "{e}"
    );
}
