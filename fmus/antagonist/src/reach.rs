//! Reaching analysis: the score of the control-signal optimisation (reach a target
//! angle and stop there).
//!
//! At every communication point the joint is *in band* when `|q - target| <=
//! tolerance` and *slow* when `|q'| <= rate_tolerance`. Two criteria of success,
//! both failed by a run that ever left the joint range (`|q| > range`):
//!
//! * *reached*, the antagonist-pair paper's criterion: the joint reaches the target
//!   and stops there at any point of the run. Stops: it stays in band and slow
//!   without a break for at least `dwell` (default 50 ms, between the first and the
//!   last communication point of the stretch). The record latches: what the joint
//!   does afterwards does not undo it. `reach_time` is the start of the first such
//!   stop, else the penalty. The dwell is what tells a stop from a turning point:
//!   a joint reversing with angular acceleration `alpha` is slower than the rate
//!   tolerance for `2 rate_tolerance / alpha` only, so a reversal passes only if
//!   `alpha <= 2 rate_tolerance / dwell` (1.4 rad/s2 with the defaults: at rest for
//!   any practical purpose). `dwell = 0` counts an instant, the turning points
//!   included (see `rest_time`).
//! * *settled*, stricter: in band and slow from `settle_time` to the end of the run.
//!   The settle time is the first communication point after the last one at which
//!   either criterion was violated: from then on the joint has stayed in band *and*
//!   slow. While the current point violates either, it is the penalty. Read at the
//!   end of a run (`final(...)`), it is the time from which the joint stayed within
//!   the band and stopped up to the end: the fitness of the run (lower is better;
//!   the penalty marks a failure).
//!
//! Two more readings: `longest_stop`, the longest stretch so far in band and slow
//! (the dwell criterion for any dwell: reached iff `longest_stop >= dwell`), and
//! `rest_time`, the first instant at which the joint was in band and at rest even
//! for an instant: slow at a communication point, or with its rate changing sign
//! between two communication points that are both in band (a turning point, at the
//! zero of the rate interpolated linearly; a sampled rate tolerance alone would
//! catch a fast reversal or not depending on where the points fall).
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
    /// How long the joint must stay in band and slow to count as stopped, for
    /// *reached* (s). Default 50 ms.
    pub dwell: f64,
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
            dwell: 0.05,
        }
    }
}

/// Slack on the dwell, for communication times that are sums of steps (s).
const DWELL_SLACK: f64 = 1e-9;

/// The running record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReachRecord {
    /// First communication point after the last violation of the band or the rate
    /// criterion, while neither is violated now.
    pub settled_since: Option<f64>,
    /// Whether the joint has been outside the range.
    pub left_range: bool,
    /// Start of the first stop that lasted the dwell (latched), if any.
    pub reached_at: Option<f64>,
    /// First instant in band and at rest, turning points included (latched), if any.
    pub rest_at: Option<f64>,
    /// Longest stretch in band and slow so far (s).
    pub longest_stop: f64,
}

/// The joint at one communication point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub time: f64,
    /// Angle (rad).
    pub q: f64,
    /// Rate (rad/s).
    pub qd: f64,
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
    /// The joint has stopped in band for the dwell at some point so far.
    pub reached: bool,
    /// `reached_at` if reached, else the penalty (s).
    pub reach_time: f64,
    /// `rest_at` if any, else the penalty (s).
    pub rest_time: f64,
}

