//! Antagonist hinge FMU (MODELS.md §6): a hinge joint driven by a flexor and an
//! extensor, full Hill muscles (FL2, PE, FV3 with its eccentric branch, A2
//! activation) of constant moment arms, end stops at the joint range, optional
//! gravity and an external torque;
//! direct, lambda-model or square-pulse control; perturbation and reaching analyses
//! and energy bookkeeping.
//!
//! The equations are in this crate's README.md (packaged as the FMU's
//! documentation). The physics is plain Rust in [`muscles`], [`hinge`],
//! [`control`], [`limits`] and [`energy`], the analyses in [`reach`] and [`perturbation`]; this
//! file is the variable table.

#![forbid(unsafe_code)]

pub mod control;
pub mod energy;
pub mod hinge;
pub mod limits;
pub mod muscles;
pub mod perturbation;
pub mod reach;

use control::{ControlMode, Lambda, Pulses};
use fmu_kit::{
    Boolean, Context, DefaultExperiment, Integer, Model, ModelError, ModelInfo, Real, StepOutcome,
    Store, TableBuilder,
};
use hinge::{Hinge, Inputs, Segment, State};
use limits::Stops;
use muscle::{ActiveForceLength, Bilinear, PassiveElastic, Thelen2003};
use muscles::{Curves, Muscle, SIDES, Side};
use perturbation::PerturbationRecord;
use reach::{ReachCriteria, ReachRecord};

/// `control_mode` values.
pub const MODE_DIRECT: i32 = ControlMode::Direct as i32;
pub const MODE_LAMBDA: i32 = ControlMode::Lambda as i32;
pub const MODE_PULSES: i32 = ControlMode::Pulses as i32;

/// Handles of one muscle.
#[derive(Debug, Clone, Copy)]
pub struct MuscleVars {
    pub f0: Real,
    pub l0: Real,
    pub moment_arm: Real,
    pub length_at_zero: Real,
    pub u: Real,
    pub lambda: Real,
    pub length: Real,
    pub relative_length: Real,
    pub shortening_velocity: Real,
    pub excitation: Real,
    pub activation: Real,
    pub active_force: Real,
    pub passive_force: Real,
    pub force: Real,
    pub torque: Real,
    pub active_work: Real,
}

/// Handles of the reaching analysis ([`reach`]).
#[derive(Debug, Clone, Copy)]
pub struct ReachVars {
    pub target: Real,
    pub tolerance: Real,
    pub rate_tolerance: Real,
    pub penalty: Real,
    pub range: Real,
    pub in_band: Boolean,
    pub left_range: Boolean,
    pub settled: Integer,
    pub settle_time: Real,
    pub error: Real,
    pub settled_since: Real,
}

/// Handles of the perturbation analysis ([`perturbation`]).
#[derive(Debug, Clone, Copy)]
pub struct PerturbationVars {
    pub band: Real,
    pub onsets: Integer,
    pub crossings: Integer,
    pub rest_angle: Real,
    pub rest_stiffness: Real,
    pub deflection: Real,
    pub stiffness: Real,
    pub previous_torque: Real,
    pub side: Real,
}

#[derive(Debug, Clone, Copy)]
pub struct Vars {
    pub control_mode: Integer,
    pub viscosity: Boolean,
    pub inertia: Real,
    pub mass: Real,
    pub com_distance: Real,
    pub gravity: Real,
    pub initial_angle: Real,
    pub initial_rate: Real,
    pub vmax: Real,
    pub af: Real,
    pub flen: Real,
    pub fl_half_width: Real,
    pub pe_slack: Real,
    pub pe_k: Real,
    pub pe_strain: Real,
    pub tau_act: Real,
    pub tau_deact: Real,
    pub lambda_gain: Real,
    pub lambda_mu: Real,
    pub pulse_start: Real,
    pub a1: Real,
    pub d1: Real,
    pub a2: Real,
    pub d2: Real,
    pub t2: Real,
    pub internal_step: Real,
    pub limit_min: Real,
    pub limit_max: Real,
    pub limit_stiffness: Real,
    pub limit_damping_time: Real,
    pub muscles: [MuscleVars; 2],
    pub torque_ext: Real,
    pub angle: Real,
    pub rate: Real,
    pub acceleration: Real,
    pub muscle_torque: Real,
    pub gravity_torque: Real,
    pub limit_torque: Real,
    pub net_torque: Real,
    pub stiffness: Real,
    pub damping_ratio: Real,
    pub kinetic: Real,
    pub elastic: Real,
    pub gravitational: Real,
    pub mechanical: Real,
    pub stop_energy: Real,
    pub stop_dissipated: Real,
    pub work_active: Real,
    pub work_external: Real,
    pub work_passive: Real,
    pub work_gravity: Real,
    pub work_limit: Real,
    pub balance_error: Real,
    pub effort: Real,
    pub reach: ReachVars,
    pub perturbation: PerturbationVars,
    pub initial_mechanical: Real,
}

