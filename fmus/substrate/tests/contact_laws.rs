//! The contact laws through the FMU, each against an independent computation from
//! the README's equations: tip contact, never pulling, plastic unloading and
//! reloading with per-location memory, stick and slip, and energy.

mod common;

use common::{Fmu, L, R, Setup, Table, flat_z, presets};
use std::f64::consts::FRAC_PI_2;

const RUBBER: i32 = 0;
const CARDBOARD: i32 = 1;
const FOAM: i32 = 2;
const SPONGE: i32 = 4;
/// The normal laws.
const EDGE: i32 = 0;
const TIP: i32 = 1;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Vertical foot (pitch 0), tip at depth `delta`: the local depth along the axis is
/// `delta - s`, so `Fz = (G(delta) - G(delta - L)) / L` (`G` the curve's integral,
/// `G = 0` below 0) and, all load lying under the tip, `Fx = My = 0`. For rubber
/// (linear, k = 20 kN/m) and `delta <= L`: `Fz = k delta^2 / (2 L)`.
#[test]
fn a_vertical_tip_gives_the_integral_of_the_curve() {
    for (index, (name, table, ..)) in presets().into_iter().enumerate() {
        let mut fmu = Fmu::new(&Setup::preset(index as i32));
        for delta in [0.05e-3, 0.5e-3, 1.2e-3, 3e-3, 6.5e-3, 12e-3, 25e-3, 45e-3] {
            fmu.pose(0.0, -delta, 0.0, 0.0, 0.0, 0.0);
            let expected = (table.integral(delta) - table.integral(delta - L)) / L;
            let fz = fmu.get(fmu.v.fz);
            assert!(
                rel(fz, expected) < 1e-12,
                "{name} at {delta}: {fz} vs {expected}"
            );
            assert_eq!(fmu.get(fmu.v.fx), 0.0);
            assert_eq!(fmu.get(fmu.v.my), 0.0);
            assert!((fmu.get(fmu.v.depth) - delta).abs() < 1e-15);
            assert!((fmu.get(fmu.v.length) - delta.min(L)).abs() < 1e-15);
            if index == RUBBER as usize && delta <= L {
                let k = 30.0 / 1.5e-3;
                assert!(rel(fz, k * delta * delta / (2.0 * L)) < 1e-12);
            }
        }
    }
}

/// A tilted foot: the piecewise-polynomial integrand is cut where it changes, so the
/// default 64 panels agree with 4096 to rounding for an elastic curve, also with
/// pitch rate (rate factor varying along the axis); and the wrench matches a
/// brute-force midpoint sum over 200 000 stations written from the README
/// (a midpoint sum's error at the kinks is what limits the agreement to 1e-6).
#[test]
fn a_tilted_foot_integrates_exactly_and_matches_a_brute_force_sum() {
    let (_, table, c, ..) = presets().into_iter().nth(1).unwrap(); // cardboard
    let (pitch, z, vz, w) = (1.2f64, -0.002, -0.3, 4.0);
    let mut coarse = Fmu::new(&Setup::preset(CARDBOARD));
    let mut fine = Fmu::new(&Setup::preset(CARDBOARD).int("quadrature_panels", 4096));
    for f in [&mut coarse, &mut fine] {
        f.pose(0.01, z, pitch, 0.0, vz, w);
    }
    let (sin, cos) = pitch.sin_cos();
    let d0 = 0.0 - z - R * cos + R;
    let n = 200_000;
    let (mut fz, mut my) = (0.0, 0.0);
    for i in 0..n {
        let s = (i as f64 + 0.5) * L / n as f64;
        let d = d0 - s * cos;
        let rate = (1.0 + c * (-vz + (R + s) * sin * w)).max(0.0);
        let q = table.force(d) * rate / L * (L / n as f64);
        fz += q;
        my += (R + s) * sin * q;
    }
    // Friction: freshly anchored at the middle of the penetrating part, u = 0, so
    // Fx = -b v_x of that foot point (it moves with the pitch rate), capped at mu Fz,
    // acting at that station's lowest point.
    let (mu, b) = (0.8, 10.0);
    let mid = 0.5 * (d0 / cos).min(L);
    let v_point = 0.0 - w * ((R + mid) * cos - R);
    let fx = (-b * v_point).clamp(-mu * fz, mu * fz);
    my += fx * ((R + mid) * cos - R);
    let (a, b) = (coarse.get(coarse.v.fz), fine.get(fine.v.fz));
    assert!(rel(a, b) < 1e-12, "{a} vs {b}");
    assert!(rel(coarse.get(coarse.v.my), fine.get(fine.v.my)) < 1e-12);
    assert!(rel(a, fz) < 1e-6, "{a} vs brute force {fz}");
    assert!(
        rel(coarse.get(coarse.v.fx), fx) < 1e-6,
        "{} vs {fx}",
        coarse.get(coarse.v.fx)
    );
    assert!(
        rel(coarse.get(coarse.v.my), my) < 1e-6,
        "{} vs {my}",
        coarse.get(coarse.v.my)
    );
    assert!(a > 1.0, "the foot really presses: {a} N");
}

