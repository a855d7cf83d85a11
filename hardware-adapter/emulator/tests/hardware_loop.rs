//! The two rigs' loops through the hardware path on loopback: the jumper FMU with
//! the `robot_adapter` FMU and, over UDP, the robot emulator's manipulator rig (the
//! manipulator and substrate FMUs); the frog FMU with the `aquarium_adapter` FMU and
//! the emulator's aquarium rig (the aquarium FMU). Each agrees with its pure
//! simulation (`rh_1ms.toml`, `swim.toml`: the same FMUs coupled in one master) at
//! 1 kHz and 10 kHz, lock-step and on the emulator's own real-time clock; faults
//! (5 % loss, corrupted replies, foreign datagrams, a robot or a master that dies,
//! an emergency stop) are counted, handled by policy, or stop the run cleanly with
//! the results up to then readable.
//!
//! These hold on a busy machine: lock-step results do not depend on timing, so the
//! lock-step runs wait up to [`LOCKSTEP_TIMEOUT`] for a reply (a reply held up by
//! the machine is not a loss), and the faults are held against what the emulator
//! says it injected (with a fixed seed) rather than against rates. What depends on
//! the wall clock (the emulator's own real-time loop against the simulation, the
//! watchdog's latency) is in the `#[ignore]`d real-time checks, which
//! `scripts/realtime-check.sh` runs on a quiet machine.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;

use cosim_core::experiment::Experiment;
use cosim_core::observer::CsvWriter;
use cosim_core::{Replay, SessionOptions, Setup};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

fn packaged() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        fmu_package::packaged_or_package_all(&root(), fmu_package::Toolchain::Portable)
            .unwrap_or_else(|e| panic!("{e}"));
    });
}

/// Starts the emulator on a free loopback port and waits until it listens.
/// A started emulator, stopped when dropped: a test that fails (a panic between
/// start and finish) leaves no busy-polling emulator behind.
struct Emulator(Child);

impl std::ops::Deref for Emulator {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Emulator {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

fn emulator(extra: &[&str]) -> (Emulator, u16) {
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
        // A watchdog of 30 s unless the test sets its own: a busy machine can hold
        // the master up for more than the default 0.1 s between two commands, and
        // the watchdog then (rightly) ends the session.
        .args(if extra.contains(&"--watchdog") {
            &[][..]
        } else {
            &["--watchdog", "30"][..]
        })
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stderr.as_mut().unwrap())
        .read_line(&mut line)
        .unwrap();
    let child = Emulator(child);
    assert!(line.contains(&format!("on 127.0.0.1:{port}")), "{line}");
    (child, port)
}

/// A run's metrics by name, or why it failed.
type Metrics = Result<Vec<(String, f64)>, String>;

/// An experiment, the instance it talks to the emulator through, the emulator's
/// arguments and the experiment file's text replacements.
type Case<'a> = (&'a str, &'a str, Vec<&'a str>, Vec<(&'a str, &'a str)>);

/// The loops pace themselves and the emulators spin: one at a time on 2 cores.
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// An experiment file of `experiments/` with text replacements (each must apply).
fn variant(file: &str, replace: &[(&str, &str)]) -> Experiment {
    let path = root().join("experiments").join(file);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (from, to) in replace {
        assert!(text.contains(from), "{file} has no {from:?}");
        text = text.replacen(from, to, 1);
    }
    cosim_file::from_toml(&text, &path).unwrap().experiment
}

