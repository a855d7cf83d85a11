//! The packaged FMUs' Windows binaries (`binaries/win64/<id>.dll`), loaded under
//! wine64 through the C API, give the same numbers as their Linux binaries.
//!
//! One small C importer (tests/fixtures/fmi_driver.c) is built twice: with
//! mingw-w64 for Windows and with the host's cc. Each FMU runs 50 steps of its
//! DefaultExperiment step in both, from the same start values, and both print
//! every Real output after every step with 17 digits; the two must agree (to
//! 1e-7 of each output's range: see [`disagreement`]) and every FMI call must
//! return fmi2OK. The hardware adapters run their rig in process (offline), and
//! the robot adapter also over UDP against the (Linux) robot emulator on
//! loopback. Needs what scripts/setup.sh installs: gcc-mingw-w64-x86-64 and
//! wine64.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{packaged, workspace_root};
use cosim_core::companion::Companion;
use cosim_core::experiment::CompanionSpec;
use cosim_fmi::description::{Causality, VariableKind, parse};

const MINGW: &str = "x86_64-w64-mingw32-gcc";
const WINE: &str = "/usr/lib/wine/wine64";

/// Start values per model (by name) that put it through more than its rest
/// state: muscles on, a foot in the ground, a target to reach.
fn sets(model: &str) -> &'static [(&'static str, &'static str)] {
    match model {
        "jumper" => &[("u_hip", "1"), ("u_knee", "1"), ("u_ankle", "1")],
        "substrate" => &[
            ("foot.z", "-0.002"),
            ("foot.pitch", "0.3"),
            ("foot.vz", "-0.01"),
        ],
        "manipulator" => &[("target.z", "-0.06"), ("target.pitch", "0.3")],
        "musculotendon" => &[
            ("tibialis_anterior.excitation", "1"),
            ("ankle.velocity", "0.5"),
        ],
        "antagonist" => &[("u_flexor", "0.5")],
        "aquarium" => &[("torque", "0.002")],
        "frog" => &[("activation", "0.5"), ("rate", "2")],
        // A raised-cosine pulse inside the 50 steps (cos from each C runtime).
        "signals" => &[
            ("kind", "4"),
            ("t0", "0.01"),
            ("duration", "0.03"),
            ("amplitude", "2.5"),
        ],
        // The adapters with their rig emulated in process (no robot on a network):
        // the foot pressed into the rubber, the aquarium's foot driven.
        "robot_adapter" => &[
            ("offline", "1"),
            ("target.z", "-0.062"),
            ("target.pitch", "1.5707963"),
        ],
        "aquarium_adapter" => &[("offline", "1"), ("torque", "0.002")],
        _ => &[],
    }
}

