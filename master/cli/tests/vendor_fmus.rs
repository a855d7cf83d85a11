//! FMUs as other tools export them, through `cosim validate` and `cosim run`: the
//! test C FMU (`../fixtures/cfmu/minimal.c`) compiled the way a vendor export
//! behaves and packed without the folders such exports leave out.

mod common;

use std::fs;
use std::path::Path;

use common::{cosim, vendor_fmu, vendor_fmu_described};

/// An FMU without a `resources/` folder that reads fmuResourceLocation as a string
/// (strlen, no NULL check) is validated and run: the master passes the folder's
/// `file://` URI, as the standard defines it, never NULL (which killed both
/// commands with SIGSEGV and no message).
#[test]
fn an_fmu_without_resources_that_reads_the_resource_uri_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("vendor.fmu"), &["-DMINIMAL_STRLEN_RESOURCES"]);
    let (code, out) = cosim(d, &["validate", "vendor.fmu"]);
    assert_eq!(code, 0, "{out}");
    fs::write(
        d.join("exp.toml"),
        r#"stop = 0.01
step = 1e-3
[instances.v]
fmu = "vendor.fmu"
[record]
output = "out.csv"
"#,
    )
    .unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml", "--fmi-log"]);
    assert_eq!(code, 0, "{out}");
    // What it was given: the resources folder's URI, ending in a slash.
    let given = out
        .lines()
        .find(|l| l.contains("fmi2Instantiate("))
        .unwrap_or_else(|| panic!("no fmi2Instantiate in the FMI log: {out}"));
    assert!(given.contains("resources"), "{given}");
    assert!(
        fs::read_to_string(d.join("out.csv"))
            .unwrap()
            .lines()
            .count()
            == 12
    );
}

/// An FMU that ends the model (fmi2Discard, then fmi2Terminated = true, as the
/// Reference FMUs' Stair does) ends the run normally: exit 0, the results up to
/// its last completed step, and the summary says who ended it when.
#[test]
fn an_fmu_that_terminates_ends_the_run_normally() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("stair.fmu"), &["-DMINIMAL_TERMINATE_AT_DISCARD"]);
    fs::write(
        d.join("exp.toml"),
        r#"stop = 0.01
step = 1e-3
[instances.stair]
fmu = "stair.fmu"
[instances.stair.parameters]
discard_at = 0.0055
[record]
output = "out.csv"
variables = ["stair.y"]
"#,
    )
    .unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml", "--summary-json", "s.json"]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains(
            "instance 'stair' ended the run in the step from t = 0.005 s (fmi2Terminated)"
        ) && out.contains("the results end at t = 0.005 s"),
        "{out}"
    );
    let csv = fs::read_to_string(d.join("out.csv")).unwrap();
    let times: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(times, ["0.0", "0.001", "0.002", "0.003", "0.004", "0.005"]);
    let json = fs::read_to_string(d.join("s.json")).unwrap();
    assert!(
        json.contains(r#""ended_by":{"instance":"stair","time":0.005}"#),
        "{json}"
    );
}