/// Never pulls: withdrawing fast, the rate factor `1 + c d(depth)/dt` goes negative
/// and the force is clamped at 0 while the foot is still in the substrate.
#[test]
fn a_fast_withdrawal_never_pulls() {
    let mut fmu = Fmu::new(&Setup::preset(RUBBER).with("rate_coefficient", 1.0));
    let mut clamped = 0;
    let h = 1e-4;
    let mut d = 0.0;
    for i in 0..400 {
        // In at 0.1 m/s to 1 mm, then out at 3 m/s (factor 1 - 3 < 0).
        let v = if i < 100 { 0.1 } else { -3.0 };
        d += v * h;
        fmu.pose(0.0, flat_z(d), FRAC_PI_2, 0.0, -v, 0.0);
        fmu.step(h);
        let fz = fmu.get(fmu.v.fz);
        assert!(fz >= 0.0, "step {i}: fz = {fz}");
        if v < 0.0 && fmu.get(fmu.v.depth) > 0.0 {
            assert_eq!(fz, 0.0, "step {i}: clamped, not pulling");
            assert_eq!(fmu.get(fmu.v.fx), 0.0);
            clamped += 1;
        }
    }
    assert!(clamped > 0, "the withdrawal passed through the substrate");
}

/// Foam (residual fraction 0.3), flat edge at 0.5 mm/s: load to 2 mm, unload until
/// the force vanishes at 0.3 * 2 mm, reload along the unloading curve to 2 mm, then
/// along the loading curve to 2.2 mm. Expected force at every step:
/// `F_unload(d) (1 + c v)`, `F_unload(d) = F(dmax (d - rho dmax)/(dmax - rho dmax))`.
#[test]
fn foam_unloads_to_its_residual_depth_and_reloads_along_the_unloading_curve() {
    let (_, table, c, _, rho) = presets().into_iter().nth(2).unwrap();
    let mut fmu = Fmu::new(&Setup::preset(FOAM));
    let (v, h) = (0.5e-3, 1e-3);
    let dstep = v * h;
    let dmax = 2e-3;
    let residual = rho * dmax;
    let unloading = |d: f64| {
        if d <= residual {
            0.0
        } else {
            table.force(dmax * (d - residual) / (dmax - residual))
        }
    };
    let run =
        |fmu: &mut Fmu, from: f64, to: f64, expected: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
            let n = ((to - from) / dstep).abs().round() as usize;
            let sign = (to - from).signum();
            let mut out = vec![];
            for i in 0..=n {
                let d = from + sign * dstep * i as f64;
                fmu.pose(0.0, flat_z(d), FRAC_PI_2, 0.0, -sign * v, 0.0);
                fmu.step(h);
                let fz = fmu.get(fmu.v.fz);
                let e = expected(d) * (1.0 + c * sign * v);
                assert!((fz - e).abs() <= 1e-9 * e.max(1.0), "d = {d}: {fz} vs {e}");
                out.push((d, fz));
            }
            out
        };
    run(&mut fmu, -0.05e-3, dmax, &|d| table.force(d));
    let down = run(&mut fmu, dmax, -0.05e-3, &unloading);
    // The force reaches 0 at the residual depth, within one step's travel.
    let zero = down.iter().find(|s| s.1 == 0.0).unwrap().0;
    assert!(
        zero <= residual + 1e-12 && zero > residual - dstep - 1e-12,
        "{zero}"
    );
    assert!((fmu.get(fmu.v.residual_depth) - residual).abs() < 1e-15);
    run(&mut fmu, -0.05e-3, dmax, &unloading);
    run(&mut fmu, dmax, 2.2e-3, &|d| table.force(d));
    assert!((fmu.get(fmu.v.residual_depth) - rho * 2.2e-3).abs() < 1e-12);
    assert!(fmu.problems().is_empty(), "{:?}", fmu.problems());
}

