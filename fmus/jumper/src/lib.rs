//! Muscle-powered planar jumper FMU (MODELS.md §2): a small rabbit's body, thigh,
//! shank and foot as a 4-DoF planar chain (vertical body slide, hip, knee, ankle),
//! three Hill-type extensors, stiff joint limits, and the foot tip as the interface
//! point (pose and velocity out, wrench in).
//!
//! The equations are in this crate's README.md (packaged as the FMU's
//! documentation). The physics is plain Rust in [`body`], [`muscles`], [`limits`]
//! and [`dynamics`]; this file is the variable table.

pub mod body;
pub mod dynamics;
pub mod jump;
pub mod limits;
pub mod muscles;

use body::{Body, Wrench};
use dynamics::{Inputs, Jumper as Physics, State};
use fmu_kit::{
    Boolean, Context, DefaultExperiment, Integer, Model, ModelError, ModelInfo, Real, StateError,
    StateReader, StateWriter, StepOutcome, Store, TableBuilder,
};
use jump::{JumpRecord, Sample, TakeOff};
use limits::{LimitLaw, Range};
use muscle::{Hill, StateDependent};
use muscles::{Extensor, NAMES};
use nalgebra::Vector4;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Handles of one joint and its extensor.
#[derive(Debug, Clone, Copy)]
pub struct JointVars {
    /// Parameters.
    pub min_angle: Real,
    pub max_angle: Real,
    pub fmax: Real,
    pub vmax: Real,
    pub hill_constant: Real,
    pub l0: Real,
    pub r0: Real,
    /// Input.
    pub u: Real,
    /// Outputs.
    pub angle: Real,
    pub rate: Real,
    pub activation: Real,
    pub force: Real,
    pub shortening_velocity: Real,
    pub power: Real,
    pub work: Real,
    pub takeoff_work: Real,
    pub limit_torque: Real,
}

/// Handles of the jump analysis ([`jump`]).
#[derive(Debug, Clone, Copy)]
pub struct JumpVars {
    pub contact_threshold: Real,
    pub start_com_z: Real,
    pub body_weight: Real,
    pub in_contact: Boolean,
    pub takeoffs: Integer,
    pub takeoff_time: Real,
    pub takeoff_com_z: Real,
    pub takeoff_com_vz: Real,
    pub height: Real,
    pub first_takeoff_time: Real,
    pub first_height: Real,
    pub first_com_z: Real,
    pub first_com_vz: Real,
    pub takeoff_work: Real,
    pub peak_force: Real,
    pub peak_force_bw: Real,
}

#[derive(Debug, Clone, Copy)]
pub struct Vars {
    pub body_mass: Real,
    pub segment_mass: [Real; 3],
    pub segment_length: [Real; 3],
    pub segment_radius: Real,
    pub gravity: Real,
    pub activation_time_constant: Real,
    pub deactivation_time_constant: Real,
    pub limit_stiffness: Real,
    pub limit_damping_time: Real,
    pub initial_knee_angle: Real,
    pub initial_ankle_angle: Real,
    pub tip_height0: Real,
    pub internal_step: Real,
    pub joints: [JointVars; 3],
    pub tip_fx: Real,
    pub tip_fz: Real,
    pub tip_my: Real,
    pub tip_x: Real,
    pub tip_z: Real,
    pub tip_pitch: Real,
    pub tip_vx: Real,
    pub tip_vz: Real,
    pub tip_pitch_rate: Real,
    pub body_height: Real,
    pub body_vz: Real,
    pub com_z: Real,
    pub com_vz: Real,
    pub apex: Real,
    pub muscle_work: Real,
    pub kinetic_energy: Real,
    pub potential_energy: Real,
    pub contact_work: Real,
    pub limit_work: Real,
    pub jump: JumpVars,
    pub initial_hip_angle: Real,
    pub solver: Integer,
    pub rtol: Real,
    pub atol: Real,
}

const SEGMENTS: [&str; 3] = ["thigh", "shank", "foot"];