/// `cosim run model.fmu`: the FMU alone, as `fmpy simulate` runs it: its
/// DefaultExperiment (here overridden by the time options), every output (Reals
/// first, then Integers, as fmpy orders them), start values by the variables' own
/// names, fmpy's CSV header, `<model>_out.csv` in the current folder.
#[test]
fn a_bare_fmu_runs_with_its_default_experiment_and_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("minimal.fmu"), &[]);
    let (code, out) = cosim(
        d,
        &[
            "run",
            "minimal.fmu",
            "--stop-time",
            "0.01",
            "--step",
            "1e-3",
            "--output-interval",
            "2e-3",
            "--set",
            "u=2",
        ],
    );
    assert_eq!(code, 0, "{out}");
    let csv = fs::read_to_string(d.join("minimal_out.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], r#""time","y","w","steps""#);
    let times: Vec<&str> = lines[1..]
        .iter()
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(times, ["0.0", "0.002", "0.004", "0.006", "0.008", "0.01"]);
    // y = the integral of u = 2: 0.02 at 0.01 s; w = 2 u; 10 steps.
    let last: Vec<f64> = lines[6].split(',').map(|x| x.parse().unwrap()).collect();
    assert!(
        (last[1] - 0.02).abs() < 1e-12 && last[2] == 4.0 && last[3] == 10.0,
        "{last:?}"
    );
    // Its own DefaultExperiment without the options: 0 to 1 s in steps of 0.01 s.
    let (code, out) = cosim(d, &["run", "minimal.fmu", "-o", "default.csv"]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(
        fs::read_to_string(d.join("default.csv"))
            .unwrap()
            .lines()
            .count(),
        102
    );
    // An interval that is not a whole number of steps is refused with the fix.
    let (code, out) = cosim(d, &["run", "minimal.fmu", "--output-interval", "0.015"]);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("--output-interval 0.015 s is not a whole number of steps of 0.01 s"),
        "{out}"
    );
}

/// An FMU whose <ModelStructure> leaves an output out of <Outputs> and
/// <InitialUnknowns> (as some 20-sim and older OpenModelica exports do) runs, as in
/// fmpy: `cosim validate` lists the warnings with line, column and the fix and
/// exits 0; `cosim run` prints each once and records the output; `--strict`
/// refuses it on both.
#[test]
fn an_incomplete_model_structure_is_a_warning_and_strict_refuses_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu_described(d, &d.join("lax.fmu"), &[], |xml| {
        // w is variable 4: drop it from both lists.
        let cut = xml.replacen("      <Unknown index=\"4\"/>\n", "", 2);
        assert_ne!(cut, xml);
        cut
    });
    let (code, out) = cosim(d, &["validate", "lax.fmu"]);
    assert_eq!(code, 0, "{out}");
    for needle in [
        "warning: ",
        "variable \"w\": is an output but is not listed in <ModelStructure><Outputs>; add <Unknown index=\"4\"/> there",
        "variable \"w\": is an output with initial approx or calculated but is not listed in <ModelStructure><InitialUnknowns>",
        "2 warning(s) in lax.fmu: it runs",
        "lax.fmu: ok",
    ] {
        assert!(out.contains(needle), "{needle}\n{out}");
    }
    assert!(
        out.contains("modelDescription.xml:"),
        "line:col named: {out}"
    );
    let (code, out) = cosim(d, &["validate", "lax.fmu", "--strict"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("warning (--strict): "), "{out}");
    fs::write(
        d.join("exp.toml"),
        "stop = 0.01\nstep = 1e-3\n[instances.lax]\nfmu = \"lax.fmu\"\n[instances.lax.parameters]\n[record]\noutput = \"out.csv\"\nvariables = [\"lax.w\", \"lax.y\"]\n",
    )
    .unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml", "--set", "lax.u=1"]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(
        out.matches("is an output but is not listed in <ModelStructure><Outputs>")
            .count(),
        1,
        "once per FMU: {out}"
    );
    assert!(out.contains("--strict refuses it"), "{out}");
    let csv = fs::read_to_string(d.join("out.csv")).unwrap();
    assert!(
        csv.lines().nth(1).unwrap().starts_with("0.0,2.0,"),
        "w = 2 u: {csv}"
    );
    let (code, out) = cosim(d, &["run", "exp.toml", "--strict"]);
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("is an output but is not listed"), "{out}");
}

/// An algorithm that rolls back, with an FMU that cannot save its state, is refused
/// before anything starts (exit 2, no results file), not at the first step.
#[test]
fn rollback_with_an_fmu_without_state_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu_described(d, &d.join("nostate.fmu"), &[], |xml| {
        let cut = xml.replace(
            r#"canGetAndSetFMUstate="true""#,
            r#"canGetAndSetFMUstate="false""#,
        );
        assert_ne!(cut, xml);
        cut.replace(
            r#"canSerializeFMUstate="true""#,
            r#"canSerializeFMUstate="false""#,
        )
    });
    fs::write(
        d.join("exp.toml"),
        "stop = 0.01\nstep = 1e-3\nalgorithm = \"iterative\"\n[instances.n]\nfmu = \"nostate.fmu\"\n[record]\noutput = \"out.csv\"\n",
    )
    .unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("algorithm \"iterative\" repeats steps from saved FMU states, but the FMU of 'n' declares canGetAndSetFMUstate=\"false\"; use algorithm = \"jacobi\" or \"gauss-seidel\""),
        "{out}"
    );
    assert!(!d.join("out.csv").exists(), "nothing was started");
}

