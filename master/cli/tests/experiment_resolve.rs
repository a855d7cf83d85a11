//! Experiment files resolved against hand-built model descriptions of a jumper and
//! a substrate (`ground`): the fixtures of `tests/fixtures/experiments/` resolve, and
//! every kind of mistake gives a message that names the file, the place, and what to do.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use cosim_core::algorithm::Parallel;
use cosim_core::description::{
    BaseType, BaseUnit, Causality, Initial, Location, ModelDescription, ScalarVariable, Unit,
    Variability, VariableKind,
};
use cosim_core::experiment::{
    Algorithm, Experiment, ExperimentError, MetricKind, ResolvedExperiment, Shape, Signal, Value,
};
use cosim_file::sweep::{self as sweep_plan, Sweep};

fn load(path: &Path) -> Result<Experiment, ExperimentError> {
    cosim_file::load_experiment(path)
}

fn from_toml(text: &str, path: &Path) -> Result<Experiment, ExperimentError> {
    cosim_file::from_toml(text, path).map(|f| f.experiment)
}

/// `--set` as the command line applies it; the message of a refusal.
fn apply(e: &mut Experiment, spec: &str) -> Result<(), String> {
    cosim_file::apply_set(e, spec).map_err(|e| e.to_string())
}

/// The sweep of experiment text, planned against the test models.
fn plan(text: &str, path: &Path) -> Result<(ResolvedExperiment, Sweep), String> {
    let file = cosim_file::from_toml(text, path).map_err(|e| e.to_string())?;
    let models = Models::new();
    let resolved = models
        .resolve(&file.experiment)
        .map_err(|e| e.to_string())?;
    let spec = file.sweep.expect("the text has a [sweep]");
    let sweep = sweep_plan::plan(&file.experiment, &spec, &models.map(&file.experiment))
        .map_err(|e| e.to_string())?;
    Ok((resolved, sweep))
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/experiments")
        .join(name)
}

fn real(unit: Option<&str>) -> VariableKind {
    VariableKind::Real {
        declared_type: None,
        start: Some(0.0),
        unit: unit.map(str::to_string),
        display_unit: None,
        min: None,
        max: None,
        nominal: None,
        derivative: None,
    }
}

fn var(name: &str, vr: u32, causality: Causality, kind: VariableKind) -> ScalarVariable {
    let variability = match (&causality, &kind) {
        (Causality::Parameter | Causality::CalculatedParameter, _) => Variability::Fixed,
        (_, VariableKind::Real { .. }) => Variability::Continuous,
        _ => Variability::Discrete,
    };
    let initial = match causality {
        Causality::Parameter => Some(Initial::Exact),
        _ => None,
    };
    ScalarVariable {
        name: name.to_string(),
        value_reference: vr,
        description: None,
        causality,
        variability,
        initial,
        can_handle_multiple_set_per_time_instant: None,
        kind,
        location: Location::default(),
    }
}

fn unit(name: &str, m: i32, kg: i32, s: i32, factor: f64) -> Unit {
    Unit {
        name: name.to_string(),
        base_unit: Some(BaseUnit {
            m,
            kg,
            s,
            factor,
            ..BaseUnit::default()
        }),
        display_units: Vec::new(),
    }
}

fn units() -> Vec<Unit> {
    vec![
        unit("m", 1, 0, 0, 1.0),
        unit("mm", 1, 0, 0, 0.001),
        unit("N", 1, 1, -2, 1.0),
        unit("N/m", 0, 1, -2, 1.0),
    ]
}

/// A jumper: muscles with force outputs and excitation inputs, a foot.
fn jumper() -> ModelDescription {
    use Causality::*;
    let mut fmax = var("hip.fmax", 0, Parameter, real(Some("N")));
    if let VariableKind::Real { min, .. } = &mut fmax.kind {
        *min = Some(0.0);
    }
    let mut com = var("com.y", 20, Output, real(Some("m")));
    com.initial = Some(Initial::Calculated);
    let mut g = var("g", 21, Local, real(Some("m/s2")));
    g.variability = Variability::Constant;
    let mut time = var("time", 22, Independent, real(Some("s")));
    time.variability = Variability::Continuous;
    let mut vel = var("foot.v", 23, Output, real(Some("m/s")));
    vel.initial = Some(Initial::Exact);
    ModelDescription {
        file: PathBuf::from("jumper/modelDescription.xml"),
        fmi_version: "2.0".into(),
        model_name: "jumper".into(),
        units: units(),
        variables: vec![
            fmax,
            var("knee.fmax", 1, Parameter, real(Some("N"))),
            var("hip.u", 2, Input, real(None)),
            var("knee.u", 3, Input, real(None)),
            var("hip.force", 4, Output, real(Some("N"))),
            var("knee.force", 5, Output, real(Some("N"))),
            var("foot.x", 6, Output, real(Some("m"))),
            var("foot.y", 7, Output, real(Some("m"))),
            var("foot.fz", 8, Input, real(Some("N"))),
            var(
                "tendon_model",
                9,
                Parameter,
                VariableKind::Integer {
                    declared_type: None,
                    start: Some(0),
                    min: Some(0),
                    max: Some(1),
                },
            ),
            var(
                "use_rk4",
                10,
                Parameter,
                VariableKind::Boolean {
                    declared_type: None,
                    start: Some(false),
                },
            ),
            var(
                "label",
                11,
                Parameter,
                VariableKind::String {
                    declared_type: None,
                    start: None,
                },
            ),
            var("tip_height0", 12, Parameter, real(Some("m"))),
            var("mass", 13, CalculatedParameter, real(Some("kg"))),
            var(
                "in_contact",
                14,
                Output,
                VariableKind::Boolean {
                    declared_type: None,
                    start: None,
                },
            ),
            var(
                "mode",
                15,
                Input,
                VariableKind::Integer {
                    declared_type: None,
                    start: None,
                    min: None,
                    max: None,
                },
            ),
            var(
                "status",
                16,
                Output,
                VariableKind::String {
                    declared_type: None,
                    start: None,
                },
            ),
            com,
            g,
            time,
            vel,
        ],
        ..ModelDescription::default()
    }
}

/// A substrate: the foot's position in, the contact force out.
fn substrate() -> ModelDescription {
    use Causality::*;
    ModelDescription {
        file: PathBuf::from("substrate/modelDescription.xml"),
        fmi_version: "2.0".into(),
        model_name: "substrate".into(),
        units: units(),
        variables: vec![
            var("stiffness", 0, Parameter, real(Some("N/m"))),
            var("damping", 1, Parameter, real(Some("N.s/m"))),
            var("contact.x", 2, Input, real(Some("m"))),
            var("contact.y", 3, Input, real(Some("m"))),
            var("contact.fz", 4, Output, real(Some("N"))),
            var("contact.fx", 5, Output, real(Some("N"))),
            var("depth_mm", 6, Input, real(Some("mm"))),
            var(
                "touching",
                7,
                Input,
                VariableKind::Boolean {
                    declared_type: None,
                    start: None,
                },
            ),
            var(
                "note",
                8,
                Input,
                VariableKind::String {
                    declared_type: None,
                    start: None,
                },
            ),
        ],
        ..ModelDescription::default()
    }
}

