//! `robot-emulator`: answers the rig protocol (`hardware-adapter/PROTOCOL.md`) as
//! the real rigs would, on loopback by default, so every hardware path is tested
//! without hardware.
//!
//! * `--rig manipulator`: the reverse-haptics robot, the manipulator FMU (its 10 kHz
//!   control loop, encoders, force sensor and filter inside) pressing the substrate
//!   FMU (the real material's stand-in), coupled by the cosim library every `--step`
//!   of robot time (0.1 ms by default). Commands set the foot-tip target; replies
//!   carry the filtered wrench, the pose from the encoders and the rates.
//! * `--rig aquarium`: the swimming rig, the aquarium FMU (the foot on its servo,
//!   the water, the sled's velocity). Commands set the torque on the foot and the
//!   sled's velocity; replies carry the foot's angle, rate, normal force and moment.
//!
//! Two clocks: `--clock lockstep` (default) advances the rig by the exchange period
//! announced in the hello at every command, so the emulator's time is the master's
//! and runs are deterministic; `--clock realtime` runs the rig's own loop, one
//! `--step` per `--step` of wall time (absolute deadlines, busy-polling the socket
//! in between), as a real controller does: a command sets the target for the next
//! ticks and its reply is the newest state.
//!
//! Safety as on a real robot: a watchdog (`--watchdog`) stops the robot when
//! commands stop (the manipulator holds its pose, the foot servo gives zero
//! torque) and reports it in the status; workspace and torque limits clip the
//! command and set the limit bit; a force beyond `--force-limit` engages the
//! emergency stop, latched until the next session (the robot holds; the adapter
//! fails its step with the reason); `--emergency-stop-after N` engages it after N
//! commands, as the button would. Fault injection for tests: `--loss`,
//! `--duplicate`, `--reorder`, `--corrupt`, `--delay`, `--jitter` (what was
//! injected is in the log at each bye), and `--die-after N` (exits at command N + 1
//! without a reply or a bye, as a robot that loses power).
//!
//! ```text
//! robot-emulator --fmus target/fmus --bind 127.0.0.1:50100 --substrate 0
//! robot-emulator --rig aquarium --foot 1 --clock realtime
//! ```
//!
//! As a library: [`run`] (what the program does), and [`InProcess`], the emulator on
//! a thread of the calling process with the rig's models linked in (`--linked`),
//! which an adapter FMU starts for `offline = true`.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use cosim_core::algorithm::Parallel;
use cosim_core::experiment::Fmu;
use cosim_core::experiment::{AlgorithmName, AlgorithmOptions, Experiment, InstanceSpec};
use cosim_core::{Reals, Session, SessionOptions, Setup, Variable, model};
use hardware_adapter::link::{Faults, RobotEndpoint, RobotSide, SessionEnd};
use hardware_adapter::protocol::{Direction, SLOTS, Status};
use hardware_adapter::rigs::{AQUARIUM, MANIPULATOR, Rig};

/// A line on the log (stderr). A closed or full stderr (the master that started the
/// emulator is gone) loses the line, never the robot: `eprintln!` would panic.
fn log(args: std::fmt::Arguments) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "robot-emulator: {args}");
}

