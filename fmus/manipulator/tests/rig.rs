//! The rig in time: holding a pose under gravity, step responses against the PD law's
//! closed form, communication-step independence, the sensed wrench.

use manipulator::Manipulator;
use manipulator::kinematics::{Pose, Solution, Wrench};
use manipulator::rig::{Rig, RigState};
use nalgebra::Vector3;

const T: f64 = 1e-4;

fn rig() -> Rig {
    Manipulator::rig_with(|_, _| {}).unwrap()
}

fn hold(q: Vector3<f64>) -> Solution {
    Solution {
        q,
        qd: Vector3::zeros(),
        clamped: false,
    }
}

/// The interface-frame tip pose at joint angles `q` (the wanted pose of a joint target).
fn pose_of(rig: &Rig, q: &Vector3<f64>) -> Pose {
    rig.frame
        .pose_to_interface(&rig.plant.dynamics.arm.interface_pose(q))
}

fn run(
    rig: &Rig,
    s: &mut RigState,
    t: &mut f64,
    duration: f64,
    target: &Solution,
    contact: &Wrench,
    mut each: impl FnMut(f64, &RigState),
) {
    let n = (duration / T).round() as u64;
    let wanted = pose_of(rig, &target.q);
    for _ in 0..n {
        rig.advance(s, *t, T, target, &wanted, contact);
        *t += T;
        each(*t, s);
    }
}

/// Off the middle pose (so the shoulder carries gravity): the arm holds within two
/// encoder counts for 1 s.
#[test]
fn holds_a_pose_under_gravity() {
    let rig = rig();
    let start = rig.target(&Pose::new(0.04, -0.03, 0.3), &Pose::default());
    assert!(!start.clamped);
    let mut s = rig.start(&start.q, &pose_of(&rig, &start.q), &Wrench::default(), 0.0);
    let g = rig.controller.model.gravity_torque(&start.q);
    println!(
        "gravity torque at q = {:?} deg: {:?} N m",
        start.q.map(f64::to_degrees),
        g
    );
    assert!(g[0].abs() > 0.1 && g[1].abs() > 0.5, "{g}");
    let res = Vector3::from_fn(|i, _| rig.encoders[i].resolution());
    let mut t = 0.0;
    let mut worst = Vector3::<f64>::zeros();
    run(
        &rig,
        &mut s,
        &mut t,
        1.0,
        &start,
        &Wrench::default(),
        |_, s| {
            let d = (s.plant.q - start.q).abs().component_div(&res);
            worst = worst.sup(&d);
        },
    );
    println!("largest drift over 1 s, in encoder counts: {worst:?}");
    assert!(worst.iter().all(|&c| c <= 2.0), "{worst}");
}

/// Critically damped second order: `q(t) = q1 - dq (1 + wn t) exp(-wn t)`.
/// 10-90 % rise 3.3579/wn, 2 % settling 5.8335/wn.
fn closed_form_times(wn: f64) -> (f64, f64) {
    let solve = |level: f64| {
        let (mut lo, mut hi) = (0.0f64, 20.0f64);
        for _ in 0..100 {
            let m = 0.5 * (lo + hi);
            if (1.0 + m) * (-m).exp() > level {
                lo = m
            } else {
                hi = m
            }
        }
        0.5 * (lo + hi) / wn
    };
    (solve(0.1) - solve(0.9), solve(0.02))
}

struct StepFigures {
    rise: [f64; 3],
    settling: [f64; 3],
    overshoot: [f64; 3],
}

fn step_figures(rig: &Rig) -> StepFigures {
    let q0 = Vector3::new(0.05, -0.1, -1.4);
    let step = Vector3::new(0.004, 0.004, 0.05);
    let mut s = rig.start(&q0, &pose_of(rig, &q0), &Wrench::default(), 0.0);
    let target = hold(q0 + step);
    let mut t = 0.0;
    let mut trace = Vec::new();
    run(
        rig,
        &mut s,
        &mut t,
        0.1,
        &target,
        &Wrench::default(),
        |t, s| trace.push((t, s.plant.q)),
    );
    assert_eq!(s.saturation_ticks, 0);
    let mut f = StepFigures {
        rise: [0.0; 3],
        settling: [0.0; 3],
        overshoot: [0.0; 3],
    };
    for j in 0..3 {
        let frac = |q: &Vector3<f64>| (q[j] - q0[j]) / step[j];
        let first = |level: f64| {
            trace
                .iter()
                .find(|(_, q)| frac(q) >= level)
                .map(|p| p.0)
                .unwrap()
        };
        f.rise[j] = first(0.9) - first(0.1);
        f.settling[j] = trace
            .iter()
            .rev()
            .find(|(_, q)| (frac(q) - 1.0).abs() > 0.02)
            .map(|p| p.0)
            .unwrap_or(0.0);
        f.overshoot[j] = trace.iter().map(|(_, q)| frac(q)).fold(f64::MIN, f64::max) - 1.0;
    }
    f
}

