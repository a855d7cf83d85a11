//! Drives the musculotendon FMU (through the kit's instance, as the C functions do)
//! with an excitation pattern and moving joints, and checks every force and moment
//! against an independent computation written from the README's equations.

use fmu_kit::testing::Harness;
use fmu_kit::{Real, Status};
use musculotendon::Musculotendon;

/// Independent Thelen-2003/quadratic/exponential muscle, rigid tendon (README §3).
struct Reference {
    f0: f64,
    l0: f64,
    lts: f64,
    alpha0: f64,
    ra: f64,
    rk: f64,
}

impl Reference {
    const VMAX: f64 = 10.0;

    fn force(&self, a: f64, qa: f64, wa: f64, qk: f64, wk: f64) -> f64 {
        let l_ref = self.lts + self.l0 * self.alpha0.cos();
        let l_mt = l_ref - self.ra * qa - self.rk * qk;
        let v_mt = -self.ra * wa - self.rk * wk;
        let projected = l_mt - self.lts;
        let thickness = self.l0 * self.alpha0.sin();
        let l_f = (projected * projected + thickness * thickness).sqrt();
        let cos_a = projected / l_f;
        let l = l_f / self.l0;
        let v = -v_mt * cos_a / self.l0; // shortening, l0/s
        let fl = (1.0 - ((l - 1.0) / 0.5).powi(2)).max(0.0);
        let fv = if v >= 0.0 {
            ((Self::VMAX - v) / (Self::VMAX + v / 0.25)).max(0.0)
        } else {
            let w = -v;
            let c = (2.0 + 2.0 / 0.25) / (1.4 - 1.0);
            (Self::VMAX + w * c * 1.4) / (Self::VMAX + w * c)
        };
        let pe = if l > 1.0 {
            ((4.0 * (l - 1.0) / 0.6).exp() - 1.0) / (4f64.exp() - 1.0)
        } else {
            0.0
        };
        (a * self.f0 * fl * fv + self.f0 * pe) * cos_a
    }
}

fn references() -> [Reference; 3] {
    let r = |f0, l0, lts, deg: f64, ra, rk| Reference {
        f0,
        l0,
        lts,
        alpha0: deg.to_radians(),
        ra,
        rk,
    };
    [
        r(905.0, 0.098, 0.223, 5.0, 0.040, 0.0),
        r(488.0, 0.064, 0.380, 8.0, -0.050, 0.020),
        r(1113.0, 0.060, 0.390, 17.0, -0.050, 0.020),
    ]
}

/// The excitation pattern: a 2 Hz sinusoid, a ramp, and two square pulses.
fn excitation(i: usize, t: f64) -> f64 {
    use std::f64::consts::PI;
    match i {
        0 => 0.5 * (1.0 + (2.0 * PI * 2.0 * t).sin()),
        1 => (t / 0.6).min(1.0),
        _ => {
            if (0.1..0.25).contains(&t) || (0.5..0.55).contains(&t) {
                0.9
            } else {
                0.05
            }
        }
    }
}

/// Gait-like joint motion: (ankle angle, rate, knee angle, rate).
fn kinematics(t: f64) -> (f64, f64, f64, f64) {
    use std::f64::consts::PI;
    let w = 2.0 * PI;
    (
        0.25 * (w * t).sin(),
        0.25 * w * (w * t).cos(),
        0.6 * (1.0 - (w * t).cos()),
        0.6 * w * (w * t).sin(),
    )
}

