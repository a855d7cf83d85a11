//! The whole rig in time: the plant integrated in fine RK4 steps with the motor
//! torques held between control ticks (zero-order hold), and at each tick the
//! encoders and the force/torque sensor sampled and the controller run.
//!
//! Ticks fall at `start + k T` (`T = 1 / control_rate`) whatever the communication
//! steps are: a step from `t` to `t + h` runs the ticks with `t_k < t + h - 1e-9 T`
//! and integrates the plant between them; a tick due at `t + h` (within 1e-9 T) runs
//! at the start of the next step, with that step's inputs. The tick counter is part
//! of the state, so partial control periods carry over and a rollback repeats exactly.

use nalgebra::Vector3;

use crate::control::{Command, Controller};
use crate::dynamics::{JointState, Plant, PlantInertia};
use crate::kinematics::{FrameMap, JointRanges, Pose, Solution, Wrench, wrap};
use crate::sensors::{
    Adc, Attached, BesselLowPass, Compensation, Encoder, VelocityFilter, wrench_from_sensor,
    wrench_to_sensor,
};
use fmu_kit::{StateError, StateReader, StateWriter};

/// Everything constant during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rig {
    pub controller: Controller,
    pub plant: Plant,
    pub ranges: JointRanges,
    pub frame: FrameMap,
    pub encoders: [Encoder; 3],
    pub velocity_filter: VelocityFilter,
    /// ADC channels of the sensor's fx, fz (force) and my (moment).
    pub adc: [Adc; 3],
    /// What the unloaded transducer reads (sensor frame): removed by zeroing.
    pub ft_bias: Wrench,
    /// The foot attachment beyond the transducer, whose weight and inertia it reads
    /// too, and what the rig removes of them before the filter.
    pub ft_attached: Attached,
    pub ft_compensation: Compensation,
    pub ft_filter: BesselLowPass,
    /// Control period `T` (s).
    pub control_period: f64,
    /// Largest plant RK4 step (s).
    pub internal_step: f64,
    /// Contact detection for the tracking statistics: the filtered sensed force
    /// magnitude above this (N).
    pub contact_threshold: f64,
}

/// Tracking statistics over the control ticks in contact (the filtered sensed force
/// magnitude `hypot(fx, fz)` above [`Rig::contact_threshold`]). Each tick stands for
/// the control period that follows it (left rectangle rule), so after `n` whole
/// periods the statistics cover exactly the ticks `0..n`. The errors are those of
/// the plant's tip at the tick against the wanted (unclamped) target pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tracking {
    /// Whether the last tick was in contact.
    pub in_contact: bool,
    /// Ticks in contact.
    pub contact_ticks: u64,
    /// Largest position error (m) and |angle error| (rad) at a tick in contact.
    pub peak_position: f64,
    pub peak_angle: f64,
    /// Sums over the ticks in contact of the squared errors (m2, rad2).
    pub sum_sq_position: f64,
    pub sum_sq_angle: f64,
}

impl Tracking {
    /// Time in contact (s) for a control period `t`.
    pub fn contact_time(&self, t: f64) -> f64 {
        self.contact_ticks as f64 * t
    }
    /// RMS position error over the contact time (m); 0 before any contact. With equal
    /// periods the time weighting is the plain mean over the ticks.
    pub fn rms_position(&self) -> f64 {
        self.rms(self.sum_sq_position)
    }
    /// RMS angle error over the contact time (rad).
    pub fn rms_angle(&self) -> f64 {
        self.rms(self.sum_sq_angle)
    }
    fn rms(&self, sum: f64) -> f64 {
        if self.contact_ticks == 0 {
            0.0
        } else {
            (sum / self.contact_ticks as f64).sqrt()
        }
    }
}

/// Everything that changes: saved with the FMU state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigState {
    pub plant: JointState,
    /// Time of tick 0 (s) and the index of the next tick.
    pub start_time: f64,
    pub next_tick: u64,
    /// The last tick's command; its motor torques are held until the next tick.
    pub command: Command,
    /// Encoder readings (rad) and velocity estimates (rad/s) of the last tick.
    pub encoder: Vector3<f64>,
    pub velocity: Vector3<f64>,
    /// Integral of the joints' position error (rad s), for the optional `Ki`; it
    /// stops integrating while a motor is at its limit (no wind-up).
    pub error_integral: Vector3<f64>,
    /// Zeroing offset: the unloaded transducer's ADC reading, per axis (the
    /// attachment's weight in the start pose included).
    pub ft_offset: [f64; 3],
    /// The compensation's model of the attachment's load at zeroing (sensor frame):
    /// the compensation removes its load now minus this.
    pub ft_reference: [f64; 3],
    /// Last sample, zeroed (sensor frame), and the filter's states and outputs.
    pub ft_raw: [f64; 3],
    pub ft_filter: [[f64; 4]; 3],
    pub ft_filtered: [f64; 3],
    /// Ticks with a motor at its limit.
    pub saturation_ticks: u64,
    pub tracking: Tracking,
}

