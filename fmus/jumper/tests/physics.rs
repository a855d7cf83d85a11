//! The physics modules against independent computations: the Euler-Lagrange
//! residual from finite differences of the Lagrangian, energy conservation, the
//! joint limits.

use jumper::body::{Body, Coordinates};
use jumper::dynamics::{Inputs, Jumper, State};
use nalgebra::Vector4;
use proptest::prelude::*;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// `dL/dqd` by central differences in qd with step 1: exact for the quadratic T
/// (up to rounding), and independent of the mass matrix.
fn momentum(b: &Body, q: &Coordinates, qd: &Coordinates) -> Coordinates {
    Vector4::from_fn(|k, _| {
        let mut e = Vector4::zeros();
        e[k] = 1.0;
        (b.kinetic_energy(q, &(qd + e)) - b.kinetic_energy(q, &(qd - e))) / 2.0
    })
}

fn lagrangian(b: &Body, q: &Coordinates, qd: &Coordinates, g: f64) -> f64 {
    b.kinetic_energy(q, qd) - b.potential_energy(q, g)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// `d/dt dL/dqd - dL/dq = Q` along the motion the dynamics computes, for any
    /// pose, fast joint rates and applied generalized forces. The time derivative is
    /// a central difference along `q + qd t + qdd t^2/2` (Richardson-extrapolated,
    /// excursions under 1e-4), `dL/dq` a central difference with 1e-6 (O(eps^2) and
    /// rounding 1e-10); the residual stays below 1e-6 of the largest term.
    #[test]
    fn equations_of_motion_satisfy_euler_lagrange(
        z in -0.5..0.5f64, h in -2.0..2.0f64, k in -2.0..3.0f64, a in -2.0..3.0f64,
        vz in -3.0..3.0f64, vh in -20.0..20.0f64, vk in -20.0..20.0f64, va in -20.0..20.0f64,
        tz in -5.0..5.0f64, th in -0.5..0.5f64, tk in -0.5..0.5f64, ta in -0.5..0.5f64,
    ) {
        let j = Jumper::default();
        let b = j.body;
        let g = j.gravity;
        let q = Vector4::new(z, h, k, a);
        let qd = Vector4::new(vz, vh, vk, va);
        let tau = Vector4::new(tz, th, tk, ta);
        let qdd = j.accelerations(&q, &qd, &tau).unwrap();

        // The step keeps the excursion over +-dt below 1e-4 rad (or m), so the
        // truncation error is tiny whatever the rates and accelerations.
        let dt = (1e-4 / qd.amax()).min((1e-4 / qdd.amax()).sqrt()).min(1e-3);
        let dpdt = |dt: f64| {
            let qp = q + qd * dt + qdd * (0.5 * dt * dt);
            let qm = q - qd * dt + qdd * (0.5 * dt * dt);
            (momentum(&b, &qp, &(qd + qdd * dt)) - momentum(&b, &qm, &(qd - qdd * dt))) / (2.0 * dt)
        };
        // Richardson extrapolation of the central difference: O(dt^4).
        let dpdt = (dpdt(0.5 * dt) * 4.0 - dpdt(dt)) / 3.0;
        let eps = 1e-6;
        let dldq = Vector4::from_fn(|i, _| {
            let mut e = Vector4::zeros();
            e[i] = eps;
            (lagrangian(&b, &(q + e), &qd, g) - lagrangian(&b, &(q - e), &qd, g)) / (2.0 * eps)
        });
        let residual = dpdt - dldq - tau;
        let scale = tau.amax()
            .max(b.gravity(&q, g).amax())
            .max((b.mass_matrix(&q) * qdd).amax())
            .max(b.velocity_product(&q, &qd).amax());
        prop_assert!(residual.amax() < 1e-6 * scale, "residual {residual} scale {scale}");
    }
}

/// Integrates 1 s with RK4 at 10 us; returns the largest energy drift and the
/// largest limit torque seen.
fn drift(j: &Jumper, mut s: State) -> (f64, f64, f64) {
    let e0 = j.mechanical_energy(&s);
    let input = Inputs::default();
    let (mut worst, mut limit, mut t_max) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..100_000 {
        s = j.rk4_step(&s, &input, 1e-5).unwrap();
        worst = worst.max((j.mechanical_energy(&s) - e0).abs());
        limit = limit.max(j.limit_torques(&s).iter().fold(0.0, |m, x| m.max(x.abs())));
        t_max = t_max.max(j.body.kinetic_energy(&s.q, &s.qd));
    }
    (worst, limit, t_max)
}

