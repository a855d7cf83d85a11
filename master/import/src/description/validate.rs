//! Checks a parsed [`ModelDescription`] against the rules of the FMI 2.0 standard
//! that a co-simulation master relies on (§2.2.7 variable attributes, §2.2.8
//! ModelStructure, §2.2.9 variable naming), reporting every problem with the
//! location of the variable or element it is about.
//!
//! Two levels ([`Severity`]): what makes a run impossible or wrong is an error (the
//! FMU is refused); incompleteness that fmpy and fmusim tolerate, and that the
//! master does not rely on, is a warning (the FMU runs; `--strict` refuses it). The
//! warnings: a `<ModelStructure>` list that leaves out, repeats or over-lists
//! variables (`<Outputs>`, `<Derivatives>`, `<InitialUnknowns>`: the master takes
//! the outputs from the variables' causality and computes no dependencies from the
//! lists), a name that breaks `variableNamingConvention="structured"` (the master
//! looks variables up by their exact names), and a unit or display unit missing
//! from `<UnitDefinitions>` (units only label the results). Everything else is an
//! error.

use std::collections::{HashMap, HashSet};
use std::fmt;

use super::model::*;

/// Whether a problem refuses the FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Severity {
    /// The FMU cannot be run correctly: it is refused.
    #[default]
    Error,
    /// Incomplete in a way the master does not rely on (and fmpy tolerates): it runs,
    /// with the warning printed; `--strict` refuses it.
    Warning,
}

/// One rule of the standard the model description breaks.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// The variable or element the problem is about (the file's first line for
    /// problems of the whole file).
    pub location: Location,
    /// The variable concerned, if any.
    pub variable: Option<String>,
    /// What is wrong, and what the standard requires.
    pub message: String,
    pub severity: Severity,
}

impl Problem {
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.variable {
            Some(name) => write!(
                f,
                "{}: variable \"{}\": {}",
                self.location, name, self.message
            ),
            None => write!(f, "{}: {}", self.location, self.message),
        }
    }
}

/// Every problem found in `md`, in file order per rule; empty when it is valid.
pub fn validate(md: &ModelDescription) -> Vec<Problem> {
    let mut checker = Checker {
        md,
        problems: Vec::new(),
    };
    checker.interface();
    checker.names();
    checker.value_references();
    checker.type_definitions();
    let mut independent: Option<&ScalarVariable> = None;
    for (i, variable) in md.variables.iter().enumerate() {
        checker.attributes(variable);
        checker.bounds(variable);
        checker.units_and_types(variable);
        checker.derivative(variable, i + 1);
        if variable.causality == Causality::Independent {
            match independent {
                Some(first) => checker.variable_problem(
                    variable,
                    format!(
                        "is a second independent variable (the first is \"{}\" at {}); at \
                         most one variable may have causality=\"independent\"",
                        first.name,
                        at(&first.location)
                    ),
                ),
                None => independent = Some(variable),
            }
        }
    }
    checker.model_structure();
    checker.problems
}

struct Checker<'a> {
    md: &'a ModelDescription,
    problems: Vec<Problem>,
}

/// The cases of the causality x variability table (FMI 2.0 §2.2.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Case {
    /// constant output/local: initial exact.
    A,
    /// fixed/tunable parameter: initial exact.
    B,
    /// fixed/tunable calculatedParameter/local: initial approx or calculated.
    C,
    /// discrete/continuous input: no initial.
    D,
    /// discrete/continuous output: any initial.
    E,
    /// discrete/continuous local: any initial.
    F,
    /// continuous independent: no initial.
    G,
}

