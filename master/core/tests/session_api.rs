//! The Session's life and its refusals, on a linked substrate model: values set
//! before initialization are start values (after the experiment's), a step past the
//! stop, a call after the end and names that do not exist are refused with what to
//! do, and the metrics equal those of the recorded rows.

use cosim_core::experiment::{Experiment, InstanceSpec, MetricKind, SignalSpec, Value};
use cosim_core::observer::MemoryRecorder;
use cosim_core::{Session, SessionOptions, model};

/// The substrate alone, its foot pressed in by a ramp: 10 steps of 1 ms.
fn press() -> Experiment {
    press_for(0.01)
}

/// The same for `stop` s.
fn press_for(stop: f64) -> Experiment {
    Experiment::new(0.0, stop, 1e-3)
        .named("press")
        .instance(
            "ground",
            InstanceSpec::fmu(model::linked::<substrate::Substrate>()).parameter("preset", 0),
        )
        .source(
            "ground.foot.z",
            SignalSpec::Ramp {
                t0: 0.0,
                t1: stop,
                from: 0.0,
                to: -0.002,
            },
        )
        .record(["ground.contact.fz", "ground.contact.elastic_energy"])
        .metric("peak", "max(ground.contact.fz)")
        .metric("impulse", "integral(ground.contact.fz)")
}

fn session() -> Session {
    Session::new(&press(), &SessionOptions::default()).unwrap()
}

fn force(s: &mut Session) -> f64 {
    s.get("ground.contact.fz").unwrap().as_real().unwrap()
}

#[test]
fn a_value_set_before_initialization_is_a_start_value_after_the_experiments() {
    // Foam (preset 2) is softer than the experiment's rubber: less force at the end.
    let mut rubber = session();
    rubber.run().unwrap();
    let mut foam = session();
    foam.set("ground.preset", 2).unwrap();
    foam.run().unwrap();
    let (r, f) = (force(&mut rubber), force(&mut foam));
    assert!(f < r, "foam {f} N, rubber {r} N");
    assert_eq!(foam.get("ground.preset").unwrap(), Value::Integer(2));
}

#[test]
fn stepping_by_hand_equals_running_and_the_metrics_are_the_rows() {
    let mut by_hand = session();
    let rows = MemoryRecorder::shared();
    by_hand.observe(Box::new(rows.clone()));
    by_hand.initialize().unwrap();
    assert_eq!(by_hand.time(), 0.0);
    for k in 1..=10 {
        by_hand.step().unwrap();
        assert!((by_hand.time() - k as f64 * 1e-3).abs() < 1e-15);
    }
    assert!(by_hand.is_done());
    let summary = by_hand.finish().unwrap();
    let mut whole = session();
    let all = whole.run().unwrap();
    let rec = rows.lock();
    assert_eq!(rec.times.len(), 11);
    let fz = rec.column("ground.contact.fz").unwrap();
    for (name, kind) in [("peak", MetricKind::Max), ("impulse", MetricKind::Integral)] {
        let m = summary.metrics.iter().find(|(n, _)| n == name).unwrap().1;
        assert_eq!(
            m.to_bits(),
            kind.evaluate(&rec.times, &fz).to_bits(),
            "{name}"
        );
        let n = all.metrics.iter().find(|(n, _)| n == name).unwrap().1;
        assert_eq!(m.to_bits(), n.to_bits(), "{name}: by hand and run agree");
    }
}

#[test]
fn step_until_stops_at_the_time_and_at_the_stop() {
    let mut s = session();
    s.step_until(0.0045).unwrap();
    assert!(
        (s.time() - 0.005).abs() < 1e-15,
        "the first step end at or after 4.5 ms"
    );
    s.step_until(1.0).unwrap();
    assert!(s.is_done() && (s.time() - 0.01).abs() < 1e-15);
}