#[test]
fn forces_and_moments_match_an_independent_computation() {
    let mut h = Harness::<Musculotendon>::new("leg");
    let v = h.vars();
    h.initialize(0.0, &[]);
    let refs = references();
    let (tau_a, tau_d) = (0.015, 0.060);
    let (c1, c2) = (1.0 / tau_a - 1.0 / tau_d, 1.0 / tau_d);
    let mut a = [0.0f64; 3];
    let dt = 1e-3;
    let mut peak = [0.0f64; 3];
    for n in 0..800 {
        let t = n as f64 * dt;
        let (qa, wa, qk, wk) = kinematics(t);
        h.set(v.ankle_angle, qa);
        h.set(v.ankle_velocity, wa);
        h.set(v.knee_angle, qk);
        h.set(v.knee_velocity, wk);
        for (i, m) in v.muscles.iter().enumerate() {
            h.set(m.excitation, excitation(i, t));
        }
        h.step(dt);
        let mut forces = [0.0; 3];
        for i in 0..3 {
            let u = excitation(i, t);
            a[i] = u + (a[i] - u) * (-(u * c1 + c2) * dt).exp();
            forces[i] = refs[i].force(a[i], qa, wa, qk, wk);
            let m = &v.muscles[i];
            let (got_a, got_f) = (h.get(m.activation), h.get(m.force));
            assert!(
                (got_a - a[i]).abs() < 1e-12,
                "t={t} muscle {i}: activation {got_a} vs {}",
                a[i]
            );
            assert!(
                (got_f - forces[i]).abs() <= 1e-9 * forces[i].abs().max(1.0),
                "t={t} muscle {i}: force {got_f} vs {}",
                forces[i]
            );
            peak[i] = peak[i].max(got_f);
        }
        let ankle: f64 = (0..3).map(|i| forces[i] * refs[i].ra).sum();
        let knee: f64 = (0..3).map(|i| forces[i] * refs[i].rk).sum();
        assert!((h.get(v.ankle_moment) - ankle).abs() < 1e-9 * ankle.abs().max(1.0));
        assert!((h.get(v.knee_moment) - knee).abs() < 1e-9 * knee.abs().max(1.0));
    }
    // The pattern really exercised the muscles (not a comparison of zeros).
    assert!(peak.iter().all(|&p| p > 100.0), "peak forces {peak:?}");
    assert!(h.problems().is_empty(), "{:?}", h.problems());
}

#[test]
fn rigid_tendon_forces_follow_the_kinematic_inputs_between_steps() {
    let mut h = Harness::<Musculotendon>::new("feedthrough");
    let v = h.vars();
    let ta = v.muscles[0];
    h.initialize(0.0, &[(ta.initial_activation, 1.0)]);
    let neutral = h.get(ta.force);
    h.set(v.ankle_angle, -0.3); // plantarflexion stretches tibialis anterior
    let stretched = h.get(ta.force);
    let expected = references()[0].force(1.0, -0.3, 0.0, 0.0, 0.0);
    assert!(
        (stretched - expected).abs() < 1e-9 * expected,
        "{stretched} vs {expected}"
    );
    assert!(stretched != neutral);
}

/// Elastic tendon: at every step the tendon force (from the independent tendon
/// curve) balances the fibre force, and a state round trip repeats the run exactly.
#[test]
fn elastic_tendon_balances_forces_and_round_trips() {
    let mut h = Harness::<Musculotendon>::new("elastic");
    let v = h.vars();
    h.instance.setup_experiment(None, 0.0, None);
    h.instance.enter_initialization_mode();
    assert_eq!(
        h.instance
            .set_integer(&[v.tendon_model.value_reference()], &[1]),
        Status::Ok
    );
    assert_eq!(
        h.instance.exit_initialization_mode(),
        Status::Ok,
        "{:?}",
        h.problems()
    );
    let curve = |strain: f64| -> f64 {
        // Thelen (2003) tendon, strain 0.033 at F0.
        let (e0, k_toe, f_toe): (f64, f64, f64) = (0.033, 3.0, 0.33);
        let e_toe = 0.609 * e0;
        if strain <= 0.0 {
            0.0
        } else if strain <= e_toe {
            f_toe / (k_toe.exp() - 1.0) * ((k_toe * strain / e_toe).exp() - 1.0)
        } else {
            1.712 / e0 * (strain - e_toe) + f_toe
        }
    };
    let refs = references();
    let run = |h: &mut Harness<Musculotendon>, steps: usize| -> Vec<f64> {
        let mut out = vec![];
        for _ in 0..steps {
            let t = h.instance.time();
            let (qa, wa, qk, wk) = kinematics(t);
            for (x, var) in [
                (qa, v.ankle_angle),
                (wa, v.ankle_velocity),
                (qk, v.knee_angle),
                (wk, v.knee_velocity),
            ] {
                h.set(var, x);
            }
            for (i, m) in v.muscles.iter().enumerate() {
                h.set(m.excitation, excitation(i, t));
            }
            h.step(2e-3);
            for (i, m) in v.muscles.iter().enumerate() {
                let f = h.get(m.force);
                let tendon_length = h.get(m.musculotendon_length)
                    - h.get(m.fibre_length) * h.get(m.pennation).cos();
                let strain = (tendon_length - refs[i].lts) / refs[i].lts;
                let balance = refs[i].f0 * curve(strain);
                assert!(
                    (f - balance).abs() < 1e-6 * refs[i].f0,
                    "muscle {i}: fibre {f} N vs tendon {balance} N"
                );
                out.push(f);
            }
        }
        out
    };
    run(&mut h, 100);
    let snapshot = h.instance.get_fmu_state().unwrap();
    let bytes = h.instance.serialize_fmu_state("test", &snapshot).unwrap();
    let first = run(&mut h, 100);
    assert!(first.iter().any(|&f| f > 100.0), "the muscles worked");
    assert_eq!(h.instance.set_fmu_state(&snapshot), Status::Ok);
    assert_eq!(run(&mut h, 100), first);
    let restored = h.instance.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(h.instance.set_fmu_state(&restored), Status::Ok);
    assert_eq!(run(&mut h, 100), first);
}

