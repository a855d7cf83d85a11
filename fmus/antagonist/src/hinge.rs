//! The hinge and its integration: one rotational degree of freedom driven by the
//! pair, optional gravity and an external torque.
//!
//! `I q'' = tau_flexor + tau_extensor + tau_gravity + tau_stops + tau_ext`,
//! `tau_gravity = -m g c cos q` (the segment is horizontal at `q = 0` and flexion
//! lifts it; potential `m g c sin q`), and per muscle the bilinear activation A2,
//! `a' = (u c1 + c2)(u - a)`, driven by the excitation of the control mode
//! ([`crate::control`]); `tau_stops` the end stops of the joint range
//! ([`crate::limits`]).
//!
//! State (11 numbers): `q`, `q'`, the two activations, and the integrated accounts
//! of [`crate::energy`]: active work per muscle, work of the external torque, of the
//! passive forces, of gravity and of the end stops, and the effort `integral (a_f + a_e) dt`. They are
//! integrated with the motion so that the balance holds to the integrator's
//! accuracy.
//!
//! Integration: classic RK4 with a fixed internal step (default 0.1 ms; the fastest
//! time constants are the activation's 10 ms, the viscous one `I/B` of about
//! 12 ms at full co-activation and the end stops' period of 36 ms, so the step is
//! about a hundredth of them), a
//! communication step being split into equal steps no longer than it. In pulse
//! mode the integration also stops at every pulse edge, so the result does not
//! depend on where the communication points fall.

use muscle::Bilinear;

use crate::control::{ControlMode, Lambda, Pulses};
use crate::limits::Stops;
use crate::muscles::{Contraction, Curves, Muscle, SIDES, Side};

/// Number of scalar states.
pub const N: usize = 11;

/// The rigid segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Moment of inertia about the joint (kg.m2). Default 0.065 kg.m2 (a human
    /// forearm and hand, 1.6 kg, about the elbow).
    pub inertia: f64,
    /// Mass (kg), for gravity only. Default 1.6 kg.
    pub mass: f64,
    /// Distance of the centre of mass from the joint (m). Default 0.16 m.
    pub com_distance: f64,
    /// Gravitational acceleration (m/s2); 0 switches gravity off. Default 0 (the
    /// study's hinge moves in a horizontal plane).
    pub gravity: f64,
}

impl Default for Segment {
    fn default() -> Self {
        Segment {
            inertia: 0.065,
            mass: 1.6,
            com_distance: 0.16,
            gravity: 0.0,
        }
    }
}

impl Segment {
    /// Gravity torque (N.m) at angle `q`.
    pub fn gravity_torque(&self, q: f64) -> f64 {
        -self.mass * self.gravity * self.com_distance * q.cos()
    }
    /// Gravitational potential energy (J), 0 at `q = 0`.
    pub fn potential_energy(&self, q: f64) -> f64 {
        self.mass * self.gravity * self.com_distance * q.sin()
    }
}

/// Everything constant during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hinge {
    /// `[flexor, extensor]`.
    pub muscles: [Muscle; 2],
    pub curves: Curves,
    /// A2 (defaults 10 ms / 40 ms, fmus/muscle/README.md).
    pub activation: Bilinear,
    pub segment: Segment,
    /// End stops of the joint range.
    pub stops: Stops,
    pub mode: ControlMode,
    pub lambda: Lambda,
    pub pulses: Pulses,
}

impl Default for Hinge {
    fn default() -> Self {
        Hinge {
            muscles: SIDES.map(Muscle::default_for),
            curves: Curves::default(),
            activation: default_activation(),
            segment: Segment::default(),
            stops: Stops::default(),
            mode: ControlMode::Direct,
            lambda: Lambda::default(),
            pulses: Pulses::default(),
        }
    }
}

/// A2 with fmus/muscle/README.md's time constants, `tau_act = 10 ms`, `tau_deact = 40 ms`
/// (the muscle crate's own default is 15/60 ms).
pub fn default_activation() -> Bilinear {
    Bilinear {
        tau_act: 0.01,
        tau_deact: 0.04,
    }
}

/// The integrated state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Joint angle (rad), 0 mid-range, positive in flexion.
    pub q: f64,
    /// Joint rate (rad/s).
    pub qd: f64,
    /// Activations `[flexor, extensor]`.
    pub activation: [f64; 2],
    /// Work of each muscle's active force on the joint (J).
    pub active_work: [f64; 2],
    /// Work of the external torque (J).
    pub external_work: f64,
    /// Work of both passive forces (J): minus the change of the elastic energy.
    pub passive_work: f64,
    /// Work of gravity (J): minus the change of the potential energy.
    pub gravity_work: f64,
    /// Work of the end stops on the joint (J): minus their stored energy and what
    /// their dampers dissipated.
    pub limit_work: f64,
    /// `integral (a_f + a_e) dt` (s): the effort of the control.
    pub effort: f64,
}