/// The plastic memory belongs to the surface location: a foot that slides away
/// finds fresh foam, and finds its old dent when it comes back.
#[test]
fn plastic_memory_stays_where_the_surface_was_pressed() {
    let (_, table, ..) = presets().into_iter().nth(2).unwrap();
    let mut fmu = Fmu::new(&Setup::preset(FOAM));
    let press = |fmu: &mut Fmu, x: f64, d: f64| {
        fmu.pose(x, flat_z(d), FRAC_PI_2, 0.0, 0.0, 0.0);
        fmu.step(1e-3);
        fmu.get(fmu.v.fz)
    };
    press(&mut fmu, 0.0, 2e-3);
    press(&mut fmu, 0.0, -1e-3);
    // The edge covers x in [x - r - L, x - r]: at x = 0.06, [0.01, 0.05], untouched.
    let fresh = press(&mut fmu, 0.06, 1e-3);
    assert!(rel(fresh, table.force(1e-3)) < 1e-12, "{fresh}");
    press(&mut fmu, 0.06, -1e-3);
    let dented = press(&mut fmu, 0.0, 1e-3);
    let expected = table.force(2e-3 * (1e-3 - 0.6e-3) / (2e-3 - 0.6e-3));
    assert!(rel(dented, expected) < 1e-12, "{dented} vs {expected}");
    // Half on the dent, half fresh: x = 0.02 covers [-0.03, 0.01].
    press(&mut fmu, 0.0, -1e-3);
    let half = press(&mut fmu, 0.02, 1.0e-3);
    // [-0.01, 0.01] was not under the first press; the quadrature samples the
    // cells, so the boundary cell is resolved to a node spacing (0.3 mm of 40 mm).
    let mixed = 0.5 * table.force(1e-3) + 0.5 * expected;
    assert!(rel(half, mixed) < 0.01, "{half} vs {mixed}");
}

/// A vertical foot in foam: every station along the axis unloads from its own
/// maximum depth `dmax - s`, even though all of them press the same surface cell.
#[test]
fn a_vertical_foot_in_foam_unloads_station_by_station() {
    let (_, table, _, _, rho) = presets().into_iter().nth(2).unwrap();
    let mut fmu = Fmu::new(&Setup::preset(FOAM));
    let (dmax, d) = (3e-3, 2.5e-3);
    fmu.pose(0.0, -dmax, 0.0, 0.0, 0.0, 0.0);
    fmu.step(1e-3);
    assert!(rel(fmu.get(fmu.v.fz), table.integral(dmax) / L) < 1e-12);
    fmu.pose(0.0, -d, 0.0, 0.0, 0.0, 0.0);
    fmu.step(1e-3);
    let n = 100_000;
    let expected: f64 = (0..n)
        .map(|i| {
            let s = (i as f64 + 0.5) * d / n as f64;
            let (di, mi) = (d - s, dmax - s);
            let r = rho * mi;
            let f = if di <= r {
                0.0
            } else {
                table.force(mi * (di - r) / (mi - r))
            };
            f / L * d / n as f64
        })
        .sum();
    let fz = fmu.get(fmu.v.fz);
    assert!(rel(fz, expected) < 1e-3, "{fz} vs {expected}");
    assert!(fz < table.integral(d) / L, "unloading is below loading");
}

