//! Record and replay of a hardware instance, with mock slaves: a "rig" whose
//! replies are noisy and depend on the wall clock (as a robot's), coupled to a
//! deterministic model. A live run records the rig; the replay swaps it for its
//! recording and must give the same results file, byte for byte, with the model
//! sending the rig exactly the recorded inputs.

// A failed run carries its summary (once per run, off the hot path), as in the library.
#![allow(clippy::result_large_err)]

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

use cosim_core::algorithm::{self, Jacobi, Parallel};
use cosim_core::execution::{self, RunFailure, RunSummary, Timing};
use cosim_core::mock::MockSlave;
use cosim_core::observer::{Column, CsvWriter, Observer};
use cosim_core::realtime::{FreeRunning, Measured, MissedDeadline, Paced, Pacer, ring_rows};
use cosim_core::recording::{
    Identity, Recorded, Recording, RecordingHandle, ReplayReport, ReplaySchedule, ReplaySlave,
    Variable, Variables,
};
use cosim_core::slave::{Slave, StepOutcome};
use cosim_core::system::{Connection, Port, PortType, Probe, System};
use cosim_core::time::TimeGrid;

const GUID: &str = "{rig-mock}";
/// The rig: input `command` (vr 0); outputs `force` (vr 1) and `round_trip` (vr 2).
const COMMAND: u32 = 0;
const FORCE: u32 = 1;
const ROUND_TRIP: u32 = 2;

fn grid(stop: f64) -> TimeGrid {
    TimeGrid::new(0.0, stop, 1e-3).unwrap()
}

/// A robot-like slave: its force is a spring to the command plus noise seeded by
/// the wall clock; its round trip is the measured wall time of the step, which
/// sleeps up to 400 us at random.
fn rig() -> MockSlave {
    let mut seed = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64
        | 1;
    MockSlave::new(
        "rig",
        1,
        2,
        vec![0.0, 0.0],
        move |x, u, t, _h| {
            let began = Instant::now();
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let noise = (seed % 1000) as f64 * 1e-3 - 0.5;
            std::thread::sleep(Duration::from_micros(seed % 400));
            x[0] = -50.0 * (u[0] - 0.01 * t) + 0.1 * noise;
            x[1] = began.elapsed().as_secs_f64();
            StepOutcome::Complete
        },
        |x, _u, y| {
            y[0] = x[0];
            y[1] = x[1];
        },
    )
}

/// A deterministic first-order model driven by the force: `x' = (gain u - x) / tau`.
fn model(gain: f64) -> MockSlave {
    MockSlave::new(
        "model",
        1,
        1,
        vec![0.001],
        move |x, u, _t, h| {
            let target = gain * u[0] * 1e-3;
            x[0] = target + (x[0] - target) * (-h / 0.02).exp();
            StepOutcome::Complete
        },
        |x, _u, y| y[0] = x[0],
    )
}

fn rig_variables() -> Variables {
    let var = |name: &str, vr| Variable {
        name: name.into(),
        vr,
        kind: PortType::Real,
        start: 0.0,
    };
    Variables {
        outputs: vec![var("force", FORCE), var("round_trip", ROUND_TRIP)],
        inputs: vec![var("command", COMMAND)],
    }
}

fn identity() -> Identity {
    Identity {
        experiment: "record_replay".into(),
        instance: "rig".into(),
        guid: GUID.into(),
        start: 0.0,
    }
}

/// `model.y -> rig.command`, `rig.force -> model.u`; records model.y, rig.force and
/// rig.round_trip.
fn wire(rig: Box<dyn Slave>, model: Box<dyn Slave>) -> System {
    let c = |from: Port, to: Port| Connection {
        from,
        to,
        kind: PortType::Real,
        gain: 1.0,
        offset: 0.0,
    };
    let (r, m) = (0, 1);
    let connections = [
        c(
            Port {
                slave: m,
                vr: MockSlave::output(1, 0),
            },
            Port {
                slave: r,
                vr: COMMAND,
            },
        ),
        c(
            Port {
                slave: r,
                vr: FORCE,
            },
            Port {
                slave: m,
                vr: MockSlave::input(0),
            },
        ),
    ];
    let probe = |slave, vr| Probe {
        port: Port { slave, vr },
        kind: PortType::Real,
    };
    System::new(
        vec![rig, model],
        &connections,
        Vec::new(),
        &[
            probe(m, MockSlave::output(1, 0)),
            probe(r, FORCE),
            probe(r, ROUND_TRIP),
        ],
    )
}

