//! The control modes: what sets each muscle's excitation `u` (which then drives its
//! activation through A2, see [`crate::hinge`]).
//!
//! * [`ControlMode::Direct`]: `u` is the input `u_flexor` / `u_extensor`.
//! * [`ControlMode::Lambda`]: the lambda model of the equilibrium-point hypothesis,
//!   `u = [k (L - lambda + mu dL/dt) / l0]+` (clamped to 1) per muscle, evaluated
//!   continuously inside the integration (a reflex loop without delay other than
//!   the activation dynamics). `lambda` (m) is the input, the length threshold above
//!   which the muscle is recruited; `dL/dt` is its lengthening velocity; `mu` (s) the
//!   reflex damping gain; `k` (dimensionless) the recruitment gain per `l0` of
//!   stretch beyond threshold. `k = 1` with lengths in `l0` is the literal
//!   `a = [L - lambda + mu v]+`.
//! * [`ControlMode::Pulses`]: square pulses from inside the FMU, so that a sweep can
//!   set them (sweeps set start values only): the flexor (agonist) gets `a1` for
//!   `start <= t < start + d1`, the extensor (antagonist) `a2` for
//!   `start + t2 <= t < start + t2 + d2`; the inputs `u_*` are added (clamped to 1).

/// `control_mode` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlMode {
    Direct = 0,
    Lambda = 1,
    Pulses = 2,
}

impl ControlMode {
    /// The mode of a `control_mode` value; out-of-range values are refused by the
    /// variable's bounds, so anything else is `Direct`.
    pub fn from_value(v: i32) -> ControlMode {
        match v {
            1 => ControlMode::Lambda,
            2 => ControlMode::Pulses,
            _ => ControlMode::Direct,
        }
    }
}

/// The lambda model's gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lambda {
    /// Recruitment gain `k` (dimensionless): excitation per `l0` of stretch beyond the
    /// threshold. Default 10 (full excitation 0.1 l0 beyond it).
    pub gain: f64,
    /// Reflex damping gain `mu` (s): lengthening velocity counts as stretch. Default
    /// 0.06 s.
    pub mu: f64,
}

impl Default for Lambda {
    fn default() -> Self {
        Lambda {
            gain: 10.0,
            mu: 0.06,
        }
    }
}

impl Lambda {
    /// The unclamped drive `k (L - lambda + mu dL/dt) / l0`.
    pub fn drive(&self, length: f64, lengthening_velocity: f64, lambda: f64, l0: f64) -> f64 {
        self.gain * (length - lambda + self.mu * lengthening_velocity) / l0
    }

    /// Excitation `[drive]+`, at most 1.
    pub fn excitation(&self, length: f64, lengthening_velocity: f64, lambda: f64, l0: f64) -> f64 {
        self.drive(length, lengthening_velocity, lambda, l0)
            .clamp(0.0, 1.0)
    }

    /// `du/dl` (per normalised length) where the excitation is not clamped: `k`
    /// inside `(0, 1)`, else 0. The reflex part of the static stiffness.
    pub fn excitation_slope(&self, length: f64, lambda: f64, l0: f64) -> f64 {
        let d = self.drive(length, 0.0, lambda, l0);
        if d > 0.0 && d < 1.0 { self.gain } else { 0.0 }
    }
}

/// The square-pulse protocol of the control-signal optimisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulses {
    /// Start of the agonist pulse (s). Default 0.
    pub start: f64,
    /// Agonist (flexor) amplitude and duration (s). Defaults 0.6, 0.5 s.
    pub a1: f64,
    pub d1: f64,
    /// Antagonist (extensor) amplitude and duration (s). Defaults 0.4, 0.5 s.
    pub a2: f64,
    pub d2: f64,
    /// Antagonist delay after the agonist's start (s). Default 0.1 s.
    pub t2: f64,
}

impl Default for Pulses {
    fn default() -> Self {
        Pulses {
            start: 0.0,
            a1: 0.6,
            d1: 0.5,
            a2: 0.4,
            d2: 0.5,
            t2: 0.1,
        }
    }
}

impl Pulses {
    /// The pulses' excitations `[flexor, extensor]` at time `t` (s).
    pub fn excitation(&self, t: f64) -> [f64; 2] {
        let on = |t0: f64, d: f64| t >= t0 && t < t0 + d;
        [
            if on(self.start, self.d1) {
                self.a1
            } else {
                0.0
            },
            if on(self.start + self.t2, self.d2) {
                self.a2
            } else {
                0.0
            },
        ]
    }

    /// The four switching times (s): the integrator stops at each.
    pub fn edges(&self) -> [f64; 4] {
        let t2 = self.start + self.t2;
        [self.start, self.start + self.d1, t2, t2 + self.d2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambda_excitation_is_the_clamped_stretch_beyond_threshold() {
        let m = Lambda {
            gain: 10.0,
            mu: 0.05,
        };
        // 1 cm beyond a 0.1 m threshold with l0 = 0.12 m: 10 * 0.01/0.12.
        assert!((m.excitation(0.11, 0.0, 0.10, 0.12) - 10.0 * 0.01 / 0.12).abs() < 1e-14);
        assert_eq!(m.excitation(0.09, 0.0, 0.10, 0.12), 0.0);
        assert_eq!(m.excitation(0.2, 0.0, 0.10, 0.12), 1.0);
        // Shortening at 0.1 m/s removes mu * 0.1 = 5 mm of stretch.
        assert!((m.excitation(0.11, -0.1, 0.10, 0.12) - 10.0 * 0.005 / 0.12).abs() < 1e-14);
        assert_eq!(m.excitation_slope(0.11, 0.10, 0.12), 10.0);
        assert_eq!(m.excitation_slope(0.09, 0.10, 0.12), 0.0);
    }

    #[test]
    fn pulses_are_half_open_intervals() {
        let p = Pulses {
            start: 0.0,
            a1: 0.6,
            d1: 0.3,
            a2: 0.4,
            d2: 0.2,
            t2: 0.25,
        };
        assert_eq!(p.excitation(0.0), [0.6, 0.0]);
        assert_eq!(p.excitation(0.26), [0.6, 0.4]);
        assert_eq!(p.excitation(0.3), [0.0, 0.4]);
        assert_eq!(p.excitation(0.45), [0.0, 0.0]);
        assert_eq!(p.edges(), [0.0, 0.3, 0.25, 0.45]);
    }
}
