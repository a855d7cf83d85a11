//! The FMU through the kit's instance: the start at rest, rollback, the clamp flag
//! and its warning, parameter errors.

use fmu_kit::Status;
use fmu_kit::testing::Harness;
use fmu_kit::variables::BaseType;
use manipulator::{Manipulator, Vars};

fn fmu(parameters: &[(&str, f64)]) -> (Harness<Manipulator>, Vars, Status) {
    let mut h = Harness::<Manipulator>::new("manipulator");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    for &(name, x) in parameters {
        let vr = h
            .instance
            .table()
            .by_name(name)
            .unwrap_or_else(|| panic!("no {name}"))
            .value_reference;
        assert_eq!(h.instance.set_real(&[vr], &[x]), Status::Ok, "{name}");
    }
    let status = h.instance.exit_initialization_mode();
    (h, v, status)
}

/// Every Real, Integer and Boolean of the model, as bits.
fn snapshot(h: &mut Harness<Manipulator>) -> Vec<u64> {
    let table = h.instance.table().clone();
    let of = |t: BaseType| -> Vec<u32> {
        table
            .variables()
            .iter()
            .filter(|v| v.base_type == t)
            .map(|v| v.value_reference)
            .collect()
    };
    let (reals, ints, bools) = (
        of(BaseType::Real),
        of(BaseType::Integer),
        of(BaseType::Boolean),
    );
    let mut r = vec![0.0; reals.len()];
    let mut i = vec![0; ints.len()];
    let mut b = vec![0; bools.len()];
    assert_eq!(h.instance.get_real(&reals, &mut r), Status::Ok);
    assert_eq!(h.instance.get_integer(&ints, &mut i), Status::Ok);
    assert_eq!(h.instance.get_boolean(&bools, &mut b), Status::Ok);
    r.iter()
        .map(|x| x.to_bits())
        .chain(i.iter().map(|&x| x as u64))
        .chain(b.iter().map(|&x| x as u64))
        .collect()
}

#[test]
fn starts_at_rest_on_the_initial_target() {
    let (mut h, v, status) = fmu(&[
        ("initial.x", 0.02),
        ("initial.z", -0.01),
        ("initial.pitch", 0.3),
    ]);
    assert_eq!(status, Status::Ok, "{:?}", h.problems());
    for (var, x) in [(v.target.a, 0.02), (v.target.b, -0.01), (v.target.c, 0.3)] {
        h.set(var, x);
    }
    let (x0, z0, p0) = (h.get(v.ee.a), h.get(v.ee.b), h.get(v.ee.c));
    assert!((x0 - 0.02).abs() < 1e-12 && (z0 + 0.01).abs() < 1e-12 && (p0 - 0.3).abs() < 1e-12);
    for _ in 0..1000 {
        h.step(1e-4);
    }
    // No transient: after 0.1 s the tip is where it started to within the encoders'
    // resolution (a count at the wrist moves the tip 0.09 mm).
    let moved = (h.get(v.ee.a) - x0).hypot(h.get(v.ee.b) - z0);
    println!(
        "tip moved {:.4} mm in 0.1 s; tracking error {:.4} mm",
        moved * 1e3,
        h.get(v.position_error) * 1e3
    );
    assert!(moved < 2e-4, "{moved}");
    assert!(h.get(v.position_error) < 2e-4);
    // Unloaded: the zeroed sensor reads nothing.
    for w in [v.wrench.a, v.wrench.b] {
        assert!(h.get(w).abs() < 0.05);
    }
}