fn declare_muscle(t: &mut TableBuilder, side: Side) -> MuscleVars {
    let m = Muscle::default_for(side);
    let n = side.name();
    let p = |x: &str| format!("{n}.{x}");
    MuscleVars {
        f0: t
            .parameter_real(&p("f0"), m.f0, "N", "Maximum isometric force F0")
            .min(0.0)
            .handle(),
        l0: t
            .parameter_real(&p("l0"), m.l0, "m", "Optimal (resting) fibre length l0")
            .min(1e-4)
            .handle(),
        moment_arm: t
            .parameter_real(
                &p("moment_arm"),
                m.moment_arm,
                "m",
                "Constant moment arm r (default 0.25 l0 / 80 deg: lengths 0.6-1.1 l0 over +-80 deg)",
            )
            .min(0.0)
            .handle(),
        length_at_zero: t
            .parameter_real(
                &p("length_at_zero"),
                m.length_at_zero,
                "m",
                "Muscle length at joint angle 0 (default 0.85 l0)",
            )
            .min(0.0)
            .handle(),
        u: t.input_real(
            &format!("u_{n}"),
            0.0,
            "1",
            &format!("Excitation of the {n} (control_mode 0; added to the pulses in mode 2)"),
        )
        .min(0.0)
        .max(1.0)
        .handle(),
        lambda: t
            .input_real(
                &format!("lambda_{n}"),
                m.length_at_zero,
                "m",
                &format!("Length threshold lambda of the {n} (control_mode 1)"),
            )
            .handle(),
        length: t.output_real(&p("length"), "m", "Muscle length L").handle(),
        relative_length: t
            .output_real(&p("relative_length"), "1", "L / l0")
            .handle(),
        shortening_velocity: t
            .output_real(
                &p("shortening_velocity"),
                "1/s",
                "Shortening velocity in l0/s (positive = shortening)",
            )
            .handle(),
        excitation: t
            .output_real(&p("excitation"), "1", "Excitation u of the control mode")
            .handle(),
        activation: t
            .output_real(&p("activation"), "1", "Activation a (A2)")
            .handle(),
        active_force: t
            .output_real(&p("active_force"), "N", "a F0 FL(l) FV(v)")
            .handle(),
        passive_force: t
            .output_real(&p("passive_force"), "N", "F0 PE(l)")
            .handle(),
        force: t
            .output_real(&p("force"), "N", "Total muscle force")
            .handle(),
        torque: t
            .output_real(&p("torque"), "N.m", "Torque on the joint, positive in flexion")
            .handle(),
        active_work: t
            .output_real(
                &p("active_work"),
                "J",
                "Work of the active force on the joint since the start (negative while braking)",
            )
            .handle(),
    }
}

