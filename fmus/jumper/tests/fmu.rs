//! The FMU through the kit's instance (as its C functions drive it): initial
//! state, muscles, joint limits, step splitting, FMU-state round trips.

use fmu_kit::Status;
use fmu_kit::testing::Harness;
use jumper::{Jumper, Vars};
use muscle::{Hill, StateDependent};

const DEG: f64 = std::f64::consts::PI / 180.0;

const CVODE: i32 = jumper::SOLVER_CVODE;
const RK4: i32 = jumper::SOLVER_RK4;

/// The jumper with its default integrator (CVODE).
fn fmu(parameters: &[(&str, f64)]) -> (Harness<Jumper>, Vars) {
    fmu_with(CVODE, parameters)
}

fn fmu_with(solver: i32, parameters: &[(&str, f64)]) -> (Harness<Jumper>, Vars) {
    let mut h = Harness::<Jumper>::new("jumper");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        h.instance
            .set_integer(&[v.solver.value_reference()], &[solver]),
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

/// Every Real of the model, as bits.
fn snapshot(h: &mut Harness<Jumper>) -> Vec<u64> {
    let n = h.instance.table().variables().len() as u32;
    let vrs: Vec<u32> = (0..n)
        .filter(|&vr| {
            h.instance.table().get(vr).unwrap().base_type == fmu_kit::variables::BaseType::Real
        })
        .collect();
    let mut out = vec![0.0; vrs.len()];
    assert_eq!(h.instance.get_real(&vrs, &mut out), Status::Ok);
    out.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn initial_state_puts_the_tip_under_the_hip_at_tip_height0() {
    for tip_height0 in [0.0, 0.0123] {
        let (mut h, v) = fmu(&[("tip_height0", tip_height0)]);
        let hip = h.get(v.initial_hip_angle);
        assert!((hip / DEG - 36.39).abs() < 0.01, "{}", hip / DEG);
        assert_eq!(h.get(v.joints[0].angle), hip);
        assert_eq!(h.get(v.joints[1].angle), 135.0 * DEG);
        assert_eq!(h.get(v.joints[2].angle), 135.0 * DEG);
        assert!(h.get(v.tip_x).abs() < 1e-15);
        assert!((h.get(v.tip_z) - tip_height0).abs() < 1e-15);
        assert!(
            (h.get(v.tip_pitch) - hip).abs() < 1e-15,
            "phi3 = q_hip here"
        );
        assert_eq!(h.get(v.potential_energy), 0.0);
        assert_eq!(h.get(v.kinetic_energy), 0.0);
        assert_eq!(h.get(v.apex), h.get(v.com_z));
    }
}

#[test]
fn full_activation_follows_a1_and_the_force_is_a_fv1_fmax() {
    // RK4 at 10 us matches the 1 us reference to 1e-9; CVODE (rtol 1e-6, atol 1e-8)
    // to a few times its tolerance (the global error over 30 restarted 1 ms steps:
    // each restart begins at order 1; measured printed below).
    for (solver, tol) in [(RK4, 1e-9), (CVODE, 1e-5)] {
        full_activation_follows_a1(solver, tol);
    }
}

fn full_activation_follows_a1(solver: i32, tol: f64) {
    let (mut h, v) = fmu_with(solver, &[("gravity", 0.0)]);
    let knee = v.joints[1];
    h.set(knee.u, 1.0);
    let a1 = StateDependent::default();
    let fv1 = Hill::default();
    let mut a = 0.0;
    let mut extended = false;
    let mut worst = 0.0f64;
    for _ in 0..30 {
        h.step(1e-3);
        // The reference: A1 integrated independently with 1 us RK4 steps.
        for _ in 0..1000 {
            a = a1.step_rk4(1.0, a, 1e-6);
        }
        let act = h.get(knee.activation);
        worst = worst.max((act - a).abs());
        assert!((act - a).abs() < tol, "solver {solver}: {act} vs {a}");
        let rate = h.get(knee.rate);
        let v_s = -0.008 * rate / 0.060;
        assert!((h.get(knee.shortening_velocity) - v_s).abs() < 1e-12);
        let f = act * fv1.gain(v_s) * 50.0;
        assert!((h.get(knee.force) - f).abs() < 1e-9 * 50.0);
        assert!((h.get(knee.power) - f * v_s * 0.060).abs() < 1e-9);
        extended |= rate < 0.0;
    }
    eprintln!("activation (solver {solver}): worst error {worst:.2e} vs the 1 us RK4 reference");
    assert!(
        extended,
        "the knee extensor extends the knee (its angle decreases)"
    );
    assert!(h.get(v.joints[1].angle) < 135.0 * DEG);
    assert!(h.get(knee.work) > 0.0 && h.get(v.muscle_work) == h.get(knee.work));
}

/// The knee, driven by its extensor at full activation into its 0 limit and held
/// there: the static penetration is fmax r0 / k (0.4 mN.m / 1000 = 0.023 deg);
/// the impact overshoots more, measured here.
#[test]
fn knee_held_at_full_force_against_its_limit_penetrates_under_1_deg() {
    let (mut h, v) = fmu(&[
        ("gravity", 0.0),
        ("initial.knee_angle", 20.0 * DEG),
        ("initial.ankle_angle", 20.0 * DEG),
    ]);
    let knee = v.joints[1];
    h.set(knee.u, 1.0);
    let mut deepest = 0.0f64;
    for _ in 0..3000 {
        h.step(1e-4);
        deepest = deepest.max(-h.get(knee.angle));
    }
    let held = -h.get(knee.angle);
    eprintln!(
        "knee against its limit: deepest {:.4} deg, held {:.5} deg",
        deepest / DEG,
        held / DEG
    );
    assert!(deepest < 1.0 * DEG, "deepest {} deg", deepest / DEG);
    assert!(held > 0.0 && held < 1.0 * DEG);
    // Held still: the limit balances the isometric force.
    assert!(h.get(knee.rate).abs() < 1e-3);
    let expected = 50.0 * 0.008 / 1000.0;
    assert!(
        (held - expected).abs() < 0.05 * expected,
        "{held} vs {expected}"
    );
}

#[test]
fn communication_steps_of_any_size_split_into_internal_steps() {
    // 1 ms as 100 steps of 10 us in one doStep, or in pieces of 3 and 7 us... the
    // same internal steps give the same result when the pieces are whole steps.
    let (mut a, v) = fmu_with(RK4, &[]);
    let (mut b, _) = fmu_with(RK4, &[]);
    for m in 0..3 {
        a.set(v.joints[m].u, 1.0);
        b.set(v.joints[m].u, 1.0);
    }
    a.step(1e-3);
    for _ in 0..10 {
        b.step(1e-4);
    }
    let da = a.get(v.body_height) - b.get(v.body_height);
    assert!(da.abs() < 1e-12, "{da}");
    // An odd step (1.234 internal steps) ends exactly at t + h and close to the
    // evenly stepped result.
    let (mut c, _) = fmu_with(RK4, &[]);
    let (mut d, _) = fmu_with(RK4, &[]);
    for _ in 0..81 {
        c.step(1.234e-5);
    }
    d.step(81.0 * 1.234e-5);
    assert!((c.instance.time() - 81.0 * 1.234e-5).abs() < 1e-15);
    assert!((c.get(v.body_height) - d.get(v.body_height)).abs() < 1e-10);
}

#[test]
fn cvode_communication_steps_of_any_size_agree_to_the_tolerance() {
    let (mut a, v) = fmu_with(CVODE, &[]);
    let (mut b, _) = fmu_with(CVODE, &[]);
    let (mut c, _) = fmu_with(CVODE, &[]);
    for m in 0..3 {
        for h in [&mut a, &mut b, &mut c] {
            h.set(v.joints[m].u, 1.0);
        }
    }
    a.step(1e-2);
    for _ in 0..100 {
        b.step(1e-4);
    }
    for _ in 0..81 {
        c.step(1.234e-4);
    }
    c.step(1e-2 - 81.0 * 1.234e-4);
    assert!((c.instance.time() - 1e-2).abs() < 1e-15);
    let (za, zb, zc) = (
        a.get(v.body_height),
        b.get(v.body_height),
        c.get(v.body_height),
    );
    eprintln!(
        "cvode 10 ms: one step vs 100 vs 82: {:.2e}, {:.2e} m",
        za - zb,
        zc - zb
    );
    assert!(
        (za - zb).abs() < 1e-7 && (zc - zb).abs() < 1e-7,
        "{za} {zb} {zc}"
    );
}

/// A drive with changing inputs: excitations and a tip wrench.
fn drive(h: &mut Harness<Jumper>, v: &Vars, from: usize, steps: usize) -> Vec<Vec<u64>> {
    (from..from + steps)
        .map(|i| {
            let t = i as f64 * 1e-4;
            h.set(v.joints[0].u, if t > 0.005 { 1.0 } else { 0.0 });
            h.set(v.joints[1].u, 0.5 + 0.5 * (300.0 * t).sin());
            h.set(v.joints[2].u, (t * 40.0).min(1.0));
            h.set(v.tip_fz, 3.0 * (1.0 + (200.0 * t).cos()));
            h.set(v.tip_fx, -0.5);
            h.set(v.tip_my, 0.01);
            h.step(1e-4);
            snapshot(h)
        })
        .collect()
}

#[test]
fn fmu_state_round_trips_continue_identically() {
    // CVODE is re-initialised at every step, so its whole state is the FMU's.
    for solver in [CVODE, RK4] {
        fmu_state_round_trip(solver);
    }
}

#[test]
fn a_rolled_back_cvode_step_repeats_bit_identically() {
    let (mut h, v) = fmu_with(CVODE, &[("tip_height0", 0.01)]);
    drive(&mut h, &v, 0, 50);
    let state = h.instance.get_fmu_state().unwrap();
    h.set(v.tip_fz, 2.0);
    h.step(1e-3);
    let first = snapshot(&mut h);
    assert_eq!(h.instance.set_fmu_state(&state), Status::Ok);
    // A different trial step in between (as an iterative master does).
    h.set(v.tip_fz, 5.0);
    h.step(5e-4);
    assert_eq!(h.instance.set_fmu_state(&state), Status::Ok);
    h.set(v.tip_fz, 2.0);
    h.step(1e-3);
    assert_eq!(snapshot(&mut h), first);
}

fn fmu_state_round_trip(solver: i32) {
    let (mut h, v) = fmu_with(solver, &[("tip_height0", 0.01)]);
    drive(&mut h, &v, 0, 200);
    let state = h.instance.get_fmu_state().unwrap();
    let bytes = h
        .instance
        .serialize_fmu_state("fmi2SerializeFMUstate", &state)
        .unwrap();
    let first = drive(&mut h, &v, 200, 300);
    assert_eq!(h.instance.set_fmu_state(&state), Status::Ok);
    assert_eq!(drive(&mut h, &v, 200, 300), first, "in memory");
    let restored = h.instance.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(h.instance.set_fmu_state(&restored), Status::Ok);
    assert_eq!(drive(&mut h, &v, 200, 300), first, "serialized");
    // Another instance with another start height takes the potential reference too.
    let (mut other, _) = fmu_with(solver, &[("tip_height0", 0.05)]);
    let restored = other.instance.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(other.instance.set_fmu_state(&restored), Status::Ok);
    assert_eq!(
        drive(&mut other, &v, 200, 300),
        first,
        "in another instance"
    );
}

#[test]
fn a_segment_shorter_than_its_capsule_is_refused_with_the_names() {
    // With the caps beyond the joints (the default) a 15 mm foot is a capsule of
    // 35 mm tip to tip and is accepted; with the caps inside the joints it is
    // shorter than its two caps.
    for (capsules, accepted) in [(0, true), (1, false)] {
        let mut h = Harness::<Jumper>::new("jumper");
        let v = h.vars();
        assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
        assert_eq!(
            h.instance
                .set_real(&[v.segment_length[2].value_reference()], &[0.015]),
            Status::Ok
        );
        assert_eq!(
            h.instance
                .set_integer(&[v.capsules.value_reference()], &[capsules]),
            Status::Ok
        );
        let status = h.instance.exit_initialization_mode();
        if accepted {
            assert_eq!(status, Status::Ok, "{:?}", h.problems());
            continue;
        }
        assert_eq!(status, Status::Error);
        assert_eq!(
            h.problems(),
            [
                "fmi2ExitInitializationMode: initialization failed: foot.length 0.015 m is shorter than two segment_radius (0.01 m): with capsules = within_joints the capsule of a segment spans its length; lengthen the segment, reduce segment_radius or put the caps beyond the joints (capsules = beyond_joints)"
            ],
        );
    }
}

/// The jump protocol (docs/rigs-and-protocols.md) on a stand-in ground (a stiff spring-damper
/// under the tip, normal and tangential (the foot sticks), closed in the test at every 0.1 ms step): after all `u` step to
/// 1 at 0.05 s, the jumper pushes off and its predicted apex rises above the start.
struct Jump {
    z_com0: f64,
    apex: f64,
    work: f64,
    airborne: bool,
    com_z: Vec<f64>,
    seconds_per_step: f64,
    /// Largest |T + V - (muscle + contact + limit work)| over the run (J).
    energy_residual: f64,
    /// The same before 0.12 s, before the leg reaches a limit at speed.
    smooth_residual: f64,
    /// The test's own take-off: the last step start with contact force before and none after.
    takeoff_time: f64,
    takeoff_com_vz: f64,
    takeoff_work: f64,
    peak_fz: f64,
    /// The FMU's jump analysis at the end.
    fmu_takeoffs: i32,
    fmu_takeoff_time: f64,
    fmu_takeoff_com_vz: f64,
    fmu_takeoff_work: f64,
    fmu_takeoff_work_sum: f64,
    fmu_height: f64,
    fmu_peak: f64,
    fmu_peak_bw: f64,
}

fn jump(solver: i32) -> Jump {
    let (mut h, v) = fmu_with(solver, &[]);
    let z_com0 = h.get(v.com_z);
    let mut com_z = Vec::new();
    let mut busy = std::time::Duration::ZERO;
    let mut t: f64 = 0.0;
    let mut apex = f64::MIN;
    let mut airborne = false;
    let mut energy_residual = 0.0f64;
    let mut smooth_residual = 0.0f64;
    let (mut takeoff_time, mut takeoff_com_vz, mut takeoff_work, mut peak_fz) =
        (0.0, 0.0, 0.0, 0.0f64);
    let mut touching = false;
    while t < 0.2 - 1e-9 {
        let (z, vz) = (h.get(v.tip_z), h.get(v.tip_vz));
        let (x, vx) = (h.get(v.tip_x), h.get(v.tip_vx));
        // Normal spring-damper, and a tangential one anchored at x = 0 (sticking).
        let (fx, fz) = if z < 0.0 {
            (-2e3 * x - 20.0 * vx, (-2e3 * z - 20.0 * vz).max(0.0))
        } else {
            (0.0, 0.0)
        };
        h.set(v.tip_fx, fx);
        h.set(v.tip_fz, fz);
        peak_fz = peak_fz.max(fz);
        let now_touching = fx.hypot(fz) > 0.1;
        if touching && !now_touching && h.get(v.com_vz) > 0.0 {
            (takeoff_time, takeoff_com_vz, takeoff_work) =
                (t, h.get(v.com_vz), h.get(v.muscle_work));
        }
        touching = now_touching;
        let u = if t >= 0.05 - 1e-9 { 1.0 } else { 0.0 };
        for j in v.joints {
            h.set(j.u, u);
        }
        let started = std::time::Instant::now();
        h.step(1e-4);
        busy += started.elapsed();
        t += 1e-4;
        apex = apex.max(h.get(v.apex));
        com_z.push(h.get(v.com_z));
        let balance = h.get(v.kinetic_energy) + h.get(v.potential_energy)
            - h.get(v.muscle_work)
            - h.get(v.contact_work)
            - h.get(v.limit_work);
        energy_residual = energy_residual.max(balance.abs());
        if t < 0.12 {
            smooth_residual = smooth_residual.max(balance.abs());
        }
        airborne |= t > 0.06 && h.get(v.tip_z) > 0.0;
    }
    let steps = com_z.len() as f64;
    Jump {
        z_com0,
        apex,
        work: h.get(v.muscle_work),
        airborne,
        com_z,
        seconds_per_step: busy.as_secs_f64() / steps,
        energy_residual,
        smooth_residual,
        takeoff_time,
        takeoff_com_vz,
        takeoff_work,
        peak_fz,
        fmu_takeoffs: h.get_integer(v.jump.takeoffs),
        fmu_takeoff_time: h.get(v.jump.takeoff_time),
        fmu_takeoff_com_vz: h.get(v.jump.takeoff_com_vz),
        fmu_takeoff_work: h.get(v.jump.takeoff_work),
        fmu_takeoff_work_sum: v.joints.iter().map(|j| h.get(j.takeoff_work)).sum(),
        fmu_height: h.get(v.jump.height),
        fmu_peak: h.get(v.jump.peak_force),
        fmu_peak_bw: h.get(v.jump.peak_force_bw),
    }
}

/// The energy bookkeeping closes: kinetic plus potential energy equals the work of
/// the muscles, the ground and the joint limits, to the integrator's accuracy.
/// With RK4 at 10 us, while the motion is smooth (stance and push-off, before
/// 0.12 s), that is 1e-9 of the muscle work (measured 2e-12 J). The limit's damper
/// switches on with a jump (`k t_d dq/dt`, 3 N.m when the knee reaches full
/// extension at 30 rad/s), which a fixed step does not resolve to that precision;
/// CVODE at its default rtol 1e-6 controls only the local error. Over the whole run
/// the residual stays below 1e-4 of the muscle work for both (measured 5.2e-5 J and
/// 4.3e-5 J of 0.77 J; CVODE 1.6e-5 J already before 0.12 s).
#[test]
fn the_jumps_energy_balance_closes() {
    for (solver, smooth, overall) in [(RK4, 1e-9, 1e-4), (CVODE, 1e-4, 1e-4)] {
        let j = jump(solver);
        eprintln!(
            "solver {solver}: largest energy residual {:.2e} J before 0.12 s, {:.2e} J over the run, against {:.3} J of muscle work",
            j.smooth_residual, j.energy_residual, j.work
        );
        assert!(j.smooth_residual < smooth * j.work, "{}", j.smooth_residual);
        assert!(
            j.energy_residual < overall * j.work,
            "{}",
            j.energy_residual
        );
    }
}

/// The FMU's jump analysis finds the take-off the test sees from outside, and its
/// metrics follow from the state there.
#[test]
fn the_jump_analysis_reports_the_take_off() {
    let j = jump(RK4);
    let g = 9.81;
    eprintln!(
        "take-off at {:.4} s, vz {:.3} m/s, work {:.4} J, height {:.4} m, peak {:.2} N ({:.2} body weights), {} take-off(s)",
        j.fmu_takeoff_time,
        j.fmu_takeoff_com_vz,
        j.fmu_takeoff_work,
        j.fmu_height,
        j.fmu_peak,
        j.fmu_peak_bw,
        j.fmu_takeoffs
    );
    assert!(j.fmu_takeoffs >= 1);
    assert!(j.takeoff_time > 0.06, "{}", j.takeoff_time);
    assert_eq!(j.fmu_takeoff_time, j.takeoff_time);
    assert_eq!(j.fmu_takeoff_com_vz, j.takeoff_com_vz);
    assert!((j.fmu_takeoff_work - j.takeoff_work).abs() < 1e-12);
    assert!((j.fmu_takeoff_work_sum - j.fmu_takeoff_work).abs() < 1e-12);
    assert!(j.fmu_takeoff_work > 0.1, "{}", j.fmu_takeoff_work);
    assert_eq!(j.fmu_peak, j.peak_fz);
    assert!((j.fmu_peak_bw - j.peak_fz / (0.4 * g)).abs() < 1e-12);
    // In flight the centre of mass is ballistic: the apex seen during the run is the
    // take-off's projection (the run ends after the apex).
    assert!(
        (j.fmu_height - (j.apex - j.z_com0)).abs() < 1e-4,
        "{} vs {}",
        j.fmu_height,
        j.apex - j.z_com0
    );
}

#[test]
fn jump_protocol_on_a_spring_ground_takes_off() {
    for solver in [CVODE, RK4] {
        let j = jump(solver);
        eprintln!(
            "jump (solver {solver}): apex {:.4} m above the start COM, work {:.4} J, {:.1} us per 0.1 ms step",
            j.apex - j.z_com0,
            j.work,
            j.seconds_per_step * 1e6
        );
        assert!(j.airborne, "the foot left the ground");
        assert!(
            j.apex > j.z_com0 + 0.01,
            "apex {}, start {}",
            j.apex,
            j.z_com0
        );
        assert!(j.work > 0.0);
    }
}

/// CVODE (default tolerances) and RK4 (10 us) on the same jump: the COM trajectory
/// and the apex agree to 1e-5 m (a COM excursion of about 0.15 m).
#[test]
fn cvode_and_rk4_agree_on_the_jump() {
    let (c, r) = (jump(CVODE), jump(RK4));
    let worst = c
        .com_z
        .iter()
        .zip(&r.com_z)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f64, f64::max);
    let apex = (c.apex - r.apex).abs();
    eprintln!(
        "jump CVODE vs RK4: max |com.z difference| {worst:.2e} m, apex difference {apex:.2e} m, work {:.3e} J; {:.1} vs {:.1} us per step",
        c.work - r.work,
        c.seconds_per_step * 1e6,
        r.seconds_per_step * 1e6
    );
    assert!(worst < 1e-5, "{worst}");
    assert!(apex < 1e-5, "{apex}");
}
