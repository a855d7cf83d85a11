//! The F/T sensor's 4th-order Bessel low-pass (2.5 kHz corner at 10 kHz sampling)
//! against its analog prototype.

use manipulator::sensors::{
    BESSEL4_DELAY_POLES, BesselLowPass, bessel4_analog, bessel4_delay_corner,
};
use nalgebra::Complex;
use std::f64::consts::PI;

const RATE: f64 = 10_000.0;
const CORNER: f64 = 2_500.0;

fn db(h: Complex<f64>) -> f64 {
    20.0 * h.norm().log10()
}

#[test]
fn prototype_poles_are_the_bessel_polynomial_roots() {
    // (s^2 - 2 Re p1 s + |p1|^2)(s^2 - 2 Re p2 s + |p2|^2) = s^4 + 10 s^3 + 45 s^2 + 105 s + 105
    let [p1, p2] = BESSEL4_DELAY_POLES;
    let (a1, b1, a2, b2) = (-2.0 * p1.re, p1.norm_sqr(), -2.0 * p2.re, p2.norm_sqr());
    let c = [a1 + a2, b1 + b2 + a1 * a2, a1 * b2 + a2 * b1, b1 * b2];
    for (got, want) in c.iter().zip([10.0, 45.0, 105.0, 105.0]) {
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
    // The -3 dB frequency of the unit-delay prototype (2.11391767 rad/s in the tables).
    assert!(
        (bessel4_delay_corner() - 2.113_917_67).abs() < 1e-7,
        "{}",
        bessel4_delay_corner()
    );
}

#[test]
fn unity_dc_gain_and_minus_3_db_at_the_corner() {
    let f = BesselLowPass::design(CORNER, RATE);
    assert!((f.response(0.0, RATE).norm() - 1.0).abs() < 1e-12);
    // Pre-warping puts the digital corner exactly where the analog one is.
    assert!((db(f.response(CORNER, RATE)) - db(bessel4_analog(CORNER, CORNER))).abs() < 1e-9);
    assert!((bessel4_analog(CORNER, CORNER).norm() - 0.5f64.sqrt()).abs() < 1e-9);
    println!("coefficients: {:#?}", f.sections);
}

/// The bilinear map: the digital response at f is the analog one at the warped
/// frequency (K / 2 pi) tan(pi f / fs), K = wc / tan(wc T / 2), to rounding.
#[test]
fn digital_response_is_the_analog_one_at_the_warped_frequency() {
    let f = BesselLowPass::design(CORNER, RATE);
    let k = 2.0 * PI * CORNER / (PI * CORNER / RATE).tan();
    for hz in [10.0, 250.0, 1000.0, 2500.0, 4000.0, 4900.0] {
        let warped = k * (PI * hz / RATE).tan() / (2.0 * PI);
        let (d, a) = (f.response(hz, RATE), bessel4_analog(warped, CORNER));
        assert!((d - a).norm() < 1e-12, "{hz} Hz: {d} vs {a}");
    }
}

/// Against the prototype at the same frequency: the bilinear transform compresses the
/// frequency axis (at fs/4 pre-warping, by pi/4 near DC), so the digital filter is the
/// analog one at 0.79 f at low frequencies: slightly less attenuation and phase.
#[test]
fn magnitude_and_phase_against_the_analog_prototype() {
    let f = BesselLowPass::design(CORNER, RATE);
    // (frequency, magnitude tolerance dB, phase tolerance deg): honest bounds from the
    // warping, about 1.3x the measured differences printed below.
    for (hz, tol_db, tol_deg) in [
        (250.0, 0.02, 3.5),
        (1000.0, 0.25, 12.0),
        (2500.0, 1e-9, 1e-7),
    ] {
        let (d, a) = (f.response(hz, RATE), bessel4_analog(hz, CORNER));
        let (dm, dp) = (db(d) - db(a), (d.arg() - a.arg()).to_degrees());
        println!(
            "{hz:6} Hz: digital {:8.4} dB {:8.3} deg, analog {:8.4} dB {:8.3} deg, diff {dm:+.4} dB {dp:+.3} deg",
            db(d),
            d.arg().to_degrees(),
            db(a),
            a.arg().to_degrees()
        );
        assert!(dm.abs() <= tol_db, "{hz} Hz magnitude {dm} dB");
        assert!(dp.abs() <= tol_deg, "{hz} Hz phase {dp} deg");
    }
}

fn step_overshoot(corner: f64, rate: f64) -> f64 {
    let f = BesselLowPass::design(corner, rate);
    let mut s = [0.0; 4];
    let n = (rate / corner * 20.0) as usize;
    let peak = (0..n).map(|_| f.step(&mut s, 1.0)).fold(f64::MIN, f64::max);
    peak - 1.0
}

/// The analog prototype overshoots 0.84 % (Bessel's tabulated value); the bilinear
/// design at 10 kHz overshoots 9.3 %: with the corner at fs/4 the frequency warping
/// makes the group delay rise from 0.79x the analog's at DC to about 1.6x at the
/// corner, so the linear phase, and with it the clean step, is lost. This is a
/// property of the specified design (bilinear, pre-warped at 2.5 kHz, at 10 kHz),
/// not of the implementation (see the warped-frequency identity test). The same design
/// sampled 10x faster is within 0.1 % of the prototype.
#[test]
fn step_response_overshoot() {
    let analog = step_overshoot(CORNER, 1e7);
    let digital = step_overshoot(CORNER, RATE);
    let fast = step_overshoot(CORNER, 10.0 * RATE);
    println!(
        "step overshoot: analog prototype {:.3} %, digital at 10 kHz {:.3} %, digital at 100 kHz {:.3} %",
        100.0 * analog,
        100.0 * digital,
        100.0 * fast
    );
    assert!((analog - 0.0084).abs() < 0.0003, "{analog}");
    assert!((digital - 0.0926).abs() < 0.001, "{digital}");
    assert!(fast < 0.01 && (fast - analog).abs() < 0.001, "{fast}");
    let f = BesselLowPass::design(CORNER, RATE);
    let mut s = [0.0; 4];
    let y: Vec<f64> = (0..200).map(|_| f.step(&mut s, 1.0)).collect();
    assert!((y[199] - 1.0).abs() < 1e-12);
    // Settled from a steady state: no transient.
    let mut s = f.steady(3.0);
    assert!((f.step(&mut s, 3.0) - 3.0).abs() < 1e-12);
}

/// Low-frequency group delay: analog 2.1139 / wc = 134.6 us; digital the analog's
/// times K T / 2 = (pi/4) / tan(pi/4) (the frequency compression), 105.7 us.
#[test]
fn low_frequency_group_delay() {
    let f = BesselLowPass::design(CORNER, RATE);
    let wc = 2.0 * PI * CORNER;
    let delay = |h: &dyn Fn(f64) -> Complex<f64>, hz: f64| {
        let d = 1e-3;
        -((h(hz + d) / h(hz - d)).arg()) / (2.0 * PI * 2.0 * d)
    };
    let analog = delay(&|hz| bessel4_analog(hz, CORNER), 10.0);
    let digital = delay(&|hz| f.response(hz, RATE), 10.0);
    let predicted_ratio = (wc / (2.0 * RATE)) / (wc / (2.0 * RATE)).tan();
    println!(
        "group delay at 10 Hz: analog {:.2} us, digital {:.2} us, ratio {:.4} (predicted {:.4})",
        analog * 1e6,
        digital * 1e6,
        digital / analog,
        predicted_ratio
    );
    assert!((analog - bessel4_delay_corner() / wc).abs() < 1e-3 * analog);
    assert!((digital / analog - predicted_ratio).abs() < 1e-3);
}