/// Waits for an emulator started with `--once` to end (the master's bye ends it), at
/// most 30 s: then it is killed and the test fails with what it said.
fn finish(mut child: Emulator) -> String {
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > std::time::Duration::from_secs(30) {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let mut log = String::new();
    if let Some(e) = child.stderr.as_mut() {
        let _ = std::io::Read::read_to_string(e, &mut log);
    }
    match status {
        Some(s) if s.success() => log,
        Some(s) => panic!("the emulator ended with {s}: {log}"),
        None => panic!("the emulator did not end within 30 s (no bye?): {log}"),
    }
}

/// Runs an experiment file with overrides; returns its metrics (or the error) and the CSV.
fn run(file: &str, sets: &[String], csv: &Path) -> (Result<Vec<(String, f64)>, String>, PathBuf) {
    let exp = cosim_file::load_experiment(&root().join("experiments").join(file)).unwrap();
    run_exp(exp, sets, csv)
}

fn run_exp(
    exp: Experiment,
    sets: &[String],
    csv: &Path,
) -> (Result<Vec<(String, f64)>, String>, PathBuf) {
    let (values, _) = run_recorded(exp, sets, csv, Vec::new());
    (values, csv.to_path_buf())
}

/// How long a lock-step run waits for a reply (the adapter's longest): on a busy
/// machine a reply can take milliseconds, and a timeout would make a loss (and
/// another result) out of what is only a slow machine.
const LOCKSTEP_TIMEOUT: &str = "reply_timeout=1";

/// `instance.reply_timeout=1`.
fn patient(instance: &str) -> String {
    format!("{instance}.{LOCKSTEP_TIMEOUT}")
}

/// Applies a `--set`; a [`patient`] one also turns the instance's reply deadline off
/// (an experiment file may set one), so that only the timeout applies.
fn apply_patiently(exp: &mut Experiment, set: &str) {
    cosim_file::apply_set(exp, set).unwrap();
    if let Some(instance) = set.strip_suffix(&format!(".{LOCKSTEP_TIMEOUT}")) {
        cosim_file::apply_set(exp, &format!("{instance}.reply_deadline=0")).unwrap();
    }
}

/// A count from an emulator's log at its bye (`name: N`, the last one said).
fn count_in(log: &str, name: &str) -> u64 {
    let key = format!("{name}: ");
    log.rsplit(key.as_str())
        .next()
        .filter(|_| log.contains(key.as_str()))
        .and_then(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no {name} count in the emulator's log: {log}"))
}

fn metric(m: &[(String, f64)], name: &str) -> f64 {
    m.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("{name}"))
        .1
}

/// Measured: jump height 0.1825 m through UDP against 0.1862 m in one master. They
/// are not bit-identical: the master starts the robot at the jumper's initial tip
/// pose in one case and the emulator at the first command in the other, and the
/// adapter's reply timing shifts the force by one exchange at the start. Within 3 %
/// for the height, the take-off velocity and the muscle work at take-off. (Not the
/// peak ground force: through the robot it is a spike at take-off, when the knee
/// reaches its limit, and moves by 2.4 % when the start height moves by 1 um.)
#[test]
fn the_jump_through_the_emulator_agrees_with_the_simulated_robot() {
    let _one = serial();
    packaged();
    let dir = std::env::temp_dir().join(format!("hardware-loop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (child, port) = emulator(&["--once"]);
    let (live, _) = run(
        "rh_emulator.toml",
        &[format!("robot.robot.port={port}"), patient("robot")],
        &dir.join("live.csv"),
    );
    finish(child);
    let live = live.unwrap();
    let (sim, _) = run("rh_1ms.toml", &[], &dir.join("sim.csv"));
    let sim = sim.unwrap();
    for (name, tolerance) in [
        ("jump_height_m", 0.03),
        ("work_total_J", 0.03),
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
    assert!(rtt > 0.0 && rtt < 1.0, "{rtt}");
}

/// The robot dies mid-run: in a 2 s run (2000 steps) the emulator exits at its
/// 301st command, as a robot that loses power (no reply, no bye). Every step from
/// then on is lost; the adapter fails the step past its loss limit (20 in a row),
/// naming the link, and the results file holds every row up to then, each complete:
/// 300 answered steps, then the lost ones.
#[test]
fn a_robot_that_dies_mid_run_stops_the_run_cleanly() {
    let _one = serial();
    packaged();
    let dir = temp_dir("kill");
    let (mut child, port) = emulator(&["--die-after", "300"]);
    let sets = [format!("robot.robot.port={port}"), "stop=2.0".to_string()];
    let (result, csv) = run("rh_emulator.toml", &sets, &dir.join("killed.csv"));
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(3), "the emulator died as told");
    let e = result.unwrap_err();
    eprintln!("{e}");
    assert!(
        e.contains("the robot link") && e.contains("21 replies lost in a row (limit 20)"),
        "{e}"
    );
    let t = table(&csv);
    let width = t.0.len();
    assert!(t.1.iter().all(|r| r.len() == width), "every row complete");
    let on_time = column(&t, "robot.link.on_time");
    let losses = column(&t, "robot.link.losses");
    assert_eq!(*on_time.last().unwrap(), 300.0, "300 commands answered");
    assert_eq!(
        *losses.last().unwrap(),
        20.0,
        "the rows of the steps lost within the limit"
    );
    // Row 0 is the start; row k the end of step k - 1: the 300 answered steps, then
    // the 20 lost ones, the 21st failing.
    assert_eq!(t.1.len(), 1 + 300 + 20, "rows up to the failing step");
    assert!(losses[..=300].iter().all(|l| *l == 0.0));
}

/// The master dies mid-run (here: a link that stops sending without a bye) with
/// the emulator's watchdog at `watchdog` (s): how long after the last command the
/// emulator said it stopped the robot (at most 10 s, else the test fails).
fn watchdog_after_the_master_dies(watchdog: &str) -> std::time::Duration {
    let (mut child, port) = emulator(&["--watchdog", watchdog]);
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send((std::time::Instant::now(), line));
        }
    });
    let mut link = bare_link(port);
    // Taken before the last command leaves: the watchdog counts from its arrival.
    let mut silent = std::time::Instant::now();
    for _ in 0..20 {
        silent = std::time::Instant::now();
        status_of(&mut link, &[0.0; 12]);
    }
    std::mem::forget(link); // no bye: the master is gone
    let (at, line) = loop {
        match rx.recv_timeout(std::time::Duration::from_secs(10)) {
            Ok((at, line)) if line.contains("watchdog") => break (at, line),
            Ok(_) => continue,
            Err(e) => panic!("the emulator did not report its watchdog within 10 s: {e}"),
        }
    };
    let after = at.duration_since(silent);
    eprintln!("{line} ({after:?} after the last command)");
    after
}

/// The emulator's watchdog stops the robot when the master dies, and never before
/// its time (1 s: no stall of a busy machine between the master's exchanges is that
/// long) has passed without a command.
#[test]
fn a_master_that_dies_mid_run_is_caught_by_the_watchdog() {
    let _one = serial();
    packaged();
    let after = watchdog_after_the_master_dies("1");
    assert!(after >= std::time::Duration::from_secs(1), "{after:?}");
}

/// Real-time check (a quiet machine): the watchdog stops the robot within its time
/// plus the 10 ms slices of the emulator's loop (and what the OS adds: bound 150 ms).
#[test]
#[ignore = "a wall-clock figure: scripts/realtime-check.sh runs it on a quiet machine"]
fn realtime_the_watchdog_stops_the_robot_within_its_time() {
    let _one = serial();
    packaged();
    let after = watchdog_after_the_master_dies("0.05");
    assert!(
        after >= std::time::Duration::from_millis(50)
            && after < std::time::Duration::from_millis(150),
        "{after:?}"
    );
}

/// A results file: its column names (without units) and rows.
fn table(csv: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let r = cosim_core::observer::Results::read(csv).unwrap();
    (r.columns.into_iter().map(|c| c.name).collect(), r.rows)
}

fn column(t: &(Vec<String>, Vec<Vec<f64>>), name: &str) -> Vec<f64> {
    let i =
        t.0.iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", t.0));
    t.1.iter().map(|r| r[i]).collect()
}

