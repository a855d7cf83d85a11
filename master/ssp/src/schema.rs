//! The SSP 1.0 schemas' rules, checked by hand.
//!
//! No Rust crate validates XML Schema (the XSD validators are C libraries), so the
//! rules of SystemStructureDescription.xsd, SystemStructureCommon.xsd,
//! SystemStructureParameterValues.xsd and SystemStructureParameterMapping.xsd are
//! written out here as a table: per element type its attributes (type, required)
//! and its content model (an ordered sequence of particles, each a choice of
//! elements with a minimum and maximum count). Every violation is reported with
//! the file, line and column and what the schema wants. Annotation contents,
//! `ParameterValues` and `ParameterMapping` inline contents are `xs:any` with lax
//! processing in the 1.0 schemas; the inline parameter sets and mappings are
//! checked against their own element types, as a 1.1 validator would.
//! tests/python/test_ssp.py compares it with the published XSDs (lxml, on fmpy's
//! copies of them): malformed documents refused by both at the same line, our
//! exports accepted by both. Not checked: that `id` attributes are unique NCNames.

use crate::SspError;
use crate::xml::{Document, Element, SSB, SSC, SSD, SSM, SSV, prefix_of};

/// An attribute's value space.
#[derive(Clone, Copy)]
enum Kind {
    String,
    Double,
    Int,
    Boolean,
    /// A SSP version: `1.` and digits, optionally `-` and anything.
    Version,
    DateTime,
    OneOf(&'static [&'static str]),
    /// A string of at least one character (the elements' names).
    Name,
    /// A whitespace-separated list of xs:double.
    Doubles,
}

#[derive(Clone, Copy)]
struct Attr {
    name: &'static str,
    kind: Kind,
    required: bool,
}

fn opt(name: &'static str, kind: Kind) -> Attr {
    Attr {
        name,
        kind,
        required: false,
    }
}

fn req(name: &'static str, kind: Kind) -> Attr {
    Attr {
        name,
        kind,
        required: true,
    }
}

/// One particle of a sequence: any of `elements`, `min..=max` times in a row.
struct Particle {
    elements: Vec<(&'static str, &'static str, T)>,
    min: u32,
    max: u32,
}

const MANY: u32 = u32::MAX;

fn p(elements: &[(&'static str, &'static str, T)], min: u32, max: u32) -> Particle {
    Particle {
        elements: elements.to_vec(),
        min,
        max,
    }
}

/// At most one of this element.
fn optional(ns: &'static str, name: &'static str, t: T) -> Particle {
    p(&[(ns, name, t)], 0, 1)
}

/// One or more of this element.
fn some(ns: &'static str, name: &'static str, t: T) -> Particle {
    p(&[(ns, name, t)], 1, MANY)
}

/// The element types of the four schemas.
#[derive(Clone, Copy, Debug, PartialEq)]
enum T {
    SystemStructureDescription,
    System,
    /// Component and SignalDictionaryReference (`TElement` and annotations).
    Component,
    SignalDictionaryReference,
    Elements,
    Connectors,
    Connector,
    Connections,
    Connection,
    ConnectionGeometry,
    ElementGeometry,
    SystemGeometry,
    GraphicalElements,
    Note,
    ConnectorGeometry,
    SignalDictionaries,
    SignalDictionary,
    ParameterBindings,
    ParameterBinding,
    ParameterValues,
    InlineParameterMapping,
    DefaultExperiment,
    Annotations,
    Annotation,
    Enumerations,
    Enumeration,
    Item,
    Units,
    Unit,
    BaseUnit,
    TypeReal,
    TypeEmpty,
    TypeEnumeration,
    TypeBinary,
    LinearTransformation,
    BooleanMapping,
    BooleanMapEntry,
    IntegerMapping,
    IntegerMapEntry,
    EnumerationMapping,
    EnumerationMapEntry,
    ParameterSet,
    Parameters,
    Parameter,
    ValueReal,
    ValueInteger,
    ValueBoolean,
    ValueString,
    ValueEnumeration,
    ValueBinary,
    ParameterMapping,
    MappingEntry,
    /// Anything (lax: annotations' contents, an SSB dictionary, which is not read).
    Any,
}

