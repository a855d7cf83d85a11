//! The arm's geometry: the link table of fmus/manipulator/README.md, the end-effector (EE)
//! attachment, forward kinematics of the interface point, its Jacobian, analytic
//! inverse kinematics with workspace clamping, and the mapping between the
//! interface frame (the jumper's and the substrate's) and the robot's frame.
//!
//! Robot frame: planar, x forward, z up, moments about +y. Joint angles: `q0` from
//! the vertical (link 0 upright at 0, positive leaning towards +x), `q1` from the
//! horizontal (link 1 along +x at 0, positive towards +z), `q2` the wrist, relative
//! to link 1. The EE axis (from the wrist axis towards the foot tip) points at
//! `rot = q1 + q2`, measured like `q1` (from +x towards +z, a rotation about -y).
//!
//! The *interface point* is the foot tip: `ee.tip_length` along the EE axis from the
//! wrist axis (the EE's reference point). The EE's centre of mass is the rigid
//! offset `(cx_ee, cz_ee)` in the EE frame (x along the EE axis, z a quarter turn
//! towards +z from it), `R(rot) (cx_ee, cz_ee)` from the wrist axis.

use nalgebra::{Matrix3, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// One row of the link table: a rigid link with its own local origin (its joint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Length (m).
    pub length: f64,
    /// Centre of mass in the link's local frame (m).
    pub cx: f64,
    pub cz: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Iyy about the link's local origin (kg m2).
    pub inertia: f64,
}

/// The link table of fmus/manipulator/README.md in SI units: 0 upper arm, 1 forearm, 2 the
/// parallelogram's crank at the base, 3 and 4 its two rods.
pub const LINKS: [Link; 5] = [
    Link {
        length: 0.250,
        cx: 0.0,
        cz: 0.0737,
        mass: 0.1958,
        inertia: 67e-4,
    },
    Link {
        length: 0.250,
        cx: 0.1888,
        cz: 0.0,
        mass: 0.3075,
        inertia: 138e-4,
    },
    Link {
        length: 0.050,
        cx: 0.0,
        cz: 0.0,
        mass: 0.1148,
        inertia: 43e-4,
    },
    Link {
        length: 0.250,
        cx: 0.0,
        cz: 0.125,
        mass: 0.0668,
        inertia: 16e-4,
    },
    Link {
        length: 0.250,
        cx: 0.0,
        cz: 0.125,
        mass: 0.0668,
        inertia: 16e-4,
    },
];

/// The end-effector attachment: a small foot (40 g) on the wrist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attachment {
    /// Centre of mass along the EE axis from the wrist axis (m). Default 0.030 (mid-foot).
    pub cx: f64,
    /// Centre of mass perpendicular to the EE axis (m). Default 0.
    pub cz: f64,
    /// Mass (kg). Default 0.040.
    pub mass: f64,
    /// Iyy about the wrist axis (kg m2). Default 5.0e-5 (a 60 mm, 40 g foot:
    /// m L^2/12 + m (L/2)^2 = 4.8e-5, plus its mounting).
    pub inertia: f64,
    /// Distance of the interface point (the foot tip) from the wrist axis along the
    /// EE axis (m). Default 0.060: the substrate's 60 mm capsule foot mounted at its heel.
    pub tip_length: f64,
}

impl Default for Attachment {
    fn default() -> Self {
        Attachment {
            cx: 0.030,
            cz: 0.0,
            mass: 0.040,
            inertia: 5.0e-5,
            tip_length: 0.060,
        }
    }
}

/// The arm's inertial and geometric description (controller model or plant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    pub links: [Link; 5],
    pub ee: Attachment,
}

impl Default for Arm {
    fn default() -> Self {
        Arm {
            links: LINKS,
            ee: Attachment::default(),
        }
    }
}

/// A planar pose: position (m) and an angle (rad). In the robot frame the angle is
/// the EE axis `rot`; in the interface frame it is the foot's `pitch`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub x: f64,
    pub z: f64,
    pub angle: f64,
}

impl Pose {
    pub fn new(x: f64, z: f64, angle: f64) -> Self {
        Pose { x, z, angle }
    }
    fn vector(&self) -> Vector3<f64> {
        Vector3::new(self.x, self.z, self.angle)
    }
    fn from_vector(v: &Vector3<f64>) -> Self {
        Pose::new(v[0], v[1], v[2])
    }
}

/// A planar wrench: force (N) and the moment about +y (N m). Increasing `rot` (or
/// `pitch`) is a rotation about -y, so the generalized force conjugate to it is `-my`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    pub fx: f64,
    pub fz: f64,
    pub my: f64,
}

