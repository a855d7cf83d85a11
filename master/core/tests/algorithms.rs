//! Algorithms against mock slaves with known exact solutions.

use cosim_core::algorithm::{
    self, Adaptive, Algorithm, GaussSeidel, Iterative, Jacobi, Parallel, RunError,
};
use cosim_core::execution::{self, RunSummary};
use cosim_core::mock::MockSlave;
use cosim_core::observer::{Column, CsvWriter, MemoryRecorder, Observer};
use cosim_core::slave::{Slave, StepOutcome};
use cosim_core::system::{Connection, Port, PortType, Probe, Source, System};
use cosim_core::time::TimeGrid;

const A1: f64 = 1.0;
const A2: f64 = 2.0;
const K1: f64 = 0.8;
const K2: f64 = 0.5;

/// `x' = -a x + k u`, `y = x`, integrated exactly for a held input.
fn lag(name: &str, a: f64, k: f64, x0: f64) -> MockSlave {
    MockSlave::new(
        name,
        1,
        1,
        vec![x0],
        move |x, u, _t, h| {
            let target = k * u[0] / a;
            x[0] = target + (x[0] - target) * (-a * h).exp();
            StepOutcome::Complete
        },
        |x, _u, y| y[0] = x[0],
    )
}

fn coupled_system(parallel_safe: bool) -> System {
    let _ = parallel_safe;
    let slaves: Vec<Box<dyn Slave>> = vec![
        Box::new(lag("one", A1, K1, 1.0)),
        Box::new(lag("two", A2, K2, 0.0)),
    ];
    let y = MockSlave::output(1, 0);
    let u = MockSlave::input(0);
    let connections = [
        Connection {
            from: Port { slave: 1, vr: y },
            to: Port { slave: 0, vr: u },
            kind: PortType::Real,
            gain: 1.0,
            offset: 0.0,
        },
        Connection {
            from: Port { slave: 0, vr: y },
            to: Port { slave: 1, vr: u },
            kind: PortType::Real,
            gain: 1.0,
            offset: 0.0,
        },
    ];
    let probes = [
        Probe {
            port: Port { slave: 0, vr: y },
            kind: PortType::Real,
        },
        Probe {
            port: Port { slave: 1, vr: y },
            kind: PortType::Real,
        },
    ];
    System::new(slaves, &connections, Vec::new(), &probes)
}

/// The monolithic solution `x(t) = exp(A t) x0` of the coupled pair (2x2 closed form).
fn exact(t: f64) -> [f64; 2] {
    let (a, b, c, d) = (-A1, K1, K2, -A2);
    let tr = a + d;
    let det = a * d - b * c;
    let disc = (tr * tr / 4.0 - det).sqrt();
    let (l1, l2) = (tr / 2.0 + disc, tr / 2.0 - disc);
    let (e1, e2) = ((l1 * t).exp(), (l2 * t).exp());
    // exp(At) = (e1 (A - l2 I) - e2 (A - l1 I)) / (l1 - l2), applied to x0 = (1, 0).
    let m11 = (e1 * (a - l2) - e2 * (a - l1)) / (l1 - l2);
    let m21 = (e1 * c - e2 * c) / (l1 - l2);
    [m11, m21]
}

fn columns() -> Vec<Column> {
    vec![Column::new("one.y", None), Column::new("two.y", None)]
}

fn simulate(algorithm: &mut dyn Algorithm, step: f64) -> (MemoryRecorder, RunSummary) {
    let mut system = coupled_system(true);
    let grid = TimeGrid::new(0.0, 2.0, step).unwrap();
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let mut rec = MemoryRecorder::new();
    let summary = execution::run(
        &mut system,
        algorithm,
        &grid,
        &columns(),
        &mut [&mut rec],
        1,
    )
    .unwrap();
    (rec, summary)
}

fn max_error(rec: &MemoryRecorder) -> f64 {
    rec.times
        .iter()
        .zip(&rec.rows)
        .map(|(&t, r)| {
            let e = exact(t);
            (r[0] - e[0]).abs().max((r[1] - e[1]).abs())
        })
        .fold(0.0, f64::max)
}