fn report(what: &str, f: &StepFigures, rise: &[f64; 3], settle: &[f64; 3]) {
    for j in 0..3 {
        println!(
            "{what} joint {j}: rise {:.2} ms ({:+.1} %), settling {:.2} ms ({:+.1} %), overshoot {:.2} %",
            f.rise[j] * 1e3,
            100.0 * (f.rise[j] / rise[j] - 1.0),
            f.settling[j] * 1e3,
            100.0 * (f.settling[j] / settle[j] - 1.0),
            100.0 * f.overshoot[j]
        );
    }
}

/// A small joint step (no motor saturates) against the PD law's closed form. With
/// ideal sensors (2^30 counts, no velocity filter) only the 10 kHz sampling and the
/// zero-order hold separate the loop from the continuous law: within 3 %. With the
/// rig's sensors the 250 Hz velocity low-pass (its lag) and the drag compensation
/// from quantised, lagging velocity estimates slow it: within 15 % (rise) and 25 %
/// (settling); measured about +12 % and +21 %. The wrist's loop (100 Hz) is closer
/// to the velocity filter, whose lag slows it more: within 25 % and 45 %, measured
/// +20 % and +39 %.
#[test]
fn step_response_follows_the_pd_law() {
    // The closed form holds when the plant is the controller's model (the published M).
    let ideal = Manipulator::rig_with(|v, s| {
        s[v.encoder_counts] = 1 << 30;
        s[v.velocity_cutoff] = 0.0;
        s[v.plant_inertia] = 1;
    })
    .unwrap();
    // Each joint's own natural frequency (the wrist's is higher).
    let times = [0, 1, 2].map(|j| closed_form_times(ideal.controller.kp[j].sqrt()));
    let (rise, settle) = (times.map(|t| t.0), times.map(|t| t.1));
    for j in 0..3 {
        println!(
            "closed form joint {j}: rise {:.2} ms, settling (2 %) {:.2} ms",
            rise[j] * 1e3,
            settle[j] * 1e3
        );
    }
    let f = step_figures(&ideal);
    report("ideal sensors", &f, &rise, &settle);
    for j in 0..3 {
        assert!(
            // 3 %, or two 0.1 ms ticks of the trace's resolution (the wrist's 3.6 ms rise).
            (f.rise[j] - rise[j]).abs() < 0.03 * rise[j] + 2e-4,
            "joint {j} rise {}",
            f.rise[j]
        );
        assert!(
            (f.settling[j] - settle[j]).abs() < 0.03 * settle[j] + 2e-4,
            "joint {j} settling {}",
            f.settling[j]
        );
        assert!(f.overshoot[j] < 1e-3);
    }
    let f = step_figures(&rig());
    report("rig defaults", &f, &rise, &settle);
    for j in 0..3 {
        assert!(
            (f.rise[j] / rise[j] - 1.0).abs() < [0.15, 0.15, 0.25][j],
            "joint {j} rise {}",
            f.rise[j]
        );
        assert!(
            (f.settling[j] / settle[j] - 1.0).abs() < [0.25, 0.25, 0.45][j],
            "joint {j} settling {}",
            f.settling[j]
        );
        assert!(
            f.overshoot[j] < 0.02,
            "joint {j} overshoot {}",
            f.overshoot[j]
        );
    }
}

