//! Manipulator FMU (MODELS.md §4): the reverse-haptics rig's 3-DoF planar arm
//! (shoulder, parallelogram-driven elbow, wrist) holding a foot attachment. It takes
//! a target pose of the foot tip (from the jumper) and the contact wrench (from a
//! substrate), and returns the foot's actual pose (for the substrate) and the wrench
//! its force/torque sensor measures (for the jumper), with the rig's controller,
//! gears, encoders and sensor chain in between.
//!
//! The equations are in this crate's README.md. The physics is plain Rust in
//! [`kinematics`], [`dynamics`], [`control`], [`sensors`] and [`rig`]; this file is
//! the variable table.

pub mod control;
pub mod dynamics;
pub mod kinematics;
pub mod rig;
pub mod sensors;

use control::Controller;
use dynamics::{Dynamics, GearDrag, Plant, PlantInertia};
use fmu_kit::{
    Boolean, Context, DefaultExperiment, Integer, Model, ModelError, ModelInfo, Real, StateError,
    StateReader, StateWriter, StepOutcome, Store, TableBuilder,
};
use kinematics::{Arm, Attachment, FrameMap, JointRanges, LINKS, Pose, Solution, Wrench, wrap};
use nalgebra::Vector3;
use rig::{Rig, RigState};
use sensors::{Adc, BesselLowPass, Encoder, FilterDesign, VelocityFilter};
use std::f64::consts::PI;

/// The joints, in order.
pub const JOINTS: [&str; 3] = ["shoulder", "elbow", "wrist"];
/// Default gear ratios: strain-wave 30:1 at the shoulder and elbow, direct wrist.
pub const GEAR: [f64; 3] = [30.0, 30.0, 1.0];
/// Default motor torque limits (N m at the motors): peak torque of a ~100 W
/// brushless motor (15 N m at the geared joints), 2 N m for the direct-drive wrist.
pub const MOTOR_LIMIT: [f64; 3] = [0.5, 0.5, 2.0];
/// Largest |q0 + q1| the joint ranges may allow (rad): 85 deg, 5 deg short of the
/// parallelogram folding flat (singular Jacobian).
pub const MAX_PARALLELOGRAM_ANGLE: f64 = 85.0 * PI / 180.0;

/// Handles of one joint.
#[derive(Debug, Clone, Copy)]
pub struct JointVars {
    pub min_angle: Real,
    pub max_angle: Real,
    pub kp: Real,
    pub kd: Real,
    pub ki: Real,
    pub gear_ratio: Real,
    pub motor_torque_limit: Real,
    pub angle: Real,
    pub rate: Real,
    pub torque: Real,
    pub motor_torque: Real,
    pub target_angle: Real,
    pub measured_angle: Real,
}

/// Handles of a planar pose or wrench triple.
#[derive(Debug, Clone, Copy)]
pub struct Triple {
    pub a: Real,
    pub b: Real,
    pub c: Real,
}

#[derive(Debug, Clone, Copy)]
pub struct Vars {
    pub ee_mass: Real,
    pub ee_cx: Real,
    pub ee_cz: Real,
    pub ee_inertia: Real,
    pub ee_tip_length: Real,
    pub plant_mass_scale: Real,
    pub plant_inertia_scale: Real,
    pub plant_ee_mass_scale: Real,
    pub plant_ee_inertia_scale: Real,
    pub plant_drag_scale: Real,
    pub plant_inertia: Integer,
    pub model_drag_scale: Real,
    pub gravity: Real,
    pub control_rate: Real,
    pub internal_step: Real,
    pub encoder_counts: Integer,
    pub velocity_cutoff: Real,
    pub ft_force_full_scale: Real,
    pub ft_moment_full_scale: Real,
    pub ft_adc_bits: Integer,
    pub ft_corner: Real,
    pub ft_filter_design: Integer,
    pub ft_bias: Triple,
    pub contact_threshold: Real,
    pub frame_x: Real,
    pub frame_z: Real,
    pub frame_angle: Real,
    pub joints: [JointVars; 3],
    /// Inputs: target pose (x, z, pitch), its rate, the contact wrench.
    pub target: Triple,
    pub target_rate: Triple,
    pub contact: Triple,
    /// Outputs.
    pub ee: Triple,
    pub ee_rate: Triple,
    pub measured: Triple,
    pub position_error: Real,
    pub angle_error: Real,
    pub in_contact: Boolean,
    pub contact_time: Real,
    pub peak_position_error: Real,
    pub rms_position_error: Real,
    pub peak_angle_error: Real,
    pub rms_angle_error: Real,
    pub ft_raw: Triple,
    pub ft_filtered: Triple,
    pub wrench: Triple,
    pub workspace_clamped: Boolean,
    pub saturated: Boolean,
    pub saturation_count: Integer,
}