macro_rules! say {
    ($($t:tt)*) => { log(format_args!($($t)*)) };
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RigName {
    Manipulator,
    Aquarium,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Clock {
    /// Advance by the announced exchange period at every command (deterministic).
    Lockstep,
    /// The rig's own loop on the wall clock, one --step per --step of wall time.
    Realtime,
}

#[derive(Parser, Debug, Clone)]
#[command(
    version,
    about = "A robot that speaks the rig protocol on loopback: the manipulator rig (robot + substrate) or the aquarium rig, from their FMUs"
)]
pub struct Args {
    /// Which rig to be.
    #[arg(long, value_enum, default_value_t = RigName::Manipulator)]
    rig: RigName,
    /// Lock-step with the master, or the rig's own real-time loop.
    #[arg(long, value_enum, default_value_t = Clock::Lockstep)]
    clock: Clock,
    /// Where the rig's FMUs are (manipulator.fmu and substrate.fmu, or aquarium.fmu).
    #[arg(long, default_value = "target/fmus")]
    fmus: PathBuf,
    /// Use the rig's models linked into the emulator instead of its FMU files (the
    /// same model crates; what an adapter FMU's offline mode runs in process).
    #[arg(long)]
    linked: bool,
    /// Address to answer on (loopback by default).
    #[arg(long, default_value = "127.0.0.1:50100")]
    bind: SocketAddr,
    /// Manipulator rig: the substrate preset (0 rubber, 1 cardboard, 2 foam, 3 turf, 4 sponge).
    #[arg(long, default_value_t = 0)]
    substrate: i32,
    /// Aquarium rig: the foot preset (0-3: aspect ratio 0.74, 1.4, 2.9, 4.9).
    #[arg(long, default_value_t = 1)]
    foot: i32,
    /// The rig's step (s of robot time): its control loop period.
    #[arg(long, default_value_t = 1e-4)]
    step: f64,
    /// The fastest exchange it announces (Hz): an adapter asking for more is refused.
    /// `cargo bench -p hardware-adapter --bench exchange` measures what it sustains.
    #[arg(long, default_value_t = 50_000.0)]
    max_exchange_rate: f64,
    /// Stop the robot when commands stop for this long (s).
    #[arg(long, default_value_t = 0.1)]
    watchdog: f64,
    /// Manipulator rig: the target's workspace box in the interface frame (m): xmin,xmax,zmin,zmax.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_values_t = [-0.25, 0.25, -0.05, 0.35])]
    workspace: Vec<f64>,
    /// Aquarium rig: the foot servo's torque limit (N m).
    #[arg(long, default_value_t = 0.05)]
    torque_limit: f64,
    /// Refuse a command whose speed exceeds this (m/s): the manipulator's target.vx,
    /// target.vz, the aquarium's body_velocity. The default is far above what the
    /// jump and the swim command (a foot tip reaches about 2.6 m/s) and catches
    /// absurd values (a unit slip, 1e308); set the rig's real limit.
    #[arg(long, default_value_t = 20.0)]
    max_speed: f64,
    /// Manipulator rig: refuse a command whose target.pitch_rate exceeds this (rad/s);
    /// its target.pitch must be within +-pi.
    #[arg(long, default_value_t = 2000.0)]
    max_pitch_rate: f64,
    /// Emergency stop when the measured force exceeds this (N): the wrench's |(fx, fz)|, or the foot's |normal force|.
    #[arg(long, default_value_t = 100.0)]
    force_limit: f64,
    /// Engage the emergency stop after this many commands of a session (as its button would).
    #[arg(long)]
    emergency_stop_after: Option<u64>,
    /// Fault injection: die at this command of a session (after this many were
    /// answered), without replying or saying bye, as a robot that loses power does.
    #[arg(long)]
    die_after: Option<u64>,
    /// Fault injection: probability of dropping, duplicating, holding back a reply.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    #[arg(long, default_value_t = 0.0)]
    duplicate: f64,
    #[arg(long, default_value_t = 0.0)]
    reorder: f64,
    /// Fault injection: probability of flipping one bit of a reply.
    #[arg(long, default_value_t = 0.0)]
    corrupt: f64,
    /// Fault injection: delay before replying, and its uniform jitter (s).
    #[arg(long, default_value_t = 0.0)]
    delay: f64,
    #[arg(long, default_value_t = 0.0)]
    jitter: f64,
    /// Spin on the socket instead of sleeping in poll (always, with --clock realtime).
    /// A spinning emulator pins itself to the first CPU (the master's paced loop pins
    /// itself to the last).
    #[arg(long)]
    busy_poll: bool,
    /// Also ask for SCHED_FIFO, pinned to the first CPU: the emulator then preempts
    /// whatever else runs there the moment a command arrives. A real-time thread that
    /// spins (--busy-poll, --clock realtime) starves everything else on its CPU, so
    /// that only where the emulator has a CPU to itself; one that sleeps in poll
    /// between commands costs the others only the time it computes (but in a VM each
    /// wake-up from an idle CPU can take the hypervisor milliseconds).
    #[arg(long)]
    realtime_class: bool,
    /// Serve one session, then exit (tests).
    #[arg(long)]
    once: bool,
}

