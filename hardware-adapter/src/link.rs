//! The two ends of the protocol over UDP (PROTOCOL.md, "Session" and "Receiving"):
//! [`RobotLink`], the master's side (the hardware adapter FMU uses it), and
//! [`RobotEndpoint`], the robot's side (the robot emulator uses it, and a real
//! controller does the same in C or on an FPGA).
//!
//! A session is bound to the master's address and to a random 64-bit id the master
//! chooses for its hello; both sides drop, and count as foreign, every frame that
//! does not carry the id or comes from elsewhere, before anything else looks at it
//! (so a forged frame never moves the robot, ends the session or poisons the
//! sequence check). The master repeats its hello, backing off, until the handshake
//! timeout; the robot releases a session whose master has been silent for its
//! watchdog time, and a session its watchdog stopped is over (it says so with a bye):
//! it is never resumed.
//!
//! The master's exchange sends one command and waits for the reply that echoes it:
//! it drains everything waiting on the socket and keeps the newest on-time reply; a
//! reply to an older command is late, a datagram from another address or session is
//! ignored, and every kind of refused datagram is counted. A step without an on-time
//! reply is a loss; losses are bounded in a row and in a sliding window.

use std::collections::VecDeque;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use crate::protocol::{
    self, ByeReason, DecodeError, Direction, FRAME_LEN, Frame, Message, SLOTS, Status, VERSION,
};
use crate::rigs::Rig;

/// What went wrong on the link, with what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("network: {what}: {source}")]
    Io { what: String, source: io::Error },
    #[error(
        "the robot at {robot} did not answer {hellos} hellos within {timeout:?}: is it running, at that address and port, and is the port open? Is another master in a session with it (it takes a new master once the last one has been silent for its watchdog time)? A robot of protocol version 1 does not answer this master's version {VERSION}."
    )]
    NoAnswer {
        robot: SocketAddr,
        timeout: Duration,
        hellos: u32,
    },
    #[error("no random session id: the system's random source failed: {0}")]
    NoRandom(String),
    #[error(
        "the robot speaks protocol version {robot}, this master version {ours}: update one side"
    )]
    Version { robot: u16, ours: u16 },
    #[error("the robot refused the session: {0}")]
    Rejected(String),
    #[error(
        "the robot ended the session (it sent bye): it was stopped or shut down on its side; restart it and run again"
    )]
    RobotEnded,
    #[error(
        "the robot's watchdog stopped it: no command reached it for its watchdog time ({watchdog} s), so it stopped and ended the session (it never resumes one); the master's loop stalled or the link dropped commands: see the run's lateness and the link's losses"
    )]
    RobotWatchdog { watchdog: f64 },
    #[error(
        "the master ended this session (bye, at the experiment's stop time): no exchange after it"
    )]
    Closed,
    #[error("the robot is a {robot} rig, the experiment expects a {expected} rig")]
    WrongRig { robot: String, expected: String },
    #[error("the robot's channels differ from the {rig} rig's: {difference}")]
    Channels { rig: String, difference: String },
    #[error(
        "{consecutive} replies lost in a row (limit {limit}): the link or the robot stopped; last success rate {rate:.0} % over the last {window} exchanges"
    )]
    ConsecutiveLosses {
        consecutive: u32,
        limit: u32,
        rate: f64,
        window: usize,
    },
    #[error(
        "{losses} of the last {window} exchanges lost (limit {limit}): the link is too unreliable for this exchange rate"
    )]
    WindowLosses {
        losses: u32,
        window: usize,
        limit: u32,
    },
}

fn io_error(what: &str) -> impl FnOnce(io::Error) -> LinkError + '_ {
    move |source| LinkError::Io {
        what: what.to_owned(),
        source,
    }
}

/// Counts of everything a receiver refused or found wrong, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub sent: u64,
    pub on_time: u64,
    pub lost: u64,
    pub late: u64,
    pub duplicated: u64,
    pub reordered: u64,
    pub foreign: u64,
    pub corrupted: u64,
    pub wrong_version: u64,
    pub unexpected: u64,
}

/// Bounds on losses: at most `consecutive` in a row and `window_limit` within the
/// last `window` exchanges.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LossLimits {
    pub consecutive: u32,
    pub window: usize,
    pub window_limit: u32,
}

impl Default for LossLimits {
    fn default() -> Self {
        LossLimits {
            consecutive: 20,
            window: 100,
            window_limit: 20,
        }
    }
}

/// How long to wait for a reply, and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waiting {
    /// At most this long after sending (the caller keeps it between one exchange
    /// period and a hard bound).
    pub timeout: Duration,
    /// Spin on a non-blocking socket instead of sleeping in `recv` (a blocking
    /// receive costs tens of microseconds of wake-up on this class of machine).
    pub busy_poll: bool,
}

/// One exchange's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Exchange {
    Reply {
        status: Status,
        values: [f64; SLOTS],
        round_trip: Duration,
        /// The reply's sender timestamp: the robot's clock (ns), not the master's.
        robot_time_ns: u64,
    },
    Lost,
}

