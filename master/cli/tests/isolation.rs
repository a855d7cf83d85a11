//! Instances in worker processes of their own (`isolation = "process"`, `cosim run
//! --isolate`): a crash or hang in the FMU ends the run with a message and a
//! documented exit code, the results so far kept; a normal run gives the same
//! results as in process.

mod common;

use std::fs;
use std::path::Path;

use common::{cosim, vendor_fmu, vendor_fmu_described};

/// An experiment of one instance `bad` of `m.fmu` with `label`, and a second,
/// well-behaved instance `good` in process; both recorded.
fn experiment(d: &Path, label: &str, extra: &str) {
    fs::write(
        d.join("exp.toml"),
        format!(
            "stop = 0.01\nstep = 1e-3\n{extra}\n[instances.bad]\nfmu = \"m.fmu\"\nisolation = \"process\"\n[instances.bad.parameters]\nlabel = \"{label}\"\n[instances.good]\nfmu = \"m.fmu\"\n[[sources]]\nto = \"bad.u\"\nsignal = {{ kind = \"constant\", value = 1.0 }}\n[[sources]]\nto = \"good.u\"\nsignal = {{ kind = \"constant\", value = 2.0 }}\n[record]\nvariables = [\"bad.y\", \"good.y\"]\noutput = \"out.csv\"\n"
        ),
    )
    .unwrap();
}

/// The results file: its header and its rows, each with every column.
fn rows(d: &Path) -> Vec<Vec<f64>> {
    let csv = fs::read_to_string(d.join("out.csv")).unwrap();
    assert!(csv.ends_with('\n'), "whole lines: {csv:?}");
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("time [s],bad.y [m],good.y [m]"), "{csv}");
    lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn a_crash_in_an_isolated_fmu_names_the_instance_the_call_the_signal_and_t() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    for (label, call, at, how) in [
        (
            "segfault",
            "fmi2DoStep",
            "at t = 0.003 s",
            "was killed by SIGSEGV (a segmentation fault)",
        ),
        (
            "crash",
            "fmi2DoStep",
            "at t = 0 s",
            "was killed by SIGABRT (an abort)",
        ),
        (
            "exit",
            "fmi2DoStep",
            "at t = 0.003 s",
            "ended with exit code 3 (the FMU called exit()?)",
        ),
        (
            "segfault-init",
            "fmi2ExitInitializationMode",
            "",
            "was killed by SIGSEGV (a segmentation fault)",
        ),
    ] {
        experiment(d, label, "");
        let (code, out) = cosim(d, &["run", "exp.toml"]);
        assert_eq!(code, 6, "{label}: {out}");
        let at = if at.is_empty() {
            String::new()
        } else {
            format!("{at} ")
        };
        assert!(
            out.contains(&format!(
                "instance 'bad': {call} {at}failed (crashed): its worker process {how}"
            )),
            "{label}: {out}"
        );
        if label == "segfault" {
            // What the FMU said just before it crashed reaches the master's log.
            assert!(
                out.contains(
                    "[fmi2Warning] bad (logStatusWarning): fmi2DoStep: about to crash at t = 0.003"
                ),
                "{out}"
            );
        }
        if call == "fmi2DoStep" {
            // The rows up to the crash are kept, whole; the instance in process
            // went on to the last one (y = 2 t).
            let rows = rows(d);
            let last = if label == "crash" { 0.0 } else { 0.003 };
            assert_eq!(rows.last().unwrap()[0], last, "{label}: {rows:?}");
            for r in &rows {
                assert!((r[2] - 2.0 * r[0]).abs() < 1e-12, "{label}: {r:?}");
                assert!((r[1] - r[0]).abs() < 1e-12, "{label}: {r:?}");
            }
        }
    }
}