struct Models {
    jumper: ModelDescription,
    substrate: ModelDescription,
}

impl Models {
    fn new() -> Models {
        Models {
            jumper: jumper(),
            substrate: substrate(),
        }
    }

    /// Descriptions for the instances of `experiment` (jumper* -> jumper, others -> substrate).
    fn map(&self, experiment: &Experiment) -> BTreeMap<String, &ModelDescription> {
        experiment
            .instances
            .keys()
            .map(|name| {
                let md = if name.starts_with("jumper") {
                    &self.jumper
                } else {
                    &self.substrate
                };
                (name.to_string(), md)
            })
            .collect()
    }

    fn resolve(&self, experiment: &Experiment) -> Result<ResolvedExperiment, ExperimentError> {
        experiment.resolve(&self.map(experiment))
    }
}

/// The jump fixture with `edit` applied to its text (parsed as if it were the fixture).
fn jump_with(edit: impl FnOnce(String) -> String) -> Result<Experiment, ExperimentError> {
    let path = fixture("jump.toml");
    let text = edit(std::fs::read_to_string(&path).unwrap());
    from_toml(&text, &path)
}

/// Resolving the edited jump fixture must fail; returns the message.
fn jump_error(edit: impl FnOnce(String) -> String) -> String {
    let experiment = jump_with(edit).expect("the edited file parses");
    let error = Models::new()
        .resolve(&experiment)
        .expect_err("resolution must fail");
    let message = error.to_string();
    let prefix = format!("{}: ", fixture("jump.toml").display());
    assert!(
        message.starts_with(&prefix),
        "the message must name the file: {message}"
    );
    message
}

fn append(extra: &'static str) -> impl FnOnce(String) -> String {
    move |text| text + extra
}

fn replace(from: &'static str, to: &'static str) -> impl FnOnce(String) -> String {
    move |text| {
        assert!(text.contains(from), "{from:?} is not in the fixture");
        text.replacen(from, to, 1)
    }
}

fn assert_contains(message: &str, needle: &str) {
    assert!(
        message.contains(needle),
        "expected {needle:?} in:\n{message}"
    );
}

#[test]
fn jump_fixture_resolves() {
    let experiment = load(&fixture("jump.toml")).unwrap();
    let models = Models::new();
    let r = models.resolve(&experiment).unwrap();
    assert_eq!(r.name.as_deref(), Some("jump on rubber"));
    assert_eq!((r.start, r.stop, r.step, r.steps), (0.0, 0.2, 1e-4, 2000));
    assert_eq!(r.algorithm, Algorithm::GaussSeidel { order: vec![0, 1] });

    assert_eq!(r.instances.len(), 2);
    let jumper = &r.instances[0];
    assert_eq!(jumper.name, "jumper");
    assert!(jumper.fmu.is_absolute());
    assert_eq!(jumper.fmu, fixture("").join("../target/fmus/jumper.fmu"));
    let starts: Vec<(u32, BaseType, Value)> = jumper
        .start_values
        .iter()
        .map(|s| (s.vr, s.base_type, s.value.clone()))
        .collect();
    assert_eq!(
        starts,
        vec![
            (0, BaseType::Real, Value::Real(80.0)),
            (9, BaseType::Integer, Value::Integer(1)),
            (10, BaseType::Boolean, Value::Boolean(true)),
            (11, BaseType::String, Value::String("trial 1".into())),
            (12, BaseType::Real, Value::Real(0.0)),
        ]
    );
    assert_eq!(r.instances[1].start_values[0].value, Value::Real(2e4));

    assert_eq!(r.connections.len(), 3);
    let c = &r.connections[0];
    assert_eq!(
        (c.from.instance, c.from.vr, c.to.instance, c.to.vr),
        (0, 6, 1, 2)
    );
    assert_eq!(
        (c.gain, c.offset, c.conversion.factor, c.conversion.offset),
        (1.0, 0.0, 1.0, 0.0)
    );
    assert_eq!(c.transform(0.25), 0.25);
    assert_eq!(
        (r.connections[2].from.instance, r.connections[2].to.vr),
        (1, 8)
    );

    assert_eq!(r.sources.len(), 2);
    assert_eq!(
        (r.sources[0].target.instance, r.sources[0].target.vr),
        (0, 2)
    );
    assert_eq!(r.sources[0].signal.value(0.0), 0.0);
    assert_eq!(r.sources[0].signal.value(0.05), 1.0);
    assert_eq!(
        r.sources[1].signal,
        Signal::Shape(Shape::Step {
            t0: 0.05,
            before: 0.0,
            after: 1.0
        })
    );

    let recorded: Vec<&str> = r.recorded.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(
        recorded,
        [
            "jumper.hip.force",
            "jumper.knee.force",
            "ground.contact.fz",
            "jumper.foot.x",
            "jumper.foot.y",
            "jumper.foot.v"
        ]
    );
    assert_eq!(r.recorded[0].unit.as_deref(), Some("N"));
    assert_eq!(r.recorded[2].variable.instance, 1);
    assert_eq!(r.decimation, 10);
    assert_eq!(r.output, Some(fixture("results/jump.csv")));
}

#[test]
fn swim_fixture_loads_its_emg_table() {
    let experiment = load(&fixture("swim.toml")).unwrap();
    let r = Models::new().resolve(&experiment).unwrap();
    assert_eq!(
        r.algorithm,
        Algorithm::Jacobi {
            parallel: Parallel::Auto
        }
    );
    let cosine = &r.sources[0].signal;
    assert!((cosine.value(0.175) - 5.7).abs() < 1e-12);
    assert_eq!(cosine.value(0.3), 0.0);
    let Signal::Table(table) = &r.sources[1].signal else {
        panic!("a table")
    };
    assert_eq!(table.file, fixture("emg.csv"));
    assert_eq!(table.times, [0.0, 0.1, 0.2]);
    assert!((r.sources[1].signal.value(0.15) - 0.75).abs() < 1e-12);
    assert_eq!(r.sources[1].signal.value(1.0), 1.0);
}

