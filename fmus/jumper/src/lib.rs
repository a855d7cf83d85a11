//! Muscle-powered planar jumper FMU (fmus/jumper/README.md): a small rabbit's body, thigh,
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

use body::{Body, Capsules, Wrench};
use dynamics::{Inputs, Jumper as Physics, State};
use fmu_kit::{
    Boolean, Context, DefaultExperiment, EnumItem, Enumeration, Integer, Model, ModelError,
    ModelInfo, Real, StateError, StateReader, StateWriter, StepOutcome, Store, TableBuilder,
    Variables,
};
use jump::{JumpRecord, Sample, TakeOff};
use limits::{LimitLaw, Range};
use muscle::{Hill, StateDependent};
use muscles::{Extensor, NAMES};
use nalgebra::Vector4;
use std::f64::consts::PI;

const DEG: f64 = PI / 180.0;

/// Handles of one joint and its extensor: `<j>.<field>`, the extensor's
/// `<j>_extensor.<field>`, with the defaults `range` and `m`.
#[derive(Debug, Clone, Copy, Variables)]
#[variables(prefix = "{j}.", args(j: &str, range: &Range, m: &Extensor))]
pub struct JointVars {
    /// Lower limit of the {j} folding angle (full extension side)
    #[parameter(start = range.min, unit = "rad", min = -PI, max = PI)]
    pub min_angle: Real,
    /// Upper limit of the {j} folding angle (folded side)
    #[parameter(start = range.max, unit = "rad", min = -PI, max = PI)]
    pub max_angle: Real,
    /// Maximum isometric force
    #[parameter(name = "{j}_extensor.fmax", start = m.fmax, unit = "N", min = 0.0)]
    pub fmax: Real,
    /// Maximum shortening velocity, in resting lengths l0 per second
    #[parameter(name = "{j}_extensor.vmax", start = m.fv.vmax, unit = "1/s", min = 0.01)]
    pub vmax: Real,
    /// Hill constant h of FV1 (large h: linear, motor-like)
    #[parameter(name = "{j}_extensor.h", start = m.fv.h, min = 1e-3, max = 1e12)]
    pub hill_constant: Real,
    /// Resting length l0
    #[parameter(name = "{j}_extensor.l0", start = m.l0, unit = "m", min = 1e-4)]
    pub l0: Real,
    /// Radius of the wrapping cylinder: the constant moment arm
    #[parameter(name = "{j}_extensor.r0", start = m.r0, unit = "m", min = 0.0, max = 0.1)]
    pub r0: Real,
    /// Excitation of the {j} extensor
    #[input(name = "u_{j}", start = 0.0, min = 0.0, max = 1.0)]
    pub u: Real,
    /// {j} folding angle, 0 = full extension
    #[output(unit = "rad")]
    pub angle: Real,
    /// Rate of the folding angle
    #[output(unit = "rad/s")]
    pub rate: Real,
    /// Activation (A1)
    #[output(name = "{j}_extensor.activation")]
    pub activation: Real,
    /// Force a FV1(v) fmax
    #[output(name = "{j}_extensor.force", unit = "N")]
    pub force: Real,
    /// Shortening velocity -r0 dq/dt / l0, in l0/s
    #[output(name = "{j}_extensor.shortening_velocity", unit = "1/s")]
    pub shortening_velocity: Real,
    /// Mechanical power f v l0 (positive when shortening)
    #[output(name = "{j}_extensor.power", unit = "W")]
    pub power: Real,
    /// Cumulative mechanical work since the start
    #[output(name = "{j}_extensor.work", unit = "J")]
    pub work: Real,
    /// Work done up to the last take-off (see jump.takeoff_time)
    #[output(name = "{j}_extensor.takeoff_work", unit = "J")]
    pub takeoff_work: Real,
    /// Generalized force of the joint limit on the folding angle
    #[output(unit = "N.m")]
    pub limit_torque: Real,
}

/// Handles of the jump analysis ([`jump`]).
#[derive(Debug, Clone, Copy, Variables)]
#[variables(prefix = "jump.")]
pub struct JumpVars {
    /// The foot touches while the external force exceeds this (take-off detection)
    #[parameter(start = 0.1, unit = "N", min = 0.0)]
    pub contact_threshold: Real,
    /// Centre-of-mass height at the start
    #[local(unit = "m")]
    pub start_com_z: Real,
    /// Total mass times gravity
    #[output(name = "body_weight", unit = "N")]
    pub body_weight: Real,
    /// The external force exceeded jump.contact_threshold at the last communication point
    #[output]
    pub in_contact: Boolean,
    /// Number of take-offs (losses of contact while the centre of mass rises); the last one
    /// is the jump
    #[output]
    pub takeoffs: Integer,
    /// Time of the last take-off (0 before any: see jump.takeoffs)
    #[output(unit = "s")]
    pub takeoff_time: Real,
    /// Centre-of-mass height at the last take-off
    #[output(unit = "m")]
    pub takeoff_com_z: Real,
    /// Centre-of-mass vertical velocity at the last take-off
    #[output(unit = "m/s")]
    pub takeoff_com_vz: Real,
    /// Jump height: ballistic apex of the centre of mass after the last take-off, above its
    /// start height (0 before any take-off)
    #[output(unit = "m")]
    pub height: Real,
    /// Time of the first take-off (0 before any); differs from jump.takeoff_time when the
    /// foot touched again
    #[output(unit = "s")]
    pub first_takeoff_time: Real,
    /// Ballistic apex of the centre of mass after the first take-off, above its start height
    #[output(unit = "m")]
    pub first_height: Real,
    /// Centre-of-mass height at the first take-off
    #[local(unit = "m")]
    pub first_com_z: Real,
    /// Centre-of-mass vertical velocity at the first take-off
    #[local(unit = "m/s")]
    pub first_com_vz: Real,
    /// Total muscle work up to the last take-off
    #[output(unit = "J")]
    pub takeoff_work: Real,
    /// Largest vertical external force on the foot so far (peak ground reaction force)
    #[output(unit = "N")]
    pub peak_force: Real,
    /// jump.peak_force in body weights
    #[output]
    pub peak_force_bw: Real,
}

