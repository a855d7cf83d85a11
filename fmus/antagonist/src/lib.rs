//! Antagonist hinge FMU (fmus/antagonist/README.md): a hinge joint driven by a flexor and an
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
    Boolean, Context, DefaultExperiment, EnumItem, Enumeration, Integer, Model, ModelError,
    ModelInfo, Real, StepOutcome, Store, TableBuilder, Variables,
};
use hinge::{Hinge, Inputs, Segment, State};
use limits::Stops;
use muscle::{ActiveForceLength, Bilinear, PassiveElastic, Thelen2003};
use muscles::{Curves, Muscle, SIDES};
use perturbation::PerturbationRecord;
use reach::{ReachCriteria, ReachRecord, Sample};

/// `control_mode` values.
pub const MODE_DIRECT: i32 = ControlMode::Direct as i32;
pub const MODE_LAMBDA: i32 = ControlMode::Lambda as i32;
pub const MODE_PULSES: i32 = ControlMode::Pulses as i32;

/// Handles of one muscle: `<n>.<field>`, with its parameters' defaults `m`.
#[derive(Debug, Clone, Copy, Variables)]
#[variables(prefix = "{n}.", args(n: &str, m: &Muscle))]
pub struct MuscleVars {
    /// Maximum isometric force F0
    #[parameter(start = m.f0, unit = "N", min = 0.0)]
    pub f0: Real,
    /// Optimal (resting) fibre length l0
    #[parameter(start = m.l0, unit = "m", min = 1e-4)]
    pub l0: Real,
    /// Constant moment arm r (default 0.25 l0 / 80 deg: lengths 0.6-1.1 l0 over +-80 deg)
    #[parameter(start = m.moment_arm, unit = "m", min = 0.0)]
    pub moment_arm: Real,
    /// Muscle length at joint angle 0 (default 0.85 l0)
    #[parameter(start = m.length_at_zero, unit = "m", min = 0.0)]
    pub length_at_zero: Real,
    /// Excitation of the {n} (control_mode 0; added to the pulses in mode 2)
    #[input(name = "u_{n}", start = 0.0, min = 0.0, max = 1.0)]
    pub u: Real,
    /// Length threshold lambda of the {n} (control_mode 1)
    #[input(name = "lambda_{n}", start = m.length_at_zero, unit = "m")]
    pub lambda: Real,
    /// Muscle length L
    #[output(unit = "m")]
    pub length: Real,
    /// L / l0
    #[output]
    pub relative_length: Real,
    /// Shortening velocity in l0/s (positive = shortening)
    #[output(unit = "1/s")]
    pub shortening_velocity: Real,
    /// Excitation u of the control mode
    #[output]
    pub excitation: Real,
    /// Activation a (A2)
    #[output]
    pub activation: Real,
    /// a F0 FL(l) FV(v)
    #[output(unit = "N")]
    pub active_force: Real,
    /// F0 PE(l)
    #[output(unit = "N")]
    pub passive_force: Real,
    /// Total muscle force
    #[output(unit = "N")]
    pub force: Real,
    /// Torque on the joint, positive in flexion
    #[output(unit = "N.m")]
    pub torque: Real,
    /// Work of the active force on the joint since the start (negative while braking)
    #[output(unit = "J")]
    pub active_work: Real,
}

