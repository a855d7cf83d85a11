//! The hardware adapter FMU's model, for either rig: it stands in for the robot in
//! an experiment. Its inputs are the rig's command channels and its outputs the
//! reply channels (names and units from [`crate::rigs`], so the modelDescription
//! follows the rig's table), exchanged with the robot (or the robot emulator) at
//! every `fmi2DoStep` over the UDP protocol of `hardware-adapter/PROTOCOL.md`. The
//! handshake runs at the first step; a step sends the inputs held at its start and
//! returns the reply, which is the robot's state at the step's end.
//!
//! A step whose reply is lost applies each reply channel's loss policy
//! (`loss.<channel>`: hold, extrapolate or decay; by default forces decay, as a
//! force held stale feeds energy into the loop, and kinematics extrapolate); the
//! run fails after more losses in a row, or within the sliding window, than the
//! limits allow. Outputs include the link's telemetry and the robot's status.
//!
//! Each rig is one FMU crate (`hardware-adapter/fmu`, `hardware-adapter/fmu-aquarium`)
//! that names its rig with [`RigFmu`] and exports `Adapter<ItsRig>`.
//!
//! With `offline = true` it starts the rig's robot emulator on a thread of its own
//! process (lock-step, on a free loopback port, the rig's models linked in) and
//! exchanges with it over the same protocol: the FMU then runs in any importer
//! without hardware or another program, deterministically.
//!
//! It declares no FMU state (`canGetAndSetFMUstate="false"`): a restored state
//! cannot roll back the robot, so a master that rolls back would get silently wrong
//! results; the state functions are refused with that reason.

use std::marker::PhantomData;
use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use fmu_kit::{
    Boolean, Context, Integer, Model, ModelError, ModelInfo, Real, StepOutcome, Store, StringVar,
    TableBuilder,
};

use crate::link::{Exchange, LossLimits, RobotLink, Waiting};
use crate::protocol::{Direction, SLOTS, Status};
use crate::rigs::{LossPolicy, Rig};

/// A rig an adapter FMU serves: its channel table and the FMU's identity, and the
/// robot it emulates in process for `offline = true`.
pub trait RigFmu: 'static {
    const RIG: Rig;
    const INFO: ModelInfo;
    /// What `offline.preset` chooses, its default and its largest value.
    const OFFLINE_PRESET: OfflinePreset;
    /// Starts the rig's robot emulated in this process (lock-step, its models
    /// linked in) with `preset`.
    fn offline(preset: i32) -> Result<Box<dyn OfflineRobot>, String>;
}

/// The `offline.preset` parameter of a rig.
#[derive(Debug, Clone, Copy)]
pub struct OfflinePreset {
    pub description: &'static str,
    pub default: i32,
    pub max: i32,
}

/// A robot emulated in the adapter's own process (`offline = true`): where it
/// answers. Dropping it stops it.
pub trait OfflineRobot: Send {
    fn address(&self) -> SocketAddr;
}

/// How long an offline step waits for its reply: the emulated robot answers when it
/// has computed the step (lock-step), so a reply that does not come is a fault, not
/// a late packet.
const OFFLINE_REPLY_TIMEOUT: f64 = 10.0;

#[derive(Debug, Clone, Copy)]
pub struct Vars {
    pub offline: Boolean,
    pub offline_preset: Integer,
    pub robot_host: StringVar,
    pub robot_port: Integer,
    pub local_address: StringVar,
    pub timeout: Real,
    pub deadline: Real,
    pub busy_poll: Boolean,
    pub slowdown: Real,
    pub max_consecutive_losses: Integer,
    pub loss_window: Integer,
    pub max_window_losses: Integer,
    pub decay_time: Real,
    pub handshake_timeout: Real,
    /// Command channels (inputs), by slot.
    pub commands: [Option<Real>; SLOTS],
    /// Reply channels (outputs), by slot, and their loss policies.
    pub replies: [Option<Real>; SLOTS],
    pub policies: [Option<Integer>; SLOTS],
    pub round_trip: Real,
    pub robot_time: Real,
    pub on_time: Integer,
    pub losses: Integer,
    pub late: Integer,
    pub refused: Integer,
    pub corrupted: Integer,
    pub wrong_version: Integer,
    pub foreign: Integer,
    pub duplicated: Integer,
    pub reordered: Integer,
    pub success_rate: Real,
    pub status: Integer,
    pub connected: Boolean,
}

