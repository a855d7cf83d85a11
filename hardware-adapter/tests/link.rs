//! The two ends of the protocol on loopback: handshake and its refusals, exchanges,
//! faults (loss, duplication, reordering, delay), foreign and corrupted datagrams,
//! forged frames from either peer's own address, sessions taken over after their
//! master went silent, loss limits, and the robot's watchdog. Nothing here asserts a
//! wall-clock figure: waits are bounded generously and checked by counts.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use hardware_adapter::link::{
    Counters, Dice, Exchange, Faults, Injected, LinkError, LossLimits, RobotEndpoint, RobotLink,
    RobotSide, SessionEnd, Waiting,
};
use hardware_adapter::protocol::{self, Frame, Message, SLOTS, Status};
use hardware_adapter::rigs::{AQUARIUM, MANIPULATOR, Rig};

fn loopback() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

/// A robot whose reply is twice the command; counts its commands and its stops.
struct Doubler {
    stops: Arc<AtomicU64>,
    commands: Arc<AtomicU64>,
}

impl Doubler {
    fn new() -> Self {
        Doubler {
            stops: Arc::new(AtomicU64::new(0)),
            commands: Arc::new(AtomicU64::new(0)),
        }
    }
}

impl RobotSide for Doubler {
    fn command(&mut self, values: &[f64; SLOTS]) -> (Status, [f64; SLOTS]) {
        self.commands.fetch_add(1, Ordering::SeqCst);
        (Status(Status::OK), values.map(|v| 2.0 * v))
    }
    fn stop(&mut self) {
        self.stops.fetch_add(1, Ordering::SeqCst);
    }
}

struct Robot {
    addr: SocketAddr,
    /// A clone of the robot's socket: frames sent on it come from the robot's own
    /// address (a forger on the path between the two).
    spoof: UdpSocket,
    quit: Arc<AtomicBool>,
    stops: Arc<AtomicU64>,
    commands: Arc<AtomicU64>,
    /// When the first session ended on the watchdog, and how many sessions ended.
    watchdog_at: Arc<Mutex<Option<Instant>>>,
    ends: Arc<Mutex<Vec<SessionEnd>>>,
    handle: Option<thread::JoinHandle<(Counters, Injected)>>,
}

impl Robot {
    /// Serves sessions, one after the other, until stopped.
    fn start(rig: Rig, faults: Faults, watchdog: Duration) -> Robot {
        let socket = UdpSocket::bind(loopback()).unwrap();
        let spoof = socket.try_clone().unwrap();
        let mut ep = RobotEndpoint::on(socket, rig, 10_000.0, 20_000.0, watchdog).unwrap();
        ep.faults = faults;
        let addr = ep.local_addr().unwrap();
        let quit = Arc::new(AtomicBool::new(false));
        let side = Doubler::new();
        let (stops, commands) = (side.stops.clone(), side.commands.clone());
        let watchdog_at = Arc::new(Mutex::new(None));
        let ends = Arc::new(Mutex::new(Vec::new()));
        let (q, w, e) = (quit.clone(), watchdog_at.clone(), ends.clone());
        let handle = thread::spawn(move || {
            let mut side = side;
            while !q.load(Ordering::SeqCst) {
                if !ep
                    .serve(&mut side, Instant::now() + Duration::from_millis(2))
                    .unwrap()
                {
                    let end = ep.last_end().expect("a session ended");
                    if end == SessionEnd::Watchdog {
                        w.lock().unwrap().get_or_insert(Instant::now());
                    }
                    e.lock().unwrap().push(end);
                }
            }
            (ep.counters, ep.injected)
        });
        Robot {
            addr,
            spoof,
            quit,
            stops,
            commands,
            watchdog_at,
            ends,
            handle: Some(handle),
        }
    }

    fn stop(self) -> Counters {
        self.stop_counting().0
    }

    /// Its counters and what it injected.
    fn stop_counting(mut self) -> (Counters, Injected) {
        self.quit.store(true, Ordering::SeqCst);
        self.handle.take().unwrap().join().unwrap()
    }
}

const BLOCKING: Waiting = Waiting {
    timeout: Duration::from_millis(20),
    busy_poll: false,
};

/// For tests of what is answered, not when: a reply never misses it, however busy
/// the machine.
const LOCKSTEP: Waiting = Waiting {
    timeout: Duration::from_secs(5),
    busy_poll: false,
};

/// A link to the manipulator rig at `robot` (1 ms exchanges, the default limits),
/// waiting `timeout` for the handshake.
fn connect_to(robot: SocketAddr, timeout: Duration) -> Result<RobotLink, LinkError> {
    RobotLink::connect(
        loopback(),
        robot,
        &MANIPULATOR,
        1e-3,
        1.0,
        timeout,
        LossLimits::default(),
    )
    .map(|(l, _)| l)
}