#[test]
fn probe_fixture_ramps_at_half_a_millimetre_per_second() {
    let experiment = load(&fixture("probe.toml")).unwrap();
    let r = Models::new().resolve(&experiment).unwrap();
    assert_eq!(
        r.algorithm,
        Algorithm::Adaptive {
            tolerance: 1e-5,
            min_step: 1e-6,
            max_step: 1e-3
        }
    );
    let ramp = &r.sources[0].signal;
    assert!((ramp.value(2.0) - ramp.value(1.0) + 0.0005).abs() < 1e-15);
    let recorded: Vec<&str> = r.recorded.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(recorded, ["ground.contact.fz", "ground.contact.fx"]);
}

#[test]
fn without_record_table_every_output_is_recorded() {
    let r = Models::new()
        .resolve(&jump_with(|t| t[..t.find("[record]").unwrap()].to_string()).unwrap())
        .unwrap();
    let recorded: Vec<&str> = r.recorded.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(
        recorded,
        [
            "jumper.hip.force",
            "jumper.knee.force",
            "jumper.foot.x",
            "jumper.foot.y",
            "jumper.in_contact",
            "jumper.com.y",
            "jumper.foot.v",
            "ground.contact.fz",
            "ground.contact.fx"
        ]
    );
    assert_eq!((r.decimation, r.output.as_ref()), (1, None));
}

#[test]
fn unknown_instance() {
    let m = jump_error(replace(
        "from = \"jumper.foot.x\"",
        "from = \"jumpr.foot.x\"",
    ));
    assert_contains(
        &m,
        "connection #1 (from \"jumpr.foot.x\" to \"ground.contact.x\"): unknown instance \"jumpr\"; did you mean \"jumper\"? (the instances are: jumper, ground)",
    );
}

#[test]
fn unknown_variable_with_suggestion() {
    let m = jump_error(replace("\"hip.fmax\" = 80", "\"hip.fmx\" = 80"));
    assert_contains(&m, "[instances.jumper.parameters] \"hip.fmx\": ");
    assert_contains(
        &m,
        "unknown variable \"hip.fmx\" of instance \"jumper\" (jumper.fmu); did you mean \"hip.fmax\"?",
    );
    let m = jump_error(replace(
        "to = \"ground.contact.x\"",
        "to = \"ground.contakt.x\"",
    ));
    assert_contains(
        &m,
        "unknown variable \"contakt.x\" of instance \"ground\" (substrate.fmu); did you mean \"contact.x\"?",
    );
}

#[test]
fn parameter_type_mismatches() {
    let m = jump_error(replace("tendon_model = 1", "tendon_model = 1.0"));
    assert_contains(
        &m,
        "[instances.jumper.parameters] \"tendon_model\": \"tendon_model\" expects an Integer, but the Real 1.0 is given; write it without a decimal point: 1",
    );
    let m = jump_error(replace("use_rk4 = true", "use_rk4 = 1"));
    assert_contains(
        &m,
        "\"use_rk4\" expects a Boolean, but the Integer 1 is given (true or false)",
    );
    let m = jump_error(replace("label = \"trial 1\"", "label = 3"));
    assert_contains(
        &m,
        "\"label\" expects a String, but the Integer 3 is given (in quotes)",
    );
    let m = jump_error(replace("stiffness = 2e4", "stiffness = \"stiff\""));
    assert_contains(
        &m,
        "\"stiffness\" expects a Real (a number), but the String \"stiff\" is given",
    );
    let m = jump_error(replace("tendon_model = 1", "tendon_model = 2"));
    assert_contains(&m, "2 is outside the range [0, 1] of \"tendon_model\"");
    let m = jump_error(replace("\"hip.fmax\" = 80", "\"hip.fmax\" = -1.0"));
    assert_contains(&m, "-1.0 is outside the range [0, inf] of \"hip.fmax\"");
}

#[test]
fn integer_literals_too_large_are_refused_at_load() {
    let e = jump_with(replace("tendon_model = 1", "tendon_model = 3000000000")).unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, ExperimentError::Syntax { line: 17, .. }), "{m}");
    assert_contains(&m, "outside the range of an FMI Integer");
}

#[test]
fn variables_that_cannot_be_set() {
    let cases = [
        (
            "mass = 1.0",
            "\"jumper.mass\" cannot be given a start value: it is a calculated parameter",
        ),
        (
            "\"com.y\" = 1.0",
            "\"jumper.com.y\" cannot be given a start value: it has initial=\"calculated\"",
        ),
        (
            "g = 9.81",
            "\"jumper.g\" cannot be given a start value: it is a constant",
        ),
        (
            "time = 1.0",
            "\"jumper.time\" cannot be given a start value: it is the independent variable",
        ),
    ];
    for (line, expected) in cases {
        let m = jump_error(move |t| {
            t.replacen("use_rk4 = true", &format!("use_rk4 = true\n{line}"), 1)
        });
        assert_contains(&m, expected);
    }
    // An output with initial="exact" and an input can get start values.
    let e = jump_with(replace(
        "use_rk4 = true",
        "use_rk4 = true\n\"foot.v\" = 1.5\n\"hip.u\" = 0.0",
    ))
    .unwrap();
    assert!(Models::new().resolve(&e).is_ok());
}

#[test]
fn connection_type_mismatch_and_strings() {
    let m = jump_error(append(
        "[[connections]]\nfrom = \"jumper.in_contact\"\nto = \"ground.depth_mm\"\n",
    ));
    assert_contains(
        &m,
        "connection #4 (from \"jumper.in_contact\" to \"ground.depth_mm\"): type mismatch: \"jumper.in_contact\" is Boolean but \"ground.depth_mm\" is Real; connect variables of the same type",
    );
    let m = jump_error(append(
        "[[connections]]\nfrom = \"jumper.status\"\nto = \"ground.note\"\n",
    ));
    assert_contains(&m, "String variables cannot be connected");
    let m = jump_error(append(
        "[[connections]]\nfrom = \"jumper.in_contact\"\nto = \"ground.touching\"\ngain = 2.0\n",
    ));
    assert_contains(
        &m,
        "gain, offset and conversion apply to Real connections only, and these are Boolean",
    );
}

#[test]
fn connection_direction() {
    let m = jump_error(replace(
        "from = \"jumper.foot.x\"",
        "from = \"jumper.hip.fmax\"",
    ));
    assert_contains(
        &m,
        "\"from\" must be an output, but \"jumper.hip.fmax\" is a parameter; the nearest output of \"jumper\" is \"hip.force\"",
    );
    let m = jump_error(replace(
        "to = \"ground.contact.x\"",
        "to = \"ground.contact.fx\"",
    ));
    assert_contains(
        &m,
        "\"to\" must be an input, but \"ground.contact.fx\" is an output; the nearest input of \"ground\" is \"contact.x\"",
    );
}