impl State {
    fn to_array(self) -> [f64; N] {
        [
            self.q,
            self.qd,
            self.activation[0],
            self.activation[1],
            self.active_work[0],
            self.active_work[1],
            self.external_work,
            self.passive_work,
            self.gravity_work,
            self.effort,
            self.limit_work,
        ]
    }
    fn from_array(x: &[f64; N]) -> State {
        State {
            q: x[0],
            qd: x[1],
            activation: [x[2], x[3]],
            active_work: [x[4], x[5]],
            external_work: x[6],
            passive_work: x[7],
            gravity_work: x[8],
            effort: x[9],
            limit_work: x[10],
        }
    }
    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|x| x.is_finite())
    }
}

/// Inputs held over a communication step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Excitations `[flexor, extensor]` (direct mode; added to the pulses).
    pub u: [f64; 2],
    /// Length thresholds `[flexor, extensor]` (m), lambda mode.
    pub lambda: [f64; 2],
    /// External torque (N.m), positive in flexion.
    pub torque: f64,
}

/// Everything the derivative computes at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Evaluation {
    pub contraction: [Contraction; 2],
    /// Excitations `[flexor, extensor]` (clamped to [0, 1]).
    pub excitation: [f64; 2],
    /// `tau_flexor + tau_extensor` (N.m).
    pub muscle_torque: f64,
    pub gravity_torque: f64,
    /// Torque of the end stops (N.m).
    pub limit_torque: f64,
    /// Sum of all torques (N.m).
    pub net_torque: f64,
    /// `q''` (rad/s2).
    pub acceleration: f64,
}

impl Hinge {
    /// The muscle of one side.
    pub fn muscle(&self, side: Side) -> &Muscle {
        &self.muscles[side as usize]
    }

    /// Excitations at state `x` with pulse excitations `pulse` (0 outside pulse mode).
    pub fn excitation(&self, x: &State, input: &Inputs, pulse: [f64; 2]) -> [f64; 2] {
        match self.mode {
            ControlMode::Direct => input.u.map(|u| u.clamp(0.0, 1.0)),
            ControlMode::Pulses => [0, 1].map(|i| (input.u[i] + pulse[i]).clamp(0.0, 1.0)),
            ControlMode::Lambda => [0, 1].map(|i| {
                let m = &self.muscles[i];
                self.lambda.excitation(
                    m.length(x.q),
                    m.lengthening_velocity(x.qd),
                    input.lambda[i],
                    m.l0,
                )
            }),
        }
    }

    /// Forces, torques and the acceleration at state `x`.
    pub fn evaluate(&self, x: &State, input: &Inputs, pulse: [f64; 2]) -> Evaluation {
        let contraction =
            [0, 1].map(|i| self.muscles[i].contraction(&self.curves, x.activation[i], x.q, x.qd));
        let muscle_torque = contraction[0].torque + contraction[1].torque;
        let gravity_torque = self.segment.gravity_torque(x.q);
        let limit_torque = self.stops.torque(x.q, x.qd);
        let net_torque = muscle_torque + gravity_torque + limit_torque + input.torque;
        Evaluation {
            contraction,
            excitation: self.excitation(x, input, pulse),
            muscle_torque,
            gravity_torque,
            limit_torque,
            net_torque,
            acceleration: net_torque / self.segment.inertia,
        }
    }

    /// The state derivative.
    pub fn derivative(&self, x: &State, input: &Inputs, pulse: [f64; 2]) -> State {
        let e = self.evaluate(x, input, pulse);
        let [cf, ce] = e.contraction;
        State {
            q: x.qd,
            qd: e.acceleration,
            activation: [0, 1]
                .map(|i| self.activation.derivative(e.excitation[i], x.activation[i])),
            active_work: [cf.active_power, ce.active_power],
            external_work: input.torque * x.qd,
            passive_work: cf.passive_power + ce.passive_power,
            gravity_work: e.gravity_torque * x.qd,
            effort: x.activation[0].clamp(0.0, 1.0) + x.activation[1].clamp(0.0, 1.0),
            limit_work: e.limit_torque * x.qd,
        }
    }

    /// One classic RK4 step of `dt` (s); activations are kept in [0, 1].
    pub fn rk4_step(&self, x: &State, input: &Inputs, pulse: [f64; 2], dt: f64) -> State {
        let next = ode::rk4(&x.to_array(), dt, |y| {
            self.derivative(&State::from_array(y), input, pulse)
                .to_array()
        });
        let mut s = State::from_array(&next);
        for a in &mut s.activation {
            *a = a.clamp(0.0, 1.0);
        }
        s
    }

