//! The swim (docs/rigs-and-protocols.md) through the cosim CLI on the packaged frog and aquarium
//! FMUs: the body swims forward, the energy balances across the 0.1 ms exchange (with
//! and without the stop, with the foot's rotary damping), the thrust turns into drag
//! once the foot can no longer outrun the flow, and the feet rank as the hydrodynamic
//! load says.

mod common;

use common::*;

fn columns(path: &std::path::Path) -> impl Fn(&str) -> Vec<f64> + use<> {
    let (header, rows) = read_csv(path);
    move |name: &str| column(&header, &rows, name)
}

fn swim(dir: &std::path::Path, name: &str, sets: &[&str]) -> impl Fn(&str) -> Vec<f64> + use<> {
    swim_file(dir, "swim.toml", name, sets)
}

fn swim_file(
    dir: &std::path::Path,
    file: &str,
    name: &str,
    sets: &[&str],
) -> impl Fn(&str) -> Vec<f64> + use<> {
    let exp = workspace_root().join("experiments").join(file);
    let csv = dir.join(format!("{name}.csv"));
    let mut args = vec![
        "run",
        exp.to_str().unwrap(),
        "--output",
        csv.to_str().unwrap(),
        "--quiet",
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    let out = run_cosim(dir, &args);
    assert!(out.status.success(), "{}", stderr(&out));
    columns(&csv)
}

fn last(x: &[f64]) -> f64 {
    *x.last().unwrap()
}

#[test]
fn the_natural_foot_swims_forward_and_the_energy_balances() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let col = swim(dir.path(), "natural", &[]);
    // Forward: 17.3 mm during the active period (muscle force above 1 % of Po,
    // 0.0151-0.1009 s), peak 0.373 m/s (measured).
    let distance = last(&col("frog.swim.distance"));
    assert!((0.015..0.020).contains(&distance), "distance {distance} m");
    let (t0, t1) = (
        last(&col("frog.swim.start_time")),
        last(&col("frog.swim.end_time")),
    );
    assert!(
        (t0 - 0.0151).abs() < 1e-9 && (0.095..0.105).contains(&t1),
        "active {t0}-{t1} s"
    );
    assert!(
        col("frog.body_velocity").iter().all(|&v| v >= 0.0),
        "never swims backwards"
    );
    let efficiency = last(&col("frog.swim.efficiency"));
    assert!(
        efficiency > 0.0 && efficiency < 1.0,
        "efficiency {efficiency}"
    );
    // Energy: the muscle's work (from the rate it was sent) equals the foot's kinetic
    // energy with added mass + the work on the water - the stop's work, within 1 %
    // (measured 0.5 %: the exchange delays the torque by one 0.1 ms step). The stop
    // takes 42 % of the muscle's work here (the foot arrives at 30 rad/s).
    let w_muscle = last(&col("frog.muscle.work"));
    let w_stop = last(&col("water.energy.stop_work"));
    let balance =
        last(&col("water.energy.kinetic")) + last(&col("water.energy.water_work")) - w_stop;
    assert!(
        (w_muscle - balance).abs() < 0.01 * w_muscle,
        "muscle {w_muscle} J vs {balance} J"
    );
    assert!(last(&col("water.energy.residual")).abs() < 1e-4 * w_muscle);
    assert!(
        (0.35..0.50).contains(&(-w_stop / w_muscle)),
        "stop share {}",
        -w_stop / w_muscle
    );
    // Thrust while the foot outruns the flow (toe faster than Vb sin theta).
    let (thrust, toe, t) = (
        col("frog.body.thrust"),
        col("water.toe_normal_velocity"),
        col("time"),
    );
    for k in 0..t.len() {
        if t[k] > 0.03 && t[k] < 0.09 {
            assert!(
                toe[k] > 0.0 && thrust[k] > 0.0,
                "t {}: toe {} thrust {}",
                t[k],
                toe[k],
                thrust[k]
            );
        }
    }
}