fn compare(live: &[(String, f64)], sim: &[(String, f64)], tolerances: &[(&str, f64)]) {
    for (name, tolerance) in tolerances {
        let (a, b) = (metric(live, name), metric(sim, name));
        eprintln!(
            "{name}: through UDP {a:.6}, simulated {b:.6} ({:+.3} %)",
            100.0 * (a / b - 1.0)
        );
        assert!((a / b - 1.0).abs() < *tolerance, "{name}: {a} vs {b}");
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hardware-loop-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The jump through the adapter at 10 kHz (`rh_emulator.toml` with a 0.1 ms step,
/// busy-polling), run against the emulator on `port`.
fn jump_through_udp_at_10_khz(port: u16, csv: &Path) -> Result<Vec<(String, f64)>, String> {
    let exp = variant(
        "rh_emulator.toml",
        &[
            ("step = 1e-3", "step = 1e-4"),
            ("tolerance = 2e-4", "tolerance = 5e-5"),
        ],
    );
    let sets = [
        format!("robot.robot.port={port}"),
        "robot.busy_poll=true".into(),
        patient("robot"),
    ];
    run_exp(exp, &sets, csv).0
}

/// The same jump with the simulated robot (`rh_1ms.toml`, the jumper exchanging
/// every 0.1 ms).
fn simulated_jump_at_10_khz(csv: &Path) -> Vec<(String, f64)> {
    let mut sim = variant("rh_1ms.toml", &[]);
    sim.instances.get_mut("jumper").unwrap().step = Some(1e-4);
    run_exp(sim, &[], csv).0.unwrap()
}

/// The jump at 10 kHz: the jumper exchanges with the robot every 0.1 ms (paced,
/// both sides busy-polling), against `rh_1ms.toml` with the jumper's exchange at
/// 0.1 ms. Measured: height 0.1802 vs 0.1806 m (-0.2 %). The muscle work at take-off
/// is compared rather than the peak ground force, a spike at take-off that moves by
/// 2.4 % when the start height moves by 1 um (measured: 7 % apart here).
#[test]
fn the_jump_at_10_khz_through_the_emulator_agrees_with_the_simulated_robot() {
    let _one = serial();
    packaged();
    let dir = temp_dir("jump10k");
    let (child, port) = emulator(&["--once", "--busy-poll"]);
    let live = jump_through_udp_at_10_khz(port, &dir.join("live.csv"));
    finish(child);
    let live = live.unwrap();
    let sim = simulated_jump_at_10_khz(&dir.join("sim.csv"));
    compare(
        &live,
        &sim,
        &[
            ("jump_height_m", 0.03),
            ("work_total_J", 0.03),
            ("takeoff_velocity_m_s", 0.03),
        ],
    );
    assert_eq!(metric(&live, "losses"), 0.0);
}

/// The swim through the aquarium rig at 10 kHz (its loop period, docs/rigs-and-protocols.md),
/// lock-step, paced at real time, against `swim.toml` (the virtual aquarium in the
/// master): the same exchange, so the same swim up to the adapter's zero outputs
/// before its first reply (the muscle is off then). Measured: impulse, peak
/// shortening velocity, distance and thrust equal to 1e-4 or better.
#[test]
fn the_swim_at_10_khz_through_the_aquarium_rig_agrees_with_the_virtual_aquarium() {
    let _one = serial();
    packaged();
    let dir = temp_dir("swim10k");
    let (child, port) = emulator(&["--rig", "aquarium", "--once", "--busy-poll"]);
    let (live, _) = run(
        "swim_emulator.toml",
        &[format!("water.robot.port={port}"), patient("water")],
        &dir.join("live.csv"),
    );
    finish(child);
    let live = live.unwrap();
    let (sim, _) = run("swim.toml", &[], &dir.join("sim.csv"));
    compare(
        &live,
        &sim.unwrap(),
        &[
            ("muscle_impulse_N_s", 1e-3),
            ("peak_shortening_velocity_Lo_s", 1e-3),
            ("thrust_impulse_N_s", 1e-3),
            ("peak_velocity_m_s", 1e-3),
            ("distance_m", 1e-3),
            ("efficiency", 1e-3),
        ],
    );
    assert_eq!(metric(&live, "losses"), 0.0);
}

/// The swim at 1 kHz both ways (a 1 ms exchange, ten times the rig's period).
#[test]
fn the_swim_at_1_khz_through_the_aquarium_rig_agrees_with_the_virtual_aquarium() {
    let _one = serial();
    packaged();
    let dir = temp_dir("swim1k");
    let (child, port) = emulator(&["--rig", "aquarium", "--once"]);
    let live = variant(
        "swim_emulator.toml",
        &[
            ("step = 1e-4", "step = 1e-3"),
            ("tolerance = 5e-5", "tolerance = 2e-4"),
        ],
    );
    let (live, _) = run_exp(
        live,
        &[
            format!("water.robot.port={port}"),
            "water.busy_poll=false".into(),
            patient("water"),
        ],
        &dir.join("live.csv"),
    );
    finish(child);
    let live = live.unwrap();
    let sim = variant("swim.toml", &[("step = 1e-4", "step = 1e-3")]);
    let (sim, _) = run_exp(sim, &[], &dir.join("sim.csv"));
    compare(
        &live,
        &sim.unwrap(),
        &[
            ("muscle_impulse_N_s", 1e-3),
            ("thrust_impulse_N_s", 1e-3),
            ("distance_m", 1e-3),
        ],
    );
}

/// Real-time check (a quiet machine): both rigs on the emulator's own real-time
/// clock (its 10 kHz loop on the wall clock, as a real controller), exchanging at
/// 10 kHz: a reply is the rig's newest
/// state, not its state a full exchange later as in lock-step, so the loop carries
/// up to one period (0.1 ms) more delay than the simulation it is compared with.
/// That delay feeds energy into the jump, as a slower exchange does in simulation
/// (rh_50us -> rh_1ms), and how much depends on the phase of the two clocks and on
/// the machine's stalls: measured -2.3 % to +11.4 % in the jump height at 10 kHz
/// over six runs (bound 20 %; the lock-step tests are the tight comparison). The
/// emulator's loop must have kept real time (its tick count). The swim measured +0.03 % on a quiet machine and -3.0 % while the
/// shared machine stalled (its hypervisor took the CPUs for milliseconds: the rig
/// runs on in real time while the master is late, as a real one would; bound 5 %).
/// At 1 kHz the extra millisecond gave +1 % to +19 % over runs, depending on the
/// phase of the two clocks: the reverse-haptics loop wants the fast exchange.
#[test]
#[ignore = "wall-clock dependent: scripts/realtime-check.sh runs it on a quiet machine"]
fn realtime_both_rigs_on_the_emulators_real_time_clock_agree_with_the_simulations() {
    let _one = serial();
    packaged();
    let dir = temp_dir("realtime");
    let (child, port) = emulator(&["--once", "--clock", "realtime"]);
    let live = jump_through_udp_at_10_khz(port, &dir.join("jump.csv"));
    let log = finish(child);
    let sim = simulated_jump_at_10_khz(&dir.join("jump_sim.csv"));
    eprintln!("{log}");
    // The rig kept its own time: one 0.1 ms tick per 0.1 ms of the 0.2 s run (2000),
    // a few more during the handshake.
    let ticks: f64 = log
        .split("real-time loop: ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no tick count in the emulator's log: {log}"));
    assert!(
        ticks >= 0.97 * 2000.0,
        "the rig's loop ran {ticks} ticks for 0.2 s"
    );
    compare(
        &live.unwrap(),
        &sim,
        &[("jump_height_m", 0.20), ("takeoff_velocity_m_s", 0.10)],
    );
    let (child, port) = emulator(&["--rig", "aquarium", "--once", "--clock", "realtime"]);
    let (live, _) = run(
        "swim_emulator.toml",
        &[format!("water.robot.port={port}")],
        &dir.join("swim.csv"),
    );
    finish(child);
    let (sim, _) = run("swim.toml", &[], &dir.join("swim_sim.csv"));
    compare(
        &live.unwrap(),
        &sim.unwrap(),
        &[
            ("muscle_impulse_N_s", 0.05),
            ("distance_m", 0.05),
            ("peak_velocity_m_s", 0.05),
        ],
    );
}

/// Checks a run's lost steps against the loss policies: at a step whose reply was
/// lost (its `link.losses` went up), a decaying channel is the previous output times
/// exp(-h / tau) and an extrapolated one is on the line through the two replies
/// before (when the two steps before were received).
fn check_policies(
    t: &(Vec<String>, Vec<Vec<f64>>),
    decaying: &str,
    extrapolated: &str,
    h: f64,
    tau: f64,
) -> usize {
    let losses = column(
        t,
        &format!("{}.link.losses", decaying.split('.').next().unwrap()),
    );
    let (d, e) = (column(t, decaying), column(t, extrapolated));
    let mut checked = 0;
    for k in 3..losses.len() {
        let lost = losses[k] > losses[k - 1];
        let clean_before = losses[k - 1] == losses[k - 2] && losses[k - 2] == losses[k - 3];
        if lost {
            let want = d[k - 1] * (-h / tau).exp();
            assert!(
                (d[k] - want).abs() <= 1e-12 * want.abs().max(1.0),
                "row {k}: {decaying} {} vs decayed {want}",
                d[k]
            );
            if clean_before {
                let want = 2.0 * e[k - 1] - e[k - 2];
                assert!(
                    (e[k] - want).abs() <= 1e-9 * want.abs().max(1.0),
                    "row {k}: {extrapolated} {} vs extrapolated {want}",
                    e[k]
                );
                checked += 1;
            }
        }
    }
    checked
}

/// Holds a lossy run's counts against what the emulator injected: every exchange
/// is on time or lost, every dropped reply is a loss, and a loss the emulator did
/// not make is a reply that came after its timeout (a slow machine), which arrives
/// in a later step and is counted late (the last step's may never arrive).
fn check_losses(
    t: &(Vec<String>, Vec<Vec<f64>>),
    instance: &str,
    steps: f64,
    injected: u64,
) -> f64 {
    let last = |name: &str| {
        *column(t, &format!("{instance}.link.{name}"))
            .last()
            .unwrap()
    };
    let (on_time, losses, late) = (last("on_time"), last("losses"), last("late"));
    let injected = injected as f64;
    eprintln!(
        "{instance}: {losses} of {steps} replies lost, {injected} dropped by the emulator, {late} late"
    );
    assert_eq!(
        on_time + losses,
        steps,
        "every exchange is on time or counted lost"
    );
    assert!(losses >= injected, "every dropped reply is a loss");
    assert!(
        losses <= injected + late + 1.0,
        "the other losses came late"
    );
    losses
}

/// 5 % of the replies lost (the emulator drops them): the runs complete, every loss
/// is counted, and at each lost step the forces decay and the kinematics
/// extrapolate, as the adapter's default policies say. Both rigs. The reply
/// timeout is the experiments' (a dropped reply costs it); a reply the machine held
/// up longer is one more loss, handled the same way.
#[test]
fn five_percent_loss_completes_with_the_losses_counted_and_the_policies_applied() {
    let _one = serial();
    packaged();
    let dir = temp_dir("loss");
    let (child, port) = emulator(&["--once", "--loss", "0.05"]);
    let (jump, csv) = run(
        "rh_emulator.toml",
        &[format!("robot.robot.port={port}")],
        &dir.join("jump.csv"),
    );
    let log = finish(child);
    let jump = jump.unwrap();
    let t = table(&csv);
    let dropped = count_in(&log, "dropped");
    eprintln!("jump: height {}", metric(&jump, "jump_height_m"));
    // 200 replies at 5 %: 10 expected (a fixed seed: the same every run).
    assert!(
        (3..=20).contains(&dropped),
        "{dropped} dropped of 200 at 5 %"
    );
    let losses = check_losses(&t, "robot", 200.0, dropped);
    assert_eq!(losses, metric(&jump, "losses"));
    let checked = check_policies(&t, "robot.wrench.fz", "robot.ee.x", 1e-3, 2e-3);
    eprintln!("{checked} extrapolations checked");
    // Most losses come after two received steps (isolated at 5 %).
    assert!(
        checked as f64 >= 0.5 * losses,
        "{checked} of {losses} checked"
    );
    // Neither side busy-polls here: on a machine with other CPU-bound work a
    // spinning receiver is only one more of them and waits for its time slice (ms),
    // where a sleeping one is woken at once. 20 ms for a reply (ten times the
    // experiment's): the 125 or so dropped cost 2.5 s, and a machine that holds a
    // reply up for milliseconds makes few extra losses.
    let (child, port) = emulator(&["--rig", "aquarium", "--once", "--loss", "0.05"]);
    let (swim, csv) = run(
        "swim_emulator.toml",
        &[
            format!("water.robot.port={port}"),
            "water.reply_timeout=0.02".into(),
            "water.reply_deadline=0".into(),
            "water.busy_poll=false".into(),
        ],
        &dir.join("swim.csv"),
    );
    let log = finish(child);
    let swim = swim.unwrap();
    let dropped = count_in(&log, "dropped");
    eprintln!("swim: impulse {}", metric(&swim, "muscle_impulse_N_s"));
    // 2500 replies at 5 %: 125 expected.
    assert!(
        (75..=180).contains(&dropped),
        "{dropped} dropped of 2500 at 5 %"
    );
    let t = table(&csv);
    check_losses(&t, "water", 2500.0, dropped);
    let checked = check_policies(&t, "water.F_normal", "water.theta", 1e-4, 2e-3);
    eprintln!("swim: {checked} extrapolations checked");
    assert!(checked > 50, "{checked} extrapolations checked");
    let (sim, _) = run("swim.toml", &[], &dir.join("swim_sim.csv"));
    compare(
        &swim,
        &sim.unwrap(),
        &[("muscle_impulse_N_s", 0.05), ("distance_m", 0.05)],
    );
}

/// Corrupted replies (the emulator flips a bit in 5 % of them) and random datagrams
/// from another address sent to both sides during the run: all are refused and
/// counted (as many corrupted as the emulator says it corrupted), a corrupted reply
/// is a loss handled by its policy, and neither side crashes; the jump completes.
#[test]
fn corrupted_and_foreign_datagrams_are_refused_and_counted_by_both_sides() {
    let _one = serial();
    packaged();
    let dir = temp_dir("corrupt");
    let (child, port) = emulator(&["--once", "--corrupt", "0.05"]);
    let adapter_port = {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let spammer = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut x = 0x9e37_79b9_7f4a_7c15u64;
            let mut sent = 0;
            use hardware_adapter::protocol::{self, FRAME_LEN, Frame, Message};
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let mut frame = [0u8; FRAME_LEN];
                for b in frame.iter_mut() {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    *b = x as u8;
                }
                // Half of them start like a real frame (magic, version 2, a reply);
                // every fourth is a valid command of a made-up session.
                if sent % 2 == 0 {
                    frame[..7].copy_from_slice(&[b'R', b'H', b'A', b'P', 2, 0, 5]);
                }
                if sent % 4 == 1 {
                    frame = protocol::encode(&Frame {
                        sequence: x as u32,
                        echo: 0,
                        timestamp_ns: 0,
                        session: x | 1,
                        message: Message::Command {
                            values: [0.01; 12],
                            step_ns: 0,
                        },
                    })
                    .unwrap();
                }
                let len = if sent % 3 == 0 || sent % 4 == 1 {
                    FRAME_LEN
                } else {
                    (x % 200) as usize
                };
                let _ = s.send_to(&frame[..len.min(FRAME_LEN)], ("127.0.0.1", port));
                let _ = s.send_to(&frame[..len.min(FRAME_LEN)], ("127.0.0.1", adapter_port));
                sent += 1;
                std::thread::sleep(std::time::Duration::from_micros(500));
            }
            sent
        })
    };
    let (jump, csv) = run(
        "rh_emulator.toml",
        &[
            format!("robot.robot.port={port}"),
            format!("robot.local.address=127.0.0.1:{adapter_port}"),
        ],
        &dir.join("jump.csv"),
    );
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let sent = spammer.join().unwrap();
    let emulator_log = finish(child);
    let jump = jump.unwrap();
    let t = table(&csv);
    let refused = *column(&t, "robot.link.refused").last().unwrap();
    let corrupted = *column(&t, "robot.link.corrupted").last().unwrap();
    let foreign = *column(&t, "robot.link.foreign").last().unwrap();
    let injected = count_in(&emulator_log, "corrupted") as f64;
    eprintln!(
        "the emulator corrupted {injected} replies; the adapter counted {corrupted} corrupted replies and {foreign} foreign datagrams"
    );
    // 200 replies at 5 %: 10 expected (a fixed seed).
    assert!(
        (3.0..=20.0).contains(&injected),
        "{injected} corrupted of 200"
    );
    // Each corrupted reply is refused (the last one may come after the adapter's
    // last wait, on a slow machine) and its step is a loss.
    assert!(
        corrupted == injected || corrupted == injected - 1.0,
        "{corrupted} refused as corrupted, {injected} corrupted"
    );
    let losses = check_losses(&t, "robot", 200.0, injected as u64);
    // The spammer sends one datagram every 0.5 ms (more slowly on a busy machine)
    // for the whole run (0.2 s paced, and before and after it): the adapter's socket
    // saw and refused many of them, and no more than were sent.
    assert!(
        foreign >= 10.0 && foreign <= sent as f64,
        "{foreign} foreign of {sent} sent"
    );
    assert_eq!(refused, corrupted + foreign, "every refusal is of one kind");
    eprintln!(
        "{sent} foreign datagrams to each side; the adapter refused {refused}, lost {losses}; emulator: {emulator_log}"
    );
    assert!(
        count_in(&emulator_log, "foreign") > 0,
        "the emulator refused the foreign datagrams: {emulator_log}"
    );
    // The robot moved for the master's 200 commands only.
    assert!(
        emulator_log.contains("; 200 commands,"),
        "the robot served other commands than the master's: {emulator_log}"
    );
    assert!(metric(&jump, "jump_height_m") > 0.1);
}

