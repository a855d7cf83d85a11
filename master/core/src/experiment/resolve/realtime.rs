//! `[realtime]`: paced or measured, the slow-down, what to do with missed
//! deadlines, and the limits of each mode.

use super::times::tidy;
use super::{RealTime, ResolvedInstance, Resolver};
use crate::experiment::error::ExperimentError;
use crate::experiment::spec::RealTimeMode;

impl Resolver<'_> {
    pub(super) fn realtime(
        &self,
        instances: &[ResolvedInstance],
    ) -> Result<Option<RealTime>, ExperimentError> {
        let exp = self.exp;
        Ok(match &exp.realtime {
            None => None,
            Some(r) => {
                let measured = r.mode == RealTimeMode::Measured;
                if measured {
                    for (key, given) in [
                        ("on_missed", r.on_missed.is_some()),
                        ("tolerance", r.tolerance.is_some()),
                    ] {
                        if given {
                            return Err(self.err(format!(
                                "[realtime] {key} applies to mode = \"paced\" (deadlines on the grid); with mode = \"measured\" a late exchange makes the next step longer instead of missing a deadline (up to max_step); remove {key}"
                            )));
                        }
                    }
                } else if let Some(m) = r.max_step {
                    return Err(self.err(format!(
                        "[realtime] max_step = {m} applies to mode = \"measured\" only (paced steps are always the experiment's step); remove it or set mode = \"measured\""
                    )));
                }
                let on_missed_name = r.on_missed.as_deref().unwrap_or("warn");
                let on_missed = crate::realtime::MissedDeadline::from_name(on_missed_name)
                    .ok_or_else(|| {
                        self.err(format!(
                        "[realtime] on_missed = \"{on_missed_name}\": it must be \"warn\", \"skip\" or \"abort\""
                    ))
                    })?;
                let tolerance = r.tolerance.unwrap_or(0.0);
                for (name, x) in [
                    ("slowdown", r.slowdown),
                    ("busy_wait", r.busy_wait),
                    ("tolerance", tolerance),
                ] {
                    if !x.is_finite() || x < 0.0 || (name == "slowdown" && x <= 0.0) {
                        return Err(self.err(format!(
                            "[realtime] {name} = {x}: it must be a {} number",
                            if name == "slowdown" {
                                "positive"
                            } else {
                                "non-negative"
                            }
                        )));
                    }
                }
                let mode = if measured {
                    let max_step = r.max_step.unwrap_or(10.0 * exp.step);
                    if !(max_step.is_finite() && max_step >= exp.step) {
                        return Err(self.err(format!(
                            "[realtime] max_step = {max_step}: it must be a number of seconds at least the experiment's step {} (the shortest measured step); e.g. max_step = {}",
                            exp.step,
                            tidy(10.0 * exp.step)
                        )));
                    }
                    if let Some(inst) = instances.iter().find(|i| i.step_multiple > 1) {
                        return Err(self.err(format!(
                            "[instances.{}] step: an instance with its own step (multi-rate) needs the fixed grid of a paced or offline run, but [realtime] mode = \"measured\" makes every step as long as the measured interval; remove the instance's step, or use mode = \"paced\"",
                            inst.name
                        )));
                    }
                    crate::realtime::PacingMode::Measured { max_step }
                } else {
                    crate::realtime::PacingMode::Paced
                };
                let max_missed = r.max_missed.unwrap_or(crate::realtime::DEFAULT_MAX_MISSED);
                if !(0.0..=1.0).contains(&max_missed) {
                    return Err(self.err(format!(
                        "[realtime] max_missed = {max_missed}: it is a share of the steps, from 0 (none may be late) to 1 (any may); e.g. max_missed = 0.01"
                    )));
                }
                Some(RealTime {
                    max_missed,
                    mode,
                    slowdown: r.slowdown,
                    busy_wait: r.busy_wait,
                    on_missed,
                    tolerance,
                    pin_cpu: r.pin_cpu,
                    realtime_class: r.realtime_class,
                })
            }
        })
    }
}