/// How one rig maps the protocol's channels onto its FMUs.
struct RigPlan {
    rig: Rig,
    /// The co-simulation the emulator steps (its first instance takes the commands
    /// and gives the replies).
    experiment: Experiment,
    /// That instance's variables for the command channels and the reply channels,
    /// by slot (a reply may be followed by the instance's limit flag).
    command_vars: Vec<&'static str>,
    reply_vars: Vec<&'static str>,
}

fn plan(args: &Args) -> RigPlan {
    let fmu = |n: &str| -> Fmu {
        if args.linked {
            match n {
                "manipulator" => model::linked::<manipulator::Manipulator>(),
                "substrate" => model::linked::<substrate::Substrate>(),
                _ => model::linked::<aquarium::Aquarium>(),
            }
        } else {
            args.fmus.join(format!("{n}.fmu")).into()
        }
    };
    // One after the other on the emulator's thread: a worker thread would hand each
    // 0.1 ms rig step over and back (and spin on the master's core between steps).
    let rig_experiment = |name: &str| {
        Experiment::new(0.0, 1e6, args.step)
            .named(name)
            .algorithm(AlgorithmName::Jacobi)
            .algorithm_options(AlgorithmOptions {
                parallel: Some(Parallel::Never),
                ..AlgorithmOptions::default()
            })
            .record(Vec::<&str>::new())
    };
    match args.rig {
        RigName::Manipulator => {
            let mut experiment = rig_experiment("robot emulator: manipulator rig")
                .instance("robot", InstanceSpec::fmu(fmu("manipulator")))
                .instance(
                    "ground",
                    InstanceSpec::fmu(fmu("substrate")).parameter("preset", args.substrate),
                );
            for a in ["x", "z", "pitch", "vx", "vz", "pitch_rate"] {
                experiment =
                    experiment.connect(&format!("robot.ee.{a}"), &format!("ground.foot.{a}"));
            }
            for a in ["fx", "fz", "my"] {
                experiment = experiment.connect(
                    &format!("ground.contact.{a}"),
                    &format!("robot.contact.{a}"),
                );
            }
            RigPlan {
                rig: MANIPULATOR,
                experiment,
                command_vars: MANIPULATOR
                    .channels(Direction::Command)
                    .map(|c| c.name)
                    .collect(),
                // The pose as the rig knows it (its encoders); the rates as the FMU has them.
                reply_vars: vec![
                    "wrench.fx",
                    "wrench.fz",
                    "wrench.my",
                    "measured.x",
                    "measured.z",
                    "measured.pitch",
                    "ee.vx",
                    "ee.vz",
                    "ee.pitch_rate",
                    "workspace_clamped",
                ],
            }
        }
        RigName::Aquarium => RigPlan {
            rig: AQUARIUM,
            experiment: rig_experiment("robot emulator: aquarium rig").instance(
                "water",
                InstanceSpec::fmu(fmu("aquarium")).parameter("foot.preset", args.foot),
            ),
            command_vars: AQUARIUM
                .channels(Direction::Command)
                .map(|c| c.name)
                .collect(),
            reply_vars: AQUARIUM
                .channels(Direction::Reply)
                .map(|c| c.name)
                .collect(),
        },
    }
}

/// The rig's safety: what it clips, when it stops.
#[derive(Debug, Clone)]
struct Safety {
    rig: RigName,
    workspace: [f64; 4],
    torque_limit: f64,
    max_speed: f64,
    max_pitch_rate: f64,
    force_limit: f64,
    emergency_stop_after: Option<u64>,
}

impl Safety {
    /// Checks a command before it reaches the rig's model: values out of the rig's
    /// rate limits are refused (why), never passed on (a model fed 1e308 fails, as a
    /// drive would); the workspace and the torque limit clip ([`Safety::clip`]).
    /// The values are finite: the decoder refuses any other.
    fn check(&self, c: &[f64; SLOTS]) -> Result<(), String> {
        let within = |name: &str, x: f64, bound: f64, unit: &str| {
            if x.abs() <= bound {
                Ok(())
            } else {
                Err(format!("{name} = {x:?} {unit} is beyond +-{bound} {unit}"))
            }
        };
        match self.rig {
            RigName::Manipulator => {
                within("target.pitch", c[2], std::f64::consts::PI, "rad")?;
                within("target.vx", c[3], self.max_speed, "m/s")?;
                within("target.vz", c[4], self.max_speed, "m/s")?;
                within("target.pitch_rate", c[5], self.max_pitch_rate, "rad/s")
            }
            RigName::Aquarium => within("body_velocity", c[1], self.max_speed, "m/s"),
        }
    }