/// Joint ranges (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointRanges {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

const DEG: f64 = PI / 180.0;

impl Default for JointRanges {
    /// Shoulder and elbow +-40 deg (so |q0 + q1| <= 80 deg keeps the parallelogram
    /// away from folding flat at 90 deg, where the Jacobian is singular); wrist
    /// -150..+30 deg (the foot hangs down at q2 = -90 deg with link 1 horizontal).
    fn default() -> Self {
        JointRanges {
            min: [-40.0 * DEG, -40.0 * DEG, -150.0 * DEG],
            max: [40.0 * DEG, 40.0 * DEG, 30.0 * DEG],
        }
    }
}

impl JointRanges {
    pub fn clamp(&self, q: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| q[i].clamp(self.min[i], self.max[i]))
    }
    pub fn contains(&self, q: &Vector3<f64>, tolerance: f64) -> bool {
        (0..3).all(|i| q[i] >= self.min[i] - tolerance && q[i] <= self.max[i] + tolerance)
    }
    /// The largest |q0 + q1| in the box: the parallelogram folds flat at 90 deg.
    pub fn max_parallelogram_angle(&self) -> f64 {
        (self.min[0] + self.min[1])
            .abs()
            .max((self.max[0] + self.max[1]).abs())
    }
}

/// Wraps an angle into (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let r = a.rem_euclid(2.0 * PI);
    if r > PI { r - 2.0 * PI } else { r }
}

/// Weight of the angle error against the position error (m per rad) when an
/// unreachable target is projected on the workspace: 1 rad counts as 50 mm.
pub const ANGLE_SCALE: f64 = 0.05;

/// Below this |cos(q0 + q1)| the Jacobian counts as singular (the parallelogram flat).
pub const SINGULAR_COS: f64 = 1e-6;

/// The result of inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// Joint angles (rad) and rates (rad/s).
    pub q: Vector3<f64>,
    pub qd: Vector3<f64>,
    /// True when the target was unreachable (outside the joint ranges, out of reach,
    /// or at the singularity) and was replaced by the nearest reachable pose.
    pub clamped: bool,
}

impl Arm {
    /// The wrist axis (end of link 1), robot frame (m).
    pub fn wrist(&self, q: &Vector3<f64>) -> (f64, f64) {
        let (l0, l1) = (self.links[0].length, self.links[1].length);
        (
            l1 * q[1].cos() + l0 * q[0].sin(),
            l0 * q[0].cos() + l1 * q[1].sin(),
        )
    }

    /// Pose of the interface point (foot tip) and the EE axis angle, robot frame.
    pub fn interface_pose(&self, q: &Vector3<f64>) -> Pose {
        let (wx, wz) = self.wrist(q);
        let rot = q[1] + q[2];
        let t = self.ee.tip_length;
        Pose::new(wx + t * rot.cos(), wz + t * rot.sin(), rot)
    }

    /// `d(x, z, rot)/dq` of the interface point.
    pub fn jacobian(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let (l0, l1, t) = (
            self.links[0].length,
            self.links[1].length,
            self.ee.tip_length,
        );
        let rot = q[1] + q[2];
        let (s0, c0, s1, c1, sr, cr) = (
            q[0].sin(),
            q[0].cos(),
            q[1].sin(),
            q[1].cos(),
            rot.sin(),
            rot.cos(),
        );
        Matrix3::new(
            l0 * c0,
            -l1 * s1 - t * sr,
            -t * sr, //
            -l0 * s0,
            l1 * c1 + t * cr,
            t * cr, //
            0.0,
            1.0,
            1.0,
        )
    }

