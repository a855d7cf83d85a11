//! Frog swimmer FMU (MODELS.md §5.1): the in-silico Xenopus plantaris driving the
//! foot, and the virtual body the feet push. Activation (a force envelope, N), foot
//! angle, rate and normal force in; torque on the foot and body velocity out, with
//! the swim's analysis.
//!
//! The equations are in this crate's README.md (packaged as the FMU's
//! documentation). The physics is plain Rust in [`muscle_drive`] and [`body`], the
//! summary in [`swim`]; this file is the variable table.

pub mod body;
pub mod muscle_drive;
pub mod swim;

use body::{Body, State};
use fmu_kit::{
    Boolean, Context, DefaultExperiment, Integer, Model, ModelError, ModelInfo, Real, StepOutcome,
    Store, TableBuilder,
};
use muscle::{Hill, Otten};
use muscle_drive::{MuscleModel, MuscleState, Plantaris};
use swim::{StepSample, SwimSummary};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Handles of the muscle.
#[derive(Debug, Clone, Copy)]
pub struct MuscleVars {
    pub model: Integer,
    pub optimal_length: Real,
    pub moment_arm: Real,
    pub start_length: Real,
    pub theta0: Real,
    pub vmax: Real,
    pub fv_constant: Real,
    pub fl_b: Real,
    pub fl_s: Real,
    pub fl_a: Real,
    pub mass: Real,
    pub force: Real,
    pub length: Real,
    pub shortening_velocity: Real,
    pub fl: Real,
    pub fv: Real,
    pub fl_over_fv: Real,
    pub power: Real,
    pub work: Real,
    pub work_per_kg: Real,
    pub impulse: Real,
}

/// Handles of the body.
#[derive(Debug, Clone, Copy)]
pub struct BodyVars {
    pub mass: Real,
    pub added_mass_coefficient: Real,
    pub drag_coefficient: Real,
    pub frontal_area: Real,
    pub density: Real,
    pub feet: Integer,
    pub initial_velocity: Real,
    pub thrust: Real,
    pub distance: Real,
    pub kinetic_energy: Real,
    pub com_work: Real,
    pub drag_work: Real,
    pub thrust_impulse: Real,
}

/// Handles of the swim summary ([`swim`]).
#[derive(Debug, Clone, Copy)]
pub struct SwimVars {
    pub threshold: Real,
    pub reference_force: Real,
    pub active: Boolean,
    pub active_steps: Integer,
    pub start_time: Real,
    pub end_time: Real,
    pub muscle_impulse: Real,
    pub peak_shortening_velocity: Real,
    pub net_work: Real,
    pub net_work_per_kg: Real,
    pub thrust_impulse: Real,
    pub peak_velocity: Real,
    pub distance: Real,
    pub com_work: Real,
    pub efficiency: Real,
}

#[derive(Debug, Clone, Copy)]
pub struct Vars {
    pub internal_step: Real,
    pub activation: Real,
    pub theta: Real,
    pub rate: Real,
    pub normal_force: Real,
    pub torque: Real,
    pub velocity: Real,
    pub muscle: MuscleVars,
    pub body: BodyVars,
    pub swim: SwimVars,
}

/// The model. Its whole state (body velocity, distance, the work and impulse
/// integrals, the swim summary) is in the store: no hidden state.
#[derive(Debug, Clone)]
pub struct Frog {
    v: Vars,
}

impl Frog {
    fn plantaris(&self, s: &Store) -> Result<Plantaris, ModelError> {
        let m = &self.v.muscle;
        let model = MuscleModel::from_index(s[m.model]).ok_or_else(|| {
            ModelError::new(format!(
                "muscle.model = {}: use 0 (A*FV*FL), 1 (A), 2 (A*FL) or 3 (A*FV)",
                s[m.model]
            ))
        })?;
        Ok(Plantaris {
            optimal_length: s[m.optimal_length],
            moment_arm: s[m.moment_arm],
            start_length: s[m.start_length],
            theta0: s[m.theta0],
            fv: Hill {
                vmax: s[m.vmax],
                h: s[m.fv_constant] / s[m.vmax],
            },
            fl: Otten {
                b: s[m.fl_b],
                s: s[m.fl_s],
                a: s[m.fl_a],
            },
            model,
        })
    }

