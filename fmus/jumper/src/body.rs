//! The planar 4-DoF chain body -> thigh -> shank -> foot (fmus/jumper/README.md).
//!
//! Generalized coordinates `q = (zb, q_hip, q_knee, q_ankle)`: the height of the
//! hip point (m; the body slides vertically, no horizontal motion, no pitch) and
//! the three folding angles (rad; 0 = full extension, all segments straight down).
//! Absolute segment directions, measured from -z towards +x:
//! `phi1 = q_hip`, `phi2 = phi1 - q_knee`, `phi3 = phi2 + q_ankle`, so the unit
//! vector of segment `i` (proximal to distal) is `d_i = (sin phi_i, -cos phi_i)`.
//!
//! The equations are derived in the angles `p = (zb, phi1, phi2, phi3)`, where
//! they take the textbook chain form, and mapped to `q` with the constant matrix
//! `S` (`p = S q`): `M_q = S^T M_p S`, `c_q = S^T c_p`, `G_q = S^T G_p`.

use nalgebra::{Matrix3x4, Matrix4, Vector4};

/// Generalized coordinates `(zb, q_hip, q_knee, q_ankle)` (m, rad, rad, rad), or
/// their rates, or generalized forces `(N, N.m, N.m, N.m)`.
pub type Coordinates = Vector4<f64>;

/// Index of the body height in [`Coordinates`].
pub const ZB: usize = 0;
/// Index of the hip folding angle.
pub const HIP: usize = 1;
/// Index of the knee folding angle.
pub const KNEE: usize = 2;
/// Index of the ankle folding angle.
pub const ANKLE: usize = 3;

/// Masses and lengths of the chain, with the segment capsules' inertias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Mass of the body (trunk), a point mass at the hip (kg). Default 0.260 kg.
    pub body_mass: f64,
    /// Masses of thigh, shank, foot (kg). Defaults 0.080, 0.040, 0.020 kg.
    pub segment_mass: [f64; 3],
    /// Lengths of thigh, shank, foot, joint to joint (foot: ankle to tip) (m).
    /// Defaults 0.060, 0.060, 0.040 m.
    pub segment_length: [f64; 3],
    /// Radius of every segment capsule (m). Default 0.010 m.
    pub segment_radius: f64,
    /// Where a segment capsule's hemispherical caps lie: beyond the joints (MuJoCo's
    /// `fromto` capsule, the default) or inside them.
    pub capsules: Capsules,
}

/// How a segment of length `L` (joint to joint) and radius `r` is made a capsule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(i32)]
pub enum Capsules {
    /// As MuJoCo builds a `fromto` capsule: the cylinder runs joint to joint and the
    /// hemispheres lie beyond the joints, so the mass spreads over `L + 2r` tip to tip.
    /// The jumper's published MuJoCo model is built so.
    #[default]
    BeyondJoints = 0,
    /// The capsule spans `L` tip to tip (its caps inside the joints); needs `L >= 2r`.
    WithinJoints = 1,
}

impl Capsules {
    /// The `capsules` parameter's value `v`, if it names one.
    pub fn from_value(v: i32) -> Option<Capsules> {
        [Capsules::BeyondJoints, Capsules::WithinJoints]
            .into_iter()
            .find(|c| *c as i32 == v)
    }

    /// Tip-to-tip length of the capsule of a segment `length` long, joint to joint.
    pub fn overall_length(self, length: f64, r: f64) -> f64 {
        match self {
            Capsules::BeyondJoints => length + 2.0 * r,
            Capsules::WithinJoints => length,
        }
    }
}

impl Default for Body {
    fn default() -> Self {
        Body {
            body_mass: 0.260,
            segment_mass: [0.080, 0.040, 0.020],
            segment_length: [0.060, 0.060, 0.040],
            segment_radius: 0.010,
            capsules: Capsules::BeyondJoints,
        }
    }
}

/// Moment of inertia (kg.m2) of a uniform capsule of mass `m` (kg), overall length
/// `length` (m, hemisphere tip to hemisphere tip) and radius `r` (m), about an axis
/// through its centre perpendicular to its own axis.
///
/// The capsule is a cylinder of length `H = length - 2r` with a hemisphere on each
/// end; the mass splits by volume (`pi r^2 H` against `4/3 pi r^3`). Cylinder:
/// `m_c (H^2/12 + r^2/4)`; each hemisphere: `m_h (83/320 r^2 + (H/2 + 3r/8)^2)`
/// (its own centroidal inertia plus the parallel-axis term). Requires
/// `length >= 2r` (a sphere at equality).
pub fn capsule_inertia(m: f64, length: f64, r: f64) -> f64 {
    let h = length - 2.0 * r;
    let cylinder = h;
    let spheres = 4.0 / 3.0 * r;
    let m_c = m * cylinder / (cylinder + spheres);
    let m_h = 0.5 * (m - m_c);
    let d = 0.5 * h + 3.0 / 8.0 * r;
    m_c * (h * h / 12.0 + r * r / 4.0) + 2.0 * m_h * (83.0 / 320.0 * r * r + d * d)
}