/// Friction, rubber flat edge at 1 mm (Fz = 20 N, mu = 1.0, cap 20 N), k = 2e4 N/m,
/// b = 10 N.s/m: a 0.1 mm displacement sticks with `Fx = -k u - b v`; 2 mm slips at
/// the cap and the anchor slides to `u = cap/k`; lifting releases the anchor.
#[test]
fn small_displacements_stick_large_ones_slip() {
    let mut fmu = Fmu::new(&Setup::preset(RUBBER));
    let (k, b, fz, mu) = (2e4, 10.0, 20.0, 1.0);
    let d = 1e-3;
    fmu.pose(0.0, flat_z(d), FRAC_PI_2, 0.0, 0.0, 0.0);
    fmu.step(1e-3);
    assert!(rel(fmu.get(fmu.v.fz), fz) < 1e-12);
    assert_eq!(fmu.get(fmu.v.fx), 0.0);
    assert_eq!(fmu.state(), 1);

    fmu.pose(1e-4, flat_z(d), FRAC_PI_2, 0.05, 0.0, 0.0);
    let stick = -k * 1e-4 - b * 0.05;
    assert!(
        (fmu.get(fmu.v.fx) - stick).abs() < 1e-9,
        "{}",
        fmu.get(fmu.v.fx)
    );
    assert!((fmu.get(fmu.v.tangential_displacement) - 1e-4).abs() < 1e-15);
    assert_eq!(fmu.state(), 1);
    // The friction force acts at the edge, r below the tip: My = Fz (r + L/2) - r Fx.
    let my = fz * (R + L / 2.0) - R * stick;
    assert!((fmu.get(fmu.v.my) - my).abs() < 1e-9 * my);
    fmu.step(1e-3);
    assert!(
        (fmu.get(fmu.v.fx) - stick).abs() < 1e-9,
        "still stuck after the step"
    );

    fmu.pose(2e-3, flat_z(d), FRAC_PI_2, 0.0, 0.0, 0.0);
    assert!(
        (fmu.get(fmu.v.fx) + mu * fz).abs() < 1e-9,
        "capped at mu Fz"
    );
    assert_eq!(fmu.state(), 2);
    fmu.step(1e-3);
    assert_eq!(fmu.state(), 2, "the step slipped");
    assert!((fmu.get(fmu.v.tangential_displacement) - mu * fz / k).abs() < 1e-12);
    // The anchor slid: backing off by cap/k unloads the spring completely.
    fmu.pose(2e-3 - mu * fz / k, flat_z(d), FRAC_PI_2, 0.0, 0.0, 0.0);
    assert!(fmu.get(fmu.v.fx).abs() < 1e-9, "{}", fmu.get(fmu.v.fx));
    assert_eq!(fmu.state(), 1);

    // Lift off: no contact, anchor released; touch down elsewhere: a fresh anchor.
    fmu.pose(0.0, flat_z(-1e-3), FRAC_PI_2, 0.0, 0.0, 0.0);
    fmu.step(1e-3);
    assert_eq!(fmu.state(), 0);
    assert_eq!((fmu.get(fmu.v.fx), fmu.get(fmu.v.fz)), (0.0, 0.0));
    fmu.pose(0.03, flat_z(d), FRAC_PI_2, 0.0, 0.0, 0.0);
    fmu.step(1e-3);
    assert_eq!(fmu.get(fmu.v.fx), 0.0);
    assert_eq!(fmu.state(), 1);
}

