//! Hardware adapter: the UDP robot protocol ([`protocol`], specified in
//! `PROTOCOL.md`), the two rigs' channel tables ([`rigs`]), the two ends of a
//! session over UDP ([`link`]: the master's exchange with echo checks, draining
//! and loss accounting; the robot's side with its watchdog and fault injection),
//! and the adapter FMU's model for either rig ([`adapter`]; the FMU crates in
//! `fmu/` and `fmu-aquarium/` export it). The robot emulator is in `emulator/`.

pub mod adapter;
pub mod link;
pub mod protocol;
pub mod rigs;
