//! Manipulator FMU (fmus/manipulator/README.md): the reverse-haptics rig's 3-DoF planar arm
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
    Boolean, Context, DefaultExperiment, EnumItem, Enumeration, Integer, Model, ModelError,
    ModelInfo, Real, StateError, StateReader, StateWriter, StepOutcome, Store, TableBuilder,
    Variables,
};
use kinematics::{Arm, Attachment, FrameMap, JointRanges, LINKS, Pose, Solution, Wrench, wrap};
use nalgebra::Vector3;
use rig::{Rig, RigState};
use sensors::{Adc, Attached, BesselLowPass, Compensation, Encoder, FilterDesign, VelocityFilter};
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

/// What joint angle `i` is measured from, for its description.
const ANGLE_ORIGIN: [&str; 3] = [
    "from the vertical (link 0 upright at 0, positive towards +x)",
    "from the horizontal (link 1 along +x at 0, positive towards +z)",
    "relative to link 1 (the EE axis is at q1 + q2)",
];

/// Handles of one joint: `<j>.<field>`, joint `i`, its angle measured `origin`.
#[derive(Debug, Clone, Copy, Variables)]
#[variables(prefix = "{j}.", args(j: &str, i: usize, origin: &str))]
pub struct JointVars {
    /// Lower end of the joint range
    #[parameter(start = JointRanges::default().min[i], unit = "rad", min = -PI, max = PI)]
    pub min_angle: Real,
    /// Upper end of the joint range
    #[parameter(start = JointRanges::default().max[i], unit = "rad", min = -PI, max = PI)]
    pub max_angle: Real,
    /// PD position gain on the commanded acceleration, rad/s2 per rad (default (2 pi f)^2,
    /// f = 30 Hz; wrist 100 Hz)
    #[parameter(start = control::default_kp(i), unit = "1/s2", min = 0.0)]
    pub kp: Real,
    /// PD rate gain on the commanded acceleration, rad/s2 per rad/s (default 2 (2 pi f):
    /// critically damped)
    #[parameter(start = control::default_kd(i), unit = "1/s", min = 0.0)]
    pub kd: Real,
    /// Integral gain on the commanded acceleration, rad/s2 per rad s (default 0: the rig's
    /// PD law; stable below kp kd)
    #[parameter(start = 0.0, unit = "1/s3", min = 0.0)]
    pub ki: Real,
    /// Motor revolutions per joint revolution
    #[parameter(start = GEAR[i], min = 1e-3)]
    pub gear_ratio: Real,
    /// Motor torque limit (symmetric), at the motor
    #[parameter(start = MOTOR_LIMIT[i], unit = "N.m", min = 0.0)]
    pub motor_torque_limit: Real,
    /// Joint angle q{i}, {origin}
    #[output(unit = "rad")]
    pub angle: Real,
    /// Joint rate
    #[output(unit = "rad/s")]
    pub rate: Real,
    /// Torque the motor applies at the joint (motor torque x gear ratio)
    #[output(unit = "N.m")]
    pub torque: Real,
    /// Motor torque, held between control ticks
    #[output(unit = "N.m")]
    pub motor_torque: Real,
    /// Target joint angle: inverse kinematics of the (clamped) target pose
    #[output(unit = "rad")]
    pub target_angle: Real,
    /// Encoder reading at the last control tick
    #[output(unit = "rad")]
    pub measured_angle: Real,
}

/// Handles of the F/T sensor's bias (sensor frame).
#[derive(Debug, Clone, Copy, Variables)]
pub struct FtBiasVars {
    /// Unloaded transducer reading, sensor x (offset removed by zeroing at the start)
    #[parameter(name = "ft.bias_fx", start = 0.3, unit = "N")]
    pub a: Real,
    /// Unloaded transducer reading, sensor z
    #[parameter(name = "ft.bias_fz", start = -0.4, unit = "N")]
    pub b: Real,
    /// Unloaded transducer reading, moment about the wrist axis
    #[parameter(name = "ft.bias_my", start = 0.01, unit = "N.m")]
    pub c: Real,
}