/// Pose and velocity of the foot tip, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TipState {
    /// Position (m).
    pub x: f64,
    pub z: f64,
    /// Foot direction `phi3` (rad), from -z towards +x (a rotation about -y).
    pub pitch: f64,
    /// Velocity (m/s).
    pub vx: f64,
    pub vz: f64,
    /// `d(phi3)/dt` (rad/s).
    pub pitch_rate: f64,
}

/// A wrench applied at the foot tip, world frame: force (N) and the moment about
/// +y (N.m; right-handed, so it is conjugate to `-pitch`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    pub fx: f64,
    pub fz: f64,
    pub my: f64,
}

/// `S`: `p = (zb, phi1, phi2, phi3) = S q`.
fn angle_map() -> Matrix4<f64> {
    Matrix4::new(
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 1.0, -1.0, 0.0, //
        0.0, 1.0, -1.0, 1.0,
    )
}

/// `S^T v` for a vector in `p` coordinates: `(v0, v1 + v2 + v3, -(v2 + v3), v3)`.
#[inline(always)]
fn map_vector(v: [f64; 4]) -> Coordinates {
    let v23 = v[2] + v[3];
    Vector4::new(v[0], v[1] + v23, -v23, v[3])
}

/// `S^T P S` for a symmetric `P` given in `p` coordinates; the result is exactly
/// symmetric (the upper triangle is computed and mirrored).
#[inline(always)]
fn map_matrix(p: &[[f64; 4]; 4]) -> Matrix4<f64> {
    // N = P S, column by column (only what the upper triangle of S^T N needs).
    let mut n = [[0.0; 4]; 4];
    for r in 0..4 {
        let p23 = p[r][2] + p[r][3];
        n[r] = [p[r][0], p[r][1] + p23, -p23, p[r][3]];
    }
    // M = S^T N, row by row.
    let mut m = Matrix4::zeros();
    for b in 0..4 {
        let n23 = n[2][b] + n[3][b];
        let col = [n[0][b], n[1][b] + n23, -n23, n[3][b]];
        for a in 0..=b {
            m[(a, b)] = col[a];
            m[(b, a)] = col[a];
        }
    }
    m
}

/// Absolute segment angles `(phi1, phi2, phi3)` (rad) of a configuration.
pub fn segment_angles(q: &Coordinates) -> [f64; 3] {
    let phi1 = q[HIP];
    let phi2 = phi1 - q[KNEE];
    let phi3 = phi2 + q[ANKLE];
    [phi1, phi2, phi3]
}

/// Rates of the segment angles (rad/s).
pub fn segment_rates(qd: &Coordinates) -> [f64; 3] {
    segment_angles(qd)
}

/// Sines and cosines of the three segment angles of a configuration: the only
/// transcendental functions the chain needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trig {
    pub sin: [f64; 3],
    pub cos: [f64; 3],
}

impl Trig {
    #[inline]
    pub fn new(q: &Coordinates) -> Trig {
        let [a, b, c] = segment_angles(q).map(f64::sin_cos);
        Trig {
            sin: [a.0, b.0, c.0],
            cos: [a.1, b.1, c.1],
        }
    }
}

/// The terms of the equations of motion `M qdd + c + G = tau` at one state, and
/// the generalized force of a tip wrench, in `q` coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Equations {
    /// `M(q)`, exactly symmetric.
    pub mass_matrix: Matrix4<f64>,
    /// `c(q, qd)`.
    pub velocity_product: Coordinates,
    /// `G(q)`.
    pub gravity: Coordinates,
    /// `J_tip^T (Fx, Fz, -My)`.
    pub tip_force: Coordinates,
}