    /// Clips a command into the rig's limits; true if it clipped.
    fn clip(&self, c: &mut [f64; SLOTS]) -> bool {
        let before = *c;
        match self.rig {
            RigName::Manipulator => {
                let [x0, x1, z0, z1] = self.workspace;
                c[0] = c[0].clamp(x0, x1);
                c[1] = c[1].clamp(z0, z1);
            }
            RigName::Aquarium => c[0] = c[0].clamp(-self.torque_limit, self.torque_limit),
        }
        before != *c
    }

    /// The measured force a reply carries, against the limit.
    fn force(&self, reply: &[f64; SLOTS]) -> f64 {
        match self.rig {
            RigName::Manipulator => reply[0].hypot(reply[1]),
            RigName::Aquarium => reply[2].abs(),
        }
    }

    /// The command that stops the robot from its last reply: the manipulator holds
    /// its measured pose, the foot servo gives no torque and the sled stops.
    fn stopped_command(&self, last_reply: &[f64; SLOTS]) -> [f64; SLOTS] {
        let mut c = [0.0; SLOTS];
        if self.rig == RigName::Manipulator {
            c[..3].copy_from_slice(&last_reply[3..6]);
        }
        c
    }
}

/// The rig as one co-simulation the emulator steps.
struct RigSim {
    /// The rig's FMUs, loaded once; each session of the protocol gets fresh instances.
    setup: Setup,
    /// The rig of the current session (instantiated at its hello, initialized at
    /// its first command).
    session: Option<Session>,
    initialized: bool,
    step_seconds: f64,
    /// The first instance's command and reply channels.
    command: Reals,
    reply: Reals,
    /// Its limit flag (the manipulator's workspace_clamped), if it has one.
    limit: Option<Variable>,
}

impl RigSim {
    fn load(plan: &RigPlan) -> Result<Self, String> {
        let options = SessionOptions {
            cache_dir: std::env::temp_dir().join("robot-emulator-cache"),
            companions: false,
            ..SessionOptions::default()
        };
        let setup = Setup::new(&plan.experiment, &options).map_err(|e| e.to_string())?;
        let first = setup
            .resolved()
            .instances
            .first()
            .map(|i| i.name.clone())
            .ok_or("no instance")?;
        let n = plan.rig.channels(Direction::Reply).count();
        let qualified = |v: &&str| format!("{first}.{v}");
        let command_names: Vec<String> = plan.command_vars.iter().map(qualified).collect();
        let reply_names: Vec<String> = plan.reply_vars[..n].iter().map(qualified).collect();
        let limit_name = plan.reply_vars.get(n).map(qualified);
        // Found once: every session of the setup has the same variables.
        let (command, reply, limit) = groups(&setup, &command_names, &reply_names, &limit_name)?;
        Ok(RigSim {
            step_seconds: setup.resolved().step,
            setup,
            session: None,
            initialized: false,
            command,
            reply,
            limit,
        })
    }

    /// Fresh instances for a new session.
    fn instantiate(&mut self) -> Result<(), String> {
        self.session = None;
        self.session = Some(self.setup.session().map_err(|e| e.to_string())?);
        self.initialized = false;
        Ok(())
    }

    fn set_command(&mut self, command: &[f64; SLOTS]) -> Result<(), String> {
        let s = self.session.as_mut().ok_or("no session")?;
        let n = self.command.len();
        s.set_reals(&self.command, &command[..n])
            .map_err(|e| e.to_string())
    }

    /// The first command: the rig starts at rest there (the manipulator at its
    /// target's IK, as the manipulator FMU starts at its target inputs).
    fn initialize(&mut self, command: &[f64; SLOTS]) -> Result<(), String> {
        if self.session.is_none() {
            self.instantiate()?;
        }
        self.set_command(command)?;
        self.session
            .as_mut()
            .expect("instantiated")
            .initialize()
            .map_err(|e| e.to_string())?;
        self.initialized = true;
        Ok(())
    }