/// Handles of the target pose (inputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct TargetVars {
    /// Target x of the foot tip, interface frame
    #[input(name = "target.x", start = 0.0, unit = "m")]
    pub a: Real,
    /// Target z of the foot tip, interface frame
    #[input(name = "target.z", start = 0.0, unit = "m")]
    pub b: Real,
    /// Target foot pitch: direction heel to tip, from -z towards +x (the jumper's tip.pitch)
    #[input(name = "target.pitch", start = 0.0, unit = "rad")]
    pub c: Real,
}

/// Handles of the target pose's rate (inputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct TargetRateVars {
    /// Target velocity x, interface frame
    #[input(name = "target.vx", start = 0.0, unit = "m/s")]
    pub a: Real,
    /// Target velocity z, interface frame
    #[input(name = "target.vz", start = 0.0, unit = "m/s")]
    pub b: Real,
    /// d(target.pitch)/dt
    #[input(name = "target.pitch_rate", start = 0.0, unit = "rad/s")]
    pub c: Real,
}

/// Handles of the contact wrench (inputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct ContactVars {
    /// Contact force on the foot at its tip, x, interface frame (from the substrate)
    #[input(name = "contact.fx", start = 0.0, unit = "N")]
    pub a: Real,
    /// Contact force on the foot at its tip, z, interface frame
    #[input(name = "contact.fz", start = 0.0, unit = "N")]
    pub b: Real,
    /// Contact moment on the foot about +y at its tip
    #[input(name = "contact.my", start = 0.0, unit = "N.m")]
    pub c: Real,
}

/// Handles of the foot's pose (outputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct EeVars {
    /// Foot tip x, interface frame (to the substrate's foot.x)
    #[output(name = "ee.x", unit = "m")]
    pub a: Real,
    /// Foot tip z, interface frame
    #[output(name = "ee.z", unit = "m")]
    pub b: Real,
    /// Foot pitch, from -z towards +x
    #[output(name = "ee.pitch", unit = "rad")]
    pub c: Real,
}

/// Handles of the foot's pose as the rig knows it (outputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct MeasuredVars {
    /// Foot tip x as the rig knows it: forward kinematics of its encoder readings with the
    /// controller's model, interface frame
    #[output(name = "measured.x", unit = "m")]
    pub a: Real,
    /// Foot tip z as the rig knows it (encoders), interface frame
    #[output(name = "measured.z", unit = "m")]
    pub b: Real,
    /// Foot pitch as the rig knows it (encoders)
    #[output(name = "measured.pitch", unit = "rad")]
    pub c: Real,
}

/// Handles of the foot's velocity (outputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct EeRateVars {
    /// Foot tip velocity x, interface frame
    #[output(name = "ee.vx", unit = "m/s")]
    pub a: Real,
    /// Foot tip velocity z, interface frame
    #[output(name = "ee.vz", unit = "m/s")]
    pub b: Real,
    /// d(ee.pitch)/dt
    #[output(name = "ee.pitch_rate", unit = "rad/s")]
    pub c: Real,
}

/// Handles of the F/T sensor's zeroed ADC sample (outputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct FtRawVars {
    /// Zeroed ADC sample, sensor frame x (along the EE axis)
    #[output(name = "ft.raw.fx", unit = "N")]
    pub a: Real,
    /// Zeroed ADC sample, sensor frame z
    #[output(name = "ft.raw.fz", unit = "N")]
    pub b: Real,
    /// Zeroed ADC sample, moment about the wrist axis
    #[output(name = "ft.raw.my", unit = "N.m")]
    pub c: Real,
}

/// Handles of the F/T sensor's filtered sample (outputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct FtFilteredVars {
    /// Bessel-filtered sample, sensor frame x
    #[output(name = "ft.filtered.fx", unit = "N")]
    pub a: Real,
    /// Bessel-filtered sample, sensor frame z
    #[output(name = "ft.filtered.fz", unit = "N")]
    pub b: Real,
    /// Bessel-filtered sample, moment about the wrist axis
    #[output(name = "ft.filtered.my", unit = "N.m")]
    pub c: Real,
}

