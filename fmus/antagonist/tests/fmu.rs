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

fn boolean(h: &mut Harness<Antagonist>, v: fmu_kit::Boolean) -> bool {
    let mut out = [0];
    assert_eq!(
        h.instance.get_boolean(&[v.value_reference()], &mut out),
        Status::Ok
    );
    out[0] != 0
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
    // A hold strategy: a1 = 0.6 and a2 = 0.4 held hold the joint at 44.4 deg.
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
    // In band and slower than 2 deg/s from 0.77 s on (measured 0.769 s).
    assert!(t > 0.5 && t < 1.0, "{t}");
    assert!(h.get(v.reach.error).abs() < 0.035);
    // Without viscosity the same pulses leave it oscillating: no score.
    let (mut h, v) = fmu(MODE_PULSES, false, &p);
    for _ in 0..2000 {
        h.step(1e-3);
    }
    assert_eq!(integer(&mut h, v.reach.settled), 0);
    assert_eq!(h.get(v.reach.settle_time), 10.0);
}

#[test]
fn the_papers_criterion_counts_a_stop_not_a_turning_point() {
    // a1 = a2 = 0.2 (the paper's), as the optimisation runs them (0.25 ms RK4).
    let pattern = |d1: f64, t2: f64, d2: f64| {
        [
            ("pulse.a1", 0.2),
            ("pulse.a2", 0.2),
            ("pulse.d1", d1),
            ("pulse.t2", t2),
            ("pulse.d2", d2),
            ("internal_step", 2.5e-4),
        ]
    };
    let run = |viscosity: bool, p: &[(&str, f64)]| {
        let (mut h, v) = fmu(MODE_PULSES, viscosity, p);
        for _ in 0..2000 {
            h.step(1e-3);
        }
        (h, v)
    };
    // Viscous co-contraction from 0.125 to 0.35 s brakes the joint at 41.2 deg, from
    // where it creeps into the band at 1.77 deg/s: stopped from 1.533 s to the end.
    let (mut h, v) = run(true, &pattern(0.35, 0.125, 0.2));
    assert!(boolean(&mut h, v.reach.reached));
    assert_eq!(integer(&mut h, v.reach.settled), 1);
    let t = h.get(v.reach.reach_time);
    assert!((t - 1.533).abs() < 1e-9, "{t}");
    assert_eq!(h.get(v.reach.settle_time), t);
    assert!((h.get(v.reach.longest_stop) - (2.0 - t)).abs() < 1e-9);
    // At rest in band first at the brake's turning point, at 43.1 deg at 0.296 s,
    // which is no stop (the joint comes back down to 41.2 deg).
    let rest = h.get(v.reach.rest_time);
    assert!((rest - 0.296).abs() < 1e-3, "{rest}");
    // Without viscosity the same pulses leave it moving.
    let (mut h, v) = run(false, &pattern(0.35, 0.125, 0.2));
    assert!(!boolean(&mut h, v.reach.reached));
    assert_eq!(h.get(v.reach.reach_time), 10.0);
    assert_eq!(integer(&mut h, v.reach.settled), 0);
    // The antagonist reverses the joint at 46 deg at 0.262 s: at rest for an
    // instant, between two communication points, but not stopped.
    let (mut h, v) = run(true, &pattern(0.15, 0.15, 0.125));
    assert!(boolean(&mut h, v.reach.rested));
    let t = h.get(v.reach.rest_time);
    assert!((t - 0.262).abs() < 1e-3, "{t}");
    assert!(!boolean(&mut h, v.reach.reached));
    assert!(h.get(v.reach.longest_stop) < 0.005);
    // With dwell = 0 the instant counts.
    let mut p = pattern(0.15, 0.15, 0.125).to_vec();
    p.push(("reach.dwell", 0.0));
    let (mut h, v) = run(true, &p);
    assert!(boolean(&mut h, v.reach.reached));
    assert_eq!(h.get(v.reach.reach_time), t);
}

/// Every Real, Integer and Boolean variable, as bits.
fn snapshot(h: &mut Harness<Antagonist>) -> Vec<u64> {
    use fmu_kit::variables::BaseType;
    let n = h.instance.table().variables().len() as u32;
    let of = |h: &Harness<Antagonist>, t: BaseType| -> Vec<u32> {
        (0..n)
            .filter(|&vr| h.instance.table().get(vr).unwrap().base_type == t)
            .collect()
    };
    let (rvrs, ivrs, bvrs) = (
        of(h, BaseType::Real),
        of(h, BaseType::Integer),
        of(h, BaseType::Boolean),
    );
    assert!(!ivrs.is_empty() && !bvrs.is_empty());
    let mut reals = vec![0.0; rvrs.len()];
    assert_eq!(h.instance.get_real(&rvrs, &mut reals), Status::Ok);
    let mut ints = vec![0; ivrs.len()];
    assert_eq!(h.instance.get_integer(&ivrs, &mut ints), Status::Ok);
    let mut bools = vec![0; bvrs.len()];
    assert_eq!(h.instance.get_boolean(&bvrs, &mut bools), Status::Ok);
    reals
        .iter()
        .map(|x| x.to_bits())
        .chain(ints.iter().map(|&i| i as u64))
        .chain(bools.iter().map(|&b| b as u64))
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