fn observed_order(make: impl Fn() -> Box<dyn Algorithm>, h: f64) -> (f64, f64) {
    let e1 = max_error(&simulate(make().as_mut(), h).0);
    let e2 = max_error(&simulate(make().as_mut(), h / 2.0).0);
    let e3 = max_error(&simulate(make().as_mut(), h / 4.0).0);
    let p = ((e1 / e2).log2() + (e2 / e3).log2()) / 2.0;
    (p, e3)
}

#[test]
fn jacobi_converges_at_first_order() {
    let (p, e) = observed_order(|| Box::new(Jacobi::new(Parallel::Never)), 0.02);
    assert!((p - 1.0).abs() < 0.1, "observed order {p}");
    assert!(e < 5e-3, "error {e}");
}

#[test]
fn jacobi_in_threads_gives_identical_results() {
    let (seq, _) = simulate(&mut Jacobi::new(Parallel::Never), 0.01);
    let (par, _) = simulate(&mut Jacobi::new(Parallel::Always), 0.01);
    assert_eq!(seq.rows, par.rows);
}

#[test]
fn gauss_seidel_converges_at_first_order() {
    let (p, e) = observed_order(|| Box::new(GaussSeidel::new(vec![])), 0.02);
    assert!((p - 1.0).abs() < 0.15, "observed order {p}");
    assert!(e < 5e-3, "error {e}");
}

#[test]
fn iterative_coupling_matches_the_monolithic_solution_at_second_order() {
    let (p, e) = observed_order(|| Box::new(Iterative::new(1e-12, 50)), 0.04);
    assert!((p - 2.0).abs() < 0.15, "observed order {p}");
    assert!(e < 2e-5, "error {e}");
    let (_, e_j) = observed_order(|| Box::new(Jacobi::new(Parallel::Never)), 0.04);
    assert!(e < e_j / 50.0, "iterative {e} vs jacobi {e_j}");
}

#[test]
fn adaptive_step_doubling_keeps_the_error_under_its_tolerance() {
    let mut previous: Option<f64> = None;
    for tol in [1e-3, 1e-4, 1e-5] {
        let mut a = Adaptive::new(tol, 1e-6, 0.5);
        // A coarse communication grid: the algorithm picks its own internal steps.
        let (rec, _) = simulate(&mut a, 0.5);
        assert!(a.rejected > 0, "the first, too large step was rejected");
        let e = max_error(&rec);
        // Every accepted step has a local error estimate below tol (1 + |y|) <= 2 tol,
        // so on this contractive system the global error is below their sum.
        assert!(
            e < 2.0 * tol * a.accepted as f64,
            "tol {tol}: global error {e} over {} steps",
            a.accepted
        );
        if let Some(e_prev) = previous {
            // Local error ~ h^2 with steps ~ sqrt(tol): the global error falls
            // with sqrt(tol), about 3x per decade.
            assert!(
                e < e_prev / 2.0,
                "error {e} vs {e_prev} at a tolerance ten times larger"
            );
        }
        previous = Some(e);
    }
}

/// With the step pinned (min = max) and any error accepted, each adaptive step is
/// two Jacobi half steps from the rolled-back state: bit for bit a Jacobi run at
/// half the step. This catches a rollback that forgets the exchanged values.
#[test]
fn adaptive_retries_start_from_the_rolled_back_values() {
    let (jacobi, _) = simulate(&mut Jacobi::new(Parallel::Never), 0.05);
    let mut a = Adaptive::new(1e9, 0.1, 0.1);
    let (adaptive, _) = simulate(&mut a, 0.1);
    assert_eq!(a.rejected, 0);
    for (k, row) in adaptive.rows.iter().enumerate() {
        assert_eq!(row, &jacobi.rows[2 * k], "t = {}", adaptive.times[k]);
    }
}

#[test]
fn the_grid_does_not_drift() {
    let (rec, summary) = simulate(&mut Jacobi::new(Parallel::Never), 1e-3);
    assert_eq!(summary.steps, 2000);
    assert_eq!(*rec.times.last().unwrap(), 2.0);
    assert_eq!(rec.times[1000], 1.0);
}