/// As `drift`, with CVODE at tight tolerances over 1 ms communication steps.
fn drift_cvode(j: &Jumper, mut s: State) -> (f64, f64, u64) {
    let e0 = j.mechanical_energy(&s);
    let input = Inputs::default();
    let mut c = cvode::Cvode::new(jumper::dynamics::N, 1e-10, 1e-12, None).unwrap();
    c.set_max_num_steps(100_000).unwrap();
    let (mut worst, mut t_max, mut steps) = (0.0f64, 0.0f64, 0);
    for _ in 0..1000 {
        let (next, stats) = j.advance_cvode(&s, &input, 1e-3, &mut c).unwrap();
        s = next;
        steps += stats.steps;
        worst = worst.max((j.mechanical_energy(&s) - e0).abs());
        t_max = t_max.max(j.body.kinetic_energy(&s.q, &s.qd));
    }
    (worst, t_max, steps)
}

#[test]
fn energy_is_conserved_with_cvode_at_tight_tolerances() {
    let mut j = Jumper::default();
    j.limits.damping_time = 0.0;
    let s = start(
        [0.2, 30.0 * DEG, 80.0 * DEG, 70.0 * DEG],
        [1.0, 0.3, -0.6, 0.6],
    );
    let (worst, t_max, steps) = drift_cvode(&j, s);
    eprintln!(
        "CVODE (rtol 1e-10, atol 1e-12) free fall 1 s: drift {worst:.2e} J of {t_max:.2} J, relative {:.2e}, {steps} steps",
        worst / t_max
    );
    assert!(worst < 1e-6 * t_max, "drift {worst} J of {t_max} J");
}

fn start(q: [f64; 4], qd: [f64; 4]) -> State {
    State {
        q: Vector4::from(q),
        qd: Vector4::from(qd),
        activation: [0.0; 3],
        work: [0.0; 3],
        contact_work: 0.0,
        limit_work: 0.0,
    }
}

#[test]
fn energy_is_conserved_in_free_fall_with_the_joints_moving() {
    let mut j = Jumper::default();
    j.limits.damping_time = 0.0;
    let s = start(
        [0.2, 30.0 * DEG, 80.0 * DEG, 70.0 * DEG],
        [1.0, 0.3, -0.6, 0.6],
    );
    let (worst, limit, t_max) = drift(&j, s);
    assert_eq!(limit, 0.0, "the joints stayed inside their limits");
    // Free fall: T grows to about 19 J; the drift is relative to that.
    assert!(worst < 1e-6 * t_max, "drift {worst} J of {t_max} J");
}

#[test]
fn energy_is_conserved_without_gravity_for_the_internal_motion_alone() {
    // Without gravity all the energy is in the chain's internal motion, so the
    // velocity-product terms are tested at their own scale.
    let mut j = Jumper {
        gravity: 0.0,
        ..Default::default()
    };
    j.limits.damping_time = 0.0;
    let s = start(
        [0.0, 30.0 * DEG, 70.0 * DEG, 70.0 * DEG],
        [0.2, 0.2, 0.5, -0.4],
    );
    let (worst, limit, t_max) = drift(&j, s);
    assert_eq!(limit, 0.0, "the joints stayed inside their limits");
    let e0 = j.mechanical_energy(&s);
    assert!(
        worst < 1e-6 * e0,
        "drift {worst} J of {e0} J (max T {t_max})"
    );
}

#[test]
fn hitting_a_limit_dissipates_energy() {
    let j = Jumper {
        gravity: 0.0,
        ..Default::default()
    };
    // The knee folds into its 135 deg limit at 10 rad/s.
    let mut s = start(
        [0.0, 30.0 * DEG, 130.0 * DEG, 70.0 * DEG],
        [0.0, 0.0, 10.0, 0.0],
    );
    let e0 = j.mechanical_energy(&s);
    let mut deepest = 0.0f64;
    for _ in 0..20_000 {
        s = j.rk4_step(&s, &Inputs::default(), 1e-5).unwrap();
        deepest = deepest.max(s.q[2] - 135.0 * DEG);
    }
    let e1 = j.mechanical_energy(&s);
    assert!(deepest > 0.0, "the limit was reached");
    assert!(j.limit_torques(&s).iter().all(|&t| t == 0.0), "and left");
    assert!(e1 < 0.99 * e0, "{e1} J after, {e0} J before");
}