fn base() -> Vec<Attr> {
    vec![opt("id", Kind::String), opt("description", Kind::String)]
}

fn top_level() -> Vec<Attr> {
    vec![
        opt("author", Kind::String),
        opt("fileversion", Kind::String),
        opt("copyright", Kind::String),
        opt("license", Kind::String),
        opt("generationTool", Kind::String),
        opt("generationDateAndTime", Kind::DateTime),
    ]
}

fn type_choice() -> Particle {
    p(
        &[
            (SSC, "Real", T::TypeReal),
            (SSC, "Integer", T::TypeEmpty),
            (SSC, "Boolean", T::TypeEmpty),
            (SSC, "String", T::TypeEmpty),
            (SSC, "Enumeration", T::TypeEnumeration),
            (SSC, "Binary", T::TypeBinary),
        ],
        0,
        1,
    )
}

fn transformation_choice() -> Particle {
    p(
        &[
            (SSC, "LinearTransformation", T::LinearTransformation),
            (SSC, "BooleanMappingTransformation", T::BooleanMapping),
            (SSC, "IntegerMappingTransformation", T::IntegerMapping),
            (
                SSC,
                "EnumerationMappingTransformation",
                T::EnumerationMapping,
            ),
        ],
        0,
        1,
    )
}

/// `TElement`'s head: connectors, geometry, parameter bindings.
fn element_head() -> Vec<Particle> {
    vec![
        optional(SSD, "Connectors", T::Connectors),
        optional(SSD, "ElementGeometry", T::ElementGeometry),
        optional(SSD, "ParameterBindings", T::ParameterBindings),
    ]
}

fn join(mut a: Vec<Attr>, b: impl IntoIterator<Item = Attr>) -> Vec<Attr> {
    a.extend(b);
    a
}

fn then(mut a: Vec<Particle>, b: impl IntoIterator<Item = Particle>) -> Vec<Particle> {
    a.extend(b);
    a
}

