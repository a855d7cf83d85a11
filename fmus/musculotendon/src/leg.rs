//! The physics of the lower-leg model, free of FMI: musculotendon kinematics from
//! joint angles by constant moment arms, and each muscle's force from its
//! activation and kinematics (fmus/musculotendon/README.md).

use muscle::{
    Bilinear, EquilibriumError, FibreState, MuscleForce, MusculotendonUnit, PassiveElastic, Tendon,
    TendonCurve,
};

/// Joint kinematics as the wearable sensors give them.
///
/// Ankle angle: dorsiflexion positive, 0 with the foot perpendicular to the shank.
/// Knee angle: flexion positive, 0 at full extension. Rates in rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematics {
    pub ankle_angle: f64,
    pub ankle_velocity: f64,
    pub knee_angle: f64,
    pub knee_velocity: f64,
}

/// The three muscles, in the order of every per-muscle array.
pub const MUSCLES: [&str; 3] = [
    "tibialis_anterior",
    "gastrocnemius_lateralis",
    "gastrocnemius_medialis",
];

/// Geometry and architecture of one muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleParameters {
    /// Maximum isometric force `F0` (N).
    pub max_isometric_force: f64,
    /// Optimal fibre length `l0` (m).
    pub optimal_fibre_length: f64,
    /// Tendon slack length (m).
    pub tendon_slack_length: f64,
    /// Pennation angle at optimal fibre length (rad).
    pub pennation_angle: f64,
    /// Maximum shortening velocity (l0/s).
    pub max_contraction_velocity: f64,
    /// Ankle moment arm `r_a` (m): `dL_MT/d(ankle angle) = -r_a`; positive for a dorsiflexor.
    pub ankle_moment_arm: f64,
    /// Knee moment arm `r_k` (m): `dL_MT/d(knee angle) = -r_k`; positive for a knee flexor.
    pub knee_moment_arm: f64,
    /// Musculotendon length with both joint angles at 0 (m).
    pub reference_length: f64,
    /// Passive element's shape factor `kPE` (default 4).
    pub passive_shape_factor: f64,
    /// Passive element's strain at which it pulls F0, `e0` (default 0.6).
    pub passive_strain_at_f0: f64,
    /// Tendon strain at F0 (elastic tendon; default 0.033).
    pub tendon_strain_at_f0: f64,
}

impl MuscleParameters {
    /// Delp et al. (1990) architecture, as in OpenSim's gait2392 model; moment arms
    /// are constant approximations near the neutral posture; reference lengths put
    /// the fibre at its optimal length in that posture (rigid tendon).
    pub fn defaults() -> [MuscleParameters; 3] {
        let m = |f0: f64, l0: f64, lts: f64, alpha: f64, ra: f64, rk: f64| MuscleParameters {
            max_isometric_force: f0,
            optimal_fibre_length: l0,
            tendon_slack_length: lts,
            pennation_angle: alpha,
            max_contraction_velocity: 10.0,
            ankle_moment_arm: ra,
            knee_moment_arm: rk,
            reference_length: lts + l0 * alpha.cos(),
            passive_shape_factor: PassiveElastic::default().k_pe,
            passive_strain_at_f0: PassiveElastic::default().strain_at_f0,
            tendon_strain_at_f0: TendonCurve::default().strain_at_f0,
        };
        [
            m(905.0, 0.098, 0.223, 5f64.to_radians(), 0.040, 0.0),
            m(488.0, 0.064, 0.380, 8f64.to_radians(), -0.050, 0.020),
            m(1113.0, 0.060, 0.390, 17f64.to_radians(), -0.050, 0.020),
        ]
    }

    /// Musculotendon length (m) and lengthening velocity (m/s) in a posture.
    pub fn musculotendon(&self, k: &Kinematics) -> (f64, f64) {
        let length = self.reference_length
            - self.ankle_moment_arm * k.ankle_angle
            - self.knee_moment_arm * k.knee_angle;
        let velocity =
            -self.ankle_moment_arm * k.ankle_velocity - self.knee_moment_arm * k.knee_velocity;
        (length, velocity)
    }

    /// The Hill-type unit (Thelen 2003 force-velocity, quadratic active
    /// force-length, exponential passive element, constant-thickness pennation).
    pub fn unit(&self, elastic_tendon: bool) -> MusculotendonUnit {
        MusculotendonUnit {
            v_max: self.max_contraction_velocity,
            tendon: if elastic_tendon {
                Tendon::Elastic(TendonCurve::default())
            } else {
                Tendon::Rigid
            },
            ..MusculotendonUnit::new(
                self.max_isometric_force,
                self.optimal_fibre_length,
                self.tendon_slack_length,
                self.pennation_angle,
            )
        }
    }
}

/// One muscle's state and what was computed from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleOutput {
    pub activation: f64,
    pub musculotendon_length: f64,
    pub musculotendon_velocity: f64,
    pub fibre: FibreState,
    pub force: MuscleForce,
}

/// Joint moments (N.m) of tendon forces: `M = sum F r` with the signed moment arms.
pub fn joint_moments(params: &[MuscleParameters; 3], forces: &[f64; 3]) -> (f64, f64) {
    let mut ankle = 0.0;
    let mut knee = 0.0;
    for (p, f) in params.iter().zip(forces) {
        ankle += f * p.ankle_moment_arm;
        knee += f * p.knee_moment_arm;
    }
    (ankle, knee)
}