/// Handles of the sensed wrench on the foot (outputs).
#[derive(Debug, Clone, Copy, Variables)]
pub struct WrenchVars {
    /// Sensed (filtered) force on the foot at its tip, x, interface frame (to the jumper's
    /// tip.fx)
    #[output(name = "wrench.fx", unit = "N")]
    pub a: Real,
    /// Sensed (filtered) force on the foot at its tip, z, interface frame
    #[output(name = "wrench.fz", unit = "N")]
    pub b: Real,
    /// Sensed (filtered) moment on the foot about +y at its tip
    #[output(name = "wrench.my", unit = "N.m")]
    pub c: Real,
}

/// `handles()`, the `[a, b, c]` of a triple (pose, rate or wrench), for the code that
/// treats the triples alike.
macro_rules! triples {
    ($($triple:ident),*) => {$(
        impl $triple {
            /// The handles `[a, b, c]`.
            pub fn handles(self) -> [Real; 3] {
                [self.a, self.b, self.c]
            }
        }
    )*};
}

triples!(
    FtBiasVars,
    TargetVars,
    TargetRateVars,
    ContactVars,
    EeVars,
    MeasuredVars,
    EeRateVars,
    FtRawVars,
    FtFilteredVars,
    WrenchVars
);

/// The values of `plant.inertia`, by name (an FMI Enumeration).
pub static PLANT_INERTIAS: Enumeration = Enumeration {
    name: "Manipulator.PlantInertia",
    description: "The plant's inertia model",
    items: &[
        EnumItem {
            name: "full",
            value: 0,
            description: "The full Lagrangian of the link table",
        },
        EnumItem {
            name: "simplified",
            value: 1,
            description: "The published simplified model, the controller's",
        },
    ],
};

/// The values of `ft.compensation`, by name (an FMI Enumeration).
pub static COMPENSATIONS: Enumeration = Enumeration {
    name: "Manipulator.Compensation",
    description: "What the rig removes of the foot attachment's own load on the F/T transducer",
    items: &[
        EnumItem {
            name: "none",
            value: Compensation::None as i32,
            description: "The reading as the transducer gives it (zeroing removed the weight in the start pose)",
        },
        EnumItem {
            name: "gravity",
            value: Compensation::Gravity as i32,
            description: "The weight, turned with the EE's encoder angle",
        },
        EnumItem {
            name: "gravity_and_inertia",
            value: Compensation::GravityAndInertia as i32,
            description: "The weight and m a, I alpha from the encoder velocity and the commanded acceleration",
        },
    ],
};

/// The values of `ft.filter_design`, by name (an FMI Enumeration).
pub static FILTER_DESIGNS: Enumeration = Enumeration {
    name: "Manipulator.FilterDesign",
    description: "The digital design of the F/T Bessel low-pass",
    items: &[
        EnumItem {
            name: "step_invariant",
            value: 0,
            description: "Zero-order-hold equivalent",
        },
        EnumItem {
            name: "bilinear",
            value: 1,
            description: "Bilinear, pre-warped at the corner",
        },
    ],
};