#[test]
fn initialization_iterates_an_algebraic_loop_to_its_fixed_point() {
    // y = 0.5 u + 1 on both sides, each input the other's output: y = 2.
    let feedthrough = |name: &str| {
        MockSlave::new(
            name,
            1,
            1,
            vec![],
            |_, _, _, _| StepOutcome::Complete,
            |_, u, y| y[0] = 0.5 * u[0] + 1.0,
        )
    };
    let y = MockSlave::output(1, 0);
    let u = MockSlave::input(0);
    let connections = [
        Connection {
            from: Port { slave: 1, vr: y },
            to: Port { slave: 0, vr: u },
            kind: PortType::Real,
            gain: 1.0,
            offset: 0.0,
        },
        Connection {
            from: Port { slave: 0, vr: y },
            to: Port { slave: 1, vr: u },
            kind: PortType::Real,
            gain: 1.0,
            offset: 0.0,
        },
    ];
    let probes = [Probe {
        port: Port { slave: 0, vr: y },
        kind: PortType::Real,
    }];
    let mut system = System::new(
        vec![Box::new(feedthrough("a")), Box::new(feedthrough("b"))],
        &connections,
        vec![],
        &probes,
    );
    let grid = TimeGrid::new(0.0, 1.0, 0.1).unwrap();
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let mut row = vec![];
    system.sample(&mut row).unwrap();
    assert!((row[0] - 2.0).abs() < 1e-9, "{}", row[0]);
}

#[test]
fn gauss_seidel_orders_by_the_connection_graph() {
    // c reads b, b reads a; declared as [c, b, a].
    let y = MockSlave::output(1, 0);
    let u = MockSlave::input(0);
    let slaves: Vec<Box<dyn Slave>> = vec![
        Box::new(lag("c", 1.0, 1.0, 0.0)),
        Box::new(lag("b", 1.0, 1.0, 0.0)),
        Box::new(lag("a", 1.0, 1.0, 1.0)),
    ];
    let conn = |from, to| Connection {
        from: Port { slave: from, vr: y },
        to: Port { slave: to, vr: u },
        kind: PortType::Real,
        gain: 1.0,
        offset: 0.0,
    };
    let mut system = System::new(slaves, &[conn(2, 1), conn(1, 0)], vec![], &[]);
    let mut gs = GaussSeidel::new(vec![]);
    gs.prepare(&mut system).unwrap();
    assert_eq!(gs.order(), [2, 1, 0]);
}

fn failing_system() -> System {
    let mut bad = lag("bad", 1.0, 1.0, 0.0);
    bad.fail_at = Some(0.5);
    let y = MockSlave::output(1, 0);
    let sources = vec![Source {
        to: Port { slave: 0, vr: 0 },
        kind: PortType::Real,
        texts: None,
        signal: Box::new(|t| if t >= 0.1 { 1.0 } else { 0.0 }),
    }];
    System::new(
        vec![Box::new(bad)],
        &[],
        sources,
        &[Probe {
            port: Port { slave: 0, vr: y },
            kind: PortType::Real,
        }],
    )
}

#[test]
fn an_error_mid_run_stops_it_naming_instance_function_and_time_and_keeps_results() {
    let mut system = failing_system();
    let grid = TimeGrid::new(0.0, 1.0, 0.1).unwrap();
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out/results.csv");
    let mut csv = CsvWriter::create(&path).unwrap();
    let mut mem = MemoryRecorder::new();
    let cols = [Column::new("bad.y", Some("m".into()))];
    let mut observers: [&mut dyn Observer; 2] = [&mut csv, &mut mem];
    let failure = execution::run(
        &mut system,
        &mut Jacobi::new(Parallel::Never),
        &grid,
        &cols,
        &mut observers,
        1,
    )
    .unwrap_err();
    let msg = failure.to_string();
    assert!(
        msg.contains("instance 'bad'") && msg.contains("fmi2DoStep") && msg.contains("t = 0.5"),
        "{msg}"
    );
    assert!(msg.contains("fmi2Error"), "{msg}");
    assert_eq!(failure.summary.steps, 5);
    assert!(mem.finished);
    assert_eq!(mem.times.len(), 6, "initial row plus five steps");
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "time [s],bad.y [m]");
    assert_eq!(lines.len(), 7);
    assert!(text.ends_with('\n'));
    assert!(lines[6].starts_with("0.5,"), "{}", lines[6]);
    // The source switched on at 0.1: y rises after it.
    assert!(mem.rows[4][0] > 0.0 && mem.rows[1][0] == 0.0);
}