fn connect(robot: &Robot, rig: &Rig, limits: LossLimits) -> Result<RobotLink, LinkError> {
    RobotLink::connect(
        loopback(),
        robot.addr,
        rig,
        1e-3,
        1.0,
        Duration::from_millis(500),
        limits,
    )
    .map(|(l, _)| l)
}

#[test]
fn a_session_exchanges_commands_and_replies() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    let (mut link, welcome) = RobotLink::connect(
        loopback(),
        robot.addr,
        &MANIPULATOR,
        1e-3,
        20.0,
        Duration::from_millis(500),
        LossLimits::default(),
    )
    .unwrap();
    assert_eq!(
        (welcome.rig.as_str(), welcome.control_rate, welcome.watchdog),
        ("manipulator", 10_000.0, 1.0)
    );
    for (k, busy_poll) in (0..2000).map(|k| (k, k % 2 == 0)) {
        let mut v = [0.0; SLOTS];
        v[0] = k as f64;
        match link
            .exchange(
                &v,
                Waiting {
                    timeout: Duration::from_secs(5),
                    busy_poll,
                },
            )
            .unwrap()
        {
            Exchange::Reply {
                status,
                values,
                round_trip,
                ..
            } => {
                assert!(status.has(Status::OK));
                assert_eq!(values[0], 2.0 * k as f64, "the reply answers this command");
                assert!(round_trip > Duration::ZERO);
            }
            Exchange::Lost => panic!("exchange {k} lost on a clean loopback"),
        }
    }
    assert_eq!(
        (
            link.counters.on_time,
            link.counters.lost,
            link.counters.late
        ),
        (2000, 0, 0)
    );
    assert_eq!(link.success_rate(), 1.0);
    link.bye().unwrap();
    let served = robot.stop();
    assert_eq!(served.on_time, 2000);
}

