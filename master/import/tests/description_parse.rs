//! Parsing modelDescription.xml: the real musculotendon description, and one
//! fixture (`tests/fixtures/descriptions/`) per kind of unreadable input, each
//! error naming file, line, column and the variable.

use std::path::{Path, PathBuf};

use cosim_fmi::description::parse::ParseErrorKind;
use cosim_fmi::description::{
    Causality, Initial, ParseError, Variability, VariableKind, parse, parse_file,
};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/descriptions")
        .join(name)
}

/// 1-based line and column of the first occurrence of `needle` in the fixture.
fn position(name: &str, needle: &str) -> (usize, usize) {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    let offset = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle} not in {name}"));
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

/// Parses a fixture that must fail; checks that the message starts with
/// `file:line:col` of `needle` and returns error and message.
fn parse_error(name: &str, needle: &str) -> (ParseError, String) {
    let path = fixture(name);
    let error = parse_file(&path).expect_err(name);
    let message = error.to_string();
    let (line, column) = position(name, needle);
    let prefix = format!("{}:{line}:{column}: ", path.display());
    assert!(
        message.starts_with(&prefix),
        "expected the message to start with {prefix:?}, got {message:?}"
    );
    let location = error.location().expect("a location");
    assert_eq!((location.line, location.column), (line, column));
    (error, message)
}

/// A frozen copy of a description our exporter generated (the live one in
/// modeldescriptions/ changes with the FMU's variable table).
fn musculotendon() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/descriptions/musculotendon.xml")
}

#[test]
fn parses_the_musculotendon_description() {
    let md = parse_file(&musculotendon()).unwrap();
    assert_eq!(md.fmi_version, "2.0");
    assert_eq!(md.guid, "{bb80dc1f-0244-ba07-158b-a5e549326453}");
    assert_eq!(md.model_name, "EMG-driven lower-leg musculotendon model");
    assert_eq!(md.model_identifier(), Some("musculotendon"));
    assert_eq!(md.variable_naming_convention.as_deref(), Some("structured"));
    assert_eq!(md.generation_tool.as_deref(), Some("fmu-kit 0.1.0"));
    assert!(!md.has_model_exchange);
    let cs = md.co_simulation.as_ref().unwrap();
    assert!(cs.can_handle_variable_communication_step_size);
    assert!(cs.can_get_and_set_fmu_state && cs.can_serialize_fmu_state);
    assert!(cs.can_not_use_memory_management_functions);
    assert!(!cs.needs_execution_tool && !cs.can_interpolate_inputs);
    assert_eq!(cs.max_output_derivative_order, 0);

    assert_eq!(md.units.len(), 8);
    let newton = md.unit("N").unwrap().base_unit.unwrap();
    assert_eq!(
        (newton.kg, newton.m, newton.s, newton.factor),
        (1, 1, -2, 1.0)
    );
    assert_eq!(md.log_categories.len(), 7);
    assert_eq!(md.log_categories[0], "logAll");
    let experiment = md.default_experiment.unwrap();
    assert_eq!(experiment.step_size, Some(0.001));
    assert_eq!(experiment.stop_time, Some(1.0));
    assert_eq!(experiment.tolerance, None);

    assert_eq!(md.variables.len(), 70);
    let force = md
        .variable("tibialis_anterior.max_isometric_force")
        .unwrap();
    assert_eq!(force.value_reference, 8);
    assert_eq!(force.causality, Causality::Parameter);
    assert_eq!(force.variability, Variability::Fixed);
    assert_eq!(force.initial, Some(Initial::Exact));
    assert_eq!(force.kind.unit(), Some("N"));
    match &force.kind {
        VariableKind::Real {
            start, min, max, ..
        } => {
            assert_eq!((*start, *min, *max), (Some(905.0), Some(0.0), None));
        }
        other => panic!("not a Real: {other:?}"),
    }
    let tendon = md.variable("tendon_model").unwrap();
    assert!(matches!(
        tendon.kind,
        VariableKind::Integer {
            start: Some(0),
            min: Some(0),
            max: Some(1),
            ..
        }
    ));
    let angle = md.variable("ankle.angle").unwrap();
    assert_eq!(angle.causality, Causality::Input);
    assert_eq!(angle.initial, None);
    assert_eq!(angle.effective_initial(), None);
    // Line of the declaration in the file.
    let text = std::fs::read_to_string(musculotendon()).unwrap();
    let line = text
        .lines()
        .position(|l| l.contains("name=\"ankle.angle\""))
        .unwrap()
        + 1;
    assert_eq!((angle.location.line, angle.location.column), (line, 5));

    let outputs: Vec<_> = md
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    assert_eq!(outputs.len(), 8);
    assert_eq!(md.model_structure.outputs.len(), 8);
    assert_eq!(md.model_structure.initial_unknowns.len(), 8);
    assert!(md.model_structure.derivatives.is_empty());
    assert_eq!(md.model_structure.outputs[0].index, 19);
    assert_eq!(md.variables[18].name, "tibialis_anterior.activation");
    assert_eq!(md.model_structure.outputs[0].dependencies, None);
}

