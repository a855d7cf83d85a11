//! Hardware adapter: the FMU that stands in for the real robot, the UDP protocol and
//! the robot emulator (the hardware-adapter issue). So far: the protocol's frames
//! ([`protocol`], specified in `PROTOCOL.md`), the two rigs' channel tables
//! ([`rigs`]), and the two ends of a session over UDP ([`link`]: the master's
//! exchange with echo checks, draining and loss accounting; the robot's side with
//! its watchdog and fault injection); the adapter FMU, the emulator and real-time
//! execution are to come.

pub mod link;
pub mod protocol;
pub mod rigs;
