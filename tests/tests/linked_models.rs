//! Linked models are their FMUs: the shipped experiments run with their instances
//! swapped for the model crates linked in process (no `.fmu`, no shared library)
//! give the packaged FMUs' results bit for bit: every recorded value of every
//! step, and every metric.

mod common;

use cosim_core::experiment::{Experiment, Fmu};
use cosim_core::model;

/// The experiment file with the instances named in `linked` swapped for the
/// models linked into this test.
fn with_linked(file: &str, linked: &[(&str, Fmu)]) -> (Experiment, Experiment) {
    let path = common::workspace_root().join("experiments").join(file);
    let from_fmus = cosim_file::load_experiment(&path).unwrap();
    let mut in_process = from_fmus.clone();
    for (name, fmu) in linked {
        in_process.instances.get_mut(name).unwrap().fmu = fmu.clone();
    }
    (from_fmus, in_process)
}

#[test]
fn the_jump_with_linked_models_equals_the_jump_with_the_packaged_fmus() {
    common::packaged();
    let dir = tempfile::tempdir().unwrap();
    let (fmus, linked) = with_linked(
        "jump.toml",
        &[
            ("jumper", model::linked::<jumper::Jumper>()),
            ("ground", model::linked::<substrate::Substrate>()),
        ],
    );
    let (_, a, ma) = common::run_bits(&fmus, dir.path());
    let (_, b, mb) = common::run_bits(&linked, dir.path());
    assert_eq!(a.len(), 2001);
    assert!(a == b, "every recorded value of every step is the same");
    assert_eq!(ma, mb);
    assert!(!ma.is_empty());
}

#[test]
fn reverse_haptics_with_a_linked_robot_equals_the_packaged_fmus() {
    common::packaged();
    let dir = tempfile::tempdir().unwrap();
    // Three model crates in one process, one of them still loaded from its FMU.
    let (fmus, linked) = with_linked(
        "rh_1ms.toml",
        &[
            ("jumper", model::linked::<jumper::Jumper>()),
            ("robot", model::linked::<manipulator::Manipulator>()),
        ],
    );
    let (_, a, ma) = common::run_bits(&fmus, dir.path());
    let (_, b, mb) = common::run_bits(&linked, dir.path());
    assert!(a == b, "every recorded value of every step is the same");
    assert_eq!(ma, mb);
}
