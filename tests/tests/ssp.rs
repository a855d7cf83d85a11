//! SSP 1.0 in and out (master/ssp):
//! * export then import gives the same results bit for bit (the jump on a
//!   substrate, whose step sources become signals FMU instances, and the
//!   gait-driven musculotendon, whose table sources do);
//! * a system written by hand the way other tools write them (a nested system
//!   with a system connector, linear transformations, a unit conversion, inline
//!   and file parameter bindings with a prefix and an .ssm mapping, the
//!   standard's precedence, units on parameter values) runs with the values the
//!   closed forms give;
//! * what the master cannot represent is refused with file:line:col.
//!
//! tests/python/test_ssp.py runs the exported systems in fmpy and checks the
//! schema rules against the published XSDs.

mod common;

use std::path::PathBuf;

use cosim_core::experiment::Experiment;

fn fmu(name: &str) -> PathBuf {
    common::packaged()
        .iter()
        .find(|p| p.file_stem().unwrap() == name)
        .unwrap_or_else(|| panic!("{name}.fmu is packaged"))
        .clone()
}

fn round_trip(file: &str) {
    let path = common::workspace_root().join("experiments").join(file);
    round_trip_of(cosim_file::load_experiment(&path).unwrap(), file);
}

fn round_trip_of(exp: Experiment, file: &str) {
    common::packaged();
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let ssp = dir.path().join("system.ssp");
    let options = cosim_ssp::ExportOptions {
        signals_fmu: Some(fmu("signals")),
        cache_dir: cache.clone(),
    };
    let exported = cosim_ssp::export(&exp, &ssp, &options).unwrap();
    assert_eq!(exported.signals, exp.sources.len());
    let imported = cosim_ssp::read(&ssp, &cache).unwrap();
    assert!(imported.warnings.is_empty(), "{:?}", imported.warnings);
    let back = imported.experiment;
    assert_eq!(
        back.sources.len(),
        0,
        "sources are signals FMU instances now"
    );
    assert_eq!(
        back.instances.len(),
        exp.instances.len() + exp.sources.len()
    );
    assert_eq!(
        (back.start, back.stop, back.step),
        (exp.start, exp.stop, exp.step)
    );
    assert_eq!(back.algorithm, exp.algorithm);
    let (names_a, rows_a, metrics_a) = common::run_bits(&exp, &cache);
    let (names_b, rows_b, metrics_b) = common::run_bits(&back, &cache);
    assert_eq!(names_a, names_b);
    assert_eq!(rows_a.len(), rows_b.len());
    for (k, (a, b)) in rows_a.iter().zip(&rows_b).enumerate() {
        if a != b {
            let col = a.iter().zip(b).position(|(x, y)| x != y).unwrap();
            panic!(
                "{file}: row {k}, column {}: {} before export, {} after",
                if col == 0 { "time" } else { &names_a[col - 1] },
                f64::from_bits(a[col]),
                f64::from_bits(b[col])
            );
        }
    }
    assert_eq!(metrics_a, metrics_b);
}

#[test]
fn the_jump_exported_and_imported_gives_the_same_results_bit_for_bit() {
    round_trip("jump.toml");
}

/// Gauss-Seidel keeps the experiment's order with the signal instances last, so
/// each consumer reads the value at its step's start; adaptive steps the signal
/// instances on the same sub-steps. (Iterative holds connected inputs at the
/// mean over the step, sources at the step's start: docs/ssp.md.)
#[test]
fn gauss_seidel_and_adaptive_round_trip_too() {
    use cosim_core::experiment::AlgorithmName;
    for (file, a) in [
        ("jump.toml", AlgorithmName::GaussSeidel),
        ("musculotendon_gait.toml", AlgorithmName::GaussSeidel),
        ("musculotendon_gait.toml", AlgorithmName::Adaptive),
    ] {
        let path = common::workspace_root().join("experiments").join(file);
        let mut exp = cosim_file::load_experiment(&path).unwrap();
        exp.algorithm = a;
        exp.stop = 0.2;
        round_trip_of(exp, &format!("{file} ({})", a.as_str()));
    }
}

/// A connection with a conversion, a gain and an offset keeps its numbers: it is
/// written as one LinearTransformation of the composed factor and offset.
#[test]
fn a_converted_connection_round_trips() {
    let path = common::workspace_root().join("experiments/jump.toml");
    let mut exp = cosim_file::load_experiment(&path).unwrap();
    let c = exp
        .connections
        .iter_mut()
        .find(|c| c.to == "ground.foot.z")
        .unwrap();
    c.conversion = Some(cosim_core::experiment::ConversionSpec {
        factor: 1000.0,
        offset: 0.3,
    });
    c.gain = 1e-3;
    c.offset = -3e-4;
    round_trip_of(exp, "jump.toml with a conversion");
}