#[test]
fn unit_mismatch() {
    let m = jump_error(replace(
        "to = \"ground.contact.x\"",
        "to = \"ground.depth_mm\"",
    ));
    assert_contains(
        &m,
        "connection #1 (from \"jumper.foot.x\" to \"ground.depth_mm\"): unit mismatch: \"jumper.foot.x\" is in \"m\" but \"ground.depth_mm\" is in \"mm\"; add conversion = { factor = 1000.0, offset = 0.0 } (from the units' definitions) to the connection",
    );
    // Units of different dimensions: no factor to suggest.
    let m = jump_error(replace(
        "to = \"jumper.foot.fz\"",
        "to = \"ground.depth_mm\"",
    ));
    assert_contains(
        &m,
        "unit mismatch: \"ground.contact.fz\" is in \"N\" but \"ground.depth_mm\" is in \"mm\"; add conversion = { factor = ..., offset = ... }",
    );
}

#[test]
fn unit_mismatch_fixed_by_a_conversion() {
    let e = jump_with(replace(
        "to = \"ground.contact.x\"",
        "to = \"ground.depth_mm\"\nconversion = { factor = 1000.0 }\ngain = 2.0\noffset = 0.5",
    ))
    .unwrap();
    let r = Models::new().resolve(&e).unwrap();
    let c = &r.connections[0];
    assert_eq!(
        (c.to.vr, c.conversion.factor, c.conversion.offset),
        (6, 1000.0, 0.0)
    );
    // (0.001 m * 1000 + 0) * 2 + 0.5
    assert!((c.transform(0.001) - 2.5).abs() < 1e-12);
}

#[test]
fn input_connected_twice() {
    let m = jump_error(append(
        "[[connections]]\nfrom = \"jumper.foot.y\"\nto = \"ground.contact.x\"\n",
    ));
    assert_contains(
        &m,
        "input \"ground.contact.x\" is connected twice: by connection #1 (from \"jumper.foot.x\") and connection #4 (from \"jumper.foot.y\"); an input takes one value: remove one of them",
    );
}

#[test]
fn input_connected_and_driven_by_a_source() {
    let m = jump_error(append(
        "[[sources]]\nto = \"ground.contact.x\"\nsignal = { kind = \"constant\", value = 0.0 }\n",
    ));
    assert_contains(
        &m,
        "source #3 (to \"ground.contact.x\"): input \"ground.contact.x\" is both connected (connection #1, from \"jumper.foot.x\") and driven by this source",
    );
    let m = jump_error(append(
        "[[sources]]\nto = \"jumper.hip.u\"\nsignal = { kind = \"constant\", value = 0.0 }\n",
    ));
    assert_contains(
        &m,
        "source #3 (to \"jumper.hip.u\"): input \"jumper.hip.u\" is already driven by source #1",
    );
}

#[test]
fn source_targets() {
    let m = jump_error(append(
        "[[sources]]\nto = \"jumper.tip_height0\"\nsignal = { kind = \"constant\", value = 0.0 }\n",
    ));
    assert_contains(
        &m,
        "a source drives an input, but \"jumper.tip_height0\" is a parameter; give it a value under [instances.<name>.parameters] instead",
    );
    let m = jump_error(append(
        "[[sources]]\nto = \"jumper.mode\"\nsignal = { kind = \"ramp\", t0 = 0, t1 = 1, from = 0, to = 1 }\n",
    ));
    assert_contains(
        &m,
        "a ramp signal can only drive a Real input, but \"mode\" is Integer; use a constant or step signal",
    );
    let m = jump_error(append(
        "[[sources]]\nto = \"jumper.mode\"\nsignal = { kind = \"step\", t0 = 0, after = 1.5 }\n",
    ));
    assert_contains(
        &m,
        "\"mode\" is an Integer input, but the signal has the value 1.5; use whole numbers from -2147483648 to 2147483647",
    );
    // The 32-bit range's ends are levels; one beyond is not.
    for source in [
        "[[sources]]\nto = \"jumper.mode\"\nsignal = { kind = \"constant\", value = -2147483648.0 }\n",
        "[[sources]]\nto = \"jumper.mode\"\nsignal = { kind = \"constant\", value = 2147483647.0 }\n",
    ] {
        let ok = jump_with(append(source)).unwrap();
        assert!(Models::new().resolve(&ok).is_ok(), "{source}");
    }
    let m = jump_error(append(
        "[[sources]]\nto = \"jumper.mode\"\nsignal = { kind = \"constant\", value = 2147483648.0 }\n",
    ));
    assert_contains(&m, "the signal has the value 2147483648; use whole numbers");
    let ok = jump_with(append(
        "[[sources]]\nto = \"jumper.mode\"\nsignal = { kind = \"step\", t0 = 0.1, after = 2 }\n",
    ))
    .unwrap();
    let r = Models::new().resolve(&ok).unwrap();
    assert_eq!(r.sources[2].target.base_type, BaseType::Integer);
    let m = jump_error(append(
        "[[sources]]\nto = \"ground.touching\"\nsignal = { kind = \"constant\", value = 2 }\n",
    ));
    assert_contains(
        &m,
        "\"touching\" is a Boolean input, but the signal has the value 2; use 0 (false) or 1 (true)",
    );
    let m = jump_error(append(
        "[[sources]]\nto = \"ground.depth_mm\"\nsignal = { kind = \"pulse_train\", period = 0.1, width = 0.2, high = 1 }\n",
    ));
    assert_contains(
        &m,
        "source #3 (to \"ground.depth_mm\"): signal pulse_train: width = 0.2 must lie between 0 and period = 0.1 s",
    );
}

#[test]
fn table_errors_name_the_csv_line() {
    let m = jump_error(append(
        "[[sources]]\nto = \"ground.depth_mm\"\nsignal = { kind = \"table\", file = \"bad_emg.csv\", column = \"TA\" }\n",
    ));
    assert_contains(
        &m,
        &format!(
            "source #3 (to \"ground.depth_mm\"): signal table {}:3: column 2 (\"TA\"): \"oops\" is not a finite number",
            fixture("bad_emg.csv").display()
        ),
    );
    let m = jump_error(append(
        "[[sources]]\nto = \"ground.depth_mm\"\nsignal = { kind = \"table\", file = \"emg.csv\", column = \"GA\" }\n",
    ));
    assert_contains(
        &m,
        "emg.csv:1: no column \"GA\" in the header (columns: time, TA, GAS); did you mean \"GAS\"?",
    );
}