    fn body(&self, s: &Store) -> Body {
        let b = &self.v.body;
        Body {
            mass: s[b.mass],
            added_mass_coefficient: s[b.added_mass_coefficient],
            drag_coefficient: s[b.drag_coefficient],
            frontal_area: s[b.frontal_area],
            density: s[b.density],
            feet: f64::from(s[b.feet]),
        }
    }

    fn state(&self, s: &Store) -> State {
        let (v, b) = (&self.v, &self.v.body);
        State {
            velocity: s[v.velocity],
            distance: s[b.distance],
            com_work: s[b.com_work],
            drag_work: s[b.drag_work],
        }
    }

    fn muscle_now(&self, s: &Store) -> Result<MuscleState, ModelError> {
        let v = &self.v;
        Ok(self
            .plantaris(s)?
            .state(s[v.activation], s[v.theta], s[v.rate]))
    }

    fn summary(&self, s: &Store) -> SwimSummary {
        let w = &self.v.swim;
        SwimSummary {
            active_steps: s[w.active_steps].max(0) as u32,
            start_time: s[w.start_time],
            end_time: s[w.end_time],
            muscle_impulse: s[w.muscle_impulse],
            peak_shortening_velocity: s[w.peak_shortening_velocity],
            net_work: s[w.net_work],
            thrust_impulse: s[w.thrust_impulse],
            peak_velocity: s[w.peak_velocity],
            distance: s[w.distance],
            com_work: s[w.com_work],
        }
    }

    fn write_summary(&self, s: &mut Store, r: &SwimSummary, feet: f64) {
        let w = self.v.swim;
        s[w.active_steps] = r.active_steps.min(i32::MAX as u32) as i32;
        s[w.start_time] = r.start_time;
        s[w.end_time] = r.end_time;
        s[w.muscle_impulse] = r.muscle_impulse;
        s[w.peak_shortening_velocity] = r.peak_shortening_velocity;
        s[w.net_work] = r.net_work;
        s[w.net_work_per_kg] = r.net_work / s[self.v.muscle.mass];
        s[w.thrust_impulse] = r.thrust_impulse;
        s[w.peak_velocity] = r.peak_velocity;
        s[w.distance] = r.distance;
        s[w.com_work] = r.com_work;
        s[w.efficiency] = r.efficiency(feet);
    }

    /// Writes the outputs that follow from the inputs and the state.
    fn write(&self, s: &mut Store, m: &MuscleState, body: &Body, x: &State) {
        let v = self.v;
        let (mv, bv) = (v.muscle, v.body);
        s[v.torque] = m.torque;
        s[v.velocity] = x.velocity;
        s[mv.force] = m.force;
        s[mv.length] = m.length;
        s[mv.shortening_velocity] = m.shortening_velocity;
        s[mv.fl] = m.fl;
        s[mv.fv] = m.fv;
        // FV vanishes only at vmax: keep the ratio finite there.
        s[mv.fl_over_fv] = m.fl / m.fv.max(1e-9);
        s[mv.power] = m.power;
        s[mv.work_per_kg] = s[mv.work] / s[mv.mass];
        s[bv.thrust] = body.thrust(s[v.theta], s[v.normal_force]);
        s[bv.distance] = x.distance;
        s[bv.kinetic_energy] = body.kinetic_energy(x.velocity);
        s[bv.com_work] = x.com_work;
        s[bv.drag_work] = x.drag_work;
    }
}

