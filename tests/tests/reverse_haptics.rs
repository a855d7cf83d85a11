//! The reverse-haptics loop in simulation (manipulator + substrate + jumper FMUs
//! through the cosim CLI) and the probe: the robot's measured force-depth curve
//! reproduces the substrate's table, and the jump through the robot approaches the
//! ideal-robot jump as the exchange gets faster and the rig slower.

mod common;

use common::*;
use substrate::presets::Preset;

/// The recorded columns by name.
fn columns(path: &std::path::Path) -> impl Fn(&str) -> Vec<f64> {
    let (header, rows) = read_csv(path);
    move |name: &str| column(&header, &rows, name)
}

/// Depth where a piecewise-linear table first carries `force`.
fn depth_at(points: &[(f64, f64)], force: f64) -> f64 {
    for w in points.windows(2) {
        let ((d0, f0), (d1, f1)) = (w[0], w[1]);
        if f1 >= force {
            return d0 + (force - f0) / (f1 - f0) * (d1 - d0);
        }
    }
    panic!("the table never reaches {force} N")
}

fn table_force(points: &[(f64, f64)], d: f64) -> f64 {
    let i = points
        .windows(2)
        .position(|w| d <= w[1].0)
        .unwrap_or(points.len() - 2);
    let ((d0, f0), (d1, f1)) = (points[i], points[i + 1]);
    f0 + (d - d0) * (f1 - f0) / (d1 - d0)
}

/// The probe (fmus/substrate/README.md, docs/rigs-and-protocols.md): the robot presses its foot's flat edge into the
/// substrate at 0.5 mm/s; the force its wrist sensor measures against the depth of
/// its foot as it knows it (forward kinematics of its encoders), with depth 0 where
/// that force first exceeds 0.1 N, follows the substrate's table (shifted to that
/// origin) within 6 % of the table's largest force on every substrate. What limits
/// it is the rig's own knowledge of its depth: a wrist encoder count (1.5 mrad)
/// moves the foot's mid-edge by 46 um, 0.9 N on rubber (measured: rubber 4.3 %,
/// cardboard 3.8 %, foam 4.8 %, turf 3.1 %, sponge 3.4 %; from the true pose instead,
/// 0.8-3.5 %, the rest being the jitter on the rate term and the ADC).
#[test]
fn the_probe_reproduces_the_substrate_table() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let exp = workspace_root().join("experiments/probe.toml");
    for (preset, stop) in [
        (Preset::Rubber, "5.2"),
        (Preset::Cardboard, "16.2"),
        (Preset::Foam, "6.6"),
        (Preset::Turf, "26.2"),
        (Preset::Sponge, "62.2"),
    ] {
        let csv = dir.path().join(format!("probe-{}.csv", preset.name()));
        let out = run_cosim(
            dir.path(),
            &[
                "run",
                exp.to_str().unwrap(),
                "--set",
                &format!("ground.preset={}", preset as i32),
                "--set",
                &format!("stop={stop}"),
                "--output",
                csv.to_str().unwrap(),
                "--quiet",
            ],
        );
        assert!(out.status.success(), "{}", stderr(&out));
        let col = columns(&csv);
        let (z, pitch, force) = (
            col("robot.measured.z"),
            col("robot.measured.pitch"),
            col("robot.wrench.fz"),
        );
        let (r, l) = (0.010, 0.040);
        let depth: Vec<f64> = z
            .iter()
            .zip(&pitch)
            .map(|(z, p)| -(z + (r + l / 2.0) * p.cos() - r))
            .collect();
        let first = force
            .iter()
            .position(|&f| f > 0.1)
            .expect("the foot reaches the substrate");
        let table: Vec<(f64, f64)> = preset.points().to_vec();
        let origin = depth_at(&table, 0.1);
        let deepest = table.last().unwrap().0;
        let largest = table.last().unwrap().1;
        let mut worst = 0.0f64;
        let mut reached = 0.0f64;
        for k in first..depth.len() {
            let d = depth[k] - depth[first];
            if d + origin > deepest {
                break;
            }
            reached = reached.max(d + origin);
            worst = worst.max((force[k] - table_force(&table, d + origin)).abs());
        }
        eprintln!(
            "probe {}: depth to {:.3} mm of {:.3}; largest deviation {worst:.3} N ({:.2} % of {largest} N)",
            preset.name(),
            reached * 1e3,
            deepest * 1e3,
            100.0 * worst / largest
        );
        assert!(
            reached > deepest - 0.1e-3,
            "{}: pressed to {reached} m only",
            preset.name()
        );
        assert!(
            worst < 0.06 * largest,
            "{}: {worst} N off the table",
            preset.name()
        );
        // The foot stayed flat: within a few wrist encoder counts (1.5 mrad).
        let tilt = pitch
            .iter()
            .map(|p| (p - std::f64::consts::FRAC_PI_2).abs())
            .fold(0.0, f64::max);
        assert!(tilt < 5e-3, "{}: the foot tilted {tilt} rad", preset.name());
    }
}