type Shared = Arc<Mutex<Option<RobotLink>>>;

/// A received reply: the model time it belongs to (its step's end) and its values.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Received {
    time: f64,
    values: [f64; SLOTS],
}

pub struct Adapter<R: RigFmu> {
    v: Vars,
    link: Shared,
    /// The robot emulated in process (`offline`), once started: declared after the
    /// link, so the link says bye before the robot stops.
    offline: Arc<Mutex<Option<Box<dyn OfflineRobot>>>>,
    /// The newest reply and the one before it (for extrapolation).
    last: Option<Received>,
    previous: Option<Received>,
    /// The experiment's stop time, if the master set one: the step that reaches it
    /// says bye at once, so the robot stops then and not on its watchdog.
    stop_time: Option<f64>,
    rig: PhantomData<fn() -> R>,
}

impl<R: RigFmu> Clone for Adapter<R> {
    fn clone(&self) -> Self {
        Adapter {
            v: self.v,
            link: self.link.clone(),
            offline: self.offline.clone(),
            last: self.last,
            previous: self.previous,
            stop_time: self.stop_time,
            rig: PhantomData,
        }
    }
}

impl<R: RigFmu> std::fmt::Debug for Adapter<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Adapter")
            .field("rig", &R::RIG.name)
            .finish_non_exhaustive()
    }
}

impl<R: RigFmu> Drop for Adapter<R> {
    fn drop(&mut self) {
        // The last holder of the link says bye, so the robot stops at once rather
        // than on its watchdog.
        if Arc::strong_count(&self.link) == 1
            && let Ok(mut guard) = self.link.lock()
            && let Some(link) = guard.as_mut()
        {
            let _ = link.bye();
        }
    }
}

/// The output of a reply channel at the end of a step whose reply was lost, ending
/// at `time`, `step` long.
pub fn after_loss(
    policy: LossPolicy,
    current: f64,
    last: Option<(f64, f64)>,
    previous: Option<(f64, f64)>,
    time: f64,
    step: f64,
    decay_time: f64,
) -> f64 {
    match (policy, last, previous) {
        (LossPolicy::Decay, ..) => current * (-step / decay_time).exp(),
        (LossPolicy::Extrapolate, Some((t1, v1)), Some((t0, v0))) if t1 > t0 => {
            v1 + (v1 - v0) * (time - t1) / (t1 - t0)
        }
        (LossPolicy::Hold | LossPolicy::Extrapolate, Some((_, v1)), _) => v1,
        (LossPolicy::Hold | LossPolicy::Extrapolate, None, _) => current,
    }
}

impl<R: RigFmu> Adapter<R> {
    fn robot_address(&self, s: &Store) -> Result<SocketAddr, ModelError> {
        let (host, port) = (s.string(self.v.robot_host).to_owned(), s[self.v.robot_port]);
        let port = u16::try_from(port).map_err(|_| {
            ModelError::new(format!("robot.port {port} is not a UDP port (1..65535)"))
        })?;
        (host.as_str(), port)
            .to_socket_addrs()
            .map_err(|e| ModelError::new(format!("robot.host {host:?}: {e}")))?
            .next()
            .ok_or_else(|| ModelError::new(format!("robot.host {host:?} resolves to no address")))
    }

    fn policy(&self, s: &Store, slot: usize) -> Result<LossPolicy, ModelError> {
        let h = self.v.policies[slot].expect("a policy per reply channel");
        LossPolicy::from_code(s[h]).ok_or_else(|| {
            let name = R::RIG
                .channels(Direction::Reply)
                .nth(slot)
                .map_or("?", |c| c.name);
            ModelError::new(format!(
                "loss.{name} = {} is not a loss policy: 0 hold, 1 extrapolate, 2 decay",
                s[h]
            ))
        })
    }

