//! An experiment on the real musculotendon model description (parsed from
//! `modeldescriptions/musculotendon.xml`): EMG tables drive the excitations, a
//! misspelt muscle name gets the right suggestion.

use std::collections::BTreeMap;
use std::path::Path;

use cosim_core::description::{BaseType, parse_file};
use cosim_core::experiment::{Experiment, Value};

fn from_toml(
    text: &str,
    path: &Path,
) -> Result<Experiment, cosim_core::experiment::ExperimentError> {
    cosim_file::from_toml(text, path).map(|f| f.experiment)
}

const EXPERIMENT: &str = r#"
name = "EMG-driven gait cycle"
stop = 1.0
step = 1e-3
algorithm = "jacobi"

[instances.leg]
fmu = "../target/fmus/musculotendon.fmu"
[instances.leg.parameters]
tendon_model = 1
"tibialis_anterior.max_isometric_force" = 905

[[sources]]
to = "leg.tibialis_anterior.excitation"
signal = { kind = "table", file = "emg.csv", column = "TA" }

[[sources]]
to = "leg.gastrocnemius_lateralis.excitation"
signal = { kind = "table", file = "emg.csv", column = "GAS" }

[[sources]]
to = "leg.ankle.angle"
signal = { kind = "ramp", t0 = 0.0, t1 = 1.0, from = -0.2, to = 0.2 }

[record]
variables = ["leg.*.force", "leg.*.moment"]
"#;

#[test]
fn emg_driven_experiment_on_the_real_description() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let md = parse_file(&root.join("../../modeldescriptions/musculotendon.xml")).unwrap();
    let file = root.join("tests/fixtures/experiments/gait.toml");
    let descriptions: BTreeMap<String, _> = [("leg".to_string(), &md)].into_iter().collect();

    let e = from_toml(EXPERIMENT, &file).unwrap();
    let r = e.resolve(&descriptions).unwrap();
    assert_eq!(r.steps, 1000);
    let start = &r.instances[0].start_values;
    assert_eq!(
        (start[0].base_type, &start[0].value),
        (BaseType::Integer, &Value::Integer(1))
    );
    assert_eq!(
        (start[1].base_type, &start[1].value),
        (BaseType::Real, &Value::Real(905.0))
    );
    let recorded: Vec<&str> = r.recorded.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(
        recorded,
        [
            "leg.tibialis_anterior.force",
            "leg.gastrocnemius_lateralis.force",
            "leg.gastrocnemius_medialis.force",
            "leg.ankle.moment",
            "leg.knee.moment"
        ]
    );
    assert_eq!(r.recorded[0].unit.as_deref(), Some("N"));
    assert!((r.sources[0].signal.value(0.05) - 0.25).abs() < 1e-12);

    let typo = EXPERIMENT.replace(
        "tibialis_anterior.max_isometric_force",
        "tibialis_anterior.max_isometric_forse",
    );
    let e = from_toml(&typo, &file).unwrap();
    let m = e.resolve(&descriptions).unwrap_err().to_string();
    assert!(
        m.contains(
            "unknown variable \"tibialis_anterior.max_isometric_forse\" of instance \"leg\" (musculotendon.fmu); \
             did you mean \"tibialis_anterior.max_isometric_force\"?"
        ),
        "{m}"
    );
}