/// A slave with a time event at 0.33 s: a step crossing it is discarded at the event.
fn event_slave() -> MockSlave {
    let event = 0.33;
    MockSlave::new(
        "events",
        0,
        1,
        vec![0.0, 0.0],
        move |x, _, t, h| {
            if t < event - 1e-12 && t + h > event + 1e-12 {
                x[0] += event - t;
                return StepOutcome::Discarded {
                    reached: event,
                    terminate: false,
                };
            }
            x[0] += h; // integrates 1
            if (t + h - event).abs() < 1e-9 {
                x[1] = 1.0; // event handled exactly at its time
            }
            StepOutcome::Complete
        },
        |x, _, y| y[0] = x[0],
    )
}

#[test]
fn a_discard_stops_fixed_step_algorithms_and_adaptive_steps_to_the_event() {
    let grid = TimeGrid::new(0.0, 1.0, 0.1).unwrap();
    let probe = [Probe {
        port: Port { slave: 0, vr: 0 },
        kind: PortType::Real,
    }];
    let mut system = System::new(vec![Box::new(event_slave())], &[], vec![], &probe);
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let mut rec = MemoryRecorder::new();
    let err = execution::run(
        &mut system,
        &mut Jacobi::new(Parallel::Never),
        &grid,
        &[],
        &mut [&mut rec],
        1,
    )
    .unwrap_err();
    match &err.error {
        RunError::Discarded {
            instance,
            time,
            reached,
            hint,
        } => {
            assert_eq!(instance, "events");
            assert!((time - 0.3).abs() < 1e-12 && (reached - 0.33).abs() < 1e-12);
            assert!(hint.contains("adaptive"));
        }
        other => panic!("{other}"),
    }

    let mut system = System::new(vec![Box::new(event_slave())], &[], vec![], &probe);
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let mut rec = MemoryRecorder::new();
    let mut adaptive = Adaptive::new(1e-6, 1e-9, 0.1);
    execution::run(&mut system, &mut adaptive, &grid, &[], &mut [&mut rec], 1).unwrap();
    assert!(adaptive.rejected >= 1, "the discarded step was retried");
    let last = rec.rows.last().unwrap()[0];
    assert!((last - 1.0).abs() < 1e-9, "integrated to t = 1: {last}");
}

#[test]
fn rollback_algorithms_need_fmu_state() {
    let mut s = lag("stateless", 1.0, 1.0, 0.0);
    s.can_save = false;
    let mut system = System::new(vec![Box::new(s)], &[], vec![], &[]);
    let err = Iterative::new(1e-9, 10)
        .prepare(&mut system)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("'stateless'")
            && err.contains("canGetAndSetFMUstate")
            && err.contains("jacobi"),
        "{err}"
    );
}

#[test]
fn iterative_reports_non_convergence() {
    // A strongly coupled pair with few iterations allowed.
    let slaves: Vec<Box<dyn Slave>> = vec![
        Box::new(lag("p", 1.0, 30.0, 1.0)),
        Box::new(lag("q", 1.0, -30.0, 0.0)),
    ];
    let y = MockSlave::output(1, 0);
    let u = MockSlave::input(0);
    let c = |f, t| Connection {
        from: Port { slave: f, vr: y },
        to: Port { slave: t, vr: u },
        kind: PortType::Real,
        gain: 1.0,
        offset: 0.0,
    };
    let mut system = System::new(slaves, &[c(1, 0), c(0, 1)], vec![], &[]);
    let grid = TimeGrid::new(0.0, 1.0, 0.5).unwrap();
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let err = execution::run(
        &mut system,
        &mut Iterative::new(1e-12, 3),
        &grid,
        &[],
        &mut [],
        1,
    )
    .unwrap_err();
    assert!(
        matches!(err.error, RunError::NotConverged { iterations: 3, .. }),
        "{}",
        err.error
    );
}

