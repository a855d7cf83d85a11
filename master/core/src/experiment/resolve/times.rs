//! `start`, `stop` and `step`: finite, ordered, a whole number of steps of a whole
//! number of nanoseconds.

use super::Resolver;
use crate::experiment::error::ExperimentError;
use crate::experiment::spec::Experiment;

/// How far `(stop - start) / step` may be from a whole number, relative.
pub const STEP_COUNT_TOLERANCE: f64 = 1e-9;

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
        if (n - whole).abs() > STEP_COUNT_TOLERANCE * whole {
            return Err(self.err(format!(
                "(stop - start) / step = {span} / {step} = {n} is not a whole number of steps; \
                 the nearest valid step is {} ({whole} steps), or change stop to {}",
                tidy(span / whole),
                tidy(start + whole * step)
            )));
        }
        Ok(whole as u64)
    }
}
