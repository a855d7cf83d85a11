//! The UDP robot protocol of `PROTOCOL.md`: fixed-size little-endian frames with a
//! sequence number, the echo of the command a reply answers, the sender's timestamp,
//! the session's id and a CRC-32. This module only encodes and decodes; what a
//! sender and a receiver do with the frames (handshake, sessions, draining, loss
//! accounting) lives with them.
//!
//! Every frame of version 2 is [`FRAME_LEN`] bytes:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `RHAP` |
//! | 4 | 2 | protocol version (u16) |
//! | 6 | 1 | kind |
//! | 7 | 1 | flags (status bits in replies, else 0) |
//! | 8 | 4 | sequence (u32, the sender's, +1 per frame) |
//! | 12 | 4 | echo (u32: the sequence a reply, welcome or reject answers; else 0) |
//! | 16 | 8 | sender's timestamp (u64 ns, monotonic) |
//! | 24 | 8 | session (u64: the random id the master chose in its hello) |
//! | 32 | 4 | aux (u32, kind-specific) |
//! | 36 | 96 | payload (kind-specific) |
//! | 132 | 4 | CRC-32 (IEEE 802.3, as zlib) of bytes 0..132 |
//!
//! Version 1 frames were 128 bytes, without the session: a reject in that layout is
//! still read and written ([`encode_reject_v1`]), so that either side can name the
//! other's version.

use std::fmt;

/// Length of every frame (bytes).
pub const FRAME_LEN: usize = 136;
/// This implementation's protocol version.
pub const VERSION: u16 = 2;
/// Length of a version-1 frame (bytes): only its rejects are read.
pub const FRAME_LEN_V1: usize = 128;
/// The magic bytes that start every frame.
pub const MAGIC: [u8; 4] = *b"RHAP";
/// Values carried by a command or a reply.
pub const SLOTS: usize = 12;
/// Longest rig name, channel name and unit (bytes, UTF-8, NUL-padded).
pub const RIG_NAME_LEN: usize = 16;
pub const CHANNEL_NAME_LEN: usize = 32;
pub const UNIT_LEN: usize = 16;
/// Longest reject reason (bytes).
pub const REASON_LEN: usize = 96;

const SESSION_AT: usize = 24;
const AUX_AT: usize = 32;
const PAYLOAD: usize = 36;
const CRC_AT: usize = 132;
/// Version 1's aux, payload and CRC offsets (its rejects).
const V1_AUX_AT: usize = 24;
const V1_PAYLOAD: usize = 28;
const V1_CRC_AT: usize = 124;

/// The frame kinds (byte 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    Hello = 1,
    Welcome = 2,
    Channel = 3,
    Command = 4,
    Reply = 5,
    Heartbeat = 6,
    Reject = 7,
    Bye = 8,
}

impl Kind {
    fn from_byte(b: u8) -> Option<Kind> {
        Some(match b {
            1 => Kind::Hello,
            2 => Kind::Welcome,
            3 => Kind::Channel,
            4 => Kind::Command,
            5 => Kind::Reply,
            6 => Kind::Heartbeat,
            7 => Kind::Reject,
            8 => Kind::Bye,
            _ => return None,
        })
    }
}

/// A robot's status bits, carried in every reply's flags byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Status(pub u8);

impl Status {
    /// The command was applied.
    pub const OK: u8 = 1 << 0;
    /// A workspace or force limit clipped the command.
    pub const LIMIT: u8 = 1 << 1;
    /// The watchdog stopped the robot (commands stopped for too long).
    pub const WATCHDOG: u8 = 1 << 2;
    /// The emergency stop is engaged.
    pub const EMERGENCY_STOP: u8 = 1 << 3;
    const KNOWN: u8 = 0b1111;

    pub fn has(self, bit: u8) -> bool {
        self.0 & bit != 0
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names = [
            (Status::OK, "ok"),
            (Status::LIMIT, "limit"),
            (Status::WATCHDOG, "watchdog"),
            (Status::EMERGENCY_STOP, "emergency stop"),
        ];
        let set: Vec<&str> = names
            .iter()
            .filter(|(b, _)| self.has(*b))
            .map(|(_, n)| *n)
            .collect();
        if set.is_empty() {
            f.write_str("none")
        } else {
            f.write_str(&set.join(", "))
        }
    }
}

