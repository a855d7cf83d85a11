//! The F/T sensor's 4th-order Bessel low-pass (2.5 kHz corner at 10 kHz sampling)
//! against its analog prototype: the step-invariant design (the default) and the
//! bilinear one (`ft.filter_design` 1).

use manipulator::sensors::{
    BESSEL4_DELAY_POLES, BesselLowPass, FilterDesign, bessel4_analog, bessel4_delay_corner,
};
use nalgebra::Complex;
use std::f64::consts::PI;

const RATE: f64 = 10_000.0;
const CORNER: f64 = 2_500.0;

fn db(h: Complex<f64>) -> f64 {
    20.0 * h.norm().log10()
}

fn bilinear() -> BesselLowPass {
    BesselLowPass::bilinear(CORNER, RATE)
}

fn step_invariant() -> BesselLowPass {
    let f = BesselLowPass::new(FilterDesign::StepInvariant, CORNER, RATE);
    assert_eq!(f.design(), FilterDesign::StepInvariant);
    f
}

fn sections(f: &BesselLowPass) -> [manipulator::sensors::Biquad; 2] {
    match f {
        BesselLowPass::Bilinear { sections } => *sections,
        _ => panic!("not bilinear"),
    }
}

/// The analog prototype's step response, independently of the filter code: partial
/// fractions of `H(s)/s = K / (s prod(s - p_i))`, `K = prod(-p_i)` (unit DC gain),
/// over the four poles scaled for -3 dB at `corner`.
fn analog_step(t: f64, corner: f64) -> f64 {
    let scale = 2.0 * PI * corner / bessel4_delay_corner();
    let [p1, p2] = BESSEL4_DELAY_POLES.map(|p| p * scale);
    let poles = [p1, p1.conj(), p2, p2.conj()];
    let k = poles.iter().fold(Complex::new(1.0, 0.0), |a, p| a * -p);
    let mut y = Complex::new(1.0, 0.0);
    for (i, p) in poles.iter().enumerate() {
        let mut d = *p;
        for (j, q) in poles.iter().enumerate() {
            if i != j {
                d *= p - q;
            }
        }
        y += k * (p * t).exp() / d;
    }
    y.re
}

/// Group delay (s) of `h` (of a frequency in Hz) at `hz`, by a central difference.
fn group_delay(h: &dyn Fn(f64) -> Complex<f64>, hz: f64) -> f64 {
    let d = 1e-3;
    -((h(hz + d) / h(hz - d)).arg()) / (2.0 * PI * 2.0 * d)
}

#[test]
fn step_invariant_dc_gain_is_one() {
    let f = step_invariant();
    let dc = f.response(0.0, RATE);
    println!("step-invariant DC gain {dc}");
    assert!((dc - 1.0).norm() < 1e-12, "{dc}");
    // Settled from a steady state: no transient, and a long step settles to 1.
    let mut s = f.steady(3.0);
    for _ in 0..10 {
        assert!((f.step(&mut s, 3.0) - 3.0).abs() < 1e-12);
    }
    let mut s = [0.0; 4];
    let y: Vec<f64> = (0..200).map(|_| f.step(&mut s, 1.0)).collect();
    assert!((y[199] - 1.0).abs() < 1e-12, "{}", y[199]);
    if let BesselLowPass::StepInvariant { ad, bd, c } = f {
        println!("Ad = {ad:.6}Bd = {bd:.6}C = {c}");
    }
}

/// The defining property: for a step at t = 0 the k-th output is the analog
/// prototype's step response at t = k T (the ZOH holds a step exactly).
#[test]
fn step_invariant_step_response_is_the_analog_one_at_the_samples() {
    let f = step_invariant();
    let mut s = [0.0; 4];
    let mut worst = 0.0f64;
    for k in 0..400 {
        let t = k as f64 / RATE;
        let (d, a) = (f.step(&mut s, 1.0), analog_step(t, CORNER));
        if k < 8 {
            println!("t = {:5.1} us: digital {d:.9}, analog {a:.9}", t * 1e6);
        }
        worst = worst.max((d - a).abs());
    }
    println!("largest |digital - analog| over 400 samples: {worst:e}");
    assert!(worst < 1e-9, "{worst}");
    // Also at another rate and corner (the design is not special to fs/4).
    let f = BesselLowPass::step_invariant(300.0, 7_000.0);
    let mut s = [0.0; 4];
    for k in 0..300 {
        let (d, a) = (f.step(&mut s, 1.0), analog_step(k as f64 / 7_000.0, 300.0));
        assert!((d - a).abs() < 1e-9, "{k}: {d} vs {a}");
    }
}