#[test]
fn the_gait_exported_and_imported_gives_the_same_results_bit_for_bit() {
    round_trip("musculotendon_gait.toml");
}

const SSD_NS: &str = r#"xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping""#;

/// A system written the way other tools write them.
fn fixture_ssd() -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {SSD_NS} name="fixture" version="1.0">
  <ssd:System name="root">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/root.ssv">
        <ssd:ParameterMapping source="resources/map.ssm"/>
      </ssd:ParameterBinding>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="later">
            <ssv:Parameters>
              <ssv:Parameter name="c.value"><ssv:Real value="6"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:System name="drive">
        <ssd:Connectors>
          <ssd:Connector name="depth" kind="output"><ssc:Real unit="mm"/></ssd:Connector>
          <ssd:Connector name="duration" kind="parameter"/>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding prefix="ramp.">
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="drive">
                <ssv:Parameters>
                  <ssv:Parameter name="kind"><ssv:Enumeration value="ramp"/></ssv:Parameter>
                  <ssv:Parameter name="t1"><ssv:Real value="700" unit="ms"/></ssv:Parameter>
                  <ssv:Parameter name="to"><ssv:Real value="1"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
        <ssd:Elements>
          <ssd:Component name="ramp" source="resources/signals.fmu">
            <ssd:Connectors>
              <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
              <ssd:Connector name="t1" kind="parameter"><ssc:Real unit="s"/></ssd:Connector>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="duration" endElement="ramp" endConnector="t1"/>
          <ssd:Connection startElement="ramp" startConnector="y" endConnector="depth"><ssc:LinearTransformation factor="2" offset="1"/></ssd:Connection>
        </ssd:Connections>
      </ssd:System>
      <ssd:Component name="c" source="resources/signals.fmu">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"/>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="c">
                <ssv:Parameters>
                  <ssv:Parameter name="value"><ssv:Real value="4"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="ground" source="resources/substrate.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="foot.x" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="foot.z" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="contact.fx" kind="output"/>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="ground2" source="resources/substrate.fmu">
        <ssd:Connectors>
          <ssd:Connector name="foot.x" kind="input"/>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="drive" startConnector="depth" endElement="ground" endConnector="foot.z"/>
      <ssd:Connection startElement="ground" startConnector="foot.x" endElement="c" endConnector="y"><ssc:LinearTransformation factor="3" offset="-1"/></ssd:Connection>
      <ssd:Connection startElement="ground" startConnector="contact.fx" endElement="ground2" endConnector="foot.x" suppressUnitConversion="true"><ssc:LinearTransformation factor="0" offset="0.25"/></ssd:Connection>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
    <ssc:Unit name="ms"><ssc:BaseUnit s="1" factor="0.001"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="1">
    <ssd:Annotations>
      <ssc:Annotation type="org.biocosim.experiment"><bc:Experiment xmlns:bc="urn:biocosim:ssp-annotation:1">step = 0.1
algorithm = "jacobi"
[record]
variables = ["ground.foot.x", "ground.foot.z", "drive-ramp.y", "c.y", "ground2.foot.x"]
</bc:Experiment></ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"#
    )
}

const ROOT_SSV: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="root">
  <ssv:Parameters>
    <ssv:Parameter name="c.value"><ssv:Real value="5"/></ssv:Parameter>
    <ssv:Parameter name="ramp_end"><ssv:Real value="0.3"/></ssv:Parameter>
    <ssv:Parameter name="nothing.here"><ssv:Real value="1"/></ssv:Parameter>
    <ssv:Parameter name="drive.duration"><ssv:Real value="500" unit="ms"/></ssv:Parameter>
    <ssv:Parameter name="delay"><ssv:Real value="100" unit="ms"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"#;

const MAP_SSM: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" version="1.0">
  <ssm:MappingEntry source="ramp_end" target="drive.ramp.to"><ssc:LinearTransformation factor="10"/></ssm:MappingEntry>
  <ssm:MappingEntry source="delay" target="drive.ramp.t0"><ssc:LinearTransformation offset="0.1"/></ssm:MappingEntry>
  <ssm:MappingEntry source="delay" target="c.t0"/>
