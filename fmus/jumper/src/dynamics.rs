//! The state derivative of the whole jumper and its integration: fixed-step RK4, or
//! CVODE (BDF, dense direct solver) through the `cvode` crate.
//!
//! State: `q` and `qd` (4 + 4), the three activations, the three muscles'
//! cumulative work, and the cumulative work of the external wrench and of the joint
//! limits (integrated with the rest so that they are as accurate as the motion). The
//! energy balance `T + V - (T + V)(0) = muscle work + contact work + limit work`
//! then holds to the integrator's accuracy.
//! `M(q) qdd = tau - c(q, qd) - G(q)`, `tau = muscles + limits + J_tip^T wrench`,
//! solved with nalgebra's Cholesky factorization (M is symmetric positive definite).

use muscle::StateDependent;
use nalgebra::{SVector, Vector4};

use crate::body::{Body, Coordinates, Wrench};
use crate::limits::{LimitLaw, Range};
use crate::muscles::Extensor;

/// Number of scalar states.
pub const N: usize = 16;

/// The integrated state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Generalized coordinates (m, rad, rad, rad).
    pub q: Coordinates,
    /// Their rates (m/s, rad/s, ...).
    pub qd: Coordinates,
    /// Activations of the hip, knee and ankle extensors (dimensionless).
    pub activation: [f64; 3],
    /// Cumulative mechanical work of each extensor (J).
    pub work: [f64; 3],
    /// Cumulative work done on the jumper by the external wrench at the tip (J):
    /// negative while a substrate absorbs energy, rising as it gives energy back.
    pub contact_work: f64,
    /// Cumulative work of the joint-limit torques (J): minus the energy dissipated
    /// and stored in the limits.
    pub limit_work: f64,
}

impl State {
    fn to_vector(self) -> SVector<f64, N> {
        let mut x = SVector::zeros();
        for i in 0..4 {
            x[i] = self.q[i];
            x[4 + i] = self.qd[i];
        }
        for i in 0..3 {
            x[8 + i] = self.activation[i];
            x[11 + i] = self.work[i];
        }
        x[14] = self.contact_work;
        x[15] = self.limit_work;
        x
    }
    fn from_vector(x: &SVector<f64, N>) -> State {
        State {
            q: Vector4::new(x[0], x[1], x[2], x[3]),
            qd: Vector4::new(x[4], x[5], x[6], x[7]),
            activation: [x[8], x[9], x[10]],
            work: [x[11], x[12], x[13]],
            contact_work: x[14],
            limit_work: x[15],
        }
    }
}

/// Inputs held over a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Excitations of the hip, knee, ankle extensors (clamped to [0, 1]).
    pub u: [f64; 3],
    /// External wrench at the foot tip, world frame.
    pub wrench: Wrench,
}

/// Everything constant during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jumper {
    pub body: Body,
    pub muscles: [Extensor; 3],
    pub activation: StateDependent,
    pub ranges: [Range; 3],
    pub limits: LimitLaw,
    /// Gravitational acceleration along -z (m/s2). Default 9.81.
    pub gravity: f64,
}

impl Default for Jumper {
    fn default() -> Self {
        Jumper {
            body: Body::default(),
            muscles: Extensor::defaults(),
            activation: StateDependent::default(),
            ranges: crate::limits::default_ranges(),
            limits: LimitLaw::default(),
            gravity: 9.81,
        }
    }
}

/// Why the dynamics cannot be evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicsError(pub String);

impl std::fmt::Display for DynamicsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl Jumper {
    /// Muscle forces (N) in a state.
    pub fn muscle_forces(&self, s: &State) -> [f64; 3] {
        [0, 1, 2].map(|i| self.muscles[i].force(s.activation[i], s.qd[i + 1]))
    }

    /// Joint-limit generalized forces (N.m) in a state.
    pub fn limit_torques(&self, s: &State) -> [f64; 3] {
        [0, 1, 2].map(|i| self.limits.torque(&self.ranges[i], s.q[i + 1], s.qd[i + 1]))
    }

    /// Generalized accelerations for applied generalized forces `tau`.
    pub fn accelerations(
        &self,
        q: &Coordinates,
        qd: &Coordinates,
        tau: &Coordinates,
    ) -> Result<Coordinates, DynamicsError> {
        let m = self.body.mass_matrix(q);
        let rhs = tau - self.body.velocity_product(q, qd) - self.body.gravity(q, self.gravity);
        let chol = m.cholesky().ok_or_else(|| {
            DynamicsError(format!(
                "the mass matrix is not positive definite at q = {:?} (check the masses and lengths)",
                q.as_slice()
            ))
        })?;
        Ok(chol.solve(&rhs))
    }

