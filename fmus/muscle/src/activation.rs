//! Activation dynamics: from neural excitation `u` to muscle activation `a`
//! (fmus/muscle/README.md, relations A1, A2 and A3).
//!
//! Excitation and activation are dimensionless in `[0, 1]` (A1, A2); times are in
//! seconds. A3 is a prescribed waveform that already carries force units (N).

use core::f64::consts::PI;

/// A1: first-order activation with a state-dependent time constant (jumper).
///
/// `da/dt = (u - a) / tau`, with
/// `tau = tau_act (0.5 + 1.5 a)` when `u > a` (activation) and
/// `tau = tau_deact / (0.5 + 1.5 a)` otherwise (deactivation).
/// This is MuJoCo's muscle activation law (after Millard et al. 2013): like MuJoCo,
/// `u` and the `a` used inside `tau` are clamped to `[0, 1]`.
///
/// Both time constants must be positive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateDependent {
    /// Activation time constant `tau_act` (s), scaled by `0.5 + 1.5 a`. Default 0.01 s.
    pub tau_act: f64,
    /// Deactivation time constant `tau_deact` (s), divided by `0.5 + 1.5 a`.
    /// Default 0.04 s.
    pub tau_deact: f64,
}

impl Default for StateDependent {
    fn default() -> Self {
        Self {
            tau_act: 0.01,
            tau_deact: 0.04,
        }
    }
}

impl StateDependent {
    /// Time constant `tau` (s) for excitation `u` (dimensionless, clamped to
    /// `[0, 1]`) and activation `a` (dimensionless, clamped to `[0, 1]` here).
    pub fn time_constant(&self, u: f64, a: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let a_c = a.clamp(0.0, 1.0);
        if u > a {
            self.tau_act * (0.5 + 1.5 * a_c)
        } else {
            self.tau_deact / (0.5 + 1.5 * a_c)
        }
    }

    /// Activation rate `da/dt` (1/s) for excitation `u` (clamped to `[0, 1]`) and
    /// activation `a`.
    pub fn derivative(&self, u: f64, a: f64) -> f64 {
        (u.clamp(0.0, 1.0) - a) / self.time_constant(u, a)
    }

    /// One classic fourth-order Runge-Kutta step of length `dt` (s) with the
    /// excitation `u` held constant; the result is clamped to `[0, 1]`.
    ///
    /// Being explicit, the step is only accurate for `dt` well below the smallest
    /// time constant (`0.5 tau_act` = 5 ms with the defaults); for larger steps the
    /// clamp keeps the activation physical but not accurate: sub-step in the caller.
    pub fn step_rk4(&self, u: f64, a: f64, dt: f64) -> f64 {
        ode::rk4(&[a], dt, |a| [self.derivative(u, a[0])])[0].clamp(0.0, 1.0)
    }
}

/// A2: bilinear activation dynamics (lower leg, EMG-driven).
///
/// `da/dt = (u c1 + c2)(u - a)` with `c1 = 1/tau_act - 1/tau_deact` and
/// `c2 = 1/tau_deact`, so the rate constant `u c1 + c2 = u/tau_act + (1-u)/tau_deact`
/// blends the two time constants by the excitation. For constant `u` the exact
/// solution is `a(t) = u + (a0 - u) exp(-(u c1 + c2) t)`.
///
/// Defaults: the relation's sources give no values. `tau_act = 15 ms` is the activation time
/// constant of Thelen (2003); `tau_deact = 60 ms` (four times `tau_act`) lies in the
/// 40-60 ms range usual in EMG-driven lower-limb models. Both must be positive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bilinear {
    /// Activation time constant `tau_act` (s): the time constant at `u = 1`.
    /// Default 0.015 s.
    pub tau_act: f64,
    /// Deactivation time constant `tau_deact` (s): the time constant at `u = 0`.
    /// Default 0.060 s.
    pub tau_deact: f64,
}

impl Default for Bilinear {
    fn default() -> Self {
        Self {
            tau_act: 0.015,
            tau_deact: 0.060,
        }
    }
}

impl Bilinear {
    /// `c1 = 1/tau_act - 1/tau_deact` (1/s).
    pub fn c1(&self) -> f64 {
        1.0 / self.tau_act - 1.0 / self.tau_deact
    }

    /// `c2 = 1/tau_deact` (1/s).
    pub fn c2(&self) -> f64 {
        1.0 / self.tau_deact
    }

    /// Rate constant `u c1 + c2` (1/s) for excitation `u` (clamped to `[0, 1]`).
    pub fn rate(&self, u: f64) -> f64 {
        u.clamp(0.0, 1.0) * self.c1() + self.c2()
    }