    /// Pose rate of the interface point, robot frame.
    pub fn interface_rate(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Pose {
        Pose::from_vector(&(self.jacobian(q) * qd))
    }

    /// Centre of mass (x, z) and rotation of links 0..4 and the EE, robot frame: the
    /// list of fmus/manipulator/README.md, with the EE as the rigid offset `R(rot) (cx_ee, cz_ee)`.
    pub fn centres_of_mass(&self, q: &Vector3<f64>) -> [(f64, f64, f64); 6] {
        let l = &self.links;
        let (s0, c0, s1, c1) = (q[0].sin(), q[0].cos(), q[1].sin(), q[1].cos());
        let (l0, l2) = (l[0].length, l[2].length);
        let (wx, wz) = self.wrist(q);
        let rot = q[1] + q[2];
        let (a, b) = (self.ee.cx, self.ee.cz);
        [
            (-l[0].cz * s0, l[0].cz * c0, q[0]),
            (l[1].cx * c1 + l0 * s0, l0 * c0 + l[1].cx * s1, q[1]),
            // The crank: the published model puts its centre of mass on the base axis; a cz2 would sit
            // a quarter turn from its axis, like the EE's cz.
            (-l[2].cz * s1, l[2].cz * c1, q[1]),
            (l2 * c1 - l[3].cz * s0, l[3].cz * c0 - l2 * s1, q[0]),
            (-l2 * c1 - l[4].cz * s0, l[4].cz * c0 + l2 * s1, q[0]),
            (
                wx + a * rot.cos() - b * rot.sin(),
                wz + a * rot.sin() + b * rot.cos(),
                rot,
            ),
        ]
    }

    /// Analytic inverse kinematics of a robot-frame target pose and its rate, on the
    /// parallelogram branch (|q0 + q1| < 90 deg). An unreachable target (out of reach,
    /// outside `ranges`, or singular) is replaced by the nearest reachable pose (a
    /// box-constrained least-squares projection, position in m and angle weighted by
    /// [`ANGLE_SCALE`]) and flagged; the rates then follow the free joints. Never NaN
    /// for finite input.
    pub fn inverse(&self, target: &Pose, rate: &Pose, ranges: &JointRanges) -> Solution {
        let (l0, l1, t) = (
            self.links[0].length,
            self.links[1].length,
            self.ee.tip_length,
        );
        let rot = target.angle;
        let (wx, wz) = (target.x - t * rot.cos(), target.z - t * rot.sin());
        let s = (wx * wx + wz * wz - l0 * l0 - l1 * l1) / (2.0 * l0 * l1);
        let reachable = s.abs() <= 1.0;
        let beta = s.clamp(-1.0, 1.0).asin();
        let (a, b) = (l0 + l1 * beta.sin(), l1 * beta.cos());
        let q0 = wrap(wx.atan2(wz) - b.atan2(a));
        let q1 = wrap(beta - q0);
        let mid2 = 0.5 * (ranges.min[2] + ranges.max[2]);
        let q2 = mid2 + wrap(rot - q1 - mid2);
        let q = Vector3::new(q0, q1, q2);
        let ok = reachable
            && q.iter().all(|x| x.is_finite())
            && ranges.contains(&q, 1e-12)
            && beta.cos() > SINGULAR_COS;
        if ok {
            let j = self.jacobian(&q);
            let qd = j
                .lu()
                .solve(&rate.vector())
                .filter(|v| v.iter().all(|x| x.is_finite()))
                .unwrap_or_else(Vector3::zeros);
            return Solution {
                q: ranges.clamp(&q),
                qd,
                clamped: false,
            };
        }
        let start = if q.iter().all(|x| x.is_finite()) {
            q
        } else {
            Vector3::from_fn(|i, _| 0.5 * (ranges.min[i] + ranges.max[i]))
        };
        let q = self.project(target, ranges, &start);
        let qd = self.constrained_rates(&q, rate, ranges);
        Solution {
            q,
            qd,
            clamped: true,
        }
    }

    /// Weighted pose error `target - pose(q)` (angle wrapped and scaled).
    fn pose_error(&self, target: &Pose, q: &Vector3<f64>) -> Vector3<f64> {
        let p = self.interface_pose(q);
        Vector3::new(
            target.x - p.x,
            target.z - p.z,
            ANGLE_SCALE * wrap(target.angle - p.angle),
        )
    }

    fn weighted_jacobian(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let mut j = self.jacobian(q);
        for c in 0..3 {
            j[(2, c)] *= ANGLE_SCALE;
        }
        j
    }

    /// Joints at a bound that the descent direction `g` pushes outwards.
    fn active_set(q: &Vector3<f64>, g: &Vector3<f64>, ranges: &JointRanges) -> [bool; 3] {
        std::array::from_fn(|i| {
            (q[i] <= ranges.min[i] + 1e-12 && g[i] < 0.0)
                || (q[i] >= ranges.max[i] - 1e-12 && g[i] > 0.0)
        })
    }

    /// Gradient of half the weighted squared pose error.
    fn error_gradient(&self, target: &Pose, q: &Vector3<f64>) -> Vector3<f64> {
        -(self.weighted_jacobian(q).transpose() * self.pose_error(target, q))
    }

    /// Box-constrained damped Newton from `start` (clamped into the box first): the
    /// Hessian by central differences of the analytic gradient (the residual of an
    /// unreachable target is large, so Gauss-Newton alone converges slowly), joints at
    /// a bound that the gradient pushes outwards held, damping raised until the
    /// reduced Hessian is positive definite and the step lowers the error.
    fn project(&self, target: &Pose, ranges: &JointRanges, start: &Vector3<f64>) -> Vector3<f64> {
        let mut q = ranges.clamp(start);
        let mut cost = self.pose_error(target, &q).norm_squared();
        for _ in 0..100 {
            let g = self.error_gradient(target, &q);
            let h = 1e-6;
            let mut hess = Matrix3::from_fn(|r, c| {
                let dq = Vector3::ith(c, h);
                (self.error_gradient(target, &(q + dq))[r]
                    - self.error_gradient(target, &(q - dq))[r])
                    / (2.0 * h)
            });
            hess = (hess + hess.transpose()) * 0.5;
            let fixed = Self::active_set(&q, &-g, ranges);
            let mut rhs = -g;
            for i in 0..3 {
                if fixed[i] {
                    for k in 0..3 {
                        hess[(i, k)] = 0.0;
                        hess[(k, i)] = 0.0;
                    }
                    hess[(i, i)] = 1.0;
                    rhs[i] = 0.0;
                }
            }
            if rhs.norm() < 1e-15 {
                break;
            }
            let scale = hess.diagonal().abs().max().max(1e-12);
            let mut lambda = 0.0;
            let mut improved = false;
            for _ in 0..60 {
                let damped = hess + Matrix3::identity() * (lambda * scale);
                if let Some(step) = damped.cholesky().map(|c| c.solve(&rhs)) {
                    let trial = ranges.clamp(&(q + step));
                    let c = self.pose_error(target, &trial).norm_squared();
                    if c.is_finite() && c < cost {
                        improved = cost - c > 1e-28 && (trial - q).norm() > 1e-15;
                        q = trial;
                        cost = c;
                        break;
                    }
                }
                lambda = if lambda == 0.0 { 1e-9 } else { lambda * 4.0 };
            }
            if !improved {
                break;
            }
        }
        self.polish(target, ranges, q, cost)
    }

    /// Finishes the Newton search with a coordinate search inside the box: a Newton
    /// step clamped at a bound can stall at a corner that is not the nearest pose
    /// (a joint held at its bound while the error still falls inwards). Each joint
    /// tries moves of 1 down to 1e-6 rad both ways, keeps the best that lowers the
    /// error, until none does.
    fn polish(
        &self,
        target: &Pose,
        ranges: &JointRanges,
        mut q: Vector3<f64>,
        mut cost: f64,
    ) -> Vector3<f64> {
        for _ in 0..1000 {
            let mut moved = false;
            for i in 0..3 {
                let mut best = (cost, q);
                for step in [1.0, 0.3, 0.1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6] {
                    for sign in [-1.0, 1.0] {
                        let mut trial = q;
                        trial[i] += sign * step;
                        let trial = ranges.clamp(&trial);
                        let c = self.pose_error(target, &trial).norm_squared();
                        if c < best.0 {
                            best = (c, trial);
                        }
                    }
                }
                if best.0 < cost {
                    (cost, q) = best;
                    moved = true;
                }
            }
            if !moved {
                break;
            }
        }
        q
    }

    /// Least-squares joint rates for a pose rate with the joints at a bound that the
    /// rate would push outwards held still.
    fn constrained_rates(
        &self,
        q: &Vector3<f64>,
        rate: &Pose,
        ranges: &JointRanges,
    ) -> Vector3<f64> {
        let mut v = rate.vector();
        v[2] *= ANGLE_SCALE;
        let j = self.weighted_jacobian(q);
        let mut fixed = [false; 3];
        let mut qd = Vector3::zeros();
        for _ in 0..4 {
            let mut h = j.transpose() * j;
            let mut rhs = j.transpose() * v;
            for i in 0..3 {
                if fixed[i] {
                    for k in 0..3 {
                        h[(i, k)] = 0.0;
                        h[(k, i)] = 0.0;
                    }
                    h[(i, i)] = 1.0;
                    rhs[i] = 0.0;
                }
            }
            let scale = h.diagonal().max().max(1e-12);
            qd = (h + Matrix3::identity() * (1e-10 * scale))
                .lu()
                .solve(&rhs)
                .filter(|x| x.iter().all(|y| y.is_finite()))
                .unwrap_or_else(Vector3::zeros);
            let outward = Self::active_set(q, &qd, ranges);
            let mut changed = false;
            for i in 0..3 {
                if outward[i] && !fixed[i] {
                    fixed[i] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        qd
    }
}

/// Where the interface frame (the jumper's and the substrate's world) sits in the
/// robot's frame: `p_robot = offset + R(angle) p_interface`, with `R` a rotation
/// from +x towards +z. Orientation: the interface carries the foot's `pitch`
/// (direction from heel to tip, from -z towards +x, the jumper's phi3), the robot the
/// EE axis `rot` (wrist to tip, from +x towards +z): `rot = pitch - pi/2 + angle`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMap {
    /// Robot-frame position of the interface origin (m).
    pub x: f64,
    pub z: f64,
    /// Rotation of the interface axes in the robot frame (rad, from +x towards +z).
    pub angle: f64,
}

impl Default for FrameMap {
    /// The interface origin at the foot tip with the shoulder and elbow at 0 (link 0
    /// upright, link 1 horizontal: the middle of their ranges, farthest from the
    /// singularity) and the foot hanging vertically: (0.25, 0.25 - 0.06) m.
    fn default() -> Self {
        FrameMap {
            x: LINKS[1].length,
            z: LINKS[0].length - Attachment::default().tip_length,
            angle: 0.0,
        }
    }
}

impl FrameMap {
    fn rotate(&self, x: f64, z: f64, angle: f64) -> (f64, f64) {
        let (s, c) = angle.sin_cos();
        (c * x - s * z, s * x + c * z)
    }
    /// Interface pose (x, z, pitch) -> robot pose (x, z, rot).
    pub fn pose_to_robot(&self, p: &Pose) -> Pose {
        let (x, z) = self.rotate(p.x, p.z, self.angle);
        Pose::new(self.x + x, self.z + z, p.angle - FRAC_PI_2 + self.angle)
    }
    /// Robot pose -> interface pose; the pitch is wrapped into (-pi, pi].
    pub fn pose_to_interface(&self, p: &Pose) -> Pose {
        let (x, z) = self.rotate(p.x - self.x, p.z - self.z, -self.angle);
        Pose::new(x, z, wrap(p.angle + FRAC_PI_2 - self.angle))
    }
    /// Interface pose rate -> robot pose rate (angle rates are equal).
    pub fn rate_to_robot(&self, v: &Pose) -> Pose {
        let (x, z) = self.rotate(v.x, v.z, self.angle);
        Pose::new(x, z, v.angle)
    }
    pub fn rate_to_interface(&self, v: &Pose) -> Pose {
        let (x, z) = self.rotate(v.x, v.z, -self.angle);
        Pose::new(x, z, v.angle)
    }
    /// A wrench's force rotates with the frame; a moment about +y does not change.
    pub fn wrench_to_robot(&self, w: &Wrench) -> Wrench {
        let (fx, fz) = self.rotate(w.fx, w.fz, self.angle);
        Wrench { fx, fz, my: w.my }
    }
    pub fn wrench_to_interface(&self, w: &Wrench) -> Wrench {
        let (fx, fz) = self.rotate(w.fx, w.fz, -self.angle);
        Wrench { fx, fz, my: w.my }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_interface_origin_is_the_middle_pose() {
        let arm = Arm::default();
        let r = JointRanges::default();
        let target = FrameMap::default().pose_to_robot(&Pose::default());
        let s = arm.inverse(&target, &Pose::default(), &r);
        assert!(!s.clamped);
        assert!(
            (s.q - Vector3::new(0.0, 0.0, -FRAC_PI_2)).norm() < 1e-12,
            "{}",
            s.q
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let arm = Arm::default();
        let q = Vector3::new(0.2, -0.3, -1.2);
        let j = arm.jacobian(&q);
        let h = 1e-6;
        for c in 0..3 {
            let mut dq = Vector3::zeros();
            dq[c] = h;
            let (p, m) = (arm.interface_pose(&(q + dq)), arm.interface_pose(&(q - dq)));
            let fd = Vector3::new(p.x - m.x, p.z - m.z, p.angle - m.angle) / (2.0 * h);
            assert!((fd - j.column(c)).norm() < 1e-8, "column {c}");
        }
    }

    #[test]
    fn frame_map_round_trips() {
        let f = FrameMap {
            x: 0.2,
            z: 0.1,
            angle: 0.3,
        };
        let p = Pose::new(0.01, -0.02, 0.4);
        let back = f.pose_to_interface(&f.pose_to_robot(&p));
        assert!((back.x - p.x).abs() < 1e-15 && (back.z - p.z).abs() < 1e-15);
        assert!((back.angle - p.angle).abs() < 1e-15);
        // A foot pointing straight down (pitch 0) is an EE axis at -90 deg + angle.
        assert!((f.pose_to_robot(&Pose::default()).angle - (0.3 - FRAC_PI_2)).abs() < 1e-15);
    }
}