/// Push-off: a foot pushing backwards and down slides only once `|Fx|` would
/// exceed `mu Fz`, and keeps `|Fx| = mu Fz` while sliding.
#[test]
fn a_foot_pushing_off_slides_at_the_friction_limit() {
    let mu = 0.5;
    let mut fmu = Fmu::new(&Setup::preset(CARDBOARD).with("friction_coefficient", mu));
    let (h, vx) = (1e-3, -0.02);
    let mut slipped = 0;
    let mut x = 0.0;
    for i in 0..200 {
        x += vx * h;
        // The tip disc of the foot tilted 1.3 rad is `d` deep.
        let d = 1.5e-3 + 1e-3 * (i as f64 / 200.0);
        let z = R - R * 1.3f64.cos() - d;
        fmu.pose(x, z, 1.3, vx, -5e-3, 0.0);
        fmu.step(h);
        let (fx, fz) = (fmu.get(fmu.v.fx), fmu.get(fmu.v.fz));
        assert!(fx.abs() <= mu * fz * (1.0 + 1e-12), "step {i}: {fx} {fz}");
        if fmu.state() == 2 {
            slipped += 1;
            assert!((fx.abs() - mu * fz).abs() <= 1e-12 * fz);
            assert!(fx > 0.0, "the ground pushes the foot forward");
        }
    }
    assert!(slipped > 150, "{slipped} slipping steps");
}

/// Energy over a slow (0.5 mm/s) load-unload cycle of a flat edge. Loading takes
/// `(1 + c v) G(dmax)`, unloading returns `(1 - c v)(1 - rho) G(dmax)`, so
/// `E_dissipated = rho G + c v (2 - rho) G`: the rate term only (`2 c v G`) for an
/// elastic preset, plus the plastic area `rho G` for foam.
#[test]
fn a_slow_cycle_dissipates_only_the_rate_term_unless_plastic() {
    let cases = [(RUBBER, 1.5e-3), (SPONGE, 25e-3), (FOAM, 2e-3)];
    for (law, (preset, dmax)) in [EDGE, TIP].into_iter().flat_map(|l| cases.map(|c| (l, c))) {
        let (name, table, c, _, rho) = presets().into_iter().nth(preset as usize).unwrap();
        let name = format!("{name} (normal law {law})");
        let mut fmu = Fmu::new(&Setup::preset(preset).int("normal_law", law));
        let (v, h): (f64, f64) = (0.5e-3, 1e-3);
        let n = ((dmax + 0.1e-3) / (v * h)).round() as usize;
        let mut peak_elastic: f64 = 0.0;
        for (range, sign) in [
            ((0..=n).collect::<Vec<_>>(), 1.0),
            ((0..=n).rev().collect(), -1.0),
        ] {
            for i in range {
                let d = -0.1e-3 + v * h * i as f64;
                fmu.pose(0.0, flat_z(d), FRAC_PI_2, 0.0, -sign * v, 0.0);
                fmu.step(h);
                peak_elastic = peak_elastic.max(fmu.get(fmu.v.elastic_energy));
            }
        }
        let g = table.integral(dmax);
        let expected = rho * g + c * v * (2.0 - rho) * g;
        let dissipated = fmu.get(fmu.v.dissipated_energy);
        assert!(
            rel(peak_elastic, (1.0 - rho) * g) < 1e-3,
            "{name}: {peak_elastic} vs {g}"
        );
        assert!(
            rel(dissipated, expected) < 1e-3,
            "{name}: dissipated {dissipated} J, expected {expected} J"
        );
        assert_eq!(fmu.get(fmu.v.elastic_energy), 0.0);
        if rho == 0.0 {
            assert!(
                dissipated < 1.01 * 2.0 * c * v * g,
                "{name}: {dissipated} J of {g} J"
            );
        } else {
            assert!(dissipated > 0.25 * g, "{name}: {dissipated} J of {g} J");
        }
        println!(
            "{name}: G(dmax) = {g:.6} J, dissipated {dissipated:.3e} J (expected {expected:.3e} J)"
        );
    }
}

/// Elastic energy is the integral of the curve for an elastic flat edge, and the
/// work balance `work = dissipated + elastic` holds at every step.
#[test]
fn work_balances_stored_and_dissipated_energy() {
    let table = Table(vec![(0.0, 0.0), (1.5e-3, 30.0)]);
    let mut fmu = Fmu::new(&Setup::preset(RUBBER));
    fmu.pose(0.0, flat_z(1e-3), FRAC_PI_2, 0.0, 0.0, 0.0);
    assert!(rel(fmu.get(fmu.v.elastic_energy), table.integral(1e-3)) < 1e-12);
    for i in 0..50 {
        let t = i as f64 * 1e-3;
        fmu.pose(
            0.003 * t,
            flat_z(1e-3 + 0.01 * t),
            1.4 + t,
            0.003,
            -0.01,
            1.0,
        );
        fmu.step(1e-3);
        let (w, d, e) = (
            fmu.get(fmu.v.work),
            fmu.get(fmu.v.dissipated_energy),
            fmu.get(fmu.v.elastic_energy),
        );
        assert!((w - d - e).abs() < 1e-15 * w.abs().max(1.0));
    }
}