#[test]
fn a_damped_foot_loads_the_muscle_slows_the_body_and_the_energy_balances() {
    // experiments/swim_damped.toml: the natural foot with the rotary damping 3e-4 N m
    // s/rad. Measured: muscle impulse 0.0935 N s (undamped 0.0400), peak shortening
    // 4.77 Lo/s (8.40), 10.9 J/kg (6.26), peak speed 0.183 m/s (0.373); the foot never
    // reaches the stop and the damping dissipates 95 % of the muscle's work.
    // Those four numbers are regression values (measured, no closed form exists for
    // them); the independent checks are the energy balance below and the speed
    // bound, and the closed forms of fmus/aquarium/tests/fmu.rs.
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let col = swim_file(dir.path(), "swim_damped.toml", "damped", &[]);
    let (impulse, shortening, work_kg, peak) = (
        last(&col("frog.swim.muscle_impulse")),
        last(&col("frog.swim.peak_shortening_velocity")),
        last(&col("frog.swim.net_work_per_kg")),
        last(&col("frog.swim.peak_velocity")),
    );
    eprintln!(
        "damped 3e-4: impulse {impulse:.4} N s, {shortening:.2} Lo/s, {work_kg:.2} J/kg, peak {peak:.3} m/s"
    );
    assert!((impulse - 0.0935).abs() < 0.002, "impulse {impulse}");
    assert!((shortening - 4.77).abs() < 0.05, "shortening {shortening}");
    assert!((work_kg - 10.93).abs() < 0.2, "work {work_kg}");
    assert!((peak - 0.183).abs() < 0.003, "peak speed {peak}");
    assert!(
        col("water.energy.stop_work").iter().all(|&x| x == 0.0),
        "the damped foot never reaches the stop"
    );
    // Muscle work = dKE + water work + the damping's work, within 1 % across the
    // exchange; inside the aquarium to RK4's error.
    let w_muscle = last(&col("frog.muscle.work"));
    let (ke, w_water, w_damp) = (
        last(&col("water.energy.kinetic")),
        last(&col("water.energy.water_work")),
        last(&col("water.energy.damping_work")),
    );
    let rel = (w_muscle - (ke + w_water + w_damp)).abs() / w_muscle;
    eprintln!(
        "muscle {w_muscle:.6} J = KE {ke:.2e} + water {w_water:.6} + damping {w_damp:.6} J ({:.3} %)",
        100.0 * rel
    );
    assert!(rel < 0.01, "{rel}");
    assert!(
        (0.9..1.0).contains(&(w_damp / w_muscle)),
        "{}",
        w_damp / w_muscle
    );
    assert!(last(&col("water.energy.residual")).abs() < 1e-8 * w_muscle);
    // The body equation's bound: the peak speed is at most the largest running thrust
    // impulse over m (1 + Ca), the drag only takes away.
    let m_eff = last(&col("frog.body.mass")) * (1.0 + last(&col("frog.body.Ca")));
    let j_max = col("frog.body.thrust_impulse")
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max);
    let v_max = col("frog.body_velocity")
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        v_max <= j_max / m_eff && v_max > 0.95 * j_max / m_eff,
        "peak {v_max} m/s vs the bound {} m/s",
        j_max / m_eff
    );
}

#[test]
fn with_the_stop_out_of_reach_muscle_work_is_kinetic_energy_plus_water_work() {
    // The balance as the protocol states it, no stop term: the stop moved to 100 rad, the
    // foot sweeps on past 180 deg until the water stops it (FL1 ends the force near
    // 180 deg). Muscle work = dKE (added mass included) + work done on the water by
    // the hydrodynamic moment, within 1 % (measured 0.41 % natural, 0.26 % AR 4.9: the
    // 0.1 ms exchange; inside the aquarium the residual is below 1e-8 of the work).
    packaged();
    let dir = tempfile::tempdir().unwrap();
    for preset in [1, 3] {
        let col = swim(
            dir.path(),
            &format!("nostop{preset}"),
            &[
                &format!("water.foot.preset={preset}"),
                "water.stop.max_angle=100",
            ],
        );
        assert!(
            col("water.energy.stop_work").iter().all(|&x| x == 0.0),
            "the stop never acts"
        );
        assert!(
            col("water.theta").iter().cloned().fold(0.0, f64::max) > std::f64::consts::PI,
            "past 180 deg"
        );
        let w_muscle = last(&col("frog.muscle.work"));
        let (ke, w_water) = (
            last(&col("water.energy.kinetic")),
            last(&col("water.energy.water_work")),
        );
        let rel = (w_muscle - (ke + w_water)).abs() / w_muscle;
        eprintln!(
            "preset {preset}, no stop: muscle {w_muscle:.6} J, KE {ke:.2e} J + water {w_water:.6} J ({:.3} %)",
            100.0 * rel
        );
        assert!(
            rel < 0.01,
            "preset {preset}: muscle {w_muscle} J vs dKE + water {} J",
            ke + w_water
        );
        assert!(last(&col("water.energy.residual")).abs() < 1e-8 * w_muscle);
    }
}