fn declare_reach(t: &mut TableBuilder) -> ReachVars {
    let c = ReachCriteria::default();
    ReachVars {
        target: t
            .parameter_real("reach.target", c.target, "rad", "Target angle of the reaching score")
            .handle(),
        tolerance: t
            .parameter_real("reach.tolerance", c.tolerance, "rad", "Half-width of the band around the target")
            .min(0.0)
            .handle(),
        rate_tolerance: t
            .parameter_real(
                "reach.rate_tolerance",
                c.rate_tolerance,
                "rad/s",
                "Largest rate that counts as stopped",
            )
            .min(0.0)
            .handle(),
        penalty: t
            .parameter_real(
                "reach.penalty",
                c.penalty,
                "s",
                "reach.settle_time while the joint has not settled in the band",
            )
            .handle(),
        range: t
            .parameter_real(
                "reach.range",
                c.range,
                "rad",
                "Joint range of the score: a run that ever has |angle| > reach.range fails",
            )
            .min(0.0)
            .handle(),
        in_band: t
            .output_boolean("reach.in_band", "|angle - reach.target| <= reach.tolerance")
            .handle(),
        left_range: t
            .output_boolean("reach.left_range", "|angle| has exceeded reach.range (the run failed)")
            .handle(),
        settled: t
            .output_integer(
                "reach.settled",
                "1 when in band and slower than reach.rate_tolerance (and never out of reach.range), else 0",
            )
            .handle(),
        settle_time: t
            .output_real(
                "reach.settle_time",
                "s",
                "First communication point after the last violation of the band or rate criterion while settled, else reach.penalty: the fitness (final value)",
            )
            .handle(),
        error: t
            .output_real("reach.error", "rad", "angle - reach.target")
            .handle(),
        settled_since: t
            .local_real(
                "reach.settled_since",
                "s",
                "First communication point after the last violation of the band or rate criterion (valid while reach.settled = 1)",
            )
            .handle(),
    }
}

fn declare_perturbation(t: &mut TableBuilder) -> PerturbationVars {
    PerturbationVars {
        band: t
            .parameter_real(
                "perturbation.band",
                1e-4,
                "rad",
                "Hysteresis of the crossing count",
            )
            .min(0.0)
            .handle(),
        onsets: t
            .output_integer(
                "perturbation.onsets",
                "Communication points at which torque_ext changed",
            )
            .handle(),
        crossings: t
            .output_integer(
                "perturbation.crossings",
                "Sign changes of perturbation.deflection (beyond perturbation.band) since the first onset",
            )
            .handle(),
        rest_angle: t
            .output_real(
                "perturbation.rest_angle",
                "rad",
                "Angle at the first onset of torque_ext (the angle itself before it)",
            )
            .handle(),
        rest_stiffness: t
            .output_real(
                "perturbation.rest_stiffness",
                "N.m",
                "Analytic stiffness (N.m per rad) at the first onset",
            )
            .handle(),
        deflection: t
            .output_real(
                "perturbation.deflection",
                "rad",
                "angle - perturbation.rest_angle",
            )
            .handle(),
        stiffness: t
            .output_real(
                "perturbation.stiffness",
                "N.m",
                "torque_ext / perturbation.deflection (N.m per rad) while a torque is applied, else 0",
            )
            .handle(),
        previous_torque: t
            .local_real("perturbation.previous_torque", "N.m", "torque_ext over the last step")
            .handle(),
        side: t
            .local_real(
                "perturbation.side",
                "1",
                "Side of the rest angle last seen beyond the band: -1, 0, +1",
            )
            .handle(),
    }
}

/// The model. Its whole state is in the store.
#[derive(Debug, Clone)]
pub struct Antagonist {
    v: Vars,
}

impl Antagonist {
    /// The physics as the parameters in `s` set it.
    pub fn hinge(&self, s: &Store) -> Hinge {
        let v = &self.v;
        let muscles = SIDES.map(|side| {
            let m = &v.muscles[side as usize];
            Muscle {
                side,
                f0: s[m.f0],
                l0: s[m.l0],
                moment_arm: s[m.moment_arm],
                length_at_zero: s[m.length_at_zero],
            }
        });
        Hinge {
            muscles,
            curves: Curves {
                fl: ActiveForceLength::Quadratic {
                    half_width: s[v.fl_half_width],
                },
                pe: PassiveElastic {
                    slack: s[v.pe_slack],
                    k_pe: s[v.pe_k],
                    strain_at_f0: s[v.pe_strain],
                },
                fv: s[v.viscosity].then(|| Thelen2003 {
                    vmax: s[v.vmax],
                    af: s[v.af],
                    flen: s[v.flen],
                }),
            },
            activation: Bilinear {
                tau_act: s[v.tau_act],
                tau_deact: s[v.tau_deact],
            },
            segment: Segment {
                inertia: s[v.inertia],
                mass: s[v.mass],
                com_distance: s[v.com_distance],
                gravity: s[v.gravity],
            },
            stops: Stops {
                min: s[v.limit_min],
                max: s[v.limit_max],
                stiffness: s[v.limit_stiffness],
                damping_time: s[v.limit_damping_time],
            },
            mode: ControlMode::from_value(s[v.control_mode]),
            lambda: Lambda {
                gain: s[v.lambda_gain],
                mu: s[v.lambda_mu],
            },
            pulses: Pulses {
                start: s[v.pulse_start],
                a1: s[v.a1],
                d1: s[v.d1],
                a2: s[v.a2],
                d2: s[v.d2],
                t2: s[v.t2],
            },
        }
    }

