//! Force-velocity relations (fmus/muscle/README.md, relations FV1, FV2 and FV3).
//!
//! **Velocity convention.** Every `gain(v)` here takes the fibre *shortening*
//! velocity normalised by the optimal (or resting) fibre length, `v` in `l0/s`:
//! `v > 0` is shortening (concentric), `v < 0` is lengthening (eccentric). `vmax`
//! is in `l0/s` too. The gain is dimensionless: 1 at `v = 0`, 0 at and beyond
//! `v = vmax`, above 1 when lengthening.

/// FV1: Hill's hyperbola with a matching eccentric branch (jumper).
///
/// * shortening, `v > 0`: `(vmax - v) / (v/h + vmax)`, clamped to 0 for `v >= vmax`;
/// * lengthening, `v <= 0`: `1 + 4 v (h + 1) / (v (h + 5) - 4 h vmax)`.
///
/// Both branches have value 1 and slope `-(1 + 1/h)/vmax` at `v = 0`; the lengthening
/// branch saturates at `(5h + 9)/(h + 5)` (2.0205 for `h = 0.37`) as `v -> -inf`.
///
/// `h` is Hill's dimensionless curvature constant (`a/F0 = b/vmax`) and must be
/// positive; `h = f64::INFINITY` is supported. The branches are evaluated in the form
/// `(vmax - v)/(v/h + vmax)` and `1 + 4 v (1 + 1/h)/(v (1 + 5/h) - 4 vmax)`, which is
/// algebraically the same and has the `h -> inf` limit built in:
/// * shortening: `1 - v/vmax`, linear (motor-like: force falls linearly with speed);
/// * lengthening: `1 + 4 v/(v - 4 vmax) = (5v - 4 vmax)/(v - 4 vmax)`, which is the
///   same straight line `1 - v/vmax` to first order (slope `-1/vmax` at 0; with
///   `x = -v/vmax` it lies `x^2/(x + 4)` below the line, 0.22 % of the gain at
///   `x = 0.1`) and saturates at 5 far out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hill {
    /// Maximum shortening velocity `vmax` (l0/s), where the force vanishes.
    /// Default 15 l0/s.
    pub vmax: f64,
    /// Hill curvature constant `h` (dimensionless, > 0; `INFINITY` allowed).
    /// Default 0.37.
    pub h: f64,
}

impl Default for Hill {
    fn default() -> Self {
        Self {
            vmax: 15.0,
            h: 0.37,
        }
    }
}

impl Hill {
    /// FV2, Xenopus plantaris (swimmer): `(2.61 - V 2.61/vmax)/(V + 2.61)` with
    /// `vmax = 15 l0/s`, which is FV1 with `h = 2.61/vmax = 0.174`. The source has no
    /// lengthening branch; FV1's with that `h` is used.
    pub fn plantaris() -> Self {
        let vmax = 15.0;
        Self {
            vmax,
            h: 2.61 / vmax,
        }
    }

    /// Force-velocity gain (dimensionless) at shortening velocity `v` (l0/s,
    /// positive = shortening).
    pub fn gain(&self, v: f64) -> f64 {
        if v >= self.vmax {
            return 0.0;
        }
        let inv_h = 1.0 / self.h;
        if v > 0.0 {
            ((self.vmax - v) / (v * inv_h + self.vmax)).max(0.0)
        } else {
            1.0 + 4.0 * v * (1.0 + inv_h) / (v * (1.0 + 5.0 * inv_h) - 4.0 * self.vmax)
        }
    }

    /// Shortening velocity of maximum power `v FV1(v)` (l0/s):
    /// `vmax (sqrt(h^2 + h) - h)`, evaluated as `vmax / (sqrt(1 + 1/h) + 1)` so that
    /// `h = INFINITY` gives `vmax/2`. 5.1295 l0/s with the defaults.
    pub fn optimal_power_velocity(&self) -> f64 {
        self.vmax / ((1.0 + 1.0 / self.h).sqrt() + 1.0)
    }

    /// Eccentric plateau, the limit of the gain as `v -> -inf`:
    /// `1 + 4 (1 + 1/h)/(1 + 5/h) = (5h + 9)/(h + 5)` (dimensionless; 2.0205 for
    /// `h = 0.37`, 5 for `h = INFINITY`).
    pub fn lengthening_plateau(&self) -> f64 {
        let inv_h = 1.0 / self.h;
        1.0 + 4.0 * (1.0 + inv_h) / (1.0 + 5.0 * inv_h)
    }
}