#[test]
fn calls_out_of_order_and_unknown_names_are_refused_with_what_to_do() {
    let mut s = session();
    let e = s.finish().unwrap_err().to_string();
    assert!(e.contains("never initialized"), "{e}");
    let e = s.get("ground.contact.fzz").unwrap_err().to_string();
    assert!(
        e.contains(
            "unknown variable \"contact.fzz\" of instance \"ground\"; did you mean \"contact.fz\"?"
        ),
        "{e}"
    );
    let e = s.get("grund.preset").unwrap_err().to_string();
    assert!(e.contains("did you mean \"ground\"?"), "{e}");
    let e = s.set("ground.preset", 1.5).unwrap_err().to_string();
    assert!(
        e.contains("set ground.preset: the variable is Integer, but the Real 1.5 was given"),
        "{e}"
    );
    s.run().unwrap();
    let e = s.step().unwrap_err().to_string();
    assert!(
        e.contains("the run has finished (at t = 0.01 s); start a new session"),
        "{e}"
    );
    let mut s = session();
    s.step_until(1.0).unwrap();
    let e = s.step().unwrap_err().to_string();
    assert!(
        e.contains("the run has reached its stop time 0.01 s"),
        "{e}"
    );
}

#[test]
fn a_failed_step_keeps_the_rows_and_ends_the_session() {
    let mut s = session();
    let rows = MemoryRecorder::shared();
    s.observe(Box::new(rows.clone()));
    s.step_until(0.003).unwrap();
    // A NaN is refused by the model's checks: the step that follows fails.
    let e = s.set("ground.foot.x", f64::NAN);
    let failed = match e {
        Err(e) => e.to_string(),
        Ok(()) => s.step().unwrap_err().to_string(),
    };
    assert!(failed.contains("foot.x"), "{failed}");
    assert!(
        rows.lock().times.len() >= 4,
        "the rows up to the failure are kept"
    );
}

/// An observer that notes which thread observes each row.
struct Threads(std::sync::Arc<std::sync::Mutex<Vec<String>>>);

impl cosim_core::observer::Observer for Threads {
    fn start(&mut self, _: &[cosim_core::observer::Column]) -> std::io::Result<()> {
        Ok(())
    }
    fn observe(&mut self, _: f64, _: &[f64]) -> std::io::Result<()> {
        let name = std::thread::current().name().unwrap_or("").to_string();
        self.0.lock().unwrap().push(name);
        Ok(())
    }
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The press over 1000 steps, offline or paced (1000 x faster than real time: the
/// pacing holds nothing up, but the run is a real-time run).
fn long_press(paced: bool) -> Experiment {
    let e = press_for(1.0);
    if !paced {
        return e;
    }
    e.realtime(cosim_core::experiment::RealTimeSpec {
        pin_cpu: false,
        realtime_class: false,
        ..cosim_core::experiment::RealTimeSpec::paced(1e-3)
    })
}

#[test]
fn a_real_time_runs_rows_go_through_the_writer_thread_to_the_same_file() {
    use cosim_core::observer::CsvWriter;
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for paced in [false, true] {
        let path = dir.path().join(format!("paced-{paced}.csv"));
        let threads = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let mut s = Session::new(&long_press(paced), &SessionOptions::default()).unwrap();
        s.observe(Box::new(CsvWriter::create(&path).unwrap()));
        s.observe(Box::new(Threads(threads.clone())));
        let summary = s.run().unwrap();
        assert_eq!(summary.steps, 1000);
        assert_eq!(summary.pacing.is_some(), paced);
        let threads = threads.lock().unwrap();
        assert_eq!(threads.len(), 1001, "every row and the initial one");
        let on_writer = threads.iter().filter(|t| *t == "cosim-writer").count();
        assert_eq!(on_writer, if paced { 1001 } else { 0 }, "paced {paced}");
        files.push(std::fs::read(&path).unwrap());
    }
    assert!(files[0].len() > 20_000);
    assert!(
        files[0] == files[1],
        "the writer thread's file differs from the loop's"
    );
}

/// A paced session with its run files named before the run: the telemetry goes to
/// `X.telemetry.csv` with every step (renamed from `.tmp` when the run ended), and
/// run_files_beside is refused once the session is initialized or a second time,
/// write_run_files while the run is going.
#[test]
fn a_real_time_runs_telemetry_is_streamed_beside_its_results() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("press.csv");
    let mut s = Session::new(&long_press(true), &SessionOptions::default()).unwrap();
    s.run_files_beside(&results).unwrap();
    let e = s.run_files_beside(&results).unwrap_err().to_string();
    assert!(
        e.contains("call it once, before the session is initialized"),
        "{e}"
    );
    s.run().unwrap();
    let telemetry = dir.path().join("press.telemetry.csv");
    let files = s.write_run_files(&results, true).unwrap();
    assert_eq!(files, [("telemetry".to_string(), telemetry.clone())]);
    assert!(!dir.path().join("press.telemetry.csv.tmp").exists());
    let text = std::fs::read_to_string(&telemetry).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "step,t_s,h_s,wall_s,lateness_s,step_wall_s,dostep_ground_s"
    );
    assert_eq!(lines.len(), 1 + 1000);
    assert!(
        lines[1000].starts_with("999,0.999,0.001,"),
        "{}",
        lines[1000]
    );
    // A second call writes nothing again and says the same.
    assert_eq!(s.write_run_files(&results, true).unwrap(), files);

