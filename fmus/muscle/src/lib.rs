//! Hill-type muscle relations shared by every muscle-driven FMU (fmus/muscle/README.md).
//!
//! Pure Rust, no `unsafe`, no FFI. SI units everywhere (m, s, N, rad); forces of
//! the force-length, passive and tendon curves are normalised by the maximum
//! isometric force `F0`, lengths by the optimal fibre length `L0`.
//!
//! Sign convention for velocities: every force-velocity gain takes the fibre
//! **shortening** velocity normalised by the optimal length (`l0/s`, positive =
//! shortening). Musculotendon velocities (`v_mt`, m/s) are lengthening velocities.
//!
//! | module | relations |
//! |---|---|
//! | [`activation`] | A1 state-dependent, A2 bilinear, A3 cosine pulse |
//! | [`force_velocity`] | FV1 Hill, FV2 plantaris, FV3 Thelen (2003) |
//! | [`force_length`] | FL1 Otten, FL2 quadratic / Gaussian, PE passive |
//! | [`tendon`] | SE rigid or Thelen force-strain |
//! | [`pennation`] | constant thickness or constant angle |
//! | [`musculotendon`] | the assembled unit, rigid or elastic tendon |

//! ```
//! use muscle::{ActiveForceLength, Hill, MusculotendonUnit, StateDependent, Tendon, TendonCurve};
//!
//! // Jumper: FV1 at the speed of maximum power, A1 after one 1 ms step of u = 1.
//! let fv1 = Hill::default();
//! assert!((fv1.optimal_power_velocity() - 5.1295).abs() < 1e-4);
//! let a = StateDependent::default().step_rk4(1.0, 0.0, 1e-3);
//! assert!(a > 0.0 && a < 1.0);
//!
//! // Lower leg: an elastic-tendon unit, static equilibrium then one 1 ms step.
//! let unit = MusculotendonUnit {
//!     tendon: Tendon::Elastic(TendonCurve::default()),
//!     fl: ActiveForceLength::quadratic(),
//!     ..MusculotendonUnit::new(900.0, 0.098, 0.223, 0.087)
//! };
//! let rest = unit.static_equilibrium(0.32, 0.2)?;
//! let next = unit.elastic_tendon_state(0.321, 0.3, &rest, 1e-3)?;
//! let force = unit.force(0.3, &next);
//! assert!(force.tendon_force > 0.0);
//! # Ok::<(), muscle::EquilibriumError>(())
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub use activation::{Bilinear, CosinePulse, StateDependent};
pub use force_length::{ActiveForceLength, Otten, PassiveElastic};
pub use force_velocity::{ForceVelocity, Hill, Thelen2003};
pub use musculotendon::{EquilibriumError, FibreState, MuscleForce, MusculotendonUnit};
pub use pennation::{MAX_PENNATION, Pennation, PennationGeometry};
pub use tendon::{Tendon, TendonCurve};

pub mod activation;
pub mod force_length;
pub mod force_velocity;
pub mod musculotendon;
pub mod pennation;
pub mod tendon;