/// Every variable of the model, in value-reference order.
#[derive(Debug, Clone, Copy, Variables)]
pub struct Vars {
    /// Mass of the EE attachment (the foot)
    #[parameter(name = "ee.mass", start = Attachment::default().mass, unit = "kg", min = 0.0)]
    pub ee_mass: Real,
    /// EE centre of mass along the EE axis, from the wrist axis
    #[parameter(name = "ee.cx", start = Attachment::default().cx, unit = "m")]
    pub ee_cx: Real,
    /// EE centre of mass perpendicular to the EE axis (a quarter turn towards +z)
    #[parameter(name = "ee.cz", start = Attachment::default().cz, unit = "m")]
    pub ee_cz: Real,
    /// EE Iyy about the wrist axis; must be > 0 (M's wrist row) and >= ee.mass (cx^2 + cz^2)
    #[parameter(
        name = "ee.inertia",
        start = Attachment::default().inertia,
        unit = "kg.m2",
        min = 0.0
    )]
    pub ee_inertia: Real,
    /// Distance of the interface point (the foot tip) from the wrist axis along the EE axis
    #[parameter(
        name = "ee.tip_length",
        start = Attachment::default().tip_length,
        unit = "m",
        min = 0.0,
        max = 1.0
    )]
    pub ee_tip_length: Real,
    /// Plant/model ratio of the five links' masses (mismatch study; 1 = the controller's
    /// model)
    #[parameter(name = "plant.mass_scale", start = 1.0, min = 1e-3, max = 1e3)]
    pub plant_mass_scale: Real,
    /// Plant/model ratio of the five links' inertias
    #[parameter(name = "plant.inertia_scale", start = 1.0, min = 1e-3, max = 1e3)]
    pub plant_inertia_scale: Real,
    /// Plant/model ratio of the EE mass
    #[parameter(name = "plant.ee_mass_scale", start = 1.0, min = 1e-3, max = 1e3)]
    pub plant_ee_mass_scale: Real,
    /// Plant/model ratio of the EE inertia
    #[parameter(name = "plant.ee_inertia_scale", start = 1.0, min = 1e-3, max = 1e3)]
    pub plant_ee_inertia_scale: Real,
    /// The plant's inertia: 0 the full Lagrangian of the link table (coupled mass matrix,
    /// Coriolis and centrifugal terms: a physical arm); 1 the published simplified model
    /// (no coupling terms), the controller's
    #[parameter(name = "plant.inertia", start = 0, enumeration = PLANT_INERTIAS)]
    pub plant_inertia: Integer,
    /// Scale of the plant's gear drag table (0 = no drag)
    #[parameter(name = "plant.drag_scale", start = 1.0, min = 0.0, max = 1e3)]
    pub plant_drag_scale: Real,
    /// Scale of the controller model's gear drag table (0 = no drag compensation)
    #[parameter(name = "model.drag_scale", start = 1.0, min = 0.0, max = 1e3)]
    pub model_drag_scale: Real,
    /// Gravitational acceleration, along -z of the robot frame
    #[parameter(start = 9.81, unit = "m/s2", min = 0.0)]
    pub gravity: Real,
    /// Rate of the control loop and of the encoder and F/T sampling
    #[parameter(start = 10_000.0, unit = "Hz", min = 1.0, max = 1e7)]
    pub control_rate: Real,
    /// Largest step of the plant's RK4 integrator (equal steps fill each control period)
    #[parameter(start = 1e-5, unit = "s", min = 1e-9, max = 1e-2)]
    pub internal_step: Real,
    /// Encoder counts per motor revolution
    #[parameter(name = "encoder.counts_per_revolution", start = 4096, min = 1)]
    pub encoder_counts: Integer,
    /// First-order low-pass on the backward-difference joint velocity (0 = none)
    #[parameter(
        name = "encoder.velocity_cutoff",
        start = 250.0,
        unit = "Hz",
        min = 0.0
    )]
    pub velocity_cutoff: Real,
    /// F/T force channels' ADC range: +-this
    #[parameter(name = "ft.force_full_scale", start = 50.0, unit = "N", min = 1e-6)]
    pub ft_force_full_scale: Real,
    /// F/T moment channel's ADC range: +-this
    #[parameter(name = "ft.moment_full_scale", start = 2.0, unit = "N.m", min = 1e-6)]
    pub ft_moment_full_scale: Real,
    /// ADC resolution of every F/T channel
    #[parameter(name = "ft.adc_bits", start = 12, min = 2, max = 24)]
    pub ft_adc_bits: Integer,
    /// -3 dB corner of the analog 4th-order Bessel prototype of the F/T channels' low-pass
    #[parameter(name = "ft.corner", start = 2500.0, unit = "Hz", min = 1e-3)]
    pub ft_corner: Real,
    /// Digital design of the Bessel low-pass: 0 step-invariant (zero-order-hold equivalent:
    /// the analog step response at every sample, 0.84 % overshoot; half a sample more
    /// delay), 1 bilinear pre-warped at the corner (exact -3 dB at the corner, least delay;
    /// 9.3 % overshoot at fs/4)
    #[parameter(name = "ft.filter_design", start = 0, enumeration = FILTER_DESIGNS)]
    pub ft_filter_design: Integer,
    /// Mass of the foot attachment beyond the F/T transducer (part of ee.mass), whose
    /// weight and inertia the transducer reads besides the contact (0: none)
    #[parameter(name = "ft.attachment_mass", start = 0.0, unit = "kg", min = 0.0)]
    pub ft_attachment_mass: Real,
    /// The attachment's centre of mass along the EE axis from the wrist axis
    #[parameter(name = "ft.attachment_cx", start = 0.040, unit = "m")]
    pub ft_attachment_cx: Real,
    /// The attachment's centre of mass a quarter turn from the EE axis
    #[parameter(name = "ft.attachment_cz", start = 0.0, unit = "m")]
    pub ft_attachment_cz: Real,
    /// The attachment's Iyy about its own centre of mass
    #[parameter(name = "ft.attachment_inertia", start = 0.0, unit = "kg.m2", min = 0.0)]
    pub ft_attachment_inertia: Real,
    /// What the rig removes of the attachment's own load before the filter: 0 none, 1 its
    /// weight (encoder angle), 2 its weight and inertia (encoder velocity, commanded
    /// acceleration)
    #[parameter(name = "ft.compensation", start = 0, enumeration = COMPENSATIONS)]
    pub ft_compensation: Integer,
    /// In contact (for the tracking statistics) while the filtered sensed force magnitude
    /// exceeds this
    #[parameter(
        name = "tracking.contact_threshold",
        start = 0.1,
        unit = "N",
        min = 0.0
    )]
    pub contact_threshold: Real,
    #[nested]
    pub ft_bias: FtBiasVars,
    /// Robot-frame x of the interface origin
    #[parameter(name = "frame.x", start = FrameMap::default().x, unit = "m")]
    pub frame_x: Real,
    /// Robot-frame z of the interface origin
    #[parameter(name = "frame.z", start = FrameMap::default().z, unit = "m")]
    pub frame_z: Real,
    /// Rotation of the interface axes in the robot frame (from +x towards +z)
    #[parameter(
        name = "frame.angle",
        start = FrameMap::default().angle,
        unit = "rad",
        min = -PI,
        max = PI
    )]
    pub frame_angle: Real,
    #[nested(each = JOINTS, args(each, i, ANGLE_ORIGIN[i]))]
    pub joints: [JointVars; 3],
    #[nested]
    pub target: TargetVars,
    #[nested]
    pub target_rate: TargetRateVars,
    #[nested]
    pub contact: ContactVars,
    #[nested]
    pub ee: EeVars,
    #[nested]
    pub measured: MeasuredVars,
    #[nested]
    pub ee_rate: EeRateVars,
    /// |target - actual| of the foot tip position
    #[output(name = "tracking.position_error", unit = "m")]
    pub position_error: Real,
    /// target.pitch - ee.pitch, wrapped into (-pi, pi]
    #[output(name = "tracking.angle_error", unit = "rad")]
    pub angle_error: Real,
    /// At the last control tick the filtered sensed force magnitude exceeded
    /// tracking.contact_threshold
    #[output(name = "tracking.in_contact")]
    pub in_contact: Boolean,
    /// Total time in contact: control ticks in contact x the control period
    #[output(name = "tracking.contact_time", unit = "s")]
    pub contact_time: Real,
    /// Largest foot-tip position error at a control tick in contact (0 before any contact)
    #[output(name = "tracking.peak_position_error", unit = "m")]
    pub peak_position_error: Real,
    /// RMS foot-tip position error over the contact time (time-weighted, sampled at the
    /// control ticks)
    #[output(name = "tracking.rms_position_error", unit = "m")]
    pub rms_position_error: Real,
    /// Largest |pitch error| at a control tick in contact
    #[output(name = "tracking.peak_angle_error", unit = "rad")]
    pub peak_angle_error: Real,
    /// RMS pitch error over the contact time
    #[output(name = "tracking.rms_angle_error", unit = "rad")]
    pub rms_angle_error: Real,
    #[nested]
    pub ft_raw: FtRawVars,
    #[nested]
    pub ft_filtered: FtFilteredVars,
    #[nested]
    pub wrench: WrenchVars,
    /// The target pose is unreachable; the arm tracks the nearest reachable pose
    #[output]
    pub workspace_clamped: Boolean,
    /// A motor was at its torque limit at the last control tick
    #[output]
    pub saturated: Boolean,
    /// Control ticks with a motor at its torque limit, since the start
    #[output]
    pub saturation_count: Integer,
}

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
        let attached = Attached {
            mass: s[v.ft_attachment_mass],
            cx: s[v.ft_attachment_cx],
            cz: s[v.ft_attachment_cz],
            inertia: s[v.ft_attachment_inertia],
        };
        let (ee_mass, ee_inertia) = (s[v.ee_mass], s[v.ee_inertia]);
        let about_wrist = attached.inertia
            + attached.mass * (attached.cx * attached.cx + attached.cz * attached.cz);
        if attached.mass > ee_mass || about_wrist > ee_inertia * (1.0 + 1e-12) {
            return Err(e(format!(
                "the foot attachment (ft.attachment_mass {} kg, {about_wrist:.3e} kg.m2 about the wrist axis) is part of the end-effector and cannot outweigh it (ee.mass {ee_mass} kg, ee.inertia {ee_inertia:.3e} kg.m2): lower the attachment or raise ee.mass/ee.inertia",
                attached.mass
            )));
        }
        // The kit refuses a value that is no item of COMPENSATIONS.
        let compensation = Compensation::from_code(s[v.ft_compensation]).unwrap_or_default();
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
            ft_attached: attached,
            ft_compensation: compensation,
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

    fn read(s: &Store, [x, z, angle]: [Real; 3]) -> Pose {
        Pose::new(s[x], s[z], s[angle])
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
            &Self::read(s, self.v.target.handles()),
            &Self::read(s, self.v.target_rate.handles()),
        )
    }

    fn write(&self, s: &mut Store, rig: &Rig, x: &RigState, target: &Solution) {
        let v = self.v;
        let (pose, rate) = rig.interface_pose(x);
        for ([a, b, c], val) in [(v.ee.handles(), pose), (v.ee_rate.handles(), rate)] {
            s[a] = val.x;
            s[b] = val.z;
            s[c] = val.angle;
        }
        let known = rig.measured_pose(x);
        s[v.measured.a] = known.x;
        s[v.measured.b] = known.z;
        s[v.measured.c] = known.angle;
        let wanted = Self::read(s, v.target.handles());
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
        for ([a, b, c], f) in [
            (v.ft_raw.handles(), x.ft_raw),
            (v.ft_filtered.handles(), x.ft_filtered),
            (v.wrench.handles(), [w.fx, w.fz, w.my]),
        ] {
            s[a] = f[0];
            s[b] = f[1];
            s[c] = f[2];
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
        let v = Vars::declare(t);
        // Direct feedthrough: the joint targets (inverse kinematics) and the tracking
        // errors follow the target pose; everything else, the contact wrench's effect
        // included, moves only in doStep.
        let pose = [v.target.a.into(), v.target.b.into(), v.target.c.into()];
        let targets = v.joints.map(|j| j.target_angle.into());
        t.feedthrough(&targets, &pose);
        t.feedthrough(&[v.workspace_clamped.into()], &pose);
        t.feedthrough(&[v.position_error.into()], &[pose[0], pose[1]]);
        t.feedthrough(&[v.angle_error.into()], &[pose[2]]);
        // At initialization the arm starts at rest where the target pose puts it
        // (inverse kinematics, then its sag under gravity): its joints, their
        // torques, the foot and what the rig measures follow the whole pose; the
        // foot's pitch is the target's (the wrist takes what the other joints
        // leave), so its angle error starts at 0 whatever the pose.
        let at_start: Vec<fmu_kit::VarRef> = v
            .joints
            .iter()
            .flat_map(|j| [j.angle, j.torque, j.motor_torque, j.measured_angle])
            .chain([v.ee.a, v.ee.b, v.position_error])
            .chain(v.measured.handles())
            .map(Into::into)
            .collect();
        t.initial_feedthrough(&at_start, &pose);
        t.initial_feedthrough(&[v.ee.c.into()], &[pose[2]]);
        t.initial_feedthrough(&[v.angle_error.into()], &[]);
        v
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
        let wanted = Self::read(s, self.v.target.handles());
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
            let wanted = Self::read(s, self.v.target.handles());
            s.warn(Self::clamp_message(
                &wanted,
                &target,
                &format!("t = {time} s"),
            ));
        }
        self.clamp_episode = target.clamped;
        let wanted = Self::read(s, self.v.target.handles());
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