    /// One step of the rig.
    fn step(&mut self) -> Result<(), String> {
        let s = self.session.as_mut().ok_or("no session")?;
        s.step().map_err(|e| e.to_string())
    }

    fn step_seconds(&self) -> f64 {
        self.step_seconds
    }

    /// The reply channels now, and whether the rig flags a limit.
    fn reply(&mut self) -> Result<([f64; SLOTS], bool), String> {
        let s = self.session.as_mut().ok_or("no session")?;
        let mut out = [0.0; SLOTS];
        let m = self.reply.len();
        s.get_reals(&self.reply, &mut out[..m])
            .map_err(|e| e.to_string())?;
        let limit = match self.limit {
            Some(v) => s
                .get_value(v)
                .map_err(|e| e.to_string())?
                .as_bool()
                .unwrap_or(false),
            None => false,
        };
        Ok((out, limit))
    }

    /// Ends the current session's rig.
    fn end(&mut self) {
        self.session = None;
        self.initialized = false;
    }
}

/// The command and reply groups and the limit flag of the rig's sessions.
fn groups(
    session: &Setup,
    command: &[String],
    reply: &[String],
    limit: &Option<String>,
) -> Result<(Reals, Reals, Option<Variable>), String> {
    fn names(v: &[String]) -> Vec<&str> {
        v.iter().map(String::as_str).collect()
    }
    let command = session
        .reals(&names(command))
        .map_err(|e| format!("the rig's command channels: {e}"))?;
    let reply = session
        .reals(&names(reply))
        .map_err(|e| format!("the rig's reply channels: {e}"))?;
    let limit = limit
        .as_deref()
        .map(|n| {
            session
                .variable(n)
                .map_err(|e| format!("the rig's limit flag: {e}"))
        })
        .transpose()?;
    Ok((command, reply, limit))
}

/// The robot's side of the protocol: the rig, its clock and its safety.
struct Side {
    sim: RigSim,
    clock: Clock,
    safety: Safety,
    /// Exchange period (s of robot time), from the hello.
    period: f64,
    /// The command the rig is following, and whether it was clipped.
    command: [f64; SLOTS],
    clipped: bool,
    /// Commands refused by the safety check this session (out of range).
    refused: u64,
    last_reply: [f64; SLOTS],
    commands: u64,
    /// Lock-step: rig steps owed to the master's time (a fraction of a step).
    owed: f64,
    emergency_stop: bool,
    watchdog_stopped: bool,
    /// Real-time clock: ticks run, and ticks that started more than a step late.
    ticks: u64,
    overruns: u64,
    /// Times the loop fell more than its catch-up allowance behind and restarted.
    lost_ticks: u64,
    error: Option<String>,
    /// `--die-after`: exit at the command after this many.
    die_after: Option<u64>,
}

impl Side {
    /// The rig's simulation failed: as a real controller's internal fault, the robot
    /// stops and reports an emergency stop (latched for the session), and says why
    /// on its log.
    fn fail(&mut self, e: String) -> (Status, [f64; SLOTS]) {
        say!("fault: the rig's simulation failed ({e}); emergency stop until the next session");
        self.error = Some(e);
        self.emergency_stop = true;
        (Status(Status::EMERGENCY_STOP), [0.0; SLOTS])
    }

    /// The command the rig follows now: the master's, or the stop command.
    fn effective_command(&self) -> [f64; SLOTS] {
        if self.emergency_stop || self.watchdog_stopped {
            self.safety.stopped_command(&self.last_reply)
        } else {
            self.command
        }
    }

    /// One tick of the rig's own loop (real-time clock).
    fn tick(&mut self) {
        if !self.sim.initialized || self.error.is_some() {
            return;
        }
        let c = self.effective_command();
        let r = self
            .sim
            .set_command(&c)
            .and_then(|_| self.sim.step())
            .and_then(|_| self.sim.reply());
        match r {
            Ok((reply, _)) => {
                self.last_reply = reply;
                self.check_force();
            }
            Err(e) => {
                self.fail(e);
            }
        }
        self.ticks += 1;
    }