/// Overshoot: the analog prototype's continuous peak (0.835 %; 0.84 % in the
/// tables), the step-invariant filter's samples (0.813 %: the analog response at the
/// samples, whose peak misses the continuous one by 0.02 points) and the bilinear
/// design's (9.26 %).
#[test]
fn step_invariant_overshoot_is_the_bessel_one() {
    let dt = 1e-8;
    let analog = (0..200_000)
        .map(|k| analog_step(k as f64 * dt, CORNER))
        .fold(f64::MIN, f64::max)
        - 1.0;
    let f = step_invariant();
    let mut s = [0.0; 4];
    let digital = (0..400)
        .map(|_| f.step(&mut s, 1.0))
        .fold(f64::MIN, f64::max)
        - 1.0;
    let b = bilinear();
    let mut s = [0.0; 4];
    let bilinear = (0..400)
        .map(|_| b.step(&mut s, 1.0))
        .fold(f64::MIN, f64::max)
        - 1.0;
    println!(
        "step overshoot: analog {:.4} %, step-invariant {:.4} %, bilinear {:.3} %",
        100.0 * analog,
        100.0 * digital,
        100.0 * bilinear
    );
    // The samples' peak is the analog response at t = 300 us; the continuous peak
    // falls between samples, so the samples show 0.813 %, not 0.835 %.
    let sampled = (0..400)
        .map(|k| analog_step(k as f64 / RATE, CORNER))
        .fold(f64::MIN, f64::max)
        - 1.0;
    assert!((analog - 0.0084).abs() < 0.0002, "{analog}");
    assert!((digital - sampled).abs() < 1e-12, "{digital} vs {sampled}");
    assert!((digital - 0.0084).abs() < 0.0003, "{digital}");
    assert!(digital <= analog);
    assert!((bilinear - 0.0926).abs() < 0.001, "{bilinear}");
}

/// Low-frequency group delay: the analog prototype's 2.1139 / wc plus the hold's
/// T/2, within 1 us (measured -0.58 us, 0.3 % of the delay). At DC the delay of
/// the step-invariant filter is T sum_k (1 - s(kT)) (the impulse response's
/// centroid), a rectangle rule of the analog delay, the integral of (1 - s). By
/// Euler-Maclaurin they differ by T/2 (1 - s(0)) = T/2 plus terms in the odd
/// derivatives of (1 - s) at 0; for a 4th-order low-pass the first and third vanish,
/// and the fifth's, (B6/6!) T^6 s^(5)(0) = 1050 (wc' T)^5 T / 30240 with wc' = wc /
/// 2.1139, is 0.79 us here (the series is only asymptotic at |p T| ~ 2; the
/// measured remainder is 0.58 us).
#[test]
fn step_invariant_group_delay_is_the_analog_one_plus_half_a_sample() {
    let f = step_invariant();
    let wc = 2.0 * PI * CORNER;
    let analog = group_delay(&|hz| bessel4_analog(hz, CORNER), 10.0);
    let digital = group_delay(&|hz| f.response(hz, RATE), 10.0);
    let predicted = bessel4_delay_corner() / wc + 0.5 / RATE;
    let centroid: f64 = (0..2000)
        .map(|k| 1.0 - analog_step(k as f64 / RATE, CORNER))
        .sum::<f64>()
        / RATE;
    println!(
        "group delay at 10 Hz: analog {:.3} us, step-invariant {:.3} us, analog + T/2 {:.3} us, difference {:+.4} us; T sum(1 - s(kT)) {:.4} us",
        analog * 1e6,
        digital * 1e6,
        predicted * 1e6,
        (digital - predicted) * 1e6,
        centroid * 1e6
    );
    assert!(
        (digital - predicted).abs() < 1e-6,
        "{digital} vs {predicted}"
    );
    assert!((digital - centroid).abs() < 1e-3 * digital);
}