/// Activation after `dt` at excitation `u` (clamped to [0, 1], held), exactly.
pub fn activation_after(dynamics: &Bilinear, u: f64, a0: f64, dt: f64) -> f64 {
    dynamics.exact(u.clamp(0.0, 1.0), a0, dt).clamp(0.0, 1.0)
}

/// One muscle in a posture, its fibre state found by `fibre` from the unit and the
/// musculotendon length and velocity.
fn evaluate<E>(
    p: &MuscleParameters,
    elastic_tendon: bool,
    activation: f64,
    k: &Kinematics,
    fibre: impl FnOnce(&MusculotendonUnit, f64, f64) -> Result<FibreState, E>,
) -> Result<MuscleOutput, E> {
    let unit = p.unit(elastic_tendon);
    let (l_mt, v_mt) = p.musculotendon(k);
    let fibre = fibre(&unit, l_mt, v_mt)?;
    Ok(MuscleOutput {
        activation,
        musculotendon_length: l_mt,
        musculotendon_velocity: v_mt,
        fibre,
        force: unit.force(activation, &fibre),
    })
}

/// Rigid tendon: the muscle's state follows the kinematics algebraically.
pub fn rigid(p: &MuscleParameters, activation: f64, k: &Kinematics) -> MuscleOutput {
    let out = evaluate(p, false, activation, k, |unit, l_mt, v_mt| {
        Ok::<_, std::convert::Infallible>(unit.rigid_tendon_state(l_mt, v_mt))
    });
    match out {
        Ok(o) => o,
        Err(never) => match never {},
    }
}

/// A unit no longer than its tendon's slack length carries no force (`fmus/muscle/README.md`:
/// a slack tendon pulls nothing): the fibre is taken as fully shortened,
/// as the rigid-tendon geometry does.
fn slack(unit: &MusculotendonUnit, l_mt: f64, v_mt: f64) -> FibreState {
    unit.rigid_tendon_state(l_mt, v_mt)
}

/// Elastic tendon at rest (fibre velocity zero): the initial state.
pub fn elastic_initial(
    p: &MuscleParameters,
    activation: f64,
    k: &Kinematics,
) -> Result<MuscleOutput, EquilibriumError> {
    evaluate(p, true, activation, k, |unit, l_mt, v_mt| {
        if l_mt <= unit.tendon_slack {
            return Ok(slack(unit, l_mt, v_mt));
        }
        unit.static_equilibrium(l_mt, activation)
    })
}

/// Elastic tendon: one implicit-Euler step of `dt` of the fibre from `previous`.
pub fn elastic_step(
    p: &MuscleParameters,
    activation: f64,
    k: &Kinematics,
    previous: &FibreState,
    dt: f64,
) -> Result<MuscleOutput, EquilibriumError> {
    evaluate(p, true, activation, k, |unit, l_mt, v_mt| {
        if l_mt <= unit.tendon_slack {
            return Ok(slack(unit, l_mt, v_mt));
        }
        unit.elastic_tendon_state(l_mt, activation, previous, dt)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neutral_posture_puts_fibres_at_optimal_length() {
        for p in MuscleParameters::defaults() {
            let out = rigid(&p, 1.0, &Kinematics::default());
            assert!((out.fibre.length - p.optimal_fibre_length).abs() < 1e-12);
            let expected = p.max_isometric_force * p.pennation_angle.cos();
            assert!((out.force.tendon_force - expected).abs() < 1e-9 * expected);
        }
    }

    #[test]
    fn moment_arms_follow_virtual_work() {
        // M = -F dL/dq: a small rotation changes the length by -r dq.
        let p = MuscleParameters::defaults();
        let k0 = Kinematics::default();
        let dq = 1e-6;
        let k1 = Kinematics {
            ankle_angle: dq,
            ..k0
        };
        for m in &p {
            let d = (m.musculotendon(&k1).0 - m.musculotendon(&k0).0) / dq;
            assert!((d + m.ankle_moment_arm).abs() < 1e-9);
        }
        let (ankle, knee) = joint_moments(&p, &[100.0, 0.0, 0.0]);
        assert!(ankle > 0.0 && knee == 0.0, "tibialis anterior dorsiflexes");
        let (ankle, knee) = joint_moments(&p, &[0.0, 100.0, 100.0]);
        assert!(
            ankle < 0.0 && knee > 0.0,
            "gastrocnemii plantarflex and flex the knee"
        );
    }

    #[test]
    fn elastic_tendon_rests_in_force_balance() {
        let p = MuscleParameters::defaults()[2];
        let k = Kinematics {
            ankle_angle: 0.1,
            ..Kinematics::default()
        };
        let out = elastic_initial(&p, 0.5, &k).unwrap();
        let strain = (out.fibre.tendon_length - p.tendon_slack_length) / p.tendon_slack_length;
        let tendon = p.max_isometric_force * TendonCurve::default().force(strain);
        assert!(
            (tendon - out.force.tendon_force).abs() < 1e-6,
            "{tendon} vs {}",
            out.force.tendon_force
        );
    }
}
