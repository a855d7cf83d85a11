//! The run loop alone, for counting its instructions with callgrind (instruction
//! counts do not move with the machine's load, unlike times): `N` trivial mock
//! slaves in a ring, Jacobi (one after the other) or Gauss-Seidel, 20 000 steps.
//!
//!     cargo build --release -p cosim-core --example loop_instructions
//!     valgrind --tool=callgrind --toggle-collect='*execution*run_timed*' \
//!         target/release/examples/loop_instructions 1 gs
//!
//! The `summary:` line of the callgrind.out file over 20 000 is the instructions per
//! step of the loop, the algorithm and the slaves (docs/benchmarks.md).
use cosim_core::algorithm::{self, Algorithm, GaussSeidel, Jacobi, Parallel};
use cosim_core::execution;
use cosim_core::mock::MockSlave;
use cosim_core::slave::{Slave, StepOutcome};
use cosim_core::system::{Connection, Port, PortType, System};
use cosim_core::time::TimeGrid;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(n), Some(alg)) = (
        args.get(1).and_then(|a| a.parse::<usize>().ok()),
        args.get(2),
    ) else {
        eprintln!("usage: loop_instructions SLAVES (j | gs)");
        std::process::exit(2);
    };
    let gs = alg == "gs";
    let steps = 20_000u64;
    let slaves: Vec<Box<dyn Slave>> = (0..n)
        .map(|i| {
            Box::new(MockSlave::new(
                &format!("s{i}"),
                1,
                1,
                vec![1.0],
                |x, u, _t, h| {
                    x[0] += h * u[0];
                    StepOutcome::Complete
                },
                |x, _u, y| y[0] = x[0],
            )) as Box<dyn Slave>
        })
        .collect();
    let connections: Vec<Connection> = (0..n)
        .map(|i| Connection {
            from: Port {
                slave: (i + n - 1) % n,
                vr: 1,
            },
            to: Port { slave: i, vr: 0 },
            kind: PortType::Real,
            gain: 1.0,
            offset: 0.0,
        })
        .collect();
    let mut system = System::new(slaves, &connections, Vec::new(), &[]);
    let grid = TimeGrid::new(0.0, steps as f64 * 1e-5, 1e-5).unwrap();
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let mut alg: Box<dyn Algorithm> = if gs {
        Box::new(GaussSeidel::new(vec![]))
    } else {
        Box::new(Jacobi::new(Parallel::Never))
    };
    let s = execution::run(&mut system, alg.as_mut(), &grid, &[], &mut [], 1).unwrap();
    assert_eq!(s.steps, steps);
}