/// Handles of the reaching analysis ([`reach`]).
#[derive(Debug, Clone, Copy, Variables)]
#[variables(prefix = "reach.")]
pub struct ReachVars {
    /// Target angle of the reaching score
    #[parameter(start = ReachCriteria::default().target, unit = "rad")]
    pub target: Real,
    /// Half-width of the band around the target
    #[parameter(start = ReachCriteria::default().tolerance, unit = "rad", min = 0.0)]
    pub tolerance: Real,
    /// Largest rate that counts as stopped
    #[parameter(start = ReachCriteria::default().rate_tolerance, unit = "rad/s", min = 0.0)]
    pub rate_tolerance: Real,
    /// reach.settle_time while the joint has not settled in the band
    #[parameter(start = ReachCriteria::default().penalty, unit = "s")]
    pub penalty: Real,
    /// Joint range of the score: a run that ever has |angle| > reach.range fails
    #[parameter(start = ReachCriteria::default().range, unit = "rad", min = 0.0)]
    pub range: Real,
    /// How long the joint must stay in band and slower than reach.rate_tolerance to
    /// count as stopped for reach.reached (0: an instant, turning points included)
    #[parameter(start = ReachCriteria::default().dwell, unit = "s", min = 0.0)]
    pub dwell: Real,
    /// |angle - reach.target| <= reach.tolerance
    #[output]
    pub in_band: Boolean,
    /// |angle| has exceeded reach.range (the run failed)
    #[output]
    pub left_range: Boolean,
    /// 1 when in band and slower than reach.rate_tolerance (and never out of reach.range),
    /// else 0
    #[output]
    pub settled: Integer,
    /// First communication point after the last violation of the band or rate criterion
    /// while settled, else reach.penalty: the fitness (final value)
    #[output(unit = "s")]
    pub settle_time: Real,
    /// The joint has reached the target and stopped there at some point so far, before
    /// it ever exceeded reach.range (latched): in band and slower than
    /// reach.rate_tolerance without a break for reach.dwell
    #[output]
    pub reached: Boolean,
    /// Start of the first stop of reach.reached, else reach.penalty
    #[output(unit = "s")]
    pub reach_time: Real,
    /// Longest stretch so far in band and slower than reach.rate_tolerance without a
    /// break (first to last communication point of it)
    #[output(unit = "s")]
    pub longest_stop: Real,
    /// The joint has been in band and at rest, if only for an instant, before it ever
    /// exceeded reach.range (latched; reach.rest_time is the instant)
    #[output]
    pub rested: Boolean,
    /// First instant in band and at rest, if only for an instant: slower than
    /// reach.rate_tolerance at a communication point, or in band at two consecutive
    /// ones between which the rate changed sign (a turning point, at the zero of the
    /// rate interpolated linearly); else reach.penalty
    #[output(unit = "s")]
    pub rest_time: Real,
    /// angle - reach.target
    #[output(unit = "rad")]
    pub error: Real,
    /// First communication point after the last violation of the band or rate criterion
    /// (valid while reach.settled = 1)
    #[local(unit = "s")]
    pub settled_since: Real,
}

/// Handles of the perturbation analysis ([`perturbation`]).
#[derive(Debug, Clone, Copy, Variables)]
#[variables(prefix = "perturbation.")]
pub struct PerturbationVars {
    /// Hysteresis of the crossing count
    #[parameter(start = 1e-4, unit = "rad", min = 0.0)]
    pub band: Real,
    /// Communication points at which torque_ext changed
    #[output]
    pub onsets: Integer,
    /// Sign changes of perturbation.deflection (beyond perturbation.band) since the first
    /// onset
    #[output]
    pub crossings: Integer,
    /// Angle at the first onset of torque_ext (the angle itself before it)
    #[output(unit = "rad")]
    pub rest_angle: Real,
    /// Analytic stiffness (N.m per rad) at the first onset
    #[output(unit = "N.m")]
    pub rest_stiffness: Real,
    /// angle - perturbation.rest_angle
    #[output(unit = "rad")]
    pub deflection: Real,
    /// torque_ext / perturbation.deflection (N.m per rad) while a torque is applied, else 0
    #[output(unit = "N.m")]
    pub stiffness: Real,
    /// torque_ext over the last step
    #[local(unit = "N.m")]
    pub previous_torque: Real,
    /// Side of the rest angle last seen beyond the band: -1, 0, +1
    #[local]
    pub side: Real,
}

/// The values of `control_mode`, by name (an FMI Enumeration).
pub static CONTROL_MODES: Enumeration = Enumeration {
    name: "Antagonist.ControlMode",
    description: "How the muscles are driven",
    items: &[
        EnumItem {
            name: "direct",
            value: MODE_DIRECT,
            description: "Direct excitations u_flexor, u_extensor",
        },
        EnumItem {
            name: "lambda",
            value: MODE_LAMBDA,
            description: "Lambda model: u = [k (L - lambda + mu dL/dt)/l0]+",
        },
        EnumItem {
            name: "pulses",
            value: MODE_PULSES,
            description: "Square pulses (pulse.*) plus the u inputs",
        },
    ],
};

