//! Quasi-steady blade elements with added mass (MODELS.md §5.2).
//!
//! An element at radius `r` moves normal to the plate, relative to the water, at
//! `u_n = r w - Vb sin(theta)` (`w = dtheta/dt`; the oncoming flow of a body swimming
//! forward at `Vb` has the normal component `Vb sin(theta)` in the direction of the
//! propulsive rotation). The water pushes back on it with
//! `dF = 0.5 rho Cn c(r) u_n |u_n| dr` (positive against the propulsive rotation,
//! i.e. forward for `0 < theta < pi`), and with the added-mass reaction
//! `rho pi c(r)^2/4 r dtheta2/dt2 dr` of the rotation.
//!
//! `u_n` changes sign at `r* = Vb sin(theta)/w`; the integrals are split there, so
//! every piece is a polynomial in `r` and the quadrature is exact.

use crate::planform::Planform;

/// The water and the plate's normal-force coefficient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Water {
    /// Density `rho` (kg/m^3). Default 1000.
    pub density: f64,
    /// Normal-force coefficient `Cn` of the flat plate (dimensionless). Default 1.2.
    pub normal_coefficient: f64,
}

impl Default for Water {
    fn default() -> Self {
        Water {
            density: 1000.0,
            normal_coefficient: 1.2,
        }
    }
}

/// The quasi-steady (velocity-squared) part of the load on the plate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QuasiSteady {
    /// Normal force (N), positive against the propulsive rotation.
    pub force: f64,
    /// Its moment about the ankle (N m), positive against the propulsive rotation.
    pub moment: f64,
}

/// The planform's integrals the added mass needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AddedMass {
    /// `integral rho pi c^2/4 r dr` (kg m): normal force per unit angular acceleration.
    pub first_moment: f64,
    /// `integral rho pi c^2/4 r^2 dr` (kg m^2): added moment of inertia about the ankle.
    pub inertia: f64,
}

/// The foot's hydrodynamics: a planform in water.
#[derive(Debug, Clone, PartialEq)]
pub struct BladeElements {
    pub planform: Planform,
    pub water: Water,
    pub added: AddedMass,
}

impl BladeElements {
    pub fn new(planform: Planform, water: Water) -> Self {
        let per_length = water.density * std::f64::consts::PI / 4.0;
        let added = AddedMass {
            first_moment: per_length * planform.integrate_all(|r, c| c * c * r),
            inertia: per_length * planform.integrate_all(|r, c| c * c * r * r),
        };
        BladeElements {
            planform,
            water,
            added,
        }
    }

    /// Normal velocity of the element at `r` relative to the water (m/s), positive in
    /// the propulsive direction, at foot angle `theta` (rad), rate `rate` (rad/s) and
    /// body velocity `vb` (m/s).
    pub fn normal_velocity(r: f64, theta: f64, rate: f64, vb: f64) -> f64 {
        r * rate - vb * theta.sin()
    }

    /// The quasi-steady normal force and its moment.
    pub fn quasi_steady(&self, theta: f64, rate: f64, vb: f64) -> QuasiSteady {
        let w = vb * theta.sin();
        let k = 0.5 * self.water.density * self.water.normal_coefficient;
        let (a, b) = (self.planform.points()[0].0, self.planform.length());
        let mut cuts = vec![a];
        if rate != 0.0 {
            let r_star = w / rate;
            if r_star > a && r_star < b {
                cuts.push(r_star);
            }
        }
        cuts.push(b);
        let mut out = QuasiSteady::default();
        for piece in cuts.windows(2) {
            out.force += self.planform.integrate(piece[0], piece[1], |r, c| {
                let u = r * rate - w;
                k * c * u * u.abs()
            });
            out.moment += self.planform.integrate(piece[0], piece[1], |r, c| {
                let u = r * rate - w;
                k * c * u * u.abs() * r
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planform::Preset;

    /// Midpoint rule with many elements, for comparison.
    fn brute(b: &BladeElements, theta: f64, rate: f64, vb: f64) -> QuasiSteady {
        let n = 200_000;
        let l = b.planform.length();
        let dr = l / n as f64;
        let k = 0.5 * b.water.density * b.water.normal_coefficient;
        let mut q = QuasiSteady::default();
        for i in 0..n {
            let r = (i as f64 + 0.5) * dr;
            let u = BladeElements::normal_velocity(r, theta, rate, vb);
            let df = k * b.planform.chord(r) * u * u.abs() * dr;
            q.force += df;
            q.moment += df * r;
        }
        q
    }

    #[test]
    fn split_quadrature_equals_a_fine_element_sum() {
        let b = BladeElements::new(Preset::Natural.planform(), Water::default());
        for &(theta, rate, vb) in &[
            (1.2, 20.0, 0.0),
            (1.2, 20.0, 0.3),
            (0.9, 5.0, 0.2),
            (2.0, -3.0, 0.1),
            (1.0, 0.0, 0.2),
        ] {
            let (q, r) = (b.quasi_steady(theta, rate, vb), brute(&b, theta, rate, vb));
            assert!(
                (q.force - r.force).abs() < 1e-8 * r.force.abs().max(1e-6),
                "{q:?} {r:?}"
            );
            assert!(
                (q.moment - r.moment).abs() < 1e-8 * r.moment.abs().max(1e-8),
                "{q:?} {r:?}"
            );
        }
    }

    #[test]
    fn added_mass_of_the_trapezoid_in_closed_form() {
        // c = h (1 + 2 r/L): integral c^2 r^2 dr = h^2 L^3 (1/3 + 1 + 4/5) = 32 h^2 L^3/15.
        for p in Preset::ALL {
            let b = BladeElements::new(p.planform(), Water::default());
            let l = b.planform.length();
            let h = 6e-4 / (2.0 * l);
            let i = 1000.0 * std::f64::consts::PI / 4.0 * 32.0 / 15.0 * h * h * l.powi(3);
            assert!((b.added.inertia - i).abs() < 1e-12 * i, "{}", p.name());
        }
    }
}
