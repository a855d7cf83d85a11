//! The two ends of the protocol on loopback: handshake and its refusals, exchanges,
//! faults (loss, duplication, reordering, delay), foreign and corrupted datagrams,
//! loss limits, and the robot's watchdog.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use hardware_adapter::link::{
    Exchange, Faults, LinkError, LossLimits, RobotEndpoint, RobotLink, RobotSide, Waiting,
};
use hardware_adapter::protocol::{self, Frame, Message, SLOTS, Status};
use hardware_adapter::rigs::{AQUARIUM, MANIPULATOR, Rig};

fn loopback() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

/// A robot whose reply is twice the command; counts its watchdog stops.
struct Doubler {
    stops: Arc<AtomicU64>,
}

impl RobotSide for Doubler {
    fn command(&mut self, values: &[f64; SLOTS]) -> (Status, [f64; SLOTS]) {
        (Status(Status::OK), values.map(|v| 2.0 * v))
    }
    fn stop(&mut self) {
        self.stops.fetch_add(1, Ordering::SeqCst);
    }
}

struct Robot {
    addr: SocketAddr,
    quit: Arc<AtomicBool>,
    stops: Arc<AtomicU64>,
    watchdog_at: Arc<Mutex<Option<Instant>>>,
    handle: Option<thread::JoinHandle<hardware_adapter::link::Counters>>,
}

impl Robot {
    fn start(rig: Rig, faults: Faults, watchdog: Duration) -> Robot {
        let mut ep = RobotEndpoint::bind(loopback(), rig, 10_000.0, 20_000.0, watchdog).unwrap();
        ep.faults = faults;
        let addr = ep.local_addr().unwrap();
        let quit = Arc::new(AtomicBool::new(false));
        let stops = Arc::new(AtomicU64::new(0));
        let watchdog_at = Arc::new(Mutex::new(None));
        let (q, s, w) = (quit.clone(), stops.clone(), watchdog_at.clone());
        let handle = thread::spawn(move || {
            let mut side = Doubler { stops: s.clone() };
            while !q.load(Ordering::SeqCst) {
                let before = s.load(Ordering::SeqCst);
                if !ep
                    .serve(&mut side, Instant::now() + Duration::from_millis(2))
                    .unwrap()
                {
                    break;
                }
                if s.load(Ordering::SeqCst) > before {
                    w.lock().unwrap().get_or_insert(Instant::now());
                }
            }
            ep.counters
        });
        Robot {
            addr,
            quit,
            stops,
            watchdog_at,
            handle: Some(handle),
        }
    }

    fn stop(mut self) -> hardware_adapter::link::Counters {
        self.quit.store(true, Ordering::SeqCst);
        self.handle.take().unwrap().join().unwrap()
    }
}