/// Attributes and content of each type; `None` content: anything (lax).
fn spec(t: T) -> (Vec<Attr>, Option<Vec<Particle>>) {
    use Kind::*;
    let source_base = OneOf(&["SSD", "component"]);
    let boxed = || {
        vec![
            req("x1", Double),
            req("y1", Double),
            req("x2", Double),
            req("y2", Double),
        ]
    };
    let name = || req("name", String);
    // TElement's (System, Component, SignalDictionaryReference) has minLength 1.
    let element_name = || req("name", Name);
    let annotations = |ns: &'static str| optional(ns, "Annotations", T::Annotations);
    match t {
        T::SystemStructureDescription => (
            join(join(base(), [req("version", Version), name()]), top_level()),
            Some(vec![
                p(&[(SSD, "System", T::System)], 1, 1),
                optional(SSD, "Enumerations", T::Enumerations),
                optional(SSD, "Units", T::Units),
                optional(SSD, "DefaultExperiment", T::DefaultExperiment),
                annotations(SSD),
            ]),
        ),
        T::System => (
            join(base(), [element_name()]),
            Some(then(
                element_head(),
                [
                    optional(SSD, "Elements", T::Elements),
                    optional(SSD, "Connections", T::Connections),
                    optional(SSD, "SignalDictionaries", T::SignalDictionaries),
                    optional(SSD, "SystemGeometry", T::SystemGeometry),
                    optional(SSD, "GraphicalElements", T::GraphicalElements),
                    annotations(SSD),
                ],
            )),
        ),
        T::Component => (
            join(
                base(),
                [
                    element_name(),
                    opt("type", String),
                    req("source", String),
                    opt(
                        "implementation",
                        OneOf(&["any", "ModelExchange", "CoSimulation"]),
                    ),
                ],
            ),
            Some(then(element_head(), [annotations(SSD)])),
        ),
        T::SignalDictionaryReference => (
            join(base(), [element_name(), req("dictionary", String)]),
            Some(then(element_head(), [annotations(SSD)])),
        ),
        T::Elements => (
            vec![],
            Some(vec![p(
                &[
                    (SSD, "Component", T::Component),
                    (
                        SSD,
                        "SignalDictionaryReference",
                        T::SignalDictionaryReference,
                    ),
                    (SSD, "System", T::System),
                ],
                1,
                MANY,
            )]),
        ),
        T::Connectors => (vec![], Some(vec![some(SSD, "Connector", T::Connector)])),
        T::Connector => (
            join(
                base(),
                [
                    name(),
                    req(
                        "kind",
                        OneOf(&[
                            "input",
                            "output",
                            "parameter",
                            "calculatedParameter",
                            "inout",
                        ]),
                    ),
                ],
            ),
            Some(vec![
                type_choice(),
                optional(SSD, "ConnectorGeometry", T::ConnectorGeometry),
                annotations(SSD),
            ]),
        ),
        T::Connections => (vec![], Some(vec![some(SSD, "Connection", T::Connection)])),
        T::Connection => (
            join(
                base(),
                [
                    opt("startElement", String),
                    req("startConnector", String),
                    opt("endElement", String),
                    req("endConnector", String),
                    opt("suppressUnitConversion", Boolean),
                ],
            ),
            Some(vec![
                transformation_choice(),
                optional(SSD, "ConnectionGeometry", T::ConnectionGeometry),
                annotations(SSD),
            ]),
        ),
        T::ConnectionGeometry => (
            vec![req("pointsX", Doubles), req("pointsY", Doubles)],
            Some(vec![]),
        ),
        T::ElementGeometry => (
            join(
                boxed(),
                [
                    opt("rotation", Double),
                    opt("iconSource", String),
                    opt("iconRotation", Double),
                    opt("iconFlip", Boolean),
                    opt("iconFixedAspectRatio", Boolean),
                ],
            ),
            Some(vec![]),
        ),
        T::SystemGeometry => (boxed(), Some(vec![])),
        T::GraphicalElements => (vec![], Some(vec![some(SSD, "Note", T::Note)])),
        T::Note => (join(boxed(), [req("text", String)]), Some(vec![])),
        T::ConnectorGeometry => (vec![req("x", Double), req("y", Double)], Some(vec![])),
        T::SignalDictionaries => (
            vec![],
            Some(vec![some(SSD, "SignalDictionary", T::SignalDictionary)]),
        ),
        T::SignalDictionary => (
            join(base(), [opt("type", String), opt("source", String), name()]),
            Some(vec![optional(SSB, "SignalDictionary", T::Any)]),
        ),
        T::ParameterBindings => (
            vec![],
            Some(vec![some(SSD, "ParameterBinding", T::ParameterBinding)]),
        ),
        T::ParameterBinding => (
            join(
                base(),
                [
                    opt("type", String),
                    opt("source", String),
                    opt("sourceBase", source_base),
                    opt("prefix", String),
                ],
            ),
            Some(vec![
                optional(SSD, "ParameterValues", T::ParameterValues),
                optional(SSD, "ParameterMapping", T::InlineParameterMapping),
                annotations(SSD),
            ]),
        ),
        T::ParameterValues => (
            vec![],
            Some(vec![optional(SSV, "ParameterSet", T::ParameterSet)]),
        ),
        T::InlineParameterMapping => (
            join(
                base(),
                [
                    opt("type", String),
                    opt("source", String),
                    opt("sourceBase", source_base),
                ],
            ),
            Some(vec![optional(SSM, "ParameterMapping", T::ParameterMapping)]),
        ),
        T::DefaultExperiment => (
            vec![opt("startTime", Double), opt("stopTime", Double)],
            Some(vec![annotations(SSD)]),
        ),
        T::Annotations => (vec![], Some(vec![some(SSC, "Annotation", T::Annotation)])),
        T::Annotation => (vec![req("type", String)], None),
        T::Enumerations => (vec![], Some(vec![some(SSC, "Enumeration", T::Enumeration)])),
        T::Enumeration => (
            join(base(), [name()]),
            Some(vec![some(SSC, "Item", T::Item), annotations(SSC)]),
        ),
        T::Item => (vec![name(), req("value", Int)], Some(vec![])),
        T::Units => (vec![], Some(vec![some(SSC, "Unit", T::Unit)])),
        T::Unit => (
            join(base(), [name()]),
            Some(vec![
                p(&[(SSC, "BaseUnit", T::BaseUnit)], 1, 1),
                annotations(SSC),
            ]),
        ),
        T::BaseUnit => (
            ["kg", "m", "s", "A", "K", "mol", "cd", "rad"]
                .into_iter()
                .map(|n| opt(n, Int))
                .chain([opt("factor", Double), opt("offset", Double)])
                .collect(),
            Some(vec![]),
        ),
        T::TypeReal => (vec![opt("unit", String)], Some(vec![])),
        T::TypeEmpty => (vec![], Some(vec![])),
        T::TypeEnumeration => (vec![name()], Some(vec![])),
        T::TypeBinary => (vec![opt("mime-type", String)], Some(vec![])),
        T::LinearTransformation => (
            vec![opt("factor", Double), opt("offset", Double)],
            Some(vec![]),
        ),
        T::BooleanMapping => (
            vec![],
            Some(vec![some(SSC, "MapEntry", T::BooleanMapEntry)]),
        ),
        T::BooleanMapEntry => (
            vec![req("source", Boolean), req("target", Boolean)],
            Some(vec![]),
        ),
        T::IntegerMapping => (
            vec![],
            Some(vec![some(SSC, "MapEntry", T::IntegerMapEntry)]),
        ),
        T::IntegerMapEntry => (vec![req("source", Int), req("target", Int)], Some(vec![])),
        T::EnumerationMapping => (
            vec![],
            Some(vec![some(SSC, "MapEntry", T::EnumerationMapEntry)]),
        ),
        T::EnumerationMapEntry => (
            vec![req("source", String), req("target", String)],
            Some(vec![]),
        ),
        T::ParameterSet => (
            join(
                join(vec![req("version", Version)], base()),
                join(vec![name()], top_level()),
            ),
            Some(vec![
                p(&[(SSV, "Parameters", T::Parameters)], 1, 1),
                optional(SSV, "Enumerations", T::Enumerations),
                optional(SSV, "Units", T::Units),
                annotations(SSV),
            ]),
        ),
        T::Parameters => (
            vec![],
            Some(vec![p(&[(SSV, "Parameter", T::Parameter)], 0, MANY)]),
        ),
        T::Parameter => (
            join(base(), [name()]),
            Some(vec![
                p(
                    &[
                        (SSV, "Real", T::ValueReal),
                        (SSV, "Integer", T::ValueInteger),
                        (SSV, "Boolean", T::ValueBoolean),
                        (SSV, "String", T::ValueString),
                        (SSV, "Enumeration", T::ValueEnumeration),
                        (SSV, "Binary", T::ValueBinary),
                    ],
                    1,
                    1,
                ),
                annotations(SSV),
            ]),
        ),
        T::ValueReal => (
            vec![req("value", Double), opt("unit", String)],
            Some(vec![]),
        ),
        T::ValueInteger => (vec![req("value", Int)], Some(vec![])),
        T::ValueBoolean => (vec![req("value", Boolean)], Some(vec![])),
        T::ValueString => (vec![req("value", String)], Some(vec![])),
        T::ValueEnumeration => (
            vec![req("value", String), opt("name", String)],
            Some(vec![]),
        ),
        T::ValueBinary => (
            vec![opt("mime-type", String), req("value", String)],
            Some(vec![]),
        ),
        T::ParameterMapping => (
            join(join(vec![req("version", Version)], base()), top_level()),
            Some(vec![
                p(&[(SSM, "MappingEntry", T::MappingEntry)], 0, MANY),
                annotations(SSM),
            ]),
        ),
        T::MappingEntry => (
            join(
                base(),
                [
                    req("source", String),
                    req("target", String),
                    opt("suppressUnitConversion", Boolean),
                ],
            ),
            Some(vec![transformation_choice(), annotations(SSM)]),
        ),
        T::Any => (vec![], None),
    }
}

