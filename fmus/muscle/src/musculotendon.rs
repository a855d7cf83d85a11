//! A Hill-type musculotendon unit: contractile element (FL2 x FV), parallel
//! elastic element (PE), pennation and a rigid or elastic tendon (the crate's README;
//! the lower leg of fmus/musculotendon uses it).
//!
//! `F_MT = (a F0 FL(l) FV(v) + F0 PE(l)) cos(alpha)`, with `l = l_f/l_opt` the
//! normalised fibre length and `v` the fibre **shortening** velocity normalised by
//! the optimal fibre length (l_opt/s, positive = shortening), the same convention as
//! [`crate::force_velocity`]. Musculotendon velocities `v_mt` are **lengthening**
//! velocities in m/s (the time derivative of the unit's length). The unit's length
//! is `l_mt = l_t + l_f cos(alpha)`.

use core::fmt;

use crate::force_length::{ActiveForceLength, PassiveElastic};
use crate::force_velocity::{ForceVelocity, Thelen2003};
use crate::pennation::{Pennation, PennationGeometry};
use crate::tendon::{Tendon, TendonCurve};

/// Length tolerance of the tendon-fibre equilibrium (m).
pub const EQUILIBRIUM_TOLERANCE: f64 = 1e-10;

/// Bisection steps allowed before giving up (enough for 1e-10 m out of 1e5 m).
const MAX_BISECTIONS: usize = 200;

/// False-position steps after the bisection, to drive the force residual to
/// rounding level once the bracket is below the length tolerance.
const SECANT_STEPS: usize = 12;

/// Parameters of one musculotendon unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MusculotendonUnit {
    /// Maximum isometric fibre force `F0` (N). No default: a muscle's own value.
    pub f_max: f64,
    /// Optimal fibre length `l_opt` (m), where FL peaks. No default.
    pub l_opt: f64,
    /// Tendon slack length `l_ts` (m): the tendon carries force only above it.
    /// No default.
    pub tendon_slack: f64,
    /// Pennation angle at optimal fibre length `alpha0` (rad), clamped to
    /// `[0, 89 deg]`. No default.
    pub alpha0: f64,
    /// Maximum shortening velocity (l_opt/s). It overrides the `vmax` inside `fv`,
    /// so per-muscle tables set it in one place. Default ([`MusculotendonUnit::new`])
    /// 10 l_opt/s.
    pub v_max: f64,
    /// Active force-length relation FL2. Default the quadratic, half-width 0.5.
    pub fl: ActiveForceLength,
    /// Passive parallel-elastic element. Default [`PassiveElastic::default`].
    pub pe: PassiveElastic,
    /// Force-velocity relation. Default Thelen (2003) (`af` 0.25, `flen` 1.4).
    pub fv: ForceVelocity,
    /// Tendon model. Default rigid.
    pub tendon: Tendon,
    /// Pennation model. Default constant thickness.
    pub pennation: Pennation,
}

/// Kinematic state of the fibre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FibreState {
    /// Fibre length `l_f` (m).
    pub length: f64,
    /// Fibre shortening velocity normalised by the optimal fibre length
    /// (l_opt/s, positive = shortening).
    pub shortening_velocity: f64,
    /// `cos(alpha)` at this fibre length (dimensionless).
    pub cos_alpha: f64,
    /// Tendon length `l_t` (m); the slack length for a rigid tendon.
    pub tendon_length: f64,
}

/// Forces of the unit for one fibre state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleForce {
    /// Active fibre force `a F0 FL FV` (N), along the fibre.
    pub active: f64,
    /// Passive fibre force `F0 PE` (N), along the fibre.
    pub passive: f64,
    /// Active force-length gain FL (dimensionless).
    pub fl: f64,
    /// Force-velocity gain FV (dimensionless).
    pub fv: f64,
    /// Passive force normalised by `F0` (dimensionless).
    pub pe: f64,
    /// Force along the tendon, `(active + passive) cos(alpha)` (N).
    pub tendon_force: f64,
}

