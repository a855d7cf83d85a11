//! Reading a `modelDescription.xml` into the typed [`ModelDescription`].
//!
//! The XML is first read with quick-xml into a small element tree that keeps the
//! 1-based line and column of every element, then converted into the typed
//! structures. Every error names the file, line and column, and the variable it
//! concerns when there is one. Elements the master does not use
//! (`VendorAnnotations`, `Annotations`, `Tool`, `SourceFiles`, enumeration items, ...)
//! are skipped.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};

use super::model::*;

/// Why a model description could not be read: a [`ParseErrorKind`], boxed so
/// that results stay small. Its `Display` is `file:line:col: what is wrong`.
#[derive(Debug)]
pub struct ParseError(Box<ParseErrorKind>);

impl ParseError {
    /// What went wrong, and where.
    pub fn kind(&self) -> &ParseErrorKind {
        &self.0
    }

    /// The kind, unboxed.
    pub fn into_kind(self) -> ParseErrorKind {
        *self.0
    }

    /// Where the error is (`None` when the file could not be read).
    pub fn location(&self) -> Option<&Location> {
        self.0.location()
    }
}

impl From<ParseErrorKind> for ParseError {
    fn from(kind: ParseErrorKind) -> Self {
        ParseError(Box::new(kind))
    }
}

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for ParseError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        std::error::Error::source(&*self.0)
    }
}

/// The kinds of [`ParseError`].
#[derive(Debug, thiserror::Error)]
pub enum ParseErrorKind {
    /// The file could not be read.
    #[error("{}: cannot read the model description: {source}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file is not well-formed XML (or not UTF-8).
    #[error("{location}: malformed XML: {message}")]
    Xml {
        /// Where the XML parser stopped.
        location: Location,
        /// The XML parser's message.
        message: String,
    },
    /// The root element is not `<fmiModelDescription>`.
    #[error(
        "{location}: the root element is <{found}>, but an FMI model description must have \
         the root element <fmiModelDescription>"
    )]
    WrongRoot {
        /// Where the root element starts.
        location: Location,
        /// Its name.
        found: String,
    },
    /// `fmiVersion` is not `"2.0"`.
    #[error(
        "{location}: the model description declares fmiVersion=\"{version}\" (FMI {version}), \
         but only FMI 2.0 (fmiVersion=\"2.0\") is supported; use an FMI 2.0 co-simulation \
         export of the model"
    )]
    UnsupportedVersion {
        /// Where `<fmiModelDescription>` starts.
        location: Location,
        /// The declared version.
        version: String,
    },
    /// A required attribute is absent.
    #[error(
        "{location}: <{element}>{} is missing the required attribute \"{attribute}\"",
        variable_note(variable)
    )]
    MissingAttribute {
        /// Where the element starts.
        location: Location,
        /// The element, e.g. `ScalarVariable`.
        element: String,
        /// The missing attribute.
        attribute: &'static str,
        /// The variable concerned (its name, or `#i` when the name itself is missing).
        variable: Option<String>,
    },
    /// An attribute's value cannot be parsed (number, boolean, enumeration value).
    #[error(
        "{location}: <{element}>{}: attribute {attribute}=\"{value}\" is not valid: expected {expected}",
        variable_note(variable)
    )]
    InvalidValue {
        /// Where the element starts.
        location: Location,
        /// The element, e.g. `Real`.
        element: String,
        /// The attribute.
        attribute: &'static str,
        /// Its value as written.
        value: String,
        /// What a valid value looks like.
        expected: &'static str,
        /// The variable concerned.
        variable: Option<String>,
    },
    /// A `<ScalarVariable>` without a type element.
    #[error(
        "{location}: variable \"{variable}\" has no type element; a <ScalarVariable> needs \
         exactly one of <Real>, <Integer>, <Boolean>, <String> or <Enumeration>"
    )]
    MissingType {
        /// Where the `<ScalarVariable>` starts.
        location: Location,
        /// The variable.
        variable: String,
    },
    /// A `<ScalarVariable>` with more than one type element.
    #[error(
        "{location}: variable \"{variable}\" has a second type element <{second}> after \
         <{first}>; a <ScalarVariable> needs exactly one of <Real>, <Integer>, <Boolean>, \
         <String> or <Enumeration>"
    )]
    MultipleTypes {
        /// Where the second type element starts.
        location: Location,
        /// The variable.
        variable: String,
        /// The first type element.
        first: String,
        /// The second one.
        second: String,
    },
    /// A `<SimpleType>` without exactly one type element.
    #[error(
        "{location}: <SimpleType name=\"{name}\"> has {}; it needs exactly one of <Real>, \
         <Integer>, <Boolean>, <String> or <Enumeration>",
        if found.is_empty() { "no type element".to_owned() } else { found.join(" and ") }
    )]
    SimpleTypeElements {
        /// Where the `<SimpleType>` starts.
        location: Location,
        /// The type's name.
        name: String,
        /// The type elements found (none, or more than one).
        found: Vec<String>,
    },
}