    let mut late = Session::new(&long_press(true), &SessionOptions::default()).unwrap();
    late.initialize().unwrap();
    let e = late.run_files_beside(&results).unwrap_err().to_string();
    assert!(e.contains("before the session is initialized"), "{e}");
    let e = late
        .write_run_files(&results, true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("the run is still going; finish it first"), "{e}");
}

/// Linux: the `Cpus_allowed_list` of thread `tid` of this process (`None`: the
/// thread is gone).
fn cpus_of(tid: &str) -> Option<String> {
    cpus_in(&std::fs::read_to_string(format!("/proc/self/task/{tid}/status")).ok()?)
}

fn cpus_in(status: &str) -> Option<String> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .map(|v| v.trim().to_string())
}

/// The threads of this process named `name`.
fn threads_named(name: &str) -> Vec<String> {
    std::fs::read_dir("/proc/self/task")
        .unwrap()
        .filter_map(|e| {
            let tid = e.ok()?.file_name().into_string().ok()?;
            let comm = std::fs::read_to_string(format!("/proc/self/task/{tid}/comm")).ok()?;
            (comm.trim() == name).then_some(tid)
        })
        .collect()
}

/// The results writer and telemetry threads of a pinned run are made before the
/// loop's thread is pinned: they keep the CPUs the process had, so they can run
/// beside the loop instead of on its core.
#[cfg(target_os = "linux")]
#[test]
fn the_writer_threads_are_not_pinned_with_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("press.csv");
    let exp = press_for(1.0).realtime(cosim_core::experiment::RealTimeSpec {
        pin_cpu: true,
        realtime_class: false,
        ..cosim_core::experiment::RealTimeSpec::paced(1e-3)
    });
    // On a thread of its own: the pin is that thread's.
    std::thread::spawn(move || {
        let me = || cpus_in(&std::fs::read_to_string("/proc/thread-self/status").unwrap()).unwrap();
        let before = me();
        let earlier: Vec<String> = ["cosim-writer", "cosim-telemetry"]
            .iter()
            .flat_map(|n| threads_named(n))
            .collect();
        let mut s = Session::new(&exp, &SessionOptions::default()).unwrap();
        s.observe(Box::new(
            cosim_core::observer::CsvWriter::create(&results).unwrap(),
        ));
        s.run_files_beside(&results).unwrap();
        s.step().unwrap();
        let pinned = me();
        if before.contains(['-', ',']) {
            // More than one CPU was allowed: the loop's thread is pinned to one.
            assert_ne!(pinned, before, "the loop's thread was not pinned");
        }
        for name in ["cosim-writer", "cosim-telemetry"] {
            // A thread names itself once it runs: wait for it (on a busy machine
            // that may take a while).
            let waited = std::time::Instant::now();
            let tids = loop {
                let tids: Vec<String> = threads_named(name)
                    .into_iter()
                    .filter(|t| !earlier.contains(t))
                    .collect();
                if !tids.is_empty() {
                    break tids;
                }
                assert!(waited.elapsed().as_secs() < 60, "no {name} thread");
                std::thread::sleep(std::time::Duration::from_millis(2));
            };
            for tid in tids {
                if let Some(cpus) = cpus_of(&tid) {
                    assert_eq!(cpus, before, "{name} (the loop is on {pinned})");
                }
            }
        }
        s.run().unwrap();
    })
    .join()
    .unwrap();
}
