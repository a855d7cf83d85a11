//! The frog FMU through the kit's instance: zero activation, A3/FV2/FL1 check values
//! through the FMU, the body's closed forms, the summary window, FMU-state round trips.

use fmu_kit::Status;
use fmu_kit::testing::Harness;
use frog::{Frog, Vars};
use muscle::{CosinePulse, Otten};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn fmu(model: i32) -> (Harness<Frog>, Vars) {
    fmu_with(model, &[])
}

fn fmu_with(model: i32, parameters: &[(&str, f64)]) -> (Harness<Frog>, Vars) {
    let mut h = Harness::<Frog>::new("frog");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        h.instance
            .set_integer(&[v.muscle.model.value_reference()], &[model]),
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
    assert_eq!(
        h.instance.exit_initialization_mode(),
        Status::Ok,
        "{:?}",
        h.problems()
    );
    (h, v)
}

#[test]
fn zero_activation_nothing_moves() {
    for model in 0..4 {
        let (mut h, v) = fmu(model);
        h.set(v.rate, 3.0);
        for _ in 0..2000 {
            h.step(1e-4);
        }
        for x in [
            v.torque,
            v.velocity,
            v.body.distance,
            v.muscle.force,
            v.muscle.work,
            v.muscle.impulse,
            v.body.thrust,
        ] {
            assert_eq!(h.get(x), 0.0);
        }
        assert_eq!(h.get_integer(v.swim.active_steps), 0);
    }
}

#[test]
fn isometric_pulse_gives_the_a3_integral_times_fl1() {
    // Foot held at 45 deg: L = 1.072 Lo, V = 0. The A3 pulse sampled at the 0.1 ms
    // exchange (as the master's cosine_pulse source does) integrates to S Po dur/2 =
    // 0.4275 N s (the rectangle rule is exact to rounding for a full cosine period);
    // the force is that times FL1(1.072) = 0.904 in the full model, the A3 value in
    // model 1.
    let a3 = CosinePulse {
        t_on: 0.01,
        ..CosinePulse::default()
    };
    let fl = Otten::default().gain(1.072);
    assert!((fl - 0.904).abs() < 5e-4);
    for (model, gain) in [(0, fl), (1, 1.0), (2, fl), (3, 1.0)] {
        let (mut h, v) = fmu(model);
        let mut peak: f64 = 0.0;
        for k in 0..2000 {
            h.set(v.activation, a3.value(k as f64 * 1e-4));
            h.step(1e-4);
            peak = peak.max(h.get(v.muscle.force));
        }
        let impulse = h.get(v.muscle.impulse);
        assert!(
            (impulse - 0.4275 * gain).abs() < 1e-9,
            "model {model}: {impulse}"
        );
        assert!(
            (peak - 5.7 * gain).abs() < 1e-9,
            "model {model}: peak {peak}"
        );
        assert!((h.get(v.torque) - 0.0).abs() < 1e-12);
        assert_eq!(h.get(v.muscle.work), 0.0, "no work without motion");
        // The summary window: the muscle force A gain above 1 % of Po (0.057 N), for
        // the steps t_k = k 0.1 ms at which the force is held.
        let active: Vec<f64> = (0..2000)
            .map(|k| k as f64 * 1e-4)
            .filter(|&t| a3.value(t) * gain > 0.057)
            .collect();
        let (t0, t1) = (active[0], active[active.len() - 1] + 1e-4);
        assert!(
            (h.get(v.swim.start_time) - t0).abs() < 1e-9,
            "model {model}"
        );
        assert!((h.get(v.swim.end_time) - t1).abs() < 1e-9, "model {model}");
        assert_eq!(h.get_integer(v.swim.active_steps) as usize, active.len());
        // FL1(1.072) = 0.904 narrows the window: 0.0151-0.1550 s instead of 0.0148-0.1553 s.
        let expected = if gain < 1.0 {
            (0.0151, 0.1550)
        } else {
            (0.0148, 0.1553)
        };
        assert!(
            (t0 - expected.0).abs() < 1e-9 && (t1 - expected.1).abs() < 1e-9,
            "{t0} {t1}"
        );
        let inside = a3.integral(t0, t1);
        assert!((h.get(v.swim.muscle_impulse) - inside * gain).abs() < 1e-6);
    }
}

#[test]
fn the_active_period_follows_the_force_not_the_activation() {
    // Full activation with the foot on the 180 deg stop: the muscle is at
    // 1.072 - 0.2625 (3 pi/4) = 0.454 Lo, FL1 below 0.001, the force under 1 % of Po:
    // no step counts. Lowering the threshold's reference force counts them.
    let (mut h, v) = fmu(0);
    h.set(v.activation, 5.7);
    h.set(v.theta, 180.0 * DEG);
    for _ in 0..10 {
        h.step(1e-4);
    }
    let f = h.get(v.muscle.force);
    assert!(
        f > 0.0 && f < 0.057 && h.get(v.muscle.fl) < 1e-3,
        "force {f}"
    );
    assert_eq!(h.get_integer(v.swim.active_steps), 0);
    let (mut g, gv) = fmu_with(0, &[("swim.Po", 0.5 * f / 0.01)]);
    g.set(gv.activation, 5.7);
    g.set(gv.theta, 180.0 * DEG);
    assert!((g.get(gv.swim.threshold) - 0.01).abs() < 1e-15);
    for _ in 0..10 {
        g.step(1e-4);
    }
    assert_eq!(g.get_integer(gv.swim.active_steps), 10);
}