#[test]
fn the_handshake_refuses_another_rig_and_another_version_naming_both() {
    let aquarium = Robot::start(AQUARIUM, Faults::default(), Duration::from_secs(1));
    let e = connect(&aquarium, &MANIPULATOR, LossLimits::default())
        .err()
        .unwrap();
    assert_eq!(
        e.to_string(),
        "the robot refused the session: this robot is a aquarium rig, the hello asks for manipulator"
    );
    // A hello of another version gets a reject carrying the robot's.
    let raw = UdpSocket::bind(loopback()).unwrap();
    raw.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let hello = Frame {
        sequence: 9,
        echo: 0,
        timestamp_ns: 0,
        session: 0x77,
        message: Message::Hello {
            rig: "aquarium".into(),
            exchange_period: 1e-3,
            slowdown: 1.0,
        },
    };
    raw.send_to(&protocol::encode_version(&hello, 7).unwrap(), aquarium.addr)
        .unwrap();
    let mut buf = [0u8; 256];
    let (n, _) = raw.recv_from(&mut buf).unwrap();
    let reject = protocol::decode(&buf[..n]).unwrap();
    assert_eq!((reject.echo, reject.session), (9, 0x77));
    match reject.message {
        Message::Reject {
            robot_version,
            reason,
        } => {
            assert_eq!(robot_version, 2);
            assert!(
                reason.contains("version 2") && reason.contains("version 7"),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    // A hello of version 1 (128 bytes, no session) gets a reject in version 1's
    // layout, which a master of that version reads.
    let mut v1 = [0u8; 128];
    v1[0..4].copy_from_slice(b"RHAP");
    v1[4..6].copy_from_slice(&1u16.to_le_bytes());
    v1[6] = 1; // hello
    v1[8..12].copy_from_slice(&21u32.to_le_bytes());
    v1[28..36].copy_from_slice(b"aquarium");
    v1[44..52].copy_from_slice(&1e-3f64.to_le_bytes());
    v1[52..60].copy_from_slice(&1.0f64.to_le_bytes());
    let crc = crc32fast::hash(&v1[..124]);
    v1[124..].copy_from_slice(&crc.to_le_bytes());
    raw.send_to(&v1, aquarium.addr).unwrap();
    let (n, _) = raw.recv_from(&mut buf).unwrap();
    assert_eq!(n, 128, "a reject in version 1's layout");
    // Read as a version-1 master does: aux at 24, the reason at 28, CRC at 124.
    assert_eq!(&buf[4..6], &[1, 0]);
    assert_eq!(buf[6], 7);
    assert_eq!(u32::from_le_bytes(buf[12..16].try_into().unwrap()), 21);
    assert_eq!(u32::from_le_bytes(buf[24..28].try_into().unwrap()), 2);
    assert_eq!(
        u32::from_le_bytes(buf[124..128].try_into().unwrap()),
        crc32fast::hash(&buf[..124])
    );
    let reason = String::from_utf8_lossy(&buf[28..124]);
    assert!(reason.contains("speaks protocol version 2"), "{reason}");
    aquarium.stop();
    // A robot of another version: the master names both.
    let fake = UdpSocket::bind(loopback()).unwrap();
    let fake_addr = fake.local_addr().unwrap();
    let answer = thread::spawn(move || {
        let mut buf = [0u8; 256];
        let (n, from) = fake.recv_from(&mut buf).unwrap();
        let hello = protocol::decode(&buf[..n]).unwrap();
        let r = Frame {
            sequence: 1,
            echo: hello.sequence,
            timestamp_ns: 0,
            session: hello.session,
            message: Message::Reject {
                robot_version: 3,
                reason: "version 3 only".into(),
            },
        };
        fake.send_to(&protocol::encode_version(&r, 3).unwrap(), from)
            .unwrap();
        // And a robot of version 1, which answers in its own layout.
        let (n, from) = fake.recv_from(&mut buf).unwrap();
        let hello = protocol::decode(&buf[..n]).unwrap();
        let old = protocol::encode_reject_v1(1, hello.sequence, 0, 1, "version 1 only");
        fake.send_to(&old, from).unwrap();
    });
    let e = connect_to(fake_addr, Duration::from_millis(500))
        .err()
        .unwrap();
    assert_eq!(
        e.to_string(),
        "the robot speaks protocol version 3, this master version 2: update one side"
    );
    let e = connect_to(fake_addr, Duration::from_millis(500))
        .err()
        .unwrap();
    answer.join().unwrap();
    assert_eq!(
        e.to_string(),
        "the robot speaks protocol version 1, this master version 2: update one side"
    );
    // Nobody there.
    let silent = UdpSocket::bind(loopback()).unwrap();
    let e = connect_to(silent.local_addr().unwrap(), Duration::from_secs(1))
        .err()
        .unwrap();
    // Nobody answered, though the hello was repeated (after 50 ms, 100 ms, ...).
    match e {
        LinkError::NoAnswer { hellos, .. } => assert!(hellos >= 2, "{hellos} hellos"),
        e => panic!("{e}"),
    }
    let mut hellos = 0;
    silent.set_nonblocking(true).unwrap();
    while let Ok((n, _)) = silent.recv_from(&mut buf) {
        assert!(matches!(
            protocol::decode(&buf[..n]).unwrap().message,
            Message::Hello { .. }
        ));
        hellos += 1;
    }
    assert!(hellos >= 2, "{hellos} hellos reached the port");
}

/// Hellos the robot cannot serve are refused with why: an exchange period out of
/// range or faster than the robot sustains (20 kHz here), a slow-down out of range;
/// and a master that said bye cannot exchange again.
#[test]
fn bad_hellos_are_refused_and_a_closed_link_says_so() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    for (period, slowdown, why) in [
        (
            1e300,
            1.0,
            "the hello's exchange period 1e300 s is not in (0, 10] s",
        ),
        (
            1e-5,
            1.0,
            "the hello asks for 100000 exchanges per second; this robot sustains at most 20000",
        ),
        (1e-3, 0.0, "the hello's slow-down 0.0 is not in (0, 1e4]"),
    ] {
        let e = RobotLink::connect(
            loopback(),
            robot.addr,
            &MANIPULATOR,
            period,
            slowdown,
            Duration::from_secs(5),
            LossLimits::default(),
        )
        .err()
        .unwrap();
        assert_eq!(
            e.to_string(),
            format!("the robot refused the session: {why}")
        );
    }
    let mut link = connect(&robot, &MANIPULATOR, LossLimits::default()).unwrap();
    link.exchange(&[0.0; SLOTS], LOCKSTEP).unwrap();
    link.bye().unwrap();
    let e = link.exchange(&[0.0; SLOTS], LOCKSTEP).unwrap_err();
    assert!(matches!(e, LinkError::Closed), "{e}");
    assert!(e.to_string().contains("no exchange after it"), "{e}");
    assert_eq!(robot.commands.load(Ordering::SeqCst), 1);
    robot.stop();
}

/// 5 % of the replies dropped, some duplicated or held back behind the next: every
/// loss is counted and none fails the run under the default limits; duplicates and
/// reordered replies are refused and counted, never used.
#[test]
fn losses_duplicates_and_reordering_are_counted() {
    let faults = Faults {
        loss: 0.05,
        duplicate: 0.05,
        reorder: 0.05,
        ..Faults::default()
    };
    let robot = Robot::start(MANIPULATOR, faults, Duration::from_secs(1));
    let mut link = connect(&robot, &MANIPULATOR, LossLimits::default()).unwrap();
    let n = 1000;
    let mut lost = 0;
    for k in 0..n {
        let mut v = [0.0; SLOTS];
        v[1] = k as f64;
        // 50 ms: a reply the robot sent comes in time on a busy machine; a dropped
        // or held-back one never does (the held one follows the next reply).
        match link
            .exchange(
                &v,
                Waiting {
                    timeout: Duration::from_millis(50),
                    busy_poll: false,
                },
            )
            .unwrap()
        {
            Exchange::Reply { values, .. } => assert_eq!(values[1], 2.0 * k as f64),
            Exchange::Lost => lost += 1,
        }
    }
    let c = link.counters;
    let (served, injected) = robot.stop_counting();
    println!("master {c:?}\nrobot {served:?}\ninjected {injected:?}");
    assert_eq!(c.lost, lost);
    assert_eq!(c.on_time + c.lost, n);
    // The fault pattern is the robot's fixed dice: about 5 % of each.
    for (what, count) in [
        ("dropped", injected.dropped),
        ("duplicated", injected.duplicated),
        ("reordered", injected.reordered),
    ] {
        assert!(count > 20 && count < 90, "{what} {count} of {n}");
    }
    // Every drop and every hold is a loss; a loss beyond them is a reply that came
    // after its 50 ms (a stalled machine), then counted late.
    let made = injected.dropped + injected.reordered;
    assert!(c.lost >= made, "{c:?} {injected:?}");
    assert!(c.lost <= made + c.late, "{c:?} {injected:?}");
    // Each held reply comes after the next one: refused as reordered (the last may
    // still be held when the run ends); each duplicate is refused as duplicated.
    assert!(
        c.reordered + 1 >= injected.reordered && c.reordered <= injected.reordered,
        "{c:?} {injected:?}"
    );
    assert_eq!(c.duplicated, injected.duplicated, "{c:?} {injected:?}");
}

#[test]
fn datagrams_from_elsewhere_and_corrupted_ones_are_ignored_and_counted() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    let mut link = connect(&robot, &MANIPULATOR, LossLimits::default()).unwrap();
    let me = link.local_addr().unwrap();
    // A stranger sends a perfectly valid reply to the next command's sequence, even
    // with the session's id: not from the robot's address, so not of the session.
    let stranger = UdpSocket::bind(loopback()).unwrap();
    let forged = Frame {
        sequence: 99,
        echo: 3,
        timestamp_ns: 0,
        session: link.session(),
        message: Message::Reply {
            status: Status(Status::OK),
            values: [7.0; SLOTS],
        },
    };
    stranger
        .send_to(&protocol::encode(&forged).unwrap(), me)
        .unwrap();
    match link.exchange(&[1.0; SLOTS], LOCKSTEP).unwrap() {
        Exchange::Reply { values, .. } => assert_eq!(
            values, [2.0; SLOTS],
            "the robot's reply, not the stranger's"
        ),
        Exchange::Lost => panic!("lost"),
    }
    assert_eq!(link.counters.foreign, 1);
    robot.stop();

    // Garbage from the robot's own address: counted as corrupted.
    let fake = UdpSocket::bind(loopback()).unwrap();
    let fake_addr = fake.local_addr().unwrap();
    let serve = thread::spawn(move || {
        let mut buf = [0u8; 256];
        let (n, from) = fake.recv_from(&mut buf).unwrap();
        let hello = protocol::decode(&buf[..n]).unwrap();
        let w = Frame {
            sequence: 1,
            echo: hello.sequence,
            timestamp_ns: 0,
            session: hello.session,
            message: Message::Welcome {
                rig: "manipulator".into(),
                control_rate: 1e4,
                max_exchange_rate: 2e4,
                watchdog: 0.1,
                channels: MANIPULATOR.channels.len() as u32,
            },
        };
        fake.send_to(&protocol::encode(&w).unwrap(), from).unwrap();
        for (i, c) in MANIPULATOR.channels.iter().enumerate() {
            let m = Message::Channel {
                index: i as u32,
                direction: c.direction,
                slot: c.slot,
                name: c.name.into(),
                unit: c.unit.into(),
            };
            fake.send_to(
                &protocol::encode(&Frame {
                    sequence: 2 + i as u32,
                    echo: 0,
                    timestamp_ns: 0,
                    session: hello.session,
                    message: m,
                })
                .unwrap(),
                from,
            )
            .unwrap();
        }
        let (n, from) = fake.recv_from(&mut buf).unwrap();
        let cmd = protocol::decode(&buf[..n]).unwrap();
        let mut bad = protocol::encode(&Frame {
            sequence: 50,
            echo: cmd.sequence,
            timestamp_ns: 0,
            session: cmd.session,
            message: Message::Reply {
                status: Status(Status::OK),
                values: [0.0; SLOTS],
            },
        })
        .unwrap();
        bad[40] ^= 0x10;
        fake.send_to(&bad, from).unwrap();
        fake.send_to(b"not a frame", from).unwrap();
    });
    let mut link = connect_to(fake_addr, Duration::from_millis(500)).unwrap();
    assert_eq!(
        link.exchange(&[0.0; SLOTS], BLOCKING).unwrap(),
        Exchange::Lost
    );
    serve.join().unwrap();
    // Whatever came after that exchange's wait is read before the next command.
    let _ = link.exchange(&[0.0; SLOTS], BLOCKING);
    assert_eq!(link.counters.corrupted, 2);
}

/// A robot that answers too late: its replies come after the step's timeout, so the
/// steps are losses, and its replies, when they arrive during a later exchange, are
/// refused as late (they echo an older command).
#[test]
fn late_replies_are_losses_and_counted_as_late() {
    let faults = Faults {
        delay: 0.004,
        ..Faults::default()
    };
    let robot = Robot::start(MANIPULATOR, faults, Duration::from_secs(1));
    let limits = LossLimits {
        consecutive: 100,
        window: 100,
        window_limit: 100,
    };
    let mut link = connect(&robot, &MANIPULATOR, limits).unwrap();
    let quick = Waiting {
        timeout: Duration::from_millis(1),
        busy_poll: true,
    };
    for _ in 0..5 {
        assert_eq!(link.exchange(&[0.0; SLOTS], quick).unwrap(), Exchange::Lost);
    }
    // A patient exchange: the five late replies arrive first, then its own.
    let patient = Waiting {
        timeout: Duration::from_millis(200),
        busy_poll: false,
    };
    assert!(matches!(
        link.exchange(&[0.0; SLOTS], patient).unwrap(),
        Exchange::Reply { .. }
    ));
    assert_eq!(
        (
            link.counters.lost,
            link.counters.late,
            link.counters.on_time
        ),
        (5, 5, 1),
        "{:?}",
        link.counters
    );
    robot.stop();
}

/// The limits on losses end the run, saying which: more than `consecutive` in a row
/// (a robot that stopped answering), or too many in the window.
#[test]
fn the_loss_limits_end_the_run() {
    let robot = Robot::start(
        MANIPULATOR,
        Faults {
            loss: 1.0,
            ..Faults::default()
        },
        Duration::from_secs(1),
    );
    let mut link = connect(
        &robot,
        &MANIPULATOR,
        LossLimits {
            consecutive: 3,
            window: 100,
            window_limit: 50,
        },
    )
    .unwrap();
    let quick = Waiting {
        timeout: Duration::from_millis(2),
        busy_poll: false,
    };
    for _ in 0..3 {
        assert_eq!(link.exchange(&[0.0; SLOTS], quick).unwrap(), Exchange::Lost);
    }
    let e = link.exchange(&[0.0; SLOTS], quick).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("4 replies lost in a row (limit 3)"),
        "{e}"
    );
    robot.stop();

    let robot = Robot::start(
        MANIPULATOR,
        Faults {
            loss: 0.5,
            ..Faults::default()
        },
        Duration::from_secs(1),
    );
    let mut link = connect(
        &robot,
        &MANIPULATOR,
        LossLimits {
            consecutive: 50,
            window: 20,
            window_limit: 5,
        },
    )
    .unwrap();
    let e = (0..100)
        .find_map(|_| link.exchange(&[0.0; SLOTS], quick).err())
        .expect("half the replies lost trips the window limit");
    assert!(
        e.to_string()
            .contains("of the last 20 exchanges lost (limit 5)"),
        "{e}"
    );
    robot.stop();
}