fn declare_joint(t: &mut TableBuilder, i: usize) -> JointVars {
    let j = JOINTS[i];
    let r = JointRanges::default();
    let what = [
        "from the vertical (link 0 upright at 0, positive towards +x)",
        "from the horizontal (link 1 along +x at 0, positive towards +z)",
        "relative to link 1 (the EE axis is at q1 + q2)",
    ][i];
    let angle_param = |t: &mut TableBuilder, name: &str, x: f64, d: &str| {
        t.parameter_real(&format!("{j}.{name}"), x, "rad", d)
            .min(-PI)
            .max(PI)
            .handle()
    };
    JointVars {
        min_angle: angle_param(t, "min_angle", r.min[i], "Lower end of the joint range"),
        max_angle: angle_param(t, "max_angle", r.max[i], "Upper end of the joint range"),
        kp: t
            .parameter_real(&format!("{j}.kp"), control::default_kp(i), "1/s2", "PD position gain on the commanded acceleration, rad/s2 per rad (default (2 pi f)^2, f = 30 Hz; wrist 100 Hz)")
            .min(0.0)
            .handle(),
        kd: t
            .parameter_real(&format!("{j}.kd"), control::default_kd(i), "1/s", "PD rate gain on the commanded acceleration, rad/s2 per rad/s (default 2 (2 pi f): critically damped)")
            .min(0.0)
            .handle(),
        ki: t
            .parameter_real(&format!("{j}.ki"), 0.0, "1/s3", "Integral gain on the commanded acceleration, rad/s2 per rad s (default 0: the rig's PD law; stable below kp kd)")
            .min(0.0)
            .handle(),
        gear_ratio: t
            .parameter_real(&format!("{j}.gear_ratio"), GEAR[i], "1", "Motor revolutions per joint revolution")
            .min(1e-3)
            .handle(),
        motor_torque_limit: t
            .parameter_real(&format!("{j}.motor_torque_limit"), MOTOR_LIMIT[i], "N.m", "Motor torque limit (symmetric), at the motor")
            .min(0.0)
            .handle(),
        angle: t
            .output_real(&format!("{j}.angle"), "rad", &format!("Joint angle q{i}, {what}"))
            .handle(),
        rate: t
            .output_real(&format!("{j}.rate"), "rad/s", "Joint rate")
            .handle(),
        torque: t
            .output_real(&format!("{j}.torque"), "N.m", "Torque the motor applies at the joint (motor torque x gear ratio)")
            .handle(),
        motor_torque: t
            .output_real(&format!("{j}.motor_torque"), "N.m", "Motor torque, held between control ticks")
            .handle(),
        target_angle: t
            .output_real(&format!("{j}.target_angle"), "rad", "Target joint angle: inverse kinematics of the (clamped) target pose")
            .handle(),
        measured_angle: t
            .output_real(&format!("{j}.measured_angle"), "rad", "Encoder reading at the last control tick")
            .handle(),
    }
}

fn triple_params(
    t: &mut TableBuilder,
    names: [&str; 3],
    units: [&str; 3],
    starts: [f64; 3],
    d: [&str; 3],
) -> Triple {
    let [a, b, c] = [0, 1, 2].map(|i| {
        t.parameter_real(names[i], starts[i], units[i], d[i])
            .handle()
    });
    Triple { a, b, c }
}

fn triple_inputs(t: &mut TableBuilder, names: [&str; 3], units: [&str; 3], d: [&str; 3]) -> Triple {
    let [a, b, c] = [0, 1, 2].map(|i| t.input_real(names[i], 0.0, units[i], d[i]).handle());
    Triple { a, b, c }
}

fn triple_outputs(
    t: &mut TableBuilder,
    names: [&str; 3],
    units: [&str; 3],
    d: [&str; 3],
) -> Triple {
    let [a, b, c] = [0, 1, 2].map(|i| t.output_real(names[i], units[i], d[i]).handle());
    Triple { a, b, c }
}

const POSE_UNITS: [&str; 3] = ["m", "m", "rad"];
const RATE_UNITS: [&str; 3] = ["m/s", "m/s", "rad/s"];
const WRENCH_UNITS: [&str; 3] = ["N", "N", "N.m"];