/// A run that records nothing says so (its results hold the time only).
#[test]
fn a_run_that_records_nothing_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    fs::write(
        d.join("exp.toml"),
        "stop = 0.01\nstep = 1e-3\n[instances.m]\nfmu = \"m.fmu\"\n[record]\noutput = \"out.csv\"\nvariables = []\n",
    )
    .unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("nothing is recorded"), "{out}");
    assert_eq!(
        fs::read_to_string(d.join("out.csv"))
            .unwrap()
            .lines()
            .next(),
        Some("time [s]")
    );
}

/// An experiment whose FMU hangs in fmi2DoStep ("hang" from t = 0.005).
fn hanging(d: &Path, extra: &str) {
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    fs::write(
        d.join("exp.toml"),
        format!(
            "stop = 0.01\nstep = 1e-3\n{extra}[instances.stuck]\nfmu = \"m.fmu\"\n[instances.stuck.parameters]\nlabel = \"hang\"\n[record]\noutput = \"out.csv\"\n"
        ),
    )
    .unwrap();
}

/// `step_timeout` (in the file, or `--step-timeout`) stops a run whose FMU hangs,
/// naming the instance and the time (exit 5); the results file holds whole lines.
#[test]
fn a_hung_fmu_is_stopped_by_the_step_timeout_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    hanging(d, "step_timeout = 2.0\n");
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 5, "{out}");
    assert!(
        out.contains("no step completed in 2 s (step_timeout): instance 'stuck' has not returned from fmi2DoStep at t = 0.005 s"),
        "{out}"
    );
    let csv = fs::read_to_string(d.join("out.csv")).unwrap();
    assert!(csv.starts_with("time [s],") && csv.ends_with('\n'), "{csv}");
    // The command line's over the file's.
    let (code, out) = cosim(d, &["run", "exp.toml", "--step-timeout", "1.5"]);
    assert_eq!(code, 5, "{out}");
    assert!(out.contains("no step completed in 1.5 s"), "{out}");
    let (code, out) = cosim(d, &["run", "exp.toml", "--step-timeout=0"]);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("step_timeout = 0: it must be a positive number of seconds"),
        "{out}"
    );
}

/// `cosim sweep --run-timeout` stops a run that hangs and goes on with the others.
#[test]
fn a_sweep_stops_a_hung_run_and_keeps_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    hanging(d, "");
    let text = fs::read_to_string(d.join("exp.toml")).unwrap()
        + "[sweep]\n[sweep.list]\n\"stuck.label\" = [\"fine\", \"hang\"]\n";
    fs::write(d.join("exp.toml"), text).unwrap();
    let (code, out) = cosim(
        d,
        &[
            "sweep",
            "exp.toml",
            "--jobs",
            "2",
            "--run-timeout",
            "5",
            "--out",
            "sw",
        ],
    );
    assert_eq!(code, 3, "{out}");
    let summary = fs::read_to_string(d.join("sw/summary.csv")).unwrap();
    let lines: Vec<&str> = summary.lines().collect();
    assert_eq!(lines.len(), 3, "{summary}");
    assert!(
        lines[1].contains("fine") && lines[1].contains(",ok,"),
        "{summary}"
    );
    assert!(
        lines[2].contains("hang") && lines[2].contains("timed out: still running after 5 s"),
        "{summary}"
    );
}

/// An FMU that crashes the process in fmi2DoStep (a segmentation fault, an abort,
/// exit()) is named, with the call and the time, and the run exits with 6, not with
/// the signal's status or the FMU's own code; the results file holds whole lines.
#[test]
fn a_crashing_fmu_is_named_and_the_exit_code_is_documented() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    for (label, what) in [
        ("segfault", "SIGSEGV, a segmentation fault"),
        ("crash", "SIGABRT, an abort"),
        ("exit", "the FMU called exit()"),
    ] {
        fs::write(
            d.join("exp.toml"),
            format!(
                "stop = 0.01\nstep = 1e-3\n[instances.bad]\nfmu = \"m.fmu\"\n[instances.bad.parameters]\nlabel = \"{label}\"\n[record]\noutput = \"out.csv\"\n"
            ),
        )
        .unwrap();
        let (code, out) = cosim(d, &["run", "exp.toml"]);
        assert_eq!(code, 6, "{label}: {out}");
        let at = if label == "crash" { "0" } else { "0.003" };
        assert!(
            out.contains(&format!(
                "cosim run: instance 'bad' crashed in fmi2DoStep from t = {at} s: {what}; the results flushed so far are kept"
            )),
            "{label}: {out}"
        );
        let csv = fs::read_to_string(d.join("out.csv")).unwrap();
        assert!(
            csv.starts_with("time [s],") && csv.ends_with('\n'),
            "{label}: {csv}"
        );
    }
    // In the initialization (fmi2ExitInitializationMode).
    let text = fs::read_to_string(d.join("exp.toml"))
        .unwrap()
        .replace("label = \"exit\"", "label = \"segfault-init\"");
    fs::write(d.join("exp.toml"), text).unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 6, "{out}");
    assert!(
        out.contains(
            "cosim run: instance 'bad' crashed in its initialization: SIGSEGV, a segmentation fault"
        ),
        "{out}"
    );
}

