//! `[record]` (which variables, every how many steps, where) and `[metrics]`.

use std::collections::HashSet;
use std::path::PathBuf;

use cosim_fmi::description::{BaseType, Causality, ScalarVariable};

use super::{RecordedVariable, Resolver};
use crate::experiment::error::ExperimentError;
use crate::experiment::metric::Metric;
use crate::experiment::names::{did_you_mean, glob_match, is_glob};

/// What patterns and the default record (and metrics take): Real, Integer and
/// Boolean variables. A String variable is recorded when named.
fn recordable(v: &ScalarVariable) -> bool {
    v.kind.base_type() != BaseType::String
}

impl Resolver<'_> {
    pub(super) fn recorded(&self) -> Result<Vec<RecordedVariable>, ExperimentError> {
        let mut out: Vec<RecordedVariable> = Vec::new();
        let mut seen: HashSet<String> = HashSet::new();
        let mut add = |i: usize, v: &ScalarVariable, out: &mut Vec<RecordedVariable>| {
            let name = format!("{}.{}", self.names[i], v.name);
            if seen.insert(name.clone()) {
                out.push(RecordedVariable {
                    variable: Self::reference(i, v),
                    name,
                    unit: v.kind.unit().map(str::to_string),
                });
            }
        };
        let Some(patterns) = self.exp.record.as_ref().and_then(|r| r.variables.as_ref()) else {
            for (i, md) in self.descriptions.iter().enumerate() {
                for v in md
                    .variables
                    .iter()
                    .filter(|v| v.causality == Causality::Output && recordable(v))
                {
                    add(i, v, &mut out);
                }
            }
            return Ok(out);
        };
        for (k, pattern) in patterns.iter().enumerate() {
            let context = format!("[record] variables[{k}] \"{pattern}\"");
            if !is_glob(pattern) {
                let (i, v) = self.lookup(pattern, &context)?;
                add(i, v, &mut out);
                continue;
            }
            let mut matched = false;
            for (i, md) in self.descriptions.iter().enumerate() {
                for v in md.variables.iter().filter(|v| recordable(v)) {
                    if glob_match(pattern, &format!("{}.{}", self.names[i], v.name)) {
                        matched = true;
                        add(i, v, &mut out);
                    }
                }
            }
            if !matched {
                let all: Vec<String> = self
                    .descriptions
                    .iter()
                    .enumerate()
                    .flat_map(|(i, md)| {
                        md.variables
                            .iter()
                            .filter(|v| recordable(v))
                            .map(move |v| format!("{}.{}", self.names[i], v.name))
                    })
                    .collect();
                return Err(self.err(format!(
                    "{context}: the pattern matches no variable (\"*\" matches any characters, \"?\" one; \
                     names are \"<instance>.<variable>\"; String variables are recorded by name only){}",
                    did_you_mean(pattern, all.iter().map(String::as_str))
                )));
            }
        }
        Ok(out)
    }

    /// `[record]` decimation (every n-th step) and output file (absolute).
    pub(super) fn record_settings(&self) -> Result<(u64, Option<PathBuf>), ExperimentError> {
        let exp = self.exp;
        Ok(match &exp.record {
            Some(r) => {
                if r.decimation == 0 {
                    return Err(self.err(
                        "[record] decimation = 0: it must be at least 1 (1 records every step)"
                            .into(),
                    ));
                }
                (r.decimation, r.output.as_ref().map(|o| exp.dir.join(o)))
            }
            None => (1, None),
        })
    }

    /// `[metrics]`, in order.
    pub(super) fn metrics(
        &self,
        recorded: &[RecordedVariable],
    ) -> Result<Vec<Metric>, ExperimentError> {
        let mut metrics = Vec::new();
        for (name, text) in self.exp.metrics.iter() {
            metrics.push(self.metric("[metrics]", name, text, recorded)?);
        }
        Ok(metrics)
    }

    pub(super) fn metric(
        &self,
        table: &str,
        name: &str,
        text: &str,
        recorded: &[RecordedVariable],
    ) -> Result<Metric, ExperimentError> {
        let metric = Metric::parse(name, text, recorded.iter().map(|r| r.name.as_str()))
            .map_err(|why| self.err(format!("{table} {name} = \"{text}\": {why}")))?;
        let r = &recorded[metric.recorded];
        if r.variable.base_type == BaseType::String {
            return Err(self.err(format!(
                "{table} {name} = \"{text}\": \"{}\" is a String variable; metrics are computed from numbers",
                r.name
            )));
        }
        Ok(metric)
    }
}