fn declare_muscle(t: &mut TableBuilder) -> MuscleVars {
    let p = Plantaris::default();
    MuscleVars {
        model: t
            .parameter_integer(
                "muscle.model",
                MuscleModel::Full as i32,
                "Force model: 0 A*FV*FL (full), 1 A only, 2 A*FL, 3 A*FV (partial models to decompose the effects)",
            )
            .min(0)
            .max(3)
            .handle(),
        optimal_length: t
            .parameter_real("muscle.Lo", p.optimal_length, "m", "Optimal fibre length Lo")
            .min(1e-4)
            .handle(),
        moment_arm: t
            .parameter_real("muscle.moment_arm", p.moment_arm, "m", "Moment arm r of the muscle about the ankle")
            .min(0.0)
            .handle(),
        start_length: t
            .parameter_real(
                "muscle.start_length",
                p.start_length,
                "1",
                "Muscle length at muscle.theta0, in Lo (L_start/Lo)",
            )
            .min(0.0)
            .handle(),
        theta0: t
            .parameter_real(
                "muscle.theta0",
                p.theta0,
                "rad",
                "Foot angle at which the muscle has length L_start (45 deg)",
            )
            .handle(),
        vmax: t
            .parameter_real(
                "muscle.vmax",
                p.fv.vmax,
                "1/s",
                "Maximum shortening velocity of FV2, in Lo/s",
            )
            .min(0.01)
            .handle(),
        fv_constant: t
            .parameter_real(
                "muscle.fv_constant",
                2.61,
                "1/s",
                "The 2.61 Lo/s of FV2, (2.61 - V 2.61/vmax)/(V + 2.61): Hill's h = fv_constant/vmax",
            )
            .min(1e-6)
            .handle(),
        fl_b: t
            .parameter_real("muscle.fl_b", p.fl.b, "1", "FL1 (Otten) exponent b")
            .handle(),
        fl_s: t
            .parameter_real("muscle.fl_s", p.fl.s, "1", "FL1 (Otten) width s")
            .handle(),
        fl_a: t
            .parameter_real("muscle.fl_a", p.fl.a, "1", "FL1 (Otten) roundness a")
            .min(1e-3)
            .handle(),
        mass: t
            .parameter_real(
                "muscle.mass",
                Plantaris::default_mass(p.optimal_length),
                "kg",
                "Muscle mass for work per kilogram (1060 kg/m3 x 0.285 cm2 x Lo)",
            )
            .min(1e-9)
            .handle(),
        force: t
            .output_real("muscle.force", "N", "Muscle force F (of the selected muscle.model)")
            .handle(),
        length: t
            .output_real("muscle.length", "1", "Muscle length L/Lo")
            .handle(),
        shortening_velocity: t
            .output_real(
                "muscle.shortening_velocity",
                "1/s",
                "Shortening velocity V = r rate/Lo, in Lo/s (positive = shortening)",
            )
            .handle(),
        fl: t
            .output_real("muscle.fl", "1", "Force-length gain FL1(L/Lo) (reported for every muscle.model)")
            .handle(),
        fv: t
            .output_real("muscle.fv", "1", "Force-velocity gain FV2(V) (reported for every muscle.model)")
            .handle(),
        fl_over_fv: t
            .output_real(
                "muscle.fl_over_fv",
                "1",
                "Ratio FL/FV of the two gains (above 1: the velocity effect limits the force more than the length effect)",
            )
            .handle(),
        power: t
            .output_real("muscle.power", "W", "Mechanical power F r rate (positive while shortening)")
            .handle(),
        work: t
            .output_real("muscle.work", "J", "Cumulative muscle work since the start")
            .handle(),
        work_per_kg: t
            .output_real("muscle.work_per_kg", "J/kg", "muscle.work per kilogram of muscle")
            .handle(),
        impulse: t
            .output_real("muscle.impulse", "N.s", "Cumulative muscle impulse, integral of F dt")
            .handle(),
    }
}

