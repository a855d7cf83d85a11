//! Series-elastic element: the tendon (fmus/muscle/README.md, SE).
//!
//! Tendon strain is `(L_t - L_ts)/L_ts` (dimensionless), `L_t` the tendon length
//! and `L_ts` its slack length (m); forces are normalised by the muscle's maximum
//! isometric force `F0`.

/// Tendon model of a musculotendon unit. Rigid by default.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Tendon {
    /// Inextensible tendon, always at its slack length.
    #[default]
    Rigid,
    /// Elastic tendon with Thelen's (2003) force-strain curve.
    Elastic(TendonCurve),
}

impl Tendon {
    /// `true` for [`Tendon::Rigid`].
    pub fn is_rigid(&self) -> bool {
        matches!(self, Self::Rigid)
    }
}

/// Thelen's (2003) tendon force-strain curve: exponential toe, then linear.
///
/// With `e_toe = 0.609 e0` and `k_lin = 1.712/e0` (`e0` = strain at `F0`):
/// * `F = 0` for strain `e <= 0` (a slack tendon carries no force);
/// * toe, `0 < e <= e_toe`: `F = f_toe/(exp(k_toe) - 1) (exp(k_toe e/e_toe) - 1)`;
/// * linear, `e > e_toe`: `F = k_lin (e - e_toe) + f_toe`.
///
/// With the published constants the value is continuous at `e_toe` (both pieces give
/// `f_toe`) but the slope is not quite: the toe ends with slope
/// `f_toe k_toe exp(k_toe)/((exp(k_toe) - 1) e_toe) = 1.71079/e0` and the linear part
/// has `1.712/e0`, a 0.07 % jump. At `e = e0` the force is 0.99939 `F0`, not exactly 1.
/// The constants 0.609 and 1.712 belong to the default `k_toe` and `f_toe`; changing
/// those two alone makes the discontinuities larger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TendonCurve {
    /// Tendon strain `e0` at which the force is (about) `F0` (dimensionless).
    /// Default 0.033.
    pub strain_at_f0: f64,
    /// Exponential shape factor of the toe region `k_toe` (dimensionless).
    /// Default 3.0.
    pub k_toe: f64,
    /// Normalised force `f_toe` at the end of the toe region (dimensionless).
    /// Default 0.33.
    pub f_toe: f64,
}

impl Default for TendonCurve {
    fn default() -> Self {
        Self {
            strain_at_f0: 0.033,
            k_toe: 3.0,
            f_toe: 0.33,
        }
    }
}

impl TendonCurve {
    /// Strain at the end of the toe region, `e_toe = 0.609 e0` (dimensionless).
    pub fn strain_toe(&self) -> f64 {
        0.609 * self.strain_at_f0
    }

    /// Slope of the linear region, `k_lin = 1.712/e0` (normalised force per unit
    /// strain).
    pub fn k_lin(&self) -> f64 {
        1.712 / self.strain_at_f0
    }

    /// Tendon force normalised by `F0` (dimensionless) at tendon strain `strain`.
    pub fn force(&self, strain: f64) -> f64 {
        if strain.is_nan() || strain <= 0.0 {
            return 0.0;
        }
        let e_toe = self.strain_toe();
        if strain <= e_toe {
            self.f_toe / self.k_toe.exp_m1() * (self.k_toe * strain / e_toe).exp_m1()
        } else {
            self.k_lin() * (strain - e_toe) + self.f_toe
        }
    }

    /// Inverse of [`force`](Self::force): the strain (dimensionless) at which the
    /// tendon carries normalised force `force`; 0 for `force <= 0`.
    pub fn strain(&self, force: f64) -> f64 {
        if force.is_nan() || force <= 0.0 {
            return 0.0;
        }
        let e_toe = self.strain_toe();
        if force <= self.f_toe {
            e_toe / self.k_toe * (force * self.k_toe.exp_m1() / self.f_toe).ln_1p()
        } else {
            e_toe + (force - self.f_toe) / self.k_lin()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn rigid_is_the_default() {
        assert_eq!(Tendon::default(), Tendon::Rigid);
        assert!(Tendon::Rigid.is_rigid());
        assert!(!Tendon::Elastic(TendonCurve::default()).is_rigid());
    }

    #[test]
    fn zero_at_zero_strain_and_below() {
        let c = TendonCurve::default();
        assert_eq!(c.force(0.0), 0.0);
        assert_eq!(c.force(-0.01), 0.0);
        assert!(c.force(1e-9) > 0.0);
    }

    #[test]
    fn about_f0_at_strain_at_f0() {
        let c = TendonCurve::default();
        let f = c.force(c.strain_at_f0);
        assert!((f - 1.0).abs() < 0.01, "F(e0) = {f}");
        assert!((f - (1.712 * (1.0 - 0.609) + 0.33)).abs() < 1e-12);
    }

    #[test]
    fn continuity_at_the_end_of_the_toe() {
        let c = TendonCurve::default();
        let e_toe = c.strain_toe();
        // Value: both pieces give f_toe.
        let toe = c.f_toe / c.k_toe.exp_m1() * c.k_toe.exp_m1();
        assert!((toe - c.f_toe).abs() < 1e-15);
        assert!((c.force(e_toe) - c.f_toe).abs() < 1e-15);
        assert!((c.force(e_toe * (1.0 + 1e-12)) - c.f_toe).abs() < 1e-9);
        // Slope: 1.71079/e0 at the end of the toe against k_lin = 1.712/e0.
        let toe_slope =
            c.f_toe * c.k_toe * c.k_toe.exp() / (c.k_toe.exp_m1() * e_toe) * c.strain_at_f0;
        assert!(
            (toe_slope - 1.710_791).abs() < 1e-6,
            "toe slope {toe_slope}"
        );
        let jump = (1.712 - toe_slope) / 1.712;
        assert!(jump > 0.0 && jump < 7.1e-4, "relative slope jump {jump}");
        let d = 1e-9;
        let left = (c.force(e_toe) - c.force(e_toe - d)) / d * c.strain_at_f0;
        let right = (c.force(e_toe + d) - c.force(e_toe)) / d * c.strain_at_f0;
        assert!((left - toe_slope).abs() < 1e-5, "left {left}");
        assert!((right - 1.712).abs() < 1e-5, "right {right}");
    }

    #[test]
    fn inverse_round_trip() {
        let c = TendonCurve::default();
        for i in 0..=200 {
            let e = i as f64 * 0.0003;
            assert!((c.strain(c.force(e)) - e).abs() < 1e-14, "e {e}");
        }
        assert_eq!(c.strain(-1.0), 0.0);
    }

    proptest! {
        #[test]
        fn monotone(x in -0.05..0.2f64, y in -0.05..0.2f64) {
            let (x, y) = if x <= y { (x, y) } else { (y, x) };
            let c = TendonCurve::default();
            prop_assert!(c.force(x) <= c.force(y), "{} {}", x, y);
        }
    }
}
