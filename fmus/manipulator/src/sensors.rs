//! What the rig measures: incremental encoders on the motors, and a force/torque
//! transducer at the wrist read through a 12-bit ADC, zeroed, sampled at the control
//! rate and low-passed by a 4th-order Bessel filter.

use nalgebra::{Complex, Matrix4, Matrix5, RowVector4, Vector3, Vector4};
use std::f64::consts::PI;

use crate::kinematics::{Arm, Wrench};

/// A motor encoder seen at the joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    /// Counts per motor revolution. Default 4096.
    pub counts_per_revolution: f64,
    /// Gear ratio between motor and joint.
    pub gear: f64,
}

impl Encoder {
    /// Joint angle per count (rad): `2 pi / (counts * gear)`.
    pub fn resolution(&self) -> f64 {
        2.0 * PI / (self.counts_per_revolution * self.gear)
    }
    /// The angle the controller reads: the nearest count (homed at q = 0).
    pub fn read(&self, q: f64) -> f64 {
        let r = self.resolution();
        (q / r).round() * r
    }
}

/// Joint velocity from encoder readings: backward difference at the control rate,
/// then a first-order low-pass `v += alpha (v_raw - v)`, `alpha = 1 - exp(-2 pi fc T)`
/// (`fc = 0`: no filter). A 1-count step at 10 kHz is 0.51 rad/s at the geared
/// joints and 15 rad/s at the wrist, so the filter matters for the D term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityFilter {
    pub alpha: f64,
}

impl VelocityFilter {
    pub fn new(cutoff: f64, period: f64) -> Self {
        let alpha = if cutoff > 0.0 {
            1.0 - (-2.0 * PI * cutoff * period).exp()
        } else {
            1.0
        };
        VelocityFilter { alpha }
    }
    /// Next estimate from the previous reading and estimate.
    pub fn update(&self, previous: f64, reading: f64, estimate: f64, period: f64) -> f64 {
        let raw = (reading - previous) / period;
        estimate + self.alpha * (raw - estimate)
    }
}

/// A bipolar ADC channel: `bits` over `+-full_scale`, rounding to the nearest code,
/// saturating at the end codes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adc {
    pub full_scale: f64,
    pub bits: u32,
}

impl Adc {
    pub fn lsb(&self) -> f64 {
        2.0 * self.full_scale / (1u64 << self.bits) as f64
    }
    pub fn read(&self, x: f64) -> f64 {
        let half = (1i64 << (self.bits - 1)) as f64;
        let code = (x / self.lsb()).round().clamp(-half, half - 1.0);
        code * self.lsb()
    }
}

/// The transducer frame: origin on the wrist axis, x along the EE axis (towards the
/// foot tip), z a quarter turn from it towards +z; it turns with `rot = q1 + q2`.
/// A wrench at the interface point (robot frame) becomes, in the sensor frame, the
/// force `R(rot)^T F` and the moment about the wrist axis `my + (r x F)_y`,
/// `r = tip_length (cos rot, sin rot)`, `(r x F)_y = r_z Fx - r_x Fz`.
pub fn wrench_to_sensor(arm: &Arm, q: &Vector3<f64>, w: &Wrench) -> Wrench {
    let rot = q[1] + q[2];
    let (s, c) = rot.sin_cos();
    let t = arm.ee.tip_length;
    Wrench {
        fx: c * w.fx + s * w.fz,
        fz: -s * w.fx + c * w.fz,
        my: w.my + t * s * w.fx - t * c * w.fz,
    }
}

/// The part of the end-effector beyond the transducer's measuring plane: the foot
/// attachment (part of the EE's mass and inertia, which the plant carries whole).
/// Its own weight and inertia load the transducer besides the contact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Attached {
    /// kg; 0 (the default): the transducer reads the contact alone.
    pub mass: f64,
    /// Centre of mass in the sensor frame (m): along the EE axis from the wrist axis,
    /// and a quarter turn from it.
    pub cx: f64,
    pub cz: f64,
    /// Iyy about its own centre of mass (kg m2).
    pub inertia: f64,
}

impl Attached {
    /// No attachment to read: neither mass nor inertia (wherever its centre would be).
    pub fn is_none(&self) -> bool {
        self.mass == 0.0 && self.inertia == 0.0
    }

