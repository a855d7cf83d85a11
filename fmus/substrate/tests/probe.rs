//! The probe protocol (fmus/substrate/README.md, docs/rigs-and-protocols.md): a flat foot edge (pitch +-90 deg) pressed
//! down at a constant 0.5 mm/s through doStep calls; depth 0 is where the force first
//! exceeds 0.1 N. The force-depth curve reproduces each preset's table.
//!
//! Two facts shape the comparison, both stated in the README:
//! * the probe's zero lies `d0 = F^-1(0.1 N)` past the geometric first contact
//!   (5 um for rubber, 17 um for cardboard and foam, 63 um for sponge, 0.6 mm for
//!   turf), so the probe curve is the table shifted by `d0`: the table point
//!   `(d_k, F_k)` appears at probe depth `d_k - d0`;
//! * the rate factor at 0.5 mm/s is `1 + c * 0.5e-3`, at most 1.001 (sponge).
//!
//! Tolerance: the probe samples the curve every 0.5 um of travel (1 ms steps) and is
//! interpolated linearly between samples, which is exact on each linear piece and
//! off by at most `|change of slope| * 0.5 um / 4` at a table point; against the bare
//! table the rate factor adds `c v F_k`.

mod common;

use common::{Fmu, L, R, Setup, flat_z, presets};
use std::f64::consts::FRAC_PI_2;

const SPEED: f64 = 0.5e-3;
const STEP: f64 = 1e-3;

/// The normal laws: 0 edge, 1 tip. Both must reproduce the tables.
const LAWS: [i32; 2] = [0, 1];

/// Presses the edge from 0.1 mm above the surface to `to_depth` under normal law
/// `law`; returns the (geometric depth, fz, my, fx, tangential state) after each step.
fn probe(preset: i32, pitch: f64, to_depth: f64, law: i32) -> Vec<(f64, f64, f64, f64, i32)> {
    let mut fmu = Fmu::new(&Setup::preset(preset).int("normal_law", law));
    let start = -0.1e-3;
    let n = ((to_depth - start) / (SPEED * STEP)).ceil() as usize;
    let mut out = Vec::with_capacity(n);
    for i in 0..=n {
        let depth = start + SPEED * STEP * i as f64;
        fmu.pose(0.0, flat_z(depth), pitch, 0.0, -SPEED, 0.0);
        fmu.step(STEP);
        let (fz, my, fx) = (fmu.get(fmu.v.fz), fmu.get(fmu.v.my), fmu.get(fmu.v.fx));
        out.push((depth, fz, my, fx, fmu.state()));
    }
    assert!(fmu.problems().is_empty(), "{:?}", fmu.problems());
    out
}

/// Linear interpolation of column `col(sample)` at geometric depth `d`.
fn at(samples: &[(f64, f64, f64, f64, i32)], d: f64) -> f64 {
    let i = samples
        .partition_point(|s| s.0 <= d)
        .clamp(1, samples.len() - 1);
    let (a, b) = (samples[i - 1], samples[i]);
    a.1 + (b.1 - a.1) * (d - a.0) / (b.0 - a.0)
}

#[test]
fn the_probe_curve_reproduces_every_preset_table() {
    for law in LAWS {
        for (index, (name, table, c, _, _)) in presets().into_iter().enumerate() {
            probe_reproduces(law, index as i32, name, &table, c);
        }
    }
}

fn probe_reproduces(law: i32, index: i32, name: &str, table: &common::Table, c: f64) {
    let name = format!("{name} (normal law {law})");
    {
        let last = table.0.last().unwrap().0;
        let samples = probe(index, FRAC_PI_2, last + 0.2e-3, law);
        let rate = 1.0 + c * SPEED;

        // Probe zero: the first sample above 0.1 N, interpolated on the first segment.
        let k = samples.iter().position(|s| s.1 > 0.1).unwrap();
        let (a, b) = (samples[k - 1], samples[k]);
        let zero = a.0 + (0.1 - a.1) * (b.0 - a.0) / (b.1 - a.1);
        let slope = table.0[1].1 / table.0[1].0;
        let d0 = 0.1 / (slope * rate);
        assert!(
            (zero - d0).abs() < 1e-12,
            "{name}: probe zero at {zero} m of travel past first contact, expected d0 = {d0}"
        );

        println!("{name}: probe zero {:.2} um past first contact", zero * 1e6);
        for k in 1..table.0.len() {
            let (dk, fk) = table.0[k];
            let probe_depth = dk - zero;
            let measured = at(&samples, probe_depth + zero);
            let sampling = table.slope_change_at(k) * SPEED * STEP / 4.0;
            let tight = sampling + 1e-9 * fk;
            assert!(
                (measured - fk * rate).abs() <= tight,
                "{name}: at probe depth {:.4} mm: {measured} N vs table {fk} N x rate factor {rate} (tolerance {tight} N)",
                probe_depth * 1e3
            );
            let against_table = c * SPEED * fk + sampling + 1e-9 * fk;
            assert!((measured - fk).abs() <= against_table);
            println!(
                "  table {:>5.2} mm {:>5.1} N -> probe depth {:>7.4} mm: {:>8.4} N ({:+.3} %, rate factor {:+.3} %)",
                dk * 1e3,
                fk,
                probe_depth * 1e3,
                measured,
                (measured / fk - 1.0) * 100.0,
                (rate - 1.0) * 100.0
            );
        }

        // A flat edge: no tangential load, the moment of a uniform load over the edge.
        for s in samples.iter().filter(|s| s.1 > 0.0) {
            assert_eq!(s.3, 0.0, "{name}: no sideways force");
            assert_eq!(s.4, 1, "{name}: stuck");
            assert!(
                (s.2 - s.1 * (R + L / 2.0)).abs() <= 1e-12 * s.1,
                "{name}: My {s:?}"
            );
        }
    }
}

#[test]
fn the_probe_is_mirror_symmetric_in_pitch() {
    for law in LAWS {
        let plus = probe(1, FRAC_PI_2, 7.5e-3, law);
        let minus = probe(1, -FRAC_PI_2, 7.5e-3, law);
        mirror(&plus, &minus);
    }
}

fn mirror(plus: &[(f64, f64, f64, f64, i32)], minus: &[(f64, f64, f64, f64, i32)]) {
    for (p, m) in plus.iter().zip(minus) {
        assert!((p.1 - m.1).abs() <= 1e-12 * p.1.max(1.0), "{p:?} {m:?}");
        assert!(
            (p.2 + m.2).abs() <= 1e-12 * p.2.abs().max(1.0),
            "{p:?} {m:?}"
        );
    }
}
