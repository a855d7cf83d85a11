//! Joint-space dynamics of fmus/manipulator/README.md: `tau = M(q) qdd + G(q) + D(qd)` (no
//! Coriolis/centrifugal terms), the strain-wave gear drag `D`, and the plant's
//! forward dynamics `qdd = M_p^-1 (gear tau_motor - G_p - D_p + J^T F)` with RK4.
//!
//! Sign convention: the published model prints `M` and `G` for the opposite sense of `q1` and `q2`
//! (positive = downwards) from its list of centre-of-mass positions (positive =
//! upwards); this crate keeps the list's sense (the forward kinematics), so its
//! `M = S M_pub(S q) S` and `G = S G_pub(S q)` with `S = diag(1, -1, -1)`: the same
//! expressions with `sin(q0 - q1) -> -sin(q0 + q1)` and the `q1`/`q2` rows of `G`
//! negated. The tests check both this identity and `G = grad V` of the list.

use nalgebra::{Matrix3, Vector3};

use crate::kinematics::{Arm, Wrench};

/// One gear's no-load running torque against joint speed, referred to the joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragTable {
    /// Joint speeds (rad/s), increasing, starting at 0.
    pub speed: [f64; 6],
    /// No-load running torque at those speeds (N m), starting at 0.
    pub torque: [f64; 6],
}

/// A size-14 cup-type strain-wave gear at 30:1 (CSF-14-30 class), grease
/// lubricated, at room temperature, referred to the joint (input-side torque x 30,
/// input speed / 30). Illustrative values of the order of the catalog curves:
/// about 1 N cm of breakaway and 2 to 5.5 N cm of running torque at 500 to 3500 rpm
/// at the input. The first interval (0 to 0.05 rad/s) is the regularisation of the
/// breakaway: the drag rises linearly from 0 so that it is continuous through zero
/// speed (never drives the joint, never chatters).
pub const SIZE_14_30: DragTable = DragTable {
    speed: [0.0, 0.05, 1.745, 3.491, 6.981, 12.217],
    torque: [0.0, 0.30, 0.60, 0.84, 1.20, 1.65],
};

impl DragTable {
    /// Running torque magnitude at |speed| (N m): linear interpolation, extrapolated
    /// linearly beyond the last point.
    pub fn magnitude(&self, speed: f64) -> f64 {
        let w = speed.abs();
        let n = self.speed.len();
        let i = (1..n - 1).find(|&i| w < self.speed[i]).unwrap_or(n - 1);
        let (w0, w1, t0, t1) = (
            self.speed[i - 1],
            self.speed[i],
            self.torque[i - 1],
            self.torque[i],
        );
        t0 + (t1 - t0) * (w - w0) / (w1 - w0)
    }
}

/// The gear drag of the shoulder and elbow (the wrist is direct drive: none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearDrag {
    pub table: DragTable,
    /// Scale factor on the table (1 = the table).
    pub scale: f64,
}

impl Default for GearDrag {
    fn default() -> Self {
        GearDrag {
            table: SIZE_14_30,
            scale: 1.0,
        }
    }
}

impl GearDrag {
    /// The torque that overcomes the drag at these joint rates: along the velocity
    /// (the drag itself opposes it), shoulder and elbow only.
    pub fn torque(&self, qd: &Vector3<f64>) -> Vector3<f64> {
        let d = |w: f64| self.scale * self.table.magnitude(w) * w.signum();
        Vector3::new(d(qd[0]), d(qd[1]), 0.0)
    }

    /// [`GearDrag::torque`] bounded as the published model says: `|D_i| <= |(M qdd + G)_i|`, so that
    /// drag compensation never exceeds the rest of the model torque.
    pub fn bounded(&self, qd: &Vector3<f64>, rest: &Vector3<f64>) -> Vector3<f64> {
        let d = self.torque(qd);
        Vector3::from_fn(|i, _| d[i].clamp(-rest[i].abs(), rest[i].abs()))
    }
}

/// Everything the joint-space model needs: the arm, gravity and the gear drag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    pub arm: Arm,
    /// Gravitational acceleration along -z (m/s2). Default 9.81.
    pub gravity: f64,
    pub drag: GearDrag,
}

impl Default for Dynamics {
    fn default() -> Self {
        Dynamics {
            arm: Arm::default(),
            gravity: 9.81,
            drag: GearDrag::default(),
        }
    }
}