    /// What the attachment's own weight and inertia put on the transducer (sensor
    /// frame, moment about the wrist axis, the conventions of [`wrench_to_sensor`])
    /// with the arm at `q`, `qd`, `qdd`, in gravity `g` along -z: the force
    /// `m (g - a)` with `a` the acceleration of its centre of mass `c = wrist +
    /// R(rot) (cx, cz)`, and the moment `(r x f)_y + I rot''` (`r = c - wrist`; a
    /// positive `rot''` turns about -y, so the transducer holds `-I rot''` about +y on
    /// the attachment and feels the opposite).
    pub fn load(
        &self,
        arm: &Arm,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
        qdd: &Vector3<f64>,
        g: f64,
    ) -> Wrench {
        if self.is_none() {
            return Wrench::default();
        }
        let (l0, l1) = (arm.links[0].length, arm.links[1].length);
        let (s0, c0, s1, c1) = (q[0].sin(), q[0].cos(), q[1].sin(), q[1].cos());
        // The wrist axis (Arm::wrist) differentiated twice.
        let wx = l0 * (c0 * qdd[0] - s0 * qd[0] * qd[0]) - l1 * (s1 * qdd[1] + c1 * qd[1] * qd[1]);
        let wz = -l0 * (s0 * qdd[0] + c0 * qd[0] * qd[0]) + l1 * (c1 * qdd[1] - s1 * qd[1] * qd[1]);
        let (rot, w, alpha) = (q[1] + q[2], qd[1] + qd[2], qdd[1] + qdd[2]);
        let (s, c) = rot.sin_cos();
        let (rx, rz) = (self.cx * c - self.cz * s, self.cx * s + self.cz * c);
        let ax = wx - alpha * rz - w * w * rx;
        let az = wz + alpha * rx - w * w * rz;
        let (fx, fz) = (-self.mass * ax, -self.mass * (g + az));
        Wrench {
            fx: c * fx + s * fz,
            fz: -s * fx + c * fz,
            my: rz * fx - rx * fz + self.inertia * alpha,
        }
    }
}

/// What the rig removes from the transducer's zeroed reading before its filter: the
/// attachment's own load as the rig's model of it predicts from what the rig knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(i32)]
pub enum Compensation {
    /// Nothing: the reading as the transducer gives it (zeroing removed the weight
    /// in the start pose only).
    #[default]
    None = 0,
    /// The weight, turned with the EE's encoder angle.
    Gravity = 1,
    /// The weight and the inertia: the load at the encoder pose, the filtered encoder
    /// velocity and the controller's commanded acceleration.
    GravityAndInertia = 2,
}

impl Compensation {
    pub fn from_code(code: i32) -> Option<Self> {
        [
            Compensation::None,
            Compensation::Gravity,
            Compensation::GravityAndInertia,
        ]
        .into_iter()
        .find(|c| *c as i32 == code)
    }
}

/// The inverse of [`wrench_to_sensor`]: the wrench at the interface point, robot frame.
pub fn wrench_from_sensor(arm: &Arm, q: &Vector3<f64>, w: &Wrench) -> Wrench {
    let rot = q[1] + q[2];
    let (s, c) = rot.sin_cos();
    let t = arm.ee.tip_length;
    let (fx, fz) = (c * w.fx - s * w.fz, s * w.fx + c * w.fz);
    Wrench {
        fx,
        fz,
        my: w.my - t * s * fx + t * c * fz,
    }
}

/// Poles of the 4th-order Bessel prototype normalised for unit group delay at DC:
/// the roots of `s^4 + 10 s^3 + 45 s^2 + 105 s + 105` (one of each conjugate pair).
pub const BESSEL4_DELAY_POLES: [Complex<f64>; 2] = [
    Complex::new(-2.896_210_602_820_69, 0.867_234_128_934_8),
    Complex::new(-2.103_789_397_179_31, 2.657_418_041_856_75),
];

/// `H(s)` of the delay-normalised prototype.
fn bessel4_delay(s: Complex<f64>) -> Complex<f64> {
    let p = ((((s + 10.0) * s + 45.0) * s + 105.0) * s) + 105.0;
    Complex::new(105.0, 0.0) / p
}

