//! Laws that hold for every pose, velocity and history: the substrate never pulls,
//! friction stays in its cone, outputs are finite, stored energy is non-negative,
//! and the outputs between steps (calculate) agree with the physics.

mod common;

use common::{Fmu, Setup};
use proptest::prelude::*;
use substrate::contact::{Config, ContactModel, Foot, Grid, NormalLaw, Pose, Tangential, Twist};
use substrate::presets::Preset;

fn config(preset: usize, radius: f64, length: f64, panels: usize, law: NormalLaw) -> Config {
    Config {
        foot: Foot { length, radius },
        law,
        surface_z: 0.0,
        material: Preset::ALL[preset].material(),
        tangential: Tangential {
            stiffness: 2e4,
            damping: 10.0,
        },
        panels,
        grid: Grid {
            x_min: -0.05,
            cell: 0.25e-3,
            cells: 400,
        },
    }
}

fn motion() -> impl Strategy<Value = (Pose, Twist)> {
    (
        -0.08..0.08f64,
        -0.06..0.03f64,
        -4.0..4.0f64,
        -3.0..3.0f64,
        -3.0..3.0f64,
        -60.0..60.0f64,
    )
        .prop_map(|(x, z, pitch, vx, vz, pitch_rate)| {
            (Pose { x, z, pitch }, Twist { vx, vz, pitch_rate })
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn never_pulls_stays_in_the_friction_cone_and_is_finite(
        preset in 0..5usize,
        radius in 0.0..0.02f64,
        length in 0.005..0.06f64,
        panels in 1..80usize,
        tip_law in any::<bool>(),
        history in proptest::collection::vec(motion(), 1..25),
    ) {
        let law = if tip_law { NormalLaw::Tip } else { NormalLaw::Edge };
        let cfg = config(preset, radius, length, panels, law);
        let mu = cfg.material.friction_coefficient;
        let mut m = ContactModel::new(cfg, history[0].0, history[0].1);
        for &(pose, twist) in &history {
            for c in [m.evaluate(pose, twist), m.advance(pose, twist)] {
                let w = c.wrench;
                prop_assert!(w.fz >= 0.0, "fz = {}", w.fz);
                prop_assert!(w.fx.abs() <= mu * w.fz * (1.0 + 1e-12) + 1e-300, "{w:?}");
                for x in [w.fx, w.fz, w.my, c.depth, c.length, c.elastic_energy, c.cop_x,
                          c.tangential_displacement, c.static_fz] {
                    prop_assert!(x.is_finite(), "{c:?}");
                }
                prop_assert!(c.elastic_energy >= 0.0);
                prop_assert!(c.length >= 0.0 && c.length <= length * (1.0 + 1e-12));
                prop_assert!(c.static_fz >= 0.0);
                prop_assert_eq!(c.static_fz > 0.0, c.tangential_state as i32 != 0);
            }
            prop_assert!(m.history.work.is_finite() && m.history.dissipated.is_finite());
            prop_assert!(m.residual_depth() >= 0.0);
        }
    }

    /// Through the FMU: between steps the outputs follow the inputs (direct
    /// feedthrough) with the same laws.
    #[test]
    fn fmu_outputs_obey_the_laws(
        preset in 0..5i32,
        law in 0..2i32,
        history in proptest::collection::vec(motion(), 1..8),
    ) {
        let mut fmu = Fmu::new(&Setup::preset(preset).int("normal_law", law));
        let mu = Preset::ALL[preset as usize].friction_coefficient();
        for (pose, twist) in history {
            fmu.pose(pose.x, pose.z, pose.pitch, twist.vx, twist.vz, twist.pitch_rate);
            for stepped in [false, true] {
                if stepped {
                    fmu.step(1e-3);
                }
                let (fx, fz, my) = (fmu.get(fmu.v.fx), fmu.get(fmu.v.fz), fmu.get(fmu.v.my));
                prop_assert!(fz >= 0.0 && fz.is_finite() && my.is_finite());
                prop_assert!(fx.abs() <= mu * fz * (1.0 + 1e-12) + 1e-300);
            }
        }
    }
}