#[test]
fn a_hung_isolated_fmu_is_stopped_at_the_step_timeout_and_the_run_ends_with_5() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    for (label, call, at) in [
        ("hang", "fmi2DoStep", "at t = 0.005 s "),
        ("hang-init", "fmi2ExitInitializationMode", ""),
    ] {
        experiment(d, label, "step_timeout = 1.0");
        let (code, out) = cosim(d, &["run", "exp.toml"]);
        assert_eq!(code, 5, "{label}: {out}");
        assert!(
            out.contains(&format!(
                "instance 'bad': {call} {at}failed (timed out): no answer within 1 s (step_timeout): the FMU hangs; its worker process was stopped"
            )),
            "{label}: {out}"
        );
        if call == "fmi2DoStep" {
            // Every row up to the step that hung.
            let rows = rows(d);
            assert_eq!(rows.len(), 6, "{rows:?}");
            assert_eq!(rows[5][0], 0.005);
        }
    }
}

#[test]
fn isolated_and_in_process_runs_give_the_same_results_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    experiment(d, "", "");
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 0, "{out}");
    let isolated = fs::read(d.join("out.csv")).unwrap();
    let text = fs::read_to_string(d.join("exp.toml"))
        .unwrap()
        .replace("isolation = \"process\"\n", "");
    fs::write(d.join("exp.toml"), text).unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(isolated, fs::read(d.join("out.csv")).unwrap());
    // --isolate runs every instance in a worker: the same again; a bare run too.
    let (code, out) = cosim(d, &["run", "exp.toml", "--isolate", "--fmi-log"]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(
        out.matches("fmi2Instantiate in a worker process").count(),
        2,
        "{out}"
    );
    assert_eq!(isolated, fs::read(d.join("out.csv")).unwrap());
    let (code, out) = cosim(d, &["run", "m.fmu", "-o", "a.csv"]);
    assert_eq!(code, 0, "{out}");
    let (code, out) = cosim(d, &["run", "m.fmu", "-o", "b.csv", "--isolate"]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(
        fs::read(d.join("a.csv")).unwrap(),
        fs::read(d.join("b.csv")).unwrap()
    );
}

#[test]
fn the_fmus_log_messages_and_errors_cross_from_the_worker() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    fs::write(
        d.join("exp.toml"),
        "stop = 1.0\nstep = 0.1\n[instances.bad]\nfmu = \"m.fmu\"\nisolation = \"process\"\n[instances.bad.parameters]\nlabel = \"error\"\n[record]\noutput = \"out.csv\"\n",
    )
    .unwrap();
    let (code, out) = cosim(d, &["--log-level", "debug", "run", "exp.toml"]);
    assert_eq!(code, 1, "{out}");
    // Logged in the worker, through the master's log (at debug: an fmi2OK message).
    assert!(
        out.contains("[fmi2OK] bad (logEvents): label set to 'error'"),
        "{out}"
    );
    assert!(
        out.contains("instance 'bad': fmi2DoStep at t = 0.5 s failed (returned fmi2Error)"),
        "{out}"
    );
    assert!(out.contains("deliberate error at t = 0.5"), "{out}");
}

#[test]
fn isolation_lets_an_fmu_instantiable_once_per_process_have_two_instances() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu_described(d, &d.join("m.fmu"), &[], |xml| {
        xml.replace(
            "canSerializeFMUstate=\"true\"",
            "canSerializeFMUstate=\"true\" canBeInstantiatedOnlyOncePerProcess=\"true\"",
        )
    });
    experiment(d, "", "");
    let isolated = fs::read_to_string(d.join("exp.toml")).unwrap();
    fs::write(
        d.join("exp.toml"),
        isolated.replace("isolation = \"process\"\n", ""),
    )
    .unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("declares canBeInstantiatedOnlyOncePerProcess=\"true\", but instances 'bad', 'good' all use it in this process; give all but one isolation = \"process\""),
        "{out}"
    );
    // Both in worker processes, or 'bad' in one and 'good' in the master's.
    let (code, out) = cosim(d, &["run", "exp.toml", "--isolate"]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(rows(d).len(), 11);
    fs::write(d.join("exp.toml"), isolated).unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(rows(d).len(), 11);
}