/// Whether `sequence` is newer than the newest seen (sequence numbers wrap: the
/// signed difference decides); a repeat counts as duplicated, an older one as
/// reordered.
fn fresh(sequence: u32, newest: Option<u32>, counters: &mut Counters) -> bool {
    let Some(newest) = newest else {
        return true;
    };
    match (sequence.wrapping_sub(newest) as i32).cmp(&0) {
        std::cmp::Ordering::Greater => true,
        std::cmp::Ordering::Equal => {
            counters.duplicated += 1;
            false
        }
        std::cmp::Ordering::Less => {
            counters.reordered += 1;
            false
        }
    }
}

/// A fresh session id: random, never 0 (0 marks a frame of no session).
fn new_session_id() -> Result<u64, LinkError> {
    loop {
        let id = getrandom::u64().map_err(|e| LinkError::NoRandom(e.to_string()))?;
        if id != 0 {
            return Ok(id);
        }
    }
}

/// The master repeats its hello after this, doubling up to [`HELLO_RETRY_MAX`].
const HELLO_RETRY_FIRST: Duration = Duration::from_millis(50);
const HELLO_RETRY_MAX: Duration = Duration::from_millis(400);

/// Waits until `socket` has something to read or `deadline` has passed; false when
/// it passed. poll(2) with a nanosecond timeout: a socket's receive timeout
/// (SO_RCVTIMEO) is rounded up to the kernel's tick, 4 to 10 ms, which would make a
/// 0.5 ms reply deadline a 4 ms one. The socket stays non-blocking throughout (no
/// mode or timeout to set per receive).
fn wait_readable(socket: &UdpSocket, deadline: Instant) -> io::Result<bool> {
    use rustix::event::{PollFd, PollFlags, Timespec, poll};
    loop {
        let now = Instant::now();
        if now >= deadline {
            return Ok(false);
        }
        let left = Timespec::try_from(deadline - now).unwrap_or(Timespec {
            tv_sec: i64::MAX,
            tv_nsec: 0,
        });
        let mut fds = [PollFd::new(socket, PollFlags::IN)];
        match poll(&mut fds, Some(&left)) {
            Ok(0) => return Ok(false),
            Ok(_) => return Ok(true),
            Err(rustix::io::Errno::INTR) => continue,
            Err(e) => return Err(e.into()),
        }
    }
}

/// A decoded datagram and where it came from.
fn receive(socket: &UdpSocket, buf: &mut [u8; FRAME_LEN + 1]) -> io::Result<(usize, SocketAddr)> {
    socket.recv_from(buf)
}

/// The master's end.
pub struct RobotLink {
    socket: UdpSocket,
    robot: SocketAddr,
    /// This session's id (random; every frame of the session carries it).
    session: u64,
    /// The robot's watchdog time (s), from its welcome.
    watchdog: f64,
    sequence: u32,
    newest_peer_sequence: Option<u32>,
    started: Instant,
    pub counters: Counters,
    limits: LossLimits,
    consecutive: u32,
    /// The last `limits.window` exchanges (on time or not), and how many of them
    /// were lost: kept as a count, so the accounting is O(1) per exchange.
    recent: VecDeque<bool>,
    recent_losses: u32,
    /// The robot sent bye, and why: the session is over.
    robot_ended: Option<ByeReason>,
    /// This side said bye.
    closed: bool,
    /// In the handshake: a reject in version 1's layout (no session id) is read.
    handshaking: bool,
}

/// What the robot said in its welcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Welcome {
    pub rig: String,
    pub control_rate: f64,
    pub max_exchange_rate: f64,
    pub watchdog: f64,
}

impl RobotLink {
    /// Binds `local`, says hello to `robot` for `rig` (again, backing off from 50 to
    /// 400 ms, until `timeout`), and checks the welcome and the channels against the
    /// rig's table.
    pub fn connect(
        local: SocketAddr,
        robot: SocketAddr,
        rig: &Rig,
        exchange_period: f64,
        slowdown: f64,
        timeout: Duration,
        limits: LossLimits,
    ) -> Result<(RobotLink, Welcome), LinkError> {
        let socket = UdpSocket::bind(local).map_err(io_error(&format!("cannot bind {local}")))?;
        Self::connect_on(
            socket,
            robot,
            rig,
            exchange_period,
            slowdown,
            timeout,
            limits,
        )
    }

