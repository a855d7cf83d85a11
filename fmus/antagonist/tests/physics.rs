//! The hinge's physics against closed forms and the claims of fmus/antagonist/README.md and the
//! issue: a free joint when passive and unactivated in mid-range, A2 against its
//! exact solution, stiffness from a small torque against the analytic one,
//! co-activation vs differential activation, perturbation rejection with and
//! without viscosity, lambda-model braking, energy balance, step invariance.

use antagonist::control::ControlMode;
use antagonist::hinge::{Hinge, Inputs, State};
use antagonist::muscles::DEG;
use muscle::Bilinear;

/// Integrates with communication step `h` to `t_end`, `input(t)` per step.
fn run(
    hinge: &Hinge,
    x0: State,
    t_end: f64,
    h: f64,
    mut input: impl FnMut(f64) -> Inputs,
) -> Vec<(f64, State)> {
    let mut x = x0;
    let n = (t_end / h).round() as usize;
    let mut out = vec![(0.0, x)];
    for k in 0..n {
        let t = k as f64 * h;
        x = hinge.advance(&x, &input(t), t, h, 1e-4);
        out.push(((k + 1) as f64 * h, x));
    }
    out
}

fn co(u: f64) -> Inputs {
    Inputs {
        u: [u, u],
        ..Inputs::default()
    }
}

fn without_viscosity() -> Hinge {
    let mut h = Hinge::default();
    h.curves.fv = None;
    h
}

#[test]
fn passive_unactivated_mid_range_the_joint_is_free() {
    let h = Hinge::default();
    let x0 = State {
        q: -40.0 * DEG,
        qd: 0.5,
        ..State::default()
    };
    // 1.2 s at 0.5 rad/s: from -40 to -5.6 deg, inside the force-free |q| < 48 deg.
    let tr = run(&h, x0, 1.2, 1e-3, |_| Inputs::default());
    for (t, x) in &tr {
        assert!((x.q - (x0.q + 0.5 * t)).abs() < 1e-12, "t {t}: {}", x.q);
        assert_eq!(x.qd, 0.5);
        let e = h.evaluate(x, &Inputs::default(), [0.0; 2]);
        assert_eq!(e.muscle_torque, 0.0);
        assert_eq!(e.contraction[0].force + e.contraction[1].force, 0.0);
    }
    assert_eq!(h.stiffness(&tr[600].1, &Inputs::default()), 0.0);
}

#[test]
fn activation_follows_the_exact_a2_solution() {
    let h = Hinge::default();
    let a2 = h.activation;
    assert_eq!(
        a2,
        Bilinear {
            tau_act: 0.01,
            tau_deact: 0.04
        }
    );
    let tr = run(&h, State::default(), 0.3, 1e-3, |t| {
        co(if t < 0.15 { 0.7 } else { 0.0 })
    });
    for (t, x) in &tr {
        let exact = if *t <= 0.15 + 1e-12 {
            a2.exact(0.7, 0.0, *t)
        } else {
            a2.exact(0.0, a2.exact(0.7, 0.0, 0.15), t - 0.15)
        };
        assert!(
            (x.activation[0] - exact).abs() < 1e-10,
            "t {t}: {} vs {exact}",
            x.activation[0]
        );
        assert_eq!(x.activation[0], x.activation[1]);
        // Symmetric co-activation: the joint does not move at all.
        assert_eq!(x.q, 0.0);
    }
}

/// Rest angle before, and the steady deflection under, a small torque step at 1 s.
fn torque_step(h: &Hinge, u: [f64; 2], torque: f64) -> (f64, f64, f64) {
    let input = |t: f64| Inputs {
        u,
        torque: if t >= 1.0 - 1e-9 { torque } else { 0.0 },
        ..Inputs::default()
    };
    let tr = run(h, State::default(), 7.0, 1e-3, input);
    let rest = tr[1000].1;
    let end = tr.last().unwrap().1;
    assert!(end.qd.abs() < 1e-5, "settled: {}", end.qd);
    (rest.q, end.q - rest.q, h.stiffness(&rest, &input(0.0)))
}

