//! Quasi-steady blade elements with added mass (fmus/aquarium/README.md).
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

    #[test]
    fn a_plate_turned_at_a_prescribed_rate_in_still_water_gives_the_closed_form() {
        // Rate prescribed, Vb = 0: every element moves at u_n = r w, so
        // F = 0.5 rho Cn w^2 S2 and M = 0.5 rho Cn w^2 S3 with S2 = integral c r^2 dr =
        // 5 A L^2/12 and S3 = 13 A L^3/40 for the trapezoids (L = sqrt(AR A)), written
        // out here from the preset's definition, not from the planform's quadrature.
        let (rho, cn, area) = (1000.0, 1.2, 6e-4);
        for p in Preset::ALL {
            let b = BladeElements::new(p.planform(), Water::default());
            let l = (p.aspect_ratio() * area).sqrt();
            let (s2, s3) = (5.0 * area * l * l / 12.0, 13.0 * area * l.powi(3) / 40.0);
            let mut per_w2 = Vec::new();
            for w in [2.0, 5.0, 10.0, 20.0, 40.0, 80.0] {
                // The angle does not matter without flow.
                for theta in [0.3, 1.2, 2.8] {
                    let q = b.quasi_steady(theta, w, 0.0);
                    let (f, m) = (0.5 * rho * cn * w * w * s2, 0.5 * rho * cn * w * w * s3);
                    assert!(
                        (q.force - f).abs() < 1e-12 * f,
                        "{} w {w}: F {} vs {f}",
                        p.name(),
                        q.force
                    );
                    assert!(
                        (q.moment - m).abs() < 1e-12 * m,
                        "{} w {w}: M {} vs {m}",
                        p.name(),
                        q.moment
                    );
                    // Turning backwards reverses the force (u_n |u_n|).
                    assert!((b.quasi_steady(theta, -w, 0.0).force + f).abs() < 1e-12 * f);
                }
                per_w2.push(b.quasi_steady(1.0, w, 0.0).force / (w * w));
            }
            // F proportional to w^2: F/w^2 the same at every rate, 0.5 rho Cn S2.
            for k in &per_w2 {
                assert!(
                    (k - 0.5 * rho * cn * s2).abs() < 1e-12 * k,
                    "{}: {per_w2:?}",
                    p.name()
                );
            }
        }
    }

    /// `integral c r u_n |u_n| dr` of a preset at 90 deg by a fine midpoint sum with the
    /// trapezoid's chord written out (c = h (1 + 2 r/L), h = A/(2L)), and the
    /// same weighted by r: the force's and the moment's quasi-steady integrands.
    fn force_and_moment_integrals(ar: f64, w: f64, vb: f64) -> (f64, f64) {
        let (area, n) = (6e-4, 100_000);
        let l = (ar * area).sqrt();
        let h = area / (2.0 * l);
        let dr = l / n as f64;
        let (mut f, mut m) = (0.0, 0.0);
        for i in 0..n {
            let r = (i as f64 + 0.5) * dr;
            let u = r * w - vb;
            let df = h * (1.0 + 2.0 * r / l) * u * u.abs() * dr;
            f += df;
            m += df * r;
        }
        (f, m)
    }

    /// The toe speed `L w / Vb` at which `g` changes sign, by bisection on `w`.
    fn zero_crossing(ar: f64, vb: f64, g: impl Fn(f64, f64) -> f64) -> f64 {
        let l = (ar * 6e-4_f64).sqrt();
        let (mut lo, mut hi) = (vb / l, 4.0 * vb / l);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            let (f, m) = force_and_moment_integrals(ar, mid, vb);
            if g(f, m) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi) * l / vb
    }

    #[test]
    fn the_normal_force_turns_into_thrust_later_than_the_moment() {
        // Foot across the flow (theta = 90 deg), Vb = 0.3 m/s. The inner part of the
        // foot is slower than the flow until the toe runs well ahead of it; the moment
        // weights the fast outer elements by r, so it turns positive first: at toe
        // speed 1.47 Vb for the natural foot, the normal force (and so the thrust
        // F sin theta) only at 1.77 Vb. Independent of Vb (u_n/Vb depends on L w/Vb).
        let vb = 0.3;
        let b = BladeElements::new(Preset::Natural.planform(), Water::default());
        let l = b.planform.length();
        let force_zero = zero_crossing(1.4, vb, |f, _| f);
        let moment_zero = zero_crossing(1.4, vb, |_, m| m);
        assert!(
            (force_zero - 1.77).abs() < 0.005,
            "force turns at {force_zero} Vb"
        );
        assert!(
            (moment_zero - 1.47).abs() < 0.005,
            "moment turns at {moment_zero} Vb"
        );
        for k in 0..=400 {
            let ratio = k as f64 * 0.01;
            let q = b.quasi_steady(std::f64::consts::FRAC_PI_2, ratio * vb / l, vb);
            let (f, m) = force_and_moment_integrals(1.4, ratio * vb / l, vb);
            // Away from the crossings (where the midpoint sum's error decides the sign).
            if (ratio - force_zero).abs() > 1e-3 {
                assert_eq!(
                    q.force > 0.0,
                    ratio > force_zero,
                    "toe {ratio} Vb: F {}",
                    q.force
                );
                assert_eq!(q.force > 0.0, f > 0.0);
            }
            if (ratio - moment_zero).abs() > 1e-3 {
                assert_eq!(
                    q.moment > 0.0,
                    ratio > moment_zero,
                    "toe {ratio} Vb: M {}",
                    q.moment
                );
                assert_eq!(q.moment > 0.0, m > 0.0);
            }
        }
        // The crossings depend on the chord's shape along r/L only, and the four
        // trapezoids share it (toe 3x heel): they share the crossings.
        for p in Preset::ALL {
            let fz = zero_crossing(p.aspect_ratio(), vb, |f, _| f);
            assert!((fz - force_zero).abs() < 1e-6, "{}: {fz}", p.name());
        }
        eprintln!(
            "natural foot at 90 deg: moment > 0 above toe speed {moment_zero:.3} Vb, force above {force_zero:.3} Vb"
        );
    }
}
