//! The five substrate presets of fmus/substrate/README.md: loading-curve points (converted from
//! mm -> N to SI), and the rate coefficient, friction coefficient and plastic
//! residual fraction chosen for each (illustrative, like the points).

use crate::contact::{Config, Foot, Grid, Material, NormalLaw, Tangential};
use crate::curve::LoadingCurve;

/// A preset material, numbered as the `preset` parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    Rubber = 0,
    Cardboard = 1,
    Foam = 2,
    Turf = 3,
    Sponge = 4,
}

impl Preset {
    pub const ALL: [Preset; 5] = [
        Preset::Rubber,
        Preset::Cardboard,
        Preset::Foam,
        Preset::Turf,
        Preset::Sponge,
    ];

    pub fn from_index(i: i32) -> Option<Preset> {
        Preset::ALL.into_iter().find(|p| *p as i32 == i)
    }

    /// Its name: the item of the `preset` Enumeration ([`crate::PRESETS`]).
    pub fn name(self) -> &'static str {
        crate::PRESETS
            .item(self as i32)
            .map_or("(not an item of Substrate.Preset)", |i| i.name)
    }

    /// The table of fmus/substrate/README.md in SI: (depth m, force N).
    pub fn points(self) -> &'static [(f64, f64)] {
        match self {
            Preset::Rubber => &[(0.0, 0.0), (1.5e-3, 30.0)],
            Preset::Cardboard => &[
                (0.0, 0.0),
                (1e-3, 6.0),
                (2e-3, 9.0),
                (6e-3, 11.0),
                (7e-3, 30.0),
            ],
            Preset::Foam => &[(0.0, 0.0), (1e-3, 6.0), (2.2e-3, 36.0)],
            Preset::Turf => &[(0.0, 0.0), (6e-3, 1.0), (12e-3, 31.0)],
            Preset::Sponge => &[
                (0.0, 0.0),
                (5e-3, 8.0),
                (10e-3, 14.0),
                (20e-3, 22.0),
                (30e-3, 26.0),
            ],
        }
    }

    /// Rate coefficient `c` (s/m) of the factor `1 + c d(depth)/dt`. For the
    /// elastomers, from the Hunt-Crossley relation `c = 3 (1 - e) / (2 v)` with a
    /// coefficient of restitution `e` at an impact speed `v` of 0.3 m/s (the passive
    /// jumper's landing): rubber `e` = 0.8 gives 1.0, the foam (`e` = 0.7) 1.5; the
    /// others are illustrative, the open-cell sponge the most viscous.
    pub fn rate_coefficient(self) -> f64 {
        match self {
            Preset::Rubber => 1.0,
            Preset::Cardboard => 0.5,
            Preset::Foam => 1.5,
            Preset::Turf => 0.5,
            Preset::Sponge => 2.0,
        }
    }

    /// Coulomb friction coefficient `mu` of a rubber-soled foot (the rig's foot
    /// attachment) on the material: rubber on rubber, foam and turf about 1, on
    /// cardboard less; on the sponge more, standing for the hold of the pit the
    /// foot sinks into (its sides push back, which a half-space does not model).
    /// The jump needs these: the body slides on a vertical rail, so the foot must
    /// carry a horizontal force of 0.7-0.9 times the vertical one to push off
    /// (README: the slip thresholds measured per substrate).
    pub fn friction_coefficient(self) -> f64 {
        match self {
            Preset::Rubber => 1.0,
            Preset::Cardboard => 0.8,
            Preset::Foam => 1.0,
            Preset::Turf => 1.0,
            Preset::Sponge => 1.2,
        }
    }

    /// Residual depth after unloading, as a fraction of the maximum depth (0: elastic).
    pub fn residual_fraction(self) -> f64 {
        match self {
            Preset::Foam => 0.3,
            Preset::Turf => 0.5,
            _ => 0.0,
        }
    }

    pub fn curve(self) -> LoadingCurve {
        LoadingCurve::new(self.points()).expect("preset tables are valid")
    }

    pub fn material(self) -> Material {
        Material {
            curve: self.curve(),
            rate_coefficient: self.rate_coefficient(),
            friction_coefficient: self.friction_coefficient(),
            residual_fraction: self.residual_fraction(),
        }
    }
}

impl Config {
    /// The substrate FMU's default configuration (its parameters' start values) with
    /// a preset's material: what the FMU computes when only `preset` is set.
    pub fn with_preset(preset: Preset) -> Config {
        let (x_min, x_max, cell) = (-0.1, 0.1, 0.25e-3);
        Config {
            foot: Foot {
                length: 0.040,
                radius: 0.010,
            },
            law: NormalLaw::Edge,
            surface_z: 0.0,
            material: preset.material(),
            tangential: Tangential {
                stiffness: 2e4,
                damping: 10.0,
            },
            panels: 64,
            grid: Grid {
                x_min,
                cell,
                cells: ((x_max - x_min) / cell).round() as usize,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_reproduces_its_points_in_millimetres_and_newtons() {
        let mm = |p: Preset| -> Vec<(f64, f64)> {
            p.curve().points().map(|(d, f)| (d * 1e3, f)).collect()
        };
        let close = |a: &[(f64, f64)], b: &[(f64, f64)]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| (x.0 - y.0).abs() < 1e-12 && x.1 == y.1)
        };
        assert!(close(&mm(Preset::Rubber), &[(0.0, 0.0), (1.5, 30.0)]));
        assert!(close(
            &mm(Preset::Cardboard),
            &[(0.0, 0.0), (1.0, 6.0), (2.0, 9.0), (6.0, 11.0), (7.0, 30.0)]
        ));
        assert!(close(
            &mm(Preset::Foam),
            &[(0.0, 0.0), (1.0, 6.0), (2.2, 36.0)]
        ));
        assert!(close(
            &mm(Preset::Turf),
            &[(0.0, 0.0), (6.0, 1.0), (12.0, 31.0)]
        ));
        assert!(close(
            &mm(Preset::Sponge),
            &[
                (0.0, 0.0),
                (5.0, 8.0),
                (10.0, 14.0),
                (20.0, 22.0),
                (30.0, 26.0)
            ]
        ));
        for (i, p) in Preset::ALL.iter().enumerate() {
            assert_eq!(Preset::from_index(i as i32), Some(*p));
        }
        assert_eq!(Preset::from_index(5), None);
        // The `preset` Enumeration names every preset, in order, and nothing else.
        let items: Vec<(i32, &str)> = crate::PRESETS
            .items
            .iter()
            .map(|i| (i.value, i.name))
            .collect();
        let presets: Vec<(i32, &str)> = Preset::ALL.iter().map(|p| (*p as i32, p.name())).collect();
        assert_eq!(items, presets);
        assert_eq!(
            presets.iter().map(|(_, n)| *n).collect::<Vec<_>>(),
            ["rubber", "cardboard", "foam", "turf", "sponge"]
        );
        // Plastic: foam and turf only.
        let plastic: Vec<&str> = Preset::ALL
            .iter()
            .filter(|p| p.residual_fraction() > 0.0)
            .map(|p| p.name())
            .collect();
        assert_eq!(plastic, ["foam", "turf"]);
    }
}
