//! `algorithm` and `[algorithm_options]`: which options apply, their defaults and
//! ranges, the Gauss-Seidel order.

use super::{Algorithm, Resolver};
use crate::experiment::error::ExperimentError;
use crate::experiment::spec::AlgorithmName;

/// Defaults of `[algorithm_options]`.
pub const DEFAULT_TOLERANCE: f64 = 1e-6;
pub const DEFAULT_MAX_ITERATIONS: u32 = 20;
/// Adaptive `min_step` default: this fraction of the communication step (`max_step`
/// defaults to the communication step).
pub const DEFAULT_MIN_STEP_FRACTION: f64 = 1e-3;

impl Resolver<'_> {
    pub(super) fn algorithm(&self) -> Result<Algorithm, ExperimentError> {
        let exp = self.exp;
        let o = &exp.algorithm_options;
        let name = exp.algorithm;
        let applies: &[&str] = match name {
            AlgorithmName::Jacobi => &["parallel"],
            AlgorithmName::GaussSeidel => &["order"],
            AlgorithmName::Iterative => &["tolerance", "max_iterations"],
            AlgorithmName::Adaptive => &["tolerance", "min_step", "max_step"],
        };
        let given = [
            ("order", o.order.is_some()),
            ("tolerance", o.tolerance.is_some()),
            ("max_iterations", o.max_iterations.is_some()),
            ("min_step", o.min_step.is_some()),
            ("max_step", o.max_step.is_some()),
            ("parallel", o.parallel.is_some()),
        ];
        for (key, is_given) in given {
            if is_given && !applies.contains(&key) {
                return Err(self.err(format!(
                    "[algorithm_options] {key} does not apply to algorithm \"{}\" ({}); remove it or \
                     choose an algorithm it applies to",
                    name.as_str(),
                    if applies.is_empty() {
                        "it takes no options".to_string()
                    } else {
                        format!("its options: {}", applies.join(", "))
                    }
                )));
            }
        }
        let positive = |key: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(x)
            } else {
                Err(self.err(format!(
                    "[algorithm_options] {key} = {x}: it must be a number > 0"
                )))
            }
        };
        let tolerance = positive("tolerance", o.tolerance.unwrap_or(DEFAULT_TOLERANCE))?;
        let max_iterations = o.max_iterations.unwrap_or(DEFAULT_MAX_ITERATIONS);
        if max_iterations == 0 {
            return Err(
                self.err("[algorithm_options] max_iterations = 0: it must be at least 1".into())
            );
        }
        Ok(match name {
            AlgorithmName::Jacobi => Algorithm::Jacobi {
                parallel: o.parallel.unwrap_or(crate::algorithm::Parallel::Auto),
            },
            AlgorithmName::GaussSeidel => Algorithm::GaussSeidel {
                order: self.order()?,
            },
            AlgorithmName::Iterative => Algorithm::Iterative {
                tolerance,
                max_iterations,
            },
            AlgorithmName::Adaptive => {
                let step = exp.step;
                let min_step = positive(
                    "min_step",
                    o.min_step.unwrap_or(step * DEFAULT_MIN_STEP_FRACTION),
                )?;
                let max_step = positive("max_step", o.max_step.unwrap_or(step))?;
                if !(min_step <= max_step && min_step <= step) {
                    return Err(self.err(format!(
                        "[algorithm_options] the adaptive steps need min_step <= max_step and min_step <= step, \
                         but min_step = {min_step}, max_step = {max_step}, step = {step}; adjust them"
                    )));
                }
                Algorithm::Adaptive {
                    tolerance,
                    min_step,
                    max_step,
                }
            }
        })
    }

    fn order(&self) -> Result<Vec<usize>, ExperimentError> {
        let Some(order) = &self.exp.algorithm_options.order else {
            return Ok((0..self.names.len()).collect());
        };
        let context = "[algorithm_options] order";
        let mut indices = Vec::new();
        for name in order {
            let i = self.instance(name, context)?;
            if indices.contains(&i) {
                return Err(self.err(format!(
                    "{context}: instance \"{name}\" appears twice; list each instance once"
                )));
            }
            indices.push(i);
        }
        let missing: Vec<&str> = (0..self.names.len())
            .filter(|i| !indices.contains(i))
            .map(|i| self.names[i])
            .collect();
        if !missing.is_empty() {
            return Err(self.err(format!(
                "{context}: missing {}; the order must list every instance once",
                missing
                    .iter()
                    .map(|m| format!("\"{m}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        Ok(indices)
    }
}
