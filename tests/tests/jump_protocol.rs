//! The jump protocol's start heights (docs/rigs-and-protocols.md): the foot tip "barely touching",
//! defined as the first height at which the contact force exceeds 0.1 N, with the
//! jumper in its start pose; the trials vary the start height around it. The
//! heights in `experiments/jump.toml` (the edge law) and `experiments/jump_paper.toml`
//! (the tip law) are numbers in files, so this test recomputes them from the
//! substrate's contact law and the jumper's geometry and fails when they disagree
//! (after a change of either, rerun it with `--nocapture` and copy the printed list).

use std::path::Path;

use cosim_core::experiment::Value;
use substrate::contact::{Config, ContactModel, NormalLaw, Pose, Twist};
use substrate::presets::Preset;

/// The contact force that counts as touching (N).
const TOUCH_FORCE: f64 = 0.1;
/// The trials' start heights relative to the touch height (m).
const TRIAL_OFFSETS: [f64; 5] = [-0.5e-3, -0.25e-3, 0.0, 0.25e-3, 0.5e-3];

/// The jumper's start pose (fmus/jumper/README.md): knee and ankle at 135 deg, the tip under
/// the hip. The foot's direction `phi3 = q_hip - q_knee + q_ankle` is then the hip
/// angle, from `L1 sin(phi) + L2 sin(phi - 135 deg) + L3 sin(phi) = 0`.
fn start_pitch() -> f64 {
    let (l1, l2, l3) = (0.060, 0.060, 0.040);
    let k = 135f64.to_radians();
    (l2 * k.sin()).atan2(l1 + l3 + l2 * k.cos())
}

/// Static vertical force on the foot with its tip at height `z`.
fn static_force(preset: Preset, law: NormalLaw, z: f64, pitch: f64) -> f64 {
    let pose = Pose { x: 0.0, z, pitch };
    let config = Config {
        law,
        ..Config::with_preset(preset)
    };
    let model = ContactModel::new(config, pose, Twist::default());
    model.evaluate(pose, Twist::default()).static_fz
}

/// The highest tip height at which the force exceeds [`TOUCH_FORCE`] (bisection to
/// 1 nm; the force falls monotonically with height).
fn touch_height(preset: Preset, law: NormalLaw, pitch: f64) -> f64 {
    let (mut low, mut high) = (-0.05, 0.02);
    assert!(static_force(preset, law, low, pitch) > TOUCH_FORCE);
    assert_eq!(static_force(preset, law, high, pitch), 0.0);
    while high - low > 1e-9 {
        let mid = 0.5 * (low + high);
        if static_force(preset, law, mid, pitch) > TOUCH_FORCE {
            low = mid;
        } else {
            high = mid;
        }
    }
    low
}

#[test]
fn the_jump_trials_start_around_barely_touching() {
    trials_start_around_barely_touching("jump.toml", NormalLaw::Edge);
    trials_start_around_barely_touching("rh_1ms.toml", NormalLaw::Edge);
}

/// Under the tip law the tip disc carries the force: touching at
/// `r (1 - cos(pitch)) - F^-1(0.1 N)`, `F^-1` on the table's first segment.
#[test]
fn the_paper_jump_trials_start_around_barely_touching() {
    let touch = trials_start_around_barely_touching("jump_paper.toml", NormalLaw::Tip);
    assert_eq!(
        touch,
        trials_start_around_barely_touching("rh_paper.toml", NormalLaw::Tip)
    );
    let first_contact = 0.010 * (1.0 - start_pitch().cos());
    for (p, h) in Preset::ALL.iter().zip(touch) {
        let (d1, f1) = p.points()[1];
        let closed_form = first_contact - TOUCH_FORCE * d1 / f1;
        assert!(
            (h - closed_form).abs() < 2e-9,
            "{}: {h} vs {closed_form}",
            p.name()
        );
    }
}

fn trials_start_around_barely_touching(name: &str, law: NormalLaw) -> Vec<f64> {
    let pitch = start_pitch();
    let touch: Vec<f64> = Preset::ALL
        .iter()
        .map(|&p| touch_height(p, law, pitch))
        .collect();
    let (mut presets, mut heights) = (Vec::new(), Vec::new());
    for (p, &h) in Preset::ALL.iter().zip(&touch) {
        eprintln!(
            "{}: touching (> {TOUCH_FORCE} N) below tip height {:.4} mm",
            p.name(),
            h * 1e3
        );
        for d in TRIAL_OFFSETS {
            presets.push(*p as i32);
            heights.push(h + d);
        }
    }
    let fmt = |v: Vec<String>| v.join(", ");
    eprintln!(
        "[sweep.list]\n\"ground.preset\" = [{}]\n\"jumper.tip_height0\" = [{}]",
        fmt(presets.iter().map(|p| p.to_string()).collect()),
        fmt(heights.iter().map(|h| format!("{:.9}", h)).collect())
    );
    // Sanity of the law itself: the tilted capsule first meets the surface when the
    // tip is r (1 - cos(pitch)) above it; it must sink below that to carry 0.1 N,
    // and further into a softer material.
    let first_contact = 0.010 * (1.0 - pitch.cos());
    assert!(
        touch.iter().all(|&h| h < first_contact && h > -0.01),
        "{touch:?}"
    );
    let soft_first = |a: Preset, b: Preset| touch[a as usize] < touch[b as usize];
    assert!(soft_first(Preset::Turf, Preset::Sponge) && soft_first(Preset::Sponge, Preset::Rubber));

    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../experiments")
        .join(name);
    let exp = cosim_file::load(&file).unwrap();
    let sweep = exp.sweep.as_ref().expect("the jump has a [sweep]");
    let list = |key: &str| -> Vec<f64> {
        sweep
            .list
            .iter()
            .find(|(k, _)| *k == key)
            .unwrap_or_else(|| panic!("[sweep.list] has no {key}"))
            .1
            .iter()
            .map(|v| match v {
                Value::Integer(i) => *i as f64,
                Value::Real(x) => *x,
                other => panic!("{key}: {other:?}"),
            })
            .collect()
    };
    let (file_presets, file_heights) = (list("ground.preset"), list("jumper.tip_height0"));
    assert_eq!(
        file_presets,
        presets.iter().map(|&p| p as f64).collect::<Vec<_>>()
    );
    for (k, (a, b)) in file_heights.iter().zip(&heights).enumerate() {
        assert!(
            (a - b).abs() < 1e-8,
            "trial {k}: {name} has {a}, the contact law gives {b}"
        );
    }
    assert_eq!(file_heights.len(), heights.len());
    touch
}