/// The constant quantities of a [`Body`] that its equations of motion need,
/// computed once ([`Body::chain`]) instead of at every evaluation.
///
/// In the angles `p` (see the module documentation), with `A_j = sum_i m_i c_ij`
/// and `B_jk = sum_i m_i c_ij c_ik` (`c_ij` the levers of [`Body::segment_centres`]),
/// `s_j`, `c_j` the sine and cosine of `phi_j`:
///
/// * `M_p[0][0] = m`, `M_p[0][j] = A_j s_j`,
///   `M_p[j][k] = B_jk cos(phi_j - phi_k) + delta_jk I_j`;
/// * `c_p[0] = sum_j A_j c_j phid_j^2`, `c_p[k] = sum_j B_kj sin(phi_k - phi_j) phid_j^2`;
/// * `G_p[0] = g m`, `G_p[j] = g A_j s_j`;
/// * the tip wrench: `Q_p[0] = Fz`, `Q_p[j] = L_j (c_j Fx + s_j Fz)`, `Q_p[3] -= My`;
///
/// which is the chain form of the README (`sum_i m_i (Jx_i^T Jx_i + Jz_i^T Jz_i)`
/// etc.) with the sums over segments done once; then `M = S^T M_p S`, `c = S^T c_p`,
/// `G = S^T G_p`, `Q = S^T Q_p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chain {
    total_mass: f64,
    /// `A_j`.
    lever_mass: [f64; 3],
    /// `B_jk` (symmetric).
    lever_products: [[f64; 3]; 3],
    /// Centroidal inertias `I_j`.
    inertia: [f64; 3],
    /// `L_j`.
    length: [f64; 3],
}

impl Chain {
    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    /// `M_p` (upper triangle and diagonal; the lower triangle mirrored).
    #[inline(always)]
    fn mass_matrix_p(&self, t: &Trig) -> [[f64; 4]; 4] {
        let (s, c) = (&t.sin, &t.cos);
        let a = &self.lever_mass;
        let b = &self.lever_products;
        let c01 = c[0] * c[1] + s[0] * s[1];
        let c02 = c[0] * c[2] + s[0] * s[2];
        let c12 = c[1] * c[2] + s[1] * s[2];
        let m01 = a[0] * s[0];
        let m02 = a[1] * s[1];
        let m03 = a[2] * s[2];
        let m12 = b[0][1] * c01;
        let m13 = b[0][2] * c02;
        let m23 = b[1][2] * c12;
        [
            [self.total_mass, m01, m02, m03],
            [m01, b[0][0] + self.inertia[0], m12, m13],
            [m02, m12, b[1][1] + self.inertia[1], m23],
            [m03, m13, m23, b[2][2] + self.inertia[2]],
        ]
    }

    /// Mass matrix `M(q)`.
    pub fn mass_matrix(&self, t: &Trig) -> Matrix4<f64> {
        map_matrix(&self.mass_matrix_p(t))
    }

    /// Velocity-product forces `c(q, qd)`.
    #[inline(always)]
    pub fn velocity_product(&self, t: &Trig, qd: &Coordinates) -> Coordinates {
        let (s, c) = (&t.sin, &t.cos);
        let a = &self.lever_mass;
        let b = &self.lever_products;
        let w = segment_rates(qd);
        let w2 = [w[0] * w[0], w[1] * w[1], w[2] * w[2]];
        // sin(phi_k - phi_j) for k < j (antisymmetric).
        let s01 = s[0] * c[1] - c[0] * s[1];
        let s02 = s[0] * c[2] - c[0] * s[2];
        let s12 = s[1] * c[2] - c[1] * s[2];
        map_vector([
            a[0] * c[0] * w2[0] + a[1] * c[1] * w2[1] + a[2] * c[2] * w2[2],
            b[0][1] * s01 * w2[1] + b[0][2] * s02 * w2[2],
            -b[0][1] * s01 * w2[0] + b[1][2] * s12 * w2[2],
            -b[0][2] * s02 * w2[0] - b[1][2] * s12 * w2[1],
        ])
    }

    /// Gravity forces `G(q)` for gravity `g` (m/s2) along -z.
    #[inline(always)]
    pub fn gravity(&self, t: &Trig, g: f64) -> Coordinates {
        let a = &self.lever_mass;
        map_vector([
            g * self.total_mass,
            g * a[0] * t.sin[0],
            g * a[1] * t.sin[1],
            g * a[2] * t.sin[2],
        ])
    }

    /// Generalized force of a tip wrench, `J^T (Fx, Fz, -My)`.
    #[inline(always)]
    pub fn tip_force(&self, t: &Trig, w: &Wrench) -> Coordinates {
        let l = &self.length;
        let (s, c) = (&t.sin, &t.cos);
        map_vector([
            w.fz,
            l[0] * (c[0] * w.fx + s[0] * w.fz),
            l[1] * (c[1] * w.fx + s[1] * w.fz),
            l[2] * (c[2] * w.fx + s[2] * w.fz) - w.my,
        ])
    }