    /// Advances from `t` by `h` (s) with the inputs held, in RK4 steps of at most
    /// `internal_step`, stopping at the pulse edges in pulse mode.
    pub fn advance(&self, x: &State, input: &Inputs, t: f64, h: f64, internal_step: f64) -> State {
        let end = t + h;
        // Edges strictly inside the step (a hair away from its ends).
        let eps = 1e-12 * (1.0 + end.abs());
        let mut cuts: Vec<f64> = Vec::with_capacity(6);
        cuts.push(t);
        if self.mode == ControlMode::Pulses {
            let mut edges = self.pulses.edges();
            edges.sort_by(f64::total_cmp);
            for e in edges {
                if e > t + eps && e < end - eps && e > *cuts.last().unwrap_or(&t) + eps {
                    cuts.push(e);
                }
            }
        }
        cuts.push(end);
        let mut s = *x;
        for w in cuts.windows(2) {
            let (t0, t1) = (w[0], w[1]);
            let pulse = if self.mode == ControlMode::Pulses {
                self.pulses.excitation(0.5 * (t0 + t1))
            } else {
                [0.0; 2]
            };
            let n = ode::substeps(t1 - t0, internal_step);
            let dt = (t1 - t0) / n as f64;
            for _ in 0..n {
                s = self.rk4_step(&s, input, pulse, dt);
            }
        }
        s
    }

    /// Static joint stiffness `-d(net torque)/dq` (N.m/rad) at rest in state `x`:
    /// both muscles' shares (active force-length slope, passive slope, and in lambda
    /// mode the reflex recruitment), the end stop's `k` beyond a stop, plus
    /// gravity's `-m g c sin q`. At rest FV = 1.
    pub fn stiffness(&self, x: &State, input: &Inputs) -> f64 {
        let muscles: f64 = (0..2)
            .map(|i| {
                let m = &self.muscles[i];
                let da_dl = if self.mode == ControlMode::Lambda {
                    self.lambda
                        .excitation_slope(m.length(x.q), input.lambda[i], m.l0)
                } else {
                    0.0
                };
                m.stiffness(&self.curves, x.activation[i], da_dl, x.q)
            })
            .sum();
        let s = &self.segment;
        muscles + self.stops.static_stiffness(x.q) - s.mass * s.gravity * s.com_distance * x.q.sin()
    }

    /// Damping (N.m.s/rad) for small motions about state `x` in flexion and in
    /// extension: the muscles' viscosity (FV slopes at 0; 0 without viscosity), in
    /// lambda mode plus the reflex damping of each muscle whose excitation is not
    /// clamped, `r^2 F0 FL(l) k mu / l0` (the `mu dL/dt` term recruits the muscle
    /// that is being stretched; quasi-static: the activation's lag is neglected),
    /// and the damper `k t_d` of an engaged end stop.
    pub fn damping(&self, x: &State, input: &Inputs) -> (f64, f64) {
        let reflex: f64 = if self.mode == ControlMode::Lambda {
            (0..2)
                .map(|i| {
                    let m = &self.muscles[i];
                    let k = self
                        .lambda
                        .excitation_slope(m.length(x.q), input.lambda[i], m.l0);
                    let l = m.length(x.q) / m.l0;
                    m.moment_arm * m.moment_arm * m.f0 * self.curves.fl.gain(l) * k * self.lambda.mu
                        / m.l0
                })
                .sum()
        } else {
            0.0
        };
        let stop = if self.stops.engaged(x.q) {
            self.stops.stiffness * self.stops.damping_time
        } else {
            0.0
        };
        let d = |flexing| -> f64 {
            (0..2)
                .map(|i| self.muscles[i].damping(&self.curves, x.activation[i], x.q, flexing))
                .sum::<f64>()
                + reflex
                + stop
        };
        (d(true), d(false))
    }

    /// Damping ratio `B/(2 sqrt(K I))` of small motions about `x`, with `B` the mean
    /// of the flexing and extending dampings; 0 where `K <= 0` (no oscillation to
    /// damp: the joint is free or unstable there).
    pub fn damping_ratio(&self, x: &State, input: &Inputs) -> f64 {
        let (bf, be) = self.damping(x, input);
        let b = 0.5 * (bf + be);
        let k = self.stiffness(x, input);
        if k > 0.0 {
            b / (2.0 * (k * self.segment.inertia).sqrt())
        } else {
            0.0
        }
    }
}