/// Which way a channel's values travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Direction {
    /// Master to robot, in commands.
    Command = 0,
    /// Robot to master, in replies.
    Reply = 1,
}

/// What a frame says.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// Master to robot: start a session. `rig` is the rig the master expects
    /// (`manipulator`, `aquarium`), `exchange_period` its exchange period (s) and
    /// `slowdown` the factor by which model time is stretched.
    Hello {
        rig: String,
        exchange_period: f64,
        slowdown: f64,
    },
    /// Robot to master, answering a hello: the rig it is, its control rate (Hz), the
    /// fastest exchange it sustains (Hz), its watchdog time (s), and how many
    /// [`Message::Channel`] frames follow.
    Welcome {
        rig: String,
        control_rate: f64,
        max_exchange_rate: f64,
        watchdog: f64,
        channels: u32,
    },
    /// Robot to master, after a welcome: one channel of the rig.
    Channel {
        index: u32,
        direction: Direction,
        slot: u8,
        name: String,
        unit: String,
    },
    /// Master to robot: the command channels' values, and how long (ns of physical
    /// time) the step this command starts lasts; 0: the exchange period announced in
    /// the hello. A robot on its own clock ignores it; a lock-step robot (the
    /// emulator) advances by it, so variable (measured-interval) steps stay in step.
    Command { values: [f64; SLOTS], step_ns: u32 },
    /// Robot to master: the reply channels' values, and the robot's status.
    Reply {
        status: Status,
        values: [f64; SLOTS],
    },
    /// Either way: alive, nothing to say.
    Heartbeat,
    /// Robot to master, answering a hello it will not serve: the robot's protocol
    /// version and why.
    Reject { robot_version: u16, reason: String },
    /// Either way: the session ends, and why.
    Bye { reason: ByeReason },
}

/// Why a session ended (a bye's aux).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ByeReason {
    /// The sender is done (the master's run ended, the robot is shutting down).
    Done = 0,
    /// Robot to master: no command reached the robot for its watchdog time; it
    /// stopped and released the session (it never resumes a stopped session).
    Watchdog = 1,
}

impl Message {
    pub fn kind(&self) -> Kind {
        match self {
            Message::Hello { .. } => Kind::Hello,
            Message::Welcome { .. } => Kind::Welcome,
            Message::Channel { .. } => Kind::Channel,
            Message::Command { .. } => Kind::Command,
            Message::Reply { .. } => Kind::Reply,
            Message::Heartbeat => Kind::Heartbeat,
            Message::Reject { .. } => Kind::Reject,
            Message::Bye { .. } => Kind::Bye,
        }
    }
}

/// A frame: its header fields and its message.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub sequence: u32,
    /// For a reply: the sequence of the command it answers.
    pub echo: u32,
    /// The sender's monotonic clock when it sent the frame (ns).
    pub timestamp_ns: u64,
    /// The session's id: chosen at random by the master for its hello (never 0),
    /// carried by every frame of the session both ways. A frame with another id is
    /// not of the session, whoever seems to send it.
    pub session: u64,
    pub message: Message,
}

/// Why bytes are not a frame. Every case names what was found, so that a counter
/// per case tells an operator what is wrong on the wire.
#[derive(Debug, Clone, PartialEq)]
pub enum DecodeError {
    Length(usize),
    Magic([u8; 4]),
    Crc {
        stored: u32,
        computed: u32,
    },
    Version {
        frame: u16,
        ours: u16,
    },
    Kind(u8),
    /// A field out of its range (a status bit, a direction, a name not UTF-8, a
    /// non-finite value, ...).
    Field(String),
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Length(n) => write!(
                f,
                "{n} bytes, a frame of protocol version {VERSION} has {FRAME_LEN}"
            ),
            DecodeError::Magic(m) => write!(
                f,
                "magic {m:02x?} is not {MAGIC:02x?} (\"RHAP\"): not a frame of this protocol"
            ),
            DecodeError::Crc { stored, computed } => {
                write!(
                    f,
                    "CRC {stored:#010x} stored, {computed:#010x} computed: the frame was corrupted"
                )
            }
            DecodeError::Version { frame, ours } => {
                write!(
                    f,
                    "the frame speaks protocol version {frame}, this side speaks version {ours}"
                )
            }
            DecodeError::Kind(k) => write!(
                f,
                "frame kind {k} is not a kind of protocol version {VERSION} (1..=8)"
            ),
            DecodeError::Field(why) => f.write_str(why),
        }
    }
}