fn combination(causality: Causality, variability: Variability) -> Result<Case, &'static str> {
    use Causality as C;
    use Variability as V;
    match (causality, variability) {
        (C::Output | C::Local, V::Constant) => Ok(Case::A),
        (C::Parameter, V::Fixed | V::Tunable) => Ok(Case::B),
        (C::CalculatedParameter | C::Local, V::Fixed | V::Tunable) => Ok(Case::C),
        (C::Input, V::Discrete | V::Continuous) => Ok(Case::D),
        (C::Output, V::Discrete | V::Continuous) => Ok(Case::E),
        (C::Local, V::Discrete | V::Continuous) => Ok(Case::F),
        (C::Independent, V::Continuous) => Ok(Case::G),
        (C::Parameter | C::CalculatedParameter | C::Input, V::Constant) => Err(
            "a constant value never changes and cannot be set, so it can only be an output or a \
             local; use causality=\"parameter\" with variability=\"fixed\" for a value the \
             user sets",
        ),
        (C::Parameter | C::CalculatedParameter, V::Discrete | V::Continuous) => Err(
            "parameters and calculated parameters must have variability \"fixed\" or \"tunable\"",
        ),
        (C::Independent, _) => {
            Err("the independent variable (time) must have variability \"continuous\"")
        }
        (C::Input, V::Fixed | V::Tunable) => Err(
            "inputs must have variability \"discrete\" or \"continuous\"; use \
             causality=\"parameter\" for a fixed or tunable value",
        ),
        (C::Output, V::Fixed | V::Tunable) => Err(
            "outputs must have variability \"constant\", \"discrete\" or \"continuous\"; use \
             causality=\"calculatedParameter\" for a fixed or tunable computed value",
        ),
    }
}