fn declare_joint(t: &mut TableBuilder, i: usize, range: &Range, m: &Extensor) -> JointVars {
    let j = NAMES[i];
    let e = format!("{j}_extensor");
    JointVars {
        min_angle: t
            .parameter_real(
                &format!("{j}.min_angle"),
                range.min,
                "rad",
                &format!("Lower limit of the {j} folding angle (full extension side)"),
            )
            .min(-std::f64::consts::PI)
            .max(std::f64::consts::PI)
            .handle(),
        max_angle: t
            .parameter_real(
                &format!("{j}.max_angle"),
                range.max,
                "rad",
                &format!("Upper limit of the {j} folding angle (folded side)"),
            )
            .min(-std::f64::consts::PI)
            .max(std::f64::consts::PI)
            .handle(),
        fmax: t
            .parameter_real(&format!("{e}.fmax"), m.fmax, "N", "Maximum isometric force")
            .min(0.0)
            .handle(),
        vmax: t
            .parameter_real(
                &format!("{e}.vmax"),
                m.fv.vmax,
                "1/s",
                "Maximum shortening velocity, in resting lengths l0 per second",
            )
            .min(0.01)
            .handle(),
        hill_constant: t
            .parameter_real(
                &format!("{e}.h"),
                m.fv.h,
                "1",
                "Hill constant h of FV1 (large h: linear, motor-like)",
            )
            .min(1e-3)
            .max(1e12)
            .handle(),
        l0: t
            .parameter_real(&format!("{e}.l0"), m.l0, "m", "Resting length l0")
            .min(1e-4)
            .handle(),
        r0: t
            .parameter_real(
                &format!("{e}.r0"),
                m.r0,
                "m",
                "Radius of the wrapping cylinder: the constant moment arm",
            )
            .min(0.0)
            .max(0.1)
            .handle(),
        u: t.input_real(
            &format!("u_{j}"),
            0.0,
            "1",
            &format!("Excitation of the {j} extensor"),
        )
        .min(0.0)
        .max(1.0)
        .handle(),
        angle: t
            .output_real(
                &format!("{j}.angle"),
                "rad",
                &format!("{j} folding angle, 0 = full extension"),
            )
            .handle(),
        rate: t
            .output_real(&format!("{j}.rate"), "rad/s", "Rate of the folding angle")
            .handle(),
        activation: t
            .output_real(&format!("{e}.activation"), "1", "Activation (A1)")
            .handle(),
        force: t
            .output_real(&format!("{e}.force"), "N", "Force a FV1(v) fmax")
            .handle(),
        shortening_velocity: t
            .output_real(
                &format!("{e}.shortening_velocity"),
                "1/s",
                "Shortening velocity -r0 dq/dt / l0, in l0/s",
            )
            .handle(),
        power: t
            .output_real(
                &format!("{e}.power"),
                "W",
                "Mechanical power f v l0 (positive when shortening)",
            )
            .handle(),
        work: t
            .output_real(
                &format!("{e}.work"),
                "J",
                "Cumulative mechanical work since the start",
            )
            .handle(),
        takeoff_work: t
            .output_real(
                &format!("{e}.takeoff_work"),
                "J",
                "Work done up to the last take-off (see jump.takeoff_time)",
            )
            .handle(),
        limit_torque: t
            .output_real(
                &format!("{j}.limit_torque"),
                "N.m",
                "Generalized force of the joint limit on the folding angle",
            )
            .handle(),
    }
}