/// The -3 dB frequency of the delay-normalised prototype (rad/s, about 2.1139),
/// by bisection on `|H(j w)|^2 = 1/2`.
pub fn bessel4_delay_corner() -> f64 {
    let (mut lo, mut hi) = (1.0, 4.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if bessel4_delay(Complex::new(0.0, mid)).norm_sqr() > 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The analog prototype normalised for -3 dB at `corner` (Hz), at frequency `f` (Hz).
pub fn bessel4_analog(f: f64, corner: f64) -> Complex<f64> {
    let w = f / corner * bessel4_delay_corner();
    bessel4_delay(Complex::new(0.0, w))
}

/// A second-order section, direct form II transposed, `a0 = 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b: [f64; 3],
    pub a: [f64; 2],
}

impl Biquad {
    /// One sample; `s` holds the two delay states.
    pub fn step(&self, s: &mut [f64; 2], x: f64) -> f64 {
        let y = self.b[0] * x + s[0];
        s[0] = self.b[1] * x - self.a[0] * y + s[1];
        s[1] = self.b[2] * x - self.a[1] * y;
        y
    }
    /// The states of a section that has seen `x` forever (DC gain 1: output `x`).
    pub fn steady(&self, x: f64) -> [f64; 2] {
        [x - self.b[0] * x, (self.b[2] - self.a[1]) * x]
    }
    /// `H(z)` at `z`.
    pub fn response(&self, z: Complex<f64>) -> Complex<f64> {
        let zi = z.inv();
        (Complex::new(self.b[0], 0.0) + zi * self.b[1] + zi * zi * self.b[2])
            / (Complex::new(1.0, 0.0) + zi * self.a[0] + zi * zi * self.a[1])
    }
}

/// How the analog Bessel prototype is turned into a digital filter (`ft.filter_design`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FilterDesign {
    /// 0, the default: step-invariant (zero-order-hold equivalent of the prototype's
    /// state space). The digital step response equals the analog one at every sample,
    /// so the 0.84 % overshoot is kept; the price is the hold's half sample of extra
    /// delay and a magnitude that departs from the prototype towards Nyquist.
    StepInvariant,
    /// 1: bilinear transform pre-warped at the corner. Exact -3 dB at the corner and
    /// the least delay, but with the corner at fs/4 the warping bends the phase and
    /// the step overshoots 9.3 %.
    Bilinear,
}

impl FilterDesign {
    /// The `ft.filter_design` code (0 step-invariant, 1 bilinear).
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            0 => Some(FilterDesign::StepInvariant),
            1 => Some(FilterDesign::Bilinear),
            _ => None,
        }
    }
}

/// The analog prototype normalised for -3 dB at `corner` (Hz) as a state space
/// `x' = A x + B u`, `y = C x`: its two pole-pair sections `w^2 / (s^2 + a s + w^2)`
/// in cascade, each with the states `(y_i, y_i' / w)` (so every entry of `A` is of
/// the order of `wc`): `y_i' = w v_i`, `v_i' = w (u_i - y_i) - a v_i`, `u_2 = y_1`.
pub fn bessel4_state_space(corner: f64) -> (Matrix4<f64>, Vector4<f64>, RowVector4<f64>) {
    let scale = 2.0 * PI * corner / bessel4_delay_corner();
    let [(a1, w1), (a2, w2)] = BESSEL4_DELAY_POLES.map(|p| {
        let p = p * scale;
        (-2.0 * p.re, p.norm())
    });
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, w1,  0.0, 0.0,
        -w1, -a1, 0.0, 0.0,
        0.0, 0.0, 0.0, w2,
        w2,  0.0, -w2, -a2,
    );
    (
        a,
        Vector4::new(0.0, w1, 0.0, 0.0),
        RowVector4::new(0.0, 0.0, 1.0, 0.0),
    )
}

/// The 4th-order Bessel low-pass on one F/T channel, sampled at the control rate:
/// the analog prototype normalised for -3 dB at the corner, discretised either way
/// of [`FilterDesign`]. Both keep four states per channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BesselLowPass {
    /// `x[k+1] = Ad x[k] + Bd u[k]`, `y[k] = C x[k]`, `Ad = exp(A T)`,
    /// `Bd = A^-1 (Ad - I) B` (from one matrix exponential of `[[A, B], [0, 0]] T`).
    /// No direct feed-through: `y[k]` is the analog output at `t_k` for the input held
    /// from each sample to the next.
    StepInvariant {
        ad: Matrix4<f64>,
        bd: Vector4<f64>,
        c: RowVector4<f64>,
    },
    /// Two direct-form-II-transposed biquads.
    Bilinear { sections: [Biquad; 2] },
}

impl BesselLowPass {
    /// Design for a corner `corner` (Hz) at sample rate `rate` (Hz); needs
    /// `0 < corner < rate / 2`.
    pub fn new(design: FilterDesign, corner: f64, rate: f64) -> Self {
        match design {
            FilterDesign::StepInvariant => Self::step_invariant(corner, rate),
            FilterDesign::Bilinear => Self::bilinear(corner, rate),
        }
    }