fn columns() -> Vec<Column> {
    ["model.y", "rig.force", "rig.round_trip"]
        .iter()
        .map(|n| Column::new(n.to_string(), None))
        .collect()
}

fn run_to_csv(
    system: &mut System,
    grid: &TimeGrid,
    pacer: &mut dyn Pacer,
    csv: &Path,
) -> Result<RunSummary, RunFailure> {
    algorithm::initialize(system, grid, None, |_| Ok(())).unwrap();
    let mut writer = CsvWriter::create(csv).unwrap();
    execution::run_timed(
        system,
        &mut Jacobi::new(Parallel::Never),
        grid,
        &columns(),
        &mut [&mut writer as &mut dyn Observer],
        1,
        Timing {
            pacer,
            telemetry: None,
        },
    )
}

/// A live run: the rig recorded; results to `dir/live.csv`, the recording to
/// `dir/live.rig.recording.csv`.
struct Live {
    results: PathBuf,
    recording: PathBuf,
    handle: RecordingHandle,
    outcome: Result<RunSummary, RunFailure>,
}

fn live(dir: &Path, grid: &TimeGrid, pacer: &mut dyn Pacer, model: MockSlave) -> Live {
    live_with_ring(dir, grid, pacer, model, ring_rows(grid), false)
}

fn live_with_ring(
    dir: &Path,
    grid: &TimeGrid,
    pacer: &mut dyn Pacer,
    model: MockSlave,
    ring_rows: usize,
    origin_first: bool,
) -> Live {
    let (recorded, handle) = Recorded::new(Box::new(rig()), identity(), rig_variables(), ring_rows);
    let results = dir.join("live.csv");
    let recording = cosim_core::recording::recording_path(&results, "rig");
    handle.stream_to(&recording).unwrap();
    // A Session gives the run's start as the run starts. Here it is the summary's,
    // known after the run, so the writer holds the rows until then; or, with
    // `origin_first`, an instant before the run, so they are written as they come.
    if origin_first {
        handle.started(std::time::Instant::now());
    }
    let mut system = wire(Box::new(recorded), Box::new(model));
    let outcome = run_to_csv(&mut system, grid, pacer, &results);
    let started = match &outcome {
        Ok(s) => s.started,
        Err(f) => f.summary.started,
    };
    handle.started(started);
    assert_eq!(
        handle.finish(outcome.is_ok()).unwrap().as_deref(),
        Some(recording.as_path())
    );
    Live {
        results,
        recording,
        handle,
        outcome,
    }
}

/// Replays `recording` with `model`; results to `dir/replay.csv`.
fn replay(
    dir: &Path,
    recording: &Path,
    grid: &TimeGrid,
    model: MockSlave,
) -> (PathBuf, ReplayReport, RunSummary) {
    let rec = Recording::read(recording).unwrap_or_else(|e| panic!("{e}"));
    rec.check_identity("rig", GUID).unwrap();
    let rec = Arc::new(rec);
    let mut schedule = ReplaySchedule::new(&[&rec], grid).unwrap_or_else(|e| panic!("{e}"));
    let (slave, handle) =
        ReplaySlave::new("rig", rec.clone(), &rig_variables()).unwrap_or_else(|e| panic!("{e}"));
    let mut system = wire(Box::new(slave), Box::new(model));
    let results = dir.join("replay.csv");
    let summary = run_to_csv(&mut system, grid, &mut schedule, &results).unwrap();
    (results, handle.report(), summary)
}