#[test]
fn non_integer_step_count() {
    let m = jump_error(replace("step = 1e-4", "step = 3e-4"));
    assert_contains(&m, "(stop - start) / step = 0.2 / 0.0003 = 666.66");
    assert_contains(
        &m,
        "is not a whole number of steps (in nanoseconds: 200000000 / 300000); the nearest valid step is 0.0003125 s (640 steps), or change stop to 0.2001",
    );
    // A step that is only nearly a divisor (1/3 s rounded to whole ns) would end the
    // run 1 ns short of stop: refused too.
    let m = jump_error(replace("step = 1e-4", "step = 0.066666667"));
    assert_contains(
        &m,
        "(in nanoseconds: 200000000 / 66666667); the nearest valid step is 0.05 s (4 steps), or change stop to 0.200000001",
    );
    let m = jump_error(replace("stop = 0.2", "stop = 0.0"));
    assert_contains(&m, "stop = 0 is not after start = 0; make stop > start");
    let m = jump_error(replace("step = 1e-4", "step = -1e-4"));
    assert_contains(&m, "the communication step must be > 0 s");
    let m = jump_error(replace("step = 1e-4", "step = 1e-10"));
    assert_contains(&m, "is not a whole number of nanoseconds");
    let m = jump_error(replace("step = 1e-4", "step = 1.0"));
    assert_contains(&m, "step = 1 is longer than stop - start = 0.2");
}

#[test]
fn unknown_algorithm() {
    let path = fixture("unknown_algorithm.toml");
    let m = load(&path).unwrap_err().to_string();
    assert_eq!(
        m,
        format!(
            "{}:3:13: unknown value \"gauss_seidel\"; did you mean \"gauss-seidel\"? (valid values: jacobi, gauss-seidel, iterative, adaptive)",
            path.display()
        )
    );
}

#[test]
fn algorithm_options() {
    let m = jump_error(replace(
        "order = [\"jumper\", \"ground\"]",
        "order = [\"jumper\"]",
    ));
    assert_contains(
        &m,
        "[algorithm_options] order: missing \"ground\"; the order must list every instance once",
    );
    let m = jump_error(replace(
        "order = [\"jumper\", \"ground\"]",
        "order = [\"jumper\", \"grund\"]",
    ));
    assert_contains(
        &m,
        "[algorithm_options] order: unknown instance \"grund\"; did you mean \"ground\"?",
    );
    let m = jump_error(replace(
        "order = [\"jumper\", \"ground\"]",
        "order = [\"jumper\", \"ground\"]\ntolerance = 1e-3",
    ));
    assert_contains(
        &m,
        "[algorithm_options] tolerance does not apply to algorithm \"gauss-seidel\" (its options: order)",
    );
    let e = jump_with(|t| {
        t.replacen(
            "algorithm = \"gauss-seidel\"",
            "algorithm = \"iterative\"",
            1,
        )
        .replacen("order = [\"jumper\", \"ground\"]", "max_iterations = 5", 1)
    })
    .unwrap();
    let r = Models::new().resolve(&e).unwrap();
    assert_eq!(
        r.algorithm,
        Algorithm::Iterative {
            tolerance: 1e-6,
            max_iterations: 5
        }
    );
}

#[test]
fn unknown_key() {
    let path = fixture("unknown_key.toml");
    let m = load(&path).unwrap_err().to_string();
    assert!(m.starts_with(&format!("{}:10:1: ", path.display())), "{m}");
    assert_contains(
        &m,
        "unknown key \"gian\"; did you mean \"gain\"? (valid keys here: from, to, gain, offset, conversion)",
    );
    let m = jump_with(replace("[record]", "[recrod]"))
        .unwrap_err()
        .to_string();
    assert_contains(&m, "unknown key \"recrod\"; did you mean \"record\"?");
    let m = jump_with(replace("decimation = 10", "decimate = 10"))
        .unwrap_err()
        .to_string();
    assert_contains(
        &m,
        "unknown key \"decimate\"; did you mean \"decimation\"? (valid keys here: variables, decimation, output)",
    );
}

#[test]
fn toml_syntax_errors_give_line_and_column() {
    let path = fixture("syntax_error.toml");
    let e = load(&path).unwrap_err();
    let ExperimentError::Syntax { file, line, .. } = &e else {
        panic!("{e}")
    };
    assert_eq!((file, *line), (&path, 2));
    assert!(
        e.to_string().starts_with(&format!("{}:2:", path.display())),
        "{e}"
    );
}

#[test]
fn missing_file() {
    let path = fixture("no_such_experiment.toml");
    let e = load(&path).unwrap_err();
    assert!(matches!(e, ExperimentError::Read { .. }));
    assert_contains(
        &e.to_string(),
        &format!("cannot read experiment file {}", path.display()),
    );
    assert_eq!(e.file(), path);
}

#[test]
fn overrides_parse_and_take_effect() {
    let models = Models::new();
    let mut e = load(&fixture("jump.toml")).unwrap();
    apply(&mut e, "jumper.hip.fmax=95.5").unwrap();
    apply(&mut e, "jumper.knee.fmax = 40").unwrap(); // new, an integer for a Real
    apply(&mut e, "jumper.use_rk4=false").unwrap();
    apply(&mut e, "jumper.label=trial 2").unwrap();
    apply(&mut e, "ground.stiffness=5e4").unwrap();
    apply(&mut e, "stop=0.5").unwrap();
    apply(&mut e, "step=2e-4").unwrap();
    let r = models.resolve(&e).unwrap();
    assert_eq!((r.stop, r.step, r.steps), (0.5, 2e-4, 2500));
    let value = |inst: usize, name: &str| {
        r.instances[inst]
            .start_values
            .iter()
            .find(|s| s.name == name)
            .map(|s| s.value.clone())
            .unwrap()
    };
    assert_eq!(value(0, "hip.fmax"), Value::Real(95.5));
    assert_eq!(value(0, "knee.fmax"), Value::Real(40.0));
    assert_eq!(value(0, "use_rk4"), Value::Boolean(false));
    assert_eq!(value(0, "label"), Value::String("trial 2".into()));
    assert_eq!(value(1, "stiffness"), Value::Real(5e4));
    // The overridden value replaced the file's, in place.
    assert_eq!(r.instances[0].start_values[0].name, "hip.fmax");
    assert_eq!(r.instances[0].start_values.len(), 6);

    let file = fixture("jump.toml");
    let m = apply(&mut e, "jumpr.hip.fmax=1").unwrap_err();
    assert_eq!(
        m,
        format!(
            "{}: --set \"jumpr.hip.fmax=1\": unknown instance \"jumpr\"; did you mean \"jumper\"? (the experiment's instances: jumper, ground)",
            file.display()
        )
    );
    let m = apply(&mut e, "setp=0.1").unwrap_err().to_string();
    assert_contains(
        &m,
        "\"setp\" is neither a time (start, stop, step) nor \"<instance>.<variable>\"; did you mean \"step\"?",
    );
    let m = apply(&mut e, "stop=soon").unwrap_err().to_string();
    assert_contains(
        &m,
        "stop must be a number of seconds, not the String \"soon\"",
    );
    let m = apply(&mut e, "jumper.hip.fmax").unwrap_err().to_string();
    assert_contains(&m, "expected NAME=VALUE");

    // Names and types of overrides are checked at resolution, naming the --set.
    let mut e = load(&fixture("jump.toml")).unwrap();
    apply(&mut e, "jumper.tendon_model=0.5").unwrap();
    let m = models.resolve(&e).unwrap_err().to_string();
    assert_contains(
        &m,
        "--set jumper.tendon_model: \"tendon_model\" expects an Integer, but the Real 0.5 is given",
    );
    let mut e = load(&fixture("jump.toml")).unwrap();
    apply(&mut e, "jumper.hip.fmx=1").unwrap();
    let m = models.resolve(&e).unwrap_err().to_string();
    assert_contains(
        &m,
        "--set jumper.hip.fmx: unknown variable \"hip.fmx\" of instance \"jumper\" (jumper.fmu); did you mean \"hip.fmax\"?",
    );
}