/// The model: the rig's constants (built from the parameters at initialization) and
/// its state, plus the workspace-clamp episode flag (one warning per episode).
#[derive(Debug, Clone)]
pub struct Manipulator {
    v: Vars,
    rig: Option<Rig>,
    state: Option<RigState>,
    /// True while the target has been unreachable since the last warning.
    clamp_episode: bool,
}

impl Manipulator {
    /// The rig with every parameter at its start value, after `set` changed some
    /// (for tests, benchmarks and a robot emulator linking this crate); validated as
    /// at initialization.
    pub fn rig_with(set: impl FnOnce(&Vars, &mut Store)) -> Result<Rig, ModelError> {
        let meta =
            fmu_kit::Meta::<Manipulator>::build().map_err(|e| ModelError::new(e.to_string()))?;
        let mut store = Store::with_start_values(&meta.table);
        set(&meta.vars, &mut store);
        let model = Manipulator {
            v: meta.vars,
            rig: None,
            state: None,
            clamp_episode: false,
        };
        model.build_rig(&store)
    }

    fn build_rig(&self, s: &Store) -> Result<Rig, ModelError> {
        let v = &self.v;
        let e = ModelError::new;
        let ee = Attachment {
            cx: s[v.ee_cx],
            cz: s[v.ee_cz],
            mass: s[v.ee_mass],
            inertia: s[v.ee_inertia],
            tip_length: s[v.ee_tip_length],
        };
        let gravity = s[v.gravity];
        let model = Dynamics {
            arm: Arm { links: LINKS, ee },
            gravity,
            drag: GearDrag {
                scale: s[v.model_drag_scale],
                ..GearDrag::default()
            },
        };
        let (ms, is) = (s[v.plant_mass_scale], s[v.plant_inertia_scale]);
        let plant_links = LINKS.map(|l| kinematics::Link {
            mass: l.mass * ms,
            inertia: l.inertia * is,
            ..l
        });
        let plant_dynamics = Dynamics {
            arm: Arm {
                links: plant_links,
                ee: Attachment {
                    mass: ee.mass * s[v.plant_ee_mass_scale],
                    inertia: ee.inertia * s[v.plant_ee_inertia_scale],
                    ..ee
                },
            },
            gravity,
            drag: GearDrag {
                scale: s[v.plant_drag_scale],
                ..GearDrag::default()
            },
        };
        model.validate("ee.inertia").map_err(e)?;
        plant_dynamics
            .validate("ee.inertia x plant.ee_inertia_scale, with ee.mass x plant.ee_mass_scale")
            .map_err(e)?;
        let j = &v.joints;
        let ranges = JointRanges {
            min: j.map(|j| s[j.min_angle]),
            max: j.map(|j| s[j.max_angle]),
        };
        for (i, name) in JOINTS.iter().enumerate() {
            if ranges.min[i] >= ranges.max[i] {
                return Err(e(format!(
                    "{name}.min_angle {} rad is not below {name}.max_angle {} rad",
                    ranges.min[i], ranges.max[i]
                )));
            }
        }
        let fold = ranges.max_parallelogram_angle();
        if fold > MAX_PARALLELOGRAM_ANGLE {
            return Err(e(format!(
                "the shoulder and elbow ranges allow |q0 + q1| up to {:.1} deg; the parallelogram folds flat (the arm is singular) at 90 deg and the ranges may allow at most {:.0} deg: narrow shoulder.min_angle/max_angle or elbow.min_angle/max_angle",
                fold.to_degrees(),
                MAX_PARALLELOGRAM_ANGLE.to_degrees()
            )));
        }
        let rate = s[v.control_rate];
        let period = 1.0 / rate;
        let internal_step = s[v.internal_step];
        if internal_step > period * (1.0 + 1e-9) {
            return Err(e(format!(
                "internal_step {internal_step} s is longer than the control period 1/control_rate = {period} s: the plant must take at least one step per control tick"
            )));
        }
        let corner = s[v.ft_corner];
        if corner >= 0.5 * rate {
            return Err(e(format!(
                "ft.corner {corner} Hz is not below the Nyquist frequency control_rate/2 = {} Hz of the sensor sampling (at control_rate); lower ft.corner or raise control_rate",
                0.5 * rate
            )));
        }
        let cutoff = s[v.velocity_cutoff];
        if cutoff >= 0.5 * rate {
            return Err(e(format!(
                "encoder.velocity_cutoff {cutoff} Hz is not below control_rate/2 = {} Hz (0 switches the filter off)",
                0.5 * rate
            )));
        }
        let design_code = s[v.ft_filter_design];
        let design = FilterDesign::from_code(design_code).ok_or_else(|| {
            e(format!(
                "ft.filter_design {design_code} is not a design: 0 step-invariant (the default), 1 bilinear pre-warped at the corner"
            ))
        })?;
        for (name, jv) in ["shoulder", "elbow", "wrist"].iter().zip(j.iter()) {
            let (kp, kd, ki) = (s[jv.kp], s[jv.kd], s[jv.ki]);
            // Routh: s^3 + kd s^2 + kp s + ki is stable only for ki < kp kd.
            if ki > 0.0 && ki >= kp * kd {
                return Err(e(format!(
                    "{name}.ki {ki} 1/s3 makes the joint loop unstable: it must be below {name}.kp x {name}.kd = {} (e.g. 0.1 kp^1.5 = {:.4e})",
                    kp * kd,
                    0.1 * kp.powf(1.5)
                )));
            }
        }
        let gear = Vector3::from(j.map(|j| s[j.gear_ratio]));
        let counts = s[v.encoder_counts] as f64;
        let bits = s[v.ft_adc_bits] as u32;
        Ok(Rig {
            controller: Controller {
                model,
                kp: Vector3::from(j.map(|j| s[j.kp])),
                kd: Vector3::from(j.map(|j| s[j.kd])),
                ki: Vector3::from(j.map(|j| s[j.ki])),
                gear,
                motor_limit: Vector3::from(j.map(|j| s[j.motor_torque_limit])),
            },
            plant: Plant {
                dynamics: plant_dynamics,
                gear,
                inertia: if s[v.plant_inertia] == 1 {
                    PlantInertia::Simplified
                } else {
                    PlantInertia::Lagrangian
                },
            },
            ranges,
            frame: FrameMap {
                x: s[v.frame_x],
                z: s[v.frame_z],
                angle: s[v.frame_angle],
            },
            encoders: [0, 1, 2].map(|i| Encoder {
                counts_per_revolution: counts,
                gear: gear[i],
            }),
            velocity_filter: VelocityFilter::new(cutoff, period),
            adc: [
                s[v.ft_force_full_scale],
                s[v.ft_force_full_scale],
                s[v.ft_moment_full_scale],
            ]
            .map(|full_scale| Adc { full_scale, bits }),
            ft_bias: Wrench {
                fx: s[v.ft_bias.a],
                fz: s[v.ft_bias.b],
                my: s[v.ft_bias.c],
            },
            ft_filter: BesselLowPass::new(design, corner, rate),
            control_period: period,
            internal_step,
            contact_threshold: s[v.contact_threshold],
        })
    }