    /// The zero-order-hold (step-invariant) equivalent of the prototype.
    pub fn step_invariant(corner: f64, rate: f64) -> Self {
        let t = 1.0 / rate;
        let (a, b, c) = bessel4_state_space(corner);
        // exp([[A, B], [0, 0]] T) = [[Ad, Bd], [0, 1]]
        let mut m = Matrix5::<f64>::zeros();
        m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(a * t));
        m.fixed_view_mut::<4, 1>(0, 4).copy_from(&(b * t));
        let e = m.exp();
        BesselLowPass::StepInvariant {
            ad: e.fixed_view::<4, 4>(0, 0).into_owned(),
            bd: e.fixed_view::<4, 1>(0, 4).into_owned(),
            c,
        }
    }

    /// The bilinear transform pre-warped at the corner (`s = K (z - 1)/(z + 1)`,
    /// `K = wc / tan(wc T / 2)`), as two biquads.
    pub fn bilinear(corner: f64, rate: f64) -> Self {
        let wc = 2.0 * PI * corner;
        let t = 1.0 / rate;
        let k = wc / (wc * t / 2.0).tan();
        let scale = wc / bessel4_delay_corner();
        let sections = BESSEL4_DELAY_POLES.map(|p| {
            let p = p * scale;
            // (s - p)(s - conj p) = s^2 + a1 s + w2
            let w2 = p.norm_sqr();
            let a1 = -2.0 * p.re;
            let a0 = k * k + a1 * k + w2;
            Biquad {
                b: [w2 / a0, 2.0 * w2 / a0, w2 / a0],
                a: [2.0 * (w2 - k * k) / a0, (k * k - a1 * k + w2) / a0],
            }
        });
        BesselLowPass::Bilinear { sections }
    }

    /// Which design this is.
    pub fn design(&self) -> FilterDesign {
        match self {
            BesselLowPass::StepInvariant { .. } => FilterDesign::StepInvariant,
            BesselLowPass::Bilinear { .. } => FilterDesign::Bilinear,
        }
    }

    /// One sample; `s` holds the four states.
    pub fn step(&self, s: &mut [f64; 4], x: f64) -> f64 {
        match self {
            BesselLowPass::StepInvariant { ad, bd, c } => {
                let state = Vector4::from(*s);
                let y = (c * state)[0];
                *s = (ad * state + bd * x).into();
                y
            }
            BesselLowPass::Bilinear { sections } => {
                let mut a = [s[0], s[1]];
                let mut b = [s[2], s[3]];
                let y = sections[0].step(&mut a, x);
                let y = sections[1].step(&mut b, y);
                *s = [a[0], a[1], b[0], b[1]];
                y
            }
        }
    }

    /// The states after a constant input `x` forever (the output is then `x`).
    pub fn steady(&self, x: f64) -> [f64; 4] {
        match self {
            // The analog equilibrium -A^-1 B x, which is also the discrete one.
            BesselLowPass::StepInvariant { .. } => [x, 0.0, x, 0.0],
            BesselLowPass::Bilinear { sections } => {
                let a = sections[0].steady(x);
                let b = sections[1].steady(x);
                [a[0], a[1], b[0], b[1]]
            }
        }
    }

    /// The digital frequency response at `f` (Hz) for sample rate `rate` (Hz).
    pub fn response(&self, f: f64, rate: f64) -> Complex<f64> {
        let z = Complex::from_polar(1.0, 2.0 * PI * f / rate);
        match self {
            BesselLowPass::StepInvariant { ad, bd, c } => {
                // C (z I - Ad)^-1 Bd
                let m = Matrix4::<Complex<f64>>::identity() * z - ad.map(|x| Complex::new(x, 0.0));
                let x = m
                    .lu()
                    .solve(&bd.map(|x| Complex::new(x, 0.0)))
                    .unwrap_or_else(Vector4::zeros);
                (c.map(|x| Complex::new(x, 0.0)) * x)[0]
            }
            BesselLowPass::Bilinear { sections } => {
                sections[0].response(z) * sections[1].response(z)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_resolution_is_a_count_through_the_gear() {
        let e = Encoder {
            counts_per_revolution: 4096.0,
            gear: 30.0,
        };
        assert!((e.resolution() - 2.0 * PI / 122_880.0).abs() < 1e-18);
        let q = 0.123_456;
        assert!((e.read(q) - q).abs() <= 0.5 * e.resolution() + 1e-15);
    }

    #[test]
    fn adc_rounds_and_saturates() {
        let a = Adc {
            full_scale: 50.0,
            bits: 12,
        };
        assert!((a.lsb() - 100.0 / 4096.0).abs() < 1e-15);
        assert_eq!(a.read(1000.0), 2047.0 * a.lsb());
        assert_eq!(a.read(-1000.0), -50.0);
        assert!((a.read(1.0) - 1.0).abs() <= a.lsb() / 2.0);
    }

    /// The attachment's load: at rest with the EE axis along +x, the weight `m g` down
    /// at `cx` (closed form); along a trajectory `q(t) = q0 + qd t + qdd t^2/2`, the force
    /// `m (g - a)` with `a` from central differences of its centre of mass's position
    /// (written here from the geometry, not from `load`'s formula), the moment that
    /// force's about the wrist plus `I rot''`, all in the sensor frame.
    #[test]
    fn the_attachment_loads_the_transducer_with_its_weight_and_inertia() {
        let arm = Arm::default();
        let a = Attached {
            mass: 0.003,
            cx: 0.04,
            cz: 0.005,
            inertia: 4e-7,
        };
        let g = 9.81;
        let zero = Vector3::zeros();
        let flat = Attached { cz: 0.0, ..a };
        let w = flat.load(&arm, &zero, &zero, &zero, g);
        assert!(
            w.fx.abs() < 1e-18 && (w.fz + 0.003 * g).abs() < 1e-15,
            "{w:?}"
        );
        assert!((w.my - 0.003 * g * 0.04).abs() < 1e-15, "{w:?}");

        let (q0, qd, qdd) = (
            Vector3::new(0.2, -0.3, -0.9),
            Vector3::new(1.5, -2.0, 6.0),
            Vector3::new(-40.0, 25.0, 300.0),
        );
        let q = |t: f64| q0 + qd * t + qdd * (0.5 * t * t);
        let centre = |t: f64| {
            let q = q(t);
            let (wx, wz) = arm.wrist(&q);
            let rot = q[1] + q[2];
            // cx along the EE axis (cos, sin), cz along (-sin, cos).
            (
                wx + a.cx * rot.cos() - a.cz * rot.sin(),
                wz + a.cx * rot.sin() + a.cz * rot.cos(),
            )
        };
        let h = 1e-4;
        let (p0, pm, pp) = (centre(0.0), centre(-h), centre(h));
        let acc = (
            (pp.0 - 2.0 * p0.0 + pm.0) / (h * h),
            (pp.1 - 2.0 * p0.1 + pm.1) / (h * h),
        );
        let (fx, fz) = (-a.mass * acc.0, -a.mass * (g + acc.1));
        let rot = q0[1] + q0[2];
        let (rx, rz) = (p0.0 - arm.wrist(&q0).0, p0.1 - arm.wrist(&q0).1);
        let expected = Wrench {
            fx: rot.cos() * fx + rot.sin() * fz,
            fz: -rot.sin() * fx + rot.cos() * fz,
            my: rz * fx - rx * fz + a.inertia * (qdd[1] + qdd[2]),
        };
        let got = a.load(&arm, &q0, &qd, &qdd, g);
        for (x, y) in [
            (got.fx, expected.fx),
            (got.fz, expected.fz),
            (got.my, expected.my),
        ] {
            assert!(
                (x - y).abs() < 1e-6 * (1.0 + y.abs()),
                "{got:?} vs {expected:?}"
            );
        }
        // No attachment, no load.
        assert_eq!(
            Attached::default().load(&arm, &q0, &qd, &qdd, g),
            Wrench::default()
        );
    }

    #[test]
    fn sensor_frame_round_trips() {
        let arm = Arm::default();
        let q = Vector3::new(0.1, -0.2, -1.3);
        let w = Wrench {
            fx: 3.0,
            fz: -7.0,
            my: 0.2,
        };
        let s = wrench_to_sensor(&arm, &q, &w);
        let back = wrench_from_sensor(&arm, &q, &s);
        assert!((back.fx - w.fx).abs() < 1e-14 && (back.fz - w.fz).abs() < 1e-14);
        assert!((back.my - w.my).abs() < 1e-14);
        // A force along the EE axis has no moment about the wrist.
        let rot: f64 = q[1] + q[2];
        let along = Wrench {
            fx: rot.cos(),
            fz: rot.sin(),
            my: 0.0,
        };
        let s = wrench_to_sensor(&arm, &q, &along);
        assert!((s.fx - 1.0).abs() < 1e-15 && s.fz.abs() < 1e-15 && s.my.abs() < 1e-15);
    }
}
