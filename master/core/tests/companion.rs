//! Companion processes (`[[companions]]`): started, waited for, stopped, and every
//! failure named.

use std::time::{Duration, Instant};

use cosim_core::companion::Companion;
use cosim_core::experiment::CompanionSpec;

fn spec(script: &str, ready: Option<&str>, timeout: f64) -> CompanionSpec {
    CompanionSpec {
        command: vec!["sh".into(), "-c".into(), script.into()],
        ready: ready.map(Into::into),
        timeout,
    }
}

#[test]
fn a_companion_is_waited_for_and_ends_with_the_run() {
    let dir = std::env::temp_dir();
    let c = Companion::start(
        &spec(
            "echo starting >&2; echo 'ready now' >&2; sleep 0.2",
            Some("ready"),
            5.0,
        ),
        &dir,
    )
    .unwrap();
    let t = Instant::now();
    c.finish(Duration::from_secs(5)).unwrap();
    assert!(t.elapsed() < Duration::from_secs(2));
    // One that would run on is stopped after the grace time.
    let c = Companion::start(&spec("echo ready >&2; sleep 30", Some("ready"), 5.0), &dir).unwrap();
    let t = Instant::now();
    c.finish(Duration::from_millis(200)).unwrap();
    assert!(t.elapsed() < Duration::from_secs(2));
}

#[test]
fn companion_failures_say_what_and_what_to_do() {
    let dir = std::env::temp_dir();
    let e = Companion::start(&spec("exit 3", Some("ready"), 5.0), &dir).unwrap_err();
    assert!(
        e.contains("ended (exit status: 3) before printing \"ready\""),
        "{e}"
    );
    let e = Companion::start(&spec("sleep 5", Some("ready"), 0.2), &dir).unwrap_err();
    assert!(e.contains("did not print \"ready\" within 200ms"), "{e}");
    let missing = CompanionSpec {
        command: vec!["./no-such-emulator".into()],
        ready: None,
        timeout: 1.0,
    };
    let e = Companion::start(&missing, &dir).unwrap_err();
    assert!(
        e.contains("cannot start") && e.contains("no-such-emulator") && e.contains("cargo build"),
        "{e}"
    );
    let e = Companion::start(
        &CompanionSpec {
            command: vec![],
            ready: None,
            timeout: 1.0,
        },
        &dir,
    )
    .unwrap_err();
    assert!(e.contains("command is empty"), "{e}");
    let c = Companion::start(&spec("echo ready >&2; exit 4", Some("ready"), 5.0), &dir).unwrap();
    let e = c.finish(Duration::from_secs(5)).unwrap_err();
    assert!(e.contains("ended with exit status: 4"), "{e}");
}