const BLOCKING: Waiting = Waiting {
    timeout: Duration::from_millis(20),
    busy_poll: false,
};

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
                    timeout: Duration::from_millis(50),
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
                assert!(round_trip < Duration::from_millis(50));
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
    assert_eq!(reject.echo, 9);
    match reject.message {
        Message::Reject {
            robot_version,
            reason,
        } => {
            assert_eq!(robot_version, 1);
            assert!(
                reason.contains("version 1") && reason.contains("version 7"),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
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
            message: Message::Reject {
                robot_version: 2,
                reason: "version 2 only".into(),
            },
        };
        fake.send_to(&protocol::encode_version(&r, 2).unwrap(), from)
            .unwrap();
    });
    let e = RobotLink::connect(
        loopback(),
        fake_addr,
        &MANIPULATOR,
        1e-3,
        1.0,
        Duration::from_millis(500),
        LossLimits::default(),
    )
    .err()
    .unwrap();
    answer.join().unwrap();
    assert_eq!(
        e.to_string(),
        "the robot speaks protocol version 2, this master version 1: update one side"
    );
    // Nobody there.
    let silent = UdpSocket::bind(loopback()).unwrap();
    let e = RobotLink::connect(
        loopback(),
        silent.local_addr().unwrap(),
        &MANIPULATOR,
        1e-3,
        1.0,
        Duration::from_millis(100),
        LossLimits::default(),
    )
    .err()
    .unwrap();
    assert!(matches!(e, LinkError::NoAnswer { .. }), "{e}");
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
    let n = 2000;
    let mut lost = 0;
    for k in 0..n {
        let mut v = [0.0; SLOTS];
        v[1] = k as f64;
        match link
            .exchange(
                &v,
                Waiting {
                    timeout: Duration::from_millis(5),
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
    let served = robot.stop();
    println!("master {c:?}\nrobot {served:?}");
    assert_eq!(c.lost, lost);
    assert_eq!(c.on_time + c.lost, n);
    // Lost: the dropped replies (5 %) and the held-back ones (5 %), which arrive
    // after the next command's reply and are refused as reordered.
    let rate = c.lost as f64 / n as f64;
    assert!(rate > 0.06 && rate < 0.16, "loss {rate}");
    assert!(c.duplicated > 40 && c.reordered > 40, "{c:?}");
    assert!(
        (c.lost as i64 - (served.lost as i64 + c.reordered as i64)).abs() <= 5,
        "every loss is a drop or a hold: {c:?} {served:?}"
    );
}

#[test]
fn datagrams_from_elsewhere_and_corrupted_ones_are_ignored_and_counted() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    let mut link = connect(&robot, &MANIPULATOR, LossLimits::default()).unwrap();
    let me = link.local_addr().unwrap();
    // A stranger sends a perfectly valid reply to the next command's sequence.
    let stranger = UdpSocket::bind(loopback()).unwrap();
    let forged = Frame {
        sequence: 99,
        echo: 3,
        timestamp_ns: 0,
        message: Message::Reply {
            status: Status(Status::OK),
            values: [7.0; SLOTS],
        },
    };
    stranger
        .send_to(&protocol::encode(&forged).unwrap(), me)
        .unwrap();
    match link.exchange(&[1.0; SLOTS], BLOCKING).unwrap() {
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
    let (mut link, _) = RobotLink::connect(
        loopback(),
        fake_addr,
        &MANIPULATOR,
        1e-3,
        1.0,
        Duration::from_millis(500),
        LossLimits::default(),
    )
    .unwrap();
    assert_eq!(
        link.exchange(&[0.0; SLOTS], BLOCKING).unwrap(),
        Exchange::Lost
    );
    serve.join().unwrap();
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

/// The master goes silent: the robot's watchdog stops it within its time (50 ms,
/// plus the 2 ms slices of its loop), and the first reply after commands resume
/// carries the watchdog bit.
#[test]
fn the_watchdog_stops_the_robot_when_commands_stop() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_millis(50));
    let mut link = connect(&robot, &MANIPULATOR, LossLimits::default()).unwrap();
    for _ in 0..20 {
        link.exchange(&[0.0; SLOTS], BLOCKING).unwrap();
    }
    let silent_from = Instant::now();
    thread::sleep(Duration::from_millis(150));
    let fired = robot
        .watchdog_at
        .lock()
        .unwrap()
        .expect("the watchdog fired");
    let after = fired.duration_since(silent_from);
    println!("watchdog fired {after:?} after the last command");
    assert!(
        after >= Duration::from_millis(50) && after < Duration::from_millis(80),
        "{after:?}"
    );
    assert_eq!(robot.stops.load(Ordering::SeqCst), 1);
    // Commands resume: the first reply says the watchdog had stopped the robot, the
    // next ones do not.
    let status = |link: &mut RobotLink| match link.exchange(&[0.0; SLOTS], BLOCKING).unwrap() {
        Exchange::Reply { status, .. } => status,
        Exchange::Lost => panic!("lost on a clean loopback"),
    };
    let first = status(&mut link);
    assert!(
        first.has(Status::WATCHDOG) && first.has(Status::OK),
        "{first:?}"
    );
    let next = status(&mut link);
    assert!(!next.has(Status::WATCHDOG), "{next:?}");
    robot.stop();
}

/// The robot's end never answers a command twice: a duplicated command (the same
/// sequence sent again) and an older one are dropped and counted; a command from an
/// address that said no hello is not served.
#[test]
fn the_robot_answers_each_command_once_and_only_in_a_session() {
    let robot = Robot::start(MANIPULATOR, Faults::default(), Duration::from_secs(1));
    let stranger = UdpSocket::bind(loopback()).unwrap();
    stranger
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let command = |sequence: u32| {
        protocol::encode(&Frame {
            sequence,
            echo: 0,
            timestamp_ns: 0,
            message: Message::Command {
                values: [1.0; SLOTS],
                step_ns: 0,
            },
        })
        .unwrap()
    };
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
        (counters.duplicated, counters.reordered, counters.unexpected),
        (1, 1, 1),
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
        let mut side = Doubler {
            stops: Arc::new(AtomicU64::new(0)),
        };
        // Serve the hello and a few commands, then say bye.
        let until = Instant::now() + Duration::from_millis(300);
        ep.serve(&mut side, until).unwrap();
        ep.bye();
    });
    let (mut link, _) = RobotLink::connect(
        loopback(),
        addr,
        &MANIPULATOR,
        1e-3,
        1.0,
        Duration::from_millis(500),
        LossLimits::default(),
    )
    .unwrap();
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