fn paced() -> Paced {
    Paced::new(
        1e-3,
        1.0,
        Duration::from_micros(200),
        MissedDeadline::Warn,
        Duration::from_millis(1),
    )
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A paced live run and its replay: the recording has a header naming the run, one
/// line per step with increasing wall times, the rig's replies and the inputs it was
/// sent; the replay (offline, as fast as it goes) writes the live run's results file
/// byte for byte, and every input the model sent the replayed rig was the recorded
/// one. A second live run differs (the rig is not deterministic), so the equality
/// is the replay's doing.
#[test]
fn a_paced_live_run_replays_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid(0.05);
    let l = live(dir.path(), &g, &mut paced(), model(1.0));
    l.outcome.as_ref().unwrap();
    assert_eq!(l.handle.steps(), 50);
    let text = std::fs::read_to_string(&l.recording).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "# cosim-recording version=1 experiment=\"record_replay\" instance=\"rig\" guid=\"{rig-mock}\" start=0.0 steps=50 run=\"completed\""
    );
    assert_eq!(
        lines[1],
        "step,t_s,h_s,wall_start_ns,wall_end_ns,output:force,output:round_trip,input:command"
    );
    assert!(lines[2].starts_with("init,0.0,0.0,-"), "{}", lines[2]);
    assert_eq!(lines.len(), 3 + 50);
    let mut previous_end = i64::MIN;
    for (k, line) in lines[3..].iter().enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[0], k.to_string());
        assert_eq!(f[1].parse::<f64>().unwrap(), g.at(k as u64));
        assert_eq!(f[2], "0.001");
        let (a, b): (i64, i64) = (f[3].parse().unwrap(), f[4].parse().unwrap());
        assert!(a >= previous_end && b >= a, "step {k}: {a} {b}");
        // Paced: no step starts before its deadline k ms (less the clocks' offset).
        assert!(a >= k as i64 * 1_000_000 - 100_000, "step {k} at {a} ns");
        let round_trip: f64 = f[6].parse().unwrap();
        assert!(
            round_trip * 1e9 <= (b - a) as f64 + 1.0,
            "inside the doStep call"
        );
        previous_end = b;
    }
    for left in [
        "live.rig.recording.csv.tmp",
        "live.rig.recording.csv.partial",
    ] {
        assert!(!dir.path().join(left).exists(), "{left}");
    }

    let (replayed, report, summary) = replay(dir.path(), &l.recording, &g, model(1.0));
    assert!(summary.pacing.is_none(), "a replay is not paced");
    assert_eq!(bytes(&replayed), bytes(&l.results), "identical results");
    assert!(report.identical(), "{}", report.report());
    assert_eq!((report.steps, report.recorded_steps), (50, 50));
    assert_eq!(
        report.compared, 51,
        "one input at initialization and each step"
    );
    assert_eq!(report.max_deviation, 0.0);
    assert!(report.report().contains("identical"), "{}", report.report());

    let other = tempfile::tempdir().unwrap();
    let again = live(other.path(), &g, &mut paced(), model(1.0));
    assert_ne!(bytes(&again.results), bytes(&l.results), "the rig is noisy");
}

/// A measured-interval live run (the rig's random round trips make every step a
/// different length) replays with the same variable steps and the same results,
/// byte for byte.
#[test]
fn a_measured_live_run_replays_with_its_variable_steps() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid(0.05);
    // A 0.2 ms period against round trips of up to 0.4 ms: most steps are longer.
    let mut pacer = Measured::new(1e-3, 10e-3, 0.2, Duration::from_micros(100));
    let l = live(dir.path(), &g, &mut pacer, model(1.0));
    l.outcome.as_ref().unwrap();
    let rec = Recording::read(&l.recording).unwrap();
    let lengths: std::collections::BTreeSet<i64> =
        (0..rec.steps()).map(|k| rec.h_ticks(k)).collect();
    assert!(lengths.len() > 5, "variable steps: {lengths:?}");
    assert_eq!(*rec.step_ends().last().unwrap(), 50_000_000);
    let (replayed, report, summary) = replay(dir.path(), &l.recording, &g, model(1.0));
    assert_eq!(summary.steps, rec.steps() as u64);
    assert_eq!(bytes(&replayed), bytes(&l.results));
    assert!(report.identical(), "{}", report.report());
}

