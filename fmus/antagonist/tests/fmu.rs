//! The FMU through the kit's instance (as its C functions drive it): the
//! perturbation analysis against the analytic stiffness, the reaching score,
//! FMU-state round trips.

use antagonist::{Antagonist, MODE_PULSES, Vars};
use fmu_kit::Status;
use fmu_kit::testing::Harness;

fn fmu(mode: i32, viscosity: bool, parameters: &[(&str, f64)]) -> (Harness<Antagonist>, Vars) {
    let mut h = Harness::<Antagonist>::new("hinge");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        h.instance
            .set_integer(&[v.control_mode.value_reference()], &[mode]),
        Status::Ok
    );
    assert_eq!(
        h.instance
            .set_boolean(&[v.viscosity.value_reference()], &[viscosity as i32]),
        Status::Ok
    );
    for &(name, x) in parameters {
        let vr = h
            .instance
            .table()
            .by_name(name)
            .unwrap_or_else(|| panic!("no {name}"))
            .value_reference;
        assert_eq!(h.instance.set_real(&[vr], &[x]), Status::Ok, "{name}");
    }
    assert!(
        h.instance.exit_initialization_mode() <= Status::Warning,
        "{:?}",
        h.problems()
    );
    (h, v)
}

fn integer(h: &mut Harness<Antagonist>, v: fmu_kit::Integer) -> i32 {
    h.get_integer(v)
}

#[test]
fn a_small_torque_step_measures_the_analytic_stiffness() {
    let (mut h, v) = fmu(0, true, &[("u_flexor", 0.3), ("u_extensor", 0.3)]);
    for _ in 0..1000 {
        h.step(1e-3);
    }
    let analytic = h.get(v.stiffness);
    assert!((analytic - 0.3 * 9.2328).abs() < 1e-3, "{analytic}");
    h.set(v.torque_ext, 0.05);
    for _ in 0..6000 {
        h.step(1e-3);
    }
    assert_eq!(integer(&mut h, v.perturbation.onsets), 1);
    assert_eq!(h.get(v.perturbation.rest_angle), 0.0);
    assert_eq!(h.get(v.perturbation.rest_stiffness), analytic);
    let measured = h.get(v.perturbation.stiffness);
    assert!(
        (measured / analytic - 1.0).abs() < 2e-3,
        "{measured} vs {analytic}"
    );
    assert!(h.get(v.perturbation.deflection) > 0.0);
    assert_eq!(integer(&mut h, v.perturbation.crossings), 0);
    assert!(h.get(v.damping_ratio) > 1.0, "{}", h.get(v.damping_ratio));
    assert!(h.get(v.balance_error).abs() < 1e-9);
}

#[test]
fn holding_the_co_activation_reaches_and_stops_at_45_degrees() {
    // The optimisation's fastest strategy (experiments/antagonist_optimise.toml).
    let p = [
        ("pulse.d1", 2.0),
        ("pulse.t2", 0.05),
        ("pulse.d2", 2.0),
        ("reach.rate_tolerance", 0.0349),
    ];
    let (mut h, v) = fmu(MODE_PULSES, true, &p);
    for _ in 0..2000 {
        h.step(1e-3);
        // No load ever: the rest angle follows the joint, no deflection.
        assert_eq!(h.get(v.perturbation.rest_angle), h.get(v.angle));
        assert_eq!(h.get(v.perturbation.deflection), 0.0);
    }
    assert_eq!(integer(&mut h, v.reach.settled), 1);
    let t = h.get(v.reach.settle_time);
    assert!(t > 0.2 && t < 0.5, "{t}");
    assert!(h.get(v.reach.error).abs() < 0.035);
    // Without viscosity the same pulses leave it oscillating: no score.
    let (mut h, v) = fmu(MODE_PULSES, false, &p);
    for _ in 0..2000 {
        h.step(1e-3);
    }
    assert_eq!(integer(&mut h, v.reach.settled), 0);
    assert_eq!(h.get(v.reach.settle_time), 10.0);
}

fn snapshot(h: &mut Harness<Antagonist>) -> Vec<u64> {
    let n = h.instance.table().variables().len() as u32;
    let vrs: Vec<u32> = (0..n)
        .filter(|&vr| {
            h.instance.table().get(vr).unwrap().base_type == fmu_kit::variables::BaseType::Real
        })
        .collect();
    let mut out = vec![0.0; vrs.len()];
    assert_eq!(h.instance.get_real(&vrs, &mut out), Status::Ok);
    let mut ints = [0; 4];
    let ivrs: Vec<u32> = (0..n)
        .filter(|&vr| {
            h.instance.table().get(vr).unwrap().base_type == fmu_kit::variables::BaseType::Integer
        })
        .collect();
    assert_eq!(
        h.instance.get_integer(&ivrs, &mut ints[..ivrs.len()]),
        Status::Ok
    );
    out.iter()
        .map(|x| x.to_bits())
        .chain(ints.iter().map(|&i| i as u64))
        .collect()
}

fn drive(h: &mut Harness<Antagonist>, v: &Vars, from: usize, to: usize) -> Vec<Vec<u64>> {
    (from..to)
        .map(|k| {
            // A load pulse from step 250 to 300 (the analyses see onsets).
            h.set(
                v.torque_ext,
                if (250..300).contains(&k) { 0.4 } else { 0.0 },
            );
            h.step(1e-3);
            snapshot(h)
        })
        .collect()
}

#[test]
fn fmu_state_round_trips_continue_identically() {
    let (mut h, v) = fmu(
        MODE_PULSES,
        true,
        &[("pulse.d1", 0.25), ("pulse.t2", 0.12), ("pulse.d2", 0.3)],
    );
    drive(&mut h, &v, 0, 200);
    let state = h.instance.get_fmu_state().unwrap();
    let bytes = h
        .instance
        .serialize_fmu_state("fmi2SerializeFMUstate", &state)
        .unwrap();
    let first = drive(&mut h, &v, 200, 400);
    assert_eq!(h.instance.set_fmu_state(&state), Status::Ok);
    assert_eq!(drive(&mut h, &v, 200, 400), first, "in memory");
    let restored = h.instance.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(h.instance.set_fmu_state(&restored), Status::Ok);
    assert_eq!(drive(&mut h, &v, 200, 400), first, "serialized");
}

#[test]
fn a_bad_parameter_is_refused_with_its_name() {
    let mut h = Harness::<Antagonist>::new("hinge");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        h.instance
            .set_real(&[v.muscles[1].l0.value_reference()], &[0.0]),
        Status::Error
    );
    assert!(
        h.problems().iter().any(|m| m.contains("extensor.l0")),
        "{:?}",
        h.problems()
    );
}