</ssm:ParameterMapping>
"#;

/// The fixture unpacked in a folder (an SSP is its ZIP).
fn fixture_dir(ssd: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let res = dir.path().join("resources");
    std::fs::create_dir_all(&res).unwrap();
    std::fs::copy(fmu("signals"), res.join("signals.fmu")).unwrap();
    std::fs::copy(fmu("substrate"), res.join("substrate.fmu")).unwrap();
    std::fs::write(res.join("root.ssv"), ROOT_SSV).unwrap();
    std::fs::write(res.join("map.ssm"), MAP_SSM).unwrap();
    std::fs::write(dir.path().join("SystemStructure.ssd"), ssd).unwrap();
    dir
}

#[test]
fn a_system_written_elsewhere_runs_with_the_values_the_closed_forms_give() {
    let dir = fixture_dir(&fixture_ssd());
    let cache = dir.path().join("cache");
    let imported = cosim_ssp::read(dir.path(), &cache).unwrap();
    let exp = imported.experiment;
    let names: Vec<&str> = exp.instances.keys().collect();
    assert_eq!(names, ["drive-ramp", "c", "ground", "ground2"]);
    assert_eq!((exp.start, exp.stop, exp.step), (0.0, 1.0, 0.1));
    assert!(
        imported
            .warnings
            .iter()
            .any(|w| w.contains("\"nothing.here\"") && w.contains("root.ssv:6:")),
        "{:?}",
        imported.warnings
    );
    let (names, rows, _) = common::run_bits(&exp, &cache);
    let col = |name: &str| {
        let k = names.iter().position(|n| n == name).unwrap() + 1;
        rows.iter()
            .map(|r| f64::from_bits(r[k]))
            .collect::<Vec<_>>()
    };
    let times: Vec<f64> = rows.iter().map(|r| f64::from_bits(r[0])).collect();
    // The ramp's parameters:
    // * to = 0.3 x 10: the root's mapped value overrides the subsystem's 1;
    // * t1 = 500 ms = 0.5 s: given to the subsystem's parameter connector
    //   "duration" (no unit: it carries ms), which feeds ramp.t1 (in s); the root
    //   overrides the subsystem's own 700 ms;
    // * t0 = 100 ms converted to 0.1 s first, then the mapping's offset 0.1: 0.2 s
    //   (the other order would give 0.1001 s). The same "delay" maps to c.t0 too.
    let ramp = &exp.instances.get("drive-ramp").unwrap().parameters;
    let real = |v: Option<&cosim_core::experiment::Value>| match v {
        Some(cosim_core::experiment::Value::Real(x)) => *x,
        other => panic!("{other:?}"),
    };
    assert!((real(ramp.get("t0")) - 0.2).abs() < 1e-15, "{ramp:?}");
    assert!((real(ramp.get("t1")) - 0.5).abs() < 1e-15, "{ramp:?}");
    let c_t0 = real(exp.instances.get("c").unwrap().parameters.get("t0"));
    assert!((c_t0 - 0.1).abs() < 1e-15, "{c_t0}");
    // So y = 3 (t - 0.2) / 0.3 between 0.2 s and 0.5 s.
    let y = col("drive-ramp.y");
    for (t, y) in times.iter().zip(&y) {
        let expected = (10.0 * (t - 0.2)).clamp(0.0, 3.0);
        assert!(
            (y - expected).abs() < 1e-12,
            "y({t}) = {y}, expected {expected}"
        );
    }
    // c.value: the root's bindings override the component's own 4, and the later
    // of the root's two (6) the earlier (5). The connection is written end first
    // (start and end say nothing of direction): 6 x 3 - 1 = 17 exactly.
    assert!(col("c.y").iter().all(|&v| v == 6.0));
    assert!(col("ground.foot.x").iter().skip(1).all(|&v| v == 17.0));
    // N to m with the conversion suppressed: the transformation alone, 0 fx + 0.25.
    assert!(col("ground2.foot.x").iter().skip(1).all(|&v| v == 0.25));
    // depth = 2 y + 1 in mm, converted to m for foot.z: 7 mm at the end.
    let z = col("ground.foot.z");
    assert!((z.last().unwrap() - 0.007).abs() < 1e-15, "{z:?}");
    // Each recorded input is 2 y + 1 mm of a sampled ramp value y = 0, 1, 2 or 3.
    let on_ramp = |y: f64| (0..=3).any(|k| (y - f64::from(k)).abs() < 1e-9);
    for v in &z[1..] {
        assert!(
            on_ramp((v - 0.001) / 0.002),
            "foot.z {v} is not 2 y + 1 mm of a ramp value"
        );
    }
}

