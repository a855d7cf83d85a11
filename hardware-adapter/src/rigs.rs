//! The channels of the two rigs (MODELS.md §8), as a robot announces them in its
//! handshake: which values a command carries to the robot and a reply brings back,
//! in which slot, with which unit. The emulator serves them and the adapter FMU
//! checks a real robot's announcement against them.

use crate::protocol::Direction;

/// One channel: its name (as in the FMUs' variables), unit, direction and slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub direction: Direction,
    pub slot: u8,
}

const fn command(name: &'static str, unit: &'static str, slot: u8) -> ChannelSpec {
    ChannelSpec {
        name,
        unit,
        direction: Direction::Command,
        slot,
    }
}

const fn reply(name: &'static str, unit: &'static str, slot: u8) -> ChannelSpec {
    ChannelSpec {
        name,
        unit,
        direction: Direction::Reply,
        slot,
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
/// hydrodynamic moment come back.
pub const AQUARIUM: Rig = Rig {
    name: "aquarium",
    channels: &[
        command("foot.torque", "N.m", 0),
        command("body.velocity", "m/s", 1),
        reply("foot.angle", "rad", 0),
        reply("foot.rate", "rad/s", 1),
        reply("foot.normal_force", "N", 2),
        reply("foot.moment", "N.m", 3),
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
}