    /// Activation rate `da/dt = (u c1 + c2)(u - a)` (1/s), `u` clamped to `[0, 1]`.
    pub fn derivative(&self, u: f64, a: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        self.rate(u) * (u - a)
    }

    /// Exact activation after time `t` (s) from `a0` with constant excitation `u`
    /// (clamped to `[0, 1]`): `u + (a0 - u) exp(-(u c1 + c2) t)`.
    ///
    /// For `t >= 0` the result lies between `a0` and `u` (it is clamped there so
    /// that rounding never leaves that interval, hence never leaves `[0, 1]` when
    /// `a0` is in it).
    pub fn exact(&self, u: f64, a0: f64, t: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let a = u + (a0 - u) * (-self.rate(u) * t).exp();
        if t >= 0.0 {
            a.clamp(a0.min(u), a0.max(u))
        } else {
            a
        }
    }
}

/// A3: prescribed cosine activation pulse (frog swimmer).
///
/// `A(t) = S Po / 2 (1 - cos(2 pi (t - t_on) / dur))` for `t_on <= t <= t_on + dur`,
/// else 0. The result carries force units (N): it is a force envelope, multiplied by
/// the FV and FL gains to give the muscle force. Peak `S Po` at `t_on + dur/2`;
/// integral over the pulse `S Po dur / 2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CosinePulse {
    /// Peak isometric force `Po` (N). Default 5.7 N.
    pub peak_force: f64,
    /// Dimensionless scale `S` applied to `Po`. Default 1.
    pub scale: f64,
    /// Onset time `t_on` (s). Default 0 s.
    pub t_on: f64,
    /// Pulse duration `dur` (s); a non-positive duration gives no pulse.
    /// Default 0.15 s.
    pub duration: f64,
}

impl Default for CosinePulse {
    fn default() -> Self {
        Self {
            peak_force: 5.7,
            scale: 1.0,
            t_on: 0.0,
            duration: 0.15,
        }
    }
}

impl CosinePulse {
    /// Envelope value `A(t)` (N) at time `t` (s).
    pub fn value(&self, t: f64) -> f64 {
        let tau = t - self.t_on;
        if self.duration <= 0.0 || !(0.0..=self.duration).contains(&tau) {
            return 0.0;
        }
        0.5 * self.scale * self.peak_force * (1.0 - (2.0 * PI * tau / self.duration).cos())
    }

    /// Closed-form integral of `A(t)` from `t0` to `t1` (N s); negative if `t1 < t0`.
    pub fn integral(&self, t0: f64, t1: f64) -> f64 {
        if t1 < t0 {
            return -self.integral(t1, t0);
        }
        if self.duration <= 0.0 {
            return 0.0;
        }
        let lo = (t0 - self.t_on).clamp(0.0, self.duration);
        let hi = (t1 - self.t_on).clamp(0.0, self.duration);
        self.primitive(hi) - self.primitive(lo)
    }