    fn check_force(&mut self) {
        let f = self.safety.force(&self.last_reply);
        if f > self.safety.force_limit && !self.emergency_stop {
            say!(
                "emergency stop: measured force {f:.2} N beyond the limit {} N",
                self.safety.force_limit
            );
            self.emergency_stop = true;
        }
    }

    fn status(&self, limit: bool) -> Status {
        let mut s = Status::OK;
        if limit || self.clipped {
            s |= Status::LIMIT;
        }
        if self.emergency_stop {
            s = Status::EMERGENCY_STOP;
        }
        Status(s)
    }
}

impl RobotSide for Side {
    fn hello(&mut self, exchange_period: f64, _slowdown: f64) {
        // A new session: fresh instances; the rig starts again at the first command.
        self.period = exchange_period;
        self.commands = 0;
        self.owed = 0.0;
        // A new session starts afresh, also after a failure of the last one.
        self.error = None;
        self.emergency_stop = false;
        self.watchdog_stopped = false;
        self.clipped = false;
        self.refused = 0;
        if let Err(e) = self.sim.instantiate() {
            self.fail(e);
        }
    }

    fn command(&mut self, values: &[f64; SLOTS]) -> (Status, [f64; SLOTS]) {
        self.command_step(values, 0)
    }

    fn command_step(&mut self, values: &[f64; SLOTS], step_ns: u32) -> (Status, [f64; SLOTS]) {
        if self.error.is_some() {
            return (Status(Status::EMERGENCY_STOP), [0.0; SLOTS]);
        }
        self.commands += 1;
        if let Some(n) = self.die_after
            && self.commands > n
        {
            say!(
                "dying at command {} (--die-after {n}): no reply, no bye",
                self.commands
            );
            std::process::exit(3);
        }
        self.watchdog_stopped = false;
        if self
            .safety
            .emergency_stop_after
            .is_some_and(|n| self.commands > n)
            && !self.emergency_stop
        {
            say!(
                "emergency stop engaged after {} commands",
                self.commands - 1
            );
            self.emergency_stop = true;
        }
        let mut c = *values;
        let refused = match self.safety.check(&c) {
            Ok(()) => false,
            Err(why) => {
                if self.refused == 0 {
                    say!(
                        "refused command {} (out of range: {why}); the robot keeps its last command",
                        self.commands
                    );
                }
                self.refused += 1;
                true
            }
        };
        if refused {
            // The rig follows the last valid command (or has not started): the
            // reply says the command was not applied (no ok bit) and why (limit).
            c = self.command;
            if !self.sim.initialized {
                return (Status(Status::LIMIT), [0.0; SLOTS]);
            }
        } else {
            self.clipped = self.safety.clip(&mut c);
            self.command = c;
        }
        if !self.sim.initialized {
            if let Err(e) = self.sim.initialize(&c) {
                return self.fail(e);
            }
            if let Ok((r, _)) = self.sim.reply() {
                self.last_reply = r;
            }
        }
        let result = match self.clock {
            Clock::Lockstep => {
                // Advance by this step's length (the command says; else the exchange
                // period of the hello) with this command held, in whole rig steps;
                // the rest carries over to the next command.
                let length = if step_ns > 0 {
                    step_ns as f64 * 1e-9
                } else {
                    self.period
                };
                let due = self.owed + length / self.sim.step_seconds();
                let steps = due.round().max(0.0);
                self.owed = due - steps;
                // The hello's period and a command's step are bounded (10 s, 4.3 s),
                // so this is at most some 10^5 rig steps; the first failure ends it.
                let steps = steps as u64;
                let c = self.effective_command();
                let mut r = self.sim.set_command(&c);
                for _ in 0..steps {
                    if r.is_err() {
                        break;
                    }
                    r = self.sim.step();
                }
                r.and_then(|_| self.sim.reply())
            }
            // The newest state; the rig's loop applies the command from its next tick.
            Clock::Realtime => self.sim.reply(),
        };
        match result {
            Ok((reply, _)) if reply.iter().any(|x| !x.is_finite()) => {
                self.fail(format!("the rig's state is not finite ({reply:?})"))
            }
            Ok((reply, limit)) => {
                self.last_reply = reply;
                self.check_force();
                let mut status = self.status(limit);
                if refused && !status.has(Status::EMERGENCY_STOP) {
                    status = Status(Status::LIMIT);
                }
                (status, reply)
            }
            Err(e) => self.fail(e),
        }
    }