/// Waits (at most 10 s: a hang guard, not a figure) until `done`.
fn eventually(what: &str, done: impl Fn() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{what} within 10 s"
        );
        thread::sleep(Duration::from_millis(2));
    }
}

/// The master goes silent: the robot's watchdog stops it, never before its time
/// (1 s: long enough that no stall of a busy machine between the exchanges fires
/// it), and ends the session with a bye saying so: the master's next exchange fails
/// naming the watchdog, and a new master connects at once. (How soon after its time
/// it fires is a real-time figure.)
#[test]
fn the_watchdog_stops_the_robot_and_ends_the_session() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    let mut link = connect(&robot, &MANIPULATOR, LossLimits::default()).unwrap();
    // The last command leaves after this instant: the watchdog's time counts from
    // its arrival, so "never early" is measured from here.
    let mut silent_from = Instant::now();
    for _ in 0..20 {
        silent_from = Instant::now();
        link.exchange(&[0.0; SLOTS], BLOCKING).unwrap();
    }
    eventually("the watchdog", || {
        robot.watchdog_at.lock().unwrap().is_some()
    });
    let fired = robot.watchdog_at.lock().unwrap().unwrap();
    let after = fired.duration_since(silent_from);
    println!("watchdog fired {after:?} after the last command");
    assert!(after >= Duration::from_secs(1), "{after:?}: early");
    assert_eq!(robot.stops.load(Ordering::SeqCst), 1);
    assert_eq!(*robot.ends.lock().unwrap(), vec![SessionEnd::Watchdog]);
    // The robot's bye is waiting: the next exchange fails, naming the watchdog; its
    // command was not served (the session is gone).
    let e = link.exchange(&[0.0; SLOTS], BLOCKING).unwrap_err();
    assert!(
        matches!(e, LinkError::RobotWatchdog { watchdog } if watchdog == 1.0),
        "{e}"
    );
    assert!(e.to_string().contains("watchdog stopped it"), "{e}");
    assert_eq!(robot.commands.load(Ordering::SeqCst), 20);
    // A new master is served at once.
    let mut second = connect(&robot, &MANIPULATOR, LossLimits::default()).unwrap();
    assert!(matches!(
        second.exchange(&[1.0; SLOTS], LOCKSTEP).unwrap(),
        Exchange::Reply { values, .. } if values == [2.0; SLOTS]
    ));
    second.bye().unwrap();
    eventually("the bye", || robot.ends.lock().unwrap().len() == 2);
    assert_eq!(robot.ends.lock().unwrap()[1], SessionEnd::Bye);
    robot.stop();
}

