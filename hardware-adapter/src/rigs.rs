//! The channels of the two rigs (docs/rigs-and-protocols.md), as a robot announces them in its
//! handshake: which values a command carries to the robot and a reply brings back,
//! in which slot, with which unit. The emulator serves them and the adapter FMU
//! checks a real robot's announcement against them.

use crate::protocol::Direction;

/// What the adapter outputs for a reply channel at a step whose reply was lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossPolicy {
    /// The last received value.
    Hold,
    /// The line through the last two received values, continued to the step's end
    /// (the first value of a session is held).
    Extrapolate,
    /// The last output times exp(-h / decay time): to zero, for forces (a force held
    /// stale feeds energy into the loop).
    Decay,
}

impl LossPolicy {
    pub const ALL: [LossPolicy; 3] = [LossPolicy::Hold, LossPolicy::Extrapolate, LossPolicy::Decay];

    /// Its number in the adapter FMU's `loss.<channel>` parameters.
    pub fn code(self) -> i32 {
        self as i32
    }

    pub fn from_code(code: i32) -> Option<LossPolicy> {
        Self::ALL.into_iter().find(|p| p.code() == code)
    }

    pub fn name(self) -> &'static str {
        match self {
            LossPolicy::Hold => "hold",
            LossPolicy::Extrapolate => "extrapolate",
            LossPolicy::Decay => "decay",
        }
    }
}

/// One channel: its name (as in the FMUs' variables), unit, direction and slot;
/// a reply channel also has the loss policy its adapter uses by default.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub direction: Direction,
    pub slot: u8,
    pub loss_policy: LossPolicy,
}

const fn command(name: &'static str, unit: &'static str, slot: u8) -> ChannelSpec {
    ChannelSpec {
        name,
        unit,
        direction: Direction::Command,
        slot,
        loss_policy: LossPolicy::Hold,
    }
}

/// A reply channel; forces and moments decay when a reply is lost, everything else
/// is extrapolated.
const fn reply(name: &'static str, unit: &'static str, slot: u8) -> ChannelSpec {
    let force = matches!(unit.as_bytes(), b"N" | b"N.m");
    ChannelSpec {
        name,
        unit,
        direction: Direction::Reply,
        slot,
        loss_policy: if force {
            LossPolicy::Decay
        } else {
            LossPolicy::Extrapolate
        },
    }
}

/// A rig: its name in the handshake and its channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rig {
    pub name: &'static str,
    pub channels: &'static [ChannelSpec],
}

/// The reverse-haptics rig: the model's foot-tip target pose and rates go to the
/// robot; the measured (filtered) wrench at the foot and the foot's measured pose
/// and rates come back, all in the interface frame.
pub const MANIPULATOR: Rig = Rig {
    name: "manipulator",
    channels: &[
        command("target.x", "m", 0),
        command("target.z", "m", 1),
        command("target.pitch", "rad", 2),
        command("target.vx", "m/s", 3),
        command("target.vz", "m/s", 4),
        command("target.pitch_rate", "rad/s", 5),
        reply("wrench.fx", "N", 0),
        reply("wrench.fz", "N", 1),
        reply("wrench.my", "N.m", 2),
        reply("ee.x", "m", 3),
        reply("ee.z", "m", 4),
        reply("ee.pitch", "rad", 5),
        reply("ee.vx", "m/s", 6),
        reply("ee.vz", "m/s", 7),
        reply("ee.pitch_rate", "rad/s", 8),
    ],
};

/// The swimming rig: the muscle's torque on the foot and the virtual body's velocity
/// (the sled's) go to the robot; the foot's angle, rate, normal force and
/// hydrodynamic moment come back. The names are the aquarium FMU's, so an experiment
/// swaps the virtual aquarium for the real one by changing the instance's FMU.
pub const AQUARIUM: Rig = Rig {
    name: "aquarium",
    channels: &[
        command("torque", "N.m", 0),
        command("body_velocity", "m/s", 1),
        reply("theta", "rad", 0),
        reply("rate", "rad/s", 1),
        reply("F_normal", "N", 2),
        reply("moment", "N.m", 3),
    ],
};

pub const RIGS: [Rig; 2] = [MANIPULATOR, AQUARIUM];

impl Rig {
    pub fn by_name(name: &str) -> Option<Rig> {
        RIGS.into_iter().find(|r| r.name == name)
    }

    /// The channels travelling `direction`, in slot order.
    pub fn channels(&self, direction: Direction) -> impl Iterator<Item = &ChannelSpec> {
        self.channels
            .iter()
            .filter(move |c| c.direction == direction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::SLOTS;

    #[test]
    fn slots_are_dense_unique_and_fit_a_frame() {
        for rig in RIGS {
            for d in [Direction::Command, Direction::Reply] {
                let slots: Vec<u8> = rig.channels(d).map(|c| c.slot).collect();
                assert_eq!(
                    slots,
                    (0..slots.len() as u8).collect::<Vec<_>>(),
                    "{} {d:?}",
                    rig.name
                );
                assert!(slots.len() <= SLOTS);
            }
            assert_eq!(Rig::by_name(rig.name), Some(rig));
        }
        assert_eq!(Rig::by_name("crane"), None);
    }

    #[test]
    fn forces_decay_and_kinematics_extrapolate_by_default() {
        let policy = |rig: Rig, name: &str| {
            rig.channels
                .iter()
                .find(|c| c.name == name)
                .unwrap()
                .loss_policy
        };
        assert_eq!(policy(MANIPULATOR, "wrench.fz"), LossPolicy::Decay);
        assert_eq!(policy(MANIPULATOR, "wrench.my"), LossPolicy::Decay);
        assert_eq!(policy(MANIPULATOR, "ee.x"), LossPolicy::Extrapolate);
        assert_eq!(policy(AQUARIUM, "F_normal"), LossPolicy::Decay);
        assert_eq!(policy(AQUARIUM, "theta"), LossPolicy::Extrapolate);
        for p in LossPolicy::ALL {
            assert_eq!(LossPolicy::from_code(p.code()), Some(p));
        }
        assert_eq!(LossPolicy::from_code(3), None);
    }
}