#[test]
fn valid_fixture() {
    let md = parse_file(&fixture("valid.xml")).unwrap();
    assert_eq!(md.file, fixture("valid.xml"));
    assert_eq!(md.variables.len(), 3);
    assert_eq!(md.model_structure.outputs[0].dependencies, Some(vec![2]));
    assert_eq!(md.variables[1].location.file, fixture("valid.xml"));
}

#[test]
fn malformed_xml() {
    let (error, message) = parse_error(
        "malformed.xml",
        "</ScalarVariable>\n    <ScalarVariable name=\"y\"",
    );
    assert!(
        matches!(error.kind(), ParseErrorKind::Xml { .. }),
        "{error:?}"
    );
    assert!(message.contains("malformed XML"), "{message}");
    assert!(message.contains("ScalarVariable"), "{message}");
}

#[test]
fn missing_value_reference() {
    let (error, message) = parse_error("missing_value_reference.xml", "<ScalarVariable name=\"u\"");
    assert!(matches!(
        error.kind(),
        ParseErrorKind::MissingAttribute {
            attribute: "valueReference",
            ..
        }
    ));
    assert!(message.contains("variable \"u\""), "{message}");
    assert!(message.contains("\"valueReference\""), "{message}");
}

#[test]
fn invalid_number_names_attribute_value_and_variable() {
    let (error, message) = parse_error("invalid_number.xml", "<Real unit=\"m\" start=\"1,5\"");
    assert!(matches!(
        error.kind(),
        ParseErrorKind::InvalidValue {
            attribute: "start",
            ..
        }
    ));
    assert!(message.contains("variable \"k\""), "{message}");
    assert!(message.contains("start=\"1,5\""), "{message}");
    assert!(message.contains("floating-point number"), "{message}");
}

#[test]
fn unknown_causality() {
    let (_, message) = parse_error("unknown_causality.xml", "<ScalarVariable name=\"u\"");
    assert!(message.contains("causality=\"inptu\""), "{message}");
    assert!(message.contains("variable \"u\""), "{message}");
    assert!(message.contains("calculatedParameter"), "{message}");
}

#[test]
fn two_type_elements() {
    let (error, message) = parse_error("two_type_elements.xml", "<Integer/>");
    assert!(matches!(error.kind(), ParseErrorKind::MultipleTypes { .. }));
    assert!(message.contains("variable \"y\""), "{message}");
    assert!(
        message.contains("<Integer>") && message.contains("<Real>"),
        "{message}"
    );
}