impl Checker<'_> {
    fn file_location(&self) -> Location {
        Location {
            file: self.md.file.clone(),
            line: 1,
            column: 1,
        }
    }

    fn problem(&mut self, location: &Location, variable: Option<&str>, message: String) {
        self.push(Severity::Error, location, variable, message);
    }

    fn push(
        &mut self,
        severity: Severity,
        location: &Location,
        variable: Option<&str>,
        message: String,
    ) {
        self.problems.push(Problem {
            location: location.clone(),
            variable: variable.map(str::to_owned),
            message,
            severity,
        });
    }

    fn variable_problem(&mut self, variable: &ScalarVariable, message: String) {
        self.problem(&variable.location, Some(&variable.name), message);
    }

    /// A [`Severity::Warning`].
    fn warning(&mut self, location: &Location, variable: Option<&str>, message: String) {
        self.push(Severity::Warning, location, variable, message);
    }

    fn variable_warning(&mut self, variable: &ScalarVariable, message: String) {
        self.warning(&variable.location, Some(&variable.name), message);
    }

    fn interface(&mut self) {
        let location = self.file_location();
        match &self.md.co_simulation {
            None if self.md.has_model_exchange => self.problem(
                &location,
                None,
                "the FMU implements only Model Exchange (it has <ModelExchange> but no \
                 <CoSimulation> element); this master runs co-simulation FMUs only: export the \
                 model as an FMI 2.0 Co-Simulation FMU"
                    .to_owned(),
            ),
            None => self.problem(
                &location,
                None,
                "there is no <CoSimulation> element, so the FMU has no co-simulation interface; \
                 export the model as an FMI 2.0 Co-Simulation FMU"
                    .to_owned(),
            ),
            Some(cs) => {
                let id = &cs.model_identifier;
                if id.is_empty() || id.contains(['/', '\\', '\0']) || id == "." || id == ".." {
                    self.problem(
                        &location,
                        None,
                        format!(
                            "<CoSimulation modelIdentifier=\"{id}\"> is not a valid file name; \
                             it names the binary binaries/<platform>/<modelIdentifier>.so"
                        ),
                    );
                }
            }
        }
        if let Some(convention) = &self.md.variable_naming_convention
            && convention != "flat"
            && convention != "structured"
        {
            self.problem(
                &location,
                None,
                format!(
                    "variableNamingConvention=\"{convention}\" is not valid: expected \
                     \"flat\" or \"structured\""
                ),
            );
        }
    }

    fn names(&mut self) {
        let structured = self.md.variable_naming_convention.as_deref() == Some("structured");
        let mut seen: HashMap<&str, &ScalarVariable> = HashMap::new();
        for variable in &self.md.variables {
            if variable.name.is_empty() {
                self.variable_problem(variable, "the variable name is empty".to_owned());
                continue;
            }
            if let Some(first) = seen.get(variable.name.as_str()) {
                let message = format!(
                    "the name is used twice: variable \"{}\" at {} has the same name; variable \
                     names must be unique",
                    first.name,
                    at(&first.location)
                );
                self.variable_problem(variable, message);
            } else {
                seen.insert(&variable.name, variable);
            }
            if structured && !is_structured_name(&variable.name) {
                self.variable_warning(
                    variable,
                    "the name is not valid under variableNamingConvention=\"structured\": \
                     expected dot-separated identifiers (letters, digits, _; or 'quoted'), each \
                     with optional array indices, e.g. a.b[1,2].c, or der(name)"
                        .to_owned(),
                );
            }
        }
    }

    fn value_references(&mut self) {
        struct AliasSet<'v> {
            with_start: Option<&'v ScalarVariable>,
            /// The input or parameter of the set, if any: at most one may be set.
            settable: Option<&'v ScalarVariable>,
        }
        let settable =
            |v: &ScalarVariable| matches!(v.causality, Causality::Input | Causality::Parameter);
        let mut sets: HashMap<(BaseType, u32), AliasSet<'_>> = HashMap::new();
        for variable in &self.md.variables {
            let key = (variable.kind.base_type(), variable.value_reference);
            let Some(set) = sets.get_mut(&key) else {
                sets.insert(
                    key,
                    AliasSet {
                        with_start: variable.kind.has_start().then_some(variable),
                        settable: settable(variable).then_some(variable),
                    },
                );
                continue;
            };
            let (with_start, other_settable) = (set.with_start, set.settable);
            if settable(variable) && set.settable.is_none() {
                set.settable = Some(variable);
            }
            if variable.kind.has_start() && set.with_start.is_none() {
                set.with_start = Some(variable);
            }
            let both_started = with_start.is_some() && variable.kind.has_start();
            if let Some(other) = with_start.filter(|_| variable.kind.has_start()) {
                self.variable_problem(
                    variable,
                    format!(
                        "{} valueReference {} is also used by variable \"{}\" at {}, and both \
                         have a start value; variables sharing a value reference are aliases \
                         of one value, and at most one of them may have a start value",
                        key.0.name(),
                        variable.value_reference,
                        other.name,
                        at(&other.location)
                    ),
                );
            }
            // Aliases may mix outputs, locals and calculated parameters (exporters
            // alias an output with a local), but only one may be set from outside.
            if let Some(other) = other_settable.filter(|_| settable(variable) && !both_started) {
                self.variable_problem(
                    variable,
                    format!(
                        "{} valueReference {} is also used by variable \"{}\" at {}; both are \
                         inputs or parameters, but of variables sharing a value reference (aliases) \
                         at most one may be set from outside (give them distinct value references)",
                        key.0.name(),
                        variable.value_reference,
                        other.name,
                        at(&other.location),
                    ),
                );
            }
        }
    }

    fn type_definitions(&mut self) {
        let mut seen: HashMap<&str, &SimpleType> = HashMap::new();
        for simple in &self.md.type_definitions {
            if let Some(first) = seen.get(simple.name.as_str()) {
                let message = format!(
                    "<SimpleType name=\"{}\"> is declared twice (first at {}); type names must \
                     be unique",
                    simple.name,
                    at(&first.location)
                );
                self.problem(&simple.location, None, message);
            } else {
                seen.insert(&simple.name, simple);
            }
            if let Some(unit) = &simple.unit
                && self.md.unit(unit).is_none()
            {
                let message = format!(
                    "<SimpleType name=\"{}\"> has unit \"{unit}\", which is not declared in \
                     <UnitDefinitions>; add <Unit name=\"{unit}\"/> there",
                    simple.name
                );
                self.problem(&simple.location, None, message);
            }
            if let (Some(min), Some(max)) = (simple.min, simple.max)
                && min > max
            {
                let message = format!(
                    "<SimpleType name=\"{}\"> has min={min} greater than max={max}",
                    simple.name
                );
                self.problem(&simple.location, None, message);
            }
        }
    }

    /// Causality, variability, initial and start.
    fn attributes(&mut self, variable: &ScalarVariable) {
        let (c, v) = (variable.causality, variable.variability);
        let base = variable.kind.base_type();
        if v == Variability::Continuous && base != BaseType::Real {
            self.variable_problem(
                variable,
                format!(
                    "a {} variable has variability=\"continuous\" (the default when the \
                     attribute is omitted), but only Real variables can be continuous; declare \
                     variability=\"discrete\" (or fixed, tunable, constant)",
                    kind_name(&variable.kind)
                ),
            );
        }
        let case = match combination(c, v) {
            Ok(case) => case,
            Err(reason) => {
                self.variable_problem(
                    variable,
                    format!(
                        "causality=\"{}\" with variability=\"{}\" is not allowed: {reason}",
                        c.as_str(),
                        v.as_str()
                    ),
                );
                return;
            }
        };
        if case == Case::G && base != BaseType::Real {
            self.variable_problem(
                variable,
                format!(
                    "the independent variable must be a Real, not {}",
                    kind_name(&variable.kind)
                ),
            );
        }
        if let Some(initial) = variable.initial {
            let allowed: &[Initial] = match case {
                Case::A | Case::B => &[Initial::Exact],
                Case::C => &[Initial::Approx, Initial::Calculated],
                Case::D | Case::G => &[],
                Case::E | Case::F => &[Initial::Exact, Initial::Approx, Initial::Calculated],
            };
            if !allowed.contains(&initial) {
                let expected = if allowed.is_empty() {
                    "no initial attribute at all: remove it".to_owned()
                } else {
                    let names: Vec<String> = allowed
                        .iter()
                        .map(|i| format!("\"{}\"", i.as_str()))
                        .collect();
                    format!("initial {} (or none)", names.join(" or "))
                };
                self.variable_problem(
                    variable,
                    format!(
                        "initial=\"{}\" is not allowed with causality=\"{}\" and \
                         variability=\"{}\": the standard allows {expected}",
                        initial.as_str(),
                        c.as_str(),
                        v.as_str()
                    ),
                );
                return;
            }
        }
        let has_start = variable.kind.has_start();
        let initial_text = match (variable.initial, variable.effective_initial()) {
            (Some(initial), _) => format!("initial=\"{}\"", initial.as_str()),
            (None, Some(initial)) => format!(
                "initial \"{}\" (the default for causality=\"{}\", variability=\"{}\")",
                initial.as_str(),
                c.as_str(),
                v.as_str()
            ),
            (None, None) => String::new(),
        };
        match (c, variable.effective_initial()) {
            (Causality::Independent, _) if has_start => self.variable_problem(
                variable,
                "the independent variable must not have a start value".to_owned(),
            ),
            (Causality::Input, _) if !has_start => self.variable_problem(
                variable,
                "an input needs a start value (the value used until the importer sets it); add \
                 start=\"...\" to its type element"
                    .to_owned(),
            ),
            (_, Some(Initial::Exact | Initial::Approx)) if !has_start => self.variable_problem(
                variable,
                format!(
                    "causality=\"{}\" with {initial_text} needs a start value; add start=\"...\" \
                     to its type element",
                    c.as_str()
                ),
            ),
            (_, Some(Initial::Calculated)) if has_start => self.variable_problem(
                variable,
                format!(
                    "causality=\"{}\" with {initial_text} must not have a start value: the FMU \
                     calculates it; remove start, or declare initial=\"exact\" or \"approx\" \
                     where allowed",
                    c.as_str()
                ),
            ),
            _ => {}
        }
    }

    fn simple_type(&self, declared: Option<&str>) -> Option<&SimpleType> {
        let name = declared?;
        self.md.type_definitions.iter().find(|t| t.name == name)
    }

    /// min <= start <= max, min <= max (with the declared type's min/max as defaults).
    fn bounds(&mut self, variable: &ScalarVariable) {
        let (declared, start, min, max) = match &variable.kind {
            VariableKind::Real {
                declared_type,
                start,
                min,
                max,
                ..
            } => (declared_type.as_deref(), *start, *min, *max),
            VariableKind::Integer {
                declared_type,
                start,
                min,
                max,
            } => (
                declared_type.as_deref(),
                start.map(f64::from),
                min.map(f64::from),
                max.map(f64::from),
            ),
            VariableKind::Enumeration {
                declared_type,
                start,
                min,
                max,
            } => (
                Some(declared_type.as_str()),
                start.map(f64::from),
                min.map(f64::from),
                max.map(f64::from),
            ),
            VariableKind::Boolean { .. } | VariableKind::String { .. } => return,
        };
        let simple = self.simple_type(declared);
        let (min, min_from_type) = match (min, simple.and_then(|t| t.min)) {
            (Some(min), _) => (Some(min), false),
            (None, Some(min)) => (Some(min), true),
            (None, None) => (None, false),
        };
        let (max, max_from_type) = match (max, simple.and_then(|t| t.max)) {
            (Some(max), _) => (Some(max), false),
            (None, Some(max)) => (Some(max), true),
            (None, None) => (None, false),
        };
        let origin = |from_type: bool| {
            if from_type {
                format!(" (of declaredType \"{}\")", declared.unwrap_or_default())
            } else {
                String::new()
            }
        };
        if let (Some(min), Some(max)) = (min, max)
            && min > max
        {
            self.variable_problem(
                variable,
                format!(
                    "min={min}{} is greater than max={max}{}",
                    origin(min_from_type),
                    origin(max_from_type)
                ),
            );
            return;
        }
        let Some(start) = start else { return };
        if let Some(min) = min.filter(|&min| start < min) {
            self.variable_problem(
                variable,
                format!(
                    "start={start} is below min={min}{}; the start value must lie within \
                     [min, max]",
                    origin(min_from_type)
                ),
            );
        }
        if let Some(max) = max.filter(|&max| start > max) {
            self.variable_problem(
                variable,
                format!(
                    "start={start} is above max={max}{}; the start value must lie within \
                     [min, max]",
                    origin(max_from_type)
                ),
            );
        }
    }

    fn units_and_types(&mut self, variable: &ScalarVariable) {
        let declared = match &variable.kind {
            VariableKind::Real { declared_type, .. }
            | VariableKind::Integer { declared_type, .. }
            | VariableKind::Boolean { declared_type, .. }
            | VariableKind::String { declared_type, .. } => declared_type.as_deref(),
            VariableKind::Enumeration { declared_type, .. } => Some(declared_type.as_str()),
        };
        if let Some(name) = declared {
            match self.simple_type(Some(name)) {
                None => self.variable_problem(
                    variable,
                    format!(
                        "declaredType \"{name}\" is not declared in <TypeDefinitions>; add \
                         <SimpleType name=\"{name}\"> there or remove the attribute"
                    ),
                ),
                Some(simple) if simple.base_type != variable.kind.base_type() => {
                    let message = format!(
                        "declaredType \"{name}\" (at {}) is a {} type, but the variable is {}",
                        at(&simple.location),
                        simple.base_type.name(),
                        kind_name(&variable.kind)
                    );
                    self.variable_problem(variable, message);
                }
                Some(_) => {}
            }
        }
        let VariableKind::Real {
            unit, display_unit, ..
        } = &variable.kind
        else {
            return;
        };
        match (unit, display_unit) {
            (Some(unit), display) => match self.md.unit(unit) {
                None => self.variable_warning(
                    variable,
                    format!(
                        "unit \"{unit}\" is not declared in <UnitDefinitions>; add \
                         <Unit name=\"{unit}\"/> there"
                    ),
                ),
                Some(declared) => {
                    if let Some(display) = display
                        && !declared.display_units.iter().any(|d| &d.name == display)
                    {
                        self.variable_warning(
                            variable,
                            format!(
                                "displayUnit \"{display}\" is not a <DisplayUnit> of unit \
                                 \"{unit}\" in <UnitDefinitions>"
                            ),
                        );
                    }
                }
            },
            (None, Some(display)) => self.variable_warning(
                variable,
                format!("displayUnit \"{display}\" is given, but the variable has no unit"),
            ),
            (None, None) => {}
        }
    }

    fn derivative(&mut self, variable: &ScalarVariable, index: usize) {
        let VariableKind::Real {
            derivative: Some(of),
            ..
        } = variable.kind
        else {
            return;
        };
        let count = self.md.variables.len();
        let message = match self.md.variables.get(of.wrapping_sub(1)) {
            _ if of == index => Some(format!("derivative=\"{of}\" refers to the variable itself")),
            None => Some(format!(
                "derivative=\"{of}\" is out of range: there are {count} variables (indices 1 \
                 to {count})"
            )),
            Some(state) if state.kind.base_type() != BaseType::Real => Some(format!(
                "derivative=\"{of}\" refers to \"{}\", which is not a Real",
                state.name
            )),
            Some(_) => None,
        };
        if let Some(message) = message {
            self.variable_problem(variable, message);
        }
    }

    /// The variable with 1-based index `index`, or a problem at `unknown`.
    fn indexed(&mut self, unknown: &Unknown, list: &str) -> Option<&ScalarVariable> {
        let md = self.md;
        let found = md.variables.get(unknown.index.wrapping_sub(1));
        if found.is_none() {
            let count = md.variables.len();
            self.problem(
                &unknown.location,
                None,
                format!(
                    "<Unknown index=\"{}\"> in <{list}> is out of range: there are {count} \
                     variables (indices 1 to {count})",
                    unknown.index
                ),
            );
        }
        found
    }

    /// Range and duplicate checks of one list; the listed variables' indices.
    fn unknown_list(&mut self, unknowns: &[Unknown], list: &str) -> HashSet<usize> {
        let count = self.md.variables.len();
        let mut listed = HashSet::new();
        for unknown in unknowns {
            if let Some(variable) = self.indexed(unknown, list) {
                let name = variable.name.clone();
                if !listed.insert(unknown.index) {
                    self.warning(
                        &unknown.location,
                        Some(&name),
                        format!("is listed twice in <{list}> (index {})", unknown.index),
                    );
                }
            }
            for &dependency in unknown.dependencies.iter().flatten() {
                if dependency == 0 || dependency > count {
                    self.problem(
                        &unknown.location,
                        None,
                        format!(
                            "<Unknown index=\"{}\"> in <{list}> has dependency {dependency}, \
                             which is out of range: there are {count} variables (indices 1 to \
                             {count})",
                            unknown.index
                        ),
                    );
                }
            }
        }
        listed
    }

    fn model_structure(&mut self) {
        let md = self.md;
        let structure = &md.model_structure;

        // Outputs: exactly the causality="output" variables.
        let outputs = self.unknown_list(&structure.outputs, "Outputs");
        let mut reported = HashSet::new();
        for unknown in &structure.outputs {
            if let Some(variable) = md.variables.get(unknown.index.wrapping_sub(1))
                && variable.causality != Causality::Output
                && reported.insert(unknown.index)
            {
                self.warning(
                    &unknown.location,
                    Some(&variable.name),
                    format!(
                        "is listed in <ModelStructure><Outputs> (index {}) but has \
                         causality=\"{}\"; <Outputs> lists exactly the causality=\"output\" \
                         variables",
                        unknown.index,
                        variable.causality.as_str()
                    ),
                );
            }
        }
        for (i, variable) in md.variables.iter().enumerate() {
            if variable.causality == Causality::Output && !outputs.contains(&(i + 1)) {
                self.variable_warning(
                    variable,
                    format!(
                        "is an output but is not listed in <ModelStructure><Outputs>; add \
                         <Unknown index=\"{}\"/> there",
                        i + 1
                    ),
                );
            }
        }

        // Derivatives: Reals with a derivative attribute.
        let derivatives = self.unknown_list(&structure.derivatives, "Derivatives");
        let mut reported = HashSet::new();
        for unknown in &structure.derivatives {
            if let Some(variable) = md.variables.get(unknown.index.wrapping_sub(1)) {
                let has_derivative = matches!(
                    variable.kind,
                    VariableKind::Real {
                        derivative: Some(_),
                        ..
                    }
                );
                if !has_derivative && reported.insert(unknown.index) {
                    self.warning(
                        &unknown.location,
                        Some(&variable.name),
                        format!(
                            "is listed in <ModelStructure><Derivatives> (index {}) but is not a \
                             Real with a derivative attribute",
                            unknown.index
                        ),
                    );
                }
            }
        }

        // InitialUnknowns: outputs (approx/calculated), calculated parameters, and
        // states and derivatives (approx/calculated).
        let mut required: Vec<(usize, &'static str)> = Vec::new();
        let approx_or_calculated = |v: &ScalarVariable| {
            matches!(
                v.effective_initial(),
                Some(Initial::Approx | Initial::Calculated)
            )
        };
        for (i, variable) in md.variables.iter().enumerate() {
            if variable.causality == Causality::Output && approx_or_calculated(variable) {
                required.push((i + 1, "an output with initial approx or calculated"));
            } else if variable.causality == Causality::CalculatedParameter {
                required.push((i + 1, "a calculated parameter"));
            }
        }
        let mut derivative_indices: Vec<usize> = derivatives.iter().copied().collect();
        derivative_indices.sort_unstable();
        for index in derivative_indices {
            let derivative = &md.variables[index - 1];
            if approx_or_calculated(derivative) {
                required.push((
                    index,
                    "a state derivative with initial approx or calculated",
                ));
            }
            if let VariableKind::Real {
                derivative: Some(state),
                ..
            } = derivative.kind
                && let Some(variable) = md.variables.get(state.wrapping_sub(1))
                && approx_or_calculated(variable)
            {
                required.push((
                    state,
                    "a continuous state with initial approx or calculated",
                ));
            }
        }
        let mut required_set: HashMap<usize, &'static str> = HashMap::new();
        for (index, why) in required {
            required_set.entry(index).or_insert(why);
        }
        let initial = self.unknown_list(&structure.initial_unknowns, "InitialUnknowns");
        let mut reported = HashSet::new();
        for unknown in &structure.initial_unknowns {
            if let Some(variable) = md.variables.get(unknown.index.wrapping_sub(1))
                && !required_set.contains_key(&unknown.index)
                && reported.insert(unknown.index)
            {
                let initial_text = variable
                    .effective_initial()
                    .map(|i| format!(", initial {}", i.as_str()))
                    .unwrap_or_default();
                self.warning(
                    &unknown.location,
                    Some(&variable.name),
                    format!(
                        "is listed in <ModelStructure><InitialUnknowns> (index {}) but must \
                         not be (causality=\"{}\"{initial_text}); <InitialUnknowns> lists \
                         exactly the outputs and states/derivatives with initial approx or \
                         calculated, and the calculated parameters",
                        unknown.index,
                        variable.causality.as_str()
                    ),
                );
            }
        }
        let mut missing: Vec<(usize, &'static str)> = required_set
            .into_iter()
            .filter(|(index, _)| !initial.contains(index))
            .collect();
        missing.sort_unstable();
        for (index, why) in missing {
            let variable = &md.variables[index - 1];
            self.variable_warning(
                variable,
                format!(
                    "is {why} but is not listed in <ModelStructure><InitialUnknowns>; add \
                     <Unknown index=\"{index}\"/> there"
                ),
            );
        }
    }
}

/// `line L, column C`: a position in the same file.
fn at(location: &Location) -> String {
    format!("line {}, column {}", location.line, location.column)
}

fn kind_name(kind: &VariableKind) -> &'static str {
    match kind {
        VariableKind::Real { .. } => "Real",
        VariableKind::Integer { .. } => "Integer",
        VariableKind::Boolean { .. } => "Boolean",
        VariableKind::String { .. } => "String",
        VariableKind::Enumeration { .. } => "Enumeration",
    }
}