    /// Primitive of the pulse in local time `tau` in `[0, dur]`, zero at `tau = 0`.
    fn primitive(&self, tau: f64) -> f64 {
        let omega = 2.0 * PI / self.duration;
        0.5 * self.scale * self.peak_force * (tau - (omega * tau).sin() / omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Integrates A1 with `n` RK4 steps over `t`.
    fn a1_integrate(m: &StateDependent, u: f64, a0: f64, t: f64, n: usize) -> f64 {
        let dt = t / n as f64;
        (0..n).fold(a0, |a, _| m.step_rk4(u, a, dt))
    }

    #[test]
    fn a1_time_constants_follow_the_law() {
        let m = StateDependent::default();
        assert!((m.time_constant(1.0, 0.0) - 0.005).abs() < 1e-15);
        assert!((m.time_constant(1.0, 0.5) - 0.0125).abs() < 1e-15);
        assert!((m.time_constant(0.0, 1.0) - 0.02).abs() < 1e-15);
        assert!((m.time_constant(0.0, 0.0) - 0.08).abs() < 1e-15);
        // u is clamped: u = 2 behaves like u = 1.
        assert_eq!(m.derivative(2.0, 0.3), m.derivative(1.0, 0.3));
        assert_eq!(m.derivative(-1.0, 0.3), m.derivative(0.0, 0.3));
    }

    #[test]
    fn a1_rk4_converges_at_fourth_order() {
        let m = StateDependent::default();
        let (u, a0, t) = (0.8, 0.1, 0.05);
        let reference = a1_integrate(&m, u, a0, t, 20_000);
        let errors: Vec<f64> = [20, 40, 80, 160]
            .iter()
            .map(|&n| (a1_integrate(&m, u, a0, t, n) - reference).abs())
            .collect();
        for w in errors.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(
                (3.8..4.3).contains(&order),
                "order {order}, errors {errors:?}"
            );
        }
    }

    #[test]
    fn a2_constants() {
        let m = Bilinear::default();
        assert!((m.c1() - (1.0 / 0.015 - 1.0 / 0.060)).abs() < 1e-12);
        assert!((m.c2() - 1.0 / 0.060).abs() < 1e-12);
        assert!((m.rate(1.0) - 1.0 / 0.015).abs() < 1e-12);
        assert!((m.rate(0.0) - 1.0 / 0.060).abs() < 1e-12);
    }

    #[test]
    fn a2_exact_matches_rk4_of_the_ode() {
        let m = Bilinear::default();
        for &(u, a0) in &[(1.0, 0.0), (0.0, 1.0), (0.35, 0.8), (0.7, 0.2)] {
            let t = 0.2;
            let n = 20_000;
            let dt = t / n as f64;
            let mut a = a0;
            for _ in 0..n {
                let k1 = m.derivative(u, a);
                let k2 = m.derivative(u, a + 0.5 * dt * k1);
                let k3 = m.derivative(u, a + 0.5 * dt * k2);
                let k4 = m.derivative(u, a + dt * k3);
                a += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            }
            let exact = m.exact(u, a0, t);
            assert!(
                (a - exact).abs() < 1e-12,
                "u {u} a0 {a0}: rk4 {a} exact {exact}"
            );
        }
        assert_eq!(m.exact(0.4, 0.9, 0.0), 0.9);
    }

    #[test]
    fn a3_peak_at_mid_pulse_is_s_po() {
        let p = CosinePulse {
            t_on: 0.02,
            ..CosinePulse::default()
        };
        let peak = p.value(p.t_on + p.duration / 2.0);
        assert!((peak - p.scale * p.peak_force).abs() < 1e-12);
        assert!((peak - 5.7).abs() < 1e-12);
        assert_eq!(p.value(0.0), 0.0);
        assert_eq!(p.value(p.t_on + p.duration + 1e-9), 0.0);
        assert!(p.value(p.t_on).abs() < 1e-12);
    }

    #[test]
    fn a3_integral_over_pulse_closed_form() {
        let p = CosinePulse::default();
        let i = p.integral(p.t_on, p.t_on + p.duration);
        assert!((i - p.scale * p.peak_force * p.duration / 2.0).abs() < 1e-12);
        assert!((i - 0.4275).abs() < 1e-12);
        // Limits outside the pulse change nothing; reversed limits flip the sign.
        assert!((p.integral(-1.0, 1.0) - 0.4275).abs() < 1e-12);
        assert!((p.integral(1.0, -1.0) + 0.4275).abs() < 1e-12);
    }

    #[test]
    fn a3_integral_over_pulse_by_quadrature() {
        let p = CosinePulse::default();
        // Composite Simpson's rule.
        let n = 1000;
        let h = p.duration / n as f64;
        let mut s = p.value(p.t_on) + p.value(p.t_on + p.duration);
        for i in 1..n {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            s += w * p.value(p.t_on + i as f64 * h);
        }
        let i = s * h / 3.0;
        assert!((i - 0.4275).abs() < 1e-10, "quadrature {i}");
        // A partial window agrees with the closed form too.
        let (t0, t1) = (0.03, 0.11);
        let m = 800;
        let h = (t1 - t0) / m as f64;
        let mut s = p.value(t0) + p.value(t1);
        for i in 1..m {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            s += w * p.value(t0 + i as f64 * h);
        }
        assert!((s * h / 3.0 - p.integral(t0, t1)).abs() < 1e-10);
    }

    proptest! {
        #[test]
        fn a1_rk4_step_stays_in_unit_interval(
            u in 0.0..=1.0f64, a0 in 0.0..=1.0f64, dt in 1e-9..=1.0f64
        ) {
            let a = StateDependent::default().step_rk4(u, a0, dt);
            prop_assert!((0.0..=1.0).contains(&a), "a = {}", a);
        }

        #[test]
        fn a2_exact_stays_in_unit_interval(
            u in 0.0..=1.0f64, a0 in 0.0..=1.0f64, dt in 1e-9..=1.0f64
        ) {
            let a = Bilinear::default().exact(u, a0, dt);
            prop_assert!((0.0..=1.0).contains(&a), "a = {}", a);
        }
    }
}
