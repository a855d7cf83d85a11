//! The antagonistic pair (fmus/antagonist/README.md): a flexor and an extensor of constant moment
//! arms, full Hill muscles with a rigid tendon,
//! `F = a F0 FL2(l) FV3(v) + F0 PE(l)`.
//!
//! Geometry. The joint angle `q` (rad) is 0 in mid-range and positive in flexion.
//! The flexor shortens and the extensor lengthens by its moment arm per radian of
//! flexion: `L = L(0) - s r q`, with the side sign `s = +1` (flexor), `-1`
//! (extensor). With the defaults (`L(0) = 0.85 l0`, `r = 0.25 l0 / 80 deg`) each
//! length runs over 0.6-1.1 l0 as `q` runs over +-80 deg, and both muscles are below
//! their slack length (no passive force) while `|q| < 48 deg`.
//!
//! * normalised length `l = L/l0`; shortening velocity `v = s r dq/dt / l0` (l0/s);
//! * torque on the joint `s r F` (N.m), positive in flexion;
//! * power delivered to the joint `s r F dq/dt = F v l0` (W).

use muscle::{ActiveForceLength, PassiveElastic, Thelen2003};

/// Degrees to radians.
pub const DEG: f64 = std::f64::consts::PI / 180.0;

/// Half range of the joint over which the default lengths span 0.6-1.1 l0 (rad).
pub const DEFAULT_HALF_RANGE: f64 = 80.0 * DEG;

/// Which muscle of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Shortens as the joint flexes (`q` grows).
    Flexor,
    /// Lengthens as the joint flexes.
    Extensor,
}

impl Side {
    /// `+1` for the flexor, `-1` for the extensor.
    pub fn sign(self) -> f64 {
        match self {
            Side::Flexor => 1.0,
            Side::Extensor => -1.0,
        }
    }

    /// `"flexor"` or `"extensor"`: the prefix of the variable names.
    pub fn name(self) -> &'static str {
        match self {
            Side::Flexor => "flexor",
            Side::Extensor => "extensor",
        }
    }
}

/// The pair in table order.
pub const SIDES: [Side; 2] = [Side::Flexor, Side::Extensor];

/// One muscle's own parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Muscle {
    pub side: Side,
    /// Maximum isometric force `F0` (N). Default 1000 N (human elbow flexors together
    /// are 1-2 kN).
    pub f0: f64,
    /// Optimal (resting) fibre length `l0` (m). Default 0.12 m (biceps fibres).
    pub l0: f64,
    /// Constant moment arm `r` (m). Default `0.25 l0 / 80 deg` = 21.5 mm.
    pub moment_arm: f64,
    /// Muscle length at `q = 0` (m). Default `0.85 l0` = 0.102 m.
    pub length_at_zero: f64,
}

impl Muscle {
    /// The default muscle of either side (the arrangement is symmetric).
    pub fn default_for(side: Side) -> Muscle {
        let l0 = 0.12;
        Muscle {
            side,
            f0: 1000.0,
            l0,
            moment_arm: 0.25 * l0 / DEFAULT_HALF_RANGE,
            length_at_zero: 0.85 * l0,
        }
    }

    /// Length (m) at joint angle `q` (rad).
    pub fn length(&self, q: f64) -> f64 {
        self.length_at_zero - self.side.sign() * self.moment_arm * q
    }

    /// Lengthening velocity `dL/dt` (m/s) at joint rate `qd` (rad/s).
    pub fn lengthening_velocity(&self, qd: f64) -> f64 {
        -self.side.sign() * self.moment_arm * qd
    }

    /// `dl/dq` of the normalised length (1/rad).
    pub fn normalised_length_slope(&self) -> f64 {
        -self.side.sign() * self.moment_arm / self.l0
    }
}