fn wrench_array(w: &Wrench) -> [f64; 3] {
    [w.fx, w.fz, w.my]
}

fn array_wrench(a: &[f64; 3]) -> Wrench {
    Wrench {
        fx: a[0],
        fz: a[1],
        my: a[2],
    }
}

impl Rig {
    /// The target joint state for an interface-frame target pose and rate.
    pub fn target(&self, pose: &Pose, rate: &Pose) -> Solution {
        let p = self.frame.pose_to_robot(pose);
        let v = self.frame.rate_to_robot(rate);
        self.controller.model.arm.inverse(&p, &v, &self.ranges)
    }

    fn read_encoders(&self, q: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.encoders[i].read(q[i]))
    }

    /// The zeroed ADC sample of the transducer carrying `contact` (robot frame, at the
    /// interface point) and the attachment with the plant at `x` accelerating at `qdd`.
    fn ft_sample(
        &self,
        x: &JointState,
        qdd: &Vector3<f64>,
        contact: &Wrench,
        offset: &[f64; 3],
    ) -> [f64; 3] {
        let arm = &self.plant.dynamics.arm;
        let w = wrench_array(&wrench_to_sensor(arm, &x.q, contact));
        let b = wrench_array(&self.ft_bias);
        let own = wrench_array(&self.attached_load(x, qdd));
        std::array::from_fn(|i| self.adc[i].read(w[i] + b[i] + own[i]) - offset[i])
    }

    /// The attachment's own load on the transducer with the plant at `x` accelerating
    /// at `qdd` (sensor frame).
    fn attached_load(&self, x: &JointState, qdd: &Vector3<f64>) -> Wrench {
        let d = &self.plant.dynamics;
        self.ft_attached.load(&d.arm, &x.q, &x.qd, qdd, d.gravity)
    }

    /// The attachment's weight as the compensation's model predicts it at the encoder
    /// pose (sensor frame); nothing without a compensation.
    fn predicted_weight(&self, encoder: &Vector3<f64>) -> [f64; 3] {
        if self.ft_compensation == Compensation::None {
            return [0.0; 3];
        }
        let m = &self.controller.model;
        let zero = Vector3::zeros();
        wrench_array(
            &self
                .ft_attached
                .load(&m.arm, encoder, &zero, &zero, m.gravity),
        )
    }

    /// The zeroed sample less the compensation: what the filter gets. The compensation
    /// removes the attachment's load as the rig predicts it from its own knowledge
    /// (the controller's model at the encoder pose), less the weight it was zeroed
    /// with. For the inertia it takes the velocity estimate and the acceleration the
    /// model gives for the motor torques and the last sensed wrench. Not the
    /// commanded acceleration: the servo commands one made of quantised encoder
    /// errors (at the wrist, 1.5 mrad a count), and in contact the arm does not follow
    /// it, so `m a_commanded` is the dither and the contact's reaction, not the
    /// attachment's load.
    fn compensated(&self, s: &RigState) -> [f64; 3] {
        let p = match self.ft_compensation {
            Compensation::None => return s.ft_raw,
            Compensation::Gravity => self.predicted_weight(&s.encoder),
            Compensation::GravityAndInertia => {
                let m = &self.controller.model;
                let sensed = wrench_from_sensor(&m.arm, &s.encoder, &array_wrench(&s.ft_filtered));
                let model = Plant {
                    dynamics: *m,
                    gear: self.controller.gear,
                    inertia: PlantInertia::Simplified,
                };
                let x = JointState {
                    q: s.encoder,
                    qd: s.velocity,
                };
                let qdd = model.acceleration(&x, &s.command.motor_torque, &sensed);
                wrench_array(&self.ft_attached.load(
                    &m.arm,
                    &s.encoder,
                    &s.velocity,
                    &qdd,
                    m.gravity,
                ))
            }
        };
        std::array::from_fn(|i| s.ft_raw[i] - (p[i] - s.ft_reference[i]))
    }

    /// The arm at rest at `q` at time `start`, the sensor zeroed unloaded (as the rig
    /// does before an experiment) and then reading `contact` (interface frame), its
    /// filter settled there, and tick 0 run against the target `q` at rest; tick 0's
    /// tracking sample is against `wanted` (interface frame).
    pub fn start(&self, q: &Vector3<f64>, wanted: &Pose, contact: &Wrench, start: f64) -> RigState {
        let rest = JointState {
            q: *q,
            qd: Vector3::zeros(),
        };
        let zero = Vector3::zeros();
        // Zeroed unloaded: the bias and the attachment's weight in this pose.
        let unloaded = wrench_array(&self.attached_load(&rest, &zero));
        let bias = wrench_array(&self.ft_bias);
        let offset = std::array::from_fn(|i| self.adc[i].read(bias[i] + unloaded[i]));
        let contact = self.frame.wrench_to_robot(contact);
        let raw = self.ft_sample(&rest, &zero, &contact, &offset);
        let encoder = self.read_encoders(q);
        let velocity = Vector3::zeros();
        let command =
            self.controller
                .command(&encoder, &velocity, q, &Vector3::zeros(), &Vector3::zeros());
        // The compensation's reference: its model of the weight it was zeroed with.
        let reference = self.predicted_weight(&encoder);
        let mut s = RigState {
            plant: rest,
            start_time: start,
            next_tick: 1,
            saturation_ticks: command.saturated as u64,
            command,
            encoder,
            velocity,
            error_integral: Vector3::zeros(),
            ft_offset: offset,
            ft_reference: reference,
            ft_raw: raw,
            ft_filter: [[0.0; 4]; 3],
            ft_filtered: raw,
            tracking: Tracking::default(),
        };
        // The filter settled on the start's compensated reading.
        let settled = self.compensated(&s);
        s.ft_filter = std::array::from_fn(|i| self.ft_filter.steady(settled[i]));
        s.ft_filtered = settled;
        self.track(&mut s, wanted);
        s
    }

    /// The tip's position error (m) and angle error (rad) against `wanted` (interface
    /// frame) with the plant at `q`.
    pub fn tracking_errors(&self, q: &Vector3<f64>, wanted: &Pose) -> (f64, f64) {
        let p = self
            .frame
            .pose_to_interface(&self.plant.dynamics.arm.interface_pose(q));
        (
            (wanted.x - p.x).hypot(wanted.z - p.z),
            wrap(wanted.angle - p.angle),
        )
    }

    /// The tracking statistics' sample of a tick (after its sensor sample).
    fn track(&self, s: &mut RigState, wanted: &Pose) {
        let f = s.ft_filtered[0].hypot(s.ft_filtered[1]);
        let k = &mut s.tracking;
        k.in_contact = f > self.contact_threshold;
        if k.in_contact {
            let (e, a) = self.tracking_errors(&s.plant.q, wanted);
            k.contact_ticks += 1;
            k.peak_position = k.peak_position.max(e);
            k.peak_angle = k.peak_angle.max(a.abs());
            k.sum_sq_position += e * e;
            k.sum_sq_angle += a * a;
        }
    }

    /// One control tick at the plant's current state; `wanted` is the target pose
    /// (interface frame) for the tracking statistics.
    pub fn tick(&self, s: &mut RigState, target: &Solution, wanted: &Pose, contact: &Wrench) {
        let reading = self.read_encoders(&s.plant.q);
        let t = self.control_period;
        s.velocity = Vector3::from_fn(|i, _| {
            self.velocity_filter
                .update(s.encoder[i], reading[i], s.velocity[i], t)
        });
        s.encoder = reading;
        if !s.command.saturated {
            s.error_integral += (target.q - s.encoder) * t;
        }
        s.command = self.controller.command(
            &s.encoder,
            &s.velocity,
            &target.q,
            &target.qd,
            &s.error_integral,
        );
        if s.command.saturated {
            s.saturation_ticks = s.saturation_ticks.saturating_add(1);
        }
        // The plant's acceleration under the new torques: what the attachment feels.
        // (Without an attachment the transducer reads the contact alone: no acceleration.)
        let qdd = if self.ft_attached.is_none() {
            Vector3::zeros()
        } else {
            self.plant
                .acceleration(&s.plant, &s.command.motor_torque, contact)
        };
        s.ft_raw = self.ft_sample(&s.plant, &qdd, contact, &s.ft_offset);
        let input = self.compensated(s);
        for (i, x) in input.into_iter().enumerate() {
            s.ft_filtered[i] = self.ft_filter.step(&mut s.ft_filter[i], x);
        }
        self.track(s, wanted);
    }

    fn integrate(&self, s: &mut RigState, contact: &Wrench, duration: f64) {
        s.plant = self.plant.advance(
            &s.plant,
            &s.command.motor_torque,
            contact,
            duration,
            self.internal_step,
        );
    }

    /// Advances from `time` to `time + step` with the target (joint state, and the
    /// wanted pose it came from, interface frame, for the tracking statistics) and the
    /// contact wrench (interface frame) held.
    pub fn advance(
        &self,
        s: &mut RigState,
        time: f64,
        step: f64,
        target: &Solution,
        wanted: &Pose,
        contact: &Wrench,
    ) {
        let contact = self.frame.wrench_to_robot(contact);
        let end = time + step;
        let tolerance = 1e-9 * self.control_period;
        let mut now = time;
        loop {
            let tick = s.start_time + s.next_tick as f64 * self.control_period;
            if tick < end - tolerance {
                self.integrate(s, &contact, tick - now);
                now = now.max(tick);
                self.tick(s, target, wanted, &contact);
                s.next_tick += 1;
            } else {
                self.integrate(s, &contact, end - now);
                break;
            }
        }
    }

    /// The filtered sensed wrench at the interface point, interface frame (what the
    /// jumper feels): the sensor-frame wrench turned back with the encoder pose.
    pub fn sensed_wrench(&self, s: &RigState) -> Wrench {
        let w = wrench_from_sensor(
            &self.plant.dynamics.arm,
            &s.encoder,
            &array_wrench(&s.ft_filtered),
        );
        self.frame.wrench_to_interface(&w)
    }

    /// Interface-frame pose and rate of the interface point.
    /// The foot tip's pose as the rig knows it: forward kinematics of the encoder
    /// readings with the controller's model, interface frame.
    pub fn measured_pose(&self, s: &RigState) -> Pose {
        let arm = &self.controller.model.arm;
        self.frame
            .pose_to_interface(&arm.interface_pose(&s.encoder))
    }

    pub fn interface_pose(&self, s: &RigState) -> (Pose, Pose) {
        let arm = &self.plant.dynamics.arm;
        let p = self
            .frame
            .pose_to_interface(&arm.interface_pose(&s.plant.q));
        let v = self
            .frame
            .rate_to_interface(&arm.interface_rate(&s.plant.q, &s.plant.qd));
        (p, v)
    }
}