/// After its watchdog ended a session, the robot answers every later frame of that
/// session with the bye again (the first may have been lost) and its hello with a
/// reject: the session is never resumed.
#[test]
fn an_ended_session_gets_the_bye_again_and_is_never_resumed() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    let master = UdpSocket::bind(loopback()).unwrap();
    master
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let hello = || {
        forged(
            1,
            0,
            0x61,
            Message::Hello {
                rig: "manipulator".into(),
                exchange_period: 1e-3,
                slowdown: 1.0,
            },
        )
    };
    let command = |seq| {
        forged(
            seq,
            0,
            0x61,
            Message::Command {
                values: [0.0; SLOTS],
                step_ns: 0,
            },
        )
    };
    let mut buf = [0u8; 256];
    let mut next = |what: &str| -> Frame {
        let (n, _) = master
            .recv_from(&mut buf)
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        protocol::decode(&buf[..n]).unwrap()
    };
    master.send_to(&hello(), robot.addr).unwrap();
    for _ in 0..=MANIPULATOR.channels.len() {
        next("the welcome and the channels");
    }
    master.send_to(&command(2), robot.addr).unwrap();
    assert!(matches!(next("the reply").message, Message::Reply { .. }));
    // Silent past the watchdog: the bye, reason watchdog (heartbeats may come first).
    let bye = loop {
        let f = next("the watchdog's bye");
        if !matches!(f.message, Message::Heartbeat) {
            break f;
        }
    };
    assert_eq!(
        (bye.session, bye.message),
        (
            0x61,
            Message::Bye {
                reason: protocol::ByeReason::Watchdog
            }
        )
    );
    // A later command of the session: the bye again, no reply.
    master.send_to(&command(3), robot.addr).unwrap();
    assert_eq!(
        next("the bye again").message,
        Message::Bye {
            reason: protocol::ByeReason::Watchdog
        }
    );
    // Its hello: a reject.
    master.send_to(&hello(), robot.addr).unwrap();
    match next("the reject").message {
        Message::Reject { reason, .. } => {
            assert!(
                reason.contains("this session was ended by the robot"),
                "{reason}"
            )
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(robot.commands.load(Ordering::SeqCst), 1);
    robot.stop();
}

/// A valid-CRC frame of random content (what a fuzzer or a buggy device sends).
fn random_frame(dice: &mut Dice) -> [u8; protocol::FRAME_LEN] {
    let mut b = [0u8; protocol::FRAME_LEN];
    for x in b.iter_mut() {
        *x = (dice.roll() * 256.0) as u8;
    }
    b[0..4].copy_from_slice(b"RHAP");
    b[4..6].copy_from_slice(&protocol::VERSION.to_le_bytes());
    b[6] = 1 + (dice.roll() * 8.0) as u8;
    b[7] = 0;
    let crc = crc32fast::hash(&b[..132]);
    b[132..].copy_from_slice(&crc.to_le_bytes());
    b
}

fn forged(sequence: u32, echo: u32, session: u64, message: Message) -> [u8; protocol::FRAME_LEN] {
    protocol::encode(&Frame {
        sequence,
        echo,
        timestamp_ns: 0,
        session,
        message,
    })
    .unwrap()
}

/// A forger that sends from each peer's own address (the master's and the robot's
/// sockets, cloned) but does not know the session's id: a command with a huge
/// sequence, a bye, a heartbeat that would poison the sequence check, a reply to the
/// next command, and random valid-CRC frames, both ways before every exchange. None
/// moves the robot, ends the session or spoils an exchange; each is counted.
#[test]
fn forged_frames_from_the_peers_own_addresses_change_nothing() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    let socket = UdpSocket::bind(loopback()).unwrap();
    let as_master = socket.try_clone().unwrap();
    let (mut link, _) = RobotLink::connect_on(
        socket,
        robot.addr,
        &MANIPULATOR,
        1e-3,
        1.0,
        Duration::from_secs(5),
        LossLimits::default(),
    )
    .unwrap();
    let me = link.local_addr().unwrap();
    let mut dice = Dice::new(7);
    let n = 200u32;
    let per_exchange = 5u64;
    for k in 0..n {
        let wrong = link.session() ^ (1 + (dice.roll() * 1e9) as u64);
        let huge = u32::MAX / 2 + k;
        for bytes in [
            forged(
                huge,
                0,
                wrong,
                Message::Command {
                    values: [0.3; SLOTS],
                    step_ns: 0,
                },
            ),
            forged(huge, 0, wrong, Message::Heartbeat),
            forged(
                huge,
                0,
                wrong,
                Message::Bye {
                    reason: protocol::ByeReason::Done,
                },
            ),
            random_frame(&mut dice),
            forged(
                huge,
                0,
                0,
                Message::Hello {
                    rig: "manipulator".into(),
                    exchange_period: 1e-3,
                    slowdown: 1.0,
                },
            ),
        ] {
            as_master.send_to(&bytes, robot.addr).unwrap();
        }
        for bytes in [
            forged(
                huge,
                k,
                wrong,
                Message::Reply {
                    status: Status(Status::OK),
                    values: [9.0; SLOTS],
                },
            ),
            forged(huge, 0, wrong, Message::Heartbeat),
            forged(
                huge,
                0,
                wrong,
                Message::Bye {
                    reason: protocol::ByeReason::Watchdog,
                },
            ),
            random_frame(&mut dice),
            forged(
                huge,
                0,
                wrong,
                Message::Reject {
                    robot_version: 2,
                    reason: "go away".into(),
                },
            ),
        ] {
            robot.spoof.send_to(&bytes, me).unwrap();
        }
        let v = [k as f64; SLOTS];
        match link.exchange(&v, LOCKSTEP).unwrap() {
            Exchange::Reply { values, .. } => assert_eq!(values, v.map(|x| 2.0 * x)),
            Exchange::Lost => panic!("exchange {k} lost"),
        }
    }
    let c = link.counters;
    assert_eq!((c.on_time, c.lost, c.late), (n as u64, 0, 0), "{c:?}");
    assert_eq!(
        (c.duplicated, c.reordered, c.unexpected),
        (0, 0, 0),
        "{c:?}"
    );
    // The five forged, and the robot's reject of the hello without a session id
    // (sent to the master's address the forger used): not of the session either.
    assert_eq!(
        c.foreign + c.corrupted,
        (per_exchange + 1) * n as u64,
        "{c:?}"
    );
    link.bye().unwrap();
    eventually("the bye", || !robot.ends.lock().unwrap().is_empty());
    assert_eq!(*robot.ends.lock().unwrap(), vec![SessionEnd::Bye]);
    assert_eq!(robot.commands.load(Ordering::SeqCst), n as u64);
    let served = robot.stop();
    assert_eq!(served.on_time, n as u64);
    // The hello with session 0 is refused with a reject (not counted); the rest
    // are foreign or corrupted.
    assert_eq!(
        served.foreign + served.corrupted + served.wrong_version,
        (per_exchange - 1) * n as u64,
        "{served:?}"
    );
}