/// A replay with another model (gain 1.5 instead of 1) sends the rig other inputs:
/// the report names the first step and input where they differ (step 2: the rig's
/// force is 0 until its first step, so the models' first steps agree) and the
/// largest deviation.
#[test]
fn a_replay_with_another_model_reports_where_the_inputs_first_differ() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid(0.02);
    let l = live(dir.path(), &g, &mut FreeRunning, model(1.0));
    l.outcome.unwrap();
    let (replayed, report, _) = replay(dir.path(), &l.recording, &g, model(1.5));
    assert_ne!(bytes(&replayed), bytes(&l.results));
    let d = report.first_difference.clone().expect("a difference");
    assert_eq!((d.step, d.variable.as_str()), (Some(2), "command"));
    assert_eq!(d.time, 2e-3);
    assert!(d.recorded != d.replayed);
    assert!(report.max_deviation >= (d.replayed - d.recorded).abs());
    assert_eq!(report.differing_steps, 18, "steps 2..19");
    let text = report.report();
    assert!(
        text.contains("DIFFER") && text.contains("first at step 2 (t = 0.002 s), input 'command'"),
        "{text}"
    );
}

/// A run that fails midway keeps its recording up to the failure (marked failed);
/// replayed over the part recorded, it gives the live results byte for byte;
/// replayed over the whole run it is refused as shorter, with the stop to use.
#[test]
fn a_failed_live_run_keeps_its_recording_up_to_the_failure() {
    let dir = tempfile::tempdir().unwrap();
    let mut failing = model(1.0);
    failing.fail_at = Some(0.0305);
    let l = live(dir.path(), &grid(0.05), &mut FreeRunning, failing);
    let f = l.outcome.as_ref().unwrap_err();
    assert_eq!(f.summary.steps, 30);
    // The rig steps before the model in each Jacobi step: 31 steps recorded.
    let rec = Recording::read(&l.recording).unwrap();
    assert_eq!((rec.steps(), rec.run.as_str()), (31, "failed"));
    let (replayed, report, _) = replay(dir.path(), &l.recording, &grid(0.03), model(1.0));
    assert_eq!(
        bytes(&replayed),
        bytes(&l.results),
        "the 31 rows up to t = 0.03 s"
    );
    assert!(report.identical());
    let e = ReplaySchedule::new(&[&rec], &grid(0.05))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("it is shorter than the run: its 31 steps end at t = 0.031 s, but the run goes to stop = 0.05 s (the recorded run failed there); replay the part recorded with --set stop=0.031"),
        "{e}"
    );
}

/// More steps than the ring holds: nothing is lost, the file says how many steps
/// it has, nothing is left beside it, and the whole run replays identically.
#[test]
fn a_recording_longer_than_its_ring_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid(0.02);
    let l = live_with_ring(dir.path(), &g, &mut FreeRunning, model(1.0), 3, true);
    l.outcome.unwrap();
    assert_eq!(l.handle.steps(), 20);
    let text = std::fs::read_to_string(&l.recording).unwrap();
    let first = text.lines().next().unwrap();
    assert!(first.ends_with("steps=20 run=\"completed\""), "{first}");
    for left in [
        "live.rig.recording.csv.tmp",
        "live.rig.recording.csv.partial",
    ] {
        assert!(!dir.path().join(left).exists(), "{left}");
    }
    let rec = Recording::read(&l.recording).unwrap();
    assert_eq!(rec.steps(), 20);
    let (_, report, _) = replay(dir.path(), &l.recording, &g, model(1.0));
    assert!(report.identical(), "{report:?}");
}