/// Every variable of the model, in value-reference order.
#[derive(Debug, Clone, Copy, Variables)]
pub struct Vars {
    /// 0 direct excitations u_flexor/u_extensor, 1 lambda model u = [k (L - lambda + mu
    /// dL/dt)/l0]+, 2 square pulses (pulse.*) plus the u inputs
    #[parameter(start = MODE_DIRECT, enumeration = CONTROL_MODES)]
    pub control_mode: Integer,
    /// Force-velocity dependence FV3 on; false: FV = 1 (non-viscous muscles)
    #[parameter(start = true)]
    pub viscosity: Boolean,
    /// Moment of inertia about the joint
    #[parameter(start = Hinge::default().segment.inertia, unit = "kg.m2", min = 1e-9)]
    pub inertia: Real,
    /// Segment mass (gravity only)
    #[parameter(
        name = "segment.mass",
        start = Hinge::default().segment.mass,
        unit = "kg",
        min = 0.0
    )]
    pub mass: Real,
    /// Distance of the segment's centre of mass from the joint
    #[parameter(
        name = "segment.com_distance",
        start = Hinge::default().segment.com_distance,
        unit = "m",
        min = 0.0
    )]
    pub com_distance: Real,
    /// Gravitational acceleration; 0 = off. The segment is horizontal at angle 0, flexion
    /// lifts it
    #[parameter(start = Hinge::default().segment.gravity, unit = "m/s2", min = 0.0)]
    pub gravity: Real,
    /// Joint angle at the start
    #[parameter(name = "initial.angle", start = 0.0, unit = "rad")]
    pub initial_angle: Real,
    /// Joint rate at the start
    #[parameter(name = "initial.rate", start = 0.0, unit = "rad/s")]
    pub initial_rate: Real,
    /// FV3 maximum shortening velocity, l0/s
    #[parameter(name = "muscle.vmax", start = Thelen2003::default().vmax, unit = "1/s", min = 1e-3)]
    pub vmax: Real,
    /// FV3 concentric shape factor af
    #[parameter(name = "muscle.af", start = Thelen2003::default().af, min = 1e-3)]
    pub af: Real,
    /// FV3 eccentric plateau flen
    #[parameter(name = "muscle.flen", start = Thelen2003::default().flen, min = 1.0)]
    pub flen: Real,
    /// FL2 half-width w: FL = max(0, 1 - ((l - 1)/w)^2)
    #[parameter(name = "muscle.fl_half_width", start = 0.5, min = 1e-3)]
    pub fl_half_width: Real,
    /// PE slack length, in l0
    #[parameter(name = "muscle.pe_slack", start = PassiveElastic::default().slack, min = 0.0)]
    pub pe_slack: Real,
    /// PE exponential shape factor k_pe
    #[parameter(name = "muscle.pe_k", start = PassiveElastic::default().k_pe, min = 0.0)]
    pub pe_k: Real,
    /// PE strain beyond slack at which the passive force is F0
    #[parameter(
        name = "muscle.pe_strain",
        start = PassiveElastic::default().strain_at_f0,
        min = 1e-3
    )]
    pub pe_strain: Real,
    /// A2 activation time constant
    #[parameter(
        name = "activation.tau_act",
        start = Hinge::default().activation.tau_act,
        unit = "s",
        min = 1e-5
    )]
    pub tau_act: Real,
    /// A2 deactivation time constant
    #[parameter(
        name = "activation.tau_deact",
        start = Hinge::default().activation.tau_deact,
        unit = "s",
        min = 1e-5
    )]
    pub tau_deact: Real,
    /// Lambda model: excitation per l0 of stretch beyond lambda (k)
    #[parameter(name = "lambda.gain", start = Hinge::default().lambda.gain, min = 0.0)]
    pub lambda_gain: Real,
    /// Lambda model: reflex damping gain mu (lengthening velocity counts as stretch)
    #[parameter(name = "lambda.mu", start = Hinge::default().lambda.mu, unit = "s", min = 0.0)]
    pub lambda_mu: Real,
    /// Start of the agonist (flexor) pulse
    #[parameter(name = "pulse.start", start = Hinge::default().pulses.start, unit = "s")]
    pub pulse_start: Real,
    /// Agonist (flexor) pulse amplitude
    #[parameter(name = "pulse.a1", start = Hinge::default().pulses.a1, min = 0.0, max = 1.0)]
    pub a1: Real,
    /// Agonist pulse duration
    #[parameter(name = "pulse.d1", start = Hinge::default().pulses.d1, unit = "s", min = 0.0)]
    pub d1: Real,
    /// Antagonist (extensor) pulse amplitude
    #[parameter(name = "pulse.a2", start = Hinge::default().pulses.a2, min = 0.0, max = 1.0)]
    pub a2: Real,
    /// Antagonist pulse duration
    #[parameter(name = "pulse.d2", start = Hinge::default().pulses.d2, unit = "s", min = 0.0)]
    pub d2: Real,
    /// Antagonist delay: its pulse starts at pulse.start + pulse.t2
    #[parameter(name = "pulse.t2", start = Hinge::default().pulses.t2, unit = "s", min = 0.0)]
    pub t2: Real,
    /// Largest step of the internal RK4 integrator
    #[parameter(start = 1e-4, unit = "s", min = 1e-7, max = 1e-2)]
    pub internal_step: Real,
    /// Lower end stop (extension) of the joint range
    #[parameter(name = "limit.min", start = Stops::default().min, unit = "rad")]
    pub limit_min: Real,
    /// Upper end stop (flexion) of the joint range
    #[parameter(name = "limit.max", start = Stops::default().max, unit = "rad")]
    pub limit_max: Real,
    /// End-stop stiffness k (N.m per rad); 0 removes the stops
    #[parameter(
        name = "limit.stiffness",
        start = Stops::default().stiffness,
        unit = "N.m",
        min = 0.0
    )]
    pub limit_stiffness: Real,
    /// End-stop damping time t_d: damping k t_d; the stop pushes k max(0, e + t_d de/dt),
    /// never pulls
    #[parameter(
        name = "limit.damping_time",
        start = Stops::default().damping_time,
        unit = "s",
        min = 0.0
    )]
    pub limit_damping_time: Real,
    #[nested(each = SIDES, args(each.name(), &Muscle::default_for(*each)))]
    pub muscles: [MuscleVars; 2],
    /// External torque on the joint, positive in flexion (perturbations)
    #[input(start = 0.0, unit = "N.m")]
    pub torque_ext: Real,
    /// Joint angle, 0 mid-range, positive in flexion
    #[output(unit = "rad")]
    pub angle: Real,
    /// Joint rate
    #[output(unit = "rad/s")]
    pub rate: Real,
    /// Joint acceleration
    #[output(unit = "rad/s2")]
    pub acceleration: Real,
    /// Torque of both muscles
    #[output(unit = "N.m")]
    pub muscle_torque: Real,
    /// -m g c cos(angle)
    #[output(unit = "N.m")]
    pub gravity_torque: Real,
    /// Torque of the end stops (0 inside the range)
    #[output(unit = "N.m")]
    pub limit_torque: Real,
    /// Muscles + gravity + end stops + torque_ext
    #[output(unit = "N.m")]
    pub net_torque: Real,
    /// Analytic static joint stiffness -d(torque)/d(angle) at rest, N.m per rad (muscles
    /// incl. the lambda reflex, end stop, gravity)
    #[output(unit = "N.m")]
    pub stiffness: Real,
    /// B / (2 sqrt(K I)) of small motions (B: muscle viscosity at rest, plus the reflex
    /// damping k mu in lambda mode and an engaged stop's damper; 0 where K <= 0)
    #[output]
    pub damping_ratio: Real,
    /// I rate^2 / 2
    #[output(name = "energy.kinetic", unit = "J")]
    pub kinetic: Real,
    /// Passive elastic energy of both muscles
    #[output(name = "energy.elastic", unit = "J")]
    pub elastic: Real,
    /// m g c sin(angle)
    #[output(name = "energy.gravitational", unit = "J")]
    pub gravitational: Real,
    /// Kinetic + elastic + gravitational
    #[output(name = "energy.mechanical", unit = "J")]
    pub mechanical: Real,
    /// Elastic energy held by the end stops (not in energy.mechanical)
    #[output(name = "energy.stops", unit = "J")]
    pub stop_energy: Real,
    /// Energy dissipated by the end stops' dampers: -work.limit - energy.stops
    #[output(name = "energy.stops_dissipated", unit = "J")]
    pub stop_dissipated: Real,
    /// Work of both active forces on the joint
    #[output(name = "work.active", unit = "J")]
    pub work_active: Real,
    /// Work of torque_ext
    #[output(name = "work.external", unit = "J")]
    pub work_external: Real,
    /// Work of the passive forces (integrated): minus the change of energy.elastic
    #[output(name = "work.passive", unit = "J")]
    pub work_passive: Real,
    /// Work of gravity (integrated): minus the change of energy.gravitational
    #[output(name = "work.gravity", unit = "J")]
    pub work_gravity: Real,
    /// Work of the end stops on the joint (integrated)
    #[output(name = "work.limit", unit = "J")]
    pub work_limit: Real,
    /// Change of energy.mechanical minus work.active, work.external and work.limit: 0 up to
    /// the integration error
    #[output(name = "energy.balance_error", unit = "J")]
    pub balance_error: Real,
    /// Integral of the summed activations (the optimisation's energy cost: a proxy for
    /// metabolic energy)
    #[output(unit = "s")]
    pub effort: Real,
    #[nested]
    pub reach: ReachVars,
    #[nested]
    pub perturbation: PerturbationVars,
    /// energy.mechanical at the start
    #[local(name = "energy.initial_mechanical", unit = "J")]
    pub initial_mechanical: Real,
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
            dwell: s[r.dwell],
        }
    }

    fn reach_record(&self, s: &Store) -> ReachRecord {
        let r = &self.v.reach;
        ReachRecord {
            settled_since: (s[r.settled] == 1).then(|| s[r.settled_since]),
            left_range: s[r.left_range],
            reached_at: s[r.reached].then(|| s[r.reach_time]),
            rest_at: s[r.rested].then(|| s[r.rest_time]),
            longest_stop: s[r.longest_stop],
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

    /// The reaching analysis at `now`, `before` the previous communication point.
    fn write_reach(&self, s: &mut Store, now: Sample, before: Option<Sample>) {
        let r = self.v.reach;
        let mut rec = self.reach_record(s);
        let status = rec.observe(&self.reach_criteria(s), now, before);
        s[r.in_band] = status.in_band;
        s[r.left_range] = rec.left_range;
        s[r.settled_since] = rec.settled_since.unwrap_or(0.0);
        s[r.settled] = status.settled as i32;
        s[r.settle_time] = status.settle_time;
        s[r.reached] = status.reached;
        s[r.reach_time] = status.reach_time;
        s[r.longest_stop] = rec.longest_stop;
        s[r.rest_time] = status.rest_time;
        s[r.rested] = rec.rest_at.is_some();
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
        let v = Vars::declare(t);
        // Direct feedthrough: the excitation follows the command (u, or lambda in the
        // lambda model), the acceleration and the measured stiffness the external
        // torque, and the small-motion stiffness and damping the lambdas (reflex slope).
        let [f, e] = v.muscles;
        t.feedthrough(&[f.excitation.into()], &[f.u.into(), f.lambda.into()]);
        t.feedthrough(&[e.excitation.into()], &[e.u.into(), e.lambda.into()]);
        let torque = [v.torque_ext.into()];
        t.feedthrough(
            &[
                v.acceleration.into(),
                v.net_torque.into(),
                v.perturbation.stiffness.into(),
            ],
            &torque,
        );
        let lambdas = [f.lambda.into(), e.lambda.into()];
        t.feedthrough(&[v.stiffness.into(), v.damping_ratio.into()], &lambdas);
        // At initialization no perturbation has begun: no deflection to measure a
        // stiffness over, whatever the torque.
        t.initial_feedthrough(&[v.perturbation.stiffness.into()], &[]);
        v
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
        s[v.reach.reached] = false;
        s[v.reach.longest_stop] = 0.0;
        s[v.reach.rested] = false;
        self.write_perturbation(s, &PerturbationRecord::default());
        s[v.perturbation.rest_angle] = x.q;
        let input = self.inputs(s);
        self.write(s, &h, &x, &input, c.start_time);
        let now = Sample {
            time: c.start_time,
            q: x.q,
            qd: x.qd,
        };
        self.write_reach(s, now, None);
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
        let sample = |time: f64, x: &State| Sample {
            time,
            q: x.q,
            qd: x.qd,
        };
        self.write_reach(s, sample(time + step, &next), Some(sample(time, &x)));
        Ok(StepOutcome::Complete)
    }
}

fmu_kit::export_fmu!(Antagonist);