/// `--input` drives a bare FMU's inputs from a file in fmpy's layout (quoted
/// header, time first, inputs by their own names; a Boolean held); a column that is
/// not an input is refused with what it is.
#[test]
fn an_input_file_drives_a_bare_fmus_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("minimal.fmu"), &[]);
    fs::write(
        d.join("in.csv"),
        "\"time\",\"u\",\"flag\"\n0,1,0\n0.005,1,1\n0.01,1,1\n",
    )
    .unwrap();
    let (code, out) = cosim(
        d,
        &[
            "run",
            "minimal.fmu",
            "--stop-time",
            "0.01",
            "--step",
            "1e-3",
            "--input",
            "in.csv",
        ],
    );
    assert_eq!(code, 0, "{out}");
    let csv = fs::read_to_string(d.join("minimal_out.csv")).unwrap();
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // y = the integral of u = 1 over 0.01 s, w = 2 u.
    assert!((last[1] - 0.01).abs() < 1e-12 && last[2] == 2.0, "{csv}");
    fs::write(d.join("bad.csv"), "time,y\n0,1\n").unwrap();
    let (code, out) = cosim(d, &["run", "minimal.fmu", "--input", "bad.csv"]);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("a source drives an input, but \"model.y\" is an output"),
        "{out}"
    );
}

/// A String input driven from a table of texts (held from row to row, two rows of
/// one time an event), and String variables recorded by name: their texts in the
/// results, quoted; the same through a worker process (`--isolate`).
#[test]
fn string_inputs_come_from_a_table_and_string_variables_are_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    fs::write(
        d.join("notes.csv"),
        "time,note\n0,start\n0.25,\"say \"\"hi\"\", then go\"\n0.5,\"a,b\"\n0.5,after\n",
    )
    .unwrap();
    fs::write(
        d.join("exp.toml"),
        "stop = 1.0\nstep = 0.25\n[instances.m]\nfmu = \"m.fmu\"\n[[sources]]\nto = \"m.note\"\nsignal = { kind = \"table\", file = \"notes.csv\", column = \"note\" }\n[record]\nvariables = [\"m.echo\", \"m.steps\", \"m.label\"]\noutput = \"out.csv\"\n[instances.m.parameters]\nlabel = \"fixed, \\\"quoted\\\"\"\n",
    )
    .unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 0, "{out}");
    let csv = fs::read_to_string(d.join("out.csv")).unwrap();
    let label = "\"fixed, \"\"quoted\"\"\"";
    assert_eq!(
        csv,
        format!(
            "time [s],m.echo,m.steps,m.label\n\
             0.0,\"start\",0.0,{label}\n\
             0.25,\"start\",1.0,{label}\n\
             0.5,\"say \"\"hi\"\", then go\",2.0,{label}\n\
             0.75,\"after\",3.0,{label}\n\
             1.0,\"after\",4.0,{label}\n"
        ),
        "{csv}"
    );
    let (code, out) = cosim(d, &["run", "exp.toml", "--isolate"]);
    assert_eq!(code, 0, "{out}");
    assert_eq!(fs::read_to_string(d.join("out.csv")).unwrap(), csv);
    // A String variable has no number for a metric; a string input takes no ramp.
    let (code, out) = cosim(d, &["run", "exp.toml", "--metric", "x=max(m.echo)"]);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("\"m.echo\" is a String variable; metrics are computed from numbers"),
        "{out}"
    );
    let text = fs::read_to_string(d.join("exp.toml")).unwrap().replace(
        "{ kind = \"table\", file = \"notes.csv\", column = \"note\" }",
        "{ kind = \"ramp\", t0 = 0.0, t1 = 1.0, from = 0.0, to = 1.0 }",
    );
    fs::write(d.join("exp.toml"), text).unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("\"note\" is a String input; drive it from a table"),
        "{out}"
    );
}

