//! Virtual aquarium FMU (fmus/aquarium/README.md): the frog-swimming rig's water. The foot is
//! a flat plate rotating about the ankle axis, with a planform from four presets
//! (equal area 6 cm^2, AR 0.74, 1.4, 2.9, 4.9) or a table; quasi-steady blade
//! elements with added mass, plate inertia, a rotary damping and a rotation stop.
//! Torque and body velocity in; foot angle, rate, normal force and moment out.
//!
//! The equations are in this crate's README.md (packaged as the FMU's
//! documentation). The physics is plain Rust in [`planform`], [`blade`] and
//! [`foot`], usable without the FMU (a robot emulator links the same code); this
//! file is the variable table.

pub mod blade;
pub mod foot;
pub mod planform;

use blade::{BladeElements, Water};
use fmu_kit::{
    Context, DefaultExperiment, EnumItem, Enumeration, Integer, Model, ModelError, ModelInfo, Real,
    StepOutcome, Store, StringVar, TableBuilder, Variables,
};
use foot::{Drive, Foot, State, Stop};
use planform::{Planform, Preset};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// `foot.preset` value that takes the planform from `foot.table`.
pub const PRESET_TABLE: i32 = 4;

/// `foot.table`'s start value (a placeholder: used only with `foot.preset = 4`).
pub const DEFAULT_TABLE: &str = "0 0.01; 0.03 0.03";

/// The values of `foot.preset`, by name (an FMI Enumeration).
pub static PLANFORMS: Enumeration = Enumeration {
    name: "Aquarium.Planform",
    description: "The foot's planform",
    items: &[
        EnumItem {
            name: "ar074",
            value: Preset::Ar074 as i32,
            description: "AR 0.74, short and broad",
        },
        EnumItem {
            name: "natural",
            value: Preset::Natural as i32,
            description: "AR 1.4, the natural Xenopus foot",
        },
        EnumItem {
            name: "ar29",
            value: Preset::Ar29 as i32,
            description: "AR 2.9",
        },
        EnumItem {
            name: "ar49",
            value: Preset::Ar49 as i32,
            description: "AR 4.9, long and narrow",
        },
        EnumItem {
            name: "table",
            value: PRESET_TABLE,
            description: "The chord table foot.table",
        },
    ],
};