/// A recording never finished (its session dropped, a panic) is finished as a
/// failed run with the steps written; one whose instance never initialized leaves
/// no file at all, not even its temporary one; and a file named after the
/// instance initialized is refused (it would miss the start).
#[test]
fn unfinished_and_unstarted_recordings_and_a_late_name() {
    let dir = tempfile::tempdir().unwrap();
    let g = grid(0.01);
    // Dropped unfinished.
    let dropped = dir.path().join("dropped.rig.recording.csv");
    {
        let (recorded, handle) = Recorded::new(Box::new(rig()), identity(), rig_variables(), 4);
        handle.stream_to(&dropped).unwrap();
        handle.started(std::time::Instant::now());
        let mut system = wire(Box::new(recorded), Box::new(model(1.0)));
        run_to_csv(
            &mut system,
            &g,
            &mut FreeRunning,
            &dir.path().join("dropped.csv"),
        )
        .unwrap();
    }
    let text = std::fs::read_to_string(&dropped).unwrap();
    let first = text.lines().next().unwrap();
    assert!(first.ends_with("steps=10 run=\"failed\""), "{first}");
    assert_eq!(Recording::read(&dropped).unwrap().steps(), 10);
    assert!(
        !dir.path()
            .join("dropped.rig.recording.csv.partial")
            .exists()
    );

    // Never initialized: no file.
    let never = dir.path().join("never.rig.recording.csv");
    let (_recorded, handle) = Recorded::new(Box::new(rig()), identity(), rig_variables(), 4);
    handle.stream_to(&never).unwrap();
    let partial = dir.path().join("never.rig.recording.csv.partial");
    assert!(partial.exists());
    assert_eq!(handle.finish(false).unwrap(), None);
    assert!(!never.exists() && !partial.exists());

    // A folder that cannot be made: the message names the file.
    let (_recorded, handle) = Recorded::new(Box::new(rig()), identity(), rig_variables(), 4);
    std::fs::write(dir.path().join("blocked"), "").unwrap();
    let e = handle
        .stream_to(&dir.path().join("blocked/x.rig.recording.csv"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("writing ") && e.contains("blocked/x.rig.recording.csv.partial"),
        "{e}"
    );

    // Named too late.
    let (recorded, handle) = Recorded::new(Box::new(rig()), identity(), rig_variables(), 4);
    let mut system = wire(Box::new(recorded), Box::new(model(1.0)));
    algorithm::initialize(&mut system, &g, None, |_| Ok(())).unwrap();
    let e = handle
        .stream_to(&dir.path().join("late.csv"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("named after its instance was initialized"),
        "{e}"
    );
    assert!(!dir.path().join("late.csv.partial").exists());
}

fn parse(text: &str) -> String {
    Recording::parse(text, Path::new("/r/live.rig.recording.csv"))
        .unwrap_err()
        .to_string()
}

fn assert_contains(message: &str, needle: &str) {
    assert!(
        message.contains(needle),
        "expected {needle:?} in:\n{message}"
    );
}

/// Broken recordings are refused with the file, line and column, and what is wrong:
/// a line cut short, a file cut short, a value that is not a number, an edited time,
/// a file that is no recording; one of another FMU or instance, or lacking a
/// variable, with what to do.
#[test]
fn truncated_or_corrupted_recordings_are_refused_with_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let l = live(dir.path(), &grid(0.02), &mut FreeRunning, model(1.0));
    l.outcome.unwrap();
    let text = std::fs::read_to_string(&l.recording).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 23);
    let file = "/r/live.rig.recording.csv";

    // Cut in the middle of the last line.
    let cut = &text[..text.rfind(',').unwrap()];
    assert_contains(
        &parse(cut),
        &format!("{file}:23: 7 fields, but the header has 8: the line was cut short"),
    );
    // Cut at a line's end.
    let short = lines[..22].join("\n") + "\n";
    assert_contains(
        &parse(&short),
        &format!("{file}:23: the file ends after 19 of its 20 steps: it was cut short"),
    );
    // Not a number.
    let mut bad: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut f: Vec<&str> = lines[9].split(',').collect();
    f[5] = "abc";
    bad[9] = f.join(",");
    assert_contains(
        &parse(&bad.join("\n")),
        &format!("{file}:10: column 6 (output:force): \"abc\" is not a number"),
    );
    // An edited time.
    let mut bad: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut f: Vec<&str> = lines[9].split(',').collect();
    f[1] = "0.0065";
    bad[9] = f.join(",");
    assert_contains(
        &parse(&bad.join("\n")),
        &format!(
            "{file}:10: column 2 (t_s): t = 0.0065 s does not follow from the steps before (start 0.0 s plus their lengths is 0.006 s)"
        ),
    );
    // Not a recording at all.
    assert_contains(
        &parse("time [s],model.y\n0.0,1.0\n"),
        &format!("{file}:1: not a cosim hardware recording"),
    );

    let rec = Recording::read(&l.recording).unwrap();
    assert_contains(
        &rec.check_identity("rig", "{another}")
            .unwrap_err()
            .to_string(),
        "it was recorded from an FMU with GUID {rig-mock}, but instance 'rig' is an FMU with GUID {another}",
    );
    assert_contains(
        &rec.check_identity("robot", GUID).unwrap_err().to_string(),
        "it is the recording of instance 'rig', not of 'robot'",
    );
    let mut more = rig_variables();
    more.outputs.push(Variable {
        name: "status".into(),
        vr: 3,
        kind: PortType::Integer,
        start: 0.0,
    });
    let e = ReplaySlave::new("rig", Arc::new(rec.clone()), &more)
        .err()
        .unwrap()
        .to_string();
    assert_contains(&e, "it has no column for output 'status' of instance 'rig'");
    assert_contains(
        &ReplaySchedule::new(&[&rec], &grid(0.05))
            .unwrap_err()
            .to_string(),
        "it is shorter than the run: its 20 steps end at t = 0.02 s, but the run goes to stop = 0.05 s",
    );
}