#[test]
fn rollback_repeats_a_step_bit_for_bit() {
    let (mut h, v, status) = fmu(&[]);
    assert_eq!(status, Status::Ok);
    h.set(v.target.b, -0.01);
    h.set(v.contact.b, 5.0);
    h.set(v.contact.a, -1.0);
    // Partial control periods: 137 us steps leave a phase in the state.
    for _ in 0..20 {
        h.step(1.37e-4);
    }
    let state = h.instance.get_fmu_state().unwrap();
    let bytes = h
        .instance
        .serialize_fmu_state("fmi2SerializeFMUstate", &state)
        .unwrap();
    h.set(v.target.a, 0.005);
    h.step(1.37e-4);
    h.step(2.9e-4);
    let first = snapshot(&mut h);
    assert_eq!(h.instance.set_fmu_state(&state), Status::Ok);
    h.set(v.target.a, 0.005);
    h.step(1.37e-4);
    h.step(2.9e-4);
    assert_eq!(snapshot(&mut h), first, "rollback through fmi2SetFMUstate");
    let restored = h.instance.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(h.instance.set_fmu_state(&restored), Status::Ok);
    h.set(v.target.a, 0.005);
    h.step(1.37e-4);
    h.step(2.9e-4);
    assert_eq!(
        snapshot(&mut h),
        first,
        "rollback through a serialized state"
    );
}

#[test]
fn an_unreachable_target_is_clamped_flagged_and_logged_once_per_episode() {
    let (mut h, v, status) = fmu(&[]);
    assert_eq!(status, Status::Ok);
    h.set(v.target.a, 1.0);
    assert!(
        h.instance
            .get_boolean(&[v.workspace_clamped.value_reference()], &mut [0])
            == Status::Ok
    );
    for _ in 0..3000 {
        let t = h.instance.time();
        assert!(h.instance.do_step(t, 1e-4, false) <= Status::Warning);
    }
    let mut flag = [0];
    h.instance
        .get_boolean(&[v.workspace_clamped.value_reference()], &mut flag);
    assert_eq!(flag[0], 1);
    let warnings = |h: &Harness<Manipulator>| {
        h.problems()
            .iter()
            .filter(|m| m.contains("outside the arm's workspace"))
            .count()
    };
    assert_eq!(warnings(&h), 1, "{:?}", h.problems());
    let n = h.instance.table().variables().len() as u32;
    let reals: Vec<u32> = (0..n)
        .filter(|&vr| h.instance.table().get(vr).unwrap().base_type == BaseType::Real)
        .collect();
    let mut out = vec![0.0; reals.len()];
    h.instance.get_real(&reals, &mut out);
    assert!(out.iter().all(|x| x.is_finite()));
    println!(
        "stretched towards x = 1 m: tip at x = {:.4} m, error {:.4} m",
        h.get(v.ee.a),
        h.get(v.position_error)
    );
    // Back in reach, then out again: a second episode, a second warning.
    h.set(v.target.a, 0.0);
    h.step(1e-4);
    h.instance
        .get_boolean(&[v.workspace_clamped.value_reference()], &mut flag);
    assert_eq!(flag[0], 0);
    h.set(v.target.c, 2.0);
    let t = h.instance.time();
    assert_eq!(h.instance.do_step(t, 1e-4, false), Status::Warning);
    assert_eq!(warnings(&h), 2);
}

#[test]
fn bad_parameters_are_refused_with_a_reason() {
    for (params, needle) in [
        (vec![("ee.inertia", 0.0)], "I_ee > 0"),
        (vec![("ee.inertia", 1e-6)], "point"),
        (
            vec![("shoulder.max_angle", 1.2), ("elbow.max_angle", 0.6)],
            "parallelogram",
        ),
        (
            vec![("elbow.min_angle", 0.5), ("elbow.max_angle", 0.4)],
            "elbow.min_angle",
        ),
        (vec![("ft.corner", 6000.0)], "Nyquist"),
        (vec![("internal_step", 2e-4)], "control period"),
    ] {
        let (h, _, status) = fmu(&params);
        assert_eq!(status, Status::Error, "{params:?}");
        assert!(
            h.problems().iter().any(|m| m.contains(needle)),
            "{params:?}: {:?}",
            h.problems()
        );
    }
    // NaN is refused by the kit at the set.
    let mut h = Harness::<Manipulator>::new("manipulator");
    h.instance.setup_experiment(None, 0.0, None);
    h.instance.enter_initialization_mode();
    let vr = h
        .instance
        .table()
        .by_name("ee.mass")
        .unwrap()
        .value_reference;
    assert_eq!(h.instance.set_real(&[vr], &[f64::NAN]), Status::Error);
}