fn simulate_multirate(multiples: [u64; 2], step: f64) -> MemoryRecorder {
    let mut system = coupled_system(true);
    system.set_step_multiples(&multiples);
    let grid = TimeGrid::new(0.0, 2.0, step).unwrap();
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let mut rec = MemoryRecorder::new();
    execution::run(
        &mut system,
        &mut Jacobi::new(Parallel::Never),
        &grid,
        &columns(),
        &mut [&mut rec],
        1,
    )
    .unwrap();
    rec
}

/// Multi-rate Jacobi: with both slaves at twice the base step it is single-rate
/// Jacobi at that step, bit for bit, at the common points (and holds in between).
#[test]
fn multirate_with_one_common_step_is_jacobi_at_that_step() {
    let (jacobi, _) = simulate(&mut Jacobi::new(Parallel::Never), 0.02);
    let multi = simulate_multirate([2, 2], 0.01);
    for (k, row) in jacobi.rows.iter().enumerate() {
        assert_eq!(&multi.rows[2 * k], row, "t = {}", jacobi.times[k]);
        if 2 * k + 1 < multi.rows.len() {
            assert_eq!(multi.rows[2 * k + 1], *row, "held between the steps");
        }
    }
}

/// A fast and a slow slave (4 base steps): the slow one samples its input at its
/// own steps and its output changes when the fast one reaches the end of that step;
/// the fast one sees the slow output held. Checked against the scheme written out
/// with the same closed-form lag updates.
#[test]
fn multirate_samples_inputs_at_the_slow_steps_and_publishes_at_their_ends() {
    let h = 0.01;
    let rec = simulate_multirate([1, 4], h);
    let lag = |x: f64, a: f64, k: f64, u: f64, h: f64| {
        let target = k * u / a;
        target + (x - target) * (-a * h).exp()
    };
    let (mut x0, mut x1, mut y1, mut u1) = (1.0, 0.0, 0.0, 0.0);
    let grid = TimeGrid::new(0.0, 2.0, h).unwrap();
    for n in 0..grid.steps as usize {
        assert_eq!(rec.rows[n], vec![x0, y1], "step {n}");
        if n % 4 == 0 {
            u1 = x0;
            x1 = lag(x1, A2, K2, u1, grid.step_seconds() * 4.0);
        }
        x0 = lag(x0, A1, K1, y1, grid.step_seconds());
        if (n + 1) % 4 == 0 {
            y1 = x1;
        }
    }
    let _ = u1;
    assert_eq!(rec.rows[grid.steps as usize], vec![x0, y1]);
    // And it approaches the monolithic solution like Jacobi does.
    assert!(max_error(&rec) < 0.02, "{}", max_error(&rec));
}