/// A hello from someone else while a master's session is alive is ignored; a
/// session whose master went silent before commanding (the robot never moved) is
/// released after the watchdog time (1 s), and the next master's repeated hello
/// takes the robot.
#[test]
fn a_session_is_taken_over_only_after_its_master_went_silent() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    // Someone says hello first and goes silent before commanding.
    let squatter = UdpSocket::bind(loopback()).unwrap();
    squatter
        .send_to(
            &forged(
                1,
                0,
                0xbad,
                Message::Hello {
                    rig: "manipulator".into(),
                    exchange_period: 1e-3,
                    slowdown: 1.0,
                },
            ),
            robot.addr,
        )
        .unwrap();
    squatter
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut buf = [0u8; 256];
    let (n, _) = squatter.recv_from(&mut buf).unwrap();
    assert!(matches!(
        protocol::decode(&buf[..n]).unwrap().message,
        Message::Welcome { .. }
    ));
    // The master's hello is ignored while the squatter's session is young, and
    // taken when the master repeats it after 1 s of the squatter's silence.
    let mut link = connect_to(robot.addr, Duration::from_secs(5)).unwrap();
    for _ in 0..10 {
        assert!(matches!(
            link.exchange(&[0.5; SLOTS], LOCKSTEP).unwrap(),
            Exchange::Reply { .. }
        ));
    }
    // Now the squatter's hello (a new session of its own) is ignored (counted as
    // foreign, below): the master is alive; its exchanges go on.
    squatter
        .send_to(
            &forged(
                2,
                0,
                0xbad2,
                Message::Hello {
                    rig: "manipulator".into(),
                    exchange_period: 1e-3,
                    slowdown: 1.0,
                },
            ),
            robot.addr,
        )
        .unwrap();
    for _ in 0..10 {
        assert!(matches!(
            link.exchange(&[0.5; SLOTS], LOCKSTEP).unwrap(),
            Exchange::Reply { .. }
        ));
    }
    squatter.set_nonblocking(true).unwrap();
    let mut to_squatter = 0;
    while let Ok((n, _)) = squatter.recv_from(&mut buf) {
        if let Ok(f) = protocol::decode(&buf[..n]) {
            assert_eq!(
                f.session, 0xbad,
                "only the squatter's own first session answered"
            );
            to_squatter += 1;
        }
    }
    link.bye().unwrap();
    eventually("the bye", || !robot.ends.lock().unwrap().is_empty());
    let commands = robot.commands.clone();
    let served = robot.stop();
    // The master's first hellos while the squatter held the robot, and the
    // squatter's second hello while the master did.
    assert!(served.foreign >= 2, "{served:?}");
    assert_eq!(commands.load(Ordering::SeqCst), 20);
    // The welcome, the channels and heartbeats of its own session only.
    assert!(to_squatter > MANIPULATOR.channels.len(), "{to_squatter}");
}

