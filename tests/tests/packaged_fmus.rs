//! The packaged `.fmu` files, as an importer sees them: unpacked, their
//! `binaries/linux64/<id>.so` loaded by path with libloading (through the master's
//! loader) and run through a full FMI call sequence.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};

use common::{packaged, workspace_root};
use cosim_fmi::fmu::{Fmi2Binary, Fmi2Instance, LogRecord, LogSink, StatusKind};

fn unpack(fmu: &Path) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    common::unpack_into(fmu, dir.path());
    dir
}

fn fmu(id: &str) -> PathBuf {
    packaged()
        .iter()
        .find(|p| p.file_stem().unwrap() == id)
        .unwrap_or_else(|| panic!("{id}.fmu was not packaged"))
        .clone()
}

/// The value reference of the variable `name` in a modelDescription's text.
fn value_reference(xml: &str, name: &str) -> u32 {
    let needle = format!("name=\"{name}\" valueReference=\"");
    let start = xml
        .find(&needle)
        .unwrap_or_else(|| panic!("{name} not in XML"))
        + needle.len();
    xml[start..].split('"').next().unwrap().parse().unwrap()
}

fn recording_sink() -> (LogSink, Arc<Mutex<Vec<String>>>) {
    let log = Arc::new(Mutex::new(Vec::new()));
    let l = log.clone();
    (
        Arc::new(move |r: &LogRecord| l.lock().unwrap().push(r.to_string())),
        log,
    )
}

#[test]
fn every_fmu_has_the_standard_layout() {
    for path in packaged() {
        let id = path.file_stem().unwrap().to_str().unwrap();
        let dir = unpack(path);
        for entry in [
            "modelDescription.xml",
            &format!("binaries/linux64/{id}.so"),
            "documentation/index.html",
        ] {
            assert!(
                dir.path().join(entry).is_file(),
                "{}: {entry} missing",
                path.display()
            );
        }
        let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).unwrap();
        let committed =
            std::fs::read_to_string(workspace_root().join(format!("modeldescriptions/{id}.xml")))
                .unwrap();
        assert_eq!(xml, committed, "the packaged XML is the committed one");
    }
}

/// The binaries need nothing beyond glibc's own libraries (before 2.34 pthread
/// and dl were libraries of their own, and the binaries are linked for 2.17); the
/// unwinder Rust's panic handling uses is linked in, so not even libgcc_s.
#[test]
fn binaries_depend_only_on_the_c_runtime() {
    for path in packaged() {
        let id = path.file_stem().unwrap().to_str().unwrap();
        let dir = unpack(path);
        let so = dir.path().join(format!("binaries/linux64/{id}.so"));
        let out = Command::new("readelf")
            .arg("-d")
            .arg(&so)
            .output()
            .expect("readelf (binutils) is installed");
        let text = String::from_utf8_lossy(&out.stdout);
        let needed: Vec<&str> = text
            .lines()
            .filter(|l| l.contains("(NEEDED)"))
            .filter_map(|l| l.split('[').nth(1)?.split(']').next())
            .collect();
        assert!(
            !needed.is_empty(),
            "readelf printed no NEEDED entries: {text}"
        );
        for lib in &needed {
            assert!(
                [
                    "libc.so.6",
                    "libm.so.6",
                    "libpthread.so.0",
                    "libdl.so.2",
                    "ld-linux-x86-64.so.2"
                ]
                .contains(lib),
                "{id}.so needs {lib}: {needed:?}"
            );
        }
    }
}

#[test]
fn our_fmus_have_no_warnings_either() {
    // The master runs FMUs with an incomplete description (warnings); ours must be
    // complete, as --strict asks.
    for path in packaged() {
        let dir = unpack(path);
        let md =
            cosim_fmi::description::parse_file(&dir.path().join("modelDescription.xml")).unwrap();
        let problems = cosim_fmi::description::validate(&md);
        assert!(problems.is_empty(), "{}: {problems:#?}", path.display());
    }
}