impl ReachRecord {
    /// Reads the state at one communication point, `now`; `before` is the previous
    /// communication point (none at the start).
    pub fn observe(
        &mut self,
        c: &ReachCriteria,
        now: Sample,
        before: Option<Sample>,
    ) -> ReachStatus {
        let Sample { time, q, qd } = now;
        self.left_range |= q.abs() > c.range;
        let band = |q: f64| (q - c.target).abs() <= c.tolerance;
        let in_band = band(q);
        let ok = in_band && qd.abs() <= c.rate_tolerance && !self.left_range;
        if !ok {
            self.settled_since = None;
        } else if self.settled_since.is_none() {
            self.settled_since = Some(time);
        }
        // At rest here: a rate through 0 since the previous point, both in band (the
        // turning point, at the zero of the rate interpolated linearly), or slow now.
        let turning = before
            .filter(|b| in_band && !self.left_range && band(b.q) && b.qd * qd < 0.0)
            .map(|b| b.time + (time - b.time) * b.qd / (b.qd - qd));
        let rest = turning.or(ok.then_some(time));
        self.rest_at = self.rest_at.or(rest);
        if let Some(since) = self.settled_since {
            self.longest_stop = self.longest_stop.max(time - since);
        }
        if self.reached_at.is_none() {
            self.reached_at = if c.dwell <= 0.0 {
                rest
            } else {
                self.settled_since
                    .filter(|since| time - since >= c.dwell - DWELL_SLACK)
            };
        }
        ReachStatus {
            settled: ok,
            in_band,
            settle_time: self.settled_since.unwrap_or(c.penalty),
            reached: self.reached_at.is_some(),
            reach_time: self.reached_at.unwrap_or(c.penalty),
            rest_time: self.rest_at.unwrap_or(c.penalty),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(time: f64, q: f64, qd: f64) -> Sample {
        Sample { time, q, qd }
    }

    #[test]
    fn settle_time_is_the_first_point_after_the_last_violation_of_band_or_rate() {
        let c = ReachCriteria::default();
        let mut r = ReachRecord::default();
        let t = c.target;
        assert!(!r.observe(&c, at(0.0, 0.0, 0.0), None).settled);
        // Through the band fast: in band but not stopped.
        let s = r.observe(&c, at(0.1, t, 2.0), None);
        assert!(s.in_band && !s.settled && s.settle_time == 10.0);
        // Back in band and slow: settled from here.
        let s = r.observe(&c, at(0.2, t + 0.5 * c.tolerance, 0.01), None);
        assert!(s.settled && s.settle_time == 0.2);
        // Still in band but moving faster than the rate tolerance: the entry into
        // the band does not count, the clock restarts once it is slow again.
        let s = r.observe(&c, at(0.3, t, 0.5), None);
        assert!(s.in_band && !s.settled && s.settle_time == 10.0);
        r.observe(&c, at(0.4, t + 0.1 * c.tolerance, 0.001), None);
        let s = r.observe(&c, at(0.5, t, 0.0), None);
        assert!(s.settled);
        assert_eq!(s.settle_time, 0.4);
        // Overshoot out of the band resets it too.
        r.observe(&c, at(0.6, t + 3.0 * c.tolerance, 0.0), None);
        assert_eq!(r.settled_since, None);
        // Once out of the joint range, never settled.
        r.observe(&c, at(0.7, -1.5, 0.0), None);
        let s = r.observe(&c, at(0.8, t, 0.0), None);
        assert!(r.left_range && !s.settled && s.settle_time == 10.0);
    }

    const DT: f64 = 1e-3;

    /// Observes `q(t)`, `q'(t)` at `t = k DT` from `start` to `end`; the record and
    /// the last status.
    fn run(
        c: &ReachCriteria,
        (start, end): (f64, f64),
        x: impl Fn(f64) -> (f64, f64),
    ) -> (ReachRecord, ReachStatus) {
        let mut r = ReachRecord::default();
        let (k0, n) = ((start / DT).round() as usize, (end / DT).round() as usize);
        let (mut before, mut last) = (None, None);
        for k in k0..=n {
            let time = k as f64 * DT;
            let (q, qd) = x(time);
            last = Some(r.observe(c, at(time, q, qd), before));
            before = Some(at(time, q, qd));
        }
        (r, last.unwrap())
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn an_exponential_approach_stops_where_band_and_rate_both_hold() {
        // q = T - A exp(-t/tau) from 0 (A = T), then from t_d on a drift at 10 times
        // the rate tolerance. In band from tau ln(A/tol), slow from
        // tau ln(A/(tau rate_tol)): stopped from the first sample after the later of
        // the two to the last sample before t_d.
        let c = ReachCriteria::default();
        let (tau, a) = (0.1, c.target);
        let t_band = tau * (a / c.tolerance).ln();
        let t_slow = tau * (a / (tau * c.rate_tolerance)).ln();
        assert!(t_slow > t_band);
        let first = (t_slow / DT).ceil() * DT;
        assert!(close(first, 0.542), "{first}");
        let traj = |t_d: f64| {
            move |t: f64| {
                let q = |t: f64| c.target - a * (-t / tau).exp();
                if t < t_d {
                    (q(t), a / tau * (-t / tau).exp())
                } else {
                    let w = 10.0 * c.rate_tolerance;
                    (q(t_d) + w * (t - t_d), w)
                }
            }
        };
        // Never drifts: reached and settled, from the same instant, stopped to the end.
        let (r, s) = run(&c, (0.0, 2.0), traj(f64::INFINITY));
        assert!(s.reached && s.settled);
        assert!(close(s.reach_time, first) && close(s.settle_time, first));
        assert!(close(s.rest_time, first) && close(r.longest_stop, 2.0 - first));
        // Drifts away at t_d = 0.6005 s, after a stop of 58 ms (to the sample at
        // 0.600 s): reached at the same instant, not settled.
        let (r, s) = run(&c, (0.0, 2.0), traj(0.6005));
        assert!(s.reached && !s.settled && s.settle_time == c.penalty);
        assert!(close(s.reach_time, first) && close(r.longest_stop, 0.600 - first));
        // After a stop of 48 ms: at rest from 0.542 s but not for the dwell, unless
        // the dwell is 0.
        let (r, s) = run(&c, (0.0, 2.0), traj(0.5905));
        assert!(!s.reached && s.reach_time == c.penalty && !s.settled);
        assert!(close(s.rest_time, first) && close(r.longest_stop, 0.590 - first));
        let instant = ReachCriteria { dwell: 0.0, ..c };
        let (_, s) = run(&instant, (0.0, 2.0), traj(0.5905));
        assert!(s.reached && close(s.reach_time, first));
        // Drifts before it is slow (t_d = 0.5 s, in band from 0.312 s): nothing.
        let (r, s) = run(&instant, (0.0, 2.0), traj(0.5));
        assert!(!s.reached && s.reach_time == c.penalty && s.rest_time == c.penalty);
        assert!(!s.settled && r.longest_stop == 0.0);
    }

    #[test]
    fn a_turning_point_is_a_stop_only_below_the_dwells_acceleration() {
        // q = T + tol/2 - (alpha/2) (t - t0)^2, q' = -alpha (t - t0): the rate is 0 at
        // t0 and slower than the rate tolerance from t0 - rate_tol/alpha to
        // t0 + rate_tol/alpha; a stop iff that lasts the dwell, alpha <= 2 rate_tol/dwell.
        let c = ReachCriteria::default();
        let t0 = 0.5003;
        let reversal = |alpha: f64| {
            move |t: f64| {
                let s = t - t0;
                (
                    c.target + 0.5 * c.tolerance - 0.5 * alpha * s * s,
                    -alpha * s,
                )
            }
        };
        let alpha_max = 2.0 * c.rate_tolerance / c.dwell;
        for (factor, stops) in [(0.5, true), (0.9, true), (1.1, false), (2.0, false)] {
            let alpha = factor * alpha_max;
            let half = c.rate_tolerance / alpha;
            assert!(
                0.5 * alpha * half * half < 0.5 * c.tolerance,
                "in band while slow"
            );
            // The samples slower than the rate tolerance.
            let (from, to) = (
                ((t0 - half) / DT).ceil() * DT,
                ((t0 + half) / DT).floor() * DT,
            );
            let (r, s) = run(&c, (0.0, 0.9), reversal(alpha));
            assert_eq!(s.reached, stops, "alpha = {alpha}");
            assert!(
                close(r.longest_stop, to - from),
                "{} vs {}",
                r.longest_stop,
                to - from
            );
            assert!(close(s.rest_time, from), "{} vs {from}", s.rest_time);
            if stops {
                assert!(close(s.reach_time, from), "{} vs {from}", s.reach_time);
            }
            // Reverses and leaves: never settled at the end.
            assert!(!s.settled);
        }
        // Fast (1000 rad/s2: slow for 70 us, between two samples): no sample is slow,
        // the sign change finds it at t0, exactly since the rate is linear; a stop for
        // dwell = 0 only.
        let (r, s) = run(&c, (0.49, 0.51), reversal(1000.0));
        assert!(!s.reached && close(s.rest_time, t0) && r.longest_stop == 0.0);
        let instant = ReachCriteria { dwell: 0.0, ..c };
        let (_, s) = run(&instant, (0.49, 0.51), reversal(1000.0));
        assert!(s.reached && close(s.reach_time, t0), "{}", s.reach_time);
        // The same reversal peaking 3 tol above the target, out of the band: no rest.
        let (_, s) = run(&instant, (0.49, 0.51), |t| {
            let (q, qd) = reversal(1000.0)(t);
            (q + 2.5 * c.tolerance, qd)
        });
        assert!(!s.reached && s.rest_time == c.penalty);
    }

    #[test]
    fn reached_latches_but_not_after_leaving_the_range() {
        let c = ReachCriteria::default();
        // Stopped at the target for 0.3 s, then flung beyond the range: still reached.
        let (r, s) = run(&c, (0.0, 1.0), |t| {
            if t < 0.3005 {
                (c.target, 0.0)
            } else {
                (1.5, 5.0)
            }
        });
        assert!(s.reached && s.reach_time == 0.0 && !s.settled);
        assert!(close(r.longest_stop, 0.3));
        // Beyond the range first, then stopped at the target: a failed run.
        let (r, s) = run(&c, (0.0, 1.0), |t| {
            if t < 0.1 { (1.5, 0.0) } else { (c.target, 0.0) }
        });
        assert!(!s.reached && s.reach_time == c.penalty && s.rest_time == c.penalty);
        assert!(!s.settled && r.longest_stop == 0.0);
    }
}