/// Why the tendon-fibre equilibrium could not be found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EquilibriumError {
    /// The time step must be positive and finite (s).
    InvalidTimeStep {
        /// The step given (s).
        dt: f64,
    },
    /// A length, activation or previous state was NaN or infinite.
    NonFiniteInput,
    /// A parameter is out of its range.
    InvalidParameter {
        /// Field of [`MusculotendonUnit`] at fault.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The unit is no longer than the tendon's slack length: the tendon is slack
    /// whatever the fibre does, and no fibre length is singled out.
    ShorterThanTendonSlack {
        /// Musculotendon length (m).
        l_mt: f64,
        /// Tendon slack length (m).
        tendon_slack: f64,
    },
    /// Even a zero-length fibre pulls harder than the stretched tendon, so the
    /// force balance has no root between zero fibre length and the length at
    /// which the tendon goes slack.
    NotBracketed {
        /// Musculotendon length (m).
        l_mt: f64,
        /// Tendon minus fibre force along the tendon at zero fibre length (N).
        residual_at_zero: f64,
    },
    /// The iteration limit was reached (only for absurdly large lengths).
    NotConverged {
        /// Width of the final bracket on fibre length (m).
        bracket: f64,
    },
}

impl fmt::Display for EquilibriumError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::InvalidTimeStep { dt } => {
                write!(f, "time step dt = {dt} s: it must be positive and finite")
            }
            Self::NonFiniteInput => write!(
                f,
                "musculotendon length, activation or previous fibre state is not finite"
            ),
            Self::InvalidParameter { name, value } => {
                write!(
                    f,
                    "musculotendon parameter {name} = {value} must be positive"
                )
            }
            Self::ShorterThanTendonSlack { l_mt, tendon_slack } => write!(
                f,
                "musculotendon length {l_mt} m is not above the tendon slack length \
                 {tendon_slack} m: the unit is slack; check the length model or tendon_slack"
            ),
            Self::NotBracketed {
                l_mt,
                residual_at_zero,
            } => write!(
                f,
                "no fibre-tendon equilibrium at l_mt = {l_mt} m: at zero fibre length the \
                 fibre still outpulls the tendon by {} N; use a smaller dt or another FL curve",
                -residual_at_zero
            ),
            Self::NotConverged { bracket } => write!(
                f,
                "fibre-tendon equilibrium did not converge (bracket {bracket} m)"
            ),
        }
    }
}

impl std::error::Error for EquilibriumError {}

impl MusculotendonUnit {
    /// A unit with the given maximum isometric force (N), optimal fibre length (m),
    /// tendon slack length (m) and pennation at optimal length (rad), and the
    /// defaults for the rest: `v_max` 10 l_opt/s, quadratic FL2, default PE,
    /// Thelen (2003) FV, rigid tendon, constant-thickness pennation.
    pub fn new(f_max: f64, l_opt: f64, tendon_slack: f64, alpha0: f64) -> Self {
        Self {
            f_max,
            l_opt,
            tendon_slack,
            alpha0,
            v_max: 10.0,
            fl: ActiveForceLength::default(),
            pe: PassiveElastic::default(),
            fv: ForceVelocity::Thelen2003(Thelen2003::default()),
            tendon: Tendon::Rigid,
            pennation: Pennation::ConstantThickness,
        }
    }

    /// Pennation geometry at fibre length `fibre_length` (m).
    pub fn pennation_geometry(&self, fibre_length: f64) -> PennationGeometry {
        self.pennation
            .geometry(fibre_length, self.l_opt, self.alpha0)
    }

    /// Fibre state for a rigid tendon, from the musculotendon length `l_mt` (m) and
    /// its lengthening velocity `v_mt` (m/s).
    ///
    /// The fibre's projection is `l_mt - l_ts`; the fibre velocity along the fibre
    /// is `v_mt cos(alpha)` for constant thickness (`v_mt / cos(alpha0)` at constant
    /// angle), and the shortening velocity is minus that over `l_opt`. If
    /// `l_mt <= l_ts` the fibre length is clamped to 0 and its velocity to 0.
    pub fn rigid_tendon_state(&self, l_mt: f64, v_mt: f64) -> FibreState {
        let projected = l_mt - self.tendon_slack;
        let length = self
            .pennation
            .fibre_length(projected, self.l_opt, self.alpha0);
        let g = self.pennation_geometry(length);
        let shortening_velocity = if projected > 0.0 {
            -v_mt * g.fibre_per_projected / self.l_opt
        } else {
            0.0
        };
        FibreState {
            length,
            shortening_velocity,
            cos_alpha: g.cos_alpha,
            tendon_length: self.tendon_slack,
        }
    }

