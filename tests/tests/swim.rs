//! The swim (MODELS.md §8) through the cosim CLI on the packaged frog and aquarium
//! FMUs: the body swims forward, the energy balances across the 0.1 ms exchange, the
//! thrust turns into drag once the foot can no longer outrun the flow, and the feet
//! rank as the hydrodynamic load says.

mod common;

use common::*;

fn columns(path: &std::path::Path) -> impl Fn(&str) -> Vec<f64> + use<> {
    let (header, rows) = read_csv(path);
    move |name: &str| column(&header, &rows, name)
}

fn swim(dir: &std::path::Path, name: &str, sets: &[&str]) -> impl Fn(&str) -> Vec<f64> + use<> {
    let exp = workspace_root().join("experiments/swim.toml");
    let csv = dir.join(format!("{name}.csv"));
    let mut args = vec!["run", exp.to_str().unwrap(), "--output", csv.to_str().unwrap(), "--quiet"];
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
    // Forward: 37.6 mm during the active period, peak 0.376 m/s (measured).
    let distance = last(&col("frog.swim.distance"));
    assert!((0.030..0.045).contains(&distance), "distance {distance} m");
    assert!(col("frog.body_velocity").iter().all(|&v| v >= 0.0), "never swims backwards");
    let efficiency = last(&col("frog.swim.efficiency"));
    assert!(efficiency > 0.0 && efficiency < 1.0, "efficiency {efficiency}");
    // Energy: the muscle's work (from the rate it was sent) equals the foot's kinetic
    // energy with added mass + the work on the water - the stop's work, within 1 %
    // (measured 0.5 %: the exchange delays the torque by one 0.1 ms step).
    let w_muscle = last(&col("frog.muscle.work"));
    let balance = last(&col("water.energy.kinetic")) + last(&col("water.energy.water_work"))
        - last(&col("water.energy.stop_work"));
    assert!((w_muscle - balance).abs() < 0.01 * w_muscle, "muscle {w_muscle} J vs {balance} J");
    assert!(last(&col("water.energy.residual")).abs() < 1e-4 * w_muscle);
    // Thrust while the foot outruns the flow (toe faster than Vb sin theta), drag
    // after it has stopped (the flow then pushes the foot, toe velocity < 0).
    let (thrust, toe, rate, t) =
        (col("frog.body.thrust"), col("water.toe_normal_velocity"), col("water.rate"), col("time"));
    let mut drag_samples = 0;
    for k in 0..t.len() {
        if t[k] > 0.03 && t[k] < 0.09 {
            assert!(toe[k] > 0.0 && thrust[k] > 0.0, "t {}: toe {} thrust {}", t[k], toe[k], thrust[k]);
        }
        if t[k] > 0.17 && rate[k] <= 0.0 {
            assert!(toe[k] < 0.0 && thrust[k] <= 0.0, "t {}: toe {} thrust {}", t[k], toe[k], thrust[k]);
            drag_samples += 1;
        }
    }
    assert!(drag_samples > 100, "the foot rests on the stop and drags after the stroke");
}

#[test]
fn no_muscle_torque_nothing_moves() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    // The activation comes from the file's source (a --set cannot change it), so the
    // muscle is disconnected from the foot instead: a zero moment arm. (Zero
    // activation itself is tested on each FMU: fmus/frog/tests/fmu.rs and
    // fmus/aquarium/tests/fmu.rs.)
    let col = swim(dir.path(), "still", &["frog.muscle.moment_arm=0", "stop=0.05"]);
    for name in ["frog.body_velocity", "water.rate", "water.F_normal", "frog.torque"] {
        assert!(col(name).iter().all(|&x| x == 0.0), "{name} moved");
    }
}

#[test]
fn longer_feet_load_the_muscle_more_and_turn_less_of_its_work_into_swimming() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let mut rows = Vec::new();
    for preset in 0..4 {
        let col = swim(dir.path(), &format!("foot{preset}"), &[&format!("water.foot.preset={preset}")]);
        rows.push([
            last(&col("frog.swim.peak_shortening_velocity")),
            last(&col("frog.swim.net_work")),
            last(&col("frog.swim.thrust_impulse")),
            last(&col("frog.swim.efficiency")),
            last(&col("frog.swim.distance")),
        ]);
    }
    eprintln!("AR 0.74, 1.4, 2.9, 4.9: [V peak, work, thrust impulse, efficiency, distance] {rows:?}");
    // The hydrodynamic moment grows with integral c r^3 dr = 13 A L^3/40 ~ AR^1.5, so
    // a longer foot turns slower: the muscle shortens slower (FV) over a smaller range
    // by the end of the pulse (FL) and does more work (measured 9.5 -> 5.7 Lo/s,
    // 3.2 -> 6.0 mJ), the thrust impulse grows (13.5 -> 15.4 mN s), but the share of
    // the work that reaches the body falls (efficiency 0.40 -> 0.27): more of it goes
    // into water pushed sideways and into the stop. The natural foot (AR 1.4) sits
    // between the extremes in every one, and all travel 37-39 mm while active.
    for w in rows.windows(2) {
        assert!(w[1][0] < w[0][0], "peak shortening velocity falls with AR");
        assert!(w[1][1] > w[0][1], "muscle work grows with AR");
        assert!(w[1][2] > w[0][2], "thrust impulse grows with AR");
        assert!(w[1][3] < w[0][3], "efficiency falls with AR");
    }
    for r in &rows {
        assert!((0.035..0.041).contains(&r[4]), "distance {} m", r[4]);
    }
}