/// Checks a document whose root is one of the three SSP root elements.
pub fn check(doc: &Document) -> Result<(), SspError> {
    let root = &doc.root;
    let t = if root.is(SSD, "SystemStructureDescription") {
        T::SystemStructureDescription
    } else if root.is(SSV, "ParameterSet") {
        T::ParameterSet
    } else if root.is(SSM, "ParameterMapping") {
        T::ParameterMapping
    } else {
        return Err(doc.error(
            root,
            format!(
                "the root element is <{}> (namespace \"{}\"); an SSP file's root is ssd:SystemStructureDescription \
                 (xmlns:ssd=\"{SSD}\"), ssv:ParameterSet (xmlns:ssv=\"{SSV}\") or ssm:ParameterMapping \
                 (xmlns:ssm=\"{SSM}\")",
                root.qname(),
                root.ns
            ),
        ));
    };
    check_element(doc, root, t)
}

fn check_element(doc: &Document, e: &Element, t: T) -> Result<(), SspError> {
    let (attrs, content) = spec(t);
    for a in &e.attributes {
        // xsi:schemaLocation and the like are every XML Schema document's.
        if a.ns == "http://www.w3.org/2001/XMLSchema-instance" {
            continue;
        }
        if !a.ns.is_empty() {
            return Err(doc.error(
                e,
                format!(
                    "<{}> has the attribute {}:{}, which the schema does not allow (attributes of SSP elements \
                     have no namespace); put tool-specific data in an ssc:Annotation",
                    e.qname(),
                    prefix_of(&a.ns),
                    a.name
                ),
            ));
        }
        let Some(spec) = attrs.iter().find(|s| s.name == a.name) else {
            let allowed: Vec<&str> = attrs.iter().map(|s| s.name).collect();
            return Err(doc.error(
                e,
                format!(
                    "<{}> has the attribute \"{}\", which the schema does not allow{}",
                    e.qname(),
                    a.name,
                    if allowed.is_empty() {
                        "; it takes no attributes".to_string()
                    } else {
                        format!(" (allowed: {})", allowed.join(", "))
                    }
                ),
            ));
        };
        if let Err(why) = check_value(spec.kind, &a.value) {
            return Err(doc.error(
                e,
                format!(
                    "<{}> attribute {}=\"{}\": {why}",
                    e.qname(),
                    a.name,
                    a.value
                ),
            ));
        }
    }
    for spec in attrs.iter().filter(|s| s.required) {
        if e.attr(spec.name).is_none() {
            return Err(doc.error(
                e,
                format!(
                    "<{}> lacks the required attribute \"{}\"",
                    e.qname(),
                    spec.name
                ),
            ));
        }
    }
    let Some(particles) = content else {
        return Ok(());
    };
    if !e.text.trim().is_empty() {
        return Err(doc.error(
            e,
            format!(
                "<{}> holds text (\"{}\"), which the schema does not allow; values go in attributes",
                e.qname(),
                e.text.trim().chars().take(40).collect::<String>()
            ),
        ));
    }
    let mut k = 0;
    let children = &e.children;
    for particle in &particles {
        let mut count = 0;
        while k < children.len() && count < particle.max {
            let c = &children[k];
            let Some(&(_, _, ct)) = particle
                .elements
                .iter()
                .find(|(ns, name, _)| c.is(ns, name))
            else {
                break;
            };
            check_element(doc, c, ct)?;
            count += 1;
            k += 1;
        }
        if count < particle.min {
            let names = particle_names(particle);
            let found = children
                .get(k)
                .map_or("nothing".to_string(), |c| format!("<{}>", c.qname()));
            let at = children.get(k).unwrap_or(e);
            return Err(doc.error(
                at,
                format!(
                    "<{}> needs {}{names} here, but has {found}",
                    e.qname(),
                    if particle.min > 1 { "more of " } else { "" },
                ),
            ));
        }
    }
    if let Some(c) = children.get(k) {
        let allowed: Vec<String> = particles.iter().map(particle_names).collect();
        let why = if particles
            .iter()
            .any(|p| p.elements.iter().any(|(ns, name, _)| c.is(ns, name)))
        {
            "is out of order or repeated".to_string()
        } else {
            "is not allowed here".to_string()
        };
        return Err(doc.error(
            c,
            format!(
                "<{}> in <{}> {why} (the schema allows, in this order: {})",
                c.qname(),
                e.qname(),
                if allowed.is_empty() {
                    "no elements".to_string()
                } else {
                    allowed.join(", ")
                }
            ),
        ));
    }
    Ok(())
}