/// A replayed instance's state is the step it is at and its inputs: restoring it
/// gives the recorded outputs of that step again, and the next step repeats. A step
/// other than the recorded one is refused.
#[test]
fn a_replay_slave_saves_its_state_as_the_step_it_is_at() {
    let dir = tempfile::tempdir().unwrap();
    let l = live(dir.path(), &grid(0.01), &mut FreeRunning, model(1.0));
    l.outcome.unwrap();
    let rec = Arc::new(Recording::read(&l.recording).unwrap());
    let (mut s, _) = ReplaySlave::new("rig", rec.clone(), &rig_variables()).unwrap();
    assert!(s.can_save_state());
    s.setup_experiment(0.0, Some(0.01), None).unwrap();
    s.enter_initialization_mode().unwrap();
    s.exit_initialization_mode().unwrap();
    let force = |s: &mut ReplaySlave| {
        let mut y = [0.0];
        s.get_real(&[FORCE], &mut y).unwrap();
        y[0]
    };
    assert_eq!(force(&mut s), rec.row(None)[0]);
    s.do_step(0.0, 1e-3).unwrap();
    s.set_real(&[COMMAND], &[0.25]).unwrap();
    let state = s.save_state(None).unwrap();
    s.set_real(&[COMMAND], &[0.5]).unwrap();
    s.do_step(1e-3, 1e-3).unwrap();
    assert_eq!(force(&mut s), rec.row(Some(1))[0]);
    s.restore_state(state).unwrap();
    assert_eq!(force(&mut s), rec.row(Some(0))[0]);
    let mut u = [0.0];
    s.get_real(&[COMMAND], &mut u).unwrap();
    assert_eq!(u[0], 0.25, "the inputs as they were");
    s.do_step(1e-3, 1e-3).unwrap();
    assert_eq!(force(&mut s), rec.row(Some(1))[0]);
    let e = s.do_step(2e-3, 2e-3).unwrap_err().to_string();
    assert_contains(
        &e,
        "step 2 is asked from t = 0.002 s over 0.002 s, but was recorded from t = 0.002 s over 0.001 s",
    );
    let e = s.get_real(&[7], &mut u).unwrap_err().to_string();
    assert_contains(&e, "value reference 7 is not in the recording");
}
