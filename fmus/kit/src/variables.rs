//! The variable table: a model declares each of its variables once, and from that
//! declaration come the value references, the store layout, the set/get checks,
//! the modelDescription.xml and the GUID.
//!
//! ```
//! use fmu_kit::{TableBuilder, Real};
//! let mut t = TableBuilder::new();
//! let gain: Real = t.parameter_real("gain", 2.0, "1", "Gain of the block").min(0.0).tunable().handle();
//! let y: Real = t.output_real("y", "m", "Output").handle();
//! let table = t.finish().unwrap();
//! assert_eq!(table.variables().len(), 2);
//! assert_eq!(gain.value_reference(), 0);
//! assert_eq!(y.value_reference(), 1);
//! ```

use std::collections::HashMap;
use std::fmt;

use crate::units;

pub use fmi2::{Causality, Initial, Variability};

/// The base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    String,
}

impl BaseType {
    pub fn as_str(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        }
    }
}

/// A start value, typed.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

/// An FMI Enumeration type: an Integer variable whose values have names (a
/// preset, a model variant, a solver). The modelDescription lists it under
/// `<TypeDefinitions>`, and tools show and take the names (`ground.preset=sponge`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Enumeration {
    /// The type's name (`<SimpleType name>`), e.g. `Substrate.Preset`.
    pub name: &'static str,
    pub description: &'static str,
    pub items: &'static [EnumItem],
}

/// One named value of an [`Enumeration`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnumItem {
    pub name: &'static str,
    pub value: i32,
    pub description: &'static str,
}

impl Enumeration {
    /// The item of this value, if any.
    pub fn item(&self, value: i32) -> Option<&EnumItem> {
        self.items.iter().find(|i| i.value == value)
    }
}