    /// Everything at once, from one evaluation of the three sines and cosines.
    #[inline(always)]
    pub fn equations(&self, q: &Coordinates, qd: &Coordinates, g: f64, w: &Wrench) -> Equations {
        let t = Trig::new(q);
        Equations {
            mass_matrix: self.mass_matrix(&t),
            velocity_product: self.velocity_product(&t, qd),
            gravity: self.gravity(&t, g),
            tip_force: self.tip_force(&t, w),
        }
    }
}

impl Body {
    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.body_mass + self.segment_mass.iter().sum::<f64>()
    }

    /// Centroidal inertias of thigh, shank, foot (kg.m2), from their capsules.
    pub fn segment_inertia(&self) -> [f64; 3] {
        let r = self.segment_radius;
        [0, 1, 2].map(|i| {
            let length = self.capsules.overall_length(self.segment_length[i], r);
            capsule_inertia(self.segment_mass[i], length, r)
        })
    }

    /// `c_ij`: the lever of segment angle `j` in the centre of mass of segment `i`
    /// (`L_j` for a proximal segment, `L_i/2` for the segment itself, 0 distal).
    fn lever(&self, i: usize, j: usize) -> f64 {
        use std::cmp::Ordering::*;
        match j.cmp(&i) {
            Less => self.segment_length[j],
            Equal => 0.5 * self.segment_length[i],
            Greater => 0.0,
        }
    }

    /// The constants of the equations of motion ([`Chain`]).
    pub fn chain(&self) -> Chain {
        let mut lever_mass = [0.0; 3];
        let mut lever_products = [[0.0; 3]; 3];
        for (i, m) in self.segment_mass.iter().enumerate() {
            for (j, (a, row)) in lever_mass.iter_mut().zip(&mut lever_products).enumerate() {
                *a += m * self.lever(i, j);
                for (k, b) in row.iter_mut().enumerate() {
                    *b += m * self.lever(i, j) * self.lever(i, k);
                }
            }
        }
        Chain {
            total_mass: self.total_mass(),
            lever_mass,
            lever_products,
            inertia: self.segment_inertia(),
            length: self.segment_length,
        }
    }

    /// Centres of mass of thigh, shank, foot `(x, z)` (m).
    pub fn segment_centres(&self, q: &Coordinates) -> [(f64, f64); 3] {
        let t = Trig::new(q);
        [0, 1, 2].map(|i| {
            let (mut x, mut z) = (0.0, q[ZB]);
            for j in 0..3 {
                let c = self.lever(i, j);
                x += c * t.sin[j];
                z -= c * t.cos[j];
            }
            (x, z)
        })
    }

    /// Velocities of the segment centres of mass `(vx, vz)` (m/s), by the chain rule
    /// on [`Body::segment_centres`].
    pub fn segment_centre_velocities(&self, q: &Coordinates, qd: &Coordinates) -> [(f64, f64); 3] {
        let t = Trig::new(q);
        let w = segment_rates(qd);
        [0, 1, 2].map(|i| {
            let (mut vx, mut vz) = (0.0, qd[ZB]);
            for (j, w) in w.iter().enumerate() {
                let c = self.lever(i, j);
                vx += c * t.cos[j] * w;
                vz += c * t.sin[j] * w;
            }
            (vx, vz)
        })
    }

    /// Joint points: hip, knee, ankle, tip `(x, z)` (m).
    pub fn joint_points(&self, q: &Coordinates) -> [(f64, f64); 4] {
        self.joint_points_from(q, &Trig::new(q))
    }

    fn joint_points_from(&self, q: &Coordinates, t: &Trig) -> [(f64, f64); 4] {
        let mut pts = [(0.0, q[ZB]); 4];
        for i in 0..3 {
            let (x, z) = pts[i];
            let l = self.segment_length[i];
            pts[i + 1] = (x + l * t.sin[i], z - l * t.cos[i]);
        }
        pts
    }

    /// Mass matrix `M(q)` (kg, kg.m, kg.m2 blocks), symmetric positive definite.
    pub fn mass_matrix(&self, q: &Coordinates) -> Matrix4<f64> {
        self.chain().mass_matrix(&Trig::new(q))
    }

    /// Velocity-product (Coriolis and centrifugal) generalized forces `c(q, qd)`:
    /// the equations of motion are `M qdd + c + G = tau`.
    pub fn velocity_product(&self, q: &Coordinates, qd: &Coordinates) -> Coordinates {
        self.chain().velocity_product(&Trig::new(q), qd)
    }

    /// Gravity generalized forces `G(q) = dV/dq` for gravity `g` (m/s2) along -z.
    pub fn gravity(&self, q: &Coordinates, g: f64) -> Coordinates {
        self.chain().gravity(&Trig::new(q), g)
    }

    /// Kinetic energy (J), from the centre velocities and segment rates (not from
    /// the mass matrix).
    pub fn kinetic_energy(&self, q: &Coordinates, qd: &Coordinates) -> f64 {
        let inertia = self.segment_inertia();
        let w = segment_rates(qd);
        let v = self.segment_centre_velocities(q, qd);
        let mut t = 0.5 * self.body_mass * qd[ZB] * qd[ZB];
        for i in 0..3 {
            let (vx, vz) = v[i];
            t += 0.5 * self.segment_mass[i] * (vx * vx + vz * vz) + 0.5 * inertia[i] * w[i] * w[i];
        }
        t
    }

    /// Gravitational potential energy (J), zero at `z = 0`.
    pub fn potential_energy(&self, q: &Coordinates, g: f64) -> f64 {
        let c = self.segment_centres(q);
        g * (self.body_mass * q[ZB] + (0..3).map(|i| self.segment_mass[i] * c[i].1).sum::<f64>())
    }

    /// Whole-body centre of mass: height (m) and vertical velocity (m/s).
    pub fn centre_of_mass(&self, q: &Coordinates, qd: &Coordinates) -> (f64, f64) {
        let c = self.segment_centres(q);
        let v = self.segment_centre_velocities(q, qd);
        let (mut z, mut vz) = (self.body_mass * q[ZB], self.body_mass * qd[ZB]);
        for i in 0..3 {
            z += self.segment_mass[i] * c[i].1;
            vz += self.segment_mass[i] * v[i].1;
        }
        let m = self.total_mass();
        (z / m, vz / m)
    }

    /// Jacobian of `(x_tip, z_tip, pitch)` with respect to `q`.
    pub fn tip_jacobian(&self, q: &Coordinates) -> Matrix3x4<f64> {
        self.tip_jacobian_from(&Trig::new(q))
    }

    fn tip_jacobian_from(&self, t: &Trig) -> Matrix3x4<f64> {
        let mut jp = Matrix3x4::zeros();
        jp[(1, 0)] = 1.0;
        for j in 0..3 {
            let l = self.segment_length[j];
            jp[(0, j + 1)] = l * t.cos[j];
            jp[(1, j + 1)] = l * t.sin[j];
        }
        jp[(2, 3)] = 1.0;
        jp * angle_map()
    }

    /// Pose and velocity of the foot tip.
    pub fn tip(&self, q: &Coordinates, qd: &Coordinates) -> TipState {
        let phi = segment_angles(q);
        let t = Trig::new(q);
        let (x, z) = self.joint_points_from(q, &t)[3];
        let v = self.tip_jacobian_from(&t) * qd;
        TipState {
            x,
            z,
            pitch: phi[2],
            vx: v[0],
            vz: v[1],
            pitch_rate: v[2],
        }
    }

    /// Generalized force of a wrench at the tip: `J^T (Fx, Fz, -My)` (pitch is a
    /// rotation about -y, so `-My` does work on it).
    pub fn tip_generalized_force(&self, q: &Coordinates, w: &Wrench) -> Coordinates {
        self.chain().tip_force(&Trig::new(q), w)
    }

    /// The hip folding angle (rad) that puts the tip directly under the hip
    /// (`x_tip = 0`) for given knee and ankle angles.
    ///
    /// `x_tip = sum L_i sin(q_hip + o_i) = A sin(q_hip) + B cos(q_hip)` with the offsets
    /// `o = (0, -q_knee, -q_knee + q_ankle)`, `A = sum L_i cos(o_i)`, `B = sum L_i sin(o_i)`;
    /// of the two roots, `atan2(-B, A)` is the one with the tip below the hip
    /// (there `z_tip - zb = -sqrt(A^2 + B^2)`).
    pub fn hip_angle_for_tip_under_hip(&self, q_knee: f64, q_ankle: f64) -> f64 {
        let offsets = [0.0, -q_knee, -q_knee + q_ankle];
        let (mut a, mut b) = (0.0, 0.0);
        for (l, o) in self.segment_length.iter().zip(offsets) {
            a += l * o.cos();
            b += l * o.sin();
        }
        (-b).atan2(a)
    }
}