/// The same run in communication steps of 100 us, 37 us and 1 ms: the control ticks
/// fall at the same times, so only the plant's RK4 segmentation differs (measured
/// 8e-8 rad after 50 ms, a fiftieth of the finest encoder count), and the encoder
/// readings are identical.
#[test]
fn communication_steps_of_any_size() {
    let rig = rig();
    let q0 = Vector3::new(0.05, -0.1, -1.4);
    let target = hold(q0 + Vector3::new(0.003, -0.002, 0.03));
    let contact = Wrench {
        fx: 1.0,
        fz: 4.0,
        my: 0.01,
    };
    let end = 0.05;
    let mut finals = Vec::new();
    for h in [1e-4f64, 3.7e-5, 1e-3] {
        let mut s = rig.start(&q0, &pose_of(&rig, &q0), &contact, 0.0);
        let wanted = pose_of(&rig, &target.q);
        let mut t = 0.0;
        while t < end - 1e-12 {
            let step = h.min(end - t);
            rig.advance(&mut s, t, step, &target, &wanted, &contact);
            t += step;
        }
        assert_eq!(s.next_tick, 500, "h = {h}");
        finals.push(s);
    }
    for s in &finals[1..] {
        let d = (s.plant.q - finals[0].plant.q).norm();
        println!("joint angles differ by {d:e} rad");
        assert!(d < 1e-6, "{d}");
        assert_eq!(s.encoder, finals[0].encoder);
    }
}

/// A constant contact wrench: the arm yields by about (J^T F) / (Kp M) and the filtered
/// sensed wrench, back in the interface frame, equals the applied one within the ADC
/// resolution and the encoder's angle error.
#[test]
fn sensed_wrench_matches_the_contact() {
    let rig = rig();
    let start = rig.target(&Pose::new(0.0, 0.0, 0.6), &Pose::default());
    let contact = Wrench {
        fx: -3.0,
        fz: 12.0,
        my: 0.05,
    };
    let mut s = rig.start(&start.q, &pose_of(&rig, &start.q), &Wrench::default(), 0.0);
    let mut t = 0.0;
    run(&rig, &mut s, &mut t, 0.3, &start, &contact, |_, _| {});
    let w = rig.sensed_wrench(&s);
    let lsb = rig.adc[0].lsb();
    println!(
        "sensed {w:?} for {contact:?} (force LSB {lsb:.4} N, moment LSB {:.5} N m)",
        rig.adc[2].lsb()
    );
    // Quantised per axis in the sensor frame, then turned back: up to ~1 LSB per axis;
    // the moment also picks up tip_length x the force error.
    assert!((w.fx - contact.fx).abs() < 1.5 * lsb && (w.fz - contact.fz).abs() < 1.5 * lsb);
    assert!((w.my - contact.my).abs() < 1.5 * rig.adc[2].lsb() + 0.06 * 1.5 * lsb);
    // Static balance: M Kp (q_t - q) = -J^T F (the model equals the plant, no drag at
    // rest), so the joints yield by (M Kp)^-1 J^T F; the wrist, with only I_ee behind
    // its computed torque, is the soft one.
    let f = rig.frame.wrench_to_robot(&contact);
    let jtf =
        rig.plant.dynamics.arm.jacobian(&s.plant.q).transpose() * Vector3::new(f.fx, f.fz, -f.my);
    let stiffness = rig.controller.model.mass_matrix(&s.encoder)
        * nalgebra::Matrix3::from_diagonal(&rig.controller.kp);
    let predicted = stiffness.lu().solve(&jtf).unwrap();
    let yielded = s.plant.q - start.q;
    let (pose, _) = rig.interface_pose(&s);
    println!(
        "yield under the contact: joints {:?} mrad (predicted {:?}), tip {:.2} mm, pitch {:+.2} deg",
        yielded * 1e3,
        predicted * 1e3,
        (pose.x).hypot(pose.z) * 1e3,
        (pose.angle - 0.6).to_degrees()
    );
    for i in 0..3 {
        let res = rig.encoders[i].resolution();
        assert!(
            (yielded[i] - predicted[i]).abs() < 0.05 * predicted[i].abs() + 2.0 * res,
            "joint {i}"
        );
    }
    // The filter's DC gain is 1: raw and filtered agree at rest to the sample noise.
    for i in 0..3 {
        assert!((s.ft_raw[i] - s.ft_filtered[i]).abs() < 2.0 * rig.adc[i].lsb());
    }
}

