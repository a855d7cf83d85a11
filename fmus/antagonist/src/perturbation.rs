//! Perturbation analysis: the response to loads applied through the external
//! torque input, measured inside the FMU so that `[metrics]` can read it.
//!
//! A load *onset* is a communication point at which the external torque differs
//! from its value over the previous step (from 0 at the start). At the first onset
//! the joint's angle is taken as its rest angle and the analytic stiffness there
//! is recorded. From then on:
//!
//! * deflection `q - rest_angle` (rad);
//! * measured stiffness `tau_ext / deflection` (N.m/rad) while a torque is applied
//!   (0 otherwise): at the end of a held torque step it is the static stiffness
//!   the joint shows;
//! * crossings: the number of times the deflection changes sign, counted with a
//!   hysteresis band (a change of side counts once the deflection is beyond
//!   `band` on the other side), so that an overdamped return, which only
//!   approaches 0, counts none and an oscillation counts two per period.

/// The running record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PerturbationRecord {
    /// Torque over the previous step (N.m).
    pub previous_torque: f64,
    /// Number of onsets so far.
    pub onsets: u32,
    /// Angle at the first onset (rad), once there was one.
    pub rest_angle: Option<f64>,
    /// Analytic stiffness at the first onset (N.m/rad).
    pub rest_stiffness: f64,
    /// Side of the rest angle the deflection was last seen beyond the band on:
    /// -1, 0 (not yet), +1.
    pub side: i8,
    /// Sign changes of the deflection.
    pub crossings: u32,
}

impl PerturbationRecord {
    /// Reads the torque applied over the step starting now, the angle `q` (rad) and
    /// the analytic stiffness `stiffness` (N.m/rad) now.
    pub fn observe_step_start(&mut self, torque: f64, q: f64, stiffness: f64) {
        if torque != self.previous_torque {
            self.onsets += 1;
            if self.rest_angle.is_none() {
                self.rest_angle = Some(q);
                self.rest_stiffness = stiffness;
            }
        }
        self.previous_torque = torque;
    }

    /// Reads the angle at a communication point; `band` (rad) is the hysteresis.
    pub fn observe_angle(&mut self, q: f64, band: f64) {
        let Some(rest) = self.rest_angle else { return };
        let d = q - rest;
        let side = if d > band {
            1
        } else if d < -band {
            -1
        } else {
            self.side
        };
        if side != self.side && self.side != 0 {
            self.crossings += 1;
        }
        self.side = side;
    }

    /// `q - rest_angle` (rad), 0 before the first onset.
    pub fn deflection(&self, q: f64) -> f64 {
        self.rest_angle.map_or(0.0, |r| q - r)
    }

    /// `torque / deflection` (N.m/rad) while a torque is applied after an onset,
    /// else 0.
    pub fn measured_stiffness(&self, torque: f64, q: f64) -> f64 {
        let d = self.deflection(q);
        if torque != 0.0 && d != 0.0 {
            torque / d
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn onsets_rest_angle_and_crossings() {
        let mut p = PerturbationRecord::default();
        p.observe_step_start(0.0, 0.01, 5.0);
        p.observe_angle(0.2, 1e-3);
        assert_eq!((p.onsets, p.rest_angle, p.deflection(0.3)), (0, None, 0.0));
        p.observe_step_start(0.5, 0.02, 4.0);
        assert_eq!(
            (p.onsets, p.rest_angle, p.rest_stiffness),
            (1, Some(0.02), 4.0)
        );
        assert!((p.measured_stiffness(0.5, 0.12) - 5.0).abs() < 1e-12);
        // Deflected, released, back within the band from above: no crossing.
        for q in [0.1, 0.12, 0.05, 0.0205, 0.0199] {
            p.observe_angle(q, 1e-3);
        }
        p.observe_step_start(0.0, 0.0199, 4.0);
        assert_eq!((p.onsets, p.crossings, p.rest_angle), (2, 0, Some(0.02)));
        assert_eq!(p.measured_stiffness(0.0, 0.0199), 0.0);
        // An oscillation: below, above, below.
        for q in [0.01, 0.03, 0.0, 0.02] {
            p.observe_angle(q, 1e-3);
        }
        assert_eq!(p.crossings, 3);
    }
}