fn write_vector(w: &mut StateWriter, v: &Vector3<f64>) {
    w.f64_slice(v.as_slice());
}

fn read_vector(r: &mut StateReader<'_>) -> Result<Vector3<f64>, StateError> {
    let mut a = [0.0; 3];
    r.f64_slice_into(&mut a)?;
    Ok(Vector3::from(a))
}

impl RigState {
    pub fn save(&self, w: &mut StateWriter) {
        write_vector(w, &self.plant.q);
        write_vector(w, &self.plant.qd);
        w.f64(self.start_time);
        w.u64(self.next_tick);
        write_vector(w, &self.command.qdd);
        write_vector(w, &self.command.joint_torque);
        write_vector(w, &self.command.motor_torque);
        w.bool(self.command.saturated);
        write_vector(w, &self.encoder);
        write_vector(w, &self.velocity);
        write_vector(w, &self.error_integral);
        w.f64_slice(&self.ft_offset);
        w.f64_slice(&self.ft_reference);
        w.f64_slice(&self.ft_raw);
        for f in &self.ft_filter {
            w.f64_slice(f);
        }
        w.f64_slice(&self.ft_filtered);
        w.u64(self.saturation_ticks);
        let k = &self.tracking;
        w.bool(k.in_contact);
        w.u64(k.contact_ticks);
        w.f64_slice(&[
            k.peak_position,
            k.peak_angle,
            k.sum_sq_position,
            k.sum_sq_angle,
        ]);
    }