    fn connect(&self, s: &Store, period: f64) -> Result<RobotLink, ModelError> {
        let v = &self.v;
        let (robot, local) = if s[v.offline] {
            let robot = R::offline(s[v.offline_preset]).map_err(|e| {
                ModelError::new(format!("offline: the emulated robot did not start: {e}"))
            })?;
            let address = robot.address();
            *self
                .offline
                .lock()
                .map_err(|_| ModelError::new("the offline robot's lock was poisoned"))? =
                Some(robot);
            (address, "127.0.0.1:0")
        } else {
            (self.robot_address(s)?, s.string(v.local_address))
        };
        let local: SocketAddr = local.parse().map_err(|e| {
            ModelError::new(format!(
                "local.address {:?} is not ip:port (e.g. 127.0.0.1:0): {e}",
                s.string(v.local_address)
            ))
        })?;
        let limits = LossLimits {
            consecutive: s[v.max_consecutive_losses].max(0) as u32,
            window: s[v.loss_window].max(1) as usize,
            window_limit: s[v.max_window_losses].max(0) as u32,
        };
        let slowdown = s[v.slowdown];
        if !s[v.offline] && s[v.deadline] == 0.0 && s[v.timeout] < period * slowdown * (1.0 - 1e-9)
        {
            return Err(ModelError::new(format!(
                "reply_timeout = {} s is shorter than one exchange period (step {period} s x slowdown {slowdown} = {} s): a reply could never be on time; set reply_timeout to at least {} s",
                s[v.timeout],
                period * slowdown,
                period * slowdown
            )));
        }
        let (link, welcome) = RobotLink::connect(
            local,
            robot,
            &R::RIG,
            period * slowdown,
            slowdown,
            Duration::from_secs_f64(s[v.handshake_timeout]),
            limits,
        )
        .map_err(|e| ModelError::new(format!("connecting to the robot at {robot}: {e}")))?;
        if welcome.max_exchange_rate > 0.0
            && 1.0 / (period * slowdown) > welcome.max_exchange_rate * (1.0 + 1e-9)
        {
            return Err(ModelError::new(format!(
                "an exchange every {} s is {:.0} Hz, above the robot's {:.0} Hz: lengthen the step or raise slowdown",
                period * slowdown,
                1.0 / (period * slowdown),
                welcome.max_exchange_rate
            )));
        }
        Ok(link)
    }

    fn apply_loss_policies(&self, s: &mut Store, time: f64, step: f64) -> Result<(), ModelError> {
        let decay_time = s[self.v.decay_time];
        for slot in 0..SLOTS {
            let Some(h) = self.v.replies[slot] else {
                continue;
            };
            let policy = self.policy(s, slot)?;
            let at = |r: Option<Received>| r.map(|r| (r.time, r.values[slot]));
            s[h] = after_loss(
                policy,
                s[h],
                at(self.last),
                at(self.previous),
                time + step,
                step,
                decay_time,
            );
        }
        Ok(())
    }
}

impl<R: RigFmu> Model for Adapter<R> {
    type Vars = Vars;

    const INFO: ModelInfo = R::INFO;

