//! The highest sustained exchange rate with a robot on loopback, and the round-trip
//! percentiles (`cargo bench -p hardware-adapter --bench exchange`). The robot is a
//! [`RobotEndpoint`] in its own thread answering every command at once; the master
//! is a [`RobotLink`] sending the next command as soon as a reply is in; the rate is
//! the exchanges (lost ones included) over the loop's wall time. Baseline in the
//! same run: a bare UDP ping-pong of 128-byte datagrams between two sockets, no
//! protocol, the receiver spinning
//! (what the OS and the loopback cost on their own). Then the same against the
//! robot emulator's process (`target/release/robot-emulator`, built by
//! `cargo build --release -p robot-emulator`; skipped with a note if missing): the
//! aquarium rig lock-step at a 50 us exchange (every command steps the aquarium
//! FMU by 50 us before the reply), and the manipulator rig on its own real-time
//! clock (10 kHz loop; a reply is its newest state). See docs/benchmarks.md.

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use hardware_adapter::link::{Exchange, LossLimits, RobotEndpoint, RobotLink, RobotSide, Waiting};
use hardware_adapter::protocol::{SLOTS, Status};
use hardware_adapter::rigs::{AQUARIUM, MANIPULATOR, Rig};

const EXCHANGES: usize = 50_000;

struct Echo;
impl RobotSide for Echo {
    fn command(&mut self, v: &[f64; SLOTS]) -> (Status, [f64; SLOTS]) {
        (Status(Status::OK), *v)
    }
    fn stop(&mut self) {}
}

/// Round trips (us) and the sustained rate: exchanges (lost ones included) over the
/// wall time of the whole loop.
struct Run {
    rtt: Vec<f64>,
    rate: f64,
    lost: u64,
}

fn percentiles(mut us: Vec<f64>) -> (f64, f64, f64, f64, f64) {
    us.sort_by(f64::total_cmp);
    let at = |p: f64| us[((us.len() as f64 - 1.0) * p).round() as usize];
    let mean = us.iter().sum::<f64>() / us.len() as f64;
    (mean, at(0.5), at(0.99), at(0.999), *us.last().unwrap())
}

fn baseline() -> Run {
    let a = UdpSocket::bind("127.0.0.1:0").unwrap();
    let b = UdpSocket::bind("127.0.0.1:0").unwrap();
    let (aa, ba) = (a.local_addr().unwrap(), b.local_addr().unwrap());
    let quit = Arc::new(AtomicBool::new(false));
    let q = quit.clone();
    b.set_nonblocking(true).unwrap();
    let echo = thread::spawn(move || {
        let mut buf = [0u8; 256];
        while !q.load(Ordering::Relaxed) {
            if let Ok((n, _)) = b.recv_from(&mut buf) {
                b.send_to(&buf[..n], aa).unwrap();
            }
        }
    });
    a.set_nonblocking(true).unwrap();
    let msg = [7u8; 128];
    let mut buf = [0u8; 256];
    let mut rtt = Vec::with_capacity(EXCHANGES);
    let began = Instant::now();
    for _ in 0..EXCHANGES {
        let t = Instant::now();
        a.send_to(&msg, ba).unwrap();
        while a.recv_from(&mut buf).is_err() {
            std::hint::spin_loop();
        }
        rtt.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let rate = EXCHANGES as f64 / began.elapsed().as_secs_f64();
    quit.store(true, Ordering::Relaxed);
    echo.join().unwrap();
    Run { rtt, rate, lost: 0 }
}

fn protocol_run(busy_poll: bool, robot_busy_poll: bool) -> Run {
    let mut ep = RobotEndpoint::bind(
        "127.0.0.1:0".parse().unwrap(),
        MANIPULATOR,
        1e4,
        2e4,
        Duration::from_secs(5),
    )
    .unwrap();
    ep.busy_poll = robot_busy_poll;
    let addr = ep.local_addr().unwrap();
    let quit = Arc::new(AtomicBool::new(false));
    let q = quit.clone();
    let robot = thread::spawn(move || {
        let mut side = Echo;
        while !q.load(Ordering::Relaxed) {
            if !ep
                .serve(&mut side, Instant::now() + Duration::from_millis(5))
                .unwrap()
            {
                break;
            }
        }
    });
    let (mut link, _) = RobotLink::connect(
        "127.0.0.1:0".parse().unwrap(),
        addr,
        &MANIPULATOR,
        5e-5,
        1.0,
        Duration::from_secs(1),
        LossLimits {
            consecutive: 1000,
            window: 100,
            window_limit: 100,
        },
    )
    .unwrap();
    let waiting = Waiting {
        timeout: Duration::from_millis(5),
        busy_poll,
    };
    let mut rtt = Vec::with_capacity(EXCHANGES);
    let v = [0.5; SLOTS];
    let began = Instant::now();
    for _ in 0..EXCHANGES {
        if let Exchange::Reply { round_trip, .. } = link.exchange(&v, waiting).unwrap() {
            rtt.push(round_trip.as_secs_f64() * 1e6);
        }
    }
    let rate = EXCHANGES as f64 / began.elapsed().as_secs_f64();
    link.bye().unwrap();
    quit.store(true, Ordering::Relaxed);
    robot.join().unwrap();
    Run {
        rtt,
        rate,
        lost: link.counters.lost,
    }
}

/// Exchanges as fast as they go with the emulator process, both sides busy-polling.
fn emulator_run(rig: Rig, args: &[&str], period: f64) -> Option<Run> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let exe = root.join("target/release/robot-emulator");
    if !exe.exists() || !root.join("target/fmus/aquarium.fmu").exists() {
        return None;
    }
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut child = std::process::Command::new(exe)
        .args(["--fmus", root.join("target/fmus").to_str().unwrap()])
        .args([
            "--bind",
            &format!("127.0.0.1:{port}"),
            "--once",
            "--busy-poll",
        ])
        .args(args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stderr.as_mut().unwrap()),
        &mut line,
    )
    .unwrap();
    let (mut link, _) = RobotLink::connect(
        "127.0.0.1:0".parse().unwrap(),
        format!("127.0.0.1:{port}").parse().unwrap(),
        &rig,
        period,
        1.0,
        Duration::from_secs(5),
        LossLimits {
            consecutive: 1000,
            window: 100,
            window_limit: 100,
        },
    )
    .unwrap();
    let waiting = Waiting {
        timeout: Duration::from_millis(5),
        busy_poll: true,
    };
    let mut rtt = Vec::with_capacity(EXCHANGES);
    // A small torque / a target at the start pose: the rig stays in its range.
    let v = [0.0; SLOTS];
    let began = Instant::now();
    for _ in 0..EXCHANGES {
        if let Exchange::Reply { round_trip, .. } = link.exchange(&v, waiting).unwrap() {
            rtt.push(round_trip.as_secs_f64() * 1e6);
        }
    }
    let rate = EXCHANGES as f64 / began.elapsed().as_secs_f64();
    link.bye().unwrap();
    let _ = child.wait();
    Some(Run {
        rtt,
        rate,
        lost: link.counters.lost,
    })
}