impl ParseErrorKind {
    /// Where the error is (`None` for [`ParseErrorKind::Io`]).
    pub fn location(&self) -> Option<&Location> {
        match self {
            ParseErrorKind::Io { .. } => None,
            ParseErrorKind::Xml { location, .. }
            | ParseErrorKind::WrongRoot { location, .. }
            | ParseErrorKind::UnsupportedVersion { location, .. }
            | ParseErrorKind::MissingAttribute { location, .. }
            | ParseErrorKind::InvalidValue { location, .. }
            | ParseErrorKind::MissingType { location, .. }
            | ParseErrorKind::MultipleTypes { location, .. }
            | ParseErrorKind::SimpleTypeElements { location, .. } => Some(location),
        }
    }
}

fn variable_note(variable: &Option<String>) -> String {
    match variable {
        Some(name) => format!(" (variable \"{name}\")"),
        None => String::new(),
    }
}

/// Reads and parses the model description at `path`.
pub fn parse_file(path: &Path) -> Result<ModelDescription, ParseError> {
    let bytes = std::fs::read(path).map_err(|source| ParseErrorKind::Io {
        file: path.to_owned(),
        source,
    })?;
    let xml = match std::str::from_utf8(&bytes) {
        Ok(xml) => xml,
        Err(error) => {
            let valid = &bytes[..error.valid_up_to()];
            // The valid prefix is UTF-8, so positions in it are exact.
            let prefix = std::str::from_utf8(valid).unwrap_or_default();
            let lines = LineIndex::new(prefix);
            return Err(ParseErrorKind::Xml {
                location: lines.location(path, prefix.len()),
                message: format!(
                    "the file is not valid UTF-8 (invalid byte 0x{:02x}); FMI 2.0 model \
                     descriptions must be UTF-8 encoded",
                    bytes[error.valid_up_to()]
                ),
            }
            .into());
        }
    };
    parse(xml, path)
}

/// Parses the text of a model description; `file` is only used in locations.
pub fn parse(xml: &str, file: &Path) -> Result<ModelDescription, ParseError> {
    let xml = xml.strip_prefix('\u{feff}').unwrap_or(xml);
    let root = read_tree(xml, file)?;
    Builder { file }.model_description(&root)
}

// ---------------------------------------------------------------------------
// Element tree

/// An XML element with its attributes and position; text content is dropped.
#[derive(Debug)]
struct Element {
    name: String,
    attributes: Vec<(String, String)>,
    line: usize,
    column: usize,
    children: Vec<Element>,
}

impl Element {
    fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(key, _)| key == name)
            .map(|(_, value)| value.as_str())
    }

    fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|child| child.name == name)
    }

    fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |child| child.name == name)
    }
}

/// Byte offset to 1-based line and column (in characters), for the messages of
/// every XML reader (the SSP reader's too).
pub struct LineIndex<'a> {
    text: &'a str,
    starts: Vec<usize>,
}

impl<'a> LineIndex<'a> {
    pub fn new(text: &'a str) -> Self {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { text, starts }
    }

    /// Line and column of byte `offset` (past the end: of the end).
    pub fn line_column(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = self.starts.partition_point(|&start| start <= offset) - 1;
        let start = self.starts[line];
        let column = match self.text.get(start..offset) {
            Some(prefix) => prefix.chars().count(),
            None => offset - start,
        };
        (line + 1, column + 1)
    }

    fn location(&self, file: &Path, offset: usize) -> Location {
        let (line, column) = self.line_column(offset);
        Location {
            file: file.to_owned(),
            line,
            column,
        }
    }
}

