//! Reaching analysis: the score of the control-signal optimisation (reach a target
//! angle and stop there).
//!
//! At every communication point the joint is *in band* when `|q - target| <=
//! tolerance` and *slow* when `|q'| <= rate_tolerance`. The settle time is the
//! first communication point after the last one at which either criterion was
//! violated: from then on the joint has stayed in band *and* slow. While the
//! current point violates either, the settle time is the penalty. Read at the end
//! of a run (`final(...)`), it is the time from which the joint stayed within the
//! band and stopped up to the end: the fitness of the run (lower is better; the
//! penalty marks a failure). A run that ever left the joint range fails.
//!
//! The criteria are checked at communication points only; with the studies' 1 ms
//! steps a joint cannot leave and come back in between unnoticed at the speeds
//! that matter (it would need 35 rad/s to cross a 2 deg band twice within a step,
//! and 2 deg/s of rate can only be exceeded for part of a step by an acceleration
//! a held posture does not have).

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

/// The running record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReachRecord {
    /// First communication point after the last violation of the band or the rate
    /// criterion, while neither is violated now.
    pub settled_since: Option<f64>,
    /// Whether the joint has been outside the range.
    pub left_range: bool,
}

/// What a communication point shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachStatus {
    /// In band, slow, and never out of the range.
    pub settled: bool,
    /// In band (whatever the rate).
    pub in_band: bool,
    /// `settled_since` if settled, else the penalty (s).
    pub settle_time: f64,
}

impl ReachRecord {
    /// Reads the state at one communication point.
    pub fn observe(&mut self, c: &ReachCriteria, time: f64, q: f64, qd: f64) -> ReachStatus {
        self.left_range |= q.abs() > c.range;
        let in_band = (q - c.target).abs() <= c.tolerance;
        let ok = in_band && qd.abs() <= c.rate_tolerance && !self.left_range;
        if !ok {
            self.settled_since = None;
        } else if self.settled_since.is_none() {
            self.settled_since = Some(time);
        }
        ReachStatus {
            settled: ok,
            in_band,
            settle_time: self.settled_since.unwrap_or(c.penalty),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settle_time_is_the_first_point_after_the_last_violation_of_band_or_rate() {
        let c = ReachCriteria::default();
        let mut r = ReachRecord::default();
        let t = c.target;
        assert!(!r.observe(&c, 0.0, 0.0, 0.0).settled);
        // Through the band fast: in band but not stopped.
        let s = r.observe(&c, 0.1, t, 2.0);
        assert!(s.in_band && !s.settled && s.settle_time == 10.0);
        // Back in band and slow: settled from here.
        let s = r.observe(&c, 0.2, t + 0.5 * c.tolerance, 0.01);
        assert!(s.settled && s.settle_time == 0.2);
        // Still in band but moving faster than the rate tolerance: the entry into
        // the band does not count, the clock restarts once it is slow again.
        let s = r.observe(&c, 0.3, t, 0.5);
        assert!(s.in_band && !s.settled && s.settle_time == 10.0);
        r.observe(&c, 0.4, t + 0.1 * c.tolerance, 0.001);
        let s = r.observe(&c, 0.5, t, 0.0);
        assert!(s.settled);
        assert_eq!(s.settle_time, 0.4);
        // Overshoot out of the band resets it too.
        r.observe(&c, 0.6, t + 3.0 * c.tolerance, 0.0);
        assert_eq!(r.settled_since, None);
        // Once out of the joint range, never settled.
        r.observe(&c, 0.7, -1.5, 0.0);
        let s = r.observe(&c, 0.8, t, 0.0);
        assert!(r.left_range && !s.settled && s.settle_time == 10.0);
    }
}