    /// The state derivative.
    pub fn derivative(&self, s: &State, input: &Inputs) -> Result<State, DynamicsError> {
        let f = self.muscle_forces(s);
        let lim = self.limit_torques(s);
        let contact = self.body.tip_generalized_force(&s.q, &input.wrench);
        let mut tau = contact;
        for i in 0..3 {
            tau[i + 1] += self.muscles[i].joint_torque(f[i]) + lim[i];
        }
        let qdd = self.accelerations(&s.q, &s.qd, &tau)?;
        Ok(State {
            q: s.qd,
            qd: qdd,
            activation: [0, 1, 2].map(|i| self.activation.derivative(input.u[i], s.activation[i])),
            work: [0, 1, 2].map(|i| self.muscles[i].power(f[i], s.qd[i + 1])),
            contact_work: contact.dot(&s.qd),
            limit_work: (0..3).map(|i| lim[i] * s.qd[i + 1]).sum(),
        })
    }

    /// One classic RK4 step of length `dt` (s), inputs held; activations are kept
    /// in [0, 1] afterwards (as `muscle::StateDependent::step_rk4` does).
    pub fn rk4_step(&self, s: &State, input: &Inputs, dt: f64) -> Result<State, DynamicsError> {
        let x = s.to_vector();
        let f = |x: &SVector<f64, N>| -> Result<SVector<f64, N>, DynamicsError> {
            Ok(self.derivative(&State::from_vector(x), input)?.to_vector())
        };
        let k1 = f(&x)?;
        let k2 = f(&(x + k1 * (0.5 * dt)))?;
        let k3 = f(&(x + k2 * (0.5 * dt)))?;
        let k4 = f(&(x + k3 * dt))?;
        let mut next = State::from_vector(&(x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)));
        for a in &mut next.activation {
            *a = a.clamp(0.0, 1.0);
        }
        Ok(next)
    }

    /// Advances by `h` (s) with internal steps of `internal_step` (s): as many whole
    /// internal steps as fit, then one shorter step for the remainder. A remainder
    /// below 1e-9 internal steps (rounding: `h` = 1e-3 arrives as
    /// 0.0010000000000000002) is folded into the last whole step instead.
    pub fn advance(
        &self,
        s: &State,
        input: &Inputs,
        h: f64,
        internal_step: f64,
    ) -> Result<State, DynamicsError> {
        let mut state = *s;
        for dt in internal_steps(h, internal_step) {
            state = self.rk4_step(&state, input, dt)?;
        }
        Ok(state)
    }

    /// Advances by `h` (s) with CVODE, inputs held: the integrator is re-initialised
    /// at `s` and stops at exactly `h` (time is measured from the step's start: the
    /// system is autonomous over a step). Activations are kept in [0, 1] afterwards.
    pub fn advance_cvode(
        &self,
        s: &State,
        input: &Inputs,
        h: f64,
        integrator: &mut cvode::Cvode,
    ) -> Result<(State, cvode::Stats), DynamicsError> {
        let mut y = s.to_vector();
        let stats = integrator
            .try_integrate(0.0, y.as_mut_slice(), h, &mut |_, x, dx| {
                let state = State::from_vector(&SVector::from_column_slice(x));
                let d = self.derivative(&state, input).map_err(|e| e.0)?;
                dx.copy_from_slice(d.to_vector().as_slice());
                Ok(())
            })
            .map_err(|e| DynamicsError(format!("CVODE: {e}")))?;
        let mut next = State::from_vector(&y);
        for a in &mut next.activation {
            *a = a.clamp(0.0, 1.0);
        }
        Ok((next, stats))
    }

    /// Total mechanical energy of the rigid bodies (J), potential zero at z = 0.
    pub fn mechanical_energy(&self, s: &State) -> f64 {
        self.body.kinetic_energy(&s.q, &s.qd) + self.body.potential_energy(&s.q, self.gravity)
    }
}

/// The internal step lengths that make up a communication step `h`.
pub fn internal_steps(h: f64, internal_step: f64) -> impl Iterator<Item = f64> {
    let ratio = h / internal_step;
    let mut whole = (ratio + 1e-9).floor() as u64;
    let mut remainder = h - whole as f64 * internal_step;
    let tiny = 1e-9 * internal_step;
    let mut last = None;
    if whole == 0 {
        last = Some(h);
    } else if remainder.abs() <= tiny {
        whole -= 1;
        last = Some(internal_step + remainder);
        remainder = 0.0;
    }
    let extra = if whole > 0 && remainder > tiny {
        Some(remainder)
    } else {
        None
    };
    (0..whole)
        .map(move |_| internal_step)
        .chain(last.filter(|&x| x > 0.0))
        .chain(extra)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn internal_steps_cover_the_communication_step() {
        for (h, dt, n) in [
            (1e-3, 1e-5, 100),
            (0.0010000000000000002, 1e-5, 100),
            (1.05e-4, 1e-5, 11),
            (3e-6, 1e-5, 1),
            (1e-5, 1e-5, 1),
        ] {
            let steps: Vec<f64> = internal_steps(h, dt).collect();
            assert_eq!(steps.len(), n, "{h} {dt}: {steps:?}");
            assert!((steps.iter().sum::<f64>() - h).abs() < 1e-15, "{h}");
            assert!(steps.iter().all(|&s| s > 0.0 && s <= dt * (1.0 + 1e-9)));
        }
        assert_eq!(internal_steps(0.0, 1e-5).count(), 0);
    }
}