/// Against the prototype at the same frequency. The ZOH equivalent is the analog
/// filter behind a zero-order hold, sampled, so its response is, up to aliasing, the
/// analog one times the hold's `sinc(pi f T) exp(-j pi f T)`: the phase difference is
/// the hold's half-sample delay (-180 f T deg, -45 deg at the corner) and the magnitude
/// difference mostly its sinc droop (-0.009, -0.143, -0.912 dB); what is left is the
/// aliasing (the images at k fs +- f, the prototype being only -13.4 dB at fs/2).
/// Tolerances: about 1.3x the measured values printed.
#[test]
fn step_invariant_magnitude_and_phase_against_the_analog_prototype() {
    let f = step_invariant();
    // (f, |dB diff|, |deg diff|, residual |dB| after the droop, residual |deg| after T/2)
    for (hz, tol_db, tol_deg, tol_db_rest, tol_deg_rest) in [
        (250.0, 0.015, 4.6, 0.004, 0.07),
        (1000.0, 0.23, 18.1, 0.04, 0.21),
        (2500.0, 1.5, 46.0, 0.3, 1.0),
    ] {
        let (d, a) = (f.response(hz, RATE), bessel4_analog(hz, CORNER));
        let (dm, dp) = (db(d) - db(a), (d.arg() - a.arg()).to_degrees());
        let x = PI * hz / RATE;
        let (droop, half) = (20.0 * (x.sin() / x).log10(), -x.to_degrees());
        println!(
            "{hz:6} Hz: step-invariant {:8.4} dB {:8.3} deg, analog {:8.4} dB {:8.3} deg, diff {dm:+.4} dB {dp:+.3} deg; less the hold's {droop:+.4} dB {half:+.1} deg: {:+.4} dB {:+.3} deg",
            db(d),
            d.arg().to_degrees(),
            db(a),
            a.arg().to_degrees(),
            dm - droop,
            dp - half
        );
        assert!(dm.abs() <= tol_db, "{hz} Hz magnitude {dm} dB");
        assert!(dp.abs() <= tol_deg, "{hz} Hz phase {dp} deg");
        assert!(
            (dm - droop).abs() <= tol_db_rest,
            "{hz} Hz magnitude less droop"
        );
        assert!((dp - half).abs() <= tol_deg_rest, "{hz} Hz phase less T/2");
    }
    let nyquist = bessel4_analog(RATE / 2.0, CORNER);
    println!("analog prototype at fs/2: {:.2} dB", db(nyquist));
}

// The bilinear design (ft.filter_design = 1).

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
fn bilinear_unity_dc_gain_and_minus_3_db_at_the_corner() {
    let f = bilinear();
    assert!((f.response(0.0, RATE).norm() - 1.0).abs() < 1e-12);
    // Pre-warping puts the digital corner exactly where the analog one is.
    assert!((db(f.response(CORNER, RATE)) - db(bessel4_analog(CORNER, CORNER))).abs() < 1e-9);
    assert!((bessel4_analog(CORNER, CORNER).norm() - 0.5f64.sqrt()).abs() < 1e-9);
    println!("coefficients: {:#?}", sections(&f));
}

/// The bilinear map: the digital response at f is the analog one at the warped
/// frequency (K / 2 pi) tan(pi f / fs), K = wc / tan(wc T / 2), to rounding.
#[test]
fn bilinear_digital_response_is_the_analog_one_at_the_warped_frequency() {
    let f = bilinear();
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
fn bilinear_magnitude_and_phase_against_the_analog_prototype() {
    let f = bilinear();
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
    let f = BesselLowPass::bilinear(corner, rate);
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
fn bilinear_step_response_overshoot() {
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
    let f = bilinear();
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
fn bilinear_low_frequency_group_delay() {
    let f = bilinear();
    let wc = 2.0 * PI * CORNER;
    let analog = group_delay(&|hz| bessel4_analog(hz, CORNER), 10.0);
    let digital = group_delay(&|hz| f.response(hz, RATE), 10.0);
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
