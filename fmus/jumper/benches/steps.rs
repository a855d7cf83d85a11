//! Jumper speed benchmark (`cargo bench -p fmu-jumper --bench steps`).
//!
//! The representative state: the jump protocol of the FMU tests (spring-damper
//! ground under the tip, closed every 0.1 ms; all `u` = 1 from 0.05 s) run with
//! RK4 to 0.09 s, mid push-off: the muscles active, the foot loaded on the ground.
//! From there, with the inputs (u and the ground force at that instant) held:
//!
//! 1. RK4 model steps per second at the 10 us internal step,
//!    a. through the physics API (`dynamics::Jumper::rk4_step` in a loop, and
//!    `dynamics::Jumper::advance` over 1 ms),
//!    b. through the FMU's `do_step` (`fmu_kit::testing::Harness`, solver 1),
//!    communication steps of 0.1 ms = 10 internal steps;
//! 2. the cost of one CVODE communication step of 1 ms (solver 0), through the
//!    physics API (`advance_cvode`, one `cvode::Cvode` reused as the FMU does) and
//!    through `do_step`;
//! 3. a baseline measured in the same run: classic RK4 of a trivial linear 16-state
//!    ODE (eight harmonic oscillators) with the same loop structure (`SVector<f64, 16>`
//!    stages, four derivative calls, blocks of 100 steps from the same start).
//!
//! Every timed block restarts from the representative state (the FMU through
//! `fmi2SetFMUstate`, outside the timing), so all repetitions do the same work. The
//! measurements are interleaved, repeated, and the median is reported, absolute and
//! as a ratio to the baseline (the machines are shared and noisy). See
//! docs/benchmarks.md.

use std::hint::black_box;
use std::time::{Duration, Instant};

use fmu_kit::Status;
use fmu_kit::testing::Harness;
use jumper::dynamics::{Inputs, Jumper as Physics, N, State};
use jumper::{Jumper, SOLVER_CVODE, SOLVER_RK4, Vars};
use nalgebra::{SVector, Vector4};

/// RK4 internal step (s).
const DT: f64 = 1e-5;
/// Internal steps per timed block (1 ms).
const BLOCK: usize = 100;
/// Blocks per repetition of the RK4 measurements.
const BLOCKS: usize = 200;
/// CVODE 1 ms steps per repetition.
const CVODE_STEPS: usize = 40;
/// Repetitions (median taken).
const REPEATS: usize = 9;
/// Time of the representative state (s), mid push-off (take-off is at 0.148 s).
const T_SNAP: f64 = 0.09;

/// Aim (the target): RK4 model steps per second at 10 us.
const AIM_STEPS_PER_SECOND: f64 = 1.5e6;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn fmu(solver: i32) -> (Harness<Jumper>, Vars) {
    let mut h = Harness::<Jumper>::new("jumper");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        h.instance
            .set_integer(&[v.solver.value_reference()], &[solver]),
        Status::Ok
    );
    assert!(h.instance.exit_initialization_mode() <= Status::Warning);
    (h, v)
}

/// The jump protocol of tests/fmu.rs up to `T_SNAP`, then the inputs set for the
/// held step: returns the instance there and the inputs.
fn protocol(solver: i32) -> (Harness<Jumper>, Vars, Inputs) {
    let (mut h, v) = fmu(solver);
    let mut t: f64 = 0.0;
    let mut input = Inputs::default();
    loop {
        let (z, vz) = (h.get(v.tip_z), h.get(v.tip_vz));
        let (x, vx) = (h.get(v.tip_x), h.get(v.tip_vx));
        let (fx, fz) = if z < 0.0 {
            (-2e3 * x - 20.0 * vx, (-2e3 * z - 20.0 * vz).max(0.0))
        } else {
            (0.0, 0.0)
        };
        h.set(v.tip_fx, fx);
        h.set(v.tip_fz, fz);
        let u = if t >= 0.05 - 1e-9 { 1.0 } else { 0.0 };
        for j in v.joints {
            h.set(j.u, u);
        }
        input.u = [u; 3];
        input.wrench.fx = fx;
        input.wrench.fz = fz;
        if t >= T_SNAP - 1e-9 {
            return (h, v, input);
        }
        h.step(1e-4);
        t += 1e-4;
    }
}