/// FV3: the force-velocity relation of Thelen (2003), as in OpenSim's
/// `Thelen2003Muscle`, in forward form at full activation (antagonist hinge).
///
/// Thelen writes the relation inversely, fibre *lengthening* velocity from force:
/// `v_len = (0.25 + 0.75 a) vmax (F - a fl) / b` with
/// `b = a fl + F/af` when `F <= a fl` (shortening) and
/// `b = (2 + 2/af)(a fl flen - F)/(flen - 1)` when `F > a fl` (lengthening).
/// Setting `a = fl = 1` and solving for the normalised force `F`:
/// * shortening, `s = -v_len >= 0`: `F = (vmax - s)/(vmax + s/af)`, clamped to 0 for
///   `s >= vmax`; this is FV1 with `h = af`;
/// * lengthening, `w = v_len > 0`: `F = (vmax + w c flen)/(vmax + w c)` with
///   `c = (2 + 2/af)/(flen - 1)`, rising from 1 to the eccentric plateau `flen`.
///
/// The value is continuous at 0; the slope is not (the eccentric slope is twice the
/// concentric one, `-(2 + 2/af)/vmax` against `-(1 + 1/af)/vmax`), as in Thelen.
/// The activation scaling `(0.25 + 0.75 a)` of `vmax` is not applied: the gain is the
/// full-activation curve, multiplied by `a` by the caller.
///
/// The lengthening branch is evaluated as `(k + w flen)/(k + w)` with
/// `k = vmax/c = vmax (flen - 1)/(2 + 2/af)`, so `flen = 1` (no eccentric
/// enhancement) gives 1. Requires `vmax > 0`, `af > 0`, `flen >= 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thelen2003 {
    /// Maximum shortening velocity `vmax` (l0/s). Default 10 l0/s.
    pub vmax: f64,
    /// Concentric shape factor `af` (dimensionless; Hill's `a/F0`). Default 0.25.
    pub af: f64,
    /// Eccentric plateau `flen`: limit of the gain for fast lengthening
    /// (dimensionless, >= 1). Default 1.4.
    pub flen: f64,
}

impl Default for Thelen2003 {
    fn default() -> Self {
        Self {
            vmax: 10.0,
            af: 0.25,
            flen: 1.4,
        }
    }
}

impl Thelen2003 {
    /// Force-velocity gain (dimensionless) at shortening velocity `v` (l0/s,
    /// positive = shortening).
    pub fn gain(&self, v: f64) -> f64 {
        if v >= self.vmax {
            return 0.0;
        }
        if v >= 0.0 {
            ((self.vmax - v) / (self.vmax + v / self.af)).max(0.0)
        } else {
            let w = -v;
            let k = self.vmax * (self.flen - 1.0) / (2.0 + 2.0 / self.af);
            (k + w * self.flen) / (k + w)
        }
    }
}

/// Choice of force-velocity relation, for muscles whose model is a parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ForceVelocity {
    /// FV1/FV2, Hill's hyperbola with its eccentric branch.
    Hill(Hill),
    /// FV3, Thelen (2003) with an eccentric plateau.
    Thelen2003(Thelen2003),
    /// No velocity dependence, gain 1 everywhere ("viscosity off").
    None,
}

impl Default for ForceVelocity {
    /// FV1 with its defaults.
    fn default() -> Self {
        Self::Hill(Hill::default())
    }
}

impl ForceVelocity {
    /// Force-velocity gain (dimensionless) at shortening velocity `v` (l0/s,
    /// positive = shortening); 1 for [`ForceVelocity::None`].
    pub fn gain(&self, v: f64) -> f64 {
        match self {
            Self::Hill(m) => m.gain(v),
            Self::Thelen2003(m) => m.gain(v),
            Self::None => 1.0,
        }
    }

    /// The maximum shortening velocity (l0/s) of the curve, `None` without one.
    pub fn vmax(&self) -> Option<f64> {
        match self {
            Self::Hill(m) => Some(m.vmax),
            Self::Thelen2003(m) => Some(m.vmax),
            Self::None => None,
        }
    }

