//! Two model crates linked into one test and coupled in process through a
//! `Session`, with no `.fmu`: the jumper on the rubber substrate, built with the
//! `Experiment` builder. (tests/tests/linked_models.rs checks that this gives the
//! packaged FMUs' results bit for bit.)

use cosim_core::experiment::{AlgorithmName, Experiment, InstanceSpec, SignalSpec};
use cosim_core::observer::MemoryRecorder;
use cosim_core::{Session, SessionOptions, model};

fn jump() -> Experiment {
    let mut e = Experiment::new(0.0, 0.2, 1e-4)
        .named("jump in process")
        .algorithm(AlgorithmName::Jacobi)
        .instance(
            "jumper",
            InstanceSpec::fmu(model::linked::<jumper::Jumper>())
                .parameter("tip_height0", 0.001382231),
        )
        .instance(
            "ground",
            InstanceSpec::fmu(model::linked::<substrate::Substrate>()).parameter("preset", 0),
        );
    for a in ["x", "z", "pitch", "vx", "vz", "pitch_rate"] {
        e = e.connect(&format!("jumper.tip.{a}"), &format!("ground.foot.{a}"));
    }
    for a in ["fx", "fz", "my"] {
        e = e.connect(&format!("ground.contact.{a}"), &format!("jumper.tip.{a}"));
    }
    for muscle in ["hip", "knee", "ankle"] {
        e = e.source(
            &format!("jumper.u_{muscle}"),
            SignalSpec::Step {
                t0: 0.05,
                before: 0.0,
                after: 1.0,
            },
        );
    }
    e.record(["jumper.com.z", "ground.contact.fz", "jumper.jump.*"])
        .metric("height_m", "final(jumper.jump.height)")
        .metric("takeoffs", "final(jumper.jump.takeoffs)")
        .metric("peak_force_N", "max(ground.contact.fz)")
}

#[test]
fn the_jumper_jumps_off_the_substrate_in_process() {
    let mut session = Session::new(&jump(), &SessionOptions::default()).unwrap();
    let rows = MemoryRecorder::shared();
    session.observe(Box::new(rows.clone()));
    // Step by step to the muscles' switch-on, reading the state by name on the way.
    session.step_until(0.05).unwrap();
    assert!((session.time() - 0.05).abs() < 1e-12);
    let standing = session.get("ground.contact.fz").unwrap().as_real().unwrap();
    let weight = session
        .get("jumper.body_weight")
        .unwrap()
        .as_real()
        .unwrap();
    assert!(
        standing > 0.0,
        "the passive jumper's foot is on the ground: {standing} N"
    );
    let summary = session.run().unwrap();
    assert_eq!(summary.steps, 2000);
    let metric = |name: &str| summary.metrics.iter().find(|(n, _)| n == name).unwrap().1;
    assert!(metric("takeoffs") >= 1.0, "it took off");
    let height = metric("height_m");
    assert!((0.12..0.25).contains(&height), "jump height {height} m");
    assert!(metric("peak_force_N") > 2.0 * weight, "the push-off");
    assert_eq!(rows.lock().times.len(), 2001);
}

#[test]
fn a_linked_model_reports_its_errors_like_an_fmu() {
    let e = jump().instance(
        "ground",
        InstanceSpec::fmu(model::linked::<substrate::Substrate>()).parameter("preset", 9),
    );
    let err = Session::new(&e, &SessionOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("preset"), "{err}");
}