    fn rig(&mut self, s: &Store) -> Result<Rig, ModelError> {
        match self.rig {
            Some(r) => Ok(r),
            None => {
                let r = self.build_rig(s)?;
                self.rig = Some(r);
                Ok(r)
            }
        }
    }

    fn read(s: &Store, t: &Triple) -> Pose {
        Pose::new(s[t.a], s[t.b], s[t.c])
    }

    fn contact(&self, s: &Store) -> Wrench {
        let c = &self.v.contact;
        Wrench {
            fx: s[c.a],
            fz: s[c.b],
            my: s[c.c],
        }
    }

    fn target(&self, rig: &Rig, s: &Store) -> Solution {
        rig.target(
            &Self::read(s, &self.v.target),
            &Self::read(s, &self.v.target_rate),
        )
    }

    fn write(&self, s: &mut Store, rig: &Rig, x: &RigState, target: &Solution) {
        let v = self.v;
        let (pose, rate) = rig.interface_pose(x);
        for (t, val) in [(v.ee, pose), (v.ee_rate, rate)] {
            s[t.a] = val.x;
            s[t.b] = val.z;
            s[t.c] = val.angle;
        }
        let known = rig.measured_pose(x);
        s[v.measured.a] = known.x;
        s[v.measured.b] = known.z;
        s[v.measured.c] = known.angle;
        let wanted = Self::read(s, &v.target);
        s[v.position_error] = (wanted.x - pose.x).hypot(wanted.z - pose.z);
        s[v.angle_error] = wrap(wanted.angle - pose.angle);
        let k = &x.tracking;
        s[v.in_contact] = k.in_contact;
        s[v.contact_time] = k.contact_time(rig.control_period);
        s[v.peak_position_error] = k.peak_position;
        s[v.rms_position_error] = k.rms_position();
        s[v.peak_angle_error] = k.peak_angle;
        s[v.rms_angle_error] = k.rms_angle();
        for (i, j) in v.joints.iter().enumerate() {
            s[j.angle] = x.plant.q[i];
            s[j.rate] = x.plant.qd[i];
            s[j.motor_torque] = x.command.motor_torque[i];
            s[j.torque] = x.command.motor_torque[i] * rig.plant.gear[i];
            s[j.target_angle] = target.q[i];
            s[j.measured_angle] = x.encoder[i];
        }
        let w = rig.sensed_wrench(x);
        for (t, a) in [
            (v.ft_raw, x.ft_raw),
            (v.ft_filtered, x.ft_filtered),
            (v.wrench, [w.fx, w.fz, w.my]),
        ] {
            s[t.a] = a[0];
            s[t.b] = a[1];
            s[t.c] = a[2];
        }
        s[v.workspace_clamped] = target.clamped;
        s[v.saturated] = x.command.saturated;
        s[v.saturation_count] = x.saturation_ticks.min(i32::MAX as u64) as i32;
    }