impl std::error::Error for DecodeError {}

fn put_text(buf: &mut [u8], text: &str, what: &str) -> Result<(), EncodeError> {
    let bytes = text.as_bytes();
    if bytes.len() > buf.len() || bytes.contains(&0) {
        return Err(EncodeError(format!(
            "{what} {text:?} does not fit: at most {} bytes of UTF-8, no NUL",
            buf.len()
        )));
    }
    buf[..bytes.len()].copy_from_slice(bytes);
    Ok(())
}

fn get_text(buf: &[u8], what: &str) -> Result<String, DecodeError> {
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    if buf[end..].iter().any(|&b| b != 0) {
        return Err(DecodeError::Field(format!(
            "{what}: bytes after its NUL padding"
        )));
    }
    String::from_utf8(buf[..end].to_vec())
        .map_err(|_| DecodeError::Field(format!("{what} is not UTF-8")))
}

fn put_f64(buf: &mut [u8], at: usize, x: f64) {
    buf[at..at + 8].copy_from_slice(&x.to_le_bytes());
}

fn get_f64(buf: &[u8], at: usize, what: &str) -> Result<f64, DecodeError> {
    get_value(buf, at, what, None)
}

/// The f64 at `at`, which must be finite; `index` names a value of a list. Nothing
/// is allocated unless it fails (decoding runs in the real-time loop).
fn get_value(buf: &[u8], at: usize, what: &str, index: Option<usize>) -> Result<f64, DecodeError> {
    let x = f64::from_le_bytes(buf[at..at + 8].try_into().expect("8 bytes"));
    if x.is_finite() {
        Ok(x)
    } else {
        let what = match index {
            Some(i) => format!("{what} value {i}"),
            None => what.to_owned(),
        };
        Err(DecodeError::Field(format!(
            "{what} is {x}, not a finite number"
        )))
    }
}

/// A message that cannot be put in a frame (a name too long, a non-finite value).
#[derive(Debug, Clone, PartialEq)]
pub struct EncodeError(pub String);

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for EncodeError {}

fn finite(values: &[f64], what: &str) -> Result<(), EncodeError> {
    match values.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(EncodeError(format!(
            "{what} value {i} is {}, not a finite number",
            values[i]
        ))),
        None => Ok(()),
    }
}

/// Encodes `frame` with this implementation's [`VERSION`].
pub fn encode(frame: &Frame) -> Result<[u8; FRAME_LEN], EncodeError> {
    encode_version(frame, VERSION)
}

