//! End stops of the joint range: stiff unilateral spring-dampers (the law of the
//! jumper's joint limits, `fmus/jumper/src/limits.rs`).
//!
//! Past a stop by `e > 0` (rad), moving deeper at `de/dt`, the joint feels
//! `k max(0, e + t_d de/dt)` (N.m) pushing it back, never pulling: a Kelvin-Voigt
//! element with stiffness `k` and damping `k t_d` that lets go once it would pull.
//! It stores `k e^2 / 2` and dissipates energy on every impact (the damper); its
//! work on the joint is integrated with the state ([`crate::hinge::State`]) and
//! enters the energy balance like the external torque's.
//!
//! Defaults: the stops at the joint range, `-80 .. +80 deg` (where the default
//! muscle lengths reach 0.6 and 1.1 l0; the elbow's passive range is about
//! 160 deg); `k = 2000 N.m/rad`, `t_d = 4 ms` (damping 8 N.m.s/rad). Statically the
//! muscle that pushes into a stop is the short one (0.6 l0, FL2 = 0.36): at full
//! activation `r F0 0.36` = 7.7 N.m, which sinks the joint 0.0039 rad = 0.22 deg
//! into the stop. An impact at 10 rad/s goes 3.5 deg deep (the FMU tests measure
//! it). The contact frequency `sqrt(k/I)` = 175 rad/s with the default inertia
//! (period 36 ms: the 0.1 ms internal step resolves it, `omega dt` = 0.018, 0.044
//! at the optimisation's 0.25 ms), its damping ratio `t_d sqrt(k/I) / 2` = 0.35. The
//! damper engages with a force jump at contact, which RK4 integrates to first
//! order over that step: the energy balance closes to about 1e-5 J per impact
//! instead of 1e-9 J.

/// The stops and their law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stops {
    /// Lower stop (rad, extension). Default -80 deg.
    pub min: f64,
    /// Upper stop (rad, flexion). Default +80 deg.
    pub max: f64,
    /// Stiffness `k` (N.m/rad); 0 removes the stops. Default 2000.
    pub stiffness: f64,
    /// Damping time `t_d` (s): damping = `k t_d`. Default 4 ms.
    pub damping_time: f64,
}

impl Default for Stops {
    fn default() -> Self {
        Stops {
            min: -crate::muscles::DEFAULT_HALF_RANGE,
            max: crate::muscles::DEFAULT_HALF_RANGE,
            stiffness: 2000.0,
            damping_time: 4e-3,
        }
    }
}

impl Stops {
    /// Torque (N.m) on the joint at angle `q` (rad) and rate `qd` (rad/s): positive
    /// below `min`, negative above `max`, 0 inside.
    pub fn torque(&self, q: f64, qd: f64) -> f64 {
        if q < self.min {
            let (e, de) = (self.min - q, -qd);
            self.stiffness * (e + self.damping_time * de).max(0.0)
        } else if q > self.max {
            let (e, de) = (q - self.max, qd);
            -self.stiffness * (e + self.damping_time * de).max(0.0)
        } else {
            0.0
        }
    }

    /// Elastic energy stored in the stop (J).
    pub fn energy(&self, q: f64) -> f64 {
        let e = (self.min - q).max(q - self.max).max(0.0);
        0.5 * self.stiffness * e * e
    }

    /// Static stiffness `-d torque/dq` (N.m/rad): `k` beyond a stop, else 0.
    pub fn static_stiffness(&self, q: f64) -> f64 {
        if q < self.min || q > self.max {
            self.stiffness
        } else {
            0.0
        }
    }

    /// Whether `q` is beyond a stop.
    pub fn engaged(&self, q: f64) -> bool {
        q < self.min || q > self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unilateral_pushes_back_never_pulls() {
        let s = Stops::default();
        assert_eq!(s.torque(1.0, 5.0), 0.0);
        assert!((s.torque(s.min - 0.01, 0.0) - 20.0).abs() < 1e-9);
        assert!((s.torque(s.max + 0.01, 1.0) + 2000.0 * (0.01 + 4e-3)).abs() < 1e-9);
        // Leaving fast: the damper would pull, so the stop lets go.
        assert_eq!(s.torque(s.min - 0.001, 50.0), 0.0);
        assert!((s.energy(s.max + 0.01) - 0.1).abs() < 1e-12);
        assert_eq!(s.energy(0.3), 0.0);
        assert_eq!(s.static_stiffness(s.max + 1e-6), 2000.0);
    }
}
