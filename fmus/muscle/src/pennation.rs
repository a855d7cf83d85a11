//! Pennation: fibres at an angle `alpha` to the tendon (fmus/muscle/README.md).
//!
//! The fibre force acts on the tendon as `F cos(alpha)`, and the fibre length
//! projected on the tendon's line of action is `l_f cos(alpha)`. Lengths in m,
//! angles in rad.
//!
//! **Clamp.** The pennation angle is kept at or below [`MAX_PENNATION`] = 89 deg: as a
//! constant-thickness fibre shortens towards the muscle's thickness the angle would
//! reach 90 deg, where the fibre transmits no force and `d l_f / d l_projected`
//! vanishes (an equilibrium solver would stall). Below the fibre length at which the
//! angle reaches 89 deg the angle stays at 89 deg (the fibre then behaves as at a
//! constant angle), which keeps projected length a continuous, strictly increasing
//! function of fibre length. `alpha0` is clamped to `[0, 89 deg]` too.

/// Largest pennation angle used (rad): 89 degrees.
pub const MAX_PENNATION: f64 = 89.0 * core::f64::consts::PI / 180.0;

/// How the pennation angle changes with fibre length.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Pennation {
    /// Constant muscle thickness: `l_f sin(alpha) = l0 sin(alpha0)`, so the angle
    /// grows as the fibre shortens (the usual Hill-type assumption, as in OpenSim).
    #[default]
    ConstantThickness,
    /// The angle stays at `alpha0` whatever the fibre length.
    ConstantAngle,
}

/// Pennation geometry of a fibre at one length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PennationGeometry {
    /// `cos(alpha)` (dimensionless), at least `cos(89 deg)`.
    pub cos_alpha: f64,
    /// Fibre length projected on the tendon, `l_f cos(alpha)` (m).
    pub projected_length: f64,
    /// `d l_f / d l_projected` (dimensionless): fibre velocity per unit projected
    /// velocity. `cos(alpha)` for constant thickness, `1/cos(alpha)` at a constant
    /// (or clamped) angle.
    pub fibre_per_projected: f64,
}

impl Pennation {
    /// Geometry for fibre length `fibre_length` (m), optimal fibre length
    /// `optimal_length` (m) and pennation at optimal length `alpha0` (rad).
    /// Non-positive fibre lengths give a zero projected length.
    pub fn geometry(
        &self,
        fibre_length: f64,
        optimal_length: f64,
        alpha0: f64,
    ) -> PennationGeometry {
        let alpha0 = clamp_angle(alpha0);
        let l_f = fibre_length.max(0.0);
        match self {
            Self::ConstantAngle => constant_angle(l_f, alpha0.cos()),
            Self::ConstantThickness => {
                let h = thickness(optimal_length, alpha0);
                if h == 0.0 {
                    constant_angle(l_f, 1.0)
                } else if h < l_f * MAX_PENNATION.sin() {
                    // sqrt((l - h)(l + h)) keeps precision near alpha = 0.
                    let p = ((l_f - h) * (l_f + h)).sqrt();
                    let cos_alpha = p / l_f;
                    PennationGeometry {
                        cos_alpha,
                        projected_length: p,
                        fibre_per_projected: cos_alpha,
                    }
                } else {
                    constant_angle(l_f, MAX_PENNATION.cos())
                }
            }
        }
    }

    /// Inverse of [`geometry`](Self::geometry): the fibre length (m) whose projection
    /// on the tendon is `projected_length` (m). Non-positive projected lengths give 0.
    pub fn fibre_length(&self, projected_length: f64, optimal_length: f64, alpha0: f64) -> f64 {
        let alpha0 = clamp_angle(alpha0);
        let p = projected_length.max(0.0);
        match self {
            Self::ConstantAngle => p / alpha0.cos(),
            Self::ConstantThickness => {
                let h = thickness(optimal_length, alpha0);
                // Projected length at which the angle reaches the clamp.
                let p_clamp = h / MAX_PENNATION.tan();
                if p >= p_clamp {
                    p.hypot(h)
                } else {
                    p / MAX_PENNATION.cos()
                }
            }
        }
    }
}

/// Angle clamped to `[0, MAX_PENNATION]`; NaN becomes 0.
fn clamp_angle(alpha: f64) -> f64 {
    if alpha.is_nan() {
        0.0
    } else {
        alpha.clamp(0.0, MAX_PENNATION)
    }
}

/// Muscle thickness `l0 sin(alpha0)` (m), kept by the constant-thickness model.
fn thickness(optimal_length: f64, alpha0: f64) -> f64 {
    optimal_length.abs() * alpha0.sin()
}