fn main() {
    let started = Instant::now();
    let base_run = baseline();
    let base_rate = base_run.rate;
    let mut text = format!(
        "loopback exchanges, {EXCHANGES} each; round trip in us; rate = exchanges (lost included) / wall time; ratio = rate / baseline rate\n{:<52} {:>8} {:>8} {:>8} {:>8} {:>9} {:>10} {:>6} {:>6}\n",
        "", "mean", "p50", "p99", "p99.9", "max", "rate Hz", "ratio", "lost"
    );
    let mut row = |name: &str, run: Run| {
        let p = percentiles(run.rtt);
        text += &format!(
            "{:<52} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>9.1} {:>10.0} {:>6.2} {:>6}\n",
            name,
            p.0,
            p.1,
            p.2,
            p.3,
            p.4,
            run.rate,
            run.rate / base_rate,
            run.lost
        );
    };
    row("baseline: bare UDP ping-pong (spinning receiver)", base_run);
    for (master, robot, name) in [
        (true, true, "protocol: both sides busy-poll"),
        (true, false, "protocol: master busy-polls, robot blocks"),
        (false, false, "protocol: both sides block"),
    ] {
        row(name, protocol_run(master, robot));
    }
    for (rig, args, period, name) in [
        (
            AQUARIUM,
            &["--rig", "aquarium", "--step", "5e-5"][..],
            5e-5,
            "emulator: aquarium rig, lock-step, 50 us per command",
        ),
        (
            MANIPULATOR,
            &[][..],
            1e-3,
            "emulator: manipulator rig, lock-step, 1 ms per command",
        ),
        (
            MANIPULATOR,
            &["--clock", "realtime"][..],
            1e-4,
            "emulator: manipulator rig on its real-time clock",
        ),
    ] {
        match emulator_run(rig, args, period) {
            Some(run) => row(name, run),
            None => eprintln!(
                "{name}: skipped (build target/release/robot-emulator and package the FMUs first)"
            ),
        }
    }
    text += &format!(
        "aim: >= 20 kHz sustained with p99 < 50 us ({:.1} s)\n",
        started.elapsed().as_secs_f64()
    );
    print!("{text}");
}
