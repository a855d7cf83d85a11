//! Validating model descriptions: the real musculotendon description has no
//! problems; each fixture in `tests/fixtures/descriptions/` breaks exactly one
//! rule, reported with file, line, column and the variable.

use std::path::{Path, PathBuf};

use cosim_fmi::description::{ModelDescription, Problem, parse, parse_file, validate};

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

fn problems_of(name: &str) -> Vec<Problem> {
    let md = parse_file(&fixture(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    validate(&md)
}

/// The fixture's only problem, checked to be at `needle` about `variable`, with
/// its message containing every one of `phrases`.
fn only_problem(name: &str, needle: &str, variable: Option<&str>, phrases: &[&str]) -> String {
    let problems = problems_of(name);
    assert_eq!(
        problems.len(),
        1,
        "{name}: expected one problem, got:\n{}",
        problems
            .iter()
            .map(|p| format!("  {p}\n"))
            .collect::<String>()
    );
    let problem = &problems[0];
    let text = problem.to_string();
    let (line, column) = position(name, needle);
    let mut prefix = format!("{}:{line}:{column}: ", fixture(name).display());
    if let Some(variable) = variable {
        prefix.push_str(&format!("variable \"{variable}\": "));
    }
    assert!(
        text.starts_with(&prefix),
        "{name}: expected prefix {prefix:?} in {text:?}"
    );
    assert_eq!(problem.variable.as_deref(), variable, "{name}");
    assert_eq!(
        (problem.location.line, problem.location.column),
        (line, column)
    );
    for phrase in phrases {
        assert!(text.contains(phrase), "{name}: {phrase:?} not in {text:?}");
    }
    text
}

#[test]
fn musculotendon_has_no_problems() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../modeldescriptions/musculotendon.xml");
    let md = parse_file(&path).unwrap();
    let problems = validate(&md);
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn valid_fixture_has_no_problems() {
    let problems = problems_of("valid.xml");
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn duplicate_name() {
    // The second "u" (the output) is reported, naming the first.
    let text = only_problem(
        "duplicate_name.xml",
        "<ScalarVariable name=\"u\" valueReference=\"2\"",
        Some("u"),
        &["used twice", "unique"],
    );
    let (line, _) = position(
        "duplicate_name.xml",
        "<ScalarVariable name=\"u\" valueReference=\"1\"",
    );
    assert!(
        text.contains(&format!("at line {line}, column 5")),
        "{text}"
    );
}

#[test]
fn duplicate_value_reference() {
    only_problem(
        "duplicate_value_reference.xml",
        "<ScalarVariable name=\"k2\"",
        Some("k2"),
        &["valueReference 0", "\"k\"", "start value"],
    );
}

#[test]
fn aliases_may_mix_outputs_and_locals_but_not_two_settable_variables() {
    let xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
<CoSimulation modelIdentifier="m"/>
<ModelVariables>
<ScalarVariable name="a" valueReference="7" causality="input"><Real start="0"/></ScalarVariable>
<ScalarVariable name="b" valueReference="7" causality="parameter" variability="fixed"><Real/></ScalarVariable>
<ScalarVariable name="c" valueReference="7" causality="input"><Integer start="0"/></ScalarVariable>
<ScalarVariable name="y" valueReference="8" causality="local"><Real/></ScalarVariable>
<ScalarVariable name="y_out" valueReference="8" causality="output"><Real/></ScalarVariable>
</ModelVariables>
<ModelStructure><Outputs><Unknown index="5"/></Outputs><InitialUnknowns><Unknown index="5"/></InitialUnknowns></ModelStructure></fmiModelDescription>"#;
    let problems = validate(&parse(xml, Path::new("a.xml")).unwrap());
    let texts: Vec<String> = problems.iter().map(ToString::to_string).collect();
    // "b" is a second settable alias of "a" (and lacks its start value); the Integer
    // "c" shares 7 only with Reals (another base type) so it is no alias, but an
    // Integer cannot be continuous; the local/output alias pair y, y_out is fine.
    assert_eq!(problems.len(), 3, "{texts:#?}");
    assert!(
        texts[0].starts_with("a.xml:5:1: variable \"b\": "),
        "{}",
        texts[0]
    );
    assert!(
        texts[0].contains("\"a\"") && texts[0].contains("at most one may be set"),
        "{}",
        texts[0]
    );
    assert!(
        texts[2].contains("variable \"c\"") && texts[2].contains("only Real"),
        "{}",
        texts[2]
    );
}

#[test]
fn illegal_causality_variability() {
    only_problem(
        "illegal_causality_variability.xml",
        "<ScalarVariable name=\"u\"",
        Some("u"),
        &["causality=\"input\" with variability=\"fixed\" is not allowed"],
    );
}

#[test]
fn input_with_initial() {
    only_problem(
        "input_with_initial.xml",
        "<ScalarVariable name=\"u\"",
        Some("u"),
        &[
            "initial=\"exact\" is not allowed",
            "causality=\"input\"",
            "no initial",
        ],
    );
}

#[test]
fn parameter_without_start() {
    only_problem(
        "parameter_without_start.xml",
        "<ScalarVariable name=\"k\"",
        Some("k"),
        &["causality=\"parameter\"", "needs a start value"],
    );
}

#[test]
fn output_with_start_and_initial_calculated() {
    only_problem(
        "output_start_calculated.xml",
        "<ScalarVariable name=\"y\"",
        Some("y"),
        &["initial=\"calculated\"", "must not have a start value"],
    );
}

#[test]
fn start_outside_min_max() {
    only_problem(
        "start_outside_bounds.xml",
        "<ScalarVariable name=\"k\"",
        Some("k"),
        &["start=1 is above max=0.5"],
    );
}

#[test]
fn undeclared_unit() {
    only_problem(
        "undeclared_unit.xml",
        "<ScalarVariable name=\"y\"",
        Some("y"),
        &["unit \"N\" is not declared in <UnitDefinitions>"],
    );
}

#[test]
fn model_structure_missing_an_output() {
    only_problem(
        "missing_output.xml",
        "<ScalarVariable name=\"z\"",
        Some("z"),
        &[
            "not listed in <ModelStructure><Outputs>",
            "<Unknown index=\"4\"/>",
        ],
    );
}

#[test]
fn model_structure_missing_an_initial_unknown() {
    only_problem(
        "missing_initial_unknown.xml",
        "<ScalarVariable name=\"y\"",
        Some("y"),
        &["not listed in <ModelStructure><InitialUnknowns>", "output"],
    );
}

#[test]
fn model_exchange_only() {
    let problems = problems_of("model_exchange_only.xml");
    assert_eq!(problems.len(), 1, "{problems:#?}");
    let text = problems[0].to_string();
    assert!(text.starts_with(&format!(
        "{}:1:1: ",
        fixture("model_exchange_only.xml").display()
    )));
    assert!(text.contains("only Model Exchange"), "{text}");
}

#[test]
fn invalid_structured_name() {
    only_problem(
        "invalid_structured_name.xml",
        "<ScalarVariable name=\"y value\"",
        Some("y value"),
        &["variableNamingConvention=\"structured\""],
    );
}

fn inline(body: &str, structure: &str) -> ModelDescription {
    let xml = format!(
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\">\n\
         <CoSimulation modelIdentifier=\"m\"/>\n\
         <UnitDefinitions><Unit name=\"m\"/></UnitDefinitions>\n\
         <TypeDefinitions><SimpleType name=\"Len\"><Real unit=\"m\" min=\"0\" max=\"2\"/></SimpleType></TypeDefinitions>\n\
         <ModelVariables>\n{body}</ModelVariables>\n<ModelStructure>\n{structure}</ModelStructure>\n\
         </fmiModelDescription>"
    );
    parse(&xml, Path::new("i.xml")).unwrap()
}

fn messages(md: &ModelDescription) -> Vec<String> {
    validate(md).iter().map(ToString::to_string).collect()
}

#[test]
fn declared_type_bounds_units_and_existence() {
    let md = inline(
        "<ScalarVariable name=\"a\" valueReference=\"0\" causality=\"parameter\" variability=\"fixed\"><Real declaredType=\"Len\" start=\"3\"/></ScalarVariable>\n\
         <ScalarVariable name=\"b\" valueReference=\"1\" causality=\"parameter\" variability=\"fixed\"><Real declaredType=\"Nope\" start=\"1\"/></ScalarVariable>\n\
         <ScalarVariable name=\"c\" valueReference=\"2\" causality=\"parameter\" variability=\"fixed\"><Integer min=\"3\" max=\"1\" start=\"2\"/></ScalarVariable>\n",
        "",
    );
    assert_eq!(md.variables[0].kind.unit(), Some("m"));
    let texts = messages(&md);
    assert_eq!(texts.len(), 3, "{texts:#?}");
    assert!(
        texts[0].starts_with(
            "i.xml:6:1: variable \"a\": start=3 is above max=2 (of declaredType \"Len\")"
        ),
        "{}",
        texts[0]
    );
    assert!(
        texts[1].contains("variable \"b\": declaredType \"Nope\" is not declared"),
        "{}",
        texts[1]
    );
    assert!(
        texts[2].contains("variable \"c\": min=3 is greater than max=1"),
        "{}",
        texts[2]
    );
}

#[test]
fn initial_unknowns_states_derivatives_and_dependencies() {
    let md = inline(
        "<ScalarVariable name=\"x\" valueReference=\"0\" causality=\"local\" initial=\"approx\"><Real start=\"0\"/></ScalarVariable>\n\
         <ScalarVariable name=\"der(x)\" valueReference=\"1\" causality=\"local\"><Real derivative=\"1\"/></ScalarVariable>\n\
         <ScalarVariable name=\"p\" valueReference=\"2\" causality=\"calculatedParameter\" variability=\"fixed\"><Real/></ScalarVariable>\n\
         <ScalarVariable name=\"q\" valueReference=\"3\" causality=\"parameter\" variability=\"fixed\"><Real start=\"1\"/></ScalarVariable>\n",
        "<Derivatives><Unknown index=\"2\" dependencies=\"1 9\"/></Derivatives>\n\
         <InitialUnknowns><Unknown index=\"2\"/><Unknown index=\"4\"/><Unknown index=\"4\"/><Unknown index=\"12\"/></InitialUnknowns>\n",
    );
    let texts = messages(&md);
    let expect = [
        "i.xml:12:14: <Unknown index=\"2\"> in <Derivatives> has dependency 9, which is out of range",
        "i.xml:13:58: variable \"q\": is listed twice in <InitialUnknowns>",
        "i.xml:13:78: <Unknown index=\"12\"> in <InitialUnknowns> is out of range",
        "i.xml:13:38: variable \"q\": is listed in <ModelStructure><InitialUnknowns> (index 4) but must not be",
        "i.xml:6:1: variable \"x\": is a continuous state with initial approx or calculated but is not listed",
        "i.xml:8:1: variable \"p\": is a calculated parameter but is not listed",
    ];
    assert_eq!(texts.len(), expect.len(), "{texts:#?}");
    for want in expect {
        assert!(
            texts.iter().any(|t| t.starts_with(want)),
            "{want:?} not in {texts:#?}"
        );
    }
}

#[test]
fn independent_variable_rules() {
    let md = inline(
        "<ScalarVariable name=\"time\" valueReference=\"0\" causality=\"independent\"><Real start=\"0\"/></ScalarVariable>\n\
         <ScalarVariable name=\"t2\" valueReference=\"1\" causality=\"independent\" variability=\"discrete\"><Real/></ScalarVariable>\n",
        "",
    );
    let texts = messages(&md);
    assert_eq!(texts.len(), 3, "{texts:#?}");
    assert!(
        texts
            .iter()
            .any(|t| t.contains("\"time\": the independent variable must not have a start value"))
    );
    assert!(texts.iter().any(|t| t.contains(
        "\"t2\": causality=\"independent\" with variability=\"discrete\" is not allowed"
    )));
    assert!(
        texts
            .iter()
            .any(|t| t.contains("\"t2\": is a second independent variable"))
    );
}

#[test]
fn constant_rules() {
    let md = inline(
        "<ScalarVariable name=\"c1\" valueReference=\"0\" causality=\"local\" variability=\"constant\"><Real/></ScalarVariable>\n\
         <ScalarVariable name=\"c2\" valueReference=\"1\" causality=\"input\" variability=\"constant\"><Real start=\"1\"/></ScalarVariable>\n\
         <ScalarVariable name=\"c3\" valueReference=\"2\" causality=\"local\" variability=\"constant\" initial=\"approx\"><Real start=\"1\"/></ScalarVariable>\n",
        "",
    );
    let texts = messages(&md);
    assert_eq!(texts.len(), 3, "{texts:#?}");
    assert!(
        texts[0].contains("\"c1\": causality=\"local\" with initial \"exact\" (the default"),
        "{}",
        texts[0]
    );
    assert!(
        texts[1]
            .contains("\"c2\": causality=\"input\" with variability=\"constant\" is not allowed")
    );
    assert!(texts[2].contains("\"c3\": initial=\"approx\" is not allowed"));
}
