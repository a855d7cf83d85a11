//! Swim analysis (fmus/frog/README.md): the summary of a swim over the period of
//! active muscle force, computed inside the FMU from what it sees and integrates.
//!
//! A communication step is *active* when the muscle force `F` held over it exceeds
//! the threshold `swim.threshold x swim.Po` (default 1 % of Po = 5.7 N, 0.057 N: a
//! force within a rig force transducer's noise does not count). It is the force, not
//! the activation: once the foot has swept to the stop the muscle is at 0.45 Lo, FL1
//! is below 0.001 and the force has ended although the activation has not. The
//! summary sums the increments of the active steps, so one pulse gives its own
//! period and a pulse train the union of its pulses.
//!
//! * muscle impulse `integral F dt` (N s); net muscle work `integral F r dtheta/dt dt`
//!   (J, and J per kg of muscle); thrust impulse `integral thrust dt` (N s);
//!   distance travelled (m); work of the thrust on the centre of mass (J);
//! * peak shortening velocity (Lo/s) and peak swimming velocity (m/s), at the
//!   communication points of the active steps;
//! * muscle-propulsive efficiency: work on the centre of mass over the work of the
//!   muscles that produced it, `n_feet` muscles, one per foot
//!   (`com_work / (n_feet net_work)`, 0 while the net work is not positive).

/// What one communication step contributed (increments over the step, and values at
/// its ends).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepSample {
    /// Start of the step (s).
    pub time: f64,
    /// Step length (s).
    pub step: f64,
    /// Muscle force (N) and shortening velocity (Lo/s) held over the step.
    pub force: f64,
    pub shortening_velocity: f64,
    /// Increments over the step: muscle work (J), thrust impulse (N s), distance (m),
    /// work on the centre of mass (J).
    pub work: f64,
    pub thrust_impulse: f64,
    pub distance: f64,
    pub com_work: f64,
    /// Body velocity at the start and the end of the step (m/s).
    pub velocity: (f64, f64),
}

/// The running summary.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwimSummary {
    /// Number of active steps so far.
    pub active_steps: u32,
    /// Start of the first and end of the last active step (s); 0 before any.
    pub start_time: f64,
    pub end_time: f64,
    pub muscle_impulse: f64,
    pub peak_shortening_velocity: f64,
    pub net_work: f64,
    pub thrust_impulse: f64,
    pub peak_velocity: f64,
    pub distance: f64,
    pub com_work: f64,
}

impl SwimSummary {
    /// Whether a step of muscle force `force` (N) is active: above `threshold` (N).
    pub fn is_active(force: f64, threshold: f64) -> bool {
        force > threshold
    }

    /// Adds one step if its muscle force exceeds `threshold` (N).
    pub fn observe(&mut self, s: &StepSample, threshold: f64) {
        if !Self::is_active(s.force, threshold) {
            return;
        }
        if self.active_steps == 0 {
            self.start_time = s.time;
            self.peak_shortening_velocity = s.shortening_velocity;
            self.peak_velocity = s.velocity.0;
        }
        self.active_steps = self.active_steps.saturating_add(1);
        self.end_time = s.time + s.step;
        self.muscle_impulse += s.force * s.step;
        self.peak_shortening_velocity = self.peak_shortening_velocity.max(s.shortening_velocity);
        self.net_work += s.work;
        self.thrust_impulse += s.thrust_impulse;
        self.peak_velocity = self.peak_velocity.max(s.velocity.0).max(s.velocity.1);
        self.distance += s.distance;
        self.com_work += s.com_work;
    }

    /// Muscle-propulsive efficiency for `feet` feet, each driven by its own muscle.
    pub fn efficiency(&self, feet: f64) -> f64 {
        if self.net_work > 0.0 && feet > 0.0 {
            self.com_work / (feet * self.net_work)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time: f64, force: f64) -> StepSample {
        StepSample {
            time,
            step: 1e-3,
            force,
            shortening_velocity: 10.0 * time,
            work: 1e-4,
            thrust_impulse: 2e-5,
            distance: 1e-4,
            com_work: 1e-5,
            velocity: (time, time + 1e-3),
        }
    }

    #[test]
    fn only_active_steps_count() {
        let mut s = SwimSummary::default();
        s.observe(&sample(0.0, 0.01), 0.057);
        assert_eq!(s, SwimSummary::default());
        for k in 1..=10 {
            s.observe(&sample(k as f64 * 1e-3, 1.0), 0.057);
        }
        s.observe(&sample(0.011, 0.0), 0.057);
        assert_eq!(s.active_steps, 10);
        assert_eq!((s.start_time, s.end_time), (1e-3, 0.011));
        assert!((s.muscle_impulse - 0.01).abs() < 1e-15);
        assert!((s.peak_shortening_velocity - 0.1).abs() < 1e-15);
        assert!((s.peak_velocity - 0.011).abs() < 1e-15);
        assert!((s.net_work - 1e-3).abs() < 1e-15);
        assert!((s.efficiency(2.0) - 0.05).abs() < 1e-12);
        assert_eq!(SwimSummary::default().efficiency(2.0), 0.0);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
        /// Any force sequence: the summary is the sums over the steps whose force is
        /// above the threshold, its window from the first to the end of the last.
        #[test]
        fn the_summary_is_the_sum_over_the_steps_above_the_threshold(
            forces in proptest::collection::vec(0.0..0.2f64, 1..60),
            threshold in 0.0..0.2f64,
        ) {
            let mut s = SwimSummary::default();
            for (k, &f) in forces.iter().enumerate() {
                s.observe(&sample(k as f64 * 1e-3, f), threshold);
            }
            let active: Vec<usize> = (0..forces.len()).filter(|&k| forces[k] > threshold).collect();
            proptest::prop_assert_eq!(s.active_steps as usize, active.len());
            let impulse: f64 = active.iter().map(|&k| forces[k] * 1e-3).sum();
            proptest::prop_assert!((s.muscle_impulse - impulse).abs() < 1e-15);
            proptest::prop_assert!((s.net_work - 1e-4 * active.len() as f64).abs() < 1e-15);
            if let (Some(&first), Some(&last)) = (active.first(), active.last()) {
                proptest::prop_assert_eq!(s.start_time, first as f64 * 1e-3);
                proptest::prop_assert_eq!(s.end_time, last as f64 * 1e-3 + 1e-3);
            } else {
                proptest::prop_assert_eq!(s, SwimSummary::default());
            }
        }
    }
}