fn constant_angle(l_f: f64, cos_alpha: f64) -> PennationGeometry {
    PennationGeometry {
        cos_alpha,
        projected_length: l_f * cos_alpha,
        fibre_per_projected: 1.0 / cos_alpha,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const L0: f64 = 0.1;
    const ALPHA0: f64 = 0.3;

    #[test]
    fn optimal_length_has_alpha0() {
        let g = Pennation::ConstantThickness.geometry(L0, L0, ALPHA0);
        assert!((g.cos_alpha - ALPHA0.cos()).abs() < 1e-12);
        assert!((g.projected_length - L0 * ALPHA0.cos()).abs() < 1e-12);
        let c = Pennation::ConstantAngle.geometry(0.7 * L0, L0, ALPHA0);
        assert!((c.cos_alpha - ALPHA0.cos()).abs() < 1e-15);
        assert!((c.projected_length - 0.7 * L0 * ALPHA0.cos()).abs() < 1e-15);
    }

    #[test]
    fn constant_thickness_keeps_thickness() {
        let h = L0 * ALPHA0.sin();
        for &l in &[0.5 * L0, 0.8 * L0, 1.3 * L0] {
            let g = Pennation::ConstantThickness.geometry(l, L0, ALPHA0);
            let sin_alpha = (1.0 - g.cos_alpha * g.cos_alpha).sqrt();
            assert!((l * sin_alpha - h).abs() < 1e-12);
        }
    }

    #[test]
    fn constant_thickness_round_trip() {
        let p = Pennation::ConstantThickness;
        for i in 0..=100 {
            let projected = i as f64 * 0.002;
            let l_f = p.fibre_length(projected, L0, ALPHA0);
            let back = p.geometry(l_f, L0, ALPHA0).projected_length;
            assert!(
                (back - projected).abs() < 1e-15,
                "{projected} -> {l_f} -> {back}"
            );
        }
    }

    #[test]
    fn velocity_factor_matches_finite_difference() {
        let d = 1e-7;
        for p in [Pennation::ConstantThickness, Pennation::ConstantAngle] {
            for &l in &[0.6 * L0, L0, 1.4 * L0] {
                let g = p.geometry(l, L0, ALPHA0);
                let dp = p.geometry(l + d, L0, ALPHA0).projected_length
                    - p.geometry(l - d, L0, ALPHA0).projected_length;
                assert!(
                    (2.0 * d / dp - g.fibre_per_projected).abs() < 1e-7,
                    "{p:?} l {l}"
                );
            }
        }
    }

    #[test]
    fn angle_is_clamped_at_89_degrees() {
        let p = Pennation::ConstantThickness;
        let h = L0 * ALPHA0.sin();
        let l_clamp = h / MAX_PENNATION.sin();
        for &l in &[0.0, 0.2 * l_clamp, 0.9 * l_clamp, l_clamp] {
            let g = p.geometry(l, L0, ALPHA0);
            assert!((g.cos_alpha - MAX_PENNATION.cos()).abs() < 1e-12, "l {l}");
        }
        // Continuous across the clamp.
        // Continuous across the clamp: no jump beyond the slope 1/cos(89 deg) < 60.
        let (l_below, l_above) = (l_clamp * (1.0 - 1e-12), l_clamp * (1.0 + 1e-12));
        let below = p.geometry(l_below, L0, ALPHA0).projected_length;
        let above = p.geometry(l_above, L0, ALPHA0).projected_length;
        assert!(above > below);
        assert!(above - below < 60.0 * (l_above - l_below) + 1e-15);
        let p_clamp = h / MAX_PENNATION.tan();
        assert!((below - p_clamp).abs() < 60.0 * (l_clamp - l_below) + 1e-15);
        // alpha0 beyond 89 deg and negative lengths are clamped, not NaN.
        let g = Pennation::ConstantAngle.geometry(-1.0, L0, 2.0);
        assert_eq!(g.projected_length, 0.0);
        assert!((g.cos_alpha - MAX_PENNATION.cos()).abs() < 1e-15);
        assert_eq!(p.fibre_length(-0.1, L0, ALPHA0), 0.0);
    }

    #[test]
    fn no_pennation_is_the_identity() {
        for p in [Pennation::ConstantThickness, Pennation::ConstantAngle] {
            let g = p.geometry(0.08, L0, 0.0);
            assert_eq!(g.cos_alpha, 1.0);
            assert_eq!(g.projected_length, 0.08);
            assert_eq!(p.fibre_length(0.08, L0, 0.0), 0.08);
        }
    }

    proptest! {
        #[test]
        fn round_trip_any_geometry(
            projected in 0.0..0.5f64, l0 in 0.01..0.3f64, alpha0 in 0.0..1.5f64
        ) {
            for p in [Pennation::ConstantThickness, Pennation::ConstantAngle] {
                let l_f = p.fibre_length(projected, l0, alpha0);
                let back = p.geometry(l_f, l0, alpha0).projected_length;
                prop_assert!((back - projected).abs() <= 1e-14 * (1.0 + projected / l0),
                    "{:?}: {} -> {} -> {}", p, projected, l_f, back);
            }
        }
    }
}