/// Every variable of the model, in value-reference order.
#[derive(Debug, Clone, Copy, Variables)]
pub struct Vars {
    /// Planform: 0 AR 0.74, 1 AR 1.4 (natural Xenopus foot), 2 AR 2.9, 3 AR 4.9 (trapezoids of
    /// 6 cm2, toe 3x heel width, heel on the ankle axis), 4 the table foot.table
    #[parameter(name = "foot.preset", start = Preset::Natural as i32, enumeration = PLANFORMS)]
    pub preset: Integer,
    /// Planform table used with foot.preset = 4: "r c; r c; ...", chord width c (m) at
    /// distance r (m) from the ankle, linear in between, r increasing
    #[parameter(name = "foot.table", start = DEFAULT_TABLE)]
    pub table: StringVar,
    /// Moment of inertia of the plate about the ankle (without added mass)
    #[parameter(name = "foot.inertia", start = 1e-6, unit = "kg.m2", min = 1e-12)]
    pub plate_inertia: Real,
    /// Rotary viscous damping of the foot about the ankle: a torque -b rate on the foot (the
    /// rig's foot servo: its friction, or a torque calibration reading high); 0 = none
    #[parameter(name = "foot.damping", start = 0.0, unit = "N.m.s/rad", min = 0.0)]
    pub damping: Real,
    /// Foot angle at the start (45 deg: pointing anterior-medially)
    #[parameter(name = "foot.initial_angle", start = 45.0 * DEG, unit = "rad")]
    pub initial_angle: Real,
    /// Foot rate at the start
    #[parameter(name = "foot.initial_rate", start = 0.0, unit = "rad/s")]
    pub initial_rate: Real,
    /// Rotation stop: largest foot angle before the stop pushes back
    #[parameter(name = "stop.max_angle", start = Stop::default().max_angle, unit = "rad")]
    pub max_angle: Real,
    /// Rotation stop stiffness, N.m per rad of overtravel
    #[parameter(
        name = "stop.stiffness",
        start = Stop::default().stiffness,
        unit = "N.m",
        min = 0.0
    )]
    pub stop_stiffness: Real,
    /// Rotation stop damping time: damping = stiffness * damping_time
    #[parameter(
        name = "stop.damping_time",
        start = Stop::default().damping_time,
        unit = "s",
        min = 0.0
    )]
    pub stop_damping_time: Real,
    /// Water density rho
    #[parameter(
        name = "water.density",
        start = Water::default().density,
        unit = "kg/m3",
        min = 0.0
    )]
    pub density: Real,
    /// Normal-force coefficient Cn of the flat plate
    #[parameter(name = "water.Cn", start = Water::default().normal_coefficient, min = 0.0)]
    pub normal_coefficient: Real,
    /// Step of the internal fixed-step RK4 integrator (communication steps are split into
    /// equal steps no longer than this)
    #[parameter(start = 1e-5, unit = "s", min = 1e-8, max = 1e-3)]
    pub internal_step: Real,
    /// Torque on the foot about the ankle, positive in the propulsive direction (increasing
    /// theta)
    #[input(start = 0.0, unit = "N.m")]
    pub torque: Real,
    /// Forward velocity of the body (the sled): the oncoming flow
    #[input(start = 0.0, unit = "m/s")]
    pub body_velocity: Real,
    /// Foot angle from the forward direction; the propulsive rotation increases it
    #[output(unit = "rad")]
    pub theta: Real,
    /// dtheta/dt
    #[output(unit = "rad/s")]
    pub rate: Real,
    /// Normal force of the water on the foot (quasi-steady + added mass), positive against
    /// the propulsive rotation: its forward component is F_normal sin(theta)
    #[output(name = "F_normal", unit = "N")]
    pub normal_force: Real,
    /// Hydrodynamic moment about the ankle (quasi-steady + added mass), positive against the
    /// propulsive rotation
    #[output(unit = "N.m")]
    pub moment: Real,
    /// d2theta/dt2
    #[output(unit = "rad/s2")]
    pub acceleration: Real,
    /// Quasi-steady (velocity-squared) part of the moment: the one that does work on the
    /// water
    #[output(name = "moment_quasi_steady", unit = "N.m")]
    pub quasi_steady_moment: Real,
    /// Quasi-steady (velocity-squared) part of F_normal, without the added mass's reaction:
    /// positive (thrust for 0 < theta < pi) while the foot outruns the oncoming flow enough
    /// that integral c r u_n |u_n| dr > 0
    #[output(name = "F_normal_quasi_steady", unit = "N")]
    pub quasi_steady_force: Real,
    /// Torque of the rotation stop on the foot (0 or negative)
    #[output(name = "stop.torque", unit = "N.m")]
    pub stop_torque: Real,
    /// Normal velocity of the toe relative to the water, L_foot rate - Vb sin(theta): the
    /// foot outruns the oncoming flow while it is positive
    #[output(unit = "m/s")]
    pub toe_normal_velocity: Real,
    /// Forward force of this foot on the body, F_normal sin(theta)
    #[output(name = "thrust_one_foot", unit = "N")]
    pub thrust_share: Real,
    /// Kinetic energy of the foot and its added mass, (I + I_added) rate^2/2
    #[output(name = "energy.kinetic", unit = "J")]
    pub kinetic_energy: Real,
    /// Cumulative work of the input torque on the foot
    #[output(name = "energy.torque_work", unit = "J")]
    pub torque_work: Real,
    /// Cumulative work done on the water by the quasi-steady hydrodynamic moment
    #[output(name = "energy.water_work", unit = "J")]
    pub water_work: Real,
    /// Cumulative work of the rotation stop on the foot
    #[output(name = "energy.stop_work", unit = "J")]
    pub stop_work: Real,
    /// Cumulative work dissipated by the foot's rotary damping, integral of foot.damping
    /// rate^2 dt (not negative)
    #[output(name = "energy.damping_work", unit = "J")]
    pub damping_work: Real,
    /// torque_work + stop_work - water_work - damping_work - (kinetic - kinetic at the
    /// start): 0 up to the integrator's error
    #[output(name = "energy.residual", unit = "J")]
    pub energy_residual: Real,
    /// Distance L_foot of the toe from the ankle axis
    #[output(name = "foot.length", unit = "m")]
    pub length: Real,
    /// Planform area
    #[output(name = "foot.area", unit = "m2")]
    pub area: Real,
    /// L_foot^2 / area
    #[output(name = "foot.aspect_ratio")]
    pub aspect_ratio: Real,
    /// Added moment of inertia, integral of rho pi c^2/4 r^2 dr
    #[output(name = "foot.added_inertia", unit = "kg.m2")]
    pub added_inertia: Real,
}