/// Safety: a force beyond the emulator's limit engages its emergency stop; the
/// adapter fails the step naming it and the results up to then are readable. A
/// workspace limit clips the target and sets the status's limit bit.
#[test]
fn the_emergency_stop_and_the_workspace_limit_reach_the_master() {
    let _one = serial();
    packaged();
    let dir = temp_dir("estop");
    let (mut child, port) = emulator(&["--once", "--force-limit", "8"]);
    let (result, csv) = run(
        "rh_emulator.toml",
        &[format!("robot.robot.port={port}"), patient("robot")],
        &dir.join("estop.csv"),
    );
    let _ = child.wait();
    let e = result.unwrap_err();
    eprintln!("{e}");
    assert!(e.contains("emergency stop is engaged"), "{e}");
    let t = table(&csv);
    assert!(t.1.len() > 10 && t.1.len() < 201, "{} rows", t.1.len());
    let (child, port) = emulator(&["--once", "--workspace=-0.25,0.25,-0.05,0.02"]);
    let (result, csv) = run(
        "rh_emulator.toml",
        &[format!("robot.robot.port={port}"), patient("robot")],
        &dir.join("limit.csv"),
    );
    finish(child);
    result.unwrap();
    let status = column(&table(&csv), "robot.robot.status");
    let limited = status.iter().filter(|s| **s == 3.0).count();
    eprintln!("{limited} of {} steps with the limit bit", status.len());
    assert!(limited > 10, "the jump leaves the 2 cm box: {status:?}");
    assert_eq!(status[1], 1.0, "ok while in the box");
}