/// The straightforward formulation the fused [`Chain`] replaced (each term from the
/// centre Jacobians, recomputing the trigonometric functions, then `S^T (.) S` by
/// matrix products): kept as the reference the fast path is tested against.
#[cfg(test)]
pub(crate) mod reference {
    use super::*;
    use nalgebra::Vector3;

    fn centre_jacobians_p(b: &Body, phi: &[f64; 3]) -> [[Vector4<f64>; 2]; 3] {
        [0, 1, 2].map(|i| {
            let mut jx = Vector4::zeros();
            let mut jz = Vector4::zeros();
            jz[0] = 1.0;
            for j in 0..3 {
                let c = b.lever(i, j);
                jx[j + 1] = c * phi[j].cos();
                jz[j + 1] = c * phi[j].sin();
            }
            [jx, jz]
        })
    }

    pub fn mass_matrix(b: &Body, q: &Coordinates) -> Matrix4<f64> {
        let phi = segment_angles(q);
        let inertia = b.segment_inertia();
        let mut mp = Matrix4::zeros();
        mp[(0, 0)] = b.body_mass;
        for (i, [jx, jz]) in centre_jacobians_p(b, &phi).iter().enumerate() {
            let m = b.segment_mass[i];
            mp += m * (jx * jx.transpose() + jz * jz.transpose());
            mp[(i + 1, i + 1)] += inertia[i];
        }
        let s = angle_map();
        s.transpose() * mp * s
    }

