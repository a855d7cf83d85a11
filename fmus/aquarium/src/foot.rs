//! The foot's rotation about the ankle: plate inertia plus added inertia, driven by
//! the torque from the muscle (or motor), loaded by the quasi-steady hydrodynamic
//! moment and a rotary viscous damping (the rig's foot servo: friction, torque
//! calibration), and stopped at a maximum angle (fmus/aquarium/README.md).
//!
//! ```text
//! (I_plate + I_added) dw/dt = torque - M_qs(theta, w, Vb) - b w + torque_stop(theta, w)
//! ```
//!
//! The added mass acts on the rotation only (its reaction `rho pi c^2/4 r dw/dt` per
//! length); the terms from the body's own acceleration and from the oncoming flow's
//! change of direction (`d(Vb sin theta)/dt`) are left out: the aquarium sees the
//! body velocity as an input held over the step, not its derivative.
//!
//! The stop is one-sided: beyond `max_angle` a spring with a parallel damper pushes
//! back (never pulls). Four work integrals ride along with the state, so the energy
//! balance `W_torque + W_stop = dKE + W_water + W_damping` holds to the integrator's
//! accuracy.

use crate::blade::BladeElements;

/// The rotation stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// Largest foot angle (rad) before the stop pushes back. Default pi (180 deg).
    pub max_angle: f64,
    /// Stiffness (N m/rad). Default 1 N m/rad (0.1 deg of overtravel under the
    /// largest muscle torque, 0.03 N m).
    pub stiffness: f64,
    /// Damping time (s): damping = stiffness x damping_time. Default 20 ms, about
    /// four times critical for the natural foot (2 sqrt(I/k) = 4.5 ms): the foot
    /// settles on the stop instead of bouncing off it, as on a padded rig stop.
    pub damping_time: f64,
}

impl Default for Stop {
    fn default() -> Self {
        Stop {
            max_angle: std::f64::consts::PI,
            stiffness: 1.0,
            damping_time: 0.02,
        }
    }
}

impl Stop {
    /// Torque of the stop on the foot (N m), negative (towards smaller angles) or 0.
    pub fn torque(&self, theta: f64, rate: f64) -> f64 {
        let overtravel = theta - self.max_angle;
        if overtravel <= 0.0 {
            return 0.0;
        }
        (-self.stiffness * (overtravel + self.damping_time * rate)).min(0.0)
    }
}

/// The integrated state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Foot angle (rad); the propulsive rotation increases it.
    pub theta: f64,
    /// dtheta/dt (rad/s).
    pub rate: f64,
    /// Work of the driving torque on the foot (J).
    pub torque_work: f64,
    /// Work the foot did on the water through the quasi-steady moment (J).
    pub water_work: f64,
    /// Work of the stop on the foot (J, not positive once the stop releases).
    pub stop_work: f64,
    /// Work dissipated by the rotary damping, `integral b w^2 dt` (J, never negative).
    pub damping_work: f64,
}

impl State {
    fn to_array(self) -> [f64; 6] {
        [
            self.theta,
            self.rate,
            self.torque_work,
            self.water_work,
            self.stop_work,
            self.damping_work,
        ]
    }

    fn from_array(a: [f64; 6]) -> State {
        let [
            theta,
            rate,
            torque_work,
            water_work,
            stop_work,
            damping_work,
        ] = a;
        State {
            theta,
            rate,
            torque_work,
            water_work,
            stop_work,
            damping_work,
        }
    }
}

/// What the foot is driven with, held over a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drive {
    /// Torque on the foot about the ankle (N m), positive in the propulsive direction.
    pub torque: f64,
    /// Body (sled) velocity (m/s), positive forward.
    pub body_velocity: f64,
}

/// The loads at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Loads {
    /// Angular acceleration (rad/s^2).
    pub acceleration: f64,
    /// Total normal force of the water on the foot (N), quasi-steady + added mass,
    /// positive against the propulsive rotation (forward for 0 < theta < pi).
    pub normal_force: f64,
    /// Total hydrodynamic moment about the ankle (N m), same sign convention.
    pub moment: f64,
    /// Its quasi-steady part (N m).
    pub quasi_steady_moment: f64,
    /// The normal force's quasi-steady part (N): thrust (times sin theta) while
    /// positive, i.e. while `integral c r u_n |u_n| dr > 0`.
    pub quasi_steady_force: f64,
    /// Torque of the stop (N m).
    pub stop_torque: f64,
    /// Torque of the rotary damping on the foot, `-b w` (N m).
    pub damping_torque: f64,
}

/// The foot in the water.
#[derive(Debug, Clone, PartialEq)]
pub struct Foot {
    pub blades: BladeElements,
    /// Moment of inertia of the plate about the ankle (kg m^2). Default 1e-6.
    pub plate_inertia: f64,
    /// Rotary viscous damping `b` of the foot about the ankle (N m s/rad): the torque
    /// `-b w` of the rig's foot servo (its friction, or a torque calibration that
    /// reads high). Default 0 (none).
    pub damping: f64,
    pub stop: Stop,
}