#[test]
fn the_muscle_follows_the_foot_through_the_moment_arm() {
    let (mut h, v) = fmu(0);
    h.set(v.activation, 2.0);
    h.set(v.theta, 45.0 * DEG + 0.5);
    h.set(v.rate, 20.0);
    let (l, vs) = (h.get(v.muscle.length), h.get(v.muscle.shortening_velocity));
    assert!((l - (1.072 - 0.5 * 0.2625)).abs() < 1e-12);
    assert!((vs - 5.25).abs() < 1e-12);
    let (fl, fv) = (h.get(v.muscle.fl), h.get(v.muscle.fv));
    assert!((h.get(v.muscle.force) - 2.0 * fl * fv).abs() < 1e-12);
    assert!((h.get(v.muscle.fl_over_fv) - fl / fv).abs() < 1e-12);
    assert!((h.get(v.torque) - 5.25e-3 * 2.0 * fl * fv).abs() < 1e-15);
    h.step(1e-3);
    let power = 2.0 * fl * fv * 5.25e-3 * 20.0;
    assert!((h.get(v.muscle.power) - power).abs() < 1e-12);
    assert!((h.get(v.muscle.work) - power * 1e-3).abs() < 1e-15);
    assert!((h.get(v.muscle.work_per_kg) - power * 1e-3 / 6.042e-4).abs() < 1e-9);
}

#[test]
fn two_feet_push_the_body_to_its_terminal_velocity() {
    // Foot across the body axis, 0.05 N normal force per foot: thrust 0.1 N, the body
    // follows v = vt tanh(t T/(m' vt)), vt = sqrt(T/K), K = 0.5 rho Cd A = 0.028 kg/m.
    let (mut h, v) = fmu(0);
    h.set(v.theta, 90.0 * DEG);
    h.set(v.normal_force, 0.05);
    for _ in 0..500 {
        h.step(1e-3);
    }
    let (t, k, m): (f64, f64, f64) = (0.1, 0.028, 0.036);
    let vt: f64 = (t / k).sqrt();
    let exact = vt * (0.5 * t / (m * vt)).tanh();
    assert!(
        (h.get(v.velocity) - exact).abs() < 1e-9,
        "{} vs {exact}",
        h.get(v.velocity)
    );
    assert!((h.get(v.body.thrust) - 0.1).abs() < 1e-15);
    assert!((h.get(v.body.thrust_impulse) - 0.05).abs() < 1e-12);
    let ke = h.get(v.body.kinetic_energy);
    assert!((h.get(v.body.com_work) - ke - h.get(v.body.drag_work)).abs() < 1e-12);
}

#[test]
fn a_bad_muscle_model_is_refused_by_its_bounds() {
    let mut h = Harness::<Frog>::new("frog");
    let v = h.vars();
    h.instance.setup_experiment(None, 0.0, None);
    h.instance.enter_initialization_mode();
    assert!(
        h.instance
            .set_integer(&[v.muscle.model.value_reference()], &[4])
            >= Status::Error
    );
}

fn snapshot(h: &mut Harness<Frog>) -> Vec<u64> {
    let vrs: Vec<u32> = h
        .instance
        .table()
        .variables()
        .iter()
        .filter(|x| x.base_type == fmu_kit::variables::BaseType::Real)
        .map(|x| x.value_reference)
        .collect();
    let mut out = vec![0.0; vrs.len()];
    assert_eq!(h.instance.get_real(&vrs, &mut out), Status::Ok);
    out.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn rollback_repeats_a_step_bit_for_bit() {
    let (mut h, v) = fmu(0);
    h.set(v.activation, 3.0);
    h.set(v.rate, 10.0);
    h.set(v.normal_force, 0.1);
    h.set(v.theta, 1.2);
    for _ in 0..30 {
        h.step(1.37e-4);
    }
    let state = h.instance.get_fmu_state().unwrap();
    let bytes = h
        .instance
        .serialize_fmu_state("fmi2SerializeFMUstate", &state)
        .unwrap();
    let run = |h: &mut Harness<Frog>| {
        h.set(v.activation, 4.0);
        h.set(v.theta, 1.3);
        h.step(1.37e-4);
        h.step(2.9e-4);
        snapshot(h)
    };
    let first = run(&mut h);
    assert_eq!(h.instance.set_fmu_state(&state), Status::Ok);
    assert_eq!(run(&mut h), first, "rollback through fmi2SetFMUstate");
    let restored = h.instance.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(h.instance.set_fmu_state(&restored), Status::Ok);
    assert_eq!(run(&mut h), first, "rollback through a serialized state");
    assert_eq!(h.get_integer(v.swim.active_steps), 32);
}