/// The optional integral term (`<joint>.ki`, 0 by default) removes the static yield
/// the PD law leaves under a constant contact: with `ki = 0.1 kp^1.5` the joints come
/// back to the target within two encoder counts in 0.5 s, where the PD law alone
/// leaves the yield of `sensed_wrench_matches_the_contact`. A gain at or above
/// `kp kd` (Routh) is refused.
#[test]
fn the_integral_term_removes_the_static_yield() {
    let contact = Wrench {
        fx: -3.0,
        fz: 12.0,
        my: 0.05,
    };
    let settle = |rig: &Rig| {
        let start = rig.target(&Pose::new(0.0, 0.0, 0.6), &Pose::default());
        let mut s = rig.start(&start.q, &pose_of(rig, &start.q), &Wrench::default(), 0.0);
        let mut t = 0.0;
        run(rig, &mut s, &mut t, 0.5, &start, &contact, |_, _| {});
        (s.plant.q - start.q, s.saturation_ticks)
    };
    let (pd, _) = settle(&rig());
    let pid = Manipulator::rig_with(|v, s| {
        for j in v.joints {
            s[j.ki] = 0.1 * s[j.kp].powf(1.5);
        }
    })
    .unwrap();
    let (with_ki, saturated) = settle(&pid);
    println!("yield PD {:?} mrad, PID {:?} mrad", pd * 1e3, with_ki * 1e3);
    assert_eq!(saturated, 0);
    for i in 0..3 {
        let res = pid.encoders[i].resolution();
        assert!(pd[i].abs() > 5.0 * res, "joint {i}: the PD law yields");
        assert!(
            with_ki[i].abs() < 2.0 * res,
            "joint {i}: {} rad left",
            with_ki[i]
        );
    }
    let unstable =
        Manipulator::rig_with(|v, s| s[v.joints[2].ki] = s[v.joints[2].kp] * s[v.joints[2].kd]);
    let message = unstable.unwrap_err().to_string();
    assert!(
        message.contains("wrist.ki") && message.contains("unstable"),
        "{message}"
    );
}

/// The plant is a physical arm: unforced (no motor torque, no drag, no contact) its
/// energy, kinetic with the Lagrangian mass matrix plus potential, is conserved
/// while it swings under gravity for 1 s (RK4 at 10 us): drift below 1e-8 of the
/// energy exchanged. With fmus/manipulator/README.md's simplified M (no Coriolis terms, a mass
/// matrix that still depends on q) it is not, which is why the plant uses the full one.
#[test]
fn the_unforced_plant_conserves_energy() {
    let drift = |inertia: i32| {
        let rig = Manipulator::rig_with(|v, s| {
            s[v.plant_drag_scale] = 0.0;
            s[v.plant_inertia] = inertia;
        })
        .unwrap();
        let d = &rig.plant.dynamics;
        let mut x = manipulator::dynamics::JointState {
            q: Vector3::new(0.3, -0.4, -1.0),
            qd: Vector3::new(2.0, -3.0, 5.0),
        };
        let energy = |x: &manipulator::dynamics::JointState| {
            d.kinetic_energy(&x.q, &x.qd) + d.potential_energy(&x.q)
        };
        let e0 = energy(&x);
        let (mut lo, mut hi, mut worst) = (e0, e0, 0.0f64);
        for _ in 0..1000 {
            x = rig
                .plant
                .advance(&x, &Vector3::zeros(), &Wrench::default(), 1e-3, 1e-5);
            let k = d.kinetic_energy(&x.q, &x.qd);
            lo = lo.min(k);
            hi = hi.max(k);
            worst = worst.max((energy(&x) - e0).abs());
        }
        (worst, hi - lo)
    };
    let (full, swing) = drift(0);
    let (simplified, _) = drift(1);
    println!(
        "energy drift over 1 s: Lagrangian plant {full:.3e} J, simplified {simplified:.3e} J, kinetic energy swings by {swing:.3e} J"
    );
    assert!(swing > 0.05, "the arm really swings: {swing} J");
    assert!(full < 1e-8 * swing, "{full}");
    assert!(simplified > 1e3 * full, "{simplified}");
}