/// Whether `name` follows FMI 2.0 §2.2.9 `variableNamingConvention="structured"`:
/// `identifier` or `der(identifier[,order])`, where an identifier is
/// dot-separated (B-name or 'Q-name') parts with optional `[i,j,...]` indices.
pub fn is_structured_name(name: &str) -> bool {
    let inner = match name
        .strip_prefix("der(")
        .and_then(|rest| rest.strip_suffix(')'))
    {
        Some(inner) => {
            // der(name, order): an optional ",n" at the end.
            match inner.rsplit_once(',') {
                Some((identifier, order))
                    if !order.trim().is_empty()
                        && order.trim().bytes().all(|b| b.is_ascii_digit())
                        && is_identifier(identifier) =>
                {
                    return true;
                }
                _ => inner,
            }
        }
        None => name,
    };
    is_identifier(inner)
}

fn is_identifier(text: &str) -> bool {
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    loop {
        // One part: B-name or Q-name.
        match chars.get(i) {
            Some('\'') => {
                i += 1;
                let start = i;
                loop {
                    match chars.get(i) {
                        None => return false,
                        Some('\'') => break,
                        Some('\\') => {
                            if !matches!(
                                chars.get(i + 1),
                                Some(
                                    '\'' | '"'
                                        | '?'
                                        | '\\'
                                        | 'a'
                                        | 'b'
                                        | 'f'
                                        | 'n'
                                        | 'r'
                                        | 't'
                                        | 'v'
                                )
                            ) {
                                return false;
                            }
                            i += 2;
                        }
                        Some(c) if c.is_control() => return false,
                        Some(_) => i += 1,
                    }
                }
                if i == start {
                    return false;
                }
                i += 1;
            }
            Some(c) if c.is_ascii_alphabetic() || *c == '_' => {
                while chars
                    .get(i)
                    .is_some_and(|c| c.is_ascii_alphanumeric() || *c == '_')
                {
                    i += 1;
                }
            }
            _ => return false,
        }
        // Optional array indices.
        if chars.get(i) == Some(&'[') {
            i += 1;
            loop {
                while chars.get(i) == Some(&' ') {
                    i += 1;
                }
                let start = i;
                while chars.get(i).is_some_and(char::is_ascii_digit) {
                    i += 1;
                }
                if i == start {
                    return false;
                }
                while chars.get(i) == Some(&' ') {
                    i += 1;
                }
                match chars.get(i) {
                    Some(',') => i += 1,
                    Some(']') => {
                        i += 1;
                        break;
                    }
                    _ => return false,
                }
            }
        }
        match chars.get(i) {
            None => return true,
            Some('.') => i += 1,
            Some(_) => return false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn structured_names() {
        for good in [
            "x",
            "_a1",
            "a.b.c",
            "a[1].b[2,3]",
            "a[1, 2]",
            "der(x)",
            "der(a.b[1])",
            "der(x,2)",
            "'a b'.c",
            "'it\\'s'",
        ] {
            assert!(is_structured_name(good), "{good}");
        }
        for bad in [
            "", "1a", "a..b", "a.", ".a", "a b", "a[]", "a[x]", "a[1", "der(x", "a-b", "''", "a]",
            "der()",
        ] {
            assert!(!is_structured_name(bad), "{bad}");
        }
    }

    #[test]
    fn combination_table() {
        use Causality as C;
        use Variability as V;
        let legal: usize = [
            C::Parameter,
            C::CalculatedParameter,
            C::Input,
            C::Output,
            C::Local,
            C::Independent,
        ]
        .iter()
        .flat_map(|c| {
            [
                V::Constant,
                V::Fixed,
                V::Tunable,
                V::Discrete,
                V::Continuous,
            ]
            .map(move |v| combination(*c, v).is_ok())
        })
        .filter(|ok| *ok)
        .count();
        // The standard's table has 15 legal cells.
        assert_eq!(legal, 15);
    }

    #[test]
    fn problem_display() {
        let problem = Problem {
            location: Location {
                file: "m.xml".into(),
                line: 3,
                column: 5,
            },
            variable: Some("x".into()),
            message: "bad".into(),
            severity: Severity::Error,
        };
        assert_eq!(problem.to_string(), "m.xml:3:5: variable \"x\": bad");
    }
}