    /// [`RobotLink::connect`] on a socket the caller bound (to a device, a port
    /// range, or with options of its own).
    pub fn connect_on(
        socket: UdpSocket,
        robot: SocketAddr,
        rig: &Rig,
        exchange_period: f64,
        slowdown: f64,
        timeout: Duration,
        limits: LossLimits,
    ) -> Result<(RobotLink, Welcome), LinkError> {
        let session = new_session_id()?;
        socket
            .set_nonblocking(true)
            .map_err(io_error("socket mode"))?;
        let mut link = RobotLink {
            socket,
            robot,
            session,
            watchdog: 0.0,
            // From a random start, so that a reject forged for a hello must guess its
            // sequence as well.
            sequence: (session >> 32) as u32,
            newest_peer_sequence: None,
            started: Instant::now(),
            counters: Counters::default(),
            limits,
            consecutive: 0,
            recent: VecDeque::with_capacity(limits.window + 1),
            recent_losses: 0,
            robot_ended: None,
            closed: false,
            handshaking: true,
        };
        let hello = Message::Hello {
            rig: rig.name.into(),
            exchange_period,
            slowdown,
        };
        let first_hello = link.send(hello.clone())?;
        let mut hellos = 1;
        // A welcome or reject answers one of the hellos sent (consecutive sequences).
        let answers_hello = |echo: u32, hellos: u32| echo.wrapping_sub(first_hello) < hellos;
        let deadline = Instant::now() + timeout;
        let mut retry = HELLO_RETRY_FIRST;
        let mut next_hello = Instant::now() + retry;
        let mut welcome = None;
        // By index: a repeated hello may be answered twice.
        let mut channels = std::collections::BTreeMap::new();
        loop {
            let Some(frame) = link.next_frame(deadline.min(next_hello))? else {
                if Instant::now() >= deadline {
                    return Err(LinkError::NoAnswer {
                        robot,
                        timeout,
                        hellos,
                    });
                }
                link.send(hello.clone())?;
                hellos += 1;
                retry = (retry * 2).min(HELLO_RETRY_MAX);
                next_hello = Instant::now() + retry;
                continue;
            };
            match frame.message {
                Message::Reject {
                    robot_version,
                    reason,
                } if answers_hello(frame.echo, hellos) => {
                    if robot_version != VERSION {
                        return Err(LinkError::Version {
                            robot: robot_version,
                            ours: VERSION,
                        });
                    }
                    return Err(LinkError::Rejected(reason));
                }
                Message::Welcome {
                    rig: name,
                    control_rate,
                    max_exchange_rate,
                    watchdog,
                    channels: n,
                } if answers_hello(frame.echo, hellos) => {
                    if name != rig.name {
                        // The session ends (the robot takes the next master at once).
                        let _ = link.bye();
                        return Err(LinkError::WrongRig {
                            robot: name,
                            expected: rig.name.into(),
                        });
                    }
                    welcome = Some((
                        Welcome {
                            rig: name,
                            control_rate,
                            max_exchange_rate,
                            watchdog,
                        },
                        n,
                    ));
                }
                Message::Channel {
                    index,
                    direction,
                    slot,
                    name,
                    unit,
                } => {
                    channels.insert(index, (index, direction, slot, name, unit));
                }
                _ => link.counters.unexpected += 1,
            }
            if let Some((w, n)) = &welcome
                && channels.len() as u32 >= *n
            {
                let got: Vec<_> = channels.values().cloned().collect();
                if let Err(e) = check_channels(rig, &got) {
                    let _ = link.bye();
                    return Err(e);
                }
                let w = w.clone();
                link.watchdog = w.watchdog;
                link.handshaking = false;
                return Ok((link, w));
            }
        }
    }

    fn send(&mut self, message: Message) -> Result<u32, LinkError> {
        self.sequence = self.sequence.wrapping_add(1);
        let frame = Frame {
            sequence: self.sequence,
            echo: 0,
            timestamp_ns: self.started.elapsed().as_nanos() as u64,
            session: self.session,
            message,
        };
        let bytes = protocol::encode(&frame).map_err(|e| LinkError::Io {
            what: "encoding a frame".into(),
            source: io::Error::new(io::ErrorKind::InvalidInput, e.0),
        })?;
        self.socket
            .send_to(&bytes, self.robot)
            .map_err(io_error("sending to the robot"))?;
        self.counters.sent += 1;
        Ok(self.sequence)
    }