    pub fn load(r: &mut StateReader<'_>) -> Result<Self, StateError> {
        let q = read_vector(r)?;
        let qd = read_vector(r)?;
        let start_time = r.f64()?;
        let next_tick = r.u64()?;
        let command = Command {
            qdd: read_vector(r)?,
            joint_torque: read_vector(r)?,
            motor_torque: read_vector(r)?,
            saturated: r.bool()?,
        };
        let encoder = read_vector(r)?;
        let velocity = read_vector(r)?;
        let error_integral = read_vector(r)?;
        let mut ft_offset = [0.0; 3];
        r.f64_slice_into(&mut ft_offset)?;
        let mut ft_reference = [0.0; 3];
        r.f64_slice_into(&mut ft_reference)?;
        let mut ft_raw = [0.0; 3];
        r.f64_slice_into(&mut ft_raw)?;
        let mut ft_filter = [[0.0; 4]; 3];
        for f in &mut ft_filter {
            r.f64_slice_into(f)?;
        }
        let mut ft_filtered = [0.0; 3];
        r.f64_slice_into(&mut ft_filtered)?;
        let saturation_ticks = r.u64()?;
        let in_contact = r.bool()?;
        let contact_ticks = r.u64()?;
        let mut k = [0.0; 4];
        r.f64_slice_into(&mut k)?;
        Ok(RigState {
            plant: JointState { q, qd },
            start_time,
            next_tick,
            command,
            encoder,
            velocity,
            error_integral,
            ft_offset,
            ft_reference,
            ft_raw,
            ft_filter,
            ft_filtered,
            saturation_ticks,
            tracking: Tracking {
                in_contact,
                contact_ticks,
                peak_position: k[0],
                peak_angle: k[1],
                sum_sq_position: k[2],
                sum_sq_angle: k[3],
            },
        })
    }
}
