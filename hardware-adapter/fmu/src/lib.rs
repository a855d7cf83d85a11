//! The hardware adapter FMU for the reverse-haptics rig: it stands in for the
//! robot in an experiment. Its inputs are the rig's command channels (the model's
//! foot-tip target pose and rates) and its outputs the reply channels (the measured
//! wrench at the foot and the foot's measured pose and rates), exchanged with the
//! robot (or the robot emulator) at every `fmi2DoStep` over the UDP protocol of
//! `hardware-adapter/PROTOCOL.md`. The handshake runs at the first step; a step
//! sends the inputs held at its start and returns the reply, which is the robot's
//! state at the step's end. A lost reply keeps the pose and decays the wrench to
//! zero (a force held stale feeds energy into the loop) with `loss.decay_time`.
//!
//! The FMU state keeps the outputs and counters; it cannot roll back the robot.

use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use fmu_kit::{
    Boolean, Context, DefaultExperiment, Integer, Model, ModelError, ModelInfo, Real, StepOutcome,
    Store, StringVar, TableBuilder,
};
use hardware_adapter::link::{Exchange, LossLimits, RobotLink, Waiting};
use hardware_adapter::protocol::{Direction, SLOTS, Status};
use hardware_adapter::rigs::MANIPULATOR;

#[derive(Debug, Clone, Copy)]
pub struct Vars {
    pub robot_host: StringVar,
    pub robot_port: Integer,
    pub local_address: StringVar,
    pub timeout: Real,
    pub busy_poll: Boolean,
    pub slowdown: Real,
    pub max_consecutive_losses: Integer,
    pub loss_window: Integer,
    pub max_window_losses: Integer,
    pub decay_time: Real,
    /// Command channels (inputs), by slot.
    pub commands: [Real; 6],
    /// Reply channels (outputs), by slot.
    pub replies: [Real; 9],
    pub round_trip: Real,
    pub on_time: Integer,
    pub losses: Integer,
    pub late: Integer,
    pub refused: Integer,
    pub success_rate: Real,
    pub status: Integer,
    pub connected: Boolean,
}

type Shared = Arc<Mutex<Option<RobotLink>>>;

#[derive(Clone)]
pub struct RobotAdapter {
    v: Vars,
    link: Shared,
}

impl std::fmt::Debug for RobotAdapter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotAdapter").finish_non_exhaustive()
    }
}

impl Drop for RobotAdapter {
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

impl RobotAdapter {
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

    fn connect(&self, s: &Store, period: f64) -> Result<RobotLink, ModelError> {
        let v = &self.v;
        let robot = self.robot_address(s)?;
        let local: SocketAddr = s.string(v.local_address).parse().map_err(|e| {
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
        let (link, welcome) = RobotLink::connect(
            local,
            robot,
            &MANIPULATOR,
            period * slowdown,
            slowdown,
            Duration::from_secs_f64(s[v.timeout].max(1e-3) * 50.0),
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
}

impl Model for RobotAdapter {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "robot_adapter",
        model_name: "Hardware adapter: the reverse-haptics robot over UDP",
        description: "Stands in for the robot: sends the model's foot-tip target to the robot (or its emulator) at every step and outputs the measured wrench and pose",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 0.2,
            step_size: 1e-3,
            tolerance: None,
        },
    };

    fn declare(t: &mut TableBuilder) -> Vars {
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
            .parameter_real("reply_timeout", 2e-3, "s", "How long a step waits for the robot's reply; keep it between one exchange period and a hard bound")
            .min(1e-5)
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
                10,
                "The run fails after more lost replies than this in a row",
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
            .parameter_real("loss.decay_time", 2e-3, "s", "On a lost reply the wrench decays to zero with this time constant (the pose is held)")
            .min(1e-9)
            .handle();
        let commands = std::array::from_fn(|i| {
            let c = MANIPULATOR
                .channels(Direction::Command)
                .nth(i)
                .expect("6 command channels");
            t.input_real(
                c.name,
                0.0,
                c.unit,
                "Command channel to the robot (interface frame)",
            )
            .handle()
        });
        let replies = std::array::from_fn(|i| {
            let c = MANIPULATOR
                .channels(Direction::Reply)
                .nth(i)
                .expect("9 reply channels");
            t.output_real(
                c.name,
                c.unit,
                "Reply channel from the robot (interface frame)",
            )
            .handle()
        });
        let round_trip = t
            .output_real(
                "link.round_trip",
                "s",
                "Round trip of the last on-time exchange",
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
            robot_host,
            robot_port,
            local_address,
            timeout,
            busy_poll,
            slowdown,
            max_consecutive_losses,
            loss_window,
            max_window_losses,
            decay_time,
            commands,
            replies,
            round_trip,
            on_time,
            losses,
            late,
            refused,
            success_rate,
            status,
            connected,
        }
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(RobotAdapter {
            v,
            link: Arc::new(Mutex::new(None)),
        })
    }

    fn initialize(&mut self, s: &mut Store, _: &Context) -> Result<(), ModelError> {
        // Check what can be checked before any traffic; the handshake is at the first step.
        self.robot_address(s)?;
        s[self.v.success_rate] = 1.0;
        Ok(())
    }

    fn calculate(&mut self, _: &mut Store, _: f64) -> Result<(), ModelError> {
        Ok(())
    }

    fn do_step(&mut self, s: &mut Store, _time: f64, step: f64) -> Result<StepOutcome, ModelError> {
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
            command[slot] = s[*h];
        }
        let waiting = Waiting {
            timeout: Duration::from_secs_f64(s[v.timeout]),
            busy_poll: s[v.busy_poll],
        };
        let result = l.exchange(&command, waiting);
        let c = l.counters;
        s[v.on_time] = c.on_time.min(i32::MAX as u64) as i32;
        s[v.losses] = c.lost.min(i32::MAX as u64) as i32;
        s[v.late] = c.late.min(i32::MAX as u64) as i32;
        s[v.refused] = (c.corrupted + c.wrong_version + c.foreign + c.duplicated + c.reordered)
            .min(i32::MAX as u64) as i32;
        s[v.success_rate] = l.success_rate();
        match result.map_err(|e| ModelError::new(format!("the robot link: {e}")))? {
            Exchange::Reply {
                status,
                values,
                round_trip,
            } => {
                for (slot, h) in v.replies.iter().enumerate() {
                    s[*h] = values[slot];
                }
                s[v.round_trip] = round_trip.as_secs_f64();
                s[v.status] = status.0 as i32;
                if status.has(Status::EMERGENCY_STOP) {
                    return Err(ModelError::new(
                        "the robot's emergency stop is engaged: release it on the robot before running again",
                    ));
                }
            }
            Exchange::Lost => {
                // Hold the pose, decay the wrench (slots 0-2).
                let k = (-step / s[v.decay_time]).exp();
                for h in &v.replies[0..3] {
                    s[*h] *= k;
                }
            }
        }
        Ok(StepOutcome::Complete)
    }
}

fmu_kit::export_fmu!(RobotAdapter);
