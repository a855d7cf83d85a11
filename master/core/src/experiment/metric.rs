//! Metrics: one number per run computed from a recorded time series, e.g. the
//! largest ground force or the final jump height (`[metrics]`).
//!
//! [`Accumulator`] computes them as rows are recorded, in the same arithmetic as
//! [`MetricKind::evaluate`] over the whole series, so a run's metrics equal those of
//! its results file read back.

/// `name = "kind(<instance>.<variable>)"` of `[metrics]` (and a sweep's `[sweep.metrics]`).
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

impl Metric {
    /// Parses `"kind(<instance>.<variable>)"` against the recorded variables (their
    /// names in order); the error says what was wrong and what to do.
    pub fn parse<'a>(
        name: &str,
        text: &str,
        recorded: impl Iterator<Item = &'a str> + Clone,
    ) -> Result<Metric, String> {
        let kinds: Vec<&str> = MetricKind::ALL.iter().map(|k| k.name()).collect();
        let parsed = text
            .trim()
            .strip_suffix(')')
            .and_then(|t| t.split_once('('));
        let Some((kind, variable)) = parsed else {
            return Err(format!(
                "expected \"kind(<instance>.<variable>)\", e.g. \"max(ground.contact.fz)\"; kinds: {}",
                kinds.join(", ")
            ));
        };
        let (kind, variable) = (kind.trim(), variable.trim());
        let Some(kind) = MetricKind::from_name(kind) else {
            return Err(format!(
                "unknown metric kind \"{kind}\"{} (valid kinds: {})",
                super::names::did_you_mean(kind, kinds.iter().copied()),
                kinds.join(", ")
            ));
        };
        let Some(index) = recorded.clone().position(|r| r == variable) else {
            return Err(format!(
                "\"{variable}\" is not recorded (metrics are computed from recorded \
                 variables): add it to [record] variables{}",
                super::names::did_you_mean(variable, recorded)
            ));
        };
        Ok(Metric {
            name: name.to_string(),
            kind,
            recorded: index,
        })
    }
}

/// A metric computed row by row while a run records.
#[derive(Debug, Clone)]
pub struct Accumulator {
    kind: MetricKind,
    /// The recorded column it reads.
    column: usize,
    samples: u64,
    value: f64,
    /// Integral: the previous sample.
    last: (f64, f64),
    /// Time of max: the largest value so far.
    best: f64,
}

impl Accumulator {
    pub fn new(metric: &Metric) -> Accumulator {
        Accumulator {
            kind: metric.kind,
            column: metric.recorded,
            samples: 0,
            value: f64::NAN,
            last: (0.0, 0.0),
            best: f64::NAN,
        }
    }

    /// Takes one recorded row (the values of every recorded column at `time`).
    pub fn add(&mut self, time: f64, row: &[f64]) {
        let v = row[self.column];
        let first = self.samples == 0;
        self.samples += 1;
        self.value = match self.kind {
            MetricKind::Max if first => f64::NEG_INFINITY.max(v),
            MetricKind::Max => self.value.max(v),
            MetricKind::Min if first => f64::INFINITY.min(v),
            MetricKind::Min => self.value.min(v),
            MetricKind::Final => v,
            // The neutral element of f64's `Sum` is -0.0: start there, as `evaluate` does.
            MetricKind::Integral if first => -0.0,
            MetricKind::Integral => {
                let (t0, v0) = self.last;
                self.value + 0.5 * (v0 + v) * (time - t0)
            }
            MetricKind::TimeOfMax if first || v > self.best => {
                self.best = v;
                time
            }
            MetricKind::TimeOfMax => self.value,
        };
        self.last = (time, v);
    }

    /// The metric of the rows so far (`NaN` before the first).
    pub fn value(&self) -> f64 {
        if self.samples == 0 {
            f64::NAN
        } else {
            self.value
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn accumulated_metrics_equal_those_of_the_whole_series() {
        let t = [0.0, 0.1, 0.2, 0.30000000000000004, 0.4];
        let v = [0.5, -2.0, 3.25, 3.25, f64::MIN_POSITIVE];
        for kind in MetricKind::ALL {
            let metric = Metric {
                name: "m".into(),
                kind,
                recorded: 1,
            };
            let mut acc = Accumulator::new(&metric);
            assert!(acc.value().is_nan());
            for (t, v) in t.iter().zip(&v) {
                acc.add(*t, &[0.0, *v]);
            }
            assert_eq!(
                acc.value().to_bits(),
                kind.evaluate(&t, &v).to_bits(),
                "{kind:?}"
            );
        }
        // A single sample: the integral is -0.0 as the sum of no terms is.
        let metric = Metric {
            name: "m".into(),
            kind: MetricKind::Integral,
            recorded: 0,
        };
        let mut acc = Accumulator::new(&metric);
        acc.add(0.0, &[1.0]);
        assert_eq!(
            acc.value().to_bits(),
            MetricKind::Integral.evaluate(&[0.0], &[1.0]).to_bits()
        );
    }
}