/// The curves shared by both muscles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Curves {
    /// FL2, quadratic with half-width 0.5 by default.
    pub fl: ActiveForceLength,
    /// PE, slack 1.0, `k_pe` 4, `e0` 0.6 by default.
    pub pe: PassiveElastic,
    /// FV3 (Thelen 2003: `vmax` 10 l0/s, `af` 0.25, `flen` 1.4), or `None` for the
    /// non-viscous muscle (FV = 1).
    pub fv: Option<Thelen2003>,
}

impl Default for Curves {
    fn default() -> Self {
        Curves {
            fl: ActiveForceLength::quadratic(),
            pe: PassiveElastic::default(),
            fv: Some(Thelen2003::default()),
        }
    }
}

impl Curves {
    /// FV gain at shortening velocity `v` (l0/s); 1 without viscosity.
    pub fn fv_gain(&self, v: f64) -> f64 {
        self.fv.map_or(1.0, |m| m.gain(v))
    }

    /// `dFL/dl` (closed form).
    pub fn fl_slope(&self, l: f64) -> f64 {
        match self.fl {
            ActiveForceLength::Quadratic { half_width } => {
                let x = (l - 1.0) / half_width;
                if x.abs() < 1.0 {
                    -2.0 * x / half_width
                } else {
                    0.0
                }
            }
            ActiveForceLength::Gaussian { width } => {
                let x = (l - 1.0) / width;
                -2.0 * x / width * (-x * x).exp()
            }
        }
    }

    /// `dPE/dl` (closed form; the right-hand slope at slack).
    pub fn pe_slope(&self, l: f64) -> f64 {
        let x = l - self.pe.slack;
        if x.is_nan() || x < 0.0 {
            return 0.0;
        }
        let (k, e0) = (self.pe.k_pe, self.pe.strain_at_f0);
        if k.abs() < 1e-8 {
            1.0 / e0
        } else {
            k / e0 * (k * x / e0).exp() / k.exp_m1()
        }
    }

    /// `-dFV/dv` at `v = 0` from the shortening side (concentric) and from the
    /// lengthening side (eccentric), in 1/(l0/s): `(1 + 1/af)/vmax` and
    /// `(2 + 2/af)/vmax` for Thelen's curve; 0 without viscosity.
    pub fn fv_slopes_at_zero(&self) -> (f64, f64) {
        self.fv.map_or((0.0, 0.0), |m| {
            let eccentric = if m.flen > 1.0 {
                (2.0 + 2.0 / m.af) / m.vmax
            } else {
                0.0
            };
            ((1.0 + 1.0 / m.af) / m.vmax, eccentric)
        })
    }
}

/// A muscle's state of contraction at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Contraction {
    /// Length (m).
    pub length: f64,
    /// `L/l0`.
    pub relative_length: f64,
    /// Shortening velocity (l0/s).
    pub shortening_velocity: f64,
    /// `a F0 FL FV` (N).
    pub active_force: f64,
    /// `F0 PE` (N).
    pub passive_force: f64,
    /// Total force (N).
    pub force: f64,
    /// Torque on the joint (N.m), positive in flexion.
    pub torque: f64,
    /// Power of the active force into the joint (W).
    pub active_power: f64,
    /// Power of the passive force into the joint (W).
    pub passive_power: f64,
}

impl Muscle {
    /// Forces and powers at activation `a` (clamped to [0, 1]), angle `q`, rate `qd`.
    pub fn contraction(&self, c: &Curves, a: f64, q: f64, qd: f64) -> Contraction {
        let length = self.length(q);
        let l = length / self.l0;
        let s = self.side.sign();
        let shortening_speed = s * self.moment_arm * qd; // m/s
        let v = shortening_speed / self.l0;
        let active_force = a.clamp(0.0, 1.0) * self.f0 * c.fl.gain(l) * c.fv_gain(v);
        let passive_force = self.f0 * c.pe.force(l);
        let force = active_force + passive_force;
        Contraction {
            length,
            relative_length: l,
            shortening_velocity: v,
            active_force,
            passive_force,
            force,
            torque: s * self.moment_arm * force,
            active_power: active_force * shortening_speed,
            passive_power: passive_force * shortening_speed,
        }
    }