fn particle_names(p: &Particle) -> String {
    let names: Vec<String> = p
        .elements
        .iter()
        .map(|(ns, name, _)| format!("<{}:{name}>", prefix_of(ns)))
        .collect();
    names.join(" or ")
}

/// Checks a value against its XML Schema type, saying what is expected.
fn check_value(kind: Kind, v: &str) -> Result<(), String> {
    let t = v.trim();
    match kind {
        Kind::String => Ok(()),
        Kind::Name => {
            if v.is_empty() {
                Err("expected a name of at least one character".into())
            } else {
                Ok(())
            }
        }
        Kind::Doubles => {
            if t.split_whitespace().all(|x| parse_double(x).is_some()) {
                Ok(())
            } else {
                Err("expected a list of xs:double separated by spaces".into())
            }
        }
        Kind::Double => parse_double(t)
            .map(|_| ())
            .ok_or_else(|| "expected an xs:double such as 0.5, -1e-3, INF or NaN".to_string()),
        Kind::Int => t
            .parse::<i32>()
            .map(|_| ())
            .map_err(|_| "expected an xs:int (a 32-bit integer such as 0 or -12)".to_string()),
        Kind::Boolean => parse_boolean(t)
            .map(|_| ())
            .ok_or_else(|| "expected an xs:boolean: true, false, 1 or 0".to_string()),
        Kind::Version => {
            let ok = t.strip_prefix("1.").is_some_and(|rest| {
                let digits = rest.split('-').next().unwrap_or("");
                !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit())
            });
            if ok {
                Ok(())
            } else {
                Err("expected a version \"1.<digits>\" (SSP 1.0 files say version=\"1.0\")".into())
            }
        }
        Kind::DateTime => {
            // YYYY-MM-DDThh:mm:ss with optional fraction and zone.
            let b = t.as_bytes();
            let ok = b.len() >= 19
                && b[4] == b'-'
                && b[7] == b'-'
                && b[10] == b'T'
                && b[13] == b':'
                && b[16] == b':'
                && [0, 1, 2, 3, 5, 6, 8, 9, 11, 12, 14, 15, 17, 18]
                    .iter()
                    .all(|&i| b[i].is_ascii_digit());
            if ok {
                Ok(())
            } else {
                Err("expected an xs:dateTime such as 2026-12-21T17:00:00Z".into())
            }
        }
        Kind::OneOf(values) => {
            if values.contains(&v) {
                Ok(())
            } else {
                Err(format!("expected one of {}", values.join(", ")))
            }
        }
    }
}

