//! The three extensors, one per joint (fmus/jumper/README.md): each wraps a cylinder of
//! radius `r0` at its joint (constant moment arm), so it shortens by `r0` per radian
//! of extension (the folding angle decreasing).
//!
//! * shortening velocity `v = -r0 dq/dt / l0` (l0/s, positive = shortening);
//! * force `f = a FV1(v) fmax >= 0` (N), activation `a` by A1 from the input `u`;
//! * generalized force on the joint angle `-f r0` (N.m): it extends the joint;
//! * mechanical power `f v l0 = -f r0 dq/dt` (W), positive when shortening.

use muscle::{Hill, StateDependent};

/// One extensor's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extensor {
    /// Maximum isometric force (N).
    pub fmax: f64,
    /// FV1 (maximum shortening velocity in l0/s, Hill constant h).
    pub fv: Hill,
    /// Resting length `l0` (m), the unit of the shortening velocity.
    pub l0: f64,
    /// Radius of the wrapping cylinder = constant moment arm (m).
    pub r0: f64,
}

/// Names used in variable names, in joint order.
pub const NAMES: [&str; 3] = ["hip", "knee", "ankle"];

impl Extensor {
    /// The table of fmus/jumper/README.md: hip, knee, ankle.
    pub fn defaults() -> [Extensor; 3] {
        let fv = Hill {
            vmax: 15.0,
            h: 0.37,
        };
        [
            Extensor {
                fmax: 80.0,
                fv,
                l0: 0.060,
                r0: 0.008,
            },
            Extensor {
                fmax: 50.0,
                fv,
                l0: 0.060,
                r0: 0.008,
            },
            Extensor {
                fmax: 75.0,
                fv,
                l0: 0.040,
                r0: 0.015,
            },
        ]
    }

    /// Shortening velocity (l0/s) at joint rate `q_rate` (rad/s).
    pub fn shortening_velocity(&self, q_rate: f64) -> f64 {
        -self.r0 * q_rate / self.l0
    }

    /// Force (N) at activation `a` (clamped to [0, 1]) and joint rate `q_rate`.
    pub fn force(&self, a: f64, q_rate: f64) -> f64 {
        (a.clamp(0.0, 1.0) * self.fv.gain(self.shortening_velocity(q_rate)) * self.fmax).max(0.0)
    }

    /// Generalized force on the joint's folding angle (N.m) of a force `f` (N).
    pub fn joint_torque(&self, f: f64) -> f64 {
        -f * self.r0
    }

    /// Mechanical power (W) of force `f` at joint rate `q_rate`: `f v l0`.
    pub fn power(&self, f: f64, q_rate: f64) -> f64 {
        f * self.shortening_velocity(q_rate) * self.l0
    }
}

/// Activation rate `da/dt` (1/s) of A1.
pub fn activation_rate(a1: &StateDependent, u: f64, a: f64) -> f64 {
    a1.derivative(u, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_torque_and_power_signs() {
        let [hip, knee, ankle] = Extensor::defaults();
        // Isometric, full activation: fmax; the torque extends (decreases q).
        assert_eq!(knee.force(1.0, 0.0), 50.0);
        assert!(knee.joint_torque(knee.force(1.0, 0.0)) < 0.0);
        assert!((ankle.joint_torque(75.0) + 1.125).abs() < 1e-15);
        // Extending at 10 rad/s: shortening at 10 r0/l0 = 1.333 l0/s.
        let v = hip.shortening_velocity(-10.0);
        assert!((v - 10.0 * 0.008 / 0.060).abs() < 1e-14);
        let f = hip.force(0.5, -10.0);
        assert!((f - 0.5 * hip.fv.gain(v) * 80.0).abs() < 1e-12);
        assert!(f < 40.0 && hip.power(f, -10.0) > 0.0);
        // Power = torque * rate: the work the muscle does on the joint.
        assert!((hip.power(f, -10.0) - hip.joint_torque(f) * -10.0).abs() < 1e-12);
        // Faster than vmax: no force; lengthening: more than fmax; a clamped.
        assert_eq!(knee.force(1.0, -200.0), 0.0);
        assert!(knee.force(1.0, 20.0) > 50.0);
        assert_eq!(knee.force(2.0, 0.0), 50.0);
        assert_eq!(knee.force(-0.1, 0.0), 0.0);
    }
}