/// The stick spring is conservative: a tilted foot pressed into elastic rubber
/// without rate damping or tangential damping, rolling to and fro about its
/// contact and sliding a little while it sticks, gets back all the work it did, so
/// the dissipated energy stays at the trapezoidal rule's error (rolling must not
/// stretch the spring for free). Measured at h = 10 us: 3.8e-9 J against 2.5e-4 J
/// stored at the peak (1.5e-5), falling as h^2 (1.5e-8 J at 20 us, 9.5e-10 J at
/// 5 us). Measuring the stretch at the disc's lowest point instead (as this model
/// first did) dissipated 1.5e-3 J here, with the foot slipping.
#[test]
fn a_sticking_foot_that_rocks_dissipates_nothing() {
    for law in [EDGE, TIP] {
        rock(law);
    }
}

fn rock(law: i32) {
    let setup = Setup::preset(RUBBER)
        .int("normal_law", law)
        .with("rate_coefficient", 0.0)
        .with("tangential_damping", 0.0)
        .with("friction_coefficient", 10.0);
    let mut fmu = Fmu::new(&setup);
    let (h, period) = (1e-5, 0.02);
    let omega = 2.0 * std::f64::consts::PI / period;
    let (mut worst, mut peak, mut peak_u) = (0.0f64, 0.0f64, 0.0f64);
    let mut first = None;
    // The anchor's station: the middle of the first penetrating interval (edge law),
    // the tip disc (tip law: where its point load acts).
    let (p0, d0) = (0.6f64, 1e-3);
    let s_a = if law == EDGE {
        0.5 * d0 / p0.cos()
    } else {
        0.0
    };
    let pose = |t: f64| {
        let pitch = p0 + 0.2 * (omega * t).sin();
        let s2 = (2.0 * omega * t).sin();
        // Rolling about the anchored point, plus a 20 um slide.
        let x = (R + s_a) * (pitch.sin() - p0.sin()) - R * (pitch - p0) + 2e-5 * s2;
        // The tip disc d0 deep, breathing by 0.3 mm.
        let z = R - R * pitch.cos() - d0 - 0.3e-3 * s2;
        (x, z, pitch)
    };
    let n = (3.0 * period / h).round() as usize;
    for i in 0..=n {
        let t = i as f64 * h;
        let (x, z, pitch) = pose(t);
        let (x1, z1, p1) = pose(t + 1e-7);
        fmu.pose(
            x,
            z,
            pitch,
            (x1 - x) / 1e-7,
            (z1 - z) / 1e-7,
            (p1 - pitch) / 1e-7,
        );
        fmu.step(h);
        assert_eq!(fmu.state(), 1, "step {i}: the foot sticks");
        // From the first step on: that one jumps from the start pose into the rubber.
        let dissipated = fmu.get(fmu.v.dissipated_energy);
        let base = *first.get_or_insert(dissipated);
        worst = worst.max((dissipated - base).abs());
        peak = peak.max(fmu.get(fmu.v.elastic_energy));
        peak_u = peak_u.max(fmu.get(fmu.v.tangential_displacement).abs());
    }
    eprintln!(
        "rolling foot (normal law {law}): |dissipated| <= {worst:.2e} J, peak stored {peak:.3e} J, peak spring extension {peak_u:.2e} m"
    );
    assert!(peak > 1e-4, "{peak}");
    assert!(
        peak_u > 1e-5 && peak_u < 3e-5,
        "the spring follows the slide only: {peak_u}"
    );
    assert!(
        worst < 5e-5 * peak,
        "{worst} J dissipated by a conservative contact"
    );
}