    fn state(&self, s: &Store) -> State {
        let v = &self.v;
        State {
            q: s[v.angle],
            qd: s[v.rate],
            activation: v.muscles.map(|m| s[m.activation]),
            active_work: v.muscles.map(|m| s[m.active_work]),
            external_work: s[v.work_external],
            passive_work: s[v.work_passive],
            gravity_work: s[v.work_gravity],
            effort: s[v.effort],
            limit_work: s[v.work_limit],
        }
    }

    fn inputs(&self, s: &Store) -> Inputs {
        let v = &self.v;
        Inputs {
            u: v.muscles.map(|m| s[m.u]),
            lambda: v.muscles.map(|m| s[m.lambda]),
            torque: s[v.torque_ext],
        }
    }

    fn reach_criteria(&self, s: &Store) -> ReachCriteria {
        let r = &self.v.reach;
        ReachCriteria {
            target: s[r.target],
            tolerance: s[r.tolerance],
            rate_tolerance: s[r.rate_tolerance],
            penalty: s[r.penalty],
            range: s[r.range],
        }
    }

    fn reach_record(&self, s: &Store) -> ReachRecord {
        let r = &self.v.reach;
        ReachRecord {
            settled_since: (s[r.settled] == 1).then(|| s[r.settled_since]),
            left_range: s[r.left_range],
        }
    }

    fn perturbation_record(&self, s: &Store) -> PerturbationRecord {
        let p = &self.v.perturbation;
        let onsets = s[p.onsets].max(0) as u32;
        PerturbationRecord {
            previous_torque: s[p.previous_torque],
            onsets,
            rest_angle: (onsets > 0).then(|| s[p.rest_angle]),
            rest_stiffness: s[p.rest_stiffness],
            side: s[p.side] as i8,
            crossings: s[p.crossings].max(0) as u32,
        }
    }

    /// Writes every output that is a function of the state and the inputs.
    fn write(&self, s: &mut Store, h: &Hinge, x: &State, input: &Inputs, time: f64) {
        let v = self.v;
        let e = h.evaluate(x, input, h.pulses.excitation(time));
        for i in 0..2 {
            let (m, c) = (&v.muscles[i], &e.contraction[i]);
            s[m.length] = c.length;
            s[m.relative_length] = c.relative_length;
            s[m.shortening_velocity] = c.shortening_velocity;
            s[m.excitation] = e.excitation[i];
            s[m.activation] = x.activation[i];
            s[m.active_force] = c.active_force;
            s[m.passive_force] = c.passive_force;
            s[m.force] = c.force;
            s[m.torque] = c.torque;
            s[m.active_work] = x.active_work[i];
        }
        s[v.angle] = x.q;
        s[v.rate] = x.qd;
        s[v.acceleration] = e.acceleration;
        s[v.muscle_torque] = e.muscle_torque;
        s[v.gravity_torque] = e.gravity_torque;
        s[v.limit_torque] = e.limit_torque;
        s[v.net_torque] = e.net_torque;
        s[v.stiffness] = h.stiffness(x, input);
        s[v.damping_ratio] = h.damping_ratio(x, input);
        let en = h.energies(x);
        s[v.kinetic] = en.kinetic;
        s[v.elastic] = en.elastic;
        s[v.gravitational] = en.gravitational;
        s[v.mechanical] = en.mechanical();
        s[v.stop_energy] = en.stops;
        s[v.stop_dissipated] = h.stop_dissipation(x);
        s[v.work_active] = x.active_work[0] + x.active_work[1];
        s[v.work_external] = x.external_work;
        s[v.work_passive] = x.passive_work;
        s[v.work_gravity] = x.gravity_work;
        s[v.work_limit] = x.limit_work;
        s[v.balance_error] = h.balance_error(x, s[v.initial_mechanical]);
        s[v.effort] = x.effort;
        s[v.reach.error] = x.q - s[v.reach.target];
        let p = self.perturbation_record(s);
        if p.rest_angle.is_none() {
            s[v.perturbation.rest_angle] = x.q;
        }
        s[v.perturbation.deflection] = p.deflection(x.q);
        s[v.perturbation.stiffness] = p.measured_stiffness(input.torque, x.q);
    }

