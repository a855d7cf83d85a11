//! The plantaris driving the foot (fmus/frog/README.md): force `A(t) FV2(V) FL1(L/Lo)`
//! (or a partial model), length and shortening velocity from the foot angle and rate
//! through a constant moment arm, torque on the foot.
//!
//! ```text
//! L/Lo = L_start/Lo - r (theta - theta0)/Lo      V = r dtheta/dt / Lo   (Lo/s, + = shortening)
//! F    = A FV(V) FL(L/Lo)   (model 0)            torque = r F,   power = F r dtheta/dt
//! ```
//!
//! `A` is the A3 activation, a force envelope in N (fmus/muscle/README.md): the muscle's
//! isometric force at the optimal length. The relations are the muscle crate's
//! `Hill::plantaris` (FV2) and `Otten` (FL1).

use muscle::{Hill, Otten};

/// Which factors make up the force: the partial models decompose the effects of
/// force-length and force-velocity (`muscle.model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MuscleModel {
    /// `A FV FL`: the full model.
    Full = 0,
    /// `A`: activation only (a force generator).
    ActivationOnly = 1,
    /// `A FL`: no force-velocity effect.
    ForceLength = 2,
    /// `A FV`: no force-length effect.
    ForceVelocity = 3,
}

impl MuscleModel {
    pub const ALL: [MuscleModel; 4] = [
        MuscleModel::Full,
        MuscleModel::ActivationOnly,
        MuscleModel::ForceLength,
        MuscleModel::ForceVelocity,
    ];

    pub fn from_index(i: i32) -> Option<MuscleModel> {
        Self::ALL.get(usize::try_from(i).ok()?).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            MuscleModel::Full => "A*FV*FL",
            MuscleModel::ActivationOnly => "A",
            MuscleModel::ForceLength => "A*FL",
            MuscleModel::ForceVelocity => "A*FV",
        }
    }

    fn uses(self) -> (bool, bool) {
        match self {
            MuscleModel::Full => (true, true),
            MuscleModel::ActivationOnly => (false, false),
            MuscleModel::ForceLength => (false, true),
            MuscleModel::ForceVelocity => (true, false),
        }
    }
}

/// The muscle and its attachment to the foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plantaris {
    /// Optimal fibre length `Lo` (m). Default 0.02 m.
    pub optimal_length: f64,
    /// Moment arm `r` about the ankle (m). Default 5.25 mm.
    pub moment_arm: f64,
    /// Muscle length at `theta0`, `L_start/Lo` (dimensionless). Default 1.072.
    pub start_length: f64,
    /// Foot angle at which the muscle is at `L_start` (rad). Default 45 deg.
    pub theta0: f64,
    /// FV2 (`Hill::plantaris`: vmax 15 Lo/s, h = 2.61/vmax).
    pub fv: Hill,
    /// FL1 (Otten: b -1.44, s -0.508, a 1.37).
    pub fl: Otten,
    pub model: MuscleModel,
}

impl Default for Plantaris {
    fn default() -> Self {
        Plantaris {
            optimal_length: 0.02,
            moment_arm: 5.25e-3,
            start_length: 1.072,
            theta0: std::f64::consts::FRAC_PI_4,
            fv: Hill::plantaris(),
            fl: Otten::default(),
            model: MuscleModel::Full,
        }
    }
}

/// The muscle at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MuscleState {
    /// `L/Lo` (dimensionless).
    pub length: f64,
    /// Shortening velocity `V` (Lo/s, positive = shortening).
    pub shortening_velocity: f64,
    /// FL1 gain (dimensionless), whether or not the model uses it.
    pub fl: f64,
    /// FV2 gain (dimensionless), whether or not the model uses it.
    pub fv: f64,
    /// Force (N).
    pub force: f64,
    /// Torque on the foot (N m), positive in the propulsive direction.
    pub torque: f64,
    /// Mechanical power (W), positive while shortening.
    pub power: f64,
}

impl Plantaris {
    /// Mass of a muscle of 1060 kg/m^3 x 0.285 cm^2 x `Lo` (kg): 0.6042 g for Lo = 2 cm.
    pub fn default_mass(optimal_length: f64) -> f64 {
        1060.0 * 0.285e-4 * optimal_length
    }

