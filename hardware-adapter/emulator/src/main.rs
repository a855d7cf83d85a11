//! `robot-emulator`: answers the rig protocol as the reverse-haptics rig would. The
//! robot is the manipulator FMU (its 10 kHz control loop, sensors and filter inside)
//! pressing the substrate FMU (the real material's stand-in), loaded and coupled by
//! the cosim library every `--step` of robot time (0.1 ms by default, as in
//! `experiments/rh_*.toml`). Each command from the master sets the robot's target and
//! advances the rig by the exchange period announced in the hello (lock-step: the
//! emulator's time is the master's, so runs are deterministic); the reply carries the
//! robot's filtered wrench and its foot's pose and rates.
//!
//!     robot-emulator --fmus target/fmus --bind 127.0.0.1:50100 --substrate 0
//!
//! Safety as on a real robot: a watchdog (`--watchdog`) stops the robot (it holds
//! its pose: the target stops moving) when commands stop, and reports it in the
//! status. Fault injection for tests: `--loss`, `--duplicate`, `--reorder`, `--delay`,
//! `--jitter`.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Parser;
use cosim::experiment::Experiment;
use cosim::runner::{self, LoadedFmus, Prepared, RunOptions};
use hardware_adapter::link::{Faults, RobotEndpoint, RobotSide};
use hardware_adapter::protocol::{Direction, SLOTS, Status};
use hardware_adapter::rigs::MANIPULATOR;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "A robot that speaks the rig protocol on loopback (the manipulator rig, from its FMUs)"
)]
struct Args {
    /// Where manipulator.fmu and substrate.fmu are.
    #[arg(long, default_value = "target/fmus")]
    fmus: PathBuf,
    /// Address to answer on (loopback by default).
    #[arg(long, default_value = "127.0.0.1:50100")]
    bind: SocketAddr,
    /// The substrate preset (0 rubber, 1 cardboard, 2 foam, 3 turf, 4 sponge).
    #[arg(long, default_value_t = 0)]
    substrate: i32,
    /// The robot-substrate coupling step (s of robot time).
    #[arg(long, default_value_t = 1e-4)]
    step: f64,
    /// Stop the robot when commands stop for this long (s).
    #[arg(long, default_value_t = 0.1)]
    watchdog: f64,
    /// Fault injection: probability of dropping, duplicating, holding back a reply.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    #[arg(long, default_value_t = 0.0)]
    duplicate: f64,
    #[arg(long, default_value_t = 0.0)]
    reorder: f64,
    /// Fault injection: delay before replying, and its uniform jitter (s).
    #[arg(long, default_value_t = 0.0)]
    delay: f64,
    #[arg(long, default_value_t = 0.0)]
    jitter: f64,
    /// Spin on the socket instead of sleeping in recv.
    #[arg(long)]
    busy_poll: bool,
    /// Serve one session, then exit (tests).
    #[arg(long)]
    once: bool,
}

/// The rig: the robot and the substrate as one co-simulation the emulator steps.
struct ManipulatorRig {
    exp: Experiment,
    fmus: LoadedFmus,
    resolved: cosim::experiment::ResolvedExperiment,
    options: RunOptions,
    /// The rig of the current session (instantiated at its first command).
    prepared: Option<Prepared>,
    tick: i64,
    target_vrs: Vec<u32>,
    reply_vrs: Vec<u32>,
    /// Exchange period (s of robot time), from the hello.
    period: f64,
}

fn rig_experiment(fmus: &std::path::Path, substrate: i32, step: f64) -> String {
    let fmu = |n: &str| fmus.join(format!("{n}.fmu")).display().to_string();
    let mut s = format!(
        "name = \"robot emulator: manipulator rig\"\nstop = 100000.0\nstep = {step:e}\nalgorithm = \"jacobi\"\n\
         [instances.robot]\nfmu = {:?}\n[instances.ground]\nfmu = {:?}\n[instances.ground.parameters]\npreset = {substrate}\n",
        fmu("manipulator"),
        fmu("substrate")
    );
    for a in ["x", "z", "pitch", "vx", "vz", "pitch_rate"] {
        s += &format!("[[connections]]\nfrom = \"robot.ee.{a}\"\nto = \"ground.foot.{a}\"\n");
    }
    for a in ["fx", "fz", "my"] {
        s += &format!(
            "[[connections]]\nfrom = \"ground.contact.{a}\"\nto = \"robot.contact.{a}\"\n"
        );
    }
    s + "[record]\nvariables = []\n"
}