    fn clamp_message(p: &Pose, target: &Solution, when: &str) -> String {
        format!(
            "{when}: the target pose (x {:.4} m, z {:.4} m, pitch {:.2} deg, interface frame) is outside the arm's workspace (reach or joint ranges); the arm tracks the nearest reachable pose (joints {:.2}, {:.2}, {:.2} deg) and workspace_clamped is true until the target is reachable again (logged once per episode)",
            p.x,
            p.z,
            p.angle.to_degrees(),
            target.q[0].to_degrees(),
            target.q[1].to_degrees(),
            target.q[2].to_degrees()
        )
    }
}

impl Model for Manipulator {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "manipulator",
        model_name: "3-DoF planar manipulator (reverse-haptics rig)",
        description: "Planar shoulder-elbow-wrist arm with a foot attachment: IK of a target foot pose, computed-torque PD at 10 kHz, strain-wave gear drag, encoders, a 12-bit wrist F/T sensor with a 4th-order Bessel low-pass; foot pose and sensed wrench out",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 0.2,
            step_size: 1e-4,
            tolerance: None,
        },
    };

    fn declare(t: &mut TableBuilder) -> Vars {
        let a = Attachment::default();
        let ee_mass = t
            .parameter_real(
                "ee.mass",
                a.mass,
                "kg",
                "Mass of the EE attachment (the foot)",
            )
            .min(0.0)
            .handle();
        let ee_cx = t
            .parameter_real(
                "ee.cx",
                a.cx,
                "m",
                "EE centre of mass along the EE axis, from the wrist axis",
            )
            .handle();
        let ee_cz = t
            .parameter_real(
                "ee.cz",
                a.cz,
                "m",
                "EE centre of mass perpendicular to the EE axis (a quarter turn towards +z)",
            )
            .handle();
        let ee_inertia = t.parameter_real("ee.inertia", a.inertia, "kg.m2", "EE Iyy about the wrist axis; must be > 0 (M's wrist row) and >= ee.mass (cx^2 + cz^2)").min(0.0).handle();
        let ee_tip_length = t.parameter_real("ee.tip_length", a.tip_length, "m", "Distance of the interface point (the foot tip) from the wrist axis along the EE axis").min(0.0).max(1.0).handle();
        let scale = |t: &mut TableBuilder, name: &str, d: &str| {
            t.parameter_real(name, 1.0, "1", d)
                .min(1e-3)
                .max(1e3)
                .handle()
        };
        let plant_mass_scale = scale(
            t,
            "plant.mass_scale",
            "Plant/model ratio of the five links' masses (mismatch study; 1 = the controller's model)",
        );
        let plant_inertia_scale = scale(
            t,
            "plant.inertia_scale",
            "Plant/model ratio of the five links' inertias",
        );
        let plant_ee_mass_scale =
            scale(t, "plant.ee_mass_scale", "Plant/model ratio of the EE mass");
        let plant_ee_inertia_scale = scale(
            t,
            "plant.ee_inertia_scale",
            "Plant/model ratio of the EE inertia",
        );
        let plant_inertia = t
            .parameter_integer(
                "plant.inertia",
                0,
                "The plant's inertia: 0 the full Lagrangian of the link table (coupled mass matrix, Coriolis and centrifugal terms: a physical arm); 1 MODELS.md section 4's simplified model, the controller's",
            )
            .min(0)
            .max(1)
            .handle();
        let plant_drag_scale = t
            .parameter_real(
                "plant.drag_scale",
                1.0,
                "1",
                "Scale of the plant's gear drag table (0 = no drag)",
            )
            .min(0.0)
            .max(1e3)
            .handle();
        let model_drag_scale = t
            .parameter_real(
                "model.drag_scale",
                1.0,
                "1",
                "Scale of the controller model's gear drag table (0 = no drag compensation)",
            )
            .min(0.0)
            .max(1e3)
            .handle();
        let gravity = t
            .parameter_real(
                "gravity",
                9.81,
                "m/s2",
                "Gravitational acceleration, along -z of the robot frame",
            )
            .min(0.0)
            .handle();
        let control_rate = t
            .parameter_real(
                "control_rate",
                10_000.0,
                "Hz",
                "Rate of the control loop and of the encoder and F/T sampling",
            )
            .min(1.0)
            .max(1e7)
            .handle();
        let internal_step = t
            .parameter_real(
                "internal_step",
                1e-5,
                "s",
                "Largest step of the plant's RK4 integrator (equal steps fill each control period)",
            )
            .min(1e-9)
            .max(1e-2)
            .handle();
        let encoder_counts = t
            .parameter_integer(
                "encoder.counts_per_revolution",
                4096,
                "Encoder counts per motor revolution",
            )
            .min(1)
            .handle();
        let velocity_cutoff = t
            .parameter_real(
                "encoder.velocity_cutoff",
                250.0,
                "Hz",
                "First-order low-pass on the backward-difference joint velocity (0 = none)",
            )
            .min(0.0)
            .handle();
        let ft_force_full_scale = t
            .parameter_real(
                "ft.force_full_scale",
                50.0,
                "N",
                "F/T force channels' ADC range: +-this",
            )
            .min(1e-6)
            .handle();
        let ft_moment_full_scale = t
            .parameter_real(
                "ft.moment_full_scale",
                2.0,
                "N.m",
                "F/T moment channel's ADC range: +-this",
            )
            .min(1e-6)
            .handle();
        let ft_adc_bits = t
            .parameter_integer("ft.adc_bits", 12, "ADC resolution of every F/T channel")
            .min(2)
            .max(24)
            .handle();
        let ft_corner = t
            .parameter_real(
                "ft.corner",
                2500.0,
                "Hz",
                "-3 dB corner of the analog 4th-order Bessel prototype of the F/T channels' low-pass",
            )
            .min(1e-3)
            .handle();
        let ft_filter_design = t
            .parameter_integer(
                "ft.filter_design",
                0,
                "Digital design of the Bessel low-pass: 0 step-invariant (zero-order-hold equivalent: the analog step response at every sample, 0.84 % overshoot; half a sample more delay), 1 bilinear pre-warped at the corner (exact -3 dB at the corner, least delay; 9.3 % overshoot at fs/4)",
            )
            .min(0)
            .max(1)
            .handle();
        let contact_threshold = t
            .parameter_real(
                "tracking.contact_threshold",
                0.1,
                "N",
                "In contact (for the tracking statistics) while the filtered sensed force magnitude exceeds this",
            )
            .min(0.0)
            .handle();
        let ft_bias = triple_params(
            t,
            ["ft.bias_fx", "ft.bias_fz", "ft.bias_my"],
            WRENCH_UNITS,
            [0.3, -0.4, 0.01],
            [
                "Unloaded transducer reading, sensor x (offset removed by zeroing at the start)",
                "Unloaded transducer reading, sensor z",
                "Unloaded transducer reading, moment about the wrist axis",
            ],
        );
        let f = FrameMap::default();
        let frame_x = t
            .parameter_real("frame.x", f.x, "m", "Robot-frame x of the interface origin")
            .handle();
        let frame_z = t
            .parameter_real("frame.z", f.z, "m", "Robot-frame z of the interface origin")
            .handle();
        let frame_angle = t
            .parameter_real(
                "frame.angle",
                f.angle,
                "rad",
                "Rotation of the interface axes in the robot frame (from +x towards +z)",
            )
            .min(-PI)
            .max(PI)
            .handle();
        let joints = [0, 1, 2].map(|i| declare_joint(t, i));
        let target = triple_inputs(
            t,
            ["target.x", "target.z", "target.pitch"],
            POSE_UNITS,
            [
                "Target x of the foot tip, interface frame",
                "Target z of the foot tip, interface frame",
                "Target foot pitch: direction heel to tip, from -z towards +x (the jumper's tip.pitch)",
            ],
        );
        let target_rate = triple_inputs(
            t,
            ["target.vx", "target.vz", "target.pitch_rate"],
            RATE_UNITS,
            [
                "Target velocity x, interface frame",
                "Target velocity z, interface frame",
                "d(target.pitch)/dt",
            ],
        );
        let contact = triple_inputs(
            t,
            ["contact.fx", "contact.fz", "contact.my"],
            WRENCH_UNITS,
            [
                "Contact force on the foot at its tip, x, interface frame (from the substrate)",
                "Contact force on the foot at its tip, z, interface frame",
                "Contact moment on the foot about +y at its tip",
            ],
        );
        let ee = triple_outputs(
            t,
            ["ee.x", "ee.z", "ee.pitch"],
            POSE_UNITS,
            [
                "Foot tip x, interface frame (to the substrate's foot.x)",
                "Foot tip z, interface frame",
                "Foot pitch, from -z towards +x",
            ],
        );
        let measured = triple_outputs(
            t,
            ["measured.x", "measured.z", "measured.pitch"],
            POSE_UNITS,
            [
                "Foot tip x as the rig knows it: forward kinematics of its encoder readings with the controller's model, interface frame",
                "Foot tip z as the rig knows it (encoders), interface frame",
                "Foot pitch as the rig knows it (encoders)",
            ],
        );
        let ee_rate = triple_outputs(
            t,
            ["ee.vx", "ee.vz", "ee.pitch_rate"],
            RATE_UNITS,
            [
                "Foot tip velocity x, interface frame",
                "Foot tip velocity z, interface frame",
                "d(ee.pitch)/dt",
            ],
        );
        let position_error = t
            .output_real(
                "tracking.position_error",
                "m",
                "|target - actual| of the foot tip position",
            )
            .handle();
        let angle_error = t
            .output_real(
                "tracking.angle_error",
                "rad",
                "target.pitch - ee.pitch, wrapped into (-pi, pi]",
            )
            .handle();
        let in_contact = t
            .output_boolean(
                "tracking.in_contact",
                "At the last control tick the filtered sensed force magnitude exceeded tracking.contact_threshold",
            )
            .handle();
        let contact_time = t
            .output_real(
                "tracking.contact_time",
                "s",
                "Total time in contact: control ticks in contact x the control period",
            )
            .handle();
        let peak_position_error = t
            .output_real(
                "tracking.peak_position_error",
                "m",
                "Largest foot-tip position error at a control tick in contact (0 before any contact)",
            )
            .handle();
        let rms_position_error = t
            .output_real(
                "tracking.rms_position_error",
                "m",
                "RMS foot-tip position error over the contact time (time-weighted, sampled at the control ticks)",
            )
            .handle();
        let peak_angle_error = t
            .output_real(
                "tracking.peak_angle_error",
                "rad",
                "Largest |pitch error| at a control tick in contact",
            )
            .handle();
        let rms_angle_error = t
            .output_real(
                "tracking.rms_angle_error",
                "rad",
                "RMS pitch error over the contact time",
            )
            .handle();
        let ft_raw = triple_outputs(
            t,
            ["ft.raw.fx", "ft.raw.fz", "ft.raw.my"],
            WRENCH_UNITS,
            [
                "Zeroed ADC sample, sensor frame x (along the EE axis)",
                "Zeroed ADC sample, sensor frame z",
                "Zeroed ADC sample, moment about the wrist axis",
            ],
        );
        let ft_filtered = triple_outputs(
            t,
            ["ft.filtered.fx", "ft.filtered.fz", "ft.filtered.my"],
            WRENCH_UNITS,
            [
                "Bessel-filtered sample, sensor frame x",
                "Bessel-filtered sample, sensor frame z",
                "Bessel-filtered sample, moment about the wrist axis",
            ],
        );
        let wrench = triple_outputs(
            t,
            ["wrench.fx", "wrench.fz", "wrench.my"],
            WRENCH_UNITS,
            [
                "Sensed (filtered) force on the foot at its tip, x, interface frame (to the jumper's tip.fx)",
                "Sensed (filtered) force on the foot at its tip, z, interface frame",
                "Sensed (filtered) moment on the foot about +y at its tip",
            ],
        );
        let workspace_clamped = t
            .output_boolean(
                "workspace_clamped",
                "The target pose is unreachable; the arm tracks the nearest reachable pose",
            )
            .handle();
        let saturated = t
            .output_boolean(
                "saturated",
                "A motor was at its torque limit at the last control tick",
            )
            .handle();
        let saturation_count = t
            .output_integer(
                "saturation_count",
                "Control ticks with a motor at its torque limit, since the start",
            )
            .handle();
        Vars {
            ee_mass,
            ee_cx,
            ee_cz,
            ee_inertia,
            ee_tip_length,
            plant_mass_scale,
            plant_inertia_scale,
            plant_ee_mass_scale,
            plant_ee_inertia_scale,
            plant_drag_scale,
            plant_inertia,
            model_drag_scale,
            gravity,
            control_rate,
            internal_step,
            encoder_counts,
            velocity_cutoff,
            ft_force_full_scale,
            ft_moment_full_scale,
            ft_adc_bits,
            ft_corner,
            ft_filter_design,
            ft_bias,
            contact_threshold,
            frame_x,
            frame_z,
            frame_angle,
            joints,
            target,
            target_rate,
            contact,
            ee,
            measured,
            ee_rate,
            position_error,
            angle_error,
            in_contact,
            contact_time,
            peak_position_error,
            rms_position_error,
            peak_angle_error,
            rms_angle_error,
            ft_raw,
            ft_filtered,
            wrench,
            workspace_clamped,
            saturated,
            saturation_count,
        }
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(Manipulator {
            v,
            rig: None,
            state: None,
            clamp_episode: false,
        })
    }

    fn initialize(&mut self, s: &mut Store, context: &Context) -> Result<(), ModelError> {
        let rig = self.build_rig(s)?;
        self.rig = Some(rig);
        // The arm starts at rest where the target inputs are at the end of
        // initialization mode (an importer sets them from the connected jumper's
        // initial tip pose); the target rates are not used for the start.
        let wanted = Self::read(s, &self.v.target);
        let start = rig.target(&wanted, &Pose::default());
        self.clamp_episode = start.clamped;
        if start.clamped {
            s.warn(Self::clamp_message(
                &wanted,
                &start,
                "at initialization (the arm starts at rest there)",
            ));
        }
        let x = rig.start(&start.q, &wanted, &self.contact(s), context.start_time);
        let target = self.target(&rig, s);
        self.write(s, &rig, &x, &target);
        self.state = Some(x);
        Ok(())
    }

    fn calculate(&mut self, s: &mut Store, _time: f64) -> Result<(), ModelError> {
        let rig = self.rig(s)?;
        let Some(x) = self.state else {
            return Err(ModelError::new("calculate before initialization"));
        };
        let target = self.target(&rig, s);
        self.write(s, &rig, &x, &target);
        Ok(())
    }

    fn do_step(&mut self, s: &mut Store, time: f64, step: f64) -> Result<StepOutcome, ModelError> {
        let rig = self.rig(s)?;
        let Some(mut x) = self.state else {
            return Err(ModelError::new("doStep before initialization"));
        };
        let target = self.target(&rig, s);
        if target.clamped && !self.clamp_episode {
            let wanted = Self::read(s, &self.v.target);
            s.warn(Self::clamp_message(
                &wanted,
                &target,
                &format!("t = {time} s"),
            ));
        }
        self.clamp_episode = target.clamped;
        let wanted = Self::read(s, &self.v.target);
        rig.advance(&mut x, time, step, &target, &wanted, &self.contact(s));
        let finite = x
            .plant
            .q
            .iter()
            .chain(x.plant.qd.iter())
            .all(|y| y.is_finite());
        if !finite {
            return Err(ModelError::new(
                "the arm's state became non-finite: the plant integration diverged; reduce internal_step or the gains (shoulder/elbow/wrist.kp, .kd)",
            ));
        }
        self.write(s, &rig, &x, &target);
        self.state = Some(x);
        Ok(StepOutcome::Complete)
    }

    fn save_state(&self, out: &mut StateWriter) {
        out.bool(self.clamp_episode);
        out.bool(self.state.is_some());
        if let Some(x) = &self.state {
            x.save(out);
        }
    }

    fn load_state(&mut self, input: &mut StateReader<'_>) -> Result<(), StateError> {
        self.clamp_episode = input.bool()?;
        self.state = if input.bool()? {
            Some(RigState::load(input)?)
        } else {
            None
        };
        // The constants follow the restored store's parameters at the next use.
        self.rig = None;
        Ok(())
    }
}

fmu_kit::export_fmu!(Manipulator);