    /// The next valid frame from the robot before `deadline` (sleeping in poll until
    /// one comes), counting and skipping anything else.
    fn next_frame(&mut self, deadline: Instant) -> Result<Option<Frame>, LinkError> {
        let mut buf = [0u8; FRAME_LEN + 1];
        loop {
            match receive(&self.socket, &mut buf) {
                Ok((n, from)) => {
                    if let Some(f) = self.accept(&buf[..n], from) {
                        return Ok(Some(f));
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    if !wait_readable(&self.socket, deadline)
                        .map_err(io_error("waiting for the robot"))?
                    {
                        return Ok(None);
                    }
                }
                Err(e) => return Err(io_error("receiving from the robot")(e)),
            }
        }
    }

    /// Decodes and checks a datagram; counts what it refuses. Only frames from the
    /// robot's address with this session's id are of the session. In the handshake,
    /// a reject in version 1's layout (which has no id) is read too, checked by its
    /// echo of a hello's sequence and kept out of the sequence check.
    fn accept(&mut self, bytes: &[u8], from: SocketAddr) -> Option<Frame> {
        if from != self.robot {
            self.counters.foreign += 1;
            return None;
        }
        match protocol::decode(bytes) {
            Ok(f) => {
                if self.handshaking
                    && f.session == 0
                    && matches!(
                        f.message,
                        Message::Reject {
                            robot_version: 1,
                            ..
                        }
                    )
                {
                    return Some(f);
                }
                if f.session != self.session {
                    self.counters.foreign += 1;
                    return None;
                }
                if !fresh(f.sequence, self.newest_peer_sequence, &mut self.counters) {
                    return None;
                }
                self.newest_peer_sequence = Some(f.sequence);
                Some(f)
            }
            Err(DecodeError::Version { .. }) => {
                self.counters.wrong_version += 1;
                None
            }
            Err(_) => {
                self.counters.corrupted += 1;
                None
            }
        }
    }

    /// Sends `values` as a command and waits for its reply (the step is the
    /// announced exchange period).
    pub fn exchange(
        &mut self,
        values: &[f64; SLOTS],
        waiting: Waiting,
    ) -> Result<Exchange, LinkError> {
        self.exchange_step(values, 0, waiting)
    }

    /// [`RobotLink::exchange`] for a step `step_ns` long (ns of physical time; 0: the
    /// announced exchange period), which the command carries.
    pub fn exchange_step(
        &mut self,
        values: &[f64; SLOTS],
        step_ns: u32,
        waiting: Waiting,
    ) -> Result<Exchange, LinkError> {
        if let Some(reason) = self.robot_ended {
            return Err(self.ended(reason));
        }
        if self.closed {
            return Err(LinkError::Closed);
        }
        // What came since the last exchange (late replies, a flood of foreign
        // datagrams) is read and counted now, so it neither fills the socket's buffer
        // (where the kernel would drop this command's reply) nor waits in front of
        // the reply. No reply can echo the next sequence yet: replies read here are
        // late. One receive (nothing waiting) when the link is quiet.
        let mut stale = None;
        self.drain(self.sequence.wrapping_add(1), Instant::now(), &mut stale)?;
        if let Some(reason) = self.robot_ended {
            return Err(self.ended(reason));
        }
        let sent_at = Instant::now();
        let seq = self.send(Message::Command {
            values: *values,
            step_ns,
        })?;
        let deadline = sent_at + waiting.timeout;
        let mut answer = None;
        let mut buf = [0u8; FRAME_LEN + 1];
        if waiting.busy_poll {
            // Spin until the reply or the deadline, then drain what else is waiting.
            loop {
                match receive(&self.socket, &mut buf) {
                    Ok((n, from)) => {
                        if let Some(f) = self.accept(&buf[..n], from) {
                            self.take(f, seq, sent_at, &mut answer);
                        }
                        if answer.is_some() {
                            self.drain(seq, sent_at, &mut answer)?;
                            break;
                        }
                        if self.robot_ended.is_some() {
                            break;
                        }
                    }
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                        if Instant::now() >= deadline {
                            break;
                        }
                        std::hint::spin_loop();
                    }
                    Err(e) => return Err(io_error("receiving from the robot")(e)),
                }
            }
        } else {
            while answer.is_none() && self.robot_ended.is_none() {
                let Some(f) = self.next_frame(deadline)? else {
                    break;
                };
                self.take(f, seq, sent_at, &mut answer);
            }
            if answer.is_some() {
                self.drain(seq, sent_at, &mut answer)?;
            }
        }
        if let Some(reason) = self.robot_ended
            && answer.is_none()
        {
            return Err(self.ended(reason));
        }
        self.account(answer.is_some())?;
        Ok(answer.unwrap_or(Exchange::Lost))
    }