#[test]
fn record_pattern_matching_nothing() {
    let m = jump_error(replace("\"jumper.*.force\"", "\"jumper.*.forse\""));
    assert_contains(
        &m,
        "[record] variables[0] \"jumper.*.forse\": the pattern matches no variable (\"*\" matches any characters, \"?\" one; names are \"<instance>.<variable>\"; String variables are recorded by name only); did you mean \"jumper.hip.force\"?",
    );
    // A name without wildcards gets the unknown-variable message.
    let m = jump_error(replace(
        "\"ground.contact.fz\", \"jumper",
        "\"ground.contact.fy\", \"jumper",
    ));
    assert_contains(
        &m,
        "[record] variables[1] \"ground.contact.fy\": unknown variable \"contact.fy\" of instance \"ground\"",
    );
    // A String variable named is recorded (patterns skip them).
    let experiment = jump_with(replace("\"jumper.foot.?\"", "\"jumper.status\"")).unwrap();
    let resolved = Models::new().resolve(&experiment).unwrap();
    let status = resolved.recorded.iter().find(|r| r.name == "jumper.status");
    assert_eq!(
        status.map(|r| r.variable.base_type),
        Some(cosim_core::description::BaseType::String)
    );
    let m = jump_error(replace("decimation = 10", "decimation = 0"));
    assert_contains(&m, "[record] decimation = 0: it must be at least 1");
}

#[test]
fn sweep_expansion() {
    let path = fixture("sweep.toml");
    let (r, sweep) = plan(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
    // grid 3 x 2, list length 2, replicates 5.
    assert_eq!(sweep.runs.len(), 3 * 2 * 2 * 5);
    assert_eq!(sweep.replicates, 5);
    for (i, run) in sweep.runs.iter().enumerate() {
        assert_eq!(run.index, i);
        assert_eq!(run.replicate as usize, i % 5);
        assert_eq!(run.overrides.len(), 4);
    }
    let point = |run: usize| -> Vec<(String, Value)> { sweep.runs[run].overrides.clone() };
    assert_eq!(
        point(0),
        vec![
            ("ground.stiffness".to_string(), Value::Real(1e4)),
            ("ground.damping".to_string(), Value::Integer(10)),
            ("jumper.tip_height0".to_string(), Value::Real(0.0)),
            ("jumper.label".to_string(), Value::String("low".into())),
        ]
    );
    // The list varies faster than the grid, and the last grid key faster than the first.
    assert_eq!(point(5)[2].1, Value::Real(0.001));
    assert_eq!(point(5)[3].1, Value::String("high".into()));
    assert_eq!(point(10)[1].1, Value::Integer(20));
    assert_eq!(point(20)[0].1, Value::Real(2e4));
    assert_eq!(point(59)[0].1, Value::Real(5e4));
    assert_eq!(sweep.metrics, ["peak_force", "impulse", "t_peak"]);
    assert!(r.metrics.is_empty());
    let extra: Vec<&str> = sweep
        .extra_metrics
        .iter()
        .map(|(n, _)| n.as_str())
        .collect();
    assert_eq!(extra, ["peak_force", "impulse", "t_peak"]);

    // A run as a single experiment: its values replace the start values.
    let mut single = load(&path).unwrap();
    for (name, value) in &sweep.runs[59].overrides {
        single.set_from(name, value.clone(), "[sweep]").unwrap();
    }
    let single = Models::new().resolve(&single).unwrap();
    assert_eq!(single.instances[1].start_values[0].value, Value::Real(5e4));
    assert_eq!(single.instances[1].start_values[1].value, Value::Real(20.0));
    assert_eq!(single.instances[0].start_values.len(), 2);
}

fn sweep_error(edit: impl FnOnce(String) -> String) -> String {
    let path = fixture("sweep.toml");
    let text = edit(std::fs::read_to_string(&path).unwrap());
    plan(&text, &path).unwrap_err()
}

#[test]
fn sweep_errors() {
    let m = sweep_error(replace(
        "\"jumper.label\" = [\"low\", \"high\"]",
        "\"jumper.label\" = [\"low\"]",
    ));
    assert_contains(
        &m,
        "[sweep.list]: the lists are taken together and must have one length, but \"jumper.tip_height0\" has 2 values and \"jumper.label\" has 1",
    );
    let m = sweep_error(replace("max(ground.contact.fz)", "peak(ground.contact.fz)"));
    assert_contains(
        &m,
        "[sweep.metrics] peak_force = \"peak(ground.contact.fz)\": unknown metric kind \"peak\"; did you mean \"max\"? (valid kinds: max, min, final, integral, time_of_max)",
    );
    let m = sweep_error(replace("max(ground.contact.fz)", "max(ground.contact.fx)"));
    assert_contains(
        &m,
        "\"ground.contact.fx\" is not recorded (metrics are computed from recorded variables): add it to [record] variables; did you mean \"ground.contact.fz\"?",
    );
    let m = sweep_error(replace("max(ground.contact.fz)", "max ground.contact.fz"));
    assert_contains(&m, "expected \"kind(<instance>.<variable>)\"");
    let m = sweep_error(replace(
        "\"ground.damping\" = [10, 20]",
        "\"jumper.mass\" = [10, 20]",
    ));
    assert_contains(
        &m,
        "[sweep.grid] \"jumper.mass\": \"jumper.mass\" cannot be given a start value: it is a calculated parameter",
    );
    let m = sweep_error(replace(
        "\"ground.damping\" = [10, 20]",
        "\"jumper.tendon_model\" = [0, 0.5]",
    ));
    assert_contains(
        &m,
        "[sweep.grid] \"jumper.tendon_model\": \"tendon_model\" expects an Integer, but the Real 0.5 is given",
    );
    let m = sweep_error(replace(
        "\"ground.damping\" = [10, 20]",
        "\"ground.damping\" = []",
    ));
    assert_contains(&m, "the list of values is empty");
    let m = sweep_error(replace("replicates = 5", "replicates = 0"));
    assert_contains(&m, "[sweep] replicates = 0: it must be at least 1");
    let m = sweep_error(replace(
        "replicates = 5",
        "replicates = 5\nrow_interval = 0",
    ));
    assert_contains(
        &m,
        "[sweep] row_interval = 0: it must be a positive number of seconds",
    );
}

#[test]
fn sweep_with_only_replicates_or_only_a_list() {
    let text = std::fs::read_to_string(fixture("sweep.toml"))
        .unwrap()
        .split("[sweep.grid]")
        .next()
        .unwrap()
        .replace("replicates = 5", "replicates = 3");
    let (_, sweep) = plan(&text, &fixture("sweep.toml")).unwrap();
    assert_eq!(sweep.runs.len(), 3);
    assert!(sweep.runs.iter().all(|r| r.overrides.is_empty()));
}

#[test]
fn missing_description_is_reported() {
    let e = load(&fixture("jump.toml")).unwrap();
    let jumper = jumper();
    let map: BTreeMap<String, &ModelDescription> =
        [("jumper".to_string(), &jumper)].into_iter().collect();
    let m = e.resolve(&map).unwrap_err().to_string();
    assert_contains(
        &m,
        "no model description was given for instance \"ground\" (../target/fmus/substrate.fmu)",
    );
}

#[test]
fn complete_example_of_the_format_doc_resolves() {
    let doc = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/experiment-format.md"),
    )
    .unwrap();
    let example = doc
        .split("## Complete example")
        .nth(1)
        .expect("the doc has a complete example");
    let toml = example
        .split("```toml\n")
        .nth(1)
        .and_then(|t| t.split("```").next())
        .unwrap();
    // As if it were next to the fixtures (for emg.csv).
    let e = from_toml(toml, &fixture("doc_example.toml")).unwrap();
    let r = Models::new().resolve(&e).unwrap();
    assert_eq!(
        r.algorithm,
        Algorithm::Iterative {
            tolerance: 1e-6,
            max_iterations: 20
        }
    );
    assert_eq!(r.connections[1].transform(0.002), -2.0);
    assert_eq!(r.sources[1].signal.value(0.055), 1.0);
    assert_eq!(r.sources[1].signal.value(0.065), 0.0);
    let (_, sweep) = plan(toml, &fixture("doc_example.toml")).unwrap();
    assert_eq!(sweep.runs.len(), 30);
}