/// Two FMUs whose outputs depend directly on their inputs (w = 2 u, declared in
/// ModelStructure), connected both ways: the loop is named, with what Jacobi does
/// with it and what solves it; `iterative` solves it and is not warned about.
#[test]
fn an_algebraic_loop_of_declared_feedthrough_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let declared = |xml: String| {
        xml.replacen(
            "<Unknown index=\"4\"/>",
            "<Unknown index=\"4\" dependencies=\"1\"/>",
            1,
        )
    };
    vendor_fmu_described(d, &d.join("m.fmu"), &[], declared);
    let experiment = |algorithm: &str| {
        format!(
            "stop = 0.01\nstep = 1e-3\nalgorithm = \"{algorithm}\"\n[instances.a]\nfmu = \"m.fmu\"\n[instances.b]\nfmu = \"m.fmu\"\n[[connections]]\nfrom = \"a.w\"\nto = \"b.u\"\n[[connections]]\nfrom = \"b.w\"\nto = \"a.u\"\n[record]\noutput = \"out.csv\"\n"
        )
    };
    fs::write(d.join("exp.toml"), experiment("jacobi")).unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("the connections form an algebraic loop through outputs that depend directly on inputs (their ModelStructure says so): a.w -> b.u -> b.w -> a.u -> a.w; algorithm \"jacobi\" and \"gauss-seidel\" break it with a one-step delay"),
        "{out}"
    );
    fs::write(d.join("exp.toml"), experiment("iterative")).unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 0, "{out}");
    assert!(!out.contains("algebraic loop"), "{out}");
    // Without declared dependencies (the fixture as it is) nothing is said.
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    fs::write(d.join("exp.toml"), experiment("jacobi")).unwrap();
    let (code, out) = cosim(d, &["run", "exp.toml"]);
    assert_eq!(code, 0, "{out}");
    assert!(!out.contains("algebraic loop"), "{out}");
}

/// Every run writes where its results came from beside them: the version and
/// commit, the experiment file and every FMU with their SHA-256 (checked here with
/// coreutils' sha256sum), the overrides, the host and the start time; the same
/// in the summary JSON.
#[test]
fn a_run_writes_its_provenance_beside_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    vendor_fmu(d, &d.join("m.fmu"), &[]);
    fs::write(
        d.join("exp.toml"),
        "stop = 0.01\nstep = 1e-3\n[instances.m]\nfmu = \"m.fmu\"\n[record]\noutput = \"out.csv\"\n",
    )
    .unwrap();
    fs::write(d.join("in.csv"), "time,m.u\n0,1\n1,2\n").unwrap();
    let (code, out) = cosim(
        d,
        &[
            "run",
            "exp.toml",
            "--set",
            "m.discard_at=5",
            "--input",
            "in.csv",
            "--summary-json",
            "s.json",
        ],
    );
    assert_eq!(code, 0, "{out}");
    let sha256sum = |f: &str| {
        let o = std::process::Command::new("sha256sum")
            .arg(d.join(f))
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout)
            .split_whitespace()
            .next()
            .unwrap()
            .to_string()
    };
    let p: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(d.join("out.provenance.json")).unwrap()).unwrap();
    assert_eq!(p["experiment"]["sha256"], sha256sum("exp.toml"), "{p}");
    assert_eq!(p["fmus"][0]["instance"], "m");
    assert_eq!(p["fmus"][0]["guid"], "{minimal-test}");
    assert_eq!(p["fmus"][0]["sha256"], sha256sum("m.fmu"), "{p}");
    assert_eq!(p["overrides"][0], "m.discard_at=5");
    assert_eq!(p["inputs"][0]["sha256"], sha256sum("in.csv"), "{p}");
    let command: Vec<&str> = p["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert!(
        command.ends_with(&["--summary-json", "s.json"]),
        "{command:?}"
    );
    assert_eq!(p["cosim_version"], env!("CARGO_PKG_VERSION"));
    // The commit the program was built from (a 40-digit hash in a checkout).
    let commit = p["commit"].as_str().unwrap();
    assert!(commit == "unknown" || commit.len() == 40, "{commit}");
    assert!(p["started"].as_str().unwrap().ends_with('Z'), "{p}");
    let s: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(s["provenance"], p);
}
