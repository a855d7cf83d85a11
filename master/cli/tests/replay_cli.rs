//! `cosim run` with a hardware instance, end to end: the test C FMU
//! (`../fixtures/cfmu/minimal.c`) compiled and packed twice, as `hw` (marked
//! `hardware = true`) and `model`; a real-time run writes its telemetry and the
//! hardware recording beside the results; `--replay` reruns it offline without the
//! hardware FMU's binary and writes the same results.

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::{description, pack};

fn compile(dir: &Path) -> Vec<u8> {
    common::compile(dir, &[])
}

/// `model` is driven by a ramp and drives `hw.u`; `hw` is the hardware.
fn experiment(dir: &Path, realtime: &str) -> PathBuf {
    let text = format!(
        r#"name = "replay_cli"
stop = 0.04
step = 1e-3
algorithm = "jacobi"
{realtime}
[instances.hw]
fmu = "hw.fmu"
hardware = true
[instances.model]
fmu = "model.fmu"
[[connections]]
from = "model.w"
to = "hw.u"
[[sources]]
to = "model.u"
signal = {{ kind = "ramp", t0 = 0.0, t1 = 0.04, from = 1.0, to = 3.0 }}
[record]
output = "out/live.csv"
"#
    );
    let path = dir.join("exp.toml");
    fs::write(&path, text).unwrap();
    path
}

struct Output {
    code: i32,
    stderr: String,
}