/// A plant heavier than the controller's model (`plant.mass_scale` = 2): the
/// computed torque under-compensates gravity, and the arm droops to where the PD law
/// makes up the difference, `M_model Kp e = G_plant - G_model` (no drag at rest),
/// within two encoder counts per joint (measured: elbow 0.756 mrad for 0.760
/// predicted; the wrist within a count); with the integral term it comes back.
#[test]
fn a_heavier_plant_droops_as_the_pd_law_predicts() {
    let heavier = |ki: bool| {
        Manipulator::rig_with(move |v, s| {
            s[v.plant_mass_scale] = 2.0;
            if ki {
                for j in v.joints {
                    s[j.ki] = 0.1 * s[j.kp].powf(1.5);
                }
            }
        })
        .unwrap()
    };
    let rig = heavier(false);
    let start = rig.target(&Pose::new(0.04, -0.03, 0.3), &Pose::default());
    let settle = |rig: &Rig| {
        let mut s = rig.start(&start.q, &pose_of(rig, &start.q), &Wrench::default(), 0.0);
        let mut t = 0.0;
        run(
            rig,
            &mut s,
            &mut t,
            1.0,
            &start,
            &Wrench::default(),
            |_, _| {},
        );
        s.plant.q - start.q
    };
    let droop = settle(&rig);
    let q = start.q + droop;
    let dg = rig.plant.dynamics.gravity_torque(&q) - rig.controller.model.gravity_torque(&q);
    let stiffness =
        rig.controller.model.mass_matrix(&q) * nalgebra::Matrix3::from_diagonal(&rig.controller.kp);
    // e = q_t - q: the arm sits below the target by the predicted amount.
    let predicted = -stiffness.lu().solve(&dg).unwrap();
    println!(
        "droop {:?} mrad, predicted {:?} mrad",
        droop * 1e3,
        predicted * 1e3
    );
    for i in 0..3 {
        let res = rig.encoders[i].resolution();
        assert!(
            (droop[i] - predicted[i]).abs() < 2.0 * res + 0.02 * predicted[i].abs(),
            "joint {i}"
        );
    }
    assert!(
        droop[1].abs() > 5.0 * rig.encoders[1].resolution(),
        "the mismatch shows: {droop}"
    );
    let held = settle(&heavier(true));
    for i in 0..3 {
        assert!(
            held[i].abs() < 2.0 * rig.encoders[i].resolution(),
            "joint {i} with ki: {}",
            held[i]
        );
    }
}

/// A rig whose transducer carries a foot of `mass` (its centre 40 mm along the EE axis,
/// `m L^2/12` with L = 40 mm about it) under the slowed-down experiment's stiff servo
/// (400 Hz wrist), the attachment's load removed as `compensation` says.
fn rig_with_foot(mass: f64, compensation: i32) -> Rig {
    Manipulator::rig_with(|v, s| {
        s[v.ft_attachment_mass] = mass;
        s[v.ft_attachment_cx] = 0.04;
        s[v.ft_attachment_inertia] = mass * 0.04 * 0.04 / 12.0;
        s[v.ft_compensation] = compensation;
        let w = 2.0 * std::f64::consts::PI * 400.0;
        s[v.joints[2].kp] = w * w;
        s[v.joints[2].kd] = 2.0 * w;
    })
    .unwrap()
}