/// The parameters a [`Foot`] is built from: the cache key.
#[derive(Debug, Clone, PartialEq)]
struct FootParameters {
    preset: i32,
    table: String,
    plate_inertia: f64,
    damping: f64,
    stop: Stop,
    water: Water,
}

/// The model. Its whole state (angle, rate and the work integrals) is in the
/// store; the foot built from the parameters is a cache.
#[derive(Debug, Clone)]
pub struct Aquarium {
    v: Vars,
    cache: Option<(FootParameters, Foot)>,
}

impl Aquarium {
    fn parameters(&self, s: &Store) -> FootParameters {
        let v = &self.v;
        FootParameters {
            preset: s[v.preset],
            table: s.string(v.table).to_owned(),
            plate_inertia: s[v.plate_inertia],
            damping: s[v.damping],
            stop: Stop {
                max_angle: s[v.max_angle],
                stiffness: s[v.stop_stiffness],
                damping_time: s[v.stop_damping_time],
            },
            water: Water {
                density: s[v.density],
                normal_coefficient: s[v.normal_coefficient],
            },
        }
    }

    fn foot(&mut self, s: &Store) -> Result<&Foot, ModelError> {
        let p = self.parameters(s);
        if self.cache.as_ref().is_none_or(|(k, _)| *k != p) {
            let planform = match Preset::from_index(p.preset) {
                Some(preset) => preset.planform(),
                None => Planform::parse(&p.table).map_err(|e| {
                    ModelError::new(format!(
                        "foot.table (used with foot.preset = {PRESET_TABLE}): {e}"
                    ))
                })?,
            };
            let foot = Foot {
                blades: BladeElements::new(planform, p.water),
                plate_inertia: p.plate_inertia,
                damping: p.damping,
                stop: p.stop,
            };
            self.cache = Some((p, foot));
        }
        Ok(&self.cache.as_ref().expect("just built").1)
    }

    fn state(&self, s: &Store) -> State {
        let v = &self.v;
        State {
            theta: s[v.theta],
            rate: s[v.rate],
            torque_work: s[v.torque_work],
            water_work: s[v.water_work],
            stop_work: s[v.stop_work],
            damping_work: s[v.damping_work],
        }
    }

    fn drive(&self, s: &Store) -> Drive {
        Drive {
            torque: s[self.v.torque],
            body_velocity: s[self.v.body_velocity],
        }
    }