const SEGMENTS: [&str; 3] = ["thigh", "shank", "foot"];

/// The values of `capsules`, by name (an FMI Enumeration).
pub static CAPSULES: Enumeration = Enumeration {
    name: "Jumper.Capsules",
    description: "Where a segment capsule's hemispherical caps lie",
    items: &[
        EnumItem {
            name: "beyond_joints",
            value: Capsules::BeyondJoints as i32,
            description: "MuJoCo's fromto capsule: cylinder joint to joint, caps beyond (L + 2r tip to tip)",
        },
        EnumItem {
            name: "within_joints",
            value: Capsules::WithinJoints as i32,
            description: "The capsule spans the segment tip to tip, caps inside the joints",
        },
    ],
};

/// The values of `solver`, by name (an FMI Enumeration).
pub static SOLVERS: Enumeration = Enumeration {
    name: "Jumper.Solver",
    description: "The integrator inside doStep",
    items: &[
        EnumItem {
            name: "cvode",
            value: SOLVER_CVODE,
            description: "CVODE: BDF with a dense direct solver, tolerances rtol/atol",
        },
        EnumItem {
            name: "rk4",
            value: SOLVER_RK4,
            description: "Fixed-step RK4 with internal_step",
        },
    ],
};

/// Every variable of the model, in value-reference order.
#[derive(Debug, Clone, Copy, Variables)]
pub struct Vars {
    /// Mass of the body, a point mass at the hip
    #[parameter(name = "body.mass", start = Body::default().body_mass, unit = "kg", min = 1e-6)]
    pub body_mass: Real,
    /// Mass of the segment (uniform capsule)
    #[parameter(
        each = SEGMENTS,
        name = "{each}.mass",
        start = Body::default().segment_mass[i],
        unit = "kg",
        min = 1e-6
    )]
    pub segment_mass: [Real; 3],
    /// Segment length, joint to joint (foot: ankle to tip)
    #[parameter(
        each = SEGMENTS,
        name = "{each}.length",
        start = Body::default().segment_length[i],
        unit = "m",
        min = 1e-4
    )]
    pub segment_length: [Real; 3],
    /// Radius of every segment capsule (inertia only)
    #[parameter(start = Body::default().segment_radius, unit = "m", min = 0.0)]
    pub segment_radius: Real,
    /// Segment capsules: 0 caps beyond the joints (MuJoCo's fromto), 1 caps inside them
    #[parameter(start = Body::default().capsules as i32, enumeration = CAPSULES)]
    pub capsules: Integer,
    /// Gravitational acceleration, along -z
    #[parameter(start = Physics::default().gravity, unit = "m/s2", min = 0.0)]
    pub gravity: Real,
    /// tau_act of A1
    #[parameter(start = Physics::default().activation.tau_act, unit = "s", min = 1e-5)]
    pub activation_time_constant: Real,
    /// tau_deact of A1
    #[parameter(start = Physics::default().activation.tau_deact, unit = "s", min = 1e-5)]
    pub deactivation_time_constant: Real,
    /// Joint-limit stiffness, N.m per rad of penetration
    #[parameter(
        name = "limit.stiffness",
        start = Physics::default().limits.stiffness,
        unit = "N.m",
        min = 0.0
    )]
    pub limit_stiffness: Real,
    /// Joint-limit damping time: damping = stiffness * damping_time
    #[parameter(
        name = "limit.damping_time",
        start = Physics::default().limits.damping_time,
        unit = "s",
        min = 0.0
    )]
    pub limit_damping_time: Real,
    /// Knee folding angle at the start
    #[parameter(
        name = "initial.knee_angle",
        start = 135.0 * DEG,
        unit = "rad",
        min = -PI,
        max = PI
    )]
    pub initial_knee_angle: Real,
    /// Ankle folding angle at the start
    #[parameter(
        name = "initial.ankle_angle",
        start = 135.0 * DEG,
        unit = "rad",
        min = -PI,
        max = PI
    )]
    pub initial_ankle_angle: Real,
    /// Height of the foot tip at the start (sets the body height)
    #[parameter(start = 0.0, unit = "m")]
    pub tip_height0: Real,
    /// Step of the internal fixed-step RK4 integrator
    #[parameter(start = 1e-5, unit = "s", min = 1e-8, max = 1e-3)]
    pub internal_step: Real,
    #[nested(
        each = NAMES,
        args(each, &Physics::default().ranges[i], &Physics::default().muscles[i])
    )]
    pub joints: [JointVars; 3],
    /// External force on the foot tip, x (world frame)
    #[input(name = "tip.fx", start = 0.0, unit = "N")]
    pub tip_fx: Real,
    /// External force on the foot tip, z (world frame)
    #[input(name = "tip.fz", start = 0.0, unit = "N")]
    pub tip_fz: Real,
    /// External moment on the foot about +y (conjugate to -pitch)
    #[input(name = "tip.my", start = 0.0, unit = "N.m")]
    pub tip_my: Real,
    /// Foot tip x
    #[output(name = "tip.x", unit = "m")]
    pub tip_x: Real,
    /// Foot tip z
    #[output(name = "tip.z", unit = "m")]
    pub tip_z: Real,
    /// Foot direction phi3, from -z towards +x (rotation about -y)
    #[output(name = "tip.pitch", unit = "rad")]
    pub tip_pitch: Real,
    /// Foot tip velocity x
    #[output(name = "tip.vx", unit = "m/s")]
    pub tip_vx: Real,
    /// Foot tip velocity z
    #[output(name = "tip.vz", unit = "m/s")]
    pub tip_vz: Real,
    /// d(tip.pitch)/dt
    #[output(name = "tip.pitch_rate", unit = "rad/s")]
    pub tip_pitch_rate: Real,
    /// Height zb of the hip point
    #[output(name = "body.height", unit = "m")]
    pub body_height: Real,
    /// Vertical velocity of the hip point
    #[output(name = "body.vz", unit = "m/s")]
    pub body_vz: Real,
    /// Height of the whole-body centre of mass
    #[output(name = "com.z", unit = "m")]
    pub com_z: Real,
    /// Vertical velocity of the whole-body centre of mass
    #[output(name = "com.vz", unit = "m/s")]
    pub com_vz: Real,
    /// Predicted ballistic apex z_com + max(vz, 0)^2/(2 g)
    #[output(name = "com.ballistic_apex", unit = "m")]
    pub apex: Real,
    /// Total cumulative work of the three extensors
    #[output(unit = "J")]
    pub muscle_work: Real,
    /// Kinetic energy of the rigid bodies
    #[output(name = "energy.kinetic", unit = "J")]
    pub kinetic_energy: Real,
    /// Gravitational potential energy, 0 at the start
    #[output(name = "energy.potential", unit = "J")]
    pub potential_energy: Real,
    /// Cumulative work of the external wrench on the jumper: negative while the ground
    /// absorbs energy, rising as it returns it
    #[output(name = "energy.contact_work", unit = "J")]
    pub contact_work: Real,
    /// Cumulative work of the joint-limit torques: minus the energy the limits dissipated or
    /// hold
    #[output(name = "energy.limit_work", unit = "J")]
    pub limit_work: Real,
    #[nested]
    pub jump: JumpVars,
    /// Hip folding angle at the start: puts the tip under the hip
    #[local(name = "initial.hip_angle", unit = "rad")]
    pub initial_hip_angle: Real,
    /// Integrator inside doStep: 0 CVODE (BDF, dense direct solver, tolerances rtol/atol), 1
    /// fixed-step RK4 with internal_step
    #[parameter(start = SOLVER_CVODE, enumeration = SOLVERS)]
    pub solver: Integer,
    /// Relative tolerance of CVODE (solver 0)
    #[parameter(start = 1e-6, min = 1e-14, max = 0.1)]
    pub rtol: Real,
    /// Absolute tolerance of CVODE (solver 0), on every state (m, rad, m/s, rad/s, 1, J)
    #[parameter(start = 1e-8, min = 1e-20, max = 1.0)]
    pub atol: Real,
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
                // The kit refuses a value that is no item of CAPSULES.
                capsules: Capsules::from_value(s[v.capsules]).unwrap_or_default(),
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
        let capsules = Capsules::from_value(s[v.capsules]);
        for (i, name) in SEGMENTS.iter().enumerate() {
            let l = s[v.segment_length[i]];
            if capsules == Some(Capsules::WithinJoints) && l < 2.0 * r {
                return Err(ModelError::new(format!(
                    "{name}.length {l} m is shorter than two segment_radius ({r} m): with capsules = within_joints the capsule of a segment spans its length; lengthen the segment, reduce segment_radius or put the caps beyond the joints (capsules = beyond_joints)"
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
            // 0.4 / 1e-4 is exactly 4000 in binary floating point (0.3 / 1e-4 is not).
            stop_time: 0.4,
            step_size: 1e-4,
            tolerance: None,
        },
    };

    fn declare(t: &mut TableBuilder) -> Vars {
        Vars::declare(t)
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
