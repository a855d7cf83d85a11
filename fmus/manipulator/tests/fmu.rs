//! The FMU through the kit's instance: the start at rest on the target inputs,
//! the tracking statistics during contact, rollback, the clamp flag and its warning,
//! parameter errors.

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
        let var = h
            .instance
            .table()
            .by_name(name)
            .unwrap_or_else(|| panic!("no {name}"));
        let (vr, integer) = (var.value_reference, var.base_type == BaseType::Integer);
        let status = if integer {
            h.instance.set_integer(&[vr], &[x as i32])
        } else {
            h.instance.set_real(&[vr], &[x])
        };
        assert_eq!(status, Status::Ok, "{name}");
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

fn boolean(h: &mut Harness<Manipulator>, v: fmu_kit::Boolean) -> bool {
    let mut b = [0];
    assert_eq!(
        h.instance.get_boolean(&[v.value_reference()], &mut b),
        Status::Ok
    );
    b[0] != 0
}

/// An importer sets the target inputs during initialization mode (the cosim master
/// from the jumper's initial tip pose): the arm starts at rest there.
#[test]
fn starts_at_rest_on_the_target_inputs_at_initialization() {
    let (wx, wz, wp) = (0.02, -0.01, 0.3);
    let (mut h, v, status) = fmu(&[("target.x", wx), ("target.z", wz), ("target.pitch", wp)]);
    assert_eq!(status, Status::Ok, "{:?}", h.problems());
    let (x0, z0, p0) = (h.get(v.ee.a), h.get(v.ee.b), h.get(v.ee.c));
    println!(
        "start: tip ({x0:.12}, {z0:.12}) m, pitch {p0:.12} rad for the target ({wx}, {wz}), {wp}"
    );
    // The plant starts exactly at the IK solution: FK(IK) to rounding.
    assert!((x0 - wx).abs() < 1e-12 && (z0 - wz).abs() < 1e-12 && (p0 - wp).abs() < 1e-12);
    for r in [v.ee_rate.a, v.ee_rate.b, v.ee_rate.c] {
        assert_eq!(h.get(r), 0.0);
    }
    for j in &v.joints {
        assert_eq!(h.get(j.rate), 0.0);
        // The encoders read it to within half a count.
        assert!((h.get(j.measured_angle) - h.get(j.angle)).abs() <= 0.5 * 1.54e-3);
    }
    assert!(h.get(v.position_error) < 1e-12);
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
    // Unloaded: the zeroed sensor reads nothing, and there was no contact.
    for w in [v.wrench.a, v.wrench.b] {
        assert!(h.get(w).abs() < 0.05);
    }
    assert!(!boolean(&mut h, v.in_contact));
    for x in [
        v.contact_time,
        v.peak_position_error,
        v.rms_position_error,
        v.peak_angle_error,
        v.rms_angle_error,
    ] {
        assert_eq!(h.get(x), 0.0);
    }
    // Without target inputs the arm starts at the interface origin, foot hanging.
    let (mut h, v, status) = fmu(&[]);
    assert_eq!(status, Status::Ok);
    assert!(h.get(v.ee.a).abs() < 1e-12 && h.get(v.ee.b).abs() < 1e-12);
    assert!(h.get(v.ee.c).abs() < 1e-12);
}

/// An unreachable target at initialization: the arm starts at the nearest reachable
/// pose, with a warning.
#[test]
fn an_unreachable_start_target_is_clamped_with_a_warning() {
    let (mut h, v, status) = fmu(&[("target.x", 0.5)]);
    assert_eq!(status, Status::Warning, "{:?}", h.problems());
    assert!(boolean(&mut h, v.workspace_clamped));
    assert!(h.get(v.ee.a) < 0.5 && h.get(v.ee.a).is_finite());
    assert!(h.problems().iter().any(|m| m.contains("at initialization")));
}

/// The scripted contact episode: contact on at 5 ms (fz 8 N, fx -2 N), a 3 mm target
/// step down at 15 ms and a 0.1 rad pitch step at 20 ms, contact off at 35 ms, end at
/// 45 ms. Returns the FMU's statistics and the per-tick values, with steps of `h`.
struct Episode {
    contact_time: f64,
    peak_position: f64,
    rms_position: f64,
    peak_angle: f64,
    rms_angle: f64,
    in_contact: bool,
    /// Per tick (h = T only): (in contact from ft.filtered, position error, angle error).
    ticks: Vec<(bool, f64, f64)>,
}