    /// A restored state would not roll the robot back: the same inputs after a
    /// restore meet another robot state (measured: wrench differences of 22 N).
    const FMU_STATE: Result<(), &'static str> = Err(
        "it exchanges with a robot, which a restored state cannot roll back; an importer that needs rollback (an iterating or variable-step master) must not use it",
    );

    fn declare(t: &mut TableBuilder) -> Vars {
        let offline = t
            .parameter_boolean(
                "offline",
                false,
                "Exchange with the rig's robot emulated in this process (lock-step, the rig's models linked in; robot.host and robot.port are then not used): the FMU runs anywhere without hardware, and every step waits for its reply, so results are deterministic",
            )
            .handle();
        let offline_preset = t
            .parameter_integer(
                "offline.preset",
                R::OFFLINE_PRESET.default,
                R::OFFLINE_PRESET.description,
            )
            .min(0)
            .max(R::OFFLINE_PRESET.max)
            .handle();
        let robot_host = t
            .parameter_string(
                "robot.host",
                "127.0.0.1",
                "The robot's address (host name or IP)",
            )
            .handle();
        let robot_port = t
            .parameter_integer("robot.port", 50_100, "The robot's UDP port")
            .min(1)
            .max(65_535)
            .handle();
        let local_address = t
            .parameter_string(
                "local.address",
                "127.0.0.1:0",
                "Local ip:port to bind (loopback by default; port 0: any)",
            )
            .handle();
        let timeout = t
            .parameter_real("reply_timeout", 2e-3, "s", "How long a step waits for the robot's reply: at least one exchange period (step x slowdown, checked at the first step), at most 1 s")
            .min(1e-5)
            .max(1.0)
            .handle();
        let deadline = t
            .parameter_real(
                "reply_deadline",
                0.0,
                "1",
                "The share of the exchange period (step x slowdown) a step waits for the robot's reply, as the industrial interfaces do: a reply after it is lost for that cycle (the channels' loss policies apply; counted as late when it comes) and the cycle goes on. 0: wait reply_timeout instead",
            )
            .min(0.0)
            .max(1.0)
            .handle();
        let busy_poll = t
            .parameter_boolean("busy_poll", false, "Spin while waiting for the reply (a few us) instead of sleeping in recv (tens of us of wake-up)")
            .handle();
        let slowdown = t
            .parameter_real(
                "slowdown",
                1.0,
                "1",
                "Physical time per model time: the robot's exchange period is step x slowdown",
            )
            .min(1e-3)
            .max(1e4)
            .handle();
        let max_consecutive_losses = t
            .parameter_integer(
                "loss.max_consecutive",
                20,
                "The run fails after more lost replies than this in a row (20, as Franka's FCI)",
            )
            .min(0)
            .handle();
        let loss_window = t
            .parameter_integer("loss.window", 100, "Exchanges of the sliding loss window")
            .min(1)
            .max(100_000)
            .handle();
        let max_window_losses = t
            .parameter_integer(
                "loss.max_in_window",
                20,
                "The run fails after more lost replies than this within the window",
            )
            .min(0)
            .handle();
        let decay_time = t
            .parameter_real(
                "loss.decay_time",
                2e-3,
                "s",
                "Time constant of the decay policy: a decaying output is multiplied by exp(-step / decay_time) per lost reply",
            )
            .min(1e-9)
            .handle();
        let handshake_timeout = t
            .parameter_real(
                "handshake_timeout",
                1.0,
                "s",
                "How long the first step waits for the robot's welcome and channels, and then for the reply to its first command (the robot starts its rig)",
            )
            .min(1e-3)
            .max(60.0)
            .handle();
        let mut policies = [None; SLOTS];
        for c in R::RIG.channels(Direction::Reply) {
            let description = format!(
                "What {} does at a step whose reply was lost: 0 hold the last value, 1 extrapolate the last two replies, 2 decay to zero with loss.decay_time",
                c.name
            );
            policies[c.slot as usize] = Some(
                t.parameter_integer(
                    &format!("loss.{}", c.name),
                    c.loss_policy.code(),
                    &description,
                )
                .min(0)
                .max(2)
                .handle(),
            );
        }
        let mut commands = [None; SLOTS];
        for c in R::RIG.channels(Direction::Command) {
            commands[c.slot as usize] = Some(
                t.input_real(c.name, 0.0, c.unit, "Command channel to the robot")
                    .handle(),
            );
        }
        let mut replies = [None; SLOTS];
        for c in R::RIG.channels(Direction::Reply) {
            replies[c.slot as usize] = Some(
                t.output_real(c.name, c.unit, "Reply channel from the robot")
                    .handle(),
            );
        }
        let round_trip = t
            .output_real(
                "link.round_trip",
                "s",
                "Round trip of the last on-time exchange",
            )
            .handle();
        let robot_time = t
            .output_real(
                "link.robot_time",
                "s",
                "The robot's clock at its last on-time reply (its sender timestamp; not synchronised with the master's)",
            )
            .handle();
        let on_time = t
            .output_integer("link.on_time", "Exchanges answered on time")
            .handle();
        let losses = t
            .output_integer("link.losses", "Exchanges without an on-time reply")
            .handle();
        let late = t
            .output_integer("link.late", "Replies that came after their step")
            .handle();
        let refused = t
            .output_integer("link.refused", "Datagrams refused: corrupted, another version, another address, duplicated, reordered")
            .handle();
        let mut kind =
            |name: &str, what: &str| t.output_integer(&format!("link.{name}"), what).handle();
        let corrupted = kind(
            "corrupted",
            "Datagrams from the robot refused as corrupted: length, magic, CRC or a field",
        );
        let wrong_version = kind("wrong_version", "Datagrams of another protocol version");
        let foreign = kind(
            "foreign",
            "Datagrams from any address but the robot's, ignored",
        );
        let duplicated = kind(
            "duplicated",
            "Frames whose sequence was already seen, and second replies to one command",
        );
        let reordered = kind(
            "reordered",
            "Frames older than the newest seen (reordered in the network)",
        );
        let success_rate = t
            .output_real(
                "link.success_rate",
                "1",
                "Share of on-time replies over the loss window",
            )
            .handle();
        let status = t
            .output_integer(
                "robot.status",
                "The robot's status bits: 1 ok, 2 limit, 4 watchdog, 8 emergency stop",
            )
            .handle();
        let connected = t
            .output_boolean("link.connected", "The session with the robot is up")
            .handle();
        Vars {
            offline,
            offline_preset,
            robot_host,
            robot_port,
            local_address,
            timeout,
            deadline,
            busy_poll,
            slowdown,
            max_consecutive_losses,
            loss_window,
            max_window_losses,
            decay_time,
            handshake_timeout,
            commands,
            replies,
            policies,
            round_trip,
            robot_time,
            on_time,
            losses,
            late,
            refused,
            corrupted,
            wrong_version,
            foreign,
            duplicated,
            reordered,
            success_rate,
            status,
            connected,
        }
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(Adapter {
            v,
            link: Arc::new(Mutex::new(None)),
            offline: Arc::new(Mutex::new(None)),
            last: None,
            previous: None,
            stop_time: None,
            rig: PhantomData,
        })
    }

    fn initialize(&mut self, s: &mut Store, context: &Context) -> Result<(), ModelError> {
        self.stop_time = context.stop_time;
        // Check what can be checked before any traffic; the handshake is at the first step.
        if s[self.v.offline] {
            let (p, max) = (s[self.v.offline_preset], R::OFFLINE_PRESET.max);
            if !(0..=max).contains(&p) {
                return Err(ModelError::new(format!(
                    "offline.preset = {p} is not a preset (0..{max}: {})",
                    R::OFFLINE_PRESET.description
                )));
            }
        } else {
            self.robot_address(s)?;
        }
        for slot in 0..SLOTS {
            if self.v.policies[slot].is_some() {
                self.policy(s, slot)?;
            }
        }
        s[self.v.success_rate] = 1.0;
        Ok(())
    }

    fn calculate(&mut self, _: &mut Store, _: f64) -> Result<(), ModelError> {
        Ok(())
    }

    fn do_step(&mut self, s: &mut Store, time: f64, step: f64) -> Result<StepOutcome, ModelError> {
        let v = self.v;
        let link = self.link.clone();
        let mut guard = link
            .lock()
            .map_err(|_| ModelError::new("the link's lock was poisoned by an earlier panic"))?;
        if guard.is_none() {
            *guard = Some(self.connect(s, step)?);
            s[v.connected] = true;
        }
        let l = guard.as_mut().expect("connected");
        let mut command = [0.0; SLOTS];
        for (slot, h) in v.commands.iter().enumerate() {
            if let Some(h) = h {
                command[slot] = s[*h];
            }
        }
        // The first command starts the robot's rig (the emulator initializes its
        // models there): its reply may take up to the handshake timeout, like the
        // handshake, in the master's warm-up step.
        let first = l.counters.on_time + l.counters.lost == 0;
        let timeout = if s[v.offline] {
            OFFLINE_REPLY_TIMEOUT
        } else if first {
            s[v.handshake_timeout].max(s[v.timeout])
        } else if s[v.deadline] > 0.0 {
            // This step's share of its own length: measured-interval steps vary.
            s[v.deadline] * step * s[v.slowdown]
        } else {
            s[v.timeout]
        };
        let waiting = Waiting {
            timeout: Duration::from_secs_f64(timeout),
            busy_poll: s[v.busy_poll],
        };
        // The step's length in ns of physical time, for a lock-step robot.
        let step_ns = (step * s[v.slowdown] * 1e9)
            .round()
            .clamp(0.0, u32::MAX as f64) as u32;
        let result = l.exchange_step(&command, step_ns, waiting);
        let c = l.counters;
        let count = |n: u64| n.min(i32::MAX as u64) as i32;
        s[v.on_time] = count(c.on_time);
        s[v.losses] = count(c.lost);
        s[v.late] = count(c.late);
        s[v.refused] =
            count(c.corrupted + c.wrong_version + c.foreign + c.duplicated + c.reordered);
        s[v.corrupted] = count(c.corrupted);
        s[v.wrong_version] = count(c.wrong_version);
        s[v.foreign] = count(c.foreign);
        s[v.duplicated] = count(c.duplicated);
        s[v.reordered] = count(c.reordered);
        s[v.success_rate] = l.success_rate();
        if result.is_ok()
            && self
                .stop_time
                .is_some_and(|t| time + step >= t - 1e-9 * t.abs().max(1.0))
        {
            // The last step: the robot stops now.
            let _ = l.bye();
        }
        drop(guard);
        match result.map_err(|e| ModelError::new(format!("the robot link: {e}")))? {
            Exchange::Reply {
                status,
                values,
                round_trip,
                robot_time_ns,
            } => {
                for (slot, h) in v.replies.iter().enumerate() {
                    if let Some(h) = h {
                        s[*h] = values[slot];
                    }
                }
                self.previous = self.last;
                self.last = Some(Received {
                    time: time + step,
                    values,
                });
                s[v.round_trip] = round_trip.as_secs_f64();
                s[v.robot_time] = robot_time_ns as f64 * 1e-9;
                s[v.status] = status.0 as i32;
                if status.has(Status::EMERGENCY_STOP) {
                    return Err(ModelError::new(
                        "the robot's emergency stop is engaged (a force limit, its button, or a fault on the robot: see the robot's log): release it on the robot before running again",
                    ));
                }
            }
            Exchange::Lost => self.apply_loss_policies(s, time, step)?,
        }
        Ok(StepOutcome::Complete)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_policies_hold_extrapolate_and_decay() {
        let (last, previous) = (Some((0.002, 3.0)), Some((0.001, 2.0)));
        // Hold: the last received value, whatever the output was.
        assert_eq!(
            after_loss(LossPolicy::Hold, 9.0, last, previous, 0.003, 1e-3, 2e-3),
            3.0
        );
        // Extrapolate: on the line through the last two, at the step's end.
        let x = after_loss(
            LossPolicy::Extrapolate,
            3.0,
            last,
            previous,
            0.004,
            1e-3,
            2e-3,
        );
        assert!((x - 5.0).abs() < 1e-12, "{x}");
        // With one reply only it holds; with none it keeps the output.
        assert_eq!(
            after_loss(LossPolicy::Extrapolate, 7.0, last, None, 0.003, 1e-3, 2e-3),
            3.0
        );
        assert_eq!(
            after_loss(LossPolicy::Extrapolate, 7.0, None, None, 0.003, 1e-3, 2e-3),
            7.0
        );
        // Decay: exp(-h / tau) per lost step, from the current output.
        let d = after_loss(LossPolicy::Decay, 10.0, last, previous, 0.003, 1e-3, 2e-3);
        assert!((d - 10.0 * (-0.5f64).exp()).abs() < 1e-12);
    }
}