fn declare_body(t: &mut TableBuilder) -> BodyVars {
    let b = Body::default();
    BodyVars {
        mass: t
            .parameter_real("body.mass", b.mass, "kg", "Body mass m")
            .min(1e-6)
            .handle(),
        added_mass_coefficient: t
            .parameter_real("body.Ca", b.added_mass_coefficient, "1", "Added-mass coefficient Ca of the body")
            .min(0.0)
            .handle(),
        drag_coefficient: t
            .parameter_real("body.Cd", b.drag_coefficient, "1", "Drag coefficient Cd of the body")
            .min(0.0)
            .handle(),
        frontal_area: t
            .parameter_real("body.frontal_area", b.frontal_area, "m2", "Frontal area of the body")
            .min(0.0)
            .handle(),
        density: t
            .parameter_real("water.density", b.density, "kg/m3", "Water density rho")
            .min(0.0)
            .handle(),
        feet: t
            .parameter_integer(
                "body.feet",
                2,
                "Feet pushing the body, each like the one simulated and driven by its own plantaris: thrust = feet sin(theta) F_normal",
            )
            .min(1)
            .max(4)
            .handle(),
        initial_velocity: t
            .parameter_real(
                "body.initial_velocity",
                0.0,
                "m/s",
                "Body velocity Vb at the start (0: the protocol's body at rest; a body already swimming meets the oncoming flow from the start)",
            )
            .handle(),
        thrust: t
            .output_real("body.thrust", "N", "Thrust of the feet, feet sin(theta) F_normal (negative: drag of the feet)")
            .handle(),
        distance: t
            .output_real("body.distance", "m", "Distance travelled since the start")
            .handle(),
        kinetic_energy: t
            .output_real("body.kinetic_energy", "J", "Kinetic energy m (1 + Ca) Vb^2/2")
            .handle(),
        com_work: t
            .output_real("body.com_work", "J", "Cumulative work of the thrust on the centre of mass, integral thrust Vb dt")
            .handle(),
        drag_work: t
            .output_real("body.drag_work", "J", "Energy dissipated by the body's drag, integral K |Vb|^3 dt")
            .handle(),
        thrust_impulse: t
            .output_real("body.thrust_impulse", "N.s", "Cumulative thrust impulse, integral of thrust dt")
            .handle(),
    }
}

fn declare_swim(t: &mut TableBuilder) -> SwimVars {
    let d = "over the period of active muscle force (steps with the muscle force above swim.threshold x swim.Po)";
    SwimVars {
        threshold: t
            .parameter_real(
                "swim.threshold",
                0.01,
                "1",
                "Active muscle force: a step counts while the muscle force exceeds this fraction of swim.Po (1 %)",
            )
            .min(0.0)
            .handle(),
        reference_force: t
            .parameter_real(
                "swim.Po",
                5.7,
                "N",
                "Reference force of the activity threshold: Po, the maximal isometric force (the S Po of the A3 pulse)",
            )
            .min(0.0)
            .handle(),
        active: t
            .output_boolean(
                "swim.active",
                "The muscle force exceeded swim.threshold x swim.Po over the last step",
            )
            .handle(),
        active_steps: t
            .output_integer(
                "swim.active_steps",
                "Number of active communication steps so far",
            )
            .handle(),
        start_time: t
            .output_real(
                "swim.start_time",
                "s",
                "Start of the first active step (0 before any)",
            )
            .handle(),
        end_time: t
            .output_real(
                "swim.end_time",
                "s",
                "End of the last active step (0 before any)",
            )
            .handle(),
        muscle_impulse: t
            .output_real("swim.muscle_impulse", "N.s", &format!("Muscle impulse {d}"))
            .handle(),
        peak_shortening_velocity: t
            .output_real(
                "swim.peak_shortening_velocity",
                "1/s",
                &format!("Peak shortening velocity (Lo/s) {d}"),
            )
            .handle(),
        net_work: t
            .output_real("swim.net_work", "J", &format!("Net muscle work {d}"))
            .handle(),
        net_work_per_kg: t
            .output_real(
                "swim.net_work_per_kg",
                "J/kg",
                &format!("Net muscle work per kg of muscle {d}"),
            )
            .handle(),
        thrust_impulse: t
            .output_real(
                "swim.thrust_impulse",
                "N.s",
                &format!("Hydrodynamic thrust impulse of the feet {d}"),
            )
            .handle(),
        peak_velocity: t
            .output_real(
                "swim.peak_velocity",
                "m/s",
                &format!("Peak swimming velocity {d}"),
            )
            .handle(),
        distance: t
            .output_real("swim.distance", "m", &format!("Distance travelled {d}"))
            .handle(),
        com_work: t
            .output_real(
                "swim.com_work",
                "J",
                &format!("Work of the thrust on the centre of mass {d}"),
            )
            .handle(),
        efficiency: t
            .output_real(
                "swim.efficiency",
                "1",
                &format!(
                    "Muscle-propulsive efficiency swim.com_work / (body.feet swim.net_work) {d}"
                ),
            )
            .handle(),
    }
}