    /// The same curve with its maximum shortening velocity set to `vmax` (l0/s).
    pub fn with_vmax(self, vmax: f64) -> Self {
        match self {
            Self::Hill(m) => Self::Hill(Hill { vmax, ..m }),
            Self::Thelen2003(m) => Self::Thelen2003(Thelen2003 { vmax, ..m }),
            Self::None => Self::None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Golden-section search for the maximum of `f` on `[lo, hi]`.
    fn argmax(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
        let r = (5f64.sqrt() - 1.0) / 2.0;
        while hi - lo > 1e-10 {
            let x1 = hi - r * (hi - lo);
            let x2 = lo + r * (hi - lo);
            if f(x1) < f(x2) {
                lo = x1;
            } else {
                hi = x2;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn fv1_power_argmax_numeric_equals_closed_form() {
        let m = Hill::default();
        let numeric = argmax(|v| v * m.gain(v), 0.0, m.vmax);
        let closed = m.vmax * ((m.h * m.h + m.h).sqrt() - m.h);
        assert!((numeric - 5.1295).abs() < 1e-4, "numeric {numeric}");
        assert!((closed - 5.1295).abs() < 1e-4, "closed {closed}");
        assert!((numeric - closed).abs() < 1e-6);
        assert!((m.optimal_power_velocity() - closed).abs() < 1e-12);
    }

    #[test]
    fn fv1_isometric_is_one() {
        assert_eq!(Hill::default().gain(0.0), 1.0);
    }

    #[test]
    fn fv1_at_vmax_is_zero() {
        let m = Hill::default();
        assert_eq!(m.gain(15.0), 0.0);
        assert_eq!(m.gain(20.0), 0.0);
        assert!(m.gain(15.0 - 1e-9) > 0.0);
    }

    #[test]
    fn fv2_check_values_and_source_formula() {
        let m = Hill::plantaris();
        assert!((m.h - 0.174).abs() < 1e-15);
        assert!((m.gain(0.0) - 1.0).abs() < 1e-15);
        assert_eq!(m.gain(15.0), 0.0);
        for i in 1..150 {
            let v = i as f64 * 0.1;
            let source = (2.61 - v * 2.61 / 15.0) / (v + 2.61);
            assert!((m.gain(v) - source).abs() < 1e-12, "V = {v}");
        }
    }

    #[test]
    fn fv1_slope_is_continuous_at_zero() {
        for m in [
            Hill::default(),
            Hill::plantaris(),
            Hill { vmax: 8.0, h: 3.0 },
        ] {
            let d = 1e-6;
            let right = (m.gain(d) - m.gain(0.0)) / d;
            let left = (m.gain(0.0) - m.gain(-d)) / d;
            let exact = -(1.0 + 1.0 / m.h) / m.vmax;
            assert!(
                (right - exact).abs() < 1e-5 * exact.abs(),
                "{right} vs {exact}"
            );
            assert!(
                (left - exact).abs() < 1e-5 * exact.abs(),
                "{left} vs {exact}"
            );
        }
    }

    #[test]
    fn fv1_lengthening_plateau_is_2_0205_for_h_0_37() {
        let m = Hill::default();
        let plateau: f64 = (5.0 * 0.37 + 9.0) / (0.37 + 5.0);
        assert!((plateau - 2.0205).abs() < 5e-5, "plateau {plateau}");
        assert!((m.lengthening_plateau() - plateau).abs() < 1e-12);
        // Approached from below; within 1e-5 at 1e5 vmax.
        let far = m.gain(-1e5 * m.vmax);
        assert!(far < plateau && plateau - far < 1e-5, "far {far}");
        assert!(m.gain(-m.vmax) > 1.5 && m.gain(-m.vmax) < plateau);
    }

    #[test]
    fn fv1_infinite_h_is_the_linear_limit() {
        let inf = Hill {
            vmax: 15.0,
            h: f64::INFINITY,
        };
        let big = Hill {
            vmax: 15.0,
            h: 1e12,
        };
        for i in -300..=300 {
            let v = i as f64 * 0.1;
            let g = inf.gain(v);
            assert!(g.is_finite());
            if v >= 0.0 {
                assert!((g - (1.0 - v / 15.0).max(0.0)).abs() < 1e-12, "v {v}");
            } else {
                assert!((g - (5.0 * v - 60.0) / (v - 60.0)).abs() < 1e-12, "v {v}");
            }
            // The limit is the limit: a very large finite h gives the same curve.
            assert!((big.gain(v) - g).abs() < 1e-10, "v {v}");
        }
        // Slope -1/vmax from both sides, i.e. one straight line through 0.
        let d = 1e-6;
        assert!(((inf.gain(d) - 1.0) / d + 1.0 / 15.0).abs() < 1e-9);
        assert!(((1.0 - inf.gain(-d)) / d + 1.0 / 15.0).abs() < 1e-7);
        // First-order linear on the lengthening side: x^2/(x + 4) below the line.
        for i in 1..=15 {
            let v = -(i as f64) * 0.1;
            let x = -v / 15.0;
            let linear = 1.0 - v / 15.0;
            assert!((linear - inf.gain(v) - x * x / (x + 4.0)).abs() < 1e-12);
            assert!(linear - inf.gain(v) <= 0.0023 * linear);
        }
        assert!((inf.optimal_power_velocity() - 7.5).abs() < 1e-12);
        assert!((inf.lengthening_plateau() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn thelen_isometric_plateau_and_continuity() {
        let m = Thelen2003::default();
        assert_eq!(m.gain(0.0), 1.0);
        // Continuous value at 0, slopes -(1 + 1/af)/vmax and -(2 + 2/af)/vmax.
        assert!((m.gain(1e-14) - 1.0).abs() < 1e-13);
        assert!((m.gain(-1e-14) - 1.0).abs() < 1e-13);
        let d = 1e-9;
        assert!(((m.gain(d) - 1.0) / d + (1.0 + 1.0 / m.af) / m.vmax).abs() < 1e-6);
        assert!(((1.0 - m.gain(-d)) / d + (2.0 + 2.0 / m.af) / m.vmax).abs() < 1e-6);
        assert_eq!(m.gain(10.0), 0.0);
        let far = m.gain(-1e6 * m.vmax);
        assert!((far - m.flen).abs() < 1e-6, "far {far}");
        assert!(m.gain(-m.vmax) < m.flen);
        // Lengthening branch equals the published form with c.
        let c = (2.0 + 2.0 / m.af) / (m.flen - 1.0);
        for i in 1..100 {
            let w = i as f64 * 0.3;
            let published = (m.vmax + w * c * m.flen) / (m.vmax + w * c);
            assert!((m.gain(-w) - published).abs() < 1e-12);
        }
        // No eccentric enhancement: flen = 1 gives a flat lengthening branch.
        let flat = Thelen2003 { flen: 1.0, ..m };
        assert_eq!(flat.gain(-3.0), 1.0);
    }

    #[test]
    fn thelen_shortening_equals_fv1_with_h_af() {
        let t = Thelen2003::default();
        let h = Hill {
            vmax: t.vmax,
            h: t.af,
        };
        for i in 0..=120 {
            let v = i as f64 * 0.1;
            assert!((t.gain(v) - h.gain(v)).abs() < 1e-12, "v {v}");
        }
    }

    #[test]
    fn thelen_matches_its_inverse_form() {
        // Thelen's inverse: lengthening velocity from force at a = fl = 1.
        let m = Thelen2003::default();
        for i in -50..50 {
            let v = i as f64 * 0.19; // shortening velocity
            let f = m.gain(v);
            let b = if f <= 1.0 {
                1.0 + f / m.af
            } else {
                (2.0 + 2.0 / m.af) * (m.flen - f) / (m.flen - 1.0)
            };
            let v_len = m.vmax * (f - 1.0) / b;
            assert!((v_len + v).abs() < 1e-10, "v {v}: {v_len}");
        }
    }

    #[test]
    fn enum_dispatch_and_vmax_override() {
        assert_eq!(ForceVelocity::None.gain(3.0), 1.0);
        assert_eq!(ForceVelocity::None.gain(-300.0), 1.0);
        let h = ForceVelocity::Hill(Hill::default());
        assert_eq!(h.gain(2.0), Hill::default().gain(2.0));
        let t = ForceVelocity::Thelen2003(Thelen2003::default()).with_vmax(12.0);
        assert_eq!(t.vmax(), Some(12.0));
        assert_eq!(t.gain(12.0), 0.0);
        assert_eq!(ForceVelocity::None.vmax(), None);
    }

    proptest! {
        #[test]
        fn fv1_monotone_non_increasing(
            x in 0.0..1.0f64, y in 0.0..1.0f64, h in 0.05..20.0f64, vmax in 1.0..30.0f64
        ) {
            let (x, y) = if x <= y { (x, y) } else { (y, x) };
            for m in [Hill { vmax, h }, Hill { vmax, h: f64::INFINITY }, Hill::default()] {
                let v1 = -3.0 * m.vmax + 5.0 * m.vmax * x;
                let v2 = -3.0 * m.vmax + 5.0 * m.vmax * y;
                prop_assert!(m.gain(v1) + 1e-12 >= m.gain(v2), "{:?}: {} {}", m, v1, v2);
            }
        }

        #[test]
        fn thelen_monotone_non_increasing(
            x in 0.0..1.0f64, y in 0.0..1.0f64, af in 0.05..2.0f64, flen in 1.0..2.5f64
        ) {
            let (x, y) = if x <= y { (x, y) } else { (y, x) };
            for m in [Thelen2003 { vmax: 10.0, af, flen }, Thelen2003::default()] {
                let v1 = -3.0 * m.vmax + 5.0 * m.vmax * x;
                let v2 = -3.0 * m.vmax + 5.0 * m.vmax * y;
                prop_assert!(m.gain(v1) + 1e-12 >= m.gain(v2), "{:?}: {} {}", m, v1, v2);
            }
        }
    }
}
