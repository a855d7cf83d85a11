//! `robot-emulator`: the command line of the emulator in `lib.rs`.

use clap::Parser;

fn main() {
    let args = robot_emulator::Args::parse();
    let never = std::sync::atomic::AtomicBool::new(false);
    std::process::exit(robot_emulator::run(&args, &never, |_| {}));
}
