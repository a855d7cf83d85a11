//! Reaching analysis: the score of the control-signal optimisation (reach a target
//! angle and stop there).
//!
//! At every communication point the joint is *in band* when `|q - target| <=
//! tolerance`. The entry time is the first point of the current uninterrupted stay
//! in band. The movement has *settled* when it is in band and `|q'| <=
//! rate_tolerance`; its settle time is then the entry time, else the penalty. Read
//! at the end of a run (`final(...)`), the settle time is the time from which the
//! joint stayed within the band up to the end and has stopped there: the fitness
//! of the run (lower is better; the penalty marks a failure).
//!
//! The band is checked at communication points only; with the studies' 1 ms steps
//! a joint cannot leave and come back in between unnoticed at the speeds that
//! matter (it would need 35 rad/s to cross a 2 deg band twice within a step).

/// The criteria.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachCriteria {
    /// Target angle (rad). Default 45 deg.
    pub target: f64,
    /// Half-width of the band (rad). Default 2 deg.
    pub tolerance: f64,
    /// Largest rate that counts as stopped (rad/s). Default 2 deg/s.
    pub rate_tolerance: f64,
    /// Settle time reported while not settled (s). Default 10 s.
    pub penalty: f64,
    /// Half-width of the joint range (rad). Default 80 deg.
    pub range: f64,
}

impl Default for ReachCriteria {
    fn default() -> Self {
        let deg = crate::muscles::DEG;
        ReachCriteria {
            target: 45.0 * deg,
            tolerance: 2.0 * deg,
            rate_tolerance: 2.0 * deg,
            penalty: 10.0,
            range: crate::muscles::DEFAULT_HALF_RANGE,
        }
    }
}

/// The running record: the entry time into the band, if in band.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReachRecord {
    pub entry_time: Option<f64>,
    /// Whether the joint has been outside the range.
    pub left_range: bool,
}

/// What a communication point shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachStatus {
    pub settled: bool,
    /// Entry time if settled, else the penalty (s).
    pub settle_time: f64,
}

impl ReachRecord {
    /// Reads the state at one communication point.
    pub fn observe(&mut self, c: &ReachCriteria, time: f64, q: f64, qd: f64) -> ReachStatus {
        self.left_range |= q.abs() > c.range;
        let in_band = (q - c.target).abs() <= c.tolerance;
        if !in_band {
            self.entry_time = None;
        } else if self.entry_time.is_none() {
            self.entry_time = Some(time);
        }
        match self.entry_time {
            Some(t) if qd.abs() <= c.rate_tolerance && !self.left_range => ReachStatus {
                settled: true,
                settle_time: t,
            },
            _ => ReachStatus {
                settled: false,
                settle_time: c.penalty,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settle_time_is_the_entry_into_the_last_stay_in_band_once_stopped() {
        let c = ReachCriteria::default();
        let mut r = ReachRecord::default();
        let t = c.target;
        assert!(!r.observe(&c, 0.0, 0.0, 0.0).settled);
        // Through the band fast: in band but not stopped.
        let s = r.observe(&c, 0.1, t, 2.0);
        assert!(!s.settled && s.settle_time == 10.0);
        // Overshoot out of the band, then back in and stopping.
        r.observe(&c, 0.2, t + 3.0 * c.tolerance, 0.0);
        assert_eq!(r.entry_time, None);
        r.observe(&c, 0.3, t + 0.5 * c.tolerance, -0.5);
        let s = r.observe(&c, 0.4, t + 0.1 * c.tolerance, 0.001);
        assert!(s.settled);
        assert_eq!(s.settle_time, 0.3);
        // Once out of the joint range, never settled.
        r.observe(&c, 0.5, -1.5, 0.0);
        let s = r.observe(&c, 0.6, t, 0.0);
        assert!(r.left_range && !s.settled && s.settle_time == 10.0);
    }
}
