//! The state derivative of the whole jumper and its integration: fixed-step RK4, or
//! CVODE (BDF, dense direct solver) through the `cvode` crate.
//!
//! State: `q` and `qd` (4 + 4), the three activations, the three muscles'
//! cumulative work, and the cumulative work of the external wrench and of the joint
//! limits (integrated with the rest so that they are as accurate as the motion). The
//! energy balance `T + V - (T + V)(0) = muscle work + contact work + limit work`
//! then holds to the integrator's accuracy.
//! `M(q) qdd = tau - c(q, qd) - G(q)`, `tau = muscles + limits + J_tip^T wrench`,
//! with `M`, `c`, `G` and the tip force from one evaluation of the chain
//! ([`crate::body::Chain`]), solved by an unrolled `L D L^T` factorization (M is
//! symmetric positive definite).

use muscle::StateDependent;
use nalgebra::{Matrix4, SVector, Vector4};

use crate::body::{Body, Chain, Coordinates, Trig, Wrench};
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
        let chain = self.body.chain();
        let t = Trig::new(q);
        let rhs = tau - chain.velocity_product(&t, qd) - chain.gravity(&t, self.gravity);
        solve(&chain.mass_matrix(&t), &rhs, q)
    }

    /// The state derivative.
    pub fn derivative(&self, s: &State, input: &Inputs) -> Result<State, DynamicsError> {
        self.derivative_with(&self.body.chain(), s, input)
    }

    /// [`Jumper::derivative`] with the body's constants computed beforehand.
    #[inline]
    fn derivative_with(
        &self,
        chain: &Chain,
        s: &State,
        input: &Inputs,
    ) -> Result<State, DynamicsError> {
        let f = self.muscle_forces(s);
        let lim = self.limit_torques(s);
        let e = chain.equations(&s.q, &s.qd, self.gravity, &input.wrench);
        let contact = e.tip_force;
        let mut tau = contact;
        for i in 0..3 {
            tau[i + 1] += self.muscles[i].joint_torque(f[i]) + lim[i];
        }
        let rhs = tau - e.velocity_product - e.gravity;
        let qdd = solve(&e.mass_matrix, &rhs, &s.q)?;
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
        self.rk4_step_with(&self.body.chain(), s, input, dt)
    }

    fn rk4_step_with(
        &self,
        chain: &Chain,
        s: &State,
        input: &Inputs,
        dt: f64,
    ) -> Result<State, DynamicsError> {
        let x: [f64; N] = s.to_vector().into();
        let next = ode::try_rk4(&x, dt, |y| {
            let state = State::from_vector(&SVector::from(*y));
            Ok::<[f64; N], DynamicsError>(
                self.derivative_with(chain, &state, input)?
                    .to_vector()
                    .into(),
            )
        })?;
        let mut next = State::from_vector(&SVector::from(next));
        for a in &mut next.activation {
            *a = a.clamp(0.0, 1.0);
        }
        Ok(next)
    }

    /// Advances by `h` (s) in equal RK4 steps of at most `internal_step` (s).
    pub fn advance(
        &self,
        s: &State,
        input: &Inputs,
        h: f64,
        internal_step: f64,
    ) -> Result<State, DynamicsError> {
        let chain = self.body.chain();
        let n = ode::substeps(h, internal_step);
        let dt = h / n as f64;
        let mut state = *s;
        for _ in 0..n {
            state = self.rk4_step_with(&chain, &state, input, dt)?;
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
        let chain = self.body.chain();
        let mut y = s.to_vector();
        let stats = integrator
            .try_integrate(0.0, y.as_mut_slice(), h, &mut |_, x, dx| {
                let state = State::from_vector(&SVector::from_column_slice(x));
                let d = self
                    .derivative_with(&chain, &state, input)
                    .map_err(|e| e.0)?;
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

/// Solves `M x = b` for the symmetric positive definite mass matrix `M` at `q`, by
/// an `L D L^T` factorization (unit lower `L`, diagonal `D`; no square roots),
/// unrolled by the compiler for the fixed size. A pivot that is not positive (or
/// NaN) means `M` is not positive definite: an error, as nalgebra's Cholesky
/// factorization reported it before.
#[inline]
fn solve(m: &Matrix4<f64>, b: &Coordinates, q: &Coordinates) -> Result<Coordinates, DynamicsError> {
    // l[i][k] (k < i) the multipliers; u[i][k] = l[i][k] d[k] (before scaling).
    let mut l = [[0.0f64; 4]; 4];
    let mut u = [[0.0f64; 4]; 4];
    let mut inv_d = [0.0f64; 4];
    for j in 0..4 {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[j][k] * u[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return Err(not_positive_definite(q));
        }
        inv_d[j] = 1.0 / d;
        for i in j + 1..4 {
            let mut x = m[(i, j)];
            for k in 0..j {
                x -= l[i][k] * u[j][k];
            }
            u[i][j] = x;
            l[i][j] = x * inv_d[j];
        }
    }
    let mut y = [0.0f64; 4];
    for i in 0..4 {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i][k] * y[k];
        }
        y[i] = v;
    }
    let mut x = [0.0f64; 4];
    for i in (0..4).rev() {
        let mut v = y[i] * inv_d[i];
        for k in i + 1..4 {
            v -= l[k][i] * x[k];
        }
        x[i] = v;
    }
    Ok(Vector4::from(x))
}

#[cold]
fn not_positive_definite(q: &Coordinates) -> DynamicsError {
    DynamicsError(format!(
        "the mass matrix is not positive definite at q = {:?} (check the masses and lengths)",
        q.as_slice()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::reference;
    use proptest::prelude::*;

    /// The derivative as it was computed before the fused evaluation: every term
    /// from [`reference`] (centre Jacobians, trigonometric functions recomputed per
    /// term, `S^T (.) S` by matrix products), solved with nalgebra's Cholesky
    /// factorization.
    fn reference_derivative(j: &Jumper, s: &State, input: &Inputs) -> State {
        let f = j.muscle_forces(s);
        let lim = j.limit_torques(s);
        let contact = reference::tip_generalized_force(&j.body, &s.q, &input.wrench);
        let mut tau = contact;
        for i in 0..3 {
            tau[i + 1] += j.muscles[i].joint_torque(f[i]) + lim[i];
        }
        let m = reference::mass_matrix(&j.body, &s.q);
        let rhs = tau
            - reference::velocity_product(&j.body, &s.q, &s.qd)
            - reference::gravity(&j.body, &s.q, j.gravity);
        let qdd = m.cholesky().expect("positive definite").solve(&rhs);
        State {
            q: s.qd,
            qd: qdd,
            activation: [0, 1, 2].map(|i| j.activation.derivative(input.u[i], s.activation[i])),
            work: [0, 1, 2].map(|i| j.muscles[i].power(f[i], s.qd[i + 1])),
            contact_work: contact.dot(&s.qd),
            limit_work: (0..3).map(|i| lim[i] * s.qd[i + 1]).sum(),
        }
    }

    fn state() -> impl Strategy<Value = (State, Inputs)> {
        (
            (-0.5..0.5f64, -1.0..2.0f64, -1.0..3.0f64, -1.0..3.0f64),
            (-3.0..3.0f64, -30.0..30.0f64, -30.0..30.0f64, -30.0..30.0f64),
            proptest::array::uniform3(0.0..1.0f64),
            proptest::array::uniform3(0.0..1.0f64),
            (-50.0..50.0f64, -50.0..50.0f64, -2.0..2.0f64),
        )
            .prop_map(|(q, qd, a, u, (fx, fz, my))| {
                (
                    State {
                        q: Vector4::new(q.0, q.1, q.2, q.3),
                        qd: Vector4::new(qd.0, qd.1, qd.2, qd.3),
                        activation: a,
                        work: [0.0; 3],
                        contact_work: 0.0,
                        limit_work: 0.0,
                    },
                    Inputs {
                        u,
                        wrench: Wrench { fx, fz, my },
                    },
                )
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]
        /// The fast derivative (fused terms, unrolled `L D L^T` solve) against the
        /// reference formulation on random states (poses in and beyond the joint
        /// limits, rates up to 30 rad/s, random activations, excitations and tip
        /// wrenches): the accelerations agree to 1e-12 of their largest component,
        /// the rest of the derivative to 1e-12 relative.
        #[test]
        fn the_fast_derivative_matches_the_reference((s, input) in state()) {
            let j = Jumper::default();
            let fast = j.derivative(&s, &input).unwrap();
            let slow = reference_derivative(&j, &s, &input);
            prop_assert_eq!(fast.q, slow.q);
            prop_assert_eq!(fast.activation, slow.activation);
            prop_assert_eq!(fast.work, slow.work);
            prop_assert_eq!(fast.limit_work, slow.limit_work);
            let qdd_err = (fast.qd - slow.qd).amax() / slow.qd.amax();
            prop_assert!(qdd_err < 1e-12, "{} vs {}: {qdd_err:e}", fast.qd, slow.qd);
            let scale = (input.wrench.fx.abs() + input.wrench.fz.abs() + input.wrench.my.abs()) * s.qd.amax();
            prop_assert!((fast.contact_work - slow.contact_work).abs() <= 1e-12 * scale);
        }

        /// 1 ms of RK4 at 10 us (`advance`, the FMU's path) against the same RK4
        /// on the reference derivative: the trajectories agree to 1e-12.
        #[test]
        fn the_fast_rk4_path_matches_the_reference((s, input) in state()) {
            let j = Jumper::default();
            let fast = j.advance(&s, &input, 1e-3, 1e-5).unwrap();
            let f = |x: &SVector<f64, N>| reference_derivative(&j, &State::from_vector(x), &input).to_vector();
            let mut x = s.to_vector();
            for _ in 0..100 {
                let dt = 1e-5;
                let k1 = f(&x);
                let k2 = f(&(x + k1 * (0.5 * dt)));
                let k3 = f(&(x + k2 * (0.5 * dt)));
                let k4 = f(&(x + k3 * dt));
                x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
                for a in 8..11 {
                    x[a] = x[a].clamp(0.0, 1.0);
                }
            }
            let slow = State::from_vector(&x);
            let dq = (fast.q - slow.q).amax() / (1.0 + slow.q.amax());
            let dqd = (fast.qd - slow.qd).amax() / (1.0 + slow.qd.amax());
            prop_assert!(dq < 1e-12 && dqd < 1e-12, "{dq:e} {dqd:e}");
            let dv = fast.to_vector() - slow.to_vector();
            prop_assert!(dv.amax() < 1e-12 * (1.0 + slow.to_vector().amax()), "{dv}");
        }
    }
}