/// An xs:double: a decimal or exponent form, INF, -INF, +INF or NaN.
pub fn parse_double(t: &str) -> Option<f64> {
    match t {
        "INF" | "+INF" => return Some(f64::INFINITY),
        "-INF" => return Some(f64::NEG_INFINITY),
        "NaN" => return Some(f64::NAN),
        _ => {}
    }
    // Rust also reads "inf", "nan", "infinity": not xs:double.
    if t.is_empty()
        || !t
            .chars()
            .all(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '+' | '-'))
    {
        return None;
    }
    t.parse::<f64>().ok()
}

/// An xs:boolean.
pub fn parse_boolean(t: &str) -> Option<bool> {
    match t {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

/// An xs:double as written: Rust's shortest round-trip form, with INF, -INF, NaN.
pub fn format_double(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x == f64::INFINITY {
        "INF".into()
    } else if x == f64::NEG_INFINITY {
        "-INF".into()
    } else {
        format!("{x:?}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::xml::parse;
    use std::path::Path;

    const NS: &str = r#"xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon""#;

    fn checked(body: &str) -> Result<(), SspError> {
        let text = format!(
            "<ssd:SystemStructureDescription {NS} name=\"s\" version=\"1.0\">\n{body}\n</ssd:SystemStructureDescription>"
        );
        check(&parse(&text, Path::new("t.ssd"))?)
    }

    #[test]
    fn a_minimal_system_passes() {
        checked(r#"<ssd:System name="root"/>"#).unwrap();
        checked(
            r#"<ssd:System name="root"><ssd:Elements><ssd:Component name="a" source="a.fmu"><ssd:Connectors><ssd:Connector name="x" kind="input"><ssc:Real unit="m"/></ssd:Connector></ssd:Connectors></ssd:Component></ssd:Elements></ssd:System>
<ssd:DefaultExperiment startTime="0" stopTime="INF"/>"#,
        )
        .unwrap();
    }

    #[test]
    fn each_rule_is_reported_where_it_is_broken() {
        let cases = [
            (
                r#"<ssd:System/>"#,
                2,
                "lacks the required attribute \"name\"",
            ),
            (
                r#"<ssd:System name="r" colour="red"/>"#,
                2,
                "does not allow",
            ),
            (
                r#"<ssd:System name="r"/>
<ssd:System name="q"/>"#,
                3,
                "out of order or repeated",
            ),
            (
                r#"<ssd:DefaultExperiment/>
<ssd:System name="r"/>"#,
                2,
                "needs <ssd:System>",
            ),
            (
                r#"<ssd:System name="r"><ssd:Connectors><ssd:Connector name="x" kind="sideways"/></ssd:Connectors></ssd:System>"#,
                2,
                "expected one of input, output",
            ),
            (
                r#"<ssd:System name="r"/>
<ssd:DefaultExperiment stopTime="soon"/>"#,
                3,
                "xs:double",
            ),
            (r#"<ssd:System name="r">text</ssd:System>"#, 2, "holds text"),
            (
                r#"<ssd:Sytem name="r"/>"#,
                2,
                "needs <ssd:System> here, but has <ssd:Sytem>",
            ),
            (
                r#"<ssd:System name="r"/>
<ssd:Extra/>"#,
                3,
                "is not allowed here",
            ),
        ];
        for (body, line, says) in cases {
            let e = checked(body).unwrap_err();
            assert!(e.message.contains(says), "{body}: {e}");
            assert_eq!(e.position.map(|p| p.0), Some(line), "{body}: {e}");
        }
    }

    #[test]
    fn xs_double_and_boolean_are_the_schema_types_not_rusts() {
        for ok in ["0", "-1.5e-3", "INF", "-INF", "NaN", "1E3", ".5"] {
            assert!(parse_double(ok).is_some(), "{ok}");
        }
        for bad in ["inf", "nan", "infinity", "", "1,5", "0x10"] {
            assert!(parse_double(bad).is_none(), "{bad}");
        }
        assert_eq!(parse_boolean("1"), Some(true));
        assert_eq!(parse_boolean("True"), None);
        for x in [0.1, -1e-300, 1.0 / 3.0, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(parse_double(&format_double(x)), Some(x));
        }
    }
}