/// Jump height and peak force of one run of an experiment file (rubber, its touch height).
/// Jump height, peak ground force, take-offs and (through a robot) the RMS tracking
/// error in contact of one run of `file`.
fn jump(dir: &std::path::Path, file: &str) -> (f64, f64, f64, Option<f64>) {
    let exp = workspace_root().join("experiments").join(file);
    let json = dir.join(format!("{file}.json"));
    let csv = dir.join(format!("{file}.csv"));
    let out = run_cosim(
        dir,
        &[
            "run",
            exp.to_str().unwrap(),
            "--output",
            csv.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
            "--quiet",
        ],
    );
    assert!(out.status.success(), "{file}: {}", stderr(&out));
    let summary = std::fs::read_to_string(&json).unwrap();
    let metric = |name: &str| -> f64 {
        let key = format!("\"{name}\":");
        let at = summary
            .find(&key)
            .unwrap_or_else(|| panic!("{name} in {summary}"))
            + key.len();
        summary[at..]
            .split([',', '}'])
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    (
        metric("jump_height_m"),
        metric("peak_ground_force_N"),
        metric("takeoffs"),
        summary
            .contains("\"rms_tracking_error_m\":")
            .then(|| metric("rms_tracking_error_m")),
    )
}

/// The jump on rubber through the simulated robot: it takes off in every set-up, and
/// the faster the exchange relative to the rig, the closer it comes to the ideal
/// robot (measured jump heights: ideal 0.164 m; 1 ms exchange +12 %, 50 us +10 %,
/// slowed down 20x +2 %; what remains at 20x is the robot's compliance and the
/// sensor). Not on every material: slowed down, a rate-dependent one (the sponge) is
/// pressed 20x slower and loses its damping (README). The slowed-down set-up's stiff
/// servo tracks the foot within the paper's 0.2 mm (RMS in contact); the real-time
/// ones, with the manipulator's default servo, by millimetres.
#[test]
fn the_jump_through_the_robot_approaches_the_ideal_one_as_the_exchange_gets_faster() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let (ideal, ideal_peak, _, _) = jump(dir.path(), "jump.toml");
    let mut errors = Vec::new();
    for file in ["rh_1ms.toml", "rh_50us.toml", "rh_slowdown20.toml"] {
        let (height, peak, takeoffs, rms) = jump(dir.path(), file);
        let rms = rms.expect("the robot's tracking metrics");
        if file == "rh_slowdown20.toml" {
            assert!(
                rms < 0.2e-3,
                "{file}: RMS tracking {rms} m, the paper's robot 0.2 mm"
            );
        } else {
            assert!(
                rms > 1e-3,
                "{file}: RMS tracking {rms} m with the default servo"
            );
        }
        let error = (height - ideal).abs() / ideal;
        eprintln!(
            "{file}: jump height {height:.4} m ({:+.1} % of the ideal {ideal:.4} m), peak force {peak:.2} N (ideal {ideal_peak:.2} N)",
            100.0 * (height / ideal - 1.0)
        );
        assert!(takeoffs >= 1.0 && height > 0.1, "{file}: no jump");
        errors.push(error);
    }
    assert!(errors[0] > errors[1] && errors[1] > errors[2], "{errors:?}");
    assert!(
        errors[2] < 0.10,
        "slowed down 20x: {:.1} % off",
        100.0 * errors[2]
    );
}