impl Foot {
    /// Plate plus added inertia (kg m^2).
    pub fn inertia(&self) -> f64 {
        self.plate_inertia + self.blades.added.inertia
    }

    /// Kinetic energy of the foot and its added mass (J).
    pub fn kinetic_energy(&self, rate: f64) -> f64 {
        0.5 * self.inertia() * rate * rate
    }

    pub fn loads(&self, x: &State, drive: &Drive) -> Loads {
        let qs = self
            .blades
            .quasi_steady(x.theta, x.rate, drive.body_velocity);
        let stop_torque = self.stop.torque(x.theta, x.rate);
        let damping_torque = -self.damping * x.rate;
        let acceleration =
            (drive.torque - qs.moment + damping_torque + stop_torque) / self.inertia();
        let added = self.blades.added;
        Loads {
            acceleration,
            normal_force: qs.force + added.first_moment * acceleration,
            moment: qs.moment + added.inertia * acceleration,
            quasi_steady_moment: qs.moment,
            quasi_steady_force: qs.force,
            stop_torque,
            damping_torque,
        }
    }

    fn derivative(&self, x: &State, drive: &Drive) -> State {
        let l = self.loads(x, drive);
        State {
            theta: x.rate,
            rate: l.acceleration,
            torque_work: drive.torque * x.rate,
            water_work: l.quasi_steady_moment * x.rate,
            stop_work: l.stop_torque * x.rate,
            damping_work: -l.damping_torque * x.rate,
        }
    }

    /// The right-hand side as the integrator takes it.
    fn rhs(&self, y: &[f64; 6], drive: &Drive) -> [f64; 6] {
        self.derivative(&State::from_array(*y), drive).to_array()
    }

    /// One classic RK4 step of `h` (s) with the drive held.
    pub fn rk4(&self, x: &State, drive: &Drive, h: f64) -> State {
        State::from_array(ode::rk4(&x.to_array(), h, |y| self.rhs(y, drive)))
    }

    /// Advances `step` (s) in equal RK4 steps no longer than `internal_step`.
    pub fn advance(&self, x: &State, drive: &Drive, step: f64, internal_step: f64) -> State {
        State::from_array(ode::rk4_over(&x.to_array(), step, internal_step, |y| {
            self.rhs(y, drive)
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blade::Water;
    use crate::planform::Preset;

    fn natural() -> Foot {
        Foot {
            blades: BladeElements::new(Preset::Natural.planform(), Water::default()),
            plate_inertia: 1e-6,
            damping: 0.0,
            stop: Stop::default(),
        }
    }

    #[test]
    fn the_stop_pushes_back_and_never_pulls() {
        let s = Stop::default();
        assert_eq!(s.torque(3.0, 50.0), 0.0);
        assert!((s.torque(s.max_angle + 0.01, 0.0) + 0.01).abs() < 1e-15);
        assert!(s.torque(s.max_angle + 0.01, 10.0) < -0.04);
        assert_eq!(s.torque(s.max_angle + 0.01, -10.0), 0.0);
    }

    #[test]
    fn the_damping_is_a_torque_against_the_rate_and_its_power_is_dissipated() {
        // Out of the water (density 0: no hydrodynamic moment, no added inertia), the
        // stop out of reach: I dw/dt = torque - b w, and the damping's work grows at
        // b w^2, the power the torque puts in beyond dKE/dt.
        let f = Foot {
            blades: BladeElements::new(
                Preset::Natural.planform(),
                Water {
                    density: 0.0,
                    normal_coefficient: 1.2,
                },
            ),
            plate_inertia: 1e-6,
            damping: 3e-4,
            stop: Stop {
                max_angle: 1e6,
                ..Stop::default()
            },
        };
        assert_eq!(f.inertia(), 1e-6);
        let x = State {
            theta: 1.0,
            rate: 20.0,
            ..State::default()
        };
        let d = Drive {
            torque: 0.01,
            body_velocity: 0.3,
        };
        let l = f.loads(&x, &d);
        assert_eq!(l.quasi_steady_moment, 0.0);
        assert!((l.damping_torque + 3e-4 * 20.0).abs() < 1e-18);
        // (0.01 - 0.006) / 1e-6
        assert!((l.acceleration - 4000.0).abs() < 1e-9);
        let dx = f.derivative(&x, &d);
        assert!((dx.damping_work - 3e-4 * 400.0).abs() < 1e-15);
        let dke = f.inertia() * x.rate * dx.rate;
        assert!((dx.torque_work - dke - dx.damping_work).abs() < 1e-15);
    }

    #[test]
    fn rk4_is_fourth_order() {
        let f = natural();
        let x0 = State {
            theta: 0.8,
            rate: 5.0,
            ..State::default()
        };
        let d = Drive {
            torque: 0.02,
            body_velocity: 0.0,
        };
        let reference = f.advance(&x0, &d, 0.02, 1e-6);
        let errs: Vec<f64> = [1e-3, 5e-4, 2.5e-4]
            .iter()
            .map(|&h| (f.advance(&x0, &d, 0.02, h).theta - reference.theta).abs())
            .collect();
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!((3.6..4.4).contains(&order), "{errs:?}");
        }
    }
}