fn episode(h_step: f64) -> Episode {
    const T: f64 = 1e-4;
    let (mut h, v, status) = fmu(&[]);
    assert_eq!(status, Status::Ok);
    let inputs = |t: f64| {
        let on = (0.005 - 1e-12..0.035 - 1e-12).contains(&t);
        let z = if t >= 0.015 - 1e-12 { -0.003 } else { 0.0 };
        let p = if t >= 0.020 - 1e-12 { 0.1 } else { 0.0 };
        (z, p, if on { (-2.0, 8.0) } else { (0.0, 0.0) })
    };
    let per_tick = (h_step - T).abs() < 1e-15;
    let sample = |h: &mut Harness<Manipulator>, target: (f64, f64)| {
        let f = h.get(v.ft_filtered.a).hypot(h.get(v.ft_filtered.b));
        let (ex, ez, ep) = (h.get(v.ee.a), h.get(v.ee.b), h.get(v.ee.c));
        (
            f > 0.1,
            (0.0 - ex).hypot(target.0 - ez),
            wrap(target.1 - ep),
        )
    };
    let mut ticks = Vec::new();
    if per_tick {
        // Tick 0 ran at initialization: its sensor output and the plant there.
        ticks.push(sample(&mut h, (0.0, 0.0)));
    }
    let n = (0.045 / h_step).round() as usize;
    for k in 0..n {
        let t = k as f64 * h_step;
        let (z, p, (fx, fz)) = inputs(t);
        h.set(v.target.b, z);
        h.set(v.target.c, p);
        h.set(v.contact.a, fx);
        h.set(v.contact.b, fz);
        // The tick at t (k >= 1) runs at the start of this step, with the plant as
        // the last step left it (ee.* now) and the sensor output it leaves (after).
        let (ex, ez, ep) = (h.get(v.ee.a), h.get(v.ee.b), h.get(v.ee.c));
        h.step(h_step);
        if per_tick && k >= 1 {
            let f = h.get(v.ft_filtered.a).hypot(h.get(v.ft_filtered.b));
            let e = (0.0 - ex).hypot(z - ez);
            let a = wrap(p - ep);
            ticks.push((f > 0.1, e, a));
        }
    }
    Episode {
        contact_time: h.get(v.contact_time),
        peak_position: h.get(v.peak_position_error),
        rms_position: h.get(v.rms_position_error),
        peak_angle: h.get(v.peak_angle_error),
        rms_angle: h.get(v.rms_angle_error),
        in_contact: boolean(&mut h, v.in_contact),
        ticks,
    }
}

fn wrap(a: f64) -> f64 {
    manipulator::kinematics::wrap(a)
}