/// The robot's end never answers a command twice: a duplicated command (the same
/// sequence sent again) and an older one are dropped and counted; a command from an
/// address that said no hello is not served.
#[test]
fn the_robot_answers_each_command_once_and_only_in_a_session() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    let stranger = UdpSocket::bind(loopback()).unwrap();
    stranger
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let command_of = |sequence: u32, session: u64| {
        protocol::encode(&Frame {
            sequence,
            echo: 0,
            timestamp_ns: 0,
            session,
            message: Message::Command {
                values: [1.0; SLOTS],
                step_ns: 0,
            },
        })
        .unwrap()
    };
    let command = |sequence: u32| command_of(sequence, 0x51);
    // No hello: not served.
    stranger.send_to(&command(1), robot.addr).unwrap();
    let mut buf = [0u8; 256];
    assert!(
        stranger.recv_from(&mut buf).is_err(),
        "a command without a hello was answered"
    );
    // A session by hand: hello, then commands 10, 10 (duplicate), 9 (older), 11.
    let hello = protocol::encode(&Frame {
        sequence: 5,
        echo: 0,
        timestamp_ns: 0,
        session: 0x51,
        message: Message::Hello {
            rig: "manipulator".into(),
            exchange_period: 1e-3,
            slowdown: 1.0,
        },
    })
    .unwrap();
    stranger.send_to(&hello, robot.addr).unwrap();
    // The welcome and one channel frame per channel.
    for _ in 0..=MANIPULATOR.channels.len() {
        stranger.recv_from(&mut buf).unwrap();
    }
    for seq in [10, 10, 9, 11] {
        stranger.send_to(&command(seq), robot.addr).unwrap();
    }
    // Not of the session: another session's id from the master's address, and the
    // session's id from another address.
    stranger.send_to(&command_of(12, 0x52), robot.addr).unwrap();
    let other = UdpSocket::bind(loopback()).unwrap();
    other.send_to(&command(13), robot.addr).unwrap();
    let mut echoes = Vec::new();
    while let Ok((n, _)) = stranger.recv_from(&mut buf) {
        if let Ok(Frame {
            echo,
            message: Message::Reply { .. },
            ..
        }) = protocol::decode(&buf[..n])
        {
            echoes.push(echo);
        }
    }
    assert_eq!(echoes, vec![10, 11], "one reply per new command");
    let counters = robot.stop();
    assert_eq!(
        (
            counters.duplicated,
            counters.reordered,
            counters.unexpected,
            counters.foreign
        ),
        (1, 1, 1, 2),
        "{counters:?}"
    );
}

