//! Manipulator step rate (`cargo bench -p fmu-manipulator`).
//!
//! One communication step of 100 us at the default 10 kHz control rate: one control
//! tick (encoders, velocity filter, computed torque, F/T sample, the step-invariant
//! Bessel filter's 4x4 update per channel, the tracking statistics)
//! and its 10 plant RK4 substeps (each stage: M, G, drag, Jacobian, Cholesky), plus
//! the step's inverse kinematics. Two figures:
//! * `rig`: `Rig::advance` directly (the physics, as a robot emulator links it);
//! * `fmu`: `Instance::do_step` through the kit (state machine, checks, outputs).
//!
//! The baseline, measured in the same run (interleaved, median of repeats, since the
//! machine is shared): a bare RK4 of a 3-DoF linear system `qdd = -K q - C qd` with
//! the same 10 substeps per step. Figures are ratios against it.

use std::hint::black_box;
use std::time::Instant;

use fmu_kit::testing::Harness;
use manipulator::Manipulator;
use manipulator::kinematics::{Pose, Wrench};
use nalgebra::{Matrix3, Vector3};

const STEP: f64 = 1e-4;
const SUBSTEPS: usize = 10;
const STEPS: usize = 20_000;
const REPEATS: usize = 7;

fn baseline() -> f64 {
    let k = Matrix3::from_diagonal(&Vector3::new(3.5e4, 3.5e4, 3.5e4));
    let c = Matrix3::from_diagonal(&Vector3::new(377.0, 377.0, 377.0));
    let f = |q: &Vector3<f64>, v: &Vector3<f64>| (*v, -(k * q) - c * v);
    let (mut q, mut v) = (Vector3::new(0.01, -0.02, 0.03), Vector3::zeros());
    let dt = STEP / SUBSTEPS as f64;
    let t = Instant::now();
    for _ in 0..STEPS {
        for _ in 0..SUBSTEPS {
            let k1 = f(&q, &v);
            let k2 = f(&(q + k1.0 * (dt / 2.0)), &(v + k1.1 * (dt / 2.0)));
            let k3 = f(&(q + k2.0 * (dt / 2.0)), &(v + k2.1 * (dt / 2.0)));
            let k4 = f(&(q + k3.0 * dt), &(v + k3.1 * dt));
            q += (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0) * (dt / 6.0);
            v += (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1) * (dt / 6.0);
        }
        black_box((&q, &v));
    }
    t.elapsed().as_secs_f64() / STEPS as f64
}

fn rig() -> f64 {
    let rig = Manipulator::rig_with(|_, _| {}).unwrap();
    let target = Pose::new(0.002, -0.003, 0.1);
    let rate = Pose::new(0.01, 0.0, 0.0);
    let contact = Wrench {
        fx: 0.5,
        fz: 3.0,
        my: 0.0,
    };
    let start = rig.target(&Pose::default(), &Pose::default());
    let mut s = rig.start(&start.q, &Pose::default(), &contact, 0.0);
    let t = Instant::now();
    let mut time = 0.0;
    for _ in 0..STEPS {
        let solution = rig.target(black_box(&target), black_box(&rate));
        rig.advance(&mut s, time, STEP, &solution, black_box(&target), &contact);
        time += STEP;
        black_box(&s);
    }
    t.elapsed().as_secs_f64() / STEPS as f64
}

fn fmu() -> f64 {
    let mut h = Harness::<Manipulator>::new("bench");
    h.initialize(0.0, &[]);
    let v = h.vars();
    h.set(v.target.b, -0.003);
    h.set(v.contact.b, 3.0);
    let t = Instant::now();
    for _ in 0..STEPS {
        let now = h.instance.time();
        black_box(h.instance.do_step(now, STEP, false));
    }
    t.elapsed().as_secs_f64() / STEPS as f64
}

fn median(mut x: Vec<f64>) -> f64 {
    x.sort_by(|a, b| a.partial_cmp(b).unwrap());
    x[x.len() / 2]
}

fn main() {
    let (mut b, mut r, mut f) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..REPEATS {
        b.push(baseline());
        r.push(rig());
        f.push(fmu());
    }
    let (b, r, f) = (median(b), median(r), median(f));
    println!(
        "manipulator steps of {} us ({} RK4 substeps, 1 control tick), median of {REPEATS} x {STEPS}:",
        STEP * 1e6,
        SUBSTEPS
    );
    println!(
        "  baseline (bare RK4, 3-DoF linear): {:8.3} us/step  {:10.0} steps/s",
        b * 1e6,
        1.0 / b
    );
    println!(
        "  rig (Rig::advance + IK):           {:8.3} us/step  {:10.0} steps/s  {:6.1}x baseline  {:6.1}x real time",
        r * 1e6,
        1.0 / r,
        r / b,
        STEP / r
    );
    println!(
        "  fmu (Instance::do_step):           {:8.3} us/step  {:10.0} steps/s  {:6.1}x baseline  {:6.1}x real time",
        f * 1e6,
        1.0 / f,
        f / b,
        STEP / f
    );
}