    /// The muscle at activation `activation` (N), foot angle `theta` (rad) and rate
    /// `rate` (rad/s).
    pub fn state(&self, activation: f64, theta: f64, rate: f64) -> MuscleState {
        let (r, lo) = (self.moment_arm, self.optimal_length);
        let length = self.start_length - r * (theta - self.theta0) / lo;
        let v = r * rate / lo;
        let (fl, fv) = (self.fl.gain(length), self.fv.gain(v));
        let (use_fv, use_fl) = self.model.uses();
        let force = activation * if use_fv { fv } else { 1.0 } * if use_fl { fl } else { 1.0 };
        MuscleState {
            length,
            shortening_velocity: v,
            fl,
            fv,
            force,
            torque: r * force,
            power: force * r * rate,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use muscle::CosinePulse;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    #[test]
    fn isometric_at_the_start_gives_a3_times_fl1_of_1_072() {
        let m = Plantaris::default();
        let a3 = CosinePulse::default();
        let peak = a3.value(a3.t_on + a3.duration / 2.0);
        assert!((peak - 5.7).abs() < 1e-12, "A3 peak S Po");
        let s = m.state(peak, 45.0 * DEG, 0.0);
        assert!((s.length - 1.072).abs() < 1e-15);
        assert!((s.fl - 0.904).abs() < 5e-4, "FL1(1.072) = {}", s.fl);
        assert_eq!(s.fv, 1.0);
        assert!((s.force - 5.7 * s.fl).abs() < 1e-12);
        assert!((s.torque - 5.25e-3 * s.force).abs() < 1e-15);
        assert_eq!(s.power, 0.0);
    }

    #[test]
    fn geometry_shortens_the_muscle_as_the_foot_turns_propulsively() {
        let m = Plantaris::default();
        // 1 rad of propulsive rotation shortens by r/Lo = 0.2625 Lo; 20 rad/s is 5.25 Lo/s.
        let s = m.state(1.0, 45.0 * DEG + 1.0, 20.0);
        assert!((s.length - (1.072 - 0.2625)).abs() < 1e-12);
        assert!((s.shortening_velocity - 5.25).abs() < 1e-12);
        // FV2 at 5.25 Lo/s against the source's formula.
        let fv2 = (2.61 - 5.25 * 2.61 / 15.0) / (5.25 + 2.61);
        assert!((s.fv - fv2).abs() < 1e-12);
        assert!(s.power > 0.0);
        // FV2's check values through the muscle: 1 at V = 0, 0 at V = 15 Lo/s.
        assert_eq!(m.state(1.0, 45.0 * DEG, 0.0).fv, 1.0);
        assert_eq!(m.state(1.0, 45.0 * DEG, 15.0 * 0.02 / 5.25e-3).fv, 0.0);
        // FL1 is 1 at L = Lo: theta = theta0 + 0.072 Lo/r.
        let at_lo = m.state(1.0, 45.0 * DEG + 0.072 * 0.02 / 5.25e-3, 0.0);
        assert!((at_lo.length - 1.0).abs() < 1e-12 && (at_lo.fl - 1.0).abs() < 1e-12);
    }

    #[test]
    fn partial_models_drop_the_factors_they_say() {
        let base = Plantaris::default();
        let (a, theta, rate) = (4.0, 1.3, 12.0);
        let full = base.state(a, theta, rate);
        for (model, expected) in [
            (MuscleModel::Full, a * full.fv * full.fl),
            (MuscleModel::ActivationOnly, a),
            (MuscleModel::ForceLength, a * full.fl),
            (MuscleModel::ForceVelocity, a * full.fv),
        ] {
            let s = Plantaris { model, ..base }.state(a, theta, rate);
            assert!((s.force - expected).abs() < 1e-12, "{}", model.name());
            assert_eq!(
                (s.fl, s.fv),
                (full.fl, full.fv),
                "gains are reported for every model"
            );
        }
        assert_eq!(MuscleModel::from_index(2), Some(MuscleModel::ForceLength));
        assert_eq!(MuscleModel::from_index(4), None);
    }

    #[test]
    fn zero_activation_is_zero_force_anywhere() {
        let m = Plantaris::default();
        for model in MuscleModel::ALL {
            let s = Plantaris { model, ..m }.state(0.0, 2.0, -30.0);
            assert_eq!((s.force, s.torque, s.power), (0.0, 0.0, 0.0));
        }
        assert!((Plantaris::default_mass(0.02) - 6.042e-4).abs() < 1e-12);
    }
}