/// A run (live, or replaying `replays`) that writes its hardware recordings beside
/// the results, as `cosim run` does; returns the metrics (or the error) and the
/// files written.
fn run_recorded(
    mut exp: Experiment,
    sets: &[String],
    csv: &Path,
    replays: Vec<Replay>,
) -> (Metrics, Vec<(String, PathBuf)>) {
    for s in sets {
        apply_patiently(&mut exp, s);
    }
    // The tests start the emulators themselves (with their ports and faults).
    let options = SessionOptions {
        cache_dir: std::env::temp_dir().join("hardware-loop-cache"),
        replays,
        companions: false,
        ..SessionOptions::default()
    };
    let mut session = Setup::new(&exp, &options).unwrap().session().unwrap();
    session.observe(Box::new(CsvWriter::create(csv).unwrap()));
    session.run_files_beside(csv).unwrap();
    let result = session.run();
    let files = session.write_run_files(csv, result.is_ok()).unwrap();
    // Frees the instances: the adapter says bye.
    drop(session);
    if let Err(e) = &result {
        eprintln!("the run failed: {e}");
    }
    (result.map(|s| s.metrics).map_err(|e| e.to_string()), files)
}

fn recording_of(files: &[(String, PathBuf)], instance: &str) -> PathBuf {
    files
        .iter()
        .map(|(_, p)| p.clone())
        .find(|p| {
            p.to_string_lossy()
                .ends_with(&format!(".{instance}.recording.csv"))
        })
        .unwrap_or_else(|| panic!("no recording of {instance} in {files:?}"))
}

