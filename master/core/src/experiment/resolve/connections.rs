//! `[[connections]]`: output to input, same type, units that agree (or a
//! conversion), each input driven once.

use std::collections::HashMap;

use cosim_fmi::description::{BaseType, Causality, ModelDescription};

use super::{Connection, Conversion, Resolver, VariableRef, causality_name};
use crate::experiment::error::ExperimentError;
use crate::experiment::spec::ConnectionSpec;

/// The factor and offset that convert a value in `from` to `to`, when both units
/// are declared with the same SI base-unit exponents.
fn suggested_conversion(
    from_md: &ModelDescription,
    from: &str,
    to_md: &ModelDescription,
    to: &str,
) -> Option<(f64, f64)> {
    let a = from_md.unit(from)?.base_unit?;
    let b = to_md.unit(to)?.base_unit?;
    let dims = |u: &crate::description::BaseUnit| [u.kg, u.m, u.s, u.a, u.k, u.mol, u.cd, u.rad];
    if dims(&a) != dims(&b) {
        return None;
    }
    // An absent factor means 1 (a zero factor would be meaningless).
    let f = |x: f64| if x == 0.0 { 1.0 } else { x };
    // SI = f_a x + o_a = f_b y + o_b.
    let factor = f(a.factor) / f(b.factor);
    let offset = (a.offset - b.offset) / f(b.factor);
    Some((factor, offset))
}

impl Resolver<'_> {
    pub(super) fn connections(&self) -> Result<Vec<Connection>, ExperimentError> {
        let mut out = Vec::new();
        // Which connection (1-based) drives each input.
        let mut driven: HashMap<VariableRef, usize> = HashMap::new();
        for (k, c) in self.exp.connections.iter().enumerate() {
            let context = format!(
                "connection #{} (from \"{}\" to \"{}\")",
                k + 1,
                c.from,
                c.to
            );
            let connection = self.connection(c, &context)?;
            if let Some(first) = driven.insert(connection.to, k + 1) {
                return Err(self.err(format!(
                    "input \"{}\" is connected twice: by connection #{first} (from \"{}\") and connection \
                     #{} (from \"{}\"); an input takes one value: remove one of them",
                    c.to,
                    self.exp.connections[first - 1].from,
                    k + 1,
                    c.from
                )));
            }
            out.push(connection);
        }
        Ok(out)
    }

    fn connection(&self, c: &ConnectionSpec, context: &str) -> Result<Connection, ExperimentError> {
        let (fi, fv) = self.lookup(&c.from, context)?;
        let (ti, tv) = self.lookup(&c.to, context)?;
        if fv.causality != Causality::Output {
            return Err(self.err(format!(
                "{context}: \"from\" must be an output, but \"{}\" is {}{}",
                c.from,
                causality_name(fv.causality),
                self.nearest_with_causality(fi, &fv.name, Causality::Output, "output")
            )));
        }
        if tv.causality != Causality::Input {
            return Err(self.err(format!(
                "{context}: \"to\" must be an input, but \"{}\" is {}{}",
                c.to,
                causality_name(tv.causality),
                self.nearest_with_causality(ti, &tv.name, Causality::Input, "input")
            )));
        }
        let (ft, tt) = (fv.kind.base_type(), tv.kind.base_type());
        if ft == BaseType::String || tt == BaseType::String {
            return Err(self.err(format!(
                "{context}: String variables cannot be connected (FMI 2.0 co-simulation exchanges \
                 Real, Integer and Boolean values); set the string as a parameter instead"
            )));
        }
        if ft != tt {
            return Err(self.err(format!(
                "{context}: type mismatch: \"{}\" is {} but \"{}\" is {}; connect variables of the same type",
                c.from,
                ft.name(),
                c.to,
                tt.name()
            )));
        }
        for (key, x) in [("gain", c.gain), ("offset", c.offset)].into_iter().chain(
            c.conversion.iter().flat_map(|v| {
                [
                    ("conversion.factor", v.factor),
                    ("conversion.offset", v.offset),
                ]
            }),
        ) {
            if !x.is_finite() {
                return Err(self.err(format!(
                    "{context}: {key} = {x}: it must be a finite number"
                )));
            }
        }
        if ft != BaseType::Real && (c.gain != 1.0 || c.offset != 0.0 || c.conversion.is_some()) {
            return Err(self.err(format!(
                "{context}: gain, offset and conversion apply to Real connections only, and these are {}; \
                 remove them",
                ft.name()
            )));
        }
        match (fv.kind.unit(), tv.kind.unit(), c.conversion) {
            (Some(fu), Some(tu), None) if fu != tu => {
                let (fmd, tmd) = (self.descriptions[fi], self.descriptions[ti]);
                let hint = match suggested_conversion(fmd, fu, tmd, tu) {
                    Some((factor, offset)) => format!(
                        "add conversion = {{ factor = {factor:?}, offset = {offset:?} }} (from the units' \
                         definitions) to the connection"
                    ),
                    None => "add conversion = { factor = ..., offset = ... } (to-value = from-value * factor \
                             + offset) to the connection if the connection is meant"
                        .to_string(),
                };
                return Err(self.err(format!(
                    "{context}: unit mismatch: \"{}\" is in \"{fu}\" but \"{}\" is in \"{tu}\"; {hint}",
                    c.from, c.to
                )));
            }
            _ => {}
        }
        Ok(Connection {
            from: Self::reference(fi, fv),
            to: Self::reference(ti, tv),
            gain: c.gain,
            offset: c.offset,
            conversion: c
                .conversion
                .map(|v| Conversion {
                    factor: v.factor,
                    offset: v.offset,
                })
                .unwrap_or_default(),
        })
    }
}