    fn stop(&mut self) {
        // The session is over (its bye, or the watchdog): main says which.
        self.watchdog_stopped = true;
    }
}

/// Runs the emulator as `args` say until it is done (`--once`: one session), a
/// fault ends it, or `stop` is set; `bound` is told the address it answers on.
/// Returns the exit code of the program (0 done, 1 a fault of the rig or the
/// socket, 2 bad arguments or FMUs).
pub fn run(args: &Args, stop: &AtomicBool, bound: impl FnOnce(SocketAddr)) -> i32 {
    let plan = plan(args);
    if !(args.step.is_finite() && args.step > 0.0) {
        say!("--step {} must be a positive time (s)", args.step);
        return 2;
    }
    let sim = match RigSim::load(&plan) {
        Ok(r) => r,
        Err(e) => {
            say!(
                "{e} (are the rig's FMUs in {}? `cargo run -p fmu-package` writes them)",
                Path::new(&args.fmus).display()
            );
            return 2;
        }
    };
    let mut ep = match RobotEndpoint::bind(
        args.bind,
        plan.rig,
        1.0 / args.step,
        args.max_exchange_rate,
        Duration::from_secs_f64(args.watchdog),
    ) {
        Ok(ep) => ep,
        Err(e) => {
            say!("{e}");
            return 2;
        }
    };
    ep.busy_poll = args.busy_poll || args.clock == Clock::Realtime;
    ep.faults = Faults {
        loss: args.loss,
        duplicate: args.duplicate,
        reorder: args.reorder,
        corrupt: args.corrupt,
        delay: args.delay,
        jitter: args.jitter,
    };
    let what = match args.rig {
        RigName::Manipulator => format!("manipulator rig (substrate preset {})", args.substrate),
        RigName::Aquarium => format!("aquarium rig (foot preset {})", args.foot),
    };
    let address = match ep.local_addr() {
        Ok(a) => a,
        Err(e) => {
            say!("the socket has no address: {e}");
            return 2;
        }
    };
    say!("{what}, {:?} clock, on {address}", args.clock);
    let workspace: Result<[f64; 4], _> = args.workspace.clone().try_into();
    let workspace = match workspace {
        Ok(w @ [x0, x1, z0, z1]) if x0 < x1 && z0 < z1 => w,
        _ => {
            say!(
                "--workspace {:?} must be xmin,xmax,zmin,zmax (m) with min < max",
                args.workspace
            );
            return 2;
        }
    };
    let mut side = Side {
        sim,
        clock: args.clock,
        safety: Safety {
            rig: args.rig,
            workspace,
            torque_limit: args.torque_limit,
            force_limit: args.force_limit,
            max_speed: args.max_speed,
            max_pitch_rate: args.max_pitch_rate,
            emergency_stop_after: args.emergency_stop_after,
        },
        period: 1e-3,
        command: [0.0; SLOTS],
        clipped: false,
        refused: 0,
        last_reply: [0.0; SLOTS],
        commands: 0,
        owed: 0.0,
        emergency_stop: false,
        watchdog_stopped: false,
        ticks: 0,
        overruns: 0,
        lost_ticks: 0,
        error: None,
        die_after: args.die_after,
    };
    // A spinning or real-time emulator takes the first CPU (the master's paced loop
    // pins itself to the last); SCHED_FIFO only if asked. Kept until it exits.
    let _scheduling = (ep.busy_poll || args.realtime_class).then(|| {
        let (said, restore) = cosim_core::realtime::os_scheduling(
            Some(cosim_core::realtime::Cpu::First),
            args.realtime_class,
        );
        say!("scheduling: {said}");
        restore
    });
    bound(address);
    let step = Duration::from_secs_f64(args.step);
    let mut next = Instant::now() + step;
    while !stop.load(Ordering::Acquire) {
        let until = match args.clock {
            Clock::Lockstep => Instant::now() + Duration::from_millis(10),
            Clock::Realtime => next,
        };
        match ep.serve(&mut side, until) {
            Ok(true) => {}
            Ok(false) => {
                let how = match ep.last_end() {
                    Some(SessionEnd::Watchdog) => format!(
                        "watchdog: no command for {} s; the robot stops (holds its pose / zero torque) and the session ends",
                        args.watchdog
                    ),
                    _ => "the master said bye".to_owned(),
                };
                say!(
                    "{how}; counters {:?}; injected {:?}; {} commands, refused: {}{}",
                    ep.counters,
                    ep.injected,
                    side.commands,
                    side.refused,
                    if args.clock == Clock::Realtime {
                        format!(
                            "; real-time loop: {} ticks, {} started over a step late, {} restarts",
                            side.ticks, side.overruns, side.lost_ticks
                        )
                    } else {
                        String::new()
                    }
                );
                side.sim.end();
                if args.once {
                    break;
                }
            }
            Err(e) => {
                say!("{e}");
                return 1;
            }
        }
        if args.clock == Clock::Realtime {
            // The rig's time follows the wall clock: ticks that are due run now, a
            // late one counted; more than CATCH_UP behind, the schedule restarts from
            // now (the rig's time then runs behind the wall clock by the lost ticks).
            const CATCH_UP: u32 = 50;
            let mut caught_up = 0;
            while Instant::now() >= next {
                if Instant::now() > next + step {
                    side.overruns += 1;
                }
                side.tick();
                next += step;
                caught_up += 1;
                if caught_up >= CATCH_UP {
                    side.lost_ticks += 1;
                    next = Instant::now() + step;
                    break;
                }
            }
        }
    }
    i32::from(side.error.is_some())
}