    /// Reads everything else waiting, newest on-time reply wins.
    fn drain(
        &mut self,
        seq: u32,
        sent_at: Instant,
        answer: &mut Option<Exchange>,
    ) -> Result<(), LinkError> {
        let mut buf = [0u8; FRAME_LEN + 1];
        loop {
            match receive(&self.socket, &mut buf) {
                Ok((n, from)) => {
                    if let Some(f) = self.accept(&buf[..n], from) {
                        self.take(f, seq, sent_at, answer);
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(());
                }
                Err(e) => return Err(io_error("receiving from the robot")(e)),
            }
        }
    }

    fn take(&mut self, f: Frame, seq: u32, sent_at: Instant, answer: &mut Option<Exchange>) {
        match f.message {
            Message::Reply { status, values } if f.echo == seq => {
                if answer.is_some() {
                    self.counters.duplicated += 1;
                }
                *answer = Some(Exchange::Reply {
                    status,
                    values,
                    round_trip: sent_at.elapsed(),
                    robot_time_ns: f.timestamp_ns,
                });
            }
            Message::Reply { .. } => self.counters.late += 1,
            Message::Heartbeat => {}
            // Answers to a repeated hello that came after the handshake was done.
            Message::Welcome { .. } | Message::Channel { .. } => {}
            Message::Bye { reason } => self.robot_ended = Some(reason),
            _ => self.counters.unexpected += 1,
        }
    }

    fn ended(&self, reason: ByeReason) -> LinkError {
        match reason {
            ByeReason::Done => LinkError::RobotEnded,
            ByeReason::Watchdog => LinkError::RobotWatchdog {
                watchdog: self.watchdog,
            },
        }
    }

    fn account(&mut self, on_time: bool) -> Result<(), LinkError> {
        if on_time {
            self.counters.on_time += 1;
            self.consecutive = 0;
        } else {
            self.counters.lost += 1;
            self.consecutive += 1;
        }
        self.recent.push_back(on_time);
        self.recent_losses += u32::from(!on_time);
        if self.recent.len() > self.limits.window && self.recent.pop_front() == Some(false) {
            self.recent_losses -= 1;
        }
        if self.consecutive > self.limits.consecutive {
            return Err(LinkError::ConsecutiveLosses {
                consecutive: self.consecutive,
                limit: self.limits.consecutive,
                rate: 100.0 * self.success_rate(),
                window: self.recent.len(),
            });
        }
        let losses = self.recent_losses;
        if losses > self.limits.window_limit {
            return Err(LinkError::WindowLosses {
                losses,
                window: self.limits.window,
                limit: self.limits.window_limit,
            });
        }
        Ok(())
    }

    /// Share of on-time replies over the last `window` exchanges (1 before any).
    pub fn success_rate(&self) -> f64 {
        if self.recent.is_empty() {
            return 1.0;
        }
        (self.recent.len() as u32 - self.recent_losses) as f64 / self.recent.len() as f64
    }

    /// Ends the session (once: a second call sends nothing).
    pub fn bye(&mut self) -> Result<(), LinkError> {
        if std::mem::replace(&mut self.closed, true) {
            return Ok(());
        }
        self.send(Message::Bye {
            reason: ByeReason::Done,
        })
        .map(drop)
    }

    /// This session's id.
    pub fn session(&self) -> u64 {
        self.session
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }
}

fn check_channels(
    rig: &Rig,
    got: &[(u32, Direction, u8, String, String)],
) -> Result<(), LinkError> {
    let differ = |difference: String| {
        Err(LinkError::Channels {
            rig: rig.name.into(),
            difference,
        })
    };
    if got.len() != rig.channels.len() {
        return differ(format!(
            "{} channels announced, the rig has {}",
            got.len(),
            rig.channels.len()
        ));
    }
    for (i, want) in rig.channels.iter().enumerate() {
        let Some(c) = got.iter().find(|c| c.0 as usize == i) else {
            return differ(format!("channel {i} was not announced"));
        };
        if (c.1, c.2, c.3.as_str(), c.4.as_str())
            != (want.direction, want.slot, want.name, want.unit)
        {
            return differ(format!(
                "channel {i} is {} ({}, {:?}, slot {}), expected {} ({}, {:?}, slot {})",
                c.3, c.4, c.1, c.2, want.name, want.unit, want.direction, want.slot
            ));
        }
    }
    Ok(())
}

/// Faults the robot's side injects into its replies, for tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Probability of dropping a reply.
    pub loss: f64,
    /// Probability of sending a reply twice.
    pub duplicate: f64,
    /// Probability of holding a reply back and sending it after the next one.
    pub reorder: f64,
    /// Probability of flipping one random bit of a reply (its CRC then fails).
    pub corrupt: f64,
    /// Delay before replying, and its uniform jitter (both s).
    pub delay: f64,
    pub jitter: f64,
}

/// What a robot's side injected (its [`Faults`]), so a test can hold the other
/// side's counts against it: every dropped reply is a loss there, every corrupted
/// one a refusal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injected {
    pub dropped: u64,
    pub corrupted: u64,
    pub duplicated: u64,
    pub reordered: u64,
}

/// A small deterministic generator (xorshift64*), so fault patterns repeat.
#[derive(Debug, Clone)]
pub struct Dice(u64);

impl Dice {
    pub fn new(seed: u64) -> Self {
        Dice(seed.max(1))
    }
    /// Uniform in [0, 1).
    pub fn roll(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What the robot's model does with a command.
pub trait RobotSide {
    /// A master opened a session with this exchange period (s, physical) and slow-down.
    fn hello(&mut self, _exchange_period: f64, _slowdown: f64) {}
    /// The command's values (by slot); returns the status and the reply's values.
    fn command(&mut self, values: &[f64; SLOTS]) -> (Status, [f64; SLOTS]);
    /// [`RobotSide::command`] with the step's length the command carries (ns of
    /// physical time; 0: the announced exchange period). A lock-step robot advances
    /// by it; the default ignores it.
    fn command_step(&mut self, values: &[f64; SLOTS], _step_ns: u32) -> (Status, [f64; SLOTS]) {
        self.command(values)
    }
    /// The watchdog fired: stop (hold, zero torque).
    fn stop(&mut self);
}

/// The longest exchange period a robot takes in a hello (s): a robot slowed down
/// 20 x at 1 ms is 20 ms; anything beyond is a bad or forged hello.
pub const MAX_EXCHANGE_PERIOD: f64 = 10.0;

/// How a robot's session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionEnd {
    /// The master said bye.
    Bye,
    /// No command came for the watchdog time: the robot stopped, said bye (reason
    /// watchdog) and released the session.
    Watchdog,
}

/// The robot's session: its master's address and id, and what it has heard.
#[derive(Debug, Clone, Copy)]
struct Current {
    master: SocketAddr,
    id: u64,
    /// Whether a command was taken (the robot moved): then the watchdog runs.
    commanded: bool,
    /// The last valid frame of the session from the master.
    last_heard: Instant,
}

/// The robot's end: answers hellos for its rig and commands through a [`RobotSide`].
pub struct RobotEndpoint {
    socket: UdpSocket,
    rig: Rig,
    control_rate: f64,
    max_exchange_rate: f64,
    watchdog: Duration,
    session: Option<Current>,
    sequence: u32,
    started: Instant,
    last_command: Option<Instant>,
    /// The newest command sequence taken in this session.
    newest_command: Option<u32>,
    last_sent: Instant,
    /// How the last session ended.
    ended: Option<SessionEnd>,
    /// The last session the robot ended itself (its master's address and id, and
    /// why): its frames get the bye again (the first may have been lost), its hellos
    /// a reject; it is never resumed.
    ended_session: Option<(SocketAddr, u64, ByeReason)>,
    pub faults: Faults,
    dice: Dice,
    held: Option<([u8; FRAME_LEN], SocketAddr)>,
    pub counters: Counters,
    /// The faults injected into replies so far.
    pub injected: Injected,
    /// Spin on a non-blocking socket instead of sleeping in `recv` (a few us of
    /// response instead of tens).
    pub busy_poll: bool,
}

impl RobotEndpoint {
    pub fn bind(
        local: SocketAddr,
        rig: Rig,
        control_rate: f64,
        max_exchange_rate: f64,
        watchdog: Duration,
    ) -> Result<Self, LinkError> {
        let socket = UdpSocket::bind(local).map_err(io_error(&format!("cannot bind {local}")))?;
        Self::on(socket, rig, control_rate, max_exchange_rate, watchdog)
    }

