//! The reverse-haptics loop through the hardware path on loopback: the jumper FMU,
//! the hardware adapter FMU and, over UDP, the robot emulator (the manipulator and
//! substrate FMUs). Its jump agrees with the pure simulation (`rh_1ms.toml`: the same
//! FMUs coupled in one master), and a robot that dies mid-run stops the run cleanly,
//! naming the link, with the results up to then readable.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;

use cosim::experiment::{self, Experiment};
use cosim::observer::{CsvWriter, Observer};
use cosim::runner::{self, LoadedFmus, RunOptions};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

fn packaged() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        fmu_package::package_all(&root(), true).unwrap_or_else(|e| panic!("{e}"));
    });
}

/// Starts the emulator on a free loopback port and waits until it listens.
fn emulator(extra: &[&str]) -> (Child, u16) {
    let port = {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_robot-emulator"))
        .args([
            "--fmus",
            root().join("target/fmus").to_str().unwrap(),
            "--bind",
            &format!("127.0.0.1:{port}"),
        ])
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stderr.as_mut().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.contains(&format!("on 127.0.0.1:{port}")), "{line}");
    (child, port)
}

/// Runs an experiment file with overrides; returns its metrics (or the error) and the CSV.
fn run(file: &str, sets: &[String], csv: &Path) -> (Result<Vec<(String, f64)>, String>, PathBuf) {
    let mut exp = Experiment::load(&root().join("experiments").join(file)).unwrap();
    for s in sets {
        exp.apply_override(s).unwrap();
    }
    let cache = std::env::temp_dir().join("hardware-loop-cache");
    let fmus = LoadedFmus::load(&exp, &cache).unwrap();
    let resolved = fmus.resolve(&exp).unwrap();
    let metrics = resolved.metrics.clone();
    let options = RunOptions {
        cache_dir: cache,
        fmi_log: false,
        fmu_debug_log: false,
    };
    let mut prepared = runner::prepare(&exp, &fmus, resolved, &options).unwrap();
    let mut writer = CsvWriter::create(csv).unwrap();
    let result = runner::execute(&mut prepared, &mut [&mut writer as &mut dyn Observer]);
    drop(writer);
    drop(prepared); // frees the instances: the adapter says bye
    let values = result.map_err(|e| e.to_string()).and_then(|_| {
        let v = experiment::metric_values(csv, &metrics)?;
        Ok(metrics.iter().map(|m| m.name.clone()).zip(v).collect())
    });
    (values, csv.to_path_buf())
}

fn metric(m: &[(String, f64)], name: &str) -> f64 {
    m.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("{name}"))
        .1
}

/// Measured: jump height 0.2004 m through UDP against 0.1984 m in one master, peak
/// force 20.27 N against 20.09 N. They are not bit-identical: the master starts the
/// robot at the jumper's initial tip pose in one case and the emulator at the first
/// command in the other, and the adapter's reply timing shifts the force by one
/// exchange at the start. Within 3 % for the height and 5 % for the peak force.
#[test]
fn the_jump_through_the_emulator_agrees_with_the_simulated_robot() {
    packaged();
    let dir = std::env::temp_dir().join(format!("hardware-loop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (mut child, port) = emulator(&["--once"]);
    let (live, _) = run(
        "rh_emulator.toml",
        &[format!("robot.robot.port={port}")],
        &dir.join("live.csv"),
    );
    let status = child.wait().unwrap();
    let live = live.unwrap();
    assert!(status.success(), "the emulator ended with {status}");
    let (sim, _) = run("rh_1ms.toml", &[], &dir.join("sim.csv"));
    let sim = sim.unwrap();
    for (name, tolerance) in [
        ("jump_height_m", 0.03),
        ("peak_ground_force_N", 0.05),
        ("takeoff_velocity_m_s", 0.03),
    ] {
        let (a, b) = (metric(&live, name), metric(&sim, name));
        eprintln!(
            "{name}: through UDP {a:.5}, simulated robot {b:.5} ({:+.2} %)",
            100.0 * (a / b - 1.0)
        );
        assert!((a / b - 1.0).abs() < tolerance, "{name}: {a} vs {b}");
    }
    assert_eq!(metric(&live, "losses"), 0.0);
    let rtt = metric(&live, "round_trip_last_s");
    assert!(rtt > 0.0 && rtt < 0.05, "{rtt}");
}

/// The robot dies mid-run (a 2 s run, killed after 0.6 s of wall time): the adapter
/// reports it within its loss limit (10 replies of 50 ms), the run stops with an error
/// naming the link, and the results file holds every row up to then.
#[test]
fn a_robot_that_dies_mid_run_stops_the_run_cleanly() {
    packaged();
    let dir = std::env::temp_dir().join(format!("hardware-loop-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (mut child, port) = emulator(&[]);
    let pid = child.id();
    let killer = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(600));
        let _ = Command::new("kill").arg("-9").arg(pid.to_string()).status();
    });
    let sets = [format!("robot.robot.port={port}"), "stop=2.0".to_string()];
    let (result, csv) = run("rh_emulator.toml", &sets, &dir.join("killed.csv"));
    killer.join().unwrap();
    let _ = child.wait();
    let e = result.unwrap_err();
    eprintln!("{e}");
    assert!(
        e.contains("the robot link") && e.contains("replies lost in a row"),
        "{e}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert!(rows.len() > 2 && rows.len() < 2002, "{} rows", rows.len());
    let width = rows[0].split(',').count();
    assert!(
        rows.iter().all(|r| r.split(',').count() == width),
        "every row complete"
    );
}

/// The master dies mid-run (here: a link that stops sending without a bye): the
/// emulator's watchdog stops the robot within its set time (50 ms, plus the 10 ms
/// slices of its loop) and says so.
#[test]
fn a_master_that_dies_mid_run_is_caught_by_the_watchdog() {
    use hardware_adapter::link::{LossLimits, RobotLink, Waiting};
    use hardware_adapter::rigs::MANIPULATOR;
    packaged();
    let (mut child, port) = emulator(&["--watchdog", "0.05"]);
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send((std::time::Instant::now(), line));
        }
    });
    let robot: std::net::SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let (mut link, _) = RobotLink::connect(
        "127.0.0.1:0".parse().unwrap(),
        robot,
        &MANIPULATOR,
        1e-3,
        1.0,
        std::time::Duration::from_secs(5),
        LossLimits::default(),
    )
    .unwrap();
    let waiting = Waiting {
        timeout: std::time::Duration::from_secs(1),
        busy_poll: false,
    };
    for _ in 0..20 {
        assert!(matches!(
            link.exchange(&[0.0; 12], waiting).unwrap(),
            hardware_adapter::link::Exchange::Reply { .. }
        ));
    }
    let silent = std::time::Instant::now();
    std::mem::forget(link); // no bye: the master is gone
    let (at, line) = rx
        .iter()
        .find(|(_, l)| l.contains("watchdog"))
        .expect("the emulator reports its watchdog");
    let after = at.duration_since(silent);
    eprintln!("{line} ({after:?} after the last command)");
    assert!(
        after >= std::time::Duration::from_millis(50)
            && after < std::time::Duration::from_millis(150),
        "{after:?}"
    );
    let _ = child.kill();
    let _ = child.wait();
}