#[test]
fn thrust_turns_into_drag_mid_stroke_when_the_foot_can_no_longer_outrun_the_flow() {
    // A body already swimming at 0.5 m/s and a muscle on an 8 mm moment arm, which
    // runs out of length (FL1: force below 1 % of Po at 0.075 s, 100 deg): the foot
    // coasts on, no longer outrunning the oncoming flow enough, and the thrust becomes
    // drag well before the stop (measured: below -5 mN from 101 to 141 deg, down to
    // -19.8 mN at 115 deg). The quasi-steady force is thrust exactly while the toe's
    // speed L w exceeds 1.772 Vb sin(theta), the zero of integral c r u_n |u_n| dr
    // for the trapezoids (fmus/aquarium: blade.rs and tests/fmu.rs compute it).
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let col = swim(
        dir.path(),
        "stall",
        &[
            "frog.body.initial_velocity=0.5",
            "frog.muscle.moment_arm=0.008",
        ],
    );
    let (t, theta, rate, vb) = (
        col("time"),
        col("water.theta"),
        col("water.rate"),
        col("frog.body_velocity"),
    );
    let (f_qs, thrust, toe) = (
        col("water.F_normal_quasi_steady"),
        col("frog.body.thrust"),
        col("water.toe_normal_velocity"),
    );
    let l = (1.4f64 * 6e-4).sqrt();
    let (mut forward, mut drag, mut checked) = (0, 0, 0);
    for k in 0..t.len() {
        let (s, flow) = (theta[k].sin(), vb[k] * theta[k].sin());
        if s < 0.2 || rate[k] <= 0.0 || flow <= 0.0 {
            continue;
        }
        if toe[k] <= 0.0 {
            assert!(
                f_qs[k] < 0.0,
                "t {}: toe slower than the flow, yet F_qs {}",
                t[k],
                f_qs[k]
            );
        }
        let ratio = l * rate[k] / flow;
        if (ratio - 1.772).abs() > 0.01 {
            assert_eq!(
                f_qs[k] > 0.0,
                ratio > 1.772,
                "t {}: toe {ratio} x the flow, F_qs {}",
                t[k],
                f_qs[k]
            );
            checked += 1;
        }
        // The total thrust (with the added mass's reaction) of the two feet.
        if thrust[k] > 0.0 && t[k] < 0.07 {
            forward += 1;
        }
        if thrust[k] < -0.005 && theta[k] < 170f64.to_radians() && t[k] > 0.07 {
            drag += 1;
        }
    }
    let min = (0..t.len())
        .filter(|&k| t[k] > 0.07)
        .map(|k| thrust[k])
        .fold(0.0, f64::min);
    eprintln!(
        "stall: {checked} samples checked, {forward} forward, {drag} drag (< -5 mN) before 170 deg, min thrust after 0.07 s {:.1} mN",
        1e3 * min
    );
    assert!(checked > 500 && forward > 200, "{checked} {forward}");
    assert!(
        drag > 100 && min < -0.015,
        "real drag mid-stroke: {drag} samples below -5 mN, min {min} N"
    );
}

#[test]
fn no_muscle_torque_nothing_moves() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    // The activation comes from the file's source (a --set cannot change it), so the
    // muscle is disconnected from the foot instead: a zero moment arm. (Zero
    // activation itself is tested on each FMU: fmus/frog/tests/fmu.rs and
    // fmus/aquarium/tests/fmu.rs.)
    let col = swim(
        dir.path(),
        "still",
        &["frog.muscle.moment_arm=0", "stop=0.05"],
    );
    for name in [
        "frog.body_velocity",
        "water.rate",
        "water.F_normal",
        "frog.torque",
    ] {
        assert!(col(name).iter().all(|&x| x == 0.0), "{name} moved");
    }
}

#[test]
fn longer_feet_load_the_muscle_more_and_turn_less_of_its_work_into_swimming() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let mut rows = Vec::new();
    for preset in 0..4 {
        let col = swim(
            dir.path(),
            &format!("foot{preset}"),
            &[&format!("water.foot.preset={preset}")],
        );
        rows.push([
            last(&col("frog.swim.peak_shortening_velocity")),
            last(&col("frog.swim.net_work")),
            last(&col("frog.swim.thrust_impulse")),
            last(&col("frog.swim.efficiency")),
            last(&col("frog.swim.distance")),
        ]);
    }
    eprintln!(
        "AR 0.74, 1.4, 2.9, 4.9: [V peak, work, thrust impulse, efficiency, distance] {rows:?}"
    );
    // The hydrodynamic moment grows with integral c r^3 dr = 13 A L^3/40 ~ AR^1.5, so
    // a longer foot turns slower: the muscle shortens slower (FV) and reaches the
    // length where FL1 ends its force later, so it does more work (measured 9.5 ->
    // 5.7 Lo/s, 3.1 -> 6.0 mJ while active), the thrust impulse grows (13.3 -> 15.3
    // mN s) and the body travels further while the muscle pushes (15.1, 17.3, 21.8,
    // 26.5 mm over active periods ending 0.092, 0.101, 0.116, 0.129 s); the share of
    // the work that reaches the body falls (efficiency 0.40 -> 0.27). The natural foot
    // (AR 1.4) sits between the extremes in every one.
    for w in rows.windows(2) {
        assert!(w[1][0] < w[0][0], "peak shortening velocity falls with AR");
        assert!(w[1][1] > w[0][1], "muscle work grows with AR");
        assert!(w[1][2] > w[0][2], "thrust impulse grows with AR");
        assert!(w[1][3] < w[0][3], "efficiency falls with AR");
        assert!(w[1][4] > w[0][4], "distance while active grows with AR");
    }
    for (r, expected) in rows.iter().zip([0.0151, 0.0173, 0.0218, 0.0265]) {
        assert!(
            (r[4] - expected).abs() < 0.0005,
            "distance {} m, measured {expected} m",
            r[4]
        );
    }
}
