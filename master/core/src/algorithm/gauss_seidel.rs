//! Gauss-Seidel: slaves step one after another, each with the newest outputs of
//! the slaves before it in the order.

use super::{Algorithm, RunError, outcome_error};
use crate::slave::StepOutcome;
use crate::system::System;
use crate::time::TimeGrid;

pub struct GaussSeidel {
    /// Slave indices in stepping order; empty = derived from the connections.
    order: Vec<usize>,
}

impl GaussSeidel {
    /// `order` overrides the derived order (it must name every slave once).
    pub fn new(order: Vec<usize>) -> Self {
        GaussSeidel { order }
    }

    pub fn order(&self) -> &[usize] {
        &self.order
    }
}

/// An order in which every slave comes after the slaves it reads from, where the
/// connection graph allows; in a loop, the slave with the fewest unstepped
/// sources goes first (lowest index on ties), so the loop is broken once.
pub fn derive_order(system: &System) -> Vec<usize> {
    order_of(system.len(), |i, j| system.depends_on(i, j))
}

/// [`derive_order`] of a graph given by `depends_on(i, j)` (slave `i` reads an
/// output of slave `j`): what an SSP export needs to keep an experiment's order
/// when it adds instances.
pub fn order_of(n: usize, depends_on: impl Fn(usize, usize) -> bool) -> Vec<usize> {
    let system = Graph(depends_on);
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let pending = |i: usize, done: &[bool]| {
            (0..n)
                .filter(|&j| j != i && !done[j] && system.depends_on(i, j))
                .count()
        };
        let next = (0..n)
            .filter(|&i| !done[i])
            .min_by_key(|&i| (pending(i, &done), i))
            .expect("a slave is left");
        done[next] = true;
        order.push(next);
    }
    order
}

/// A dependency test as the order's loop reads it.
struct Graph<F>(F);

impl<F: Fn(usize, usize) -> bool> Graph<F> {
    fn depends_on(&self, i: usize, j: usize) -> bool {
        (self.0)(i, j)
    }
}

impl Algorithm for GaussSeidel {
    fn name(&self) -> &'static str {
        "gauss-seidel"
    }

    fn prepare(&mut self, system: &mut System) -> Result<(), RunError> {
        if self.order.is_empty() {
            self.order = derive_order(system);
        }
        let mut seen = vec![false; system.len()];
        for &i in &self.order {
            if i >= system.len() || std::mem::replace(&mut seen[i], true) {
                return Err(RunError::Setup(format!(
                    "gauss-seidel order lists slave {i} twice or out of range"
                )));
            }
        }
        if let Some(missing) = seen.iter().position(|s| !s) {
            return Err(RunError::Setup(format!(
                "gauss-seidel order does not list instance '{}'; list every instance once",
                system.name(missing)
            )));
        }
        Ok(())
    }

    fn step(
        &mut self,
        system: &mut System,
        grid: &TimeGrid,
        from: i64,
        to: i64,
    ) -> Result<(), RunError> {
        let (t, h) = grid.interval(from, to);
        for k in 0..self.order.len() {
            let i = self.order[k];
            system.compute_inputs(i, t);
            system.write_inputs(i)?;
            match system.step_slave(i, t, h)? {
                StepOutcome::Complete => system.read_outputs(i)?,
                outcome => return Err(outcome_error(system, i, t, outcome)),
            }
        }
        Ok(())
    }
}