fn read_tree(xml: &str, file: &Path) -> Result<Element, ParseError> {
    let lines = LineIndex::new(xml);
    let mut reader = Reader::from_str(xml);
    let xml_error = |offset: u64, message: String| -> ParseError {
        ParseErrorKind::Xml {
            location: lines.location(file, usize::try_from(offset).unwrap_or(usize::MAX)),
            message,
        }
        .into()
    };
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let position = reader.buffer_position();
        let event = match reader.read_event() {
            Ok(event) => event,
            Err(error) => return Err(xml_error(reader.error_position(), error.to_string())),
        };
        let finished = match event {
            Event::Start(start) => {
                stack.push(element(&start, position, &lines).map_err(|m| xml_error(position, m))?);
                None
            }
            Event::Empty(start) => {
                Some(element(&start, position, &lines).map_err(|m| xml_error(position, m))?)
            }
            Event::End(_) => stack.pop(),
            Event::Text(text) => {
                if stack.is_empty() && !text.iter().all(u8::is_ascii_whitespace) {
                    return Err(xml_error(
                        position,
                        "text outside the root element".to_owned(),
                    ));
                }
                None
            }
            Event::CData(_) if stack.is_empty() => {
                return Err(xml_error(
                    position,
                    "CDATA outside the root element".to_owned(),
                ));
            }
            Event::Eof => {
                if let Some(open) = stack.last() {
                    return Err(xml_error(
                        position,
                        format!(
                            "unexpected end of file: <{}> opened at line {}, column {} is \
                             never closed",
                            open.name, open.line, open.column
                        ),
                    ));
                }
                break;
            }
            _ => None,
        };
        if let Some(done) = finished {
            match stack.last_mut() {
                Some(parent) => parent.children.push(done),
                None if root.is_some() => {
                    return Err(xml_error(
                        position,
                        format!(
                            "a second root element <{}>; an XML document has exactly one",
                            done.name
                        ),
                    ));
                }
                None => root = Some(done),
            }
        }
    }
    root.ok_or_else(|| {
        xml_error(
            xml.len() as u64,
            "the document has no root element (expected <fmiModelDescription>)".to_owned(),
        )
    })
}

fn element(
    start: &BytesStart<'_>,
    position: u64,
    lines: &LineIndex<'_>,
) -> Result<Element, String> {
    let name = String::from_utf8_lossy(start.name().as_ref()).into_owned();
    let mut attributes = Vec::new();
    for attribute in start.attributes() {
        let attribute = attribute.map_err(|error| format!("in <{name}>: {error}"))?;
        let key = String::from_utf8_lossy(attribute.key.as_ref()).into_owned();
        let value = attribute
            .unescape_value()
            .map_err(|error| format!("in <{name}>, attribute {key}: {error}"))?
            .into_owned();
        attributes.push((key, value));
    }
    let (line, column) = lines.line_column(usize::try_from(position).unwrap_or(usize::MAX));
    Ok(Element {
        name,
        attributes,
        line,
        column,
        children: Vec::new(),
    })
}

// ---------------------------------------------------------------------------
// Typed conversion

const EXPECT_REAL: &str = "a floating-point number such as 0.5, -1e-3 or INF";
const EXPECT_INT: &str = "a 32-bit integer such as 0 or -12";
const EXPECT_UINT: &str = "an unsigned 32-bit integer such as 0 or 42";
const EXPECT_INDEX: &str = "a variable index (a positive integer)";
const EXPECT_BOOL: &str = "a boolean: true, false, 1 or 0";
const EXPECT_INDICES: &str = "a space-separated list of variable indices such as \"1 4 7\"";
const EXPECT_CAUSALITY: &str =
    "one of parameter, calculatedParameter, input, output, local, independent";
const EXPECT_VARIABILITY: &str = "one of constant, fixed, tunable, discrete, continuous";
const EXPECT_INITIAL: &str = "one of exact, approx, calculated";

struct Builder<'a> {
    file: &'a Path,
}

/// The variable an element belongs to, for messages.
type Var<'a> = Option<&'a str>;

