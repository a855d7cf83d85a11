//! The antagonist hinge's studies as shipped (experiments/antagonist_*.toml), run
//! through the cosim CLI on the packaged FMU: the facts the studies must show,
//! with the numbers measured when they were written (fmus/antagonist/README.md).

mod common;

use std::collections::HashMap;
use std::path::Path;

use common::*;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Runs a sweep of `experiments/<name>.toml` into `dir/sweep` and returns its
/// summary rows as column -> text.
fn sweep(dir: &Path, name: &str) -> Vec<HashMap<String, String>> {
    let exp = workspace_root().join(format!("experiments/{name}.toml"));
    let out_dir = dir.join("sweep");
    let out = run_cosim(
        dir,
        &[
            "sweep",
            exp.to_str().unwrap(),
            "--jobs",
            "2",
            "--out",
            out_dir.to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(out_dir.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect()
        })
        .collect()
}

fn num(row: &HashMap<String, String>, key: &str) -> f64 {
    row.get(key)
        .unwrap_or_else(|| panic!("no {key}"))
        .parse()
        .unwrap_or_else(|_| panic!("{key}: {}", row[key]))
}

#[test]
fn co_activation_stiffens_without_moving_the_equilibrium_differential_activation_moves_it() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let rows = sweep(dir.path(), "antagonist_stiffness");
    assert_eq!(rows.len(), 12);
    let mut previous = 0.0;
    for r in &rows {
        assert_eq!(r["status"], "ok");
        let (uf, ue) = (num(r, "hinge.u_flexor"), num(r, "hinge.u_extensor"));
        let (measured, analytic) = (
            num(r, "stiffness_measured_Nm_rad"),
            num(r, "stiffness_analytic_Nm_rad"),
        );
        // Measured from the 0.05 N m step vs the analytic stiffness at rest: within
        // 0.01 % symmetric, 0.22 % in the passive range (63.6 deg).
        assert!(
            (measured / analytic - 1.0).abs() < 3e-3,
            "{uf}/{ue}: {measured} vs {analytic}"
        );
        assert_eq!(num(r, "crossings"), 0.0);
        if uf == ue {
            assert_eq!(num(r, "rest_angle_rad"), 0.0, "co-activation {uf}");
            // K = 9.233 N m/rad per unit co-activation (README).
            assert!((analytic - 9.2329 * uf).abs() < 1e-3 * uf, "{analytic}");
            assert!(measured > previous);
            previous = measured;
        } else {
            let rest = num(r, "rest_angle_rad");
            assert!(
                rest.signum() == (uf - ue).signum() && rest.abs() > 15.0 * DEG,
                "{uf}/{ue}: {rest}"
            );
        }
    }
    let eq = |uf: &str, ue: &str| {
        num(
            rows.iter()
                .find(|r| r["hinge.u_flexor"] == uf && r["hinge.u_extensor"] == ue)
                .unwrap(),
            "rest_angle_rad",
        ) / DEG
    };
    assert!((eq("0.6", "0.4") - 44.42).abs() < 0.01);
    assert!(
        (eq("0.35", "0.3") + eq("0.3", "0.35")).abs() < 1e-9,
        "mirror symmetric"
    );
}

#[test]
fn viscous_muscles_reject_a_transient_load_without_oscillation_above_the_critical_co_activation() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let rows = sweep(dir.path(), "antagonist_perturbation");
    assert_eq!(rows.len(), 10);
    for r in &rows {
        let a = num(r, "hinge.u_flexor");
        let peak = num(r, "peak_deflection_rad");
        let overshoot = -num(r, "return_overshoot_rad");
        let crossings = num(r, "crossings");
        if r["hinge.viscosity"] == "true" {
            // zeta = 3.39 sqrt(a): critically damped at a = 0.087.
            if a > 0.087 {
                assert_eq!(crossings, 0.0, "{r:?}");
                assert!(overshoot <= 0.0, "{r:?}");
                assert!(num(r, "final_deflection_rad").abs() < 0.02 * peak);
            } else {
                // Underdamped: 0.71 deg past rest at 0.05, 7.7 deg at 0.02.
                assert!(crossings >= 1.0 && overshoot > 0.5 * DEG, "{r:?}");
            }
        } else if a >= 0.1 {
            // Nothing dissipates: it swings as far past rest as the load pushed it.
            assert!(crossings >= 4.0, "{r:?}");
            assert!((overshoot / peak - 1.0).abs() < 1e-3, "{r:?}");
        }
    }
}

#[test]
fn lambda_commands_move_fast_and_brake_before_overshoot() {
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let rows = sweep(dir.path(), "antagonist_lambda");
    let with_mu = |mu: &str| rows.iter().find(|r| r["step.lambda.mu"] == mu).unwrap();
    let r = with_mu("0.06");
    for inst in ["step", "ramp"] {
        let (fin, peak) = (
            num(r, &format!("{inst}_final_rad")),
            num(r, &format!("{inst}_peak_rad")),
        );
        assert!((fin / DEG - 43.14).abs() < 0.05, "{inst}: {}", fin / DEG);
        assert!(
            peak - fin < 1e-3 * DEG,
            "{inst}: overshoot {}",
            (peak - fin) / DEG
        );
    }
    // The step peaks at 8.35 rad/s 74 ms after the command.
    assert!(num(r, "step_peak_rate_rad_s") > 8.0);
    assert!(num(r, "step_time_of_peak_rate_s") < 0.3);
    // Without reflex damping the same step overshoots (by 16 deg, to 72 deg).
    let r0 = with_mu("0.0");
    assert!(num(r0, "step_peak_rad") - num(r, "step_final_rad") > 25.0 * DEG);
}

