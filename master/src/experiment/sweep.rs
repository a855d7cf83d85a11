//! Parameter sweeps: the expanded list of runs, and the metrics computed per run.

use std::path::Path;

use super::resolve::VariableRef;
use super::value::Value;

/// A resolved `[sweep]`: every run to do, and the metrics to compute from each.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Runs per parameter point.
    pub replicates: u32,
    /// Every run: grid combinations x list positions x replicates, in that nesting
    /// (the last grid key varies fastest among grid keys; replicates innermost).
    pub runs: Vec<Run>,
    /// Metrics, in file order.
    pub metrics: Vec<Metric>,
}

/// One run of a sweep: start values that replace the experiment's, and which replicate
/// of its parameter point it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Position in [`Sweep::runs`].
    pub index: usize,
    /// 0-based replicate number within the parameter point.
    pub replicate: u32,
    /// The point's values: grid keys in file order, then list keys in file order.
    pub overrides: Vec<SweepOverride>,
}

/// One start value of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOverride {
    /// Instance name.
    pub instance: String,
    /// Variable name within the instance.
    pub variable: String,
    /// The value, converted to the variable's base type.
    pub value: Value,
    /// The variable.
    pub target: VariableRef,
}

/// `name = "kind(<instance>.<variable>)"` of `[sweep.metrics]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Metric {
    pub name: String,
    pub kind: MetricKind,
    /// Index into [`ResolvedExperiment::recorded`](super::ResolvedExperiment::recorded).
    pub recorded: usize,
}

/// What a metric computes from a recorded time series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MetricKind {
    /// Largest value.
    Max,
    /// Smallest value.
    Min,
    /// Last value.
    Final,
    /// Trapezoidal integral over the recorded samples (value unit x s).
    Integral,
    /// Time (s) of the first occurrence of the largest value.
    TimeOfMax,
}

impl MetricKind {
    /// Every kind, as written in files.
    pub const ALL: [MetricKind; 5] = [
        MetricKind::Max,
        MetricKind::Min,
        MetricKind::Final,
        MetricKind::Integral,
        MetricKind::TimeOfMax,
    ];

    pub fn name(self) -> &'static str {
        match self {
            MetricKind::Max => "max",
            MetricKind::Min => "min",
            MetricKind::Final => "final",
            MetricKind::Integral => "integral",
            MetricKind::TimeOfMax => "time_of_max",
        }
    }

    /// The kind written as `name`.
    pub fn from_name(name: &str) -> Option<MetricKind> {
        MetricKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The metric of samples `values` at `times` (same length, increasing times);
    /// `NaN` when there are no samples.
    pub fn evaluate(self, times: &[f64], values: &[f64]) -> f64 {
        debug_assert_eq!(times.len(), values.len());
        if values.is_empty() {
            return f64::NAN;
        }
        match self {
            MetricKind::Max => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            MetricKind::Min => values.iter().copied().fold(f64::INFINITY, f64::min),
            MetricKind::Final => values[values.len() - 1],
            MetricKind::Integral => times
                .windows(2)
                .zip(values.windows(2))
                .map(|(t, v)| 0.5 * (v[0] + v[1]) * (t[1] - t[0]))
                .sum(),
            MetricKind::TimeOfMax => {
                let mut best = 0;
                for (i, v) in values.iter().enumerate() {
                    if *v > values[best] {
                        best = i;
                    }
                }
                times[best]
            }
        }
    }
}

/// Index combinations of a cartesian product of lists with these lengths, the last
/// varying fastest.
pub(crate) fn cartesian(lengths: &[usize]) -> Vec<Vec<usize>> {
    let total: usize = lengths.iter().product();
    let mut combos = Vec::with_capacity(total);
    let mut current = vec![0; lengths.len()];
    for _ in 0..total {
        combos.push(current.clone());
        for d in (0..lengths.len()).rev() {
            current[d] += 1;
            if current[d] < lengths[d] {
                break;
            }
            current[d] = 0;
        }
    }
    combos
}

/// The metrics of a results CSV written by `cosim run`.
pub fn metric_values(csv: &Path, metrics: &[Metric]) -> Result<Vec<f64>, String> {
    let text = std::fs::read_to_string(csv).map_err(|e| format!("{}: {e}", csv.display()))?;
    let mut times = Vec::new();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let mut fields = line.split(',');
        let t: f64 = fields
            .next()
            .and_then(|f| f.parse().ok())
            .ok_or_else(|| format!("{}:{}: bad time", csv.display(), n + 1))?;
        times.push(t);
        for (k, f) in fields.enumerate() {
            if columns.len() <= k {
                columns.push(Vec::new());
            }
            columns[k].push(
                f.parse()
                    .map_err(|_| format!("{}:{}: bad value {f:?}", csv.display(), n + 1))?,
            );
        }
    }
    metrics
        .iter()
        .map(|m| {
            let col = columns
                .get(m.recorded)
                .ok_or_else(|| format!("{}: no column for metric {}", csv.display(), m.name))?;
            Ok(m.kind.evaluate(&times, col))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cartesian_last_fastest() {
        assert_eq!(
            cartesian(&[2, 3]),
            vec![
                vec![0, 0],
                vec![0, 1],
                vec![0, 2],
                vec![1, 0],
                vec![1, 1],
                vec![1, 2]
            ]
        );
        assert_eq!(cartesian(&[]), vec![Vec::<usize>::new()]);
        assert!(cartesian(&[2, 0]).is_empty());
    }

    #[test]
    fn metrics_of_a_series() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let v = [0.0, 2.0, 2.0, -1.0];
        assert_eq!(MetricKind::Max.evaluate(&t, &v), 2.0);
        assert_eq!(MetricKind::Min.evaluate(&t, &v), -1.0);
        assert_eq!(MetricKind::Final.evaluate(&t, &v), -1.0);
        assert_eq!(MetricKind::Integral.evaluate(&t, &v), 1.0 + 2.0 + 0.5);
        assert_eq!(MetricKind::TimeOfMax.evaluate(&t, &v), 1.0);
        assert!(MetricKind::Max.evaluate(&[], &[]).is_nan());
        assert_eq!(
            MetricKind::from_name("time_of_max"),
            Some(MetricKind::TimeOfMax)
        );
        assert_eq!(MetricKind::from_name("mean"), None);
    }
}