#[test]
fn no_type_element() {
    let xml = "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\">\n <ModelVariables>\n  <ScalarVariable name=\"x\" valueReference=\"0\"/>\n </ModelVariables>\n</fmiModelDescription>";
    let error = parse(xml, Path::new("inline.xml")).unwrap_err();
    let message = error.to_string();
    assert!(
        message.starts_with("inline.xml:3:3: variable \"x\" has no type element"),
        "{message}"
    );
}

#[test]
fn unsupported_fmi_version() {
    let (error, message) = parse_error("fmi3.xml", "<fmiModelDescription");
    assert!(matches!(
        error.kind(),
        ParseErrorKind::UnsupportedVersion { .. }
    ));
    assert!(message.contains("fmiVersion=\"3.0\""), "{message}");
    assert!(message.contains("only FMI 2.0"), "{message}");
}

#[test]
fn missing_required_header_attributes() {
    for (attribute, xml) in [
        (
            "fmiVersion",
            r#"<fmiModelDescription modelName="m" guid="g"/>"#,
        ),
        (
            "guid",
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m"/>"#,
        ),
        (
            "modelIdentifier",
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><CoSimulation/></fmiModelDescription>"#,
        ),
        (
            "name",
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><ModelVariables><ScalarVariable valueReference="1"><Real/></ScalarVariable></ModelVariables></fmiModelDescription>"#,
        ),
    ] {
        let error = parse(xml, Path::new("h.xml")).unwrap_err();
        let message = error.to_string();
        assert!(
            message.starts_with("h.xml:1:") && message.contains(&format!("\"{attribute}\"")),
            "{attribute}: {message}"
        );
    }
}

#[test]
fn invalid_booleans_and_indices() {
    let xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><CoSimulation modelIdentifier="m" canGetAndSetFMUstate="yes"/></fmiModelDescription>"#;
    let message = parse(xml, Path::new("b.xml")).unwrap_err().to_string();
    assert!(
        message.contains("canGetAndSetFMUstate=\"yes\""),
        "{message}"
    );
    let xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><ModelStructure><Outputs><Unknown index="1" dependencies="2 x"/></Outputs></ModelStructure></fmiModelDescription>"#;
    let message = parse(xml, Path::new("b.xml")).unwrap_err().to_string();
    assert!(message.contains("dependencies=\"2 x\""), "{message}");
}

#[test]
fn skips_unknown_elements() {
    let xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
  <CoSimulation modelIdentifier="m"><SourceFiles><File name="a.c"/></SourceFiles></CoSimulation>
  <VendorAnnotations><Tool name="t"><anything at="all"><nested/></anything></Tool></VendorAnnotations>
  <TypeDefinitions><SimpleType name="E"><Enumeration><Item name="a" value="1"/></Enumeration></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="e" valueReference="0" causality="parameter" variability="fixed">
      <Enumeration declaredType="E" start="1"/>
      <Annotations><Tool name="t"/></Annotations>
    </ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;
    let md = parse(xml, Path::new("s.xml")).unwrap();
    assert_eq!(md.variables.len(), 1);
    assert!(matches!(
        &md.variables[0].kind,
        VariableKind::Enumeration { declared_type, start: Some(1), .. } if declared_type == "E"
    ));
}

#[test]
fn unreadable_file() {
    let error = parse_file(Path::new("/nonexistent/modelDescription.xml")).unwrap_err();
    assert!(matches!(error.kind(), ParseErrorKind::Io { .. }));
    assert!(
        error
            .to_string()
            .contains("/nonexistent/modelDescription.xml")
    );
}

#[test]
fn simple_type_needs_one_type_element() {
    let xml = "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\">\n<TypeDefinitions>\n <SimpleType name=\"T\"><Real/><Integer/></SimpleType>\n</TypeDefinitions>\n</fmiModelDescription>";
    let message = parse(xml, Path::new("st.xml")).unwrap_err().to_string();
    assert!(
        message.starts_with("st.xml:3:2: <SimpleType name=\"T\"> has <Real> and <Integer>;"),
        "{message}"
    );
}