fn declare_jump(t: &mut TableBuilder) -> JumpVars {
    JumpVars {
        contact_threshold: t
            .parameter_real(
                "jump.contact_threshold",
                0.1,
                "N",
                "The foot touches while the external force exceeds this (take-off detection)",
            )
            .min(0.0)
            .handle(),
        start_com_z: t
            .local_real("jump.start_com_z", "m", "Centre-of-mass height at the start")
            .handle(),
        body_weight: t
            .output_real("body_weight", "N", "Total mass times gravity")
            .handle(),
        in_contact: t
            .output_boolean(
                "jump.in_contact",
                "The external force exceeded jump.contact_threshold at the last communication point",
            )
            .handle(),
        takeoffs: t
            .output_integer(
                "jump.takeoffs",
                "Number of take-offs (losses of contact while the centre of mass rises); the last one is the jump",
            )
            .handle(),
        takeoff_time: t
            .output_real(
                "jump.takeoff_time",
                "s",
                "Time of the last take-off (0 before any: see jump.takeoffs)",
            )
            .handle(),
        takeoff_com_z: t
            .output_real(
                "jump.takeoff_com_z",
                "m",
                "Centre-of-mass height at the last take-off",
            )
            .handle(),
        takeoff_com_vz: t
            .output_real(
                "jump.takeoff_com_vz",
                "m/s",
                "Centre-of-mass vertical velocity at the last take-off",
            )
            .handle(),
        height: t
            .output_real(
                "jump.height",
                "m",
                "Jump height: ballistic apex of the centre of mass after the last take-off, above its start height (0 before any take-off)",
            )
            .handle(),
        first_takeoff_time: t
            .output_real(
                "jump.first_takeoff_time",
                "s",
                "Time of the first take-off (0 before any); differs from jump.takeoff_time when the foot touched again",
            )
            .handle(),
        first_height: t
            .output_real(
                "jump.first_height",
                "m",
                "Ballistic apex of the centre of mass after the first take-off, above its start height",
            )
            .handle(),
        first_com_z: t
            .local_real("jump.first_com_z", "m", "Centre-of-mass height at the first take-off")
            .handle(),
        first_com_vz: t
            .local_real("jump.first_com_vz", "m/s", "Centre-of-mass vertical velocity at the first take-off")
            .handle(),
        takeoff_work: t
            .output_real(
                "jump.takeoff_work",
                "J",
                "Total muscle work up to the last take-off",
            )
            .handle(),
        peak_force: t
            .output_real(
                "jump.peak_force",
                "N",
                "Largest vertical external force on the foot so far (peak ground reaction force)",
            )
            .handle(),
        peak_force_bw: t
            .output_real(
                "jump.peak_force_bw",
                "1",
                "jump.peak_force in body weights",
            )
            .handle(),
    }
}

/// `solver` values.
pub const SOLVER_CVODE: i32 = 0;
pub const SOLVER_RK4: i32 = 1;

/// CVODE's limit on internal steps per communication step (its default is 500).
const CVODE_MAX_STEPS: u32 = 100_000;

/// The CVODE integrator, created at the first CVODE step. It holds no state
/// between steps (every step re-initialises it at the current state), so a clone
/// of the model simply starts without one.
#[derive(Debug, Default)]
struct Integrator(Option<cvode::Cvode>);

impl Clone for Integrator {
    fn clone(&self) -> Self {
        Integrator(None)
    }
}

impl Integrator {
    fn get(&mut self, dim: usize, rtol: f64, atol: f64) -> Result<&mut cvode::Cvode, ModelError> {
        if self
            .0
            .as_ref()
            .is_none_or(|c| c.tolerances() != (rtol, atol))
        {
            self.0 = None;
            let mut c = cvode::Cvode::new(dim, rtol, atol, None)
                .map_err(|e| ModelError::new(format!("cannot set up CVODE: {e}")))?;
            c.set_max_num_steps(CVODE_MAX_STEPS)
                .map_err(|e| ModelError::new(format!("cannot set up CVODE: {e}")))?;
            self.0 = Some(c);
        }
        Ok(self.0.as_mut().expect("just created"))
    }
}

/// The model. Its whole integrated state is in the store (outputs); the hidden
/// part is the potential-energy reference, saved with the FMU state. The CVODE
/// integrator keeps nothing between steps, so it is not part of the FMU state.
#[derive(Debug, Clone)]
pub struct Jumper {
    v: Vars,
    /// Potential energy (J, zero at z = 0) of the initial configuration.
    potential_reference: f64,
    integrator: Integrator,
}

impl Jumper {
    fn physics(&self, s: &Store) -> Physics {
        let v = &self.v;
        Physics {
            body: Body {
                body_mass: s[v.body_mass],
                segment_mass: v.segment_mass.map(|h| s[h]),
                segment_length: v.segment_length.map(|h| s[h]),
                segment_radius: s[v.segment_radius],
            },
            muscles: v.joints.map(|j| Extensor {
                fmax: s[j.fmax],
                fv: Hill {
                    vmax: s[j.vmax],
                    h: s[j.hill_constant],
                },
                l0: s[j.l0],
                r0: s[j.r0],
            }),
            activation: StateDependent {
                tau_act: s[v.activation_time_constant],
                tau_deact: s[v.deactivation_time_constant],
            },
            ranges: v.joints.map(|j| Range {
                min: s[j.min_angle],
                max: s[j.max_angle],
            }),
            limits: LimitLaw {
                stiffness: s[v.limit_stiffness],
                damping_time: s[v.limit_damping_time],
            },
            gravity: s[v.gravity],
        }
    }

