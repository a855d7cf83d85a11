//! The foot's planform: chord width `c(r)` along the radial distance `r` from the
//! ankle axis, piecewise linear between points (fmus/aquarium/README.md).
//!
//! The four presets are trapezoids of equal area (6 cm^2) widening from heel to toe
//! (toe width 3x heel width) with aspect ratio `AR = L_foot^2/area` of 0.74, 1.4 (the
//! natural Xenopus foot), 2.9 and 4.9, so `L_foot = sqrt(AR area)`; the heel sits on
//! the ankle axis (`r = 0`). A table of `(r, c)` points replaces them.
//!
//! Every integral here is exact: on each linear piece the integrands are polynomials
//! of degree at most 4 in `r`, and 3-point Gauss-Legendre is exact to degree 5.

use std::fmt;

/// Area of every preset foot (m^2): 6 cm^2.
pub const PRESET_AREA: f64 = 6e-4;
/// Toe width over heel width of the preset trapezoids.
pub const PRESET_TAPER: f64 = 3.0;

/// The four preset feet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// AR 0.74: short and broad.
    Ar074 = 0,
    /// AR 1.4: the natural Xenopus foot.
    Natural = 1,
    /// AR 2.9.
    Ar29 = 2,
    /// AR 4.9: long and narrow.
    Ar49 = 3,
}

impl Preset {
    pub const ALL: [Preset; 4] = [Preset::Ar074, Preset::Natural, Preset::Ar29, Preset::Ar49];

    /// The preset with this `foot.preset` number.
    pub fn from_index(i: i32) -> Option<Preset> {
        Self::ALL.get(usize::try_from(i).ok()?).copied()
    }

    /// Aspect ratio `L_foot^2/area` (dimensionless).
    pub fn aspect_ratio(self) -> f64 {
        match self {
            Preset::Ar074 => 0.74,
            Preset::Natural => 1.4,
            Preset::Ar29 => 2.9,
            Preset::Ar49 => 4.9,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Preset::Ar074 => "AR 0.74",
            Preset::Natural => "AR 1.4 (natural)",
            Preset::Ar29 => "AR 2.9",
            Preset::Ar49 => "AR 4.9",
        }
    }

    /// The preset's trapezoid.
    pub fn planform(self) -> Planform {
        Planform::trapezoid(PRESET_AREA, self.aspect_ratio(), PRESET_TAPER)
    }
}

/// Why a planform table was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanformError(pub String);

impl fmt::Display for PlanformError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlanformError {}

/// Chord `c(r)`, linear between `points` `(r, c)` (m, m), `r` strictly increasing
/// from `r >= 0`, `c >= 0`; no chord outside `[r_first, r_last]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Planform {
    points: Vec<(f64, f64)>,
}

/// 3-point Gauss-Legendre nodes and weights on [-1, 1].
const GAUSS: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 5.0 / 9.0),
    (0.0, 8.0 / 9.0),
    (0.774_596_669_241_483_4, 5.0 / 9.0),
];

impl Planform {
    /// A trapezoid of `area` (m^2) and aspect ratio `ar` = length^2/area with the heel
    /// on the axis and the toe `taper` times as wide as the heel.
    pub fn trapezoid(area: f64, ar: f64, taper: f64) -> Planform {
        let length = (ar * area).sqrt();
        let heel = 2.0 * area / (length * (1.0 + taper));
        Planform {
            points: vec![(0.0, heel), (length, taper * heel)],
        }
    }

    /// A planform from `(r, c)` points (m): at least two, `r` strictly increasing and
    /// not negative, `c` not negative, some area.
    pub fn from_points(points: Vec<(f64, f64)>) -> Result<Planform, PlanformError> {
        if points.len() < 2 {
            return Err(PlanformError(format!(
                "a planform table needs at least two (r, c) points, got {}",
                points.len()
            )));
        }
        for (k, &(r, c)) in points.iter().enumerate() {
            if !r.is_finite() || !c.is_finite() || r < 0.0 || c < 0.0 {
                return Err(PlanformError(format!(
                    "point {} (r = {r} m, c = {c} m): r and c must be finite and not negative",
                    k + 1
                )));
            }
            if k > 0 && r <= points[k - 1].0 {
                return Err(PlanformError(format!(
                    "point {} (r = {r} m): r must increase strictly along the table (previous r = {} m)",
                    k + 1,
                    points[k - 1].0
                )));
            }
        }
        let p = Planform { points };
        if p.area() <= 0.0 {
            return Err(PlanformError(
                "the planform table encloses no area: every chord is 0".into(),
            ));
        }
        Ok(p)
    }