#[test]
fn bad_parameters_are_refused_with_the_reason() {
    let mut h = Harness::<Musculotendon>::new("bad");
    let v = h.vars();
    h.instance.setup_experiment(None, 0.0, None);
    h.instance.enter_initialization_mode();
    let ta = v.muscles[0];
    let set = |h: &mut Harness<Musculotendon>, r: Real, x: f64| {
        h.instance.set_real(&[r.value_reference()], &[x])
    };
    assert_eq!(set(&mut h, ta.max_isometric_force, -5.0), Status::Error);
    assert!(
        h.problems()
            .last()
            .unwrap()
            .contains("tibialis_anterior.max_isometric_force")
    );
    h.instance.reset();
    h.instance.setup_experiment(None, 0.0, None);
    h.instance.enter_initialization_mode();
    assert_eq!(set(&mut h, v.deactivation_time_constant, 0.005), Status::Ok);
    assert_eq!(h.instance.exit_initialization_mode(), Status::Error);
    let msg = h.problems().last().unwrap().clone();
    assert!(
        msg.contains("deactivation_time_constant 0.005 s")
            && msg.contains("set deactivation_time_constant >="),
        "{msg}"
    );
}

/// Importers accumulate time in floating point and pass steps such as
/// 0.0010000000000000002 for 1 ms: that must not add an elastic-tendon substep.
#[test]
fn a_step_off_by_rounding_takes_the_same_substeps() {
    let force_after = |h: f64| {
        let mut m = Harness::<Musculotendon>::new("rounding");
        let v = m.vars();
        m.instance.setup_experiment(None, 0.0, None);
        m.instance.enter_initialization_mode();
        assert_eq!(
            m.instance
                .set_integer(&[v.tendon_model.value_reference()], &[1]),
            Status::Ok
        );
        assert_eq!(m.instance.exit_initialization_mode(), Status::Ok);
        m.set(v.muscles[2].excitation, 0.5);
        m.set(v.ankle_angle, 0.1);
        m.step(h);
        m.get(v.muscles[2].force)
    };
    let exact = force_after(1e-3);
    let rounded = force_after(0.0010000000000000002);
    assert!(
        (exact - rounded).abs() < 1e-9 * exact,
        "{exact} vs {rounded}"
    );
}

/// A muscle shorter than its tendon's slack length (knee flexed far, ankle
/// plantarflexed) is slack: zero force with either tendon model, never an error.
#[test]
fn a_slack_muscle_carries_no_force() {
    for tendon_model in [0, 1] {
        let mut h = Harness::<Musculotendon>::new("slack");
        let v = h.vars();
        h.instance.setup_experiment(None, 0.0, None);
        h.instance.enter_initialization_mode();
        assert_eq!(
            h.instance
                .set_integer(&[v.tendon_model.value_reference()], &[tendon_model]),
            Status::Ok
        );
        h.set(v.ankle_angle, -0.5);
        h.set(v.knee_angle, 2.0);
        assert_eq!(
            h.instance.exit_initialization_mode(),
            Status::Ok,
            "{:?}",
            h.problems()
        );
        h.set(v.muscles[1].excitation, 1.0);
        for _ in 0..20 {
            h.step(1e-3);
        }
        let gl = v.muscles[1];
        assert!(
            h.get(gl.musculotendon_length) < 0.38,
            "the posture makes it slack"
        );
        assert_eq!(h.get(gl.force), 0.0, "tendon model {tendon_model}");
        assert!(h.get(gl.activation) > 0.5, "it is activated, yet slack");
        // Back to neutral: force again.
        h.set(v.ankle_angle, 0.0);
        h.set(v.knee_angle, 0.0);
        for _ in 0..50 {
            h.step(1e-3);
        }
        assert!(
            h.get(gl.force) > 100.0,
            "tendon model {tendon_model}: {}",
            h.get(gl.force)
        );
    }
}