/// One declared variable: everything the modelDescription says about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub description: String,
    pub value_reference: u32,
    /// Index into the store array of this variable's base type.
    pub slot: u32,
    pub base_type: BaseType,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` where the standard forbids the attribute (inputs).
    pub initial: Option<Initial>,
    pub start: Option<Start>,
    /// SI unit name (see [`crate::units`]); `None` or `"1"` for dimensionless.
    pub unit: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// For an output: the value references of the inputs it depends on directly
    /// (a change of one of them moves the output without a doStep), sorted. Empty:
    /// the output moves only in doStep. [`TableBuilder::feedthrough`] declares them.
    pub depends_on: Vec<u32>,
    /// For an output: the inputs it depends on in initialization mode, where they
    /// differ from [`Self::depends_on`] (the model's initialization computes it
    /// another way: an arm started at rest at its target, a memory still empty);
    /// `None`: the same. [`TableBuilder::initial_feedthrough`] declares them.
    pub initial_depends_on: Option<Vec<u32>>,
    /// For an Integer declared as an [`Enumeration`]: its type.
    pub enumeration: Option<Enumeration>,
}

impl Variable {
    /// True for a Real whose declared bounds exclude `value`; returns the violated bound.
    pub fn bound_violated(&self, value: f64) -> Option<(&'static str, f64)> {
        if let Some(min) = self.min
            && value < min
        {
            return Some(("min", min));
        }
        if let Some(max) = self.max
            && value > max
        {
            return Some(("max", max));
        }
        None
    }
}

/// Any variable handle, by value reference: what [`TableBuilder::feedthrough`]
/// takes (`handle.into()`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarRef(pub u32);

/// A typed handle: what a declaration returns for its base type.
pub trait Handle: Copy {
    const BASE_TYPE: BaseType;
    #[doc(hidden)]
    fn new(vr: u32, slot: u32) -> Self;
}

/// Causality, variability and initial of a fixed parameter and of a discrete output.
const PARAMETER: (Causality, Variability, Option<Initial>) = (
    Causality::Parameter,
    Variability::Fixed,
    Some(Initial::Exact),
);
const OUTPUT: (Causality, Variability, Option<Initial>) = (
    Causality::Output,
    Variability::Discrete,
    Some(Initial::Calculated),
);

macro_rules! handle {
    ($(#[$doc:meta])* $name:ident, $base:ident) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub struct $name {
            vr: u32,
            slot: u32,
        }
        impl $name {
            /// The FMI value reference of this variable.
            pub fn value_reference(self) -> u32 {
                self.vr
            }
            pub(crate) fn slot(self) -> usize {
                self.slot as usize
            }
        }
        impl From<$name> for VarRef {
            fn from(h: $name) -> VarRef {
                VarRef(h.vr)
            }
        }
        impl Handle for $name {
            const BASE_TYPE: BaseType = BaseType::$base;
            fn new(vr: u32, slot: u32) -> Self {
                $name { vr, slot }
            }
        }
    };
}

handle!(
    /// Typed handle of a Real variable; index a [`crate::Store`] with it.
    Real,
    Real
);
handle!(
    /// Typed handle of an Integer variable.
    Integer,
    Integer
);
handle!(
    /// Typed handle of a Boolean variable.
    Boolean,
    Boolean
);
handle!(
    /// Typed handle of a String variable.
    StringVar,
    String
);

/// A mistake in a model's variable table, found when the table is finished.
#[derive(Debug, Clone, PartialEq)]
pub struct TableError {
    pub variable: String,
    pub problem: String,
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "variable table: variable \"{}\": {}",
            self.variable, self.problem
        )
    }
}

impl std::error::Error for TableError {}

/// Collects a model's variable declarations in order; value references are
/// assigned in declaration order starting at 0.
#[derive(Debug, Default)]
pub struct TableBuilder {
    vars: Vec<Variable>,
    counts: [u32; 4],
    /// Declared by [`TableBuilder::feedthrough`] (false) and
    /// [`TableBuilder::initial_feedthrough`] (true), applied by [`TableBuilder::finish`].
    feedthrough: Vec<(VarRef, Vec<VarRef>, bool)>,
}

/// A declaration being refined (bounds, variability); finish it with `.handle()`.
pub struct Decl<'a, H> {
    builder: &'a mut TableBuilder,
    index: usize,
    handle: H,
}

impl<H: Copy> Decl<'_, H> {
    fn var(&mut self) -> &mut Variable {
        &mut self.builder.vars[self.index]
    }
    /// The typed handle the model uses to reach the variable's value.
    pub fn handle(self) -> H {
        self.handle
    }
    /// A parameter that may change between communication steps.
    pub fn tunable(mut self) -> Self {
        self.var().variability = Variability::Tunable;
        self
    }
    /// Sets `initial` explicitly (e.g. `Approx` for an output the master may guess).
    pub fn initial(mut self, initial: Initial) -> Self {
        self.var().initial = Some(initial);
        self
    }
    /// Overrides the variability (e.g. `Discrete` for a sampled Real output).
    pub fn variability(mut self, variability: Variability) -> Self {
        self.var().variability = variability;
        self
    }
}

impl Decl<'_, Real> {
    /// Lower bound: setting a smaller value is refused.
    pub fn min(mut self, min: f64) -> Self {
        self.var().min = Some(min);
        self
    }
    /// Upper bound: setting a larger value is refused.
    pub fn max(mut self, max: f64) -> Self {
        self.var().max = Some(max);
        self
    }
}

impl Decl<'_, Integer> {
    /// Declares the Integer as an Enumeration of `e`: its values are the items'
    /// (min and max their range; [`TableBuilder::finish`] refuses a start value
    /// that is not an item).
    pub fn enumeration(mut self, e: &'static Enumeration) -> Self {
        let values = e.items.iter().map(|i| i.value);
        let (lo, hi) = (values.clone().min(), values.max());
        let v = self.var();
        v.enumeration = Some(*e);
        v.min = lo.map(f64::from);
        v.max = hi.map(f64::from);
        self
    }
    pub fn min(mut self, min: i32) -> Self {
        self.var().min = Some(min as f64);
        self
    }
    pub fn max(mut self, max: i32) -> Self {
        self.var().max = Some(max as f64);
        self
    }
}

impl TableBuilder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a variable; its value reference is its position in the table and
    /// its slot the next free index of its base type's store array.
    #[allow(clippy::too_many_arguments)]
    fn declare<H: Handle>(
        &mut self,
        name: &str,
        description: &str,
        causality: Causality,
        variability: Variability,
        initial: Option<Initial>,
        start: Option<Start>,
        unit: Option<&str>,
    ) -> Decl<'_, H> {
        let vr = self.vars.len() as u32;
        let kind = H::BASE_TYPE as usize;
        let slot = self.counts[kind];
        self.counts[kind] += 1;
        self.vars.push(Variable {
            name: name.to_owned(),
            description: description.to_owned(),
            value_reference: vr,
            slot,
            base_type: H::BASE_TYPE,
            causality,
            variability,
            initial,
            start,
            unit: unit
                .filter(|u| !u.is_empty() && *u != "1")
                .map(str::to_owned),
            min: None,
            max: None,
            depends_on: Vec::new(),
            initial_depends_on: None,
            enumeration: None,
        });
        Decl {
            index: self.vars.len() - 1,
            builder: self,
            handle: H::new(vr, slot),
        }
    }

    /// A fixed Real parameter (`causality="parameter" variability="fixed" initial="exact"`).
    pub fn parameter_real(
        &mut self,
        name: &str,
        start: f64,
        unit: &str,
        description: &str,
    ) -> Decl<'_, Real> {
        let (c, v, i) = PARAMETER;
        self.declare(
            name,
            description,
            c,
            v,
            i,
            Some(Start::Real(start)),
            Some(unit),
        )
    }
    /// A continuous Real input with its start value.
    pub fn input_real(
        &mut self,
        name: &str,
        start: f64,
        unit: &str,
        description: &str,
    ) -> Decl<'_, Real> {
        self.declare(
            name,
            description,
            Causality::Input,
            Variability::Continuous,
            None,
            Some(Start::Real(start)),
            Some(unit),
        )
    }
    /// A continuous Real output computed by the model (`initial="calculated"`).
    pub fn output_real(&mut self, name: &str, unit: &str, description: &str) -> Decl<'_, Real> {
        let (c, _, i) = OUTPUT;
        self.declare(
            name,
            description,
            c,
            Variability::Continuous,
            i,
            None,
            Some(unit),
        )
    }
    /// A Real the model computes and exposes for analysis, not meant for connections.
    pub fn local_real(&mut self, name: &str, unit: &str, description: &str) -> Decl<'_, Real> {
        let (_, _, i) = OUTPUT;
        self.declare(
            name,
            description,
            Causality::Local,
            Variability::Continuous,
            i,
            None,
            Some(unit),
        )
    }

    pub fn parameter_integer(
        &mut self,
        name: &str,
        start: i32,
        description: &str,
    ) -> Decl<'_, Integer> {
        let (c, v, i) = PARAMETER;
        self.declare(
            name,
            description,
            c,
            v,
            i,
            Some(Start::Integer(start)),
            None,
        )
    }
    pub fn input_integer(
        &mut self,
        name: &str,
        start: i32,
        description: &str,
    ) -> Decl<'_, Integer> {
        self.declare(
            name,
            description,
            Causality::Input,
            Variability::Discrete,
            None,
            Some(Start::Integer(start)),
            None,
        )
    }
    pub fn output_integer(&mut self, name: &str, description: &str) -> Decl<'_, Integer> {
        let (c, v, i) = OUTPUT;
        self.declare(name, description, c, v, i, None, None)
    }

    pub fn parameter_boolean(
        &mut self,
        name: &str,
        start: bool,
        description: &str,
    ) -> Decl<'_, Boolean> {
        let (c, v, i) = PARAMETER;
        self.declare(
            name,
            description,
            c,
            v,
            i,
            Some(Start::Boolean(start)),
            None,
        )
    }
    pub fn input_boolean(
        &mut self,
        name: &str,
        start: bool,
        description: &str,
    ) -> Decl<'_, Boolean> {
        self.declare(
            name,
            description,
            Causality::Input,
            Variability::Discrete,
            None,
            Some(Start::Boolean(start)),
            None,
        )
    }
    pub fn output_boolean(&mut self, name: &str, description: &str) -> Decl<'_, Boolean> {
        let (c, v, i) = OUTPUT;
        self.declare(name, description, c, v, i, None, None)
    }

    pub fn parameter_string(
        &mut self,
        name: &str,
        start: &str,
        description: &str,
    ) -> Decl<'_, StringVar> {
        let (c, v, i) = PARAMETER;
        self.declare(
            name,
            description,
            c,
            v,
            i,
            Some(Start::String(start.to_owned())),
            None,
        )
    }
    pub fn output_string(&mut self, name: &str, description: &str) -> Decl<'_, StringVar> {
        let (c, v, i) = OUTPUT;
        self.declare(name, description, c, v, i, None, None)
    }

    /// Declares direct feedthrough: each of `outputs` depends on each of `inputs`
    /// within a communication point (setting the input moves the output before any
    /// doStep, through [`crate::Model::calculate`]). Outputs not named here depend
    /// on no input: the modelDescription says `dependencies=""`, so a master sees no
    /// algebraic loop through them. Calls add up. [`TableBuilder::finish`] refuses a
    /// non-output or non-input.
    pub fn feedthrough(&mut self, outputs: &[VarRef], inputs: &[VarRef]) {
        for o in outputs {
            self.feedthrough.push((*o, inputs.to_vec(), false));
        }
    }

    /// Declares the inputs each of `outputs` depends on in initialization mode
    /// (`<InitialUnknowns>`), for an output whose initialization differs from its
    /// [`Self::feedthrough`], which is otherwise taken: `&[]` says it depends on
    /// none there. Calls add up; the same checks as [`Self::feedthrough`].
    pub fn initial_feedthrough(&mut self, outputs: &[VarRef], inputs: &[VarRef]) {
        for o in outputs {
            self.feedthrough.push((*o, inputs.to_vec(), true));
        }
    }

    /// Checks the table against the standard's rules and freezes it.
    pub fn finish(mut self) -> Result<VariableTable, TableError> {
        for (output, inputs, initial) in std::mem::take(&mut self.feedthrough) {
            let name = |r: VarRef| {
                self.vars
                    .get(r.0 as usize)
                    .map_or_else(|| format!("value reference {}", r.0), |v| v.name.clone())
            };
            let Some(o) = self.vars.get(output.0 as usize) else {
                return Err(TableError {
                    variable: name(output),
                    problem: "feedthrough names a variable that is not in the table".into(),
                });
            };
            if o.causality != Causality::Output {
                return Err(TableError {
                    variable: o.name.clone(),
                    problem: format!(
                        "feedthrough is declared for outputs, and this one has causality=\"{}\"",
                        o.causality.as_str()
                    ),
                });
            }
            for i in &inputs {
                if self.vars.get(i.0 as usize).map(|v| v.causality) != Some(Causality::Input) {
                    return Err(TableError {
                        variable: o.name.clone(),
                        problem: if initial {
                            format!(
                                "initial feedthrough from {}, which is not an input: list inputs only (every parameter is listed for every initial unknown already)",
                                name(*i)
                            )
                        } else {
                            format!(
                                "feedthrough from {}, which is not an input: only inputs are known between communication points",
                                name(*i)
                            )
                        },
                    });
                }
            }
            let o = &mut self.vars[output.0 as usize];
            let deps = if initial {
                o.initial_depends_on.get_or_insert_with(Vec::new)
            } else {
                &mut o.depends_on
            };
            deps.extend(inputs.iter().map(|i| i.0));
            deps.sort_unstable();
            deps.dedup();
        }
        let mut by_name = HashMap::new();
        let mut enumerations = std::collections::BTreeMap::new();
        for v in &self.vars {
            let err = |problem: String| TableError {
                variable: v.name.clone(),
                problem,
            };
            if by_name.insert(v.name.clone(), v.value_reference).is_some() {
                return Err(err("declared twice".into()));
            }
            if !valid_structured_name(&v.name) {
                return Err(err(
                    "is not a valid name (letters, digits and '_' in dot-separated parts, each starting with a letter or '_')".into(),
                ));
            }
            check_combination(v).map_err(err)?;
            if let Some(unit) = &v.unit
                && units::base_unit(unit).is_none()
            {
                return Err(err(format!(
                    "unit \"{unit}\" is not in the kit's unit table (fmu_kit::units); add it there with its SI base-unit exponents"
                )));
            }
            if let (Some(min), Some(max)) = (v.min, v.max)
                && min > max
            {
                return Err(err(format!("min {min} is greater than max {max}")));
            }
            if let Some(Start::Real(s)) = &v.start {
                if !s.is_finite() {
                    return Err(err(format!("start value {s} is not finite")));
                }
                if let Some((bound, b)) = v.bound_violated(*s) {
                    return Err(err(format!("start value {s} violates {bound}={b}")));
                }
            }
            if let Some(Start::Integer(s)) = &v.start
                && let Some((bound, b)) = v.bound_violated(*s as f64)
            {
                return Err(err(format!("start value {s} violates {bound}={b}")));
            }
            if let Some(e) = &v.enumeration {
                check_enumeration(e).map_err(err)?;
                if let Some(Start::Integer(s)) = &v.start
                    && e.item(*s).is_none()
                {
                    return Err(err(format!(
                        "start value {s} is not an item of the enumeration {}",
                        e.name
                    )));
                }
                if let Some(other) = enumerations.insert(e.name, *e)
                    && other != *e
                {
                    return Err(err(format!(
                        "the enumeration {} is declared twice with different items",
                        e.name
                    )));
                }
            }
        }
        Ok(VariableTable {
            vars: self.vars,
            counts: self.counts,
            by_name,
        })
    }
}

fn valid_structured_name(name: &str) -> bool {
    !name.is_empty()
        && name.split('.').all(|part| {
            let mut chars = part.chars();
            matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
                && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        })
}

/// An enumeration's items: at least one, names valid and distinct, values distinct.
fn check_enumeration(e: &Enumeration) -> Result<(), String> {
    if e.items.is_empty() {
        return Err(format!("the enumeration {} has no items", e.name));
    }
    for (k, a) in e.items.iter().enumerate() {
        if !valid_structured_name(a.name) || a.name.contains('.') {
            return Err(format!(
                "the enumeration {}: \"{}\" is not a valid item name",
                e.name, a.name
            ));
        }
        if let Some(b) = e.items[..k]
            .iter()
            .find(|b| b.name == a.name || b.value == a.value)
        {
            return Err(format!(
                "the enumeration {}: items \"{}\" and \"{}\" share a name or a value",
                e.name, b.name, a.name
            ));
        }
    }
    Ok(())
}

/// The FMI 2.0 rules on causality x variability x initial, and on start values.
fn check_combination(v: &Variable) -> Result<(), String> {
    use Causality as C;
    use Variability as V;
    let legal_pair = match v.causality {
        C::Parameter | C::CalculatedParameter => matches!(v.variability, V::Fixed | V::Tunable),
        C::Input => matches!(v.variability, V::Discrete | V::Continuous),
        C::Output => matches!(v.variability, V::Constant | V::Discrete | V::Continuous),
        C::Local => true,
        C::Independent => v.variability == V::Continuous,
    };
    if !legal_pair {
        return Err(format!(
            "causality=\"{}\" with variability=\"{}\" is not allowed by FMI 2.0",
            v.causality.as_str(),
            v.variability.as_str()
        ));
    }
    if v.variability == V::Continuous && v.base_type != BaseType::Real {
        return Err(format!(
            "only Real variables can be continuous, this one is {}",
            v.base_type.as_str()
        ));
    }
    let allowed: &[Initial] = match (v.causality, v.variability) {
        (_, V::Constant) => &[Initial::Exact],
        (C::Parameter, _) => &[Initial::Exact],
        (C::CalculatedParameter, _) => &[Initial::Calculated, Initial::Approx],
        (C::Local, V::Fixed | V::Tunable) => &[Initial::Calculated, Initial::Approx],
        (C::Input | C::Independent, _) => &[],
        (C::Output | C::Local, _) => &[Initial::Calculated, Initial::Exact, Initial::Approx],
    };
    match v.initial {
        None if !allowed.is_empty() => return Err("needs an initial attribute".into()),
        Some(i) if !allowed.contains(&i) => {
            return Err(format!(
                "initial=\"{}\" is not allowed with causality=\"{}\" variability=\"{}\"",
                i.as_str(),
                v.causality.as_str(),
                v.variability.as_str()
            ));
        }
        _ => {}
    }
    let needs_start =
        v.causality == C::Input || matches!(v.initial, Some(Initial::Exact | Initial::Approx));
    match (&v.start, needs_start) {
        (None, true) => Err("needs a start value".into()),
        (Some(_), false) => Err("must not have a start value (initial=\"calculated\")".into()),
        _ => Ok(()),
    }
}

/// A finished, checked variable table.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableTable {
    vars: Vec<Variable>,
    counts: [u32; 4],
    by_name: HashMap<String, u32>,
}

impl VariableTable {
    /// All variables, in value-reference order (`variables()[vr]`).
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }
    /// The variable with this value reference, if any.
    pub fn get(&self, vr: u32) -> Option<&Variable> {
        self.vars.get(vr as usize)
    }
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.by_name.get(name).map(|&vr| &self.vars[vr as usize])
    }
    /// Number of variables of a base type (the length of its store array).
    pub fn count(&self, base_type: BaseType) -> usize {
        self.counts[base_type as usize] as usize
    }
    /// Every enumeration type used, by name.
    pub fn enumerations(&self) -> Vec<Enumeration> {
        let mut by_name = std::collections::BTreeMap::new();
        for e in self.vars.iter().filter_map(|v| v.enumeration) {
            by_name.insert(e.name, e);
        }
        by_name.into_values().collect()
    }
    /// Every unit used, sorted, deduplicated.
    pub fn units(&self) -> Vec<&str> {
        let mut u: Vec<&str> = self.vars.iter().filter_map(|v| v.unit.as_deref()).collect();
        u.sort_unstable();
        u.dedup();
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_follow_declaration_order_and_slots_are_per_type() {
        let mut t = TableBuilder::new();
        let a = t.parameter_real("a", 1.0, "m", "").handle();
        let n = t.parameter_integer("n", 3, "").handle();
        let b = t.output_real("b", "m", "").handle();
        let table = t.finish().unwrap();
        assert_eq!((a.value_reference(), a.slot()), (0, 0));
        assert_eq!((n.value_reference(), n.slot()), (1, 0));
        assert_eq!((b.value_reference(), b.slot()), (2, 1));
        assert_eq!(table.count(BaseType::Real), 2);
        assert_eq!(table.by_name("n").unwrap().value_reference, 1);
    }

    #[test]
    fn illegal_tables_are_refused_with_the_variable_named() {
        let mut t = TableBuilder::new();
        t.parameter_real("x", 1.0, "m", "");
        t.output_real("x", "m", "");
        let e = t.finish().unwrap_err();
        assert_eq!(e.variable, "x");
        assert!(e.problem.contains("declared twice"));

        let mut t = TableBuilder::new();
        t.parameter_real("p", 5.0, "m", "").max(1.0);
        let e = t.finish().unwrap_err();
        assert!(
            e.to_string().contains("start value 5 violates max=1"),
            "{e}"
        );

        let mut t = TableBuilder::new();
        t.parameter_real("p", 1.0, "furlong", "");
        assert!(t.finish().unwrap_err().problem.contains("unit \"furlong\""));

        let mut t = TableBuilder::new();
        t.output_real("y", "m", "").variability(Variability::Fixed);
        assert!(
            t.finish()
                .unwrap_err()
                .problem
                .contains("not allowed by FMI 2.0")
        );

        let mut t = TableBuilder::new();
        t.parameter_real("1bad", 1.0, "m", "");
        assert!(t.finish().unwrap_err().problem.contains("not a valid name"));
    }

    #[test]
    fn feedthrough_is_recorded_sorted_and_checked() {
        let mut t = TableBuilder::new();
        let u = t.input_real("u", 0.0, "m", "").handle();
        let w = t.input_real("w", 0.0, "m", "").handle();
        let y = t.output_real("y", "N", "").handle();
        let z = t.output_real("z", "N", "").handle();
        t.feedthrough(&[y.into()], &[w.into(), u.into()]);
        t.feedthrough(&[y.into()], &[u.into()]);
        let table = t.finish().unwrap();
        assert_eq!(table.get(y.value_reference()).unwrap().depends_on, [0, 1]);
        assert!(
            table
                .get(z.value_reference())
                .unwrap()
                .depends_on
                .is_empty()
        );

        let mut t = TableBuilder::new();
        let u = t.input_real("u", 0.0, "m", "").handle();
        t.feedthrough(&[u.into()], &[u.into()]);
        let e = t.finish().unwrap_err();
        assert!(e.problem.contains("causality=\"input\""), "{e}");

        let mut t = TableBuilder::new();
        let y = t.output_real("y", "N", "").handle();
        let q = t.parameter_real("q", 1.0, "1", "").handle();
        t.feedthrough(&[y.into()], &[q.into()]);
        let e = t.finish().unwrap_err();
        assert!(e.problem.contains("q, which is not an input"), "{e}");
    }

    #[test]
    fn initial_feedthrough_is_kept_apart_and_checked() {
        let mut t = TableBuilder::new();
        let u = t.input_real("u", 0.0, "m", "").handle();
        let w = t.input_real("w", 0.0, "m", "").handle();
        let y = t.output_real("y", "N", "").handle();
        let z = t.output_real("z", "N", "").handle();
        let n = t.output_real("n", "N", "").handle();
        t.feedthrough(&[y.into(), z.into(), n.into()], &[u.into()]);
        t.initial_feedthrough(&[y.into()], &[w.into(), u.into()]);
        t.initial_feedthrough(&[n.into()], &[]);
        let table = t.finish().unwrap();
        let at = |h: Real| table.get(h.value_reference()).unwrap();
        assert_eq!(at(y).depends_on, [0]);
        assert_eq!(at(y).initial_depends_on.as_deref(), Some(&[0, 1][..]));
        // Not declared for initialization: its feedthrough holds there too.
        assert_eq!(at(z).initial_depends_on, None);
        // Declared to depend on none there.
        assert_eq!(at(n).initial_depends_on.as_deref(), Some(&[][..]));

        let mut t = TableBuilder::new();
        let y = t.output_real("y", "N", "").handle();
        let q = t.parameter_real("q", 1.0, "1", "").handle();
        t.initial_feedthrough(&[y.into()], &[q.into()]);
        let e = t.finish().unwrap_err();
        assert_eq!(e.variable, "y");
        assert_eq!(
            e.problem,
            "initial feedthrough from q, which is not an input: list inputs only (every parameter is listed for every initial unknown already)"
        );
    }

    #[test]
    fn an_enumeration_names_its_values_and_refuses_a_start_outside_them() {
        const E: Enumeration = Enumeration {
            name: "Demo.Preset",
            description: "d",
            items: &[
                EnumItem {
                    name: "soft",
                    value: 0,
                    description: "",
                },
                EnumItem {
                    name: "hard",
                    value: 1,
                    description: "",
                },
            ],
        };
        let mut t = TableBuilder::new();
        let p = t.parameter_integer("p", 1, "").enumeration(&E).handle();
        let table = t.finish().unwrap();
        let v = table.get(p.value_reference()).unwrap();
        assert_eq!((v.min, v.max), (Some(0.0), Some(1.0)));
        assert_eq!(table.enumerations(), [E]);
        assert_eq!(E.item(1).unwrap().name, "hard");

        // Values 0 and 2: 1 is inside min..max but names nothing.
        const GAP: Enumeration = Enumeration {
            name: "Demo.Gap",
            description: "",
            items: &[
                EnumItem {
                    name: "low",
                    value: 0,
                    description: "",
                },
                EnumItem {
                    name: "high",
                    value: 2,
                    description: "",
                },
            ],
        };
        let mut t = TableBuilder::new();
        t.parameter_integer("q", 1, "").enumeration(&GAP);
        let e = t.finish().unwrap_err();
        assert_eq!(e.variable, "q");
        assert_eq!(
            e.problem,
            "start value 1 is not an item of the enumeration Demo.Gap"
        );

        const BAD: Enumeration = Enumeration {
            name: "Demo.Bad",
            description: "",
            items: &[
                EnumItem {
                    name: "a",
                    value: 0,
                    description: "",
                },
                EnumItem {
                    name: "a",
                    value: 1,
                    description: "",
                },
            ],
        };
        let mut t = TableBuilder::new();
        t.parameter_integer("p", 0, "").enumeration(&BAD);
        assert!(t.finish().unwrap_err().problem.contains("share a name"));

        const DOTTED: Enumeration = Enumeration {
            name: "Demo.Dotted",
            description: "",
            items: &[EnumItem {
                name: "a.b",
                value: 0,
                description: "",
            }],
        };
        let mut t = TableBuilder::new();
        t.parameter_integer("p", 0, "").enumeration(&DOTTED);
        let e = t.finish().unwrap_err();
        assert_eq!(
            e.problem,
            "the enumeration Demo.Dotted: \"a.b\" is not a valid item name"
        );

        // One type name, two item lists: a tool could not tell which holds.
        const OTHER: Enumeration = Enumeration {
            name: "Demo.Preset",
            ..GAP
        };
        let mut t = TableBuilder::new();
        t.parameter_integer("p", 0, "").enumeration(&E);
        t.parameter_integer("q", 0, "").enumeration(&OTHER);
        let e = t.finish().unwrap_err();
        assert_eq!(e.variable, "q");
        assert!(
            e.problem
                .contains("Demo.Preset is declared twice with different items"),
            "{e}"
        );
    }

    #[test]
    fn structured_names() {
        assert!(valid_structured_name("tibialis_anterior.force"));
        assert!(valid_structured_name("_x.y2"));
        assert!(!valid_structured_name("a..b"));
        assert!(!valid_structured_name("a b"));
        assert!(!valid_structured_name(""));
    }
}