    /// Parses `"r c; r c; ..."` (m; commas or blanks between r and c) into a planform.
    pub fn parse(text: &str) -> Result<Planform, PlanformError> {
        let mut points = Vec::new();
        for (k, item) in text
            .split(';')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .enumerate()
        {
            let nums: Vec<&str> = item
                .split(|ch: char| ch == ',' || ch.is_whitespace())
                .filter(|s| !s.is_empty())
                .collect();
            let parsed: Vec<f64> = nums.iter().filter_map(|s| s.parse().ok()).collect();
            if nums.len() != 2 || parsed.len() != 2 {
                return Err(PlanformError(format!(
                    "entry {} \"{item}\" is not two numbers \"r c\" (in m); write e.g. \"0 0.01; 0.03 0.02\"",
                    k + 1
                )));
            }
            points.push((parsed[0], parsed[1]));
        }
        Planform::from_points(points)
    }

    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// Distance of the toe from the ankle axis, `L_foot` (m).
    pub fn length(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.0)
    }

    /// Chord at `r` (m); 0 outside the planform.
    pub fn chord(&self, r: f64) -> f64 {
        let (first, last) = (self.points[0], self.points[self.points.len() - 1]);
        if r < first.0 || r > last.0 {
            return 0.0;
        }
        for w in self.points.windows(2) {
            let ((r0, c0), (r1, c1)) = (w[0], w[1]);
            if r <= r1 {
                return c0 + (c1 - c0) * (r - r0) / (r1 - r0);
            }
        }
        last.1
    }

    /// `integral f(r, c(r)) dr` over `[a, b]` within the planform, exactly for
    /// integrands polynomial of degree <= 5 on each linear piece. `a <= b`.
    pub fn integrate(&self, a: f64, b: f64, f: impl Fn(f64, f64) -> f64) -> f64 {
        let mut sum = 0.0;
        for w in self.points.windows(2) {
            let ((r0, c0), (r1, c1)) = (w[0], w[1]);
            let (lo, hi) = (a.max(r0), b.min(r1));
            if hi <= lo {
                continue;
            }
            let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            for (x, wt) in GAUSS {
                let r = mid + half * x;
                let c = c0 + (c1 - c0) * (r - r0) / (r1 - r0);
                sum += wt * half * f(r, c);
            }
        }
        sum
    }

    /// The same over the whole planform.
    pub fn integrate_all(&self, f: impl Fn(f64, f64) -> f64) -> f64 {
        self.integrate(self.points[0].0, self.length(), f)
    }

    /// Area `integral c dr` (m^2).
    pub fn area(&self) -> f64 {
        self.integrate_all(|_, c| c)
    }

    /// Aspect ratio `L_foot^2/area` (dimensionless).
    pub fn aspect_ratio(&self) -> f64 {
        self.length().powi(2) / self.area()
    }

    /// Moment `integral c r^k dr` (m^(k+2)); k = 2 gives the second moment in the
    /// normal force of a plate rotating in still water, k = 3 its moment.
    pub fn moment(&self, k: i32) -> f64 {
        self.integrate_all(|r, c| c * r.powi(k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_the_area_aspect_ratio_and_taper_asked_for() {
        for p in Preset::ALL {
            let f = p.planform();
            assert!((f.area() - 6e-4).abs() < 1e-15, "{}", p.name());
            assert!((f.aspect_ratio() - p.aspect_ratio()).abs() < 1e-12);
            let (heel, toe) = (f.points()[0].1, f.points()[1].1);
            assert!((toe / heel - 3.0).abs() < 1e-12);
            assert!((f.length() - (p.aspect_ratio() * 6e-4).sqrt()).abs() < 1e-15);
        }
        // The natural foot: 29.0 mm long, heel 10.4 mm, toe 31.1 mm wide.
        let n = Preset::Natural.planform();
        assert!((n.length() - 0.028_983).abs() < 1e-6);
        assert!((n.points()[0].1 - 0.010_351).abs() < 1e-6);
    }

    #[test]
    fn second_moments_match_the_trapezoid_closed_form() {
        // c(r) = h (1 + 2 r/L), h = A/(2L): integral c r^2 dr = 5 A L^2/12, and
        // integral c r^3 dr = 13 A L^3/40.
        for p in Preset::ALL {
            let f = p.planform();
            let (a, l) = (6e-4, f.length());
            assert!((f.moment(2) - 5.0 * a * l * l / 12.0).abs() < 1e-15 * l * l);
            assert!((f.moment(3) - 13.0 * a * l.powi(3) / 40.0).abs() < 1e-16 * l.powi(3));
        }
    }

    #[test]
    fn tables_parse_and_bad_tables_are_refused_with_the_reason() {
        let f = Planform::parse("0 0.01; 0.02, 0.03 ;0.03 0").unwrap();
        assert_eq!(f.points(), &[(0.0, 0.01), (0.02, 0.03), (0.03, 0.0)]);
        assert!((f.area() - (0.02 * 0.02 + 0.01 * 0.015)).abs() < 1e-15);
        assert!((f.chord(0.01) - 0.02).abs() < 1e-15);
        assert_eq!(f.chord(0.04), 0.0);
        for (bad, says) in [
            ("0 0.01", "at least two"),
            ("0 0.01; 0.02", "two numbers"),
            ("0.02 0.01; 0.01 0.02", "increase strictly"),
            ("0 -1; 0.02 0.01", "not negative"),
            ("0 0; 0.02 0", "no area"),
        ] {
            let e = Planform::parse(bad).unwrap_err();
            assert!(e.0.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn gauss_pieces_are_exact_for_quartics_split_anywhere() {
        let f = Preset::Ar29.planform();
        let l = f.length();
        let whole = f.moment(3);
        let split = f.integrate(0.0, 0.37 * l, |r, c| c * r.powi(3))
            + f.integrate(0.37 * l, l, |r, c| c * r.powi(3));
        assert!((whole - split).abs() < 1e-18);
    }
}