impl ManipulatorRig {
    fn load(args: &Args) -> Result<Self, String> {
        let text = rig_experiment(&args.fmus, args.substrate, args.step);
        let here = std::env::current_dir()
            .map_err(|e| e.to_string())?
            .join("robot-emulator.toml");
        let exp = Experiment::from_toml(&text, &here).map_err(|e| e.to_string())?;
        let cache = std::env::temp_dir().join("robot-emulator-cache");
        let fmus = LoadedFmus::load(&exp, &cache).map_err(|e| e.to_string())?;
        let robot = fmus.fmu("robot").ok_or("no robot FMU")?;
        let vr = |name: &str| {
            robot
                .description
                .variable(name)
                .map(|v| v.value_reference)
                .ok_or_else(|| format!("manipulator.fmu has no variable {name}"))
        };
        let target_vrs = MANIPULATOR
            .channels(Direction::Command)
            .map(|c| vr(c.name))
            .collect::<Result<_, _>>()?;
        let reply_vrs = MANIPULATOR
            .channels(Direction::Reply)
            .map(|c| vr(c.name))
            .collect::<Result<_, _>>()?;
        let resolved = fmus.resolve(&exp).map_err(|e| e.to_string())?;
        let options = RunOptions {
            cache_dir: cache,
            fmi_log: false,
            fmu_debug_log: false,
        };
        Ok(ManipulatorRig {
            exp,
            fmus,
            resolved,
            options,
            prepared: None,
            tick: 0,
            target_vrs,
            reply_vrs,
            period: 1e-3,
        })
    }

    /// Starts the session: the robot at rest at the first target (its IK), as the
    /// manipulator FMU starts at its target inputs.
    fn start(&mut self, target: &[f64; SLOTS]) -> Result<(), String> {
        // Fresh instances for every session.
        let mut p = runner::prepare(&self.exp, &self.fmus, self.resolved.clone(), &self.options)
            .map_err(|e| e.to_string())?;
        let n = self.target_vrs.len();
        p.system
            .slave(0)
            .set_real(&self.target_vrs, &target[..n])
            .map_err(|e| e.to_string())?;
        runner::initialize(&mut p).map_err(|e| e.to_string())?;
        self.prepared = Some(p);
        self.tick = 0;
        Ok(())
    }

    fn advance(&mut self, target: &[f64; SLOTS]) -> Result<[f64; SLOTS], String> {
        let p = self.prepared.as_mut().ok_or("no session")?;
        let n = self.target_vrs.len();
        p.system
            .slave(0)
            .set_real(&self.target_vrs, &target[..n])
            .map_err(|e| e.to_string())?;
        let steps = (self.period / p.grid.step_seconds()).round().max(1.0) as i64;
        for _ in 0..steps {
            let (from, to) = (
                self.tick * p.grid.step_ticks,
                (self.tick + 1) * p.grid.step_ticks,
            );
            p.algorithm
                .step(&mut p.system, &p.grid, from, to)
                .map_err(|e| e.to_string())?;
            self.tick += 1;
        }
        let mut out = [0.0; SLOTS];
        let m = self.reply_vrs.len();
        p.system
            .slave(0)
            .get_real(&self.reply_vrs, &mut out[..m])
            .map_err(|e| e.to_string())?;
        Ok(out)
    }
}

struct Side {
    rig: ManipulatorRig,
    started: bool,
    error: Option<String>,
}

impl RobotSide for Side {
    fn hello(&mut self, exchange_period: f64, _slowdown: f64) {
        // A new session: the robot starts again at the first target.
        self.rig.period = exchange_period;
        self.started = false;
    }
    fn command(&mut self, values: &[f64; SLOTS]) -> (Status, [f64; SLOTS]) {
        let result = if self.started {
            self.rig.advance(values)
        } else {
            self.started = true;
            self.rig
                .start(values)
                .and_then(|_| self.rig.advance(values))
        };
        match result {
            Ok(reply) => (Status(Status::OK), reply),
            Err(e) => {
                eprintln!("robot-emulator: the rig failed: {e}");
                self.error = Some(e);
                (Status(Status::EMERGENCY_STOP), [0.0; SLOTS])
            }
        }
    }
    fn stop(&mut self) {
        eprintln!(
            "robot-emulator: watchdog: no command for the watchdog time, the robot holds its pose"
        );
    }
}

fn main() {
    let args = Args::parse();
    let rig = match ManipulatorRig::load(&args) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("robot-emulator: {e}");
            std::process::exit(2);
        }
    };
    let mut ep = match RobotEndpoint::bind(
        args.bind,
        MANIPULATOR,
        1.0 / 1e-4,
        20_000.0,
        Duration::from_secs_f64(args.watchdog),
    ) {
        Ok(ep) => ep,
        Err(e) => {
            eprintln!("robot-emulator: {e}");
            std::process::exit(2);
        }
    };
    ep.busy_poll = args.busy_poll;
    ep.faults = Faults {
        loss: args.loss,
        duplicate: args.duplicate,
        reorder: args.reorder,
        delay: args.delay,
        jitter: args.jitter,
    };
    eprintln!(
        "robot-emulator: manipulator rig (substrate preset {}) on {}",
        args.substrate,
        ep.local_addr().map(|a| a.to_string()).unwrap_or_default()
    );
    let mut side = Side {
        rig,
        started: false,
        error: None,
    };
    loop {
        match ep.serve(&mut side, Instant::now() + Duration::from_millis(10)) {
            Ok(true) => {}
            Ok(false) => {
                eprintln!(
                    "robot-emulator: the master said bye; counters {:?}",
                    ep.counters
                );
                if args.once {
                    break;
                }
            }
            Err(e) => {
                eprintln!("robot-emulator: {e}");
                std::process::exit(1);
            }
        }
    }
    std::process::exit(if side.error.is_some() { 1 } else { 0 });
}