/// Encodes `frame` claiming protocol `version` (tests of version mismatch use it).
pub fn encode_version(frame: &Frame, version: u16) -> Result<[u8; FRAME_LEN], EncodeError> {
    let mut b = [0u8; FRAME_LEN];
    b[0..4].copy_from_slice(&MAGIC);
    b[4..6].copy_from_slice(&version.to_le_bytes());
    b[6] = frame.message.kind() as u8;
    b[8..12].copy_from_slice(&frame.sequence.to_le_bytes());
    b[12..16].copy_from_slice(&frame.echo.to_le_bytes());
    b[16..24].copy_from_slice(&frame.timestamp_ns.to_le_bytes());
    b[SESSION_AT..SESSION_AT + 8].copy_from_slice(&frame.session.to_le_bytes());
    let (aux, p) = b.split_at_mut(PAYLOAD);
    let p = &mut p[..CRC_AT - PAYLOAD];
    let mut aux_value = 0u32;
    match &frame.message {
        Message::Hello {
            rig,
            exchange_period,
            slowdown,
        } => {
            finite(&[*exchange_period, *slowdown], "hello")?;
            put_text(&mut p[0..RIG_NAME_LEN], rig, "rig name")?;
            put_f64(p, 16, *exchange_period);
            put_f64(p, 24, *slowdown);
        }
        Message::Welcome {
            rig,
            control_rate,
            max_exchange_rate,
            watchdog,
            channels,
        } => {
            finite(&[*control_rate, *max_exchange_rate, *watchdog], "welcome")?;
            put_text(&mut p[0..RIG_NAME_LEN], rig, "rig name")?;
            put_f64(p, 16, *control_rate);
            put_f64(p, 24, *max_exchange_rate);
            put_f64(p, 32, *watchdog);
            aux_value = *channels;
        }
        Message::Channel {
            index,
            direction,
            slot,
            name,
            unit,
        } => {
            if *slot as usize >= SLOTS {
                return Err(EncodeError(format!(
                    "channel {name:?}: slot {slot} is not below {SLOTS}"
                )));
            }
            p[0] = *direction as u8;
            p[1] = *slot;
            put_text(&mut p[2..2 + CHANNEL_NAME_LEN], name, "channel name")?;
            put_text(&mut p[34..34 + UNIT_LEN], unit, "unit")?;
            aux_value = *index;
        }
        Message::Command { values, step_ns } => {
            finite(values, "command")?;
            aux_value = *step_ns;
            for (i, x) in values.iter().enumerate() {
                put_f64(p, 8 * i, *x);
            }
        }
        Message::Reply { status, values } => {
            finite(values, "reply")?;
            if status.0 & !Status::KNOWN != 0 {
                return Err(EncodeError(format!(
                    "status bits {:#04x} are not defined",
                    status.0
                )));
            }
            aux[7] = status.0;
            for (i, x) in values.iter().enumerate() {
                put_f64(p, 8 * i, *x);
            }
        }
        Message::Heartbeat => {}
        Message::Bye { reason } => aux_value = *reason as u32,
        Message::Reject {
            robot_version,
            reason,
        } => {
            aux_value = *robot_version as u32;
            put_reason(&mut p[..REASON_LEN], reason)?;
        }
    }
    b[AUX_AT..AUX_AT + 4].copy_from_slice(&aux_value.to_le_bytes());
    let crc = crc32fast::hash(&b[..CRC_AT]);
    b[CRC_AT..].copy_from_slice(&crc.to_le_bytes());
    Ok(b)
}

/// The reason text of a reject, cut to its field at a character boundary.
fn put_reason(buf: &mut [u8], reason: &str) -> Result<(), EncodeError> {
    let mut text = reason.replace('\0', " ");
    while text.len() > REASON_LEN {
        text.pop();
    }
    put_text(buf, &text, "reason")
}

/// A reject in version 1's layout (128 bytes, no session), the answer to a hello of
/// version 1: so a master of that version can say which version the robot speaks.
pub fn encode_reject_v1(
    sequence: u32,
    echo: u32,
    timestamp_ns: u64,
    robot_version: u16,
    reason: &str,
) -> [u8; FRAME_LEN_V1] {
    let mut b = [0u8; FRAME_LEN_V1];
    b[0..4].copy_from_slice(&MAGIC);
    b[4..6].copy_from_slice(&1u16.to_le_bytes());
    b[6] = Kind::Reject as u8;
    b[8..12].copy_from_slice(&sequence.to_le_bytes());
    b[12..16].copy_from_slice(&echo.to_le_bytes());
    b[16..24].copy_from_slice(&timestamp_ns.to_le_bytes());
    b[V1_AUX_AT..V1_AUX_AT + 4].copy_from_slice(&u32::from(robot_version).to_le_bytes());
    put_reason(&mut b[V1_PAYLOAD..V1_PAYLOAD + REASON_LEN], reason)
        .expect("a cut reason without NUL fits");
    let crc = crc32fast::hash(&b[..V1_CRC_AT]);
    b[V1_CRC_AT..].copy_from_slice(&crc.to_le_bytes());
    b
}

/// The version a datagram claims, if it starts like a frame of this protocol (the
/// magic, then the version, in every version's layout).
pub fn claimed_version(bytes: &[u8]) -> Option<u16> {
    (bytes.len() >= 6 && bytes[0..4] == MAGIC).then(|| u16::from_le_bytes([bytes[4], bytes[5]]))
}