    /// [`RobotEndpoint::bind`] on a socket the caller bound.
    pub fn on(
        socket: UdpSocket,
        rig: Rig,
        control_rate: f64,
        max_exchange_rate: f64,
        watchdog: Duration,
    ) -> Result<Self, LinkError> {
        // Non-blocking for good: a receive never changes the socket's mode.
        socket
            .set_nonblocking(true)
            .map_err(io_error("socket mode"))?;
        Ok(RobotEndpoint {
            socket,
            rig,
            control_rate,
            max_exchange_rate,
            watchdog,
            session: None,
            sequence: 0,
            started: Instant::now(),
            last_command: None,
            newest_command: None,
            last_sent: Instant::now(),
            ended: None,
            ended_session: None,
            faults: Faults::default(),
            dice: Dice::new(0x5eed),
            held: None,
            counters: Counters::default(),
            injected: Injected::default(),
            busy_poll: false,
        })
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// How the last session ended (once [`RobotEndpoint::serve`] returned false).
    pub fn last_end(&self) -> Option<SessionEnd> {
        self.ended
    }

    /// Whether a master is in a session with the robot.
    pub fn in_session(&self) -> bool {
        self.session.is_some()
    }

    /// One frame of the robot's, on the stack (a reply allocates nothing).
    fn frame(&mut self, echo: u32, session: u64, message: Message) -> [u8; FRAME_LEN] {
        self.sequence = self.sequence.wrapping_add(1);
        let f = Frame {
            sequence: self.sequence,
            echo,
            timestamp_ns: self.started.elapsed().as_nanos() as u64,
            session,
            message,
        };
        protocol::encode(&f).expect("the robot's own frames encode")
    }

    fn send(&mut self, bytes: &[u8], to: SocketAddr) {
        if self.socket.send_to(bytes, to).is_ok() {
            self.counters.sent += 1;
            self.last_sent = Instant::now();
        }
    }

    /// Ends the session from the robot's side, saying why; the master's next
    /// exchange fails naming it.
    fn end(&mut self, reason: ByeReason) {
        if let Some(c) = self.session.take() {
            let bytes = self.frame(0, c.id, Message::Bye { reason });
            self.send(&bytes, c.master);
            self.ended_session = Some((c.master, c.id, reason));
        }
        self.last_command = None;
        self.newest_command = None;
    }

    /// Ends the session from the robot's side (shutting down).
    pub fn bye(&mut self) {
        self.end(ByeReason::Done);
    }

    /// Answers a hello of this version: a new session, the same session's hello
    /// repeated, or another master's while the robot is taken.
    fn hello(
        &mut self,
        side: &mut dyn RobotSide,
        frame: &Frame,
        from: SocketAddr,
        rig: &str,
        exchange_period: f64,
        slowdown: f64,
    ) {
        let reject = |ep: &mut Self, reason: String| {
            let bytes = ep.frame(
                frame.sequence,
                frame.session,
                Message::Reject {
                    robot_version: VERSION,
                    reason,
                },
            );
            ep.send(&bytes, from);
        };
        if rig != self.rig.name {
            let reason = format!(
                "this robot is a {} rig, the hello asks for {rig}",
                self.rig.name
            );
            return reject(self, reason);
        }
        if frame.session == 0 {
            return reject(self, "a hello must carry a session id other than 0".into());
        }
        if self
            .ended_session
            .is_some_and(|(a, id, _)| a == from && id == frame.session)
        {
            return reject(
                self,
                "this session was ended by the robot (see its bye); a new session needs a new id"
                    .into(),
            );
        }
        if !(exchange_period > 0.0 && exchange_period <= MAX_EXCHANGE_PERIOD) {
            return reject(
                self,
                format!(
                    "the hello's exchange period {exchange_period:?} s is not in (0, {MAX_EXCHANGE_PERIOD}] s"
                ),
            );
        }
        if 1.0 / exchange_period > self.max_exchange_rate * (1.0 + 1e-9) {
            return reject(
                self,
                format!(
                    "the hello asks for {:.0} exchanges per second; this robot sustains at most {:.0}",
                    1.0 / exchange_period,
                    self.max_exchange_rate
                ),
            );
        }
        if !(slowdown > 0.0 && slowdown <= 1e4) {
            return reject(
                self,
                format!("the hello's slow-down {slowdown:?} is not in (0, 1e4]"),
            );
        }
        if let Some(c) = self.session {
            if c.master == from && c.id == frame.session {
                if c.commanded {
                    // A hello of this session delayed past its first command.
                    self.counters.duplicated += 1;
                    return;
                }
                // The master repeated its hello: the answer was lost or is late.
                self.session = Some(Current {
                    last_heard: Instant::now(),
                    ..c
                });
                return self.welcome(frame.sequence, from, c.id);
            }
            if c.commanded || c.last_heard.elapsed() <= self.watchdog {
                // Taken: another master (or someone else) while this one is alive. A
                // commanded session ends only on its bye or its watchdog (which stops
                // the robot and tells its master), never here.
                self.counters.foreign += 1;
                return;
            }
            // The last master went silent before commanding (the robot never moved):
            // released.
        }
        self.session = Some(Current {
            master: from,
            id: frame.session,
            commanded: false,
            last_heard: Instant::now(),
        });
        self.newest_command = None;
        self.last_command = None;
        self.ended = None;
        side.hello(exchange_period, slowdown);
        self.welcome(frame.sequence, from, frame.session);
    }

    fn welcome(&mut self, echo: u32, to: SocketAddr, session: u64) {
        let welcome = Message::Welcome {
            rig: self.rig.name.into(),
            control_rate: self.control_rate,
            max_exchange_rate: self.max_exchange_rate,
            watchdog: self.watchdog.as_secs_f64(),
            channels: self.rig.channels.len() as u32,
        };
        let bytes = self.frame(echo, session, welcome);
        self.send(&bytes, to);
        for (i, c) in self.rig.channels.iter().enumerate() {
            let m = Message::Channel {
                index: i as u32,
                direction: c.direction,
                slot: c.slot,
                name: c.name.into(),
                unit: c.unit.into(),
            };
            let bytes = self.frame(0, session, m);
            self.send(&bytes, to);
        }
    }

    /// Serves until `until` has passed: one call per slice of the robot's own loop.
    /// Returns false once the session ended ([`RobotEndpoint::last_end`] says how).
    pub fn serve(&mut self, side: &mut dyn RobotSide, until: Instant) -> Result<bool, LinkError> {
        let mut buf = [0u8; FRAME_LEN + 1];
        loop {
            let now = Instant::now();
            if let Some(t) = self.last_command
                && self.session.is_some_and(|c| c.commanded)
                && now.duration_since(t) > self.watchdog
            {
                // The robot stops and the session is over: a master whose commands
                // stopped for this long is not trusted to resume.
                side.stop();
                self.end(ByeReason::Watchdog);
                self.ended = Some(SessionEnd::Watchdog);
                return Ok(false);
            }
            // Alive while nothing else is sent (the master's watchdog, if any).
            if let Some(c) = self.session
                && now.duration_since(self.last_sent) > self.watchdog / 2
            {
                let bytes = self.frame(0, c.id, Message::Heartbeat);
                self.send(&bytes, c.master);
            }
            if now >= until {
                return Ok(true);
            }
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(x) => x,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    if self.busy_poll {
                        std::hint::spin_loop();
                    } else {
                        // Until something comes, the watchdog's time or the slice's end.
                        let mut wake = until;
                        if let Some(t) = self.last_command
                            && self.session.is_some_and(|c| c.commanded)
                        {
                            wake = wake.min(t + self.watchdog + Duration::from_micros(100));
                        }
                        wait_readable(&self.socket, wake).map_err(io_error("waiting"))?;
                    }
                    continue;
                }
                Err(e) => return Err(io_error("receiving")(e)),
            };
            let frame = match protocol::decode(&buf[..n]) {
                Ok(f) => f,
                Err(DecodeError::Version { frame, .. }) => {
                    // Answer a hello of another version with our version, in the
                    // layout of its version where we know it, so the master can name
                    // both.
                    self.counters.wrong_version += 1;
                    if buf[6] == protocol::Kind::Hello as u8 {
                        let seq = u32::from_le_bytes(buf[8..12].try_into().expect("4 bytes"));
                        let reason = format!(
                            "this robot speaks protocol version {VERSION}, the hello version {frame}"
                        );
                        if frame == 1 {
                            self.sequence = self.sequence.wrapping_add(1);
                            let bytes = protocol::encode_reject_v1(
                                self.sequence,
                                seq,
                                self.started.elapsed().as_nanos() as u64,
                                VERSION,
                                &reason,
                            );
                            self.send(&bytes, from);
                        } else if n == FRAME_LEN {
                            let session =
                                u64::from_le_bytes(buf[24..32].try_into().expect("8 bytes"));
                            let bytes = self.frame(
                                seq,
                                session,
                                Message::Reject {
                                    robot_version: VERSION,
                                    reason,
                                },
                            );
                            self.send(&bytes, from);
                        }
                    }
                    continue;
                }
                Err(_) => {
                    self.counters.corrupted += 1;
                    continue;
                }
            };
            if let Message::Hello {
                rig,
                exchange_period,
                slowdown,
            } = &frame.message
            {
                let (rig, p, k) = (rig.clone(), *exchange_period, *slowdown);
                self.hello(side, &frame, from, &rig, p, k);
                continue;
            }
            // A frame of a session the robot ended: the bye again.
            if let Some((addr, id, reason)) = self.ended_session
                && from == addr
                && frame.session == id
            {
                self.counters.unexpected += 1;
                if !matches!(frame.message, Message::Bye { .. }) {
                    let bytes = self.frame(0, id, Message::Bye { reason });
                    self.send(&bytes, from);
                }
                continue;
            }
            // Everything else must be of the session: its master's address and id.
            let Some(current) = self.session else {
                // No session: a command without a hello is not served.
                self.counters.unexpected += 1;
                continue;
            };
            if from != current.master || frame.session != current.id {
                self.counters.foreign += 1;
                continue;
            }
            match frame.message {
                Message::Command { values, step_ns } => {
                    if !fresh(frame.sequence, self.newest_command, &mut self.counters) {
                        continue;
                    }
                    let now = Instant::now();
                    self.newest_command = Some(frame.sequence);
                    self.last_command = Some(now);
                    self.session = Some(Current {
                        commanded: true,
                        last_heard: now,
                        ..current
                    });
                    self.counters.on_time += 1;
                    let (mut status, mut reply) = side.command_step(&values, step_ns);
                    if reply.iter().any(|x| !x.is_finite()) {
                        // A frame carries finite numbers only: a robot side whose state
                        // diverged reports an emergency stop, not a crash.
                        status = Status(Status::EMERGENCY_STOP);
                        reply = [0.0; SLOTS];
                    }
                    let bytes = self.frame(
                        frame.sequence,
                        current.id,
                        Message::Reply {
                            status,
                            values: reply,
                        },
                    );
                    self.reply_with_faults(bytes, from);
                }
                Message::Bye { .. } => {
                    self.session = None;
                    self.last_command = None;
                    self.newest_command = None;
                    self.ended = Some(SessionEnd::Bye);
                    side.stop();
                    return Ok(false);
                }
                Message::Heartbeat => {
                    self.session = Some(Current {
                        last_heard: Instant::now(),
                        ..current
                    });
                }
                _ => self.counters.unexpected += 1,
            }
        }
    }