/// The emulator on a thread of the calling process, on a free loopback port: an
/// adapter FMU's offline mode, which runs without hardware or another program.
/// Dropping it stops the emulator (the robot stops, as at a watchdog).
pub struct InProcess {
    address: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<i32>>,
}

impl InProcess {
    /// Starts the emulator with `flags` (as on its command line; `--bind` defaults
    /// to a free loopback port, the models are linked in, `--once`).
    pub fn start(flags: &[&str]) -> Result<InProcess, String> {
        let argv = [
            "robot-emulator",
            "--bind",
            "127.0.0.1:0",
            "--linked",
            "--once",
        ]
        .into_iter()
        .chain(flags.iter().copied());
        let args = Args::try_parse_from(argv).map_err(|e| e.to_string())?;
        if args.die_after.is_some() {
            return Err("--die-after ends the program: not in process".into());
        }
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("robot-emulator".into())
            .spawn({
                let stop = stop.clone();
                move || {
                    run(&args, &stop, |a| {
                        let _ = tx.send(a);
                    })
                }
            })
            .map_err(|e| format!("cannot start the emulator's thread: {e}"))?;
        match rx.recv() {
            Ok(address) => Ok(InProcess {
                address,
                stop,
                thread: Some(thread),
            }),
            // It ended before it was bound: its code says why (the log too).
            Err(_) => Err(format!(
                "the emulator did not start (exit code {}; see its log on stderr)",
                thread.join().unwrap_or(101)
            )),
        }
    }

    /// Where it answers.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Stops it and returns its exit code (as [`run`]'s).
    pub fn stop(mut self) -> i32 {
        self.halt()
    }

    fn halt(&mut self) -> i32 {
        self.stop.store(true, Ordering::Release);
        self.thread.take().map_or(0, |t| t.join().unwrap_or(101))
    }
}

impl hardware_adapter::adapter::OfflineRobot for InProcess {
    fn address(&self) -> SocketAddr {
        self.address
    }
}

/// An adapter FMU's offline robot: `rig` emulated in process with `preset` given
/// to `preset_flag` (`--substrate`, `--foot`). A day's watchdog: an importer may
/// pause between steps (a notebook, a debugger), and nothing real moves.
pub fn offline_robot(
    rig: &str,
    preset_flag: &str,
    preset: i32,
) -> Result<Box<dyn hardware_adapter::adapter::OfflineRobot>, String> {
    let preset = preset.to_string();
    let flags = ["--rig", rig, preset_flag, &preset, "--watchdog", "86400"];
    Ok(Box::new(InProcess::start(&flags)?))
}

impl Drop for InProcess {
    fn drop(&mut self) {
        self.halt();
    }
}