    fn write(&mut self, s: &mut Store, x: &State) -> Result<(), ModelError> {
        let v = self.v;
        let d = self.drive(s);
        let foot = self.foot(s)?.clone();
        let l = foot.loads(x, &d);
        s[v.theta] = x.theta;
        s[v.rate] = x.rate;
        s[v.torque_work] = x.torque_work;
        s[v.water_work] = x.water_work;
        s[v.stop_work] = x.stop_work;
        s[v.damping_work] = x.damping_work;
        s[v.normal_force] = l.normal_force;
        s[v.moment] = l.moment;
        s[v.acceleration] = l.acceleration;
        s[v.quasi_steady_moment] = l.quasi_steady_moment;
        s[v.quasi_steady_force] = l.quasi_steady_force;
        s[v.stop_torque] = l.stop_torque;
        let length = foot.blades.planform.length();
        s[v.toe_normal_velocity] =
            BladeElements::normal_velocity(length, x.theta, x.rate, d.body_velocity);
        s[v.thrust_share] = l.normal_force * x.theta.sin();
        let ke = foot.kinetic_energy(x.rate);
        s[v.kinetic_energy] = ke;
        // The start's kinetic energy follows from a fixed parameter: no hidden state.
        let ke0 = foot.kinetic_energy(s[v.initial_rate]);
        s[v.energy_residual] =
            x.torque_work + x.stop_work - x.water_work - x.damping_work - (ke - ke0);
        s[v.length] = length;
        s[v.area] = foot.blades.planform.area();
        s[v.aspect_ratio] = foot.blades.planform.aspect_ratio();
        s[v.added_inertia] = foot.blades.added.inertia;
        Ok(())
    }
}

impl Model for Aquarium {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "aquarium",
        model_name: "Virtual aquarium",
        description: "A frog foot as a flat plate rotating about the ankle in water: planform presets or a table, quasi-steady blade elements with added mass, plate inertia, rotary damping, rotation stop; torque and body velocity in, angle, rate, normal force and moment out",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 0.25,
            step_size: 1e-4,
            tolerance: None,
        },
    };

    fn declare(t: &mut TableBuilder) -> Vars {
        let v = Vars::declare(t);
        // Direct feedthrough: the water's loads follow the drive torque (through the
        // added-mass acceleration) and the body's speed; the quasi-steady part and the
        // toe's normal velocity the speed only.
        let drive = [v.torque.into(), v.body_velocity.into()];
        let loads = [
            v.normal_force.into(),
            v.moment.into(),
            v.acceleration.into(),
            v.thrust_share.into(),
        ];
        t.feedthrough(&loads, &drive);
        let quasi_steady = [
            v.quasi_steady_moment.into(),
            v.quasi_steady_force.into(),
            v.toe_normal_velocity.into(),
        ];
        t.feedthrough(&quasi_steady, &[v.body_velocity.into()]);
        v
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(Aquarium { v, cache: None })
    }

    fn initialize(&mut self, s: &mut Store, _: &Context) -> Result<(), ModelError> {
        let v = self.v;
        let x = State {
            theta: s[v.initial_angle],
            rate: s[v.initial_rate],
            ..State::default()
        };
        if s[v.preset] != PRESET_TABLE && s.string(v.table).trim() != DEFAULT_TABLE {
            s.warn(format!(
                "foot.table is set but ignored: foot.preset = {} uses a preset planform; set foot.preset = {PRESET_TABLE} to use the table",
                s[v.preset]
            ));
        }
        if x.theta > s[v.max_angle] {
            s.warn(format!(
                "foot.initial_angle {:.2} deg is beyond stop.max_angle {:.2} deg: the stop pushes the foot back at the start",
                x.theta / DEG,
                s[v.max_angle] / DEG
            ));
        }
        self.write(s, &x)
    }

    fn calculate(&mut self, s: &mut Store, _time: f64) -> Result<(), ModelError> {
        let x = self.state(s);
        self.write(s, &x)
    }

    fn do_step(&mut self, s: &mut Store, _time: f64, step: f64) -> Result<StepOutcome, ModelError> {
        let x = self.state(s);
        let d = self.drive(s);
        let internal = s[self.v.internal_step];
        let next = self.foot(s)?.advance(&x, &d, step, internal);
        if !(next.theta.is_finite() && next.rate.is_finite()) {
            return Err(ModelError::new(
                "the foot's state became non-finite: reduce internal_step (a stiff stop.stiffness needs a step well below 2 sqrt(I/k))",
            ));
        }
        self.write(s, &next)?;
        Ok(StepOutcome::Complete)
    }
}

fmu_kit::export_fmu!(Aquarium);