/// The 1-based line and column of the start tag holding the first `marker`
/// (the last tag opened before its end).
fn place_of(text: &str, marker: &str) -> (usize, usize) {
    let k = text.lines().position(|l| l.contains(marker)).unwrap();
    let line = text.lines().nth(k).unwrap();
    let end = line.find(marker).unwrap() + marker.len();
    (k + 1, line[..end].rfind('<').unwrap() + 1)
}

/// Reads the fixture changed by `edit`; the error, its place and the place of
/// the start tag that holds `at`.
fn refused(from: &str, to: &str, at: &str) -> (String, (usize, usize), (usize, usize)) {
    let ssd = fixture_ssd().replacen(from, to, 1);
    assert_ne!(ssd, fixture_ssd(), "the edit {from:?} applies");
    let dir = fixture_dir(&ssd);
    let err = cosim_ssp::read(dir.path(), &dir.path().join("cache")).unwrap_err();
    let place = err.position.unwrap_or_else(|| panic!("a position: {err}"));
    assert!(
        err.to_string()
            .starts_with(&dir.path().join("SystemStructure.ssd").display().to_string()),
        "{err}"
    );
    (err.message, place, place_of(&ssd, at))
}

#[test]
fn what_the_master_cannot_represent_is_refused_with_line_and_column() {
    let cases: &[(&str, &str, &str, &str)] = &[
        (
            r#"implementation="CoSimulation""#,
            r#"implementation="ModelExchange""#,
            r#"name="ground""#,
            "ModelExchange",
        ),
        (
            r#"<ssd:Connector name="foot.z" kind="input">"#,
            r#"<ssd:Connector name="foot.zz" kind="input">"#,
            r#"name="foot.zz""#,
            "did you mean \"foot.z\"",
        ),
        (
            r#"<ssd:Connector name="foot.x" kind="input">"#,
            r#"<ssd:Connector name="foot.x" kind="output">"#,
            r#"name="foot.x""#,
            "must match the causality",
        ),
        (
            r#"<ssc:LinearTransformation factor="3" offset="-1"/>"#,
            r#"<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation>"#,
            "BooleanMapping",
            "not supported",
        ),
        (
            r#"source="resources/substrate.fmu""#,
            r#"source="https://example.org/substrate.fmu""#,
            "example.org",
            "not fetched",
        ),
        (
            r#"<ssd:Component name="ground""#,
            r#"<ssd:Component colour="red" name="ground""#,
            "colour",
            "does not allow",
        ),
        (
            r#"<ssc:LinearTransformation factor="2" offset="1"/>"#,
            r#"<ssc:LinearTransformation factor="two" offset="1"/>"#,
            "factor=\"two\"",
            "xs:double",
        ),
        (
            r#"<ssd:Connection startElement="drive" startConnector="depth" endElement="ground" endConnector="foot.z"/>"#,
            r#"<ssd:Connection startElement="drive" startConnector="depth" endElement="ground" endConnector="foot.x"/>"#,
            r#"endElement="c""#,
            "driven twice",
        ),
        (
            r#"<ssd:Connection startElement="drive" startConnector="depth""#,
            r#"<ssd:Connection startElement="driv" startConnector="depth""#,
            r#"startElement="driv""#,
            "did you mean \"drive\"",
        ),
        (
            r#"source="resources/signals.fmu">
        <ssd:Connectors>"#,
            r#"source="resources/signals.fmu" type="application/x-ssp-package">
        <ssd:Connectors>"#,
            r#"application/x-ssp-package"#,
            "itself an SSD/SSP",
        ),
    ];
    let more: &[(&str, &str, &str, &str)] = &[
        (
            r#"source="resources/substrate.fmu""#,
            r#"source="file://lab-server/fmus/substrate.fmu""#,
            "lab-server",
            "only local files",
        ),
        (
            r#"<ssd:Connector name="duration" kind="parameter"/>"#,
            r#"<ssd:Connector name="duration" kind="inout"/>"#,
            r#"kind="inout""#,
            "signal dictionary",
        ),
        (
            r#"<ssd:Connector name="foot.x" kind="input"><ssc:Real unit="m"/>"#,
            r#"<ssd:Connector name="foot.x" kind="input"><ssc:Real unit="mm"/>"#,
            r#"name="foot.x" kind="input"><ssc:Real unit="mm""#,
            "FMU's variable is in \"m\"",
        ),
        (
            r#"<ssd:Component name="ground2""#,
            r#"<ssd:Component name="ground.2""#,
            r#"name="ground.2""#,
            "rename the element",
        ),
        (
            r#"suppressUnitConversion="true">"#,
            r#">"#,
            r#"startConnector="contact.fx""#,
            "measure different quantities",
        ),
        (
            r#"<ssd:Connection startElement="drive" startConnector="depth" endElement="ground" endConnector="foot.z"/>"#,
            r#"<ssd:Connection startElement="drive" startConnector="depth" endElement="ground" endConnector="contact.fx"/>"#,
            r#"endConnector="contact.fx""#,
            "both give values",
        ),
    ];
    for (from, to, at, says) in cases.iter().chain(more) {
        let (message, place, expected) = refused(from, to, at);
        assert!(message.contains(says), "{to}: {message}");
        assert_eq!(place, expected, "{to}: {message}");
    }
}

