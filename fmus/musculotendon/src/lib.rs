//! EMG-driven lower-leg musculotendon FMU (MODELS.md §7): forces of tibialis
//! anterior, gastrocnemius lateralis and gastrocnemius medialis, and the ankle and
//! knee moments they produce, from joint kinematics and normalised EMG.
//!
//! The equations are in this crate's README.md (packaged as the FMU's
//! documentation); the physics is in [`leg`], this file is the variable table.

pub mod leg;

use fmu_kit::{
    Context, DefaultExperiment, Integer, Model, ModelError, ModelInfo, Real, StepOutcome, Store,
    TableBuilder,
};
use leg::{Kinematics, MUSCLES, MuscleOutput, MuscleParameters};
use muscle::{Bilinear, FibreState};

/// Handles of one muscle's variables.
#[derive(Debug, Clone, Copy)]
pub struct MuscleVars {
    pub max_isometric_force: Real,
    pub optimal_fibre_length: Real,
    pub tendon_slack_length: Real,
    pub pennation_angle: Real,
    pub max_contraction_velocity: Real,
    pub ankle_moment_arm: Real,
    pub knee_moment_arm: Real,
    pub reference_length: Real,
    pub initial_activation: Real,
    pub excitation: Real,
    pub activation: Real,
    pub force: Real,
    pub musculotendon_length: Real,
    pub musculotendon_velocity: Real,
    pub fibre_length: Real,
    pub normalised_fibre_length: Real,
    pub shortening_velocity: Real,
    pub pennation: Real,
    pub active_force: Real,
    pub passive_force: Real,
}

#[derive(Debug, Clone, Copy)]
pub struct Vars {
    pub activation_time_constant: Real,
    pub passive_shape_factor: Real,
    pub passive_strain_at_f0: Real,
    pub tendon_strain_at_f0: Real,
    pub deactivation_time_constant: Real,
    pub tendon_model: Integer,
    pub internal_step: Real,
    pub ankle_angle: Real,
    pub ankle_velocity: Real,
    pub knee_angle: Real,
    pub knee_velocity: Real,
    pub muscles: [MuscleVars; 3],
    pub ankle_moment: Real,
    pub knee_moment: Real,
}

fn declare_muscle(t: &mut TableBuilder, name: &str, p: &MuscleParameters) -> MuscleVars {
    let n = |v: &str| format!("{name}.{v}");
    let pretty = name.replace('_', " ");
    MuscleVars {
        max_isometric_force: t
            .parameter_real(
                &n("max_isometric_force"),
                p.max_isometric_force,
                "N",
                &format!("Maximum isometric force of {pretty}"),
            )
            .min(0.0)
            .handle(),
        optimal_fibre_length: t
            .parameter_real(
                &n("optimal_fibre_length"),
                p.optimal_fibre_length,
                "m",
                "Optimal fibre length l0",
            )
            .min(1e-4)
            .handle(),
        tendon_slack_length: t
            .parameter_real(
                &n("tendon_slack_length"),
                p.tendon_slack_length,
                "m",
                "Tendon slack length",
            )
            .min(1e-4)
            .handle(),
        pennation_angle: t
            .parameter_real(
                &n("pennation_angle"),
                p.pennation_angle,
                "rad",
                "Pennation angle at optimal fibre length",
            )
            .min(0.0)
            .max(1.2)
            .handle(),
        max_contraction_velocity: t
            .parameter_real(
                &n("max_contraction_velocity"),
                p.max_contraction_velocity,
                "1/s",
                "Maximum shortening velocity, in optimal fibre lengths per second",
            )
            .min(0.1)
            .handle(),
        ankle_moment_arm: t
            .parameter_real(
                &n("ankle_moment_arm"),
                p.ankle_moment_arm,
                "m",
                "Ankle moment arm (positive: dorsiflexor)",
            )
            .min(-0.2)
            .max(0.2)
            .handle(),
        knee_moment_arm: t
            .parameter_real(
                &n("knee_moment_arm"),
                p.knee_moment_arm,
                "m",
                "Knee moment arm (positive: knee flexor)",
            )
            .min(-0.2)
            .max(0.2)
            .handle(),
        reference_length: t
            .parameter_real(
                &n("reference_length"),
                p.reference_length,
                "m",
                "Musculotendon length with ankle and knee angles at 0",
            )
            .min(1e-3)
            .handle(),
        initial_activation: t
            .parameter_real(
                &n("initial_activation"),
                0.0,
                "1",
                "Activation at the start time",
            )
            .min(0.0)
            .max(1.0)
            .handle(),
        excitation: t
            .input_real(
                &n("excitation"),
                0.0,
                "1",
                "Normalised EMG excitation (clamped to [0, 1])",
            )
            .handle(),
        activation: t.output_real(&n("activation"), "1", "Activation").handle(),
        force: t
            .output_real(&n("force"), "N", "Musculotendon (tendon) force")
            .handle(),
        musculotendon_length: t
            .local_real(&n("musculotendon_length"), "m", "Musculotendon length")
            .handle(),
        musculotendon_velocity: t
            .local_real(
                &n("musculotendon_velocity"),
                "m/s",
                "Musculotendon lengthening velocity",
            )
            .handle(),
        fibre_length: t
            .local_real(&n("fibre_length"), "m", "Fibre length")
            .handle(),
        normalised_fibre_length: t
            .local_real(
                &n("normalised_fibre_length"),
                "1",
                "Fibre length over optimal fibre length",
            )
            .handle(),
        shortening_velocity: t
            .local_real(
                &n("shortening_velocity"),
                "1/s",
                "Fibre shortening velocity, in optimal fibre lengths per second",
            )
            .handle(),
        pennation: t
            .local_real(&n("pennation"), "rad", "Current pennation angle")
            .handle(),
        active_force: t
            .local_real(&n("active_force"), "N", "Active fibre force a F0 FL FV")
            .handle(),
        passive_force: t
            .local_real(&n("passive_force"), "N", "Passive fibre force F0 PE")
            .handle(),
    }
}

