//! Force-length relations of the fibre (fmus/muscle/README.md: FL1, FL2 and PE).
//!
//! All take the normalised fibre length `l = L/L0` (dimensionless; `L0` the
//! optimal fibre length) and return a force normalised by the maximum isometric
//! force `F0` (dimensionless).

/// FL1: Otten's (1987) active force-length relation (frog swimmer).
///
/// `FL(l) = exp(-| (l^b - 1)/s |^a)`; 1 at `l = 1`, lower everywhere else; 0 for
/// non-positive `l`. With the defaults `FL(1.072) = 0.904` (the swimming study's
/// text claims 0.95 there: this is the formula, not the claim). The optimal length
/// `Lo` (0.02 m for the Xenopus plantaris) belongs to the caller, who passes `L/Lo`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Otten {
    /// Exponent `b` shaping the skew between ascending and descending limbs
    /// (dimensionless). Default -1.44.
    pub b: f64,
    /// Width `s` (dimensionless; its sign only matters through `|.|`).
    /// Default -0.508.
    pub s: f64,
    /// Roundness `a` of the peak (dimensionless, > 0). Default 1.37.
    pub a: f64,
}

impl Default for Otten {
    fn default() -> Self {
        Self {
            b: -1.44,
            s: -0.508,
            a: 1.37,
        }
    }
}

impl Otten {
    /// Active force-length gain (dimensionless) at normalised length `l = L/Lo`.
    pub fn gain(&self, l: f64) -> f64 {
        if l.is_nan() || l <= 0.0 {
            return 0.0;
        }
        (-((l.powf(self.b) - 1.0) / self.s).abs().powf(self.a)).exp()
    }
}

/// FL2: active force-length relation peaking at 1 at `l = 1` (antagonist hinge,
/// lower leg). The default is the quadratic with half-width 0.5, which is zero
/// outside `0.5 < l < 1.5`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActiveForceLength {
    /// Inverted parabola `max(0, 1 - ((l - 1)/w)^2)`; zero outside `1 +- w`.
    Quadratic {
        /// Half-width `w` (dimensionless, normalised length, > 0). Default 0.5.
        half_width: f64,
    },
    /// Gaussian `exp(-((l - 1)/w)^2)`; below 2 % outside `1 +- 2w`.
    Gaussian {
        /// Width `w` (dimensionless, normalised length, > 0). Default 0.25.
        width: f64,
    },
}

impl Default for ActiveForceLength {
    /// The quadratic with half-width 0.5.
    fn default() -> Self {
        Self::quadratic()
    }
}

impl ActiveForceLength {
    /// The quadratic form with its default half-width 0.5.
    pub fn quadratic() -> Self {
        Self::Quadratic { half_width: 0.5 }
    }

    /// The Gaussian form with its default width 0.25.
    pub fn gaussian() -> Self {
        Self::Gaussian { width: 0.25 }
    }

    /// Active force-length gain (dimensionless) at normalised length `l = L/L0`.
    pub fn gain(&self, l: f64) -> f64 {
        match *self {
            Self::Quadratic { half_width } => {
                let x = (l - 1.0) / half_width;
                (1.0 - x * x).max(0.0)
            }
            Self::Gaussian { width } => {
                let x = (l - 1.0) / width;
                (-x * x).exp()
            }
        }
    }
}

/// PE: passive parallel-elastic element, exponential above slack (antagonist hinge,
/// lower leg).
///
/// `PE(l) = 0` for `l <= slack`, else
/// `PE(l) = (exp(k_pe (l - slack)/e0) - 1)/(exp(k_pe) - 1)`, normalised by `F0`, so
/// `PE(slack + e0) = 1`. With `slack = 1` this is the usual
/// `(exp(k_pe (L/L0 - 1)/e0) - 1)/(exp(k_pe) - 1)`. `k_pe = 0` gives the linear
/// limit `(l - slack)/e0`. `e0` must be positive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassiveElastic {
    /// Slack length, normalised by `L0` (dimensionless): no passive force below it.
    /// Default 1.0.
    pub slack: f64,
    /// Exponential shape factor `k_pe` (dimensionless). Default 4.0.
    pub k_pe: f64,
    /// Passive strain `e0` beyond slack at which the passive force equals `F0`
    /// (dimensionless). Default 0.6.
    pub strain_at_f0: f64,
}

impl Default for PassiveElastic {
    fn default() -> Self {
        Self {
            slack: 1.0,
            k_pe: 4.0,
            strain_at_f0: 0.6,
        }
    }
}

/// Below this `|k_pe|` the passive curve is evaluated as its linear limit.
const K_PE_LINEAR: f64 = 1e-8;

impl PassiveElastic {
    /// Passive force normalised by `F0` (dimensionless) at normalised length `l`.
    pub fn force(&self, l: f64) -> f64 {
        let x = l - self.slack;
        if x.is_nan() || x <= 0.0 {
            return 0.0;
        }
        let (k, e0) = (self.k_pe, self.strain_at_f0);
        if k.abs() < K_PE_LINEAR {
            x / e0
        } else {
            (k * x / e0).exp_m1() / k.exp_m1()
        }
    }