    fn write_reach(&self, s: &mut Store, time: f64, x: &State) {
        let r = self.v.reach;
        let mut rec = self.reach_record(s);
        let status = rec.observe(&self.reach_criteria(s), time, x.q, x.qd);
        s[r.in_band] = status.in_band;
        s[r.left_range] = rec.left_range;
        s[r.settled_since] = rec.settled_since.unwrap_or(0.0);
        s[r.settled] = status.settled as i32;
        s[r.settle_time] = status.settle_time;
    }

    fn write_perturbation(&self, s: &mut Store, p: &PerturbationRecord) {
        let v = self.v.perturbation;
        s[v.previous_torque] = p.previous_torque;
        s[v.onsets] = p.onsets as i32;
        s[v.rest_angle] = p.rest_angle.unwrap_or(s[self.v.angle]);
        s[v.rest_stiffness] = p.rest_stiffness;
        s[v.side] = p.side as f64;
        s[v.crossings] = p.crossings as i32;
    }

    fn check(&self, s: &Store) -> Result<(), ModelError> {
        let v = &self.v;
        for (side, m) in SIDES.iter().zip(&v.muscles) {
            if s[m.l0] <= 0.0 {
                return Err(ModelError::new(format!(
                    "{}.l0 must be positive",
                    side.name()
                )));
            }
        }
        if s[v.inertia] <= 0.0 {
            return Err(ModelError::new("inertia must be positive"));
        }
        if s[v.tau_act] <= 0.0 || s[v.tau_deact] <= 0.0 {
            return Err(ModelError::new(
                "activation.tau_act and activation.tau_deact must be positive",
            ));
        }
        if s[v.limit_min] >= s[v.limit_max] {
            return Err(ModelError::new("limit.min must be below limit.max"));
        }
        if s[v.viscosity] && (s[v.vmax] <= 0.0 || s[v.af] <= 0.0 || s[v.flen] < 1.0) {
            return Err(ModelError::new(
                "FV3 needs muscle.vmax > 0, muscle.af > 0 and muscle.flen >= 1",
            ));
        }
        Ok(())
    }
}

