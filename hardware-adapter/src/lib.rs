//! Hardware adapter: the FMU that stands in for the real robot, the UDP protocol and
//! the robot emulator (the hardware-adapter issue). So far: the protocol's frames
//! ([`protocol`], specified in `PROTOCOL.md`) and the two rigs' channel tables
//! ([`rigs`]); the adapter FMU, the emulator and real-time execution are to come.

pub mod protocol;
pub mod rigs;