/// `[metrics]` are resolved for every run, and a sweep tabulates them before its own
/// `[sweep.metrics]`; a name in both is refused.
#[test]
fn top_level_metrics_come_first_in_a_sweep() {
    let path = fixture("sweep.toml");
    let text = std::fs::read_to_string(&path).unwrap().replace(
        "[sweep]",
        "[metrics]\nfinal_force = \"final(ground.contact.fz)\"\n\n[sweep]",
    );
    let (r, sweep) = plan(&text, &path).unwrap();
    assert_eq!(r.metrics.len(), 1);
    assert_eq!(
        (r.metrics[0].name.as_str(), r.metrics[0].kind),
        ("final_force", MetricKind::Final)
    );
    assert_eq!(
        sweep.metrics,
        ["final_force", "peak_force", "impulse", "t_peak"]
    );

    let clash = text.replace("final_force = ", "peak_force = ");
    assert_contains(
        &plan(&clash, &path).unwrap_err(),
        "[sweep.metrics] peak_force: a metric of that name is already in [metrics]",
    );
    let bad = text.replace("final(ground.contact.fz)", "last(ground.contact.fz)");
    let e = from_toml(&bad, &path).unwrap();
    assert_contains(
        &Models::new().resolve(&e).unwrap_err().to_string(),
        "[metrics] final_force = \"last(ground.contact.fz)\": unknown metric kind \"last\"",
    );
}

/// Per-instance steps (multi-rate) and time scales: resolved as multiples of the
/// experiment step, and refused with the reason when they cannot work.
#[test]
fn instance_steps_and_time_scales() {
    let jacobi = |text: String| {
        text.replacen("algorithm = \"gauss-seidel\"", "algorithm = \"jacobi\"", 1)
            .replacen(
                "[algorithm_options]\norder = [\"jumper\", \"ground\"]\n",
                "",
                1,
            )
    };
    let e = jump_with(|t| {
        jacobi(t).replacen(
            "fmu = \"../target/fmus/jumper.fmu\"",
            "fmu = \"../target/fmus/jumper.fmu\"\nstep = 1e-3\ntime_scale = 0.05",
            1,
        )
    })
    .unwrap();
    let r = Models::new().resolve(&e).unwrap();
    assert_eq!(
        (r.instances[0].step_multiple, r.instances[0].time_scale),
        (10, 0.05)
    );
    assert_eq!(
        (r.instances[1].step_multiple, r.instances[1].time_scale),
        (1, 1.0)
    );

    let with_jumper = |line: &'static str| {
        move |t: String| {
            jacobi(t).replacen(
                "fmu = \"../target/fmus/jumper.fmu\"",
                &format!("fmu = \"../target/fmus/jumper.fmu\"\n{line}"),
                1,
            )
        }
    };
    assert_contains(
        &jump_error(with_jumper("step = 2.5e-4")),
        "[instances.jumper] step = 0.00025: it must be a whole multiple of the experiment's step 0.0001 (it is 2.5 steps)",
    );
    assert_contains(
        &jump_error(with_jumper("step = 3e-2")),
        "the run's 2000 steps of 0.0001 s are not a whole number of this instance's steps (300 each)",
    );
    assert_contains(
        &jump_error(with_jumper("step = -1e-3")),
        "step = -0.001: it must be a positive number",
    );
    assert_contains(
        &jump_error(with_jumper("time_scale = 0")),
        "time_scale = 0: it must be a positive number",
    );
    // Multi-rate needs Jacobi.
    assert_contains(
        &jump_error(replace(
            "fmu = \"../target/fmus/jumper.fmu\"",
            "fmu = \"../target/fmus/jumper.fmu\"\nstep = 1e-3",
        )),
        "an instance with its own step (multi-rate) needs algorithm = \"jacobi\"",
    );
}

