//! `[[sources]]`: signals driving unconnected inputs, of a type the input takes.

use cosim_fmi::description::{BaseType, Causality, ScalarVariable};
use signals::Shape;

use super::{Connection, Resolver, Source, causality_name};
use crate::experiment::error::ExperimentError;
use crate::experiment::signal::{Signal, Table};
use crate::experiment::spec::SignalSpec;

impl Resolver<'_> {
    pub(super) fn sources(
        &self,
        connections: &[Connection],
    ) -> Result<Vec<Source>, ExperimentError> {
        let mut out: Vec<Source> = Vec::new();
        for (k, s) in self.exp.sources.iter().enumerate() {
            let context = format!("source #{} (to \"{}\")", k + 1, s.to);
            let (i, v) = self.lookup(&s.to, &context)?;
            if v.causality != Causality::Input {
                return Err(self.err(format!(
                    "{context}: a source drives an input, but \"{}\" is {}{}",
                    s.to,
                    causality_name(v.causality),
                    if v.causality == Causality::Parameter {
                        "; give it a value under [instances.<name>.parameters] instead".to_string()
                    } else {
                        self.nearest_with_causality(i, &v.name, Causality::Input, "input")
                    }
                )));
            }
            let target = Self::reference(i, v);
            if let Some(c) = connections.iter().position(|c| c.to == target) {
                return Err(self.err(format!(
                    "{context}: input \"{}\" is both connected (connection #{}, from \"{}\") and driven by \
                     this source; an input takes one value: remove one of them",
                    s.to,
                    c + 1,
                    self.exp.connections[c].from
                )));
            }
            if let Some(other) = out.iter().position(|o| o.target == target) {
                return Err(self.err(format!(
                    "{context}: input \"{}\" is already driven by source #{}; remove one of them",
                    s.to,
                    other + 1
                )));
            }
            if v.kind.base_type() == BaseType::String {
                // A String input takes texts from a table, held from row to row.
                let SignalSpec::Table { file, column } = &s.signal else {
                    return Err(self.err(format!(
                        "{context}: \"{}\" is a String input; drive it from a table (a column of texts, `--input` too), or give it a constant text under [instances.<name>.parameters]",
                        v.name
                    )));
                };
                let path = self.exp.dir.join(file);
                let (table, texts) =
                    Table::load_texts(&path, column).map_err(|e| ExperimentError::Table {
                        file: self.exp.file.clone(),
                        context: context.clone(),
                        table: path.clone(),
                        line: e.line,
                        message: e.message,
                    })?;
                out.push(Source {
                    target,
                    name: s.to.clone(),
                    signal: Signal::Table(table),
                    texts: Some(texts.into()),
                });
                continue;
            }
            let mut signal = self.signal(&s.signal, &context)?;
            if let Signal::Table(table) = &mut signal {
                // Integer, Boolean and discrete Real inputs hold each row's value.
                table.hold = v.kind.base_type() != BaseType::Real
                    || v.variability == cosim_fmi::description::Variability::Discrete;
            }
            signal
                .check()
                .map_err(|why| self.err(format!("{context}: signal {}: {why}", signal.kind())))?;
            self.check_source_type(&signal, v, &context)?;
            out.push(Source {
                target,
                name: s.to.clone(),
                signal,
                texts: None,
            });
        }
        Ok(out)
    }

    fn check_source_type(
        &self,
        signal: &Signal,
        v: &ScalarVariable,
        context: &str,
    ) -> Result<(), ExperimentError> {
        let base = v.kind.base_type();
        let levels: Vec<f64> = match signal {
            Signal::Shape(Shape::Constant { value }) => vec![*value],
            Signal::Shape(Shape::Step { before, after, .. }) => vec![*before, *after],
            Signal::Table(table) => table.values.clone(),
            Signal::Shape(_) => Vec::new(),
        };
        match base {
            BaseType::Real => Ok(()),
            // Taken from a table of texts before this (see `sources`).
            BaseType::String => Ok(()),
            BaseType::Integer | BaseType::Boolean if levels.is_empty() => Err(self.err(format!(
                "{context}: a {} signal can only drive a Real input, but \"{}\" is {}; use a constant or \
                 step signal, or a table",
                signal.kind(),
                v.name,
                base.name()
            ))),
            BaseType::Integer => match levels.iter().find(|x| {
                x.fract() != 0.0 || !(f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(*x)
            }) {
                Some(x) => Err(self.err(format!(
                    "{context}: \"{}\" is an Integer input, but the signal has the value {x}; use whole numbers from {} to {}",
                    v.name,
                    i32::MIN,
                    i32::MAX
                ))),
                None => Ok(()),
            },
            BaseType::Boolean => match levels.iter().find(|x| **x != 0.0 && **x != 1.0) {
                Some(x) => Err(self.err(format!(
                    "{context}: \"{}\" is a Boolean input, but the signal has the value {x}; use 0 (false) or \
                     1 (true)",
                    v.name
                ))),
                None => Ok(()),
            },
        }
    }

    fn signal(&self, spec: &SignalSpec, context: &str) -> Result<Signal, ExperimentError> {
        Ok(match spec.clone() {
            SignalSpec::Constant { value } => Signal::Shape(Shape::Constant { value }),
            SignalSpec::Step { t0, before, after } => {
                Signal::Shape(Shape::Step { t0, before, after })
            }
            SignalSpec::Ramp { t0, t1, from, to } => {
                Signal::Shape(Shape::Ramp { t0, t1, from, to })
            }
            SignalSpec::PulseTrain {
                t0,
                period,
                width,
                low,
                high,
            } => Signal::Shape(Shape::PulseTrain {
                t0,
                period,
                width,
                low,
                high,
            }),
            SignalSpec::CosinePulse {
                t0,
                duration,
                amplitude,
            } => Signal::Shape(Shape::CosinePulse {
                t0,
                duration,
                amplitude,
            }),
            SignalSpec::Table { file, column } => {
                let path = self.exp.dir.join(&file);
                let table = Table::load(&path, &column).map_err(|e| ExperimentError::Table {
                    file: self.exp.file.clone(),
                    context: context.to_string(),
                    table: path.clone(),
                    line: e.line,
                    message: e.message,
                })?;
                Signal::Table(table)
            }
        })
    }
}