/// A robot that ends the session (bye) fails the master's next exchange at once,
/// naming it, instead of after the loss limit.
#[test]
fn a_robot_that_says_bye_ends_the_session_at_once() {
    let mut ep =
        RobotEndpoint::bind(loopback(), MANIPULATOR, 1e4, 2e4, Duration::from_secs(1)).unwrap();
    let addr = ep.local_addr().unwrap();
    let robot = thread::spawn(move || {
        let mut side = Doubler::new();
        // Serve the hello and a few commands, then say bye.
        let until = Instant::now() + Duration::from_millis(300);
        ep.serve(&mut side, until).unwrap();
        ep.bye();
    });
    let mut link = connect_to(addr, Duration::from_millis(500)).unwrap();
    let waiting = Waiting {
        timeout: Duration::from_millis(100),
        busy_poll: false,
    };
    let started = Instant::now();
    let error = loop {
        match link.exchange(&[0.0; SLOTS], waiting) {
            Ok(_) => assert!(started.elapsed() < Duration::from_secs(2), "no bye seen"),
            Err(e) => break e,
        }
    };
    robot.join().unwrap();
    assert!(matches!(error, LinkError::RobotEnded), "{error}");
    assert!(
        error.to_string().contains("the robot ended the session"),
        "{error}"
    );
}
