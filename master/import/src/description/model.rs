//! Typed contents of an FMI 2.0 `modelDescription.xml` (the parts a co-simulation
//! master uses). Every variable remembers where it was declared, so validation
//! messages can point at file, line and column.

use std::path::PathBuf;

/// Where something was declared: the file and a 1-based line and column.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    pub file: PathBuf,
    pub line: usize,
    pub column: usize,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.file.display(), self.line, self.column)
    }
}

pub use fmi2::{Causality, Initial, Variability};

/// The base type of a variable, with its type-specific attributes.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableKind {
    Real {
        declared_type: Option<String>,
        start: Option<f64>,
        /// The variable's `unit`, or its declared type's when the variable has none.
        unit: Option<String>,
        display_unit: Option<String>,
        min: Option<f64>,
        max: Option<f64>,
        nominal: Option<f64>,
        /// `derivative="i"`: index (1-based) of the variable this is the derivative of.
        derivative: Option<usize>,
    },
    Integer {
        declared_type: Option<String>,
        start: Option<i32>,
        min: Option<i32>,
        max: Option<i32>,
    },
    Boolean {
        declared_type: Option<String>,
        start: Option<bool>,
    },
    String {
        declared_type: Option<String>,
        start: Option<String>,
    },
    Enumeration {
        declared_type: String,
        start: Option<i32>,
        min: Option<i32>,
        max: Option<i32>,
    },
}

/// The base type alone, for type checks of connections and `fmi2Get*`/`fmi2Set*` dispatch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BaseType {
    Real,
    /// Integer and Enumeration (both go through `fmi2GetInteger`).
    Integer,
    Boolean,
    String,
}

impl BaseType {
    pub fn name(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        }
    }
}

impl VariableKind {
    pub fn base_type(&self) -> BaseType {
        match self {
            VariableKind::Real { .. } => BaseType::Real,
            VariableKind::Integer { .. } | VariableKind::Enumeration { .. } => BaseType::Integer,
            VariableKind::Boolean { .. } => BaseType::Boolean,
            VariableKind::String { .. } => BaseType::String,
        }
    }

    /// The unit of a Real, if declared.
    pub fn unit(&self) -> Option<&str> {
        match self {
            VariableKind::Real { unit, .. } => unit.as_deref(),
            _ => None,
        }
    }

    /// Whether a start value is given.
    pub fn has_start(&self) -> bool {
        match self {
            VariableKind::Real { start, .. } => start.is_some(),
            VariableKind::Integer { start, .. } | VariableKind::Enumeration { start, .. } => {
                start.is_some()
            }
            VariableKind::Boolean { start, .. } => start.is_some(),
            VariableKind::String { start, .. } => start.is_some(),
        }
    }
}

/// A `<ScalarVariable>`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    pub description: Option<String>,
    pub causality: Causality,
    pub variability: Variability,
    /// As written in the file (`None` when absent; see [`ScalarVariable::effective_initial`]).
    pub initial: Option<Initial>,
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    pub kind: VariableKind,
    pub location: Location,
}

/// The `<CoSimulation>` element's capability flags.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoSimulation {
    pub model_identifier: String,
    pub needs_execution_tool: bool,
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_run_asynchronuously: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
}

/// A `<Unit>` with its SI base-unit exponents (`<BaseUnit>`), if given.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Unit {
    pub name: String,
    pub base_unit: Option<BaseUnit>,
    pub display_units: Vec<DisplayUnit>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BaseUnit {
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub a: i32,
    pub k: i32,
    pub mol: i32,
    pub cd: i32,
    pub rad: i32,
    pub factor: f64,
    pub offset: f64,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct DisplayUnit {
    pub name: String,
    pub factor: f64,
    pub offset: f64,
}

/// A `<SimpleType>` from `<TypeDefinitions>`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimpleType {
    pub name: String,
    pub base_type: BaseType,
    pub unit: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// An `<Enumeration>`'s `<Item name value>`s, in file order (empty otherwise).
    pub items: Vec<(String, i32)>,
    pub location: Location,
}

impl ModelDescription {
    /// The items of the Enumeration type `declared_type` (empty if it has none).
    pub fn enumeration_items(&self, declared_type: &str) -> &[(String, i32)] {
        self.type_definitions
            .iter()
            .find(|t| t.name == declared_type)
            .map_or(&[], |t| t.items.as_slice())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DefaultExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    pub step_size: Option<f64>,
}

/// An `<Unknown>` of `<ModelStructure>`: a 1-based variable index and its dependencies.
#[derive(Debug, Clone, PartialEq)]
pub struct Unknown {
    pub index: usize,
    /// `None` when the attribute is absent (depends on everything).
    pub dependencies: Option<Vec<usize>>,
    pub location: Location,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelStructure {
    pub outputs: Vec<Unknown>,
    pub derivatives: Vec<Unknown>,
    pub initial_unknowns: Vec<Unknown>,
}

/// A whole modelDescription.xml.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelDescription {
    /// The file it was read from.
    pub file: PathBuf,
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    pub description: Option<String>,
    pub author: Option<String>,
    pub version: Option<String>,
    pub generation_tool: Option<String>,
    pub variable_naming_convention: Option<String>,
    pub co_simulation: Option<CoSimulation>,
    /// Whether a `<ModelExchange>` element is present (the master does not use it).
    pub has_model_exchange: bool,
    pub units: Vec<Unit>,
    pub type_definitions: Vec<SimpleType>,
    pub log_categories: Vec<String>,
    pub default_experiment: Option<DefaultExperiment>,
    pub variables: Vec<ScalarVariable>,
    pub model_structure: ModelStructure,
}

impl ScalarVariable {
    /// `initial` with the standard's default filled in (FMI 2.0 §2.2.7 table) when
    /// the file omits it; `None` where the standard allows none (inputs, independent).
    pub fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        use Causality as C;
        use Variability as V;
        match (self.causality, self.variability) {
            (C::Input | C::Independent, _) => None,
            (_, V::Constant) => Some(Initial::Exact),
            (C::Parameter, _) => Some(Initial::Exact),
            (C::CalculatedParameter, _) => Some(Initial::Calculated),
            (C::Output | C::Local, _) => Some(Initial::Calculated),
        }
    }
}

impl ModelDescription {
    /// The variable with this name.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The co-simulation model identifier (the binary's file name).
    pub fn model_identifier(&self) -> Option<&str> {
        self.co_simulation
            .as_ref()
            .map(|c| c.model_identifier.as_str())
    }

    /// The `<Unit>` with this name.
    pub fn unit(&self, name: &str) -> Option<&Unit> {
        self.units.iter().find(|u| u.name == name)
    }
}