impl Builder<'_> {
    fn location(&self, element: &Element) -> Location {
        Location {
            file: self.file.to_owned(),
            line: element.line,
            column: element.column,
        }
    }

    fn required<'e>(
        &self,
        element: &'e Element,
        attribute: &'static str,
        variable: Var<'_>,
    ) -> Result<&'e str, ParseError> {
        element.attribute(attribute).ok_or_else(|| {
            ParseErrorKind::MissingAttribute {
                location: self.location(element),
                element: element.name.clone(),
                attribute,
                variable: variable.map(str::to_owned),
            }
            .into()
        })
    }

    fn invalid(
        &self,
        element: &Element,
        attribute: &'static str,
        value: &str,
        expected: &'static str,
        variable: Var<'_>,
    ) -> ParseError {
        ParseErrorKind::InvalidValue {
            location: self.location(element),
            element: element.name.clone(),
            attribute,
            value: value.to_owned(),
            expected,
            variable: variable.map(str::to_owned),
        }
        .into()
    }

    /// An optional attribute converted with `convert`.
    fn optional<T>(
        &self,
        element: &Element,
        attribute: &'static str,
        expected: &'static str,
        variable: Var<'_>,
        convert: impl FnOnce(&str) -> Option<T>,
    ) -> Result<Option<T>, ParseError> {
        match element.attribute(attribute) {
            None => Ok(None),
            Some(value) => convert(value.trim())
                .map(Some)
                .ok_or_else(|| self.invalid(element, attribute, value, expected, variable)),
        }
    }

    fn number<T: FromStr>(
        &self,
        element: &Element,
        attribute: &'static str,
        expected: &'static str,
        variable: Var<'_>,
    ) -> Result<Option<T>, ParseError> {
        self.optional(element, attribute, expected, variable, |text| {
            text.parse().ok()
        })
    }

    fn real(
        &self,
        element: &Element,
        attribute: &'static str,
        variable: Var<'_>,
    ) -> Result<Option<f64>, ParseError> {
        self.number(element, attribute, EXPECT_REAL, variable)
    }

    fn int(
        &self,
        element: &Element,
        attribute: &'static str,
        variable: Var<'_>,
    ) -> Result<Option<i32>, ParseError> {
        self.number(element, attribute, EXPECT_INT, variable)
    }

    fn boolean(
        &self,
        element: &Element,
        attribute: &'static str,
        variable: Var<'_>,
    ) -> Result<Option<bool>, ParseError> {
        self.optional(element, attribute, EXPECT_BOOL, variable, parse_bool)
    }

    fn flag(&self, element: &Element, attribute: &'static str) -> Result<bool, ParseError> {
        Ok(self.boolean(element, attribute, None)?.unwrap_or(false))
    }

    fn text(element: &Element, attribute: &str) -> Option<String> {
        element.attribute(attribute).map(str::to_owned)
    }

    fn model_description(&self, root: &Element) -> Result<ModelDescription, ParseError> {
        if root.name != "fmiModelDescription" {
            return Err(ParseErrorKind::WrongRoot {
                location: self.location(root),
                found: root.name.clone(),
            }
            .into());
        }
        let version = self.required(root, "fmiVersion", None)?;
        if version.trim() != "2.0" {
            return Err(ParseErrorKind::UnsupportedVersion {
                location: self.location(root),
                version: version.to_owned(),
            }
            .into());
        }
        let model_name = self.required(root, "modelName", None)?.to_owned();
        let guid = self.required(root, "guid", None)?.to_owned();

        let co_simulation = root
            .child("CoSimulation")
            .map(|element| self.co_simulation(element))
            .transpose()?;
        let units = match root.child("UnitDefinitions") {
            Some(definitions) => definitions
                .children_named("Unit")
                .map(|unit| self.unit(unit))
                .collect::<Result<_, _>>()?,
            None => Vec::new(),
        };
        let type_definitions: Vec<SimpleType> = match root.child("TypeDefinitions") {
            Some(definitions) => definitions
                .children_named("SimpleType")
                .map(|simple| self.simple_type(simple))
                .collect::<Result<_, _>>()?,
            None => Vec::new(),
        };
        let log_categories = match root.child("LogCategories") {
            Some(categories) => categories
                .children_named("Category")
                .map(|category| self.required(category, "name", None).map(str::to_owned))
                .collect::<Result<_, _>>()?,
            None => Vec::new(),
        };
        let default_experiment = root
            .child("DefaultExperiment")
            .map(|element| -> Result<_, ParseError> {
                Ok(DefaultExperiment {
                    start_time: self.real(element, "startTime", None)?,
                    stop_time: self.real(element, "stopTime", None)?,
                    tolerance: self.real(element, "tolerance", None)?,
                    step_size: self.real(element, "stepSize", None)?,
                })
            })
            .transpose()?;
        let variables = match root.child("ModelVariables") {
            Some(variables) => variables
                .children_named("ScalarVariable")
                .enumerate()
                .map(|(i, variable)| self.variable(variable, i + 1, &type_definitions))
                .collect::<Result<_, _>>()?,
            None => Vec::new(),
        };
        let model_structure = match root.child("ModelStructure") {
            Some(structure) => ModelStructure {
                outputs: self.unknowns(structure, "Outputs")?,
                derivatives: self.unknowns(structure, "Derivatives")?,
                initial_unknowns: self.unknowns(structure, "InitialUnknowns")?,
            },
            None => ModelStructure::default(),
        };

        Ok(ModelDescription {
            file: self.file.to_owned(),
            fmi_version: version.to_owned(),
            model_name,
            guid,
            description: Self::text(root, "description"),
            author: Self::text(root, "author"),
            version: Self::text(root, "version"),
            generation_tool: Self::text(root, "generationTool"),
            variable_naming_convention: Self::text(root, "variableNamingConvention"),
            co_simulation,
            has_model_exchange: root.child("ModelExchange").is_some(),
            units,
            type_definitions,
            log_categories,
            default_experiment,
            variables,
            model_structure,
        })
    }

    fn co_simulation(&self, element: &Element) -> Result<CoSimulation, ParseError> {
        Ok(CoSimulation {
            model_identifier: self.required(element, "modelIdentifier", None)?.to_owned(),
            needs_execution_tool: self.flag(element, "needsExecutionTool")?,
            can_handle_variable_communication_step_size: self
                .flag(element, "canHandleVariableCommunicationStepSize")?,
            can_interpolate_inputs: self.flag(element, "canInterpolateInputs")?,
            max_output_derivative_order: self
                .number(element, "maxOutputDerivativeOrder", EXPECT_UINT, None)?
                .unwrap_or(0),
            can_run_asynchronuously: self.flag(element, "canRunAsynchronuously")?,
            can_be_instantiated_only_once_per_process: self
                .flag(element, "canBeInstantiatedOnlyOncePerProcess")?,
            can_not_use_memory_management_functions: self
                .flag(element, "canNotUseMemoryManagementFunctions")?,
            can_get_and_set_fmu_state: self.flag(element, "canGetAndSetFMUstate")?,
            can_serialize_fmu_state: self.flag(element, "canSerializeFMUstate")?,
            provides_directional_derivative: self.flag(element, "providesDirectionalDerivative")?,
        })
    }

    fn unit(&self, element: &Element) -> Result<Unit, ParseError> {
        let name = self.required(element, "name", None)?.to_owned();
        let base_unit = element
            .child("BaseUnit")
            .map(|base| -> Result<_, ParseError> {
                let exponent =
                    |attribute| Ok::<_, ParseError>(self.int(base, attribute, None)?.unwrap_or(0));
                Ok(BaseUnit {
                    kg: exponent("kg")?,
                    m: exponent("m")?,
                    s: exponent("s")?,
                    a: exponent("A")?,
                    k: exponent("K")?,
                    mol: exponent("mol")?,
                    cd: exponent("cd")?,
                    rad: exponent("rad")?,
                    factor: self.real(base, "factor", None)?.unwrap_or(1.0),
                    offset: self.real(base, "offset", None)?.unwrap_or(0.0),
                })
            })
            .transpose()?;
        let display_units = element
            .children_named("DisplayUnit")
            .map(|display| -> Result<_, ParseError> {
                Ok(DisplayUnit {
                    name: self.required(display, "name", None)?.to_owned(),
                    factor: self.real(display, "factor", None)?.unwrap_or(1.0),
                    offset: self.real(display, "offset", None)?.unwrap_or(0.0),
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(Unit {
            name,
            base_unit,
            display_units,
        })
    }

    fn simple_type(&self, element: &Element) -> Result<SimpleType, ParseError> {
        let name = self.required(element, "name", None)?.to_owned();
        let types: Vec<&Element> = element
            .children
            .iter()
            .filter(|c| type_element(&c.name).is_some())
            .collect();
        let [typed] = types[..] else {
            return Err(ParseErrorKind::SimpleTypeElements {
                location: self.location(element),
                name,
                found: types.iter().map(|t| format!("<{}>", t.name)).collect(),
            }
            .into());
        };
        let base_type = type_element(&typed.name).unwrap_or(BaseType::Real);
        let (unit, min, max) = match base_type {
            BaseType::Real => (
                Self::text(typed, "unit"),
                self.real(typed, "min", None)?,
                self.real(typed, "max", None)?,
            ),
            BaseType::Integer => (
                None,
                self.int(typed, "min", None)?.map(f64::from),
                self.int(typed, "max", None)?.map(f64::from),
            ),
            BaseType::Boolean | BaseType::String => (None, None, None),
        };
        let mut items = Vec::new();
        if typed.name == "Enumeration" {
            for item in typed.children_named("Item") {
                let name = self.required(item, "name", None)?.to_owned();
                self.required(item, "value", None)?;
                let value = self.int(item, "value", None)?.unwrap_or_default();
                items.push((name, value));
            }
        }
        Ok(SimpleType {
            name,
            base_type,
            unit,
            min,
            max,
            items,
            location: self.location(element),
        })
    }

    fn variable(
        &self,
        element: &Element,
        index: usize,
        types: &[SimpleType],
    ) -> Result<ScalarVariable, ParseError> {
        let unnamed = format!("#{index}");
        let name = self.required(element, "name", Some(&unnamed))?;
        let var = Some(name);
        let value_reference = self.required(element, "valueReference", var)?;
        let value_reference = value_reference.trim().parse::<u32>().map_err(|_| {
            self.invalid(element, "valueReference", value_reference, EXPECT_UINT, var)
        })?;
        let causality = self
            .optional(
                element,
                "causality",
                EXPECT_CAUSALITY,
                var,
                Causality::from_attribute,
            )?
            .unwrap_or(Causality::Local);
        let variability = self
            .optional(
                element,
                "variability",
                EXPECT_VARIABILITY,
                var,
                Variability::from_attribute,
            )?
            .unwrap_or(Variability::Continuous);
        let initial = self.optional(
            element,
            "initial",
            EXPECT_INITIAL,
            var,
            Initial::from_attribute,
        )?;
        let can_handle_multiple_set_per_time_instant =
            self.boolean(element, "canHandleMultipleSetPerTimeInstant", var)?;

        let mut typed = element
            .children
            .iter()
            .filter(|c| type_element(&c.name).is_some());
        let Some(kind_element) = typed.next() else {
            return Err(ParseErrorKind::MissingType {
                location: self.location(element),
                variable: name.to_owned(),
            }
            .into());
        };
        if let Some(second) = typed.next() {
            return Err(ParseErrorKind::MultipleTypes {
                location: self.location(second),
                variable: name.to_owned(),
                first: kind_element.name.clone(),
                second: second.name.clone(),
            }
            .into());
        }
        let kind = self.kind(kind_element, var, types)?;
        Ok(ScalarVariable {
            name: name.to_owned(),
            value_reference,
            description: Self::text(element, "description"),
            causality,
            variability,
            initial,
            can_handle_multiple_set_per_time_instant,
            kind,
            location: self.location(element),
        })
    }

    fn kind(
        &self,
        e: &Element,
        var: Var<'_>,
        types: &[SimpleType],
    ) -> Result<VariableKind, ParseError> {
        let declared_type = Self::text(e, "declaredType");
        Ok(match e.name.as_str() {
            "Real" => {
                let unit = Self::text(e, "unit").or_else(|| {
                    let name = declared_type.as_deref()?;
                    types.iter().find(|t| t.name == name)?.unit.clone()
                });
                VariableKind::Real {
                    start: self.real(e, "start", var)?,
                    unit,
                    display_unit: Self::text(e, "displayUnit"),
                    min: self.real(e, "min", var)?,
                    max: self.real(e, "max", var)?,
                    nominal: self.real(e, "nominal", var)?,
                    derivative: self.number(e, "derivative", EXPECT_INDEX, var)?,
                    declared_type,
                }
            }
            "Integer" => VariableKind::Integer {
                declared_type,
                start: self.int(e, "start", var)?,
                min: self.int(e, "min", var)?,
                max: self.int(e, "max", var)?,
            },
            "Boolean" => VariableKind::Boolean {
                declared_type,
                start: self.boolean(e, "start", var)?,
            },
            "String" => VariableKind::String {
                declared_type,
                start: Self::text(e, "start"),
            },
            _ => VariableKind::Enumeration {
                declared_type: self.required(e, "declaredType", var)?.to_owned(),
                start: self.int(e, "start", var)?,
                min: self.int(e, "min", var)?,
                max: self.int(e, "max", var)?,
            },
        })
    }

    fn unknowns(&self, structure: &Element, list: &str) -> Result<Vec<Unknown>, ParseError> {
        let Some(list) = structure.child(list) else {
            return Ok(Vec::new());
        };
        list.children_named("Unknown")
            .map(|unknown| {
                let index = self.required(unknown, "index", None)?;
                let index = index
                    .trim()
                    .parse::<usize>()
                    .map_err(|_| self.invalid(unknown, "index", index, EXPECT_INDEX, None))?;
                let dependencies =
                    self.optional(unknown, "dependencies", EXPECT_INDICES, None, |text| {
                        text.split_ascii_whitespace()
                            .map(|index| index.parse::<usize>().ok())
                            .collect::<Option<Vec<_>>>()
                    })?;
                Ok(Unknown {
                    index,
                    dependencies,
                    location: self.location(unknown),
                })
            })
            .collect()
    }
}

fn type_element(name: &str) -> Option<BaseType> {
    match name {
        "Real" => Some(BaseType::Real),
        "Integer" | "Enumeration" => Some(BaseType::Integer),
        "Boolean" => Some(BaseType::Boolean),
        "String" => Some(BaseType::String),
        _ => None,
    }
}

fn parse_bool(text: &str) -> Option<bool> {
    match text {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(xml: &str) -> Result<ModelDescription, ParseError> {
        parse(xml, Path::new("t.xml"))
    }

    #[test]
    fn positions_are_one_based_lines_and_character_columns() {
        let xml = "<?xml version=\"1.0\"?>\n<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\">\n  <ModelVariables>\n    <!-- é -->  <ScalarVariable name=\"x\" valueReference=\"0\"><Real/></ScalarVariable>\n  </ModelVariables>\n</fmiModelDescription>\n";
        let md = p(xml).unwrap();
        let location = &md.variables[0].location;
        assert_eq!((location.line, location.column), (4, 17));
    }

    #[test]
    fn defaults_and_unit_fallback() {
        let xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
<TypeDefinitions><SimpleType name="Force"><Real unit="N" min="0"/></SimpleType></TypeDefinitions>
<ModelVariables>
<ScalarVariable name="f" valueReference="3"><Real declaredType="Force"/></ScalarVariable>
<ScalarVariable name="g" valueReference="4"><Real declaredType="Force" unit="kN"/></ScalarVariable>
</ModelVariables></fmiModelDescription>"#;
        let md = p(xml).unwrap();
        assert_eq!(md.variables[0].kind.unit(), Some("N"));
        assert_eq!(md.variables[1].kind.unit(), Some("kN"));
        assert_eq!(md.variables[0].causality, Causality::Local);
        assert_eq!(md.variables[0].variability, Variability::Continuous);
        assert_eq!(md.type_definitions[0].min, Some(0.0));
        assert!(md.co_simulation.is_none());
    }

    #[test]
    fn unclosed_root_is_reported() {
        let error = p(
            "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\">\n<ModelVariables>",
        )
        .unwrap_err();
        let text = error.to_string();
        assert!(text.contains("never closed"), "{text}");
        assert!(text.starts_with("t.xml:2:"), "{text}");
    }

    #[test]
    fn multiple_roots_and_wrong_root() {
        let kind = |xml| p(xml).unwrap_err().into_kind();
        assert!(matches!(kind("<a/><b/>"), ParseErrorKind::Xml { .. }));
        assert!(matches!(kind("<a/>"), ParseErrorKind::WrongRoot { .. }));
        assert!(matches!(kind(""), ParseErrorKind::Xml { .. }));
    }
}
