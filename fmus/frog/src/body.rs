//! The virtual frog body (fmus/frog/README.md): a mass with added mass, pushed by the
//! feet's thrust and held back by quadratic drag.
//!
//! ```text
//! m (1 + Ca) dVb/dt = thrust - K Vb |Vb|,   K = rho Cd A_frontal / 2,   thrust = n_feet sin(theta) F_normal
//! ```
//!
//! The distance, the work of the thrust on the centre of mass and the energy the
//! drag dissipates ride along with the velocity in the RK4 state.

/// The body's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Mass `m` (kg). Default 0.030 kg.
    pub mass: f64,
    /// Added-mass coefficient `Ca` (dimensionless). Default 0.2.
    pub added_mass_coefficient: f64,
    /// Drag coefficient `Cd` (dimensionless). Default 0.14.
    pub drag_coefficient: f64,
    /// Frontal area (m^2). Default 4 cm^2.
    pub frontal_area: f64,
    /// Water density `rho` (kg/m^3). Default 1000.
    pub density: f64,
    /// Number of feet pushing (two, each driven by its own plantaris as modelled).
    pub feet: f64,
}

impl Default for Body {
    fn default() -> Self {
        Body {
            mass: 0.030,
            added_mass_coefficient: 0.2,
            drag_coefficient: 0.14,
            frontal_area: 4e-4,
            density: 1000.0,
            feet: 2.0,
        }
    }
}

/// The integrated state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Forward velocity `Vb` (m/s).
    pub velocity: f64,
    /// Distance travelled (m).
    pub distance: f64,
    /// Work of the thrust on the centre of mass, `integral thrust Vb dt` (J).
    pub com_work: f64,
    /// Energy dissipated by the drag, `integral K |Vb|^3 dt` (J).
    pub drag_work: f64,
}

impl State {
    fn to_array(self) -> [f64; 4] {
        [self.velocity, self.distance, self.com_work, self.drag_work]
    }

    fn from_array(a: [f64; 4]) -> State {
        let [velocity, distance, com_work, drag_work] = a;
        State {
            velocity,
            distance,
            com_work,
            drag_work,
        }
    }
}

impl Body {
    /// `K = rho Cd A/2` (kg/m).
    pub fn drag_constant(&self) -> f64 {
        0.5 * self.density * self.drag_coefficient * self.frontal_area
    }

    /// `m (1 + Ca)` (kg).
    pub fn virtual_mass(&self) -> f64 {
        self.mass * (1.0 + self.added_mass_coefficient)
    }

    /// Thrust of the feet (N) from one foot's normal force (N) at angle `theta` (rad).
    pub fn thrust(&self, theta: f64, normal_force: f64) -> f64 {
        self.feet * theta.sin() * normal_force
    }

    /// Kinetic energy of the body with its added mass (J).
    pub fn kinetic_energy(&self, velocity: f64) -> f64 {
        0.5 * self.virtual_mass() * velocity * velocity
    }

    fn derivative(&self, x: &State, thrust: f64) -> State {
        let v = x.velocity;
        let k = self.drag_constant();
        State {
            velocity: (thrust - k * v * v.abs()) / self.virtual_mass(),
            distance: v,
            com_work: thrust * v,
            drag_work: k * v * v * v.abs(),
        }
    }

    /// The right-hand side as the integrator takes it.
    fn rhs(&self, y: &[f64; 4], thrust: f64) -> [f64; 4] {
        self.derivative(&State::from_array(*y), thrust).to_array()
    }

    /// One classic RK4 step of `h` (s) with `thrust` (N) held.
    pub fn rk4(&self, x: &State, thrust: f64, h: f64) -> State {
        State::from_array(ode::rk4(&x.to_array(), h, |y| self.rhs(y, thrust)))
    }

    /// Advances `step` (s) in equal RK4 steps no longer than `internal_step`.
    pub fn advance(&self, x: &State, thrust: f64, step: f64, internal_step: f64) -> State {
        State::from_array(ode::rk4_over(&x.to_array(), step, internal_step, |y| {
            self.rhs(y, thrust)
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_thrust_approaches_the_terminal_velocity_in_closed_form() {
        // m' dv/dt = T - K v^2 from rest: v = vt tanh(t T/(m' vt)), vt = sqrt(T/K).
        let b = Body::default();
        let t_thrust = 0.05;
        let vt = (t_thrust / b.drag_constant()).sqrt();
        let mut x = State::default();
        for _ in 0..1000 {
            x = b.advance(&x, t_thrust, 1e-3, 1e-4);
        }
        let exact = vt * (1.0 * t_thrust / (b.virtual_mass() * vt)).tanh();
        assert!(
            (x.velocity - exact).abs() < 1e-10,
            "{} vs {exact}",
            x.velocity
        );
        // Distance: (m'/K) ln cosh(t T/(m' vt)).
        let d =
            b.virtual_mass() / b.drag_constant() * (t_thrust / (b.virtual_mass() * vt)).cosh().ln();
        assert!((x.distance - d).abs() < 1e-10);
        // Energy: thrust work = kinetic energy + drag dissipation.
        assert!((x.com_work - b.kinetic_energy(x.velocity) - x.drag_work).abs() < 1e-12);
        assert!((x.com_work - t_thrust * x.distance).abs() < 1e-12);
    }

    #[test]
    fn drag_decelerates_a_coasting_body_as_1_over_t() {
        // m' dv/dt = -K v^2: v = v0/(1 + K v0 t/m').
        let b = Body::default();
        let v0 = 0.3;
        let mut x = State {
            velocity: v0,
            ..State::default()
        };
        x = b.advance(&x, 0.0, 0.5, 1e-4);
        let exact = v0 / (1.0 + b.drag_constant() * v0 * 0.5 / b.virtual_mass());
        assert!((x.velocity - exact).abs() < 1e-12);
        assert!((b.kinetic_energy(v0) - b.kinetic_energy(x.velocity) - x.drag_work).abs() < 1e-12);
        assert_eq!(b.thrust(std::f64::consts::FRAC_PI_2, 0.1), 0.2);
    }
}