#[test]
fn an_archive_without_its_ssd_and_an_export_that_cannot_be_are_refused() {
    common::packaged();
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let bad = dir.path().join("bad.ssp");
    {
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&bad).unwrap());
        zip.start_file(
            "sub/SystemStructure.ssd",
            zip::write::SimpleFileOptions::default(),
        )
        .unwrap();
        std::io::Write::write_all(&mut zip, b"<x/>").unwrap();
        zip.finish().unwrap();
    }
    let err = cosim_ssp::read(&bad, &cache).unwrap_err().to_string();
    assert!(err.contains("no SystemStructure.ssd at its root"), "{err}");
    assert!(err.contains("sub/SystemStructure.ssd"), "{err}");

    // A parameter set where the system should be.
    let fake = fixture_dir(ROOT_SSV);
    let err = cosim_ssp::read(fake.path(), &cache).unwrap_err();
    assert_eq!(err.position, Some((2, 1)), "{err}");
    assert!(err.message.contains("not a system"), "{err}");

    // An experiment with a companion program is not a system of FMUs.
    let path = common::workspace_root().join("experiments/rh_emulator.toml");
    let exp = cosim_file::load_experiment(&path).unwrap();
    let out = dir.path().join("rh.ssp");
    let options = cosim_ssp::ExportOptions {
        signals_fmu: Some(fmu("signals")),
        cache_dir: cache,
    };
    let err = cosim_ssp::export(&exp, &out, &options)
        .unwrap_err()
        .to_string();
    assert!(err.contains("[[companions]]"), "{err}");
    assert!(!out.exists(), "nothing is written");

    let jump = cosim_file::load_experiment(&common::workspace_root().join("experiments/jump.toml"))
        .unwrap();
    let partials = || {
        std::fs::read_dir(dir.path())
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .ends_with(".partial")
            })
            .count()
    };
    // Sources need the signals FMU: none found, or another FMU given for it.
    let none = cosim_ssp::ExportOptions {
        signals_fmu: None,
        cache_dir: options.cache_dir.clone(),
    };
    let err = cosim_ssp::export(&jump, &out, &none)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("--signals-fmu") && err.contains("fmu-package"),
        "{err}"
    );
    let wrong = cosim_ssp::ExportOptions {
        signals_fmu: Some(fmu("substrate")),
        cache_dir: options.cache_dir.clone(),
    };
    let err = cosim_ssp::export(&jump, &out, &wrong)
        .unwrap_err()
        .to_string();
    assert!(err.contains("is not the signals FMU"), "{err}");
    // What a run would refuse is not exported.
    let mut bad = jump.clone();
    bad.connections[0].from = "jumper.u_hip".into();
    let err = cosim_ssp::export(&bad, &out, &options)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cannot run") && err.contains("must be an output"),
        "{err}"
    );
    // A character XML cannot hold.
    let mut bad = jump.clone();
    bad.name = Some("jump\u{1}".into());
    let err = cosim_ssp::export(&bad, &out, &options)
        .unwrap_err()
        .to_string();
    assert!(err.contains("U+0001"), "{err}");
    assert!(!out.exists());
    // A target that cannot be replaced (a folder): the temporary file goes too.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep"), "x").unwrap();
    let err = cosim_ssp::export(&jump, &out, &options)
        .unwrap_err()
        .to_string();
    assert!(err.contains("cannot write the SSP"), "{err}");
    assert_eq!(partials(), 0);
    assert!(out.join("keep").is_file());
}