/// A slave on its own time base: stepped at `scale` x the experiment's times, so
/// a lag `x' = -a x` seen through the wrapper decays at `a scale` per experiment
/// second; a discarded step reports the experiment's time.
#[test]
fn a_time_scaled_slave_runs_its_own_clock() {
    use cosim_core::scaled::TimeScaled;
    let scale = 20.0;
    let inner: Box<dyn Slave> = Box::new(lag("robot", 1.0, 0.0, 1.0));
    let mut s = TimeScaled::new(inner, scale).unwrap();
    s.setup_experiment(0.0, Some(1.0), None).unwrap();
    s.enter_initialization_mode().unwrap();
    s.exit_initialization_mode().unwrap();
    let y = MockSlave::output(1, 0);
    let mut t = 0.0;
    for _ in 0..10 {
        assert_eq!(s.do_step(t, 0.01).unwrap(), StepOutcome::Complete);
        t += 0.01;
    }
    let mut out = [0.0];
    s.get_real(&[y], &mut out).unwrap();
    assert!(
        (out[0] - (-scale * t).exp()).abs() < 1e-12,
        "{} vs {}",
        out[0],
        (-scale * t).exp()
    );

    let discarding: Box<dyn Slave> = Box::new(MockSlave::new(
        "d",
        0,
        0,
        vec![],
        |_, _, t, h| StepOutcome::Discarded {
            reached: t + h / 2.0,
            terminate: false,
        },
        |_, _, _| {},
    ));
    let mut d = TimeScaled::new(discarding, scale).unwrap();
    let refused: Box<dyn Slave> = Box::new(lag("bad", 1.0, 0.0, 1.0));
    let Err(message) = TimeScaled::new(refused, 0.0) else {
        panic!("a zero time scale is refused")
    };
    assert!(
        message.contains("time scale 0 must be a positive number"),
        "{message}"
    );
    match d.do_step(0.5, 0.1).unwrap() {
        StepOutcome::Discarded { reached, .. } => {
            assert!((reached - 0.55).abs() < 1e-12, "{reached}")
        }
        other => panic!("{other:?}"),
    }
}

/// Paced (real-time) runs on the wall clock, asserting only what holds on a busy
/// machine too: step n starts no earlier than its absolute deadline `t0 + n h
/// slowdown`, so a run of 200 steps of 1 ms takes at least 0.2 s; a slave slower
/// than the period (2 ms against 1 ms) makes deadlines pass however idle the
/// machine: counted under "warn", the schedule moved under "skip", the run stopped
/// under "abort".
#[test]
fn paced_runs_hold_deadlines_and_apply_the_missed_deadline_policy() {
    use cosim_core::realtime::{MissedDeadline, Paced};
    use std::time::Duration;
    let run = |sleep: Duration, policy: MissedDeadline| {
        let slow = MockSlave::new(
            "slow",
            1,
            1,
            vec![0.0],
            move |_, _, _, _| {
                std::thread::sleep(sleep);
                StepOutcome::Complete
            },
            |x, _u, y| y[0] = x[0],
        );
        let mut system = System::new(vec![Box::new(slow)], &[], Vec::new(), &[]);
        let grid = TimeGrid::new(0.0, 0.2, 1e-3).unwrap();
        algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
        let mut pacer = Paced::new(
            1e-3,
            1.0,
            Duration::from_micros(200),
            policy,
            Duration::from_micros(500),
        );
        let started = std::time::Instant::now();
        let r = execution::run_paced(
            &mut system,
            &mut Jacobi::new(Parallel::Never),
            &grid,
            &[],
            &mut [],
            1,
            &mut pacer,
        );
        (r, started.elapsed())
    };
    let (r, wall) = run(Duration::ZERO, MissedDeadline::Warn);
    let s = r.unwrap();
    let p = s.pacing.unwrap();
    println!("{}", p.report());
    assert!(
        wall >= Duration::from_millis(199),
        "{wall:?}: deadlines held"
    );
    assert_eq!(s.steps, 200);
    // How many are missed depends on the machine's load (under two CPU hogs, 74 of
    // 200 were): counted, not asserted. The exact counts are the mock clock's
    // (tests/realtime_runs.rs); wall-clock figures are the benchmark's.
    assert!(p.missed <= 200, "{p:?}");
    // 2 ms per step against a 1 ms period.
    let (r, _) = run(Duration::from_millis(2), MissedDeadline::Warn);
    let p = r.unwrap().pacing.unwrap();
    assert!(p.missed > 150, "{}", p.missed);
    let (r, _) = run(Duration::from_millis(2), MissedDeadline::Skip);
    let p = r.unwrap().pacing.unwrap();
    assert!(p.skipped >= p.missed && p.missed > 50, "{p:?}");
    let (r, _) = run(Duration::from_millis(2), MissedDeadline::Abort);
    let e = r.unwrap_err().error.to_string();
    assert!(
        e.contains("after its deadline") && e.contains("abort"),
        "{e}"
    );
}