/// The integrated state as the FMU's outputs hold it.
fn state_of(h: &mut Harness<Jumper>, v: &Vars) -> State {
    let j = v.joints;
    State {
        q: Vector4::new(
            h.get(v.body_height),
            h.get(j[0].angle),
            h.get(j[1].angle),
            h.get(j[2].angle),
        ),
        qd: Vector4::new(
            h.get(v.body_vz),
            h.get(j[0].rate),
            h.get(j[1].rate),
            h.get(j[2].rate),
        ),
        activation: j.map(|j| h.get(j.activation)),
        work: j.map(|j| h.get(j.work)),
        contact_work: h.get(v.contact_work),
        limit_work: h.get(v.limit_work),
    }
}

/// Baseline: RK4 of eight harmonic oscillators, `SVector` stages as in the
/// jumper's `rk4_step`.
fn baseline_derivative(x: &SVector<f64, N>, w2: &[f64; 8]) -> SVector<f64, N> {
    let mut d = SVector::<f64, N>::zeros();
    for i in 0..8 {
        d[2 * i] = x[2 * i + 1];
        d[2 * i + 1] = -w2[i] * x[2 * i];
    }
    d
}

fn baseline_step(x: &SVector<f64, N>, w2: &[f64; 8], dt: f64) -> SVector<f64, N> {
    let k1 = baseline_derivative(x, w2);
    let k2 = baseline_derivative(&(x + k1 * (0.5 * dt)), w2);
    let k3 = baseline_derivative(&(x + k2 * (0.5 * dt)), w2);
    let k4 = baseline_derivative(&(x + k3 * dt), w2);
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

/// Seconds per step of the baseline.
fn time_baseline() -> f64 {
    let w2 = black_box([1e4, 2e4, 3e4, 4e4, 5e4, 6e4, 7e4, 8e4]);
    let x0 = black_box(SVector::<f64, N>::from_fn(|i, _| 1.0 / (1.0 + i as f64)));
    let dt = black_box(DT);
    let start = Instant::now();
    for _ in 0..BLOCKS {
        let mut x = x0;
        for _ in 0..BLOCK {
            x = baseline_step(&x, &w2, dt);
        }
        black_box(x);
    }
    start.elapsed().as_secs_f64() / (BLOCKS * BLOCK) as f64
}

/// Seconds per step of `rk4_step` in a loop.
fn time_rk4_step(p: &Physics, s0: &State, input: &Inputs) -> f64 {
    let start = Instant::now();
    for _ in 0..BLOCKS {
        let mut s = black_box(*s0);
        for _ in 0..BLOCK {
            s = p.rk4_step(&s, input, black_box(DT)).unwrap();
        }
        black_box(s);
    }
    start.elapsed().as_secs_f64() / (BLOCKS * BLOCK) as f64
}

/// Seconds per step of `advance` over 1 ms.
fn time_advance(p: &Physics, s0: &State, input: &Inputs) -> f64 {
    let start = Instant::now();
    for _ in 0..BLOCKS {
        let s = p
            .advance(black_box(s0), input, BLOCK as f64 * DT, black_box(DT))
            .unwrap();
        black_box(s);
    }
    start.elapsed().as_secs_f64() / (BLOCKS * BLOCK) as f64
}

/// Seconds per internal step through `do_step` (0.1 ms communication steps).
fn time_fmu_rk4(h: &mut Harness<Jumper>, snap: &fmu_kit::instance::Snapshot<Jumper>) -> f64 {
    let mut busy = Duration::ZERO;
    let comm = BLOCK / 10;
    for _ in 0..BLOCKS {
        assert_eq!(h.instance.set_fmu_state(snap), Status::Ok);
        let start = Instant::now();
        for _ in 0..comm {
            let t = h.instance.time();
            let st = h.instance.do_step(t, 1e-4, true);
            debug_assert_eq!(st, Status::Ok);
            black_box(st);
        }
        busy += start.elapsed();
    }
    busy.as_secs_f64() / (BLOCKS * BLOCK) as f64
}

/// Seconds per 1 ms CVODE step through the physics API, and the stats of one.
fn time_cvode(
    p: &Physics,
    s0: &State,
    input: &Inputs,
    c: &mut cvode::Cvode,
) -> (f64, cvode::Stats) {
    let mut stats = cvode::Stats::default();
    let start = Instant::now();
    for _ in 0..CVODE_STEPS {
        let (s, st) = p.advance_cvode(black_box(s0), input, 1e-3, c).unwrap();
        black_box(s);
        stats = st;
    }
    (start.elapsed().as_secs_f64() / CVODE_STEPS as f64, stats)
}

/// Seconds per 1 ms CVODE step through `do_step`.
fn time_fmu_cvode(h: &mut Harness<Jumper>, snap: &fmu_kit::instance::Snapshot<Jumper>) -> f64 {
    let mut busy = Duration::ZERO;
    for _ in 0..CVODE_STEPS {
        assert_eq!(h.instance.set_fmu_state(snap), Status::Ok);
        let start = Instant::now();
        let t = h.instance.time();
        let st = h.instance.do_step(t, 1e-3, true);
        busy += start.elapsed();
        assert_eq!(st, Status::Ok);
    }
    busy.as_secs_f64() / CVODE_STEPS as f64
}

fn main() {
    let p = Physics::default();
    let (mut rk4_fmu, v, input) = protocol(SOLVER_RK4);
    let s0 = state_of(&mut rk4_fmu, &v);
    let rk4_snap = rk4_fmu.instance.get_fmu_state().expect("fmi2GetFMUstate");
    let (mut cvode_fmu, _, cvode_input) = protocol(SOLVER_CVODE);
    let cvode_snap = cvode_fmu.instance.get_fmu_state().expect("fmi2GetFMUstate");

    // The state is the one meant: in contact, muscles active, inside the limits.
    let limits = p.limit_torques(&s0);
    println!(
        "representative state (t = {T_SNAP} s, RK4 protocol): q = [{:.4} m, {:.2}, {:.2}, {:.2} deg], qd = [{:.3} m/s, {:.2}, {:.2}, {:.2} rad/s], a = [{:.3}, {:.3}, {:.3}], tip force ({:.3}, {:.3}) N, limit torques {:?}",
        s0.q[0],
        s0.q[1].to_degrees(),
        s0.q[2].to_degrees(),
        s0.q[3].to_degrees(),
        s0.qd[0],
        s0.qd[1],
        s0.qd[2],
        s0.qd[3],
        s0.activation[0],
        s0.activation[1],
        s0.activation[2],
        input.wrench.fx,
        input.wrench.fz,
        limits
    );
    assert!(input.wrench.fz > 1.0 && s0.activation.iter().all(|&a| a > 0.5));

    // The FMU and the physics API do the same work: 1 ms from the state agrees.
    let via_api = p.advance(&s0, &input, 1e-3, DT).unwrap();
    assert_eq!(rk4_fmu.instance.set_fmu_state(&rk4_snap), Status::Ok);
    for _ in 0..10 {
        rk4_fmu.step(1e-4);
    }
    let via_fmu = state_of(&mut rk4_fmu, &v);
    assert!(
        (via_api.q - via_fmu.q).amax() < 1e-12 && (via_api.qd - via_fmu.qd).amax() < 1e-9,
        "{via_api:?} vs {via_fmu:?}"
    );

    let mut c = cvode::Cvode::new(N, 1e-6, 1e-8, None).unwrap();
    c.set_max_num_steps(100_000).unwrap();

    // Warm-up.
    time_baseline();
    time_rk4_step(&p, &s0, &input);
    time_fmu_rk4(&mut rk4_fmu, &rk4_snap);
    time_cvode(&p, &s0, &cvode_input, &mut c);

    let (mut base, mut step, mut adv, mut fmu_rk4, mut cv, mut fmu_cv) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut stats = cvode::Stats::default();
    for _ in 0..REPEATS {
        base.push(time_baseline());
        step.push(time_rk4_step(&p, &s0, &input));
        adv.push(time_advance(&p, &s0, &input));
        fmu_rk4.push(time_fmu_rk4(&mut rk4_fmu, &rk4_snap));
        let (t, st) = time_cvode(&p, &s0, &cvode_input, &mut c);
        cv.push(t);
        stats = st;
        fmu_cv.push(time_fmu_cvode(&mut cvode_fmu, &cvode_snap));
    }
    let spread = |v: &[f64]| {
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = v.iter().cloned().fold(0.0, f64::max);
        (lo, hi)
    };
    let base_m = median(base.clone());
    println!();
    println!("{REPEATS} repetitions, medians; ratio = time / baseline time (lower is faster)");
    println!(
        "{:<44} {:>12} {:>14} {:>10} {:>22}",
        "measurement", "ns/step", "steps/s", "ratio", "range ns/step"
    );
    let row = |name: &str, v: &[f64]| {
        let m = median(v.to_vec());
        let (lo, hi) = spread(v);
        println!(
            "{:<44} {:>12.1} {:>14.0} {:>10.2} {:>10.1} .. {:>9.1}",
            name,
            m * 1e9,
            1.0 / m,
            m / base_m,
            lo * 1e9,
            hi * 1e9
        );
        m
    };
    row("baseline: RK4 of a linear 16-state ODE", &base);
    let m_step = row("RK4 10 us: rk4_step loop (physics API)", &step);
    let m_adv = row("RK4 10 us: advance 1 ms (physics API)", &adv);
    let m_fmu = row("RK4 10 us: FMU do_step 0.1 ms (per internal)", &fmu_rk4);
    println!();
    let cv_m = median(cv.clone());
    let fmu_cv_m = median(fmu_cv.clone());
    println!(
        "{:<44} {:>12} {:>14} {:>22}",
        "CVODE (rtol 1e-6, atol 1e-8)", "us/1 ms step", "ratio", "range us"
    );
    for (name, v, m) in [
        ("CVODE 1 ms: advance_cvode (physics API)", &cv, cv_m),
        ("CVODE 1 ms: FMU do_step", &fmu_cv, fmu_cv_m),
    ] {
        let (lo, hi) = spread(v);
        println!(
            "{:<44} {:>12.1} {:>14.0} {:>10.1} .. {:>9.1}",
            name,
            m * 1e6,
            m / base_m,
            lo * 1e6,
            hi * 1e6
        );
    }
    println!(
        "CVODE per 1 ms step: {} internal steps, {} RHS evaluations + {} for the Jacobian ({} Jacobians), {} Newton iterations, {} error-test failures",
        stats.steps,
        stats.rhs_evals,
        stats.jacobian_rhs_evals,
        stats.jacobian_evals,
        stats.nonlinear_iterations,
        stats.error_test_failures
    );
    println!();
    for (name, m) in [
        ("rk4_step loop", m_step),
        ("advance", m_adv),
        ("FMU do_step", m_fmu),
    ] {
        let rate = 1.0 / m;
        println!(
            "aim {:.1} M RK4 steps/s ({name}): {:.2} M steps/s, {}",
            AIM_STEPS_PER_SECOND / 1e6,
            rate / 1e6,
            if rate >= AIM_STEPS_PER_SECOND {
                "met"
            } else {
                "missed"
            }
        );
    }
}