fn cosim(dir: &Path, args: &[&str]) -> Output {
    let out = common::cosim_output(dir, args);
    Output {
        code: out.status.code().unwrap_or(-1),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn setup(realtime: &str) -> (tempfile::TempDir, Vec<u8>) {
    let dir = tempfile::tempdir().unwrap();
    let binary = compile(dir.path());
    pack(&dir.path().join("hw.fmu"), &description(), Some(&binary));
    pack(&dir.path().join("model.fmu"), &description(), Some(&binary));
    experiment(dir.path(), realtime);
    (dir, binary)
}

const MEASURED: &str = "[realtime]\nmode = \"measured\"\nbusy_wait = 1e-4\npin_cpu = false\nrealtime_class = false\nmax_missed = 1.0\n";

/// A measured-interval run writes results, telemetry (one row per step, a doStep
/// column per instance) and the hardware recording (every output and input of
/// `hw`), and the summary JSON carries the mode and the per-instance doStep
/// percentiles. The replay, with `hw.fmu` rebuilt without its binary (so it can
/// only have been read, not loaded), writes `live.replay.csv` equal to `live.csv`
/// byte for byte, reports identical inputs, and is not paced. An FMU that cannot
/// take variable steps is refused in measured mode.
#[test]
fn a_recorded_run_replays_offline_without_the_hardware_fmu() {
    let (dir, binary) = setup(MEASURED);
    let d = dir.path();
    let live = cosim(d, &["run", "exp.toml", "--summary-json", "live.json"]);
    assert_eq!(live.code, 0, "{}", live.stderr);
    assert!(
        live.stderr.contains("measured intervals"),
        "{}",
        live.stderr
    );
    assert!(live.stderr.contains("doStep hw"), "{}", live.stderr);
    assert!(
        live.stderr.contains("recording of 'hw': ")
            && live.stderr.contains("out/live.hw.recording.csv\n"),
        "{}",
        live.stderr
    );
    let json = fs::read_to_string(d.join("live.json")).unwrap();
    for needle in [
        "\"mode\":\"measured\"",
        "\"do_step_s\":{\"hw\":{\"p50\":",
        "\"sim_per_wall\":",
        "\"overruns\":",
        "\"interval_s\":{\"p50\":",
    ] {
        assert!(json.contains(needle), "{needle} in {json}");
    }
    let steps: usize = json
        .split("\"steps\":")
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let telemetry = fs::read_to_string(d.join("out/live.telemetry.csv")).unwrap();
    let mut lines = telemetry.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,t_s,h_s,wall_s,lateness_s,step_wall_s,dostep_hw_s,dostep_model_s"
    );
    assert_eq!(lines.count(), steps);
    let recording = fs::read_to_string(d.join("out/live.hw.recording.csv")).unwrap();
    let mut lines = recording.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("# cosim-recording version=1 experiment=\"replay_cli\" instance=\"hw\" guid=\"{minimal-test}\" start=0.0"),
        "{recording}"
    );
    assert_eq!(
        lines.next().unwrap(),
        "step,t_s,h_s,wall_start_ns,wall_end_ns,output:y,output:w,output:steps,input:u,input:flag"
    );
    assert_eq!(lines.count(), steps + 1);

    // The hardware FMU without its binary: a replay only reads its description.
    pack(&d.join("hw.fmu"), &description(), None);
    let replay = cosim(
        d,
        &[
            "run",
            "exp.toml",
            "--replay",
            "hw=out/live.hw.recording.csv",
            "--summary-json",
            "replay.json",
        ],
    );
    assert_eq!(replay.code, 0, "{}", replay.stderr);
    assert_eq!(
        fs::read(d.join("out/live.replay.csv")).unwrap(),
        fs::read(d.join("out/live.csv")).unwrap(),
        "the replay writes the live results byte for byte"
    );
    let json = fs::read_to_string(d.join("replay.json")).unwrap();
    assert!(json.contains("\"pacing\":null"), "{json}");
    assert!(json.contains("\"inputs_identical\":true"), "{json}");
    assert!(
        replay.stderr.contains("the replay reproduced the run"),
        "{}",
        replay.stderr
    );
    assert!(!d.join("out/live.replay.telemetry.csv").exists());
    assert!(!d.join("out/live.replay.hw.recording.csv").exists());
    // Live again, the binary missing: the FMU must load.
    let again = cosim(d, &["run", "exp.toml"]);
    assert_eq!(again.code, 2, "{}", again.stderr);
    // An FMU that cannot take variable steps is refused in measured mode.
    pack(&d.join("hw.fmu"), &description(), Some(&binary));
    let fixed = description().replace(
        "canHandleVariableCommunicationStepSize=\"true\"",
        "canHandleVariableCommunicationStepSize=\"false\"",
    );
    pack(&d.join("model.fmu"), &fixed, Some(&binary));
    let r = cosim(d, &["run", "exp.toml"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("instance 'model': its FMU declares canHandleVariableCommunicationStepSize=\"false\", but [realtime] mode = \"measured\" makes every step as long as the measured interval; use mode = \"paced\""),
        "{}",
        r.stderr
    );
}

/// A paced run that fails midway (hw discards at 20.5 ms) keeps its telemetry and
/// its recording up to the failure; replaying it over the whole run is refused as
/// shorter, with the stop to use; over the part recorded it gives the live results.
/// Bad `--replay` arguments, a recording of another FMU, a corrupted one, and a
/// hardware instance left live in a replay are refused with what to do.
#[test]
fn replay_errors_say_what_is_wrong_and_what_to_do() {
    let (dir, binary) = setup(
        "[realtime]\nslowdown = 1\ntolerance = 1e-3\npin_cpu = false\nrealtime_class = false\n",
    );
    let d = dir.path();
    let live = cosim(d, &["run", "exp.toml", "--set", "hw.discard_at=0.0205"]);
    assert_eq!(live.code, 1, "{}", live.stderr);
    assert!(live.stderr.contains("fmi2Discard"), "{}", live.stderr);
    let telemetry = fs::read_to_string(d.join("out/live.telemetry.csv")).unwrap();
    assert_eq!(telemetry.lines().count(), 1 + 20, "steps 0..19 completed");
    let rec = d.join("out/live.hw.recording.csv");
    let recording = fs::read_to_string(&rec).unwrap();
    assert!(
        recording
            .lines()
            .next()
            .unwrap()
            .contains("steps=21 run=\"failed\"")
    );

    let r = cosim(
        d,
        &[
            "run",
            "exp.toml",
            "--replay",
            "hw=out/live.hw.recording.csv",
        ],
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("it is shorter than the run: its 21 steps end at t = 0.021 s, but the run goes to stop = 0.04 s (the recorded run failed there); replay the part recorded with --set stop=0.021"),
        "{}",
        r.stderr
    );
    let r = cosim(
        d,
        &[
            "run",
            "exp.toml",
            "--replay",
            "hw=out/live.hw.recording.csv",
            "--set",
            "stop=0.02",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        fs::read(d.join("out/live.replay.csv")).unwrap(),
        fs::read(d.join("out/live.csv")).unwrap(),
        "the rows up to the failure"
    );

    let r = cosim(
        d,
        &[
            "run",
            "exp.toml",
            "--replay",
            "hx=out/live.hw.recording.csv",
        ],
    );
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("--replay hx=out/live.hw.recording.csv: the experiment has no instance \"hx\"; did you mean \"hw\"?"),
        "{}",
        r.stderr
    );
    let r = cosim(d, &["run", "exp.toml", "--replay", "hw"]);
    assert!(
        r.code == 2 && r.stderr.contains("expected INSTANCE=FILE"),
        "{}",
        r.stderr
    );
    let r = cosim(
        d,
        &[
            "run",
            "exp.toml",
            "--replay",
            "model=out/live.hw.recording.csv",
        ],
    );
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("instance 'hw' is hardware = true but not replayed: a replay runs offline, without the hardware; add --replay hw=<its recording>"),
        "{}",
        r.stderr
    );
    // Another FMU under the same instance name.
    pack(
        &d.join("hw.fmu"),
        &description().replace("{minimal-test}", "{another-build}"),
        Some(&binary),
    );
    let r = cosim(
        d,
        &[
            "run",
            "exp.toml",
            "--replay",
            "hw=out/live.hw.recording.csv",
            "--set",
            "stop=0.02",
        ],
    );
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("it was recorded from an FMU with GUID {minimal-test}, but instance 'hw' is an FMU with GUID {another-build}"),
        "{}",
        r.stderr
    );
    // A corrupted value.
    let mut lines: Vec<String> = recording.lines().map(str::to_owned).collect();
    let mut f: Vec<String> = lines[7].split(',').map(str::to_owned).collect();
    f[7] = "2.5".into(); // steps, an Integer
    lines[7] = f.join(",");
    fs::write(&rec, lines.join("\n") + "\n").unwrap();
    pack(&d.join("hw.fmu"), &description(), Some(&binary));
    let r = cosim(
        d,
        &[
            "run",
            "exp.toml",
            "--replay",
            "hw=out/live.hw.recording.csv",
            "--set",
            "stop=0.02",
        ],
    );
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("out/live.hw.recording.csv:8: column 8 (output:steps): 2.5 is not a whole value, but 'steps' is an Integer"),
        "{}",
        r.stderr
    );
}