impl Model for Antagonist {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "antagonist",
        model_name: "Antagonist hinge",
        description: "Hinge joint driven by an antagonistic pair of Hill muscles (FL2, PE, FV3, A2); direct, lambda-model or square-pulse control; external torque input",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 2.0,
            step_size: 1e-3,
            tolerance: None,
        },
    };

    fn declare(t: &mut TableBuilder) -> Vars {
        let h = Hinge::default();
        let seg = h.segment;
        let fv = Thelen2003::default();
        let pe = PassiveElastic::default();
        let control_mode = t
            .parameter_integer(
                "control_mode",
                MODE_DIRECT,
                "0 direct excitations u_flexor/u_extensor, 1 lambda model u = [k (L - lambda + mu dL/dt)/l0]+, 2 square pulses (pulse.*) plus the u inputs",
            )
            .min(0)
            .max(2)
            .handle();
        let viscosity = t
            .parameter_boolean(
                "viscosity",
                true,
                "Force-velocity dependence FV3 on; false: FV = 1 (non-viscous muscles)",
            )
            .handle();
        let inertia = t
            .parameter_real(
                "inertia",
                seg.inertia,
                "kg.m2",
                "Moment of inertia about the joint",
            )
            .min(1e-9)
            .handle();
        let mass = t
            .parameter_real(
                "segment.mass",
                seg.mass,
                "kg",
                "Segment mass (gravity only)",
            )
            .min(0.0)
            .handle();
        let com_distance = t
            .parameter_real(
                "segment.com_distance",
                seg.com_distance,
                "m",
                "Distance of the segment's centre of mass from the joint",
            )
            .min(0.0)
            .handle();
        let gravity = t
            .parameter_real(
                "gravity",
                seg.gravity,
                "m/s2",
                "Gravitational acceleration; 0 = off. The segment is horizontal at angle 0, flexion lifts it",
            )
            .min(0.0)
            .handle();
        let initial_angle = t
            .parameter_real("initial.angle", 0.0, "rad", "Joint angle at the start")
            .handle();
        let initial_rate = t
            .parameter_real("initial.rate", 0.0, "rad/s", "Joint rate at the start")
            .handle();
        let vmax = t
            .parameter_real(
                "muscle.vmax",
                fv.vmax,
                "1/s",
                "FV3 maximum shortening velocity, l0/s",
            )
            .min(1e-3)
            .handle();
        let af = t
            .parameter_real("muscle.af", fv.af, "1", "FV3 concentric shape factor af")
            .min(1e-3)
            .handle();
        let flen = t
            .parameter_real("muscle.flen", fv.flen, "1", "FV3 eccentric plateau flen")
            .min(1.0)
            .handle();
        let fl_half_width = t
            .parameter_real(
                "muscle.fl_half_width",
                0.5,
                "1",
                "FL2 half-width w: FL = max(0, 1 - ((l - 1)/w)^2)",
            )
            .min(1e-3)
            .handle();
        let pe_slack = t
            .parameter_real("muscle.pe_slack", pe.slack, "1", "PE slack length, in l0")
            .min(0.0)
            .handle();
        let pe_k = t
            .parameter_real(
                "muscle.pe_k",
                pe.k_pe,
                "1",
                "PE exponential shape factor k_pe",
            )
            .min(0.0)
            .handle();
        let pe_strain = t
            .parameter_real(
                "muscle.pe_strain",
                pe.strain_at_f0,
                "1",
                "PE strain beyond slack at which the passive force is F0",
            )
            .min(1e-3)
            .handle();
        let tau_act = t
            .parameter_real(
                "activation.tau_act",
                h.activation.tau_act,
                "s",
                "A2 activation time constant",
            )
            .min(1e-5)
            .handle();
        let tau_deact = t
            .parameter_real(
                "activation.tau_deact",
                h.activation.tau_deact,
                "s",
                "A2 deactivation time constant",
            )
            .min(1e-5)
            .handle();
        let lambda_gain = t
            .parameter_real(
                "lambda.gain",
                h.lambda.gain,
                "1",
                "Lambda model: excitation per l0 of stretch beyond lambda (k)",
            )
            .min(0.0)
            .handle();
        let lambda_mu = t
            .parameter_real(
                "lambda.mu",
                h.lambda.mu,
                "s",
                "Lambda model: reflex damping gain mu (lengthening velocity counts as stretch)",
            )
            .min(0.0)
            .handle();
        let p = h.pulses;
        let pulse_start = t
            .parameter_real(
                "pulse.start",
                p.start,
                "s",
                "Start of the agonist (flexor) pulse",
            )
            .handle();
        let a1 = t
            .parameter_real("pulse.a1", p.a1, "1", "Agonist (flexor) pulse amplitude")
            .min(0.0)
            .max(1.0)
            .handle();
        let d1 = t
            .parameter_real("pulse.d1", p.d1, "s", "Agonist pulse duration")
            .min(0.0)
            .handle();
        let a2 = t
            .parameter_real(
                "pulse.a2",
                p.a2,
                "1",
                "Antagonist (extensor) pulse amplitude",
            )
            .min(0.0)
            .max(1.0)
            .handle();
        let d2 = t
            .parameter_real("pulse.d2", p.d2, "s", "Antagonist pulse duration")
            .min(0.0)
            .handle();
        let t2 = t
            .parameter_real(
                "pulse.t2",
                p.t2,
                "s",
                "Antagonist delay: its pulse starts at pulse.start + pulse.t2",
            )
            .min(0.0)
            .handle();
        let internal_step = t
            .parameter_real(
                "internal_step",
                1e-4,
                "s",
                "Largest step of the internal RK4 integrator",
            )
            .min(1e-7)
            .max(1e-2)
            .handle();
        let stops = Stops::default();
        let limit_min = t
            .parameter_real(
                "limit.min",
                stops.min,
                "rad",
                "Lower end stop (extension) of the joint range",
            )
            .handle();
        let limit_max = t
            .parameter_real(
                "limit.max",
                stops.max,
                "rad",
                "Upper end stop (flexion) of the joint range",
            )
            .handle();
        let limit_stiffness = t
            .parameter_real(
                "limit.stiffness",
                stops.stiffness,
                "N.m",
                "End-stop stiffness k (N.m per rad); 0 removes the stops",
            )
            .min(0.0)
            .handle();
        let limit_damping_time = t
            .parameter_real(
                "limit.damping_time",
                stops.damping_time,
                "s",
                "End-stop damping time t_d: damping k t_d; the stop pushes k max(0, e + t_d de/dt), never pulls",
            )
            .min(0.0)
            .handle();
        let muscles = SIDES.map(|side| declare_muscle(t, side));
        let torque_ext = t
            .input_real(
                "torque_ext",
                0.0,
                "N.m",
                "External torque on the joint, positive in flexion (perturbations)",
            )
            .handle();
        let angle = t
            .output_real(
                "angle",
                "rad",
                "Joint angle, 0 mid-range, positive in flexion",
            )
            .handle();
        let rate = t.output_real("rate", "rad/s", "Joint rate").handle();
        let acceleration = t
            .output_real("acceleration", "rad/s2", "Joint acceleration")
            .handle();
        let muscle_torque = t
            .output_real("muscle_torque", "N.m", "Torque of both muscles")
            .handle();
        let gravity_torque = t
            .output_real("gravity_torque", "N.m", "-m g c cos(angle)")
            .handle();
        let limit_torque = t
            .output_real(
                "limit_torque",
                "N.m",
                "Torque of the end stops (0 inside the range)",
            )
            .handle();
        let net_torque = t
            .output_real(
                "net_torque",
                "N.m",
                "Muscles + gravity + end stops + torque_ext",
            )
            .handle();
        let stiffness = t
            .output_real(
                "stiffness",
                "N.m",
                "Analytic static joint stiffness -d(torque)/d(angle) at rest, N.m per rad (muscles incl. the lambda reflex, end stop, gravity)",
            )
            .handle();
        let damping_ratio = t
            .output_real(
                "damping_ratio",
                "1",
                "B / (2 sqrt(K I)) of small motions (B: muscle viscosity at rest, plus the reflex damping k mu in lambda mode and an engaged stop's damper; 0 where K <= 0)",
            )
            .handle();
        let kinetic = t
            .output_real("energy.kinetic", "J", "I rate^2 / 2")
            .handle();
        let elastic = t
            .output_real(
                "energy.elastic",
                "J",
                "Passive elastic energy of both muscles",
            )
            .handle();
        let gravitational = t
            .output_real("energy.gravitational", "J", "m g c sin(angle)")
            .handle();
        let mechanical = t
            .output_real(
                "energy.mechanical",
                "J",
                "Kinetic + elastic + gravitational",
            )
            .handle();
        let stop_energy = t
            .output_real(
                "energy.stops",
                "J",
                "Elastic energy held by the end stops (not in energy.mechanical)",
            )
            .handle();
        let stop_dissipated = t
            .output_real(
                "energy.stops_dissipated",
                "J",
                "Energy dissipated by the end stops' dampers: -work.limit - energy.stops",
            )
            .handle();
        let work_active = t
            .output_real(
                "work.active",
                "J",
                "Work of both active forces on the joint",
            )
            .handle();
        let work_external = t
            .output_real("work.external", "J", "Work of torque_ext")
            .handle();
        let work_passive = t
            .output_real(
                "work.passive",
                "J",
                "Work of the passive forces (integrated): minus the change of energy.elastic",
            )
            .handle();
        let work_gravity = t
            .output_real(
                "work.gravity",
                "J",
                "Work of gravity (integrated): minus the change of energy.gravitational",
            )
            .handle();
        let work_limit = t
            .output_real(
                "work.limit",
                "J",
                "Work of the end stops on the joint (integrated)",
            )
            .handle();
        let balance_error = t
            .output_real(
                "energy.balance_error",
                "J",
                "Change of energy.mechanical minus work.active, work.external and work.limit: 0 up to the integration error",
            )
            .handle();
        let effort = t
            .output_real(
                "effort",
                "s",
                "Integral of the summed activations (the optimisation's energy cost: a proxy for metabolic energy)",
            )
            .handle();
        let reach = declare_reach(t);
        let perturbation = declare_perturbation(t);
        let initial_mechanical = t
            .local_real(
                "energy.initial_mechanical",
                "J",
                "energy.mechanical at the start",
            )
            .handle();
        Vars {
            control_mode,
            viscosity,
            inertia,
            mass,
            com_distance,
            gravity,
            initial_angle,
            initial_rate,
            vmax,
            af,
            flen,
            fl_half_width,
            pe_slack,
            pe_k,
            pe_strain,
            tau_act,
            tau_deact,
            lambda_gain,
            lambda_mu,
            pulse_start,
            a1,
            d1,
            a2,
            d2,
            t2,
            internal_step,
            limit_min,
            limit_max,
            limit_stiffness,
            limit_damping_time,
            muscles,
            torque_ext,
            angle,
            rate,
            acceleration,
            muscle_torque,
            gravity_torque,
            limit_torque,
            net_torque,
            stiffness,
            damping_ratio,
            kinetic,
            elastic,
            gravitational,
            mechanical,
            stop_energy,
            stop_dissipated,
            work_active,
            work_external,
            work_passive,
            work_gravity,
            work_limit,
            balance_error,
            effort,
            reach,
            perturbation,
            initial_mechanical,
        }
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(Antagonist { v })
    }

    fn initialize(&mut self, s: &mut Store, c: &Context) -> Result<(), ModelError> {
        self.check(s)?;
        let h = self.hinge(s);
        let v = self.v;
        let x = State {
            q: s[v.initial_angle],
            qd: s[v.initial_rate],
            ..State::default()
        };
        s[v.initial_mechanical] = h.energies(&x).mechanical();
        s[v.reach.in_band] = false;
        s[v.reach.left_range] = false;
        self.write_perturbation(s, &PerturbationRecord::default());
        s[v.perturbation.rest_angle] = x.q;
        let input = self.inputs(s);
        self.write(s, &h, &x, &input, c.start_time);
        self.write_reach(s, c.start_time, &x);
        Ok(())
    }

    fn calculate(&mut self, s: &mut Store, time: f64) -> Result<(), ModelError> {
        let h = self.hinge(s);
        let x = self.state(s);
        let input = self.inputs(s);
        self.write(s, &h, &x, &input, time);
        Ok(())
    }

    fn do_step(&mut self, s: &mut Store, time: f64, step: f64) -> Result<StepOutcome, ModelError> {
        let h = self.hinge(s);
        let x = self.state(s);
        let input = self.inputs(s);
        let mut p = self.perturbation_record(s);
        p.observe_step_start(input.torque, x.q, h.stiffness(&x, &input));
        let next = h.advance(&x, &input, time, step, s[self.v.internal_step]);
        if !next.is_finite() {
            return Err(ModelError::new(
                "the state became non-finite: the integration diverged; reduce internal_step",
            ));
        }
        p.observe_angle(next.q, s[self.v.perturbation.band]);
        self.write_perturbation(s, &p);
        self.write(s, &h, &next, &input, time + step);
        self.write_reach(s, time + step, &next);
        Ok(StepOutcome::Complete)
    }
}

fmu_kit::export_fmu!(Antagonist);