impl Model for Frog {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "frog",
        model_name: "Frog swimmer",
        description: "Xenopus plantaris (A3 x FV2 x FL1 or a partial model) driving the foot through a 5.25 mm moment arm, and the virtual body (two feet's thrust, quadratic drag, added mass); foot angle, rate and normal force in, torque and body velocity out",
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
        let internal_step = t
            .parameter_real(
                "internal_step",
                1e-4,
                "s",
                "Step of the internal fixed-step RK4 integrator of the body (communication steps are split into equal steps no longer than this)",
            )
            .min(1e-8)
            .max(1e-2)
            .handle();
        let activation = t
            .input_real(
                "activation",
                0.0,
                "N",
                "A3 activation A(t), a force envelope: the muscle's force at FV = FL = 1 (drive it with a cosine_pulse of amplitude S Po = 5.7 N, duration 0.15 s)",
            )
            .min(0.0)
            .handle();
        let theta = t
            .input_real(
                "theta",
                45.0 * DEG,
                "rad",
                "Foot angle (from the foot servo or the aquarium); the propulsive rotation increases it",
            )
            .handle();
        let rate = t
            .input_real("rate", 0.0, "rad/s", "Foot rate dtheta/dt")
            .handle();
        let normal_force = t
            .input_real(
                "F_normal",
                0.0,
                "N",
                "Hydrodynamic normal force on one foot (from the sensor or the aquarium), positive against the propulsive rotation",
            )
            .handle();
        let torque = t
            .output_real(
                "torque",
                "N.m",
                "Torque command on the foot, r F (positive in the propulsive direction)",
            )
            .handle();
        let velocity = t
            .output_real(
                "body_velocity",
                "m/s",
                "Forward body velocity Vb (the sled's command)",
            )
            .handle();
        let muscle = declare_muscle(t);
        let body = declare_body(t);
        let swim = declare_swim(t);
        Vars {
            internal_step,
            activation,
            theta,
            rate,
            normal_force,
            torque,
            velocity,
            muscle,
            body,
            swim,
        }
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(Frog { v })
    }

    fn initialize(&mut self, s: &mut Store, _: &Context) -> Result<(), ModelError> {
        let v = self.v;
        let m = self.muscle_now(s)?;
        let body = self.body(s);
        let x = State {
            velocity: s[v.body.initial_velocity],
            ..State::default()
        };
        s[v.muscle.work] = 0.0;
        s[v.muscle.impulse] = 0.0;
        s[v.body.thrust_impulse] = 0.0;
        s[v.swim.active] = false;
        self.write(s, &m, &body, &x);
        self.write_summary(s, &SwimSummary::default(), body.feet);
        Ok(())
    }

    fn calculate(&mut self, s: &mut Store, _time: f64) -> Result<(), ModelError> {
        let m = self.muscle_now(s)?;
        let body = self.body(s);
        let x = self.state(s);
        self.write(s, &m, &body, &x);
        Ok(())
    }

    fn do_step(&mut self, s: &mut Store, time: f64, step: f64) -> Result<StepOutcome, ModelError> {
        let v = self.v;
        // Inputs are held over the step: the muscle's state and the thrust are
        // constant over it, so their integrals are exact for the held values.
        let m = self.muscle_now(s)?;
        let body = self.body(s);
        let thrust = body.thrust(s[v.theta], s[v.normal_force]);
        let x = self.state(s);
        let next = body.advance(&x, thrust, step, s[v.internal_step]);
        if !next.velocity.is_finite() {
            return Err(ModelError::new(
                "the body velocity became non-finite: check F_normal (is it in N?) and reduce internal_step",
            ));
        }
        let work = m.power * step;
        s[v.muscle.work] += work;
        s[v.muscle.impulse] += m.force * step;
        s[v.body.thrust_impulse] += thrust * step;
        let mut summary = self.summary(s);
        let sample = StepSample {
            time,
            step,
            force: m.force,
            shortening_velocity: m.shortening_velocity,
            work,
            thrust_impulse: thrust * step,
            distance: next.distance - x.distance,
            com_work: next.com_work - x.com_work,
            velocity: (x.velocity, next.velocity),
        };
        let threshold = s[v.swim.threshold] * s[v.swim.reference_force];
        summary.observe(&sample, threshold);
        s[v.swim.active] = SwimSummary::is_active(sample.force, threshold);
        self.write_summary(s, &summary, body.feet);
        self.write(s, &m, &body, &next);
        Ok(StepOutcome::Complete)
    }
}

fmu_kit::export_fmu!(Frog);
