//! Joint limits as stiff unilateral spring-dampers (fmus/jumper/README.md).
//!
//! Past a limit by `e > 0` (rad), moving deeper at `de/dt`, the joint feels
//! `k max(0, e + t_d de/dt)` (N.m) pushing it back, never pulling: a Kelvin-Voigt
//! element with stiffness `k` and damping `k t_d` that lets go once it would pull.
//! It dissipates energy on every impact (the damper), and stores `k e^2 / 2`.
//!
//! Defaults: `k = 1000 N.m/rad`, `t_d = 1e-4 s` (damping 0.1 N.m.s/rad).
//! Statically, the largest isometric extensor torque (ankle: 75 N x 0.015 m =
//! 1.125 N.m; about twice that while the muscle is stretched, FV1's plateau 2.02)
//! sinks a joint 1.125/1000 rad = 0.064 deg (0.13 deg at the plateau), well under
//! 1 deg. Dynamically, a joint driven into its limit by its muscle at full force
//! overshoots further: the FMU tests measure it (the README gives the numbers). The contact frequency `sqrt(k/I)` at the foot (I about 1.3e-5 kg.m2) is
//! about 9 krad/s: the 10 us RK4 step resolves it (`omega dt` = 0.09).

/// The admissible range of one joint's folding angle (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

/// Stiffness and damping shared by every limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitLaw {
    /// Stiffness `k` (N.m/rad). Default 1000.
    pub stiffness: f64,
    /// Damping time `t_d` (s): damping = `k t_d`. Default 1e-4 s.
    pub damping_time: f64,
}

impl Default for LimitLaw {
    fn default() -> Self {
        LimitLaw {
            stiffness: 1000.0,
            damping_time: 1e-4,
        }
    }
}

/// Default ranges: hip 0..60 deg, knee 0..135 deg, ankle 0..135 deg.
pub fn default_ranges() -> [Range; 3] {
    let deg = std::f64::consts::PI / 180.0;
    [
        Range {
            min: 0.0,
            max: 60.0 * deg,
        },
        Range {
            min: 0.0,
            max: 135.0 * deg,
        },
        Range {
            min: 0.0,
            max: 135.0 * deg,
        },
    ]
}

impl LimitLaw {
    /// Generalized force (N.m) on a joint at angle `q` (rad) and rate `q_rate`
    /// (rad/s): positive below `min`, negative above `max`, 0 inside.
    pub fn torque(&self, range: &Range, q: f64, q_rate: f64) -> f64 {
        if q < range.min {
            let (e, de) = (range.min - q, -q_rate);
            self.stiffness * (e + self.damping_time * de).max(0.0)
        } else if q > range.max {
            let (e, de) = (q - range.max, q_rate);
            -self.stiffness * (e + self.damping_time * de).max(0.0)
        } else {
            0.0
        }
    }

    /// Elastic energy stored in the limit (J).
    pub fn energy(&self, range: &Range, q: f64) -> f64 {
        let e = (range.min - q).max(q - range.max).max(0.0);
        0.5 * self.stiffness * e * e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unilateral_pushes_back_never_pulls() {
        let law = LimitLaw::default();
        let r = default_ranges()[1];
        assert_eq!(law.torque(&r, 1.0, 5.0), 0.0);
        assert!((law.torque(&r, -0.01, 0.0) - 10.0).abs() < 1e-12);
        assert!(law.torque(&r, r.max + 0.01, 0.0) < 0.0);
        // Leaving fast: the damper would pull, so the limit lets go.
        assert_eq!(law.torque(&r, -0.001, 50.0), 0.0);
        assert!((law.energy(&r, -0.01) - 0.05).abs() < 1e-15);
    }
}