/// The tip law (normal_law = tip): the table's force at the capsule's deepest depth,
/// acting at the deepest end disc's lowest point. A foot pressed toe down at pitch
/// `p` with its tip disc `d` deep gets `Fz = F(d) (1 + c dd/dt)`, with the depth rate of
/// that point `dd/dt = -vz + r sin(p) pitch_rate`, and, the point lying `r sin(p)` behind
/// the tip, `My = r sin(p) Fz`; heel down it acts at the heel disc, `(r + L) sin(p)`
/// behind the tip. Stored energy: the curve's integral `G(d)`.
#[test]
fn the_tip_law_puts_the_whole_table_force_at_the_deepest_point() {
    for (index, (name, table, c, _, rho)) in presets().into_iter().enumerate() {
        if rho > 0.0 {
            continue; // plastic: below
        }
        let mut fmu = Fmu::new(&Setup::preset(index as i32).int("normal_law", TIP));
        for pitch in [0.0, 0.3, 36.4f64.to_radians(), -0.8] {
            for d in [0.05e-3, 0.5e-3, 1e-3, 3e-3, 6.5e-3, 12e-3, 25e-3] {
                let z = R - R * pitch.cos() - d;
                let (vz, w) = (-0.05, 0.4);
                fmu.pose(0.0, z, pitch, 0.0, vz, w);
                let rate = 1.0 + c * (-vz + R * pitch.sin() * w);
                let expected = table.force(d) * rate;
                let fz = fmu.get(fmu.v.fz);
                assert!(
                    rel(fz, expected) < 1e-12,
                    "{name} {pitch} {d}: {fz} vs {expected}"
                );
                // The stick spring is not stretched yet; its damper (10 N s/m) sees
                // the x velocity of the foot's surface at the loaded point, which the
                // pitch rate moves: vx - w r (cos p - 1). It acts there, r (cos p - 1)
                // above the tip.
                let lever_z = R * (pitch.cos() - 1.0);
                let fx_expected = -10.0 * (0.0 - w * lever_z);
                let fx = fmu.get(fmu.v.fx);
                assert!(
                    (fx - fx_expected).abs() < 1e-12,
                    "{name}: fx {fx} vs {fx_expected}"
                );
                let my = fmu.get(fmu.v.my);
                let my_expected = R * pitch.sin() * fz + fx * lever_z;
                assert!(
                    (my - my_expected).abs() < 1e-12 * fz,
                    "{name} {pitch} {d}: My {my} vs {my_expected}"
                );
                assert!((fmu.get(fmu.v.depth) - d).abs() < 1e-15);
                let g = fmu.get(fmu.v.elastic_energy);
                assert!(rel(g, table.integral(d)) < 1e-12, "{name}: {g}");
            }
        }
        // Heel down (pitch beyond 90 deg): the heel disc carries the load.
        let (pitch, d) = (2.0f64, 1e-3);
        let z = R - (R + L) * pitch.cos() - d;
        fmu.pose(0.0, z, pitch, 0.0, 0.0, 0.0);
        let fz = fmu.get(fmu.v.fz);
        assert!(rel(fz, table.force(d)) < 1e-12, "{name}: heel {fz}");
        let my = fmu.get(fmu.v.my);
        assert!(
            (my - (R + L) * pitch.sin() * fz).abs() < 1e-12 * fz,
            "{name}: {my}"
        );
    }
}