/// Record, then replay: the live run through the emulator records everything the
/// adapter received (with timestamps); the replay swaps the adapter for the
/// recording, runs offline (no emulator) and gives the live run's results file
/// byte for byte. Both rigs; the jump in measured-interval mode against the
/// emulator's own real-time clock (the real rig's arrangement: the steps are the
/// measured wall intervals, and the replay takes the same variable steps).
#[test]
fn record_then_replay_reproduces_the_live_runs_results() {
    let _one = serial();
    packaged();
    let dir = temp_dir("replay");
    let cases: [Case; 2] = [
        (
            "rh_emulator.toml",
            "robot",
            vec!["--once", "--clock", "realtime"],
            vec![(
                "on_missed = \"warn\"\ntolerance = 2e-4",
                "mode = \"measured\"",
            )],
        ),
        (
            "swim_emulator.toml",
            "water",
            vec!["--rig", "aquarium", "--once", "--busy-poll"],
            vec![],
        ),
    ];
    for (file, instance, args, replace) in cases {
        let (child, port) = emulator(&args);
        let live_csv = dir.join(format!("{instance}-live.csv"));
        let (live, files) = run_recorded(
            variant(file, &replace),
            &[format!("{instance}.robot.port={port}"), patient(instance)],
            &live_csv,
            vec![],
        );
        finish(child);
        live.unwrap();
        let recording = recording_of(&files, instance);
        let replay_csv = dir.join(format!("{instance}-replay.csv"));
        let (replayed, _) = run_recorded(
            variant(file, &replace),
            &[],
            &replay_csv,
            vec![Replay {
                instance: instance.into(),
                recording: cosim_core::recording::Recording::read(&recording).unwrap(),
            }],
        );
        replayed.unwrap();
        let (a, b) = (
            std::fs::read(&live_csv).unwrap(),
            std::fs::read(&replay_csv).unwrap(),
        );
        let rows = a.iter().filter(|c| **c == b'\n').count();
        eprintln!(
            "{file}: live and replay results {} and {} bytes, {rows} rows",
            a.len(),
            b.len()
        );
        // The swim is on the grid (2500 steps); the measured-interval jump's steps
        // are as long as the machine made the exchanges, at most max_step (10 ms).
        let least = if instance == "robot" { 20 } else { 2500 };
        assert!(rows > least, "{rows} rows");
        assert!(
            a == b,
            "{file}: the replay's results differ from the live run's"
        );
        if instance == "robot" {
            // Measured-interval mode: the steps were not all the nominal 1 ms.
            let t = column(&table(&live_csv), "time");
            let steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let off = steps.iter().filter(|h| (**h - 1e-3).abs() > 1e-6).count();
            eprintln!(
                "{off} of {} measured steps differ from 1 ms by over 1 us",
                steps.len()
            );
            assert!(off > 0, "measured-interval steps vary");
            assert!((t.last().unwrap() - 0.2).abs() < 1e-12, "it lands on stop");
        }
    }
}

/// The slow-down has one source, `[realtime] slowdown`: the adapter takes it from
/// there, and an adapter `slowdown` that disagrees is refused before anything runs.
#[test]
fn an_adapter_slowdown_that_disagrees_with_the_experiments_is_refused() {
    packaged();
    let mut exp = variant("rh_emulator.toml", &[]);
    cosim_file::apply_set(&mut exp, "robot.slowdown=20").unwrap();
    let options = SessionOptions {
        cache_dir: std::env::temp_dir().join("hardware-loop-cache"),
        ..SessionOptions::default()
    };
    let e = Setup::new(&exp, &options).err().unwrap().to_string();
    assert!(
        e.contains("instance 'robot': its parameter slowdown = Real(20.0) differs from [realtime] slowdown = 1"),
        "{e}"
    );
}

/// Connects a bare link (lock-step: timeouts that never fire) to the emulator.
fn bare_link(port: u16) -> hardware_adapter::link::RobotLink {
    hardware_adapter::link::RobotLink::connect(
        "127.0.0.1:0".parse().unwrap(),
        format!("127.0.0.1:{port}").parse().unwrap(),
        &hardware_adapter::rigs::MANIPULATOR,
        1e-3,
        1.0,
        std::time::Duration::from_secs(10),
        hardware_adapter::link::LossLimits::default(),
    )
    .unwrap()
    .0
}

const PATIENT: hardware_adapter::link::Waiting = hardware_adapter::link::Waiting {
    timeout: std::time::Duration::from_secs(10),
    busy_poll: false,
};

fn status_of(link: &mut hardware_adapter::link::RobotLink, command: &[f64; 12]) -> Status {
    match link.exchange(command, PATIENT).unwrap() {
        hardware_adapter::link::Exchange::Reply { status, .. } => status,
        hardware_adapter::link::Exchange::Lost => panic!("lost in lock-step"),
    }
}

use hardware_adapter::protocol::Status;

/// A finite command beyond the rig's rate limits (a pitch rate of 1e308, a speed
/// of 1000 m/s) never reaches the rig's model: it is refused (no ok bit, the limit
/// bit), counted, and the rig keeps its last command; the next valid command is
/// applied, no emergency stop, and the next session is served as usual.
#[test]
fn out_of_range_commands_are_refused_and_counted_never_a_fault() {
    let _one = serial();
    packaged();
    let (child, port) = emulator(&[]);
    let mut link = bare_link(port);
    // The foot tip 5 cm below the interface, at rest: a valid command.
    let mut good = [0.0; 12];
    good[1] = 0.05;
    for _ in 0..5 {
        assert!(status_of(&mut link, &good).has(Status::OK));
    }
    let mut bad = good;
    bad[5] = 1e308;
    let s = status_of(&mut link, &bad);
    assert!(!s.has(Status::OK) && s.has(Status::LIMIT), "{s}");
    let mut fast = good;
    fast[3] = 1000.0;
    let s = status_of(&mut link, &fast);
    assert!(!s.has(Status::OK) && s.has(Status::LIMIT), "{s}");
    for _ in 0..5 {
        let s = status_of(&mut link, &good);
        assert!(s.has(Status::OK) && !s.has(Status::EMERGENCY_STOP), "{s}");
    }
    link.bye().unwrap();
    drop(link);
    let mut again = bare_link(port);
    assert!(status_of(&mut again, &good).has(Status::OK));
    again.bye().unwrap();
    drop(again);
    std::thread::sleep(std::time::Duration::from_millis(200));
    let log = finish_running(child);
    assert!(
        log.contains("target.pitch_rate = 1e308 rad/s is beyond +-2000 rad/s"),
        "{log}"
    );
    assert!(log.contains("12 commands, refused: 2"), "{log}");
    assert!(!log.contains("fault"), "{log}");
}

/// Stops an emulator that serves sessions until killed and returns its log.
fn finish_running(mut child: Emulator) -> String {
    let _ = child.kill();
    let _ = child.wait();
    let mut log = String::new();
    if let Some(e) = child.stderr.as_mut() {
        let _ = std::io::Read::read_to_string(e, &mut log);
    }
    log
}

/// The master that started the emulator is gone and so is the emulator's stderr:
/// the emulator goes on serving (its log lines are lost, the robot is not), its
/// watchdog ends the session, and it exits normally (`--once`).
#[test]
fn the_emulator_survives_a_closed_stderr() {
    let _one = serial();
    packaged();
    let (mut child, port) = emulator(&["--once", "--watchdog", "1"]);
    drop(child.stderr.take()); // the read end closes: every write now fails (EPIPE)
    let mut link = bare_link(port);
    let mut good = [0.0; 12];
    good[1] = 0.05;
    for _ in 0..20 {
        assert!(status_of(&mut link, &good).has(Status::OK));
    }
    // The master goes silent: the watchdog ends the session, which the emulator
    // logs (into the closed pipe) before it exits (--once).
    drop(link);
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            start.elapsed() < std::time::Duration::from_secs(30),
            "the emulator did not end after its session"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    assert_eq!(status.code(), Some(0), "{status:?}");
}

