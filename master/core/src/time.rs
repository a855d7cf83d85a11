//! Simulation time as integer ticks (nanoseconds), so that `t = t0 + n h` never
//! drifts however many steps are taken.

/// Ticks per second.
pub const TICKS_PER_SECOND: i64 = 1_000_000_000;

/// Converts a duration in seconds to ticks, if it is a whole number of ticks
/// (within 1e-6 of a tick).
pub fn to_ticks(seconds: f64) -> Option<i64> {
    let t = seconds * TICKS_PER_SECOND as f64;
    let r = t.round();
    ((t - r).abs() <= 1e-6 * r.abs().max(1.0) && r.abs() < i64::MAX as f64).then_some(r as i64)
}

/// The communication grid of a run: `start + n * step` for `n = 0..=steps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    pub start: f64,
    pub step_ticks: i64,
    pub steps: u64,
}

impl TimeGrid {
    /// A grid from start, stop and step in seconds; the step must divide the
    /// interval into whole steps and be a whole number of nanoseconds.
    pub fn new(start: f64, stop: f64, step: f64) -> Result<TimeGrid, String> {
        if !(step.is_finite() && step > 0.0) {
            return Err(format!("step {step} s must be a positive number"));
        }
        if !(start.is_finite() && stop.is_finite() && stop > start) {
            return Err(format!("stop {stop} s must be after start {start} s"));
        }
        let step_ticks = to_ticks(step).filter(|&t| t > 0).ok_or_else(|| {
            format!(
                "step {step} s is not a whole number of nanoseconds; the master keeps time in ns"
            )
        })?;
        let n = (stop - start) / step;
        let steps = n.round();
        if (n - steps).abs() > 1e-9 * steps.max(1.0) {
            let suggested =
                start + (steps.max(1.0) as i64 * step_ticks) as f64 / TICKS_PER_SECOND as f64;
            return Err(format!(
                "(stop - start) / step = {n} is not a whole number of steps; use stop = {suggested} s or a step that divides the interval"
            ));
        }
        Ok(TimeGrid {
            start,
            step_ticks,
            steps: steps as u64,
        })
    }

    /// Time of tick count `ticks` after start, in seconds.
    pub fn at_ticks(&self, ticks: i64) -> f64 {
        self.start + ticks as f64 / TICKS_PER_SECOND as f64
    }

    /// Time of grid point `n`.
    pub fn at(&self, n: u64) -> f64 {
        self.at_ticks(n as i64 * self.step_ticks)
    }

    /// Start time and length in seconds of the interval from tick `from` to tick `to`.
    pub fn interval(&self, from: i64, to: i64) -> (f64, f64) {
        (
            self.at_ticks(from),
            (to - from) as f64 / TICKS_PER_SECOND as f64,
        )
    }

    pub fn step_seconds(&self) -> f64 {
        self.step_ticks as f64 / TICKS_PER_SECOND as f64
    }

    pub fn stop(&self) -> f64 {
        self.at(self.steps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_drift_over_a_million_steps() {
        let g = TimeGrid::new(0.0, 100.0, 1e-4).unwrap();
        assert_eq!(g.steps, 1_000_000);
        assert_eq!(g.at(g.steps), 100.0);
        assert_eq!(g.at(3), 3e-4);
        let mut naive = 0.0f64;
        for _ in 0..1_000_000 {
            naive += 1e-4;
        }
        assert_ne!(naive, 100.0, "summing steps drifts; the grid does not");
    }

    #[test]
    fn bad_grids_say_what_to_use() {
        assert!(
            TimeGrid::new(0.0, 1.0, 0.3)
                .unwrap_err()
                .contains("use stop = 0.9")
        );
        assert!(
            TimeGrid::new(0.0, 1.0, 1e-10)
                .unwrap_err()
                .contains("nanoseconds")
        );
        assert!(
            TimeGrid::new(1.0, 1.0, 0.1)
                .unwrap_err()
                .contains("after start")
        );
        assert!(
            TimeGrid::new(0.0, 1.0, -0.1)
                .unwrap_err()
                .contains("positive")
        );
    }
}