    fn check(&self, s: &Store) -> Result<(), ModelError> {
        let v = &self.v;
        let r = s[v.segment_radius];
        for (i, name) in SEGMENTS.iter().enumerate() {
            let l = s[v.segment_length[i]];
            if l < 2.0 * r {
                return Err(ModelError::new(format!(
                    "{name}.length {l} m is shorter than two segment_radius ({r} m): the capsule of a segment spans its length; lengthen the segment or reduce segment_radius"
                )));
            }
        }
        for (i, name) in NAMES.iter().enumerate() {
            let (lo, hi) = (s[v.joints[i].min_angle], s[v.joints[i].max_angle]);
            if lo >= hi {
                return Err(ModelError::new(format!(
                    "{name}.min_angle {lo} rad is not below {name}.max_angle {hi} rad"
                )));
            }
        }
        Ok(())
    }

    fn state(&self, s: &Store) -> State {
        let v = &self.v;
        let j = &v.joints;
        State {
            q: Vector4::new(
                s[v.body_height],
                s[j[0].angle],
                s[j[1].angle],
                s[j[2].angle],
            ),
            qd: Vector4::new(s[v.body_vz], s[j[0].rate], s[j[1].rate], s[j[2].rate]),
            activation: j.map(|j| s[j.activation]),
            work: j.map(|j| s[j.work]),
            contact_work: s[v.contact_work],
            limit_work: s[v.limit_work],
        }
    }

    /// The jump record as the store holds it.
    fn jump_record(&self, s: &Store) -> JumpRecord {
        let (j, joints) = (&self.v.jump, &self.v.joints);
        let takeoffs = s[j.takeoffs].max(0) as u32;
        JumpRecord {
            in_contact: s[j.in_contact],
            takeoffs,
            last: (takeoffs > 0).then(|| TakeOff {
                time: s[j.takeoff_time],
                com_z: s[j.takeoff_com_z],
                com_vz: s[j.takeoff_com_vz],
                work: joints.map(|m| s[m.takeoff_work]),
            }),
            first: (takeoffs > 0).then(|| TakeOff {
                time: s[j.first_takeoff_time],
                com_z: s[j.first_com_z],
                com_vz: s[j.first_com_vz],
                work: [0.0; 3],
            }),
            peak_fz: s[j.peak_force],
        }
    }

    fn write_jump(&self, s: &mut Store, r: &JumpRecord, gravity: f64) {
        let v = &self.v;
        let j = &v.jump;
        s[j.in_contact] = r.in_contact;
        s[j.takeoffs] = r.takeoffs.min(i32::MAX as u32) as i32;
        s[j.peak_force] = r.peak_fz;
        s[j.peak_force_bw] = r.peak_fz / s[j.body_weight].max(f64::MIN_POSITIVE);
        if let Some(t) = r.last {
            s[j.takeoff_time] = t.time;
            s[j.takeoff_com_z] = t.com_z;
            s[j.takeoff_com_vz] = t.com_vz;
            s[j.height] = t.apex(gravity) - s[j.start_com_z];
            s[j.takeoff_work] = t.work.iter().sum();
            for (m, w) in v.joints.iter().zip(t.work) {
                s[m.takeoff_work] = w;
            }
        }
        if let Some(t) = r.first {
            s[j.first_takeoff_time] = t.time;
            s[j.first_com_z] = t.com_z;
            s[j.first_com_vz] = t.com_vz;
            s[j.first_height] = t.apex(gravity) - s[j.start_com_z];
        }
    }

    fn inputs(&self, s: &Store) -> Inputs {
        let v = &self.v;
        Inputs {
            u: v.joints.map(|j| s[j.u]),
            wrench: Wrench {
                fx: s[v.tip_fx],
                fz: s[v.tip_fz],
                my: s[v.tip_my],
            },
        }
    }