fn run(cmd: &mut Command, what: &str) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run {cmd:?}: {e}; run `bash scripts/setup.sh`"));
    let stdout = String::from_utf8_lossy(&out.stdout).replace("\r\n", "\n");
    assert!(
        out.status.success(),
        "{what}: {} failed ({}):\n{stdout}\n{}",
        cmd.get_program().to_string_lossy(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// `file:///...` of a local folder, as the Windows side sees it (wine maps the
/// Linux root to drive Z:).
fn resource_uri(dir: &Path, windows: bool) -> String {
    let path = dir.display().to_string();
    if windows {
        format!("file:///Z:{path}")
    } else {
        format!("file://{path}")
    }
}

#[test]
fn every_win64_binary_runs_under_wine_as_its_linux_binary_does() {
    let fixtures = workspace_root().join("tests/fixtures");
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path();
    let exe = tmp.join("fmi_driver.exe");
    let native = tmp.join("fmi_driver");
    run(
        Command::new(MINGW)
            .arg("-O1")
            .arg("-o")
            .arg(&exe)
            .arg(fixtures.join("fmi_driver.c")),
        "building the Windows driver",
    );
    // Next to the driver, where Windows looks first (wine has no such DLL).
    run(
        Command::new(MINGW)
            .args(["-O1", "-shared", "-o"])
            .arg(tmp.join("bcryptprimitives.dll"))
            .arg(fixtures.join("wine_bcryptprimitives.c"))
            .arg("-ladvapi32"),
        "building the wine stand-in of bcryptprimitives.dll",
    );
    run(
        Command::new("cc")
            .arg("-O1")
            .arg("-o")
            .arg(&native)
            .arg(fixtures.join("fmi_driver.c"))
            .arg("-ldl"),
        "building the Linux driver",
    );
    let prefix = tmp.join("wineprefix");
    let (mut checked, mut bitwise) = (Vec::new(), Vec::new());
    let mut networked = false;
    for fmu in packaged() {
        let id = fmu.file_stem().unwrap().to_string_lossy().into_owned();
        let unpacked = tmp.join(&id);
        common::unpack_into(fmu, &unpacked);
        let dll = unpacked.join(format!("binaries/win64/{id}.dll"));
        assert!(dll.exists(), "{id}.fmu has no binaries/win64/{id}.dll");
        let xml = std::fs::read_to_string(unpacked.join("modelDescription.xml")).unwrap();
        let md = parse(&xml, Path::new("modelDescription.xml")).unwrap();
        let start: Vec<String> = sets(&id)
            .iter()
            .map(|(name, value)| {
                let v = md
                    .variables
                    .iter()
                    .find(|v| v.name == *name)
                    .unwrap_or_else(|| panic!("{id} has no variable {name}"));
                let kind = match v.kind {
                    VariableKind::Real { .. } => 'r',
                    VariableKind::Boolean { .. } => 'b',
                    _ => 'i',
                };
                format!("{kind}:{}={value}", v.value_reference)
            })
            .collect();
        let compared: Vec<&str> = md
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .filter(|v| matches!(v.kind, VariableKind::Real { .. }))
            // The adapters' wall-clock measurements (the round trip, the robot's
            // clock) differ from run to run on any one platform.
            .filter(|v| !matches!(v.name.as_str(), "link.round_trip" | "link.robot_time"))
            .map(|v| v.name.as_str())
            .collect();
        let outputs: Vec<String> = compared
            .iter()
            .map(|name| vr(&md, name).to_string())
            .collect();
        let step = md
            .default_experiment
            .as_ref()
            .and_then(|d| d.step_size)
            .expect("a DefaultExperiment stepSize");
        let args = |lib: PathBuf, windows: bool, start: &str| {
            vec![
                lib.display().to_string(),
                md.guid.clone(),
                resource_uri(&unpacked.join("resources"), windows),
                start.to_string(),
                outputs.join(","),
                "50".to_string(),
                format!("{step:?}"),
            ]
        };
        let linux_with = |start: &str| {
            run(
                Command::new(&native).args(args(
                    unpacked.join(format!("binaries/linux64/{id}.so")),
                    false,
                    start,
                )),
                &format!("{id} on Linux"),
            )
        };
        let windows_with = |start: &str| {
            run(
                Command::new(WINE)
                    .arg(&exe)
                    .args(args(dll.clone(), true, start))
                    .env("WINEPREFIX", &prefix)
                    .env("WINEDEBUG", "-all")
                    .env("WINEDLLOVERRIDES", "mscoree,mshtml="),
                &format!("{id} under wine"),
            )
        };
        let start = start.join(",");
        let (linux, windows) = (linux_with(&start), windows_with(&start));
        compare(&id, &linux, &windows);
        if linux == windows {
            bitwise.push(id.clone());
        }
        if id == "robot_adapter" {
            // Over the network too: the DLL's UDP (Winsock under wine) against a
            // robot emulator on loopback, lock-step, as the .so does, each with
            // an emulator of its own. A reply may take up to 1 s (a loaded
            // machine, wine), so that none is lost: a lost one would change the
            // physics (its channels hold their last values).
            let offline = format!("b:{}=", vr(&md, "offline"));
            let network = |port: u16| {
                let mut sets = vec![
                    format!("{offline}0"),
                    format!("i:{}={port}", vr(&md, "robot.port")),
                    format!("r:{}=1.0", vr(&md, "reply_timeout")),
                ];
                sets.extend(
                    start
                        .split(',')
                        .filter(|s| !s.starts_with(&offline))
                        .map(String::from),
                );
                sets.join(",")
            };
            let (robot, port) = robot_emulator();
            let linux = linux_with(&network(port));
            drop(robot);
            let (robot, port) = robot_emulator();
            let windows = windows_with(&network(port));
            drop(robot);
            compare("robot_adapter over UDP", &linux, &windows);
            // Every reply came on time, and the robot's foot felt the rubber.
            let last = linux.lines().rfind(|l| l.starts_with("t=")).unwrap();
            let value = |name: &str| -> f64 {
                let column = compared.iter().position(|n| *n == name).unwrap();
                last.split(' ').nth(1 + column).unwrap().parse().unwrap()
            };
            assert_eq!(value("link.success_rate"), 1.0, "{last}");
            assert!(value("wrench.fz").abs() > 0.1, "{last}");
            networked = true;
        }
        checked.push(id);
    }
    eprintln!("win64 = linux64 for {checked:?}; bit for bit for {bitwise:?}");
    assert!(checked.len() >= 10, "only {checked:?} have win64 binaries");
    assert!(networked, "the robot adapter ran over UDP");
}

/// The value reference of a variable by name.
fn vr(md: &cosim_fmi::description::ModelDescription, name: &str) -> u32 {
    md.variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

/// Both drivers did 50 steps with every call fmi2OK, and agree (see [`disagreement`]).
fn compare(what: &str, linux: &str, windows: &str) {
    assert_eq!(
        linux.lines().filter(|l| l.starts_with("t=")).count(),
        50,
        "{what}: {linux}"
    );
    if let Some(diff) = disagreement(linux, windows) {
        panic!(
            "{what}: the win64 binary's outputs differ from the linux64 binary's: {diff}\n--- linux\n{linux}\n--- wine\n{windows}"
        );
    }
}

/// The robot emulator (the Linux program, lock-step, the manipulator rig from the
/// packaged FMUs) on a free loopback port, started as an experiment's
/// `[[companions]]` is (ready once it says where it listens); stopped when dropped.
fn robot_emulator() -> (Companion, u16) {
    let exe = std::env::current_exe().unwrap();
    let program = exe
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("robot-emulator");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let at = format!("127.0.0.1:{port}");
    let fmus = workspace_root().join("target/fmus");
    let spec = CompanionSpec {
        command: [program.to_str().unwrap(), "--fmus", fmus.to_str().unwrap()]
            .into_iter()
            .chain(["--bind", &at, "--watchdog", "30"])
            .map(String::from)
            .collect(),
        ready: Some(format!("on {at}")),
        timeout: 30.0,
    };
    let robot = Companion::start(&spec, &workspace_root()).unwrap_or_else(|e| panic!("{e}"));
    (robot, port)
}

/// Where two drivers' outputs disagree by more than 1e-7 of the output's largest
/// magnitude over the run (plus 1e-12). Not bit for bit: the two C runtimes'
/// libm (glibc's, msvcrt's) may round sin or exp differently in the last bit,
/// and an adaptive integrator (CVODE, in the jumper) carries that forward: the
/// jumper's outputs differ by up to about 2e-9 relative.
fn disagreement(linux: &str, windows: &str) -> Option<String> {
    let rows = |s: &str| -> Vec<Vec<f64>> {
        s.lines()
            .filter(|l| l.starts_with("t="))
            .map(|l| {
                l.trim_start_matches("t=")
                    .split(' ')
                    .map(|x| x.parse().unwrap())
                    .collect()
            })
            .collect()
    };
    let (a, b) = (rows(linux), rows(windows));
    if a.len() != b.len() || a.iter().zip(&b).any(|(x, y)| x.len() != y.len()) {
        return Some("different numbers of steps or outputs".into());
    }
    let columns = a.first().map_or(0, Vec::len);
    for c in 0..columns {
        let scale = a.iter().map(|r| r[c].abs()).fold(0.0, f64::max);
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            if (x[c] - y[c]).abs() > 1e-7 * scale + 1e-12 || x[c].is_nan() != y[c].is_nan() {
                return Some(format!("step {k}, column {c}: {} against {}", x[c], y[c]));
            }
        }
    }
    None
}