#[test]
fn co_activation_keeps_the_equilibrium_and_raises_the_stiffness_measured_by_a_small_torque() {
    let h = Hinge::default();
    let m = h.muscles[0];
    // K = 2 r^2 F0/l0 a FL'(0.85) = 2 r^2 F0/l0 a 1.2 (both muscles, no passive part).
    let per_activation = 2.0 * m.moment_arm.powi(2) * m.f0 / m.l0 * 1.2;
    assert!((per_activation - 9.2328).abs() < 1e-3, "{per_activation}");
    let mut previous = 0.0;
    for a in [0.1, 0.3, 0.6, 1.0] {
        let (rest, deflection, analytic) = torque_step(&h, [a, a], 0.05);
        assert!(rest.abs() < 1e-12, "co-activation {a}: rest {rest}");
        assert!((analytic - per_activation * a).abs() < 1e-9 * per_activation);
        let measured = 0.05 / deflection;
        // The symmetric pair's stiffness has no first-order change with the angle,
        // so the secant stiffness differs from the tangent one at second order
        // (measured: 3e-8 relative at a = 0.1, where the deflection is 3.1 deg).
        assert!(
            (measured / analytic - 1.0).abs() < 2e-3,
            "a {a}: measured {measured} analytic {analytic}"
        );
        assert!(measured > 1.5 * previous);
        previous = measured;
    }
}

