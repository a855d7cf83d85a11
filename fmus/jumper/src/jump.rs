//! Jump analysis (docs/rigs-and-protocols.md): contact and take-off detection from the wrench the
//! jumper feels at its foot, and the metrics a jump is judged by: peak ground
//! reaction force, take-off time, jump height (ballistic apex of the centre of mass
//! above its start) and the muscle work done up to take-off.
//!
//! The jumper sees only its input wrench, so the analysis works the same whatever
//! is on the other side: a virtual substrate, the simulated robot and its force
//! sensor, or the real robot through the hardware adapter (where the sensed force is
//! noisy, hence a threshold rather than a test for zero).
//!
//! Contact is `|F| > threshold` at a communication point (the wrench is held over
//! the step that follows). A *take-off* is a change from contact to no contact while
//! the centre of mass moves up; it is recorded with the state at that point. When
//! the foot lands again and leaves again, the later take-off replaces the earlier
//! one (a bounce is not the jump), and `takeoffs` counts them all; the first one is
//! kept too, since a robot in the loop can touch the foot again after it has left
//! (its foot lags behind and is still pressed into the substrate).

/// What the analysis reads at one communication point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// s
    pub time: f64,
    /// External force on the foot (N), world frame.
    pub fx: f64,
    pub fz: f64,
    /// Whole-body centre of mass height (m) and vertical velocity (m/s).
    pub com_z: f64,
    pub com_vz: f64,
    /// Cumulative work of the hip, knee and ankle extensors (J).
    pub work: [f64; 3],
}

/// The state of the take-off at the last take-off.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TakeOff {
    /// s
    pub time: f64,
    /// m
    pub com_z: f64,
    /// m/s, positive.
    pub com_vz: f64,
    /// J, per extensor.
    pub work: [f64; 3],
}

impl TakeOff {
    /// Ballistic apex of the centre of mass after this take-off (m).
    pub fn apex(&self, gravity: f64) -> f64 {
        ballistic_apex(self.com_z, self.com_vz, gravity)
    }
}

/// `z + max(vz, 0)^2 / (2 g)`: where a point thrown up from `z` at `vz` turns (m).
pub fn ballistic_apex(z: f64, vz: f64, gravity: f64) -> f64 {
    z + vz.max(0.0).powi(2) / (2.0 * gravity.max(f64::MIN_POSITIVE))
}

/// The running record of a jump.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JumpRecord {
    /// Whether the foot was in contact at the last sample.
    pub in_contact: bool,
    /// Number of take-offs so far.
    pub takeoffs: u32,
    /// The last take-off, if any.
    pub last: Option<TakeOff>,
    /// The first take-off, if any.
    pub first: Option<TakeOff>,
    /// Largest vertical force on the foot so far (N).
    pub peak_fz: f64,
}

impl JumpRecord {
    /// Reads one communication point. `threshold` (N) is the force magnitude above
    /// which the foot counts as touching.
    pub fn observe(&mut self, s: &Sample, threshold: f64) {
        self.peak_fz = self.peak_fz.max(s.fz);
        let contact = s.fx.hypot(s.fz) > threshold;
        if self.in_contact && !contact && s.com_vz > 0.0 {
            self.takeoffs += 1;
            self.last = Some(TakeOff {
                time: s.time,
                com_z: s.com_z,
                com_vz: s.com_vz,
                work: s.work,
            });
            self.first = self.first.or(self.last);
        }
        self.in_contact = contact;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time: f64, fz: f64, com_vz: f64) -> Sample {
        Sample {
            time,
            fx: 0.0,
            fz,
            com_z: 0.05 + time,
            com_vz,
            work: [time, 2.0 * time, 3.0 * time],
        }
    }

    #[test]
    fn a_take_off_is_the_loss_of_contact_while_rising_and_the_last_one_counts() {
        let mut r = JumpRecord::default();
        // Resting, not yet touching; then falling onto the ground: no take-off.
        r.observe(&sample(0.0, 0.0, 0.0), 0.1);
        r.observe(&sample(0.01, 0.05, -0.1), 0.1);
        r.observe(&sample(0.02, 3.0, -0.2), 0.1);
        assert!(r.in_contact && r.last.is_none());
        // A rebound with the body still sinking is not a take-off.
        r.observe(&sample(0.03, 0.0, -0.05), 0.1);
        assert_eq!(r.takeoffs, 0);
        r.observe(&sample(0.04, 12.0, 0.5), 0.1);
        r.observe(&sample(0.05, 0.09, 1.0), 0.1);
        assert_eq!(r.takeoffs, 1);
        let first = r.last.unwrap();
        assert_eq!((first.time, first.com_vz), (0.05, 1.0));
        assert_eq!(first.work, [0.05, 0.1, 0.15000000000000002]);
        // Landing and leaving again: the later take-off is the jump.
        r.observe(&sample(0.06, 2.0, 0.2), 0.1);
        r.observe(&sample(0.07, 0.0, 0.8), 0.1);
        assert_eq!(r.takeoffs, 2);
        assert_eq!(r.last.unwrap().time, 0.07);
        assert_eq!(r.first, Some(first));
        assert_eq!(r.peak_fz, 12.0);
        assert!((r.last.unwrap().apex(9.81) - (0.12 + 0.64 / 19.62)).abs() < 1e-15);
    }

    #[test]
    fn a_tangential_force_alone_is_contact() {
        let mut r = JumpRecord::default();
        r.observe(
            &Sample {
                fx: 0.5,
                ..sample(0.0, 0.0, 0.0)
            },
            0.1,
        );
        assert!(r.in_contact);
        assert_eq!(ballistic_apex(1.0, -3.0, 9.81), 1.0);
    }
}