/// One run of the optimisation file at a grid point, its metrics from the summary JSON.
fn optimise_run(dir: &Path, sets: &[&str]) -> HashMap<String, f64> {
    let exp = workspace_root().join("experiments/antagonist_optimise.toml");
    let json = dir.join("summary.json");
    let mut args = vec![
        "run",
        exp.to_str().unwrap(),
        "--output",
        "run.csv",
        "--summary-json",
        json.to_str().unwrap(),
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    let out = run_cosim(dir, &args);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&json).unwrap();
    [
        "settle_time_s",
        "settled",
        "reached",
        "reach_time_s",
        "longest_stop_s",
        "rested",
        "rest_time_s",
        "effort_s",
        "final_error_rad",
        "left_range",
    ]
    .iter()
    .map(|name| {
        let key = format!("\"{name}\":");
        let at = text
            .find(&key)
            .unwrap_or_else(|| panic!("{name} in {text}"))
            + key.len();
        (
            name.to_string(),
            text[at..]
                .split([',', '}'])
                .next()
                .unwrap()
                .trim()
                .parse()
                .unwrap(),
        )
    })
    .collect()
}

#[test]
fn the_fastest_strategy_holds_the_co_activation_and_needs_viscosity_to_stop() {
    // The protocol before the paper's amplitudes: a1 = 0.6, a2 = 0.4, whose held
    // co-activation parks the joint at 44.4 deg.
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let best = [
        "hinge.pulse.a1=0.6",
        "hinge.pulse.a2=0.4",
        "hinge.pulse.d1=2.0",
        "hinge.pulse.t2=0.06",
        "hinge.pulse.d2=2.0",
    ];
    let m = optimise_run(dir.path(), &best);
    assert_eq!(m["settled"], 1.0, "{m:?}");
    assert!((m["settle_time_s"] - 0.681).abs() < 1e-9, "{m:?}");
    assert!((m["effort_s"] - 1.960).abs() < 1e-3, "{m:?}");
    assert!(m["final_error_rad"].abs() < 1.0 * DEG);
    // Settled from 0.681 s to the end: the paper's criterion too, from the same instant.
    assert_eq!(m["reached"], 1.0, "{m:?}");
    assert_eq!(m["reach_time_s"], m["settle_time_s"], "{m:?}");
    let mut nv = best.to_vec();
    nv.push("hinge.viscosity=false");
    let m = optimise_run(dir.path(), &nv);
    assert_eq!((m["settled"], m["settle_time_s"]), (0.0, 10.0), "{m:?}");
    // A timed strategy (both muscles off by 0.15 s) misses: the released joint is
    // free and drifts.
    let m = optimise_run(
        dir.path(),
        &[
            "hinge.pulse.a1=0.6",
            "hinge.pulse.a2=0.4",
            "hinge.pulse.d1=0.03",
            "hinge.pulse.t2=0.1",
            "hinge.pulse.d2=0.025",
        ],
    );
    assert_eq!(m["settled"], 0.0, "{m:?}");
}

#[test]
fn at_the_papers_amplitudes_one_timed_pattern_stops_the_viscous_joint() {
    // a1 = a2 = 0.2 (the file's): the one grid point that reaches and stops at 45 deg
    // (measured): both muscles on from 0.125 to 0.35 s, the viscous co-contraction
    // brakes the joint, which is left creeping at 1.77 deg/s (under the rate
    // tolerance) from 41.2 deg into the band at 1.533 s and stays there to the end.
    // A turning point is no stop. The times are regression values (measured); what
    // is checked independently is the criterion itself (reach.rs's closed-form tests,
    // and tests/python/test_antagonist_fmpy.py's reading of the trajectory apart from
    // the FMU), and here that the latched time and the longest stop agree.
    packaged();
    let dir = tempfile::tempdir().unwrap();
    let stop = [
        "hinge.pulse.d1=0.35",
        "hinge.pulse.t2=0.125",
        "hinge.pulse.d2=0.2",
    ];
    let m = optimise_run(dir.path(), &stop);
    assert_eq!((m["reached"], m["settled"]), (1.0, 1.0), "{m:?}");
    assert!((m["reach_time_s"] - 1.533).abs() < 1e-9, "{m:?}");
    assert!((m["longest_stop_s"] - (2.0 - 1.533)).abs() < 1e-9, "{m:?}");
    // Without viscosity the co-contraction does not brake it.
    let mut nv = stop.to_vec();
    nv.push("hinge.viscosity=false");
    let m = optimise_run(dir.path(), &nv);
    assert_eq!((m["reached"], m["settled"]), (0.0, 0.0), "{m:?}");
    // A reversal: the joint turns at 46 deg at 0.262 s under the full antagonist,
    // at rest for an instant (rested) but never stopped (reached).
    let m = optimise_run(
        dir.path(),
        &[
            "hinge.pulse.d1=0.15",
            "hinge.pulse.t2=0.15",
            "hinge.pulse.d2=0.125",
        ],
    );
    assert_eq!((m["rested"], m["reached"]), (1.0, 0.0), "{m:?}");
    assert!((m["rest_time_s"] - 0.262).abs() < 1e-3, "{m:?}");
    assert!(m["longest_stop_s"] < 0.005, "{m:?}");
}