/// The model: all its state is in the store (activations, fibre lengths).
#[derive(Debug, Clone)]
pub struct Musculotendon {
    v: Vars,
}

impl Musculotendon {
    fn kinematics(&self, s: &Store) -> Kinematics {
        Kinematics {
            ankle_angle: s[self.v.ankle_angle],
            ankle_velocity: s[self.v.ankle_velocity],
            knee_angle: s[self.v.knee_angle],
            knee_velocity: s[self.v.knee_velocity],
        }
    }

    fn params(&self, s: &Store) -> [MuscleParameters; 3] {
        self.v.muscles.map(|m| MuscleParameters {
            max_isometric_force: s[m.max_isometric_force],
            optimal_fibre_length: s[m.optimal_fibre_length],
            tendon_slack_length: s[m.tendon_slack_length],
            pennation_angle: s[m.pennation_angle],
            max_contraction_velocity: s[m.max_contraction_velocity],
            ankle_moment_arm: s[m.ankle_moment_arm],
            knee_moment_arm: s[m.knee_moment_arm],
            reference_length: s[m.reference_length],
            passive_shape_factor: s[self.v.passive_shape_factor],
            passive_strain_at_f0: s[self.v.passive_strain_at_f0],
            tendon_strain_at_f0: s[self.v.tendon_strain_at_f0],
        })
    }

    fn activation_dynamics(&self, s: &Store) -> Bilinear {
        Bilinear {
            tau_act: s[self.v.activation_time_constant],
            tau_deact: s[self.v.deactivation_time_constant],
        }
    }

    fn elastic(&self, s: &Store) -> bool {
        s[self.v.tendon_model] == 1
    }

    fn fibre(&self, s: &Store, m: &MuscleVars) -> FibreState {
        FibreState {
            length: s[m.fibre_length],
            shortening_velocity: s[m.shortening_velocity],
            cos_alpha: s[m.pennation].cos(),
            tendon_length: s[m.musculotendon_length] - s[m.fibre_length] * s[m.pennation].cos(),
        }
    }

    fn write(&self, s: &mut Store, params: &[MuscleParameters; 3], outputs: &[MuscleOutput; 3]) {
        for ((m, p), o) in self.v.muscles.iter().zip(params).zip(outputs) {
            s[m.activation] = o.activation;
            s[m.force] = o.force.tendon_force;
            s[m.musculotendon_length] = o.musculotendon_length;
            s[m.musculotendon_velocity] = o.musculotendon_velocity;
            s[m.fibre_length] = o.fibre.length;
            s[m.normalised_fibre_length] = o.fibre.length / p.optimal_fibre_length;
            s[m.shortening_velocity] = o.fibre.shortening_velocity;
            s[m.pennation] = o.fibre.cos_alpha.clamp(-1.0, 1.0).acos();
            s[m.active_force] = o.force.active;
            s[m.passive_force] = o.force.passive;
        }
        let forces = outputs.map(|o| o.force.tendon_force);
        let (ankle, knee) = leg::joint_moments(params, &forces);
        s[self.v.ankle_moment] = ankle;
        s[self.v.knee_moment] = knee;
    }