impl Dynamics {
    /// `M(q)` of the published model: diagonal link terms plus the EE term (the parallelogram makes the
    /// links' coupling vanish except the EE's; no offset terms of the EE's centre of
    /// mass). Symmetric positive definite iff `ee.inertia > 0`.
    pub fn mass_matrix(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let e = &self.arm.ee;
        let (l0, l1) = (self.arm.links[0].length, self.arm.links[1].length);
        let (m00, m11) = self.constant_inertias();
        let m01 = -l0 * l1 * e.mass * (q[0] + q[1]).sin();
        Matrix3::new(
            m00, m01, 0.0, //
            m01, m11, e.inertia, //
            0.0, e.inertia, e.inertia,
        )
    }

    /// The diagonal entries `M00` and `M11` of the published `M`, which do not depend on `q`.
    fn constant_inertias(&self) -> (f64, f64) {
        let l = &self.arm.links;
        let e = &self.arm.ee;
        let (l0, l1, l2) = (l[0].length, l[1].length, l[2].length);
        let m00 =
            l[0].inertia + l[3].inertia + l[4].inertia + l[1].mass * l0 * l0 + e.mass * l0 * l0;
        let m11 = l[1].inertia
            + l[2].inertia
            + l2 * l2 * (l[3].mass + l[4].mass)
            + e.inertia
            + e.mass * l1 * l1;
        (m00, m11)
    }

    /// `G(q) = dV/dq`, `V` the potential energy of the centres of mass of the published model (the
    /// rods' `l2 (m4 - m3) cos q1` term, zero for the table's equal rods, included).
    pub fn gravity_torque(&self, q: &Vector3<f64>) -> Vector3<f64> {
        let l = &self.arm.links;
        let e = &self.arm.ee;
        let g = self.gravity;
        let (l0, l1, l2) = (l[0].length, l[1].length, l[2].length);
        let rot = q[1] + q[2];
        let (s0, s1, c1) = (q[0].sin(), q[1].sin(), q[1].cos());
        let ee_arm = e.cx * rot.cos() - e.cz * rot.sin();
        Vector3::new(
            -g * s0
                * (l[0].cz * l[0].mass
                    + l0 * l[1].mass
                    + l[3].cz * l[3].mass
                    + l[4].cz * l[4].mass
                    + l0 * e.mass),
            g * (l[1].cx * l[1].mass * c1 - l[2].cz * l[2].mass * s1
                + l2 * (l[4].mass - l[3].mass) * c1)
                + g * e.mass * (l1 * c1 + ee_arm),
            g * e.mass * ee_arm,
        )
    }

    /// Gravitational potential energy of the centres of mass (J, zero at z = 0).
    pub fn potential_energy(&self, q: &Vector3<f64>) -> f64 {
        let com = self.arm.centres_of_mass(q);
        let masses = self.masses();
        (0..6).map(|i| masses[i] * self.gravity * com[i].1).sum()
    }

    fn masses(&self) -> [f64; 6] {
        let l = &self.arm.links;
        [
            l[0].mass,
            l[1].mass,
            l[2].mass,
            l[3].mass,
            l[4].mass,
            self.arm.ee.mass,
        ]
    }

    /// The mass matrix of the Lagrangian of the centre-of-mass list (for comparison,
    /// not used by the model): the published `M` plus the terms its simplification drops, the
    /// forearm's `-m1 l0 cx1 sin(q0 + q1)` coupling and the EE centre-of-mass offset's
    /// couplings. Equal to [`Dynamics::mass_matrix`] when `q0 + q1 = 0` (mod pi) and
    /// `cx_ee = cz_ee = 0`.
    pub fn lagrangian_mass_matrix(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        self.lagrangian_mass_matrix_and_slopes(q).0
    }