/// SIGTERM (and SIGINT) stop a paced run before its next step: `cosim run` exits
/// with 128 + the signal, and writes what a failed run writes: the results up to
/// the stop (a readable CSV), the telemetry and the hardware recording of the steps
/// taken, and the summary JSON naming the stop and its time. (When the signal
/// arrives does not matter: before the first step, the run stops there.)
#[test]
fn a_signal_stops_the_run_and_keeps_everything_up_to_it() {
    const PACED: &str = "[realtime]\nslowdown = 1.0\non_missed = \"warn\"\npin_cpu = false\nrealtime_class = false\n";
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let (dir, _) = setup(PACED);
        let d = dir.path();
        let child = Command::new(env!("CARGO_BIN_EXE_cosim"))
            .arg("--cache")
            .arg(d.join("cache"))
            .args([
                "run",
                "exp.toml",
                "--set",
                "stop=600",
                "--summary-json",
                "s.json",
            ])
            .current_dir(d)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // The results file is made after the handlers are in place: then signal.
        let start = std::time::Instant::now();
        while !d.join("out/live.csv").exists() {
            assert!(
                start.elapsed() < std::time::Duration::from_secs(60),
                "no run"
            );
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
        let sent = Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{stderr}");
        assert!(stderr.contains("stopped at t = "), "{stderr}");
        let json = fs::read_to_string(d.join("s.json")).unwrap();
        assert!(json.contains("stopped at t = "), "{json}");
        // The results: a header and the rows up to the stop, every row complete.
        let mut rows = csv::Reader::from_path(d.join("out/live.csv")).unwrap();
        let width = rows.headers().unwrap().len();
        let records: Vec<_> = rows.records().map(|r| r.unwrap()).collect();
        assert!(!records.is_empty());
        assert!(records.iter().all(|r| r.len() == width));
        let last: f64 = records.last().unwrap()[0].parse().unwrap();
        assert!(
            json.contains(&format!("stopped at t = {last} s")),
            "the stop's time is the last row's ({last}): {json}"
        );
        assert!(d.join("out/live.telemetry.csv").exists(), "{stderr}");
        assert!(d.join("out/live.hw.recording.csv").exists(), "{stderr}");
    }
}

/// A paced run that misses its deadlines (1 ns of wall time per 1 ms step: every
/// step after the warm-up is late, on any machine) finishes and writes everything,
/// but its verdict is "not kept" in the summary and in the JSON, and `cosim run`
/// exits with 4; with `max_missed = 1` (any share may be late) the same run is kept
/// and exits 0.
#[test]
fn a_run_that_does_not_keep_real_time_says_so_and_exits_4() {
    for (max_missed, code, kept) in [("", 4, false), ("max_missed = 1.0\n", 0, true)] {
        let realtime = format!(
            "[realtime]\nslowdown = 1e-6\nbusy_wait = 0.0\npin_cpu = false\nrealtime_class = false\n{max_missed}"
        );
        let (dir, _) = setup(&realtime);
        let d = dir.path();
        let out = cosim(d, &["run", "exp.toml", "--summary-json", "s.json"]);
        assert_eq!(out.code, code, "{}", out.stderr);
        let json: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
        let v = &json["pacing"]["verdict"];
        assert_eq!(v["kept"], kept, "{json}");
        assert_eq!(v["steps"], 40, "{json}");
        assert!(v["late"].as_u64().unwrap() >= 39, "{json}");
        if kept {
            assert!(
                out.stderr.contains("verdict: real time kept"),
                "{}",
                out.stderr
            );
        } else {
            assert!(
                out.stderr.contains("verdict: real time NOT kept")
                    && out.stderr.contains("cosim run: real time NOT kept"),
                "{}",
                out.stderr
            );
        }
        assert!(d.join("out/live.csv").exists());
    }
}