    /// Elastic energy stored at normalised length `l`, normalised by `F0 L0`
    /// (dimensionless; multiply by `F0 L0` for joules): the integral of
    /// [`force`](Self::force) over normalised length from `slack` to `l`,
    /// `((e0/k_pe)(exp(k_pe x/e0) - 1) - x)/(exp(k_pe) - 1)` with `x = l - slack`,
    /// and 0 for `l <= slack`.
    pub fn energy(&self, l: f64) -> f64 {
        let x = l - self.slack;
        if x.is_nan() || x <= 0.0 {
            return 0.0;
        }
        let (k, e0) = (self.k_pe, self.strain_at_f0);
        if k.abs() < K_PE_LINEAR {
            0.5 * x * x / e0
        } else {
            ((e0 / k) * (k * x / e0).exp_m1() - x) / k.exp_m1()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fl1_is_one_at_optimal_length() {
        assert_eq!(Otten::default().gain(1.0), 1.0);
    }

    #[test]
    fn fl1_at_1_072_is_0_904() {
        let g = Otten::default().gain(1.072);
        assert!((g - 0.904).abs() < 5e-4, "FL1(1.072) = {g}");
        // The study's 0.95 is not what the formula gives.
        assert!((g - 0.95).abs() > 0.04);
    }

    #[test]
    fn fl1_non_positive_length_gives_zero() {
        let m = Otten::default();
        assert_eq!(m.gain(0.0), 0.0);
        assert_eq!(m.gain(-0.3), 0.0);
        assert!(m.gain(1e-3) < 1e-12);
    }

    #[test]
    fn fl2_shapes() {
        let q = ActiveForceLength::default();
        assert_eq!(q, ActiveForceLength::Quadratic { half_width: 0.5 });
        assert_eq!(q.gain(1.0), 1.0);
        assert!((q.gain(1.25) - 0.75).abs() < 1e-12);
        assert!((q.gain(0.75) - 0.75).abs() < 1e-12);
        assert_eq!(q.gain(0.5), 0.0);
        assert_eq!(q.gain(1.5), 0.0);
        assert_eq!(q.gain(0.2), 0.0);
        assert_eq!(q.gain(2.0), 0.0);
        let g = ActiveForceLength::gaussian();
        assert_eq!(g.gain(1.0), 1.0);
        assert!((g.gain(1.25) - (-1f64).exp()).abs() < 1e-12);
        assert!(g.gain(0.5) < 0.02 && g.gain(1.5) < 0.02);
    }

    #[test]
    fn pe_zero_below_slack_and_one_at_slack_plus_e0() {
        let m = PassiveElastic::default();
        assert_eq!(m.force(0.5), 0.0);
        assert_eq!(m.force(1.0), 0.0);
        assert!((m.force(1.6) - 1.0).abs() < 1e-12);
        assert_eq!(m.energy(0.9), 0.0);
        let shifted = PassiveElastic { slack: 1.2, ..m };
        assert_eq!(shifted.force(1.1), 0.0);
        assert!((shifted.force(1.8) - 1.0).abs() < 1e-12);
        // Linear limit of k_pe -> 0, and continuity into it.
        let linear = PassiveElastic { k_pe: 0.0, ..m };
        assert!((linear.force(1.3) - 0.5).abs() < 1e-12);
        let small = PassiveElastic { k_pe: 1e-6, ..m };
        assert!((small.force(1.3) - 0.5).abs() < 1e-6);
        assert!((small.energy(1.3) - linear.energy(1.3)).abs() < 1e-6);
    }

    #[test]
    fn pe_energy_is_the_integral_of_force() {
        for m in [
            PassiveElastic::default(),
            PassiveElastic {
                slack: 0.9,
                k_pe: 6.0,
                strain_at_f0: 0.4,
            },
            PassiveElastic {
                k_pe: 0.0,
                ..PassiveElastic::default()
            },
        ] {
            for &l in &[m.slack + 0.05, m.slack + 0.3, m.slack + 0.8] {
                // Composite Simpson from slack to l.
                let n = 20_000;
                let h = (l - m.slack) / n as f64;
                let mut s = m.force(m.slack) + m.force(l);
                for i in 1..n {
                    let w = if i % 2 == 1 { 4.0 } else { 2.0 };
                    s += w * m.force(m.slack + i as f64 * h);
                }
                let numeric = s * h / 3.0;
                let exact = m.energy(l);
                assert!((numeric - exact).abs() < 1e-10 * exact, "{m:?} l {l}");
            }
        }
    }

    proptest! {
        #[test]
        fn fl_peaks_at_optimal_length(l in -1.0..4.0f64, w in 0.05..2.0f64) {
            let otten = Otten::default();
            prop_assert!(otten.gain(l) <= otten.gain(1.0));
            for fl in [
                ActiveForceLength::quadratic(),
                ActiveForceLength::gaussian(),
                ActiveForceLength::Quadratic { half_width: w },
                ActiveForceLength::Gaussian { width: w },
            ] {
                prop_assert!(fl.gain(l) <= fl.gain(1.0));
                prop_assert!(fl.gain(l) >= 0.0);
            }
        }

        #[test]
        fn pe_monotone_non_decreasing(
            x in -1.0..3.0f64, y in -1.0..3.0f64, k in 0.0..8.0f64, e0 in 0.1..1.0f64
        ) {
            let (x, y) = if x <= y { (x, y) } else { (y, x) };
            for m in [PassiveElastic::default(), PassiveElastic { slack: 1.0, k_pe: k, strain_at_f0: e0 }] {
                prop_assert!(m.force(x) <= m.force(y));
                prop_assert!(m.energy(x) <= m.energy(y));
            }
        }
    }
}