    fn reply_with_faults(&mut self, mut bytes: [u8; FRAME_LEN], to: SocketAddr) {
        let f = self.faults;
        let delay = f.delay + f.jitter * self.dice.roll();
        if delay > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(delay));
        }
        if self.dice.roll() < f.loss {
            self.counters.lost += 1;
            self.injected.dropped += 1;
            return;
        }
        if self.dice.roll() < f.corrupt {
            let bit = (self.dice.roll() * (bytes.len() * 8) as f64) as usize;
            bytes[bit / 8] ^= 1 << (bit % 8);
            self.injected.corrupted += 1;
        }
        if self.dice.roll() < f.reorder && self.held.is_none() {
            self.held = Some((bytes, to));
            self.injected.reordered += 1;
            return;
        }
        self.send(&bytes, to);
        if self.dice.roll() < f.duplicate {
            self.send(&bytes, to);
            self.injected.duplicated += 1;
        }
        if let Some((held, to)) = self.held.take() {
            self.send(&held, to);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(limits: LossLimits) -> RobotLink {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        let robot = socket.local_addr().unwrap();
        RobotLink {
            socket,
            robot,
            session: 1,
            watchdog: 0.1,
            sequence: 0,
            newest_peer_sequence: None,
            started: Instant::now(),
            counters: Counters::default(),
            limits,
            consecutive: 0,
            recent: VecDeque::new(),
            recent_losses: 0,
            robot_ended: None,
            closed: false,
            handshaking: false,
        }
    }

    /// The window's loss count, kept incrementally, equals a recount of the window
    /// after every exchange, and so do the success rate and the window limit's
    /// verdict (against a recount of the same pattern).
    #[test]
    fn the_loss_window_counts_incrementally_as_a_recount_does() {
        let mut dice = Dice::new(3);
        let limits = LossLimits {
            consecutive: u32::MAX,
            window: 37,
            window_limit: 12,
        };
        let mut l = link(limits);
        let mut all = Vec::new();
        for _ in 0..5000 {
            let on_time = dice.roll() > 0.2;
            all.push(on_time);
            let result = l.account(on_time);
            let window = &all[all.len().saturating_sub(limits.window)..];
            let lost = window.iter().filter(|ok| !**ok).count() as u32;
            assert_eq!(l.recent_losses, lost);
            let rate = (window.len() as u32 - lost) as f64 / window.len() as f64;
            assert_eq!(l.success_rate(), rate);
            assert_eq!(result.is_err(), lost > limits.window_limit);
            if result.is_err() {
                l = link(limits);
                all.clear();
            }
        }
    }
}