/// A results file: its header and its rows.
type Table = (Vec<String>, Vec<Vec<f64>>);

/// Three hosts on one machine: network namespaces `rh-<role>-<pid>` for the robot,
/// the master and an intruder, joined by a bridge in the robot's (veth pairs;
/// 10.77.0.1 robot, .2 master, .3 intruder). Deleted when dropped.
struct Hosts {
    robot: String,
    master: String,
    intruder: String,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("ip {args:?}: {e} (setup.sh installs iproute2)"));
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

impl Hosts {
    fn new() -> Hosts {
        let pid = std::process::id();
        let name = |role: &str| format!("rh-{role}-{pid}");
        let hosts = Hosts {
            robot: name("robot"),
            master: name("master"),
            intruder: name("intruder"),
        };
        for ns in [&hosts.robot, &hosts.master, &hosts.intruder] {
            ip(&["netns", "add", ns]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        let r = hosts.robot.as_str();
        ip(&["-n", r, "link", "add", "br0", "type", "bridge"]);
        ip(&["-n", r, "addr", "add", "10.77.0.1/24", "dev", "br0"]);
        ip(&["-n", r, "link", "set", "br0", "up"]);
        for (ns, addr, port) in [
            (hosts.master.as_str(), "10.77.0.2/24", "pm"),
            (hosts.intruder.as_str(), "10.77.0.3/24", "pi"),
        ] {
            // Created in the namespaces directly: no name meets the host's.
            ip(&[
                "link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port, "netns",
                r,
            ]);
            ip(&["-n", r, "link", "set", port, "master", "br0"]);
            ip(&["-n", r, "link", "set", port, "up"]);
            ip(&["-n", ns, "addr", "add", addr, "dev", "eth0"]);
            ip(&["-n", ns, "link", "set", "eth0", "up"]);
        }
        hosts
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in [&self.robot, &self.master, &self.intruder] {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

/// Whether this process may make network namespaces (root); otherwise why not.
fn may_make_namespaces() -> Result<(), String> {
    let uid = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1).map(str::to_owned))
        })
        .unwrap_or_default();
    if uid != "0" {
        return Err(format!("uid {uid} is not root"));
    }
    Command::new("ip")
        .arg("-V")
        .output()
        .map(drop)
        .map_err(|e| format!("no ip command ({e}): setup.sh installs iproute2"))
}

/// The jump (rh_emulator.toml, unpaced, lock-step) with its master in the master's
/// namespace: the handshake and the first step, then `between` (while the session
/// is open), then the rest. Returns the metrics and the results file.
fn jump_from_the_master_host(
    hosts: &Hosts,
    csv: &Path,
    between: impl FnOnce(),
) -> (Vec<(String, f64)>, Table) {
    use std::os::fd::AsRawFd;
    let ns = std::fs::File::open(format!("/run/netns/{}", hosts.master)).unwrap();
    let csv = csv.to_path_buf();
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
    let master = std::thread::spawn(move || {
        // SAFETY: setns(2) on a valid descriptor of a network namespace (the File
        // outlives the call); it moves this thread only (and the threads it starts:
        // the adapter's socket is made in this thread's namespace).
        let r = unsafe { libc::setns(ns.as_raw_fd(), libc::CLONE_NEWNET) };
        assert_eq!(r, 0, "setns: {}", std::io::Error::last_os_error());
        let mut exp = variant("rh_emulator.toml", &[]);
        exp.realtime = None;
        for s in [
            "robot.robot.host=10.77.0.1",
            "robot.robot.port=50100",
            "robot.local.address=10.77.0.2:50200",
            &patient("robot"),
        ] {
            apply_patiently(&mut exp, s);
        }
        let options = SessionOptions {
            cache_dir: std::env::temp_dir().join("hardware-loop-cache"),
            companions: false,
            ..SessionOptions::default()
        };
        let mut session = Setup::new(&exp, &options).unwrap().session().unwrap();
        session.observe(Box::new(CsvWriter::create(&csv).unwrap()));
        session.run_files_beside(&csv).unwrap();
        session.step().unwrap();
        // The recording leaves memory while the run goes: its rows reach the disk
        // (raw, to be formatted after the run) while the session is held.
        let recording = cosim_core::recording::recording_path(&csv, "robot");
        let partial = recording.with_extension("csv.partial");
        let waited = std::time::Instant::now();
        while std::fs::metadata(&partial).map_or(0, |m| m.len()) == 0 {
            assert!(
                waited.elapsed() < std::time::Duration::from_secs(60),
                "no row reached {partial:?}"
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(!recording.exists());
        tx.send(()).unwrap();
        go_rx.recv().unwrap();
        let summary = session.run().unwrap();
        let files = session.write_run_files(&csv, true).unwrap();
        assert_eq!(
            files,
            [("recording of 'robot'".to_string(), recording.clone())]
        );
        assert!(recording.exists() && !partial.exists());
        drop(session);
        (summary.metrics, table(&csv))
    });
    rx.recv().expect("the master's handshake and first step");
    between();
    go_tx.send(()).unwrap();
    master.join().unwrap()
}

/// The emulator on the robot's host (lock-step; a watchdog of 30 s, since the test
/// holds the master between its first step and the rest).
fn emulator_on_the_robot_host(hosts: &Hosts) -> Emulator {
    let mut child = Command::new("ip")
        .args(["netns", "exec", &hosts.robot])
        .arg(env!("CARGO_BIN_EXE_robot-emulator"))
        .args(["--fmus", root().join("target/fmus").to_str().unwrap()])
        .args(["--bind", "10.77.0.1:50100", "--once", "--watchdog", "30"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stderr.as_mut().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.contains("on 10.77.0.1:50100"), "{line}");
    Emulator(child)
}

/// The rig's network with an intruder on it: from its own host, with a raw socket,
/// it forges the master's source address and port towards the robot and the
/// robot's towards the master (commands, heartbeats with huge sequences, a bye of
/// either side, a hello, replies, random valid-CRC frames), and says a hello and a
/// command of its own, every 2 ms during the session. Nothing changes:
/// the results' physics equal a run without the intruder to the last digit, the
/// robot served the master's 200 commands only, nothing was lost, and both sides
/// counted what they refused. Needs root (network namespaces): set
/// COSIM_SKIP_NETNS=1 to leave it out where the tests do not run as root.
#[test]
fn an_intruder_on_another_host_changes_nothing() {
    if let Err(why) = may_make_namespaces() {
        if std::env::var_os("COSIM_SKIP_NETNS").is_some() {
            eprintln!("left out (COSIM_SKIP_NETNS): {why}");
            return;
        }
        panic!(
            "this test makes network namespaces and {why}: run the tests as root, or set COSIM_SKIP_NETNS=1 to leave it out"
        );
    }
    let _one = serial();
    packaged();
    let hosts = Hosts::new();
    let dir = temp_dir("hosts");
    // Without the intruder.
    let child = emulator_on_the_robot_host(&hosts);
    let (clean, clean_rows) = jump_from_the_master_host(&hosts, &dir.join("clean.csv"), || {});
    let clean_log = finish(child);
    assert!(clean_log.contains("; 200 commands,"), "{clean_log}");
    // With it.
    let child = emulator_on_the_robot_host(&hosts);
    let mut intruder = None;
    let (attacked, rows) = jump_from_the_master_host(&hosts, &dir.join("attacked.csv"), || {
        let mut c = Command::new("ip")
            .args(["netns", "exec", &hosts.intruder, "python3"])
            .arg(root().join("hardware-adapter/emulator/tests/intruder.py"))
            .args(["10.77.0.1:50100", "10.77.0.2:50200"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(c.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        assert_eq!(line.trim(), "ready", "the intruder: {line}");
        // Let it spam the open session for a while before the rest of the run.
        std::thread::sleep(std::time::Duration::from_millis(100));
        intruder = Some((c, out));
    });
    let log = finish(child);
    let (mut c, mut out) = intruder.unwrap();
    // SIGTERM: the intruder prints what it sent and exits.
    Command::new("kill")
        .arg(c.id().to_string())
        .status()
        .unwrap();
    let mut sent = String::new();
    std::io::Read::read_to_string(&mut out, &mut sent).unwrap();
    let _ = c.wait();
    eprintln!("intruder sent {sent}emulator: {log}");
    let sent_to = |side: &str| -> u64 {
        sent.split(&format!("\"{side}\": "))
            .nth(1)
            .and_then(|r| r.split(|ch: char| !ch.is_ascii_digit()).next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no {side} in the intruder's {sent}"))
    };
    assert!(
        sent_to("to_robot") > 100 && sent_to("to_master") > 100,
        "{sent}"
    );
    // Nothing lost (a loss here would be the master's socket buffer overflowing
    // with the flood while the machine stalled the master for tens of ms).
    let col = |name: &str| {
        let i = rows.0.iter().position(|h| h == name).unwrap();
        rows.1.last().unwrap()[i]
    };
    assert_eq!(col("robot.link.losses"), 0.0);
    assert_eq!(col("robot.link.on_time"), 200.0);
    // The physics: identical.
    for name in [
        "jump_height_m",
        "takeoff_velocity_m_s",
        "peak_ground_force_N",
    ] {
        assert_eq!(metric(&attacked, name), metric(&clean, name), "{name}");
    }
    let physics = |(h, rows): &Table| -> Vec<Vec<f64>> {
        let keep: Vec<usize> = (0..h.len())
            .filter(|&i| !h[i].starts_with("robot.link.") && !h[i].starts_with("robot.robot."))
            .collect();
        rows.iter()
            .map(|r| keep.iter().map(|&i| r[i]).collect())
            .collect()
    };
    assert_eq!(physics(&rows), physics(&clean_rows), "the results changed");
    // The robot moved for the master's commands only, and refused the rest.
    assert!(log.contains("the master said bye"), "{log}");
    assert!(log.contains("; 200 commands,"), "{log}");
    assert!(count_in(&log, "foreign") > 0, "{log}");
    // The master refused the forged frames.
    assert!(col("robot.link.foreign") > 0.0, "the master refused none");
}

/// The deadline policy: with `reply_deadline = 0.5` a step waits half its 1 ms
/// period for the reply, so a robot that answers 20 ms late has every reply after
/// the first (the warm-up step waits the handshake timeout) lost for its cycle, and
/// each cycle goes on with the loss policies (forces decay, kinematics
/// extrapolate). The counts hold on any machine: no reply can come within 0.5 ms
/// when it is sent 20 ms on.
#[test]
fn a_reply_after_the_deadline_is_lost_for_its_cycle_and_the_cycle_goes_on() {
    let _one = serial();
    packaged();
    let dir = temp_dir("deadline");
    let (child, port) = emulator(&["--once", "--delay", "0.02"]);
    let (result, csv) = run(
        "rh_emulator.toml",
        &[
            format!("robot.robot.port={port}"),
            "robot.reply_deadline=0.5".into(),
            "stop=0.015".into(),
        ],
        &dir.join("deadline.csv"),
    );
    result.unwrap();
    let log = finish(child);
    let t = table(&csv);
    let last = |name: &str| *column(&t, name).last().unwrap();
    assert_eq!(last("robot.link.on_time"), 1.0, "{log}");
    assert_eq!(last("robot.link.losses"), 14.0, "{log}");
    // (A late reply is counted when it comes during a later step's wait; whether
    // any comes before the run ends is the wall clock's, so not asserted here.)
    // Every lost row: the force decayed from the row before (checked inside).
    check_policies(&t, "robot.wrench.fz", "robot.ee.x", 1e-3, 2e-3);
    // In closed form from the one reply (row 1): 14 decays of exp(-1 ms / 2 ms);
    // the pose, with one reply only, is held.
    let (fz, x) = (column(&t, "robot.wrench.fz"), column(&t, "robot.ee.x"));
    let want = fz[1] * (-14.0f64 * 0.5).exp();
    assert!(
        (fz[15] - want).abs() <= 1e-12 * want.abs().max(1.0),
        "{} vs {want}",
        fz[15]
    );
    assert!(x[2..].iter().all(|v| *v == x[1]), "{x:?}");
}

/// A hardware instance's recording that cannot be written beside the results is
/// refused before the run, naming the instance, the file and what to do.
#[test]
fn a_recording_that_cannot_be_written_is_refused_before_the_run() {
    packaged();
    let exp = variant("rh_emulator.toml", &[]);
    let options = SessionOptions {
        cache_dir: std::env::temp_dir().join("hardware-loop-cache"),
        companions: false,
        ..SessionOptions::default()
    };
    let mut session = Setup::new(&exp, &options).unwrap().session().unwrap();
    let dir = std::env::temp_dir().join(format!("hardware-loop-blocked-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("blocked"), "").unwrap();
    let e = session
        .run_files_beside(&dir.join("blocked/live.csv"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the recording of 'robot' cannot be written beside the results: writing ")
            && e.contains("blocked/live.robot.recording.csv.partial")
            && e.contains("give results in a folder that can be written"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