    /// Passive elastic energy (J) stored at angle `q`: `F0 l0 E(l)`.
    pub fn elastic_energy(&self, c: &Curves, q: f64) -> f64 {
        self.f0 * self.l0 * c.pe.energy(self.length(q) / self.l0)
    }

    /// This muscle's share of the static joint stiffness `-d(torque)/dq` (N.m/rad)
    /// at rest (`v = 0`, FV = 1) with activation `a`, where the activation itself
    /// changes with the normalised length by `da_dl` (the lambda model's reflex
    /// gain; 0 under direct control):
    /// `r^2 F0 / l0 (a FL'(l) + PE'(l) + da_dl FL(l))`.
    /// The moment arm is constant, so the usual `F dr/dq` term is zero.
    pub fn stiffness(&self, c: &Curves, a: f64, da_dl: f64, q: f64) -> f64 {
        let l = self.length(q) / self.l0;
        let r = self.moment_arm;
        r * r * self.f0 / self.l0
            * (a.clamp(0.0, 1.0) * c.fl_slope(l) + c.pe_slope(l) + da_dl * c.fl.gain(l))
    }

    /// This muscle's share of the joint damping `-d(torque)/d(dq/dt)` (N.m.s/rad)
    /// at `dq/dt = 0`, for the joint starting to move in flexion (`flexing`) or in
    /// extension: `r^2 a F0 FL(l) |FV'(0)| / l0`, with the concentric slope for the
    /// muscle that shortens and the eccentric one for the muscle that lengthens.
    pub fn damping(&self, c: &Curves, a: f64, q: f64, flexing: bool) -> f64 {
        let l = self.length(q) / self.l0;
        let r = self.moment_arm;
        let (concentric, eccentric) = c.fv_slopes_at_zero();
        let shortens = (self.side == Side::Flexor) == flexing;
        let slope = if shortens { concentric } else { eccentric };
        r * r * a.clamp(0.0, 1.0) * self.f0 * c.fl.gain(l) * slope / self.l0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair() -> [Muscle; 2] {
        SIDES.map(Muscle::default_for)
    }

    #[test]
    fn lengths_span_0_6_to_1_1_over_the_range_and_mid_range_is_0_85() {
        for m in pair() {
            let ends = [
                m.length(DEFAULT_HALF_RANGE) / m.l0,
                m.length(-DEFAULT_HALF_RANGE) / m.l0,
            ];
            let (lo, hi) = (ends[0].min(ends[1]), ends[0].max(ends[1]));
            assert!(
                (lo - 0.6).abs() < 1e-12 && (hi - 1.1).abs() < 1e-12,
                "{lo} {hi}"
            );
            assert!((m.length(0.0) / m.l0 - 0.85).abs() < 1e-15);
        }
        // Slack (l = 1) is reached at 0.15/0.25 of the half range: 48 deg.
        let e = Muscle::default_for(Side::Extensor);
        assert!((e.length(48.0 * DEG) / e.l0 - 1.0).abs() < 1e-12);
        assert!(
            (e.moment_arm - 0.021_485_9).abs() < 1e-7,
            "{}",
            e.moment_arm
        );
    }

    #[test]
    fn closed_form_values_of_each_relation() {
        let c = Curves::default();
        // FL2 quadratic: 1 - ((l - 1)/0.5)^2.
        assert!((c.fl.gain(0.85) - 0.91).abs() < 1e-15);
        assert!((c.fl.gain(0.6) - 0.36).abs() < 1e-15);
        assert!((c.fl.gain(1.1) - 0.96).abs() < 1e-15);
        assert_eq!(c.fl.gain(0.5), 0.0);
        assert!((c.fl_slope(0.85) - 1.2).abs() < 1e-15);
        // PE: 0 below slack, (e^(4 x/0.6) - 1)/(e^4 - 1) above; PE(1.6) = 1.
        assert_eq!(c.pe.force(0.99), 0.0);
        assert!(
            (c.pe.force(1.1) - ((4.0f64 * 0.1 / 0.6).exp() - 1.0) / (4.0f64.exp() - 1.0)).abs()
                < 1e-15
        );
        assert!((c.pe.force(1.1) - 0.017_682).abs() < 1e-6);
        assert!((c.pe.force(1.6) - 1.0).abs() < 1e-12);
        // FV3: 1 at 0, 0 at vmax, Hill's hyperbola at vmax/2, the plateau 1.4.
        assert_eq!(c.fv_gain(0.0), 1.0);
        assert_eq!(c.fv_gain(10.0), 0.0);
        assert!((c.fv_gain(5.0) - 5.0 / 30.0).abs() < 1e-15);
        assert!((c.fv_gain(-1e6) - 1.4).abs() < 1e-5);
        assert_eq!(Curves { fv: None, ..c }.fv_gain(3.0), 1.0);
        assert_eq!(c.fv_slopes_at_zero(), (0.5, 1.0));
    }

    #[test]
    fn slopes_match_finite_differences() {
        let c = Curves::default();
        let d = 1e-6;
        for l in [0.6, 0.75, 0.85, 1.0 + 1e-3, 1.05, 1.1] {
            let fd = (c.fl.gain(l + d) - c.fl.gain(l - d)) / (2.0 * d);
            assert!((c.fl_slope(l) - fd).abs() < 1e-8, "FL' at {l}");
            let fd = (c.pe.force(l + d) - c.pe.force(l - d)) / (2.0 * d);
            assert!((c.pe_slope(l) - fd).abs() < 1e-7, "PE' at {l}");
        }
        let g = Curves {
            fl: ActiveForceLength::gaussian(),
            ..c
        };
        let fd = (g.fl.gain(0.8 + d) - g.fl.gain(0.8 - d)) / (2.0 * d);
        assert!((g.fl_slope(0.8) - fd).abs() < 1e-8);
        let (conc, ecc) = c.fv_slopes_at_zero();
        let h = 1e-7;
        assert!(((1.0 - c.fv_gain(h)) / h - conc).abs() < 1e-5);
        assert!(((c.fv_gain(-h) - 1.0) / h - ecc).abs() < 1e-5);
    }

    #[test]
    fn torque_and_power_follow_the_side() {
        let c = Curves::default();
        let [f, e] = pair();
        // Flexing at 1 rad/s: the flexor shortens, the extensor lengthens.
        let cf = f.contraction(&c, 0.5, 0.1, 1.0);
        let ce = e.contraction(&c, 0.5, 0.1, 1.0);
        assert!(cf.shortening_velocity > 0.0 && ce.shortening_velocity < 0.0);
        assert!(cf.torque > 0.0 && ce.torque < 0.0);
        assert!(cf.active_power > 0.0 && ce.active_power < 0.0);
        assert!((cf.torque * 1.0 - (cf.active_power + cf.passive_power)).abs() < 1e-12);
        // Eccentric force exceeds concentric (same length: q = 0).
        let a = f.contraction(&c, 1.0, 0.0, 2.0).active_force;
        let b = e.contraction(&c, 1.0, 0.0, 2.0).active_force;
        assert!(b > 1000.0 * 0.91 && a < 1000.0 * 0.91, "{a} {b}");
    }

    #[test]
    fn passive_unactivated_mid_range_is_force_free() {
        let c = Curves::default();
        for m in pair() {
            for k in -47..=47 {
                let q = k as f64 * DEG;
                let x = m.contraction(&c, 0.0, q, 3.0);
                assert_eq!(x.force, 0.0, "{:?} at {k} deg", m.side);
                assert_eq!(m.elastic_energy(&c, q), 0.0);
            }
        }
    }
}
