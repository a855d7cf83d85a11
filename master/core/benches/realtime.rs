//! Paced execution at 1 kHz (`cargo bench -p cosim --bench realtime`; `REALTIME_SECONDS`
//! sets the length, default 60 s, the target's length): a two-slave mock system
//! stepped against absolute deadlines with the default 200 us busy-wait; the deadlines
//! missed (tolerance 100 us) and the lateness percentiles. Baseline in the same
//! run: a bare loop of `thread::sleep` to the same absolute deadlines without
//! busy-waiting (what the OS's sleep alone gives). See docs/benchmarks.md.

use std::time::{Duration, Instant};

use cosim_core::algorithm::{self, Jacobi, Parallel};
use cosim_core::execution;
use cosim_core::mock::MockSlave;
use cosim_core::realtime::{MissedDeadline, Paced, Percentiles};
use cosim_core::slave::{Slave, StepOutcome};
use cosim_core::system::System;
use cosim_core::time::TimeGrid;

/// The machine's CPU time stolen by the hypervisor so far (s), from /proc/stat
/// (`steal`, the 8th number of the `cpu` line, in USER_HZ = 100 ticks per second):
/// time a virtual CPU was ready but not running, which no scheduling class inside
/// the machine prevents.
fn steal_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let cpu = stat.lines().next()?;
    let steal: f64 = cpu.split_whitespace().nth(8)?.parse().ok()?;
    Some(steal / 100.0)
}

fn main() {
    let seconds: f64 = std::env::var("REALTIME_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let h = 1e-3;
    // Baseline: sleep to absolute deadlines, no busy-wait.
    let n = (seconds * 1000.0 / 10.0).max(100.0) as u64; // a tenth of the length
    let t0 = Instant::now();
    let mut base: Vec<f64> = Vec::with_capacity(n as usize);
    for k in 1..=n {
        let deadline = t0 + Duration::from_secs_f64(k as f64 * h);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        base.push((Instant::now() - deadline).as_secs_f64());
    }
    let base_missed = base.iter().filter(|&&l| l > 100e-6).count();
    let b = Percentiles::of(&mut base);

    let lag = |name: &str| {
        MockSlave::new(
            name,
            1,
            1,
            vec![1.0],
            |x, u, _t, h| {
                x[0] += (u[0] - x[0]) * h;
                StepOutcome::Complete
            },
            |x, _u, y| y[0] = x[0],
        )
    };
    let slaves: Vec<Box<dyn Slave>> = vec![Box::new(lag("a")), Box::new(lag("b"))];
    let mut system = System::new(slaves, &[], Vec::new(), &[]);
    let grid = TimeGrid::new(0.0, seconds, h).unwrap();
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    // Pinning and SCHED_FIFO as a paced experiment asks for (REALTIME_OS=0: without).
    let os = std::env::var("REALTIME_OS")
        .map(|v| v != "0")
        .unwrap_or(true);
    let mut pacer = Paced::new(
        h,
        1.0,
        Duration::from_micros(200),
        MissedDeadline::Warn,
        Duration::from_micros(100),
    )
    .with_os_scheduling(os, os);
    let started = Instant::now();
    let steal_before = steal_seconds();
    let s = execution::run_paced(
        &mut system,
        &mut Jacobi::new(Parallel::Never),
        &grid,
        &[],
        &mut [],
        1,
        &mut pacer,
    )
    .unwrap();
    let p = s.pacing.unwrap();
    let stolen = steal_before.zip(steal_seconds()).map(|(a, b)| b - a);
    let us = |q: &Percentiles| {
        format!(
            "p50 {:7.1}  p99 {:7.1}  p99.9 {:7.1}  max {:8.1} us",
            q.p50 * 1e6,
            q.p99 * 1e6,
            q.p999 * 1e6,
            q.max * 1e6
        )
    };
    println!(
        "paced execution at 1 kHz for {seconds} s ({} steps, wall {:.2} s)",
        s.steps,
        started.elapsed().as_secs_f64()
    );
    println!(
        "  baseline, sleep only ({n} periods): lateness {}; late > 100 us: {base_missed}",
        us(&b)
    );
    println!(
        "  paced (200 us busy-wait):          lateness {}; missed (> 100 us): {}",
        us(&p.lateness),
        p.missed
    );
    println!("  step wall time: {}", us(&p.step_wall));
    println!("  scheduling: {}", p.scheduling);
    if let Some(stolen) = stolen {
        println!(
            "  CPU time stolen by the hypervisor during the paced run (both vCPUs): {:.3} s",
            stolen
        );
    }
    println!(
        "  ratio of p99 lateness, paced / baseline: {:.3}",
        p.lateness.p99 / b.p99.max(1e-9)
    );
    println!(
        "aim: zero missed deadlines at 1 kHz over a minute: {}",
        if p.missed == 0 { "met" } else { "not met" }
    );
}