    /// Writes the state and every quantity computed from it.
    fn write(&self, s: &mut Store, p: &Physics, x: &State) {
        let v = self.v;
        s[v.body_height] = x.q[0];
        s[v.body_vz] = x.qd[0];
        let forces = p.muscle_forces(x);
        let limits = p.limit_torques(x);
        for (i, j) in v.joints.iter().enumerate() {
            let m = &p.muscles[i];
            let rate = x.qd[i + 1];
            s[j.angle] = x.q[i + 1];
            s[j.rate] = rate;
            s[j.activation] = x.activation[i];
            s[j.force] = forces[i];
            s[j.shortening_velocity] = m.shortening_velocity(rate);
            s[j.power] = m.power(forces[i], rate);
            s[j.work] = x.work[i];
            s[j.limit_torque] = limits[i];
        }
        let tip = p.body.tip(&x.q, &x.qd);
        s[v.tip_x] = tip.x;
        s[v.tip_z] = tip.z;
        s[v.tip_pitch] = tip.pitch;
        s[v.tip_vx] = tip.vx;
        s[v.tip_vz] = tip.vz;
        s[v.tip_pitch_rate] = tip.pitch_rate;
        let (z, vz) = p.body.centre_of_mass(&x.q, &x.qd);
        s[v.com_z] = z;
        s[v.com_vz] = vz;
        s[v.apex] = jump::ballistic_apex(z, vz, p.gravity);
        s[v.muscle_work] = x.work.iter().sum();
        s[v.kinetic_energy] = p.body.kinetic_energy(&x.q, &x.qd);
        s[v.potential_energy] = p.body.potential_energy(&x.q, p.gravity) - self.potential_reference;
        s[v.contact_work] = x.contact_work;
        s[v.limit_work] = x.limit_work;
    }
}

