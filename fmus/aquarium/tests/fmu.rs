//! The aquarium FMU through the kit's instance: the rotating-plate closed form, zero
//! drive, the thrust/drag sign, the energy balance of a muscle-driven swim, the foot's
//! rotary damping (closed forms and energy), tables, FMU-state round trips.

use aquarium::planform::{PRESET_AREA, Preset};
use aquarium::{Aquarium, Vars};
use fmu_kit::Status;
use fmu_kit::testing::Harness;
use muscle::{CosinePulse, Hill, Otten};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn fmu(preset: i32, parameters: &[(&str, f64)]) -> (Harness<Aquarium>, Vars) {
    let mut h = Harness::<Aquarium>::new("water");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        h.instance
            .set_integer(&[v.preset.value_reference()], &[preset]),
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

/// `integral c r^k dr` of a preset trapezoid, from its closed form (c = h (1 + 2r/L),
/// h = A/(2L)): not from the crate's quadrature.
fn trapezoid_moment(ar: f64, k: i32) -> f64 {
    let l = (ar * PRESET_AREA).sqrt();
    let h = PRESET_AREA / (2.0 * l);
    let k = k as f64;
    h * (l.powf(k + 1.0) / (k + 1.0) + 2.0 * l.powf(k + 1.0) / (k + 2.0))
}

#[test]
fn a_foot_turned_at_a_prescribed_rate_in_still_water_gives_the_closed_form() {
    // The rate is prescribed: the foot starts at w and is driven by the torque that
    // holds it there, 0.5 rho Cn w^2 S3 (the quasi-steady moment's closed form), so it
    // turns at w with no acceleration (no added-mass force) and its normal force is
    // F = 0.5 rho Cn w^2 S2: proportional to w^2 and to the planform's second moment.
    let (rho, cn) = (1000.0, 1.2);
    for p in Preset::ALL {
        let (s2, s3) = (
            trapezoid_moment(p.aspect_ratio(), 2),
            trapezoid_moment(p.aspect_ratio(), 3),
        );
        let mut per_w2 = Vec::new();
        for w in [5.0, 10.0, 20.0, 40.0, 80.0] {
            let (mut h, v) = fmu(
                p as i32,
                &[("stop.max_angle", 1e6), ("foot.initial_rate", w)],
            );
            h.set(v.torque, 0.5 * rho * cn * w * w * s3);
            for _ in 0..100 {
                h.step(1e-4);
            }
            let rate = h.get(v.rate);
            assert!(
                (rate - w).abs() < 1e-10 * w,
                "{}: rate {rate} drifted from {w}",
                p.name()
            );
            let (f, f_closed) = (h.get(v.normal_force), 0.5 * rho * cn * w * w * s2);
            assert!(
                (f - f_closed).abs() < 1e-9 * f_closed,
                "{} w {w}: F {f} vs {f_closed}",
                p.name()
            );
            assert!((h.get(v.theta) - (45.0 * DEG + w * 0.01)).abs() < 1e-9);
            per_w2.push(f / (w * w));
        }
        // F/w^2 is the same at every rate: F proportional to w^2.
        for k in &per_w2 {
            assert!(
                (k - 0.5 * rho * cn * s2).abs() < 1e-9 * k,
                "{}: {per_w2:?}",
                p.name()
            );
        }
        eprintln!(
            "{}: F/w^2 = {:.4e} N s^2 at 5-80 rad/s (0.5 rho Cn S2 = {:.4e})",
            p.name(),
            per_w2[0],
            0.5 * rho * cn * s2
        );
    }
}

#[test]
fn a_constant_torque_in_still_water_gives_the_closed_form_terminal_rate() {
    // Constant torque, no flow, no stop in reach: the foot settles at the rate where
    // the quasi-steady moment carries the torque, w^2 = torque/(0.5 rho Cn S3), and
    // its normal force is then F = 0.5 rho Cn w^2 S2 (S_k = integral c r^k dr).
    let (rho, cn, torque) = (1000.0, 1.2, 0.01);
    for p in Preset::ALL {
        let (s2, s3) = (
            trapezoid_moment(p.aspect_ratio(), 2),
            trapezoid_moment(p.aspect_ratio(), 3),
        );
        let (mut h, v) = fmu(p as i32, &[("stop.max_angle", 1e6)]);
        h.set(v.torque, torque);
        for _ in 0..600 {
            h.step(1e-3);
        }
        let w = h.get(v.rate);
        let w_closed = (torque / (0.5 * rho * cn * s3)).sqrt();
        assert!(
            (w - w_closed).abs() < 1e-8 * w_closed,
            "{}: rate {w} vs {w_closed}",
            p.name()
        );
        let f_closed = 0.5 * rho * cn * w * w * s2;
        let f = h.get(v.normal_force);
        assert!(
            (f - f_closed).abs() < 1e-9 * f_closed,
            "{}: F {f} vs {f_closed}",
            p.name()
        );
        assert!((h.get(v.moment) - torque).abs() < 1e-9 * torque);
        eprintln!(
            "{}: w = {w:.3} rad/s, F_normal = {f:.5} N (closed form {f_closed:.5} N)",
            p.name()
        );
    }
}

#[test]
fn a_damped_foot_out_of_the_water_spins_up_as_the_closed_form() {
    // Water switched off (density 0 and Cn 0: no hydrodynamic moment, no added
    // inertia), the stop out of reach, a constant torque T on the plate's inertia I
    // with the rotary damping b: I dw/dt = T - b w from rest, so
    //   w(t)     = T/b (1 - exp(-t/tau)),                   tau = I/b
    //   theta(t) = theta0 + T/b (t - tau (1 - exp(-t/tau)))
    //   W_b(t)   = integral b w^2 dt
    //            = T^2/b (t - 2 tau (1 - exp(-t/tau)) + tau/2 (1 - exp(-2t/tau)))
    // and the torque's work is T (theta - theta0).
    let (i, torque) = (1e-6, 0.01);
    for b in [1e-4, 3e-4, 1e-3] {
        let (mut h, v) = fmu(
            1,
            &[
                ("water.density", 0.0),
                ("water.Cn", 0.0),
                ("stop.max_angle", 1e6),
                ("foot.inertia", i),
                ("foot.damping", b),
            ],
        );
        assert_eq!(h.get(v.added_inertia), 0.0);
        h.set(v.torque, torque);
        let (tau, theta0, dt) = (i / b, 45.0 * DEG, 1e-4);
        let (mut worst, mut worst_residual): (f64, f64) = (0.0, 0.0);
        for k in 1..=1000 {
            h.step(dt);
            let t = k as f64 * dt;
            let e = (-t / tau).exp();
            let w = torque / b * (1.0 - e);
            let theta = theta0 + torque / b * (t - tau * (1.0 - e));
            let w_b = torque * torque / b * (t - 2.0 * tau * (1.0 - e) + 0.5 * tau * (1.0 - e * e));
            // Each error against its quantity's scale at the terminal rate T/b: the
            // rate itself, the angle and the work turned through by time t.
            let (rate_scale, work_scale) = (torque / b, torque * torque / b * t);
            let errs = [
                (h.get(v.rate) - w).abs() / rate_scale,
                (h.get(v.theta) - theta).abs() / (rate_scale * t),
                (h.get(v.damping_work) - w_b).abs() / work_scale,
                (h.get(v.torque_work) - torque * (theta - theta0)).abs() / work_scale,
            ];
            for (what, err) in ["rate", "theta", "damping work", "torque work"]
                .iter()
                .zip(errs)
            {
                assert!(err < 1e-9, "b {b}, t {t}: {what} off by {err:e}");
                worst = worst.max(err);
            }
            assert_eq!(h.get(v.moment), 0.0, "no water");
            let residual = h.get(v.energy_residual) / work_scale;
            assert!(residual.abs() < 1e-9, "b {b}, t {t}: residual {residual:e}");
            worst_residual = worst_residual.max(residual.abs());
        }
        // At 0.1 s (10-100 time constants) the rate is at T/b: the damping carries the
        // whole torque.
        assert!((h.get(v.rate) - torque / b).abs() < 1e-4 * torque / b);
        eprintln!(
            "b {b:e}: tau {:.2} ms, w(0.1 s) {:.3} rad/s (T/b {:.3}), worst relative error {worst:.1e}, energy residual {worst_residual:.1e} of T^2 t/b",
            1e3 * tau,
            h.get(v.rate),
            torque / b
        );
    }
}

#[test]
fn a_damped_foot_in_still_water_settles_where_damping_and_water_carry_the_torque() {
    // Constant torque, no flow, no stop in reach, damping b: the terminal rate solves
    // T = b w + k w^2 with k = 0.5 rho Cn S3, so w = (sqrt(b^2 + 4 k T) - b)/(2 k),
    // and the water's normal force is then 0.5 rho Cn w^2 S2.
    let (rho, cn, torque, b) = (1000.0, 1.2, 0.01, 3e-4);
    for p in Preset::ALL {
        let (s2, s3) = (
            trapezoid_moment(p.aspect_ratio(), 2),
            trapezoid_moment(p.aspect_ratio(), 3),
        );
        let (mut h, v) = fmu(p as i32, &[("stop.max_angle", 1e6), ("foot.damping", b)]);
        h.set(v.torque, torque);
        for _ in 0..600 {
            h.step(1e-3);
        }
        let k = 0.5 * rho * cn * s3;
        let w_closed = ((b * b + 4.0 * k * torque).sqrt() - b) / (2.0 * k);
        let w = h.get(v.rate);
        assert!(
            (w - w_closed).abs() < 1e-8 * w_closed,
            "{}: rate {w} vs {w_closed}",
            p.name()
        );
        let f_closed = 0.5 * rho * cn * w_closed * w_closed * s2;
        let f = h.get(v.normal_force);
        assert!(
            (f - f_closed).abs() < 1e-8 * f_closed,
            "{}: F {f} vs {f_closed}",
            p.name()
        );
        // The water carries what the damping leaves of the torque.
        assert!((h.get(v.moment) - (torque - b * w_closed)).abs() < 1e-9 * torque);
        eprintln!(
            "{}: damped w = {w:.3} rad/s (undamped {:.3}), F_normal = {f:.5} N",
            p.name(),
            (torque / k).sqrt()
        );
    }
}

#[test]
fn energy_balance_of_a_damped_muscle_driven_swim() {
    // The swim of energy_balance_of_a_muscle_driven_swim with the foot damped at
    // 2e-4 - 4e-4 N m s/rad (the foot then never reaches the stop) and at 5e-5 (the
    // short foot still does): torque work + stop work = dKE + water work + the
    // damping's dissipated work, to RK4's error inside the aquarium (measured 1e-14
    // of the work without the stop, 6e-6 with it), and the muscle's own account
    // matches within 1 % across the exchange (measured 0.02-0.10 %).
    let mut stopped = 0;
    for (preset, vb, b) in [
        (1, 0.0, 3e-4),
        (1, 0.3, 2e-4),
        (3, 0.3, 4e-4),
        (0, 0.0, 4e-4),
        (0, 0.0, 5e-5),
    ] {
        let (mut h, v, muscle_work) = muscle_driven_swim_with(preset, vb, &[("foot.damping", b)]);
        let (w_in, w_water, w_stop, w_damp, ke) = (
            h.get(v.torque_work),
            h.get(v.water_work),
            h.get(v.stop_work),
            h.get(v.damping_work),
            h.get(v.kinetic_energy),
        );
        let residual = w_in + w_stop - ke - w_water - w_damp;
        assert!(
            residual.abs() < 5e-5 * w_in,
            "preset {preset} b {b}: {w_in} {w_stop} {ke} {w_water} {w_damp}"
        );
        assert!((h.get(v.energy_residual) - residual).abs() < 1e-15);
        // The damping takes a large share: it is what loads the muscle.
        assert!(
            w_damp > 0.2 * w_in && w_damp < w_in,
            "preset {preset} b {b}: damping {w_damp} of {w_in} J"
        );
        let rel = (muscle_work - (ke + w_water + w_damp - w_stop)).abs() / muscle_work;
        assert!(rel < 0.01, "preset {preset} vb {vb} b {b}: {rel}");
        if w_stop < 0.0 {
            stopped += 1;
        } else {
            assert_eq!(w_stop, 0.0);
        }
        eprintln!(
            "damped {b:e}, preset {preset}, Vb {vb}: muscle {muscle_work:.6} J = water {w_water:.6} + damping {w_damp:.6} + KE {ke:.2e} - stop {w_stop:.2e} J ({:.2} %), residual {:.1e} of the work",
            100.0 * rel,
            residual / w_in
        );
    }
    assert_eq!(stopped, 1, "the stop acts in the lightly damped swim only");
}

#[test]
fn zero_damping_is_the_undamped_foot_bit_for_bit() {
    // The default (0) leaves today's foot unchanged: an explicit 0 gives the same
    // run to the bit, and the damping's work stays exactly 0.
    let (mut a, va, _) = muscle_driven_swim(1, 0.3);
    let (mut b, vb, _) = muscle_driven_swim_with(1, 0.3, &[("foot.damping", 0.0)]);
    assert_eq!(snapshot(&mut a), snapshot(&mut b));
    assert_eq!(a.get(va.damping_work), 0.0);
    assert_eq!(b.get(vb.damping_work), 0.0);
}

#[test]
fn zero_drive_nothing_moves() {
    let (mut h, v) = fmu(1, &[]);
    for _ in 0..1000 {
        h.step(1e-4);
    }
    assert_eq!(h.get(v.theta), 45.0 * DEG);
    for x in [
        v.rate,
        v.normal_force,
        v.moment,
        v.acceleration,
        v.torque_work,
        v.water_work,
        v.kinetic_energy,
    ] {
        assert_eq!(h.get(x), 0.0);
    }
}

/// `integral c r^k u_n |u_n| dr` (k = 0: the normal force's, k = 1: the moment's
/// quasi-steady integrand over 0.5 rho Cn) of a preset at 90 deg, by a fine midpoint
/// sum with the trapezoid's chord written out: not from the crate's quadrature.
fn integral_u_n_squared(ar: f64, w: f64, vb: f64, k: i32) -> f64 {
    let n = 100_000;
    let l = (ar * PRESET_AREA).sqrt();
    let h = PRESET_AREA / (2.0 * l);
    let dr = l / n as f64;
    (0..n)
        .map(|i| {
            let r = (i as f64 + 0.5) * dr;
            let u = r * w - vb;
            h * (1.0 + 2.0 * r / l) * r.powi(k) * u * u.abs() * dr
        })
        .sum()
}

/// The toe speed (in Vb) where `integral c r^k u_n |u_n| dr` changes sign, by bisection.
fn toe_speed_at_zero(ar: f64, vb: f64, k: i32) -> f64 {
    let l = (ar * PRESET_AREA).sqrt();
    let (mut lo, mut hi) = (1.0, 4.0);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if integral_u_n_squared(ar, mid * vb / l, vb, k) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn thrust_while_the_foot_outruns_the_oncoming_flow_drag_when_it_cannot() {
    // Foot across the flow (90 deg), body at 0.3 m/s, the rate prescribed (the torque
    // is set to the quasi-steady moment, so there is no acceleration and no
    // added-mass force): F_normal and this foot's thrust F_normal sin(theta) are the
    // quasi-steady force. Until the toe keeps pace with the flow (L w = Vb) every
    // element is slower than the flow: drag. The force grows with the rate and turns
    // into thrust where integral c r u_n |u_n| dr = 0: at toe speed 1.77 Vb, later than
    // the moment (1.47 Vb), which weights the fast outer elements by r.
    let vb = 0.3;
    let (force_zero, moment_zero) = (toe_speed_at_zero(1.4, vb, 0), toe_speed_at_zero(1.4, vb, 1));
    assert!(
        (force_zero - 1.772).abs() < 1e-3 && (moment_zero - 1.465).abs() < 1e-3,
        "{force_zero} {moment_zero}"
    );
    let mut previous = f64::NEG_INFINITY;
    let (mut thrust_from, mut moment_from) = (None, None);
    for k in 0..=300 {
        let ratio = k as f64 * 0.01;
        let (mut g, v) = fmu(1, &[("foot.initial_angle", 90.0 * DEG)]);
        let l = g.get(v.length);
        let w = ratio * vb / l;
        let (mut g, v) = fmu(
            1,
            &[("foot.initial_angle", 90.0 * DEG), ("foot.initial_rate", w)],
        );
        g.set(v.body_velocity, vb);
        let qs = g.get(v.quasi_steady_moment);
        g.set(v.torque, qs);
        assert!(g.get(v.acceleration).abs() < 1e-9, "the rate is held");
        let (f, thrust, toe) = (
            g.get(v.normal_force),
            g.get(v.thrust_share),
            g.get(v.toe_normal_velocity),
        );
        assert!((toe - (l * w - vb)).abs() < 1e-12);
        assert!((thrust - f).abs() < 1e-15, "sin 90 deg = 1");
        assert!(
            (g.get(v.quasi_steady_force) - f).abs() < 1e-12,
            "no added-mass force at a held rate"
        );
        let independent = 0.5 * 1000.0 * 1.2 * integral_u_n_squared(1.4, w, vb, 0);
        assert!(
            (f - independent).abs() < 1e-6 * independent.abs().max(1e-3),
            "toe {ratio} Vb: F {f} vs {independent}"
        );
        if toe <= 0.0 {
            assert!(
                thrust < 0.0 && qs < 0.0,
                "toe {ratio} Vb, slower than the flow, yet thrust {thrust}, moment {qs}"
            );
        }
        assert!(thrust > previous, "the force grows with the rate");
        previous = thrust;
        if thrust_from.is_none() && thrust > 0.0 {
            thrust_from = Some(ratio);
        }
        if moment_from.is_none() && qs > 0.0 {
            moment_from = Some(ratio);
        }
    }
    let (thrust_from, moment_from) = (
        thrust_from.expect("thrust at high rates"),
        moment_from.unwrap(),
    );
    assert!(
        thrust_from >= force_zero && thrust_from - force_zero < 0.01,
        "thrust from toe speed {thrust_from} Vb"
    );
    assert!(
        moment_from >= moment_zero && moment_from - moment_zero < 0.01,
        "moment > 0 from {moment_from} Vb"
    );
    eprintln!(
        "thrust from toe speed {thrust_from:.2} Vb (zero of the force integral {force_zero:.3}), moment > 0 from {moment_from:.2} Vb ({moment_zero:.3})"
    );
}

/// The swim loop of fmus/frog/README.md, fmus/aquarium/README.md with the frog's muscle written out from the muscle
/// crate (the frog FMU crate cannot be linked here: each FMU crate exports the fmi2
/// symbols) and the body at a constant velocity, exchanged every 0.1 ms.
fn muscle_driven_swim(preset: i32, vb: f64) -> (Harness<Aquarium>, Vars, f64) {
    muscle_driven_swim_with(preset, vb, &[])
}

fn muscle_driven_swim_with(
    preset: i32,
    vb: f64,
    parameters: &[(&str, f64)],
) -> (Harness<Aquarium>, Vars, f64) {
    let (mut h, v) = fmu(preset, parameters);
    let (fv, fl, a3) = (
        Hill::plantaris(),
        Otten::default(),
        CosinePulse {
            t_on: 0.01,
            ..CosinePulse::default()
        },
    );
    let (r, lo, dt) = (5.25e-3, 0.02, 1e-4);
    h.set(v.body_velocity, vb);
    let mut muscle_work = 0.0;
    for k in 0..2500 {
        let t = k as f64 * dt;
        let (theta, rate) = (h.get(v.theta), h.get(v.rate));
        let l = 1.072 - r * (theta - 45.0 * DEG) / lo;
        let force = a3.value(t) * fv.gain(r * rate / lo) * fl.gain(l);
        h.set(v.torque, r * force);
        h.step(dt);
        // The frog's account: power from the rate it was sent, held over the step.
        muscle_work += r * force * rate * dt;
    }
    (h, v, muscle_work)
}

#[test]
fn energy_balance_of_a_muscle_driven_swim() {
    for (preset, vb) in [(1, 0.0), (1, 0.3), (3, 0.3)] {
        let (mut h, v, muscle_work) = muscle_driven_swim(preset, vb);
        let (w_in, w_water, w_stop, ke) = (
            h.get(v.torque_work),
            h.get(v.water_work),
            h.get(v.stop_work),
            h.get(v.kinetic_energy),
        );
        // Inside the aquarium: torque work + stop work = kinetic energy + water work,
        // to the RK4 error, which the stop's impact dominates (RK4 is first order
        // across the stop's kinks: measured 8e-6 of the work when the stop is hit).
        let residual = w_in + w_stop - ke - w_water;
        assert!(
            residual.abs() < 5e-5 * w_in,
            "{w_in} {w_stop} {ke} {w_water}"
        );
        assert!((h.get(v.energy_residual) - residual).abs() < 1e-15);
        eprintln!("residual {:.1e} of the work", residual / w_in);
        // Across the 0.1 ms exchange: the muscle's work (computed from the rate it saw)
        // matches the work the foot received within 1 % (measured 0.07-0.13 %).
        let rel = (muscle_work - w_in).abs() / w_in;
        assert!(
            rel < 0.01,
            "preset {preset}, vb {vb}: muscle {muscle_work} J vs torque {w_in} J"
        );
        // The balance the protocol asks for: muscle work = dKE (added mass included) + water
        // work - stop work, within the same 1 %.
        let rel = (muscle_work - (ke + w_water - w_stop)).abs() / muscle_work;
        assert!(rel < 0.01, "preset {preset} vb {vb}: {rel}");
        eprintln!(
            "preset {preset}, Vb {vb}: muscle {muscle_work:.6} J, torque {w_in:.6} J, water {w_water:.6} J, KE {ke:.2e} J, stop {w_stop:.2e} J ({:.2} %)",
            100.0 * rel
        );
    }
}

#[test]
fn energy_balance_of_a_swim_that_never_reaches_the_stop() {
    // The balance as the protocol states it, with no stop term: the stop moved out of
    // reach (1e6 rad), so the foot sweeps past 180 deg (the muscle's FL1 ends the
    // force near there) and the water alone brakes it. Muscle work = dKE of the foot
    // with its added mass + work done on the water by the hydrodynamic moment, within
    // 0.5 % (measured 0.07-0.13 %: the 0.1 ms exchange; inside the aquarium the
    // residual is at RK4's 1e-10 of the work without the stop's kinks).
    for (preset, vb) in [(0, 0.0), (1, 0.0), (1, 0.3), (2, 0.3), (3, 0.3)] {
        let (mut h, v, muscle_work) =
            muscle_driven_swim_with(preset, vb, &[("stop.max_angle", 1e6)]);
        assert_eq!(h.get(v.stop_work), 0.0, "the stop never acts");
        let (ke, w_water) = (h.get(v.kinetic_energy), h.get(v.water_work));
        let rel = (muscle_work - (ke + w_water)).abs() / muscle_work;
        assert!(
            rel < 5e-3,
            "preset {preset} vb {vb}: muscle {muscle_work} J vs dKE + water {} J",
            ke + w_water
        );
        let w_in = h.get(v.torque_work);
        assert!(
            (w_in - ke - w_water).abs() < 1e-8 * w_in,
            "inside the aquarium: {}",
            h.get(v.energy_residual)
        );
        eprintln!(
            "no stop, preset {preset}, Vb {vb}: theta end {:.1} deg, muscle {muscle_work:.6} J = KE {ke:.2e} + water {w_water:.6} J ({:.3} %)",
            h.get(v.theta) / DEG,
            100.0 * rel
        );
    }
}

#[test]
fn the_stop_takes_this_share_of_the_muscle_work() {
    // With the stop at 180 deg (the rig's), its work is what the muscle's work minus
    // dKE and the water's work leaves: the stop's share per foot, still water and
    // Vb = 0.3 m/s (reported in the README).
    for preset in 0..4 {
        for vb in [0.0, 0.3] {
            let (mut h, v, muscle_work) = muscle_driven_swim(preset, vb);
            let share = -h.get(v.stop_work) / muscle_work;
            assert!((0.0..0.8).contains(&share), "preset {preset}: {share}");
            eprintln!(
                "stop share, preset {preset}, Vb {vb}: {:.1} % of {muscle_work:.6} J",
                100.0 * share
            );
        }
    }
}

#[test]
fn a_table_with_a_preset_is_ignored_with_a_warning() {
    let mut h = Harness::<Aquarium>::new("table");
    let v = h.vars();
    h.instance.setup_experiment(None, 0.0, None);
    h.instance.enter_initialization_mode();
    h.instance
        .set_string(&[v.table.value_reference()], &[Some("0 0.02; 0.02 0.02")]);
    assert_eq!(h.instance.exit_initialization_mode(), Status::Warning);
    assert!(
        h.problems()
            .iter()
            .any(|m| m.contains("foot.table is set but ignored")),
        "{:?}",
        h.problems()
    );
    assert!(
        (h.get(v.aspect_ratio) - 1.4).abs() < 1e-12,
        "the preset's foot"
    );
    let (_, _) = fmu(1, &[]);
    let mut quiet = Harness::<Aquarium>::new("preset");
    quiet.instance.setup_experiment(None, 0.0, None);
    quiet.instance.enter_initialization_mode();
    assert_eq!(
        quiet.instance.exit_initialization_mode(),
        Status::Ok,
        "no warning with the default table"
    );
}

#[test]
fn a_table_equal_to_a_preset_is_that_preset() {
    let p = Preset::Ar29.planform();
    let text = p
        .points()
        .iter()
        .map(|(r, c)| format!("{r:.17e} {c:.17e}"))
        .collect::<Vec<_>>()
        .join("; ");
    let (mut a, va) = fmu(2, &[]);
    let mut b = Harness::<Aquarium>::new("table");
    let vb = b.vars();
    b.instance.setup_experiment(None, 0.0, None);
    b.instance.enter_initialization_mode();
    b.instance
        .set_integer(&[vb.preset.value_reference()], &[aquarium::PRESET_TABLE]);
    assert_eq!(
        b.instance
            .set_string(&[vb.table.value_reference()], &[Some(text.as_str())]),
        Status::Ok
    );
    assert_eq!(b.instance.exit_initialization_mode(), Status::Ok);
    for h in [&mut a, &mut b] {
        let v = h.vars();
        h.set(v.torque, 0.02);
        h.set(v.body_velocity, 0.2);
        for _ in 0..200 {
            h.step(1e-4);
        }
    }
    assert!((a.get(va.theta) - b.get(vb.theta)).abs() < 1e-12);
    assert!((a.get(va.normal_force) - b.get(vb.normal_force)).abs() < 1e-12);
    assert!((b.get(vb.aspect_ratio) - 2.9).abs() < 1e-12);
}

#[test]
fn a_bad_table_fails_initialization_with_the_reason() {
    let mut h = Harness::<Aquarium>::new("table");
    let v = h.vars();
    h.instance.setup_experiment(None, 0.0, None);
    h.instance.enter_initialization_mode();
    h.instance
        .set_integer(&[v.preset.value_reference()], &[aquarium::PRESET_TABLE]);
    h.instance
        .set_string(&[v.table.value_reference()], &[Some("0 0.01; 0.02")]);
    assert!(h.instance.exit_initialization_mode() >= Status::Error);
    assert!(
        h.problems()
            .iter()
            .any(|m| m.contains("foot.table") && m.contains("two numbers")),
        "{:?}",
        h.problems()
    );
}

fn snapshot(h: &mut Harness<Aquarium>) -> Vec<u64> {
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
    let (mut h, v) = fmu(1, &[]);
    h.set(v.torque, 0.02);
    h.set(v.body_velocity, 0.1);
    for _ in 0..50 {
        h.step(1.37e-4);
    }
    let state = h.instance.get_fmu_state().unwrap();
    let bytes = h
        .instance
        .serialize_fmu_state("fmi2SerializeFMUstate", &state)
        .unwrap();
    let run = |h: &mut Harness<Aquarium>| {
        h.set(v.torque, 0.015);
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
}