#[test]
fn realtime_settings_are_checked() {
    let e = jump_with(append(
        "\n[realtime]\nslowdown = 20.0\non_missed = \"skip\"\n",
    ))
    .unwrap();
    let r = Models::new().resolve(&e).unwrap().realtime.unwrap();
    assert_eq!(
        (r.slowdown, r.on_missed.name(), r.busy_wait),
        (20.0, "skip", 200e-6)
    );
    assert_contains(
        &jump_error(append("\n[realtime]\non_missed = \"ignore\"\n")),
        "[realtime] on_missed = \"ignore\": it must be \"warn\", \"skip\" or \"abort\"",
    );
    assert_contains(
        &jump_error(append("\n[realtime]\nslowdown = 0.0\n")),
        "[realtime] slowdown = 0: it must be a positive number",
    );
    // The verdict's limit: 1 % unless said, a share of the steps.
    assert_eq!(r.max_missed, 0.01);
    assert_contains(
        &jump_error(append("\n[realtime]\nmax_missed = 2.0\n")),
        "[realtime] max_missed = 2: it is a share of the steps, from 0 (none may be late) to 1 (any may); e.g. max_missed = 0.01",
    );
}

/// `[realtime] mode`: "paced" by default; "measured" with `max_step` defaulting to
/// 10 steps; keys of the other mode, a too short max_step, multi-rate with measured
/// intervals and a misspelt mode are refused with what to do.
#[test]
fn realtime_modes_are_checked() {
    use cosim_core::realtime::PacingMode;
    let r = Models::new()
        .resolve(&jump_with(append("\n[realtime]\n")).unwrap())
        .unwrap()
        .realtime
        .unwrap();
    assert_eq!(r.mode, PacingMode::Paced);
    let r = Models::new()
        .resolve(&jump_with(append("\n[realtime]\nmode = \"measured\"\nslowdown = 20\n")).unwrap())
        .unwrap()
        .realtime
        .unwrap();
    // The jump fixture's step is 1e-4 s.
    assert_eq!(r.mode, PacingMode::Measured { max_step: 1e-3 });
    let r = Models::new()
        .resolve(
            &jump_with(append(
                "\n[realtime]\nmode = \"measured\"\nmax_step = 5e-4\n",
            ))
            .unwrap(),
        )
        .unwrap()
        .realtime
        .unwrap();
    assert_eq!(r.mode, PacingMode::Measured { max_step: 5e-4 });
    assert_contains(
        &jump_error(append(
            "\n[realtime]\nmode = \"measured\"\non_missed = \"abort\"\n",
        )),
        "[realtime] on_missed applies to mode = \"paced\"",
    );
    assert_contains(
        &jump_error(append(
            "\n[realtime]\nmode = \"measured\"\ntolerance = 1e-4\n",
        )),
        "[realtime] tolerance applies to mode = \"paced\"",
    );
    assert_contains(
        &jump_error(append("\n[realtime]\nmax_step = 1e-3\n")),
        "[realtime] max_step = 0.001 applies to mode = \"measured\" only",
    );
    assert_contains(
        &jump_error(append(
            "\n[realtime]\nmode = \"measured\"\nmax_step = 5e-5\n",
        )),
        "[realtime] max_step = 0.00005: it must be a number of seconds at least the experiment's step 0.0001",
    );
    let err = jump_with(append("\n[realtime]\nmode = \"measurd\"\n"))
        .unwrap_err()
        .to_string();
    assert_contains(
        &err,
        "unknown value \"measurd\"; did you mean \"measured\"?",
    );
    // Multi-rate needs the grid.
    let multirate = |text: String| {
        text.replacen("algorithm = \"gauss-seidel\"", "algorithm = \"jacobi\"", 1)
            .replacen(
                "[algorithm_options]\norder = [\"jumper\", \"ground\"]\n",
                "",
                1,
            )
            .replacen(
                "fmu = \"../target/fmus/jumper.fmu\"",
                "fmu = \"../target/fmus/jumper.fmu\"\nstep = 1e-3",
                1,
            )
            + "\n[realtime]\nmode = \"measured\"\n"
    };
    assert_contains(
        &jump_error(multirate),
        "[instances.jumper] step: an instance with its own step (multi-rate) needs the fixed grid",
    );
}

/// `hardware = true`: false by default; refused with the algorithms that roll back.
#[test]
fn hardware_instances_are_checked() {
    let r = Models::new().resolve(&jump_with(|t| t).unwrap()).unwrap();
    assert!(r.instances.iter().all(|i| !i.hardware));
    let hw = |t: String| {
        t.replacen(
            "fmu = \"../target/fmus/substrate.fmu\"",
            "fmu = \"../target/fmus/substrate.fmu\"\nhardware = true",
            1,
        )
    };
    let r = Models::new().resolve(&jump_with(hw).unwrap()).unwrap();
    assert_eq!(
        r.instances.iter().map(|i| i.hardware).collect::<Vec<_>>(),
        [false, true]
    );
    let iterative = move |t: String| {
        hw(t)
            .replacen(
                "algorithm = \"gauss-seidel\"",
                "algorithm = \"iterative\"",
                1,
            )
            .replacen(
                "[algorithm_options]\norder = [\"jumper\", \"ground\"]\n",
                "",
                1,
            )
    };
    assert_contains(
        &jump_error(iterative),
        "[instances.ground] hardware = true: algorithm \"iterative\" repeats steps from saved states, but hardware cannot be rolled back",
    );
}

#[test]
fn a_table_drives_integer_and_boolean_inputs_holding_each_row() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("levels.csv");
    std::fs::write(&table, "t,mode,touch,bad\n0,1,0,0\n0.1,3,1,2\n0.1,4,0,1\n").unwrap();
    let source = |to: &str, column: &str| -> &'static str {
        Box::leak(
            format!(
                "[[sources]]\nto = \"{to}\"\nsignal = {{ kind = \"table\", file = \"{}\", column = \"{column}\" }}\n",
                table.display()
            )
            .into_boxed_str(),
        )
    };
    let ok = jump_with(append(source("jumper.mode", "mode"))).unwrap();
    let r = Models::new().resolve(&ok).unwrap();
    let s = r.sources.last().unwrap();
    assert_eq!(s.target.base_type, BaseType::Integer);
    // Held, not interpolated; from the event row on, its second value.
    assert_eq!(s.signal.value(0.05), 1.0);
    assert_eq!(s.signal.value(0.1), 4.0);
    let ok = jump_with(append(source("ground.touching", "touch"))).unwrap();
    assert!(Models::new().resolve(&ok).is_ok());
    let m = jump_error(append(source("ground.touching", "bad")));
    assert_contains(
        &m,
        "\"touching\" is a Boolean input, but the signal has the value 2; use 0 (false) or 1 (true)",
    );
}
