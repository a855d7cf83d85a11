//! Algebraic loops: connections that close a cycle through outputs that depend
//! directly on inputs (direct feedthrough). Jacobi and Gauss-Seidel cannot solve
//! such a loop within a step: they break it with a one-step delay, which the user
//! should know; `iterative` solves it by fixed point.
//!
//! Feedthrough is read from `<ModelStructure><Outputs>`: an output whose
//! `dependencies` list an input depends on it directly. An output without the
//! attribute may depend on every input (FMI 2.0), but most FMUs that leave it out
//! do not feed through at all (a co-simulation FMU computes its outputs in
//! doStep), so only declared dependencies count: a loop found is a real one.

use cosim_fmi::description::{Causality, ModelDescription};

use super::{Connection, ResolvedExperiment};

/// A cycle of connections through declared direct feedthrough: the names along
/// it, output then input, starting and ending at the same output.
#[derive(Debug, Clone, PartialEq)]
pub struct AlgebraicLoop {
    pub path: Vec<String>,
}

impl std::fmt::Display for AlgebraicLoop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the connections form an algebraic loop through outputs that depend directly on inputs (their ModelStructure says so): {}; algorithm \"jacobi\" and \"gauss-seidel\" break it with a one-step delay (an input gets the output of the previous communication point); algorithm = \"iterative\" solves it at every step",
            self.path.join(" -> ")
        )
    }
}

/// The 0-based index in the model description of the variable with value
/// reference `vr` and this causality.
fn index_of(md: &ModelDescription, vr: u32, causality: Causality) -> Option<usize> {
    md.variables
        .iter()
        .position(|v| v.value_reference == vr && v.causality == causality)
}

/// Whether output `output` (0-based) of `md` declares a direct dependency on input
/// `input` (0-based).
fn feeds_through(md: &ModelDescription, output: usize, input: usize) -> bool {
    md.model_structure
        .outputs
        .iter()
        .find(|u| u.index == output + 1)
        .and_then(|u| u.dependencies.as_ref())
        .is_some_and(|d| d.contains(&(input + 1)))
}

/// The first algebraic loop of the experiment's connections, if any.
/// `descriptions[i]` is instance i's.
pub fn find(
    resolved: &ResolvedExperiment,
    descriptions: &[&ModelDescription],
) -> Option<AlgebraicLoop> {
    let c = &resolved.connections;
    // Each connection's input and output as variable indices, looked up once.
    let input_of = |k: &Connection| -> Option<(usize, usize)> {
        let to = k.to.instance;
        Some((
            to,
            index_of(descriptions.get(to)?, k.to.vr, Causality::Input)?,
        ))
    };
    let output_of = |k: &Connection| -> Option<(usize, usize)> {
        let from = k.from.instance;
        Some((
            from,
            index_of(descriptions.get(from)?, k.from.vr, Causality::Output)?,
        ))
    };
    let inputs: Vec<Option<(usize, usize)>> = c.iter().map(input_of).collect();
    let outputs: Vec<Option<(usize, usize)>> = c.iter().map(output_of).collect();
    // Connection k feeds connection m when k's input and m's output are of one
    // instance and that output depends directly on that input.
    let feeds = |k: usize, m: usize| -> bool {
        match (inputs[k], outputs[m]) {
            (Some((i, input)), Some((j, output))) if i == j => {
                feeds_through(descriptions[i], output, input)
            }
            _ => false,
        }
    };
    let next: Vec<Vec<usize>> = (0..c.len())
        .map(|k| (0..c.len()).filter(|&m| feeds(k, m)).collect())
        .collect();
    // Depth first from each connection; a connection met again on the path
    // closes a cycle.
    let mut state = vec![0u8; c.len()]; // 0 new, 1 on the path, 2 done
    let mut path: Vec<usize> = Vec::new();
    fn visit(
        k: usize,
        next: &[Vec<usize>],
        state: &mut [u8],
        path: &mut Vec<usize>,
    ) -> Option<Vec<usize>> {
        state[k] = 1;
        path.push(k);
        for &m in &next[k] {
            if state[m] == 1 {
                let at = path.iter().position(|&p| p == m).unwrap_or(0);
                return Some(path[at..].to_vec());
            }
            if state[m] == 0
                && let Some(cycle) = visit(m, next, state, path)
            {
                return Some(cycle);
            }
        }
        path.pop();
        state[k] = 2;
        None
    }
    let cycle = (0..c.len()).find_map(|k| {
        if state[k] == 0 {
            visit(k, &next, &mut state, &mut path)
        } else {
            None
        }
    })?;
    let name = |r: &super::VariableRef, causality: Causality| {
        let md = descriptions[r.instance];
        let v = index_of(md, r.vr, causality).map_or("?", |i| md.variables[i].name.as_str());
        format!("{}.{v}", resolved.instances[r.instance].name)
    };
    let mut names = Vec::new();
    for &k in &cycle {
        names.push(name(&c[k].from, Causality::Output));
        names.push(name(&c[k].to, Causality::Input));
    }
    names.push(name(&c[cycle[0]].from, Causality::Output));
    Some(AlgebraicLoop { path: names })
}