impl Model for Jumper {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "jumper",
        model_name: "Muscle-powered planar jumper",
        description: "Small rabbit's body, thigh, shank and foot as a planar 4-DoF chain driven by three Hill-type extensors; foot tip pose out, tip wrench in",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 0.3,
            step_size: 1e-4,
            tolerance: None,
        },
    };

    fn declare(t: &mut TableBuilder) -> Vars {
        let b = Body::default();
        let phys = Physics::default();
        let body_mass = t
            .parameter_real(
                "body.mass",
                b.body_mass,
                "kg",
                "Mass of the body, a point mass at the hip",
            )
            .min(1e-6)
            .handle();
        let segment_mass = [0, 1, 2].map(|i| {
            t.parameter_real(
                &format!("{}.mass", SEGMENTS[i]),
                b.segment_mass[i],
                "kg",
                "Mass of the segment (uniform capsule)",
            )
            .min(1e-6)
            .handle()
        });
        let segment_length = [0, 1, 2].map(|i| {
            t.parameter_real(
                &format!("{}.length", SEGMENTS[i]),
                b.segment_length[i],
                "m",
                "Segment length, joint to joint (foot: ankle to tip)",
            )
            .min(1e-4)
            .handle()
        });
        let segment_radius = t
            .parameter_real(
                "segment_radius",
                b.segment_radius,
                "m",
                "Radius of every segment capsule (inertia only)",
            )
            .min(0.0)
            .handle();
        let gravity = t
            .parameter_real(
                "gravity",
                phys.gravity,
                "m/s2",
                "Gravitational acceleration, along -z",
            )
            .min(0.0)
            .handle();
        let activation_time_constant = t
            .parameter_real(
                "activation_time_constant",
                phys.activation.tau_act,
                "s",
                "tau_act of A1",
            )
            .min(1e-5)
            .handle();
        let deactivation_time_constant = t
            .parameter_real(
                "deactivation_time_constant",
                phys.activation.tau_deact,
                "s",
                "tau_deact of A1",
            )
            .min(1e-5)
            .handle();
        let limit_stiffness = t
            .parameter_real(
                "limit.stiffness",
                phys.limits.stiffness,
                "N.m",
                "Joint-limit stiffness, N.m per rad of penetration",
            )
            .min(0.0)
            .handle();
        let limit_damping_time = t
            .parameter_real(
                "limit.damping_time",
                phys.limits.damping_time,
                "s",
                "Joint-limit damping time: damping = stiffness * damping_time",
            )
            .min(0.0)
            .handle();
        let initial_knee_angle = t
            .parameter_real(
                "initial.knee_angle",
                135.0 * DEG,
                "rad",
                "Knee folding angle at the start",
            )
            .min(-std::f64::consts::PI)
            .max(std::f64::consts::PI)
            .handle();
        let initial_ankle_angle = t
            .parameter_real(
                "initial.ankle_angle",
                135.0 * DEG,
                "rad",
                "Ankle folding angle at the start",
            )
            .min(-std::f64::consts::PI)
            .max(std::f64::consts::PI)
            .handle();
        let tip_height0 = t
            .parameter_real(
                "tip_height0",
                0.0,
                "m",
                "Height of the foot tip at the start (sets the body height)",
            )
            .handle();
        let internal_step = t
            .parameter_real(
                "internal_step",
                1e-5,
                "s",
                "Step of the internal fixed-step RK4 integrator",
            )
            .min(1e-8)
            .max(1e-3)
            .handle();
        let joints = [0, 1, 2].map(|i| declare_joint(t, i, &phys.ranges[i], &phys.muscles[i]));
        let tip_fx = t
            .input_real(
                "tip.fx",
                0.0,
                "N",
                "External force on the foot tip, x (world frame)",
            )
            .handle();
        let tip_fz = t
            .input_real(
                "tip.fz",
                0.0,
                "N",
                "External force on the foot tip, z (world frame)",
            )
            .handle();
        let tip_my = t
            .input_real(
                "tip.my",
                0.0,
                "N.m",
                "External moment on the foot about +y (conjugate to -pitch)",
            )
            .handle();
        let tip_x = t.output_real("tip.x", "m", "Foot tip x").handle();
        let tip_z = t.output_real("tip.z", "m", "Foot tip z").handle();
        let tip_pitch = t
            .output_real(
                "tip.pitch",
                "rad",
                "Foot direction phi3, from -z towards +x (rotation about -y)",
            )
            .handle();
        let tip_vx = t
            .output_real("tip.vx", "m/s", "Foot tip velocity x")
            .handle();
        let tip_vz = t
            .output_real("tip.vz", "m/s", "Foot tip velocity z")
            .handle();
        let tip_pitch_rate = t
            .output_real("tip.pitch_rate", "rad/s", "d(tip.pitch)/dt")
            .handle();
        let body_height = t
            .output_real("body.height", "m", "Height zb of the hip point")
            .handle();
        let body_vz = t
            .output_real("body.vz", "m/s", "Vertical velocity of the hip point")
            .handle();
        let com_z = t
            .output_real("com.z", "m", "Height of the whole-body centre of mass")
            .handle();
        let com_vz = t
            .output_real(
                "com.vz",
                "m/s",
                "Vertical velocity of the whole-body centre of mass",
            )
            .handle();
        let apex = t
            .output_real(
                "com.ballistic_apex",
                "m",
                "Predicted ballistic apex z_com + max(vz, 0)^2/(2 g)",
            )
            .handle();
        let muscle_work = t
            .output_real(
                "muscle_work",
                "J",
                "Total cumulative work of the three extensors",
            )
            .handle();
        let kinetic_energy = t
            .output_real("energy.kinetic", "J", "Kinetic energy of the rigid bodies")
            .handle();
        let potential_energy = t
            .output_real(
                "energy.potential",
                "J",
                "Gravitational potential energy, 0 at the start",
            )
            .handle();
        let contact_work = t
            .output_real(
                "energy.contact_work",
                "J",
                "Cumulative work of the external wrench on the jumper: negative while the ground absorbs energy, rising as it returns it",
            )
            .handle();
        let limit_work = t
            .output_real(
                "energy.limit_work",
                "J",
                "Cumulative work of the joint-limit torques: minus the energy the limits dissipated or hold",
            )
            .handle();
        let jump = declare_jump(t);
        let initial_hip_angle = t
            .local_real(
                "initial.hip_angle",
                "rad",
                "Hip folding angle at the start: puts the tip under the hip",
            )
            .handle();
        let solver = t
            .parameter_integer(
                "solver",
                SOLVER_CVODE,
                "Integrator inside doStep: 0 CVODE (BDF, dense direct solver, tolerances rtol/atol), 1 fixed-step RK4 with internal_step",
            )
            .min(0)
            .max(1)
            .handle();
        let rtol = t
            .parameter_real("rtol", 1e-6, "1", "Relative tolerance of CVODE (solver 0)")
            .min(1e-14)
            .max(0.1)
            .handle();
        let atol = t
            .parameter_real(
                "atol",
                1e-8,
                "1",
                "Absolute tolerance of CVODE (solver 0), on every state (m, rad, m/s, rad/s, 1, J)",
            )
            .min(1e-20)
            .max(1.0)
            .handle();
        Vars {
            body_mass,
            segment_mass,
            segment_length,
            segment_radius,
            gravity,
            activation_time_constant,
            deactivation_time_constant,
            limit_stiffness,
            limit_damping_time,
            initial_knee_angle,
            initial_ankle_angle,
            tip_height0,
            internal_step,
            joints,
            tip_fx,
            tip_fz,
            tip_my,
            tip_x,
            tip_z,
            tip_pitch,
            tip_vx,
            tip_vz,
            tip_pitch_rate,
            body_height,
            body_vz,
            com_z,
            com_vz,
            apex,
            muscle_work,
            kinetic_energy,
            potential_energy,
            contact_work,
            limit_work,
            jump,
            initial_hip_angle,
            solver,
            rtol,
            atol,
        }
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(Jumper {
            v,
            potential_reference: 0.0,
            integrator: Integrator::default(),
        })
    }

    fn initialize(&mut self, s: &mut Store, _: &Context) -> Result<(), ModelError> {
        self.check(s)?;
        let p = self.physics(s);
        let v = self.v;
        let (knee, ankle) = (s[v.initial_knee_angle], s[v.initial_ankle_angle]);
        let hip = p.body.hip_angle_for_tip_under_hip(knee, ankle);
        s[v.initial_hip_angle] = hip;
        for (i, (name, q)) in NAMES.iter().zip([hip, knee, ankle]).enumerate() {
            let r = p.ranges[i];
            if q < r.min - 1e-12 || q > r.max + 1e-12 {
                s.warn(format!(
                    "the initial {name} angle {:.2} deg lies outside {name}'s limits [{:.2}, {:.2}] deg: the limit pushes it back at the start",
                    q / DEG,
                    r.min / DEG,
                    r.max / DEG
                ));
            }
        }
        let mut q = Vector4::new(0.0, hip, knee, ankle);
        q[0] = s[v.tip_height0] - p.body.joint_points(&q)[3].1;
        let x = State {
            q,
            qd: Vector4::zeros(),
            activation: [0.0; 3],
            work: [0.0; 3],
            contact_work: 0.0,
            limit_work: 0.0,
        };
        self.potential_reference = p.body.potential_energy(&x.q, p.gravity);
        self.write(s, &p, &x);
        s[v.jump.start_com_z] = s[v.com_z];
        s[v.jump.body_weight] = p.body.total_mass() * p.gravity;
        self.write_jump(s, &JumpRecord::default(), p.gravity);
        Ok(())
    }

    fn calculate(&mut self, s: &mut Store, _time: f64) -> Result<(), ModelError> {
        // Every output is a function of the state alone: inputs act through doStep.
        let p = self.physics(s);
        let x = self.state(s);
        self.write(s, &p, &x);
        Ok(())
    }

    fn do_step(&mut self, s: &mut Store, time: f64, step: f64) -> Result<StepOutcome, ModelError> {
        let p = self.physics(s);
        let x = self.state(s);
        let input = self.inputs(s);
        let v = self.v;
        let mut record = self.jump_record(s);
        record.observe(
            &Sample {
                time,
                fx: input.wrench.fx,
                fz: input.wrench.fz,
                com_z: s[v.com_z],
                com_vz: s[v.com_vz],
                work: x.work,
            },
            s[v.jump.contact_threshold],
        );
        self.write_jump(s, &record, p.gravity);
        let next = match s[v.solver] {
            SOLVER_RK4 => p
                .advance(&x, &input, step, s[v.internal_step])
                .map_err(|e| ModelError::new(e.0))?,
            _ => {
                let c = self.integrator.get(dynamics::N, s[v.rtol], s[v.atol])?;
                p.advance_cvode(&x, &input, step, c)
                    .map_err(|e| ModelError::new(e.0))?
                    .0
            }
        };
        if !next.q.iter().chain(next.qd.iter()).all(|x| x.is_finite()) {
            return Err(ModelError::new(
                "the state became non-finite: the integration diverged; with solver = 1 (RK4) reduce internal_step (stiff joint limits need about 10 us at the default limit.stiffness) or limit.stiffness; with solver = 0 (CVODE) tighten rtol/atol",
            ));
        }
        self.write(s, &p, &next);
        Ok(StepOutcome::Complete)
    }

    fn save_state(&self, out: &mut StateWriter) {
        out.f64(self.potential_reference);
    }

    fn load_state(&mut self, input: &mut StateReader<'_>) -> Result<(), StateError> {
        self.potential_reference = input.f64()?;
        Ok(())
    }
}

fmu_kit::export_fmu!(Jumper);