    fn check_parameters(&self, s: &Store) -> Result<(), ModelError> {
        if s[self.v.deactivation_time_constant] < s[self.v.activation_time_constant] {
            return Err(ModelError::new(format!(
                "deactivation_time_constant {} s is shorter than activation_time_constant {} s; deactivation is the slower process: set deactivation_time_constant >= activation_time_constant",
                s[self.v.deactivation_time_constant], s[self.v.activation_time_constant]
            )));
        }
        Ok(())
    }
}

/// The elastic-tendon solver's failure, with the FMU parameters a user can change.
fn equilibrium_error(name: &str, e: muscle::EquilibriumError) -> ModelError {
    ModelError::new(format!(
        "{name}: {e} (the FMU's parameters that shape this: {name}.tendon_slack_length, {name}.optimal_fibre_length, {name}.reference_length, internal_step; or use tendon_model = 0, the rigid tendon)"
    ))
}

impl Model for Musculotendon {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "musculotendon",
        model_name: "EMG-driven lower-leg musculotendon model",
        description: "Forces of tibialis anterior and the lateral and medial gastrocnemius, and ankle and knee moments, from joint kinematics and normalised EMG",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            step_size: 1e-3,
            tolerance: None,
        },
    };

    fn declare(t: &mut TableBuilder) -> Vars {
        let defaults = MuscleParameters::defaults();
        let activation_time_constant = t
            .parameter_real(
                "activation_time_constant",
                Bilinear::default().tau_act,
                "s",
                "Activation time constant of the bilinear activation dynamics",
            )
            .min(1e-4)
            .handle();
        let deactivation_time_constant = t
            .parameter_real(
                "deactivation_time_constant",
                Bilinear::default().tau_deact,
                "s",
                "Deactivation time constant",
            )
            .min(1e-4)
            .handle();
        let passive_shape_factor = t
            .parameter_real("passive_shape_factor", defaults[0].passive_shape_factor, "1", "Shape factor kPE of the passive force-length curve (F0 (exp(kPE (l - 1)/e0) - 1)/(exp(kPE) - 1))")
            .min(0.1)
            .max(20.0)
            .handle();
        let passive_strain_at_f0 = t
            .parameter_real(
                "passive_strain_at_f0",
                defaults[0].passive_strain_at_f0,
                "1",
                "Fibre strain e0 at which the passive element pulls F0",
            )
            .min(0.05)
            .max(2.0)
            .handle();
        let tendon_strain_at_f0 = t
            .parameter_real(
                "tendon_strain_at_f0",
                defaults[0].tendon_strain_at_f0,
                "1",
                "Tendon strain at F0 (elastic tendon)",
            )
            .min(0.005)
            .max(0.2)
            .handle();
        let tendon_model = t
            .parameter_integer(
                "tendon_model",
                0,
                "0: rigid tendon; 1: elastic tendon (Thelen 2003 force-strain curve)",
            )
            .min(0)
            .max(1)
            .handle();
        let internal_step = t
            .parameter_real(
                "internal_step",
                1e-3,
                "s",
                "Largest internal step of the elastic-tendon fibre dynamics",
            )
            .min(1e-6)
            .max(0.1)
            .handle();
        let angle = std::f64::consts::PI;
        let ankle_angle = t
            .input_real(
                "ankle.angle",
                0.0,
                "rad",
                "Ankle angle, dorsiflexion positive, 0 with the foot perpendicular to the shank",
            )
            .min(-angle)
            .max(angle)
            .handle();
        let ankle_velocity = t
            .input_real(
                "ankle.velocity",
                0.0,
                "rad/s",
                "Ankle angular velocity, dorsiflexion positive",
            )
            .handle();
        let knee_angle = t
            .input_real(
                "knee.angle",
                0.0,
                "rad",
                "Knee angle, flexion positive, 0 at full extension",
            )
            .min(-angle)
            .max(angle)
            .handle();
        let knee_velocity = t
            .input_real(
                "knee.velocity",
                0.0,
                "rad/s",
                "Knee angular velocity, flexion positive",
            )
            .handle();
        let muscles = [0, 1, 2].map(|i| declare_muscle(t, MUSCLES[i], &defaults[i]));
        let ankle_moment = t
            .output_real(
                "ankle.moment",
                "N.m",
                "Ankle moment of the three muscles, dorsiflexion positive",
            )
            .handle();
        let knee_moment = t
            .output_real(
                "knee.moment",
                "N.m",
                "Knee moment of the gastrocnemii, flexion positive",
            )
            .handle();
        Vars {
            activation_time_constant,
            passive_shape_factor,
            passive_strain_at_f0,
            tendon_strain_at_f0,
            deactivation_time_constant,
            tendon_model,
            internal_step,
            ankle_angle,
            ankle_velocity,
            knee_angle,
            knee_velocity,
            muscles,
            ankle_moment,
            knee_moment,
        }
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(Musculotendon { v })
    }

    fn initialize(&mut self, s: &mut Store, _: &Context) -> Result<(), ModelError> {
        let params = self.params(s);
        self.check_parameters(s)?;
        let k = self.kinematics(s);
        let mut outputs = Vec::with_capacity(3);
        for ((name, m), p) in MUSCLES.iter().zip(&self.v.muscles).zip(&params) {
            let a = s[m.initial_activation];
            outputs.push(if self.elastic(s) {
                leg::elastic_initial(p, a, &k).map_err(|e| equilibrium_error(name, e))?
            } else {
                leg::rigid(p, a, &k)
            });
        }
        self.write(s, &params, &[outputs[0], outputs[1], outputs[2]]);
        Ok(())
    }

    fn calculate(&mut self, s: &mut Store, _time: f64) -> Result<(), ModelError> {
        // Rigid tendon: forces follow the kinematic inputs directly. Elastic tendon:
        // the fibre length is a state, so only a doStep moves the forces.
        if self.elastic(s) {
            return Ok(());
        }
        let params = self.params(s);
        let k = self.kinematics(s);
        let outputs =
            [0, 1, 2].map(|i| leg::rigid(&params[i], s[self.v.muscles[i].activation], &k));
        self.write(s, &params, &outputs);
        Ok(())
    }

    fn do_step(&mut self, s: &mut Store, _time: f64, step: f64) -> Result<StepOutcome, ModelError> {
        let params = self.params(s);
        let k = self.kinematics(s);
        let dynamics = self.activation_dynamics(s);
        let mut outputs = [MuscleOutput {
            activation: 0.0,
            musculotendon_length: 0.0,
            musculotendon_velocity: 0.0,
            fibre: FibreState {
                length: 0.0,
                shortening_velocity: 0.0,
                cos_alpha: 1.0,
                tendon_length: 0.0,
            },
            force: muscle::MuscleForce {
                active: 0.0,
                passive: 0.0,
                fl: 0.0,
                fv: 0.0,
                pe: 0.0,
                tendon_force: 0.0,
            },
        }; 3];
        if self.elastic(s) {
            // A step that is a multiple of internal_step up to rounding (importers
            // pass 0.0010000000000000002 for 1 ms) takes that many substeps, not one more.
            let substeps = (step / s[self.v.internal_step] * (1.0 - 1e-9))
                .ceil()
                .max(1.0) as usize;
            let dt = step / substeps as f64;
            for (i, m) in self.v.muscles.iter().enumerate() {
                let u = s[m.excitation];
                let mut a = s[m.activation];
                let mut fibre = self.fibre(s, m);
                for _ in 0..substeps {
                    a = leg::activation_after(&dynamics, u, a, dt);
                    let out = leg::elastic_step(&params[i], a, &k, &fibre, dt)
                        .map_err(|e| equilibrium_error(MUSCLES[i], e))?;
                    fibre = out.fibre;
                    outputs[i] = out;
                }
            }
        } else {
            for (i, m) in self.v.muscles.iter().enumerate() {
                let a = leg::activation_after(&dynamics, s[m.excitation], s[m.activation], step);
                outputs[i] = leg::rigid(&params[i], a, &k);
            }
        }
        self.write(s, &params, &outputs);
        Ok(StepOutcome::Complete)
    }
}

fmu_kit::export_fmu!(Musculotendon);