/// The transducer reads the foot's weight (a 20 g foot here, so that the weight is
/// some ten ADC steps): zeroed with the EE axis at `r0`, then
/// held at `r1`, the zeroed reading's mean over 1 s of the hold (the servo's dither
/// averages out) is the weight's change in the sensor frame, `m g (sin r0 - sin r1,
/// cos r0 - cos r1)` for (fx, fz) and `m g cx (cos r1 - cos r0)` about the wrist,
/// within an ADC step (the difference of two rounded readings of a constant, on a
/// channel the dither hardly moves); with gravity compensation the filtered reading's
/// mean is 0 within one.
#[test]
fn the_transducer_reads_the_foots_weight_and_the_rig_removes_it() {
    let (m, g, cx) = (0.020, 9.81, 0.04);
    for compensation in [0, 1] {
        let rig = rig_with_foot(m, compensation);
        let start = rig.target(&Pose::new(0.0, 0.0, 0.0), &Pose::default());
        let mut s = rig.start(&start.q, &pose_of(&rig, &start.q), &Wrench::default(), 0.0);
        let mut turned = start.q;
        turned[2] += 0.5;
        let (r0, r1) = (start.q[1] + start.q[2], turned[1] + turned[2]);
        let target = hold(turned);
        let mut t = 0.0;
        // Let the turn settle, then average over 0.2 s.
        run(
            &rig,
            &mut s,
            &mut t,
            0.1,
            &target,
            &Wrench::default(),
            |_, _| {},
        );
        let (mut raw, mut filtered, mut n) = ([0.0; 3], [0.0; 3], 0.0);
        run(
            &rig,
            &mut s,
            &mut t,
            1.0,
            &target,
            &Wrench::default(),
            |_, s| {
                for i in 0..3 {
                    raw[i] += s.ft_raw[i];
                    filtered[i] += s.ft_filtered[i];
                }
                n += 1.0;
            },
        );
        let (raw, filtered) = (raw.map(|x| x / n), filtered.map(|x| x / n));
        let weight = [
            m * g * (r0.sin() - r1.sin()),
            m * g * (r0.cos() - r1.cos()),
            m * g * cx * (r1.cos() - r0.cos()),
        ];
        let lsb = [0, 1, 2].map(|i| rig.adc[i].lsb());
        println!(
            "compensation {compensation}: mean raw {raw:?}, filtered {filtered:?}, weight {weight:?}, lsb {lsb:?}"
        );
        for i in 0..3 {
            assert!(
                (raw[i] - weight[i]).abs() < lsb[i],
                "axis {i}: {raw:?} vs {weight:?}"
            );
            let expected = if compensation == 0 { weight[i] } else { 0.0 };
            assert!(
                (filtered[i] - expected).abs() < lsb[i],
                "axis {i}: {filtered:?}"
            );
        }
    }
}

/// In the air, held still, with the paper's 3 g foot: the stiff wrist servo dithers at its encoder's resolution
/// (1.5 mrad a count) and the transducer reads the foot's inertia in that dither; the
/// rig's model of the foot (`gravity_and_inertia`: the acceleration its dynamics give
/// for the motor torques) removes most of it, down to the level of a rig without a
/// foot, where gravity compensation alone leaves it.
#[test]
fn the_rig_removes_the_foots_inertia_in_the_servos_dither() {
    let rms_of = |rig: &Rig| {
        let q = rig.target(&Pose::new(0.01, -0.01, 0.2), &Pose::default()).q;
        let mut s = rig.start(&q, &pose_of(rig, &q), &Wrench::default(), 0.0);
        let mut t = 0.0;
        let (mut sum, mut n) = (0.0, 0.0);
        run(
            rig,
            &mut s,
            &mut t,
            0.3,
            &hold(q),
            &Wrench::default(),
            |t, s| {
                if t > 0.05 {
                    sum += s.ft_filtered[0].powi(2) + s.ft_filtered[1].powi(2);
                    n += 1.0;
                }
            },
        );
        (sum / n).sqrt()
    };
    let bare = rms_of(
        &Manipulator::rig_with(|v, s| {
            let w = 2.0 * std::f64::consts::PI * 400.0;
            s[v.joints[2].kp] = w * w;
            s[v.joints[2].kd] = 2.0 * w;
        })
        .unwrap(),
    );
    let [none, gravity, inertia] = [0, 1, 2].map(|c| rms_of(&rig_with_foot(0.003, c)));
    println!(
        "felt force RMS in the air: no foot {bare:.4} N, foot uncompensated {none:.4}, gravity {gravity:.4}, gravity and inertia {inertia:.4}"
    );
    assert!(
        none > 3.0 * bare.max(1e-3),
        "the dither shows: {none} vs {bare}"
    );
    assert!(
        gravity > 0.5 * none,
        "gravity alone leaves it: {gravity} vs {none}"
    );
    assert!(
        inertia < 0.3 * none,
        "the model removes it: {inertia} vs {none}"
    );
}

/// The foot is part of the end-effector: one that outweighs it is refused, naming both.
#[test]
fn an_attachment_heavier_than_the_end_effector_is_refused() {
    let e = Manipulator::rig_with(|v, s| s[v.ft_attachment_mass] = 0.05).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the foot attachment (ft.attachment_mass 0.05 kg, 8.000e-5 kg.m2 about the wrist axis) is part of the end-effector and cannot outweigh it (ee.mass 0.04 kg, ee.inertia 5.000e-5 kg.m2): lower the attachment or raise ee.mass/ee.inertia"
    );
}