/// Decodes a version-1 reject (the only version-1 frame this side reads).
fn decode_reject_v1(bytes: &[u8]) -> Result<Frame, DecodeError> {
    let stored = u32::from_le_bytes(bytes[V1_CRC_AT..].try_into().expect("4 bytes"));
    let computed = crc32fast::hash(&bytes[..V1_CRC_AT]);
    if stored != computed {
        return Err(DecodeError::Crc { stored, computed });
    }
    if bytes[6] != Kind::Reject as u8 {
        return Err(DecodeError::Version {
            frame: 1,
            ours: VERSION,
        });
    }
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
    let aux = u32_at(V1_AUX_AT);
    Ok(Frame {
        sequence: u32_at(8),
        echo: u32_at(12),
        timestamp_ns: u64::from_le_bytes(bytes[16..24].try_into().expect("8 bytes")),
        session: 0,
        message: Message::Reject {
            robot_version: u16::try_from(aux).map_err(|_| {
                DecodeError::Field(format!("reject: robot version {aux} is not a u16"))
            })?,
            reason: get_text(&bytes[V1_PAYLOAD..V1_PAYLOAD + REASON_LEN], "reject reason")?,
        },
    })
}

/// Decodes one datagram. A reject may carry another version (it answers a hello
/// of a version the robot does not speak; version 1's in its own 128-byte layout);
/// any other frame must be [`VERSION`]. The session is not checked here: that is
/// the receiver's (it knows its session).
pub fn decode(bytes: &[u8]) -> Result<Frame, DecodeError> {
    if bytes.len() == FRAME_LEN_V1 && claimed_version(bytes) == Some(1) {
        return decode_reject_v1(bytes);
    }
    if bytes.len() != FRAME_LEN {
        return Err(DecodeError::Length(bytes.len()));
    }
    let magic: [u8; 4] = bytes[0..4].try_into().expect("4 bytes");
    if magic != MAGIC {
        return Err(DecodeError::Magic(magic));
    }
    let stored = u32::from_le_bytes(bytes[CRC_AT..].try_into().expect("4 bytes"));
    let computed = crc32fast::hash(&bytes[..CRC_AT]);
    if stored != computed {
        return Err(DecodeError::Crc { stored, computed });
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    let kind = Kind::from_byte(bytes[6]).ok_or(DecodeError::Kind(bytes[6]))?;
    if version != VERSION && kind != Kind::Reject {
        return Err(DecodeError::Version {
            frame: version,
            ours: VERSION,
        });
    }
    let flags = bytes[7];
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
    let aux = u32_at(AUX_AT);
    let p = &bytes[PAYLOAD..CRC_AT];
    let field = |why: String| Err(DecodeError::Field(why));
    if flags != 0 && kind != Kind::Reply {
        return field(format!(
            "a {kind:?} frame has flags {flags:#04x}; only replies carry status bits"
        ));
    }
    let values = |what: &str| -> Result<[f64; SLOTS], DecodeError> {
        let mut v = [0.0; SLOTS];
        for (i, x) in v.iter_mut().enumerate() {
            *x = get_value(p, 8 * i, what, Some(i))?;
        }
        Ok(v)
    };
    let message = match kind {
        Kind::Hello => Message::Hello {
            rig: get_text(&p[0..RIG_NAME_LEN], "rig name")?,
            exchange_period: get_f64(p, 16, "hello exchange period")?,
            slowdown: get_f64(p, 24, "hello slow-down")?,
        },
        Kind::Welcome => Message::Welcome {
            rig: get_text(&p[0..RIG_NAME_LEN], "rig name")?,
            control_rate: get_f64(p, 16, "welcome control rate")?,
            max_exchange_rate: get_f64(p, 24, "welcome exchange rate")?,
            watchdog: get_f64(p, 32, "welcome watchdog time")?,
            channels: aux,
        },
        Kind::Channel => {
            let direction = match p[0] {
                0 => Direction::Command,
                1 => Direction::Reply,
                d => {
                    return field(format!(
                        "channel direction {d} is neither 0 (command) nor 1 (reply)"
                    ));
                }
            };
            if p[1] as usize >= SLOTS {
                return field(format!("channel slot {} is not below {SLOTS}", p[1]));
            }
            Message::Channel {
                index: aux,
                direction,
                slot: p[1],
                name: get_text(&p[2..2 + CHANNEL_NAME_LEN], "channel name")?,
                unit: get_text(&p[34..34 + UNIT_LEN], "unit")?,
            }
        }
        Kind::Command => Message::Command {
            values: values("command")?,
            step_ns: aux,
        },
        Kind::Reply => {
            if flags & !Status::KNOWN != 0 {
                return field(format!("status bits {flags:#04x} are not defined"));
            }
            Message::Reply {
                status: Status(flags),
                values: values("reply")?,
            }
        }
        Kind::Heartbeat => Message::Heartbeat,
        Kind::Reject => Message::Reject {
            robot_version: u16::try_from(aux).map_err(|_| {
                DecodeError::Field(format!("reject: robot version {aux} is not a u16"))
            })?,
            reason: get_text(&p[..REASON_LEN], "reject reason")?,
        },
        Kind::Bye => Message::Bye {
            reason: match aux {
                0 => ByeReason::Done,
                1 => ByeReason::Watchdog,
                r => {
                    return field(format!(
                        "bye reason {r} is neither 0 (done) nor 1 (watchdog)"
                    ));
                }
            },
        },
    };
    Ok(Frame {
        sequence: u32_at(8),
        echo: u32_at(12),
        timestamp_ns: u64::from_le_bytes(bytes[16..24].try_into().expect("8 bytes")),
        session: u64::from_le_bytes(
            bytes[SESSION_AT..SESSION_AT + 8]
                .try_into()
                .expect("8 bytes"),
        ),
        message,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(message: Message) -> Frame {
        Frame {
            sequence: 7,
            echo: 5,
            timestamp_ns: 123_456_789,
            session: 0xfeed_f00d_dead_beef,
            message,
        }
    }

    #[test]
    fn every_kind_round_trips() {
        let mut values = [0.0; SLOTS];
        for (i, v) in values.iter_mut().enumerate() {
            *v = i as f64 * -0.25 + 1e-3;
        }
        for m in [
            Message::Hello {
                rig: "manipulator".into(),
                exchange_period: 1e-3,
                slowdown: 20.0,
            },
            Message::Welcome {
                rig: "aquarium".into(),
                control_rate: 1e4,
                max_exchange_rate: 2e4,
                watchdog: 0.05,
                channels: 9,
            },
            Message::Channel {
                index: 3,
                direction: Direction::Reply,
                slot: 2,
                name: "wrench.my".into(),
                unit: "N.m".into(),
            },
            Message::Command {
                values,
                step_ns: 1_000_000,
            },
            Message::Reply {
                status: Status(Status::OK | Status::LIMIT),
                values,
            },
            Message::Heartbeat,
            Message::Reject {
                robot_version: 1,
                reason: "this robot is an aquarium rig".into(),
            },
            Message::Bye {
                reason: ByeReason::Done,
            },
            Message::Bye {
                reason: ByeReason::Watchdog,
            },
        ] {
            let f = frame(m);
            let bytes = encode(&f).unwrap();
            assert_eq!(bytes.len(), FRAME_LEN);
            assert_eq!(&bytes[0..4], b"RHAP");
            assert_eq!(decode(&bytes).unwrap(), f);
        }
    }

    #[test]
    fn the_layout_is_little_endian_at_the_documented_offsets() {
        let f = Frame {
            sequence: 0x0102_0304,
            echo: 0x0a0b_0c0d,
            timestamp_ns: 0x1122_3344_5566_7788,
            session: 0x0123_4567_89ab_cdef,
            message: Message::Command {
                values: [1.5; SLOTS],
                step_ns: 0,
            },
        };
        let b = encode(&f).unwrap();
        assert_eq!(&b[4..6], &[2, 0]);
        assert_eq!(b[6], 4);
        assert_eq!(&b[8..12], &[4, 3, 2, 1]);
        assert_eq!(&b[12..16], &[0x0d, 0x0c, 0x0b, 0x0a]);
        assert_eq!(
            &b[16..24],
            &[0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11]
        );
        assert_eq!(
            &b[24..32],
            &[0xef, 0xcd, 0xab, 0x89, 0x67, 0x45, 0x23, 0x01]
        );
        assert_eq!(&b[36..44], &1.5f64.to_le_bytes());
        // zlib's CRC-32 of the first 132 bytes, little-endian at 132.
        assert_eq!(
            u32::from_le_bytes(b[132..136].try_into().unwrap()),
            crc32fast::hash(&b[..132])
        );
        // The CRC-32 check value of the standard ("123456789" -> cbf43926).
        assert_eq!(crc32fast::hash(b"123456789"), 0xcbf4_3926);
    }

    #[test]
    fn bad_frames_are_refused_with_the_reason() {
        let good = encode(&frame(Message::Heartbeat)).unwrap();
        assert_eq!(decode(&good[..100]), Err(DecodeError::Length(100)));
        let mut b = good;
        b[0] = b'X';
        assert!(matches!(decode(&b), Err(DecodeError::Magic(_))));
        let mut b = good;
        b[40] ^= 1;
        assert!(matches!(decode(&b), Err(DecodeError::Crc { .. })));
        let newer = encode_version(&frame(Message::Heartbeat), 3).unwrap();
        let e = decode(&newer).unwrap_err();
        assert_eq!(e, DecodeError::Version { frame: 3, ours: 2 });
        assert_eq!(
            e.to_string(),
            "the frame speaks protocol version 3, this side speaks version 2"
        );
        // A reject of another version still reads, so the master can name both:
        // a newer one in this layout, version 1's in its own 128 bytes.
        let reject = encode_version(
            &frame(Message::Reject {
                robot_version: 3,
                reason: "version 3 only".into(),
            }),
            3,
        )
        .unwrap();
        assert!(matches!(
            decode(&reject).unwrap().message,
            Message::Reject {
                robot_version: 3,
                ..
            }
        ));
        let old = encode_reject_v1(4, 9, 77, 1, "this robot speaks protocol version 1");
        assert_eq!(old.len(), 128);
        assert_eq!(claimed_version(&old), Some(1));
        let f = decode(&old).unwrap();
        assert_eq!(
            (f.sequence, f.echo, f.timestamp_ns, f.session),
            (4, 9, 77, 0)
        );
        assert_eq!(
            f.message,
            Message::Reject {
                robot_version: 1,
                reason: "this robot speaks protocol version 1".into()
            }
        );
        // Any other version-1 frame is of another version, and a corrupted one corrupted.
        let mut hello_v1 = old;
        hello_v1[6] = Kind::Hello as u8;
        let crc = crc32fast::hash(&hello_v1[..124]);
        hello_v1[124..].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(
            decode(&hello_v1),
            Err(DecodeError::Version { frame: 1, ours: 2 })
        );
        let mut bent = old;
        bent[50] ^= 4;
        assert!(matches!(decode(&bent), Err(DecodeError::Crc { .. })));
        // A bye's reason is 0 or 1.
        let mut bye = encode(&frame(Message::Bye {
            reason: ByeReason::Done,
        }))
        .unwrap();
        bye[32] = 7;
        let crc = crc32fast::hash(&bye[..132]);
        bye[132..].copy_from_slice(&crc.to_le_bytes());
        assert!(
            decode(&bye)
                .unwrap_err()
                .to_string()
                .contains("bye reason 7"),
            "{:?}",
            decode(&bye)
        );
        // A non-finite value is refused both ways.
        let mut v = [0.0; SLOTS];
        v[3] = f64::NAN;
        assert!(
            encode(&frame(Message::Command {
                values: v,
                step_ns: 0
            }))
            .is_err()
        );
        let mut b = encode(&frame(Message::Command {
            values: [0.0; SLOTS],
            step_ns: 0,
        }))
        .unwrap();
        b[36 + 24..36 + 32].copy_from_slice(&f64::INFINITY.to_le_bytes());
        let crc = crc32fast::hash(&b[..132]);
        b[132..].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(
            decode(&b).unwrap_err().to_string(),
            "command value 3 is inf, not a finite number"
        );
    }

    #[test]
    fn names_that_do_not_fit_are_refused_when_encoding() {
        let long = "x".repeat(CHANNEL_NAME_LEN + 1);
        let e = encode(&frame(Message::Channel {
            index: 0,
            direction: Direction::Command,
            slot: 0,
            name: long,
            unit: "m".into(),
        }))
        .unwrap_err();
        assert!(e.0.contains("at most 32 bytes"), "{e}");
        let e = encode(&frame(Message::Channel {
            index: 0,
            direction: Direction::Command,
            slot: 12,
            name: "x".into(),
            unit: "m".into(),
        }))
        .unwrap_err();
        assert!(e.0.contains("slot 12"), "{e}");
    }
}