    /// Forces for activation `activation` (dimensionless, clamped to `[0, 1]`) in
    /// fibre state `state`: `F_MT = (a F0 FL FV + F0 PE) cos(alpha)`, FV evaluated at
    /// `state.shortening_velocity` (l_opt/s, positive = shortening) with this unit's
    /// `v_max`.
    pub fn force(&self, activation: f64, state: &FibreState) -> MuscleForce {
        let a = activation.clamp(0.0, 1.0);
        let l = state.length / self.l_opt;
        let fl = self.fl.gain(l);
        let fv = self
            .fv
            .with_vmax(self.v_max)
            .gain(state.shortening_velocity);
        let pe = self.pe.force(l);
        let active = a * self.f_max * fl * fv;
        let passive = self.f_max * pe;
        MuscleForce {
            active,
            passive,
            fl,
            fv,
            pe,
            tendon_force: (active + passive) * state.cos_alpha,
        }
    }

    /// Fibre state at the end of a step of `dt` (s) to musculotendon length `l_mt`
    /// (m) at activation `activation` (clamped to `[0, 1]`), from `previous`.
    ///
    /// Implicit Euler on the fibre length: finds `l_f` with
    /// `F0 curve((l_mt - l_f cos(alpha) - l_ts)/l_ts) = F_MT(l_f, v)` where the
    /// fibre's shortening velocity is `v = (previous.length - l_f)/dt/l_opt`. The
    /// root is bracketed between a zero-length fibre and the geometric fibre length
    /// with the tendon at slack length, found by bisection to
    /// [`EQUILIBRIUM_TOLERANCE`] (1e-10 m), then polished by a few false-position
    /// steps so the force residual is at rounding level. If the fibre carries no
    /// force at the geometric length (slack tendon), that length is the answer.
    /// With [`Tendon::Rigid`] the geometric (rigid) state is returned, with the same
    /// finite-difference velocity.
    pub fn elastic_tendon_state(
        &self,
        l_mt: f64,
        activation: f64,
        previous: &FibreState,
        dt: f64,
    ) -> Result<FibreState, EquilibriumError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(EquilibriumError::InvalidTimeStep { dt });
        }
        if !previous.length.is_finite() {
            return Err(EquilibriumError::NonFiniteInput);
        }
        let prev = previous.length;
        let scale = dt * self.l_opt;
        self.equilibrium(l_mt, activation, |l_f| (prev - l_f) / scale)
    }

    /// Static fibre-tendon equilibrium (fibre velocity zero, FV = 1) at
    /// musculotendon length `l_mt` (m) and activation `activation`: the usual
    /// initial state for [`elastic_tendon_state`](Self::elastic_tendon_state).
    pub fn static_equilibrium(
        &self,
        l_mt: f64,
        activation: f64,
    ) -> Result<FibreState, EquilibriumError> {
        self.equilibrium(l_mt, activation, |_| 0.0)
    }

    fn check_parameters(&self, curve: Option<&TendonCurve>) -> Result<(), EquilibriumError> {
        let positive = [("l_opt", self.l_opt), ("tendon_slack", self.tendon_slack)];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(EquilibriumError::InvalidParameter { name, value });
            }
        }
        if !(self.f_max.is_finite() && self.f_max >= 0.0) {
            return Err(EquilibriumError::InvalidParameter {
                name: "f_max",
                value: self.f_max,
            });
        }
        if let Some(c) = curve
            && !(c.strain_at_f0.is_finite() && c.strain_at_f0 > 0.0)
        {
            return Err(EquilibriumError::InvalidParameter {
                name: "tendon.strain_at_f0",
                value: c.strain_at_f0,
            });
        }
        Ok(())
    }

    /// Fibre state at fibre length `l_f` and tendon minus fibre force along the
    /// tendon there (N).
    fn balance(
        &self,
        curve: &TendonCurve,
        l_mt: f64,
        activation: f64,
        l_f: f64,
        velocity: &impl Fn(f64) -> f64,
    ) -> (FibreState, f64) {
        let g = self.pennation_geometry(l_f);
        let tendon_length = l_mt - g.projected_length;
        let strain = (tendon_length - self.tendon_slack) / self.tendon_slack;
        let state = FibreState {
            length: l_f,
            shortening_velocity: velocity(l_f),
            cos_alpha: g.cos_alpha,
            tendon_length,
        };
        let fibre = self.force(activation, &state).tendon_force;
        (state, self.f_max * curve.force(strain) - fibre)
    }

    fn equilibrium(
        &self,
        l_mt: f64,
        activation: f64,
        velocity: impl Fn(f64) -> f64,
    ) -> Result<FibreState, EquilibriumError> {
        if !(l_mt.is_finite() && activation.is_finite()) {
            return Err(EquilibriumError::NonFiniteInput);
        }
        let curve = match self.tendon {
            Tendon::Rigid => {
                self.check_parameters(None)?;
                let length =
                    self.pennation
                        .fibre_length(l_mt - self.tendon_slack, self.l_opt, self.alpha0);
                return Ok(FibreState {
                    length,
                    shortening_velocity: velocity(length),
                    cos_alpha: self.pennation_geometry(length).cos_alpha,
                    tendon_length: self.tendon_slack,
                });
            }
            Tendon::Elastic(c) => c,
        };
        self.check_parameters(Some(&curve))?;
        if l_mt <= self.tendon_slack {
            return Err(EquilibriumError::ShorterThanTendonSlack {
                l_mt,
                tendon_slack: self.tendon_slack,
            });
        }

        // Upper end: the tendon at slack length (no tendon force, r <= 0).
        let mut hi = self
            .pennation
            .fibre_length(l_mt - self.tendon_slack, self.l_opt, self.alpha0);
        let (state_hi, mut r_hi) = self.balance(&curve, l_mt, activation, hi, &velocity);
        if r_hi >= 0.0 {
            return Ok(FibreState {
                tendon_length: self.tendon_slack,
                ..state_hi
            });
        }
        // Lower end: a zero-length fibre (tendon at full length, r > 0 expected).
        let mut lo = 0.0;
        let (state_lo, mut r_lo) = self.balance(&curve, l_mt, activation, lo, &velocity);
        if r_lo == 0.0 {
            return Ok(state_lo);
        }
        if r_lo.is_nan() || r_lo < 0.0 {
            return Err(EquilibriumError::NotBracketed {
                l_mt,
                residual_at_zero: r_lo,
            });
        }

        let mut best = (state_hi, r_hi.abs());
        keep_best(&mut best, state_lo, r_lo);

        let mut iterations = 0;
        while hi - lo > EQUILIBRIUM_TOLERANCE {
            iterations += 1;
            if iterations > MAX_BISECTIONS {
                return Err(EquilibriumError::NotConverged { bracket: hi - lo });
            }
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break; // the bracket is down to adjacent floats
            }
            let (state, r) = self.balance(&curve, l_mt, activation, mid, &velocity);
            keep_best(&mut best, state, r);
            if r == 0.0 {
                return Ok(state);
            } else if r > 0.0 {
                (lo, r_lo) = (mid, r);
            } else {
                (hi, r_hi) = (mid, r);
            }
        }
        // Illinois false position inside the final bracket: within 1e-10 m the
        // balance is linear but for kinks (FV at v = 0, FL at its ends), which the
        // halving of a stale end's residual gets past.
        let mut side = 0;
        for _ in 0..SECANT_STEPS {
            if best.1 <= 1e-13 * self.f_max {
                break;
            }
            let x = lo - r_lo * (hi - lo) / (r_hi - r_lo);
            if !(x > lo && x < hi) {
                break;
            }
            let (state, r) = self.balance(&curve, l_mt, activation, x, &velocity);
            keep_best(&mut best, state, r);
            if r == 0.0 {
                break;
            } else if r > 0.0 {
                (lo, r_lo) = (x, r);
                if side == -1 {
                    r_hi *= 0.5;
                }
                side = -1;
            } else {
                (hi, r_hi) = (x, r);
                if side == 1 {
                    r_lo *= 0.5;
                }
                side = 1;
            }
        }
        Ok(best.0)
    }
}