    /// [`Dynamics::lagrangian_mass_matrix`] and its partial derivatives `dM/dq_k`,
    /// analytic, from three sines and cosines (of `q0 + q1`, `q0 + q1 + q2` and
    /// `q2`: every entry depends on `q` through them).
    pub fn lagrangian_mass_matrix_and_slopes(
        &self,
        q: &Vector3<f64>,
    ) -> (Matrix3<f64>, [Matrix3<f64>; 3]) {
        let l = &self.arm.links;
        let e = &self.arm.ee;
        let (l0, l1) = (l[0].length, l[1].length);
        let (a, b) = (e.cx, e.cz);
        let (su, cu) = (q[0] + q[1]).sin_cos();
        let (sw, cw) = (q[0] + q[1] + q[2]).sin_cos();
        let (s2, c2) = q[2].sin_cos();
        // The couplings: sin(q0 + q1) with K, the EE's offset terms c0 (of w) and c1
        // (of q2); dc0/dq_k is the same for every k.
        let k = l0 * l1 * e.mass + l[1].mass * l0 * l[1].cx;
        let c0 = -l0 * (a * sw + b * cw);
        let dc0 = -l0 * (a * cw - b * sw);
        let c1 = l1 * (a * c2 - b * s2);
        let dc1 = -l1 * (a * s2 + b * c2);
        let (m00, m11) = self.constant_inertias();
        let (m01, m02) = (-k * su + e.mass * c0, e.mass * c0);
        let m = Matrix3::new(
            m00,
            m01,
            m02,
            m01,
            m11 + 2.0 * e.mass * c1,
            e.inertia + e.mass * c1,
            m02,
            e.inertia + e.mass * c1,
            e.inertia,
        );
        // d/dq0 and d/dq1: the sin(q0 + q1) and c0 terms; d/dq2: c0 and c1.
        let coupling = |with_u: bool| {
            let d01 = if with_u { -k * cu } else { 0.0 } + e.mass * dc0;
            let d02 = e.mass * dc0;
            let (d11, d12) = if with_u {
                (0.0, 0.0)
            } else {
                (2.0 * e.mass * dc1, e.mass * dc1)
            };
            Matrix3::new(0.0, d01, d02, d01, d11, d12, d02, d12, 0.0)
        };
        let du = coupling(true);
        (m, [du, du, coupling(false)])
    }

    /// Checks what makes `M` positive definite and the EE physical.
    /// `who` names the parameters the EE inertia comes from, for the message.
    pub fn validate(&self, who: &str) -> Result<(), String> {
        let e = &self.arm.ee;
        if e.inertia.is_nan() || e.inertia <= 0.0 {
            return Err(format!(
                "the EE inertia I_ee ({who}) is {} kg.m2: the wrist's row of M is I_ee alone (the published diagonal has 0 there), so M is positive definite only if I_ee > 0; give the attachment's inertia about the wrist axis",
                e.inertia
            ));
        }
        let point = e.mass * (e.cx * e.cx + e.cz * e.cz);
        if e.inertia < point * (1.0 - 1e-12) {
            return Err(format!(
                "the EE inertia I_ee ({who}) is {} kg.m2, below m_ee (cx_ee^2 + cz_ee^2) = {point} kg.m2, the inertia of its mass as a point at its centre of mass: no rigid body has that; raise it or move the centre of mass (ee.cx, ee.cz) closer to the wrist",
                e.inertia
            ));
        }
        for q in [
            Vector3::zeros(),
            Vector3::new(0.5, 0.5, 0.0),
            Vector3::new(-0.5, 0.5, 0.0),
        ] {
            if self.mass_matrix(&q).cholesky().is_none() {
                return Err(format!(
                    "the mass matrix with I_ee from {who} is not positive definite at q = ({}, {}, {}) rad",
                    q[0], q[1], q[2]
                ));
            }
        }
        Ok(())
    }
}

/// The plant's state: joint angles (rad) and rates (rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    pub q: Vector3<f64>,
    pub qd: Vector3<f64>,
}

/// How the plant's inertia is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantInertia {
    /// The full Lagrangian of the link table's centres of mass: its mass matrix
    /// ([`Dynamics::lagrangian_mass_matrix`]) and the Coriolis and centrifugal terms
    /// that come with it. A physical arm: its energy is conserved when unforced.
    Lagrangian,
    /// fmus/manipulator/README.md's simplified model, the controller's (no coupling terms, no
    /// Coriolis): the plant then differs from the controller only by the scale
    /// parameters, for checking the controller against its closed form.
    Simplified,
}

/// The physical arm: its own dynamics (possibly not the controller's), gears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    pub dynamics: Dynamics,
    /// Gear ratios (joint speed x ratio = motor speed). Default (30, 30, 1).
    pub gear: Vector3<f64>,
    pub inertia: PlantInertia,
}