/// A foot tilted toe down: the edge law spreads the table along the penetrating part
/// (`F(d(s))/L` with `d(s) = d - s cos p`, so `Fz = (G(d) - G(d - L cos p)) / (L cos p)`
/// for the part inside `[0, L]`), the tip law gives the table force: for rubber at 1 mm
/// and 36.4 deg (the jumper's start), 0.31 N against 20 N.
#[test]
fn a_tilted_tip_gets_the_table_force_only_under_the_tip_law() {
    let (_, table, ..) = presets().into_iter().next().unwrap();
    let (pitch, d) = (36.4f64.to_radians(), 1e-3);
    let z = R - R * pitch.cos() - d;
    let mut forces = [0.0; 2];
    for law in [EDGE, TIP] {
        let mut fmu = Fmu::new(&Setup::preset(RUBBER).int("normal_law", law));
        fmu.pose(0.0, z, pitch, 0.0, 0.0, 0.0);
        forces[law as usize] = fmu.get(fmu.v.fz);
    }
    let spread = table.integral(d) / (L * pitch.cos());
    assert!(rel(forces[0], spread) < 1e-12, "{forces:?} vs {spread}");
    assert!(rel(forces[1], 20.0) < 1e-12, "{forces:?}");
    assert!((forces[0] - 0.3106).abs() < 1e-4, "{forces:?}");
}

/// Plastic foam under the tip law: a vertical foot loaded to `dmax` and withdrawn
/// follows the unloading curve `F(dmax (d - rho dmax) / (dmax - rho dmax))` at its tip
/// and reaches zero force at the residual depth `rho dmax`; pressed again it retraces
/// that curve up to `dmax`, then the loading curve.
#[test]
fn the_tip_law_unloads_plastic_foam_along_the_unloading_curve() {
    let (_, table, _, _, rho) = presets().into_iter().nth(FOAM as usize).unwrap();
    let mut fmu = Fmu::new(
        &Setup::preset(FOAM)
            .int("normal_law", TIP)
            .with("rate_coefficient", 0.0),
    );
    let dmax = 2e-3;
    let depths: Vec<f64> = (0..=40)
        .map(|i| dmax * i as f64 / 40.0)
        .chain((0..=40).rev().map(|i| dmax * i as f64 / 40.0))
        .chain((0..=48).map(|i| dmax * 1.2 * i as f64 / 48.0))
        .collect();
    let mut loaded = false;
    for d in depths {
        fmu.pose(0.0, -d, 0.0, 0.0, 0.0, 0.0);
        fmu.step(1e-3);
        loaded |= d >= dmax;
        let expected = if !loaded || d >= dmax {
            table.force(d)
        } else if d <= rho * dmax {
            0.0
        } else {
            table.force(dmax * (d - rho * dmax) / (dmax - rho * dmax))
        };
        let fz = fmu.get(fmu.v.fz);
        assert!(
            (fz - expected).abs() <= 1e-9 * expected.max(1.0),
            "depth {d}: {fz} vs {expected}"
        );
    }
    assert!(rel(fmu.get(fmu.v.residual_depth), rho * 2.4e-3) < 1e-9);
}

/// The tip law's flat foot: tip and heel within 1 nm load mid-edge (the probe's
/// uniform-load moment `F (r + L/2)`); tilted by 1 urad either way (40 nm over the
/// edge) the whole table force goes to the lower end, `r` (tip) or `r + L` (heel)
/// behind the tip, with the same force.
#[test]
fn the_tip_law_loads_a_flat_foot_mid_edge_and_a_tilted_one_at_its_lower_end() {
    let (_, table, ..) = presets().into_iter().next().unwrap();
    let mut fmu = Fmu::new(&Setup::preset(RUBBER).int("normal_law", TIP));
    let d = 1e-3;
    for (tilt, lever) in [(0.0, R + L / 2.0), (-1e-6, R), (1e-6, R + L)] {
        let pitch = FRAC_PI_2 + tilt;
        // The deeper end disc d deep: the tip's lowest point, or the heel's.
        let z = if tilt <= 0.0 {
            R - R * pitch.cos() - d
        } else {
            R - (R + L) * pitch.cos() - d
        };
        fmu.pose(0.0, z, pitch, 0.0, 0.0, 0.0);
        let fz = fmu.get(fmu.v.fz);
        assert!(rel(fz, table.force(d)) < 1e-9, "tilt {tilt}: {fz}");
        let my = fmu.get(fmu.v.my);
        assert!(
            (my - lever * pitch.sin() * fz).abs() < 1e-9 * fz,
            "tilt {tilt}: My {my} vs {}",
            lever * pitch.sin() * fz
        );
    }
}
