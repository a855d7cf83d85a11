//! The rig's joint controller: a PD law on the joint acceleration and computed
//! torque from the published model, divided by the gear ratios at the motors and clipped
//! to the motor torque limits.
//!
//! `qdd_cmd = qdd_target + Kp (q_t - q) + Kd (qd_t - qd) + Ki int (q_t - q) dt`,
//! `tau = M(q) qdd_cmd + G(q) + D(qd)` (`Ki` = 0 by default: the rig's PD law)
//! with `q`, `qd` the encoder readings and velocity estimate. With the model equal to
//! the plant and no delay the error obeys `e'' + Kd e' + Kp e = 0`: with
//! `Kp = wn^2`, `Kd = 2 wn` it is critically damped at `wn`. The interface carries no
//! target acceleration, so `qdd_target = 0` (the rate feed-forward `Kd qd_t` tracks
//! constant rates without error; an acceleration `a` leaves `a / Kp`).

use nalgebra::Vector3;
use std::f64::consts::PI;

use crate::dynamics::Dynamics;

/// Default natural frequency of the error dynamics per joint (Hz): 30 Hz for the
/// shoulder and the elbow, 100 Hz for the wrist. Computed torque makes a joint's
/// stiffness against an outside load `Kp M_jj`; the wrist carries only the foot
/// attachment (`I_ee` = 5e-5 kg m2), so at 30 Hz it would be 1.8 N m/rad and the
/// push-off's contact moment (about 1 N m) would turn the foot by some 30 deg (the
/// reverse-haptics jump measured 0.5 rad). At 100 Hz it is 20 N m/rad (3 deg per
/// N m); higher, the loop nears the 250 Hz encoder-velocity filter and the
/// quantised velocity's noise (at 150 Hz a 0.01 rad step no longer settles to 2 %).
pub const NATURAL_FREQUENCY: [f64; 3] = [30.0, 30.0, 100.0];

/// Default `Kp = (2 pi f_n)^2` (1/s2) of joint `i`.
pub fn default_kp(i: usize) -> f64 {
    (2.0 * PI * NATURAL_FREQUENCY[i]).powi(2)
}

/// Default `Kd = 2 (2 pi f_n)` (1/s) of joint `i`: critical damping.
pub fn default_kd(i: usize) -> f64 {
    2.0 * 2.0 * PI * NATURAL_FREQUENCY[i]
}

/// The controller's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controller {
    /// The controller's model of the arm (may differ from the plant).
    pub model: Dynamics,
    /// Per joint (1/s2 and 1/s).
    pub kp: Vector3<f64>,
    pub kd: Vector3<f64>,
    /// Integral gains (1/s3), 0 by default: the published rig is PD. A quasi-static
    /// task (the probe) uses them to hold the pose against the load.
    pub ki: Vector3<f64>,
    /// Gear ratios (30, 30, 1).
    pub gear: Vector3<f64>,
    /// Motor torque limits (N m at the motors, symmetric).
    pub motor_limit: Vector3<f64>,
}

/// One control tick's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Commanded joint acceleration (rad/s2).
    pub qdd: Vector3<f64>,
    /// Model torque at the joints, before the motor limits (N m).
    pub joint_torque: Vector3<f64>,
    /// Motor torques after the limits (N m).
    pub motor_torque: Vector3<f64>,
    /// Whether a motor hit its limit.
    pub saturated: bool,
}

impl Controller {
    /// The command for measured `q`, `qd`, a target joint state and the integral of
    /// the position error (rad s).
    pub fn command(
        &self,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
        q_target: &Vector3<f64>,
        qd_target: &Vector3<f64>,
        error_integral: &Vector3<f64>,
    ) -> Command {
        let qdd = self.kp.component_mul(&(q_target - q))
            + self.kd.component_mul(&(qd_target - qd))
            + self.ki.component_mul(error_integral);
        let rest = self.model.mass_matrix(q) * qdd + self.model.gravity_torque(q);
        let joint_torque = rest + self.model.drag.bounded(qd, &rest);
        let wanted = joint_torque.component_div(&self.gear);
        let motor_torque =
            Vector3::from_fn(|i, _| wanted[i].clamp(-self.motor_limit[i], self.motor_limit[i]));
        Command {
            qdd,
            joint_torque,
            saturated: motor_torque != wanted,
            motor_torque,
        }
    }
}
