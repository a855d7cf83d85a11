//! Adaptive communication steps with error control by step doubling: from saved
//! FMU states, one step of `h` and two of `h/2` (Jacobi exchange); their
//! difference in the connected outputs estimates the error of the two half steps
//! (Richardson: for a first-order coupling the error of the finer solution is
//! `y_h/2 - y_h` to leading order). A step is accepted when the scaled error is at
//! most 1, otherwise rolled back and retried smaller; the next step grows or
//! shrinks by `0.9 / sqrt(error)` within [0.2, 2]. A slave that discards a step
//! (`fmi2Discard`, e.g. at a time event) makes it retry up to the time it reached.
//! The experiment's communication grid is kept: internal steps never cross a grid
//! point, so results are recorded on the grid.

use super::Checkpoint;
use super::jacobi::Jacobi;
use super::{Algorithm, RunError, require_state_support, restore_all, save_all};
use crate::slave::StepOutcome;
use crate::system::System;
use crate::time::{TICKS_PER_SECOND, TimeGrid, to_ticks};

pub struct Adaptive {
    /// Error tolerance: relative to `1 + |value|` of each connected output.
    pub tolerance: f64,
    pub min_step: f64,
    pub max_step: f64,
    /// The next internal step (ticks, even so it can be halved).
    next: i64,
    checkpoint: Checkpoint,
    big: Vec<f64>,
    small: Vec<f64>,
    /// Counts for the summary and tests.
    pub accepted: u64,
    pub rejected: u64,
    /// The largest scaled error of an accepted step.
    pub worst_accepted_error: f64,
}

impl Adaptive {
    pub fn new(tolerance: f64, min_step: f64, max_step: f64) -> Self {
        Adaptive {
            tolerance,
            min_step,
            max_step,
            next: 0,
            checkpoint: Checkpoint::default(),
            big: Vec::new(),
            small: Vec::new(),
            accepted: 0,
            rejected: 0,
            worst_accepted_error: 0.0,
        }
    }

    fn ticks(seconds: f64) -> i64 {
        to_ticks(seconds)
            .unwrap_or((seconds * TICKS_PER_SECOND as f64) as i64)
            .max(2)
            & !1
    }
}

enum Trial {
    Done,
    /// A slave stopped early at tick `reached`.
    Discarded {
        slave: usize,
        reached: i64,
        terminate: bool,
    },
}

fn trial(system: &mut System, grid: &TimeGrid, from: i64, h: i64) -> Result<Trial, RunError> {
    let (t, step) = grid.interval(from, from + h);
    match Jacobi::exchange_and_step(system, t, step, None)? {
        None => Ok(Trial::Done),
        Some((slave, StepOutcome::Discarded { reached, terminate })) => {
            let elapsed = reached - grid.start;
            let r = to_ticks(elapsed).unwrap_or((elapsed * TICKS_PER_SECOND as f64).floor() as i64);
            Ok(Trial::Discarded {
                slave,
                reached: r,
                terminate,
            })
        }
        Some((_, StepOutcome::Complete)) => Ok(Trial::Done),
    }
}

impl Algorithm for Adaptive {
    fn name(&self) -> &'static str {
        "adaptive"
    }

    fn prepare(&mut self, system: &mut System) -> Result<(), RunError> {
        if !(self.min_step > 0.0 && self.max_step >= self.min_step && self.tolerance > 0.0) {
            return Err(RunError::Setup(format!(
                "adaptive: need 0 < min_step <= max_step and tolerance > 0 (got min_step {}, max_step {}, tolerance {})",
                self.min_step, self.max_step, self.tolerance
            )));
        }
        require_state_support(system, self.name())
    }

    fn step(
        &mut self,
        system: &mut System,
        grid: &TimeGrid,
        from: i64,
        to: i64,
    ) -> Result<(), RunError> {
        let min = Self::ticks(self.min_step);
        let max = Self::ticks(self.max_step);
        if self.next == 0 {
            self.next = (to - from).min(max) & !1;
        }
        let mut t = from;
        while t < to {
            let remaining = to - t;
            let mut h = self.next.min(remaining);
            if h % 2 == 1 {
                h -= 1; // halvable; a 1-tick remainder is taken as a single step below
            }
            save_all(system, &mut self.checkpoint)?;
            if h < 2 {
                // A remainder of one tick: too small to estimate, take it plainly.
                if let Trial::Discarded { slave, .. } = trial(system, grid, t, remaining)? {
                    return Err(RunError::Setup(format!(
                        "instance '{}' discarded a step of one nanosecond at t = {} s",
                        system.name(slave),
                        grid.at_ticks(t)
                    )));
                }
                break;
            }
            // One step of h.
            match trial(system, grid, t, h)? {
                Trial::Discarded {
                    terminate: true,
                    slave,
                    ..
                } => {
                    return Err(RunError::Terminated {
                        instance: system.name(slave).to_owned(),
                        time: grid.at_ticks(t),
                    });
                }
                Trial::Discarded { slave, reached, .. } => {
                    restore_all(system, &self.checkpoint)?;
                    let shorter = (reached - t) & !1;
                    if shorter < 2 {
                        return Err(RunError::Discarded {
                            instance: system.name(slave).to_owned(),
                            time: grid.at_ticks(t),
                            reached: grid.at_ticks(reached),
                            hint: " and no shorter step is possible".into(),
                        });
                    }
                    self.next = shorter;
                    self.rejected += 1;
                    continue;
                }
                Trial::Done => {}
            }
            system.real_outputs(&mut self.big);
            restore_all(system, &self.checkpoint)?;
            // Two steps of h/2.
            let half = h / 2;
            let mut discarded = None;
            for k in 0..2 {
                if let Trial::Discarded { reached, .. } = trial(system, grid, t + k * half, half)? {
                    discarded = Some(reached);
                    break;
                }
            }
            if let Some(reached) = discarded {
                restore_all(system, &self.checkpoint)?;
                self.next = ((reached - t) & !1).max(2);
                self.rejected += 1;
                continue;
            }
            system.real_outputs(&mut self.small);
            let (worst, error) = self
                .small
                .iter()
                .zip(&self.big)
                .map(|(s, b)| (s - b).abs() / (self.tolerance * (1.0 + s.abs())))
                .enumerate()
                .fold(
                    (0, 0.0f64),
                    |acc, (k, e)| if e > acc.1 { (k, e) } else { acc },
                );
            // The error of a held-input coupling is O(h^2) in states but O(h) in
            // outputs fed straight through from a held input: scale by the
            // first power, which is right for the latter and cautious for the former.
            let factor = if error == 0.0 {
                2.0
            } else {
                (0.9 / error).clamp(0.2, 2.0)
            };
            if error <= 1.0 {
                self.accepted += 1;
                self.worst_accepted_error = self.worst_accepted_error.max(error);
                t += h;
                self.next = (((h as f64) * factor) as i64).clamp(min, max) & !1;
            } else {
                if h <= min {
                    let port = system.real_output_port(worst);
                    return Err(RunError::StepTooSmall {
                        time: grid.at_ticks(t),
                        min_step: self.min_step,
                        error,
                        worst: port.map_or_else(String::new, |p| {
                            format!("; the largest error is in instance '{}', output value reference {}", system.name(p.slave), p.vr)
                        }),
                    });
                }
                restore_all(system, &self.checkpoint)?;
                self.rejected += 1;
                self.next = (((h as f64) * factor) as i64).max(min) & !1;
            }
        }
        Ok(())
    }
}