impl Dynamics {
    /// Coriolis and centrifugal generalized forces of the Lagrangian mass matrix,
    /// `c_i = sum_jk (dM_ij/dq_k - dM_jk/dq_i / 2) qd_j qd_k`, with the matrix's
    /// analytic derivatives ([`Dynamics::lagrangian_mass_matrix_and_slopes`]).
    pub fn lagrangian_velocity_product(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector3<f64> {
        velocity_product(&self.lagrangian_mass_matrix_and_slopes(q).1, qd)
    }

    /// Kinetic energy with the Lagrangian mass matrix (J).
    pub fn kinetic_energy(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> f64 {
        0.5 * qd.dot(&(self.lagrangian_mass_matrix(q) * qd))
    }
}

/// `c_i = sum_jk (dM_ij/dq_k - dM_jk/dq_i / 2) qd_j qd_k` from the slopes `dm[k]`.
pub fn velocity_product(dm: &[Matrix3<f64>; 3], qd: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|i, _| {
        let mut c = 0.0;
        for j in 0..3 {
            for k in 0..3 {
                c += (dm[k][(i, j)] - 0.5 * dm[i][(j, k)]) * qd[j] * qd[k];
            }
        }
        c
    })
}

impl Plant {
    /// Joint accelerations under motor torque (N m at the motors, held), gravity,
    /// gear drag and the contact wrench (robot frame, at the interface point).
    pub fn acceleration(
        &self,
        x: &JointState,
        motor_torque: &Vector3<f64>,
        contact: &Wrench,
    ) -> Vector3<f64> {
        let d = &self.dynamics;
        let j = d.arm.jacobian(&x.q);
        let generalized_contact = j.transpose() * Vector3::new(contact.fx, contact.fz, -contact.my);
        let drag = d.drag.torque(&x.qd);
        let mut rhs = motor_torque.component_mul(&self.gear) - d.gravity_torque(&x.q) - drag
            + generalized_contact;
        let m = match self.inertia {
            PlantInertia::Lagrangian => {
                // One evaluation for the matrix and its slopes (the Coriolis terms).
                let (m, dm) = d.lagrangian_mass_matrix_and_slopes(&x.q);
                rhs -= velocity_product(&dm, &x.qd);
                m
            }
            PlantInertia::Simplified => d.mass_matrix(&x.q),
        };
        match m.cholesky() {
            Some(c) => c.solve(&rhs),
            // Parameters are validated (I_ee > 0), so this cannot happen; NaN makes the
            // caller's finiteness check report it.
            None => Vector3::repeat(f64::NAN),
        }
    }

    /// One classical RK4 step of `dt` seconds with the inputs held.
    pub fn rk4(
        &self,
        x: &JointState,
        motor_torque: &Vector3<f64>,
        contact: &Wrench,
        dt: f64,
    ) -> JointState {
        let y = [x.q.x, x.q.y, x.q.z, x.qd.x, x.qd.y, x.qd.z];
        let next = ode::rk4(&y, dt, |y| {
            let s = JointState {
                q: Vector3::new(y[0], y[1], y[2]),
                qd: Vector3::new(y[3], y[4], y[5]),
            };
            let qdd = self.acceleration(&s, motor_torque, contact);
            [s.qd.x, s.qd.y, s.qd.z, qdd.x, qdd.y, qdd.z]
        });
        JointState {
            q: Vector3::new(next[0], next[1], next[2]),
            qd: Vector3::new(next[3], next[4], next[5]),
        }
    }

    /// Integrates `duration` seconds in equal RK4 steps no longer than `max_step`.
    pub fn advance(
        &self,
        x: &JointState,
        motor_torque: &Vector3<f64>,
        contact: &Wrench,
        duration: f64,
        max_step: f64,
    ) -> JointState {
        if duration <= 0.0 {
            return *x;
        }
        let n = ode::substeps(duration, max_step);
        let dt = duration / n as f64;
        let mut s = *x;
        for _ in 0..n {
            s = self.rk4(&s, motor_torque, contact, dt);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drag_table_interpolates_and_opposes_nothing_at_rest() {
        let d = GearDrag::default();
        assert_eq!(d.torque(&Vector3::zeros()), Vector3::zeros());
        assert!((d.table.magnitude(0.025) - 0.15).abs() < 1e-12);
        assert!((d.table.magnitude(-1.745) - 0.60).abs() < 1e-12);
        let t = d.torque(&Vector3::new(-2.0, 3.0, 5.0));
        assert!(t[0] < 0.0 && t[1] > 0.0 && t[2] == 0.0);
        // Bounded by the rest of the model torque.
        let b = d.bounded(&Vector3::new(5.0, -5.0, 0.0), &Vector3::new(0.1, -0.2, 0.0));
        assert_eq!(b, Vector3::new(0.1, -0.2, 0.0));
    }

    #[test]
    fn zero_wrist_inertia_is_refused_with_a_reason() {
        let mut d = Dynamics::default();
        d.arm.ee.inertia = 0.0;
        assert!(d.validate("ee.inertia").unwrap_err().contains("I_ee > 0"));
        d.arm.ee.inertia = 1e-6;
        let e = d
            .validate("ee.inertia x plant.ee_inertia_scale")
            .unwrap_err();
        assert!(
            e.contains("plant.ee_inertia_scale") && e.contains("point"),
            "{e}"
        );
    }
}