    pub fn velocity_product(b: &Body, q: &Coordinates, qd: &Coordinates) -> Coordinates {
        let phi = segment_angles(q);
        let w = segment_rates(qd);
        let mut cp = Vector4::zeros();
        for (i, [jx, jz]) in centre_jacobians_p(b, &phi).iter().enumerate() {
            let (mut ax, mut az) = (0.0, 0.0);
            for j in 0..3 {
                let c = b.lever(i, j);
                ax -= c * phi[j].sin() * w[j] * w[j];
                az += c * phi[j].cos() * w[j] * w[j];
            }
            cp += b.segment_mass[i] * (jx * ax + jz * az);
        }
        angle_map().transpose() * cp
    }

    pub fn gravity(b: &Body, q: &Coordinates, g: f64) -> Coordinates {
        let phi = segment_angles(q);
        let mut gp = Vector4::zeros();
        gp[0] = g * b.body_mass;
        for (i, [_, jz]) in centre_jacobians_p(b, &phi).iter().enumerate() {
            gp += g * b.segment_mass[i] * jz;
        }
        angle_map().transpose() * gp
    }

    pub fn tip_generalized_force(b: &Body, q: &Coordinates, w: &Wrench) -> Coordinates {
        let phi = segment_angles(q);
        let mut jp = Matrix3x4::zeros();
        jp[(1, 0)] = 1.0;
        for j in 0..3 {
            let l = b.segment_length[j];
            jp[(0, j + 1)] = l * phi[j].cos();
            jp[(1, j + 1)] = l * phi[j].sin();
        }
        jp[(2, 3)] = 1.0;
        (jp * angle_map()).transpose() * Vector3::new(w.fx, w.fz, -w.my)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    /// The inertia of a capsule (cylinder of length `h`, hemispheres of radius `r` on its
    /// ends) about a perpendicular axis through its centre, summed over thin discs along
    /// its axis (`dm (rho^2/4 + s^2)`), independent of [`capsule_inertia`]'s formula.
    fn sliced_inertia(m: f64, h: f64, r: f64) -> f64 {
        let n = 200_000;
        let half = 0.5 * h + r;
        let ds = 2.0 * half / n as f64;
        let (mut volume, mut second) = (0.0, 0.0);
        for k in 0..n {
            let s = -half + (k as f64 + 0.5) * ds;
            let beyond = (s.abs() - 0.5 * h).max(0.0);
            let rho2 = r * r - beyond * beyond;
            let dv = std::f64::consts::PI * rho2 * ds;
            volume += dv;
            second += dv * (rho2 / 4.0 + s * s);
        }
        m * second / volume
    }

    #[test]
    fn capsule_inertia_numbers() {
        let b = Body::default();
        let r = b.segment_radius;
        // A sphere (length 2r) is 2/5 m r^2; a long capsule tends to a rod m L^2/12.
        assert!((capsule_inertia(1.0, 2.0, 1.0) - 0.4).abs() < 1e-12);
        let rod = capsule_inertia(1.0, 1000.0, 1e-3);
        assert!((rod / (1000.0f64.powi(2) / 12.0) - 1.0).abs() < 1e-5);
        // MuJoCo's fromto capsules (the default): the cylinder runs joint to joint.
        let i = b.segment_inertia();
        for (k, &inertia) in i.iter().enumerate() {
            let sliced = sliced_inertia(b.segment_mass[k], b.segment_length[k], r);
            assert!(
                (inertia / sliced - 1.0).abs() < 1e-8,
                "{k}: {inertia} vs {sliced}"
            );
        }
        // The numbers the README quotes.
        for (k, quoted) in [3.82e-5, 1.911e-5, 5.325e-6].into_iter().enumerate() {
            assert!((i[k] / quoted - 1.0).abs() < 1e-3, "{i:?}");
        }
        // Caps inside the joints: the cylinder is L - 2r long.
        let inside = Body {
            capsules: Capsules::WithinJoints,
            ..b
        };
        let i = inside.segment_inertia();
        for (k, &inertia) in i.iter().enumerate() {
            let sliced = sliced_inertia(b.segment_mass[k], b.segment_length[k] - 2.0 * r, r);
            assert!(
                (inertia / sliced - 1.0).abs() < 1e-8,
                "{k}: {inertia} vs {sliced}"
            );
        }
        for (k, quoted) in [2.13e-5, 1.065e-5, 2.42e-6].into_iter().enumerate() {
            assert!((i[k] / quoted - 1.0).abs() < 1e-3, "{i:?}");
        }
    }

    #[test]
    fn hip_angle_puts_tip_under_hip() {
        let b = Body::default();
        let q_hip = b.hip_angle_for_tip_under_hip(135.0 * DEG, 135.0 * DEG);
        assert!((q_hip / DEG - 36.39).abs() < 0.01, "{}", q_hip / DEG);
        let q = Vector4::new(0.1, q_hip, 135.0 * DEG, 135.0 * DEG);
        let (x, z) = b.joint_points(&q)[3];
        assert!(x.abs() < 1e-15 && z < 0.1);
    }

    fn pose() -> impl Strategy<Value = Coordinates> {
        (-1.0..1.0f64, -3.0..3.0f64, -3.0..4.0f64, -3.0..4.0f64)
            .prop_map(|(z, h, k, a)| Vector4::new(z, h, k, a))
    }

    /// A body with other masses and lengths than the defaults, so that the
    /// constants of [`Chain`] are tested beyond one parameter set.
    fn body() -> impl Strategy<Value = Body> {
        (
            0.05..1.0f64,
            0.01..0.2f64,
            0.01..0.2f64,
            0.005..0.1f64,
            0.03..0.1f64,
            0.03..0.1f64,
            0.025..0.06f64,
        )
            .prop_map(|(mb, m1, m2, m3, l1, l2, l3)| Body {
                body_mass: mb,
                segment_mass: [m1, m2, m3],
                segment_length: [l1, l2, l3],
                segment_radius: 0.01,
                capsules: Capsules::BeyondJoints,
            })
    }

    /// `|a - b|` below `tol` times the largest magnitude of the reference's terms.
    fn close(fast: &[f64], reference: &[f64], scale: f64, tol: f64) -> bool {
        fast.iter()
            .zip(reference)
            .all(|(a, b)| (a - b).abs() <= tol * scale)
    }

    proptest! {
        /// The fused evaluation ([`Chain`], what the dynamics use) against the
        /// straightforward formulation ([`reference`]), term by term, to 1e-12 of
        /// each term's scale (its largest entry; measured differences are a few
        /// 1e-16, rounding).
        #[test]
        fn fused_terms_match_the_reference(b in body(), q in pose(), qd in pose(),
                                           fx in -50.0..50.0f64, fz in -50.0..50.0f64, my in -2.0..2.0f64) {
            let qd = qd * 5.0;
            let w = Wrench { fx, fz, my };
            let e = b.chain().equations(&q, &qd, 9.81, &w);
            let m = reference::mass_matrix(&b, &q);
            prop_assert!(close(e.mass_matrix.as_slice(), m.as_slice(), m.amax(), 1e-12), "{} vs {}", e.mass_matrix, m);
            let c = reference::velocity_product(&b, &q, &qd);
            // The scale of c: its terms are m L^2 phid^2.
            let c_scale = b.total_mass() * 0.04 * qd.amax().powi(2) + 1e-300;
            prop_assert!(close(e.velocity_product.as_slice(), c.as_slice(), c_scale, 1e-12), "{} vs {}", e.velocity_product, c);
            let g = reference::gravity(&b, &q, 9.81);
            prop_assert!(close(e.gravity.as_slice(), g.as_slice(), g.amax(), 1e-12), "{} vs {}", e.gravity, g);
            let t = reference::tip_generalized_force(&b, &q, &w);
            let t_scale = fx.abs() + fz.abs() + my.abs();
            prop_assert!(close(e.tip_force.as_slice(), t.as_slice(), t_scale, 1e-12), "{} vs {}", e.tip_force, t);
            // The public functions are the fused ones.
            prop_assert_eq!(b.mass_matrix(&q), e.mass_matrix);
            prop_assert_eq!(b.velocity_product(&q, &qd), e.velocity_product);
            prop_assert_eq!(b.gravity(&q, 9.81), e.gravity);
            prop_assert_eq!(b.tip_generalized_force(&q, &w), e.tip_force);
            prop_assert!((b.tip_jacobian(&q).transpose() * Vector3::new(fx, fz, -my) - t).amax() == 0.0);
        }

        #[test]
        fn mass_matrix_is_symmetric_positive_definite(q in pose()) {
            let m = Body::default().mass_matrix(&q);
            prop_assert!((m - m.transpose()).norm() <= 1e-15 * m.norm());
            let eig = m.symmetric_eigen().eigenvalues;
            // The smallest eigenvalue is of the order of the foot's inertia.
            prop_assert!(eig.min() > 1e-7, "{eig}");
            prop_assert!(m.cholesky().is_some());
        }

        #[test]
        fn mass_matrix_is_the_kinetic_energy(q in pose(), qd in pose()) {
            let b = Body::default();
            let t = b.kinetic_energy(&q, &qd);
            let tm = 0.5 * (qd.transpose() * b.mass_matrix(&q) * qd)[0];
            prop_assert!((t - tm).abs() <= 1e-13 * (1.0 + t));
        }

        #[test]
        fn tip_jacobian_and_velocities_match_finite_differences(q in pose(), qd in pose()) {
            let b = Body::default();
            let eps = 1e-6;
            let tip = b.tip(&q, &qd);
            let plus = b.tip(&(q + qd * eps), &qd);
            let minus = b.tip(&(q - qd * eps), &qd);
            let fd = [(plus.x - minus.x), (plus.z - minus.z), (plus.pitch - minus.pitch)]
                .map(|d| d / (2.0 * eps));
            let scale = 1e-7 * (1.0 + qd.norm());
            prop_assert!((fd[0] - tip.vx).abs() < scale);
            prop_assert!((fd[1] - tip.vz).abs() < scale);
            prop_assert!((fd[2] - tip.pitch_rate).abs() < scale);
            let cp = b.segment_centres(&(q + qd * eps));
            let cm = b.segment_centres(&(q - qd * eps));
            let v = b.segment_centre_velocities(&q, &qd);
            for i in 0..3 {
                prop_assert!(((cp[i].0 - cm[i].0) / (2.0 * eps) - v[i].0).abs() < scale);
                prop_assert!(((cp[i].1 - cm[i].1) / (2.0 * eps) - v[i].1).abs() < scale);
            }
        }

        /// Virtual work: `Q . dq = Fx dx + Fz dz - My dpitch` for a small
        /// displacement, with the tip displacement from finite differences of
        /// the tip position (not from the Jacobian).
        #[test]
        fn tip_wrench_does_virtual_work(q in pose(), dq in pose(),
                                         fx in -50.0..50.0f64, fz in -50.0..50.0f64, my in -2.0..2.0f64) {
            let b = Body::default();
            let w = Wrench { fx, fz, my };
            let qf = b.tip_generalized_force(&q, &w);
            let eps = 1e-6;
            let p = b.tip(&(q + dq * eps), &dq);
            let m = b.tip(&(q - dq * eps), &dq);
            let work = (fx * (p.x - m.x) + fz * (p.z - m.z) - my * (p.pitch - m.pitch)) / (2.0 * eps);
            let scale = 1e-7 * (1.0 + fx.abs() + fz.abs() + my.abs()) * (1.0 + dq.norm());
            prop_assert!((qf.dot(&dq) - work).abs() < scale, "{} vs {}", qf.dot(&dq), work);
        }

        /// `G = dV/dq` by central differences of the potential energy.
        #[test]
        fn gravity_is_the_gradient_of_the_potential(q in pose()) {
            let b = Body::default();
            let g = b.gravity(&q, 9.81);
            for k in 0..4 {
                let mut e = Vector4::zeros();
                e[k] = 1e-6;
                let fd = (b.potential_energy(&(q + e), 9.81) - b.potential_energy(&(q - e), 9.81)) / 2e-6;
                prop_assert!((fd - g[k]).abs() < 1e-8, "{k}: {fd} vs {}", g[k]);
            }
        }
    }
}