#[test]
fn binaries_export_the_fmi2_functions_and_nothing_else() {
    // The adapters link the master (their offline robot runs a co-simulation in
    // process): none of its symbols may leak out beside the FMI functions, where
    // they could clash with the importer's own.
    for path in packaged() {
        let id = path.file_stem().unwrap().to_str().unwrap();
        let dir = unpack(path);
        let so = dir.path().join(format!("binaries/linux64/{id}.so"));
        let out = Command::new("nm")
            .args(["-D", "--defined-only", "--format=posix"])
            .arg(&so)
            .output()
            .expect("nm (binutils) is installed");
        let text = String::from_utf8_lossy(&out.stdout);
        let exported: Vec<&str> = text.lines().filter_map(|l| l.split(' ').next()).collect();
        let foreign: Vec<&&str> = exported.iter().filter(|s| !s.starts_with("fmi2")).collect();
        assert!(foreign.is_empty(), "{id}.so exports {foreign:?}");
        // The 34 functions of FMI 2.0 for co-simulation (and the common ones).
        assert_eq!(exported.len(), 34, "{id}.so: {exported:?}");
    }
}

#[test]
fn musculotendon_runs_a_full_call_sequence_from_the_unpacked_fmu() {
    let dir = unpack(&fmu("musculotendon"));
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).unwrap();
    let header = fmu_package::read_header(&xml, &dir.path().join("modelDescription.xml")).unwrap();
    let binary = Fmi2Binary::load(&dir.path().join("binaries/linux64/musculotendon.so")).unwrap();
    let (sink, log) = recording_sink();

    let wrong = Fmi2Instance::instantiate(
        binary.clone(),
        "wrong",
        "{not-the-guid}",
        None,
        false,
        sink.clone(),
    );
    let err = match wrong {
        Ok(_) => panic!("a wrong GUID must be refused"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("GUID mismatch"), "{err}");

    let inst = Fmi2Instance::instantiate(
        binary,
        "leg",
        &header.guid,
        Some(&dir.path().join("resources")),
        true,
        sink,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let vr = |name: &str| value_reference(&xml, name);
    let (u, a, f) = (
        vr("tibialis_anterior.excitation"),
        vr("tibialis_anterior.activation"),
        vr("tibialis_anterior.force"),
    );
    inst.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_real(&[u], &[1.0]).unwrap();
    inst.exit_initialization_mode().unwrap();
    let h = 1e-3;
    for n in 0..100 {
        inst.do_step(n as f64 * h, h, true).unwrap();
    }
    let mut out = [0.0; 2];
    inst.get_real(&[a, f], &mut out).unwrap();
    // Full excitation: da/dt = (1/tau_act)(1 - a), so a = 1 - exp(-t/0.015).
    let expected_a = 1.0 - (-0.1f64 / 0.015).exp();
    assert!(
        (out[0] - expected_a).abs() < 1e-12,
        "{} vs {expected_a}",
        out[0]
    );
    // Neutral posture, no motion: F = a F0 cos(alpha0).
    let expected_f = expected_a * 905.0 * 5f64.to_radians().cos();
    assert!(
        (out[1] - expected_f).abs() < 1e-9 * expected_f,
        "{} vs {expected_f}",
        out[1]
    );

    // FMU state through the C API of the real binary.
    let state = inst.get_fmu_state().unwrap();
    let bytes = inst.serialize_fmu_state(&state).unwrap();
    inst.set_real(&[u], &[0.2]).unwrap();
    for n in 100..200 {
        inst.do_step(n as f64 * h, h, true).unwrap();
    }
    inst.get_real(&[a, f], &mut out).unwrap();
    let after = out;
    inst.set_fmu_state(&state).unwrap();
    inst.set_real(&[u], &[0.2]).unwrap(); // inputs are part of the state: set again
    for n in 100..200 {
        inst.do_step(n as f64 * h, h, true).unwrap();
    }
    inst.get_real(&[a, f], &mut out).unwrap();
    assert_eq!(out, after);
    let restored = inst.deserialize_fmu_state(&bytes).unwrap();
    inst.set_fmu_state(&restored).unwrap();
    inst.set_real(&[u], &[0.2]).unwrap();
    for n in 100..200 {
        inst.do_step(n as f64 * h, h, true).unwrap();
    }
    inst.get_real(&[a, f], &mut out).unwrap();
    assert_eq!(out, after);
    drop(restored);
    drop(state);

    // A step past the stop time is an error naming it.
    let err = inst.do_step(0.2, 1.0, true).unwrap_err().to_string();
    assert!(err.contains("past stopTime"), "{err}");
    inst.reset().unwrap();
    assert_eq!(
        inst.get_boolean_status(StatusKind::Terminated).ok(),
        None,
        "status queries are refused before a step"
    );
    assert!(
        log.lock()
            .unwrap()
            .iter()
            .any(|m| m.contains("fmi2DoStep(")),
        "logFmiCalls was on"
    );
}

#[test]
fn signals_runs_a_held_table_from_the_unpacked_fmu_and_refuses_a_bad_ramp() {
    let dir = unpack(&fmu("signals"));
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).unwrap();
    let header = fmu_package::read_header(&xml, &dir.path().join("modelDescription.xml")).unwrap();
    let binary = Fmi2Binary::load(&dir.path().join("binaries/linux64/signals.so")).unwrap();
    let vr = |name: &str| value_reference(&xml, name);
    let (y, y_integer, y_boolean) = (vr("y"), vr("y_integer"), vr("y_boolean"));
    let instance = |name: &str| {
        let (sink, log) = recording_sink();
        let inst = Fmi2Instance::instantiate(binary.clone(), name, &header.guid, None, false, sink)
            .unwrap_or_else(|e| panic!("{e}"));
        (inst, log)
    };

    // A held table with an event, from start 0.5 s in steps of 0.25 s (every time
    // exact in binary): the values by hand.
    let (inst, _) = instance("table");
    inst.setup_experiment(None, 0.5, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_integer(&[vr("kind")], &[5]).unwrap();
    inst.set_string(&[vr("table")], &["0.5 -1.5;1 2.5;1 0;1.5 7"])
        .unwrap();
    inst.set_boolean(&[vr("hold")], &[true]).unwrap();
    let mut real = [0.0];
    inst.get_real(&[y], &mut real).unwrap();
    assert_eq!(
        real[0], -1.5,
        "the output at the start, in initialization mode"
    );
    inst.exit_initialization_mode().unwrap();
    let (mut int, mut boolean) = ([0], [false]);
    let mut seen = Vec::new();
    for n in 0..5 {
        inst.do_step(0.5 + 0.25 * n as f64, 0.25, true).unwrap();
        inst.get_real(&[y], &mut real).unwrap();
        inst.get_integer(&[y_integer], &mut int).unwrap();
        inst.get_boolean(&[y_boolean], &mut boolean).unwrap();
        seen.push((real[0], int[0], boolean[0]));
    }
    assert_eq!(
        seen,
        [
            (-1.5, -2, true),
            (0.0, 0, false),
            (0.0, 0, false),
            (7.0, 7, true),
            (7.0, 7, true),
        ]
    );

    // A ramp whose ends are swapped is refused at fmi2ExitInitializationMode, with
    // the parameters named in the log.
    let (inst, log) = instance("ramp");
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_integer(&[vr("kind")], &[2]).unwrap();
    inst.set_real(&[vr("t0"), vr("t1")], &[2.0, 1.0]).unwrap();
    let err = inst.exit_initialization_mode().unwrap_err().to_string();
    let logged = log.lock().unwrap().join("\n");
    assert!(err.contains("fmi2Error"), "{err}");
    assert!(
        logged.contains("kind = ramp: a ramp needs t1 > t0 (got t0 = 2, t1 = 1)"),
        "{logged}"
    );
}
