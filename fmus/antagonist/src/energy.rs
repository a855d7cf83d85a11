//! Energy accounts of the hinge.
//!
//! Kinetic energy `T = I q'^2 / 2`, elastic energy of the passive elements
//! `E = sum F0 l0 E_PE(L/l0)` (closed form, [`muscle::PassiveElastic::energy`]) and
//! gravitational energy `V = m g c sin q` are functions of the state; the works are
//! integrated with it ([`crate::hinge::State`]). The balance
//!
//! `(T + E + V) - (T + E + V)(0) = W_active + W_external + W_stops`
//!
//! holds to the integrator's accuracy, and separately the integrated passive and
//! gravity works equal `-(E - E(0))` and `-(V - V(0))`. `W_stops` is the work of
//! the end stops ([`crate::limits`]): minus the energy they hold now and minus what
//! their dampers have dissipated (`-W_stops - E_stops >= 0`, 0 unless a stop was
//! hit). The active work is what the
//! contractile elements deliver to the joint (negative while they brake: the
//! eccentric work they absorb); the viscosity of FV3 is part of it.

use crate::hinge::{Hinge, State};

/// The energies of one state (J).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energies {
    pub kinetic: f64,
    /// Passive elastic energy of both muscles.
    pub elastic: f64,
    /// Gravitational potential energy, 0 at `q = 0`.
    pub gravitational: f64,
    /// Elastic energy held by the end stops (not part of `mechanical`: their work
    /// is accounted as `limit_work`).
    pub stops: f64,
}

impl Energies {
    /// `T + E + V`.
    pub fn mechanical(&self) -> f64 {
        self.kinetic + self.elastic + self.gravitational
    }
}

impl Hinge {
    /// The energies of state `x`.
    pub fn energies(&self, x: &State) -> Energies {
        Energies {
            kinetic: 0.5 * self.segment.inertia * x.qd * x.qd,
            elastic: self
                .muscles
                .iter()
                .map(|m| m.elastic_energy(&self.curves, x.q))
                .sum(),
            gravitational: self.segment.potential_energy(x.q),
            stops: self.stops.energy(x.q),
        }
    }

    /// Energy dissipated by the end stops' dampers so far (J): `-W_stops - E_stops`.
    pub fn stop_dissipation(&self, x: &State) -> f64 {
        -x.limit_work - self.stops.energy(x.q)
    }

    /// `(T + E + V) - initial_mechanical - W_active - W_external - W_stops` (J): 0
    /// up to the integration error.
    pub fn balance_error(&self, x: &State, initial_mechanical: f64) -> f64 {
        self.energies(x).mechanical()
            - initial_mechanical
            - x.active_work[0]
            - x.active_work[1]
            - x.external_work
            - x.limit_work
    }
}