/// Keeps the state with the smallest force residual seen so far.
fn keep_best(best: &mut (FibreState, f64), state: FibreState, residual: f64) {
    if residual.abs() < best.1 {
        *best = (state, residual.abs());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::force_velocity::Hill;

    fn unit() -> MusculotendonUnit {
        MusculotendonUnit::new(1000.0, 0.1, 0.2, 0.2)
    }

    fn elastic(strain_at_f0: f64) -> MusculotendonUnit {
        MusculotendonUnit {
            tendon: Tendon::Elastic(TendonCurve {
                strain_at_f0,
                ..TendonCurve::default()
            }),
            ..unit()
        }
    }

    /// Tendon minus fibre force along the tendon at `state` (N), computed afresh.
    fn residual(m: &MusculotendonUnit, l_mt: f64, a: f64, state: &FibreState) -> f64 {
        let Tendon::Elastic(c) = m.tendon else {
            unreachable!()
        };
        let g = m.pennation_geometry(state.length);
        let strain = (l_mt - state.length * g.cos_alpha - m.tendon_slack) / m.tendon_slack;
        m.f_max * c.force(strain) - m.force(a, state).tendon_force
    }

    #[test]
    fn rigid_isometric_at_optimal_length_gives_f0_cos_alpha0() {
        let m = unit();
        let l_mt = m.tendon_slack + m.l_opt * m.alpha0.cos();
        let s = m.rigid_tendon_state(l_mt, 0.0);
        assert!((s.length - m.l_opt).abs() < 1e-15);
        assert_eq!(s.shortening_velocity, 0.0);
        assert!((s.cos_alpha - m.alpha0.cos()).abs() < 1e-12);
        assert_eq!(s.tendon_length, m.tendon_slack);
        let f = m.force(1.0, &s);
        assert!((f.fl - 1.0).abs() < 1e-12);
        assert_eq!(f.fv, 1.0);
        assert_eq!(f.pe, 0.0);
        assert!((f.active - m.f_max).abs() < 1e-9);
        assert!((f.tendon_force - m.f_max * m.alpha0.cos()).abs() < 1e-9);
        // Activation is clamped to [0, 1].
        assert_eq!(m.force(1.5, &s), f);
        assert_eq!(m.force(-0.5, &s).tendon_force, 0.0);
    }

    #[test]
    fn rigid_velocity_is_v_mt_cos_alpha() {
        let m = unit();
        let l_mt = m.tendon_slack + 0.09;
        let v_mt = -0.25; // the unit shortens at 0.25 m/s
        let s = m.rigid_tendon_state(l_mt, v_mt);
        assert!((s.shortening_velocity - 0.25 * s.cos_alpha / m.l_opt).abs() < 1e-12);
        // And it matches the derivative of the fibre length.
        let d = 1e-7;
        let dl =
            m.rigid_tendon_state(l_mt + d, 0.0).length - m.rigid_tendon_state(l_mt - d, 0.0).length;
        assert!((-v_mt * dl / (2.0 * d) / m.l_opt - s.shortening_velocity).abs() < 1e-7);
        // A slack unit has no fibre.
        let slack = m.rigid_tendon_state(0.1, -1.0);
        assert_eq!((slack.length, slack.shortening_velocity), (0.0, 0.0));
    }

    #[test]
    fn passive_force_adds_along_the_tendon() {
        let m = unit();
        let s = FibreState {
            length: 1.3 * m.l_opt,
            shortening_velocity: -1.0,
            cos_alpha: 0.9,
            tendon_length: m.tendon_slack,
        };
        let f = m.force(0.5, &s);
        let fv = Thelen2003::default().gain(-1.0);
        assert!((f.fv - fv).abs() < 1e-15);
        assert!((f.passive - 1000.0 * m.pe.force(1.3)).abs() < 1e-9);
        assert!((f.active - 500.0 * m.fl.gain(1.3) * fv).abs() < 1e-9);
        assert!((f.tendon_force - (f.active + f.passive) * 0.9).abs() < 1e-9);
    }

    #[test]
    fn elastic_equilibrium_balances_tendon_and_fibre() {
        for fv in [
            ForceVelocity::Thelen2003(Thelen2003::default()),
            ForceVelocity::Hill(Hill::default()),
            ForceVelocity::None,
        ] {
            let m = MusculotendonUnit {
                fv,
                ..elastic(0.033)
            };
            let l_mt0 = m.tendon_slack + m.l_opt * m.alpha0.cos();
            let mut state = m.static_equilibrium(l_mt0, 0.5).unwrap();
            assert!(residual(&m, l_mt0, 0.5, &state).abs() < 1e-6);
            let dt = 1e-3;
            for k in 1..=60 {
                let t = k as f64 * dt;
                let l_mt = l_mt0 + 0.01 * (20.0 * t).sin();
                let a = 0.5 + 0.5 * (35.0 * t).sin();
                let next = m.elastic_tendon_state(l_mt, a, &state, dt).unwrap();
                let r = residual(&m, l_mt, a, &next);
                assert!(r.abs() < 1e-6, "{fv:?} step {k}: residual {r} N");
                assert!(
                    (next.shortening_velocity - (state.length - next.length) / dt / m.l_opt).abs()
                        < 1e-9
                );
                let g = m.pennation_geometry(next.length);
                assert!((next.tendon_length + next.length * g.cos_alpha - l_mt).abs() < 1e-15);
                assert!(next.tendon_length > m.tendon_slack);
                state = next;
            }
        }
    }

    #[test]
    fn static_equilibrium_is_a_fixed_point_of_the_step() {
        let m = elastic(0.033);
        let l_mt = m.tendon_slack + 0.105;
        let rest = m.static_equilibrium(l_mt, 0.8).unwrap();
        assert_eq!(rest.shortening_velocity, 0.0);
        let step = m.elastic_tendon_state(l_mt, 0.8, &rest, 1e-3).unwrap();
        assert!((step.length - rest.length).abs() < 1e-10);
    }

    #[test]
    fn stiff_tendon_approaches_the_rigid_result() {
        let rigid = unit();
        let l_mt0 = rigid.tendon_slack + 0.095;
        let l_mt1 = l_mt0 - 0.002;
        let dt = 0.01;
        let previous = rigid.rigid_tendon_state(l_mt0, 0.0);
        let reference = rigid
            .elastic_tendon_state(l_mt1, 1.0, &previous, dt)
            .unwrap();
        let geometric = rigid.rigid_tendon_state(l_mt1, 0.0);
        assert_eq!(reference.length, geometric.length);
        assert_eq!(reference.cos_alpha, geometric.cos_alpha);
        assert_eq!(reference.tendon_length, rigid.tendon_slack);
        let v = (previous.length - reference.length) / dt / rigid.l_opt;
        assert!((reference.shortening_velocity - v).abs() < 1e-12);
        let f_rigid = rigid.force(1.0, &reference).tendon_force;
        let mut last = f64::INFINITY;
        for e0 in [1e-3, 1e-5, 1e-7] {
            let m = elastic(e0);
            let s = m.elastic_tendon_state(l_mt1, 1.0, &previous, dt).unwrap();
            let f = m.force(1.0, &s).tendon_force;
            let err = (f - f_rigid).abs() / f_rigid;
            let dl = (s.length - reference.length).abs();
            assert!(err < last, "e0 {e0}: error {err} not decreasing");
            assert!(
                dl < 10.0 * e0 * m.tendon_slack,
                "e0 {e0}: fibre off by {dl} m"
            );
            last = err;
        }
        assert!(last < 1e-5, "relative force error {last} with e0 = 1e-7");
    }

    #[test]
    fn slack_tendon_without_fibre_force_gives_the_geometric_length() {
        let m = elastic(0.033);
        let l_mt = m.tendon_slack + 0.08;
        let previous = m.rigid_tendon_state(l_mt, 0.0);
        // No activation, fibre below PE slack: nothing pulls.
        let s = m.elastic_tendon_state(l_mt, 0.0, &previous, 1e-3).unwrap();
        let geometric = m.rigid_tendon_state(l_mt, 0.0).length;
        assert!((s.length - geometric).abs() < 1e-15);
        assert_eq!(s.tendon_length, m.tendon_slack);
        assert_eq!(m.force(0.0, &s).tendon_force, 0.0);
    }

    #[test]
    fn errors_say_what_is_wrong() {
        let m = elastic(0.033);
        let p = m.rigid_tendon_state(0.3, 0.0);
        assert_eq!(
            m.elastic_tendon_state(0.3, 1.0, &p, 0.0),
            Err(EquilibriumError::InvalidTimeStep { dt: 0.0 })
        );
        assert_eq!(
            m.elastic_tendon_state(f64::NAN, 1.0, &p, 1e-3),
            Err(EquilibriumError::NonFiniteInput)
        );
        assert_eq!(
            m.elastic_tendon_state(0.15, 1.0, &p, 1e-3),
            Err(EquilibriumError::ShorterThanTendonSlack {
                l_mt: 0.15,
                tendon_slack: 0.2
            })
        );
        let bad = MusculotendonUnit { l_opt: 0.0, ..m };
        let e = bad.elastic_tendon_state(0.3, 1.0, &p, 1e-3).unwrap_err();
        assert_eq!(
            e,
            EquilibriumError::InvalidParameter {
                name: "l_opt",
                value: 0.0
            }
        );
        assert!(e.to_string().contains("l_opt"));
    }
}