/// The statistics against an independent accumulation of the per-tick outputs (the
/// plant pose before each tick, the filtered force after it), and the same episode in
/// 25 us and 1 ms communication steps.
#[test]
fn tracking_statistics_during_contact() {
    const T: f64 = 1e-4;
    let e = episode(T);
    let contact: Vec<_> = e.ticks.iter().filter(|k| k.0).collect();
    let n = contact.len();
    let peak_position = contact.iter().map(|k| k.1).fold(0.0, f64::max);
    let peak_angle = contact.iter().map(|k| k.2.abs()).fold(0.0, f64::max);
    let rms_position = (contact.iter().map(|k| k.1 * k.1).sum::<f64>() / n as f64).sqrt();
    let rms_angle = (contact.iter().map(|k| k.2 * k.2).sum::<f64>() / n as f64).sqrt();
    println!(
        "{} ticks, {n} in contact: contact time {:.4} ms (FMU {:.4} ms); position error peak {:.4} mm (FMU {:.4}), RMS {:.4} mm (FMU {:.4}); angle error peak {:.3} mrad (FMU {:.3}), RMS {:.3} mrad (FMU {:.3})",
        e.ticks.len(),
        n as f64 * T * 1e3,
        e.contact_time * 1e3,
        peak_position * 1e3,
        e.peak_position * 1e3,
        rms_position * 1e3,
        e.rms_position * 1e3,
        peak_angle * 1e3,
        e.peak_angle * 1e3,
        rms_angle * 1e3,
        e.rms_angle * 1e3
    );
    assert_eq!(e.ticks.len(), 450);
    // Contact from the tick after the force appears (the step-invariant filter has no
    // feed-through: tick 51 at 5.1 ms) to the tick at 35.2 ms, while the filtered
    // force decays below 0.1 N (s(3T) = 1.008: the third tick after it reads -0.07 N).
    let first = e.ticks.iter().position(|k| k.0).unwrap();
    let last = e.ticks.iter().rposition(|k| k.0).unwrap();
    println!("in contact from tick {first} to tick {last}");
    assert_eq!((first, last), (51, 352));
    assert!(e.ticks[first..=last].iter().all(|k| k.0));
    assert!((e.contact_time - n as f64 * T).abs() < 1e-15);
    for (fmu, ours) in [
        (e.peak_position, peak_position),
        (e.rms_position, rms_position),
        (e.peak_angle, peak_angle),
        (e.rms_angle, rms_angle),
    ] {
        assert!(
            (fmu - ours).abs() <= 1e-12 * ours.abs().max(1e-9),
            "{fmu} vs {ours}"
        );
    }
    // The target steps happen in contact, on top of the yield under the contact (the
    // wrist's computed-torque stiffness is Kp I_ee = 20 N m/rad at its 100 Hz, and
    // fx = -2 N acts 60 mm below it): measured peaks 4.29 mm and 97.9 mrad (the
    // 0.1 rad pitch step), RMS 2.61 mm and 23.3 mrad.
    assert!(e.peak_position > 0.003 && e.peak_position < 0.006);
    assert!(e.peak_angle > 0.08 && e.peak_angle < 0.12);
    assert!(e.rms_position < e.peak_position && e.rms_angle < e.peak_angle);
    assert!(!e.in_contact);
    // The statistics come from the control ticks, not the communication steps.
    for h in [2.5e-5, 1e-3] {
        let o = episode(h);
        println!(
            "h = {h}: contact time {:.4} ms, peak {:.6} mm, RMS {:.6} mm, peak {:.6} mrad, RMS {:.6} mrad",
            o.contact_time * 1e3,
            o.peak_position * 1e3,
            o.rms_position * 1e3,
            o.peak_angle * 1e3,
            o.rms_angle * 1e3
        );
        assert_eq!(o.contact_time, e.contact_time, "h = {h}");
        // Only the plant's RK4 segmentation differs (equal substeps filling 25 us or
        // 100 us): nanometres and nanoradians (the plant's coupled Lagrangian inertia
        // makes it larger than with a diagonal one).
        for (a, b, tol) in [
            (o.peak_position, e.peak_position, 1e-8),
            (o.rms_position, e.rms_position, 1e-8),
            (o.peak_angle, e.peak_angle, 1e-8),
            (o.rms_angle, e.rms_angle, 1e-8),
        ] {
            println!("  differs by {:e}", a - b);
            assert!((a - b).abs() < tol, "h = {h}: {a} vs {b}");
        }
    }
}

/// `ft.filter_design = 1` selects the bilinear design; both read a constant contact
/// wrench to the ADC resolution.
#[test]
fn both_filter_designs_read_a_constant_wrench() {
    for design in [0.0, 1.0] {
        let (mut h, v, status) = fmu(&[("ft.filter_design", design)]);
        assert_eq!(status, Status::Ok);
        h.set(v.contact.a, 1.5);
        h.set(v.contact.b, 6.0);
        let mut peak = 0.0f64;
        for _ in 0..200 {
            h.step(1e-4);
            peak = peak.max(h.get(v.ft_filtered.a).hypot(h.get(v.ft_filtered.b)));
        }
        let settled = h.get(v.ft_filtered.a).hypot(h.get(v.ft_filtered.b));
        println!(
            "design {design}: wrench ({:.4}, {:.4}) N, force peak/settled {:.4}",
            h.get(v.wrench.a),
            h.get(v.wrench.b),
            peak / settled
        );
        assert!((h.get(v.wrench.a) - 1.5).abs() < 0.04 && (h.get(v.wrench.b) - 6.0).abs() < 0.04);
        // The force step's overshoot: the Bessel's (under 1 %) or the bilinear's.
        if design == 0.0 {
            assert!(peak / settled < 1.01);
        } else {
            assert!(peak / settled > 1.05);
        }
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
    // A filter design that does not exist is refused at the set (its range is 0..1).
    let vr = h
        .instance
        .table()
        .by_name("ft.filter_design")
        .unwrap()
        .value_reference;
    assert_eq!(h.instance.set_integer(&[vr], &[2]), Status::Error);
}
