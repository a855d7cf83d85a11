//! `start`, `stop` and `step`: finite, ordered, a whole number of steps of a whole
//! number of nanoseconds.

use super::Resolver;
use crate::experiment::error::ExperimentError;
use crate::experiment::spec::Experiment;
use crate::time::{TICKS_PER_SECOND, to_ticks};

/// `x` rounded to 12 significant digits, so suggested numbers read as typed
/// (0.2001, not 0.20009999999999997).
pub(super) fn tidy(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

impl Resolver<'_> {
    pub(super) fn check_times(&self) -> Result<u64, ExperimentError> {
        let Experiment {
            start, stop, step, ..
        } = *self.exp;
        for (name, x) in [("start", start), ("stop", stop), ("step", step)] {
            if !x.is_finite() {
                return Err(self.err(format!(
                    "{name} = {x}: it must be a finite number of seconds"
                )));
            }
        }
        if step <= 0.0 {
            return Err(self.err(format!(
                "step = {step}: the communication step must be > 0 s"
            )));
        }
        if stop <= start {
            return Err(self.err(format!(
                "stop = {stop} is not after start = {start}; make stop > start"
            )));
        }
        let ns = step * 1e9;
        if (ns - ns.round()).abs() > 1e-6 * ns.round().max(1.0) || ns.round() < 1.0 {
            return Err(self.err(format!(
                "step = {step} s is not a whole number of nanoseconds (the master keeps time in ns); \
                 round it, e.g. to {:e}",
                ns.round().max(1.0) * 1e-9
            )));
        }
        let span = stop - start;
        let n = span / step;
        let whole = n.round();
        if whole < 1.0 {
            return Err(self.err(format!(
                "step = {step} is longer than stop - start = {span}; use step = {span} or less"
            )));
        }
        let (Some(t0), Some(t1)) = (to_ticks(start), to_ticks(stop)) else {
            return Err(self.err(format!(
                "start = {start} s and stop = {stop} s must be whole numbers of nanoseconds (the master keeps time in ns); round them"
            )));
        };
        let step_ticks = ns.round() as i64;
        let span_ticks = t1 - t0;
        // Exactly, in nanoseconds: a step count that is only nearly whole would end
        // the run short of stop.
        if span_ticks % step_ticks != 0 {
            let whole = whole.max(1.0);
            let end = tidy(start + whole * step);
            let nearest = match nearest_divisor_step(span_ticks, step_ticks) {
                Some((m, ticks)) => format!(
                    "the nearest valid step is {} s ({m} steps), or ",
                    tidy(ticks as f64 / TICKS_PER_SECOND as f64)
                ),
                None => String::new(),
            };
            return Err(self.err(format!(
                "(stop - start) / step = {span} / {step} = {n} is not a whole number of steps \
                 (in nanoseconds: {span_ticks} / {step_ticks}); {nearest}change stop to {end}"
            )));
        }
        Ok((span_ticks / step_ticks) as u64)
    }
}

/// The step nearest to `step_ticks` that divides `span_ticks` into whole steps
/// (both in nanoseconds): its step count and length. Searched outwards from the
/// nearest counts, at most a million of them.
fn nearest_divisor_step(span_ticks: i64, step_ticks: i64) -> Option<(i64, i64)> {
    let n = span_ticks / step_ticks; // the count just below
    let mut best: Option<(i64, i64)> = None;
    let better = |m: i64, best: &Option<(i64, i64)>| {
        let ticks = span_ticks / m;
        let d = (ticks - step_ticks).abs();
        match best {
            Some((_, b)) if (b - step_ticks).abs() <= d => None,
            _ => Some((m, ticks)),
        }
    };
    for k in 0..1_000_000i64 {
        // Fewer steps (longer ones), then more (shorter ones).
        for m in [n - k, n + 1 + k] {
            if m >= 1
                && span_ticks % m == 0
                && let Some(b) = better(m, &best)
            {
                best = Some(b);
            }
        }
        // Once a candidate is found, farther counts cannot be nearer than it on
        // both sides; stop when the window's steps are farther than the best.
        if let Some((_, b)) = best {
            let d = (b - step_ticks).abs();
            let lo = (n - k).max(1);
            let far_long = span_ticks / lo - step_ticks;
            let far_short = step_ticks - span_ticks / (n + 1 + k);
            if far_long > d && far_short > d {
                break;
            }
        }
        if n - k < 1 && n + 1 + k > span_ticks {
            break;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::nearest_divisor_step;

    #[test]
    fn the_nearest_valid_step_divides_the_span_in_whole_nanoseconds() {
        // 0.2 s in steps near 0.3 ms: 640 steps of 312.5 us.
        assert_eq!(
            nearest_divisor_step(200_000_000, 300_000),
            Some((640, 312_500))
        );
        // 1 s in steps near 0.3 s: 4 of 0.25 s (3 would be 333333333.3 ns).
        assert_eq!(
            nearest_divisor_step(1_000_000_000, 300_000_000),
            Some((4, 250_000_000))
        );
        // A prime number of ns has only itself and 1 ns.
        assert_eq!(
            nearest_divisor_step(1_000_000_007, 300_000_000),
            Some((1, 1_000_000_007))
        );
    }
}