/// The static equilibrium of activations `af`, `ae` (passive forces included):
/// where the muscle torque at rest vanishes, by bisection.
fn static_equilibrium(h: &Hinge, af: f64, ae: f64) -> f64 {
    let torque = |q: f64| {
        let x = State {
            q,
            activation: [af, ae],
            ..State::default()
        };
        h.evaluate(&x, &Inputs::default(), [0.0; 2]).muscle_torque
    };
    let (mut lo, mut hi) = (-79.0 * DEG, 79.0 * DEG);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if torque(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn differential_activation_moves_the_equilibrium() {
    let h = Hinge::default();
    for (af, ae) in [(0.4, 0.2), (0.2, 0.4), (0.6, 0.4), (0.35, 0.3)] {
        let tr = run(&h, State::default(), 8.0, 1e-3, |_| Inputs {
            u: [af, ae],
            ..Inputs::default()
        });
        let x = tr.last().unwrap().1;
        let expected = static_equilibrium(&h, af, ae);
        assert!(
            (x.q - expected).abs() < 1e-6,
            "{af} {ae}: {} vs {} deg",
            x.q / DEG,
            expected / DEG
        );
        assert!(expected.abs() > 10.0 * DEG);
    }
    // 0.6 : 0.4 holds the joint at 44.4 deg: the optimisation's co-active posture.
    let posture = static_equilibrium(&h, 0.6, 0.4) / DEG;
    assert!((posture - 44.42).abs() < 0.01, "{posture}");
}

/// Deflection extremes and the crossings of the rest angle after a 0.5 N m load
/// held from 0.5 s to 0.7 s, co-activation `a`.
fn transient_load(h: &Hinge, a: f64) -> (f64, f64, u32) {
    let tr = run(h, State::default(), 5.0, 1e-3, |t| Inputs {
        u: [a, a],
        torque: if (0.5 - 1e-9..0.7 - 1e-9).contains(&t) {
            0.5
        } else {
            0.0
        },
        ..Inputs::default()
    });
    let mut p = antagonist::perturbation::PerturbationRecord::default();
    let (mut max, mut min) = (0.0f64, 0.0f64);
    for (t, x) in &tr {
        let torque = if (0.5 - 1e-9..0.7 - 1e-9).contains(t) {
            0.5
        } else {
            0.0
        };
        p.observe_step_start(torque, x.q, 0.0);
        p.observe_angle(x.q, 1e-4);
        max = max.max(p.deflection(x.q));
        min = min.min(p.deflection(x.q));
    }
    (max, min, p.crossings)
}

#[test]
fn with_viscosity_a_transient_load_is_rejected_without_oscillation() {
    for a in [0.1, 0.3, 0.6] {
        let (max, min, crossings) = transient_load(&Hinge::default(), a);
        assert!(max > 0.02, "a {a}: {max}");
        // No overshoot of the rest angle at all on the way back (measured: none).
        assert!(min > -1e-6, "a {a}: overshoot {min}");
        assert_eq!(crossings, 0);
        let (max_nv, min_nv, crossings_nv) = transient_load(&without_viscosity(), a);
        // Without viscosity nothing dissipates: it swings through the rest angle
        // as far as the load pushed it (the energy it received stays).
        assert!(crossings_nv >= 4, "a {a}: {crossings_nv}");
        assert!(-min_nv > 0.3 * max_nv, "a {a}: {min_nv} {max_nv}");
        assert!(max_nv > max);
    }
}

/// Lambda step from the mid-range posture (co-activation 0.3) to thresholds that
/// put the equilibrium near 45 deg, at t = 0.2 s.
fn lambda_step(mu: f64) -> Vec<(f64, State)> {
    let mut h = Hinge {
        mode: ControlMode::Lambda,
        ..Hinge::default()
    };
    h.lambda.mu = mu;
    let [f, e] = h.muscles;
    let c = 0.3 * f.l0 / h.lambda.gain;
    let target = 45.0 * DEG;
    run(&h, State::default(), 1.7, 1e-3, |t| {
        let q = if t < 0.2 - 1e-9 { 0.0 } else { target };
        Inputs {
            lambda: [f.length(q) - c, e.length(q) - c],
            ..Inputs::default()
        }
    })
}

#[test]
fn lambda_model_step_moves_fast_and_brakes_before_overshoot() {
    let tr = lambda_step(Hinge::default().lambda.mu);
    let end = tr.last().unwrap().1;
    let max = tr.iter().map(|p| p.1.q).fold(f64::MIN, f64::max);
    let peak_rate = tr.iter().map(|p| p.1.qd).fold(f64::MIN, f64::max);
    // Measured: 43.1 deg final, peak 8.3 rad/s, no overshoot.
    assert!((end.q / DEG - 43.1).abs() < 0.5, "{}", end.q / DEG);
    assert!(peak_rate > 6.0, "{peak_rate}");
    assert!(
        max - end.q < 0.05 * DEG,
        "overshoot {} deg",
        (max - end.q) / DEG
    );
    // 90 % of the way within 0.25 s of the command.
    let t90 = tr.iter().find(|p| p.1.q > 0.9 * end.q).unwrap().0;
    assert!(t90 < 0.45, "{t90}");
    // Without the reflex damping (mu = 0) the same command overshoots.
    let tr0 = lambda_step(0.0);
    let max0 = tr0.iter().map(|p| p.1.q).fold(f64::MIN, f64::max);
    assert!(max0 > end.q + 10.0 * DEG, "{}", max0 / DEG);
}

#[test]
fn energy_balance_closes_with_gravity_passive_forces_and_an_external_torque() {
    let mut h = Hinge {
        mode: ControlMode::Pulses,
        ..Hinge::default()
    };
    h.segment.gravity = 9.81;
    h.pulses = antagonist::control::Pulses {
        start: 0.05,
        a1: 1.0,
        d1: 0.15,
        a2: 0.5,
        d2: 0.2,
        t2: 0.3,
    };
    let x0 = State::default();
    let e0 = h.energies(&x0).mechanical();
    let tr = run(&h, x0, 2.0, 1e-3, |t| Inputs {
        torque: 0.3 * (3.0 * t).sin(),
        ..Inputs::default()
    });
    let mut reached = 0.0f64;
    let mut scale = 0.0f64;
    for (_, x) in &tr {
        reached = reached.max(x.q.abs());
        scale = scale.max(x.active_work[0].abs());
        let err = h.balance_error(x, e0);
        // 1e-7 J until the joint hits the +80 deg stop; the stop's damper engages
        // with a force jump at contact, which RK4 integrates to first order over
        // that step (measured 3.2e-5 J over three impacts, of works above 1 J).
        assert!(err.abs() < 1e-4, "balance {err}");
        let en = h.energies(x);
        assert!((x.passive_work + en.elastic).abs() < 1e-7);
        assert!((x.gravity_work + en.gravitational).abs() < 1e-9);
    }
    // The run went into the passive range and did work worth checking.
    assert!(reached > 60.0 * DEG, "{}", reached / DEG);
    assert!(scale > 1.0, "{scale}");
    assert!(tr.iter().any(|p| h.energies(&p.1).elastic > 0.05));
}

#[test]
fn the_end_stops_hold_the_joint_in_its_range_and_the_balance_closes() {
    // Full flexor for 0.4 s drives the joint into the +80 deg stop (without the
    // stops it went to 238 deg); stops and energy accounts against closed forms.
    let mut h = Hinge {
        mode: ControlMode::Pulses,
        ..Hinge::default()
    };
    h.pulses = antagonist::control::Pulses {
        start: 0.0,
        a1: 1.0,
        d1: 0.4,
        a2: 0.0,
        d2: 0.0,
        t2: 0.0,
    };
    let x0 = State::default();
    let e0 = h.energies(&x0).mechanical();
    let tr = run(&h, x0, 1.5, 1e-3, |_| Inputs::default());
    let max = tr.iter().map(|p| p.1.q).fold(f64::MIN, f64::max);
    let stop = h.stops.max;
    // Measured: 3.5 deg deep at the impact (about 10 rad/s against 2000 N m/rad).
    assert!(max > stop && max < stop + 5.0 * DEG, "{}", max / DEG);
    for (_, x) in &tr {
        assert!(
            h.balance_error(x, e0).abs() < 1e-4,
            "{}",
            h.balance_error(x, e0)
        );
        assert!(h.stop_dissipation(x) > -1e-9);
    }
    let end = tr.last().unwrap().1;
    // The impact dissipated energy and the joint rebounded: the released (free)
    // joint drifts back into the range.
    assert!(
        h.stop_dissipation(&end) > 0.1,
        "{}",
        h.stop_dissipation(&end)
    );
    assert!(end.q < stop && end.qd < 0.0, "{} {}", end.q / DEG, end.qd);
    // Statically, the held flexor at full activation sinks it k^-1 tau deep.
    let mut held = h;
    held.pulses.d1 = 10.0;
    let end = run(&held, x0, 1.5, 1e-3, |_| Inputs::default())
        .last()
        .unwrap()
        .1;
    let e = held.evaluate(&end, &Inputs::default(), [1.0, 0.0]);
    assert!(end.qd.abs() < 1e-3, "{}", end.qd);
    assert!(
        (end.q - stop - e.muscle_torque / h.stops.stiffness).abs() < 1e-4,
        "{}",
        end.q / DEG
    );
    assert!(end.q - stop < 1.0 * DEG);
}

#[test]
fn pulse_edges_make_the_result_independent_of_the_communication_step() {
    let mut h = Hinge {
        mode: ControlMode::Pulses,
        ..Hinge::default()
    };
    h.pulses.d1 = 0.1234;
    h.pulses.t2 = 0.0567;
    h.pulses.d2 = 0.2;
    let a = run(&h, State::default(), 0.5, 1e-3, |_| Inputs::default())
        .last()
        .unwrap()
        .1;
    let b = run(&h, State::default(), 0.5, 0.05, |_| Inputs::default())
        .last()
        .unwrap()
        .1;
    assert!((a.q - b.q).abs() < 1e-9, "{} {}", a.q, b.q);
    assert!((a.effort - b.effort).abs() < 1e-9);
    // The effort is the integral of the activations: about the pulses' areas
    // (A2 rises faster than it decays, so the tail adds more than the rise lags).
    let area = 0.6 * 0.1234 + 0.4 * 0.2;
    assert!(
        a.effort > 0.9 * area && a.effort < 1.5 * area,
        "{} vs {area}",
        a.effort
    );
}
